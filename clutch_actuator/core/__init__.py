# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The ROS-free core: parameters, plant model, design analysis, trajectories.

Nothing here imports rclpy; nodes, tests, benchmarks and tools share it.
"""
