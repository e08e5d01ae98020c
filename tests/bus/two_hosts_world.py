"""The first host of the two-host test (``test_two_hosts.py``), run inside its network namespace:
the router on ``tls/ADDRESS:PORT``, the world and robot/0; robot/1 and robot/2 are expected
from the other host. Prints one JSON line: the run's summary and the supervisor's events."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from evomas.bus.routing.config import Endpoint
from evomas.experiments.runner import RunOptions, run_experiment
from tests.experiments.swarm.test_swarm_actors import swarm_specs

SEED = 13


def main(run: str, recordings: str, listen: str, ticks: int, trace: str) -> None:
    topology, world, robots = swarm_specs(3, SEED, ticks, trace=Path(trace))
    result = run_experiment("swarm", topology, world, robots[:1], RunOptions(recordings=Path(recordings), record=False,
                                                                             progress=False,
                                                                             listen=Endpoint.parse(listen), run=run))
    events = [{"time": e.time, "name": e.name, "kind": e.kind} for e in result.events]
    print(json.dumps({"summary": result.summary, "events": events}, default=str), flush=True)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4]), sys.argv[5])
