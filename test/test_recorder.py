# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The recorder: bags in the rosbag2 format with MCAP storage, read back by two readers.

* A lockstep launch recorded in-process (graph, scenario driver and recorder in
  one executor), read with ``rosbags.highlevel.AnyReader`` and with the
  ``mcap`` reader plus ``mcap_ros2``'s decoder: counts against the sequence
  numbers, the custom messages' fields, metadata, params and git revision.
* Crash safety: ``recorder`` as a process, killed with SIGKILL while it
  records a 1 kHz stream, then ``recorder --recover``.
* Bad input to ``--recover``: exit 2 and one line.
* The ROS-free core on made-up data: truncation at every kind of place,
  loss accounting, errors.
"""

import collections
import os
from pathlib import Path
import shutil
import signal
import subprocess
import time

from clutch_actuator.core.config import default_config_path
from clutch_actuator.core.supervisor import State
from clutch_actuator.nodes.bringup import build_graph
from clutch_actuator.nodes.common import (
    COMMAND_QOS, CONTROL_QOS, make_executor, MONITOR_QOS, spin_until_complete, STATUS_QOS)
from clutch_actuator.nodes.recorder import DEFAULT_TOPICS, params_files_from_args, RecorderNode
from clutch_actuator.recording.bag import (BagWriter, CUSTOM_GIT, CUSTOM_PARAMS, RecordingError,
                                           recover, SequenceTracker)
from clutch_actuator.scenarios import Scenario, ScenarioDriver
from clutch_actuator_interfaces.msg import ControllerState, EngagementCommand, EngagementStatus
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, String
import yaml

ROOT = Path(__file__).resolve().parent.parent
NS = '/clutch'
CS = 'clutch_actuator_interfaces/msg/ControllerState'


def read_any(bag):
    """Return {topic: [(timestamp, message), ...]} through rosbags' AnyReader."""
    out = collections.defaultdict(list)
    with AnyReader([Path(bag)]) as reader:
        for conn, stamp, raw in reader.messages():
            out[conn.topic].append((stamp, reader.deserialize(raw, conn.msgtype)))
    return out


def read_mcap(bag):
    """Return {topic: [decoded message, ...]} through mcap + mcap_ros2 (the summary used)."""
    out = collections.defaultdict(list)
    (path,) = Path(bag).glob('*.mcap')
    with path.open('rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        assert reader.get_summary() is not None, 'closed bag without MCAP summary'
        for _, channel, _, decoded in reader.iter_decoded_messages():
            out[channel.topic].append(decoded)
    return out


def recorder_cmd(*args):
    return [str(ROOT / 'scripts' / 'ros2'), 'run', 'clutch_actuator', 'recorder', *args]


def stop(proc, sig=signal.SIGTERM):
    if proc.poll() is None:
        os.killpg(proc.pid, sig)
    try:
        proc.wait(timeout=15)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=5)


# -- (a) a lockstep launch recorded in-process ------------------------------------

def scenario_commands():
    return ((0.2, EngagementCommand.LAUNCH, 0.0, 0.0),)


@pytest.fixture(scope='module')
def launch_bag(tmp_path_factory):
    """Record 1.5 s of a lockstep LAUNCH; return (bag folder, recorder report)."""
    bag = tmp_path_factory.mktemp('rec') / 'launch'
    params = str(default_config_path())
    scenario = Scenario('recorded_launch', 1.5, commands=scenario_commands())
    context = Context()
    rclpy.init(args=['--ros-args', '--params-file', params], context=context)
    overrides = {n: [Parameter('lockstep', value=True)]
                 for n in ('plant_sim', 'controller', 'supervisor')}
    nodes, executor = [], None
    try:
        # The recorder first, so that its subscriptions exist before the graph publishes.
        recorder = RecorderNode(bag, namespace=NS, params_file=params, context=context,
                                parameter_overrides=[Parameter('use_sim_time', value=True)])
        nodes = [recorder]
        nodes += build_graph(context, namespace=NS, parameter_overrides=overrides)
        driver = ScenarioDriver(scenario, namespace=NS, context=context)
        nodes.append(driver)
        executor = make_executor(context)
        for node in nodes:
            executor.add_node(node)
        assert spin_until_complete(executor, context, driver.matched, timeout_sec=40.0)
        driver.send_commands()
        assert spin_until_complete(executor, context, driver.finished, timeout_sec=40.0), \
            'the lockstep run did not finish'
        report = recorder.close()
    finally:
        if executor is not None:
            executor.shutdown()
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=context)
    return bag, report


@pytest.mark.ros
@pytest.mark.slow
def test_bag_layout_metadata_params_and_revision(launch_bag):
    bag, _ = launch_bag
    names = {p.name for p in bag.iterdir()}
    assert {'metadata.yaml', 'launch.mcap', 'params.yaml', 'run_info.yaml',
            'recording_report.yaml'} <= names
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['storage_identifier'] == 'mcap'
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in info['topics_with_message_count']}
    assert counts[f'{NS}/joint_states'] > 1000 and counts['/clock'] > 1000
    assert info['message_count'] == sum(counts.values())
    assert all(t['topic_metadata']['type_description_hash'].startswith('RIHS01_')
               for t in info['topics_with_message_count'])
    params = default_config_path().read_text()
    assert (bag / 'params.yaml').read_text() == params
    assert info['custom_data'][CUSTOM_PARAMS] == params
    head = subprocess.run(['git', '-C', str(ROOT), 'rev-parse', 'HEAD'], capture_output=True,
                          text=True)
    expected = head.stdout.strip() if head.returncode == 0 else 'unknown'
    assert info['custom_data'][CUSTOM_GIT] == expected
    assert yaml.safe_load((bag / 'run_info.yaml').read_text())['git_revision'] == expected


@pytest.mark.ros
@pytest.mark.slow
def test_anyreader_counts_match_sequences(launch_bag):
    bag, report = launch_bag
    topics = read_any(bag)
    for name in ('joint_states', 'drivetrain_state', 'actuator_state', 'motor_voltage',
                 'position_target', 'controller_state', 'engagement_command',
                 'engagement_status'):
        assert topics[f'{NS}/{name}'], name
    assert topics['/clock']
    # 1 Hz diagnostics and start-up parameter events may not fall inside a short run:
    # they are subscribed (listed in the report), their count may be zero.
    assert '/diagnostics' in report['topics'] and '/parameter_events' in report['topics']
    for name in ('actuator_state', 'position_target', 'controller_state'):
        sequences = [m.sequence for _, m in topics[f'{NS}/{name}']]
        unique = sorted(set(sequences))
        entry = report['topics'][f'{NS}/{name}']
        assert entry['recorded'] == len(sequences)
        assert entry['published'] == unique[-1] - unique[0] + 1
        assert entry['lost'] == entry['published'] - len(unique)
        # No loss in lockstep: every sequence number from the first to the last.
        # (The supervisor numbers a command stamped in the future from the same
        # counter as its targets, so position_target may skip one per command.)
        assert entry['lost'] <= (len(scenario_commands()) if name == 'position_target' else 0)
    # ControllerState in order: each new sequence is the previous one plus 1.
    states = [m for _, m in topics[f'{NS}/controller_state']]
    steps = {b.sequence - a.sequence for a, b in zip(states, states[1:])}
    assert steps <= {0, 1} and 1 in steps
    # Field values survive: one sample per 1 ms stamp (sample 0 may be sent again
    # until everyone listens), and the receive time is that sample's /clock.
    truth = topics[f'{NS}/actuator_state']
    first = truth[0][1].sequence
    assert [t.sequence for _, t in truth] == list(range(first, first + len(truth)))
    stamps = [t.header.stamp.sec * 10 ** 9 + t.header.stamp.nanosec for _, t in truth]
    assert {b - a for a, b in zip(stamps, stamps[1:])} <= {0, 1_000_000}
    assert stamps[-1] == 1_000_000 * (len(set(stamps)) - 1)
    assert sum(received == stamp for (received, _), stamp in zip(truth, stamps)) > \
        0.9 * len(truth)
    commands = [m for _, m in topics[f'{NS}/engagement_command']]
    assert commands[0].command == EngagementCommand.LAUNCH
    assert commands[0].header.stamp.nanosec == 200_000_000
    statuses = [m for _, m in topics[f'{NS}/engagement_status']]
    assert statuses[-1].state_name == 'APPROACH' and statuses[-1].state == 1
    # Receive stamps are simulated time (use_sim_time): within the 1.5 s run.
    received = [s for s, _ in topics[f'{NS}/joint_states']]
    assert 0 <= min(received) and max(received) <= 1.6e9


@pytest.mark.ros
@pytest.mark.slow
def test_mcap_reader_decodes_custom_messages(launch_bag):
    bag, _ = launch_bag
    mcap_topics = read_mcap(bag)
    any_topics = read_any(bag)
    assert {t: len(v) for t, v in mcap_topics.items()} == \
        {t: len(v) for t, v in any_topics.items()}
    truth = mcap_topics[f'{NS}/actuator_state']
    first = truth[0].sequence
    assert [m.sequence for m in truth] == list(range(first, first + len(truth)))
    assert truth[-1].motor_position == any_topics[f'{NS}/actuator_state'][-1][1].motor_position
    states = mcap_topics[f'{NS}/controller_state']
    assert all(isinstance(m.saturated, bool) for m in states)
    unique = sorted({m.sequence for m in states})
    assert unique == list(range(unique[0], unique[0] + len(unique)))
    targets = mcap_topics[f'{NS}/position_target']
    assert targets[-1].position == any_topics[f'{NS}/position_target'][-1][1].position
    status = mcap_topics[f'{NS}/engagement_status'][-1]
    assert status.state_name == 'APPROACH' and status.command_accepted


@pytest.mark.ros
@pytest.mark.slow
def test_report_file_matches_the_report(launch_bag):
    bag, report = launch_bag
    saved = yaml.safe_load((bag / 'recording_report.yaml').read_text())
    assert saved == report
    assert saved['sequenced_kept_percent'] > 99.9
    assert all(saved['topics'][f'{NS}/{name}']['lost'] == 0
               for name in ('actuator_state', 'controller_state'))


# -- (b) crash safety ---------------------------------------------------------------

@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.timeout(90)
def test_killed_recorder_is_recovered(ros_context, tmp_path):
    bag = tmp_path / 'killed'
    ns = '/crash_test'
    proc = subprocess.Popen(recorder_cmd('--out', str(bag), '--namespace', ns, '--ros-args',
                                         '-p', 'max_chunk_duration:=0.5'),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            env=dict(os.environ), start_new_session=True)
    node = rclpy.create_node('crash_publisher', namespace=ns, context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    pub = node.create_publisher(ControllerState, 'controller_state', CONTROL_QOS)
    sent = 0
    try:
        deadline = time.monotonic() + 40.0
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            assert proc.poll() is None, proc.stdout.read().decode(errors='replace')
            executor.spin_once(timeout_sec=0.05)
        assert pub.get_subscription_count() > 0, 'the recorder never subscribed'

        def burst():
            nonlocal sent
            for _ in range(10):     # 10 every 10 ms: 1 kHz
                pub.publish(ControllerState(sequence=sent, voltage=0.001 * sent))
                sent += 1
        node.create_timer(0.01, burst)
        end = time.monotonic() + 3.0
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        stop(proc, signal.SIGKILL)
        executor.shutdown()
        node.destroy_node()
    assert not (bag / 'metadata.yaml').exists()
    result = subprocess.run(recorder_cmd('--recover', str(bag)), capture_output=True,
                            text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    recovered = tmp_path / 'killed_recovered'
    assert 'recovered' in result.stdout and str(recovered) in result.stdout
    topics = read_any(recovered)
    states = [m for _, m in topics[f'{ns}/controller_state']]
    assert len(states) > 0.5 * sent, (len(states), sent, result.stdout)
    sequences = [m.sequence for m in states]
    assert sequences == sorted(sequences) and states[10].voltage == 0.001 * sequences[10]
    assert (recovered / 'run_info.yaml').is_file()
    assert yaml.safe_load((recovered / 'recovery_report.yaml').read_text())['messages'] == \
        sum(len(v) for v in topics.values())


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.timeout(90)
def test_recorder_process_closes_the_bag_on_sigint(ros_context, tmp_path):
    bag = tmp_path / 'stopped'
    ns = '/sigint_test'
    proc = subprocess.Popen(recorder_cmd('--out', str(bag), '--namespace', ns, '--topics',
                                         'controller_state', '/sigint_test_extra'),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ), start_new_session=True)
    node = rclpy.create_node('sigint_publisher', namespace=ns, context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    states = node.create_publisher(ControllerState, 'controller_state', CONTROL_QOS)
    extra = node.create_publisher(String, '/sigint_test_extra', 10)
    try:
        deadline = time.monotonic() + 40.0
        # The extra topic's type comes from the ROS graph once this publisher is seen.
        while (states.get_subscription_count() == 0 or extra.get_subscription_count() == 0) \
                and time.monotonic() < deadline:
            assert proc.poll() is None, proc.communicate()
            executor.spin_once(timeout_sec=0.05)
        assert extra.get_subscription_count() > 0, 'the recorder never subscribed'
        for i in range(200):
            states.publish(ControllerState(sequence=i))
            if i % 40 == 0:
                extra.publish(String(data=f'note {i}'))
            executor.spin_once(timeout_sec=0.001)
        end = time.monotonic() + 0.5
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
        os.killpg(proc.pid, signal.SIGINT)
        out, err = proc.communicate(timeout=30)
    finally:
        stop(proc, signal.SIGKILL)
        executor.shutdown()
        node.destroy_node()
    assert proc.returncode == 0, err
    assert 'Traceback' not in err
    assert f'{ns}/controller_state' in out and 'published' in out
    assert (bag / 'metadata.yaml').is_file() and (bag / 'recording_report.yaml').is_file()
    topics = read_any(bag)
    assert [m.data for _, m in topics['/sigint_test_extra']] == \
        [f'note {i}' for i in range(0, 200, 40)]
    assert len(topics[f'{ns}/controller_state']) > 100
    report = yaml.safe_load((bag / 'recording_report.yaml').read_text())
    assert report['topics']['/sigint_test_extra']['type'] == 'std_msgs/msg/String'


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.timeout(90)
def test_bringup_record_keeps_the_final_zero_volts_on_sigterm(ros_context, tmp_path):
    bag = tmp_path / 'bringup'
    cmd = [str(ROOT / 'scripts' / 'ros2'), 'run', 'clutch_actuator', 'bringup', '--record',
           str(bag), '--ros-args', '--params-file', str(default_config_path())]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ), start_new_session=True)
    node = rclpy.create_node('bringup_watcher', namespace='/clutch', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    statuses = []
    node.create_subscription(EngagementStatus, 'engagement_status', statuses.append,
                             STATUS_QOS)
    try:
        deadline = time.monotonic() + 40.0
        while not statuses and time.monotonic() < deadline:
            assert proc.poll() is None, proc.communicate()
            executor.spin_once(timeout_sec=0.05)
        assert statuses, 'bringup never published engagement_status'
        # LAUNCH: the motor is energized during the approach (at home it is off).
        launch = node.create_publisher(EngagementCommand, 'engagement_command', COMMAND_QOS)
        while launch.get_subscription_count() == 0 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        launch.publish(EngagementCommand(command=EngagementCommand.LAUNCH))
        while statuses[-1].state != State.APPROACH and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        assert statuses[-1].state == State.APPROACH, statuses[-1].detail
        # A second of the approach, and at least 700 energized samples seen here
        # (a loaded machine runs the real-time loop slower than 1 kHz).
        energized = []
        node.create_subscription(Float64, 'motor_voltage',
                                 lambda m: energized.append(abs(m.data) > 0.05), MONITOR_QOS)
        end = time.monotonic() + 1.0
        while (time.monotonic() < end or sum(energized) < 700) and \
                time.monotonic() < deadline + 20.0:
            executor.spin_once(timeout_sec=0.05)
        os.killpg(proc.pid, signal.SIGTERM)
        out, err = proc.communicate(timeout=30)
    finally:
        stop(proc, signal.SIGKILL)
        executor.shutdown()
        node.destroy_node()
    assert proc.returncode == 0, err
    topics = read_any(bag)
    volts = topics['/clutch/motor_voltage']
    states = topics['/clutch/controller_state']
    assert len(volts) > 500 and len(states) > 500
    assert sum(abs(m.data) > 0.05 for _, m in volts[-300:]) > 100, 'motor not energized'
    # The controller's on_shutdown 0 V, and every update after it (the plant still
    # ticks while run_nodes flushes), reached the bag before it was closed.
    assert volts[-1][1].data == 0.0
    assert states[-1][1].voltage == 0.0 and states[-1][1].sequence > 500


# -- (c) bad input ------------------------------------------------------------------

@pytest.mark.ros
@pytest.mark.parametrize('case', ['not_a_bag', 'empty_folder', 'garbage_mcap', 'missing'])
def test_recover_bad_input_exits_2_with_one_line(tmp_path, case):
    folder = tmp_path / case
    if case != 'missing':
        folder.mkdir()
    if case == 'not_a_bag':
        (folder / 'notes.txt').write_text('no bag here\n')
    elif case == 'garbage_mcap':
        (folder / 'garbage.mcap').write_bytes(b'this is not an mcap file\n' * 40)
    result = subprocess.run(recorder_cmd('--recover', str(folder)), capture_output=True,
                            text=True, timeout=60)
    assert result.returncode == 2, (result.stdout, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('recorder: error: '), result.stderr
    assert str(folder) in lines[0] and 'Traceback' not in result.stderr


@pytest.mark.ros
def test_record_into_existing_folder_exits_2(tmp_path):
    result = subprocess.run(recorder_cmd('--out', str(tmp_path)), capture_output=True,
                            text=True, timeout=60)
    assert result.returncode == 2, (result.stdout, result.stderr)
    assert result.stderr.strip().startswith('recorder: error: ')
    assert 'exists already' in result.stderr and 'Traceback' not in result.stderr


# -- the ROS-free core on made-up data -------------------------------------------

def write_bag(path, n=3000, chunk_size=16 * 1024, params_file=None):
    """Write n ControllerStates and n JointStates (1 ms apart) and close; return the writer."""
    with BagWriter(path, [(f'{NS}/controller_state', CS),
                          (f'{NS}/joint_states', 'sensor_msgs/msg/JointState')],
                   params_file=params_file, chunk_size=chunk_size) as bag:
        for i in range(n):
            bag.write(f'{NS}/controller_state', i * 1_000_000,
                      serialize_message(ControllerState(sequence=i, voltage=0.5 * i)))
            bag.write(f'{NS}/joint_states', i * 1_000_000 + 1, serialize_message(
                JointState(name=['motor'], position=[float(i)], velocity=[0.0], effort=[0.0])))
        bag.add_topic(f'{NS}/engagement_status',
                      'clutch_actuator_interfaces/msg/EngagementStatus')
        bag.write(f'{NS}/engagement_status', n * 1_000_000, serialize_message(
            EngagementStatus(state=3, state_name='ENGAGED', detail='made up')))
    return bag


def test_closed_bag_reads_with_both_readers(tmp_path):
    bag = write_bag(tmp_path / 'b', n=500)
    assert bag.chunks_written > 1
    topics = read_any(tmp_path / 'b')
    assert [m.sequence for _, m in topics[f'{NS}/controller_state']] == list(range(500))
    decoded = read_mcap(tmp_path / 'b')
    assert decoded[f'{NS}/engagement_status'][0].detail == 'made up'
    assert decoded[f'{NS}/controller_state'][499].voltage == 249.5


@pytest.mark.parametrize('fraction', [0.3, 0.61, 0.999])
def test_truncated_bag_recovers_the_complete_chunks(tmp_path, fraction):
    write_bag(tmp_path / 'full', params_file=default_config_path())
    broken = tmp_path / 'broken'
    broken.mkdir()
    data = (tmp_path / 'full' / 'full.mcap').read_bytes()
    (broken / 'broken.mcap').write_bytes(data[:int(len(data) * fraction)])
    shutil.copy(tmp_path / 'full' / 'params.yaml', broken / 'params.yaml')
    report = recover(broken)
    out = tmp_path / 'broken_recovered'
    assert report.output == str(out) and 'without its summary' in report.stopped
    topics = read_any(out)
    sequences = [m.sequence for _, m in topics[f'{NS}/controller_state']]
    assert sequences == list(range(len(sequences)))
    # Chunks are 16 KiB of about 2 MB: all but the one cut are back.
    assert len(sequences) >= 3000 * fraction - 200
    assert report.counts[f'{NS}/controller_state'] == len(sequences)
    info = yaml.safe_load((out / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['custom_data'][CUSTOM_PARAMS] == default_config_path().read_text()


def test_recover_in_place_keeps_the_broken_file(tmp_path):
    write_bag(tmp_path / 'full')
    bag = tmp_path / 'run'
    bag.mkdir()
    data = (tmp_path / 'full' / 'full.mcap').read_bytes()
    (bag / 'run.mcap').write_bytes(data[:len(data) // 2])
    report = recover(bag, in_place=True)
    assert report.output == str(bag) and report.total > 0
    assert (bag / 'run.mcap.broken').stat().st_size == len(data) // 2
    assert sum(len(v) for v in read_any(bag).values()) == report.total


def test_recover_errors_name_the_path(tmp_path):
    write_bag(tmp_path / 'full')
    with pytest.raises(RecordingError, match='complete bag'):
        recover(tmp_path / 'full')
    head = tmp_path / 'head'
    head.mkdir()
    (head / 'head.mcap').write_bytes((tmp_path / 'full' / 'full.mcap').read_bytes()[:200])
    with pytest.raises(RecordingError, match=f'{head}: nothing recoverable'):
        recover(head)
    empty = tmp_path / 'empty'
    empty.mkdir()
    (empty / 'empty.mcap').write_bytes(b'')
    with pytest.raises(RecordingError, match=f'{empty}: empty bag'):
        recover(empty)
    with pytest.raises(RecordingError, match='exists already'):
        (tmp_path / 'head_recovered').mkdir()
        recover(head)


def test_writer_errors(tmp_path):
    with pytest.raises(RecordingError, match='exists already'):
        BagWriter(tmp_path)
    with pytest.raises(RecordingError, match='params file .*missing.yaml'):
        BagWriter(tmp_path / 'b', params_file=tmp_path / 'missing.yaml')
    with pytest.raises(RecordingError, match='no_such_pkg/msg/Nothing'):
        BagWriter(tmp_path / 'c', [('/x', 'no_such_pkg/msg/Nothing')])
    with pytest.raises(RecordingError, match='chunk_size'):
        BagWriter(tmp_path / 'd', chunk_size=0)


def test_sequence_tracker_counts_losses_duplicates_and_restarts():
    tracker = SequenceTracker()
    for seq in [5, 6, 6, 8, 9, 12]:
        tracker.add(seq)
    assert (tracker.published, tracker.kept, tracker.lost, tracker.duplicates) == (8, 5, 3, 1)
    for seq in [0, 1, 2]:   # the publisher restarted
        tracker.add(seq)
    assert tracker.restarts == 1 and tracker.published == 11 and tracker.lost == 3
    assert tracker.as_dict()['kept_percent'] == round(100 * 8 / 11, 3)


def test_params_files_from_args_and_default_topics():
    argv = ['recorder', '--out', 'x', '--ros-args', '--params-file', 'a.yaml', '-p', 'q:=1',
            '--params-file', 'b.yaml', '--', '--params-file', 'not_ros.yaml']
    assert params_files_from_args(argv) == ['a.yaml', 'b.yaml']
    assert {'joint_states', 'engagement_status', '/diagnostics', '/clock'} <= set(DEFAULT_TOPICS)
