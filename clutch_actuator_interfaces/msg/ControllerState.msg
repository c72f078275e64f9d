# One sample of the sliding-mode position controller, published on `controller_state`.

std_msgs/Header header

# Desired and measured motor position [rad] and their difference e_m [rad].
float64 reference
float64 position
float64 error

# Sliding surface z, eq. (30) [rad/s].
float64 sliding_surface

# Commanded motor voltage after saturation [V], and whether it was clipped.
float64 voltage
bool saturated

# Measured sample period used in this update [s].
float64 period

# Counts up by one per published sample, so losses can be counted.
uint64 sequence
