# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The precomputed frame codec against cantools and crccheck, for every message of the DBC.

``Protocol()`` encodes and decodes through :class:`FrameCodec`; ``Protocol(fast=False)``
through cantools for every frame. Both must give the same bytes, the same
values (and their types), the same alive counters and checksums, and the same
errors, for random values in, at and beyond the DBC ranges and for random
payloads.
"""

import math
import random
from types import SimpleNamespace

import can
import cantools
from clutch_actuator.can.emulator import AmplifierEmulator, STATUS
from clutch_actuator.can.protocol import (checksum, default_dbc_path, DEFAULT_MAPPING,
                                          FrameCodec, FrameError, Protocol, ProtocolError)
from crccheck.crc import Crc8SaeJ1850
import pytest

DBC = default_dbc_path()
ROLES = ('AliveCounter', 'Checksum')


def every_message_mapping(dbc=DBC):
    """Map every message of a DBC with every signal, named as in the DBC."""
    db = cantools.database.load_file(str(dbc), strict=True)
    mapping = {}
    for message in db.messages:
        names = [s.name for s in message.signals]
        mapping[message.name] = {
            'message': message.name,
            'signals': {n: n for n in names if n not in ROLES},
            'alive_counter': 'AliveCounter' if 'AliveCounter' in names else None,
            'checksum': 'Checksum' if 'Checksum' in names else None,
        }
    return mapping


# The default mapping, every message with every signal, and subsets that leave
# signals out (sent at their default), have no alive counter / checksum, or list
# the fields in another order than the DBC.
MAPPINGS = {
    'default': DEFAULT_MAPPING,
    'every_message': every_message_mapping(),
    'subsets': {
        'status_current': {'message': 'AmplifierStatus', 'signals': {'i': 'MeasuredCurrent'},
                           'alive_counter': 'AliveCounter', 'checksum': 'Checksum'},
        'shaft_bare': {'message': 'InputShaft', 'signals': {'torque': 'Torque'}},
        'encoder_no_counter': {'message': 'Encoder', 'signals': {'count': 'EncoderCount'},
                               'checksum': 'Checksum'},
    },
    'reordered': {
        'status': {'message': 'AmplifierStatus',
                   'signals': {'on': 'Enabled', 'v': 'SupplyVoltage', 'oc': 'FaultOverCurrent',
                               'i': 'MeasuredCurrent'},
                   'alive_counter': 'AliveCounter', 'checksum': 'Checksum'},
        'shaft': {'message': 'OutputShaft', 'signals': {'torque': 'Torque', 'speed': 'Speed'},
                  'alive_counter': 'AliveCounter', 'checksum': 'Checksum'},
    },
}


def pair(mapping, dbc=DBC):
    """Return (fast, cantools-only) protocols for one mapping."""
    return Protocol(dbc, mapping), Protocol(dbc, mapping, fast=False)


def random_value(rng, lo, hi, step):
    """Return a value for a field: mostly in range, sometimes at, beyond or not a number."""
    choice = rng.random()
    if choice < 0.6:
        return rng.uniform(lo, hi)
    if choice < 0.7:
        return rng.choice((lo, hi, 0.0, lo + step / 2, hi - step / 2, (lo + hi) / 2))
    if choice < 0.8:
        return int(round(rng.uniform(lo, hi)))
    if choice < 0.9:
        return rng.choice((lo - step, hi + step, lo - 1e-9, hi + 1e-9, lo * 1.5 - 1,
                           hi * 1.5 + 1))
    return rng.choice((math.nan, math.inf, -math.inf, True, False, 'x', None, '3'))


def outcome(call):
    """Return a call's result, or ('error', type, message) for a refused value."""
    try:
        return call()
    except (ProtocolError, FrameError, TypeError, ValueError) as err:
        return ('error', type(err).__name__, str(err))


def crccheck_of(frame_id, data, checksum_byte=7):
    """Return the checksum straight from crccheck (no table)."""
    covered = bytes((frame_id & 0xFF, (frame_id >> 8) & 0xFF))
    covered += bytes(data[:checksum_byte]) + bytes(data[checksum_byte + 1:])
    return Crc8SaeJ1850.calc(covered)


def decoded_tuple(decoded):
    """Return everything a Decoded holds, with the value types and the field order."""
    return (decoded.name, list(decoded.values.items()),
            [type(v) for v in decoded.values.values()], type(decoded.alive), decoded.alive,
            decoded.timestamp)


def test_checksum_table_equals_crccheck():
    rng = random.Random(11)
    assert checksum(0x3231, b'3456789\x00', checksum_byte=7) == 0x4B
    for _ in range(5000):
        frame_id = rng.randrange(0x800)
        length = rng.randint(1, 8)
        data = bytes(rng.getrandbits(8) for _ in range(length))
        index = rng.randrange(length)
        assert checksum(frame_id, data, index) == crccheck_of(frame_id, data, index)


def test_every_message_of_the_dbc_has_a_fast_path():
    db = cantools.database.load_file(str(DBC), strict=True)
    fast, slow = pair(MAPPINGS['every_message'])
    assert set(fast.names) == {m.name for m in db.messages}
    assert all(fast.fast_path(n) for n in fast.names)
    assert not any(slow.fast_path(n) for n in slow.names)
    assert all(Protocol().fast_path(n) for n in DEFAULT_MAPPING)


@pytest.mark.parametrize('which', list(MAPPINGS))
def test_encode_gives_cantools_bytes_and_errors(which):
    fast, slow = pair(MAPPINGS[which])
    rng = random.Random(20261220)
    encoded = 0
    for name in fast.names:
        fields = fast.fields(name)
        frame_id = fast.frame_id(name)
        for _ in range(1000):
            values = {f: random_value(rng, *fast.limits(name, f), fast.resolution(name, f))
                      for f in fields}
            if rng.random() < 0.03 and fields:
                values.pop(rng.choice(fields))          # a missing field
            if rng.random() < 0.03:
                values['extra'] = 1.0                   # an unknown field
            alive = rng.choice((0, 15, 16, -1, rng.randrange(-100, 100), 2 ** 40 + 3))
            got = outcome(lambda: fast.encode(name, values, alive))
            assert got == outcome(lambda: slow.encode(name, values, alive)), (name, values)
            if not isinstance(got, bytes):
                continue
            encoded += 1
            message = slow.database.get_message_by_name(fast.message_name(name))
            raw = message.decode(got, decode_choices=False, scaling=False)
            spec = MAPPINGS[which][name]
            if spec.get('checksum'):
                assert got[7] == crccheck_of(frame_id, got)
                assert raw[spec['checksum']] == got[7]
            if spec.get('alive_counter'):
                assert raw[spec['alive_counter']] == alive % fast.alive_modulo(name)
    assert encoded > 500


@pytest.mark.parametrize('which', list(MAPPINGS))
def test_decode_gives_cantools_values_and_reasons(which):
    fast, slow = pair(MAPPINGS[which])
    rng = random.Random(7)
    ids = [fast.frame_id(n) for n in fast.names]
    reasons = set()
    for k in range(4000):
        frame_id = rng.choice(ids)
        data = bytearray(rng.getrandbits(8) for _ in range(8))
        if rng.random() < 0.1:
            data = data[:rng.randint(0, 7)]
        if len(data) == 8 and rng.random() < 0.7:
            data[7] = crccheck_of(frame_id, data)
        msg = can.Message(arbitration_id=frame_id, data=bytes(data), is_extended_id=False,
                          timestamp=k * 1e-3)
        expect = rng.choice([None] + list(fast.names))

        def decode(protocol):
            result = outcome(lambda: protocol.decode(msg, expect=expect))
            return decoded_tuple(result) if not isinstance(result, tuple) else result

        got = decode(fast)
        assert got == decode(slow), (msg, expect)
        if got[0] == 'error':
            reasons.add(got[2].split(':')[0])
    assert {'checksum', 'range', 'dlc', 'unknown_id'} <= reasons


@pytest.mark.parametrize('which', list(MAPPINGS))
def test_round_trip_through_both_paths(which):
    fast, slow = pair(MAPPINGS[which])
    rng = random.Random(3)
    for name in fast.names:
        for alive in range(40):
            values = {f: rng.uniform(*fast.limits(name, f)) for f in fast.fields(name)}
            for encoder in (fast, slow):
                msg = encoder.make_message(name, values, alive=alive, timestamp=alive * 1e-3)
                one, other = fast.decode(msg), slow.decode(msg)
                assert decoded_tuple(one) == decoded_tuple(other)
                assert one.alive == alive % fast.alive_modulo(name) if \
                    fast.alive_modulo(name) else one.alive is None
                for field, value in values.items():
                    assert one[field] == pytest.approx(value,
                                                       abs=fast.resolution(name, field) / 2
                                                       + 1e-9)


def test_big_endian_layout_falls_back_to_cantools(tmp_path):
    # The voltage in big-endian (Motorola) byte order: no fast path for that message.
    text = DBC.read_text().replace(' SG_ VoltageCommand : 0|16@1- ',
                                   ' SG_ VoltageCommand : 7|16@0- ')
    path = tmp_path / 'motorola.dbc'
    path.write_text(text)
    fast, slow = pair(None, path)
    assert not fast.fast_path('amplifier_command')
    assert fast.fast_path('encoder')
    spec = fast._spec('amplifier_command')
    assert FrameCodec.build(spec) is None
    for volts in (52.8, -60.0, 0.0125, 60.0):
        values = {'voltage': volts, 'enable': True}
        data = fast.encode('amplifier_command', values, alive=3)
        assert data == slow.encode('amplifier_command', values, alive=3)
        assert int.from_bytes(data[0:2], 'big', signed=True) == round(volts / 0.025)
        msg = can.Message(arbitration_id=0x200, data=data, is_extended_id=False)
        assert decoded_tuple(fast.decode(msg)) == decoded_tuple(slow.decode(msg))


def test_emulator_frames_are_clamped_as_protocol_clamp_and_counted():
    emu = AmplifierEmulator()
    protocol = emu.protocol
    sensed = SimpleNamespace(motor_current=250.0, encoder_count=-12, input_speed=math.nan,
                             input_torque=-1e6, output_speed=12.5, output_torque=40.0,
                             disk_speed=-2000.0)
    frames = dict(emu._frames(sensed))
    given = {STATUS: {'current': 250.0}, 'input_shaft': {'speed': math.nan, 'torque': -1e6},
             'output_shaft': {'speed': 12.5, 'torque': 40.0}, 'inertia_disk': {'speed': -2000.0}}
    for name, fields in given.items():
        decoded = protocol.decode(frames[name])
        for field, value in fields.items():
            assert decoded[field] == pytest.approx(protocol.clamp(name, field, value),
                                                   abs=protocol.resolution(name, field))
    # current, input speed (NaN), input torque, disk speed: four values clamped.
    assert emu.stats['sensor_saturations'] == 4
