"""The tests beside a CPU hog: python -m bench.flaky [--passes 5] [--hogs 1] [PATH ...].

Runs the tests (default tests/integration) the way ./run-tests does, in its two parts (the rest
on two xdist workers, then the LAN and `alone` tests one at a time), PASSES times in a row,
while HOGS processes spin a core each. A test that fails only under load is a race against
the machine, and it can keep any submission from landing: find it here, not in CI. Prints a
table of the passes, the failed tests by name, and exits 1 if any pass failed. Each pass's
pytest output is kept in --logs. The LAN tests clear stale namespaces: run nothing else that
uses them beside this.
"""

from __future__ import annotations

import argparse
import platform
import re
import subprocess
import sys
import time
from pathlib import Path

from bench.run import table

ROOT = Path(__file__).resolve().parents[1]
PARTS = (("workers", ["-n", "2", "--dist", "loadgroup", "-m", "not lan and not alone"]),
         ("one at a time", ["-m", "lan or alone"]))


def part(args: list[str], paths: list[str], log: Path) -> tuple[int, float, str, list[str]]:
    """One pytest invocation: (exit code, wall seconds, its last line, the failed tests)."""
    start = time.monotonic()
    with open(log, "w") as out:
        rc = subprocess.call([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *args, *paths],
                             cwd=ROOT, stdout=out, stderr=subprocess.STDOUT)
    text = log.read_text(errors="replace")
    lines = text.strip().splitlines()
    failed = re.findall(r"^(?:FAILED|ERROR) (\S+)", text, re.MULTILINE)
    # pytest's exit 5: no test was selected in this part (e.g. a path without LAN tests)
    return (0 if rc == 5 else rc), time.monotonic() - start, (lines[-1] if lines else ""), failed


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("paths", nargs="*", default=["tests/integration"], help="what to run (default tests/integration)")
    ap.add_argument("--passes", type=int, default=5)
    ap.add_argument("--hogs", type=int, default=1, help="busy-looping processes beside the tests")
    ap.add_argument("--logs", type=Path, default=Path("/tmp/fleet-flaky"), help="where each pass's output goes")
    a = ap.parse_args()
    a.logs.mkdir(parents=True, exist_ok=True)
    print(f"machine: {platform.machine()}, {platform.system()} {platform.release()}, python "
          f"{platform.python_version()}; {a.hogs} hog(s); logs in {a.logs}", flush=True)
    hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(a.hogs)]
    rows, failures = [], []
    try:
        for k in range(1, a.passes + 1):
            row = [k]
            codes = []
            for name, args in PARTS:
                rc, wall, last, failed = part(args, a.paths, a.logs / f"pass{k}-{name.replace(' ', '-')}.log")
                codes.append(rc)
                row += [f"{wall:.0f} s", last[-60:]]
                failures += [(k, t) for t in failed]
            row.insert(1, "passed" if not any(codes) else "FAILED")
            rows.append(row)
            print("  " + " | ".join(map(str, row)), flush=True)
    finally:
        for h in hogs:
            h.kill()
            h.wait()
    table(f"the tests beside {a.hogs} CPU hog(s), {a.passes} passes", ["pass", "verdict", "workers",
                                                                      "its result", "one at a time", "its result"], rows)
    if failures:
        table("failed tests", ["pass", "test"], failures)
    return 1 if failures or any(r[1] != "passed" for r in rows) else 0


if __name__ == "__main__":
    sys.exit(main())
