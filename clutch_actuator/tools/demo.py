# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The main job: the paper's experiments through the node graph on the simulated plant.

``ros2 run clutch_actuator demo [--out DIR] [--scenario NAME ...] [--backend can]``
runs the open-loop ``identification`` tests (Sec. V-B: the actuator program and
the motor alone, under the safety limits of ``identification_driver``,
:mod:`clutch_actuator.identification.scenario`) and the scenarios of
:mod:`clutch_actuator.scenarios` (``free_motion``, ``launch``, ``reverse``) in
lockstep simulated time, engagement commanded on ``engagement_command`` as a
user would, and records a bag per scenario in ``<out>/<scenario>/`` (rosbag2,
MCAP). The actuator is ``plant_sim``, or with ``--backend can`` ``can_bridge``
and ``amplifier_emulator`` on a virtual CAN bus of each run's own (the same
frames a rig's amplifier speaks). ``identify`` turns the identification bags into
``identified.yaml``. Then it analyses the bags: ``report.md``
with the paper's figures (PNG) and Table II, ``analysis.json``, and
``metrics.json`` keyed by scenario name (the live KPIs, and per engagement
those read back from the bag; a KPI that does not apply, such as the max power
of ``free_motion``, is null). ``--no-record`` skips bags and report.
"""

import argparse
import json
import os
from pathlib import Path
import shutil
import sys

from clutch_actuator.core.config import default_config_path, warn_to_stderr
from clutch_actuator.core.errors import ClutchActuatorError
from clutch_actuator.core.experiments import PAPER_SCENARIOS
from clutch_actuator.nodes.bringup import DEFAULT_NAMESPACE
from clutch_actuator.nodes.cli import check_params_file, non_ros_args, tool_text
from clutch_actuator.scenarios import run_scenario, SCENARIOS

COLUMNS = [('kiss_time_s', 'kiss s', '{:.3f}'), ('sync_time_s', 'sync s', '{:.3f}'),
           ('tracking_rms_rad', 'rms err rad', '{:.4f}'),
           ('steady_state_error_rad', 'ss err rad', '{:.4f}'),
           ('max_power_w', 'max P W', '{:.0f}'), ('slip_energy_j', 'slip E J', '{:.0f}'),
           ('peak_current_a', 'peak I A', '{:.2f}'), ('max_voltage_v', 'max V', '{:.2f}'),
           ('final_state', 'final', '{}'), ('real_time_factor', 'x real time', '{:.1f}')]


# The nodes the scenarios create (in DEFAULT_NAMESPACE), whose parameters the file may set:
# plant_sim, or can_bridge and amplifier_emulator with --backend can.
DEMO_NODES = ('plant_sim', 'controller', 'supervisor', 'can_bridge', 'amplifier_emulator',
              'identification_driver', 'recorder')
BACKENDS = ('sim', 'can')


def _cell(fmt, value):
    return '-' if value is None else fmt.format(value)


def main(args=None):
    """Run the scenarios; return 0 when all ran, 1 otherwise."""
    argv = sys.argv if args is None else args
    parser = argparse.ArgumentParser(
        allow_abbrev=False, prog='demo', description=__doc__.splitlines()[1],
        epilog=tool_text('--params-file', checked=(
            'any block the scenario nodes read (' + ', '.join(DEMO_NODES) + ')')),
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--out', default='out/demo', help='output folder (default: out/demo)')
    parser.add_argument('--scenario', action='append', choices=sorted(ALL),
                        help='run only this scenario (repeatable)')
    parser.add_argument('--params-file', help='ROS params file (default: the packaged one)')
    parser.add_argument('--backend', choices=BACKENDS, default='sim',
                        help='sim: plant_sim; can: can_bridge and amplifier_emulator on a '
                        'virtual CAN bus of each run (default sim)')
    parser.add_argument('--no-record', action='store_true',
                        help='do not record bags (and write no report)')
    parser.add_argument('--domain-id', type=int, default=None, metavar='N',
                        help='ROS domain of the lockstep runs (default: one of their own, '
                        '150 + pid %% 80, so a graph in your domain never meets them)')
    opts = parser.parse_args(non_ros_args(argv)[1:])
    if len(non_ros_args(argv)) != len(argv):
        parser.error('demo takes no ROS arguments (--ros-args ...); give the params file '
                     'with --params-file FILE')
    domain = private_domain() if opts.domain_id is None else opts.domain_id
    if not 0 <= domain <= 232:
        parser.error(f'--domain-id {domain}: expected 0 to 232')
    try:
        check_params_file(opts.params_file or default_config_path(), DEMO_NODES,
                          DEFAULT_NAMESPACE, warn_to_stderr('demo'))
    except ClutchActuatorError as err:
        print(f'demo: error: {err}', file=sys.stderr)
        return 2
    out = Path(opts.out)
    out.mkdir(parents=True, exist_ok=True)
    metrics, bags = {}, {}
    try:
        for name in opts.scenario or DEFAULT:
            print(f'{name}: {ALL[name]} ...', flush=True)
            bag = None
            if not opts.no_record:
                bag = out / name
                if bag.exists():
                    shutil.rmtree(bag)       # a previous demo run's bag
                bags[name] = bag
            if name in IDENTIFICATION:
                metrics[name] = run_open_loop(name, opts.params_file, bag, domain,
                                              backend=opts.backend)
            else:
                metrics[name], _, _ = run_scenario(name, opts.params_file, bag=bag,
                                                   domain_id=domain, backend=opts.backend)
                drop_inapplicable(SCENARIOS[name], metrics[name])
            metrics[name]['backend'] = opts.backend
    except (ClutchActuatorError, ValueError) as err:
        print(f'demo: error: {err}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    widths = [max(len(h), 9) for _, h, _ in COLUMNS]
    print('\n' + 'scenario'.ljust(22) + ' '.join(h.rjust(w) for (_, h, _), w in
                                                 zip(COLUMNS, widths)))
    for name, m in metrics.items():
        print(name.ljust(22) + ' '.join(_cell(fmt, m.get(key)).rjust(w)
                                        for (key, _, fmt), w in zip(COLUMNS, widths)))
    if 'identification' in bags and 'identification_motor' in bags:
        metrics['identification']['identified'] = identify_bags(bags, out, opts.params_file)
    if bags:
        analysis = write_report(bags, out)
        for name, entry in analysis.get('bags', {}).items():
            if name in metrics:
                metrics[name]['engagements'] = entry['engagements']
                metrics[name]['bag'] = entry['path']
                metrics[name]['description'] = entry['description']
        print(f'wrote {out / "report.md"} and the figures')
    (out / 'metrics.json').write_text(json.dumps(metrics, indent=2, sort_keys=True) + '\n')
    print(f'wrote {out / "metrics.json"}')
    return 0


IDENTIFICATION = {
    'identification': ('actuator', 'open-loop identification of the actuator: sines at 6 V '
                                   'and 3 V peak to peak and a PRBS (Fig. 13)'),
    'identification_motor': ('motor', 'open-loop identification of the motor alone: '
                                      '0.15 Hz sines at 6 V and 3 V peak to peak, PRBS'),
}
ALL = {**{name: desc for name, (_, desc) in IDENTIFICATION.items()},
       **{name: sc.description for name, sc in SCENARIOS.items()}}
DEFAULT = [*IDENTIFICATION, *PAPER_SCENARIOS]
"""What runs without --scenario: the identification runs and the paper's experiments."""


def drop_inapplicable(scenario, metrics):
    """
    Set the live KPIs that do not apply to a scenario to None (shown as "-"), never 0.

    A scenario that commands no LAUNCH has no engagement: no kiss point, lock-up,
    transmitted power, slip energy or jerk (``free_motion``'s would read 0 W).

    :param scenario: :class:`~clutch_actuator.scenarios.Scenario`
    :param metrics: its live KPIs (changed in place)
    """
    from clutch_actuator.analysis.engagement import ENGAGEMENT_KPIS
    from clutch_actuator_interfaces.msg import EngagementCommand
    if any(cmd[1] == EngagementCommand.LAUNCH for cmd in scenario.commands):
        return metrics
    for key in ENGAGEMENT_KPIS:
        if key in metrics:
            metrics[key] = None
    return metrics


def private_domain():
    """Return the demo's own ROS domain: 150 + pid % 80 (lockstep runs need nobody else)."""
    return 150 + os.getpid() % 80


def run_open_loop(name, params_file, bag, domain_id=None, backend='sim'):
    """
    Run one identification program through the actuator; return its summary.

    :raises IdentificationError: a safety limit stopped the program (the bag is kept)
    """
    import time
    from clutch_actuator.identification.fit import IdentificationError
    from clutch_actuator.identification.scenario import run_identification
    started = time.monotonic()
    data = run_identification(params_file, setup=IDENTIFICATION[name][0], bag=bag,
                              domain_id=domain_id, backend=backend)
    wall = time.monotonic() - started
    if data['stop'] is not None:
        raise IdentificationError(f'{name}: stopped: {data["stop"].message}'
                                  + (f' (bag {bag})' if bag is not None else ''))
    duration = float(data['t'][-1] - data['t'][0]) if data['t'].size else 0.0
    return {'samples': int(data['t'].size), 'duration_s': duration,
            'max_voltage_v': float(max(abs(data['voltage']))),
            'position_range_rad': [float(min(data['position'])), float(max(data['position']))],
            'peak_current_a': data['result']['peak_current_a'],
            'wall_time_s': wall, 'real_time_factor': duration / wall if wall > 0 else None}


def identify_bags(bags, out, params_file):
    """Run ``identify`` on the identification bags; return where the result went."""
    from clutch_actuator.tools import identify
    target = out / 'identified.yaml'
    argv = [str(bags['identification']), '--motor', str(bags['identification_motor']),
            '--out', str(target)] + (['--params', params_file] if params_file else [])
    code = identify.main(argv)
    return {'params_file': str(target) if code == 0 else None, 'exit_code': code}


def write_report(bags, out):
    """
    Analyse the scenario bags into ``out`` (report.md, PNGs, analysis.json).

    Each bag is described by its data (:mod:`clutch_actuator.analysis.description`),
    not by its scenario's name: the identification bags are open loop because their
    reference does not move, and a figure whose needs a bag does not meet is listed
    in the report with the reason.
    """
    from clutch_actuator.analysis.bagdata import read_bag
    from clutch_actuator.analysis.report import analyze
    data = [read_bag(path) for path in bags.values()]
    return analyze(data, out, metrics_file='analysis.json')


if __name__ == '__main__':
    sys.exit(main())
