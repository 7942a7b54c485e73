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
    """Pose fixes of one robot at rate_hz with Gaussian noise, dropouts, outliers, latency."""

    rate_hz: float
    sigma_xy: float
    sigma_theta: float  # [rad]
    dropout: float = 0.0
    outlier: float = 0.0
    latency_s: float = 0.0
    next_t: float = 0.0
    queue: deque = field(default_factory=deque)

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
            if lost:
                continue
            z = np.asarray(truth, float) + noise
            if gross:
                ang = rng.uniform(0, 2 * math.pi)
                z[:2] += OUTLIER_OFFSET_M * np.array([math.cos(ang), math.sin(ang)])
            z[2] = wrap_angle(z[2])
            # the fix shows the pose at t (the frame's exposure); it is delivered latency_s later
            self.queue.append((t + self.latency_s, t, z))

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

    def measure(self, v: float, omega: float, rng: np.random.Generator) -> tuple[float, float]:
        """Noisy (v, omega) from the wheel speeds v -+ omega b / 2."""
        half = omega * self.wheel_base / 2
        left = v - half + self.sigma_wheel * rng.normal()
        right = v + half + self.sigma_wheel * rng.normal()
        return (left + right) / 2, (right - left) / self.wheel_base

    def input_cov(self) -> np.ndarray:
        """Covariance of (v, omega) implied by independent wheel noise."""
        s2 = max(self.sigma_wheel, 1e-4) ** 2
        return np.diag([s2 / 2, 2 * s2 / self.wheel_base**2])
