# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""Closed-loop launches fed through the TCU's estimators (test_estimators, bench_estimators)."""

from clutch_actuator.core.closed_loop import simulate
from clutch_actuator.core.estimators import ClutchTorqueEstimator, ContactDetector
from clutch_actuator.core.params import ModelParams
from clutch_actuator.core.supervisor import State
import numpy as np

PARAMS = ModelParams()          # the TCU's nominal model
DT = PARAMS.sensors.sample_period
COUNT = 1.0 / PARAMS.sensors.encoder_resolution
LEARN_BEFORE = -0.3             # the approach, short of the nominal kiss point [rad]


def launch(*items):
    """Return the series of one closed-loop launch with plant-only overrides (key, value)."""
    return simulate('launch', dict(items)).series


def lists(series, *names):
    """Return the named series as lists of Python floats (the estimators take floats)."""
    return [series[name].tolist() for name in names]


def detect(series, detector=None):
    """Run a ContactDetector over a launch; return it and the true contact position."""
    detector = detector if detector is not None else ContactDetector(DT)
    position, effort, state = lists(series, 'position', 'effort', 'state')
    for p, e, s in zip(position, effort, state):
        if detector.step(p, e, s == State.APPROACH and p < LEARN_BEFORE):
            break
    true = series['position'][np.argmax(series['true_normal_force'] > 0.0)]
    return detector, float(true)


def engage(series, estimator):
    """Feed one launch through the three estimators in the order a TCU would; return mu."""
    torque = ClutchTorqueEstimator(PARAMS.drivetrain.engine_inertia, DT)
    detector = ContactDetector(DT)
    position, effort, state, t_e, w_e, w_o = lists(
        series, 'position', 'effort', 'state', 'engine_torque', 'input_speed', 'output_speed')
    begun = False
    used = 0
    for k, p in enumerate(position):
        t_c = torque.step(t_e[k], w_e[k])
        if begun:
            used += estimator.step(t_c, p, effort[k], w_e[k] - w_o[k])
        elif detector.step(p, effort[k], state[k] == State.APPROACH and p < LEARN_BEFORE):
            estimator.begin_engagement(detector.kiss_position, detector.free_level)
            begun = True
    assert begun and used >= estimator.config.min_samples
    return estimator.end_engagement()
