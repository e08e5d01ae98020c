"""Imports point down the layers: bus < agents' shared base < agents < world < experiments <
evomas (the public API) < bench.

The agents' shared base is what the rules and the world both read (the body's description,
the geometry, the counter-based draws, the chapter's tables); it imports nothing else of
``agents``. Walked with ``ast``, so a test that adds nothing to the dependencies. Message
bytes are read and written by hand in one place, the wire (:data:`WIRE`); everything else
goes through it or the codec.
"""

from __future__ import annotations

import ast
import io
import re
import tokenize
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BASE = {"agents.jit", "agents.rng", "agents.geometry", "agents.body", "agents.body_core", "agents.tables"}
RANKS = {"bus": 0, "agents": 2, "world": 3, "experiments": 4, "evomas": 5, "bench": 6}


def rank(module: str) -> int | None:
    """The layer of a dotted module name of this project (None: not ours)."""
    top = module.split(".")[0]
    if top not in RANKS:
        return None
    return 1 if any(module == b or module.startswith(b + ".") for b in BASE) else RANKS[top]


def module_of(path: Path, root: Path) -> str:
    parts = path.relative_to(root).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported(tree: ast.AST) -> list[tuple[int, str]]:
    """(line, module) of every import of the tree; ``from a import b`` counts ``a.b`` too, so
    that ``from agents import body`` is seen as the base module it is."""
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            out += [(node.lineno, f"{node.module}.{alias.name}") for alias in node.names]
    return out


def upward_imports(root: Path) -> list[str]:
    """``file:line imports module`` for every import of a higher layer than the file's own."""
    found = []
    for top in RANKS:
        for path in sorted((root / top).rglob("*.py")):
            mine = module_of(path, root)
            for line, target in imported(ast.parse(path.read_text(), str(path))):
                theirs = rank(target)
                if theirs is not None and theirs > rank(mine):
                    found.append(f"{path.relative_to(root)}:{line} imports {target}")
    return found


def test_no_import_points_up():
    assert upward_imports(ROOT) == []


def test_an_upward_import_is_found(tmp_path):
    for pkg, text in (("bus", "from world.recorder import Recorder\n"), ("agents", "from agents import body\n"),
                      ("world", ""), ("experiments", ""), ("bench", "")):
        (tmp_path / pkg).mkdir()
        (tmp_path / pkg / "mod.py").write_text(text)
    (tmp_path / "agents" / "body.py").write_text("from agents.joint_rule import local\n")
    assert upward_imports(tmp_path) == ["bus/mod.py:1 imports world.recorder.Recorder",
                                        "agents/body.py:1 imports agents.joint_rule.local"]


def private_imports(root: Path) -> list[str]:
    """``file:line imports module`` for every import of evomas's insides by a package under
    ``examples/`` (a plugin of its own: it may import only the public ``evomas``)."""
    found = []
    for path in sorted((root / "examples").rglob("*.py")):
        for line, target in imported(ast.parse(path.read_text(), str(path))):
            if rank(target) is not None and target.split(".")[0] != "evomas":
                found.append(f"{path.relative_to(root)}:{line} imports {target}")
    return found


def test_the_example_packages_import_only_the_public_api(tmp_path):
    assert private_imports(ROOT) == []
    (tmp_path / "examples" / "mine").mkdir(parents=True)
    (tmp_path / "examples" / "mine" / "rule.py").write_text("import evomas\nfrom world.swarm import kill\n")
    assert private_imports(tmp_path) == ["examples/mine/rule.py:2 imports world.swarm.kill"]


WIRE = {"agents/wire.py", "bus/layout.py"}  # the one by-hand reader, writer and layout of messages
# bench's bound robot reads a tick by hand on purpose: a bound does the least a robot can
PROJECT = [top for top in RANKS if top != "bench"]


def msgpack_codes(source: str) -> list[int]:
    """Lines of ``source`` that write a byte of msgpack's type codes (0x80-0xff) as a hex
    literal: how code that reads or writes message bytes by hand shows itself."""
    code = re.compile(r"0[xX][89a-fA-F][0-9a-fA-F]")
    tokens = tokenize.generate_tokens(io.StringIO(source).readline)
    return [t.start[0] for t in tokens if t.type == tokenize.NUMBER and code.fullmatch(t.string)]


def test_a_byte_code_is_seen():
    assert msgpack_codes("ok = buf[pos] == 0xcb\nseed = 0x9E3779B97F4A7C15\n") == [1]


def test_only_the_wire_reads_or_writes_message_bytes_by_hand():
    found = [f"{path.relative_to(ROOT)}:{line}" for top in PROJECT for path in sorted((ROOT / top).rglob("*.py"))
             if str(path.relative_to(ROOT)) not in WIRE for line in msgpack_codes(path.read_text())]
    assert found == []
