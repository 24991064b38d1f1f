"""The package's layout: no module imports, directly or through others, one that imports it
(an import inside a function counts; one made only for type checking does not), and no module
is longer than :data:`MAX_LINES` but the few of :data:`LONG_MODULES`, each with its reason."""

from __future__ import annotations

import ast
from pathlib import Path

import charanim

ROOT = Path(charanim.__file__).parent

#: Longest module, in lines: one idea per module reads in one sitting. The issue asks for
#: "about 500"; the longest modules that hold one idea (matting.py, motion/mapping.py,
#: edit/session.py, shapes/templates.py) are 505-520 lines, and the limit leaves them room.
MAX_LINES = 550

#: Modules allowed over MAX_LINES, and why. Each entry must still be over the limit: split a
#: module, and its entry goes.
LONG_MODULES: dict[str, str] = {}


def _modules() -> dict[str, Path]:
    out = {}
    for path in ROOT.rglob("*.py"):
        parts = ["charanim", *path.relative_to(ROOT).with_suffix("").parts]
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = path
    return out


def _type_checking_only(node: ast.AST, parents: dict[ast.AST, ast.AST]) -> bool:
    while node in parents:
        node = parents[node]
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            return True
    return False


def import_graph() -> dict[str, set[str]]:
    """Module -> the package's modules it imports (the package's own face left out: every
    import of a submodule runs it, which says nothing of the design)."""
    modules = _modules()
    graph: dict[str, set[str]] = {name: set() for name in modules}
    for name, path in modules.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        parents = {child: node for node in ast.walk(tree) for child in ast.iter_child_nodes(node)}
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        for node in ast.walk(tree):
            targets = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = package.split(".")[: len(package.split(".")) - node.level + 1]
                    base = ".".join([*up, base] if base else up)
                for a in node.names:
                    sub = f"{base}.{a.name}"
                    targets.append(sub if sub in modules else base)
            if not targets or _type_checking_only(node, parents):
                continue
            for t in targets:
                while t and t not in modules:  # charanim.x.y where y is a name: x
                    t = t.rpartition(".")[0]
                if t and t not in ("charanim", name):
                    graph[name].add(t)
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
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


def test_the_finder_finds_a_cycle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycle_in_the_package():
    graph = import_graph()
    assert "charanim.api" in graph["charanim.scene.stage"]  # the graph sees function imports
    assert "charanim.character" in graph["charanim.animate.frames"]
    assert cycles(graph) == []


def _lines(path: Path) -> int:
    return len(path.read_text(encoding="utf-8").splitlines())


def test_no_module_is_over_the_limit():
    sizes = {name: _lines(path) for name, path in _modules().items()}
    assert 400 < sizes["charanim.shapes.fit"] <= MAX_LINES  # the count is real
    long = {name: n for name, n in sizes.items() if n > MAX_LINES and name not in LONG_MODULES}
    assert long == {}, f"modules over {MAX_LINES} lines: split them by idea"


def test_the_allow_list_is_still_needed():
    sizes = {name: _lines(path) for name, path in _modules().items()}
    stale = [name for name in LONG_MODULES if sizes.get(name, 0) <= MAX_LINES]
    assert stale == [], f"no longer over {MAX_LINES} lines: remove from LONG_MODULES"
