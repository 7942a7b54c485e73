"""Reference simulator: all robots in one process, vectorised, deterministic (no network).

The state is (x, y, theta) per robot at constant speed v. integrator 'rk4' evaluates the
law at every Runge-Kutta stage (the paper's continuous-time closed loop); 'zoh' holds the
law over each step and integrates exact arcs, as the networked tracker does in lockstep.

``formation_omega`` is the configured law evaluated for all robots at once from exact states;
``simulate_batch`` runs many experiments of one structure (seeds, gains) as one array program.
The agents evaluate the same law functions (fleet.control.laws) from estimated measurements,
one robot at a time; this is the reference they are checked against.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from fleet.config import Experiment, resolve
from fleet.control import custom, lawbook, laws
from fleet.control.bodies import Bodies
from fleet.control.deadlocks import Deadlocks
from fleet.control.safety import Barrier, filter_all
from fleet.control.kinematics import arc_step, rk4_step
from fleet.control.measurements import all_pairs, offsets, pair_bearings
from fleet.control.sensing import switches, visible


class Output(NamedTuple):
    omega: np.ndarray  # saturated turn rates [rad/s]
    singular: int | np.ndarray  # robots whose law (18) denominator vanished this step (per experiment)
    saturated: int | np.ndarray  # robots clipped to omega_max (per experiment)
    adjacency: np.ndarray  # the neighbours the law used (sensing: who saw whom at this state)
    v: np.ndarray | None = None  # a custom law's speeds (saturated), None: the configured speed
    faults: dict | None = None  # a custom law's faults this step: reason -> (..., n) bool (those robots stop)


class Params(NamedTuple):
    """What formation_omega needs of a batch of experiments: shared structure, per-experiment
    numbers as (B, 1) arrays, d0 (used per pair) as (B, 1, 1), or floats for one experiment."""

    law: str
    form: str
    avoidance: bool
    speed: np.ndarray | float
    kappa: np.ndarray | float
    omega0: np.ndarray | float
    omega_max: np.ndarray | float
    singular_eps: np.ndarray | float
    kappa_p: np.ndarray | float
    d0: np.ndarray | float
    sensing: bool = False  # neighbours by sight (fleet.control.sensing), within the adjacency
    body_radius: float | None = None  # occlusion on: a robot's radius [m]
    sense_range: np.ndarray | float = np.inf
    fov: np.ndarray | float = 2 * np.pi
    law_fn: object = None  # a custom law's callable (fleet.control.custom)
    law_params: dict | None = None  # its keyword arguments (the same for a whole batch: batch_shape)
    rates: bool = False  # it reads flow and loom

    @classmethod
    def of(cls, exps: list[Experiment]) -> "Params":
        one = len(exps) == 1  # plain floats: the single-experiment arrays keep their shapes

        def col(get, pairwise=False):  # (B, 1) against per-robot arrays, (B, 1, 1) against pairs
            vals = [float(get(e) or 0.0) for e in exps]
            return vals[0] if one else np.array(vals).reshape((-1, 1, 1) if pairwise else (-1, 1))

        e0 = exps[0]
        sn = e0.sensing
        return cls(e0.law.name, e0.law.form, e0.avoidance.enabled, col(lambda e: e.robots.speed),
                   col(lambda e: e.law.kappa), col(lambda e: e.law.omega0), col(lambda e: e.robots.omega_max),
                   col(lambda e: e.law.singular_eps), col(lambda e: e.avoidance.kappa_p),
                   col(lambda e: e.avoidance.d0, pairwise=True), sensing=sn is not None,
                   body_radius=sn.body_radius if sn is not None and sn.occlusion else None,
                   sense_range=col(lambda e: e.sensing.sense_range(), pairwise=True) if sn else np.inf,
                   fov=col(lambda e: e.sensing.fov(), pairwise=True) if sn else 2 * np.pi,
                   law_fn=custom.load(e0.law) if e0.law.name == "custom" else None,
                   law_params=dict(e0.law.params), rates=e0.law.wants_rates)

    def neighbours(self, adjacency, xy, theta):
        """The adjacency in force: the fixed one, or (sensing) who sees whom within it now."""
        if not self.sensing:
            return adjacency
        return adjacency * visible(xy, theta, self.sense_range, self.fov, self.body_radius)


def formation_omega(exp, adjacency, xy, theta, omega_now, t: float = 0.0, v_now=None) -> Output:
    """omega of every robot: formation law (+ avoidance term (22) if enabled), saturated.

    omega_now is the turn rate each robot is executing; it enters the optical flow the
    vision laws measure. ``exp`` is an Experiment, or the Params of a batch (then xy is
    (B, n, 2) and theta (B, n)). A custom law sees what each robot's camera gives: the
    (..., n, n) measurements of fleet.control.custom (no heading, no position), at time t,
    with each robot's executed speed v_now in its flow.
    """
    p = exp if isinstance(exp, Params) else Params.of([exp])
    adjacency = p.neighbours(adjacency, xy, theta)
    law = p.law
    batch = np.ndim(theta) > 1
    off = v = faults = None
    if p.avoidance:  # the position form: no angle per pair
        off = offsets(xy)
    if law == "custom":
        v, om, faults = _custom(p, adjacency, xy, theta, omega_now, t, v_now)
        singular = np.zeros(np.shape(theta), bool)
    else:  # a built-in law, as the table evaluates it (fleet.control.lawbook)
        scene = lawbook.Scene(p, adjacency, theta, omega_now,
                              lambda rates: all_pairs(xy, theta, p.speed, omega_now, rates=rates),
                              lambda: pair_bearings(xy, theta)[0])
        om, singular = lawbook.spec(law).all_robots(scene)
    if p.avoidance:
        om = om + laws.avoidance_xy(off, theta, adjacency, p.kappa_p, p.d0)
    if faults is not None:  # a robot whose law failed stops (its agent's safe stop)
        down = faults["law_error"] | faults["law_nonfinite"]
        om = np.where(down, 0.0, om)
        v = np.where(down, 0.0, v)
    om = np.where(np.isfinite(om), om, 0.0)
    clipped = np.clip(om, -p.omega_max, p.omega_max)
    if batch:
        return Output(clipped, singular.sum(axis=-1), np.sum(clipped != om, axis=-1), adjacency, v, faults)
    return Output(clipped, int(singular.sum()), int(np.sum(clipped != om)), adjacency, v, faults)


def _custom(p: Params, adjacency, xy, theta, omega_now, t, v_now):
    """A custom law on every robot's measurements: (v saturated to [0, speed], omega, faults).
    A call that raises or answers the wrong shape fails every robot of the call (law_error);
    a value not finite fails its robot (law_nonfinite)."""
    lead = np.shape(theta)
    speed = np.broadcast_to(np.asarray(p.speed, float), lead)
    if p.rates:
        vis = all_pairs(xy, theta, speed if v_now is None else v_now, omega_now, rates=True)
        bearing, rng, flow, loom = vis.bearing, vis.range, vis.flow, vis.loom
    else:  # bearing and range alone, no flow or loom (NaN)
        bearing, rng = pair_bearings(xy, theta, ranges=True)
        flow = loom = np.full(rng.shape, np.nan)
    m = custom.Measurements(bearing, rng, flow, loom, adjacency, speed,
                            np.broadcast_to(np.asarray(omega_now, float), lead), float(t))
    faults = {"law_error": np.zeros(lead, bool), "law_nonfinite": np.zeros(lead, bool)}
    try:
        v, om = custom.call(p.law_fn, m, p.law_params, lead, per_robot=True)
    except custom.LawFault as exc:
        faults[exc.reason] = np.ones(lead, bool)
        return np.zeros(lead), np.zeros(lead), faults
    faults["law_nonfinite"] = ~np.isfinite(om) | (~np.isfinite(v) if v is not None else False)
    # those robots stop in formation_omega, after the avoidance term is added
    return (speed if v is None else np.clip(v, 0.0, speed)), om, faults


@dataclass
class SimResult:
    """Sampled ground truth: t (T,), xy (T, n, 2), theta (T, n), omega (T, n), v (T, n); the
    contacts seen over every step (fleet.control.bodies, a record)."""

    exp: Experiment
    t: np.ndarray
    xy: np.ndarray
    theta: np.ndarray
    omega: np.ndarray
    counts: dict = field(default_factory=dict)
    v: np.ndarray | None = None
    contacts: dict | None = None


SHARED = ("n", "graph", "law", "form", "a custom law's function, file and params", "avoidance", "sensing (on, occlusion, body radius)", "dt_s", "duration_s",
          "integrator", "truth_hz", "safety (on)")


def batch_shape(exp: Experiment) -> tuple:
    """What experiments must share to run as one batch (their numbers may differ)."""
    sn = exp.sensing
    sensing = None if sn is None else (sn.occlusion, sn.body_radius if sn.occlusion else None)
    law = exp.law
    own = (law.function, law.file, law.sha256, law.rates, json.dumps(law.params, sort_keys=True)) \
        if law.name == "custom" else None  # params reach the callable as given: not batched across values
    return (exp.robots.n, tuple(exp.graph().edges), exp.graph().directed, exp.law.name, exp.law.form, own,
            exp.avoidance.enabled, sensing, exp.dt_s, exp.duration_s, exp.integrator, exp.record.truth_hz,
            exp.safety.enabled)


def simulate(exp: Experiment, progress=None) -> SimResult:
    """Run the experiment for duration_s with step dt_s; sample truth at record.truth_hz."""
    return simulate_batch([exp], progress)[0]


def simulate_batch(exps: list[Experiment], progress=None) -> list[SimResult]:
    """Run experiments that differ only in their numbers (seed, initial poses, gains, speed,
    limits) as one array program: state (B, n, 3). Each result equals simulate() of that
    experiment alone (tests/sim/test_batch.py). ValueError if they differ in structure."""
    exps = [resolve(e) for e in exps]
    shapes = {batch_shape(e) for e in exps}
    if len(shapes) != 1:
        raise ValueError(f"simulate_batch: experiments must share {', '.join(SHARED)}")
    e0 = exps[0]
    single = len(exps) == 1
    p = Params.of(exps)
    adj = e0.graph().adjacency()
    state = np.array([[[q.x, q.y, q.theta] for q in e.robots.poses] for e in exps], float)  # (B, n, 3)
    if single:
        state = state[0]
    speed = p.speed
    dt = e0.dt_s
    # bodies: contacts on every step, per experiment (the tracker's rule, fleet.control.bodies);
    # the filter (safety on): every robot's v through its barriers, evaluated each step and
    # held over it, as the agents do each tick (its tick is the step here)
    bodies = [Bodies(e.robots.n, e.robots.radius, e.robots.on_contact, None if e.arena is None else e.arena.area,
                     reach=2 * e.robots.speed * dt) for e in exps]
    bars = [Barrier.of(e.model_copy(update={"tracker": e.tracker.model_copy(update={"pose_hz": 1.0 / dt})}))
            for e in exps] if e0.safety.enabled else None
    # each robot's deadlock monitor, from its own law's speed and filtered speed (as each agent's)
    locks = [Deadlocks(e.robots.n, dt, bars[b].deadlock_s) for b, e in enumerate(exps)] if bars else None
    steered = None  # the filter's turn rates, held over the step where it changed the law's
    v_now = np.broadcast_to(np.asarray(speed, float), state.shape[:-1]).copy()
    filt = {"active": np.zeros(len(exps), int), "infeasible": np.zeros(len(exps), int)}
    steps = int(round(e0.duration_s / dt))
    every = max(1, int(round(1.0 / (e0.record.truth_hz * dt))))
    omega = np.zeros(state.shape[:-1])
    ts, xys, ths, oms, vs = [], [], [], [], []
    singular = np.zeros(len(exps), int)
    saturated = np.zeros(len(exps), int)
    # sensing: how the graph switched (edges appearing/vanishing), its mean size, robots alone
    sense = {"switches": np.zeros(len(exps), int), "edges": np.zeros(len(exps)), "alone": np.zeros(len(exps), int)}
    seen_before = None

    crashed = np.zeros(state.shape[:-1], bool)

    own_v = p.law_fn is not None  # a custom law may set v (and its flow sees the executed speeds)
    law_faults = {r: np.zeros(state.shape[:-1], int) for r in ("law_error", "law_nonfinite")} if own_v else None

    def deriv(_t, s):
        out = formation_omega(p, adj, s[..., :2], s[..., 2], omega, _t, v_now if own_v else None)
        om = out.omega if steered is None else np.where(steered[0], steered[1], out.omega)
        om = np.where(crashed, 0.0, om) if bodies_on else om
        return np.stack([v_now * np.cos(s[..., 2]), v_now * np.sin(s[..., 2]), om], axis=-1)

    bodies_on = any(b.active for b in bodies)
    for k in range(steps + 1):
        out = formation_omega(p, adj, state[..., :2], state[..., 2], omega, k * dt, v_now if own_v else None)
        omega = out.omega
        v_law = p.speed
        if own_v:
            v_law = v_now = out.v
            for reason, hit in out.faults.items():
                law_faults[reason] += hit
        if bars is not None:
            v_now, om_f = _filtered(bars, v_law, omega, state, filt, single, locks)
            steered = (om_f != omega, om_f)
            omega = om_f
        if bodies_on:
            v_now = np.where(crashed, 0.0, v_now)
            omega = np.where(crashed, 0.0, omega)
        if k % every == 0:
            ts.append(k * dt)
            xys.append(state[..., :2].copy())
            ths.append(state[..., 2].copy())
            oms.append(omega.copy())
            vs.append(np.array(v_now, float))
            if progress is not None:
                progress(k * dt, state)
        if p.sensing:  # every instant the tracker publishes, the last one too
            seen = out.adjacency
            if seen_before is not None:
                sense["switches"] += switches(seen_before, seen)
            sense["edges"] += np.sum(seen, axis=(-2, -1))
            sense["alone"] += np.sum(seen.sum(axis=-1) == 0, axis=-1)
            seen_before = seen
        if k == steps:
            break
        singular += out.singular
        saturated += out.saturated
        before = state
        if e0.integrator == "zoh":
            x, y, th = arc_step(state[..., 0], state[..., 1], state[..., 2], v_now, omega, dt)
            state = np.stack([x, y, th], axis=-1)
        else:
            state = rk4_step(deriv, state, k * dt, dt)
        if bodies_on:
            state, crashed = _contacts(bodies, before, state, k * dt, dt, single)
    t = np.array(ts)
    xy, th, om, vv = np.array(xys), np.array(ths), np.array(oms), np.array(vs)  # (T, [B,] n, ...)
    if single:
        xy, th, om, vv = xy[:, None], th[:, None], om[:, None], vv[:, None]
    results = []
    for b, e in enumerate(exps):
        counts = {"steps": steps, "singular": int(singular[b]), "saturated": int(saturated[b])}
        if p.sensing:
            counts.update(sensing_switches=int(sense["switches"][b]), sensing_alone=int(sense["alone"][b]),
                          sensing_edges_mean=round(float(sense["edges"][b]) / (steps + 1), 3))
        if bars is not None:
            counts.update(safety_active=int(filt["active"][b]), safety_infeasible=int(filt["infeasible"][b]),
                          **locks[b].summary())
        if law_faults is not None:  # robot-steps each robot was stopped for its law's fault
            for reason, per in law_faults.items():
                row = per if single else per[b]
                counts[reason] = int(row.sum())
                counts[f"{reason}_by_robot"] = {rid: int(c) for rid, c in zip(e.robots.id_list(), row) if c}
        results.append(SimResult(e, t, xy[:, b], th[:, b], om[:, b], counts, vv[:, b],
                                 bodies[b].record(e.robots.id_list())))
    return results


def _filtered(bars, v_nom, omega, state, filt, single, locks):
    """(v, omega) of every robot through its safety filter (fleet.control.safety.filter_all),
    per experiment (the barriers' numbers may differ), each robot's deadlock monitor with it;
    counts robot-steps filtered and braked."""
    if single:
        f = filter_all(bars[0], v_nom, omega, state[..., :2], state[..., 2], locks[0])
        filt["active"][0] += int(np.sum(f.active))
        filt["infeasible"][0] += int(np.sum(f.infeasible))
        return f.v, f.omega
    v, om = np.empty(state.shape[:-1]), np.empty(state.shape[:-1])
    for b, bar in enumerate(bars):
        vb = v_nom if np.ndim(v_nom) == 0 else v_nom[b]
        f = filter_all(bar, vb, omega[b], state[b, :, :2], state[b, :, 2], locks[b])
        v[b], om[b] = f.v, f.omega
        filt["active"][b] += int(np.sum(f.active))
        filt["infeasible"][b] += int(np.sum(f.infeasible))
    return v, om


def _contacts(bodies, before, state, t0, dt, single):
    """Check every experiment's step for contacts (fleet.control.bodies); robots that touched
    (on_contact stop) go back to where they touched and stay. Returns (state, crashed)."""
    rows = [(bodies[0], before, state)] if single else [(bodies[b], before[b], state[b]) for b in range(len(bodies))]
    out, crashed = [], []
    for bd, s0, s1 in rows:
        if bd.active:
            bd.near_pairs(s0[:, :2])
            xy = bd.step(s0[:, :2], s1[:, :2], t0, t0 + dt)
            if bd.mode == "stop" and bd.crashed.any():
                s1 = s1.copy()
                s1[:, :2] = xy
                f = bd.stop_at
                s1[:, 2] = np.where(f < 1.0, s0[:, 2] + f * (s1[:, 2] - s0[:, 2]), s1[:, 2])
        out.append(s1)
        crashed.append(bd.crashed.copy())
    if single:
        return out[0], crashed[0]
    return np.stack(out), np.stack(crashed)
