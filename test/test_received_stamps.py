# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
A received stamp at the end of the int32 range does not kill the supervisor node.

Defect 10: joint_states stamped sec 2^31 - 1, nanosec 999999999 made
``sec_to_ns`` raise in the supervisor node's ``_publish_target`` (the float
2147483648.0 s lies one rounding past the int32 range), the exception left the
subscription callback and the process exited. The conversions are total now
(``clutch_actuator.core.timebase``); the node stays up and answers the next
sample.
"""

import time

from builtin_interfaces.msg import Time
from clutch_actuator.nodes.common import CONTROL_QOS, make_executor, set_stamp
from clutch_actuator.nodes.supervisor import SupervisorNode
from clutch_actuator_interfaces.msg import PositionTarget
import pytest
import rclpy
from sensor_msgs.msg import JointState

pytestmark = pytest.mark.ros

LARGEST = Time(sec=2 ** 31 - 1, nanosec=999_999_999)


def samples(stamp):
    js = JointState(name=['motor'], position=[-3.0], velocity=[0.0], effort=[0.0])
    dts = JointState(name=['input_shaft', 'output_shaft'], position=[0.0, 0.0],
                     velocity=[0.0, 0.0], effort=[0.0, 0.0])
    js.header.stamp = dts.header.stamp = stamp
    return dts, js


def spin_until(executor, done, timeout=5.0):
    deadline = time.monotonic() + timeout
    while not done() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.01)
    return done()


def test_supervisor_survives_the_largest_stamp_and_answers_the_next_sample(ros_context):
    node = SupervisorNode(context=ros_context, namespace='/clutch')
    probe = rclpy.create_node('stamp_probe', namespace='/clutch', context=ros_context)
    executor = make_executor(ros_context)
    try:
        targets = []
        probe.create_subscription(PositionTarget, 'position_target', targets.append,
                                  CONTROL_QOS)
        pub_js = probe.create_publisher(JointState, 'joint_states', CONTROL_QOS)
        pub_dts = probe.create_publisher(JointState, 'drivetrain_state', CONTROL_QOS)
        for n in (node, probe):
            executor.add_node(n)
        assert spin_until(executor, lambda: pub_js.get_subscription_count() >= 1 and
                          node.pub_target.get_subscription_count() >= 1)
        for pub, msg in zip((pub_dts, pub_js), samples(LARGEST)):
            pub.publish(msg)
        spin_until(executor, lambda: False, timeout=0.3)     # raised out of spin before
        for target in targets:                               # any answer is a valid stamp
            assert 0 <= target.header.stamp.nanosec < 10 ** 9
        # Still alive: a sample on the node's own clock is answered.
        before = len(targets)
        now = Time()
        set_stamp(now, node.get_clock().now().nanoseconds)
        for pub, msg in zip((pub_dts, pub_js), samples(now)):
            pub.publish(msg)
        assert spin_until(executor, lambda: len(targets) > before), 'supervisor silent'
    finally:
        executor.shutdown()
        probe.destroy_node()
        node.destroy_node()
