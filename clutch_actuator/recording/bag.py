# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
rosbag2 bags with MCAP storage, written from serialized messages; crash recovery.

No ROS needed: bags are written with ``rosbags`` (``rosbags.rosbag2.Writer``,
``StoragePlugin.MCAP``) and read back in :func:`recover` with the ``mcap``
reader, so both independent readers (``rosbags.highlevel.AnyReader`` and
``mcap.reader`` with ``mcap_ros2.decoder.DecoderFactory``) decode every message.

A bag is a folder::

    <bag>/
      <bag>.mcap            messages, in chunks; schema records carry each type's
                            definition (the project's messages included)
      metadata.yaml         rosbag2 metadata, written at close (counts, custom_data)
      params.yaml           text of the params file(s) of the run, written at open
      run_info.yaml         git revision, start time, host, written at open (a run
                            adds how it ended: BagWriter.update_run_info)
      recording_report.yaml published vs recorded per topic, written at close

**Chunks and crashes.** Messages are collected in an in-memory MCAP chunk that
is written to the file and flushed to the operating system once it holds
``chunk_size`` bytes or is ``max_chunk_duration`` seconds old (checked on every
write and by :meth:`BagWriter.flush_if_due`). A process killed mid-recording
loses the open chunk only; every chunk already written is recovered by
:func:`recover`, which reads the truncated file front to back (the MCAP
summary at the end is missing) and writes a new, complete bag.

**Definitions.** The project's messages are read from the ``.msg`` files of
``clutch_actuator_interfaces`` (installed share folder through the ament index,
else the source folder) and registered in a rosbags typestore (ROS 2 Jazzy's
standard types built in); a type neither knows is read from its package's share
folder the same way. ``rosbags`` writes each definition (``ros2msg`` with its
dependencies) into the MCAP schema and its RIHS01 hash into metadata.yaml.
"""

from dataclasses import dataclass, field
import datetime
import os
from pathlib import Path
import shutil
import socket
import subprocess
import time

from clutch_actuator.core.errors import ClutchActuatorError
from mcap.exceptions import EndOfFile, InvalidMagic, McapError
from mcap.reader import NonSeekingReader
from rosbags.rosbag2 import StoragePlugin, Writer, WriterError
from rosbags.rosbag2.metadata import parse_qos
from rosbags.rosbag2.storage_mcap import McapWriter
from rosbags.typesys import get_types_from_msg, get_typestore, Stores
from rosbags.typesys.base import Nodetype
import yaml

INTERFACES_PACKAGE = 'clutch_actuator_interfaces'

# At the graph's 1 kHz the six control-rate topics make about 0.7 MB/s of
# records, so a 512 KiB chunk closes about every 0.7 s; quieter recordings are
# bounded by the chunk age instead.
DEFAULT_CHUNK_SIZE = 512 * 1024
DEFAULT_MAX_CHUNK_DURATION = 1.0

# rosbag2 metadata version 8 is the one ROS 2 Jazzy's rosbag2 writes (and reads).
BAG_VERSION = 8

PARAMS_FILE = 'params.yaml'
RUN_INFO_FILE = 'run_info.yaml'
REPORT_FILE = 'recording_report.yaml'
RECOVERY_FILE = 'recovery_report.yaml'
METADATA_FILE = 'metadata.yaml'
SIDECAR_FILES = (PARAMS_FILE, RUN_INFO_FILE, REPORT_FILE)

# Keys of metadata.yaml custom_data.
CUSTOM_PARAMS = 'clutch_actuator.params'
CUSTOM_PARAMS_FILE = 'clutch_actuator.params_file'
CUSTOM_GIT = 'clutch_actuator.git_revision'
CUSTOM_REPORT = 'clutch_actuator.recording_report'
CUSTOM_RECOVERED = 'clutch_actuator.recovered_from'


class RecordingError(ClutchActuatorError):
    """A bag cannot be written, read or recovered; the message names the path."""


# -- Types ----------------------------------------------------------------------

def _interfaces_msg_dir():
    """Return the folder with the project's .msg files: installed share, else the source."""
    try:
        from ament_index_python.packages import (get_package_share_directory,
                                                 PackageNotFoundError)
        try:
            share = Path(get_package_share_directory(INTERFACES_PACKAGE)) / 'msg'
            if share.is_dir():
                return share
        except PackageNotFoundError:
            pass
    except ImportError:
        pass
    source = Path(__file__).resolve().parents[2] / INTERFACES_PACKAGE / 'msg'
    if source.is_dir():
        return source
    raise RecordingError(f'cannot find the message definitions of {INTERFACES_PACKAGE} '
                         f'(no share/{INTERFACES_PACKAGE}/msg in the ament index, '
                         f'no {source})')


def _msg_file(msgtype):
    """Return the .msg file of ``pkg/msg/Name`` from the ament index, or None."""
    pkg, _, name = msgtype.split('/')
    if pkg == INTERFACES_PACKAGE:
        path = _interfaces_msg_dir() / f'{name}.msg'
        return path if path.is_file() else None
    try:
        from ament_index_python.packages import get_package_share_directory
        path = Path(get_package_share_directory(pkg)) / 'msg' / f'{name}.msg'
    except Exception:  # no ament index, or no such package: the type is unknown
        return None
    return path if path.is_file() else None


def _referenced_types(fields):
    """Yield the message type names a rosbags field list refers to."""
    for _, (kind, detail) in fields:
        if kind == Nodetype.NAME:
            yield detail
        elif kind in (Nodetype.ARRAY, Nodetype.SEQUENCE):
            (inner_kind, inner), _ = detail
            if inner_kind == Nodetype.NAME:
                yield inner


def ensure_type(typestore, msgtype):
    """
    Register ``msgtype`` (and the types it uses) in ``typestore`` unless known.

    Definitions come from ``<share>/<pkg>/msg/<Name>.msg`` (ament index).

    :param typestore: rosbags Typestore
    :param msgtype: ``pkg/msg/Name``
    :raises RecordingError: no definition found for the type or one it uses
    """
    if msgtype in typestore.fielddefs:
        return
    if msgtype.count('/') != 2 or msgtype.split('/')[1] != 'msg':
        raise RecordingError(f'message type {msgtype!r}: expected pkg/msg/Name')
    path = _msg_file(msgtype)
    if path is None:
        raise RecordingError(f'message type {msgtype!r}: no definition found '
                             f'(no share/{msgtype.split("/")[0]}/msg/'
                             f'{msgtype.split("/")[2]}.msg in the ament index)')
    types = get_types_from_msg(path.read_text(encoding='utf-8'), msgtype)
    for _, fields in types.values():
        for used in _referenced_types(fields):
            if used != msgtype:
                ensure_type(typestore, used)
    typestore.register(types)


def make_typestore():
    """
    Return a rosbags typestore with ROS 2 Jazzy's types and the project's messages.

    Falls back to Humble's standard types on a rosbags without a Jazzy store.
    """
    store = getattr(Stores, 'ROS2_JAZZY', None) or Stores.ROS2_HUMBLE
    typestore = get_typestore(store)
    types = {}
    for path in sorted(_interfaces_msg_dir().glob('*.msg')):
        name = f'{INTERFACES_PACKAGE}/msg/{path.stem}'
        types.update(get_types_from_msg(path.read_text(encoding='utf-8'), name))
    typestore.register(types)
    return typestore


# -- Run information --------------------------------------------------------------

def git_revision(*folders):
    """
    Return ``(revision, dirty)`` of the git work tree holding the first usable folder.

    Tries each folder, then this module's folder and the current directory;
    ``('unknown', None)`` without git or outside a work tree.

    :param folders: folders to try first
    """
    candidates = [Path(f) for f in folders if f] + [Path(__file__).resolve().parent, Path.cwd()]
    for folder in candidates:
        try:
            head = subprocess.run(['git', '-C', str(folder), 'rev-parse', 'HEAD'],
                                  capture_output=True, text=True, timeout=5.0)
            if head.returncode != 0:
                continue
            status = subprocess.run(['git', '-C', str(folder), 'status', '--porcelain',
                                     '--untracked-files=no'],
                                    capture_output=True, text=True, timeout=5.0)
        except (OSError, subprocess.SubprocessError):
            continue
        dirty = bool(status.stdout.strip()) if status.returncode == 0 else None
        return head.stdout.strip(), dirty
    return 'unknown', None


def _read_params(params_file):
    """Return ``(paths, text)`` of one params file, several, or none."""
    if params_file is None:
        return [], ''
    paths = [params_file] if isinstance(params_file, (str, os.PathLike)) else list(params_file)
    texts = []
    for path in paths:
        try:
            text = Path(path).read_text(encoding='utf-8')
        except (OSError, UnicodeDecodeError) as err:
            raise RecordingError(f'params file {path}: cannot read it: '
                                 f'{getattr(err, "strerror", None) or err}') from None
        texts.append(text if len(paths) == 1 else f'# --- {path}\n{text}')
    return [str(Path(p).resolve()) for p in paths], '\n'.join(texts)


def _yaml_text(data):
    return yaml.safe_dump(data, sort_keys=False, default_flow_style=False, allow_unicode=True)


# -- Writing ----------------------------------------------------------------------

class _ChunkedMcapWriter(McapWriter):
    """rosbags' MCAP storage with a chosen chunk size and age, flushed at every chunk."""

    chunk_size = DEFAULT_CHUNK_SIZE
    max_chunk_duration = DEFAULT_MAX_CHUNK_DURATION

    def __init__(self, path, compression):
        super().__init__(path, compression)
        self.chunk_opened = time.monotonic()
        self.chunks_written = 0

    def has_messages(self):
        """Return True when the open chunk holds at least one message."""
        return bool(self.chunk.msgs)

    def write(self, connection, timestamp, data):
        """Add a message to the open chunk; close the chunk once it is full or old."""
        if not self.chunk.msgs:
            self.chunk_opened = time.monotonic()
        super().write(connection, timestamp, data)  # closes by itself past 1 MiB
        if (self.chunk.bio.tell() >= self.chunk_size or
                time.monotonic() - self.chunk_opened >= self.max_chunk_duration):
            self.close_chunk()

    def close_chunk(self):
        """Write the open chunk and its message indexes, and hand them to the OS."""
        super().close_chunk()
        self.bio.flush()
        self.chunks_written += 1
        self.chunk_opened = time.monotonic()


class _ChunkedWriter(Writer):
    STORAGE_PLUGINS = {**Writer.STORAGE_PLUGINS, StoragePlugin.MCAP: _ChunkedMcapWriter}


class BagWriter:
    """
    Write a rosbag2 bag (MCAP storage) from already serialized CDR messages.

    ``rosbags`` does the writing; this class adds the project's message
    definitions, chunks that close by size and by age (so a killed process
    leaves every complete chunk readable, see :func:`recover`), and the run's
    information beside the bag: ``params.yaml``, ``run_info.yaml`` at open,
    ``recording_report.yaml`` and metadata.yaml ``custom_data`` at close.

    Usage::

        with BagWriter('out/bags/run1', [('/clutch/joint_states',
                                         'sensor_msgs/msg/JointState')]) as bag:
            bag.write('/clutch/joint_states', stamp_ns, raw_cdr_bytes)
    """

    def __init__(self, path, topics_and_types=(), params_file=None,
                 chunk_size=DEFAULT_CHUNK_SIZE, max_chunk_duration=DEFAULT_MAX_CHUNK_DURATION,
                 typestore=None, run_info=None):
        """
        Create the bag folder and open the MCAP file.

        :param path: bag folder to create (must not exist; its parents are created)
        :param topics_and_types: ``(topic, 'pkg/msg/Name')`` pairs, or a dict, of
            connections to add now (more with :meth:`add_topic`)
        :param params_file: params file path (or a list of them) whose text is
            stored with the bag, or None
        :param chunk_size: close a chunk once it holds this many bytes
        :param max_chunk_duration: close a chunk once it is this many seconds old
            (wall time since its first message)
        :param typestore: rosbags typestore (default: :func:`make_typestore`)
        :param run_info: extra entries for ``run_info.yaml`` (plain YAML values)
        :raises RecordingError: the folder exists, cannot be created, a params
            file cannot be read, or a type has no definition
        """
        if not (isinstance(chunk_size, int) and chunk_size > 0):
            raise RecordingError(f'chunk_size {chunk_size!r}: expected a positive number of '
                                 f'bytes')
        if not (isinstance(max_chunk_duration, (int, float)) and max_chunk_duration > 0):
            raise RecordingError(f'max_chunk_duration {max_chunk_duration!r}: expected a '
                                 f'positive number of s')
        self.path = Path(path)
        self.typestore = typestore if typestore is not None else make_typestore()
        pairs = list(topics_and_types.items() if isinstance(topics_and_types, dict) else
                     topics_and_types)
        for _, msgtype in pairs:
            ensure_type(self.typestore, msgtype)
        self.params_files, self.params_text = _read_params(params_file)
        self.git_revision, self.git_dirty = git_revision()
        if self.path.exists():
            raise RecordingError(f'bag folder {self.path} exists already; choose another '
                                 f'--out')
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise RecordingError(f'cannot create {self.path.parent}: {err.strerror}') from None
        self._writer = _ChunkedWriter(self.path, version=BAG_VERSION,
                                      storage_plugin=StoragePlugin.MCAP)
        try:
            self._writer.open()
        except (WriterError, OSError) as err:
            raise RecordingError(f'cannot create bag {self.path}: {err}') from None
        storage = self._writer.storage
        storage.chunk_size = int(chunk_size)
        storage.max_chunk_duration = float(max_chunk_duration)
        self.mcap_path = storage.path
        self.started = datetime.datetime.now(datetime.timezone.utc)
        self._connections = {}
        self.counts = {}
        self.closed = False
        info = {'bag': str(self.path.resolve()),
                'started': self.started.isoformat(timespec='milliseconds'),
                'host': socket.gethostname(),
                'git_revision': self.git_revision,
                'git_dirty': self.git_dirty,
                'params_files': self.params_files,
                'storage': 'mcap',
                'rosbag2_version': BAG_VERSION,
                'chunk_size_bytes': int(chunk_size),
                'max_chunk_duration_s': float(max_chunk_duration)}
        info.update(run_info or {})
        self.run_info = info
        self._write_text(RUN_INFO_FILE, _yaml_text(info))
        if self.params_files:
            self._write_text(PARAMS_FILE, self.params_text)
        for topic, msgtype in pairs:
            self.add_topic(topic, msgtype)

    def update_run_info(self, entries):
        """
        Add ``entries`` to ``run_info.yaml`` and write it again (also after :meth:`close`).

        For what is known only at the end of a run (how it ended, why it stopped).

        :param entries: dict of plain YAML values; a key already there is replaced
        :raises RecordingError: the file cannot be written
        """
        self.run_info.update(entries)
        self._write_text(RUN_INFO_FILE, _yaml_text(self.run_info))

    def write_file(self, name, text):
        """
        Write one more text file into the bag folder (beside ``run_info.yaml``).

        :param name: file name, without folders
        :param text: its contents
        :raises RecordingError: a name with a folder, or the file cannot be written
        """
        if Path(name).name != name or name in ('', '.', '..'):
            raise RecordingError(f'{name!r}: expected a file name without folders')
        self._write_text(name, text)

    def _write_text(self, name, text):
        try:
            (self.path / name).write_text(text, encoding='utf-8')
        except OSError as err:
            raise RecordingError(f'cannot write {self.path / name}: {err.strerror}') from None

    def __enter__(self):
        """Return the writer."""
        return self

    def __exit__(self, *exc):
        """Close the bag."""
        self.close()

    @property
    def topics(self):
        """Return the topic names with a connection, in the order they were added."""
        return list(self._connections)

    @property
    def chunks_written(self):
        """Return the number of chunks written to the MCAP file so far."""
        storage = self._writer.storage
        return storage.chunks_written if storage is not None else self._chunks_at_close

    def add_topic(self, topic, msgtype, qos=None):
        """
        Add a connection (idempotent per topic) and return it.

        :param topic: fully qualified topic name
        :param msgtype: ``pkg/msg/Name``
        :param qos: offered QoS profiles, a list of ``rosbags.interfaces.Qos``
            (stored in the bag's metadata, used by players), or None
        :raises RecordingError: the topic exists with another type, or the type
            has no definition
        """
        conn = self._connections.get(topic)
        if conn is not None:
            if conn.msgtype != msgtype:
                raise RecordingError(f'topic {topic}: recorded as {conn.msgtype}, not {msgtype}')
            return conn
        ensure_type(self.typestore, msgtype)
        conn = self._writer.add_connection(topic, msgtype, typestore=self.typestore,
                                           serialization_format='cdr',
                                           offered_qos_profiles=list(qos or ()))
        self._connections[topic] = conn
        self.counts[topic] = 0
        return conn

    def write(self, conn, timestamp_ns, raw):
        """
        Write one serialized message.

        :param conn: connection from :meth:`add_topic`, or its topic name
        :param timestamp_ns: receive time [ns] (the bag's log time)
        :param raw: CDR bytes as rclpy's raw subscriptions deliver them
        """
        if isinstance(conn, str):
            conn = self._connections[conn]
        self._writer.write(conn, int(timestamp_ns), raw)
        self.counts[conn.topic] += 1

    def flush_if_due(self):
        """Write the open chunk if it is older than ``max_chunk_duration``; True if written."""
        storage = self._writer.storage
        if storage is None or not storage.has_messages():
            return False
        if time.monotonic() - storage.chunk_opened < storage.max_chunk_duration:
            return False
        storage.close_chunk()
        return True

    def flush(self):
        """Write the open chunk now (if it holds messages)."""
        storage = self._writer.storage
        if storage is not None and storage.has_messages():
            storage.close_chunk()

    def close(self, report=None):
        """
        Write the last chunk, the MCAP summary and metadata.yaml; idempotent.

        :param report: dict stored as ``recording_report.yaml`` and in custom_data
        """
        if self.closed:
            return
        self.closed = True
        custom = {CUSTOM_GIT: self.git_revision}
        if self.params_files:
            custom[CUSTOM_PARAMS_FILE] = ', '.join(self.params_files)
            custom[CUSTOM_PARAMS] = self.params_text
        if report is not None:
            text = _yaml_text(report)
            self._write_text(REPORT_FILE, text)
            custom[CUSTOM_REPORT] = text
        for key, value in custom.items():
            self._writer.set_custom_data(key, value)
        storage = self._writer.storage
        try:
            self._writer.close()
        except OSError as err:
            raise RecordingError(f'cannot close bag {self.path}: {err}') from None
        finally:
            self._chunks_at_close = storage.chunks_written


# -- Loss accounting --------------------------------------------------------------

class SequenceTracker:
    """
    Count the messages of one topic published vs recorded, from their ``sequence`` field.

    Published is the span of sequence numbers seen, ``max - first + 1``, from
    the first message recorded (messages before it and after the last one
    received cannot be seen). A message repeating the latest sequence is a
    duplicate (recorded, but not counted against the span; the lockstep
    controller repeats its answer). A sequence that falls below the first one, or
    more than :attr:`RESTART_GAP` below the largest, is taken as the publisher
    restarting: the span so far is kept and counting starts again.
    """

    RESTART_GAP = 1000

    def __init__(self):
        """Start with nothing seen."""
        self.first = None
        self.last = None
        self.received = 0
        self.restarts = 0
        self.duplicates = 0
        self.out_of_order = 0
        self._span_before = 0

    def add(self, sequence):
        """
        Count one received message.

        :param sequence: its ``sequence`` field
        """
        self.received += 1
        if self.first is None:
            self.first = self.last = sequence
        elif sequence > self.last:
            self.last = sequence
        elif sequence == self.last:
            self.duplicates += 1
        elif sequence < self.first or self.last - sequence > self.RESTART_GAP:
            self._span_before += self.last - self.first + 1
            self.first = self.last = sequence
            self.restarts += 1
        else:
            self.out_of_order += 1

    @property
    def published(self):
        """Return how many messages were published over the span seen."""
        if self.first is None:
            return 0
        return self._span_before + self.last - self.first + 1

    @property
    def kept(self):
        """Return how many of the published messages were recorded (duplicates aside)."""
        return min(self.received - self.duplicates, self.published)

    @property
    def lost(self):
        """Return published minus kept."""
        return self.published - self.kept

    def as_dict(self):
        """Return the counts as plain data."""
        published = self.published
        kept = 100.0 * self.kept / published if published else None
        out = {'recorded': self.received, 'published': published, 'kept': self.kept,
               'lost': self.lost,
               'kept_percent': None if kept is None else round(kept, 3),
               'first_sequence': self.first, 'last_sequence': self.last}
        if self.duplicates:
            out['duplicates'] = self.duplicates
        if self.restarts:
            out['publisher_restarts'] = self.restarts
        if self.out_of_order:
            out['out_of_order'] = self.out_of_order
        return out


# -- Recovery ---------------------------------------------------------------------

@dataclass
class RecoveryReport:
    """What :func:`recover` found and wrote."""

    source: str
    output: str
    counts: dict = field(default_factory=dict)   # topic -> messages recovered
    files: list = field(default_factory=list)    # MCAP files read
    stopped: str = ''                            # why reading stopped (end, truncation)

    @property
    def total(self):
        """Return the number of messages recovered."""
        return sum(self.counts.values())

    def as_dict(self):
        """Return the report as plain data (for YAML)."""
        return {'source': self.source, 'output': self.output, 'messages': self.total,
                'counts': dict(self.counts), 'files': list(self.files),
                'stopped': self.stopped}

    def lines(self):
        """Return the report as printable lines."""
        out = [f'recovered {self.total} messages from {self.source} into {self.output}',
               f'reading stopped: {self.stopped}']
        width = max((len(t) for t in self.counts), default=0)
        out += [f'  {topic:<{width}}  {count}' for topic, count in self.counts.items()]
        return out


def _mcap_files(bag_dir):
    """Return the .mcap files of a bag folder, or raise naming what is wrong."""
    if not bag_dir.exists():
        raise RecordingError(f'{bag_dir}: no such folder')
    if not bag_dir.is_dir():
        raise RecordingError(f'{bag_dir}: not a bag (a bag is a folder with an .mcap file)')
    entries = list(bag_dir.iterdir())
    if not entries:
        raise RecordingError(f'{bag_dir}: empty folder, not a bag (no .mcap file)')
    files = sorted(p for p in entries if p.suffix == '.mcap' and p.is_file())
    if not files:
        raise RecordingError(f'{bag_dir}: not a bag (no .mcap file in it)')
    return files


def _complete(bag_dir, files):
    """Return True when metadata.yaml exists and every MCAP file has its summary."""
    if not (bag_dir / METADATA_FILE).is_file():
        return False
    from mcap.reader import make_reader
    for path in files:
        try:
            with path.open('rb') as stream:
                if make_reader(stream).get_summary() is None:
                    return False
        except Exception:  # truncated or garbage: not complete
            return False
    return True


def _read_messages(path, on_message):
    """
    Read every message of the complete chunks of one MCAP file, front to back.

    :return: why reading stopped
    """
    size = path.stat().st_size
    with path.open('rb') as stream:
        try:
            reader = NonSeekingReader(stream, record_size_limit=1 << 30)
            # log_time_order=False: messages come chunk by chunk; sorting would read
            # the whole file before yielding anything and lose it all at a truncation.
            for schema, channel, message in reader.iter_messages(log_time_order=False):
                on_message(schema, channel, message)
        except InvalidMagic:
            raise RecordingError(f'{path}: not an MCAP file (bad magic bytes)') from None
        except Exception as err:  # truncated or corrupt data fails anywhere in the parser
            if isinstance(err, EndOfFile) or stream.tell() >= size:
                return (f'{path.name} ends at byte {size} without its summary (the chunk '
                        f'being written when the recorder stopped is lost)')
            what = str(err) if isinstance(err, McapError) else f'{type(err).__name__}: {err}'
            return f'{path.name}: unreadable data before byte {stream.tell()}: {what}'
    return f'{path.name}: end of file (the file was complete)'


def recover(bag_dir, out=None, in_place=False):
    """
    Rebuild a readable bag from the bag of a killed recorder.

    Reads every complete chunk of the bag's MCAP file(s) with the ``mcap``
    non-seeking reader (a truncated tail ends the reading, it is no error),
    then writes a new bag with the same topics, types, definitions, offered
    QoS and timestamps, the side files (params, run info) copied, and
    ``recovery_report.yaml``.

    :param bag_dir: bag folder (``metadata.yaml`` usually missing, ``.mcap`` truncated)
    :param out: folder of the new bag (default ``<bag_dir>_recovered``)
    :param in_place: write the new bag into ``bag_dir`` itself, after moving each
        broken file aside to ``<name>.mcap.broken``
    :return: :class:`RecoveryReport`
    :raises RecordingError: not a bag, an empty bag, a complete bag, nothing
        recoverable, or the output exists
    """
    bag_dir = Path(bag_dir)
    files = _mcap_files(bag_dir)
    if all(p.stat().st_size == 0 for p in files):
        raise RecordingError(f'{bag_dir}: empty bag (the .mcap file is empty)')
    if _complete(bag_dir, files):
        raise RecordingError(f'{bag_dir}: complete bag (metadata.yaml and MCAP summary '
                             f'present); nothing to recover')
    if in_place and out is not None:
        raise RecordingError('recover: give either an output folder or in_place, not both')
    final = bag_dir if in_place else Path(out) if out is not None else \
        bag_dir.with_name(bag_dir.name + '_recovered')
    if in_place:
        staging_root = bag_dir.with_name(f'.{bag_dir.name}.recovering')
        target = staging_root / bag_dir.name
        if staging_root.exists():
            raise RecordingError(f'{staging_root} exists (an earlier recovery stopped?); '
                                 f'remove it first')
    else:
        if final.exists():
            raise RecordingError(f'{final} exists already; remove it or choose another output')
        staging_root, target = None, final

    schemas = {}
    report = RecoveryReport(source=str(bag_dir), output=str(final))
    reasons = []
    writer = None
    connections = {}

    def ensure_writer():
        nonlocal writer
        if writer is None:
            target.parent.mkdir(parents=True, exist_ok=True)
            writer = Writer(target, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
            writer.open()
        return writer

    def on_message(schema, channel, message):
        key = (channel.topic, schema.name if schema else '', channel.message_encoding)
        conn = connections.get(key)
        if conn is None:
            if schema is None or schema.encoding not in ('ros2msg', 'ros2idl'):
                return  # not a ROS 2 message: rosbag2 cannot hold it
            definition = schema.data.decode('utf-8')
            rihs01 = schemas.get(schema.name)
            if rihs01 is None:
                types = get_typestore(Stores.EMPTY)
                if schema.encoding == 'ros2msg':
                    types.register(get_types_from_msg(definition, schema.name))
                    rihs01 = types.hash_rihs01(schema.name)
                else:
                    rihs01 = ''
                schemas[schema.name] = rihs01
            qos = parse_qos(channel.metadata.get('offered_qos_profiles', ''))
            conn = ensure_writer().add_connection(
                channel.topic, schema.name, msgdef=definition, rihs01=rihs01 or 'unknown',
                serialization_format=channel.message_encoding, offered_qos_profiles=qos)
            connections[key] = conn
            report.counts.setdefault(channel.topic, 0)
        writer.write(conn, message.log_time, message.data)
        report.counts[channel.topic] += 1

    try:
        for path in files:
            report.files.append(path.name)
            reasons.append(_read_messages(path, on_message))
        report.stopped = '; '.join(reasons)
        if writer is None:
            raise RecordingError(f'{bag_dir}: nothing recoverable: no complete chunk with '
                                 f'messages; {report.stopped}')
        for name in SIDECAR_FILES:
            if (bag_dir / name).is_file():
                shutil.copyfile(bag_dir / name, target / name)
        writer.set_custom_data(CUSTOM_RECOVERED, str(bag_dir.resolve()))
        for name, key in ((PARAMS_FILE, CUSTOM_PARAMS), (REPORT_FILE, CUSTOM_REPORT)):
            if (bag_dir / name).is_file():
                writer.set_custom_data(key, (bag_dir / name).read_text(encoding='utf-8'))
        info = _load_yaml(bag_dir / RUN_INFO_FILE)
        if isinstance(info, dict) and info.get('git_revision'):
            writer.set_custom_data(CUSTOM_GIT, str(info['git_revision']))
        writer.close()
        writer = None
        (target / RECOVERY_FILE).write_text(_yaml_text(report.as_dict()), encoding='utf-8')
    except BaseException:
        if writer is not None:
            writer.abort()
        if staging_root is not None:
            shutil.rmtree(staging_root, ignore_errors=True)
        elif target.exists() and not in_place:
            shutil.rmtree(target, ignore_errors=True)
        raise
    if in_place:
        for path in files:
            path.rename(path.with_name(path.name + '.broken'))
        for item in target.iterdir():
            destination = bag_dir / item.name
            if destination.exists() and item.name in SIDECAR_FILES:
                item.unlink()
                continue
            item.rename(destination)
        shutil.rmtree(staging_root, ignore_errors=True)
    return report


def _load_yaml(path):
    try:
        return yaml.safe_load(path.read_text(encoding='utf-8'))
    except (OSError, yaml.YAMLError):
        return None


def read_report(bag_dir):
    """
    Return the recording report of a closed bag (``recording_report.yaml``), or None.

    :param bag_dir: bag folder
    """
    data = _load_yaml(Path(bag_dir) / REPORT_FILE)
    return data if isinstance(data, dict) else None


__all__ = ['BagWriter', 'DEFAULT_CHUNK_SIZE', 'DEFAULT_MAX_CHUNK_DURATION', 'RecordingError',
           'RecoveryReport', 'SequenceTracker', 'ensure_type', 'git_revision', 'make_typestore',
           'read_report', 'recover']
