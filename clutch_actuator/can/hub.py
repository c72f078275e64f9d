# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
``can_hub``: a local CAN bus between processes, speaking socketcand's rawmode over TCP.

``ros2 run clutch_actuator can_hub [--host 127.0.0.1] [--port 29536] [--channels can0 ...]``
(or ``python -m clutch_actuator.can.hub``) serves the named channels to
python-can's ``socketcand`` interface: ``can_bridge`` and
``amplifier_emulator`` with ``can.interface`` 'socketcand' meet through it as
two processes, as they would through a real ``socketcand`` daemon in front of a
rig's ``can0``. It is an emulated bus, not a gateway: no CAN hardware, no bit
rate, no arbitration; a frame one client sends reaches every other client on
its channel, in the order the hub read them.

Protocol (socketcand's, see its ``doc/protocol.md``), one element ``< ... >``
at a time, in any TCP segmentation:

* on connect the hub sends ``< hi >``;
* ``< open CHANNEL >`` -> ``< ok >`` (a channel the hub serves), then
  ``< rawmode >`` -> ``< ok >``; ``< bcmmode >`` -> ``< ok >`` back;
  ``< echo >`` is echoed;
* ``< send ID DLC B0 B1 ... >`` (ID hex: up to 3 digits a standard 11-bit
  identifier, 8 digits an extended 29-bit one; DLC 0 to 8; each byte hex):
  the frame goes to every *other* client in rawmode on that channel as
  ``< frame ID SECONDS.MICROSECONDS DATA >`` (ID as ``%03X`` or ``%08X``,
  DATA uppercase hex without spaces, the hub's receive time; an empty DATA
  leaves two spaces, as socketcand writes it and python-can parses it);
* anything else gets ``< error ... >`` and is otherwise ignored: the hub and
  the connection go on. To a client in rawmode the error reads
  ``< error 008 SECONDS.MICROSECONDS TEXT >``: python-can's client parses every
  ``< error >`` in rawmode as an error frame (class 0x008, protocol
  violation) and fails for good on one it cannot parse.

A client that stops reading does not stall the others: at most
``--max-queue`` bytes wait for it in the hub (besides :data:`SEND_BUFFER` in
the kernel), frames beyond are dropped and counted (shown when it
disconnects). Frames for a client that has just switched to rawmode wait
:data:`RAW_SETTLE` seconds, so that its ``< ok >`` reaches it in a read of its
own (python-can's constructor compares that read with ``< ok >``).

The hub listens on a loopback address only (it has no authentication), unless
``--allow-remote``. It prints one line per client that opens a channel and one
when it disconnects (connections that never open a channel, such as the port
check of :func:`clutch_actuator.can.bus.check_server`, are only counted), and
exits cleanly on SIGINT or SIGTERM. It is no ROS node: ROS arguments
(``--ros-args ...``, which ``ros2 launch`` appends to every ``<node>``) are
ignored, so the launch file starts it as one.
"""

import argparse
import asyncio
from collections import Counter
import ipaddress
import signal
import socket
import sys
import threading
import time

DEFAULT_HOST = '127.0.0.1'
DEFAULT_PORT = 29536
DEFAULT_CHANNELS = ('can0',)
MAX_ELEMENT = 256
"""Longest element ``< ... >`` [characters]; a longer one is refused and skipped."""
MAX_QUEUE = 256 * 1024
"""Bytes that may wait for one client; frames for it beyond are dropped and counted."""
SEND_BUFFER = 64 * 1024
"""SO_SNDBUF of each client socket [bytes]: the kernel's own queue to a client stays short
(autotuned it grows to megabytes, seconds of stale frames for a slow client)."""
RAW_SETTLE = 0.05
"""Frames for a client wait this long [s] after its rawmode < ok > (then all are sent)."""
WRITE_CHUNK = 8192
"""Frames for one client are written together, at the end of each read or at this size."""
ERROR_CLASS = 0x008
"""Error class of a refusal sent to a rawmode client (SocketCAN's CAN_ERR_PROT)."""
SFF_MASK = 0x7FF
EFF_MASK = 0x1FFFFFFF


class ElementError(ValueError):
    """An element the hub cannot carry out; the text goes back as ``< error ... >``."""


def parse_send(tokens):
    """
    Parse the fields of ``< send ID DLC B0 ... >``; return ``(can_id, extended, data)``.

    :param tokens: the element's words, ``'send'`` first
    :raises ElementError: naming what was wrong
    """
    if len(tokens) < 3:
        raise ElementError('send needs an identifier and a DLC: < send ID DLC B0 ... >')
    ident, dlc_text, data_text = tokens[1], tokens[2], tokens[3:]
    try:
        can_id = int(ident, 16)
    except ValueError:
        raise ElementError(f'send: identifier {ident!r} is not hex') from None
    if len(ident) == 8:
        extended = True
        if can_id > EFF_MASK:
            raise ElementError(f'send: extended identifier {ident} above 1FFFFFFF')
    elif len(ident) <= 3:
        extended = False
        if can_id > SFF_MASK:
            raise ElementError(f'send: standard identifier {ident} above 7FF')
    else:
        raise ElementError(f'send: identifier {ident!r} has {len(ident)} digits (3 for a '
                           'standard, 8 for an extended identifier)')
    if len(dlc_text) != 1 or dlc_text not in '012345678':
        raise ElementError(f'send: DLC {dlc_text!r} is not 0 to 8')
    dlc = int(dlc_text)
    if len(data_text) != dlc:
        raise ElementError(f'send: DLC {dlc} but {len(data_text)} data bytes')
    try:
        data = bytes(int(b, 16) for b in data_text if len(b) <= 2)
    except ValueError:
        raise ElementError(f'send: data {" ".join(data_text)!r} is not hex bytes') from None
    if len(data) != dlc:
        raise ElementError(f'send: data {" ".join(data_text)!r} is not hex bytes')
    return can_id, extended, data


def _stamp(timestamp):
    usec = int(round(timestamp * 1e6))
    return f'{usec // 1000000}.{usec % 1000000:06d}'


def format_frame(can_id, extended, data, timestamp):
    """Return the rawmode ``< frame ... >`` element of one frame, as socketcand writes it."""
    ident = f'{can_id:08X}' if extended else f'{can_id:03X}'
    return f'< frame {ident} {_stamp(timestamp)} {data.hex().upper()} >'


def _clean(text, limit=120):
    text = ''.join(c if c.isprintable() and c not in '<>' else '?' for c in text)
    return text if len(text) <= limit else text[:limit - 3] + '...'


def format_error(text, rawmode, timestamp):
    """
    Return an ``< error ... >`` element; in rawmode one python-can parses as an error frame.

    :param text: what was wrong (``<``, ``>`` and control characters are replaced)
    :param rawmode: the client is in rawmode
    :param timestamp: time of the refusal [s]
    """
    if rawmode:
        return f'< error {ERROR_CLASS:03X} {_stamp(timestamp)} {_clean(text)} >'
    return f'< error {_clean(text)} >'


def split_elements(buffer):
    """
    Take the complete elements off the front of ``buffer``.

    :param buffer: bytes read so far
    :return: ``(items, rest)``: items are ``('element', text)`` (between ``<``
        and ``>``) or ``('error', text)`` (stray bytes, an element cut by
        another ``<`` or longer than :data:`MAX_ELEMENT`); rest waits for more
    """
    items = []
    pos = 0
    n = len(buffer)
    while pos < n:
        start = buffer.find(b'<', pos)
        if start < 0:
            stray = buffer[pos:].strip()
            if stray:
                items.append(('error', f'bytes outside < >: {stray[:40].decode("latin-1")!r}'))
            return items, b''
        stray = buffer[pos:start].strip()
        if stray:
            items.append(('error', f'bytes outside < >: {stray[:40].decode("latin-1")!r}'))
        end = buffer.find(b'>', start)
        inner = buffer.find(b'<', start + 1, n if end < 0 else end)
        if inner >= 0:
            items.append(('error', 'element without its closing >: '
                          f'{buffer[start:inner][:40].decode("latin-1")!r}'))
            pos = inner
            continue
        if end < 0:
            if n - start > MAX_ELEMENT:
                items.append(('error', f'element longer than {MAX_ELEMENT} characters'))
                return items, b''
            return items, buffer[start:]
        if end - start > MAX_ELEMENT:
            items.append(('error', f'element longer than {MAX_ELEMENT} characters'))
        else:
            items.append(('element', buffer[start + 1:end].decode('latin-1')))
        pos = end + 1
    return items, b''


class _Client(asyncio.Protocol):
    """One TCP connection: its state (no bus, bcm, raw), channel and counters."""

    def __init__(self, hub):
        self.hub = hub
        self.transport = None
        self.name = '?'
        self.state = 'no_bus'
        self.channel = None
        self.buffer = b''
        self.held = None            # frames waiting for RAW_SETTLE, or None
        self.held_size = 0
        self.pending = []           # frames of the current read, written at its end
        self.pending_size = 0
        self.counts = Counter()

    # --- asyncio.Protocol ----------------------------------------------------

    def connection_made(self, transport):
        self.transport = transport
        sock = transport.get_extra_info('socket')
        if sock is not None and sock.family in (socket.AF_INET, socket.AF_INET6):
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, SEND_BUFFER)
        peer = transport.get_extra_info('peername')
        self.name = f'{peer[0]}:{peer[1]}' if peer else '?'
        self.hub.clients.add(self)
        self.hub.stats['connections'] += 1
        self.write('< hi >')

    def data_received(self, data):
        self.buffer += data
        items, self.buffer = split_elements(self.buffer)
        for kind, text in items:
            if kind == 'error':
                self.refuse(text)
                continue
            try:
                self.handle(text.split())
            except ElementError as err:
                self.refuse(str(err))
        self.hub.flush()

    def connection_lost(self, exc):
        self.hub.clients.discard(self)
        if self.channel is None:
            self.hub.stats['connections_without_channel'] += 1
            return
        self.hub.log(f'client {self.name} disconnected from {self.channel} '
                     f'(sent {self.counts["sent"]}, received {self.counts["received"]}, '
                     f'dropped {self.counts["dropped"]}, errors {self.counts["errors"]})'
                     + (f': {exc}' if exc else ''))

    # --- elements ------------------------------------------------------------

    def handle(self, tokens):
        if not tokens:
            raise ElementError('empty element')
        command = tokens[0]
        if command == 'echo' and len(tokens) == 1:
            self.write('< echo >')
        elif self.state == 'no_bus':
            if command != 'open':
                raise ElementError(f'{command!r} before < open CHANNEL > (channels: '
                                   f'{" ".join(self.hub.channels)})')
            if len(tokens) != 2 or tokens[1] not in self.hub.channels:
                raise ElementError(f'open {" ".join(tokens[1:])!r}: this hub serves '
                                   f'{" ".join(self.hub.channels)}')
            self.channel = tokens[1]
            self.state = 'bcm'
            self.hub.log(f'client {self.name} opened {self.channel}')
            self.write('< ok >')
        elif command == 'rawmode' and len(tokens) == 1:
            self.write('< ok >')
            if self.state != 'raw':
                self.state = 'raw'
                self.held = []
                self.held_size = 0
                self.hub.loop.call_later(RAW_SETTLE, self.release)
        elif command == 'bcmmode' and len(tokens) == 1:
            self.state = 'bcm'
            self.held = None
            self.write('< ok >')
        elif command == 'send':
            can_id, extended, data = parse_send(tokens)
            self.counts['sent'] += 1
            self.hub.deliver(self, can_id, extended, data)
        elif command == 'open':
            raise ElementError(f'{self.channel} is open already (one channel a connection)')
        else:
            raise ElementError(f'unknown command {command!r} (this hub knows open, rawmode, '
                               'bcmmode, send, echo)')

    def refuse(self, text):
        self.counts['errors'] += 1
        self.hub.stats['errors'] += 1
        self.write(format_error(text, self.state == 'raw', time.time()))

    # --- writing -------------------------------------------------------------

    def write(self, element):
        if self.transport is not None and not self.transport.is_closing():
            self.transport.write(element.encode('ascii', 'replace'))

    def frame(self, element, size):
        """Queue one frame for this client, or drop it (counted) if too much waits."""
        if self.held is not None:
            if self.held_size + size > self.hub.max_queue:
                self.counts['dropped'] += 1
                self.hub.stats['dropped'] += 1
            else:
                self.held.append(element)
                self.held_size += size
            return
        transport = self.transport
        if transport is None or transport.is_closing():
            return
        if self.pending_size + size > self.hub.write_chunk:
            self.write_pending()
        if transport.get_write_buffer_size() + self.pending_size + size > self.hub.max_queue:
            self.counts['dropped'] += 1
            self.hub.stats['dropped'] += 1
            return
        if not self.pending:
            self.hub.dirty.append(self)
        self.pending.append(element)
        self.pending_size += size
        self.counts['received'] += 1

    def write_pending(self):
        """Write the frames queued by :meth:`frame` in one go."""
        if not self.pending:
            return
        pending, self.pending, self.pending_size = self.pending, [], 0
        if pending and self.transport is not None and not self.transport.is_closing():
            self.transport.write(b''.join(pending))

    def release(self):
        held, self.held = self.held, None
        for element in held or ():
            self.frame(element, len(element))
        self.hub.flush()


class Hub:
    """
    The hub's state: served channels, connected clients, counters; runs on an asyncio loop.

    :param channels: channel names served (``can0``)
    :param log: ``callable(line)`` for the connect / disconnect lines
    :param max_queue: bytes that may wait for one client
    """

    def __init__(self, channels=DEFAULT_CHANNELS, log=None, max_queue=MAX_QUEUE):
        """Create the hub (call :meth:`start` on a running loop)."""
        self.channels = tuple(channels)
        if not self.channels:
            raise ValueError('a hub serves at least one channel')
        self.log = log or (lambda line: None)
        self.max_queue = int(max_queue)
        self.write_chunk = min(WRITE_CHUNK, self.max_queue // 2)
        self.clients = set()
        self.dirty = []             # clients with frames to write at the end of this read
        self.stats = Counter()
        self.server = None
        self.loop = None
        self.address = None

    async def start(self, host=DEFAULT_HOST, port=DEFAULT_PORT):
        """Listen on ``host:port`` (port 0: a free one); return the bound (host, port)."""
        self.loop = asyncio.get_running_loop()
        self.server = await self.loop.create_server(lambda: _Client(self), host, port,
                                                    reuse_address=True)
        self.address = self.server.sockets[0].getsockname()[:2]
        return self.address

    def deliver(self, sender, can_id, extended, data):
        """Send one frame to every other rawmode client on the sender's channel."""
        self.stats['frames'] += 1
        element = format_frame(can_id, extended, data, time.time()).encode('ascii')
        for client in self.clients:
            if client is not sender and client.state == 'raw' and \
                    client.channel == sender.channel:
                client.frame(element, len(element))

    def flush(self):
        """Write every client's queued frames (one write per client and read)."""
        dirty, self.dirty = self.dirty, []
        for client in dirty:
            client.write_pending()

    async def close(self):
        """Stop listening and close every connection."""
        if self.server is not None:
            self.server.close()
        for client in list(self.clients):
            if client.transport is not None:
                client.transport.close()
        if self.server is not None:
            await self.server.wait_closed()
        await asyncio.sleep(0)


class BackgroundHub:
    """
    A :class:`Hub` on its own thread and loop (tests, benchmarks); a context manager.

    :param channels: channel names served
    :param host: listen address
    :param port: TCP port (0: a free one, see :attr:`port`)
    :param kwargs: passed to :class:`Hub`
    """

    def __init__(self, channels=DEFAULT_CHANNELS, host=DEFAULT_HOST, port=0, **kwargs):
        """Start the hub; return once it listens."""
        self.hub = Hub(channels, **kwargs)
        self.loop = asyncio.new_event_loop()
        started = threading.Event()
        failure = []

        def run():
            asyncio.set_event_loop(self.loop)
            try:
                self.loop.run_until_complete(self.hub.start(host, port))
            except OSError as err:
                failure.append(err)
                started.set()
                return
            started.set()
            self.loop.run_forever()
            self.loop.run_until_complete(self.hub.close())
            self.loop.close()

        self.thread = threading.Thread(target=run, name='can_hub', daemon=True)
        self.thread.start()
        started.wait()
        if failure:
            self.thread.join()
            raise failure[0]
        self.host, self.port = self.hub.address

    def call(self, function, *args):
        """Run ``function(*args)`` on the hub's loop; return its result."""
        done = threading.Event()
        out = []

        def run():
            out.append(function(*args))
            done.set()
        self.loop.call_soon_threadsafe(run)
        done.wait()
        return out[0]

    def stats(self):
        """Return a copy of the hub's counters."""
        return self.call(lambda: Counter(self.hub.stats))

    def stop(self):
        """Close every connection and stop the thread (idempotent)."""
        if self.thread.is_alive():
            self.loop.call_soon_threadsafe(self.loop.stop)
            self.thread.join()

    def __enter__(self):
        """Return the running hub."""
        return self

    def __exit__(self, *exc):
        """Stop it."""
        self.stop()


def loopback_only(host, port):
    """Return True if every address ``host`` resolves to is a loopback address."""
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except socket.gaierror:
        return False
    return bool(infos) and all(ipaddress.ip_address(info[4][0].split('%')[0]).is_loopback
                               for info in infos)


def build_parser():
    """Return the command-line parser of ``can_hub``."""
    parser = argparse.ArgumentParser(
        prog='can_hub', formatter_class=argparse.RawDescriptionHelpFormatter,
        description=' '.join(__doc__.strip().split('\n\n')[0].split()).replace('``', ''),
        epilog='Clients: python-can\'s interface "socketcand", e.g. can_bridge and\n'
               'amplifier_emulator with the overlay config/socketcand.yaml after the params\n'
               'file (can.interface socketcand, can.channel can0, can.host 127.0.0.1,\n'
               'can.port 29536), or bringup --backend can --can-transport socketcand.\n'
               'ROS arguments (--ros-args ... [--], as ros2 launch appends them to a\n'
               '<node>) are ignored: the hub is no ROS node. Params file: none read.')
    parser.add_argument('--host', default=DEFAULT_HOST,
                        help=f'listen address (default {DEFAULT_HOST}; a non-loopback address '
                        'needs --allow-remote)')
    parser.add_argument('--port', type=int, default=DEFAULT_PORT,
                        help=f'TCP port (default {DEFAULT_PORT}; 0: a free one, printed)')
    parser.add_argument('--channels', nargs='+', default=list(DEFAULT_CHANNELS),
                        metavar='NAME', help='channels served (default: can0)')
    parser.add_argument('--allow-remote', action='store_true',
                        help='listen on a non-loopback address: anyone who reaches it can '
                        'send frames (the hub has no authentication)')
    parser.add_argument('--max-queue', type=int, default=MAX_QUEUE, metavar='BYTES',
                        help=f'bytes that may wait for one client before its frames are '
                        f'dropped (default {MAX_QUEUE})')
    return parser


async def _serve(opts):
    hub = Hub(opts.channels, log=lambda line: print(f'can_hub: {line}', flush=True),
              max_queue=opts.max_queue)
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for signum in (signal.SIGINT, signal.SIGTERM):
        # before the line that says it listens: a stop right after it ends cleanly too
        loop.add_signal_handler(signum, stop.set)
    host, port = await hub.start(opts.host, opts.port)
    print(f'can_hub: listening on {host}:{port}, channels {" ".join(hub.channels)}',
          flush=True)
    await stop.wait()
    await hub.close()
    stats = hub.stats
    print(f'can_hub: stopped ({stats["connections"]} connections, {stats["frames"]} frames, '
          f'{stats["dropped"]} dropped, {stats["errors"]} errors)', flush=True)


def main(args=None):
    """Run ``can_hub`` until SIGINT or SIGTERM; return the exit code."""
    from clutch_actuator.nodes.cli import non_ros_args     # no ROS imported
    # ros2 launch appends --ros-args -r __node:=... -r __ns:=... to a <node>: not ours.
    argv = non_ros_args(sys.argv if args is None else list(args))[1:]
    parser = build_parser()
    opts = parser.parse_args(argv)
    if not 0 <= opts.port <= 65535:
        parser.error(f'--port {opts.port}: expected 0 to 65535')
    if opts.max_queue < 1024:
        parser.error(f'--max-queue {opts.max_queue}: expected at least 1024 bytes')
    if not opts.allow_remote and not loopback_only(opts.host, opts.port):
        parser.error(f'--host {opts.host} is not a loopback address: the hub has no '
                     'authentication, so anyone who reaches it could drive the actuator; '
                     'give --allow-remote to listen there anyway')
    try:
        asyncio.run(_serve(opts))
    except OSError as err:
        print(f'can_hub: cannot listen on {opts.host}:{opts.port}: {err.strerror or err}',
              file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    raise SystemExit(main(sys.argv))
