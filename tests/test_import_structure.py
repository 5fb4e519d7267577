"""The package's layering, checked on the source (no import is executed).

- ``tirenet`` never imports the top-level ``envs`` or ``train`` packages: not at module
  level, not inside functions, not through ``importlib`` (the benches reach the
  environments through their gymnasium ids, :mod:`tirenet.bench.envs`);
- physics (``tirenet.tire``, ``tirenet.vehicle``, ``tirenet.sensing``, ``tirenet.estimation``)
  never imports gymnasium or torch;
- no import circle between the modules of ``tirenet`` (also through a package's re-exports), nor
  between its sub-packages. A module name held in a variable (``gym.make("envs:...")``, an
  ``import_module(name)``) is not seen: the gymnasium-id route of the benches is such a string.
"""

from __future__ import annotations

import ast
from pathlib import Path

PKG = Path(__file__).resolve().parents[1] / "tirenet"
PHYSICS = ("tirenet.tire", "tirenet.vehicle", "tirenet.sensing", "tirenet.estimation")


def _modules() -> dict[str, Path]:
    out = {}
    for p in PKG.rglob("*.py"):
        parts = list(p.relative_to(PKG.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = p
    return out


def _absolute(node: ast.ImportFrom, name: str, is_pkg: bool) -> str:
    """The absolute module of a ``from ... import`` in module ``name`` (relative resolved)."""
    if not node.level:
        return node.module or ""
    base = name.split(".") if is_pkg else name.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _imports(name: str, path: Path, known: set[str]) -> set[str]:
    """Every module that ``name`` imports anywhere in its source (absolute names)."""
    is_pkg = path.name == "__init__.py"
    deps: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            deps.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            mod = _absolute(node, name, is_pkg)
            deps.add(mod)
            deps.update(f"{mod}.{a.name}" for a in node.names if f"{mod}.{a.name}" in known)
        elif isinstance(node, ast.Call):
            # importlib.import_module("x") / __import__("x") with a literal name
            fn = node.func
            fname = fn.attr if isinstance(fn, ast.Attribute) else getattr(fn, "id", "")
            if fname in ("import_module", "__import__") and node.args and \
                    isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str):
                deps.add(node.args[0].value)
    return deps


def _from_names(name: str, path: Path) -> list[tuple[str, str]]:
    """(module, name) of every ``from module import name`` of ``name``'s source (absolute)."""
    is_pkg = path.name == "__init__.py"
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            mod = _absolute(node, name, is_pkg)
            out += [(mod, a.name) for a in node.names]
    return out


def _graph() -> dict[str, set[str]]:
    """Import edges; ``from package import Name`` of a name the package's ``__init__``
    re-exports from one of its modules is also an edge to that module (so a circle through
    a re-export is seen, though the edge to the ``__init__`` itself is pruned below)."""
    mods = _modules()
    known = set(mods)
    graph = {n: _imports(n, p, known) for n, p in mods.items()}
    reexport = {n: {nm: m for m, nm in _from_names(n, p) if m in known}
                for n, p in mods.items() if p.name == "__init__.py"}
    for n, p in mods.items():
        for m, nm in _from_names(n, p):
            src = reexport.get(m, {}).get(nm)
            if src is not None and src != n:
                graph[n].add(src)
    return graph


def _top(mod: str) -> str:
    return mod.split(".")[0]


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one node (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in graph:
                continue
            if w not in index:
                visit(w)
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
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_graph_sees_every_kind_of_import():
    """The checker itself: relative, function-level and importlib imports are found."""
    g = _graph()
    assert "tirenet.tire.magic_formula" in g["tirenet.tire.tables"]
    # function-level imports (the report imports its benches lazily)
    assert "tirenet.bench.table3" in g["tirenet.report"]
    assert len(g) > 40


def test_a_circle_through_a_package_reexport_is_seen():
    """The checker itself: were ``_kernels`` to import ``RealtimeEstimator`` from the
    ``tirenet.estimation`` package (which re-exports it from ``realtime``, which imports
    ``_kernels``), the re-export resolves to ``realtime`` and the circle is found."""
    mods = _modules()
    src = {nm: m for m, nm in _from_names("tirenet.estimation", mods["tirenet.estimation"])}
    assert src["RealtimeEstimator"] == "tirenet.estimation.realtime"
    g = _graph()
    assert "tirenet.estimation._kernels" in g["tirenet.estimation.realtime"]
    g["tirenet.estimation._kernels"].add(src["RealtimeEstimator"])     # the edge _graph would add
    pruned = {n: {d for d in deps if not n.startswith(d + ".")} for n, deps in g.items()}
    assert any({"tirenet.estimation._kernels", "tirenet.estimation.realtime"} <= set(c)
               for c in _cycles(pruned))


def test_tirenet_never_imports_envs_or_train():
    bad = {n: sorted(d for d in deps if _top(d) in ("envs", "train"))
           for n, deps in _graph().items()}
    assert not {n: d for n, d in bad.items() if d}


def test_physics_never_imports_gymnasium_or_torch():
    bad = {n: sorted(d for d in deps if _top(d) in ("gymnasium", "gym", "torch", "highway_env",
                                                    "stable_baselines3"))
           for n, deps in _graph().items() if n.startswith(PHYSICS)}
    assert not {n: d for n, d in bad.items() if d}


def test_no_import_circles_between_modules():
    g = _graph()
    # a package's __init__ re-exporting its own submodules is not a circle of jobs:
    # drop the edges from a submodule to the __init__ of a package that contains it
    pruned = {n: {d for d in deps if not n.startswith(d + ".")} for n, deps in g.items()}
    assert _cycles(pruned) == []


def test_no_import_circles_between_subpackages():
    def pkg(m: str) -> str:
        return ".".join(m.split(".")[:2])

    pg: dict[str, set[str]] = {}
    for n, deps in _graph().items():
        for d in deps:
            if _top(d) == "tirenet" and "." in d and pkg(d) != pkg(n):
                pg.setdefault(pkg(n), set()).add(pkg(d))
    for k in list(pg):
        for d in pg[k]:
            pg.setdefault(d, set())
    assert _cycles(pg) == []
