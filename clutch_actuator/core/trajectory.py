# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Smooth point-to-point trajectories for the motor position target.

A quintic (minimum-jerk) segment moves from rest to rest with continuous
position, velocity and acceleration, which the sliding-mode law (32) needs
since it uses the desired acceleration.
"""

from dataclasses import dataclass


@dataclass(frozen=True)
class Quintic:
    """
    Rest-to-rest quintic from ``start`` to ``end`` over ``duration`` seconds from ``t0``.

    theta(s) = start + (end - start)(10 s^3 - 15 s^4 + 6 s^5), s = (t - t0)/duration.
    """

    t0: float
    duration: float
    start: float
    end: float

    def __post_init__(self):
        if not self.duration > 0.0:
            raise ValueError(f'trajectory duration must be positive, got {self.duration!r} s')

    @property
    def t_end(self):
        """Time at which the segment reaches ``end`` [s]."""
        return self.t0 + self.duration

    def sample(self, t):
        """
        Return (position, velocity, acceleration) at time ``t``.

        :param t: time [s]; before t0 the start is held, after t_end the end
        """
        if t <= self.t0:
            return self.start, 0.0, 0.0
        if t >= self.t_end:
            return self.end, 0.0, 0.0
        s = (t - self.t0) / self.duration
        d = self.end - self.start
        s2 = s * s
        pos = self.start + d * s2 * s * (10.0 - 15.0 * s + 6.0 * s2)
        vel = d * s2 * (30.0 - 60.0 * s + 30.0 * s2) / self.duration
        acc = d * s * (60.0 - 180.0 * s + 120.0 * s2) / self.duration ** 2
        return pos, vel, acc


@dataclass(frozen=True)
class QuinticFrom:
    """
    Quintic from a moving state (p0, v0, a0) at t0 to rest at ``end`` after ``duration``.

    Used to re-plan mid-motion (kiss point found, HOLD, release) without a jump in
    position, velocity or acceleration.
    """

    t0: float
    duration: float
    p0: float
    v0: float
    a0: float
    end: float

    def __post_init__(self):
        if not self.duration > 0.0:
            raise ValueError(f'trajectory duration must be positive, got {self.duration!r} s')

    @property
    def t_end(self):
        """Time at which the segment reaches ``end`` [s]."""
        return self.t0 + self.duration

    def _coefficients(self):
        T, d = self.duration, self.end - self.p0
        c3 = (20 * d - (12 * self.v0) * T - (3 * self.a0) * T * T) / (2 * T ** 3)
        c4 = (-30 * d + (16 * self.v0) * T + (3 * self.a0) * T * T) / (2 * T ** 4)
        c5 = (12 * d - (6 * self.v0) * T - self.a0 * T * T) / (2 * T ** 5)
        return self.p0, self.v0, self.a0 / 2.0, c3, c4, c5

    def sample(self, t):
        """Return (position, velocity, acceleration) at time ``t``."""
        if t <= self.t0:
            return self.p0, self.v0, self.a0
        if t >= self.t_end:
            return self.end, 0.0, 0.0
        c0, c1, c2, c3, c4, c5 = self._coefficients()
        x = t - self.t0
        pos = c0 + x * (c1 + x * (c2 + x * (c3 + x * (c4 + x * c5))))
        vel = c1 + x * (2 * c2 + x * (3 * c3 + x * (4 * c4 + x * 5 * c5)))
        acc = 2 * c2 + x * (6 * c3 + x * (12 * c4 + x * 20 * c5))
        return pos, vel, acc
