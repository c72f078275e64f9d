# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The TCU's estimators against the plant's ground truth over closed-loop launches (no ROS).

Figures measured here (README, "TCU estimators"): the clutch-torque estimate from the
engine torque and input speed is within 0.52 N*m rms and 1.06 N*m at most of the true
clutch torque while the default launch slips (80 N*m target); the contact detector
places the kiss point within 2 encoder counts of the true contact (the first sample with
F_n > 0) for the default clutch, mu = 0.30 and 0.44, and the kiss point moved 0.05, 0.1,
0.2 and 0.3 mm into the stroke (measured: 0, 0, 0, -2, -1, -2, 0 counts); mu after
three engagements is within 1 % of the plant's 0.30 and 0.44 while the TCU's nominal
stays 0.38 (``bench/bench_estimators.py`` prints them).
"""

import functools
import math

from clutch_actuator.core.errors import ParameterError
from clutch_actuator.core.estimators import (
    ClutchTorqueEstimator, ContactDetector, ContactDetectorConfig, FrictionEstimator,
    FrictionEstimatorConfig, TorqueEstimatorConfig)
from estimator_helpers import COUNT, detect, DT, engage, launch, lists, PARAMS
import numpy as np
import pytest

WEAR = {'plant_sim:model.wear.enabled': True, 'plant_sim:model.wear.rate': 0.0}
_launch = functools.lru_cache(maxsize=None)(launch)


# --- settings ---------------------------------------------------------------------------

@pytest.mark.parametrize('cls, name, value', [
    (TorqueEstimatorConfig, 'time_constant', -1e-3),
    (ContactDetectorConfig, 'confirm_samples', 0),
    (ContactDetectorConfig, 'threshold_sigmas', math.nan),
    (FrictionEstimatorConfig, 'forgetting', 1.5),
])
def test_settings_out_of_range_are_refused_with_their_name(cls, name, value):
    with pytest.raises(ParameterError) as err:
        cls(**{name: value})
    assert name in str(err.value)


def test_bad_construction_and_order_are_refused():
    with pytest.raises(ParameterError):
        ClutchTorqueEstimator(0.0, DT)
    with pytest.raises(ParameterError):
        ContactDetector(-1.0)
    with pytest.raises(ParameterError):
        FrictionEstimator(PARAMS, mu=0.9)          # a persisted mu outside [0.27, 0.45]
    est = FrictionEstimator(PARAMS)
    with pytest.raises(ParameterError):
        est.step(50.0, 1.0, 0.3, 10.0)             # before begin_engagement
    with pytest.raises(ParameterError):
        est.begin_engagement(math.inf)


# --- clutch torque ----------------------------------------------------------------------

def test_torque_estimate_is_exact_for_a_steady_deceleration():
    j_e, b_e = 0.3, 0.01
    config = TorqueEstimatorConfig(time_constant=0.0, engine_viscous=b_e)
    est = ClutchTorqueEstimator(j_e, DT, config)
    acc, t_e, t_c = -20.0, 100.0, None
    for k in range(200):
        w = 100.0 + acc * k * DT
        t_c = est.step(t_e, w)
    # The difference is the mean acceleration over the last sample: the speed is taken
    # at the same instant, half a sample back.
    assert t_c == pytest.approx(t_e - b_e * (100.0 + acc * 198.5 * DT) - j_e * acc, abs=1e-9)


def test_engine_torque_is_sensed_as_the_engine_model_gives_it():
    s = _launch()
    assert 'engine_torque' in s and s['engine_torque'].size == s['t'].size
    assert s['engine_torque'].max() > 50.0      # the speed loop answers the clutch load


@pytest.mark.slow
@pytest.mark.timeout(60)
def test_torque_estimate_tracks_the_true_clutch_torque_while_slipping():
    s = _launch()
    est = ClutchTorqueEstimator(PARAMS.drivetrain.engine_inertia, DT)
    t_e, w_e = lists(s, 'engine_torque', 'input_speed')
    estimate = np.array([est.step(a, b) for a, b in zip(t_e, w_e)])
    slipping = s['true_phase'] == 1
    assert np.count_nonzero(slipping) > 500
    error = estimate[slipping] - s['true_clutch_torque'][slipping]
    rms, worst = float(np.sqrt(np.mean(error ** 2))), float(np.max(np.abs(error)))
    # Measured: 0.516 N*m rms, 1.062 N*m max (the 5 ms lag on the torque ramp).
    assert rms < 0.6 and worst < 1.2
    assert s['true_clutch_torque'][slipping].max() > 70.0
    # An ECU torque 3 % high shows as 3 % of the engine torque in the estimate, no more.
    est.reset()
    high = np.array([est.step(1.03 * a, b) for a, b in zip(t_e, w_e)])
    bias = high[slipping] - estimate[slipping]
    assert np.all(bias >= 0.0)
    assert np.max(bias) <= 0.03 * np.max(np.abs(t_e)) + 1e-9


# --- contact ----------------------------------------------------------------------------

def test_detector_places_a_synthetic_rise_at_its_start():
    det = ContactDetector(DT)
    rng = np.random.default_rng(1)
    kiss = 0.5
    position = -2.0
    for k in range(8000):
        position += 0.5 * DT                  # 0.5 rad/s forward
        p = math.floor(position / COUNT) * COUNT
        effort = 0.08 + 0.01 * rng.standard_normal() + 0.2 * max(0.0, p - kiss)
        if det.step(p, effort, p < kiss - 0.3):
            break
    assert det.detected and det.kiss_position is not None
    assert abs(det.kiss_position - kiss) <= 2 * COUNT
    assert det.free_level == pytest.approx(0.08, abs=0.005)


@pytest.mark.slow
@pytest.mark.timeout(120)
@pytest.mark.parametrize('overrides', [
    (), (('plant_sim:model.clutch.friction_coefficient', 0.30),),
    (('plant_sim:model.clutch.friction_coefficient', 0.44),),
    tuple(WEAR.items()) + (('plant_sim:model.wear.initial_shift', 5e-5),),
    tuple(WEAR.items()) + (('plant_sim:model.wear.initial_shift', 1e-4),),
    tuple(WEAR.items()) + (('plant_sim:model.wear.initial_shift', 2e-4),),
    tuple(WEAR.items()) + (('plant_sim:model.wear.initial_shift', 3e-4),),
], ids=['default', 'mu0.30', 'mu0.44', 'kiss+0.05mm', 'kiss+0.1mm', 'kiss+0.2mm',
        'kiss+0.3mm'])
def test_contact_within_two_counts_of_the_true_contact(overrides):
    s = _launch(*overrides)
    det, true = detect(s)
    assert det.detected and det.kiss_position is not None
    # The kiss point moved by the wear shift is found where it is, not at the nominal.
    error = (det.kiss_position - true) / COUNT
    assert abs(error) <= 2.0 + 1e-9, f'{error:.2f} counts'
    assert det.detection_position > true      # flagged after the onset it back-dates to


# --- friction coefficient ---------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.timeout(120)
@pytest.mark.parametrize('mu', [0.30, 0.44])
def test_mu_within_five_percent_after_three_engagements(mu):
    s = _launch(('plant_sim:model.clutch.friction_coefficient', mu))
    est = FrictionEstimator(PARAMS)
    assert est.mu == PARAMS.clutch.friction_coefficient == 0.38
    history = [engage(s, est) for _ in range(3)]
    assert abs(history[-1] - mu) <= 0.05 * mu
    # Measured: 0.3028 and 0.4371 after three (1 % and 0.7 %); one engagement's own mu is
    # within 0.2 % of the plant's; the prior's share shrinks engagement by engagement.
    assert abs(est.last_engagement_mu - mu) <= 0.01 * mu
    errors = [abs(m - mu) for m in history]
    assert errors[0] > errors[1] > errors[2]
    assert est.engagements == 3


@pytest.mark.slow
@pytest.mark.timeout(60)
def test_mu_stays_nominal_on_the_nominal_clutch():
    est = FrictionEstimator(PARAMS)
    assert engage(_launch(), est) == pytest.approx(0.38, rel=0.01)


def test_an_engagement_without_slip_leaves_mu_alone():
    est = FrictionEstimator(PARAMS)
    est.begin_engagement(0.0, 0.08)
    for _ in range(500):
        assert not est.step(60.0, 2.0, 0.5, 0.0)     # locked: no slip
    assert est.end_engagement() == 0.38 and est.engagements == 0


def test_lost_samples_are_skipped_not_learnt():
    torque = ClutchTorqueEstimator(0.3, DT)
    torque.step(50.0, 100.0)
    before = torque.step(50.0, 100.0)
    assert torque.step(math.nan, 100.0) == before and torque.step(50.0, math.inf) == before
    assert math.isfinite(torque.step(50.0, 100.0))
    det = ContactDetector(DT)
    for k in range(300):
        det.step(-2.0 + k * 1e-3, 0.08, True)
    level = det.free_level
    assert not det.step(math.nan, 0.08, True) and not det.step(-1.0, math.nan, True)
    assert det.free_level == level
    est = FrictionEstimator(PARAMS)
    est.begin_engagement(0.0, 0.08)
    assert not est.step(math.nan, 2.0, 0.5, 10.0)
    assert est.step(40.0, 2.0, 0.5, 10.0)
