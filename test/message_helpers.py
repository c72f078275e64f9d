# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Round trip of every custom message between two nodes in one executor.

Used by test_messages.
"""

import math
import time

from clutch_actuator_interfaces import msg as ca_msg
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy

MESSAGE_TYPES = (
    ca_msg.EngagementCommand,
    ca_msg.EngagementStatus,
    ca_msg.PositionTarget,
    ca_msg.ControllerState,
    ca_msg.ActuatorState,
)


def sample_message(msg_type, seed=1):
    """
    Build a message whose every field holds a distinct, non-default value.

    :param msg_type: a generated ROS message class
    :param seed: varies the values, so two samples differ field by field
    """
    message = msg_type()
    message.header.stamp.sec = 1000 + seed
    message.header.stamp.nanosec = 123456 + seed
    message.header.frame_id = f'frame_{seed}'
    for index, (name, kind) in enumerate(msg_type.get_fields_and_field_types().items()):
        value = seed * 10 + index + 1
        if kind == 'double':
            setattr(message, name, value + 0.25)
        elif kind in ('uint8', 'uint32', 'uint64'):
            setattr(message, name, value % 6 + 1 if kind == 'uint8' else value)
        elif kind == 'boolean':
            setattr(message, name, True)
        elif kind == 'string':
            setattr(message, name, f'{name}-{seed}')
    return message


def fields_equal(a, b):
    """Compare two messages field by field; return the names that differ."""
    differ = []
    for name in type(a).get_fields_and_field_types():
        va, vb = getattr(a, name), getattr(b, name)
        if isinstance(va, float) and math.isnan(va) and math.isnan(vb):
            continue
        if va != vb:
            differ.append(name)
    return differ


def round_trip(context=None, timeout=10.0, seed=1):
    """
    Publish one sample of each custom message from one node and receive it in another.

    :param context: rclpy context (default: the global one, already initialised)
    :param timeout: seconds to wait for all messages
    :param seed: value variation passed to :func:`sample_message`
    :return: dict ``{type name: (sent message, received message or None)}``
    """
    import rclpy
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    talker = rclpy.create_node('graph_check_talker', context=context)
    listener = rclpy.create_node('graph_check_listener', context=context)
    executor = SingleThreadedExecutor(context=context)
    received = {}
    try:
        pubs = {}
        for msg_type in MESSAGE_TYPES:
            topic = 'graph_check/' + msg_type.__name__
            pubs[msg_type] = talker.create_publisher(msg_type, topic, qos)
            listener.create_subscription(
                msg_type, topic,
                lambda m, t=msg_type: received.setdefault(t, m), qos)
        executor.add_node(talker)
        executor.add_node(listener)
        sent = {t: sample_message(t, seed) for t in MESSAGE_TYPES}
        deadline = time.monotonic() + timeout
        while len(received) < len(MESSAGE_TYPES) and time.monotonic() < deadline:
            for msg_type, pub in pubs.items():
                if msg_type not in received and pub.get_subscription_count() > 0:
                    pub.publish(sent[msg_type])
            executor.spin_once(timeout_sec=0.05)
        return {t.__name__: (sent[t], received.get(t)) for t in MESSAGE_TYPES}
    finally:
        executor.shutdown()
        talker.destroy_node()
        listener.destroy_node()
