# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
One contract for every actuator backend: the same scenarios and fault cases against each.

As python-can's back2back tests run one suite against every interface, each
case here runs against every :class:`Rig`: the actuator node on the ``sim``
backend, on the ``can`` backend with ``AmplifierEmulator`` on python-can's
virtual bus, and, where the machine has SocketCAN, on a real SocketCAN
channel (``CLUTCH_ACTUATOR_SOCKETCAN=vcan0`` or ``can0`` with nothing else on
it; skipped otherwise). Time is made up: every tick advances 1 ms, steps the
device once and polls the node once, so every case is deterministic.

What a rig may differ in (the CAN device answers a command one sample later
than the simulated amplifier) is waited for, never assumed.
"""

import copy
import math
import os
import uuid

import can
from clutch_actuator.can.emulator import AmplifierEmulator
from clutch_actuator.nodes.can_bridge import CanBridgeNode
from clutch_actuator.nodes.common import DiagnosticsPublisher
from clutch_actuator.nodes.plant_sim import PlantSimNode
from clutch_actuator_interfaces.msg import ControllerState
import pytest
from rclpy.lifecycle import TransitionCallbackReturn
from rclpy.parameter import Parameter
from std_msgs.msg import Float64

DT = 1e-3
SOCKETCAN = os.environ.get('CLUTCH_ACTUATOR_SOCKETCAN', '')


class Rig:
    """An actuator node (no autostart) and its device, stepped together in made-up time."""

    node_class = None

    def __init__(self, context, lockstep=False, **params):
        """Create the node, configure and activate it, capture what it publishes."""
        overrides = [Parameter('autostart', value=False), Parameter('lockstep', value=lockstep)]
        overrides += [Parameter(k, value=v) for k, v in self.node_params().items()]
        overrides += [Parameter(k, value=v) for k, v in params.items()]
        self.lockstep = lockstep
        self.node = self.node_class(context=context, parameter_overrides=overrides)
        self.t = 0.0
        self.node.time_source = lambda: self.t
        self.joints, self.drivetrain = [], []
        # The node rewrites one message per topic: keep copies.
        self.node.pub_js.publish = lambda m: self.joints.append(copy.deepcopy(m))
        self.node.pub_dt.publish = lambda m: self.drivetrain.append(copy.deepcopy(m))
        assert self.node.trigger_configure() == TransitionCallbackReturn.SUCCESS
        self.open_device()
        assert self.node.trigger_activate() == TransitionCallbackReturn.SUCCESS

    def node_params(self):
        """Return the node parameters the rig needs."""
        return {}

    def open_device(self):
        """Create the device side (nothing for a simulated plant)."""

    def step_device(self):
        """Run the device for one sample."""

    def applied(self):
        """Return the voltage [V] the amplifier applied in the latest sample."""
        raise NotImplementedError

    def silence(self):
        """Make the device stop sending samples."""
        raise NotImplementedError

    def tick(self, n=1, voltage=None):
        """Advance ``n`` samples; with ``voltage``, command it before each."""
        for _ in range(n):
            if voltage is not None:
                self.node._on_voltage(Float64(data=float(voltage)))
            self.t += DT
            self.step_device()
            self.node.poll()

    def answer(self, voltage, times=1):
        """Lockstep: answer the newest sample as the controller would (``times`` times)."""
        msg = ControllerState()
        msg.header.stamp = self.joints[-1].header.stamp
        msg.voltage = float(voltage)
        for _ in range(times):
            self.node._on_answer(msg)

    def positions(self):
        """Return the published motor positions [rad]."""
        return [js.position[0] for js in self.joints]

    def close(self):
        """Destroy the node and close the device."""
        self.node.destroy_node()


class SimRig(Rig):
    """The ``sim`` backend: ClutchPlant inside the node."""

    node_class = PlantSimNode

    def applied(self):
        """Return the voltage of the plant's latest step (its ground truth)."""
        return self.node.plant.last.truth.voltage

    def silence(self):
        """Stop the plant: the backend reads nothing any more."""
        self.node.backend.read = lambda now: []


class CanRig(Rig):
    """The ``can`` backend with AmplifierEmulator on a virtual bus of this process."""

    node_class = CanBridgeNode
    interface = 'virtual'

    def node_params(self):
        """Return the bus of the rig."""
        self.channel = f'contract-{uuid.uuid4().hex}'
        return {'can.interface': self.interface, 'can.channel': self.channel}

    def open_device(self):
        """Open the device's bus and create the emulator."""
        self.device_bus = can.Bus(interface=self.interface, channel=self.channel)
        self.emu = AmplifierEmulator(self.node.params, self.node.backend.protocol)
        if self.lockstep:
            self.emu.run_on_bus(self.device_bus, 0.0, DT)   # the frames of sample 0

    def step_device(self):
        """Run the emulator once (lockstep: only once a command frame is waiting)."""
        if self.lockstep and not self._command_waiting():
            return
        self.emu.run_on_bus(self.device_bus, self.t, DT)

    def _command_waiting(self):
        msg = self.device_bus.recv(timeout=0.0)
        if msg is None:
            return False
        self.emu.receive(msg)
        return True

    def applied(self):
        """Return the voltage the emulated amplifier applied."""
        return self.emu.applied_voltage

    def silence(self):
        """Make the device stop sending."""
        self.emu.set_faults(silent=True)

    def close(self):
        """Destroy the node, then close the device's bus."""
        super().close()
        self.device_bus.shutdown()


class SocketCanRig(CanRig):
    """The ``can`` backend on a real SocketCAN channel (``CLUTCH_ACTUATOR_SOCKETCAN``)."""

    interface = 'socketcan'

    def node_params(self):
        """Return the SocketCAN channel of the environment."""
        self.channel = SOCKETCAN
        return {'can.interface': 'socketcan', 'can.channel': SOCKETCAN}


RIGS = [pytest.param(SimRig, id='sim'), pytest.param(CanRig, id='can-virtual'),
        pytest.param(SocketCanRig, id='can-socketcan', marks=pytest.mark.skipif(
            not SOCKETCAN, reason='CLUTCH_ACTUATOR_SOCKETCAN names no SocketCAN channel'))]


@pytest.fixture(params=RIGS)
def make_rig(request, ros_context):
    """Return a factory of rigs of the parametrized kind; close them afterwards."""
    made = []

    def make(**params):
        rig = request.param(ros_context, **params)
        made.append(rig)
        return rig
    yield make
    for rig in made:
        rig.close()


def settle(rig, predicate, voltage=None, limit=5):
    """Tick until ``predicate()`` holds, at most ``limit`` samples; return the ticks used."""
    for k in range(limit + 1):
        if predicate():
            return k
        rig.tick(voltage=voltage)
    raise AssertionError(f'not within {limit} samples')


def test_samples_flow_from_rest(make_rig):
    rig = make_rig()
    rig.tick(20)
    assert len(rig.joints) >= 19
    # The shaft sensors' frames may follow the first encoder frame by a sample.
    assert len(rig.joints) - 1 <= len(rig.drivetrain) <= len(rig.joints)
    start = rig.node.params.simulation.initial_motor_position
    resolution = rig.node.params.sensors.encoder_resolution
    assert all(abs(p - start) <= 1.0 / resolution + 1e-12 for p in rig.positions())
    assert all(js.velocity[0] == 0.0 for js in rig.joints[1:])
    # The simulated plant also gives the ECU's engine torque (joint 'engine', last); the
    # rig's CAN protocol has no such signal, so the joint is left out there.
    engine = ['engine'] if isinstance(rig, SimRig) else []
    assert rig.node.has_engine is bool(engine)
    assert [dt.name for dt in rig.drivetrain[:1]] == [['input_shaft', 'output_shaft',
                                                       'inertia_disk'] + engine]
    if engine:
        last = rig.drivetrain[-1]
        assert last.velocity[3] == last.velocity[0]             # the input-shaft speed
        assert last.effort[3] == rig.node.plant.last.sensed.engine_torque
        assert math.isfinite(last.effort[3])
    assert rig.applied() == 0.0 and not rig.node.fault


def test_a_voltage_turns_the_motor_its_way_and_draws_current(make_rig):
    rig = make_rig()
    rig.tick(5)
    rig.tick(100, voltage=3.0)
    assert rig.applied() == pytest.approx(3.0, abs=0.025)
    assert rig.positions()[-1] > rig.positions()[0] + 0.05
    assert rig.joints[-1].velocity[0] > 0.0
    efforts = [js.effort[0] for js in rig.joints[-100:]]
    assert max(efforts) > 0.0


@pytest.mark.parametrize('bad', [math.nan, math.inf, -math.inf, 1e6, -13.0])
def test_a_bad_command_gives_zero_volt_and_is_counted(make_rig, bad):
    rig = make_rig()
    rig.tick(50, voltage=3.0)
    rig.node._on_voltage(Float64(data=bad))
    settle(rig, lambda: rig.applied() == 0.0)
    assert rig.node.stats['invalid_commands'] == 1 and not rig.node.fault


def test_a_silent_controller_gets_zero_volt_after_command_timeout(make_rig):
    rig = make_rig(command_timeout=0.02)
    rig.tick(30, voltage=3.0)
    sent_at = rig.t
    rig.tick(15)
    assert rig.applied() == pytest.approx(3.0, abs=0.025)        # still fresh
    used = settle(rig, lambda: rig.applied() == 0.0, limit=15)
    assert rig.t - sent_at <= 0.02 + 3 * DT and used > 0
    assert rig.node.stats['command_timeouts'] == 1 and not rig.node.fault
    level, message, _ = rig.node._diagnose()
    assert level == DiagnosticsPublisher.WARN
    assert message.startswith('no motor_voltage for') and 'command_timeout 0.02 s' in message
    rig.tick(5, voltage=3.0)                    # commands again: fresh, no warning
    level, message, _ = rig.node._diagnose()
    assert 'motor_voltage' not in message


def test_the_safe_state_holds_zero_volt_until_deactivate_activate(make_rig):
    rig = make_rig()
    rig.tick(30, voltage=3.0)
    rig.node.enter_safe_state('contract test')
    settle(rig, lambda: rig.applied() == 0.0, voltage=3.0)
    rig.tick(20, voltage=3.0)
    assert rig.applied() == 0.0 and rig.node.fault == 'contract test'
    level, message, _ = rig.node._diagnose()
    assert level == b'\x02' and 'contract test' in message
    assert rig.node.trigger_deactivate() == TransitionCallbackReturn.SUCCESS
    assert rig.node.trigger_activate() == TransitionCallbackReturn.SUCCESS
    assert not rig.node.fault
    settle(rig, lambda: rig.applied() == pytest.approx(3.0, abs=0.025), voltage=3.0)


def test_deactivate_gives_zero_volt_and_stops_publishing(make_rig):
    rig = make_rig()
    rig.tick(30, voltage=3.0)
    assert rig.node.trigger_deactivate() == TransitionCallbackReturn.SUCCESS
    count = len(rig.joints)
    rig.tick(10, voltage=3.0)
    assert rig.applied() == 0.0 and len(rig.joints) == count


def test_a_silent_device_faults_within_receive_timeout(make_rig):
    rig = make_rig(receive_timeout=0.02)
    rig.tick(30, voltage=3.0)
    rig.silence()
    silenced_at = rig.t
    for _ in range(40):
        rig.tick(voltage=3.0)
        if rig.node.fault:
            break
    assert rig.node.fault and 'receive_timeout' in rig.node.fault
    assert rig.t - silenced_at <= 0.02
    assert rig.node.stats['timeouts'] == 1


def test_lockstep_gives_one_sample_per_answer_stamped_n_dt(make_rig):
    rig = make_rig(lockstep=True)
    settle(rig, lambda: len(rig.joints) == 1)
    for k in range(1, 30):
        rig.answer(2.0, times=2)        # a duplicate answer to the same sample: ignored
        settle(rig, lambda: len(rig.joints) == k + 1)
        rig.tick(3)                     # nothing more arrives without an answer
        assert len(rig.joints) == k + 1
    stamps = [js.header.stamp.sec * 10 ** 9 + js.header.stamp.nanosec for js in rig.joints]
    assert stamps == [k * 10 ** 6 for k in range(30)]
    assert rig.positions()[-1] > rig.positions()[0]


@pytest.mark.parametrize('engine', [False, True], ids=['can', 'sim'])
def test_drivetrain_state_reads_back_from_a_bag_whatever_the_frame_id(engine):
    """
    The bag analysis (rosbags) decodes drivetrain_state for every frame_id length.

    Found with the engine joint: an empty ``position`` made rmw_fastrtps send 4 to 8
    bytes more than the message holds for half of the frame_id lengths, and rosbags
    refused every such sample, so no bag of the graph could be analysed.
    """
    from clutch_actuator.analysis.bagdata import interface_typestore
    from clutch_actuator.nodes.actuator import ActuatorNode
    from rclpy.serialization import serialize_message
    store = interface_typestore()
    for length in range(17):
        _, dts, _, _ = ActuatorNode._make_messages('f' * length, engine)
        dts.velocity = [1.5] * len(dts.name)
        msg = store.deserialize_cdr(bytes(serialize_message(dts)), 'sensor_msgs/msg/JointState')
        assert list(msg.name) == list(dts.name) and list(msg.velocity) == [1.5] * len(dts.name)
        assert all(math.isnan(p) for p in msg.position)


def test_the_backends_agree_sample_for_sample(ros_context):
    """The same program on sim and on can (the same plant in the emulator) reads the same."""
    runs = {}
    for kind in (SimRig, CanRig):
        rig = kind(ros_context, lockstep=True)
        try:
            settle(rig, lambda: len(rig.joints) == 1)
            for k in range(1, 300):
                rig.answer(4.0 * math.sin(2 * math.pi * k * DT * 5))
                settle(rig, lambda: len(rig.joints) == k + 1)
            runs[kind.__name__] = rig.positions()
        finally:
            rig.close()
    resolution = 145.0
    sim, over_can = runs['SimRig'], runs['CanRig']
    assert len(sim) == len(over_can) == 300
    # The emulator has stepped once at 0 V for its sample 0; apart from that the plants
    # see the same voltages.
    assert max(abs(a - b) for a, b in zip(sim, over_can)) <= 2.0 / resolution
    assert max(sim) - min(sim) > 0.2
