# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Engagement as a production TCU does it: fast fill, contact transition, torque phase, adaptation.

The paper engages by position alone (a 5 s approach to a fixed kiss point, then a
stroke); this module is the supervisor's ``tcu.mode: torque`` (ROS-free; the
:class:`~clutch_actuator.core.supervisor.Supervisor` runs it):

* **Fast fill**: a quintic from home to ``fill_margin`` short of the *learnt* kiss
  point in ``fill_time``, ending at the contact speed (not at rest, so no time is
  lost stopping). The binding limit is the supply voltage against the back-EMF: the
  quintic's peak speed 1.875 d / T must stay below ``speed_margin`` times the
  no-load speed U / k_e (48 rad/s on the defaults); :func:`check_fill` refuses a
  fill that does not.
* **Contact transition**: the last ``fill_margin`` at a constant speed, the torque
  ramp's own initial stroke speed (at most ``contact_speed``), so that the contact
  finds the motor at a bounded, steady speed and the target's velocity is
  continuous when the torque phase takes over at the learnt kiss point.
* **Torque phase**: a clutch-torque profile (:class:`TorqueProfile`: the torque
  rate rises from that contact rate to its cruise rate and falls to 0 over
  ``blend_time``, reaching the target at the commanded time) turned into a motor
  position through the learnt characteristic (:class:`TorqueMap`:
  T_c = mu R_c F_n(x_p), eqs (11), (14); x_p = gamma_2 theta_a (13); motor travel
  N_g (theta_a + T_a / k_a) with T_a = (gamma_2 - gamma_1) F_n, eqs (9), (15)) at the
  estimated mu, corrected by an integral of the torque error against the clutch
  torque estimate (engine torque and input-shaft speed: T_c = T_e - b_e w_e - J_e
  dw_e/dt, :class:`~clutch_actuator.core.estimators.ClutchTorqueEstimator`; the
  rig's torque sensor with ``torque_source: sensor``).
* **Adaptation** (:class:`Adaptation`): the contact is detected at every engagement
  from the motor effort and the encoder
  (:class:`~clutch_actuator.core.estimators.ContactDetector`), mu from the torque
  estimate against F_n(x_p)
  (:class:`~clutch_actuator.core.estimators.FrictionEstimator`); the learnt kiss
  point follows the detections through a first-order filter (``kiss_gain`` per
  engagement). The state lives in a
  :class:`~clutch_actuator.core.adaptation.LearntState` the supervisor node keeps in
  a file.
"""

from bisect import bisect_right
from dataclasses import dataclass, replace
import math

from .adaptation import check as check_learnt, defaults as learnt_defaults, LearntState
from .errors import ParameterError
from .estimators import ClutchTorqueEstimator, ContactDetector, FrictionEstimator
from .params import check_ranges
from .trajectory import quintic_coefficients

MODES = ('position', 'torque')
"""``tcu.mode``: the paper's position-only engagement, or the TCU's torque-controlled one."""

TORQUE_SOURCES = ('engine', 'sensor')
"""``tcu.torque_source``: the engine-based clutch torque estimate, or the rig's sensor."""


@dataclass(frozen=True)
class TcuConfig:
    """
    Settings of the TCU engagement (``tcu.*`` parameters of the supervisor).

    ``mode``: ``position`` (the paper's, the default) or ``torque``.
    ``adaptation``: learn the kiss point and mu at every engagement (torque mode).
    ``torque_source``: ``engine`` (T_e - J_e dw_e/dt, what a car has) or ``sensor``
    (the rig's output-shaft torque sensor, a reference).
    ``fill_time`` [s]: home to ``fill_margin`` before the learnt kiss point (0.05-2;
    0.15 s: a peak speed of 25 rad/s over the default 2 rad, half the 48 rad/s no-load
    speed; the tracking error the paper's controller leaves after the fill's deceleration,
    not the motor, is what binds, see the README). ``fill_margin`` [rad]: where the fill
    ends, before the learnt kiss point (0.05-3; 1 rad, 1.1 mm of stroke: about 0.27 s
    at the contact speed, in which the fill's tracking error settles and the contact
    detector learns the free-motion effort; 0.5 rad raises the contact spike to 0.043
    rad). ``contact_speed`` [rad/s]: the largest speed through the kiss
    point (0.1-40; 4 rad/s). ``blend_time`` [s]: the torque rate changes from the
    contact rate to the cruise rate and back to 0 over this (0.005-1; 0.05 s).
    ``torque_gain`` [1/s]: integral gain of the torque correction (0-100; 5/s: a
    0.2 s time constant, slower than the 5 ms estimator, faster than the torque
    ramp). ``trim_limit`` [-]: the correction is at most this share of the target
    torque (0-2; 0.5). ``kiss_gain`` [-]: share of a detection's difference the learnt
    kiss point takes (0-1; 0.5). ``speed_margin`` [-]: share of the no-load speed a
    planned stroke may use, and share of the stall torque a target may need to be held
    (:func:`holding_capacity`) (0.1-1; 0.8). ``release_time`` [s]: clamp to home on
    DISENGAGE in torque mode (0.05-10; 0.15 s, a gearshift's release).
    ``kiss_step_limit`` [rad]: the learnt kiss point moves at most this far per engagement
    (0-2; 0.1 rad, 14 counts: wear moves it about 0.005 rad per launch, while one
    detection on a loaded machine in real time was 0.6 rad off; a real jump, a new clutch,
    is followed in a few engagements).
    """

    mode: str = 'position'
    adaptation: bool = True
    torque_source: str = 'engine'
    fill_time: float = 0.15
    fill_margin: float = 1.0
    contact_speed: float = 4.0
    blend_time: float = 0.05
    torque_gain: float = 5.0
    trim_limit: float = 0.5
    kiss_gain: float = 0.5
    speed_margin: float = 0.8
    release_time: float = 0.15
    kiss_step_limit: float = 0.1

    CHOICES = {'mode': MODES, 'torque_source': TORQUE_SOURCES, 'adaptation': (False, True)}
    RANGES = {
        'fill_time': (0.05, 2.0, 's'), 'fill_margin': (0.05, 3.0, 'rad'),
        'contact_speed': (0.1, 40.0, 'rad/s'), 'blend_time': (0.005, 1.0, 's'),
        'torque_gain': (0.0, 100.0, '1/s'), 'trim_limit': (0.0, 2.0, '-'),
        'kiss_gain': (0.0, 1.0, '-'), 'speed_margin': (0.1, 1.0, '-'),
        'release_time': (0.05, 10.0, 's'), 'kiss_step_limit': (0.0, 2.0, 'rad'),
    }
    UNITS = {'mode': '-', 'adaptation': '-', 'torque_source': '-'}

    def __post_init__(self):
        for name, choices in self.CHOICES.items():
            value = getattr(self, name)
            if type(value) is not type(choices[0]) or value not in choices:
                raise ParameterError('tcu.' + name, value,
                                     'one of ' + ', '.join(str(c).lower() for c in choices))
        check_ranges(self, self.RANGES, 'tcu.')

    @property
    def torque_mode(self):
        """Whether the engagement is the TCU's torque-controlled one."""
        return self.mode == 'torque'


class TorqueMap:
    """
    Motor travel past the kiss point for a clutch torque, at a friction coefficient.

    F_n = T_c / (mu R_c) (11, 14), x_p from the normal-force table (Fig. 14),
    travel = N_g (x_p / gamma_2 + (gamma_2 - mu R_c) F_n / k_a) (9, 13, 15). Plain
    floats: it runs at every sample.
    """

    def __init__(self, params):
        """:param params: the TCU's :class:`~clutch_actuator.core.params.ModelParams`."""
        c = params.clutch
        self._xs = [float(x) for x in c.stroke_points]
        self._fs = [float(f) for f in c.normal_force_points]
        self.radius = c.radius
        self.gamma2 = params.gamma2
        self.ng = params.kinematics.conversion_ratio
        self.ka = params.kinematics.link_stiffness

    def capacity(self, mu):
        """Return the clutch torque at the table's last point [N*m]."""
        return mu * self.radius * self._fs[-1]

    def travel(self, torque, mu):
        """Return (travel [rad], d travel / d torque [rad/(N*m)]) for a clutch torque."""
        force = max(torque, 0.0) / (mu * self.radius)
        fs, xs = self._fs, self._xs
        i = min(max(bisect_right(fs, force), 1), len(fs) - 1)
        dx_df = (xs[i] - xs[i - 1]) / (fs[i] - fs[i - 1])
        stroke = xs[i - 1] + dx_df * (force - fs[i - 1])
        load = (self.gamma2 - mu * self.radius) / self.ka
        travel = self.ng * (stroke / self.gamma2 + load * force)
        slope = self.ng * (dx_df / self.gamma2 + load) / (mu * self.radius)
        return travel, (slope if torque > 0.0 else self.initial_slope(mu))

    def initial_slope(self, mu):
        """Return d travel / d torque at the kiss point [rad/(N*m)]."""
        dx_df = (self._xs[1] - self._xs[0]) / (self._fs[1] - self._fs[0])
        load = (self.gamma2 - mu * self.radius) / self.ka
        return self.ng * (dx_df / self.gamma2 + load) / (mu * self.radius)


class TorqueProfile:
    """
    A clutch-torque ramp from ``start`` to ``target`` in ``duration``, with blended rates.

    The rate goes linearly from ``start_rate`` to the cruise rate over ``blend`` and
    from the cruise rate to 0 over the last ``blend``: continuous rate (so a
    continuous stroke speed through the map), the target reached at ``t0 +
    duration``. The cruise rate r solves target - start = start_rate b / 2 +
    r (duration - b).
    """

    def __init__(self, t0, duration, start, target, start_rate, blend):
        """Plan the profile (times [s], torques [N*m], rates [N*m/s])."""
        self.t0, self.duration = float(t0), float(duration)
        self.start, self.target = float(start), float(target)
        self.blend = b = min(float(blend), 0.4 * self.duration)
        self.start_rate = float(start_rate)
        self.rate = (self.target - self.start - self.start_rate * b / 2.0) / (self.duration - b)

    @property
    def t_end(self):
        """Time the target is reached [s]."""
        return self.t0 + self.duration

    def sample(self, t):
        """Return (torque, rate, rate of the rate) at ``t``."""
        x = t - self.t0
        b, r0, r = self.blend, self.start_rate, self.rate
        if not x > 0.0:
            return self.start, r0, 0.0
        if x >= self.duration:
            return self.target, 0.0, 0.0
        if x < b:
            k = (r - r0) / b
            return self.start + r0 * x + 0.5 * k * x * x, r0 + k * x, k
        first = self.start + 0.5 * (r0 + r) * b
        if x < self.duration - b:
            return first + r * (x - b), r, 0.0
        y = self.duration - x                           # time left, within the last blend
        return self.target - 0.5 * r * y * y / b, r * y / b, -r / b

    def peak_rate(self):
        """Return the largest torque rate of the profile [N*m/s]."""
        return max(abs(self.start_rate), abs(self.rate))


class FillTrajectory:
    """
    The fill and the contact transition: a quintic to ``(p1, speed)``, then constant speed.

    After ``t_fill`` the target moves on at ``speed`` up to ``limit`` (where the
    search for the contact ends) and holds there.
    """

    def __init__(self, t0, duration, p0, v0, a0, p1, speed, limit):
        """Plan it (times [s], positions [rad], speeds [rad/s])."""
        self.t0, self.t_fill = float(t0), float(t0) + float(duration)
        self.p1, self.speed, self.limit = float(p1), float(speed), float(limit)
        self._start = (p0, v0, a0)
        self._c = quintic_coefficients(duration, p0, v0, a0, p1, speed, 0.0)
        self.t_end = self.t_fill + max(self.limit - self.p1, 0.0) / self.speed

    def sample(self, t):
        """Return (position, velocity, acceleration) at ``t``."""
        if not t > self.t0:
            return self._start
        if t < self.t_fill:
            c0, c1, c2, c3, c4, c5 = self._c
            x = t - self.t0
            return (c0 + x * (c1 + x * (c2 + x * (c3 + x * (c4 + x * c5)))),
                    c1 + x * (2 * c2 + x * (3 * c3 + x * (4 * c4 + x * 5 * c5))),
                    2 * c2 + x * (6 * c3 + x * (12 * c4 + x * 20 * c5)))
        if t >= self.t_end:
            return self.limit, 0.0, 0.0
        return self.p1 + self.speed * (t - self.t_fill), self.speed, 0.0

    def time_at(self, position):
        """Return when the constant-speed part passes ``position`` [s]."""
        return self.t_fill + (position - self.p1) / self.speed


class TorquePhase:
    """
    The torque phase as a motor position target: kiss + travel(T* + trim, mu).

    ``trim`` (the torque correction [N*m]) is set by the supervisor at every sample;
    the velocity and acceleration follow the profile through the map's slope.
    """

    def __init__(self, profile, kiss, mu, torque_map):
        """Build it on a :class:`TorqueProfile`, the kiss point [rad] and mu."""
        self.profile, self.kiss, self.mu, self.map = profile, float(kiss), float(mu), torque_map
        self.trim = 0.0
        self.t0 = profile.t0

    @property
    def t_end(self):
        """Time the profile reaches its target [s]."""
        return self.profile.t_end

    def torque_target(self, t):
        """Return the profile's clutch torque at ``t`` [N*m]."""
        return self.profile.sample(t)[0]

    def sample(self, t):
        """Return (position, velocity, acceleration) at ``t``."""
        torque, rate, accel = self.profile.sample(t)
        travel, slope = self.map.travel(torque + self.trim, self.mu)
        return self.kiss + travel, slope * rate, slope * accel


def check_fill(params, config, home_offset):
    """
    Return why the fill cannot be delivered ('' when it can).

    The quintic from home to the fill end, ending at the contact speed, peaks near
    1.875 d / T + the end speed's share; that must stay below ``speed_margin`` U / k_e.
    """
    limit = max_stroke_speed(params, config)
    distance = max(home_offset - config.fill_margin, 0.0)
    peak = _fill_peak_speed(distance, config.fill_time, config.contact_speed)
    if peak > limit:
        return (f'tcu.fill_time {config.fill_time:g} s: the fill of {distance:g} rad peaks at '
                f'{peak:.1f} rad/s, above {limit:.1f} rad/s (tcu.speed_margin '
                f'{config.speed_margin:g} of the no-load speed U/k_e = '
                f'{limit / config.speed_margin:.1f} rad/s)')
    return ''


def _fill_peak_speed(distance, duration, end_speed):
    """Return the peak speed of the quintic from rest over ``distance`` to ``end_speed``."""
    if duration <= 0.0:
        return math.inf
    c = quintic_coefficients(duration, 0.0, 0.0, 0.0, distance, end_speed, 0.0)
    n = 64
    return max(abs(c[1] + x * (2 * c[2] + x * (3 * c[3] + x * (4 * c[4] + x * 5 * c[5]))))
               for x in (duration * k / n for k in range(n + 1)))


def holding_capacity(params, config, mu, reverse):
    """
    Return the clutch torque the motor can hold while slipping [N*m].

    The link load while slipping is T_a = (gamma_2 -+ gamma_1) F_n (eq. (15): minus
    forward, self-energizing; plus in reverse, de-energizing) and the motor carries
    T_a / N_g; with ``speed_margin`` of the stall torque k_t U / R (or of k_t times the
    current limit, when set), less the Coulomb friction, F_n <= N_g tau / (gamma_2 -+
    gamma_1), T_c = mu R_c F_n. Forward this is above the table's capacity on the
    defaults (293 N*m at mu 0.38); in reverse 40 N*m at the full stall torque.
    """
    m = params.motor
    current = m.supply_voltage / m.resistance
    if m.current_limit > 0.0:
        current = min(current, m.current_limit)
    torque = config.speed_margin * m.torque_constant * current - m.friction.coulomb_pos
    gamma1 = mu * params.clutch.radius
    load = params.gamma2 + (gamma1 if reverse else -gamma1)
    if load <= 0.0:
        return math.inf                 # self-locking: the friction holds it closed
    return gamma1 * params.kinematics.conversion_ratio * max(torque, 0.0) / load


def max_stroke_speed(params, config):
    """Return the largest motor speed a planned stroke may use [rad/s]."""
    m = params.motor
    return config.speed_margin * m.supply_voltage / m.back_emf_constant


class Adaptation:
    """
    The TCU's estimators and learnt state for one supervisor (torque mode).

    Per engagement: :meth:`begin` at the LAUNCH (the detector re-armed),
    :meth:`step` at every sample, :meth:`finish` when the engagement ends (ENGAGED,
    a release, a fault); ``finish`` folds the detected kiss point and the
    engagement's mu into :attr:`learnt` when ``adaptation`` is on.
    """

    def __init__(self, params, sup_config, tcu, learnt=None, dt=None):
        """
        Build the estimators.

        :param params: the TCU's :class:`ModelParams` (nominal mu, engine inertia, table)
        :param sup_config: :class:`SupervisorConfig` (the nominal kiss point, the window)
        :param tcu: :class:`TcuConfig`
        :param learnt: the :class:`LearntState` to start from (a loaded file), or None
        :raises ParameterError: ``learnt`` outside the parameter ranges
        """
        self.params, self.sup_config, self.tcu = params, sup_config, tcu
        self.dt = params.sensors.sample_period if dt is None else dt
        start = learnt if learnt is not None else learnt_defaults(params, sup_config)
        why = check_learnt(start, params, sup_config)
        if why:
            raise ParameterError('learnt state', start, f'within the parameter ranges ({why})')
        self.learnt = start
        self.changes = 0                # how often learnt changed (the node saves on change)
        self.torque = ClutchTorqueEstimator(params.drivetrain.engine_inertia, self.dt)
        self.detector = ContactDetector(self.dt)
        self.friction = FrictionEstimator(params, self.dt, mu=start.friction_coefficient)
        self.active = False
        self.detected_kiss = None       # set when the contact is placed: mu collected from then
        self.estimate = 0.0

    def forget(self):
        """Go back to the calibration (the nominal kiss point and mu)."""
        self.learnt = learnt_defaults(self.params, self.sup_config)
        self.friction = FrictionEstimator(self.params, self.dt)
        self.changes += 1

    def begin(self):
        """Start an engagement: re-arm the contact detector and the mu collection."""
        self.detector.reset()
        self.active = True
        self.detected_kiss = None

    def torque_estimate(self, meas):
        """Update and return the clutch torque estimate of this sample [N*m]."""
        if self.tcu.torque_source == 'engine':
            self.estimate = self.torque.step(meas.engine_torque, meas.input_speed)
        else:
            self.estimate = max(abs(meas.input_torque), abs(meas.output_torque))
        return self.estimate

    def step(self, meas, learn, slip):
        """
        Take one sample of an engagement.

        :param meas: the supervisor's :class:`Measurement` (``motor_effort`` = k_t i_m)
        :param learn: the motor is in constant-speed free motion (the contact transition
            before the learnt kiss point less a guard)
        :param slip: input minus output shaft speed [rad/s]
        :return: True once the contact has been placed
        """
        if not self.active:
            return False
        placed = self.detector.step(meas.motor_position, meas.motor_effort, learn)
        if placed and self.detected_kiss is None:
            self.detected_kiss = self.detector.kiss_position
            level = self.detector.free_level or 0.0
            self.friction.begin_engagement(self.detected_kiss, level)
        if self.detected_kiss is not None:
            self.friction.step(self.estimate, meas.motor_position, meas.motor_effort, slip)
        return placed

    @property
    def contact_flagged(self):
        """Whether the detector has confirmed the contact in this engagement."""
        return self.detector.detected

    def finish(self, learn=True):
        """
        End the engagement; update the learnt state when adapting; return it.

        :param learn: False for an engagement that ended in a fault or was cut short by
            a PREFILL or a new LAUNCH: nothing is learnt from it
        """
        if not self.active:
            return self.learnt
        self.active = False
        if self.detected_kiss is None:
            return self.learnt          # no contact placed, nothing measured (e.g. the fill)
        mu = self.friction.end_engagement()
        if not (self.tcu.adaptation and learn):
            return self.learnt
        kiss, limit = self.learnt.kiss_position, self.tcu.kiss_step_limit
        kiss += min(max(self.tcu.kiss_gain * (self.detected_kiss - kiss), -limit), limit)
        new = replace(self.learnt, kiss_position=float(kiss), friction_coefficient=float(mu),
                      engagements=self.learnt.engagements + 1)
        if check_learnt(new, self.params, self.sup_config):
            return self.learnt          # outside the ranges: a wrong detection, not learnt
        self.learnt = new
        self.changes += 1
        return self.learnt


__all__ = ['Adaptation', 'check_fill', 'FillTrajectory', 'holding_capacity', 'LearntState',
           'max_stroke_speed', 'MODES', 'TcuConfig', 'TORQUE_SOURCES', 'TorqueMap',
           'TorquePhase', 'TorqueProfile']
