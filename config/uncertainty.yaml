# Stated uncertainty of the plant for a Monte Carlo of the launch (Assumption 3):
#   ros2 run clutch_actuator sweep --samples 256 --design lhs --seed 1 \
#       --ranges-file config/uncertainty.yaml --scenario launch --out out/sweep/mc
# Each entry: NAME: [LO, HI], names as in the params file. `plant_sim:` perturbs the
# simulated plant alone (the controller and the supervisor keep the nominal model, as a
# TCU calibrated on a nominal clutch would); `NAME*` is a factor on the nominal value.
# The controller's margins (controller.margin_*, 20 %) bound P1..P4 of (31): factors
# within +-20 % keep Assumption 3 true, and the kiss point and mu vary over what the
# paper states.

# dry friction coefficient: the paper's nominal range 0.27-0.45 (Sec. IV-B)
plant_sim:model.clutch.friction_coefficient: [0.27, 0.45]
# inertias: motor and gear head (P1), actuation plate, engine side, vehicle disk: +-20 %
plant_sim:model.motor.inertia*: [0.8, 1.2]
plant_sim:model.plate.inertia*: [0.8, 1.2]
plant_sim:model.drivetrain.engine_inertia*: [0.8, 1.2]
plant_sim:model.drivetrain.disk_inertia*: [0.8, 1.2]
# friction levels: motor Coulomb (P3) +-20 %; worm shaft / plate Coulomb and viscous,
# whose hysteresis the paper measured (Fig. 13(b)): +-20 %
plant_sim:model.motor.friction.coulomb_pos*: [0.8, 1.2]
plant_sim:model.plate.friction.coulomb_pos*: [0.8, 1.2]
plant_sim:model.plate.friction.viscous*: [0.8, 1.2]
# kiss-point offset: the supervisor's calibrated kiss point against the plant's true one
# (0 rad), +-0.3 rad = +-43 encoder counts, a seventh of the ~2.1 rad (300 counts) from
# the kiss point to 80 N*m
supervisor:supervisor.kiss_position_nominal: [-0.3, 0.3]
# spring stiffness: the cushion-spring characteristic F_n(x_p) (Assumption 2), +-10 %
plant_sim:model.clutch.normal_force_points*: [0.9, 1.1]
