# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The TCU's estimators, built only from what a car has (ROS-free; not yet used by the supervisor).

* :class:`ClutchTorqueEstimator`: the clutch torque from the ECU's engine torque and the
  input-shaft speed, T_c = T_e - b_e w_e - J_e dw_e/dt (the engine's equation of motion,
  :mod:`dynamics`), low-passed as one signal so that the torque and the derivative keep
  the same phase.
* :class:`ContactDetector`: the contact (kiss point) from the motor current and the
  encoder: the actuator load rises at contact; the rise is fitted as a line in the motor
  position and the onset is where that line leaves the free-motion level.
* :class:`FrictionEstimator`: mu from the torque estimate against the clutch's normal-force
  table at the stroke the encoder gives, per engagement by least squares, across
  engagements by exponential forgetting.

Each ``step`` takes and returns plain floats (1 kHz in the supervisor: no numpy per
sample). Each class takes a frozen settings dataclass whose ``RANGES`` give the unit and
the allowed range of every value, as :class:`~clutch_actuator.core.supervisor.SupervisorConfig`.
"""

from bisect import bisect_right
from dataclasses import dataclass
import math

from .errors import ParameterError
from .params import check_ranges


def _low_pass_gain(time_constant, dt):
    """Return the gain a of y += a (u - y), the exact discrete first-order lag for ``dt``."""
    return 1.0 - math.exp(-dt / time_constant) if time_constant > 0.0 else 1.0


# --- clutch torque from the engine ----------------------------------------------------

@dataclass(frozen=True)
class TorqueEstimatorConfig:
    """
    Settings of :class:`ClutchTorqueEstimator`.

    ``time_constant`` [s]: the first-order low-pass on T_e - b_e w_e - J_e dw_e/dt. The
    backward difference of a 1 kHz speed multiplies speed noise by J_e sqrt(2) / dt
    (0.42 N*m per mrad/s at J_e = 0.3 kg*m^2); the lag costs tau dT_c/dt (0.4 N*m on the
    default 80 N*m/s stroke at 5 ms). 5 ms: a 32 Hz bandwidth, above the 1 s torque phase
    and below the 1 kHz sampling. Range 0 (no filter) to 0.5 s.
    ``engine_viscous`` [N*m*s/rad]: the engine loss the ECU's torque does not include
    (its friction model), b_e; 0 to 100.
    """

    time_constant: float = 0.005
    engine_viscous: float = 0.01

    RANGES = {'time_constant': (0.0, 0.5, 's'), 'engine_viscous': (0.0, 100.0, 'N*m*s/rad')}

    def __post_init__(self):
        check_ranges(self, self.RANGES, 'torque_estimator.')


class ClutchTorqueEstimator:
    """
    The clutch torque from the ECU's engine torque and the input-shaft speed.

    The engine's equation of motion J_e dw_e/dt = T_e - b_e w_e - T_c gives
    T_c = T_e - b_e w_e - J_e dw_e/dt. The derivative is the backward difference of two
    samples, which is the mean acceleration over the sample; T_e and w_e are taken as the
    mean of the same two samples so the three terms belong to the same instant (half a
    sample back). The sum is low-passed by one first-order lag (exact discretization):
    filtering the whole right-hand side rather than the derivative alone keeps T_e and
    J_e dw/dt in phase, so the estimate is the true clutch torque through that lag. A
    first-order lag rather than a causal Savitzky-Golay: one multiply per sample, no
    window, and its one time constant is the only thing to trade noise against delay.

    >>> est = ClutchTorqueEstimator(0.3, 1e-3)
    >>> t_c = est.step(engine_torque, input_speed)
    """

    def __init__(self, engine_inertia, dt, config=None):
        """
        Build the estimator.

        :param engine_inertia: J_e, the engine side's inertia up to the clutch [kg*m^2]
        :param dt: sample period [s]
        :param config: :class:`TorqueEstimatorConfig` (default: its defaults)
        """
        for name, value in (('engine_inertia', engine_inertia), ('dt', dt)):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or \
                    not math.isfinite(value) or value <= 0.0:
                raise ParameterError(name, value, 'a positive, finite number')
        self.config = config if config is not None else TorqueEstimatorConfig()
        self.engine_inertia = float(engine_inertia)
        self.dt = float(dt)
        self._gain = _low_pass_gain(self.config.time_constant, self.dt)
        self._j_over_dt = self.engine_inertia / self.dt
        self.reset()

    def reset(self):
        """Forget the history: the next step starts the filter from its raw estimate."""
        self._last_torque = None
        self._last_speed = 0.0
        self.estimate = 0.0

    def step(self, engine_torque, input_speed):
        """
        Take one sample; return the clutch torque estimate [N*m].

        :param engine_torque: the ECU's engine torque T_e [N*m]
        :param input_speed: the input shaft (engine) speed w_e [rad/s]

        A non-finite input (a lost or broken signal) is skipped: the last estimate holds.
        """
        if not math.isfinite(engine_torque + input_speed):
            return self.estimate
        if self._last_torque is None:       # no derivative yet: the engine taken at rest
            self._last_torque, self._last_speed = engine_torque, input_speed
            self.estimate = engine_torque - self.config.engine_viscous * input_speed
            return self.estimate
        raw = (0.5 * (engine_torque + self._last_torque)
               - self.config.engine_viscous * 0.5 * (input_speed + self._last_speed)
               - self._j_over_dt * (input_speed - self._last_speed))
        self._last_torque, self._last_speed = engine_torque, input_speed
        self.estimate += self._gain * (raw - self.estimate)
        return self.estimate


# --- contact (kiss point) from the motor current ------------------------------------

@dataclass(frozen=True)
class ContactDetectorConfig:
    """
    Settings of :class:`ContactDetector`.

    ``learn_time_constant`` [s]: memory of the running mean and variance of the smoothed
    effort in free motion (0.01-10 s; 0.5 s: a few hundred samples of the approach).
    ``min_speed`` [rad/s]: samples count as motion only while the motor moves forward
    faster than this (0-100; 0.05 rad/s: standing still it sticks inside its friction
    band, at another level). ``speed_time_constant`` [s]: low-pass on the encoder's
    differenced speed (0-1; 20 ms smooths the one-count steps of a slow motor).
    ``smooth_time_constant`` [s]: low-pass on the effort before the threshold (0-1;
    10 ms takes the sliding-mode current ripple, about 0.03 N*m rms, down to a few
    mN*m). ``threshold_sigmas`` [-] and ``threshold_floor`` [N*m]: contact when the
    smoothed effort exceeds the free-motion mean by max(threshold_sigmas sigma,
    threshold_floor) (1-20 and 0-10; 5 sigma, 0.02 N*m: about 25 counts past the kiss
    point at the default mu, where the load has risen clear of the free-motion spread).
    ``confirm_samples`` [-]: that many consecutive samples above it (1-1000; 10 ms).
    ``fit_window`` [rad]: the onset fit uses the motion samples within this distance
    before the detection (0.05-10 rad; 0.7 rad, about 100 counts: the first segment of
    the normal-force table, where the rise is a line, and as much free motion before).
    ``fit_extent`` [rad]: the fit waits until the motor is this far past the detection, so
    that the rise it fits is long enough to place its start (0-5 rad; 0.2 rad, about 29
    counts, inside the first segment of the table; the contact is flagged at once).
    """

    learn_time_constant: float = 0.5
    min_speed: float = 0.05
    speed_time_constant: float = 0.02
    smooth_time_constant: float = 0.01
    threshold_sigmas: float = 5.0
    threshold_floor: float = 0.02
    confirm_samples: int = 10
    fit_window: float = 0.7
    fit_extent: float = 0.2

    RANGES = {
        'learn_time_constant': (0.01, 10.0, 's'), 'min_speed': (0.0, 100.0, 'rad/s'),
        'speed_time_constant': (0.0, 1.0, 's'), 'smooth_time_constant': (0.0, 1.0, 's'),
        'threshold_sigmas': (1.0, 20.0, '-'), 'threshold_floor': (0.0, 10.0, 'N*m'),
        'confirm_samples': (1, 1000, '-'), 'fit_window': (0.05, 10.0, 'rad'),
        'fit_extent': (0.0, 5.0, 'rad'),
    }

    def __post_init__(self):
        check_ranges(self, self.RANGES, 'contact_detector.')


class ContactDetector:
    """
    The contact (kiss point) from the motor current and the encoder, without a torque sensor.

    In free motion the motor's effort k_t i_m is friction and the return spring; at
    contact the normal force F_n(x_p) adds (gamma_2 - gamma_1) F_n / N_g (eqs 9, 10, 15;
    forward slip, self-energizing), which grows in proportion to the stroke past the
    kiss point. While the caller says the motor is in free motion (the approach), the
    detector keeps a running (exponentially weighted) mean m and variance s^2 of the
    low-passed effort. Contact is flagged when the low-passed effort exceeds
    m + max(k s, floor) for ``confirm_samples`` consecutive samples.

    The onset is back-dated by a hinge fit: the mean effort at each encoder position
    passed in forward motion (one bin per count, so a slow stretch does not outweigh a
    fast one) within ``fit_window`` before the detection is fitted by least squares with
    e = a + c max(0, x - x_k), a flat free level and a linear rise from the kiss point
    x_k; x_k is the encoder position of least residual. Per sample the work is a few
    float operations and one dict update; the fit (a few hundred bins times as many
    candidates) runs once, at the detection.

    >>> det = ContactDetector(1e-3)
    >>> det.step(position, effort, learn=True)   # True once contact is confirmed
    >>> det.kiss_position                        # the motor position at the onset [rad]
    """

    def __init__(self, dt, config=None):
        """
        Build the detector.

        :param dt: sample period [s]
        :param config: :class:`ContactDetectorConfig` (default: its defaults)
        """
        if isinstance(dt, bool) or not isinstance(dt, (int, float)) or \
                not math.isfinite(dt) or dt <= 0.0:
            raise ParameterError('dt', dt, 'a positive, finite sample period [s]')
        self.config = config if config is not None else ContactDetectorConfig()
        self.dt = float(dt)
        c = self.config
        self._a_learn = _low_pass_gain(c.learn_time_constant, self.dt)
        self._a_speed = _low_pass_gain(c.speed_time_constant, self.dt)
        self._a_smooth = _low_pass_gain(c.smooth_time_constant, self.dt)
        self.reset()

    def reset(self):
        """Arm for a new engagement: forget the free-motion level, the bins and any contact."""
        self._last_position = None
        self._speed = 0.0
        self._mean = None
        self._var = 0.0
        self._smooth = 0.0
        self._above = 0
        self._bins = {}                 # encoder position -> [sum of effort, samples]
        self.detected = False
        self.kiss_position = None
        self.detection_position = None

    @property
    def free_level(self):
        """Return the learnt free-motion effort [N*m] (None before the motor has moved)."""
        return self._mean

    def step(self, position, effort, learn):
        """
        Take one sample; return True once the kiss point is placed (and after).

        ``detected`` turns True at the confirmation; ``kiss_position`` is set (and True
        returned) once the motor has gone ``fit_extent`` further, when the onset is fitted.

        :param position: motor position from the encoder [rad]
        :param effort: motor torque from the measured current, k_t i_m [N*m]
        :param learn: the motor is in free motion for sure (the supervisor's approach,
            short of the earliest kiss point it expects): learn the free level from this
            sample; otherwise only watch for the rise

        A non-finite position or effort is skipped.
        """
        if self.kiss_position is not None:
            return True
        if not math.isfinite(position + effort):
            return False                     # a lost sample: skipped, nothing learnt
        if self._last_position is None:
            self._last_position = position
            self._smooth = effort
            return False
        raw_speed = (position - self._last_position) / self.dt
        self._last_position = position
        self._speed += self._a_speed * (raw_speed - self._speed)
        smooth = self._smooth = self._smooth + self._a_smooth * (effort - self._smooth)
        c = self.config
        moving = self._speed > c.min_speed
        if moving:
            cell = self._bins.get(position)
            if cell is None:
                self._bins[position] = [effort, 1]
            else:
                cell[0] += effort
                cell[1] += 1
        if learn:
            if moving:
                if self._mean is None:
                    self._mean, self._var = smooth, 0.0
                else:     # exponentially weighted mean and variance (West's update)
                    a = self._a_learn
                    diff = smooth - self._mean
                    self._mean += a * diff
                    self._var = (1.0 - a) * (self._var + a * diff * diff)
            return False
        if self._mean is None:
            return False
        if self.detected:
            if position >= self.detection_position + c.fit_extent:
                self.kiss_position = self._onset(position)
                return True
            return False
        if smooth - self._mean > max(c.threshold_sigmas * math.sqrt(self._var),
                                     c.threshold_floor):
            self._above += 1
            if self._above >= c.confirm_samples:
                self.detected = True
                self.detection_position = position
        else:
            self._above = 0
        return False

    def _onset(self, position):
        """Return the hinge point of least squares among the binned positions."""
        lo = position - self.config.fit_window
        xs, ys = [], []
        for x in sorted(self._bins):
            if lo <= x <= position:
                total, n = self._bins[x]
                xs.append(x)
                ys.append(total / n)
        n = len(xs)
        sy = sum(ys)
        syy = sum(y * y for y in ys)
        # Suffix sums over the bins past each candidate k make every candidate O(1):
        # with h = x - k there, sum h = Sx - m k, sum h^2 = Sxx - 2 k Sx + m k^2,
        # sum h y = Sxy - k Sy; the residual of the least-squares fit of e = a + c h is
        # sum y^2 - a sum y - c sum h y.
        m, sx, sxx, sxy, s_y = 0, 0.0, 0.0, 0.0, 0.0
        best, best_x = None, position
        for i in range(n - 1, 0, -1):
            k = xs[i - 1]              # candidate kiss point: the bins from i on rise
            x, y = xs[i], ys[i]
            m += 1
            sx += x
            sxx += x * x
            sxy += x * y
            s_y += y
            if i == n - 1:
                continue               # a rise needs two bins past the candidate
            sh = sx - m * k
            shh = sxx - 2.0 * k * sx + m * k * k
            shy = sxy - k * s_y
            det = n * shh - sh * sh
            if det <= 0.0:
                continue
            c = (n * shy - sh * sy) / det
            a = (sy - c * sh) / n
            res = syy - a * sy - c * shy
            if c > 0.0 and (best is None or res < best):
                best, best_x = res, k
        return best_x


# --- friction coefficient ---------------------------------------------------------------

@dataclass(frozen=True)
class FrictionEstimatorConfig:
    """
    Settings of :class:`FrictionEstimator`.

    ``min_slip`` [rad/s]: samples count only while |slip| exceeds this (0.01-100; 2 rad/s:
    clear of the lock-up, where the clutch transmits less than its capacity).
    ``min_torque`` [N*m]: and while the torque estimate exceeds this (0-1000; 10 N*m,
    an eighth of the default target: below it the stroke error of a count or two is a
    large share of F_n). ``min_samples`` [-]: an engagement with fewer samples is not used
    (1-1e6; 100, 0.1 s of slip). ``forgetting`` [-]: weight an engagement's estimate keeps
    per later engagement (0.1-1; 0.8: an engagement's weight halves after three, so mu
    follows heat and wear over a few launches while one odd launch moves it by a fifth).
    ``prior_weight`` [engagements]: the weight of the nominal mu, as a number of
    engagements (0-100; 0.2: the nominal is a starting point, the first engagement
    dominates it). ``time_constant`` [s]: low-pass applied to F_n(x_p) so it keeps the phase
    of the torque estimate (0-0.5; equal to :class:`TorqueEstimatorConfig`'s 5 ms).
    """

    min_slip: float = 2.0
    min_torque: float = 10.0
    min_samples: int = 100
    forgetting: float = 0.8
    prior_weight: float = 0.2
    time_constant: float = 0.005

    RANGES = {
        'min_slip': (0.01, 100.0, 'rad/s'), 'min_torque': (0.0, 1000.0, 'N*m'),
        'min_samples': (1, 1_000_000, '-'), 'forgetting': (0.1, 1.0, '-'),
        'prior_weight': (0.0, 100.0, 'engagements'), 'time_constant': (0.0, 0.5, 's'),
    }

    def __post_init__(self):
        check_ranges(self, self.RANGES, 'friction_estimator.')


class FrictionEstimator:
    """
    The friction coefficient from the clutch-torque estimate and the normal-force table.

    The stroke comes from the encoder through the link, eqs (9) and (13):
    x_p = gamma_2 ((theta_m - theta_kiss) / N_g - N_g (tau - tau_kiss) / k_a), with the
    learnt kiss point theta_kiss, the effort tau = k_t i_m standing for T_a / N_g, and
    tau_kiss the effort at the kiss point (the link's deflection there is not stroke).
    F_n(x_p) is the TCU's table (piecewise linear, the last segment extended), low-passed
    like the torque estimate. Within an engagement, over the samples that slip and carry
    enough torque, mu_k = sum(T_c F_n) / (R_c sum(F_n^2)) (least squares of
    T_c = mu R_c F_n). Across engagements the estimate is the exponentially forgetting
    mean of the mu_k with the nominal mu as a prior:
    W <- lambda W + 1, mu <- mu + (mu_k - mu) / W, starting from W = prior_weight.

    >>> est = FrictionEstimator(ModelParams())
    >>> est.begin_engagement(kiss_position, kiss_effort)
    >>> est.step(torque_estimate, position, effort, slip)    # every sample
    >>> est.end_engagement()                                 # the new mu estimate
    """

    def __init__(self, params, dt=None, config=None, mu=None):
        """
        Build the estimator from the TCU's nominal model.

        :param params: :class:`~clutch_actuator.core.params.ModelParams` (the TCU's: its
            table, radius, gamma_2, N_g, k_a and nominal mu)
        :param dt: sample period [s] (default: params.sensors.sample_period)
        :param config: :class:`FrictionEstimatorConfig` (default: its defaults)
        :param mu: the estimate to start from (a persisted one); default the nominal mu
        """
        self.config = config if config is not None else FrictionEstimatorConfig()
        self.dt = params.sensors.sample_period if dt is None else float(dt)
        c = params.clutch
        self.mu_min, self.mu_max = c.friction_coefficient_min, c.friction_coefficient_max
        start = c.friction_coefficient if mu is None else mu
        if isinstance(start, bool) or not isinstance(start, (int, float)) or \
                not math.isfinite(start) or not self.mu_min <= start <= self.mu_max:
            raise ParameterError('mu', start, f'a value in [{self.mu_min}, {self.mu_max}]')
        self.mu = float(start)
        self._weight = self.config.prior_weight
        self._radius = c.radius
        self._xs = [float(x) for x in c.stroke_points]
        self._fs = [float(f) for f in c.normal_force_points]
        self._gamma2 = params.gamma2
        self._ng = params.kinematics.conversion_ratio
        self._ng_over_ka = self._ng / params.kinematics.link_stiffness
        self._gain = _low_pass_gain(self.config.time_constant, self.dt)
        self.engagements = 0
        self.last_engagement_mu = None
        self._kiss = None

    def normal_force(self, stroke):
        """Return F_n [N] of the table at a stroke [m] (0 before the kiss point)."""
        xs, fs = self._xs, self._fs
        if stroke <= 0.0:
            return 0.0
        i = min(bisect_right(xs, stroke), len(xs) - 1)
        x0, x1, f0, f1 = xs[i - 1], xs[i], fs[i - 1], fs[i]
        return f0 + (f1 - f0) * (stroke - x0) / (x1 - x0)

    def stroke(self, position, effort):
        """Return x_p [m] from the encoder and the effort, past the learnt kiss point."""
        kiss, kiss_effort = self._kiss
        return self._gamma2 * ((position - kiss) / self._ng
                               - self._ng_over_ka * (effort - kiss_effort))

    def begin_engagement(self, kiss_position, kiss_effort=0.0):
        """
        Start collecting one engagement.

        :param kiss_position: the learnt kiss point, motor position [rad]
        :param kiss_effort: the effort at the kiss point (the free-motion level) [N*m]
        """
        for name, value in (('kiss_position', kiss_position), ('kiss_effort', kiss_effort)):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or \
                    not math.isfinite(value):
                raise ParameterError(name, value, 'a finite number')
        self._kiss = (float(kiss_position), float(kiss_effort))
        self._force = None
        self._n, self._tf, self._ff = 0, 0.0, 0.0

    def step(self, torque_estimate, position, effort, slip):
        """
        Take one sample of an engagement; return whether it was used.

        :param torque_estimate: T_c from :class:`ClutchTorqueEstimator` [N*m]
        :param position: motor position from the encoder [rad]
        :param effort: k_t i_m [N*m]
        :param slip: input minus output shaft speed [rad/s]

        A sample with a non-finite value is not used.
        """
        if self._kiss is None:
            raise ParameterError('engagement', None, 'begin_engagement() first')
        if not math.isfinite(torque_estimate + position + effort + slip):
            return False                     # a lost sample: not used
        force = self.normal_force(self.stroke(position, effort))
        if self._force is None:
            self._force = force
        else:
            self._force += self._gain * (force - self._force)
        c = self.config
        if abs(slip) > c.min_slip and abs(torque_estimate) > c.min_torque and self._force > 0.0:
            f = self._force
            self._n += 1
            self._tf += abs(torque_estimate) * f
            self._ff += f * f
            return True
        return False

    def end_engagement(self):
        """Close the engagement; fold its mu into the estimate if usable; return the estimate."""
        if self._kiss is None:
            raise ParameterError('engagement', None, 'begin_engagement() first')
        self._kiss = None
        self.last_engagement_mu = None
        if self._n < self.config.min_samples or self._ff <= 0.0:
            return self.mu
        mu_k = self._tf / (self._radius * self._ff)
        self.last_engagement_mu = mu_k
        if not 0.5 * self.mu_min <= mu_k <= 1.5 * self.mu_max:
            return self.mu               # implausible (a wrong kiss point): not used
        self._weight = self.config.forgetting * self._weight + 1.0
        self.mu += (mu_k - self.mu) / self._weight
        self.mu = min(max(self.mu, self.mu_min), self.mu_max)
        self.engagements += 1
        return self.mu
