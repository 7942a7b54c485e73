"""Overhead camera and wheel odometry models (pure; randomness from a passed Generator)."""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from fleet.control.geometry import wrap_angle

OUTLIER_OFFSET_M = 0.5


@dataclass
class Camera:
    """Pose fixes of one robot at rate_hz: white Gaussian noise, dropouts, outliers, latency,
    and what real overhead trackers add (all off by default here; the config turns them on): a
    constant per-robot bias, a time-correlated first-order Gauss-Markov error, and lost tracks
    lasting a second or more. The EKF models only the white part, as a real one would."""

    rate_hz: float
    sigma_xy: float
    sigma_theta: float  # [rad]
    dropout: float = 0.0
    outlier: float = 0.0
    latency_s: float = 0.0
    bias: tuple[float, float, float] = (0.0, 0.0, 0.0)  # [m, m, rad], constant for this robot
    corr_xy: float = 0.0  # Gauss-Markov stationary sigma [m]
    corr_theta: float = 0.0  # [rad]
    corr_s: float = 1.0  # its correlation time [s]
    lost_rate_hz: float = 0.0
    lost_s: float = 1.0  # mean length of a lost track (>= 1 s)
    next_t: float = 0.0
    queue: deque = field(default_factory=deque)
    _corr: np.ndarray = field(default_factory=lambda: np.zeros(3))
    _lost_until: float = -math.inf

    def measurement_cov(self) -> np.ndarray:
        """R of a fix, with floors so a noise-free camera still gives an invertible S."""
        return np.diag([max(self.sigma_xy, 1e-4) ** 2] * 2 + [max(self.sigma_theta, 1e-4) ** 2])

    def sample(self, t: float, truth, rng: np.random.Generator) -> None:
        """Take the fixes due by time t [s] of the true pose (x, y, theta); queue them with latency."""
        while self.next_t <= t + 1e-12:
            stamp = self.next_t
            self.next_t += 1.0 / self.rate_hz
            lost = rng.random() < self.dropout
            noise = rng.normal(size=3) * [self.sigma_xy, self.sigma_xy, self.sigma_theta]
            gross = rng.random() < self.outlier
            lost = self._correlated(stamp, rng) or lost
            if lost:
                continue
            z = np.asarray(truth, float) + noise + self.bias + self._corr
            if gross:
                ang = rng.uniform(0, 2 * math.pi)
                z[:2] += OUTLIER_OFFSET_M * np.array([math.cos(ang), math.sin(ang)])
            z[2] = wrap_angle(z[2])
            # the fix shows the pose at t (the frame's exposure); it is delivered latency_s later
            self.queue.append((t + self.latency_s, t, z))

    def _correlated(self, stamp: float, rng: np.random.Generator) -> bool:
        """Advance the Gauss-Markov error and the lost-track state by one frame; True while the
        track is lost. Draws nothing when both are off (white-noise sequences stay as they were)."""
        dt = 1.0 / self.rate_hz
        if self.corr_xy or self.corr_theta:
            a = math.exp(-dt / self.corr_s)
            sig = np.array([self.corr_xy, self.corr_xy, self.corr_theta])
            self._corr = a * self._corr + math.sqrt(1 - a * a) * sig * rng.normal(size=3)
        if not self.lost_rate_hz:
            return False
        if stamp < self._lost_until:
            return True
        if rng.random() < self.lost_rate_hz * dt:
            self._lost_until = stamp + 1.0 + rng.exponential(max(self.lost_s - 1.0, 1e-9))
            return True
        return False

    def arrived(self, t: float) -> list[tuple[float, np.ndarray]]:
        """(capture time, fix) of the fixes whose delivery time has come by t."""
        out = []
        while self.queue and self.queue[0][0] <= t + 1e-12:
            _deliver, captured, z = self.queue.popleft()
            out.append((captured, z))
        return out


@dataclass(frozen=True)
class Odometry:
    """Differential-drive wheel encoders: true wheel speeds plus Gaussian noise."""

    wheel_base: float
    sigma_wheel: float  # [m/s] per wheel

    def measure(self, v: float, omega: float, rng: np.random.Generator,
                slip: tuple[float, float] = (1.0, 1.0)) -> tuple[float, float]:
        """Noisy (v, omega) from the wheel speeds v -+ omega b / 2, each read as slip[k] times
        what the wheel really did (a slipping wheel's encoder lies)."""
        half = omega * self.wheel_base / 2
        left = slip[0] * (v - half) + self.sigma_wheel * rng.normal()
        right = slip[1] * (v + half) + self.sigma_wheel * rng.normal()
        return (left + right) / 2, (right - left) / self.wheel_base

    def input_cov(self) -> np.ndarray:
        """Covariance of (v, omega) implied by independent wheel noise."""
        s2 = max(self.sigma_wheel, 1e-4) ** 2
        return np.diag([s2 / 2, 2 * s2 / self.wheel_base**2])


@dataclass
class Slip:
    """Wheel slip events of one robot: at rate_hz, for length_s, one wheel's encoder reads
    (1 + u) times its true speed, u uniform in +-fraction."""

    rate_hz: float = 0.0
    length_s: float = 0.5
    fraction: float = 0.0
    until: float = -math.inf
    factors: tuple[float, float] = (1.0, 1.0)

    def step(self, t: float, h: float, rng: np.random.Generator) -> tuple[float, float]:
        if not self.rate_hz:
            return (1.0, 1.0)
        if t >= self.until and rng.random() < self.rate_hz * h:
            self.until = t + self.length_s
            u = 1.0 + rng.uniform(-self.fraction, self.fraction)
            self.factors = (u, 1.0) if rng.random() < 0.5 else (1.0, u)
        return self.factors if t < self.until else (1.0, 1.0)
