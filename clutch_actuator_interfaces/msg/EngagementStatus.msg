# State of the engagement supervisor (TCU), published on `engagement_status`.
#
# Published on every state change and at a steady rate. Units are SI; motor
# angles are in rad on the motor side.

uint8 DISENGAGED=0
uint8 APPROACH=1
uint8 SLIPPING=2
uint8 ENGAGED=3
uint8 RELEASING=4
uint8 HOLDING=5
uint8 FAULT=6
# Added for the TCU mode: held just short of the learnt kiss point after a PREFILL.
uint8 FILLED=7

std_msgs/Header header

# One of the constants above, and its name.
uint8 state
string state_name

# Input minus output shaft speed [rad/s].
float64 slip_speed

# Clutch torque estimated from the measured signals [N*m].
float64 clutch_torque_estimate

# Motor position the supervisor currently commands [rad].
float64 target_position

# Commanded minus measured motor position [rad].
float64 position_error

# Whether the kissing point has been detected from measured signals, and where [rad].
bool kiss_point_detected
float64 kiss_point_position

# Zero when no fault is latched; otherwise the supervisor's fault code.
uint32 fault_code

# Human-readable reason for the last transition, rejection or fault.
string detail

# Added after the first version: how many commands the supervisor has handled,
# and whether the last one was accepted (false: `detail` says why not).
uint64 command_count
bool command_accepted

# Added for the TCU mode (issue 14; the supervisor's tcu.* parameters).
# The clutch-torque profile's value in the torque phase [N*m]; NaN outside it (and
# always in position mode). In torque mode clutch_torque_estimate is the estimate the
# TCU controls with: from the engine torque and the input-shaft speed
# (T_e - J_e dw_e/dt, tcu.torque_source engine), or the rig's torque sensors (sensor).
float64 clutch_torque_target

# What the TCU has learnt (or the calibration until it has): the motor angle of the
# kiss point [rad], the friction coefficient mu [-], and how many engagements the two
# were learnt over [-]. Kept in the supervisor's adaptation_state_file.
float64 learnt_kiss_position
float64 learnt_friction_coefficient
uint32 learnt_engagements

# The supervisor's tcu.mode: 'position' (the paper's positioning engagement) or
# 'torque' (fast fill, contact transition, torque phase, adaptation).
string engagement_mode
