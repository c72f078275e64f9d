# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The simulated plant: actuator, clutch, rig and sensors behind one ``step``.

:class:`ClutchPlant` wraps the compiled equations of
:mod:`clutch_actuator.core.dynamics` (eqs 2-15, App. A and the rig of Sec. V-A)
and adds the sensors of Sec. V-A: a Hall encoder of 145 pulse/rad on the motor
(integer counts; velocity by differencing consecutive counts at the sample
rate), shaft speeds, and torque sensors on the input and output shafts, with
optional seeded noise. ``step(voltage, dt)`` advances one sample and returns
what the sensors read (:class:`Sensed`) and the ground truth (:class:`Truth`).

Beyond the paper, and off by default (``model.thermal.enabled``,
``model.wear.enabled``): the clutch temperature with the fade of mu, and the
facing wear that moves the kiss point with the slip energy. Both are slow and
are updated once per sample after the compiled step; their state survives a
:meth:`ClutchPlant.reset` only when handed back (:meth:`ClutchPlant.heat_wear_state`).
"""

from dataclasses import dataclass
import math

import numpy as np

from . import dynamics as dyn
from .errors import ParameterError
from .params import ModelParams

OPEN, SLIPPING, LOCKED = 0, 1, 2
PHASE_NAMES = ('OPEN', 'SLIPPING', 'LOCKED')


@dataclass(slots=True)   # built at every sample: slots, not frozen (5x faster)
class Sensed:
    """
    What the rig's sensors read at the end of a sample.

    Attributes: ``time`` [s]; ``encoder_count`` [count]; ``motor_position``
    (count / resolution) [rad]; ``motor_velocity`` (difference of consecutive
    counts over the sample period) [rad/s]; ``motor_current`` (amplifier
    measurement) [A]; ``input_speed``, ``output_speed``, ``disk_speed`` [rad/s];
    ``input_torque`` (engine-side shaft) and ``output_torque`` (transmission
    input shaft) [N*m]; ``engine_torque``, the engine's torque as its ECU reports
    it on the CAN bus [N*m] (beyond the paper; what a car has where the rig has
    torque sensors).

    ``engine_torque`` is the engine's actual torque T_e (the rig's inverter torque
    at the end of the sample, before the engine's viscous loss b_e w_e, as in
    :mod:`dynamics`). A real ECU's torque is a model-based estimate that carries an
    error (a few percent of the reading and a few N*m of offset); the plant reports
    it exact, and a study of that error perturbs the signal where it is read.
    """

    time: float
    encoder_count: int
    motor_position: float
    motor_velocity: float
    motor_current: float
    input_speed: float
    output_speed: float
    disk_speed: float
    input_torque: float
    output_torque: float
    engine_torque: float


@dataclass(slots=True)   # built at every sample: slots, not frozen (5x faster)
class Truth:
    """Ground truth of the simulated plant (the fields of ``ActuatorState`` and more)."""

    time: float
    voltage: float
    motor_current: float
    motor_torque: float
    motor_position: float
    motor_velocity: float
    plate_angle: float
    plate_velocity: float
    stroke: float
    normal_force: float
    link_torque: float
    clutch_torque: float
    slip_speed: float
    phase: int
    self_energizing: bool
    slip_power: float
    dissipated_energy: float
    engine_speed: float
    engine_torque: float
    output_speed: float
    transmitted_power: float
    clutch_temperature: float     # [degC]; thermal.initial_temperature while thermal is off
    friction_coefficient: float   # mu in use [-]
    kiss_point_shift: float       # [m]; 0 while wear is off


@dataclass(frozen=True)
class HeatWearState:
    """
    The slow state of the clutch that persists between the scenarios of a series.

    Attributes: ``temperature`` of the lumped clutch mass [degC];
    ``kiss_point_shift``, how far wear has moved the kiss point into the stroke [m];
    ``slip_energy``, the slip energy dissipated over the series so far [J].
    """

    temperature: float
    kiss_point_shift: float
    slip_energy: float = 0.0


@dataclass(slots=True)   # built at every sample: slots, not frozen (5x faster)
class Sample:
    """One plant step: the sensor readings and the ground truth."""

    sensed: Sensed
    truth: Truth


def thermal_step(temperature, heat, dt, thermal):
    """
    Return the clutch temperature [degC] after one sample of C dT/dt = P - G (T - T_amb).

    Exact for the power P = ``heat`` / ``dt`` held over the sample:
    T' = T_inf + (T - T_inf) exp(-dt G / C), with T_inf = T_amb + P / G.

    :param temperature: temperature at the start of the sample [degC]
    :param heat: slip energy dissipated in the clutch over the sample [J]
    :param dt: sample period [s]
    :param thermal: :class:`~clutch_actuator.core.params.ThermalParams`
    """
    t_inf = thermal.ambient_temperature + heat / (dt * thermal.conductance)
    decay = math.exp(-dt * thermal.conductance / thermal.heat_capacity)
    return t_inf + (temperature - t_inf) * decay


def pack_params(params):
    """Return the parameter vector of :mod:`dynamics` for a :class:`ModelParams`."""
    m, k, pl, c, d = (params.motor, params.kinematics, params.plate, params.clutch,
                      params.drivetrain)
    p = np.zeros(dyn.N_PARAM)
    p[dyn.P_VSUP], p[dyn.P_R], p[dyn.P_L] = m.supply_voltage, m.resistance, m.inductance
    p[dyn.P_KT], p[dyn.P_KM], p[dyn.P_JM] = m.torque_constant, m.back_emf_constant, m.inertia
    p[dyn.P_ILIM] = m.current_limit
    for base, fr in ((dyn.P_FM_CP, m.friction), (dyn.P_FA_CP, pl.friction)):
        p[base:base + 5] = (fr.coulomb_pos, fr.coulomb_neg, fr.breakaway, fr.viscous,
                            fr.zero_band)
    p[dyn.P_NG], p[dyn.P_KA] = k.conversion_ratio, k.link_stiffness
    p[dyn.P_JA], p[dyn.P_G1], p[dyn.P_G2] = pl.inertia, params.gamma1, params.gamma2
    p[dyn.P_RS0], p[dyn.P_KRS] = pl.return_spring_preload, pl.return_spring_rate
    p[dyn.P_LO], p[dyn.P_HI] = pl.lower_stop, pl.upper_stop
    p[dyn.P_CAP_STATIC] = c.static_capacity_factor
    p[dyn.P_JE], p[dyn.P_TEMAX] = d.engine_inertia, d.engine_torque_limit
    p[dyn.P_KP], p[dyn.P_KI], p[dyn.P_BE] = d.engine_speed_kp, d.engine_speed_ki, \
        d.engine_viscous
    p[dyn.P_JO], p[dyn.P_IG] = d.reflected_output_inertia, d.gear_ratio
    p[dyn.P_DRAG_C], p[dyn.P_DRAG_V] = d.drag_coulomb, d.drag_viscous
    return p


class ClutchPlant:
    """
    The paper's actuator on the paper's rig, stepped one sample at a time.

    >>> plant = ClutchPlant()
    >>> sample = plant.step(2.0)          # 2 V for one 1 ms sample
    >>> sample.sensed.encoder_count, sample.truth.phase
    """

    def __init__(self, params=None):
        """
        Build the plant and reset it.

        :param params: :class:`ModelParams` (default: the documented default set)
        """
        self.params = params if params is not None else ModelParams()
        self._p = pack_params(self.params)
        self._gamma2 = self.params.gamma2      # derived; stroke = gamma_2 theta_a, eq. (15)
        self._xs = np.asarray(self.params.clutch.stroke_points, dtype=float)
        self._fs = np.asarray(self.params.clutch.normal_force_points, dtype=float)
        self._xs0 = self._xs.copy()             # the new clutch's table, before wear
        self._thermal_on = self.params.thermal.enabled
        self._wear_on = self.params.wear.enabled
        self._heat_wear = self._thermal_on or self._wear_on
        self._s = np.zeros(dyn.N_STATE)
        self._rng = None
        self.reset()

    # --- configuration ------------------------------------------------------

    @property
    def engine_speed_setpoint(self):
        """Inverter speed set point of the ac motor [rad/s]; negative turns it in reverse."""
        return float(self._s[dyn.W_SET])

    @engine_speed_setpoint.setter
    def engine_speed_setpoint(self, value):
        lo, hi = type(self.params.drivetrain).__dataclass_fields__[
            'engine_speed'].metadata['range']
        if not (isinstance(value, (int, float)) and math.isfinite(value) and lo <= value <= hi):
            raise ParameterError('drivetrain.engine_speed', value, f'a value in [{lo}, {hi}] '
                                                                   'rad/s')
        self._s[dyn.W_SET] = float(value)

    def substeps(self, dt):
        """Return the number of internal sub-steps used for a sample of ``dt`` seconds."""
        return max(1, math.ceil(dt / self.params.simulation.max_substep - 1e-9))

    def reset(self, motor_position=None, engine_speed=None, output_speed=0.0,
              heat_wear=None):
        """
        Put the plant at rest: clutch open, engine at its set speed, output still.

        :param motor_position: motor angle [rad] (default: simulation.initial_motor_position)
        :param engine_speed: engine set point and initial speed [rad/s]
            (default: drivetrain.engine_speed)
        :param output_speed: initial transmission input shaft speed [rad/s]
        :param heat_wear: a :class:`HeatWearState` to continue from (the previous
            scenario of a series, from :meth:`heat_wear_state`); None starts from
            thermal.initial_temperature and wear.initial_shift
        :raises ParameterError: a state value that is not finite or out of its range
        """
        pr = self.params
        self._reset_heat_wear(heat_wear)
        th_m = pr.simulation.initial_motor_position if motor_position is None \
            else motor_position
        w_e = pr.drivetrain.engine_speed if engine_speed is None else engine_speed
        s = self._s
        s[:] = 0.0
        s[dyn.TH_M] = th_m
        ng = pr.kinematics.conversion_ratio
        s[dyn.TH_A] = min(max(th_m / ng, pr.plate.lower_stop), pr.plate.upper_stop)
        self.engine_speed_setpoint = w_e
        s[dyn.W_E] = w_e
        s[dyn.W_O] = output_speed
        s[dyn.X_I] = pr.drivetrain.engine_viscous * w_e
        self._rng = np.random.default_rng(pr.sensors.seed)
        self._count = self._encoder_count()
        self._last_voltage = 0.0
        self._update_outputs(pr.sensors.sample_period)

    # --- stepping -----------------------------------------------------------

    def step(self, voltage, dt=None):
        """
        Advance one sample with the given motor voltage command.

        :param voltage: amplifier voltage command [V]; saturated at the supply. A
            non-finite command is treated as 0 V (the amplifier's safe state).
        :param dt: sample period [s] (default: sensors.sample_period)
        :return: :class:`Sample` with the sensor readings and the ground truth
        """
        dt = self.params.sensors.sample_period if dt is None else dt
        if not (dt > 0.0 and math.isfinite(dt)):
            raise ParameterError('dt', dt, 'a positive, finite sample period [s]')
        v = float(voltage)
        if not math.isfinite(v):
            v = 0.0
        dyn.advance(self._s, self._p, self._xs, self._fs, v, dt, self.substeps(dt))
        if self._heat_wear:
            self._step_heat_wear(dt)
        return self._update_outputs(dt)

    # --- clutch heat and wear (off by default) ------------------------------

    def heat_wear_state(self):
        """Return the clutch's slow state, to hand to :meth:`reset` for the next scenario."""
        return HeatWearState(self._temperature, self._shift, self._series_energy)

    def friction_coefficient(self, temperature, slip_speed):
        """
        Return mu at a clutch temperature [degC] and slip speed [rad/s] (the fade law).

        mu = mu_nom (1 + a_T (T - T_ref)) (1 + a_w |slip|), clamped to
        [clutch.friction_coefficient_min, clutch.friction_coefficient_max].
        """
        th, c = self.params.thermal, self.params.clutch
        mu = (c.friction_coefficient
              * (1.0 + th.temperature_coefficient * (temperature - th.reference_temperature))
              * (1.0 + th.slip_speed_coefficient * abs(slip_speed)))
        return min(max(mu, c.friction_coefficient_min), c.friction_coefficient_max)

    def _reset_heat_wear(self, state):
        pr = self.params
        if state is None:
            state = HeatWearState(pr.thermal.initial_temperature, pr.wear.initial_shift, 0.0)
        elif not isinstance(state, HeatWearState):
            raise ParameterError('heat_wear', state, 'a HeatWearState (or None)')
        limits = (('temperature', pr.thermal, 'initial_temperature'),
                  ('kiss_point_shift', pr.wear, 'initial_shift'))
        for name, block, field_name in limits:
            value = getattr(state, name)
            lo, hi = type(block).__dataclass_fields__[field_name].metadata['range']
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value) or not lo <= value <= hi:
                raise ParameterError(f'heat_wear.{name}', value, f'a finite value in '
                                                                 f'[{lo}, {hi}]')
        energy = state.slip_energy
        if isinstance(energy, bool) or not isinstance(energy, (int, float)) \
                or not math.isfinite(energy) or energy < 0.0:
            raise ParameterError('heat_wear.slip_energy', energy, 'a finite value >= 0 J')
        self._temperature = float(state.temperature) if self._thermal_on \
            else pr.thermal.initial_temperature
        self._shift = float(state.kiss_point_shift) if self._wear_on else 0.0
        self._series_energy = float(energy)
        self._e_slip_last = 0.0                  # the kernel's E_SLIP restarts at reset
        self._mu = pr.clutch.friction_coefficient
        if self._thermal_on:
            self._mu = self.friction_coefficient(self._temperature, 0.0)
            self._p[dyn.P_G1] = self._mu * pr.clutch.radius
        if self._wear_on:
            np.add(self._xs0, self._shift, out=self._xs)

    def _step_heat_wear(self, dt):
        s = self._s
        e_slip = s.item(dyn.E_SLIP)              # Python floats: numpy scalars cost more
        heat = e_slip - self._e_slip_last        # [J] this sample, lock-up loss included
        self._e_slip_last = e_slip
        self._series_energy += heat
        if self._thermal_on:
            self._temperature = thermal_step(self._temperature, heat, dt, self.params.thermal)
            self._mu = self.friction_coefficient(self._temperature,
                                                 s.item(dyn.W_E) - s.item(dyn.W_O))
            self._p[dyn.P_G1] = self._mu * self.params.clutch.radius
        if self._wear_on and heat > 0.0:
            self._shift += self.params.wear.rate * heat
            np.add(self._xs0, self._shift, out=self._xs)

    def _encoder_count(self):
        sp = self.params.sensors
        return math.floor((self._s[dyn.TH_M] - sp.encoder_offset) * sp.encoder_resolution)

    def _update_outputs(self, dt):
        s, pr = self._s, self.params
        sp = pr.sensors
        res, offset = sp.encoder_resolution, sp.encoder_offset
        count = self._encoder_count()
        velocity = (count - self._count) / (res * dt)
        self._count = count
        d = pr.drivetrain
        t_cl = s[dyn.T_CL]
        t_in = t_cl + d.cover_inertia * s[dyn.ACC_E]
        t_out = t_cl - d.output_inertia * s[dyn.ACC_O]
        w_e, w_o = s[dyn.W_E], s[dyn.W_O]
        if sp.torque_noise > 0.0:
            t_in += self._rng.normal(0.0, sp.torque_noise)
            t_out += self._rng.normal(0.0, sp.torque_noise)
        w_e_m, w_o_m = w_e, w_o
        if sp.speed_noise > 0.0:
            w_e_m += self._rng.normal(0.0, sp.speed_noise)
            w_o_m += self._rng.normal(0.0, sp.speed_noise)
        f_n = s[dyn.F_N]
        phase = OPEN if f_n <= 0.0 else (LOCKED if s[dyn.LOCKED] > 0.5 else SLIPPING)
        time, i_m = s[dyn.TIME], s[dyn.I_M]
        # Positional arguments, in the order of the fields: built at every sample.
        sensed = Sensed(time, count, count / res + offset, velocity, i_m, w_e_m, w_o_m,
                        w_o_m / d.gear_ratio, t_in, t_out, s[dyn.T_E])
        truth = Truth(time, s[dyn.V_APPLIED], i_m, s[dyn.T_M], s[dyn.TH_M], s[dyn.W_M],
                      s[dyn.TH_A], s[dyn.W_A], self._gamma2 * s[dyn.TH_A], f_n, s[dyn.T_A], t_cl,
                      w_e - w_o, phase, bool(s[dyn.SELF_ENERGIZING] > 0.5), s[dyn.P_SLIP],
                      s[dyn.E_SLIP], w_e, s[dyn.T_E], w_o, t_cl * w_o, self._temperature,
                      self._mu, self._shift)
        self.last = Sample(sensed, truth)
        return self.last

    # --- energy bookkeeping (for analysis and tests) ------------------------

    def energies(self):
        """
        Return the accumulated energies and the stored kinetic energies [J].

        Keys: ``engine_work`` (int T_e w_e dt), ``slip`` (dissipated in the clutch),
        ``drag`` (engine viscous and inertia-disk drag), ``kinetic`` (engine and
        output side), ``electrical`` (int V_s i_m dt), ``plate_supply``
        (int w_a T_a dt, the supply rate of Lemmas 1 and 2).
        """
        s, d = self._s, self.params.drivetrain
        return {
            'engine_work': float(s[dyn.E_ENGINE]), 'slip': float(s[dyn.E_SLIP]),
            'drag': float(s[dyn.E_DRAG]),
            'kinetic': float(0.5 * d.engine_inertia * s[dyn.W_E] ** 2 +
                             0.5 * d.reflected_output_inertia * s[dyn.W_O] ** 2),
            'electrical': float(s[dyn.E_ELEC]), 'plate_supply': float(s[dyn.E_SUPPLY_A]),
        }

    def state_vector(self):
        """Return a copy of the raw state vector (see :mod:`dynamics` for the layout)."""
        return self._s.copy()
