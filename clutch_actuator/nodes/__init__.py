# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Thin rclpy adapters around the ROS-free core, one module per node.

A node converts messages to calls of the core's ``step(...)`` and back;
:mod:`clutch_actuator.nodes.common` holds what they share (QoS profiles,
parameter declaration, diagnostics, the ``main`` loop).
"""
