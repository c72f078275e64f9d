# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Safety limits of an open-loop identification run (no ROS).

An identification program drives the motor open loop: no controller watches
the position, so these limits are what stands between a wrong program, a
wrong encoder offset, a jam or a runaway and the hardware. The driver asks
:class:`SafetyMonitor` about every ``joint_states`` sample
(:meth:`SafetyMonitor.check`) and, in real time, about the time since the
last one (:meth:`SafetyMonitor.check_silence`, from a steady-clock timer).
The first limit crossed latches a :class:`Stop`; from that sample on the
driver answers 0 V and ends the run with the stop's reason.

The limits (:class:`SafetyLimits`):

* **position window** ``[position_min, position_max]`` [rad], of the encoder
  reading (``joint_states`` position of the joint ``motor``). Absolute for the
  actuator program (the encoder offset puts the kiss point at 0 and home at
  -3 rad, so a reading outside the window is either motion towards the
  clutch or a wrong offset); with ``relative`` (the motor alone, whose
  encoder starts anywhere) the window is around the first sample's reading.
  A reading on a bound is inside.
* **current limit** [A] on ``|effort| / k_t`` (``effort`` is k_t times the
  amplifier's measured current on the CAN bridge, and k_t times the model's
  current on ``plant_sim``). A current equal to the limit is allowed.
* **non-finite readings**: NaN or inf in position, velocity or effort.
* **stale samples** (real time only): no sample for ``stale_timeout`` once
  samples flow, none at all for ``start_timeout`` after the start. The age
  is judged with :class:`~clutch_actuator.core.watchdog.SilenceMonitor`, so a
  stall of the driver's own process (its checks come late) is not taken for a
  silent actuator, for at most four timeouts.

Other reasons to stop (interrupted by a signal, an exception in the driver,
a second commander on the motor) come through :meth:`SafetyMonitor.stop_now`
and are latched the same way.
"""

from dataclasses import dataclass, field
import math

from clutch_actuator.core.errors import ParameterError
from clutch_actuator.core.watchdog import SilenceMonitor, watchdog_timing

#: Why a run stopped, the values of :attr:`Stop.limit`.
LIMITS = {
    'position_min': 'motor position below the window',
    'position_max': 'motor position above the window',
    'current': 'motor current beyond the limit',
    'non_finite': 'a non-finite reading',
    'stale': 'no joint_states sample for the stale timeout',
    'no_actuator': 'no joint_states sample (or no subscriber) since the start',
    'interrupted': 'interrupted (signal)',
    'internal': 'an error in the driver',
    'writer_conflict': 'another node commands the motor',
}

#: Shortest period of the stale check [s] (the watchdog's timer).
MIN_CHECK_PERIOD = 0.002


def _number(name, value, positive=False):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or \
            not math.isfinite(value) or (positive and value <= 0.0):
        raise ParameterError(name, value, 'a positive, finite number' if positive else
                             'a finite number')
    return float(value)


def _round(value):
    """Return a float for YAML: finite values as they are, NaN and inf as None."""
    return float(value) if isinstance(value, (int, float)) and math.isfinite(value) else None


@dataclass(frozen=True)
class Stop:
    """
    Why an identification run stopped: which limit, the value, the threshold, when.

    :param limit: a key of :data:`LIMITS`
    :param message: one line for the user, all of the below in words
    :param t: program time of the sample that crossed it [s] (NaN: before the start)
    :param value: the reading (position [rad], current [A], age [s]), NaN if none
    :param threshold: the limit it crossed, in the same unit, NaN if none
    :param unit: unit of value and threshold
    :param parameter: the parameter that sets the threshold ('' if none)
    """

    limit: str
    message: str
    t: float = math.nan
    value: float = math.nan
    threshold: float = math.nan
    unit: str = ''
    parameter: str = ''

    def __post_init__(self):
        if self.limit not in LIMITS:
            raise ValueError(f'stop limit {self.limit!r}: expected one of {", ".join(LIMITS)}')

    def as_dict(self):
        """Return the stop as plain YAML values (NaN and inf become None)."""
        return {'limit': self.limit, 'message': self.message, 't_s': _round(self.t),
                'value': _round(self.value), 'threshold': _round(self.threshold),
                'unit': self.unit, 'parameter': self.parameter}


@dataclass(frozen=True)
class SafetyLimits:
    """
    The limits of one run; :class:`SafetyMonitor` applies them.

    :param position_min: lower bound of the position window [rad]
    :param position_max: upper bound of the position window [rad]
    :param current_limit: largest ``|effort| / k_t`` allowed [A]
    :param relative: the window is around the first sample's position (motor alone)
    :param stale_timeout: real time: longest time without a sample once they flow [s]
    :param start_timeout: real time: longest wait for the first sample [s]
    :param names: parameter name of each field, for the messages (default: the field names)
    :raises ParameterError: a bound is not finite, ``position_min >= position_max``, a
        limit or timeout is not positive
    """

    position_min: float
    position_max: float
    current_limit: float
    relative: bool = False
    stale_timeout: float = 0.05
    start_timeout: float = 2.0
    names: dict = field(default_factory=dict, compare=False)

    def __post_init__(self):
        lo = _number(self.name('position_min'), self.position_min)
        hi = _number(self.name('position_max'), self.position_max)
        if not lo < hi:
            raise ParameterError(self.name('position_min'), lo,
                                 f'a value below {self.name("position_max")} = {hi!r}')
        _number(self.name('current_limit'), self.current_limit, positive=True)
        _number(self.name('stale_timeout'), self.stale_timeout, positive=True)
        _number(self.name('start_timeout'), self.start_timeout, positive=True)

    def name(self, key):
        """Return the parameter name of field ``key`` (for messages)."""
        return self.names.get(key, key)

    def window(self, reference=0.0):
        """
        Return the position window ``(lo, hi)`` [rad].

        :param reference: the first sample's position (used when :attr:`relative`)
        """
        offset = reference if self.relative else 0.0
        return self.position_min + offset, self.position_max + offset

    def describe(self):
        """Return the limits in one line, for the user."""
        where = 'from the start position' if self.relative else 'absolute'
        return (f'position window [{self.position_min:g}, {self.position_max:g}] rad ({where}), '
                f'current limit {self.current_limit:g} A, stale timeout '
                f'{self.stale_timeout:g} s, first sample within {self.start_timeout:g} s')


class SafetyMonitor:
    """
    Judge each sample against :class:`SafetyLimits`; latch the first :class:`Stop`.

    >>> m = SafetyMonitor(SafetyLimits(-3.8, -0.3, 6.0), torque_constant=0.25)
    >>> m.check(0.0, -3.0, 0.0, 0.0) is None
    True
    >>> m.check(0.5, -0.29, 5.0, 0.1).limit
    'position_max'
    >>> m.check(0.6, -3.0, 0.0, 0.0).limit     # latched
    'position_max'
    """

    def __init__(self, limits, torque_constant):
        """
        Create the monitor.

        :param limits: :class:`SafetyLimits`
        :param torque_constant: k_t [N*m/A], to turn effort into current
        :raises ParameterError: k_t is not a positive, finite number
        """
        self.limits = limits
        self.kt = _number('model.motor.torque_constant', torque_constant, positive=True)
        self.stop = None
        self.reference = None       # first sample's position [rad]
        self.samples = 0
        self.position_range = (math.inf, -math.inf)
        self.peak_current = 0.0
        period, self.lookahead = watchdog_timing(min(limits.stale_timeout, limits.start_timeout),
                                                 MIN_CHECK_PERIOD)
        #: Period [s] at which the caller should call :meth:`check_silence` (real time).
        self.check_period = period
        self.silence = None
        self.fed = False            # a sample has arrived (:meth:`feed`)

    def check(self, t, position, velocity, effort):
        """
        Judge one sample; return the latched :class:`Stop`, or None while all is well.

        :param t: program time of the sample [s]
        :param position: encoder position [rad]
        :param velocity: differenced encoder velocity [rad/s]
        :param effort: k_t times the measured current [N*m]
        """
        if self.stop is not None:
            return self.stop
        for quantity, value in (('position', position), ('velocity', velocity),
                                ('effort', effort)):
            if not (isinstance(value, (int, float)) and math.isfinite(value)):
                return self._latch(Stop('non_finite', f'non-finite motor {quantity} reading '
                                        f'{value!r} at t = {t:.3f} s', t, math.nan))
        self.samples += 1
        if self.reference is None:
            self.reference = float(position)
        lo, hi = self.limits.window(self.reference)
        self.position_range = (min(self.position_range[0], position),
                               max(self.position_range[1], position))
        current = effort / self.kt
        self.peak_current = max(self.peak_current, abs(current))
        where = f' (start {self.reference:.3f} rad {self.limits.position_min:+g} / ' \
            f'{self.limits.position_max:+g} rad)' if self.limits.relative else ''
        if position < lo:
            name = self.limits.name('position_min')
            return self._latch(Stop(
                'position_min', f'motor position {position:.3f} rad below the window minimum '
                f'{lo:.3f} rad{where} ({name}) at t = {t:.3f} s', t, position, lo, 'rad', name))
        if position > hi:
            name = self.limits.name('position_max')
            return self._latch(Stop(
                'position_max', f'motor position {position:.3f} rad above the window maximum '
                f'{hi:.3f} rad{where} ({name}) at t = {t:.3f} s', t, position, hi, 'rad', name))
        if abs(current) > self.limits.current_limit:
            name = self.limits.name('current_limit')
            return self._latch(Stop(
                'current', f'motor current {current:.2f} A beyond the limit '
                f'{self.limits.current_limit:g} A ({name}) at t = {t:.3f} s', t, current,
                self.limits.current_limit, 'A', name))
        return None

    def start(self, now):
        """
        Start judging silence at ``now`` [s] (the caller's steady clock), before any sample.

        :param now: steady time [s]
        """
        self.silence = SilenceMonitor(self.limits.start_timeout,
                                      max(2.5 * self.check_period,
                                          0.25 * self.limits.start_timeout))
        self.silence.restart(now)

    def feed(self, now):
        """
        Note that a sample arrived at ``now`` [s] (the caller's steady clock).

        :param now: steady time [s]
        """
        if self.silence is None:
            self.start(now)
        self.fed = True
        if self.silence.timeout != self.limits.stale_timeout:
            # Samples flow: from now on the stale timeout applies.
            before = self.silence
            self.silence = SilenceMonitor(self.limits.stale_timeout,
                                          max(2.5 * self.check_period,
                                              0.25 * self.limits.stale_timeout))
            self.silence.restart(now)
            self.silence.own_stalls = before.own_stalls
            self.silence.longest_stall = before.longest_stall
        self.silence.feed(now)

    def check_silence(self, now, t=math.nan, hint=''):
        """
        Judge the time since the last sample (real time); return the latched Stop or None.

        :param now: steady time of this check [s]
        :param t: program time of the last sample [s] (NaN: not started)
        :param hint: what to add to the message (why nothing may arrive)
        """
        if self.stop is not None:
            return self.stop
        if self.silence is None:
            self.start(now)
        verdict = self.silence.check(now, lookahead=self.lookahead)
        if not verdict.silent:
            return None
        if not self.fed:
            name = self.limits.name('start_timeout')
            text = f'no joint_states sample within {self.limits.start_timeout:g} s ({name})'
            return self._latch(Stop('no_actuator', text + (f'; {hint}' if hint else ''),
                                    t, verdict.age, self.limits.start_timeout, 's', name))
        name = self.limits.name('stale_timeout')
        return self._latch(Stop(
            'stale', f'no joint_states sample for {verdict.age:.3f} s, beyond the stale '
            f'timeout {self.limits.stale_timeout:g} s ({name}) after t = {t:.3f} s'
            + (f'; {hint}' if hint else ''), t, verdict.age, self.limits.stale_timeout, 's',
            name))

    def stop_now(self, limit, message, t=math.nan):
        """
        Latch a stop for a reason outside the limits (signal, exception, second writer).

        :param limit: a key of :data:`LIMITS`
        :param message: one line for the user
        :param t: program time [s]
        :return: the latched Stop (an earlier one if there was one)
        """
        if self.stop is not None:
            return self.stop
        return self._latch(Stop(limit, message, t))

    def _latch(self, stop):
        self.stop = stop
        return stop

    def summary(self):
        """
        Return what the samples so far did: count, position range, peak current, stalls.

        ``own_stalls`` and ``longest_own_stall_s`` (real time) count the checks of
        :meth:`check_silence` that came late: the caller's process stalled. On a
        real amplifier a stall beyond its command watchdog (20 ms) may have cut the
        voltage while the record says otherwise.
        """
        lo, hi = self.position_range
        out = {'samples_checked': self.samples,
               'position_min_rad': _round(lo), 'position_max_rad': _round(hi),
               'peak_current_a': _round(self.peak_current)}
        if self.silence is not None:
            out['own_stalls'] = self.silence.own_stalls
            out['longest_own_stall_s'] = _round(self.silence.longest_stall)
        return out


__all__ = ['LIMITS', 'SafetyLimits', 'SafetyMonitor', 'Stop']
