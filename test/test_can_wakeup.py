# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
can_bridge woken on frame arrival: the reader thread, its start and stop, stall vs silence.

The reader's hand-over is tested without its thread (``FrameReader.pump`` is
the thread's loop body), the node's watchdog on made-up time; the thread
itself only for what it must guarantee: it starts with the node in real
time, stops with it, and never holds a shutdown.
"""

import contextlib
import threading
import time
import types
import uuid

import can
from clutch_actuator.can.bus import open_bus
from clutch_actuator.can.emulator import AmplifierEmulator, COMMAND, ENCODER
from clutch_actuator.can.hub import BackgroundHub
from clutch_actuator.can.protocol import FrameError
from clutch_actuator.can.reader import FrameReader
from clutch_actuator.nodes.actuator import WAKE_CHECKS_PER_TIMEOUT
from clutch_actuator.nodes.can_bridge import CanBridgeNode
from clutch_actuator.nodes.common import make_executor, sec_to_ns
from rclpy.lifecycle import TransitionCallbackReturn
from rclpy.parameter import Parameter

DT = 1e-3


def frame(k):
    return can.Message(arbitration_id=0x123, data=[k], is_extended_id=False)


def bridge(context, channel, **params):
    """Create a bridge on a virtual channel, not started (autostart off)."""
    overrides = [Parameter('autostart', value=False), Parameter('can.interface', value='virtual'),
                 Parameter('can.channel', value=channel)]
    overrides += [Parameter(k, value=v) for k, v in params.items()]
    return CanBridgeNode(context=context, parameter_overrides=overrides)


def hub_bridge(context, hub, **params):
    """Create a bridge on the hub's can0 (socketcand), not started."""
    return bridge(context, 'can0', **{'can.interface': 'socketcand', 'can.port': hub.port,
                                      **params})


def hub_bus(hub):
    """Open a socketcand client on the hub's can0, past the hub's settle time."""
    bus = open_bus('socketcand', 'can0', 0, '127.0.0.1', hub.port)
    time.sleep(0.1)
    return bus


def start(node):
    assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
    assert node.trigger_activate() == TransitionCallbackReturn.SUCCESS


@contextlib.contextmanager
def made_up_bridge(context, prefix, reader_cls, timeout):
    """
    Yield a started bridge on made-up time with a device on its virtual channel.

    The bridge's reader (``reader_cls``, never started) is filled by
    ``rig.sample(poll)``: one device sample, the reader's ``pump`` as its thread
    would, then ``poll()`` unless None. ``rig.clock['t']`` is the time.
    """
    channel = f'{prefix}-{uuid.uuid4()}'
    device_bus = can.Bus(interface='virtual', channel=channel)
    node = bridge(context, channel, receive_timeout=timeout)
    try:
        clock = {'t': 0.0}
        node.time_source = lambda: clock['t']
        start(node)
        backend = node.backend
        reader = backend.reader = reader_cls(lambda: backend.bus, lambda: None)
        emu = AmplifierEmulator(node.params, backend.protocol)

        def sample(poll):
            clock['t'] += DT
            emu.run_on_bus(device_bus, clock['t'], DT)
            while reader.pump(0.0) == 'frame':     # what the thread does meanwhile
                pass
            if poll is not None:
                poll()
        yield types.SimpleNamespace(node=node, clock=clock, reader=reader, emu=emu,
                                    sample=sample)
    finally:
        node.destroy_node()
        device_bus.shutdown()


class BlockingBus:
    """A bus whose recv ignores its timeout and blocks until released (a broken interface)."""

    def __init__(self, bus):
        self.bus = bus
        self.release = threading.Event()
        self.entered = threading.Event()

    def recv(self, timeout=None):
        self.entered.set()
        self.release.wait()
        return None

    def send(self, msg, timeout=None):
        self.bus.send(msg, timeout)

    def shutdown(self):
        self.release.set()
        self.bus.shutdown()


# --- FrameReader, without its thread ------------------------------------------

def test_pump_queues_each_frame_and_wakes_once_until_they_are_taken():
    channel = f'reader-{uuid.uuid4()}'
    sender, bus = (can.Bus(interface='virtual', channel=channel) for _ in range(2))
    wakes = []
    reader = FrameReader(lambda: bus, lambda: wakes.append(1))
    try:
        for k in range(3):
            sender.send(frame(k))
        assert [reader.pump(0.0) for _ in range(4)] == ['frame'] * 3 + ['idle']
        assert len(wakes) == 1                   # one wake-up for the three frames
        items = reader.take()
        assert [m.data[0] for _, m in items] == [0, 1, 2]
        assert all(b is bus for b, _ in items)
        sender.send(frame(3))
        assert reader.pump(0.0) == 'frame' and len(wakes) == 2     # taken: woken again
        assert reader.stats['frames'] == 4 and reader.stats['wakes'] == 2
    finally:
        sender.shutdown()
        bus.shutdown()


def test_a_failed_recv_is_handed_over_and_no_bus_is_waited_for():
    class Failing:

        def recv(self, timeout=None):
            raise can.CanOperationError('controller gone')
    failing = Failing()
    reader = FrameReader(lambda: failing, lambda: None)
    assert reader.pump(0.0) == 'error'
    (bus, err), = reader.take()
    assert bus is failing and isinstance(err, can.CanOperationError)
    reader.get_bus = lambda: None
    assert reader.pump(0.0) == 'no_bus' and reader.take() == []


def test_a_socketcand_bus_closed_under_the_reader_gives_an_error_item_not_an_exception():
    """python-can's client on a closed socket raises ValueError from select: handed over."""
    with BackgroundHub() as hub:
        bus = open_bus('socketcand', 'can0', 0, '127.0.0.1', hub.port)
        reader = FrameReader(lambda: bus, lambda: None)
        bus.shutdown()
        assert reader.pump(0.0) == 'error'
        (_, err), = reader.take()
        assert isinstance(err, Exception)


def test_a_wake_up_that_fails_is_counted_and_tried_again():
    channel = f'reader-wake-{uuid.uuid4()}'
    sender, bus = (can.Bus(interface='virtual', channel=channel) for _ in range(2))

    def gone():
        raise RuntimeError('executor shut down')
    reader = FrameReader(lambda: bus, gone)
    try:
        sender.send(frame(0))
        sender.send(frame(1))
        reader.pump(0.0)
        reader.pump(0.0)
        assert reader.stats['wake_errors'] == 2 and len(reader.take()) == 2
    finally:
        sender.shutdown()
        bus.shutdown()


# --- the thread ---------------------------------------------------------------

def test_the_thread_starts_stops_and_starts_again():
    channel = f'reader-thread-{uuid.uuid4()}'
    bus = can.Bus(interface='virtual', channel=channel)
    reader = FrameReader(lambda: bus, lambda: None, recv_timeout=0.01)
    try:
        reader.start()
        assert reader.running and reader.thread.daemon
        assert reader.stop() and not reader.running
        reader.start()
        assert reader.running
        assert reader.stop() and not reader.running
    finally:
        bus.shutdown()


def test_a_recv_that_never_returns_cannot_hold_stop():
    channel = f'reader-stuck-{uuid.uuid4()}'
    stuck = BlockingBus(can.Bus(interface='virtual', channel=channel))
    reader = FrameReader(lambda: stuck, lambda: None)
    try:
        reader.start()
        assert stuck.entered.wait(10.0)
        assert reader.stop(join_timeout=0.05) is False      # gave up waiting
        assert reader.stats['stop_timeouts'] == 1 and reader.thread.daemon
    finally:
        stuck.shutdown()                    # released: the thread ends
        reader.thread.join(10.0)
        assert not reader.thread.is_alive()


# --- the bridge ---------------------------------------------------------------

def test_no_thread_on_made_up_time_in_lockstep_or_on_virtual(ros_context):
    """Made-up time (the test polls), lockstep, a device in this process: the node polls."""
    with BackgroundHub() as hub:
        for make, made_up in ((lambda: hub_bridge(ros_context, hub), True),
                              (lambda: hub_bridge(ros_context, hub, lockstep=True), False),
                              (lambda: hub_bridge(ros_context, hub,
                                                  **{'can.receive_thread': False}), False),
                              (lambda: bridge(ros_context, f'virtual-{uuid.uuid4()}'), False)):
            node = make()
            try:
                if made_up:
                    node.time_source = lambda: 0.0
                start(node)
                assert not node.backend.receiving
                assert node.timer.timer_period_ns == sec_to_ns(node.cfg['can.poll_period'])
            finally:
                node.destroy_node()


def test_in_real_time_frames_wake_the_bridge_and_the_thread_ends_with_it(ros_context):
    with BackgroundHub() as hub:
        device_bus = hub_bus(hub)
        node = hub_bridge(ros_context, hub)
        executor = make_executor(ros_context)
        try:
            start(node)
            reader = node.backend.reader
            assert node.backend.receiving and reader.running
            # The timer only keeps the watchdog and the keep-alive going now.
            period = node.cfg['receive_timeout'] / WAKE_CHECKS_PER_TIMEOUT
            assert node.timer.timer_period_ns == sec_to_ns(period)
            assert node.silence.stall_after >= 2.5 * period
            executor.add_node(node)
            emu = AmplifierEmulator(node.params, node.backend.protocol)
            deadline = time.monotonic() + 30.0
            while node.samples < 20 and time.monotonic() < deadline:
                emu.run_on_bus(device_bus, time.monotonic(), DT)
                executor.spin_once(timeout_sec=DT)
            assert node.samples >= 20
            assert reader.stats['frames'] > 0 and reader.stats['wakes'] > 0
            assert node._diagnose()[2]['receiving_on_arrival'] is True
            assert node.trigger_deactivate() == TransitionCallbackReturn.SUCCESS
            assert not reader.running
            assert node.timer.timer_period_ns == sec_to_ns(node.cfg['can.poll_period'])
            assert node.trigger_activate() == TransitionCallbackReturn.SUCCESS
            assert reader.running
        finally:
            executor.shutdown()
            node.destroy_node()
            device_bus.shutdown()
        assert not node.backend.receiving and not reader.thread


def test_a_reader_stuck_in_recv_does_not_hold_the_shutdown(ros_context):
    """destroy_node gives up on the thread after a bounded wait, and still leaves 0 V."""
    with BackgroundHub() as hub:
        monitor = hub_bus(hub)
        node = hub_bridge(ros_context, hub)
        try:
            start(node)
            stuck = BlockingBus(node.backend.bus)
            node.backend.bus = stuck            # the reader takes it at its next recv
            assert stuck.entered.wait(10.0)
            reader = node.backend.reader
            node.destroy_node()
            assert reader.stats['stop_timeouts'] == 1
            command_id = node.backend.protocol.frame_id(COMMAND)
            last = None
            deadline = time.monotonic() + 10.0
            while time.monotonic() < deadline and (last is None or last['enable']):
                msg = monitor.recv(timeout=0.1)
                if msg is not None and msg.arbitration_id == command_id:
                    try:
                        last = node.backend.protocol.decode(msg, expect=COMMAND)
                    except FrameError:
                        continue
            assert last is not None and last['voltage'] == 0.0 and not last['enable']
        finally:
            monitor.shutdown()


def test_a_stall_of_the_bridges_polls_with_frames_queued_is_not_a_silent_device(ros_context):
    """
    Made-up time: the node's polls stop for 50 ms (> receive_timeout) while the device runs on.

    The frames of those 50 ms wait in the reader's queue (moved there by
    ``pump``, as the thread does while the executor stalls): the first poll after
    the stall takes them before it judges, so no FAULT; the stall is counted
    as the node's own. Then a device that goes silent while the polls are on
    time: FAULT within 2 x receive_timeout.
    """
    timeout = 0.02
    with made_up_bridge(ros_context, 'stall', FrameReader, timeout) as rig:
        node, clock, reader, emu = rig.node, rig.clock, rig.reader, rig.emu
        backend = node.backend

        def sample(poll=True):
            rig.sample(node.poll if poll else None)
        for _ in range(30):
            sample()
        before = node.samples
        for _ in range(50):                 # the node's polls stall; frames queue up
            sample(poll=False)
        assert len(reader.queue) >= 50 * 5 - 5
        clock['t'] += DT
        node.poll()                         # the first poll after the stall
        assert not node.fault, node.fault
        assert node.samples - before == 50 and not reader.queue
        assert backend.inbox.receivers[ENCODER].lost == 0
        assert node.silence.own_stalls >= 1
        for _ in range(30):
            sample()
        assert not node.fault, node.fault
        emu.set_faults(silent=True)
        silenced_at = clock['t']
        while not node.fault and clock['t'] - silenced_at < 1.0:
            sample()
        assert node.fault and 'encoder' in node.fault
        assert clock['t'] - silenced_at <= 2 * timeout


def test_a_stall_with_nothing_queued_is_deferred_then_judged_on_timely_polls(ros_context):
    """The device went silent during the stall: the late poll defers, timely ones FAULT."""
    channel = f'stall-silent-{uuid.uuid4()}'
    device_bus = can.Bus(interface='virtual', channel=channel)
    timeout = 0.02
    node = bridge(ros_context, channel, receive_timeout=timeout)
    try:
        clock = {'t': 0.0}
        node.time_source = lambda: clock['t']
        start(node)
        emu = AmplifierEmulator(node.params, node.backend.protocol)
        for _ in range(30):
            clock['t'] += DT
            emu.run_on_bus(device_bus, clock['t'], DT)
            node.poll()
        emu.set_faults(silent=True)
        clock['t'] += 0.05                  # the polls stall 50 ms; nothing arrives
        node.poll()
        assert not node.fault and node.silence.own_stalls == 1
        resumed = clock['t']
        while not node.fault and clock['t'] - resumed < 1.0:
            clock['t'] += node.backend.poll_period
            node.poll()
        assert node.fault and 'encoder' in node.fault
        assert clock['t'] - resumed <= timeout      # one timely window after the stall
    finally:
        node.destroy_node()
        device_bus.shutdown()


def test_frames_queued_from_a_bus_closed_since_are_dropped(ros_context):
    channel = f'stale-{uuid.uuid4()}'
    device_bus = can.Bus(interface='virtual', channel=channel)
    node = bridge(ros_context, channel)
    try:
        node.time_source = lambda: 0.0
        start(node)
        backend = node.backend
        old = can.Bus(interface='virtual', channel=f'other-{uuid.uuid4()}')
        backend.reader = FrameReader(lambda: backend.bus, lambda: None)
        backend.reader.queue.append((old, frame(1)))
        assert backend.read(0.0) == [] and backend.stats['rx_stale'] == 1
        old.shutdown()
    finally:
        node.destroy_node()
        device_bus.shutdown()


class RunningReader(FrameReader):
    """A reader whose queue the test fills with :meth:`pump`, as the running thread would."""

    @property
    def running(self):
        return True


def test_the_timer_poll_is_skipped_just_after_an_arrival_and_still_catches_silence(ros_context):
    """
    Made-up time, woken on arrival: the timer skips its poll after an arrival's within a period.

    Arrivals poll the node at 1 kHz; the timer (every check period) then finds an
    arrival's poll within the last period and returns without reading, counted in
    ``timer_polls_skipped``. Once the device is silent, no arrival polls: the
    timer's polls alone run the watchdog, and the bridge faults within
    2 x receive_timeout.
    """
    timeout = 0.02
    with made_up_bridge(ros_context, 'skip', RunningReader, timeout) as rig:
        node, clock, emu = rig.node, rig.clock, rig.emu
        node._apply_check_period()
        assert node.backend.receiving
        assert node.check_period == timeout / WAKE_CHECKS_PER_TIMEOUT
        for _ in range(40):
            rig.sample(node._arrival_poll)      # the arrival's poll
            clock['t'] += 0.9 * node.check_period
            samples = node.samples
            node._on_timer()                    # the timer, just after it
            assert node.samples == samples
        assert node.stats['timer_polls_skipped'] == 40
        assert node._diagnose()[2]['timer_polls_skipped'] == 40
        assert node.samples >= 39 and not node.fault
        emu.set_faults(silent=True)
        silenced_at = clock['t']
        while not node.fault and clock['t'] - silenced_at < 1.0:
            clock['t'] += node.check_period
            node._on_timer()
        assert node.fault and 'encoder' in node.fault
        assert clock['t'] - silenced_at <= 2 * timeout
        assert node.stats['timer_polls_skipped'] == 40
