# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Tell a silent input from the checking node's own stall.

A node that checks the age of its last input from a periodic timer cannot
tell, from the age alone, whether the input went silent or whether the node
itself (its process, its executor, the whole machine) stopped for a while: in
both cases the last input looks old. The difference is in the checks
themselves: after a stall of the node, the check comes late too, and the
inputs that arrived meanwhile are still queued behind it. So a check that
comes more than ``stall_after`` after the previous one defers its verdict to
the next check, by which time the queue has been read; only a timely check
may call an input silent. At most ``max_deferrals`` checks in a row defer,
so a node that stalls all the time still detects a silent input.

Every verdict is a :class:`Verdict`; the monitor counts own stalls and
remembers the longest for the diagnostics.
"""

from dataclasses import dataclass
import math


@dataclass(frozen=True)
class Verdict:
    """One check: ``silent`` (age beyond the timeout, judged by a timely check) or not."""

    silent: bool
    age: float              # time since the last input [s] (inf: none yet)
    own_stall: float        # how late this check came [s] (0 when timely)
    deferred: bool          # the check came late, so no verdict on silence was given


class SilenceMonitor:
    """
    Age of an input, judged only by timely checks.

    >>> m = SilenceMonitor(timeout=0.05, stall_after=0.02)
    >>> m.feed(0.0); m.check(0.01).silent
    False
    >>> m.check(0.2).deferred       # the check itself came 190 ms late
    True
    >>> m.check(0.21).silent        # timely, and still nothing since 0.0
    True
    """

    def __init__(self, timeout, stall_after, max_deferrals=3):
        """
        Create the monitor.

        :param timeout: an input older than this is silent [s]
        :param stall_after: a check later than this after the previous one is an own
            stall [s]; about twice the check period
        :param max_deferrals: consecutive late checks that may defer the verdict
        """
        if not (timeout > 0.0 and stall_after > 0.0):
            raise ValueError(f'timeout {timeout!r} and stall_after {stall_after!r}: '
                             'expected positive numbers of s')
        self.timeout = float(timeout)
        self.stall_after = float(stall_after)
        self.max_deferrals = int(max_deferrals)
        self.last_input = None
        self.last_check = None
        self.deferrals = 0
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
        self.deferrals = 0

    def check(self, now):
        """
        Judge the input at ``now`` [s]; return a :class:`Verdict`.

        :param now: time of this check [s] (the checking node's clock)
        """
        late = 0.0
        if self.last_check is not None and now - self.last_check > self.stall_after:
            late = now - self.last_check
        self.last_check = now
        age = now - self.last_input if self.last_input is not None else math.inf
        if late > 0.0:
            self.own_stalls += 1
            self.longest_stall = max(self.longest_stall, late)
            if self.deferrals < self.max_deferrals:
                self.deferrals += 1
                return Verdict(False, age, late, True)
        else:
            self.deferrals = 0
        return Verdict(age > self.timeout, age, late, False)


__all__ = ['SilenceMonitor', 'Verdict']
