# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Parameter files: read the ``model`` block of a ROS 2 params file, write it back.

The graph's parameters live in one params file (``config/clutch_actuator.yaml``)
in the format ``--ros-args --params-file`` takes. The plant model's tree sits
under ``/**: ros__parameters: model:`` so that every node sees it.

Strict configuration (ROS-free, shared by the nodes and the tools): every
value a process is given (a key of a params-file block, a ``-p`` rule) is a
:class:`ParamEntry` with the file and line it came from
(:func:`ros_argument_entries`, :func:`params_file_entries`);
:func:`effective_entries` resolves them for one node exactly as rcl and rclpy
do (blocks matched against the node's full name, node entries in order of
first appearance, later values win), and :func:`check_entries` lists what a
node would silently ignore: unknown keys (with the closest declared name) and
``-p`` overrides that a params-file block overrides. One message format,
:func:`unknown_parameter_message`, for the nodes, ``design`` and ``identify``.
"""

from dataclasses import dataclass, fields, is_dataclass
import difflib
from pathlib import Path
import re
import sys
from typing import Any, Optional

from .errors import ConfigError, ParameterError
from .params import from_dict, ModelParams

#: Read-only bool every node declares; false turns the strictness errors into warnings.
STRICT_PARAMETER = 'strict_parameters'
#: The key below a node name that holds its parameters.
PARAMS_KEY = 'ros__parameters'
# ROS options inside --ros-args that take a value (besides --params-file and -p).
_ROS_OPTIONS_WITH_VALUE = frozenset({'-r', '--remap', '-e', '--enclave', '--log-level',
                                     '--log-config-file', '--log-file-name'})


def config_file(name):
    """
    Locate a file of ``config/``: the source tree, then the installed share folder.

    :param name: file name, e.g. ``clutch_actuator.yaml``
    :raises ConfigError: the file is in neither place
    """
    here = Path(__file__).resolve()
    candidates = [here.parents[2] / 'config' / name]
    # Installed: <prefix>/lib/python3.X/site-packages/clutch_actuator/core/config.py
    if len(here.parents) > 5:
        candidates.append(here.parents[5] / 'share' / 'clutch_actuator' / 'config' / name)
    for path in candidates:
        if path.is_file():
            return path
    raise ConfigError(f'cannot find config/{name}; looked in ' +
                      ', '.join(str(c) for c in candidates))


def default_config_path():
    """Locate ``config/clutch_actuator.yaml`` (see :func:`config_file`)."""
    return config_file('clutch_actuator.yaml')


def _compose(path):
    """
    Read and compose a YAML file; return (loader, root node or None).

    :raises ConfigError: unreadable file or malformed YAML, in one line naming the file
    """
    import yaml
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as err:
        raise ConfigError(f'{path}: cannot read the params file: '
                          f'{err.strerror or type(err).__name__}') from err
    except UnicodeDecodeError as err:
        raise ConfigError(f'{path}: cannot read the params file: not UTF-8 text '
                          f'(byte {err.start})') from err
    loader = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)(text)  # libyaml: 10x faster
    try:
        return loader, loader.get_single_node()
    except yaml.MarkedYAMLError as err:
        mark = err.problem_mark or err.context_mark
        where = f'{path}:{mark.line + 1}:{mark.column + 1}' if mark else str(path)
        context = f' ({err.context}, line {err.context_mark.line + 1})' if (
            err.context and err.context_mark) else ''
        raise ConfigError(f'{where}: malformed YAML: {err.problem}{context}') from err
    except yaml.YAMLError as err:
        raise ConfigError(f'{path}: malformed YAML: {" ".join(str(err).split())}') from err


def read_params_file(path):
    """
    Read a ROS 2 params file and return its dict, with errors that name the file.

    :param path: YAML file in params-file format
    :raises ConfigError: unreadable file, malformed YAML or not a mapping (one line)
    """
    loader, root = _compose(path)
    data = loader.construct_document(root) if root is not None else None
    if not isinstance(data, dict):
        raise ConfigError(f'{path}: expected a mapping of node names to '
                          f'{{ros__parameters: ...}}, got {type(data).__name__}')
    return data


# -- Where each parameter value comes from -------------------------------------

@dataclass(frozen=True)
class ParamEntry:
    """
    One parameter value given to ROS: a key of a params-file block or a ``-p`` rule.

    :param name: dotted parameter name, as rcl flattens nested keys
    :param value: the value as YAML reads it
    :param block: the node name as rcl stores it: ``/**``, ``/**/supervisor``,
        ``clutch/supervisor``; ``/**`` for a plain ``-p``, the prefix for
        ``-p node:name:=value``
    :param index: position among all entries of the command line (rcl's order)
    :param path: the params file, None for ``-p``
    :param line: line of the key in the file
    :param rule: the ``-p`` rule as given
    """

    name: str
    value: Any
    block: str
    index: int = 0
    path: Optional[str] = None
    line: Optional[int] = None
    rule: Optional[str] = None

    @property
    def where(self):
        """Return ``FILE:LINE``, ``-p RULE`` or the words for an override of unknown origin."""
        if self.path is not None:
            return f'{self.path}:{self.line}' if self.line else str(self.path)
        if self.rule is not None:
            return f'-p {self.rule}'
        return 'an override given to the node itself'

    @property
    def shared(self):
        """Return True if the block may match several node names (its last part has a ``*``)."""
        return '*' in self.block.rstrip('/').rsplit('/', 1)[-1]

    def matches(self, fqn):
        """Return True if this entry reaches the node of fully qualified name ``fqn``."""
        return node_name_matches(self.block, fqn)


def node_name_matches(pattern, fqn):
    """
    Match a params-file node name against a node's fully qualified name, as rclpy does.

    A leading ``/`` is added if missing; ``/*`` matches one name part, ``/**``
    any number of them (rclpy's ``_populate_node_parameters_from_rcl_params``).

    :param pattern: node name of a block (``/**``, ``/**/controller``, ``controller``)
    :param fqn: fully qualified node name, e.g. ``/clutch/controller``
    """
    if not pattern.startswith('/'):
        pattern = '/' + pattern
    # The same substitution as rclpy (no escaping: node names are [A-Za-z0-9_/*]).
    try:
        return re.fullmatch(pattern.replace('/*', r'(/\w+)'), fqn) is not None
    except re.error:
        return False


def _scalar_type(value):
    return 'bool' if isinstance(value, bool) else type(value).__name__


def _entries_below(loader, mapping, block, prefix, path, out):
    import yaml
    for key_node, value_node in mapping.value:
        name = prefix + str(loader.construct_object(key_node))
        line = key_node.start_mark.line + 1
        if isinstance(value_node, yaml.MappingNode):
            _entries_below(loader, value_node, block, name + '.', path, out)
            continue
        if isinstance(value_node, yaml.SequenceNode):
            if not all(isinstance(item, yaml.ScalarNode) for item in value_node.value):
                raise ConfigError(f'{path}:{line}: `{name}` in block `{block}`: a parameter '
                                  f'list holds plain values only (no lists or mappings)')
            value = loader.construct_object(value_node, deep=True)
            kinds = sorted({_scalar_type(item) for item in value})
            if len(kinds) > 1:
                hint = ' (write every number as a float, e.g. 1.0)' if kinds == [
                    'float', 'int'] else ''
                raise ConfigError(f'{path}:{line}: `{name}` in block `{block}`: a parameter '
                                  f'list holds one type, got {" and ".join(kinds)}{hint}')
        else:
            value = loader.construct_object(value_node, deep=True)
        out.append(ParamEntry(name, value, block, path=str(path), line=line))


def _blocks(loader, mapping, parts, path, out):
    import yaml
    for key_node, value_node in mapping.value:
        key = str(loader.construct_object(key_node))
        line = key_node.start_mark.line + 1
        if key == PARAMS_KEY:
            if not parts:
                raise ConfigError(f'{path}:{line}: {PARAMS_KEY} needs a node name above it '
                                  f'(e.g. "/**:" for every node)')
            block = '/'.join(parts)
            if isinstance(value_node, yaml.MappingNode):
                _entries_below(loader, value_node, block, '', path, out)
            elif loader.construct_object(value_node) is not None:
                raise ConfigError(f'{path}:{line}: block `{block}`: {PARAMS_KEY} must hold a '
                                  f'mapping of parameter names to values')
        elif isinstance(value_node, yaml.MappingNode):
            _blocks(loader, value_node, parts + [key], path, out)
        else:
            raise ConfigError(f'{path}:{line}: `{key}`: expected a node name with '
                              f'"{PARAMS_KEY}:" below it, got a value')


def _parse_params_file(path):
    """Return (dict, entries) of a params file; see :func:`params_file_entries`."""
    import yaml
    loader, root = _compose(path)
    if root is None:
        return {}, []
    if not isinstance(root, yaml.MappingNode):
        raise ConfigError(f'{path}:{root.start_mark.line + 1}: expected a mapping of node '
                          f'names to {{{PARAMS_KEY}: ...}}')
    entries = []
    _blocks(loader, root, [], path, entries)
    return loader.construct_document(root), entries


def params_file_entries(path):
    """
    List every parameter value of a params file with its block and line.

    Nested keys below ``ros__parameters`` are joined with dots, as rcl does;
    nested node names (``clutch: supervisor: ros__parameters:``) with ``/``.

    :param path: params file
    :raises ConfigError: unreadable, malformed, or not the structure rcl accepts
        (one line naming the file and the line)
    """
    return _parse_params_file(path)[1]


def parameter_rule_entry(rule):
    """
    Parse a ``-p`` rule ``[node:]name:=value`` into a :class:`ParamEntry`.

    :param rule: the rule as given after ``-p``
    :return: the entry, or None if it is not a rule (rcl reports that itself)
    """
    import yaml
    left, sep, text = rule.partition(':=')
    if not sep or not left:
        return None
    prefix, colon, name = left.rpartition(':')
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError:
        value = text
    return ParamEntry(name, value, prefix if colon else '/**', rule=rule)


def ros_argument_entries(argv):
    """
    List the parameter values of a command line's ROS arguments, in rcl's order.

    Reads ``--params-file FILE`` and ``-p``/``--param RULE`` inside each
    ``--ros-args`` ... ``--`` section.

    :param argv: the command line (the program name may be included)
    :raises ConfigError: a params file is missing, unreadable or malformed
    """
    entries, in_ros, i = [], False, 0
    args = [str(a) for a in argv]
    while i < len(args):
        arg = args[i]
        has_value = i + 1 < len(args)
        if arg == '--ros-args':
            in_ros = True
        elif arg == '--' and in_ros:
            in_ros = False
        elif in_ros and arg == '--params-file' and has_value:
            entries.extend(params_file_entries(args[i + 1]))
            i += 1
        elif in_ros and arg in ('-p', '--param') and has_value:
            entry = parameter_rule_entry(args[i + 1])
            if entry is not None:
                entries.append(entry)
            i += 1
        elif in_ros and arg in _ROS_OPTIONS_WITH_VALUE:
            i += 1
        i += 1
    return [ParamEntry(e.name, e.value, e.block, n, e.path, e.line, e.rule)
            for n, e in enumerate(entries)]


def effective_entries(entries, fqn):
    """
    Return, for one node, which entry sets each parameter (name -> ParamEntry).

    rcl keeps one table per node name, in order of first appearance, where a
    later value replaces an earlier one; rclpy then applies every table whose
    name matches the node, in that order. So a node's own block
    (``/**/supervisor``) wins over ``/**`` and a plain ``-p`` (stored under
    ``/**``) whatever their order on the command line.

    :param entries: from :func:`ros_argument_entries`
    :param fqn: the node's fully qualified name
    """
    tables = {}
    for entry in entries:
        tables.setdefault(entry.block, {})[entry.name] = entry
    winners = {}
    for block, table in tables.items():
        if node_name_matches(block, fqn):
            winners.update(table)
    return winners


# -- Strictness --------------------------------------------------------------------

class Problem(str):
    """A one-line message about one entry; ``subject`` names the entry briefly."""

    def __new__(cls, message, subject):
        """
        Create the message.

        :param message: the whole line
        :param subject: the key or the ``-p`` rule it is about
        """
        problem = super().__new__(cls, message)
        problem.subject = subject
        return problem


class UnknownParameterError(ConfigError):
    """A params file or ``-p`` gives a value that a node would silently ignore."""

    def __init__(self, problems):
        self.problems = list(problems)
        more = [getattr(p, 'subject', None) or '?' for p in self.problems[1:]]
        super().__init__(self.problems[0] + (
            f' (and {len(more)} more: {", ".join(more)})' if more else ''))


def closest_name(name, names):
    """Return the declared name closest to ``name`` (difflib), or None if none is close."""
    matches = difflib.get_close_matches(name, sorted(set(names)), n=1, cutoff=0.6)
    return matches[0] if matches else None


def unknown_parameter_message(entry, reader, names):
    """
    Say that ``entry`` names no parameter of ``reader``, and which one is closest.

    The one format for every executable, e.g. ``typo.yaml:97: unknown parameter
    `model.clutch.friction_coeficient` in block `/**` read by node
    /clutch/plant_sim; did you mean `model.clutch.friction_coefficient`?``

    :param entry: the :class:`ParamEntry`
    :param reader: who reads the block: ``node /clutch/plant_sim``, ``design``, ...
    :param names: the names ``reader`` (or, in a shared block, any node) declares
    """
    best = closest_name(entry.name, names)
    hint = (f'did you mean `{best}`?' if best else
            f'no parameter of {reader} has a similar name')
    tail = (f' (a key of another package? {STRICT_PARAMETER}: false lets it pass)'
            if entry.shared else '')
    block = f' in block `{entry.block}`' if entry.block else ''
    return Problem(f'{entry.where}: unknown parameter `{entry.name}`{block} read by {reader}; '
                   f'{hint}{tail}', f'`{entry.name}`')


def _same_value(a, b):
    numbers = (int, float)
    if isinstance(a, bool) or isinstance(b, bool):
        return a is b or (isinstance(a, bool) and isinstance(b, bool) and a == b)
    if isinstance(a, numbers) and isinstance(b, numbers):
        return float(a) == float(b)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_same_value(x, y) for x, y in zip(a, b))
    return a == b


def _node_block_suggestion(name, value, basename):
    import yaml
    text = yaml.safe_dump(value, default_flow_style=True).strip()
    if text.endswith('...'):
        text = text[:-3].strip()
    return (f'give it in a second params file after the first, e.g. '
            f'`/**/{basename}: {{{PARAMS_KEY}: {{{name}: {text}}}}}`')


def _ignored_override_message(entry, winner, fqn):
    basename = fqn.rsplit('/', 1)[-1]
    rule = entry.where
    if winner.index > entry.index and (winner.shared or entry.block != '/**'):
        why = (f'{winner.where} (block `{winner.block}`) comes after it on the command line '
               f'and sets {entry.name} = {winner.value!r}')
        fix = 'put -p after --params-file'
    else:
        why = (f'block `{winner.block}` at {winner.where} sets {entry.name} = '
               f'{winner.value!r}, and ROS gives a node block precedence over -p')
        fix = _node_block_suggestion(entry.name, entry.value, basename)
        if fqn == '/' + basename:
            fix += f', or -p {basename}:{entry.name}:={entry.rule.partition(":=")[2]}'
    return Problem(f'{rule} is ignored by node {fqn}: {why}; {fix}', rule)


def _unreached_message(entry, fqn):
    basename = fqn.rsplit('/', 1)[-1]
    return Problem(f'{entry.where} does not reach node {fqn}: rcl matches `{entry.block}:` '
                   f'against the full name /{entry.block}, so a node prefix on -p works only '
                   f'in the root namespace; ' +
                   _node_block_suggestion(entry.name, entry.value, basename), entry.where)


ALWAYS_KNOWN = frozenset({'use_sim_time', 'start_type_description_service'})
"""Parameters every rclpy node takes (rclpy declares them itself)."""
ALWAYS_KNOWN_PREFIXES = ('qos_overrides.',)


def _known(name, declared):
    return name in declared or name in ALWAYS_KNOWN or name.startswith(ALWAYS_KNOWN_PREFIXES)


def check_entries(entries, fqn, declared, package_names):
    """
    List what node ``fqn`` would silently ignore among ``entries``.

    * A key of a block that reaches the node and that it does not declare:
      in the node's own block (last part of its name written out) always; in a
      shared block (``/**``, ``/clutch/*``) and in a plain ``-p`` only when no
      node of the package declares it either, since such blocks are read by
      every node.
    * ``-p node:name:=value`` with the node's name, when the node is not in
      the root namespace (rcl never matches it there).
    * The last ``-p`` of a name the node declares, when a params-file block
      sets another value that wins (a node's own block, or a file given later).

    :param entries: from :func:`ros_argument_entries`
    :param fqn: fully qualified node name
    :param declared: names the node declares
    :param package_names: ``callable() -> set`` of the names any node of the
        package declares (called only when needed)
    :return: list of one-line messages (:class:`Problem`), in command-line order
    """
    declared = set(declared)
    reader = f'node {fqn}'
    basename = fqn.rsplit('/', 1)[-1]
    problems, last_rule = [], {}
    for entry in entries:
        if entry.rule is not None and entry.block == basename and not entry.matches(fqn):
            problems.append(_unreached_message(entry, fqn))
            continue
        if not entry.matches(fqn):
            continue
        if entry.rule is not None:
            last_rule[entry.name] = entry
        if _known(entry.name, declared):
            continue
        if entry.shared:
            known = set(package_names())
            if entry.name in known:
                continue
            problems.append(unknown_parameter_message(entry, reader, declared | known))
        else:
            problems.append(unknown_parameter_message(entry, reader, declared))
    winners = effective_entries(entries, fqn)
    for name, entry in last_rule.items():
        winner = winners.get(name)
        if (name in declared and winner is not None and winner is not entry and
                not _same_value(winner.value, entry.value)):
            problems.append(_ignored_override_message(entry, winner, fqn))
    return problems


def strict_value(entries, fqn, default=True):
    """Return the ``strict_parameters`` value the node ``fqn`` gets from ``entries``."""
    winner = effective_entries(entries, fqn).get(STRICT_PARAMETER)
    return winner.value if winner is not None and isinstance(winner.value, bool) else default


def warn_to_stderr(prog):
    """Return ``callable(message)`` that prints ``<prog>: warning: <message>`` to stderr."""
    def warn(message):
        print(f'{prog}: warning: {message}', file=sys.stderr)
    return warn


def model_block(data, path='<params>'):
    """Return the ``model`` block of ``/**: ros__parameters`` in a params-file dict."""
    block = data.get('/**', {})
    if not isinstance(block, dict) or 'ros__parameters' not in block:
        raise ConfigError(f'{path}: no "/**: ros__parameters:" block')
    rp = block['ros__parameters']
    if not isinstance(rp, dict) or 'model' not in rp:
        raise ConfigError(f'{path}: no "model" block under "/**: ros__parameters:"')
    return rp['model']


def model_parameter_names():
    """Return the ROS names (``model.<dotted>``) of every leaf of the model tree."""
    return ['model.' + row['name'] for row in describe()]


def read_model_block(path, reader, warn=None):
    """
    Return the ``model`` block of a params file, unknown keys refused.

    A key under ``/**: ros__parameters: model:`` that is no model parameter
    is an :class:`UnknownParameterError` in the format the nodes use, unless
    the ``/**`` block sets ``strict_parameters: false``: then ``warn`` gets the
    message and the key is dropped.

    :param path: params file
    :param reader: who reads it, for the message (``design``, ``identify``)
    :param warn: ``callable(message)`` (default: print ``<reader>: warning:`` to stderr)
    :raises ConfigError: unreadable or malformed file, no model block, unknown key
    """
    data, entries = _parse_params_file(path)
    block = model_block(data, path)
    names = set(model_parameter_names())
    shared = [e for e in entries if e.block == '/**']
    unknown = [e for e in shared if e.name.startswith('model.') and e.name not in names]
    if unknown:
        problems = [unknown_parameter_message(e, reader, names) for e in unknown]
        strict = [e.value for e in shared if e.name == STRICT_PARAMETER]
        if not strict or strict[-1] is not False:
            raise UnknownParameterError(problems)
        for entry, problem in zip(unknown, problems):
            (warn or warn_to_stderr(reader))(problem)
            _drop(block, entry.name[len('model.'):].split('.'))
    return block


def _drop(tree, parts):
    for part in parts[:-1]:
        tree = tree.get(part) if isinstance(tree, dict) else None
    if isinstance(tree, dict):
        tree.pop(parts[-1], None)


def load_model_params(path=None, partial=False, reader='the model loader'):
    """
    Load the model parameters from a ROS params file (default: the packaged one).

    :param path: params file; None for ``config/clutch_actuator.yaml``
    :param partial: let missing keys take their defaults
    :param reader: who reads the file, for the message about an unknown key
    :raises ConfigError: the file cannot be read, lacks the model block or has
        an unknown key (:class:`UnknownParameterError`)
    :raises ParameterError: a parameter is missing or invalid
    :raises DesignError: condition (22) is violated without ``allow_self_locking``
    """
    path = Path(path) if path is not None else default_config_path()
    return from_dict(read_model_block(path, reader), partial=partial)


def model_params_from_values(values):
    """
    Build a validated ModelParams from dotted ``model.*`` values, as the nodes declare them.

    Other keys are ignored; a tuple becomes a list. Loading is strict
    (:func:`~clutch_actuator.core.params.from_dict`): a missing or bad value raises an
    error that names the parameter (``model.<dotted>``).

    :param values: dict of parameter name to value
    :raises ParameterError: a value is missing, of the wrong type or out of range
    :raises DesignError: condition (22) is violated without ``allow_self_locking``
    """
    nested = {}
    for name, value in values.items():
        if not name.startswith('model.'):
            continue
        node = nested
        parts = name[len('model.'):].split('.')
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = list(value) if isinstance(value, tuple) else value
    try:
        return from_dict(nested)
    except ParameterError as err:
        raise ParameterError('model.' + err.name, err.value, err.expected) from None


def describe(obj=None, prefix=''):
    """
    List every parameter with its value, unit, range, source and reasoning.

    :return: list of dicts with keys name, value, unit, range, source, description, why
    """
    obj = obj if obj is not None else ModelParams()
    rows = []
    for f in fields(obj):
        value = getattr(obj, f.name)
        if is_dataclass(value):
            rows.extend(describe(value, prefix + f.name + '.'))
            continue
        meta = f.metadata
        rows.append({'name': prefix + f.name, 'value': value, 'unit': meta['unit'],
                     'range': meta['range'], 'source': meta['source'],
                     'description': meta['description'], 'why': meta['why']})
    return rows


def _yaml_float(value):
    """Return a float as YAML 1.1 reads it back as one: ``1e-08`` is a string, ``1.0e-08`` not."""
    text = repr(float(value))
    if 'e' in text and '.' not in text:
        text = text.replace('e', '.0e')
    return text


def to_yaml(obj=None, indent=6):
    """
    Render the parameter tree as the ``model`` block of a params file, with comments.

    Each value is followed by its unit, range and source; used to write
    ``config/clutch_actuator.yaml`` and the parameters YAML that ``identify`` writes.

    :param obj: parameter dataclass (default: the defaults)
    :param indent: spaces before the top-level keys
    """
    obj = obj if obj is not None else ModelParams()
    lines = []
    pad = ' ' * indent
    for f in fields(obj):
        value = getattr(obj, f.name)
        meta = f.metadata
        if is_dataclass(value):
            lines.append(f'{pad}# {meta.get("description", f.name)}'
                         if meta.get('description') else f'{pad}# {f.name}')
            lines.append(f'{pad}{f.name}:')
            lines.extend(to_yaml(value, indent + 2).splitlines())
            continue
        if isinstance(value, bool):
            text = 'true' if value else 'false'
        elif isinstance(value, tuple):
            text = '[' + ', '.join(_yaml_float(v) for v in value) + ']'
        elif isinstance(value, float):
            text = _yaml_float(value)
        else:
            text = str(value)
        rng = meta.get('range')
        span = f', {rng[0]} to {rng[1]}' if rng else ''
        note = f'; {meta["why"]}' if meta.get('why') else ''
        lines.append(f'{pad}# {meta["description"]} [{meta["unit"]}{span}], '
                     f'{meta["source"]}{note}')
        lines.append(f'{pad}{f.name}: {text}')
    return '\n'.join(lines) + '\n'
