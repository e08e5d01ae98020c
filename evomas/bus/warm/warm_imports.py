"""What the warm parent imports and loads, and what it refuses itself (:mod:`evomas.bus.warm.warm_parent`).

A :class:`Plan` is the JSON a parent is started with (or given by its first request):
``modules`` to import and ``warmers``, each ``[[modules whose processes use it],
"module:function"]``, a function that loads compiled cores. The parent works through it
between requests (:meth:`Plan.step`), and before forking a process runs the warm-ups of that
process's module (:meth:`Plan.warm_for`). It imports only code the digest covers (the project's
and the plugins'), and never a module whose import starts threads (:data:`THREADED`): such a
module is *threaded*, served by a spare.
"""

from __future__ import annotations

import importlib
import importlib.util
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from evomas.bus.warm.warm_digest import covered_folders

THREADED = ("rerun", "rerun_bindings", "pyarrow")  # top-level packages whose import starts threads

Warmer = tuple[tuple[str, ...], Callable[[], Any]]  # (modules whose processes use it, the function)


class ThreadedImport(ImportError):
    """An import the warm parent refuses itself: it would start threads."""


class _RefuseThreaded:
    """A meta-path finder that refuses :data:`THREADED` packages (in the parent only)."""

    @staticmethod
    def find_spec(name: str, path: Any = None, target: Any = None) -> None:
        if name.partition(".")[0] in THREADED:
            raise ThreadedImport(f"{name} starts threads: not imported by the warm parent", name=name)


def refuse_threaded() -> None:
    """From now on, importing a :data:`THREADED` package raises :class:`ThreadedImport`."""
    sys.meta_path.insert(0, _RefuseThreaded())


def allow_threaded() -> None:
    """Undo :func:`refuse_threaded` (in a forked child)."""
    sys.meta_path[:] = [f for f in sys.meta_path if not isinstance(f, _RefuseThreaded)]


class Plan:
    """The parent's imports and warm-ups, and the modules found threaded."""

    def __init__(self, text: str = "") -> None:
        self.text = text
        self.preload: list[str] = []
        self.warmers: list[Warmer] | None = None  # None: not read yet
        self.threaded: list[str] = []  # modules served by a spare

    def adopt(self, text: str) -> None:
        """A parent started without a plan takes the first one a request brings."""
        if not self.text and text:
            self.text, self.warmers = text, None

    def pending(self) -> bool:
        """Whether anything of the plan is still to be read, imported or run."""
        return self.warmers is None or bool(self.preload or self.warmers)

    def step(self) -> str:
        """Do the plan's next thing: read it, import a module or run a warm-up; what it did."""
        if self.warmers is None:
            self._read()
            return "reading its plan"
        if self.preload:
            module = self.preload.pop(0)
            self.learn(module)
            return f"importing {module}"
        return self._warm(self.warmers.pop(0))

    def warm_for(self, target: str) -> str:
        """Run the warm-ups that ``target``'s processes use (every one, for a module the plan
        does not name); what it did."""
        if self.warmers is None:
            self._read()
        named = any(target in users for users, _ in self.warmers)
        done = [self._warm(w) for w in list(self.warmers) if target in w[0] or not named]
        self.warmers = [w for w in self.warmers if not (target in w[0] or not named)]
        return ", ".join(done) or f"nothing to load for {target}"

    def learn(self, module: str) -> bool:
        """Import ``module`` here if the digest covers it and it starts no thread; whether the
        parent has it. A threaded module is noted (:attr:`threaded`)."""
        if module in sys.modules:
            return True
        if module in self.threaded or not _covered(module):
            return False
        try:
            imported = importlib.import_module(module)
        except ThreadedImport:
            self.threaded.append(module)
            return False
        except Exception as err:  # the child imports it again and fails as a fresh process would
            print(f"warm parent: {module} did not import here: {err!r}", file=sys.stderr, flush=True)
            return False
        for more in getattr(imported, "WARM_IMPORTS", ()):  # what its main() imports when it runs
            self.learn(more)
        return True

    def _read(self) -> None:
        self.warmers = []
        try:
            plan = json.loads(self.text or "{}")
            warmers = [(tuple(users), _function(ref)) for users, ref in plan.get("warmers", [])]
        except Exception as err:  # served without it: each child loads what it needs
            print(f"warm parent: its plan failed: {err!r}", file=sys.stderr, flush=True)
            return
        self.preload += [m for m in plan.get("modules", []) if m not in self.preload]
        self.warmers = warmers

    @staticmethod
    def _warm(warmer: Warmer) -> str:
        fn = warmer[1]
        try:
            fn()
        except Exception as err:
            print(f"warm parent: {fn} failed: {err!r}", file=sys.stderr, flush=True)
        return f"running {getattr(fn, '__qualname__', fn)}"


def _function(ref: str) -> Callable[[], Any]:
    """The function ``module:qualified.name``, imported."""
    module, _, name = ref.partition(":")
    fn: Any = importlib.import_module(module)
    for part in name.split("."):
        fn = getattr(fn, part)
    return fn


def _covered(module: str) -> bool:
    """Whether ``module`` lives in the code the digest covers (only that the parent imports)."""
    try:
        spec = importlib.util.find_spec(module)
    except (ImportError, ValueError):
        return False
    if spec is None or not spec.origin:
        return False
    origin = Path(spec.origin).resolve()
    return any(origin == f or f in origin.parents for f in covered_folders())
