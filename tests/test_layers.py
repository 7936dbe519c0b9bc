"""The package's structure: layers that import only downward, no cycle, small modules.

Imports are read from the source (every ``import`` statement, inside functions
too), not from what Python happens to have loaded, so an import placed in a
function to dodge a cycle still counts.
"""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: source folder -> the dotted package it installs as (pyproject's package-dir)
FOLDERS = {"taiphero": "taiphero", "kernels": "taiphero.kernels",
           "scenarios": "taiphero.scenarios", "reports": "taiphero.reports"}
#: bottom to top; a module may import its own layer and those below it
LAYERS = ["taiphero.kernels", "taiphero.core", "taiphero.world", "taiphero.robot",
          "taiphero.engine", "taiphero.foraging", "taiphero.runs", "taiphero.reports",
          "taiphero.app"]
#: modules outside the layer packages, and the layer they sit in
PLACED = {"taiphero": "taiphero.kernels", "taiphero.scenarios": "taiphero.core",
          "taiphero.__main__": "taiphero.app"}
MAX_LINES = 450


def modules() -> dict[str, Path]:
    out = {}
    for folder, package in FOLDERS.items():
        for path in (ROOT / folder).rglob("*.py"):
            parts = [p for p in path.relative_to(ROOT / folder).with_suffix("").parts
                     if p != "__init__"]
            out[".".join([package, *parts])] = path
    return out


def imports(name: str, path: Path, known: dict) -> set[str]:
    """The project modules that module `name` imports (a `from package import module`
    counts as importing the module, not the package)."""
    found = set()
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[:len(package.split(".")) - node.level + 1]
                base = ".".join(up + ([node.module] if node.module else []))
            subs = [f"{base}.{a.name}" for a in node.names if f"{base}.{a.name}" in known]
            found.update(subs or [base])
    return {m for m in found if m in known and m != name}


def layer_of(name: str) -> int:
    if name in PLACED:
        return LAYERS.index(PLACED[name])
    for i, layer in enumerate(LAYERS):
        if name == layer or name.startswith(layer + "."):
            return i
    raise AssertionError(f"{name} is in no layer: add it to LAYERS or PLACED")


def graph() -> dict[str, set[str]]:
    known = modules()
    return {name: imports(name, path, known) for name, path in known.items()}


def test_every_module_is_in_a_layer():
    for name in modules():
        layer_of(name)


def test_imports_go_down_the_layers_only():
    upward = [f"{a} ({LAYERS[layer_of(a)]}) imports {b} ({LAYERS[layer_of(b)]})"
              for a, targets in graph().items() for b in targets if layer_of(b) > layer_of(a)]
    assert not upward, "\n".join(upward)


def test_no_import_cycle():
    g = graph()
    state: dict[str, int] = {}  # 1 on the stack, 2 done
    cycles = []

    def visit(v, stack):
        state[v] = 1
        for w in sorted(g[v]):
            if state.get(w) == 1:
                cycles.append(" -> ".join(stack[stack.index(w):] + [w]))
            elif w not in state:
                visit(w, stack + [w])
        state[v] = 2

    for v in sorted(g):
        if v not in state:
            visit(v, [v])
    assert not cycles, "\n".join(cycles)


def test_the_checker_sees_function_level_and_relative_imports(tmp_path):
    # the oracle for the two tests above: a hand-made module with both kinds
    src = tmp_path / "m.py"
    src.write_text("def f():\n    from taiphero.app import cli\n"
                   "from . import grid\nimport taiphero.world.physics\n")
    known = {"taiphero.core.m": src, "taiphero.core.grid": src, "taiphero.app.cli": src,
             "taiphero.world.physics": src, "taiphero.app": src}
    assert imports("taiphero.core.m", src, known) == {
        "taiphero.app.cli", "taiphero.core.grid", "taiphero.world.physics"}


def test_no_module_exceeds_the_size_limit():
    long = {name: n for name, path in modules().items()
            if (n := len(path.read_text().splitlines())) > MAX_LINES}
    assert not long, long


def test_no_private_name_is_imported_from_another_module():
    known = modules()
    found = []
    for name, path in known.items():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("taiphero"):
                found += [f"{name} imports {node.module}.{a.name}" for a in node.names
                          if a.name.startswith("_") and not a.name.startswith("__")]
    assert not found, "\n".join(found)
