# Real-time scheduling for the control-rate nodes and the supervisor, as an overlay
# on the shipped params file (a later --params-file overrides an earlier one):
#   ros2 run clutch_actuator bringup --ros-args \
#     --params-file config/clutch_actuator.yaml --params-file config/realtime.yaml
# SCHED_FIFO 50 for every thread of each process (the middleware's receive threads
# included), so a busy machine at normal priority cannot starve the 1 kHz loop or the
# supervisor's 100 ms sensor watchdog. Needs CAP_SYS_NICE or `ulimit -r` >= 50; where
# the machine refuses, each node logs one warning and runs at normal priority.
# See the README, "Real-time scheduling where the machine allows it".
/**/plant_sim:
  ros__parameters:
    realtime:
      priority: 50
/**/controller:
  ros__parameters:
    realtime:
      priority: 50
/**/supervisor:
  ros__parameters:
    realtime:
      priority: 50
/**/can_bridge:
  ros__parameters:
    realtime:
      priority: 50
