# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The design of a sweep: which parameter values each case runs with.

Parameters are named exactly as in the params file, as
:func:`clutch_actuator.core.closed_loop.parameter_table` lists them
(``model.clutch.friction_coefficient``, ``controller.k_p``,
``supervisor.approach_time``), optionally qualified by the one node that gets
the value, as ROS's ``-p node:name:=value`` (``plant_sim:model.clutch.
friction_coefficient``: the plant is perturbed, the controller and supervisor
keep their nominal model, Assumption 3).

* ``--set NAME=LO:HI:N``: N points from LO to HI inclusive (numpy.linspace);
* ``--set NAME=V1,V2,V3``: a list (one value: a fixed override);
* ``NAME*`` in place of a name: the values are factors on the parameter (a
  number, or each element of a list such as a spring characteristic), e.g.
  ``--range plant_sim:model.plate.inertia*=0.8:1.2``;
* several ``--set``: the full factorial, the first one varying slowest;
* ``--samples N --design sobol|lhs|random --seed S --range NAME=LO:HI``: N
  points of a seeded quasi-random (scipy.stats.qmc) or pseudo-random design
  over the box of the ``--range`` options; with ``--set`` as well, every grid
  point is combined with every sample.

Every name is checked against the parameter table and every value against the
parameter's declared range before anything runs: :class:`DesignError` carries
one line naming what was wrong (the executable prints it and exits 2).
"""

from dataclasses import dataclass, replace
import itertools
import math
import warnings

from clutch_actuator.core import overrides
from clutch_actuator.core.config import closest_name
from clutch_actuator.core.overrides import FACTOR, NODES
import numpy as np
from scipy.stats import qmc
import yaml

#: The sampling designs of ``--design``.
DESIGNS = ('sobol', 'lhs', 'random')


class DesignError(Exception):
    """A design option is malformed, names an unknown parameter or leaves its range."""


@dataclass(frozen=True)
class Design:
    """
    The points of a sweep design.

    :ivar names: the swept parameter names (possibly node-qualified), in column order
    :ivar points: one tuple of values per point, in the order of ``names``
    :ivar warnings: one-line notes about the design (e.g. Sobol' balance), to print
    """

    names: tuple
    points: tuple
    warnings: tuple = ()

    def overrides(self, index):
        """Return the ``{name: value}`` overrides of point ``index``."""
        return dict(zip(self.names, self.points[index]))


def split_name(name):
    """
    Split ``[node:]parameter[*]`` into (node or None, parameter, factor), as the closed loop does.

    :raises DesignError: for an unknown node
    """
    node, base, factor = overrides.split_name(name)
    if node is not None and node not in NODES:
        raise DesignError(f'unknown node {node!r} in {name!r}: expected one of '
                          f'{", ".join(NODES)} (node:parameter) or no node')
    return node, base, factor


def lookup(name, table):
    """
    Return the table entry of a (possibly node-qualified) parameter name.

    ``NAME*`` is a factor: its values multiply the parameter (a number, or every
    element of a list) after everything else set it, as the closed loop takes it;
    the entry returned is then a positive float without bounds (the closed loop
    checks the scaled value).

    :raises DesignError: naming the unknown parameter and the closest known one
    """
    node, base, factor = split_name(name)
    if base in table:
        info = table[base]
        readers = getattr(info, 'nodes', None)
        if node is not None and readers and node not in readers:
            raise DesignError(f'{name}: {node} does not read {base} (read by '
                              f'{", ".join(readers)})')
        if not factor:
            return info
        if info.kind not in ('float', 'list'):
            raise DesignError(f'{name}: a factor scales a number or a list of numbers; '
                              f'{base} is of kind {info.kind}')
        return replace(info, kind='float', low=None, high=None, unit='factor')
    closest = closest_name(base, table)
    hint = f' (closest: {closest})' if closest else ''
    raise DesignError(f'unknown parameter {base!r}{hint}; the names are those of the params '
                      f'file (model.<dotted>, controller.<gain>, supervisor.<setting>)')


def _range_text(info):
    low = '-inf' if info.low is None else f'{info.low:g}'
    high = 'inf' if info.high is None else f'{info.high:g}'
    return f'[{low}, {high}]'


def check_value(name, value, info):
    """
    Check one value against the parameter's declared range.

    :raises DesignError: naming the parameter, the value and the range
    """
    if info.kind == 'list' and isinstance(value, list):
        for item in value:
            check_value(name, item, replace(info, kind='float'))
        return
    if info.kind not in ('float', 'int') or isinstance(value, bool):
        return
    if not isinstance(value, (int, float)):
        raise DesignError(f'{name}: {value!r} is not a number')
    if name.endswith(FACTOR) and not (math.isfinite(value) and value > 0.0):
        raise DesignError(f'{name} = {value:g}: a factor must be a positive, finite number')
    if not math.isfinite(value) or (info.low is not None and value < info.low) or \
            (info.high is not None and value > info.high):
        unit = f' {info.unit}' if info.unit and info.unit != '-' else ''
        raise DesignError(f'{name} = {value:g} is outside its range {_range_text(info)}'
                          f'{unit}')


def parse_value(name, text, info):
    """
    Parse one value of ``name`` from the command line by the parameter's kind.

    :raises DesignError: when the text is not a value of that kind
    """
    text = text.strip()
    try:
        if info.kind == 'float':
            return float(text)
        if info.kind == 'int':
            number = float(text)
            if not number.is_integer():
                raise ValueError
            return int(number)
        if info.kind == 'bool':
            lowered = text.lower()
            if lowered not in ('true', 'false'):
                raise ValueError
            return lowered == 'true'
        if info.kind == 'list':
            value = yaml.safe_load(text)
            if not isinstance(value, list):
                raise ValueError
            return value
        return text
    except (ValueError, yaml.YAMLError):
        raise DesignError(f'{name}: {text!r} is not a value of kind {info.kind}') from None


def _parse_grid(name, text, info):
    """Return the values of ``LO:HI:N`` (linspace) for a numeric parameter."""
    parts = text.split(':')
    if len(parts) != 3:
        raise DesignError(f'--set {name}={text}: a grid is LO:HI:N (N points, inclusive)')
    if info.kind not in ('float', 'int'):
        raise DesignError(f'--set {name}={text}: a grid needs a numeric parameter, {name} is '
                          f'of kind {info.kind} (give a list V1,V2)')
    low, high = (parse_value(name, part, info) for part in parts[:2])
    for bound in (low, high):
        check_value(name, bound, info)
    try:
        count = int(parts[2])
    except ValueError:
        raise DesignError(f'--set {name}={text}: N must be an integer, got '
                          f'{parts[2]!r}') from None
    if count < 0:
        raise DesignError(f'--set {name}={text}: N must be >= 0, got {count}')
    values = np.linspace(low, high, count)
    if info.kind == 'int':
        if not np.all(values == np.round(values)):
            raise DesignError(f'--set {name}={text}: the grid points of the integer '
                              f'parameter {name} are not integers')
        return [int(v) for v in values]
    return [float(v) for v in values]


def parse_assignment(option, text):
    """Split ``NAME=VALUE`` of ``option`` into (name, value text)."""
    name, sep, value = text.partition('=')
    if not sep or not name.strip() or not value.strip():
        raise DesignError(f'{option} {text!r}: expected NAME=VALUE')
    return name.strip(), value.strip()


def parse_set(text, table):
    """
    Parse one ``--set`` option into (name, list of values), each checked.

    :raises DesignError: for a malformed option, an unknown name or a value out of range
    """
    name, value = parse_assignment('--set', text)
    info = lookup(name, table)
    if info.kind == 'list':
        values = [parse_value(name, item, info) for item in value.split(';')]
    elif ':' in value:
        values = _parse_grid(name, value, info)
    else:
        values = [parse_value(name, item, info) for item in value.split(',')]
    for item in values:
        check_value(name, item, info)
    return name, values


def parse_range(text, table):
    """
    Parse one ``--range NAME=LO:HI`` into (name, low, high, info).

    :raises DesignError: for a malformed option, an unknown or non-numeric name, or a bound
        out of the declared range
    """
    name, value = parse_assignment('--range', text)
    info = lookup(name, table)
    if info.kind not in ('float', 'int'):
        raise DesignError(f'--range {text}: {name} is of kind {info.kind}, a range needs a '
                          f'numeric parameter')
    parts = value.split(':')
    if len(parts) != 2:
        raise DesignError(f'--range {text}: expected NAME=LO:HI')
    low, high = (parse_value(name, part, info) for part in parts)
    if not low < high:
        raise DesignError(f'--range {text}: LO must be below HI')
    for bound in (low, high):
        check_value(name, bound, info)
    return name, low, high, info


def sample(count, design, seed, ranges):
    """
    Return ``count`` points of a seeded design over the box of ``ranges``.

    :param count: number of samples
    :param design: 'sobol' (scrambled), 'lhs' or 'random'
    :param seed: the seed of the generator (int or None)
    :param ranges: list of (name, low, high, info)
    :return: (list of tuples, list of one-line warnings)
    """
    dim = len(ranges)
    notes = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always')
        if design == 'sobol':
            unit = qmc.Sobol(d=dim, scramble=True, seed=seed).random(count)
        elif design == 'lhs':
            unit = qmc.LatinHypercube(d=dim, seed=seed).random(count)
        else:
            unit = np.random.default_rng(seed).random((count, dim))
    for warning in caught:
        notes.append(' '.join(str(warning.message).split()))
    lows = [low for _, low, _, _ in ranges]
    highs = [high for _, _, high, _ in ranges]
    scaled = qmc.scale(unit, lows, highs)
    points = []
    for row in scaled:
        point = []
        for value, (_, _, _, info) in zip(row, ranges):
            point.append(int(round(value)) if info.kind == 'int' else float(value))
        points.append(tuple(point))
    return points, notes


def build_design(sets, ranges=(), samples=None, design='sobol', seed=None, table=None):
    """
    Build the design of a sweep from the command-line options.

    :param sets: the ``--set`` texts, in order
    :param ranges: the ``--range`` texts
    :param samples: ``--samples`` N, or None
    :param design: ``--design``
    :param seed: ``--seed``
    :param table: the parameter table (name -> ParamInfo)
    :raises DesignError: one line naming what was wrong (empty design included)
    """
    grid = [parse_set(text, table) for text in sets]
    boxes = [parse_range(text, table) for text in ranges]
    names = [name for name, _ in grid] + [name for name, _, _, _ in boxes]
    duplicates = sorted({name for name in names if names.count(name) > 1})
    if duplicates:
        raise DesignError(f'{duplicates[0]} is given more than once (--set/--range)')
    if samples is None and boxes:
        raise DesignError('--range needs --samples N (the number of sampled points)')
    if samples is not None and not boxes:
        raise DesignError('--samples needs at least one --range NAME=LO:HI to sample')
    if design not in DESIGNS:
        raise DesignError(f'--design {design!r}: expected one of {", ".join(DESIGNS)}')
    if samples is not None and samples < 1:
        raise DesignError(f'empty design: --samples {samples} gives no case')
    if not grid and samples is None:
        raise DesignError('empty design: give --set NAME=LO:HI:N or NAME=V1,V2, or '
                          '--samples N with --range NAME=LO:HI')
    empty = [name for name, values in grid if not values]
    if empty:
        raise DesignError(f'empty design: --set {empty[0]} has no value (N = 0)')
    notes = []
    sampled = [()]
    if samples is not None:
        sampled, notes = sample(samples, design, seed, boxes)
    points = tuple(tuple(fixed) + tuple(extra)
                   for fixed in itertools.product(*(values for _, values in grid))
                   for extra in sampled)
    return Design(names=tuple(names), points=points, warnings=tuple(notes))
