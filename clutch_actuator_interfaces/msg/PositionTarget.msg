# Desired motor trajectory sample, published by the supervisor on `position_target`
# once per TCU cycle, stamped with the time it holds for; the controller fills in
# the samples between two targets with the quintic through both (continuous
# position, velocity and acceleration).
#
# Motor-side angles [rad], velocities [rad/s] and accelerations [rad/s^2].

std_msgs/Header header
float64 position
float64 velocity
float64 acceleration

# Counts up by one per published sample, so losses can be counted.
uint64 sequence

# Added after the first version: true puts the controller in its safe state
# (0 V, integral reset), as the supervisor does once a faulted clutch is open.
bool motor_off
