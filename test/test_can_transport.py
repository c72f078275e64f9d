# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The CAN bus across processes: python-can's socketcand client and its traps, 'virtual' alone.

Each trap of the socketcand client has a test: the 10 s busy loop on a refused
connect, plain OSError from send, a closed connection read as silence, a TCP
read that splits a frame, an unanswered handshake, a frame glued to the last
< ok >. Then the nodes on it: the bridge and the emulator lose the hub and
reconnect with back-off (made-up time), and 'virtual' in a process of its own
says why nothing arrives.
"""

import logging
from pathlib import Path
import socket
import threading
import time
import uuid

import can
from can.interfaces.socketcand import socketcand as python_can_socketcand
from clutch_actuator.can import bus as can_bus
from clutch_actuator.can.bus import (
    BusConnectionLost, open_bus, SocketcandBus, SPLIT_READS, VIRTUAL_ONLY_IN_PROCESS,
    virtual_peers)
from clutch_actuator.can.emulator import AmplifierEmulator
from clutch_actuator.can.hub import BackgroundHub
from clutch_actuator.core.errors import ParameterError
import pytest

ROOT = Path(__file__).resolve().parent.parent
WAIT = 10.0
DT = 1e-3


def free_port():
    """Return a TCP port nothing listens on (bound and closed at once)."""
    with socket.socket() as sock:
        sock.bind(('127.0.0.1', 0))
        return sock.getsockname()[1]


class FakeServer:
    """
    A one-thread socketcand server that plays a script per connection.

    :param script: ``callable(conn, index)`` run for the index-th accepted connection
    """

    def __init__(self, script):
        """Listen on a free loopback port and serve in a thread."""
        self.sock = socket.socket()
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.sock.bind(('127.0.0.1', 0))
        self.sock.listen(8)
        self.port = self.sock.getsockname()[1]
        self.script = script
        self.accepted = 0
        self.conns = []
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.thread.start()

    def _serve(self):
        while True:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                return
            self.conns.append(conn)
            index = self.accepted
            self.accepted += 1
            try:
                self.script(conn, index)
            except OSError:
                pass

    def close(self):
        """Stop accepting, close every connection, end the thread."""
        for sock in [self.sock] + self.conns:
            try:
                sock.shutdown(socket.SHUT_RDWR)     # wakes a thread blocked on it
            except OSError:
                pass
        self.thread.join(timeout=WAIT)
        assert not self.thread.is_alive()
        for sock in [self.sock] + self.conns:
            sock.close()


def read_element(conn):
    """Read one ``< ... >`` from ``conn`` (byte by byte: the script stays in step)."""
    out = b''
    while not out.endswith(b'>'):
        byte = conn.recv(1)
        if not byte:
            raise OSError('closed')
        out += byte
    return out.decode().strip()


def handshake(conn, extra=b''):
    """
    Play socketcand's side of the handshake; ``extra`` glued to the last < ok >.

    Raises OSError on the port check's connection (closed before it opens a channel).
    Without ``extra``, waits a moment so that the next write is read on its own.
    """
    conn.sendall(b'< hi >')
    assert read_element(conn).startswith('< open ')
    conn.sendall(b'< ok >')
    assert read_element(conn) == '< rawmode >'
    conn.sendall(b'< ok >' + extra)
    if not extra:
        time.sleep(0.2)


def recv_one(bus, wait=WAIT):
    """Receive one frame within ``wait`` (fail otherwise)."""
    deadline = time.monotonic() + wait
    while time.monotonic() < deadline:
        msg = bus.recv(timeout=0.05)
        if msg is not None:
            return msg
    raise AssertionError('no frame arrived')


# --- the socketcand client's traps ---------------------------------------------------

def test_a_refused_port_fails_at_once_naming_host_port_and_the_hub(monkeypatch):
    def busy_loop(*args):
        raise AssertionError("python-can's 10 s connect loop was entered")
    monkeypatch.setattr(python_can_socketcand, 'connect_to_server', busy_loop)
    port = free_port()
    with pytest.raises(ParameterError) as err:
        open_bus('socketcand', 'can0', 500000, '127.0.0.1', port)
    text = str(err.value)
    assert err.value.name == 'can.port' and f'127.0.0.1:{port}' in text
    assert 'ros2 run clutch_actuator can_hub' in text and 'refused' in text.lower()


def test_connect_wait_waits_for_a_server_started_beside_and_then_names_how_long(monkeypatch):
    # what a launch file needs: the hub and the nodes start at the same time
    port = free_port()
    started = []

    def start_later():
        time.sleep(0.3)
        started.append(BackgroundHub(port=port))
    thread = threading.Thread(target=start_later)
    thread.start()
    try:
        bus = open_bus('socketcand', 'can0', 500000, '127.0.0.1', port, connect_wait=10.0)
        bus.shutdown()
    finally:
        thread.join()
        for hub in started:
            hub.stop()
    with pytest.raises(ParameterError) as err:      # nobody comes: fails, saying how long
        open_bus('socketcand', 'can0', 500000, '127.0.0.1', free_port(), connect_wait=0.25)
    assert err.value.name == 'can.port' and 'for 0.25 s' in str(err.value)
    waits = []
    check = can_bus.check_server
    monkeypatch.setattr(can_bus, 'check_server',
                        lambda *args, wait=0.0: waits.append(wait) or check(*args))
    values = {'can.interface': 'socketcand', 'can.channel': 'can0', 'can.bitrate': 500000,
              'can.host': '127.0.0.1', 'can.port': free_port(), 'can.connect_wait': 30.0}
    for at_start in (False, True):      # a reopen or an activate does not wait
        with pytest.raises(ParameterError):
            can_bus.open_configured_bus(values, at_start=at_start)
    assert waits == [0.0, 30.0]


def test_a_server_gone_between_the_check_and_the_connect_fails_without_the_10_s_loop(
        monkeypatch, caplog):
    # the port check got through, then the server went away (a hub being killed)
    port = free_port()
    checked = []
    monkeypatch.setattr(can_bus, 'check_server', lambda *args, **kwargs: checked.append(args))
    with caplog.at_level(logging.DEBUG, logger='can.interfaces.socketcand'):
        with pytest.raises(ParameterError) as err:
            open_bus('socketcand', 'can0', 500000, '127.0.0.1', port)
    assert len(checked) == can_bus.HANDSHAKE_ATTEMPTS
    assert 'ConnectionRefusedError' in str(err.value)
    # python-can's loop logs every failed try: it was not entered
    assert not [r for r in caplog.records if 'Failed to connect' in r.getMessage()]
    assert python_can_socketcand.connect_to_server is not can_bus._connect_once   # restored


def test_a_server_that_never_greets_fails_within_the_handshake_timeout(monkeypatch):
    monkeypatch.setattr(can_bus, 'HANDSHAKE_TIMEOUT', 0.2)
    silent = socket.socket()
    silent.bind(('127.0.0.1', 0))
    silent.listen(8)        # the kernel accepts; nobody says < hi >
    try:
        with pytest.raises(ParameterError) as err:
            open_bus('socketcand', 'can0', 500000, '127.0.0.1', silent.getsockname()[1])
        assert 'no answer' in str(err.value) and err.value.name == 'can.channel'
    finally:
        silent.close()
    assert socket.getdefaulttimeout() is None       # the process default is restored


def test_an_unknown_channel_names_what_the_hub_serves():
    with BackgroundHub(channels=('can0',)) as hub:
        with pytest.raises(ParameterError) as err:
            open_bus('socketcand', 'vcan9', 500000, hub.host, hub.port)
    assert err.value.name == 'can.channel' and 'this hub serves can0' in str(err.value)


def test_a_frame_glued_to_the_last_ok_is_retried():
    handshakes = []

    def script(conn, index):
        handshakes.append(index)
        glued = len(handshakes) == 1
        try:
            handshake(conn, b'< frame 123 1.000000 01 >' if glued else b'')
        except OSError:
            handshakes.pop()        # the port check
            return
        if not glued:
            conn.sendall(b'< frame 124 1.000000 02 >')
    server = FakeServer(script)
    try:
        bus = open_bus('socketcand', 'can0', 500000, '127.0.0.1', server.port)
        try:
            assert recv_one(bus).arbitration_id == 0x124
        finally:
            bus.shutdown()
        assert len(handshakes) == 2 and server.accepted == 4    # and two port checks
    finally:
        server.close()


def test_send_on_a_closed_connection_raises_can_operation_error_from_the_os_error():
    def script(conn, index):
        if index == 0:
            return          # the port check
        handshake(conn)
        conn.close()
    server = FakeServer(script)
    try:
        bus = SocketcandBus('can0', '127.0.0.1', server.port)
        try:
            with pytest.raises(BusConnectionLost) as err:
                for _ in range(100):
                    bus.send(can.Message(arbitration_id=1, data=b'\x00',
                                         is_extended_id=False))
                    time.sleep(0.01)
            assert isinstance(err.value, can.CanOperationError)
            assert isinstance(err.value.__cause__, (BrokenPipeError, ConnectionResetError))
            assert f'127.0.0.1:{server.port}' in str(err.value)
        finally:
            bus.shutdown()
    finally:
        server.close()


def test_a_reset_connection_raises_once_without_python_cans_traceback(caplog):
    # the server goes away with a RST: python-can logs "Failed to receive" with a
    # traceback and raises; the node reports BusConnectionLost in its own words
    import struct as struct_

    def script(conn, index):
        if index:
            handshake(conn)
            conn.sendall(b'< frame 010 1.000000 AA >')
            time.sleep(0.05)
            conn.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct_.pack('ii', 1, 0))
            conn.close()            # linger 0: RST
    server = FakeServer(script)
    before = can_bus.RECEIVE_FAILURES.count
    try:
        bus = SocketcandBus('can0', '127.0.0.1', server.port)
        try:
            assert recv_one(bus).arbitration_id == 0x010
            with caplog.at_level(logging.DEBUG, logger='can.interfaces.socketcand'):
                with pytest.raises(BusConnectionLost, match='ConnectionResetError'):
                    deadline = time.monotonic() + WAIT
                    while time.monotonic() < deadline:
                        bus.recv(timeout=0.01)
        finally:
            bus.shutdown()
    finally:
        server.close()
    assert can_bus.RECEIVE_FAILURES.count == before + 1
    assert not [r for r in caplog.records if r.levelno >= logging.WARNING]


def test_a_closed_connection_is_not_read_as_silence():
    def script(conn, index):
        if index:
            handshake(conn)
            conn.sendall(b'< frame 010 1.000000 AA >')
            conn.close()
    server = FakeServer(script)
    try:
        bus = SocketcandBus('can0', '127.0.0.1', server.port)
        try:
            assert recv_one(bus).arbitration_id == 0x010
            with pytest.raises(BusConnectionLost, match='closed the connection'):
                deadline = time.monotonic() + WAIT
                while time.monotonic() < deadline:
                    bus.recv(timeout=0.0)
        finally:
            bus.shutdown()
    finally:
        server.close()


def test_a_line_python_can_cannot_parse_is_a_lost_connection():
    # socketcand answers a bad command with '< error unknown command >' even in rawmode;
    # python-can's client keeps it in its buffer and fails every receive after it.
    def script(conn, index):
        if index:
            handshake(conn)
            conn.sendall(b'< error unknown command >')
    server = FakeServer(script)
    try:
        bus = SocketcandBus('can0', '127.0.0.1', server.port)
        try:
            with pytest.raises(BusConnectionLost, match='receive failed'):
                deadline = time.monotonic() + WAIT
                while time.monotonic() < deadline:
                    bus.recv(timeout=0.05)
        finally:
            bus.shutdown()
    finally:
        server.close()


def test_a_tcp_read_that_splits_a_frame_loses_nothing_and_is_counted_not_printed(caplog):
    step = threading.Event()

    def script(conn, index):
        if index:
            handshake(conn)
            conn.sendall(b'< frame 1ABCDEF0 5.000001 0102')
            step.wait(WAIT)
            conn.sendall(b'03 >< frame 7FF 5.000002  >')
    server = FakeServer(script)
    before = SPLIT_READS.count
    try:
        bus = SocketcandBus('can0', '127.0.0.1', server.port)
        try:
            with caplog.at_level(logging.DEBUG, logger='can.interfaces.socketcand.socketcand'):
                deadline = time.monotonic() + WAIT
                while SPLIT_READS.count == before and time.monotonic() < deadline:
                    assert bus.recv(timeout=0.05) is None
                step.set()
                first, second = recv_one(bus), recv_one(bus)
        finally:
            bus.shutdown()
    finally:
        server.close()
    assert (first.arbitration_id, first.is_extended_id, bytes(first.data), first.timestamp) \
        == (0x1ABCDEF0, True, b'\x01\x02\x03', 5.000001)
    assert (second.arbitration_id, bytes(second.data)) == (0x7FF, b'')
    assert SPLIT_READS.count > before
    assert not [r for r in caplog.records if 'incomplete' in r.getMessage()]


def test_virtual_peers_counts_the_other_buses_of_the_process():
    channel = f'peers-{uuid.uuid4()}'
    first = can.Bus(interface='virtual', channel=channel)
    try:
        assert virtual_peers(first) == 0
        second = can.Bus(interface='virtual', channel=channel)
        assert virtual_peers(first) == 1
        second.shutdown()
        assert virtual_peers(first) == 0
    finally:
        first.shutdown()


def test_the_socketcand_overlay_holds_only_declared_parameters():
    from clutch_actuator.core.config import check_entries, effective_entries, \
        ros_argument_entries
    from clutch_actuator.nodes.cli import node_specs, package_parameter_names
    config = ROOT / 'config'
    entries = ros_argument_entries(['--ros-args', '--params-file',
                                    str(config / 'clutch_actuator.yaml'), '--params-file',
                                    str(config / 'socketcand.yaml')])
    for node in ('can_bridge', 'amplifier_emulator'):
        declared = {spec.name for spec in node_specs(node)}
        assert check_entries(entries, f'/clutch/{node}', declared,
                             package_parameter_names) == []
        effective = effective_entries(entries, f'/clutch/{node}')
        assert effective['can.interface'].value == 'socketcand'
        assert effective['can.channel'].value == 'can0'


# --- the nodes on it -------------------------------------------------------------

def bridge_on(context, **params):
    """Create a can_bridge (no autostart) with ``params`` as overrides."""
    from clutch_actuator.nodes.can_bridge import CanBridgeNode
    from rclpy.parameter import Parameter
    own = params.pop('own_process', False)
    overrides = [Parameter('autostart', value=False)]
    overrides += [Parameter(name, value=value) for name, value in params.items()]
    return CanBridgeNode(context=context, parameter_overrides=overrides, own_process=own)


def run_until(condition, step, wait=WAIT):
    """Call ``step()`` until ``condition()`` (fail after ``wait`` s of wall time)."""
    deadline = time.monotonic() + wait
    while not condition():
        assert time.monotonic() < deadline, 'condition not reached'
        step()
        time.sleep(0.001)


@pytest.mark.ros
def test_the_bridge_loses_the_hub_reopens_with_backoff_and_runs_again(ros_context):
    from rclpy.lifecycle import TransitionCallbackReturn
    hub = BackgroundHub()
    port = hub.port
    node = device = None
    try:
        node = bridge_on(ros_context, **{'can.interface': 'socketcand', 'can.channel': 'can0',
                                         'can.port': port, 'restart_policy': 'reopen',
                                         'restart_backoff': 0.05, 'receive_timeout': 0.5})
        clock = {'t': 0.0}
        node.time_source = lambda: clock['t']
        joints = []
        node.pub_js.publish = joints.append
        assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
        assert node.trigger_activate() == TransitionCallbackReturn.SUCCESS
        device = open_bus('socketcand', 'can0', 0, '127.0.0.1', port)
        emu = AmplifierEmulator(node.params, node.backend.protocol)
        AmplifierEmulator(node.params, node.backend.protocol).step(0.0, DT)    # compiles the plant

        def sample():
            clock['t'] += DT
            emu.run_on_bus(device, clock['t'], DT)
            node.poll()
        run_until(lambda: len(joints) >= 5, sample)
        assert not node.fault

        hub.stop()                      # the hub goes away
        run_until(lambda: node.backend.bus is None, lambda: node.poll())
        assert 'socketcand' in node.fault and f'127.0.0.1:{port}' in node.fault
        assert node.backend.stats['connection_lost'] == 1 and node.backend.restart_at == \
            pytest.approx(clock['t'] + 0.05)
        clock['t'] += 0.06
        node.poll()                     # hub still down: the back-off doubles
        assert node.backend.bus is None and node.backend.backoff == pytest.approx(0.1)
        assert node.backend.restart_at == pytest.approx(clock['t'] + 0.1)

        hub = BackgroundHub(port=port)  # back on the same port
        device.shutdown()
        device = open_bus('socketcand', 'can0', 0, '127.0.0.1', port)
        clock['t'] += 0.1
        node.poll()
        assert node.backend.bus is not None and node.backend.stats['restarts'] == 1
        assert node.fault               # latched until deactivate / activate
        assert node.trigger_deactivate() == TransitionCallbackReturn.SUCCESS
        assert node.trigger_activate() == TransitionCallbackReturn.SUCCESS
        published = len(joints)
        run_until(lambda: len(joints) >= published + 5, sample)
        assert not node.fault
    finally:
        if node is not None:
            node.destroy_node()
        if device is not None:
            device.shutdown()
        hub.stop()


@pytest.mark.ros
def test_a_lost_connection_is_reopened_whatever_the_restart_policy(ros_context):
    # restart_policy 'none' (default): the connection is the transport, not the bus
    from rclpy.lifecycle import TransitionCallbackReturn
    node = None
    hub = BackgroundHub()
    port = hub.port
    try:
        node = bridge_on(ros_context, **{'can.interface': 'socketcand', 'can.channel': 'can0',
                                         'can.port': port, 'restart_backoff': 0.05})
        assert node.cfg['restart_policy'] == 'none'
        clock = {'t': 0.0}
        node.time_source = lambda: clock['t']
        assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
        assert node.trigger_activate() == TransitionCallbackReturn.SUCCESS
        hub.stop()
        run_until(lambda: node.backend.bus is None, lambda: node.poll())
        assert 'socketcand' in node.fault and node.backend.stats['connection_lost'] == 1
        assert node.backend.restart_at == pytest.approx(clock['t'] + 0.05)
        level, message, values = node._diagnose()
        assert message.startswith('FAULT') and values['bus'] == 'closed'
        hub = BackgroundHub(port=port)
        clock['t'] += 0.05
        node.poll()
        assert node.backend.bus is not None and node.backend.stats['restarts'] == 1
        assert node.fault                       # latched until deactivate / activate
    finally:
        if node is not None:
            node.destroy_node()
        hub.stop()


@pytest.mark.ros
def test_activate_opens_a_closed_bus_at_once_or_fails_naming_the_server(ros_context):
    from rclpy.lifecycle import TransitionCallbackReturn
    node = None
    hub = BackgroundHub()
    port = hub.port
    try:
        node = bridge_on(ros_context, **{'can.interface': 'socketcand', 'can.channel': 'can0',
                                         'can.port': port, 'restart_backoff': 60.0})
        clock = {'t': 0.0}
        node.time_source = lambda: clock['t']
        errors = []
        logger = node.get_logger()
        node.get_logger = lambda: Recorder(errors)
        assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
        assert node.trigger_activate() == TransitionCallbackReturn.SUCCESS
        hub.stop()
        run_until(lambda: node.backend.bus is None, lambda: node.poll())
        fault = node.fault
        assert node.trigger_deactivate() == TransitionCallbackReturn.SUCCESS
        # the hub is still away: activate fails with the reason, the node stays as it was
        assert node.trigger_activate() == TransitionCallbackReturn.FAILURE
        assert node.lifecycle == 'inactive' and node.fault == fault
        assert any(e.startswith("activate failed: parameter 'can.port'") and
                   f'127.0.0.1:{port}' in e and 'can_hub' in e for e in errors), errors
        hub = BackgroundHub(port=port)
        # back: activate opens the bus at once (the back-off had 60 s to go)
        assert node.trigger_activate() == TransitionCallbackReturn.SUCCESS
        assert node.backend.bus is not None and not node.fault
        assert node.backend.restart_at is None and node.lifecycle == 'active'
        node.get_logger = lambda: logger
    finally:
        if node is not None:
            node.destroy_node()
        hub.stop()


@pytest.mark.ros
def test_the_emulator_reconnects_with_backoff(ros_context):
    from clutch_actuator.nodes.amplifier_emulator import AmplifierEmulatorNode
    from clutch_actuator.nodes.common import DiagnosticsPublisher
    from rclpy.parameter import Parameter
    hub = BackgroundHub()
    port = hub.port
    node = None
    try:
        bridge_side = open_bus('socketcand', 'can0', 0, '127.0.0.1', port)
        node = AmplifierEmulatorNode(context=ros_context, parameter_overrides=[
            Parameter('can.interface', value='socketcand'),
            Parameter('can.channel', value='can0'), Parameter('can.port', value=port),
            Parameter('restart_backoff', value=0.05)])
        clock = {'t': 100.0}
        node._now = lambda: clock['t']
        node._tick()
        assert recv_one(bridge_side) is not None
        bridge_side.shutdown()
        hub.stop()
        run_until(lambda: node.bus is None, node._tick)
        assert node.reopen_at == pytest.approx(clock['t'] + 0.05)
        sample = node.sample
        node._tick()                    # no bus: the device runs on, its frames go nowhere
        assert node.sample == sample + 1 and node.bus_stats['samples_unsent'] == 1
        clock['t'] += 0.06
        node._tick()                    # hub still down: the next try twice as late
        assert node.bus is None and node.reopen_at == pytest.approx(clock['t'] + 0.1)
        level, message, _ = node._diagnose()
        assert level == DiagnosticsPublisher.WARN and 'reopening' in message
        hub = BackgroundHub(port=port)
        bridge_side = open_bus('socketcand', 'can0', 0, '127.0.0.1', port)
        clock['t'] += 0.1
        node._tick()
        assert node.bus is not None and node.bus_stats['reconnects'] == 1
        assert recv_one(bridge_side) is not None
        bridge_side.shutdown()
    finally:
        if node is not None:
            node.destroy_node()
        hub.stop()


class Recorder:
    """Stands in for a node's logger: keeps the warnings (and the errors, if given a list)."""

    def __init__(self, errors=None):
        """Start empty."""
        self.warnings = []
        self.errors = [] if errors is None else errors

    def warning(self, text, **kwargs):
        """Keep a warning."""
        self.warnings.append(text)

    def error(self, text, **kwargs):
        """Keep an error."""
        self.errors.append(text)

    def __getattr__(self, name):
        """Accept every other level."""
        return lambda *args, **kwargs: None


@pytest.mark.ros
def test_a_bridge_alone_on_virtual_waits_for_its_device_and_says_why(ros_context):
    from rclpy.lifecycle import TransitionCallbackReturn
    channel = f'alone-{uuid.uuid4()}'
    node = bridge_on(ros_context, own_process=True, **{'can.channel': channel})
    device_bus = None
    try:
        logger = Recorder()
        node.get_logger = lambda: logger
        assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
        assert any(VIRTUAL_ONLY_IN_PROCESS in w for w in logger.warnings), logger.warnings
        clock = {'t': 0.0}
        node.time_source = lambda: clock['t']
        assert node.trigger_activate() == TransitionCallbackReturn.SUCCESS
        while clock['t'] < 12.0:
            clock['t'] += DT
            node.poll()
        # No device yet: waited for (the watchdog arms at the first sample), not a FAULT;
        # the warning after 1 s and 10 s later names why nothing may come.
        assert not node.fault
        waiting = [w for w in logger.warnings if w.startswith('waiting for the device')]
        assert len(waiting) == 2 and 'no valid encoder frame since activation 1.0 s' in \
            waiting[0] and "'virtual' reaches only buses in the same process" in waiting[0]
        assert "can.interface 'socketcand'" in waiting[0] and 'can_hub' in waiting[0]
        level, message, _ = node._diagnose()
        assert level == b'\x01' and message.startswith('waiting for the device')
        # The device comes: samples flow, and the watchdog is armed from then on.
        device_bus = can.Bus(interface='virtual', channel=channel)
        emu = AmplifierEmulator(node.params, node.backend.protocol)
        joints = []
        node.pub_js.publish = joints.append
        for _ in range(50):
            clock['t'] += DT
            emu.run_on_bus(device_bus, clock['t'], DT)
            node.poll()
        assert len(joints) >= 49 and not node.fault
        for _ in range(30):
            clock['t'] += DT
            node.poll()
        assert node.fault.startswith('no valid encoder frame for')
    finally:
        node.destroy_node()
        if device_bus is not None:
            device_bus.shutdown()


def test_a_first_sample_timeout_makes_a_device_that_never_answers_a_fault(ros_context):
    from rclpy.lifecycle import TransitionCallbackReturn
    node = bridge_on(ros_context, own_process=True, first_sample_timeout=1.0,
                     **{'can.channel': f'alone-{uuid.uuid4()}'})
    try:
        assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
        clock = {'t': 0.0}
        node.time_source = lambda: clock['t']
        assert node.trigger_activate() == TransitionCallbackReturn.SUCCESS
        while not node.fault and clock['t'] < 5.0:
            clock['t'] += DT
            node.poll()
        assert clock['t'] == pytest.approx(1.0, abs=2 * DT)
        assert node.fault.startswith('no valid encoder frame since activation')
        assert 'first_sample_timeout 1.0 s' in node.fault
        assert "'virtual' reaches only buses in the same process" in node.fault
    finally:
        node.destroy_node()


@pytest.mark.ros
@pytest.mark.parametrize('first_sample_timeout', [1.0, 5.0])
def test_first_sample_timeout_is_the_wait_for_a_device_that_starts_after_the_bridge(
        ros_context, first_sample_timeout):
    # the launch file starts the emulator beside the bridge: it may come seconds later
    from rclpy.lifecycle import TransitionCallbackReturn
    channel = f'late-{uuid.uuid4()}'
    device = can.Bus(interface='virtual', channel=channel)
    node = bridge_on(ros_context, **{'can.channel': channel,
                                     'first_sample_timeout': first_sample_timeout})
    try:
        clock = {'t': 0.0}
        node.time_source = lambda: clock['t']
        joints = []
        node.pub_js.publish = joints.append
        assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
        assert node.trigger_activate() == TransitionCallbackReturn.SUCCESS
        emu = AmplifierEmulator(node.params, node.backend.protocol)
        while not node.fault and clock['t'] < 3.0:      # the device starts at 3 s
            clock['t'] += DT
            node.poll()
        if first_sample_timeout < 3.0:
            assert node.fault.startswith('no valid encoder frame since activation 1.0')
            assert clock['t'] == pytest.approx(1.0, abs=2e-3)   # made-up time
            return
        assert not node.fault
        for _ in range(50):
            clock['t'] += DT
            emu.run_on_bus(device, clock['t'], DT)
            node.poll()
        assert not node.fault and len(joints) >= 45
    finally:
        node.destroy_node()
        device.shutdown()


@pytest.mark.ros
def test_a_bridge_with_its_device_in_the_process_gets_no_such_hint(ros_context):
    from rclpy.lifecycle import TransitionCallbackReturn
    channel = f'pair-{uuid.uuid4()}'
    device = can.Bus(interface='virtual', channel=channel)
    node = bridge_on(ros_context, first_sample_timeout=1.0, **{'can.channel': channel})
    try:
        clock = {'t': 0.0}
        node.time_source = lambda: clock['t']
        assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
        assert node.trigger_activate() == TransitionCallbackReturn.SUCCESS
        while not node.fault and clock['t'] < 5.0:     # the device stays silent
            clock['t'] += DT
            node.poll()
        assert node.fault.startswith('no valid encoder frame')
        assert 'virtual' not in node.fault
    finally:
        node.destroy_node()
        device.shutdown()


@pytest.mark.ros
def test_an_emulator_alone_on_virtual_says_why(ros_context, monkeypatch):
    from clutch_actuator.nodes import amplifier_emulator
    from rclpy.parameter import Parameter
    logger = Recorder()
    monkeypatch.setattr(amplifier_emulator.AmplifierEmulatorNode, 'get_logger',
                        lambda self: logger)
    node = amplifier_emulator.AmplifierEmulatorNode(
        context=ros_context, own_process=True,
        parameter_overrides=[Parameter('can.channel', value=f'alone-{uuid.uuid4()}')])
    try:
        assert any(VIRTUAL_ONLY_IN_PROCESS in w for w in logger.warnings), logger.warnings
        clock = {'t': node.started_at}
        node._now = lambda: clock['t']
        node._tick()
        assert node._diagnose()[1] == 'real time'
        clock['t'] += amplifier_emulator.NO_PEER_TIMEOUT
        node._tick()
        level, message, _ = node._diagnose()
        assert message.startswith('no bridge; ') and VIRTUAL_ONLY_IN_PROCESS in message
    finally:
        node.destroy_node()


@pytest.mark.ros
def test_bringup_can_transport_socketcand_starts_the_bridge_alone_on_the_hubs_can0(ros_context):
    from clutch_actuator.nodes.bringup import build_graph
    from rclpy.parameter import Parameter
    nodes = []
    with BackgroundHub() as hub:
        try:
            nodes = build_graph(ros_context, backend='can', can_transport='socketcand',
                                parameter_overrides={'can_bridge': [
                                    Parameter('can.port', value=hub.port)]})
            names = [node.get_name() for node in nodes]
            assert names == ['can_bridge', 'controller', 'supervisor']
            bridge = nodes[0]
            assert (bridge.cfg['can.interface'], bridge.cfg['can.channel']) == \
                ('socketcand', 'can0')
            assert bridge.lifecycle == 'active' and bridge.backend.bus is not None
        finally:
            for node in nodes:
                node.destroy_node()
    with pytest.raises(ValueError, match='can_transport'):
        build_graph(ros_context, backend='can', can_transport='udp')
