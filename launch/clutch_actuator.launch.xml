<?xml version="1.0"?>
<!--
  SPDX-FileCopyrightText: 2026 clutch_actuator contributors
  SPDX-License-Identifier: Apache-2.0

  The clutch_actuator graph, one process per node (bringup composes the same
  nodes in one process). Needs a ROS 2 Jazzy install with ros2launch:

    ros2 launch clutch_actuator clutch_actuator.launch.xml
    ros2 launch clutch_actuator clutch_actuator.launch.xml lockstep:=true record:=true
    ros2 launch clutch_actuator clutch_actuator.launch.xml backend:=can can_channel:=can0
    ros2 launch clutch_actuator clutch_actuator.launch.xml backend:=can can_channel:=vcan0 emulator:=true
    ros2 launch clutch_actuator clutch_actuator.launch.xml -s     (the arguments)

  Every node reads params_file, then overrides_file; what an argument sets
  (lockstep, the CAN bus, the DBC) goes to each node in a params file of its
  own after both, so it wins over their node blocks.
-->
<launch>
  <arg name="namespace" default="/clutch"
       description="namespace of every node (topics are relative to it)"/>
  <arg name="params_file"
       default="$(find-pkg-share clutch_actuator)/config/clutch_actuator.yaml"
       description="ROS params file every node reads"/>
  <arg name="overrides_file" default="$(var params_file)"
       description="a second params file read after params_file; its entries win, node blocks included (e.g. a rig's realtime.* settings)"/>
  <arg name="backend" default="sim"
       description="sim: the plant simulator; can: the CAN bridge to the amplifier and encoder">
    <choice value="sim"/>
    <choice value="can"/>
  </arg>
  <arg name="lockstep" default="false"
       description="simulated time: the plant (or the amplifier emulator) advances one sample per controller answer">
    <choice value="true"/>
    <choice value="false"/>
  </arg>
  <arg name="can_interface" default="socketcan"
       description="backend can: python-can interface (socketcan on a Linux rig; 'virtual' exists only inside one process: use bringup --backend can)"/>
  <arg name="can_channel" default="can0"
       description="backend can: CAN channel, e.g. can0, or vcan0 with emulator:=true"/>
  <arg name="dbc_file"
       default="$(find-pkg-share clutch_actuator)/config/clutch_actuator.dbc"
       description="backend can: DBC database of the amplifier and encoder frames"/>
  <arg name="emulator" default="false"
       description="backend can: also start amplifier_emulator on the same bus (a bench without the rig)">
    <choice value="true"/>
    <choice value="false"/>
  </arg>
  <arg name="record" default="false"
       description="also start the recorder (a rosbag2 bag, MCAP storage)">
    <choice value="true"/>
    <choice value="false"/>
  </arg>
  <arg name="bag" default=""
       description="record:=true: bag folder to create ('': out/bags/TIME under the working directory)"/>

  <!-- python-can's virtual bus does not cross processes: refuse instead of faulting later. -->
  <let name="in_process_bus"
       value="$(and $(equals $(var backend) can) $(equals $(var can_interface) virtual))"/>

  <group if="$(var in_process_bus)">
    <log message="can_interface:=virtual is a bus inside one process; use 'ros2 run clutch_actuator bringup --backend can', or a vcan device: can_interface:=socketcan can_channel:=vcan0 emulator:=true"/>
    <shutdown reason="can_interface:=virtual cannot connect separate processes"/>
  </group>

  <group unless="$(var in_process_bus)">
    <node pkg="clutch_actuator" exec="plant_sim" name="plant_sim"
          namespace="$(var namespace)" output="screen"
          if="$(equals $(var backend) sim)">
      <param from="$(var params_file)"/>
      <param from="$(var overrides_file)"/>
      <param name="lockstep" value="$(var lockstep)"/>
    </node>

    <node pkg="clutch_actuator" exec="can_bridge" name="can_bridge"
          namespace="$(var namespace)" output="screen"
          if="$(equals $(var backend) can)">
      <param from="$(var params_file)"/>
      <param from="$(var overrides_file)"/>
      <param name="lockstep" value="$(var lockstep)"/>
      <param name="can.interface" value="$(var can_interface)" type="str"/>
      <param name="can.channel" value="$(var can_channel)" type="str"/>
      <param name="dbc_file" value="$(var dbc_file)" type="str"/>
    </node>

    <node pkg="clutch_actuator" exec="amplifier_emulator" name="amplifier_emulator"
          namespace="$(var namespace)" output="screen"
          if="$(and $(equals $(var backend) can) $(var emulator))">
      <param from="$(var params_file)"/>
      <param from="$(var overrides_file)"/>
      <param name="lockstep" value="$(var lockstep)"/>
      <param name="can.interface" value="$(var can_interface)" type="str"/>
      <param name="can.channel" value="$(var can_channel)" type="str"/>
      <param name="dbc_file" value="$(var dbc_file)" type="str"/>
    </node>

    <node pkg="clutch_actuator" exec="controller" name="controller"
          namespace="$(var namespace)" output="screen">
      <param from="$(var params_file)"/>
      <param from="$(var overrides_file)"/>
      <param name="lockstep" value="$(var lockstep)"/>
    </node>

    <node pkg="clutch_actuator" exec="supervisor" name="supervisor"
          namespace="$(var namespace)" output="screen">
      <param from="$(var params_file)"/>
      <param from="$(var overrides_file)"/>
      <param name="lockstep" value="$(var lockstep)"/>
    </node>

    <node pkg="clutch_actuator" exec="recorder" name="recorder"
          namespace="$(var namespace)" output="screen"
          args="--namespace $(var namespace)"
          if="$(and $(var record) $(equals $(var bag) ''))">
      <param from="$(var params_file)"/>
      <param from="$(var overrides_file)"/>
      <param name="use_sim_time" value="$(var lockstep)"/>
    </node>

    <node pkg="clutch_actuator" exec="recorder" name="recorder"
          namespace="$(var namespace)" output="screen"
          args="--namespace $(var namespace) --out $(var bag)"
          if="$(and $(var record) $(not-equals $(var bag) ''))">
      <param from="$(var params_file)"/>
      <param from="$(var overrides_file)"/>
      <param name="use_sim_time" value="$(var lockstep)"/>
    </node>
  </group>
</launch>
