# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The ``engage`` tool against a fake supervisor: the topic path.

``engage`` runs as a subprocess (``python -m clutch_actuator.tools.engage``,
same ROS domain) while the test spins the fake supervisor in its own context.
Each test uses a namespace of its own, so no status latched by an earlier
test's supervisor (TRANSIENT_LOCAL) is ever seen. The fake speaks the topics
only, so its launches go with ``--topic``; the Engage action's path, against
the real supervisor, is test_engage_processes.py.
"""

import itertools
import math
import os
from pathlib import Path
import subprocess
import sys
import time

from clutch_actuator.nodes.common import COMMAND_QOS, STATUS_QOS
from clutch_actuator.tools import engage
from clutch_actuator_interfaces.msg import EngagementCommand, EngagementStatus
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor

ROOT = Path(__file__).resolve().parent.parent
pytestmark = pytest.mark.ros
_NAMESPACES = itertools.count()

MAX_TORQUE = 200.0
FAULT_TORQUE = 199.0  # the fake accepts this launch, then faults


class FakeSupervisor:
    """Answer engagement commands the way the supervisor's protocol says, a tick at a time."""

    def __init__(self, context, namespace, ticks_to_engage=3):
        self.node = rclpy.create_node('fake_supervisor', namespace=namespace, context=context)
        self.publisher = self.node.create_publisher(EngagementStatus, 'engagement_status',
                                                    STATUS_QOS)
        self.node.create_subscription(EngagementCommand, 'engagement_command',
                                      self.on_command, COMMAND_QOS)
        self.node.create_timer(0.02, self.tick)
        self.status = EngagementStatus(state=EngagementStatus.DISENGAGED,
                                       state_name='DISENGAGED', command_count=7)
        self.ticks_to_engage = ticks_to_engage
        self.plan = []
        self.commands = []
        self.publish()

    def publish(self):
        self.status.header.stamp = self.node.get_clock().now().to_msg()
        self.publisher.publish(self.status)

    def set_state(self, state, detail=''):
        self.status.state = state
        self.status.state_name = engage.STATE_NAMES[state]
        self.status.detail = detail

    def on_command(self, msg):
        self.commands.append(msg)
        self.status.command_count += 1
        self.status.command_accepted = True
        if msg.command == EngagementCommand.LAUNCH:
            if msg.target_torque > MAX_TORQUE:
                self.status.command_accepted = False
                self.status.detail = (f'target torque {msg.target_torque:g} N*m above the '
                                      f'{MAX_TORQUE:g} N*m limit')
            else:
                self.set_state(EngagementStatus.APPROACH, 'moving to the kiss point')
                last = (EngagementStatus.FAULT if msg.target_torque == FAULT_TORQUE
                        else EngagementStatus.ENGAGED)
                self.plan = ([EngagementStatus.SLIPPING] * self.ticks_to_engage + [last])
        elif msg.command == EngagementCommand.DISENGAGE:
            self.set_state(EngagementStatus.RELEASING)
            self.plan = [EngagementStatus.DISENGAGED]
        elif msg.command == EngagementCommand.HOLD:
            self.set_state(EngagementStatus.HOLDING)
        else:
            self.set_state(EngagementStatus.DISENGAGED, 'fault cleared')
        self.publish()

    def tick(self):
        if not self.plan:
            return
        state = self.plan.pop(0)
        if state == EngagementStatus.FAULT:
            self.set_state(state, 'position error above the limit')
            self.status.fault_code = 12
        else:
            self.set_state(state)
        if state == EngagementStatus.ENGAGED:
            self.status.slip_speed, self.status.clutch_torque_estimate = 0.0, 80.2
            self.status.kiss_point_detected, self.status.kiss_point_position = True, -0.012
        self.publish()


def run_engage(args, context=None, supervisor=None, timeout=20.0):
    """Run engage as a subprocess, spinning ``supervisor`` meanwhile; return the result."""
    proc = subprocess.Popen([sys.executable, '-m', 'clutch_actuator.tools.engage', *args],
                            cwd=ROOT, env=dict(os.environ), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    executor = None
    try:
        if supervisor is not None:
            executor = SingleThreadedExecutor(context=context)
            executor.add_node(supervisor.node)
        deadline = time.monotonic() + timeout
        while proc.poll() is None and time.monotonic() < deadline:
            if executor is not None:
                executor.spin_once(timeout_sec=0.01)
            else:
                time.sleep(0.01)
        out, err = proc.communicate(timeout=max(0.1, deadline - time.monotonic()))
        return proc.returncode, out, err
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
        if executor is not None:
            executor.shutdown()


@pytest.fixture
def namespace():
    return f'/engage_test_{os.getpid()}_{next(_NAMESPACES)}'


@pytest.fixture
def supervisor(ros_context, namespace):
    fake = FakeSupervisor(ros_context, namespace)
    try:
        yield fake
    finally:
        fake.node.destroy_node()


def test_accepted_launch_reaches_engaged(ros_context, supervisor, namespace):
    code, out, err = run_engage(['--torque', '80', '--time', '1.5', '--topic', '--namespace',
                                 namespace, '--timeout', '15'], ros_context, supervisor)
    assert code == 0, (out, err)
    lines = out.splitlines()
    assert lines[0] == 'supervisor: DISENGAGED'
    assert 'LAUNCH accepted' in lines and 'SLIPPING' in lines
    assert lines[-1] == ('ENGAGED: slip 0.000 rad/s, torque estimate 80.2 N*m, '
                         'kiss point -0.012 rad')
    (command,) = supervisor.commands
    assert command.command == EngagementCommand.LAUNCH
    assert (command.target_torque, command.engage_time) == (80.0, 1.5)
    assert command.header.stamp.sec > 0


def test_rejected_launch_exits_1_with_the_detail(ros_context, supervisor, namespace):
    code, out, err = run_engage(['--torque', '250', '--topic', '--namespace', namespace,
                                 '--timeout', '15'], ros_context, supervisor)
    assert code == 1, (out, err)
    assert 'target torque 250 N*m above the 200 N*m limit' in err
    assert supervisor.status.state == EngagementStatus.DISENGAGED


def test_fault_while_waiting_exits_3(ros_context, supervisor, namespace):
    code, out, err = run_engage(['--torque', str(FAULT_TORQUE), '--topic', '--namespace',
                                 namespace, '--timeout', '15'], ros_context, supervisor)
    assert code == 3, (out, err)
    assert 'fault 12: position error above the limit' in err


def test_no_wait_returns_once_accepted(ros_context, supervisor, namespace):
    supervisor.ticks_to_engage = 10 ** 6  # never engages
    code, out, err = run_engage(['--launch', '--no-wait', '--topic', '--namespace', namespace,
                                 '--timeout', '15'], ros_context, supervisor)
    assert code == 0, (out, err)
    assert 'LAUNCH accepted' in out
    assert out.splitlines()[-1].startswith(('APPROACH: ', 'SLIPPING: '))
    assert supervisor.commands[0].target_torque == 0.0


def test_release_reaches_disengaged(ros_context, supervisor, namespace):
    supervisor.set_state(EngagementStatus.ENGAGED)
    supervisor.publish()
    code, out, err = run_engage(['--release', '--namespace', namespace,
                                 '--timeout', '15'], ros_context, supervisor)
    assert code == 0, (out, err)
    assert out.splitlines()[0] == 'supervisor: ENGAGED'
    assert out.splitlines()[-1].startswith('DISENGAGED: ')
    assert supervisor.commands[0].command == EngagementCommand.DISENGAGE


def test_no_action_server_times_out_with_exit_4_naming_the_action(namespace):
    code, out, err = run_engage(['--launch', '--namespace', namespace, '--timeout', '1'])
    assert code == 4, (out, err)
    assert f'no supervisor serves the action {namespace}/engage' in err


def test_a_supervisor_without_the_action_is_named_with_the_topic_hint(
        ros_context, supervisor, namespace):
    code, out, err = run_engage(['--launch', '--namespace', namespace, '--timeout', '3'],
                                ros_context, supervisor)
    assert code == 4, (out, err)
    assert f'no supervisor serves the action {namespace}/engage (a supervisor subscribes ' \
        f'to {namespace}/engagement_command: --topic launches there)' in err
    assert supervisor.commands == []


def test_no_supervisor_times_out_with_exit_4(namespace):
    start = time.monotonic()
    code, out, err = run_engage(['--hold', '--namespace', namespace,
                                 '--timeout', '1'])
    assert code == 4, (out, err)
    assert 'timed out after 1 s' in err and f'{namespace}/engagement_command' in err
    assert time.monotonic() - start < 10.0


@pytest.mark.parametrize('args,words', [
    (['--torque', '80', '--release'], 'not allowed with'),
    ([], 'one of the arguments'),
    (['--release', '--time', '1'], '--time applies to a launch'),
    (['--torque', 'nan'], 'expected a finite torque'),
    (['--torque', '-5'], 'expected a finite torque'),
    (['--release', '--topic'], '--topic applies to a launch'),
])
def test_argument_errors_exit_2(capsys, args, words):
    with pytest.raises(SystemExit) as exit_info:
        engage.main(['engage', *args])
    assert exit_info.value.code == 2
    assert words in capsys.readouterr().err


def test_tracker_reset_tolerates_the_fault_it_answers():
    tracker = engage.CommandTracker(EngagementCommand.RESET, baseline=4)
    old = EngagementStatus(state=EngagementStatus.FAULT, command_count=4)
    answer = EngagementStatus(state=EngagementStatus.FAULT, command_count=5,
                              command_accepted=True)
    done = EngagementStatus(state=EngagementStatus.DISENGAGED, command_count=5,
                            command_accepted=True)
    assert tracker.update(old) == [] and tracker.outcome is None
    assert tracker.update(answer) == ['RESET accepted', 'FAULT'] and tracker.outcome is None
    assert tracker.update(done) == ['DISENGAGED'] and tracker.outcome[0] == engage.EXIT_OK


@pytest.mark.parametrize('state', [EngagementStatus.ENGAGED, EngagementStatus.DISENGAGED,
                                   EngagementStatus.RELEASING])
def test_tracker_reset_without_a_fault_is_done_at_once(state):
    # Found by hand: `engage --reset` while ENGAGED waited 30 s for DISENGAGED, exit 4.
    tracker = engage.CommandTracker(EngagementCommand.RESET, baseline=2)
    answer = EngagementStatus(state=state, command_count=3, command_accepted=True,
                              detail='reset: no fault latched')
    tracker.update(answer)
    assert tracker.outcome is not None and tracker.outcome[0] == engage.EXIT_OK


def test_tracker_prefill_waits_for_filled_and_forget_is_done_once_accepted():
    tracker = engage.CommandTracker(EngagementCommand.PREFILL, baseline=2)
    answer = EngagementStatus(state=EngagementStatus.FILLED, command_count=3,
                              command_accepted=True, state_name='FILLED',
                              detail='filled at -1.000 rad')
    assert tracker.update(answer) == ['PREFILL accepted', 'FILLED: filled at -1.000 rad']
    assert tracker.outcome[0] == engage.EXIT_OK
    tracker = engage.CommandTracker(EngagementCommand.FORGET, baseline=2)
    answer = EngagementStatus(state=EngagementStatus.ENGAGED, command_count=3,
                              command_accepted=True, detail='learnt state cleared')
    assert tracker.update(answer) == ['FORGET accepted', 'ENGAGED: learnt state cleared']
    assert tracker.outcome[0] == engage.EXIT_OK
    tracker = engage.CommandTracker(EngagementCommand.FORGET, baseline=2)
    refused = EngagementStatus(state=EngagementStatus.SLIPPING, command_count=3,
                               command_accepted=False, detail='rejected: FORGET clears ...')
    tracker.update(refused)
    assert tracker.outcome == (engage.EXIT_REJECTED, 'rejected: FORGET clears ...')


@pytest.mark.parametrize('flag,command', [('--prefill', EngagementCommand.PREFILL),
                                          ('--forget', EngagementCommand.FORGET)])
def test_prefill_and_forget_options_send_their_commands(flag, command):
    assert engage.parse_args([flag]).command == command


def test_a_supervisor_that_disappears_exits_5_within_seconds(ros_context, namespace):
    fake = FakeSupervisor(ros_context, namespace)
    fake.ticks_to_engage = 10 ** 6
    proc = subprocess.Popen([sys.executable, '-m', 'clutch_actuator.tools.engage', '--launch',
                             '--topic', '--namespace', namespace, '--timeout', '30'], cwd=ROOT,
                            env=dict(os.environ), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(fake.node)
    try:
        deadline = time.monotonic() + 20.0
        while not fake.commands and time.monotonic() < deadline and proc.poll() is None:
            executor.spin_once(timeout_sec=0.01)
        assert fake.commands, 'the command never arrived'
        end = time.monotonic() + 0.3            # a few SLIPPING ticks, then it dies
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)
        executor.remove_node(fake.node)
        fake.node.destroy_node()
        gone = time.monotonic()
        out, err = proc.communicate(timeout=15)
        waited = time.monotonic() - gone
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
        executor.shutdown()
    assert proc.returncode == engage.EXIT_LOST, (out, err)
    assert 'the supervisor is gone' in err or 'no status on' in err
    assert waited < 5.0                         # not the 30 s timeout


def test_a_rejection_is_printed_with_one_prefix():
    tracker = engage.CommandTracker(EngagementCommand.HOLD, baseline=3)
    status = EngagementStatus(state=EngagementStatus.DISENGAGED, command_count=4,
                              command_accepted=False,
                              detail='rejected: nothing to hold in DISENGAGED')
    tracker.update(status)
    assert tracker.outcome == (engage.EXIT_REJECTED, 'rejected: nothing to hold in DISENGAGED')


def _response(status, **fields):
    from clutch_actuator_interfaces.action import Engage
    return Engage.Impl.GetResultService.Response(status=status, result=Engage.Result(**fields))


def test_result_lines_say_how_the_goal_ended():
    from action_msgs.msg import GoalStatus
    code, lines = engage.result_lines(_response(
        GoalStatus.STATUS_SUCCEEDED, final_state=EngagementStatus.ENGAGED,
        final_state_name='ENGAGED', kiss_point_detected=True, kiss_point_position=-0.012,
        kiss_time=1.5, sync_time=2.25, slip_speed=0.01, clutch_torque_estimate=80.2))
    assert code == engage.EXIT_OK
    assert lines == ['kiss point after 1.500 s, lock-up after 2.250 s (from the acceptance)',
                     'ENGAGED: slip 0.010 rad/s, torque estimate 80.2 N*m, kiss point -0.012 rad']
    code, lines = engage.result_lines(_response(
        GoalStatus.STATUS_ABORTED, final_state=EngagementStatus.FAULT, final_state_name='FAULT',
        fault_code=4, reason='FAULT TRACKING: position error', kiss_time=math.nan,
        sync_time=math.nan))
    assert (code, lines) == (engage.EXIT_FAULT, ['fault 4: FAULT TRACKING: position error'])
    code, lines = engage.result_lines(_response(
        GoalStatus.STATUS_ABORTED, final_state=EngagementStatus.RELEASING,
        final_state_name='RELEASING', reason='replaced by a DISENGAGE on engagement_command'))
    assert (code, lines) == (engage.EXIT_ENDED, [
        'aborted in RELEASING: replaced by a DISENGAGE on engagement_command'])
    code, lines = engage.result_lines(_response(
        GoalStatus.STATUS_CANCELED, final_state=EngagementStatus.DISENGAGED,
        final_state_name='DISENGAGED', reason='canceled: the clutch is released (DISENGAGED)'))
    assert code == engage.EXIT_ENDED and lines[-1].startswith('canceled in DISENGAGED: ')


@pytest.mark.parametrize('argv, message', [
    (['--torqe', '80'], 'unrecognized arguments: --torqe 80'),
    (['--torque', '80', '--tim', '1'], 'unrecognized arguments: --tim 1'),
    ([], 'one of the arguments --torque --launch --release --hold --reset --prefill '
     '--forget is required'),
    (['--time', '1'], 'one of the arguments --torque --launch --release --hold --reset '
     '--prefill --forget is required'),
])
def test_a_typo_is_named_before_a_missing_command(argv, message, capsys):
    """A mistyped option is reported as such, not as a missing command; exit 2."""
    with pytest.raises(SystemExit) as exc:
        engage.parse_args(argv)
    assert exc.value.code == 2
    assert f'engage: error: {message}' in capsys.readouterr().err
