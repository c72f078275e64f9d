# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The supervisor's ``Engage`` action, through the node, in lockstep.

The graph (plant_sim, controller, supervisor) runs in the test's process on one
executor with a client node. The plant holds its first sample until the
client's probe subscribes to ``joint_states``, which it does once the goal (or
the topic's LAUNCH) was carried out: every run launches at t = 0, before the
second sample, so the action's run and the topic's are the same simulation and
their kiss and lock-up times must agree exactly.

The last tests need no plant: the supervisor alone answers at once (a LAUNCH
goes to APPROACH without a sample), and the test's node publishes the few
samples a release needs.
"""

import itertools
import math
import os

from action_msgs.msg import GoalStatus
from clutch_actuator.core import kpi
from clutch_actuator.core.supervisor import State, Status
from clutch_actuator.nodes import engage_action
from clutch_actuator.nodes.bringup import build_graph
from clutch_actuator.nodes.common import (
    COMMAND_QOS, make_executor, MONITOR_QOS, sec_to_stamp, spin_until_complete, STATUS_QOS)
from clutch_actuator.nodes.guard import SAFE_STATE_QOS
from clutch_actuator.nodes.supervisor import SupervisorNode
from clutch_actuator_interfaces.action import Engage
from clutch_actuator_interfaces.msg import EngagementCommand, EngagementStatus, SafeState
import pytest
import rclpy
from rclpy.action import ActionClient
from rclpy.context import Context
from rclpy.parameter import Parameter
from rclpy.task import Future
from sensor_msgs.msg import JointState

pytestmark = pytest.mark.ros
_NAMESPACES = itertools.count()

# A shorter approach than the 5 s default keeps each run to about 2.5 s of simulated time.
APPROACH_TIME = 1.5
SLIP_THRESHOLD, SYNC_DWELL = 0.5, 0.3   # the supervisor's defaults


def _namespace():
    return f'/engage_action_{os.getpid()}_{next(_NAMESPACES)}'


class Run:
    """One context: the nodes under test, a client node with the action and a probe."""

    def __init__(self, plant=True, overrides=()):
        self.context = Context()
        rclpy.init(context=self.context)
        self.ns = _namespace()
        self.plant = plant
        sup = [Parameter('lockstep', value=True),
               Parameter('supervisor.approach_time', value=APPROACH_TIME), *overrides]
        if plant:
            # controller, supervisor and the probe: the plant waits for the probe.
            self.nodes = build_graph(self.context, self.ns, parameter_overrides={
                'plant_sim': [Parameter('lockstep', value=True),
                              Parameter('lockstep_min_subscribers', value=3)],
                'controller': [Parameter('lockstep', value=True)], 'supervisor': sup})
        else:
            self.nodes = [SupervisorNode(context=self.context, namespace=self.ns,
                                         parameter_overrides=sup)]
        self.supervisor = self.nodes[-1]
        self.node = rclpy.create_node('engage_action_test', namespace=self.ns,
                                      context=self.context)
        self.client = ActionClient(self.node, Engage, 'engage')
        self.cmd = self.node.create_publisher(EngagementCommand, 'engagement_command',
                                              COMMAND_QOS)
        self.statuses, self.feedback, self.drive = [], [], []
        self.waiting = []           # (predicate, Future) completed by the callbacks
        self.node.create_subscription(EngagementStatus, 'engagement_status',
                                      self._on_status, STATUS_QOS)
        # Conditions on the graph (discovery) are checked by a timer too.
        self.node.create_timer(0.01, self._check)
        self.executor = make_executor(self.context)
        for n in self.nodes + [self.node]:
            self.executor.add_node(n)

    # --- waiting -------------------------------------------------------------

    def _check(self):
        for predicate, future in list(self.waiting):
            if not future.done() and predicate():
                future.set_result(True)
                self.waiting.remove((predicate, future))

    def _on_status(self, msg):
        self.statuses.append(msg)
        self._check()

    def _on_feedback(self, msg):
        self.feedback.append(msg.feedback)
        self._check()

    def _on_drive(self, msg):
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        self.drive.append((t, msg.velocity[0] - msg.velocity[1]))

    def wait(self, predicate, timeout=60.0, what='the condition'):
        """Spin until ``predicate()`` (checked with each status, feedback and every 10 ms)."""
        if predicate():
            return
        future = Future()
        self.waiting.append((predicate, future))
        assert spin_until_complete(self.executor, self.context, future, timeout_sec=timeout), \
            f'timed out waiting for {what}'

    def complete(self, future, timeout=60.0, what='the answer'):
        """Spin until an rclpy Future is done; return its result."""
        assert spin_until_complete(self.executor, self.context, future, timeout_sec=timeout), \
            f'timed out waiting for {what}'
        return future.result()

    def settle(self, seconds=0.2):
        """Spin for a while (discovery, the last messages)."""
        spin_until_complete(self.executor, self.context, Future(), timeout_sec=seconds)

    # --- doing -----------------------------------------------------------------

    def ready(self):
        """Wait for the action server, the command subscription and (with a plant) a status."""
        self.wait(lambda: self.client.server_is_ready() and (self.statuses or not self.plant)
                  and self.cmd.get_subscription_count() > 0, what='the supervisor')

    def count(self):
        """Return the ``command_count`` of the latest status (0: none yet)."""
        return self.statuses[-1].command_count if self.statuses else 0

    def send_goal(self, torque=0.0, engage_time=0.0):
        """Send a goal; return its ClientGoalHandle (accepted or not)."""
        goal = Engage.Goal(target_torque=float(torque), engage_time=float(engage_time))
        return self.complete(self.client.send_goal_async(goal,
                                                         feedback_callback=self._on_feedback),
                             what='the goal response')

    def start_plant(self):
        """Subscribe the probe: the plant's samples start coming."""
        self.node.create_subscription(JointState, 'joint_states', lambda msg: None,
                                      MONITOR_QOS)
        self.node.create_subscription(JointState, 'drivetrain_state', self._on_drive,
                                      MONITOR_QOS)

    def result(self, handle, timeout=60.0):
        """Wait for a goal's result; return (status, Result)."""
        response = self.complete(handle.get_result_async(), timeout, 'the result')
        return response.status, response.result

    def answer(self, count):
        """Return the first status with ``command_count`` above ``count``, or None."""
        return next((s for s in self.statuses if s.command_count > count), None)

    def close(self):
        self.executor.shutdown()
        self.client.destroy()
        for n in self.nodes + [self.node]:
            n.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def runs():
    made = []

    def make(**kwargs):
        made.append(Run(**kwargs))
        return made[-1]
    try:
        yield make
    finally:
        for run in made:
            run.close()


def _topic_times(run):
    """Kiss and lock-up times of a run as the topic's user finds them (analysis, scenarios)."""
    kiss = next(s for s in run.statuses if s.kiss_point_detected)
    t_kiss = kiss.header.stamp.sec + kiss.header.stamp.nanosec * 1e-9
    t = [ti for ti, _ in run.drive]
    slip = [si for _, si in run.drive]
    return t_kiss, kpi.sync_time(t, slip, SLIP_THRESHOLD, SYNC_DWELL, after=t_kiss)


@pytest.mark.timeout(240)
def test_a_goal_engages_with_feedback_and_the_kiss_and_lockup_times_of_the_topic(runs):
    # The action.
    run = runs()
    run.ready()
    handle = run.send_goal(80.0, 1.0)
    assert handle.accepted
    run.start_plant()
    status, result = run.result(handle, timeout=180.0)
    assert status == GoalStatus.STATUS_SUCCEEDED, result.reason
    assert result.final_state == State.ENGAGED and result.final_state_name == 'ENGAGED'
    assert result.reason.startswith('engaged: slip below 0.5 rad/s')
    assert result.kiss_point_detected and result.fault_code == 0
    assert abs(result.slip_speed) < SLIP_THRESHOLD
    assert 0.0 < result.kiss_time < result.sync_time
    # Feedback came with the statuses, through the approach and the slipping phase.
    states = [f.state for f in run.feedback]
    assert State.APPROACH in states and State.SLIPPING in states
    assert [f.state_name for f in run.feedback][states.index(State.SLIPPING)] == 'SLIPPING'
    elapsed = [f.elapsed for f in run.feedback]
    assert elapsed == sorted(elapsed) and 0.0 <= elapsed[0] and elapsed[-1] <= result.sync_time \
        + SYNC_DWELL
    assert any(f.clutch_torque_estimate > 1.0 for f in run.feedback)
    assert all(math.isfinite(f.position_error) and math.isfinite(f.slip_speed)
               for f in run.feedback)
    # The times are what the run's own statuses and samples say (launch at t = 0) ...
    kiss, sync = _topic_times(run)
    assert result.kiss_time == pytest.approx(kiss, abs=1e-9)
    assert result.sync_time == pytest.approx(sync, abs=1e-9)

    # ... and what the same launch on engagement_command gives.
    topic = runs()
    topic.ready()
    count = topic.statuses[-1].command_count
    topic.cmd.publish(EngagementCommand(command=EngagementCommand.LAUNCH, target_torque=80.0,
                                        engage_time=1.0))
    topic.wait(lambda: topic.answer(count) is not None, what="the LAUNCH's answer")
    assert topic.answer(count).command_accepted
    topic.start_plant()
    topic.wait(lambda: topic.statuses[-1].state == State.ENGAGED, timeout=180.0,
               what='ENGAGED')
    kiss_topic, sync_topic = _topic_times(topic)
    assert result.kiss_time == pytest.approx(kiss_topic, abs=1e-9)
    assert result.sync_time == pytest.approx(sync_topic, abs=1e-9)


@pytest.mark.timeout(240)
def test_cancel_mid_engagement_releases_the_clutch(runs):
    run = runs()
    run.ready()
    handle = run.send_goal(80.0, 5.0)     # a 5 s stroke: the cancel comes well before ENGAGED
    assert handle.accepted
    run.start_plant()
    run.wait(lambda: run.feedback and run.feedback[-1].state == State.SLIPPING,
             timeout=180.0, what='SLIPPING')
    cancel = run.complete(handle.cancel_goal_async(), what='the cancel response')
    assert len(cancel.goals_canceling) == 1
    status, result = run.result(handle, timeout=120.0)
    assert status == GoalStatus.STATUS_CANCELED, result.reason
    assert result.final_state == State.DISENGAGED
    assert result.reason == 'canceled: the clutch is released (DISENGAGED)'
    assert math.isnan(result.sync_time)
    states = [s.state for s in run.statuses]
    slipping = states.index(State.SLIPPING)
    assert State.RELEASING in states[slipping:] and states[-1] == State.DISENGAGED
    assert State.ENGAGED not in states
    # The release went through the topic's command path: a DISENGAGE, counted and answered.
    release = next(s for s in run.statuses if s.state == State.RELEASING)
    assert release.command_accepted and release.detail == 'release commanded'


@pytest.mark.timeout(120)
@pytest.mark.parametrize('torque, engage_time, why', [
    (500.0, 0.0, 'rejected: target_torque 500 N*m above the capacity 120 N*m'),
    (80.0, 100.0, 'rejected: engage_time 100 s outside [0.1, 10] s'),
    (math.nan, 0.0, 'rejected: target_torque nan is not finite'),
])
def test_a_goal_the_supervisor_refuses_is_rejected_with_the_reason(
        runs, torque, engage_time, why):
    run = runs(plant=False)
    run.ready()
    count = run.count()
    handle = run.send_goal(torque, engage_time)
    assert not handle.accepted
    run.wait(lambda: run.answer(count) is not None, what='the status answering the goal')
    answer = run.answer(count)
    assert not answer.command_accepted and answer.detail == why
    assert answer.state == State.DISENGAGED             # nothing changed
    assert run.supervisor.engage.goals_rejected == 1


@pytest.mark.timeout(120)
def test_a_goal_while_a_fault_is_latched_is_rejected_with_the_fault(runs):
    run = runs(plant=False)
    run.ready()
    safe = run.node.create_publisher(SafeState, 'safe_state', SAFE_STATE_QOS)
    run.wait(lambda: safe.get_subscription_count() > 0, what='the safe_state subscription')
    safe.publish(SafeState(node='/rig/can_bridge', reason='no valid encoder frame', count=1))
    run.wait(lambda: run.statuses and run.statuses[-1].state == State.FAULT, what='FAULT')
    count = run.statuses[-1].command_count
    handle = run.send_goal(80.0)
    assert not handle.accepted
    run.wait(lambda: run.answer(count) is not None, what='the status answering the goal')
    answer = run.answer(count)
    assert not answer.command_accepted
    assert answer.detail == ('rejected: a fault is latched (FAULT EXTERNAL: /rig/can_bridge: '
                             'no valid encoder frame); send RESET first')
    assert answer.state == State.FAULT


def _release_samples(run, t_end):
    """Publish sensors at home, 1 ms apart, up to ``t_end`` (the supervisor alone)."""
    js = run.node.create_publisher(JointState, 'joint_states', MONITOR_QOS)
    dts = run.node.create_publisher(JointState, 'drivetrain_state', MONITOR_QOS)
    run.wait(lambda: js.get_subscription_count() > 0 and dts.get_subscription_count() > 0,
             what='the sensor subscriptions')
    for ms in range(1, int(round(t_end * 1e3)) + 1):
        stamp = sec_to_stamp(ms * 1e-3)
        sample = JointState(name=['motor'], position=[-3.0], velocity=[0.0], effort=[0.0])
        sample.header.stamp = stamp
        drive = JointState(name=['input_shaft', 'output_shaft', 'inertia_disk'],
                           velocity=[18.0, 0.0, 0.0], effort=[0.0, 0.0, 0.0])
        drive.header.stamp = stamp
        js.publish(sample)
        dts.publish(drive)
        run.settle(0.002)


@pytest.mark.timeout(120)
def test_a_newer_goal_replaces_the_active_one_and_a_rejected_one_changes_nothing(runs):
    run = runs(plant=False)
    run.ready()
    first = run.send_goal(80.0, 1.0)
    assert first.accepted
    first_result = first.get_result_async()
    # A second goal the supervisor refuses: rejected, the first one runs on.
    assert not run.send_goal(500.0).accepted
    run.settle(0.2)
    assert not first_result.done()
    assert run.supervisor.engage.book is not None and run.supervisor.engage.book.active
    # A second valid goal: accepted (its LAUNCH re-targets), the first one ends ABORTED.
    second = run.send_goal(60.0, 2.0)
    assert second.accepted
    status, result = run.complete(first_result, what="the first goal's result").status, \
        first_result.result().result
    assert status == GoalStatus.STATUS_ABORTED
    assert result.reason == 'replaced by a newer Engage goal'
    assert result.final_state == State.APPROACH
    assert run.supervisor.sup.target_torque == 60.0 and run.supervisor.sup.engage_time == 2.0
    # A command on the topic that changes the engagement replaces the goal too.
    second_result = second.get_result_async()
    run.cmd.publish(EngagementCommand(command=EngagementCommand.HOLD))
    response = run.complete(second_result, what="the second goal's result")
    assert response.status == GoalStatus.STATUS_ABORTED
    assert response.result.reason == 'replaced by a HOLD on engagement_command'
    assert run.supervisor.sup.state == State.HOLDING


@pytest.mark.timeout(120)
def test_a_reset_without_a_fault_leaves_the_goal_running_and_a_cancel_needs_the_release(runs):
    run = runs(plant=False)
    run.ready()
    handle = run.send_goal(80.0)
    assert handle.accepted
    result = handle.get_result_async()
    run.wait(lambda: run.answer(0) is not None, what="the goal's status")
    count = run.count()
    run.cmd.publish(EngagementCommand(command=EngagementCommand.RESET))   # changes nothing
    run.wait(lambda: run.answer(count) is not None, what="the RESET's answer")
    run.settle(0.1)
    assert not result.done()
    cancel = run.complete(handle.cancel_goal_async(), what='the cancel response')
    assert len(cancel.goals_canceling) == 1
    run.settle(0.1)
    assert not result.done() and run.supervisor.sup.state == State.RELEASING   # CANCELING
    _release_samples(run, 1.1)       # release_time is 1 s
    response = run.complete(result, what='the result')
    assert response.status == GoalStatus.STATUS_CANCELED
    assert response.result.final_state == State.DISENGAGED


# -- the books without ROS ---------------------------------------------------------------


def _status(state, kiss=False, detail=''):
    return Status(state, (0.0, 0.0, 0.0), False, 1.0, 5.0, 0.01, kiss, -0.02 if kiss else
                  math.nan, 6 if state == State.FAULT else 0, detail, 1, True)


def test_goal_book_times_are_from_the_acceptance():
    book = engage_action.GoalBook(2.0)
    assert book.update(_status(State.APPROACH), 2.5) is None
    assert book.update(_status(State.SLIPPING, kiss=True), 3.25) is None
    assert book.update(_status(State.SLIPPING, kiss=True), 3.5) is None
    outcome = book.update(_status(State.ENGAGED, kiss=True, detail='engaged'), 4.0, 3.7)
    assert outcome.kind == engage_action.SUCCEEDED and outcome.reason == 'engaged'
    assert outcome.kiss_time == 1.25 and outcome.sync_time == pytest.approx(1.7)
    assert not book.active and book.update(_status(State.FAULT), 5.0) is None
    result = engage_action.result_message(outcome)
    assert (result.final_state_name, result.kiss_point_position) == ('ENGAGED', -0.02)


def test_goal_book_ends_on_a_fault_and_a_retarget_has_no_kiss_time():
    book = engage_action.GoalBook(0.0, kiss_known=True)
    book.update(_status(State.SLIPPING, kiss=True), 0.1)
    outcome = book.update(_status(State.FAULT, kiss=True, detail='FAULT TRACKING: ...'), 0.2)
    assert outcome.kind == engage_action.ABORTED and outcome.reason == 'FAULT TRACKING: ...'
    assert math.isnan(outcome.kiss_time) and math.isnan(outcome.sync_time)
    assert engage_action.result_message(outcome).fault_code == 6


def test_goal_book_canceling_ends_at_disengaged():
    book = engage_action.GoalBook(0.0)
    book.cancel()
    assert book.update(_status(State.RELEASING), 0.5) is None
    outcome = book.update(_status(State.DISENGAGED), 1.5)
    assert outcome.kind == engage_action.CANCELED
    book = engage_action.GoalBook(0.0)
    book.cancel()
    outcome = book.update(_status(State.HOLDING, detail='holding'), 0.5)
    assert outcome.kind == engage_action.ABORTED and outcome.reason == \
        'canceled, then HOLDING: holding'
