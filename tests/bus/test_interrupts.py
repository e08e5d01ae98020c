"""SIGTERM and Ctrl-C are not lost: not in a finaliser, not while the command imports, not in a
cleanup (pure: one Python process each, no bus)."""

import subprocess
import sys

import pytest

HEAD = "import os, signal\nfrom evomas.bus import interrupts\n"
CHECK = "try:\n    interrupts.check()\nexcept KeyboardInterrupt:\n    print('stopped')\n"
LOSE_ONE = """interrupts.install()
class Finalised:
    def __del__(self):  # the handler runs here, and its exception is dropped
        os.kill(os.getpid(), signal.{sig})
        sum(range(100_000))
Finalised()
print("went on", interrupts.received())
"""
DEFERRED = "interrupts.defer()\nos.kill(os.getpid(), signal.SIGTERM)\nprint('noted', interrupts.received())\n" \
    "interrupts.install()\n"
HELD = "interrupts.install()\nwith interrupts.held():\n    os.kill(os.getpid(), signal.SIGTERM)\n" \
    "    sum(range(100_000))\n    print('not cut short')\n"


def _lines(body: str) -> tuple[list[str], str]:
    done = subprocess.run([sys.executable, "-c", HEAD + body + CHECK], capture_output=True, text=True, timeout=30)
    return done.stdout.splitlines(), done.stderr


@pytest.mark.parametrize("sig", ["SIGTERM", "SIGINT"])
def test_an_interrupt_dropped_in_a_finaliser_is_raised_again_at_the_next_check(sig):
    lines, err = _lines(LOSE_ONE.format(sig=sig))
    assert lines == ["went on True", "stopped"], err
    assert "Exception ignored" in err  # the loss is real: CPython dropped the first one


def test_no_interrupt_no_raise():
    assert _lines("interrupts.install()\nprint(interrupts.received())\n")[0] == ["False"]


def test_while_deferred_an_interrupt_is_noted_and_raised_at_the_first_check():
    lines, err = _lines(DEFERRED)
    assert lines == ["noted True", "stopped"], err


def test_inside_a_held_block_an_interrupt_is_noted_and_raised_after_it():
    lines, err = _lines(HELD)
    assert lines == ["not cut short", "stopped"], err
