"""One import name on the machine (``docs/design/layout.md``): the wheel's top level is
``evomas`` alone, a package that owns a generic name installs beside it, no module loads under
two names, and importing the API or the bus loads neither rerun nor numba."""

from __future__ import annotations

import os
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LAYERS = ("bus", "agents", "world", "experiments")


def loaded_after(statement: str) -> list[str]:
    """Which of rerun and numba a fresh interpreter has loaded after ``statement``."""
    probe = f"import sys\n{statement}\nprint(*[m for m in ('rerun', 'numba') if m in sys.modules])"
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    return done.stdout.split()


@pytest.mark.parametrize("statement", ["import evomas", "import evomas.bus.actor", "import evomas.bus.launcher",
                                       "import evomas; evomas.Actor; evomas.ActorSpec; evomas.parse_context"])
def test_importing_the_api_or_the_bus_loads_neither_rerun_nor_numba(statement):
    assert loaded_after(statement) == []


def test_a_public_name_is_imported_on_first_use():
    assert loaded_after("import evomas; evomas.simulate") == ["numba"]


def test_a_bare_layer_name_from_the_repository_root_is_not_a_second_copy():
    # a package of that name may be installed (openai-agents owns "agents"): never evomas's own
    probe = ("import importlib.util, sys\n"
             f"for name in {LAYERS!r}:\n"
             "    spec = importlib.util.find_spec(name)\n"
             "    print(name, spec.origin if spec else None)")
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=60, cwd=ROOT)
    found = dict(line.split(" ", 1) for line in done.stdout.splitlines())
    assert set(found) == set(LAYERS), done.stderr
    assert [n for n, origin in found.items() if origin != "None" and Path(origin).is_relative_to(ROOT)] == []


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    done = subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", str(ROOT), "-w", str(out)],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    return next(out.glob("evomas-*.whl"))


@pytest.mark.processes
def test_the_wheel_installs_one_top_level_name(wheel):
    names = {name.split("/")[0] for name in zipfile.ZipFile(wheel).namelist()}
    assert {n for n in names if not n.endswith((".dist-info", ".data"))} == {"evomas"}


@pytest.mark.processes
@pytest.mark.timeout(600)
def test_a_package_that_owns_agents_installs_beside_evomas_and_a_swarm_runs(wheel, tmp_path):
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=120)
    # evomas's own dependencies come from this venv, so that only the two packages are installed;
    # a directory named in a .pth file is searched after the venv's own packages
    site = next((venv / "lib").glob("python*/site-packages"))
    (site / "evomas_dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    python = str(venv / "bin" / "python")
    for step in (["openai-agents"], ["--no-deps", str(wheel)]):  # the order a new user met the clash in
        done = subprocess.run([python, "-m", "pip", "install", "-q", *step], capture_output=True, text=True,
                              timeout=400)
        assert done.returncode == 0, done.stderr[-2000:]
    both = "from agents import Agent\nimport evomas, agents\nprint(agents.__file__, evomas.__file__)"
    done = subprocess.run([python, "-c", both], capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-2000:]
    assert all(Path(f).is_relative_to(site) for f in done.stdout.split()), done.stdout
    # numba's JIT off: the cores would compile afresh in this venv, which is not what is tested here
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1", "PYTHONWARNINGS": "ignore"}
    swarm = subprocess.run([str(venv / "bin" / "evomas"), "swarm", "--robots", "2", "--ticks", "200", "--no-progress",
                            "--no-until-converged", "--no-record"], capture_output=True, text=True, timeout=180,
                           cwd=tmp_path, env=env)
    assert swarm.returncode == 0, swarm.stderr[-2000:]
    assert "robot/1" in swarm.stdout
