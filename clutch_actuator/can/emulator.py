# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The motor amplifier and the Hall encoder as a CAN device, around the plant model.

:class:`AmplifierEmulator` wraps :class:`clutch_actuator.core.plant.ClutchPlant`
and speaks the frames of the DBC database (``config/clutch_actuator.dbc``):
it consumes ``AmplifierCommand`` frames (voltage, enable, alive counter,
checksum) and produces, every sample, ``AmplifierStatus`` (measured current,
supply voltage, fault bits), ``Encoder`` (raw count) and the rig's sensor
frames (``InputShaft``, ``OutputShaft``, ``InertiaDisk``).

Amplifier behaviour (as a real drive with a CAN watchdog):

* It starts disabled, at 0 V, without fault.
* A received command frame is validated: wrong length (DLC), unknown
  identifier, bad checksum, a repeated alive counter, a remote or error frame
  are dropped and counted in :attr:`AmplifierEmulator.stats`; never raised.
* The newest valid command of a sample sets the voltage (clamped to the supply)
  and the enable flag. The voltage is applied while enabled and fresh.
* A command older than ``command_timeout`` while enabled is a timeout: the
  amplifier applies 0 V and reports ``FaultCommandTimeout``; as the DBC
  states, the next valid command clears it (the bridge latches its own FAULT).

Time is made up: :meth:`AmplifierEmulator.step` takes ``t`` and ``dt``, so the
device is deterministic without a bus. :meth:`AmplifierEmulator.run_on_bus`
moves the same frames through a python-can bus and never blocks.

Fault switches (:class:`EmulatorFaults`, settable at any time through
:attr:`AmplifierEmulator.faults` or :meth:`AmplifierEmulator.set_faults`) act on
the frames the device sends: drop (seeded probability or every N-th), delay by
N samples, freeze or offset the encoder, corrupt checksums, stop answering,
send error frames.
"""

from collections import Counter, deque
from dataclasses import dataclass, field, fields, replace
import math
import random

import can
from clutch_actuator.can.bus import BusConnectionLost
from clutch_actuator.can.protocol import (
    checksum, COMMAND, DEVICE_FRAMES, ENCODER, Protocol, Receiver, Sender, STATUS,
    wrap_count)
from clutch_actuator.core.errors import ParameterError
from clutch_actuator.core.plant import ClutchPlant

FAULT_FIELDS = ('over_current', 'under_voltage', 'over_temperature', 'command_timeout',
                'internal_fault')
"""The fault fields of ``amplifier_status``; bit k of :attr:`AmplifierEmulator.fault_bits`."""
FAULT_COMMAND_TIMEOUT = 1 << FAULT_FIELDS.index('command_timeout')
"""Fault bit: the command watchdog expired while enabled."""

TX_FRAMES = DEVICE_FRAMES

# SocketCAN error-frame classes (linux/can/error.h): protocol violation, bus error.
CAN_ERR_PROT = 0x008
CAN_ERR_BUSERROR = 0x080
CAN_ERR_PROT_FORM = 0x02

MAX_RX_PER_SAMPLE = 10000
"""Most frames :meth:`AmplifierEmulator.run_on_bus` reads in one sample (a flood never hangs)."""


@dataclass
class EmulatorFaults:
    """
    Fault switches of the emulated device; every field off by default.

    The frame faults (drop, delay, corrupt) act on the frames named in
    ``frames`` (empty: every frame the device sends).

    Attributes: ``drop_probability`` (each frame dropped with this probability,
    from a generator seeded with ``seed``); ``drop_every`` (every N-th frame
    dropped, 0 off); ``delay_samples`` (frames leave N samples late);
    ``freeze_encoder`` (the encoder count stays at its value when switched
    on); ``encoder_offset`` [count] (added to the raw count); ``corrupt_checksum``
    (the checksum of the frames is wrong); ``silent`` (the device sends
    nothing; frames due meanwhile are lost); ``error_frames`` (error frames
    sent per sample); ``frames`` (names of the frames the frame faults act
    on); ``seed`` (of the drop generator).
    """

    drop_probability: float = 0.0
    drop_every: int = 0
    delay_samples: int = 0
    freeze_encoder: bool = False
    encoder_offset: int = 0
    corrupt_checksum: bool = False
    silent: bool = False
    error_frames: int = 0
    frames: tuple = field(default_factory=tuple)
    seed: int = 0

    def __post_init__(self):
        """Validate every switch; raise :class:`ParameterError` naming a bad one."""
        p = self.drop_probability
        if isinstance(p, bool) or not isinstance(p, (int, float)) or not (
                math.isfinite(p) and 0.0 <= p <= 1.0):
            raise ParameterError('faults.drop_probability', p, 'a probability in [0, 1]')
        for name in ('drop_every', 'delay_samples', 'error_frames', 'seed'):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ParameterError(f'faults.{name}', value, 'an integer >= 0')
        if isinstance(self.encoder_offset, bool) or not isinstance(self.encoder_offset, int):
            raise ParameterError('faults.encoder_offset', self.encoder_offset,
                                 'an integer number of counts')
        for name in ('freeze_encoder', 'corrupt_checksum', 'silent'):
            if not isinstance(getattr(self, name), bool):
                raise ParameterError(f'faults.{name}', getattr(self, name), 'true or false')
        if isinstance(self.frames, str):
            self.frames = (self.frames,)
        self.frames = tuple(self.frames)
        unknown = [f for f in self.frames if f not in TX_FRAMES]
        if unknown:
            raise ParameterError('faults.frames', unknown, f'names among {TX_FRAMES}')

    @classmethod
    def from_dict(cls, values):
        """
        Build the switches from a mapping, refusing unknown keys.

        :param values: mapping of field names to values
        :return: :class:`EmulatorFaults`
        """
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ParameterError('faults', unknown[0], f'one of {sorted(known)}')
        return cls(**dict(values))

    def applies_to(self, name):
        """
        Return whether the frame faults act on the frame ``name``.

        :param name: DBC message name
        """
        return not self.frames or name in self.frames


class AmplifierEmulator:
    """
    The amplifier and Hall encoder of the rig, answering over CAN with the plant model.

    >>> emu = AmplifierEmulator()
    >>> frames = emu.step(0.0, 1e-3)            # no command yet: 0 V, disabled
    >>> [emu.protocol.decode(f) for f in frames]
    """

    def __init__(self, params=None, protocol=None, bus=None, *, command_timeout=0.02,
                 faults=None, plant=None):
        """
        Build the device at rest, disabled.

        :param params: :class:`ModelParams` of the plant (default: the documented set)
        :param protocol: :class:`clutch_actuator.can.protocol.Protocol` (default: the
            project's DBC and default mapping)
        :param bus: a python-can bus used by :meth:`run_on_bus` when none is given
        :param command_timeout: age [s] after which an enabled command counts as
            lost (0 disables the watchdog)
        :param faults: :class:`EmulatorFaults` or a mapping of its fields
        :param plant: an existing :class:`ClutchPlant` (overrides ``params``)
        """
        if not (isinstance(command_timeout, (int, float)) and math.isfinite(command_timeout)
                and command_timeout >= 0.0):
            raise ParameterError('command_timeout', command_timeout, 'a finite age >= 0 [s]')
        self.plant = plant if plant is not None else ClutchPlant(params)
        self.params = self.plant.params
        self.protocol = protocol if protocol is not None else Protocol()
        self.bus = bus
        self.command_timeout = float(command_timeout)
        self.supply_voltage = self.params.motor.supply_voltage
        self._count_bits = self.protocol.bits(ENCODER, 'count')
        self._tx_names = tuple(name for name in TX_FRAMES if self.protocol.has(name))
        self._senders = {name: Sender(self.protocol, name) for name in self._tx_names}
        # Per frame: its fields with their DBC limits (Protocol.clamp's, looked up once).
        self._tx_fields = {name: tuple((key, *self.protocol.limits(name, key))
                                       for key in self.protocol.fields(name))
                           for name in self._tx_names}
        self._rx = Receiver(self.protocol, COMMAND)
        self._rx_other = Counter()
        self._inbox = deque()
        self._pending = deque()  # (release sample, message)
        self._sample = 0
        self._drop_index = 0
        self._frozen_count = None
        self._faults = EmulatorFaults()
        self._rng = random.Random(0)
        self.faults = faults
        self._stats = dict.fromkeys((
            'rx_frames', 'tx_frames', 'tx_dropped', 'tx_delayed', 'tx_silenced', 'tx_errors',
            'tx_error_frames', 'timeouts', 'sensor_saturations'), 0)
        self.enabled = False
        self.command_voltage = 0.0
        self.applied_voltage = 0.0
        self.applied_enabled = False
        self.fault_bits = 0
        self.last_command_time = None
        self.last_sample = self.plant.last

    # --- fault switches -----------------------------------------------------

    @property
    def faults(self):
        """Return the current :class:`EmulatorFaults` (assign one, a mapping or None)."""
        return self._faults

    @faults.setter
    def faults(self, value):
        if value is None:
            value = EmulatorFaults()
        elif not isinstance(value, EmulatorFaults):
            value = EmulatorFaults.from_dict(value)
        self._set_faults(value)

    def set_faults(self, **changes):
        """
        Change some fault switches and keep the others.

        :param changes: fields of :class:`EmulatorFaults` to change
        :return: the new :class:`EmulatorFaults`
        """
        known = {f.name for f in fields(EmulatorFaults)}
        unknown = sorted(set(changes) - known)
        if unknown:
            raise ParameterError('faults', unknown[0], f'one of {sorted(known)}')
        self._set_faults(replace(self._faults, **changes))
        return self._faults

    def _set_faults(self, new):
        old = self._faults
        if new.seed != old.seed or new.drop_probability != old.drop_probability:
            self._rng = random.Random(new.seed)
        if new.drop_every != old.drop_every:
            self._drop_index = 0
        if not new.freeze_encoder:
            self._frozen_count = None
        elif self._frozen_count is None:
            self._frozen_count = self._raw_count(self.plant.last.sensed.encoder_count)
        self._faults = new

    # --- receiving ----------------------------------------------------------

    def receive(self, message):
        """
        Queue a received frame; it is validated and used by the next :meth:`step`.

        :param message: :class:`can.Message`
        """
        self._inbox.append(message)

    @property
    def stats(self):
        """
        Return the device's counters.

        Keys: ``rx_frames`` (received), ``rx_accepted`` (valid commands),
        ``rx_lost`` (commands a jump of the alive counter skipped), ``rx_drops``
        (``Counter``: reason of :data:`clutch_actuator.can.protocol.REASONS`, or
        'not_a_frame', -> frames dropped), ``rx_dropped`` (their sum), ``tx_frames``
        (sent), ``tx_dropped`` / ``tx_delayed`` / ``tx_silenced`` (by the fault
        switches), ``tx_errors`` (refused by the bus), ``tx_error_frames``,
        ``timeouts`` (watchdog expiries), ``sensor_saturations`` (values clamped
        into the DBC range).
        """
        drops = self._rx.drops + self._rx_other
        return dict(self._stats, rx_accepted=self._rx.accepted, rx_lost=self._rx.lost,
                    rx_drops=drops, rx_dropped=sum(drops.values()))

    def _consume(self, message, t):
        self._stats['rx_frames'] += 1
        if not isinstance(message, can.Message):
            self._rx_other['not_a_frame'] += 1
            return
        command = self._rx.accept(message)
        if command is None:
            return
        voltage = float(command['voltage'])
        if not math.isfinite(voltage):
            voltage = 0.0
        self.command_voltage = min(max(voltage, -self.supply_voltage), self.supply_voltage)
        self.enabled = bool(command['enable'])
        self.last_command_time = t
        self.fault_bits &= ~FAULT_COMMAND_TIMEOUT

    # --- one sample ---------------------------------------------------------

    def step(self, t, dt, received=()):
        """
        Run the device for one sample and return the frames it sends now.

        :param t: time at the start of the sample [s] (made-up or measured)
        :param dt: sample period [s]
        :param received: frames received since the last sample (besides those
            queued with :meth:`receive`)
        :return: list of :class:`can.Message` to put on the bus, in order
        """
        self._inbox.extend(received)
        while self._inbox:
            self._consume(self._inbox.popleft(), t)
        if self.enabled and not self.fault_bits & FAULT_COMMAND_TIMEOUT and \
                self.command_timeout > 0.0 and self.last_command_time is not None and \
                t - self.last_command_time > self.command_timeout + 1e-12:
            self.fault_bits |= FAULT_COMMAND_TIMEOUT
            self._stats['timeouts'] += 1
        live = self.enabled and not self.fault_bits & FAULT_COMMAND_TIMEOUT
        self.applied_enabled = live
        self.applied_voltage = self.command_voltage if live else 0.0
        self.last_sample = self.plant.step(self.applied_voltage, dt)
        return self._transmit(self._frames(self.last_sample.sensed))

    def _raw_count(self, count):
        return wrap_count(int(count) + self._faults.encoder_offset, self._count_bits)

    def _frames(self, sensed):
        values = {
            STATUS: dict({'current': sensed.motor_current,
                          'supply_voltage': self.supply_voltage,
                          'enabled': int(self.applied_enabled)},
                         **{n: (self.fault_bits >> k) & 1 for k, n in enumerate(FAULT_FIELDS)}),
            ENCODER: {'count': self._frozen_count if self._faults.freeze_encoder
                      else self._raw_count(sensed.encoder_count)},
            'input_shaft': {'speed': sensed.input_speed, 'torque': sensed.input_torque},
            'output_shaft': {'speed': sensed.output_speed, 'torque': sensed.output_torque},
            'inertia_disk': {'speed': sensed.disk_speed},
        }
        out = []
        stats, senders, tx_fields = self._stats, self._senders, self._tx_fields
        corrupt = self._faults.corrupt_checksum
        for name in self._tx_names:
            fields_ = {}
            saturations = 0
            given = values[name]
            for key, lo, hi in tx_fields[name]:
                # As Protocol.clamp: NaN gives 0, then the limits. Compared as floats
                # (the values are floats, numpy floats, bools and counts below 2**53).
                number = float(given.get(key, 0))
                clamped = min(max(0.0 if number != number else number, lo), hi)
                fields_[key] = clamped
                saturations += clamped != number
            stats['sensor_saturations'] += saturations
            message = senders[name].message(fields_)
            if corrupt and self._faults.applies_to(name):
                message = corrupted(message)
            out.append((name, message))
        return out

    def _transmit(self, produced):
        f, st = self._faults, self._stats
        if not (self._pending or f.drop_every or f.drop_probability > 0.0 or f.delay_samples):
            # No frame fault that drops or delays: every frame is due now (as below).
            due = [message for _, message in produced]
            produced = ()
        else:
            due = None
        for name, message in produced:
            if f.applies_to(name) and self._drop(f):
                st['tx_dropped'] += 1
                continue
            delay = f.delay_samples if f.applies_to(name) else 0
            if delay:
                st['tx_delayed'] += 1
            self._pending.append((self._sample + delay, message))
        if due is None:
            due = [m for release, m in self._pending if release <= self._sample]
            self._pending = deque((r, m) for r, m in self._pending if r > self._sample)
        self._sample += 1
        for _ in range(f.error_frames):
            due.append(error_frame())
        if f.silent:
            st['tx_silenced'] += len(due)
            return []
        st['tx_error_frames'] += f.error_frames
        st['tx_frames'] += len(due) - f.error_frames
        return due

    def _drop(self, f):
        drop = False
        if f.drop_every:
            self._drop_index += 1
            drop = self._drop_index % f.drop_every == 0
        if f.drop_probability > 0.0:
            drop = (self._rng.random() < f.drop_probability) or drop
        return drop

    # --- on a python-can bus ------------------------------------------------

    def run_on_bus(self, bus, t, dt):
        """
        Read every waiting frame, step one sample and send the answer; never blocks.

        A bus with ``send_many`` (:class:`~clutch_actuator.can.bus.SocketcandBus`)
        gets the sample's frames in one call (one TCP write).

        :param bus: python-can bus (None: the one given to the constructor)
        :param t: time at the start of the sample [s]
        :param dt: sample period [s]
        :return: the frames sent (those the bus refused are counted in ``tx_errors``)
        :raises BusConnectionLost: the bus's connection is gone (reopen it); the
            sample was stepped if the receive went through
        """
        bus = self.bus if bus is None else bus
        for _ in range(MAX_RX_PER_SAMPLE):
            try:
                message = bus.recv(timeout=0.0)
            except (can.CanError, OSError) as err:
                self._rx_other['bus_error'] += 1
                if isinstance(err, BusConnectionLost):
                    raise
                break
            if message is None:
                break
            self._inbox.append(message)
        frames = self.step(t, dt)
        send_many = getattr(bus, 'send_many', None)
        if send_many is not None and frames:
            # socketcand: the sample's frames in one TCP write
            try:
                send_many(frames)
            except (can.CanError, OSError) as err:
                self._stats['tx_errors'] += len(frames)
                if isinstance(err, BusConnectionLost):
                    raise
                return []
            return frames
        sent = []
        for message in frames:
            try:
                bus.send(message, timeout=0.0)
            except (can.CanError, OSError) as err:
                self._stats['tx_errors'] += 1
                if isinstance(err, BusConnectionLost):
                    raise
                continue
            sent.append(message)
        return sent


def error_frame():
    """Return a SocketCAN-style error frame (protocol violation: form error)."""
    data = bytearray(8)
    data[2] = CAN_ERR_PROT_FORM
    return can.Message(arbitration_id=CAN_ERR_PROT | CAN_ERR_BUSERROR, is_error_frame=True,
                       is_extended_id=False, data=bytes(data))


def corrupted(message):
    """
    Return a copy of a frame whose checksum byte is wrong (the rest unchanged).

    The checksum byte is the last one that matches :func:`protocol.checksum`.

    :param message: a valid :class:`can.Message`
    """
    data = bytearray(message.data)
    for index in reversed(range(len(data))):
        if data[index] == checksum(message.arbitration_id, data, index):
            data[index] ^= 0xFF
            break
    return can.Message(arbitration_id=message.arbitration_id, is_extended_id=False,
                       data=bytes(data), dlc=message.dlc, timestamp=message.timestamp)
