"""The floors of docs/index.md, checked on the source: reducer (floor 1) imports no other package of the suite;
lumped, mbsim and fe (floor 2) import reducer and never each other; comparison and studies (floor 3) import the
floors below, studies may import comparison but never the reverse; the command line (cli, floor 4) may import
everything and nothing imports it. No package has an import cycle among its own modules."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("reducer", "lumped", "mbsim", "fe", "comparison", "studies", "cli")
FLOORS = {1: ("reducer",), 2: ("lumped", "mbsim", "fe"), 3: ("comparison", "studies"), 4: ("cli",)}
ALLOWED = {
    "reducer": {"reducer"},
    "lumped": {"reducer", "lumped"},
    "mbsim": {"reducer", "mbsim"},
    "fe": {"reducer", "fe"},
    "comparison": {"reducer", "lumped", "mbsim", "fe", "comparison"},
    "studies": {"reducer", "lumped", "mbsim", "fe", "comparison", "studies"},
    "cli": set(PACKAGES),
}


def _suite_imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        else:
            continue
        found |= {n.split(".")[0] for n in names if n.split(".")[0] in PACKAGES}
    return found


@pytest.mark.parametrize("package", PACKAGES)
def test_imports_run_one_way(package):
    offenders = {}
    for path in sorted((ROOT / package).rglob("*.py")):
        bad = _suite_imports(path) - ALLOWED[package]
        if bad:
            offenders[str(path.relative_to(ROOT))] = sorted(bad)
    assert not offenders, f"{package}/ imports what it must not: {offenders}"


def test_the_floors_are_the_allowed_imports():
    """Every package is on one floor and may import its own floor's packages only where ALLOWED says (studies ->
    comparison), the floors below always, the floors above never; the setup's code packages are these."""
    floor = {p: f for f, packages in FLOORS.items() for p in packages}
    assert sorted(floor) == sorted(PACKAGES)
    for package, allowed in ALLOWED.items():
        assert {p for p in PACKAGES if floor[p] < floor[package]} <= allowed, package
        assert not {p for p in allowed if floor[p] > floor[package]}, package
    assert "comparison" in ALLOWED["studies"] and "studies" not in ALLOWED["comparison"]
    assert not [p for p in PACKAGES if p != "cli" and "cli" in ALLOWED[p]]  # nothing imports the command line
    setup = ast.parse((ROOT / "setup.py").read_text(encoding="utf-8"))
    code = next(ast.literal_eval(n.value) for n in setup.body if isinstance(n, ast.Assign)
                and any(getattr(t, "id", None) == "CODE" for t in n.targets))
    assert tuple(code) == PACKAGES


def test_benchmarks_import_no_command_line_and_no_comparison():
    for path in sorted((ROOT / "benchmarks").glob("*.py")):
        assert not {"comparison", "studies", "cli"} & _suite_imports(path), path


def _module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _import_graph(package: str, root: Path = ROOT) -> dict[str, set[str]]:
    """{module: modules of ``package`` it imports}, every import statement counted (at module level, inside
    functions or under ``if``: an import inside a function hides a cycle, it does not remove it). ``from a import
    b`` is an edge to ``a.b`` when that is a module, else to ``a``; relative imports are resolved. Importing
    ``a.b.c`` runs the packages ``a`` and ``a.b`` first, so they are edges too, except the importing module's own
    parent packages (already initialised, or initialising, when it runs)."""
    files = {_module_name(p, root): p for p in sorted((root / package).rglob("*.py"))}
    graph = {}
    for name, path in files.items():
        is_pkg = path.name == "__init__.py"
        here = name if is_pkg else name.rpartition(".")[0]
        edges = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = here.split(".")[: len(here.split(".")) - (node.level - 1)]
                    base = ".".join(up + ([base] if base else []))
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in files else base for a in node.names]
            else:
                continue
            for t in targets:
                parts = t.split(".")
                for k in range(1, len(parts) + 1):
                    dep = ".".join(parts[:k])
                    own_parent = name.startswith(dep + ".") or dep == here
                    if dep in files and dep != name and not (k < len(parts) and own_parent):
                        edges.add(dep)
        graph[name] = edges
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle of ``graph`` (as the list of modules round it), None when there is none."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(node):
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt]
            if nxt not in state:
                found = visit(nxt)
                if found:
                    return found
        path.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state:
            found = visit(node)
            if found:
                return found
    return None


@pytest.mark.parametrize("package", PACKAGES)
def test_no_import_cycle_inside_a_package(package):
    cycle = _cycle(_import_graph(package))
    assert cycle is None, f"{package}/ has an import cycle: {' -> '.join(cycle)}"


def test_the_cycle_check_finds_a_cycle_hidden_in_a_function(tmp_path):
    """The check can fail: ``a`` importing ``b`` inside a function while ``b`` imports ``a`` (the pattern of
    mbsim's builder and calibrate before the contact interface) is a cycle; so are relative imports."""
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "a.py").write_text("def f():\n    from pkg import b\n    return b\n")
    (pkg / "b.py").write_text("from pkg.sub.c import X\n")
    (pkg / "sub" / "c.py").write_text("from .. import a\nX = 1\n")
    graph = _import_graph("pkg", tmp_path)
    assert graph["pkg.a"] == {"pkg.b"} and graph["pkg.sub.c"] == {"pkg.a"}
    assert _cycle(graph) == ["pkg.a", "pkg.b", "pkg.sub.c", "pkg.a"]
    (pkg / "sub" / "c.py").write_text("X = 1\n")
    assert _cycle(_import_graph("pkg", tmp_path)) is None
    # importing pkg.sub.c runs pkg/sub/__init__.py first: if that imports pkg.b back, it is a cycle
    (pkg / "sub" / "__init__.py").write_text("from pkg import b\n")
    assert _cycle(_import_graph("pkg", tmp_path)) == ["pkg.b", "pkg.sub", "pkg.b"]
    # a package's own submodules importing each other through it are not (the package initialises first)
    (pkg / "sub" / "__init__.py").write_text("from pkg.sub import c\n")
    (pkg / "sub" / "d.py").write_text("from pkg.sub.c import X\n")
    assert _cycle(_import_graph("pkg", tmp_path)) is None


def test_every_code_package_is_shipped_in_the_wheel():
    """setup.py's CODE names the top-level packages the wheel carries; a new package folder left out of it would
    import from a checkout and be missing from every installed copy."""
    import re

    text = (ROOT / "setup.py").read_text()
    shipped = set(re.findall(r'"(\w+)"', re.search(r"^CODE = \((.*)\)$", text, re.M).group(1)))
    found = {p.parent.name for p in ROOT.glob("*/__init__.py")} - {"tests", "benchmarks", "build"}
    assert found <= shipped, f"package folders missing from setup.py's CODE: {sorted(found - shipped)}"
