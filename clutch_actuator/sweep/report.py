# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The report of a parameter sweep: KPI maps, Fig. 10 from simulation, a Monte Carlo summary.

``python -m clutch_actuator.sweep.report RESULTS_DIR [--out DIR] [--x NAME] [--y NAME]
[--engage-within S]`` (the ``sweep`` executable calls :func:`write_report` when a
sweep ends). It reads the results directory (:mod:`.results`) and writes into
``--out`` (default ``RESULTS_DIR/report``), PNG figures on matplotlib's Agg canvas:

* ``map_<scenario>[_s<k>].png``: sync time, max power, slip energy and peak
  current over two swept parameters (``--x``/``--y``; by default mu and alpha when
  both are swept, else the first two of the design), one panel per KPI.

  - A grid or list design is a heatmap, one cell per pair of values. Further swept
    parameters: one figure per combination of their values while there are at most
    :data:`MAX_SLICES`, else each cell is the median over them (stated in the title).
  - A sobol, lhs or random design is a scatter colored by the KPI: every case at its
    own point and value. An interpolated map would invent values between the samples,
    across the self-locking boundary in particular, and hide where the samples are.
  - Cells (points) of cases that self-locked, did not reach ENGAGED, or diverged,
    were refused or raised are marked (hatches, markers; see the legend).
  - The releasable-locking boundary of eq. (27), mu = 2 tan(alpha) (R_c = r_p; in
    general mu R_c = 2 r_p tan(alpha), eq. (22)), is drawn when the axes are mu (or
    mu_max) and alpha; with one of them on an axis and the other fixed (the slice's
    value or the base params), a line at the critical value.
  - With one swept parameter the map becomes ``profile_<scenario>.png``, the KPIs
    against it.

* ``fig10.png``: Fig. 10 beside eq. (16): (left) the gain characteristics
  gamma_1 = mu R_c and gamma_2 = 2 r_p tan(alpha) over alpha, from the equations
  alone; (right) the torque amplification ratio Upsilon = T_c / T_a over alpha for
  the swept mu, eq. (16) as lines and the simulated ``amplification_ratio`` of the
  forward (self-energizing) cases as points. Drawn when the design sweeps alpha.
* ``montecarlo_<scenario>.png`` for a sobol, lhs or random design: the time of the
  first ENGAGED state against ``--engage-within`` and the distribution of the
  tracking RMS error. The share of launches reaching ENGAGED within that time has a
  95 % Wilson interval (``scipy.stats.binomtest``).

and ``report.md`` (the design, status counts with example reasons, the Monte Carlo
table, each figure with what it shows, the figures skipped with the reason) and
``summary.json`` (the same as data). Equations come from
:mod:`clutch_actuator.core.design`. No ROS.

Exit codes of the command: 0 report written, 2 bad input (no such directory, no
table, an unreadable table, an unknown ``--x``/``--y``); the error is one line.
"""

import argparse
from dataclasses import dataclass, field
import json
import math
from pathlib import Path
import sys
import warnings

from clutch_actuator.core.design import (
    admissible_alpha_deg, gain_characteristics, gamma2, releasable, torque_amplification)
from clutch_actuator.sweep.results import (
    load_results, RANDOM_KINDS, ResultsError, STATUSES)
import numpy as np
import yaml

PROG = 'sweep-report'
DPI = 110

#: KPIs of the maps: (column, label, unit).
MAP_KPIS = (('sync_time_s', 'sync time', 's'), ('max_power_w', 'max power', 'W'),
            ('slip_energy_j', 'slip energy', 'J'), ('peak_current_a', 'peak current', 'A'))
#: Most slices of a grid drawn as figures of their own; more are a median per cell.
MAX_SLICES = 4
#: Most cells annotated with their value.
MAX_ANNOTATED = 100
#: Scenarios whose clutch slips forward (self-energizing): the points of Fig. 10.
FORWARD_SCENARIOS = ('launch', 'release')
#: Scenarios that command a LAUNCH: the Monte Carlo share of ENGAGED.
LAUNCH_SCENARIOS = ('launch', 'reverse', 'release')
#: Default --engage-within [s from the scenario start]. The default launch plans
#: ENGAGED at 0.2 s (LAUNCH) + 5 s (approach) + 1 s (stroke) + 0.3 s (sync dwell) =
#: 6.5 s (the closed loop gives 6.65 s: sync at 6.35 s); one more stroke time (1 s)
#: covers a later kiss point or a slower synchronization under the uncertainty.
DEFAULT_ENGAGE_WITHIN = 7.5
#: Statuses that are not an outcome of the plant (the case did not run): left out
#: of the Monte Carlo share and counted beside it.
NOT_RUN = ('refused', 'error')
#: Case marks, in priority order: mark -> (hatch, marker, legend text).
MARKS = {
    'self_locked': ('xxx', 'X', 'self-locked'),
    'not_engaged': ('///', 'P', 'ENGAGED not reached'),
    'failed': ('...', 'v', 'diverged, refused or error'),
}
MU_NAMES = ('clutch.friction_coefficient', 'clutch.friction_coefficient_max')
MU_NOMINAL, MU_MAX = MU_NAMES
ALPHA_NAME = 'plate.inclined_angle_deg'
QUANTILES = (0.05, 0.25, 0.5, 0.75, 0.95)


class Skipped(Exception):
    """A figure or a part of it cannot be drawn from these results; the message says why."""


@dataclass
class FigureInfo:
    """
    A written figure.

    :param file: PNG file name
    :param kind: ``map``, ``profile``, ``fig10`` or ``montecarlo``
    :param scenario: the scenario it shows (``all`` for several)
    :param title: short title
    :param description: what it shows, for report.md
    :param data: what is drawn, as data (for summary.json)
    """

    file: str
    kind: str
    scenario: str
    title: str
    description: str
    data: dict = field(default_factory=dict)


# -- Helpers --------------------------------------------------------------------------

def _make_figure(size):
    from matplotlib.figure import Figure
    return Figure(figsize=size, dpi=DPI, layout='constrained')


def _fmt(value, spec='{:.4g}'):
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return '-'
    if isinstance(value, str):
        return value
    return spec.format(value)


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, np.ndarray)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    return obj


def _nanmedian(values):
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    return float(np.median(values)) if values.size else math.nan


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
    Return each case's mark: ``self_locked``, ``not_engaged``, ``failed`` or ``''``.

    From the status and the ``self_locked`` and ``diverged`` flags; a case with
    several gets the first of :data:`MARKS`.
    """
    status = results.columns['status']
    marks = np.full(len(results), '', dtype=object)
    failed = np.isin(status, ('diverged', 'refused', 'error'))
    if 'diverged' in results.columns:
        failed |= results.columns['diverged'].astype(bool)
    marks[failed] = 'failed'
    marks[status == 'not_engaged'] = 'not_engaged'
    locked = status == 'self_locked'
    if 'self_locked' in results.columns:
        locked |= results.columns['self_locked'].astype(bool)
    marks[locked] = 'self_locked'
    return marks


def _distinct(values):
    values = np.asarray(values, dtype=float)
    return np.unique(values[np.isfinite(values)])


def base_value(params, dotted):
    """Return the value of a dotted model parameter (``clutch.radius``) of ModelParams."""
    obj = params
    for part in dotted.split('.'):
        obj = getattr(obj, part)
    return float(obj)


def fixed_values(results, fixed):
    """
    Return ``value(dotted)``: a slice's fixed value of a model parameter, else the base.

    :param fixed: column name -> value of the swept parameters held fixed
    """
    by_dotted = {}
    for p in results.parameters:
        if p.name in fixed and p.dotted and p.dotted not in by_dotted:
            by_dotted[p.dotted] = float(fixed[p.name])

    def value(dotted):
        return by_dotted[dotted] if dotted in by_dotted else base_value(results.base, dotted)
    return value


def case_values(results, dotted, mask):
    """Return a model parameter per case of ``mask``: its swept column, else the base value."""
    for p in results.parameters:
        if p.dotted == dotted:
            return results.column(p.name)[mask].astype(float)
    return np.full(int(np.count_nonzero(mask)), base_value(results.base, dotted))


# -- Axes, slices and the boundary of eq. (27) ----------------------------------------------

def varying(results, mask):
    """Return the swept parameters that take more than one value among the cases of ``mask``."""
    return [p for p in results.parameters if _distinct(results.column(p.name)[mask]).size > 1]


def choose_axes(results, x=None, y=None, mask=None):
    """
    Return the (x, y) parameters of the maps; y (or both) None when fewer vary.

    Named ones are taken as they are (see :meth:`Results.parameter`). Otherwise mu on x
    and alpha on y when both are swept, else the first varying parameters in the
    design's order.

    :raises ResultsError: an unknown name, or x and y naming the same parameter
    """
    mask = np.ones(len(results), dtype=bool) if mask is None else mask
    xp = results.parameter(x) if x else None
    yp = results.parameter(y) if y else None
    if xp is not None and xp is yp:
        raise ResultsError(f'--x and --y name the same parameter ({xp.name})')
    free = [p for p in varying(results, mask) if p is not xp and p is not yp]
    if xp is None and yp is None:
        mu = [p for p in free if role(p) == 'mu']
        alpha = [p for p in free if role(p) == 'alpha']
        if mu and alpha:
            return mu[0], alpha[0]
    if xp is None and free:
        xp = free.pop(0)
    if yp is None and free:
        yp = free.pop(0)
    return xp, yp


def boundary_lines(xp, yp, value, xlim, ylim=None):
    """
    Return the releasable-locking boundary of eq. (27) in the axes of a map, as lines.

    Eq. (22): 1 - mu_max R_c / (2 r_p tan(alpha)) > 0; with R_c = r_p (Remark 2) eq.
    (27): mu_max < 2 tan(alpha). The same curve, with the simulated mu for mu_max, is
    where the simulated clutch self-locks (Upsilon of eq. (16) infinite). Drawn as:

    * mu and alpha on the axes: alpha_min(mu) (:func:`admissible_alpha_deg`) over a mu
      axis, or mu = gamma_2(alpha) / R_c (:func:`gamma2`) over an alpha axis;
    * only mu on an axis: a line at mu = gamma_2(alpha) / R_c for the fixed alpha;
    * only alpha on an axis: a line at alpha_min(mu_max), and one at alpha_min(mu) of
      the simulated mu when it differs.

    :param xp: the x parameter; ``yp`` the y parameter or None (a profile)
    :param value: ``value(dotted)`` of the fixed model parameters (:func:`fixed_values`)
    :param xlim: (low, high) of the x axis; ``ylim`` of the y axis
    :return: list of dicts ``label``, ``x``, ``y`` (arrays in axis units; for a line at a
        value of one axis the other's two ends, ``y`` None in a profile), ``at`` (the
        critical value for a straight line, else None), ``axis`` (``x`` or ``y``: the axis
        the critical value is on, None for a curve)
    """
    r_c, r_p = value('clutch.radius'), value('plate.pinion_radius')
    same = math.isclose(r_c, r_p, rel_tol=1e-9)
    rx, ry = role(xp), role(yp)

    def symbol(p):
        return 'mu_max' if p.dotted == MU_MAX else 'mu'

    def equation(sym):
        return f'{sym} = 2 tan(alpha) (27)' if same else f'{sym} R_c = 2 r_p tan(alpha) (22)'

    lines = []
    if {rx, ry} == {'mu', 'alpha'}:
        mu_p = xp if rx == 'mu' else yp
        if rx == 'mu':
            mu = np.linspace(max(xlim[0], 0.0), xlim[1], 400)
            lines.append({'label': 'boundary ' + equation(symbol(mu_p)), 'x': mu,
                          'y': np.asarray(admissible_alpha_deg(mu, r_c, r_p), dtype=float),
                          'at': None, 'axis': None})
        else:
            alpha = np.linspace(max(xlim[0], 0.0), min(xlim[1], 89.0), 400)
            lines.append({'label': 'boundary ' + equation(symbol(mu_p)), 'x': alpha,
                          'y': np.asarray(gamma2(alpha, r_p), dtype=float) / r_c,
                          'at': None, 'axis': None})
        return lines
    for axis, p, other in (('x', xp, ylim), ('y', yp, xlim)):
        if role(p) == 'mu':
            alpha = value(ALPHA_NAME)
            crit = gamma2(alpha, r_p) / r_c
            found = [(f'{equation(symbol(p))}: {symbol(p)} = {crit:.4g} at alpha = {alpha:g} deg',
                      crit)]
        elif role(p) == 'alpha':
            mu_max, mu = value(MU_MAX), value(MU_NOMINAL)
            crit = admissible_alpha_deg(mu_max, r_c, r_p)
            found = [(f'{equation("mu_max")}: alpha_min = {crit:.4g} deg at mu_max = {mu_max:g}',
                      crit)]
            if not math.isclose(mu, mu_max):
                at = admissible_alpha_deg(mu, r_c, r_p)
                found.append((f'the simulated mu = {mu:g} self-locks below alpha = {at:.4g} deg',
                              at))
        else:
            continue
        span = xlim if axis == 'x' else ylim
        for label, at in found:
            if span is not None and not span[0] <= at <= span[1]:
                label += ' (outside the plotted range)'
            ends = None if other is None else np.asarray(other, dtype=float)
            line = {'label': label, 'at': float(at), 'axis': axis}
            if axis == 'x':
                line.update(x=np.array([at, at]), y=ends)
            else:
                line.update(x=ends, y=np.array([at, at]))
            lines.append(line)
    return lines


def _draw_boundary(ax, lines, profile=False):
    styles = iter(('-', '--', ':'))
    for line in lines:
        style = next(styles, '-')
        if profile:
            ax.axvline(line['at'], color='tab:red', linestyle=style, linewidth=1.6,
                       label=line['label'])
        else:
            ax.plot(line['x'], line['y'], color='tab:red', linestyle=style, linewidth=2.0,
                    label=line['label'])


def slices(results, mask, others, gridded):
    """
    Return the slices of the maps: list of (fixed column -> value, case mask, title).

    A grid with at most :data:`MAX_SLICES` combinations of the other swept parameters
    gives one slice per combination; more (or a scattered design) give one slice of all
    cases, its title saying how the others are treated.
    """
    if not others:
        return [({}, mask, '')]
    names = [p.name for p in others]
    combos = sorted({tuple(results.column(n)[i] for n in names) for i in np.flatnonzero(mask)})
    if not gridded:
        return [({}, mask, 'each point one case; ' + ', '.join(names) + ' vary between them')]
    if len(combos) > MAX_SLICES:
        return [({}, mask, f'median over the {len(combos)} combinations of '
                 + ', '.join(names))]
    out = []
    for combo in combos:
        sel = mask.copy()
        for n, v in zip(names, combo):
            sel &= results.column(n) == v
        fixed = {n: float(v) for n, v in zip(names, combo)}
        out.append((fixed, sel, ', '.join(f'{n} = {v:g}' for n, v in fixed.items())))
    return out


def _edges(values):
    """Cell edges around sorted distinct values (midpoints; the ends mirrored)."""
    if values.size == 1:
        half = max(abs(values[0]) * 0.05, 0.5)
        return np.array([values[0] - half, values[0] + half])
    mid = (values[1:] + values[:-1]) / 2.0
    return np.concatenate([[2 * values[0] - mid[0]], mid, [2 * values[-1] - mid[-1]]])


def gridded(results, xp, yp, mask):
    """Return whether the cases of ``mask`` are drawn as a heatmap (grid) or a scatter."""
    if results.kind in RANDOM_KINDS:
        return False
    if results.kind in ('grid', 'list'):
        return True
    x, y = results.column(xp.name)[mask], results.column(yp.name)[mask]
    pairs = {(a, b) for a, b in zip(x, y) if math.isfinite(a) and math.isfinite(b)}
    return _distinct(x).size * _distinct(y).size <= 2 * max(len(pairs), 1)


def design_kind(results):
    """Return the design kind: the stated one, else ``grid`` or ``scattered`` from the cases."""
    if results.kind:
        return results.kind
    if not results.parameters or not len(results):
        return 'grid'
    names = [p.name for p in results.parameters]
    combos = {tuple(results.column(n)[i] for n in names) for i in range(len(results))}
    product = math.prod(_distinct(results.column(n)).size or 1 for n in names)
    return 'grid' if product <= len(combos) else 'scattered'


# -- Maps ------------------------------------------------------------------------------

def _kpi_reason(kpi, scenario, marks):
    failed = int(np.count_nonzero(marks != ''))
    return (f'{kpi} has no value in any case of scenario {scenario!r} (it does not apply'
            f', or no case got that far: {failed} of {marks.size} marked)')


def _mark_legend(fig, axes, used, scatter=False, no_value=True):
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch
    handles, labels = [], []
    for ax in axes:
        for h, label in zip(*ax.get_legend_handles_labels()):
            if label not in labels:
                handles.append(h)
                labels.append(label)
    for mark in MARKS:
        if mark not in used:
            continue
        hatch, marker, text = MARKS[mark]
        if scatter:
            handles.append(Line2D([], [], color='k', marker=marker, linestyle='none',
                                  markerfacecolor='none' if mark == 'failed' else 'k'))
        else:
            handles.append(Patch(facecolor='none', edgecolor='k', hatch=hatch))
        labels.append(text)
    if scatter:
        if no_value:
            handles.append(Line2D([], [], marker='o', linestyle='none', markerfacecolor='none',
                                  markeredgecolor='0.5'))
            labels.append('no value (KPI does not apply)')
    else:
        handles.append(Patch(facecolor='0.85', edgecolor='0.6'))
        labels.append('no value (KPI does not apply, or no case)')
    fig.legend(handles, labels, loc='outside lower center', ncols=min(3, len(handles)),
               fontsize='small')


def grid_cells(x, y, values, marks, case_ids):
    """
    Return the cells of a heatmap: distinct values, edges, medians and marks.

    :param x: x value per case; ``y`` likewise
    :param values: dict KPI -> value per case
    :param marks: mark per case (:func:`case_marks`)
    :param case_ids: case id per case
    :return: dict ``xs``, ``ys`` (distinct values), ``x_edges``, ``y_edges``, ``kpis``
        (KPI -> array [len(ys), len(xs)] of medians, NaN where no value), ``count``
        (cases per cell), ``marked`` (list of dicts ``x``, ``y``, ``mark`` (the first of
        :data:`MARKS` present), ``case_ids`` (of the marked cases of that cell))
    """
    xs, ys = _distinct(x), _distinct(y)
    ix, iy = np.searchsorted(xs, x), np.searchsorted(ys, y)
    ok = np.isfinite(x) & np.isfinite(y)
    shape = (ys.size, xs.size)
    kpis = {k: np.full(shape, np.nan) for k in values}
    count = np.zeros(shape, dtype=int)
    marked = []
    for j in range(ys.size):
        for i in range(xs.size):
            sel = ok & (ix == i) & (iy == j)
            count[j, i] = int(np.count_nonzero(sel))
            for k, v in values.items():
                kpis[k][j, i] = _nanmedian(v[sel])
            present = [m for m in MARKS if np.any(marks[sel] == m)]
            if present:
                hit = sel & (marks != '')
                marked.append({'x': float(xs[i]), 'y': float(ys[j]), 'mark': present[0],
                               'case_ids': [int(c) for c in case_ids[hit]]})
    return {'xs': xs, 'ys': ys, 'x_edges': _edges(xs), 'y_edges': _edges(ys), 'kpis': kpis,
            'count': count, 'marked': marked}


def map_figure(results, scenario, xp, yp, sel, fixed, subtitle, gridded_design, marks):
    """
    Draw the KPI map of one scenario (and slice) over two parameters.

    :param sel: mask of the cases drawn
    :param fixed: column -> value of the other swept parameters in this slice
    :param subtitle: how the other swept parameters are treated
    :param gridded_design: a heatmap (True) or a scatter (False)
    :param marks: :func:`case_marks`
    :return: (matplotlib Figure, data dict for summary.json)
    :raises Skipped: no KPI of :data:`MAP_KPIS` has a value
    """
    x, y = results.column(xp.name)[sel], results.column(yp.name)[sel]
    values = {k: results.column(k)[sel] for k, _, _ in MAP_KPIS}
    m = marks[sel]
    ids = np.asarray(results.columns['case_id'])[sel]
    skipped = {k: _kpi_reason(k, scenario, m) for k, v in values.items()
               if not np.isfinite(v).any()}
    if len(skipped) == len(MAP_KPIS):
        raise Skipped(f'no KPI of the map ({", ".join(k for k, _, _ in MAP_KPIS)}) has a value '
                      f'in scenario {scenario!r}' + (f' ({subtitle})' if subtitle else '') +
                      f'; {int(np.count_nonzero(m != ""))} of {m.size} cases marked')
    value = fixed_values(results, fixed)
    if gridded_design:
        cells = grid_cells(x, y, values, m, ids)
        xlim = (float(cells['x_edges'][0]), float(cells['x_edges'][-1]))
        ylim = (float(cells['y_edges'][0]), float(cells['y_edges'][-1]))
    else:
        cells = None
        xlim, ylim = _pad(x), _pad(y)
    lines = boundary_lines(xp, yp, value, xlim, ylim)
    fig = _make_figure((12.0, 9.5))
    axes = fig.subplots(2, 2)
    for ax, (kpi, label, unit) in zip(axes.flat, MAP_KPIS):
        ax.set_xlabel(xp.label)
        ax.set_ylabel(yp.label)
        ax.set_title(f'{label} [{unit}]')
        if kpi in skipped:
            ax.text(0.5, 0.5, f'{kpi}: no value in any case', ha='center', va='center',
                    transform=ax.transAxes)
            ax.set_xlim(*xlim)
            ax.set_ylim(*ylim)
            continue
        if gridded_design:
            _heatmap_panel(fig, ax, cells, kpi, f'{label} [{unit}]')
        else:
            _scatter_panel(fig, ax, x, y, values[kpi], m, f'{label} [{unit}]')
        _draw_boundary(ax, lines)
        ax.set_xlim(*xlim)
        ax.set_ylim(*ylim)
    used = set(m[m != ''])
    no_value = any(not np.isfinite(v).all() for k, v in values.items() if k not in skipped)
    _mark_legend(fig, axes.flat, used, scatter=not gridded_design, no_value=no_value)
    title = f'Sweep: KPI maps, scenario {scenario}'
    fig.suptitle(title + (f'\n({subtitle})' if subtitle else ''))
    data = {'x': xp.name, 'y': yp.name, 'fixed': fixed, 'display':
            'heatmap' if gridded_design else 'scatter', 'cases': int(np.count_nonzero(sel)),
            'skipped_kpis': skipped,
            'boundary': [{'label': ln['label'], 'at': ln['at'], 'axis': ln['axis']}
                         for ln in lines]}
    if cells is not None:
        data['marked_cells'] = cells['marked']
        data['x_values'] = cells['xs']
        data['y_values'] = cells['ys']
        data['medians'] = {k: v for k, v in cells['kpis'].items() if k not in skipped}
        data['cases_per_cell'] = cells['count']
    else:
        data['marked_cases'] = [{'case_id': int(c), 'mark': mk, 'x': float(a), 'y': float(b)}
                                for c, mk, a, b in zip(ids, m, x, y) if mk]
    return fig, data


def _pad(values):
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    lo, hi = (float(values.min()), float(values.max())) if values.size else (0.0, 1.0)
    span = hi - lo if hi > lo else max(abs(lo) * 0.1, 0.5)
    return lo - 0.05 * span, hi + 0.05 * span


def _heatmap_panel(fig, ax, cells, kpi, label):
    from matplotlib.patches import Rectangle
    z = cells['kpis'][kpi]
    ax.set_facecolor('0.85')
    mesh = ax.pcolormesh(cells['x_edges'], cells['y_edges'], np.ma.masked_invalid(z),
                         cmap='viridis', shading='flat', edgecolors='0.6', linewidth=0.3)
    fig.colorbar(mesh, ax=ax, label=label)
    xs, ys, xe, ye = cells['xs'], cells['ys'], cells['x_edges'], cells['y_edges']
    if xs.size * ys.size <= MAX_ANNOTATED:
        finite = z[np.isfinite(z)]
        middle = (finite.min() + finite.max()) / 2.0 if finite.size else 0.0
        hatched = {(c['x'], c['y']) for c in cells['marked']}
        for j in range(ys.size):
            for i in range(xs.size):
                if not math.isfinite(z[j, i]):
                    continue
                if (float(xs[i]), float(ys[j])) in hatched:
                    ax.text(xs[i], ys[j], f'{z[j, i]:.3g}', ha='center', va='center',
                            fontsize='x-small', color='k', zorder=4,
                            bbox={'boxstyle': 'round,pad=0.15', 'facecolor': 'w',
                                  'edgecolor': 'none', 'alpha': 0.85})
                else:
                    ax.text(xs[i], ys[j], f'{z[j, i]:.3g}', ha='center', va='center',
                            fontsize='x-small', color='k' if z[j, i] > middle else 'w')
    for cell in cells['marked']:
        i, j = int(np.searchsorted(xs, cell['x'])), int(np.searchsorted(ys, cell['y']))
        ax.add_patch(Rectangle((xe[i], ye[j]), xe[i + 1] - xe[i], ye[j + 1] - ye[j],
                               fill=False, hatch=MARKS[cell['mark']][0], edgecolor='0.15',
                               linewidth=0.0, zorder=3, gid=f'mark:{cell["mark"]}'))


def _scatter_panel(fig, ax, x, y, v, marks, label):
    finite = np.isfinite(v)
    if finite.any():
        pts = ax.scatter(x[finite], y[finite], c=v[finite], cmap='viridis', s=22,
                         edgecolors='none')
        fig.colorbar(pts, ax=ax, label=label)
    if (~finite).any():
        ax.scatter(x[~finite], y[~finite], s=22, facecolors='none', edgecolors='0.5',
                   linewidths=0.8)
    for mark, (_, marker, _) in MARKS.items():
        sel = marks == mark
        if sel.any():
            ax.scatter(x[sel], y[sel], marker=marker, s=36, linewidths=0.8,
                       facecolors='none' if mark == 'failed' else 'k', edgecolors='k',
                       gid=f'mark:{mark}')


def profile_figure(results, scenario, xp, sel, marks):
    """
    Draw the KPIs of one scenario against the only swept parameter that varies.

    Each case is a point; the line joins the medians per value; marked cases sit on the
    x axis with their marker. A line at the critical value of eq. (27) when the
    parameter is mu or alpha.

    :return: (matplotlib Figure, data dict)
    :raises Skipped: no KPI of :data:`MAP_KPIS` has a value
    """
    x = results.column(xp.name)[sel]
    m = marks[sel]
    values = {k: results.column(k)[sel] for k, _, _ in MAP_KPIS}
    skipped = {k: _kpi_reason(k, scenario, m) for k, v in values.items()
               if not np.isfinite(v).any()}
    if len(skipped) == len(MAP_KPIS):
        raise Skipped(f'no KPI of the map has a value in scenario {scenario!r}; '
                      f'{int(np.count_nonzero(m != ""))} of {m.size} cases marked')
    xs = _distinct(x)
    lines = boundary_lines(xp, None, fixed_values(results, {}), _pad(x))
    fig = _make_figure((12.0, 8.5))
    axes = fig.subplots(2, 2, sharex=True)
    for ax, (kpi, label, unit) in zip(axes.flat, MAP_KPIS):
        ax.set_title(f'{label} [{unit}]')
        ax.set_xlabel(xp.label)
        ax.set_ylabel(f'{label} [{unit}]')
        ax.grid(True, alpha=0.3)
        if kpi in skipped:
            ax.text(0.5, 0.5, f'{kpi}: no value in any case', ha='center', va='center',
                    transform=ax.transAxes)
            continue
        v = values[kpi]
        ax.plot(x, v, 'o', color='C0', markersize=3, alpha=0.6, label='case')
        ax.plot(xs, [_nanmedian(v[x == a]) for a in xs], '-', color='C0',
                label='median per value')
        for mark, (_, marker, text) in MARKS.items():
            hit = m == mark
            if hit.any():
                ax.plot(x[hit], np.zeros(int(hit.sum())), marker, color='k',
                        transform=ax.get_xaxis_transform(), clip_on=False, label=text,
                        markerfacecolor='none' if mark == 'failed' else 'k')
        _draw_boundary(ax, lines, profile=True)
        ax.set_xlim(*_pad(x))
    handles, labels = [], []
    for ax in axes.flat:
        for h, label in zip(*ax.get_legend_handles_labels()):
            if label not in labels:
                handles.append(h)
                labels.append(label)
    if handles:
        fig.legend(handles, labels, loc='outside lower center', ncols=min(3, len(handles)),
                   fontsize='small')
    fig.suptitle(f'Sweep: KPIs over {xp.name}, scenario {scenario}')
    data = {'x': xp.name, 'display': 'profile', 'cases': int(np.count_nonzero(sel)),
            'skipped_kpis': skipped, 'boundary': [{'label': ln['label'], 'at': ln['at'],
                                                   'axis': ln['axis']} for ln in lines],
            'marked_cases': [{'case_id': int(c), 'mark': mk, 'x': float(a)}
                             for c, mk, a in zip(np.asarray(results.columns['case_id'])[sel],
                                                 m, x) if mk]}
    return fig, data


# -- Fig. 10 ---------------------------------------------------------------------------

def _curve_mus(mu):
    mus = _distinct(mu)
    if mus.size <= 8:
        return mus
    return np.unique(np.round(np.linspace(mus[0], mus[-1], 5), 4))


def fig10_figure(results, marks):
    """
    Draw Fig. 10 from simulation beside eq. (16).

    Left: gamma_1 = mu R_c (the base mu_min and mu_max of Assumption 1, and each mu of
    the right panel) and gamma_2 = 2 r_p tan(alpha) over alpha
    (:func:`gain_characteristics`); the design is releasable (22) where gamma_2 lies
    above gamma_1max. Right: Upsilon = T_c / T_a of eq. (16), exact form
    (:func:`torque_amplification`), over alpha for each mu (the swept values, five over
    their range when more than eight, else the base mu), with the simulated
    ``amplification_ratio`` of the forward cases (scenarios :data:`FORWARD_SCENARIOS`)
    as points and the forward cases that self-locked on the top edge.

    :return: (matplotlib Figure, data dict with the points and their eq. (16) values)
    :raises Skipped: alpha is not swept, or no forward case measured Upsilon or self-locked
    """
    alpha_p = next((p for p in results.parameters if role(p) == 'alpha'), None)
    if alpha_p is None:
        raise Skipped(f'the design does not sweep the inclined angle alpha (model.{ALPHA_NAME})'
                      '; Fig. 10 is drawn over it')
    fwd = np.isin(results.columns['scenario'], FORWARD_SCENARIOS)
    if not fwd.any():
        raise Skipped('no case of a forward (self-energizing) scenario (' +
                      ', '.join(FORWARD_SCENARIOS) + '): eq. (16) is the forward ratio')
    if _distinct(results.column(alpha_p.name)[fwd]).size < 2:
        raise Skipped(f'{alpha_p.name} takes a single value in the forward cases')
    ups = results.column('amplification_ratio')[fwd]
    locked = marks[fwd] == 'self_locked'
    if not np.isfinite(ups).any() and not locked.any():
        raise Skipped('no forward case measured amplification_ratio (T_c / T_a while '
                      'slipping) and none self-locked: nothing from simulation to draw')
    alpha = results.column(alpha_p.name)[fwd]
    mu = case_values(results, MU_NOMINAL, fwd)
    r_c = case_values(results, 'clutch.radius', fwd)
    r_p = case_values(results, 'plate.pinion_radius', fwd)
    base = results.base
    base_rc, base_rp = base.clutch.radius, base.plate.pinion_radius
    mus = _curve_mus(mu)
    a_hi = max(30.0, float(np.nanmax(alpha)) + 2.0)
    grid = np.linspace(0.05, a_hi, 600)
    from matplotlib import colormaps
    from matplotlib.colors import Normalize
    cmap = colormaps['viridis']
    norm = Normalize(float(mus.min()), float(mus.max()) if mus.max() > mus.min()
                     else float(mus.min()) + 1e-9)

    def color(value):
        return cmap(norm(value)) if mus.size > 1 else 'C0'

    fig = _make_figure((13.0, 5.8))
    left, right = fig.subplots(1, 2)
    gains = gain_characteristics(grid, base.clutch.friction_coefficient_min,
                                 base.clutch.friction_coefficient_max, base_rc, base_rp)
    left.plot(grid, gains['gamma2'] * 1e3, color='k', linewidth=2.0,
              label=r'$\gamma_2 = 2 r_p \tan\alpha$')
    left.plot(grid, gains['gamma1_max'] * 1e3, 'k--',
              label=rf'$\gamma_{{1\max}}$ ($\mu_{{\max}}$ = '
                    f'{base.clutch.friction_coefficient_max:g})')
    left.plot(grid, gains['gamma1_min'] * 1e3, 'k:',
              label=rf'$\gamma_{{1\min}}$ ($\mu_{{\min}}$ = '
                    f'{base.clutch.friction_coefficient_min:g})')
    left.axvspan(0.0, gains['alpha_min_deg'], color='tab:red', alpha=0.12,
                 label=rf'violates (22): $\alpha$ < {gains["alpha_min_deg"]:.2f} deg')
    for k, value in enumerate(mus):
        left.axhline(value * base_rc * 1e3, color=color(value), linewidth=0.9, alpha=0.8,
                     label=r'$\gamma_1 = \mu R_c$ of the $\mu$ on the right' if k == 0 else None)
    for a in _distinct(alpha):
        left.axvline(a, color='0.6', linewidth=0.5, ymax=0.03)
    left.set(title='Fig. 10 (left): gain characteristics, eqs (15), (17), (22)',
             xlabel=r'inclined surface angle $\alpha$ [deg]', ylabel=r'gain $\gamma$ [mm]',
             xlim=(0.0, a_hi), ylim=(0.0, float(gains['gamma2'][-1]) * 1e3 * 1.05))
    left.grid(True, alpha=0.3)
    left.legend(loc='upper left', fontsize='small')

    curves = {}
    top = 100.0
    many = mus.size > 4
    for k, value in enumerate(mus):
        curve = np.asarray(torque_amplification(float(value), grid, base_rc, base_rp),
                           dtype=float)
        curves[float(value)] = curve
        shown = np.where(np.isfinite(curve) & (curve <= top * 10), curve, np.nan)
        label = (r'eq. (16), one line per $\mu$' if k == 0 else None) if many else \
            rf'eq. (16), $\mu$ = {value:g}'
        right.plot(grid, shown, color=color(value), linewidth=1.4, label=label,
                   gid=f'eq16:{float(value)!r}')
    if mus.size > 1:
        from matplotlib.cm import ScalarMappable
        fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=right,
                     label=r'friction coefficient $\mu$ [-] (lines and points)')
    finite = np.isfinite(ups)
    expected = np.asarray([torque_amplification(a, b, c, d) for a, b, c, d in
                           zip(mu, alpha, r_c, r_p)], dtype=float)
    if finite.any():
        right.scatter(alpha[finite], ups[finite], c=mu[finite] if mus.size > 1 else 'C0',
                      cmap=cmap if mus.size > 1 else None, norm=norm if mus.size > 1 else None,
                      edgecolors='k', linewidths=0.6, s=30, zorder=4,
                      label='simulation: T_c / T_a while slipping', gid='simulated')
    if locked.any():
        right.scatter(alpha[locked], np.full(int(locked.sum()), top * 0.8), marker='X',
                      color='k', s=40, zorder=5, clip_on=False,
                      label='self-locked in simulation (eq. 16: infinite)', gid='locked')
    values = np.concatenate([ups[finite], *[c[np.isfinite(c)] for c in curves.values()]])
    low = float(values[values > 0].min()) if np.any(values > 0) else 0.1
    right.set_yscale('log')
    right.set(title='Fig. 10 (right): torque amplification ratio, eq. (16) and simulation',
              xlabel=r'inclined surface angle $\alpha$ [deg]',
              ylabel=r'$\Upsilon = T_c / T_a$ [-]', xlim=(0.0, a_hi),
              ylim=(10 ** math.floor(math.log10(low)), top))
    right.grid(True, which='both', alpha=0.3)
    right.legend(loc='lower left', fontsize='small')
    fig.suptitle(f'Fig. 10 from simulation: R_c = {base_rc:g} m, r_p = {base_rp:g} m'
                 + ('' if np.allclose(r_c, base_rc) and np.allclose(r_p, base_rp)
                    else ' (lines; the points use their own R_c, r_p)'))
    ids = np.asarray(results.columns['case_id'])[fwd]
    scen = results.columns['scenario'][fwd]
    points = [{'case_id': int(c), 'scenario': s, 'mu': float(a), 'alpha_deg': float(b),
               'simulated': float(u), 'eq16': float(e),
               'deviation': float(u / e - 1.0) if math.isfinite(e) and e else None}
              for c, s, a, b, u, e in zip(ids, scen, mu, alpha, ups, expected)
              if math.isfinite(u)]
    devs = np.array([p['deviation'] for p in points if p['deviation'] is not None])
    data = {'alpha': alpha_p.name, 'mu_curves': [float(v) for v in mus], 'points': points,
            'self_locked_case_ids': [int(c) for c in ids[locked]],
            'self_locked_eq16_finite': int(np.count_nonzero(np.isfinite(expected[locked]))),
            'median_abs_deviation': float(np.median(np.abs(devs))) if devs.size else None,
            'max_abs_deviation': float(np.max(np.abs(devs))) if devs.size else None}
    return fig, data


# -- Monte Carlo ---------------------------------------------------------------------------

def monte_carlo(results, scenario, within):
    """
    Return the Monte Carlo summary of one launch scenario.

    A case reached ENGAGED in time when ``engaged_time_s`` <= ``within``. Cases
    with status ``refused`` or ``error`` did not run the plant and are left out of the
    share (counted in ``not_run``); self-locked, diverged and not engaged cases count
    as not engaged. The 95 % interval is Wilson's
    (``scipy.stats.binomtest(k, n).proportion_ci(0.95, 'wilson')``).

    :param within: the stated time [s from the scenario start]
    :return: dict ``scenario``, ``engage_within_s``, ``runs`` (n), ``engaged_in_time``
        (k), ``share``, ``ci95`` ([low, high]), ``not_run`` (status -> count),
        ``never_engaged``, ``engaged_late``, ``tracking_rms`` (``cases``, ``mean``,
        ``max``, ``quantiles`` {q: value})
    """
    from scipy.stats import binomtest
    sel = results.columns['scenario'] == scenario
    status = results.columns['status'][sel]
    ran = ~np.isin(status, NOT_RUN)
    t = results.column('engaged_time_s')[sel]
    in_time = ran & np.isfinite(t) & (t <= within)
    n, k = int(np.count_nonzero(ran)), int(np.count_nonzero(in_time))
    out = {'scenario': scenario, 'engage_within_s': float(within), 'runs': n,
           'engaged_in_time': k, 'share': None, 'ci95': None,
           'not_run': {s: int(np.count_nonzero(status == s)) for s in NOT_RUN
                       if np.any(status == s)},
           'never_engaged': int(np.count_nonzero(ran & ~np.isfinite(t))),
           'engaged_late': int(np.count_nonzero(ran & np.isfinite(t) & (t > within)))}
    if n:
        ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method='wilson')
        out.update(share=k / n, ci95=[float(ci.low), float(ci.high)])
    rms = results.column('tracking_rms_rad')[sel]
    rms = rms[ran & np.isfinite(rms)]
    out['tracking_rms'] = {'cases': int(rms.size),
                           'mean': float(rms.mean()) if rms.size else None,
                           'max': float(rms.max()) if rms.size else None,
                           'quantiles': {str(q): float(np.quantile(rms, q)) if rms.size
                                         else None for q in QUANTILES}}
    return out


def montecarlo_figure(results, summary):
    """Draw the engaged-time and tracking-error distributions of one Monte Carlo scenario."""
    scenario, within = summary['scenario'], summary['engage_within_s']
    sel = results.columns['scenario'] == scenario
    ran = ~np.isin(results.columns['status'][sel], NOT_RUN)
    t = np.where(ran, results.column('engaged_time_s')[sel], np.nan)
    rms = np.where(ran, results.column('tracking_rms_rad')[sel], np.nan)
    in_time = np.isfinite(t) & (t <= within)
    fig = _make_figure((12.0, 5.0))
    left, right = fig.subplots(1, 2)
    finite = np.isfinite(t)
    if finite.any():
        left.hist(t[finite], bins=_bins(t[finite]), color='C0')
    left.axvline(within, color='tab:red', linewidth=1.6,
                 label=f'stated time {within:g} s')
    share = summary['share']
    text = ('no case ran' if share is None else
            f'{summary["engaged_in_time"]} of {summary["runs"]} in time: {share:.1%} '
            f'(95 % Wilson {summary["ci95"][0]:.1%} to {summary["ci95"][1]:.1%}), '
            f'never ENGAGED: {summary["never_engaged"]}')
    left.set(title='time of the first ENGAGED state\n' + text,
             xlabel='time from the scenario start [s]', ylabel='cases')
    left.legend(loc='upper right', fontsize='small')
    left.grid(True, alpha=0.3)
    ok = np.isfinite(rms)
    if ok.any():
        bins = _bins(rms[ok])
        right.hist([rms[ok & in_time], rms[ok & ~in_time]], bins=bins, stacked=True,
                   color=['C0', 'C1'], label=[f'ENGAGED within {within:g} s', 'not in time'])
        styles = {'0.05': ':', '0.5': '--', '0.95': ':'}
        for q, style in styles.items():
            value = summary['tracking_rms']['quantiles'][q]
            right.axvline(value, color='k', linestyle=style, linewidth=1.0,
                          label=f'{float(q):.0%} quantile {value:.3g} rad')
        right.legend(loc='upper right', fontsize='small')
    else:
        right.text(0.5, 0.5, 'tracking_rms_rad: no value in any case', ha='center',
                   va='center', transform=right.transAxes)
    right.set(title='tracking error: RMS of e_m over each case',
              xlabel='tracking RMS error [rad]', ylabel='cases')
    right.grid(True, alpha=0.3)
    fig.suptitle(f'Monte Carlo ({results.kind}, {summary["runs"]} runs), scenario {scenario}')
    return fig


def _bins(values):
    return int(min(40, max(5, math.ceil(math.sqrt(values.size)))))


# -- Status counts and the design --------------------------------------------------------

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
                    seen[reasons[i]] = int(ids[i])
            count = int(np.count_nonzero(hit))
            out[scenario][status] = {'count': count, 'share': count / total,
                                     'examples': [{'case_id': c, 'reason': r}
                                                  for r, c in seen.items()]}
    return out


def locking_check(results, marks):
    """
    Return per scenario the self-locked cases against eq. (22) with the simulated mu.

    Predicted: ``releasable(mu, alpha, R_c, r_p)`` of :mod:`clutch_actuator.core.design`
    is False for the case's own mu (the simulated friction, in place of mu_max), alpha,
    R_c and r_p (swept columns, else the base). Observed: the case is marked
    self-locked. Only when mu or alpha is swept.

    :return: dict scenario -> {``both``, ``predicted_only``, ``observed_only``,
        ``neither`` (counts), ``observed_only_ids``, ``predicted_only_ids`` (up to 20
        case ids each)}; {} when neither mu nor alpha is swept
    """
    if not any(role(p) for p in results.parameters) or not len(results):
        return {}
    out = {}
    ids = np.asarray(results.columns['case_id'])
    for scenario in results.scenarios:
        sel = results.columns['scenario'] == scenario
        mu = case_values(results, MU_NOMINAL, sel)
        alpha = case_values(results, ALPHA_NAME, sel)
        r_c = case_values(results, 'clutch.radius', sel)
        r_p = case_values(results, 'plate.pinion_radius', sel)
        ok = np.isfinite(mu) & np.isfinite(alpha) & (alpha > 0) & (alpha < 90) & (mu >= 0)
        predicted = np.zeros(mu.size, dtype=bool)
        for radii in {(a, b) for a, b in zip(r_c[ok], r_p[ok]) if a > 0 and b > 0}:
            group = ok & (r_c == radii[0]) & (r_p == radii[1])
            predicted[group] = ~np.atleast_1d(releasable(mu[group], alpha[group], *radii))
        observed = marks[sel] == 'self_locked'
        scen_ids = ids[sel]
        out[scenario] = {
            'both': int(np.count_nonzero(predicted & observed)),
            'predicted_only': int(np.count_nonzero(predicted & ~observed)),
            'observed_only': int(np.count_nonzero(~predicted & observed)),
            'neither': int(np.count_nonzero(~predicted & ~observed)),
            'predicted_only_ids': [int(c) for c in scen_ids[predicted & ~observed][:20]],
            'observed_only_ids': [int(c) for c in scen_ids[~predicted & observed][:20]]}
    return out


def design_summary(results):
    """Return the design as data: kind, scenarios, cases, and each swept parameter's range."""
    params = []
    for p in results.parameters:
        values = _distinct(results.column(p.name))
        params.append({'name': p.name, 'model_name': p.dotted, 'unit': p.unit,
                       'description': p.description, 'distinct_values': int(values.size),
                       'min': float(values.min()) if values.size else None,
                       'max': float(values.max()) if values.size else None,
                       'spec': p.spec})
    design = results.design
    return {'kind': design_kind(results), 'kind_stated': bool(results.kind),
            'scenarios': results.scenarios, 'cases': len(results),
            'samples': design.get('samples'), 'seed': design.get('seed'),
            'base_params': design.get('base_params') or design.get('params'),
            'parameters': params}


# -- The report ---------------------------------------------------------------------------

def _save(fig, out, name):
    fig.savefig(out / name, format='png')
    return name


def _stem(text):
    return ''.join(c if c.isalnum() or c in '-_' else '_' for c in text)


def _maps(results, x, y, marks, out, figures, skipped):
    if not results.parameters:
        skipped.append(('maps', 'all', 'the table has no swept parameter column'))
        return
    for scenario in results.scenarios:
        mask = results.columns['scenario'] == scenario
        xp, yp = choose_axes(results, x, y, mask)
        if xp is not None and yp is not None:
            vx = _distinct(results.column(xp.name)[mask]).size
            vy = _distinct(results.column(yp.name)[mask]).size
            if vx < 2 or vy < 2:
                single, multi = (xp, yp) if vx < 2 else (yp, xp)
                if vx < 2 and vy < 2:
                    skipped.append(('maps', scenario, f'{xp.name} and {yp.name} take a '
                                    'single value each: nothing to map'))
                    continue
                skipped.append(('map', scenario, f'{single.name} takes a single value in '
                                f'scenario {scenario!r}: the KPIs are drawn over '
                                f'{multi.name} alone'))
                xp, yp = multi, None
        if xp is None or (yp is None and _distinct(results.column(xp.name)[mask]).size < 2):
            skipped.append(('maps', scenario, 'no swept parameter takes more than one value '
                            f'in scenario {scenario!r}'))
            continue
        if yp is None:
            _profile(results, scenario, xp, mask, marks, out, figures, skipped)
            continue
        others = [p for p in varying(results, mask) if p is not xp and p is not yp]
        grid = gridded(results, xp, yp, mask)
        parts = slices(results, mask, others, grid)
        for k, (fixed, sel, subtitle) in enumerate(parts, start=1):
            name = f'map_{_stem(scenario)}' + (f'_s{k}' if len(parts) > 1 else '') + '.png'
            try:
                fig, data = map_figure(results, scenario, xp, yp, sel, fixed, subtitle, grid,
                                       marks)
            except Skipped as err:
                skipped.append(('map', scenario, str(err)))
                continue
            _save(fig, out, name)
            for kpi, why in data['skipped_kpis'].items():
                skipped.append((f'map panel {kpi}', scenario, why))
            figures.append(FigureInfo(name, 'map', scenario, f'KPI map over {xp.name} and '
                                      f'{yp.name}' + (f' ({subtitle})' if subtitle else ''),
                                      _map_text(data, subtitle), data))


def _map_text(data, subtitle):
    kind = data['display']
    text = (f'Sync time, max power, slip energy and peak current of {data["cases"]} '
            f'case(s) over {data["x"]} (x) and {data["y"]} (y). ')
    if kind == 'heatmap':
        text += ('One cell per pair of values (its value written in it when the grid is '
                 'small); gray: no value (the KPI does not apply, or no case). Hatched '
                 'cells hold a case that self-locked (xxx), did not reach ENGAGED (///) or '
                 'diverged, was refused or raised (...). ')
        if subtitle.startswith('median'):
            text += ('The other swept parameters take more than '
                     f'{MAX_SLICES} combinations: each cell is the median over them, and '
                     'hatched when any of its cases is marked. ')
    else:
        text += ('A scattered design: each point is one case colored by its own value '
                 '(not interpolated); hollow gray: no value; markers: self-locked (X), '
                 'ENGAGED not reached (P), diverged, refused or error (v). ')
    if data['boundary']:
        text += 'Red: ' + '; '.join(b['label'] for b in data['boundary']) + '. '
    else:
        text += 'No boundary line: the axes are not mu (or mu_max) and alpha. '
    marked = data.get('marked_cells', data.get('marked_cases', []))
    text += f'{len(marked)} marked {"cell" if kind == "heatmap" else "case"}(s).'
    return text


def _profile(results, scenario, xp, mask, marks, out, figures, skipped):
    name = f'profile_{_stem(scenario)}.png'
    try:
        fig, data = profile_figure(results, scenario, xp, mask, marks)
    except Skipped as err:
        skipped.append(('profile', scenario, str(err)))
        return
    _save(fig, out, name)
    for kpi, why in data['skipped_kpis'].items():
        skipped.append((f'profile panel {kpi}', scenario, why))
    text = (f'Sync time, max power, slip energy and peak current of {data["cases"]} case(s) '
            f'against {xp.name}, the only swept parameter that varies: each case a dot, '
            'the line through the medians per value, marked cases on the x axis '
            '(X self-locked, P ENGAGED not reached, v diverged, refused or error).')
    if data['boundary']:
        text += ' Red: ' + '; '.join(b['label'] for b in data['boundary']) + '.'
    figures.append(FigureInfo(name, 'profile', scenario, f'KPIs over {xp.name}', text, data))


def _fig10(results, marks, out, figures, skipped):
    try:
        fig, data = fig10_figure(results, marks)
    except Skipped as err:
        skipped.append(('Fig. 10', 'launch', str(err)))
        return
    _save(fig, out, 'fig10.png')
    dev = data['median_abs_deviation']
    text = ('Fig. 10 of the paper from the sweep. Left, from the equations alone: the '
            'self-energizing gain gamma_2 = 2 r_p tan(alpha) and the frictional gains '
            'gamma_1 = mu R_c of the base mu_min and mu_max (black) and of each mu drawn on '
            'the right (colored); the red band violates (22). Right: the torque '
            'amplification Upsilon = T_c / T_a of eq. (16) over alpha for '
            f'mu = {", ".join(f"{m:g}" for m in data["mu_curves"])} (lines, infinite left '
            f'of mu = 2 tan(alpha)) and {len(data["points"])} simulated ratio(s) of the '
            'forward cases (points, T_c / T_a measured while slipping, colored by mu)')
    if data['self_locked_case_ids']:
        text += (f'; {len(data["self_locked_case_ids"])} forward case(s) self-locked (X on '
                 'the top edge)')
    text += '. '
    if dev is not None:
        text += (f'Simulation against eq. (16): median |deviation| {dev:.1%}, max '
                 f'{data["max_abs_deviation"]:.1%} (the simulation has the worm-shaft '
                 'friction and the return springs that (16) neglects). ')
    text += 'Reverse cases are not drawn: they slip de-energizing, not by (16).'
    figures.append(FigureInfo('fig10.png', 'fig10', 'launch', 'Fig. 10 from simulation',
                              text, data))


def _montecarlo(results, within, out, figures, skipped):
    kind = design_kind(results)
    if kind not in RANDOM_KINDS and kind != 'scattered':
        skipped.append(('Monte Carlo', 'all', f'a {kind} design, not a sample of uncertainty '
                        'ranges (sobol, lhs or random): a share of its cases is no '
                        'probability (see the maps)'))
        return {}
    out_summary = {}
    for scenario in results.scenarios:
        if scenario not in LAUNCH_SCENARIOS:
            skipped.append(('Monte Carlo', scenario, f'scenario {scenario!r} commands no '
                            'LAUNCH'))
            continue
        summary = monte_carlo(results, scenario, within)
        out_summary[scenario] = summary
        if summary['runs'] == 0:
            skipped.append(('Monte Carlo', scenario, 'no case ran the plant (all refused or '
                            'error)'))
            continue
        fig = montecarlo_figure(results, summary)
        name = f'montecarlo_{_stem(scenario)}.png'
        _save(fig, out, name)
        q = summary['tracking_rms']['quantiles']
        text = (f'Left: the time of the first ENGAGED state of the {summary["runs"]} runs of '
                f'{scenario!r} against the stated {within:g} s (red); '
                f'{summary["engaged_in_time"]} reached ENGAGED in time, '
                f'{summary["engaged_late"]} later, {summary["never_engaged"]} never. Right: '
                'the tracking RMS error per case, stacked by whether it engaged in time, '
                f'with the 5 %, 50 % and 95 % quantiles ({_fmt(q["0.05"])}, '
                f'{_fmt(q["0.5"])}, {_fmt(q["0.95"])} rad).')
        figures.append(FigureInfo(name, 'montecarlo', scenario, 'Monte Carlo: ENGAGED and '
                                  'tracking error', text, summary))
    return out_summary


def write_report(results_dir, out_dir=None, x=None, y=None,
                 engage_within=DEFAULT_ENGAGE_WITHIN):
    """
    Write the report of a sweep: figures, report.md and summary.json.

    :param results_dir: the directory the sweep wrote (``cases.parquet``, ``sweep.yaml``)
    :param out_dir: where to write (default ``results_dir/report``; created)
    :param x: the x parameter of the maps (a swept parameter's name), or None: the default
    :param y: the y parameter of the maps, or None
    :param engage_within: the stated time of the Monte Carlo share [s from the scenario
        start]
    :return: the summary written to summary.json
    :raises ResultsError: no results directory or table, an unreadable table, an unknown
        axis name
    """
    if not (isinstance(engage_within, (int, float)) and math.isfinite(engage_within)
            and engage_within > 0):
        raise ResultsError(f'engage_within {engage_within!r}: expected a time > 0 s')
    results = load_results(results_dir)
    for name in (x, y):
        if name:
            results.parameter(name)
    out = Path(out_dir) if out_dir is not None else Path(results_dir) / 'report'
    out.mkdir(parents=True, exist_ok=True)
    figures, skipped = [], []
    monte = {}
    if not len(results):
        skipped.append(('all figures', 'all', f'the table {results.table} holds no cases'))
    else:
        marks = case_marks(results)
        with warnings.catch_warnings():
            warnings.simplefilter('ignore', RuntimeWarning)
            _maps(results, x, y, marks, out, figures, skipped)
            _fig10(results, marks, out, figures, skipped)
            monte = _montecarlo(results, engage_within, out, figures, skipped)
    summary = {
        'results_dir': str(results.path), 'table': str(results.table),
        'design': design_summary(results),
        'status_counts': status_counts(results) if len(results) else {},
        'monte_carlo': monte,
        'self_locking': locking_check(results, case_marks(results)) if len(results) else {},
        'engage_within_s': float(engage_within),
        'figures': [{'file': f.file, 'kind': f.kind, 'scenario': f.scenario, 'title': f.title,
                     'data': f.data} for f in figures],
        'skipped': [{'figure': fig, 'scenario': scen, 'reason': why}
                    for fig, scen, why in skipped],
        'notes': list(results.notes),
    }
    (out / 'summary.json').write_text(json.dumps(_jsonable(summary), indent=2) + '\n')
    (out / 'report.md').write_text(markdown(summary, figures))
    return summary


def _table(header, rows):
    lines = ['| ' + ' | '.join(header) + ' |', '|' + '---|' * len(header)]
    lines.extend('| ' + ' | '.join(str(c).replace('|', '\\|') for c in row) + ' |'
                 for row in rows)
    return lines


def _spec_text(spec):
    if spec is None:
        return '-'
    if isinstance(spec, dict):
        return ', '.join(f'{k}: {v}' for k, v in spec.items())
    return yaml.safe_dump(spec, default_flow_style=True).strip()


def markdown(summary, figures):
    """Return report.md for a summary of :func:`write_report` and its figures."""
    d = summary['design']
    lines = ['# Sweep report', '',
             f'{d["cases"]} case(s) from `{summary["table"]}`; design: {d["kind"]}'
             + ('' if d['kind_stated'] else ' (not stated in sweep.yaml: inferred from the '
                'cases)') + f'; scenarios: {", ".join(d["scenarios"]) or "-"}.', '']
    lines += ['## Design', '']
    rows = [['kind', d['kind']], ['scenarios', ', '.join(d['scenarios']) or '-'],
            ['cases', d['cases']], ['samples', _fmt(d['samples'])], ['seed', _fmt(d['seed'])],
            ['base params', d['base_params'] or 'the defaults (config/clutch_actuator.yaml)']]
    lines += _table(['', ''], rows)
    lines.append('')
    if d['parameters']:
        rows = [[f'`{p["name"]}`', p['unit'] or '-', p['description'] or '-',
                 p['distinct_values'], _fmt(p['min']), _fmt(p['max']), _spec_text(p['spec'])]
                for p in d['parameters']]
        lines += _table(['swept parameter', 'unit', 'what', 'distinct values', 'min', 'max',
                         'in sweep.yaml'], rows)
    else:
        lines.append('No swept parameter column in the table.')
    lines += ['', '## Status of the cases', '']
    rows = []
    for scenario, counts in summary['status_counts'].items():
        for status, c in counts.items():
            examples = '; '.join(f'#{e["case_id"]}: {e["reason"]}' for e in c['examples'])
            rows.append([scenario, status, c['count'], f'{c["share"]:.1%}', examples or '-'])
    lines += _table(['scenario', 'status', 'cases', 'share', 'example reasons'], rows) \
        if rows else ['No cases.']
    if summary['self_locking']:
        lines += ['', '## Self-locking in simulation against eq. (22)', '',
                  "Predicted: 1 - mu R_c / (2 r_p tan alpha) <= 0 with the case's simulated "
                  'mu (eq. (22) with mu for mu_max; eq. (27) mu >= 2 tan alpha for R_c = r_p). '
                  'Observed: the case self-locked.', '']
        rows = [[scenario, c['both'], c['predicted_only'], c['observed_only'], c['neither'],
                 ', '.join(f'#{i}' for i in c['predicted_only_ids'] + c['observed_only_ids'])
                 or '-'] for scenario, c in summary['self_locking'].items()]
        lines += _table(['scenario', 'predicted and self-locked', 'predicted, did not lock',
                         'self-locked, not predicted', 'neither', 'cases that disagree'], rows)
    lines += ['', '## Monte Carlo', '']
    if summary['monte_carlo']:
        within = summary['engage_within_s']
        rows = []
        for scenario, m in summary['monte_carlo'].items():
            ci = m['ci95']
            rows.append([scenario, m['runs'], m['engaged_in_time'], _fmt(m['share'], '{:.1%}'),
                         '-' if ci is None else f'{ci[0]:.1%} to {ci[1]:.1%}',
                         m['engaged_late'], m['never_engaged'],
                         ', '.join(f'{s} {n}' for s, n in m['not_run'].items()) or '-'])
        lines.append(f'Share of launches reaching ENGAGED within {within:g} s of the scenario '
                     'start (`engaged_time_s`), with the 95 % Wilson interval. Refused and '
                     'error cases did not run the plant: they are left out of the share and '
                     'counted in the last column.')
        lines.append('')
        lines += _table(['scenario', 'runs', f'ENGAGED <= {within:g} s', 'share',
                         '95 % interval', 'later', 'never', 'not run'], rows)
        lines += ['', 'Tracking RMS error (`tracking_rms_rad`) over the cases with a value:', '']
        rows = []
        for scenario, m in summary['monte_carlo'].items():
            r = m['tracking_rms']
            rows.append([scenario, r['cases'], _fmt(r['mean'])] +
                        [_fmt(r['quantiles'][str(q)]) for q in QUANTILES] + [_fmt(r['max'])])
        lines += _table(['scenario', 'cases', 'mean [rad]'] +
                        [f'{q:.0%} [rad]' for q in QUANTILES] + ['max [rad]'], rows)
    else:
        lines.append('Not computed (see Skipped).')
    lines += ['', '## Figures', '']
    for f in figures:
        lines += [f'### {f.title} ({f.scenario})', '', f'![{f.title}]({f.file})', '',
                  f.description, '']
    if not figures:
        lines += ['No figure could be drawn.', '']
    lines += ['## Skipped', '']
    if summary['skipped']:
        lines.extend(f'- {s["figure"]} ({s["scenario"]}): {s["reason"]}'
                     for s in summary['skipped'])
    else:
        lines.append('Nothing: every figure had its data.')
    if summary['notes']:
        lines += ['', '## Notes', '']
        lines.extend(f'- {n}' for n in summary['notes'])
    lines += ['', '## How the figures are made', '',
              '- Maps: one per scenario. A grid or list design is a heatmap (cell = pair of '
              f'values); further swept parameters give one figure per combination up to '
              f'{MAX_SLICES}, else each cell is the median over them. A sobol, lhs or random '
              "design is a scatter colored by each case's own value (no interpolation "
              'across the self-locking boundary).',
              '- Marks: self-locked (status self_locked or the self_locked flag), ENGAGED '
              'not reached (status not_engaged), failed (diverged, refused, error); a cell '
              'with several shows the first.',
              '- Boundary: eq. (22) 1 - mu_max R_c / (2 r_p tan alpha) > 0, with R_c = r_p '
              'eq. (27) mu_max < 2 tan alpha (`core.design.admissible_alpha_deg`, '
              '`gamma2`); R_c, r_p and a fixed mu or alpha from the slice, else the base '
              'params.',
              '- Fig. 10: eq. (16) exact form (`core.design.torque_amplification`) with the '
              'base R_c and r_p; points: `amplification_ratio` of the launch and release '
              'cases.',
              f'- Monte Carlo (sobol, lhs, random designs): stated time default '
              f'{DEFAULT_ENGAGE_WITHIN:g} s from the scenario start (`--engage-within`): the '
              'default launch plans ENGAGED at 0.2 + 5 + 1 + 0.3 = 6.5 s (LAUNCH, approach, '
              'stroke, sync dwell), plus one stroke time of margin.', '']
    return '\n'.join(lines)


# -- Command line ---------------------------------------------------------------------------

def _positive(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected a number of seconds, got {text!r}') \
            from None
    if not math.isfinite(value) or value <= 0.0:
        raise argparse.ArgumentTypeError(f'expected a time > 0 s, got {text!r}')
    return value


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line and exit 2."""

    def error(self, message):
        """Print the error on one line and exit 2."""
        self.exit(2, f'{PROG}: error: {message}\n')


def build_parser():
    """Return the command-line parser of the report."""
    parser = _Parser(prog=PROG, description='Write the report of a parameter sweep: KPI '
                     'maps, Fig. 10 from simulation, a Monte Carlo summary, report.md and '
                     'summary.json.')
    parser.add_argument('results_dir', type=Path, help='the directory the sweep wrote')
    parser.add_argument('--out', type=Path, default=None,
                        help='output directory (default RESULTS_DIR/report)')
    parser.add_argument('--x', default=None, help='x parameter of the maps (a swept '
                        'parameter; default mu when mu and alpha are swept, else the first)')
    parser.add_argument('--y', default=None, help='y parameter of the maps')
    parser.add_argument('--engage-within', type=_positive, default=DEFAULT_ENGAGE_WITHIN,
                        metavar='S', help='stated time of the Monte Carlo share: ENGAGED at '
                        f'most S s after the scenario start (default {DEFAULT_ENGAGE_WITHIN:g})')
    return parser


def main(args=None):
    """
    Run the report command.

    :param args: arguments without the program name (default sys.argv[1:])
    :return: 0 when the report is written, 2 on bad input
    """
    try:
        opts = build_parser().parse_args(args)
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else 0
    try:
        summary = write_report(opts.results_dir, opts.out, opts.x, opts.y, opts.engage_within)
    except ResultsError as err:
        print(f'{PROG}: error: {err}', file=sys.stderr)
        return 2
    except OSError as err:
        print(f'{PROG}: error: cannot write the report: {err}', file=sys.stderr)
        return 2
    out = opts.out if opts.out is not None else opts.results_dir / 'report'
    print(f'wrote {out / "report.md"}: {len(summary["figures"])} figure(s), '
          f'{len(summary["skipped"])} skipped')
    return 0


if __name__ == '__main__':
    sys.exit(main())
