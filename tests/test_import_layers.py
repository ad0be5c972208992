"""Imports point one way: between the top-level folders (DESIGN.md's layout table) and between the capability
sub-packages inside a folder (no package cycle, e.g. sessions/recording ↔ sessions/reconstruct).

Every ``import`` counts, including those inside functions (a deferred import is still a dependency). The
sources are read as text (ast), so nothing is imported and a failure names the file and line of each import
that closes the cycle.
"""

from __future__ import annotations

import ast
from collections import defaultdict
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FOLDERS = ("pipeline", "drivers", "sessions", "server", "firmware")
# what each folder may import from the others (DESIGN.md, "Layout"); firmware/ holds the simulator's Python helpers
MAY_IMPORT = {
    "pipeline": set(),
    "drivers": {"pipeline"},
    "sessions": {"pipeline"},
    "server": {"pipeline", "drivers", "sessions"},
    "firmware": {"pipeline", "drivers"},
}
# sub-package cycles known today, outside this test's owner's folders; a new one fails.  pipeline/stereo/camera.py
# imports calibration.dlt.decompose_projection inside a method (calibration builds on stereo's Camera).
KNOWN_CYCLES = {"pipeline": {frozenset({"stereo", "calibration"})}}

Edge = tuple[str, str, str]  # (from sub-package, to sub-package, "file:line")


def _imports(path: Path) -> list[tuple[str, int]]:
    """Absolute ``tankside.…`` module names imported by ``path`` (relative imports resolved), with their lines."""
    rel = path.relative_to(ROOT).with_suffix("")
    package = ["tankside", *rel.parts[:-1]]
    out = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out += [(a.name, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = package[: len(package) - node.level + 1] if node.level else []
            module = ".".join([*base, *(node.module.split(".") if node.module else [])])
            out.append((module, node.lineno))
            out += [(f"{module}.{a.name}", node.lineno) for a in node.names]  # `from pkg import module`
    return [(m, line) for m, line in out if m.startswith("tankside.")]


def _sources(folder: str) -> list[Path]:
    return sorted(p for p in (ROOT / folder).rglob("*.py") if "migrations" not in p.parts)


def subpackage_edges(folder: str) -> list[Edge]:
    """Imports from one sub-package of ``folder`` into another (a top-level module of the folder is no package)."""
    subs = {p.name for p in (ROOT / folder).iterdir() if (p / "__init__.py").is_file()}
    edges = []
    for path in _sources(folder):
        parts = path.relative_to(ROOT / folder).parts
        if len(parts) < 2 or parts[0] not in subs:
            continue
        for module, line in _imports(path):
            names = module.split(".")
            if len(names) > 2 and names[1] == folder and names[2] in subs and names[2] != parts[0]:
                edges.append((parts[0], names[2], f"{path.relative_to(ROOT)}:{line}"))
    return edges


def cycles(edges: list[Edge]) -> list[set[str]]:
    """Strongly connected components of more than one sub-package (Tarjan)."""
    graph: dict[str, set[str]] = defaultdict(set)
    for a, b, _ in edges:
        graph[a].add(b)
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found: list[set[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = set()
            while True:
                w = stack.pop()
                comp.add(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(comp)

    for v in list(graph):
        if v not in index:
            visit(v)
    return found


def test_cycle_finder_finds_a_cycle_and_names_none_in_a_chain() -> None:
    chain = [("a", "b", "x:1"), ("b", "c", "x:2")]
    assert cycles(chain) == []
    assert cycles([*chain, ("c", "a", "x:3"), ("c", "d", "x:4")]) == [{"a", "b", "c"}]


@pytest.mark.parametrize("folder", ["sessions", "server", "pipeline", "drivers"])
def test_no_package_cycle_between_subpackages(folder: str) -> None:
    edges = subpackage_edges(folder)
    bad = [c for c in cycles(edges) if frozenset(c) not in KNOWN_CYCLES.get(folder, set())]
    where = [f"{a} -> {b} ({at})" for c in bad for a, b, at in edges if a in c and b in c]
    assert not bad, f"{folder}: sub-packages import each other {bad}:\n" + "\n".join(where)


def test_sessions_subpackages_have_edges_to_check() -> None:
    """The walk sees the imports it guards (a broken walk would pass the cycle test vacuously)."""
    pairs = {(a, b) for a, b, _ in subpackage_edges("sessions")}
    assert {("recording", "archive"), ("reconstruct", "archive"), ("recording", "reconstruct")} <= pairs


@pytest.mark.parametrize("folder", FOLDERS)
def test_folders_import_only_the_layers_below(folder: str) -> None:
    bad = []
    for path in _sources(folder):
        for module, line in _imports(path):
            other = module.split(".")[1]
            if other in MAY_IMPORT and other != folder and other not in MAY_IMPORT[folder]:
                bad.append(f"{path.relative_to(ROOT)}:{line} imports {module}")
    assert not bad, f"{folder}/ may import only {sorted(MAY_IMPORT[folder])}:\n" + "\n".join(bad)


def test_the_moved_journal_is_imported_from_its_new_place() -> None:
    """sessions/recording/journal.py moved to sessions/archive/journal.py; nothing imports the old place."""
    users = sorted(
        {
            f"{p.relative_to(ROOT)}:{line}"
            for folder in (*FOLDERS, "tests")
            for p in _sources(folder)
            for module, line in _imports(p)
            if module.startswith("tankside.sessions.recording.journal")
        }
    )
    assert not users, "import Journal from tankside.sessions.archive.journal:\n" + "\n".join(users)
    assert not (ROOT / "sessions" / "recording" / "journal.py").exists()


def test_every_sessions_module_is_imported_by_a_test() -> None:
    """Issue 18: each ``sessions`` module is tested directly, not only through the CLI or the API."""
    imported = {m for p in _sources("tests") for m, _ in _imports(p)}
    modules = {
        "tankside." + ".".join(p.relative_to(ROOT).with_suffix("").parts)
        for p in _sources("sessions")
        if p.name != "__init__.py"
    }
    assert not sorted(modules - imported), f"sessions modules no test imports: {sorted(modules - imported)}"


def test_no_two_test_files_share_a_name() -> None:
    """pytest imports test files by their base name (no packages under tests/): a second test_x.py anywhere stops
    the whole suite at collection, which running one folder at a time does not show."""
    seen: dict[str, list[str]] = {}
    for p in (ROOT / "tests").rglob("test_*.py"):
        seen.setdefault(p.name, []).append(str(p.relative_to(ROOT)))
    assert not {n: ps for n, ps in seen.items() if len(ps) > 1}
