# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Property-based tests of the ROS-free cores over the whole float64 range (no ROS).

Every received value reaches one of these cores: the sliding-mode law, the
supervisor state machine, the trajectories and the stamp conversions. They are
fed NaN, +-inf, subnormals, +-1e308, stamps at the ends of the int32 range
and times far in the future or past, and must return finite values in range,
raise nothing, and come back to normal behaviour once the inputs are sane.

Deterministic: ``derandomize=True`` derives the examples from the test itself,
and no example database is kept.
"""

import dataclasses
from fractions import Fraction
import math

from clutch_actuator.core import timebase
from clutch_actuator.core.controller import ACCELERATION_LIMIT, PERIOD_LIMIT, POSITION_LIMIT
from clutch_actuator.core.controller import SlidingModeController, VELOCITY_LIMIT
from clutch_actuator.core.params import ModelParams
from clutch_actuator.core.supervisor import Command, Fault, Measurement, State, Supervisor
from clutch_actuator.core.supervisor import SupervisorConfig
from clutch_actuator.core.trajectory import hermite5, MAX_DURATION, MIN_DURATION, Quintic
from clutch_actuator.core.trajectory import quintic_coefficients
from hypothesis import given, settings
from hypothesis import strategies as st
import pytest

PARAMS = ModelParams()
DT = PARAMS.sensors.sample_period
V_MAX = PARAMS.motor.supply_voltage


def fuzz(max_examples):
    """Hypothesis settings of this file: deterministic, no deadline, no database."""
    return settings(derandomize=True, deadline=None, max_examples=max_examples,
                    database=None)


# Values an attacker (or a broken sensor) can put into a float64 field, with the
# edges drawn more often than uniform sampling would.
EDGES = [0.0, -0.0, 5e-324, -5e-324, 2.2250738585072014e-308, 1e-300, 1.0, -1.0,
         2.0 ** 31, -2.0 ** 31, 1e16, 1e300, -1e300, 1e308, -1e308,
         1.7976931348623157e308, -1.7976931348623157e308, math.inf, -math.inf, math.nan]
ANY_FLOAT = st.one_of(st.sampled_from(EDGES), st.floats(allow_nan=True, allow_infinity=True,
                                                        allow_subnormal=True))
FINITE = st.floats(allow_nan=False, allow_infinity=False, allow_subnormal=True)


def finite_close(a, b):
    return a == pytest.approx(b, rel=1e-9, abs=1e-12)


# --- stamps and unit conversions ------------------------------------------------

INT32 = st.integers(timebase.SEC_MIN, timebase.SEC_MAX)
UINT32 = st.integers(0, timebase.NANOSEC_MAX)
EDGE_SEC = st.sampled_from([timebase.SEC_MIN, -1, 0, 1, timebase.SEC_MAX])
EDGE_NANOSEC = st.sampled_from([0, 1, 999_999_999, 10 ** 9, timebase.NANOSEC_MAX])


@fuzz(300)
@given(sec=st.one_of(EDGE_SEC, INT32), nanosec=st.one_of(EDGE_NANOSEC, UINT32))
def test_every_message_stamp_converts_exactly_and_finitely(sec, nanosec):
    ns = timebase.pair_to_ns(sec, nanosec)
    assert ns == sec * 10 ** 9 + nanosec                  # exact: what rclpy computes
    t = timebase.pair_to_sec(sec, nanosec)
    assert math.isfinite(t) and t == ns / 10 ** 9
    # Back to a stamp (what a node publishing a received time does): never raises,
    # always canonical, within rounding of the float or saturated at the end.
    back = timebase.sec_to_ns(t)
    assert timebase.STAMP_MIN_NS <= back <= timebase.STAMP_MAX_NS
    assert back == min(timebase.STAMP_MAX_NS, round(Fraction(t) * 10 ** 9)) or \
        abs(back - Fraction(t) * 10 ** 9) <= Fraction(1, 2)
    out_sec, out_nanosec = timebase.ns_to_pair(ns)
    assert timebase.SEC_MIN <= out_sec <= timebase.SEC_MAX and 0 <= out_nanosec < 10 ** 9
    if nanosec < 10 ** 9:
        assert (out_sec, out_nanosec) == (sec, nanosec)   # canonical stamps round-trip


@fuzz(300)
@given(t=st.one_of(ANY_FLOAT, st.integers(-2 ** 80, 2 ** 80), st.booleans()))
def test_seconds_to_stamp_is_total_saturating_and_exact_inside(t):
    ns = timebase.sec_to_ns(t)
    assert isinstance(ns, int) and timebase.STAMP_MIN_NS <= ns <= timebase.STAMP_MAX_NS
    sec, nanosec = timebase.ns_to_pair(ns)
    assert timebase.SEC_MIN <= sec <= timebase.SEC_MAX and 0 <= nanosec < 10 ** 9
    if isinstance(t, float) and math.isnan(t):
        assert ns == 0
        return
    if isinstance(t, float) and math.isinf(t):
        exact = Fraction(10 ** 400) if t > 0 else -Fraction(10 ** 400)
    else:
        exact = Fraction(t) * 10 ** 9
    if exact > timebase.STAMP_MAX_NS:
        assert ns == timebase.STAMP_MAX_NS
    elif exact < timebase.STAMP_MIN_NS:
        assert ns == timebase.STAMP_MIN_NS
    else:
        assert abs(ns - exact) <= Fraction(1, 2)          # nearest nanosecond
    # The checked conversion agrees inside the range and raises outside it.
    if isinstance(t, bool) or not timebase.STAMP_MIN_NS <= exact <= timebase.STAMP_MAX_NS:
        with pytest.raises(ValueError):
            timebase.sec_to_ns_checked(t)
    else:
        assert timebase.sec_to_ns_checked(t) == ns


@fuzz(300)
@given(a=ANY_FLOAT, b=ANY_FLOAT)
def test_seconds_to_stamp_is_monotone(a, b):
    if math.isnan(a) or math.isnan(b):
        return
    lo, hi = min(a, b), max(a, b)
    assert timebase.sec_to_ns(lo) <= timebase.sec_to_ns(hi)


@fuzz(300)
@given(sec=ANY_FLOAT, nanosec=ANY_FLOAT, ns=st.one_of(ANY_FLOAT, st.integers(-2 ** 90, 2 ** 90)))
def test_float_pairs_and_nanoseconds_are_total_too(sec, nanosec, ns):
    total = timebase.pair_to_ns(sec, nanosec)
    assert timebase.STAMP_MIN_NS <= total <= timebase.MESSAGE_MAX_NS
    assert math.isfinite(timebase.pair_to_sec(sec, nanosec))
    out_sec, out_nanosec = timebase.ns_to_pair(ns)
    assert timebase.SEC_MIN <= out_sec <= timebase.SEC_MAX and 0 <= out_nanosec < 10 ** 9


def test_largest_stamp_converts_back_without_raising():
    # Defect 10: sec 2^31 - 1, nanosec 999999999 is 2147483648.0 s as a float, one
    # nanosecond-rounding past the int32 range; the conversion used to raise.
    t = timebase.pair_to_sec(2 ** 31 - 1, 999_999_999)
    assert t == 2147483648.0
    assert timebase.sec_to_ns(t) == timebase.STAMP_MAX_NS
    assert timebase.ns_to_pair(timebase.sec_to_ns(t)) == (2 ** 31 - 1, 999_999_999)
    assert timebase.sec_to_ns(t + 1.0) == timebase.STAMP_MAX_NS
    with pytest.raises(ValueError, match='sample_period'):
        timebase.sec_to_ns_checked(t, 'sample_period')


# --- the sliding-mode law ---------------------------------------------------------

SANE_POSITION = st.floats(-10.0, 10.0)
SANE_VELOCITY = st.floats(-100.0, 100.0)
SANE_ACCELERATION = st.floats(-1000.0, 1000.0)
# Finite, within the plausibility limits, edges included: the law must run on these.
PLAUSIBLE_POSITION = st.one_of(st.sampled_from([POSITION_LIMIT, -POSITION_LIMIT, 0.0]),
                               st.floats(-POSITION_LIMIT, POSITION_LIMIT))
PLAUSIBLE_VELOCITY = st.one_of(st.sampled_from([VELOCITY_LIMIT, -VELOCITY_LIMIT]),
                               st.floats(-VELOCITY_LIMIT, VELOCITY_LIMIT))
PLAUSIBLE_ACCELERATION = st.floats(-ACCELERATION_LIMIT, ACCELERATION_LIMIT)


def garbage(limit):
    """Non-finite, or finite beyond ``limit`` in magnitude."""
    beyond = st.floats(min_value=limit, exclude_min=True, allow_infinity=False)
    return st.one_of(st.sampled_from([math.nan, math.inf, -math.inf, 1e300, -1e308,
                                      1.7976931348623157e308]),
                     beyond, beyond.map(lambda x: -x))


def any_target(part):
    return st.one_of(st.none(), st.tuples(part, part, part))


CONTROLLER_STEP = st.one_of(
    # anything at all
    st.tuples(ANY_FLOAT, ANY_FLOAT, ANY_FLOAT, ANY_FLOAT, any_target(ANY_FLOAT)),
    # plausible but extreme, on a sane clock
    st.tuples(st.floats(0.0, 10.0), PLAUSIBLE_POSITION, PLAUSIBLE_VELOCITY, st.just(None),
              st.tuples(PLAUSIBLE_POSITION, PLAUSIBLE_VELOCITY, PLAUSIBLE_ACCELERATION)),
)


def check_output(ctl, out):
    assert math.isfinite(out.voltage) and abs(out.voltage) <= V_MAX
    assert isinstance(out.fault, str) and isinstance(out.saturated, bool)
    if out.fault:
        assert out.voltage == 0.0
        assert ctl.integral == 0.0 and ctl.velocity is None      # poisoned state forgotten
    assert math.isfinite(ctl.integral)
    assert ctl.velocity is None or abs(ctl.velocity) <= VELOCITY_LIMIT


@fuzz(300)
@given(steps=st.lists(CONTROLLER_STEP, min_size=1, max_size=25))
def test_law_output_is_finite_and_within_the_supply_for_any_input(steps):
    ctl = SlidingModeController(PARAMS)
    for t, position, velocity, measured_at, target in steps:
        measured_at = t if measured_at is None else measured_at
        check_output(ctl, ctl.step(t, position, velocity, measured_at, target))


def sane_run(ctl, t0, samples):
    """Step ``ctl`` along sane inputs from ``t0``; return the outputs."""
    outs = []
    for k, (position, velocity, target) in enumerate(samples):
        t = t0 + k * DT
        outs.append(ctl.step(t, position, velocity, t, target))
    return outs


SANE_SAMPLES = st.lists(st.tuples(SANE_POSITION, SANE_VELOCITY,
                                  st.tuples(SANE_POSITION, SANE_VELOCITY, SANE_ACCELERATION)),
                        min_size=1, max_size=12)
INPUT_FIELDS = {'position': POSITION_LIMIT, 'velocity': VELOCITY_LIMIT,
                'ref': POSITION_LIMIT, 'ref_v': VELOCITY_LIMIT, 'ref_a': ACCELERATION_LIMIT}


@fuzz(300)
@given(before=SANE_SAMPLES, after=SANE_SAMPLES, data=st.data(),
       field=st.sampled_from(sorted(INPUT_FIELDS)))
def test_law_recovers_like_a_fresh_controller_after_garbage(before, after, data, field):
    ctl = SlidingModeController(PARAMS)
    sane_run(ctl, DT, before)
    t_bad = (len(before) + 1) * DT
    bad = data.draw(garbage(INPUT_FIELDS[field]), label='bad value')
    values = {'position': -3.0, 'velocity': 0.0, 'ref': -3.0, 'ref_v': 0.0, 'ref_a': 0.0,
              field: bad}
    out = ctl.step(t_bad, values['position'], values['velocity'], t_bad,
                   (values['ref'], values['ref_v'], values['ref_a']))
    assert out.voltage == 0.0 and out.fault                  # rejected, with a reason
    fresh = SlidingModeController(PARAMS)
    for got, want in zip(sane_run(ctl, t_bad + DT, after), sane_run(fresh, t_bad + DT, after)):
        assert got.fault == want.fault == ''
        assert finite_close(got.voltage, want.voltage)
        assert finite_close(got.sliding_surface, want.sliding_surface)
    assert finite_close(ctl.integral, fresh.integral)


@fuzz(150)
@given(before=SANE_SAMPLES, after=SANE_SAMPLES,
       jump=st.one_of(st.sampled_from([1e300, 1e308, 2.0 ** 31]),
                      st.floats(PERIOD_LIMIT, 1e300, exclude_min=True)))
def test_a_clock_jump_restarts_the_law_like_a_fresh_controller(before, after, jump):
    # In lockstep the update time is the received stamp: a sample stamped hours
    # ahead must not integrate the error over hours.
    ctl = SlidingModeController(PARAMS)
    sane_run(ctl, DT, before)
    t_jump = (len(before) + 1) * DT + jump
    fresh = SlidingModeController(PARAMS)
    for got, want in zip(sane_run(ctl, t_jump, after), sane_run(fresh, t_jump, after)):
        assert (got.voltage, got.sliding_surface, got.fault) == \
            (want.voltage, want.sliding_surface, want.fault)
    assert ctl.integral == fresh.integral


@pytest.mark.parametrize('position,velocity', [
    (-1e308, 1e308), (1e308, -1e308), (0.0, 1e300), (0.0, -1e300), (-3.0, 1e300)])
def test_extreme_finite_joint_states_give_zero_volts_and_leave_no_poison(position, velocity):
    # Defect 8: these overflowed inside the law, NaN went out on motor_voltage, and
    # the integral and the velocity filter stayed poisoned (12 V while homing).
    ctl = SlidingModeController(PARAMS)
    target = (-3.0, 0.0, 0.0)
    for k in range(1, 4):
        ctl.step(k * DT, -3.0, 0.0, k * DT, target)
    out = ctl.step(4 * DT, position, velocity, 4 * DT, target)
    assert out.voltage == 0.0
    assert 'implausible measurement' in out.fault
    assert ctl.integral == 0.0 and ctl.velocity is None
    fresh = SlidingModeController(PARAMS)
    for k in range(5, 10):
        got = ctl.step(k * DT, -3.01, 0.0, k * DT, target)
        want = fresh.step(k * DT, -3.01, 0.0, k * DT, target)
        assert got.fault == '' and math.isfinite(got.voltage)
        assert finite_close(got.voltage, want.voltage)
        assert abs(got.voltage) < 1.0                         # 0.01 rad from home: small


def test_a_non_finite_law_result_gives_zero_volts_and_resets_the_state():
    # The output is checked, not only the inputs: an overflow anywhere in the law
    # (here forced through an infinite bound) is caught before it goes out.
    ctl = SlidingModeController(PARAMS)
    ctl.step(DT, -3.0, 1.0, DT, (-2.99, 0.0, 0.0))
    assert ctl.integral != 0.0 and ctl.velocity is not None
    ctl.bounds = dataclasses.replace(ctl.bounds, p1=math.inf)
    out = ctl.step(2 * DT, -3.0, 1.0, 2 * DT, (-2.99, 0.0, 100.0))
    assert out.voltage == 0.0 and 'not finite' in out.fault
    assert ctl.integral == 0.0 and ctl.velocity is None


def test_implausible_target_gives_zero_volts_with_its_name():
    ctl = SlidingModeController(PARAMS)
    out = ctl.step(DT, -3.0, 0.0, DT, (-3.0, 0.0, 1e7))
    assert out.voltage == 0.0
    assert out.fault == 'implausible position target: acceleration 1e+07 rad/s^2 beyond ' \
                        '+-1e+06 rad/s^2'


# --- trajectories -------------------------------------------------------------------

STATE = st.tuples(SANE_POSITION, SANE_VELOCITY, SANE_ACCELERATION)
DURATION = st.one_of(st.sampled_from([MIN_DURATION, MAX_DURATION, 1e-3, 1.0]),
                     st.floats(MIN_DURATION, MAX_DURATION))
PHYSICAL_STATE = st.tuples(PLAUSIBLE_POSITION, PLAUSIBLE_VELOCITY, PLAUSIBLE_ACCELERATION)


@fuzz(400)
@given(t0=st.one_of(st.sampled_from([-1e308, -1e16, 0.0, 1e16, 1e308]), FINITE),
       duration=DURATION, start=PHYSICAL_STATE, end=PLAUSIBLE_POSITION, t=ANY_FLOAT)
def test_quintic_samples_are_finite_at_any_time(t0, duration, start, end, t):
    q = Quintic(t0, duration, start[0], end, v0=start[1], a0=start[2])
    p, v, a = q.sample(t)
    assert all(math.isfinite(x) for x in (p, v, a))
    if not t > t0:                       # before the start, and for NaN: the start state
        assert (p, v, a) == start
    elif t >= q.t_end:
        assert (p, v, a) == (end, 0.0, 0.0)


@fuzz(300)
@given(start=SANE_POSITION, end=SANE_POSITION, duration=st.floats(1e-3, 100.0),
       s=st.floats(0.0, 1.0))
def test_rest_to_rest_quintic_stays_between_its_ends(start, end, duration, s):
    q = Quintic(0.0, duration, start, end)
    p, v, a = q.sample(s * duration)
    span = abs(end - start)
    tol = 1e-9 * (1.0 + abs(start) + abs(end))
    assert min(start, end) - tol <= p <= max(start, end) + tol
    # Minimum jerk: peak speed 15/8 span/T, peak acceleration 10/sqrt(3) span/T^2.
    assert abs(v) <= 1.875 * span / duration * (1 + 1e-9) + tol / duration
    assert abs(a) <= 5.7736 * span / duration ** 2 + tol / duration ** 2


@fuzz(300)
@given(t0=ANY_FLOAT, duration=ANY_FLOAT, start=ANY_FLOAT, end=ANY_FLOAT, v0=ANY_FLOAT,
       a0=ANY_FLOAT)
def test_quintic_construction_accepts_a_usable_segment_or_says_why_not(t0, duration, start,
                                                                       end, v0, a0):
    usable = all(math.isfinite(x) for x in (t0, start, end, v0, a0)) and \
        MIN_DURATION <= duration <= MAX_DURATION
    if usable:
        q = Quintic(t0, duration, start, end, v0=v0, a0=a0)
        q.sample(t0 + 0.5 * duration)                        # no exception
    else:
        with pytest.raises(ValueError, match='trajectory'):
            Quintic(t0, duration, start, end, v0=v0, a0=a0)


@fuzz(400)
@given(t0=ANY_FLOAT, t1=ANY_FLOAT, state0=PHYSICAL_STATE, state1=PHYSICAL_STATE,
       t=ANY_FLOAT)
def test_hermite_is_total_and_holds_its_samples(t0, t1, state0, state1, t):
    out = hermite5(t0, state0, t1, state1, t)
    assert len(out) == 3 and all(math.isfinite(x) for x in out)
    if not t > t0:
        assert out == state0
    elif t >= t1 and t1 > t0:
        assert out == state1


@fuzz(300)
@given(h=ANY_FLOAT, start=st.tuples(ANY_FLOAT, ANY_FLOAT, ANY_FLOAT),
       end=st.tuples(ANY_FLOAT, ANY_FLOAT, ANY_FLOAT))
def test_quintic_coefficients_raise_only_a_clear_error(h, start, end):
    if MIN_DURATION <= h <= MAX_DURATION:
        assert len(quintic_coefficients(h, *start, *end)) == 6
    else:
        with pytest.raises(ValueError, match='interval'):
            quintic_coefficients(h, *start, *end)


@pytest.mark.parametrize('t', [math.nan, math.inf, -math.inf])
def test_trajectories_at_a_non_finite_time_give_a_finite_sample(t):
    # NaN fell through both comparisons and evaluated the polynomial at NaN.
    q = Quintic(0.0, 1.0, -3.0, 0.0, v0=1.0)
    expected = {math.inf: (0.0, 0.0, 0.0)}.get(t, (-3.0, 1.0, 0.0))
    assert q.sample(t) == expected
    s0, s1 = (0.0, 1.0, 0.0), (1.0, 0.0, 0.0)
    assert hermite5(0.0, s0, 1.0, s1, t) == (s1 if t == math.inf else s0)


@pytest.mark.parametrize('h', [5e-324, 1e-70, 1e-10, 1e80, 1e300])
def test_hermite_over_a_degenerate_interval_holds_the_nearer_sample(h):
    # These used to raise (ZeroDivisionError from an underflowed h^5, OverflowError
    # from h^4); an interval outside [1 ns, 1e9 s] is not one to interpolate over.
    s0, s1 = (0.0, 1.0, 0.0), (1.0, 0.0, 0.0)
    assert hermite5(0.0, s0, h, s1, 0.25 * h) == s0
    assert hermite5(0.0, s0, h, s1, 0.75 * h) == s1


# --- the supervisor --------------------------------------------------------------------

# Short phases, so that a fuzzed sequence crosses many transitions and the
# recovery below takes few steps.
SUP_CONFIG = SupervisorConfig(approach_time=0.2, default_engage_time=0.2, release_time=0.1,
                              hold_time=0.05, sync_dwell=0.02)
KISS = 0.2                     # true kiss point of the synthetic clutch below [rad]

MEASUREMENT = st.builds(Measurement, time=ANY_FLOAT, motor_position=ANY_FLOAT,
                        input_speed=ANY_FLOAT, output_speed=ANY_FLOAT,
                        input_torque=ANY_FLOAT, output_torque=ANY_FLOAT)
SANE_TIME = st.floats(0.0, 10.0)
TIME = st.one_of(SANE_TIME, ANY_FLOAT)
CODE = st.one_of(st.sampled_from([0, 1, 2, 3, 4, 5]), st.integers(-2 ** 70, 2 ** 70), ANY_FLOAT,
                 st.none(), st.text(max_size=3))
OPERATION = st.one_of(
    st.tuples(st.just('step'), MEASUREMENT, st.one_of(st.none(), TIME)),
    st.tuples(st.just('step'), st.builds(Measurement, time=SANE_TIME,
                                         motor_position=st.floats(-5.0, 5.0),
                                         input_speed=st.floats(-200.0, 200.0),
                                         output_speed=st.floats(-200.0, 200.0),
                                         input_torque=st.floats(-300.0, 300.0),
                                         output_torque=st.floats(-300.0, 300.0)),
              st.none()),
    st.tuples(st.just('command'), CODE, st.one_of(ANY_FLOAT, st.floats(0.0, 150.0)),
              st.one_of(ANY_FLOAT, st.floats(0.0, 12.0)), st.one_of(st.none(), TIME)),
    # the same sample repeated at 1 kHz, so that debounced detections can fire
    st.tuples(st.just('burst'), MEASUREMENT, st.integers(1, 12)),
)
# The torque mode's too: the motor effort and the engine torque, garbage or sane.
TORQUE_OPERATION = st.one_of(
    OPERATION,
    st.tuples(st.just('step'), st.builds(Measurement, time=TIME, motor_position=ANY_FLOAT,
                                         input_speed=ANY_FLOAT, output_speed=ANY_FLOAT,
                                         input_torque=ANY_FLOAT, output_torque=ANY_FLOAT,
                                         motor_effort=ANY_FLOAT, engine_torque=ANY_FLOAT),
              st.one_of(st.none(), TIME)),
    st.tuples(st.just('burst'), st.builds(Measurement, time=SANE_TIME,
                                          motor_position=st.floats(-5.0, 5.0),
                                          input_speed=st.floats(-200.0, 200.0),
                                          output_speed=st.floats(-200.0, 200.0),
                                          motor_effort=st.floats(-3.0, 3.0),
                                          engine_torque=st.floats(-300.0, 300.0)),
              st.integers(1, 200)),
)


def target_bounds(sup):
    """Lowest and highest target position a sane supervisor can command [rad]."""
    # The range of motion runs from home to the clamp of the largest torque from
    # the highest kiss point the search accepts. A re-plan from a moving state
    # (LAUNCH or HOLD mid-release) overshoots it smoothly, by less than its length.
    low, high = sup.kiss_window()
    low = min(low, sup.config.home)
    high += sup.characteristic.travel_for(sup.capacity)
    span = high - low
    return low - span, high + span


def check_status(sup, status):
    assert isinstance(status.state, State)
    assert status.fault_code in {int(f) for f in Fault}
    low, high = target_bounds(sup)
    assert all(math.isfinite(x) for x in status.target)
    assert low <= status.target[0] <= high, status.target
    for value in (status.slip_speed, status.clutch_torque_estimate, status.position_error,
                  status.learnt_kiss_position, status.learnt_friction_coefficient):
        assert math.isfinite(value)
    assert math.isnan(status.clutch_torque_target) or \
        0.0 <= status.clutch_torque_target <= sup.config.max_target_torque
    if status.kiss_point_detected:
        assert math.isfinite(status.kiss_point_position)
    assert isinstance(status.motor_off, bool) and isinstance(status.detail, str)
    assert isinstance(status.command_accepted, bool)


def apply(sup, operation):
    if operation[0] == 'step':
        _, meas, t = operation
        check_status(sup, sup.step(meas, t=t))
    elif operation[0] == 'burst':
        _, meas, count = operation
        for k in range(count):
            check_status(sup, sup.step(dataclasses.replace(meas, time=meas.time + k * DT)))
    else:
        _, code, torque, engage_time, t = operation
        accepted, detail = sup.command(code, torque, engage_time, t=t)
        assert isinstance(accepted, bool) and isinstance(detail, str) and detail
    check_status(sup, sup.status())


def synthetic_measurement(sup, t):
    """Return a sample where the motor follows the target and the clutch closes past KISS."""
    position = sup.target_at(t)[0]
    torque = sup.characteristic.torque_at(position - KISS)
    slip = 10.0 if torque < 40.0 else 0.1
    return Measurement(t, position, 18.0, 18.0 - slip, torque, torque)


def run_synthetic(sup, t, until, stop, change=None):
    status = sup.status(t)
    while t < until:
        t += DT
        meas = synthetic_measurement(sup, t)
        status = sup.step(change(meas) if change is not None else meas)
        check_status(sup, status)
        if stop(status):
            break
    return t, status


@fuzz(250)
@given(operations=st.lists(OPERATION, min_size=1, max_size=30))
def test_supervisor_status_is_finite_and_in_range_after_any_input(operations):
    sup = Supervisor(PARAMS, SUP_CONFIG)
    for operation in operations:
        apply(sup, operation)


@fuzz(250)
@given(operations=st.lists(TORQUE_OPERATION, min_size=1, max_size=30))
def test_the_torque_mode_status_is_finite_and_in_range_after_any_input(operations):
    from clutch_actuator.core.adaptation import check
    from clutch_actuator.core.tcu import TcuConfig
    sup = Supervisor(PARAMS, SUP_CONFIG, tcu=TcuConfig(mode='torque'))
    for operation in operations:
        apply(sup, operation)
        assert check(sup.learnt, sup.params, sup.config) == ''


@fuzz(60)
@given(operations=st.lists(TORQUE_OPERATION, min_size=1, max_size=30),
       t_sane=st.floats(0.0, 1e4))
def test_the_torque_mode_recovers_from_any_input_by_reset_and_launch(operations, t_sane):
    from clutch_actuator.core.tcu import TcuConfig
    sup = Supervisor(PARAMS, SUP_CONFIG, tcu=TcuConfig(mode='torque'))
    for operation in operations:
        apply(sup, operation)
    t = t_sane
    assert sup.command(Command.RESET, t=t)[0]
    assert sup.command(Command.DISENGAGE, t=t)[0]

    def engine(meas):          # the engine's torque: the clutch's and its viscous loss
        meas.engine_torque = meas.input_torque + 0.01 * meas.input_speed
        return meas
    t, status = run_synthetic(sup, t, t + sup.tcu.release_time + 0.01, lambda s: False,
                              engine)
    ok, detail = sup.command(Command.LAUNCH, 80.0, 1.0, t=t)
    assert ok, detail
    t, status = run_synthetic(sup, t, t + 3.0, lambda s: s.state in (State.ENGAGED,
                                                                     State.FAULT), engine)
    assert status.state == State.ENGAGED, status.detail


@fuzz(150)
@given(operations=st.lists(OPERATION, min_size=1, max_size=30),
       t_sane=st.floats(0.0, 1e4), release_part=st.floats(0.0, 1.0))
def test_supervisor_recovers_from_any_input_by_reset_and_launch(operations, t_sane,
                                                                release_part):
    sup = Supervisor(PARAMS, SUP_CONFIG)
    for operation in operations:
        apply(sup, operation)
    # Recovery as a user does it, on a sane clock that may lie before or after
    # the garbage: RESET, DISENGAGE, LAUNCH; the kiss point is found again.
    cfg = sup.config
    engage = cfg.approach_time + cfg.default_engage_time + cfg.sync_dwell + 0.1
    t = t_sane
    assert sup.command(Command.RESET, t=t)[0]
    assert sup.state != State.FAULT
    assert sup.command(Command.DISENGAGE, t=t)[0]
    t, status = run_synthetic(sup, t, t + cfg.release_time, lambda s: False)
    assert sup.command(Command.LAUNCH, 80.0, cfg.default_engage_time, t=t)[0]
    t, status = run_synthetic(sup, t, t + engage, lambda s: s.state in (State.ENGAGED,
                                                                        State.FAULT))
    assert status.state == State.ENGAGED, status.detail
    assert status.kiss_point_position == pytest.approx(KISS, abs=0.05)
    clamp = sup.clamp_position()
    # Once more with the clutch still closed: DISENGAGE, then LAUNCH mid-release.
    assert sup.command(Command.DISENGAGE, t=t)[0]
    t, _ = run_synthetic(sup, t, t + release_part * cfg.release_time, lambda s: False)
    assert sup.command(Command.LAUNCH, 80.0, cfg.default_engage_time, t=t)[0]
    t, status = run_synthetic(sup, t, t + engage, lambda s: s.state in (State.ENGAGED,
                                                                        State.FAULT))
    assert status.state == State.ENGAGED, status.detail
    assert status.kiss_point_position == pytest.approx(KISS, abs=0.05)
    assert sup.clamp_position() == pytest.approx(clamp, abs=0.05)
    # And home: DISENGAGED with the home target once the release is done.
    assert sup.command(Command.DISENGAGE, t=t)[0]
    t, status = run_synthetic(sup, t, t + cfg.release_time + 0.01,
                              lambda s: s.state == State.DISENGAGED)
    assert status.state == State.DISENGAGED, status.detail
    assert status.target == (cfg.home, 0.0, 0.0)


def launched(t=0.0):
    """Return a default supervisor launched at ``t`` that has seen one open sample."""
    sup = Supervisor(PARAMS)
    assert sup.command(Command.LAUNCH, 80.0, 1.0, t=t)[0]
    sup.step(Measurement(t + DT, sup.target_at(t + DT)[0]))
    return sup


@pytest.mark.parametrize('field', ['motor_position', 'input_speed', 'output_speed',
                                   'input_torque', 'output_torque'])
def test_extreme_finite_measurements_latch_a_fault_and_keep_the_status_finite(field):
    # input_speed 1e308 and output_speed -1e308 made the slip speed overflow to inf.
    sup = launched()
    values = {'motor_position': -3.0, 'input_speed': 1e308, 'output_speed': -1e308,
              'input_torque': 0.0, 'output_torque': 0.0}
    values[field] = 1e308 if field in ('motor_position', 'input_speed') else -1e308
    status = sup.step(Measurement(2 * DT, **values))
    assert status.state == State.FAULT
    assert status.fault_code == Fault.NON_FINITE_MEASUREMENT
    assert 'implausible measurement' in status.detail
    check_status(sup, status)


@pytest.mark.parametrize('bad', [math.nan, math.inf, -math.inf])
def test_commands_at_a_non_finite_time_plan_from_the_last_step(bad):
    # A NaN time went into the new trajectory (a NaN target), or raised there.
    sup = launched()
    t = sup.time
    for code in (Command.HOLD, Command.LAUNCH, Command.DISENGAGE):
        accepted, _ = sup.command(code, 80.0, 1.0, t=bad)
        assert accepted
        assert sup.plan.trajectory.t0 == t
        check_status(sup, sup.status())
    status = sup.step(Measurement(t + DT, -3.0), t=bad)      # non-finite step time too
    assert sup.time == t + DT
    check_status(sup, status)


def test_a_torque_onset_outside_the_search_window_is_no_kiss_point():
    # The measured position at the onset (here 500 rad) became the kiss point and
    # the clamp target went 500 rad out.
    sup = launched()
    t = sup.time
    for k in range(1, 6):
        status = sup.step(Measurement(t + k * DT, 500.0, 18.0, 8.0, 10.0, 10.0))
    assert status.state == State.FAULT and status.fault_code == Fault.KISS_NOT_FOUND
    assert 'outside the kiss search window' in status.detail
    assert not status.kiss_point_detected
    check_status(sup, status)


def test_kiss_found_with_the_clock_gone_back_replans_within_the_stroke_time():
    # A stroke planned at a garbage time 1e12 s, then the onset on a sane clock:
    # the re-plan took the time left until 1e12 s as its duration and raised.
    sup = launched(t=1e12)
    sup.step(Measurement(1e12 + 6.0, 0.0, 18.0, 8.0, 0.0, 0.0))  # approach over: stroke
    assert sup.state == State.SLIPPING
    for k in range(1, 6):
        status = sup.step(Measurement(k * DT, 0.2, 18.0, 8.0, 10.0, 10.0))
    assert status.kiss_point_detected and status.state == State.SLIPPING
    assert sup.plan.trajectory.duration <= sup.engage_time
    check_status(sup, status)


def test_relaunch_while_the_clutch_is_still_closed_finds_the_real_kiss_point():
    # Found by the fuzzing above: LAUNCH during the release that follows an
    # engagement saw the torque still above the threshold, took the current
    # (clamped) position for the kiss point and stroked 2 rad further each time
    # (clamp 2.32, 4.30, 4.21, 4.75, 5.07 rad). The onset now needs an open sample.
    sup = Supervisor(PARAMS)
    cfg = sup.config
    assert sup.command(Command.LAUNCH, 80.0, 1.0, t=0.0)[0]
    t, status = run_synthetic(sup, 0.0, 10.0, lambda s: s.state == State.ENGAGED)
    assert status.state == State.ENGAGED
    first_clamp = sup.clamp_position()
    for _ in range(3):
        assert sup.command(Command.DISENGAGE, t=t)[0]
        t, _ = run_synthetic(sup, t, t + 0.1 * cfg.release_time, lambda s: False)
        assert sup.state == State.RELEASING
        assert sup.command(Command.LAUNCH, 80.0, 1.0, t=t)[0]
        t, status = run_synthetic(sup, t, t + 10.0, lambda s: s.state == State.ENGAGED)
        assert status.state == State.ENGAGED
        assert status.kiss_point_position == pytest.approx(KISS, abs=0.05)
        assert sup.clamp_position() == pytest.approx(first_clamp, abs=1e-3)
