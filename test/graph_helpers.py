# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""Nodes of the graph on one executor with a test node that drives /clock and the sensors."""

import time

from clutch_actuator.nodes.common import (
    COMMAND_QOS, CONTROL_QOS, make_executor, MONITOR_QOS, sec_to_stamp, STATUS_QOS)
from clutch_actuator_interfaces.msg import EngagementCommand, EngagementStatus
import rclpy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64


class Harness:
    """Nodes plus a test node on one executor; the test publishes /clock and sensors."""

    def __init__(self, context, nodes):
        self.context = context
        self.nodes = nodes
        self.test = rclpy.create_node('harness', namespace='/clutch', context=context)
        self.clock = self.test.create_publisher(Clock, '/clock', 10)
        self.js = self.test.create_publisher(JointState, 'joint_states', CONTROL_QOS)
        self.dt = self.test.create_publisher(JointState, 'drivetrain_state', CONTROL_QOS)
        self.cmd = self.test.create_publisher(EngagementCommand, 'engagement_command',
                                              COMMAND_QOS)
        self.voltages, self.statuses = [], []
        deep = MONITOR_QOS
        self.test.create_subscription(Float64, 'motor_voltage',
                                      lambda m: self.voltages.append((self.now, m.data)), deep)
        self.test.create_subscription(EngagementStatus, 'engagement_status',
                                      lambda m: self.statuses.append((self.now, m)), STATUS_QOS)
        self.executor = make_executor(context)
        for node in nodes + [self.test]:
            self.executor.add_node(node)
        self.now = 0.0

    def spin(self, seconds=0.02):
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.002)

    def wait_matched(self, timeout=5.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and (self.js.get_subscription_count() < 2 or
                                               self.clock.get_subscription_count() < 2):
            self.spin(0.01)

    def advance(self, t, sensors=True, position=-3.0, torque=0.0, output_speed=0.0,
                spin=0.004, effort=0.0, engine_torque=None):
        """
        Set sim time to ``t``; publish sensors stamped ``t`` unless told not to.

        :param position: motor position in joint_states [rad]
        :param torque: input and output shaft torque in drivetrain_state [N*m]
        :param output_speed: output shaft speed (the input shaft turns at 18 rad/s)
        :param spin: how long to spin afterwards [s]
        :param effort: the motor's effort k_t i in joint_states [N*m]
        :param engine_torque: the ``engine`` joint's effort in drivetrain_state [N*m]
            (None: no ``engine`` joint, as over CAN)
        """
        self.now = t
        msg = Clock()
        msg.clock = sec_to_stamp(t)
        self.clock.publish(msg)
        if sensors:
            js = JointState()
            js.header.stamp = sec_to_stamp(t)
            js.name, js.position, js.velocity = ['motor'], [position], [0.0]
            js.effort = [float(effort)]
            dts = JointState()
            dts.header.stamp = sec_to_stamp(t)
            dts.name = ['input_shaft', 'output_shaft', 'inertia_disk']
            dts.velocity = [18.0, float(output_speed), float(output_speed)]
            dts.effort = [float(torque), float(torque), 0.0]
            if engine_torque is not None:
                dts.name.append('engine')
                dts.velocity.append(18.0)
                dts.effort.append(float(engine_torque))
            self.js.publish(js)
            self.dt.publish(dts)
        self.spin(spin)

    def close(self):
        self.executor.shutdown()
        for node in self.nodes + [self.test]:
            node.destroy_node()
