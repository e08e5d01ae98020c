"""``evomas warm status|start|stop``: a warm parent of this host, seen, started ready and stopped."""

import os
import subprocess
import sys
import tempfile

import pytest


@pytest.mark.processes
@pytest.mark.timeout(120)
def test_the_warm_parent_is_started_ready_listed_and_stopped():
    folder = tempfile.mkdtemp(prefix="evomas-warm-cli-")
    env = {**os.environ, "EVOMAS_WARM_DIR": folder}

    def warm(action: str) -> str:
        done = subprocess.run([sys.executable, "-m", "evomas.experiments.main", "warm", action], env=env,
                              capture_output=True, text=True, timeout=90)
        assert done.returncode == 0, done.stderr
        return done.stdout

    assert warm("status").startswith(f"no warm parent in {folder}")
    (line,) = warm("start").splitlines()
    assert line.startswith("warm parent ") and "(ready)" in line and "0 running" in line and folder in line
    (listed,) = warm("status").splitlines()
    assert listed.split(" (")[0] == line.split(" (")[0] and "(ready)" in listed  # the same pid, still ready
    assert warm("stop") == "stopped 1 warm parent\n"
    assert warm("status").startswith("no warm parent")
    assert not [p for p in os.listdir(folder) if p.endswith(".sock")]
