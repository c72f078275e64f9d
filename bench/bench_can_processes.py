# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Real time over CAN across processes, beside its floor, in one run through one can_hub.

Run: ``python bench/bench_can_processes.py [--rounds 2] [--duration 5] [--domain-id N]``
after ``source scripts/env.sh``. Prints figures; asserts nothing.

One hub process (``python -m clutch_actuator.can.hub``) carries both phases,
``--rounds`` times floor then graph, ``--duration`` seconds each (the load
of a shared machine changes within a minute: alternating puts floor and graph
under the same); each round is printed, then all rounds together. A monitor
client on the hub (this process, a thread) records every frame with the
hub's receive stamp, so each latency of the graph is hub stamp to hub stamp,
whatever the monitor's own delays. The nodes' /diagnostics (the emulator's
clock counters, the bridge's own stalls and reader, the controller's
overruns) are read at the end of each graph phase.

1. Floor: ``bench/bench_can_hub.py``'s bare socketcand ping-pong, a device
   process answering each ping at once with five frames (one emulator sample)
   and this process pinging at 1 kHz through the nodes' client. Round trip as
   the pinger measures it (ping sent to its last answer frame received, the
   issue's floor), and hub to hub (ping at the hub to the last answer frame at
   the hub).
2. Graph: ``amplifier_emulator`` (its own process) and ``bringup --backend can
   --can-transport socketcand`` (can_bridge, controller and supervisor in one
   process), both on the hub's can0, in real time, idle (the controller holds
   0 V; every sample is answered), from the source tree, the emulator
   started first. After a warm-up: encoder and command frame rates, encoder
   frame -> next command frame p50 / p99 / max (hub to hub; each encoder frame
   paired with the first command frame after it, a burst of encoder frames
   with the command after its last), the CPU of each process.
   ``--receive-timeout S`` sets the bridge's (a loaded machine stalls the
   processes for more than the default 20 ms: the bridge faults and sends
   only its 100 Hz keep-alive); ``--graph-args`` / ``--emulator-args`` pass
   ROS arguments to the two processes.

3. Relay (``--layout``, default ``relay,bringup``: the graph phases of each
   round in order): ``bench/rclpy_relay.py`` in the graph's place, the graph's
   message pattern with callbacks that do nothing, the least any rclpy graph
   costs on this machine. ``nodes`` runs can_bridge, controller and supervisor
   as processes of their own.

Unanswered encoder frames (each graph phase): an encoder frame followed by
another before any command frame, the graph's own share of the missed cycles.

Missed cycles of a stream of frames (floor: the pings, graph: the command
frames; the device's own stream beside it): the sample periods in the gaps
between consecutive frames, ``sum(max(0, round(gap / T) - 1))``, a 2.2 ms gap
at 1 kHz is one missed cycle. Ratios: graph p99 / floor p99 (the issue asks
<= 1.5), missed cycles graph / floor (<= 1).
"""

import argparse
import os
from pathlib import Path
import shlex
import signal
import subprocess
import sys
import tempfile
import threading
import time

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / 'bench'))

import bench_can_hub  # noqa: E402
import can  # noqa: E402
from clutch_actuator.can.bus import open_bus  # noqa: E402
from clutch_actuator.can.protocol import Protocol  # noqa: E402
import numpy as np  # noqa: E402

PERIOD = 1e-3
LAYOUTS = ('bringup', 'nodes', 'relay')
CONFIG = ROOT / 'config' / 'clutch_actuator.yaml'
DIAGNOSTIC_KEYS = {
    'amplifier_emulator': ('samples', 'clock.late_calls', 'clock.caught_up', 'clock.overruns',
                           'clock.skipped', 'timeouts'),
    'can_bridge': ('samples', 'fault', 'own_stalls', 'longest_own_stall_ms', 'timer_polls_skipped',
                   'receiving_on_arrival', 'reader.wakes', 'reader.frames', 'lost_frames',
                   'rate.tx_frames'),
    'controller': ('overruns', 'faults', 'max_period'),
}
"""The /diagnostics values printed at the end of the graph phase, per node."""


class Diagnostics:
    """The latest /diagnostics status of each node, from a thread of this process."""

    def __init__(self, domain_id):
        """Subscribe in a context of its own (ROS_DOMAIN_ID ``domain_id``)."""
        import rclpy
        from rclpy.context import Context
        from diagnostic_msgs.msg import DiagnosticArray
        from clutch_actuator.nodes.common import DIAGNOSTICS_QOS, make_executor
        os.environ['ROS_DOMAIN_ID'] = str(domain_id)
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('bench_can_processes', context=self.context)
        self.latest = {}
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on, DIAGNOSTICS_QOS)
        self.executor = make_executor(self.context)
        self.executor.add_node(self.node)
        self.stop_flag = threading.Event()
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _on(self, msg):
        for status in msg.status:
            name = status.name.split(':')[0].rsplit('/', 1)[-1]
            self.latest[name] = (status.message, {kv.key: kv.value for kv in status.values})

    def _spin(self):
        while not self.stop_flag.is_set():
            self.executor.spin_once(timeout_sec=0.1)

    def clear(self):
        """Forget what came so far (before a phase: a relay publishes no diagnostics)."""
        self.latest = {}

    def lines(self):
        """Return one line per node of :data:`DIAGNOSTIC_KEYS`: its message and values."""
        out = []
        for name, keys in DIAGNOSTIC_KEYS.items():
            if name not in self.latest:
                continue
            message, values = self.latest[name]
            shown = ', '.join(f'{k} {values[k]}' for k in keys if k in values)
            out.append(f'{name}: {message}; {shown}')
        return out

    def close(self):
        """Stop the thread and shut the context down."""
        import rclpy
        self.stop_flag.set()
        self.thread.join(timeout=2.0)
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


class Monitor:
    """A client on the hub's can0 that records (id, hub stamp, data) of every frame."""

    def __init__(self, port):
        """Open the bus and start recording."""
        self.bus = open_bus('socketcand', 'can0', 0, '127.0.0.1', port)
        self.frames = []
        self.recording = False
        self.stop_flag = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        while not self.stop_flag.is_set():
            try:
                msg = self.bus.recv(timeout=0.1)
            except can.CanError:
                return
            if msg is not None and self.recording:
                self.frames.append((msg.arbitration_id, msg.timestamp, bytes(msg.data)))

    def window(self, seconds):
        """Record for ``seconds``; return the frames recorded."""
        self.frames = []
        self.recording = True
        time.sleep(seconds)
        self.recording = False
        return list(self.frames)

    def close(self):
        """Stop the thread and close the bus."""
        self.stop_flag.set()
        self.thread.join(timeout=2.0)
        self.bus.shutdown()


def missed_cycles(stamps, period=PERIOD):
    """Return the periods missed in the gaps between consecutive stamps [s]."""
    if len(stamps) < 2:
        return 0
    gaps = np.diff(np.sort(np.asarray(stamps)))
    return int(np.sum(np.maximum(0, np.floor(gaps / period + 0.5) - 1)))


def percentiles_ms(values):
    """Return 'p50 / p99 / max' in ms of ``values`` [s]."""
    v = 1e3 * np.asarray(values)
    if not v.size:
        return 'no samples'
    return (f'p50 {np.percentile(v, 50):.3f}  p99 {np.percentile(v, 99):.3f}  '
            f'max {v.max():.3f} ms ({v.size})')


def floor_phase(port, duration, monitor):
    """Run the bare ping-pong; return its figures (pinger's and the monitor's)."""
    dev = subprocess.Popen([sys.executable, str(ROOT / 'bench' / 'bench_can_hub.py'),
                            '--device', str(port), '--answer-frames', '5'])
    try:
        time.sleep(1.0)             # the device opened the bus (the hub holds 50 ms)
        monitor.frames = []
        monitor.recording = True
        wall, cpu = time.monotonic(), bench_can_hub.cpu_seconds(dev.pid)
        figures = bench_can_hub.ping_pong(port, duration, 5)
        wall = time.monotonic() - wall
        figures['device_cpu'] = (bench_can_hub.cpu_seconds(dev.pid) - cpu) / wall
        monitor.recording = False
        frames = list(monitor.frames)
        dev.wait(timeout=30)
    finally:
        if dev.poll() is None:
            dev.kill()
            dev.wait()
    pings = {}
    answers = {}
    for ident, stamp, data in frames:
        seq = int.from_bytes(data, 'big')
        if ident == bench_can_hub.PING_ID:
            pings[seq] = stamp
        elif ident == bench_can_hub.ANSWER_ID + 4:
            answers[seq] = stamp
    figures['hub_rtt'] = np.array([answers[s] - pings[s] for s in pings if s in answers])
    figures['ping_stamps'] = sorted(pings.values())
    return figures


def start_node(module, args, overlays, domain_id, profile=None, ros_args=()):
    """Start a node module of the source tree as its own process (its own session)."""
    prefix = ['-m', 'cProfile', '-o', str(profile)] if profile else []
    files = [arg for path in (CONFIG, *overlays) for arg in ('--params-file', str(path))]
    return start_process([*prefix, '-m', module, *args, '--ros-args', *files,
                          '-r', '__ns:=/clutch', *ros_args], domain_id)


def start_script(path, args, domain_id):
    """Start a bench script as its own process (its own session), as :func:`start_node`."""
    return start_process([str(path), *args], domain_id)


def start_process(argv, domain_id):
    """Start ``python ARGV`` from the source tree on ``domain_id``; its output kept in ``.log``."""
    env = dict(os.environ, PYTHONPATH=f'{ROOT}:{os.environ.get("PYTHONPATH", "")}',
               ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    log = tempfile.TemporaryFile()
    proc = subprocess.Popen([sys.executable, *argv], cwd=str(ROOT), env=env, stdout=log,
                            stderr=subprocess.STDOUT, start_new_session=True)
    proc.log = log
    return proc


def stop(proc, timeout=15.0):
    """SIGINT the process's session, SIGKILL after ``timeout``; return its output tail."""
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGINT)
    try:
        proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    proc.log.seek(0)
    return proc.log.read().decode(errors='replace')[-3000:]


def wait_for_frame(monitor, ident, procs, timeout=60.0):
    """Return True once the monitor sees a frame ``ident`` (False: timeout, a process ended)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if any(i == ident for i, _, _ in monitor.window(0.2)):
            return True
        if any(p.poll() is not None for p in procs.values()):
            return False
    return False


def graph_phase(port, duration, warmup, monitor, domain_id, emulator_args=(), profile=None,
                diagnostics=None, graph_args=(), receive_timeout=None, layout='bringup'):
    """Run emulator and graph as processes; return their figures."""
    protocol = Protocol()
    encoder_id = protocol.frame_id('encoder')
    command_id = protocol.frame_id('amplifier_command')
    text = (ROOT / 'config' / 'socketcand.yaml').read_text()
    folder = Path(tempfile.mkdtemp())
    overlay = folder / 'socketcand.yaml'
    overlay.write_text(text.replace('port: 29536', f'port: {port}'))
    overlays = [overlay]
    if receive_timeout is not None:
        overlays.append(folder / 'receive_timeout.yaml')
        overlays[-1].write_text('/**/can_bridge:\n  ros__parameters:\n'
                                f'    receive_timeout: {float(receive_timeout)!r}\n')
    prof = {k: Path(profile) / f'{k}.prof' if profile else None for k in ('emulator', 'graph')}
    if diagnostics is not None:
        diagnostics.clear()
    procs = {'emulator': start_node('clutch_actuator.nodes.amplifier_emulator', (), overlays,
                                    domain_id, prof['emulator'], emulator_args)}
    out = {}
    try:
        # The device first (the bridge faults on a device silent for 1 s after its start).
        if not wait_for_frame(monitor, encoder_id, procs):
            out['error'] = 'no encoder frame from the emulator within 60 s'
        else:
            if layout == 'relay':
                procs['graph'] = start_script(ROOT / 'bench' / 'rclpy_relay.py',
                                              ['--port', str(port)], domain_id)
            elif layout == 'nodes':
                for name in ('controller', 'supervisor'):
                    procs[name] = start_node(f'clutch_actuator.nodes.{name}', (), overlays,
                                             domain_id, None, graph_args)
                procs['graph'] = start_node('clutch_actuator.nodes.can_bridge', (), overlays,
                                            domain_id, prof['graph'], graph_args)
            else:
                procs['graph'] = start_node('clutch_actuator.nodes.bringup',
                                            ['--backend', 'can', '--can-transport',
                                             'socketcand'],
                                            overlays, domain_id, prof['graph'], graph_args)
            if not wait_for_frame(monitor, command_id, procs):
                out['error'] = 'no command frame from the graph within 60 s'
        if any(p.poll() is not None for p in procs.values()):
            out['error'] = 'a process exited'
        if 'error' not in out:
            time.sleep(warmup)
            cpu = {k: bench_can_hub.cpu_seconds(p.pid) for k, p in procs.items()}
            wall = time.monotonic()
            frames = monitor.window(duration)
            wall = time.monotonic() - wall
            out['cpu'] = {k: (bench_can_hub.cpu_seconds(p.pid) - cpu[k]) / wall
                          for k, p in procs.items()}
            out['frames'] = frames
            if diagnostics is not None:
                time.sleep(1.2)             # one more diagnostics period
                out['diagnostics'] = diagnostics.lines()
    finally:
        out['logs'] = {k: stop(p) for k, p in reversed(procs.items())}
    if 'frames' not in out:
        return out
    frames = out.pop('frames')
    out['raw'] = np.array([(i, stamp) for i, stamp, _ in frames])
    encoders = [s for i, s, _ in frames if i == encoder_id]
    commands = [s for i, s, _ in frames if i == command_id]
    latencies = []
    encoder_at = None
    unanswered = 0
    for ident, stamp, _ in frames:
        if ident == encoder_id:
            if encoder_at is not None:
                unanswered += 1     # a second encoder frame before any command
            encoder_at = stamp
        elif ident == command_id and encoder_at is not None:
            latencies.append(stamp - encoder_at)
            encoder_at = None
    span = duration
    out.update(encoder_rate=len(encoders) / span, command_rate=len(commands) / span,
               encoder_missed=missed_cycles(encoders), command_missed=missed_cycles(commands),
               unanswered=unanswered,
               latency=np.array(latencies), duration=span)
    return out


def floor_line(floor):
    """Return the figures of floor phases (merged) as a dict."""
    rtt = np.concatenate([f['rtt'] for f in floor])
    return {'rtt': rtt, 'hub_rtt': np.concatenate([f['hub_rtt'] for f in floor]),
            'pings': sum(f['pings'] for f in floor),
            'lost': sum(f['pings'] - f['complete'] for f in floor),
            'late': sum(f['late'] for f in floor),
            'missed': sum(missed_cycles(f['ping_stamps']) for f in floor),
            'device_cpu': np.mean([f['device_cpu'] for f in floor])}


def graph_line(graphs):
    """Return the figures of graph phases (merged) as a dict."""
    span = sum(g['duration'] for g in graphs)
    return {'latency': np.concatenate([g['latency'] for g in graphs]),
            'command_rate': sum(g['command_rate'] * g['duration'] for g in graphs) / span,
            'encoder_rate': sum(g['encoder_rate'] * g['duration'] for g in graphs) / span,
            'command_missed': sum(g['command_missed'] for g in graphs),
            'encoder_missed': sum(g['encoder_missed'] for g in graphs),
            'unanswered': sum(g['unanswered'] for g in graphs)}


def main():
    """Run the phases and print their figures side by side."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--duration', type=float, default=5.0,
                        help='measured window of each phase in each round [s]')
    parser.add_argument('--rounds', type=int, default=2,
                        help='rounds of floor then graph (the load of the machine changes: '
                        'alternating puts both under the same)')
    parser.add_argument('--warmup', type=float, default=2.0,
                        help='graph: wait after the first command frame [s]')
    parser.add_argument('--domain-id', type=int,
                        default=int(os.environ.get('ROS_DOMAIN_ID', '0')),
                        help='ROS_DOMAIN_ID of the graph processes')
    parser.add_argument('--skip-floor', action='store_true', help='the graph phases only')
    parser.add_argument('--logs', action='store_true', help="print the processes' output")
    parser.add_argument('--profile', metavar='DIR', help='run the emulator and the graph under '
                        'cProfile, writing DIR/emulator.prof and DIR/graph.prof (last round)')
    parser.add_argument('--layout', type=layouts, default=['relay', 'bringup'],
                        metavar='L[,L...]',
                        help='the graph phases of each round, in order (default relay,bringup): '
                        'bringup (can_bridge, controller, supervisor in one bringup process), '
                        'nodes (each its own process), relay (bench/rclpy_relay.py: the '
                        "graph's messages with callbacks that do nothing, rclpy's floor)")
    parser.add_argument('--receive-timeout', type=float, metavar='S',
                        help="can_bridge's receive_timeout (default: the params file's, 0.02 "
                        's); a longer one keeps a loaded machine from faulting the bridge')
    parser.add_argument('--dump', metavar='FILE', help='write the frames of the graph phases '
                        '(identifier, hub stamp) to FILE (numpy .npy, one array per round)')
    parser.add_argument('--emulator-args', type=shlex.split, default=[], metavar='"ARGS"',
                        help="ROS arguments of the emulator process, e.g. '-p name:=value'")
    parser.add_argument('--graph-args', type=shlex.split, default=[], metavar='"ARGS"',
                        help="ROS arguments of the bringup process, e.g. '-p use_sim_time:=false'")
    opts = parser.parse_args()
    diagnostics = Diagnostics(opts.domain_id)
    hub, port = bench_can_hub.start_hub()
    hub_cpu0 = bench_can_hub.cpu_seconds(hub.pid)
    wall0 = time.monotonic()
    floors, phases = [], {layout: [] for layout in opts.layout}
    load = [os.getloadavg()[0]]
    try:
        monitor = Monitor(port)
        for _ in range(opts.rounds):
            if not opts.skip_floor:
                floors.append(floor_phase(port, opts.duration, monitor))
            for layout in opts.layout:
                phases[layout].append(graph_phase(
                    port, opts.duration, opts.warmup, monitor, opts.domain_id,
                    opts.emulator_args, opts.profile, diagnostics, opts.graph_args,
                    opts.receive_timeout, layout))
            load.append(os.getloadavg()[0])
            if any('latency' not in runs[-1] for runs in phases.values()):
                break
        monitor.close()
    finally:
        hub_cpu = (bench_can_hub.cpu_seconds(hub.pid) - hub_cpu0) / (time.monotonic() - wall0)
        hub.send_signal(signal.SIGTERM)
        hub.communicate(timeout=10)
        diagnostics.close()
    print(f'CAN across processes through one can_hub, {1 / PERIOD:.0f} Hz, {opts.rounds} '
          f'rounds of floor then {", ".join(opts.layout)}, {opts.duration:g} s each (hub '
          f'{100 * hub_cpu:.1f} % of a core overall; load average '
          f'{" ".join(f"{x:.1f}" for x in load)})')
    for layout, graphs in phases.items():
        bad = [g for g in graphs if 'latency' not in g]
        if bad:
            print(f'  {layout}: {bad[0].get("error", "no figures")}')
            for name, log in bad[0]['logs'].items():
                print(f'--- {name} ---\n{log}')
            return 1
    if opts.dump:
        np.save(opts.dump, np.array([g['raw'] for graphs in phases.values() for g in graphs],
                                    dtype=object), allow_pickle=True)
    rounds = len(next(iter(phases.values())))
    rows = [(f'round {k + 1}', floors[k:k + 1], {n: g[k:k + 1] for n, g in phases.items()})
            for k in range(rounds)]
    if rounds > 1:
        rows.append(('all', floors, phases))
    for label, floor, graph_runs in rows:
        print(f'  {label}:')
        f = None
        if floor:
            f = floor_line(floor)
            print(f'    floor  (bare ping-pong, 5-frame answers): pings {f["pings"]}, lost '
                  f'{f["lost"]}, sent late {f["late"]}, missed cycles {f["missed"]}; round '
                  f'trip {percentiles_ms(f["rtt"])}; hub to hub {percentiles_ms(f["hub_rtt"])}')
        for layout, graph in graph_runs.items():
            print_graph(layout, graph_line(graph), f)
    for layout, graphs in phases.items():
        last = graphs[-1]
        cpu = ', '.join(f'{k} {100 * v:.1f}' for k, v in last['cpu'].items())
        print(f'  last {layout}: CPU % of a core: {cpu}')
        for line in last.get('diagnostics', []):
            print(f'    {line}')
        for k, graph in enumerate(graphs):
            faults = [line for log in graph['logs'].values() for line in log.splitlines()
                      if 'FAULT' in line]
            if faults:
                print(f'  round {k + 1}: {layout} faulted (these figures include a faulted '
                      f'graph): {faults[0].strip()}')
        if opts.logs:
            for name, log in last['logs'].items():
                print(f'--- {layout}: {name} ---\n{log}')
    return 0


def print_graph(layout, g, f):
    """Print the figures of one layout's graph phases, beside the floor's ``f`` (or None)."""
    print(f'    {layout:7s}(emulator | {layout}): command frames {g["command_rate"]:.1f} Hz, '
          f'encoder frames {g["encoder_rate"]:.1f} Hz; missed cycles: command '
          f'{g["command_missed"]}, encoder {g["encoder_missed"]}; unanswered encoder frames '
          f'{g["unanswered"]}; encoder -> command '
          f'{percentiles_ms(g["latency"])}')
    if f is not None and f['rtt'].size and g['latency'].size:
        ratio = np.percentile(g['latency'], 99) / np.percentile(f['rtt'], 99)
        missed = (f'{g["command_missed"] / f["missed"]:.2f}' if f['missed']
                  else f'{g["command_missed"]} against 0')
        print(f'      ratios: p99 / floor {ratio:.2f} (target <= 1.5); missed cycles / floor '
              f'{missed} (target <= 1); command rate {g["command_rate"]:.1f} Hz '
              '(target >= 995)')


def layouts(text):
    """Parse ``--layout``: comma-separated names of graph layouts."""
    names = [name.strip() for name in text.split(',') if name.strip()]
    bad = [name for name in names if name not in LAYOUTS]
    if bad or not names:
        raise argparse.ArgumentTypeError(f'{text!r}: one or more of {", ".join(LAYOUTS)}')
    return names


if __name__ == '__main__':
    raise SystemExit(main())
