"""The package's layering, checked on its source: every import (module level or inside a function) points to the
same layer or one below, and no two modules import each other, directly or around a loop.

Layers, bottom up (docs/code-layout.md): names, errors, configuration, kinematics and vision -> the simulator ->
the tasks -> the envs -> the scripted expert -> policies, datasets, devices -> evaluation and training -> the
command-line scripts and the control panel.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("rx200_learn", "scripted_experts")
LAYERS: list[tuple[str, ...]] = [
    ("rx200_learn.errors", "rx200_learn.configio", "rx200_learn.schema", "rx200_learn.stops", "rx200_learn.cpu",
     "rx200_learn.kinematics", "rx200_learn.vision"),
    ("rx200_learn.sim",),
    ("rx200_learn.tasks",),
    ("rx200_learn.envs",),
    ("scripted_experts",),
    ("rx200_learn.policies", "rx200_learn.data", "rx200_learn.hardware", "rx200_learn.motors", "rx200_learn.robots",
     "rx200_learn.teleoperators", "rx200_learn.cameras"),
    ("rx200_learn.eval", "rx200_learn.training", "rx200_learn.calibrate"),
    ("rx200_learn.scripts", "rx200_learn.gui", "rx200_learn.demo"),
]


def package_modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for path in (ROOT / pkg).rglob("*.py"):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = path
    return out


def imported_modules(name: str, path: Path, known: dict[str, Path]) -> set[str]:
    """The package's modules that ``name`` imports anywhere in its source (resolved to the longest known name)."""
    is_package = path.name == "__init__.py"
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                here = name.split(".") if is_package else name.split(".")[:-1]
                anchor = here[:len(here) - node.level + 1]
                base = ".".join([*anchor, node.module] if node.module else anchor)
            targets = [base, *(f"{base}.{a.name}" for a in node.names)]
        else:
            continue
        for target in targets:
            parts = target.split(".")
            for k in range(len(parts), 0, -1):
                candidate = ".".join(parts[:k])
                if candidate in known:
                    found.add(candidate)
                    break
    return found


def layer_of(module: str) -> int | None:
    for level, prefixes in enumerate(LAYERS):
        if any(module == p or module.startswith(p + ".") for p in prefixes):
            return level
    return None


def import_graph() -> dict[str, set[str]]:
    """module -> the modules it imports, without the implicit ones (a module's own packages, the root package)."""
    known = package_modules()
    graph = {}
    for name, path in known.items():
        edges = imported_modules(name, path, known) - {name}
        graph[name] = {t for t in edges if t not in PACKAGES and not name.startswith(t + ".")}
    return graph


def test_every_module_has_a_layer():
    unplaced = [m for m in package_modules() if m not in PACKAGES and layer_of(m) is None]
    assert not unplaced, f"modules outside LAYERS (add their package to the table and docs/code-layout.md): {unplaced}"


def test_imports_point_down_only():
    upward = sorted(f"{m} (layer {layer_of(m)}) imports {t} (layer {layer_of(t)})"
                    for m, targets in import_graph().items() if m not in PACKAGES
                    for t in targets if layer_of(t) is not None and layer_of(t) > layer_of(m))
    assert not upward, "\n".join(upward)


def test_no_import_cycles():
    graph = import_graph()
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    cycles: list[list[str]] = []

    def visit(v: str) -> None:  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                cycles.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    assert not cycles, f"import cycles: {cycles}"


def test_the_checker_sees_an_upward_import(tmp_path):
    """The checker itself: a module of the sim importing the envs is reported."""
    path = tmp_path / "world.py"
    path.write_text("from rx200_learn.envs.rx200_env import ACTION_NAMES\n\ndef f():\n    import rx200_learn.eval\n")
    known = {"rx200_learn.sim.world": path, "rx200_learn.envs.rx200_env": path, "rx200_learn.eval": path}
    found = imported_modules("rx200_learn.sim.world", path, known)
    assert found == {"rx200_learn.envs.rx200_env", "rx200_learn.eval"}
    assert all(layer_of(t) > layer_of("rx200_learn.sim.world") for t in found)
