"""The floor of a warm start: open a client session to the run's router, put one message on
this actor's own ``act`` key, close and end (``bench_launch.floor_ms`` forks it).

Usage: ``python bench/floor_put.py RUN NAME LOCATOR`` with the password in ``EVOMAS_PASSWORD``.
"""

from __future__ import annotations

import os
import sys

from evomas.bus.keys import Keys
from evomas.bus.routing.config import Endpoint
from evomas.bus.session import PASSWORD_ENV, ProcessContext


def main() -> None:
    run, name, locator = sys.argv[1:4]
    ctx = ProcessContext(run, name, Endpoint(locator), os.environ[PASSWORD_ENV])
    session = ctx.open_session()
    session.put(Keys(run).act(name), b"up")
    session.close()


if __name__ == "__main__":
    main()
