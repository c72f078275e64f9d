# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
CAN backend timing beside plant_sim: closed-loop rate, frame latency, lockstep speed.

Run: ``.venv/bin/python bench/bench_can.py [--duration S]`` after
``source scripts/env.sh``. Prints figures; asserts nothing.

1. Real time, each backend in turn (``build_graph(backend=...)`` in one
   EventsExecutor with a probe node): joint_states rate (every sample
   published: the probe keeps them all, ``MONITOR_QOS``; the controller's
   ``CONTROL_QOS`` keeps the newest only, so the command frame rate below
   is lower when samples come in bursts). For 'can' also the
   rates of the Encoder and AmplifierCommand frames and the latency from an
   Encoder frame to the next AmplifierCommand frame, read by a monitor bus on
   the same virtual channel (p50 / p99): bridge receive poll, joint_states,
   controller, motor_voltage, command frame.
   ``--can-log .blf`` (or another extension) runs the 'can' phase a second
   time with the bridge writing its raw CAN log (``can.log_file``) to a
   temporary file: the same figures with the log's cost in the loop.
2. The ``launch`` scenario in lockstep on both backends, ``--runs`` times each,
   alternating: wall time, real-time factor (median), the KPIs, and the ratio
   of the CAN rate to the plant_sim rate of the same run (the issue asks >= 0.5).
"""

import argparse
import os
from pathlib import Path
import sys
import tempfile
import time
import uuid

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

import can  # noqa: E402
from clutch_actuator.core.config import default_config_path  # noqa: E402
from clutch_actuator.nodes.bringup import build_graph, DEFAULT_NAMESPACE  # noqa: E402
from clutch_actuator.nodes.common import make_executor, MONITOR_QOS  # noqa: E402
from clutch_actuator.scenarios import run_scenario  # noqa: E402
import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402


def real_time(backend, duration, warmup=1.0, log_file=''):
    """Run the graph in real time; return (joint_states rate, latencies in s, frame rates)."""
    context = Context()
    rclpy.init(args=['--ros-args', '--params-file', str(default_config_path())],
               context=context)
    channel = f'bench-{uuid.uuid4().hex}'
    ch = [Parameter('can.channel', value=channel)]
    overrides = {'can_bridge': ch + [Parameter('can.log_file', value=log_file)],
                 'amplifier_emulator': ch}
    monitor = can.Bus(interface='virtual', channel=channel) if backend == 'can' else None
    nodes, executor, count = [], None, [0]
    latencies = []
    frames = {'encoder': 0, 'command': 0}
    try:
        nodes = build_graph(context, parameter_overrides=overrides, backend=backend)
        probe = rclpy.create_node('bench_probe', namespace=DEFAULT_NAMESPACE, context=context)
        probe.create_subscription(JointState, 'joint_states',
                                  lambda _: count.__setitem__(0, count[0] + 1), MONITOR_QOS)
        nodes.append(probe)
        executor = make_executor(context)
        for node in nodes:
            executor.add_node(node)
        ids = None
        if monitor is not None:
            protocol = nodes[0].backend.protocol
            ids = (protocol.frame_id('encoder'), protocol.frame_id('amplifier_command'))
        encoder_at = None
        # Counted after a warm-up: the executor's first round (entities, matching) stalls
        # the graph for a few hundred ms, which a device's clock then skips as an overrun.
        start = time.monotonic() + warmup
        end = start + duration
        counting = False
        while time.monotonic() < end:
            if not counting and time.monotonic() >= start:
                counting = True
                count[0] = 0
                latencies.clear()
                frames.update(encoder=0, command=0)
            executor.spin_once(timeout_sec=0.001)
            while monitor is not None:
                msg = monitor.recv(timeout=0.0)
                if msg is None:
                    break
                if msg.arbitration_id == ids[0]:
                    frames['encoder'] += 1
                    encoder_at = msg.timestamp
                elif msg.arbitration_id == ids[1]:
                    frames['command'] += 1
                    if encoder_at is not None:
                        latencies.append(msg.timestamp - encoder_at)
                        encoder_at = None
    finally:
        if executor is not None:
            executor.shutdown()
        for node in nodes:
            node.destroy_node()
        if monitor is not None:
            monitor.shutdown()
        rclpy.try_shutdown(context=context)
    rates = {k: v / duration for k, v in frames.items()}
    return count[0] / duration, np.array(latencies), rates


def main():
    """Print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--duration', type=float, default=5.0, help='real-time phase [s]')
    parser.add_argument('--warmup', type=float, default=1.0,
                        help='real time: seconds run before counting')
    parser.add_argument('--runs', type=int, default=1,
                        help='lockstep scenario runs per backend (median reported; 0: none)')
    parser.add_argument('--skip-real-time', action='store_true', help='lockstep phase only')
    parser.add_argument('--skip-lockstep', action='store_true', help='real-time phase only')
    parser.add_argument('--can-log', metavar='EXT', help="also the real-time 'can' phase with "
                        'the raw CAN log in this format (.blf, .asc, .log, ...)')
    opts = parser.parse_args()
    if not opts.skip_real_time:
        print('real time (target 1000 Hz):', flush=True)
        phases = [('sim', ''), ('can', '')] + ([('can', opts.can_log)] if opts.can_log else [])
        for backend, log in phases:
            with tempfile.TemporaryDirectory() as folder:
                rate, lat, frames = real_time(backend, opts.duration, opts.warmup,
                                              str(Path(folder) / f'run{log}') if log else '')
            line = f'  {backend + log:8s} joint_states {rate:7.1f} Hz'
            if lat.size:
                line += (f'; encoder frames {frames["encoder"]:.1f} Hz, command frames '
                         f'{frames["command"]:.1f} Hz; encoder -> command frame '
                         f'p50 {1e3 * np.percentile(lat, 50):.3f} ms, '
                         f'p99 {1e3 * np.percentile(lat, 99):.3f} ms ({lat.size} samples)')
            print(line, flush=True)
    if opts.skip_lockstep or opts.runs < 1:
        return
    print('lockstep launch scenario (10 s simulated):', flush=True)
    factors = {'sim': [], 'can': []}
    for run in range(opts.runs):
        for backend in ('sim', 'can'):
            metrics, _, _ = run_scenario('launch', backend=backend)
            factors[backend].append(metrics['real_time_factor'])
            print(f'  {backend:4s} wall {metrics["wall_time_s"]:.2f} s, real-time factor '
                  f'{metrics["real_time_factor"]:.2f}, kiss {metrics["kiss_time_s"]} s, '
                  f'sync {metrics["sync_time_s"]} s, {metrics["final_state"]}', flush=True)
    sim, over_can = np.median(factors['sim']), np.median(factors['can'])
    print(f'  median of {opts.runs}: sim {sim:.2f}x, can {over_can:.2f}x real time; '
          f'can / sim = {over_can / sim:.2f} (target >= 0.5)')


if __name__ == '__main__':
    main()
