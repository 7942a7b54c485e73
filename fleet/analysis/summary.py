"""Metrics over time, settling times and the experiment's pass/fail (pure; shared by
fleet sim, fleet run and fleet analyze, so all three report the same schema)."""

from __future__ import annotations

import math

import numpy as np

from fleet.analysis import metrics as M
from fleet.analysis.tolerances import Tolerances, describe, exact
from fleet.config import Experiment
from fleet.control import bodies
from fleet.control.equilibria import radius_from

LOOSE_P = 0.05  # |p| below this: phases balanced (the visual impression of a balanced circle)
LOOSE_R = 0.99  # R above this: headings roughly aligned


def target_radius(exp: Experiment, xy, graph=None) -> float | np.ndarray:
    """The radius of the balanced circle the experiment should reach [m]: v/|omega0| for (19),
    and under avoidance (24) the closed form of fleet.control.equilibria for the polygon the
    robots are in at each sample (xy (T, n, 2); the neighbour separations are read from the
    phases about the centroid, rounded to multiples of 2 pi / n)."""
    v, w = exp.robots.speed, exp.law.omega0
    if not exp.avoidance.enabled:
        return v / abs(w)
    xy = np.asarray(xy, float)
    n = xy.shape[-2]
    rel = xy - xy.mean(axis=-2, keepdims=True)
    ph = np.arctan2(rel[..., 1], rel[..., 0])
    gap = np.abs(np.angle(np.exp(1j * (ph[..., None, :] - ph[..., :, None]))))  # (T, n, n)
    k = np.clip(np.rint(gap * n / (2 * math.pi)), 1, n // 2)
    a = (graph or exp.graph()).adjacency()
    big_s = np.sum(a / np.sin(math.pi * k / n), axis=-1)
    av = exp.avoidance
    return np.mean(radius_from(a.sum(axis=1), big_s, v, w, av.kappa_p, av.d0), axis=-1)


def series(exp: Experiment, xy, theta, graph=None) -> dict[str, np.ndarray]:
    """Each metric over the samples (T, n, ...) (metrics.series with the experiment's values;
    ``graph`` is exp.graph(), for a caller that asks sample by sample: the supervisor, 15 times
    a second, where building the graph and its edge array was a fifth of its work)."""
    graph = graph or exp.graph()
    ring = exp.criterion.radius  # a circle of the positions alone (a law without omega0)
    circling = exp.law.circling and ring is None
    omega0 = exp.law.omega0 if circling else 0.0
    radius = target_radius(exp, xy, graph) if circling else None
    return M.series(xy, theta, exp.robots.speed, omega0, graph.edge_array, exp.avoidance.d0, radius, ring)


class SampleSeries:
    """series() of one sample (xy (n, 2), theta (n,)), the last answer kept for a caller that
    asks again for the same sample: the supervisor's criterion and its viewer's frame judge
    the same tick (n = 50: 0.5 ms each). Keyed by the sample's bytes: a different float is a
    different sample. The arrays returned are (1,) as series gives them; do not change them."""

    def __init__(self, exp: Experiment):
        self.exp = exp
        self.graph = exp.graph()  # built once: a complete graph of 50 has 1 225 edges
        self._key: tuple[bytes, bytes] | None = None
        self._out: dict[str, np.ndarray] = {}

    def __call__(self, xy, theta) -> dict[str, np.ndarray]:
        xy, theta = np.asarray(xy, float), np.asarray(theta, float)
        key = (xy.tobytes(), theta.tobytes())
        if key != self._key:
            self._out = series(self.exp, xy[None], theta[None], self.graph)
            self._key = key
        return self._out


def criterion_mask(exp: Experiment, s: dict[str, np.ndarray], tol: Tolerances | None = None):
    """(strict, loose) boolean masks of the experiment's formation criterion, or (None, None);
    ``tol`` the strict tolerances (fleet.analysis.tolerances; none: fleet sim's exact poses)."""
    kind = exp.criterion_kind()
    tol = tol or exact(exp)
    if kind == "circle":
        third_gap = 2 * math.pi / exp.robots.n / 3
        spacing = tol.spacing
        if exp.criterion.radius == "any" and tol.how["spacing"] != "set":  # the noise at each sample's radius
            spacing = np.clip(tol.spacing_arc / np.maximum(s["radius"], 1e-9), tol.spacing, third_gap)
        strict = (s["centre_spread"] <= tol.centre) & (s["radius_error"] <= tol.radius) & (
            s["spacing_error"] <= spacing)
        if exp.criterion.radius is not None:  # positions alone: no heading says the circle is travelled
            return strict, s["spacing_error"] <= third_gap
        return strict, s["R"] <= LOOSE_P
    if kind == "parallel":
        return s["heading_spread"] <= tol.heading, s["R"] >= LOOSE_R
    return None, None


STALL_FRACTION = 0.1  # a robot moving at under this share of its speed is stalled (braked, crashed, stopped)
STALL_S = 5.0  # ... for at least this long: it stalled (a deadlock when robots stall against each other)


def stalls(t, v, speed: float) -> dict:
    """Robots that stood (|v| < STALL_FRACTION speed) for STALL_S or more, the longest such
    stretch, and those standing at the end (v: the executed speeds (T, n) on the truth)."""
    t = np.asarray(t, float)
    slow = np.abs(np.asarray(v, float)) < STALL_FRACTION * speed
    longest = np.zeros(slow.shape[1])
    edge = np.zeros((1, slow.shape[1]), bool)
    for k, col in enumerate(np.diff(np.vstack([edge, slow, edge]).astype(int), axis=0).T):
        starts, ends = np.flatnonzero(col == 1), np.flatnonzero(col == -1) - 1  # each stretch's first and last sample
        if len(starts):
            longest[k] = float(np.max(t[ends] - t[starts]))
    return {"robots": int(np.sum(longest >= STALL_S)), "longest_s": round(float(longest.max(initial=0.0)), 3),
            "at_end": int(np.sum(slow[-1])) if len(t) else 0}


def deadlock_totals(counts: list[dict]) -> dict | None:
    """Deadlocks over robots (fleet.control.deadlocks.Deadlocks): fleet sim's counts (seconds) or
    each agent's (milliseconds on the wire). None when no count says (filter off)."""
    rows = [c for c in counts if isinstance(c, dict) and "deadlocks" in c]
    if not rows:
        return None
    sec = [c.get("deadlock_s", c.get("deadlock_ms", 0) / 1000) for c in rows]
    longest = [c.get("deadlock_longest_s", c.get("deadlock_longest_ms", 0) / 1000) for c in rows]
    return {"episodes": int(sum(c["deadlocks"] for c in rows)), "seconds": round(float(sum(sec)), 3),
            "longest_s": round(float(max(longest, default=0.0)), 3),
            "at_end": int(sum(c.get("deadlocked_at_end", 0) for c in rows))}


LAW_FAULTS = ("law_error", "law_nonfinite")


def law_failures(counts_by_robot: dict[str, dict]) -> list[str]:
    """A custom law that failed on a robot fails the run, naming the robot: each robot's
    counts (an agent's, or fleet sim's per robot) of ticks its law raised or answered the wrong
    shape (law_error) or a value not finite (law_nonfinite), each a safe stop."""
    out = []
    for rid, c in sorted(counts_by_robot.items()):
        got = {k: n for k in LAW_FAULTS if isinstance(n := c.get(k, 0), int) and n}
        if got:
            what = ", ".join(f"{k} {v}" for k, v in got.items())
            out.append(f"robot {rid}: its law failed on {sum(got.values())} tick(s) ({what}); it was stopped "
                       f"each time (the agent's log has the first traceback)")
    return out


def sim_law_failures(counts: dict) -> list[str]:
    """law_failures of fleet sim's counts (law_error_by_robot, law_nonfinite_by_robot)."""
    by: dict[str, dict] = {}
    for k in LAW_FAULTS:
        for rid, n in counts.get(f"{k}_by_robot", {}).items():
            by.setdefault(rid, {})[k] = n
    return law_failures(by)


def contact_failure(exp: Experiment, contacts: dict) -> str | None:
    """The failure a run's contacts make (None if none, or criterion.allow_contact)."""
    if not contacts["count"] or exp.criterion.allow_contact:
        return None
    first = contacts["pairs"][0] if contacts["pairs"] else None
    where = f", the first {first[0]} and {first[1]} at t = {first[2]:.2f} s" if first else ""
    return (f"{contacts['count']} contact(s) between bodies (robots.radius {exp.robots.radius:g} m){where} "
            f"(criterion.allow_contact: true accepts them)")


def evaluate(exp: Experiment, t, xy, theta, contacts: dict | None = None, v=None,
             tol: Tolerances | None = None) -> dict:
    """The run summary: final metrics, settling times, final shape, contacts (the plant's
    record, else judged between the samples), pass/fail (JSON-ready). ``passed`` is the
    formation's criterion and no contact (unless allowed); ``formation_passed`` the first alone.
    ``tol``: the strict tolerances for the poses the robots steered on (none: exact, fleet sim)."""
    t = np.asarray(t, float)
    xy = np.asarray(xy, float)
    theta = np.asarray(theta, float)
    s = series(exp, xy, theta)
    tol = tol or exact(exp)
    strict, loose = criterion_mask(exp, s, tol)
    out: dict = {"criterion": exp.criterion_kind(), "samples": int(len(t)), "avoidance": exp.avoidance.enabled,
                 "t_end": float(t[-1]) if len(t) else 0.0}
    if exp.criterion.radius is not None:
        out["ring"] = ("positions on a common circle about their mean, any radius" if exp.criterion.radius == "any"
                       else "positions on a common circle about their mean: criterion.radius")
    out["final"] = {k: float(v[-1]) for k, v in s.items()} if len(t) else {}
    out["min_distance_overall"] = float(np.min(s["min_distance"])) if len(t) else math.inf
    out["min_neighbour_distance_overall"] = float(np.min(s["min_neighbour_distance"])) if len(t) else math.inf
    pot = s.get("potential")
    if pot is not None and len(pot) > 1:
        # the largest climb of f over any interval (Fig. 9's peak), and strict monotonicity
        out["potential_max_rise"] = float(np.max(pot - np.minimum.accumulate(pot)))
        out["potential_monotone"] = bool(np.all(np.diff(pot) <= 1e-6 * max(1.0, abs(pot[0]))))
    if strict is not None:
        out["tolerances"] = tol.as_dict()
        hold = exp.criterion.hold_s
        if exp.criterion.stop_on_pass:
            # the run stops once the criterion has held for hold_s: judged on that, not on the
            # ticks the processes ran on while being stopped (how many depends on the machine)
            settle = M.first_hold(t, strict, hold)
            out["settling_time_loose"] = M.first_hold(t, loose, hold)
            out["passed"] = settle is not None
        else:
            settle = M.settling_time(t, strict)
            out["settling_time_loose"] = M.settling_time(t, loose)
            out["passed"] = settle is not None and (out["t_end"] - settle) >= hold
        out["settling_time"] = settle
    else:
        out["settling_time"] = out["settling_time_loose"] = None
        out["passed"] = True
    out["shape"] = final_shape(exp, xy[-1], theta[-1]) if len(t) else "none"
    if contacts is None:
        area = exp.arena.area if exp.arena is not None else None
        contacts = bodies.from_samples(t, xy, exp.robots.radius, exp.robots.id_list(), area)
    out["contacts"] = contacts
    out["radius"] = exp.robots.radius
    if v is not None and len(t):
        out["stalls"] = stalls(t, v, exp.robots.speed)
    out["formation_passed"] = out["passed"]
    failure = contact_failure(exp, contacts)
    out["contact_failure"] = failure
    out["passed"] = out["passed"] and failure is None
    return out


def final_shape(exp: Experiment, xy, theta) -> str:
    """A one-phrase description of the final formation."""
    kind = exp.criterion_kind()
    if kind == "circle" and exp.criterion.radius is not None:
        fit = M.ring_series(np.asarray(xy, float)[None], exp.criterion.radius)
        centre = np.asarray(xy, float).mean(axis=0)
        return (f"circle r={fit['radius'][0]:.3f} m centre=({centre[0]:.3f}, {centre[1]:.3f}) (the robots' mean), "
                f"radius error {fit['radius_error'][0] * 100:.1f} cm, "
                f"spacing error {math.degrees(fit['spacing_error'][0]):.1f} deg")
    if kind == "parallel" or not exp.law.circling:
        heading = math.degrees(float(np.angle(np.mean(np.exp(1j * np.asarray(theta))))))
        spread = math.degrees(M.heading_spread(theta))
        return f"parallel, heading {heading:.1f} deg (spread {spread:.2f} deg)"
    # the same target radius as the metrics' series, so the summary gives one centre spread
    target = float(np.ravel(target_radius(exp, np.asarray(xy, float)[None]))[0])
    fit = M.circle_fit(xy, theta, exp.robots.speed, exp.law.omega0, target)
    text = (f"circle r={fit.radius:.3f} m centre=({fit.centre[0]:.3f}, {fit.centre[1]:.3f}) "
            f"spread {fit.spread * 100:.1f} cm, spacing error {math.degrees(fit.spacing_error):.1f} deg")
    if exp.topology.kind == "ring":
        d, dev = M.ring_polygon(fit.phases, exp.law.omega0)
        text += f", ring polygon {{{len(theta)}/{d}}} (step error {math.degrees(dev):.1f} deg)"
    return text


def format_summary(summary: dict) -> str:
    """Human-readable lines of a summary."""
    f = summary.get("final", {})
    lines = [f"shape      {summary['shape']}"]
    if summary.get("truth_source") and summary["truth_source"] != "the simulated plant":
        lines.insert(0, f"truth      {summary['truth_source']}")
    lines.append(f"final      |p|={f.get('R', float('nan')):.4f}"
                 + (f"  centre spread={f['centre_spread'] * 100:.1f} cm" if "centre_spread" in f
                    and not summary.get("ring") else "")
                 + (f"  radius={f['radius']:.3f} m" if "radius" in f else ""))
    if "target_radius" in f:
        lines.append(f"circle     target radius {f['target_radius']:.3f} m"
                     + (f" ({summary['ring']})" if summary.get("ring") else
                        " (balanced polygon under avoidance (22): fleet.control.equilibria)"
                        if summary.get("avoidance") else " (v/|omega0|)"))
    lines.append(f"distance   min over all pairs {summary['min_distance_overall']:.3f} m, "
                 f"over neighbours {summary['min_neighbour_distance_overall']:.3f} m")
    c = summary.get("contacts")
    if c is not None:
        if c["count"]:
            listed = ", ".join(f"{a}-{b} at {w:.2f} s" for a, b, w in c["pairs"][:5])
            lines.append(f"contacts   {c['count']} ({listed}{', ...' if c['count'] > 5 else ''})"
                         + (f", {c['stopped_robots']} robots stopped by them" if c.get("stopped_robots") else "")
                         + (" (allowed: criterion.allow_contact)" if summary.get("contact_failure") is None else ""))
        else:
            lines.append(f"contacts   none (bodies of radius {summary.get('radius', 0):g} m)")
    st = summary.get("stalls")
    if st is not None and st["robots"]:
        lines.append(f"stalls     {st['robots']} robot(s) stood still for {STALL_S:g} s or more (longest "
                     f"{st['longest_s']:.1f} s), {st['at_end']} at the end")
    dl = summary.get("deadlocks")
    if dl is not None:
        lines.append(f"deadlocks  {dl['episodes']}" + (
            f" (a robot stood {dl['longest_s']:.1f} s at most while its law wanted to move; {dl['seconds']:.1f} "
            f"robot-s in all; {dl['at_end']} still at the end)" if dl["episodes"] else
            " (no robot stood while its law wanted to move)"))
    if summary["criterion"] != "none":
        if summary.get("tolerances"):
            lines.append(describe(summary["tolerances"], summary["criterion"]))
        st, sl = summary["settling_time"], summary["settling_time_loose"]
        lines.append(f"settling   strict {'%.1f s' % st if st is not None else 'not reached'}, "
                     f"loose {'%.1f s' % sl if sl is not None else 'not reached'}")
    if "potential_monotone" in summary:
        lines.append(f"potential  {'monotone decrease' if summary['potential_monotone'] else 'not monotone'}"
                     f" (largest climb {summary['potential_max_rise']:.3g})"
                     + ("; expected: f (eq. 20) rises with these laws even without noise, and more on "
                        "noisy fused poses (docs/paper-notes.md, Fig. 9); not a failure"
                        if not summary["potential_monotone"] else ""))
    if summary["criterion"] == "none":
        lines.append("criterion  none: no criterion to pass (criterion.kind: none)")
    else:
        formed = summary.get("formation_passed", summary["passed"])
        lines.append(f"criterion  {summary['criterion']}: {'PASSED' if formed else 'FAILED'}")

    return "\n".join(lines)
