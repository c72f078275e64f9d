# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The graph's interface in one table: every topic, its type, QoS, writers and readers.

:data:`TABLE` holds one :class:`Topic` per topic that the graph's nodes create.
What the code used to spell out by hand in several places is derived from it:

* each node's default topic names, the ``TOPICS`` of ``plant_sim``,
  ``controller``, ``supervisor`` and ``can_bridge`` (:func:`node_topics`);
* the topics that must have a single writer (:func:`single_writer_topics`), and
  which of them each node watches with ``GuardedNode.watch_single_writers``
  (:func:`checked_topics`);
* the QoS profiles by name (:data:`QOS`; rclpy profiles from :func:`qos_profile`,
  re-exported by ``nodes.common`` as ``CONTROL_QOS``, ``STATUS_QOS``, ...);
* what ``recorder`` records by default and the QoS it subscribes with
  (:func:`recorded_topics`);
* the topics the analysis reads from a bag (:func:`bag_topics`);
* the README's tables (:func:`markdown`, :func:`action_markdown`; ``python -m
  clutch_actuator.graph`` prints them).

:data:`ACTIONS` holds the graph's actions (:class:`ActionEntry`): who serves and
who calls each, and the hidden topics and services an action is made of on the
wire (:meth:`ActionEntry.topics`, :meth:`ActionEntry.services`).

Names are relative and resolve in the node's namespace (``/clutch`` with ``bringup``
and the launch file), except the global ``/clock``, ``/diagnostics``,
``/parameter_events`` and ``/rosout`` and the node-private ``~/transition_event``.

Writers and readers are node names, with ``(lockstep)`` or ``(real time)`` when a
node creates that endpoint in one mode only (its ``lockstep`` parameter). The
table lists what the nodes create; QoS overrides (``qos_overrides.*``) and
remapping change what a run uses.

ROS-light: importing this module imports neither rclpy nor any message package, so the
analysis, which reads bags with rosbags and numpy alone, uses it where ROS is not
installed. Message classes (:meth:`Topic.message_class`) and rclpy QoS profiles
(:func:`qos_profile`) are built on first use.
"""

from dataclasses import dataclass
import importlib
import re

REAL_TIME = 'real time'
LOCKSTEP = 'lockstep'

#: The graph's own nodes (their default names) and the tools that drive it.
GRAPH_NODES = ('plant_sim', 'can_bridge', 'amplifier_emulator', 'controller', 'supervisor',
               'recorder')
DRIVERS = ('scenario_driver', 'identification_driver', 'engage')

#: Endpoint groups a table entry may name instead of nodes.
GROUPS = {'every graph node': GRAPH_NODES, 'every node': GRAPH_NODES + DRIVERS}


@dataclass(frozen=True)
class QosSpec:
    """
    One QoS profile: history is always KEEP_LAST; deadline and liveliness are the defaults.

    :param reliability: ``reliable`` or ``best_effort``
    :param durability: ``volatile`` or ``transient_local``
    :param depth: history depth [messages]
    :param why: what the profile is for, and why these settings
    :param lifespan: lifespan [s] (0: infinite)
    """

    reliability: str
    durability: str
    depth: int
    why: str
    lifespan: float = 0.0


#: The QoS profiles by name. The first group is what the graph's nodes create; the
#: recorder's own profiles follow; the last are ROS's profiles for its own topics.
QOS = {
    'CONTROL': QosSpec(
        'best_effort', 'volatile', 1,
        '1 kHz sensor and command topics: only the newest sample matters, and reliable '
        'delivery could block the control tick on a slow reader; losses are counted '
        'through `sequence`'),
    'MONITOR': QosSpec(
        'best_effort', 'volatile', 1000,
        'subscribers that keep every sample of a control-rate topic (recorder, scenario '
        'drivers, test probes): best effort to match the publishers, deep enough that a '
        'busy executor drops nothing'),
    'STATUS': QosSpec(
        'reliable', 'transient_local', 10,
        'supervisor status, on change and at a low rate: every transition should arrive, '
        'and a late subscriber such as `engage` gets the latest one at once'),
    'COMMAND': QosSpec(
        'reliable', 'volatile', 10,
        'engagement commands: rare and each one matters; volatile, so a supervisor that '
        'restarts never replays an old LAUNCH'),
    'SAFE_STATE': QosSpec(
        'reliable', 'volatile', 10,
        'every safe-state entry should reach the supervisor; volatile, so a supervisor '
        'started later does not latch on an old one'),
    'DIAGNOSTICS': QosSpec(
        'reliable', 'volatile', 10,
        '/diagnostics at about 1 Hz, reliable as diagnostic_updater publishes it'),
    'CLOCK': QosSpec(
        'reliable', 'volatile', 10,
        "simulated time; rclpy's default profile with a depth of 10"),
    'RECORD_RELIABLE': QosSpec(
        'reliable', 'volatile', 1000,
        'recorder: reliable topics that it must not lose (/diagnostics, /parameter_events)'),
    'RECORD_LATCHED': QosSpec(
        'reliable', 'transient_local', 100,
        'recorder: engagement_status, with the current status at once'),
    'RECORD_COMMAND': QosSpec(
        'reliable', 'volatile', 100,
        'recorder: engagement_command'),
    'PARAMETER_EVENTS': QosSpec(
        'reliable', 'volatile', 1000,
        "rclpy's profile for /parameter_events (`qos_profile_parameter_events`)"),
    'LIFECYCLE': QosSpec(
        'reliable', 'volatile', 10,
        "rcl_lifecycle's publisher of transition events (rmw's default profile)"),
    'ROSOUT': QosSpec(
        'reliable', 'transient_local', 1000,
        "rcl's profile for /rosout (`rcl_qos_profile_rosout_default`)", lifespan=10.0),
}


@dataclass(frozen=True)
class Topic:
    """
    One topic of the graph.

    :param key: the key in the nodes' ``topics`` dicts and their ``topics=`` overrides
    :param name: default name: relative, global (``/...``) or private (``~/...``)
    :param msgtype: ROS type string, e.g. ``sensor_msgs/msg/JointState``
    :param qos: name in :data:`QOS` of the profile its writers offer and the graph's
        nodes read it with
    :param writers: nodes that publish it (names, groups of :data:`GROUPS`, or
        ``node (lockstep)`` / ``node (real time)``)
    :param readers: nodes that subscribe to it (the recorder is added by ``recorded``)
    :param description: what it carries, with units
    :param checked_by: nodes that refuse to act while it has more than one writer
        (``GuardedNode.watch_single_writers``); empty: several writers are allowed
    :param recorded: name in :data:`QOS` of the profile ``recorder`` subscribes with;
        None: not recorded by default
    :param created_by: shared code that creates the writers (not the node's own
        ``TOPICS``), e.g. ``GuardedNode``
    """

    key: str
    name: str
    msgtype: str
    qos: str
    writers: tuple
    readers: tuple
    description: str
    checked_by: tuple = ()
    recorded: str = None
    created_by: str = None

    @property
    def single_writer(self):
        """Return True if the topic must have one writer (some node checks it)."""
        return bool(self.checked_by)

    @property
    def is_global(self):
        """Return True for a name outside the node's namespace (``/clock``)."""
        return self.name.startswith('/')

    @property
    def subscribers(self):
        """Return the readers, with ``recorder`` when it records the topic by default."""
        return self.readers + (('recorder',) if self.recorded else ())

    def message_class(self):
        """Import and return the Python message class (needs the message package)."""
        return message_class(self.msgtype)

    def written_by(self, node, lockstep=False):
        """Return True if ``node`` publishes this topic in the given mode."""
        return _has(self.writers, node, lockstep)

    def read_by(self, node, lockstep=False):
        """Return True if ``node`` subscribes to this topic in the given mode."""
        return _has(self.subscribers, node, lockstep)

    def checked(self, node, lockstep=False):
        """Return True if ``node`` watches this topic for a second writer in the given mode."""
        return _has(self.checked_by, node, lockstep)


# Shorthands for the type strings.
_JOINT_STATE = 'sensor_msgs/msg/JointState'
_IFACE = 'clutch_actuator_interfaces/msg/'

#: The graph's topics. The order of the recorded ones is the recorder's default
#: ``topics`` order (config/clutch_actuator.yaml).
TABLE = (
    Topic('joint_states', 'joint_states', _JOINT_STATE, 'CONTROL',
          writers=('plant_sim', 'can_bridge'),
          readers=('controller', 'supervisor', 'scenario_driver', 'identification_driver'),
          checked_by=('plant_sim', 'can_bridge', 'controller', 'supervisor'),
          recorded='MONITOR',
          description='joint `motor`: encoder position [rad], differenced velocity [rad/s], '
                      'effort k_t·i [N·m]; one sample per 1 ms'),
    Topic('drivetrain_state', 'drivetrain_state', _JOINT_STATE, 'CONTROL',
          writers=('plant_sim', 'can_bridge'),
          readers=('supervisor', 'scenario_driver'),
          recorded='MONITOR',
          description='joints `input_shaft`, `output_shaft`, `inertia_disk`: speeds '
                      '[rad/s], efforts from the torque sensors [N·m] (0 for the disk), '
                      'positions NaN (not measured); '
                      "then `engine` where the ECU's torque is known (`plant_sim`, not "
                      'over CAN): input-shaft speed [rad/s], engine torque [N·m]; one '
                      'sample per 1 ms, the stamp of joint_states'),
    Topic('actuator_state', 'actuator_state', _IFACE + 'ActuatorState', 'CONTROL',
          writers=('plant_sim',), readers=(),
          recorded='MONITOR',
          description='ground truth of the simulated plant (current [A], plate angle [rad], '
                      'stroke [m], normal force [N], torques [N·m], slip power [W], clutch '
                      'temperature [°C], friction coefficient, kiss-point shift [m], ...); '
                      'built only while something subscribes'),
    Topic('motor_voltage', 'motor_voltage', 'std_msgs/msg/Float64', 'CONTROL',
          writers=('controller', 'identification_driver'),
          readers=('plant_sim (real time)', 'can_bridge (real time)'),
          # plant_sim also in lockstep, where it reads controller_state: a second
          # controller is refused in both modes.
          checked_by=('plant_sim', 'can_bridge (real time)', 'controller'),
          recorded='MONITOR',
          description='armature voltage command [V], within ±12 V; one per update (in '
                      'lockstep only while something subscribes)'),
    Topic('position_target', 'position_target', _IFACE + 'PositionTarget', 'CONTROL',
          writers=('supervisor', 'scenario_driver'),
          readers=('controller',),
          checked_by=('controller', 'supervisor'),
          recorded='MONITOR',
          description='motor trajectory sample: position [rad], velocity [rad/s], '
                      'acceleration [rad/s²], `motor_off`; one per TCU cycle (10 ms), '
                      'stamped a cycle ahead'),
    Topic('controller_state', 'controller_state', _IFACE + 'ControllerState', 'CONTROL',
          writers=('controller', 'identification_driver'),
          readers=('plant_sim (lockstep)', 'can_bridge (lockstep)', 'scenario_driver'),
          checked_by=('plant_sim (lockstep)', 'can_bridge (lockstep)'),
          recorded='MONITOR',
          description='one control update: reference, position, error [rad], sliding '
                      'surface [rad/s], voltage [V], saturated, period [s], stamped with '
                      "the sample it answers; the plant's answer in lockstep, in real time "
                      'only while something subscribes'),
    Topic('engagement_command', 'engagement_command', _IFACE + 'EngagementCommand', 'COMMAND',
          writers=('engage', 'scenario_driver'),
          readers=('supervisor',),
          recorded='RECORD_COMMAND',
          description='DISENGAGE, LAUNCH, HOLD, RESET, PREFILL or FORGET; target torque '
                      '[N·m] and engage time [s] (<= 0: the configured defaults); acts at '
                      'its stamp'),
    Topic('engagement_status', 'engagement_status', _IFACE + 'EngagementStatus', 'STATUS',
          writers=('supervisor',),
          readers=('engage', 'scenario_driver'),
          checked_by=('supervisor',),
          recorded='RECORD_LATCHED',
          description='supervisor state and its name, slip speed [rad/s], clutch torque '
                      'estimate [N·m], target and error [rad], kiss point [rad], fault '
                      'code, detail, command count; clutch torque target [N·m], learnt kiss '
                      'point [rad], μ and engagements, engagement mode; on change and at '
                      '`status_rate` [Hz]'),
    Topic('safe_state', 'safe_state', _IFACE + 'SafeState', 'SAFE_STATE',
          writers=('plant_sim', 'can_bridge', 'controller', 'supervisor'),
          readers=('supervisor',),
          created_by='GuardedNode',
          description='a node entered its safe state: its full name, the reason, the count '
                      'of entries; the supervisor latches FAULT EXTERNAL'),
    Topic('diagnostics', '/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray', 'DIAGNOSTICS',
          writers=('every graph node',), readers=(),
          recorded='RECORD_RELIABLE', created_by='DiagnosticsPublisher',
          description='one DiagnosticStatus per node: rates, overruns, staleness, faults, '
                      'callback exceptions; 1 Hz on the steady clock'),
    Topic('parameter_events', '/parameter_events', 'rcl_interfaces/msg/ParameterEvent',
          'PARAMETER_EVENTS',
          writers=('every node',), readers=(),
          recorded='RECORD_RELIABLE', created_by='rclpy',
          description='parameters declared, changed and deleted (rclpy)'),
    Topic('clock', '/clock', 'rosgraph_msgs/msg/Clock', 'CLOCK',
          writers=('plant_sim (lockstep)', 'amplifier_emulator (lockstep)'), readers=(),
          recorded='MONITOR',
          description='simulated time [s], one sample per step, while something subscribes '
                      '(nodes with `use_sim_time`, the recorder)'),
    Topic('rosout', '/rosout', 'rcl_interfaces/msg/Log', 'ROSOUT',
          writers=('every node',), readers=(), created_by='rcl',
          description="the nodes' log messages (rcl)"),
    Topic('transition_event', '~/transition_event', 'lifecycle_msgs/msg/TransitionEvent',
          'LIFECYCLE',
          writers=('plant_sim', 'can_bridge'), readers=(), created_by='rclpy.lifecycle',
          description="lifecycle transitions of the actuator node (`ros2 lifecycle`'s "
                      'events)'),
)


@dataclass(frozen=True)
class ActionEntry:
    """
    One action of the graph.

    On the wire an action is three services and two topics below its name
    (``<name>/_action/...``): the server publishes ``feedback`` and ``status``
    (TRANSIENT_LOCAL), the clients subscribe to them.

    :param key: the key, as a :class:`Topic`'s
    :param name: default name, relative (resolved in the node's namespace)
    :param actiontype: ROS type string, e.g. ``clutch_actuator_interfaces/action/Engage``
    :param servers: nodes that serve it
    :param clients: nodes that send it goals
    :param description: what a goal does, its feedback and result
    """

    key: str
    name: str
    actiontype: str
    servers: tuple
    clients: tuple
    description: str

    def action_class(self):
        """Import and return the Python action class (needs the interface package)."""
        return message_class(self.actiontype)

    def topics(self):
        """Return the action's hidden topics: ``[(suffix, type string)]``, server-published."""
        return [(f'{self.name}/_action/feedback', f'{self.actiontype}_FeedbackMessage'),
                (f'{self.name}/_action/status', 'action_msgs/msg/GoalStatusArray')]

    def services(self):
        """Return the action's hidden services: ``[(name, type string)]``."""
        return [(f'{self.name}/_action/send_goal', f'{self.actiontype}_SendGoal'),
                (f'{self.name}/_action/cancel_goal', 'action_msgs/srv/CancelGoal'),
                (f'{self.name}/_action/get_result', f'{self.actiontype}_GetResult')]

    def served_by(self, node):
        """Return True if ``node`` serves this action."""
        return _has(self.servers, node, False)

    def called_by(self, node):
        """Return True if ``node`` is a client of this action."""
        return _has(self.clients, node, False)


#: The graph's actions.
ACTIONS = (
    ActionEntry('engage', 'engage', 'clutch_actuator_interfaces/action/Engage',
                servers=('supervisor',), clients=('engage',),
                description='a LAUNCH as a goal: target torque [N·m] and engage time [s] '
                            '(<= 0: the configured defaults), through the command path of '
                            '`engagement_command`; feedback with each `engagement_status` '
                            '(state, slip speed [rad/s], torque estimate [N·m], position '
                            'error [rad]); result at ENGAGED (SUCCEEDED), a FAULT or a '
                            'replacing command (ABORTED), or the release of a cancel '
                            '(CANCELED): final state, kiss and lock-up times [s] from the '
                            "acceptance, reason; a refused goal is rejected, the status's "
                            '`detail` says why; a newer goal replaces the active one'),
)

_ACTIONS_BY_KEY = {a.key: a for a in ACTIONS}

_BY_KEY = {t.key: t for t in TABLE}
_ENDPOINT = re.compile(r'^([a-z_ ]+?)(?: \((lockstep|real time)\))?$')


def _endpoint(text):
    """Split ``'plant_sim (lockstep)'`` into its nodes and mode (None: both modes)."""
    match = _ENDPOINT.match(text)
    if match is None:
        raise ValueError(f'endpoint {text!r}: expected "node" or "node (lockstep|real time)"')
    name, mode = match.groups()
    return GROUPS.get(name, (name,)), mode


def _has(endpoints, node, lockstep):
    mode = LOCKSTEP if lockstep else REAL_TIME
    for text in endpoints:
        nodes, only = _endpoint(text)
        if node in nodes and only in (None, mode):
            return True
    return False


def _lookup(book, kind, key):
    try:
        return book[key]
    except KeyError:
        raise KeyError(f'{kind} {key!r}: not in the graph table; known: '
                       f'{", ".join(book)}') from None


def topic(key):
    """
    Return the :class:`Topic` of ``key``.

    :raises KeyError: no such topic, with the known keys
    """
    return _lookup(_BY_KEY, 'topic', key)


def action(key):
    """
    Return the :class:`ActionEntry` of ``key``.

    :raises KeyError: no such action, with the known keys
    """
    return _lookup(_ACTIONS_BY_KEY, 'action', key)


def action_endpoints(node):
    """
    Return the hidden topics a node's actions create: ``(published, subscribed)``.

    Each a list of ``(name, type string)``: a server publishes its actions'
    feedback and status, a client subscribes to them.

    :param node: node name
    """
    published, subscribed = [], []
    for a in ACTIONS:
        if a.served_by(node):
            published += a.topics()
        if a.called_by(node):
            subscribed += a.topics()
    return published, subscribed


def node_topics(node):
    """
    Return a node's default topic names, ``{key: name}``: the ``TOPICS`` of that node.

    Every topic the node's own code publishes or subscribes to, in either mode;
    topics whose writers shared code creates (``/diagnostics``, ``safe_state``, ...)
    only when the node also reads them.

    :param node: node name, e.g. ``plant_sim``
    """
    out = {}
    for t in TABLE:
        own_writer = t.created_by is None and any(
            t.written_by(node, lockstep) for lockstep in (False, True))
        if own_writer or any(t.read_by(node, lockstep) for lockstep in (False, True)):
            out[t.key] = t.name
    return out


def endpoints(node, lockstep=False):
    """
    Return what a node creates in one mode: ``(published, subscribed)``, lists of Topics.

    :param node: node name
    :param lockstep: the node's ``lockstep`` parameter
    """
    return ([t for t in TABLE if t.written_by(node, lockstep)],
            [t for t in TABLE if t.read_by(node, lockstep)])


def single_writer_topics():
    """Return the names of the topics that must have a single writer."""
    return tuple(t.name for t in TABLE if t.single_writer)


def checked_topics(node, lockstep=False):
    """
    Return the keys of the topics a node watches for a second writer in one mode.

    :param node: node name
    :param lockstep: the node's ``lockstep`` parameter
    """
    return [t.key for t in TABLE if t.checked(node, lockstep)]


def recorded_topics():
    """Return the Topics ``recorder`` records by default, in its ``topics`` order."""
    return [t for t in TABLE if t.recorded]


def bag_topics():
    """Return the recorded topics in the graph's namespace: what the analysis reads."""
    return tuple(t.name for t in recorded_topics() if not t.is_global)


def message_class(msgtype):
    """
    Import the Python class of ``pkg/msg/Name``.

    :raises ImportError: no such type installed
    """
    pkg, kind, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{pkg}.{kind}'), name)


_PROFILES = {}


def qos_profile(name):
    """
    Return the rclpy QoSProfile of a :data:`QOS` entry (one object per name).

    :param name: e.g. ``CONTROL``
    :raises KeyError: no such profile
    """
    profile = _PROFILES.get(name)
    if profile is None:
        from rclpy.duration import Duration
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
        if name not in QOS:
            raise KeyError(f'QoS profile {name!r}: not in the graph table; known: '
                           f'{", ".join(QOS)}')
        spec = QOS[name]
        extra = {'lifespan': Duration(seconds=spec.lifespan)} if spec.lifespan else {}
        profile = _PROFILES[name] = QoSProfile(
            reliability=ReliabilityPolicy[spec.reliability.upper()],
            history=HistoryPolicy.KEEP_LAST, depth=spec.depth,
            durability=DurabilityPolicy[spec.durability.upper()], **extra)
    return profile


def _node_list(endpoints):
    out = []
    for text in endpoints:
        name, mode = _ENDPOINT.match(text).groups()
        out.append(name if name in GROUPS else f'`{name}`' + (f' ({mode})' if mode else ''))
    return ', '.join(out) or '-'


def markdown():
    """Return the README's two tables: the topics, and the QoS profiles."""
    lines = ['| topic | type | QoS | writers | readers | one writer, checked by | '
             'recorded with | what it carries |',
             '|---|---|---|---|---|---|---|---|']
    for t in TABLE:
        lines.append(f'| `{t.name}` | `{t.msgtype}` | {t.qos} | {_node_list(t.writers)} | '
                     f'{_node_list(t.subscribers)} | {_node_list(t.checked_by)} | '
                     f'{t.recorded or "-"} | {t.description} |')
    lines += ['', '| QoS | reliability | durability | depth | what for |',
              '|---|---|---|---|---|']
    for name, spec in QOS.items():
        depth = str(spec.depth) + (f', lifespan {spec.lifespan:g} s' if spec.lifespan else '')
        lines.append(f'| {name} | {spec.reliability} | {spec.durability} | {depth} | '
                     f'{spec.why} |')
    return '\n'.join(lines) + '\n'


def action_markdown():
    """Return the README's table of the actions."""
    lines = ['| action | type | server | clients | what a goal does |', '|---|---|---|---|---|']
    for a in ACTIONS:
        lines.append(f'| `{a.name}` | `{a.actiontype}` | {_node_list(a.servers)} | '
                     f'{_node_list(a.clients)} | {a.description} |')
    return '\n'.join(lines) + '\n'


__all__ = ['action', 'action_endpoints', 'action_markdown', 'ActionEntry', 'ACTIONS',
           'bag_topics', 'checked_topics', 'DRIVERS', 'endpoints', 'GRAPH_NODES', 'GROUPS',
           'LOCKSTEP', 'markdown', 'message_class', 'node_topics', 'QOS', 'qos_profile',
           'QosSpec', 'REAL_TIME', 'recorded_topics', 'single_writer_topics', 'TABLE', 'Topic',
           'topic']


if __name__ == '__main__':
    print(markdown() + '\n' + action_markdown(), end='')
