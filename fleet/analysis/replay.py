"""A recording's experiment, ready to run again: its resolved config (fleet.config) and, for a
custom law, the law's source from the file's own attachment (checked against the sha256 the
config carries), so a run is replayed from the file alone (``fleet sim RUN.mcap``)."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

from fleet.config import Experiment
from fleet.config_io import LAW_ATTACHMENT, experiment_from_metadata, metadata_doc
from fleet.control.custom import sha256_of
from fleet.errors import ConfigError, MessageError, RecordingError
from fleet.analysis.reading import read_attachments, read_metadata


def law_cache() -> Path:
    """Where laws taken out of recordings are kept, one folder per sha256."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "fleet" / "laws"


def experiment_of(path) -> tuple[Experiment, bytes | None]:
    """(the recorded experiment, its YAML attachment) of the recording at path; a custom law's
    file is the recorded one where it is still there with the same bytes, else the attached
    copy, written under law_cache(). RecordingError if the file cannot give them."""
    try:
        meta = read_metadata(path)
        exp = experiment_from_metadata(meta, metadata_doc(meta))
    except (ConfigError, MessageError, KeyError, TypeError, ValueError) as exc:
        raise RecordingError(f"{path}: no experiment to replay: {exc}") from None
    att = read_attachments(path)
    law = exp.law
    if law.name == "custom":
        name = Path(law.file or "law.py").name
        here = Path(law.file) if law.file else None
        if here is None or not here.is_file() or sha256_of(here) != law.sha256:
            src = att.get(LAW_ATTACHMENT + name)
            if src is None:
                raise RecordingError(f"{path}: the custom law {law.function} is not attached ({LAW_ATTACHMENT}{name})")
            if hashlib.sha256(src).hexdigest() != law.sha256:
                raise RecordingError(f"{path}: the attached {name} is not the law fleet.config names (sha256)")
            folder = law_cache() / str(law.sha256)
            folder.mkdir(parents=True, exist_ok=True)
            target = folder / name
            if not target.is_file() or target.read_bytes() != src:
                tmp = target.with_name(f".{name}.{os.getpid()}")
                tmp.write_bytes(src)
                tmp.replace(target)
            exp = exp.model_copy(update={"law": law.model_copy(update={"file": str(target)})})
    return exp, att.get("experiment.yaml")
