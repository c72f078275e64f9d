# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
One case of a sweep: a scenario and its overrides, run on the ROS-free closed loop.

:func:`run_case` never raises: whatever happens becomes a row of the results
table with a ``status`` and a ``reason``:

============  ===============================================================
status        meaning
============  ===============================================================
ok            the scenario ran to its end (engaged, where it engages)
not_engaged   a launch/reverse/release never reached ENGAGED, or ended in FAULT
self_locked   the closed loop's ``self_locked``: a negative measured amplification
              T_c/T_a, or a clutch that stayed closed after DISENGAGE (condition (22))
diverged      a sample of the simulation was not finite
refused       the closed loop refused the parameters (ConfigError, ParameterError,
              DesignError): the message says which and why
error         any other exception, with its type and message; or the case's worker
              was lost on every attempt (set by the engine: ``worker lost ...``)
============  ===============================================================

The function runs in a worker process (or a Dask worker); it is a plain
module-level function so that both pickle it by reference.
"""

import math
import os
import socket
import time

from clutch_actuator.core.errors import ConfigError, DesignError, ParameterError

#: Statuses of a result row, in the order a summary lists them.
STATUSES = ('ok', 'not_engaged', 'self_locked', 'diverged', 'refused', 'error')
#: The KPIs of ClosedLoopResult.metrics that go into the table (floats or None).
FLOAT_METRICS = ('kiss_time_s', 'sync_time_s', 'tracking_rms_rad', 'steady_state_error_rad',
                 'max_power_w', 'slip_energy_j', 'peak_current_a', 'max_voltage_v',
                 'time_saturated_s', 'engaged_time_s', 'release_time_s',
                 'amplification_ratio', 'real_time_factor')
#: The other metrics: (name, kind).
OTHER_METRICS = (('final_state', 'str'), ('self_locked', 'bool'), ('diverged', 'bool'),
                 ('samples', 'int'), ('sim_wall_time_s', 'float'))
#: Scenarios that must reach ENGAGED to count as ok.
ENGAGING_SCENARIOS = frozenset({'launch', 'reverse', 'release'})


def worker_name():
    """Return ``host:pid`` of the process running a case."""
    return f'{socket.gethostname()}:{os.getpid()}'


def make_case(case_id, scenario, overrides, params_file=None):
    """Return the picklable description of one case."""
    return {'case_id': case_id, 'scenario': scenario, 'overrides': dict(overrides),
            'params_file': None if params_file is None else str(params_file)}


def _finite_or_none(value):
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def classify(scenario, metrics):
    """
    Return (status, reason) of a finished simulation from its metrics.

    The order of the checks is the order of severity: diverged, self-locked,
    not engaged, ok.
    """
    if metrics.get('diverged'):
        return 'diverged', 'a sample of the simulation is not finite'
    if metrics.get('self_locked'):
        ratio = metrics.get('amplification_ratio')
        if ratio is not None and ratio < 0.0:
            return 'self_locked', (f'negative amplification T_c/T_a = {ratio:.3g} while '
                                   f'slipping: the friction drives the plate by itself '
                                   f'(condition (22) violated)')
        return 'self_locked', ('the clutch did not open after DISENGAGE (self-locking: '
                               'condition (22) violated)')
    final = metrics.get('final_state')
    if scenario in ENGAGING_SCENARIOS:
        if metrics.get('engaged_time_s') is None:
            return 'not_engaged', f'never reached ENGAGED (final state {final})'
        if final == 'FAULT':
            return 'not_engaged', 'reached ENGAGED, then FAULT (final state FAULT)'
    elif final == 'FAULT':
        return 'not_engaged', 'final state FAULT'
    return 'ok', ''


def metric_columns(metrics):
    """Return the table columns of a ClosedLoopResult.metrics dict."""
    row = {name: _finite_or_none(metrics.get(name)) for name in FLOAT_METRICS}
    row['final_state'] = metrics.get('final_state')
    row['self_locked'] = metrics.get('self_locked')
    row['diverged'] = metrics.get('diverged')
    samples = metrics.get('samples')
    row['samples'] = None if samples is None else int(samples)
    row['sim_wall_time_s'] = _finite_or_none(metrics.get('wall_time_s'))
    return row


def _default_simulate(scenario, overrides=None, params_file=None):
    from clutch_actuator.core.closed_loop import simulate
    return simulate(scenario, overrides=overrides, params_file=params_file)


def run_case(case, simulate=None):
    """
    Run one case and return its result row (never raises).

    :param case: a dict of :func:`make_case`
    :param simulate: the closed loop (default:
        :func:`clutch_actuator.core.closed_loop.simulate`); tests inject their own
    :return: dict with case_id, scenario, status, reason, the metric columns,
        wall_time_s, cpu_time_s (of the thread that ran it) and worker (the engine adds
        the inputs and attempts)
    """
    simulate = _default_simulate if simulate is None else simulate
    start, cpu_start = time.perf_counter(), time.thread_time()
    row = {'case_id': case['case_id'], 'scenario': case['scenario']}
    metrics = {}
    try:
        result = simulate(case['scenario'], overrides=case['overrides'],
                          params_file=case['params_file'])
        metrics = dict(result.metrics)
        status, reason = classify(case['scenario'], metrics)
    except (ConfigError, ParameterError, DesignError) as err:
        status, reason = 'refused', f'{type(err).__name__}: {err}'
    except Exception as err:  # noqa: B902 - a case never kills the sweep
        status, reason = 'error', f'{type(err).__name__}: {err}'
    row.update(status=status, reason=' '.join(reason.split()))
    row.update(metric_columns(metrics))
    row['wall_time_s'] = time.perf_counter() - start
    row['cpu_time_s'] = time.thread_time() - cpu_start
    row['worker'] = worker_name()
    return row


def lost_row(case, attempts, reason):
    """Return the row of a case whose worker was lost on every attempt."""
    row = {'case_id': case['case_id'], 'scenario': case['scenario'], 'status': 'error',
           'reason': f'worker lost on {attempts} attempts: {reason}'}
    row.update(metric_columns({}))
    row.update(wall_time_s=None, cpu_time_s=None, worker=None, attempts=attempts)
    return row
