# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
KPI maps of a sweep over two swept parameters, with the releasable-locking boundary.

One figure per scenario (and slice), one panel per KPI of :data:`MAP_KPIS`:

* a grid or list design is a heatmap, one cell per pair of values; the other swept
  parameters give one figure per combination of their values up to
  :data:`MAX_SLICES`, else each cell is the median over them;
* a sobol, lhs or random design is a scatter colored by each case's own value: an
  interpolated map would invent values between the samples (across the
  self-locking boundary in particular) and hide where the samples are;
* cases that self-locked, did not reach ENGAGED, or diverged, were refused or
  raised are marked (:data:`~.report_data.MARKS`);
* eq. (27), mu = 2 tan(alpha) (R_c = r_p; eq. (22) in general), is drawn by
  :func:`boundary_lines`;
* with one parameter varying, :func:`profile_figure` draws the KPIs against it.
"""

import math
import textwrap

from clutch_actuator.analysis.legend import legend_entries
from clutch_actuator.core.design import admissible_alpha_deg, gamma2
from clutch_actuator.sweep.report_data import (
    ALPHA_NAME, distinct, fixed_values, MARKS, MU_MAX, MU_NOMINAL, nanmedian, plant_first,
    RANDOM_KINDS, ResultsError, role, varying)
import numpy as np

DPI = 110
#: KPIs of the maps: (column, label, unit).
MAP_KPIS = (('sync_time_s', 'sync time', 's'), ('max_power_w', 'max power', 'W'),
            ('slip_energy_j', 'slip energy', 'J'), ('peak_current_a', 'peak current', 'A'))
#: Most slices of a grid drawn as figures of their own; more are a median per cell.
MAX_SLICES = 4
#: Most cells annotated with their value.
MAX_ANNOTATED = 100
#: Most cases listed per figure in summary.json (the table holds them all).
MAX_LISTED = 1000
#: Most case ids listed per marked cell.
MAX_IDS_PER_CELL = 20


class Skipped(Exception):
    """A figure or a part of it cannot be drawn from these results; the message says why."""


def make_figure(size):
    """Return a matplotlib Figure on no display (constrained layout, the report's DPI)."""
    from matplotlib.figure import Figure
    return Figure(figsize=size, dpi=DPI, layout='constrained')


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
        mu = [p for p in plant_first(free) if role(p) == 'mu']
        alpha = [p for p in plant_first(free) if role(p) == 'alpha']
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
      axis, or mu = gamma_2(alpha) / R_c (:func:`gamma2`) over an alpha axis; when the
      axis is the simulated mu, also the design condition on the fixed mu_max, a line
      at alpha_min(mu_max) (the closed loop refuses the cases below it unless
      ``model.allow_self_locking``);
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
        if mu_p.dotted == MU_NOMINAL:
            # The design condition on mu_max (fixed here), which the closed loop enforces
            # unless model.allow_self_locking: the cases below it are refused.
            mu_max = value(MU_MAX)
            at = admissible_alpha_deg(mu_max, r_c, r_p)
            axis, span, other = ('y', ylim, xlim) if rx == 'mu' else ('x', xlim, ylim)
            label = f'design condition {equation("mu_max")} at mu_max = {mu_max:g}: ' \
                    f'alpha > {at:.4g} deg'
            if span is not None and not span[0] <= at <= span[1]:
                label += ' (outside the plotted range)'
            ends = np.asarray(other, dtype=float)
            line = {'label': label, 'at': float(at), 'axis': axis}
            if axis == 'y':
                line.update(x=ends, y=np.array([at, at]))
            else:
                line.update(x=np.array([at, at]), y=ends)
            lines.append(line)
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
        verb = 'vary' if len(names) > 1 else 'varies'
        return [({}, mask, f'each point one case; {", ".join(names)} {verb} between them')]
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
    return distinct(x).size * distinct(y).size <= 2 * max(len(pairs), 1)


def _kpi_reason(kpi, scenario, marks):
    failed = int(np.count_nonzero(marks != ''))
    if not failed:
        return (f'{kpi} has no value in any case of scenario {scenario!r} (it does not apply '
                'to this scenario; no case is marked)')
    return (f'{kpi} has no value in any case of scenario {scenario!r} (it does not apply'
            f', or no case got that far: {failed} of {marks.size} marked)')


def _mark_legend(fig, axes, used, scatter=False, no_value=True):
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch
    handles, labels = legend_entries(axes)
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
    xs, ys = distinct(x), distinct(y)
    ok = np.flatnonzero(np.isfinite(x) & np.isfinite(y))
    cell = np.searchsorted(ys, y[ok]) * xs.size + np.searchsorted(xs, x[ok])
    shape = (ys.size, xs.size)
    kpis = {k: np.full(shape, np.nan) for k in values}
    count = np.zeros(shape, dtype=int)
    marked = []
    order = np.argsort(cell, kind='stable')
    cells, starts = np.unique(cell[order], return_index=True)
    for c, members in zip(cells, np.split(ok[order], starts[1:])):
        j, i = divmod(int(c), xs.size)
        count[j, i] = members.size
        for k, v in values.items():
            kpis[k][j, i] = nanmedian(v[members])
        present = [m for m in MARKS if np.any(marks[members] == m)]
        if present:
            hit = members[marks[members] != '']
            marked.append({'x': float(xs[i]), 'y': float(ys[j]), 'mark': present[0],
                           'marked': int(hit.size),
                           'case_ids': case_ids[hit][:MAX_IDS_PER_CELL].tolist()})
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
    value = fixed_values(results, fixed, sel)
    if gridded_design:
        cells = grid_cells(x, y, values, m, ids)
        xlim = (float(cells['x_edges'][0]), float(cells['x_edges'][-1]))
        ylim = (float(cells['y_edges'][0]), float(cells['y_edges'][-1]))
    else:
        cells = None
        xlim, ylim = _pad(x), _pad(y)
    lines = boundary_lines(xp, yp, value, xlim, ylim)
    fig = make_figure((12.0, 9.5))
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
    fig.suptitle(title + ('\n' + textwrap.fill(f'({subtitle})', 120) if subtitle else ''))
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
        hit = np.flatnonzero(m != '')
        data['marked_total'] = int(hit.size)
        data['marked_cases'] = [{'case_id': ids[i], 'mark': m[i], 'x': float(x[i]),
                                 'y': float(y[i])} for i in hit[:MAX_LISTED]]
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
    small = cells['xs'].size * cells['ys'].size <= MAX_ANNOTATED
    mesh = ax.pcolormesh(cells['x_edges'], cells['y_edges'], np.ma.masked_invalid(z),
                         cmap='viridis', shading='flat', edgecolors='0.6' if small else 'face',
                         linewidth=0.3 if small else 0.0)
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
                    ax.text(xs[i], ys[j], _cell_text(z[j, i]), ha='center', va='center',
                            fontsize='x-small', color='k', zorder=4,
                            bbox={'boxstyle': 'round,pad=0.15', 'facecolor': 'w',
                                  'edgecolor': 'none', 'alpha': 0.85})
                else:
                    ax.text(xs[i], ys[j], _cell_text(z[j, i]), ha='center', va='center',
                            fontsize='x-small', color='k' if z[j, i] > middle else 'w')
    for cell in cells['marked']:
        i, j = int(np.searchsorted(xs, cell['x'])), int(np.searchsorted(ys, cell['y']))
        ax.add_patch(Rectangle((xe[i], ye[j]), xe[i + 1] - xe[i], ye[j + 1] - ye[j],
                               fill=False, hatch=MARKS[cell['mark']][0], edgecolor='0.15',
                               linewidth=0.0, zorder=3, gid=f'mark:{cell["mark"]}'))


def _cell_text(value):
    """Return a cell's value in at most about five characters (no exponent below 1e5)."""
    if 1e3 <= abs(value) < 1e5:
        return f'{value:.0f}'
    return f'{value:.3g}'


def _scatter_panel(fig, ax, x, y, v, marks, label):
    # Dense designs get smaller points and see-through outline marks, so that the
    # colors of the marked cases still show.
    size = float(np.clip(4000.0 / max(x.size, 1), 1.5, 22.0))
    dense = x.size > 2000
    finite = np.isfinite(v)
    if finite.any():
        pts = ax.scatter(x[finite], y[finite], c=v[finite], cmap='viridis', s=size,
                         edgecolors='none')
        fig.colorbar(pts, ax=ax, label=label)
    if (~finite).any():
        ax.scatter(x[~finite], y[~finite], s=size, facecolors='none', edgecolors='0.5',
                   linewidths=0.8)
    for mark, (_, marker, _) in MARKS.items():
        sel = marks == mark
        if sel.any():
            hollow = dense or mark == 'failed'
            alpha = float(np.clip(300.0 / np.count_nonzero(sel), 0.06, 1.0)) if dense else 1.0
            ax.scatter(x[sel], y[sel], marker=marker, s=max(size * 1.6, 6.0),
                       linewidths=0.4 if dense else 0.8, alpha=alpha,
                       facecolors='none' if hollow else 'k', edgecolors='k',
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
    xs = distinct(x)
    lines = boundary_lines(xp, None, fixed_values(results, {}, sel), _pad(x))
    fig = make_figure((12.0, 8.5))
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
        ax.plot(xs, [nanmedian(v[x == a]) for a in xs], '-', color='C0',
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
            'marked_total': int(np.count_nonzero(m != '')),
            'marked_cases': [{'case_id': c, 'mark': mk, 'x': float(a)} for c, mk, a in
                             list(zip(np.asarray(results.columns['case_id'])[sel], m, x))
                             if mk][:MAX_LISTED]}
    return fig, data
