"""The ``evomas`` command's entry point: Ctrl-C and SIGTERM are held from its first moment, so
that one that comes while the command line's modules import still ends it with its one line and
exit code 130 (:mod:`bus.interrupts`)."""

from __future__ import annotations


def main() -> int:
    from bus import interrupts

    interrupts.defer()
    from experiments import cli

    return cli.main()
