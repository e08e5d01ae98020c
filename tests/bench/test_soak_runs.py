"""A small soak in the suite: ten seeded schedules of the real CLI with faults from launch to
shutdown (``bench/soak.py``), and every check holds after each."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tests.bench.test_soak import _soak

pytestmark = [pytest.mark.processes, pytest.mark.timeout(900)]

SOAK = Path(__file__).resolve().parents[2] / "bench" / "soak.py"
soak = _soak()
FIRST_SEED = 1091  # seeds 1091-1100: the swarm and the humanoid, both clocks, two routers, lossy links, a
# small disk, a viewer that goes away, an exact rerun, and kills, stops and interrupts, in about a minute


def test_ten_schedules_of_faults_leave_every_check_holding():
    done = subprocess.run([sys.executable, str(SOAK), "--runs", "10", "--seed", str(FIRST_SEED), "--max-s", "90"],
                          capture_output=True, text=True, timeout=850)
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout)
    assert report["failures"] == {}, (report["failed_runs"], done.stderr)
    landed = sum(n for kind, n in report["faults"].items() if kind != "KILL viewer")
    drawn = sum(len(soak.draw_run(FIRST_SEED + i).faults) for i in range(10))
    assert landed + report["missed_faults"] == drawn and landed >= 5
