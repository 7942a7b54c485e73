"""One sweep row's outcome from a run's ground truth (pure): the same summary as fleet sim,
fleet run and fleet analyze print (fleet.analysis.summary.evaluate), flattened to columns."""

from __future__ import annotations

import math

import numpy as np

from fleet.analysis import metrics as M
from fleet.analysis.summary import LAW_FAULTS, deadlock_totals, evaluate
from fleet.config import Experiment

POLYGON_TOL = 0.1  # rad: every ring step within this of 2 pi d / n counts as the polygon {n/d}

COLUMNS = ("passed", "settling_time", "settling_time_loose", "final_R", "final_centre_spread",
           "final_radius_error", "final_spacing_error_deg", "final_heading_spread_deg", "polygon",
           "polygon_step_error_deg", "closest_approach", "closest_neighbour_approach", "shape",
           "sensing_switches", "sensing_alone", "formation_passed", "contacts", "first_contact_t", "stalled_robots",
           "safety_active", "tol_centre", "tol_spacing_deg", "tol_heading_deg", "stalled_at_end",
           "deadlocks", "deadlock_s", "deadlock_longest_s", "final_radius", "law_faults")


def outcome(exp: Experiment, t, xy, theta, counts=None, contacts=None, v=None, tol=None, agents=None) -> dict:
    """pass/fail, settling times, final shape, the ring polygon {n/d} (ring graphs under a
    circling law; "none" if the steps are uneven), the closest approach over the run, the
    contacts (the plant's record; passed is false on one unless allowed) and stalled robots.
    ``tol``: the strict tolerances (a networked run's tracker; none: fleet sim's exact poses);
    ``agents``: a networked run's agent counts, whose deadlocks it sums (none: fleet sim's in counts)."""
    s = evaluate(exp, t, xy, theta, contacts, v, tol)
    dl = deadlock_totals(agents if agents is not None else [counts or {}])
    f = s["final"]
    counts = counts or {}
    row = {
        "passed": bool(s["passed"]),
        "settling_time": s["settling_time"],
        "settling_time_loose": s["settling_time_loose"],
        "final_R": f.get("R"),
        "final_centre_spread": f.get("centre_spread"),
        "final_radius_error": f.get("radius_error"),
        "final_radius": f.get("radius"),
        "final_spacing_error_deg": _deg(f.get("spacing_error")),
        "final_heading_spread_deg": _deg(f.get("heading_spread")),
        "polygon": "",
        "polygon_step_error_deg": None,
        "closest_approach": s["min_distance_overall"],
        "closest_neighbour_approach": s["min_neighbour_distance_overall"],
        "shape": s["shape"],
        "sensing_switches": counts.get("sensing_switches"),
        "sensing_alone": counts.get("sensing_alone"),
        "formation_passed": bool(s["formation_passed"]),
        "contacts": s["contacts"]["count"],
        "first_contact_t": s["contacts"]["first_t"],
        "stalled_robots": s["stalls"]["robots"] if "stalls" in s else None,
        "safety_active": counts.get("safety_active"),
        "stalled_at_end": s["stalls"]["at_end"] if "stalls" in s else None,
        "deadlocks": (dl or {}).get("episodes"),
        "deadlock_s": (dl or {}).get("seconds"),
        "deadlock_longest_s": (dl or {}).get("longest_s"),
        "tol_centre": s.get("tolerances", {}).get("centre"),
        "tol_spacing_deg": _deg(s.get("tolerances", {}).get("spacing")),
        "tol_heading_deg": _deg(s.get("tolerances", {}).get("heading")),
    }
    if exp.topology.kind == "cycle":  # pursuit: the polygon {n/d} that robot i+1 leads i by d steps of 2 pi / n in
        fin_xy, fin_th = np.asarray(xy)[-1], np.asarray(theta)[-1]
        rel = fin_xy - fin_xy.mean(axis=0)
        phases = np.arctan2(rel[:, 1], rel[:, 0])
        turn = 1.0 if np.mean(np.sin(fin_th - phases)) >= 0 else -1.0  # counter-clockwise: heading = phase + 90 deg
        d, dev = M.ring_polygon(phases, -turn)  # steps along the motion, the pursued robot ahead
        row["polygon"] = f"{{{exp.robots.n}/{d}}}" if dev < POLYGON_TOL else "none"
        row["polygon_step_error_deg"] = math.degrees(dev)
    elif exp.topology.kind == "ring" and exp.law.circling:
        fit = M.circle_fit(np.asarray(xy)[-1], np.asarray(theta)[-1], exp.robots.speed, exp.law.omega0)
        d, dev = M.ring_polygon(fit.phases, exp.law.omega0)
        row["polygon"] = f"{{{exp.robots.n}/{d}}}" if dev < POLYGON_TOL else "none"
        row["polygon_step_error_deg"] = math.degrees(dev)
    # a custom law's failed calls (each a robot stopped for a tick): the row does not pass
    faults = sum(int(c.get(k, 0)) for c in (agents if agents is not None else [counts])
                 if isinstance(c, dict) for k in LAW_FAULTS)
    row["law_faults"] = faults
    row["passed"] = row["passed"] and not faults
    return {k: _finite(v) for k, v in row.items()}


def _deg(v):
    return None if v is None else math.degrees(v)


def _finite(v):
    """inf/NaN as None: CSV and Parquet both keep None; inf is what 'no pair' gives."""
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v
