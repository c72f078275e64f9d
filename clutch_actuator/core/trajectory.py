# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Smooth point-to-point trajectories for the motor position target.

A quintic segment goes from a state (position, velocity, acceleration) to rest
at its end, with continuous position, velocity and acceleration, which the
sliding-mode law (32) needs since it uses the desired acceleration. From rest
it is the minimum-jerk profile 10 s^3 - 15 s^4 + 6 s^5; from a moving state it
re-plans mid-motion (kiss point found, HOLD, release) without a jump.
"""

from dataclasses import dataclass


@dataclass(frozen=True)
class Quintic:
    """
    Quintic from (``start``, ``v0``, ``a0``) at ``t0`` to rest at ``end`` after ``duration``.

    Before ``t0`` the start state is held (with its velocity and acceleration),
    after the end the end position.
    """

    t0: float
    duration: float
    start: float
    end: float
    v0: float = 0.0
    a0: float = 0.0

    def __post_init__(self):
        if not self.duration > 0.0:
            raise ValueError(f'trajectory duration must be positive, got {self.duration!r} s')

    @property
    def t_end(self):
        """Time at which the segment reaches ``end`` [s]."""
        return self.t0 + self.duration

    def _coefficients(self):
        T, d, v0, a0 = self.duration, self.end - self.start, self.v0, self.a0
        c3 = (20 * d - 12 * v0 * T - 3 * a0 * T * T) / (2 * T ** 3)
        c4 = (-30 * d + 16 * v0 * T + 3 * a0 * T * T) / (2 * T ** 4)
        c5 = (12 * d - 6 * v0 * T - a0 * T * T) / (2 * T ** 5)
        return self.start, v0, a0 / 2.0, c3, c4, c5

    def sample(self, t):
        """
        Return (position, velocity, acceleration) at time ``t``.

        :param t: time [s]
        """
        if t <= self.t0:
            return self.start, self.v0, self.a0
        if t >= self.t_end:
            return self.end, 0.0, 0.0
        c0, c1, c2, c3, c4, c5 = self._coefficients()
        x = t - self.t0
        pos = c0 + x * (c1 + x * (c2 + x * (c3 + x * (c4 + x * c5))))
        vel = c1 + x * (2 * c2 + x * (3 * c3 + x * (4 * c4 + x * 5 * c5)))
        acc = 2 * c2 + x * (6 * c3 + x * (12 * c4 + x * 20 * c5))
        return pos, vel, acc
