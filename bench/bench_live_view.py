# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
CPU the live view adds to the graph in real time at 1 kHz, with and without a client.

Run: ``.venv/bin/python bench/bench_live_view.py [--duration S] [--repeat N]`` after
``source scripts/env.sh``. Prints figures; asserts nothing. Each phase is one
short run (start-up, 1.5 s warm-up, then ``--duration`` seconds measured, 6 s
by default; under 15 s each):

* ``graph``: ``build_graph`` (plant_sim, controller, supervisor in ``/clutch``,
  real time, the packaged params file) on one EventsExecutor, as ``bringup``;
* ``+ untaken readers``: with a node that subscribes to the six 1 kHz topics
  and is never spun: what the publishers do for the live view's sampler
  (``actuator_state`` and ``controller_state`` built, one more reader served);
* ``+ live view, no client``: with :class:`LiveViewNode` on the same executor
  (``bringup --live-view``) and no client connected;
* ``+ client``: a Foxglove WebSocket client (``test/foxglove_ws.py``, in a
  process of its own, its CPU not counted) subscribed to the channels a layout
  reads (:mod:`clutch_actuator.live_layouts`: the rig layout, the default, and
  the sim layout, which adds ``actuator_state`` and ``controller_state``) with
  the 1 kHz topics sampled at the default 100 Hz, and to every channel taken
  message by message (``max_rate`` 0);
* ``live view as its own process``: the graph alone in this process,
  ``ros2 run clutch_actuator live_view`` beside it, without and with the
  client subscribed; both processes' CPU counted.

CPU is user + system time over wall time (100 % = one core). Two figures
per phase: what the live view itself uses (in this process: the CPU time of
its callbacks, ``time.thread_time``, plus that of the foxglove server's
threads; as its own process: that process), which the machine's other load
hardly moves; and the whole of this process (plus the live_view process),
against the ``graph`` phase, which also holds the publishers' extra work
(building actuator_state for a subscriber, sending to another process) but
moves by several percent with the machine's other load. The plant's sample rate and
the messages the client received per second are printed with each phase. The
machine's other load moves every figure by a few percent: compare phases of
one run.
"""

import argparse
import os
from pathlib import Path
import signal
import statistics
import subprocess
import sys
import time

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))   # the source tree's package, as bench_graph.py uses
sys.path.insert(0, str(ROOT / 'test'))     # foxglove_ws, the protocol client

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

from clutch_actuator.core.config import default_config_path  # noqa: E402
from clutch_actuator.live_layouts import layout, layout_topics  # noqa: E402
from clutch_actuator.nodes.bringup import build_graph, DEFAULT_NAMESPACE  # noqa: E402
from clutch_actuator.nodes.common import make_executor  # noqa: E402
from clutch_actuator.nodes.live_view import DEFAULT_MAX_RATE, LiveViewNode  # noqa: E402
from graph_probe import own_cpu_seconds, ProcessCpu  # noqa: E402
import rclpy  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

TARGET_PERCENT = 10.0
WARM_UP = 1.5

# The client process: connect, subscribe to everything, count messages, print the count.
CLIENT = r"""
import socket, sys, time
sys.path.insert(0, sys.argv[1])
from foxglove_ws import FoxgloveClient
host, port, seconds = '127.0.0.1', int(sys.argv[2]), float(sys.argv[3])
topics = set(sys.argv[4].split(',')) if len(sys.argv) > 4 else None
deadline = time.monotonic() + 20.0
while True:
    try:
        client = FoxgloveClient(host, port)
        break
    except OSError:
        if time.monotonic() > deadline:
            raise
        time.sleep(0.1)
end = time.monotonic() + 2.0
while time.monotonic() < end or not client.channels:
    client.sock.settimeout(0.2)
    try:
        client.next_event()
    except socket.timeout:
        pass
client.subscribe([cid for cid, c in client.channels.items()
                  if topics is None or c['topic'] in topics])
print('subscribed', flush=True)
count, first, last, start = 0, None, None, time.monotonic()
client.sock.settimeout(1.0)
while time.monotonic() - start < seconds:
    try:
        kind, _ = client.next_event()
    except socket.timeout:
        continue
    if kind == 'message':
        count += 1
        last = time.monotonic()
        if first is None:
            first = last
# The rate between the first and the last message (the graph stops before the client).
print('received', count - 1, (last or start) - (first or start), flush=True)
"""


def foxglove_thread_seconds():
    """Return the CPU time [s] of this process's foxglove server threads (tokio workers)."""
    total = 0
    for tid in os.listdir('/proc/self/task'):
        try:
            with open(f'/proc/self/task/{tid}/comm') as f:
                if not f.read().startswith('tokio-rt'):
                    continue
            with open(f'/proc/self/task/{tid}/stat') as f:
                rest = f.read().rsplit(')', 1)[1].split()
        except OSError:     # the thread ended
            continue
        total += int(rest[11]) + int(rest[12])      # utime, stime
    return total / ProcessCpu.TICK


class TimedLiveView(LiveViewNode):
    """The live view with the CPU time of its callbacks counted (``time.thread_time``)."""

    def __init__(self, *args, **kwargs):
        """Create the node; :attr:`callback_seconds` counts its callbacks' CPU time."""
        self.callback_seconds = 0.0
        self._inside = False
        super().__init__(*args, **kwargs)

    def _timed(self, method, *args):
        if self._inside:
            return method(*args)
        self._inside = True
        start = time.thread_time()
        try:
            return method(*args)
        finally:
            self.callback_seconds += time.thread_time() - start
            self._inside = False

    def _sample(self):
        return self._timed(super()._sample)

    def _on_message(self, served, raw):
        return self._timed(super()._on_message, served, raw)

    def _check_subscriptions(self):
        return self._timed(super()._check_subscriptions)


def _init(domain_id):
    context = Context()
    rclpy.init(args=['--ros-args', '--params-file', str(default_config_path())],
               context=context, domain_id=domain_id)
    return context


def _spin(executor, seconds):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.01)


def _client(port, seconds, topics=None):
    args = [sys.executable, '-c', CLIENT, str(ROOT / 'test'), str(port), str(seconds)]
    if topics is not None:
        args.append(','.join(topics))
    return subprocess.Popen(args, stdout=subprocess.PIPE, text=True)


def _client_rate(proc):
    out, _ = proc.communicate(timeout=30)
    for line in out.splitlines():
        if line.startswith('received'):
            _, count, seconds = line.split()
            return int(count) / max(float(seconds), 1e-9)
    return float('nan')


def untaken_readers(context):
    """Return a node with a subscription to each 1 kHz topic that nothing ever takes."""
    from clutch_actuator import graph
    from rclpy.node import Node
    node = Node('untaken_readers', namespace=DEFAULT_NAMESPACE, context=context)
    for entry in graph.TABLE:
        if entry.qos == 'CONTROL':
            node.create_subscription(entry.message_class(), entry.name, lambda raw: None,
                                     graph.qos_profile('CONTROL'), raw=True)
    return node


def run(duration, domain_id, live_view=False, client=False, max_rate=DEFAULT_MAX_RATE,
        separate=False, readers=False, topics=None):
    """
    Run one phase; return {'cpu': percent of a core, 'plant_hz': ..., 'client_hz': ...}.

    :param live_view: add the live view to this process's executor
    :param client: connect a client, subscribed to every channel
    :param max_rate: the live view's ``max_rate`` [Hz]
    :param separate: run the live view as ``ros2 run clutch_actuator live_view`` instead
    :param readers: add :func:`untaken_readers` (not spun): the publishers' side alone
    """
    context = _init(domain_id)
    nodes, executor, view_proc, client_proc, extra = [], None, None, None, None
    out = {}
    try:
        graph = build_graph(context, namespace=DEFAULT_NAMESPACE)
        nodes += graph
        extra = untaken_readers(context) if readers else None
        port = None
        if live_view and not separate:
            view = TimedLiveView(namespace=DEFAULT_NAMESPACE, context=context,
                                 parameter_overrides=[Parameter('port', value=0),
                                                      Parameter('max_rate', value=max_rate)])
            nodes.append(view)
            port = view.port
        if separate:
            port = 20000 + os.getpid() % 20000
            env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id))
            view_proc = subprocess.Popen(
                [str(ROOT / 'scripts' / 'ros2'), 'run', 'clutch_actuator', 'live_view',
                 '--ros-args', '-p', f'port:={port}', '-p', f'max_rate:={max_rate}'],
                env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                start_new_session=True)
        executor = make_executor(context)
        for node in nodes:
            executor.add_node(node)
        if client:
            client_proc = _client(port, duration + WARM_UP + 3.0, topics)
            while client_proc.stdout.readline().strip() != 'subscribed':
                pass
        _spin(executor, WARM_UP + (3.0 if separate else 0.5))
        plant = graph[0]
        samples0 = plant.samples
        view_cpu = ProcessCpu(view_proc.pid) if view_proc else None
        other0 = view_cpu.seconds() if view_cpu else 0.0
        view = nodes[-1] if isinstance(nodes[-1], TimedLiveView) else None
        own0 = (view.callback_seconds if view else 0.0) + foxglove_thread_seconds()
        cpu0, wall0 = own_cpu_seconds(), time.monotonic()
        _spin(executor, duration)
        wall = time.monotonic() - wall0
        cpu = own_cpu_seconds() - cpu0
        own = (view.callback_seconds if view else 0.0) + foxglove_thread_seconds() - own0
        out['graph_cpu'] = 100.0 * cpu / wall
        out['other_cpu'] = 100.0 * (view_cpu.seconds() - other0) / wall if view_cpu else 0.0
        out['cpu'] = out['graph_cpu'] + out['other_cpu']
        # What the live view itself used: its callbacks and server threads in this
        # process, or the whole live_view process.
        out['view_cpu'] = out['other_cpu'] if view_cpu else 100.0 * own / wall
        out['plant_hz'] = (plant.samples - samples0) / wall
        if client_proc is not None:
            out['client_hz'] = _client_rate(client_proc)
            client_proc = None
    finally:
        for proc in (client_proc, view_proc):
            if proc is not None and proc.poll() is None:
                try:
                    os.killpg(proc.pid, signal.SIGTERM) if proc is view_proc else proc.kill()
                    proc.wait(timeout=15)
                except (OSError, subprocess.TimeoutExpired):
                    proc.kill()
        if executor is not None:
            executor.shutdown()
        for node in nodes + ([extra] if extra is not None else []):
            node.destroy_node()
        rclpy.try_shutdown(context=context)
    return out


def main():
    """Run the phases and print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--duration', type=float, default=6.0,
                        help='measured time of each phase [s] (default 6)')
    parser.add_argument('--domain-id', type=int, default=os.getpid() % 100 + 101,
                        help='ROS domain of the run (default: from the pid)')
    parser.add_argument('--skip-separate', action='store_true',
                        help='leave out the phases with the live view in its own process')
    parser.add_argument('--max-rates', default='', metavar='HZ,HZ',
                        help='also run the client phase at these max_rate values [Hz], e.g. '
                        '50,200,500 (what the default was chosen from)')
    parser.add_argument('--repeat', type=int, default=1,
                        help='run the phases this many times, interleaved, and print the '
                        'median of each figure (default 1)')
    opts = parser.parse_args()
    if not 0 < opts.duration <= 20:
        parser.error('--duration must be in (0, 20] s')
    rig, sim = (layout_topics(layout(kind)) for kind in ('rig', 'sim'))
    phases = [('graph', {}),
              ('+ untaken readers of the 1 kHz topics', {'readers': True}),
              ('+ live view, no client', {'live_view': True}),
              (f'+ client, rig layout, {DEFAULT_MAX_RATE:g} Hz (default)',
               {'live_view': True, 'client': True, 'topics': rig}),
              (f'+ client, sim layout, {DEFAULT_MAX_RATE:g} Hz',
               {'live_view': True, 'client': True, 'topics': sim}),
              ('+ client, every channel, max_rate 0',
               {'live_view': True, 'client': True, 'max_rate': 0.0})]
    try:
        extra_rates = [float(r) for r in opts.max_rates.split(',') if r.strip()]
    except ValueError:
        parser.error(f'--max-rates {opts.max_rates!r}: expected numbers separated by commas')
    if not all(0 < r <= 1000 for r in extra_rates):
        parser.error('--max-rates: each in (0, 1000] Hz')
    phases += [(f'+ client, rig layout, max_rate {r:g} Hz',
                {'live_view': True, 'client': True, 'max_rate': r, 'topics': rig})
               for r in extra_rates]
    if not opts.skip_separate:
        phases += [('live view as its own process, no client',
                    {'live_view': True, 'separate': True}),
                   (f'live view as its own process, client, rig layout, {DEFAULT_MAX_RATE:g} Hz',
                    {'live_view': True, 'client': True, 'separate': True, 'topics': rig})]
    print(f'graph in real time at 1 kHz, {opts.duration:g} s per phase; CPU in % of one core '
          f'(target: the live view adds < {TARGET_PERCENT:g} %)')
    print('  live view: its callbacks (thread CPU time) and the foxglove server threads, or '
          'the live_view process; process(es): all of this process (and the live_view '
          'process), in () against the first phase (median over the rounds of the difference '
          '[min..max])')
    print(f'  rig layout: {", ".join(rig)}; sim layout adds '
          f'{", ".join(sorted(set(sim) - set(rig)))}')
    if opts.repeat < 1:
        parser.error('--repeat must be at least 1')
    results = {name: [] for name, _ in phases}
    for _ in range(opts.repeat):
        for name, kwargs in phases:
            results[name].append(run(opts.duration, opts.domain_id, **kwargs))
    if opts.repeat > 1:
        print(f'  medians of {opts.repeat} interleaved runs of each phase')
    base = results[phases[0][0]]
    for name, kwargs in phases:
        runs = results[name]
        result = {key: statistics.median(r[key] for r in runs) for key in runs[0]}
        # Added CPU: the median of each round's difference to that round's graph
        # phase, so that a round on a busier machine compares like with like.
        added = [r['cpu'] - b['cpu'] for r, b in zip(runs, base)]
        spread = f' [{min(added):+.1f}..{max(added):+.1f}]' if len(runs) > 1 else ''
        line = (f'  {name:<50} live view {result["view_cpu"]:5.1f} %  process(es) '
                f'{result["cpu"]:5.1f} % ({statistics.median(added):+5.1f}{spread})  '
                f'plant {result["plant_hz"]:6.1f} Hz')
        if 'client_hz' in result:
            line += f'  client {result["client_hz"]:6.0f} msg/s'
        if kwargs.get('separate'):
            line += (f'  (this process {result["graph_cpu"]:.1f} % + live_view process '
                     f'{result["other_cpu"]:.1f} %)')
        print(line, flush=True)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
