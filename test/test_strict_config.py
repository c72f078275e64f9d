# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Strict configuration: what a node would silently ignore is refused, in every executable.

The executables run as processes started the way ``ros2 run`` does
(``scripts/ros2 run clutch_actuator <exe>``, as in ``test_processes.py``);
the precedence model of :mod:`clutch_actuator.core.config` is compared with
what rclpy itself hands a node.
"""

import os
from pathlib import Path
import signal
import subprocess
import time

from clutch_actuator.core.config import (
    check_entries, effective_entries, node_name_matches, ros_argument_entries,
    UnknownParameterError)
from clutch_actuator.core.supervisor import SupervisorConfig
from clutch_actuator.nodes.cli import node_specs, package_parameter_names
from clutch_actuator.nodes.common import init_rclpy
from clutch_actuator.nodes.supervisor import SupervisorNode
import pytest
from rcl_interfaces.srv import GetParameters
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import parameter_value_to_python

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / 'config' / 'clutch_actuator.yaml'
ROS2 = str(ROOT / 'scripts' / 'ros2')
pytestmark = pytest.mark.ros

NS = ['-r', '__ns:=/clutch']
# The packaged value of the node-block parameter the override tests set to 0.5.
SENSOR_TIMEOUT = SupervisorConfig().sensor_timeout
# A typo in a node's own block: (node, key written, key declared).
NODE_BLOCK_TYPOS = {
    'plant_sim': ('plant_sim', 'command_timout', 'command_timeout'),
    'controller': ('controller', 'controller.stale_timout', 'controller.stale_timeout'),
    'supervisor': ('supervisor', 'supervisor.sensor_timout', 'supervisor.sensor_timeout'),
    'can_bridge': ('can_bridge', 'receive_timout', 'receive_timeout'),
    'amplifier_emulator': ('amplifier_emulator', 'command_timout', 'command_timeout'),
    'recorder': ('recorder', 'chunk_sise', 'chunk_size'),
    'bringup': ('controller', 'controller.stale_timout', 'controller.stale_timeout'),
}
# The node that reads the /** block first in each executable.
FIRST_NODE = {exe: exe for exe in NODE_BLOCK_TYPOS}
FIRST_NODE['bringup'] = 'plant_sim'


def command(exe, *args, tmp_path=None):
    """Return the command line of ``exe``; the recorder writes into ``tmp_path``."""
    extra = ['--out', str(tmp_path / 'bag')] if exe == 'recorder' else []
    if exe == 'bringup' or exe == 'recorder':
        args = [a for a in args if a not in NS]  # both put their nodes in /clutch themselves
    return [ROS2, 'run', 'clutch_actuator', exe, *extra, *args]


def run_all(commands, timeout=90):
    """Run the commands at once; return their CompletedProcess objects in order."""
    procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                              env=dict(os.environ), start_new_session=True) for cmd in commands]
    done = []
    deadline = time.monotonic() + timeout
    for cmd, proc in zip(commands, procs):
        try:
            out, err = proc.communicate(timeout=max(1.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            out, err = proc.communicate(timeout=10)
        done.append(subprocess.CompletedProcess(cmd, proc.returncode, out, err))
    return done


def assert_one_error_line(result, prog, *parts):
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 2, (result.args, result.returncode, result.stderr[-2000:])
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith(f'{prog}: error: '), lines[0]
    assert 'Traceback' not in result.stderr + result.stdout
    for part in parts:
        assert part in lines[0], (part, lines[0])
    return lines[0]


def with_text(path, old, new):
    text = CONFIG.read_text()
    assert text.count(old) == 1, old
    path.write_text(text.replace(old, new))
    return path


def line_of(path, key):
    for number, line in enumerate(path.read_text().splitlines(), 1):
        if line.strip().startswith(key + ':'):
            return number
    raise AssertionError(f'{key} not in {path}')


def insert_in_block(path, node, key, value):
    """Copy CONFIG with ``key: value`` added at the top of ``/**/<node>`` (created if missing)."""
    text = CONFIG.read_text()
    head = f'/**/{node}:\n  ros__parameters:\n'
    if head not in text:
        text += '\n' + head
    path.write_text(text.replace(head, head + f'    {key}: {value}\n'))
    return path


# -- Typos: every node executable, the /** block and the node's own block -------

def test_a_typo_in_the_shared_block_stops_every_node_executable(tmp_path):
    path = with_text(tmp_path / 'typo.yaml', 'friction_coefficient: 0.38',
                     'friction_coeficient: 0.38')
    line = line_of(path, 'friction_coeficient')
    exes = list(NODE_BLOCK_TYPOS)
    results = run_all([command(exe, '--ros-args', '--params-file', str(path), *NS,
                               tmp_path=tmp_path) for exe in exes])
    for exe, result in zip(exes, results):
        assert_one_error_line(result, exe, f'{path}:{line}:', f'node /clutch/{FIRST_NODE[exe]}',
                              '`model.clutch.friction_coeficient`', 'block `/**`',
                              'did you mean `model.clutch.friction_coefficient`?',
                              'strict_parameters: false')


def test_a_typo_in_a_node_block_stops_its_executable(tmp_path):
    exes = list(NODE_BLOCK_TYPOS)
    paths = {}
    for exe in exes:
        node, typo, _ = NODE_BLOCK_TYPOS[exe]
        paths[exe] = insert_in_block(tmp_path / f'{exe}.yaml', node, typo, 0.5 if exe not in (
            'recorder',) else 4096)
    results = run_all([command(exe, '--ros-args', '--params-file', str(paths[exe]), *NS,
                               tmp_path=tmp_path) for exe in exes])
    for exe, result in zip(exes, results):
        node, typo, right = NODE_BLOCK_TYPOS[exe]
        assert_one_error_line(result, exe, f'{paths[exe]}:', f'node /clutch/{node}',
                              f'`{typo}`', f'block `/**/{node}`', f'did you mean `{right}`?')


@pytest.mark.timeout(120)
def test_a_key_of_another_node_in_a_node_block_is_refused_in_the_shared_block_accepted(
        ros_context, tmp_path):
    own = insert_in_block(tmp_path / 'own.yaml', 'controller', 'supervisor.sensor_timeout',
                          0.5)
    shared = with_text(tmp_path / 'shared.yaml', '    lockstep: false\n',
                       '    lockstep: false\n    supervisor.open_torque: 1.5\n')
    refused, = run_all([command('controller', '--ros-args', '--params-file', str(own), *NS)])
    assert_one_error_line(refused, 'controller', 'unknown parameter `supervisor.sensor_timeout`',
                          'block `/**/controller`', 'node /clutch/controller')
    # plant_sim does not declare supervisor.open_torque, the supervisor does: fine in /**.
    proc = start('plant_sim', '--params-file', str(shared), *NS)
    try:
        values = get_parameters(ros_context, '/clutch/plant_sim', ['command_timeout'], proc)
    finally:
        code, out = stop(proc)
    assert values == {'command_timeout': 0.02} and code == 0, out[-2000:]


# -- Malformed and missing files: one line, exit 2, every executable ----------

def params_commands(path, tmp_path):
    """Each executable given the params file ``path`` the way it takes one."""
    ros = ['--ros-args', '--params-file', str(path)]
    return {
        **{exe: command(exe, *ros, tmp_path=tmp_path) for exe in NODE_BLOCK_TYPOS},
        'engage': command('engage', '--reset', '--timeout', '1', *ros),
        'demo': command('demo', '--params-file', str(path), '--out', str(tmp_path / 'demo')),
        'design': command('design', '--params', str(path)),
        'identify': command('identify', str(tmp_path / 'no_bag'), '--params', str(path)),
    }


@pytest.mark.parametrize('case', ['missing', 'malformed', 'structure'])
def test_a_bad_params_file_is_one_line_and_exit_2_everywhere(tmp_path, case):
    path = tmp_path / f'{case}.yaml'
    if case == 'malformed':
        path.write_text('/**:\n  ros__parameters:\n    model: {motor: [1, 2\n')
        expected = f'{path}:4:1: malformed YAML'
    elif case == 'structure':
        path.write_text('/**:\n  ros__parameters:\n    model:\n      motor: [1, "x"]\n')
        expected = f'{path}:4: `model.motor` in block `/**`: a parameter list holds one type'
    else:
        expected = f'{path}: cannot read the params file: No such file or directory'
    commands = params_commands(path, tmp_path)
    for exe, result in zip(commands, run_all(list(commands.values()))):
        assert_one_error_line(result, exe, expected)


def test_what_rcl_refuses_itself_is_one_line_too():
    bad_rule, unknown = run_all([
        command('plant_sim', '--ros-args', '-p', 'a:=[1, x'),
        command('controller', '--ros-args', '--no-such-option')])
    assert_one_error_line(bad_rule, 'plant_sim', '-p a:=[1, x', 'Sequence should be of same type')
    assert_one_error_line(unknown, 'controller', 'unknown ROS arguments: --no-such-option')


def test_design_identify_and_demo_report_a_typo_in_the_one_format(tmp_path):
    shared = with_text(tmp_path / 'typo.yaml', 'friction_coefficient: 0.38',
                       'friction_coeficient: 0.38')
    line = line_of(shared, 'friction_coeficient')
    block = insert_in_block(tmp_path / 'block.yaml', 'controller', 'controller.stale_timout',
                            0.01)
    results = run_all([command('design', '--params', str(shared)),
                       command('identify', str(tmp_path / 'no_bag'), '--params', str(shared)),
                       command('demo', '--params-file', str(shared), '--out', str(tmp_path)),
                       command('demo', '--params-file', str(block), '--out', str(tmp_path))])
    for prog, result in zip(('design', 'identify', 'demo'), results):
        reader = 'node /clutch/plant_sim' if prog == 'demo' else prog
        assert_one_error_line(result, prog, f'{shared}:{line}: unknown parameter '
                              f'`model.clutch.friction_coeficient` in block `/**` read by '
                              f'{reader}; did you mean `model.clutch.friction_coefficient`?')
    assert_one_error_line(results[3], 'demo', 'node /clutch/controller',
                          'did you mean `controller.stale_timeout`?')


# -- Overrides of node-block parameters: what works, what is refused ----------

def start(exe, *ros_args, extra=()):
    cmd = command(exe, *extra, '--ros-args', *ros_args)
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=dict(os.environ), start_new_session=True)


def stop(proc):
    """SIGTERM the process group; return (exit code, output)."""
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)
    try:
        out, _ = proc.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, _ = proc.communicate(timeout=5)
    return proc.returncode, out


def wait_for_output(proc, text, seconds):
    """Read the process output until ``text`` shows up (None: for ``seconds``); return it."""
    import selectors
    seen = ''
    selector = selectors.DefaultSelector()
    selector.register(proc.stdout, selectors.EVENT_READ)
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline and proc.poll() is None:
        if selector.select(timeout=0.1):
            line = proc.stdout.readline()
            seen += line
            if text is not None and text in line:
                break
    selector.close()
    return seen


def get_parameters(context, fqn, names, proc, timeout=60.0):
    """Ask the node ``fqn`` for ``names`` through its get_parameters service."""
    node = rclpy.create_node('strict_config_probe', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        client = node.create_client(GetParameters, f'{fqn}/get_parameters')
        deadline = time.monotonic() + timeout
        while not client.wait_for_service(timeout_sec=0.2):
            assert proc.poll() is None, proc.communicate()[0][-3000:]
            assert time.monotonic() < deadline, f'{fqn}/get_parameters never appeared'
        future = client.call_async(GetParameters.Request(names=list(names)))
        while not future.done() and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        assert future.done(), f'{fqn}/get_parameters did not answer'
        return {name: parameter_value_to_python(value)
                for name, value in zip(names, future.result().values)}
    finally:
        executor.shutdown()
        node.destroy_node()


@pytest.mark.timeout(180)
def test_a_second_params_file_overrides_a_node_block_and_plain_p_a_shared_value(
        ros_context, tmp_path):
    """The README's forms for bringup: a later file with the same block or the node's name."""
    same_block = tmp_path / 'same_block.yaml'
    same_block.write_text('/**/supervisor:\n  ros__parameters:\n    supervisor:\n'
                          '      sensor_timeout: 0.5\n')
    full_name = tmp_path / 'full_name.yaml'
    full_name.write_text('/clutch/supervisor:\n  ros__parameters:\n'
                         '    supervisor.tracking_fault_time: 0.7\n')
    proc = start('bringup', '--params-file', str(CONFIG), '--params-file', str(same_block),
                 '--params-file', str(full_name), '-p', 'model.clutch.friction_coefficient:=0.4')
    try:
        values = get_parameters(ros_context, '/clutch/supervisor', [
            'supervisor.sensor_timeout', 'supervisor.tracking_fault_time',
            'model.clutch.friction_coefficient', 'supervisor.open_torque'], proc)
    finally:
        code, out = stop(proc)
    assert values == {'supervisor.sensor_timeout': 0.5, 'supervisor.tracking_fault_time': 0.7,
                      'model.clutch.friction_coefficient': 0.4,
                      'supervisor.open_torque': 1.0}, out[-2000:]
    assert code == 0, out[-2000:]


@pytest.mark.timeout(120)
def test_a_node_prefixed_p_overrides_a_node_block_in_the_root_namespace(ros_context):
    proc = start('supervisor', '--params-file', str(CONFIG),
                 '-p', 'supervisor:supervisor.sensor_timeout:=0.5')
    try:
        values = get_parameters(ros_context, '/supervisor', ['supervisor.sensor_timeout'], proc)
    finally:
        code, out = stop(proc)
    assert values == {'supervisor.sensor_timeout': 0.5}, out[-2000:]
    assert code == 0, out[-2000:]


def test_overrides_that_would_be_ignored_are_refused(tmp_path):
    cfg = ['--params-file', str(CONFIG)]
    plain, bridge, prefixed, early = run_all([
        command('bringup', '--ros-args', *cfg, '-p', 'supervisor.sensor_timeout:=0.5'),
        command('can_bridge', '--ros-args', *cfg, '-p', 'can.interface:=socketcan', *NS),
        command('supervisor', '--ros-args', *cfg, '-p',
                'supervisor:supervisor.sensor_timeout:=0.5', *NS),
        command('plant_sim', '--ros-args', '-p', 'lockstep:=true', *cfg, *NS)])
    line = line_of(CONFIG, 'sensor_timeout')
    assert_one_error_line(
        plain, 'bringup', '-p supervisor.sensor_timeout:=0.5 is ignored by node '
        '/clutch/supervisor', f'block `/**/supervisor` at {CONFIG}:{line} sets '
        f'supervisor.sensor_timeout = {SENSOR_TIMEOUT!r}', 'second params file',
        '`/**/supervisor: {ros__parameters: {supervisor.sensor_timeout: 0.5}}`')
    assert_one_error_line(bridge, 'can_bridge', '-p can.interface:=socketcan is ignored by '
                          'node /clutch/can_bridge', "can.interface = 'virtual'")
    assert_one_error_line(prefixed, 'supervisor', '-p supervisor:supervisor.sensor_timeout:=0.5 '
                          'does not reach node /clutch/supervisor', 'root namespace')
    assert_one_error_line(early, 'plant_sim', '-p lockstep:=true is ignored by node '
                          '/clutch/plant_sim', 'comes after it on the command line',
                          'put -p after --params-file')


# -- The opt-out --------------------------------------------------------------

@pytest.mark.timeout(120)
def test_strict_parameters_false_warns_and_runs(ros_context, tmp_path):
    shared = with_text(tmp_path / 'shared.yaml', '    strict_parameters: true\n',
                       '    strict_parameters: false\n    other_package.gain: 2.0\n')
    proc = start('plant_sim', '--params-file', str(shared), *NS)
    try:
        seen = wait_for_output(proc, 'other_package.gain', seconds=60.0)
        assert proc.poll() is None, seen
    finally:
        code, out = stop(proc)
    assert code == 0, out[-2000:]
    assert 'WARN' in seen and 'unknown parameter `other_package.gain` in block `/**`' in seen

    proc = start('supervisor', '--params-file', str(CONFIG), '-p',
                 'supervisor.sensor_timeout:=0.5', '-p', 'strict_parameters:=false', *NS)
    try:
        values = get_parameters(ros_context, '/clutch/supervisor',
                                ['supervisor.sensor_timeout', 'strict_parameters'], proc)
    finally:
        code, out = stop(proc)
    assert values == {'supervisor.sensor_timeout': SENSOR_TIMEOUT,
                      'strict_parameters': False}
    assert code == 0, out[-2000:]
    assert '-p supervisor.sensor_timeout:=0.5 is ignored by node /clutch/supervisor' in out


def test_design_with_strict_parameters_false_warns_and_drops_the_key(tmp_path):
    path = with_text(tmp_path / 'typo.yaml', '    strict_parameters: true\n',
                     '    strict_parameters: false\n')
    path.write_text(path.read_text().replace('friction_coefficient: 0.38',
                                             'friction_coefficient: 0.38\n'
                                             '        friction_coeficient: 0.30'))
    result, = run_all([command('design', '--params', str(path), '--json')])
    assert result.returncode == 0, result.stderr
    assert result.stderr.startswith('design: warning: ') and (
        'did you mean `model.clutch.friction_coefficient`?' in result.stderr)
    assert '"mu": 0.38' in result.stdout


# -- In-process: the model of rcl's precedence and the node-level check -------

COMMAND_LINES = [
    ['--params-file', '{config}', '-p', 'lockstep:=true'],
    ['-p', 'lockstep:=true', '--params-file', '{config}'],
    ['--params-file', '{config}', '-p', 'supervisor.sensor_timeout:=0.5'],
    ['--params-file', '{config}', '--params-file', '{later}'],
    ['--params-file', '{later}', '--params-file', '{config}'],
    ['--params-file', '{nested}', '-p', 'supervisor:supervisor.hold_time:=0.3'],
]


@pytest.mark.parametrize('namespace', ['/clutch', '/'])
@pytest.mark.parametrize('line', range(len(COMMAND_LINES)))
def test_effective_entries_agree_with_rclpy(tmp_path, namespace, line):
    later = tmp_path / 'later.yaml'
    later.write_text('/clutch/supervisor:\n  ros__parameters:\n    supervisor.sensor_timeout: '
                     '0.6\n/*/supervisor:\n  ros__parameters:\n    status_rate: 20.0\n')
    nested = tmp_path / 'nested.yaml'
    nested.write_text('clutch:\n  supervisor:\n    ros__parameters:\n      supervisor:\n'
                      '        hold_time: 0.4\n/**:\n  ros__parameters:\n    lockstep: true\n')
    args = [a.format(config=CONFIG, later=later, nested=nested) for a in COMMAND_LINES[line]]
    context = Context()
    rclpy.init(args=['x', '--ros-args', *args], context=context)
    try:
        node = rclpy.create_node('supervisor', namespace=namespace, context=context)
        rclpy_values = {name: p.value for name, p in node._parameter_overrides.items()}
        fqn = node.get_fully_qualified_name()
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
    ours = {name: e.value for name, e in effective_entries(
        ros_argument_entries(['x', '--ros-args', *args]), fqn).items()}
    assert ours == rclpy_values


def test_node_names_match_as_rclpy_matches_them():
    assert node_name_matches('/**', '/clutch/plant_sim')
    assert node_name_matches('/**/controller', '/controller')
    assert node_name_matches('/**/controller', '/a/b/controller')
    assert not node_name_matches('/**/controller', '/clutch/controller2')
    assert node_name_matches('/*/controller', '/clutch/controller')
    assert not node_name_matches('/*/controller', '/a/b/controller')
    assert node_name_matches('controller', '/controller')
    assert not node_name_matches('controller', '/clutch/controller')
    assert node_name_matches('clutch/supervisor', '/clutch/supervisor')


def test_check_entries_tells_own_blocks_from_shared_ones(tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_text('/**:\n  ros__parameters:\n    status_rate: 5.0\n    stauts_rate: 5.0\n'
                    '/**/plant_sim:\n  ros__parameters:\n    status_rate: 5.0\n'
                    '/**/supervisor:\n  ros__parameters:\n    status_rate: 5.0\n')
    entries = ros_argument_entries(['--ros-args', '--params-file', str(path)])
    plant = {spec.name for spec in node_specs('plant_sim')}
    problems = check_entries(entries, '/clutch/plant_sim', plant, package_parameter_names)
    assert problems == [
        f'{path}:4: unknown parameter `stauts_rate` in block `/**` read by node '
        '/clutch/plant_sim; did you mean `status_rate`? (a key of another package? '
        'strict_parameters: false lets it pass)',
        f'{path}:7: unknown parameter `status_rate` in block `/**/plant_sim` read by node '
        '/clutch/plant_sim; no parameter of node /clutch/plant_sim has a similar name']
    supervisor = {spec.name for spec in node_specs('supervisor')}
    assert len(check_entries(entries, '/clutch/supervisor', supervisor,
                             package_parameter_names)) == 1


def test_a_node_names_the_file_and_line_of_a_typo(tmp_path):
    path = insert_in_block(tmp_path / 'typo.yaml', 'supervisor', 'supervisor.hold_tim', 0.2)
    context = Context()
    init_rclpy(['x', '--ros-args', '--params-file', str(path)], context=context)
    try:
        with pytest.raises(UnknownParameterError) as err:
            SupervisorNode(context=context, namespace='/clutch')
    finally:
        rclpy.try_shutdown(context=context)
    assert str(err.value).startswith(f'{path}:{line_of(path, "supervisor.hold_tim")}: '
                                     'unknown parameter `supervisor.hold_tim`')
    assert 'did you mean `supervisor.hold_time`?' in str(err.value)


@pytest.mark.parametrize('node', ['plant_sim', 'controller', 'supervisor', 'can_bridge'])
def test_the_shipped_realtime_overlay_holds_only_declared_parameters(node):
    overlay = Path(__file__).resolve().parent.parent / 'config' / 'realtime.yaml'
    entries = ros_argument_entries(['--ros-args', '--params-file', str(CONFIG),
                                    '--params-file', str(overlay)])
    declared = {spec.name for spec in node_specs(node)}
    assert check_entries(entries, f'/clutch/{node}', declared, package_parameter_names) == []
    effective = effective_entries(entries, f'/clutch/{node}')
    assert effective['realtime.priority'].value == 50      # the overlay wins
