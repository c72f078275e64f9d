# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Opening the CAN bus and loading the protocol, for ``can_bridge`` and ``amplifier_emulator``.

No ROS here. :func:`open_bus` opens a python-can bus and raises
:class:`~clutch_actuator.core.errors.ParameterError` naming the parameter that
was wrong; :func:`load_protocol` reads the DBC file and the name mapping.

Interfaces, by where the two sides run:

* ``virtual``: python-can's in-process bus. It reaches only buses of the same
  process (``bringup --backend can`` puts the bridge and the emulator there).
  Two processes on 'virtual' never meet: :func:`virtual_peers` tells a node
  that nobody else in its process is on its channel, and
  :data:`VIRTUAL_ONLY_IN_PROCESS` is the text it adds to its warning.
* ``socketcand``: python-can's client of the socketcand protocol over TCP
  (``can.host``, ``can.port``; ``can.channel`` is the CAN channel the server
  serves, e.g. ``can0``). The same configuration reaches a real
  ``socketcand`` daemon in front of a rig's ``can0`` or the local hub
  ``can_hub`` (:mod:`clutch_actuator.can.hub`) between processes on one
  machine. :class:`SocketcandBus` wraps python-can's client where it needs it
  (see its docstring).
* ``socketcan``: a real (or vcan) ``can0`` of this machine's kernel.
* ``replay``: a recorded raw CAN log played back in lockstep with the sends
  (``can.channel`` is the log's path; :class:`~clutch_actuator.can.canlog.ReplayBus`).

``can.log_file`` (:data:`CAN_LOG_PARAMETERS`, '' for none) makes
:func:`open_configured_bus` wrap the bus in a
:class:`~clutch_actuator.can.canlog.LoggingBus`: every frame sent and received
goes to that file through python-can's writers, the extension picking the
format (``.blf``, ``.asc``, ``.log`` candump, ...).
"""

import logging
from pathlib import Path
import socket
import struct
import threading
import time

import can
from can.interfaces import virtual
from can.interfaces.socketcand import socketcand as _python_can_socketcand
from can.interfaces.socketcand import SocketCanDaemonBus
from can.interfaces.socketcand.socketcand import convert_can_message_to_ascii_message
from clutch_actuator.can.canlog import (
    check_log_path, LoggingBus, REPLAY_INTERFACE, ReplayBus, unwrap)
from clutch_actuator.can.protocol import COMMAND, ENCODER, Protocol
from clutch_actuator.core.errors import ParameterError
import yaml

DEFAULT_HOST = '127.0.0.1'
"""Default ``can.host``: the local hub (``can_hub``) on this machine."""
DEFAULT_PORT = 29536
"""Default ``can.port``: socketcand's customary TCP port, and the hub's default."""
REFUSED_INTERFACES = {'udp_multicast': 'its traffic leaves the loopback interface'}
"""python-can interfaces :func:`open_bus` refuses, with the reason."""
PROBE_TIMEOUT = 0.5
"""Longest wait [s] for the TCP connect that checks a socketcand server listens."""
HANDSHAKE_TIMEOUT = 2.0
"""Longest wait [s] for each of the server's answers (< hi >, < ok >) when opening."""
HANDSHAKE_ATTEMPTS = 3
"""Handshakes :func:`open_bus` tries: a frame that follows the server's last < ok > at once
is read with it, and python-can then refuses the answer."""
CONNECT_RETRY = 0.1
"""Period [s] of the connect tries while ``can.connect_wait`` lasts."""
SEND_TIMEOUT = 0.5
"""Longest a send may block [s] on a server that stopped reading (then: connection lost)."""
HUB_HINT = ('start the local hub with `ros2 run clutch_actuator can_hub` (or '
            '`python -m clutch_actuator.can.hub`), or point can.host / can.port at the '
            "rig's socketcand daemon")
VIRTUAL_ONLY_IN_PROCESS = (
    "can.interface 'virtual' reaches only buses in the same process: a device or "
    'bridge started as another process never meets it; across processes use '
    "can.interface 'socketcand' with a can_hub (`ros2 run clutch_actuator can_hub`) "
    'and the same can.channel on both sides (the overlay config/socketcand.yaml sets '
    "both nodes to the hub's can0)")

# (name, default, description, unit, range) of the socketcand parameters, for the
# ParamSpecs of both nodes (they matter only for can.interface 'socketcand').
SOCKETCAND_PARAMETERS = [
    ('can.host', DEFAULT_HOST, "socketcand server (interface 'socketcand' only): the "
     "local can_hub at 127.0.0.1, or the host of the rig's socketcand daemon", '-', None),
    ('can.port', DEFAULT_PORT, "TCP port of the socketcand server (interface 'socketcand' "
     'only)', '-', (1, 65535)),
    ('can.connect_wait', 0.0, "interface 'socketcand': at start, wait up to this long for "
     'the server to listen (a can_hub started beside the node, as the launch file does); '
     '0: fail at once', 's', (0.0, 60.0)),
]

# (name, default, description, unit, range) of the raw CAN log, for can_bridge's ParamSpecs.
CAN_LOG_PARAMETERS = [
    ('can.log_file', '', "raw CAN log of every frame sent and received ('': none); the "
     "extension picks python-can's writer: .blf, .asc, .log (candump), .csv, .trc, ... "
     '(a relative path is relative to the working directory)', '-', None),
]

_SOCKETCAND_LOGGER = 'can.interfaces.socketcand.socketcand'
_INCOMPLETE = 'Got incomplete message'
_RECEIVE_FAILED = 'Failed to receive'


class BusConnectionLost(can.CanOperationError):
    """The connection to the socketcand server is gone: the bus must be closed and reopened."""


class _CountingFilter(logging.Filter):
    """Hide python-can's log records that start with ``prefix`` and count them instead."""

    def __init__(self, prefix):
        super().__init__()
        self.prefix = prefix
        self.count = 0

    def filter(self, record):  # noqa: A003 (logging's name)
        if record.getMessage().startswith(self.prefix):
            self.count += 1
            return False
        return True


SPLIT_READS = _CountingFilter(_INCOMPLETE)
"""
Counts (``SPLIT_READS.count``) the TCP reads python-can found ending inside a frame.

python-can's socketcand client logs "Got incomplete message" (at WARNING, once per
TCP read that ended inside a frame) and keeps the partial frame for the next read:
no frame is lost, so at 1 kHz it is noise, not news.
"""
RECEIVE_FAILURES = _CountingFilter(_RECEIVE_FAILED)
"""
Counts python-can's "Failed to receive: ..." records (ERROR, with a traceback).

It logs one when the server goes away, then raises; :class:`SocketcandBus` turns
the error into :class:`BusConnectionLost` with the same reason, which the node
reports in its own words (the FAULT, the reopen): the traceback would only repeat it.
"""
for _filter in (SPLIT_READS, RECEIVE_FAILURES):
    logging.getLogger(_SOCKETCAND_LOGGER).addFilter(_filter)

_DEFAULT_TIMEOUT_LOCK = threading.Lock()


def packaged_dbc_path():
    """Return ``clutch_actuator.dbc`` next to the packaged ``clutch_actuator.yaml``."""
    from clutch_actuator.core.config import default_config_path
    return default_config_path().parent / 'clutch_actuator.dbc'


def _connect_once(sock, host, port):
    """Connect ``sock`` once (python-can's ``connect_to_server`` retries for 10 s)."""
    sock.connect((host, port))


def check_server(host, port, timeout=PROBE_TIMEOUT, wait=0.0):
    """
    Check that a TCP server listens at ``host:port``; raise :class:`ParameterError` if not.

    python-can's socketcand constructor retries a refused connect in a busy
    loop for 10 s; this short connect (closed at once) fails in ``timeout``.

    :param host: host name or address
    :param port: TCP port
    :param timeout: longest wait for one connect [s]
    :param wait: try again every :data:`CONNECT_RETRY` s for this long [s] before failing
        (a server started at the same time, by a launch file)
    """
    deadline = time.monotonic() + max(0.0, float(wait))
    while True:
        try:
            with socket.create_connection((host, int(port)), timeout=timeout):
                return
        except OSError as err:
            if time.monotonic() + CONNECT_RETRY <= deadline:
                time.sleep(CONNECT_RETRY)
                continue
            reason = err.strerror or str(err) or type(err).__name__
            waited = f', for {wait:g} s' if wait > 0.0 else ''
            raise ParameterError('can.port', int(port),
                                 f'a socketcand server listening at {host}:{port} '
                                 f'({reason}{waited}); {HUB_HINT}') from err


class SocketcandBus(SocketCanDaemonBus):
    """
    python-can's socketcand client, with the failures a node can act on made explicit.

    * Before connecting, :func:`check_server` (python-can would busy-loop 10 s
      on a refused connect), then one connect only (a server gone between the
      check and the connect fails at once); the server's greeting and answers
      are awaited at most :data:`HANDSHAKE_TIMEOUT` each (python-can would wait
      forever on a server that accepts and says nothing).
    * Every failure of the connection raises :class:`BusConnectionLost` (a
      ``can.CanOperationError``), raised from the original error: python-can
      raises plain ``OSError`` (``BrokenPipeError``, ``ConnectionResetError``)
      from ``send``, and reports a connection the server closed as "no frame"
      for ever; a line it could not parse stays in its buffer and fails every
      later receive. The caller closes the bus and opens a new one.
    * TCP_NODELAY and TCP_QUICKACK (python-can's ``tcp_tune``): without them a
      sample's frames wait for delayed acknowledgements.
    * A TCP read that ends inside a frame: python-can keeps the piece and
      completes the frame on the next read, nothing is lost; its warning is
      counted in :data:`SPLIT_READS` instead of printed. Its "Failed to
      receive" error (with a traceback) when the server goes away is counted
      in :data:`RECEIVE_FAILURES`: the :class:`BusConnectionLost` raised
      instead carries the reason.

    Error frames: socketcand's rawmode has no command to send one, so python-can
    sends an error frame as a data frame with the error class as identifier.
    A real daemon reports the controller's error frames as ``< error ... >``,
    which python-can turns into error frames.
    """

    def __init__(self, channel, host=DEFAULT_HOST, port=DEFAULT_PORT, connect_wait=0.0,
                 **kwargs):
        """
        Connect, open ``channel`` and switch to rawmode.

        :param channel: CAN channel the server serves (``can0``)
        :param host: server host
        :param port: server TCP port
        :param connect_wait: wait up to this long for the server to listen [s]
        :raises ParameterError: nothing listens at host:port
        :raises BusConnectionLost: the server did not answer as socketcand does
        """
        self.endpoint = f'{host}:{port}'
        check_server(host, port, wait=connect_wait)
        with _DEFAULT_TIMEOUT_LOCK:
            # python-can creates and uses its socket inside the constructor: the
            # default timeout is the only way to bound its blocking reads there.
            previous = socket.getdefaulttimeout()
            socket.setdefaulttimeout(HANDSHAKE_TIMEOUT)
            # One connect: python-can's loop retries a refused one for 10 s on the same
            # socket, which then fails with ECONNABORTED every time (a server that went
            # away between check_server and this, e.g. a hub being killed).
            retrying = _python_can_socketcand.connect_to_server
            _python_can_socketcand.connect_to_server = _connect_once
            try:
                super().__init__(channel, host, int(port), tcp_tune=True, **kwargs)
            except can.CanError as err:
                self._close_socket()
                raise BusConnectionLost(f'socketcand {self.endpoint}: handshake for '
                                        f'channel {channel!r} failed ({err})') from err
            except OSError as err:
                self._close_socket()
                raise BusConnectionLost(f'socketcand {self.endpoint}: no answer '
                                        f'({type(err).__name__}: {err})') from err
            finally:
                _python_can_socketcand.connect_to_server = retrying
                socket.setdefaulttimeout(previous)
        self._sock = getattr(self, '_SocketCanDaemonBus__socket')
        # Blocking again (a Python timeout would make every read wait in select
        # first), with the kernel's send timeout for a server that stopped reading.
        self._sock.settimeout(None)
        seconds = int(SEND_TIMEOUT)
        self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDTIMEO, struct.pack(
            'll', seconds, int(round((SEND_TIMEOUT - seconds) * 1e6))))

    def _close_socket(self):
        sock = getattr(self, '_SocketCanDaemonBus__socket', None)
        if sock is not None:
            sock.close()

    def send(self, msg, timeout=None):
        """Send one frame; :class:`BusConnectionLost` if the connection failed."""
        try:
            super().send(msg, timeout)
        except OSError as err:
            raise BusConnectionLost(f'socketcand {self.endpoint}: send failed '
                                    f'({type(err).__name__}: {err})') from err

    def send_many(self, messages):
        """
        Send frames in one TCP write (one segment, one wake-up of the server), in order.

        :raises BusConnectionLost: the connection failed (some or none of them went out)
        """
        text = ''.join(convert_can_message_to_ascii_message(m) for m in messages)
        try:
            self._sock.sendall(text.encode('ascii'))
            self._sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_QUICKACK, 1)
        except OSError as err:
            raise BusConnectionLost(f'socketcand {self.endpoint}: send failed '
                                    f'({type(err).__name__}: {err})') from err

    def _recv_internal(self, timeout):
        try:
            message, filtered = super()._recv_internal(timeout)
        except (can.CanError, OSError) as err:
            cause = err.__cause__ if isinstance(err, can.CanError) and err.__cause__ else err
            raise BusConnectionLost(f'socketcand {self.endpoint}: receive failed '
                                    f'({type(cause).__name__}: '
                                    f'{str(cause).splitlines()[0] if str(cause) else ""})'
                                    ) from err
        if message is None and self._closed_by_server():
            raise BusConnectionLost(f'socketcand {self.endpoint} closed the connection')
        return message, filtered

    def _closed_by_server(self):
        """Return True when the server closed (or reset) the connection."""
        try:
            data = self._sock.recv(1, socket.MSG_PEEK | socket.MSG_DONTWAIT)
        except (BlockingIOError, InterruptedError):
            return False
        except OSError:
            return True
        return data == b''


def open_bus(interface, channel, bitrate, host=DEFAULT_HOST, port=DEFAULT_PORT,
             connect_wait=0.0):
    """
    Open a python-can bus; raise :class:`ParameterError` naming the bad parameter.

    :param interface: python-can interface name, or ``'replay'`` (a recorded log,
        :class:`~clutch_actuator.can.canlog.ReplayBus`)
    :param channel: channel name (for 'replay' the log's path)
    :param bitrate: bit rate [bit/s] (ignored by 'virtual' and 'socketcand': a
        socketcand server's bus has its bit rate set on the server's host)
    :param host: socketcand server host (interface 'socketcand' only)
    :param port: socketcand server TCP port (interface 'socketcand' only)
    :param connect_wait: wait up to this long for the socketcand server to listen [s]
    """
    if interface in REFUSED_INTERFACES:
        raise ParameterError('can.interface', interface,
                             f'another interface ({REFUSED_INTERFACES[interface]})')
    if interface == REPLAY_INTERFACE:
        return ReplayBus(channel)
    if interface not in can.VALID_INTERFACES:
        raise ParameterError('can.interface', interface,
                             'one of ' + ', '.join(sorted(set(can.VALID_INTERFACES) -
                                                          set(REFUSED_INTERFACES)
                                                          | {REPLAY_INTERFACE})))
    if interface == 'socketcand':
        for attempt in range(HANDSHAKE_ATTEMPTS):
            try:
                return SocketcandBus(channel, host, port, connect_wait)
            except BusConnectionLost as err:
                failure = err
        raise ParameterError('can.channel', channel,
                             f'a channel the socketcand server at {host}:{port} serves '
                             f'({failure})') from failure
    kwargs = {'interface': interface, 'channel': channel}
    if interface != 'virtual':
        kwargs['bitrate'] = int(bitrate)
    try:
        return can.Bus(**kwargs)
    except (can.CanError, OSError, ValueError, ImportError) as err:
        detail = ' '.join(str(err).split()) or type(err).__name__
        raise ParameterError('can.channel', channel,
                             f'a channel {interface} can open ({detail})') from err


def open_configured_bus(values, at_start=False):
    """
    Open the bus of a node's ``can.*`` parameters (see :func:`open_bus`).

    With a non-empty ``can.log_file`` the bus is a
    :class:`~clutch_actuator.can.canlog.LoggingBus` writing that file (checked
    before the bus opens). Opened again with the same ``values`` (a node
    reopening its bus after a lost connection, or configure after cleanup),
    the log goes on: appended, or for a format python-can cannot append to the
    next ``<stem>.<n><ext>``; another node (a new run) starts a new file.

    :param values: dict with ``can.interface``, ``can.channel``, ``can.bitrate``,
        ``can.host``, ``can.port``, ``can.connect_wait`` and ``can.log_file`` (the last
        four optional)
    :param at_start: the node starts: wait ``can.connect_wait`` for a socketcand server
        (a reopen or an activate answers at once instead)
    :raises ParameterError: naming the parameter that was wrong
    """
    log_file = values.get('can.log_file', '')
    if log_file:
        check_log_path(log_file)
    wait = values.get('can.connect_wait', 0.0) if at_start else 0.0
    bus = open_bus(values['can.interface'], values['can.channel'], values['can.bitrate'],
                   values.get('can.host', DEFAULT_HOST), values.get('can.port', DEFAULT_PORT),
                   wait)
    if not log_file:
        return bus
    channel = None if values['can.interface'] == REPLAY_INTERFACE else values['can.channel']
    try:
        return LoggingBus(bus, log_file, channel=channel, owner=values)
    except ParameterError:
        bus.shutdown()
        raise


def is_connection_lost(err):
    """Return True for an error after which the bus must be reopened (a lost connection)."""
    return isinstance(err, BusConnectionLost)


def virtual_peers(bus):
    """
    Return how many other buses of this process share a 'virtual' bus's channel.

    None for another interface (its peers cannot be counted from here).

    :param bus: an open python-can bus (a LoggingBus: the bus it wraps)
    """
    bus = unwrap(bus)
    if not isinstance(bus, virtual.VirtualBus):
        return None
    with virtual.channels_lock:
        listeners = virtual.channels.get(bus.channel_id, [])
        return max(0, len(listeners) - 1)


def load_protocol(dbc_file, mapping_file=''):
    """
    Load the DBC and the mapping; raise :class:`ParameterError` naming the bad parameter.

    :param dbc_file: DBC path ('' for the packaged one)
    :param mapping_file: YAML mapping path ('' for the default mapping)
    """
    path = Path(dbc_file) if dbc_file else packaged_dbc_path()
    if not path.is_file():
        raise ParameterError('dbc_file', str(path), 'an existing DBC file')
    mapping = None
    if mapping_file:
        try:
            mapping = yaml.safe_load(Path(mapping_file).read_text())
        except (OSError, yaml.YAMLError) as err:
            raise ParameterError('can.mapping_file', mapping_file,
                                 f'a readable YAML mapping ({type(err).__name__})') from err
    try:
        protocol = Protocol(path, mapping)
    except ValueError as err:
        where = 'can.mapping_file' if mapping_file else 'dbc_file'
        raise ParameterError(where, mapping_file or str(path),
                             ' '.join(str(err).split())) from err
    for name in (COMMAND, ENCODER):
        if not protocol.has(name):
            raise ParameterError('dbc_file', str(path), f'a database with {name!r}')
    return protocol
