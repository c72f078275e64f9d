# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""can_hub against python-can's socketcand client: frames, split reads, bad lines, clients."""

import os
from pathlib import Path
import re
import signal
import socket
import subprocess
import sys
import time

import can
from can.interfaces.socketcand.socketcand import convert_ascii_message_to_can_message
from clutch_actuator.can.hub import (
    BackgroundHub, build_parser, format_frame, main, MAX_ELEMENT, parse_send, split_elements)
import pytest

ROOT = Path(__file__).resolve().parent.parent
WAIT = 10.0
"""Longest wait [s] for something a test expects to arrive (a failure, never a figure)."""


def python_can_client(hub, channel='can0'):
    """Open python-can's own socketcand client (through can.Bus) on the hub."""
    return can.Bus(interface='socketcand', channel=channel, host=hub.host, port=hub.port,
                   tcp_tune=True)


def recv_all(bus, count, wait=WAIT):
    """Receive ``count`` frames (fail if they do not come within ``wait``)."""
    out = []
    deadline = time.monotonic() + wait
    while len(out) < count and time.monotonic() < deadline:
        msg = bus.recv(timeout=0.05)
        if msg is not None:
            out.append(msg)
    assert len(out) == count, f'{len(out)} of {count} frames arrived'
    return out


def nothing_more(bus, settle=0.2):
    """Return the frames that arrive within ``settle`` (expected: none)."""
    out = []
    deadline = time.monotonic() + settle
    while time.monotonic() < deadline:
        msg = bus.recv(timeout=0.02)
        if msg is not None:
            out.append(msg)
    return out


class RawClient:
    """A socketcand client by hand on a plain socket: the wire as the hub writes it."""

    def __init__(self, hub, channel='can0', rawmode=True, rcvbuf=None):
        """Connect, read the greeting, open ``channel`` and (optionally) switch to rawmode."""
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        if rcvbuf is not None:      # before connecting: the window it advertises stays small
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)
        self.sock.settimeout(WAIT)
        self.sock.connect((hub.host, hub.port))
        self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.buffer = b''
        assert self.element() == '< hi >'
        if channel is not None:
            self.send('< open ' + channel + ' >')
            assert self.element() == '< ok >'
        if rawmode:
            self.send('< rawmode >')
            assert self.element() == '< ok >'
            time.sleep(0.1)     # past the hub's RAW_SETTLE

    def send(self, text):
        """Write ``text`` as it is."""
        self.sock.sendall(text.encode('latin-1'))

    def element(self):
        """Return the next ``< ... >`` the hub sent."""
        while b'>' not in self.buffer:
            data = self.sock.recv(4096)
            assert data, 'the hub closed the connection'
            self.buffer += data
        end = self.buffer.index(b'>') + 1
        out, self.buffer = self.buffer[:end].decode(), self.buffer[end:]
        return out.strip()

    def close(self):
        """Close the socket."""
        self.sock.close()


@pytest.fixture
def hub():
    """Provide a hub on a free loopback port serving can0 and can1; stop it afterwards."""
    lines = []
    with BackgroundHub(channels=('can0', 'can1'), log=lines.append) as running:
        running.lines = lines
        yield running


# --- the pieces ------------------------------------------------------------------

def test_frame_format_is_socketcands():
    assert format_frame(0x123, False, bytes([0x1a, 0x22, 3, 0x44]), 23.424242) == \
        '< frame 123 23.424242 1A220344 >'
    assert format_frame(0x1AAAAAAA, True, b'', 1.5) == '< frame 1AAAAAAA 1.500000  >'
    assert format_frame(0x5, False, b'\x00', 0.0) == '< frame 005 0.000000 00 >'
    # ... and python-can parses each as the frame it is, empty data included
    for ident, ext, data in ((0x123, False, b'\x01\x02'), (0x1AAAAAAA, True, b''),
                             (0x7FF, False, bytes(range(8)))):
        msg = convert_ascii_message_to_can_message(format_frame(ident, ext, data, 2.25))
        assert (msg.arbitration_id, msg.is_extended_id, bytes(msg.data), msg.timestamp) == \
            (ident, ext, data, 2.25)


@pytest.mark.parametrize('line, expected', [
    ('send 123 0', (0x123, False, b'')),
    ('send 1AAAAAAA 2 1 f1', (0x1AAAAAAA, True, b'\x01\xf1')),
    ('send 7FF 8 0 1 2 3 4 5 6 FF', (0x7FF, False, bytes([0, 1, 2, 3, 4, 5, 6, 255]))),
    ('send 00000001 1 a', (1, True, b'\x0a')),
])
def test_parse_send_reads_what_python_can_and_socketcand_write(line, expected):
    assert parse_send(line.split()) == expected


@pytest.mark.parametrize('line, words', [
    ('send', 'identifier and a DLC'),
    ('send 12G 0', 'not hex'),
    ('send 800 0', 'above 7FF'),
    ('send 20000000 0', 'above 1FFFFFFF'),
    ('send 12345 0', '5 digits'),
    ('send 123 9', 'not 0 to 8'),
    ('send 123 2 1', 'DLC 2 but 1 data bytes'),
    ('send 123 1 123', 'not hex bytes'),
])
def test_parse_send_names_what_is_wrong(line, words):
    with pytest.raises(ValueError, match=words):
        parse_send(line.split())


def test_split_elements_keeps_an_element_cut_by_the_tcp_stream():
    items, rest = split_elements(b'< send 1 0 >< se')
    assert items == [('element', ' send 1 0 ')] and rest == b'< se'
    items, rest = split_elements(rest + b'nd 2 0 >')
    assert items == [('element', ' send 2 0 ')] and rest == b''
    items, rest = split_elements(b'junk< echo >< open < rawmode >')
    assert [kind for kind, _ in items] == ['error', 'element', 'error', 'element']
    items, rest = split_elements(b'< ' + b'x' * (MAX_ELEMENT + 10))
    assert items[0][0] == 'error' and rest == b''


# --- python-can's client ---------------------------------------------------------

def test_frames_both_ways_with_python_cans_client(hub):
    a, b = python_can_client(hub), python_can_client(hub)
    try:
        time.sleep(0.1)
        sent = [can.Message(arbitration_id=0x123, data=b'\x01\x02', is_extended_id=False),
                can.Message(arbitration_id=0x1ABCDEF0, data=bytes(range(8)),
                            is_extended_id=True),
                can.Message(arbitration_id=0x7FF, data=b'', is_extended_id=False)]
        for msg in sent:
            a.send(msg)
        b.send(can.Message(arbitration_id=0x00000001, data=b'\xff', is_extended_id=True))
        got = recv_all(b, 3)
        assert [(m.arbitration_id, m.is_extended_id, bytes(m.data)) for m in got] == \
            [(m.arbitration_id, m.is_extended_id, bytes(m.data)) for m in sent]
        back = recv_all(a, 1)[0]
        assert (back.arbitration_id, back.is_extended_id, bytes(back.data)) == \
            (1, True, b'\xff')
        assert nothing_more(a) == [] and nothing_more(b) == []     # no echo of one's own
    finally:
        a.shutdown()
        b.shutdown()


def test_the_wire_format_seen_by_a_raw_socket(hub):
    raw = RawClient(hub)
    bus = python_can_client(hub)
    try:
        time.sleep(0.1)
        bus.send(can.Message(arbitration_id=0x12, data=b'\xab\x01', is_extended_id=False))
        bus.send(can.Message(arbitration_id=0x1234567, data=b'', is_extended_id=True))
        first, second = raw.element(), raw.element()
        assert re.fullmatch(r'< frame 012 \d+\.\d{6} AB01 >', first), first
        assert re.fullmatch(r'< frame 01234567 \d+\.\d{6}  >', second), second
        raw.send('< echo >')
        assert raw.element() == '< echo >'
    finally:
        raw.close()
        bus.shutdown()


def test_a_frame_sent_in_pieces_arrives_whole(hub):
    raw = RawClient(hub)
    bus = python_can_client(hub)
    try:
        time.sleep(0.1)
        for piece in ('< se', 'nd 1AB', 'CDEF0 3 1 ', '2 3 >< send 5', '5 1 ff >'):
            raw.send(piece)
            time.sleep(0.02)
        got = recv_all(bus, 2)
        assert [(m.arbitration_id, m.is_extended_id, bytes(m.data)) for m in got] == \
            [(0x1ABCDEF0, True, b'\x01\x02\x03'), (0x55, False, b'\xff')]
    finally:
        raw.close()
        bus.shutdown()


def test_bad_lines_get_an_error_and_the_connection_goes_on(hub):
    raw = RawClient(hub, channel=None, rawmode=False)
    listener = python_can_client(hub)
    try:
        raw.send('< send 123 0 >')
        assert raw.element().startswith('< error ')        # no channel open yet
        raw.send('< open can7 >')
        reply = raw.element()
        assert reply.startswith('< error ') and 'can0 can1' in reply
        raw.send('< open can0 >')
        assert raw.element() == '< ok >'
        raw.send('< rawmode >')
        assert raw.element() == '< ok >'
        for bad in ('hello', '< >', '< frobnicate >', '< send 800 0 >', '< send 123 2 1 >',
                    '< send 123 1 zz >', '< open can1 >', '< ' + 'y' * (MAX_ELEMENT + 1) + ' >'):
            raw.send(bad)
            reply = raw.element()
            # in rawmode, an error python-can's client parses (an error frame of class 0x008)
            assert re.match(r'< error 008 \d+\.\d{6} ', reply), (bad, reply)
            parsed = convert_ascii_message_to_can_message(reply)
            assert parsed.is_error_frame and parsed.arbitration_id == 0x008
        raw.send('< send 321 1 7 >')
        msg = recv_all(listener, 1)[0]
        assert (msg.arbitration_id, bytes(msg.data)) == (0x321, b'\x07')
        assert hub.stats()['errors'] == 10
    finally:
        raw.close()
        listener.shutdown()


def test_many_clients_each_get_every_other_clients_frames(hub):
    buses = [python_can_client(hub) for _ in range(4)]
    other = python_can_client(hub, channel='can1')
    try:
        time.sleep(0.1)
        rounds = 25
        for k in range(rounds):
            for i, bus in enumerate(buses):
                bus.send(can.Message(arbitration_id=0x100 + i, data=bytes([k]),
                                     is_extended_id=False))
        for i, bus in enumerate(buses):
            got = recv_all(bus, rounds * (len(buses) - 1))
            for j in range(len(buses)):
                mine = [m.data[0] for m in got if m.arbitration_id == 0x100 + j]
                assert mine == ([] if j == i else list(range(rounds))), (i, j)
        assert nothing_more(other) == []        # another channel hears nothing of can0
    finally:
        for bus in buses + [other]:
            bus.shutdown()


def test_a_client_that_disconnects_mid_stream_stalls_no_one(hub):
    sender, reader = python_can_client(hub), python_can_client(hub)
    leaver = RawClient(hub)
    try:
        time.sleep(0.1)
        for k in range(200):
            sender.send(can.Message(arbitration_id=0x200, data=k.to_bytes(2, 'big'),
                                    is_extended_id=False))
            if k == 100:
                # abort: unread data and RST, as a killed process leaves it
                leaver.sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER,
                                       b'\x01\x00\x00\x00\x00\x00\x00\x00')
                leaver.close()
        got = recv_all(reader, 200)
        assert [int.from_bytes(m.data, 'big') for m in got] == list(range(200))
        deadline = time.monotonic() + WAIT
        while time.monotonic() < deadline and not any('disconnected' in line
                                                      for line in hub.lines):
            time.sleep(0.02)
        assert any(re.search(r'client 127\.0\.0\.1:\d+ disconnected from can0', line)
                   for line in hub.lines), hub.lines
    finally:
        sender.shutdown()
        reader.shutdown()


def test_a_stalled_client_drops_its_own_frames_only():
    with BackgroundHub(max_queue=4096) as small:
        stalled = RawClient(small, rcvbuf=4096)
        sender, reader = python_can_client(small), python_can_client(small)
        try:
            time.sleep(0.1)
            count = 10000       # ~400 kB of frames: far more than the stalled socket holds
            got = []
            for k in range(count):
                sender.send(can.Message(arbitration_id=0x300, data=k.to_bytes(4, 'big'),
                                        is_extended_id=False))
                msg = reader.recv(timeout=0.0)
                while msg is not None:
                    got.append(msg)
                    msg = reader.recv(timeout=0.0)
            got += recv_all(reader, count - len(got), wait=60.0)
            assert [int.from_bytes(m.data, 'big') for m in got] == list(range(count))
            assert small.stats()['dropped'] > 0
        finally:
            stalled.close()
            sender.shutdown()
            reader.shutdown()


# --- the executable ------------------------------------------------------------

def test_help_and_defaults(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(['can_hub', '--help'])
    assert exit_.value.code == 0
    text = capsys.readouterr().out
    assert text.startswith('usage: can_hub ')
    for words in ('--host', '127.0.0.1', '--port', '29536', '--channels', 'can0',
                  '--allow-remote'):
        assert words in text, words


def test_a_non_loopback_address_needs_allow_remote(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(['can_hub', '--host', '0.0.0.0'])
    assert exit_.value.code == 2
    assert '--host 0.0.0.0 is not a loopback address' in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(['can_hub', '--port', '70000'])


def test_ros_arguments_are_ignored_and_the_hubs_own_are_still_checked(capsys):
    # what ros2 launch appends to a <node>; an own argument after '--' still counts
    with pytest.raises(SystemExit) as exit_:
        main(['can_hub', '--ros-args', '-r', '__node:=can_hub', '--params-file', 'x.yaml',
              '--', '--port', '70000'])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert '--port 70000: expected 0 to 65535' in err and 'unrecognized' not in err
    assert 'ignored' in build_parser().epilog


@pytest.mark.timeout(60)
def test_the_executable_logs_clients_and_stops_cleanly_on_sigterm():
    # with the ROS arguments ros2 launch appends to a <node>, which the hub ignores
    proc = subprocess.Popen([sys.executable, '-m', 'clutch_actuator.can.hub', '--port', '0',
                             '--channels', 'can0', 'vcan1', '--ros-args', '-r',
                             '__node:=can_hub', '-r', '__ns:=/clutch', '--params-file',
                             '/nonexistent/launch_params.yaml'], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, cwd=str(ROOT),
                            env=dict(os.environ, PYTHONPATH=str(ROOT)), start_new_session=True)
    try:
        first = proc.stdout.readline()
        match = re.match(r'can_hub: listening on 127\.0\.0\.1:(\d+), channels can0 vcan1', first)
        assert match, first
        port = int(match.group(1))

        class Address:
            host, port = '127.0.0.1', int(match.group(1))
        bus = python_can_client(Address, channel='vcan1')
        assert re.match(r'can_hub: client 127\.0\.0\.1:\d+ opened vcan1',
                        proc.stdout.readline())
        bus.shutdown()
        assert 'disconnected from vcan1' in proc.stdout.readline()
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=20) == 0
        assert proc.stdout.read().startswith('can_hub: stopped (')
        with pytest.raises(OSError):
            socket.create_connection(('127.0.0.1', port), timeout=1.0)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)
