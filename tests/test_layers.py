"""The import graph of ``pinclear/`` follows the layers: no edge upward, no cycle.

The graph is built from the source by ``ast`` (function-local and ``TYPE_CHECKING``
imports included, relative imports resolved), so it is the graph a reviewer reads, not
only the one a particular run happens to import. docs/architecture.md draws the layers.
"""

from __future__ import annotations

import ast
from collections.abc import Iterable, Mapping
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "pinclear"

#: Layers, lowest first. A module may import its own layer or any lower one. The key
#: of a module is its first component under ``pinclear`` (``pinclear.cli.pf`` -> ``cli``;
#: ``pinclear`` itself -> ``__init__``).
LAYERS: tuple[tuple[str, ...], ...] = (
    ("errors", "_validate", "_io", "_version", "_serialize", "_budget", "_toml", "_lock", "_lazy"),
    ("clearance",),
    ("limit_state",),
    ("mechanisms",),
    ("reliability",),
    ("loads",),
    ("api",),
    ("execution",),
    ("workspace",),
    ("decisions", "design", "iso9283"),
    ("viz", "plots"),
    ("paper",),
    ("cli", "__main__"),
    ("__init__",),
)

#: Edges allowed to go up a layer, and cycles allowed: none. An entry would need the
#: change that removes it beside it; the tests fail when one is added or one is gone.
KNOWN_UPWARD: frozenset[tuple[str, str]] = frozenset()
KNOWN_CYCLES: list[list[str]] = []


def module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _resolve(node: ast.ImportFrom, current: str, is_package: bool) -> str:
    if not node.level:
        return node.module or ""
    base = current.split(".")
    base = base if is_package else base[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join([*base, node.module] if node.module else base)


def imports_of(
    source: str, current: str, is_package: bool, modules: set[str], top: str = "pinclear"
) -> set[str]:
    """Every module of ``modules`` (under ``top``) that ``source`` imports anywhere:
    ``from a import b`` is an edge to ``a.b`` when that is a module, else to ``a``."""
    found: set[str] = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = _resolve(node, current, is_package)
            for alias in node.names:
                found.add(f"{base}.{alias.name}" if f"{base}.{alias.name}" in modules else base)
    return {name for name in found if name in modules and (name == top or name.startswith(top + "."))}


def import_graph(root: Path = PACKAGE) -> dict[str, set[str]]:
    """Module -> the package's modules it imports."""
    files = {module_name(p, root): p for p in root.rglob("*.py")}
    graph: dict[str, set[str]] = {}
    for name, path in files.items():
        source = path.read_text(encoding="utf-8")
        targets = imports_of(source, name, path.name == "__init__.py", set(files), root.name)
        graph[name] = targets - {name}
    return graph


def layer_key(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def layer_of(module: str, layers: Iterable[Iterable[str]] = LAYERS) -> int:
    key = layer_key(module)
    for i, layer in enumerate(layers):
        if key in layer:
            return i
    raise AssertionError(f"{module}: its layer {key!r} is not in LAYERS")


def upward_edges(graph: Mapping[str, set[str]], layers=LAYERS) -> set[tuple[str, str]]:
    return {(a, b) for a, bs in graph.items() for b in bs if layer_of(b, layers) > layer_of(a, layers)}


def _is_init(module: str, graph: Mapping[str, set[str]]) -> bool:
    return any(other.startswith(module + ".") for other in graph)


def cycles(graph: Mapping[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan). A package's
    ``__init__`` re-exporting its own submodules is not a cycle of design, so edges from
    a package to its own submodules are left out."""
    edges = {
        a: {b for b in bs if not (b.startswith(a + ".") and _is_init(a, graph))} for a, bs in graph.items()
    }
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in edges.get(v, ()):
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
                found.append(sorted(comp))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return found


def test_every_module_has_a_layer():
    for module in import_graph():
        layer_of(module)


def test_no_import_goes_up_a_layer():
    assert upward_edges(import_graph()) == KNOWN_UPWARD


def test_no_import_cycle():
    assert cycles(import_graph()) == KNOWN_CYCLES


def test_checker_flags_an_upward_edge_and_a_cycle(tmp_path):
    pkg = tmp_path / "pinclear"
    (pkg / "mechanisms").mkdir(parents=True)
    (pkg / "cli").mkdir()
    for init in (pkg, pkg / "mechanisms", pkg / "cli"):
        (init / "__init__.py").write_text("")
    (pkg / "errors.py").write_text("")
    (pkg / "cli" / "pf.py").write_text("from ..mechanisms import a\n")
    (pkg / "cli" / "tools.py").write_text("")
    # a function-local upward import, and a cycle a <-> b inside mechanisms
    (pkg / "mechanisms" / "a.py").write_text("from . import b\n\ndef f():\n    from ..cli.tools import x\n")
    (pkg / "mechanisms" / "b.py").write_text("import pinclear.mechanisms.a\nfrom pinclear.errors import X\n")
    graph = import_graph(pkg)
    assert graph["pinclear.cli.pf"] == {"pinclear.mechanisms.a"}
    assert upward_edges(graph) == {("pinclear.mechanisms.a", "pinclear.cli.tools")}
    assert cycles(graph) == [["pinclear.mechanisms.a", "pinclear.mechanisms.b"]]


def test_the_design_families_name_the_paper_without_importing_it():
    """decisions.families reaches the paper's builders through its registry: importing it
    loads no paper module; naming the family does; a registered family is found too."""
    import os
    import subprocess
    import sys

    code = (
        "import sys\nfrom pinclear.decisions import families\n"
        "assert not [m for m in sys.modules if m.startswith('pinclear.paper')]\n"
        "from types import SimpleNamespace as V\n"
        "b = families.family_builder({'family': 'paper_3r'}, [V(name='t')], None, 1e-3)\n"
        "assert 'pinclear.paper.family' in sys.modules and callable(b)\n"
        "families.register_family('mine', ['w'], lambda f, d, names, region, e: ('built', f, names))\n"
        "got = families.family_builder({'family': 'mine'}, [V(name='w')], None, 1e-3)\n"
        "assert got == ('built', 'mine', ('w',))\n"
    )
    env = {"PYTHONPATH": str(PACKAGE.parent), "OPENBLAS_NUM_THREADS": "1"}
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env={**os.environ, **env}
    )
    assert out.returncode == 0, out.stderr
