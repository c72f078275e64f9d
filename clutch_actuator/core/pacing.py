# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
A device's own sample clock, driven by a timer that comes late: which samples are due now.

A periodic rclpy timer does not call back once per period: a callback that
comes more than a period late skips the periods it missed (rcl re-arms the
timer for the next period in the future). A device stepped once per callback
then falls behind wall time (``plant_sim`` made 844-919 samples a second
under load at a 1 ms period). A real device has its own clock: sample ``k``
is due at ``start + k * period`` whatever the timer does. Each callback asks
:meth:`SampleClock.due` which samples are due and steps each of them:

* a callback within half a period of a due time takes exactly that sample (a
  timer that fires a little early or a little late steps one);
* a late callback gets every sample due since the previous callback
  (catch-up), each with its own due time;
* more than ``max_catch_up`` due at once is an overrun: the samples in
  between are skipped (counted) and the clock is re-anchored at ``now``, so
  a process that stood still for a second does not replay a second of
  samples in a burst.

ROS-free and on made-up time: the caller passes ``now``. The counters
(:attr:`SampleClock.stats`) go to the node's diagnostics.

>>> clock = SampleClock(0.001)
>>> clock.start(0.0)
>>> clock.due(0.001)            # on time: one sample, due at 1 ms
[0.001]
>>> clock.due(0.0014)           # early for the next: nothing
[]
>>> [round(t, 4) for t in clock.due(0.0042)]    # 2.2 ms late: three samples caught up
[0.002, 0.003, 0.004]
>>> clock.stats['caught_up'], clock.stats['late_calls']
(2, 1)
"""

import math

MAX_CATCH_UP = 20
"""Most samples one call catches up (20 ms at 1 kHz); more is an overrun, skipped."""


class SampleClock:
    """
    Sample ``k`` is due at ``anchor + k * period``; :meth:`due` returns those not yet taken.

    :param period: sample period [s], > 0
    :param max_catch_up: most samples one call returns, >= 1 (more: overrun)
    """

    def __init__(self, period, max_catch_up=MAX_CATCH_UP):
        """Create the clock, not started (the first :meth:`due` starts it)."""
        if not (math.isfinite(period) and period > 0.0):
            raise ValueError(f'period {period!r}: expected a positive number of s')
        if isinstance(max_catch_up, bool) or not isinstance(max_catch_up, int) or \
                max_catch_up < 1:
            raise ValueError(f'max_catch_up {max_catch_up!r}: expected an integer >= 1')
        self.period = float(period)
        self.max_catch_up = max_catch_up
        self.anchor = None
        self.next_index = 1
        self.stats = dict.fromkeys(('samples', 'late_calls', 'caught_up', 'early_calls',
                                    'overruns', 'skipped'), 0)

    @property
    def started(self):
        """Return True once :meth:`start` (or the first :meth:`due`) ran."""
        return self.anchor is not None

    @property
    def next_due(self):
        """Return the due time [s] of the next sample (None before the start)."""
        if self.anchor is None:
            return None
        return self.anchor + self.next_index * self.period

    def start(self, now):
        """Anchor the clock at ``now`` [s]: the first sample is due one period later."""
        self.anchor = float(now)
        self.next_index = 1

    def reset(self):
        """Forget the anchor: the next :meth:`due` starts the clock (one sample due then)."""
        self.anchor = None
        self.next_index = 1

    def due(self, now):
        """
        Return the due times [s] of the samples to step at ``now`` [s], oldest first.

        Not started yet: starts so that one sample is due at ``now``.
        """
        if self.anchor is None:
            self.start(now - self.period)
        last = math.floor((now - self.anchor) / self.period + 0.5)
        count = last - self.next_index + 1
        stats = self.stats
        if count <= 0:
            stats['early_calls'] += 1
            return []
        if count > self.max_catch_up:
            # An overrun: take one sample now, skip the others, re-anchor at now.
            stats['overruns'] += 1
            stats['skipped'] += count - 1
            stats['samples'] += 1
            self.anchor = now - self.next_index * self.period
            self.next_index += 1
            return [now]
        first = self.next_index
        self.next_index = last + 1
        stats['samples'] += count
        if count > 1:
            stats['late_calls'] += 1
            stats['caught_up'] += count - 1
        anchor, period = self.anchor, self.period
        return [anchor + k * period for k in range(first, last + 1)]

    def diagnostic_values(self, prefix='clock.'):
        """Return the counters as diagnostics key-value pairs, keys ``prefix + name``."""
        return {prefix + name: value for name, value in self.stats.items()}


__all__ = ['MAX_CATCH_UP', 'SampleClock']
