"""A SIGTERM or Ctrl-C whose handler ran inside a finaliser is not lost (pure: one Python
process, no bus)."""

import subprocess
import sys

import pytest

LOSE_ONE = """
import os, signal
from bus import interrupts
interrupts.install()
class Finalised:
    def __del__(self):  # the handler runs here, and its exception is dropped
        os.kill(os.getpid(), signal.{sig})
        sum(range(100_000))
Finalised()
print("went on", interrupts.received())
try:
    interrupts.check()
except KeyboardInterrupt:
    print("stopped")
"""


@pytest.mark.parametrize("sig", ["SIGTERM", "SIGINT"])
def test_an_interrupt_dropped_in_a_finaliser_is_raised_again_at_the_next_check(sig):
    done = subprocess.run([sys.executable, "-c", LOSE_ONE.format(sig=sig)], capture_output=True, text=True,
                          timeout=30)
    assert done.stdout.split("\n")[:2] == ["went on True", "stopped"], done.stderr
    assert "Exception ignored" in done.stderr  # the loss is real: CPython dropped the first one


def test_no_interrupt_no_raise():
    done = subprocess.run([sys.executable, "-c", "from bus import interrupts; interrupts.install(); "
                           "interrupts.check(); print(interrupts.received())"],
                          capture_output=True, text=True, timeout=30)
    assert done.stdout.strip() == "False", done.stderr


def test_while_deferred_an_interrupt_is_noted_and_raised_at_the_first_check():
    script = ("import os, signal\nfrom bus import interrupts\ninterrupts.defer()\n"
              "os.kill(os.getpid(), signal.SIGTERM)\nprint('noted', interrupts.received())\ninterrupts.install()\n"
              "try:\n    interrupts.check()\nexcept KeyboardInterrupt:\n    print('stopped')\n")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=30)
    assert done.stdout.split("\n")[:2] == ["noted True", "stopped"], done.stderr


def test_inside_a_held_block_an_interrupt_is_noted_and_raised_after_it():
    script = ("import os, signal\nfrom bus import interrupts\ninterrupts.install()\nwith interrupts.held():\n"
              "    os.kill(os.getpid(), signal.SIGTERM)\n    sum(range(100_000))\n    print('not cut short')\n"
              "try:\n    interrupts.check()\nexcept KeyboardInterrupt:\n    print('stopped')\n")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=30)
    assert done.stdout.split("\n")[:2] == ["not cut short", "stopped"], done.stderr
