# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The engagement supervisor stepped at 1 kHz with made-up time and synthetic measurements.

Most tests use a bench in which the motor follows the target exactly and the torque
sensors read the clutch characteristic past a chosen true kiss point; the last two
close the loop through the plant and the sliding-mode controller (no ROS).

Hand-computed numbers, default parameters: gamma_1 = 0.38 * 0.085 = 0.0323 m,
gamma_2 = 0.17 tan 14 deg = 0.0423858 m, N_g = 37.0015, k_a = (1/6e4 + 1/3e4)^-1 = 2e4
N*m/rad. The characteristic's table point i has torque gamma_1 F_i and motor travel
N_g (x_i / gamma_2 + (gamma_2 - gamma_1) F_i / k_a):

    F = 600 N:  19.38 N*m, 37.0015 (0.0235928 + 3.02573e-4) = 0.884166 rad
    F = 1800 N: 58.14 N*m, 37.0015 (0.0471856 + 9.07719e-4) = 1.779527 rad
    F = 3600 N: 116.28 N*m, 37.0015 (0.0707784 + 1.815438e-3) = 2.686085 rad

so travel_for(2 N*m) = 2 / 19.38 * 0.884166 = 0.0912452 rad and
travel_for(80 N*m) = 1.779527 + (80 - 58.14) / 58.14 * 0.906558 = 2.120383 rad.
"""

import math

from clutch_actuator.core.controller import SlidingModeController
from clutch_actuator.core.errors import ParameterError
from clutch_actuator.core.params import ModelParams
from clutch_actuator.core.plant import ClutchPlant
from clutch_actuator.core.supervisor import Command, Fault, Measurement, State
from clutch_actuator.core.supervisor import Supervisor, SupervisorConfig
from clutch_actuator.core.supervisor import TorqueCharacteristic
import numpy as np
import pytest

PARAMS = ModelParams()
CHAR = TorqueCharacteristic(PARAMS)
TRAVEL_THRESHOLD = 0.0912452     # travel_for(2 N*m) [rad], see the module docstring
TRAVEL_80 = 2.120383             # travel_for(80 N*m) [rad]
HOME = -3.0                      # kiss_position_nominal 0 - home_offset 3 [rad]
T0 = 0.5                         # LAUNCH time of the bench tests [s] (exact in binary)
MS = 1e-3
# A step of 1 ms along a trajectory bounded by |v| <= 10 rad/s, |a| <= 100 rad/s^2 and
# |jerk| <= 1500 rad/s^3 moves the target by at most these amounts.
STEP_DP, STEP_DV, STEP_DA = 10.0 * MS, 100.0 * MS, 1500.0 * MS


class Bench:
    """Supervisor fed synthetic measurements at 1 kHz (time in integer milliseconds)."""

    def __init__(self, kiss=0.0, config=None, torque=None):
        self.sup = Supervisor(PARAMS, config)
        self.kiss = kiss          # true kiss point of the synthetic clutch [rad]
        self.torque = torque      # None: the characteristic; else a function of t
        self.offset = 0.0         # measured position - target position [rad]
        self.slip = 10.0          # input - output speed [rad/s]
        self.ms = 0
        self.log = []             # (t, target before the step, measurement, status)

    @property
    def t(self):
        return self.ms / 1000.0

    def measurement(self, t):
        position = self.sup.target_at(t)[0] + self.offset
        torque = CHAR.torque_at(position - self.kiss) if self.torque is None \
            else self.torque(t)
        return Measurement(t, position, 18.0, 18.0 - self.slip, torque, torque)

    def run_until(self, t_end, stop=None):
        """Step to ``t_end`` (or until ``stop(status)``); return the last status."""
        status = None
        while self.ms < int(round(t_end / MS)):
            self.ms += 1
            t = self.t
            before = self.sup.target_at(t)
            meas = self.measurement(t)
            status = self.sup.step(meas)
            self.log.append((t, before, meas, status))
            if stop is not None and stop(status):
                break
        return status

    def command(self, code, torque=0.0, engage_time=0.0):
        """Send a command at the current time; check it re-plans without a jump."""
        before = self.sup.target_at(self.t)
        result = self.sup.command(code, torque, engage_time, self.t)
        assert self.sup.target_at(self.t) == pytest.approx(before, abs=1e-9)
        return result

    def launch(self, torque=0.0, engage_time=0.0):
        self.run_until(T0)
        return self.command(Command.LAUNCH, torque, engage_time)

    def first_time(self, predicate):
        """Return the time of the first logged status that satisfies ``predicate``."""
        return next(t for t, _, _, status in self.log if predicate(status))

    def first_above_threshold(self):
        """Return the first logged measurement with a torque above 2 N*m."""
        return next(m for _, _, m, _ in self.log
                    if max(abs(m.input_torque), abs(m.output_torque)) > 2.0)

    def assert_smooth(self):
        """Every step starts where the old plan was, and no 1 ms step jumps."""
        for t, before, _, status in self.log:
            assert status.target == pytest.approx(before, abs=1e-9), t
        targets = np.array([status.target for _, _, _, status in self.log])
        steps = np.abs(np.diff(targets, axis=0))
        assert np.all(np.isfinite(targets))
        assert steps[:, 0].max() <= STEP_DP
        assert steps[:, 1].max() <= STEP_DV
        assert steps[:, 2].max() <= STEP_DA


def assert_at(t, expected):
    """
    Check a transition due at ``expected``: not before it, at the latest one step after.

    Differences of millisecond times are not exact in binary (6.503 - 6.203 < 0.3).
    """
    assert expected - 1e-9 <= t <= expected + MS + 1e-9, (t, expected)


def snapshot(sup):
    times = [sup.time + dt for dt in (0.0, 0.1, 1.0, 3.0, 6.0, 20.0)]
    return (sup.state, [sup.target_at(t) for t in times], sup.target_torque,
            sup.engage_time, sup.kiss_detected, sup.fault)


# --- the torque characteristic --------------------------------------------------

def test_characteristic_hand_values():
    assert CHAR.travel_for(19.38) == pytest.approx(0.884166, abs=1e-6)
    assert CHAR.travel_for(2.0) == pytest.approx(TRAVEL_THRESHOLD, abs=1e-6)
    assert CHAR.travel_for(80.0) == pytest.approx(TRAVEL_80, abs=1e-6)
    assert CHAR.max_torque == pytest.approx(0.0323 * 8000.0)          # 258.4 N*m
    assert CHAR.torque_at(0.0) == 0.0
    assert CHAR.torque_at(-1.0) == 0.0                                 # before the kiss


def test_characteristic_monotone_and_inverse():
    assert np.all(np.diff(CHAR.torque) > 0.0)
    assert np.all(np.diff(CHAR.travel) > 0.0)
    travels = np.linspace(0.0, CHAR.travel[-1], 97)
    torques = [CHAR.torque_at(x) for x in travels]
    assert all(b > a for a, b in zip(torques, torques[1:]))
    for x in travels:
        assert CHAR.travel_for(CHAR.torque_at(x)) == pytest.approx(x, abs=1e-9)
    for torque in (0.0, 2.0, 19.38, 50.0, 80.0, 120.0, 258.4):
        assert CHAR.torque_at(CHAR.travel_for(torque)) == pytest.approx(torque, abs=1e-9)


# --- configuration ----------------------------------------------------------------

@pytest.mark.parametrize('name', sorted(SupervisorConfig.RANGES))
def test_config_rejects_values_outside_the_range(name):
    lo, hi, _ = SupervisorConfig.RANGES[name]
    for value in (lo - 1.0, hi * 2.0 + 1.0, math.nan, math.inf, True, '1'):
        with pytest.raises(ParameterError) as err:
            SupervisorConfig(**{name: value})
        assert err.value.name == f'supervisor.{name}'
        assert f'supervisor.{name}' in str(err.value)


def test_config_cross_checks():
    with pytest.raises(ParameterError) as err:
        SupervisorConfig(default_target_torque=150.0)              # above max 120
    assert err.value.name == 'supervisor.default_target_torque'
    with pytest.raises(ParameterError) as err:
        SupervisorConfig(default_engage_time=20.0)                 # outside [0.1, 10]
    assert err.value.name == 'supervisor.default_engage_time'
    with pytest.raises(ParameterError) as err:
        SupervisorConfig(min_engage_time=2.0)                      # default 1 s below it
    assert err.value.name == 'supervisor.default_engage_time'
    assert SupervisorConfig(home_offset=2.0, kiss_position_nominal=0.5).home == -1.5


# --- DISENGAGED and the approach ---------------------------------------------------

def test_initial_state_holds_home():
    sup = Supervisor()
    assert sup.state == State.DISENGAGED
    assert sup.config.home == HOME
    for t in (0.0, 1.0, 100.0):
        assert sup.target_at(t) == (HOME, 0.0, 0.0)
    status = sup.step(Measurement(0.001, HOME))
    assert status.state == State.DISENGAGED and status.state_name == 'DISENGAGED'
    assert status.target == (HOME, 0.0, 0.0)
    assert not status.motor_off and status.fault_code == 0
    assert not status.kiss_point_detected and math.isnan(status.kiss_point_position)
    assert status.command_count == 0


def test_launch_approaches_the_nominal_kiss_point_smoothly():
    bench = Bench(kiss=10.0)          # contact far away: the approach runs to its end
    accepted, detail = bench.launch()
    assert accepted and 'approach' in detail
    assert bench.sup.state == State.APPROACH
    sup = bench.sup
    # Rest-to-rest quintic from -3 to 0 over 5 s: halfway at t0 + 2.5 s,
    # peak speed 1.875 * 3 / 5 = 1.125 rad/s there.
    assert sup.target_at(T0) == pytest.approx((HOME, 0.0, 0.0))
    assert sup.target_at(T0 + 2.5) == pytest.approx((-1.5, 1.125, 0.0), abs=1e-9)
    assert sup.target_at(T0 + 5.0) == pytest.approx((0.0, 0.0, 0.0), abs=1e-9)
    positions = [sup.target_at(T0 + k * 0.05)[0] for k in range(101)]
    assert all(b >= a for a, b in zip(positions, positions[1:]))
    status = bench.run_until(T0 + 5.0 - MS)
    assert status.state == State.APPROACH
    status = bench.run_until(T0 + 5.0)
    assert status.state == State.SLIPPING          # approach ended: the stroke begins
    assert status.target == pytest.approx((0.0, 0.0, 0.0), abs=1e-9)
    bench.assert_smooth()


# --- kiss detection ------------------------------------------------------------------

@pytest.mark.parametrize('kiss,detected_in', [(-0.4, State.APPROACH), (0.5, State.SLIPPING)])
def test_kiss_detected_from_torque_and_stroke_replanned(kiss, detected_in):
    bench = Bench(kiss=kiss)
    bench.launch()
    status = bench.run_until(8.0, stop=lambda s: s.kiss_point_detected)
    assert status.kiss_point_detected
    t_detect = bench.log[-1][0]
    state_before = bench.log[-2][3].state
    assert state_before == detected_in
    # Confirmed on the 5th consecutive sample above 2 N*m; the position is that of
    # the first of them minus travel_for(2 N*m).
    first = bench.first_above_threshold()
    assert t_detect == pytest.approx(first.time + 4 * MS)
    assert status.kiss_point_position == pytest.approx(first.motor_position - TRAVEL_THRESHOLD,
                                                       abs=1e-6)
    assert status.kiss_point_position == pytest.approx(kiss, abs=0.01)
    assert status.state == State.SLIPPING
    # The stroke now ends at the clamp: detected kiss + travel_for(80 N*m).
    clamp = bench.sup.clamp_position()
    assert clamp == pytest.approx(status.kiss_point_position + TRAVEL_80, abs=1e-6)
    end = bench.sup.plan.trajectory.t_end
    assert bench.sup.target_at(end) == pytest.approx((clamp, 0.0, 0.0), abs=1e-9)
    assert bench.sup.target_at(end + 5.0) == pytest.approx((clamp, 0.0, 0.0), abs=1e-9)
    bench.run_until(end + 0.5)
    assert bench.log[-1][3].target == pytest.approx((clamp, 0.0, 0.0), abs=1e-9)
    bench.assert_smooth()


def test_kiss_detection_needs_consecutive_samples_above_the_threshold():
    # The torque blips above 2 N*m for 4 samples (too few), then for 5 from t = 6.0 s.
    def torque(t):
        ms = int(round(t / MS))
        return 3.0 if 5600 <= ms < 5604 or ms >= 6000 else 1.9

    bench = Bench(torque=torque)
    bench.launch()
    status = bench.run_until(6.003)
    assert status.state == State.SLIPPING and not status.kiss_point_detected
    p_first = bench.sup.target_at(6.0)[0]            # measured = target on this bench
    status = bench.run_until(6.004)
    assert status.kiss_point_detected
    assert status.kiss_point_position == pytest.approx(p_first - TRAVEL_THRESHOLD, abs=1e-6)
    bench.assert_smooth()


def test_kiss_detection_uses_the_output_shaft_torque_as_well():
    bench = Bench(kiss=0.0)
    bench.launch()
    synthetic = bench.measurement

    def output_sensor_only(t):
        # Only the output-shaft sensor sees the clutch torque, with a negative sign.
        m = synthetic(t)
        return Measurement(t, m.motor_position, 18.0, 8.0, 0.0, -m.output_torque)

    bench.measurement = output_sensor_only
    status = bench.run_until(8.0, stop=lambda s: s.kiss_point_detected)
    assert status.kiss_point_detected
    assert status.kiss_point_position == pytest.approx(0.0, abs=0.01)


def test_position_alone_never_detects_the_kiss_point():
    # The target passes the nominal kiss point, but no torque is measured.
    bench = Bench(torque=lambda t: 0.0)
    bench.launch()
    status = bench.run_until(T0 + 5.0 + 0.999)
    assert status.state == State.SLIPPING
    # Well past the nominal kiss point, up to the search overtravel (1 rad).
    assert status.target[0] > 0.99
    assert not any(s.kiss_point_detected for _, _, _, s in bench.log)


# --- slipping, engaged ----------------------------------------------------------------

def test_engaged_only_after_the_slip_dwell():
    bench = Bench(kiss=0.0)
    bench.launch()
    bench.run_until(8.0, stop=lambda s: s.kiss_point_detected)
    assert bench.sup.state == State.SLIPPING
    bench.run_until(6.0)
    bench.slip = 0.4                       # below 0.5 rad/s from 6.001 s
    bench.run_until(6.201)
    bench.slip = 0.6                       # one sample above: the dwell restarts
    bench.run_until(6.202)
    bench.slip = -0.3                      # |slip| below again from 6.203 s
    bench.run_until(7.0, stop=lambda s: s.state == State.ENGAGED)
    assert_at(bench.first_time(lambda s: s.state == State.ENGAGED), 6.203 + 0.3)
    assert 'engaged' in bench.log[-1][3].detail
    # ENGAGED holds the clamp.
    clamp = bench.sup.clamp_position()
    status = bench.run_until(9.0)
    assert status.state == State.ENGAGED
    assert status.target == pytest.approx((clamp, 0.0, 0.0), abs=1e-9)
    bench.assert_smooth()


def test_no_engaged_before_the_kiss_point_even_without_slip():
    bench = Bench(kiss=0.5)
    bench.slip = 0.0
    bench.launch()
    status = bench.run_until(8.0, stop=lambda s: s.kiss_point_detected)
    assert status.kiss_point_detected and status.state == State.SLIPPING
    t_kiss = bench.log[-1][0]
    assert t_kiss > T0 + 5.0                           # well into the stroke
    assert all(s.state != State.ENGAGED for _, _, _, s in bench.log)
    bench.run_until(8.0, stop=lambda s: s.state == State.ENGAGED)
    assert_at(bench.log[-1][0], t_kiss + 0.3)


# --- disengage, hold ------------------------------------------------------------------

def test_disengage_releases_to_home_from_engaged():
    bench = Bench(kiss=0.0)
    bench.slip = 0.0
    bench.launch()
    bench.run_until(9.0, stop=lambda s: s.state == State.ENGAGED)
    bench.run_until(8.0)
    accepted, _ = bench.command(Command.DISENGAGE)
    assert accepted and bench.sup.state == State.RELEASING
    assert bench.sup.target_at(9.0) == pytest.approx((HOME, 0.0, 0.0), abs=1e-9)
    status = bench.run_until(8.999)
    assert status.state == State.RELEASING
    status = bench.run_until(9.0)
    assert status.state == State.DISENGAGED
    assert status.target == pytest.approx((HOME, 0.0, 0.0), abs=1e-9)
    bench.assert_smooth()


def test_disengage_mid_stroke_is_smooth():
    bench = Bench(kiss=0.0)
    bench.launch()
    bench.run_until(T0 + 5.4)                  # moving fast along the stroke
    p, v, a = bench.sup.target_at(bench.t)
    assert v > 1.0
    bench.command(Command.DISENGAGE)
    status = bench.run_until(T0 + 6.4)
    assert status.state == State.DISENGAGED
    assert status.target == pytest.approx((HOME, 0.0, 0.0), abs=1e-9)
    bench.assert_smooth()


@pytest.mark.parametrize('t_hold', [T0 + 2.0, T0 + 5.5])    # mid-approach, mid-stroke
def test_hold_brings_the_target_to_rest_and_keeps_it(t_hold):
    bench = Bench(kiss=0.0)
    bench.launch()
    bench.run_until(t_hold)
    p, v, a = bench.sup.target_at(t_hold)
    assert v > 0.1
    accepted, detail = bench.command(Command.HOLD)
    assert accepted and bench.sup.state == State.HOLDING and 'holding' in detail
    stop = p + 0.5 * v * 0.2                    # p + v hold_time / 2
    assert bench.sup.target_at(t_hold + 0.2) == pytest.approx((stop, 0.0, 0.0), abs=1e-9)
    status = bench.run_until(t_hold + 3.0)
    assert status.state == State.HOLDING
    held = [s for t, _, _, s in bench.log if t >= t_hold + 0.2]
    assert len(held) > 2500
    for s in held:
        assert s.state == State.HOLDING
        assert s.target == pytest.approx((stop, 0.0, 0.0), abs=1e-9)
    bench.assert_smooth()


def test_relaunch_in_contact_goes_to_the_new_clamp():
    bench = Bench(kiss=0.2)
    bench.launch()
    bench.run_until(8.0, stop=lambda s: s.kiss_point_detected)
    bench.run_until(bench.t + 0.1)
    kiss = bench.sup.kiss_position
    accepted, _ = bench.command(Command.LAUNCH, 40.0, 0.5)
    assert accepted and bench.sup.state == State.SLIPPING
    assert bench.sup.kiss_detected and bench.sup.kiss_position == kiss
    t_end = bench.t + 0.5
    # travel_for(40 N*m) = 0.884166 + (40 - 19.38) / 38.76 * 0.895361 = 1.360491 rad
    clamp = kiss + 1.360491
    assert bench.sup.target_at(t_end) == pytest.approx((clamp, 0.0, 0.0), abs=1e-5)
    bench.run_until(t_end + 0.5)
    bench.assert_smooth()


# --- faults -------------------------------------------------------------------------

def test_stale_sensors_latch_a_fault():
    bench = Bench()
    bench.launch()
    bench.run_until(1.0)
    sup = bench.sup
    timeout = sup.config.sensor_timeout
    assert not sup.check_stale(1.0 + timeout - 1e-3)    # just inside the timeout: fine
    assert sup.state == State.APPROACH
    late = 1.0 + timeout + 1e-3
    before = sup.target_at(late)
    assert sup.check_stale(late)                        # just beyond it
    assert sup.state == State.FAULT and sup.fault == Fault.STALE_SENSORS
    assert sup.target_at(late) == pytest.approx(before, abs=1e-9)     # no jump
    status = sup.status(late)
    assert status.fault_code == 1 and 'STALE' in status.detail
    assert f'timeout {1e3 * timeout:.0f} ms' in status.detail
    assert sup.target_at(late + 1.0) == pytest.approx((HOME, 0.0, 0.0), abs=1e-9)


def test_the_sensors_source_names_the_cause_of_a_stale_sensor_fault():
    # The bridge's report arrives after the supervisor's own watchdog latched the symptom.
    bench = Bench()
    bench.launch()
    bench.run_until(1.0)
    sup = bench.sup
    late = sup.last_measurement.time + sup.config.sensor_timeout + 1e-3
    assert sup.check_stale(late)
    target = sup.target_at(late + 0.5)
    why = '/clutch/can_bridge: no valid encoder frame for 0.021 s (receive_timeout 0.02 s)'
    assert sup.explain_stale(late + 0.005, why)
    assert sup.state == State.FAULT and sup.fault == Fault.EXTERNAL
    status = sup.status(late + 0.005)
    assert status.fault_code == int(Fault.EXTERNAL)
    assert status.detail.startswith(f'FAULT EXTERNAL: {why}; latched first as STALE_SENSORS: '
                                    'joint_states')
    assert sup.fault_detail == status.detail
    assert sup.target_at(late + 0.5) == pytest.approx(target, abs=1e-12)   # the release runs on
    assert not sup.explain_stale(late + 0.006, 'another report')      # once only
    accepted, _ = sup.command(Command.RESET, t=late + 1.0)
    assert accepted and sup.fault == Fault.NONE


@pytest.mark.parametrize('case', ['too late', 'other fault', 'no fault'])
def test_a_report_explains_only_a_recent_stale_sensor_fault(case):
    bench = Bench()
    bench.launch()
    bench.run_until(1.0)
    sup = bench.sup
    late = sup.last_measurement.time + sup.config.sensor_timeout + 1e-3
    if case == 'other fault':
        sup.report_fault(late, 'bus-off')
    elif case == 'too late':
        sup.check_stale(late)
    before = (snapshot(sup), sup.detail, sup.fault_detail)
    t = late + sup.config.sensor_timeout + 1e-3 if case == 'too late' else late + 1e-3
    assert not sup.explain_stale(t, '/clutch/can_bridge: no valid encoder frame')
    assert (snapshot(sup), sup.detail, sup.fault_detail) == before


def test_after_a_reset_the_sensors_get_the_timeout_from_the_reset():
    # the bridge was reactivated a moment before the RESET: its first sample is on the way
    bench = Bench()
    bench.launch()
    bench.run_until(1.0)
    sup = bench.sup
    timeout = sup.config.sensor_timeout
    last = sup.last_measurement.time
    assert sup.check_stale(last + timeout + 1e-3)
    reset = last + 5.0
    accepted, _ = sup.command(Command.RESET, t=reset)
    assert accepted and sup.state == State.RELEASING
    assert not sup.check_stale(reset + timeout - 1e-3)
    assert sup.state == State.RELEASING
    assert sup.check_stale(reset + timeout + 1e-3)        # still none: stale again
    assert 'joint_states 5101 ms old' in sup.detail


@pytest.mark.parametrize('lookahead', [0.01, 0.005])
def test_stale_sensors_latch_one_check_period_ahead(lookahead):
    # The node's watchdog checks every `lookahead`: the FAULT comes within the timeout.
    bench = Bench()
    bench.launch()
    bench.run_until(1.0)
    sup = bench.sup
    timeout = sup.config.sensor_timeout
    last = sup.last_measurement.time
    assert not sup.check_stale(last + timeout - lookahead - 1e-4, lookahead)
    assert sup.state == State.APPROACH
    assert sup.check_stale(last + timeout - lookahead + 1e-4, lookahead)
    assert sup.fault == Fault.STALE_SENSORS
    assert f'acts {1e3 * lookahead:.0f} ms ahead' in sup.status(last + timeout).detail


@pytest.mark.parametrize('lookahead', [math.nan, -1.0, math.inf, 0.0])
def test_a_nonsense_lookahead_means_none(lookahead):
    # NaN, inf or negative: no lookahead, the plain timeout
    bench = Bench()
    bench.launch()
    bench.run_until(1.0)
    sup = bench.sup
    last = sup.last_measurement.time
    timeout = sup.config.sensor_timeout
    assert not sup.check_stale(last + timeout - 1e-4, lookahead)
    assert sup.check_stale(last + timeout + 1e-4, lookahead)


def test_stale_measurement_passed_to_step_latches_a_fault():
    bench = Bench()
    bench.launch()
    bench.run_until(1.0)
    timeout = bench.sup.config.sensor_timeout
    position = bench.sup.target_at(1.0)[0]
    status = bench.sup.step(Measurement(1.0, position), t=1.0 + timeout - 1e-3)
    assert status.state == State.APPROACH
    status = bench.sup.step(Measurement(1.0, position), t=1.0 + timeout + 1e-3)
    assert status.state == State.FAULT and status.fault_code == int(Fault.STALE_SENSORS)


@pytest.mark.parametrize('field', ['time', 'motor_position', 'input_speed', 'output_speed',
                                   'input_torque', 'output_torque'])
@pytest.mark.parametrize('bad', [math.nan, math.inf])
def test_non_finite_measurement_latches_a_fault(field, bad):
    bench = Bench()
    bench.launch()
    bench.run_until(1.0)
    values = {'time': 1.001, 'motor_position': bench.sup.target_at(1.001)[0]}
    values[field] = bad
    status = bench.sup.step(Measurement(**values), t=1.001)
    assert status.state == State.FAULT
    assert status.fault_code == int(Fault.NON_FINITE_MEASUREMENT)
    assert all(math.isfinite(x) for x in status.target)
    assert bench.sup.target_at(2.001) == pytest.approx((HOME, 0.0, 0.0), abs=1e-9)


def test_nan_stamp_without_explicit_time_still_goes_home():
    sup = Supervisor()
    sup.step(Measurement(0.5, HOME))
    status = sup.step(Measurement(math.nan, HOME))
    assert status.state == State.FAULT
    assert sup.target_at(5.0) == pytest.approx((HOME, 0.0, 0.0))
    assert sup.status(5.0).motor_off


def test_kiss_not_found_faults_at_the_end_of_the_stroke():
    bench = Bench(torque=lambda t: 0.0)
    bench.launch()
    # The approach ends at 5.5 s; the search stroke of 1 s ends at 6.5 s.
    status = bench.run_until(6.499)
    assert status.state == State.SLIPPING
    status = bench.run_until(6.5)
    assert status.state == State.FAULT
    assert status.fault_code == int(Fault.KISS_NOT_FOUND)
    assert 'KISS_NOT_FOUND' in status.detail
    status = bench.run_until(7.5)
    assert status.target == pytest.approx((HOME, 0.0, 0.0), abs=1e-9)
    assert status.motor_off
    bench.assert_smooth()


def test_kiss_search_stays_within_the_overtravel():
    bench = Bench(torque=lambda t: 0.0)
    bench.launch()
    status = bench.run_until(8.0, stop=lambda s: s.state == State.FAULT)
    assert status.fault_code == int(Fault.KISS_NOT_FOUND)
    # 'no torque above 2 N*m within 1 rad past the nominal kiss point': the target
    # should not have gone further than 0 + 1 rad without contact.
    reached = max(s.target[0] for _, _, _, s in bench.log)
    assert reached <= 1.0 + 1e-9


def test_tracking_fault_after_the_fault_time():
    bench = Bench(kiss=0.0)
    bench.launch()
    bench.run_until(2.0)
    bench.offset = -1.6                    # error = target - measured = 1.6 > 1.5 rad
    bench.run_until(2.4)
    bench.offset = 0.0                     # 0.4 s only: no fault, the timer restarts
    status = bench.run_until(2.5)
    assert status.state == State.APPROACH
    bench.offset = 1.6                     # error -1.6 from t = 2.501 s
    status = bench.run_until(4.0, stop=lambda s: s.state == State.FAULT)
    assert status.fault_code == int(Fault.TRACKING)
    assert 'TRACKING' in status.detail
    assert_at(bench.first_time(lambda s: s.state == State.FAULT), 2.501 + 0.5)
    assert abs(status.position_error) > 1.5
    bench.assert_smooth()


def test_fault_mid_stroke_goes_home_and_motor_off_only_when_open():
    bench = Bench(kiss=0.0)
    bench.launch()
    bench.run_until(T0 + 5.5)
    bench.sup.report_fault(bench.t, 'amplifier lost')
    assert bench.sup.state == State.FAULT and bench.sup.fault == Fault.EXTERNAL
    t_fault = bench.t
    status = bench.run_until(t_fault + 0.999)
    assert status.state == State.FAULT
    assert not any(s.motor_off for _, _, _, s in bench.log if s.state == State.FAULT)
    # Home reached at t_fault + release_time, but a torque sensor still reads 5 N*m.
    bench.torque = lambda t: 5.0
    status = bench.run_until(t_fault + 1.2)
    assert status.target == pytest.approx((HOME, 0.0, 0.0), abs=1e-9)
    assert not status.motor_off
    bench.torque = lambda t: 0.5           # below open_torque = 1 N*m
    status = bench.run_until(t_fault + 1.3)
    assert status.motor_off
    assert status.state == State.FAULT     # latched
    bench.assert_smooth()


def test_commands_while_faulted_and_reset():
    bench = Bench()
    bench.launch()
    bench.run_until(1.0)
    bench.sup.report_fault(1.0, 'test')
    bench.run_until(2.5)
    for code in (Command.LAUNCH, Command.DISENGAGE, Command.HOLD):
        before = snapshot(bench.sup)
        accepted, detail = bench.command(code)
        assert not accepted and detail.startswith('rejected')
        assert snapshot(bench.sup) == before
        assert bench.sup.state == State.FAULT
    accepted, detail = bench.command(Command.RESET)
    assert accepted and 'reset' in detail
    assert bench.sup.state == State.RELEASING and bench.sup.fault == Fault.NONE
    status = bench.run_until(3.5)
    assert status.state == State.DISENGAGED and status.fault_code == 0
    assert status.target == pytest.approx((HOME, 0.0, 0.0), abs=1e-9)
    assert not status.motor_off
    accepted, _ = bench.command(Command.LAUNCH)
    assert accepted and bench.sup.state == State.APPROACH


def test_reset_without_fault_changes_nothing():
    bench = Bench()
    bench.launch()
    bench.run_until(1.0)
    before = snapshot(bench.sup)
    accepted, detail = bench.command(Command.RESET)
    assert accepted and 'no fault' in detail
    assert snapshot(bench.sup) == before


# --- invalid commands --------------------------------------------------------------------

@pytest.mark.parametrize('args', [
    (7, 80.0, 1.0), (-1, 80.0, 1.0), ('launch', 80.0, 1.0), (None, 80.0, 1.0),
    (math.nan, 80.0, 1.0),
    (Command.LAUNCH, math.nan, 1.0), (Command.LAUNCH, math.inf, 1.0),
    (Command.LAUNCH, 80.0, math.inf), (Command.LAUNCH, 80.0, math.nan),
    (Command.LAUNCH, 'eighty', 1.0), (Command.LAUNCH, 80.0, None),
    (Command.LAUNCH, 120.1, 1.0),          # above the capacity min(120, 258.4)
    (Command.LAUNCH, 80.0, 0.09),          # below min_engage_time 0.1 s
    (Command.LAUNCH, 80.0, 10.5),          # above max_engage_time 10 s
])
def test_invalid_commands_are_rejected_and_change_nothing(args):
    bench = Bench()
    bench.launch(40.0, 2.0)
    bench.run_until(2.0)                   # mid-approach: a moving target
    before = snapshot(bench.sup)
    count = bench.sup.command_count
    accepted, detail = bench.sup.command(*args, t=bench.t)
    assert not accepted
    assert detail.startswith('rejected: ') and len(detail) > len('rejected: ')
    assert snapshot(bench.sup) == before
    assert bench.sup.target_torque == 40.0 and bench.sup.engage_time == 2.0
    status = bench.sup.status()
    assert status.command_count == count + 1
    assert not status.command_accepted
    assert status.detail == detail


def test_infinite_command_code_is_rejected():
    sup = Supervisor()
    accepted, detail = sup.command(math.inf, t=0.0)
    assert not accepted and 'unknown command code' in detail


def test_hold_when_disengaged_is_rejected():
    sup = Supervisor()
    before = snapshot(sup)
    accepted, detail = sup.command(Command.HOLD, t=0.0)
    assert not accepted and 'DISENGAGED' in detail
    assert snapshot(sup) == before


def test_capacity_is_the_smaller_of_the_config_and_the_table():
    # max_target_torque 300 N*m is above the table's 0.0323 * 8000 = 258.4 N*m.
    sup = Supervisor(config=SupervisorConfig(max_target_torque=300.0))
    assert sup.capacity == pytest.approx(258.4)
    assert not sup.command(Command.LAUNCH, 258.5, 1.0, t=0.0)[0]
    assert sup.command(Command.LAUNCH, 258.3, 1.0, t=0.0)[0]
    sup = Supervisor()
    assert sup.command(Command.LAUNCH, 120.0, 10.0, t=0.0)[0]         # the edges accepted
    assert sup.command(Command.LAUNCH, 120.0, 0.1, t=0.0)[0]


@pytest.mark.parametrize('torque,engage_time', [(0.0, 0.0), (-5.0, -1.0), (0.0, 2.0),
                                                (50.0, 0.0)])
def test_non_positive_values_take_the_defaults(torque, engage_time):
    sup = Supervisor()
    accepted, _ = sup.command(Command.LAUNCH, torque, engage_time, t=0.0)
    assert accepted
    assert sup.target_torque == (torque if torque > 0.0 else 80.0)
    assert sup.engage_time == (engage_time if engage_time > 0.0 else 1.0)
    if torque <= 0.0:
        assert sup.clamp_position() == pytest.approx(0.0 + TRAVEL_80, abs=1e-6)


def test_command_count_and_accepted_flag():
    sup = Supervisor()
    sequence = [(Command.HOLD, False), (Command.LAUNCH, True), (7, False),
                (Command.HOLD, True), (Command.RESET, True), (Command.DISENGAGE, True),
                (Command.DISENGAGE, True)]
    for n, (code, expected) in enumerate(sequence, start=1):
        accepted, _ = sup.command(code, t=0.1 * n)
        assert accepted is expected
        status = sup.step(Measurement(0.1 * n, sup.target_at(0.1 * n)[0]))
        assert status.command_count == n
        assert status.command_accepted is expected


# --- closed loop: plant, controller, supervisor -----------------------------------------

def run_launch(engine_speed, duration):
    """LAUNCH at 0.2 s with the default torque; return (states, last status)."""
    plant = ClutchPlant(PARAMS)
    plant.reset(engine_speed=engine_speed)
    ctl = SlidingModeController(PARAMS)
    sup = Supervisor(PARAMS)
    dt = PARAMS.sensors.sample_period
    states = []
    status = None
    for k in range(1, int(round(duration / dt)) + 1):
        t = k * dt
        s = plant.last.sensed
        if k == 200:
            assert sup.command(Command.LAUNCH, 0.0, 0.0, t)[0]
        status = sup.step(Measurement(s.time, s.motor_position, s.input_speed, s.output_speed,
                                      s.input_torque, s.output_torque), t)
        if not states or states[-1] != status.state:
            states.append(status.state)
        if status.state == State.ENGAGED:
            break
        voltage = 0.0 if status.motor_off else ctl.step(
            t, s.motor_position, s.motor_velocity, s.time, status.target).voltage
        plant.step(voltage, dt)
    return states, status


def test_closed_loop_forward_launch_engages():
    states, status = run_launch(None, 10.0)
    assert states == [State.DISENGAGED, State.APPROACH, State.SLIPPING, State.ENGAGED]
    assert status.kiss_point_detected
    assert abs(status.kiss_point_position - 0.0) < 0.1       # the plant's kiss: 0 rad
    assert status.fault_code == 0


def test_closed_loop_reversed_engine_never_engages():
    states, status = run_launch(-18.0, 10.0)
    assert State.ENGAGED not in states
    assert State.SLIPPING in states
    assert status.state != State.ENGAGED


@pytest.mark.parametrize('after', [0.05, 0.2, 0.5, 0.7, 0.95, 1.2])
def test_a_launch_while_releasing_plans_within_the_travel_and_without_a_jump(after):
    # Found by the soak: a LAUNCH 0.5 s into a release planned one quintic from -5 rad/s
    # over the 5 s approach; the target swung 3.7 rad below home into the end stop and the
    # tracking error latched FAULT TRACKING. Now a smooth stop first, then the approach.
    bench = Bench()
    bench.launch()
    bench.slip = 0.0                            # synchronizes once clamped
    bench.run_until(T0 + 8.0, stop=lambda s: s.state == State.ENGAGED)
    assert bench.sup.state == State.ENGAGED
    bench.command(Command.DISENGAGE)
    bench.run_until(bench.t + after)
    released = bench.sup.state
    p, v, _ = bench.sup.target_at(bench.t)
    bench.command(Command.LAUNCH, 0.0, 1.21)     # checks: no jump at the re-plan
    assert bench.sup.state == State.APPROACH, released
    cfg = bench.sup.config
    t = np.arange(bench.t, bench.sup.plan.trajectory.t_end + 0.5, 1e-3)
    path = np.array([bench.sup.target_at(x) for x in t])
    # Within home (10 mrad: the smooth stop's last dip, far from the end stop 0.9 rad
    # beyond) and no further out than a HOLD's stop would go.
    low = cfg.home - 0.01
    assert path[:, 0].min() >= low, f'{path[:, 0].min()} below home {cfg.home} (v {v})'
    reach = 0.5 * abs(v) * cfg.hold_time
    assert path[:, 0].max() <= max(p, cfg.kiss_position_nominal) + reach + 1e-9
    assert path[-1, 0] == pytest.approx(cfg.kiss_position_nominal)
    assert np.all(np.isfinite(path))
    # No faster than the nominal approach once the smooth stop is over (when moving away).
    span = bench.sup.plan.trajectory.t_end - bench.t
    assert span <= cfg.hold_time + cfg.approach_time + 1e-9
    bench.run_until(bench.sup.plan.trajectory.t_end + 3.0,
                    stop=lambda s: s.state == State.ENGAGED)
    assert bench.sup.state == State.ENGAGED


@pytest.mark.parametrize('mode', ['position', 'torque'])
def test_a_supervisor_started_with_the_clutch_closed_releases_from_where_the_motor_is(mode):
    # Found by hand: a supervisor restarted after kill -9 while ENGAGED commanded home
    # in one step; the motor jumped 5 rad and TRACKING latched.
    from clutch_actuator.core.tcu import TcuConfig
    sup = Supervisor(tcu=TcuConfig(mode=mode))
    status = sup.step(Measurement(10.0, 2.1, engine_torque=0.0))
    assert status.state == State.RELEASING and 'started with the motor at 2.100' in status.detail
    assert status.target[0] == pytest.approx(2.1)          # no step in the target
    duration = sup.tcu.release_time if mode == 'torque' else sup.config.release_time
    t = 10.0
    while t < 10.0 + duration + 0.01:
        t += 1e-3
        status = sup.step(Measurement(t, sup.target_at(t)[0], engine_torque=0.0))
    assert status.state == State.DISENGAGED and status.target[0] == sup.config.home


def test_a_supervisor_started_near_home_stays_disengaged():
    sup = Supervisor()
    status = sup.step(Measurement(0.0, sup.config.home + 0.2))
    assert status.state == State.DISENGAGED
