"""The docs a user reads: no development history in the product, links that resolve, a README
of a newcomer's length, and a tutorial whose commands run as written."""

from __future__ import annotations

import os
import re
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.conftest import group_alive

ROOT = Path(__file__).resolve().parents[1]
HISTORY = re.compile(r"\b(sessions? [0-9]|issues? #?[0-9]|issue #[0-9])", re.IGNORECASE)
SCANNED = ("README.md", "docs", "agents", "bus", "world", "experiments", "bench", "tests", "pyproject.toml")
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")


def _files() -> list[Path]:
    out = []
    for name in SCANNED:
        path = ROOT / name
        out += [path] if path.is_file() else [p for p in path.rglob("*") if p.suffix in (".py", ".md", ".toml")
                                                 and "__pycache__" not in p.parts]
    return out


def test_nothing_a_user_reads_names_a_session_or_an_issue():
    found = [f"{p.relative_to(ROOT)}:{n}: {line.strip()}" for p in _files()
             for n, line in enumerate(p.read_text().splitlines(), 1) if HISTORY.search(line)]
    assert not found, "development history belongs in CHANGELOG.md and commits:\n" + "\n".join(found)


def _anchor(heading: str) -> str:
    """GitHub's anchor of a markdown heading."""
    text = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return text.replace(" ", "-")


def _anchors(path: Path) -> set[str]:
    return {_anchor(line.lstrip("#")) for line in path.read_text().splitlines() if line.startswith("#")}


def _links(path: Path) -> list[str]:
    text = re.sub(r"`[^`\n]*`", "", re.sub(r"```.*?```", "", path.read_text(), flags=re.DOTALL))
    return [t for t in LINK.findall(text) if not re.match(r"[a-z]+://", t)]


def test_every_link_of_the_readme_and_the_docs_resolves():
    broken = []
    for page in [ROOT / "README.md", ROOT / "CHANGELOG.md", *sorted((ROOT / "docs").rglob("*.md"))]:
        for target in _links(page):
            file, _, anchor = target.partition("#")
            dest = (page.parent / file).resolve() if file else page
            if not dest.exists():
                broken.append(f"{page.relative_to(ROOT)}: {target} (no such file)")
            elif anchor and dest.suffix == ".md" and anchor not in _anchors(dest):
                broken.append(f"{page.relative_to(ROOT)}: {target} (no such heading)")
    assert not broken, "\n".join(broken)


def test_a_link_to_a_missing_heading_is_seen(tmp_path):
    page = tmp_path / "a.md"
    page.write_text("# Commands by task\n[x](#commands-by-task) [y](#no-such-heading) `[z](#in-code)`\n")
    assert _anchors(page) == {"commands-by-task"}
    assert [t for t in _links(page) if t.lstrip("#") not in _anchors(page)] == ["#no-such-heading"]


def test_the_readme_is_a_newcomers_length():
    assert len((ROOT / "README.md").read_text().splitlines()) < 220


def tutorial_commands() -> list[str]:
    """The ``$ `` lines of the tutorial's console blocks, except installing and activating."""
    blocks = re.findall(r"```console\n(.*?)```", (ROOT / "docs" / "tutorial.md").read_text(), flags=re.DOTALL)
    lines = [line[2:] for block in blocks for line in block.splitlines() if line.startswith("$ ")]
    return [c for c in lines if "venv" not in c]


def test_the_tutorial_has_the_commands_it_promises():
    commands = " ".join(tutorial_commands())
    for verb in ("swarm", "--kill", "replay", "shot", "sweep", "study", "humanoid"):
        assert verb in commands


def _stop_group(proc: subprocess.Popen, grace_s: float = 15.0) -> None:
    """SIGINT to the command's whole process group (the viewer is a grandchild), then SIGKILL to
    whatever of it is left after ``grace_s``: nothing of the command outlives the test."""
    os.killpg(proc.pid, signal.SIGINT)
    deadline = time.monotonic() + grace_s
    while group_alive(proc.pid) and time.monotonic() < deadline:
        proc.poll()
        time.sleep(0.1)
    if group_alive(proc.pid):
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=10)
    assert not group_alive(proc.pid), "a process of the command outlived it"


def _run(command: str, cwd: Path) -> None:
    """One tutorial command through a shell (its globs expand), with the venv's evomas first on
    the PATH; a command marked ``# stops with Ctrl-C`` runs until its first line, then gets SIGINT."""
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}"}
    if command.endswith("# stops with Ctrl-C"):
        proc = subprocess.Popen(["bash", "-c", command], cwd=cwd, env=env, stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True, start_new_session=True)
        try:
            first = proc.stdout.readline()
            assert first.strip(), f"{command!r} printed nothing"
        finally:
            _stop_group(proc)
        return
    out = subprocess.run(["bash", "-c", command], cwd=cwd, env=env, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, f"{command!r} exited {out.returncode}:\n{out.stdout[-2000:]}\n{out.stderr[-2000:]}"


@pytest.mark.processes
@pytest.mark.timeout(1500)
def test_every_command_of_the_tutorial_runs_as_written(tmp_path):
    from evomas.experiments.shot import rasteriser_found

    for command in tutorial_commands():
        if shlex.split(command)[1] == "shot" and not rasteriser_found():
            continue  # no Vulkan driver here (CI installs one): the screenshot tests skip alike
        _run(command, tmp_path)
    assert list((tmp_path / "results" / "tutorial").glob("figure4.png"))
    assert len(list((tmp_path / "results" / "tutorial-study" / "points").glob("*.json"))) == 4


def tutorial_python() -> list[str]:
    """The tutorial's Python blocks."""
    return re.findall(r"```python\n(.*?)```", (ROOT / "docs" / "tutorial.md").read_text(), flags=re.DOTALL)


@pytest.mark.processes
@pytest.mark.timeout(600)
def test_the_tutorials_python_runs_as_written(tmp_path):
    blocks = tutorial_python()
    assert blocks
    for code in blocks:
        out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=540)
        assert out.returncode == 0, f"{code}\nexited {out.returncode}:\n{out.stdout[-2000:]}\n{out.stderr[-2000:]}"
    assert list((tmp_path / "results" / "small-sweep").glob("figure4*.png"))
    assert list((tmp_path / "recordings").glob("swarm-*.rrd"))
