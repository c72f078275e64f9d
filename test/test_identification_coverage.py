# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Honest identification: the 95 % intervals contain the truth in at least 90 % of the cases.

* The block sandwich of :mod:`clutch_actuator.identification.uncertainty`:
  the autocorrelation time, the block count each parameter effectively rests
  on, and the t quantile, against cases with a known answer.
* Coverage of the clutch characteristic: 25 seeded truths (each table value
  x U(0.85, 1.15), the hub inertia J_o x U(0.7, 1.3) while identification
  assumes the default, torque and speed noise), a closed-loop launch on
  :class:`~clutch_actuator.core.plant.ClutchPlant` (the output accelerates),
  the stroke from the encoder as on a rig; every claimed table point's
  interval contains its true value in at least 90 % of the cases.
* Coverage of the free-motion parameters: 20 seeded truths (each of the nine
  parameters x U(0.8, 1.2)), the identification programs simulated with the
  plant's compiled equations and a truncating encoder (ROS-free, the whole
  programs: shortened ones inform the worm shaft too little), identified from
  the defaults; every parameter claimed in at least 10 cases covers its truth
  in at least 90 % of its claims, and the breakaways (a few stick events
  inform them) are reported weakly identifiable. About 5 s a case on an idle
  machine.
* The launch of the demo without noise: the interval of F_n(2 mm) contains
  1800 N (the old one, 1782.5 +/- 0.23 N, was 80 half-widths off).
"""

from clutch_actuator.core.params import ModelParams
from clutch_actuator.core.plant import ClutchPlant
from clutch_actuator.identification import fit
from clutch_actuator.identification import uncertainty as unc
from clutch_actuator.identification.excitation import identification_sequence, \
    motor_bench_params, motor_bench_sequence
import numpy as np
from plant_helpers import launch_trajectory, PositionPid
import pytest

DEFAULTS = ModelParams()
TABLE_POINTS = range(1, len(DEFAULTS.clutch.normal_force_points))


def _lookup(params, name):
    for part in name.split('.'):
        params = getattr(params, part)
    return params


# -- the estimator ---------------------------------------------------------------------

def test_autocorrelation_time_of_white_and_ar1_residuals():
    rng = np.random.default_rng(1)
    assert unc.autocorrelation_time([rng.normal(size=20000)]) == pytest.approx(1.0, abs=0.1)
    # AR(1) with rho = 0.9: tau = (1 + rho) / (1 - rho) = 19.
    e = rng.normal(size=(4, 20000))
    x = np.zeros_like(e)
    for k in range(1, e.shape[1]):
        x[:, k] = 0.9 * x[:, k - 1] + e[:, k]
    assert unc.autocorrelation_time(list(x)) == pytest.approx(19.0, rel=0.15)
    assert unc.block_length(list(x), min_length=10) == pytest.approx(95, rel=0.15)
    assert unc.block_length([rng.normal(size=500)], min_length=200) == 200


def test_sandwich_of_white_residuals_is_the_classical_covariance():
    rng = np.random.default_rng(2)
    jac = rng.normal(size=(6000, 3))
    res = rng.normal(scale=2.0, size=6000)
    blocks = unc.block_ids([6000], 50)
    cov, used = unc.sandwich(jac, res, blocks)
    classical = np.linalg.inv(jac.T @ jac) * 4.0
    assert used == 120
    assert np.allclose(np.sqrt(np.diag(cov)), np.sqrt(np.diag(classical)), rtol=0.2)


def test_a_parameter_informed_by_one_block_has_one_degree_of_freedom():
    jac = np.zeros((1000, 2))
    jac[:, 0] = 1.0                  # informed everywhere
    jac[100:110, 1] = 1.0            # informed by one block only
    blocks = unc.block_ids([1000], 100)
    dof = unc.effective_blocks(jac, blocks)
    assert dof[0] == pytest.approx(10.0, rel=0.01) and dof[1] == pytest.approx(1.0, abs=0.05)
    q = unc.quantile(dof)
    assert q[0] == pytest.approx(2.262, abs=0.01) and np.isinf(unc.quantile(1.0))
    assert unc.quantile(61) == pytest.approx(2.0, abs=1e-3)


def test_block_ids_keep_series_apart_and_join_a_short_tail():
    ids = unc.block_ids([240, 120], 100)
    assert ids.size == 360
    assert list(np.bincount(ids)) == [100, 140, 120]


# -- coverage: the clutch characteristic ------------------------------------------------

def launch_engagement(truth, seed):
    """Launch closed loop on the true plant; the engagement as a rig measures it."""
    plant = ClutchPlant(truth)
    target = launch_trajectory(2.15)
    pid = PositionPid()
    dt = truth.sensors.sample_period
    kt = truth.motor.torque_constant
    sensed = plant.last.sensed
    rows = []
    for k in range(9000):
        sample = plant.step(pid(target(k * dt), sensed, dt), dt)
        sensed = sample.sensed
        rows.append((sensed.motor_position, kt * sensed.motor_current, sensed.input_speed,
                     sensed.output_speed, sensed.output_torque, sample.truth.stroke))
    d = np.array(rows)
    return d, fit.make_engagement(
        fit.stroke_from_encoder(d[:, 0], d[:, 1], DEFAULTS), d[:, 4], d[:, 2] - d[:, 3],
        f'launch {seed}', output_speed=d[:, 3],
        stroke_error=fit.stroke_error_from_encoder(DEFAULTS))


def perturbed_table_truth(seed):
    """Return (true parameters, true table) of case ``seed``."""
    rng = np.random.default_rng(100 + seed)
    table = np.array(DEFAULTS.clutch.normal_force_points) * np.concatenate(
        [[1.0], rng.uniform(0.85, 1.15, len(TABLE_POINTS))])
    table = np.maximum.accumulate(table + np.arange(table.size))   # strictly increasing
    truth = DEFAULTS.with_changes(**{
        'clutch.normal_force_points': tuple(table),
        'drivetrain.output_inertia': DEFAULTS.drivetrain.output_inertia * rng.uniform(0.7, 1.3),
        'sensors.torque_noise': 0.5, 'sensors.speed_noise': 0.05, 'sensors.seed': seed})
    return truth, table


@pytest.mark.slow
@pytest.mark.timeout(240)
def test_clutch_table_intervals_cover_the_truth():
    cases = 25
    inside = {k: [] for k in TABLE_POINTS}
    for seed in range(cases):
        truth, table = perturbed_table_truth(seed)
        _, eng = launch_engagement(truth, seed)
        _, est, _, _, info = fit.fit_clutch_table([eng], DEFAULTS)
        assert info['block_length_samples'] >= 1 and info['deterministic']
        for k in TABLE_POINTS:
            e = est[f'clutch.normal_force_points[{k}]']
            if e.identified:
                inside[k].append(abs(e.value - table[k]) <= e.half_width)
            else:
                assert e.status in ('weakly identifiable', 'not identifiable') and e.note
    claimed = {k: v for k, v in inside.items() if v}
    # The launch presses past 2 mm: the points at 1, 2 and 3 mm are claimed every time.
    assert all(len(claimed.get(k, ())) == cases for k in (1, 2, 3)), claimed
    for k, hits in claimed.items():
        assert np.mean(hits) >= 0.9, (k, sum(hits), len(hits))


def test_the_demo_launch_interval_contains_the_true_force():
    # The demo's launch: defaults as the truth, no noise, the stroke measured (ground
    # truth in the bag). The hub's inertia made the old fit read 1782.5 +/- 0.23 N.
    d, _ = launch_engagement(DEFAULTS, 0)
    corrected = fit.make_engagement(d[:, 5], d[:, 4], d[:, 2] - d[:, 3], output_speed=d[:, 3])
    _, est, _, _, info = fit.fit_clutch_table([corrected], DEFAULTS)
    for k in (1, 2, 3):
        e = est[f'clutch.normal_force_points[{k}]']
        true = DEFAULTS.clutch.normal_force_points[k]
        assert e.identified and abs(e.value - true) <= e.half_width, (k, e)
        assert e.relative_half_width < 0.03
    assert 'hub inertia' in info['model_error']
    # Without the output speed there is no correction: the residuals then follow the
    # output's acceleration for hundreds of samples, too few independent blocks for
    # an interval, and nothing is claimed.
    raw = fit.make_engagement(d[:, 5], d[:, 4], d[:, 2] - d[:, 3])
    _, est_raw, _, _, info_raw = fit.fit_clutch_table([raw], DEFAULTS)
    assert info_raw['autocorrelation_time_samples'] > 50
    for k in (1, 2, 3):
        e = est_raw[f'clutch.normal_force_points[{k}]']
        assert not e.identified and e.status == 'weakly identifiable', e
        assert 'correlated over' in e.note


# -- coverage: free motion --------------------------------------------------------------

def free_motion_records(truth, actuator_s=None, motor_s=None):
    """Simulate both identification programs on ``truth``; a truncating encoder reads them."""
    out = []
    for params, volts, setup in (
            (truth, identification_sequence(DEFAULTS).samples(duration=actuator_s),
             'actuator'),
            (motor_bench_params(truth), motor_bench_sequence().samples(duration=motor_s),
             'motor')):
        start = ClutchPlant(params).last.truth.motor_position
        sens = params.sensors
        angle = np.concatenate([[start], fit.simulate_positions(params, volts[:-1], start)])
        encoder = np.floor((angle - sens.encoder_offset) * sens.encoder_resolution) / \
            sens.encoder_resolution + sens.encoder_offset
        t = np.arange(volts.size) * sens.sample_period
        out.append(fit.make_record(t, volts, encoder, setup, setup))
    return out


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_free_motion_intervals_cover_the_truth():
    cases = 20
    inside = {name: [] for name in fit.FREE_MOTION_PARAMETERS}
    weak = dict.fromkeys(fit.FREE_MOTION_PARAMETERS, 0)
    for seed in range(cases):
        rng = np.random.default_rng(seed)
        changes = {name: _lookup(DEFAULTS, name) * rng.uniform(0.8, 1.2)
                   for name in fit.FREE_MOTION_PARAMETERS}
        result = fit.identify(free_motion_records(DEFAULTS.with_changes(**changes)), [],
                              DEFAULTS)
        summary = result.summary()
        assert summary['uncertainty']['joint']['deterministic']
        for name, true in changes.items():
            e = result.estimates[name]
            if e.identified:
                inside[name].append(abs(e.value - true) <= e.half_width)
            else:
                weak[name] += 1
                assert e.status in ('weakly identifiable', 'not identifiable') and e.note
    for name, hits in inside.items():
        if len(hits) >= 10:
            assert np.mean(hits) >= 0.9, (name, sum(hits), len(hits))
    # Not vacuous: the Coulomb levels and b_m are claimed (nearly) every time.
    for name in ('motor.friction.viscous', 'motor.friction.coulomb_pos',
                 'motor.friction.coulomb_neg', 'plate.friction.coulomb_pos',
                 'plate.friction.coulomb_neg'):
        assert len(inside[name]) >= cases - 2, (name, len(inside[name]))
    for name in ('motor.friction.breakaway', 'plate.friction.breakaway'):
        assert weak[name] >= cases - 2, (name, weak[name])
