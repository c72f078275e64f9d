# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Time and peak memory of the sweep report on large synthetic results tables.

Run: ``.venv/bin/python bench/bench_sweep_report.py [--cases N]`` after
``source scripts/env.sh``. Prints figures; asserts nothing. Two tables of N
launches (default 10^5) with made-up KPIs and the cases beyond mu = 2 tan(alpha)
self-locked: a grid (mu x alpha x engine inertia, drawn as medians per cell) and a
random design (a scatter and the Monte Carlo). Each report runs in a child
process that prints its own peak resident memory (``ru_maxrss``); the time
includes starting Python and importing matplotlib.
"""

import argparse
from pathlib import Path
import subprocess
import sys
import tempfile
import time

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import yaml

ROOT = Path(__file__).resolve().parent.parent
MU = 'model.clutch.friction_coefficient'
ALPHA = 'model.plate.inclined_angle_deg'
INERTIA = 'plant_sim:model.drivetrain.engine_inertia'


def write_table(path, kind, n):
    """Write a results directory of about ``n`` synthetic launches of a design ``kind``."""
    if kind == 'grid':
        side = max(2, round((n / 2) ** (1 / 3)))
        axes = (np.linspace(0.27, 0.6, 2 * side), np.linspace(8.0, 20.0, side),
                np.linspace(0.2, 0.4, side))
        mu, alpha, inertia = (g.ravel() for g in np.meshgrid(*axes, indexing='ij'))
    else:
        rng = np.random.default_rng(0)
        mu, alpha, inertia = (rng.uniform(0.27, 0.6, n), rng.uniform(8.0, 20.0, n),
                              rng.uniform(0.2, 0.4, n))
    count = mu.size
    locked = mu >= 2.0 * np.tan(np.radians(alpha))
    gap = np.maximum(2.0 * np.tan(np.radians(alpha)) - mu, 1e-9)
    table = pa.table({
        'case_id': np.arange(count), 'scenario': ['launch'] * count, MU: mu, ALPHA: alpha,
        INERTIA: inertia, 'status': np.where(locked, 'self_locked', 'ok'),
        'reason': np.where(locked, 'negative amplification', ''),
        'sync_time_s': 6.0 + mu + inertia, 'max_power_w': 1400.0 + 10.0 * alpha,
        'slip_energy_j': 400.0 + 100.0 * inertia, 'peak_current_a': 10.0 - 10.0 * mu,
        'engaged_time_s': 6.3 + mu + inertia, 'tracking_rms_rad': 0.007 + 0.001 * inertia,
        'amplification_ratio': np.where(locked, -1.0, mu / gap), 'self_locked': locked,
        'diverged': np.zeros(count, dtype=bool)})
    path.mkdir(parents=True)
    pq.write_table(table, path / 'cases.parquet')
    (path / 'sweep.yaml').write_text(yaml.safe_dump({'kind': kind, 'scenarios': ['launch']}))
    return count


def main():
    """Write the tables, time the reports and print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--cases', type=int, default=100000,
                        help='cases per table (default 100000)')
    opts = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        print(f'{"design":<8} {"cases":>8} {"report [s]":>11} {"peak RSS [MB]":>14}  figures')
        for kind in ('grid', 'random'):
            path = Path(tmp) / kind
            count = write_table(path, kind, opts.cases)
            code = ('import resource, sys; from clutch_actuator.sweep.report import main; '
                    f'code = main([{str(path)!r}]); '
                    'print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss); sys.exit(code)')
            started = time.perf_counter()
            done = subprocess.run([sys.executable, '-c', code], cwd=ROOT, capture_output=True,
                                  text=True)
            wall = time.perf_counter() - started
            lines = done.stdout.strip().splitlines()
            if done.returncode != 0 or len(lines) < 2:
                print(f'{kind:<8} {count:>8} failed: {done.stderr.strip()}')
                continue
            rss = int(lines[-1]) / 1024
            print(f'{kind:<8} {count:>8} {wall:>11.1f} {rss:>14.0f}  '
                  f'{lines[0].split(": ", 1)[-1]}')


if __name__ == '__main__':
    main()
