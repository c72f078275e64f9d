# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The actuator node: one node shape over interchangeable backends (``sim``, ``can``).

:class:`ActuatorNode` is what ``plant_sim`` (backend ``sim``) and
``can_bridge`` (backend ``can``) run; the backend
(:mod:`clutch_actuator.backends`) only reads the sensors and writes the
voltage. The node owns the rest, the same for every backend:

* **Lifecycle** (rclpy ``LifecycleNode``): ``configure`` has the backend open
  what it needs (FAILURE with the reason on a bad setting); ``activate`` starts
  publishing; ``deactivate`` commands 0 V, disabled; ``cleanup`` and
  ``shutdown`` also close the backend. With ``autostart`` (default) the node
  configures and activates itself, so ``bringup`` needs no lifecycle manager;
  ``ros2 run clutch_actuator lifecycle set /clutch/can_bridge deactivate``
  (or ``ros2 lifecycle`` where ROS is installed) drives the transitions.
* **Commands**: ``motor_voltage`` (std_msgs/Float64) in real time,
  ``controller_state`` stamped with the sample it answers in lockstep. A
  non-finite value or one outside the backend's range is replaced by 0 V and
  counted; a command older than ``command_timeout`` counts as 0 V (as an
  amplifier's command watchdog does); while a second commander or a second
  actuator is present (``GuardedNode.watch_single_writers``) the node applies 0 V.
* **Samples**: each completed reading is published on ``joint_states`` (joint
  ``motor``: position, velocity, effort k_t i), ``drivetrain_state`` (when the
  backend has the shaft sensors; joints :data:`DRIVETRAIN_JOINTS`, and last the
  joint ``engine``, velocity the input-shaft speed and effort the ECU's engine
  torque, when the backend has that signal: ``sim`` has, ``can`` has not, the
  rig's protocol carries none; positions NaN, not measured) and ``actuator_state``
  (ground truth, from ``sim`` only, built only while something subscribes). Each
  sample rewrites one message per topic instead of building new ones.
* **Time**: real time: the backend is read every ``poll_period`` on the steady
  clock and the samples are stamped with the node's clock (a sample the
  backend dates, such as one the simulated plant caught up after a late
  timer, with its own due time). A backend that can wake the node on arrival
  (``can`` with ``can.receive_thread``: a reader thread, see
  :meth:`~clutch_actuator.backends.base.ActuatorBackend.start_receiving`)
  does so while active in real time on the steady clock: each arrival makes
  the executor poll at once, and the timer slows to
  ``receive_timeout / WAKE_CHECKS_PER_TIMEOUT`` (at least ``poll_period``),
  enough for the watchdog and the keep-alive. On made-up time (a test sets
  :attr:`ActuatorNode.time_source`) no thread runs: the test calls
  :meth:`ActuatorNode.poll`. Lockstep
  (deterministic, simulated time): the ``n``-th sample is stamped ``n * dt``,
  each answer goes to the backend at once, and the next sample is published
  when the backend completes it (``sim``: at once; ``can``: once every frame
  of the sample has arrived); ``sim`` also publishes ``/clock`` while it has a
  subscriber. An unanswered sample is published again after
  ``lockstep_resend_period``; with ``lockstep_min_subscribers`` the first
  sample waits for that many ``joint_states`` subscribers.
* **Watchdog** (real time): no sample for ``receive_timeout`` while active,
  judged two timer periods ahead and only on timely polls (a stall of this
  process is counted as its own, not blamed on the device): FAULT. A poll
  takes every frame queued meanwhile (polled from the bus, or queued by the
  reader thread) before it judges, so frames that arrived during a stall of
  the node's own polls count as arrived. It arms at the first
  sample after activation, as the supervisor's does: a device switched on after
  the graph (another terminal, an amplifier powered later) is waited for, with
  a warning after :data:`WAITING_WARNING` and then every
  :data:`WAITING_REPEAT` and a WARN on ``/diagnostics``; ``first_sample_timeout`` > 0
  makes a device that never answers a FAULT after that long.
* **Safe state**: a FAULT (the watchdog, a backend failure such as bus-off or a
  lost connection, a callback exception) commands 0 V, disabled, announces
  itself on ``safe_state`` (the supervisor latches FAULT EXTERNAL naming this
  node) and stays latched until deactivate / activate.
* **Diagnostics** on ``/diagnostics``: lifecycle, samples, voltage, fault,
  counters, own stalls, and the backend's values.
"""

from collections import Counter
import math
import time

from clutch_actuator import graph
from clutch_actuator.backends import backend_class, BACKENDS
from clutch_actuator.core.errors import ConfigError, ParameterError
from clutch_actuator.core.watchdog import CHECKS_PER_TIMEOUT, SilenceMonitor, \
    WATCHDOG_TICKS_AHEAD
from clutch_actuator.nodes.common import (
    CONTROL_QOS, declare_node_params, DiagnosticsPublisher, model_param_specs,
    model_params_from_values, ParamSpec, sec_to_ns, set_stamp, stamp_to_ns)
from clutch_actuator.nodes.guard import GUARD_SPECS, GuardedNode
from clutch_actuator.nodes.realtime import apply_realtime, REALTIME_SPECS
from clutch_actuator_interfaces.msg import ActuatorState, ControllerState
from rclpy.clock import Clock, ClockType
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

WAITING_WARNING = 1.0
"""Wait [s] for the first sample after activation before the first warning."""
WAITING_REPEAT = 10.0
"""Period [s] of the warning while no sample has come since activation."""
WAKE_CHECKS_PER_TIMEOUT = 20
"""Timer polls per ``receive_timeout`` while the backend wakes the node on arrival (1 ms at
20 ms, half the polls of the 0.5 ms poll): the watchdog acts two periods ahead, at 90 % of
the timeout."""

NODE_SPECS = [
    ParamSpec('lockstep', False, 'one sample per controller answer, samples stamped n * dt '
              '(deterministic simulated time)', '-', None, read_only=True),
    ParamSpec('autostart', True, 'configure and activate at start (false: wait for '
              'lifecycle transitions)', '-', None, read_only=True),
    ParamSpec('command_timeout', 0.02, 'a motor_voltage older than this counts as 0 V '
              '(the controller went silent; an amplifier command watchdog)', 's',
              (1e-4, 10.0)),
    ParamSpec('receive_timeout', 0.02, 'real time: no sample for this long while active: '
              '0 V, disabled, FAULT until deactivate / activate', 's', (1e-3, 10.0)),
    ParamSpec('first_sample_timeout', 0.0, 'real time: no first sample this long after '
              'activation: FAULT (0: wait for the device as long as it takes, with a '
              'warning every 10 s)', 's', (0.0, 3600.0)),
    ParamSpec('lockstep_resend_period', 0.05, 'lockstep: wall time after which an '
              'unanswered sample is published again (covers a lost message)', 's',
              (1e-3, 10.0), read_only=True),
    ParamSpec('lockstep_min_subscribers', 0, 'lockstep: stay at the first sample until '
              'joint_states has this many subscribers (so a recorder misses nothing)', '-',
              (0, 100), read_only=True, integer=True),
    ParamSpec('frame_id', '', 'frame_id of the published headers', '-', None, read_only=True),
] + GUARD_SPECS + REALTIME_SPECS

TRUTH_FIELDS = ('motor_current', 'motor_position', 'motor_velocity', 'plate_angle',
                'plate_velocity', 'stroke', 'normal_force', 'link_torque',
                'clutch_torque', 'slip_speed', 'slip_power', 'dissipated_energy',
                'clutch_temperature', 'friction_coefficient', 'kiss_point_shift')
"""The ``ActuatorState`` fields copied from the backend's ground truth."""

DRIVETRAIN_JOINTS = ('input_shaft', 'output_shaft', 'inertia_disk')
"""The joints of ``drivetrain_state`` every backend with shaft sensors publishes, in order."""

ENGINE_JOINT = 'engine'
"""The joint after :data:`DRIVETRAIN_JOINTS` of a backend with the ECU's engine torque.

Velocity: the input-shaft speed [rad/s]; effort: the engine torque T_e [N*m] (the
supervisor's clutch-torque estimate in ``tcu.mode`` torque). Appended, so that the
position of the other joints in the message stays as it was."""


def parameter_specs(backend):
    """Return the ParamSpecs of the actuator on ``backend``: model, node, backend."""
    return model_param_specs() + NODE_SPECS + [
        ParamSpec(**s) for s in backend_class(backend).SPECS]


class ActuatorNode(GuardedNode, LifecycleNode):
    """Lifecycle node between the graph's topics and one backend's read / write."""

    #: The backend of the subclass (``plant_sim``: 'sim', ``can_bridge``: 'can').
    BACKEND = 'sim'

    def __init__(self, node_name=None, topics=None, qos=CONTROL_QOS, own_process=False,
                 backend=None, **kwargs):
        """
        Create the node (configured and activated when ``autostart``).

        :param node_name: ROS node name (default: the backend's, ``plant_sim`` or
            ``can_bridge``)
        :param topics: overrides of the topic names of :func:`graph.node_topics`
        :param qos: QoS of the control-rate topics
        :param own_process: the node is alone in its process (its executable)
        :param backend: a key of :data:`~clutch_actuator.backends.BACKENDS` (default
            :attr:`BACKEND`)
        :param kwargs: passed to ``rclpy.lifecycle.LifecycleNode``
        :raises ConfigError: ``autostart`` and configuring failed
        """
        self.kind = backend or self.BACKEND
        role = BACKENDS[self.kind]      # the name in the graph's table
        super().__init__(node_name or role, **kwargs)
        backend_cls = backend_class(self.kind)
        topics = {**graph.node_topics(role), **(topics or {})}
        values = declare_node_params(self, parameter_specs(self.kind),
                                     on_change=self._on_change)
        self.init_guard(values['handle_exceptions'])
        self.realtime = apply_realtime(values, self.get_logger())
        self.cfg = values
        self.params = model_params_from_values(values)
        self.dt = self.params.sensors.sample_period
        self.dt_ns = sec_to_ns(self.dt)
        self.kt = self.params.motor.torque_constant
        self.lockstep = bool(values['lockstep'])
        self.own_process = bool(own_process)
        # STEADY_TIME is CLOCK_MONOTONIC, as time.monotonic: read without building an
        # rclpy Time per call; tests replace it with made-up time.
        self.time_source = time.monotonic
        self.backend = backend_cls(self.params, values, self.lockstep)
        self.lifecycle = 'unconfigured'
        self.config_error = ''
        self.stats = Counter()
        self.truth_sequence = 0
        self._reset_run_state()

        self.pub_js = self.create_publisher(JointState, topics['joint_states'], qos)
        self.pub_dt = self.create_publisher(JointState, topics['drivetrain_state'], qos)
        self.pub_truth = self.pub_clock = None
        if backend_cls.HAS_TRUTH:
            self.pub_truth = self.create_publisher(ActuatorState, topics['actuator_state'], qos)
        if self.lockstep and backend_cls.PROVIDES_CLOCK:
            self.pub_clock = self.create_publisher(ClockMsg, topics['clock'],
                                                   graph.qos_profile('CLOCK'))
        self.has_engine = bool(backend_cls.HAS_ENGINE_TORQUE)
        self._msgs = self._make_messages(values['frame_id'], self.has_engine)
        if self.lockstep:
            self.create_subscription(ControllerState, topics['controller_state'],
                                     self._on_answer, qos)
        else:
            self.create_subscription(Float64, topics['motor_voltage'], self._on_voltage, qos)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        period = self.backend.poll_period
        self.timer = self.create_timer(period, self._on_timer, clock=steady) if period else None
        self._on_wake = self.guarded(self._arrival_poll, 'poll on frame arrival')
        if self.lockstep:
            self.create_timer(values['lockstep_resend_period'], self._resend, clock=steady)
        # A second commander or a second actuator: 0 V meanwhile.
        self.watch_single_writers([topics[k] for k in graph.checked_topics(role,
                                                                           self.lockstep)])
        self.diagnostics = DiagnosticsPublisher(
            self, f'{self.get_name()}: {backend_cls.DESCRIPTION}',
            hardware_id=backend_cls.HARDWARE_ID)
        self.diagnostics.set_callback(self._diagnose)
        if values['autostart']:
            self.trigger_configure()
            if self.lifecycle != 'inactive':
                raise ConfigError(f'{self.get_name()}: {self.config_error}')
            self.trigger_activate()

    def _on_change(self, changes):
        self.cfg.update(changes)
        self.backend.on_change(changes)
        return None

    def _check_period(self):
        """Return the period [s] of the timer's polls: the watchdog's check period."""
        poll = self.backend.poll_period or self.dt
        if self.backend.receiving:
            return max(poll, self.cfg['receive_timeout'] / WAKE_CHECKS_PER_TIMEOUT)
        return poll

    def _apply_check_period(self):
        """Set the timer and the watchdog's stall threshold to :meth:`_check_period`."""
        period = self._check_period()
        self.check_period = period
        self.silence.stall_after = max(2.5 * period, self.cfg['receive_timeout']
                                       / CHECKS_PER_TIMEOUT)
        if self.timer is not None:
            ns = sec_to_ns(period)
            if self.timer.timer_period_ns != ns:
                self.timer.timer_period_ns = ns

    def _reset_run_state(self):
        # Silence judged only by timely polls: after a stall of this process the
        # samples queued meanwhile come first.
        poll = self.backend.poll_period or self.dt
        timeout = self.cfg['receive_timeout']
        self.check_period = poll
        self.silence = SilenceMonitor(timeout, max(2.5 * poll, 0.25 * timeout))
        self.active = False
        self.fault = ''
        self.voltage = 0.0
        self.voltage_at = None       # steady time of the latest motor_voltage
        self.activated_at = None
        self.last_sample_at = None
        self.samples = 0
        self.waiting_ns = None       # lockstep: stamp of the sample awaiting its answer
        self.published_at = None
        self.arrival_polled_at = None    # steady time of the latest poll an arrival ran
        self.has_drivetrain = False
        self.next_waiting_warning = WAITING_WARNING

    # --- lifecycle ----------------------------------------------------------

    def on_configure(self, state):
        """Have the backend open what it needs; FAILURE with a clear log on bad input."""
        try:
            self.backend.configure()
        except ParameterError as err:
            self.config_error = ' '.join(str(err).split())
            self.get_logger().error(f'configure failed: {self.config_error}')
            return TransitionCallbackReturn.FAILURE
        self.v_limits = self.backend.voltage_limits()
        self._reset_run_state()
        self.config_error = ''
        self.lifecycle = 'inactive'
        opened = self.backend.opened_text()
        if opened:
            self.get_logger().info(opened)
        warning = self.backend.configure_warning(self.own_process)
        if warning:
            self.get_logger().warning(f'{self.get_name()} {warning}')
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state):
        """Enable the backend and start publishing (FAILURE with the reason if it cannot)."""
        now = self.time_source()
        try:
            self.backend.activate(now)      # can: reopens a closed bus
        except ParameterError as err:
            self.get_logger().error(f'activate failed: {" ".join(str(err).split())}')
            return TransitionCallbackReturn.FAILURE
        self._reset_run_state()
        self.active = True
        self.activated_at = now
        self.silence.restart(now)
        self.lifecycle = 'active'
        if self.lockstep:
            self.poll(now)
        elif self.time_source is time.monotonic:
            # Real time on the steady clock: woken by arrivals where the backend can.
            self.backend.start_receiving(self._wake)
            self._apply_check_period()
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state):
        """Command 0 V with the amplifier disabled and stop publishing."""
        self.active = False
        self.backend.deactivate(self.time_source())
        self._apply_check_period()
        self.lifecycle = 'inactive'
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state):
        """0 V, disabled, and close the backend."""
        self._close()
        self.lifecycle = 'unconfigured'
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state=None):
        """Leave the actuator at 0 V, disabled, closed (also from ``run_nodes``)."""
        self._close()
        self.lifecycle = 'finalized'
        return TransitionCallbackReturn.SUCCESS

    def on_error(self, state):
        """Make safe after a failed transition."""
        self._close()
        self.lifecycle = 'unconfigured'
        return TransitionCallbackReturn.SUCCESS

    def destroy_node(self):
        """Leave the actuator at 0 V, close the backend, then destroy the node."""
        self._close()
        return super().destroy_node()

    def _close(self):
        self.active = False
        self.backend.cleanup()

    def _wake(self):
        """Have the executor poll soon (called by the backend's reader thread)."""
        executor = self.executor
        if executor is not None:
            executor.create_task(self._on_wake)

    # --- commands -----------------------------------------------------------

    def _valid_voltage(self, value):
        lo, hi = self.v_limits
        if isinstance(value, float) and math.isfinite(value) and lo <= value <= hi:
            return value
        self.stats['invalid_commands'] += 1
        return 0.0

    def _allowed(self, voltage):
        """Return ``voltage``, or 0 V while a second commander or actuator is present."""
        if self.writer_conflicts:
            self.stats['refused_commands'] += 1
            return 0.0
        return voltage

    def _on_voltage(self, msg):
        voltage = self._allowed(self._valid_voltage(msg.data))
        if self.active and not self.fault:
            now = self.time_source()
            self.voltage = voltage
            self.voltage_at = now
            self.backend.write(voltage, True, now, new=True)
            self._check_backend()

    def _on_answer(self, msg):
        if not self.active or self.fault or self.waiting_ns is None:
            return
        if abs(stamp_to_ns(msg.header.stamp) - self.waiting_ns) * 4 > self.dt_ns:
            return          # an answer to another sample (duplicate or late)
        if self.samples == 1 and self.pub_js.get_subscription_count() < \
                self.cfg['lockstep_min_subscribers']:
            return          # not everyone is listening yet: sample 0 goes out again
        self.voltage = self._allowed(self._valid_voltage(msg.voltage))
        now = self.time_source()
        if self.backend.write(self.voltage, True, now, new=True):
            self.waiting_ns = None
        self._check_backend()
        self.poll(now)

    def enter_safe_state(self, reason):
        """
        Latch FAULT: command 0 V, disabled, until deactivate / activate.

        The supervisor learns of it on ``safe_state`` and latches FAULT EXTERNAL
        naming this node.

        :param reason: what happened, for the log and the diagnostics
        """
        if self.fault:
            return
        super().enter_safe_state(reason)
        self.fault = reason
        self.stats['faults'] += 1
        self.voltage = 0.0
        self.backend.write(0.0, False, self.time_source(), new=True)
        self.get_logger().error(f'FAULT: {reason}; 0 V, amplifier disabled until '
                                'deactivate / activate')

    def _check_backend(self):
        """Latch FAULT on a failure the backend reported."""
        if self.backend.failure and not self.fault:
            self.enter_safe_state(self.backend.failure)

    # --- the poll -----------------------------------------------------------

    def _on_timer(self):
        """
        Poll on the timer; woken on arrival, only if no arrival polled within a check period.

        While the backend wakes the node at each arrival, the timer is only the
        watchdog's and the keep-alive's clock for a silent device: a poll that an
        arrival ran within the last period did both already (at 1 kHz arrivals the
        timer's polls would otherwise double the bridge's work per sample). Once
        arrivals stop, the timer polls every period again: the watchdog's checks are
        then at most one period later than with every tick polled, still within
        ``receive_timeout`` (it acts two periods ahead).
        """
        now = self.time_source()
        if self.backend.receiving and self.arrival_polled_at is not None and \
                now - self.arrival_polled_at < self.check_period:
            self.stats['timer_polls_skipped'] += 1
            return
        self.poll(now)

    def _arrival_poll(self):
        """Poll because the backend's reader has frames waiting."""
        now = self.time_source()
        self.arrival_polled_at = now
        self.poll(now)

    def poll(self, now=None):
        """
        Read the backend, publish its samples; real time: watchdog and keep-alive.

        :param now: steady time [s] (None: the node's :attr:`time_source`)
        """
        now = self.time_source() if now is None else now
        if self.lifecycle == 'unconfigured' or self.lifecycle == 'finalized':
            return
        if self.active and not self.lockstep:
            self._keepalive(now)
        readings = self.backend.read(now)
        self._check_backend()
        if not self.active:
            return
        if readings:
            # Real time: one clock reading per poll; a dated sample is stamped back from it.
            clock_ns = None if self.lockstep else self.get_clock().now().nanoseconds
            for reading in readings:
                self._publish(reading, now, clock_ns)
        if self.last_sample_at is None:
            self._waiting(now)
            return
        if self.lockstep:
            return
        self.silence.timeout = self.cfg['receive_timeout']
        # Two timer periods ahead, as every watchdog of the graph
        # (core.watchdog.watchdog_timing).
        verdict = self.silence.check(now, lookahead=WATCHDOG_TICKS_AHEAD * self.check_period)
        if not self.fault and verdict.silent:
            self.stats['timeouts'] += 1
            hint = self.backend.silence_hint()
            self.enter_safe_state(f'{self.backend.SILENCE} for '
                                  f'{verdict.age:.3f} s (receive_timeout '
                                  f'{self.cfg["receive_timeout"]} s)'
                                  + (f'; {hint}' if hint else ''))

    def _keepalive(self, now):
        """Give the backend the command in force (0 V once it is too old) every poll."""
        if self.fault:
            self.backend.write(0.0, False, now, new=False)
            return
        fresh = self.voltage_at is not None and \
            now - self.voltage_at <= self.cfg['command_timeout']
        if not fresh and self.voltage != 0.0:
            self.stats['command_timeouts'] += 1
            self.voltage = 0.0
            # Once per timeout (the next needs a new non-zero command): the user of this
            # terminal learns why the motor stopped (a controller killed or stalled).
            self.get_logger().warning(f'0 V: {self._stale_command_text(now)}')
        self.backend.write(self.voltage, True, now, new=False)
        self._check_backend()

    def _stale_command_text(self, now):
        """Return why commands count as 0 V now, or '' while they are fresh (real time)."""
        if self.lockstep or self.voltage_at is None:
            return ''
        age = now - self.voltage_at
        limit = self.cfg['command_timeout']
        if age <= limit:
            return ''
        return (f'no motor_voltage for {age:.3f} s (command_timeout {limit} s): the '
                'controller stopped or stalls; 0 V until commands come again')

    def _waiting(self, now):
        """No sample since activation: warn now and then; FAULT after ``first_sample_timeout``."""
        waited = now - self.activated_at
        limit = self.cfg['first_sample_timeout']
        if limit > 0.0 and waited >= limit and not self.lockstep and not self.fault:
            self.stats['timeouts'] += 1
            hint = self.backend.silence_hint()
            self.enter_safe_state(f'{self.backend.SILENCE} since activation {waited:.3f} s '
                                  f'ago (first_sample_timeout {limit} s)'
                                  + (f'; {hint}' if hint else ''))
            return
        if waited < self.next_waiting_warning:
            return
        self.next_waiting_warning = waited + WAITING_REPEAT
        hint = self.backend.silence_hint()
        self.get_logger().warning(f'waiting for the device: {self.backend.SILENCE} since '
                                  f'activation {waited:.1f} s ago' + (f'; {hint}' if hint else ''))

    # --- publishing ---------------------------------------------------------

    @staticmethod
    def _make_messages(frame_id, engine=False):
        """
        Build the published messages once; each sample only rewrites their values.

        :param frame_id: frame_id of the headers
        :param engine: ``drivetrain_state`` has the :data:`ENGINE_JOINT` last
        """
        js = JointState()
        js.header.frame_id = frame_id
        js.name = ['motor']
        js.position, js.velocity, js.effort = [0.0], [0.0], [0.0]
        dts = JointState()
        dts.header.frame_id = frame_id
        dts.name = list(DRIVETRAIN_JOINTS) + ([ENGINE_JOINT] if engine else [])
        n = len(dts.name)
        dts.velocity, dts.effort = [0.0] * n, [0.0] * n
        # Not measured: NaN, not an empty array. With ``position`` empty, rmw_fastrtps
        # sends 4 to 8 bytes more than the message holds whenever the header's frame_id
        # puts the empty double array off an 8-byte boundary (frame_id of 4 to 7
        # characters with three joints, of 0 to 3 with four), and rosbags, which the
        # bag analysis reads with, refuses such a message ('CDR message size mismatch').
        dts.position = [math.nan] * n
        truth = ActuatorState()
        truth.header.frame_id = frame_id
        return js, dts, truth, ClockMsg()

    def _publish(self, reading, now, clock_ns=None):
        self.last_sample_at = now
        self.silence.feed(now)
        if self.lockstep:
            ns = self.samples * self.dt_ns
        else:
            ns = clock_ns
            if reading.at is not None and reading.at < now:
                ns -= sec_to_ns(now - reading.at)   # a sample caught up: its due time
        self.samples += 1
        js, dts, truth, clock = self._msgs
        if self.pub_clock is not None and self.pub_clock.get_subscription_count():
            # Only nodes with use_sim_time (and recorders) listen; the graph's nodes
            # take the time from the stamps.
            set_stamp(clock.clock, ns)
            self.pub_clock.publish(clock)
        # joint_states first: the controller answers it (real time: the command
        # frame leaves sooner).
        set_stamp(js.header.stamp, ns)
        js.position[0] = reading.position
        js.velocity[0] = reading.velocity
        js.effort[0] = self.kt * reading.current
        self.pub_js.publish(js)
        self.has_drivetrain = reading.speeds is not None
        if self.has_drivetrain:
            set_stamp(dts.header.stamp, ns)
            v, e = dts.velocity, dts.effort
            for k, (speed, torque) in enumerate(zip(reading.speeds, reading.torques)):
                v[k], e[k] = speed, torque
            if self.has_engine:
                k = len(DRIVETRAIN_JOINTS)
                v[k] = reading.speeds[0]
                e[k] = math.nan if reading.engine_torque is None else reading.engine_torque
            self.pub_dt.publish(dts)
        tr = reading.truth
        if tr is not None and self.pub_truth is not None and \
                self.pub_truth.get_subscription_count():
            set_stamp(truth.header.stamp, ns)
            for name in TRUTH_FIELDS:
                setattr(truth, name, float(getattr(tr, name)))
            truth.phase = int(tr.phase)
            truth.self_energizing = bool(tr.self_energizing)
            truth.sequence = self.truth_sequence
            self.truth_sequence += 1
            self.pub_truth.publish(truth)
        self.waiting_ns = ns
        self.published_at = now

    def _resend(self):
        """Lockstep: publish the current sample again if nobody answered it."""
        now = self.time_source()
        if not self.active or self.fault or self.waiting_ns is None or \
                self.published_at is None or \
                now - self.published_at < self.cfg['lockstep_resend_period']:
            return
        js, dts, _, _ = self._msgs
        if self.has_drivetrain:
            self.pub_dt.publish(dts)
        self.pub_js.publish(js)
        self.stats['lockstep_resends'] += 1
        self.published_at = now

    # --- diagnostics --------------------------------------------------------

    def _diagnose(self):
        warning, backend_values = self.backend.diagnostics()
        values = {'lifecycle': self.lifecycle, 'backend': self.kind, 'samples': self.samples,
                  'voltage_v': f'{self.voltage:.3f}', 'fault': self.fault or 'none',
                  'own_stalls': self.silence.own_stalls,
                  'receiving_on_arrival': self.backend.receiving,
                  'longest_own_stall_ms': f'{1e3 * self.silence.longest_stall:.1f}'}
        values.update(sorted(self.stats.items()))
        values.update(backend_values)
        values.update(self.realtime.diagnostic_values())
        if self.fault:
            return DiagnosticsPublisher.ERROR, f'FAULT: {self.fault}', values
        if self.config_error:
            return DiagnosticsPublisher.ERROR, f'configure failed: {self.config_error}', values
        if self.lifecycle != 'active':
            return DiagnosticsPublisher.WARN, self.lifecycle, values
        if self.last_sample_at is None and self.activated_at is not None:
            waited = self.time_source() - self.activated_at
            hint = self.backend.silence_hint()
            return DiagnosticsPublisher.WARN, (
                f'waiting for the device: {self.backend.SILENCE} since activation '
                f'{waited:.1f} s ago' + (f'; {hint}' if hint else '')), values
        stale = self._stale_command_text(self.time_source())
        if stale:
            return DiagnosticsPublisher.WARN, stale, values
        if warning:
            return DiagnosticsPublisher.WARN, warning, values
        return DiagnosticsPublisher.OK, 'lockstep' if self.lockstep else 'real time', values
