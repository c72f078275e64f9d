# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
What the realtime.* settings buy on this machine: 1 kHz loop periods with and without them.

Run: ``source scripts/env.sh && python bench/bench_realtime.py`` (``--quick`` for a
smoke run). Prints figures; asserts nothing. Each case runs in a process of
its own, which applies the settings with ``apply_realtime`` (as a node does)
and then runs a 1 kHz loop: a bare ``time.sleep(0.001)`` loop, and an rclpy
1 ms timer on the executor the nodes use (``make_executor`` driven by
``spin_until_complete``). The load is one busy Python process per core at
normal priority (SCHED_OTHER, nice 0), started before and stopped after the
loaded cases. A setting the machine refuses is printed with its reason.
"""

import argparse
import json
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

CHILD = r"""
import json, sys, time
settings, loop, duration = json.loads(sys.argv[1]), sys.argv[2], float(sys.argv[3])

class Log:
    lines = []
    def info(self, message): pass
    def warning(self, message): self.lines.append(message)

from clutch_actuator.nodes.realtime import apply_realtime
report = apply_realtime(settings, Log())
stamps = []
if loop == 'sleep':
    end = time.perf_counter() + duration
    while time.perf_counter() < end:
        time.sleep(0.001)
        stamps.append(time.perf_counter())
else:
    import rclpy
    from rclpy.signals import SignalHandlerOptions
    from rclpy.task import Future
    from clutch_actuator.nodes.common import make_executor, spin_until_complete
    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node('bench_realtime', context=context)
    node.create_timer(0.001, lambda: stamps.append(time.perf_counter()))
    executor = make_executor(context)
    executor.add_node(node)
    spin_until_complete(executor, context, Future(), timeout_sec=duration)
    executor.shutdown()
    node.destroy_node()
    rclpy.try_shutdown(context=context)
print(json.dumps({'stamps': stamps, 'applied': report.applied, 'refused': report.refused,
                  'scheduling': report.scheduling, 'cpus': report.cpus,
                  'locked': report.locked, 'kernel': report.kernel}))
"""

BUSY = 'while True: pass'

CASES = [
    ('no added load, defaults', False, {}),
    ('loaded, defaults (SCHED_OTHER)', True, {}),
    ('loaded, realtime.priority 50', True, {'realtime.priority': 50}),
    ('loaded, priority 50 + lock_memory + cpu_affinity', True,
     {'realtime.priority': 50, 'realtime.lock_memory': True}),
]


def run_case(settings, loop, duration):
    done = subprocess.run([sys.executable, '-c', CHILD, json.dumps(settings), loop,
                           str(duration)], capture_output=True, text=True,
                          timeout=duration + 120)
    if done.returncode != 0:
        raise SystemExit(f'bench_realtime: case failed: {done.stderr.strip()[-500:]}')
    return json.loads(done.stdout.strip().splitlines()[-1])


def period_figures(stamps):
    periods = sorted((b - a) * 1e3 for a, b in zip(stamps, stamps[1:]))
    if not periods:
        return 'no periods'
    n = len(periods)
    over = sum(p > 1.5 for p in periods)
    return (f'{periods[n // 2]:.3f} / {periods[min(n - 1, int(0.99 * n))]:.3f} / '
            f'{periods[-1]:.2f} ms, > 1.5 ms: {over} of {n} ({100.0 * over / n:.2f} %)')


def start_load():
    return [subprocess.Popen([sys.executable, '-c', BUSY]) for _ in range(os.cpu_count() or 1)]


def stop_load(procs):
    for proc in procs:
        proc.send_signal(signal.SIGTERM)
    for proc in procs:
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--duration', type=float, default=10.0, help='seconds per case')
    parser.add_argument('--quick', action='store_true', help='2 s per case')
    opts = parser.parse_args()
    duration = 2.0 if opts.quick else opts.duration
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('ROS_DOMAIN_ID', str(150 + os.getpid() % 80))
    cpu = max(os.sched_getaffinity(0))
    CASES[-1][2]['realtime.cpu_affinity'] = str(cpu)
    print(f'{os.cpu_count()} CPUs, kernel {os.uname().release}, {duration:g} s per case, '
          f'load: {os.cpu_count()} busy processes at SCHED_OTHER nice 0')
    print('period p50 / p99 / max of a 1 kHz loop')
    load = []
    try:
        for title, loaded, settings in CASES:
            if loaded and not load:
                load = start_load()
                time.sleep(0.5)
            print(f'\n{title}')
            for loop in ('sleep', 'rclpy'):
                result = run_case(settings, loop, duration)
                print(f'  {loop:5s} {period_figures(result["stamps"])}')
            print(f'        in force: {result["scheduling"]}, CPUs {result["cpus"]}, locked '
                  f'{result["locked"]}, {result["kernel"]} kernel')
            for name, reason in result['refused'].items():
                print(f'        {name} not applied: {reason}')
    finally:
        stop_load(load)


if __name__ == '__main__':
    main()
