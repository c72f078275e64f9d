# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The ``lifecycle`` tool against the CAN bridge, in-process and as ``ros2 run`` runs it.

In-process, the tool's client node and a ``CanBridgeNode`` on python-can's
virtual bus share one executor, so the bridge answers the tool's service calls
while the tool spins; the bridge's time is made up (frozen while the tool
runs), and an ``AmplifierEmulator`` on the same channel is stepped by the test,
as in test_can_bridge.py. One test runs the installed executable against a
bridge process.
"""

import gc
import io
import itertools
import os
import time
import uuid

import can
from can_helpers import commands, drain
from clutch_actuator.can.emulator import AmplifierEmulator
from clutch_actuator.nodes.can_bridge import CanBridgeNode
from clutch_actuator.nodes.common import DIAGNOSTICS_QOS
from clutch_actuator.nodes.guard import SAFE_STATE_QOS
from clutch_actuator.tools import lifecycle
from clutch_actuator_interfaces.msg import SafeState
from diagnostic_msgs.msg import DiagnosticArray
from process_helpers import output_tails, run_executable, start_node, stop_nodes
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.lifecycle import LifecycleNode
from rclpy.parameter import Parameter

pytestmark = pytest.mark.ros

DT = 1e-3


@pytest.fixture(autouse=True)
def no_destroyed_nodes_in_the_graph():
    """
    Collect the nodes of the tests before (rclpy keeps them in the graph until then).

    On Jazzy a destroyed rclpy LifecycleNode stays in the graph, node name and
    lifecycle services, while its object lives, and reference cycles keep it
    alive until the cyclic garbage collector runs.
    """
    gc.collect()


_DOMAINS = itertools.count()


@pytest.fixture
def ros_context(monkeypatch):
    """
    Provide a Context on a ROS domain of the test's own (processes it starts inherit it).

    Lifecycle nodes destroyed by earlier tests of this pytest process (and by other
    test files) may linger in their domain's graph; the tool lists every lifecycle
    node it finds, so each test here starts from an empty graph.
    """
    import rclpy
    from rclpy.context import Context
    base = int(os.environ['ROS_DOMAIN_ID'])
    domain = (base + 50 + next(_DOMAINS) % 40) % 100 + 1
    monkeypatch.setenv('ROS_DOMAIN_ID', str(domain))
    context = Context()
    rclpy.init(context=context, domain_id=domain)
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)


def unique_namespace():
    """Return a namespace of the test's own, so no test sees another's node of that name."""
    return f'/lifecycle_{uuid.uuid4().hex[:12]}'


class Bench:
    """A bridge (no autostart) in a namespace of its own, an emulator on its channel, the tool."""

    def __init__(self, context, **params):
        """Create the bridge and the client on one executor; nothing is configured yet."""
        self.namespace = unique_namespace()
        self.name = f'{self.namespace}/can_bridge'
        self.channel = f'lifecycle-{uuid.uuid4()}'
        self.device_bus = can.Bus(interface='virtual', channel=self.channel)
        self.monitor = can.Bus(interface='virtual', channel=self.channel)
        overrides = [Parameter('autostart', value=False),
                     Parameter('can.interface', value='virtual'),
                     Parameter('can.channel', value=self.channel)]
        overrides += [Parameter(name, value=value) for name, value in params.items()]
        self.node = CanBridgeNode(context=context, namespace=self.namespace,
                                  parameter_overrides=overrides)
        self.t = 0.0
        self.node.time_source = lambda: self.t
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.client = lifecycle.LifecycleClient(context, executor=self.executor)
        self.emu = None

    def tool(self, *argv):
        """Run ``lifecycle ARGV`` in-process; return (exit code, stdout, stderr)."""
        out, err = io.StringIO(), io.StringIO()
        code = lifecycle.run(self.client, lifecycle.parse_args(list(argv)), out, err)
        return code, out.getvalue(), err.getvalue()

    def run(self, samples):
        """Step the emulator and the bridge ``samples`` times in made-up time."""
        if self.emu is None:
            self.emu = AmplifierEmulator(self.node.params, self.node.backend.protocol)
        for _ in range(samples):
            self.t += DT
            self.emu.run_on_bus(self.device_bus, self.t, DT)
            self.node.poll()

    def commands(self):
        """Decode the amplifier_command frames the bridge sent since the last call."""
        return commands(self.node.backend.protocol, drain(self.monitor))

    def close(self):
        """Destroy the client and the bridge, shut the buses down."""
        self.client.destroy()
        self.executor.shutdown()
        self.node.destroy_node()
        self.device_bus.shutdown()
        self.monitor.shutdown()


@pytest.fixture
def bench(ros_context):
    """Provide a :class:`Bench`."""
    made = Bench(ros_context)
    try:
        yield made
    finally:
        made.close()


@pytest.mark.timeout(60)
def test_get_list_and_set_walk_the_bridge_through_its_states(bench):
    name = bench.name
    assert bench.tool('get', name) == (0, 'unconfigured [1]\n', '')
    code, out, _ = bench.tool('list', name)
    assert code == 0
    assert out == ('- configure [1]\n\tStart: unconfigured\n\tGoal: configuring\n'
                   '- shutdown [5]\n\tStart: unconfigured\n\tGoal: shuttingdown\n')
    # by label, without the leading slash, and without the namespace
    assert bench.tool('set', name[1:], 'configure') == (
        0, f'Transitioning successful: {name} is inactive [2]\n', '')
    assert bench.node.backend.bus is not None
    assert bench.tool('set', 'can_bridge', 'activate') == (
        0, f'Transitioning successful: {name} is active [3]\n', '')
    assert bench.node.lifecycle == 'active'
    code, out, _ = bench.tool('list', name)
    assert [line for line in out.splitlines() if line.startswith('-')] == [
        '- deactivate [4]', '- shutdown [7]']
    # by id, as ros2 lifecycle accepts it: 4 is deactivate
    assert bench.tool('set', name, '4')[:2] == (
        0, f'Transitioning successful: {name} is inactive [2]\n')
    assert bench.tool('get')[1] == f'{name}: inactive [2]\n'
    assert bench.tool('set', name, 'cleanup')[0] == 0 and bench.node.backend.bus is None
    assert bench.tool('set', name, 'shutdown')[1].endswith('is finalized [4]\n')
    code, out, err = bench.tool('list', name)
    assert (code, out) == (0, '') and 'has no transitions from finalized [4]' in err


@pytest.mark.timeout(60)
def test_deactivate_then_activate_clears_a_latched_fault(bench):
    name = bench.name
    assert bench.tool('set', name, 'configure')[0] == 0
    assert bench.tool('set', name, 'activate')[0] == 0
    bench.run(50)
    assert not bench.node.fault and bench.node.samples > 0
    bench.emu.set_faults(silent=True)
    bench.run(100)
    assert 'no valid encoder frame' in bench.node.fault
    bench.emu.set_faults(silent=False)
    bench.run(20)
    assert bench.node.fault                     # latched: frames again do not clear it
    bench.commands()

    assert bench.tool('set', name, 'deactivate') == (
        0, f'Transitioning successful: {name} is inactive [2]\n', '')
    last = bench.commands()[-1]
    assert last['voltage'] == 0.0 and not last['enable']
    assert bench.tool('set', name, 'activate') == (
        0, f'Transitioning successful: {name} is active [3]\n', '')
    assert bench.node.fault == ''
    assert bench.commands()[-1]['enable']       # the amplifier is enabled again
    samples = bench.node.samples
    bench.run(100)
    assert bench.node.fault == '' and bench.node.samples > samples
    assert bench.tool('get', name)[1] == 'active [3]\n'


@pytest.mark.timeout(60)
def test_a_transition_not_valid_from_the_state_names_the_state_and_the_valid_ones(bench):
    name = bench.name
    assert bench.tool('set', name, 'configure')[0] == 0
    code, out, err = bench.tool('set', name, 'deactivate')
    assert (code, out) == (lifecycle.EXIT_INVALID, '')
    assert err == (f'lifecycle: cannot deactivate {name}: it is inactive [2]; valid from '
                   'inactive: cleanup [2], activate [3], shutdown [6]\n')
    code, _, err = bench.tool('set', name, 'restart')
    assert code == lifecycle.EXIT_INVALID
    assert err.startswith("lifecycle: unknown transition 'restart' (the labels are configure, "
                          'activate, deactivate, cleanup, shutdown; an id also works) for '
                          f'{name}: it is inactive [2]')
    code, _, err = bench.tool('set', name, '4')
    assert code == lifecycle.EXIT_INVALID and f'cannot trigger transition 4 of {name}' in err
    assert bench.tool('get', name)[1] == 'inactive [2]\n'      # nothing changed


@pytest.mark.timeout(60)
def test_an_unknown_node_is_named_with_the_lifecycle_nodes_found(bench, ros_context):
    ns = bench.namespace
    plain = rclpy.create_node('controller', namespace=ns, context=ros_context)
    try:
        domain = ros_context.get_domain_id()
        for argv, wanted in ((('get', f'{ns}/no_such_node'), f'{ns}/no_such_node'),
                             (('set', f'{ns[1:]}/no_such_node', 'activate'),
                              f'{ns}/no_such_node'),
                             (('list', 'no_such_node'), '/no_such_node')):
            code, out, err = bench.tool(*argv, '--timeout', '0.3')
            assert (code, out) == (lifecycle.EXIT_NOT_FOUND, ''), argv
            assert err == (f'lifecycle: no lifecycle node {wanted} within 0.3 s on ROS domain '
                           f'{domain}; lifecycle nodes found: {bench.name}\n'), argv
        code, _, err = bench.tool('set', f'{ns}/controller', 'activate', '--timeout', '0.3')
        assert code == lifecycle.EXIT_NOT_FOUND
        assert err == (f'lifecycle: {ns}/controller is a node but not a lifecycle node (it '
                       f'offers no {ns}/controller/get_state); lifecycle nodes: {bench.name}\n')
        # nodes lists the lifecycle nodes only (not the plain node, not the tool's own)
        assert bench.tool('nodes')[:2] == (0, f'{bench.name}\n')
        assert bench.tool('nodes', '--count-nodes')[1] == '1\n'
    finally:
        plain.destroy_node()


@pytest.mark.timeout(60)
def test_a_base_name_in_two_namespaces_is_ambiguous(bench, ros_context):
    rig = unique_namespace()
    other = CanBridgeNode(context=ros_context, namespace=rig,
                          parameter_overrides=[Parameter('autostart', value=False)])
    bench.executor.add_node(other)
    try:
        both = sorted([bench.name, f'{rig}/can_bridge'])
        code, _, err = bench.tool('get', 'can_bridge', '--timeout', '0.3')
        assert code == lifecycle.EXIT_NOT_FOUND
        assert err == (f"lifecycle: 'can_bridge' is ambiguous: {both[0]}, {both[1]} are "
                       'lifecycle nodes of that name; give the full name\n')
        assert bench.tool('get', f'{rig[1:]}/can_bridge')[:2] == (0, 'unconfigured [1]\n')
        assert bench.tool('nodes')[1] == f'{both[0]}\n{both[1]}\n'
    finally:
        bench.executor.remove_node(other)
        other.destroy_node()


@pytest.mark.timeout(60)
def test_two_nodes_of_one_name_are_refused_a_transition(bench, ros_context):
    twin = CanBridgeNode(context=ros_context, namespace=bench.namespace,
                         parameter_overrides=[Parameter('autostart', value=False)])
    bench.executor.add_node(twin)
    try:
        code, out, err = bench.tool('set', bench.name, 'configure')
        assert (code, out) == (lifecycle.EXIT_NOT_FOUND, '')
        assert err == (f'lifecycle: 2 nodes are named {bench.name}: a transition would reach '
                       'every one of them; stop the extra ones first\n')
        assert bench.node.lifecycle == twin.lifecycle == 'unconfigured'
        assert bench.tool('get', bench.name) == (
            0, 'unconfigured [1]\n',
            f'lifecycle: warning: 2 nodes are named {bench.name}; shown is the first answer\n')
    finally:
        bench.executor.remove_node(twin)
        twin.destroy_node()


@pytest.mark.timeout(60)
def test_a_refused_configure_says_failure_and_prints_the_state(ros_context):
    bench = Bench(ros_context, dbc_file='/nonexistent/clutch.dbc')
    try:
        code, out, err = bench.tool('set', bench.name, 'configure')
        assert (code, out) == (lifecycle.EXIT_FAILED, '')
        assert err == (f'Transitioning failed: {bench.name} refused configure (its callback '
                       "returned FAILURE); it is still unconfigured [1]; the node's log says "
                       'why\n')
        assert 'dbc_file' in bench.node.config_error and bench.node.backend.bus is None
    finally:
        bench.close()


class RaisingNode(LifecycleNode):
    """A lifecycle node whose activate callback raises (rclpy turns that into ERROR)."""

    def on_activate(self, state):
        """Fail with an exception."""
        raise RuntimeError('amplifier did not answer')


@pytest.mark.timeout(60)
def test_a_callback_that_raises_is_reported_with_the_state_its_error_handling_left(ros_context):
    ns = unique_namespace()
    node = RaisingNode('raising', namespace=ns, context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    client = lifecycle.LifecycleClient(ros_context, executor=executor)
    try:
        out, err = io.StringIO(), io.StringIO()
        for transition, code in (('configure', 0), ('activate', lifecycle.EXIT_FAILED)):
            opts = lifecycle.parse_args(['set', f'{ns}/raising', transition])
            assert lifecycle.run(client, opts, out, err) == code
        assert err.getvalue() == (f'Transitioning failed: the activate callback of {ns}/raising '
                                  'raised an error; its error handling left it unconfigured '
                                  "[1]; the node's log says why\n")
    finally:
        client.destroy()
        executor.shutdown()
        node.destroy_node()


@pytest.mark.timeout(60)
def test_a_node_that_does_not_spin_gives_no_answer_within_the_timeout(ros_context):
    ns = unique_namespace()
    node = CanBridgeNode(context=ros_context, namespace=ns,
                         parameter_overrides=[Parameter('autostart', value=False)])
    client = lifecycle.LifecycleClient(ros_context)      # the bridge is in no executor
    try:
        out, err = io.StringIO(), io.StringIO()
        opts = lifecycle.parse_args(['set', f'{ns}/can_bridge', 'configure', '--timeout', '1.5'])
        assert lifecycle.run(client, opts, out, err) == lifecycle.EXIT_NO_ANSWER
        assert err.getvalue() == (f'lifecycle: {ns}/can_bridge/get_state did not answer within '
                                  '1.5 s\n')
        assert node.lifecycle == 'unconfigured'
    finally:
        client.destroy()
        node.destroy_node()


def test_node_names_match_as_ros2_lifecycle_reads_them():
    found = ['/clutch/can_bridge', '/rig/amp/can_bridge', '/supervisor']
    assert lifecycle.match_node('/clutch/can_bridge', found) == ('/clutch/can_bridge', [])
    assert lifecycle.match_node('clutch/can_bridge/', found) == ('/clutch/can_bridge', [])
    assert lifecycle.match_node('supervisor', found) == ('/supervisor', [])
    assert lifecycle.match_node('rig/can_bridge', found) == (None, [])   # a namespace: exact
    assert lifecycle.match_node('/can_bridge', found) == (None, [])      # root: exact
    assert lifecycle.match_node('can_bridge', found) == (
        None, ['/clutch/can_bridge', '/rig/amp/can_bridge'])
    assert lifecycle.match_node('can_bridge', found[:1]) == ('/clutch/can_bridge', [])


@pytest.mark.parametrize('argv, words', [
    ([], 'the following arguments are required: VERB'),
    (['set', '/clutch/can_bridge'], 'the following arguments are required: TRANSITION'),
    (['get', '/clutch/can_bridge', '--timeout', '0'], "'0': expected a finite time > 0 s"),
    (['get', 'can_bridge', '--timeout', 'nan'], "'nan': expected a finite time > 0 s"),
    (['restart', '/clutch/can_bridge'], "invalid choice: 'restart'"),
])
def test_argument_errors_exit_2(capsys, argv, words):
    with pytest.raises(SystemExit) as exit_:
        lifecycle.main(['lifecycle', *argv])
    assert exit_.value.code == lifecycle.EXIT_USAGE
    assert words in capsys.readouterr().err


# -- as a user runs it ------------------------------------------------------------------

def run_tool(*argv):
    """Run ``ros2 run clutch_actuator lifecycle ARGV``; return the CompletedProcess."""
    return run_executable('lifecycle', argv)


@pytest.mark.timeout(330)
def test_the_installed_tool_recovers_a_bridge_process_from_its_fault(ros_context, tmp_path):
    """
    A bridge process alone on 'virtual' latches FAULT; deactivate / activate clear it.

    Real time: with no device in its process and ``first_sample_timeout`` 1 s the bridge
    faults 1 s after each activation, so a second FAULT after activate shows that
    the first one was cleared (a latched FAULT is entered once). Then a twin of the
    bridge that never answers joins the graph: get still shows the live bridge's
    state (the query is sent again when the twin took it) and, once another process
    has discovered the twin, warns of two namesakes; then set is refused.
    """
    ns = unique_namespace()
    name = f'{ns}/can_bridge'
    node = rclpy.create_node('lifecycle_test', namespace=ns, context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    faults, entries = [], []
    node.create_subscription(
        DiagnosticArray, '/diagnostics',
        lambda msg: faults.extend(s.message for s in msg.status
                                  if s.name.startswith('can_bridge') and
                                  s.message.startswith('FAULT')), DIAGNOSTICS_QOS)
    node.create_subscription(SafeState, 'safe_state', entries.append, SAFE_STATE_QOS)
    overlay = tmp_path / 'startup.yaml'
    overlay.write_text('/**/can_bridge:\n  ros__parameters:\n    first_sample_timeout: 1.0\n')
    bridge = start_node('can_bridge', namespace=ns, lockstep=False, overlays=[overlay])
    twin = None
    try:
        deadline = time.monotonic() + 90.0
        while not faults and time.monotonic() < deadline and bridge.poll() is None:
            executor.spin_once(timeout_sec=0.05)
        assert faults and 'no valid encoder frame' in faults[0], 'no FAULT from the bridge'
        result = run_tool('get', name, '--timeout', '30')
        assert (result.returncode, result.stdout) == (0, 'active [3]\n'), result.stderr
        result = run_tool('set', name, 'activate', '--timeout', '30')
        assert result.returncode == lifecycle.EXIT_INVALID
        assert f'cannot activate {name}: it is active [3]; valid from active: deactivate [4]' \
            in result.stderr
        result = run_tool('set', name[1:], 'deactivate', '--timeout', '30')
        assert (result.returncode, result.stdout) == (
            0, f'Transitioning successful: {name} is inactive [2]\n'), result.stderr
        entries.clear()
        result = run_tool('set', name, 'activate', '--timeout', '30')
        assert (result.returncode, result.stdout) == (
            0, f'Transitioning successful: {name} is active [3]\n'), result.stderr
        deadline = time.monotonic() + 30.0
        while not entries and time.monotonic() < deadline and bridge.poll() is None:
            executor.spin_once(timeout_sec=0.05)
        assert entries and entries[0].node == name and \
            'no valid encoder frame' in entries[0].reason, 'no FAULT after activate'

        twin = LifecycleNode('can_bridge', namespace=ns, context=ros_context)  # never spun
        # A node another process has not discovered yet is unknown to it (DDS): the
        # tool's get shows the live bridge's state, and warns of the twin once it
        # sees it (on a loaded machine that can take longer than one run's wait).
        deadline = time.monotonic() + 90.0
        while True:
            result = run_tool('get', name, '--timeout', '30')
            assert (result.returncode, result.stdout) == (0, 'active [3]\n'), result.stderr
            if f'2 nodes are named {name}' in result.stderr or time.monotonic() > deadline:
                break
        assert f'2 nodes are named {name}; shown is the first answer' in result.stderr
        result = run_tool('set', name, 'deactivate', '--timeout', '30')
        assert result.returncode == lifecycle.EXIT_NOT_FOUND, result.stderr
        assert f'2 nodes are named {name}: a transition would reach' in result.stderr
    finally:
        executor.shutdown()
        node.destroy_node()
        if twin is not None:
            twin.destroy_node()
        codes = stop_nodes([bridge])
    assert codes == [0], output_tails([bridge])
