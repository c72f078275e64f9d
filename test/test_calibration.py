# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Calibration targets of the default parameter set (the paper's Sec. V-D, V-E, Table II).

The same position trajectory (home 3 rad before the kiss point, 5 s approach,
1 s engagement stroke to the 80 N*m clamp position) is run with the engine
turning forward (self-energizing) and in reverse (de-energizing).
"""

from clutch_actuator.core.params import ModelParams
from clutch_actuator.core.plant import SLIPPING
import numpy as np
from plant_helpers import run_launch
import pytest


@pytest.fixture(scope='module')
def runs():
    speed = ModelParams().drivetrain.engine_speed
    return run_launch(engine_speed=speed), run_launch(engine_speed=-speed)


def slip_time(run):
    return np.count_nonzero(run['phase'] == SLIPPING) * 1e-3


def test_self_energizing_launch_stays_within_2_nm_and_12_v(runs):
    forward, _ = runs
    assert np.max(np.abs(forward['motor_torque'])) <= 2.0
    assert np.max(np.abs(forward['voltage'])) < 12.0
    assert forward['slip'][-1] == 0.0, 'forward launch did not synchronize'
    assert np.max(forward['clutch_torque']) == pytest.approx(80.0, rel=0.05)


def test_reverse_rotation_saturates_and_slips_far_longer(runs):
    forward, reverse = runs
    saturated = np.mean(np.abs(reverse['voltage']) >= 12.0)
    assert saturated > 0.2
    assert slip_time(reverse) > 3.0 * slip_time(forward)
    assert reverse['slip'][-1] != 0.0, 'the de-energized clutch should not synchronize'


def test_reverse_transmits_several_times_less_power(runs):
    forward, reverse = runs
    p_fwd = np.max(np.abs(forward['transmitted_power']))
    p_rev = np.max(np.abs(reverse['transmitted_power']))
    # Table II: 1460 W vs 297.5 W (4.9x). The defaults give the same order.
    assert 1000.0 < p_fwd < 2000.0
    assert p_fwd > 3.0 * p_rev
