# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
cmake_minimum_required(VERSION 3.8)
project(clutch_actuator_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(action_msgs REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/ActuatorState.msg"
  "msg/ControllerState.msg"
  "msg/EngagementCommand.msg"
  "msg/EngagementStatus.msg"
  "msg/PositionTarget.msg"
  "msg/SafeState.msg"
  "action/Engage.action"
  DEPENDENCIES action_msgs std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
