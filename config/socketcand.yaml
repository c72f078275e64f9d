# The CAN device in a process of its own: can_bridge and amplifier_emulator on can0 of a
# socketcand server, as an overlay on the shipped params file (a later --params-file
# overrides an earlier one). The local hub for emulation and tests:
#   ros2 run clutch_actuator can_hub
#   ros2 run clutch_actuator amplifier_emulator --ros-args -r __ns:=/clutch \
#     --params-file config/clutch_actuator.yaml --params-file config/socketcand.yaml
#   ros2 run clutch_actuator bringup --backend can --ros-args \
#     --params-file config/clutch_actuator.yaml --params-file config/socketcand.yaml
# For a rig's socketcand daemon set can.host to its host (and can.port if it is not
# 29536). See the README, "CAN across processes: socketcand and can_hub".
/**/can_bridge:
  ros__parameters:
    can:
      interface: socketcand
      channel: can0
      host: 127.0.0.1
      port: 29536
    # a lost connection (hub or daemon restarted) is reopened with back-off whatever this
    # says; 'reopen' also reopens after bus-off (a daemon's error frames). The FAULT stays
    # latched until deactivate / activate either way
    restart_policy: reopen
/**/amplifier_emulator:
  ros__parameters:
    can:
      interface: socketcand
      channel: can0
      host: 127.0.0.1
      port: 29536
