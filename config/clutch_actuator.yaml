# Parameters of the clutch_actuator node graph, in ROS 2 params-file format:
# load with `--ros-args --params-file config/clutch_actuator.yaml`.
/**:
  ros__parameters:
    use_sim_time: false
