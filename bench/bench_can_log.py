# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Cost per frame of the raw CAN log (``LoggingBus``), per format, against the bare bus.

Run: ``python bench/bench_can_log.py [--samples N] [--formats .blf .asc .log]``
after ``source scripts/env.sh``. No ROS. Prints figures; asserts nothing.

The bridge's traffic of one 1 kHz sample, on python-can's virtual bus: the
emulator (a second bus, not timed) sends the five device frames of a sample
(AmplifierStatus, Encoder, the three sensor frames, as
:class:`clutch_actuator.can.emulator.AmplifierEmulator` encodes them with the
plant running), the bridge's bus receives them (``recv(timeout=0)``) and sends
one AmplifierCommand. Timed: the bridge's six calls per sample, bare and
through ``LoggingBus`` for each format (the same frames each time). Printed
per frame: mean, p50, p99, p99.9 and max of the call, the overhead against
the bare bus (of the mean CPU time, ``time.thread_time``, which a preemption
does not inflate, and of the wall-time medians), the file's bytes per frame,
and the final flush and close. The overhead x 6 frames is what the log adds to each 1 ms cycle.
Last, the BLF writer's container writes (compress and write, inside the one
call that fills a container), with python-can's defaults and as
``LoggingBus`` sets them.
"""

import argparse
import os
from pathlib import Path
import sys
import tempfile
import time

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import can  # noqa: E402
from clutch_actuator.can.bus import load_protocol, open_configured_bus  # noqa: E402
from clutch_actuator.can.canlog import (  # noqa: E402
    BLF_COMPRESSION_LEVEL, BLF_CONTAINER_SIZE, LoggingBus)
from clutch_actuator.can.emulator import AmplifierEmulator  # noqa: E402
from clutch_actuator.can.protocol import COMMAND, Sender  # noqa: E402
from clutch_actuator.core.params import ModelParams  # noqa: E402
import numpy as np  # noqa: E402

DT = 1e-3
CHANNEL = 'can0'
"""The runs' virtual channel (one run at a time), named as a rig's bus: 'can0' in the logs."""


def device_frames(samples):
    """Return the emulator's frames of ``samples`` samples (a list per sample) and commands."""
    protocol = load_protocol('')
    params = ModelParams()
    emulator = AmplifierEmulator(params, protocol)
    sender = Sender(protocol, COMMAND)
    frames, commands = [], []
    for n in range(samples):
        voltage = 3.0 * np.sin(2 * np.pi * 0.5 * n * DT)
        commands.append((voltage, 1))
        frames.append(emulator.step(n * DT, DT, received=[
            sender.message({'voltage': voltage, 'enable': 1})]))
    return frames, commands


def run(samples, frames, commands, log_file):
    """Time the bridge side's calls; return (per-call seconds, bus)."""
    channel = CHANNEL
    bus = open_configured_bus({'can.interface': 'virtual', 'can.channel': channel,
                               'can.bitrate': 500000, 'can.log_file': log_file})
    device = can.Bus(interface='virtual', channel=channel)
    protocol = load_protocol('')
    sender = Sender(protocol, COMMAND)
    per_sample = len(frames[0]) + 1
    times = np.empty(samples * per_sample)
    cpu = np.empty(samples * per_sample)
    clock, cpu_clock = time.perf_counter, time.thread_time
    k = 0
    try:
        for n in range(samples):
            for msg in frames[n]:
                device.send(msg)
            for _ in frames[n]:
                c0, t0 = cpu_clock(), clock()
                bus.recv(timeout=0.0)
                times[k], cpu[k] = clock() - t0, cpu_clock() - c0
                k += 1
            voltage, enable = commands[n]
            msg = sender.message({'voltage': voltage, 'enable': enable})
            c0, t0 = cpu_clock(), clock()
            bus.send(msg, timeout=0.0)
            times[k], cpu[k] = clock() - t0, cpu_clock() - c0
            k += 1
            while device.recv(timeout=0.0) is not None:
                pass
        t0 = clock()
        bus.shutdown()
        close = clock() - t0
    finally:
        device.shutdown()
    return (times[:k], cpu[:k]), close, bus


def blf_compressions(frames, tuned, folder):
    """Return the durations [s] of the BLF writer's container writes (zlib, then write)."""
    path = Path(folder) / f'flush-{tuned}.blf'
    bus = None
    if tuned:
        bus = LoggingBus(can.Bus(interface='virtual', channel=CHANNEL), path, CHANNEL)
        writer = bus.writer
    else:
        writer = can.Logger(path)       # python-can's defaults: level 6, 128 KiB containers
    flush, durations = writer._flush, []

    def timed():
        t0 = time.perf_counter()
        flush()
        durations.append(time.perf_counter() - t0)
    writer._flush = timed
    for sample in frames:
        for msg in sample:
            writer.on_message_received(msg)
    count = len(durations)
    if bus is not None:
        bus.shutdown()
    else:
        writer.stop()
    return np.array(durations[:count])


def line(name, result, base=None, size=None, close=None):
    """Format one result."""
    us = 1e6
    times, cpu = result
    text = (f'  {name:5s} CPU {cpu.mean() * us:5.2f}; wall mean {times.mean() * us:6.2f}  p50 '
            f'{np.percentile(times, 50) * us:5.2f}  p99 {np.percentile(times, 99) * us:6.2f}  '
            f'p99.9 {np.percentile(times, 99.9) * us:6.1f}  max {times.max() * us:6.0f} us')
    if base is not None:
        text += (f'; + {(cpu.mean() - base[1].mean()) * us:4.2f} CPU, + '
                 f'{(np.percentile(times, 50) - np.percentile(base[0], 50)) * us:4.2f} p50 '
                 'us/frame')
    if size is not None:
        text += f', {size / times.size:5.1f} B/frame'
    if close is not None:
        text += f', close {close * 1e3:.1f} ms'
    return text


def main():
    """Print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--samples', type=int, default=10000,
                        help='1 kHz samples per run (6 frames each; default 10000 = 10 s)')
    parser.add_argument('--formats', nargs='+', default=['.blf', '.asc', '.log', '.trc'],
                        help='log extensions to time')
    opts = parser.parse_args()
    frames, commands = device_frames(opts.samples)
    print(f'{opts.samples} samples, {len(frames[0]) + 1} frames each (bridge side: '
          f'recv x {len(frames[0])}, send x 1), per frame:', flush=True)
    bare, _, _ = run(opts.samples, frames, commands, '')
    print(line('bare', bare), flush=True)
    print(f'  (load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs)', flush=True)
    with tempfile.TemporaryDirectory() as folder:
        for suffix in opts.formats:
            path = Path(folder) / f'run{suffix}'
            times, close, bus = run(opts.samples, frames, commands, str(path))
            print(line(suffix, times, bare, path.stat().st_size, close)
                  + (f' ({bus.write_errors} write errors)' if bus.write_errors else ''),
                  flush=True)
        print('BLF container writes (each one inside the send or recv that fills it):')
        for tuned, what in ((False, "python-can's defaults (zlib 6, 128 KiB)"),
                            (True, f'LoggingBus (zlib {BLF_COMPRESSION_LEVEL}, '
                                   f'{BLF_CONTAINER_SIZE // 1024} KiB)')):
            d = blf_compressions(frames, tuned, folder)
            frames_each = opts.samples * 5 / max(1, d.size)
            print(f'  {what}: {d.size} in {opts.samples * 5} device frames (one per '
                  f'{frames_each / 5:.0f} samples), median {np.median(d) * 1e3:.2f} ms, '
                  f'max {d.max() * 1e3:.2f} ms', flush=True)


if __name__ == '__main__':
    main()
