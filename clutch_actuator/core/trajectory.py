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
