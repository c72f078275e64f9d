# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The TCU estimators' errors against the ground truth, and their cost per 1 ms sample.

Run: ``.venv/bin/python bench/bench_estimators.py`` (about 10 s). Prints figures;
asserts nothing (``test/test_estimators.py`` holds the bounds). Closed-loop launches
(``simulate('launch', ...)``) with the plant changed and the TCU's model nominal:

* clutch torque from engine torque and input speed: rms and max error while slipping;
* contact: the detected kiss point less the true contact (first F_n > 0), in counts;
* mu: the estimate after each of three engagements, starting from the nominal 0.38.
"""

from pathlib import Path
import sys
import time

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / 'test'))

from clutch_actuator.core.estimators import (  # noqa: E402
    ClutchTorqueEstimator, ContactDetector, FrictionEstimator)
from estimator_helpers import COUNT, detect, DT, engage, launch, lists, PARAMS  # noqa: E402
import numpy as np  # noqa: E402

WEAR = (('plant_sim:model.wear.enabled', True), ('plant_sim:model.wear.rate', 0.0))
MU = 'plant_sim:model.clutch.friction_coefficient'
SHIFT = 'plant_sim:model.wear.initial_shift'
CASES = {
    'default': (), 'mu 0.30': ((MU, 0.30),), 'mu 0.44': ((MU, 0.44),),
    'kiss +0.05 mm': WEAR + ((SHIFT, 5e-5),), 'kiss +0.1 mm': WEAR + ((SHIFT, 1e-4),),
    'kiss +0.2 mm': WEAR + ((SHIFT, 2e-4),), 'kiss +0.3 mm': WEAR + ((SHIFT, 3e-4),),
}


def torque_errors(series):
    """Return (rms, max) of the torque estimate's error while slipping [N*m]."""
    est = ClutchTorqueEstimator(PARAMS.drivetrain.engine_inertia, DT)
    t_e, w_e = lists(series, 'engine_torque', 'input_speed')
    estimate = np.array([est.step(a, b) for a, b in zip(t_e, w_e)])
    slipping = series['true_phase'] == 1
    error = estimate[slipping] - series['true_clutch_torque'][slipping]
    return float(np.sqrt(np.mean(error ** 2))), float(np.max(np.abs(error)))


def per_step_us(series):
    """Return the mean microseconds per step of each estimator over one launch."""
    t_e, w_e, w_o, pos, eff, state = lists(series, 'engine_torque', 'input_speed',
                                           'output_speed', 'position', 'effort', 'state')
    n = len(pos)
    torque = ClutchTorqueEstimator(PARAMS.drivetrain.engine_inertia, DT)
    start = time.perf_counter()
    for a, b in zip(t_e, w_e):
        torque.step(a, b)
    out = {'torque': time.perf_counter() - start}
    det = ContactDetector(DT)
    start = time.perf_counter()
    for p, e, s in zip(pos, eff, state):
        det.step(p, e, s == 1 and p < -0.3)
    out['contact'] = time.perf_counter() - start
    mu = FrictionEstimator(PARAMS)
    mu.begin_engagement(0.0, 0.08)
    start = time.perf_counter()
    for k in range(n):
        mu.step(50.0, pos[k], eff[k], w_e[k] - w_o[k])
    out['mu'] = time.perf_counter() - start
    return {name: 1e6 * seconds / n for name, seconds in out.items()}


def main():
    """Run the launches and print the figures."""
    runs = {name: launch(*items) for name, items in CASES.items()}
    for name in ('default', 'mu 0.30', 'mu 0.44'):
        rms, worst = torque_errors(runs[name])
        print(f'torque estimate, {name:>14}: {rms:.3f} N*m rms, {worst:.3f} N*m max '
              'while slipping')
    for name, series in runs.items():
        det, true = detect(series)
        print(f'contact, {name:>14}: kiss {det.kiss_position / COUNT:+.1f} counts, true '
              f'{true / COUNT:+.1f}, error {(det.kiss_position - true) / COUNT:+.1f} counts '
              f'(flagged at {det.detection_position / COUNT:+.0f})')
    for name in ('mu 0.30', 'mu 0.44', 'default'):
        est = FrictionEstimator(PARAMS)
        history = [engage(runs[name], est) for _ in range(3)]
        true = dict(CASES[name]).get(MU, PARAMS.clutch.friction_coefficient)
        print(f'mu, plant {true:.2f}: ' + ', '.join(f'{m:.4f}' for m in history) +
              f' after 1-3 engagements ({100 * (history[-1] / true - 1):+.2f} %); one '
              f'engagement alone {est.last_engagement_mu:.4f}')
    costs = per_step_us(runs['default'])
    print('per 1 ms sample: ' + ', '.join(f'{k} {v:.2f} us' for k, v in costs.items()))


if __name__ == '__main__':
    main()
