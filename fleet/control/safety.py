"""The safety filter: a discrete-time control barrier function on every robot (pure numpy).

Robot i and a robot j within the proximity sensor's range, centres p_i, p_j, offset
Delta = p_i - p_j, safe distance D (2 r + margin + what both travel during the command
latency): the barrier h = |Delta|^2 - D^2 >= 0. Over one tick tau with (v, omega) held, the
exact arc moves robot i by v * g_i, where

    g_i = tau * sinc(omega_i tau / 2) * (cos(theta_i + omega_i tau / 2), sin(...)),

linear in v for the omega the robot will turn at (the law's, saturated). Then
|Delta'|^2 >= |Delta|^2 + 2 Delta . (v_i g_i - v_j g_j), and the tick keeps
h' >= (1 - alpha) h if each robot takes half of it (Wang, Ames and Egerstedt's reciprocal
split, IEEE T-RO 2017):

    2 v_i Delta . g_i >= -alpha max(h, 0) / 2,      alpha = 1 - exp(-gain tau).

Inside the safe distance (h < 0: a start closer than D, or an estimate error) the constraint
asks only that the pair not close in (h' >= h), never a recovery faster than the robots can
drive (which would leave no speed at all and stall them there for good); the law's motion
takes them apart.
Each robot needs only its own pose and the neighbour's position, never its heading or
command. The own heading is known to heading_error: the constraint holds for every heading
within it (the term 2 |v| |Delta| |g| 2 sin(error / 2), a bound on |Delta . (g_true - g)|). Each constraint is an interval of v; the
filter takes the v nearest the law's within all of them and the robot's limits
|v| <= v_max (a quadratic programme in one variable: a clip), and leaves omega to the law,
so the robot keeps turning while it brakes. In every state v = 0 satisfies every
constraint: the filter is always feasible, and saturation to |v| <= v_max never breaks it.
When nothing but v = 0 is allowed the robot brakes and turns as its law says, until it faces
a way out. (``combine`` still brakes if the intervals ever failed to meet, which the
constraints above cannot produce: counted as infeasible.) An arena edge n . p <= c is a barrier the robot
takes whole: v n . g <= alpha (c - r - margin / 2 - v_max latency - n . p).

With no robot in range and no arena the law's command passes unchanged, bit for bit.

That is the brake-only filter (safety.steer false). The steering filter (the default, _steer)
keeps the law's command wherever the constraints above admit it; where they would brake it, it
tries CANDIDATES turn rates, each with its own exact interval of v (so whichever wins is safe
by the argument above), and picks by the speed each allows now and along the heading it
reaches safety.lookahead later, so a robot turns away instead of only braking; a circling
robot's turn is priced by what it does to the velocity of its circle's centre (Barrier.orbit),
and one candidate is the law's own path at a lower speed. Deadlocks (a
robot standing while its law wants to move, fleet.control.deadlocks) are resolved by asking the same filter
for a turn to the open side. docs/safety.md, Steering.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from fleet.control.deadlocks import Deadlocks, open_side


class Barrier(NamedTuple):
    distance: float  # D: the centre distance kept [m]
    wall: float  # how far a centre keeps from an arena edge [m]
    tau: float  # one tick [s]
    alpha: float  # the share of h a tick may lose
    sin_err: float  # |g_true - g| / |g| at the own heading error allowed for: 2 sin(error / 2)
    range: float  # proximity sensor range [m]
    v_max: float  # |v| limit [m/s]
    arena: tuple[float, float, float, float] | None = None
    omega_max: float = 1.5  # |omega| limit [rad/s]: the turn rates the steering filter tries
    lookahead: float = 0.5  # a turn is judged by the speed it allows this long ahead [s]
    steer: bool = False  # choose (v, omega) together (else v only, omega the law's)
    deadlock_s: float = 2.0  # standing this long while the law wants to move: a deadlock [s]
    resolve: bool = True  # a robot in deadlock heads for the open side (else only reported)
    orbit: float = 0.0  # a circular law's circle radius v / omega0, signed as omega0 (0: no circle) [m]

    @classmethod
    def of(cls, exp) -> "Barrier":
        return cls.make(exp.safety, exp.robots.radius, exp.robots.speed, exp.tracker.pose_hz, exp.latency_s(),
                        None if exp.arena is None else exp.arena.area, exp.robots.omega_max, exp.law)

    @classmethod
    def make(cls, sf, radius: float, speed: float, pose_hz: float, latency_s: float, arena=None,
             omega_max: float = 1.5, law=None) -> "Barrier":
        """From the config's numbers (an Experiment's, or an AgentConfig's: the same formula)."""
        tau = 1.0 / pose_hz
        orbit = sf.orbit
        if orbit is None:
            orbit = speed / law.omega0 if law is not None and law.circling else 0.0
        return cls(2 * radius + sf.margin + 2 * speed * latency_s, radius + sf.margin / 2 + speed * latency_s, tau,
                   1.0 - math.exp(-sf.gain * tau), 2 * math.sin(math.radians(sf.heading_error_deg) / 2), sf.range,
                   speed, None if arena is None else tuple(arena), omega_max, sf.lookahead, sf.steer, sf.deadlock_s,
                   sf.resolve_deadlocks, orbit)


def displacement(theta, omega, tau: float):
    """g: where one tick of the exact arc takes a robot per unit speed, (..., 2)."""
    half = np.asarray(omega, float) * (tau / 2)
    small = np.abs(half) < 1e-9
    sinc = np.where(small, 1.0, np.sin(half) / np.where(small, 1.0, half))
    heading = np.asarray(theta, float) + half
    return np.stack([tau * sinc * np.cos(heading), tau * sinc * np.sin(heading)], axis=-1)


def _interval(ag, spread, b):
    """The v with v * (ag -/+ spread) >= b (the sign of v choosing the term), for b <= 0 (every
    constraint here: the barriers enter as max(h, 0)): an interval [lo, hi] that holds 0.
    ag, spread, b arrays of one shape; spread >= 0."""
    a_pos, a_neg = ag - spread, ag + spread  # the worst heading for v >= 0 and for v <= 0
    with np.errstate(divide="ignore", invalid="ignore"):
        hi = np.where(a_pos < 0, b / np.where(a_pos < 0, a_pos, -1.0), np.inf)
        lo = np.where(a_neg > 0, b / np.where(a_neg > 0, a_neg, 1.0), -np.inf)
    return lo, hi


class Filtered(NamedTuple):
    v: np.ndarray | float
    active: np.ndarray | bool  # the filter changed the command
    infeasible: np.ndarray | bool  # no command met every constraint: stopped (cannot happen; counted)
    near: np.ndarray | int  # robots within range
    omega: np.ndarray | float | None = None  # the turn rate chosen (the law's unless steering)
    deadlocked: np.ndarray | bool = False  # the robot is resolving a deadlock (fleet.control.deadlocks)


def pair_limits(bar: Barrier, delta, in_range, g):
    """(lo, hi) on v from each pair: delta (..., k, 2) own centre minus the other's, in_range
    (..., k) bool, g (..., 2) the own displacement per unit speed. Out of range: (-inf, inf)."""
    dx, dy = delta[..., 0], delta[..., 1]
    gx, gy = g[..., 0][..., None], g[..., 1][..., None]
    d2 = dx * dx + dy * dy
    h = d2 - bar.distance * bar.distance
    g_norm = np.hypot(gx, gy)
    ag = 2.0 * (dx * gx + dy * gy)
    spread = 2.0 * np.sqrt(d2) * g_norm * bar.sin_err
    lo, hi = _interval(ag, spread, -bar.alpha * np.maximum(h, 0.0) / 2.0)
    return np.where(in_range, lo, -np.inf), np.where(in_range, hi, np.inf)


def wall_limits(bar: Barrier, xy, g):
    """(lo, hi) on v from the four arena edges for centres xy (..., 2)."""
    x0, x1, y0, y1 = bar.arena
    w = bar.wall
    gx, gy = g[..., 0], g[..., 1]
    g_norm = np.hypot(gx, gy)
    lo, hi = np.full(np.shape(gx), -np.inf), np.full(np.shape(gx), np.inf)
    # edge: (the outward normal's component of g, of p, the edge's offset c)
    for ng, npos, c in ((gx, xy[..., 0], x1), (-gx, -xy[..., 0], -x0), (gy, xy[..., 1], y1), (-gy, -xy[..., 1], -y0)):
        h = c - w - npos
        lo_k, hi_k = _interval(-ng, g_norm * bar.sin_err, -bar.alpha * np.maximum(h, 0.0))
        lo, hi = np.maximum(lo, lo_k), np.minimum(hi, hi_k)
    return lo, hi


def combine(v_nom, lo, hi, v_max):
    """The v nearest v_nom within [lo, hi] and |v| <= v_max; brake (0) when they do not meet."""
    lo_all, hi_all = np.maximum(lo, -v_max), np.minimum(hi, v_max)
    infeasible = lo_all > hi_all
    v = np.where(infeasible, 0.0, np.clip(v_nom, np.minimum(lo_all, hi_all), hi_all))
    return v, infeasible


def filter_one(bar: Barrier, v_nom: float, omega: float, xy, theta: float, others,
               deadlocks: Deadlocks | None = None) -> Filtered:
    """One robot's filter (an agent's): its own fused pose, the law's (v, omega), and the fused
    positions (k, 2) of the robots its proximity sensor reports. The same arithmetic as
    filter_all's row for that robot (networked runs equal fleet sim)."""
    others = np.asarray(others, float).reshape(-1, 2)
    own = np.asarray(xy, float)
    delta = (own[None, :] - others)[None]  # (1, k, 2)
    in_range = np.hypot(delta[..., 0], delta[..., 1]) <= bar.range
    if _untouched(bar, in_range, deadlocks, v_nom):
        return Filtered(v_nom, False, False, 0, omega)  # nothing near: the law's command, untouched
    f = _filter(bar, np.array([v_nom], float), np.array([omega], float), own[None], np.array([theta], float),
                delta, in_range, deadlocks)
    v, om = float(f.v[0]), float(f.omega[0])
    return Filtered(v, bool(f.active[0]), bool(f.infeasible[0]), int(f.near[0]), om, bool(f.deadlocked[0]))


def filter_all(bar: Barrier, v_nom, omega, xy, theta, deadlocks: Deadlocks | None = None) -> Filtered:
    """Every robot's filter at once (fleet sim, the reference): xy (..., n, 2), theta and
    omega (..., n); each robot sees the others within range, as its sensor would."""
    delta = xy[..., :, None, :] - xy[..., None, :, :]  # (..., n, n, 2): own minus the other's
    n = xy.shape[-2]
    in_range = (np.hypot(delta[..., 0], delta[..., 1]) <= bar.range) & ~np.eye(n, dtype=bool)
    v_nom = np.broadcast_to(np.asarray(v_nom, float), np.shape(theta))
    omega = np.broadcast_to(np.asarray(omega, float), np.shape(theta))
    if _untouched(bar, in_range, deadlocks, v_nom):
        none = np.zeros(np.shape(theta), bool)
        return Filtered(v_nom, none, none, in_range.sum(axis=-1), omega, none)
    return _filter(bar, v_nom, omega, xy, np.asarray(theta, float), delta, in_range, deadlocks)


def _untouched(bar: Barrier, in_range, deadlocks: Deadlocks | None, v_nom) -> bool:
    """No robot in range, no arena and no deadlock being resolved: the law's command stands
    (the deadlock monitors see it driven as the law says)."""
    if in_range.any() or bar.arena is not None or (deadlocks is not None and bar.resolve and deadlocks.active.any()):
        return False
    if deadlocks is not None:
        deadlocks.update(v_nom, v_nom)
    return True


def _filter(bar: Barrier, v_nom, omega, xy, theta, delta, in_range, deadlocks) -> Filtered:
    """Rows (..., n) of robots, each with the offsets delta (..., n, k, 2) to the k others
    (own minus other) and which are in range: the filtered (v, omega)."""
    near = in_range.sum(axis=-1)
    law_v, law_omega = v_nom, omega
    resolving = np.zeros(np.shape(theta), bool)
    if deadlocks is not None and bar.resolve:  # in deadlock: head for the open side, the filter keeping it safe
        resolving = deadlocks.active.reshape(np.shape(theta))
        omega = np.where(resolving, open_side(bar.omega_max, theta, delta, in_range), omega)
    if bar.steer:
        v, om, infeasible = _steer(bar, v_nom, omega, xy, theta, delta, in_range)
    else:  # the brake-only filter: the law's turn rate, the one candidate
        lo, hi = _limits(bar, xy, delta, in_range, displacement(theta, omega, bar.tau)[..., None, :])
        v, infeasible = combine(v_nom, lo[..., 0], hi[..., 0], bar.v_max)
        om = omega
    # nothing in range and no arena: the law's command, bit for bit (as the early return does)
    none_near = (near == 0) if bar.arena is None else np.zeros(np.shape(theta), bool)
    none_near &= ~resolving
    v = np.where(none_near, law_v, v)
    om = np.where(none_near, law_omega, om)
    if deadlocks is not None:
        deadlocks.update(law_v, v)
    active = (v != law_v) | (om != law_omega)
    return Filtered(v, active, infeasible & ~none_near, near, om, resolving)


CANDIDATES = 15  # turn rates the steering filter tries, evenly over [-omega_max, omega_max] (0 among them)
TURN_WEIGHT = 4.0  # a turn across the whole range costs four full brakes while the law's turn keeps its speed
TURN_WEIGHT_STOPPED = 0.25  # ... and a quarter of one where the law's turn would have to stop
PATH_KEPT = 0.5  # the law's path is the reference turn while its turn rate keeps this share of its speed
CLOCKWISE = 1e-3  # the rotational rule: of two equal choices every robot takes the clockwise one


def _steer(bar: Barrier, v_nom, omega, xy, theta, delta, in_range):
    """The command nearest the law's (v, omega) in the set that keeps every pair safe.

    The law's command whenever the exact barrier admits it (the filter acts where the brake-only
    one would). Otherwise each candidate turn rate (the law's and CANDIDATES across the limits)
    gets the exact one-tick barrier's interval of v (pair_limits / wall_limits: it holds v = 0,
    turning on the spot moves no centre) and the speed it allows now; and it is judged by the
    speed the same barrier would allow along the heading that turn reaches after lookahead
    seconds: turning away from a robot ahead buys speed, turning towards it costs it, so the
    robot steers instead of only braking. The candidate with the least cost (both speeds'
    shortfall, the turn's change from the law's, and the clockwise rule for ties) wins. Safety is
    the exact barrier's, whichever candidate wins. Returns (v, omega, infeasible)."""
    # the law's command first: where the barrier admits it for every row (most ticks of a robot
    # with a neighbour in range) the other candidates and the lookahead are not needed
    lo, hi = _limits(bar, xy, delta, in_range, displacement(theta, omega, bar.tau)[..., None, :])
    v_law = _clip(v_nom, lo[..., 0], hi[..., 0])
    if np.all((lo[..., 0] <= hi[..., 0]) & (v_law == v_nom)):
        return np.array(v_nom, float), omega, np.zeros(np.shape(omega), bool)
    # the share of its speed the law's own turn keeps; and the law's path at that speed: braking
    # at the law's turn rate would tighten the path (radius v / omega) and move the robot's
    # circle centre backwards
    kept = np.clip(np.where(v_nom != 0, v_law / np.where(v_nom != 0, v_nom, 1.0), 1.0), 0.0, 1.0)
    path = omega * kept
    ref = np.where(kept >= PATH_KEPT, path, omega)  # a robot about to stop turns on the spot as the law turns
    grid = np.broadcast_to(np.linspace(-bar.omega_max, bar.omega_max, CANDIDATES), np.shape(omega) + (CANDIDATES,))
    cand = np.concatenate([omega[..., None], path[..., None], grid], axis=-1)
    lo, hi = _limits(bar, xy, delta, in_range, displacement(theta[..., None], cand, bar.tau))
    ok = lo <= hi  # holds v = 0 always
    v_c = _clip(v_nom[..., None], lo, hi)
    ahead = theta[..., None] + cand * bar.lookahead
    flo, fhi = _limits(bar, xy, delta, in_range, displacement(ahead, cand, bar.tau))
    v_f = _clip(v_nom[..., None], flo, fhi)
    # a turn away from the law's costs much while the law's own turn keeps most of the speed (its
    # turn is the formation: brake a little), little once it would have to stop (turn away)
    weight = TURN_WEIGHT_STOPPED + (TURN_WEIGHT - TURN_WEIGHT_STOPPED) * kept ** 2
    cost = ((((v_c - v_nom[..., None]) ** 2 + (v_f - v_nom[..., None]) ** 2) / bar.v_max ** 2)
            + weight[..., None] * _turn_cost(bar, cand, v_c, v_nom, omega, ref, kept)
            + CLOCKWISE * cand / bar.omega_max)
    cost = np.where(ok, cost, np.inf)
    law_ok = ok[..., 0] & (v_c[..., 0] == v_nom)
    pick = np.where(law_ok, 0, np.argmin(cost, axis=-1))
    v = np.take_along_axis(v_c, pick[..., None], axis=-1)[..., 0]
    om = np.take_along_axis(cand, pick[..., None], axis=-1)[..., 0]
    infeasible = ~np.any(ok, axis=-1)
    v, om = np.where(infeasible, 0.0, v), np.where(infeasible, 0.0, om)
    return v, om, infeasible


def _turn_cost(bar: Barrier, cand, v_c, v_nom, omega, ref, kept):
    """Each candidate's departure from the law's turn. Circling (bar.orbit = v0 / omega0), in
    the formation's own currency: the velocity of the robot's circle centre c = p + orbit
    n(theta), c' = (v - orbit omega) g, against the law's, so braking and turning are priced
    alike (a turn by d omega at full speed moves the centre orbit d omega, as fast as braking by
    that much would). Priced by turn rate instead, a turn that tightens a 1.75 m circle to 1.3 m
    cost a hundredth of a 15 % brake, and dense robots pinned inside a full circle turned in for
    ever. Otherwise (the parallel laws), or for a robot about to stop (its law's turn keeps under
    PATH_KEPT of its speed: it turns on the spot, which moves no centre), the turn rate's change
    from the reference over the range of turn rates."""
    by_rate = ((cand - ref[..., None]) / (2 * bar.omega_max)) ** 2
    if not bar.orbit:
        return by_rate
    drift = (v_c - bar.orbit * cand) - (v_nom - bar.orbit * omega)[..., None]
    return np.where((kept >= PATH_KEPT)[..., None], (drift / bar.v_max) ** 2, by_rate)


def _clip(v, lo, hi):
    """The v nearest v within [lo, hi] (lo itself where the interval is empty)."""
    return np.clip(v, lo, np.maximum(lo, hi))


def _limits(bar: Barrier, xy, delta, in_range, g):
    """The exact barriers' interval of v for displacements g (..., n, C, 2), within the limits."""
    lo, hi = pair_limits(bar, delta[..., None, :, :], in_range[..., None, :], g)  # (..., n, C, k)
    lo, hi = lo.max(axis=-1), hi.min(axis=-1)
    if bar.arena is not None:
        wlo, whi = wall_limits(bar, xy[..., None, :], g)
        lo, hi = np.maximum(lo, wlo), np.minimum(hi, whi)
    return np.maximum(lo, -bar.v_max), np.minimum(hi, bar.v_max)

