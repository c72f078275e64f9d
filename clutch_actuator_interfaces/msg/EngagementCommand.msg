# A command to the engagement supervisor (TCU), published on `engagement_command`.
#
# Units are SI. Fields <= 0 select the supervisor's configured defaults.

uint8 DISENGAGE=0
uint8 LAUNCH=1
uint8 HOLD=2
uint8 RESET=3

std_msgs/Header header

# One of the constants above.
uint8 command

# Clutch torque to reach in the engagement [N*m]; <= 0 means the configured default.
float64 target_torque

# Duration of the engagement stroke [s]; <= 0 means the configured default.
float64 engage_time
