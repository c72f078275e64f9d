# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Integral sliding-mode position controller of the motor, eqs (28)-(35).

Tracking error e_m = theta_md - theta_m; sliding surface (30)

    z = de_m/dt + K_P e_m + K_I int e_m dt

and control law (32) with sgn replaced by sat(z / Phi), eq. (35):

    V_s = K_v z + P1_bar (theta''_md + K_P de_m/dt + K_I e_m)
          + (P2_bar |theta'_m| + P3_bar + P4_bar) sat(z / Phi)

Choices, stated as model-notes asks:

* **P1 term**: the printed form of (32), P1_bar (theta''_md + K_P de + K_I e), a
  feedforward with the *upper bound* P1_bar; it cancels the P1 term of (31)
  exactly only when P1 = P1_bar (the proof (34) treats it as a bound).
* **P2 term**: P2_bar theta'_m sgn(theta'_m z) = P2_bar |theta'_m| sgn(z), and
  then sgn -> sat(z / Phi).
* **P4 bound** is a bounding *function* of the measured position (Assumption 3
  with the bound evaluated where the actuator is): P4 = R_m/(k_t N_g) F_n
  (gamma_2 - gamma_1) (sign of the errata: the load is T_a = T_fa + (gamma_2 -
  gamma_1) F_n), bounded with gamma_1 = gamma_1min and the normal-force table
  at the measured stroke. A constant bound over the whole stroke (F_n up to
  ~10 kN) would be a high gain in free motion. Reverse slip (de-energizing) is
  outside this bound on purpose: the paper's reverse test saturates (Fig. 17).
* P1..P3 as in (31): P1 = J_m R_m/k_t, P2 = R_m/k_t (k_t k_m/R_m + b_m + b_a/N_g^2),
  P3 = R_m/k_t T_fm + R_m/(k_t N_g) T_fa (T_fna of the paper is T_fa), each
  bound = (1 + margin) x its largest value for the parameter set.
* Velocity: the encoder difference (from the sensor message) through an
  optional first-order low-pass filter of time constant ``velocity_filter``
  (0 disables it); the measured sample period is used in every update.
* Voltage saturated at the supply; anti-windup by conditional integration (the
  integral is frozen while the output is saturated in the direction of e_m).
* Stale or non-finite measurements, a measurement stamped further ahead of the
  clock than the stale timeout, or a non-finite target: 0 V and a reason.
* Inputs are untrusted: a measurement or target beyond the plausibility limits
  (:data:`POSITION_LIMIT`, :data:`VELOCITY_LIMIT`, :data:`ACCELERATION_LIMIT`,
  orders of magnitude beyond any state of the actuator, whose stroke is a few
  rad and whose no-load speed is about 50 rad/s) is treated like a non-finite
  one. Within them no product of the law can overflow, but the result is
  checked as well (style: check what goes out): a non-finite surface, integral,
  filter state or voltage gives 0 V with the reason. Every 0 V output forgets
  the integral and the filter, so the next sane sample is handled as by a
  fresh controller.
* A gap between updates longer than :data:`PERIOD_LIMIT` is a jump of the
  clock, not a control period: the integral and the filter restart and that
  update integrates over the nominal sample period (the measured period is
  still reported).
"""

from dataclasses import dataclass
import math

import numpy as np

from .params import check_ranges, ModelParams

# Plausibility limits of the law's inputs (measurement and target alike).
POSITION_LIMIT = 1e3          # |theta_m|, |theta_md| [rad]
VELOCITY_LIMIT = 1e4          # |theta'_m|, |theta'_md| [rad/s]
ACCELERATION_LIMIT = 1e6      # |theta''_md| [rad/s^2]
PERIOD_LIMIT = 1.0            # longer gaps between updates restart the law [s]


def sat(x):
    """Saturation function of eq. (35): x inside [-1, 1], sgn(x) outside."""
    return -1.0 if x < -1.0 else (1.0 if x > 1.0 else x)


@dataclass(frozen=True)
class ControllerGains:
    """Design parameters of the sliding-mode law; ranges are enforced on construction."""

    k_p: float = 50.0             # K_P [1/s], eq. (30)
    k_i: float = 600.0            # K_I [1/s^2], eq. (30): error poles s^2 + K_P s + K_I
    k_v: float = 0.3              # K_v [V*s/rad], eq. (32)
    boundary_layer: float = 20.0  # Phi [rad/s], eq. (35): above the velocity quantization
    margin_inertia: float = 0.2   # P1_bar = (1 + margin) P1
    margin_viscous: float = 0.2   # P2_bar = (1 + margin) P2
    margin_friction: float = 0.2  # P3_bar = (1 + margin) P3
    margin_load: float = 0.2      # P4_bar = (1 + margin) P4(theta_m)
    # Low-pass time constant on the differenced velocity [s]: one count per sample
    # is 6.9 rad/s at 145 count/rad and 1 kHz.
    velocity_filter: float = 0.006
    stale_timeout: float = 0.01   # measurement older than this -> 0 V [s] (10 samples)

    RANGES = {
        'k_p': (0.0, 1e4, '1/s'), 'k_i': (0.0, 1e6, '1/s^2'), 'k_v': (0.0, 100.0, 'V*s/rad'),
        'boundary_layer': (1e-6, 1e4, 'rad/s'), 'margin_inertia': (0.0, 10.0, '-'),
        'margin_viscous': (0.0, 10.0, '-'), 'margin_friction': (0.0, 10.0, '-'),
        'margin_load': (0.0, 10.0, '-'), 'velocity_filter': (0.0, 1.0, 's'),
        'stale_timeout': (1e-4, 10.0, 's'),
    }

    def __post_init__(self):
        check_ranges(self, self.RANGES, 'controller.')


@dataclass(frozen=True)
class Bounds:
    """The bounds P1_bar..P3_bar of Assumption 3 and the data of the P4_bar function."""

    p1: float          # [V*s^2/rad]
    p2: float          # [V*s/rad]
    p3: float          # [V]
    p4_gain: float     # R_m/(k_t N_g) (gamma_2 - gamma_1min) (1 + margin) [V/N]
    kiss_position: float
    ng_over_gamma2: float  # motor rad per m of stroke
    stroke_points: tuple
    force_points: tuple

    def p4(self, motor_position):
        """Return P4_bar at a measured motor position [V] (0 before the kiss point)."""
        x_p = (motor_position - self.kiss_position) / self.ng_over_gamma2
        if x_p <= 0.0:
            return 0.0
        xs, fs = self.stroke_points, self.force_points
        f_n = float(np.interp(x_p, xs, fs)) if x_p <= xs[-1] else \
            fs[-1] + (fs[-1] - fs[-2]) * (x_p - xs[-1]) / (xs[-1] - xs[-2])
        return self.p4_gain * f_n


def bounds_from_params(params, gains):
    """
    Derive P1_bar..P4_bar of Assumption 3 from a parameter set and the margins.

    :param params: :class:`ModelParams` (the controller's model of the plant)
    :param gains: :class:`ControllerGains` with the uncertainty margins
    """
    m, pl, k = params.motor, params.plate, params.kinematics
    ng = k.conversion_ratio
    r_kt = m.resistance / m.torque_constant
    p1 = m.inertia * r_kt
    p2 = r_kt * (m.torque_constant * m.back_emf_constant / m.resistance + m.friction.viscous +
                 pl.friction.viscous / ng ** 2)
    t_fm = max(m.friction.breakaway, m.friction.coulomb_pos, -m.friction.coulomb_neg)
    t_fa = max(pl.friction.breakaway, pl.friction.coulomb_pos, -pl.friction.coulomb_neg)
    p3 = r_kt * t_fm + r_kt / ng * t_fa
    gamma1_min = params.clutch.friction_coefficient_min * params.clutch.radius
    p4_gain = r_kt / ng * max(params.gamma2 - gamma1_min, 0.0)
    return Bounds(p1=(1 + gains.margin_inertia) * p1, p2=(1 + gains.margin_viscous) * p2,
                  p3=(1 + gains.margin_friction) * p3,
                  p4_gain=(1 + gains.margin_load) * p4_gain,
                  kiss_position=0.0, ng_over_gamma2=ng / params.gamma2,
                  stroke_points=tuple(params.clutch.stroke_points),
                  force_points=tuple(params.clutch.normal_force_points))


@dataclass(slots=True)   # built at every sample: slots, not frozen (5x faster)
class ControlOutput:
    """One controller update: the command and the quantities of ControllerState."""

    voltage: float
    saturated: bool
    reference: float
    position: float
    error: float
    sliding_surface: float
    period: float
    fault: str          # '' when the output is the control law, else why it is 0 V


class SlidingModeController:
    """
    The integral sliding-mode law (30)-(35) with an explicit ``step``.

    >>> ctl = SlidingModeController(ModelParams())
    >>> out = ctl.step(t=0.001, position=-3.0, velocity=0.0, measured_at=0.001,
    ...                target=(-2.9, 0.0, 0.0))
    """

    def __init__(self, params=None, gains=None):
        """
        Build the controller.

        :param params: :class:`ModelParams` the bounds are derived from
        :param gains: :class:`ControllerGains` (default gains if None)
        """
        self.params = params if params is not None else ModelParams()
        self.gains = gains if gains is not None else ControllerGains()
        self.bounds = bounds_from_params(self.params, self.gains)
        self.v_max = self.params.motor.supply_voltage
        self.reset()

    def reset(self):
        """Forget the integral, the filter and the last update time."""
        self.integral = 0.0
        self.velocity = None
        self.last_time = None
        self.last = None

    def safe(self, reason, period, reference=math.nan, position=math.nan):
        """
        Return the safe output (0 V) with its reason, forgetting integral and filter.

        :param reason: why the output is 0 V
        :param period: sample period to report [s]
        """
        self.integral = 0.0
        self.velocity = None
        self.last = ControlOutput(0.0, False, reference, position, math.nan, math.nan, period,
                                  reason)
        return self.last

    def step(self, t, position, velocity, measured_at, target, lookahead=0.0):
        """
        Compute the motor voltage for one sample.

        :param t: time of this update [s] (the node's clock; sim time in lockstep)
        :param position: measured motor position theta_m [rad] (encoder)
        :param velocity: measured motor velocity [rad/s] (difference of counts)
        :param measured_at: time stamp of the measurement [s]
        :param target: (theta_md, d theta_md/dt, d2 theta_md/dt2) [rad, rad/s, rad/s^2],
            or None if no target has been received
        :param lookahead: time to the next check [s]: 0 V already when the measurement
            will be older than the stale timeout by then (a watchdog ticking every
            ``lookahead`` so gives 0 V within the timeout, not up to a tick after it)
        :return: :class:`ControlOutput`
        """
        g, b = self.gains, self.bounds
        if not math.isfinite(t):
            return self.safe('non-finite update time', self.params.sensors.sample_period)
        period = (t - self.last_time) if self.last_time is not None else \
            self.params.sensors.sample_period
        if not (period > 0.0 and math.isfinite(period)):
            period = self.params.sensors.sample_period
        self.last_time = t
        if target is None:
            return self.safe('no position target received', period)
        ref, ref_v, ref_a = target
        if not (math.isfinite(ref) and math.isfinite(ref_v) and math.isfinite(ref_a)):
            return self.safe('non-finite position target', period)
        if not (math.isfinite(position) and math.isfinite(velocity)
                and math.isfinite(measured_at)):
            return self.safe('non-finite measurement', period, ref)
        age = t - measured_at
        if age + lookahead > g.stale_timeout:
            return self.safe(f'stale joint_states: {age * 1e3:.1f} ms old (timeout '
                             f'{g.stale_timeout * 1e3:.1f} ms)', period, ref, position)
        if age < -g.stale_timeout:
            # A stamp ahead of the clock would never go stale: the watchdog must not
            # be blind to a plant that dies after sending it.
            return self.safe(f'joint_states stamped {-age * 1e3:.1f} ms in the future (more '
                             f'than the stale timeout {g.stale_timeout * 1e3:.1f} ms)',
                             period, ref, position)
        implausible = implausible_input(position, velocity, target)
        if implausible:
            return self.safe(implausible, period, ref, position)
        dt = period
        if period > PERIOD_LIMIT:
            self.integral, self.velocity = 0.0, None
            dt = self.params.sensors.sample_period
        if self.velocity is None or g.velocity_filter <= 0.0:
            self.velocity = velocity
        else:
            self.velocity += dt / (g.velocity_filter + dt) * (velocity - self.velocity)
        w = self.velocity
        e = ref - position
        de = ref_v - w
        integral = self.integral + e * dt
        z = de + g.k_p * e + g.k_i * integral
        v = (g.k_v * z + b.p1 * (ref_a + g.k_p * de + g.k_i * e)
             + (b.p2 * abs(w) + b.p3 + b.p4(position)) * sat(z / g.boundary_layer))
        if not (math.isfinite(v) and math.isfinite(z) and math.isfinite(integral)
                and math.isfinite(w)):
            return self.safe(f'control law result not finite (V = {v!r}, z = {z!r}); '
                             f'integral and filter reset', period, ref, position)
        saturated = abs(v) > self.v_max
        if saturated:
            v = math.copysign(self.v_max, v)
        if not saturated or e * v < 0.0:
            # Conditional integration: no windup while saturated toward the error.
            self.integral = integral
        self.last = ControlOutput(v, saturated, ref, position, e, z, period, '')
        return self.last

    def cycle(self, t, position, velocity, measured_at, reference, period, lookahead=0.0):
        """
        Run one update as the node does: the supervisor's motor_off, the law, the last check.

        :param reference: (t, (p, v, a), motor_off) from the target book, or None
        :param period: the node's sample period, reported with a safe output [s]
        :return: :class:`ControlOutput` whose voltage is finite and within the supply
        """
        target = reference[1] if reference is not None else None
        if reference is not None and reference[2]:
            self.reset()
            out = self.safe('motor off (supervisor safe state)', period, target[0], position)
        else:
            out = self.step(t, position, velocity, measured_at, target, lookahead)
        return self.checked(out)

    def checked(self, out):
        """Return ``out``, or 0 V with the reason if its voltage is not finite or too large."""
        if math.isfinite(out.voltage) and abs(out.voltage) <= self.v_max:
            return out
        # The last check before the motor: whatever happened in the law, 0 V goes out.
        self.reset()
        return self.safe(f'law output {out.voltage!r} V not finite or beyond the supply; '
                         f'law state reset', out.period, out.reference, out.position)


def implausible_input(position, velocity, target):
    """
    Return why finite inputs lie beyond the plausibility limits, or '' if they do not.

    :param position: measured motor position [rad]
    :param velocity: measured motor velocity [rad/s]
    :param target: (theta_md, d theta_md/dt, d2 theta_md/dt2) [rad, rad/s, rad/s^2]
    """
    checks = (('measurement: position', position, POSITION_LIMIT, 'rad'),
              ('measurement: velocity', velocity, VELOCITY_LIMIT, 'rad/s'),
              ('position target: position', target[0], POSITION_LIMIT, 'rad'),
              ('position target: velocity', target[1], VELOCITY_LIMIT, 'rad/s'),
              ('position target: acceleration', target[2], ACCELERATION_LIMIT, 'rad/s^2'))
    for what, value, limit, unit in checks:
        if not abs(value) <= limit:
            return f'implausible {what} {value:.6g} {unit} beyond +-{limit:g} {unit}'
    return ''
