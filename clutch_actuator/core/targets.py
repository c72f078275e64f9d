# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Position targets between the supervisor and the controller (ROS-free).

The supervisor sends a target once per TCU cycle, stamped a cycle ahead
(:class:`TargetCadence`); the controller keeps the newest ones by stamp and
interpolates between the two around each sample (:class:`TargetBook`). The
nodes and the ROS-free closed loop (:mod:`clutch_actuator.core.closed_loop`)
share both, so they agree sample for sample.
"""

import bisect

from clutch_actuator.core.trajectory import evaluate, hermite5, hermite5_coefficients

SAME_TIME = 1e-7        # stamps closer than this [s] are the same sample
TARGETS_KEPT = 16       # position targets kept, the newest by stamp


def _stamp(target):
    return target[0]


class TargetBook:
    """
    The controller's position targets, ascending by stamp: (stamp s, (p, v, a), motor_off).

    >>> book = TargetBook()
    >>> book.add(0.0, (-3.0, 0.0, 0.0), False)
    >>> book.at(0.0)
    (0.0, (-3.0, 0.0, 0.0), False)
    """

    def __init__(self, kept=TARGETS_KEPT):
        """Keep at most ``kept`` targets, the newest by stamp."""
        self.targets = []
        self.kept = kept
        self._pair = None       # (before, after, coefficients) of the last interpolation

    def __bool__(self):
        """Return True once a target came."""
        return bool(self.targets)

    def add(self, stamp, state, motor_off):
        """
        Add a target; one with the stamp of a kept one (a resend) replaces it.

        :param stamp: the time it holds for [s]
        :param state: (position [rad], velocity [rad/s], acceleration [rad/s^2])
        :param motor_off: the supervisor's safe state: the motor gets 0 V
        """
        target = (stamp, state, motor_off)
        book = self.targets
        i = bisect.bisect_left(book, stamp - SAME_TIME, key=_stamp)
        if i < len(book) and book[i][0] <= stamp + SAME_TIME:
            book[i] = target                     # sent again (lockstep resend): replace
        else:
            book.insert(i, target)               # almost always at the end
            if len(book) > self.kept:
                del book[0]

    def ready_for(self, stamp, period):
        """Lockstep: return True once a target at or after this sample has come."""
        return bool(self.targets) and self.targets[-1][0] >= stamp - 0.25 * period

    def at(self, t):
        """
        Return the reference at ``t`` as (t, (p, v, a), motor_off), or None without targets.

        Between the two targets around ``t`` (by stamp) the quintic Hermite
        through both (position, velocity, acceleration) samples; at a target's
        stamp that target; after the newest the newest is held, before the
        oldest the oldest. motor_off holds if either of the two says so.
        """
        book = self.targets
        i = bisect.bisect_right(book, t + SAME_TIME, key=_stamp)   # book[:i] at or before t
        if i == 0:
            return book[0] if book else None
        before = book[i - 1]
        if i == len(book) or t - before[0] <= SAME_TIME:
            return before
        after = book[i]
        if not (t > before[0] and after[0] > t):     # hermite5's own edge cases
            return t, hermite5(before[0], before[1], after[0], after[1], t), \
                before[2] or after[2]
        if self._pair is None or self._pair[0] is not before or self._pair[1] is not after:
            # One interval serves a TCU cycle of samples: its coefficients once.
            self._pair = (before, after, hermite5_coefficients(before[0], before[1],
                                                               after[0], after[1]))
        c = self._pair[2]
        state = evaluate(c, t - before[0]) if c is not None else \
            hermite5(before[0], before[1], after[0], after[1], t)
        return t, state, before[2] or after[2]


class TargetCadence:
    """
    When the supervisor sends a target: the first sample's own, then one cycle ahead.

    By time, not by counting samples, so a sample the supervisor missed cannot
    leave the controller waiting (in lockstep: forever).
    """

    def __init__(self, horizon, dt):
        """
        Start before the first sample.

        :param horizon: how far ahead a target is stamped: the TCU cycle [s]
        :param dt: sample period [s]
        """
        self.horizon = horizon
        self.dt = dt
        self.until = None       # stamp of the newest cycle target sent [s]; None: none yet

    def due(self, stamp):
        """Return the times [s] to send targets for after the sample at ``stamp``."""
        out = []
        if self.until is None:                  # the first sample: its own target too
            out.append(stamp)
        if self.until is None or stamp + self.dt > self.until + 1e-9:
            # The next sample would lie beyond the newest target: the next cycle's.
            out.append(stamp + self.horizon)
            self.until = stamp + self.horizon
        return out
