# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The graph's interface table (clutch_actuator.graph) against what the code does.

* The table is consistent (profiles, endpoints, single-writer checks, message types).
* Every node, created in a Context of its own, publishes and subscribes to exactly
  the table's topics, with the table's types and QoS (on the wire and as created),
  and watches the table's single-writer topics.
* The names derived from it (nodes' TOPICS, recorder, analysis) are the ones the
  graph used before the table existed.
* graph.py and the analysis import without rclpy or any message package.
* The README's table is the one the module prints.
"""

import os
from pathlib import Path
import subprocess
import sys
import uuid

from clutch_actuator import graph
import pytest

ROOT = Path(__file__).resolve().parent.parent

# The names and QoS the graph used before graph.py; they are what is on the wire.
FORMER_TOPICS = {
    'plant_sim': {'motor_voltage': 'motor_voltage', 'joint_states': 'joint_states',
                  'drivetrain_state': 'drivetrain_state', 'actuator_state': 'actuator_state',
                  'controller_state': 'controller_state', 'clock': '/clock'},
    'controller': {'joint_states': 'joint_states', 'position_target': 'position_target',
                   'motor_voltage': 'motor_voltage', 'controller_state': 'controller_state'},
    'supervisor': {'engagement_command': 'engagement_command', 'joint_states': 'joint_states',
                   'drivetrain_state': 'drivetrain_state', 'position_target': 'position_target',
                   'engagement_status': 'engagement_status', 'safe_state': 'safe_state'},
    'can_bridge': {'motor_voltage': 'motor_voltage', 'joint_states': 'joint_states',
                   'drivetrain_state': 'drivetrain_state', 'controller_state': 'controller_state'},
}
FORMER_RECORDED = ['joint_states', 'drivetrain_state', 'actuator_state', 'motor_voltage',
                   'position_target', 'controller_state', 'engagement_command',
                   'engagement_status', '/diagnostics', '/parameter_events', '/clock']
FORMER_WATCHED = {   # (node, lockstep) -> topics checked for a second writer
    ('plant_sim', False): {'joint_states', 'motor_voltage'},
    ('plant_sim', True): {'joint_states', 'motor_voltage', 'controller_state'},
    ('controller', False): {'motor_voltage', 'position_target', 'joint_states'},
    ('controller', True): {'motor_voltage', 'position_target', 'joint_states'},
    ('supervisor', False): {'engagement_status', 'position_target', 'joint_states'},
    ('supervisor', True): {'engagement_status', 'position_target', 'joint_states'},
    ('can_bridge', False): {'joint_states', 'motor_voltage'},
    ('can_bridge', True): {'joint_states', 'controller_state'},
}

BLOCKED = ('rclpy', 'rosidl_runtime_py', 'rosidl_parser', 'builtin_interfaces',
           'clutch_actuator_interfaces', 'diagnostic_msgs', 'lifecycle_msgs',
           'rcl_interfaces', 'rosgraph_msgs', 'sensor_msgs', 'std_msgs')


# -- the table on its own -------------------------------------------------------------


def test_keys_and_names_are_unique_and_profiles_exist():
    keys = [t.key for t in graph.TABLE]
    names = [t.name for t in graph.TABLE]
    assert len(set(keys)) == len(keys)
    assert len(set(names)) == len(names)
    for t in graph.TABLE:
        assert t.qos in graph.QOS, t.key
        assert t.recorded is None or t.recorded in graph.QOS, t.key
        assert t.description and '|' not in t.description, t.key
        assert t.msgtype.count('/msg/') == 1, t.key


def test_every_endpoint_names_a_known_node_and_mode():
    known = set(graph.GRAPH_NODES + graph.DRIVERS)
    for t in graph.TABLE:
        for text in t.writers + t.readers + t.checked_by:
            nodes, mode = graph._endpoint(text)
            assert set(nodes) <= known, (t.key, text)
            assert mode in (None, graph.LOCKSTEP, graph.REAL_TIME), (t.key, text)
    with pytest.raises(ValueError, match='plant_sim.*expected'):
        graph._endpoint('plant_sim (sometimes)')


def test_a_node_checks_only_topics_it_writes_or_reads_in_that_mode():
    # plant_sim watches motor_voltage in lockstep too, where it reads controller_state:
    # a second controller there is refused as in real time.
    allowed = {('plant_sim', 'motor_voltage', True)}
    for t in graph.TABLE:
        for node in graph.GRAPH_NODES:
            for lockstep in (False, True):
                if t.checked(node, lockstep) and (node, t.key, lockstep) not in allowed:
                    assert t.written_by(node, lockstep) or t.read_by(node, lockstep), \
                        (t.key, node, lockstep)


def test_single_writer_topics_are_the_checked_ones():
    from clutch_actuator.nodes.guard import SINGLE_WRITER_TOPICS
    assert SINGLE_WRITER_TOPICS == graph.single_writer_topics()
    assert set(SINGLE_WRITER_TOPICS) == {'motor_voltage', 'joint_states', 'engagement_status',
                                         'position_target', 'controller_state'}
    assert not graph.topic('engagement_command').single_writer   # engage and a driver


def test_unknown_keys_and_profiles_are_named():
    with pytest.raises(KeyError, match="'joint_state'.*joint_states"):
        graph.topic('joint_state')
    with pytest.raises(KeyError, match="'CONTROLS'.*CONTROL"):
        graph.qos_profile('CONTROLS')


def test_message_classes_are_the_type_strings():
    for t in graph.TABLE:
        cls = t.message_class()
        pkg, _, name = t.msgtype.split('/')
        assert cls.__name__ == name and cls.__module__.split('.')[0] == pkg, t.key


def test_qos_profiles_are_the_specs_and_shared():
    from clutch_actuator.nodes import common, guard
    from rclpy.duration import Duration
    from rclpy.qos import (DurabilityPolicy, HistoryPolicy, qos_profile_parameter_events,
                           QoSProfile, ReliabilityPolicy)
    for name, spec in graph.QOS.items():
        p = graph.qos_profile(name)
        assert p is graph.qos_profile(name)
        assert p.history == HistoryPolicy.KEEP_LAST and p.depth == spec.depth
        assert p.reliability == ReliabilityPolicy[spec.reliability.upper()]
        assert p.durability == DurabilityPolicy[spec.durability.upper()]
        assert p.lifespan == Duration(seconds=spec.lifespan)
    assert common.CONTROL_QOS is graph.qos_profile('CONTROL')
    assert common.MONITOR_QOS is graph.qos_profile('MONITOR')
    assert common.STATUS_QOS is graph.qos_profile('STATUS')
    assert common.COMMAND_QOS is graph.qos_profile('COMMAND')
    assert common.DIAGNOSTICS_QOS is graph.qos_profile('DIAGNOSTICS')
    assert guard.SAFE_STATE_QOS is graph.qos_profile('SAFE_STATE')
    # What the nodes created before: /clock with a depth of 10, rclpy's parameter events.
    assert graph.qos_profile('CLOCK') == QoSProfile(depth=10)
    assert graph.qos_profile('PARAMETER_EVENTS') == qos_profile_parameter_events


# -- what the code derives from it ------------------------------------------------------


def test_nodes_topics_are_the_table_and_the_former_names():
    from clutch_actuator.nodes import can_bridge, controller, plant_sim, supervisor
    modules = {'plant_sim': plant_sim, 'controller': controller, 'supervisor': supervisor,
               'can_bridge': can_bridge}
    for node, module in modules.items():
        assert module.TOPICS == graph.node_topics(node), node
        assert module.TOPICS == FORMER_TOPICS[node], node


def test_checked_topics_are_the_former_watch_lists():
    for (node, lockstep), keys in FORMER_WATCHED.items():
        assert set(graph.checked_topics(node, lockstep)) == keys, (node, lockstep)


def test_recorder_records_the_table_with_the_former_qos():
    from clutch_actuator.nodes import recorder
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
    assert recorder.DEFAULT_TOPICS == FORMER_RECORDED
    assert recorder.DEFAULT_TOPICS == [t.name for t in graph.recorded_topics()]
    qos = recorder.QOS_BY_TOPIC
    assert set(qos) == set(FORMER_RECORDED)
    for name in ('joint_states', 'drivetrain_state', 'actuator_state', 'motor_voltage',
                 'position_target', 'controller_state', '/clock'):
        assert qos[name].reliability == ReliabilityPolicy.BEST_EFFORT and qos[name].depth == 1000
    for name, depth, durability in (('engagement_status', 100, 'TRANSIENT_LOCAL'),
                                    ('engagement_command', 100, 'VOLATILE'),
                                    ('/diagnostics', 1000, 'VOLATILE'),
                                    ('/parameter_events', 1000, 'VOLATILE')):
        assert qos[name].reliability == ReliabilityPolicy.RELIABLE, name
        assert qos[name].depth == depth and qos[name].durability == DurabilityPolicy[durability]
    assert recorder.DEPTH == 1000


def test_analysis_reads_the_recorded_topics_of_the_namespace():
    from clutch_actuator.analysis import bagdata
    assert bagdata.GRAPH_TOPICS == graph.bag_topics()
    assert set(bagdata.GRAPH_TOPICS) == set(FORMER_RECORDED) - {
        '/diagnostics', '/parameter_events', '/clock'}
    assert set(bagdata.SAMPLE_TOPICS) <= set(bagdata.GRAPH_TOPICS)
    assert set(bagdata.BASE_TOPICS) <= set(bagdata.GRAPH_TOPICS)


def test_graph_and_analysis_import_without_rclpy_or_messages():
    code = (
        'import importlib.abc, sys\n'
        f'BLOCKED = {BLOCKED!r}\n'
        'class Block(importlib.abc.MetaPathFinder):\n'
        '    def find_spec(self, name, path, target=None):\n'
        '        if name.split(".")[0] in BLOCKED:\n'
        '            raise ImportError("blocked: " + name)\n'
        'sys.meta_path.insert(0, Block())\n'
        'from clutch_actuator import graph\n'
        'import clutch_actuator.analysis.bagdata, clutch_actuator.analysis.report\n'
        'import clutch_actuator.tools.analyze\n'
        'assert graph.bag_topics() and graph.markdown()\n'
        'try:\n'
        '    graph.topic("joint_states").message_class()\n'
        'except ImportError as err:\n'
        '    assert "blocked" in str(err)\n'
        'else:\n'
        '    raise SystemExit("the message class imported although blocked")\n'
        'print(sorted(m for m in sys.modules if m.split(".")[0] in BLOCKED))\n')
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(ROOT)] + [p for p in os.environ.get('PYTHONPATH', '').split(os.pathsep) if p]))
    done = subprocess.run([sys.executable, '-c', code], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == '[]'


def test_actions_are_known_and_their_types_import():
    known = set(graph.GRAPH_NODES + graph.DRIVERS)
    assert len({a.key for a in graph.ACTIONS}) == len(graph.ACTIONS)
    for a in graph.ACTIONS:
        assert a.servers and a.clients, a.key
        for text in a.servers + a.clients:
            assert set(graph._endpoint(text)[0]) <= known, (a.key, text)
        cls = a.action_class()
        assert {'Goal', 'Result', 'Feedback'} <= set(dir(cls)), a.key
    assert graph.action('engage').name == 'engage'
    from clutch_actuator.nodes import supervisor
    assert supervisor.ENGAGE_ACTION == graph.action('engage').name
    with pytest.raises(KeyError, match='known: engage'):
        graph.action('engaged')


def test_readme_action_table_is_the_one_graph_prints():
    readme = (ROOT / 'README.md').read_text(encoding='utf-8')
    header = graph.action_markdown().splitlines()[0]
    if header not in readme:
        pytest.skip('README.md has no action table yet; '
                    'python -m clutch_actuator.graph prints the one to add')
    assert graph.action_markdown() in readme, \
        "README's action table differs from graph.py: paste 'python -m clutch_actuator.graph'"


def test_readme_table_is_the_one_graph_prints():
    readme = (ROOT / 'README.md').read_text(encoding='utf-8')
    header = graph.markdown().splitlines()[0]
    if header not in readme:
        pytest.skip('README.md has no topic table yet; '
                    'python -m clutch_actuator.graph prints the one to add')
    assert graph.markdown() in readme, \
        "README's topic table differs from graph.py: paste 'python -m clutch_actuator.graph'"


# -- the nodes, created, against the table -----------------------------------------------


def _params(lockstep, **values):
    from rclpy.parameter import Parameter
    values['lockstep'] = lockstep
    return [Parameter(name, value=value) for name, value in values.items()]


def _make(node, lockstep, context, ns, tmp_path):
    """Create ``node`` in ``context``; return (rclpy node, object to destroy it with)."""
    if node == 'plant_sim':
        from clutch_actuator.nodes.plant_sim import PlantSimNode
        n = PlantSimNode(context=context, namespace=ns, parameter_overrides=_params(lockstep))
    elif node == 'controller':
        from clutch_actuator.nodes.controller import ControllerNode
        n = ControllerNode(context=context, namespace=ns, parameter_overrides=_params(lockstep))
    elif node == 'supervisor':
        from clutch_actuator.nodes.supervisor import SupervisorNode
        n = SupervisorNode(context=context, namespace=ns, parameter_overrides=_params(lockstep))
    elif node == 'can_bridge':
        from clutch_actuator.nodes.can_bridge import CanBridgeNode
        n = CanBridgeNode(context=context, namespace=ns, parameter_overrides=_params(
            lockstep, autostart=False, **{'can.interface': 'virtual',
                                          'can.channel': uuid.uuid4().hex}))
    elif node == 'amplifier_emulator':
        from clutch_actuator.nodes.amplifier_emulator import AmplifierEmulatorNode
        n = AmplifierEmulatorNode(context=context, namespace=ns, parameter_overrides=_params(
            lockstep, **{'can.interface': 'virtual', 'can.channel': uuid.uuid4().hex}))
    elif node == 'recorder':
        from clutch_actuator.nodes.recorder import RecorderNode
        n = RecorderNode(tmp_path / 'bag', namespace=ns, context=context)
    elif node == 'scenario_driver':
        from clutch_actuator.scenarios import ScenarioDriver, SCENARIOS
        n = ScenarioDriver(SCENARIOS['free_motion'], namespace=ns, context=context)
    elif node == 'identification_driver':
        from clutch_actuator.identification.excitation import identification_sequence
        from clutch_actuator.identification.scenario import ExcitationDriver
        n = ExcitationDriver(identification_sequence(), 1.0, 1e-3, namespace=ns, context=context)
    else:
        from clutch_actuator.tools.engage import EngageClient
        client = EngageClient(context, ns)
        return client.node, client.destroy
    return n, n.destroy_node


def _resolve(n, name, ns):
    """Resolve a table name as the graph in namespace ``ns`` does (engage lives in /)."""
    if name.startswith('/'):
        return name
    if name.startswith('~/'):
        return n.get_fully_qualified_name() + name[1:]
    return f'{ns}/{name}'


def _differ(t, entity, profile):
    return f'{t.key}: created with {entity.qos_profile}, the table says {profile}'


def _compatible(sub, pub):
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
    return not ((sub.reliability == ReliabilityPolicy.RELIABLE and
                 pub.reliability != ReliabilityPolicy.RELIABLE) or
                (sub.durability == DurabilityPolicy.TRANSIENT_LOCAL and
                 pub.durability != DurabilityPolicy.TRANSIENT_LOCAL))


CASES = [(n, ls) for n in ('plant_sim', 'controller', 'supervisor', 'can_bridge',
                           'amplifier_emulator') for ls in (False, True)] + \
    [('recorder', False), ('scenario_driver', False), ('identification_driver', False),
     ('engage', False)]


@pytest.mark.ros
@pytest.mark.parametrize('node, lockstep', CASES,
                         ids=[n if n in ('recorder',) + graph.DRIVERS else
                              f'{n}-{"lockstep" if ls else "real_time"}' for n, ls in CASES])
def test_node_creates_exactly_the_tables_topics_types_and_qos(node, lockstep, tmp_path):
    import rclpy
    from rclpy.context import Context
    context = Context()
    rclpy.init(context=context)
    ns = f'/graph_{uuid.uuid4().hex[:8]}'
    try:
        n, destroy = _make(node, lockstep, context, ns, tmp_path)
        try:
            _check_node(n, node, lockstep, ns)
        finally:
            destroy()
    finally:
        rclpy.try_shutdown(context=context)


def _check_node(n, node, lockstep, ns):
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
    pubs, subs = graph.endpoints(node, lockstep)
    full = {t.key: _resolve(n, t.name, ns) for t in pubs + subs}
    name, node_ns = n.get_name(), n.get_namespace()   # engage: its own name, in /

    # Names and types on the ROS graph: exactly the table's, with the hidden topics of
    # the node's actions (a server publishes them, a client subscribes).
    action_pubs, action_subs = graph.action_endpoints(node)
    assert dict(n.get_publisher_names_and_types_by_node(name, node_ns)) == {
        **{full[t.key]: [t.msgtype] for t in pubs},
        **{_resolve(n, topic, ns): [msgtype] for topic, msgtype in action_pubs}}
    assert dict(n.get_subscriber_names_and_types_by_node(name, node_ns)) == {
        **{full[t.key]: [t.msgtype] for t in subs},
        **{_resolve(n, topic, ns): [msgtype] for topic, msgtype in action_subs}}
    # The actions' services: a server's are on the graph under their hidden names.
    services = dict(n.get_service_names_and_types_by_node(name, node_ns))
    for a in graph.ACTIONS:
        for service, srvtype in a.services():
            assert (services.get(_resolve(n, service, ns)) == [srvtype]) == a.served_by(node), \
                (node, service)

    # QoS on the wire (reliability and durability: DDS does not carry the depth).
    for topics, infos_of in ((pubs, n.get_publishers_info_by_topic),
                             (subs, n.get_subscriptions_info_by_topic)):
        for t in topics:
            infos = [i for i in infos_of(full[t.key])
                     if i.node_name == name and i.node_namespace == node_ns]
            assert len(infos) == 1, t.key
            spec = graph.QOS[t.recorded if (node == 'recorder' and topics is subs) else t.qos]
            offered = infos[0].qos_profile
            if node in graph.DRIVERS and topics is subs:
                assert _compatible(offered, graph.qos_profile(t.qos)), t.key
                continue
            assert offered.reliability == ReliabilityPolicy[spec.reliability.upper()], t.key
            assert offered.durability == DurabilityPolicy[spec.durability.upper()], t.key

    # The whole profile as created (rcl's /rosout and transition_event are not rclpy's).
    by_name = {full[t.key]: t for t in pubs + subs}
    for pub in n.publishers:
        t = by_name[pub.topic_name]
        assert pub.msg_type is t.message_class(), t.key
        assert pub.qos_profile == graph.qos_profile(t.qos), _differ(t, pub, t.qos)
    for sub in n.subscriptions:
        t = by_name[sub.topic_name]
        assert sub.msg_type is t.message_class(), t.key
        if node == 'recorder':
            assert sub.qos_profile == graph.qos_profile(t.recorded), _differ(t, sub, t.recorded)
        elif node not in graph.DRIVERS:
            assert sub.qos_profile == graph.qos_profile(t.qos), _differ(t, sub, t.qos)

    # The single-writer checks of the table.
    if node not in graph.DRIVERS:
        topics = graph.node_topics(node)
        assert set(n._writer_topics) == {_resolve(n, topics[k], ns)
                                         for k in graph.checked_topics(node, lockstep)}
