"""The compiled cores' warm-up: after it, numba's cache holds every entry point."""

from numba.core.registry import CPUDispatcher

import evomas
from evomas.experiments import cores, plugins


def test_after_the_warm_up_every_entry_point_is_in_the_cache():
    cores.warm()  # the session did it already; a second one loads from the cache
    assert cores.cached()
    assert cores.warm() < 5.0  # nothing left to compile: loading is far below a compile


def test_every_compiled_function_of_the_public_api_is_a_registered_core():
    # else a package's rule that calls it compiles it in each of its robot processes at once
    registered = [core for experiment in plugins.registered() for core in experiment.cores]
    compiled = [name for name in evomas.__all__ if isinstance(getattr(evomas, name), CPUDispatcher)]
    assert compiled and [n for n in compiled if not any(getattr(evomas, n) is core for core in registered)] == []


def test_a_changed_constant_in_another_module_empties_the_cores_cache(tmp_path, monkeypatch):
    source, other = tmp_path / "core.py", tmp_path / "tables.py"
    source.write_text("x = 1\n")
    other.write_text("PURPOSE = 15\n")
    cache = tmp_path / "__pycache__"
    cache.mkdir()
    monkeypatch.setattr(cores, "core_sources", lambda: (source, other))
    monkeypatch.setattr(cores, "STAMP", cache / "cores.sha256")
    assert cores.drop_stale_cache()  # no stamp yet: nothing is known to be current
    (cache / "core.f-1.py311.nbi").write_text("index")
    (cache / "core.f-1.py311.1.nbc").write_text("code")
    assert not cores.drop_stale_cache() and len(list(cache.glob("*.nb*"))) == 2
    other.write_text("PURPOSE = 20\n")  # numba would not see this: core.py did not change
    assert cores.drop_stale_cache() and not list(cache.glob("*.nb*"))


def test_the_modules_compiled_code_reads_are_found_from_the_registered_cores():
    found = {str(p.relative_to(cores.ROOT)) for p in cores.core_sources()}
    assert {"evomas/agents/rng.py", "evomas/agents/swarm/tables.py", "evomas/agents/swarm/robot_rule.py",
            "evomas/agents/wire.py", "evomas/bus/layout.py", "evomas/bus/checks.py",
            "evomas/agents/swarm/robot_messages.py", "evomas/world/swarm/arena_core.py",
            "evomas/agents/humanoid/joint_wave.py", "evomas/agents/humanoid/joint_wire.py",
            "evomas/agents/humanoid/body_core.py", "evomas/agents/humanoid/geometry.py"} <= found
    assert not any(f.startswith("evomas/experiments/") or f == "evomas/__init__.py" for f in found)
