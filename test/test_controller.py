# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The integral sliding-mode controller, eqs (30)-(35), stepped with made-up time (no ROS).

Hand-computed values use the default parameter set (``params.py``):
J_m = 2.5e-4 kg*m^2, R_m = 1.2 ohm, k_t = k_m = 0.25, b_m = 1e-3, b_a = 0.4,
T_fm,max = 0.045 N*m (breakaway), T_fa,max = 1.1 N*m (breakaway),
N_g = 2 pi 0.017 / (0.005 tan 30 deg) = 37.0015, gamma_2 = 2 0.085 tan 14 deg =
0.0423858 m, gamma_1min = 0.27 0.085 = 0.02295 m, margins 0.2, and the default
gains K_P = 50, K_I = 600, K_v = 0.3, Phi = 20.
"""

import math

from clutch_actuator.core.controller import bounds_from_params, ControllerGains, sat
from clutch_actuator.core.controller import SlidingModeController
from clutch_actuator.core.errors import ParameterError
from clutch_actuator.core.params import ModelParams
from clutch_actuator.core.plant import ClutchPlant
import numpy as np
from plant_helpers import launch_trajectory
import pytest

COUNT = 1.0 / 145.0                     # one encoder count [rad]
R_KT = 1.2 / 0.25                       # R_m / k_t = 4.8 ohm*A/(N*m)
N_G = 2.0 * math.pi * 0.017 / (0.005 * math.tan(math.radians(30.0)))   # 37.0015
GAMMA2 = 2.0 * 0.085 * math.tan(math.radians(14.0))                     # 0.0423858 m
GAMMA1_MIN = 0.27 * 0.085                                               # 0.02295 m
# (31) times (1 + 0.2):
P1_BAR = 1.2 * 2.5e-4 * R_KT                                  # 1.2 * 1.2e-3 = 1.44e-3
P2_BAR = 1.2 * R_KT * (0.25 * 0.25 / 1.2 + 1e-3 + 0.4 / N_G ** 2)
# = 1.2 * 4.8 * (0.0520833 + 0.001 + 0.00029216) = 1.2 * 0.2562024 = 0.3074428
P3_BAR = 1.2 * (R_KT * 0.045 + R_KT / N_G * 1.1)
# = 1.2 * (0.216 + 0.1426969) = 1.2 * 0.3586969 = 0.4304363
P4_GAIN = 1.2 * R_KT / N_G * (GAMMA2 - GAMMA1_MIN)
# = 1.2 * 0.1297245 * 0.0194358 = 3.02555e-3 V/N
RAD_PER_M = N_G / GAMMA2               # motor angle per metre of stroke: 872.97 rad/m


def test_hand_constants():
    # The arithmetic written out above, so the later tests rest on checked numbers.
    assert N_G == pytest.approx(37.0015, rel=1e-5)
    assert GAMMA2 == pytest.approx(0.0423858, rel=1e-5)
    assert P1_BAR == pytest.approx(1.44e-3, rel=1e-12)
    assert P2_BAR == pytest.approx(0.3074428, rel=1e-6)
    assert P3_BAR == pytest.approx(0.4304363, rel=1e-6)
    assert P4_GAIN == pytest.approx(3.02555e-3, rel=1e-5)
    assert RAD_PER_M == pytest.approx(872.970, rel=1e-5)


# --- eq. (35) ---------------------------------------------------------------

@pytest.mark.parametrize('x,expected', [
    (0.0, 0.0), (0.25, 0.25), (-0.75, -0.75),    # inside the layer: z / Phi itself
    (1.0, 1.0), (-1.0, -1.0),                    # on the edge both branches agree
    (1.5, 1.0), (-3.0, -1.0), (1e9, 1.0),        # outside: sgn(z / Phi)
])
def test_sat_eq_35(x, expected):
    assert sat(x) == expected


# --- Assumption 3 bounds from (31) ------------------------------------------

def test_bounds_p1_p3_from_default_params():
    b = bounds_from_params(ModelParams(), ControllerGains())
    assert b.p1 == pytest.approx(P1_BAR, rel=1e-9)
    assert b.p2 == pytest.approx(P2_BAR, rel=1e-9)
    assert b.p3 == pytest.approx(P3_BAR, rel=1e-9)
    assert b.p4_gain == pytest.approx(P4_GAIN, rel=1e-9)


def test_bounds_scale_with_their_own_margin():
    # Margin 0 gives the bare P_i of (31); margin 1 doubles only that bound.
    gains = ControllerGains(margin_inertia=0.0, margin_viscous=1.0, margin_friction=0.0,
                            margin_load=0.0)
    b = bounds_from_params(ModelParams(), gains)
    assert b.p1 == pytest.approx(2.5e-4 * R_KT)                 # 1.2e-3
    assert b.p2 == pytest.approx(P2_BAR / 1.2 * 2.0)            # 0.5124048
    assert b.p3 == pytest.approx(P3_BAR / 1.2)                  # 0.3586969
    assert b.p4_gain == pytest.approx(P4_GAIN / 1.2)


def test_p4_bar_zero_before_the_kiss_point_then_following_the_force_table():
    b = bounds_from_params(ModelParams(), ControllerGains())
    for theta in (-3.0, -0.5, -1e-9, 0.0):
        assert b.p4(theta) == 0.0
    # x_p = theta_m gamma_2 / N_g; F_n from the table (0, 600, 1800, 3600, 8000) N at
    # (0, 1, 2, 3, 4.5) mm, continued with the last slope (4400 N / 1.5 mm).
    cases = [(0.5e-3, 300.0), (1e-3, 600.0), (2.5e-3, 2700.0), (4.5e-3, 8000.0),
             (5.5e-3, 8000.0 + 4400.0 / 1.5)]
    for x_p, f_n in cases:
        assert b.p4(x_p * RAD_PER_M) == pytest.approx(P4_GAIN * f_n, rel=1e-9)
    # 1 mm: 3.02555e-3 * 600 = 1.8153 V
    assert b.p4(1e-3 * RAD_PER_M) == pytest.approx(1.8153, rel=1e-4)
    thetas = np.linspace(0.0, 6.0, 61)
    values = [b.p4(th) for th in thetas]
    assert all(v1 > v0 for v0, v1 in zip(values, values[1:]))


# --- one step of (32) by hand -----------------------------------------------

def no_filter():
    return SlidingModeController(ModelParams(), ControllerGains(velocity_filter=0.0))


def test_one_step_inside_the_boundary_layer():
    ctl = no_filter()
    # First update: the period is the nominal sample period, 1 ms.
    out = ctl.step(t=0.001, position=-3.0, velocity=1.0, measured_at=0.001,
                   target=(-2.99, 2.0, 10.0))
    # e = 0.01, de = 2 - 1 = 1, int e = 0.01 * 0.001 = 1e-5
    # z = 1 + 50 * 0.01 + 600 * 1e-5 = 1.506, sat(1.506 / 20) = 0.0753
    # V = 0.3 * 1.506 + 1.44e-3 (10 + 50 * 1 + 600 * 0.01)
    #     + (0.3074428 * |1| + 0.4304363 + 0) * 0.0753
    #   = 0.4518 + 0.09504 + 0.0555623 = 0.6024023 V
    assert out.error == pytest.approx(0.01)
    assert out.sliding_surface == pytest.approx(1.506)
    assert out.voltage == pytest.approx(0.6024023, abs=1e-6)
    assert out.voltage == pytest.approx(
        0.3 * 1.506 + P1_BAR * 66.0 + (P2_BAR + P3_BAR) * 0.0753, rel=1e-12)
    assert out.saturated is False
    assert out.reference == -2.99
    assert out.position == -3.0
    assert out.period == pytest.approx(0.001)
    assert out.fault == ''
    assert ctl.integral == pytest.approx(1e-5)
    assert ctl.last is out


def test_one_step_outside_the_boundary_layer():
    ctl = no_filter()
    out = ctl.step(0.001, -3.0, 2.0, 0.001, (-2.95, 25.0, 0.0))
    # e = 0.05, de = 23, int e = 5e-5, z = 23 + 2.5 + 0.03 = 25.53 > Phi: sat = 1
    # V = 0.3 * 25.53 + 1.44e-3 (0 + 50 * 23 + 600 * 0.05) + 0.3074428 * 2 + 0.4304363
    #   = 7.659 + 1.6992 + 1.0453219 = 10.4035219 V (below the 12 V supply)
    assert out.sliding_surface == pytest.approx(25.53)
    assert out.voltage == pytest.approx(10.4035219, abs=1e-6)
    assert out.saturated is False


def test_one_step_past_the_kiss_point_uses_p4_bar():
    ctl = no_filter()
    theta = 0.5e-3 * RAD_PER_M          # x_p = 0.5 mm: F_n = 300 N, P4_bar = 0.907665 V
    out = ctl.step(0.001, theta, 0.0, 0.001, (theta + 0.02, 0.0, 0.0))
    # e = 0.02, de = 0, int e = 2e-5, z = 1.0 + 0.012 = 1.012, sat = 0.0506
    # V = 0.3 * 1.012 + 1.44e-3 * (600 * 0.02) + (0 + 0.4304363 + 0.907665) * 0.0506
    #   = 0.3036 + 0.01728 + 0.0677079 = 0.3885879 V
    assert out.sliding_surface == pytest.approx(1.012)
    assert out.voltage == pytest.approx(0.3885879, abs=1e-6)
    assert out.voltage == pytest.approx(
        0.3036 + P1_BAR * 12.0 + (P3_BAR + P4_GAIN * 300.0) * 0.0506, rel=1e-9)


def test_second_step_accumulates_the_integral():
    ctl = no_filter()
    ctl.step(0.001, -3.0, 1.0, 0.001, (-2.99, 2.0, 10.0))
    out = ctl.step(0.002, -2.999, 1.0, 0.002, (-2.99, 0.0, 0.0))
    # e = 0.009, int e = 1e-5 + 0.009 * 0.001 = 1.9e-5, de = -1
    # z = -1 + 0.45 + 0.0114 = -0.5386
    assert ctl.integral == pytest.approx(1.9e-5)
    assert out.sliding_surface == pytest.approx(-0.5386)


def test_velocity_low_pass_filter_uses_the_measured_period():
    # tau = 6 ms; the first sample initialises the filter, then
    # w += dt / (tau + dt) (w_meas - w). With e = 0 and zero target speed, z = -w.
    ctl = SlidingModeController()
    ctl.step(0.010, -3.0, 7.0, 0.010, (-3.0, 0.0, 0.0))
    out = ctl.step(0.011, -3.0, 0.0, 0.011, (-3.0, 0.0, 0.0))
    assert out.sliding_surface == pytest.approx(-(7.0 - 7.0 / 7.0))     # 1 ms: w = 6
    ctl = SlidingModeController()
    ctl.step(0.010, -3.0, 7.0, 0.010, (-3.0, 0.0, 0.0))
    out = ctl.step(0.012, -3.0, 0.0, 0.012, (-3.0, 0.0, 0.0))
    assert out.sliding_surface == pytest.approx(-(7.0 - 7.0 * 0.25))    # 2 ms: w = 5.25


# --- saturation and anti-windup ---------------------------------------------

@pytest.mark.parametrize('ref,sign', [(0.0, 1.0), (-6.0, -1.0)])
def test_voltage_saturates_at_the_supply(ref, sign):
    out = no_filter().step(0.001, -3.0, 0.0, 0.001, (ref, 0.0, 0.0))
    # |e| = 3 rad: z = 150 + ... and K_v z alone is 45 V, far above 12 V.
    assert out.voltage == sign * 12.0
    assert out.saturated is True
    assert out.fault == ''


def test_no_windup_while_saturated_toward_the_error():
    ctl = no_filter()
    for k in range(1, 11):
        out = ctl.step(k * 1e-3, -3.0, 0.0, k * 1e-3, (0.0, 0.0, 0.0))
        assert out.saturated and out.voltage == 12.0
        assert ctl.integral == 0.0                      # e = 3 > 0 and V = +12: frozen
    # Near the target the output leaves saturation and the integral runs again:
    # e = 0.001, z = 0.05 + 600 * 1e-6 = 0.0506, V ~ 0.03 V.
    out = ctl.step(0.011, -0.001, 0.0, 0.011, (0.0, 0.0, 0.0))
    assert not out.saturated
    assert ctl.integral == pytest.approx(1e-6)           # 0.001 * 1 ms
    out = ctl.step(0.012, -0.001, 0.0, 0.012, (0.0, 0.0, 0.0))
    assert ctl.integral == pytest.approx(2e-6)


def test_integrates_while_saturated_against_the_error():
    # e = +0.01 but the target speed -100 rad/s drives V to -12 V: e V < 0, so the
    # integral is not winding up and keeps integrating (0.01 * 1 ms per sample).
    ctl = no_filter()
    out = ctl.step(0.001, -3.0, 0.0, 0.001, (-2.99, -100.0, 0.0))
    assert out.saturated and out.voltage == -12.0
    assert ctl.integral == pytest.approx(1e-5)


# --- the measured period ----------------------------------------------------

def test_measured_period_drives_the_integral_and_is_reported():
    a, b = no_filter(), no_filter()
    target = (-2.99, 0.0, 0.0)                 # e = 0.01 on every sample
    a.step(0.010, -3.0, 0.0, 0.010, target)
    b.step(0.010, -3.0, 0.0, 0.010, target)
    assert a.integral == b.integral == pytest.approx(1e-5)   # first: nominal 1 ms
    out_a = a.step(0.011, -3.0, 0.0, 0.011, target)
    out_b = b.step(0.012, -3.0, 0.0, 0.012, target)          # a 2 ms gap
    assert out_a.period == pytest.approx(0.001)
    assert out_b.period == pytest.approx(0.002)
    assert a.integral - 1e-5 == pytest.approx(1e-5)           # 0.01 * 1 ms
    assert b.integral - 1e-5 == pytest.approx(2e-5)           # 0.01 * 2 ms: doubled
    # z = 0.5 + 600 * int e: 0.512 and 0.518
    assert out_a.sliding_surface == pytest.approx(0.512)
    assert out_b.sliding_surface == pytest.approx(0.518)


# --- safe outputs -------------------------------------------------------------

def test_stale_measurement_gives_zero_volts():
    ctl = SlidingModeController(gains=ControllerGains(stale_timeout=0.005))
    out = ctl.step(0.020, -3.0, 0.0, 0.014, (0.0, 0.0, 0.0))   # 6 ms old > 5 ms
    assert out.voltage == 0.0
    assert not out.saturated
    assert 'stale' in out.fault
    assert '6.0 ms' in out.fault
    out = ctl.step(0.021, -3.0, 0.0, 0.017, (-2.9, 0.0, 0.0))  # 4 ms old: fine
    assert out.fault == ''
    assert out.voltage > 0.0


def test_stale_timeout_of_the_default_gains():
    ctl = SlidingModeController()
    timeout = ctl.gains.stale_timeout
    out = ctl.step(1.0, -3.0, 0.0, 1.0 - timeout - 1e-3, (-2.9, 0.0, 0.0))
    assert out.voltage == 0.0 and 'stale' in out.fault
    out = ctl.step(1.001, -3.0, 0.0, 1.001 - timeout + 1e-3, (-2.9, 0.0, 0.0))
    assert out.fault == '' and out.voltage > 0.0


@pytest.mark.parametrize('field', ['position', 'velocity', 'measured_at', 'ref', 'ref_v',
                                   'ref_a'])
@pytest.mark.parametrize('bad', [math.nan, math.inf, -math.inf])
def test_non_finite_inputs_give_zero_volts(field, bad):
    args = {'position': -3.0, 'velocity': 0.0, 'measured_at': 0.001}
    target = {'ref': -2.5, 'ref_v': 0.0, 'ref_a': 0.0}
    (args if field in args else target)[field] = bad
    ctl = SlidingModeController()
    out = ctl.step(0.001, target=(target['ref'], target['ref_v'], target['ref_a']), **args)
    assert out.voltage == 0.0
    assert 'non-finite' in out.fault
    assert math.isnan(out.sliding_surface)


def test_no_target_gives_zero_volts():
    out = SlidingModeController().step(0.001, -3.0, 0.0, 0.001, None)
    assert out.voltage == 0.0
    assert 'no position target' in out.fault


def test_safe_output_resets_the_integral_and_the_filter():
    ctl = SlidingModeController()
    for k in range(1, 6):
        ctl.step(k * 1e-3, -3.0, 7.0, k * 1e-3, (-2.99, 0.0, 0.0))
    assert ctl.integral == pytest.approx(5e-5)               # 5 * 0.01 * 1 ms
    stale = 0.005 - ctl.gains.stale_timeout - 1e-3       # older than the timeout
    out = ctl.step(0.010, -3.0, 7.0, stale, (-2.99, 0.0, 0.0))
    assert out.voltage == 0.0 and 'stale' in out.fault
    assert ctl.integral == 0.0
    # Next good sample starts afresh: int e = 0.01 * 1 ms, filter re-initialised at the
    # measured 0 rad/s (not 7 filtered down): z = 0 + 0.5 + 600 * 1e-5 = 0.506.
    out = ctl.step(0.011, -3.0, 0.0, 0.011, (-2.99, 0.0, 0.0))
    assert ctl.integral == pytest.approx(1e-5)
    assert out.sliding_surface == pytest.approx(0.506)


def test_reset_forgets_everything():
    ctl = SlidingModeController()
    ctl.step(0.001, -3.0, 0.0, 0.001, (-2.99, 0.0, 0.0))
    ctl.reset()
    assert ctl.integral == 0.0 and ctl.velocity is None and ctl.last_time is None
    out = ctl.step(0.500, -3.0, 0.0, 0.500, (-2.99, 0.0, 0.0))
    assert out.period == pytest.approx(0.001)        # no previous update: nominal period


# --- gain validation ----------------------------------------------------------

@pytest.mark.parametrize('name,value', [
    ('k_p', math.nan), ('k_i', -1.0), ('k_v', 101.0), ('boundary_layer', 0.0),
    ('margin_inertia', -0.1), ('margin_viscous', 11.0), ('margin_friction', math.inf),
    ('margin_load', -math.inf), ('velocity_filter', 2.0), ('stale_timeout', 0.0),
    ('k_p', True), ('k_i', '600'), ('k_v', None),
])
def test_invalid_gains_raise_parameter_error(name, value):
    with pytest.raises(ParameterError) as err:
        ControllerGains(**{name: value})
    assert err.value.name == f'controller.{name}'
    assert f'controller.{name}' in str(err.value)


def test_gain_range_edges_are_accepted():
    gains = ControllerGains(k_p=0.0, k_i=1e6, velocity_filter=0.0, stale_timeout=10.0)
    assert gains.k_i == 1e6


# --- closed loop with the plant -----------------------------------------------

def run_closed_loop(target, duration, engine_speed=None):
    """Run the controller and the plant in lockstep at 1 kHz; return numpy arrays."""
    plant = ClutchPlant()
    plant.reset(engine_speed=engine_speed)
    ctl = SlidingModeController(plant.params)
    dt = plant.params.sensors.sample_period
    rows = []
    for k in range(1, int(round(duration / dt)) + 1):
        t = k * dt
        sensed = plant.last.sensed
        ref = target(t)
        out = ctl.step(t, sensed.motor_position, sensed.motor_velocity, sensed.time, ref)
        truth = plant.step(out.voltage, dt).truth
        rows.append((t, out.voltage, out.saturated,
                     math.nan if ref is None else ref[0] - truth.motor_position))
    data = np.array(rows, dtype=float)
    return {'t': data[:, 0], 'voltage': data[:, 1], 'saturated': data[:, 2] > 0.5,
            'error': data[:, 3]}


def sine_target(t):
    """theta_md = -2 + 0.8 sin(2 pi 0.5 (t - 0.1)) from t = 0.1 s (free motion, Fig. 15)."""
    if t < 0.1:
        return None
    w = 2.0 * math.pi * 0.5
    s, c = math.sin(w * (t - 0.1)), math.cos(w * (t - 0.1))
    return -2.0 + 0.8 * s, 0.8 * w * c, -0.8 * w * w * s


def test_free_motion_sine_tracking():
    run = run_closed_loop(sine_target, 4.0)
    assert np.all(run['voltage'][run['t'] < 0.1] == 0.0)      # no target yet: 0 V
    after = run['t'] > 1.0
    rms = math.sqrt(float(np.mean(run['error'][after] ** 2)))
    assert rms < 3 * COUNT
    # Starting 1 rad behind the target saturates at first, as in Fig. 15(b).
    assert run['saturated'][run['t'] < 0.3].any()
    assert np.max(np.abs(run['voltage'])) <= 12.0


def test_forward_launch_tracks_without_saturating():
    run = run_closed_loop(launch_trajectory(2.15), 8.0)
    assert not run['saturated'].any()
    assert np.max(np.abs(run['voltage'])) < 12.0
    final = run['t'] > 7.5                       # stroke ended at 6.2 s, clamp held
    assert np.max(np.abs(run['error'][final])) < 2 * COUNT


def test_reversed_launch_saturates():
    # De-energizing slip lies outside the P4 bound on purpose (Fig. 17): the same
    # trajectory drives the supply to its limit and does not reach the clamp.
    run = run_closed_loop(launch_trajectory(2.15), 8.0, engine_speed=-18.0)
    assert run['saturated'].any()
    assert abs(run['error'][-1]) > 2 * COUNT


def test_non_finite_update_time_gives_zero_volts():
    ctl = SlidingModeController(ModelParams())
    out = ctl.step(math.nan, -3.0, 0.0, 0.0, (-2.9, 0.0, 0.0))
    assert out.voltage == 0.0 and 'time' in out.fault


def test_the_watchdog_lookahead_gives_zero_volts_within_the_stale_timeout():
    ctl = SlidingModeController(ModelParams())
    timeout = ctl.gains.stale_timeout
    ctl.step(1.0, -3.0, 0.0, 1.0, (-2.9, 0.0, 0.0))
    age = 0.6 * timeout                 # fresh now, but older than the timeout at the next tick
    plain = ctl.step(1.0 + age, -3.0, 0.0, 1.0, (-2.9, 0.0, 0.0))
    assert plain.fault == '' and plain.voltage != 0.0
    ahead = ctl.step(1.0 + age, -3.0, 0.0, 1.0, (-2.9, 0.0, 0.0), lookahead=0.5 * timeout)
    assert ahead.voltage == 0.0 and 'stale' in ahead.fault
