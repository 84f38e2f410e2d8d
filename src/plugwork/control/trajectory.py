"""Cartesian references as functions of time: position, velocity, acceleration (base frame)."""

from __future__ import annotations

from dataclasses import dataclass

import math

import numpy as np


@dataclass(frozen=True)
class Sample:
    """A reference at one instant: position, velocity, acceleration."""

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray


class MinJerk:
    """Straight line from a to b with a minimum-jerk profile (zero velocity and acceleration at both ends)."""

    def __init__(self, a: np.ndarray, b: np.ndarray, duration: float, start: float = 0.0) -> None:
        self.a, self.b = np.asarray(a, float), np.asarray(b, float)
        self.duration, self.start = float(duration), float(start)

    @classmethod
    def within(cls, a, b, speed: float, accel: float, start: float = 0.0) -> "MinJerk":
        """The shortest min-jerk move whose peak speed and acceleration stay within the given limits."""
        d = float(np.linalg.norm(np.asarray(b, float) - np.asarray(a, float)))
        # peaks of the min-jerk profile: v = 1.875 d/T, a = 5.774 d/T²
        duration = max(1.875 * d / speed, np.sqrt(5.774 * d / accel), 1e-3)
        return cls(a, b, duration, start)

    def __call__(self, t: float) -> Sample:
        T = self.duration
        s = min(max((t - self.start) / T, 0.0), 1.0)
        d = self.b - self.a
        pos = 10 * s**3 - 15 * s**4 + 6 * s**5
        vel = (30 * s**2 - 60 * s**3 + 30 * s**4) / T
        acc = (60 * s - 180 * s**2 + 120 * s**3) / T**2
        return Sample(self.a + pos * d, vel * d, acc * d)


class Circle:
    """A circle through the start point, in the plane spanned by two unit axes."""

    def __init__(self, start: np.ndarray, radius: float, period: float, u=(0, 1, 0), w=(0, 0, 1)) -> None:
        self.start = np.asarray(start, float)
        self.radius, self.omega = float(radius), 2 * np.pi / float(period)
        self.u, self.w = np.asarray(u, float), np.asarray(w, float)
        self.centre = self.start - self.radius * self.u

    def __call__(self, t: float) -> Sample:
        r, om = self.radius, self.omega
        c, s = math.cos(om * t), math.sin(om * t)
        radial = c * self.u + s * self.w
        return Sample(self.centre + r * radial, (r * om) * (c * self.w - s * self.u), (-r * om * om) * radial)
