# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
What rclpy and Fast DDS cost here: the graph's message pattern with no work in it.

Run: ``.venv/bin/python bench/bench_middleware.py [--duration S]`` after
``source scripts/env.sh``. Prints figures; asserts nothing.

The nodes below are hollow: the topics, message types, QoS and publish /
subscribe pattern of ``plant_sim``, ``controller`` and ``supervisor``, with
messages built once and no physics, control law or state machine. What they
cost is the floor under ``bench_graph.py``'s figures on this machine: the
node graph can only be cheaper than this by exchanging fewer messages.

Phases (each in one process and one EventsExecutor, driven like the
executables by ``spin_until_complete`` and, for comparison, by a loop on
``spin_once``):

1. ``timer``: a 1 kHz rclpy timer with an empty callback;
2. ``pair``: the smallest closed loop -- a 1 kHz timer publishes joint_states,
   a second node answers each with motor_voltage, the first receives it;
3. ``graph``: the graph's pattern -- per sample joint_states and
   drivetrain_state out (actuator_state only while subscribed), the
   controller answers with motor_voltage (controller_state too in lockstep,
   or while subscribed), the supervisor listens to both sensor topics and
   sends position_target every 10th sample (its 10 ms cycle);
4. ``pair lockstep`` / ``graph lockstep``: the same, but the next sample goes
   out as soon as the answer arrives (plus ``/clock`` in the graph), as in
   the lockstep mode; the figure is samples per wall second / 1000.

Before the phases, the bare ``time.sleep(0.001)`` loop of ``bench_graph.py``
runs as the machine's baseline; each real-time phase reports its own timer
period too. Latency is the plant's own: from just before it publishes joint_states to the
arrival of the motor_voltage that answers it (the loop's round trip).
"""

import argparse
import os
from pathlib import Path
import sys
import time

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))   # the source tree's package
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

from clutch_actuator.nodes.common import (  # noqa: E402
    CONTROL_QOS, make_executor, spin_until_complete)
from clutch_actuator_interfaces.msg import (  # noqa: E402
    ActuatorState, ControllerState, PositionTarget)
from graph_probe import bare_sleep_loop  # noqa: E402
import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.task import Future  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402


def _joint_state(names):
    msg = JointState()
    msg.name = list(names)
    msg.position = [0.0] * len(names)
    msg.velocity = [0.0] * len(names)
    msg.effort = [0.0] * len(names)
    return msg


class HollowPlant(Node):
    """Publish the sensor topics at 1 kHz (or on each answer in lockstep); time the answers."""

    def __init__(self, context, graph, lockstep):
        """
        Create the plant.

        :param context: rclpy context
        :param graph: publish the graph's three sensor topics (else joint_states only)
        :param lockstep: publish the next sample when the answer arrives, not on a timer
        """
        super().__init__('plant_sim', context=context)
        self.graph, self.lockstep = graph, lockstep
        self.js = _joint_state(['motor'])
        self.dts = _joint_state(['input_shaft', 'output_shaft', 'inertia_disk'])
        self.truth = ActuatorState()
        self.clock = Clock()
        self.pub_js = self.create_publisher(JointState, 'joint_states', CONTROL_QOS)
        self.pub_dt = self.create_publisher(JointState, 'drivetrain_state', CONTROL_QOS)
        self.pub_truth = self.create_publisher(ActuatorState, 'actuator_state', CONTROL_QOS)
        self.pub_clock = self.create_publisher(Clock, '/clock', 10)
        self.sent = None
        self.latencies = []
        self.ticks = []             # perf_counter_ns of each sample sent
        self.samples = 0
        if lockstep:
            answer = (ControllerState, 'controller_state') if graph else \
                (Float64, 'motor_voltage')
            self.create_subscription(*answer, self._on_answer, CONTROL_QOS)
        else:
            self.create_subscription(Float64, 'motor_voltage', self._on_answer, CONTROL_QOS)
            self.create_timer(1e-3, self.publish)

    def publish(self):
        """Send one sample."""
        self.samples += 1
        ns = self.samples * 1_000_000
        self.js.header.stamp.sec, self.js.header.stamp.nanosec = divmod(ns, 10 ** 9)
        self.js.position[0] = float(self.samples)
        if self.graph:
            if self.lockstep:
                self.clock.clock = self.js.header.stamp
                self.pub_clock.publish(self.clock)
            self.truth.header.stamp = self.dts.header.stamp = self.js.header.stamp
            if self.pub_truth.get_subscription_count():     # as plant_sim: only when heard
                self.pub_truth.publish(self.truth)
            self.pub_dt.publish(self.dts)
        self.sent = time.perf_counter_ns()
        self.ticks.append(self.sent)
        self.pub_js.publish(self.js)

    def _on_answer(self, msg):
        if self.sent is not None:
            self.latencies.append(time.perf_counter_ns() - self.sent)
            self.sent = None
        if self.lockstep:
            self.publish()


class HollowController(Node):
    """Answer each joint_states with motor_voltage (and controller_state in the graph)."""

    def __init__(self, context, graph, lockstep):
        """
        Create the controller.

        :param context: rclpy context
        :param graph: also subscribe position_target and publish controller_state
        :param lockstep: controller_state always (the plant's answer), else only when heard
        """
        super().__init__('controller', context=context)
        self.graph, self.lockstep = graph, lockstep
        self.v, self.state = Float64(), ControllerState()
        self.pub_v = self.create_publisher(Float64, 'motor_voltage', CONTROL_QOS)
        self.pub_state = self.create_publisher(ControllerState, 'controller_state', CONTROL_QOS)
        self.create_subscription(JointState, 'joint_states', self._on_joints, CONTROL_QOS)
        if graph:
            self.create_subscription(PositionTarget, 'position_target', lambda msg: None,
                                     CONTROL_QOS)

    def _on_joints(self, msg):
        self.v.data = msg.position[0]
        self.pub_v.publish(self.v)
        if self.graph and (self.lockstep or self.pub_state.get_subscription_count()):
            self.state.header.stamp = msg.header.stamp
            self.pub_state.publish(self.state)


class HollowSupervisor(Node):
    """Send position_target every 10th joint_states (the TCU cycle); listen to drivetrain_state."""

    def __init__(self, context):
        """
        Create the supervisor.

        :param context: rclpy context
        """
        super().__init__('supervisor', context=context)
        self.target = PositionTarget()
        self.samples = 0
        self.pub = self.create_publisher(PositionTarget, 'position_target', CONTROL_QOS)
        self.create_subscription(JointState, 'joint_states', self._on_joints, CONTROL_QOS)
        self.create_subscription(JointState, 'drivetrain_state', lambda msg: None, CONTROL_QOS)

    def _on_joints(self, msg):
        self.samples += 1
        if self.samples % 10 == 1:
            self.target.header.stamp = msg.header.stamp
            self.pub.publish(self.target)


def run_phase(name, duration, domain_id, spin='until'):
    """
    Run one phase; return a dict of its figures.

    :param name: 'timer', 'pair', 'graph', 'pair lockstep' or 'graph lockstep'
    :param duration: measured wall time [s] (after 1 s of warm-up)
    :param domain_id: ROS domain of the phase
    :param spin: 'until' (``spin_until_complete``, as ``run_nodes`` does) or
        'once' (a loop on ``spin_once(timeout_sec=0.01)``)
    """
    context = Context()
    rclpy.init(context=context, domain_id=domain_id)
    nodes = []
    try:
        lockstep = name.endswith('lockstep')
        ticks = []
        if name == 'timer':
            node = Node('timer', context=context)
            node.create_timer(1e-3, lambda: ticks.append(time.perf_counter_ns()))
            nodes = [node]
        else:
            graph = name.startswith('graph')
            nodes = [HollowPlant(context, graph, lockstep),
                     HollowController(context, graph, lockstep)]
            if graph:
                nodes.append(HollowSupervisor(context))
        executor = make_executor(context)
        for node in nodes:
            executor.add_node(node)
        plant = nodes[0] if isinstance(nodes[0], HollowPlant) else None
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            if plant is not None and lockstep and plant.samples == 0 and \
                    plant.pub_js.get_subscription_count() > 0:
                plant.publish()
            executor.spin_once(timeout_sec=0.01)
        ticks.clear()
        if plant is not None:
            plant.latencies.clear()
            plant.ticks.clear()
            samples0 = plant.samples
        cpu0, t0 = _cpu(), time.monotonic()
        if spin == 'until':
            spin_until_complete(executor, context, Future(), timeout_sec=duration)
        else:
            while time.monotonic() - t0 < duration:
                executor.spin_once(timeout_sec=0.01)
        wall, cpu = time.monotonic() - t0, _cpu() - cpu0
        out = {'phase': name, 'spin': spin, 'cpu_pct': 100.0 * cpu / wall}
        if plant is not None and not lockstep:
            ticks = plant.ticks
        if ticks:
            period = np.diff(np.asarray(ticks, dtype=float)) * 1e-6
            out.update(period_p50_ms=float(np.percentile(period, 50)),
                       period_p99_ms=float(np.percentile(period, 99)),
                       missed_pct=100.0 * float(np.mean(period > 1.5)))
        if plant is not None:
            rate = (plant.samples - samples0) / wall
            lat = np.asarray(plant.latencies, dtype=float) * 1e-3
            out.update(rate_hz=rate, latency_p50_us=float(np.percentile(lat, 50)),
                       latency_p99_us=float(np.percentile(lat, 99)))
            if lockstep:
                out['x_real_time'] = rate / 1000.0
        executor.shutdown()
        return out
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=context)


def _cpu():
    t = os.times()
    return t.user + t.system


def main(argv=None):
    """Run the phases and print a table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--duration', type=float, default=10.0, help='seconds per phase')
    parser.add_argument('--spin', nargs='+', choices=('until', 'once'),
                        default=['until', 'once'],
                        help='run loops to measure (default: both, until first)')
    parser.add_argument('--domain-id', type=int, default=None,
                        help='ROS domain (default: from this process id)')
    args = parser.parse_args(argv)
    domain = args.domain_id if args.domain_id is not None else os.getpid() % 100 + 100
    print(f'bench_middleware: {args.duration:.0f} s per phase, ROS_DOMAIN_ID {domain}, '
          f'{os.cpu_count()} cores')
    bare = bare_sleep_loop(args.duration) * 1e-6
    print(f'bare time.sleep(0.001) loop: period p50 / p99 {np.percentile(bare, 50):.3f} / '
          f'{np.percentile(bare, 99):.3f} ms, > 1.5 ms {100.0 * np.mean(bare > 1.5):.2f} %')
    print(f'{"phase":<16}{"spin":>6}{"CPU % of a core":>16}{"rate Hz":>10}{"x real time":>12}'
          f'{"round trip p50 / p99 us":>26}{"period p50 / p99 ms":>22}{"> 1.5 ms %":>12}')
    for name, spin in [(n, s) for n in ('timer', 'pair', 'graph', 'pair lockstep',
                                        'graph lockstep') for s in args.spin]:
        r = run_phase(name, args.duration, domain, spin)
        rate = f'{r["rate_hz"]:.0f}' if 'rate_hz' in r else '-'
        speed = f'{r["x_real_time"]:.1f}' if 'x_real_time' in r else '-'
        lat = f'{r["latency_p50_us"]:.0f} / {r["latency_p99_us"]:.0f}' \
            if 'latency_p50_us' in r else '-'
        period = f'{r["period_p50_ms"]:.3f} / {r["period_p99_ms"]:.3f}' \
            if 'period_p50_ms' in r else '-'
        missed = f'{r["missed_pct"]:.2f}' if 'missed_pct' in r else '-'
        print(f'{name:<16}{spin:>6}{r["cpu_pct"]:>16.1f}{rate:>10}{speed:>12}{lat:>26}{period:>22}'
              f'{missed:>12}', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
