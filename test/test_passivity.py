# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Passivity (Lemmas 1 and 2) over random bounded voltage inputs.

With forward slip the clutch friction puts gamma_1 F_n on the plate. The
storage function

    W = 1/2 L i^2 + 1/2 J_m w_m^2 + 1/2 k_a d^2 + 1/2 J_a w_a^2
        + (1 - gamma_1/gamma_2) E_n(x_p) + E_rs(theta_a)

(E_n = int F_n dx_p, the clutch spring energy; E_rs the return springs) makes
the wedge and friction terms cancel exactly for either direction of plate
motion (model-notes on (22)-(25): the paper's gamma_1max form only covers
w_a >= 0). W is positive definite iff gamma_1 < gamma_2, which is the
releasable-locking condition (22) for every gamma_1 up to gamma_1max. Then the
stored energy never grows by more than the electrical work int V i dt.
"""

from clutch_actuator.core import dynamics as dyn
from clutch_actuator.core.params import ModelParams
from clutch_actuator.core.plant import ClutchPlant, LOCKED
import numpy as np
from plant_helpers import frictionless
import pytest


def clutch_spring_energy(x_p, xs, fs):
    """Return int_0^x_p F_n(x) dx for the piecewise-linear table (extrapolated)."""
    if x_p <= 0.0:
        return 0.0
    grid = np.concatenate([xs[xs < x_p], [x_p]])
    forces = np.array([dyn.normal_force(x, xs, fs) for x in grid])
    return float(np.trapezoid(forces, grid))


def storage(plant, beta):
    p, s = plant.params, plant.state_vector()
    ng, ka = p.kinematics.conversion_ratio, p.kinematics.link_stiffness
    xs = np.asarray(p.clutch.stroke_points)
    fs = np.asarray(p.clutch.normal_force_points)
    rel = s[dyn.TH_A] - p.plate.lower_stop
    return (0.5 * p.motor.inductance * s[dyn.I_M] ** 2
            + 0.5 * p.motor.inertia * s[dyn.W_M] ** 2
            + 0.5 * ka * (s[dyn.TH_M] / ng - s[dyn.TH_A]) ** 2
            + 0.5 * p.plate.inertia * s[dyn.W_A] ** 2
            + beta * clutch_spring_energy(p.gamma2 * s[dyn.TH_A], xs, fs)
            + p.plate.return_spring_preload * rel + 0.5 * p.plate.return_spring_rate * rel ** 2)


def random_voltage_run(params, seed, seconds=3.0):
    """Yield (plant) after each sample of a random piecewise-constant voltage in +/-12 V."""
    rng = np.random.default_rng(seed)
    # The output is held and the engine strong enough to keep the clutch slipping
    # forward: the case Lemma 2 covers.
    plant = ClutchPlant(params.with_changes(**{'drivetrain.disk_inertia': 1e9,
                                               'drivetrain.engine_torque_limit': 2000.0}))
    plant.reset(motor_position=-0.5)
    levels = rng.uniform(-12.0, 12.0, size=int(seconds / 0.05) + 1)
    levels += 3.0   # bias into the engaged region so the wedge is exercised
    for k in range(int(seconds / 1e-3)):
        truth = plant.step(levels[k // 50]).truth
        assert truth.slip_speed > 0.0 and truth.phase != LOCKED
        yield plant


@pytest.mark.parametrize('seed', [1, 2, 3])
@pytest.mark.parametrize('mu', [0.27, 0.38, 0.45])
def test_actuator_is_passive_when_releasable(seed, mu):
    params = ModelParams().with_changes(**{'clutch.friction_coefficient': mu})
    assert 1 - params.gamma1_max / params.gamma2 > 0        # (22)
    beta = 1.0 - params.gamma1 / params.gamma2
    w0, engaged, worst = None, 0, -np.inf
    for plant in random_voltage_run(params, seed):
        if w0 is None:
            w0 = storage(plant, beta) - plant.energies()['electrical']
        gain = storage(plant, beta) - plant.energies()['electrical'] - w0
        worst = max(worst, gain)
        engaged += plant.last.truth.normal_force > 0.0
    assert engaged > 200, 'the random input never engaged the clutch'
    # W(t) - W(0) <= int V i dt, up to the integrator's energy error.
    assert worst <= 0.02, f'stored energy exceeded the supplied work by {worst:.4f} J'


def test_plate_lemma_2_supply_rate_without_friction():
    # Lemma 2 on the plate alone: V = 1/2 J_a w_a^2 + beta E_n + E_rs, supply w_a T_a.
    params = frictionless(springs=True)
    beta = 1.0 - params.gamma1 / params.gamma2
    xs = np.asarray(params.clutch.stroke_points)
    fs = np.asarray(params.clutch.normal_force_points)

    def plate_storage(plant):
        s, p = plant.state_vector(), plant.params
        rel = s[dyn.TH_A] - p.plate.lower_stop
        return (0.5 * p.plate.inertia * s[dyn.W_A] ** 2
                + beta * clutch_spring_energy(p.gamma2 * s[dyn.TH_A], xs, fs)
                + p.plate.return_spring_preload * rel
                + 0.5 * p.plate.return_spring_rate * rel ** 2)
    v0, worst = None, -np.inf
    for plant in random_voltage_run(params, seed=11):
        if v0 is None:
            v0 = plate_storage(plant) - plant.energies()['plate_supply']
        worst = max(worst, plate_storage(plant) - plant.energies()['plate_supply'] - v0)
    assert worst <= 0.02


def test_storage_is_not_positive_definite_when_self_locking():
    params = ModelParams().with_changes(**{'clutch.friction_coefficient_max': 0.6,
                                           'clutch.friction_coefficient': 0.55,
                                           'allow_self_locking': True})
    # beta = 1 - gamma_1/gamma_2 < 0: the clutch-spring term of W is negative, so no
    # bound on the stored energy follows; the self-locking behaviour itself is in
    # test_plant.test_self_locking_design_stays_clamped_at_zero_voltage.
    assert 1.0 - params.gamma1 / params.gamma2 < 0.0


def test_clutch_friction_feeds_the_plate_when_energy_is_counted_plainly():
    # With beta = 1 (the plain mechanical energy) the slipping clutch's friction
    # is an energy source on the plate (self-energizing): the stored energy then
    # exceeds the electrical work, so the bound above is not vacuous.
    params = frictionless(**{'clutch.friction_coefficient': 0.45})
    w0, worst = None, -np.inf
    for plant in random_voltage_run(params, seed=1):
        if w0 is None:
            w0 = storage(plant, 1.0) - plant.energies()['electrical']
        worst = max(worst, storage(plant, 1.0) - plant.energies()['electrical'] - w0)
    assert worst > 1.0
