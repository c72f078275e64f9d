# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""The plant model equation by equation, and its closed behaviours (no ROS)."""

import math

from clutch_actuator.core import dynamics as dyn
from clutch_actuator.core.errors import ParameterError
from clutch_actuator.core.params import ModelParams
from clutch_actuator.core.plant import ClutchPlant, LOCKED, OPEN, SLIPPING
import numpy as np
from plant_helpers import frictionless
import pytest


# --- single equations against hand-computed values --------------------------

@pytest.mark.parametrize('w,applied,expected', [
    (1.0, 0.0, 0.3 + 0.1 * 1.0),      # w > eps: T_c+ + b w   (erratum: not "+ b +")
    (-2.0, 0.0, -0.2 + 0.1 * -2.0),   # w < -eps: T_c- + b w
    (0.0, 0.4, 0.4),                  # stuck: friction balances the applied torque
    (0.005, -0.4, -0.4),              # inside the band, still below breakaway
    (0.0, 0.7, 0.5),                  # above breakaway: T_fs sgn(applied)
    (0.0, -0.7, -0.5),
])
def test_karnopp_friction_eq_5_and_7(w, applied, expected):
    assert dyn.karnopp(w, applied, 0.3, -0.2, 0.5, 0.1, 0.01) == pytest.approx(expected)


def test_normal_force_table_assumption_2():
    xs = np.array([0.0, 1e-3, 2e-3])
    fs = np.array([0.0, 600.0, 1800.0])
    assert dyn.normal_force(-1e-3, xs, fs) == 0.0         # before the kiss point
    assert dyn.normal_force(0.5e-3, xs, fs) == pytest.approx(300.0)
    assert dyn.normal_force(1.5e-3, xs, fs) == pytest.approx(1200.0)
    assert dyn.normal_force(3e-3, xs, fs) == pytest.approx(3000.0)  # last slope continued


def test_electrical_eq_2_and_torque_eq_4():
    # Motor blocked by a huge inertia: i -> V/R = 6/1.2 = 5 A, T_m = k_t i = 1.25 N*m.
    p = ModelParams().with_changes(**{'motor.inertia': 1.0, 'motor.friction.breakaway': 50.0})
    plant = ClutchPlant(p)
    for _ in range(20):
        truth = plant.step(6.0).truth
    assert truth.motor_current == pytest.approx(5.0, rel=1e-6)
    assert truth.motor_torque == pytest.approx(1.25, rel=1e-6)
    # After one L/R time constant from zero the current is 63.2% of its final value.
    plant.reset()
    tau = p.motor.inductance / p.motor.resistance
    truth = plant.step(6.0, dt=tau).truth
    assert truth.motor_current == pytest.approx(5.0 * (1 - math.exp(-1)), rel=2e-3)


def test_voltage_saturates_at_the_supply():
    plant = ClutchPlant()
    assert plant.step(40.0).truth.voltage == 12.0
    assert plant.step(-40.0).truth.voltage == -12.0
    assert plant.step(float('nan')).truth.voltage == 0.0


def test_current_limit():
    p = ModelParams().with_changes(**{'motor.current_limit': 3.0, 'motor.inertia': 1.0})
    plant = ClutchPlant(p)
    for _ in range(10):
        truth = plant.step(12.0).truth
    assert truth.motor_current == pytest.approx(3.0)


def test_motor_eq_3_acceleration_from_rest():
    # Free motor, no friction, no link load: J_m dw/dt = k_t i; with i held by a
    # tiny step, dw ~ k_t i dt / J_m.
    p = frictionless()
    plant = ClutchPlant(p)
    plant.reset()
    plant._s[dyn.I_M] = 4.0
    # Over 10 us the current barely changes (L/R = 0.5 ms, back-EMF ~ 0).
    dt = 1e-5
    truth = plant.step(4.0 * 1.2, dt=dt).truth
    assert truth.motor_velocity == pytest.approx(0.25 * 4.0 * dt / 2.5e-4, rel=1e-3)


def test_link_torque_eq_9_and_stroke_eq_13():
    p = ModelParams()
    plant = ClutchPlant(p)
    ng, ka = p.kinematics.conversion_ratio, p.kinematics.link_stiffness
    plant.reset(motor_position=-1.0)
    plant._s[dyn.TH_A] = -1.0 / ng - 1e-4        # a deflection of 1e-4 rad
    truth = plant.step(0.0, dt=1e-6).truth
    assert truth.link_torque == pytest.approx(ka * 1e-4, rel=0.02)
    assert truth.stroke == pytest.approx(p.gamma2 * truth.plate_angle)
    assert truth.normal_force == 0.0 and truth.phase == OPEN


def test_conversion_ratio_maps_motor_to_plate_in_free_motion():
    p = ModelParams()
    plant = ClutchPlant(p)
    for _ in range(300):
        truth = plant.step(2.0).truth
    assert -3.0 < truth.motor_position < 0.0
    # Free motion at low speed: the link barely deflects, theta_a = theta_m / N_g (39).
    assert truth.plate_angle == pytest.approx(truth.motor_position /
                                              p.kinematics.conversion_ratio, abs=2e-4)
    assert truth.normal_force == 0.0


def test_bad_step_inputs():
    plant = ClutchPlant()
    with pytest.raises(ParameterError, match="'dt'"):
        plant.step(1.0, dt=0.0)
    with pytest.raises(ParameterError, match="'dt'"):
        plant.step(1.0, dt=float('nan'))
    with pytest.raises(ParameterError, match='engine_speed'):
        plant.engine_speed_setpoint = float('inf')


# --- static equilibrium against eq. (16) ------------------------------------

def test_static_equilibrium_matches_torque_amplification_eq_16():
    # Friction off, output held: T_c / T_a settles at Upsilon = gamma1/(gamma2 - gamma1).
    p = frictionless(**{'drivetrain.disk_inertia': 1e9})
    plant = ClutchPlant(p)
    plant.reset(motor_position=0.0)
    ratios = []
    for k in range(3000):
        truth = plant.step(4.0).truth
        if k >= 2800:
            ratios.append(truth.clutch_torque / truth.link_torque)
    assert truth.phase == SLIPPING and truth.normal_force > 100.0
    upsilon = p.gamma1 / (p.gamma2 - p.gamma1)
    assert np.mean(ratios) == pytest.approx(upsilon, rel=0.02)


# --- self-locking -----------------------------------------------------------

def clamp_then_release(params):
    plant = ClutchPlant(params.with_changes(**{'drivetrain.disk_inertia': 1e9}))
    plant.reset(motor_position=0.0)
    for _ in range(1500):
        plant.step(3.0)
    clamped = plant.last.truth.normal_force
    for _ in range(3000):
        truth = plant.step(0.0).truth
    return clamped, truth


def test_releasable_design_opens_at_zero_voltage():
    clamped, truth = clamp_then_release(frictionless(springs=True))
    assert clamped > 300.0
    assert truth.normal_force == 0.0


def test_releasable_design_with_friction_mostly_opens():
    clamped, truth = clamp_then_release(ModelParams())
    assert clamped > 300.0
    assert truth.normal_force < 0.2 * clamped


def test_self_locking_design_stays_clamped_at_zero_voltage():
    # mu R_c > 2 r_p tan(alpha): 0.55 * 0.085 = 0.0468 > 0.0424.
    p = frictionless(springs=True, **{'clutch.friction_coefficient_max': 0.6,
                                      'clutch.friction_coefficient': 0.55,
                                      'allow_self_locking': True})
    clamped, truth = clamp_then_release(p)
    assert p.gamma1 > p.gamma2
    # The friction torque holds the wedge in: clamped with no motor torque.
    assert truth.normal_force > 0.5 * clamped
    assert truth.voltage == 0.0 and abs(truth.motor_torque) < 0.01


# --- stick / slip -----------------------------------------------------------

def test_locked_clutch_keeps_zero_slip_under_capacity_and_unlocks_above():
    p = ModelParams()
    plant = ClutchPlant(p)
    plant.reset(motor_position=1.5)
    plant._s[dyn.TH_A] = 1.5 / p.kinematics.conversion_ratio
    for _ in range(6000):
        sample = plant.step(6.0)
    truth = sample.truth
    assert truth.phase == LOCKED
    capacity = p.gamma1 * truth.normal_force
    for _ in range(500):
        truth = plant.step(6.0).truth
        assert truth.slip_speed == 0.0
        assert abs(truth.clutch_torque) <= capacity * 1.001
    # A speed step the capacity cannot carry: the inverter pushes 150 N*m.
    plant.engine_speed_setpoint = 200.0
    slips = [plant.step(6.0).truth.slip_speed for _ in range(200)]
    assert max(slips) > 1.0


# --- energy balance ---------------------------------------------------------

def test_energy_balance_of_an_engagement_closes_within_1_percent():
    plant = ClutchPlant()
    start = plant.energies()
    for k in range(4000):
        plant.step(4.0 if k < 2500 else 1.0)
    e = plant.energies()
    assert e['slip'] > 50.0
    work = e['engine_work'] - start['engine_work']
    balance = (e['kinetic'] - start['kinetic']) + e['slip'] + e['drag']
    assert balance == pytest.approx(work, rel=0.01)


# --- sensors ----------------------------------------------------------------

def test_encoder_quantization_and_differencing():
    p = ModelParams()
    plant = ClutchPlant(p)
    plant.reset(motor_position=0.5)
    s = plant.last.sensed
    assert s.encoder_count == math.floor(0.5 * 145) == 72
    assert s.motor_position == pytest.approx(72 / 145)
    previous = s.encoder_count
    for _ in range(300):
        sample = plant.step(5.0)
        s = sample.sensed
        assert isinstance(s.encoder_count, int)
        assert s.encoder_count == math.floor(sample.truth.motor_position * 145)
        assert s.motor_velocity == pytest.approx((s.encoder_count - previous) / 145 / 1e-3)
        assert abs(s.motor_position - sample.truth.motor_position) <= 1 / 145
        previous = s.encoder_count


def test_speed_and_torque_sensors():
    p = ModelParams()
    plant = ClutchPlant(p)
    sample = plant.step(0.0)
    assert sample.sensed.input_speed == pytest.approx(p.drivetrain.engine_speed)
    assert sample.sensed.disk_speed == sample.sensed.output_speed / p.drivetrain.gear_ratio
    assert sample.sensed.input_torque == pytest.approx(0.0, abs=1e-9)


def test_noise_is_seeded_and_deterministic():
    p = ModelParams().with_changes(**{'sensors.torque_noise': 0.5, 'sensors.speed_noise': 0.1,
                                      'sensors.seed': 7})
    runs = []
    for _ in range(2):
        plant = ClutchPlant(p)
        runs.append([plant.step(2.0).sensed for _ in range(50)])
    assert runs[0] == runs[1]
    assert len({s.input_torque for s in runs[0]}) > 40


def test_reset_restores_the_initial_state():
    plant = ClutchPlant()
    first = [plant.step(3.0).truth for _ in range(100)]
    plant.reset()
    again = [plant.step(3.0).truth for _ in range(100)]
    assert first == again


def test_engine_reverse_rotation_is_a_parameter():
    plant = ClutchPlant()
    plant.reset(engine_speed=-18.0)
    truth = plant.step(0.0).truth
    assert truth.engine_speed == pytest.approx(-18.0) and truth.slip_speed < 0.0
