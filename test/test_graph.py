# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The node graph in-process through executors, on lockstep simulated time.

The scenarios run the real nodes (plant_sim, controller, supervisor) composed
in one executor, commanded on ``engagement_command`` as a user would.
"""

import math
import time

from clutch_actuator.core.supervisor import Fault, State
from clutch_actuator.core.trajectory import Quintic
from clutch_actuator.nodes.common import CONTROL_QOS, make_executor, MONITOR_QOS, sec_to_stamp
from clutch_actuator.nodes.controller import ControllerNode
from clutch_actuator.nodes.plant_sim import PlantSimNode
from clutch_actuator.nodes.supervisor import SupervisorNode
from clutch_actuator.scenarios import run_scenario
from clutch_actuator_interfaces.msg import (
    ActuatorState, ControllerState, EngagementCommand, PositionTarget)
from graph_helpers import Harness
import numpy as np
import pytest
import rclpy
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock

pytestmark = pytest.mark.ros
COUNT = 1.0 / 145.0    # one encoder count [rad]


@pytest.fixture(scope='module')
def scenarios():
    return {name: run_scenario(name, wall_timeout=120.0)
            for name in ('free_motion', 'launch', 'reverse')}


@pytest.mark.slow
@pytest.mark.timeout(240)
@pytest.mark.parametrize('gap', [0.3, 0.5])
def test_a_launch_while_releasing_engages_without_a_fault(gap):
    # Found by the soak (2 of 1090 commands): LAUNCH 0.5 s after DISENGAGE, while the
    # plate was still moving home, latched FAULT TRACKING. Through the graph, in lockstep.
    from clutch_actuator.scenarios import Scenario
    scenario = Scenario('relaunch', 12.0, settle_time=0.5, commands=(
        (0.2, EngagementCommand.LAUNCH, 0.0, 0.0),
        (4.0, EngagementCommand.DISENGAGE, 0.0, 0.0),
        (4.0 + gap, EngagementCommand.LAUNCH, 0.0, 1.21)))
    _, _, statuses = run_scenario(scenario, wall_timeout=200.0)
    states = [State(s[1]) for s in statuses]
    assert State.FAULT not in states, [s[3] for s in statuses if s[1] == State.FAULT][:1]
    after = [State(s[1]) for s in statuses if s[0] > 4.0 + gap]
    assert State.APPROACH in after and after[-1] == State.ENGAGED


def test_free_motion_tracks_within_a_few_counts(scenarios):
    metrics, series, _ = scenarios['free_motion']
    assert metrics['samples'] >= 5900
    # After the initial saturation transient (the reference jumps at 0.1 s, Fig. 15).
    assert metrics['max_voltage_v'] == pytest.approx(12.0)
    assert metrics['tracking_rms_rad'] < 3 * COUNT
    late = series['t'] > 1.0
    assert not series['saturated'][late].any()


def test_launch_detects_the_kiss_point_and_engages(scenarios):
    metrics, series, statuses = scenarios['launch']
    states = [State(s[1]) for s in statuses]
    assert states[0] == State.DISENGAGED
    for expected in (State.APPROACH, State.SLIPPING, State.ENGAGED):
        assert expected in states
    assert states.index(State.APPROACH) < states.index(State.SLIPPING) < \
        states.index(State.ENGAGED)
    assert metrics['final_state'] == 'ENGAGED'
    # Launched at 0.2 s with a 5 s approach: contact shortly after 5.2 s (Sec. V-D).
    assert 5.2 <= metrics['kiss_time_s'] <= 5.6
    assert metrics['sync_time_s'] is not None and metrics['sync_time_s'] > \
        metrics['kiss_time_s']
    assert metrics['steady_state_error_rad'] < 2 * COUNT
    assert metrics['max_voltage_v'] < 12.0
    assert abs(series['slip'][-1]) < 0.5


def test_reverse_slips_longer_saturates_and_transmits_less(scenarios):
    forward, _, _ = scenarios['launch']
    reverse, series, _ = scenarios['reverse']
    assert reverse['sync_time_s'] is None           # never synchronized (Fig. 17)
    assert reverse['final_state'] == 'SLIPPING'
    assert reverse['time_saturated_s'] > 1.0
    assert reverse['max_power_w'] < forward['max_power_w'] / 2
    assert reverse['slip_energy_j'] > 2 * forward['slip_energy_j']
    assert abs(series['slip'][-1]) > 1.0


@pytest.mark.parametrize('name', ['free_motion', 'launch'])
def test_lockstep_is_deterministic(scenarios, name):
    # free_motion: a target every sample from the driver; launch: the supervisor's
    # 10 ms targets, the controller's interpolation and its wait for them.
    first, first_series, first_statuses = scenarios[name]
    again, series, statuses = run_scenario(name, wall_timeout=120.0)
    for key in ('tracking_rms_rad', 'steady_state_error_rad', 'max_voltage_v',
                'peak_current_a', 'samples', 'kiss_time_s', 'sync_time_s'):
        assert first[key] == again[key], key
    for key in ('voltage', 'reference', 'position', 'output_torque'):
        assert np.array_equal(first_series[key], series[key]), key
    assert [s[:3] for s in first_statuses] == [s[:3] for s in statuses]


# --- node-level behaviour with a test-driven clock ---------------------------

@pytest.fixture
def harness(ros_context):
    sim = [Parameter('use_sim_time', value=True)]
    nodes = [ControllerNode(context=ros_context, namespace='/clutch', parameter_overrides=sim),
             SupervisorNode(context=ros_context, namespace='/clutch', parameter_overrides=sim)]
    h = Harness(ros_context, nodes)
    try:
        h.wait_matched()
        yield h
    finally:
        h.close()


def test_stale_sensors_give_zero_volts_within_the_timeout_and_fault(harness):
    h = harness
    t = 1.0
    for _ in range(60):                 # a healthy stream, supervisor holding home
        t += 0.001
        h.advance(t)
    last_sample = t
    assert [when for when, _ in h.voltages if when <= last_sample], 'controller silent'
    for _ in range(120):                # the clock goes on, joint_states stop
        t += 0.001
        h.advance(t, sensors=False)
    h.spin(0.1)
    ctl_timeout = h.nodes[0].ctl.gains.stale_timeout
    # The watchdog looks a tick ahead: 0 V within the timeout, not a tick after it.
    after = [(when, v) for when, v in h.voltages if when > last_sample + ctl_timeout + 1e-6]
    assert after and all(v == 0.0 for _, v in after)
    faults = [(when, m) for when, m in h.statuses if m.state == State.FAULT]
    assert faults, 'the supervisor did not latch FAULT'
    when, msg = faults[0]
    sensor_timeout = h.nodes[1].sup.config.sensor_timeout
    assert when <= last_sample + sensor_timeout + 0.015
    assert msg.fault_code == Fault.STALE_SENSORS and 'joint_states' in msg.detail


@pytest.mark.parametrize('command,torque,engage_time,why', [
    (9, 0.0, 0.0, 'unknown command'),
    (EngagementCommand.LAUNCH, math.nan, 0.0, 'not finite'),
    (EngagementCommand.LAUNCH, 1e6, 0.0, 'capacity'),
    (EngagementCommand.LAUNCH, 50.0, math.inf, 'not finite'),
    (EngagementCommand.LAUNCH, 50.0, 100.0, 'outside'),
    (EngagementCommand.HOLD, 0.0, 0.0, 'nothing to hold'),
])
def test_invalid_commands_are_rejected_and_change_nothing(harness, command, torque,
                                                          engage_time, why):
    h = harness
    t = 1.0
    for _ in range(20):
        t += 0.001
        h.advance(t)
    before = h.nodes[1].sup.status()
    msg = EngagementCommand()
    msg.command, msg.target_torque, msg.engage_time = command, torque, engage_time
    h.cmd.publish(msg)
    for _ in range(20):
        t += 0.001
        h.advance(t)
    replies = [m for _, m in h.statuses if m.command_count == before.command_count + 1]
    assert replies, 'no status answered the command'
    assert replies[-1].command_accepted is False
    assert why in replies[-1].detail
    after = h.nodes[1].sup.status()
    assert after.state == before.state == State.DISENGAGED
    assert after.target == before.target


def test_bad_parameter_value_in_the_params_file_is_named(ros_context, tmp_path):
    path = tmp_path / 'bad.yaml'
    path.write_text('/**:\n  ros__parameters:\n    model:\n      motor:\n'
                    '        resistance: -2.0\n')
    with pytest.raises(Exception) as err:
        PlantSimNode(context=ros_context, cli_args=['--ros-args', '--params-file', str(path)])
    assert 'model.motor.resistance' in str(err.value)


def test_unknown_key_in_the_params_file_is_refused(ros_context, tmp_path):
    from clutch_actuator.core.config import UnknownParameterError
    path = tmp_path / 'typo.yaml'
    path.write_text('/**/controller:\n  ros__parameters:\n    controller:\n      k_pp: 1.0\n')
    with pytest.raises(UnknownParameterError) as err:
        ControllerNode(context=ros_context, cli_args=['--ros-args', '--params-file', str(path)])
    assert '`controller.k_pp`' in str(err.value) and 'did you mean `controller.k_p`?' in str(
        err.value)


def test_run_time_parameter_changes_are_validated(ros_context):
    node = PlantSimNode(context=ros_context)
    try:
        bad = node.set_parameters([Parameter('model.drivetrain.engine_speed',
                                             value=float('nan'))])[0]
        assert not bad.successful and 'engine_speed' in bad.reason
        assert node.plant.engine_speed_setpoint == 18.0
        ok = node.set_parameters([Parameter('model.drivetrain.engine_speed', value=-18.0)])[0]
        assert ok.successful and node.plant.engine_speed_setpoint == -18.0
        ro = node.set_parameters([Parameter('model.motor.resistance', value=1.0)])[0]
        assert not ro.successful
    finally:
        node.destroy_node()


def test_launch_command_is_carried_out_at_its_stamp(harness):
    h = harness
    t = 1.0
    for _ in range(10):
        t += 0.001
        h.advance(t)
    msg = EngagementCommand()
    msg.header.stamp = sec_to_stamp(1.05)
    msg.command = EngagementCommand.LAUNCH
    h.cmd.publish(msg)
    for _ in range(80):
        t += 0.001
        h.advance(t)
    launches = [(when, m) for when, m in h.statuses if m.state == State.APPROACH]
    assert launches
    assert h.nodes[1].sup.plan.trajectory.t0 == pytest.approx(1.05, abs=1e-9)


def test_controller_state_is_built_only_while_subscribed_in_real_time(harness):
    h = harness
    controller = h.nodes[0]
    t = 1.0
    for _ in range(30):
        t += 0.001
        h.advance(t)
    assert h.voltages, 'controller silent'
    assert controller.sequence == 0          # nobody listens: no ControllerState built
    states = []
    h.test.create_subscription(ControllerState, 'controller_state', states.append, MONITOR_QOS)
    deadline = time.monotonic() + 5.0
    while controller.pub_state.get_subscription_count() == 0 and time.monotonic() < deadline:
        h.spin(0.01)
    for _ in range(30):
        t += 0.001
        h.advance(t)
    assert len(states) >= 20
    assert [s.sequence for s in states] == list(range(states[0].sequence,
                                                      states[0].sequence + len(states)))
    stamps = [s.header.stamp.sec + s.header.stamp.nanosec * 1e-9 for s in states]
    assert stamps == sorted(stamps) and len(set(stamps)) == len(stamps)
    assert all(math.isfinite(s.voltage) for s in states)


def step_once(plant, voltage):
    """Step a lockstep plant_sim once with ``voltage``, as an answer would."""
    plant.backend.write(voltage, True, plant.time_source(), new=True)
    plant.poll()


def test_ground_truth_and_clock_are_published_only_with_a_subscriber(ros_context):
    plant = PlantSimNode(context=ros_context, namespace='/clutch',
                         parameter_overrides=[Parameter('lockstep', value=True),
                                              Parameter('lockstep_resend_period', value=10.0)])
    listener = rclpy.create_node('truth_listener', namespace='/clutch', context=ros_context)
    executor = make_executor(ros_context)
    try:
        executor.add_node(plant)
        executor.add_node(listener)
        for _ in range(5):
            step_once(plant, 1.0)                 # explicit steps: no controller needed
        assert plant.truth_sequence == 0
        got, clocks = [], []
        listener.create_subscription(ActuatorState, 'actuator_state', got.append, MONITOR_QOS)
        listener.create_subscription(Clock, '/clock', clocks.append, MONITOR_QOS)
        deadline = time.monotonic() + 5.0
        while (plant.pub_truth.get_subscription_count() == 0 or
               plant.pub_clock.get_subscription_count() == 0) and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.01)
        sent = []
        for _ in range(5):
            step_once(plant, 1.0)
            sent.append((plant.backend.steps, plant.plant.last.truth.motor_current))
            executor.spin_once(timeout_sec=0.01)
        deadline = time.monotonic() + 2.0
        while len(got) < 5 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.01)
        assert [m.sequence for m in got] == [0, 1, 2, 3, 4]
        # /clock too goes out once someone listens (nodes with use_sim_time, recorders).
        assert [c.clock.nanosec for c in clocks] == [step * 10 ** 6 for step, _ in sent]
        for msg, (step, current) in zip(got, sent):
            assert msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec == step * 10 ** 6
            assert msg.motor_current == current
    finally:
        executor.shutdown()
        listener.destroy_node()
        plant.destroy_node()


def test_controller_interpolates_between_coarse_targets(ros_context):
    sim = [Parameter('use_sim_time', value=True)]
    controller = ControllerNode(context=ros_context, namespace='/clutch',
                                parameter_overrides=sim)
    h = Harness(ros_context, [controller])
    states = []
    h.test.create_subscription(ControllerState, 'controller_state', states.append, MONITOR_QOS)
    targets = h.test.create_publisher(PositionTarget, 'position_target', CONTROL_QOS)
    try:
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline and not (
                targets.get_subscription_count() and h.js.get_subscription_count() and
                h.clock.get_subscription_count() and
                controller.pub_state.get_subscription_count()):
            h.spin(0.01)
        # The supervisor's 10 ms samples of one quintic (an approach that ends at 1.05 s).
        q = Quintic(t0=1.0, duration=0.05, start=-3.0, end=-2.8)
        knots = [1.0 + 0.01 * k for k in range(7)]
        for t in knots:
            p, v, a = q.sample(t)
            msg = PositionTarget(position=p, velocity=v, acceleration=a)
            msg.header.stamp = sec_to_stamp(t)
            targets.publish(msg)
            h.spin(0.005)
        assert len(controller.targets.targets) == len(knots)
        samples = [1.0 + 0.001 * k for k in range(1, 61)]
        for t in samples:
            h.advance(t, position=q.sample(t)[0])
        h.spin(0.05)
        got = {round(s.header.stamp.sec + s.header.stamp.nanosec * 1e-9, 6): s.reference
               for s in states}
        assert len(got) >= 50
        for t, reference in got.items():
            assert reference == pytest.approx(q.sample(t)[0], abs=1e-9), t
    finally:
        h.close()


def test_lockstep_supervisor_covers_the_next_sample_even_after_missing_one(ros_context):
    # Targets go out once per 10 ms cycle. A sample the supervisor never saw (lost
    # across processes) must not leave the controller without a target for the
    # next sample: in lockstep it would wait for ever.
    lockstep = [Parameter('lockstep', value=True), Parameter('use_sim_time', value=True)]
    supervisor = SupervisorNode(context=ros_context, namespace='/clutch',
                                parameter_overrides=lockstep)
    h = Harness(ros_context, [supervisor])
    sent = []                           # (time of the last sample sent, target stamp)
    last_sample = [None]
    h.test.create_subscription(
        PositionTarget, 'position_target',
        lambda m: sent.append((last_sample[0], m.header.stamp.sec +
                               m.header.stamp.nanosec * 1e-9)), MONITOR_QOS)
    try:
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline and not (
                h.js.get_subscription_count() and h.dt.get_subscription_count() and
                supervisor.pub_target.get_subscription_count()):
            h.spin(0.01)
        missing = {0.010, 0.011, 0.025}
        for k in range(0, 41):
            t = round(1.0 + 0.001 * k, 6)
            last_sample[0] = t
            if round(t - 1.0, 6) in missing:
                continue                # neither joint_states nor drivetrain_state arrive
            h.advance(t)
        h.spin(0.05)
        handled = [round(1.0 + 0.001 * k, 6) for k in range(41)
                   if round(0.001 * k, 6) not in missing]
        assert supervisor.samples == len(handled)
        for s in handled:
            newest = max(stamp for sample, stamp in sent if sample is not None and sample <= s)
            assert newest >= s + 0.001 - 1e-9, (s, newest)
        stamps = sorted({stamp for _, stamp in sent})
        assert len(stamps) <= 7             # one per 10 ms cycle (and sample 0), not per sample
    finally:
        h.close()


def test_controller_target_book_replaces_resends_and_holds_at_the_ends(ros_context):
    controller = ControllerNode(context=ros_context, namespace='/clutch')
    try:
        def target(t, p, motor_off=False):
            msg = PositionTarget(position=p, velocity=0.0, acceleration=0.0,
                                 motor_off=motor_off)
            msg.header.stamp = sec_to_stamp(t)
            controller._on_target(msg)

        target(1.02, 2.0)
        target(1.00, 0.0)                   # out of order
        for _ in range(40):                 # resent again and again: one entry
            target(1.01, 1.0)
        assert sorted(t for t, _, _ in controller.targets.targets) == [1.00, 1.01, 1.02]
        assert controller._target_at(0.5)[1] == (0.0, 0.0, 0.0)     # before all: the first
        assert controller._target_at(1.01)[1] == (1.0, 0.0, 0.0)    # at a stamp: that one
        assert controller._target_at(3.0)[1] == (2.0, 0.0, 0.0)     # after all: the newest
        p, v, a = controller._target_at(1.005)[1]
        assert 0.0 < p < 1.0 and v > 0.0   # between: the quintic through both samples
        target(1.03, 2.0, motor_off=True)
        assert controller._target_at(1.025)[2] is True   # motor_off if either side says so
        assert controller._target_at(1.015)[2] is False
    finally:
        controller.destroy_node()


def test_controller_after_shutdown_repeats_only_zero_volts(ros_context):
    controller = ControllerNode(context=ros_context, namespace='/clutch',
                                parameter_overrides=[Parameter('lockstep', value=True)])
    try:
        controller.measurement = (1.0, 0.0, 0.0, 10 ** 9)
        controller._update(1.0, 10 ** 9, (1.0, (0.5, 0.0, 0.0), False))
        v, state = controller.last_msgs
        assert v.data != 0.0 and state.voltage == v.data
        controller.on_shutdown()
        # A lockstep resend of that sample republishes last_msgs: now 0 V.
        assert controller.last_msgs[0].data == 0.0 and controller.last_msgs[1].voltage == 0.0
        controller.measurement = (1.001, 0.0, 0.0, 10 ** 9 + 10 ** 6)
        controller._update(1.001, 10 ** 9 + 10 ** 6, (1.0, (0.5, 0.0, 0.0), False))
        assert controller.last_msgs[0].data == 0.0
        assert controller.ctl.last.fault == 'shutting down'
    finally:
        controller.destroy_node()
