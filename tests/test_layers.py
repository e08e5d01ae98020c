"""The layout holds its rules (``docs/design/layout.md``), walked with ``ast``, no network:

- imports point down the layers: evomas.bus < the agents' shared base < evomas.agents <
  evomas.world < evomas.experiments < evomas (the public API) < bench;
- no import cycle between modules (every import counts, also one inside a function);
- no folder holds more than :data:`MAX_MODULES` modules, no two modules share a name, and the
  tests mirror the packages;
- the example packages import only the public ``evomas``;
- message bytes are read and written by hand in one place, the wire (:data:`WIRE`).

The agents' shared base is what the rules and the world both read (the body's description,
the geometry, the counter-based draws, the chapter's tables); it imports nothing else of
``evomas.agents``.
"""

from __future__ import annotations

import ast
import io
import re
import tokenize
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BASE = {"evomas.agents.jit", "evomas.agents.rng", "evomas.agents.humanoid.geometry", "evomas.agents.humanoid.body",
        "evomas.agents.humanoid.body_core", "evomas.agents.swarm.tables"}
RANKS = {"evomas.bus": 0, "evomas.agents": 2, "evomas.world": 3, "evomas.experiments": 4, "evomas": 5, "bench": 6}
FOLDERS = ("evomas", "bench")  # the project's code, as a reader finds it in the repository
MAX_MODULES = 16  # "about fifteen" modules a folder, its __init__ not counted


def rank(module: str) -> int | None:
    """The layer of a dotted module name of this project (None: not ours)."""
    if any(module == b or module.startswith(b + ".") for b in BASE):
        return 1
    for layer, number in RANKS.items():  # the longest prefix first: evomas.bus before evomas
        if module == layer or module.startswith(layer + "."):
            return number
    return None


def module_of(path: Path, root: Path) -> str:
    parts = path.relative_to(root).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported(tree: ast.AST) -> list[tuple[int, str]]:
    """(line, module) of every import of the tree; ``from a import b`` counts ``a.b`` too, so
    that ``from evomas.agents import rng`` is seen as the module it is."""
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            out += [(node.lineno, f"{node.module}.{alias.name}") for alias in node.names]
    return out


def sources(root: Path) -> list[Path]:
    return sorted(p for top in FOLDERS if (root / top).is_dir() for p in (root / top).rglob("*.py"))


def upward_imports(root: Path) -> list[str]:
    """``file:line imports module`` for every import of a higher layer than the file's own."""
    found = []
    for path in sources(root):
        mine = rank(module_of(path, root))
        for line, target in imported(ast.parse(path.read_text(), str(path))):
            theirs = rank(target)
            if mine is not None and theirs is not None and theirs > mine:
                found.append(f"{path.relative_to(root)}:{line} imports {target}")
    return found


def test_no_import_points_up():
    assert upward_imports(ROOT) == []


def test_an_upward_import_is_found(tmp_path):
    for folder, text in (("evomas/bus", "from evomas.world.clock import ClockSettings\n"),
                         ("evomas/agents/humanoid", "from evomas.agents.humanoid.joint_rule import local\n")):
        (tmp_path / folder).mkdir(parents=True)
        (tmp_path / folder / ("mod.py" if folder.endswith("bus") else "body.py")).write_text(text)
    assert upward_imports(tmp_path) == [
        "evomas/agents/humanoid/body.py:1 imports evomas.agents.humanoid.joint_rule.local",
        "evomas/bus/mod.py:1 imports evomas.world.clock.ClockSettings"]


def import_graph(root: Path) -> dict[str, set[str]]:
    """module -> the project's modules it imports (a name imported from a module counts as
    that module; a package's own ``__init__`` as the package)."""
    modules = {module_of(p, root) for p in sources(root)}
    graph = {}
    for path in sources(root):
        targets = set()
        for _, name in imported(ast.parse(path.read_text(), str(path))):
            while name and name not in modules:
                name = name.rpartition(".")[0]
            if name:
                targets.add(name)
        graph[module_of(path, root)] = targets - {module_of(path, root)}
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The import cycles of ``graph``: each strongly connected part of more than one module,
    sorted (Tarjan's algorithm)."""
    index, low, stack, on, found = {}, {}, [], set(), []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            part = []
            while not part or part[-1] != v:
                part.append(stack.pop())
                on.discard(part[-1])
            if len(part) > 1:
                found.append(sorted(part))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(found)


def test_no_import_cycle():
    assert cycles(import_graph(ROOT)) == []


def test_a_cycle_is_found(tmp_path):
    (tmp_path / "evomas" / "agents").mkdir(parents=True)
    (tmp_path / "evomas" / "agents" / "a.py").write_text("def f():\n    from evomas.agents.b import g\n")
    (tmp_path / "evomas" / "agents" / "b.py").write_text("from evomas.agents import a\n")
    (tmp_path / "evomas" / "agents" / "c.py").write_text("from evomas.agents import a\n")
    assert cycles(import_graph(tmp_path)) == [["evomas.agents.a", "evomas.agents.b"]]


def test_no_folder_holds_more_than_about_fifteen_modules():
    sizes = {str(d.relative_to(ROOT)): len([p for p in d.glob("*.py") if p.name != "__init__.py"])
             for top in FOLDERS for d in [ROOT / top, *(ROOT / top).rglob("*")] if d.is_dir()}
    assert {d: n for d, n in sizes.items() if n > MAX_MODULES} == {}


def test_no_two_modules_share_a_name():
    names: dict[str, list[str]] = {}
    for path in (ROOT / "evomas").rglob("*.py"):
        if path.name != "__init__.py":
            names.setdefault(path.stem, []).append(str(path.relative_to(ROOT)))
    assert {n: sorted(p) for n, p in names.items() if len(p) > 1} == {}


def test_the_tests_mirror_the_packages():
    packages = {d.relative_to(ROOT / "evomas") for d in (ROOT / "evomas").rglob("*") if (d / "__init__.py").is_file()}
    mirrored = {d.relative_to(ROOT / "tests") for d in (ROOT / "tests").rglob("*")
                if d.is_dir() and d.name != "__pycache__" and d.parts[len(ROOT.parts) + 1] not in ("bench", "examples")}
    assert mirrored - packages == set()


def private_imports(root: Path) -> list[str]:
    """``file:line imports module`` for every import of evomas's insides by a package under
    ``examples/`` (a plugin of its own: it may import only the public ``evomas``)."""
    found = []
    for path in sorted((root / "examples").rglob("*.py")):
        for line, target in imported(ast.parse(path.read_text(), str(path))):
            if rank(target) is not None and target.split(".")[:1] == ["evomas"] and target.count(".") > 1:
                found.append(f"{path.relative_to(root)}:{line} imports {target}")
    return found


def test_the_example_packages_import_only_the_public_api(tmp_path):
    assert private_imports(ROOT) == []
    (tmp_path / "examples" / "mine").mkdir(parents=True)
    (tmp_path / "examples" / "mine" / "rule.py").write_text(
        "import evomas\nfrom evomas import RobotRule\nfrom evomas.world.swarm.swarm_world import kill\n")
    assert private_imports(tmp_path) == ["examples/mine/rule.py:3 imports evomas.world.swarm.swarm_world.kill"]


WIRE = {"evomas/agents/wire.py", "evomas/bus/layout.py"}  # the one by-hand reader, writer and layout of messages


def msgpack_codes(source: str) -> list[int]:
    """Lines of ``source`` that write a byte of msgpack's type codes (0x80-0xff) as a hex
    literal: how code that reads or writes message bytes by hand shows itself."""
    code = re.compile(r"0[xX][89a-fA-F][0-9a-fA-F]")
    tokens = tokenize.generate_tokens(io.StringIO(source).readline)
    return [t.start[0] for t in tokens if t.type == tokenize.NUMBER and code.fullmatch(t.string)]


def test_a_byte_code_is_seen():
    assert msgpack_codes("ok = buf[pos] == 0xcb\nseed = 0x9E3779B97F4A7C15\n") == [1]


def test_only_the_wire_reads_or_writes_message_bytes_by_hand():
    # bench's bound robot reads a tick by hand on purpose: a bound does the least a robot can
    found = [f"{path.relative_to(ROOT)}:{line}" for path in sorted((ROOT / "evomas").rglob("*.py"))
             if str(path.relative_to(ROOT)) not in WIRE for line in msgpack_codes(path.read_text())]
    assert found == []
