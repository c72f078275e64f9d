# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
``amplifier_emulator``: the amplifier and Hall encoder as a CAN device, for HIL without hardware.

Wraps :class:`clutch_actuator.can.emulator.AmplifierEmulator` (the plant model
behind the DBC's frames) on a python-can bus from the same ``can.*``
parameters as ``can_bridge``: ``can.interface`` 'virtual' and one
``can.channel`` put both in one process on python-can's in-process bus;
'socketcand' (``can.host``, ``can.port``, ``can.channel`` 'can0') reaches a
bridge in another process through a ``can_hub``. 'virtual' in a process of its
own (``ros2 run clutch_actuator amplifier_emulator``) meets nobody: the node
warns at start, and again (diagnostics WARN) while nobody in the process
shares its channel.

A lost socketcand connection (the hub stopped): the bus is closed and opened
again after ``restart_backoff``, doubled on every failed try (at most 8 times).
Meanwhile the device runs on in real time (its command watchdog gives 0 V),
and stands still in lockstep; after the reconnect it sends the frames of its
current sample again.

Time: real time by default. The device has its own clock
(:class:`~clutch_actuator.core.pacing.SampleClock`): sample ``k`` is due
``k`` sample periods after the first, and a steady timer at the sample period
runs every sample due by then (``run_on_bus``, each with its due time), so a
timer callback that comes late catches up the samples it missed (at most
:data:`~clutch_actuator.core.pacing.MAX_CATCH_UP`; beyond, an overrun skips
them and the clock starts again from then), and the device makes one sample
per sample period of wall time on average. The diagnostics count the late
callbacks, the samples caught up, the overruns and the samples skipped
(``clock.*``). On socketcand the frames of a sample leave in one TCP write.
With ``lockstep`` the device sends the frames of sample 0 at
start, then steps exactly once per accepted command frame and sends the frames
of the new sample, and publishes ``/clock`` with the sample time ``n * dt``
(while someone listens, as ``plant_sim``).
Frames of the current sample are sent again after ``lockstep_resend_period``
without an answer (the bridge drops a copy it already has as 'repeated').

Fault switches, settable at run time (``ros2 param set``): ``fault.drop_probability``,
``fault.drop_every``, ``fault.delay_samples``, ``fault.freeze_encoder``,
``fault.encoder_offset``, ``fault.corrupt_checksum``, ``fault.silent``,
``fault.error_frames``, ``fault.seed`` (see :class:`EmulatorFaults`).
"""

from collections import Counter
from dataclasses import fields as dataclass_fields
import time

import can
from clutch_actuator import graph
from clutch_actuator.can.bus import (
    BusConnectionLost, is_connection_lost, load_protocol, open_configured_bus,
    SOCKETCAND_PARAMETERS, VIRTUAL_ONLY_IN_PROCESS, virtual_peers)
from clutch_actuator.can.emulator import (
    AmplifierEmulator, COMMAND, EmulatorFaults, ENCODER, FAULT_FIELDS, STATUS, TX_FRAMES)
from clutch_actuator.can.protocol import Receiver, Sender, wrap_count
from clutch_actuator.core.errors import ClutchActuatorError, ParameterError
from clutch_actuator.core.pacing import SampleClock
from clutch_actuator.nodes.cli import node_main
from clutch_actuator.nodes.common import (
    declare_node_params, DiagnosticsPublisher, model_param_specs, model_params_from_values,
    ParamSpec, sec_to_ns, set_stamp)
from clutch_actuator.nodes.guard import GUARD_SPECS, GuardedNode
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg

FAULT_SPECS = [
    ParamSpec('fault.drop_probability', 0.0, 'each sent frame dropped with this probability',
              '-', (0.0, 1.0)),
    ParamSpec('fault.drop_every', 0, 'every N-th sent frame dropped (0: off)', '-',
              (0, 1000000), integer=True),
    ParamSpec('fault.delay_samples', 0, 'frames leave this many samples late', '-',
              (0, 10000), integer=True),
    ParamSpec('fault.freeze_encoder', False, 'the encoder count stays where it is', '-', None),
    ParamSpec('fault.encoder_offset', 0, 'added to the raw encoder count', 'count',
              (-2 ** 31, 2 ** 31 - 1), integer=True),
    ParamSpec('fault.corrupt_checksum', False, 'the checksums of the sent frames are wrong',
              '-', None),
    ParamSpec('fault.silent', False, 'the device sends nothing', '-', None),
    ParamSpec('fault.error_frames', 0, 'error frames sent per sample', '-', (0, 100),
              integer=True),
    ParamSpec('fault.seed', 0, 'seed of the drop generator', '-', (0, 2 ** 31 - 1),
              integer=True),
]

NO_PEER_TIMEOUT = 1.0
"""Wall time [s] alone on a 'virtual' channel before the node says why nothing arrives."""
MAX_BACKOFF_DOUBLINGS = 8

NODE_SPECS = [
    ParamSpec('lockstep', False, 'step once per accepted command frame and publish /clock',
              '-', None, read_only=True),
    ParamSpec('can.interface', 'virtual', 'python-can interface of the emulated device: '
              'virtual (bridge in this process), socketcand (through a can_hub)', '-', None,
              read_only=True),
    ParamSpec('can.channel', 'clutch', 'python-can channel (can0 on a can_hub)', '-', None,
              read_only=True),
    ParamSpec('can.bitrate', 1000000, 'CAN bit rate (for interfaces that take one)', 'bit/s',
              (10000, 1000000), read_only=True, integer=True),
] + [ParamSpec(name, default, text, unit, limits, read_only=True, integer=name == 'can.port')
     for name, default, text, unit, limits in SOCKETCAND_PARAMETERS] + [
    ParamSpec('restart_backoff', 0.5, 'first wait before reopening a lost bus (socketcand: '
              'the hub went away; doubled on each failure)', 's', (0.01, 60.0)),
    ParamSpec('can.mapping_file', '', "YAML mapping of logical names ('': default)", '-',
              None, read_only=True),
    ParamSpec('can.poll_period', 0.0005, 'lockstep: period of the receive poll', 's',
              (1e-4, 0.1), read_only=True),
    ParamSpec('dbc_file', '', "DBC database ('': the packaged one)", '-', None,
              read_only=True),
    ParamSpec('command_timeout', 0.02, 'amplifier watchdog: an enabled command older than '
              'this gives 0 V and FaultCommandTimeout', 's', (0.0, 10.0)),
    ParamSpec('lockstep_resend_period', 0.05, 'lockstep: wall time after which the frames '
              'of an unanswered sample are sent again', 's', (1e-3, 10.0), read_only=True),
] + FAULT_SPECS + GUARD_SPECS


def parameter_specs():
    """Return the ParamSpecs of ``amplifier_emulator``: the model tree, settings, faults."""
    return model_param_specs() + NODE_SPECS


def describe_faults(faults):
    """Return the fault switches that are on, as ``name=value, ...``, or ``none``."""
    default = EmulatorFaults()
    on = [f'{f.name}={getattr(faults, f.name)!r}' for f in dataclass_fields(faults)
          if getattr(faults, f.name) != getattr(default, f.name)]
    return ', '.join(on) or 'none'


class AmplifierEmulatorNode(GuardedNode, Node):
    """Thin adapter: :class:`AmplifierEmulator` on a bus, in real time or lockstep."""

    # It stands in for a device: an exception in it is logged and counted (its
    # own command watchdog then gives 0 V), not announced as the graph's.
    ANNOUNCE_SAFE_STATE = False

    def __init__(self, node_name='amplifier_emulator', own_process=False, **kwargs):
        """
        Create the node and open its bus.

        :param node_name: ROS node name
        :param own_process: the node is alone in its process (its executable):
            'virtual' cannot reach a bridge, which it warns of
        :param kwargs: passed to ``rclpy.node.Node``
        :raises ParameterError: a bad interface, channel, DBC or fault switch, or no
            socketcand server at can.host:can.port
        """
        super().__init__(node_name, **kwargs)
        values = declare_node_params(self, parameter_specs(), on_change=self._on_change)
        self.init_guard(values['handle_exceptions'])
        self.cfg = values
        self.params = model_params_from_values(values)
        self.dt = self.params.sensors.sample_period
        self.lockstep = bool(values['lockstep'])
        self.protocol = load_protocol(values['dbc_file'], values['can.mapping_file'])
        self.emulator = AmplifierEmulator(self.params, self.protocol,
                                          command_timeout=values['command_timeout'],
                                          faults=self._faults(values))
        self.bus = open_configured_bus(values, at_start=True)
        self.wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.sample = 0
        self.tx_errors = 0
        self.last_frames = []
        self.sent_at = None
        self.started_at = self._now()
        self.bus_stats = Counter()
        self.reopen_at = None        # steady time of the next reopen try (bus lost)
        self.reopen_failures = 0
        self.alone_warned = False
        self.clock = SampleClock(self.dt)       # real time: started by the first callback
        if own_process and values['can.interface'] == 'virtual':
            self.get_logger().warning(
                f'{self.get_name()} runs as its own process on virtual channel '
                f'{values["can.channel"]!r}: {VIRTUAL_ONLY_IN_PROCESS}')
        if self.lockstep:
            self.gate = Receiver(self.protocol, COMMAND)
            clock = graph.topic('clock')
            self.pub_clock = self.create_publisher(ClockMsg, clock.name,
                                                   graph.qos_profile(clock.qos))
            self.clock_msg = ClockMsg()
            self._send(self._initial_frames())
            self._publish_clock()
            self.create_timer(values['can.poll_period'], self._poll, clock=self.wall)
        else:
            self.create_timer(self.dt, self._on_timer, clock=self.wall)
        self.diagnostics = DiagnosticsPublisher(self, f'{self.get_name()}: CAN device emulator',
                                                hardware_id='emulated amplifier')
        self.diagnostics.set_callback(self._diagnose)

    @staticmethod
    def _faults(values):
        return EmulatorFaults.from_dict({spec.name[len('fault.'):]: values[spec.name]
                                         for spec in FAULT_SPECS})

    def _on_change(self, changes):
        merged = {**self.cfg, **changes}
        try:
            faults = self._faults(merged)
        except ClutchActuatorError as err:
            return str(err)
        self.cfg = merged
        if hasattr(self, 'emulator'):
            self.emulator.faults = faults
            self.emulator.command_timeout = float(merged['command_timeout'])
            if 'model.drivetrain.engine_speed' in changes:
                self.emulator.plant.engine_speed_setpoint = float(
                    changes['model.drivetrain.engine_speed'])
        return None

    # --- frames -------------------------------------------------------------

    def _initial_frames(self):
        """Lockstep: the frames of sample 0 (the plant at rest), before any command."""
        sensed = self.emulator.plant.last.sensed
        values = {
            STATUS: {'current': sensed.motor_current,
                     'supply_voltage': self.params.motor.supply_voltage},
            ENCODER: {'count': wrap_count(int(sensed.encoder_count),
                                          self.protocol.bits(ENCODER, 'count'))},
            'input_shaft': {'speed': sensed.input_speed, 'torque': sensed.input_torque},
            'output_shaft': {'speed': sensed.output_speed, 'torque': sensed.output_torque},
            'inertia_disk': {'speed': sensed.disk_speed},
        }
        out = []
        for name in TX_FRAMES:
            if not self.protocol.has(name):
                continue
            fields = {key: self.protocol.clamp(name, key, values[name].get(key, 0))
                      for key in self.protocol.fields(name)
                      if key not in FAULT_FIELDS + ('enabled',)}
            fields.update({key: 0 for key in self.protocol.fields(name) if key not in fields})
            # alive counter one below the emulator's first, so its frames follow on
            out.append(Sender(self.protocol, name, start=-1).message(fields))
        return out

    def _now(self):
        # The timers' steady clock (CLOCK_MONOTONIC), without an rclpy Time per call.
        return time.monotonic()

    def _send(self, frames):
        for message in frames:
            if self.bus is None:
                break
            try:
                self.bus.send(message, timeout=0.0)
            except (can.CanError, OSError) as err:
                self.tx_errors += 1
                if is_connection_lost(err):
                    self._lost_bus(err)
        self.last_frames = list(frames)
        self.sent_at = self._now()

    # --- lost bus and reopen --------------------------------------------------

    def _backoff(self):
        return self.cfg['restart_backoff'] * 2 ** min(self.reopen_failures,
                                                      MAX_BACKOFF_DOUBLINGS)

    def _lost_bus(self, err):
        """Close a bus whose connection is gone; reopen it after the back-off."""
        self.bus_stats['connection_lost'] += 1
        try:
            self.bus.shutdown()
        except (can.CanError, OSError):
            pass
        self.bus = None
        self.reopen_at = self._now() + self._backoff()
        self.get_logger().warning(f'{err}: reopening the bus in {self._backoff():.2f} s')

    def _maybe_reopen(self, now):
        """Try to reopen a lost bus when its back-off has passed; return True if open."""
        if self.reopen_at is None or now < self.reopen_at:
            return False
        try:
            self.bus = open_configured_bus(self.cfg)
        except ParameterError as err:
            self.reopen_failures += 1
            self.reopen_at = now + self._backoff()
            self.get_logger().warning(f'reopen failed ({err}); next try in '
                                      f'{self._backoff():.2f} s', throttle_duration_sec=5.0)
            return False
        self.bus_stats['reconnects'] += 1
        self.reopen_failures = 0
        self.reopen_at = None
        self.get_logger().info('bus reopened')
        if self.lockstep:
            self._send(self.last_frames)     # the bridge still awaits this sample
        return True

    def _alone(self, now):
        """Return the 'virtual reaches only this process' text once alone for a while."""
        if self.bus is None or now - self.started_at < NO_PEER_TIMEOUT or \
                virtual_peers(self.bus) != 0:
            return ''
        text = (f'nobody else in this process is on virtual channel '
                f'{self.cfg["can.channel"]!r}: {VIRTUAL_ONLY_IN_PROCESS}')
        if not self.alone_warned:
            self.alone_warned = True
            self.get_logger().warning(f'no bridge for {NO_PEER_TIMEOUT} s; {text}')
        return text

    def _publish_clock(self):
        # As plant_sim: only nodes with use_sim_time (and recorders) listen; one kept
        # message, its stamp rewritten (sec_to_stamp's rounding).
        if not self.pub_clock.get_subscription_count():
            return
        set_stamp(self.clock_msg.clock, sec_to_ns(self.sample * self.dt))
        self.pub_clock.publish(self.clock_msg)

    # --- stepping -----------------------------------------------------------

    def _on_timer(self):
        """Real time: run every sample due by now (catch-up after a late callback)."""
        for due in self.clock.due(self._now()):
            self._tick(due)

    def _tick(self, now=None):
        """
        Real time: one sample on the bus (without a bus while it is lost).

        :param now: the sample's time [s] (None: :meth:`_now`)
        """
        now = self._now() if now is None else now
        if self.bus is None and not self._maybe_reopen(now):
            if self.reopen_at is not None:
                self.emulator.step(now, self.dt)     # the device runs on; frames go nowhere
                self.bus_stats['samples_unsent'] += 1
                self.sample += 1
            return
        if not self.alone_warned:
            self._alone(now)
        try:
            self.emulator.run_on_bus(self.bus, now, self.dt)
        except BusConnectionLost as err:
            self._lost_bus(err)
        self.sample += 1

    def _poll(self):
        """Lockstep: step once per accepted command frame."""
        if self.bus is None and not self._maybe_reopen(self._now()):
            return
        if not self.alone_warned:
            self._alone(self._now())
        for _ in range(1000):
            try:
                message = self.bus.recv(timeout=0.0)
            except (can.CanError, OSError) as err:
                self.tx_errors += 1
                if is_connection_lost(err):
                    self._lost_bus(err)
                    return
                break
            if message is None:
                break
            if self.gate.accept(message) is None:
                self.emulator.receive(message)     # counted by the device at its next step
                continue
            frames = self.emulator.step(self.sample * self.dt, self.dt, [message])
            self.sample += 1
            self._send(frames)
            self._publish_clock()
            if self.bus is None:
                return
        now = self._now()
        if self.sent_at is not None and now - self.sent_at >= \
                self.cfg['lockstep_resend_period']:
            self._send(self.last_frames)

    def _diagnose(self):
        stats = self.emulator.stats
        drops = stats.pop('rx_drops')
        values = {**stats, **{f'rx_drops.{k}': v for k, v in sorted(drops.items())},
                  'samples': self.sample, 'bus_tx_errors': self.tx_errors,
                  'voltage_v': f'{self.emulator.applied_voltage:.3f}',
                  'enabled': self.emulator.applied_enabled,
                  'faults': describe_faults(self.emulator.faults),
                  'interface': self.cfg['can.interface'], 'channel': self.cfg['can.channel'],
                  'bus': 'open' if self.bus is not None else 'lost',
                  **dict(sorted(self.bus_stats.items()))}
        if not self.lockstep:
            values.update(self.clock.diagnostic_values())
        level, message = DiagnosticsPublisher.OK, 'lockstep' if self.lockstep else 'real time'
        alone = self._alone(self._now())
        if self.emulator.fault_bits:
            level, message = DiagnosticsPublisher.WARN, f'fault bits {self.emulator.fault_bits}'
        if alone:
            level, message = DiagnosticsPublisher.WARN, f'no bridge; {alone}'
        if self.bus is None:
            level, message = DiagnosticsPublisher.WARN, 'bus lost: reopening'
        return level, message, values

    def on_shutdown(self):
        """Close the bus."""
        self.close()

    def close(self):
        """Shut the bus down (idempotent; no reopen after it)."""
        self.reopen_at = None
        if self.bus is not None:
            self.bus.shutdown()
            self.bus = None

    def destroy_node(self):
        """Close the bus, then destroy the node."""
        self.close()
        return super().destroy_node()


def main(args=None):
    """Run ``amplifier_emulator`` alone (``ros2 run clutch_actuator amplifier_emulator``)."""
    return node_main('amplifier_emulator', lambda context: AmplifierEmulatorNode(
        context=context, own_process=True), args)


if __name__ == '__main__':
    raise SystemExit(main())
