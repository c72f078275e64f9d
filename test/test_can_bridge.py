# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""The can_bridge lifecycle node and amplifier_emulator, over python-can's virtual bus."""

import math
import random
import uuid

import can
from can_helpers import commands, drain
from clutch_actuator.can.emulator import AmplifierEmulator, COMMAND, error_frame
from clutch_actuator.can.protocol import Protocol, Sender, wrap_count
from clutch_actuator.nodes.can_bridge import CanBridgeNode
from clutch_actuator.scenarios import run_scenario
import pytest
from rclpy.lifecycle import TransitionCallbackReturn
from rclpy.parameter import Parameter
from std_msgs.msg import Float64

DT = 1e-3


def virtual_bus(channel):
    """Open a virtual bus on ``channel``."""
    return can.Bus(interface='virtual', channel=channel)


def bridge_node(context, channel, **params):
    """Create a bridge driven by the test (no autostart) on a virtual channel."""
    overrides = [Parameter('autostart', value=False),
                 Parameter('can.interface', value=params.pop('interface', 'virtual')),
                 Parameter('can.channel', value=channel)]
    overrides += [Parameter(name, value=value) for name, value in params.items()]
    return CanBridgeNode(context=context, parameter_overrides=overrides)


def test_launch_over_can_matches_plant_sim():
    """Controller -> bridge -> emulator -> bridge -> supervisor engages like plant_sim."""
    sim, _, _ = run_scenario('launch', wall_timeout=60.0)
    over_can, _, statuses = run_scenario('launch', wall_timeout=60.0, backend='can')
    assert over_can['final_state'] == 'ENGAGED', statuses[-3:]
    for key in ('kiss_time_s', 'sync_time_s'):
        assert sim[key] is not None and over_can[key] is not None, key
        assert abs(over_can[key] - sim[key]) <= 0.05 * sim[key], (key, sim[key], over_can[key])


def test_deactivate_sends_zero_volt_disable_frame(ros_context):
    """Lifecycle: activate enables, deactivate puts 0 V with enable = 0 on the bus."""
    channel = f'bridge-life-{uuid.uuid4()}'
    monitor = virtual_bus(channel)
    node = None
    try:
        node = bridge_node(ros_context, channel)
        assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
        assert node.trigger_activate() == TransitionCallbackReturn.SUCCESS
        msg = Float64()
        msg.data = 4.0
        node._on_voltage(msg)
        sent = commands(node.backend.protocol, drain(monitor))
        assert sent[-1]['enable'] and sent[-1]['voltage'] == pytest.approx(4.0)
        assert node.trigger_deactivate() == TransitionCallbackReturn.SUCCESS
        last = commands(node.backend.protocol, drain(monitor))[-1]
        assert last['voltage'] == 0.0 and not last['enable']
        assert node.trigger_cleanup() == TransitionCallbackReturn.SUCCESS
        assert node.backend.bus is None
    finally:
        if node is not None:
            node.destroy_node()
        monitor.shutdown()


def test_receive_timeout_gives_zero_volt_and_fault(ros_context):
    """Emulator fault 'silent': 0 V, disabled and FAULT within 2x receive_timeout (made-up t)."""
    channel = f'bridge-timeout-{uuid.uuid4()}'
    device_bus, monitor = virtual_bus(channel), virtual_bus(channel)
    node = None
    timeout = 0.02
    try:
        node = bridge_node(ros_context, channel, receive_timeout=timeout)
        clock = {'t': 0.0}
        node.time_source = lambda: clock['t']
        emu = AmplifierEmulator(node.params, node.backend.protocol or Protocol())
        assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
        assert node.trigger_activate() == TransitionCallbackReturn.SUCCESS
        silenced_at = None
        for k in range(200):
            clock['t'] = k * DT
            if k == 50:
                emu.set_faults(silent=True)
                silenced_at = clock['t']
            emu.run_on_bus(device_bus, clock['t'], DT)
            node.poll()
            if node.fault:
                break
        assert node.fault and 'encoder' in node.fault
        assert clock['t'] - silenced_at <= 2 * timeout
        last = commands(node.backend.protocol, drain(monitor))[-1]
        assert last['voltage'] == 0.0 and not last['enable']
        # Latched: frames again do not clear it, deactivate / activate does.
        emu.set_faults(silent=False)
        for k in range(200, 210):
            clock['t'] = k * DT
            emu.run_on_bus(device_bus, clock['t'], DT)
            node.poll()
        assert node.fault
        node.trigger_deactivate()
        node.trigger_activate()
        assert not node.fault
    finally:
        if node is not None:
            node.destroy_node()
        device_bus.shutdown()
        monitor.shutdown()


def malformed_frames(protocol, rng, count):
    """Yield ``count`` seeded random or malformed frames of every kind."""
    ids = [protocol.frame_id(n) for n in protocol.names]
    senders = {n: Sender(protocol, n) for n in ('encoder', 'amplifier_status')}
    for k in range(count):
        kind = k % 7
        if kind == 0:       # wrong DLC on a known id
            yield can.Message(arbitration_id=rng.choice(ids), is_extended_id=False,
                              data=bytes(rng.randrange(256) for _ in range(rng.randrange(8))))
        elif kind == 1:     # unknown id
            yield can.Message(arbitration_id=rng.randrange(0x7FF), is_extended_id=False,
                              data=bytes(8))
        elif kind == 2:     # random payload: bad checksum or out of range
            yield can.Message(arbitration_id=rng.choice(ids), is_extended_id=False,
                              data=bytes(rng.randrange(256) for _ in range(8)))
        elif kind == 3:     # a valid encoder frame, then the same again (repeated counter)
            msg = senders['encoder'].message({'count': wrap_count(rng.randrange(-2 ** 33,
                                                                                2 ** 33))})
            yield msg
            yield msg
        elif kind == 4:
            yield error_frame()
        elif kind == 5:     # counts around the wrap
            yield senders['encoder'].message({'count': (2 ** 32 - 3 + k) % 2 ** 32})
        else:
            yield senders['amplifier_status'].message(
                {'current': rng.uniform(-100, 100), 'supply_voltage': rng.uniform(0, 80),
                 'enabled': 1, 'over_current': 0, 'under_voltage': 0, 'over_temperature': 0,
                 'command_timeout': 0, 'internal_fault': 0})


def test_random_and_malformed_frames_never_crash(ros_context):
    """10,000 seeded bad frames: no exception, every command frame finite and in range."""
    channel = f'bridge-fuzz-{uuid.uuid4()}'
    injector, monitor = virtual_bus(channel), virtual_bus(channel)
    node = None
    try:
        node = bridge_node(ros_context, channel, receive_timeout=10.0)
        clock = {'t': 0.0}
        node.time_source = lambda: clock['t']
        assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
        assert node.trigger_activate() == TransitionCallbackReturn.SUCCESS
        rng = random.Random(6)
        bad = Float64()
        for k, frame in enumerate(malformed_frames(node.backend.protocol, rng, 10000)):
            injector.send(frame, timeout=0.1)
            if k % 10 == 0:
                clock['t'] += DT
                bad.data = rng.choice([math.nan, math.inf, -1e9, 1e9, rng.uniform(-30, 30)])
                node._on_voltage(bad)
                node.poll()
        node.poll()
        assert node.backend.stats['handler_errors'] == 0
        assert sum(node.backend.inbox.total_drops().values()) > 1000
        lo, hi = node.backend.protocol.limits(COMMAND, 'voltage')
        sent = commands(node.backend.protocol, drain(monitor))
        assert sent
        for cmd in sent:
            assert math.isfinite(cmd['voltage']) and lo <= cmd['voltage'] <= hi
            assert abs(cmd['voltage']) <= node.params.motor.supply_voltage
        assert node.stats['invalid_commands'] > 0
    finally:
        if node is not None:
            node.destroy_node()
        injector.shutdown()
        monitor.shutdown()


@pytest.mark.parametrize('params, name', [
    ({'interface': 'no_such_interface'}, 'can.interface'),
    ({'interface': 'udp_multicast'}, 'can.interface'),
    ({'dbc_file': '/nonexistent/clutch.dbc'}, 'dbc_file'),
])
def test_bad_parameters_fail_configure(ros_context, params, name):
    """An unknown interface or a missing DBC: configure FAILURE naming the parameter."""
    node = None
    try:
        node = bridge_node(ros_context, f'bridge-bad-{uuid.uuid4()}', **params)
        assert node.trigger_configure() == TransitionCallbackReturn.FAILURE
        assert name in node.config_error
        assert node.backend.bus is None
    finally:
        if node is not None:
            node.destroy_node()


class Rig:
    """A bridge (no autostart) and an AmplifierEmulator on one virtual channel, made-up time."""

    def __init__(self, context, **params):
        """Create both and activate the bridge."""
        self.channel = f'bridge-rig-{uuid.uuid4()}'
        self.device_bus, self.monitor = virtual_bus(self.channel), virtual_bus(self.channel)
        self.node = bridge_node(context, self.channel, **params)
        self.t = 0.0
        self.node.time_source = lambda: self.t
        assert self.node.trigger_configure() == TransitionCallbackReturn.SUCCESS
        assert self.node.trigger_activate() == TransitionCallbackReturn.SUCCESS
        self.emu = AmplifierEmulator(self.node.params, self.node.backend.protocol)
        self.joints = []
        self.node.pub_js.publish = self.joints.append

    def run(self, samples):
        """Step device and bridge ``samples`` times."""
        for _ in range(samples):
            self.t += DT
            self.emu.run_on_bus(self.device_bus, self.t, DT)
            self.node.poll()

    def close(self):
        """Destroy the node, shut the buses down."""
        self.node.destroy_node()
        self.device_bus.shutdown()
        self.monitor.shutdown()


@pytest.fixture
def rig(ros_context):
    """Provide a :class:`Rig` (receive_timeout 0.02 s, restart_policy reopen)."""
    made = Rig(ros_context, restart_policy='reopen', restart_backoff=0.05)
    try:
        yield made
    finally:
        made.close()


def test_corrupt_checksums_are_dropped_and_time_out(rig):
    """Fault corrupt_checksum: frames dropped as 'checksum', no joint_states, then FAULT."""
    rig.run(10)
    assert len(rig.joints) == 10 and not rig.node.fault
    rig.emu.set_faults(corrupt_checksum=True)
    rig.run(40)
    assert rig.node.backend.inbox.total_drops()['checksum'] >= 5 * 20
    assert len(rig.joints) == 10
    assert 'encoder' in rig.node.fault


def test_frozen_encoder_reads_zero_velocity(rig):
    """Fault freeze_encoder: the position holds and the velocity reads 0."""
    msg = Float64()
    msg.data = 12.0
    rig.node._on_voltage(msg)
    rig.run(50)
    rig.emu.set_faults(freeze_encoder=True)
    rig.run(5)
    last = rig.joints[-1]
    assert last.velocity[0] == 0.0 and last.position[0] == rig.joints[-2].position[0]
    assert not rig.node.fault


def test_error_frames_counted_and_bus_off_reopens(rig):
    """Error frames are counted; bus-off latches FAULT, reopens after the backoff."""
    rig.emu.set_faults(error_frames=2)
    rig.run(5)
    assert rig.node.backend.stats['error_frames'] == 10 and not rig.node.fault
    rig.emu.set_faults(error_frames=0)
    rig.device_bus.send(can.Message(arbitration_id=0x040, is_error_frame=True,
                                    is_extended_id=False, data=bytes(8)), timeout=0.1)
    rig.run(1)
    assert 'bus-off' in rig.node.fault and rig.node.backend.bus is None
    rig.run(100)
    assert rig.node.backend.bus is not None and rig.node.backend.stats['restarts'] == 1
    assert rig.node.fault          # latched until deactivate / activate
    level, message, values = rig.node._diagnose()
    assert message.startswith('FAULT') and values['bus_off'] == 1


def test_dropped_encoder_frames_are_counted_as_lost(rig):
    """Fault drop_every: every other encoder frame missing, counted as lost, no FAULT."""
    msg = Float64()
    msg.data = 6.0
    rig.node._on_voltage(msg)
    rig.run(20)
    published = len(rig.joints)
    rig.emu.set_faults(drop_every=2, frames=('encoder',))
    rig.run(40)
    assert len(rig.joints) - published == 20
    assert rig.node.backend.inbox.receivers['encoder'].lost >= 19
    assert not rig.node.fault
    # The velocity over a gap is the count difference per sample, not per frame.
    last, before = rig.joints[-1], rig.joints[-2]
    step = (last.position[0] - before.position[0]) / (2 * DT)
    assert last.velocity[0] == pytest.approx(step, rel=1e-6)


def test_encoder_offset_shifts_the_published_position(rig):
    """Fault encoder_offset: the published position moves by the offset in counts."""
    rig.run(10)
    home = rig.joints[-1].position[0]
    rig.emu.set_faults(encoder_offset=29)
    rig.run(3)
    assert rig.joints[-1].position[0] - home == pytest.approx(29 / 145.0, abs=1e-9)


def test_delayed_frames_beyond_the_timeout_latch_fault(rig):
    """Fault delay_samples: a 40-sample delay leaves 40 ms without frames -> FAULT."""
    rig.run(10)
    rig.emu.set_faults(delay_samples=40)
    rig.run(30)
    assert 'encoder' in rig.node.fault


def _active_bridge(context, channel, **params):
    node = bridge_node(context, channel, **params)
    clock = {'t': 0.0}
    node.time_source = lambda: clock['t']
    assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
    assert node.trigger_activate() == TransitionCallbackReturn.SUCCESS
    return node, clock


def test_keepalive_gives_zero_volts_once_the_controller_is_silent(ros_context):
    """A controller that stops publishing must not leave its last voltage on the motor."""
    channel = f'bridge-silent-ctl-{uuid.uuid4()}'
    device_bus, monitor = virtual_bus(channel), virtual_bus(channel)
    node = None
    try:
        node, clock = _active_bridge(ros_context, channel, command_timeout=0.02)
        emu = AmplifierEmulator(node.params, node.backend.protocol)
        node._on_voltage(Float64(data=5.0))
        sent = []
        for k in range(1, 60):
            clock['t'] = k * DT
            emu.run_on_bus(device_bus, clock['t'], DT)
            node.poll()
            sent += [(clock['t'], c['voltage'])
                     for c in commands(node.backend.protocol, drain(monitor))]
        assert any(v == pytest.approx(5.0) for t, v in sent if t <= 0.02)
        late = [v for t, v in sent if t > 0.02 + node.cfg['keepalive_period']]
        assert late and all(v == 0.0 for v in late)
        assert node.stats['command_timeouts'] == 1 and not node.fault
    finally:
        if node is not None:
            node.destroy_node()
        device_bus.shutdown()
        monitor.shutdown()


def test_the_bridges_own_stall_is_not_a_silent_device(ros_context):
    """Polls 100 ms late with the frames queued meanwhile: no FAULT; a silent device: FAULT."""
    channel = f'bridge-stall-{uuid.uuid4()}'
    device_bus = virtual_bus(channel)
    node = None
    try:
        node, clock = _active_bridge(ros_context, channel, receive_timeout=0.02)
        emu = AmplifierEmulator(node.params, node.backend.protocol)
        for k in range(1, 30):
            clock['t'] = k * DT
            emu.run_on_bus(device_bus, clock['t'], DT)
            node.poll()
        # The process stalls 100 ms: the device's frames pile up (here: only the
        # newest sample, as an in-process emulator stalled with it would send one).
        clock['t'] += 0.1
        node.poll()
        emu.run_on_bus(device_bus, clock['t'], DT)
        for k in range(1, 20):
            clock['t'] += DT
            emu.run_on_bus(device_bus, clock['t'], DT)
            node.poll()
        assert not node.fault, node.fault
        assert node.silence.own_stalls >= 1
        emu.set_faults(silent=True)
        for k in range(1, 60):
            clock['t'] += DT
            emu.run_on_bus(device_bus, clock['t'], DT)
            node.poll()
        assert node.fault and 'encoder' in node.fault
    finally:
        if node is not None:
            node.destroy_node()
        device_bus.shutdown()
