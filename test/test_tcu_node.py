# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The supervisor node in the TCU's torque mode: its state file, its commands, its status.

The node runs in lockstep in this process with synthetic sensors (``Bench``): the motor
follows the target exactly, the clutch closes past a true kiss point with the torque
characteristic of the parameter set, the ECU's engine torque is that clutch torque
plus the engine's viscous loss (so the engine-based estimate reads it), and the motor
effort rises past the kiss point as the normal force loads the link. The last test
closes the loop through the real graph (plant_sim, controller, supervisor) in one
process, as the scenarios run.
"""

import json
import math
import time

from clutch_actuator.core import adaptation
from clutch_actuator.core.estimators import TorqueEstimatorConfig
from clutch_actuator.core.params import ModelParams
from clutch_actuator.core.supervisor import (
    Command, State, SupervisorConfig, TorqueCharacteristic)
from clutch_actuator.nodes.supervisor import SupervisorNode
from clutch_actuator_interfaces.msg import EngagementCommand
from graph_helpers import Harness
import pytest
from rclpy.parameter import Parameter

pytestmark = pytest.mark.ros

PARAMS = ModelParams()
CHAR = TorqueCharacteristic(PARAMS)
DEFAULTS = adaptation.defaults(PARAMS, SupervisorConfig())
ENGINE_LOSS = TorqueEstimatorConfig().engine_viscous * 18.0   # b_e w_e at 18 rad/s [N*m]
TRUE_KISS = 0.1     # the synthetic clutch's kiss point [rad] (the calibration says 0)


class Bench:
    """The supervisor node (lockstep, torque mode) fed synthetic sensors sample by sample."""

    def __init__(self, context, state_file=None, engine=True, **params):
        overrides = {'lockstep': True, 'tcu.mode': 'torque', 'supervisor.sync_dwell': 0.05}
        if state_file is not None:
            overrides['adaptation_state_file'] = str(state_file)
        overrides.update(params)
        self.node = SupervisorNode(context=context, namespace='/clutch', parameter_overrides=[
            Parameter(name, value=value) for name, value in overrides.items()])
        self.h = Harness(context, [self.node])
        self.engine = engine        # publish the drivetrain_state joint 'engine'
        self.sup = self.node.sup
        self.ms = 0
        self.wait(lambda: self.h.js.get_subscription_count() > 0 and
                  self.h.dt.get_subscription_count() > 0 and
                  self.h.cmd.get_subscription_count() > 0, 'the supervisor')

    def wait(self, done, what, timeout=10.0):
        deadline = time.monotonic() + timeout
        while not done():
            assert time.monotonic() < deadline, f'timed out waiting for {what}'
            self.h.executor.spin_once(timeout_sec=0.002)

    def step(self, n=1):
        """Publish ``n`` samples, each once the node has handled the one before."""
        for _ in range(n):
            self.ms += 1
            t = self.ms / 1000.0
            position = self.sup.target_at(t)[0]
            torque = CHAR.torque_at(position - TRUE_KISS)
            synchronized = self.sup.state == State.ENGAGED or (
                self.sup.state == State.SLIPPING and
                self.sup.torque_target >= 0.999 * self.sup.target_torque)
            effort = 0.05 + 0.2 * max(0.0, position - TRUE_KISS)
            samples = self.node.samples
            self.h.advance(t, position=position, torque=torque, spin=0.0, effort=effort,
                           output_speed=18.0 if synchronized else 0.0,
                           engine_torque=torque + ENGINE_LOSS if self.engine else None)
            self.wait(lambda: self.node.samples > samples, f'sample {self.ms}')

    def until(self, state, limit=5000):
        for _ in range(limit):
            if self.sup.state == state:
                return
            self.step()
        raise AssertionError(f'never reached {state.name}: {self.sup.detail}')

    def send(self, code, torque=0.0, engage_time=0.0):
        """Publish a command; return the status that answers it."""
        count = self.sup.command_count
        self.h.cmd.publish(EngagementCommand(command=code, target_torque=float(torque),
                                             engage_time=float(engage_time)))
        self.wait(lambda: any(m.command_count == count + 1 for _, m in self.h.statuses),
                  f'the answer to command {code}')
        return [m for _, m in self.h.statuses if m.command_count == count + 1][-1]

    def last_status(self):
        self.wait(lambda: self.h.statuses, 'a status')
        return self.h.statuses[-1][1]

    def close(self):
        if self.h is not None:
            self.h.close()
            self.h = None


@pytest.fixture
def bench(ros_context, tmp_path):
    """Return a factory of benches; close them afterwards."""
    made = []

    def make(**kwargs):
        b = Bench(ros_context, **kwargs)
        made.append(b)
        return b
    yield make
    for b in made:
        b.close()


def _write(path, **fields):
    state = {'format': adaptation.FORMAT, 'version': adaptation.VERSION,
             'kiss_position': 0.0, 'friction_coefficient': 0.38, 'engagements': 0, **fields}
    path.write_text(json.dumps(state))


def _file_state(path):
    state, warning = adaptation.load(path, PARAMS, SupervisorConfig())
    assert warning == '', warning
    return state


# --- the state file at start -------------------------------------------------

@pytest.mark.timeout(60)
def test_a_missing_state_file_gives_the_calibration_and_a_warning(bench, tmp_path):
    path = tmp_path / 'learnt.json'
    b = bench(state_file=path)
    assert b.sup.learnt == DEFAULTS
    assert 'no learnt clutch state yet' in b.node.load_warning and str(path) in \
        b.node.load_warning
    b.step()
    status = b.last_status()
    assert status.engagement_mode == 'torque'
    assert (status.learnt_kiss_position, status.learnt_friction_coefficient,
            status.learnt_engagements) == (0.0, 0.38, 0)
    assert math.isnan(status.clutch_torque_target)
    assert not path.exists()            # nothing learnt, nothing written


@pytest.mark.timeout(60)
def test_a_corrupt_state_file_gives_the_calibration_a_warning_and_is_kept(bench, tmp_path):
    path = tmp_path / 'learnt.json'
    path.write_text('{"format": "clutch_actuator learnt clutch state", "kiss_pos')
    b = bench(state_file=path)
    assert b.sup.learnt == DEFAULTS
    assert 'not JSON' in b.node.load_warning, b.node.load_warning
    kept = tmp_path / 'learnt.json.refused'
    assert kept.read_text().endswith('"kiss_pos') and not path.exists()
    assert str(kept) in b.node.load_warning


@pytest.mark.timeout(60)
def test_a_state_out_of_range_is_refused_naming_the_value(bench, tmp_path):
    path = tmp_path / 'learnt.json'
    _write(path, kiss_position=50.0)
    b = bench(state_file=path)
    assert b.sup.learnt == DEFAULTS
    warning = b.node.load_warning
    assert 'refused' in warning and 'kiss_position 50.0' in warning, warning
    assert '[-1, 1] rad' in warning, warning


@pytest.mark.timeout(60)
def test_a_valid_state_file_is_loaded_and_published(bench, tmp_path):
    path = tmp_path / 'learnt.json'
    _write(path, kiss_position=0.25, friction_coefficient=0.35, engagements=7)
    b = bench(state_file=path)
    assert b.node.load_warning == ''
    assert b.sup.learnt == adaptation.LearntState(0.25, 0.35, 7)
    b.step()
    status = b.last_status()
    assert (status.learnt_kiss_position, status.learnt_friction_coefficient,
            status.learnt_engagements) == (0.25, 0.35, 7)
    _, _, values = b.node._diagnose()
    assert values['state_at_start'] == f'loaded from {path}'
    assert (values['learnt_kiss_position'], values['learnt_engagements']) == ('0.2500', 7)


@pytest.mark.timeout(60)
def test_adaptation_reset_at_start_clears_the_state_file(bench, tmp_path):
    path = tmp_path / 'learnt.json'
    _write(path, kiss_position=0.25, friction_coefficient=0.35, engagements=7)
    b = bench(state_file=path, adaptation_reset=True)
    assert b.sup.learnt == DEFAULTS
    assert _file_state(path) == DEFAULTS


# --- commands, the engine joint, learning -------------------------------------

@pytest.mark.timeout(60)
def test_a_launch_without_the_engine_joint_is_rejected_with_the_reason(bench):
    b = bench(engine=False)
    b.step(5)
    reply = b.send(Command.LAUNCH)
    assert not reply.command_accepted and reply.state == State.DISENGAGED
    assert 'no engine torque' in reply.detail and "joint 'engine'" in reply.detail, \
        reply.detail
    b.close()
    # With the rig's sensors as the torque source, the same graph may launch.
    sensor = bench(engine=False, **{'tcu.torque_source': 'sensor'})
    sensor.step(5)
    reply = sensor.send(Command.LAUNCH)
    assert reply.command_accepted and reply.state == State.APPROACH, reply.detail


@pytest.mark.timeout(120)
def test_an_engagement_learns_saves_and_forget_clears_the_file(bench, tmp_path):
    path = tmp_path / 'learnt.json'
    b = bench(state_file=path)
    b.step(5)
    reply = b.send(Command.LAUNCH)
    assert reply.command_accepted and reply.state == State.APPROACH, reply.detail
    assert reply.engagement_mode == 'torque'
    b.until(State.SLIPPING)
    b.step(150)                 # past the true kiss point, and a periodic status (10 Hz)
    status = b.last_status()
    assert status.state == State.SLIPPING
    assert 0.0 < status.clutch_torque_target < 80.0
    # In torque mode the estimate is the engine-based one: the clutch torque here.
    assert status.clutch_torque_estimate > 0.0
    assert not path.exists()            # nothing learnt before the end of the engagement
    b.until(State.ENGAGED)
    learnt = b.sup.learnt
    assert learnt.engagements == 1 and learnt != DEFAULTS
    assert b.sup.learnt_changes == b.node.saved_changes
    assert _file_state(path) == learnt              # saved after the sample that learnt
    b.step()
    status = b.last_status()
    assert (status.learnt_kiss_position, status.learnt_friction_coefficient,
            status.learnt_engagements) == (learnt.kiss_position,
                                           learnt.friction_coefficient, 1)
    # The kiss point moved towards the true one (0.1 rad) from the calibration's 0.
    assert 0.0 < learnt.kiss_position <= TRUE_KISS + 0.05, learnt

    # A supervisor started on the same file begins where this one ended.
    again = SupervisorNode(node_name='again', context=b.node.context, parameter_overrides=[
        Parameter('tcu.mode', value='torque'), Parameter('adaptation_state_file',
                                                         value=str(path))])
    try:
        assert again.sup.learnt == learnt and again.load_warning == ''
    finally:
        again.destroy_node()

    reply = b.send(Command.FORGET)
    assert reply.command_accepted and reply.state == State.ENGAGED, reply.detail
    assert 'learnt state cleared' in reply.detail
    assert (reply.learnt_kiss_position, reply.learnt_engagements) == (0.0, 0)
    assert b.sup.learnt == DEFAULTS and _file_state(path) == DEFAULTS


@pytest.mark.timeout(120)
def test_adaptation_reset_at_run_time_clears_the_file_or_says_why_not(bench, tmp_path):
    path = tmp_path / 'learnt.json'
    _write(path, kiss_position=0.25, friction_coefficient=0.35, engagements=7)
    b = bench(state_file=path)
    b.step(5)
    b.send(Command.LAUNCH)
    # While an engagement uses the learnt state it stays: refused with the reason.
    result = b.node.set_parameters([Parameter('adaptation_reset', value=True)])[0]
    assert not result.successful
    assert 'FORGET clears the learnt state the engagement in progress uses' in result.reason
    assert _file_state(path) == adaptation.LearntState(0.25, 0.35, 7)
    assert b.node.get_parameter('adaptation_reset').value is False
    reply = b.send(Command.DISENGAGE)
    assert reply.command_accepted, reply.detail
    result = b.node.set_parameters([Parameter('adaptation_reset', value=True)])[0]
    assert result.successful, result.reason
    assert b.sup.learnt == DEFAULTS and _file_state(path) == DEFAULTS
    # Answered as a command is (counted, with its status).
    count = b.sup.command_count
    b.wait(lambda: any(m.command_count == count for _, m in b.h.statuses), 'the answer')
    answer = [m for _, m in b.h.statuses if m.command_count == count][-1]
    assert answer.command_accepted and 'learnt state cleared' in answer.detail
    assert answer.learnt_engagements == 0


@pytest.mark.timeout(60)
def test_a_state_file_that_cannot_be_written_is_a_warning_not_a_crash(bench, tmp_path):
    path = tmp_path / 'no such folder' / 'learnt.json'
    b = bench(state_file=path)
    b.step(5)
    reply = b.send(Command.FORGET)
    assert reply.command_accepted
    assert b.node.save_stats['save_failures'] == 1
    assert 'cannot save the learnt clutch state' in b.node.save_problem
    assert b.node.callback_exceptions == 0
    b.step(5)                            # the node goes on
    assert b.sup.state == State.DISENGAGED
    assert b.node.save_stats['save_failures'] == 1      # tried once per change, not per sample
    # The folder is there by the shutdown: what was not saved is saved then.
    path.parent.mkdir()
    b.close()
    assert _file_state(path) == DEFAULTS


@pytest.mark.timeout(60)
def test_position_mode_reports_its_mode_and_no_torque_target(bench):
    b = bench(**{'tcu.mode': 'position'})
    b.step(5)
    reply = b.send(Command.PREFILL)
    assert reply.command_accepted and reply.state == State.FILLED, reply.detail
    assert reply.engagement_mode == 'position' and math.isnan(reply.clutch_torque_target)
    reply = b.send(99)
    assert not reply.command_accepted and 'unknown command code 99' in reply.detail
    assert '4 PREFILL, 5 FORGET' in reply.detail


@pytest.mark.timeout(60)
def test_a_bad_tcu_parameter_is_refused_naming_the_choices(ros_context):
    from clutch_actuator.core.errors import ParameterError
    with pytest.raises(ParameterError, match="tcu.mode.*'position' or 'torque'"):
        SupervisorNode(context=ros_context, parameter_overrides=[
            Parameter('tcu.mode', value='torq')])
    with pytest.raises(ParameterError, match="tcu.torque_source.*'engine' or 'sensor'"):
        SupervisorNode(context=ros_context, parameter_overrides=[
            Parameter('tcu.torque_source', value='ecu')])


# --- through the real graph ---------------------------------------------------

@pytest.mark.slow
@pytest.mark.timeout(300)
def test_a_torque_mode_launch_through_the_graph_engages_and_saves_what_it_learnt(tmp_path):
    from dataclasses import replace
    from clutch_actuator.core.experiments import SCENARIOS
    from clutch_actuator.scenarios import run_scenario
    path = tmp_path / 'learnt.json'
    scenario = replace(SCENARIOS['launch'], name='launch_torque', duration=3.0, overrides={
        'supervisor': {'tcu.mode': 'torque', 'adaptation_state_file': str(path)}})
    metrics, series, statuses = run_scenario(scenario)
    states = [s for _, s, _, _ in statuses]
    assert State.ENGAGED in states, statuses
    assert metrics['final_state'] == 'ENGAGED', metrics
    learnt = _file_state(path)
    assert learnt.engagements == 1
    assert abs(learnt.kiss_position) < 0.1 and 0.3 < learnt.friction_coefficient < 0.45


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_over_can_the_engine_joint_is_absent_and_a_torque_mode_launch_is_refused():
    """The rig's CAN protocol has no engine torque: the launch is refused, saying so."""
    from dataclasses import replace
    from clutch_actuator.core.experiments import SCENARIOS
    from clutch_actuator.scenarios import run_scenario
    scenario = replace(SCENARIOS['launch'], name='launch_torque_can', duration=0.5,
                       overrides={'supervisor': {'tcu.mode': 'torque'}})
    metrics, series, statuses = run_scenario(scenario, backend='can')
    assert {s for _, s, _, _ in statuses} == {State.DISENGAGED}
    rejected = [d for _, _, _, d in statuses if d.startswith('rejected: ')]
    why = "no engine torque in the measurements (drivetrain_state joint 'engine')"
    assert rejected and why in rejected[0], statuses
    assert 'use tcu.torque_source sensor' in rejected[0]
