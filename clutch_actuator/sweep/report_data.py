# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
A sweep's results read back: the table of cases and the design it came from.

A results directory holds ``cases.parquet`` (one Parquet file, or a directory of
part files, ``*.parquet``, read as one table; ``cases.csv`` is read when there
is no Parquet) and ``sweep.yaml``, the design. No ROS, no pandas: columns become
numpy arrays (numbers as float with NaN for null, text as ``str`` with ``''``
for null, flags as bool with null read as False).

``sweep.yaml`` is read in the form the ``sweep`` executable writes it:
``scenarios``, ``params_file`` (the base params; its ``model`` block gives the
fixed values of the boundary lines: R_c, r_p, alpha, mu), and ``design`` with
``names`` (the swept columns, in order), ``set`` and ``range`` (the options as
given, shown per parameter), ``samples``, ``design`` (sobol, lhs or random when
sampled; a grid otherwise) and ``seed``. A flat form is read too: ``kind``
(grid, list, sobol, lhs, random), ``parameters`` (a mapping name -> spec, or a
list of names or of mappings with a ``name``), ``base_params``, ``samples``,
``seed``. Every key is optional.

Without ``sweep.yaml`` (or without the names) the swept parameters are the
table's numeric columns with a dotted name that are no case, status or KPI
column. Case ids are kept as the table has them (integers or text).
"""

from dataclasses import dataclass, field
import math
from pathlib import Path

from clutch_actuator.core.config import describe, read_model_block
from clutch_actuator.core.errors import ClutchActuatorError
from clutch_actuator.core.overrides import FACTOR
from clutch_actuator.core.params import from_dict, ModelParams
from clutch_actuator.sweep.case import STATUSES  # the statuses, in the order reported
import numpy as np
import yaml

TABLE = 'cases.parquet'
TABLE_CSV = 'cases.csv'
DESIGN = 'sweep.yaml'
#: Designs whose cases sample uncertainty ranges (a Monte Carlo), not a grid.
RANDOM_KINDS = ('sobol', 'lhs', 'random')

KPI_COLUMNS = ('kiss_time_s', 'sync_time_s', 'tracking_rms_rad', 'steady_state_error_rad',
               'max_power_w', 'slip_energy_j', 'peak_current_a', 'max_voltage_v',
               'time_saturated_s', 'engaged_time_s', 'release_time_s', 'amplification_ratio')
TEXT_COLUMNS = ('scenario', 'status', 'reason', 'final_state', 'worker')
FLAG_COLUMNS = ('self_locked', 'diverged')
CASE_COLUMNS = (('case_id', 'samples', 'wall_time_s', 'sim_wall_time_s', 'attempts')
                + TEXT_COLUMNS + FLAG_COLUMNS)
REQUIRED = ('case_id', 'scenario', 'status')
#: Case marks of the figures, in priority order: mark -> (hatch, marker, legend text).
MARKS = {
    'self_locked': ('xxx', 'X', 'self-locked'),
    'not_engaged': ('///', 'P', 'ENGAGED not reached'),
    'refused': ('\\\\\\', 's', 'refused (parameters rejected)'),
    'failed': ('...', 'v', 'diverged or error'),
}
#: The model parameters of eqs (22) and (27): mu (simulated), mu_max, alpha.
MU_NAMES = ('clutch.friction_coefficient', 'clutch.friction_coefficient_max')
MU_NOMINAL, MU_MAX = MU_NAMES
ALPHA_NAME = 'plate.inclined_angle_deg'
#: The paper's symbols of the parameters its equations name (axis labels).
SYMBOLS = {'clutch.friction_coefficient': r'$\mu$',
           'clutch.friction_coefficient_max': r'$\mu_{max}$',
           'clutch.friction_coefficient_min': r'$\mu_{min}$',
           'plate.inclined_angle_deg': r'$\alpha$', 'clutch.radius': r'$R_c$',
           'plate.pinion_radius': r'$r_p$'}


class ResultsError(ClutchActuatorError):
    """A results directory cannot be read: the message names what is missing or wrong."""


@dataclass
class Parameter:
    """
    A swept parameter.

    :param name: column name, exactly as in the table (``model.clutch.radius``,
        ``plant_sim:model.drivetrain.engine_inertia``)
    :param dotted: the model parameter it names (``clutch.radius``), or None when
        it is no model parameter (a controller gain, ...)
    :param unit: unit from the parameter tree (``''`` when unknown)
    :param description: one sentence from the parameter tree (``''`` when unknown)
    :param spec: what ``sweep.yaml`` says about it (shown as it is)
    :param scales: for a factor column (``name*``, which multiplies the value the case
        would have), the model parameter it scales; ``dotted`` is then None, since the
        column's values are factors, not values of that parameter
    """

    name: str
    dotted: object = None
    unit: str = ''
    description: str = ''
    spec: object = None
    scales: object = None

    @property
    def label(self):
        """Axis label: the paper's symbol (mu, alpha), the name and the unit."""
        symbol = SYMBOLS.get(self.dotted)
        text = f'{symbol}: {self.name}' if symbol else self.name
        return f'{text} [{self.unit}]' if self.unit else text


@dataclass
class Results:
    """
    The cases of a sweep and its design.

    :param path: the results directory
    :param table: the file or directory the cases were read from
    :param columns: column name -> numpy array, one entry per case
    :param parameters: the swept parameters, in the design's order
    :param kind: the design kind (``grid``, ``sobol``, ...; ``''`` when not stated)
    :param design: ``sweep.yaml`` as read ({} when absent)
    :param base: the base ModelParams (the defaults when the design names none)
    :param notes: what was noticed while reading (duplicates, an unreadable base file)
    """

    path: Path
    table: Path
    columns: dict
    parameters: list
    kind: str = ''
    design: dict = field(default_factory=dict)
    base: object = None
    notes: list = field(default_factory=list)

    def __len__(self):
        """Return the number of cases."""
        return len(self.columns['case_id'])

    def column(self, name):
        """Return a column, or an all-NaN float column when the table has none."""
        if name in self.columns:
            return self.columns[name]
        return np.full(len(self), np.nan)

    @property
    def scenarios(self):
        """Scenario names present, in the design's order and then as they first appear."""
        present = list(dict.fromkeys(self.columns['scenario']))
        stated = [s for s in self.design.get('scenarios') or [] if s in present]
        return stated + [s for s in present if s not in stated]

    def parameter(self, name):
        """
        Return the swept parameter named ``name``.

        The exact column name, else the only one whose model name (or name) ends with
        it (``clutch.friction_coefficient`` finds ``model.clutch.friction_coefficient``).

        :raises ResultsError: no or several swept parameters match
        """
        for p in self.parameters:
            if p.name == name:
                return p
        found = [p for p in self.parameters
                 if (p.dotted and (p.dotted == name or ('model.' + p.dotted).endswith(name)))
                 or p.name.endswith(name)]
        if len(found) == 1:
            return found[0]
        swept = ', '.join(p.name for p in self.parameters) or 'none'
        what = 'matches several swept parameters' if found else 'is not a swept parameter'
        raise ResultsError(f'{name!r} {what} (swept: {swept})')


def model_name(name):
    """
    Return the model parameter a column names, or None.

    ``plant_sim:model.clutch.radius`` and ``model.clutch.radius`` name
    ``clutch.radius``; a name outside the model tree gives None.
    """
    dotted = name.split(':', 1)[1] if ':' in name else name
    if dotted.startswith('model.'):
        dotted = dotted[len('model.'):]
    return dotted if dotted in _MODEL_ROWS else None


_MODEL_ROWS = {row['name']: row for row in describe()}


def _parameter(name, spec=None):
    if name.endswith(FACTOR):
        scaled = model_name(name[:-len(FACTOR)])
        row = _MODEL_ROWS.get(scaled, {})
        what = row.get('description') or name[:-len(FACTOR)]
        return Parameter(name, None, '-', f'factor on: {what}', spec, scaled)
    dotted = model_name(name)
    row = _MODEL_ROWS.get(dotted, {})
    return Parameter(name, dotted, row.get('unit', ''), row.get('description', ''), spec)


def find_table(path):
    """
    Return the table file (or dataset directory) in a results directory.

    :raises ResultsError: the directory does not exist or holds no table
    """
    path = Path(path)
    if not path.exists():
        raise ResultsError(f'results directory {path} does not exist')
    if not path.is_dir():
        raise ResultsError(f'{path} is not a directory (expected a sweep results directory)')
    for name in (TABLE, TABLE_CSV):
        if (path / name).exists():
            return path / name
    raise ResultsError(f'{path} holds no results table ({TABLE} or {TABLE_CSV})')


def _read_arrow(table_path):
    """Read the table: a CSV, a Parquet file, or the ``*.parquet`` part files of a directory."""
    import pyarrow as pa
    try:
        if table_path.suffix == '.csv':
            from pyarrow import csv
            return csv.read_csv(table_path)
        from pyarrow import parquet
        if not table_path.is_dir():
            return parquet.read_table(table_path)
        # Part files only: a part being written is '*.parquet.tmp' until it is complete.
        parts = sorted(table_path.rglob('*.parquet'))
        if not parts:
            return pa.table({})
        return pa.concat_tables([parquet.read_table(part) for part in parts],
                                promote_options='default')
    except (OSError, pa.ArrowException) as err:
        raise ResultsError(f'cannot read {table_path}: {err}') from None


def _flag(value):
    """Return a table flag as bool: null and NaN are False, text is read as a YAML bool."""
    if isinstance(value, str):
        return value.strip().lower() in ('true', 'yes', '1')
    return bool(value) if value is not None and value == value else False


def _to_numpy(col, name):
    import pyarrow as pa
    import pyarrow.compute as pc
    kind = col.type
    if name == 'case_id':
        return np.array([_case_id(v) for v in col.to_pylist()] or [], dtype=object)
    if name in TEXT_COLUMNS or pa.types.is_string(kind) or pa.types.is_large_string(kind):
        return np.array(['' if v is None else str(v) for v in col.to_pylist()], dtype=object)
    if name in FLAG_COLUMNS or pa.types.is_boolean(kind):
        if pa.types.is_null(kind):
            return np.zeros(len(col), dtype=bool)
        return np.array([_flag(v) for v in col.to_pylist()], dtype=bool)
    if pa.types.is_null(kind):
        return np.full(len(col), np.nan)
    try:
        values = pc.fill_null(col.cast(pa.float64()), np.nan).to_numpy()
    except pa.ArrowException:
        return np.array(['' if v is None else str(v) for v in col.to_pylist()], dtype=object)
    return values


def _case_id(value):
    """Return a case id as an int when it is an integral number, else as text."""
    if isinstance(value, float) and value.is_integer():
        return int(value)
    if isinstance(value, (int, str)):
        return value
    return str(value)


def _read_design(path):
    design_path = path / DESIGN
    if not design_path.exists():
        return {}, [f"no {DESIGN}: the swept parameters are taken from the table's columns"]
    try:
        design = yaml.safe_load(design_path.read_text()) or {}
    except (OSError, yaml.YAMLError) as err:
        raise ResultsError(f'cannot read {design_path}: {err}') from None
    if not isinstance(design, dict):
        raise ResultsError(f'{design_path}: expected a mapping, got {type(design).__name__}')
    return design, []


def _sweep_block(design):
    """Return the ``design`` block the sweep executable writes ({} for the flat form)."""
    block = design.get('design')
    return block if isinstance(block, dict) else {}


def _option_specs(block, name):
    """Return the ``--set``/``--range`` texts of a parameter, e.g. ``set 0.27:0.45:10``."""
    out = []
    for option in ('set', 'range'):
        for text in block.get(option) or []:
            head, sep, tail = str(text).partition('=')
            if sep and head.strip() == name:
                out.append(f'--{option} {tail.strip()}')
    return '; '.join(out) or None


def _design_parameters(design):
    """Return (name, spec) of the parameters the design lists, in its order."""
    block = _sweep_block(design)
    if block.get('names'):
        return [(str(name), _option_specs(block, str(name))) for name in block['names']]
    listed = design.get('parameters')
    if isinstance(listed, dict):
        return list(listed.items())
    if isinstance(listed, list):
        out = []
        for item in listed:
            if isinstance(item, dict) and 'name' in item:
                out.append((str(item['name']), {k: v for k, v in item.items() if k != 'name'}))
            elif isinstance(item, str):
                out.append((item, None))
        return out
    return []


def design_facts(design):
    """
    Return what the report states of a design: kind, samples, seed and base params file.

    :param design: ``sweep.yaml`` as read (either form, see the module docstring)
    :return: dict ``kind`` (``''`` when not stated), ``samples``, ``seed``, ``base_params``
    """
    block = _sweep_block(design)
    kind = design.get('kind')
    if not kind and block:
        kind = block.get('design') if block.get('samples') else 'grid'
    return {'kind': str(kind or ''),
            'samples': design.get('samples', block.get('samples')),
            'seed': design.get('seed', block.get('seed')),
            'base_params': (design.get('base_params') or design.get('params_file')
                            or design.get('params'))}


def _base_params(path, design, notes):
    """Return the base ModelParams of the design (the defaults when none is named)."""
    base_file = design_facts(design)['base_params']
    if not base_file:
        return ModelParams()
    base_file = Path(base_file)
    if not base_file.is_absolute() and not base_file.exists():
        base_file = path / base_file
    try:
        block = read_model_block(base_file, 'sweep report')
        if isinstance(block, dict):
            block['allow_self_locking'] = True
        return from_dict(block, partial=True)
    except ClutchActuatorError as err:
        notes.append(f'base params {base_file} not used ({err}); fixed values are the '
                     'defaults')
        return ModelParams()


def load_results(path):
    """
    Read a results directory.

    Rows with the same ``case_id`` and scenario (a case written twice, by a kill
    while the sweep compacts its part files) are kept once, the first one read, as
    the sweep's own reader does.

    :param path: the directory the sweep wrote
    :return: :class:`Results`
    :raises ResultsError: no directory, no table, an unreadable table or design, a
        table without the case_id, scenario or status column
    """
    path = Path(path)
    table_path = find_table(path)
    design, notes = _read_design(path)
    arrow = _read_arrow(table_path)
    if arrow.num_columns == 0 or arrow.num_rows == 0:
        columns = {name: _to_numpy(arrow.column(name), name) for name in arrow.column_names}
        for name in REQUIRED:
            columns.setdefault(name, np.array([], dtype=object))
    else:
        missing = [name for name in REQUIRED if name not in arrow.column_names]
        if missing:
            raise ResultsError(f'{table_path}: no column {", ".join(missing)} (is it a sweep '
                               'results table?)')
        columns = {name: _to_numpy(arrow.column(name), name) for name in arrow.column_names}
    columns = _deduplicate(columns, notes)
    listed = _design_parameters(design)
    if listed:
        parameters = [_parameter(name, spec) for name, spec in listed if name in columns]
        absent = [name for name, _ in listed if name not in columns]
        if absent and len(columns['case_id']):
            notes.append(f'in {DESIGN} but not in the table: {", ".join(absent)}')
    else:
        parameters = [_parameter(name) for name in columns
                      if '.' in name and name not in CASE_COLUMNS and name not in KPI_COLUMNS]
    text = [p.name for p in parameters if columns[p.name].dtype == object]
    if text and listed:
        notes.append(f'swept but not numbers (lists or text), so on no axis: {", ".join(text)}')
    parameters = [p for p in parameters if columns[p.name].dtype != object]
    base = _base_params(path, design, notes)
    return Results(path, table_path, columns, parameters, design_facts(design)['kind'],
                   design, base, notes)


def _deduplicate(columns, notes):
    ids, scenarios = columns['case_id'], columns['scenario']
    if not len(ids):
        return columns
    first = {}
    for i, key in enumerate(zip(ids.tolist(), scenarios.tolist())):
        first.setdefault(key, i)
    if len(first) == len(ids):
        return columns
    keep = np.array(sorted(first.values()))
    notes.append(f'{len(ids) - keep.size} row(s) repeat a case already in the table (a '
                 'case written twice); the first one read is kept')
    return {name: values[keep] for name, values in columns.items()}


# -- What the report reads from the cases ----------------------------------------------------

def role(param):
    """Return ``mu``, ``alpha`` or None: what a swept parameter is for eq. (27)."""
    if param is None:
        return None
    if param.dotted in MU_NAMES:
        return 'mu'
    if param.dotted == ALPHA_NAME:
        return 'alpha'
    return None


def case_marks(results):
    """
    Return each case's mark: ``self_locked``, ``not_engaged``, ``refused``, ``failed`` or ``''``.

    From the status and the ``self_locked`` and ``diverged`` flags (``failed``: diverged
    or error); a case with several gets the first of :data:`MARKS`.
    """
    status = results.columns['status']
    marks = np.full(len(results), '', dtype=object)
    failed = np.isin(status, ('diverged', 'error'))
    if 'diverged' in results.columns:
        failed |= results.columns['diverged'].astype(bool)
    marks[failed] = 'failed'
    marks[status == 'refused'] = 'refused'
    marks[status == 'not_engaged'] = 'not_engaged'
    locked = status == 'self_locked'
    if 'self_locked' in results.columns:
        locked |= results.columns['self_locked'].astype(bool)
    marks[locked] = 'self_locked'
    return marks


def distinct(values):
    """Return the sorted distinct finite values of a float array."""
    values = np.asarray(values, dtype=float)
    return np.unique(values[np.isfinite(values)])


def nanmedian(values):
    """Return the median of the finite values, NaN when there is none."""
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    return float(np.median(values)) if values.size else math.nan


def base_value(params, dotted):
    """Return the value of a dotted model parameter (``clutch.radius``) of ModelParams."""
    obj = params
    for part in dotted.split('.'):
        obj = getattr(obj, part)
    return float(obj)


def plant_first(parameters):
    """Order parameters so that the plant's own value comes first (no node, or plant_sim)."""
    def rank(p):
        node = p.name.split(':', 1)[0] if ':' in p.name else None
        return 0 if node in (None, 'plant_sim') else 1
    return sorted(parameters, key=rank)


def fixed_values(results, fixed, mask=None):
    """
    Return ``value(dotted)`` of a model parameter held fixed in a figure.

    A slice's value (``fixed``), else a swept column that takes one value among the
    cases of ``mask`` (a ``--set NAME=V`` override), else the base params; then times
    a factor column (``NAME*``) held fixed the same way, as the closed loop applies a
    factor after every value set. A value given to the plant (no node, or
    ``plant_sim:``) wins over one given to another node.

    :param fixed: column name -> value of the swept parameters held fixed
    :param mask: the cases of the figure (default: all)
    """
    mask = np.ones(len(results), dtype=bool) if mask is None else mask

    def held(p):
        if p.name in fixed:
            return float(fixed[p.name])
        values = distinct(results.column(p.name)[mask])
        return float(values[0]) if values.size == 1 else None

    by_dotted, factors = {}, {}
    for p in plant_first(results.parameters):
        target = by_dotted if p.dotted else factors if p.scales else None
        key = p.dotted or p.scales
        if target is None or key in target:
            continue
        value = held(p)
        if value is not None:
            target[key] = value

    def value(dotted):
        base = by_dotted[dotted] if dotted in by_dotted else base_value(results.base, dotted)
        return base * factors.get(dotted, 1.0)
    return value


def case_values(results, dotted, mask):
    """
    Return a model parameter per case of ``mask``: its swept column, else the base value.

    Times the case's factor column (``NAME*``) when the design has one.
    """
    ordered = plant_first(results.parameters)
    values = next((results.column(p.name)[mask].astype(float) for p in ordered
                   if p.dotted == dotted), None)
    if values is None:
        values = np.full(int(np.count_nonzero(mask)), base_value(results.base, dotted))
    factor = next((results.column(p.name)[mask].astype(float) for p in ordered
                   if p.scales == dotted), None)
    return values if factor is None else values * factor


def varying(results, mask):
    """Return the swept parameters that take more than one value among the cases of ``mask``."""
    return [p for p in results.parameters if distinct(results.column(p.name)[mask]).size > 1]


def design_kind(results):
    """Return the design kind: the stated one, else ``grid`` or ``scattered`` from the cases."""
    if results.kind:
        return results.kind
    if not results.parameters or not len(results):
        return 'grid'
    names = [p.name for p in results.parameters]
    combos = {tuple(results.column(n)[i] for n in names) for i in range(len(results))}
    product = math.prod(distinct(results.column(n)).size or 1 for n in names)
    return 'grid' if product <= len(combos) else 'scattered'


def status_counts(results, examples=3):
    """
    Return per scenario each status's count, share and example reasons.

    :param examples: most distinct reasons listed per status
    :return: dict scenario -> status -> {``count``, ``share``, ``examples``: list of
        {``case_id``, ``reason``}}; statuses in :data:`STATUSES` order, others after
    """
    out = {}
    ids = np.asarray(results.columns['case_id'])
    reasons = results.columns.get('reason', np.full(len(results), '', dtype=object))
    for scenario in results.scenarios:
        sel = results.columns['scenario'] == scenario
        present = list(dict.fromkeys(results.columns['status'][sel]))
        order = [s for s in STATUSES if s in present]
        order += [s for s in present if s not in STATUSES]
        total = int(np.count_nonzero(sel))
        out[scenario] = {}
        for status in order:
            hit = sel & (results.columns['status'] == status)
            seen = {}
            for i in np.flatnonzero(hit):
                if reasons[i] and reasons[i] not in seen and len(seen) < examples:
                    seen[reasons[i]] = ids[i]
            count = int(np.count_nonzero(hit))
            out[scenario][status] = {'count': count, 'share': count / total,
                                     'examples': [{'case_id': c, 'reason': r}
                                                  for r, c in seen.items()]}
    return out


def design_summary(results):
    """Return the design as data: kind, scenarios, cases, and each swept parameter's range."""
    params = []
    for p in results.parameters:
        values = distinct(results.column(p.name))
        kind = bool if results.column(p.name).dtype == bool else float
        params.append({'name': p.name, 'model_name': p.dotted, 'unit': p.unit,
                       'description': p.description, 'distinct_values': int(values.size),
                       'min': kind(values.min()) if values.size else None,
                       'max': kind(values.max()) if values.size else None,
                       'spec': p.spec})
    facts = design_facts(results.design)
    return {'kind': design_kind(results), 'kind_stated': bool(results.kind),
            'scenarios': results.scenarios, 'cases': len(results),
            'samples': facts['samples'], 'seed': facts['seed'],
            'base_params': facts['base_params'], 'parameters': params}


__all__ = ['ALPHA_NAME', 'CASE_COLUMNS', 'KPI_COLUMNS', 'MARKS', 'MU_MAX', 'MU_NAMES',
           'MU_NOMINAL', 'Parameter', 'RANDOM_KINDS', 'Results', 'ResultsError', 'STATUSES',
           'base_value', 'case_marks', 'case_values', 'design_facts', 'design_kind',
           'design_summary', 'distinct', 'find_table', 'fixed_values', 'load_results',
           'model_name', 'nanmedian', 'plant_first', 'role', 'status_counts', 'varying']
