# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Every command, defined and undefined, with valid and invalid values, in every state.

The expectations come from the supervisor's own table (``TRANSITIONS``), so the
tests walk it: once through the node in one process (test-driven clock,
synthetic sensors), once through separate processes started as ``ros2 run``
does (plant_sim, controller and supervisor in lockstep). After every command
the node (every process) must be alive and must have answered it.
"""

import math
import time

from clutch_actuator.core.config import default_config_path
from clutch_actuator.core.supervisor import Action, Command, State, TRANSITIONS
from clutch_actuator.nodes.common import COMMAND_QOS, STATUS_QOS
from clutch_actuator.nodes.controller import ControllerNode
from clutch_actuator.nodes.guard import SAFE_STATE_QOS
from clutch_actuator.nodes.supervisor import SupervisorNode
from clutch_actuator_interfaces.msg import EngagementCommand, EngagementStatus, SafeState
from graph_helpers import Harness
from process_helpers import output_tails, start_node, stop_nodes
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
import yaml

pytestmark = pytest.mark.ros

UNDEFINED = (6, 255)
# LAUNCH values: (target_torque, engage_time, valid?)
LAUNCH_VALUES = [(0.0, 0.0, True), (math.nan, 0.0, False), (1e6, 0.0, False),
                 (50.0, math.inf, False), (50.0, 100.0, False), (-math.inf, 0.5, False)]


def cases_for(state):
    """Return (code, torque, time, expected action or None for a rejection) for one state."""
    out = [(code, 0.0, 0.0, None) for code in UNDEFINED]
    for code in Command:
        action = TRANSITIONS[state][code]
        rejected = isinstance(action, str)
        if code == Command.LAUNCH:
            out += [(code, torque, t, None if rejected or not valid else action)
                    for torque, t, valid in LAUNCH_VALUES]
        else:
            out.append((code, 0.0, 0.0, None if rejected else action))
    return out


def expected_state(action, before):
    """Return the state right after an accepted command."""
    return {Action.KEEP: before, Action.RELEASE: State.RELEASING, Action.HOLD: State.HOLDING,
            Action.RESET: State.RELEASING, Action.FILL: State.FILLED,
            Action.FORGET: before}.get(action)


# --- in one process ----------------------------------------------------------

FAST = [Parameter('supervisor.approach_time', value=0.05),
        Parameter('supervisor.release_time', value=0.05),
        Parameter('supervisor.hold_time', value=0.01),
        Parameter('supervisor.sync_dwell', value=0.005),
        Parameter('supervisor.kiss_confirm_samples', value=2),
        Parameter('supervisor.tracking_fault_error', value=100.0)]


class Walker:
    """The supervisor node with synthetic sensors that follow its target perfectly."""

    def __init__(self, context):
        sim = [Parameter('use_sim_time', value=True)]
        self.h = Harness(context, [
            ControllerNode(context=context, namespace='/clutch', parameter_overrides=sim),
            SupervisorNode(context=context, namespace='/clutch', parameter_overrides=sim + FAST)])
        self.h.wait_matched()
        self.sup = self.h.nodes[1]
        self.safe = self.h.test.create_publisher(SafeState, 'safe_state', SAFE_STATE_QOS)
        self.t = 1.0
        self.torque = 0.0
        self.output_speed = 0.0
        self.step(20)

    def step(self, n=1):
        for _ in range(n):
            self.t += 0.001
            position = self.sup.sup.target_at(self.t)[0]
            self.h.advance(self.t, position=position, torque=self.torque,
                           output_speed=self.output_speed, spin=0.002)

    def until(self, state, limit=400):
        for _ in range(limit):
            if self.sup.sup.state == state:
                return
            self.step()
        raise AssertionError(f'never reached {state.name}: {self.sup.sup.detail}')

    def send(self, code, torque=0.0, engage_time=0.0):
        count = self.sup.sup.command_count
        msg = EngagementCommand()
        msg.command, msg.target_torque, msg.engage_time = code, torque, engage_time
        self.h.cmd.publish(msg)
        # The supervisor answers on arrival: spin without advancing the clock, so the
        # state the command meets is the one it was sent in.
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline:
            self.h.spin(0.002)
            replies = [m for _, m in self.h.statuses if m.command_count == count + 1]
            if replies:
                return replies[-1]
        raise AssertionError(f'command {code} ({torque}, {engage_time}) was not answered')

    def home(self):
        self.torque = self.output_speed = 0.0
        if self.sup.sup.state == State.FAULT:
            self.send(Command.RESET)
        if self.sup.sup.state != State.DISENGAGED:
            self.send(Command.DISENGAGE)
        self.until(State.DISENGAGED)

    def goto(self, state):
        if state == State.DISENGAGED:
            return
        if state == State.FAULT:
            deadline = time.monotonic() + 5.0
            while self.safe.get_subscription_count() == 0 and time.monotonic() < deadline:
                self.step()
            self.safe.publish(SafeState(node='/clutch/test', reason='injected', count=1))
            return self.until(State.FAULT)
        if state == State.FILLED:
            self.send(Command.PREFILL)
            assert self.sup.sup.state == state, self.sup.sup.detail
            return
        self.send(Command.LAUNCH)
        self.until(State.APPROACH)
        if state == State.HOLDING:
            self.send(Command.HOLD)
        elif state == State.RELEASING:
            self.send(Command.DISENGAGE)
        elif state in (State.SLIPPING, State.ENGAGED):
            self.torque = 5.0                   # contact: the kiss point is detected
            self.until(State.SLIPPING)
            if state == State.ENGAGED:
                self.output_speed = 18.0        # no slip: synchronized
                self.until(State.ENGAGED)
        assert self.sup.sup.state == state, self.sup.sup.detail


@pytest.fixture(scope='module')
def walker():
    from rclpy.context import Context
    context = Context()
    rclpy.init(context=context)
    w = Walker(context)
    try:
        yield w
    finally:
        w.h.close()
        rclpy.try_shutdown(context=context)


@pytest.mark.slow
@pytest.mark.timeout(240)
@pytest.mark.parametrize('state', list(State), ids=[s.name for s in State])
def test_every_command_in_every_state_through_the_node(walker, state):
    for code, torque, engage_time, action in cases_for(state):
        walker.home()
        walker.goto(state)
        reply = walker.send(code, torque, engage_time)
        what = f'{state.name} + command {code} ({torque}, {engage_time})'
        assert walker.sup.callback_exceptions == 0, walker.sup.last_exception
        if action is None:
            assert reply.command_accepted is False, what
            assert reply.detail.startswith('rejected: '), what
            assert reply.state == state, what           # a rejection changes nothing
            continue
        assert reply.command_accepted is True, (what, reply.detail)
        if action == Action.LAUNCH:
            assert reply.state in (State.APPROACH, State.SLIPPING), what
        else:
            assert reply.state == expected_state(action, state), what


# --- across processes ----------------------------------------------------------

def _params_file(tmp_path):
    """Write the packaged params file with a long release, so RELEASING lasts to be probed."""
    data = yaml.safe_load(default_config_path().read_text())
    data['/**/supervisor']['ros__parameters']['supervisor']['release_time'] = 5.0
    path = tmp_path / 'walk.yaml'
    path.write_text(yaml.safe_dump(data))
    return path


def stay_cases(state):
    """Commands that leave ``state`` as it is: rejections, KEEPs, FORGET, undefined codes, ..."""
    out = []
    for code, torque, engage_time, action in cases_for(state):
        if action is None or action in (Action.KEEP, Action.FORGET):
            out.append((code, torque, engage_time, action))
    return out


@pytest.mark.slow
@pytest.mark.timeout(240)
def test_every_command_in_every_state_across_processes(ros_context, tmp_path):
    params = _params_file(tmp_path)
    procs = {exe: start_node(exe, params, '/clutch_walk')
             for exe in ('plant_sim', 'controller', 'supervisor')}
    node = rclpy.create_node('walk_test', namespace='/clutch_walk', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    statuses = []
    node.create_subscription(EngagementStatus, 'engagement_status', statuses.append,
                             STATUS_QOS)
    pub = node.create_publisher(EngagementCommand, 'engagement_command', COMMAND_QOS)
    safe = node.create_publisher(SafeState, 'safe_state', SAFE_STATE_QOS)
    probed = []

    def alive():
        dead = {exe: p.returncode for exe, p in procs.items() if p.poll() is not None}
        assert not dead, f'processes exited: {dead}'

    def spin_until(done, timeout, what):
        deadline = time.monotonic() + timeout
        while not done():
            alive()
            assert time.monotonic() < deadline, f'timed out waiting for {what}'
            executor.spin_once(timeout_sec=0.02)

    def send(code, torque=0.0, engage_time=0.0):
        count = statuses[-1].command_count
        msg = EngagementCommand()
        msg.command, msg.target_torque, msg.engage_time = code, torque, engage_time
        pub.publish(msg)
        spin_until(lambda: any(s.command_count == count + 1 for s in statuses), 20.0,
                   f'the answer to command {code}')
        return [s for s in statuses if s.command_count == count + 1][-1]

    def probe(state):
        spin_until(lambda: statuses[-1].state == state, 60.0, state.name)
        for code, torque, engage_time, action in stay_cases(state):
            reply = send(code, torque, engage_time)
            what = f'{state.name} + command {code} ({torque}, {engage_time})'
            assert reply.command_accepted is (action is not None), (what, reply.detail)
            assert reply.state == state, (what, reply.state_name, reply.detail)
            probed.append((state, code))
        alive()

    try:
        spin_until(lambda: statuses and pub.get_subscription_count() > 0 and
                   safe.get_subscription_count() > 0, 60.0, 'the supervisor')
        probe(State.DISENGAGED)
        send(Command.LAUNCH)
        probe(State.APPROACH)
        probe(State.SLIPPING)
        probe(State.ENGAGED)
        send(Command.HOLD)
        probe(State.HOLDING)
        reply = send(Command.PREFILL)
        assert reply.command_accepted and reply.state == State.FILLED, reply.detail
        probe(State.FILLED)
        send(Command.DISENGAGE)
        probe(State.RELEASING)
        safe.publish(SafeState(node='/clutch_walk/test', reason='injected', count=1))
        probe(State.FAULT)
        reply = send(Command.RESET)
        assert reply.command_accepted and reply.state == State.RELEASING, reply.detail
        assert {s for s, _ in probed} == set(State)
    finally:
        executor.shutdown()
        node.destroy_node()
        codes = dict(zip(procs, stop_nodes(list(procs.values()))))
    tails = output_tails(list(procs.values()), 1500)
    assert set(codes.values()) == {0}, dict(zip(procs, tails))
