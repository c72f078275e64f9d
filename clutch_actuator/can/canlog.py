# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Raw CAN logs through python-can's own writers, and a bus that replays one (no ROS).

:class:`LoggingBus` wraps an open python-can bus: every frame sent through it
(``is_rx`` False, stamped ``time.time()``, the clock python-can's interfaces
stamp received frames with) and every frame received from it (``is_rx`` True,
its own stamp) goes to ``can.Logger(path)``, the format chosen by the
extension (``.blf``, ``.asc``, ``.log`` candump, and whatever else python-can's
Logger writes: :func:`log_formats`). ``python -m can.logconvert`` and
``python -m can.player`` read the files. A failing write (disk full, a closed
file) is counted and reported once, never raised into the bus path; the file
is flushed and closed when the bus shuts down.

:class:`ReplayBus` (interface ``'replay'`` of
:func:`clutch_actuator.can.bus.open_bus`, channel = the log's path) reads a
recorded log with ``can.LogReader`` and gives its received frames to ``recv``
in order, in lockstep with the sends: at open it releases the received frames
up to the first recorded sent frame, and each frame sent releases those up to
the next one, so the bridge sees the device's answers exactly as recorded. It
keeps what was sent and counts the sent frames that differ from the recorded
ones (``mismatches``). At the end of the log ``recv`` returns None and
``finished`` is True.
"""

from collections import deque
import logging
from pathlib import Path
import threading
import time

import can
from can.io.logger import MESSAGE_WRITERS
from can.io.player import MESSAGE_READERS
from can.util import channel2int
from clutch_actuator.core.errors import ParameterError

_LOG = logging.getLogger(__name__)

BAG_LOG_SUFFIX = '.blf'
"""Format of the log written beside a run's bag (BLF: binary, zlib-compressed, ~5 B/frame)."""
REPLAY_INTERFACE = 'replay'
"""``can.interface`` of :class:`ReplayBus` (``can.channel`` is the log's path)."""
BLF_COMPRESSION_LEVEL = 1
"""zlib level of BLF containers (python-can's default 6 took ~3 ms per 128 KiB container)."""
BLF_CONTAINER_SIZE = 32 * 1024
"""Uncompressed bytes per BLF container: one compression every ~0.15 s at 6 frames/ms
(~0.25 ms each at level 1) instead of a ~3 ms pause every ~0.5 s with python-can's 128 KiB."""
_NO_GZIP = ('.blf', '.db')      # python-can's Logger refuses these with .gz
_MAX_CHANNEL = 254              # BLF and ASC store channel + 1 in 8 to 16 bits


def _suffixes(path):
    """Return (format suffix, gzip) of ``path`` as python-can's Logger reads them."""
    suffixes = [s.lower() for s in Path(path).suffixes]
    if suffixes and suffixes[-1] == '.gz':
        return (suffixes[-2] if len(suffixes) >= 2 else ''), True
    return (suffixes[-1] if suffixes else ''), False


def log_formats():
    """Return the extensions python-can's ``can.Logger`` writes (sorted; ``.gz`` variants last)."""
    plain = sorted(MESSAGE_WRITERS)
    return plain + [s + '.gz' for s in plain if s not in _NO_GZIP]


def replay_formats():
    """Return the extensions python-can's ``can.LogReader`` reads."""
    plain = sorted(MESSAGE_READERS)
    return plain + [s + '.gz' for s in plain if s not in _NO_GZIP]


def _extension_text(path):
    suffix, gz = _suffixes(path)
    return (suffix + ('.gz' if gz else '')) or 'no extension'


def check_log_path(path, parameter='can.log_file'):
    """
    Raise :class:`ParameterError` unless python-can's Logger writes ``path``'s format.

    :param path: log file path
    :param parameter: parameter name for the error
    """
    suffix, gz = _suffixes(path)
    if suffix in MESSAGE_WRITERS and not (gz and suffix in _NO_GZIP):
        return
    raise ParameterError(parameter, str(path),
                         f'a file name whose extension python-can writes (not '
                         f'{_extension_text(path)}): one of {", ".join(log_formats())}')


def bag_log_path(bag):
    """
    Return the raw CAN log of a run recorded into the bag folder ``bag``: ``<bag>.blf``.

    Beside the folder, not in it: the bridge opens its log before the recorder
    creates the folder, and rosbag2 writers (``rosbags.rosbag2.Writer``) refuse
    a folder that exists.
    """
    bag = Path(bag)
    return bag.with_name(bag.name + BAG_LOG_SUFFIX)


_NUMBERED = ('.asc', '.blf', '.trc')
"""Formats that store a channel number (python-can's writers parse it from the name)."""


def _log_channel(channel, numbered):
    """
    Return the channel to set on the frames a log of a bus on ``channel`` gets (None: leave).

    :param channel: the bus's channel (name or number)
    :param numbered: the format stores a number: give it one (python-can's writers
        would parse each frame's name with a regular expression, up to half of
        their cost per frame)
    """
    if channel is None:
        return None
    number = channel if isinstance(channel, int) else channel2int(str(channel))
    if number is not None and not 0 <= number <= _MAX_CHANNEL:
        return 0            # e.g. a virtual channel named after a uuid: 'can0' in the log
    if numbered:
        return number or 0
    text = str(channel)
    if isinstance(channel, int) or not text or any(c.isspace() for c in text):
        return number or 0
    return text


def unwrap(bus):
    """Return the bus inside a :class:`LoggingBus` (any other bus as it is)."""
    return bus.wrapped if isinstance(bus, LoggingBus) else bus


def replay_of(bus):
    """Return the :class:`ReplayBus` behind ``bus`` (a LoggingBus around one), or None."""
    inner = unwrap(bus)
    return inner if isinstance(inner, ReplayBus) else None


# Log path -> the owner (a node's parameter dict) that last opened it in this
# process: the same owner opening it again (the bus reopened after a lost
# connection, configure after cleanup) continues the log instead of truncating it.
_OWNERS = {}


_APPENDABLE = ('.blf', '.csv', '.db', '.log', '.txt')
"""Formats whose python-can writer appends to an existing file (the others truncate it)."""


def _continuation(path):
    """Return (path, append) for a log this process has written already."""
    suffix, gz = _suffixes(path)
    if suffix in _APPENDABLE:
        return path, True
    # python-can cannot append to this format: the next free <stem>.<n><extension>.
    ext = suffix + ('.gz' if gz else '')
    stem = path.name[:len(path.name) - len(ext)]
    n = 1
    while True:
        candidate = path.with_name(f'{stem}.{n}{path.name[len(stem):]}')
        if not candidate.exists():
            return candidate, False
        n += 1


class LoggingBus(can.BusABC):
    """
    A python-can bus that writes every frame it sends and receives to a log file.

    ``send`` sends through the wrapped bus, then writes the frame with
    ``is_rx = False`` and a ``time.time()`` stamp; ``recv`` writes each frame it
    returns as it came (``is_rx`` True, the interface's stamp). Both set the
    message's ``channel`` to the bus's channel: its number for the formats
    that store one (BLF, ASC, TRC: ``can1`` is 1, a name without a number 0,
    which python-can writes as channel 1 and reads back as 0), its name for
    the others (candump ``.log``); a name ending in a number above 254, or
    containing blanks, is logged as channel 0. Only frames the wrapped bus took or gave are
    written; its errors reach the caller unchanged.

    BLF is written with zlib level :data:`BLF_COMPRESSION_LEVEL` in containers of
    :data:`BLF_CONTAINER_SIZE` bytes, so that no single frame's write pays for
    a long compression.

    Write errors (``OSError``, a closed file, a value a writer refuses) are
    counted in ``write_errors``, the first kept in ``write_error`` and logged
    once as a warning; the bus goes on. ``shutdown`` shuts the wrapped bus
    down, then flushes and closes the file. Not thread safe (as the writers).

    Attributes: ``wrapped``, ``path`` (the file written), ``frames_logged``,
    ``write_errors``, ``write_error``.

    :param bus: an open python-can bus (shut down with this one)
    :param path: log file; its extension picks the writer (:func:`log_formats`)
    :param channel: the bus's channel, written into the log (None: leave each
        received frame's own, sent frames without one)
    :param parameter: parameter name for errors
    :param owner: who opens the log (:func:`clutch_actuator.can.bus.open_configured_bus`
        passes the node's parameter dict): opened again by the same owner in
        this process, the log goes on (appended, or for a format python-can
        cannot append to, ASC, TRC and MF4, the next free ``<stem>.<n><ext>``);
        None, or another owner: a new file
    :raises ParameterError: an extension python-can does not write, or a file
        that cannot be created (the wrapped bus is left open)
    """

    def __init__(self, bus, path, channel=None, parameter='can.log_file', owner=None):
        check_log_path(path, parameter)
        path = Path(path)
        append = False
        key = path.resolve()
        if owner is not None and _OWNERS.get(key) is owner:
            path, append = _continuation(path)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            kwargs = {'append': True} if append else {}
            if _suffixes(path)[0] == '.blf':
                kwargs['compression_level'] = BLF_COMPRESSION_LEVEL
            writer = can.Logger(path, **kwargs)
            if isinstance(writer, can.BLFWriter):
                writer.max_container_size = BLF_CONTAINER_SIZE
        except Exception as err:  # noqa: B902 (any writer: OSError, ImportError, ...)
            detail = ' '.join(str(err).split()) or type(err).__name__
            raise ParameterError(parameter, str(path),
                                 f'a log file python-can can write ({detail})') from err
        if owner is not None:
            _OWNERS[key] = owner
        self.wrapped = bus
        self.writer = writer
        self.path = path
        self.appended = append
        self.frames_logged = 0
        self.write_errors = 0
        self.write_error = ''
        self._channel = _log_channel(channel, _suffixes(path)[0] in _NUMBERED)
        self._write = writer.on_message_received
        self._clock = time.time
        # python-can's writers are not thread-safe; a bridge's reader thread receives
        # while its executor sends.
        self._lock = threading.Lock()
        super().__init__(channel=getattr(bus, 'channel_info', None) or channel)
        self.channel_info = f'{getattr(bus, "channel_info", channel)} (logged to {path})'

    # --- the bus path ------------------------------------------------------

    def send(self, msg, timeout=None):
        """Send through the wrapped bus; then log the frame (``is_rx`` False, stamped now)."""
        self.wrapped.send(msg, timeout)
        msg.timestamp = self._clock()
        msg.is_rx = False
        if self._channel is not None:
            msg.channel = self._channel
        self._log(msg)

    def recv(self, timeout=None):
        """Return the wrapped bus's next frame (or None), logged as received."""
        msg = self.wrapped.recv(timeout)
        if msg is not None:
            if self._channel is not None:
                msg.channel = self._channel
            self._log(msg)
            if self._filters is not None and not self._matches_filters(msg):
                return None
        return msg

    def _recv_internal(self, timeout):
        return self.recv(timeout), True

    def _log(self, msg):
        with self._lock:
            try:
                self._write(msg)
            except Exception as err:  # noqa: B902 (a log never stops the bus)
                self._failed(err)
            else:
                self.frames_logged += 1

    def _failed(self, err, what='writing'):
        self.write_errors += 1
        if not self.write_error:
            self.write_error = f'{type(err).__name__}: {" ".join(str(err).split())}'
            _LOG.warning('CAN log %s: %s failed (%s); the bus goes on, further errors are '
                         'counted only', self.path, what, self.write_error)

    # --- the rest of python-can's bus interface ----------------------------

    @property
    def state(self):
        """Return the wrapped bus's state."""
        return self.wrapped.state

    @state.setter
    def state(self, new_state):
        self.wrapped.state = new_state

    @property
    def protocol(self):
        """Return the wrapped bus's protocol."""
        return self.wrapped.protocol

    def flush_tx_buffer(self):
        """Flush the wrapped bus's transmit buffer."""
        self.wrapped.flush_tx_buffer()

    def fileno(self):
        """Return the wrapped bus's file descriptor."""
        return self.wrapped.fileno()

    def shutdown(self):
        """Shut the wrapped bus down, then flush and close the log (errors counted)."""
        if self._is_shutdown:
            return
        try:
            self.wrapped.shutdown()
        finally:
            with self._lock:
                try:
                    self.writer.stop()
                except Exception as err:  # noqa: B902 (closing a log never raises)
                    self._failed(err, 'closing')
            super().shutdown()


def _same_frame(a, b):
    """Return True when two frames carry the same identifier, kind and data."""
    return (a.arbitration_id == b.arbitration_id and a.is_extended_id == b.is_extended_id
            and a.is_remote_frame == b.is_remote_frame
            and a.is_error_frame == b.is_error_frame and bytes(a.data) == bytes(b.data))


def describe_frame(msg):
    """Return ``123#0011AABB`` (candump notation) for a frame, or ``none``."""
    if msg is None:
        return 'none'
    width = 8 if msg.is_extended_id else 3
    return f'{msg.arbitration_id:0{width}X}#{bytes(msg.data).hex().upper()}'


class ReplayBus(can.BusABC):
    """
    A python-can bus that plays a recorded log back, in lockstep with what is sent.

    The log (read with ``can.LogReader``, in file order) holds the frames the
    recording side received (``is_rx`` True) and sent (``is_rx`` False). The
    received frames up to the first recorded sent frame are released at open;
    every ``send`` releases those up to the next recorded sent frame. ``recv``
    returns the released frames in order (never blocking: nothing arrives
    while waiting), None when none is released.

    Each sent frame is kept (``sent``) and compared with the recorded sent
    frame it stands for (identifier, kind, data): ``matched``, ``mismatches``
    (the first in ``first_mismatch``), ``extra`` (sent after the recorded sends
    ran out). ``missing`` (recorded sent frames nobody sent) and ``unreturned``
    (recorded received frames never returned) are counted at ``shutdown``.
    ``finished``: every recorded received frame has been returned. A log that
    cannot be read to its end stops there (``read_error``).

    Direction: BLF, ASC, candump ``.log`` and TRC record it; python-can's CSV
    and SQLite logs do not (every frame reads as received, and every send as
    ``extra``).

    :param channel: path of the log (an extension ``can.LogReader`` reads)
    :param can_filters: python-can filters
    :raises ParameterError: missing file, or a format python-can does not read
    """

    def __init__(self, channel, can_filters=None, **kwargs):
        path = Path(channel)
        suffix, gz = _suffixes(path)
        if suffix not in MESSAGE_READERS or (gz and suffix in _NO_GZIP):
            raise ParameterError('can.channel', str(channel),
                                 f"for can.interface '{REPLAY_INTERFACE}', a CAN log whose "
                                 f'extension python-can reads (not {_extension_text(path)}): '
                                 f'one of {", ".join(replay_formats())}')
        if not path.is_file():
            raise ParameterError('can.channel', str(channel),
                                 f"for can.interface '{REPLAY_INTERFACE}', an existing CAN log "
                                 f'file')
        try:
            self._reader = can.LogReader(path)
            self._records = iter(self._reader)
        except Exception as err:  # noqa: B902 (any reader's complaint about the file)
            raise ParameterError('can.channel', str(channel),
                                 f'a CAN log python-can can read ({type(err).__name__}: '
                                 f'{" ".join(str(err).split())})') from err
        self.path = path
        self.sent = []
        self.received = 0
        self.matched = 0
        self.mismatches = 0
        self.extra = 0
        self.missing = None          # counted at shutdown
        self.unreturned = None       # recorded received frames recv never returned, likewise
        self.first_mismatch = ''
        self.read_error = ''
        self.recorded_received = 0
        self.recorded_sent = 0
        self._ahead = deque()        # records read past the next recorded send
        self._ready = deque()        # released received frames
        self._expected = None        # the recorded sent frame the next send stands for
        self._eof = False
        self._release()
        super().__init__(channel=str(path), can_filters=can_filters, **kwargs)
        self.channel_info = f'replay of {path}'

    # --- reading the log ---------------------------------------------------

    def _read(self):
        """Return the next record of the log, or None at its end."""
        if self._ahead:
            return self._ahead.popleft()
        if self._eof:
            return None
        try:
            msg = next(self._records)
        except StopIteration:
            msg = None
        except Exception as err:  # noqa: B902 (a truncated or corrupt log ends here)
            self.read_error = f'{type(err).__name__}: {" ".join(str(err).split())}'
            _LOG.warning('CAN replay %s: reading stopped (%s)', self.path, self.read_error)
            msg = None
        if msg is None:
            self._eof = True
            return None
        if msg.is_rx:
            self.recorded_received += 1
        else:
            self.recorded_sent += 1
        return msg

    def _release(self):
        """Release the received frames up to the next recorded sent frame (kept as expected)."""
        while True:
            msg = self._read()
            if msg is None:
                return
            if not msg.is_rx:
                self._expected = msg
                return
            self._ready.append(msg)

    @property
    def finished(self):
        """Return True once every recorded received frame has been returned by ``recv``."""
        if self._ready:
            return False
        if self._is_shutdown:
            return self.unreturned == 0
        # Look past the recorded sends for a received frame still to come.
        if any(msg.is_rx for msg in self._ahead):
            return False
        while not self._eof:
            msg = self._read()
            if msg is None:
                break
            self._ahead.append(msg)
            if msg.is_rx:
                return False
        return True

    # --- the bus interface -------------------------------------------------

    def send(self, msg, timeout=None):
        """Keep ``msg``, compare it with the recorded sent frame, release the next answers."""
        if self._is_shutdown:
            raise can.CanOperationError(f'replay of {self.path} is shut down')
        self.sent.append(msg)
        expected = self._expected
        if expected is None:
            self.extra += 1
            self._note(f'sent frame {len(self.sent)}: {describe_frame(msg)}, the log has no '
                       f'more sent frames')
            return
        self._expected = None
        if _same_frame(msg, expected):
            self.matched += 1
        else:
            self.mismatches += 1
            self._note(f'sent frame {len(self.sent)}: {describe_frame(msg)}, recorded '
                       f'{describe_frame(expected)}')
        self._release()

    def _note(self, text):
        if not self.first_mismatch:
            self.first_mismatch = text

    def _recv_internal(self, timeout):
        if self._ready and not self._is_shutdown:
            self.received += 1
            return self._ready.popleft(), False
        return None, False

    def differences(self):
        """Return the sent frames that differ from the log: mismatches + extra (+ missing)."""
        return self.mismatches + self.extra + (self.missing or 0)

    def summary(self):
        """Return the replay's counts as a dict (for reports and tests)."""
        return {'log': str(self.path), 'recorded_received': self.recorded_received,
                'recorded_sent': self.recorded_sent, 'received': self.received,
                'sent': len(self.sent), 'matched': self.matched,
                'mismatches': self.mismatches, 'extra': self.extra, 'missing': self.missing,
                'unreturned': self.unreturned, 'finished': self.finished,
                'first_mismatch': self.first_mismatch or 'none',
                'read_error': self.read_error or 'none'}

    def shutdown(self):
        """Count what the replay left (``missing``, ``unreturned``) and close the log."""
        if self._is_shutdown:
            return
        missing = (self._expected is not None) + sum(not m.is_rx for m in self._ahead)
        unreturned = len(self._ready) + sum(m.is_rx for m in self._ahead)
        self._ahead.clear()
        while True:
            msg = self._read()
            if msg is None:
                break
            missing += not msg.is_rx
            unreturned += msg.is_rx
        self._expected = None
        self.missing, self.unreturned = missing, unreturned
        try:
            self._reader.stop()
        except Exception as err:  # noqa: B902 (closing a reader never raises)
            _LOG.warning('CAN replay %s: closing: %s', self.path, err)
        super().shutdown()
