# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
``supervisor``: the TCU-style engagement state machine as a node.

Subscribes ``engagement_command`` (EngagementCommand), ``joint_states`` and
``drivetrain_state``; publishes ``position_target`` (PositionTarget) once per
TCU cycle (``target_period``, 10 ms), stamped one cycle ahead, so the
controller, which interpolates between consecutive targets, never waits for
one; and ``engagement_status`` (on every change and at ``status_rate``). The
state machine itself steps on every sample, so the kiss point and the
synchronization are found at the sensors' resolution; what it decides reaches
the controller with the next cycle's target, within two cycles (20 ms), as
from a TCU task. The controller's own safe states (stale or non-finite
sensors: 0 V) act at once.

Beside the topic, the node serves the ``engage`` action
(``clutch_actuator_interfaces/action/Engage``): a goal is a LAUNCH carried out
through the same command path as a command on ``engagement_command`` stamped
now; cancel releases (DISENGAGE on that path); a newer goal or topic command
replaces the active goal, as a LAUNCH while engaging replaces the last one
(:mod:`clutch_actuator.nodes.engage_action` has the whole behaviour).

A command whose header stamp lies in the future is carried out at the first
sample at or after that time (scenarios schedule commands exactly this way in
simulated time); a zero stamp means now. With ``lockstep`` a sample is handled
once both its joint_states and drivetrain_state have arrived. In real time a
watchdog timer latches FAULT when joint_states stop (``supervisor.sensor_timeout``);
a ``safe_state`` of another node latches FAULT EXTERNAL naming it. The actuator's
own watchdog (``receive_timeout``, 20 ms) is meant to act before this one (100
ms): when its report comes after a STALE_SENSORS FAULT anyway (a loaded machine),
the fault takes its reason (``Supervisor.explain_stale``), so the user reads the
cause (``/clutch/can_bridge: no valid encoder frame ...``), not the symptom.

The TCU mode (``tcu.*``, :class:`~clutch_actuator.core.tcu.TcuConfig`): ``tcu.mode``
``position`` is the paper's engagement (the default), ``torque`` the TCU's (fast fill,
contact transition, torque phase, adaptation). The measurements it needs come with
the samples: ``joint_states``' ``motor`` effort (k_t i_m, the contact detection) and
``drivetrain_state``'s ``engine`` joint effort (the ECU's engine torque, the clutch
torque estimate; NaN when the joint is absent, and then a LAUNCH with
``tcu.torque_source`` engine is rejected with the reason). What the TCU learns
(kiss point, mu) is kept in ``adaptation_state_file``: loaded at start (a missing,
corrupt or out-of-range file gives the calibration and a warning; a file that was
refused is kept beside, as ``<file>.refused``), saved after the sample or command that
changed it (FORGET, a learnt engagement) and at shutdown; a failing save is a warning.
``adaptation_reset`` true clears it at start, and setting it true at run time clears
it as FORGET does.
"""

import bisect
import collections
from dataclasses import fields
import math
import os
from pathlib import Path
import time

from clutch_actuator import graph
from clutch_actuator.core import adaptation
from clutch_actuator.core.supervisor import (
    Action, Command, Fault, Measurement, State, Supervisor, SupervisorConfig, TRANSITIONS)
from clutch_actuator.core.targets import TargetCadence
from clutch_actuator.core.tcu import TcuConfig
from clutch_actuator.core.watchdog import SilenceMonitor, watchdog_timing
from clutch_actuator.nodes.cli import node_main
from clutch_actuator.nodes.common import (
    COMMAND_QOS, CONTROL_QOS, declare_node_params, DiagnosticsPublisher, model_param_specs,
    model_params_from_values, ParamSpec, sec_to_ns, sec_to_stamp, set_stamp,
    stamp_to_sec, STATUS_QOS)
from clutch_actuator.nodes.engage_action import EngageActionServer
from clutch_actuator.nodes.guard import GUARD_SPECS, GuardedNode, SAFE_STATE_QOS
from clutch_actuator.nodes.realtime import apply_realtime, REALTIME_SPECS
from clutch_actuator_interfaces.msg import (
    EngagementCommand, EngagementStatus, PositionTarget, SafeState)
from rclpy.node import Node
from sensor_msgs.msg import JointState

TOPICS = graph.node_topics('supervisor')
ENGAGE_ACTION = graph.action('engage').name

WATCHDOG_PERIOD = 0.01      # real time: longest period of the sensor watchdog [s]

CONFIG_DOC = {
    'home_offset': 'home position this far before the nominal kiss point',
    'kiss_position_nominal': 'motor angle of the kiss point from calibration',
    'approach_time': 'duration of the approach from home to the kiss point',
    'default_target_torque': 'clutch torque of a LAUNCH whose target_torque is <= 0',
    'max_target_torque': 'largest target torque accepted (the capacity)',
    'default_engage_time': 'engagement stroke duration of a LAUNCH whose engage_time is <= 0',
    'min_engage_time': 'shortest engage_time accepted',
    'max_engage_time': 'longest engage_time accepted',
    'release_time': 'duration of the release back to home',
    'hold_time': 'duration of the smooth stop of HOLD',
    'slip_threshold': 'slip speed below which the clutch counts as synchronized',
    'sync_dwell': 'time the slip must stay below the threshold before ENGAGED',
    'kiss_torque_threshold': 'torque-sensor reading that marks the kiss point',
    'kiss_confirm_samples': 'consecutive samples above the threshold to confirm contact',
    'kiss_search_overtravel': 'stroke past the nominal kiss point without contact before '
                              'FAULT',
    'sensor_timeout': 'joint_states older than this latch FAULT',
    'tracking_fault_error': 'position error that, held for tracking_fault_time, latches FAULT',
    'tracking_fault_time': 'how long the position error may exceed its limit',
    'open_torque': 'with home reached and torque below this the clutch counts as open',
}


TCU_DOC = {
    'mode': "engagement: 'position' (the paper's: approach to the nominal kiss point, then a "
            "stroke) or 'torque' (the TCU's: fast fill to just short of the learnt kiss "
            'point, contact at a bounded speed, a clutch-torque profile, adaptation)',
    'adaptation': 'torque mode: learn the kiss point and the friction coefficient at every '
                  'engagement (false: use the learnt state as it is)',
    'torque_source': "torque mode: the clutch torque estimate, 'engine' (engine torque and "
                     "input-shaft speed, what a car has: drivetrain_state joint 'engine') or "
                     "'sensor' (the rig's torque sensors, a reference)",
    'fill_time': 'torque mode: fill from home to fill_margin before the learnt kiss point',
    'fill_margin': 'torque mode: the fill ends this far before the learnt kiss point; the '
                   'rest, at the contact speed',
    'contact_speed': 'torque mode: largest motor speed through the kiss point',
    'blend_time': 'torque mode: the torque rate goes from the contact rate to the cruise rate '
                  'and back to 0 over this',
    'torque_gain': 'torque mode: integral gain of the correction of the torque error against '
                   'the estimate',
    'trim_limit': "torque mode: the correction's largest share of the target torque",
    'kiss_gain': "torque mode: share of a detection's difference the learnt kiss point takes "
                 'per engagement',
    'speed_margin': 'torque mode: share of the no-load motor speed U/k_e a planned fill or '
                    'torque ramp may use',
    'release_time': 'torque mode: release from the clamp to home on DISENGAGE',
    'kiss_step_limit': 'torque mode: the learnt kiss point moves at most this far per '
                       'engagement (one bad detection cannot move it far)',
}


def _choices(choices):
    """Return a ParamSpec validator accepting only ``choices`` (strings)."""
    words = ' or '.join(f"'{c}'" for c in choices)

    def check(value):
        return None if value in choices else words
    return check


def _engagements(n):
    return f'{n} engagement' + ('' if n == 1 else 's')


def config_specs():
    """Return the ParamSpecs of the supervisor settings (SupervisorConfig, with ranges)."""
    default = SupervisorConfig()
    specs = []
    for f in fields(SupervisorConfig):
        lo, hi, unit = SupervisorConfig.RANGES[f.name]
        specs.append(ParamSpec(f'supervisor.{f.name}', getattr(default, f.name),
                               CONFIG_DOC[f.name], unit, (lo, hi), read_only=True,
                               integer=isinstance(getattr(default, f.name), int)))
    return specs


def tcu_specs():
    """Return the ParamSpecs of the TCU engagement (``tcu.*``, TcuConfig, read-only)."""
    default = TcuConfig()
    specs = []
    for f in fields(TcuConfig):
        value = getattr(default, f.name)
        if f.name in TcuConfig.RANGES:
            lo, hi, unit = TcuConfig.RANGES[f.name]
            specs.append(ParamSpec(f'tcu.{f.name}', value, TCU_DOC[f.name], unit, (lo, hi),
                                   read_only=True))
        elif isinstance(value, str):
            specs.append(ParamSpec(f'tcu.{f.name}', value, TCU_DOC[f.name],
                                   TcuConfig.UNITS[f.name], None, read_only=True,
                                   validator=_choices(TcuConfig.CHOICES[f.name])))
        else:
            specs.append(ParamSpec(f'tcu.{f.name}', value, TCU_DOC[f.name],
                                   TcuConfig.UNITS[f.name], None, read_only=True))
    return specs


def tcu_config_from_values(values):
    """Build the :class:`TcuConfig` from the node's ``tcu.*`` values."""
    return TcuConfig(**{f.name: values[f'tcu.{f.name}'] for f in fields(TcuConfig)})


NODE_SPECS = [
    ParamSpec('status_rate', 10.0, 'steady publishing rate of engagement_status', 'Hz',
              (0.1, 1000.0), read_only=True),
    ParamSpec('target_period', 0.01, 'TCU cycle: position_target is published every this '
              'long, one cycle ahead (the controller interpolates between the samples)', 's',
              (1e-4, 0.1), read_only=True),
    ParamSpec('lockstep', False, 'handle each sample once joint_states and drivetrain_state '
              'of that sample have arrived (simulated time)', '-', None, read_only=True),
    ParamSpec('stamp_tolerance', 1.0, 'a sensor sample stamped further than this from the '
              "node's clock (lockstep: from the last sample), either way, is rejected and "
              'counted', 's', (1e-3, 3600.0), read_only=True),
    ParamSpec('max_command_lead', 600.0, 'a command stamped further ahead than this is '
              'rejected (a stamp ahead schedules the command at that time)', 's',
              (0.0, 86400.0), read_only=True),
    ParamSpec('adaptation_state_file', '', 'JSON file of what the TCU learnt (kiss point, '
              'friction coefficient): loaded at start (missing, corrupt or out of range: the '
              'calibration and a warning), saved on every change and at shutdown '
              "('': kept in memory only)", '-', None, read_only=True),
    ParamSpec('adaptation_reset', False, 'true at start: clear the learnt state (the '
              'calibration, written to adaptation_state_file); set to true at run time: '
              'clear it as the FORGET command does (refused with its reason while an '
              'engagement uses it)', '-', None),
] + GUARD_SPECS + REALTIME_SPECS


def parameter_specs():
    """Return the ParamSpecs of ``supervisor``: the model tree, its configuration, settings."""
    return model_param_specs() + config_specs() + tcu_specs() + NODE_SPECS


class SupervisorNode(GuardedNode, Node):
    """Thin adapter around :class:`Supervisor`."""

    def __init__(self, node_name='supervisor', topics=None, qos=CONTROL_QOS,
                 engage_action=ENGAGE_ACTION, **kwargs):
        """
        Create the node.

        :param node_name: ROS node name
        :param topics: overrides of the topic names in :data:`TOPICS`
        :param qos: QoS of the control-rate topics
        :param engage_action: name of the ``Engage`` action served
        :param kwargs: passed to ``rclpy.node.Node``
        """
        super().__init__(node_name, **kwargs)
        topics = {**TOPICS, **(topics or {})}
        self.topics = topics
        specs = parameter_specs()
        values = declare_node_params(self, specs, on_change=self._on_change)
        self.init_guard(values['handle_exceptions'])
        self.realtime = apply_realtime(values, self.get_logger())
        params = model_params_from_values(values)
        config = SupervisorConfig(**{f.name: values[f'supervisor.{f.name}']
                                     for f in fields(SupervisorConfig)})
        tcu = tcu_config_from_values(values)
        self.state_file = Path(values['adaptation_state_file']) \
            if values['adaptation_state_file'] else None
        self.save_stats = {'saves': 0, 'save_failures': 0, 'longest_save_ms': 0.0}
        self.save_problem = ''          # why the last save failed ('' when it did not)
        self.load_warning = ''          # why the state file was not taken ('' when it was)
        self.state_at_start = 'the calibration (no adaptation_state_file)'
        learnt = self._load_learnt(params, config, values['adaptation_reset'])
        self.sup = Supervisor(params, config, tcu, learnt)
        self.saved_changes = self.sup.learnt_changes
        if values['adaptation_reset']:
            self.saved_changes = -1     # the calibration goes into the file now
            self._save_learnt('adaptation_reset at start')
        self.dt = params.sensors.sample_period
        self.lockstep = bool(values['lockstep'])
        self.stamp_tolerance = values['stamp_tolerance']
        self.max_command_lead = values['max_command_lead']
        self.rejected_stamps = collections.Counter()   # topic -> samples rejected
        # Real time: silence of joint_states judged by timely watchdog ticks only.
        # Checks at least 4 times per timeout, FAULT two checks ahead (watchdog_timing).
        self.watchdog_period, self.watchdog_lookahead = watchdog_timing(
            config.sensor_timeout, 1e-3, WATCHDOG_PERIOD)
        self.silence = SilenceMonitor(config.sensor_timeout, 2.5 * self.watchdog_period)
        self.status_every = max(1, round(1.0 / (values['status_rate'] * self.dt)))
        # How far ahead a target is stamped: the TCU cycle in whole samples.
        self.horizon = max(1, round(values['target_period'] / self.dt)) * self.dt
        self.cadence = TargetCadence(self.horizon, self.dt)
        self.joints = collections.OrderedDict()     # stamp -> (position, effort) (lockstep)
        self.drive = collections.OrderedDict()      # stamp -> (w_in, w_out, T_in, T_out, T_e)
        self.latest_drive = (0.0, 0.0, 0.0, 0.0, math.nan)
        self.pending = []                           # scheduled commands (stamp, seq, msg)
        self.sequence = 0           # position_target sequence
        self.scheduled = 0          # scheduled commands, in arrival order
        self.samples = 0
        self.last_key = None
        self.last_status = None
        self._target_msg = PositionTarget()         # rewritten by every publish
        self.pub_target = self.create_publisher(PositionTarget, topics['position_target'], qos)
        self.pub_status = self.create_publisher(EngagementStatus, topics['engagement_status'],
                                                STATUS_QOS)
        self.create_subscription(EngagementCommand, topics['engagement_command'],
                                 self._on_command, COMMAND_QOS)
        self.create_subscription(JointState, topics['joint_states'], self._on_joints, qos)
        self.create_subscription(JointState, topics['drivetrain_state'], self._on_drive, qos)
        self.create_subscription(SafeState, topics['safe_state'], self._on_safe_state,
                                 SAFE_STATE_QOS)
        if not self.lockstep:
            self.create_timer(self.watchdog_period, self._watchdog)
        self.watch_single_writers([topics[key] for key in
                                   graph.checked_topics('supervisor', self.lockstep)])
        # The Engage action: an adapter over the command path of engagement_command.
        self.engage = EngageActionServer(self, engage_action, self._command_from_action,
                                         guard=self.guarded)
        self.diagnostics = DiagnosticsPublisher(self, f'{self.get_name()}: engagement '
                                                      'supervisor')
        self.diagnostics.set_callback(self._diagnose)

    # --- the learnt state (core/adaptation.py) ------------------------------

    def _load_learnt(self, params, config, reset):
        """
        Return the learnt state to start from: the state file's, or the calibration.

        Never raises for the file: what is wrong is a warning. A file that was read but
        refused is renamed ``<file>.refused`` (kept for a look; the next save writes a new
        one).
        """
        log = self.get_logger()
        if reset:
            log.info('adaptation_reset: starting from the calibration (the learnt state is '
                     'cleared)')
            self.state_at_start = 'the calibration (adaptation_reset)'
            return adaptation.defaults(params, config)
        if self.state_file is None:
            return None
        state, warning = adaptation.load(self.state_file, params, config)
        if not warning:
            self.state_at_start = f'loaded from {self.state_file}'
            log.info(f'{self.state_file}: learnt kiss point {state.kiss_position:.4f} rad, '
                     f'mu {state.friction_coefficient:.4f} over '
                     f'{_engagements(state.engagements)}')
            return state
        if self.state_file.exists():
            kept = self.state_file.with_name(self.state_file.name + '.refused')
            try:
                os.replace(self.state_file, kept)
                warning += f' (the file is kept as {kept})'
            except OSError as err:
                warning += f' (cannot keep it as {kept}: {err.strerror or err})'
        self.load_warning = warning
        self.state_at_start = f'the calibration: {warning}'
        log.warning(warning)
        return state

    def _save_learnt(self, why, retry=False):
        """
        Write the learnt state to the state file if it changed since the last write.

        :param retry: write again if the last write failed (at shutdown); otherwise a failed
            write is tried again only at the next change
        """
        changes = self.sup.learnt_changes
        if changes == self.saved_changes and not (retry and self.save_problem):
            return
        self.saved_changes = changes
        if self.state_file is None:
            return
        state = self.sup.learnt
        started = time.monotonic()
        try:
            adaptation.save(self.state_file, state)
        except OSError as err:
            self.save_stats['save_failures'] += 1
            self.save_problem = (f'{self.state_file}: cannot save the learnt clutch state '
                                 f'({err.strerror or err}); it is kept in memory only')
            self.get_logger().warning(self.save_problem)
            return
        ms = 1e3 * (time.monotonic() - started)
        self.save_stats['saves'] += 1
        self.save_stats['longest_save_ms'] = max(self.save_stats['longest_save_ms'], ms)
        self.save_problem = ''
        self.get_logger().info(f'{self.state_file}: learnt state saved ({why}): kiss point '
                               f'{state.kiss_position:.4f} rad, mu '
                               f'{state.friction_coefficient:.4f}, '
                               f'{_engagements(state.engagements)} ({ms:.1f} ms)')

    def _on_change(self, changes):
        """Take ``adaptation_reset`` set to true at run time: FORGET through the command path."""
        if changes.get('adaptation_reset') is True:
            msg = EngagementCommand(command=EngagementCommand.FORGET)
            ok, detail = self._apply(msg, self._reference_time(), 'adaptation_reset')
            if not ok:
                return f'adaptation_reset: {detail}'
        return None

    # --- inputs -------------------------------------------------------------

    def _now(self):
        return self.get_clock().now().nanoseconds * 1e-9

    def _reference_time(self):
        """Time a received stamp is compared with: the clock, or in lockstep the last sample."""
        return self.sup.time if self.lockstep else self._now()

    def _stamp_ok(self, topic, stamp, reference):
        """
        Return True if a sensor stamp lies within ``stamp_tolerance`` of the node's time.

        :param reference: :meth:`_reference_time`, read once by the caller
        """
        if abs(stamp - reference) <= self.stamp_tolerance:
            return True
        self.rejected_stamps[topic] += 1
        self.get_logger().warning(
            f'{topic}: sample stamped {stamp:.6f} s rejected: more than stamp_tolerance = '
            f'{self.stamp_tolerance:g} s from {reference:.6f} s '
            f'({sum(self.rejected_stamps.values())} rejected so far)',
            throttle_duration_sec=1.0)
        return False

    def _on_command(self, msg):
        t_cmd = stamp_to_sec(msg.header.stamp)
        # Real time: the node's clock, so a command is carried out even while no
        # sample comes (a RESET after the plant died); lockstep: the last sample.
        now = self._reference_time()
        if t_cmd > now + self.max_command_lead:
            self._answer(False, self.sup.refuse(
                f'command stamped {t_cmd:.3f} s, more than max_command_lead = '
                f'{self.max_command_lead:g} s ahead of {now:.3f} s'), msg)
            return
        if t_cmd > 0.0 and (self.samples == 0 or t_cmd > now + 1e-9):
            bisect.insort(self.pending, (t_cmd, self.scheduled, msg))
            self.scheduled += 1
            return
        self._apply(msg, now)

    def _apply_due(self, t):
        """Carry out the scheduled commands stamped at or before ``t``."""
        while self.pending and self.pending[0][0] <= t + 1e-9:
            _, _, msg = self.pending.pop(0)
            self._apply(msg, t)

    def _apply(self, msg, t, source=None):
        """
        Carry out one command: the one path of the topic and of the Engage action.

        :param msg: EngagementCommand
        :param t: time to carry it out at [s]
        :param source: None for ``engagement_command``; ``'goal'`` or ``'cancel'`` for
            the action's own commands (:meth:`_command_from_action`)
        :return: (accepted, detail)
        """
        conflict = self.writer_conflict_reason()
        if conflict and msg.command not in (EngagementCommand.DISENGAGE,
                                            EngagementCommand.RESET):
            # Another supervisor (or plant) shares the topics: no engagement now.
            refused = self.sup.refuse(f'{conflict}: only DISENGAGE and RESET are taken '
                                      'until one writer remains')
            self._answer(False, refused[1], msg, t, source)
            return refused
        before = self.sup.state
        ok, detail = self.sup.command(msg.command, msg.target_torque, msg.engage_time, t)
        if ok and msg.command == EngagementCommand.RESET and not self.lockstep:
            # as Supervisor's stale clock: the sensors get sensor_timeout from the RESET
            self.silence.restart(self._now())
        if ok and source is None:
            # A command from the topic that changes the engagement replaces an active goal.
            self.engage.on_command(msg.command, TRANSITIONS[before][Command(msg.command)]
                                   not in (Action.KEEP, Action.FORGET))
        self._answer(ok, detail, msg, t, source)
        self._save_learnt(f'command {msg.command}')
        return ok, detail

    def _command_from_action(self, code, target_torque, engage_time, source):
        """
        Carry out a command of the Engage action now, as one on the topic stamped now.

        :return: (accepted, detail, the time it was carried out at [s])
        """
        msg = EngagementCommand(command=int(code), target_torque=float(target_torque),
                                engage_time=float(engage_time))
        t = self._reference_time()
        ok, detail = self._apply(msg, t, source)
        return ok, detail, t

    def on_writer_conflicts(self):
        """Latch FAULT EXTERNAL naming the second writer if it appears while engaging."""
        conflict = self.writer_conflict_reason()
        if conflict and self.sup.state not in (State.DISENGAGED, State.FAULT):
            t = self._reference_time()
            self.sup.report_fault(t, conflict, Fault.EXTERNAL)
            self._publish_safe(t)

    def _answer(self, ok, detail, msg, t=None, source=None):
        # One log call site per severity: rclpy refuses a call site whose severity changes.
        if source is None:
            what = f'command {msg.command}'
        elif source == 'adaptation_reset':
            what = f'{source} (command {msg.command})'
        else:
            what = f'{ENGAGE_ACTION} {source} (command {msg.command})'
        if ok:
            self.get_logger().info(f'{what}: {detail}')
        else:
            self.get_logger().warning(f'{what}: {detail}')
        # Answered even before the first sample, so the sender learns the outcome.
        self._publish_status(self.sup.status(t), force=True)

    def _on_safe_state(self, msg):
        if msg.node == self.get_fully_qualified_name():
            return
        t = self.sup.time
        why = f'{msg.node}: {msg.reason}'
        if self.sup.fault == Fault.STALE_SENSORS and msg.node in self._sensor_sources() and \
                self.sup.explain_stale(self._reference_time(), why):
            # The sensors' source says why they stopped: the user reads the cause.
            self.get_logger().error(f'{self.sup.fault_detail}; RESET clears it')
        else:
            self.sup.report_fault(t, why, Fault.EXTERNAL)
        self._publish_safe(t)

    def _sensor_sources(self):
        """Return the full names of the nodes that publish joint_states (the actuator)."""
        topic = self.resolve_topic_name(self.topics['joint_states'])
        return {f'{info.node_namespace.rstrip("/")}/{info.node_name}'
                for info in self.get_publishers_info_by_topic(topic)}

    def enter_safe_state(self, reason):
        """Latch FAULT INTERNAL with the reason; publish the home target and the status."""
        super().enter_safe_state(reason)
        t = self.sup.time
        self.sup.report_fault(t, reason, Fault.INTERNAL)
        self._publish_safe(t)

    def _publish_safe(self, t):
        status = self.sup.status(t)
        self._publish_target(t + self.horizon, status.motor_off)
        self._publish_status(status, force=True)

    def _on_joints(self, msg):
        try:
            i = list(msg.name).index('motor')
            position = msg.position[i]
        except (ValueError, IndexError):
            i, position = None, math.nan
        try:
            effort = msg.effort[i] if i is not None else math.nan
        except IndexError:
            effort = math.nan               # a sample without effort: no contact detection
        stamp = stamp_to_sec(msg.header.stamp)
        now = self._reference_time()        # in real time the node's clock: read once
        if not self._stamp_ok('joint_states', stamp, now):
            return
        if not self.lockstep:
            self.silence.feed(now)
            # The sample counts as taken now: its stamp is checked, never trusted as time.
            self._handle(now, (position, effort), self.latest_drive)
            return
        self.joints[stamp] = (position, effort)
        self._pair()

    def _on_drive(self, msg):
        values = {}
        for name, idx in (('input_shaft', 0), ('output_shaft', 1)):
            try:
                i = list(msg.name).index(name)
                values[idx] = (msg.velocity[i], msg.effort[i])
            except (ValueError, IndexError):
                values[idx] = (math.nan, math.nan)
        try:
            engine = msg.effort[list(msg.name).index('engine')]
        except (ValueError, IndexError):
            engine = math.nan               # no engine torque (e.g. over CAN)
        drive = (values[0][0], values[1][0], values[0][1], values[1][1], engine)
        stamp = stamp_to_sec(msg.header.stamp)
        if not self._stamp_ok('drivetrain_state', stamp, self._reference_time()):
            return
        self.latest_drive = drive
        if self.lockstep:
            self.drive[stamp] = drive
            self._pair()

    def _pair(self):
        for stamp in list(self.joints):
            if stamp in self.drive:
                joint = self.joints.pop(stamp)
                self._handle(stamp, joint, self.drive.pop(stamp))
        for book in (self.joints, self.drive):
            while len(book) > 50:
                book.popitem(last=False)

    # --- the update ---------------------------------------------------------

    def _handle(self, stamp, joint, drive):
        """
        Step the supervisor with one sample; publish the targets due and the status.

        :param joint: (motor position [rad], motor effort k_t i_m [N*m]) of joint_states
        :param drive: (w_in, w_out, T_in, T_out, T_e) of drivetrain_state
        """
        if self.lockstep and self.samples > 0 and stamp <= self.sup.time:
            # A repeated sample: the plant is waiting, perhaps because the newest
            # target was lost on the way to the controller. Send it again.
            self.pub_target.publish(self._target_msg)
            return
        self._apply_due(stamp)
        position, effort = joint
        w_in, w_out, t_in, t_out, t_e = drive
        status = self.sup.step(Measurement(stamp, position, w_in, w_out, t_in, t_out, effort,
                                           t_e), t=stamp)
        for t in self.cadence.due(stamp):
            self._publish_target(t, status.motor_off)
        self.samples += 1
        self._publish_status(status, force=self.samples % self.status_every == 0)
        if self.sup.learnt_changes != self.saved_changes:
            # Once per engagement, after this sample's target and status are out.
            self._save_learnt('an engagement learnt')

    def _watchdog(self):
        now = self._now()
        if self.samples > 0:
            self._apply_due(now)
        # Two ticks ahead: the FAULT arrives within sensor_timeout, not up to a tick after.
        verdict = self.silence.check(now, lookahead=self.watchdog_lookahead)
        if self.sup.last_measurement is None or not verdict.silent:
            return      # nothing yet, fresh, or this tick came late itself (own stall)
        latched = self.sup.check_stale(now, lookahead=self.watchdog_lookahead)
        if latched and self.last_status is not None and self.last_status.state != State.FAULT:
            self._publish_safe(now)

    def _publish_target(self, t, motor_off):
        """Publish the target at ``t`` with the motor_off of the status just computed."""
        p, v, a = self.sup.target_at(t)
        msg = self._target_msg
        set_stamp(msg.header.stamp, sec_to_ns(t))
        msg.position, msg.velocity, msg.acceleration = float(p), float(v), float(a)
        msg.motor_off = bool(motor_off)
        msg.sequence = self.sequence
        self.sequence += 1
        self.pub_target.publish(msg)

    def _publish_status(self, status, force=False):
        # Every status computed, published or not: the Engage goal's kiss and lock-up
        # times at the sensors' resolution, and its end.
        self.engage.update(status, self.sup.time, self.sup.sync_since)
        key = status.change_key
        if status.state == State.FAULT and (self.last_status is None or
                                            self.last_status.state != State.FAULT):
            self.get_logger().error(f'{status.detail}; RESET clears it')
        self.last_status = status
        if not force and key == self.last_key:
            return
        self.last_key = key
        msg = EngagementStatus()
        msg.header.stamp = sec_to_stamp(self.sup.time)
        msg.state = int(status.state)
        msg.state_name = status.state_name
        msg.slip_speed = float(status.slip_speed)
        msg.clutch_torque_estimate = float(status.clutch_torque_estimate)
        msg.target_position = float(status.target[0])
        msg.position_error = float(status.position_error)
        msg.kiss_point_detected = bool(status.kiss_point_detected)
        msg.kiss_point_position = float(status.kiss_point_position) \
            if math.isfinite(status.kiss_point_position) else 0.0
        msg.fault_code = int(status.fault_code)
        msg.detail = status.detail
        msg.command_count = int(status.command_count)
        msg.command_accepted = bool(status.command_accepted)
        msg.clutch_torque_target = float(status.clutch_torque_target)
        msg.learnt_kiss_position = float(status.learnt_kiss_position)
        msg.learnt_friction_coefficient = float(status.learnt_friction_coefficient)
        msg.learnt_engagements = min(int(status.learnt_engagements), 2 ** 32 - 1)
        msg.engagement_mode = self.sup.tcu.mode
        self.pub_status.publish(msg)
        self.engage.feedback(status, self.sup.time)

    def _diagnose(self):
        s = self.last_status
        if s is None:
            return (DiagnosticsPublisher.STALE, 'no joint_states yet',
                    self.realtime.diagnostic_values())
        level = DiagnosticsPublisher.ERROR if s.state == State.FAULT else DiagnosticsPublisher.OK
        # In FAULT the latched fault's reason, not the last rejection's.
        detail = self.sup.fault_detail if s.state == State.FAULT else s.detail
        return level, f'{s.state_name}: {detail}', {
            'state': s.state_name, 'fault_code': s.fault_code, 'kiss_point_detected':
            s.kiss_point_detected, 'samples': self.samples, 'pending_commands': len(self.pending),
            'rejected_stamps': sum(self.rejected_stamps.values()),
            'own_stalls': self.silence.own_stalls,
            'longest_own_stall_ms': f'{1e3 * self.silence.longest_stall:.1f}',
            'engagement_mode': self.sup.tcu.mode, **self._learnt_values(),
            **self.engage.diagnostic_values(), **self.realtime.diagnostic_values()}

    def _learnt_values(self):
        learnt = self.sup.learnt
        return {'learnt_kiss_position': f'{learnt.kiss_position:.4f}',
                'learnt_friction_coefficient': f'{learnt.friction_coefficient:.4f}',
                'learnt_engagements': learnt.engagements,
                'adaptation_state_file': str(self.state_file or '(in memory only)'),
                'state_at_start': self.state_at_start,
                'state_file_problem': self.save_problem or 'none',
                'state_saves': self.save_stats['saves'],
                'state_save_failures': self.save_stats['save_failures'],
                'longest_state_save_ms': f'{self.save_stats["longest_save_ms"]:.1f}'}

    def on_shutdown(self):
        """End an active Engage goal (ABORTED); save the learnt state if it is unsaved."""
        self.engage.shutdown()
        self._save_learnt('shutdown', retry=True)

    def destroy_node(self):
        """Save the learnt state if it is unsaved; destroy the Engage action server, the node."""
        self._save_learnt('shutdown', retry=True)
        self.engage.destroy()
        super().destroy_node()


def main(args=None):
    """Run ``supervisor`` alone (``ros2 run clutch_actuator supervisor``)."""
    return node_main('supervisor', lambda context: SupervisorNode(context=context), args)


if __name__ == '__main__':
    raise SystemExit(main())
