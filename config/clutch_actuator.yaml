# Parameters of the clutch_actuator node graph, in ROS 2 params-file format:
#   ros2 run clutch_actuator bringup --ros-args --params-file config/clutch_actuator.yaml
#
# `/**` is read by every node: the `model` block is the plant (motor, link,
# plate, clutch, rig, sensors); the controller derives its bounds from it and
# the supervisor its torque characteristic. The paper's parameter table lost
# its values; each comment gives the unit, the allowed range, the source
# (paper or estimated) and the reasoning behind an estimated value.
# The node blocks hold each node's own settings. Generated from the defaults
# by scripts/write_default_config.py (the tests keep them equal).
/**:
  ros__parameters:
    use_sim_time: false
    # every node: lockstep simulated time (plant_sim publishes /clock and waits for the
    # controller; -p lockstep:=true on the command line switches it on) [-, read-only]
    lockstep: false
    # every node: refuse to start when a params-file block this node reads has a key no node of clutch_actuator declares, or when a -p override is overridden by a params-file block (false: log a warning and go on; for files shared with other packages) [-, read-only]
    strict_parameters: true
    model:
      # motor
      motor:
        # amplifier supply; the applied voltage saturates at +/- this value [V, 1.0 to 60.0], paper; standard 12 V vehicle electricity (Sec. II-E)
        supply_voltage: 12.0
        # armature resistance R_m [ohm, 0.001 to 100.0], estimated; stall torque k_t*12 V/R_m = 2.5 N*m, just above the 0-2 N*m the paper requires
        resistance: 1.2
        # armature inductance L_m [H, 1e-06 to 0.1], estimated; electrical time constant L_m/R_m = 0.5 ms, well below the 1 ms sample
        inductance: 0.0006
        # torque constant k_t (gear head included) [N*m/A, 0.001 to 20.0], estimated; a 25 mN*m/A motor behind a 10:1 gear head
        torque_constant: 0.25
        # back-EMF constant k_m (equals k_t in SI units for an ideal motor) [V*s/rad, 0.001 to 20.0], estimated; equal to k_t; no-load speed 12 V/k_m = 48 rad/s
        back_emf_constant: 0.25
        # rotor and gear-head inertia J_m at the gear-head output [kg*m^2, 1e-07 to 1.0], estimated; rotor 2.5e-6 kg*m^2 times the gear ratio squared
        inertia: 0.00025
        # amplifier current limit; 0 disables it [A, 0.0 to 500.0], estimated; off by default: the paper names none
        current_limit: 0.0
        # motor friction T_fm, eq. (5)
        friction:
          # Coulomb friction level for positive speed (T_c+) [N*m, 0.0 to 50.0], estimated
          coulomb_pos: 0.03
          # Coulomb friction level for negative speed (T_c-, negative; a different magnitude models the hysteresis of Fig. 13(b)) [N*m, -50.0 to 0.0], estimated
          coulomb_neg: -0.025
          # breakaway (static) friction torque T_fs [N*m, 0.0 to 60.0], estimated
          breakaway: 0.045
          # viscous friction coefficient b [N*m*s/rad, 0.0 to 50.0], estimated
          viscous: 0.001
          # zero-velocity band epsilon of the Karnopp model [rad/s, 1e-06 to 1.0], estimated
          zero_band: 0.02
      # kinematics
      kinematics:
        # ball-screw lead l_bs [m, 0.0001 to 0.05], estimated; a common 5 mm lead ball screw
        ball_screw_lead: 0.005
        # lever arm ratio l1/l2 of eq. (37) [-, 0.1 to 10.0], paper; the paper sets l1 = l2 to eliminate the lever effect (App. A)
        lever_ratio: 1.0
        # slot-joint (worm shaft) angle alpha_ws [deg, 1.0 to 80.0], estimated; with the lead and radius, N_g = 2 pi r_ws/(l_bs tan alpha_ws) = 37.0: slipping forward to 80 N*m needs 0.7 N*m of motor torque and holding the clamp after synchronization about 1.6 N*m (of the 0-2 N*m budget), while the de-energized reverse case would need 5 N*m, twice the 2.5 N*m stall torque
        slot_joint_angle_deg: 30.0
        # worm shaft radius r_ws [m, 0.001 to 0.2], estimated; a 17 mm radius neck
        worm_shaft_radius: 0.017
        # torsional stiffness k_bs of the ball screw, referred to the plate [N*m/rad, 100.0 to 100000000.0], estimated; with k_l, a link mode near 240 Hz against the plate inertia
        ball_screw_stiffness: 60000.0
        # torsional stiffness k_l of the lever, referred to the plate [N*m/rad, 100.0 to 100000000.0], estimated; the lever is the softer element
        lever_stiffness: 30000.0
      # plate
      plate:
        # actuation plate inertia J_a, pinions lumped in [kg*m^2, 1e-05 to 1.0], estimated; a 1.5 kg steel ring of 70-90 mm radius
        inertia: 0.01
        # pinion position radius r_p [m, 0.01 to 0.3], estimated; equal to the clutch mean radius R_c (Remark 2) of a 200 mm clutch
        pinion_radius: 0.085
        # inclined surface angle alpha of the racks [deg, 1.0 to 45.0], paper; chosen in Sec. IV-B from the passivity analysis
        inclined_angle_deg: 14.0
        # return-spring (A9) torque at the lower stop, pulling the plate back [N*m, 0.0 to 50.0], estimated; enough to return the plate against the worm-shaft Coulomb level when the motor is free
        return_spring_preload: 0.5
        # return-spring torque rate [N*m/rad, 0.0 to 10000.0], estimated; soft: 0.5 N*m more over the whole travel
        return_spring_rate: 5.0
        # plate angle of the released end stop (theta_a = 0 at the kiss point) [rad, -1.0 to 0.0], estimated; beyond the home position 3 rad (motor) before the kiss point; 8.5 mm of axial clearance
        lower_stop: -0.1
        # plate angle of the engaged end stop [rad, 0.001 to 1.0], estimated; beyond the 4.5 mm stroke of the last normal-force table point
        upper_stop: 0.12
        # worm-shaft friction T_fa, eq. (7)
        friction:
          # Coulomb friction level for positive speed (T_c+) [N*m, 0.0 to 50.0], estimated
          coulomb_pos: 0.8
          # Coulomb friction level for negative speed (T_c-, negative; a different magnitude models the hysteresis of Fig. 13(b)) [N*m, -50.0 to 0.0], estimated
          coulomb_neg: -0.6
          # breakaway (static) friction torque T_fs [N*m, 0.0 to 60.0], estimated
          breakaway: 1.1
          # viscous friction coefficient b [N*m*s/rad, 0.0 to 50.0], estimated
          viscous: 0.4
          # zero-velocity band epsilon of the Karnopp model [rad/s, 1e-06 to 1.0], estimated
          zero_band: 0.005
      # clutch
      clutch:
        # dry friction coefficient mu of the simulated clutch [-, 0.05 to 1.0], paper; inside the 0.27-0.45 range of Sec. IV-B
        friction_coefficient: 0.38
        # lower bound of mu (Assumption 1) [-, 0.01 to 1.0], paper; Sec. IV-B
        friction_coefficient_min: 0.27
        # upper bound of mu (Assumption 1), used in condition (22) [-, 0.01 to 1.0], paper; Sec. IV-B, Remark 2
        friction_coefficient_max: 0.45
        # clutch mean friction radius R_c [m, 0.01 to 0.3], paper; R_c = r_p (Remark 2); 85 mm is the mean radius of a 200 mm clutch (Sec. II-A)
        radius: 0.085
        # static over kinetic friction: a locked clutch unlocks above this times mu R_c F_n [-, 1.0 to 2.0], estimated; equal: the paper uses one mu
        static_capacity_factor: 1.0
        # axial stroke x_p of the normal-force table (first point 0 = kiss point) [m, 0.0 to 0.05], estimated; cushion spring over 2 mm, then the stiffer disk and cover; 80 N*m needs 2.4 mm, about 2.1 rad of motor travel (300 encoder counts) past the kiss point
        stroke_points: [0.0, 0.001, 0.002, 0.003, 0.0045]
        # normal force F_n at the stroke points (piecewise linear, Assumption 2) [N, 0.0 to 100000.0], estimated; about 2.5 kN for the default 80 N*m target at mu = 0.38
        normal_force_points: [0.0, 600.0, 1800.0, 3600.0, 8000.0]
      # drivetrain
      drivetrain:
        # inverter speed set point of the ac motor (negative: reverse rotation, Sec. V-E) [rad/s, -700.0 to 700.0], estimated; a low rig speed (172 rpm): the default launch then transmits at most about 1.4 kW, near the 1460 W of the paper (Table II)
        engine_speed: 18.0
        # ac motor rotor, flywheel and clutch cover [kg*m^2, 0.001 to 100.0], estimated; a 5 kW ac motor with a flywheel
        engine_inertia: 0.3
        # inverter torque limit [N*m, 1.0 to 2000.0], estimated; above the clutch capacity so the speed loop holds during a launch
        engine_torque_limit: 150.0
        # proportional gain of the inverter speed loop [N*m*s/rad, 0.0 to 10000.0], estimated; bandwidth about 65 rad/s on the engine inertia
        engine_speed_kp: 20.0
        # integral gain of the inverter speed loop [N*m/rad, 0.0 to 100000.0], estimated; integral corner at 10 rad/s
        engine_speed_ki: 200.0
        # ac motor bearing and windage friction [N*m*s/rad, 0.0 to 100.0], estimated; small
        engine_viscous: 0.01
        # inertia between the input torque sensor and the clutch face [kg*m^2, 0.0 to 10.0], estimated; the clutch cover and actuator housing
        cover_inertia: 0.05
        # clutch disk hub and transmission input shaft [kg*m^2, 0.0001 to 10.0], estimated; a disk and shaft
        output_inertia: 0.02
        # gearbox ratio, input over output speed [-, 0.1 to 20.0], estimated; one rig gear
        gear_ratio: 2.0
        # equivalent inertia disk for the vehicle, on the gearbox output [kg*m^2, 0.001 to 1000000000.0], estimated; 1.0 kg*m^2 at the clutch: a mid-size car in a low gear reflected to the transmission input
        disk_inertia: 4.0
        # constant road load on the inertia disk (rolling, grade) [N*m, 0.0 to 10000.0], estimated; 28 N*m at the clutch: the torque transmitted after synchronization helps hold the clamp; more than the de-energized clutch can overcome quickly
        drag_coulomb: 56.0
        # speed-proportional drag on the inertia disk (road load) [N*m*s/rad, 0.0 to 10000.0], estimated; 1 N*m*s/rad at the clutch, 18 N*m at the engine speed: with the constant load, enough that the de-energized reverse engagement cannot synchronize (Fig. 17)
        drag_viscous: 4.0
      # sensors
      sensors:
        # sampling period of the sensors and the controller [s, 1e-05 to 0.1], paper; 1 kHz dSPACE MicroAutoBox (Sec. V-A)
        sample_period: 0.001
        # Hall sensor resolution on the motor [count/rad, 1.0 to 1000000.0], paper; 145 pulse/rad (Sec. V-A)
        encoder_resolution: 145.0
        # motor angle at which the encoder reads zero counts [rad, -100.0 to 100.0], estimated; zero at the kiss point of the unloaded link
        encoder_offset: 0.0
        # standard deviation of the torque-sensor noise [N*m, 0.0 to 100.0], estimated; off by default: deterministic tests
        torque_noise: 0.0
        # standard deviation of the shaft-speed sensor noise [rad/s, 0.0 to 100.0], estimated; off by default
        speed_noise: 0.0
        # seed of the noise generator [-, 0 to 2147483647], estimated; fixed: runs are repeatable
        seed: 0
      # simulation
      simulation:
        # longest internal integration step; a sample is split into ceil(dt / max_substep) equal sub-steps [s, 1e-07 to 0.01], estimated; a tenth of the sample: 1% agreement with Radau, stable for the 225 Hz link mode and inside the Karnopp bands
        max_substep: 0.0001
        # motor angle at reset (the kiss point of the unloaded link is 0) [rad, -100.0 to 100.0], paper; the engagement test starts 3 rad before the kissing point (Sec. V-D)
        initial_motor_position: -3.0
      # thermal
      thermal:
        # model the clutch temperature and the fade of mu with temperature and slip speed [-], estimated; off by default: the paper's scenarios use one constant mu
        enabled: false
        # heat capacity C of the friction disk, pressure plate and cover [J/K, 10.0 to 100000.0], estimated; about 3 kg of cast iron pressure plate and cover at 460 J/(kg*K) (1380 J/K) and a 0.4 kg disk whose facing adds little
        heat_capacity: 1400.0
        # thermal conductance G from the clutch to ambient [W/K, 0.01 to 10000.0], estimated; convection of about 50 W/(m^2*K) over 0.2 m^2 of ventilated plate and cover: a cooling time constant C/G of 140 s, the minutes a dry clutch takes to cool
        conductance: 10.0
        # temperature T_amb the clutch cools to (bell housing air) [degC, -40.0 to 150.0], estimated; a test cell; in a car the bell housing is 60-90 degC
        ambient_temperature: 25.0
        # clutch temperature at reset (unless a saved state is restored) [degC, -40.0 to 400.0], estimated; at ambient
        initial_temperature: 25.0
        # temperature T_ref at which mu equals clutch.friction_coefficient [degC, -40.0 to 400.0], estimated; the cold clutch of the paper's tests
        reference_temperature: 25.0
        # relative change a_T of mu per kelvin above T_ref (negative: fade) [1/K, -0.005 to 0.005], estimated; organic facings lose 10-20 % of mu from cold to 300 degC: 0.38 falls to 0.317 at 300 degC, inside 0.27-0.45
        temperature_coefficient: -0.0006
        # relative change a_w of mu per rad/s of slip speed [s/rad, -0.002 to 0.002], estimated; a facing whose mu rises slightly with slip speed (the positive slope that keeps judder away): +14 % at 700 rad/s, 0.38 to 0.433, inside 0.27-0.45
        slip_speed_coefficient: 0.0002
        # top of the service range over which the fade law is calibrated to keep mu inside [friction_coefficient_min, friction_coefficient_max] [degC, 0.0 to 600.0], estimated; organic facings are rated for about 300 degC continuous; above it mu is clamped and the facing would be damaged
        service_temperature_max: 300.0
      # wear
      wear:
        # move the kiss point with the accumulated slip energy [-], estimated; off by default: the paper's kiss point is fixed
        enabled: false
        # kiss-point shift per joule of slip energy [m/J, 0.0 to 1e-06], estimated; accelerated about 10^4 times so a 50-launch series of about 0.4 kJ each moves the kiss point visibly (0.2 mm, about 25 encoder counts); a real dry clutch wears its 1.5-2 mm facing reserve over 1-2 GJ of slip energy, about 1e-12 m/J
        rate: 1.0e-08
        # kiss-point shift at reset (unless a saved state is restored) [m, 0.0 to 0.002], estimated; a new clutch; 2 mm is about the facing wear reserve
        initial_shift: 0.0
      # accept a design that violates the releasable-locking condition (22), to study self-locking [-], estimated
      allow_self_locking: false

/**/plant_sim:
  ros__parameters:
    # configure and activate at start (false: wait for lifecycle transitions) [-, read-only]
    autostart: true
    # a motor_voltage older than this counts as 0 V (the controller went silent; an amplifier command watchdog) [s, 0.0001 to 10.0]
    command_timeout: 0.02
    # real time: no sample for this long while active: 0 V, disabled, FAULT until deactivate / activate [s, 0.001 to 10.0]
    receive_timeout: 0.02
    # real time: no first sample this long after activation: FAULT (0: wait for the device as long as it takes, with a warning every 10 s) [s, 0.0 to 3600.0]
    first_sample_timeout: 0.0
    # lockstep: wall time after which an unanswered sample is published again (covers a lost message) [s, 0.001 to 10.0, read-only]
    lockstep_resend_period: 0.05
    # lockstep: stay at the first sample until joint_states has this many subscribers (so a recorder misses nothing) [-, 0 to 100, read-only]
    lockstep_min_subscribers: 0
    # frame_id of the published headers [-, read-only]
    frame_id: ''
    # catch an exception escaping any callback of this node: log its traceback at ERROR, count it on /diagnostics and enter the node's safe state (false: the exception stops the process, for debugging) [-, read-only]
    handle_exceptions: true
    realtime:
      # SCHED_FIFO priority given at start to every thread of the process (threads created later inherit it); 0: leave the scheduling as it is (e.g. set by chrt) [-, 0 to 99, read-only]
      priority: 0
      # lock all present and future memory of the process in RAM at start (mlockall MCL_CURRENT | MCL_FUTURE), so no page fault stalls the control path [-, read-only]
      lock_memory: false
      # CPUs every thread of the process may run on, in the form of taskset -c and isolcpus, e.g. '2', '2-3' or '0,2'; a string: quote a single CPU on the command line; '': leave the affinity as it is [-, read-only]
      cpu_affinity: ''

/**/controller:
  ros__parameters:
    controller:
      # K_P of the sliding surface (30) [1/s, 0.0 to 10000.0]
      k_p: 50.0
      # K_I of the sliding surface (30) [1/s^2, 0.0 to 1000000.0]
      k_i: 600.0
      # K_v of the control law (32) [V*s/rad, 0.0 to 100.0]
      k_v: 0.3
      # boundary layer Phi of sat, (35) [rad/s, 1e-06 to 10000.0]
      boundary_layer: 20.0
      # uncertainty margin of P1_bar (Assumption 3) [-, 0.0 to 10.0]
      margin_inertia: 0.2
      # uncertainty margin of P2_bar [-, 0.0 to 10.0]
      margin_viscous: 0.2
      # uncertainty margin of P3_bar [-, 0.0 to 10.0]
      margin_friction: 0.2
      # uncertainty margin of P4_bar [-, 0.0 to 10.0]
      margin_load: 0.2
      # low-pass time constant on the differenced encoder velocity (0: off) [s, 0.0 to 1.0]
      velocity_filter: 0.006
      # joint_states older than this give 0 V [s, 0.0001 to 10.0]
      stale_timeout: 0.01
    # control rate [Hz, 1.0 to 10000.0, read-only]
    rate: 1000.0
    # name of the motor joint in joint_states [-, read-only]
    joint: 'motor'
    # catch an exception escaping any callback of this node: log its traceback at ERROR, count it on /diagnostics and enter the node's safe state (false: the exception stops the process, for debugging) [-, read-only]
    handle_exceptions: true
    realtime:
      # SCHED_FIFO priority given at start to every thread of the process (threads created later inherit it); 0: leave the scheduling as it is (e.g. set by chrt) [-, 0 to 99, read-only]
      priority: 0
      # lock all present and future memory of the process in RAM at start (mlockall MCL_CURRENT | MCL_FUTURE), so no page fault stalls the control path [-, read-only]
      lock_memory: false
      # CPUs every thread of the process may run on, in the form of taskset -c and isolcpus, e.g. '2', '2-3' or '0,2'; a string: quote a single CPU on the command line; '': leave the affinity as it is [-, read-only]
      cpu_affinity: ''

/**/supervisor:
  ros__parameters:
    supervisor:
      # home position this far before the nominal kiss point [rad, 0.0 to 50.0, read-only]
      home_offset: 3.0
      # motor angle of the kiss point from calibration [rad, -100.0 to 100.0, read-only]
      kiss_position_nominal: 0.0
      # duration of the approach from home to the kiss point [s, 0.05 to 60.0, read-only]
      approach_time: 5.0
      # clutch torque of a LAUNCH whose target_torque is <= 0 [N*m, 0.1 to 2000.0, read-only]
      default_target_torque: 80.0
      # largest target torque accepted (the capacity) [N*m, 0.1 to 2000.0, read-only]
      max_target_torque: 120.0
      # engagement stroke duration of a LAUNCH whose engage_time is <= 0 [s, 0.05 to 60.0, read-only]
      default_engage_time: 1.0
      # shortest engage_time accepted [s, 0.01 to 60.0, read-only]
      min_engage_time: 0.1
      # longest engage_time accepted [s, 0.05 to 600.0, read-only]
      max_engage_time: 10.0
      # duration of the release back to home [s, 0.05 to 60.0, read-only]
      release_time: 1.0
      # duration of the smooth stop of HOLD [s, 0.01 to 10.0, read-only]
      hold_time: 0.2
      # slip speed below which the clutch counts as synchronized [rad/s, 0.001 to 100.0, read-only]
      slip_threshold: 0.5
      # time the slip must stay below the threshold before ENGAGED [s, 0.0 to 10.0, read-only]
      sync_dwell: 0.3
      # torque-sensor reading that marks the kiss point [N*m, 0.01 to 100.0, read-only]
      kiss_torque_threshold: 2.0
      # consecutive samples above the threshold to confirm contact [-, 1 to 1000, read-only]
      kiss_confirm_samples: 5
      # stroke past the nominal kiss point without contact before FAULT [rad, 0.0 to 50.0, read-only]
      kiss_search_overtravel: 1.0
      # joint_states older than this latch FAULT [s, 0.001 to 10.0, read-only]
      sensor_timeout: 0.1
      # position error that, held for tracking_fault_time, latches FAULT [rad, 0.001 to 100.0, read-only]
      tracking_fault_error: 1.5
      # how long the position error may exceed its limit [s, 0.0 to 60.0, read-only]
      tracking_fault_time: 0.5
      # with home reached and torque below this the clutch counts as open [N*m, 0.0 to 100.0, read-only]
      open_torque: 1.0
    tcu:
      # engagement: 'position' (the paper's: approach to the nominal kiss point, then a stroke) or 'torque' (the TCU's: fast fill to just short of the learnt kiss point, contact at a bounded speed, a clutch-torque profile, adaptation) [-, read-only]
      mode: 'position'
      # torque mode: learn the kiss point and the friction coefficient at every engagement (false: use the learnt state as it is) [-, read-only]
      adaptation: true
      # torque mode: the clutch torque estimate, 'engine' (engine torque and input-shaft speed, what a car has: drivetrain_state joint 'engine') or 'sensor' (the rig's torque sensors, a reference) [-, read-only]
      torque_source: 'engine'
      # torque mode: fill from home to fill_margin before the learnt kiss point [s, 0.05 to 2.0, read-only]
      fill_time: 0.15
      # torque mode: the fill ends this far before the learnt kiss point; the rest, at the contact speed [rad, 0.05 to 3.0, read-only]
      fill_margin: 1.0
      # torque mode: largest motor speed through the kiss point [rad/s, 0.1 to 40.0, read-only]
      contact_speed: 4.0
      # torque mode: the torque rate goes from the contact rate to the cruise rate and back to 0 over this [s, 0.005 to 1.0, read-only]
      blend_time: 0.05
      # torque mode: integral gain of the correction of the torque error against the estimate [1/s, 0.0 to 100.0, read-only]
      torque_gain: 5.0
      # torque mode: the correction's largest share of the target torque [-, 0.0 to 2.0, read-only]
      trim_limit: 0.5
      # torque mode: share of a detection's difference the learnt kiss point takes per engagement [-, 0.0 to 1.0, read-only]
      kiss_gain: 0.5
      # torque mode: share of the no-load motor speed U/k_e a planned fill or torque ramp may use [-, 0.1 to 1.0, read-only]
      speed_margin: 0.8
      # torque mode: release from the clamp to home on DISENGAGE [s, 0.05 to 10.0, read-only]
      release_time: 0.15
      # torque mode: the learnt kiss point moves at most this far per engagement (one bad detection cannot move it far) [rad, 0.0 to 2.0, read-only]
      kiss_step_limit: 0.1
    # steady publishing rate of engagement_status [Hz, 0.1 to 1000.0, read-only]
    status_rate: 10.0
    # TCU cycle: position_target is published every this long, one cycle ahead (the controller interpolates between the samples) [s, 0.0001 to 0.1, read-only]
    target_period: 0.01
    # a sensor sample stamped further than this from the node's clock (lockstep: from the last sample), either way, is rejected and counted [s, 0.001 to 3600.0, read-only]
    stamp_tolerance: 1.0
    # a command stamped further ahead than this is rejected (a stamp ahead schedules the command at that time) [s, 0.0 to 86400.0, read-only]
    max_command_lead: 600.0
    # JSON file of what the TCU learnt (kiss point, friction coefficient): loaded at start (missing, corrupt or out of range: the calibration and a warning), saved on every change and at shutdown ('': kept in memory only) [-, read-only]
    adaptation_state_file: ''
    # true at start: clear the learnt state (the calibration, written to adaptation_state_file); set to true at run time: clear it as the FORGET command does (refused with its reason while an engagement uses it) [-]
    adaptation_reset: false
    # catch an exception escaping any callback of this node: log its traceback at ERROR, count it on /diagnostics and enter the node's safe state (false: the exception stops the process, for debugging) [-, read-only]
    handle_exceptions: true
    realtime:
      # SCHED_FIFO priority given at start to every thread of the process (threads created later inherit it); 0: leave the scheduling as it is (e.g. set by chrt) [-, 0 to 99, read-only]
      priority: 0
      # lock all present and future memory of the process in RAM at start (mlockall MCL_CURRENT | MCL_FUTURE), so no page fault stalls the control path [-, read-only]
      lock_memory: false
      # CPUs every thread of the process may run on, in the form of taskset -c and isolcpus, e.g. '2', '2-3' or '0,2'; a string: quote a single CPU on the command line; '': leave the affinity as it is [-, read-only]
      cpu_affinity: ''

/**/can_bridge:
  ros__parameters:
    # configure and activate at start (false: wait for lifecycle transitions) [-, read-only]
    autostart: true
    # a motor_voltage older than this counts as 0 V (the controller went silent; an amplifier command watchdog) [s, 0.0001 to 10.0]
    command_timeout: 0.02
    # real time: no sample for this long while active: 0 V, disabled, FAULT until deactivate / activate [s, 0.001 to 10.0]
    receive_timeout: 0.02
    # real time: no first sample this long after activation: FAULT (0: wait for the device as long as it takes, with a warning every 10 s) [s, 0.0 to 3600.0]
    first_sample_timeout: 0.0
    # lockstep: wall time after which an unanswered sample is published again (covers a lost message) [s, 0.001 to 10.0, read-only]
    lockstep_resend_period: 0.05
    # lockstep: stay at the first sample until joint_states has this many subscribers (so a recorder misses nothing) [-, 0 to 100, read-only]
    lockstep_min_subscribers: 0
    # frame_id of the published headers [-, read-only]
    frame_id: ''
    # catch an exception escaping any callback of this node: log its traceback at ERROR, count it on /diagnostics and enter the node's safe state (false: the exception stops the process, for debugging) [-, read-only]
    handle_exceptions: true
    realtime:
      # SCHED_FIFO priority given at start to every thread of the process (threads created later inherit it); 0: leave the scheduling as it is (e.g. set by chrt) [-, 0 to 99, read-only]
      priority: 0
      # lock all present and future memory of the process in RAM at start (mlockall MCL_CURRENT | MCL_FUTURE), so no page fault stalls the control path [-, read-only]
      lock_memory: false
      # CPUs every thread of the process may run on, in the form of taskset -c and isolcpus, e.g. '2', '2-3' or '0,2'; a string: quote a single CPU on the command line; '': leave the affinity as it is [-, read-only]
      cpu_affinity: ''
    can:
      # python-can interface: virtual (emulator in this process), socketcand (a can_hub or a socketcand daemon), socketcan (can0 of this machine), replay (a recorded log, can.channel its path), ... [-, read-only]
      interface: 'virtual'
      # python-can channel (can0 on the rig and on a socketcand server) [-, read-only]
      channel: 'clutch'
      # CAN bit rate (for interfaces that take one; the 6 frames of a 1 ms sample need 0.81 Mbit/s with worst-case bit stuffing) [bit/s, 10000 to 1000000, read-only]
      bitrate: 1000000
      # socketcand server (interface 'socketcand' only): the local can_hub at 127.0.0.1, or the host of the rig's socketcand daemon [-, read-only]
      host: '127.0.0.1'
      # TCP port of the socketcand server (interface 'socketcand' only) [-, 1 to 65535, read-only]
      port: 29536
      # interface 'socketcand': at start, wait up to this long for the server to listen (a can_hub started beside the node, as the launch file does); 0: fail at once [s, 0.0 to 60.0, read-only]
      connect_wait: 0.0
      # raw CAN log of every frame sent and received ('': none); the extension picks python-can's writer: .blf, .asc, .log (candump), .csv, .trc, ... (a relative path is relative to the working directory) [-, read-only]
      log_file: ''
      # YAML file mapping logical names to DBC messages and signals ('': the default mapping) [-, read-only]
      mapping_file: ''
      # period of the receive poll (real time with can.receive_thread: frames wake the node, the timer only keeps the watchdog and the keep-alive going) [s, 0.0001 to 0.1, read-only]
      poll_period: 0.0005
      # real time, every interface but 'virtual': a thread waits for frames (blocking recv) and wakes the node at each arrival (false: the node polls the bus every can.poll_period) [-, read-only]
      receive_thread: true
    # DBC database ('': the packaged config/clutch_actuator.dbc) [-, read-only]
    dbc_file: ''
    # the command frame is repeated at least this often while enabled [s, 0.001 to 1.0, read-only]
    keepalive_period: 0.01
    # on bus-off or errors in a row: 'none' (leave the bus as it is) or 'reopen' (reopen it after restart_backoff); a lost socketcand connection is always reopened; the FAULT stays latched until deactivate / activate [-]
    restart_policy: 'none'
    # first wait before reopening the bus (doubled on each failure, at most 256 times) [s, 0.01 to 60.0]
    restart_backoff: 0.5

/**/amplifier_emulator:
  ros__parameters:
    can:
      # python-can interface of the emulated device: virtual (bridge in this process), socketcand (through a can_hub) [-, read-only]
      interface: 'virtual'
      # python-can channel (can0 on a can_hub) [-, read-only]
      channel: 'clutch'
      # CAN bit rate (for interfaces that take one) [bit/s, 10000 to 1000000, read-only]
      bitrate: 1000000
      # socketcand server (interface 'socketcand' only): the local can_hub at 127.0.0.1, or the host of the rig's socketcand daemon [-, read-only]
      host: '127.0.0.1'
      # TCP port of the socketcand server (interface 'socketcand' only) [-, 1 to 65535, read-only]
      port: 29536
      # interface 'socketcand': at start, wait up to this long for the server to listen (a can_hub started beside the node, as the launch file does); 0: fail at once [s, 0.0 to 60.0, read-only]
      connect_wait: 0.0
    # first wait before reopening a lost bus (socketcand: the hub went away; doubled on each failure) [s, 0.01 to 60.0]
    restart_backoff: 0.5
    can:
      # YAML mapping of logical names ('': default) [-, read-only]
      mapping_file: ''
      # lockstep: period of the receive poll [s, 0.0001 to 0.1, read-only]
      poll_period: 0.0005
    # DBC database ('': the packaged one) [-, read-only]
    dbc_file: ''
    # amplifier watchdog: an enabled command older than this gives 0 V and FaultCommandTimeout [s, 0.0 to 10.0]
    command_timeout: 0.02
    # lockstep: wall time after which the frames of an unanswered sample are sent again [s, 0.001 to 10.0, read-only]
    lockstep_resend_period: 0.05
    fault:
      # each sent frame dropped with this probability [-, 0.0 to 1.0]
      drop_probability: 0.0
      # every N-th sent frame dropped (0: off) [-, 0 to 1000000]
      drop_every: 0
      # frames leave this many samples late [-, 0 to 10000]
      delay_samples: 0
      # the encoder count stays where it is [-]
      freeze_encoder: false
      # added to the raw encoder count [count, -2147483648 to 2147483647]
      encoder_offset: 0
      # the checksums of the sent frames are wrong [-]
      corrupt_checksum: false
      # the device sends nothing [-]
      silent: false
      # error frames sent per sample [-, 0 to 100]
      error_frames: 0
      # seed of the drop generator [-, 0 to 2147483647]
      seed: 0
    # catch an exception escaping any callback of this node: log its traceback at ERROR, count it on /diagnostics and enter the node's safe state (false: the exception stops the process, for debugging) [-, read-only]
    handle_exceptions: true

/**/identification_driver:
  ros__parameters:
    safety:
      actuator:
        # actuator program: lowest encoder position allowed; below it 0 V and the run stops. A reading below the released end stop means a wrong encoder offset (source: estimated: 0.1 rad past the released stop at -3.7 rad of the default model; home is -3 rad) [rad, -10000.0 to 10000.0, read-only]
        position_min: -3.8
        # actuator program: highest encoder position allowed; above it 0 V and the run stops before the clutch closes (source: estimated: 0.3 rad, 43 counts, before the kiss point at 0 rad; the default program reaches -0.79 rad, -0.45 rad with every friction level 30 % off, and the motor stops within about 0.1 rad from 14 rad/s at 0 V) [rad, -10000.0 to 10000.0, read-only]
        position_max: -0.3
        # actuator program: largest motor current |effort| / k_t allowed; beyond it 0 V and the run stops (the CAN bridge: the amplifier's measured current) (source: estimated: the default program peaks at 3.9 A; the stall current at 12 V is 10 A) [A, 0.01 to 500.0, read-only]
        current_limit: 6.0
      motor:
        # motor alone: lowest encoder position allowed, relative to the position at the first sample (source: estimated: the default program travels -11.3 to +23.1 rad over 60 PRBS seeds) [rad, -10000.0 to 0.0, read-only]
        travel_min: -30.0
        # motor alone: highest encoder position allowed, relative to the position at the first sample (source: estimated: see travel_min; 40 rad is under 1 s at the no-load speed of 48 rad/s) [rad, 0.0 to 10000.0, read-only]
        travel_max: 40.0
        # motor alone: largest motor current |effort| / k_t allowed (source: estimated: the default program peaks at 10.6 A at the reversals of its +/-8 V PRBS) [A, 0.01 to 500.0, read-only]
        current_limit: 14.0
      # real time: no joint_states sample for this long once samples flow gives 0 V and stops the run (a stall of this process itself is told apart for up to four timeouts) (source: estimated: 50 samples; the CAN bridge faults on its own after its receive_timeout of 20 ms) [s, 0.002 to 10.0, read-only]
      stale_timeout: 0.05
      # real time: no joint_states sample, or nobody subscribed to the voltage, this long after the start stops the run (source: estimated: the CAN bridge waits 1 s for its first encoder frame) [s, 0.01 to 60.0, read-only]
      start_timeout: 2.0
    # after a stop, 0 V is answered this long before the run ends, so the bag shows the motor come to rest (source: estimated: 40 mechanical time constants of the default motor, 5 ms each) [s, 0.0 to 10.0, read-only]
    stop_hold_time: 0.2
    # catch an exception escaping any callback of this node: log its traceback at ERROR, count it on /diagnostics and enter the node's safe state (false: the exception stops the process, for debugging) [-, read-only]
    handle_exceptions: true

/**/live_view:
  ros__parameters:
    # address the WebSocket server listens on (127.0.0.1: this machine only; 0.0.0.0: every interface, without any authentication) [-, read-only]
    host: '127.0.0.1'
    # TCP port of the WebSocket server (0: any free port, logged at start) [-, 0 to 65535, read-only]
    port: 8765
    # how often the newest sample of each 1 kHz topic (CONTROL QoS) is taken and forwarded; the others in between are skipped (0: take and forward every message; the other topics always are) [Hz, 0.0 to 1000.0, read-only]
    max_rate: 100.0
    # topics served, as keys of the graph table (clutch_actuator/graph.py); names resolve in the node namespace [-, read-only]
    topics: ['joint_states', 'drivetrain_state', 'actuator_state', 'motor_voltage', 'position_target', 'controller_state', 'engagement_command', 'engagement_status', 'safe_state', 'diagnostics']
    # catch an exception escaping any callback of this node: log its traceback at ERROR, count it on /diagnostics and enter the node's safe state (false: the exception stops the process, for debugging) [-, read-only]
    handle_exceptions: true
