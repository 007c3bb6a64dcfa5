"""The layers import only downward: every import of every module of the package against
the table of allowed directions in ``docs/architecture.md`` (read from that file, so the
document and this check are one table).

Imports are read with ``ast`` (nothing is imported): top-level and in-function
``import`` / ``from ... import`` statements, relative ones resolved, and
``importlib.import_module("literal")`` calls.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "madcrab"
DOC = ROOT / "docs" / "architecture.md"


def read_table(text: str) -> tuple[dict[str, str], dict[str, set[str]]]:
    """``(module prefix -> layer, layer -> layers it may import)`` from the Markdown
    table between the ``import-table`` markers."""
    m = re.search(r"<!-- import-table:begin -->(.*?)<!-- import-table:end -->", text, re.S)
    assert m, "docs/architecture.md has lost its import table markers"
    owner: dict[str, str] = {}
    allowed: dict[str, set[str]] = {}
    for line in m.group(1).strip().splitlines()[2:]:
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        layer, modules, may = cells[0], cells[1], cells[2] if len(cells) > 2 else ""
        allowed[layer] = set(may.split())
        for mod in re.findall(r"`([\w.]+)`", modules):
            assert mod not in owner, f"{mod} is in two rows of the table"
            owner[mod] = layer
    unknown = {x for v in allowed.values() for x in v} - set(allowed)
    assert not unknown, f"the table names layers it does not define: {sorted(unknown)}"
    return owner, allowed


def layer_of(module: str, owner: dict[str, str]) -> str | None:
    """The layer of ``module``: the longest prefix in the table (``madcrab`` itself only
    for the package face, not for every module below it)."""
    parts = module.split(".")
    for n in range(len(parts), 0, -1):
        prefix = ".".join(parts[:n])
        if prefix in owner and (prefix != "madcrab" or module == "madcrab"):
            return owner[prefix]
    return None


def package_modules() -> dict[str, Path]:
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(ROOT).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def imports_of(module: str, path: Path, known: set[str]) -> list[tuple[int, str]]:
    """``(line, imported madcrab module)`` for every import in ``path``."""
    tree = ast.parse(path.read_text(), filename=str(path))
    is_pkg = path.name == "__init__.py"
    package = module if is_pkg else module.rpartition(".")[0]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base_parts = package.split(".")
                base_parts = base_parts[:len(base_parts) - (node.level - 1)]
                base = ".".join(base_parts + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            for a in node.names:
                sub = f"{base}.{a.name}"
                out.append((node.lineno, sub if sub in known else base))
        elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
              and node.func.attr == "import_module" and node.args
              and isinstance(node.args[0], ast.Constant)
              and isinstance(node.args[0].value, str)):
            out.append((node.lineno, node.args[0].value))
    return [(ln, t) for ln, t in out if t == "madcrab" or t.startswith("madcrab.")]


OWNER, ALLOWED = read_table(DOC.read_text())
MODULES = package_modules()


def test_table_is_a_hierarchy():
    """No two layers may import each other, directly or through others (the table is a
    partial order): otherwise the table itself would allow an import loop."""
    def below(layer, seen=()):
        for x in ALLOWED[layer]:
            if x in seen:
                continue
            yield x
            yield from below(x, (*seen, x))

    for layer in ALLOWED:
        assert layer not in set(below(layer)), f"layer {layer} may import itself via others"


def test_ground_floor_imports_nothing_of_madcrab():
    assert ALLOWED[OWNER["madcrab.errors"]] == set()


def test_every_module_has_a_layer():
    missing = [m for m in MODULES if layer_of(m, OWNER) is None]
    assert not missing, (f"modules no row of the table in docs/architecture.md names: "
                         f"{missing}; add them to their layer")


@pytest.mark.parametrize("module", sorted(MODULES))
def test_imports_go_down(module):
    here = layer_of(module, OWNER)
    known = set(MODULES)
    wrong = []
    for line, target in imports_of(module, MODULES[module], known):
        there = layer_of(target, OWNER)
        if there is None:
            wrong.append(f"line {line}: {target} (no layer)")
        elif there != here and there not in ALLOWED[here]:
            wrong.append(f"line {line}: {target} ({there}, not allowed from {here})")
    assert not wrong, f"{module} ({here}) imports upward or sideways: " + "; ".join(wrong)


def test_the_checker_sees_upward_and_in_function_imports(tmp_path):
    """The checker itself: an in-function upward import, a relative one and a
    ``from package import module`` are all resolved and flagged."""
    src = ("from ..optics import twiss\n"
           "def f():\n    from ..madx.interpreter import load\n    import madcrab.check\n")
    probe = tmp_path / "_arch_probe.py"
    probe.write_text(src)
    known = set(MODULES) | {"madcrab.optics.twiss"}
    found = [t for _, t in imports_of("madcrab.elements._arch_probe", probe, known)]
    assert found == ["madcrab.optics.twiss", "madcrab.madx.interpreter", "madcrab.check"]
    layers = {layer_of(t, OWNER) for t in found}
    assert layers == {"optics", "madx", "ir"}
    assert not layers & ALLOWED["elements"]
