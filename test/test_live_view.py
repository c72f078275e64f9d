# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
``live_view``: the graph's topics over the Foxglove WebSocket protocol, and the layouts.

* A lockstep LAUNCH in-process (graph, scenario driver, recorder and live view
  on one executor) watched by a WebSocket client (``foxglove_ws``, the
  protocol's frames by hand): every served channel is advertised with a
  ``ros2msg`` schema, subscribed, and one message of each type (JointState,
  Float64, DiagnosticArray and every custom message) decoded with
  ``mcap_ros2``'s decoder from the advertised schema alone, its fields checked
  against the same message in the recorder's bag (byte for byte).
* The Foxglove layout's paths resolve on those decoded messages; the
  PlotJuggler layout's series are among those PlotJuggler's ROS 2 parser makes
  from the recorded bag. Both name only the graph's topics and fields.
* Sampling: the 1 kHz topics are taken at ``max_rate``, the newest sample only;
  subscriptions follow the clients.
* Bad input: a port in use is one error naming the port (in-process, and as
  ``ros2 run`` with exit 2); clients sending garbage leave the node serving.
"""

import json
import math
import os
from pathlib import Path
import re
import socket
import subprocess
import threading
import time
import xml.etree.ElementTree as ET

from clutch_actuator import graph, live_layouts
from clutch_actuator.core.config import default_config_path
from clutch_actuator.nodes import live_view as live_view_module
from clutch_actuator.nodes.bringup import build_graph
from clutch_actuator.nodes.common import make_executor, spin_until_complete
from clutch_actuator.nodes.live_view import LiveViewError, LiveViewNode
from clutch_actuator.nodes.recorder import RecorderNode
from clutch_actuator.scenarios import Scenario, ScenarioDriver
from clutch_actuator_interfaces.msg import EngagementCommand, SafeState
from foxglove_ws import Closed, FoxgloveClient, OP_BINARY, OP_TEXT
from mcap.records import Schema
from mcap_ros2.decoder import DecoderFactory
import pytest
import rclpy
from rclpy.context import Context
from rclpy.parameter import Parameter
from rosbags.highlevel import AnyReader

ROOT = Path(__file__).resolve().parent.parent
NS = '/clutch'
CONFIG = ROOT / 'config'
PLOTJUGGLER_LAYOUT = ROOT / 'config' / 'plotjuggler_layout.xml'
SERVED = {f'{NS}/{t.name}' if not t.is_global else t.name: t
          for t in (graph.topic(k) for k in live_view_module.DEFAULT_TOPICS)}

pytestmark = pytest.mark.ros


class Collector(threading.Thread):
    """Read a client's frames in the background: the first messages of every subscription."""

    KEEP = 20

    def __init__(self, client):
        super().__init__(daemon=True)
        self.client = client
        self.messages = {}      # topic -> [(log time, payload)]
        self.counts = {}
        self.stop = threading.Event()
        self.error = None

    def run(self):
        self.client.sock.settimeout(0.5)
        while not self.stop.is_set():
            try:
                kind, value = self.client.next_event()
            except socket.timeout:
                continue
            except (Closed, OSError) as err:
                self.error = err
                return
            if kind != 'message':
                continue
            sub_id, log_time, payload = value
            topic = self.client.channels[self.client.subscriptions[sub_id]]['topic']
            self.counts[topic] = self.counts.get(topic, 0) + 1
            kept = self.messages.setdefault(topic, [])
            if len(kept) < self.KEEP:
                kept.append((log_time, payload))


def decoder(channel):
    """Return a decoder for an advertised channel, built from its schema alone."""
    assert channel['encoding'] == 'cdr' and channel['schemaEncoding'] == 'ros2msg'
    schema = Schema(id=channel['id'], name=channel['schemaName'], encoding='ros2msg',
                    data=channel['schema'].encode())
    return DecoderFactory().decoder_for('cdr', schema)


def read_bag(bag):
    """Return {topic: [(raw, message)]} through rosbags' AnyReader."""
    out = {}
    with AnyReader([Path(bag)]) as reader:
        for conn, _, raw in reader.messages():
            out.setdefault(conn.topic, []).append(
                (bytes(raw), reader.deserialize(raw, conn.msgtype)))
    return out


@pytest.fixture(scope='module')
def live_run(tmp_path_factory):
    """
    Run a lockstep LAUNCH with the live view and a subscribed client; a SafeState at the end.

    Return (client, collected messages, bag folder, live view counts).
    """
    bag = tmp_path_factory.mktemp('live') / 'bag'
    params = str(default_config_path())
    context = Context()
    rclpy.init(args=['--ros-args', '--params-file', params], context=context)
    overrides = {n: [Parameter('lockstep', value=True)]
                 for n in ('plant_sim', 'controller', 'supervisor')}
    nodes, executor, client, collector = [], None, None, None
    try:
        recorder = RecorderNode(bag, namespace=NS, params_file=params, context=context,
                                parameter_overrides=[Parameter('use_sim_time', value=True)])
        view = LiveViewNode(namespace=NS, context=context, parameter_overrides=[
            Parameter('port', value=0), Parameter('use_sim_time', value=True)])
        nodes = [recorder, view]
        nodes += build_graph(context, namespace=NS, parameter_overrides=overrides)
        driver = ScenarioDriver(Scenario('live_view_launch', 1.0,
                                         commands=((0.2, EngagementCommand.LAUNCH, 0.0, 0.0),)),
                                namespace=NS, context=context)
        nodes.append(driver)
        probe = rclpy.create_node('live_view_probe', namespace=NS, context=context)
        nodes.append(probe)
        safe = probe.create_publisher(SafeState, 'safe_state', graph.qos_profile('SAFE_STATE'))
        executor = make_executor(context)
        for node in nodes:
            executor.add_node(node)
        assert view.port > 0
        client = FoxgloveClient('127.0.0.1', view.port)
        channels = client.wait_for_channels(SERVED)
        client.subscribe([c['id'] for c in channels.values()])
        collector = Collector(client)
        collector.start()
        deadline = time.monotonic() + 20.0
        while not all(s for _, s in view.counts().values()):
            assert time.monotonic() < deadline, f'not subscribed: {view.counts()}'
            executor.spin_once(timeout_sec=0.02)
        assert spin_until_complete(executor, context, driver.matched, timeout_sec=40.0)
        driver.send_commands()
        assert spin_until_complete(executor, context, driver.finished, timeout_sec=60.0), \
            'the lockstep run did not finish'
        safe.publish(SafeState(node='/clutch/live_view_probe', reason='live view test', count=1))
        deadline = time.monotonic() + 20.0
        wanted = set(SERVED)
        while not wanted <= set(collector.messages) and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        counts = view.counts()
        recorder.close()
    finally:
        if collector is not None:
            collector.stop.set()
            collector.join(timeout=5)
        if executor is not None:
            executor.shutdown()
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=context)
    return client, collector, bag, counts


# -- the run ----------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.timeout(240)
def test_every_topic_is_advertised_with_a_ros2msg_schema_and_served(live_run):
    client, collector, _, counts = live_run
    assert client.subprotocol == 'foxglove.sdk.v1'
    assert client.server_info['name'] == f'clutch_actuator {NS}/live_view'
    by_topic = {c['topic']: c for c in client.channels.values()}
    assert set(by_topic) == set(SERVED)
    for name, entry in SERVED.items():
        assert by_topic[name]['schemaName'] == entry.msgtype
        assert by_topic[name]['encoding'] == 'cdr'
    assert collector.error is None
    missing = sorted(set(SERVED) - set(collector.messages))
    assert not missing, f'no message received on {missing}; counts {collector.counts}'
    for name, (forwarded, subscribed) in counts.items():
        assert subscribed and forwarded >= 1, name
        assert collector.counts.get(name, 0) <= forwarded, name


@pytest.mark.slow
@pytest.mark.timeout(240)
def test_one_message_of_each_type_decodes_to_what_the_graph_published(live_run):
    client, collector, bag, _ = live_run
    by_topic = {c['topic']: c for c in client.channels.values()}
    recorded = read_bag(bag)
    decoded = {}
    for name in SERVED:
        # Log times: simulated receive times (0 before the first /clock), never backwards.
        times = [t for t, _ in collector.messages[name]]
        assert times == sorted(times), name
        _, payload = collector.messages[name][-1]
        decoded[name] = decoder(by_topic[name])(payload)
        if name in recorded:
            # The live view forwards the bytes the graph published, unchanged.
            assert payload in {raw for raw, _ in recorded[name]}, name
    types = {SERVED[n].msgtype for n in SERVED}
    assert {'sensor_msgs/msg/JointState', 'std_msgs/msg/Float64',
            'diagnostic_msgs/msg/DiagnosticArray'} | {
        f'clutch_actuator_interfaces/msg/{m}' for m in (
            'ActuatorState', 'ControllerState', 'EngagementCommand', 'EngagementStatus',
            'PositionTarget', 'SafeState')} == types

    def bag_twin(name, msg):
        """Return the recorded message with the same stamp (and sequence, if it has one)."""
        stamp = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        for _, rec in recorded[name]:
            if (rec.header.stamp.sec, rec.header.stamp.nanosec) == stamp and \
                    getattr(rec, 'sequence', None) == getattr(msg, 'sequence', None):
                return rec
        raise AssertionError(f'{name}: stamp {stamp} not in the bag')

    assert max(t for t, _ in collector.messages[f'{NS}/joint_states']) > 0
    js = decoded[f'{NS}/joint_states']
    assert list(js.name) == ['motor'] and len(js.position) == 1
    twin = bag_twin(f'{NS}/joint_states', js)
    assert list(js.position) == list(twin.position) and list(js.effort) == list(twin.effort)
    dt = decoded[f'{NS}/drivetrain_state']
    assert list(dt.name) == ['input_shaft', 'output_shaft', 'inertia_disk', 'engine']
    assert list(dt.velocity) == list(bag_twin(f'{NS}/drivetrain_state', dt).velocity)
    voltage = decoded[f'{NS}/motor_voltage']
    assert -12.0 <= voltage.data <= 12.0
    assert voltage.data in [m.data for _, m in recorded[f'{NS}/motor_voltage']]
    for key, fields in (('actuator_state', ('motor_current', 'stroke', 'clutch_torque')),
                        ('controller_state', ('reference', 'position', 'voltage')),
                        ('position_target', ('position', 'velocity', 'motor_off'))):
        msg = decoded[f'{NS}/{key}']
        twin = bag_twin(f'{NS}/{key}', msg)
        assert msg.sequence == twin.sequence > 0, key
        for field in fields:
            assert getattr(msg, field) == getattr(twin, field), (key, field)
    command = decoded[f'{NS}/engagement_command']
    assert command.command == EngagementCommand.LAUNCH
    assert command.target_torque == 0.0 and command.engage_time == 0.0
    names = [decoder(by_topic[f'{NS}/engagement_status'])(p).state_name
             for _, p in collector.messages[f'{NS}/engagement_status']]
    assert names[0] == 'DISENGAGED' and 'APPROACH' in names, names
    status = decoded[f'{NS}/engagement_status']
    assert status.state_name == bag_twin(f'{NS}/engagement_status', status).state_name
    safe = decoded[f'{NS}/safe_state']
    assert (safe.node, safe.reason, safe.count) == ('/clutch/live_view_probe',
                                                    'live view test', 1)
    diagnostics = [decoder(by_topic['/diagnostics'])(p)
                   for _, p in collector.messages['/diagnostics']]
    statuses = {s.name: s for d in diagnostics for s in d.status}
    assert any(name.startswith('live_view: foxglove websocket') for name in statuses), \
        sorted(statuses)


# -- the layouts ------------------------------------------------------------------

_PATH = re.compile(r'^(/[A-Za-z0-9_/]+?)\.([A-Za-z0-9_.\[\]]+)$')
KINDS = sorted(live_layouts.LAYOUT_FILES)


def foxglove_paths(kind):
    """Return every message path of the panels of the shipped Foxglove layout ``kind``."""
    layout = json.loads((CONFIG / live_layouts.LAYOUT_FILES[kind]).read_text())
    paths = live_layouts.message_paths(layout)
    assert paths and len(layout['configById']) >= 6
    return paths


def resolve(msg, fields):
    """Follow ``a.b[0]`` through a message; return the value."""
    value = msg
    for part in fields.split('.'):
        match = re.fullmatch(r'([A-Za-z0-9_]+)(?:\[(\d+)\])?', part)
        assert match, part
        value = getattr(value, match.group(1))
        if match.group(2) is not None:
            value = value[int(match.group(2))]
    return value


@pytest.mark.parametrize('kind', KINDS)
def test_foxglove_layout_files_are_the_generated_ones(kind):
    text = (CONFIG / live_layouts.LAYOUT_FILES[kind]).read_text()
    assert text == live_layouts.layout_text(kind), \
        f'regenerate: python -m clutch_actuator.live_layouts ({kind} layout differs)'


@pytest.mark.parametrize('kind', KINDS)
def test_foxglove_layout_names_only_served_topics_and_their_fields(kind):
    for path in foxglove_paths(kind):
        match = _PATH.match(path)
        topic, fields = (match.groups() if match else (path, None))
        assert topic in SERVED, f'{path}: topic {topic} is not served'
        if fields is None:
            continue
        cls = SERVED[topic].message_class()
        for part in fields.split('.'):
            name = re.sub(r'\[\d+\]$', '', part)
            types = cls.get_fields_and_field_types()
            assert name in types, f'{path}: {cls.__name__} has no field {name}'
            kind = types[name]
            if part.endswith(']'):
                assert kind.startswith('sequence<') or kind.endswith(']'), path
                kind = re.sub(r'^sequence<(.*)>$', r'\1', kind)
            if '/' in kind:
                cls = graph.message_class(kind.replace('/', '/msg/', 1))


RIG_PATHS = ('joint_states.position[0]', 'position_target.position', 'motor_voltage.data',
             'joint_states.effort[0]', 'drivetrain_state.effort[1]',
             'engagement_status.clutch_torque_estimate', 'drivetrain_state.velocity[0]',
             'drivetrain_state.velocity[1]', 'drivetrain_state.velocity[2]',
             'engagement_status.state_name')


@pytest.mark.parametrize('kind', KINDS)
def test_foxglove_layout_shows_what_the_issue_asks_for(kind):
    # Motor position and reference, voltage and current, clutch torque, shaft
    # speeds, supervisor state: from what a rig measures in both layouts.
    text = ' '.join(foxglove_paths(kind))
    for wanted in RIG_PATHS:
        assert f'{NS}/{wanted}' in text, wanted
    truth = ('actuator_state.motor_current', 'actuator_state.clutch_torque',
             'controller_state.reference')
    assert all((f'{NS}/{t}' in text) == (kind == 'sim') for t in truth), kind


def test_the_rig_layout_reads_only_topics_the_graph_builds_without_a_subscriber():
    rig = live_layouts.layout_topics(live_layouts.layout('rig'))
    sim = live_layouts.layout_topics(live_layouts.layout('sim'))
    built_on_demand = {f'{NS}/{t}' for t in live_layouts.GROUND_TRUTH_TOPICS}
    assert not built_on_demand & set(rig)
    assert set(sim) == set(rig) | built_on_demand
    for key in live_layouts.GROUND_TRUTH_TOPICS:     # the graph table says why
        assert 'only while' in graph.topic(key).description, key


def test_layout_of_an_unknown_kind_is_refused():
    with pytest.raises(ValueError, match="layout 'car'"):
        live_layouts.layout('car')


@pytest.mark.slow
@pytest.mark.timeout(240)
def test_foxglove_layout_paths_resolve_on_live_messages(live_run):
    client, collector, _, _ = live_run
    by_topic = {c['topic']: c for c in client.channels.values()}
    for path in foxglove_paths('sim'):      # the sim layout holds every rig path
        match = _PATH.match(path)
        if match is None:
            continue
        topic, fields = match.groups()
        msg = decoder(by_topic[topic])(collector.messages[topic][-1][1])
        value = resolve(msg, fields)
        assert isinstance(value, str) or math.isfinite(value), path


def plotjuggler_series(topic, msgtype, msg, out):
    """Add the series names PlotJuggler's ROS 2 parser makes of one message to ``out``."""
    if msgtype == 'sensor_msgs/msg/JointState':
        for field in ('position', 'velocity', 'effort'):
            for name, _ in zip(msg.name, getattr(msg, field)):
                out.add(f'{topic}/{name}/{field}')
        out.update({f'{topic}/header/stamp/sec', f'{topic}/header/stamp/nanosec'})
        return

    def walk(prefix, value):
        fields = getattr(value, '__dataclass_fields__', None)
        if fields is None:
            fields = [f for f in getattr(value, '__slots__', ()) if not f.startswith('_')]
        if not fields:
            if hasattr(value, '__len__') and not isinstance(value, (str, bytes)):
                for i, item in enumerate(value):
                    walk(f'{prefix}[{i}]', item)
            else:
                out.add(prefix)
            return
        for name in fields:
            if name.isupper() or name == '__msgtype__':
                continue
            walk(f'{prefix}/{name}', getattr(value, name))
    walk(topic, msg)


def plotjuggler_curves():
    root = ET.parse(PLOTJUGGLER_LAYOUT).getroot()
    assert root.tag == 'root' and root.find('tabbed_widget').get('name') == 'Main Window'
    curves = [c.get('name') for c in root.iter('curve')]
    assert curves
    return curves


def test_plotjuggler_layout_names_only_recorded_topics():
    from clutch_actuator.nodes.recorder import DEFAULT_TOPICS
    recorded = {t if t.startswith('/') else f'{NS}/{t}' for t in DEFAULT_TOPICS}
    for curve in plotjuggler_curves():
        assert any(curve.startswith(t + '/') for t in recorded), curve


@pytest.mark.slow
@pytest.mark.timeout(240)
def test_plotjuggler_layout_series_exist_in_a_recorded_bag(live_run):
    _, _, bag, _ = live_run
    series = set()
    with AnyReader([Path(bag)]) as reader:
        seen = set()
        for conn, _, raw in reader.messages():
            if conn.topic in seen:
                continue
            seen.add(conn.topic)
            plotjuggler_series(conn.topic, conn.msgtype,
                               reader.deserialize(raw, conn.msgtype), series)
    assert f'{NS}/controller_state/reference' in series      # the walk sees the fields
    missing = [c for c in plotjuggler_curves() if c not in series]
    assert not missing, f'not in the bag: {missing}'


# -- decimation and subscriptions, on made-up time --------------------------------


@pytest.fixture
def view(ros_context):
    node = LiveViewNode(namespace=NS, context=ros_context,
                        parameter_overrides=[Parameter('port', value=0)])
    try:
        yield node
    finally:
        node.destroy_node()


def test_only_the_1khz_topics_are_sampled(view):
    assert view.max_rate == live_view_module.DEFAULT_MAX_RATE == 100.0
    sampled = {key for key, s in view.served.items() if s.sampled}
    assert sampled == {t.key for t in graph.TABLE if t.qos == 'CONTROL'} == {
        'joint_states', 'drivetrain_state', 'actuator_state', 'motor_voltage',
        'position_target', 'controller_state'}


def test_a_sample_forwards_the_newest_message_only(view, ros_context):
    """Five values published between two samples: a client gets one message, the fifth."""
    from std_msgs.msg import Float64
    client = FoxgloveClient('127.0.0.1', view.port)
    pub_node = rclpy.create_node('publisher', namespace=NS, context=ros_context)
    try:
        channel = client.wait_for_channels([f'{NS}/motor_voltage'])[f'{NS}/motor_voltage']
        client.subscribe([channel['id']])
        served = view.served['motor_voltage']
        _wait(lambda: served.channel.has_sinks())
        view._check_subscriptions()             # the sampler subscribes
        assert served.subscription is not None
        pub = pub_node.create_publisher(Float64, 'motor_voltage', graph.qos_profile('CONTROL'))
        _wait(lambda: pub.get_subscription_count() == 1)
        for value in (1.0, 2.0, 3.0, 4.0, 5.0):
            pub.publish(Float64(data=value))
        values = []
        deadline = time.monotonic() + 10.0
        while 5.0 not in values:                # the fifth is delivered: it is the newest
            assert time.monotonic() < deadline, values
            before = served.forwarded
            view._sample()
            if served.forwarded > before:
                kind, value = client.next_event()
                while kind != 'message':
                    kind, value = client.next_event()
                values.append(decoder(channel)(value[2]).data)
            time.sleep(0.01)
        view._sample()                          # nothing new: nothing forwarded
        assert served.forwarded == len(values)
        # Never an older value after a newer one; in practice fewer than five arrive.
        assert values == sorted(values) and values[-1] == 5.0, values
    finally:
        client.close()
        pub_node.destroy_node()


def test_max_rate_zero_takes_every_message_with_callbacks(ros_context):
    node = LiveViewNode(namespace=NS, context=ros_context, parameter_overrides=[
        Parameter('port', value=0), Parameter('max_rate', value=0.0)])
    try:
        assert not any(s.sampled for s in node.served.values())
        assert node._sampler is None
        served = node.served['motor_voltage']
        for _ in range(50):
            node._on_message(served, b'\x00\x01\x00\x00' + bytes(8))
        assert served.forwarded == 50
    finally:
        node.destroy_node()


def test_subscriptions_follow_the_clients(view):
    assert not any(s for _, s in view.counts().values())     # no client: nothing subscribed
    client = FoxgloveClient('127.0.0.1', view.port)
    try:
        channels = client.wait_for_channels([f'{NS}/joint_states', f'{NS}/motor_voltage'])
        subs = client.subscribe([channels[f'{NS}/joint_states']['id']])
        _wait(lambda: view.served['joint_states'].channel.has_sinks())
        view._check_subscriptions()
        assert view.served['joint_states'].subscription is not None
        assert view.served['motor_voltage'].subscription is None
        client.unsubscribe(list(subs))
        _wait(lambda: not view.served['joint_states'].channel.has_sinks())
        view._check_subscriptions()
        assert view.served['joint_states'].subscription is None
    finally:
        client.close()


def _wait(condition, timeout=10.0):
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, 'condition not met in time'
        time.sleep(0.01)


def test_an_unknown_topic_key_is_refused_with_the_known_ones(ros_context):
    with pytest.raises(Exception, match=r'unknown: no_such_topic'):
        LiveViewNode(namespace=NS, context=ros_context, parameter_overrides=[
            Parameter('port', value=0), Parameter('topics', value=['joint_states',
                                                                   'no_such_topic'])])


# -- bad input --------------------------------------------------------------------


def _busy_port():
    sock = socket.socket()
    sock.bind(('127.0.0.1', 0))
    sock.listen(1)
    return sock, sock.getsockname()[1]


def test_a_port_in_use_is_one_error_naming_the_port(ros_context):
    sock, port = _busy_port()
    try:
        with pytest.raises(LiveViewError) as err:
            LiveViewNode(namespace=NS, context=ros_context,
                         parameter_overrides=[Parameter('port', value=port)])
        assert f'port {port} on 127.0.0.1 is in use' in str(err.value)
    finally:
        sock.close()


def test_ros2_run_live_view_on_a_port_in_use_exits_2_with_one_line():
    sock, port = _busy_port()
    try:
        env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
        result = subprocess.run([str(ROOT / 'scripts' / 'ros2'), 'run', 'clutch_actuator',
                                 'live_view', '--ros-args', '-p', f'port:={port}'],
                                capture_output=True, text=True, timeout=60, env=env)
    finally:
        sock.close()
    assert result.returncode == 2, result.stderr
    errors = [line for line in result.stderr.splitlines() if 'error' in line.lower()]
    assert errors == [f'live_view: error: port {port} on 127.0.0.1 is in use (another live '
                      'view, foxglove_bridge?): choose another with -p port:=N, or port 0 '
                      'for any free port'], result.stderr


def test_clients_sending_garbage_do_not_stop_the_node(view):
    # Bytes that are no WebSocket frame at all: the server drops that client.
    rude = FoxgloveClient('127.0.0.1', view.port)
    rude.send_raw(b'\xff\x00garbage\x00' * 10)
    # Well-framed nonsense: bad JSON, wrong fields, an unknown channel, unknown binary ops.
    odd = FoxgloveClient('127.0.0.1', view.port)
    odd.wait_for_channels([f'{NS}/joint_states'])
    odd.send_frame(OP_TEXT, b'{not json')
    odd.send_json({'op': 'subscribe', 'subscriptions': 'nonsense'})
    odd.send_json({'op': 'subscribe', 'subscriptions': [{'id': 1, 'channelId': 99999}]})
    odd.send_json({'op': 'no_such_op'})
    odd.send_frame(OP_BINARY, b'\x05\x00\x01')
    odd.send_frame(OP_BINARY, b'')
    statuses = []
    deadline = time.monotonic() + 10.0
    while len(statuses) < 3 and time.monotonic() < deadline:
        kind, message = odd.next_event()
        if kind == 'text' and message.get('op') == 'status':
            statuses.append(message['message'])
    assert len(statuses) >= 3, statuses      # each refusal answered with a status
    rude.close()
    odd.close()
    # The node still serves: a new client is advertised every channel and gets data.
    good = FoxgloveClient('127.0.0.1', view.port)
    try:
        channel = good.wait_for_channels([f'{NS}/motor_voltage'])[f'{NS}/motor_voltage']
        good.subscribe([channel['id']])
        served = view.served['motor_voltage']
        _wait(lambda: served.channel.has_sinks())
        view._on_message(served, b'\x00\x01\x00\x00' + bytes.fromhex('000000000000f83f'))
        while True:
            kind, value = good.next_event()
            if kind == 'message':
                break
        assert decoder(channel)(value[2]).data == 1.5
    finally:
        good.close()
    assert view.guard_values()[1] == []      # no callback of the node raised


# -- bringup --live-view ------------------------------------------------------------


def test_bringup_live_view_node_takes_the_port_or_the_parameter(ros_context, monkeypatch):
    from clutch_actuator.nodes.bringup import LIVE_VIEW_PARAM, live_view_node
    node = live_view_node(ros_context, NS, 0)
    try:
        assert node.get_fully_qualified_name() == f'{NS}/live_view'
        assert node.port > 0 and node.get_parameter('port').value == 0
    finally:
        node.destroy_node()
    created = []
    monkeypatch.setattr(live_view_module, 'LiveViewNode', lambda **kw: created.append(kw))
    live_view_node(ros_context, NS, LIVE_VIEW_PARAM)     # --live-view without PORT
    live_view_node(ros_context, NS, 9000)
    assert [kw['parameter_overrides'] for kw in created][0] == []
    assert [(p.name, p.value) for p in created[1]['parameter_overrides']] == [('port', 9000)]


@pytest.mark.parametrize('value', ['abc', '-1', '65536'])
def test_bringup_refuses_a_port_that_is_no_port(capsys, value):
    from clutch_actuator.nodes.bringup import main
    with pytest.raises(SystemExit) as exit_:
        main(['bringup', '--live-view', value])
    assert exit_.value.code == 2
    assert f'argument --live-view: {value!r}: expected a TCP port, 0 to 65535' in \
        capsys.readouterr().err


def test_bringup_on_a_live_view_port_in_use_stops_before_the_graph_starts(monkeypatch, capsys):
    """The port is checked first: the graph's nodes are never built (exit 2, one line)."""
    from clutch_actuator.nodes import bringup
    built = []
    monkeypatch.setattr(bringup, 'build_graph', lambda *a, **k: built.append(a) or [])
    sock, port = _busy_port()
    try:
        code = bringup.main(['bringup', '--live-view', str(port)])
    finally:
        sock.close()
    assert code == 2
    assert built == []
    assert f'bringup: error: port {port} on 127.0.0.1 is in use' in capsys.readouterr().err
