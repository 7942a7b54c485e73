"""The sweep's plots: success-rate and settling-time maps over two axes, the polygon outcomes."""

from __future__ import annotations

import math
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _label(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, str) and v.startswith("["):  # a list value (e.g. a heading range), as _key made it
        return v.replace(" ", "")
    return "none" if v is None else str(v)


def _key(v):
    return repr(v) if isinstance(v, (list, dict)) else v


def _ordered(values):
    uniq = list(dict.fromkeys(_key(v) for v in values))
    try:
        return sorted(uniq, key=lambda v: (v is None, v))  # none (no limit) last
    except TypeError:
        return uniq


def grid(rows: list[dict], a: str, b: str):
    """(xs, ys, success rate (len(ys), len(xs)), loose success rate, median settling of the
    passed runs, runs per cell), aggregated over every other axis (seeds, ...). Rows with an
    error are left out."""
    ok = [r for r in rows if not r.get("error")]
    xs = _ordered(r[f"p.{a}"] for r in ok)
    ys = _ordered(r[f"p.{b}"] for r in ok)
    cells = defaultdict(list)
    for r in ok:
        cells[(_key(r[f"p.{a}"]), _key(r[f"p.{b}"]))].append(r)
    rate = np.full((len(ys), len(xs)), np.nan)
    loose = np.full_like(rate, np.nan)
    settle = np.full_like(rate, np.nan)
    count = np.zeros_like(rate, dtype=int)
    for (x, y), rs in cells.items():
        i, j = ys.index(y), xs.index(x)
        rate[i, j] = np.mean([bool(r["passed"]) for r in rs])
        loose[i, j] = np.mean([r.get("settling_time_loose") is not None for r in rs])
        times = [r["settling_time"] for r in rs if r["passed"] and r.get("settling_time") is not None]
        settle[i, j] = np.median(times) if times else np.nan
        count[i, j] = len(rs)
    return xs, ys, rate, loose, settle, count


def _ink(im, v: float) -> str:
    """Black or white, whichever reads on the cell's own colour (a dark cell gets white)."""
    if not math.isfinite(v):
        return "k"
    r, g, b, _a = im.cmap(im.norm(v))
    return "k" if 0.299 * r + 0.587 * g + 0.114 * b > 0.5 else "w"


def heatmaps(rows: list[dict], a: str, b: str, name: str, outdir: Path) -> list[Path]:
    plt = _pyplot()
    xs, ys, rate, loose, settle, count = grid(rows, a, b)
    out = []
    for what, data, cmap, fmt, unit in (("success", rate, "viridis", "{:.0%}", "share of runs that passed"),
                                        ("loose", loose, "viridis", "{:.0%}", "share that met the loose criterion"),
                                        ("settling", settle, "magma_r", "{:.0f}", "median settling time of the "
                                                                                   "passed runs [s]")):
        fig, ax = plt.subplots(figsize=(1.1 * len(xs) + 2.8, 0.7 * len(ys) + 2.0), layout="constrained")
        im = ax.imshow(np.ma.masked_invalid(data), origin="lower", cmap=cmap, aspect="auto",
                       vmin=0 if what != "settling" else None, vmax=1 if what != "settling" else None)
        ax.set_xticks(range(len(xs)), [_label(x) for x in xs])
        ax.set_yticks(range(len(ys)), [_label(y) for y in ys])
        ax.set_xlabel(a)
        ax.set_ylabel(b)
        for i in range(len(ys)):
            for j in range(len(xs)):
                v = data[i, j]
                text = "-" if not math.isfinite(v) else fmt.format(v)
                ax.text(j, i, text, ha="center", va="center", fontsize=8, color=_ink(im, v))
        fig.colorbar(im, ax=ax, label=unit)
        runs = int(count.max()) if count.size else 0
        ax.set_title(f"{name}: {what} over {a} x {b}\n({runs} run{'' if runs == 1 else 's'} a cell, over the other axes)", fontsize=10)
        path = outdir / f"{name}-{what}-{a}-{b}.png".replace("/", "_")
        fig.savefig(path, dpi=110)
        plt.close(fig)
        out.append(path)
    return out


def polygons(rows: list[dict], axis: str | None, name: str, outdir: Path) -> Path | None:
    """Stacked shares of the ring polygon outcomes ({n/d}, none) per value of an axis."""
    ok = [r for r in rows if not r.get("error") and r.get("polygon")]
    if not ok:
        return None
    plt = _pyplot()
    groups = _ordered(r[f"p.{axis}"] for r in ok) if axis else ["all"]
    by = defaultdict(Counter)
    for r in ok:
        by[_key(r[f"p.{axis}"]) if axis else "all"][r["polygon"]] += 1
    kinds = sorted({k for c in by.values() for k in c}, key=lambda s: (s == "none", s))
    fig, ax = plt.subplots(figsize=(max(4.0, 0.8 * len(groups) + 2.5), 3.6), layout="constrained")
    bottom = np.zeros(len(groups))
    for kind in kinds:
        share = np.array([by[g][kind] / max(1, sum(by[g].values())) for g in groups])
        ax.bar(range(len(groups)), share, bottom=bottom, label=kind)
        bottom += share
    ax.set_xticks(range(len(groups)), [_label(g) for g in groups])
    ax.set_xlabel(axis or "")
    ax.set_ylabel("share of runs")
    ax.set_ylim(0, 1)
    ax.legend(title="final polygon", fontsize=8, bbox_to_anchor=(1.02, 1), loc="upper left")
    ax.set_title(f"{name}: ring polygon outcomes", fontsize=10)
    path = outdir / f"{name}-polygons.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
