# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Read rosbag2 bags into numpy arrays, one :class:`TopicData` per topic and a column per field.

:func:`read_bag` opens a bag with ``rosbags.highlevel.AnyReader``, which reads
rosbag2 bags in sqlite3 and MCAP storage (the project's own and those of
``ros2 bag record``) and decodes every message with the definitions stored in
the bag. A bag that lacks the definition of a ``clutch_actuator_interfaces``
type (or of the standard types) is decoded with the installed ``.msg`` files
(:func:`interface_typestore`).

Topics are matched by the last component of their name, so ``/clutch/joint_states``
and ``/rig2/joint_states`` both are ``joint_states``. Times are the header
stamps (the sample time) for stamped messages and the bag's log time
otherwise (``std_msgs/Float64`` on ``motor_voltage``); a log time is mapped
onto the stamp clock through ``joint_states`` when the two clocks differ
(a lockstep run recorded with wall-clock receive times).

Columns: every top-level number, bool and string of a message by its field
name (``ControllerState.voltage`` is ``voltage``); ``sensor_msgs/JointState``
gives ``<joint>.position``, ``<joint>.velocity`` and ``<joint>.effort`` per
joint name (NaN where a joint or a value is missing).
"""

from dataclasses import dataclass, field, fields, is_dataclass
import math
from pathlib import Path
import sys

from clutch_actuator.core.errors import ClutchActuatorError
from clutch_actuator.graph import bag_topics
import numpy as np

#: The graph's topics, by the last component of their names: what ``recorder`` records
#: in the graph's namespace (:func:`clutch_actuator.graph.bag_topics`).
GRAPH_TOPICS = bag_topics()

#: Topics of one message per sample (a repeated stamp is the same sample sent again).
SAMPLE_TOPICS = ('joint_states', 'drivetrain_state', 'actuator_state', 'controller_state',
                 'position_target')

#: Joint names of ``drivetrain_state`` in the order plant_sim publishes them (``engine``,
#: the ECU's engine torque, last and only where the backend has it: not over CAN).
DRIVETRAIN_JOINTS = ('input_shaft', 'output_shaft', 'inertia_disk', 'engine')

INTERFACES = 'clutch_actuator_interfaces'
JOINT_STATE = 'sensor_msgs/msg/JointState'


class BagError(ClutchActuatorError):
    """A bag cannot be analysed; the message names the file and what is wrong."""


@dataclass
class TopicData:
    """
    The messages of one topic as arrays.

    :param name: full topic name, e.g. ``/clutch/joint_states``
    :param msgtype: ROS type, e.g. ``sensor_msgs/msg/JointState``
    :param stamp_ns: header stamps [ns] (int64), the log times for unstamped types
    :param log_ns: the bag's log (receive) times [ns] (int64)
    :param stamped: the type has a ``std_msgs/Header``
    :param columns: field name -> array (float, bool, int or object for strings)
    """

    name: str
    msgtype: str
    stamp_ns: np.ndarray
    log_ns: np.ndarray
    stamped: bool
    columns: dict = field(default_factory=dict)

    @property
    def t(self):
        """Return the sample times [s] (stamps, else log times)."""
        return self.stamp_ns / 1e9

    def __len__(self):
        """Return the number of messages."""
        return int(self.stamp_ns.size)

    def __contains__(self, column):
        """Return True if the topic has this column."""
        return column in self.columns

    def __getitem__(self, column):
        """Return one column."""
        return self.columns[column]

    def has(self, *columns):
        """Return True if every column exists and holds at least one finite value."""
        for c in columns:
            values = self.columns.get(c)
            if values is None or values.size == 0:
                return False
            if values.dtype.kind == 'f' and not np.isfinite(values).any():
                return False
        return True


@dataclass
class BagData:
    """
    One bag, read.

    :param path: the bag (folder or storage file) as given
    :param storage: ``mcap``, ``sqlite3`` or ``rosbag1``
    :param start_ns: first log time [ns]
    :param end_ns: last log time [ns]
    :param topic_counts: full topic name -> (type, message count) of every topic in the bag
    :param topics: last name component -> :class:`TopicData` of the graph's topics
    :param params: :class:`~clutch_actuator.core.params.ModelParams` used for constants
        (k_t, J_a, ...)
    :param params_source: where ``params`` came from
    :param custom_data: the bag's ``custom_data`` metadata (rosbag2 >= 6)
    :param notes: remarks made while reading (renamed topics, clocks, definitions)
    :param run_info: the recorder's ``run_info.yaml`` beside the bag ({} if none)
    """

    path: Path
    storage: str
    start_ns: int
    end_ns: int
    topic_counts: dict
    topics: dict
    params: object
    params_source: str
    custom_data: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)
    run_info: dict = field(default_factory=dict)

    @property
    def name(self):
        """Return a short name for the bag (its folder or file name)."""
        return self.path.name if self.path.is_dir() else self.path.stem

    @property
    def duration_s(self):
        """Return the span of the log times [s]."""
        return max(0, self.end_ns - self.start_ns) / 1e9

    @property
    def message_count(self):
        """Return the number of messages in the bag (all topics)."""
        return int(sum(count for _, count in self.topic_counts.values()))

    def topic(self, short):
        """Return the :class:`TopicData` of a graph topic by its last name component, or None."""
        return self.topics.get(short)

    def has(self, short, *columns):
        """Return True if the bag has this topic with messages (and these columns)."""
        data = self.topics.get(short)
        return data is not None and len(data) > 0 and data.has(*columns)


# -- Types --------------------------------------------------------------------

def _interfaces_msg_dir():
    """Return the folder of the installed .msg files, else the source folder, else None."""
    try:
        from ament_index_python.packages import get_package_share_directory
        share = Path(get_package_share_directory(INTERFACES)) / 'msg'
        if any(share.glob('*.msg')):
            return share
    except (ImportError, LookupError, ValueError, OSError):
        pass
    source = Path(__file__).resolve().parents[2] / INTERFACES / 'msg'
    return source if any(source.glob('*.msg')) else None


def interface_types():
    """Return the rosbags type definitions of the ``clutch_actuator_interfaces`` messages."""
    from rosbags.typesys import get_types_from_msg
    folder = _interfaces_msg_dir()
    types = {}
    if folder is not None:
        for path in sorted(folder.glob('*.msg')):
            types.update(get_types_from_msg(path.read_text(), f'{INTERFACES}/msg/{path.stem}'))
    return types


def interface_typestore():
    """Return a rosbags typestore of ROS 2 Jazzy (else Humble) with the project's messages."""
    from rosbags.typesys import get_typestore, Stores
    store = get_typestore(getattr(Stores, 'ROS2_JAZZY', Stores.ROS2_HUMBLE))
    store.register(interface_types())
    return store


def _complete_types(reader, fallback):
    """Register the types the bag's definitions lack; return the names added."""
    missing = {c.msgtype for c in reader.connections} - set(reader.typestore.fielddefs)
    if not missing:
        return []
    # Add every type the fallback knows and the reader does not (dependencies included).
    extra = {name: definition for name, definition in fallback.fielddefs.items()
             if name not in reader.typestore.fielddefs}
    reader.typestore.register(extra)
    return sorted(missing & set(fallback.fielddefs))


# -- Reading ------------------------------------------------------------------

def _storage_of(path):
    if path.is_dir():
        files = [p.suffix for p in path.iterdir()]
        return 'mcap' if '.mcap' in files else 'sqlite3' if '.db3' in files else 'unknown'
    return {'.mcap': 'mcap', '.db3': 'sqlite3', '.bag': 'rosbag1'}.get(path.suffix, 'unknown')


def _check_path(path):
    """Raise BagError for a path that cannot be a bag, naming what is wrong."""
    if not path.exists():
        raise BagError(f'{path}: no such file or folder')
    if path.is_dir():
        if not (path / 'metadata.yaml').is_file():
            storage = [p.name for p in path.iterdir() if p.suffix in ('.mcap', '.db3')]
            if storage:
                raise BagError(f'{path}: no metadata.yaml beside {storage[0]} (a recording '
                               'that was killed leaves none; recover it with '
                               '"ros2 run clutch_actuator recorder --recover ' + str(path) +
                               '", or pass the storage file itself if it is complete)')
            raise BagError(f'{path}: not a rosbag2 bag (no metadata.yaml)')
    elif path.suffix not in ('.mcap', '.db3', '.bag'):
        raise BagError(f'{path}: not a bag (expected a rosbag2 folder or a .mcap, .db3 or '
                       '.bag file)')
    elif path.stat().st_size == 0:
        raise BagError(f'{path}: empty file')


def _read_metadata(path):
    """Return the bag's custom_data from metadata.yaml ({} if none or unreadable)."""
    import yaml
    meta = path / 'metadata.yaml' if path.is_dir() else path.parent / 'metadata.yaml'
    try:
        info = yaml.safe_load(meta.read_text()) or {}
    except (OSError, yaml.YAMLError):
        return {}
    data = info.get('rosbag2_bagfile_information', {}) if isinstance(info, dict) else {}
    custom = data.get('custom_data') if isinstance(data, dict) else None
    return {str(k): str(v) for k, v in custom.items()} if isinstance(custom, dict) else {}


def _read_run_info(path):
    """Return the recorder's run_info.yaml beside the bag as a dict ({} if none or bad)."""
    import yaml
    folder = path if path.is_dir() else path.parent
    try:
        info = yaml.safe_load((folder / 'run_info.yaml').read_text())
    except (OSError, yaml.YAMLError):
        return {}
    return info if isinstance(info, dict) else {}


def _params_from_text(text):
    """Return ModelParams from a ROS params file's text, or None if it has no model block."""
    import yaml
    from clutch_actuator.core.config import model_block
    from clutch_actuator.core.params import from_dict
    data = yaml.safe_load(text)
    if not isinstance(data, dict) or '/**' not in data:
        return None
    return from_dict(model_block(data), partial=True)


def find_params(path, custom_data):
    """
    Return (ModelParams, source) for a bag: the params stored with it, else the defaults.

    Looked up, in order: a ``custom_data`` value of the metadata holding a params
    file; a YAML file with a ``/**: ros__parameters: model:`` block in the bag
    folder (e.g. ``params.yaml``).

    :param path: the bag folder or storage file
    :param custom_data: the bag's custom_data dict
    """
    from clutch_actuator.core.params import ModelParams
    import yaml
    problems = []
    for key, text in sorted(custom_data.items()):
        if 'ros__parameters' not in text:
            continue
        try:
            params = _params_from_text(text)
        except (ClutchActuatorError, ValueError, TypeError, yaml.YAMLError) as err:
            problems.append(f'custom_data {key}: {" ".join(str(err).split())}')
            continue
        if params is not None:
            return params, f'custom_data "{key}" of metadata.yaml'
    folder = path if path.is_dir() else path.parent
    for candidate in sorted(folder.glob('*.yaml')) + sorted(folder.glob('*.yml')):
        if candidate.name == 'metadata.yaml':
            continue
        try:
            text = candidate.read_text()
            if 'ros__parameters' not in text:
                continue
            params = _params_from_text(text)
        except (OSError, ClutchActuatorError, ValueError, TypeError, yaml.YAMLError) as err:
            problems.append(f'{candidate.name}: {" ".join(str(err).split())}')
            continue
        if params is not None:
            return params, candidate.name
    source = 'defaults (no params stored with the bag)'
    if problems:
        source = 'defaults (params stored with the bag unreadable: ' + '; '.join(problems) + ')'
    return ModelParams(), source


def _scalar_names(msg):
    """Return the names of the top-level number, bool and string fields of a message."""
    if not is_dataclass(msg):
        return ()
    # Constants (upper case) and rosbags' __msgtype__ are not message fields.
    return tuple(f.name for f in fields(msg) if f.name != 'header' and
                 not f.name.startswith('__') and not f.name.isupper() and
                 isinstance(getattr(msg, f.name), (bool, int, float, str)))


def _stamp_ns(msg):
    header = getattr(msg, 'header', None)
    stamp = getattr(header, 'stamp', None)
    if stamp is None:
        return None
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def _column_array(values):
    """Return a list of field values as an array: bool, float (NaN for None) or object."""
    sample = next((v for v in values if v is not None), None)
    if isinstance(sample, str):
        return np.array(['' if v is None else v for v in values], dtype=object)
    if isinstance(sample, bool) and all(v is not None for v in values):
        return np.array(values, dtype=bool)
    return np.array([math.nan if v is None else float(v) for v in values])


class _Collector:
    """Gathers the rows of one topic, then turns them into a :class:`TopicData`."""

    def __init__(self, name, msgtype):
        self.name, self.msgtype = name, msgtype
        self.stamps, self.logs, self.rows = [], [], []
        self.stamped = None
        self.names = None

    def add(self, log_ns, msg):
        stamp = _stamp_ns(msg)
        if self.stamped is None:
            self.stamped = stamp is not None
        self.stamps.append(log_ns if stamp is None else stamp)
        self.logs.append(log_ns)
        if self.msgtype == JOINT_STATE:
            row = {}
            names = list(msg.name) or [str(i) for i in range(len(msg.position) or
                                                             len(msg.velocity) or
                                                             len(msg.effort))]
            for kind in ('position', 'velocity', 'effort'):
                values = getattr(msg, kind)
                for i, joint in enumerate(names):
                    row[f'{joint}.{kind}'] = float(values[i]) if i < len(values) else math.nan
            self.rows.append(row)
            return
        if self.names is None:
            self.names = _scalar_names(msg)
        self.rows.append(tuple(getattr(msg, n) for n in self.names))

    def finish(self):
        stamps = np.asarray(self.stamps, dtype=np.int64)
        logs = np.asarray(self.logs, dtype=np.int64)
        columns = {}
        if self.msgtype == JOINT_STATE:
            keys = []
            for row in self.rows:
                keys.extend(k for k in row if k not in keys)
            for k in keys:
                columns[k] = _column_array([row.get(k) for row in self.rows])
        elif self.names:
            for k, values in zip(self.names, zip(*self.rows)):
                columns[k] = _column_array(list(values))
        data = TopicData(self.name, self.msgtype, stamps, logs, bool(self.stamped), columns)
        return _sorted_unique(data, self.name.rsplit('/', 1)[-1] in SAMPLE_TOPICS)


def _sorted_unique(data, samples=True):
    """
    Sort by stamp; of a sample topic keep the last message of each stamp (a re-sent sample).

    Event topics (status, commands) and unstamped ones keep every message.
    """
    if len(data) == 0 or not data.stamped or not samples:
        order = np.argsort(data.stamp_ns, kind='stable')
    else:
        # Last occurrence of each stamp, in stamp order.
        reverse = data.stamp_ns[::-1]
        _, first_in_reverse = np.unique(reverse, return_index=True)
        order = (data.stamp_ns.size - 1 - first_in_reverse)
    data.stamp_ns, data.log_ns = data.stamp_ns[order], data.log_ns[order]
    data.columns = {k: v[order] for k, v in data.columns.items()}
    return data


def _pick_connections(connections, wanted):
    """Return {short name: [connections]} for the wanted topics, and notes on ambiguities."""
    by_short, notes = {}, []
    for conn in connections:
        short = conn.topic.rstrip('/').rsplit('/', 1)[-1]
        if short in wanted:
            by_short.setdefault(short, {}).setdefault(conn.topic, []).append(conn)
    picked = {}
    for short, topics in by_short.items():
        if len(topics) > 1:
            best = max(topics, key=lambda name: sum(c.msgcount for c in topics[name]))
            notes.append(f'several topics named {short} ({", ".join(sorted(topics))}); '
                         f'using {best}, the one with the most messages')
        else:
            best = next(iter(topics))
        picked[short] = topics[best]
    return picked, notes


def _map_log_to_stamps(bag):
    """Put log-time-only topics on the stamp clock through joint_states (if clocks differ)."""
    ref = bag.topics.get('joint_states') or bag.topics.get('drivetrain_state')
    if ref is None or not ref.stamped or len(ref) < 2:
        return
    offset = np.median(ref.log_ns - ref.stamp_ns) / 1e9
    for data in bag.topics.values():
        if data.stamped or len(data) == 0:
            continue
        if abs(offset) < 1e-3:
            continue
        logs = data.log_ns.astype(float)
        mapped = np.interp(logs, ref.log_ns.astype(float), ref.stamp_ns.astype(float))
        data.stamp_ns = np.round(mapped).astype(np.int64)
        bag.notes.append(f'{data.name} has no header: its log times were mapped onto the '
                         f'stamp clock of {ref.name} (log minus stamp: {offset:.3f} s)')


def read_bag(path, topics=GRAPH_TOPICS, progress=None):
    """
    Read a bag's graph topics into arrays.

    :param path: rosbag2 folder (with metadata.yaml) or a single .mcap / .db3 file
    :param topics: last name components of the topics to read
    :param progress: show a tqdm bar on stderr: True, False, or None for "if stderr is a
        terminal"
    :raises BagError: the path does not exist, is no bag, is empty, truncated or corrupt,
        or holds none of the graph's topics; the message names the file
    :return: :class:`BagData`
    """
    from rosbags.highlevel import AnyReader
    from tqdm import tqdm
    path = Path(path)
    _check_path(path)
    custom = _read_metadata(path)
    fallback = interface_typestore()
    try:
        reader = AnyReader([path], default_typestore=fallback)
        reader.open()
    except FileNotFoundError as err:
        raise BagError(f'{path}: {err}') from None
    except Exception as err:  # rosbags and its storage layers raise many kinds
        raise BagError(f'{path}: cannot open the bag (truncated or corrupt?): {_why(err)}') \
            from None
    notes = []
    try:
        added = _complete_types(reader, fallback)
        if added:
            notes.append('no message definition stored for ' + ', '.join(added) +
                         '; decoded with the installed definitions')
        counts = {}
        for conn in reader.connections:
            kind, n = counts.get(conn.topic, (conn.msgtype, 0))
            counts[conn.topic] = (kind, n + conn.msgcount)
        if not counts or sum(n for _, n in counts.values()) == 0:
            raise BagError(f'{path}: empty bag (no messages)')
        picked, more = _pick_connections(reader.connections, set(topics))
        notes.extend(more)
        if not picked or all(sum(c.msgcount for c in conns) == 0 for conns in picked.values()):
            have = ', '.join(sorted(counts)) or 'nothing'
            raise BagError(f'{path}: none of the graph topics ({", ".join(topics)}) in the '
                           f'bag; it holds {have}')
        collectors = {c.id: (short, _Collector(c.topic, c.msgtype))
                      for short, conns in picked.items() for c in conns}
        by_short = {}
        for short, col in collectors.values():
            by_short.setdefault(short, []).append(col)
        wanted = [c for conns in picked.values() for c in conns]
        total = sum(c.msgcount for c in wanted)
        start, end = reader.start_time, reader.end_time
        disable = None if progress is None else not progress
        with tqdm(total=total, unit='msg', desc=path.name, file=sys.stderr, disable=disable,
                  leave=False, mininterval=0.5) as bar:
            for i, (conn, log_ns, raw) in enumerate(reader.messages(connections=wanted)):
                msg = reader.deserialize(raw, conn.msgtype)
                collectors[conn.id][1].add(log_ns, msg)
                if i % 1000 == 999:
                    bar.update(1000)
            bar.update(total - bar.n)
    except BagError:
        raise
    except Exception as err:  # a corrupt chunk can fail in any decoding layer
        raise BagError(f'{path}: cannot read the bag (truncated or corrupt?): '
                       f'{_why(err)}') from None
    finally:
        try:
            reader.close()
        except Exception:  # already failed: the first error is the one to report
            pass
    data = {}
    for short, cols in by_short.items():
        finished = [c.finish() for c in cols]
        data[short] = finished[0] if len(finished) == 1 else _concat(finished)
    params, source = find_params(path, custom)
    bag = BagData(path=path, storage=_storage_of(path), start_ns=int(start), end_ns=int(end),
                  topic_counts=counts, topics=data, params=params, params_source=source,
                  custom_data=custom, notes=notes, run_info=_read_run_info(path))
    _map_log_to_stamps(bag)
    return bag


def _concat(parts):
    """Join the data of one topic recorded through several connections."""
    keys = []
    for p in parts:
        keys.extend(k for k in p.columns if k not in keys)
    columns = {}
    for k in keys:
        chunks = []
        for p in parts:
            if k in p.columns:
                chunks.append(p.columns[k])
            else:
                chunks.append(np.full(len(p), math.nan))
        columns[k] = np.concatenate(chunks)
    joined = TopicData(parts[0].name, parts[0].msgtype,
                       np.concatenate([p.stamp_ns for p in parts]),
                       np.concatenate([p.log_ns for p in parts]),
                       all(p.stamped for p in parts), columns)
    return _sorted_unique(joined, joined.name.rsplit('/', 1)[-1] in SAMPLE_TOPICS)


def _why(err):
    text = ' '.join(str(err).split())
    return f'{type(err).__name__}: {text}' if text else type(err).__name__


# -- Aligned signals ------------------------------------------------------------

#: Signal name -> (topic, column) candidates, first found wins.
SIGNALS = {
    'position': [('joint_states', 'motor.position'), ('controller_state', 'position')],
    'velocity': [('joint_states', 'motor.velocity')],
    'effort': [('joint_states', 'motor.effort')],
    'input_speed': [('drivetrain_state', 'input_shaft.velocity')],
    'output_speed': [('drivetrain_state', 'output_shaft.velocity')],
    'disk_speed': [('drivetrain_state', 'inertia_disk.velocity')],
    'input_torque': [('drivetrain_state', 'input_shaft.effort')],
    'output_torque': [('drivetrain_state', 'output_shaft.effort')],
    'engine_torque': [('drivetrain_state', 'engine.effort')],
    'voltage': [('controller_state', 'voltage'), ('motor_voltage', 'data')],
    'error': [('controller_state', 'error')],
    'saturated': [('controller_state', 'saturated')],
    'reference': [('controller_state', 'reference'), ('position_target', 'position')],
    'motor_current': [('actuator_state', 'motor_current')],
    'stroke': [('actuator_state', 'stroke')],
    'plate_angle': [('actuator_state', 'plate_angle')],
    'plate_velocity': [('actuator_state', 'plate_velocity')],
    'link_torque': [('actuator_state', 'link_torque')],
    'clutch_torque': [('actuator_state', 'clutch_torque')],
    'phase': [('actuator_state', 'phase')],
}

#: Topics whose samples define the common time base, in order of preference.
BASE_TOPICS = ('drivetrain_state', 'joint_states', 'controller_state', 'actuator_state',
               'motor_voltage')


def _joint_column(data, joint, kind, index):
    """Return a JointState column by joint name, else by position in the message."""
    key = f'{joint}.{kind}'
    if key in data.columns:
        return data.columns[key]
    fallback = f'{index}.{kind}'
    return data.columns.get(fallback)


def _column(bag, topic, column):
    data = bag.topics.get(topic)
    if data is None or len(data) == 0:
        return None
    if topic == 'drivetrain_state' and '.' in column:
        joint, kind = column.split('.', 1)
        if joint in DRIVETRAIN_JOINTS:
            return _joint_column(data, joint, kind, DRIVETRAIN_JOINTS.index(joint))
    if topic == 'joint_states' and column.startswith('motor.'):
        return _joint_column(data, 'motor', column.split('.', 1)[1], 0)
    return data.columns.get(column)


def _hold(src_ns, values, at_ns):
    """Sample ``values`` (given at ``src_ns``) at ``at_ns``, holding the previous sample."""
    idx = np.searchsorted(src_ns, at_ns, side='right') - 1
    out = values[np.clip(idx, 0, values.size - 1)]
    if values.dtype.kind == 'f':
        out = np.where(idx < 0, np.nan, out)
    return out


def signals(bag, names=None):
    """
    Return the bag's signals on one time base, as ``ScenarioDriver.series`` does live.

    The time base is the set of stamps that the graph's sensor and controller topics
    share (exact nanosecond match: each ``controller_state`` carries the stamp of
    the sample it answers). When the topics' stamps do not coincide (real-time
    recordings) the base is the first topic of :data:`BASE_TOPICS` present, from the
    first time all of them have a sample, and the others are held at their latest
    sample. Signals whose topic is absent are left out. ``slip`` = input minus output shaft speed.

    :param bag: :class:`BagData`
    :param names: signal names of :data:`SIGNALS` (default: all)
    :return: dict with ``t`` [s], ``t_ns`` and one array per available signal
    """
    names = list(SIGNALS) if names is None else list(names)
    found = {}
    for name in names:
        for topic, column in SIGNALS[name]:
            values = _column(bag, topic, column)
            if values is not None and values.size:
                found[name] = (topic, values)
                break
    core = [t for t in ('joint_states', 'drivetrain_state', 'controller_state')
            if t in {topic for topic, _ in found.values()}]
    if not core:
        core = sorted({topic for topic, _ in found.values()})
    if not core:
        return {'t': np.zeros(0), 't_ns': np.zeros(0, dtype=np.int64)}
    stamps = [bag.topics[t].stamp_ns for t in core]
    common = stamps[0]
    for s in stamps[1:]:
        common = np.intersect1d(common, s)
    if common.size < 0.5 * min(s.size for s in stamps):
        base = next(t for t in BASE_TOPICS if t in core or t in bag.topics)
        common = bag.topics[base].stamp_ns
        # From the first time every core topic has a sample, so that none is undefined.
        common = common[common >= max(s[0] for s in stamps)]
    out = {'t_ns': common, 't': common / 1e9}
    for name, (topic, values) in found.items():
        src = bag.topics[topic].stamp_ns
        if src.size == common.size and np.array_equal(src, common):
            out[name] = values
            continue
        pos = np.searchsorted(src, common)
        exact = (pos < src.size) & (src[np.minimum(pos, src.size - 1)] == common)
        if exact.all():
            out[name] = values[pos]
        else:
            out[name] = _hold(src, values, common)
    if 'input_speed' in out and 'output_speed' in out:
        out['slip'] = out['input_speed'] - out['output_speed']
    return out
