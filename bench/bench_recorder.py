# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Recorder under load: the graph in real time at 1 kHz with the recorder, one process.

Run: ``.venv/bin/python bench/bench_recorder.py [--duration S] [--baseline S]
[--keep DIR]`` after ``source scripts/env.sh``. Prints figures; asserts nothing.

``build_graph`` (plant_sim, controller, supervisor in ``/clutch``, real time,
the packaged params file), a :class:`RecorderNode` with its default topics and a
command node cycling LAUNCH / DISENGAGE (``graph_probe.EngagementCycler``)
share one EventsExecutor for ``--duration`` seconds (60 by default). Printed:

* per topic, recorded vs published: from the ``sequence`` numbers for
  actuator_state, controller_state and position_target (the recorder's own
  accounting), from the publishing nodes' counters for the other control-rate
  topics;
* the messages in the closed bag (MCAP summary statistics) against the counts;
* CPU of the process (user + system over wall time, 100 % = one core), and the
  time spent in the recorder's message callbacks;
* with ``--baseline S``: the same graph without the recorder for S seconds first.

The target is keeping at least 99.9 % of the 1 kHz messages over 60 s.
"""

import argparse
import os
from pathlib import Path
import shutil
import sys
import tempfile
import time

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))   # the source tree's package, as bench_graph.py uses

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

from clutch_actuator.core.config import default_config_path  # noqa: E402
from clutch_actuator.nodes.bringup import build_graph, DEFAULT_NAMESPACE  # noqa: E402
from clutch_actuator.nodes.common import make_executor  # noqa: E402
from clutch_actuator.nodes.recorder import RecorderNode  # noqa: E402
from graph_probe import EngagementCycler, GraphProbe, own_cpu_seconds  # noqa: E402
from mcap.reader import make_reader  # noqa: E402
import rclpy  # noqa: E402
from rclpy.context import Context  # noqa: E402

TARGET_KEPT = 99.9


def _init(domain_id):
    context = Context()
    rclpy.init(args=['--ros-args', '--params-file', str(default_config_path())],
               context=context, domain_id=domain_id)
    return context


def _teardown(context, executor, nodes):
    try:
        if executor is not None:
            executor.shutdown()
        for node in nodes:
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


def _spin(executor, seconds, cycler=None):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.01)
        if cycler is not None:
            cycler.poll()


def run(duration, domain_id, bag=None):
    """
    Run the graph (and the recorder unless ``bag`` is None) for ``duration`` s of wall time.

    :return: dict of figures
    """
    context = _init(domain_id)
    nodes, executor, recorder = [], None, None
    timing = {'calls': 0, 'seconds': 0.0}
    try:
        if bag is not None:
            recorder = RecorderNode(bag, params_file=str(default_config_path()),
                                    context=context)
            inner = recorder._on_message

            def timed(topic, raw):
                start = time.perf_counter()
                inner(topic, raw)
                timing['seconds'] += time.perf_counter() - start
                timing['calls'] += 1
            recorder._on_message = timed   # the subscriptions look it up at each call
            nodes.append(recorder)
        graph = build_graph(context, namespace=DEFAULT_NAMESPACE)
        nodes += graph
        probe = GraphProbe(DEFAULT_NAMESPACE, listen=False, context=context)
        nodes.append(probe)
        executor = make_executor(context)
        for node in nodes:
            executor.add_node(node)
        deadline = time.monotonic() + 30.0
        while not probe.supervisor_matched() and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.01)
        _spin(executor, 1.0)            # warm-up: discovery, first samples
        cycler = EngagementCycler(probe, first_launch=1.0)
        cycler.start()
        plant, controller, supervisor = graph
        start_counts = (plant.samples, controller.sequence, supervisor.sequence)
        cpu0, wall0 = own_cpu_seconds(), time.monotonic()
        _spin(executor, duration, cycler)
        cpu, wall = own_cpu_seconds() - cpu0, time.monotonic() - wall0
        out = {'wall_s': wall, 'cpu_percent': 100.0 * cpu / wall,
               'plant_samples': plant.samples - start_counts[0],
               'commands': [name for _, name in cycler.sent],
               'transitions': [name for _, name, _ in probe.transitions]}
        if recorder is not None:
            report = recorder.close()
            out['report'] = report
            out['published'] = {'joint_states': plant.samples, 'drivetrain_state':
                                plant.samples, 'actuator_state': plant.truth_sequence,
                                'motor_voltage': controller.sequence,
                                'controller_state': controller.sequence,
                                'position_target': supervisor.sequence}
            out['callback_us'] = 1e6 * timing['seconds'] / max(1, timing['calls'])
            out['callback_percent'] = 100.0 * timing['seconds'] / wall
            out['calls'] = timing['calls']
    finally:
        _teardown(context, executor, nodes)
    if recorder is not None:
        (path,) = Path(bag).glob('*.mcap')
        with path.open('rb') as stream:
            summary = make_reader(stream).get_summary()
        channels = {c.id: c.topic for c in summary.channels.values()}
        out['in_bag'] = {channels[cid]: n for cid, n in
                         summary.statistics.channel_message_counts.items()}
        out['chunks'] = summary.statistics.chunk_count
        out['bag_mb'] = path.stat().st_size / 1e6
    return out


def _print(result, duration):
    report = result['report']
    rate = result['plant_samples'] / result['wall_s']
    print(f'graph + recorder, real time, {duration:.0f} s ({result["plant_samples"]} plant '
          f'samples, {rate:.1f} Hz); commands {", ".join(result["commands"]) or "none"}')
    print(f'  {"topic":<26} {"recorded":>9} {"published":>10} {"kept":>9}  in bag  source')
    worst = 100.0
    for name, entry in report['topics'].items():
        short = name.rsplit('/', 1)[-1]
        in_bag = result['in_bag'].get(name, 0)
        if entry.get('published'):
            published, kept, source = entry['published'], entry['kept'], 'sequence'
        elif short in result['published'] and name.startswith(DEFAULT_NAMESPACE + '/'):
            published, kept, source = result['published'][short], entry['recorded'], \
                'node counter'
        else:
            print(f'  {name:<26} {entry["recorded"]:>9} {"":>10} {"":>9}  {in_bag:>6}')
            continue
        pct = 100.0 * min(kept, published) / published if published else float('nan')
        worst = min(worst, pct)
        print(f'  {name:<26} {entry["recorded"]:>9} {published:>10} {pct:>8.3f}%  '
              f'{in_bag:>6}  {source}')
    print(f'  worst kept {worst:.3f} % (target >= {TARGET_KEPT} %): '
          f'{"met" if worst >= TARGET_KEPT else "NOT met"}')
    print(f'  bag {result["bag_mb"]:.1f} MB in {result["chunks"]} chunks '
          f'({result["bag_mb"] / result["wall_s"]:.2f} MB/s, a chunk every '
          f'{result["wall_s"] / max(1, result["chunks"]):.2f} s)')
    print(f'  CPU of the process {result["cpu_percent"]:.1f} % of a core; recorder callbacks '
          f'{result["callback_us"]:.1f} us/message x {result["calls"] / result["wall_s"]:.0f}'
          f'/s = {result["callback_percent"]:.1f} %')


def main():
    """Run the benchmark and print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--duration', type=float, default=60.0,
                        help='recording time [s] (default 60)')
    parser.add_argument('--baseline', type=float, default=0.0,
                        help='first run the graph without the recorder for this long [s]')
    parser.add_argument('--keep', metavar='DIR', help='write the bag here and keep it')
    parser.add_argument('--domain-id', type=int, default=os.getpid() % 100 + 101,
                        help='ROS domain of the run (default: from the pid)')
    opts = parser.parse_args()
    if not opts.duration > 0 or opts.baseline < 0:
        parser.error('--duration must be > 0 and --baseline >= 0')
    if opts.baseline > 0:
        base = run(opts.baseline, opts.domain_id)
        print(f'graph alone, real time, {opts.baseline:.0f} s: CPU {base["cpu_percent"]:.1f} % '
              f'of a core, {base["plant_samples"] / base["wall_s"]:.1f} Hz')
    tmp = None
    if opts.keep:
        bag = Path(opts.keep)
    else:
        tmp = tempfile.mkdtemp(prefix='bench_recorder_')
        bag = Path(tmp) / 'bag'
    try:
        result = run(opts.duration, opts.domain_id, bag)
        _print(result, opts.duration)
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
