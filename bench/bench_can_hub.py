# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The CAN transport across processes: 1 kHz ping-pong through can_hub, as bridge and device use it.

Run: ``.venv/bin/python bench/bench_can_hub.py [--duration S] [--answer-frames N]``
after ``source scripts/env.sh``. Prints figures; asserts nothing. No ROS.

Three processes: the hub (``python -m clutch_actuator.can.hub``), a device
that answers every command frame at once with ``--answer-frames`` frames (5:
one sample of amplifier_emulator) and this process, which sends one command
frame per millisecond, as the bridge does, through
:func:`clutch_actuator.can.bus.open_bus` ('socketcand', the project's client).
Round trip: from sending a command to receiving the last frame of its
answer. Lost: commands without a complete answer. Late: commands sent more
than one period after their slot (this process fell behind). Hub CPU: the
hub process's user + system time over the run, in % of one core.
"""

import argparse
import os
from pathlib import Path
import re
import select
import signal
import subprocess
import sys
import time

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import can  # noqa: E402
from clutch_actuator.can.bus import open_bus, SPLIT_READS  # noqa: E402
import numpy as np  # noqa: E402

PING_ID = 0x100
ANSWER_ID = 0x200
STOP_ID = 0x7FF
PERIOD = 1e-3


def cpu_seconds(pid):
    """Return user + system CPU time [s] of a process, from /proc."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def device(port, answer_frames):
    """Answer every ping with ``answer_frames`` frames until the stop frame."""
    bus = open_bus('socketcand', 'can0', 0, '127.0.0.1', port)
    try:
        while True:
            msg = bus.recv(timeout=1.0)
            if msg is None:
                continue
            if msg.arbitration_id == STOP_ID:
                return 0
            if msg.arbitration_id == PING_ID:
                for k in range(answer_frames):
                    bus.send(can.Message(arbitration_id=ANSWER_ID + k, data=msg.data,
                                         is_extended_id=False))
    except can.CanError:
        return 0            # the hub went away
    finally:
        bus.shutdown()


def start_hub():
    """Start the hub on a free port; return (Popen, port)."""
    proc = subprocess.Popen([sys.executable, '-m', 'clutch_actuator.can.hub', '--port', '0'],
                            stdout=subprocess.PIPE, text=True, cwd=str(ROOT),
                            env=dict(os.environ, PYTHONPATH=str(ROOT)))
    line = proc.stdout.readline()
    match = re.search(r'listening on [\d.]+:(\d+)', line)
    if not match:
        proc.kill()
        raise SystemExit(f'the hub did not start: {line!r}')
    return proc, int(match.group(1))


def wait_for_line(proc, words, timeout):
    """Read ``proc``'s output until a line with ``words`` (SystemExit after ``timeout``)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        ready, _, _ = select.select([proc.stdout], [], [], 0.1)
        if ready and words in proc.stdout.readline():
            return
    raise SystemExit(f'no {words!r} from the hub within {timeout} s')


def ping_pong(port, duration, answer_frames):
    """Send one ping per period for ``duration``; return the figures."""
    bus = open_bus('socketcand', 'can0', 0, '127.0.0.1', port)
    sent_at = {}
    got = {}
    rtts = []
    late = 0
    try:
        time.sleep(0.2)         # past the hub's settle time for new clients
        count = int(duration / PERIOD)
        start = time.perf_counter() + 0.01

        def drain(until):
            while True:
                left = until - time.perf_counter()
                msg = bus.recv(timeout=max(0.0, left))
                if msg is None:
                    if left <= 0:
                        return
                    continue
                if not ANSWER_ID <= msg.arbitration_id < ANSWER_ID + answer_frames:
                    continue
                seq = int.from_bytes(msg.data, 'big')
                got[seq] = got.get(seq, 0) + 1
                if got[seq] == answer_frames and seq in sent_at:
                    rtts.append(time.perf_counter() - sent_at[seq])
        for seq in range(count):
            slot = start + seq * PERIOD
            drain(slot)
            if time.perf_counter() - slot > PERIOD:
                late += 1
            sent_at[seq] = time.perf_counter()
            bus.send(can.Message(arbitration_id=PING_ID, data=seq.to_bytes(4, 'big'),
                                 is_extended_id=False))
        drain(time.perf_counter() + 0.2)
        bus.send(can.Message(arbitration_id=STOP_ID, data=b'', is_extended_id=False))
    finally:
        bus.shutdown()
    complete = sum(1 for seq in sent_at if got.get(seq, 0) == answer_frames)
    return {'pings': len(sent_at), 'complete': complete, 'late': late,
            'rtt': np.array(rtts)}


def main():
    """Run the benchmark and print its figures."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--duration', type=float, default=10.0, help='ping phase [s]')
    parser.add_argument('--answer-frames', type=int, default=5,
                        help='frames the device answers each ping with (default 5)')
    parser.add_argument('--device', type=int, metavar='PORT', help=argparse.SUPPRESS)
    opts = parser.parse_args()
    if opts.device:
        return device(opts.device, opts.answer_frames)
    hub, port = start_hub()
    dev = subprocess.Popen([sys.executable, __file__, '--device', str(port),
                            '--answer-frames', str(opts.answer_frames)])
    try:
        wait_for_line(hub, 'opened can0', 60.0)       # the device is on the bus
        hub_cpu, own_cpu, wall = cpu_seconds(hub.pid), time.process_time(), time.monotonic()
        dev_cpu = cpu_seconds(dev.pid)
        figures = ping_pong(port, opts.duration, opts.answer_frames)
        wall = time.monotonic() - wall
        hub_cpu = cpu_seconds(hub.pid) - hub_cpu
        dev_cpu = cpu_seconds(dev.pid) - dev_cpu
        own_cpu = time.process_time() - own_cpu
        try:
            dev.wait(timeout=30)
        except subprocess.TimeoutExpired:
            print('  (the device was still answering a backlog after 30 s)')
    finally:
        if dev.poll() is None:
            dev.kill()
        hub.send_signal(signal.SIGTERM)
        out, _ = hub.communicate(timeout=10)
    rtt = figures['rtt'] * 1e3
    lost = figures['pings'] - figures['complete']
    print(f'socketcand through can_hub, 3 processes, {1 / PERIOD:.0f} Hz ping, '
          f'{opts.answer_frames} frames per answer, {opts.duration:.0f} s')
    print(f'  pings {figures["pings"]}, answered completely {figures["complete"]}, '
          f'lost {lost}, sent late (> 1 period) {figures["late"]}')
    if rtt.size:
        print(f'  round trip ms: p50 {np.percentile(rtt, 50):.3f}  p99 '
              f'{np.percentile(rtt, 99):.3f}  max {rtt.max():.3f}')
    print(f'  CPU % of one core: hub {100 * hub_cpu / wall:.1f}, device '
          f'{100 * dev_cpu / wall:.1f}, pinger {100 * own_cpu / wall:.1f}')
    print(f'  TCP reads that split a frame (pinger): {SPLIT_READS.count}')
    for line in out.splitlines():
        if 'stopped' in line:
            print(f'  {line.strip()}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
