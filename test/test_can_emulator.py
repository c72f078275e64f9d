# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""The amplifier/encoder emulator: stepped with made-up time, and over python-can's virtual bus."""

import math
import random
import uuid

import can
from clutch_actuator.can.emulator import (
    AmplifierEmulator, COMMAND, EmulatorFaults, ENCODER, STATUS)
from clutch_actuator.can.protocol import FrameError, Sender
from clutch_actuator.core.errors import ParameterError
import pytest

DT = 1e-3
RES = 145.0
BITS = 32


def signed(raw, bits=BITS):
    """Return the two's-complement value of a raw counter."""
    return (raw + (1 << (bits - 1))) % (1 << bits) - (1 << (bits - 1))


class Commander:
    """A test-side TCU: command frames with a running alive counter."""

    def __init__(self, protocol):
        """Hold a sender of amplifier_command."""
        self.sender = Sender(protocol, COMMAND)

    def frame(self, voltage, enable=True):
        """Return one command frame."""
        return self.sender.message({'voltage': voltage, 'enable': int(enable)})


def decoded(emu, frames):
    """Return {name: [values with 'alive', ...]} of checked frames."""
    out = {}
    for f in frames:
        d = emu.protocol.decode(f)
        out.setdefault(d.name, []).append(dict(d.values, alive=d.alive))
    return out


def run(emu, voltage, n, t0=0.0, enable=True, cmd=None):
    """Step ``n`` samples with a fresh command each sample; return the frames of each."""
    cmd = cmd or Commander(emu.protocol)
    return [emu.step(t0 + k * DT, DT, [cmd.frame(voltage, enable)]) for k in range(n)]


def test_home_position_at_zero_volts():
    emu = AmplifierEmulator()
    samples = run(emu, 0.0, 20)
    for frames in samples:
        enc = decoded(emu, frames)[ENCODER][0]
        assert signed(enc['count']) == math.floor(-3.0 * RES) == -435
        assert signed(enc['count']) / RES == pytest.approx(-3.0, abs=1.0 / RES)
    status = decoded(emu, samples[-1])[STATUS][0]
    assert status['supply_voltage'] == pytest.approx(12.0)
    assert status['enabled'] == 1 and status['command_timeout'] == 0


def test_constant_voltage_moves_encoder_and_reports_current():
    emu = AmplifierEmulator()
    cmd = Commander(emu.protocol)
    counts = []
    for k in range(200):
        d = decoded(emu, emu.step(k * DT, DT, [cmd.frame(3.0)]))
        counts.append(signed(d[ENCODER][0]['count']))
        assert d[STATUS][0]['current'] == pytest.approx(
            emu.last_sample.sensed.motor_current, abs=0.006)
        assert counts[-1] == emu.last_sample.sensed.encoder_count
    assert emu.applied_voltage == 3.0
    assert counts[-1] > counts[0] + 10            # positive voltage: towards the kiss point
    neg = AmplifierEmulator()
    last = decoded(neg, run(neg, -3.0, 200)[-1])[ENCODER][0]
    assert signed(last['count']) < -435


def test_alive_counters_increment_and_wrap():
    emu = AmplifierEmulator()
    counters = [decoded(emu, f)[ENCODER][0]['alive'] for f in run(emu, 0.0, 40)]
    assert counters == [k % 16 for k in range(40)]


def test_encoder_count_wraps_at_counter_width():
    emu = AmplifierEmulator()
    emu.set_faults(encoder_offset=(1 << BITS) + 500)
    raw = decoded(emu, run(emu, 0.0, 1)[0])[ENCODER][0]['count']
    assert raw == -435 + 500


def test_command_timeout_applies_zero_volts_and_sets_fault():
    emu = AmplifierEmulator(command_timeout=0.02)
    cmd = Commander(emu.protocol)
    run(emu, 4.0, 10, cmd=cmd)
    assert emu.applied_voltage == 4.0
    t = 10 * DT
    for k in range(19):                     # 20 ms after the last command: still fresh
        emu.step(t + k * DT, DT)
    assert emu.applied_voltage == 4.0
    for k in range(19, 25):
        frames = emu.step(t + k * DT, DT)
    assert emu.applied_voltage == 0.0
    assert emu.last_sample.truth.voltage == 0.0
    status = decoded(emu, frames)[STATUS][0]
    assert status['command_timeout'] == 1 and status['enabled'] == 0
    assert emu.stats['timeouts'] == 1
    frames = emu.step(t + 30 * DT, DT, [cmd.frame(2.0)])     # a valid command clears it
    assert decoded(emu, frames)[STATUS][0]['command_timeout'] == 0
    assert emu.applied_voltage == 2.0


def test_disabled_amplifier_applies_zero_volts():
    emu = AmplifierEmulator()
    run(emu, 5.0, 5, enable=False)
    assert emu.applied_voltage == 0.0
    assert emu.stats['timeouts'] == 0


def test_drop_every_nth_and_seeded_probability():
    emu = AmplifierEmulator(faults={'drop_every': 2, 'frames': (ENCODER,)})
    samples = run(emu, 0.0, 20)
    enc = [s for s in samples if ENCODER in decoded(emu, s)]
    assert len(enc) == 10
    assert all(STATUS in decoded(emu, s) for s in samples)
    counts = []
    for _ in range(2):
        e = AmplifierEmulator(faults=EmulatorFaults(drop_probability=0.3, seed=7))
        counts.append(sum(len(s) for s in run(e, 0.0, 100)))
        assert e.stats['tx_dropped'] == 500 - counts[-1]
    assert counts[0] == counts[1] and 250 < counts[0] < 450


def test_delay_frames_by_n_samples():
    ref, emu = AmplifierEmulator(), AmplifierEmulator(faults={'delay_samples': 3})
    a, b = run(ref, 2.0, 10), run(emu, 2.0, 10)
    assert b[0] == b[1] == b[2] == []
    for k in range(3, 10):
        assert [bytes(m.data) for m in b[k]] == [bytes(m.data) for m in a[k - 3]]


def test_freeze_and_offset_encoder():
    emu = AmplifierEmulator()
    cmd = Commander(emu.protocol)
    run(emu, 3.0, 50, cmd=cmd)
    emu.set_faults(freeze_encoder=True)
    frozen = {decoded(emu, f)[ENCODER][0]['count']
              for f in run(emu, 3.0, 100, t0=0.05, cmd=cmd)}
    assert len(frozen) == 1
    assert emu.last_sample.sensed.encoder_count != signed(frozen.pop())
    emu.set_faults(freeze_encoder=False, encoder_offset=-1000)
    f = run(emu, 3.0, 1, t0=0.15, cmd=cmd)[0]
    assert signed(decoded(emu, f)[ENCODER][0]['count']) == \
        emu.last_sample.sensed.encoder_count - 1000


def test_corrupt_checksums_are_rejected_by_the_decoder():
    emu = AmplifierEmulator(faults={'corrupt_checksum': True, 'frames': [STATUS]})
    frames = run(emu, 0.0, 1)[0]
    by_id = {emu.protocol.name_of(m.arbitration_id): m for m in frames}
    with pytest.raises(FrameError) as err:
        emu.protocol.decode(by_id[STATUS])
    assert err.value.reason == 'checksum'
    emu.protocol.decode(by_id[ENCODER])
    other = AmplifierEmulator()
    other.step(0.0, DT, frames)                 # a receiver counts them, never crashes


def test_silence_and_error_frames():
    emu = AmplifierEmulator(faults={'silent': True})
    assert all(f == [] for f in run(emu, 0.0, 5))
    assert emu.stats['tx_frames'] == 0 and emu.stats['tx_silenced'] == 25
    emu.faults = {'error_frames': 2}
    frames = emu.step(0.01, DT)
    errors = [m for m in frames if m.is_error_frame]
    assert len(errors) == 2 and len(frames) == 7
    emu.faults = None
    assert not any(m.is_error_frame for m in emu.step(0.011, DT))


def test_bad_fault_switches_are_refused():
    emu = AmplifierEmulator()
    for bad in ({'drop_probability': 1.5}, {'delay_samples': -1}, {'bogus': 1},
                {'frames': ['Nope']}, {'drop_probability': float('nan')}):
        with pytest.raises(ParameterError):
            emu.faults = bad
    with pytest.raises(ParameterError):
        emu.set_faults(silence=True)
    with pytest.raises(ParameterError):
        AmplifierEmulator(command_timeout=-1.0)
    assert emu.faults == EmulatorFaults()


def test_bad_incoming_frames_are_counted_never_crash():
    emu = AmplifierEmulator()
    cmd = Commander(emu.protocol)
    good = cmd.frame(2.0)
    emu.step(0.0, DT, [good])
    repeated = can.Message(arbitration_id=good.arbitration_id, is_extended_id=False,
                           data=good.data)
    short = can.Message(arbitration_id=good.arbitration_id, is_extended_id=False,
                        data=good.data[:5])
    bad_crc = bytearray(cmd.frame(9.0).data)
    bad_crc[7] ^= 0x55
    crc = can.Message(arbitration_id=good.arbitration_id, is_extended_id=False, data=bad_crc)
    unknown = can.Message(arbitration_id=0x7FF, is_extended_id=False, data=bytes(8))
    ext = can.Message(arbitration_id=good.arbitration_id, is_extended_id=True, data=good.data)
    err = can.Message(is_error_frame=True, arbitration_id=0x88, data=bytes(8))
    remote = can.Message(arbitration_id=good.arbitration_id, is_extended_id=False,
                         is_remote_frame=True, dlc=8)
    emu.step(DT, DT, [repeated, short, crc, unknown, ext, err, remote, 'not a frame'])
    drops = emu.stats['rx_drops']
    assert dict(drops) == {'repeated': 1, 'dlc': 1, 'checksum': 1, 'error_frame': 1,
                           'unknown_id': 2, 'remote_frame': 1, 'not_a_frame': 1}
    assert emu.command_voltage == 2.0
    rng = random.Random(3)
    ids = [good.arbitration_id, 0x201, 0x202, 0x210, 0x000, 0x7FF]
    for k in range(10000):
        n = rng.choice([0, 1, 3, 7, 8, 8, 8])
        data = bytearray(rng.getrandbits(8) for _ in range(n))
        if n == 8 and rng.random() < 0.5:
            data = bytearray(cmd.frame(rng.uniform(-60, 60), rng.random() < 0.8).data)
            if rng.random() < 0.3:
                data[rng.randrange(7)] ^= 1 << rng.randrange(8)
        frame = can.Message(arbitration_id=rng.choice(ids), is_extended_id=False,
                            data=bytes(data), is_error_frame=rng.random() < 0.05)
        emu.step(2 * DT + k * DT, DT, [frame])
        assert math.isfinite(emu.applied_voltage) and abs(emu.applied_voltage) <= 12.0
        assert math.isfinite(emu.last_sample.sensed.motor_position)
    st = emu.stats
    assert st['rx_frames'] == 1 + 8 + 10000
    assert st['rx_accepted'] + st['rx_dropped'] == st['rx_frames']
    assert st['rx_accepted'] > 100 and st['rx_drops']['checksum'] > 100


def _virtual(channel, **kwargs):
    return can.Bus(interface='virtual', channel=channel, **kwargs)


def test_closed_loop_over_the_virtual_bus_reaches_a_target():
    channel = f'emu-loop-{uuid.uuid4()}'
    device = tcu = None
    try:
        device, tcu = _virtual(channel), _virtual(channel)
        emu = AmplifierEmulator(bus=device)
        cmd = Commander(emu.protocol)
        target, position = -2.0, None
        for k in range(1500):
            voltage = 0.0 if position is None else min(max(40.0 * (target - position), -12), 12)
            tcu.send(cmd.frame(voltage), timeout=0.0)
            emu.run_on_bus(None, k * DT, DT)
            while (msg := tcu.recv(timeout=0.0)) is not None:
                d = emu.protocol.decode(msg)
                if d.name == ENCODER:
                    position = signed(d['count']) / RES
        assert position == pytest.approx(target, abs=0.03)
        assert emu.stats['rx_accepted'] == 1500 and emu.stats['timeouts'] == 0
        assert emu.stats['tx_frames'] == 1500 * 5 and emu.stats['tx_errors'] == 0
    finally:
        for bus in (device, tcu):
            if bus is not None:
                bus.shutdown()


def test_run_on_bus_never_blocks_on_a_full_receiver():
    channel = f'emu-full-{uuid.uuid4()}'
    device = slow = None
    try:
        device, slow = _virtual(channel), _virtual(channel, rx_queue_size=3)
        emu = AmplifierEmulator()
        sent = emu.run_on_bus(device, 0.0, DT)
        assert len(sent) == 3 and emu.stats['tx_errors'] == 2
        emu.run_on_bus(device, DT, DT)
        assert emu.stats['tx_errors'] == 7
    finally:
        for bus in (device, slow):
            if bus is not None:
                bus.shutdown()
