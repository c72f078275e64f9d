# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""Tests of the CAN protocol core: the DBC, encoding, checksums, counters, validation."""

import math
import os
import random

import can
import cantools
from clutch_actuator.can.protocol import (checksum, COMMAND, default_dbc_path, DEFAULT_MAPPING,
                                          DEVICE_FRAMES, EncoderTracker, FrameError, Inbox,
                                          Protocol,
                                          ProtocolError, REASONS, Receiver, Sender,
                                          wrap_count)
import pytest

DBC = default_dbc_path()

STATUS = {'current': 1.5, 'supply_voltage': 12.0, 'over_current': False,
          'under_voltage': False, 'over_temperature': False, 'command_timeout': False,
          'internal_fault': False, 'enabled': True}


@pytest.fixture(scope='module')
def protocol():
    return Protocol(DBC)


def command(voltage=1.0, enable=True):
    return {'voltage': voltage, 'enable': enable}


def corrupt(msg, index=0, mask=0x01):
    data = bytearray(msg.data)
    data[index] ^= mask
    return can.Message(arbitration_id=msg.arbitration_id, data=bytes(data),
                       is_extended_id=False, dlc=msg.dlc)


def test_dbc_loads_strictly_and_is_documented():
    db = cantools.database.load_file(str(DBC), strict=True)
    names = {m.name: m for m in db.messages}
    assert {'AmplifierCommand', 'AmplifierStatus', 'Encoder', 'InputShaft', 'OutputShaft',
            'InertiaDisk'} <= set(names)
    assert names['AmplifierCommand'].frame_id == 0x200
    assert names['AmplifierStatus'].frame_id == 0x201
    assert names['Encoder'].frame_id == 0x202
    assert [names[n].frame_id for n in ('InputShaft', 'OutputShaft', 'InertiaDisk')] == \
        [0x210, 0x211, 0x212]
    for message in db.messages:
        assert not message.is_extended_frame and message.frame_id < 0x800
        assert message.length == 8
        assert message.comment, message.name
        assert message.cycle_time == 1, message.name
        for signal in message.signals:
            assert signal.comment, f'{message.name}.{signal.name}'
            assert signal.byte_order == 'little_endian'
            assert signal.minimum is not None and signal.maximum is not None
            if signal.scale != 1:
                assert signal.unit, f'{message.name}.{signal.name}'
            if signal.name == 'Checksum':
                assert 'CRC-8 SAE J1850' in signal.comment
            if signal.name == 'AliveCounter':
                assert 'modulo 16' in signal.comment
    assert [node.name for node in db.nodes] == ['TCU', 'Amplifier', 'Encoder', 'Rig']


def test_default_mapping_matches_the_dbc(protocol):
    assert protocol.names == tuple(DEFAULT_MAPPING)
    assert protocol.frame_id('amplifier_command') == 0x200
    assert protocol.name_of(0x202) == 'encoder'
    assert protocol.name_of(0x7FF) is None
    assert protocol.limits('amplifier_command', 'voltage') == (-60.0, 60.0)
    assert protocol.resolution('amplifier_command', 'voltage') == 0.025
    assert protocol.bits('encoder', 'count') == 32
    assert protocol.alive_modulo('encoder') == 16
    assert protocol.cycle_time('amplifier_command') == 0.001


def test_52_8_volt_rounds_to_nearest_raw_step(protocol):
    db = protocol.database
    # 52.8 / 0.025 is 2111.9999999999995 in floating point: truncation would give 2111.
    assert int(52.8 / 0.025) == 2111
    for volts, raw in ((52.8, 2112), (-52.8, -2112), (0.0124, 0), (0.0126, 1),
                       (-0.0126, -1), (60.0, 2400), (-60.0, -2400), (11.999, 480)):
        data = protocol.encode('amplifier_command', command(volts), alive=0)
        assert int.from_bytes(data[0:2], 'little', signed=True) == raw, volts
        decoded = db.decode_message(0x200, data, scaling=False)
        assert decoded['VoltageCommand'] == raw
        assert protocol.decode(can.Message(arbitration_id=0x200, data=data,
                                           is_extended_id=False))['voltage'] == \
            pytest.approx(raw * 0.025)


def _mid(lo, hi):
    return (lo + hi) / 2


@pytest.mark.parametrize('name', list(DEFAULT_MAPPING))
def test_every_field_round_trips_at_minimum_mid_and_maximum(protocol, name):
    fields = protocol.fields(name)
    base = {f: protocol.limits(name, f)[0] for f in fields}
    for field in fields:
        lo, hi = protocol.limits(name, field)
        step = protocol.resolution(name, field)
        for value in (lo, _mid(lo, hi), hi):
            values = dict(base, **{field: value})
            for alive in (0, 7, 15):
                msg = protocol.make_message(name, values, alive=alive)
                decoded = protocol.decode(msg)
                assert decoded.name == name and decoded.alive == alive
                for key, expected in values.items():
                    assert decoded[key] == pytest.approx(expected, abs=step / 2 + 1e-9), \
                        (name, key, value)


def test_every_dbc_signal_round_trips_raw_through_cantools(protocol):
    db = protocol.database
    for message in db.messages:
        for signal in message.signals:
            for value in (signal.minimum, signal.maximum):
                values = {s.name: s.minimum for s in message.signals}
                values[signal.name] = value
                data = message.encode(values, scaling=True, strict=True)
                decoded = message.decode(data, decode_choices=False)
                assert decoded[signal.name] == pytest.approx(value, abs=signal.scale / 2), \
                    (message.name, signal.name, value)


def test_checksum_is_crc8_sae_j1850_over_id_and_payload(protocol):
    # The standard check value: CRC-8/SAE-J1850 of b'123456789' is 0x4B. The id's low and
    # high bytes come first, then the payload without its checksum byte.
    assert checksum(0x3231, b'3456789\x00', checksum_byte=7) == 0x4B
    msg = protocol.make_message('amplifier_command', command(3.0), alive=5)
    assert msg.data[7] == checksum(0x200, msg.data)
    # The same payload under another id does not check.
    moved = can.Message(arbitration_id=0x201, data=msg.data, is_extended_id=False)
    assert checksum(0x201, moved.data) != moved.data[7]


def test_alive_counter_is_sent_modulo_16_and_checked(protocol):
    sender = Sender(protocol, 'amplifier_command', start=14)
    receiver = Receiver(protocol, 'amplifier_command')
    alives = []
    for _ in range(20):
        msg = sender.message(command(2.0))
        alives.append(msg.data[6] & 0x0F)
        assert receiver.accept(msg) is not None
    assert alives == [(14 + k) % 16 for k in range(20)]
    assert receiver.accepted == 20 and receiver.dropped == 0 and receiver.lost == 0
    # The same frame again is dropped as repeated; the next one is accepted.
    assert receiver.accept(msg) is None
    assert receiver.drops['repeated'] == 1
    assert isinstance(receiver.last_error, FrameError)
    assert receiver.accept(sender.message(command(2.0))) is not None
    # A jump of the counter counts the skipped frames but accepts the frame.
    sender.message(command(2.0))
    sender.message(command(2.0))
    assert receiver.accept(sender.message(command(2.0))) is not None
    assert receiver.lost == 2
    # After reset the first frame is accepted whatever its counter.
    again = protocol.make_message('amplifier_command', command(2.0), alive=receiver.last.alive)
    receiver.reset()
    assert receiver.accept(again) is not None


def test_corrupt_byte_is_dropped_as_checksum(protocol):
    receiver = Receiver(protocol, 'amplifier_status')
    msg = protocol.make_message('amplifier_status', STATUS, alive=1)
    for index in range(8):
        for mask in (0x01, 0x80, 0xFF):
            assert receiver.accept(corrupt(msg, index, mask)) is None
    assert receiver.drops == {'checksum': 24}
    assert receiver.accept(msg) is not None


def _frame(arbitration_id, data, **kwargs):
    return can.Message(arbitration_id=arbitration_id, data=data, **kwargs)


def test_reasons_for_malformed_frames(protocol):
    good = protocol.make_message('encoder', {'count': 123456}, alive=2)
    cases = [
        ('error_frame', _frame(0x200, b'', is_error_frame=True, is_extended_id=False)),
        ('remote_frame', _frame(0x202, b'', is_remote_frame=True, is_extended_id=False, dlc=8)),
        ('unknown_id', _frame(0x123, good.data, is_extended_id=False)),
        ('unknown_id', _frame(0x202, good.data, is_extended_id=True)),
        ('unknown_id', _frame(0x200, protocol.encode('amplifier_command', command()),
                              is_extended_id=False)),  # another message's id
        ('dlc', _frame(0x202, good.data[:7], is_extended_id=False)),
        ('dlc', _frame(0x202, good.data, is_extended_id=False, dlc=6, check=False)),
        ('dlc', _frame(0x202, b'', is_extended_id=False)),
        ('checksum', corrupt(good, 3)),
    ]
    for reason, msg in cases:
        assert reason in REASONS
        with pytest.raises(FrameError) as info:
            Receiver(protocol, 'encoder').check(msg)
        assert info.value.reason == reason, (reason, msg)
        receiver = Receiver(protocol, 'encoder')
        assert receiver.accept(msg) is None
        assert receiver.drops == {reason: 1}
    assert Receiver(protocol, 'encoder').accept(good)['count'] == 123456


def test_out_of_range_raw_value_is_dropped_as_range(protocol):
    # 3000 * 0.025 V = 75 V: representable in 16 bits, outside the DBC's [-60, 60] V.
    data = bytearray(8)
    data[0:2] = (3000).to_bytes(2, 'little', signed=True)
    data[6] = 4
    data[7] = checksum(0x200, data)
    msg = _frame(0x200, bytes(data), is_extended_id=False)
    with pytest.raises(FrameError) as info:
        protocol.decode(msg)
    assert info.value.reason == 'range' and 'VoltageCommand' in str(info.value)


def test_inbox_routes_and_counts(protocol):
    inbox = Inbox(protocol)
    status = protocol.make_message('amplifier_status', STATUS, alive=1)
    assert inbox.accept(status)['enabled'] is True
    assert inbox.accept(status) is None
    assert inbox.accept(_frame(0x7FF, bytes(8), is_extended_id=False)) is None
    assert inbox.accept(_frame(0x0, b'', is_error_frame=True)) is None
    assert inbox.receivers['amplifier_status'].drops == {'repeated': 1}
    assert inbox.drops == {'unknown_id': 1, 'error_frame': 1}
    assert inbox.total_drops() == {'unknown_id': 1, 'error_frame': 1, 'repeated': 1}
    only = Inbox(protocol, ['encoder'])
    assert only.accept(status) is None and only.drops == {'unknown_id': 1}


@pytest.mark.parametrize('values, match', [
    ({'voltage': math.nan, 'enable': True}, 'not finite'),
    ({'voltage': math.inf, 'enable': True}, 'not finite'),
    ({'voltage': 60.5, 'enable': True}, 'VoltageCommand'),
    ({'voltage': -61.0, 'enable': True}, 'VoltageCommand'),
    ({'voltage': 'x', 'enable': True}, 'not a number'),
    ({'voltage': 1.0}, 'missing'),
    ({'voltage': 1.0, 'enable': True, 'duty': 0.5}, 'unknown'),
])
def test_encode_refuses_bad_values(protocol, values, match):
    with pytest.raises(ProtocolError, match=match):
        protocol.encode('amplifier_command', values)


def test_clamp_limits_to_the_dbc_range(protocol):
    assert protocol.clamp('amplifier_command', 'voltage', 75.0) == 60.0
    assert protocol.clamp('amplifier_command', 'voltage', -1e9) == -60.0
    assert protocol.clamp('amplifier_command', 'voltage', math.nan) == 0.0
    assert protocol.clamp('amplifier_command', 'voltage', 3.5) == 3.5


def test_encoder_tracker_unwraps_across_the_counter_limit():
    tracker = EncoderTracker(bits=32, counts_per_rad=145.0)
    start = 2 ** 32 - 500
    counts = list(range(-1000, 1001, 37)) + list(range(1000, -3001, -53))
    for count in counts:
        assert tracker.update(wrap_count(start + count)) == start - 2 ** 32 + count
    # The first reading is taken as two's complement: 2**32 - 500 is -500.
    assert tracker.angle == pytest.approx((counts[-1] - 500) / 145.0)
    assert tracker.wraps > 0
    # A small counter wraps often; steps below half its range are followed.
    small = EncoderTracker(bits=8, counts_per_rad=145.0)
    position = 0
    small.update(0)
    rng = random.Random(3)
    for _ in range(2000):
        position += rng.randint(-120, 120)
        assert small.update(wrap_count(position, 8)) == position
    small.reset()
    assert not small.started and small.update(5) == 5


def test_encoder_frames_across_the_wrap_give_a_continuous_angle(protocol):
    sender = Sender(protocol, 'encoder')
    receiver = Receiver(protocol, 'encoder')
    tracker = EncoderTracker(protocol.bits('encoder', 'count'), 145.0)
    base = 2 ** 32 - 290  # two radians before the wrap
    angles = []
    for count in range(0, 580, 5):
        decoded = receiver.accept(sender.message({'count': wrap_count(base + count)}))
        tracker.update(decoded['count'])
        angles.append(tracker.angle)
    assert angles[0] == pytest.approx(-2.0)
    assert angles[-1] == pytest.approx((575 - 290) / 145.0)
    assert all(b - a == pytest.approx(5 / 145.0) for a, b in zip(angles, angles[1:]))


@pytest.mark.parametrize('bits, resolution', [(1, 145.0), (32, 0.0), (32, math.nan)])
def test_encoder_tracker_refuses_bad_settings(bits, resolution):
    with pytest.raises(ProtocolError):
        EncoderTracker(bits, resolution)


def test_ten_thousand_random_and_malformed_frames(protocol):
    rng = random.Random(20260601)
    inbox = Inbox(protocol)
    known = [protocol.frame_id(n) for n in protocol.names]
    limits = {n: {f: protocol.limits(n, f) for f in protocol.fields(n)} for n in protocol.names}
    previous = None
    accepted = 0
    for k in range(10000):
        choice = rng.random()
        if choice < 0.05:
            msg = _frame(rng.choice(known), b'', is_error_frame=True)
        elif choice < 0.08 and previous is not None:
            msg = previous  # replayed frame: repeated counter
        else:
            arbitration_id = rng.choice(known) if rng.random() < 0.7 else rng.randrange(0x800)
            dlc = rng.randint(0, 8) if rng.random() < 0.3 else 8
            data = bytearray(rng.getrandbits(8) for _ in range(dlc))
            if dlc == 8 and rng.random() < 0.6:  # a valid checksum: reaches decode and range
                data[7] = checksum(arbitration_id, data)
            msg = _frame(arbitration_id, bytes(data), is_extended_id=rng.random() < 0.03,
                         is_remote_frame=rng.random() < 0.02, dlc=dlc if rng.random() < 0.9
                         else rng.randint(0, 15), check=False)
        previous = msg
        decoded = inbox.accept(msg)
        if decoded is None:
            continue
        accepted += 1
        for field, value in decoded.values.items():
            lo, hi = limits[decoded.name][field]
            assert math.isfinite(value) and lo <= value <= hi, (k, decoded)
        assert 0 <= decoded.alive < 16
    drops = inbox.total_drops()
    assert accepted > 100
    assert {'error_frame', 'unknown_id', 'dlc', 'checksum', 'range', 'repeated'} <= set(drops)
    assert accepted + sum(drops.values()) == 10000


def test_round_trip_over_the_virtual_bus(protocol):
    channel = f'test_{os.getpid()}'
    tx = rx = None
    try:
        tx = can.Bus(interface='virtual', channel=channel)
        rx = can.Bus(interface='virtual', channel=channel)
        sender = Sender(protocol, 'amplifier_command', start=9)
        tx.send(sender.message(command(52.8)))
        received = rx.recv(timeout=10.0)
        assert received is not None
        decoded = Receiver(protocol, 'amplifier_command').accept(received)
        assert decoded is not None
        assert decoded['voltage'] == pytest.approx(52.8)
        assert decoded['enable'] is True and decoded.alive == 9
    finally:
        for bus in (tx, rx):
            if bus is not None:
                bus.shutdown()


def _dbc_text():
    return DBC.read_text()


def test_another_dbc_and_mapping_need_no_code(tmp_path):
    # Another amplifier: other id, other names, the voltage in big-endian byte order.
    text = _dbc_text().replace('BO_ 512 AmplifierCommand: 8 TCU',
                               'BO_ 768 DriveCmd: 8 TCU')
    text = text.replace(' SG_ VoltageCommand : 0|16@1- ', ' SG_ UArm : 7|16@0- ')
    text = text.replace('CM_ SG_ 512 VoltageCommand', 'CM_ SG_ 768 UArm')
    text = text.replace(' 512 ', ' 768 ')
    path = tmp_path / 'other.dbc'
    path.write_text(text)
    mapping = {'amplifier_command': {'message': 'DriveCmd',
                                     'signals': {'voltage': 'UArm', 'enable': 'Enable'},
                                     'alive_counter': 'AliveCounter', 'checksum': 'Checksum'}}
    other = Protocol(path, mapping)
    msg = other.make_message('amplifier_command', command(52.8), alive=1)
    assert msg.arbitration_id == 0x300
    assert int.from_bytes(msg.data[0:2], 'big', signed=True) == 2112
    assert other.decode(msg)['voltage'] == pytest.approx(52.8)
    assert other.names == ('amplifier_command',)


@pytest.mark.parametrize('mapping, match', [
    ({'amplifier_command': {'message': 'NoSuchMessage'}}, 'NoSuchMessage'),
    ({'amplifier_command': {'message': 'AmplifierCommand', 'signals': {'voltage': 'Volts'}}},
     'Volts'),
    ({'amplifier_command': {'message': 'AmplifierCommand', 'checksum': 'VoltageCommand'}},
     'one whole byte'),
    ({'amplifier_command': {'message': 'AmplifierCommand', 'alive_counter': 'VoltageCommand'}},
     'alive counter'),
    ({'amplifier_command': {'message': 'AmplifierCommand', 'rate': 1}}, 'unknown keys'),
    ({'a': {'message': 'Encoder'}, 'b': {'message': 'Encoder'}}, 'already mapped'),
    ({}, 'non-empty'),
])
def test_bad_mapping_is_refused_with_a_clear_message(mapping, match):
    with pytest.raises(ProtocolError, match=match) as info:
        Protocol(DBC, mapping)
    assert '\n' not in str(info.value)


def test_bad_dbc_is_refused_with_a_clear_message(tmp_path):
    with pytest.raises(ProtocolError, match='cannot load DBC'):
        Protocol(tmp_path / 'missing.dbc')
    broken = tmp_path / 'broken.dbc'
    broken.write_text(_dbc_text().replace('BO_ 514 Encoder: 8 Encoder',
                                          'BO_ 514 Encoder: 2 Encoder'))
    with pytest.raises(ProtocolError, match='cannot load DBC') as info:
        Protocol(broken)
    assert '\n' not in str(info.value)


def test_unknown_names_are_refused(protocol):
    with pytest.raises(ProtocolError, match='no CAN message'):
        protocol.frame_id('motor')
    with pytest.raises(ProtocolError, match='no field'):
        protocol.limits('encoder', 'speed')


def test_frame_bits_follow_iso_11898_for_8_byte_frames(protocol):
    # 11-bit id, 8 data bytes: 47 + 64 = 111 bits with the intermission, 24 stuff bits at most.
    for name in (COMMAND,) + DEVICE_FRAMES:
        assert protocol.frame_bits(name) == (111, 135), name


def test_one_sample_of_the_protocol_overloads_a_500_kbit_bus_and_fits_1_mbit(protocol):
    names = (COMMAND,) + DEVICE_FRAMES
    assert protocol.bus_load(names, 500_000, 1e-3) == pytest.approx((1.332, 1.62))
    nominal, worst = protocol.bus_load(names, 1_000_000, 1e-3)
    assert worst == pytest.approx(0.81) and worst <= 1.0


def _backend(protocol, bitrate, interface):
    """Return a CAN backend with the packaged settings, the protocol loaded, the bus closed."""
    from clutch_actuator.backends.canbus import CanBackend
    from clutch_actuator.core.params import ModelParams
    cfg = {spec['name']: spec['default'] for spec in CanBackend.SPECS}
    backend = CanBackend(ModelParams(), {**cfg, 'can.bitrate': bitrate,
                                         'can.interface': interface})
    backend.protocol = protocol
    return backend


def test_the_bridge_warns_when_the_configured_bitrate_cannot_carry_a_sample(protocol):
    from clutch_actuator.backends.canbus import CanBackend
    assert {s['name']: s['default'] for s in CanBackend.SPECS}['can.bitrate'] == 1_000_000
    warning = _backend(protocol, 500_000, 'socketcan').configure_warning(own_process=False)
    assert warning.startswith('can.bitrate 500000 bit/s: the 6 frames of one 1 ms sample')
    assert 'frames will queue' in warning and 'needs at least 810 kbit/s' in warning
    assert 'socketcand' not in warning
    assert _backend(protocol, 500_000, 'socketcand').configure_warning(False) == warning
    for bitrate, interface in ((1_000_000, 'socketcan'), (500_000, 'replay'),
                               (500_000, 'virtual')):
        assert _backend(protocol, bitrate, interface).configure_warning(False) == '', \
            (bitrate, interface)
