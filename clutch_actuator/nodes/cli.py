# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
What every executable shares on its command line: ``--help`` and the strict parameter checks.

``--help`` of a node executable lists the ROS arguments, where the packaged
params file is, and every parameter of the node (from the ``parameter_specs()``
of its module: default, unit, range, read-only, description), grouped by the
params-file block that holds it. It is printed before anything of ROS starts:
no ``rclpy.init``, no node, no CAN bus. This module imports no rclpy at import
time, so the ROS-free tools (``design``) use its texts too.

The node modules are listed once, in :data:`NODE_MODULES`; the names any of
them declares (:func:`package_parameter_names`) decide which keys of a shared
block (``/**``) a node may leave to the others.
"""

import argparse
import functools
import importlib
import sys
import textwrap

from clutch_actuator.core.config import (
    check_entries, default_config_path, ros_argument_entries, STRICT_PARAMETER, strict_value,
    UnknownParameterError)
from clutch_actuator.core.errors import ConfigError

#: Node name -> module with ``parameter_specs()``, for every node of the package.
NODE_MODULES = {
    'plant_sim': 'clutch_actuator.nodes.plant_sim',
    'controller': 'clutch_actuator.nodes.controller',
    'supervisor': 'clutch_actuator.nodes.supervisor',
    'can_bridge': 'clutch_actuator.nodes.can_bridge',
    'amplifier_emulator': 'clutch_actuator.nodes.amplifier_emulator',
    'recorder': 'clutch_actuator.nodes.recorder',
    'live_view': 'clutch_actuator.nodes.live_view',
    'identification_driver': 'clutch_actuator.nodes.identification',
}

#: Parameters that sit in the ``/**`` block of the params file (with ``model.*``).
SHARED_NAMES = ('lockstep', STRICT_PARAMETER)

WIDTH = 99


def node_specs(node_name):
    """
    Return the ParamSpecs a node of the package declares, ``strict_parameters`` included.

    :param node_name: a key of :data:`NODE_MODULES`
    """
    from clutch_actuator.nodes.parameters import with_strict_spec
    module = importlib.import_module(NODE_MODULES[node_name])
    return with_strict_spec(module.parameter_specs())


@functools.lru_cache(maxsize=1)
def package_parameter_names():
    """Return every parameter name some node of the package declares (imports them all)."""
    return frozenset(spec.name for name in NODE_MODULES for spec in node_specs(name))


def is_shared(name):
    """Return True for a parameter kept in the ``/**`` block (read by every node)."""
    return name in SHARED_NAMES or name.startswith('model.')


def non_ros_args(argv):
    """
    Return the arguments outside ``--ros-args ... [--]``, as rcl splits them.

    :param argv: command line, program name first
    """
    out, in_ros = [], False
    for arg in argv:
        if arg == '--ros-args':
            in_ros = True
        elif arg == '--' and in_ros:
            in_ros = False
        elif not in_ros:
            out.append(arg)
    return out


# -- Help texts --------------------------------------------------------------

def _value_text(value):
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(_value_text(v) for v in value) + ']'
    return repr(value)


def format_spec(spec, descriptions=None):
    """
    Return the help lines of one parameter: ``name = default [unit, range, read-only]``.

    :param spec: a ParamSpec
    :param descriptions: list of (node, description) when nodes describe it differently
    """
    facts = [spec.unit or '-']
    if spec.range is not None:
        each = 'each ' if spec.kind == 'double_array' else ''
        facts.append(f'{each}{spec.range[0]} to {spec.range[1]}')
    if spec.read_only:
        facts.append('read-only')
    lines = [f'  {spec.name} = {_value_text(spec.default)}  [{", ".join(facts)}]']
    for node, text in descriptions or [(None, spec.description)]:
        text = f'{node}: {text}' if node else text
        lines.extend(textwrap.wrap(text, WIDTH, initial_indent=' ' * 6,
                                   subsequent_indent=' ' * 6))
    return lines


def parameters_text(node_names):
    """
    Return the parameters of ``node_names``: each node's own block, then ``/**`` once.

    :param node_names: keys of :data:`NODE_MODULES`
    """
    lines = ['Parameters (name = default  [unit, range, read-only]), by params-file block:']
    shared = {}
    for node in node_names:
        specs = node_specs(node)
        own = [spec for spec in specs if not is_shared(spec.name)]
        if own:
            lines += ['', f'block /**/{node} (read by {node} only):']
            for spec in own:
                lines += format_spec(spec)
        for spec in specs:
            if is_shared(spec.name):
                shared.setdefault(spec.name, []).append((node, spec))
    lines += ['', 'block /** (read by every node; use_sim_time = false there as well):']
    # lockstep and strict_parameters first, then the model tree in its own order.
    for uses in sorted(shared.values(), key=lambda u: u[0][1].name.startswith('model.')):
        texts = {spec.description for _, spec in uses}
        descriptions = None if len(texts) == 1 else [(n, s.description) for n, s in uses]
        lines += format_spec(uses[0][1], descriptions)
    return '\n'.join(lines)


def _config_path_text():
    try:
        return str(default_config_path())
    except ConfigError as err:
        return f'not found ({err})'


def ros_arguments_text(graph=False):
    """
    Return the ROS arguments a node executable takes and how to override a node block.

    :param graph: the executable composes several nodes (``bringup``)
    """
    rename = '' if graph else '  -r __node:=NAME      another node name\n'
    example = '/**/supervisor' if graph else '/**/<node>'
    return (
        'ROS arguments (after --ros-args, up to an optional --):\n'
        '  --params-file FILE   read parameters from a ROS 2 params file (repeatable; in\n'
        '                       order: for the same block a later file wins)\n'
        '  -p NAME:=VALUE       set a parameter of every node of the process\n'
        '  -r __ns:=/NS         namespace of the node' + ('s' if graph else '') +
        ' (the graph uses /clutch)\n' + rename +
        '  --log-level LEVEL    debug, info, warn, error or fatal\n'
        '\n'
        f'Packaged params file (the defaults below): {_config_path_text()}\n'
        'Nodes read a params file only when given with --params-file.\n'
        '\n'
        f'Overriding a value of a node block ({example}: in a params file): a plain -p\n'
        'loses against it (ROS gives node-specific entries precedence), so such a -p is\n'
        'refused. What works: a second --params-file after the first, with the same block\n'
        f'({example}: {{ros__parameters: {{NAME: VALUE}}}}), or -p <node>:NAME:=VALUE\n'
        'for a node in the root namespace (' + ('--namespace /' if graph else 'without -r __ns') +
        '). An unknown key is refused\n'
        f'with the closest name; {STRICT_PARAMETER}: false (in the file or with -p) turns\n'
        'both into warnings.')


class UsageError(Exception):
    """A command-line option is malformed (raised instead of argparse's exit)."""


class RaisingParser(argparse.ArgumentParser):
    """ArgumentParser that raises UsageError instead of printing usage and exiting."""

    def error(self, message):
        """
        Raise UsageError with argparse's message.

        :param message: what argparse found wrong
        """
        raise UsageError(message)


class OneLineParser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line, ``PROG: error: ...``, and exit 2."""

    def error(self, message):
        """
        Print the error on one line and exit 2.

        :param message: what argparse found wrong
        """
        self.exit(2, f'{self.prog}: error: {message}\n')


def tool_text(params_option=None, ros='none', checked='its model block'):
    """
    Return the ROS-arguments and params-file lines of a tool's ``--help``.

    :param params_option: the tool's own option for a params file (``--params``), or None
    :param ros: 'none' (refused), 'ignored' or 'accepted' (passed to rclpy.init)
    :param checked: what of the file is checked for unknown keys
    """
    lines = []
    if ros == 'accepted':
        lines.append('ROS arguments (after --ros-args): -r __ns:=/NS, --log-level LEVEL, '
                     '--params-file FILE and -p NAME:=VALUE are accepted.')
    elif ros == 'ignored':
        lines.append('ROS arguments (--ros-args ...) are accepted and ignored.')
    else:
        lines.append('ROS arguments: none (no --ros-args).')
    if params_option:
        lines.append(f'Params file: {params_option} FILE (default: the packaged '
                     f'{_config_path_text()}); an unknown key in {checked} is refused '
                     f'with the closest name ({STRICT_PARAMETER}: false in /** makes it a '
                     f'warning).')
    else:
        lines.append(f'Params file: none read (the packaged one is {_config_path_text()}).')
    return '\n'.join(textwrap.fill(line, WIDTH, break_long_words=False,
                                   break_on_hyphens=False) for line in lines)


def node_epilog(node_names, graph=False):
    """Return the ``--help`` epilog of a node executable: ROS arguments, file, parameters."""
    return ros_arguments_text(graph) + '\n\n' + parameters_text(node_names)


class HelpParser(argparse.ArgumentParser):
    """An ArgumentParser whose epilog is built only when the help is printed."""

    def __init__(self, *args, epilog_factory=None, **kwargs):
        """
        Create the parser.

        :param epilog_factory: ``callable() -> str``, the epilog (it may import every node)
        """
        kwargs.setdefault('formatter_class', argparse.RawDescriptionHelpFormatter)
        kwargs.setdefault('allow_abbrev', False)    # a typo is an error, not another option
        super().__init__(*args, **kwargs)
        self._epilog_factory = epilog_factory

    def format_help(self):
        """Return the help, the epilog built now."""
        if self._epilog_factory is not None:
            extra = self._epilog_factory()
            self.epilog = extra if not self.epilog else self.epilog + '\n\n' + extra
            self._epilog_factory = None
        return super().format_help()


def summary(doc):
    """Return the first paragraph of a module docstring as one line, without ``."""
    return ' '.join(doc.strip().split('\n\n')[0].split()).replace('``', '')


def node_parser(prog, doc, node_names, graph=False):
    """
    Return the argument parser of a node executable (only ``-h``; ROS arguments aside).

    :param prog: executable name
    :param doc: its module docstring (the first paragraph is the description)
    :param node_names: the nodes whose parameters the help lists
    :param graph: the executable composes several nodes
    """
    return HelpParser(prog=prog, usage='%(prog)s [-h] [--ros-args [ROS arguments] [--]]',
                      description=summary(doc),
                      epilog_factory=lambda: node_epilog(node_names, graph))


def node_main(prog, build, args=None):
    """
    Run one node executable: ``--help`` without ROS, otherwise ``run_nodes(build)``.

    :param prog: executable name, a key of :data:`NODE_MODULES`
    :param build: ``callable(context) -> node``
    :param args: full command line (None: ``sys.argv``)
    :return: exit code
    """
    from clutch_actuator.nodes.common import run_nodes
    argv = list(sys.argv if args is None else args)
    doc = importlib.import_module(NODE_MODULES[prog]).__doc__
    node_parser(prog, doc, [prog]).parse_args(non_ros_args(argv)[1:])
    return run_nodes(build, args=argv, prog=prog)


def check_params_file(path, node_names, namespace, warn):
    """
    Check a params file for the nodes a tool will create, as the nodes themselves would.

    For tools that build the graph on their own context (``demo``): the same
    :func:`~clutch_actuator.core.config.check_entries` as every node, before
    anything starts.

    :param path: params file
    :param node_names: keys of :data:`NODE_MODULES`
    :param namespace: their namespace, e.g. ``/clutch``
    :param warn: ``callable(message)`` for problems when ``strict_parameters`` is false
    :raises ConfigError: unreadable or malformed file, or (strictly) a problem
    """
    entries = ros_argument_entries(['--ros-args', '--params-file', str(path)])
    for node in node_names:
        fqn = namespace.rstrip('/') + '/' + node
        declared = {spec.name for spec in node_specs(node)}
        problems = check_entries(entries, fqn, declared, package_parameter_names)
        if problems and strict_value(entries, fqn):
            raise UnknownParameterError(problems)
        for problem in problems:
            warn(problem)


__all__ = ['HelpParser', 'NODE_MODULES', 'SHARED_NAMES', 'check_params_file', 'format_spec',
           'is_shared',
           'node_epilog', 'node_main', 'node_parser', 'node_specs', 'non_ros_args',
           'package_parameter_names', 'parameters_text', 'ros_arguments_text', 'summary',
           'tool_text']
