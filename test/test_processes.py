# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""plant_sim, controller and supervisor as three processes, started the way `ros2 run` does."""

import time

from clutch_actuator.core.supervisor import State
from clutch_actuator.nodes.common import COMMAND_QOS, STATUS_QOS
from clutch_actuator_interfaces.msg import EngagementCommand, EngagementStatus
from process_helpers import output_tails, start_node, stop_nodes
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor

pytestmark = pytest.mark.ros


@pytest.mark.timeout(180)
def test_three_processes_launch_to_engaged(ros_context):
    procs = [start_node(exe) for exe in ('plant_sim', 'controller', 'supervisor')]
    node = rclpy.create_node('process_test', namespace='/clutch', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    statuses = []
    node.create_subscription(EngagementStatus, 'engagement_status', statuses.append,
                             STATUS_QOS)
    pub = node.create_publisher(EngagementCommand, 'engagement_command', COMMAND_QOS)
    try:
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline and not (statuses and
                                                   pub.get_subscription_count() > 0):
            executor.spin_once(timeout_sec=0.05)
            assert all(p.poll() is None for p in procs), 'a node exited early'
        assert statuses, 'no engagement_status from the supervisor process'
        msg = EngagementCommand()
        msg.command = EngagementCommand.LAUNCH
        pub.publish(msg)
        deadline = time.monotonic() + 120.0
        while time.monotonic() < deadline and not (statuses and
                                                   statuses[-1].state == State.ENGAGED):
            executor.spin_once(timeout_sec=0.05)
        states = [s.state for s in statuses]
        assert State.APPROACH in states and State.SLIPPING in states
        assert statuses[-1].state == State.ENGAGED, statuses[-1].detail
        assert statuses[-1].kiss_point_detected
    finally:
        executor.shutdown()
        node.destroy_node()
        codes = stop_nodes(procs)
    assert codes == [0, 0, 0], output_tails(procs)
