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
    input shaft) [N*m].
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


@dataclass(slots=True)   # built at every sample: slots, not frozen (5x faster)
class Sample:
    """One plant step: the sensor readings and the ground truth."""

    sensed: Sensed
    truth: Truth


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

    def reset(self, motor_position=None, engine_speed=None, output_speed=0.0):
        """
        Put the plant at rest: clutch open, engine at its set speed, output still.

        :param motor_position: motor angle [rad] (default: simulation.initial_motor_position)
        :param engine_speed: engine set point and initial speed [rad/s]
            (default: drivetrain.engine_speed)
        :param output_speed: initial transmission input shaft speed [rad/s]
        """
        pr = self.params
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
        return self._update_outputs(dt)

    def _encoder_count(self):
        sp = self.params.sensors
        return math.floor((self._s[dyn.TH_M] - sp.encoder_offset) * sp.encoder_resolution)

    def _update_outputs(self, dt):
        s, pr = self._s, self.params
        sp = pr.sensors
        res, offset = sp.encoder_resolution, sp.encoder_offset
        count = math.floor((s[dyn.TH_M] - offset) * res)      # as _encoder_count()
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
                        w_o_m / d.gear_ratio, t_in, t_out)
        truth = Truth(time, s[dyn.V_APPLIED], i_m, s[dyn.T_M], s[dyn.TH_M], s[dyn.W_M],
                      s[dyn.TH_A], s[dyn.W_A], self._gamma2 * s[dyn.TH_A], f_n, s[dyn.T_A], t_cl,
                      w_e - w_o, phase, bool(s[dyn.SELF_ENERGIZING] > 0.5), s[dyn.P_SLIP],
                      s[dyn.E_SLIP], w_e, s[dyn.T_E], w_o, t_cl * w_o)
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
