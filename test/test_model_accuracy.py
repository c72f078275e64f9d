# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""The sub-stepped plant against scipy's Radau on a smooth free-motion case."""

from clutch_actuator.core.params import ModelParams
from clutch_actuator.core.plant import ClutchPlant
import numpy as np
from plant_helpers import frictionless
from scipy.integrate import solve_ivp


def free_motion_rhs(params, voltage):
    """
    Right-hand side written independently from eqs (2), (3), (6), (9).

    State [i_m, theta_m, w_m, theta_a, w_a]; viscous friction only (smooth),
    return springs on, plate in free motion (theta_a < 0: F_n = 0).
    """
    m, pl = params.motor, params.plate
    ng, ka = params.kinematics.conversion_ratio, params.kinematics.link_stiffness

    def rhs(_t, x):
        i, th_m, w_m, th_a, w_a = x
        t_a = ka * (th_m / ng - th_a)                                       # (9)
        t_rs = pl.return_spring_preload + pl.return_spring_rate * (th_a - pl.lower_stop)
        di = (voltage - m.resistance * i - m.back_emf_constant * w_m) / m.inductance  # (2)
        dw_m = (m.torque_constant * i - m.friction.viscous * w_m - t_a / ng) / m.inertia  # (3)
        dw_a = (t_a - t_rs - pl.friction.viscous * w_a) / pl.inertia       # (6)
        return [di, w_m, dw_m, w_a, dw_a]
    return rhs


def test_free_motion_agrees_with_radau_within_1_percent():
    base = frictionless(springs=True)
    params = base.with_changes(**{'motor.friction.viscous': 2e-3,
                                  'plate.friction.viscous': 0.4})
    plant = ClutchPlant(params)
    plant.reset(motor_position=-3.0)
    dt, n = 1e-3, 600
    t = np.arange(n) * dt
    volts = 2.5 * np.sin(2 * np.pi * 1.5 * t)
    x = np.array([0.0, -3.0, 0.0, -3.0 / params.kinematics.conversion_ratio, 0.0])
    ref, sim = [], []
    for k in range(n):
        sol = solve_ivp(free_motion_rhs(params, volts[k]), (0.0, dt), x, method='Radau',
                        rtol=1e-10, atol=1e-12)
        x = sol.y[:, -1]
        ref.append(x.copy())
        truth = plant.step(volts[k], dt).truth
        sim.append((truth.motor_current, truth.motor_position, truth.motor_velocity,
                    truth.plate_angle, truth.plate_velocity))
    ref, sim = np.array(ref), np.array(sim)
    assert np.all(sim[:, 3] < 0.0), 'left free motion'
    for col, name in enumerate(('current', 'motor angle', 'motor speed', 'plate angle',
                                'plate speed')):
        span = np.ptp(ref[:, col])
        err = np.max(np.abs(sim[:, col] - ref[:, col]))
        assert err <= 0.01 * span, f'{name}: max error {err:.3g} vs 1% of {span:.3g}'


def test_default_substep_is_a_tenth_of_the_sample():
    plant = ClutchPlant(ModelParams())
    assert plant.substeps(1e-3) == 10
    assert plant.substeps(1e-4) == 1
