# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Stand-ins for the closed loop in the sweep tests: parameter ranges and runners.

TABLE fixes the entries the tests depend on (a few names, ranges, one integer and
one list parameter), over the closed loop's own table, so that the packaged params
file still passes the sweep's check of its keys.

The runners are module-level functions (picklable by reference for a process
pool; the Dask test registers this module to be pickled by value, since a
Dask worker does not have test/ on its path).
"""

from dataclasses import dataclass
import math
import os
from pathlib import Path
import signal
from types import SimpleNamespace
from typing import Any, Optional

from clutch_actuator.core.errors import ConfigError, DesignError, ParameterError
from clutch_actuator.sweep.case import run_case


@dataclass(frozen=True)
class FakeParam:
    """The fields of closed_loop.ParamInfo the sweep reads."""

    name: str
    default: Any
    low: Optional[float]
    high: Optional[float]
    unit: str
    description: str
    kind: str


TABLE = {p.name: p for p in (
    FakeParam('model.clutch.friction_coefficient', 0.36, 0.05, 1.0, '-', 'mu', 'float'),
    FakeParam('model.plate.inclined_angle_deg', 20.0, 1.0, 45.0, 'deg', 'alpha', 'float'),
    FakeParam('controller.k_p', 100.0, 0.0, None, '1/s', 'gain', 'float'),
    FakeParam('supervisor.approach_time', 5.0, 0.1, 60.0, 's', 'approach', 'float'),
    FakeParam('model.motor.pole_pairs', 4, 1, 12, '-', 'poles', 'int'),
    FakeParam('model.allow_self_locking', False, None, None, '-', 'flag', 'bool'),
    FakeParam('model.clutch.stroke_points', (0.0, 0.001), 0.0, 0.05, 'm', 'stroke', 'list'),
)}
SCENARIOS = ['free_motion', 'launch', 'reverse', 'release']


def parameter_table():
    """Return the closed loop's table with the stand-ins above in place of its entries."""
    from clutch_actuator.core.closed_loop import parameter_table as real
    return {**real(), **TABLE}


def fake_simulate(scenario, overrides=None, params_file=None):
    """
    Stand in for closed_loop.simulate: metrics as a smooth function of mu and alpha.

    mu above 2 tan(alpha) (in the fake's own units) self-locks, controller.k_p = 0 never
    engages, k_p = 13 diverges, k_p = 7 refuses (ParameterError), 99 raises a plain error.
    """
    overrides = dict(overrides or {})
    mu = overrides.get('model.clutch.friction_coefficient',
                       overrides.get('plant_sim:model.clutch.friction_coefficient', 0.36))
    alpha = overrides.get('model.plate.inclined_angle_deg', 20.0)
    k_p = overrides.get('controller.k_p', 100.0)
    if k_p == 7:
        raise ParameterError('controller.k_p', k_p, 'not 7 (test)')
    if k_p == 8:
        raise ConfigError('unknown parameter (test)')
    if k_p == 9:
        raise DesignError('mu_max >= 2 tan(alpha) (test)')
    if k_p == 99:
        raise ZeroDivisionError('division by zero (test)')
    engaged = None if k_p == 0 else 0.5 + mu
    metrics = {
        'kiss_time_s': 0.3, 'sync_time_s': engaged, 'tracking_rms_rad': 0.01 * mu,
        'steady_state_error_rad': 0.001, 'max_power_w': 100.0 * mu + alpha,
        'slip_energy_j': 50.0 * mu, 'peak_current_a': 3.0, 'max_voltage_v': 12.0,
        'time_saturated_s': 0.0, 'final_state': 'ENGAGED' if engaged else 'APPROACH',
        'engaged_time_s': engaged, 'release_time_s': None,
        'self_locked': mu >= 2 * math.tan(math.radians(alpha)) * 0.5,
        'diverged': k_p == 13, 'amplification_ratio': float('nan') if k_p == 13 else 2.0,
        'samples': 1000, 'wall_time_s': 0.01, 'real_time_factor': 100.0,
    }
    return SimpleNamespace(metrics=metrics, series={}, statuses=[])


def fake_runner(case):
    """run_case on the fake closed loop."""
    return run_case(case, simulate=fake_simulate)


def busy(seconds_of_work):
    """Burn CPU for a while (a stand-in for a simulation's cost)."""
    total = 0.0
    for i in range(int(seconds_of_work * 2e6)):
        total += i * 1e-9
    return total


def slow_runner(case):
    """run_case on the fake closed loop, after a little CPU work."""
    busy(0.01)
    return fake_runner(case)


def killing_runner(case, marker_dir, victim='000003-launch'):
    """
    Kill the own worker process the first time ``victim`` runs, then behave as fake_runner.

    The marker file in ``marker_dir`` records that the kill happened (one per victim).
    """
    marker = Path(marker_dir) / f'killed-{case["case_id"]}'
    if case['case_id'] == victim and not marker.exists():
        marker.write_text(str(os.getpid()))
        os.kill(os.getpid(), signal.SIGKILL)
    busy(0.02)
    return fake_runner(case)


def always_killing_runner(case, victim):
    """Kill the own worker process whenever ``victim`` runs (a case no worker survives)."""
    if case['case_id'] == victim:
        os.kill(os.getpid(), signal.SIGKILL)
    return fake_runner(case)


def recording_runner(case, record_dir):
    """fake_runner that leaves a file named by the case id in ``record_dir``."""
    (Path(record_dir) / case['case_id']).write_text('ran')
    return fake_runner(case)
