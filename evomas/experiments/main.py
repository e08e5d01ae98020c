"""The ``evomas`` command's entry point.

Ctrl-C and SIGTERM are held from its first moment, so that one that comes while the command
line's modules import still ends it with its one line and exit code 130
(:mod:`evomas.bus.interrupts`). Once the command has returned, everything it started is stopped and
closed, and the process ends at once (``os._exit``): the interpreter's own shutdown after it,
joining the libraries' threads, took long enough for a late signal to end the process by its
default action instead, and once never ended.
"""

from __future__ import annotations

import os
import sys
import time
from typing import NoReturn


def main() -> NoReturn:
    began = time.monotonic()
    from evomas.bus import interrupts

    interrupts.defer()
    from evomas.experiments import cli, runner

    runner.COMMAND_BEGAN.append(began)  # the first run's launch time counts from here

    code = cli.main()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


if __name__ == "__main__":
    main()
