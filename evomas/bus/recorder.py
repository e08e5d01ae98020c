"""Recording to rerun, and merging, verifying and summarising recordings.

Every process of a run records through one :class:`Recorder`: a rerun
``RecordingStream`` saved to ``recordings/<run>/<process>.rrd``, application id
``evomas``, recording id = the run id, so that the parts merge into one recording.
Data are stamped with the message's tick (timeline ``tick``), not wall time, like rerun's
ROS bridge. Arrays are copied before logging (rerun keeps references to numpy buffers).
A disabled recorder accepts every call and writes nothing.
"""

from __future__ import annotations

import contextlib
import subprocess
import sys
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    import rerun as rr

APPLICATION_ID = "evomas"
TIMELINE = "tick"


def part_path(recordings: Path, run: str, process: str) -> Path:
    """``recordings/<run>/<process>.rrd`` with ``/`` in the process name made ``-``."""
    return Path(recordings) / run / f"{process.replace('/', '-')}.rrd"


def _copied(value: Any) -> Any:
    return np.array(value, copy=True) if isinstance(value, np.ndarray) else value


def _rr():
    """rerun, imported on first use: a process that records nothing (robots, joints) never pays
    its import, a large share of a process's start-up when 33 processes start on two cores."""
    import rerun

    return rerun


_ABANDONED: list = []  # viewers' streams, closed with the process (an actor's ends with ``os._exit``)


class Recorder:
    """One process's rerun stream; ``enabled=False`` makes every method a no-op.

    With ``viewer`` (a rerun gRPC url, ``rerun+http://HOST:PORT/proxy``) a second stream of
    the same recording goes there: the file has a stream of its own, flushed in full at the
    end, while the viewer's is given ``VIEWER_FLUSH_S`` and then dropped, so a slow, gone or
    never-started viewer cannot stall the run or cut its file short.
    """

    VIEWER_FLUSH_S = 2.0

    def __init__(self, run: str, process: str, recordings: Path | None, enabled: bool = True,
                 viewer: str | None = None):
        self.enabled = enabled and recordings is not None
        self.path = part_path(recordings, run, process) if self.enabled else None
        self._stream: rr.RecordingStream | None = None
        self._live: rr.RecordingStream | None = None
        self._streams: tuple[rr.RecordingStream, ...] = ()  # every stream a log goes to (none: disabled)
        if self.enabled:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            rr = _rr()
            self._stream = rr.RecordingStream(application_id=APPLICATION_ID, recording_id=run)
            self._stream.save(str(self.path))
            if viewer:
                self._live = rr.RecordingStream(application_id=APPLICATION_ID, recording_id=run)
                self._live.connect_grpc(viewer)
            self._streams = tuple(s for s in (self._stream, self._live) if s is not None)

    def log(self, tick: int, entity: str, archetype: Any, static: bool = False) -> None:
        """Log one archetype at ``tick`` (or as static, for styling and the arena)."""
        for stream in self._streams:
            if not static:
                stream.set_time(TIMELINE, sequence=int(tick))
            stream.log(entity, archetype, static=static)

    def blueprint(self, blueprint: Any) -> None:
        """Send the recording's default views (a ``rerun.blueprint.Blueprint``)."""
        for stream in self._streams:
            stream.send_blueprint(blueprint)

    def send_columns(self, entity: str, ticks: np.ndarray, columns: Any) -> None:
        """Batched send of many ticks at once (``columns`` from ``Archetype.columns``)."""
        for stream in self._streams:
            index = _rr().TimeColumn(TIMELINE, sequence=np.array(ticks, dtype=np.int64, copy=True))
            stream.send_columns(entity, indexes=[index], columns=columns)

    def text(self, tick: int, entity: str, message: str, level: str = "INFO") -> None:
        """A text-log line (events: crossovers, mutations, kills)."""
        if self._streams:
            self.log(tick, entity, _rr().TextLog(message, level=level))

    def close(self) -> None:
        """Flush and write the file's footer, then give the viewer its ``VIEWER_FLUSH_S``;
        safe to call twice. The file comes first: a process asked to stop has a few seconds
        before it is killed, and a viewer that went away takes all of them."""
        self._streams = ()
        if self._stream is not None:
            self._stream.flush()
            self._stream.disconnect()
            self._stream = None
        if self._live is not None:
            with contextlib.suppress(Exception):  # a viewer that cannot take it all loses the rest
                self._live.flush(timeout_sec=self.VIEWER_FLUSH_S)
            _ABANDONED.append(self._live)  # dropped, a stream waits seconds more for a gone viewer
            self._live = None


def _rerun(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "rerun_cli", *args], capture_output=True,
                          text=True, timeout=timeout)


def merge(parts: list[Path], out: Path) -> Path:
    """Merge per-process parts (a killed process's part has no footer; merge repairs it)."""
    done = _rerun("rrd", "merge", "--continue-on-error", *map(str, parts), "-o", str(out))
    if done.returncode != 0 or not out.exists():
        raise RuntimeError(f"rerun rrd merge failed: {done.stderr.strip()[-400:]}")
    return out


def verify(path: Path) -> None:
    """Raise RuntimeError unless ``rerun rrd verify`` accepts ``path``."""
    done = _rerun("rrd", "verify", str(path))
    if done.returncode != 0:
        raise RuntimeError(f"rerun rrd verify failed on {path}: {done.stderr.strip()[-400:]}")


@dataclass
class Summary:
    """What :func:`summarise` found in a recording."""

    application_id: str
    recording_id: str
    entities: Counter = field(default_factory=Counter)
    timelines: set[str] = field(default_factory=set)
    tick_range: tuple[int, int] | None = None
    views: list[tuple[str, str]] = field(default_factory=list)  # (kind, name) of the blueprint's views

    def lines(self) -> list[str]:
        first, last = self.tick_range if self.tick_range else ("-", "-")
        out = [f"application: {self.application_id}", f"recording: {self.recording_id}",
               f"views: {'; '.join(f'{name} ({kind})' for kind, name in self.views) or '- (automatic layout)'}",
               f"timelines: {', '.join(sorted(self.timelines)) or '-'}",
               f"ticks: {first} .. {last}", f"entities: {len(self.entities)}"]
        out += [f"  {path}  rows={n}" for path, n in sorted(self.entities.items())]
        return out


def _tick_bounds(chunk: Any) -> tuple[int, int] | None:
    batch = chunk.to_record_batch()
    if TIMELINE not in batch.schema.names:
        return None
    ticks = [t for t in batch.column(TIMELINE).to_pylist() if t is not None]
    return (min(ticks), max(ticks)) if ticks else None


def summarise(path: Path) -> Summary:
    """Entities (with row counts), timelines and tick range of an ``.rrd``, without a viewer."""
    from rerun.chunk import RrdReader

    reader = RrdReader(str(path))
    entry = reader.recordings()[0]
    summary = Summary(entry.application_id, entry.recording_id)
    lo, hi = None, None
    for chunk in reader.store().stream():
        if chunk.entity_path.startswith("/__"):
            continue
        summary.entities[chunk.entity_path] += chunk.num_rows
        summary.timelines.update(chunk.timeline_names)
        bounds = _tick_bounds(chunk)
        if bounds:
            lo = bounds[0] if lo is None else min(lo, bounds[0])
            hi = bounds[1] if hi is None else max(hi, bounds[1])
    summary.tick_range = (lo, hi) if lo is not None else None
    summary.views = _views(reader)
    return summary


def read_texts(path: Path, entity: str = "/events") -> list[str]:
    """The text-log lines of ``entity`` in an ``.rrd``, in the order they were logged."""
    from rerun.chunk import RrdReader

    out: list[str] = []
    for chunk in RrdReader(str(path)).store().stream():
        if chunk.entity_path == entity:
            batch = chunk.to_record_batch()
            for name in (c for c in batch.schema.names if c.endswith(":text")):
                out += [v for row in batch.column(name).to_pylist() for v in (row or [])]
    return out


def _views(reader: Any) -> list[tuple[str, str]]:
    """(kind, name) of every view in the recording's blueprint, in the order they were sent."""
    out = []
    for entry in reader.blueprints()[:1]:
        for chunk in reader.store(store=entry).stream():
            batch = chunk.to_record_batch()
            names = [c for c in batch.schema.names if c.endswith("display_name")]
            kinds = [c for c in batch.schema.names if c.endswith("class_identifier")]
            if chunk.entity_path.startswith("/view/") and names and kinds:
                out.append((batch.column(kinds[0]).to_pylist()[0][0], batch.column(names[0]).to_pylist()[0][0]))
    return out
