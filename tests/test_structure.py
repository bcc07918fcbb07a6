"""The shape of the house: the import graph, the public names, a repository that stands alone.

Source: the architecture issue's rules (docs/architecture.md): packages by stage; no import
circle; no module imports another package's private (``_``) names; no function-level import
that breaks no cycle; no module over about 500 lines; each package's ``__init__`` names its
public API; the top-level API stays callable however the submodules were imported; no tracked
file names an absolute path of a machine or a document outside the repository.
"""

from __future__ import annotations

import ast
import importlib
import pkgutil
import re
import subprocess
import sys
import types
from pathlib import Path

import pytest

import workbench

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "workbench"

#: Function-level imports kept on purpose, with the reason.
LAZY_ON_PURPOSE = {
    "workbench.cli": "start-up time: `workbench --help` must not import CasADi, cvxpy or matplotlib",
    "workbench": "PEP 562: heavy packages are imported on first use of their names",
}
#: Modules allowed above the size aim, with the reason.
LONG_ON_PURPOSE: dict[str, str] = {}
MAX_LINES = 520


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    name = ".".join(parts)
    return name.removesuffix(".__init__")


def _package_of(path: Path, name: str) -> str:
    return name if path.name == "__init__.py" else name.rsplit(".", 1)[0]


def _resolve(node: ast.ImportFrom, package: str) -> str:
    if not node.level:
        return node.module or ""
    base = package.split(".")[: len(package.split(".")) - node.level + 1]
    return ".".join(base + ([node.module] if node.module else []))


def _is_module(name: str) -> bool:
    rel = Path(*name.split("."))
    return (ROOT / rel.with_suffix(".py")).exists() or (ROOT / rel / "__init__.py").exists()


class _Imports(ast.NodeVisitor):
    """Imports of workbench modules, each marked top-level or inside a function."""

    def __init__(self, package: str):
        self.package = package
        self.depth = 0
        self.type_checking = 0
        self.found: list[tuple[str, tuple[str, ...], bool, int]] = []  # (module, names, in_function, line)

    def visit_FunctionDef(self, node):
        self.depth += 1
        self.generic_visit(node)
        self.depth -= 1

    visit_AsyncFunctionDef = visit_FunctionDef

    def visit_If(self, node):
        guard = isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING"
        self.type_checking += guard
        self.generic_visit(node)
        self.type_checking -= guard

    def visit_ImportFrom(self, node):
        if self.type_checking:
            return
        module = _resolve(node, self.package)
        if module.split(".")[0] != "workbench":
            return
        names = tuple(a.name for a in node.names)
        # `from . import signals` imports a module
        subs = [f"{module}.{n}" for n in names if _is_module(f"{module}.{n}")]
        for s in subs:
            self.found.append((s, (), self.depth > 0, node.lineno))
        rest = tuple(n for n in names if not _is_module(f"{module}.{n}"))
        if rest or not subs:
            self.found.append((module, rest, self.depth > 0, node.lineno))

    def visit_Import(self, node):
        if self.type_checking:
            return
        for a in node.names:
            if a.name.split(".")[0] == "workbench":
                self.found.append((a.name, (), self.depth > 0, node.lineno))


def _graph():
    """module -> list of (imported module, names, in_function, line)."""
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        name = _module_name(path)
        v = _Imports(_package_of(path, name))
        v.visit(ast.parse(path.read_text()))
        out[name] = v.found
    return out


GRAPH = _graph()


def _top_level_edges():
    edges = {m: set() for m in GRAPH}
    for m, imports in GRAPH.items():
        for target, _names, in_function, _line in imports:
            if not in_function and target in GRAPH and target != m:
                edges[m].add(target)
    # importing a.b.c runs a/__init__ and a/b/__init__ first
    for m in list(edges):
        for target in list(edges[m]):
            parts = target.split(".")
            for k in range(1, len(parts)):
                parent = ".".join(parts[:k])
                if parent in GRAPH and parent != m and not m.startswith(parent + "."):
                    edges[m].add(parent)
    return edges


def _reaches(edges, start: str, goal: str) -> bool:
    seen, todo = set(), [start]
    while todo:
        m = todo.pop()
        if m == goal:
            return True
        if m in seen:
            continue
        seen.add(m)
        todo.extend(edges.get(m, ()))
    return False


def test_the_graph_sees_the_imports():
    """The walker itself: known top-level arrows are found (else every check below is empty)."""
    edges = _top_level_edges()
    assert "workbench.model.helicopter" in edges["workbench.simulation.closed_loop"]
    assert "workbench.signals" in edges["workbench.simulation.closed_loop"]
    assert "workbench.design.laws" in edges["workbench.design.ism"]
    assert any(in_f for _t, _n, in_f, _l in GRAPH["workbench.cli"])


def test_no_import_circle():
    """No module reaches itself through top-level imports (Tarjan's strongly connected sets)."""
    edges = _top_level_edges()
    index, low, stack, on, cycles, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in edges[v]:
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
                cycles.append(sorted(comp))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    # a package importing its own submodules in __init__ while a submodule imports a sibling
    # through the package is not a circle of meaning; none is expected here at all
    assert cycles == [], f"import circles: {cycles}"


#: The stages in the order of the flow (docs/architecture.md#rules): a module may import its
#: own stage and the ones before it, never one after it.
STAGES = ("errors", "config", "signals", "lazy", "notebook", "model", "design", "simulation",
          "identification", "verification", "study", "campaign", "report", "codegen", "cli")


def _stage(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in STAGES else None


def test_imports_run_down_the_flow():
    """model imports nothing above it, design imports model, simulation design and model, and
    study, campaign, report come after: no module-level import runs up the flow."""
    bad = []
    for m, imports in GRAPH.items():
        for target, _names, in_function, line in imports:
            a, b = _stage(m), _stage(target)
            if a and b and not in_function and STAGES.index(b) > STAGES.index(a):
                bad.append(f"{m}:{line} imports {target}, a later stage")
    assert bad == []
    assert _stage("workbench.simulation.closed_loop") == "simulation"  # the walker sees the stages


def _package(module: str) -> str:
    """The stage package a module belongs to (workbench.X), or workbench for top-level files."""
    parts = module.split(".")
    return ".".join(parts[:2]) if len(parts) > 2 or (ROOT / "workbench" / parts[-1] / "__init__.py").exists() \
        else "workbench"


def test_no_module_imports_another_packages_private_names():
    """A ``_name`` is private to its package: never imported from another one."""
    bad = []
    for m, imports in GRAPH.items():
        for target, names, _in_f, line in imports:
            for n in names:
                if n.startswith("_") and not n.startswith("__") and _package(target) != _package(m):
                    bad.append(f"{m}:{line} imports {target}.{n}")
    assert bad == []


def test_no_function_level_import_that_breaks_no_cycle():
    """A function-level import is there to break a cycle (or on purpose, listed with its reason):
    hoisting it to the top of its module would make the imported module reach it back."""
    edges = _top_level_edges()
    bad = []
    for m, imports in GRAPH.items():
        if m in LAZY_ON_PURPOSE:
            continue
        for target, _names, in_function, line in imports:
            if in_function and target in GRAPH and not _reaches(edges, target, m):
                bad.append(f"{m}:{line} imports {target} inside a function, which breaks no cycle")
    assert bad == []


def test_modules_stay_small():
    """One concept per module, no module over about 500 lines."""
    long = {
        _module_name(p): n for p in PACKAGE.rglob("*.py")
        if (n := len(p.read_text().splitlines())) > MAX_LINES and _module_name(p) not in LONG_ON_PURPOSE
    }
    assert long == {}


def _all_modules():
    return sorted(m.name for m in pkgutil.walk_packages(workbench.__path__, "workbench."))


def test_every_package_names_its_public_api():
    """Each package's ``__init__`` has ``__all__``, and every name in it resolves to an object
    that is not one of its submodules (a submodule of the same name would replace it)."""
    for info in pkgutil.walk_packages(workbench.__path__, "workbench."):
        if not info.ispkg:
            continue
        pkg = importlib.import_module(info.name)
        assert isinstance(getattr(pkg, "__all__", None), (list, tuple)) and pkg.__all__, info.name
        for name in pkg.__all__:
            assert hasattr(pkg, name), f"{info.name}.__all__ names {name}, which it lacks"


def test_api_stays_callable_after_every_submodule_is_imported():
    """``wb.verify``, ``wb.simulate``, ``wb.compare``, ``wb.load_design``, ``wb.load_airframe``
    are functions however the submodules were imported (a package named like one of them would
    turn it into a module on import)."""
    for name in _all_modules():
        importlib.import_module(name)
    import workbench as wb

    for name in ("verify", "simulate", "compare", "load_design", "load_airframe", "load_study",
                 "error_systems", "run_study", "run_campaign", "generate_c"):
        obj = getattr(wb, name)
        assert callable(obj) and not isinstance(obj, types.ModuleType), name
    for info in pkgutil.walk_packages(workbench.__path__, "workbench."):
        if info.ispkg:
            pkg = importlib.import_module(info.name)
            for name in pkg.__all__:
                obj = getattr(pkg, name)
                assert not isinstance(obj, types.ModuleType), f"{info.name}.{name} is a module"


def test_no_package_exports_a_name_of_its_own_submodule():
    """A package whose ``__all__`` names a function ``f`` has no submodule ``f``: importing
    that submodule would make ``package.f`` the module (the bug of ``wb.verify`` once)."""
    for info in pkgutil.walk_packages(workbench.__path__, "workbench."):
        if info.ispkg:
            pkg = importlib.import_module(info.name)
            subs = {m.name for m in pkgutil.iter_modules(pkg.__path__)}
            assert subs.isdisjoint(pkg.__all__), (info.name, subs & set(pkg.__all__))


def test_no_subpackage_shadows_a_top_level_name():
    """No direct child of ``workbench`` is named like a name of the top-level API."""
    children = {m.name for m in pkgutil.iter_modules(workbench.__path__)}
    assert children.isdisjoint(set(workbench.__all__)), children & set(workbench.__all__)


def _tracked_text_files():
    out = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True).stdout
    for rel in out.decode().split("\0"):
        p = ROOT / rel
        if rel and p.is_file():
            try:
                yield rel, p.read_text()
            except UnicodeDecodeError:
                continue


# spelled in pieces so that this file does not match itself
_ABSOLUTE = re.compile(r"(^|[^A-Za-z0-9_.~])/(" + "|".join(["wo" + "rk", "ho" + "me", "fa" + "rm", "ro" + "ot"]) + r")/")
_OUTSIDE = re.compile("|".join([r"NOTES" + r"\.md", r"shared/" + "paper", r"shared/" + "reviews", r"\.\./" + "shared"]))


def test_no_tracked_file_names_an_absolute_path_or_an_outside_document():
    """Every citation points into the repository; no machine's absolute path is written down."""
    if not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    bad = []
    for rel, text in _tracked_text_files():
        for i, line in enumerate(text.splitlines(), 1):
            if _ABSOLUTE.search(line) or _OUTSIDE.search(line):
                bad.append(f"{rel}:{i}: {line.strip()[:100]}")
    assert bad == []


def test_the_path_checks_have_teeth():
    """The two patterns above match what they must (planted lines)."""
    assert _ABSOLUTE.search("see /" + "work/main/x.py") and _ABSOLUTE.search('"/' + 'home/u/x"')
    assert not _ABSOLUTE.search("docs/paper-notes.md#item-6") and not _ABSOLUTE.search("a/work/b")
    assert _OUTSIDE.search("NOTES" + ".md item 6") and _OUTSIDE.search("../" + "shared/DESIGN.md")


def test_importing_workbench_leaves_matplotlib_alone():
    """``import workbench`` and ``import workbench.report`` do not choose a matplotlib backend;
    the report renders through ``matplotlib.figure.Figure`` (Agg) only while it renders."""
    code = (
        "import matplotlib, sys\n"
        "matplotlib.use('svg')\n"
        "import workbench, workbench.report\n"
        "from workbench.report.figures import figure_png\n"
        "from matplotlib.figure import Figure\n"
        "fig = Figure(); fig.subplots().plot([0, 1], [1, 0]); png = figure_png(fig)\n"
        "print(matplotlib.get_backend(), png[:4] == b'\\x89PNG')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == ["svg", "True"], out
