# Ground truth of the simulated actuator and clutch, published by `plant_sim` on `actuator_state`.
#
# Units are SI; motor angles in rad on the motor side, plate angles on the plate.

uint8 OPEN=0
uint8 SLIPPING=1
uint8 LOCKED=2

std_msgs/Header header

# DC motor: armature current [A], angle [rad], speed [rad/s].
float64 motor_current
float64 motor_position
float64 motor_velocity

# Actuation plate angle theta_a [rad] (0 at the kissing point) and speed [rad/s].
float64 plate_angle
float64 plate_velocity

# Axial stroke x_p [m], eq. (13), and normal force F_n [N], eq. (14).
float64 stroke
float64 normal_force

# Link torque T_a [N*m], eq. (9), and torque transmitted by the clutch [N*m].
float64 link_torque
float64 clutch_torque

# Input minus output shaft speed [rad/s].
float64 slip_speed

# One of OPEN, SLIPPING, LOCKED.
uint8 phase

# True while the slip direction makes the wedge assist the actuator.
bool self_energizing

# Instantaneous slip power [W] and the energy dissipated in the clutch so far [J].
float64 slip_power
float64 dissipated_energy

# Counts up by one per published sample, so losses can be counted.
uint64 sequence

# Clutch heat and wear (model.thermal, model.wear; both off by default, then constant):
# temperature of the lumped disk and pressure plate [degC] (thermal.initial_temperature
# while thermal is off), the friction coefficient mu in use [-] (clutch.friction_coefficient
# while thermal is off), and how far facing wear has moved the kiss point into the
# stroke [m] (0 while wear is off; the normal-force table starts at stroke = this shift).
# Ground truth only: nothing of it reaches joint_states or drivetrain_state.
float64 clutch_temperature
float64 friction_coefficient
float64 kiss_point_shift
