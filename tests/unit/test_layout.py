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
SHARED = ("fleet/control", "fleet/wire", "fleet/config.py", "fleet/errors.py", "fleet/__init__.py")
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
