"""Extended Kalman filter for one robot, state (x, y, theta), written as the textbook steps.

predict: unicycle motion (exact arc) with odometry (v, omega) over dt; the odometry noise enters through
the input Jacobian G. correct: a camera fix of the full pose (H = I), angle-wrapped
innovation, Mahalanobis gate, Joseph-form covariance update. Time is always an argument;
nothing here reads a clock. Non-finite inputs are refused (the filter is left unchanged).

DelayedFilter fuses fixes that arrive late (camera latency): it keeps the last few steps'
priors, inputs and fixes, applies a late fix at its capture time and re-predicts to now
(re-filtering, exact for a linearised filter: the same result as if the fix had come in time).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np

from fleet.control.geometry import wrap_angle
from fleet.control.kinematics import arc_step

X, Y, TH = 0, 1, 2  # state indices
GATE_CHI2_3DOF = 16.27  # 99.9 % quantile of chi-square with 3 degrees of freedom


@dataclass
class EkfState:
    x: np.ndarray  # (3,) [m, m, rad]
    P: np.ndarray  # (3, 3)
    t: float  # time of the estimate [s]


def init(pose, sigma_xy: float, sigma_theta: float, t: float = 0.0) -> EkfState:
    """Start at a pose with a diagonal covariance."""
    return EkfState(np.array(pose, float), np.diag([sigma_xy**2, sigma_xy**2, sigma_theta**2]), float(t))


def predict(s: EkfState, v: float, omega: float, dt: float, q_input, q_floor: float = 1e-8) -> EkfState:
    """Propagate with odometry v [m/s], omega [rad/s] over dt [s]; q_input = cov of (v, omega)."""
    return predict_batch([s], [v], [omega], dt, q_input, q_floor)[0]


def predict_batch(states: list[EkfState], v, omega, dt: float, q_input, q_floor: float = 1e-8) -> list[EkfState]:
    """predict() of many robots' filters at once, arrays over robots.

    mean: the exact arc (the plant's own kinematics, no Euler bias); Jacobians at the mid-step
    heading, which is exact for the arc's chord direction."""
    v = np.asarray(v, float)
    omega = np.asarray(omega, float)
    if not (np.all(np.isfinite(v)) and np.all(np.isfinite(omega)) and np.isfinite(dt)) or dt < 0:
        raise ValueError("non-finite or negative odometry input")
    xs = np.array([s.x for s in states])  # (n, 3)
    Ps = np.array([s.P for s in states])  # (n, 3, 3)
    th = xs[:, TH]
    nx, ny, nth = arc_step(xs[:, X], xs[:, Y], th, v, omega, dt)
    x = np.stack([nx, ny, wrap_angle(nth)], axis=1)
    mid = th + omega * dt / 2
    c, sn = np.cos(mid), np.sin(mid)
    n = len(states)
    F = np.zeros((n, 3, 3))
    F[:, 0, 0] = F[:, 1, 1] = F[:, 2, 2] = 1.0
    F[:, 0, 2] = -v * dt * sn
    F[:, 1, 2] = v * dt * c
    G = np.zeros((n, 3, 2))
    G[:, 0, 0] = dt * c
    G[:, 1, 0] = dt * sn
    G[:, 2, 1] = dt
    Q = np.asarray(q_input, float)
    P = F @ Ps @ F.transpose(0, 2, 1) + G @ Q @ G.transpose(0, 2, 1) + q_floor * dt * np.eye(3)
    P = 0.5 * (P + P.transpose(0, 2, 1))
    return [EkfState(x[k], P[k], s.t + dt) for k, s in enumerate(states)]


@dataclass(frozen=True)
class Correction:
    state: EkfState
    accepted: bool
    mahalanobis2: float


def correct(s: EkfState, z, R, gate: float = GATE_CHI2_3DOF) -> Correction:
    """Fuse a pose fix z = (x, y, theta) with covariance R; reject outliers beyond the gate."""
    z = np.asarray(z, float)
    if z.shape != (3,) or not np.all(np.isfinite(z)):
        raise ValueError("non-finite camera fix")
    R = np.asarray(R, float)
    innov = z - s.x
    innov[TH] = wrap_angle(innov[TH])
    S = s.P + R
    S_inv = np.linalg.inv(S)
    d2 = float(innov @ S_inv @ innov)
    if d2 > gate:
        return Correction(s, False, d2)
    K = s.P @ S_inv
    x = s.x + K @ innov
    x[TH] = wrap_angle(x[TH])
    IK = np.eye(3) - K
    P = IK @ s.P @ IK.T + K @ R @ K.T  # Joseph form: stays symmetric positive definite
    return Correction(EkfState(x, 0.5 * (P + P.T), s.t), True, d2)


@dataclass
class _Step:
    t: float  # time of this step's prior
    prior: EkfState  # the estimate at t before the fixes captured at t
    fixes: list = field(default_factory=list)  # (z, R) captured at t, in fusion order
    u: tuple | None = None  # (v, omega, dt, q_input) from t to the next step


class DelayedFilter:
    """An EKF that fuses a fix at the time it was captured, up to horizon_s in the past."""

    def __init__(self, state: EkfState, horizon_s: float, gate: float = GATE_CHI2_3DOF):
        self.state = state
        self.horizon_s = horizon_s
        self.gate = gate
        self.steps: deque[_Step] = deque([_Step(state.t, state)])

    def predict(self, v: float, omega: float, dt: float, q_input) -> EkfState:
        return self.advance(predict(self.state, v, omega, dt, q_input), (v, omega, dt, q_input))

    def advance(self, predicted: EkfState, u: tuple) -> EkfState:
        """Take a prediction made elsewhere (predict_all: all robots at once) with its input."""
        self.steps[-1].u = u
        self.state = predicted
        self.steps.append(_Step(self.state.t, self.state))
        while len(self.steps) > 1 and self.steps[1].t < self.state.t - self.horizon_s - 1e-9:
            self.steps.popleft()
        return self.state

    def fuse(self, z, R, t_capture: float) -> Correction:
        """Fuse a fix of the pose at t_capture; returns the correction made at that time."""
        k = self._index(t_capture)
        step = self.steps[k]
        latest = k == len(self.steps) - 1
        c = correct(self.state if latest else self._posterior_before(step), z, R, self.gate)
        if c.accepted:
            step.fixes.append((np.asarray(z, float), np.asarray(R, float)))
            if latest:  # in time: the ordinary update
                self.state = c.state
            else:
                self._replay(k)
        return c

    def _index(self, t: float) -> int:
        for k in range(len(self.steps) - 1, -1, -1):
            if self.steps[k].t <= t + 1e-9:
                return k
        return 0  # older than the horizon: fused at the oldest step kept

    @staticmethod
    def _posterior_before(step: _Step) -> EkfState:
        s = step.prior
        for z, R in step.fixes:
            s = correct(s, z, R, gate=np.inf).state
        return s

    def _replay(self, k: int) -> None:
        s = self._posterior_before(self.steps[k])
        for j in range(k, len(self.steps) - 1):
            v, omega, dt, q = self.steps[j].u
            s = predict(s, v, omega, dt, q)
            nxt = self.steps[j + 1]
            nxt.prior = s
            s = self._posterior_before(nxt)
        self.state = s


def predict_all(filters: list[DelayedFilter], v, omega, dt: float, q_input) -> None:
    """Predict every robot's filter over dt with its odometry (v[k], omega[k]), at once."""
    for f, s, vk, wk in zip(filters, predict_batch([f.state for f in filters], v, omega, dt, q_input), v, omega):
        f.advance(s, (float(vk), float(wk), dt, q_input))
