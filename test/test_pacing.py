# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""SampleClock: a device's own sample clock behind a late timer, on made-up time."""

import random

from clutch_actuator.core.pacing import MAX_CATCH_UP, SampleClock
import pytest

T = 1e-3


def started(max_catch_up=MAX_CATCH_UP):
    clock = SampleClock(T, max_catch_up)
    clock.start(0.0)
    return clock


def test_a_timer_on_time_gets_one_sample_per_call():
    clock = started()
    for k in range(1, 101):
        assert clock.due(k * T) == [pytest.approx(k * T)]
    assert clock.stats['samples'] == 100
    assert clock.stats['late_calls'] == clock.stats['caught_up'] == 0


def test_a_timer_a_little_early_or_late_still_gets_exactly_one():
    clock = started()
    for k, jitter in zip(range(1, 9), (-0.4, 0.4, -0.2, 0.3, 0.0, -0.49, 0.49, 0.1)):
        assert len(clock.due((k + jitter) * T)) == 1
    assert clock.stats['early_calls'] == 0 and clock.stats['late_calls'] == 0


def test_a_call_before_the_next_sample_is_due_gets_none():
    clock = started()
    assert len(clock.due(1.0 * T)) == 1
    assert clock.due(1.3 * T) == []
    assert clock.stats['early_calls'] == 1
    assert len(clock.due(2.0 * T)) == 1


def test_a_late_call_catches_up_every_sample_due_with_its_due_time():
    clock = started()
    clock.due(1 * T)
    times = clock.due(5.2 * T)                  # 3.2 periods late: samples 2 to 5
    assert times == pytest.approx([2 * T, 3 * T, 4 * T, 5 * T])
    assert clock.stats['late_calls'] == 1 and clock.stats['caught_up'] == 3
    assert clock.due(6 * T) == [pytest.approx(6 * T)]      # and on time again after it
    assert clock.next_due == pytest.approx(7 * T)


def test_more_than_max_catch_up_is_an_overrun_skipped_and_re_anchored():
    clock = started(max_catch_up=5)
    clock.due(1 * T)
    times = clock.due(1.0 + 0.3 * T)            # a second late: one sample now
    assert times == [pytest.approx(1.0 + 0.3 * T)]
    assert clock.stats['overruns'] == 1
    assert clock.stats['skipped'] == 998        # samples 2 to 1000 due: one taken now
    # Re-anchored at the overrun: the next sample is one period after it.
    assert clock.next_due == pytest.approx(1.0 + 1.3 * T)
    assert clock.due(1.0 + 1.3 * T) == [pytest.approx(1.0 + 1.3 * T)]
    assert clock.stats['overruns'] == 1


def test_a_jittery_timer_that_skips_periods_still_gives_one_sample_per_period():
    """A timer 0-3 periods late (rcl skips what it missed): samples == elapsed periods."""
    rng = random.Random(11)
    clock = started()
    t = 0.0
    taken = []
    while t < 2.0:
        t += T * rng.choice((1, 1, 1, 1, 2, 3)) + rng.uniform(-0.3, 0.3) * T
        taken += clock.due(t)
    expected = int(t / T + 0.5)
    assert len(taken) == expected
    assert taken == pytest.approx([k * T for k in range(1, expected + 1)])
    assert clock.stats['caught_up'] > 0 and clock.stats['overruns'] == 0


def test_the_first_call_starts_a_clock_not_started():
    clock = SampleClock(T)
    assert not clock.started and clock.next_due is None
    assert clock.due(5.0) == [pytest.approx(5.0)]
    assert clock.started and clock.next_due == pytest.approx(5.0 + T)


def test_diagnostic_values_carry_the_counters():
    clock = started()
    clock.due(3 * T)
    values = clock.diagnostic_values()
    assert values['clock.samples'] == 3 and values['clock.caught_up'] == 2
    assert values['clock.late_calls'] == 1 and values['clock.overruns'] == 0


@pytest.mark.parametrize('period, catch_up', [(0.0, 5), (-1e-3, 5), (float('nan'), 5),
                                              (T, 0), (T, 2.5), (T, True)])
def test_bad_settings_are_refused(period, catch_up):
    with pytest.raises(ValueError):
        SampleClock(period, catch_up)


# --- the devices on their own clock: amplifier_emulator and plant_sim, made-up time ---

@pytest.mark.ros
def test_the_emulator_node_catches_up_the_samples_a_late_timer_missed(ros_context):
    import uuid

    import can
    from clutch_actuator.can.protocol import ENCODER
    from clutch_actuator.nodes.amplifier_emulator import AmplifierEmulatorNode
    from rclpy.parameter import Parameter
    channel = f'catch-up-{uuid.uuid4()}'
    monitor = can.Bus(interface='virtual', channel=channel)
    node = AmplifierEmulatorNode(context=ros_context, parameter_overrides=[
        Parameter('can.channel', value=channel)])
    try:
        clock = {'t': 50.0}
        node._now = lambda: clock['t']
        encoder_id = node.protocol.frame_id(ENCODER)

        def encoders():
            out = []
            while (msg := monitor.recv(timeout=0.0)) is not None:
                if msg.arbitration_id == encoder_id:
                    out.append(node.protocol.decode(msg).alive)
            return out
        node._on_timer()                    # the first callback: one sample
        clock['t'] += T
        node._on_timer()                    # on time: one more
        assert node.sample == 2 and len(encoders()) == 2
        clock['t'] += 3.2 * T               # 3.2 periods late: three samples at once
        node._on_timer()
        assert node.sample == 5
        alive = encoders()
        assert len(alive) == 3 and [(b - a) % 16 for a, b in zip(alive, alive[1:])] == [1, 1]
        clock['t'] += 0.2 * T               # early for the next sample: nothing
        node._on_timer()
        assert node.sample == 5
        clock['t'] += 1.0                   # a second late: an overrun, one sample
        node._on_timer()
        assert node.sample == 6
        values = node._diagnose()[2]
        assert values['clock.caught_up'] == 2 and values['clock.late_calls'] == 1
        assert values['clock.overruns'] == 1 and values['clock.skipped'] > 900
        assert values['clock.early_calls'] == 1
    finally:
        node.destroy_node()
        monitor.shutdown()


@pytest.mark.ros
def test_plant_sim_catches_up_and_stamps_each_sample_with_its_due_time(ros_context):
    import copy

    from clutch_actuator.nodes.plant_sim import PlantSimNode
    from rclpy.lifecycle import TransitionCallbackReturn
    from rclpy.parameter import Parameter
    node = PlantSimNode(context=ros_context, parameter_overrides=[
        Parameter('autostart', value=False)])
    try:
        clock = {'t': 0.0}
        node.time_source = lambda: clock['t']
        joints = []
        node.pub_js.publish = lambda m: joints.append(copy.deepcopy(m))
        assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
        assert node.trigger_activate() == TransitionCallbackReturn.SUCCESS
        clock['t'] = 1.0 * T
        node.poll()
        assert len(joints) == 1
        clock['t'] = 4.4 * T                # the timer came 2.4 periods late
        node.poll()
        assert len(joints) == 4 and node.backend.steps == 4

        def ns(msg):
            return msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec
        # Samples 2, 3 and 4 of one poll, stamped 1 ms apart (their due times).
        assert [ns(b) - ns(a) for a, b in zip(joints[1:], joints[2:])] == \
            [pytest.approx(10 ** 6, abs=2)] * 2
        clock['t'] = 4.45 * T               # early for sample 5: nothing due
        node.poll()
        assert len(joints) == 4
        values = node._diagnose()[2]
        assert values['clock.caught_up'] == 2 and values['clock.samples'] == 4
    finally:
        node.destroy_node()


def test_a_node_process_freezes_its_start_up_heap():
    """What the start built is out of the collector's way; what comes later is not."""
    import gc

    from clutch_actuator.nodes.common import freeze_start_up_heap
    built = [['start-up']]
    try:
        freeze_start_up_heap()
        later = [['later']]
        tracked = gc.get_objects()
        assert not any(o is built for o in tracked) and any(o is later for o in tracked)
    finally:
        gc.unfreeze()


def test_reset_starts_the_clock_again_at_the_next_call():
    clock = started()
    clock.due(5 * T)
    clock.reset()
    assert not clock.started
    assert clock.due(60.0) == [pytest.approx(60.0)]     # no overrun for the time between
    assert clock.stats['overruns'] == 0
