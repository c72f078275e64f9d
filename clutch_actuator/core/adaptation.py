# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
What the TCU learns about its clutch, and the small file that keeps it (ROS-free).

A production TCU adapts the engagement (kiss) point and the friction coefficient as
the clutch heats and wears, and stores them so that the next start begins from them.
:class:`LearntState` is that state; :func:`load` and :func:`save` keep it in a JSON
file whose path is a supervisor parameter.

* **Never a crash on the file**: a missing file, one that is no JSON, a wrong
  layout or a value that is not a finite number of the right type give the
  defaults (the calibration: ``supervisor.kiss_position_nominal`` and
  ``model.clutch.friction_coefficient``) and a warning that names the file and
  the problem.
* **A state outside the parameter ranges is refused** the same way (defaults and a
  warning naming the value and the range): a kiss point outside the window the
  supervisor searches (:meth:`Supervisor.kiss_window`: the nominal point plus or
  minus the search overtravel) or a friction coefficient outside
  [``friction_coefficient_min``, ``friction_coefficient_max``].
* **Saved atomically**: written to a temporary file beside it, flushed to disk,
  then renamed over the old one, so a crash while saving leaves the old state.
* **Reset**: :func:`reset` writes the defaults (the user's reset command or
  parameter clears what was learnt).
"""

from dataclasses import asdict, dataclass
import json
import math
import os
from pathlib import Path

FORMAT = 'clutch_actuator learnt clutch state'
VERSION = 1


@dataclass(frozen=True)
class LearntState:
    """
    The clutch as the TCU knows it.

    :param kiss_position: motor angle of the kiss point [rad]
    :param friction_coefficient: estimated mu [-]
    :param engagements: engagements the estimates were learnt over [-]
    """

    kiss_position: float
    friction_coefficient: float
    engagements: int = 0


def defaults(params, config):
    """Return the calibration's state: the nominal kiss point and mu, nothing learnt."""
    return LearntState(float(config.kiss_position_nominal),
                       float(params.clutch.friction_coefficient), 0)


def limits(params, config):
    """Return {field: (low, high, unit)} a learnt state must lie within."""
    c = params.clutch
    return {
        'kiss_position': (config.kiss_position_nominal - config.kiss_search_overtravel,
                          config.kiss_position_nominal + config.kiss_search_overtravel, 'rad'),
        'friction_coefficient': (c.friction_coefficient_min, c.friction_coefficient_max, '-'),
        'engagements': (0, 2 ** 63 - 1, '-'),
    }


def check(state, params, config):
    """Return why ``state`` is refused ('' when it is within the limits)."""
    for name, (lo, hi, unit) in limits(params, config).items():
        value = getattr(state, name)
        if not lo <= value <= hi:
            return f'{name} {value!r} outside [{lo:g}, {hi:g}] {unit}'
    return ''


def _parse(text):
    """Return the LearntState of a file's text; raise ValueError saying what is wrong."""
    try:
        data = json.loads(text)
    except json.JSONDecodeError as err:
        raise ValueError(f'not JSON ({err})') from None
    if not isinstance(data, dict):
        raise ValueError(f'expected an object, got {type(data).__name__}')
    if data.get('format') != FORMAT or data.get('version') != VERSION:
        raise ValueError(f'not a learnt state of version {VERSION} (format '
                         f'{data.get("format")!r}, version {data.get("version")!r})')
    values = {}
    for name, kind in (('kiss_position', float), ('friction_coefficient', float),
                       ('engagements', int)):
        value = data.get(name)
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
        if kind is int:
            ok = ok and isinstance(value, int)
        if not ok or not math.isfinite(value):
            raise ValueError(f'{name}: expected a finite {kind.__name__}, got {value!r}')
        values[name] = kind(value)
    return LearntState(**values)


def load(path, params, config):
    """
    Return ``(state, warning)``: the learnt state of ``path``, or the defaults and why.

    ``warning`` is '' when the file held a valid state. Never raises for the file's
    content or absence.

    :param path: the state file
    :param params: the supervisor's :class:`ModelParams` (the nominal mu, its bounds)
    :param config: the :class:`SupervisorConfig` (the nominal kiss point, its window)
    """
    path = Path(path)
    fallback = defaults(params, config)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        return fallback, f'{path}: no learnt clutch state yet: starting from the calibration'
    except OSError as err:
        return fallback, (f'{path}: cannot read the learnt clutch state '
                          f'({err.strerror or err}): starting from the calibration')
    try:
        text = raw.decode('utf-8')
    except UnicodeDecodeError as err:
        return fallback, (f'{path}: learnt clutch state ignored, not JSON (not UTF-8 text: '
                          f'{err.reason} at byte {err.start}): starting from the calibration')
    try:
        state = _parse(text)
    except ValueError as err:
        return fallback, (f'{path}: learnt clutch state ignored, {err}: starting from the '
                          'calibration')
    why = check(state, params, config)
    if why:
        return fallback, (f'{path}: learnt clutch state refused, {why}: starting from the '
                          'calibration')
    return state, ''


def save(path, state):
    """
    Write ``state`` to ``path`` atomically (temporary file, fsync, rename).

    :raises OSError: the directory cannot be written (the caller warns and goes on)
    """
    path = Path(path)
    tmp = path.with_name(path.name + '.tmp')
    text = json.dumps({'format': FORMAT, 'version': VERSION, **asdict(state)}, indent=2)
    with open(tmp, 'w') as stream:
        stream.write(text + '\n')
        stream.flush()
        os.fsync(stream.fileno())
    os.replace(tmp, path)


def reset(path, params, config):
    """Write the calibration's state to ``path`` (forget what was learnt); return it."""
    state = defaults(params, config)
    save(path, state)
    return state
