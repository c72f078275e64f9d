# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""The node adapters' shared helpers: parameters, diagnostics, the main loop, stamps."""

from dataclasses import fields, is_dataclass
import math
from pathlib import Path
import select
import signal
import subprocess
import sys
import textwrap
import time

from builtin_interfaces.msg import Time
from clutch_actuator.core.config import default_config_path
from clutch_actuator.core.errors import ParameterError
from clutch_actuator.core.params import ModelParams
from clutch_actuator.nodes import common
from clutch_actuator.nodes.common import ParamSpec
from diagnostic_msgs.msg import DiagnosticArray
import pytest
import rclpy
from rclpy.parameter import Parameter
from rclpy.task import Future
from std_msgs.msg import Float64

ROOT = Path(__file__).resolve().parent.parent
pytestmark = pytest.mark.ros


def make_node(context, name='common_test', params_file=None, **kwargs):
    cli_args = ['--ros-args', '--params-file', str(params_file)] if params_file else None
    return rclpy.create_node(name, context=context, cli_args=cli_args, **kwargs)


def spin_until(executor, done, timeout=5.0):
    deadline = time.monotonic() + timeout
    while not done() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.02)
    return done()


SPECS = [
    ParamSpec('gain', 2.0, 'proportional gain of the loop', 'V/rad', (0.0, 10.0)),
    ParamSpec('offset', 0.0, 'an offset without range', 'rad'),
    ParamSpec('rate', 1000, 'control rate', 'Hz', (1, 10000), read_only=True, integer=True),
    ParamSpec('enabled', True, 'whether the loop runs'),
    ParamSpec('table', [0.0, 1.0], 'a table of strokes', 'm', (0.0, 5.0)),
    ParamSpec('period', 0.01, 'tick period', 's', (1e-4, 1.0),
              validator=lambda v: None if round(v / 1e-3, 9).is_integer()
              else 'a multiple of 1 ms'),
]


def test_declare_params_sets_descriptors_and_returns_values(ros_context):
    node = make_node(ros_context)
    try:
        values = common.declare_params(node, SPECS)
        assert values == {'gain': 2.0, 'offset': 0.0, 'rate': 1000, 'enabled': True,
                          'table': [0.0, 1.0], 'period': 0.01}
        gain, rate, table = node.describe_parameters(['gain', 'rate', 'table'])
        assert 'proportional gain' in gain.description and 'V/rad' in gain.description
        assert 'from 0.0 to 10.0 V/rad' in gain.description and not gain.read_only
        fpr = gain.floating_point_range[0]
        assert (fpr.from_value, fpr.to_value, fpr.step) == (0.0, 10.0, 0.0)
        assert rate.read_only and 'Read-only' in rate.description
        assert (rate.integer_range[0].from_value, rate.integer_range[0].to_value) == (1, 10000)
        assert 'each element from 0.0 to 5.0 m' in table.description
        assert node.get_parameter('table').type_ == Parameter.Type.DOUBLE_ARRAY
    finally:
        node.destroy_node()


def test_valid_change_is_applied_and_reported(ros_context):
    node = make_node(ros_context)
    changes = []
    try:
        common.declare_params(node, SPECS, on_change=changes.append)
        assert node.set_parameters([Parameter('gain', value=3.5)])[0].successful
        # An int for a double is fine (``ros2 param set ... 4`` sends an INTEGER).
        assert node.set_parameters([Parameter('gain', value=4)])[0].successful
        value = node.get_parameter('gain')
        assert value.value == 4.0 and value.type_ == Parameter.Type.DOUBLE
        assert node.set_parameters([Parameter('table', value=[1, 2, 3])])[0].successful
        assert node.get_parameter('table').value == [1.0, 2.0, 3.0]
        assert changes == [{'gain': 3.5}, {'gain': 4.0}, {'table': [1.0, 2.0, 3.0]}]
    finally:
        node.destroy_node()


@pytest.mark.parametrize('name,value,words', [
    ('gain', 11.0, 'out of range'),           # FloatingPointRange, checked by rclpy
    ('gain', float('nan'), 'out of range'),   # FloatingPointRange rejects NaN too
    ('offset', float('inf'), 'expected a finite number'),
    ('table', [1.0, float('nan')], 'element 1'),
    ('table', [1.0, 6.0], 'from 0.0 to 5.0 m'),
    ('period', 0.0105, 'a multiple of 1 ms'),
])
def test_bad_value_is_rejected_naming_the_parameter(ros_context, name, value, words):
    node = make_node(ros_context)
    changes = []
    try:
        common.declare_params(node, SPECS, on_change=changes.append)
        before = node.get_parameter(name).value
        result = node.set_parameters([Parameter(name, value=value)])[0]
        assert not result.successful
        assert name in result.reason and words in result.reason, result.reason
        assert node.get_parameter(name).value == before and changes == []
    finally:
        node.destroy_node()


def test_wrong_type_and_read_only_are_rejected(ros_context):
    node = make_node(ros_context)
    try:
        common.declare_params(node, SPECS)
        result = node.set_parameters([Parameter('gain', value='fast')])[0]
        # rclpy's static type check runs before any callback; its reason names the types.
        assert not result.successful and 'type' in result.reason
        assert node.get_parameter('gain').value == 2.0
        result = node.set_parameters([Parameter('rate', value=500)])[0]
        assert not result.successful and 'read-only' in result.reason
        assert node.get_parameter('rate').value == 1000
    finally:
        node.destroy_node()


def test_on_change_can_refuse(ros_context):
    node = make_node(ros_context)
    try:
        common.declare_params(node, SPECS, on_change=lambda changes: 'gain = 9.0: expected '
                              'at most 8 while enabled' if changes.get('gain', 0) > 8 else None)
        assert node.set_parameters([Parameter('gain', value=7.0)])[0].successful
        result = node.set_parameters([Parameter('gain', value=9.0)])[0]
        assert not result.successful and 'at most 8' in result.reason
        assert node.get_parameter('gain').value == 7.0
    finally:
        node.destroy_node()


def model_leaf_names(obj=None, prefix='model.'):
    obj = obj if obj is not None else ModelParams()
    for f in fields(obj):
        value = getattr(obj, f.name)
        if is_dataclass(value):
            yield from model_leaf_names(value, prefix + f.name + '.')
        else:
            yield prefix + f.name


def test_model_param_specs_cover_every_leaf_and_round_trip(ros_context):
    specs = common.model_param_specs()
    assert [s.name for s in specs] == list(model_leaf_names())
    by_name = {s.name: s for s in specs}
    assert not by_name['model.drivetrain.engine_speed'].read_only
    assert all(s.read_only for n, s in by_name.items() if n != 'model.drivetrain.engine_speed')
    assert by_name['model.clutch.stroke_points'].kind == 'double_array'
    assert by_name['model.sensors.seed'].kind == 'integer'
    assert by_name['model.allow_self_locking'].kind == 'bool'
    assert by_name['model.motor.resistance'].unit == 'ohm'
    node = make_node(ros_context)
    try:
        values = common.declare_params(node, specs)
        assert common.model_params_from_values(values) == ModelParams()
        with pytest.raises(ValueError, match='no_such'):
            common.model_param_specs(runtime_settable=('no_such.name',))
    finally:
        node.destroy_node()


def test_packaged_params_file_gives_the_defaults(ros_context):
    node = make_node(ros_context, params_file=default_config_path())
    try:
        values = common.declare_params(node, common.model_param_specs())
        assert common.model_params_from_values(values) == ModelParams()
    finally:
        node.destroy_node()


def write_params(tmp_path, model_yaml):
    path = tmp_path / 'params.yaml'
    path.write_text('/**:\n  ros__parameters:\n    model:\n' +
                    textwrap.indent(textwrap.dedent(model_yaml), ' ' * 6))
    return path


def test_bad_model_value_in_params_file_is_named(ros_context, tmp_path):
    path = write_params(tmp_path, """\
        motor:
          resistance: -1.0
        """)
    node = make_node(ros_context, params_file=path)
    try:
        with pytest.raises(ParameterError) as err:
            common.declare_params(node, common.model_param_specs())
        assert err.value.name == 'model.motor.resistance'
        assert 'from 0.001 to 100.0 ohm' in str(err.value)
    finally:
        node.destroy_node()


def test_integer_for_double_in_params_file_is_accepted(ros_context, tmp_path):
    path = write_params(tmp_path, """\
        drivetrain:
          engine_speed: 20
        """)
    node = make_node(ros_context, params_file=path)
    try:
        values = common.declare_params(node, common.model_param_specs())
        assert values['model.drivetrain.engine_speed'] == 20.0
        assert common.model_params_from_values(values).drivetrain.engine_speed == 20.0
    finally:
        node.destroy_node()


def test_inconsistent_model_is_refused_naming_the_parameter(ros_context, tmp_path):
    # Each value is inside its own range; mu above mu_max is refused by the tree.
    path = write_params(tmp_path, """\
        clutch:
          friction_coefficient: 0.5
        """)
    node = make_node(ros_context, params_file=path)
    try:
        values = common.declare_params(node, common.model_param_specs())
        with pytest.raises(ParameterError) as err:
            common.model_params_from_values(values)
        assert err.value.name == 'model.clutch.friction_coefficient'
    finally:
        node.destroy_node()


def test_unknown_parameter_overrides_reports_a_misspelled_key(ros_context, tmp_path):
    path = write_params(tmp_path, """\
        motor:
          resistence: 1.0
        """)
    path.write_text(path.read_text() + '    use_sim_time: false\n'
                    '    qos_overrides:\n      /diagnostics:\n        publisher:\n'
                    '          depth: 5\n')
    node = make_node(ros_context, params_file=path)
    try:
        values = common.declare_params(node, SPECS)
        assert common.unknown_parameter_overrides(node, values) == [
            'model.motor.resistence']
        assert common.unknown_parameter_overrides(node, values, ('model.',)) == []
    finally:
        node.destroy_node()


def test_diagnostics_are_published_on_the_steady_clock(ros_context):
    # use_sim_time with no /clock: a ROS-time timer would never fire.
    node = make_node(ros_context, 'diag_source',
                     parameter_overrides=[Parameter('use_sim_time', value=True)])
    listener = make_node(ros_context, 'diag_listener')
    executor = common.make_executor(ros_context)
    received = []
    try:
        diagnostics = common.DiagnosticsPublisher(node, 'diag_source: loop', 'rig-1', 0.05)
        diagnostics.set_callback(lambda: (common.WARN, 'late ticks', {'overruns': 3,
                                                                      'period': 0.001}))
        listener.create_subscription(DiagnosticArray, '/diagnostics', received.append,
                                     common.DIAGNOSTICS_QOS)
        executor.add_node(node)
        executor.add_node(listener)
        assert spin_until(executor, lambda: any(
            s.name == 'diag_source: loop' for a in received for s in a.status))
        status = next(s for a in received for s in a.status if s.name == 'diag_source: loop')
        assert status.level == common.WARN and status.hardware_id == 'rig-1'
        assert status.message == 'late ticks'
        assert {kv.key: kv.value for kv in status.values} == {'overruns': '3',
                                                              'period': '0.001'}
    finally:
        executor.shutdown()
        node.destroy_node()
        listener.destroy_node()


def test_diagnostics_callback_failure_is_reported_as_error(ros_context):
    node = make_node(ros_context)
    try:
        diagnostics = common.DiagnosticsPublisher(node, 'broken', period=10.0)
        assert diagnostics.status().level == common.STALE
        diagnostics.set_callback(lambda: 1 / 0)
        status = diagnostics.status()
        assert status.level == common.ERROR and 'ZeroDivisionError' in status.message
    finally:
        node.destroy_node()


@pytest.mark.parametrize('t', [0.0, 1e-9, 0.5, 12.345678901, 1.9999999999, 1.7e9 + 0.25,
                               -0.25])
def test_stamps_round_trip(t):
    stamp = common.sec_to_stamp(t)
    assert 0 <= stamp.nanosec < 10 ** 9
    assert abs(common.stamp_to_sec(stamp) - t) <= max(0.5e-9, abs(t) * 2.3e-16)
    assert common.sec_to_stamp(common.stamp_to_sec(stamp)) == stamp


def test_stamp_conversion_is_nanosecond_exact():
    assert common.sec_to_stamp(1.9999999999) == Time(sec=2, nanosec=0)
    assert common.sec_to_stamp(-0.25) == Time(sec=-1, nanosec=750_000_000)
    assert common.stamp_to_sec(Time(sec=3, nanosec=1)) == 3.000000001


def test_stamp_conversion_saturates_instead_of_raising():
    # A received time is data: the conversion is total (core.timebase), the
    # checked one is for configuration.
    largest = Time(sec=2 ** 31 - 1, nanosec=999_999_999)
    assert common.sec_to_stamp(math.inf) == largest
    assert common.sec_to_stamp(2.0 ** 40) == largest
    assert common.sec_to_stamp(-math.inf) == Time(sec=-2 ** 31, nanosec=0)
    assert common.sec_to_stamp(math.nan) == Time(sec=0, nanosec=0)
    stamp = Time(sec=1, nanosec=0)
    common.set_stamp(stamp, 10 ** 30)
    assert stamp == largest


def test_integer_nanosecond_stamps_rewrite_in_place():
    stamp = Time(sec=7, nanosec=5)
    common.set_stamp(stamp, 12 * 10 ** 9 + 345)
    assert (stamp.sec, stamp.nanosec) == (12, 345)
    assert common.stamp_to_ns(stamp) == 12 * 10 ** 9 + 345
    common.set_stamp(stamp, -250_000_000)
    assert (stamp.sec, stamp.nanosec) == (-1, 750_000_000)
    assert common.sec_to_ns(1.9999999999) == 2 * 10 ** 9
    assert common.sec_to_ns(0.001) * 3 == common.sec_to_ns(0.003)
    for t in (0.0, 0.5, 12.345678901, -0.25):
        assert common.sec_to_stamp(t) == Time(sec=common.sec_to_ns(t) // 10 ** 9,
                                              nanosec=common.sec_to_ns(t) % 10 ** 9)
    for bad in (math.nan, -math.inf, 2.0 ** 40, True):
        with pytest.raises(ValueError, match='time'):
            common.sec_to_ns_checked(bad)
    assert common.sec_to_ns_checked(0.001) == common.sec_to_ns(0.001) == 10 ** 6


def test_run_nodes_reports_bad_parameters_in_one_line(capsys):
    def build(context):
        raise ParameterError('model.motor.resistance', -1.0, 'a value in [0.001, 100.0] ohm')

    assert common.run_nodes(build, args=['probe'], prog='probe') == 2
    err = capsys.readouterr().err
    assert err == ("probe: error: parameter 'model.motor.resistance' = -1.0: expected a value "
                   'in [0.001, 100.0] ohm\n')
    assert not rclpy.ok()


def test_run_nodes_runs_again_in_the_same_process(capsys):
    """The default context is replaced at the end, so a second run initialises rclpy again."""
    built = []

    def build(context):
        built.append(context)
        raise ParameterError('model.motor.resistance', -1.0, 'a value in [0.001, 100.0] ohm')
    assert common.run_nodes(build, args=['probe'], prog='probe') == 2
    assert common.run_nodes(build, args=['probe'], prog='probe') == 2
    assert len(built) == 2 and built[0] is not built[1]
    assert not built[0].ok() and not built[1].ok()
    assert capsys.readouterr().err.count('probe: error: ') == 2


SIGTERM_SCRIPT = """
import sys
import rclpy
from clutch_actuator.nodes.common import run_nodes
from std_msgs.msg import Float64


def build(context):
    node = rclpy.create_node('sigterm_probe', context=context)
    pub = node.create_publisher(Float64, 'probe_voltage', 10)

    def on_shutdown():
        pub.publish(Float64(data=0.0))
        with open(sys.argv[1], 'w') as f:
            f.write('context ok' if context.ok() else 'context invalid')

    listener = rclpy.create_node('sigterm_listener', context=context)
    got = []
    listener.create_subscription(Float64, 'probe_voltage', lambda m: got.append(m.data), 10)

    def on_flushed():
        with open(sys.argv[1], 'a') as f:
            f.write(f', flushed {got}' + (', context ok' if context.ok() else ''))

    def ready():
        if pub.get_subscription_count():
            timer.cancel()
            print('ready', flush=True)

    timer = node.create_timer(0.01, ready)
    node.on_shutdown = on_shutdown
    listener.on_flushed = on_flushed
    return [node, listener]


sys.exit(run_nodes(build, args=['probe']))
"""


def test_run_nodes_stops_on_sigterm_calls_on_shutdown_then_on_flushed(tmp_path):
    marker = tmp_path / 'shutdown.txt'
    proc = subprocess.Popen([sys.executable, '-c', SIGTERM_SCRIPT, str(marker)], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 20.0
        line = ''
        while time.monotonic() < deadline and proc.poll() is None:
            readable, _, _ = select.select([proc.stdout], [], [], 0.1)
            if readable:
                line = proc.stdout.readline()
                break
        assert line.strip() == 'ready', (line, proc.poll())
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=max(1.0, deadline - time.monotonic()))
        assert proc.returncode == 0, err
        # on_shutdown ran with a valid context; its message was delivered before
        # on_flushed of the other node, which still had a valid context too.
        assert marker.read_text() == 'context ok, flushed [0.0], context ok'
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()


def test_make_executor_runs_timers(ros_context):
    node = make_node(ros_context)
    executor = common.make_executor(ros_context)
    ticks = []
    try:
        node.create_timer(0.01, lambda: ticks.append(1))
        executor.add_node(node)
        assert spin_until(executor, lambda: len(ticks) >= 3)
    finally:
        executor.shutdown()
        node.destroy_node()


def test_spin_until_complete_returns_when_a_callback_completes_the_future(ros_context):
    node = make_node(ros_context)
    executor = common.make_executor(ros_context)
    done, ticks = Future(), []

    def tick():
        ticks.append(1)
        if len(ticks) == 3:
            done.set_result('third tick')

    try:
        node.create_timer(0.01, tick)
        executor.add_node(node)
        assert common.spin_until_complete(executor, ros_context, done, timeout_sec=30.0)
        assert done.result() == 'third tick' and len(ticks) == 3
    finally:
        executor.shutdown()
        node.destroy_node()


def test_spin_until_complete_keeps_its_deadline_under_continuous_load(ros_context):
    # A ping-pong keeps the executor's queue busy without a pause; the deadline
    # must still end the call (spin_until_future_complete alone would not return).
    ping, pong = make_node(ros_context, 'ping'), make_node(ros_context, 'pong')
    executor = common.make_executor(ros_context)
    count = []
    pub_ping = ping.create_publisher(Float64, 'ping', common.CONTROL_QOS)
    pub_pong = pong.create_publisher(Float64, 'pong', common.CONTROL_QOS)
    pong.create_subscription(Float64, 'ping', pub_pong.publish, common.CONTROL_QOS)

    def on_pong(msg):
        count.append(1)
        pub_ping.publish(msg)

    ping.create_subscription(Float64, 'pong', on_pong, common.CONTROL_QOS)
    try:
        executor.add_node(ping)
        executor.add_node(pong)
        assert spin_until(executor, lambda: pub_ping.get_subscription_count() and
                          pub_pong.get_subscription_count())
        pub_ping.publish(Float64(data=1.0))
        never = Future()
        assert common.spin_until_complete(executor, ros_context, never, timeout_sec=0.3) is False
        assert not never.done()
        assert len(count) > 100, 'the ping-pong did not run'
    finally:
        executor.shutdown()
        ping.destroy_node()
        pong.destroy_node()


def test_qos_profiles():
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
    assert common.CONTROL_QOS.reliability == ReliabilityPolicy.BEST_EFFORT
    assert common.CONTROL_QOS.depth == 1
    # A monitor matches the best-effort publishers and keeps a second of 1 kHz samples.
    assert common.MONITOR_QOS.reliability == ReliabilityPolicy.BEST_EFFORT
    assert common.MONITOR_QOS.depth == 1000
    assert common.STATUS_QOS.durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert common.COMMAND_QOS.reliability == ReliabilityPolicy.RELIABLE
    assert common.COMMAND_QOS.durability == DurabilityPolicy.VOLATILE
    assert common.DIAGNOSTICS_QOS.reliability == ReliabilityPolicy.RELIABLE


def test_bad_spec_is_refused():
    with pytest.raises(ValueError, match='default'):
        ParamSpec('gain', 20.0, 'a gain', 'V', (0.0, 10.0))
