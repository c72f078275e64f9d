# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The nodes survive what users and a hostile graph send them (in-process, test-driven clock).

Regression tests for the defects of a user's real-time session: a command
sequence that killed the supervisor, stamps in the future and at the end of
the int32 range, finite but extreme sensor values, exceptions inside a
callback (the guard), a second commander on the motor, the node's own stall
against a silent sensor.
"""

import math
import time

from clutch_actuator.core.supervisor import Fault, State
from clutch_actuator.nodes.controller import ControllerNode
from clutch_actuator.nodes.guard import SAFE_STATE_QOS
from clutch_actuator.nodes.supervisor import SupervisorNode
from clutch_actuator_interfaces.msg import EngagementCommand, SafeState
from diagnostic_msgs.msg import DiagnosticArray
from graph_helpers import Harness
import pytest
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

pytestmark = pytest.mark.ros

SIM = [Parameter('use_sim_time', value=True)]


def make_harness(context, supervisor=(), controller=()):
    nodes = [ControllerNode(context=context, namespace='/clutch',
                            parameter_overrides=SIM + list(controller)),
             SupervisorNode(context=context, namespace='/clutch',
                            parameter_overrides=SIM + list(supervisor))]
    h = Harness(context, nodes)
    h.wait_matched()
    return h


@pytest.fixture
def harness(ros_context):
    h = make_harness(ros_context)
    try:
        yield h
    finally:
        h.close()


def run(h, t, samples, **kwargs):
    for _ in range(samples):
        t += 0.001
        h.advance(t, **kwargs)
    return t


def command(h, code, torque=0.0, engage_time=0.0):
    msg = EngagementCommand()
    msg.command, msg.target_torque, msg.engage_time = code, float(torque), float(engage_time)
    h.cmd.publish(msg)


def answer(h, count):
    """Return the status that answered the command numbered ``count`` (the first), or None."""
    replies = [m for _, m in h.statuses if m.command_count == count]
    return replies[0] if replies else None


@pytest.mark.parametrize('sequence', [
    [(EngagementCommand.HOLD, 0.0, False), (EngagementCommand.RESET, 0.0, True)],
    [(EngagementCommand.LAUNCH, 1e6, False), (EngagementCommand.LAUNCH, 80.0, True)],
    [(EngagementCommand.RESET, 0.0, True), (EngagementCommand.HOLD, 0.0, False),
     (EngagementCommand.DISENGAGE, 0.0, True), (EngagementCommand.HOLD, 0.0, False),
     (EngagementCommand.LAUNCH, 0.0, True)],
], ids=['hold-reset', 'torque1e6-torque80', 'alternating'])
def test_rejected_then_accepted_commands_keep_the_supervisor_running(harness, sequence):
    h = harness
    sup = h.nodes[1]
    t = run(h, 1.0, 20)
    count = sup.sup.command_count
    for code, torque, accepted in sequence:
        command(h, code, torque)
        t = run(h, t, 15)
        count += 1
        reply = answer(h, count)
        assert reply is not None, f'command {code} was not answered'
        assert reply.command_accepted is accepted, reply.detail
    assert sup.callback_exceptions == 0, sup.last_exception


def test_fault_then_rejected_command_then_reset_is_the_recovery_path(harness):
    h = harness
    sup = h.nodes[1]
    t = run(h, 1.0, 20)
    t = run(h, t, 150, sensors=False)          # joint_states stop: FAULT STALE_SENSORS
    assert sup.sup.state == State.FAULT and sup.sup.fault == Fault.STALE_SENSORS
    count = sup.sup.command_count
    command(h, EngagementCommand.LAUNCH)        # rejected: a fault is latched
    t = run(h, t, 15)
    assert answer(h, count + 1).command_accepted is False
    assert 'RESET' in answer(h, count + 1).detail
    assert 'FAULT STALE_SENSORS: joint_states' in answer(h, count + 1).detail   # which fault
    command(h, EngagementCommand.RESET)
    t = run(h, t, 15)
    assert answer(h, count + 2).command_accepted is True
    assert sup.sup.state == State.RELEASING
    assert sup.callback_exceptions == 0, sup.last_exception


def _joint_states(h, stamp_sec, stamp_nanosec, position=-3.0, velocity=0.0):
    js = JointState()
    js.header.stamp.sec, js.header.stamp.nanosec = stamp_sec, stamp_nanosec
    js.name, js.position, js.velocity, js.effort = ['motor'], [position], [velocity], [0.0]
    h.js.publish(js)


@pytest.mark.parametrize('sec,nanosec', [(3601, 0), (2 ** 31 - 1, 999999999), (-2 ** 31, 0),
                                         (0, 1)])
def test_untrusted_sensor_stamps_are_rejected_and_never_move_the_time(harness, sec, nanosec):
    h = harness
    sup = h.nodes[1]
    t = run(h, 1.0, 20)
    before, samples = sup.sup.time, sup.samples
    for _ in range(5):
        _joint_states(h, sec, nanosec)
        h.spin(0.004)
    # Best effort, depth 1: some may be overwritten before they are taken; none is used.
    assert sup.rejected_stamps['joint_states'] >= 1 and sup.samples == samples
    assert sup.sup.time <= before + 0.01
    assert sup.callback_exceptions == 0 and h.nodes[0].callback_exceptions == 0
    # The supervisor still follows the clock: a launch starts now, not an hour ahead.
    command(h, EngagementCommand.LAUNCH)
    t = run(h, t, 30)
    assert sup.sup.state == State.APPROACH
    assert sup.sup.plan.trajectory.t0 == pytest.approx(t - 0.03, abs=0.01)


def test_a_command_stamped_far_ahead_is_rejected_with_the_reason(harness):
    h = harness
    sup = h.nodes[1]
    t = run(h, 1.0, 20)
    msg = EngagementCommand(command=EngagementCommand.LAUNCH)
    msg.header.stamp.sec = 2 ** 31 - 1
    count = sup.sup.command_count
    h.cmd.publish(msg)
    run(h, t, 15)
    reply = answer(h, count + 1)
    assert reply is not None and reply.command_accepted is False
    assert 'max_command_lead' in reply.detail
    assert not sup.pending and sup.sup.state == State.DISENGAGED


@pytest.mark.parametrize('position,velocity', [(-1e308, 1e308), (1e308, -1e308),
                                               (-3.0, 1e300), (-3.0, -1e300), (5e-324, 1e308)])
def test_extreme_finite_sensor_values_never_give_an_unsafe_voltage(harness, position, velocity):
    h = harness
    ctl = h.nodes[0]
    t = run(h, 1.0, 20)
    for _ in range(10):
        t += 0.001
        h.now = t
        _joint_states(h, *divmod(round(t * 1e9), 10 ** 9), position=position, velocity=velocity)
        h.spin(0.004)
    t = run(h, t, 80)                           # sane again
    volts = [v for _, v in h.voltages]
    assert volts and all(math.isfinite(v) and abs(v) <= 12.0 for v in volts)
    assert ctl.callback_exceptions == 0, ctl.last_exception
    # The law's state recovered: integral and filter are finite, the output tracks again.
    assert math.isfinite(ctl.ctl.integral)
    assert ctl.ctl.velocity is None or math.isfinite(ctl.ctl.velocity)
    assert ctl.last_fault == ''


def test_an_exception_in_a_callback_gives_zero_volts_and_a_fault_naming_the_node(harness):
    h = harness
    ctl, sup = h.nodes
    diagnostics = []
    h.test.create_subscription(DiagnosticArray, '/diagnostics', diagnostics.append, 10)
    t = run(h, 1.0, 20)
    command(h, EngagementCommand.LAUNCH)
    t = run(h, t, 50)
    assert sup.sup.state == State.APPROACH
    real_step = ctl.ctl.step

    def broken(*args):
        raise RuntimeError('injected failure')
    ctl.ctl.step = broken
    mark = len(h.voltages)
    t = run(h, t, 10)
    broken_end = len(h.voltages)        # all received so far were published while broken
    ctl.ctl.step = real_step
    t = run(h, t, 30)
    # Best effort, depth 1: on a loaded machine a sample may be overwritten before the
    # controller takes it, so between 1 and 10 of the 10 samples raised.
    assert 1 <= ctl.callback_exceptions <= 10
    assert 'injected failure' in ctl.last_exception
    window = h.voltages[mark:broken_end]
    assert window and all(v == 0.0 for _, v in window)
    # The supervisor learnt it on safe_state, not as silent sensors.
    assert sup.sup.state == State.FAULT and sup.sup.fault == Fault.EXTERNAL
    assert '/clutch/controller: INTERNAL' in sup.sup.detail
    deadline = time.monotonic() + 10.0        # 1 Hz diagnostics; ends as soon as seen
    while time.monotonic() < deadline and not any(
            s.name.startswith('controller') and s.level == b'\x02' and
            'callback exceptions' in s.message for a in diagnostics for s in a.status):
        h.spin(0.05)
    assert any('callback exceptions' in s.message for a in diagnostics for s in a.status
               if s.name.startswith('controller'))


def test_an_exception_in_the_supervisor_latches_fault_internal(harness):
    h = harness
    sup = h.nodes[1]
    t = run(h, 1.0, 20)

    def broken(*args, **kwargs):
        raise ZeroDivisionError('injected')
    real = sup.sup.step
    sup.sup.step = broken
    t = run(h, t, 3)
    sup.sup.step = real
    run(h, t, 10)
    assert sup.callback_exceptions >= 1
    assert sup.sup.state == State.FAULT and sup.sup.fault == Fault.INTERNAL
    assert 'ZeroDivisionError' in sup.sup.detail


def test_handle_exceptions_false_lets_the_exception_stop_the_process(ros_context):
    h = make_harness(ros_context, controller=[Parameter('handle_exceptions', value=False)])
    try:
        t = run(h, 1.0, 5)

        def broken(*args):
            raise RuntimeError('injected failure')
        h.nodes[0].ctl.step = broken
        with pytest.raises(RuntimeError, match='injected failure'):
            run(h, t, 5)
    finally:
        h.close()


def test_a_safe_state_from_another_node_latches_fault_external(harness):
    h = harness
    sup = h.nodes[1]
    pub = h.test.create_publisher(SafeState, 'safe_state', SAFE_STATE_QOS)
    deadline = time.monotonic() + 5.0
    while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
        h.spin(0.01)
    t = run(h, 1.0, 20)
    pub.publish(SafeState(node='/clutch/can_bridge', reason='no valid encoder frame', count=1))
    run(h, t, 10)
    assert sup.sup.state == State.FAULT and sup.sup.fault == Fault.EXTERNAL
    assert sup.sup.detail == 'FAULT EXTERNAL: /clutch/can_bridge: no valid encoder frame'


def test_the_sensors_source_names_the_cause_of_stale_sensors_reported_late(harness):
    # The actuator's report reaches the supervisor after its own watchdog latched
    # STALE_SENSORS (a loaded machine): the fault takes the actuator's reason.
    h = harness
    sup = h.nodes[1]
    pub = h.test.create_publisher(SafeState, 'safe_state', SAFE_STATE_QOS)
    deadline = time.monotonic() + 5.0
    while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
        h.spin(0.01)
    t = run(h, 1.0, 20)
    command(h, EngagementCommand.LAUNCH)
    t = run(h, t, 20)
    t = run(h, t, 120, sensors=False)              # sensor_timeout is 0.1 s
    assert sup.sup.fault == Fault.STALE_SENSORS
    # harness is the node that publishes joint_states here, as can_bridge is in the graph
    source = h.test.get_fully_qualified_name()
    pub.publish(SafeState(node='/clutch/other', reason='unrelated', count=1))
    run(h, t, 5, sensors=False)
    assert sup.sup.fault == Fault.STALE_SENSORS        # not the sensors' source
    pub.publish(SafeState(node=source, reason='no valid encoder frame for 0.1 s', count=1))
    deadline = time.monotonic() + 5.0
    while sup.sup.fault != Fault.EXTERNAL and time.monotonic() < deadline:
        h.spin(0.01)
    assert sup.sup.state == State.FAULT and sup.sup.fault == Fault.EXTERNAL
    assert sup.sup.detail.startswith(f'FAULT EXTERNAL: {source}: no valid encoder frame for '
                                     '0.1 s; latched first as STALE_SENSORS: joint_states')
    deadline = time.monotonic() + 5.0
    while not (h.statuses and h.statuses[-1][1].fault_code == Fault.EXTERNAL) and \
            time.monotonic() < deadline:
        h.spin(0.01)
    assert h.statuses[-1][1].detail == sup.sup.detail        # what the user reads


def test_a_reset_gives_the_sensors_the_timeout_to_come_back(harness):
    # deactivate / activate of the bridge, then RESET at once: its samples resume after it
    h = harness
    sup = h.nodes[1]
    t = run(h, 1.0, 20)
    t = run(h, t, 120, sensors=False)
    assert sup.sup.fault == Fault.STALE_SENSORS
    t = run(h, t, 1000, sensors=False)          # a second without sensors
    command(h, EngagementCommand.RESET)
    t = run(h, t, 5, sensors=False)
    assert sup.sup.state == State.RELEASING, sup.sup.detail
    t = run(h, t, 50, sensors=False)            # half the sensor timeout, still none
    assert sup.sup.state == State.RELEASING, sup.sup.detail
    t = run(h, t, 1100)                         # back: the release ends at home
    assert sup.sup.state == State.DISENGAGED, sup.sup.detail
    run(h, t, 150, sensors=False)               # and away again: stale again
    assert sup.sup.fault == Fault.STALE_SENSORS


def test_a_second_controller_makes_both_refuse_to_drive(ros_context):
    h = make_harness(ros_context)
    second = ControllerNode('controller_2', context=ros_context, namespace='/clutch',
                            parameter_overrides=SIM)
    h.executor.add_node(second)
    h.nodes.append(second)
    try:
        t = run(h, 1.0, 20)
        command(h, EngagementCommand.LAUNCH)
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline and not (h.nodes[0].writer_conflicts and
                                                   second.writer_conflicts):
            t = run(h, t, 5)
        assert h.nodes[0].writer_conflicts and second.writer_conflicts
        mark = len(h.voltages)
        t = run(h, t, 50)
        assert h.voltages[mark:] and all(v == 0.0 for _, v in h.voltages[mark:])
        assert 'another writer on /clutch/motor_voltage' in h.nodes[0].last_fault
    finally:
        h.close()


def test_the_supervisors_own_stall_is_not_a_silent_sensor(harness):
    h = harness
    sup = h.nodes[1]
    t = run(h, 1.0, 30)
    # The whole process stops for 0.3 s (clock jumps, the watchdog fires late)
    # and the samples queued meanwhile arrive after it: no FAULT.
    t += 0.3
    h.now = t
    h.advance(t, sensors=False)
    t = run(h, t, 30)
    assert sup.sup.state == State.DISENGAGED, sup.sup.detail
    assert sup.silence.own_stalls >= 1
    # A timely watchdog that sees no sample for the timeout: FAULT with the true reason.
    t = run(h, t, 150, sensors=False)
    assert sup.sup.state == State.FAULT and sup.sup.fault == Fault.STALE_SENSORS
    assert 'joint_states' in sup.sup.detail


def test_a_command_stamped_now_is_carried_out_while_the_sensors_are_silent(harness):
    # engage stamps its commands with the clock's now; after the plant died the
    # last sample is old, and a RESET must still be carried out at once.
    h = harness
    sup = h.nodes[1]
    t = run(h, 1.0, 20)
    t = run(h, t, 150, sensors=False)
    assert sup.sup.state == State.FAULT
    count = sup.sup.command_count
    msg = EngagementCommand(command=EngagementCommand.RESET)
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(round(t * 1e9), 10 ** 9)
    h.cmd.publish(msg)
    t = run(h, t, 10, sensors=False)
    reply = answer(h, count + 1)
    assert reply is not None and reply.command_accepted, 'RESET not carried out'
    assert reply.state == State.RELEASING and not sup.pending
    # The sensors stay silent: the fault comes back (sensor_timeout after the RESET),
    # with its true reason.
    t = run(h, t, 150, sensors=False)
    assert sup.sup.state == State.FAULT and sup.sup.fault == Fault.STALE_SENSORS
    t = run(h, t, 20)                           # the plant is back
    command(h, EngagementCommand.RESET)
    run(h, t, 20)
    assert answer(h, count + 2).command_accepted
    assert sup.sup.state == State.RELEASING


def test_a_second_supervisor_is_a_fault_with_the_true_reason(ros_context):
    h = make_harness(ros_context)
    try:
        t = run(h, 1.0, 20)
        command(h, EngagementCommand.LAUNCH)
        t = run(h, t, 20)
        sup = h.nodes[1]
        assert sup.sup.state == State.APPROACH
        second = SupervisorNode('supervisor_2', context=ros_context, namespace='/clutch',
                                parameter_overrides=SIM)
        h.executor.add_node(second)
        h.nodes.append(second)
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline and sup.sup.state != State.FAULT:
            t = run(h, t, 5)
        assert sup.sup.fault == Fault.EXTERNAL
        assert 'another writer on /clutch/engagement_status' in sup.sup.detail
        count = sup.sup.command_count
        command(h, EngagementCommand.LAUNCH)
        run(h, t, 10)
        reply = answer(h, count + 1)
        assert reply is not None and not reply.command_accepted
        assert 'only DISENGAGE and RESET' in reply.detail
    finally:
        h.close()


def test_watchdog_updates_while_idle_are_not_overruns(harness):
    h = harness
    ctl = h.nodes[0]
    t = run(h, 1.0, 30)
    before = dict(ctl.stats)
    t = run(h, t, 100, sensors=False)           # no plant: the watchdog updates alone
    assert ctl.stats['updates'] - before['updates'] >= 10
    assert ctl.stats['sample_updates'] == before['sample_updates']
    assert ctl.stats['overruns'] == before['overruns'], ctl.stats
    run(h, t, 2)                                # the first sample after the gap
    assert ctl.stats['overruns'] == before['overruns'], ctl.stats


def test_emulator_faults_are_described_in_words():
    from clutch_actuator.can.emulator import EmulatorFaults
    from clutch_actuator.nodes.amplifier_emulator import describe_faults
    assert describe_faults(EmulatorFaults()) == 'none'
    assert describe_faults(EmulatorFaults(silent=True, drop_every=3)) == \
        'drop_every=3, silent=True'


def test_garbage_on_every_input_kills_nothing_and_never_gives_an_unsafe_voltage(harness):
    import random
    from clutch_actuator_interfaces.msg import PositionTarget
    from clutch_actuator.nodes.common import CONTROL_QOS
    h = harness
    targets = h.test.create_publisher(PositionTarget, 'position_target', CONTROL_QOS)
    values = [math.nan, math.inf, -math.inf, 1e308, -1e308, 5e-324, -0.0, 3.0]
    stamps = [(0, 0), (2 ** 31 - 1, 999999999), (-2 ** 31, 0), (1, 2 ** 32 - 1)]
    rnd = random.Random(7)
    for i in range(300):
        m = JointState()
        m.name = rnd.choice([[], ['motor'], ['motor', 'motor'], ['input_shaft'],
                             ['input_shaft', 'output_shaft', 'inertia_disk'], ['x'] * 50])
        n = rnd.randrange(0, len(m.name) + 2)
        m.position = [rnd.choice(values) for _ in range(n)]
        m.velocity = [rnd.choice(values) for _ in range(rnd.randrange(0, n + 1))]
        m.effort = [rnd.choice(values) for _ in range(rnd.randrange(0, n + 1))]
        m.header.stamp.sec, m.header.stamp.nanosec = rnd.choice(stamps)
        (h.js if i % 2 else h.dt).publish(m)
        p = PositionTarget(position=rnd.choice(values), velocity=rnd.choice(values),
                           acceleration=rnd.choice(values), motor_off=rnd.random() < 0.3)
        p.header.stamp.sec, p.header.stamp.nanosec = rnd.choice(stamps)
        targets.publish(p)
        if i % 10 == 0:
            c = EngagementCommand(command=rnd.choice([0, 1, 2, 3, 4, 255]),
                                  target_torque=rnd.choice(values),
                                  engage_time=rnd.choice(values))
            c.header.stamp.sec, c.header.stamp.nanosec = rnd.choice(stamps)
            h.cmd.publish(c)
        h.spin(0.002)
    h.spin(0.2)
    for node in h.nodes:
        assert node.callback_exceptions == 0, node.last_exception
    assert h.voltages and all(math.isfinite(v) and abs(v) <= 12.0 for _, v in h.voltages)
