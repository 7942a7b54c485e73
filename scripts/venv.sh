#!/usr/bin/env bash
# Create .venv and install the project (with the test, plot and ros2 extras) when missing or stale.
# Sourced by ./run-experiment and ./run-tests; needs only python3 (>= 3.11). Says in one line
# what it is doing; pip's own output goes to .venv/install.log and is shown only if it fails.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="$here/.venv"
stamp="$venv/.fleet-installed"
if [ ! -x "$venv/bin/python" ]; then
  echo "fleet: creating $venv (first run) ..." >&2
  python3 -m venv "$venv"
fi
if [ ! -f "$stamp" ] || [ "$here/pyproject.toml" -nt "$stamp" ]; then
  echo "fleet: installing fleet and its dependencies into $venv (about a minute; log: $venv/install.log) ..." >&2
  if ! { "$venv/bin/python" -m pip install --upgrade pip && "$venv/bin/python" -m pip install -e "$here[test,plots,ros2]"; } \
      >"$venv/install.log" 2>&1; then
    echo "fleet: the install failed; the end of $venv/install.log:" >&2
    tail -n 30 "$venv/install.log" >&2
    exit 1
  fi
  touch "$stamp"
  echo "fleet: installed; fleet is $venv/bin/fleet (or: source $venv/bin/activate)" >&2
fi
export PATH="$venv/bin:$PATH"
