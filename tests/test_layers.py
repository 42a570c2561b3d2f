"""Imports run one way, from the entry points down to the sensor core, and no module imports itself back
through others. Every import counts, function-local ones included (a lazy import is still a dependency)."""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

from tests.conftest import ROOT

#: lowest first; a module may import its own layer and the layers below it, never one above
LAYERS: list[tuple[str, ...]] = [
    ("omnivla.config_utils", "omnivla.paths", "omnivla.registry", "omnivla.files", "omnivla.plots"),
    ("omnivla.sensors", "omnivla_plugins.sensors"),
    ("omnivla.drivers",),
    ("omnivla.perception", "omnivla_plugins.segmenters", "omnivla_plugins.prompters"),
    ("omnivla.backbones", "omnivla_plugins.backbones"),
    ("omnivla.sim",),
    ("omnivla.data",),
    ("omnivla.inference",),
    ("omnivla.eval",),
    ("omnivla.training", "omnivla.preview", "omnivla.view", "omnivla.calibrate", "omnivla.deploy"),
    ("omnivla.hardware",),
]


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    parts[0] = "omnivla_plugins" if parts[0] == "plugins" else parts[0]
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def project_modules() -> dict[str, Path]:
    files = [*(ROOT / "omnivla").rglob("*.py"), *(ROOT / "plugins").rglob("*.py")]
    return {module_name(p): p for p in files}


def imports(path: Path, known: set[str]) -> Iterator[tuple[str, int]]:
    """(imported project module, line) for every import statement in the file."""
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module, *(f"{node.module}.{a.name}" for a in node.names)]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        else:
            continue
        for name in names:
            if name in known:
                yield name, node.lineno


def layer_of(module: str) -> int:
    for rank, prefixes in enumerate(LAYERS):
        if any(module == p or module.startswith(p + ".") for p in prefixes):
            return rank
    raise AssertionError(f"module {module} is in no layer of tests/test_layers.py: place it in one")


def graph() -> dict[str, dict[str, int]]:
    modules = project_modules()
    known = set(modules)
    return {m: {t: line for t, line in imports(p, known) if t != m} for m, p in modules.items()}


def test_every_module_has_a_layer():
    for module in project_modules():
        if module not in ("omnivla", "omnivla_plugins"):
            layer_of(module)


def test_no_import_goes_up_a_layer():
    upward = [
        f"{source} (line {line}) imports {target}: layer {layer_of(source)} -> {layer_of(target)}"
        for source, targets in graph().items()
        if source not in ("omnivla", "omnivla_plugins")
        for target, line in targets.items()
        if target not in ("omnivla", "omnivla_plugins") and layer_of(target) > layer_of(source)
    ]
    assert not upward, "\n".join(upward)


def test_no_import_circles():
    edges = graph()
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    circles: list[list[str]] = []

    def visit(v: str) -> None:  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in edges[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                circles.append(sorted(component))

    for v in edges:
        if v not in index:
            visit(v)
    assert not circles, f"import circles: {circles}"


def test_the_check_sees_an_upward_import(tmp_path, monkeypatch):
    """The check itself can fail: a sensor module importing the simulator is reported."""
    fake = tmp_path / "omnivla" / "sensors"
    fake.mkdir(parents=True)
    (fake / "probe.py").write_text("from omnivla.sim.scene import Scene\n")
    (tmp_path / "omnivla" / "sim").mkdir()
    (tmp_path / "omnivla" / "sim" / "scene.py").write_text("from omnivla.sensors.probe import x\n")
    (tmp_path / "plugins").mkdir()
    monkeypatch.setattr(__import__(__name__, fromlist=["ROOT"]), "ROOT", tmp_path)
    edges = graph()
    assert edges["omnivla.sensors.probe"] == {"omnivla.sim.scene": 1}
    assert layer_of("omnivla.sim.scene") > layer_of("omnivla.sensors.probe")


def test_every_package_is_installed():
    """pyproject lists packages one by one: a new subpackage left out works in a checkout, not installed."""
    import tomllib

    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {module_name(p) for top in ("omnivla", "plugins") for p in (ROOT / top).rglob("__init__.py")}
    assert found <= listed, f"packages missing from pyproject.toml: {sorted(found - listed)}"
