# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
A received stamp at the end of the int32 range does not kill the supervisor node.

Defect 10: joint_states stamped sec 2^31 - 1, nanosec 999999999 made
``sec_to_ns`` raise in the supervisor node's ``_publish_target`` (the float
2147483648.0 s lies one rounding past the int32 range), the exception left the
subscription callback and the process exited. The conversions are total now
(``clutch_actuator.core.timebase``), and the supervisor rejects and counts a
sample stamped that far from its clock (``stamp_tolerance``), so the node stays
up and answers.
"""

import time

from builtin_interfaces.msg import Time
from clutch_actuator.nodes.common import COMMAND_QOS, CONTROL_QOS, make_executor, STATUS_QOS
from clutch_actuator.nodes.supervisor import SupervisorNode
from clutch_actuator_interfaces.msg import EngagementCommand, EngagementStatus, PositionTarget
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


def test_supervisor_survives_the_largest_stamp_and_answers_a_command(ros_context):
    node = SupervisorNode(context=ros_context, namespace='/clutch')
    probe = rclpy.create_node('stamp_probe', namespace='/clutch', context=ros_context)
    executor = make_executor(ros_context)
    try:
        targets, statuses = [], []
        probe.create_subscription(PositionTarget, 'position_target', targets.append,
                                  CONTROL_QOS)
        probe.create_subscription(EngagementStatus, 'engagement_status', statuses.append,
                                  STATUS_QOS)
        pub_js = probe.create_publisher(JointState, 'joint_states', CONTROL_QOS)
        pub_dts = probe.create_publisher(JointState, 'drivetrain_state', CONTROL_QOS)
        pub_cmd = probe.create_publisher(EngagementCommand, 'engagement_command', COMMAND_QOS)
        for n in (node, probe):
            executor.add_node(n)

        def largest_taken():
            # Best effort: send the sample again until the node has taken it. It lies
            # far beyond stamp_tolerance of the clock, so it is rejected and counted;
            # before, it raised out of spin (sec_to_ns(2147483648.0) in _publish_target).
            if not node.rejected_stamps['joint_states']:
                for pub, msg in zip((pub_dts, pub_js), samples(LARGEST)):
                    pub.publish(msg)
                return False
            return True

        assert spin_until(executor, largest_taken, timeout=10.0), 'sample never taken'
        assert node.callback_exceptions == 0, node.last_exception
        for target in targets:                               # every target a valid stamp
            assert 0 <= target.header.stamp.nanosec < 10 ** 9
            assert target.header.stamp.sec < LARGEST.sec
        # Still alive: a command is answered with a status.
        cmd = EngagementCommand()
        cmd.command = EngagementCommand.RESET
        assert spin_until(executor, lambda: pub_cmd.get_subscription_count() >= 1)
        pub_cmd.publish(cmd)
        assert spin_until(executor, lambda: any(s.command_count >= 1 for s in statuses)), \
            'supervisor silent'
    finally:
        executor.shutdown()
        probe.destroy_node()
        node.destroy_node()
