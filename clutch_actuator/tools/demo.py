# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The main job: the paper's experiments through the node graph on the simulated plant.

``ros2 run clutch_actuator demo [--out DIR] [--scenario NAME ...]`` runs the
scenarios of :mod:`clutch_actuator.scenarios` (``free_motion``, ``launch``,
``reverse``) in lockstep simulated time, each with engagement commanded on
``engagement_command`` as a user would, and records a bag per scenario in
``<out>/<scenario>/`` (rosbag2, MCAP). Then it analyses the bags: ``report.md``
with the paper's figures (PNG) and Table II, ``analysis.json``, and
``metrics.json`` keyed by scenario name (the live KPIs, and per engagement
those read back from the bag). ``--no-record`` skips bags and report.
"""

import argparse
import json
from pathlib import Path
import shutil
import sys

from clutch_actuator.core.errors import ClutchActuatorError
from clutch_actuator.scenarios import run_scenario, SCENARIOS
import rclpy

COLUMNS = [('kiss_time_s', 'kiss s', '{:.3f}'), ('sync_time_s', 'sync s', '{:.3f}'),
           ('tracking_rms_rad', 'rms err rad', '{:.4f}'),
           ('steady_state_error_rad', 'ss err rad', '{:.4f}'),
           ('max_power_w', 'max P W', '{:.0f}'), ('slip_energy_j', 'slip E J', '{:.0f}'),
           ('peak_current_a', 'peak I A', '{:.2f}'), ('max_voltage_v', 'max V', '{:.2f}'),
           ('final_state', 'final', '{}'), ('real_time_factor', 'x real time', '{:.1f}')]


def _cell(fmt, value):
    return '-' if value is None else fmt.format(value)


def main(args=None):
    """Run the scenarios; return 0 when all ran, 1 otherwise."""
    argv = sys.argv if args is None else args
    parser = argparse.ArgumentParser(prog='demo', description=__doc__.splitlines()[1])
    parser.add_argument('--out', default='out/demo', help='output folder (default: out/demo)')
    parser.add_argument('--scenario', action='append', choices=sorted(SCENARIOS),
                        help='run only this scenario (repeatable)')
    parser.add_argument('--params-file', help='ROS params file (default: the packaged one)')
    parser.add_argument('--no-record', action='store_true',
                        help='do not record bags (and write no report)')
    opts = parser.parse_args(rclpy.utilities.remove_ros_args(argv)[1:])
    out = Path(opts.out)
    out.mkdir(parents=True, exist_ok=True)
    metrics, bags = {}, {}
    try:
        for name in opts.scenario or list(SCENARIOS):
            print(f'{name}: {SCENARIOS[name].description} ...', flush=True)
            bag = None
            if not opts.no_record:
                bag = out / name
                if bag.exists():
                    shutil.rmtree(bag)       # a previous demo run's bag
                bags[name] = bag
            metrics[name], _, _ = run_scenario(name, opts.params_file, bag=bag)
    except (ClutchActuatorError, ValueError) as err:
        print(f'demo: error: {err}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    widths = [max(len(h), 9) for _, h, _ in COLUMNS]
    print('\n' + 'scenario'.ljust(12) + ' '.join(h.rjust(w) for (_, h, _), w in
                                                 zip(COLUMNS, widths)))
    for name, m in metrics.items():
        print(name.ljust(12) + ' '.join(_cell(fmt, m.get(key)).rjust(w)
                                        for (key, _, fmt), w in zip(COLUMNS, widths)))
    if bags:
        analysis = write_report(bags, out)
        for name, entry in analysis.get('bags', {}).items():
            if name in metrics:
                metrics[name]['engagements'] = entry['engagements']
                metrics[name]['bag'] = entry['path']
        print(f'wrote {out / "report.md"} and the figures')
    (out / 'metrics.json').write_text(json.dumps(metrics, indent=2, sort_keys=True) + '\n')
    print(f'wrote {out / "metrics.json"}')
    return 0


def write_report(bags, out):
    """Analyse the scenario bags into ``out`` (report.md, PNGs, analysis.json)."""
    from clutch_actuator.analysis.bagdata import read_bag
    from clutch_actuator.analysis.report import analyze
    data = [read_bag(path) for path in bags.values()]
    return analyze(data, out, metrics_file='analysis.json')


if __name__ == '__main__':
    sys.exit(main())
