# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The rclpy floor of the CAN graph: the graph's message pattern with callbacks that do nothing.

Run by ``bench/bench_can_processes.py --layout relay`` (or by hand:
``python bench/rclpy_relay.py --port PORT`` with a hub and an emulator
running). One process, as ``bringup``: a reader thread on python-can's
socketcand client (the nodes' :class:`~clutch_actuator.can.reader.FrameReader`)
wakes an rclpy EventsExecutor, which takes the frames; at each encoder frame a
``bridge`` node publishes a JointState on ``joint_states`` and one on
``drivetrain_state``; a ``controller`` node and a ``supervisor`` node subscribe
to ``joint_states`` (the supervisor to ``drivetrain_state`` too), the
controller publishes a Float64 on ``motor_voltage``, and the bridge sends a
command frame for each one. Nothing is decoded, checked or computed: what this
process costs is rclpy's, DDS's and python-can's share of each sample, the
least the graph can cost on this machine with the same stack.
"""

import argparse
from pathlib import Path
import signal
import sys
import threading

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import can  # noqa: E402
from clutch_actuator import graph  # noqa: E402
from clutch_actuator.can.bus import open_bus  # noqa: E402
from clutch_actuator.can.protocol import Protocol  # noqa: E402
from clutch_actuator.can.reader import FrameReader  # noqa: E402
from clutch_actuator.nodes.common import make_executor, spin_until_complete  # noqa: E402
import rclpy  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.task import Future  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402


def main(argv=None):
    """Relay until SIGINT / SIGTERM."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0], allow_abbrev=False)
    parser.add_argument('--port', type=int, required=True, help="the hub's TCP port")
    parser.add_argument('--host', default='127.0.0.1')
    args, _ = parser.parse_known_args(argv)
    protocol = Protocol()
    encoder_id = protocol.frame_id('encoder')
    command = protocol.make_message('amplifier_command', {'voltage': 0.0, 'enable': False})
    qos = graph.qos_profile('CONTROL')
    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    bridge = Node('bridge', context=context)
    controller = Node('controller', context=context)
    supervisor = Node('supervisor', context=context)
    js_pub = bridge.create_publisher(JointState, 'joint_states', qos)
    dt_pub = bridge.create_publisher(JointState, 'drivetrain_state', qos)
    v_pub = controller.create_publisher(Float64, 'motor_voltage', qos)
    js, dts, volt = JointState(), JointState(), Float64()
    js.name, js.position, js.velocity, js.effort = ['motor'], [0.0], [0.0], [0.0]
    dts.name, dts.velocity, dts.effort = ['a', 'b', 'c'], [0.0] * 3, [0.0] * 3
    bus = open_bus('socketcand', 'can0', 0, args.host, args.port)
    executor = make_executor(context)
    reader = None

    def on_frames():
        for _, item in reader.take():
            if isinstance(item, can.Message) and item.arbitration_id == encoder_id:
                js_pub.publish(js)
                dt_pub.publish(dts)

    def wake():
        executor.create_task(on_frames)

    controller.create_subscription(JointState, 'joint_states',
                                   lambda msg: v_pub.publish(volt), qos)
    supervisor.create_subscription(JointState, 'joint_states', lambda msg: None, qos)
    supervisor.create_subscription(JointState, 'drivetrain_state', lambda msg: None, qos)
    bridge.create_subscription(Float64, 'motor_voltage', lambda msg: bus.send(command), qos)
    reader = FrameReader(lambda: bus, wake)
    for node in (bridge, controller, supervisor):
        executor.add_node(node)
    stopped = Future()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: threading.Thread(
            target=stopped.set_result, args=(True,)).start())
    reader.start()
    try:
        spin_until_complete(executor, context, stopped, idle_period=0.05)
    finally:
        reader.stop()
        bus.shutdown()
        executor.shutdown()
        rclpy.shutdown(context=context)
    return 0


if __name__ == '__main__':
    sys.exit(main())
