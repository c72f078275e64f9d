# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The safety limits of an identification run (no ROS): each limit, its boundary, NaN, silence.

Made-up time throughout: :meth:`SafetyMonitor.check_silence` is called with the
steady times a timer would have.
"""

import math

from clutch_actuator.core.errors import ParameterError
from clutch_actuator.identification.safety import LIMITS, SafetyLimits, SafetyMonitor, Stop
import pytest

KT = 0.25
NAMES = {'position_min': 'safety.actuator.position_min',
         'position_max': 'safety.actuator.position_max',
         'current_limit': 'safety.actuator.current_limit',
         'stale_timeout': 'safety.stale_timeout', 'start_timeout': 'safety.start_timeout'}


def monitor(lo=-3.8, hi=-0.3, amps=6.0, **kwargs):
    return SafetyMonitor(SafetyLimits(lo, hi, amps, names=NAMES, **kwargs), torque_constant=KT)


def test_a_sample_inside_every_limit_passes_and_is_summarised():
    m = monitor()
    assert m.check(0.0, -3.0, 0.0, 0.0) is None
    assert m.check(0.001, -2.0, 10.0, 1.0) is None          # 4 A
    assert m.stop is None
    summary = m.summary()
    assert summary['samples_checked'] == 2
    assert (summary['position_min_rad'], summary['position_max_rad']) == (-3.0, -2.0)
    assert summary['peak_current_a'] == pytest.approx(4.0)


@pytest.mark.parametrize('position, limit', [(-0.3, None), (-0.3 + 1e-9, 'position_max'),
                                             (-3.8, None), (-3.8 - 1e-9, 'position_min')])
def test_the_window_bounds_are_inside_and_just_beyond_stops(position, limit):
    stop = monitor().check(0.25, position, 0.0, 0.0)
    assert (stop.limit if stop else None) == limit


def test_the_window_stop_names_the_limit_the_value_the_bound_and_the_time():
    stop = monitor().check(1.234, -0.25, 3.0, 0.0)
    assert stop.limit == 'position_max'
    assert (stop.value, stop.threshold, stop.unit, stop.t) == (-0.25, -0.3, 'rad', 1.234)
    assert stop.parameter == 'safety.actuator.position_max'
    assert stop.message == ('motor position -0.250 rad above the window maximum -0.300 rad '
                            '(safety.actuator.position_max) at t = 1.234 s')
    low = monitor().check(0.5, -4.0, 0.0, 0.0)
    assert 'below the window minimum -3.800 rad (safety.actuator.position_min)' in low.message


@pytest.mark.parametrize('amps, stops', [(6.0, False), (-6.0, False), (6.0 + 1e-9, True),
                                         (-6.0 - 1e-9, True)])
def test_the_current_limit_is_allowed_and_beyond_it_stops_either_sign(amps, stops):
    stop = monitor().check(0.1, -3.0, 0.0, amps * KT)
    assert (stop is not None) == stops
    if stops:
        assert stop.limit == 'current' and stop.unit == 'A'
        assert stop.value == pytest.approx(amps) and stop.threshold == 6.0
        assert stop.parameter == 'safety.actuator.current_limit'
        assert f'motor current {amps:.2f} A beyond the limit 6 A' in stop.message


@pytest.mark.parametrize('field', ['position', 'velocity', 'effort'])
@pytest.mark.parametrize('value', [math.nan, math.inf, -math.inf])
def test_a_non_finite_reading_stops(field, value):
    reading = {'position': -3.0, 'velocity': 0.0, 'effort': 0.0}
    reading[field] = value
    stop = monitor().check(0.002, reading['position'], reading['velocity'], reading['effort'])
    assert stop.limit == 'non_finite'
    assert f'non-finite motor {field} reading {value!r} at t = 0.002 s' == stop.message


def test_the_first_stop_is_latched_and_later_samples_change_nothing():
    m = monitor()
    first = m.check(0.3, -0.2, 0.0, 0.0)
    assert m.check(0.4, -3.0, 0.0, 100.0) is first
    assert m.check(0.5, math.nan, 0.0, 0.0) is first
    assert m.check_silence(99.0) is first
    assert m.stop_now('interrupted', 'SIGINT') is first
    assert m.summary()['samples_checked'] == 1


def test_a_relative_window_is_around_the_first_position():
    m = monitor(-30.0, 40.0, 14.0, relative=True)
    assert m.check(0.0, -50.0, 0.0, 0.0) is None               # the reference
    assert m.check(1.0, -10.0, 0.0, 0.0) is None               # +40: on the bound
    stop = m.check(1.001, -9.99, 0.0, 0.0)
    assert stop.limit == 'position_max' and stop.threshold == -10.0
    assert 'start -50.000 rad' in stop.message
    m = monitor(-30.0, 40.0, 14.0, relative=True)
    m.check(0.0, 7.0, 0.0, 0.0)
    assert m.check(0.1, -23.5, 0.0, 0.0).limit == 'position_min'


def test_a_stop_as_yaml_values_has_no_nan():
    stop = Stop('interrupted', 'interrupted by SIGINT')
    assert stop.as_dict() == {'limit': 'interrupted', 'message': 'interrupted by SIGINT',
                              't_s': None, 'value': None, 'threshold': None, 'unit': '',
                              'parameter': ''}
    with pytest.raises(ValueError, match="'speeding'.*position_min"):
        Stop('speeding', 'no such limit')
    assert set(LIMITS) >= {'position_min', 'position_max', 'current', 'non_finite', 'stale'}


@pytest.mark.parametrize('kwargs, name, match', [
    ({'lo': -0.3, 'hi': -0.3}, 'safety.actuator.position_min',
     'a value below safety.actuator.position_max = -0.3'),
    ({'lo': 1.0, 'hi': -1.0}, 'safety.actuator.position_min', 'a value below'),
    ({'lo': math.nan}, 'safety.actuator.position_min', 'a finite number'),
    ({'hi': math.inf}, 'safety.actuator.position_max', 'a finite number'),
    ({'amps': 0.0}, 'safety.actuator.current_limit', 'a positive, finite number'),
    ({'stale_timeout': -1.0}, 'safety.stale_timeout', 'a positive, finite number'),
    ({'start_timeout': True}, 'safety.start_timeout', 'a positive, finite number'),
])
def test_bad_limits_are_refused_naming_the_parameter(kwargs, name, match):
    with pytest.raises(ParameterError, match=match) as err:
        monitor(**kwargs)
    assert err.value.name == name


def test_a_bad_torque_constant_is_refused():
    with pytest.raises(ParameterError, match='model.motor.torque_constant'):
        SafetyMonitor(SafetyLimits(-1.0, 1.0, 1.0), torque_constant=0.0)


# -- silence (real time), made-up steady time ------------------------------------------

def run_checks(m, start, end, period=None):
    """Call check_silence every check period from ``start`` to ``end``; return the first stop."""
    period = period or m.check_period
    n = int(round((end - start) / period))
    for k in range(n + 1):
        stop = m.check_silence(start + k * period, t=0.5)
        if stop is not None:
            return stop, start + k * period
    return None, None


def test_samples_every_millisecond_are_never_stale():
    m = monitor(stale_timeout=0.05)
    m.start(0.0)
    for k in range(2000):
        now = k * 1e-3
        m.feed(now)
        if k % 5 == 0:
            assert m.check_silence(now, t=now) is None


def test_no_sample_for_the_stale_timeout_stops_within_it():
    m = monitor(stale_timeout=0.05)
    m.start(0.0)
    for k in range(100):
        m.feed(k * 1e-3)
    stop, when = run_checks(m, 0.1, 0.3)
    assert stop.limit == 'stale'
    assert stop.parameter == 'safety.stale_timeout' and stop.threshold == 0.05
    # Judged a lookahead early, so that 0 V goes out within the timeout.
    assert 0.099 + 0.05 - m.lookahead - 1e-9 <= when <= 0.099 + 0.05
    assert 'no joint_states sample for' in stop.message and 'after t = 0.500 s' in stop.message


def test_a_stall_of_the_checking_process_is_not_a_stale_actuator():
    m = monitor(stale_timeout=0.05)
    m.start(0.0)
    for k in range(100):
        m.feed(k * 1e-3)
    # The process itself stalls 150 ms (its checks stop too), then samples flow again.
    assert m.check_silence(0.25, t=0.1) is None
    for k in range(250, 400):
        m.feed(k * 1e-3)
        assert m.check_silence(k * 1e-3, t=k * 1e-3) is None
    assert m.summary()['own_stalls'] == 1
    assert m.summary()['longest_own_stall_s'] == pytest.approx(0.25)


def test_no_first_sample_within_the_start_timeout_stops_with_the_hint():
    m = monitor(start_timeout=2.0)
    m.start(10.0)
    assert run_checks(m, 10.0, 11.9)[0] is None
    m2 = monitor(start_timeout=2.0)
    m2.start(10.0)
    stop, now = None, 10.0
    while stop is None and now < 13.0:
        now += m2.check_period
        stop = m2.check_silence(now, hint='is the actuator running?')
    assert stop.limit == 'no_actuator' and now <= 12.0
    assert stop.message.startswith('no joint_states sample within 2 s (safety.start_timeout)')
    assert stop.message.endswith('; is the actuator running?')
    assert math.isnan(stop.t)
