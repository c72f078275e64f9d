# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Tell a silent input from the checking node's own stall.

A node that checks the age of its last input from a periodic timer cannot
tell, from the age alone, whether the input went silent or whether the node
itself (its process, its executor, the whole machine) stopped for a while: in
both cases the last input looks old. The difference is in the checks
themselves: while the node stalls, its checks come late too. So an input is
called silent only when it is older than ``timeout`` *and* every check during
the last ``timeout`` came on time (a check later than ``stall_after`` after
the previous one is an own stall): the node was demonstrably able to receive
for a whole timeout and nothing came. A machine that keeps stalling the node
cannot hide a dead input for ever: beyond ``timeout + max_grace`` the input
is silent whatever the checks did.

Every verdict is a :class:`Verdict`; the monitor counts own stalls and
remembers the longest for the diagnostics.
"""

from dataclasses import dataclass
import math


CHECKS_PER_TIMEOUT = 4
"""A watchdog checks at least this often per timeout."""
WATCHDOG_TICKS_AHEAD = 2
"""A watchdog acts this many checks before the timeout would be exceeded: one check for
the period itself, one for a check that comes a period late or a reaction (publishing,
delivery) that takes that long, so the reaction arrives within the timeout."""


def watchdog_timing(timeout, min_period, max_period=math.inf):
    """
    Return (check period, lookahead) [s] of a watchdog guarding ``timeout``.

    The period is ``timeout / CHECKS_PER_TIMEOUT`` within ``[min_period, max_period]``;
    the lookahead is ``WATCHDOG_TICKS_AHEAD`` periods, at most half the timeout (a
    watchdog must never act on an input younger than that).

    >>> watchdog_timing(0.01, 0.001)             # the controller: 10 ms stale timeout
    (0.0025, 0.005)
    >>> watchdog_timing(0.1, 0.001, 0.01)        # the supervisor: 100 ms sensor timeout
    (0.01, 0.02)

    :param timeout: the input's timeout [s], > 0
    :param min_period: shortest check period worth running [s]
    :param max_period: longest check period allowed [s]
    :raises ValueError: a non-positive or non-finite timeout or period
    """
    if not (math.isfinite(timeout) and timeout > 0.0 and min_period > 0.0
            and max_period >= min_period):
        raise ValueError(f'timeout {timeout!r}, periods {min_period!r} to {max_period!r}: '
                         'expected positive numbers of s, min <= max')
    period = min(max(timeout / CHECKS_PER_TIMEOUT, min_period), max_period)
    return period, min(WATCHDOG_TICKS_AHEAD * period, 0.5 * timeout)


@dataclass(frozen=True)
class Verdict:
    """One check: ``silent`` (age beyond the timeout, judged by a timely check) or not."""

    silent: bool
    age: float              # time since the last input [s] (inf: none yet)
    own_stall: float        # how late this check came [s] (0 when timely)
    deferred: bool          # old, but the node itself stalled within the timeout: no verdict


class SilenceMonitor:
    """
    Age of an input, judged only over a window in which the node ran on time.

    >>> m = SilenceMonitor(timeout=0.05, stall_after=0.02)
    >>> m.feed(0.0); m.check(0.01).silent
    False
    >>> m.check(0.2).deferred       # the check itself came 190 ms late
    True
    >>> m.check(0.21).deferred      # timely, but the node stalled 10 ms ago
    True
    >>> m.check(0.26).silent        # on time for 50 ms, and nothing since 0.0
    True
    """

    def __init__(self, timeout, stall_after, max_grace=None):
        """
        Create the monitor.

        :param timeout: an input older than this is silent [s]
        :param stall_after: a check later than this after the previous one is an own
            stall [s]; about twice or three times the check period
        :param max_grace: longest extra wait for a timely window [s] (None: 4 x timeout)
        """
        if not (timeout > 0.0 and stall_after > 0.0):
            raise ValueError(f'timeout {timeout!r} and stall_after {stall_after!r}: '
                             'expected positive numbers of s')
        self.timeout = float(timeout)
        self.stall_after = float(stall_after)
        self.max_grace = 4.0 * self.timeout if max_grace is None else float(max_grace)
        self.last_input = None
        self.last_check = None
        self.last_stall = None      # time of the last late check
        self.own_stalls = 0
        self.longest_stall = 0.0

    def feed(self, now):
        """
        Note an input that arrived at ``now`` [s] (the checking node's clock).

        :param now: arrival time [s]
        """
        if math.isfinite(now):
            self.last_input = now

    def restart(self, now):
        """Start over as if an input had just arrived (after activation or a reset)."""
        self.last_input = now
        self.last_check = now
        self.last_stall = None

    def check(self, now, lookahead=0.0):
        """
        Judge the input at ``now`` [s]; return a :class:`Verdict`.

        :param now: time of this check [s] (the checking node's clock)
        :param lookahead: time to the next check [s]: the input is judged silent already
            when it will be older than the timeout by then, so the verdict comes within
            the timeout, not up to a check period after it; the timely window the
            verdict needs shrinks by the same amount
        """
        late = 0.0
        if self.last_check is not None and now - self.last_check > self.stall_after:
            late = now - self.last_check
            self.own_stalls += 1
            self.longest_stall = max(self.longest_stall, late)
            self.last_stall = now
        self.last_check = now
        lookahead = min(max(lookahead, 0.0), self.timeout) if math.isfinite(lookahead) else 0.0
        age = now - self.last_input if self.last_input is not None else math.inf
        if age + lookahead <= self.timeout:
            return Verdict(False, age, late, False)
        window = self.timeout - lookahead
        on_time = self.last_stall is None or now - self.last_stall >= window
        if on_time or age > self.timeout + self.max_grace:
            return Verdict(True, age, late, False)
        return Verdict(False, age, late, True)


__all__ = ['CHECKS_PER_TIMEOUT', 'SilenceMonitor', 'Verdict', 'WATCHDOG_TICKS_AHEAD',
           'watchdog_timing']
