"""Overhead camera and wheel odometry models (pure; randomness from a passed Generator)."""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from fleet.control.geometry import wrap_angle

OUTLIER_OFFSET_M = 0.5


class Cameras:
    """Pose fixes of every robot at rate_hz (one overhead camera, one frame for all): white
    Gaussian noise, dropouts, outliers, latency, and what real overhead trackers add (all off by
    default here; the config turns them on): a constant per-robot bias, a time-correlated
    first-order Gauss-Markov error, and lost tracks lasting a second or more. The EKF models
    only the white part, as a real one would. Each frame draws the same arrays in the same
    order, whatever happened, so a seed gives one sequence."""

    def __init__(self, n: int, rate_hz: float, sigma_xy: float, sigma_theta: float, dropout: float = 0.0,
                 outlier: float = 0.0, latency_s: float = 0.0, bias=None, corr_xy: float = 0.0,
                 corr_theta: float = 0.0, corr_s: float = 1.0, lost_rate_hz: float = 0.0, lost_s: float = 1.0):
        self.n = n
        self.rate_hz = rate_hz
        self.sigma = np.array([sigma_xy, sigma_xy, sigma_theta])  # white noise [m, m, rad]
        self.dropout, self.outlier, self.latency_s = dropout, outlier, latency_s
        self.bias = np.zeros((n, 3)) if bias is None else np.array(bias, float).reshape(n, 3)  # [m, m, rad]
        self.corr_sigma = np.array([corr_xy, corr_xy, corr_theta])  # Gauss-Markov stationary sigma [m, m, rad]
        self.corr_s = corr_s  # its correlation time [s]
        self.lost_rate_hz = lost_rate_hz
        self.lost_s = lost_s  # mean length of a lost track (>= 1 s)
        self.next_t = 0.0
        self.queue: deque = deque()
        self._corr = np.zeros((n, 3))
        self._lost_until = np.full(n, -math.inf)

    def measurement_cov(self) -> np.ndarray:
        """R of a fix, with floors so a noise-free camera still gives an invertible S."""
        return np.diag(np.maximum(self.sigma, 1e-4) ** 2)

    def sample(self, t: float, truth, rng: np.random.Generator) -> None:
        """Take the frames due by time t [s] of the true poses (n, 3); queue their fixes with latency."""
        truth = np.asarray(truth, float)
        while self.next_t <= t + 1e-12:
            stamp = self.next_t
            self.next_t += 1.0 / self.rate_hz
            lost = rng.random(self.n) < self.dropout
            z = truth + rng.normal(size=(self.n, 3)) * self.sigma
            if self.outlier:
                gross = rng.random(self.n) < self.outlier
                ang = rng.uniform(0, 2 * math.pi, self.n)
                z[gross, :2] += OUTLIER_OFFSET_M * np.stack([np.cos(ang[gross]), np.sin(ang[gross])], axis=1)
            lost |= self._correlated(stamp, rng)
            z += self.bias + self._corr
            z[:, 2] = wrap_angle(z[:, 2])
            seen = np.flatnonzero(~lost)
            if len(seen):  # the fix shows the pose at t (the frame's exposure), delivered latency_s later
                self.queue.append((t + self.latency_s, t, seen, z[seen]))

    def _correlated(self, stamp: float, rng: np.random.Generator) -> np.ndarray:
        """Advance the Gauss-Markov errors and the lost-track states by one frame; True where
        the track is lost. Draws nothing when both are off."""
        dt = 1.0 / self.rate_hz
        if self.corr_sigma.any():
            a = math.exp(-dt / self.corr_s)
            self._corr = a * self._corr + math.sqrt(1 - a * a) * self.corr_sigma * rng.normal(size=(self.n, 3))
        if not self.lost_rate_hz:
            return np.zeros(self.n, bool)
        lost = stamp < self._lost_until
        start = ~lost & (rng.random(self.n) < self.lost_rate_hz * dt)
        length = 1.0 + rng.exponential(max(self.lost_s - 1.0, 1e-9), self.n)
        self._lost_until[start] = stamp + length[start]
        return lost | start

    def arrived(self, t: float) -> list[tuple[float, np.ndarray, np.ndarray]]:
        """(capture time, robots (m,), fixes (m, 3)) of the frames whose delivery time has come by t."""
        out = []
        while self.queue and self.queue[0][0] <= t + 1e-12:
            _deliver, captured, robots, z = self.queue.popleft()
            out.append((captured, robots, z))
        return out


@dataclass(frozen=True)
class Odometry:
    """Differential-drive wheel encoders: true wheel speeds plus Gaussian noise."""

    wheel_base: float
    sigma_wheel: float  # [m/s] per wheel

    def measure(self, v, omega, rng: np.random.Generator, slip=None) -> tuple[np.ndarray, np.ndarray]:
        """Noisy (v, omega) of every robot (arrays (n,)) from the wheel speeds v -+ omega b / 2,
        each read as slip[k, wheel] times what the wheel really did (a slipping wheel's encoder
        lies)."""
        v, omega = np.asarray(v, float), np.asarray(omega, float)
        half = omega * self.wheel_base / 2
        noise = self.sigma_wheel * rng.normal(size=(*v.shape, 2))
        left, right = v - half, v + half
        if slip is not None:
            left, right = slip[..., 0] * left, slip[..., 1] * right
        left, right = left + noise[..., 0], right + noise[..., 1]
        return (left + right) / 2, (right - left) / self.wheel_base

    def input_cov(self) -> np.ndarray:
        """Covariance of (v, omega) implied by independent wheel noise."""
        s2 = max(self.sigma_wheel, 1e-4) ** 2
        return np.diag([s2 / 2, 2 * s2 / self.wheel_base**2])


class Slips:
    """Wheel slip events of every robot: at rate_hz, for length_s, one wheel's encoder reads
    (1 + u) times its true speed, u uniform in +-fraction."""

    def __init__(self, n: int, rate_hz: float = 0.0, length_s: float = 0.5, fraction: float = 0.0):
        self.n, self.rate_hz, self.length_s, self.fraction = n, rate_hz, length_s, fraction
        self.until = np.full(n, -math.inf)
        self.factors = np.ones((n, 2))

    def step(self, t: float, h: float, rng: np.random.Generator) -> np.ndarray | None:
        """The encoders' factors (n, 2) over the step from t; None when no wheel slips (a
        factor of one everywhere: Odometry.measure then skips the products, which are exact)."""
        if not self.rate_hz:
            return None
        start = (t >= self.until) & (rng.random(self.n) < self.rate_hz * h)
        u = 1.0 + rng.uniform(-self.fraction, self.fraction, self.n)
        left = rng.random(self.n) < 0.5
        if np.count_nonzero(start):
            self.until[start] = t + self.length_s
            self.factors[start] = 1.0
            self.factors[start, np.where(left[start], 0, 1)] = u[start]
        slipping = t < self.until
        return np.where(slipping[:, None], self.factors, 1.0) if np.count_nonzero(slipping) else None
