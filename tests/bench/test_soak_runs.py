"""A small soak in the suite: ten seeded schedules of the real CLI with faults from launch to
shutdown (``bench/soak.py``), and every check holds after each."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = [pytest.mark.processes, pytest.mark.timeout(900)]

SOAK = Path(__file__).resolve().parents[2] / "bench" / "soak.py"
FIRST_SEED = 24  # seeds 24-33: the swarm and the humanoid, both clocks, two routers, lossy links, a full
# disk, a viewer that goes away, an exact rerun, and every signal to the launcher, world, router and actors


def test_ten_schedules_of_faults_leave_every_check_holding():
    done = subprocess.run([sys.executable, str(SOAK), "--runs", "10", "--seed", str(FIRST_SEED), "--max-s", "90"],
                          capture_output=True, text=True, timeout=850)
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout)
    assert report["failures"] == {}, (report["failed_runs"], done.stderr)
    assert sum(report["faults"].values()) >= 10
