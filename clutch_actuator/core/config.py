# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Parameter files: read the ``model`` block of a ROS 2 params file, write it back.

The graph's parameters live in one params file (``config/clutch_actuator.yaml``)
in the format ``--ros-args --params-file`` takes. The plant model's tree sits
under ``/**: ros__parameters: model:`` so that every node sees it.
"""

from dataclasses import fields, is_dataclass
from pathlib import Path

from .errors import ConfigError
from .params import from_dict, ModelParams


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


def read_params_file(path):
    """
    Read a ROS 2 params file and return its dict, with errors that name the file.

    :param path: YAML file in params-file format
    :raises ConfigError: unreadable file, malformed YAML or not a mapping
    """
    import yaml
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as err:
        raise ConfigError(f'cannot read parameter file {path}: {err.strerror}') from err
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise ConfigError(f'malformed YAML in {path}: {err}') from err
    if not isinstance(data, dict):
        raise ConfigError(f'{path}: expected a mapping of node names to '
                          f'{{ros__parameters: ...}}, got {type(data).__name__}')
    return data


def model_block(data, path='<params>'):
    """Return the ``model`` block of ``/**: ros__parameters`` in a params-file dict."""
    block = data.get('/**', {})
    if not isinstance(block, dict) or 'ros__parameters' not in block:
        raise ConfigError(f'{path}: no "/**: ros__parameters:" block')
    rp = block['ros__parameters']
    if not isinstance(rp, dict) or 'model' not in rp:
        raise ConfigError(f'{path}: no "model" block under "/**: ros__parameters:"')
    return rp['model']


def load_model_params(path=None, partial=False):
    """
    Load the model parameters from a ROS params file (default: the packaged one).

    :param path: params file; None for ``config/clutch_actuator.yaml``
    :param partial: let missing keys take their defaults
    :raises ConfigError: the file cannot be read or lacks the model block
    :raises ParameterError: a parameter is missing, unknown or invalid
    :raises DesignError: condition (22) is violated without ``allow_self_locking``
    """
    path = Path(path) if path is not None else default_config_path()
    return from_dict(model_block(read_params_file(path), path), partial=partial)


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
            text = '[' + ', '.join(repr(float(v)) for v in value) + ']'
        elif isinstance(value, float):
            text = repr(value)
        else:
            text = str(value)
        rng = meta.get('range')
        span = f', {rng[0]} to {rng[1]}' if rng else ''
        note = f'; {meta["why"]}' if meta.get('why') else ''
        lines.append(f'{pad}# {meta["description"]} [{meta["unit"]}{span}], '
                     f'{meta["source"]}{note}')
        lines.append(f'{pad}{f.name}: {text}')
    return '\n'.join(lines) + '\n'
