# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The CAN protocol core: DBC, logical names, alive counters, checksums, validation.

Nothing here imports rclpy; the ``can_bridge`` node and the
``amplifier_emulator`` share it.

**Frame layout** (``config/clutch_actuator.dbc``; 11-bit identifiers, 8 data
bytes, Intel byte order; start bit and length in bits):

========  ================  ==============================================================
id        message           signals
========  ================  ==============================================================
0x200     AmplifierCommand  VoltageCommand 0|16 signed, 0.025 V, [-60, 60] V; Enable 16|1
0x201     AmplifierStatus   MeasuredCurrent 0|16 signed, 0.01 A, [-100, 100] A;
                            SupplyVoltage 16|16, 0.01 V, [0, 80] V; FaultOverCurrent 32,
                            FaultUnderVoltage 33, FaultOverTemperature 34,
                            FaultCommandTimeout 35, FaultInternal 36; Enabled 40
0x202     Encoder           EncoderCount 0|32 unsigned, wrapping, 145 count/rad
0x210     InputShaft        Speed 0|24 signed, 0.001 rad/s, [-1000, 1000] rad/s;
                            Torque 24|16 signed, 0.01 N*m, [-300, 300] N*m
0x211     OutputShaft       as InputShaft
0x212     InertiaDisk       Speed 0|24 as InputShaft
========  ================  ==============================================================

Every frame ends with AliveCounter 48|4 and Checksum 56|8 (byte 7).

**Alive counter**: the sender increments it modulo 2**length (16) with each
frame (:class:`Sender`); a receiver drops a frame whose counter equals the
previous accepted one ('repeated') and counts the frames a jump skipped
(:attr:`Receiver.lost`).

**Checksum**: CRC-8 SAE J1850 (polynomial 0x1D, initial value 0xFF, final XOR
0xFF, not reflected; check value 0x4B for ``b'123456789'``) over the
identifier's low byte, its high byte, then every data byte except the checksum
byte, in order (:func:`checksum`). Covering the identifier catches a payload
that arrives under another message's id.

**Rounding**: cantools scales a physical value to raw as
``round((value - offset) / scale)``, to the nearest step: 52.8 V at
0.025 V/bit is 2111.9999999999995 in floating point and encodes to 2112
(truncation would give 2111). With ``strict=True`` it refuses a physical value
outside the DBC's [minimum, maximum] before rounding. Nothing is rounded here
by hand.

**Validation**: one mechanism for every message. :meth:`Protocol.decode`
raises :class:`FrameError` whose ``reason`` is one of :data:`REASONS`; the raw
value of every signal is checked against the DBC range in integer steps, so a
decoded value is always finite and within [minimum, maximum].
:class:`Receiver` adds the alive-counter check and counts drops per reason.

**Mapping**: the node code speaks logical names ('amplifier_command',
field 'voltage'); :data:`DEFAULT_MAPPING` ties them to the DBC's message and
signal names. Another amplifier is another DBC and another mapping (from
YAML), not code.

**Speed**: cantools stays the definition of every frame, but calling it per
frame (validation, bitstruct packing, dict building) and crccheck's bitwise
CRC loop cost most of a lockstep sample's time. :class:`FrameCodec` is built
once per message from the cantools message: bit positions, widths and
signedness from its signals, the physical-to-raw conversion is the signal's
own cantools conversion object; the checksum uses a 256-entry table built
from crccheck's own :class:`Crc8SaeJ1850`. Messages it cannot lay out
(see :class:`FrameCodec`) go through cantools for every frame, and so does
any value the fast path is not certain about (out of range, not a number):
errors and results are cantools' own. ``Protocol(fast=False)`` uses cantools
for everything; ``test/test_can_protocol.py`` holds both to identical
bytes, values and errors for every message of the DBC.
"""

from collections import Counter
from dataclasses import dataclass, replace
import math
from pathlib import Path

import can
import cantools
from clutch_actuator.core.config import config_file
from clutch_actuator.core.errors import ClutchActuatorError, ConfigError
from crccheck.crc import Crc8SaeJ1850

#: Why a received frame was dropped.
REASONS = (
    'error_frame',   # an error frame (msg.is_error_frame)
    'remote_frame',  # a remote transmission request
    'unknown_id',    # extended id, an id not in the mapping, or another message's id
    'dlc',           # DLC or data length differs from the DBC's message length
    'checksum',      # the checksum byte does not match
    'decode',        # cantools could not decode the payload
    'range',         # a signal's raw value outside the DBC's [minimum, maximum]
    'repeated',      # the alive counter equals the previous accepted frame's
)

#: Logical names -> DBC names. ``signals`` maps field names to signal names;
#: ``alive_counter`` and ``checksum`` name the signals with those roles (None: absent).
DEFAULT_MAPPING = {
    'amplifier_command': {
        'message': 'AmplifierCommand',
        'signals': {'voltage': 'VoltageCommand', 'enable': 'Enable'},
        'alive_counter': 'AliveCounter',
        'checksum': 'Checksum',
    },
    'amplifier_status': {
        'message': 'AmplifierStatus',
        'signals': {
            'current': 'MeasuredCurrent',
            'supply_voltage': 'SupplyVoltage',
            'over_current': 'FaultOverCurrent',
            'under_voltage': 'FaultUnderVoltage',
            'over_temperature': 'FaultOverTemperature',
            'command_timeout': 'FaultCommandTimeout',
            'internal_fault': 'FaultInternal',
            'enabled': 'Enabled',
        },
        'alive_counter': 'AliveCounter',
        'checksum': 'Checksum',
    },
    'encoder': {
        'message': 'Encoder',
        'signals': {'count': 'EncoderCount'},
        'alive_counter': 'AliveCounter',
        'checksum': 'Checksum',
    },
    'input_shaft': {
        'message': 'InputShaft',
        'signals': {'speed': 'Speed', 'torque': 'Torque'},
        'alive_counter': 'AliveCounter',
        'checksum': 'Checksum',
    },
    'output_shaft': {
        'message': 'OutputShaft',
        'signals': {'speed': 'Speed', 'torque': 'Torque'},
        'alive_counter': 'AliveCounter',
        'checksum': 'Checksum',
    },
    'inertia_disk': {
        'message': 'InertiaDisk',
        'signals': {'speed': 'Speed'},
        'alive_counter': 'AliveCounter',
        'checksum': 'Checksum',
    },
}


class ProtocolError(ClutchActuatorError, ValueError):
    """The DBC or the mapping is unusable, or a value cannot be encoded."""


class FrameError(ClutchActuatorError):
    """A received frame is invalid; ``reason`` is one of :data:`REASONS`."""

    def __init__(self, reason, detail=''):
        self.reason = reason
        self.detail = detail
        super().__init__(f'{reason}: {detail}' if detail else reason)


@dataclass(frozen=True, eq=False)
class Decoded:
    """
    One valid frame in logical terms.

    Attributes: ``name`` (logical message name), ``values`` (field -> float,
    int or bool), ``alive`` (alive counter or None), ``timestamp`` [s] (the
    python-can message's).
    """

    name: str
    values: dict
    alive: object
    timestamp: float

    def __getitem__(self, field):
        """
        Return the value of one field.

        :param field: logical field name, e.g. 'voltage'
        """
        return self.values[field]


# Logical names of the frames the bridge and the device exchange (DEFAULT_MAPPING keys).
COMMAND = 'amplifier_command'
STATUS = 'amplifier_status'
ENCODER = 'encoder'
SENSOR_FRAMES = ('input_shaft', 'output_shaft', 'inertia_disk')
DEVICE_FRAMES = (STATUS, ENCODER) + SENSOR_FRAMES
"""Frames the amplifier/encoder device sends each sample."""


def default_dbc_path():
    """Locate ``config/clutch_actuator.dbc``: source tree, then the installed share folder."""
    try:
        return config_file('clutch_actuator.dbc')
    except ConfigError as err:
        raise ProtocolError(str(err)) from None


def _crc8_table(crc):
    """
    Return (table, initial register, final XOR) of a non-reflected CRC-8 class of crccheck.

    Derived from the class itself: ``table[b]`` is the register after the byte
    ``b`` from register 0; the register starts at ``calc(b'') ^ xor`` and the
    result is ``register ^ xor``. None if the table does not reproduce the
    class on its check value and on a spread of payloads (then crccheck is
    used for every frame).

    :param crc: crccheck CRC class, e.g. :class:`Crc8SaeJ1850`
    """
    xor = crc.calc(b'', initvalue=0)
    table = tuple(crc.calc(bytes((b,)), initvalue=0) ^ xor for b in range(256))
    init = crc.calc(b'') ^ xor
    samples = [b'123456789', bytes(range(256)), bytes(range(255, -1, -3)), b'\x00' * 9,
               b'\xff' * 9] + [bytes((b, (b * 37) & 0xFF, (b * 101) & 0xFF)) for b in range(256)]
    for data in samples:
        reg = init
        for byte in data:
            reg = table[reg ^ byte]
        if reg ^ xor != crc.calc(data):
            return None
    return table, init, xor


_CRC8 = _crc8_table(Crc8SaeJ1850)


def _crc_register(reg, data):
    """Return the CRC-8 register after ``data`` from ``reg`` (the table of :data:`_CRC8`)."""
    table = _CRC8[0]
    for byte in data:
        reg = table[reg ^ byte]
    return reg


def checksum(frame_id, data, checksum_byte=7):
    """
    Return the CRC-8 SAE J1850 of a frame (see the module docstring).

    :param frame_id: 11-bit arbitration id
    :param data: the payload; the byte at ``checksum_byte`` is left out
    :param checksum_byte: index of the checksum byte in ``data``
    """
    covered = bytes((frame_id & 0xFF, (frame_id >> 8) & 0xFF))
    covered += bytes(data[:checksum_byte]) + bytes(data[checksum_byte + 1:])
    if _CRC8 is None:
        return Crc8SaeJ1850.calc(covered)
    return _crc_register(_CRC8[1], covered) ^ _CRC8[2]


def wrap_count(count, bits=32):
    """
    Return a continuous counter value as the raw, wrapping counter of ``bits`` bits.

    :param count: integer count, may be negative or beyond the counter's range
    :param bits: width of the raw counter
    """
    return int(count) % (1 << bits)


@dataclass(frozen=True)
class _Field:
    name: str
    signal: str
    kind: str        # 'bool', 'int' or 'float'
    raw_min: int
    raw_max: int
    scale: float
    offset: float
    minimum: float
    maximum: float
    bits: int


@dataclass(frozen=True)
class _Spec:
    name: str
    message: object  # cantools Message
    frame_id: int
    length: int
    fields: tuple
    alive: object    # _Field or None
    checksum: object  # _Field or None
    checksum_byte: object  # int or None
    raw_fields: tuple  # every signal of the message, mapped or not, for the range check
    codec: object = None  # FrameCodec, or None: cantools for every frame


# What FrameCodec.decode does with a signal's raw value.
_CHECK_ONLY, _BOOL, _INT, _FLOAT, _ALIVE = range(5)
_KINDS = {'bool': _BOOL, 'int': _INT, 'float': _FLOAT}


class FrameCodec:
    """
    The fixed layout of one mapped message, precomputed from its cantools message.

    What :meth:`Protocol.encode` and :meth:`Protocol.decode` do through
    cantools, done with integer shifts and masks on the payload read as one
    little-endian integer: per signal its start bit, width, sign, the DBC
    range (with cantools' tolerance of 1e-6 steps) and, to turn a physical
    value into a raw one, the signal's own cantools conversion
    (``numeric_scaled_to_raw``); the unmapped signals' constant bits; the
    checksum as a CRC-8 table from crccheck (:func:`checksum`), started from
    the register after the identifier bytes.

    Supported layouts: a plain message (not a container, not multiplexed) whose
    signals are all little-endian (Intel) integers, none of them past the
    payload, the checksum (if any) one whole byte, and the unmapped signals
    encodable at their default. :meth:`build` returns None for any other
    message (a big-endian / Motorola signal, a float signal, multiplexing),
    and :class:`Protocol` then uses cantools for every frame of it.

    :meth:`encode` returns None where it is not certain to give cantools'
    result (a missing or unknown field, a value that is not a finite number,
    outside the DBC range or beyond the signal's bits); the caller then goes
    through cantools, which raises its own error.
    """

    def __init__(self, spec, encoders, constant, alive, decoders, values, crc_init):
        self.frame_id = spec.frame_id
        self.length = spec.length
        self.checksum_byte = spec.checksum_byte
        self._encoders = encoders
        self._n_fields = len(encoders)
        self._constant = constant
        self._alive = alive
        self._decoders = decoders
        self._values = values
        self._crc_init = crc_init

    @staticmethod
    def _layout(signal, length):
        """Return (shift, mask, raw lo, raw hi) of a signal, or None if unsupported."""
        if signal.byte_order != 'little_endian' or signal.conversion.is_float or \
                signal.length < 1 or signal.start + signal.length > 8 * length:
            return None
        if signal.is_signed:
            lo, hi = -(1 << (signal.length - 1)), (1 << (signal.length - 1)) - 1
        else:
            lo, hi = 0, (1 << signal.length) - 1
        return signal.start, (1 << signal.length) - 1, lo, hi

    @staticmethod
    def _tolerance(signal):
        """Return the physical (lo, hi) cantools accepts with ``strict=True`` (inf: no limit)."""
        tol = abs(signal.conversion.scale) * 1e-6
        lo = signal.minimum - tol if signal.minimum is not None else -math.inf
        hi = signal.maximum + tol if signal.maximum is not None else math.inf
        return lo, hi

    @classmethod
    def build(cls, spec):
        """
        Return the codec of a compiled message, or None if its layout is not supported.

        :param spec: the message as :class:`Protocol` compiled it
        """
        message = spec.message
        if _CRC8 is None or message.is_container or message.is_multiplexed():
            return None
        signals = {s.name: s for s in message.signals}
        layouts = {}
        for signal in message.signals:
            layout = cls._layout(signal, spec.length)
            if layout is None:
                return None
            layouts[signal.name] = layout
        encoders = []
        for item in spec.fields:
            signal = signals[item.signal]
            shift, mask, lo, hi = layouts[item.signal]
            to_raw = signal.conversion.numeric_scaled_to_raw
            if item.kind != 'float' and all(to_raw(v) == v and type(to_raw(v)) is int
                                            for v in {lo, hi, 0, 1, -1, item.raw_min,
                                                      item.raw_max}):
                to_raw = None   # scale 1, offset 0: cantools' raw value is the integer itself
            encoders.append((item.name, item.kind == 'float', to_raw, *cls._tolerance(signal),
                             lo, hi, shift, mask))
        roles = [item.signal for item in spec.fields]
        roles += [item.signal for item in (spec.alive, spec.checksum) if item is not None]
        if len(set(roles)) != len(roles):
            return None     # one signal in two roles: cantools' path decides which wins
        constant = 0
        for item in spec.raw_fields:
            if item.signal in roles:
                continue
            # Protocol.encode sends a signal the mapping leaves out at its minimum (or 0).
            signal = signals[item.signal]
            value = item.minimum if item.raw_min > 0 or item.raw_max < 0 else 0
            shift, mask, lo, hi = layouts[item.signal]
            low, high = cls._tolerance(signal)
            raw = signal.conversion.numeric_scaled_to_raw(value)
            if not (low <= value <= high and lo <= raw <= hi):
                return None
            constant |= (raw & mask) << shift
        alive = None
        if spec.alive is not None:
            alive = (layouts[spec.alive.signal][0], 1 << spec.alive.bits)
        # Decoding, in the DBC's signal order (the range check's): every signal that is
        # read (a field, the alive counter) or whose DBC range is narrower than its bits.
        roles = {item.signal: (item.name, _KINDS[item.kind], item.scale, item.offset)
                 for item in spec.fields}
        if spec.alive is not None:
            roles[spec.alive.signal] = (None, _ALIVE, 1, 0)
        decoders = []
        for item in spec.raw_fields:
            shift, mask, lo, hi = layouts[item.signal]
            check = item.raw_min > lo or item.raw_max < hi
            if not check and item.signal not in roles:
                continue
            name, kind, scale, offset = roles.get(item.signal, (None, _CHECK_ONLY, 1, 0))
            sign = 1 << (signals[item.signal].length - 1) if lo < 0 else 0
            decoders.append((item.signal, shift, mask, sign, mask + 1, check, item.raw_min,
                             item.raw_max, name, kind, scale, offset))
        names = tuple(item.name for item in spec.fields)
        crc_init = _crc_register(_CRC8[1], bytes((spec.frame_id & 0xFF,
                                                  (spec.frame_id >> 8) & 0xFF)))
        return cls(spec, tuple(encoders), constant, alive, tuple(decoders), names, crc_init)

    def crc(self, data):
        """
        Return the checksum of a payload of this message (as :func:`checksum`).

        :param data: the payload (bytes); its checksum byte is left out
        """
        table, _, xor = _CRC8
        cb = self.checksum_byte
        reg = self._crc_init
        for byte in data[:cb]:
            reg = table[reg ^ byte]
        for byte in data[cb + 1:]:
            reg = table[reg ^ byte]
        return reg ^ xor

    def encode(self, values, alive):
        """
        Return the payload as :meth:`Protocol.encode` would, or None (then ask cantools).

        :param values: field -> physical value
        :param alive: alive counter value
        """
        try:
            if len(values) != self._n_fields:
                return None
            word = self._constant
            for name, is_float, to_raw, low, high, lo, hi, shift, mask in self._encoders:
                # NaN and infinities fail the range check (float) or int() (integral)
                value = float(values[name]) if is_float else int(round(float(values[name])))
                if not low <= value <= high:
                    return None
                raw = value if to_raw is None else to_raw(value)
                if not lo <= raw <= hi:
                    return None
                word |= (raw & mask) << shift
        except (KeyError, TypeError, ValueError, OverflowError):
            return None
        if self._alive is not None:
            shift, modulo = self._alive
            word |= (int(alive) % modulo) << shift
        data = word.to_bytes(self.length, 'little')
        if self.checksum_byte is None:
            return data
        data = bytearray(data)
        data[self.checksum_byte] = self.crc(data)
        return bytes(data)

    def decode(self, spec, data, timestamp):
        """
        Return :class:`Decoded` of a payload of the right length, as :meth:`Protocol.decode`.

        :param spec: the compiled message
        :param data: the payload (bytes, ``length`` long)
        :param timestamp: the message's timestamp [s]
        :raises FrameError: 'checksum' or 'range', with cantools' path's detail
        """
        cb = self.checksum_byte
        if cb is not None:
            table, _, xor = _CRC8
            reg = self._crc_init
            for byte in data[:cb]:
                reg = table[reg ^ byte]
            for byte in data[cb + 1:]:
                reg = table[reg ^ byte]
            expected = reg ^ xor
            if data[cb] != expected:
                raise FrameError('checksum', f'{spec.name}: 0x{data[cb]:02X}, '
                                 f'expected 0x{expected:02X}')
        word = int.from_bytes(data, 'little')
        out = dict.fromkeys(self._values)       # the fields in mapping order
        alive = None
        for signal, shift, mask, sign, full, check, raw_min, raw_max, name, kind, scale, \
                offset in self._decoders:
            value = (word >> shift) & mask
            if value & sign:
                value -= full
            if check and not raw_min <= value <= raw_max:
                raise FrameError('range', f'{spec.name}.{signal}: raw {value}, expected '
                                 f'{raw_min} to {raw_max}')
            if kind == _FLOAT:
                out[name] = value * scale + offset
            elif kind == _BOOL:
                out[name] = bool(value)
            elif kind == _INT:
                out[name] = value
            elif kind == _ALIVE:
                alive = value
        return Decoded(spec.name, out, alive, float(timestamp))


def _raw_limits(signal):
    """Return the raw integer range of a signal: its DBC [minimum, maximum] within its bits."""
    if signal.is_signed:
        lo, hi = -(1 << (signal.length - 1)), (1 << (signal.length - 1)) - 1
    else:
        lo, hi = 0, (1 << signal.length) - 1
    scale, offset = signal.scale, signal.offset
    if signal.minimum is not None or signal.maximum is not None:
        ends = []
        for value in (signal.minimum, signal.maximum):
            ends.append(None if value is None else (value - offset) / scale)
        if scale < 0:
            ends.reverse()
        if ends[0] is not None:
            lo = max(lo, math.ceil(ends[0] - 1e-6))
        if ends[1] is not None:
            hi = min(hi, math.floor(ends[1] + 1e-6))
    return lo, hi


def _field(name, signal):
    if signal.is_float:
        raise ProtocolError(f'signal {signal.name!r}: floating-point signals are not supported')
    raw_min, raw_max = _raw_limits(signal)
    integral = signal.scale == 1 and signal.offset == 0
    kind = 'bool' if integral and signal.length == 1 else 'int' if integral else 'float'
    to_phys = signal.conversion.raw_to_scaled
    return _Field(name, signal.name, kind, raw_min, raw_max, signal.scale, signal.offset,
                  to_phys(raw_min, False), to_phys(raw_max, False), signal.length)


class Protocol:
    """
    Encode and decode the frames of one DBC under logical names.

    :param dbc_path: DBC file; None for ``config/clutch_actuator.dbc``
    :param mapping: logical name -> {'message', 'signals', 'alive_counter',
        'checksum'} as :data:`DEFAULT_MAPPING` (the default); a subset is fine
    :param fast: encode and decode through each message's :class:`FrameCodec`
        where its layout allows (False: through cantools for every frame, the
        reference the fast path is tested against); same bytes, values and errors
    :raises ProtocolError: the file does not load strictly, or the mapping names a
        message or signal the DBC lacks, or a checksum signal is not one whole byte
    """

    def __init__(self, dbc_path=None, mapping=None, fast=True):
        path = Path(dbc_path) if dbc_path is not None else default_dbc_path()
        try:
            self.database = cantools.database.load_file(str(path), strict=True)
        except (OSError, cantools.database.Error) as err:
            detail = str(err).splitlines()[0] if str(err) else type(err).__name__
            raise ProtocolError(f'cannot load DBC {path}: {detail}') from err
        self.path = path
        self.fast = bool(fast)
        mapping = DEFAULT_MAPPING if mapping is None else mapping
        if not isinstance(mapping, dict) or not mapping:
            raise ProtocolError(f'CAN mapping: expected a non-empty mapping, got {mapping!r}')
        self._specs = {}
        self._by_id = {}
        for name, entry in mapping.items():
            spec = self._compile(name, entry)
            if spec.frame_id in self._by_id:
                raise ProtocolError(f'CAN mapping {name!r}: message {spec.message.name!r} is '
                                    f'already mapped as {self._by_id[spec.frame_id].name!r}')
            self._specs[name] = spec
            self._by_id[spec.frame_id] = spec

    def _compile(self, name, entry):
        where = f'CAN mapping {name!r}'
        if not isinstance(entry, dict) or 'message' not in entry:
            raise ProtocolError(f'{where}: expected a mapping with "message", got {entry!r}')
        unknown = set(entry) - {'message', 'signals', 'alive_counter', 'checksum'}
        if unknown:
            raise ProtocolError(f'{where}: unknown keys {sorted(unknown)}')
        try:
            message = self.database.get_message_by_name(entry['message'])
        except KeyError:
            raise ProtocolError(f'{where}: no message {entry["message"]!r} in {self.path}') \
                from None
        if message.is_extended_frame:
            raise ProtocolError(f'{where}: message {message.name!r} has an extended id')
        signals = {s.name: s for s in message.signals}

        def signal(role, signal_name):
            if signal_name not in signals:
                raise ProtocolError(f'{where}: {role} {signal_name!r} is not a signal of '
                                    f'{message.name!r} (signals: {", ".join(signals)})')
            return signals[signal_name]

        fields = tuple(_field(field, signal(f'field {field!r}', sig))
                       for field, sig in dict(entry.get('signals') or {}).items())
        alive = None
        if entry.get('alive_counter'):
            alive = _field('alive_counter', signal('alive_counter', entry['alive_counter']))
            if alive.kind == 'float' or alive.raw_min != 0 or alive.raw_max != 2 ** alive.bits - 1:
                raise ProtocolError(f'{where}: alive counter {alive.signal!r} must be unsigned, '
                                    'scale 1, offset 0, over its full width')
        check = None
        check_byte = None
        if entry.get('checksum'):
            sig = signal('checksum', entry['checksum'])
            check = _field('checksum', sig)
            msb_start = 7 if sig.byte_order == 'big_endian' else 0
            if sig.length != 8 or sig.start % 8 != msb_start or check.kind != 'int':
                raise ProtocolError(f'{where}: checksum {sig.name!r} must be one whole byte')
            check_byte = sig.start // 8
        raw_fields = tuple(_field(s.name, s) for s in message.signals)
        spec = _Spec(name, message, message.frame_id, message.length, fields, alive, check,
                     check_byte, raw_fields)
        if self.fast:
            spec = replace(spec, codec=FrameCodec.build(spec))
        return spec

    def fast_path(self, name):
        """
        Tell whether a logical message is encoded and decoded by its :class:`FrameCodec`.

        :param name: logical message name
        """
        return self._spec(name).codec is not None

    # ---- description -------------------------------------------------------

    @property
    def names(self):
        """Return the logical message names, in mapping order."""
        return tuple(self._specs)

    def _spec(self, name):
        try:
            return self._specs[name]
        except KeyError:
            raise ProtocolError(f'no CAN message {name!r} in the mapping '
                                f'(known: {", ".join(self._specs)})') from None

    def _field_of(self, name, field):
        for item in self._spec(name).fields:
            if item.name == field:
                return item
        raise ProtocolError(f'CAN message {name!r} has no field {field!r}')

    def frame_bits(self, name):
        """
        Return (nominal, worst-case) bits one frame of a logical message takes on the bus.

        A classic CAN data frame (ISO 11898-1) of n data bytes with an 11-bit id is
        47 + 8 n bits with the 3-bit intermission, a 29-bit id 20 more; bit stuffing adds
        at most one bit per four of the 34 + 8 n (54 + 8 n) bits from the start of frame
        to the CRC: 111 and 135 bits for 8 bytes.

        :param name: logical message name
        """
        spec = self._spec(name)
        n = spec.length
        head = 20 if spec.message.is_extended_frame else 0
        nominal = 47 + head + 8 * n
        return nominal, nominal + (34 + head + 8 * n - 1) // 4

    def bus_load(self, names, bitrate, period):
        """
        Return (nominal, worst-case) share of the bus the frames ``names`` take every ``period``.

        :param names: logical message names, each sent once per period
        :param bitrate: bus bit rate [bit/s]
        :param period: [s]
        """
        bits = [self.frame_bits(n) for n in names if self.has(n)]
        capacity = float(bitrate) * float(period)
        return sum(b[0] for b in bits) / capacity, sum(b[1] for b in bits) / capacity

    def has(self, name):
        """
        Tell whether a logical message is in the mapping.

        :param name: logical message name
        """
        return name in self._specs

    def frame_id(self, name):
        """
        Return the arbitration id of a logical message.

        :param name: logical message name
        """
        return self._spec(name).frame_id

    def name_of(self, frame_id):
        """
        Return the logical name of an arbitration id, or None.

        :param frame_id: arbitration id
        """
        spec = self._by_id.get(frame_id)
        return spec.name if spec is not None else None

    def message_name(self, name):
        """
        Return the DBC message name of a logical message.

        :param name: logical message name
        """
        return self._spec(name).message.name

    def fields(self, name):
        """
        Return the field names of a logical message.

        :param name: logical message name
        """
        return tuple(f.name for f in self._spec(name).fields)

    def limits(self, name, field):
        """
        Return the physical (minimum, maximum) of a field, from the DBC.

        :param name: logical message name
        :param field: field name
        """
        item = self._field_of(name, field)
        return item.minimum, item.maximum

    def resolution(self, name, field):
        """
        Return the physical value of one raw step of a field (the DBC factor).

        :param name: logical message name
        :param field: field name
        """
        return abs(self._field_of(name, field).scale)

    def bits(self, name, field):
        """
        Return how many bits wide a field's signal is (e.g. the encoder counter's).

        :param name: logical message name
        :param field: field name
        """
        return self._field_of(name, field).bits

    def clamp(self, name, field, value):
        """
        Return a value limited to a field's DBC range (NaN gives the value nearest 0).

        :param name: logical message name
        :param field: field name
        :param value: physical value
        """
        lo, hi = self.limits(name, field)
        value = float(value)
        if math.isnan(value):
            value = 0.0
        return min(max(value, lo), hi)

    def cycle_time(self, name):
        """
        Return the DBC's cycle time of a message (GenMsgCycleTime) in seconds, or None.

        :param name: logical message name
        """
        ms = self._spec(name).message.cycle_time
        return ms / 1000.0 if ms else None

    def alive_modulo(self, name):
        """
        Return the alive counter's modulus (16 for 4 bits), or None without a counter.

        :param name: logical message name
        """
        alive = self._spec(name).alive
        return 1 << alive.bits if alive is not None else None

    # ---- encoding ------------------------------------------------------------

    def encode(self, name, values, alive=0):
        """
        Return the payload of a logical message, with alive counter and checksum.

        :param name: logical message name
        :param values: field -> physical value; every field of the message
        :param alive: alive counter value (taken modulo its range); ignored without one
        :raises ProtocolError: a missing, unknown, non-finite or out-of-range value
        """
        spec = self._spec(name)
        if spec.codec is not None:
            data = spec.codec.encode(values, alive)
            if data is not None:
                return data
        missing = [f.name for f in spec.fields if f.name not in values]
        unknown = set(values) - {f.name for f in spec.fields}
        if missing or unknown:
            raise ProtocolError(f'CAN message {name!r}: missing fields {missing}, '
                                f'unknown fields {sorted(unknown)}')
        signals = {}
        for item in spec.fields:
            value = values[item.name]
            try:
                value = float(value)
            except (TypeError, ValueError):
                raise ProtocolError(f'CAN message {name!r}: {item.name} = {value!r} is not a '
                                    'number') from None
            if not math.isfinite(value):
                raise ProtocolError(f'CAN message {name!r}: {item.name} = {value!r} is not finite')
            signals[item.signal] = value if item.kind == 'float' else int(round(value))
        if spec.alive is not None:
            signals[spec.alive.signal] = int(alive) % (1 << spec.alive.bits)
        if spec.checksum is not None:
            signals[spec.checksum.signal] = 0
        for item in spec.raw_fields:
            if item.signal not in signals:  # a signal the mapping leaves out: its minimum
                signals[item.signal] = item.minimum if item.raw_min > 0 or item.raw_max < 0 \
                    else 0
        try:
            data = bytearray(spec.message.encode(signals, scaling=True, strict=True))
        except cantools.database.EncodeError as err:
            raise ProtocolError(f'CAN message {name!r}: {err}') from None
        if spec.checksum_byte is not None:
            data[spec.checksum_byte] = checksum(spec.frame_id, data, spec.checksum_byte)
        return bytes(data)

    def make_message(self, name, values, alive=0, timestamp=0.0):
        """
        Return a python-can message (standard id) carrying a logical message.

        The payload is kept as immutable ``bytes`` (``Message`` would hold a
        bytearray copy): python-can's virtual bus deep-copies a sent message for
        each receiver, and a bytearray goes through ``copy``'s generic reduce
        path, half the cost of a send. Each receiver still gets a bytearray
        (``Message`` converts it); bytes read, index and compare as the bytearray.

        :param name: logical message name
        :param values: field -> physical value
        :param alive: alive counter value
        :param timestamp: message timestamp [s]
        """
        spec = self._specs.get(name)
        data = spec.codec.encode(values, alive) if spec is not None and spec.codec else None
        if data is None:
            data = self.encode(name, values, alive)     # cantools, or its error
        msg = can.Message(arbitration_id=self._spec(name).frame_id, is_extended_id=False,
                          dlc=len(data), timestamp=timestamp)
        msg.data = data
        return msg

    # ---- decoding ------------------------------------------------------------

    def decode(self, msg, expect=None):
        """
        Return a received python-can message as :class:`Decoded`.

        The checks, in order: error frame, remote frame, known standard id (and
        ``expect``'s id if given), DLC and data length, checksum, decoding, raw
        range of every signal. No alive-counter check (that needs state: see
        :class:`Receiver`).

        :param msg: ``can.Message``
        :param expect: logical name the frame must have, or None for any mapped one
        :raises FrameError: the first check that fails, as its reason
        """
        if msg.is_error_frame:
            raise FrameError('error_frame', f'error frame id 0x{msg.arbitration_id:X}')
        if msg.is_remote_frame:
            raise FrameError('remote_frame', f'id 0x{msg.arbitration_id:X}')
        spec = None if msg.is_extended_id else self._by_id.get(msg.arbitration_id)
        if spec is None or (expect is not None and spec.name != expect):
            kind = 'extended ' if msg.is_extended_id else ''
            raise FrameError('unknown_id', f'{kind}id 0x{msg.arbitration_id:X}')
        data = bytes(msg.data)
        if msg.dlc != spec.length or len(data) != spec.length:
            raise FrameError('dlc', f'{spec.name}: dlc {msg.dlc}, {len(data)} data bytes, '
                             f'expected {spec.length}')
        if spec.codec is not None:
            return spec.codec.decode(spec, data, msg.timestamp)
        if spec.checksum_byte is not None:
            expected = checksum(spec.frame_id, data, spec.checksum_byte)
            if data[spec.checksum_byte] != expected:
                raise FrameError('checksum', f'{spec.name}: 0x{data[spec.checksum_byte]:02X}, '
                                 f'expected 0x{expected:02X}')
        try:
            raw = spec.message.decode(data, decode_choices=False, scaling=False)
        except (cantools.database.DecodeError, ValueError, KeyError) as err:
            raise FrameError('decode', f'{spec.name}: {err}') from None
        for item in spec.raw_fields:
            value = raw.get(item.signal)
            if value is None or not item.raw_min <= value <= item.raw_max:
                raise FrameError('range', f'{spec.name}.{item.signal}: raw {value}, expected '
                                 f'{item.raw_min} to {item.raw_max}')
        values = {}
        for item in spec.fields:
            value = raw[item.signal]
            if item.kind == 'bool':
                values[item.name] = bool(value)
            elif item.kind == 'int':
                values[item.name] = int(value)
            else:
                values[item.name] = value * item.scale + item.offset
        alive = int(raw[spec.alive.signal]) if spec.alive is not None else None
        return Decoded(spec.name, values, alive, float(msg.timestamp))


class Sender:
    """
    Build the frames of one logical message with an incrementing alive counter.

    :param protocol: :class:`Protocol`
    :param name: logical message name
    :param start: first alive counter value
    """

    def __init__(self, protocol, name, start=0):
        self.protocol = protocol
        self.name = name
        self.frame_id = protocol.frame_id(name)
        self._modulo = protocol.alive_modulo(name) or 1
        self.alive = int(start) % self._modulo
        self.sent = 0

    def message(self, values, timestamp=0.0):
        """
        Return the next ``can.Message`` and advance the alive counter.

        The counter advances only when encoding succeeds.

        :param values: field -> physical value
        :param timestamp: message timestamp [s]
        :raises ProtocolError: a value cannot be encoded
        """
        msg = self.protocol.make_message(self.name, values, self.alive, timestamp)
        self.alive = (self.alive + 1) % self._modulo
        self.sent += 1
        return msg


class Receiver:
    """
    Validate the frames of one logical message and count what is dropped.

    Attributes: ``accepted`` (frames accepted), ``drops`` (``Counter`` reason ->
    frames), ``lost`` (frames a jump of the alive counter skipped), ``last``
    (the last :class:`Decoded` or None), ``last_error`` (the last
    :class:`FrameError` or None).

    :param protocol: :class:`Protocol`
    :param name: logical message name
    """

    def __init__(self, protocol, name):
        self.protocol = protocol
        self.name = name
        self.frame_id = protocol.frame_id(name)
        self._modulo = protocol.alive_modulo(name)
        self.accepted = 0
        self.drops = Counter()
        self.lost = 0
        self.last = None
        self.last_error = None
        self._last_alive = None

    def check(self, msg):
        """
        Return the decoded frame; raise :class:`FrameError` if it is invalid or repeated.

        Updates the alive-counter state but not the counts.

        :param msg: ``can.Message``
        """
        decoded = self.protocol.decode(msg, expect=self.name)
        if self._modulo is not None and self._last_alive is not None:
            if decoded.alive == self._last_alive:
                raise FrameError('repeated', f'{self.name}: alive counter {decoded.alive} again')
            self.lost += (decoded.alive - self._last_alive) % self._modulo - 1
        self._last_alive = decoded.alive
        return decoded

    def accept(self, msg):
        """
        Return the decoded frame, or None (counted in ``drops``) if it is invalid.

        Never raises for a bad frame.

        :param msg: ``can.Message``
        """
        try:
            decoded = self.check(msg)
        except FrameError as err:
            self.drops[err.reason] += 1
            self.last_error = err
            return None
        self.accepted += 1
        self.last = decoded
        return decoded

    def reset(self):
        """Forget the last alive counter (after a timeout or on reconfiguration)."""
        self._last_alive = None

    @property
    def dropped(self):
        """Return the number of frames dropped for any reason."""
        return sum(self.drops.values())


class Inbox:
    """
    Route received frames to one :class:`Receiver` per logical message.

    Frames no receiver owns (error frames, remote frames, unknown ids) are
    counted in ``drops`` here; the receivers count their own.

    :param protocol: :class:`Protocol`
    :param names: logical names to receive; None for every mapped message
    """

    def __init__(self, protocol, names=None):
        self.protocol = protocol
        names = protocol.names if names is None else tuple(names)
        self.receivers = {name: Receiver(protocol, name) for name in names}
        self._by_id = {r.frame_id: r for r in self.receivers.values()}
        self.drops = Counter()
        self.last_error = None

    def accept(self, msg):
        """
        Return the decoded frame, or None (counted) if it is invalid or not received here.

        Never raises for a bad frame.

        :param msg: ``can.Message``
        """
        receiver = None
        if not (msg.is_error_frame or msg.is_remote_frame or msg.is_extended_id):
            receiver = self._by_id.get(msg.arbitration_id)
        if receiver is not None:
            return receiver.accept(msg)
        if msg.is_error_frame:
            err = FrameError('error_frame', f'error frame id 0x{msg.arbitration_id:X}')
        elif msg.is_remote_frame:
            err = FrameError('remote_frame', f'id 0x{msg.arbitration_id:X}')
        else:
            kind = 'extended ' if msg.is_extended_id else ''
            err = FrameError('unknown_id', f'{kind}id 0x{msg.arbitration_id:X}')
        self.drops[err.reason] += 1
        self.last_error = err
        return None

    def total_drops(self):
        """Return a ``Counter`` of drops per reason over the inbox and all receivers."""
        total = Counter(self.drops)
        for receiver in self.receivers.values():
            total.update(receiver.drops)
        return total


class EncoderTracker:
    """
    Unwrap a wrapping raw encoder counter into a continuous count and angle.

    The first reading is taken as a two's-complement value (a raw count just
    below the wrap is a small negative count); each later reading adds the
    shortest signed step from the previous one, so it is right as long as the
    counter moves less than half its range between two readings.

    :param bits: width of the raw counter (the DBC signal's, e.g.
        ``protocol.bits('encoder', 'count')``)
    :param counts_per_rad: encoder resolution [count/rad] (145 for the Hall encoder)
    """

    def __init__(self, bits=32, counts_per_rad=145.0):
        if not 2 <= int(bits) <= 64:
            raise ProtocolError(f'encoder counter width {bits!r}: expected 2 to 64 bits')
        if not (math.isfinite(counts_per_rad) and counts_per_rad > 0):
            raise ProtocolError(f'encoder resolution {counts_per_rad!r}: expected > 0 count/rad')
        self.bits = int(bits)
        self.counts_per_rad = float(counts_per_rad)
        self._modulo = 1 << self.bits
        self._half = self._modulo >> 1
        self._last = None
        self.count = 0
        self.wraps = 0

    def update(self, raw):
        """
        Return the continuous count after one raw reading.

        :param raw: raw counter value, 0 to 2**bits - 1 (taken modulo its range)
        """
        raw = int(raw) % self._modulo
        if self._last is None:
            self.count = raw - self._modulo if raw >= self._half else raw
        else:
            step = (raw - self._last + self._half) % self._modulo - self._half
            if (self._last + step) % self._modulo != self._last + step:
                self.wraps += 1
            self.count += step
        self._last = raw
        return self.count

    @property
    def angle(self):
        """Return the continuous angle [rad]."""
        return self.count / self.counts_per_rad

    @property
    def started(self):
        """Return True once a reading has been taken."""
        return self._last is not None

    def reset(self):
        """Forget the readings: the next one starts the count afresh."""
        self._last = None
        self.count = 0
        self.wraps = 0
