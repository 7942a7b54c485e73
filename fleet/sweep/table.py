"""The sweep's rows on disk: an append-only journal, and the CSV and Parquet tables.

rows.jsonl is the journal: one JSON row per finished point, appended and flushed as each
chunk completes, so an interrupted sweep keeps what it finished and a rerun skips it (a line
cut short by a kill is ignored). rows.csv and rows.parquet are written from it at the end,
one row per grid point (the newest row of a point wins).
"""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path

JOURNAL = "rows.jsonl"


class Journal:
    def __init__(self, folder: Path):
        self.path = Path(folder) / JOURNAL
        self.path.parent.mkdir(parents=True, exist_ok=True)

    def read(self) -> dict[str, dict]:
        """Rows by point id (the newest of a point wins); unreadable lines are skipped."""
        rows: dict[str, dict] = {}
        if not self.path.is_file():
            return rows
        with open(self.path, encoding="utf-8") as f:
            for line in f:
                try:
                    row = json.loads(line)
                except ValueError:
                    continue  # the last line of a killed sweep
                if isinstance(row, dict) and isinstance(row.get("id"), str):
                    rows[row["id"]] = row
        return rows

    def append(self, rows: list[dict]) -> None:
        with open(self.path, "a", encoding="utf-8") as f:
            for row in rows:
                f.write(json.dumps(row) + "\n")
            f.flush()
            os.fsync(f.fileno())


def columns(rows: list[dict]) -> list[str]:
    """Every key of every row, in first-seen order (networked rows add a few)."""
    cols: dict[str, None] = {}
    for r in rows:
        cols.update(dict.fromkeys(r))
    return list(cols)


def write_csv(rows: list[dict], path: Path) -> Path:
    cols = columns(rows)
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=cols)
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in cols})
    return path


def write_parquet(rows: list[dict], path: Path) -> Path:
    import pyarrow as pa
    import pyarrow.parquet as pq

    cols = columns(rows)
    data = {}
    for c in cols:
        vals = [r.get(c) for r in rows]
        kinds = {type(v) for v in vals if v is not None}
        if kinds == {int, float}:
            vals = [None if v is None else float(v) for v in vals]
        elif len(kinds) > 1:  # an axis of mixed kinds (e.g. topology names and edge lists)
            vals = [None if v is None else json.dumps(v) if not isinstance(v, str) else v for v in vals]
        elif kinds and next(iter(kinds)) in (list, dict):
            vals = [None if v is None else json.dumps(v) for v in vals]
        data[c] = vals
    pq.write_table(pa.table(data), path)
    return path
