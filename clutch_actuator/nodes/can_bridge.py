# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
``can_bridge``: the motor amplifier and Hall encoder on a CAN bus, as ``plant_sim`` is.

A lifecycle node. ``configure`` loads the DBC (``dbc_file``, '' for the
packaged ``config/clutch_actuator.dbc``; ``can.mapping_file`` an optional YAML
file with the logical-name mapping) and opens the bus (``can.interface``,
``can.channel``, ``can.bitrate``; for 'socketcand' ``can.host`` and
``can.port``, see :mod:`clutch_actuator.can.bus`); ``activate`` enables the amplifier;
``deactivate`` sends 0 V with enable = 0; ``cleanup`` and ``shutdown`` send the
same frame if the bus is open and close it. With ``autostart`` (default) the
node configures and activates itself, so ``bringup`` needs no lifecycle manager.

Topics, as ``plant_sim``: subscribes ``motor_voltage`` (std_msgs/Float64;
non-finite or outside the DBC and supply range gives 0 V, counted); publishes
``joint_states`` (joint ``motor``: unwrapped encoder count / resolution +
offset, velocity by differencing counts per sample, effort k_t times the
amplifier's measured current), ``drivetrain_state`` (from the rig's sensor
frames, when the DBC has them) and ``/diagnostics``.

Frames: one AmplifierCommand per new voltage, and the same value again every
``keepalive_period`` while enabled, as long as the voltage is younger than
``command_timeout``: a controller that stops publishing gets 0 V from the
keep-alive, which would otherwise hold its last voltage (and defeat the
amplifier's own command watchdog). The bus is polled on a steady-clock timer
(``bus.recv(timeout=0)``, no reader thread); every bad frame is dropped and
counted per reason. No valid encoder frame for ``receive_timeout`` while
active (before the first one after activation: 1 s at least): 0 V and
disable, FAULT (diagnostics ERROR and a log line), latched until an explicit
deactivate / activate. A bus-off error frame or repeated bus
errors are a fault too, and so is a lost socketcand connection (the server
closed or reset it: the first failed send or receive); ``restart_policy``
'reopen' reopens the bus after ``restart_backoff`` (doubled on every failure,
at most 8 times), and the FAULT stays latched. A refused send (full transmit
queue, OS error) is counted, never raised.

Across processes: 'virtual' reaches only buses of this process. Run as its own
process on 'virtual' (``ros2 run clutch_actuator can_bridge``), the bridge
warns at configure, and a FAULT for a silent device while nobody else in the
process is on its channel names the socketcand alternative (a ``can_hub``).

Lockstep (deterministic, simulated time): ``amplifier_emulator`` steps exactly
once per accepted command frame and then sends the frames of the new sample.
The bridge publishes ``drivetrain_state`` and ``joint_states`` once every frame
of a sample has arrived, stamped ``n * dt`` for its ``n``-th sample (the same
time the emulator publishes on ``/clock``), and answers each sample with
exactly one command frame: the voltage of the controller's
``controller_state`` stamped with that sample's time (``motor_voltage`` has no
stamp to match). Keep-alive frames and the receive timeout are off in
lockstep; an unanswered sample is published again after
``lockstep_resend_period``.
"""

from collections import Counter
import math
import time

import can
from clutch_actuator import graph
from clutch_actuator.can.bus import (
    CAN_LOG_PARAMETERS, is_connection_lost, load_protocol, open_configured_bus,
    SOCKETCAND_PARAMETERS, VIRTUAL_ONLY_IN_PROCESS, virtual_peers)
from clutch_actuator.can.protocol import (
    COMMAND, DEVICE_FRAMES, ENCODER, EncoderTracker, Inbox, Sender, SENSOR_FRAMES, STATUS)
from clutch_actuator.core.errors import ConfigError, ParameterError
from clutch_actuator.core.watchdog import SilenceMonitor, WATCHDOG_TICKS_AHEAD
from clutch_actuator.nodes.cli import node_main
from clutch_actuator.nodes.common import (
    CONTROL_QOS, declare_node_params, DiagnosticsPublisher, model_param_specs,
    model_params_from_values, ParamSpec, sec_to_ns, set_stamp, stamp_to_sec)
from clutch_actuator.nodes.guard import GUARD_SPECS, GuardedNode
from clutch_actuator.nodes.realtime import apply_realtime, REALTIME_SPECS
from clutch_actuator_interfaces.msg import ControllerState
from rclpy.clock import Clock, ClockType
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

TOPICS = graph.node_topics('can_bridge')

RECEIVED = DEVICE_FRAMES

CAN_ERR_BUSOFF = 0x040
"""SocketCAN error class (linux/can/error.h): the controller went bus-off."""
MAX_RX_PER_POLL = 1000
"""Most frames one poll reads (a flood never starves the executor)."""
BUS_ERRORS_TO_RESTART = 10
"""Consecutive receive or send errors that count as a lost bus."""
STARTUP_TIMEOUT = 1.0
"""Longest wait [s] for the first encoder frame after activation (then receive_timeout)."""


def _policy(value):
    return None if value in ('none', 'reopen') else "'none' or 'reopen'"


NODE_SPECS = [
    ParamSpec('lockstep', False, 'one command frame per sample, samples stamped n * dt '
              '(with amplifier_emulator in lockstep)', '-', None, read_only=True),
    ParamSpec('autostart', True, 'configure and activate at start (false: wait for '
              'lifecycle transitions)', '-', None, read_only=True),
    ParamSpec('can.interface', 'virtual', 'python-can interface: virtual (emulator in this '
              'process), socketcand (a can_hub or a socketcand daemon), socketcan (can0 of '
              'this machine), replay (a recorded log, can.channel its path), ...', '-', None,
              read_only=True),
    ParamSpec('can.channel', 'clutch', 'python-can channel (can0 on the rig and on a '
              'socketcand server)', '-', None, read_only=True),
    ParamSpec('can.bitrate', 500000, 'CAN bit rate (for interfaces that take one)', 'bit/s',
              (10000, 1000000), read_only=True, integer=True),
] + [ParamSpec(name, default, text, unit, limits, read_only=True, integer=name == 'can.port')
     for name, default, text, unit, limits in SOCKETCAND_PARAMETERS + CAN_LOG_PARAMETERS] + [
    ParamSpec('can.mapping_file', '', 'YAML file mapping logical names to DBC messages '
              "and signals ('': the default mapping)", '-', None, read_only=True),
    ParamSpec('can.poll_period', 0.0005, 'period of the receive poll', 's', (1e-4, 0.1),
              read_only=True),
    ParamSpec('dbc_file', '', "DBC database ('': the packaged config/clutch_actuator.dbc)",
              '-', None, read_only=True),
    ParamSpec('receive_timeout', 0.02, 'no valid encoder frame for this long while active: '
              '0 V, disabled, FAULT until deactivate / activate', 's', (1e-3, 10.0)),
    ParamSpec('keepalive_period', 0.01, 'the command frame is repeated at least this often '
              'while enabled', 's', (1e-3, 1.0), read_only=True),
    ParamSpec('command_timeout', 0.02, 'a motor_voltage older than this is repeated as 0 V '
              'by the keep-alive (the controller went silent)', 's', (1e-3, 10.0)),
    ParamSpec('restart_policy', 'none', "on bus-off or a lost bus: 'none' (stay faulted) or "
              "'reopen' (reopen the bus after restart_backoff)", '-', None,
              validator=_policy),
    ParamSpec('restart_backoff', 0.5, 'first wait before reopening the bus (doubled on each '
              'failure)', 's', (0.01, 60.0)),
    ParamSpec('lockstep_resend_period', 0.05, 'lockstep: wall time after which an '
              'unanswered sample is published again', 's', (1e-3, 10.0), read_only=True),
    ParamSpec('lockstep_min_subscribers', 0, 'lockstep: stay at the first sample until '
              'joint_states has this many subscribers', '-', (0, 100), read_only=True,
              integer=True),
    ParamSpec('frame_id', '', 'frame_id of the published headers', '-', None, read_only=True),
] + GUARD_SPECS + REALTIME_SPECS


def parameter_specs():
    """Return the ParamSpecs of ``can_bridge``: the model tree and its own settings."""
    return model_param_specs() + NODE_SPECS


class CanBridgeNode(GuardedNode, LifecycleNode):
    """Lifecycle node bridging the graph's topics to the amplifier and encoder on CAN."""

    def __init__(self, node_name='can_bridge', topics=None, qos=CONTROL_QOS, own_process=False,
                 **kwargs):
        """
        Create the node (unconfigured; configured and activated when ``autostart``).

        :param node_name: ROS node name
        :param topics: overrides of the topic names in :data:`TOPICS`
        :param qos: QoS of the control-rate topics
        :param own_process: the node is alone in its process (its executable):
            'virtual' cannot reach a device, which configure warns of
        :param kwargs: passed to ``rclpy.lifecycle.LifecycleNode``
        :raises ParameterError: ``autostart`` and configuring failed
        """
        super().__init__(node_name, **kwargs)
        topics = {**TOPICS, **(topics or {})}
        values = declare_node_params(self, parameter_specs(), on_change=self._on_change)
        self.init_guard(values['handle_exceptions'])
        self.realtime = apply_realtime(values, self.get_logger())
        self.cfg = values
        self.params = model_params_from_values(values)
        sp = self.params.sensors
        self.dt = sp.sample_period
        self.resolution = sp.encoder_resolution
        self.encoder_offset = sp.encoder_offset
        self.kt = self.params.motor.torque_constant
        self.supply = self.params.motor.supply_voltage
        self.lockstep = bool(values['lockstep'])
        self.own_process = bool(own_process)
        self.wall = Clock(clock_type=ClockType.STEADY_TIME)
        # The timer's steady clock (STEADY_TIME is CLOCK_MONOTONIC, as time.monotonic),
        # read without building an rclpy Time per call.
        self.time_source = time.monotonic
        self.lifecycle = 'unconfigured'
        self.bus = self.protocol = self.inbox = self.sender = None
        self.config_error = ''
        self.stats = Counter()
        self._reset_run_state()
        self.pub_js = self.create_publisher(JointState, topics['joint_states'], qos)
        self.pub_dt = self.create_publisher(JointState, topics['drivetrain_state'], qos)
        if self.lockstep:
            self.create_subscription(ControllerState, topics['controller_state'],
                                     self._on_answer, qos)
        else:
            self.create_subscription(Float64, topics['motor_voltage'], self._on_voltage, qos)
        self.timer = self.create_timer(values['can.poll_period'], self.poll, clock=self.wall)
        # A second commander on motor_voltage (controller_state in lockstep) or a
        # second actuator on joint_states: 0 V is sent meanwhile.
        self.watch_single_writers([topics['joint_states']] + (
            [topics['controller_state']] if self.lockstep else [topics['motor_voltage']]))
        self.diagnostics = DiagnosticsPublisher(self, f'{self.get_name()}: CAN bridge',
                                                hardware_id='CAN amplifier and encoder')
        self.diagnostics.set_callback(self._diagnose)
        if values['autostart']:
            self.trigger_configure()
            if self.lifecycle != 'inactive':
                raise ConfigError(f'{self.get_name()}: {self.config_error}')
            self.trigger_activate()

    def _on_change(self, changes):
        self.cfg.update(changes)
        return None

    def _silence_monitor(self):
        # Silence judged only by timely polls: after a stall of this process the
        # frames queued meanwhile (and, in one process, the emulator) come first.
        timeout = self.cfg['receive_timeout']
        return SilenceMonitor(timeout, max(2.5 * self.cfg['can.poll_period'], 0.25 * timeout))

    def _reset_run_state(self):
        self.silence = self._silence_monitor()
        self.active = False
        self.fault = ''
        self.voltage = 0.0
        self.voltage_at = None       # steady time of the latest motor_voltage
        self.enabled = False
        self.last_tx = None
        self.last_encoder = None
        self.activated_at = None
        self.samples = 0
        self.waiting = None          # lockstep: stamp of the sample awaiting its answer
        self.published_at = None
        self.last_js = None
        self.js_msgs = None          # (joint_states, drivetrain_state), built at the first sample
        self.status = None
        self.sensors = {}
        self.seen = set()
        self.prev_count = None
        self.prev_lost = 0
        self.tracker = None
        self.restart_at = None
        self.backoff = None
        self.restarts_failed = 0
        self.bus_errors_in_row = 0
        self.bus_error = ''          # the latest send / receive error, for the FAULT reason
        self.connection_lost = False
        self.silence_warned = False

    # --- lifecycle ----------------------------------------------------------

    def on_configure(self, state):
        """Load the DBC and mapping and open the bus; FAILURE with a clear log on bad input."""
        try:
            self.protocol = load_protocol(self.cfg['dbc_file'], self.cfg['can.mapping_file'])
            self.bus = open_configured_bus(self.cfg)
        except ParameterError as err:
            self.config_error = ' '.join(str(err).split())
            self.get_logger().error(f'configure failed: {self.config_error}')
            self.protocol = None
            return TransitionCallbackReturn.FAILURE
        self.inbox = Inbox(self.protocol, [n for n in RECEIVED if self.protocol.has(n)])
        self.sender = Sender(self.protocol, COMMAND)
        lo, hi = self.protocol.limits(COMMAND, 'voltage')
        self.v_limits = (max(lo, -self.supply), min(hi, self.supply))
        self.sample_set = {n for n in RECEIVED if self.protocol.has(n)}
        self._reset_run_state()
        self.config_error = ''
        self.lifecycle = 'inactive'
        self.get_logger().info(
            f'bus {self.cfg["can.interface"]}:{self.cfg["can.channel"]} open'
            f'{self._endpoint_text()}, DBC {self.protocol.path}')
        if self.own_process and self.cfg['can.interface'] == 'virtual':
            self.get_logger().warning(
                f'{self.get_name()} runs as its own process on virtual channel '
                f'{self.cfg["can.channel"]!r}: {VIRTUAL_ONLY_IN_PROCESS}')
        return TransitionCallbackReturn.SUCCESS

    def _endpoint_text(self):
        if self.cfg['can.interface'] != 'socketcand':
            return ''
        return f' at {self.cfg["can.host"]}:{self.cfg["can.port"]}'

    def _virtual_hint(self):
        """Return the 'virtual reaches only this process' text if nobody here shares the bus."""
        if self.bus is not None and virtual_peers(self.bus) == 0:
            return (f'nobody else in this process is on virtual channel '
                    f'{self.cfg["can.channel"]!r}: {VIRTUAL_ONLY_IN_PROCESS}')
        return ''

    def on_activate(self, state):
        """Enable the amplifier (real time: a 0 V, enable = 1 frame) and start publishing."""
        self._reset_run_state()
        self.tracker = EncoderTracker(self.protocol.bits(ENCODER, 'count'), self.resolution)
        for receiver in self.inbox.receivers.values():
            receiver.reset()
        self.active = True
        self.enabled = True
        self.activated_at = self.time_source()
        self.silence.restart(self.activated_at)
        if not self.lockstep:
            self._send(0.0, True)
        self.lifecycle = 'active'
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state):
        """Command 0 V with enable = 0 and stop publishing."""
        self.active = False
        self.enabled = False
        self._send(0.0, False)
        self.lifecycle = 'inactive'
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state):
        """Send 0 V, disabled, if the bus is open, and close it."""
        self._close()
        self.lifecycle = 'unconfigured'
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state=None):
        """Leave the amplifier at 0 V, disabled, and close the bus (also from ``run_nodes``)."""
        self._close()
        self.lifecycle = 'finalized'
        return TransitionCallbackReturn.SUCCESS

    def on_error(self, state):
        """Make safe after a failed transition."""
        self._close()
        self.lifecycle = 'unconfigured'
        return TransitionCallbackReturn.SUCCESS

    def destroy_node(self):
        """Leave the amplifier at 0 V, close the bus, then destroy the node."""
        self._close()
        return super().destroy_node()

    def _close(self):
        self.active = False
        self.enabled = False
        if self.bus is not None:
            self._send(0.0, False)
            try:
                self.bus.shutdown()
            except (can.CanError, OSError) as err:
                self.get_logger().warning(f'closing the bus: {err}')
            self.bus = None

    # --- commands -----------------------------------------------------------

    def _valid_voltage(self, value):
        lo, hi = self.v_limits
        if isinstance(value, float) and math.isfinite(value) and lo <= value <= hi:
            return value
        self.stats['invalid_commands'] += 1
        return 0.0

    def _send(self, voltage, enable):
        """Put one command frame on the bus; return True if the bus took it."""
        if self.bus is None or self.sender is None:
            return False
        try:
            message = self.sender.message({'voltage': voltage, 'enable': int(bool(enable))})
        except ValueError as err:
            self.stats['encode_errors'] += 1
            self.get_logger().error(f'command not encoded: {err}', throttle_duration_sec=1.0)
            return False
        self.last_tx = self.time_source()
        try:
            self.bus.send(message, timeout=0.0)
        except (can.CanError, OSError) as err:
            self.stats['tx_errors'] += 1
            self._bus_failed(err)
            self.get_logger().warning(f'send refused: {err}', throttle_duration_sec=1.0)
            return False
        self.bus_errors_in_row = 0
        self.stats['tx_frames'] += 1
        return True

    def _on_voltage(self, msg):
        voltage = self._valid_voltage(msg.data)
        if self.writer_conflicts:
            voltage = 0.0           # refuse to drive while another commander is present
            self.stats['refused_commands'] += 1
        if self.active and not self.fault:
            self.voltage = voltage
            self.voltage_at = self.time_source()
            self._send(voltage, True)

    def _on_answer(self, msg):
        if not self.active or self.fault or self.waiting is None:
            return
        if abs(stamp_to_sec(msg.header.stamp) - self.waiting) > 0.25 * self.dt:
            return          # an answer to another sample
        if self.samples == 1 and self.pub_js.get_subscription_count() < \
                self.cfg['lockstep_min_subscribers']:
            return          # not everyone is listening yet: sample 0 goes out again
        self.voltage = self._valid_voltage(msg.voltage)
        if self.writer_conflicts:
            self.voltage = 0.0
            self.stats['refused_commands'] += 1
        if self._send(self.voltage, True):
            self.waiting = None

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
        self.enabled = False
        self._send(0.0, False)
        self.get_logger().error(f'FAULT: {reason}; 0 V, amplifier disabled until '
                                'deactivate / activate')

    # --- receiving ----------------------------------------------------------

    def poll(self, now=None):
        """
        Read every waiting frame, then check timeouts, keep-alive, resend and restart.

        :param now: steady time [s] (None: the node's :attr:`time_source`)
        """
        now = self.time_source() if now is None else now
        if self.bus is None:
            self._maybe_reopen(now)
            return
        for _ in range(MAX_RX_PER_POLL):
            try:
                message = self.bus.recv(timeout=0.0)
            except (can.CanError, OSError) as err:
                self.stats['rx_errors'] += 1
                self._bus_failed(err)
                self.get_logger().warning(f'receive failed: {err}', throttle_duration_sec=1.0)
                break
            if message is None:
                break
            try:
                self._on_frame(message, now)
            except Exception as err:  # a bad frame must never stop the bridge
                self.stats['handler_errors'] += 1
                self.get_logger().error(f'frame handler: {type(err).__name__}: {err}',
                                        throttle_duration_sec=1.0)
            if self.bus is None:
                return          # bus-off: closed for a restart
        if self.bus_errors_in_row >= BUS_ERRORS_TO_RESTART:
            self._lost_bus(now, self.bus_error or f'{self.bus_errors_in_row} bus errors in a row')
            return
        if not self.active:
            return
        if self.lockstep:
            if not self.silence_warned and self.stats['rx_frames'] == 0 and \
                    now - self.activated_at >= STARTUP_TIMEOUT and self._virtual_hint():
                self.silence_warned = True
                self.get_logger().warning(f'no frame from the device in {STARTUP_TIMEOUT} s; '
                                          f'{self._virtual_hint()}')
            if self.waiting is not None and self.published_at is not None and \
                    now - self.published_at >= self.cfg['lockstep_resend_period']:
                self._publish_again(now)
            return
        limit = self.cfg['receive_timeout'] if self.last_encoder is not None else \
            max(STARTUP_TIMEOUT, self.cfg['receive_timeout'])
        self.silence.timeout = limit
        # Two polls ahead, as every watchdog of the graph (core.watchdog.watchdog_timing).
        verdict = self.silence.check(now, lookahead=WATCHDOG_TICKS_AHEAD
                                     * self.cfg['can.poll_period'])
        if not self.fault and verdict.silent:
            self.stats['timeouts'] += 1
            hint = self._virtual_hint()
            self.enter_safe_state(f'no valid encoder frame for {verdict.age:.3f} s '
                                  f'(receive_timeout {self.cfg["receive_timeout"]} s)'
                                  + (f'; {hint}' if hint else ''))
        if self.last_tx is None or now - self.last_tx >= self.cfg['keepalive_period']:
            fresh = self.voltage_at is not None and \
                now - self.voltage_at <= self.cfg['command_timeout']
            if not fresh and self.voltage != 0.0:
                self.stats['command_timeouts'] += 1
                self.voltage = 0.0
            self._send(self.voltage if self.enabled else 0.0, self.enabled)

    def _on_frame(self, message, now):
        self.stats['rx_frames'] += 1
        if message.is_error_frame:
            self.stats['error_frames'] += 1
            if message.arbitration_id & CAN_ERR_BUSOFF:
                self.inbox.accept(message)
                self._lost_bus(now, 'bus-off')
                return
        decoded = self.inbox.accept(message)
        if decoded is None or not self.active:
            return
        name = decoded.name
        self.stats[f'rx_{name}'] += 1
        if name == STATUS:
            self.status = decoded.values
        elif name == ENCODER:
            self._on_encoder(decoded, now)
        else:
            self.sensors[name] = decoded.values
        if self.lockstep:
            self.seen.add(name)
            if self.seen >= self.sample_set:
                self.seen = set()
                self._publish_sample(now)
        elif name == ENCODER:
            self._publish_sample(now)

    def _on_encoder(self, decoded, now):
        self.last_encoder = now
        self.silence.feed(now)
        count = self.tracker.update(decoded['count'])
        lost = self.inbox.receivers[ENCODER].lost
        steps = 1 + max(0, lost - self.prev_lost)
        self.prev_lost = lost
        if self.prev_count is None:
            self.velocity = 0.0
        else:
            self.velocity = (count - self.prev_count) / (self.resolution * self.dt * steps)
        self.prev_count = count
        self.position = count / self.resolution + self.encoder_offset

    # --- publishing ---------------------------------------------------------

    def _publish_sample(self, now):
        if self.prev_count is None:
            return
        if self.lockstep:
            stamp_s = self.samples * self.dt
        else:
            stamp_s = self.get_clock().now().nanoseconds * 1e-9
        self.samples += 1
        ns = sec_to_ns(stamp_s)     # sec_to_stamp's rounding, into the kept messages
        if self.js_msgs is None:
            self.js_msgs = self._make_messages(self.cfg['frame_id'])
        js, dts = self.js_msgs
        current = float(self.status['current']) if self.status else 0.0
        if any(n in self.sensors for n in SENSOR_FRAMES):
            set_stamp(dts.header.stamp, ns)
            v, e = dts.velocity, dts.effort
            for k, name in enumerate(SENSOR_FRAMES):
                values = self.sensors.get(name, {})
                v[k] = float(values.get('speed', 0.0))
                e[k] = float(values.get('torque', 0.0))
            self.pub_dt.publish(dts)
        else:
            dts = None
        set_stamp(js.header.stamp, ns)
        js.position[0] = float(self.position)
        js.velocity[0] = float(self.velocity)
        js.effort[0] = float(self.kt * current)
        self.pub_js.publish(js)
        self.last_js = (dts, js)
        self.waiting = stamp_s
        self.published_at = now

    @staticmethod
    def _make_messages(frame_id):
        """Build joint_states and drivetrain_state once; each sample rewrites their values."""
        js = JointState()
        js.header.frame_id = frame_id
        js.name = ['motor']
        js.position, js.velocity, js.effort = [0.0], [0.0], [0.0]
        dts = JointState()
        dts.header.frame_id = frame_id
        dts.name = list(SENSOR_FRAMES)
        dts.velocity, dts.effort = [0.0] * len(SENSOR_FRAMES), [0.0] * len(SENSOR_FRAMES)
        return js, dts

    def _publish_again(self, now):
        dts, js = self.last_js
        if dts is not None:
            self.pub_dt.publish(dts)
        self.pub_js.publish(js)
        self.stats['lockstep_resends'] += 1
        self.published_at = now

    # --- bus loss and restart -----------------------------------------------

    def _bus_failed(self, err):
        """Count a failed send or receive; a lost connection counts as a lost bus at once."""
        self.bus_errors_in_row += 1
        self.bus_error = ' '.join(str(err).split()) or type(err).__name__
        if is_connection_lost(err):
            self.connection_lost = True
            self.bus_errors_in_row = max(self.bus_errors_in_row, BUS_ERRORS_TO_RESTART)

    def _lost_bus(self, now, reason):
        self.stats['bus_off'] += 1
        self.enter_safe_state(reason)
        if self.connection_lost:
            self.stats['connection_lost'] += 1
        if self.cfg['restart_policy'] != 'reopen' and not self.connection_lost:
            return
        self.connection_lost = False
        self.bus_errors_in_row = 0
        try:
            self.bus.shutdown()
        except (can.CanError, OSError):
            pass
        self.bus = None
        if self.cfg['restart_policy'] != 'reopen':
            # A dead bus stays closed (FAULT latched); activate after cleanup / configure.
            self.get_logger().warning(f'{reason}: bus closed (restart_policy none)')
            return
        self.backoff = self.cfg['restart_backoff'] * 2 ** min(self.restarts_failed, 8)
        self.restart_at = now + self.backoff
        self.get_logger().warning(f'{reason}: reopening the bus in {self.backoff:.2f} s')

    def _maybe_reopen(self, now):
        if self.restart_at is None or now < self.restart_at:
            return
        try:
            self.bus = open_configured_bus(self.cfg)
        except ParameterError as err:
            self.restarts_failed += 1
            self.backoff = self.cfg['restart_backoff'] * 2 ** min(self.restarts_failed, 8)
            self.restart_at = now + self.backoff
            self.get_logger().warning(f'reopen failed ({err}); next try in '
                                      f'{self.backoff:.2f} s', throttle_duration_sec=5.0)
            return
        self.stats['restarts'] += 1
        self.restarts_failed = 0
        self.restart_at = None
        self.bus_errors_in_row = 0
        self.get_logger().info('bus reopened; still FAULT until deactivate / activate')

    # --- diagnostics --------------------------------------------------------

    def _rates(self):
        """Frame rates [1/s] since the last diagnostics update, per received message and sent."""
        now = time.monotonic()
        counts = {k: v for k, v in self.stats.items() if k.startswith(('rx_', 'tx_frames'))}
        previous, since = getattr(self, '_rate_base', ({}, None))
        self._rate_base = (dict(counts), now)
        if since is None or now <= since:
            return {}
        return {f'rate.{k}': f'{(v - previous.get(k, 0)) / (now - since):.1f}'
                for k, v in sorted(counts.items())}

    def _diagnose(self):
        drops = self.inbox.total_drops() if self.inbox is not None else Counter()
        bus_state = 'closed'
        if self.bus is not None:
            state = getattr(self.bus, 'state', None)
            bus_state = getattr(state, 'name', str(state)).lower()
        values = {'lifecycle': self.lifecycle, 'bus': bus_state,
                  'interface': self.cfg['can.interface'], 'channel': self.cfg['can.channel'],
                  'samples': self.samples, 'voltage_v': f'{self.voltage:.3f}',
                  'enabled': self.enabled, 'fault': self.fault or 'none',
                  'dropped': sum(drops.values()), 'own_stalls': self.silence.own_stalls,
                  'longest_own_stall_ms': f'{1e3 * self.silence.longest_stall:.1f}'}
        values.update({f'drops.{k}': v for k, v in sorted(drops.items())})
        values.update(sorted(self.stats.items()))
        values.update(self._rates())
        values.update(self.realtime.diagnostic_values())
        if self.inbox is not None:
            values['lost_frames'] = sum(r.lost for r in self.inbox.receivers.values())
        if self.fault:
            return DiagnosticsPublisher.ERROR, f'FAULT: {self.fault}', values
        if self.config_error:
            return DiagnosticsPublisher.ERROR, f'configure failed: {self.config_error}', values
        if self.lifecycle != 'active':
            return DiagnosticsPublisher.WARN, self.lifecycle, values
        hint = self._virtual_hint() if self.stats['rx_frames'] == 0 else ''
        if hint:
            return DiagnosticsPublisher.WARN, f'no frame from the device; {hint}', values
        if self.stats['error_frames'] or self.stats['tx_errors'] or self.stats['rx_errors']:
            return DiagnosticsPublisher.WARN, 'bus errors', values
        return DiagnosticsPublisher.OK, 'lockstep' if self.lockstep else 'real time', values


def main(args=None):
    """Run ``can_bridge`` alone (``ros2 run clutch_actuator can_bridge``)."""
    return node_main('can_bridge', lambda context: CanBridgeNode(context=context,
                                                                 own_process=True), args)


if __name__ == '__main__':
    raise SystemExit(main())
