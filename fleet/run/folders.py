"""A run's folder (pure file-system work): its id, the refusal of a folder that already holds
a run, and a new folder claimed under runs/ when no --out is given."""

from __future__ import annotations

import os
from datetime import datetime, timezone
from pathlib import Path

from fleet.config import Experiment
from fleet.errors import StartupError

# what a run folder holds once a run has used it: such a folder is never reused
RUN_FILES = ("experiment.yaml", "resolved.json", "run.json", "run.mcap", "run.mcap.part", "summary.json",
             "secrets", "logs", "pids.json")


def run_id(exp: Experiment) -> str:
    return f"{exp.name}-{datetime.now(timezone.utc).strftime('%Y%m%d-%H%M%S')}"


def check_run_folder(folder: Path) -> None:
    """Refuse (StartupError) a folder that already holds a run: its files, and above all its
    secrets, are never trusted or reused."""
    if folder.exists() and not folder.is_dir():
        raise StartupError(f"--out {folder}: exists and is not a folder")
    found = [name for name in RUN_FILES if (folder / name).exists() or (folder / name).is_symlink()]
    if found:
        raise StartupError(f"--out {folder}: already holds a run ({', '.join(found)}); give a new folder")
    if folder.is_dir():
        held = sorted(p.name for p in folder.iterdir())
        if held:
            shown = ", ".join(held[:3]) + (", ..." if len(held) > 3 else "")
            raise StartupError(f"--out {folder}: is not empty ({shown}); give a new or empty folder")


def claim_run_folder(exp: Experiment, runs: Path) -> tuple[str, Path]:
    """The run id and its new folder under runs/ when no --out was given: <name>-<stamp>, or
    <name>-<stamp>-2, -3, ... when another run took that second's folder (made here, at once,
    so two runs started together never share one)."""
    runs.mkdir(parents=True, exist_ok=True)
    base = run_id(exp)
    for k in range(1, 1000):
        run = base if k == 1 else f"{base}-{k}"
        try:
            os.mkdir(runs / run, 0o755)
        except FileExistsError:
            continue
        except OSError as exc:
            raise StartupError(f"{runs}: cannot make the run folder: {exc.strerror}") from None
        return run, runs / run
    raise StartupError(f"{runs}: 999 runs of {exp.name} started within one second")
