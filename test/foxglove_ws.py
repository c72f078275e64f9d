# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
A minimal client of the Foxglove WebSocket protocol (stdlib only), for tests and benches.

What a Foxglove app does on connect, and no more: the RFC 6455 opening
handshake offering the subprotocols ``foxglove.websocket.v1`` and
``foxglove.sdk.v1`` (the SDK's server takes the second); the server's text
frames (``serverInfo``, ``advertise``, ``unadvertise``, ``status``) as JSON;
``subscribe`` / ``unsubscribe`` requests; binary "Message Data" frames (opcode
byte 1, subscription id uint32 LE, log time uint64 LE ns, payload). Client
frames are masked as RFC 6455 requires; pings are answered. ``send_raw`` sends
any bytes, for tests of a client that misbehaves.
"""

import base64
import hashlib
import json
import os
import socket
import struct
import time

#: What the Foxglove app offers: the protocol's first name and its current one (the SDK's
#: server accepts only the latter; the frames are the same).
SUBPROTOCOLS = ('foxglove.websocket.v1', 'foxglove.sdk.v1')
_GUID = '258EAFA5-E914-47DA-95CA-C5AB0DC85B11'

OP_CONTINUATION, OP_TEXT, OP_BINARY, OP_CLOSE, OP_PING, OP_PONG = 0x0, 0x1, 0x2, 0x8, 0x9, 0xA
MESSAGE_DATA = 0x01     # first byte of a server binary frame carrying a message


class ProtocolError(Exception):
    """The server answered something the protocol does not allow."""


class Closed(Exception):
    """The server closed the connection."""


class FoxgloveClient:
    """One connection to a Foxglove WebSocket server."""

    def __init__(self, host, port, timeout=10.0, subprotocols=SUBPROTOCOLS):
        """
        Connect and complete the handshake.

        :param host: server address, e.g. ``127.0.0.1``
        :param port: TCP port
        :param timeout: socket timeout [s] for the handshake and every read
        :param subprotocols: the ``Sec-WebSocket-Protocol`` values offered
        :raises ProtocolError: the server refused the upgrade, or chose no offered subprotocol
        """
        self.sock = socket.create_connection((host, port), timeout=timeout)
        self._buffer = b''
        self.server_info = None
        self.channels = {}          # channel id -> advertised channel (dict)
        self.statuses = []
        self._next_sub = 1
        self.subscriptions = {}     # subscription id -> channel id
        key = base64.b64encode(os.urandom(16)).decode()
        request = (f'GET / HTTP/1.1\r\nHost: {host}:{port}\r\nUpgrade: websocket\r\n'
                   f'Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n'
                   f'Sec-WebSocket-Version: 13\r\n'
                   f'Sec-WebSocket-Protocol: {", ".join(subprotocols)}\r\n\r\n')
        self.sock.sendall(request.encode())
        head = self._read_until(b'\r\n\r\n').decode('latin-1')
        lines = head.split('\r\n')
        if ' 101 ' not in lines[0] + ' ':
            body = self._buffer.decode('latin-1', errors='replace')
            raise ProtocolError(f'upgrade refused: {lines[0]!r} {body!r}')
        headers = {}
        for line in lines[1:]:
            name, _, value = line.partition(':')
            headers[name.strip().lower()] = value.strip()
        accept = base64.b64encode(hashlib.sha1((key + _GUID).encode()).digest()).decode()
        if headers.get('sec-websocket-accept') != accept:
            raise ProtocolError('wrong Sec-WebSocket-Accept')
        chosen = headers.get('sec-websocket-protocol')
        if chosen not in subprotocols:
            raise ProtocolError(f'subprotocol {chosen!r}: not one of {", ".join(subprotocols)}')
        self.subprotocol = chosen

    # -- frames ------------------------------------------------------------------

    def _read_exact(self, n):
        while len(self._buffer) < n:
            chunk = self.sock.recv(max(65536, n - len(self._buffer)))
            if not chunk:
                raise Closed('connection closed by the server')
            self._buffer += chunk
        out, self._buffer = self._buffer[:n], self._buffer[n:]
        return out

    def _read_until(self, marker):
        while marker not in self._buffer:
            chunk = self.sock.recv(4096)
            if not chunk:
                raise Closed('connection closed during the handshake')
            self._buffer += chunk
        head, _, self._buffer = self._buffer.partition(marker)
        return head

    def send_frame(self, opcode, payload, fin=True):
        """Send one masked frame."""
        header = bytes([(0x80 if fin else 0) | opcode])
        n = len(payload)
        if n < 126:
            header += bytes([0x80 | n])
        elif n < 1 << 16:
            header += bytes([0x80 | 126]) + struct.pack('>H', n)
        else:
            header += bytes([0x80 | 127]) + struct.pack('>Q', n)
        mask = os.urandom(4)
        masked = bytes(b ^ mask[i % 4] for i, b in enumerate(payload))
        self.sock.sendall(header + mask + masked)

    def send_raw(self, data):
        """Send bytes as they are (no framing): for tests of a misbehaving client."""
        self.sock.sendall(data)

    def read_frame(self):
        """Return the next data frame as (opcode, payload); answers pings, raises on close."""
        pieces, first_opcode = [], None
        while True:
            b0, b1 = self._read_exact(2)
            fin, opcode = b0 & 0x80, b0 & 0x0F
            n = b1 & 0x7F
            if n == 126:
                n = struct.unpack('>H', self._read_exact(2))[0]
            elif n == 127:
                n = struct.unpack('>Q', self._read_exact(8))[0]
            mask = self._read_exact(4) if b1 & 0x80 else None
            payload = self._read_exact(n)
            if mask is not None:
                payload = bytes(b ^ mask[i % 4] for i, b in enumerate(payload))
            if opcode == OP_PING:
                self.send_frame(OP_PONG, payload)
                continue
            if opcode == OP_PONG:
                continue
            if opcode == OP_CLOSE:
                code = struct.unpack('>H', payload[:2])[0] if len(payload) >= 2 else None
                raise Closed(f'closed by the server (code {code}: '
                             f'{payload[2:].decode(errors="replace")})')
            if opcode != OP_CONTINUATION:
                first_opcode = opcode
            pieces.append(payload)
            if fin:
                return first_opcode, b''.join(pieces)

    # -- the protocol ------------------------------------------------------------

    def send_json(self, message):
        """Send one text frame holding ``message`` as JSON."""
        self.send_frame(OP_TEXT, json.dumps(message).encode())

    def _handle_text(self, payload):
        message = json.loads(payload)
        op = message.get('op')
        if op == 'serverInfo':
            self.server_info = message
        elif op == 'advertise':
            for channel in message['channels']:
                self.channels[channel['id']] = channel
        elif op == 'unadvertise':
            for cid in message['channelIds']:
                self.channels.pop(cid, None)
        elif op == 'status':
            self.statuses.append(message)
        return message

    def next_event(self):
        """
        Read one frame and return ('text', dict) or ('message', (sub id, log time, payload)).

        Text frames also update :attr:`server_info`, :attr:`channels` and
        :attr:`statuses`.
        """
        opcode, payload = self.read_frame()
        if opcode == OP_TEXT:
            return 'text', self._handle_text(payload)
        if opcode == OP_BINARY:
            if not payload or payload[0] != MESSAGE_DATA:
                return 'binary', payload
            sub_id, log_time = struct.unpack_from('<IQ', payload, 1)
            return 'message', (sub_id, log_time, payload[13:])
        raise ProtocolError(f'unexpected frame opcode {opcode}')

    def wait_for_channels(self, topics, timeout=10.0):
        """Read until every topic in ``topics`` is advertised; return {topic: channel}."""
        deadline = time.monotonic() + timeout
        wanted = set(topics)
        while True:
            by_topic = {c['topic']: c for c in self.channels.values()}
            if wanted <= set(by_topic):
                return {t: by_topic[t] for t in wanted}
            if time.monotonic() > deadline:
                raise TimeoutError(f'not advertised within {timeout} s: '
                                   f'{sorted(wanted - set(by_topic))}')
            self.next_event()

    def subscribe(self, channel_ids):
        """Subscribe to channels; return {subscription id: channel id}."""
        subs = []
        for cid in channel_ids:
            subs.append({'id': self._next_sub, 'channelId': cid})
            self.subscriptions[self._next_sub] = cid
            self._next_sub += 1
        self.send_json({'op': 'subscribe', 'subscriptions': subs})
        return {s['id']: s['channelId'] for s in subs}

    def unsubscribe(self, sub_ids):
        """Cancel subscriptions."""
        self.send_json({'op': 'unsubscribe', 'subscriptionIds': list(sub_ids)})
        for sid in sub_ids:
            self.subscriptions.pop(sid, None)

    def close(self):
        """Send a close frame (best effort) and close the socket."""
        try:
            self.send_frame(OP_CLOSE, struct.pack('>H', 1000))
        except OSError:
            pass
        self.sock.close()
