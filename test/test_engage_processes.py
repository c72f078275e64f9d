# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
``engage`` through the Engage action against ``bringup`` in another process.

``bringup`` runs the graph in lockstep (``ros2 run``, the packaged params and an
overlay with a 1.5 s approach); each ``engage`` is a process of its own, as a
user runs it: a launch engages (exit 0, the kiss and lock-up times printed), a
refused launch is rejected with the supervisor's reason (exit 1), and a launch
replaced by ``engage --release`` from another process ends with exit 6 while the
release reaches DISENGAGED. Then a client in the test's process sends a goal and
cancels it mid-engagement (CANCELED once released), and sends one the
supervisor rejects.
"""

from action_msgs.msg import GoalStatus
from clutch_actuator.core.supervisor import State
from clutch_actuator.nodes.common import make_executor, spin_until_complete
from clutch_actuator_interfaces.action import Engage
from process_helpers import output_tails, run_executable, start_executable, start_node, \
    stop_nodes
import pytest
import rclpy
from rclpy.action import ActionClient
from rclpy.task import Future

pytestmark = pytest.mark.ros

OVERLAY = '/**/supervisor:\n  ros__parameters:\n    supervisor.approach_time: 1.5\n'


def _engage(*args, timeout=120.0):
    return run_executable('engage', [*args, '--timeout', '90'], timeout=timeout)


@pytest.mark.timeout(300)
def test_engage_drives_a_bringup_graph_through_the_action(ros_context, tmp_path):
    overlay = tmp_path / 'approach.yaml'
    overlay.write_text(OVERLAY)
    bringup = start_node('bringup', overlays=[overlay])
    launch = None
    try:
        done = _engage('--torque', '80', '--time', '1')
        assert done.returncode == 0, (done.stdout, done.stderr)
        lines = done.stdout.splitlines()
        assert lines[0] == 'supervisor: DISENGAGED'
        assert 'LAUNCH accepted' in lines
        assert any(line.startswith('APPROACH: ') for line in lines)
        assert any(line.startswith('SLIPPING: ') for line in lines)
        assert lines[-2].startswith('kiss point after ') and ', lock-up after ' in lines[-2]
        assert lines[-1].startswith('ENGAGED: slip ') and 'kiss point not' not in lines[-1]

        refused = _engage('--torque', '500')
        assert refused.returncode == 1, (refused.stdout, refused.stderr)
        assert refused.stderr.strip().endswith(
            'rejected: target_torque 500 N*m above the capacity 120 N*m'), refused.stderr

        # From ENGAGED: a re-target, answered at once with --no-wait.
        quick = _engage('--torque', '60', '--no-wait')
        assert quick.returncode == 0, (quick.stdout, quick.stderr)
        assert quick.stdout.splitlines()[-2:][0] == 'LAUNCH accepted'
        assert quick.stdout.splitlines()[-1].startswith(('SLIPPING: ', 'ENGAGED: '))

        released = _engage('--release')
        assert released.returncode == 0, (released.stdout, released.stderr)
        assert released.stdout.splitlines()[-1].startswith('DISENGAGED: ')

        # A launch replaced from another process: exit 6 with the reason. Its 10 s stroke
        # (about 8 s of wall time here) leaves the second engage the time to start.
        launch = start_executable('engage', ['--launch', '--time', '10', '--timeout', '90'])
        for line in iter(launch.stdout.readline, b''):
            if line.decode().strip() == 'LAUNCH accepted':
                break
        released = _engage('--release')
        assert released.returncode == 0, (released.stdout, released.stderr)
        out, _ = launch.communicate(timeout=60)
        text = out.decode(errors='replace')
        assert launch.returncode == 6, text
        assert text.splitlines()[-1].endswith(
            ': replaced by a DISENGAGE on engagement_command'), text

        _cancel_and_reject(ros_context)
    finally:
        if launch is not None and launch.poll() is None:
            launch.kill()
            launch.communicate()
        codes = stop_nodes([bringup])
    assert codes == [0], output_tails([bringup])


def _cancel_and_reject(context):
    """From this process: a goal canceled while it runs releases; a refused one is rejected."""
    node = rclpy.create_node('engage_action_client', namespace='/clutch', context=context)
    client = ActionClient(node, Engage, 'engage')
    executor = make_executor(context)
    executor.add_node(node)
    feedback = []
    running = Future()

    def on_feedback(msg):
        feedback.append(msg.feedback)
        if msg.feedback.state in (State.APPROACH, State.SLIPPING) and not running.done():
            running.set_result(True)

    def complete(future, what, timeout=60.0):
        assert spin_until_complete(executor, context, future, timeout_sec=timeout), what
        return future.result()
    try:
        ready = Future()

        def check():
            if client.server_is_ready() and not ready.done():
                ready.set_result(True)
        timer = node.create_timer(0.05, check)
        complete(ready, 'the action server')
        node.destroy_timer(timer)
        handle = complete(client.send_goal_async(Engage.Goal(target_torque=80.0),
                                                 feedback_callback=on_feedback), 'the answer')
        assert handle.accepted
        complete(running, 'feedback of the running goal')
        cancel = complete(handle.cancel_goal_async(), 'the cancel response')
        assert len(cancel.goals_canceling) == 1
        response = complete(handle.get_result_async(), 'the result', timeout=90.0)
        assert response.status == GoalStatus.STATUS_CANCELED, response.result.reason
        assert response.result.final_state == State.DISENGAGED
        assert feedback and feedback[-1].state in (State.APPROACH, State.SLIPPING,
                                                   State.RELEASING)
        refused = complete(client.send_goal_async(Engage.Goal(engage_time=20.0)), 'the answer')
        assert not refused.accepted
    finally:
        executor.shutdown()
        client.destroy()
        node.destroy_node()
