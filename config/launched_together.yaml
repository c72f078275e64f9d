# Read by launch/clutch_actuator.launch.xml (between params_file and overrides_file)
# for the CAN nodes it starts beside what they need: a can_hub (hub:=auto with
# can_interface:=socketcand and emulator:=true) or amplifier_emulator. Started at the
# same moment, each comes up in its own time: the nodes wait for the hub to listen, and
# the bridge waits for the emulator's first encoder frame, instead of failing at once.
/**/can_bridge:
  ros__parameters:
    # the emulator's first frame (it starts with the bridge); 1 s on a rig
    first_sample_timeout: 10.0
    can:
      # the can_hub started beside (socketcand only); 0 on a rig
      connect_wait: 10.0
/**/amplifier_emulator:
  ros__parameters:
    can:
      connect_wait: 10.0
