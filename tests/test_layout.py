"""Layout rules of the package (docs/architecture.md), checked on the source tree.

Every module under ``src/rodopt`` is parsed with :mod:`ast`, never imported
(except by the one subprocess test), so a broken module fails here with a
readable message rather than an ImportError. Imports are collected wherever
they occur, module level or inside functions (lazy imports count), and
resolved to module names of the package:

* ``import rodopt.a.b`` is an edge to ``rodopt.a.b``;
* ``from X import name`` is an edge to ``X.name`` when that is a module or
  package of rodopt, else to ``X`` (for a package, its ``__init__.py``);
* relative imports are resolved against the importing module's package;
* the implicit import of the parent packages that Python performs before a
  submodule is ignored.
"""

import ast
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGE = SRC / "rodopt"

MAX_LINES = 600
MIN_SUBPACKAGES = 3
MAX_TOP_MODULES = 16
#: Loaded by ``import rodopt`` only when a function needs them.
HEAVY = ("scipy", "mpmath", "matplotlib", "casadi", "pyarrow", "dask", "distributed", "tqdm",
         "HersheyFonts", "starlette", "uvicorn", "elastica", "numba")
#: The only module outside rodopt.bench allowed to import it (lazily, for ``rodopt bench``).
BENCH_IMPORTERS = ("rodopt.cli",)
#: The only modules outside rodopt.io allowed to import it.
IO_IMPORTERS = ("rodopt", "rodopt.cli", "rodopt.study.spec", "rodopt.study.sources",
                "rodopt.serve.solve")
#: Top-level modules that are entry points, not model core: they may import subpackages.
ENTRY_POINTS = ("rodopt.__main__", "rodopt.cli")
#: Modules (dotted names) known to lack ``__all__``: to be fixed, not extended.
KNOWN_WITHOUT_ALL = frozenset()


@dataclass(frozen=True)
class Module:
    name: str
    path: Path
    is_package: bool
    tree: ast.Module
    lines: int


@dataclass(frozen=True)
class Edge:
    source: str
    target: str
    lineno: int
    lazy: bool  # inside a function body

    def where(self, modules):
        return f"{modules[self.source].path.relative_to(SRC.parent)}:{self.lineno}"


def _load_modules(package=PACKAGE):
    modules = {}
    for path in sorted(package.rglob("*.py")):
        rel = path.relative_to(package.parent).with_suffix("")
        parts = list(rel.parts)
        is_package = parts[-1] == "__init__"
        if is_package:
            parts.pop()
        name = ".".join(parts)
        text = path.read_text(encoding="utf-8")
        modules[name] = Module(name, path, is_package, ast.parse(text, filename=str(path)),
                               len(text.splitlines()))
    return modules


def _walk(node, lazy=False):
    """Every node below ``node`` with whether it sits inside a function body."""
    for child in ast.iter_child_nodes(node):
        yield child, lazy
        yield from _walk(child, lazy or isinstance(child, (ast.FunctionDef,
                                                           ast.AsyncFunctionDef, ast.Lambda)))


def _collect(modules, root="rodopt"):
    """(edges, problems): the import graph and the imports that resolve to nothing."""
    edges, problems = [], []
    for mod in modules.values():
        package = mod.name if mod.is_package else mod.name.rpartition(".")[0]
        for node, lazy in _walk(mod.tree):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names
                           if a.name == root or a.name.startswith(root + ".")]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    parts = package.split(".") if package else []
                    if node.level - 1 >= len(parts):
                        problems.append(f"{mod.path}:{node.lineno}: relative import beyond "
                                        f"the top-level package")
                        continue
                    base = ".".join(parts[:len(parts) - (node.level - 1)])
                    base = f"{base}.{node.module}" if node.module else base
                else:
                    base = node.module or ""
                    if base != root and not base.startswith(root + "."):
                        continue
                targets = []
                for alias in node.names:
                    sub = f"{base}.{alias.name}"
                    targets.append(sub if sub in modules else base)
            else:
                continue
            for target in dict.fromkeys(targets):
                if target not in modules:
                    problems.append(f"{mod.path.relative_to(SRC.parent)}:{node.lineno}: "
                                    f"{target} is not a module of the package")
                elif target != mod.name:
                    edges.append(Edge(mod.name, target, node.lineno, lazy))
    return edges, problems


def _shortest_path(graph, comp, source, target):
    """Shortest path ``source -> ... -> target`` inside ``comp`` (breadth first), or None."""
    parent, queue = {source: None}, [source]
    while queue:
        v = queue.pop(0)
        if v == target:
            path = []
            while v is not None:
                path.append(v)
                v = parent[v]
            return path[::-1]
        for w in graph[v]:
            if w in comp and w not in parent:
                parent[w] = v
                queue.append(w)
    return None


def find_cycles(modules, edges):
    """(cycle, component) pairs: the distinct import cycles, shortest first.

    Tarjan's algorithm gives the strongly connected components of several
    modules; inside each, every import edge ``a -> b`` closes the cycle
    ``a -> b -> ... -> a`` with a shortest path back, so that independent cycles
    merged into one component are all found.
    ``cycle`` is a list of module names starting and ending with the same one.
    """
    graph = {name: [] for name in modules}
    for e in edges:
        if e.target not in graph[e.source]:
            graph[e.source].append(e.target)
    index, low, stack, on_stack, components = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                components.append(frozenset(comp))

    old_limit = sys.getrecursionlimit()
    sys.setrecursionlimit(max(old_limit, 10 * len(graph) + 100))
    try:
        for v in sorted(graph):
            if v not in index:
                visit(v)
    finally:
        sys.setrecursionlimit(old_limit)

    found = {}
    for comp in components:
        for a in sorted(comp):
            for b in graph[a]:
                if b not in comp:
                    continue
                back = _shortest_path(graph, comp, b, a)
                cycle = [a] + back  # a -> b -> ... -> a
                ring = cycle[:-1]
                k = ring.index(min(ring))
                key = tuple(ring[k:] + ring[:k])
                found.setdefault(key, (list(key) + [key[0]], sorted(comp)))
    return sorted(found.values(), key=lambda c: (len(c[0]), c[0]))


def describe_cycle(cycle, component, modules, edges):
    lines = [" -> ".join(cycle)]
    for a, b in zip(cycle, cycle[1:]):
        where = ", ".join(f"{e.where(modules)}{' (lazy)' if e.lazy else ''}"
                          for e in edges if e.source == a and e.target == b)
        lines.append(f"    {a} -> {b}  at {where}")
    return "\n".join(lines)


@pytest.fixture(scope="module")
def modules():
    return _load_modules()


@pytest.fixture(scope="module")
def graph(modules):
    return _collect(modules)


def _importers(modules, edges, target, allowed):
    """Edges into ``target`` (or its submodules) from outside it and not from ``allowed``."""
    return [e for e in edges
            if (e.target == target or e.target.startswith(target + "."))
            and not (e.source == target or e.source.startswith(target + "."))
            and e.source not in allowed]


# ---------------------------------------------------------------------------
# import graph


def test_every_internal_import_resolves(modules, graph):
    """A lazy import left pointing at a module that moved fails only when called."""
    _, problems = graph
    assert not problems, "imports of rodopt that resolve to no module:\n" + "\n".join(problems)


def test_no_import_cycle(modules, graph):
    edges, _ = graph
    cycles = find_cycles(modules, edges)
    shown = 5
    assert not cycles, (
        f"{len(cycles)} import cycles (lazy imports included), the shortest {shown}:\n"
        + "\n".join(describe_cycle(c, comp, modules, edges) for c, comp in cycles[:shown]))


def test_nothing_outside_bench_imports_bench(modules, graph):
    edges, _ = graph
    bad = _importers(modules, edges, "rodopt.bench", BENCH_IMPORTERS)
    assert not bad, "rodopt.bench imported from outside it:\n" + "\n".join(
        f"    {e.where(modules)}: {e.source} imports {e.target}" for e in bad)


def test_cli_imports_bench_lazily(modules, graph):
    """``rodopt solve`` and ``python -m rodopt`` must not pay for the bench modules."""
    edges, _ = graph
    eager = [e for e in _importers(modules, edges, "rodopt.bench", ())
             if e.source in BENCH_IMPORTERS and not e.lazy]
    assert not eager, "module-level imports of rodopt.bench:\n" + "\n".join(
        f"    {e.where(modules)}: {e.source} imports {e.target}" for e in eager)


def test_core_imports_only_core(modules, graph):
    """Top-level modules other than the entry points import no subpackage."""
    edges, _ = graph
    bad = [e for e in edges
           if e.source.count(".") == 1 and e.source not in ENTRY_POINTS
           and not modules[e.source].is_package and e.target.count(".") >= 1
           and modules[".".join(e.target.split(".")[:2])].is_package]
    assert not bad, "core modules importing a subpackage:\n" + "\n".join(
        f"    {e.where(modules)}: {e.source} imports {e.target}" for e in bad)


def test_only_cli_and_package_import_io(modules, graph):
    edges, _ = graph
    bad = _importers(modules, edges, "rodopt.io", IO_IMPORTERS)
    assert not bad, "rodopt.io imported from outside it:\n" + "\n".join(
        f"    {e.where(modules)}: {e.source} imports {e.target}" for e in bad)


def test_import_rodopt_stays_light():
    code = ("import json, sys\n"
            "import rodopt\n"
            f"heavy = [m for m in sys.modules if m.split('.')[0] in {HEAVY!r}]\n"
            "bench = [m for m in sys.modules if m == 'rodopt.bench' "
            "or m.startswith('rodopt.bench.')]\n"
            "print(json.dumps({'file': rodopt.__file__, 'heavy': sorted({m.split('.')[0] "
            "for m in heavy}), 'bench': sorted(bench)}))\n")
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(SRC)] + ([env["PYTHONPATH"]]
                                                      if env.get("PYTHONPATH") else []))
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=env, cwd=str(SRC.parent), timeout=300)
    assert proc.returncode == 0, proc.stderr
    import json

    loaded = json.loads(proc.stdout.strip().splitlines()[-1])
    assert Path(loaded["file"]).resolve() == (PACKAGE / "__init__.py").resolve(), loaded["file"]
    assert not loaded["heavy"] + loaded["bench"], \
        f"import rodopt loads {loaded['heavy'] + loaded['bench']}"


# ---------------------------------------------------------------------------
# size and shape


def test_no_module_over_max_lines(modules):
    big = [f"{m.path.relative_to(SRC.parent)}: {m.lines} lines"
           for m in modules.values() if m.lines > MAX_LINES]
    assert not big, f"modules over {MAX_LINES} lines:\n" + "\n".join(big)


def test_subpackages_and_top_level_modules():
    subpackages = sorted(p.name for p in PACKAGE.iterdir()
                         if p.is_dir() and (p / "__init__.py").is_file())
    top = sorted(p.name for p in PACKAGE.glob("*.py"))
    assert len(subpackages) >= MIN_SUBPACKAGES, subpackages
    assert len(top) <= MAX_TOP_MODULES, f"{len(top)} modules in src/rodopt: {top}"


# ---------------------------------------------------------------------------
# docstrings and __all__


def _defines_all(tree):
    for node in tree.body:
        if isinstance(node, ast.Assign):
            if any(isinstance(t, ast.Name) and t.id == "__all__" for t in node.targets):
                return True
        elif isinstance(node, ast.AnnAssign):
            if isinstance(node.target, ast.Name) and node.target.id == "__all__":
                return True
    return False


def test_every_module_has_a_docstring(modules):
    missing = [str(m.path.relative_to(SRC.parent)) for m in modules.values()
               if not (ast.get_docstring(m.tree) or "").strip()]
    assert not missing, "modules without a docstring:\n" + "\n".join(missing)


def test_every_module_has_all(modules):
    """Plain modules define ``__all__``; ``__main__`` and package ``__init__`` need not."""
    missing = sorted(m.name for m in modules.values()
                     if not m.is_package and m.path.name != "__main__.py"
                     and not _defines_all(m.tree))
    assert sorted(set(missing) - KNOWN_WITHOUT_ALL) == [], \
        "modules without __all__:\n" + "\n".join(sorted(set(missing) - KNOWN_WITHOUT_ALL))
    fixed = sorted(KNOWN_WITHOUT_ALL - set(missing))
    assert not fixed, f"now define __all__ (remove from KNOWN_WITHOUT_ALL): {fixed}"
