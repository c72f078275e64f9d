# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Smooth point-to-point trajectories for the motor position target.

A quintic segment goes from a state (position, velocity, acceleration) to rest
at its end, with continuous position, velocity and acceleration, which the
sliding-mode law (32) needs since it uses the desired acceleration. From rest
it is the minimum-jerk profile 10 s^3 - 15 s^4 + 6 s^5; from a moving state it
re-plans mid-motion (kiss point found, HOLD, release) without a jump.

:func:`hermite5` is the same polynomial between two given states: the
controller uses it to fill in the 1 kHz reference between the supervisor's
10 ms target samples (fine interpolation, as a motion controller does between
the coarse cycles of its set-point generator). It reproduces a quintic exactly
and keeps position, velocity and acceleration continuous across samples.

Intervals are limited to [:data:`MIN_DURATION`, :data:`MAX_DURATION`] (1 ns, the
stamp resolution, to about 30 years), where h^5 can neither underflow to 0 nor
overflow. :class:`Quintic` refuses anything else on construction;
:func:`hermite5`, which interpolates between received samples, holds the
nearer sample over such an interval and is total.
"""

from dataclasses import dataclass
import functools
import math

import numpy as np

MIN_DURATION = 1e-9     # [s]
MAX_DURATION = 1e9      # [s]


def quintic_coefficients(h, p0, v0, a0, p1, v1, a1):
    """
    Return c0..c5 of the quintic from (p0, v0, a0) at x = 0 to (p1, v1, a1) at x = h.

    With u_k = c_k h^k and the end residuals A (position), B (velocity), C
    (acceleration) left by the start state's Taylor terms, the three end
    conditions give u3 = 10A - 4Bh + Ch^2/2, u4 = -15A + 7Bh - Ch^2,
    u5 = 6A - 3Bh + Ch^2/2.

    :param h: length of the interval [s], within [MIN_DURATION, MAX_DURATION]
    :raises ValueError: ``h`` outside that range (or NaN)
    """
    if not MIN_DURATION <= h <= MAX_DURATION:
        raise ValueError(f'quintic interval {h!r} s: expected a length within '
                         f'[{MIN_DURATION:g}, {MAX_DURATION:g}] s')
    A = p1 - p0 - v0 * h - 0.5 * a0 * h * h
    Bh = (v1 - v0 - a0 * h) * h
    Ch2 = (a1 - a0) * h * h
    return (p0, v0, 0.5 * a0, (10 * A - 4 * Bh + 0.5 * Ch2) / h ** 3,
            (-15 * A + 7 * Bh - Ch2) / h ** 4, (6 * A - 3 * Bh + 0.5 * Ch2) / h ** 5)


def _evaluate(c, x):
    c0, c1, c2, c3, c4, c5 = c
    pos = c0 + x * (c1 + x * (c2 + x * (c3 + x * (c4 + x * c5))))
    vel = c1 + x * (2 * c2 + x * (3 * c3 + x * (4 * c4 + x * 5 * c5)))
    acc = 2 * c2 + x * (6 * c3 + x * (12 * c4 + x * 20 * c5))
    return pos, vel, acc


def hermite5(t0, state0, t1, state1, t):
    """
    Return (position, velocity, acceleration) at ``t`` between two trajectory samples.

    Outside [t0, t1] the nearer sample is held, and so it is inside an interval
    shorter than :data:`MIN_DURATION` or longer than :data:`MAX_DURATION`; a NaN
    time gives ``state0``. Never raises.

    :param t0: time of the first sample [s]
    :param state0: (position, velocity, acceleration) at ``t0``
    :param t1: time of the second sample [s], after ``t0``
    :param state1: (position, velocity, acceleration) at ``t1``
    :param t: time [s]
    """
    if not t > t0 or not t1 > t0:
        return tuple(state0)
    if t >= t1:
        return tuple(state1)
    c = hermite5_coefficients(t0, state0, t1, state1)
    if c is None:
        return tuple(state0) if t - t0 < t1 - t else tuple(state1)
    return _evaluate(c, t - t0)


def hermite5_coefficients(t0, state0, t1, state1):
    """
    Return the coefficients :func:`hermite5` evaluates between two samples, or None.

    None when the interval lies outside [:data:`MIN_DURATION`, :data:`MAX_DURATION`]
    (hermite5 then holds the nearer sample). For a caller that evaluates one interval
    at many times (the controller's target book): ``evaluate(c, t - t0)``.
    """
    h = t1 - t0
    if not MIN_DURATION <= h <= MAX_DURATION:
        return None
    return quintic_coefficients(h, *state0, *state1)


def evaluate(c, x):
    """Return (position, velocity, acceleration) of coefficients ``c`` at ``x`` after the start."""
    return _evaluate(c, x)


@dataclass(frozen=True)
class Quintic:
    """
    Quintic from (``start``, ``v0``, ``a0``) at ``t0`` to rest at ``end`` after ``duration``.

    Before ``t0`` the start state is held (with its velocity and acceleration),
    after the end the end position. Every field must be finite and the
    duration within [:data:`MIN_DURATION`, :data:`MAX_DURATION`].
    """

    t0: float
    duration: float
    start: float
    end: float
    v0: float = 0.0
    a0: float = 0.0

    def __post_init__(self):
        if not MIN_DURATION <= self.duration <= MAX_DURATION:
            raise ValueError(f'trajectory duration {self.duration!r} s: expected a length '
                             f'within [{MIN_DURATION:g}, {MAX_DURATION:g}] s')
        for name in ('t0', 'start', 'end', 'v0', 'a0'):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f'trajectory {name} {getattr(self, name)!r}: expected a '
                                 f'finite number')

    @property
    def t_end(self):
        """Time at which the segment reaches ``end`` [s]."""
        return self.t0 + self.duration

    def sample(self, t):
        """
        Return (position, velocity, acceleration) at time ``t``.

        :param t: time [s]; NaN gives the start state
        """
        if not t > self.t0:
            return self.start, self.v0, self.a0
        if t >= self.t_end:
            return self.end, 0.0, 0.0
        return _evaluate(self._coefficients, t - self.t0)

    @functools.cached_property
    def _coefficients(self):
        # Computed once per segment: sample() runs at every sample of the supervisor.
        return quintic_coefficients(self.duration, self.start, self.v0, self.a0, self.end,
                                    0.0, 0.0)

    def extent(self):
        """
        Return (lowest, highest) position the segment passes through [rad].

        The extremes are at the ends or where the velocity is zero: the real roots in
        [0, 1] of the derivative in normalized time s = (t - t0) / duration.
        """
        h = self.duration
        c = quintic_coefficients(h, self.start, self.v0, self.a0, self.end, 0.0, 0.0)
        u = [ck * h ** k for k, ck in enumerate(c)]           # p(s) = sum u_k s^k
        points = [0.0, 1.0]
        derivative = [k * u[k] for k in range(5, 0, -1)]        # descending powers of s
        if any(derivative):
            for root in np.roots(derivative):
                if abs(root.imag) < 1e-9 and 0.0 < root.real < 1.0:
                    points.append(float(root.real))
        values = [sum(uk * s ** k for k, uk in enumerate(u)) for s in points]
        return min(values), max(values)


@dataclass(frozen=True)
class Sequence:
    """
    Segments one after the other, each starting where (and when) the previous one ends.

    Used to re-plan from a state moving away from the goal: a smooth stop first,
    then the move from rest, so that no single quintic with a large initial
    velocity over a long duration swings far beyond its start (a quintic from
    -5 rad/s over 5 s overshoots by several rad).
    """

    segments: tuple

    def __post_init__(self):
        if not self.segments:
            raise ValueError('trajectory sequence: expected at least one segment')
        for before, after in zip(self.segments, self.segments[1:]):
            if abs(after.t0 - before.t_end) > 1e-9 or abs(after.start - before.end) > 1e-9:
                raise ValueError(f'trajectory sequence: a segment starts at {after.t0!r} s, '
                                 f'{after.start!r} rad, where the previous one ends at '
                                 f'{before.t_end!r} s, {before.end!r} rad')

    @property
    def t0(self):
        """Start time of the first segment [s]."""
        return self.segments[0].t0

    @property
    def t_end(self):
        """Time at which the last segment reaches its end [s]."""
        return self.segments[-1].t_end

    @property
    def end(self):
        """Return the final position [rad]."""
        return self.segments[-1].end

    def sample(self, t):
        """
        Return (position, velocity, acceleration) at time ``t``.

        :param t: time [s]; NaN gives the start state
        """
        for segment in self.segments[:-1]:
            if not t >= segment.t_end:
                return segment.sample(t)
        return self.segments[-1].sample(t)

    def extent(self):
        """Return (lowest, highest) position the sequence passes through [rad]."""
        lows, highs = zip(*(segment.extent() for segment in self.segments))
        return min(lows), max(highs)
