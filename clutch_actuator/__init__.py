# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
HIL node graph for an electromechanical dry-clutch actuator with self-energizing mechanism.

The ROS-free core (plant model, controller, supervisor, CAN protocol) lives in
:mod:`clutch_actuator.core`; nodes are thin rclpy adapters around it and the
executables in :mod:`clutch_actuator.tools` are registered in ``setup.py``.
"""
