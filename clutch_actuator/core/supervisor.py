# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The TCU-style engagement supervisor: a state machine issuing motor position targets.

States (those of ``EngagementStatus``):

* DISENGAGED: hold home, ``home_offset`` (3 rad) before the nominal kiss point (Sec. V-D).
* APPROACH (LAUNCH): rest-to-rest quintic from home to the nominal kiss point in
  ``approach_time``.
* SLIPPING: engagement stroke to the clamp position giving the target clutch torque
  through the torque characteristic T_c(x_p) = mu R_c F_n(x_p) (Fig. 14, eqs 11, 13),
  in ``engage_time``. When the kiss point is detected the stroke is re-planned
  from the detected kiss point without a jump in position, velocity or acceleration.
* ENGAGED: once |slip| < ``slip_threshold`` for ``sync_dwell``; the clamp is held.
* RELEASING (DISENGAGE): quintic back to home in ``release_time``, then DISENGAGED.
* HOLDING (HOLD): the target is brought to rest smoothly and frozen.
* FAULT: latched until RESET. Safe state: the target goes home; once the clutch
  is open (the release trajectory done, the measured position well before the
  kiss point and the measured torque below ``open_torque``) the motor is
  de-energized (``motor_off``).
  The first fault's reason is kept, with one exception: STALE_SENSORS (silent
  sensors, a symptom) becomes EXTERNAL with the reason the sensors' source
  reports shortly after (:meth:`Supervisor.explain_stale`), so the user reads
  the cause.

The kiss point is detected from measured signals only: the torque-sensor onset
(|input or output shaft torque| above ``kiss_torque_threshold`` for
``kiss_confirm_samples`` consecutive samples, after at least one sample at or
below it since the LAUNCH, so a clutch still closed from the last engagement
is not taken for a kiss point). The detected position is the measured motor
position at the first of those samples, less the stroke the characteristic
needs to reach the threshold torque. An onset outside the search window
(home less ``tracking_fault_error`` to the nominal kiss point plus
``kiss_search_overtravel`` and ``tracking_fault_error``), where the motor
cannot be while it tracks the search, latches KISS_NOT_FOUND.

Measurements are untrusted: a non-finite value, or one beyond the
plausibility limits (:data:`MEASUREMENT_LIMITS`, far outside anything the rig
can produce) latches NON_FINITE_MEASUREMENT with the value in the detail, and
the last sane measurement is kept. A non-finite time passed to ``step`` or
``command`` is replaced by the last step's time.

What each command does in each state is the table :data:`TRANSITIONS`. Invalid
commands (unknown code, non-finite or too large torque or time, LAUNCH while a
fault is latched) are rejected with a ``detail`` and change nothing.
"""

from dataclasses import dataclass
import enum
import math

import numpy as np

from .errors import ParameterError
from .params import check_ranges, ModelParams
from .tcu import (Adaptation, check_fill, FillTrajectory, holding_capacity, max_stroke_speed,
                  TcuConfig, TorqueMap, TorquePhase, TorqueProfile)
from .trajectory import Quintic, Sequence


# Plausibility limits of a Measurement's fields (magnitudes): beyond these a
# value is a broken sensor or message, not a state of the rig.
MEASUREMENT_LIMITS = {
    'motor_position': (1e3, 'rad'), 'input_speed': (1e4, 'rad/s'),
    'output_speed': (1e4, 'rad/s'), 'input_torque': (1e5, 'N*m'),
    'output_torque': (1e5, 'N*m'),
    'motor_effort': (1e3, 'N*m'), 'engine_torque': (1e5, 'N*m'),
}


class State(enum.IntEnum):
    """Supervisor states; the values are those of EngagementStatus."""

    DISENGAGED = 0
    APPROACH = 1
    SLIPPING = 2
    ENGAGED = 3
    RELEASING = 4
    HOLDING = 5
    FAULT = 6
    FILLED = 7      # PREFILL: held just short of the learnt kiss point (a gearshift's fill)


class Command(enum.IntEnum):
    """Engagement commands; the values are those of EngagementCommand."""

    DISENGAGE = 0
    LAUNCH = 1
    HOLD = 2
    RESET = 3
    PREFILL = 4     # fill to just short of the learnt kiss point and wait there
    FORGET = 5      # clear what the TCU learnt (kiss point, mu): back to the calibration


class Fault(enum.IntEnum):
    """Fault codes reported in EngagementStatus.fault_code (0: none)."""

    NONE = 0
    STALE_SENSORS = 1
    NON_FINITE_MEASUREMENT = 2   # or beyond MEASUREMENT_LIMITS
    KISS_NOT_FOUND = 3
    TRACKING = 4
    EXTERNAL = 5        # another node of the graph entered its safe state (SafeState)
    INTERNAL = 6        # an exception in the supervisor itself


class Action(enum.Enum):
    """What an accepted command does (the values of :data:`TRANSITIONS`)."""

    KEEP = 'keep'           # accepted, nothing to change
    LAUNCH = 'launch'       # approach (or re-target in contact), then the stroke
    RELEASE = 'release'     # quintic back to home, then DISENGAGED
    HOLD = 'hold'           # bring the target to rest and freeze it
    RESET = 'reset'         # clear the latched fault, then release to home
    FILL = 'fill'           # to just short of the learnt kiss point (FILLED)
    FORGET = 'forget'       # the learnt state back to the calibration; the state stays


_LATCHED = 'a fault is latched ({fault}); send RESET first'
_NOTHING_TO_HOLD = 'nothing to hold in {state}'
_IN_CONTACT = 'PREFILL fills an open clutch; in {state} it is in contact or closing: ' \
    'DISENGAGE first'
_ENGAGING = 'FORGET clears the learnt state the engagement in progress uses ({state}): ' \
    'send it once the clutch is engaged or open'

# (state, command) -> Action, or the reason of the rejection (``{state}`` and
# ``{fault}``, the latched fault's detail, are filled in). Every pair is
# listed, so a test can walk the whole table. A rejected command changes
# nothing but ``detail`` and ``command_accepted``.
# LAUNCH also checks its target torque and engage time (rejected with the
# reason when out of range); RESET without a fault, and DISENGAGE while
# already open or opening, are accepted and change nothing.
TRANSITIONS = {
    State.DISENGAGED: {Command.DISENGAGE: Action.KEEP, Command.LAUNCH: Action.LAUNCH,
                       Command.HOLD: _NOTHING_TO_HOLD, Command.RESET: Action.KEEP,
                       Command.PREFILL: Action.FILL, Command.FORGET: Action.FORGET},
    State.APPROACH: {Command.DISENGAGE: Action.RELEASE, Command.LAUNCH: Action.LAUNCH,
                     Command.HOLD: Action.HOLD, Command.RESET: Action.KEEP,
                     Command.PREFILL: Action.FILL, Command.FORGET: _ENGAGING},
    State.SLIPPING: {Command.DISENGAGE: Action.RELEASE, Command.LAUNCH: Action.LAUNCH,
                     Command.HOLD: Action.HOLD, Command.RESET: Action.KEEP,
                     Command.PREFILL: _IN_CONTACT, Command.FORGET: _ENGAGING},
    State.ENGAGED: {Command.DISENGAGE: Action.RELEASE, Command.LAUNCH: Action.LAUNCH,
                    Command.HOLD: Action.HOLD, Command.RESET: Action.KEEP,
                    Command.PREFILL: _IN_CONTACT, Command.FORGET: Action.FORGET},
    State.RELEASING: {Command.DISENGAGE: Action.KEEP, Command.LAUNCH: Action.LAUNCH,
                      Command.HOLD: Action.HOLD, Command.RESET: Action.KEEP,
                      Command.PREFILL: Action.FILL, Command.FORGET: Action.FORGET},
    State.HOLDING: {Command.DISENGAGE: Action.RELEASE, Command.LAUNCH: Action.LAUNCH,
                    Command.HOLD: Action.HOLD, Command.RESET: Action.KEEP,
                    Command.PREFILL: Action.FILL, Command.FORGET: Action.FORGET},
    State.FAULT: {Command.DISENGAGE: _LATCHED, Command.LAUNCH: _LATCHED,
                  Command.HOLD: _NOTHING_TO_HOLD, Command.RESET: Action.RESET,
                  Command.PREFILL: _LATCHED, Command.FORGET: Action.FORGET},
    State.FILLED: {Command.DISENGAGE: Action.RELEASE, Command.LAUNCH: Action.LAUNCH,
                   Command.HOLD: Action.HOLD, Command.RESET: Action.KEEP,
                   Command.PREFILL: Action.KEEP, Command.FORGET: Action.FORGET},
}


@dataclass(frozen=True)
class SupervisorConfig:
    """Supervisor settings; every value is range-checked on construction."""

    home_offset: float = 3.0            # home this far before the nominal kiss [rad]
    kiss_position_nominal: float = 0.0  # motor angle of the kiss point, calibration [rad]
    approach_time: float = 5.0          # home -> kiss point [s] (kiss at 5.2 s, Sec. V-D)
    default_target_torque: float = 80.0  # [N*m]
    max_target_torque: float = 120.0    # largest accepted target [N*m]
    default_engage_time: float = 1.0    # engagement stroke [s]
    min_engage_time: float = 0.1        # [s]
    max_engage_time: float = 10.0       # [s]
    release_time: float = 1.0           # clamp -> home [s]
    hold_time: float = 0.2              # smooth stop for HOLD [s]
    slip_threshold: float = 0.5         # |slip| below this counts as synchronized [rad/s]
    sync_dwell: float = 0.3             # for this long -> ENGAGED [s]
    kiss_torque_threshold: float = 2.0  # torque-sensor onset [N*m]
    kiss_confirm_samples: int = 5       # consecutive samples above the threshold
    kiss_search_overtravel: float = 1.0  # stroke beyond the nominal kiss without contact [rad]
    sensor_timeout: float = 0.1         # joint_states silent this long -> FAULT [s]
    tracking_fault_error: float = 1.5   # |position error| above this ... [rad]
    tracking_fault_time: float = 0.5    # ... for this long -> FAULT [s]
    open_torque: float = 1.0            # |torque| below this with home reached: open [N*m]

    RANGES = {
        'home_offset': (0.0, 50.0, 'rad'), 'kiss_position_nominal': (-100.0, 100.0, 'rad'),
        'approach_time': (0.05, 60.0, 's'), 'default_target_torque': (0.1, 2000.0, 'N*m'),
        'max_target_torque': (0.1, 2000.0, 'N*m'), 'default_engage_time': (0.05, 60.0, 's'),
        'min_engage_time': (0.01, 60.0, 's'), 'max_engage_time': (0.05, 600.0, 's'),
        'release_time': (0.05, 60.0, 's'), 'hold_time': (0.01, 10.0, 's'),
        'slip_threshold': (1e-3, 100.0, 'rad/s'), 'sync_dwell': (0.0, 10.0, 's'),
        'kiss_torque_threshold': (0.01, 100.0, 'N*m'), 'kiss_confirm_samples': (1, 1000, '-'),
        'kiss_search_overtravel': (0.0, 50.0, 'rad'), 'sensor_timeout': (1e-3, 10.0, 's'),
        'tracking_fault_error': (1e-3, 100.0, 'rad'), 'tracking_fault_time': (0.0, 60.0, 's'),
        'open_torque': (0.0, 100.0, 'N*m'),
    }

    def __post_init__(self):
        check_ranges(self, self.RANGES, 'supervisor.')
        if self.default_target_torque > self.max_target_torque:
            raise ParameterError('supervisor.default_target_torque', self.default_target_torque,
                                 f'at most max_target_torque = {self.max_target_torque} N*m')
        if not self.min_engage_time <= self.default_engage_time <= self.max_engage_time:
            raise ParameterError('supervisor.default_engage_time', self.default_engage_time,
                                 f'within [min_engage_time, max_engage_time] = '
                                 f'[{self.min_engage_time}, {self.max_engage_time}] s')

    @property
    def home(self):
        """Home position of the motor [rad]."""
        return self.kiss_position_nominal - self.home_offset


@dataclass(slots=True)   # built at every sample: slots, not frozen (5x faster)
class Measurement:
    """What the supervisor reads: joint_states and drivetrain_state of one sample."""

    time: float
    motor_position: float
    input_speed: float = 0.0
    output_speed: float = 0.0
    input_torque: float = 0.0
    output_torque: float = 0.0
    motor_effort: float = 0.0       # k_t i_m from joint_states' effort [N*m] (torque mode)
    engine_torque: float = math.nan  # the ECU's engine torque [N*m] (torque mode)


@dataclass(slots=True)   # built at every sample: slots, not frozen (5x faster)
class Status:
    """The supervisor's status and target; field names follow EngagementStatus."""

    state: State
    target: tuple            # (position, velocity, acceleration) [rad, rad/s, rad/s^2]
    motor_off: bool
    slip_speed: float
    clutch_torque_estimate: float
    position_error: float
    kiss_point_detected: bool
    kiss_point_position: float
    fault_code: int
    detail: str
    command_count: int
    command_accepted: bool
    clutch_torque_target: float = math.nan   # the torque profile's value (torque phase) [N*m]
    learnt_kiss_position: float = math.nan   # the TCU's learnt kiss point [rad]
    learnt_friction_coefficient: float = math.nan  # the TCU's mu estimate [-]
    learnt_engagements: int = 0              # engagements learnt over

    @property
    def state_name(self):
        """Name of the state, as in EngagementStatus.state_name."""
        return self.state.name

    @property
    def change_key(self):
        """Return the fields whose change the supervisor node publishes at once."""
        return (self.state, self.detail, self.command_count, self.kiss_point_detected,
                self.fault_code, self.motor_off)


class TorqueCharacteristic:
    """
    Clutch torque against motor travel past the kiss point, from the parameter set.

    T_c(x_p) = mu R_c F_n(x_p) (eqs 11, 14; Fig. 14), x_p = gamma_2 theta_a (13),
    motor travel = N_g theta_a + N_g T_a / k_a with the slipping-phase link load
    T_a = (gamma_2 - gamma_1) F_n (eqs 9, 15).
    """

    def __init__(self, params):
        """
        Tabulate the characteristic.

        :param params: :class:`ModelParams`
        """
        ng, ka = params.kinematics.conversion_ratio, params.kinematics.link_stiffness
        xs = np.asarray(params.clutch.stroke_points, dtype=float)
        fs = np.asarray(params.clutch.normal_force_points, dtype=float)
        self.stroke = xs
        self.torque = params.gamma1 * fs
        load = (params.gamma2 - params.gamma1) * fs
        self.travel = ng * (xs / params.gamma2 + load / ka)

    @property
    def max_torque(self):
        """Clutch torque at the last point of the normal-force table [N*m]."""
        return float(self.torque[-1])

    def travel_for(self, torque):
        """Return the motor travel past the kiss point for a clutch torque [rad]."""
        return float(np.interp(torque, self.torque, self.travel))

    def torque_at(self, travel):
        """Return the clutch torque for a motor travel past the kiss point [N*m]."""
        return float(np.interp(travel, self.travel, self.torque, left=0.0))


@dataclass
class _Plan:
    trajectory: object
    kind: str = ''


class Supervisor:
    """
    The engagement state machine with explicit ``command`` and ``step`` (made-up time works).

    >>> sup = Supervisor(ModelParams())
    >>> sup.command(Command.LAUNCH, target_torque=80.0, engage_time=1.0, t=0.2)
    >>> status = sup.step(Measurement(time=0.201, motor_position=-3.0))
    """

    def __init__(self, params=None, config=None, tcu=None, learnt=None):
        """
        Build the supervisor in DISENGAGED at home.

        :param params: :class:`ModelParams` (for the torque characteristic)
        :param config: :class:`SupervisorConfig`
        :param tcu: :class:`~clutch_actuator.core.tcu.TcuConfig` (default: the paper's
            position-only engagement)
        :param learnt: the :class:`~clutch_actuator.core.adaptation.LearntState` to start
            from (torque mode; a loaded state file), or None for the calibration
        :raises ParameterError: a fill the motor cannot deliver, a learnt state outside
            the parameter ranges
        """
        self.params = params if params is not None else ModelParams()
        self.config = config if config is not None else SupervisorConfig()
        self.tcu = tcu if tcu is not None else TcuConfig()
        self.torque_mode = self.tcu.torque_mode
        if self.torque_mode:
            why = check_fill(self.params, self.tcu, self.config.home_offset)
            if why:
                raise ParameterError('tcu.fill_time', self.tcu.fill_time,
                                     f'a fill the motor can deliver ({why})')
        self.adapt = Adaptation(self.params, self.config, self.tcu, learnt)
        self.torque_map = TorqueMap(self.params)
        self.torque_target = math.nan
        self._phase = None           # torque mode: the TorquePhase of the engagement
        self.characteristic = TorqueCharacteristic(self.params)
        self.capacity = min(self.config.max_target_torque, self.characteristic.max_torque)
        self.state = State.DISENGAGED
        home = self.config.home
        self.plan = _Plan(Quintic(0.0, 1.0, home, home), 'home')
        self.fault = Fault.NONE
        self.fault_detail = ''       # detail of the latched fault ('' when none)
        self.fault_time = None       # time the latched fault was latched at [s]
        self.detail = 'disengaged at home'
        self.command_count = 0
        self.command_accepted = True
        self.kiss_detected = False
        self.kiss_position = math.nan
        self.target_torque = self.config.default_target_torque
        self.engage_time = self.config.default_engage_time
        self._above = 0
        self._first_above = None
        self._sync_since = None
        self._track_since = None
        self._last = None
        self._fresh_from = -math.inf    # RESET: the stale-sensor clock starts again there
        self._t = 0.0
        self._prev_t = 0.0
        self._fill = None

    # --- commands -----------------------------------------------------------

    def refuse(self, why):
        """
        Count and reject a command refused before the table (by the node); return (False, detail).

        :param why: the reason, e.g. a stamp too far ahead or a second writer
        """
        self.command_count += 1
        return self.reject(why)

    def reject(self, why):
        """Reject a command: set ``detail`` and ``command_accepted``; return (False, detail)."""
        self.command_accepted = False
        self.detail = f'rejected: {why}'
        return False, self.detail

    def command(self, code, target_torque=0.0, engage_time=0.0, t=None):
        """
        Handle an EngagementCommand through :data:`TRANSITIONS`; return (accepted, detail).

        :param code: DISENGAGE, LAUNCH, HOLD, RESET, PREFILL or FORGET (int)
        :param target_torque: clutch torque [N*m]; <= 0 selects the default
        :param engage_time: stroke duration [s]; <= 0 selects the default
        :param t: time of the command [s] (default: the last step's time)
        """
        self.command_count += 1
        t = self._t if t is None or not _finite(t) else t
        try:
            code = Command(int(code))
        except (ValueError, TypeError, OverflowError):
            return self.reject(f'unknown command code {code!r} (expected '
                               f'{", ".join(f"{c.value} {c.name}" for c in Command)})')
        action = TRANSITIONS[self.state][code]
        if isinstance(action, str):
            return self.reject(action.format(state=self.state.name, fault=self.fault_detail))
        if action == Action.LAUNCH:
            return self._launch(target_torque, engage_time, t)
        if action == Action.RELEASE:
            self._release(t, 'release commanded')
        elif action == Action.HOLD:
            p, v, a = self.plan.trajectory.sample(t)
            stop = p + 0.5 * v * self.config.hold_time
            self.plan = _Plan(Quintic(t, self.config.hold_time, p, v0=v, a0=a, end=stop),
                              'hold')
            self._enter(State.HOLDING, f'holding at {stop:.3f} rad')
        elif action == Action.RESET:
            self.fault = Fault.NONE
            self.fault_detail = ''
            self.fault_time = None
            # Sensors that were away (the fault's cause) get sensor_timeout from here to
            # come back: a RESET right after the actuator's reactivation is not stale.
            self._fresh_from = t
            self._release(t, 'fault reset')
        elif action == Action.FILL:
            self._prefill(t)
        elif action == Action.FORGET:
            self.adapt.forget()
            self.detail = (f'learnt state cleared: kiss point '
                           f'{self.adapt.learnt.kiss_position:g} rad, mu '
                           f'{self.adapt.learnt.friction_coefficient:g} (the calibration)')
        elif code == Command.RESET:         # Action.KEEP
            self.detail = f'reset: no fault latched ({self.state.name})'
        elif code == Command.PREFILL:       # Action.KEEP (already FILLED)
            self.detail = 'already filled'
        self.command_accepted = True
        return True, self.detail

    def _launch(self, target_torque, engage_time, t):
        cfg = self.config
        try:
            torque, duration = float(target_torque), float(engage_time)
        except (TypeError, ValueError):
            return self.reject('target_torque and engage_time must be numbers')
        if not math.isfinite(torque):
            return self.reject(f'target_torque {torque!r} is not finite')
        if not math.isfinite(duration):
            return self.reject(f'engage_time {duration!r} is not finite')
        torque = cfg.default_target_torque if torque <= 0.0 else torque
        duration = cfg.default_engage_time if duration <= 0.0 else duration
        if torque > self.capacity:
            return self.reject(f'target_torque {torque:g} N*m above the capacity '
                               f'{self.capacity:g} N*m')
        if not cfg.min_engage_time <= duration <= cfg.max_engage_time:
            return self.reject(f'engage_time {duration:g} s outside [{cfg.min_engage_time:g}, '
                               f'{cfg.max_engage_time:g}] s')
        if self.torque_mode:
            return self._launch_torque(torque, duration, t)
        self.target_torque, self.engage_time = torque, duration
        p, v, a = self.plan.trajectory.sample(t)
        in_contact = self.kiss_detected and (
            self.state in (State.SLIPPING, State.ENGAGED) or
            (self.state == State.HOLDING and self.plan.kind == 'hold' and
             p > self.kiss_position))
        if in_contact:
            # Re-targeting while in contact: go to the new clamp directly.
            self.plan = _Plan(Quintic(t, duration, p, v0=v, a0=a,
                                      end=self.clamp_position()),
                              'stroke')
            self._sync_since = None
            self._enter(State.SLIPPING, f'stroke to {torque:g} N*m in {duration:g} s')
        else:
            # Every launch from open finds the kiss point again (it drifts with wear).
            self.kiss_detected = False
            self._above = -1             # armed by the first sample at or below the threshold
            self.plan = _Plan(self._approach(t, p, v, a), 'approach')
            self._enter(State.APPROACH, f'approach to the kiss point, then {torque:g} N*m '
                                        f'in {duration:g} s')
        self.command_accepted = True
        return True, self.detail

    def _step_position(self, t, meas, torque, slip):
        """One sample of the paper's position mode: kiss point, stroke, synchronization."""
        cfg = self.config
        if self.state in (State.APPROACH, State.SLIPPING) and not self.kiss_detected:
            self._detect_kiss(t, meas, torque)
        if self.state == State.APPROACH and (self.kiss_detected or
                                             t >= self.plan.trajectory.t_end):
            self._start_stroke(t)
        elif self.state == State.SLIPPING:
            if not self.kiss_detected and t >= self.plan.trajectory.t_end:
                self._fault(t, Fault.KISS_NOT_FOUND,
                            f'no torque above {cfg.kiss_torque_threshold:g} N*m within '
                            f'{cfg.kiss_search_overtravel:g} rad past the nominal kiss point')
            elif self.kiss_detected:
                self._synchronize(t, slip)
            else:
                self._sync_since = None

    # --- torque mode (core/tcu.py) ------------------------------------------

    def _fill_duration(self, distance):
        """Return the fill time for ``distance`` [rad]: ``tcu.fill_time`` in proportion."""
        tcu = self.tcu
        nominal = max(self.config.home_offset - tcu.fill_margin, 1e-3)
        return max(tcu.blend_time, tcu.fill_time * min(1.0, abs(distance) / nominal))

    def _prefill(self, t):
        """PREFILL: to ``tcu.fill_margin`` before the learnt kiss point, at rest (FILLED)."""
        p, v, a = self.plan.trajectory.sample(t)
        kiss = self.adapt.learnt.kiss_position if self.torque_mode else \
            self.config.kiss_position_nominal
        end = kiss - self.tcu.fill_margin
        duration = self._fill_duration(end - p) if self.torque_mode else \
            self._approach_duration(end - p)
        self._end_engagement(learn=False)
        self.kiss_detected = False
        self.plan = _Plan(Quintic(t, duration, p, v0=v, a0=a, end=end), 'fill')
        self._enter(State.FILLED, f'filled at {end:.3f} rad, {self.tcu.fill_margin:g} rad '
                                  f'before the kiss point, in {duration:.3f} s')

    def _profile_peak_speed(self, profile, mu):
        """Return the largest motor speed a torque profile asks for [rad/s]."""
        n = 200
        peak = 0.0
        for k in range(n + 1):
            torque, rate, _ = profile.sample(profile.t0 + profile.duration * k / n)
            peak = max(peak, abs(self.torque_map.travel(torque, mu)[1] * rate))
        return peak

    def _launch_torque(self, torque, duration, t):
        """LAUNCH in torque mode: fill, contact transition, torque phase (core/tcu.py)."""
        tcu, learnt = self.tcu, self.adapt.learnt
        mu, kiss = learnt.friction_coefficient, learnt.kiss_position
        last = self._last
        if tcu.torque_source == 'engine' and last is not None and \
                not _finite(last.engine_torque):
            return self.reject('tcu.torque_source engine: no engine torque in the measurements '
                               "(drivetrain_state joint 'engine'); use tcu.torque_source "
                               'sensor on a rig without it')
        capacity = min(self.config.max_target_torque, self.torque_map.capacity(mu))
        if torque > capacity:
            return self.reject(f'target_torque {torque:g} N*m above the capacity '
                               f'{capacity:g} N*m at the learnt mu {mu:.3f}')
        reverse = last is not None and last.input_speed - last.output_speed < 0.0
        hold = holding_capacity(self.params, tcu, mu, reverse)
        if torque > hold:
            return self.reject(f'target_torque {torque:g} N*m: the motor can hold at most '
                               f'{hold:.3g} N*m while slipping '
                               f'{"in reverse (de-energizing)" if reverse else "forward"} '
                               f'(tcu.speed_margin {tcu.speed_margin:g} of its stall torque)')
        p, v, a = self.plan.trajectory.sample(t)
        phase = self._phase
        in_contact = phase is not None and self.state in (State.SLIPPING, State.ENGAGED,
                                                          State.HOLDING)
        if in_contact:
            now_torque, now_rate, _ = phase.profile.sample(t)
            if self.state == State.HOLDING:
                now_rate = 0.0
            profile = TorqueProfile(t, duration, now_torque, torque, now_rate, tcu.blend_time)
        else:
            rate = min(tcu.contact_speed / self.torque_map.initial_slope(mu),
                       torque / duration)
            profile = TorqueProfile(0.0, duration, 0.0, torque, rate, tcu.blend_time)
        peak = self._profile_peak_speed(profile, mu)
        limit = max_stroke_speed(self.params, tcu)
        if peak > limit:
            return self.reject(f'a ramp to {torque:g} N*m in {duration:g} s needs {peak:.1f} '
                               f'rad/s of motor speed, above the {limit:.1f} rad/s the supply '
                               f'allows (tcu.speed_margin {tcu.speed_margin:g} of U/k_e); '
                               f'engage_time {duration * peak / limit:.3g} s or more')
        self.target_torque, self.engage_time = torque, duration
        self._sync_since = None
        if in_contact:
            new = TorquePhase(profile, phase.kiss, phase.mu, self.torque_map)
            new.trim = phase.trim
            self._phase = new
            self.plan = _Plan(new, 'torque')
            self._enter(State.SLIPPING, f'torque phase: {now_torque:.3g} -> {torque:g} N*m '
                                        f'in {duration:g} s')
            self.command_accepted = True
            return True, self.detail
        # From open: fill (quintic ending at the contact speed), constant speed through the
        # learnt kiss point, where the torque phase takes over at that same speed.
        speed = profile.start_rate * self.torque_map.initial_slope(mu)
        fill_end = kiss - tcu.fill_margin
        room = 0.5 * speed * tcu.blend_time
        if fill_end - p >= room:
            p1, fill_time = fill_end, self._fill_duration(fill_end - p)
        else:                        # already near: accelerate to the contact speed first
            p1, fill_time = p + room, tcu.blend_time
        limit_position = kiss + self.config.kiss_search_overtravel
        fill = FillTrajectory(t, fill_time, p, v, a, p1, speed, limit_position)
        t_kiss = max(fill.time_at(kiss), fill.t_fill)
        profile = TorqueProfile(t_kiss, duration, 0.0, torque, profile.start_rate,
                                tcu.blend_time)
        self._phase = TorquePhase(profile, max(kiss, fill.sample(t_kiss)[0]), mu,
                                  self.torque_map)
        self._end_engagement(learn=False)
        self.adapt.begin()
        self.kiss_detected = False
        self._above = 0
        self._fill = fill
        self.plan = _Plan(_Switch(fill, self._phase, t_kiss), 'fill')
        self._enter(State.APPROACH, f'fill in {fill_time:.3f} s, contact at {speed:.2f} rad/s, '
                                    f'then {torque:g} N*m in {duration:g} s')
        self.command_accepted = True
        return True, self.detail

    def _start_from(self, t, position):
        """
        Take over a motor that is not at home at the first measurement: release from there.

        A supervisor restarted while the clutch was closed (a crash, ``kill -9``) would
        otherwise command home in one step: the motor jumps, the clutch opens with the
        whole tracking error and TRACKING latches. Beyond half the travel from home to the
        kiss point, the target starts at the measured position and goes home over
        ``release_time``, as a DISENGAGE would.
        """
        cfg = self.config
        if abs(position - cfg.home) <= 0.5 * cfg.home_offset:
            return
        duration = self.tcu.release_time if self.torque_mode else cfg.release_time
        self.plan = _Plan(Quintic(t, duration, position, end=cfg.home), 'release')
        self._enter(State.RELEASING, f'started with the motor at {position:.3f} rad, '
                                     f'{position - cfg.home:.3f} rad from home: releasing')

    def _end_engagement(self, learn):
        """Close the adaptation's engagement (learn from it only if ``learn``)."""
        if self.adapt.active:
            self.adapt.finish(learn=learn)

    def _step_torque(self, t, meas, slip):
        """One sample of the torque mode: estimators, contact, phase switch, correction."""
        cfg, tcu, adapt = self.config, self.tcu, self.adapt
        dt = t - self._prev_t if t > self._prev_t else 0.0
        # The clutch torque's magnitude: its sign is the slip's (reverse: negative).
        estimate = abs(adapt.torque_estimate(meas))
        if adapt.active:
            fill = self._fill
            learn = (self.state == State.APPROACH and t >= fill.t_fill + 0.02 and
                     fill.sample(t)[0] < adapt.learnt.kiss_position - 0.3 * tcu.fill_margin)
            adapt.step(meas, learn, slip)
            if adapt.detected_kiss is not None:
                self.kiss_position = adapt.detected_kiss
            if not self.kiss_detected:
                # Contact: the detector's confirmation, or the torque estimate's onset.
                self._above = self._above + 1 if estimate > cfg.kiss_torque_threshold else 0
                if adapt.contact_flagged or self._above >= cfg.kiss_confirm_samples:
                    self.kiss_detected = True
                    if adapt.detected_kiss is None:
                        self.kiss_position = meas.motor_position
        phase = self._phase
        if self.state == State.APPROACH and phase is not None and t >= phase.t0:
            self.plan = _Plan(phase, 'torque')
            self._enter(State.SLIPPING, f'torque phase at the learnt kiss point '
                                        f'{phase.kiss:.3f} rad: {self.target_torque:g} N*m in '
                                        f'{self.engage_time:g} s')
        if self.state == State.SLIPPING and phase is not None:
            target = phase.torque_target(t)
            self.torque_target = target
            if abs(slip) > cfg.slip_threshold and target > 0.0:
                limit = tcu.trim_limit * self.target_torque
                phase.trim = min(max(phase.trim + tcu.torque_gain * (target - estimate) * dt,
                                     -limit), limit)
            if not self.kiss_detected and \
                    meas.motor_position > adapt.learnt.kiss_position + cfg.kiss_search_overtravel:
                self._fault(t, Fault.KISS_NOT_FOUND,
                            f'no contact (motor load or torque estimate) within '
                            f'{cfg.kiss_search_overtravel:g} rad past the learnt kiss point')
                return
            if self.kiss_detected:
                self._synchronize(t, slip)
            else:
                self._sync_since = None

    def _synchronize(self, t, slip):
        """In contact: ENGAGED once |slip| stays below ``slip_threshold`` for ``sync_dwell``."""
        cfg = self.config
        if abs(slip) >= cfg.slip_threshold:
            self._sync_since = None
            return
        self._sync_since = t if self._sync_since is None else self._sync_since
        if t - self._sync_since >= cfg.sync_dwell:
            self._end_engagement(learn=True)
            self._enter(State.ENGAGED, f'engaged: slip below {cfg.slip_threshold:g} '
                                       f'rad/s for {cfg.sync_dwell:g} s')

    # --- helpers ------------------------------------------------------------

    def _approach(self, t, p, v, a):
        """
        Plan the approach to the nominal kiss point from the target state (p, v, a) at t.

        At the nominal approach speed (``approach_time`` for the ``home_offset`` from
        home, in proportion from elsewhere), in one quintic if it stays within the
        travel between home (or the start) and the kiss point; otherwise, e.g. for a
        LAUNCH while RELEASING, a smooth stop over ``hold_time`` comes first, as HOLD's:
        one quintic from -9 rad/s over the 5 s approach swung 12 rad below home into
        the end stop, and the tracking error latched FAULT TRACKING.
        """
        cfg = self.config
        kiss = cfg.kiss_position_nominal
        low, high = min(p, cfg.home), max(p, kiss)      # the travel between here and there

        def move(t, p, v, a):
            return Quintic(t, self._approach_duration(kiss - p), p, v0=v, a0=a, end=kiss)
        direct = move(t, p, v, a)
        lowest, highest = direct.extent()
        margin = 1e-3 * max(cfg.home_offset, 1.0)
        if lowest >= low - margin and highest <= high + margin:
            return direct
        # The start state would swing the target out of that travel: stop first.
        stop = min(max(p + 0.5 * v * cfg.hold_time, low), high)
        halt = Quintic(t, cfg.hold_time, p, v0=v, a0=a, end=stop)
        return Sequence((halt, move(halt.t_end, stop, 0.0, 0.0)))

    def _approach_duration(self, distance):
        """Return the approach time over ``distance`` [rad]: ``approach_time`` in proportion."""
        cfg = self.config
        share = abs(distance) / cfg.home_offset if cfg.home_offset > 0.0 else 1.0
        return max(cfg.hold_time, cfg.approach_time * min(1.0, share))

    def clamp_position(self):
        """Motor position of the clamp for the current target torque [rad]."""
        kiss = self.kiss_position if self.kiss_detected else self.config.kiss_position_nominal
        return kiss + self.characteristic.travel_for(self.target_torque)

    def _enter(self, state, detail):
        self.state = state
        self.detail = detail

    def _release(self, t, why, learn=True):
        p, v, a = self.plan.trajectory.sample(t)
        duration = self.tcu.release_time if self.torque_mode else self.config.release_time
        self._end_engagement(learn)
        self._phase = None
        self.torque_target = math.nan
        self.plan = _Plan(Quintic(t, duration, p, v0=v, a0=a, end=self.config.home),
                          'release')
        self._sync_since = None
        self._enter(State.RELEASING, why)

    def _fault(self, t, code, why):
        if self.state == State.FAULT:
            return
        self._release(t, why, learn=False)
        self.fault = code
        self.fault_time = t
        self._enter(State.FAULT, f'FAULT {code.name}: {why}')
        self.fault_detail = self.detail

    def target_at(self, t):
        """Return the planned (position, velocity, acceleration) at time ``t``."""
        return self.plan.trajectory.sample(t)

    def report_fault(self, t, why, code=Fault.EXTERNAL):
        """
        Latch a fault from outside the state machine.

        :param t: time [s]
        :param why: the reason, e.g. ``/clutch/can_bridge: no valid encoder frame ...``
        :param code: :attr:`Fault.EXTERNAL` (another node's safe state) or
            :attr:`Fault.INTERNAL` (an exception in the supervisor node)
        """
        self._fault(t, Fault(code), why)

    def explain_stale(self, t, why):
        """
        Name the cause of a STALE_SENSORS fault: the sensors' source reported its own fault.

        Silent sensors are a symptom; the node that publishes them (the CAN
        bridge, the plant) knows why it stopped (no encoder frame, a lost
        connection) and says so on ``safe_state``. Its watchdog is meant to act
        first (``receive_timeout`` below ``sensor_timeout``); when its report
        comes after this watchdog's FAULT anyway (a loaded machine, the order
        of callbacks), within ``sensor_timeout`` of it, the latched fault becomes
        EXTERNAL with that report as its reason, and the stale finding stays in
        the detail. Nothing else changes (the release home runs on).

        :param t: time of the report [s]
        :param why: the report, e.g. ``/clutch/can_bridge: no valid encoder frame ...``
        :return: True if the fault was renamed; False (nothing changed) otherwise
        """
        if self.state != State.FAULT or self.fault != Fault.STALE_SENSORS or \
                self.fault_time is None or not _finite(t) or \
                t - self.fault_time > self.config.sensor_timeout:
            return False
        stale = self.fault_detail[len('FAULT '):]
        self.fault = Fault.EXTERNAL
        self._enter(State.FAULT, f'FAULT EXTERNAL: {why}; latched first as {stale}')
        self.fault_detail = self.detail
        return True

    def check_stale(self, t, lookahead=0.0):
        """
        Latch the stale-sensor fault if the last measurement is too old at time ``t``.

        After a RESET the clock starts again at the RESET: the sensors, away until
        then perhaps (the actuator reactivated a moment before), have
        ``sensor_timeout`` from it to come back.

        :param t: time of the check [s]
        :param lookahead: time to the next check [s]: latch already when the measurement
            will be older than ``sensor_timeout`` by then (the watchdog's period), so the
            FAULT comes within the timeout
        :return: whether a FAULT is latched
        """
        if not (_finite(lookahead) and lookahead > 0.0):
            lookahead = 0.0
        lookahead = min(lookahead, self.config.sensor_timeout)
        fresh = None if self._last is None else max(self._last.time, self._fresh_from)
        if fresh is not None and t - fresh + lookahead > self.config.sensor_timeout:
            ahead = f'; the watchdog acts {1e3 * lookahead:.0f} ms ahead' if lookahead else ''
            self._fault(t, Fault.STALE_SENSORS,
                        f'joint_states {1e3 * (t - self._last.time):.0f} ms old (timeout '
                        f'{1e3 * self.config.sensor_timeout:.0f} ms{ahead})')
        return self.state == State.FAULT

    # --- the periodic update ------------------------------------------------

    def step(self, meas, t=None):
        """
        Advance the state machine with one measurement; return the :class:`Status`.

        :param meas: :class:`Measurement` of this sample
        :param t: current time [s] (default: ``meas.time``); used for staleness
        """
        cfg = self.config
        if t is None or not _finite(t):
            t = meas.time if _finite(meas.time) else self._t
        self._prev_t, self._t = self._t, t
        values = (meas.motor_position, meas.input_speed, meas.output_speed, meas.input_torque,
                  meas.output_torque, meas.time)
        if not _all_finite(values):
            self._fault(t, Fault.NON_FINITE_MEASUREMENT, 'non-finite measurement')
            meas = self._last or Measurement(t, cfg.home)
        elif (why := implausible_measurement(meas)):
            self._fault(t, Fault.NON_FINITE_MEASUREMENT, why)
            meas = self._last or Measurement(t, cfg.home)
        else:
            if self._last is None and self.state == State.DISENGAGED and \
                    self.plan.kind == 'home':
                self._start_from(t, meas.motor_position)
            self._last = meas
        self.check_stale(t)
        target = self.plan.trajectory.sample(t)
        slip = meas.input_speed - meas.output_speed
        torque = max(abs(meas.input_torque), abs(meas.output_torque))
        error = target[0] - meas.motor_position

        if self.torque_mode:
            self._step_torque(t, meas, slip)
        else:
            self._step_position(t, meas, torque, slip)
        if self.state == State.RELEASING and t >= self.plan.trajectory.t_end:
            self._enter(State.DISENGAGED, 'disengaged at home')

        if self.state != State.FAULT and abs(error) > cfg.tracking_fault_error:
            self._track_since = t if self._track_since is None else self._track_since
            if t - self._track_since >= cfg.tracking_fault_time:
                self._fault(t, Fault.TRACKING, f'position error {error:.3f} rad beyond '
                                               f'{cfg.tracking_fault_error:g} rad for '
                                               f'{cfg.tracking_fault_time:g} s')
        else:
            self._track_since = None

        return self.status(t)

    @property
    def time(self):
        """Time of the last step or command [s]."""
        return self._t

    @property
    def sync_since(self):
        """
        Time the slip fell below ``slip_threshold`` for the current synchronization [s], or None.

        Set while SLIPPING with the kiss point detected, and kept from ENGAGED on until
        the next stroke or release: in ENGAGED it is the start of the stay below the
        threshold that lasted ``sync_dwell`` (the lock-up time, as
        :func:`clutch_actuator.core.kpi.sync_time` finds it in a recording). None
        while SLIPPING with the slip above the threshold.
        """
        return self._sync_since

    @property
    def last_measurement(self):
        """Return the last finite :class:`Measurement`, or None."""
        return self._last

    def status(self, t=None):
        """
        Return the :class:`Status` at time ``t`` without advancing the state machine.

        :param t: time [s] (default: the last step's time)
        """
        t = self._t if t is None else t
        meas = self._last or Measurement(t, self.config.home)
        target = self.plan.trajectory.sample(t)
        torque = max(abs(meas.input_torque), abs(meas.output_torque))
        clear = meas.motor_position < self.config.kiss_position_nominal - \
            0.5 * self.config.home_offset
        motor_off = (self.state == State.FAULT and t >= self.plan.trajectory.t_end and clear
                     and torque < self.config.open_torque)
        learnt = self.adapt.learnt
        estimate = self.adapt.estimate if self.torque_mode else meas.output_torque
        return Status(self.state, target, motor_off, meas.input_speed - meas.output_speed,
                      estimate, target[0] - meas.motor_position, self.kiss_detected,
                      self.kiss_position, int(self.fault), self.detail, self.command_count,
                      self.command_accepted, self.torque_target, learnt.kiss_position,
                      learnt.friction_coefficient, learnt.engagements)

    @property
    def torque_phase(self):
        """Return the engagement's :class:`~clutch_actuator.core.tcu.TorquePhase`, or None."""
        return self._phase

    @property
    def learnt(self):
        """Return the TCU's :class:`~clutch_actuator.core.adaptation.LearntState`."""
        return self.adapt.learnt

    @property
    def learnt_changes(self):
        """How often the learnt state changed (the node saves the state file on a change)."""
        return self.adapt.changes

    def kiss_window(self):
        """Return the (lowest, highest) motor position a kiss point can be detected at [rad]."""
        cfg = self.config
        return (cfg.home - cfg.tracking_fault_error,
                cfg.kiss_position_nominal + cfg.kiss_search_overtravel + cfg.tracking_fault_error)

    def _detect_kiss(self, t, meas, torque):
        cfg = self.config
        if torque > cfg.kiss_torque_threshold:
            if self._above < 0:
                return                   # not seen open since the LAUNCH: no onset yet
            if self._above == 0:
                self._first_above = meas.motor_position
            self._above += 1
            if self._above >= cfg.kiss_confirm_samples:
                travel = self.characteristic.travel_for(cfg.kiss_torque_threshold)
                low, high = self.kiss_window()
                kiss = self._first_above - travel
                if not low <= kiss <= high:
                    self._fault(t, Fault.KISS_NOT_FOUND,
                                f'torque onset at {kiss:.6g} rad, outside the kiss search '
                                f'window [{low:g}, {high:g}] rad')
                    return
                self.kiss_detected = True
                self.kiss_position = kiss
                if self.state == State.SLIPPING:
                    p, v, a = self.plan.trajectory.sample(t)
                    # At most the stroke time (more only if time went backwards).
                    remaining = min(max(self.plan.trajectory.t_end - t, 0.2 * self.engage_time),
                                    self.engage_time)
                    self.plan = _Plan(Quintic(t, remaining, p, v0=v, a0=a,
                                              end=self.clamp_position()), 'stroke')
                    self.detail = (f'kiss point at {self.kiss_position:.3f} rad; stroke to '
                                   f'{self.target_torque:g} N*m')
        else:
            self._above = 0

    def _start_stroke(self, t):
        p, v, a = self.plan.trajectory.sample(t)
        if self.kiss_detected:
            end = self.clamp_position()
            why = f'kiss point at {self.kiss_position:.3f} rad; stroke to ' \
                  f'{self.target_torque:g} N*m'
        else:
            # Not in contact yet: search at most kiss_search_overtravel past the nominal
            # kiss point; contact re-plans the stroke to the clamp, none latches FAULT.
            end = self.config.kiss_position_nominal + self.config.kiss_search_overtravel
            why = f'stroke to {self.target_torque:g} N*m from the nominal kiss point'
        self.plan = _Plan(Quintic(t, self.engage_time, p, v0=v, a0=a, end=end), 'stroke')
        self._sync_since = None
        self._enter(State.SLIPPING, why)


class _Switch:
    """Two trajectories: ``first`` before ``t_switch``, ``second`` from then on."""

    def __init__(self, first, second, t_switch):
        self.first, self.second, self.t_switch = first, second, t_switch
        self.t0 = first.t0

    @property
    def t_end(self):
        return self.second.t_end

    def sample(self, t):
        return self.first.sample(t) if not t >= self.t_switch else self.second.sample(t)


def _finite(x):
    """Return whether ``x`` is a finite number (False for anything else)."""
    try:
        return math.isfinite(x)
    except (TypeError, OverflowError):
        return False


def _all_finite(values):
    """Return whether every value is a finite number (a loop: faster than all() on a generator)."""
    for x in values:
        if not _finite(x):
            return False
    return True


def implausible_measurement(meas):
    """
    Return why a finite measurement lies beyond :data:`MEASUREMENT_LIMITS`, or ''.

    ``motor_effort`` and ``engine_torque`` are optional signals (absent on a rig without
    them: NaN, which the torque mode's estimators skip); only a finite value beyond its
    limit counts.

    :param meas: :class:`Measurement` with finite required fields
    """
    for name, (limit, unit) in MEASUREMENT_LIMITS.items():
        value = getattr(meas, name)
        if not abs(value) <= limit and not math.isnan(value):
            return f'implausible measurement: {name} {value:.6g} {unit} beyond +-{limit:g} {unit}'
    return ''


__all__ = ['Action', 'Command', 'Fault', 'implausible_measurement', 'MEASUREMENT_LIMITS',
           'Measurement', 'State', 'Status', 'Supervisor', 'SupervisorConfig',
           'TorqueCharacteristic', 'TRANSITIONS']
