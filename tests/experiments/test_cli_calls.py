"""Every command from Python (:func:`evomas.experiments.cli.call`): options as keyword arguments
with the command's names and defaults, one-line errors as UsageError, a Run back; inside a
running event loop too; an interrupt stops every process and leaves a readable recording."""

from __future__ import annotations

import asyncio
import os
import signal
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import evomas
from evomas.bus import interrupts
from evomas.bus.recorder import summarise


def test_bad_options_raise_the_commands_one_line():
    with pytest.raises(evomas.UsageError, match="evomas swarm has no option --robotz"):
        evomas.swarm(robotz=3)
    with pytest.raises(evomas.UsageError, match="argument --robots: expected a positive integer, got 0"):
        evomas.swarm(robots=0)
    with pytest.raises(evomas.UsageError, match="--until-converged"):
        evomas.swarm(until_converged="yes please")
    with pytest.raises(evomas.UsageError, match="no command 'swarms'"):
        evomas.call("swarms")


def _children() -> set[str]:
    """This process's children (the suite's own, a multiprocessing resource tracker, stay)."""
    return set(subprocess.run(["pgrep", "-P", str(os.getpid())], capture_output=True, text=True).stdout.split())


@pytest.mark.processes
@pytest.mark.timeout(180)
def test_a_swarm_run_from_python_gives_its_settings_summary_recording_and_trace(tmp_path):
    before = _children()
    run = evomas.swarm(robots=3, seed=4, ticks=200, until_converged=False, clock="lockstep",
                       kill=["robot/2@120"], trace=tmp_path / "t.npz", recordings=tmp_path / "rec", progress=False)
    assert run.command == "swarm" and run.run.startswith("swarm-")
    assert run.settings["robots"] == 3 and run.settings["seed"] == 4 and run.settings["until_converged"] is False
    assert run.settings["kill"] == ["robot/2@120"] and run.settings["period_ms"] == 15.0  # a default, as the CLI's
    assert run.summary["ticks"] == 200 and run.summary["dead"] == [[120, "robot/2"]]
    assert run.recording == tmp_path / "rec" / f"{run.run}.rrd" and summarise(run.recording).tick_range == (0, 200)
    assert run.files == (tmp_path / "t.npz",) and np.load(run.files[0])["pos"].shape == (200, 3, 2)
    assert _children() <= before


@pytest.mark.processes
@pytest.mark.timeout(180)
def test_a_call_from_inside_a_running_event_loop_runs(tmp_path):
    async def notebook_cell() -> evomas.Run:
        return evomas.swarm(robots=2, ticks=50, until_converged=False, clock="lockstep", record=False,
                            recordings=tmp_path, progress=False)

    run = asyncio.run(notebook_cell())
    assert run.summary["ticks"] == 50 and run.recording is None


@pytest.mark.processes
@pytest.mark.timeout(180)
def test_an_interrupted_call_stops_every_process_and_leaves_a_readable_recording(tmp_path, monkeypatch):
    rec, before = tmp_path / "rec", _children()
    monkeypatch.setattr(interrupts, "_received", [])  # whatever handler this process has, the note is its own

    def interrupt_once_recording() -> None:
        end = time.monotonic() + 120
        while time.monotonic() < end and not list(rec.glob("*/*.rrd")):
            time.sleep(0.1)
        time.sleep(2.0)
        os.kill(os.getpid(), signal.SIGINT)

    threading.Thread(target=interrupt_once_recording, daemon=True).start()
    with pytest.raises(KeyboardInterrupt):
        evomas.swarm(robots=3, ticks=1_000_000, until_converged=False, recordings=rec, progress=False)
    assert _children() <= before
    assert not interrupts.received()  # delivered: a later check does not raise it again
    [recording] = list(rec.glob("*.rrd"))
    first, last = summarise(recording).tick_range
    assert first == 0 and last > 0
    assert [p for p in rec.iterdir() if p.is_dir()] == []  # its parts merged, its folder gone
    assert Path(recording).with_suffix(".toml").is_file()
