"""Extended Kalman filter of every robot at once, state (x, y, theta), arrays over robots.

predict: unicycle motion (exact arc) with odometry (v, omega) over dt; the odometry noise enters
through the input Jacobian G. correct: a camera fix of the full pose (H = I), angle-wrapped
innovation, Mahalanobis gate, Joseph-form covariance update. Time is always an argument;
nothing here reads a clock. Non-finite inputs are refused (the filter is left unchanged).

BatchFilter fuses fixes that arrive late (camera latency): it keeps the last few steps'
priors, inputs and fixes, applies a late fix at its capture time and re-predicts to now
(re-filtering, exact for a linearised filter: the same result as if the fix had come in time).
All robots share the step times (one plant clock), so a late fix of any subset of robots is
one array program per step replayed. ``predict`` and ``correct`` of one robot are the same
code with n = 1.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from fleet.control.geometry import wrap_angle
from fleet.control.kinematics import arc_step

X, Y, TH = 0, 1, 2  # state indices
GATE_CHI2_3DOF = 16.27  # 99.9 % quantile of chi-square with 3 degrees of freedom
_I3 = np.eye(3)


def _all_finite(a: np.ndarray) -> bool:
    return np.count_nonzero(np.isfinite(a)) == a.size  # (np.all costs 3 us at n = 5, 5 times a tick)


@dataclass
class EkfState:
    x: np.ndarray  # (3,) [m, m, rad]
    P: np.ndarray  # (3, 3)
    t: float  # time of the estimate [s]


def init(pose, sigma_xy: float, sigma_theta: float, t: float = 0.0) -> EkfState:
    """Start at a pose with a diagonal covariance."""
    return EkfState(np.array(pose, float), np.diag([sigma_xy**2, sigma_xy**2, sigma_theta**2]), float(t))


def predict_arrays(x: np.ndarray, P: np.ndarray, v, omega, dt: float, q_input, q_floor: float = 1e-8):
    """(x (n, 3), P (n, 3, 3)) propagated with odometry v[k], omega[k] over dt; q_input = cov of (v, omega).

    mean: the exact arc (the plant's own kinematics, no Euler bias); Jacobians at the mid-step
    heading, which is exact for the arc's chord direction."""
    v = np.asarray(v, float)
    omega = np.asarray(omega, float)
    if not (_all_finite(v) and _all_finite(omega) and math.isfinite(dt)) or dt < 0:
        raise ValueError("non-finite or negative odometry input")
    th = x[:, TH]
    n = len(x)
    out = np.empty((n, 3))  # filled column by column: np.stack costs more than the arc at n = 5
    out[:, X], out[:, Y], nth = arc_step(x[:, X], x[:, Y], th, v, omega, dt)
    out[:, TH] = wrap_angle(nth)
    mid = th + omega * dt / 2
    c, sn = np.cos(mid), np.sin(mid)
    F = _I3[None].repeat(n, axis=0)
    F[:, 0, 2] = -v * dt * sn
    F[:, 1, 2] = v * dt * c
    G = np.zeros((n, 3, 2))
    G[:, 0, 0] = dt * c
    G[:, 1, 0] = dt * sn
    G[:, 2, 1] = dt
    Pn = F @ P @ F.transpose(0, 2, 1) + G @ np.asarray(q_input, float) @ G.transpose(0, 2, 1) + q_floor * dt * _I3
    return out, 0.5 * (Pn + Pn.transpose(0, 2, 1))


def correct_arrays(x: np.ndarray, P: np.ndarray, z, R, gate: float = GATE_CHI2_3DOF):
    """Fuse pose fixes z (m, 3) with covariance R (3, 3) into (x (m, 3), P (m, 3, 3)); rows
    beyond the gate are left as they were. Returns (x, P, accepted (m,), mahalanobis2 (m,))."""
    z = np.asarray(z, float)
    if z.ndim != 2 or z.shape[1] != 3 or not _all_finite(z):
        raise ValueError("non-finite camera fix")
    R = np.asarray(R, float)
    innov = z - x
    innov[:, TH] = wrap_angle(innov[:, TH])
    S_inv = np.linalg.inv(P + R)
    d2 = np.einsum("ki,kij,kj->k", innov, S_inv, innov)
    ok = d2 <= gate
    K = P @ S_inv
    xn = x + np.einsum("kij,kj->ki", K, innov)
    xn[:, TH] = wrap_angle(xn[:, TH])
    IK = _I3 - K
    Pn = IK @ P @ IK.transpose(0, 2, 1) + K @ R @ K.transpose(0, 2, 1)  # Joseph form: stays SPD
    Pn = 0.5 * (Pn + Pn.transpose(0, 2, 1))
    return np.where(ok[:, None], xn, x), np.where(ok[:, None, None], Pn, P), ok, d2


def predict(s: EkfState, v: float, omega: float, dt: float, q_input, q_floor: float = 1e-8) -> EkfState:
    """One robot's predict (predict_arrays with n = 1)."""
    x, P = predict_arrays(s.x[None], s.P[None], [v], [omega], dt, q_input, q_floor)
    return EkfState(x[0], P[0], s.t + dt)


@dataclass(frozen=True)
class Correction:
    state: EkfState
    accepted: bool
    mahalanobis2: float


def correct(s: EkfState, z, R, gate: float = GATE_CHI2_3DOF) -> Correction:
    """One robot's fix (correct_arrays with n = 1); the state itself when gated out."""
    z = np.asarray(z, float)
    if z.shape != (3,):
        raise ValueError("non-finite camera fix")
    x, P, ok, d2 = correct_arrays(s.x[None], s.P[None], z[None], R, gate)
    if not ok[0]:
        return Correction(s, False, float(d2[0]))
    return Correction(EkfState(x[0], P[0], s.t), True, float(d2[0]))


@dataclass
class _Step:
    t: float  # time of this step's prior
    x: np.ndarray  # (n, 3) every robot's estimate at t before the fixes captured at t
    P: np.ndarray  # (n, 3, 3)
    fixes: list = field(default_factory=list)  # (robots (m,) sorted, z (m, 3), R) captured at t, in fusion order
    u: tuple | None = None  # (v (n,), omega (n,), dt, q_input) from t to the next step


class BatchFilter:
    """Every robot's EKF; fuses a fix at the time it was captured, up to horizon_s in the past."""

    def __init__(self, x0, P0, horizon_s: float, t: float = 0.0, gate: float = GATE_CHI2_3DOF):
        self.x = np.array(x0, float).reshape(-1, 3)
        self.P = np.array(P0, float).reshape(-1, 3, 3)
        self.t = float(t)
        self.horizon_s = horizon_s
        self.gate = gate
        self.steps: deque[_Step] = deque([_Step(self.t, self.x.copy(), self.P.copy())])

    def predict(self, v, omega, dt: float, q_input) -> None:
        """Every robot over dt with its odometry (v[k], omega[k])."""
        self.x, self.P = predict_arrays(self.x, self.P, v, omega, dt, q_input)
        self.steps[-1].u = (np.array(v, float), np.array(omega, float), dt, q_input)
        self.t += dt
        self.steps.append(_Step(self.t, self.x.copy(), self.P.copy()))
        while len(self.steps) > 1 and self.steps[1].t < self.t - self.horizon_s - 1e-9:
            self.steps.popleft()

    def fuse(self, robots, z, R, t_capture: float) -> tuple[np.ndarray, np.ndarray]:
        """Fuse fixes z (m, 3) of robots (m,) (sorted, distinct) captured at t_capture; returns
        (accepted (m,), mahalanobis2 (m,)) of the correction made at that time."""
        robots = np.asarray(robots, int)
        k = self._index(t_capture)
        step = self.steps[k]
        latest = k == len(self.steps) - 1
        x, P = (self.x[robots], self.P[robots]) if latest else self._posterior_before(step, robots)
        xn, Pn, ok, d2 = correct_arrays(x, P, z, R, self.gate)
        took = robots[ok]
        if len(took):
            step.fixes.append((took, np.asarray(z, float)[ok], np.asarray(R, float)))
            if latest:  # in time: the ordinary update
                self.x[took], self.P[took] = xn[ok], Pn[ok]
            else:
                self._replay(k, took)
        return ok, d2

    def reset(self, robot: int, x, P, t_capture: float) -> None:
        """Start one robot's track again at pose x with covariance P, as of t_capture (a
        re-acquisition): its fixes since then are dropped and it is re-predicted to now."""
        k = self._index(t_capture)
        for step in list(self.steps)[k:]:
            step.fixes = [(fr[fr != robot], fz[fr != robot], fR) for fr, fz, fR in step.fixes if np.any(fr != robot)]
        step = self.steps[k]
        step.x[robot], step.P[robot] = np.asarray(x, float), np.asarray(P, float)
        self._replay(k, np.array([robot]))

    def _index(self, t: float) -> int:
        for k in range(len(self.steps) - 1, -1, -1):
            if self.steps[k].t <= t + 1e-9:
                return k
        return 0  # older than the horizon: fused at the oldest step kept

    @staticmethod
    def _posterior_before(step: _Step, robots: np.ndarray, x=None, P=None):
        """The estimate of those robots at the step's time after the fixes it holds (re-applied)."""
        x = step.x[robots] if x is None else x
        P = step.P[robots] if P is None else P
        for fr, fz, fR in step.fixes:
            pos = np.searchsorted(fr, robots)
            has = (pos < len(fr)) & (fr[np.minimum(pos, len(fr) - 1)] == robots)
            if has.any():
                x[has], P[has], _, _ = correct_arrays(x[has], P[has], fz[pos[has]], fR, gate=np.inf)
        return x, P

    def _replay(self, k: int, robots: np.ndarray) -> None:
        x, P = self._posterior_before(self.steps[k], robots)
        for j in range(k, len(self.steps) - 1):
            v, omega, dt, q = self.steps[j].u
            x, P = predict_arrays(x, P, v[robots], omega[robots], dt, q)
            nxt = self.steps[j + 1]
            nxt.x[robots], nxt.P[robots] = x, P
            x, P = self._posterior_before(nxt, robots, x, P)  # x, P fresh from the predict
        self.x[robots], self.P[robots] = x, P
