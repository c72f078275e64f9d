# A command to the engagement supervisor (TCU), published on `engagement_command`.
#
# Units are SI. Fields <= 0 select the supervisor's configured defaults.

uint8 DISENGAGE=0
uint8 LAUNCH=1
uint8 HOLD=2
uint8 RESET=3
# Added for the TCU mode (issue 14). PREFILL: fill to just short of the learnt kiss
# point (tcu.fill_margin before it) and wait there, state FILLED (a gearshift's fill; a
# LAUNCH from there starts at the contact). FORGET: clear what the TCU learnt (the kiss
# point and the friction coefficient mu) back to the calibration, in memory and in the
# state file (adaptation_state_file); the state stays as it is.
uint8 PREFILL=4
uint8 FORGET=5

std_msgs/Header header

# One of the constants above; any other value is rejected with the reason.
uint8 command

# Clutch torque to reach in the engagement [N*m]; <= 0 means the configured default.
float64 target_torque

# Duration of the engagement stroke [s]; <= 0 means the configured default.
float64 engage_time
