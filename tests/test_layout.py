"""The package's import graph: no cycles, and every import points down the layers.

Lazy imports inside functions count (they are still a dependency). Imports under
``if TYPE_CHECKING:`` never run, so they may not close a cycle at run time, but they still tie
two modules together: a cycle through them is refused as well (only the known ones, listed in
:data:`KNOWN_TYPE_CHECKING_CYCLES`, are tolerated until they are broken). The layers, bottom to
top, are those of the README's Design section. The graph is parsed once per session.
"""

from __future__ import annotations

import ast
from functools import cache
from pathlib import Path

import pytest

import timescale

ROOT = Path(timescale.__file__).parent

#: layer of each top-level part of the package, bottom (0) to top; a module may import from its
#: own layer and the ones below it only
LAYERS = {
    "exceptions": 0,
    "jit": 0,
    "robots": 0,  # the shipped URDFs (robots/ installed as timescale.robots in a wheel): data only
    "model": 1,
    "plan": 2,
    "control": 3,
    "sim": 4,
    "experiment": 5,
    "studies": 6,
    "show": 6,
    "cli": 7,
    "__main__": 8,
}


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _imports(path: Path, name: str, type_checking: bool = False) -> set[str]:
    """The timescale modules ``path`` imports at run time (lazy ones included), and with
    ``type_checking`` those under ``if TYPE_CHECKING:`` too."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()

    def visit(node: ast.AST) -> None:
        if isinstance(node, ast.If) and _is_type_checking(node) and not type_checking:
            for child in node.orelse:
                visit(child)
            return
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name.startswith("timescale"))
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod.startswith("timescale"):
                found.add(mod)
                for alias in node.names:  # 'from timescale.cli import run' imports a module
                    if (ROOT.parent / (mod + "." + alias.name).replace(".", "/")).exists() or (
                        ROOT.parent / ((mod + "." + alias.name).replace(".", "/") + ".py")
                    ).exists():
                        found.add(mod + "." + alias.name)
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(tree)
    found.discard(name)
    return found


@cache
def _graph(type_checking: bool = False) -> dict[str, frozenset[str]]:
    """module -> the package modules it imports (``type_checking``: those under ``if
    TYPE_CHECKING:`` included), parsed once and shared by every test (it was rebuilt for each
    edge once, 216 s for one test)."""
    graph = {}
    for path in sorted(ROOT.rglob("*.py")):
        name = _module_name(path)
        if name == "timescale":  # the package face re-exports by name, lazily
            continue
        graph[name] = frozenset(m for m in _imports(path, name, type_checking) if m != "timescale")
    return graph


def _layer(module: str) -> int:
    part = module.split(".")[1]
    return LAYERS[part]


def test_every_module_has_a_layer() -> None:
    """Each part of the package is placed in the layer map (a new folder must be placed)."""
    for module in _graph():
        assert module.split(".")[1] in LAYERS, module


def _cycles(graph: dict[str, frozenset[str]]) -> list[list[str]]:
    """The strongly connected components of ``graph`` with more than one module (Tarjan),
    each sorted: every import cycle lies inside one of them."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    cycles: list[list[str]] = []
    counter = [0]

    def strong(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in graph:
                continue
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            strong(v)
    return sorted(cycles)


def test_cycle_finder_finds_cycles() -> None:
    """The finder itself, on hand-made graphs: a 3-cycle and a 2-cycle beside a chain and a
    self-contained leaf are found as exactly those two components; a DAG has none."""
    graph = {
        "a": frozenset({"b"}),
        "b": frozenset({"c"}),
        "c": frozenset({"a", "d"}),
        "d": frozenset({"e"}),
        "e": frozenset({"d"}),
        "f": frozenset({"a", "outside"}),
    }
    assert _cycles(graph) == [["a", "b", "c"], ["d", "e"]]
    assert _cycles({"a": frozenset({"b"}), "b": frozenset({"c"}), "c": frozenset()}) == []


def test_no_import_cycle() -> None:
    """No cycle among the package's modules, lazy imports included (Tarjan's SCC)."""
    assert _cycles(_graph()) == []


#: the cycles that only ``if TYPE_CHECKING:`` imports close, tolerated until they are broken
#: (issue 19 item 2: the kernels a leaf). The test below fails on any other such cycle, and on
#: one of these once it is gone, so that this list only shrinks.
KNOWN_TYPE_CHECKING_CYCLES = [
    # base imports arrival; arrival names base's Gains (kernels, a leaf, is out of it)
    ["timescale.control.arrival", "timescale.control.base"],
    # plant imports the MuJoCo plant lazily; the MuJoCo plant names plant's Inputs
    ["timescale.sim.mujoco_plant", "timescale.sim.plant"],
]


def test_no_same_layer_cycle_through_type_checking_imports() -> None:
    """With the ``if TYPE_CHECKING:`` imports counted as edges, the only cycles are the known
    ones (each inside one layer: a cycle across layers needs an upward import, refused below).
    A type-only import back into a module that imports you is still a cycle: the two cannot
    be split, moved or read apart."""
    cycles = _cycles(_graph(type_checking=True))
    for comp in cycles:
        layers = {_layer(m) for m in comp}
        assert len(layers) == 1, f"a cycle across layers {sorted(layers)}: {comp}"
    assert cycles == sorted(KNOWN_TYPE_CHECKING_CYCLES)


def test_a_package_is_its_modules() -> None:
    """A package's modules are nodes of their own (``timescale.experiment`` is seven modules,
    not one node): its set-up imports its task module, and nothing below the set-up imports
    the set-up, so a cycle between them would be seen."""
    graph = _graph(type_checking=True)
    assert "timescale.experiment.task" in graph["timescale.experiment.preparation"]
    below = ("task", "statics", "defaults", "path", "summary")
    for name in below:
        assert "timescale.experiment.preparation" not in graph[f"timescale.experiment.{name}"]


def test_imports_point_down_the_layers() -> None:
    """model → plan → control → sim → experiment → studies/show → cli: nothing imports upward."""
    graph = _graph()
    bad = [
        f"{m} (layer {_layer(m)}) imports {d} (layer {_layer(d)})"
        for m, deps in graph.items()
        for d in deps
        if d in graph and _layer(d) > _layer(m)
    ]
    assert bad == []


@pytest.mark.parametrize("name", timescale.__all__)
def test_public_name_resolves(name: str) -> None:
    """Every name of ``timescale.__all__`` is importable from the package face."""
    assert getattr(timescale, name) is not None


def test_import_is_light() -> None:
    """``import timescale`` loads neither Pinocchio nor the viewer nor matplotlib."""
    import subprocess
    import sys

    code = (
        "import sys, timescale; "
        "print(sorted(m for m in ('pinocchio', 'meshcat', 'matplotlib', 'scipy') "
        "if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_all_lists_exactly_the_lazy_names() -> None:
    """``__all__`` names every lazily resolved public name, plus the error base and version."""
    assert set(timescale.__all__) == set(timescale._PUBLIC) | {"TimescaleError", "__version__"}


def test_the_wheel_ships_every_package() -> None:
    """Every folder of the package with an ``__init__.py`` is in pyproject.toml's
    ``packages``: a subpackage left out installs fine editable (the source tree is on the
    path) and is missing from ``pip install .`` (the Quick start's install), with a
    ModuleNotFoundError at the first import."""
    import tomllib

    repo = Path(__file__).resolve().parent.parent  # the source tree these tests belong to
    src = repo / "timescale"  # not ROOT: CI tests an installed copy, which lacks what it lost
    listed = set(
        tomllib.loads((repo / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"]
    )
    found = {
        ".".join(("timescale", *init.parent.relative_to(src).parts))
        for init in src.rglob("__init__.py")
        if "__pycache__" not in init.parts
    }
    assert "timescale.control" in found  # the walk found the source tree's packages
    assert found - listed == set(), sorted(found - listed)
