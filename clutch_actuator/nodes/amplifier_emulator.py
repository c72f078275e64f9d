# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
``amplifier_emulator``: the amplifier and Hall encoder as a CAN device, for HIL without hardware.

Wraps :class:`clutch_actuator.can.emulator.AmplifierEmulator` (the plant model
behind the DBC's frames) on a python-can bus from the same ``can.*``
parameters as ``can_bridge`` (``can.interface`` 'virtual' and one
``can.channel`` put both in one process on python-can's in-process bus).

Time: real time by default (a steady timer at the sample period calls
``run_on_bus``). With ``lockstep`` the device sends the frames of sample 0 at
start, then steps exactly once per accepted command frame and sends the frames
of the new sample, and publishes ``/clock`` with the sample time ``n * dt``.
Frames of the current sample are sent again after ``lockstep_resend_period``
without an answer (the bridge drops a copy it already has as 'repeated').

Fault switches, settable at run time (``ros2 param set``): ``fault.drop_probability``,
``fault.drop_every``, ``fault.delay_samples``, ``fault.freeze_encoder``,
``fault.encoder_offset``, ``fault.corrupt_checksum``, ``fault.silent``,
``fault.error_frames``, ``fault.seed`` (see :class:`EmulatorFaults`).
"""

from dataclasses import fields as dataclass_fields
import time

import can
from clutch_actuator.can.emulator import (
    AmplifierEmulator, COMMAND, EmulatorFaults, ENCODER, FAULT_FIELDS, STATUS, TX_FRAMES)
from clutch_actuator.can.protocol import Receiver, Sender, wrap_count
from clutch_actuator.core.errors import ClutchActuatorError
from clutch_actuator.nodes.can_bridge import load_protocol, open_bus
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

NODE_SPECS = [
    ParamSpec('lockstep', False, 'step once per accepted command frame and publish /clock',
              '-', None, read_only=True),
    ParamSpec('can.interface', 'virtual', 'python-can interface of the emulated device',
              '-', None, read_only=True),
    ParamSpec('can.channel', 'clutch', 'python-can channel', '-', None, read_only=True),
    ParamSpec('can.bitrate', 500000, 'CAN bit rate (for interfaces that take one)', 'bit/s',
              (10000, 1000000), read_only=True, integer=True),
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

    def __init__(self, node_name='amplifier_emulator', **kwargs):
        """
        Create the node and open its bus.

        :param node_name: ROS node name
        :param kwargs: passed to ``rclpy.node.Node``
        :raises ParameterError: a bad interface, channel, DBC or fault switch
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
        self.bus = open_bus(values['can.interface'], values['can.channel'],
                            values['can.bitrate'])
        self.wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.sample = 0
        self.tx_errors = 0
        self.last_frames = []
        self.sent_at = None
        if self.lockstep:
            self.gate = Receiver(self.protocol, COMMAND)
            self.pub_clock = self.create_publisher(ClockMsg, '/clock', 10)
            self.clock_msg = ClockMsg()
            self._send(self._initial_frames())
            self._publish_clock()
            self.create_timer(values['can.poll_period'], self._poll, clock=self.wall)
        else:
            self.create_timer(self.dt, self._tick, clock=self.wall)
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

    def _send(self, frames):
        for message in frames:
            try:
                self.bus.send(message, timeout=0.0)
            except (can.CanError, OSError):
                self.tx_errors += 1
        self.last_frames = list(frames)
        self.sent_at = time.monotonic()    # the timers' steady clock, without an rclpy Time

    def _publish_clock(self):
        # As plant_sim: only nodes with use_sim_time (and recorders) listen; one kept
        # message, its stamp rewritten (sec_to_stamp's rounding).
        if not self.pub_clock.get_subscription_count():
            return
        set_stamp(self.clock_msg.clock, sec_to_ns(self.sample * self.dt))
        self.pub_clock.publish(self.clock_msg)

    # --- stepping -----------------------------------------------------------

    def _tick(self):
        """Real time: one sample on the bus."""
        if self.bus is None:
            return
        now = time.monotonic()
        self.emulator.run_on_bus(self.bus, now, self.dt)
        self.sample += 1

    def _poll(self):
        """Lockstep: step once per accepted command frame."""
        if self.bus is None:
            return
        for _ in range(1000):
            try:
                message = self.bus.recv(timeout=0.0)
            except (can.CanError, OSError):
                self.tx_errors += 1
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
        now = time.monotonic()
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
                  'faults': describe_faults(self.emulator.faults)}
        level, message = DiagnosticsPublisher.OK, 'lockstep' if self.lockstep else 'real time'
        if self.emulator.fault_bits:
            level, message = DiagnosticsPublisher.WARN, f'fault bits {self.emulator.fault_bits}'
        return level, message, values

    def on_shutdown(self):
        """Close the bus."""
        self.close()

    def close(self):
        """Shut the bus down (idempotent)."""
        if self.bus is not None:
            self.bus.shutdown()
            self.bus = None

    def destroy_node(self):
        """Close the bus, then destroy the node."""
        self.close()
        return super().destroy_node()


def main(args=None):
    """Run ``amplifier_emulator`` alone (``ros2 run clutch_actuator amplifier_emulator``)."""
    return node_main('amplifier_emulator', lambda context: AmplifierEmulatorNode(context=context),
                     args)


if __name__ == '__main__':
    raise SystemExit(main())
