# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Command-line costs: ``--help`` of every executable, a refused params file, the strict check.

Run: ``source scripts/env.sh && python bench/bench_cli.py [--repeat N]``. Prints
figures; asserts nothing. Executables run as ``ros2 run`` runs them
(``scripts/ros2 run clutch_actuator <exe>``), one at a time, wall time from
start to exit; the strict check is timed in-process.
"""

import argparse
import os
from pathlib import Path
import resource
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from clutch_actuator.core.config import (  # noqa: E402
    check_entries, ros_argument_entries)
from clutch_actuator.nodes.cli import node_specs, package_parameter_names  # noqa: E402

EXECUTABLES = ('plant_sim', 'controller', 'supervisor', 'can_bridge', 'amplifier_emulator',
               'recorder', 'bringup', 'engage', 'demo', 'design', 'identify', 'analyze')
CONFIG = ROOT / 'config' / 'clutch_actuator.yaml'


def wall(cmd, env):
    """Run ``cmd``; return (wall s, CPU s of the child, CompletedProcess)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    result = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=120)
    seconds = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime
    return seconds, cpu, result


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--repeat', type=int, default=5, help='runs per figure')
    args = parser.parse_args()
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    env.setdefault('ROS_DOMAIN_ID', str(150 + os.getpid() % 80))
    ros2 = [str(ROOT / 'scripts' / 'ros2'), 'run', 'clutch_actuator']
    print(f'--help, to exit 0: wall median / max, CPU median (of {args.repeat} runs):')
    for exe in EXECUTABLES:
        times, cpus = [], []
        for _ in range(args.repeat):
            seconds, cpu, result = wall(ros2 + [exe, '--help'], env)
            assert result.returncode == 0, result.stderr
            times.append(seconds)
            cpus.append(cpu)
        lines = len(result.stdout.splitlines())
        print(f'  {exe:<20} {statistics.median(times):5.2f} / {max(times):5.2f} s, CPU '
              f'{statistics.median(cpus):5.2f} s  ({lines} lines)')
    with tempfile.TemporaryDirectory() as tmp:
        typo = Path(tmp) / 'typo.yaml'
        typo.write_text(CONFIG.read_text().replace('friction_coefficient: 0.38',
                                                   'friction_coeficient: 0.38'))
        cases = {
            'plant_sim, typo in /**': ['plant_sim', '--ros-args', '--params-file', str(typo)],
            'bringup, -p on a node-block value': [
                'bringup', '--ros-args', '--params-file', str(CONFIG), '-p',
                'supervisor.sensor_timeout:=0.5'],
            'plant_sim, missing file': ['plant_sim', '--ros-args', '--params-file',
                                        str(Path(tmp) / 'missing.yaml')],
        }
        print(f'refused start, to exit 2: wall median / max, CPU median (of {args.repeat}):')
        for name, cmd in cases.items():
            times, cpus = [], []
            for _ in range(args.repeat):
                seconds, cpu, result = wall(ros2 + cmd, env)
                assert result.returncode == 2, result.stderr
                times.append(seconds)
                cpus.append(cpu)
            print(f'  {name:<36} {statistics.median(times):5.2f} / {max(times):5.2f} s, CPU '
                  f'{statistics.median(cpus):5.2f} s')
    entries = ros_argument_entries(['--ros-args', '--params-file', str(CONFIG)])
    declared = {spec.name for spec in node_specs('supervisor')}
    package_parameter_names()
    start = time.perf_counter()
    for _ in range(100):
        entries = ros_argument_entries(['--ros-args', '--params-file', str(CONFIG)])
    parse = (time.perf_counter() - start) / 100
    start = time.perf_counter()
    for _ in range(100):
        check_entries(entries, '/clutch/supervisor', declared, package_parameter_names)
    check = (time.perf_counter() - start) / 100
    print(f'strict check of config/clutch_actuator.yaml ({len(entries)} entries): parse '
          f'{parse * 1e3:.1f} ms, check for the supervisor {check * 1e3:.2f} ms')


if __name__ == '__main__':
    main()
