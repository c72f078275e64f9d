# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
launch/clutch_actuator.launch.xml names only what exists, and starts what bringup composes.

ROS 2 launch is not installable here, so the file is read with xml.etree and
its substitutions are evaluated by the small subset below (``$(var)``,
``$(find-pkg-share)``, ``$(equals)``, ``$(not-equals)``, ``$(and)``,
``$(or)``, ``$(not)``), with the rules of Jazzy's launch: an ``if`` takes
true/false/1/0, untyped parameter values are read as YAML, and the
parameters a ``<node>`` with name and namespace gets from ``<param name=...>``
go into a params file keyed by its full name, after the ``from`` files.
"""

import os
from pathlib import Path
import re
import runpy
import xml.etree.ElementTree as ET

from ament_index_python.packages import get_package_prefix, get_package_share_directory
import pytest
import rclpy
import yaml

ROOT = Path(__file__).resolve().parent.parent
LAUNCH = ROOT / 'launch' / 'clutch_actuator.launch.xml'
PACKAGE = 'clutch_actuator'
SUBSTITUTIONS = {'var', 'find-pkg-share', 'equals', 'not-equals', 'and', 'or', 'not'}
pytestmark = pytest.mark.ros


# -- the substitution subset ----------------------------------------------------------

def parse(text):
    """Split an attribute into text and ``(name, [argument parts])`` substitutions."""
    parts, end = _template(text, 0, ())
    if end != len(text):
        raise ValueError(f'{text!r}: unexpected {text[end]!r} at {end}')
    return parts


def _template(text, i, stop):
    parts, plain = [], ''
    while i < len(text):
        if text.startswith('$(', i):
            if plain:
                parts.append(plain)
                plain = ''
            call, i = _call(text, i + 2)
            parts.append(call)
            continue
        if text[i] in stop:
            break
        plain += text[i]
        i += 1
    if plain:
        parts.append(plain)
    return parts, i


def _call(text, i):
    match = re.match(r'[A-Za-z][\w-]*', text[i:])
    if match is None:
        raise ValueError(f'{text!r}: no substitution name at {i}')
    name, i, args = match.group(0), i + len(match.group(0)), []
    if name not in SUBSTITUTIONS:
        raise ValueError(f'{text!r}: substitution $({name}) is not one this test knows')
    while i < len(text) and text[i] == ' ':
        if text[i + 1] == "'":
            arg, i = _template(text, i + 2, ("'",))
            if text[i:i + 1] != "'":
                raise ValueError(f'{text!r}: unterminated quote')
            i += 1
        else:
            arg, i = _template(text, i + 1, (' ', ')'))
        args.append(arg)
    if text[i:i + 1] != ')':
        raise ValueError(f'{text!r}: $({name} ...) is not closed')
    return (name, args), i + 1


def variables(parts):
    """Yield the names every ``$(var ...)`` in ``parts`` refers to."""
    for part in parts:
        if isinstance(part, tuple):
            name, args = part
            if name == 'var':
                yield ''.join(p for p in args[0] if isinstance(p, str))
            for arg in args:
                yield from variables(arg)


def _truth(value, where):
    if value.lower() in ('true', '1'):
        return True
    if value.lower() in ('false', '0'):
        return False
    raise ValueError(f'{where}: {value!r} is not true, false, 1 or 0')


def evaluate(parts, env):
    out = []
    for part in parts:
        if isinstance(part, str):
            out.append(part)
            continue
        name, args = part
        values = [evaluate(arg, env) for arg in args]
        if name == 'var':
            if values[0] not in env:
                raise KeyError(f'$(var {values[0]}) is not declared before its use')
            out.append(env[values[0]])
        elif name == 'find-pkg-share':
            out.append(get_package_share_directory(values[0]))
        elif name in ('equals', 'not-equals'):
            left, right = values
            if all(v.lower() in ('true', 'false', '1', '0') for v in values):
                same = _truth(left, name) == _truth(right, name)
            else:
                same = left == right
            out.append(str(same == (name == 'equals')).lower())
        elif name in ('and', 'or'):
            a, b = (_truth(v, name) for v in values)
            out.append(str(a and b if name == 'and' else a or b).lower())
        else:
            out.append(str(not _truth(values[0], name)).lower())
    return ''.join(out)


def text_of(element, attribute, env):
    return evaluate(parse(element.get(attribute)), env)


# -- the launch file as launch would start it --------------------------------------------

def declared_arguments():
    return {a.get('name'): a for a in ET.parse(LAUNCH).getroot().iter('arg')}


def describe(**given):
    """
    Evaluate the launch file with ``name:=value`` arguments ``given``.

    :return: list of actions: ``{'kind': 'node', 'exec', 'name', 'namespace', 'args',
        'files', 'params'}``, ``{'kind': 'log', 'message'}``, ``{'kind': 'shutdown'}``
    """
    root = ET.parse(LAUNCH).getroot()
    assert root.tag == 'launch'
    unknown = set(given) - set(declared_arguments())
    if unknown:
        raise ValueError(f'not launch arguments: {sorted(unknown)}')
    actions = []
    _walk(root, {}, {k: str(v).lower() if isinstance(v, bool) else str(v)
                     for k, v in given.items()}, actions)
    return actions


def _condition(element, env):
    for attribute, wanted in (('if', True), ('unless', False)):
        if element.get(attribute) is not None and \
                _truth(text_of(element, attribute, env), attribute) != wanted:
            return False
    return True


def _walk(parent, env, given, actions):
    for element in parent:
        if not _condition(element, env):
            continue
        if element.tag == 'arg':
            name = element.get('name')
            choices = [c.get('value') for c in element.findall('choice')]
            value = given[name] if name in given else text_of(element, 'default', env)
            if choices and value not in choices:
                raise ValueError(f'argument {name} = {value!r}: expected one of {choices}')
            env[name] = value
        elif element.tag == 'let':
            env[element.get('name')] = text_of(element, 'value', env)
        elif element.tag == 'group':
            _walk(element, dict(env), given, actions)
        elif element.tag == 'node':
            actions.append(_node(element, env))
        elif element.tag == 'log':
            actions.append({'kind': 'log', 'message': text_of(element, 'message', env)})
        elif element.tag == 'shutdown':
            actions.append({'kind': 'shutdown', 'reason': text_of(element, 'reason', env)})
        else:
            raise ValueError(f'<{element.tag}> is not an action this test knows')


def _node(element, env):
    files, params = [], {}
    for param in element.findall('param'):
        if param.get('from') is not None:
            files.append(text_of(param, 'from', env))
            continue
        value = text_of(param, 'value', env)
        if param.get('type') is None:
            value = yaml.safe_load(value if value else "''")     # as launch_ros does
        elif param.get('type') != 'str':
            raise ValueError(f'param type {param.get("type")!r} is not one this test knows')
        params[text_of(param, 'name', env)] = value
    args = text_of(element, 'args', env).split() if element.get('args') else []
    return {'kind': 'node', 'pkg': element.get('pkg'), 'exec': element.get('exec'),
            'name': element.get('name'), 'namespace': text_of(element, 'namespace', env),
            'args': args, 'files': files, 'params': params}


def nodes(actions):
    return {a['name']: a for a in actions if a['kind'] == 'node'}


@pytest.fixture(scope='module')
def setup_kwargs():
    """Return what setup.py passes to setuptools.setup, and its EXECUTABLES."""
    import setuptools
    captured = {}
    original = setuptools.setup
    setuptools.setup = captured.update
    cwd = os.getcwd()
    try:
        os.chdir(ROOT)      # setup.py globs relative paths
        scope = runpy.run_path(str(ROOT / 'setup.py'))
    finally:
        os.chdir(cwd)
        setuptools.setup = original
    return captured, scope['EXECUTABLES']


# -- the tests -------------------------------------------------------------------------

def test_the_launch_file_is_installed_to_share(setup_kwargs):
    kwargs, _ = setup_kwargs
    data = dict(kwargs['data_files'])
    assert 'launch/clutch_actuator.launch.xml' in data['share/clutch_actuator/launch']
    installed = Path(get_package_share_directory(PACKAGE)) / 'launch' / LAUNCH.name
    assert installed.is_file(), f'{installed} missing: run make setup'
    assert installed.read_text() == LAUNCH.read_text(), 'installed copy is stale: make setup'


def test_every_node_is_an_installed_executable_of_this_package(setup_kwargs):
    _, executables = setup_kwargs
    elements = list(ET.parse(LAUNCH).getroot().iter('node'))
    assert {e.get('exec') for e in elements} == {
        'plant_sim', 'can_bridge', 'amplifier_emulator', 'controller', 'supervisor', 'recorder',
        'can_hub'}
    lib = Path(get_package_prefix(PACKAGE)) / 'lib' / PACKAGE
    for element in elements:
        assert element.get('pkg') == PACKAGE
        assert element.get('exec') in executables, element.get('exec')
        assert (lib / element.get('exec')).is_file()
        assert element.get('name') and element.get('namespace') == '$(var namespace)'


def _declared_parameters(target):
    """Return the parameter names the node module behind a console script declares."""
    from clutch_actuator.nodes.parameters import model_param_specs, ParamSpec
    module = __import__(target.split(':')[0], fromlist=['main'])
    names = {'use_sim_time'}
    if hasattr(module, 'parameter_specs'):
        names.update(s.name for s in module.parameter_specs())
    for value in vars(module).values():
        if isinstance(value, (list, tuple)) and value and \
                all(isinstance(s, ParamSpec) for s in value):
            names.update(s.name for s in value)
    if target.startswith('clutch_actuator.nodes.recorder'):
        names.add('topics')
    else:
        names.update(s.name for s in model_param_specs())
    return names


def test_every_parameter_the_file_sets_is_declared_by_that_node(setup_kwargs):
    _, executables = setup_kwargs
    for element in ET.parse(LAUNCH).getroot().iter('node'):
        declared = _declared_parameters(executables[element.get('exec')])
        for param in element.findall('param'):
            name = param.get('name')
            assert name is None or name in declared, f'{element.get("exec")}: {name}'
            assert (name is None) != (param.get('from') is None)


def test_every_variable_is_declared_before_use_and_every_argument_is_used():
    root = ET.parse(LAUNCH).getroot()
    known, used = set(), set()
    for element in root.iter():
        for attribute, value in element.attrib.items():
            parts = parse(value)       # every attribute parses with the known substitutions
            for name in variables(parts):
                assert name in known, f'<{element.tag} {attribute}>: $(var {name}) undeclared'
                used.add(name)
        if element.tag in ('arg', 'let'):
            known.add(element.get('name'))
    arguments = declared_arguments()
    assert set(arguments) - used == set(), 'arguments nothing uses'
    assert {'namespace', 'params_file', 'backend', 'lockstep'} <= set(arguments)


def test_arguments_are_described_and_their_defaults_are_valid():
    for name, element in declared_arguments().items():
        assert element.get('description'), f'argument {name} has no description'
        assert element.get('default') is not None, f'argument {name} has no default'
        choices = [c.get('value') for c in element.findall('choice')]
        if choices:
            assert element.get('default') in choices, name
    assert [c.get('value') for c in declared_arguments()['backend'].findall('choice')] == [
        'sim', 'can']


def test_the_files_it_names_exist_in_the_installed_share():
    actions = describe(backend='can', emulator=True)
    share = Path(get_package_share_directory(PACKAGE))
    bridge = nodes(actions)['can_bridge']
    params = str(share / 'config' / 'clutch_actuator.yaml')
    assert bridge['files'] == [params, str(share / 'config' / 'launched_together.yaml'), params]
    assert Path(bridge['params']['dbc_file']) == share / 'config' / 'clutch_actuator.dbc'
    for action in nodes(actions).values():
        for path in action['files']:
            assert Path(path).is_file(), path
            assert (ROOT / 'config' / Path(path).name).is_file()
    assert Path(bridge['params']['dbc_file']).is_file()


def test_the_default_graph_is_the_one_bringup_composes(ros_context):
    from clutch_actuator.nodes.bringup import build_graph
    built = build_graph(ros_context)
    try:
        expected = {(n.get_name(), n.get_namespace()) for n in built}
    finally:
        for node in built:
            node.destroy_node()
    launched = nodes(describe())
    assert {(a['name'], a['namespace']) for a in launched.values()} == expected
    assert all(a['exec'] == a['name'] for a in launched.values())


def test_backend_can_is_the_bridge_and_with_emulator_what_bringup_composes(ros_context):
    from clutch_actuator.nodes.bringup import build_graph
    built = build_graph(ros_context, backend='can')
    try:
        expected = {n.get_name() for n in built}
    finally:
        for node in built:
            node.destroy_node()
    assert set(nodes(describe(backend='can', emulator=True))) == expected
    rig = nodes(describe(backend='can'))
    assert set(rig) == expected - {'amplifier_emulator'}
    assert rig['can_bridge']['params']['can.interface'] == 'socketcan'
    assert rig['can_bridge']['params']['can.channel'] == 'can0'
    bench = nodes(describe(backend='can', emulator=True, can_channel='vcan0'))
    for name in ('can_bridge', 'amplifier_emulator'):
        assert bench[name]['params']['can.channel'] == 'vcan0'


def test_the_in_process_virtual_bus_is_refused_with_a_reason():
    actions = describe(backend='can', can_interface='virtual')
    assert nodes(actions) == {}
    assert [a['kind'] for a in actions] == ['log', 'shutdown']
    assert 'bringup --backend can' in actions[0]['message']
    assert 'vcan0' in actions[0]['message']
    # The sim backend does not care which CAN interface is named.
    assert set(nodes(describe(can_interface='virtual'))) == {
        'plant_sim', 'controller', 'supervisor'}


def test_lockstep_namespace_and_params_file_reach_every_node(tmp_path):
    other = tmp_path / 'mine.yaml'
    launched = nodes(describe(lockstep=True, namespace='/rig', params_file=str(other),
                              record=True))
    assert set(launched) == {'plant_sim', 'controller', 'supervisor', 'recorder'}
    for name, action in launched.items():
        assert action['namespace'] == '/rig'
        assert action['files'] == [str(other)] * 2
        if name == 'recorder':
            assert action['params'] == {'use_sim_time': True}
            assert action['args'] == ['--namespace', '/rig']
        else:
            assert action['params']['lockstep'] is True
    assert all(a['params'].get('lockstep') is False for a in nodes(describe()).values())


def test_record_starts_one_recorder_with_or_without_a_bag_folder():
    assert 'recorder' not in nodes(describe())
    default = [a for a in describe(record=True) if a.get('exec') == 'recorder']
    assert [a['args'] for a in default] == [['--namespace', '/clutch']]
    named = [a for a in describe(record=True, bag='out/bags/run1') if a.get('exec') == 'recorder']
    assert [a['args'] for a in named] == [['--namespace', '/clutch', '--out', 'out/bags/run1']]


def test_a_value_outside_the_choices_is_refused():
    with pytest.raises(ValueError, match=r"argument backend = 'foo': expected one of"):
        describe(backend='foo')
    with pytest.raises(ValueError, match='not launch arguments'):
        describe(backend_type='sim')


def test_what_the_launch_file_sets_wins_over_the_params_files(ros_context, tmp_path):
    """Arguments, then overrides_file, win over the params file's node blocks."""
    rig = tmp_path / 'rig.yaml'
    rig.write_text(yaml.safe_dump({'/**/can_bridge': {'ros__parameters': {
        'receive_timeout': 0.2, 'can.channel': 'vcan7', 'realtime': {'priority': 70}}}}))
    bridge = nodes(describe(backend='can', lockstep=True, overrides_file=str(rig)))['can_bridge']
    own = tmp_path / 'launch_params.yaml'
    full_name = f'{bridge["namespace"]}/{bridge["name"]}'
    own.write_text(yaml.safe_dump({full_name: {'ros__parameters': bridge['params']}}))
    cli = ['--ros-args', '-r', f'__node:={bridge["name"]}', '-r',
           f'__ns:={bridge["namespace"]}']
    for path in bridge['files'] + [str(own)]:
        cli += ['--params-file', path]
    node = rclpy.create_node('launched', context=ros_context, cli_args=cli)
    try:
        overrides = {k: p.value for k, p in node._parameter_overrides.items()}
    finally:
        node.destroy_node()
    assert overrides['can.interface'] == 'socketcan'       # the file's block says 'virtual'
    assert overrides['can.channel'] == 'can0'              # the file's block says 'clutch'
    assert overrides['lockstep'] is True                   # the file's /** says false
    assert overrides['receive_timeout'] == pytest.approx(0.2)    # overrides_file
    assert overrides['realtime.priority'] == 70
    assert overrides['restart_backoff'] == pytest.approx(0.5)    # the rest of the block stays


# -- CAN across processes: socketcand, the hub -------------------------------------------

def test_socketcand_with_the_emulator_starts_a_hub_between_them():
    launched = nodes(describe(backend='can', can_interface='socketcand', emulator=True))
    assert set(launched) == {'can_hub', 'amplifier_emulator', 'can_bridge', 'controller',
                             'supervisor'}
    hub = launched['can_hub']
    assert hub['exec'] == 'can_hub' and hub['files'] == [] and hub['params'] == {}
    assert hub['args'] == ['--host', '127.0.0.1', '--port', '29536', '--channels', 'can0']
    for name in ('can_bridge', 'amplifier_emulator'):
        params = launched[name]['params']
        assert params['can.interface'] == 'socketcand' and params['can.channel'] == 'can0'
        assert params['can.host'] == '127.0.0.1' and params['can.port'] == 29536
        assert launched[name]['files'][1].endswith('/config/launched_together.yaml')
    # another port reaches the hub and both nodes
    other = nodes(describe(backend='can', can_interface='socketcand', emulator=True,
                           can_port=29999))
    assert other['can_hub']['args'][3] == '29999'
    assert {other[n]['params']['can.port'] for n in ('can_bridge', 'amplifier_emulator')} == \
        {29999}


def test_hub_auto_starts_none_for_a_rig_and_hub_true_or_false_decide():
    def hub_of(**given):
        given = {'backend': 'can', 'can_interface': 'socketcand', **given}
        return 'can_hub' in nodes(describe(**given))
    assert not hub_of()                         # a rig's daemon at can_host
    assert not hub_of(emulator=True, hub='false')     # a hub of one's own runs already
    assert hub_of(hub='true')                   # a device in another process connects to it
    assert not hub_of(emulator=True, can_interface='socketcan')
    rig = nodes(describe(backend='can', can_interface='socketcand', can_host='192.168.1.20'))
    assert rig['can_bridge']['params']['can.host'] == '192.168.1.20'
    params = str(Path(get_package_share_directory(PACKAGE)) / 'config' /
                 'clutch_actuator.yaml')
    assert rig['can_bridge']['files'] == [params] * 3     # nothing started beside: no waits


@pytest.mark.parametrize('given', [{}, {'backend': 'can'}, {'backend': 'can', 'emulator': True}])
def test_hub_true_without_socketcand_is_refused_with_a_reason(given):
    actions = describe(hub='true', **given)
    assert nodes(actions) == {}
    assert [a['kind'] for a in actions] == ['log', 'shutdown']
    assert 'can_interface:=socketcand' in actions[0]['message']


def test_launched_together_holds_only_declared_parameters_and_overrides_file_wins(tmp_path):
    from clutch_actuator.core.config import check_entries, effective_entries, \
        ros_argument_entries
    from clutch_actuator.nodes.cli import node_specs, package_parameter_names
    config = ROOT / 'config'
    rig = tmp_path / 'rig.yaml'
    rig.write_text(yaml.safe_dump({'/**/can_bridge': {'ros__parameters': {
        'first_sample_timeout': 2.0}}}))
    bridge = nodes(describe(backend='can', can_interface='socketcand', emulator=True,
                            overrides_file=str(rig)))['can_bridge']
    assert [Path(f).name for f in bridge['files']] == [
        'clutch_actuator.yaml', 'launched_together.yaml', 'rig.yaml']
    cli = ['--ros-args', '--params-file', str(config / 'clutch_actuator.yaml'),
           '--params-file', str(config / 'launched_together.yaml')]
    entries = ros_argument_entries(cli)
    for node in ('can_bridge', 'amplifier_emulator'):
        declared = {spec.name for spec in node_specs(node)}
        assert check_entries(entries, f'/clutch/{node}', declared,
                             package_parameter_names) == []
        assert effective_entries(entries, f'/clutch/{node}')['can.connect_wait'].value > 0
    effective = effective_entries(ros_argument_entries(cli + ['--params-file', str(rig)]),
                                  '/clutch/can_bridge')
    assert effective['first_sample_timeout'].value == 2.0


def test_the_hub_runs_with_the_arguments_launch_gives_it():
    """launch_ros appends --ros-args -r __node:=... -r __ns:=... to a <node>'s arguments."""
    import signal
    import subprocess
    hub = nodes(describe(backend='can', can_interface='socketcand', emulator=True,
                         can_port='0'))['can_hub']
    exe = Path(get_package_prefix(PACKAGE)) / 'lib' / PACKAGE / hub['exec']
    cmd = [str(exe), *hub['args'], '--ros-args', '-r', f'__node:={hub["name"]}', '-r',
           f'__ns:={hub["namespace"]}']
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)
    try:
        line = proc.stdout.readline()
        assert re.match(r'can_hub: listening on 127\.0\.0\.1:\d+, channels can0$', line), line
        proc.send_signal(signal.SIGINT)         # what launch sends at its end
        assert proc.wait(timeout=20) == 0
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)
