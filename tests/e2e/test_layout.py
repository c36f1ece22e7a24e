"""The package is laid out as the pipeline it is: stage subpackages, imports only downwards, no cycles,
no import hidden in a function without a comment saying why, and the README's module map is the tree."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PKG = ROOT / "bake"

# Layers, lowest first (README, Module map): a module may import its own subpackage and lower layers.
LAYERS = [
    {"bake", "bake.errors", "bake.files", "bake.children", "bake.colour"},
    {"bake.wood", "bake.texel"},
    {"bake.mesh", "bake.texture"},
    {"bake.atlas", "bake.specimen", "bake.export", "bake.preview"},
    {"bake.options", "bake.pipeline", "bake.summary"},
    {"bake.app", "bake.__main__"},
]


def _modules() -> dict[str, Path]:
    out = {}
    for f in sorted(PKG.rglob("*.py")):
        parts = list(f.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = f
    return out


def _group(mod: str) -> str:
    """The layer unit of a module: its stage subpackage (bake.wood.model -> bake.wood) or itself."""
    parts = mod.split(".")
    return ".".join(parts[:2])


def _rank(mod: str) -> int:
    g = _group(mod)
    for i, layer in enumerate(LAYERS):
        if g in layer:
            return i
    raise AssertionError(f"{mod} is in no layer of tests/e2e/test_layout.py: add its subpackage to LAYERS and the README")


def _imports(path: Path):
    """(line, imported bake module, inside a function?, commented?) for every import of bake."""
    src = path.read_text()
    lines = src.splitlines()
    tree = ast.parse(src)
    in_func = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            for sub in ast.walk(node):
                if isinstance(sub, (ast.Import, ast.ImportFrom)):
                    in_func.add(id(sub))
    mods = _modules()
    for node in ast.walk(tree):
        if not isinstance(node, (ast.Import, ast.ImportFrom)):
            continue
        ln = node.lineno
        commented = "#" in lines[ln - 1] or (ln >= 2 and lines[ln - 2].strip().startswith("#"))
        names = []
        if isinstance(node, ast.ImportFrom):
            if node.level:
                raise AssertionError(f"{path}:{ln}: relative import; the package imports absolutely (from bake...)")
            base = node.module or ""
            for a in node.names:
                names.append(f"{base}.{a.name}" if f"{base}.{a.name}" in mods else base)
        else:
            names = [a.name for a in node.names]
        yield ln, [n for n in names if n == "bake" or n.startswith("bake.")], id(node) in in_func, commented, names


def test_imports_go_down_the_layers_only():
    bad = []
    for mod, path in _modules().items():
        for ln, targets, _, _, _ in _imports(path):
            for t in targets:
                if _group(t) == _group(mod):
                    continue
                if _rank(t) > _rank(mod) or (_rank(t) == _rank(mod) and _rank(mod) in (1, 2, 3)):   # stages: no sideways
                    bad.append(f"{path.relative_to(ROOT)}:{ln} {mod} imports {t} (layer {_rank(mod)} -> {_rank(t)})")
    assert not bad, "\n".join(bad)


def test_no_import_cycles():
    mods = _modules()
    graph = {m: set() for m in mods}
    for mod, path in mods.items():
        for _, targets, _, _, _ in _imports(path):
            for t in targets:
                t = t if t in mods else t.rsplit(".", 1)[0]
                if t in mods and t != mod and t != "bake":
                    graph[mod].add(t)
    state, cycles = {}, []

    def visit(m, stack):
        state[m] = 1
        for n in sorted(graph[m]):
            if state.get(n) == 1:
                cycles.append(" -> ".join(stack[stack.index(n):] + [n]) if n in stack else f"{m} -> {n}")
            elif n not in state:
                visit(n, stack + [n])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])
    assert not cycles, "\n".join(cycles)


def test_imports_inside_functions_say_why():
    """Imports belong at the top; one inside a function (an optional or heavy dependency, a child
    process) carries a comment on its line or the line above."""
    bad = []
    for mod, path in _modules().items():
        for ln, _, inside, commented, names in _imports(path):
            if inside and not commented:
                bad.append(f"{path.relative_to(ROOT)}:{ln} imports {', '.join(names)} inside a function without a comment")
    assert not bad, "\n".join(bad)


def test_readme_module_map_is_the_tree():
    readme = (ROOT / "README.md").read_text()
    m = re.search(r"^## Module map\n(.*?)(?=^## )", readme, re.S | re.M)
    assert m, "README has no '## Module map' section"
    listed = set(re.findall(r"`(bake/[\w/]+\.py)`", m.group(1)))
    actual = {str(p.relative_to(ROOT)) for p in PKG.rglob("*.py") if p.name != "__init__.py"}
    assert not (actual - listed), f"modules missing from the README's module map: {sorted(actual - listed)}"
    assert not (listed - actual), f"the README's module map lists modules that do not exist: {sorted(listed - actual)}"


@pytest.mark.parametrize("sub", sorted(g.split(".")[1] for layer in LAYERS for g in layer
                                       if g.count(".") == 1 and (PKG / g.split(".")[1]).is_dir()))
def test_each_stage_has_its_tests(sub):
    """Tests are organised by stage: tests/<stage>/ exists and holds at least one test module."""
    assert list((ROOT / "tests" / sub).glob("test_*.py")), f"tests/{sub}/ has no test module"
