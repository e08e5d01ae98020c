"""``evomas.agents.jit.compiled_entry``: the compiled code called without numba's dispatcher."""

import os
import subprocess
import sys

import numpy as np
import pytest

from evomas.agents.jit import compiled_entry, njit


@njit(cache=False)
def _scaled_sum(buf, values, scale):
    total = 0.0
    for i in range(len(buf)):
        total += buf[i]
    for v in values:
        total += v.sum()
    return total * scale


def test_the_entry_computes_what_the_dispatcher_does():
    values = (np.arange(3.0), np.ones(2))
    entry = compiled_entry(_scaled_sum, b"", values, 2)
    assert entry is not _scaled_sum
    for payload in (b"", b"\x01\x02", bytes(range(200))):
        assert entry(payload, values, 3) == _scaled_sum(payload, values, 3) == (sum(payload) + 5.0) * 3


@pytest.mark.processes
def test_without_the_jit_the_entry_is_the_function_itself():
    code = ("from evomas.agents.jit import compiled_entry, njit\n"
            "f = njit(lambda x: x + 1)\n"
            "assert compiled_entry(f, 1) is f and f(1) == 2\n")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60, env={**os.environ, "NUMBA_DISABLE_JIT": "1"})
