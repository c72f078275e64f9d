# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The parameter tree of the actuator, the clutch, the rig and the sensors.

Every parameter is a dataclass field with a unit, a description, an allowed
range and a source:

* ``paper``: a number the paper gives (see ``model-notes.md``, "Numbers the
  paper does give"),
* ``estimated``: chosen here, physically consistent with the paper's numbers;
  the reasoning is in the field's ``why``,
* ``derived`` quantities (N_g, k_a, gamma_1, gamma_2, ...) are properties
  computed from the others, never free constants.

The paper's parameter table (Appendix B) lost its values. The defaults below
are one consistent set, calibrated so that (checked by ``test/test_calibration``):
a forward (self-energizing) launch to the default target torque needs at most
2 N*m of motor torque inside the 12 V supply, while the same position
trajectory with the engine reversed saturates the motor voltage, slips far
longer and transmits several times less power (the paper's Table II).

Values are read from the ``model`` block of the ROS params file
(``config/clutch_actuator.yaml``, under ``/**: ros__parameters: model: ...``)
with :func:`clutch_actuator.core.config.load_model_params`; the dataclass
defaults equal that file
(``test_params`` checks it), so the core also works without any file.
"""

from dataclasses import dataclass, field, fields, is_dataclass, replace
import math

from .errors import DesignError, ParameterError

PAPER, ESTIMATED = 'paper', 'estimated'


def param(default, unit, description, lo, hi, source=ESTIMATED, why='', integer=False):
    """
    Declare one parameter field.

    :param default: default value (float, int, bool or tuple of floats)
    :param unit: SI unit (or ``deg``, ``-``)
    :param description: one sentence on what it is
    :param lo: smallest allowed value (inclusive)
    :param hi: largest allowed value (inclusive)
    :param source: ``paper`` or ``estimated``
    :param why: the reasoning behind an estimated value
    :param integer: the value must be an integer
    """
    meta = {'unit': unit, 'description': description, 'range': (lo, hi), 'source': source,
            'why': why, 'integer': integer, 'list': isinstance(default, tuple)}
    if isinstance(default, tuple):
        return field(default_factory=lambda: default, metadata=meta)
    return field(default=default, metadata=meta)


def flag(default, description, why=''):
    """Declare a boolean parameter field."""
    return field(default=default, metadata={'unit': '-', 'description': description,
                                            'range': None, 'source': ESTIMATED, 'why': why,
                                            'integer': False, 'list': False})


def _check_number(name, value, meta):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(name, value, f'a number in [{meta["range"][0]}, {meta["range"][1]}]'
                                          f' {meta["unit"]}')
    if not math.isfinite(value):
        raise ParameterError(name, value, 'a finite number')
    if meta['integer'] and value != int(value):
        raise ParameterError(name, value, 'an integer')
    lo, hi = meta['range']
    if not lo <= value <= hi:
        raise ParameterError(name, value, f'a value in [{lo}, {hi}] {meta["unit"]}')


def check_ranges(obj, ranges, prefix):
    """
    Check numeric settings against ``{name: (lo, hi, unit)}``; raise ParameterError.

    :param obj: object whose attributes are checked
    :param ranges: allowed inclusive range and unit of each attribute
    :param prefix: dotted prefix of the names in messages, e.g. ``controller.``
    """
    for name, (lo, hi, unit) in ranges.items():
        value = getattr(obj, name)
        if isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not math.isfinite(value) or not lo <= value <= hi:
            raise ParameterError(prefix + name, value, f'a finite value in [{lo}, {hi}] {unit}')


def validate(obj, prefix=''):
    """Check every field of a parameter dataclass (recursively); raise ParameterError."""
    for f in fields(obj):
        name = prefix + f.name
        value = getattr(obj, f.name)
        if is_dataclass(value):
            validate(value, name + '.')
            continue
        meta = f.metadata
        if meta.get('range') is None:
            if not isinstance(value, bool):
                raise ParameterError(name, value, 'true or false')
            continue
        if meta.get('list'):
            if not isinstance(value, (tuple, list)) or len(value) < 2:
                raise ParameterError(name, value, 'a list of at least two numbers')
            for i, item in enumerate(value):
                _check_number(f'{name}[{i}]', item, meta)
            continue
        _check_number(name, value, meta)


@dataclass(frozen=True)
class FrictionParams:
    """
    Karnopp friction of one body, eqs (5) and (7) (errata applied, see model-notes).

    For |omega| > zero_band: T_f = coulomb_pos + viscous*omega (omega > 0) or
    coulomb_neg + viscous*omega (omega < 0); inside the band the friction
    balances the net applied torque up to ``breakaway``.
    """

    coulomb_pos: float = param(0.03, 'N*m', 'Coulomb friction level for positive speed '
                               '(T_c+)', 0.0, 50.0)
    coulomb_neg: float = param(-0.025, 'N*m', 'Coulomb friction level for negative speed '
                               '(T_c-, negative; a different magnitude models the hysteresis '
                               'of Fig. 13(b))', -50.0, 0.0)
    breakaway: float = param(0.045, 'N*m', 'breakaway (static) friction torque T_fs', 0.0, 60.0)
    viscous: float = param(1e-3, 'N*m*s/rad', 'viscous friction coefficient b', 0.0, 50.0)
    zero_band: float = param(0.02, 'rad/s', 'zero-velocity band epsilon of the Karnopp '
                             'model', 1e-6, 1.0)

    def __post_init__(self):
        validate(self)


def _motor_friction():
    return FrictionParams(coulomb_pos=0.03, coulomb_neg=-0.025, breakaway=0.045,
                          viscous=1e-3, zero_band=0.02)


def _worm_friction():
    return FrictionParams(coulomb_pos=0.8, coulomb_neg=-0.6, breakaway=1.1, viscous=0.4,
                          zero_band=0.005)


@dataclass(frozen=True)
class MotorParams:
    """DC motor with gear head, eqs (2)-(4); all quantities at the gear-head output."""

    supply_voltage: float = param(
        12.0, 'V', 'amplifier supply; the applied voltage saturates at +/- this value',
        1.0, 60.0, PAPER, 'standard 12 V vehicle electricity (Sec. II-E)')
    resistance: float = param(
        1.2, 'ohm', 'armature resistance R_m', 1e-3, 100.0, ESTIMATED,
        'stall torque k_t*12 V/R_m = 2.5 N*m, just above the 0-2 N*m the paper requires')
    inductance: float = param(
        6e-4, 'H', 'armature inductance L_m', 1e-6, 0.1, ESTIMATED,
        'electrical time constant L_m/R_m = 0.5 ms, well below the 1 ms sample')
    torque_constant: float = param(
        0.25, 'N*m/A', 'torque constant k_t (gear head included)', 1e-3, 20.0, ESTIMATED,
        'a 25 mN*m/A motor behind a 10:1 gear head')
    back_emf_constant: float = param(
        0.25, 'V*s/rad', 'back-EMF constant k_m (equals k_t in SI units for an ideal motor)',
        1e-3, 20.0, ESTIMATED, 'equal to k_t; no-load speed 12 V/k_m = 48 rad/s')
    inertia: float = param(
        2.5e-4, 'kg*m^2', 'rotor and gear-head inertia J_m at the gear-head output',
        1e-7, 1.0, ESTIMATED, 'rotor 2.5e-6 kg*m^2 times the gear ratio squared')
    current_limit: float = param(
        0.0, 'A', 'amplifier current limit; 0 disables it', 0.0, 500.0, ESTIMATED,
        'off by default: the paper names none')
    friction: FrictionParams = field(default_factory=_motor_friction, metadata={
        'description': 'motor friction T_fm, eq. (5)', 'why':
        'Coulomb about 1% of stall torque, breakaway 1.5x Coulomb, asymmetric by 20%'})

    def __post_init__(self):
        validate(self)


@dataclass(frozen=True)
class KinematicsParams:
    """Ball screw, lever and slot joint, eqs (8), (36)-(40)."""

    ball_screw_lead: float = param(
        0.005, 'm', 'ball-screw lead l_bs', 1e-4, 0.05, ESTIMATED,
        'a common 5 mm lead ball screw')
    lever_ratio: float = param(
        1.0, '-', 'lever arm ratio l1/l2 of eq. (37)', 0.1, 10.0, PAPER,
        'the paper sets l1 = l2 to eliminate the lever effect (App. A)')
    slot_joint_angle_deg: float = param(
        30.0, 'deg', 'slot-joint (worm shaft) angle alpha_ws', 1.0, 80.0, ESTIMATED,
        'with the lead and radius, N_g = 2 pi r_ws/(l_bs tan alpha_ws) = 37.0: slipping '
        'forward to 80 N*m needs 0.7 N*m of motor torque and holding the clamp after '
        'synchronization about 1.6 N*m (of the 0-2 N*m budget), while the de-energized '
        'reverse case would need 5 N*m, twice the 2.5 N*m stall torque')
    worm_shaft_radius: float = param(
        0.017, 'm', 'worm shaft radius r_ws', 1e-3, 0.2, ESTIMATED, 'a 17 mm radius neck')
    ball_screw_stiffness: float = param(
        6e4, 'N*m/rad', 'torsional stiffness k_bs of the ball screw, referred to the plate',
        1e2, 1e8, ESTIMATED, 'with k_l, a link mode near 240 Hz against the plate inertia')
    lever_stiffness: float = param(
        3e4, 'N*m/rad', 'torsional stiffness k_l of the lever, referred to the plate',
        1e2, 1e8, ESTIMATED, 'the lever is the softer element')

    def __post_init__(self):
        validate(self)

    @property
    def conversion_ratio(self):
        """N_g = 2 pi r_ws / (l_bs (l1/l2) tan alpha_ws), eqs (36)-(40), derived."""
        return (2.0 * math.pi * self.worm_shaft_radius /
                (self.ball_screw_lead * self.lever_ratio *
                 math.tan(math.radians(self.slot_joint_angle_deg))))

    @property
    def link_stiffness(self):
        """k_a = (1/k_bs + 1/k_l)^-1, eq. (8), derived."""
        return 1.0 / (1.0 / self.ball_screw_stiffness + 1.0 / self.lever_stiffness)


@dataclass(frozen=True)
class PlateParams:
    """Actuation plate, rack-and-pinion wedge, return springs and stops, eqs (6), (10)-(15)."""

    inertia: float = param(
        0.01, 'kg*m^2', 'actuation plate inertia J_a, pinions lumped in', 1e-5, 1.0,
        ESTIMATED, 'a 1.5 kg steel ring of 70-90 mm radius')
    pinion_radius: float = param(
        0.085, 'm', 'pinion position radius r_p', 0.01, 0.3, ESTIMATED,
        'equal to the clutch mean radius R_c (Remark 2) of a 200 mm clutch')
    inclined_angle_deg: float = param(
        14.0, 'deg', 'inclined surface angle alpha of the racks', 1.0, 45.0, PAPER,
        'chosen in Sec. IV-B from the passivity analysis')
    return_spring_preload: float = param(
        0.5, 'N*m', 'return-spring (A9) torque at the lower stop, pulling the plate back',
        0.0, 50.0, ESTIMATED, 'enough to return the plate against the worm-shaft Coulomb '
        'level when the motor is free')
    return_spring_rate: float = param(
        5.0, 'N*m/rad', 'return-spring torque rate', 0.0, 1e4, ESTIMATED,
        'soft: 0.5 N*m more over the whole travel')
    lower_stop: float = param(
        -0.1, 'rad', 'plate angle of the released end stop (theta_a = 0 at the kiss point)',
        -1.0, 0.0, ESTIMATED, 'beyond the home position 3 rad (motor) before the kiss point; '
        '8.5 mm of axial clearance')
    upper_stop: float = param(
        0.12, 'rad', 'plate angle of the engaged end stop', 0.001, 1.0, ESTIMATED,
        'beyond the 4.5 mm stroke of the last normal-force table point')
    friction: FrictionParams = field(default_factory=_worm_friction, metadata={
        'description': 'worm-shaft friction T_fa, eq. (7)', 'why':
        'hysteresis of Fig. 13(b): +0.8/-0.6 N*m Coulomb, 1.1 N*m breakaway'})

    def __post_init__(self):
        validate(self)


@dataclass(frozen=True)
class ClutchParams:
    """Dry friction disk: eq. (11) and the normal-force characteristic of Assumption 2."""

    friction_coefficient: float = param(
        0.38, '-', 'dry friction coefficient mu of the simulated clutch', 0.05, 1.0, PAPER,
        'inside the 0.27-0.45 range of Sec. IV-B')
    friction_coefficient_min: float = param(
        0.27, '-', 'lower bound of mu (Assumption 1)', 0.01, 1.0, PAPER, 'Sec. IV-B')
    friction_coefficient_max: float = param(
        0.45, '-', 'upper bound of mu (Assumption 1), used in condition (22)', 0.01, 1.0,
        PAPER, 'Sec. IV-B, Remark 2')
    radius: float = param(
        0.085, 'm', 'clutch mean friction radius R_c', 0.01, 0.3, PAPER,
        'R_c = r_p (Remark 2); 85 mm is the mean radius of a 200 mm clutch (Sec. II-A)')
    static_capacity_factor: float = param(
        1.0, '-', 'static over kinetic friction: a locked clutch unlocks above this times '
        'mu R_c F_n', 1.0, 2.0, ESTIMATED, 'equal: the paper uses one mu')
    stroke_points: tuple = param(
        (0.0, 1.0e-3, 2.0e-3, 3.0e-3, 4.5e-3), 'm',
        'axial stroke x_p of the normal-force table (first point 0 = kiss point)', 0.0, 0.05,
        ESTIMATED, 'cushion spring over 2 mm, then the stiffer disk and cover; 80 N*m needs '
        '2.4 mm, about 2.1 rad of motor travel (300 encoder counts) past the kiss point')
    normal_force_points: tuple = param(
        (0.0, 600.0, 1800.0, 3600.0, 8000.0), 'N',
        'normal force F_n at the stroke points (piecewise linear, Assumption 2)', 0.0, 1e5,
        ESTIMATED, 'about 2.5 kN for the default 80 N*m target at mu = 0.38')

    def __post_init__(self):
        validate(self)
        xs, fs = self.stroke_points, self.normal_force_points
        if len(xs) != len(fs):
            raise ParameterError('clutch.normal_force_points', fs,
                                 f'as many points as clutch.stroke_points ({len(xs)})')
        if xs[0] != 0.0 or fs[0] != 0.0:
            raise ParameterError('clutch.stroke_points', xs,
                                 'a table starting at (0 m, 0 N), the kiss point')
        if any(b <= a for a, b in zip(xs, xs[1:])):
            raise ParameterError('clutch.stroke_points', xs, 'strictly increasing strokes')
        if any(b <= a for a, b in zip(fs, fs[1:])):
            raise ParameterError('clutch.normal_force_points', fs,
                                 'strictly increasing forces')
        if not (self.friction_coefficient_min <= self.friction_coefficient
                <= self.friction_coefficient_max):
            raise ParameterError('clutch.friction_coefficient', self.friction_coefficient,
                                 f'a value within [friction_coefficient_min, '
                                 f'friction_coefficient_max] = [{self.friction_coefficient_min}'
                                 f', {self.friction_coefficient_max}]')


@dataclass(frozen=True)
class DrivetrainParams:
    """The rig of Sec. V-A: ac motor as engine, clutch, gearbox, inertia disk as vehicle."""

    engine_speed: float = param(
        18.0, 'rad/s', 'inverter speed set point of the ac motor (negative: reverse rotation, '
        'Sec. V-E)', -700.0, 700.0, ESTIMATED,
        'a low rig speed (172 rpm): the default launch then transmits at most about 1.4 kW, '
        'near the 1460 W of the paper (Table II)')
    engine_inertia: float = param(
        0.3, 'kg*m^2', 'ac motor rotor, flywheel and clutch cover', 1e-3, 100.0, ESTIMATED,
        'a 5 kW ac motor with a flywheel')
    engine_torque_limit: float = param(
        150.0, 'N*m', 'inverter torque limit', 1.0, 2000.0, ESTIMATED,
        'above the clutch capacity so the speed loop holds during a launch')
    engine_speed_kp: float = param(
        20.0, 'N*m*s/rad', 'proportional gain of the inverter speed loop', 0.0, 1e4, ESTIMATED,
        'bandwidth about 65 rad/s on the engine inertia')
    engine_speed_ki: float = param(
        200.0, 'N*m/rad', 'integral gain of the inverter speed loop', 0.0, 1e5, ESTIMATED,
        'integral corner at 10 rad/s')
    engine_viscous: float = param(
        0.01, 'N*m*s/rad', 'ac motor bearing and windage friction', 0.0, 100.0, ESTIMATED,
        'small')
    cover_inertia: float = param(
        0.05, 'kg*m^2', 'inertia between the input torque sensor and the clutch face',
        0.0, 10.0, ESTIMATED, 'the clutch cover and actuator housing')
    output_inertia: float = param(
        0.02, 'kg*m^2', 'clutch disk hub and transmission input shaft', 1e-4, 10.0,
        ESTIMATED, 'a disk and shaft')
    gear_ratio: float = param(
        2.0, '-', 'gearbox ratio, input over output speed', 0.1, 20.0, ESTIMATED,
        'one rig gear')
    disk_inertia: float = param(
        4.0, 'kg*m^2', 'equivalent inertia disk for the vehicle, on the gearbox output',
        1e-3, 1e9, ESTIMATED, '1.0 kg*m^2 at the clutch: a mid-size car in a low gear '
        'reflected to the transmission input')
    drag_coulomb: float = param(
        56.0, 'N*m', 'constant road load on the inertia disk (rolling, grade)', 0.0, 1e4,
        ESTIMATED, '28 N*m at the clutch: the torque transmitted after synchronization '
        'helps hold the clamp; more than the de-energized clutch can overcome quickly')
    drag_viscous: float = param(
        4.0, 'N*m*s/rad', 'speed-proportional drag on the inertia disk (road load)', 0.0, 1e4,
        ESTIMATED, '1 N*m*s/rad at the clutch, 18 N*m at the engine speed: with the constant '
        'load, enough that the de-energized reverse engagement cannot synchronize (Fig. 17)')

    def __post_init__(self):
        validate(self)

    @property
    def reflected_output_inertia(self):
        """Output side inertia at the clutch: J_o + J_disk / i_g^2 [kg*m^2], derived."""
        return self.output_inertia + self.disk_inertia / self.gear_ratio ** 2


@dataclass(frozen=True)
class SensorParams:
    """Hall encoder on the motor and the rig's torque and speed sensors (Sec. V-A)."""

    sample_period: float = param(
        1e-3, 's', 'sampling period of the sensors and the controller', 1e-5, 0.1, PAPER,
        '1 kHz dSPACE MicroAutoBox (Sec. V-A)')
    encoder_resolution: float = param(
        145.0, 'count/rad', 'Hall sensor resolution on the motor', 1.0, 1e6, PAPER,
        '145 pulse/rad (Sec. V-A)')
    encoder_offset: float = param(
        0.0, 'rad', 'motor angle at which the encoder reads zero counts', -100.0, 100.0,
        ESTIMATED, 'zero at the kiss point of the unloaded link')
    torque_noise: float = param(
        0.0, 'N*m', 'standard deviation of the torque-sensor noise', 0.0, 100.0, ESTIMATED,
        'off by default: deterministic tests')
    speed_noise: float = param(
        0.0, 'rad/s', 'standard deviation of the shaft-speed sensor noise', 0.0, 100.0,
        ESTIMATED, 'off by default')
    seed: int = param(0, '-', 'seed of the noise generator', 0, 2 ** 31 - 1, ESTIMATED,
                      'fixed: runs are repeatable', integer=True)

    def __post_init__(self):
        validate(self)


@dataclass(frozen=True)
class SimulationParams:
    """Numerical settings of the plant integrator."""

    max_substep: float = param(
        1e-4, 's', 'longest internal integration step; a sample is split into '
        'ceil(dt / max_substep) equal sub-steps', 1e-7, 1e-2, ESTIMATED,
        'a tenth of the sample: 1% agreement with Radau, stable for the 225 Hz link mode '
        'and inside the Karnopp bands')
    initial_motor_position: float = param(
        -3.0, 'rad', 'motor angle at reset (the kiss point of the unloaded link is 0)',
        -100.0, 100.0, PAPER, 'the engagement test starts 3 rad before the kissing point '
        '(Sec. V-D)')

    def __post_init__(self):
        validate(self)


@dataclass(frozen=True)
class ThermalParams:
    """
    Clutch heat and friction fade (off by default; beyond the paper).

    One lumped thermal mass (friction disk and pressure plate) heated by the slip
    power and cooled to ambient through one conductance:
    C dT/dt = P_slip - G (T - T_amb). The friction coefficient follows
    mu = mu_nom (1 + a_T (T - T_ref)) (1 + a_w |slip|), clamped to
    [clutch.friction_coefficient_min, clutch.friction_coefficient_max].
    """

    enabled: bool = flag(
        False, 'model the clutch temperature and the fade of mu with temperature and slip '
        'speed', "off by default: the paper's scenarios use one constant mu")
    heat_capacity: float = param(
        1400.0, 'J/K', 'heat capacity C of the friction disk, pressure plate and cover',
        10.0, 1e5, ESTIMATED, 'about 3 kg of cast iron pressure plate and cover at '
        '460 J/(kg*K) (1380 J/K) and a 0.4 kg disk whose facing adds little')
    conductance: float = param(
        10.0, 'W/K', 'thermal conductance G from the clutch to ambient', 0.01, 1e4, ESTIMATED,
        'convection of about 50 W/(m^2*K) over 0.2 m^2 of ventilated plate and cover: a '
        'cooling time constant C/G of 140 s, the minutes a dry clutch takes to cool')
    ambient_temperature: float = param(
        25.0, 'degC', 'temperature T_amb the clutch cools to (bell housing air)', -40.0, 150.0,
        ESTIMATED, 'a test cell; in a car the bell housing is 60-90 degC')
    initial_temperature: float = param(
        25.0, 'degC', 'clutch temperature at reset (unless a saved state is restored)',
        -40.0, 400.0, ESTIMATED, 'at ambient')
    reference_temperature: float = param(
        25.0, 'degC', 'temperature T_ref at which mu equals clutch.friction_coefficient',
        -40.0, 400.0, ESTIMATED, "the cold clutch of the paper's tests")
    temperature_coefficient: float = param(
        -6e-4, '1/K', 'relative change a_T of mu per kelvin above T_ref (negative: fade)',
        -5e-3, 5e-3, ESTIMATED, 'organic facings lose 10-20 % of mu from cold to 300 degC: '
        '0.38 falls to 0.317 at 300 degC, inside 0.27-0.45')
    slip_speed_coefficient: float = param(
        2e-4, 's/rad', 'relative change a_w of mu per rad/s of slip speed', -2e-3, 2e-3,
        ESTIMATED, 'a facing whose mu rises slightly with slip speed (the positive slope that '
        'keeps judder away): +14 % at 700 rad/s, 0.38 to 0.433, inside 0.27-0.45')
    service_temperature_max: float = param(
        300.0, 'degC', 'top of the service range over which the fade law is calibrated to '
        'keep mu inside [friction_coefficient_min, friction_coefficient_max]', 0.0, 600.0,
        ESTIMATED, 'organic facings are rated for about 300 degC continuous; above it mu '
        'is clamped and the facing would be damaged')

    def __post_init__(self):
        validate(self)


@dataclass(frozen=True)
class WearParams:
    """
    Facing wear moving the kiss point (off by default; beyond the paper).

    The kiss point moves deeper into the stroke by rate times the slip energy
    dissipated: x_kiss = initial_shift + rate * E_slip; the normal-force table of
    ``clutch`` moves with it.
    """

    enabled: bool = flag(
        False, 'move the kiss point with the accumulated slip energy',
        "off by default: the paper's kiss point is fixed")
    rate: float = param(
        1e-8, 'm/J', 'kiss-point shift per joule of slip energy', 0.0, 1e-6, ESTIMATED,
        'accelerated about 10^4 times so a 50-launch series of about 0.4 kJ each moves the '
        'kiss point visibly (0.2 mm, about 25 encoder counts); a real dry clutch wears its '
        '1.5-2 mm facing reserve over 1-2 GJ of slip energy, about 1e-12 m/J')
    initial_shift: float = param(
        0.0, 'm', 'kiss-point shift at reset (unless a saved state is restored)', 0.0, 2e-3,
        ESTIMATED, 'a new clutch; 2 mm is about the facing wear reserve')

    def __post_init__(self):
        validate(self)


@dataclass(frozen=True)
class ModelParams:
    """The whole plant: motor, link, plate, clutch, rig, sensors, integrator."""

    motor: MotorParams = field(default_factory=MotorParams)
    kinematics: KinematicsParams = field(default_factory=KinematicsParams)
    plate: PlateParams = field(default_factory=PlateParams)
    clutch: ClutchParams = field(default_factory=ClutchParams)
    drivetrain: DrivetrainParams = field(default_factory=DrivetrainParams)
    sensors: SensorParams = field(default_factory=SensorParams)
    simulation: SimulationParams = field(default_factory=SimulationParams)
    thermal: ThermalParams = field(default_factory=ThermalParams)
    wear: WearParams = field(default_factory=WearParams)
    allow_self_locking: bool = flag(
        False, 'accept a design that violates the releasable-locking condition (22), to '
        'study self-locking')

    def __post_init__(self):
        validate(self)
        if not self.allow_self_locking:
            check_releasable(self)

    # Derived quantities, named as in the paper.

    @property
    def gamma1(self):
        """gamma_1 = mu R_c, mean frictional torque gain (15) [m], derived."""
        return self.clutch.friction_coefficient * self.clutch.radius

    @property
    def gamma1_max(self):
        """gamma_1max = mu_max R_c (17) [m], derived."""
        return self.clutch.friction_coefficient_max * self.clutch.radius

    @property
    def gamma2(self):
        """gamma_2 = 2 r_p tan(alpha), self-energizing torque gain (15) [m], derived."""
        return 2.0 * self.plate.pinion_radius * math.tan(
            math.radians(self.plate.inclined_angle_deg))

    def with_changes(self, **changes):
        """
        Return a copy with dotted-name changes, e.g. ``{'clutch.friction_coefficient': 0.3}``.

        :param changes: dotted parameter names and their new values
        """
        return from_dict(_merge(to_dict(self), _nest(changes)))


def check_releasable(params):
    """
    Refuse a design violating the releasable-locking condition (22).

    (22): 1 - gamma_1max / gamma_2 > 0; with R_c = r_p this is mu_max < 2 tan(alpha),
    eq. (27). Violating it, the wedge can lock the clutch with no motor torque.
    """
    margin = 1.0 - params.gamma1_max / params.gamma2
    if margin <= 0.0:
        raise DesignError(
            f'releasable-locking condition (22) violated: 1 - gamma_1max/gamma_2 = '
            f'{margin:.4f} <= 0 (gamma_1max = mu_max R_c = {params.gamma1_max:.5f} m, '
            f'gamma_2 = 2 r_p tan(alpha) = {params.gamma2:.5f} m; with R_c = r_p, eq. (27) '
            f'needs mu_max < 2 tan(alpha) = '
            f'{2 * math.tan(math.radians(params.plate.inclined_angle_deg)):.4f}). The clutch '
            f'could self-lock and not release. Increase alpha, lower mu_max, or set '
            f'allow_self_locking: true to study self-locking.')


def _nest(dotted):
    out = {}
    for key, value in dotted.items():
        node = out
        parts = key.split('.')
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = value
    return out


def _merge(base, changes):
    merged = dict(base)
    for key, value in changes.items():
        if isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = _merge(merged[key], value)
        else:
            merged[key] = value
    return merged


def to_dict(obj):
    """Return a parameter dataclass as nested plain dicts (tuples become lists)."""
    out = {}
    for f in fields(obj):
        value = getattr(obj, f.name)
        if is_dataclass(value):
            out[f.name] = to_dict(value)
        elif isinstance(value, tuple):
            out[f.name] = list(value)
        else:
            out[f.name] = value
    return out


def from_dict(data, cls=ModelParams, prefix='', partial=False):
    """
    Build a parameter dataclass from nested dicts, strictly.

    :param data: nested dicts as read from YAML
    :param cls: the dataclass to build (default: the whole model)
    :param prefix: dotted name of ``data`` inside the tree, for error messages
    :param partial: if True, missing keys take their defaults; if False a missing
        key is an error
    :raises ParameterError: on a missing, unknown, non-finite, wrong-typed or
        out-of-range parameter (the message names it)
    """
    if not isinstance(data, dict):
        raise ParameterError(prefix.rstrip('.') or 'model', data, 'a mapping of parameters')
    known = {f.name: f for f in fields(cls)}
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise ParameterError(prefix + unknown[0], data[unknown[0]],
                             f'one of the known parameters of {prefix.rstrip(".") or "model"}'
                             f' ({", ".join(sorted(known))})')
    kwargs = {}
    for name, f in known.items():
        dotted = prefix + name
        if name not in data:
            if partial:
                continue
            raise ParameterError(dotted, None, 'a value (the parameter is missing)')
        value = data[name]
        default = f.default_factory() if callable(f.default_factory) else f.default
        if is_dataclass(default):
            kwargs[name] = from_dict(value, type(default), dotted + '.', partial)
        elif isinstance(default, tuple):
            if not isinstance(value, (list, tuple)):
                raise ParameterError(dotted, value, 'a list of numbers')
            kwargs[name] = tuple(value)
        else:
            kwargs[name] = value
    try:
        obj = cls(**kwargs)
    except ParameterError as err:
        if prefix and not err.name.startswith(prefix):
            raise ParameterError(prefix + err.name, err.value, err.expected) from None
        raise
    return obj


__all__ = ['ClutchParams', 'DrivetrainParams', 'FrictionParams', 'KinematicsParams',
           'ModelParams', 'MotorParams', 'PlateParams', 'SensorParams', 'SimulationParams',
           'ThermalParams', 'WearParams',
           'check_ranges', 'check_releasable', 'from_dict', 'replace', 'to_dict']
