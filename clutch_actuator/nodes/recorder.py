# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
``recorder``: record the graph's topics into a rosbag2 bag (MCAP storage).

``ros2 run clutch_actuator recorder [--out DIR] [--topics a b c] [--namespace /clutch]``
records until SIGINT or SIGTERM, then closes the bag and prints what it kept.
``ros2 run clutch_actuator recorder --recover BAG [--out DIR | --in-place]``
rebuilds a readable bag from the bag of a recorder that was killed (see
:func:`clutch_actuator.recording.bag.recover`).

* **Topics**: the ``topics`` parameter (or the constructor's ``topics``), by
  default the recorded topics of the graph's table
  (:func:`clutch_actuator.graph.recorded_topics`): ``joint_states``,
  ``drivetrain_state``, ``actuator_state``, ``motor_voltage``,
  ``position_target``, ``controller_state``, ``engagement_command`` and
  ``engagement_status`` in the node's namespace, plus ``/diagnostics``,
  ``/parameter_events`` and ``/clock``. Relative names resolve in the node's
  namespace. A topic appears in the bag with its first message (so ``/clock``
  only when something publishes it); a topic outside the graph gets its type
  from the ROS graph once a publisher shows up.
* **QoS**, also the table's: best effort with a deep history (1000) for the
  control-rate topics and ``/clock``; reliable and transient local for
  ``engagement_status`` (the current status arrives at once); reliable for
  ``engagement_command``, ``/diagnostics`` and ``/parameter_events``; for other
  topics reliable or transient local only when every publisher offers it. The
  publishers' offered QoS is stored with each topic.
* **Messages** are taken serialized (raw subscriptions) and written as they are.
* **Timestamps** are receive times on the node clock: system time, or with
  ``use_sim_time`` (``-p use_sim_time:=true``, e.g. for lockstep runs) the
  simulated time of ``/clock``; the stamp inside each message is untouched.
* **Loss accounting**: for topics whose messages carry a ``sequence`` (the
  project's ActuatorState, ControllerState, PositionTarget), published (span of
  sequence numbers seen) vs recorded, on ``/diagnostics`` (1 Hz), printed at
  the end and written to ``recording_report.yaml`` in the bag folder.
* **Crash safety**: data goes to the file in MCAP chunks of at most
  ``chunk_size`` bytes or ``max_chunk_duration`` seconds; after a SIGKILL
  every written chunk is recovered by ``recorder --recover BAG``.
* Messages that arrive after the stop signal are not recorded.
"""

import datetime
import importlib
import os
from pathlib import Path
import struct
import sys
import time

from clutch_actuator import graph
from clutch_actuator.nodes.cli import HelpParser, node_epilog, non_ros_args
from clutch_actuator.nodes.common import (declare_node_params, DiagnosticsPublisher, ERROR,
                                          OK, ParamSpec, run_nodes, WARN)
from clutch_actuator.nodes.guard import GUARD_SPECS, GuardedNode
from clutch_actuator.recording.bag import (BagWriter, DEFAULT_CHUNK_SIZE,
                                           DEFAULT_MAX_CHUNK_DURATION, ensure_type,
                                           make_typestore, RecordingError, recover,
                                           SequenceTracker)
from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rosbags.rosbag2 import WriterError

DEFAULT_NAMESPACE = '/clutch'
DEFAULT_OUT_ROOT = Path('out') / 'bags'

# What the graph publishes, by relative name, and the topics outside the namespace,
# with their types and the QoS the recorder subscribes with: the graph's table.
GRAPH_TOPICS = {t.name: t.msgtype for t in graph.recorded_topics() if not t.is_global}
GLOBAL_TOPICS = {t.name: t.msgtype for t in graph.recorded_topics() if t.is_global}
DEFAULT_TOPICS = list(GRAPH_TOPICS) + list(GLOBAL_TOPICS)
QOS_BY_TOPIC = {t.name: graph.qos_profile(t.recorded) for t in graph.recorded_topics()}

# Depth of the QoS adapted to the publishers of a topic outside the table.
DEPTH = graph.QOS['RECORD_RELIABLE'].depth

# How often: idle chunks are written, unknown topic types are looked up.
FLUSH_PERIOD = 0.25
DISCOVERY_PERIOD = 0.5

TOPICS_DESCRIPTION = 'Topics to record; relative names resolve in the node namespace.'

PARAM_SPECS = (
    ParamSpec('chunk_size', DEFAULT_CHUNK_SIZE, 'close an MCAP chunk (write it to the file) '
              'once it holds this many bytes', 'byte', range=(4096, 64 * 1024 * 1024),
              read_only=True, integer=True),
    ParamSpec('max_chunk_duration', DEFAULT_MAX_CHUNK_DURATION, 'close an MCAP chunk once it '
              'is this old (wall time since its first message); bounds what a crash loses',
              's', range=(0.05, 60.0), read_only=True),
)


def parameter_specs():
    """Return the ParamSpecs of ``recorder`` (``topics`` defaults to the graph's topics)."""
    return [ParamSpec('topics', DEFAULT_TOPICS, TOPICS_DESCRIPTION.rstrip('.'), '-',
                      read_only=True)] + list(PARAM_SPECS) + GUARD_SPECS


def message_class(msgtype):
    """
    Import the Python class of ``pkg/msg/Name``.

    :param msgtype: ROS 2 type name
    :raises RecordingError: no such type installed
    """
    try:
        pkg, kind, name = msgtype.split('/')
        return getattr(importlib.import_module(f'{pkg}.{kind}'), name)
    except (ValueError, ImportError, AttributeError):
        raise RecordingError(f'message type {msgtype!r}: not installed (no Python module '
                             f'for it)') from None


def _qos_time(duration):
    sec, nsec = divmod(int(duration.nanoseconds), 10 ** 9)
    return sec, nsec


def rosbags_qos(profile):
    """
    Convert an rclpy QoSProfile to a ``rosbags.interfaces.Qos`` (for the bag's metadata).

    :param profile: rclpy QoSProfile (as offered by a publisher)
    """
    from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness,
                                    QosReliability, QosTime)

    def enum(kind, value):
        try:
            return kind(int(value))
        except ValueError:
            return kind.UNKNOWN
    return Qos(enum(QosHistory, profile.history), int(profile.depth),
               enum(QosReliability, profile.reliability),
               enum(QosDurability, profile.durability),
               QosTime(*_qos_time(profile.deadline)), QosTime(*_qos_time(profile.lifespan)),
               enum(QosLiveliness, profile.liveliness),
               QosTime(*_qos_time(profile.liveliness_lease_duration)),
               bool(profile.avoid_ros_namespace_conventions))


_INTEGERS = {'uint64': 'Q', 'int64': 'q', 'uint32': 'I', 'int32': 'i'}
_FIXED_SIZES = {'boolean': 1, 'octet': 1, 'char': 1, 'uint8': 1, 'int8': 1, 'uint16': 2,
                'int16': 2, 'uint32': 4, 'int32': 4, 'float': 4, 'uint64': 8, 'int64': 8,
                'double': 8}


class SequenceReader:
    """
    Read the ``sequence`` field of serialized messages of one type.

    ``deserialize_message`` costs about 10 us a message, a noticeable share of
    a core at several kHz. When only fixed-size fields follow ``sequence`` (as
    in the project's messages), its place counted from the end of the CDR data
    is fixed, and ``struct`` reads it there (the encapsulation header gives the
    byte order and the end padding). Every :attr:`CHECK_EVERY`-th message, and
    the first :attr:`CHECK_FIRST`, is also deserialized and compared; one
    disagreement switches to deserializing every message.
    """

    CHECK_FIRST = 20
    CHECK_EVERY = 1000

    def __init__(self, cls):
        """
        Prepare the reader.

        :param cls: the rclpy message class; it must have an integer ``sequence``
        """
        self.cls = cls
        fields = list(cls.get_fields_and_field_types().items())
        names = [name for name, _ in fields]
        index = names.index('sequence')
        kind = fields[index][1]
        self.code = _INTEGERS[kind]
        size = _FIXED_SIZES[kind]
        tail = size
        for _, field_type in fields[index + 1:]:
            step = _FIXED_SIZES.get(field_type)
            if step is None or step > size:     # variable size, or alignment unknown
                tail = None
                break
            tail = -(-tail // step) * step + step
        self.tail = tail
        self.count = 0
        self.fallback = tail is None

    def __call__(self, raw):
        """Return the sequence of one serialized message."""
        self.count += 1
        if self.fallback:
            return deserialize_message(raw, self.cls).sequence
        endian = '<' if raw[1] & 1 else '>'
        end = len(raw) - (raw[3] & 0x03)
        value = struct.unpack_from(endian + self.code, raw, end - self.tail)[0]
        if self.count <= self.CHECK_FIRST or self.count % self.CHECK_EVERY == 0:
            exact = deserialize_message(raw, self.cls).sequence
            if exact != value:
                self.fallback = True
                return exact
        return value


def _has_sequence(cls):
    return cls.get_fields_and_field_types().get('sequence') in _INTEGERS


class _Topic:
    """One recorded topic: its subscription, connection and counts."""

    def __init__(self, name, msgtype, cls):
        self.name = name
        self.msgtype = msgtype
        self.cls = cls
        self.conn = None
        self.subscription = None
        sequenced = _has_sequence(cls)
        self.tracker = SequenceTracker() if sequenced else None
        self.sequence = SequenceReader(cls) if sequenced else None
        self.received = 0


class RecorderNode(GuardedNode, Node):
    """Records topics, as serialized messages, into a rosbag2 bag with MCAP storage."""

    # The recorder drives nothing: its safe state (an exception caught by the
    # guard) is logged and counted, not announced to the supervisor.
    ANNOUNCE_SAFE_STATE = False

    def __init__(self, bag_path, topics=None, namespace=DEFAULT_NAMESPACE, params_file=None,
                 node_name='recorder', run_info=None, **kwargs):
        """
        Open the bag and subscribe.

        :param bag_path: bag folder to create (must not exist)
        :param topics: topic names (relative ones resolve in ``namespace``); None:
            the ``topics`` parameter, whose default is :data:`DEFAULT_TOPICS`
        :param namespace: namespace of the node
        :param params_file: params file(s) of the run, stored with the bag
        :param node_name: node name
        :param run_info: extra entries for the bag's ``run_info.yaml``
        :param kwargs: passed to ``rclpy.node.Node`` (``context``,
            ``parameter_overrides``, ...)
        :raises RecordingError: the bag cannot be created, a type is unknown
        :raises ParameterError: a parameter override is out of range
        """
        super().__init__(node_name, namespace=namespace, **kwargs)
        self.bag = None
        self.stopped = False
        self.error = None
        self.final_report = None
        default_topics = list(topics) if topics is not None else list(DEFAULT_TOPICS)
        if not default_topics or not all(isinstance(t, str) and t for t in default_topics):
            raise RecordingError(f'topics {default_topics!r}: expected a list of topic names')
        topic_param = self.declare_parameter(
            'topics', default_topics, ParameterDescriptor(
                type=ParameterType.PARAMETER_STRING_ARRAY, read_only=True,
                description=(TOPICS_DESCRIPTION +
                             ' Read-only: set it in the params file or with -p.')))
        values = declare_node_params(self, list(PARAM_SPECS) + GUARD_SPECS)
        self.init_guard(values['handle_exceptions'])
        names = list(topic_param.value)
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.topics = {}
        self.pending = {}   # full name -> original name, type not known yet
        resolved = []
        for name in names:
            try:
                full = self.resolve_topic_name(name)
            except Exception as err:  # rclpy raises several kinds for a bad name
                raise RecordingError(f'topic {name!r}: {err}') from None
            if full in resolved:
                continue
            resolved.append(full)
            key = self._graph_key(full)
            msgtype = GRAPH_TOPICS.get(key) or GLOBAL_TOPICS.get(key)
            if msgtype is None:
                self.pending[full] = name
            else:
                self.topics[full] = _Topic(full, msgtype, message_class(msgtype))
        typestore = make_typestore()
        for topic in self.topics.values():
            ensure_type(typestore, topic.msgtype)
        self.bag = BagWriter(bag_path, params_file=params_file, typestore=typestore,
                             chunk_size=values['chunk_size'],
                             max_chunk_duration=values['max_chunk_duration'],
                             run_info={'topics': resolved, 'node': self.get_fully_qualified_name(),
                                       **(run_info or {})})
        # Receive stamps: the node clock, read through time.time_ns() (cheaper) while
        # it is the system clock; whether /clock drives it is checked every flush.
        self._sim_time = self.get_clock().ros_time_is_active
        for topic in list(self.topics.values()):
            self._subscribe(topic, self._qos_for(topic.name))
        self._diagnostics = DiagnosticsPublisher(self, f'{self.get_name()}: recording',
                                                 callback=self._status)
        self.create_timer(FLUSH_PERIOD, self._flush, clock=self._wall)
        if self.pending:
            self.create_timer(DISCOVERY_PERIOD, self._discover, clock=self._wall)
        self.get_logger().info(f'recording {len(resolved)} topics to {self.bag.path}')

    # -- subscriptions -------------------------------------------------------------

    def _graph_key(self, full):
        """Return the key of a resolved name in GRAPH_TOPICS / GLOBAL_TOPICS, or None."""
        if full in GLOBAL_TOPICS:
            return full
        prefix = self.get_namespace().rstrip('/') + '/'
        short = full[len(prefix):] if full.startswith(prefix) else ''
        return short if short in GRAPH_TOPICS else None

    def _qos_for(self, full):
        key = self._graph_key(full)
        if key in QOS_BY_TOPIC:
            return QOS_BY_TOPIC[key]
        return self._adapted_qos(full)

    def _adapted_qos(self, full):
        """Reliable / transient local only when every publisher offers it."""
        infos = self.get_publishers_info_by_topic(full)
        reliable = bool(infos) and all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE
                                       for i in infos)
        latched = bool(infos) and all(
            i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos)
        return QoSProfile(reliability=ReliabilityPolicy.RELIABLE if reliable else
                          ReliabilityPolicy.BEST_EFFORT, history=HistoryPolicy.KEEP_LAST,
                          depth=DEPTH, durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                          else DurabilityPolicy.VOLATILE)

    def _subscribe(self, topic, qos):
        self.topics[topic.name] = topic
        topic.subscription = self.create_subscription(
            topic.cls, topic.name, lambda raw, t=topic: self._on_message(t, raw), qos, raw=True)

    def _discover(self):
        """Subscribe to the topics whose type the ROS graph now knows."""
        if not self.pending or self.stopped:
            return
        for full, types in self.get_topic_names_and_types():
            if full not in self.pending or not types:
                continue
            name = self.pending.pop(full)
            try:
                cls = message_class(types[0])
                ensure_type(self.bag.typestore, types[0])
            except RecordingError as err:
                self.get_logger().error(f'topic {name}: {err}; not recorded')
                continue
            self._subscribe(_Topic(full, types[0], cls), self._adapted_qos(full))
            self.get_logger().info(f'recording {full} ({types[0]})')

    def _on_message(self, topic, raw):
        if self.stopped:
            return
        stamp = self.get_clock().now().nanoseconds if self._sim_time else time.time_ns()
        try:
            if topic.conn is None:
                qos = [rosbags_qos(i.qos_profile)
                       for i in self.get_publishers_info_by_topic(topic.name)]
                topic.conn = self.bag.add_topic(topic.name, topic.msgtype, qos=qos)
            self.bag.write(topic.conn, stamp, raw)
        except (OSError, RecordingError, WriterError) as err:
            self._fail(f'{topic.name}: {type(err).__name__}: {err}')
            return
        topic.received += 1
        if topic.tracker is not None:
            topic.tracker.add(topic.sequence(raw))

    def _flush(self):
        self._sim_time = self.get_clock().ros_time_is_active
        if not self.stopped:
            try:
                self.bag.flush_if_due()
            except (OSError, WriterError) as err:
                self._fail(f'{type(err).__name__}: {err}')

    def _fail(self, what):
        """Stop recording after a write error (disk full, ...); the diagnostics say ERROR."""
        self.error = f'recording stopped: cannot write {self.bag.mcap_path}: {what}'
        self.stopped = True
        self.get_logger().error(self.error)

    # -- reporting -----------------------------------------------------------------

    def report(self):
        """Return what was recorded: per topic the count, and published vs recorded."""
        topics = {}
        for name, topic in self.topics.items():
            entry = topic.tracker.as_dict() if topic.tracker is not None else \
                {'recorded': topic.received}
            entry['type'] = topic.msgtype
            topics[name] = entry
        for full in self.pending:
            topics[full] = {'recorded': 0, 'type': 'unknown (no publisher seen)'}
        tracked = [t.tracker for t in self.topics.values() if t.tracker is not None]
        published = sum(t.published for t in tracked)
        kept = sum(t.kept for t in tracked)
        messages = sum(t.received for t in self.topics.values())
        return {'bag': str(self.bag.path), 'messages': messages,
                'chunks_written': self.bag.chunks_written,
                'sequenced_published': published, 'sequenced_recorded': kept,
                'sequenced_kept_percent': round(100.0 * kept / published, 3) if published
                else None, 'topics': topics}

    def _status(self):
        if self.error:
            return ERROR, self.error, {'bag': str(self.bag.path)}
        if self.stopped:
            return OK, f'closed {self.bag.path}', {}
        report = self.report()
        lost = report['sequenced_published'] - report['sequenced_recorded']
        values = {'bag': report['bag'], 'messages': report['messages'],
                  'chunks_written': report['chunks_written']}
        for name, entry in report['topics'].items():
            if 'published' in entry:
                values[name] = f'{entry["kept"]} of {entry["published"]} published recorded'
            else:
                values[name] = f'{entry["recorded"]} recorded'
        if self.pending:
            values['waiting_for_type'] = ', '.join(sorted(self.pending))
        level = WARN if lost else OK
        message = (f'recording: {report["messages"]} messages; lost {lost} of '
                   f'{report["sequenced_published"]} sequenced') if lost else \
            f'recording: {report["messages"]} messages, no loss seen'
        return level, message, values

    def report_lines(self, report=None):
        """Return the report as printable lines."""
        report = report or self.report()
        lines = [f'bag {report["bag"]}: {report["messages"]} messages in '
                 f'{report["chunks_written"]} chunks']
        width = max((len(n) for n in report['topics']), default=0)
        for name, entry in report['topics'].items():
            line = f'  {name:<{width}}  {entry["recorded"]:>8}'
            if entry.get('published'):
                line += (f'   kept {entry["kept"]} of {entry["published"]} published '
                         f'({entry["kept_percent"]} %)')
                if entry.get('duplicates'):
                    line += f', {entry["duplicates"]} duplicates'
            lines.append(line)
        return lines

    def update_run_info(self, entries):
        """
        Add ``entries`` to the bag's ``run_info.yaml`` (before or after the bag closes).

        :param entries: dict of plain YAML values
        :raises RecordingError: the file cannot be written
        """
        self.bag.update_run_info(entries)

    def close(self):
        """Stop recording, close the bag (report included) and return the report; idempotent."""
        if self.stopped or self.bag is None:
            self.stopped = True
            return self.final_report
        self.stopped = True
        self.final_report = self.report()
        if self.error:
            self.final_report['error'] = self.error
        try:
            self.bag.close(report=self.final_report)
        except (OSError, RecordingError, WriterError) as err:
            self.get_logger().error(f'cannot close {self.bag.path}: {err}; '
                                    f'`recorder --recover {self.bag.path}` may save it')
        return self.final_report

    def on_flushed(self):
        """
        Close the bag, publish the final status and print the report.

        ``run_nodes`` calls this after the other nodes' ``on_shutdown`` messages
        (the controller's final 0 V) have gone out, so they are in the bag;
        the context is still valid.
        """
        if self.stopped or self.bag is None:
            return
        report = self.close()
        lost = report['sequenced_published'] - report['sequenced_recorded']
        try:
            self._diagnostics.set_callback(lambda: (
                WARN if lost else OK, f'closed {self.bag.path}: {report["messages"]} '
                f'messages, lost {lost}', {'bag': str(self.bag.path)}))
            self._diagnostics.publish()
        except Exception:  # the final status is a courtesy; the bag is closed anyway
            pass
        print('\n'.join(self.report_lines(report)), flush=True)

    def destroy_node(self):
        """Close the bag if still open, then destroy the node."""
        try:
            self.close()
        finally:
            super().destroy_node()


# -- command line -----------------------------------------------------------------

def params_files_from_args(argv):
    """Return the ``--params-file`` paths given after ``--ros-args``."""
    files, in_ros, args = [], False, iter(argv)
    for arg in args:
        if arg == '--ros-args':
            in_ros = True
        elif arg == '--':
            in_ros = False
        elif in_ros and arg == '--params-file':
            path = next(args, None)
            if path:
                files.append(path)
    return files


def default_bag_path(root=DEFAULT_OUT_ROOT, now=None):
    """
    Return ``<root>/<YYYY-mm-dd_HH-MM-SS>`` (with ``_2``, ``_3`` ... if it exists).

    :param root: folder of the bags
    :param now: datetime to name the bag after (default: the current local time)
    """
    now = now or datetime.datetime.now()
    base = Path(root) / now.strftime('%Y-%m-%d_%H-%M-%S')
    path, n = base, 1
    while path.exists():
        n += 1
        path = base.with_name(f'{base.name}_{n}')
    return path


def _parser():
    parser = HelpParser(
        prog='recorder', description="Record the graph's topics into a rosbag2 bag (MCAP "
                                     'storage), or recover the bag of a killed recorder.',
        epilog='A params file given with --ros-args --params-file is stored with the bag; '
               '-p use_sim_time:=true records on simulated time.',
        epilog_factory=lambda: node_epilog(['recorder']))
    parser.add_argument('--out', metavar='DIR',
                        help='bag folder to create (default out/bags/<timestamp>); with '
                             '--recover: the recovered bag (default BAG_recovered)')
    parser.add_argument('--topics', nargs='+', metavar='TOPIC',
                        help="topics to record (default: the graph's topics, /diagnostics, "
                             '/parameter_events, /clock)')
    parser.add_argument('--namespace', default=DEFAULT_NAMESPACE,
                        help=f'namespace of the graph (default {DEFAULT_NAMESPACE})')
    parser.add_argument('--recover', metavar='BAG',
                        help='rebuild a readable bag from the bag of a killed recorder')
    parser.add_argument('--in-place', action='store_true',
                        help='with --recover: write the recovered bag into BAG itself (the '
                             'broken file is kept as <name>.mcap.broken)')
    return parser


def _recover(opts):
    try:
        report = recover(opts.recover, out=opts.out, in_place=opts.in_place)
    except RecordingError as err:
        print(f'recorder: error: {" ".join(str(err).split())}', file=sys.stderr)
        return 2
    except OSError as err:
        print(f'recorder: error: {opts.recover}: {err.strerror or err}', file=sys.stderr)
        return 2
    print('\n'.join(report.lines()))
    return 0


def main(args=None):
    """Record until SIGINT or SIGTERM, or recover a bag with ``--recover``."""
    argv = list(sys.argv if args is None else args)
    parser = _parser()
    opts = parser.parse_args(non_ros_args(argv)[1:])
    if opts.recover:
        if opts.topics:
            parser.error('--topics cannot be used with --recover')
        return _recover(opts)
    if opts.in_place:
        parser.error('--in-place goes with --recover')
    out = Path(opts.out) if opts.out else default_bag_path()
    params = params_files_from_args(argv)

    def build(context):
        return RecorderNode(out, topics=opts.topics, namespace=opts.namespace,
                            params_file=params or None, context=context,
                            run_info={'command': ' '.join([os.path.basename(argv[0])] +
                                                          argv[1:])})
    return run_nodes(build, args=argv, prog='recorder')


if __name__ == '__main__':
    raise SystemExit(main())
