# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
``--help`` of every executable: usage, ROS arguments, params file, parameters; nothing starts.

Each executable runs as ``ros2 run`` runs it, with ``ROS_DOMAIN_ID=not-a-number``:
``rclpy.init`` refuses that domain, so an exit code of 0 proves that the help
was printed without initialising rclpy (and so without a node or a bus). The
node executables are also called in-process with ``rclpy.init``, node creation
and ``can.Bus`` replaced by functions that fail the test.
"""

import importlib
import os
from pathlib import Path
import signal
import subprocess
import time

from ament_index_python.packages import get_package_share_directory
from clutch_actuator.nodes.cli import is_shared, node_specs
import pytest

ROOT = Path(__file__).resolve().parent.parent
pytestmark = pytest.mark.ros

NODE_EXECUTABLES = {
    'plant_sim': ('clutch_actuator.nodes.plant_sim', ['plant_sim']),
    'controller': ('clutch_actuator.nodes.controller', ['controller']),
    'supervisor': ('clutch_actuator.nodes.supervisor', ['supervisor']),
    'can_bridge': ('clutch_actuator.nodes.can_bridge', ['can_bridge']),
    'amplifier_emulator': ('clutch_actuator.nodes.amplifier_emulator', ['amplifier_emulator']),
    'recorder': ('clutch_actuator.nodes.recorder', ['recorder']),
    'live_view': ('clutch_actuator.nodes.live_view', ['live_view']),
    'bringup': ('clutch_actuator.nodes.bringup', ['plant_sim', 'controller', 'supervisor',
                                                  'can_bridge', 'amplifier_emulator',
                                                  'recorder', 'live_view']),
    'identification': ('clutch_actuator.nodes.identification', [
        'identification_driver', 'plant_sim', 'can_bridge', 'amplifier_emulator', 'recorder']),
}
TOOLS = {
    'engage': ('clutch_actuator.tools.engage', 'accepted'),
    'lifecycle': ('clutch_actuator.tools.lifecycle', 'accepted'),
    'demo': ('clutch_actuator.tools.demo', 'none'),
    'design': ('clutch_actuator.tools.design', 'none'),
    'identify': ('clutch_actuator.tools.identify', 'none'),
    'analyze': ('clutch_actuator.tools.analyze', 'ignored'),
    'sweep': ('clutch_actuator.sweep.cli', 'none'),
    'sweep_report': ('clutch_actuator.sweep.report', 'none'),
    'tcu_series': ('clutch_actuator.tcu_series', 'none'),
}
# Tools whose main() takes the arguments without the program name.
ARGV_WITHOUT_PROG = ('design', 'identify', 'sweep', 'sweep_report', 'tcu_series')


def help_of_every_executable():
    """Run ``<exe> --help`` for all executables at once; return exe -> CompletedProcess."""
    env = dict(os.environ, ROS_DOMAIN_ID='not-a-number')
    names = list(NODE_EXECUTABLES) + list(TOOLS)
    procs = {name: subprocess.Popen(
        [str(ROOT / 'scripts' / 'ros2'), 'run', 'clutch_actuator', name, '--help'],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
        start_new_session=True) for name in names}
    results, deadline = {}, time.monotonic() + 90.0
    for name, proc in procs.items():
        try:
            out, err = proc.communicate(timeout=max(1.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            out, err = proc.communicate(timeout=10)
        results[name] = subprocess.CompletedProcess(proc.args, proc.returncode, out, err)
    return results


@pytest.fixture(scope='module')
def helps():
    return help_of_every_executable()


def spec_line(text, spec, node):
    """Return the help line of ``spec`` in the block of ``node`` (or /**) and its description."""
    shared = is_shared(spec.name)
    block = 'block /** (read by every node' if shared else f'block /**/{node} (read by'
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(block))
    end = next((i for i in range(start + 1, len(lines)) if lines[i].startswith('block ')),
               len(lines))
    head = f'  {spec.name} = '
    for i, line in enumerate(lines[:end]):
        if i < start:
            continue
        if line.startswith(head):
            below = []
            for more in lines[i + 1:]:
                if not more.startswith(' ' * 6):
                    break
                below.append(more.strip())
            return line, ' '.join(below)
    raise AssertionError(f'{spec.name} is not listed')


@pytest.mark.timeout(120)
@pytest.mark.parametrize('exe', list(NODE_EXECUTABLES))
def test_node_help_lists_ros_arguments_the_params_file_and_every_parameter(helps, exe):
    result = helps[exe]
    assert result.returncode == 0, result.stderr
    assert result.stderr == ''
    text = result.stdout
    assert text.startswith(f'usage: {exe} ')
    for words in ('--ros-args', '--params-file FILE', '-p NAME:=VALUE', '-r __ns:=/NS',
                  'second --params-file', 'strict_parameters: false'):
        assert words in text, words
    share = Path(get_package_share_directory('clutch_actuator'))
    assert f'Packaged params file (the defaults below): {share}/config/clutch_actuator.yaml' \
        in text
    for node in NODE_EXECUTABLES[exe][1]:
        assert f'block /**/{node} (read by {node} only):' in text
        for spec in node_specs(node):
            line, description = spec_line(text, spec, node)
            facts = line.split('  [', 1)[1]
            assert facts.startswith(spec.unit or '-'), (line, spec.unit)
            if spec.range is not None:
                assert f'{spec.range[0]} to {spec.range[1]}' in facts, line
            assert ('read-only' in facts) == spec.read_only, line
            assert ' '.join(spec.description.split()[:4]) in description, (line, description)
    assert 'block /** (read by every node' in text


@pytest.mark.timeout(120)
@pytest.mark.parametrize('exe', list(TOOLS))
def test_tool_help_says_which_ros_arguments_and_params_file_it_takes(helps, exe):
    result = helps[exe]
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith(f'usage: {exe} ')
    text = ' '.join(result.stdout.split())
    expected = {'accepted': 'ROS arguments (after --ros-args): -r __ns:=/NS',
                'none': 'ROS arguments: none', 'ignored': 'are accepted and ignored'}
    assert expected[TOOLS[exe][1]] in text
    share = Path(get_package_share_directory('clutch_actuator'))
    assert f'{share}/config/clutch_actuator.yaml' in text
    if exe in ('demo', 'design', 'identify', 'sweep', 'tcu_series'):
        option = '--params-file' if exe in ('demo', 'sweep', 'tcu_series') else '--params'
        assert f'Params file: {option} FILE (default: the packaged' in text


@pytest.mark.parametrize('exe', list(NODE_EXECUTABLES) + list(TOOLS))
def test_help_initialises_no_rclpy_creates_no_node_and_opens_no_bus(monkeypatch, capsys, exe):
    import can
    import rclpy
    import rclpy.node

    def forbidden(*args, **kwargs):
        raise AssertionError(f'{exe} --help started something')
    monkeypatch.setattr(rclpy, 'init', forbidden)
    monkeypatch.setattr(rclpy.node.Node, '__init__', forbidden)
    monkeypatch.setattr(can, 'Bus', forbidden)
    module = (NODE_EXECUTABLES.get(exe) or TOOLS[exe])[0]
    main = importlib.import_module(module).main
    argv = ['--help'] if exe in ARGV_WITHOUT_PROG else [exe, '--help']
    try:
        code = main(argv)
    except SystemExit as exit_:
        code = exit_.code
    assert code in (0, None)
    assert capsys.readouterr().out.startswith(f'usage: {exe} ')


def test_a_stray_argument_outside_ros_args_is_refused():
    result = subprocess.run([str(ROOT / 'scripts' / 'ros2'), 'run', 'clutch_actuator',
                             'controller', '-p', 'rate:=500.0'], capture_output=True, text=True,
                            timeout=60, env=dict(os.environ, ROS_DOMAIN_ID='not-a-number'))
    assert result.returncode == 2
    assert 'controller: error: unrecognized arguments: -p rate:=500.0' in result.stderr


@pytest.mark.parametrize('exe', list(NODE_EXECUTABLES) + list(TOOLS))
def test_an_abbreviated_option_is_a_usage_error_not_another_option(monkeypatch, capsys, exe):
    # Found by hand: `engage --status` was taken as --status-timeout ("expected one
    # argument"); every executable refuses abbreviations, so a typo names itself.
    import rclpy
    monkeypatch.setattr(rclpy, 'init', lambda *a, **k: pytest.fail(f'{exe} started rclpy'))
    module = (NODE_EXECUTABLES.get(exe) or TOOLS[exe])[0]
    main = importlib.import_module(module).main
    required = {'engage': ['--reset'], 'analyze': ['some.bag'],
                'lifecycle': ['nodes'], 'sweep_report': ['out/sweep']}.get(exe, [])
    argv = [*required, '--hel'] if exe in ARGV_WITHOUT_PROG else [exe, *required, '--hel']
    try:
        code = main(argv)
    except SystemExit as exit_:
        code = exit_.code
    assert code == 2
    assert 'unrecognized arguments: --hel' in capsys.readouterr().err
