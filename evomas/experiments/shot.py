"""``evomas shot``: a PNG of a recording at a tick, rendered without a display.

rerun's headless viewer (``rerun.experimental.ViewerClient.spawn(headless=True)``) opens the
recording with the blueprint its world sent, the time cursor goes to the tick, and the
viewer saves one of the blueprint's views (``--view NAME``) or the whole window. It renders
through Vulkan, in software on a machine without a GPU: Debian's ``mesa-vulkan-drivers``
(lavapipe) is enough, and without any Vulkan driver the command says so in one line. The
viewer's own log goes to ``OUT.log`` next to the picture, not to the terminal.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import socket
import sys
from collections.abc import Iterator
from pathlib import Path

from evomas.experiments.args import UsageError

ICD_FOLDERS = (Path("/usr/share/vulkan/icd.d"), Path("/etc/vulkan/icd.d"))
TIMELINE = "tick"
SETTLE_TRIES = 20  # renders compared until two in a row are the same


def rasteriser_found() -> bool:
    """True if a Vulkan driver is installed (a Khronos loader manifest, or ``VK_ICD_FILENAMES``)."""
    return bool(os.environ.get("VK_ICD_FILENAMES")) or any(
        folder.is_dir() and any(folder.glob("*.json")) for folder in ICD_FOLDERS)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def _output_to(path: Path) -> Iterator[None]:
    """File descriptors 1 and 2 sent to ``path`` while the viewer is spawned (it inherits them)."""
    saved = [os.dup(1), os.dup(2)]
    with path.open("ab") as log:
        os.dup2(log.fileno(), 1)
        os.dup2(log.fileno(), 2)
    try:
        yield
    finally:
        for fd, copy in zip((1, 2), saved, strict=True):
            os.dup2(copy, fd)
            os.close(copy)


@contextlib.contextmanager
def headless_viewer(log: Path) -> Iterator:
    """A headless rerun viewer on a free port, quit on exit."""
    from rerun.experimental import ViewerClient

    beside = Path(sys.executable).with_name("rerun")  # the venv's viewer, even when its bin is not on PATH
    with _output_to(log):
        client = ViewerClient.spawn(headless=True, port=_free_port(), hide_welcome_screen=True,
                                    executable_path=str(beside) if beside.exists() else None)
    try:
        yield client
    finally:
        client.quit()


def _tick_range(state) -> tuple[int, int]:
    timelines = {t.name: t for r in state.recordings for t in r.timelines}
    if TIMELINE not in timelines:
        raise UsageError(f"the recording has no {TIMELINE!r} timeline (found: {', '.join(timelines) or 'none'})")
    return int(timelines[TIMELINE].start), int(timelines[TIMELINE].end)


def _view_id(state, name: str | None) -> str | None:
    if name is None:
        return None
    ids = {v.name: v.view_id for v in state.views}
    if name not in ids:
        raise UsageError(f"no view {name!r} in this recording's blueprint (views: {', '.join(sorted(ids))})")
    return str(ids[name])


def settled(client, view_id: str | None) -> bytes:
    """A PNG of the view once the viewer has drawn everything: it fetches the tick's data on
    demand and frames the view over the next frames, with nothing to wait on but its output,
    so renders are taken until two in a row are the same."""
    previous = client.take_screenshot(view_id)
    for _ in range(SETTLE_TRIES):
        current = client.take_screenshot(view_id)
        if current == previous:
            return current
        previous = current
    return previous


def _render(client, recording: Path, tick: int | None, view: str | None) -> tuple[bytes, int]:
    """One recording opened in ``client`` at ``tick`` (default: its last): the PNG and the tick."""
    client.open(str(recording.resolve()))
    state = client.get_state()
    first, last = _tick_range(state)
    tick = last if tick is None else tick
    if not first <= tick <= last:
        raise UsageError(f"--tick {tick} is outside the ticks {first}-{last} of {recording}")
    view_id = _view_id(state, view)
    client.set_time(TIMELINE, sequence=tick, play_state="paused")
    png = settled(client, view_id)
    client.close("all")
    return png, tick


def shot(recordings: list[Path], out: Path, tick: int | None = None, view: str | None = None,
         titles: list[str] | None = None) -> list[int]:
    """Save ``recordings`` at ``tick`` (default: each one's last) as ``out``, side by side if
    there are several (with ``titles`` above them); returns the ticks shown."""
    if not rasteriser_found():
        raise UsageError("no Vulkan driver found for the headless viewer: install a software one, "
                         "e.g. `apt-get install mesa-vulkan-drivers`")
    if titles is not None and len(titles) != len(recordings):
        raise UsageError(f"--titles gives {len(titles)} titles for {len(recordings)} recordings")
    out.parent.mkdir(parents=True, exist_ok=True)
    with headless_viewer(out.with_suffix(".log")) as client:
        shots = [_render(client, r, tick, view) for r in recordings]
    if len(shots) == 1 and titles is None:
        out.write_bytes(shots[0][0])
    else:
        _side_by_side([png for png, _ in shots], titles or [r.stem for r in recordings], out)
    return [t for _, t in shots]


def _side_by_side(pngs: list[bytes], titles: list[str], out: Path) -> None:
    """The pictures in one row, each under its title, as one PNG."""
    import io

    from evomas.experiments.outputs import pyplot

    plt = pyplot()
    images = [plt.imread(io.BytesIO(png), format="png") for png in pngs]
    height = max(i.shape[0] for i in images) / 100
    fig, axes = plt.subplots(1, len(images), figsize=(sum(i.shape[1] for i in images) / 100, height + 0.4),
                             squeeze=False, facecolor="black")
    for ax, image, title in zip(axes[0], images, titles, strict=True):
        ax.imshow(image)
        ax.set_title(title, color="white", fontsize=14)
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(out, dpi=100, facecolor="black")
    plt.close(fig)


def cmd_shot(ns: argparse.Namespace) -> int:
    missing = [f for f in ns.files if not f.is_file()]
    if missing:
        raise UsageError(f"no such recording: {missing[0]}")
    titles = ns.titles.split(",") if ns.titles else None
    ticks = shot(ns.files, ns.out, ns.tick, ns.view, titles)
    shown = ", ".join(map(str, ticks))
    print(f"wrote {ns.out} ({ns.view or 'the whole viewer'} at tick {shown})")
    return 0


def add_parser(sub) -> None:
    p = sub.add_parser("shot", help="save a PNG of recordings at a tick (no display needed)")
    p.add_argument("files", type=Path, nargs="+", help="merged recordings (several: side by side)")
    p.add_argument("out", type=Path, help="the PNG to write")
    p.add_argument("--tick", type=int, help="the tick to show (default: each recording's last)")
    p.add_argument("--view", help="one view of the blueprint by its name, e.g. arena or body (default: all)")
    p.add_argument("--titles", help="comma-separated titles above the pictures (default: the run ids if several)")
    p.set_defaults(func=cmd_shot)
