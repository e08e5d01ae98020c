"""Real recordings opened in rerun's headless viewer: the blueprints' views, and screenshots
that show what the recording says (robots where the trace has them)."""

from __future__ import annotations

import io

import numpy as np
import pytest

from evomas.experiments import cli
from evomas.experiments.outputs import pyplot
from evomas.experiments.shot import headless_viewer, rasteriser_found, shot
from evomas.world.blueprints import ARENA_MARGIN
from evomas.world.swarm.arena import ArenaParams

pytestmark = [pytest.mark.processes, pytest.mark.timeout(300),
              pytest.mark.skipif(not rasteriser_found(), reason="no Vulkan driver for the headless viewer "
                                 "(apt-get install mesa-vulkan-drivers; .ci/run installs it)")]


def _image(path) -> np.ndarray:
    """(H, W, 3) uint8 pixels of a PNG."""
    rgba = pyplot().imread(io.BytesIO(path.read_bytes()), format="png")
    return (rgba[..., :3] * 255).round().astype(np.uint8)


def _views(recording, tmp_path) -> set[str]:
    with headless_viewer(tmp_path / "viewer.log") as client:
        client.open(str(recording))
        return {v.name for v in client.get_state().views}


def _coloured(pixels: np.ndarray) -> np.ndarray:
    """Pixels of a saturated colour (a robot's; walls, grid and text are grey)."""
    p = pixels.astype(int)
    return (p.max(axis=-1) - p.min(axis=-1)) > 80


def test_a_swarm_screenshot_shows_the_robots_where_the_trace_has_them(tmp_path):
    ticks = 600
    assert cli.main(["swarm", "--robots", "4", "--seed", "11", "--ticks", str(ticks), "--no-progress",
                     "--recordings", str(tmp_path), "--trace", str(tmp_path / "t.npz")]) == 0
    recording = next(tmp_path.glob("swarm-*.rrd"))
    assert {"arena", "explored (white: visited)", "events"} <= _views(recording, tmp_path)
    out = tmp_path / "arena.png"
    (shown,) = shot([recording], out, view="arena")
    image = _image(out)
    assert image.std() > 10 and len(np.unique(image.reshape(-1, 3), axis=0)) > 50, "the screenshot is blank"
    # The view is framed on the walls (VisualBounds2D), aspect kept, centred; rerun's 2D y grows downwards.
    p, (h, w) = ArenaParams(), image.shape[:2]
    span = np.array([p.width, p.height]) + 2 * ARENA_MARGIN
    scale = min(w / span[0], h / span[1])
    offset = (np.array([w, h]) - scale * span) / 2
    pos = np.load(tmp_path / "t.npz")["pos"][min(shown, ticks - 1)]
    pixels = offset + scale * (pos + ARENA_MARGIN)
    coloured = _coloured(image)
    for x, y in pixels.round().astype(int):
        assert coloured[y - 3:y + 4, x - 3:x + 4].mean() > 0.5, f"no robot drawn at pixel ({x}, {y})"
    # and not everywhere: the robots' discs cover a small part of the arena
    assert coloured.mean() < 0.05


def test_a_humanoid_screenshot_shows_the_body(tmp_path):
    assert cli.main(["humanoid", "reach", "--ticks", "60", "--no-progress", "--recordings", str(tmp_path)]) == 0
    recording = next(tmp_path.glob("humanoid-*.rrd"))
    assert {"body", "distance to target (m)", "COM margin (m) and gamma", "events"} <= _views(recording, tmp_path)
    out = tmp_path / "body.png"
    shot([recording], out, tick=30, view="body")
    image = _image(out)
    links = (image.min(axis=-1) > 150) & (_coloured(image) == 0)  # the light grey links and joints
    assert links.mean() > 0.001, "no body drawn"
    assert image.std() > 10


def test_several_recordings_are_put_side_by_side_under_their_titles(tmp_path):
    assert cli.main(["humanoid", "reach", "--ticks", "20", "--no-progress", "--recordings", str(tmp_path)]) == 0
    recording = next(tmp_path.glob("humanoid-*.rrd"))
    shot([recording], tmp_path / "one.png", view="body")
    shot([recording, recording], tmp_path / "two.png", view="body", titles=["a", "b"])
    one, two = _image(tmp_path / "one.png"), _image(tmp_path / "two.png")
    assert two.shape[1] > 1.8 * one.shape[1]


def test_shot_refuses_an_unknown_view_and_a_tick_out_of_range(tmp_path, capsys):
    assert cli.main(["humanoid", "reach", "--ticks", "20", "--no-progress", "--recordings", str(tmp_path)]) == 0
    recording = next(tmp_path.glob("humanoid-*.rrd"))
    for extra, said in ((["--view", "nope"], "no view 'nope'"), (["--tick", "99999"], "outside the ticks")):
        with pytest.raises(SystemExit) as exit_:
            cli.main(["shot", str(recording), str(tmp_path / "x.png"), *extra])
        assert exit_.value.code == 2 and said in capsys.readouterr().err
    assert not (tmp_path / "x.png").exists()
