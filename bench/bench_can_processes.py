# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Real time over CAN across processes, beside its floor, in one run through one can_hub.

Run: ``.venv/bin/python bench/bench_can_processes.py [--duration S] [--domain-id N]``
after ``source scripts/env.sh``. Prints figures; asserts nothing.

One hub process (``python -m clutch_actuator.can.hub``) carries both phases,
one after the other; a monitor client on the hub (this process, a thread)
records every frame with the hub's receive stamp, so each latency below is
hub stamp to hub stamp, whatever the monitor's own delays.

1. Floor: ``bench/bench_can_hub.py``'s bare socketcand ping-pong, a device
   process answering each ping at once with five frames (one emulator sample)
   and this process pinging at 1 kHz through the nodes' client. Round trip as
   the pinger measures it (ping sent to its last answer frame received, the
   issue's floor), and hub to hub (ping at the hub to the last answer frame at
   the hub).
2. Graph: ``amplifier_emulator`` (its own process) and ``bringup --backend can
   --can-transport socketcand`` (can_bridge, controller and supervisor in one
   process), both on the hub's can0, in real time, idle (the controller holds
   0 V; every sample is answered), from the source tree. After a warm-up:
   encoder and command frame rates, encoder frame -> next command frame p50 /
   p99 / max (hub to hub), the CPU of each process.

Missed cycles of a stream of frames (floor: the pings, graph: the command
frames; the device's own stream beside it): the sample periods in the gaps
between consecutive frames, ``sum(max(0, round(gap / T) - 1))``, a 2.2 ms gap
at 1 kHz is one missed cycle. Ratios: graph p99 / floor p99 (the issue asks
<= 1.5), missed cycles graph / floor (<= 1).
"""

import argparse
import os
from pathlib import Path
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
CONFIG = ROOT / 'config' / 'clutch_actuator.yaml'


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


def start_node(module, args, overlay, domain_id, profile=None):
    """Start a node module of the source tree as its own process (its own session)."""
    prefix = ['-m', 'cProfile', '-o', str(profile)] if profile else []
    cmd = [sys.executable, *prefix, '-m', module, *args, '--ros-args', '--params-file',
           str(CONFIG), '--params-file', str(overlay), '-r', '__ns:=/clutch']
    env = dict(os.environ, PYTHONPATH=f'{ROOT}:{os.environ.get("PYTHONPATH", "")}',
               ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    log = tempfile.TemporaryFile()
    proc = subprocess.Popen(cmd, cwd=str(ROOT), env=env, stdout=log,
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


def graph_phase(port, duration, warmup, monitor, domain_id, emulator_args=(), profile=None):
    """Run emulator and graph as processes; return their figures."""
    protocol = Protocol()
    encoder_id = protocol.frame_id('encoder')
    command_id = protocol.frame_id('amplifier_command')
    text = (ROOT / 'config' / 'socketcand.yaml').read_text()
    overlay = Path(tempfile.mkdtemp()) / 'socketcand.yaml'
    overlay.write_text(text.replace('port: 29536', f'port: {port}'))
    prof = {k: Path(profile) / f'{k}.prof' if profile else None for k in ('emulator', 'graph')}
    procs = {'emulator': start_node('clutch_actuator.nodes.amplifier_emulator',
                                    emulator_args, overlay, domain_id, prof['emulator'])}
    out = {}
    try:
        # The device first (the bridge faults on a device silent for 1 s after its start).
        if not wait_for_frame(monitor, encoder_id, procs):
            out['error'] = 'no encoder frame from the emulator within 60 s'
        else:
            procs['graph'] = start_node('clutch_actuator.nodes.bringup',
                                        ['--backend', 'can', '--can-transport', 'socketcand'],
                                        overlay, domain_id, prof['graph'])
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
    finally:
        out['logs'] = {k: stop(p) for k, p in reversed(procs.items())}
    if 'frames' not in out:
        return out
    frames = out.pop('frames')
    encoders = [s for i, s, _ in frames if i == encoder_id]
    commands = [s for i, s, _ in frames if i == command_id]
    latencies = []
    encoder_at = None
    for ident, stamp, _ in frames:
        if ident == encoder_id:
            encoder_at = stamp
        elif ident == command_id and encoder_at is not None:
            latencies.append(stamp - encoder_at)
            encoder_at = None
    span = duration
    out.update(encoder_rate=len(encoders) / span, command_rate=len(commands) / span,
               encoder_missed=missed_cycles(encoders), command_missed=missed_cycles(commands),
               latency=np.array(latencies), duration=span)
    return out


def main():
    """Run both phases and print their figures side by side."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--duration', type=float, default=10.0,
                        help='measured window of each phase [s]')
    parser.add_argument('--warmup', type=float, default=2.0,
                        help='graph: wait after the first command frame [s]')
    parser.add_argument('--domain-id', type=int,
                        default=int(os.environ.get('ROS_DOMAIN_ID', '0')),
                        help='ROS_DOMAIN_ID of the graph processes')
    parser.add_argument('--skip-floor', action='store_true', help='the graph phase only')
    parser.add_argument('--logs', action='store_true', help="print the processes' output")
    parser.add_argument('--profile', metavar='DIR', help='run the emulator and the graph under '
                        'cProfile, writing DIR/emulator.prof and DIR/graph.prof')
    parser.add_argument('--emulator-args', nargs=argparse.REMAINDER, default=[],
                        help='further arguments of the emulator process (after --ros-args: '
                        'give -p name:=value)')
    opts = parser.parse_args()
    hub, port = bench_can_hub.start_hub()
    hub_cpu0 = bench_can_hub.cpu_seconds(hub.pid)
    wall0 = time.monotonic()
    try:
        monitor = Monitor(port)
        floor = None
        if not opts.skip_floor:
            floor = floor_phase(port, opts.duration, monitor)
        graph = graph_phase(port, opts.duration, opts.warmup, monitor, opts.domain_id,
                            opts.emulator_args, opts.profile)
        monitor.close()
    finally:
        hub_cpu = (bench_can_hub.cpu_seconds(hub.pid) - hub_cpu0) / (time.monotonic() - wall0)
        hub.send_signal(signal.SIGTERM)
        hub.communicate(timeout=10)
    print(f'CAN across processes through one can_hub, {1 / PERIOD:.0f} Hz, '
          f'{opts.duration:.0f} s per phase (hub {100 * hub_cpu:.1f} % of a core overall)')
    floor_p99 = floor_missed = None
    if floor is not None:
        rtt = floor['rtt']
        floor_missed = missed_cycles(floor['ping_stamps'])
        print(f'  floor (bare ping-pong, 5-frame answers): pings {floor["pings"]}, lost '
              f'{floor["pings"] - floor["complete"]}, sent late {floor["late"]}, '
              f'missed cycles {floor_missed}')
        print(f'    round trip, pinger:     {percentiles_ms(rtt)}')
        print(f'    round trip, hub to hub: {percentiles_ms(floor["hub_rtt"])}')
        print(f'    device {100 * floor["device_cpu"]:.1f} % of a core')
        if rtt.size:
            floor_p99 = np.percentile(rtt, 99)
    if 'error' in graph or 'latency' not in graph:
        print(f'  graph: {graph.get("error", "no figures")}')
        for name, log in graph['logs'].items():
            print(f'--- {name} ---\n{log}')
        return 1
    lat = graph['latency']
    print(f'  graph (amplifier_emulator | bringup --backend can --can-transport socketcand): '
          f'command frames {graph["command_rate"]:.1f} Hz, encoder frames '
          f'{graph["encoder_rate"]:.1f} Hz; missed cycles: command '
          f'{graph["command_missed"]}, encoder {graph["encoder_missed"]}')
    print(f'    encoder -> command, hub to hub: {percentiles_ms(lat)}')
    cpu = ', '.join(f'{k} {100 * v:.1f}' for k, v in graph['cpu'].items())
    print(f'    CPU % of a core: {cpu}')
    if floor_p99 is not None and lat.size:
        p99 = np.percentile(lat, 99)
        missed = (f'{graph["command_missed"] / floor_missed:.2f}' if floor_missed
                  else f'{graph["command_missed"]} against 0')
        print(f'  ratios: p99 graph / floor {p99 / floor_p99:.2f} (target <= 1.5); missed '
              f'cycles graph / floor {missed} (target <= 1); command rate '
              f'{graph["command_rate"]:.1f} Hz (target >= 995)')
    if opts.logs:
        for name, log in graph['logs'].items():
            print(f'--- {name} ---\n{log}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
