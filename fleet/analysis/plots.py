"""fleet analyze's plots: trajectories with the graph at chosen moments, metrics against time,
potential energy, and two runs overlaid. Reads recordings through fleet.analysis.report."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from fleet.analysis.report import TRAIL_S, load
from fleet.analysis.summary import series


def _moments(t, k=4):
    """Four sample indices for snapshot panels: start, two intermediate, end (as Figs 8e-h)."""
    n = len(t)
    return sorted({0, n // 8, n // 3, n - 1}) if n > 4 else list(range(n))


def plot(path, outdir) -> list[Path]:
    """Trajectories with the graph at four moments, metrics against time, potential energy."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run = load(path)
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    stem = Path(path).name.removesuffix(".mcap")
    files = []
    s = series(run.exp, run.xy, run.theta)

    moments = _moments(run.t)
    fig, axes = plt.subplots(1, len(moments), figsize=(4.2 * len(moments), 4.4), squeeze=False, sharex=True,
                             sharey=True)
    colours = plt.cm.tab10(np.arange(len(run.ids)) % 10)
    rate = (len(run.t) - 1) / max(run.t[-1] - run.t[0], 1e-9)
    trail = max(2, int(TRAIL_S * rate))
    for ax, k in zip(axes[0], moments):
        k0 = max(0, k - trail)  # the last TRAIL_S seconds of each path
        for i in range(len(run.ids)):
            ax.plot(run.xy[k0: k + 1, i, 0], run.xy[k0: k + 1, i, 1], "-", color=colours[i], lw=0.8, alpha=0.6)
            x, y, th = run.xy[k, i, 0], run.xy[k, i, 1], run.theta[k, i]
            ax.quiver(x, y, math.cos(th), math.sin(th), color=colours[i], scale=12, width=0.012)
            ax.annotate(run.ids[i], (x, y), textcoords="offset points", xytext=(4, 4), fontsize=7)
        for i, j in run.edges:
            ax.plot(run.xy[k, [i, j], 0], run.xy[k, [i, j], 1], "k--", lw=0.6, alpha=0.5)
        ax.set_title(f"t = {run.t[k]:.0f} s")
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
        ax.set_xlabel("x [m]")
    axes[0][0].set_ylabel("y [m]")
    fig.suptitle(f"{run.exp.name}: trajectories and connectivity graph")
    fig.tight_layout()
    files.append(outdir / f"{stem}-trajectories.png")
    fig.savefig(files[-1], dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    axes[0].plot(run.t, s["R"], label="R = |p|")
    axes[0].set_ylabel("order parameter")
    axes[0].legend()
    if "centre_spread" in s:
        axes[1].semilogy(run.t, np.maximum(s["centre_spread"], 1e-6), label="centre spread [m]")
        axes[1].semilogy(run.t, np.maximum(s["radius_error"], 1e-6), label="radius error [m]")
        axes[1].semilogy(run.t, np.maximum(np.degrees(s["spacing_error"]), 1e-6), label="spacing error [deg]")
        c = run.exp.criterion
        axes[1].axhline(c.center_tol, color="C0", ls=":", lw=0.8)
        axes[1].axhline(c.spacing_tol_deg, color="C2", ls=":", lw=0.8)
    else:
        axes[1].semilogy(run.t, np.maximum(np.degrees(s["heading_spread"]), 1e-6), label="heading spread [deg]")
        axes[1].axhline(run.exp.criterion.heading_tol_deg, color="C0", ls=":", lw=0.8)
    axes[1].legend(title="dotted: the criterion's tolerances", fontsize=8, title_fontsize=8)
    axes[1].grid(alpha=0.3, which="both")
    axes[2].plot(run.t, s["min_distance"], label="all pairs")
    axes[2].plot(run.t, s["min_neighbour_distance"], label="neighbours")
    axes[2].set_ylabel("min distance [m]")
    axes[2].set_xlabel("t [s]")
    axes[2].legend()
    fig.suptitle(f"{run.exp.name}: formation metrics")
    fig.tight_layout()
    files.append(outdir / f"{stem}-metrics.png")
    fig.savefig(files[-1], dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.plot(run.t, s["potential"])
    ax.set_xlabel("t [s]")
    ax.set_ylabel("f = sum_i f_i (eq. 20)")
    ax.set_title(f"{run.exp.name}: potential energy (d0 = {run.exp.avoidance.d0} m)")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    files.append(outdir / f"{stem}-potential.png")
    fig.savefig(files[-1], dpi=110)
    plt.close(fig)
    return files


def compare(path_a, path_b, outdir) -> Path:
    """Overlay two runs' metrics and potential (e.g. with and without avoidance, Fig. 9)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = [load(path_a), load(path_b)]
    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    for run, p in zip(runs, (path_a, path_b)):
        s = series(run.exp, run.xy, run.theta)
        label = f"{run.exp.name} ({Path(p).name})"
        axes[0].plot(run.t, s["R"], label=label)
        axes[1].plot(run.t, s["min_distance"], label=label)
        axes[2].plot(run.t, s["potential"], label=label)
    axes[0].set_ylabel("R = |p|")
    axes[1].set_ylabel("min distance [m]")
    axes[2].set_ylabel("potential f")
    axes[2].set_xlabel("t [s]")
    for ax in axes:
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    out = outdir / "compare.png"
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
