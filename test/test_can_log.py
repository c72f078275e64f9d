# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""Raw CAN logs (LoggingBus) through python-can's tools, and the lockstep replay (ReplayBus)."""

import logging
import os
from pathlib import Path
import re
import signal
import subprocess
import sys
import time
import uuid

import can
from clutch_actuator.can.bus import load_protocol, open_bus, open_configured_bus, virtual_peers
from clutch_actuator.can.canlog import (
    bag_log_path, LoggingBus, replay_of, ReplayBus, unwrap)
from clutch_actuator.can.protocol import COMMAND
from clutch_actuator.core.config import default_config_path, ros_argument_entries
from clutch_actuator.core.errors import ParameterError
from clutch_actuator.nodes.bringup import bag_can_log_overrides
from clutch_actuator.nodes.can_bridge import CanBridgeNode
from clutch_actuator.scenarios import free_motion_target, run_scenario, Scenario
import numpy as np
import pytest
from rclpy.lifecycle import TransitionCallbackReturn
from rclpy.parameter import Parameter
from rosbags.highlevel import AnyReader

ROOT = Path(__file__).resolve().parent.parent
FORMATS = ['.blf', '.asc', '.log', '.trc']     # the formats that keep the direction


def frame(arbitration_id, data, extended=False):
    """Return a data frame."""
    return can.Message(arbitration_id=arbitration_id, data=bytes(data),
                       is_extended_id=extended)


# (sender, frame): the device's frames the bridge receives and the bridge's own,
# standard and extended identifiers, 0 to 8 data bytes.
TRAFFIC = [
    ('device', frame(0x202, [1, 2, 3, 4, 5, 6, 7, 8])),
    ('device', frame(0x201, [0xFF] * 8)),
    ('bridge', frame(0x200, [0x10, 0x20, 0, 0, 0, 0, 0x01, 0x5A])),
    ('device', frame(0x18FEF100, [0xAB, 0xCD], extended=True)),
    ('device', frame(0x210, [])),
    ('bridge', frame(0x1ABCDE, [9, 8, 7], extended=True)),
    ('bridge', frame(0x7FF, [0] * 8)),
    ('device', frame(0x000, [0x42])),
]


def key(msg):
    """Return what a log must keep of a frame: identifier, kind, data, direction."""
    return (msg.arbitration_id, msg.is_extended_id, bytes(msg.data), msg.is_rx)


def expected_keys(traffic=TRAFFIC):
    """Return the keys of ``traffic`` as the bridge's side logs them."""
    return [(m.arbitration_id, m.is_extended_id, bytes(m.data), who == 'device')
            for who, m in traffic]


def record(path, traffic=TRAFFIC, values=None):
    """
    Run ``traffic`` between a device bus and a logging bridge bus; return the bridge's bus.

    :param values: the bridge's ``can.*`` parameters (None: a virtual channel of its own)
    """
    values = values or {'can.interface': 'virtual', 'can.channel': f'canlog-{uuid.uuid4().hex}',
                        'can.bitrate': 500000, 'can.log_file': str(path)}
    channel = values['can.channel']
    bus = open_configured_bus(values)
    device = can.Bus(interface='virtual', channel=channel)
    try:
        for who, msg in traffic:
            if who == 'device':
                device.send(msg)
                got = bus.recv(timeout=1.0)
                assert got is not None and bytes(got.data) == bytes(msg.data)
            else:
                bus.send(msg)
                assert device.recv(timeout=1.0).arbitration_id == msg.arbitration_id
    finally:
        bus.shutdown()
        device.shutdown()
    return bus


def read(path):
    """Return the frames of a log through python-can's reader."""
    with can.LogReader(path) as reader:
        return list(reader)


# --- writing -------------------------------------------------------------------

@pytest.mark.parametrize('suffix', FORMATS)
def test_round_trip_through_python_cans_reader(tmp_path, suffix):
    path = tmp_path / f'run{suffix}'
    bus = record(path)
    frames = read(path)
    assert [key(m) for m in frames] == expected_keys()
    assert bus.frames_logged == len(TRAFFIC) and bus.write_errors == 0
    # Sent frames are stamped on the clock of the received ones: in order with them.
    stamps = [m.timestamp for m in frames]
    assert stamps == sorted(stamps)


def test_logconvert_and_player_read_the_log(tmp_path):
    blf = tmp_path / 'run.blf'
    record(blf)
    for suffix in ('.asc', '.log'):
        out = tmp_path / f'converted{suffix}'
        result = subprocess.run([sys.executable, '-m', 'can.logconvert', str(blf), str(out)],
                                capture_output=True, text=True, timeout=60)
        assert result.returncode == 0, result.stderr
        assert [key(m) for m in read(out)] == expected_keys()
    # candump's text format, as `candump -l` writes it: (stamp) channel id#data R|T.
    lines = (tmp_path / 'converted.log').read_text().splitlines()
    assert all(re.fullmatch(r'\(\d+\.\d{6}\) \S+ [0-9A-F]{3,8}#[0-9A-F]* [RT]', line)
               for line in lines), lines
    result = subprocess.run([sys.executable, '-m', 'can.player', '-i', 'virtual', '-c',
                             f'player-{uuid.uuid4().hex}', '--ignore-timestamps', '-v',
                             str(blf)], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    played = [int(m, 16) for m in re.findall(r'ID:\s+([0-9a-f]+)', result.stdout)]
    assert played == [m.arbitration_id for _, m in TRAFFIC], result.stdout


@pytest.mark.parametrize('name', ['run.foo', 'run', 'run.blf.gz'])
def test_an_extension_python_can_does_not_write_is_refused(tmp_path, name):
    path = tmp_path / name
    channel = f'canlog-{uuid.uuid4().hex}'
    with pytest.raises(ParameterError) as err:
        open_configured_bus({'can.interface': 'virtual', 'can.channel': channel,
                             'can.bitrate': 500000, 'can.log_file': str(path)})
    text = str(err.value)
    assert err.value.name == 'can.log_file'
    assert {'run.foo': '.foo', 'run': 'no extension', 'run.blf.gz': '.blf.gz'}[name] in text
    for accepted in ('.blf', '.asc', '.log', '.trc'):
        assert accepted in text
    assert not path.exists()
    # Refused before the bus opened: nothing is left on the channel.
    probe = can.Bus(interface='virtual', channel=channel)
    try:
        assert virtual_peers(probe) == 0
    finally:
        probe.shutdown()


@pytest.mark.ros
def test_the_bridge_refuses_a_bad_log_file_at_configure(ros_context, tmp_path):
    node = CanBridgeNode(context=ros_context, parameter_overrides=[
        Parameter('autostart', value=False),
        Parameter('can.channel', value=f'canlog-{uuid.uuid4().hex}'),
        Parameter('can.log_file', value=str(tmp_path / 'run.xyz'))])
    try:
        assert node.trigger_configure() == TransitionCallbackReturn.FAILURE
        assert "'can.log_file'" in node.config_error and '.xyz' in node.config_error
        assert node.backend.bus is None and not (tmp_path / 'run.xyz').exists()
    finally:
        node.destroy_node()


def test_a_file_that_cannot_be_created_names_the_parameter(tmp_path):
    (tmp_path / 'plain').write_text('a file, not a folder')
    with pytest.raises(ParameterError) as err:
        open_configured_bus({'can.interface': 'virtual', 'can.channel': 'canlog-x',
                             'can.bitrate': 500000,
                             'can.log_file': str(tmp_path / 'plain' / 'run.blf')})
    assert err.value.name == 'can.log_file' and 'python-can can write' in str(err.value)


def logged_bus_and_device(path):
    """Return a bus logging to ``path`` (``can.log_file``) and a device on its virtual channel."""
    channel = f'canlog-{uuid.uuid4().hex}'
    bus = open_configured_bus({'can.interface': 'virtual', 'can.channel': channel,
                               'can.bitrate': 500000, 'can.log_file': str(path)})
    return bus, can.Bus(interface='virtual', channel=channel)


def test_a_full_disk_does_not_stop_the_bus(tmp_path, caplog):
    if not Path('/dev/full').exists():
        pytest.skip('no /dev/full on this system')
    path = tmp_path / 'full.log'
    path.symlink_to('/dev/full')            # every write: ENOSPC
    bus, device = logged_bus_and_device(path)
    received = sent = 0
    try:
        with caplog.at_level(logging.WARNING, logger='clutch_actuator.can.canlog'):
            for i in range(2000):           # far beyond the text file's buffer
                device.send(frame(0x202, i.to_bytes(4, 'little')))
                received += bus.recv(timeout=1.0) is not None
                bus.send(frame(0x200, i.to_bytes(4, 'little')))
                sent += device.recv(timeout=1.0) is not None
            bus.shutdown()                  # the final flush fails too: counted, not raised
    finally:
        device.shutdown()
    assert received == sent == 2000
    assert bus.write_errors > 1 and 'No space left' in bus.write_error
    warnings = [r for r in caplog.records if r.name == 'clutch_actuator.can.canlog']
    assert len(warnings) == 1, [r.getMessage() for r in warnings]
    assert str(path) in warnings[0].getMessage()


def test_a_closed_file_does_not_stop_the_bus(tmp_path):
    bus, device = logged_bus_and_device(tmp_path / 'x.asc')
    try:
        bus.writer.file.close()
        bus.send(frame(0x200, [1]))
        device.send(frame(0x202, [2]))
        assert device.recv(timeout=1.0).data == bytearray([1])
        assert bus.recv(timeout=1.0).data == bytearray([2])
        assert bus.write_errors == 2 and 'closed file' in bus.write_error
        bus.shutdown()                      # closing a closed log: no error, nothing raised
        assert bus.write_errors == 2 and bus.frames_logged == 0
    finally:
        device.shutdown()


@pytest.mark.parametrize('suffix, continued', [('.log', 'run.log'), ('.blf', 'run.blf'),
                                               ('.asc', 'run.1.asc')])
def test_a_reopened_bus_continues_the_log(tmp_path, suffix, continued):
    path = tmp_path / f'run{suffix}'
    values = {'can.interface': 'virtual', 'can.channel': f'canlog-{uuid.uuid4().hex}',
              'can.bitrate': 500000, 'can.log_file': str(path)}
    record(path, TRAFFIC[:3], values)
    # The same node's parameters again: the bridge reopening its bus after a lost one.
    again = record(path, TRAFFIC[3:], values)
    assert again.path == tmp_path / continued
    if suffix != '.asc':       # appended
        assert [key(m) for m in read(path)] == expected_keys()
    else:       # python-can cannot append to ASC: the next file
        assert [key(m) for m in read(path)] == expected_keys(TRAFFIC[:3])
        assert [key(m) for m in read(again.path)] == expected_keys(TRAFFIC[3:])
    # Another node (a new run) on the same path starts the file anew.
    fresh = record(path, TRAFFIC[:2], dict(values))
    assert fresh.path == path and [key(m) for m in read(path)] == expected_keys(TRAFFIC[:2])


def test_the_wrapper_passes_the_bus_through(tmp_path):
    bus, device = logged_bus_and_device(tmp_path / 'x.blf')
    try:
        assert isinstance(bus, LoggingBus) and unwrap(bus) is bus.wrapped
        assert virtual_peers(bus) == 1
        assert bus.state == unwrap(bus).state
        assert bus.recv(timeout=0.0) is None
    finally:
        bus.shutdown()
        device.shutdown()
    assert unwrap(bus)._is_shutdown and bus.writer.file.closed


def test_bag_log_goes_beside_the_bag_unless_the_params_set_one(tmp_path):
    bag = tmp_path / 'bags' / 'run1'
    assert bag_log_path(bag) == tmp_path / 'bags' / 'run1.blf'
    config = ['--ros-args', '--params-file', str(default_config_path())]
    (param,) = bag_can_log_overrides(bag, ros_argument_entries(config))['can_bridge']
    assert (param.name, param.value) == ('can.log_file', str(tmp_path / 'bags' / 'run1.blf'))
    overlay = tmp_path / 'mine.yaml'
    overlay.write_text('/**/can_bridge:\n  ros__parameters:\n    can:\n'
                       "      log_file: 'mine.asc'\n")
    assert bag_can_log_overrides(
        bag, ros_argument_entries(config + ['--params-file', str(overlay)])) == {}
    assert bag_can_log_overrides(
        bag, ros_argument_entries(config + ['-p', '/clutch/can_bridge:can.log_file:=x.log'])) == {}
    bag.mkdir(parents=True)     # the recorder refuses it: the old run's log stays
    assert bag_can_log_overrides(bag, ros_argument_entries(config)) == {}


# --- replaying ------------------------------------------------------------------

def test_replay_releases_the_answers_to_each_send_and_counts_mismatches(tmp_path):
    path = tmp_path / 'run.log'
    record(path)
    replay = open_bus('replay', str(path), 500000)
    assert isinstance(replay, ReplayBus) and replay_of(replay) is replay

    def drain():
        out = []
        while (msg := replay.recv(timeout=0.0)) is not None:
            out.append(msg)
        return out
    # The device's frames before the bridge's first send, then those after each send.
    assert [m.arbitration_id for m in drain()] == [0x202, 0x201]
    assert not replay.finished
    replay.send(frame(0x200, [0x10, 0x20, 0, 0, 0, 0, 0x01, 0x5A]))        # as recorded
    assert [m.arbitration_id for m in drain()] == [0x18FEF100, 0x210]
    replay.send(frame(0x1ABCDE, [9, 8, 6], extended=True))                 # other data
    assert drain() == []
    assert not replay.finished
    replay.send(frame(0x7FF, [0] * 8))
    assert [m.arbitration_id for m in drain()] == [0x000]
    assert replay.finished and replay.recv(timeout=0.0) is None
    replay.send(frame(0x200, [0]))                                         # beyond the log
    replay.shutdown()
    summary = replay.summary()
    assert (summary['matched'], summary['mismatches'], summary['extra'], summary['missing'],
            summary['unreturned']) == (2, 1, 1, 0, 0)
    assert summary['first_mismatch'] == 'sent frame 2: 001ABCDE#090806, recorded 001ABCDE#090807'
    assert [m.arbitration_id for m in replay.sent] == [0x200, 0x1ABCDE, 0x7FF, 0x200]
    assert replay.received == 5


def test_replay_counts_what_was_never_sent_or_received(tmp_path):
    path = tmp_path / 'run.blf'
    record(path)
    replay = open_bus('replay', str(path), 500000)
    replay.recv(timeout=0.0)
    replay.shutdown()
    assert (replay.missing, replay.unreturned, replay.finished) == (3, 4, False)


@pytest.mark.parametrize('name, words', [('none.blf', 'an existing CAN log'),
                                         ('run.txt', 'python-can reads (not .txt)')])
def test_replay_of_a_missing_or_unreadable_log_names_the_channel(tmp_path, name, words):
    if name.endswith('.txt'):
        (tmp_path / name).write_text('Timestamp: 0.0 ID: 0202\n')
    with pytest.raises(ParameterError) as err:
        open_bus('replay', str(tmp_path / name), 500000)
    assert err.value.name == 'can.channel' and words in str(err.value)


# --- a lockstep run, recorded and replayed through the bridge ------------------

SHORT = Scenario('free_motion', 0.5, target=free_motion_target)
SERIES = ('t', 'position', 'effort', 'input_speed', 'output_speed', 'output_torque', 'voltage')


def with_overrides(scenario, **overrides):
    """Return ``scenario`` with other node overrides."""
    return Scenario(scenario.name, scenario.duration, target=scenario.target,
                    overrides=overrides)


def samples_until(series, end):
    """Return the series' samples up to ``end`` (the driver finishes at the first after it)."""
    keep = series['t'] <= end + 1e-9
    return {k: series[k][keep] for k in SERIES}


@pytest.fixture(scope='module')
def recorded(tmp_path_factory):
    """Record SHORT over CAN with a bag; return (metrics, series, bag, log)."""
    bag = tmp_path_factory.mktemp('canlog') / 'run'
    metrics, series, _ = run_scenario(SHORT, backend='can', bag=bag, wall_timeout=90.0)
    return metrics, series, bag, Path(metrics['can_log'])


@pytest.mark.ros
@pytest.mark.timeout(240)
def test_replaying_a_lockstep_run_gives_the_same_samples_and_frames(recorded, tmp_path):
    metrics, series, bag, log = recorded
    # The log is beside the bag, and the bag is still a rosbag2 folder for its readers.
    assert log == bag_log_path(bag) and log.is_file()
    with AnyReader([bag]) as reader:
        assert reader.message_count > 0
        assert any(c.topic == '/clutch/joint_states' for c in reader.connections)
    frames = read(log)
    sent = [key(m) for m in frames if not m.is_rx]
    assert len(sent) > SHORT.duration / 1e-3 and len(frames) > 5 * len(sent)
    original = samples_until(series, SHORT.duration)
    runs = []
    for n in range(2):
        again = tmp_path / f'replay{n}.log'
        replayed, replay_series, _ = run_scenario(
            with_overrides(SHORT, can_bridge={'can.log_file': str(again)}), backend='can',
            can_replay=log, wall_timeout=90.0)
        summary = replayed['can_replay']
        assert (summary['mismatches'], summary['extra'], summary['missing']) == (0, 0, 0), \
            summary
        assert summary['matched'] == summary['recorded_sent'] == len(sent)
        assert summary['finished'] and summary['unreturned'] == 0
        # What the bridge sent and received in the replay, as its own log has it.
        frames_again = read(again)
        assert [key(m) for m in frames_again if not m.is_rx] == sent
        assert [key(m) for m in frames_again if m.is_rx] == [key(m) for m in frames if m.is_rx]
        runs.append(samples_until(replay_series, SHORT.duration))
    for run in runs:
        assert run['t'].size == original['t'].size > 0.9 * SHORT.duration / 1e-3
        for k in SERIES:
            assert np.array_equal(run[k], original[k]), k


@pytest.mark.ros
@pytest.mark.timeout(240)
def test_a_changed_gain_shows_as_mismatched_frames(recorded):
    metrics, series, _, log = recorded
    changed = with_overrides(SHORT, controller={'controller.k_p': 40.0})
    replayed, replay_series, _ = run_scenario(changed, backend='can', can_replay=log,
                                              wall_timeout=90.0)
    summary = replayed['can_replay']
    assert summary['mismatches'] > 0.5 * summary['recorded_sent'], summary
    assert summary['first_mismatch'].startswith('sent frame ')
    original = samples_until(series, SHORT.duration)
    again = samples_until(replay_series, SHORT.duration)
    # The device is replayed as recorded: the same measurements, other commands.
    assert np.array_equal(again['position'], original['position'])
    assert not np.array_equal(again['voltage'], original['voltage'])


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.timeout(120)
def test_bringup_record_writes_the_can_log_beside_the_bag(tmp_path):
    bag = tmp_path / 'bringup'
    cmd = [str(ROOT / 'scripts' / 'ros2'), 'run', 'clutch_actuator', 'bringup', '--backend',
           'can', '--record', str(bag), '--ros-args', '--params-file',
           str(default_config_path())]
    # The way out is not under test here: a loaded machine may take longer than 3 s.
    env = {**os.environ, 'CLUTCH_ACTUATOR_SHUTDOWN_TIMEOUT': '30'}
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env, start_new_session=True)
    try:
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline and proc.poll() is None and not bag.exists():
            time.sleep(0.1)
        time.sleep(2.0)                     # the graph runs, the recorder records
        assert proc.poll() is None, proc.communicate()
        os.killpg(proc.pid, signal.SIGTERM)
        out, err = proc.communicate(timeout=45)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=5)
    assert proc.returncode == 0, err
    frames = read(bag_log_path(bag))
    sent = [m for m in frames if not m.is_rx]
    received = [m for m in frames if m.is_rx]
    assert {m.arbitration_id for m in sent} == {0x200}
    assert {0x201, 0x202}.issubset({m.arbitration_id for m in received})
    assert len(received) > 100
    protocol = load_protocol('')
    last = protocol.decode(sent[-1], expect=COMMAND)
    assert (last['voltage'], last['enable']) == (0.0, 0)         # the bridge's last word
    with AnyReader([bag]) as reader:
        assert reader.message_count > 0
