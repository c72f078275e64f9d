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
    ros2 launch clutch_actuator clutch_actuator.launch.xml backend:=can can_interface:=socketcand emulator:=true
    ros2 launch clutch_actuator clutch_actuator.launch.xml backend:=can can_interface:=socketcand can_host:=192.168.1.20
    ros2 launch clutch_actuator clutch_actuator.launch.xml -s     (the arguments)

  Every node reads params_file, then overrides_file; what an argument sets
  (lockstep, the CAN bus, the DBC) goes to each node in a params file of its
  own after both, so it wins over their node blocks. With socketcand and
  emulator:=true the file also starts a can_hub between the emulator and the
  bridge (hub:=auto); nodes started beside what they need read
  config/launched_together.yaml between the two files (they wait for the hub
  and for the emulator's first frame instead of failing at once).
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
       description="backend can: python-can interface: socketcan (a can0 of this machine), socketcand (a socketcand daemon at can_host:can_port, or the can_hub this file starts with emulator:=true); 'virtual' exists only inside one process: use bringup --backend can"/>
  <arg name="can_channel" default="can0"
       description="backend can: CAN channel, e.g. can0 (also socketcand's), or vcan0 with emulator:=true"/>
  <arg name="can_host" default="127.0.0.1"
       description="can_interface:=socketcand: host of the socketcand server (the rig's daemon; 127.0.0.1 for a can_hub on this machine)"/>
  <arg name="can_port" default="29536"
       description="can_interface:=socketcand: TCP port of the socketcand server (and of the can_hub this file starts)"/>
  <arg name="hub" default="auto"
       description="can_interface:=socketcand: start a can_hub on can_host:can_port serving can_channel (auto: with emulator:=true, where nothing else would connect the emulator and the bridge; false: a hub or daemon is already there)">
    <choice value="auto"/>
    <choice value="true"/>
    <choice value="false"/>
  </arg>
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
  <let name="socketcand"
       value="$(and $(equals $(var backend) can) $(equals $(var can_interface) socketcand))"/>
  <let name="start_hub"
       value="$(and $(var socketcand) $(or $(equals $(var hub) true) $(and $(equals $(var hub) auto) $(var emulator))))"/>
  <let name="misplaced_hub" value="$(and $(equals $(var hub) true) $(not $(var socketcand)))"/>
  <!-- What is started beside the bridge (the emulator, the hub) comes up in its own time. -->
  <let name="together_file" value="$(var params_file)"/>
  <let name="together_file"
       value="$(find-pkg-share clutch_actuator)/config/launched_together.yaml"
       if="$(or $(var start_hub) $(and $(equals $(var backend) can) $(var emulator)))"/>

  <group if="$(var in_process_bus)">
    <log message="can_interface:=virtual is a bus inside one process; use 'ros2 run clutch_actuator bringup --backend can', or across processes can_interface:=socketcand emulator:=true (this file starts a can_hub between them), or a vcan device: can_interface:=socketcan can_channel:=vcan0 emulator:=true"/>
    <shutdown reason="can_interface:=virtual cannot connect separate processes"/>
  </group>

  <group if="$(var misplaced_hub)">
    <log message="hub:=true starts a can_hub, socketcand's local stand-in: it needs backend:=can can_interface:=socketcand"/>
    <shutdown reason="hub:=true without backend:=can can_interface:=socketcand"/>
  </group>

  <group unless="$(or $(var in_process_bus) $(var misplaced_hub))">
    <node pkg="clutch_actuator" exec="can_hub" name="can_hub"
          namespace="$(var namespace)" output="screen"
          args="--host $(var can_host) --port $(var can_port) --channels $(var can_channel)"
          if="$(var start_hub)"/>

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
      <param from="$(var together_file)"/>
      <param from="$(var overrides_file)"/>
      <param name="lockstep" value="$(var lockstep)"/>
      <param name="can.interface" value="$(var can_interface)" type="str"/>
      <param name="can.channel" value="$(var can_channel)" type="str"/>
      <param name="can.host" value="$(var can_host)" type="str"/>
      <param name="can.port" value="$(var can_port)"/>
      <param name="dbc_file" value="$(var dbc_file)" type="str"/>
    </node>

    <node pkg="clutch_actuator" exec="amplifier_emulator" name="amplifier_emulator"
          namespace="$(var namespace)" output="screen"
          if="$(and $(equals $(var backend) can) $(var emulator))">
      <param from="$(var params_file)"/>
      <param from="$(var together_file)"/>
      <param from="$(var overrides_file)"/>
      <param name="lockstep" value="$(var lockstep)"/>
      <param name="can.interface" value="$(var can_interface)" type="str"/>
      <param name="can.channel" value="$(var can_channel)" type="str"/>
      <param name="can.host" value="$(var can_host)" type="str"/>
      <param name="can.port" value="$(var can_port)"/>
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
