"""Bytes of a message as a sender that skips the checks would write them: for the tests that
hand the decoder what it must refuse (a built body refuses it where it is made)."""

from __future__ import annotations

from typing import Any

import msgpack
import numpy as np


def unchecked_bytes(run: str, tick: Any, type_: str, **body: Any) -> bytes:
    """The codec's layout (arrays as ``[dtype, shape, bytes]``) with no check of any value."""
    def wire(value: Any) -> Any:
        if isinstance(value, np.ndarray):
            return [value.dtype.name, list(value.shape), np.ascontiguousarray(value).tobytes()]
        return value.item() if isinstance(value, np.generic) else value
    return msgpack.packb({"v": 1, "run": run, "tick": tick, "type": type_,
                          "body": {name: wire(value) for name, value in body.items()}}, use_bin_type=True)
