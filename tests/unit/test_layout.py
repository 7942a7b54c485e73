"""The layout is the architecture: a process on a robot (agents/) or the tracker host
(tracker_sim/) must not pull in the supervisor side (fleet.run) or analysis (fleet.analysis)."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
ROBOT_SIDE_ALLOWED = ("fleet.control", "fleet.wire", "fleet.config", "fleet.errors", "fleet.cli")
# what the robot side itself imports through fleet.*: these must stay clear of run/ and analysis/
SHARED = ("fleet/control", "fleet/wire", "fleet/config", "fleet/errors.py", "fleet/__init__.py")
FORBIDDEN = ("fleet.run", "fleet.analysis", "fleet.sim")


def imported_modules(path: Path) -> list[tuple[int, str]]:
    """Every module an import statement in path names (top level and inside functions)."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.append((node.lineno, node.module))
            # "from fleet import run" names the module fleet.run
            found += [(node.lineno, f"{node.module}.{a.name}") for a in node.names if node.module == "fleet"]
    return found


def files(*parts: str) -> list[Path]:
    out = []
    for p in parts:
        q = ROOT / p
        out += sorted(q.rglob("*.py")) if q.is_dir() else [q]
    return out


def under(name: str, prefixes) -> bool:
    return any(name == p or name.startswith(p + ".") for p in prefixes)


def test_robot_side_imports_only_control_wire_config_errors():
    bad = []
    for path in files("agents", "tracker_sim"):
        for line, mod in imported_modules(path):
            if mod.startswith("fleet") and mod != "fleet" and not under(mod, ROBOT_SIDE_ALLOWED):
                bad.append(f"{path.relative_to(ROOT)}:{line} imports {mod}")
    assert bad == []


def test_shared_packages_never_import_the_supervisor_side():
    bad = []
    for path in files(*SHARED):
        for line, mod in imported_modules(path):
            if under(mod, FORBIDDEN):
                bad.append(f"{path.relative_to(ROOT)}:{line} imports {mod}")
    assert bad == []


def test_loading_the_agent_and_tracker_loads_no_supervisor_module():
    # the import graph as Python really walks it (lazy imports in the CLI entry included)
    code = ("import sys, agents.node, tracker_sim.node, fleet.cli.main as m; m.build_parser(); "
            "print('\\n'.join(m for m in sys.modules if m.startswith(('fleet.run', 'fleet.analysis', 'fleet.sim'))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == ""


def test_every_package_says_what_lives_there():
    for pkg in ("fleet/control", "fleet/wire", "fleet/run", "fleet/analysis", "fleet/cli"):
        doc = ast.get_docstring(ast.parse((ROOT / pkg / "__init__.py").read_text()))
        assert doc and len(doc) > 40, pkg


def _module_of(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def test_no_import_circles():
    """No module imports (at the top or inside a function) one that imports it back, however
    far round: each package's layers point one way (a lazy import that closes a circle was how
    the cli, the config loader and the sweeps, and two benchmarks, reached each other)."""
    paths = files("fleet", "agents", "tracker_sim", "bench")
    mods = {_module_of(p): p for p in paths}
    edges: dict[str, set[str]] = {m: set() for m in mods}
    for m, path in mods.items():
        for _line, name in imported_modules(path):
            while name and name not in mods:  # "from a.b import c": the module a.b (c a name in it)
                name = name.rpartition(".")[0]
            if name and name != m:
                edges[m].add(name)
    # Tarjan's strongly connected components: any of more than one module is a circle
    index, low, stack, on, circles = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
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
                circles.append(sorted(comp))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    # a package's __init__ that re-exports its modules is not a circle with them
    circles = [c for c in circles if not all(m == c[0] or m.startswith(c[0] + ".") for m in c)]
    assert circles == []
