#!/usr/bin/env bash
# Create .venv and install the project (with test and plot extras) when missing or stale.
# Sourced by ./run-experiment and ./run-tests; needs only python3 (>= 3.11).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="$here/.venv"
stamp="$venv/.fleet-installed"
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
fi
if [ ! -f "$stamp" ] || [ "$here/pyproject.toml" -nt "$stamp" ]; then
  "$venv/bin/python" -m pip install --quiet --upgrade pip >&2
  "$venv/bin/python" -m pip install --quiet -e "$here[test,plots]" >&2
  touch "$stamp"
fi
export PATH="$venv/bin:$PATH"
