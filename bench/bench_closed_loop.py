# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Real-time factor of the ROS-free closed loop per scenario, on one core.

Run: ``.venv/bin/python bench/bench_closed_loop.py [--runs N] [--graph]`` after
``source scripts/env.sh``. Prints figures; asserts nothing. The process is
pinned to one CPU (``--cpu``, default 0). Per scenario: the first run in the
process (numba's compiled kernels loaded from the cache or compiled), then the
median, min and max of ``--runs`` runs: the real-time factor (simulated over
wall time; target >= 30) and the wall time per 1 ms sample. ``--graph`` also
runs each scenario once through the node graph in lockstep
(``run_scenario``), the path this replaces for design studies.
"""

import argparse
import os
from pathlib import Path
import statistics
import sys
import time

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))   # the source tree's package, as bench_graph.py uses

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

from clutch_actuator.core.closed_loop import simulate  # noqa: E402
from clutch_actuator.core.experiments import SCENARIOS  # noqa: E402

TARGET = 30.0
HEAT_WEAR = {'model.thermal.enabled': True, 'model.wear.enabled': True}


def main():
    """Run the scenarios and print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--runs', type=int, default=5, help='runs per scenario (default 5)')
    parser.add_argument('--cpu', type=int, default=0, help='CPU to pin to (default 0; -1: none)')
    parser.add_argument('--scenario', action='append', choices=sorted(SCENARIOS),
                        help='scenario to run (repeatable; default: all)')
    parser.add_argument('--graph', action='store_true',
                        help='also run each scenario once through the graph in lockstep')
    parser.add_argument('--heat-wear', action='store_true',
                        help='with the clutch heat and wear model on (model.thermal.enabled, '
                        'model.wear.enabled)')
    opts = parser.parse_args()
    if opts.runs < 1:
        parser.error('--runs must be at least 1')
    if opts.cpu >= 0:
        try:
            os.sched_setaffinity(0, {opts.cpu})
        except OSError as err:
            parser.error(f'--cpu {opts.cpu}: {err}')
    names = opts.scenario or list(SCENARIOS)
    overrides = HEAT_WEAR if opts.heat_wear else None
    print(f'ROS-free closed loop, {opts.runs} runs per scenario, pinned to CPU {opts.cpu}; '
          f'load average {os.getloadavg()[0]:.1f} (target: real-time factor >= {TARGET:g})'
          + ('; clutch heat and wear on' if opts.heat_wear else ''))
    for name in names:
        duration = SCENARIOS[name].duration
        first = time.perf_counter()
        simulate(name, overrides)
        first = time.perf_counter() - first
        factors, per_sample = [], []
        for _ in range(opts.runs):
            result = simulate(name, overrides)
            factors.append(result.metrics['real_time_factor'])
            per_sample.append(1e6 * result.metrics['wall_time_s'] / result.metrics['samples'])
        line = (f'  {name:<12} {duration:4.1f} s simulated: real-time factor '
                f'{statistics.median(factors):5.1f} x (min {min(factors):.1f}, max '
                f'{max(factors):.1f}), {statistics.median(per_sample):5.1f} us per sample; '
                f'first run {first:.2f} s')
        if opts.graph:
            from clutch_actuator.scenarios import run_scenario
            metrics, _, _ = run_scenario(name, wall_timeout=300.0)
            line += f'; graph in lockstep {metrics["real_time_factor"]:.1f} x'
        print(line, flush=True)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
