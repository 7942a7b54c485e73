"""fleet analyze's plots: trajectories with the graph at chosen moments (the paper's figure
times when the experiment names them), metrics against time with the settling times marked,
potential energy, an animation, and two runs overlaid. Reads recordings through
fleet.analysis.report. Every file is named after the run."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np

from fleet.analysis.report import RunData, load, tolerances_of
from fleet.analysis.summary import STALL_FRACTION, evaluate, series
from fleet.control.sensing import edge_list, seen_by
from fleet.errors import BadKeyError
from fleet.wire import keys

ARROW = 0.18  # heading arrow length [m]
WIDE = 2.2  # a formation this much wider than tall gets its panels stacked, not side by side


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def run_name(run: RunData, path) -> str:
    """The run id of the recording's keys (fleet/<run>/...), else the file's stem."""
    for topic in run.counts:
        try:
            return keys.parse(topic).run
        except BadKeyError:  # a viewer channel or a foreign topic
            continue
    return Path(path).name.removesuffix(".mcap")


def moments(run: RunData, at=None) -> list[int]:
    """Sample indices of the snapshot panels: the times asked (or the experiment's plots.at),
    each the nearest sample, leaving out those after the recording's end (a shortened run),
    and the end too when they stop well before it (Fig. 8's 25 s of a 150 s run would never
    show the settled circle); by default start, 1/8, 1/3 and end (as Figs 8e-h)."""
    at = at if at is not None else run.exp.plots.at
    t = run.t
    if at is not None:
        at = [a for a in at if a <= t[-1] + 1e-9] or None
    if at is None:
        n = len(t)
        return sorted({0, n // 8, n // 3, n - 1}) if n > 4 else list(range(n))
    ks = [int(np.argmin(np.abs(t - a))) for a in at]
    if t[ks[-1]] - t[0] < 0.5 * (t[-1] - t[0]):  # the paper's moments end early: show where the run ended too
        ks.append(len(t) - 1)
    return ks


def _box(xy, pad):
    lo, hi = xy.reshape(-1, 2).min(axis=0) - pad, xy.reshape(-1, 2).max(axis=0) + pad
    return lo, hi


def _draw(ax, run: RunData, k: int, k0: int, colours, lo, hi) -> None:
    """One panel: trails from sample k0 to k, each robot's heading arrow and id, the graph
    (sensing: who sees whom at that moment, an arrow from the robot that sees)."""
    if run.exp.sensing is None:
        for i, j in run.edges:
            ax.plot(run.xy[k, [i, j], 0], run.xy[k, [i, j], 1], "k--", lw=0.6, alpha=0.5, zorder=1)
    else:
        a = seen_by(run.exp.sensing, run.exp.graph().adjacency(), run.xy[k], run.theta[k])
        for i, j in edge_list(a):
            ax.annotate("", xy=tuple(run.xy[k, j]), xytext=tuple(run.xy[k, i]), zorder=1,
                        arrowprops=dict(arrowstyle="->", color="0.35", lw=0.6, ls="--", alpha=0.7,
                                        shrinkA=4, shrinkB=6))
    for i in range(len(run.ids)):
        ax.plot(run.xy[k0: k + 1, i, 0], run.xy[k0: k + 1, i, 1], "-", color=colours[i], lw=0.8, alpha=0.6, zorder=2)
        x, y, th = run.xy[k, i, 0], run.xy[k, i, 1], run.theta[k, i]
        ax.annotate("", xy=(x + ARROW * math.cos(th), y + ARROW * math.sin(th)), xytext=(x, y), zorder=3,
                    arrowprops=dict(arrowstyle="-|>", color=colours[i], lw=1.4, mutation_scale=10))
        ax.annotate(run.ids[i], (x, y), textcoords="offset points", xytext=(4, -10), fontsize=7, zorder=4)
    r = run.exp.robots.radius
    if r > 0:  # the bodies at this moment, and every contact up to it (a red cross where it was)
        for i in range(len(run.ids)):
            ax.add_patch(_circle(run.xy[k, i], r, colours[i]))
        for a, b, t in (run.contacts or {}).get("pairs", []):
            if t <= run.t[k] + 1e-9:
                s = min(int(np.searchsorted(run.t, t)), len(run.t) - 1)
                for rid in (a, b):
                    if rid in run.ids:
                        ax.plot(*run.xy[s, run.ids.index(rid)], "x", color="red", ms=9, mew=2, zorder=5)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)


def _circle(centre, r, colour):
    from matplotlib.patches import Circle

    return Circle(tuple(centre), r, fill=False, color=colour, lw=0.6, alpha=0.7, zorder=2)


def trajectories(run: RunData, name: str, outdir: Path, at=None, trail_s: float | None = None) -> Path:
    """The snapshot panels, full trails by default (trail_s: only the last seconds)."""
    plt = _pyplot()
    ks = moments(run, at)
    colours = plt.cm.tab10(np.arange(len(run.ids)) % 10)
    rate = (len(run.t) - 1) / max(run.t[-1] - run.t[0], 1e-9)
    lo, hi = _box(run.xy[: max(ks) + 1], ARROW + 0.25)  # everything drawn fits, arrows and labels too
    w, h = hi - lo
    stacked = w / h > WIDE
    if stacked:  # a long strip (parallel motion): one panel a row, full width
        fig, axes = plt.subplots(len(ks), 1, figsize=(11, min(3.2, 11 * h / w + 0.9) * len(ks) + 0.6),
                                 squeeze=False, sharex=True, layout="constrained")
        axes = axes[:, 0]
    else:
        side = 3.6 * min(1.6, max(1.0, w / h))
        fig, axes = plt.subplots(1, len(ks), figsize=(side * len(ks) + 0.6, 3.6 * h / w * min(1.6, w / h) + 1.2),
                                 squeeze=False, sharey=True, layout="constrained")
        axes = axes[0]
    for ax, k in zip(axes, ks):
        k0 = 0 if trail_s is None else max(0, k - int(trail_s * rate))
        _draw(ax, run, k, k0, colours, lo, hi)
        ax.set_title(f"t = {run.t[k]:.0f} s", fontsize=10)
        if stacked or ax is axes[0]:
            ax.set_ylabel("y [m]")
        if not stacked or ax is axes[-1]:
            ax.set_xlabel("x [m]")
    what = "full trails" if trail_s is None else f"last {trail_s:g} s of each path"
    graph = "connectivity graph" if run.exp.sensing is None else "who sees whom (arrows)"
    n_contacts = (run.contacts or {}).get("count", 0)
    bodies = (f"; bodies r = {run.exp.robots.radius:g} m, " + (f"{n_contacts} contact(s) (red x)" if n_contacts
                                                                else "no contact")) if run.exp.robots.radius > 0 else ""
    fig.suptitle(f"{name}: trajectories ({what}) and {graph}{bodies}")
    out = outdir / f"{name}-trajectories.png"
    # equal-aspect panels in a row leave constrained layout short of room: the x label was clipped
    fig.savefig(out, dpi=110, bbox_inches="tight", pad_inches=0.1)
    plt.close(fig)
    return out


def metrics(run: RunData, name: str, outdir: Path) -> Path:
    """Order parameter, the criterion's shape errors, distances; settling times marked."""
    plt = _pyplot()
    s = series(run.exp, run.xy, run.theta)
    tol = tolerances_of(run)
    summ = evaluate(run.exp, run.t, run.xy, run.theta, run.contacts, run.v, tol)
    fig, axes = plt.subplots(3, 1, figsize=(8.5, 8), sharex=True, layout="constrained")
    axes[0].plot(run.t, s["R"], label="|p| (order parameter)")
    axes[0].set_ylabel("|p|")
    axes[0].set_ylim(-0.02, 1.02)
    if "centre_spread" in s:
        axes[1].semilogy(run.t, np.maximum(s["centre_spread"], 1e-6), label="centre spread [m]")
        axes[1].semilogy(run.t, np.maximum(s["radius_error"], 1e-6), label="radius error [m]")
        axes[1].semilogy(run.t, np.maximum(np.degrees(s["spacing_error"]), 1e-6), label="spacing error [deg]")
        axes[1].axhline(tol.centre, color="C0", ls=":", lw=0.8)
        axes[1].axhline(tol.radius, color="C1", ls=":", lw=0.8)
        axes[1].axhline(math.degrees(tol.spacing), color="C2", ls=":", lw=0.8)
    else:
        axes[1].semilogy(run.t, np.maximum(np.degrees(s["heading_spread"]), 1e-6), label="heading spread [deg]")
        axes[1].axhline(math.degrees(tol.heading), color="C0", ls=":", lw=0.8)
    axes[1].set_ylabel("shape error")
    axes[1].grid(alpha=0.3, which="both")
    axes[2].plot(run.t, s["min_distance"], label="all pairs")
    axes[2].plot(run.t, s["min_neighbour_distance"], label="neighbours")
    axes[2].set_ylabel("min distance [m]")
    axes[2].set_xlabel("t [s]")
    if run.v is not None and run.exp.safety.enabled:  # stalls and deadlocks: who stood, when
        standing = np.sum(np.abs(run.v) < STALL_FRACTION * run.exp.robots.speed, axis=-1)
        twin = axes[2].twinx()
        twin.fill_between(run.t, standing, step="post", color="C4", alpha=0.18, lw=0)
        twin.set_ylabel(f"robots standing (of {run.v.shape[-1]})", color="C4", fontsize=8)
        twin.set_ylim(0, max(1, run.v.shape[-1]) * 1.05)
        dl = summ.get("stalls") or {}
        axes[2].set_title(f"shaded: robots under {STALL_FRACTION:g} of their speed (stalled robots "
                          f"{dl.get('robots', 0)}, {dl.get('at_end', 0)} at the end)", fontsize=8)
    r = run.exp.robots.radius
    if r > 0:  # bodies touch under 2 r; each contact a red cross at its time
        axes[2].axhline(2 * r, color="red", ls=":", lw=0.9, label=f"contact (2 r = {2 * r:g} m)")
        times = [t for _, _, t in (run.contacts or {}).get("pairs", [])]
        if times:
            axes[2].plot(times, [2 * r] * len(times), "x", color="red", ms=8, mew=2,
                         label=f"{run.contacts['count']} contact(s)")
    for key, label, style in (("settling_time", "settled (strict)", "-"), ("settling_time_loose", "loose", "--")):
        ts = summ.get(key)
        if ts is not None:
            for ax in axes:
                ax.axvline(ts, color="k", ls=style, lw=0.9, alpha=0.7)
            axes[0].annotate(f"{label} {ts:.1f} s", (ts, 0.04), textcoords="offset points", xytext=(3, 0),
                             fontsize=7, rotation=90, va="bottom")
    axes[0].legend(loc="lower right", fontsize=8)
    axes[1].legend(title="dotted: the criterion's tolerances", fontsize=8, title_fontsize=8, loc="upper right")
    axes[2].legend(fontsize=8, loc="lower right")
    for ax in (axes[0], axes[2]):
        ax.grid(alpha=0.3)
    fig.suptitle(f"{name}: formation metrics")
    out = outdir / f"{name}-metrics.png"
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def potential(run: RunData, name: str, outdir: Path) -> Path:
    plt = _pyplot()
    s = series(run.exp, run.xy, run.theta)
    fig, ax = plt.subplots(figsize=(8.5, 3.6), layout="constrained")
    ax.plot(run.t, s["potential"])
    ax.set_xlabel("t [s]")
    ax.set_ylabel("f = sum_i f_i (eq. 20)")
    ax.set_title(f"{name}: potential energy (d0 = {run.exp.avoidance.d0} m)")
    ax.grid(alpha=0.3)
    out = outdir / f"{name}-potential.png"
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def animate(run: RunData, name: str, outdir: Path, seconds: float = 12.0, fps: int = 12,
            trail_s: float = 20.0) -> Path:
    """The run as a video: the last ``trail_s`` of each path, heading arrows, the graph, the sim
    clock. MP4 when ffmpeg is on the PATH, else GIF. ``seconds`` of video whatever the run's length."""
    plt = _pyplot()
    from matplotlib import animation

    frames = np.unique(np.linspace(0, len(run.t) - 1, max(2, int(seconds * fps))).astype(int))
    colours = plt.cm.tab10(np.arange(len(run.ids)) % 10)
    lo, hi = _box(run.xy, ARROW + 0.25)
    w, h = hi - lo
    fig, ax = plt.subplots(figsize=(min(10.0, 5.0 * max(1.0, w / h)), 5.0 * min(1.0, max(0.35, h / w)) + 0.6),
                           layout="constrained")

    rate = (len(run.t) - 1) / max(run.t[-1] - run.t[0], 1e-9)

    def draw(k):
        ax.clear()
        _draw(ax, run, k, max(0, k - int(trail_s * rate)), colours, lo, hi)
        ax.set_title(f"{name}: t = {run.t[k]:5.1f} s", fontsize=10)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")

    anim = animation.FuncAnimation(fig, draw, frames=frames, interval=1000 / fps)
    if shutil.which("ffmpeg"):
        out = outdir / f"{name}-animation.mp4"
        anim.save(out, writer=animation.FFMpegWriter(fps=fps), dpi=90)
    else:
        out = outdir / f"{name}-animation.gif"
        anim.save(out, writer=animation.PillowWriter(fps=fps), dpi=90)
    plt.close(fig)
    return out


def plot(path, outdir, name: str | None = None, at=None, trail_s: float | None = None,
         with_animation: bool = False, progress=None, run=None) -> list[Path]:
    """Every plot of one recording, files named ``<name>-<what>.png`` (name: the run id).
    ``progress(text)`` is told of each file as it is written (the animation takes a while);
    ``run``: the recording already loaded."""
    run = run or load(path)
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    name = name or run_name(run, path)
    say = progress or (lambda text: None)
    files = []
    for what, make in (("trajectories", lambda: trajectories(run, name, outdir, at, trail_s)),
                       ("metrics", lambda: metrics(run, name, outdir)), ("potential", lambda: potential(run, name, outdir)),
                       *((("animation", lambda: animate(run, name, outdir)),) if with_animation else ())):
        if what == "animation":
            say(f"animating {len(run.t)} samples (about a second of work per 100) ...")
        files.append(make())
        say(f"plot       {files[-1].absolute()}")
    return files


def compare(path_a, path_b, outdir) -> Path:
    """Overlay two runs' metrics and potential (e.g. with and without avoidance, Fig. 9)."""
    plt = _pyplot()
    runs = [load(path_a), load(path_b)]
    fig, axes = plt.subplots(3, 1, figsize=(8.5, 8), sharex=True, layout="constrained")
    names = []
    for run, p in zip(runs, (path_a, path_b)):
        s = series(run.exp, run.xy, run.theta)
        label = f"{run_name(run, p)} ({Path(p).name})"
        names.append(run_name(run, p))
        axes[0].plot(run.t, s["R"], label=label)
        axes[1].plot(run.t, s["min_distance"], label=label)
        axes[2].plot(run.t, s["potential"], label=label)
    axes[0].set_ylabel("|p|")
    axes[1].set_ylabel("min distance [m]")
    axes[2].set_ylabel("potential f")
    axes[2].set_xlabel("t [s]")
    for ax in axes:
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    out = outdir / f"compare-{names[0]}-vs-{names[1]}.png"
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
