# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The paper's figures, Table II, ``metrics.json`` and ``report.md`` from analysed bags.

:func:`analyze` takes :class:`~clutch_actuator.analysis.bagdata.BagData`
objects, describes each once (:mod:`.description`: closed loop or not, ground
truth, engagements, which quantities move, the time origin) and writes into one
folder:

* ``metrics.json``: per bag its description, its KPIs over the whole recording
  (``overall``) and per engagement (``engagements``, see :mod:`.engagement`;
  a KPI that does not apply is null), plus Table II, the figures written and
  those skipped with the reason;
* PNG figures (matplotlib, Agg canvas), each drawn only when the description
  meets the needs it declares (``FIG*_NEEDS``), from what a rig measures
  (:mod:`.rig`), with the simulator's ground truth beside it when the bag has it:

  - ``<bag>_fig13.png``, Fig. 13: open-loop tests (the reference does not move):
    (a) voltage and motor position vs time; (b) worm-shaft friction hysteresis
    from the motor side (encoder and motor current), and from ``actuator_state``;
  - ``fig14.png``, Fig. 14: clutch torque vs stroke, every slipping sample of
    every bag (stroke from the encoder through N_g from the detected kiss
    point, against the output-shaft torque sensor) with a fitted
    piecewise-linear characteristic and the model's mu R_c F_n(x_p);
  - ``<bag>_fig15.png``, Fig. 15: free-motion tracking (closed loop, no engagement);
  - ``<bag>_e<k>_fig16.png``, Fig. 16: a forward engagement (closed loop);
  - ``<bag>_e<k>_fig17.png``, Fig. 17: a reverse engagement;
  - ``table2.png``: Table II, max power of the forward and reverse engagements
    beside the paper's 1460 W and 297.5 W;

* ``report.md``: the bags and what they hold, the KPI tables, Table II, the
  figures with a description each and the figures that were skipped, with the
  reason.

Times are seconds from the recording's first sample; engagement figures count
from the launch command.
"""

from dataclasses import dataclass, field
import json
import math
from pathlib import Path

from clutch_actuator.analysis.bagdata import signals
from clutch_actuator.analysis.description import describe
from clutch_actuator.analysis.engagement import (
    analyze_bag, JERK_ORDER, JERK_WINDOW, LOCKUP_DWELL, relative_signals, SLIP_THRESHOLD)
from clutch_actuator.analysis.jsonable import jsonable
from clutch_actuator.analysis.legend import legend_entries
from clutch_actuator.analysis.rig import (
    engagement_stroke, friction_model, SMOOTH_WINDOW, worm_friction_from_motor,
    worm_friction_truth)
import numpy as np

#: Table II of the paper: maximum power during the engagement [W].
PAPER_TABLE2 = {'forward': ('Self-energizing', 1460.0),
                'reverse': ('Self de-energizing', 297.5)}

FIG_SIZE = (9.0, 6.5)
DPI = 110
MAX_POINTS = 4000       # scatter points per bag in Fig. 13(b)


class Skipped(Exception):
    """A figure cannot be drawn from this bag; the message says why."""


@dataclass
class FigureInfo:
    """
    A written figure.

    :param file: PNG file name
    :param figure: the paper's figure (``Fig. 13``)
    :param bag: the bag's key, or ``all``
    :param title: short title
    :param description: what it shows, for report.md
    :param time_range_s: [first, last] time of its time axis [s], or None (no time axis)
    :param time_from: what that time counts from: ``recording`` (its first sample) or
        ``launch`` (the engagement's LAUNCH command)
    :param sources: ``rig`` (drawn from what a rig measures) and ``ground truth``
        (actuator_state drawn beside it)
    """

    file: str
    figure: str
    bag: str
    title: str
    description: str
    time_range_s: object = None
    time_from: object = None
    sources: list = field(default_factory=lambda: ['rig'])


# -- Helpers ------------------------------------------------------------------------

def _save(fig, out, name):
    fig.savefig(out / name, format='png')
    return name


def _thin(n, limit=MAX_POINTS):
    """Return indices of at most ``limit`` evenly spread samples out of ``n``."""
    if n <= limit:
        return np.arange(n)
    return np.linspace(0, n - 1, limit).astype(int)


def _fmt(value, spec='{:.3g}'):
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return '-'
    if isinstance(value, str):
        return value
    return spec.format(value)


# -- Fig. 14 fit ------------------------------------------------------------------

class PiecewiseLinear:
    """A continuous piecewise-linear curve through (0, 0) given by its knots."""

    def __init__(self, knots_x, knots_y):
        """
        Store the knots.

        :param knots_x: increasing knot positions, the first 0
        :param knots_y: values at the knots, the first 0
        """
        self.knots_x = np.asarray(knots_x, dtype=float)
        self.knots_y = np.asarray(knots_y, dtype=float)

    def __call__(self, x):
        """Evaluate the curve (linear extrapolation past the last knot)."""
        x = np.asarray(x, dtype=float)
        kx, ky = self.knots_x, self.knots_y
        y = np.interp(x, kx, ky)
        slope = (ky[-1] - ky[-2]) / (kx[-1] - kx[-2])
        return np.where(x > kx[-1], ky[-1] + slope * (x - kx[-1]), y)


def _hat_fit(x, y, kx):
    """Least-squares values at the knots ``kx`` (the first fixed at 0); return (values, sse)."""
    n = kx.size - 1
    basis = np.empty((x.size, n))
    for j in range(1, n + 1):
        unit = np.zeros(n + 1)
        unit[j] = 1.0
        basis[:, j - 1] = np.interp(x, kx, unit)
    coeffs, *_ = np.linalg.lstsq(basis, y, rcond=None)
    residual = basis @ coeffs - y
    return np.concatenate([[0.0], coeffs]), float(residual @ residual)


def _knots(u, xmax):
    """Map free parameters to knots 0 < k_1 < ... < xmax (gaps of at least 2 % of xmax)."""
    inner = np.sort(np.clip(np.asarray(u, dtype=float), 0.02, 0.98))
    for i in range(1, inner.size):
        inner[i] = max(inner[i], inner[i - 1] + 0.02)
    return np.concatenate([[0.0], np.minimum(inner, 0.98) * xmax, [xmax]])


def fit_torque_characteristic(stroke, torque, segments=4):
    """
    Fit T_c(x_p) as a continuous piecewise-linear curve through the kiss point (0, 0).

    Assumption 2 of the paper: F_n, and so T_c = mu R_c F_n, is piecewise linear in
    x_p. The values at the knots come from linear least squares on hat functions;
    the positions of the inner knots from minimising that fit's squared error
    (``scipy.optimize.minimize``, Nelder-Mead, from evenly spread knots).

    :param stroke: x_p [m] (> 0, the slipping samples)
    :param torque: clutch torque [N*m]
    :param segments: number of linear segments
    :return: :class:`PiecewiseLinear`
    """
    from scipy.optimize import minimize
    x, y = np.asarray(stroke, dtype=float), np.asarray(torque, dtype=float)
    ok = np.isfinite(x) & np.isfinite(y) & (x > 0.0)
    x, y = x[ok], y[ok]
    if x.size < 2 * segments + 1:
        raise ValueError(f'{x.size} points are too few to fit {segments} segments')
    xmax = float(x.max())
    if segments > 1:
        idx = _thin(x.size, 5000)
        xs, ys = x[idx], y[idx]
        start = np.linspace(0.0, 1.0, segments + 1)[1:-1]
        best = minimize(lambda u: _hat_fit(xs, ys, _knots(u, xmax))[1], start,
                        method='Nelder-Mead',
                        options={'xatol': 1e-4, 'fatol': 1e-12, 'maxiter': 300 * segments})
        kx = _knots(best.x, xmax)
    else:
        kx = np.array([0.0, xmax])
    values, _ = _hat_fit(x, y, kx)
    return PiecewiseLinear(kx, values)


# -- What each figure needs ------------------------------------------------------------
#
# A need is a function of the bag's BagDescription that returns None when it is met,
# else the reason the figure is not drawn.

def closed_loop(desc):
    """Need: position control (the reference moves)."""
    return None if desc.closed_loop else f'not closed loop: {desc.closed_loop_why}'


def open_loop(desc):
    """Need: an open-loop test (the reference does not move)."""
    return None if not desc.closed_loop else \
        f'a closed-loop run, not an open-loop test ({desc.closed_loop_why})'


def no_engagement(desc):
    """Need: a recording without engagements (free motion)."""
    return None if not desc.engagements else \
        f'the bag holds {len(desc.engagements)} engagement(s) (see Figs. 16 and 17)'


def coupled(desc):
    """Need: the motor drives the actuator (not a test of the motor alone)."""
    return 'the worm shaft is not coupled: ' + desc.setup_why if desc.setup == 'motor' \
        else None


def has(*names):
    """Need: these signals are in the bag."""
    def need(desc):
        missing = [n for n in names if n not in desc.signals]
        return None if not missing else f'no {", ".join(missing)} in the bag'
    return need


def moving(*names):
    """Need: these signals are in the bag and move."""
    def need(desc):
        missing = has(*names)(desc)
        if missing:
            return missing
        still = [desc.motion[n].why_not() for n in names
                 if n in desc.motion and not desc.motion[n].moves]
        return '; '.join(still) if still else None
    return need


def unmet(needs, desc):
    """Return the reasons of the needs that are not met, joined ('' if all are met)."""
    return '; '.join(r for r in (need(desc) for need in needs) if r)


#: Per bag: figure -> needs. Engagement figures need an engagement of their direction.
FIG13_NEEDS = (open_loop, moving('voltage', 'position'))
FIG13B_RIG_NEEDS = (coupled, moving('position'), has('effort'))
FIG13B_TRUTH_NEEDS = (has('plate_velocity', 'link_torque', 'plate_angle'),
                      moving('plate_velocity'))
FIG15_NEEDS = (closed_loop, no_engagement, moving('position'), has('voltage'))
FIG16_NEEDS = (closed_loop, has('position', 'reference', 'error', 'input_speed',
                                'output_speed', 'disk_speed'))
FIG17_NEEDS = (has('input_speed', 'output_speed', 'disk_speed'),)
FIG14_RIG_NEEDS = (has('position', 'effort', 'output_torque', 'input_speed', 'output_speed'),)
FIG14_TRUTH_NEEDS = (has('stroke', 'output_torque', 'input_speed', 'output_speed'),)


# -- Figures ------------------------------------------------------------------------

def _legend(fig, axes, where='outside lower center', ncols=4):
    """Draw one legend for the figure from the labelled artists of all its axes."""
    handles, labels = legend_entries(axes)
    if handles:
        fig.legend(handles, labels, loc=where, ncols=min(ncols, len(handles)),
                   fontsize='small', markerscale=3)


def _time_range(t):
    return [float(t[0]), float(t[-1])] if len(t) else None


def fig13(bag, stem, s, desc, out):
    """Draw Fig. 13: open-loop voltage and motor position, worm-shaft friction hysteresis."""
    why = unmet(FIG13_NEEDS, desc)
    if why:
        raise Skipped(why)
    skipped = []
    rig = truth = None
    why_rig = unmet(FIG13B_RIG_NEEDS, desc)
    if not why_rig:
        try:
            rig = worm_friction_from_motor(s, bag.params)
        except ValueError as err:
            why_rig = str(err)
        else:
            if rig['plate_speed'].size < 20:
                why_rig = ('fewer than 20 samples with the plate moving freely in its '
                           'clearance, away from voltage steps')
                rig = None
    if why_rig:
        skipped.append(('Fig. 13(b)', stem, 'from the rig signals: ' + why_rig))
    if desc.ground_truth:
        why_truth = unmet(FIG13B_TRUTH_NEEDS, desc)
        if not why_truth:
            truth = worm_friction_truth(s, bag.params)
            if truth['plate_speed'].size < 20:
                why_truth = 'the plate never moved freely between the stops'
                truth = None
        if why_truth:
            skipped.append(('Fig. 13(b)', stem, 'ground truth: ' + why_truth))
    panels = [p for p in (rig, truth) if p is not None]
    fig = _make_figure((9.0, 9.5 if panels else 6.0))
    grid = fig.add_gridspec(3 if panels else 2, max(1, len(panels)))
    ax_v = fig.add_subplot(grid[0, :])
    ax_p = fig.add_subplot(grid[1, :], sharex=ax_v)
    t = s['t']
    ax_v.plot(t, s['voltage'], label='input voltage V_s')
    ax_v.set_ylabel('voltage [V]')
    ax_v.set_title('(a) open-loop voltage input and motor position')
    ax_p.plot(t, s['position'], color='C1', label='motor position theta_m (encoder)')
    ax_p.set_ylabel('motor position [rad]')
    ax_p.set_xlabel('time from the start of the recording [s]')
    axes = [ax_v, ax_p]
    text = ('Fig. 13(a): the open-loop voltage applied to the motor amplifier and the '
            'motor position from the Hall encoder (145 count/rad), against the time from '
            'the first sample of the recording.')
    first = None
    for k, (data, source) in enumerate((d, src) for d, src in ((rig, 'rig'), (truth, 'truth'))
                                       if d is not None):
        ax = fig.add_subplot(grid[2, k], sharey=first)
        first = first or ax
        idx = _thin(data['plate_speed'].size)
        w, f, up = data['plate_speed'][idx], data['friction'][idx], data['accelerating'][idx]
        ax.scatter(w[up], f[up], s=4, color='C0', label='speeding up')
        ax.scatter(w[~up], f[~up], s=4, color='C3', label='slowing down')
        span = np.linspace(float(w.min()), float(w.max()), 200)
        ax.plot(span, friction_model(span, bag.params), 'k--', linewidth=0.9,
                label='params: T_ca+- + b_a omega_a')
        ax.set_xlabel('actuation plate speed omega_a [rad/s]')
        ax.set_ylabel('worm-shaft friction T_fa [N*m]')
        ax.set_title('(b) from the encoder and motor current' if source == 'rig' else
                     '(b) ground truth (actuator_state)')
        axes.append(ax)
    for ax in axes:
        ax.grid(True, alpha=0.3)
    _legend(fig, axes)
    if rig is not None:
        left = ', '.join(f'{n} {why}' for why, n in rig['left_out'].items() if n)
        text += (' Fig. 13(b), from the rig signals: the worm-shaft friction seen from the '
                 'motor, T_fa = N_g (k_t i_m - T_fm(omega_m) - J_m domega_m/dt) - T_rs - '
                 'J_a domega_m/dt / N_g, with the encoder speed and acceleration from a '
                 f'Savitzky-Golay filter ({SMOOTH_WINDOW * 1e3:.0f} ms, cubic) and the '
                 'motor friction T_fm of the params, against the plate speed omega_m / N_g; '
                 f'{rig["plate_speed"].size} samples, left out: {left or "none"}. The dashed '
                 "line is the params' Coulomb and viscous levels.")
    if truth is not None:
        text += (' Beside it the ground truth: T_fa = T_a - T_rs - J_a domega_a/dt from '
                 'actuator_state (link torque, plate angle and speed; end stops left out).')
    if not panels:
        text += ' Fig. 13(b) not drawn: ' + '; '.join(why for _, _, why in skipped) + '.'
    fig.suptitle(f'Fig. 13: open-loop identification test ({stem})')
    name = _save(fig, out, f'{stem}_fig13.png')
    info = FigureInfo(name, 'Fig. 13', stem, 'Open-loop test', text, _time_range(t),
                      'recording', sources=['rig'] + (['ground truth'] if truth else []))
    return [info], skipped


def _make_figure(size):
    from matplotlib.figure import Figure
    return Figure(figsize=size, dpi=DPI, layout='constrained')


def fig14_points(bag, s, desc, result):
    """
    Return the slipping samples of a bag for Fig. 14 from the rig, and from the truth.

    :return: dict with ``rig`` and ``truth`` entries, each (stroke [m], |torque| [N*m],
        reverse) or None, ``why`` (skip reasons by source) and ``kiss`` (the kiss point
        used per engagement)
    """
    out = {'rig': None, 'truth': None, 'why': {}, 'kiss': []}
    status = bag.topic('engagement_status')
    if not desc.engagements:
        out['why']['rig'] = 'no engagement in the bag'
        return out
    slip_ok = np.abs(s['slip']) > SLIP_THRESHOLD if 'slip' in s else None
    why = unmet(FIG14_RIG_NEEDS, desc)
    if not why:
        t_status = desc.rel(status.stamp_ns)
        stroke, kiss = engagement_stroke(s, t_status, status, result['engagements'],
                                         bag.params)
        out['kiss'] = kiss
        inside = np.zeros(s['t'].size, dtype=bool)
        for eng in result['engagements']:
            inside |= (s['t'] >= eng['approach_time_s']) & (s['t'] <= eng['end_time_s'])
        keep = inside & (stroke > 0.0) & slip_ok & np.isfinite(s['output_torque'])
        if np.count_nonzero(keep) < 10:
            why = 'no slipping samples past the kiss point'
        else:
            out['rig'] = (stroke[keep], np.abs(s['output_torque'][keep]),
                          s['input_speed'][keep] < 0.0)
    if why:
        out['why']['rig'] = why
    if desc.ground_truth:
        why = unmet(FIG14_TRUTH_NEEDS, desc)
        if not why:
            keep = (s['stroke'] > 0.0) & slip_ok & np.isfinite(s['output_torque'])
            if 'phase' in s:
                keep &= s['phase'] == 1
            if np.count_nonzero(keep) < 10:
                why = 'no slipping samples past the kiss point'
            else:
                out['truth'] = (s['stroke'][keep], np.abs(s['output_torque'][keep]),
                                s['input_speed'][keep] < 0.0)
        if why:
            out['why']['truth'] = why
    return out


def fig14(points, params, out):
    """Draw Fig. 14 from the points of every bag; return (FigureInfo, fit) or raise Skipped."""
    rig = [(bag, p['rig']) for bag, p in points if p['rig'] is not None]
    truth = [(bag, p['truth']) for bag, p in points if p['truth'] is not None]
    if not rig:
        raise Skipped('no bag has slipping samples with the encoder, motor current and '
                      'output torque')
    x = np.concatenate([p[0] for _, p in rig])
    y = np.concatenate([p[1] for _, p in rig])
    try:
        fit = fit_torque_characteristic(x, y)
    except ValueError as err:
        raise Skipped(str(err)) from None
    fig = _make_figure((8.5, 6.0))
    ax = fig.add_subplot()
    grid = np.linspace(0.0, float(x.max()), 200)
    c = params.clutch
    model = c.friction_coefficient * c.radius * np.interp(grid, c.stroke_points,
                                                          c.normal_force_points)
    ax.plot(grid * 1e3, model, color='0.55', linewidth=3.0, alpha=0.6, zorder=1,
            label='model mu R_c F_n(x_p) (params)')
    ax.plot(grid * 1e3, fit(grid), 'k--', linewidth=1.0, zorder=3,
            label=f'fitted to the rig points (piecewise linear, {fit.knots_x.size - 1} '
                  'segments)')
    markers = iter(('o', 's', '^', 'D', 'v', 'P'))
    for bag, (px, py, rev) in rig:
        idx = _thin(px.size, 600)
        marker = next(markers, 'o')
        for mask, label, color in ((~rev[idx], 'forward slip', 'C0'),
                                   (rev[idx], 'reverse slip', 'C1')):
            if mask.any():
                ax.scatter(px[idx][mask] * 1e3, py[idx][mask], s=14, marker=marker,
                           facecolors='none', edgecolors=color, linewidths=0.8, zorder=4,
                           label=f'rig: encoder stroke, {bag} ({label})')
    for bag, (px, py, rev) in truth:
        idx = _thin(px.size, 300)
        ax.scatter(px[idx] * 1e3, py[idx], s=4, color='C2', alpha=0.7, zorder=2,
                   label=f'ground truth stroke (actuator_state), {bag}')
    ax.set_xlabel('clutch actuator stroke x_p [mm]')
    ax.set_ylabel('clutch torque |T_c| [N*m]')
    ax.set_title('Fig. 14: clutch torque characteristic T_c(x_p)')
    ax.grid(True, alpha=0.3)
    _legend(fig, [ax], ncols=2)
    name = _save(fig, out, 'fig14.png')
    knots = ', '.join(f'{kx * 1e3:.2f} mm: {ky:.1f} N*m'
                      for kx, ky in zip(fit.knots_x, fit.knots_y))
    text = ('Clutch torque against the actuator stroke while the clutch slips (|slip| > '
            f'{SLIP_THRESHOLD} rad/s past the kiss point): the output-shaft torque sensor '
            'against the stroke from the encoder, x_p = gamma_2 ((theta_m - theta_kiss) / '
            'N_g - N_g k_t i_m / k_a) with the kiss point the supervisor detected '
            '(open markers, every bag, magnitudes), the characteristic T_c(x_p) fitted to '
            'them by linear least squares as a continuous piecewise-linear curve through '
            f'the kiss point (knots {knots}), and the model curve of the params. ')
    if truth:
        text += ("Green dots: the same samples against the simulator's stroke "
                 '(actuator_state), for comparison. ')
    text += 'The sensor includes the output hub inertia torque.'
    info = FigureInfo(name, 'Fig. 14', 'all', 'Clutch torque characteristic', text,
                      sources=['rig'] + (['ground truth'] if truth else []))
    return info, fit


def fig15(bag, stem, s, desc, result, out):
    """Draw Fig. 15: free-motion tracking (reference, position) and the input voltage."""
    why = unmet(FIG15_NEEDS, desc)
    if why:
        raise Skipped(why)
    t = s['t']
    fig = _make_figure(FIG_SIZE)
    axes = fig.subplots(2, 1, sharex=True)
    axes[0].plot(t, s['reference'], 'k--', label='reference theta_md')
    axes[0].plot(t, s['position'], color='C0', label='motor position theta_m')
    axes[0].set_ylabel('motor position [rad]')
    axes[0].set_title('(a) position tracking control')
    axes[1].plot(t, s['voltage'], color='C2', label='input voltage V_s')
    axes[1].set_ylabel('voltage [V]')
    axes[1].set_xlabel('time from the start of the recording [s]')
    axes[1].set_title('(b) control input voltage')
    for ax in axes:
        ax.grid(True, alpha=0.3)
    _legend(fig, axes)
    fig.suptitle(f'Fig. 15: sliding-mode position control in free motion ({stem})')
    name = _save(fig, out, f'{stem}_fig15.png')
    rms = result['overall'].get('tracking_rms_rad') if result['overall'] else None
    text = ('Free-motion position control: the reference and the measured motor position '
            '(a), and the voltage of the controller (b), saturated at the 12 V supply while '
            f'the initial error is large. Tracking RMS after settling: {_fmt(rms)} rad.')
    return [FigureInfo(name, 'Fig. 15', stem, 'Free-motion tracking', text,
                       _time_range(t), 'recording')]


def _events(ax, eng):
    """Mark launch, kiss and lock-up (seconds from the launch) on an axis."""
    marks = [('launch_time_s', 'launch', ':'), ('kiss_time_s', 'kiss point', '--'),
             ('lockup_time_s', 'lock-up', '-.')]
    for key, label, style in marks:
        value = eng.get(key)
        if value is not None:
            ax.axvline(value - eng['launch_time_s'], color='0.4', linestyle=style,
                       linewidth=0.9, label=label)


def fig16(bag, stem, s, desc, eng, out):
    """Draw Fig. 16 for one forward engagement."""
    why = unmet(FIG16_NEEDS, desc)
    if why:
        raise Skipped(why)
    mask = _window(s, eng)
    t = s['t'][mask] - eng['launch_time_s']
    fig = _make_figure((9.0, 10.5))
    axes = fig.subplots(4, 1, sharex=True)
    axes[0].plot(t, s['reference'][mask], 'k--', label='reference theta_md')
    axes[0].plot(t, s['position'][mask], color='C0', label='motor position theta_m')
    axes[0].set_ylabel('motor position [rad]')
    axes[0].set_title('(a) clutch positioning')
    axes[1].plot(t, s['error'][mask], color='C3', label='tracking error e_m')
    axes[1].set_ylabel('error [rad]')
    axes[1].set_title('(b) motor position tracking error')
    _speed_panels(axes[2], axes[3], t, s, mask, 'cd')
    _finish(fig, axes, eng)
    fig.suptitle(f'Fig. 16: clutch engagement by actuator positioning ({stem}, '
                 f'engagement {eng["index"]})')
    name = _save(fig, out, f'{stem}_e{eng["index"]}_fig16.png')
    text = (f'Engagement {eng["index"]} of {stem} (forward, self-energizing), time from the '
            'launch command: motor position and reference (a), tracking error (b), input '
            'and output shaft speeds (c) and the inertia disk speed (d); dotted: launch, '
            'dashed: kiss point '
            f'({_fmt(eng.get("kiss_time_from_launch_s"), "{:.3f}")} s), dash-dotted: '
            f'lock-up ({_fmt(eng.get("lockup_time_from_launch_s"), "{:.3f}")} s). Max power '
            f'{_fmt(eng.get("max_power_w"), "{:.0f}")} W, slip energy '
            f'{_fmt(eng.get("slip_energy_j"), "{:.0f}")} J.')
    return [FigureInfo(name, 'Fig. 16', stem, f'Engagement {eng["index"]}', text,
                       _time_range(t), 'launch')]


def _speed_panels(ax_shafts, ax_disk, t, s, mask, letters):
    """Draw the shaft-speed and inertia-disk-speed panels of Figs. 16 and 17."""
    ax_shafts.plot(t, s['input_speed'][mask], label='input shaft (engine side)')
    ax_shafts.plot(t, s['output_speed'][mask], label='output shaft')
    ax_shafts.set_ylabel('speed [rad/s]')
    ax_shafts.set_title(f'({letters[0]}) input and output shaft speed')
    ax_disk.plot(t, s['disk_speed'][mask], color='C4', label='inertia disk')
    ax_disk.set_ylabel('speed [rad/s]')
    ax_disk.set_title(f'({letters[1]}) equivalent inertia disk speed')
    ax_disk.set_xlabel('time from the launch command [s]')


def _finish(fig, axes, eng):
    """Mark the engagement's events, add grids and one legend for the figure."""
    for ax in axes:
        _events(ax, eng)
        ax.grid(True, alpha=0.3)
    _legend(fig, axes)


def fig17(bag, stem, s, desc, eng, out):
    """Draw Fig. 17 for one reverse engagement."""
    why = unmet(FIG17_NEEDS, desc)
    if why:
        raise Skipped(why)
    mask = _window(s, eng)
    t = s['t'][mask] - eng['launch_time_s']
    fig = _make_figure(FIG_SIZE)
    axes = fig.subplots(2, 1, sharex=True)
    _speed_panels(axes[0], axes[1], t, s, mask, 'ab')
    _finish(fig, axes, eng)
    fig.suptitle(f'Fig. 17: reverse rotation, self-de-energizing ({stem}, '
                 f'engagement {eng["index"]})')
    name = _save(fig, out, f'{stem}_e{eng["index"]}_fig17.png')
    sync = eng.get('lockup_time_from_launch_s')
    text = (f'Engagement {eng["index"]} of {stem} with the engine turning backwards '
            '(de-energizing), time from the launch command: input and output shaft speeds '
            '(a) and the inertia disk speed (b). ' +
            ('The clutch never locks up within the recording' if sync is None else
             f'Lock-up {sync:.3f} s after the launch') +
            f'; max power {_fmt(eng.get("max_power_w"), "{:.0f}")} W, slip energy '
            f'{_fmt(eng.get("slip_energy_j"), "{:.0f}")} J.')
    return [FigureInfo(name, 'Fig. 17', stem, f'Engagement {eng["index"]}', text,
                       _time_range(t), 'launch')]


def table2_rows(results):
    """Return the Table II rows: one per engagement with a max power, case by direction."""
    rows = []
    for bag_name, result in results.items():
        for eng in result['engagements']:
            if eng.get('max_power_w') is None or eng.get('direction') is None:
                continue
            label, paper = PAPER_TABLE2[eng['direction']]
            rows.append({'case': eng['direction'], 'label': label, 'paper_w': paper,
                         'max_power_w': eng['max_power_w'], 'bag': bag_name,
                         'engagement': eng['index'],
                         'ratio_to_paper': eng['max_power_w'] / paper})
    return rows


def table2_figure(rows, out):
    """Draw Table II as bars with their values: measured max power beside the paper's."""
    if not rows:
        raise Skipped('no engagement with shaft speeds and output torque')
    fig = _make_figure((7.5, 4.8))
    ax = fig.add_subplot()
    labels = [f'{r["label"]}\n{r["bag"]} #{r["engagement"]}' for r in rows]
    xs = np.arange(len(rows))
    ours = ax.bar(xs - 0.2, [r['max_power_w'] for r in rows], 0.4, label='this analysis')
    paper = ax.bar(xs + 0.2, [r['paper_w'] for r in rows], 0.4, label='paper, Table II')
    ax.bar_label(ours, fmt='%.0f W', fontsize='small', padding=2)
    ax.bar_label(paper, fmt='%g W', fontsize='small', padding=2)
    ax.margins(y=0.15)
    ax.set_xticks(xs, labels, fontsize='small')
    ax.set_ylabel('max transmitted power [W]')
    ax.set_title('Table II: performance of engagement tests (max power)')
    ax.legend(loc='upper right')
    ax.grid(True, axis='y', alpha=0.3)
    name = _save(fig, out, 'table2.png')
    text = ('Maximum transmitted power max |T_out * omega_out| of each engagement beside '
            "the paper's Table II (1460 W self-energizing, 297.5 W self-de-energizing).")
    return FigureInfo(name, 'Table II', 'all', 'Max power', text)


def _window(s, eng):
    t = s['t']
    end = eng.get('end_time_s')
    return (t >= eng['launch_time_s']) & ((t <= end) if end is not None else True)


# -- The whole report ----------------------------------------------------------------

def _unique_stems(bags):
    """Return a file-name-safe, unique key per bag (its name, numbered if repeated)."""
    seen, out = {}, []
    for bag in bags:
        stem = ''.join(ch if ch.isalnum() or ch in '-_.' else '_' for ch in bag.name) or 'bag'
        n = seen.get(stem, 0)
        seen[stem] = n + 1
        out.append(stem if n == 0 else f'{stem}_{n + 1}')
    return out


def _engagement_figures(bag, key, s, desc, result, out, figures, skipped):
    engagements = result['engagements']
    if not engagements:
        why = ('no engagement in the bag (no engagement_status leaving DISENGAGED for '
               'APPROACH)')
        skipped.append(('Fig. 16', key, why))
        skipped.append(('Fig. 17', key, why))
        return
    if not any(e['direction'] != 'reverse' for e in engagements):
        skipped.append(('Fig. 16', key, 'no forward engagement (see Fig. 17)'))
    if not any(e['direction'] == 'reverse' for e in engagements):
        skipped.append(('Fig. 17', key, 'no reverse engagement (the input shaft never '
                        'turns backwards)'))
    for eng in engagements:
        label, draw = ('Fig. 17', fig17) if eng['direction'] == 'reverse' else \
            ('Fig. 16', fig16)
        try:
            figures.extend(draw(bag, key, s, desc, eng, out))
        except Skipped as err:
            skipped.append((label, f'{key} #{eng["index"]}', str(err)))


def analyze(bags, out, settle_time=0.5, errors=(), metrics_file='metrics.json'):
    """
    Analyse bags and write the metrics, report.md and the figures into ``out``.

    Each bag is described once (:func:`~clutch_actuator.analysis.description.describe`);
    each figure is drawn when the description meets its needs, else listed as skipped
    with the reason. Times are seconds from the recording's first sample (engagement
    figures: from the launch command).

    :param bags: list of :class:`~clutch_actuator.analysis.bagdata.BagData`
    :param out: output folder (created)
    :param settle_time: see :func:`~clutch_actuator.analysis.engagement.analyze_bag`
    :param errors: (path, message) of inputs that could not be read, listed in the report
    :param metrics_file: name of the JSON file with the metrics
    :return: the metrics dict written to metrics.json
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    results, figures, skipped, per_bag = {}, [], [], {}
    points = []
    for bag, key in zip(bags, _unique_stems(bags)):
        raw = signals(bag)
        desc = describe(bag, raw)
        s = relative_signals(raw, desc)
        result = analyze_bag(bag, settle_time=settle_time, description=desc, s=raw)
        results[key] = result
        per_bag[key] = (bag, desc)
        try:
            info, more = fig13(bag, key, s, desc, out)
            figures.extend(info)
            skipped.extend(more)
        except Skipped as err:
            skipped.append(('Fig. 13', key, str(err)))
        try:
            figures.extend(fig15(bag, key, s, desc, result, out))
        except Skipped as err:
            skipped.append(('Fig. 15', key, str(err)))
        _engagement_figures(bag, key, s, desc, result, out, figures, skipped)
        found = fig14_points(bag, s, desc, result)
        points.append((key, found))
        for source, why in found['why'].items():
            skipped.append(('Fig. 14', key, why if source == 'rig' else
                            f'ground truth: {why}'))
        result['kiss_points_rad'] = {str(i): v for i, v in found['kiss']}
    fit = None
    try:
        info, fit = fig14(points, bags[0].params if bags else None, out)
        figures.append(info)
    except Skipped as err:
        skipped.append(('Fig. 14', 'all', str(err)))
    rows = table2_rows(results)
    try:
        figures.append(table2_figure(rows, out))
    except Skipped as err:
        skipped.append(('Table II', 'all', str(err)))
    order = ['Fig. 13', 'Fig. 13(b)', 'Fig. 14', 'Fig. 15', 'Fig. 16', 'Fig. 17', 'Table II']
    figures.sort(key=lambda f: order.index(f.figure))
    skipped.sort(key=lambda item: order.index(item[0]))
    metrics = {
        'bags': {key: {'path': str(bag.path), 'storage': bag.storage,
                       'duration_s': bag.duration_s, 'messages': bag.message_count,
                       'topics': {name: {'type': kind, 'messages': n}
                                  for name, (kind, n) in sorted(bag.topic_counts.items())},
                       'params': bag.params_source, 'notes': list(bag.notes),
                       'description': desc.as_dict(),
                       'time_origin': _origin_text(desc),
                       'overall': results[key]['overall'],
                       'engagements': results[key]['engagements'],
                       'kiss_points_rad': results[key].get('kiss_points_rad', {})}
                 for key, (bag, desc) in per_bag.items()},
        'table2': rows,
        'torque_characteristic': None if fit is None else {
            'stroke_m': fit.knots_x.tolist(), 'torque_nm': fit.knots_y.tolist(),
            'stroke_source': 'encoder through N_g from the detected kiss point'},
        'figures': [{'file': f.file, 'figure': f.figure, 'bag': f.bag,
                     'time_range_s': f.time_range_s, 'time_from': f.time_from,
                     'sources': list(f.sources)} for f in figures],
        'skipped': [{'figure': fig, 'bag': bag, 'reason': why} for fig, bag, why in skipped],
        'errors': [{'path': str(p), 'error': msg} for p, msg in errors],
        'settings': {'slip_threshold_rad_s': SLIP_THRESHOLD, 'lockup_dwell_s': LOCKUP_DWELL,
                     'jerk_savgol_window_s': JERK_WINDOW, 'jerk_savgol_order': JERK_ORDER,
                     'settle_time_s': settle_time,
                     'encoder_savgol_window_s': SMOOTH_WINDOW},
    }
    (out / metrics_file).write_text(json.dumps(jsonable(metrics), indent=2) + '\n')
    (out / 'report.md').write_text(markdown(metrics, figures, skipped))
    return metrics


def _origin_text(desc):
    """Return the time origin as text: a UTC date for wall-clock stamps, else sim time."""
    import datetime
    seconds = desc.origin_ns / 1e9
    if seconds > 1e8:       # after 1973: a wall clock
        when = datetime.datetime.fromtimestamp(seconds, datetime.timezone.utc)
        return when.isoformat(timespec='milliseconds')
    return f'{seconds:.3f} s (simulated clock)'


ENGAGEMENT_COLUMNS = [
    ('direction', 'direction', '{}'), ('launch_time_s', 'launch [s]', '{:.3f}'),
    ('kiss_time_s', 'kiss [s]', '{:.3f}'), ('kiss_time_from_launch_s', 'kiss - launch [s]',
                                            '{:.3f}'),
    ('lockup_time_s', 'lock-up [s]', '{:.3f}'),
    ('lockup_time_from_launch_s', 'lock-up - launch [s]', '{:.3f}'),
    ('slip_energy_j', 'slip energy [J]', '{:.1f}'), ('max_power_w', 'max power [W]', '{:.0f}'),
    ('max_jerk_rad_s3', 'max jerk [rad/s^3]', '{:.3g}'),
    ('peak_current_a', 'peak current [A]', '{:.2f}'),
    ('tracking_rms_rad', 'RMS error [rad]', '{:.4f}'),
    ('time_saturated_s', 'saturated [s]', '{:.3f}'), ('max_voltage_v', 'max voltage [V]',
                                                      '{:.2f}'),
    ('final_state', 'final state', '{}')]

OVERALL_COLUMNS = [
    ('kiss_time_s', 'kiss [s]', '{:.3f}'), ('sync_time_s', 'lock-up [s]', '{:.3f}'),
    ('tracking_rms_rad', 'RMS error [rad]', '{:.4f}'),
    ('steady_state_error_rad', 'steady error [rad]', '{:.4f}'),
    ('max_power_w', 'max power [W]', '{:.0f}'), ('slip_energy_j', 'slip energy [J]', '{:.1f}'),
    ('peak_current_a', 'peak current [A]', '{:.2f}'), ('max_voltage_v', 'max voltage [V]',
                                                       '{:.2f}'),
    ('time_saturated_s', 'saturated [s]', '{:.3f}'), ('samples', 'samples', '{}')]


def _table(header, rows):
    lines = ['| ' + ' | '.join(header) + ' |', '|' + '---|' * len(header)]
    lines.extend('| ' + ' | '.join(row) + ' |' for row in rows)
    return lines


def markdown(metrics, figures, skipped):
    """Return report.md for the metrics, the figures written and those skipped."""
    lines = ['# Analysis of recorded engagements', '']
    bags = metrics['bags']
    lines.append(f'{len(bags)} bag(s) analysed. KPIs are computed from the measured '
                 'signals (torque sensors, shaft speeds, controller state, motor current '
                 'from joint_states) with `clutch_actuator.core.kpi`; the definitions are '
                 'at the end.')
    lines.append('')
    lines.append('## Bags')
    lines.append('')
    rows = []
    for key, b in bags.items():
        topics = ', '.join(f'{name.rsplit("/", 1)[-1]} ({t["messages"]})'
                           for name, t in b['topics'].items())
        rows.append([f'`{key}`', f'`{b["path"]}`', b['storage'], f'{b["duration_s"]:.2f}',
                     str(b['messages']), topics, b['params']])
    lines += _table(['bag', 'path', 'storage', 'duration [s]', 'messages', 'topics',
                     'constants from'], rows)
    lines += ['', '## What each bag holds', '',
              'Figures and KPIs are chosen by these facts, not by the topics present. '
              'Times in this report are seconds from the time origin (the first sample).',
              '']
    rows = []
    for key, b in bags.items():
        d = b['description']
        still = ', '.join(f'{n} ({v["range"]:.2g} {v["unit"]})'
                          for n, v in d['not_moving'].items()) or '-'
        rows.append([f'`{key}`', b['time_origin'],
                     ('yes' if d['closed_loop'] else 'no') + f': {d["closed_loop_why"]}',
                     'yes' if d['ground_truth'] else 'no (rig signals only)',
                     str(d['engagements']), f'{d["setup"] or "-"}: {d["setup_why"]}', still])
    lines += _table(['bag', 'time origin', 'closed loop', 'ground truth', 'engagements',
                     'setup', 'not moving (range)'], rows)
    notes = [(key, note) for key, b in bags.items() for note in b['notes']]
    if notes:
        lines.append('')
        lines.extend(f'- `{key}`: {note}' for key, note in notes)
    if metrics['errors']:
        lines += ['', '## Not analysed', '']
        lines.extend(f'- `{e["path"]}`: {e["error"]}' for e in metrics['errors'])
    lines += ['', '## KPIs per engagement', '']
    rows = []
    for key, b in bags.items():
        for eng in b['engagements']:
            rows.append([f'`{key}`', str(eng['index'])] +
                        [_fmt(eng.get(k), fmt) for k, _, fmt in ENGAGEMENT_COLUMNS])
    if rows:
        lines += _table(['bag', '#'] + [h for _, h, _ in ENGAGEMENT_COLUMNS], rows)
    else:
        lines.append('No engagement (no engagement_status leaving DISENGAGED for APPROACH) '
                     'in any bag.')
    lines += ['', '## KPIs over each whole recording', '']
    rows = [[f'`{key}`'] + [_fmt(b['overall'].get(k), fmt) for k, _, fmt in OVERALL_COLUMNS]
            for key, b in bags.items() if b['overall']]
    lines += _table(['bag'] + [h for _, h, _ in OVERALL_COLUMNS], rows) if rows else \
        ['No samples on the sensor or controller topics.']
    lines += ['', '## Table II: maximum power during the engagement', '']
    rows = [[r['label'], f'`{r["bag"]}` #{r["engagement"]}', f'{r["max_power_w"]:.0f}',
             f'{r["paper_w"]:g}', f'{r["ratio_to_paper"]:.2f}'] for r in metrics['table2']]
    for case, (label, paper) in PAPER_TABLE2.items():
        if not any(r['case'] == case for r in metrics['table2']):
            rows.append([label, 'no such engagement recorded', '-', f'{paper:g}', '-'])
    lines += _table(['case', 'engagement', 'max P [W] (this analysis)',
                     'max P [W] (paper)', 'ratio'], rows)
    lines += ['', '## Figures', '']
    for f in figures:
        lines += [f'### {f.figure}: {f.title} ({f.bag})', '', f'![{f.figure}]({f.file})', '',
                  f.description, '']
    if not figures:
        lines += ['No figure could be drawn.', '']
    lines += ['## Skipped', '']
    if skipped:
        lines.extend(f'- {fig} ({bag}): {why}' for fig, bag, why in skipped)
    else:
        lines.append('Nothing: every figure had its data.')
    st = metrics['settings']
    lines += ['', '## Definitions', '',
              '- Engagement: from the supervisor status leaving DISENGAGED for APPROACH '
              '(a LAUNCH) to the next DISENGAGED status or the end of the bag. Times are '
              'the header stamps of the messages (simulated time in lockstep runs), in '
              'seconds from the first sample of the recording; "- launch" columns count from '
              'the LAUNCH command on engagement_command (from the status leaving DISENGAGED '
              'when the bag has no command).',
              '- A KPI that does not apply is "-" here and null in the JSON, never 0: '
              'tracking RMS, steady error and time saturated need a closed loop (a '
              'moving reference); lock-up, max power, slip energy and max jerk an '
              'engagement.',
              '- Stroke (Fig. 14) from the encoder: x_p = gamma_2 ((theta_m + half a count - '
              'theta_kiss) / N_g - N_g k_t i_m / k_a), eqs (9) and (13), theta_kiss the '
              'kiss point the supervisor detected in the engagement.',
              '- Kiss time: the first status of the engagement with kiss_point_detected.',
              f'- Lock-up time: the first time |slip| < {st["slip_threshold_rad_s"]} rad/s '
              f'holds for {st["lockup_dwell_s"]} s after the kiss; slip = input minus output '
              'shaft speed; "-" if never.',
              '- Slip energy: integral of |T_out * slip| dt (trapezoidal); max power: '
              'max |T_out * omega_out|, T_out the output-shaft torque sensor.',
              '- Max jerk: max |d^2 omega_out / dt^2| (the third derivative of the output-'
              'shaft angle), from a Savitzky-Golay filter (scipy.signal.savgol_filter, '
              f'order {st["jerk_savgol_order"]}, {st["jerk_savgol_window_s"] * 1e3:.0f} ms '
              'window) that smooths and differentiates the measured output speed in one '
              'step.',
              '- Peak current: max |joint_states effort| / k_t, with k_t from the params '
              'stored with the bag, else the defaults (actuator_state.motor_current when '
              'there is no joint_states).',
              '- RMS error: root mean square of controller_state.error over the engagement '
              f'(over a whole recording: from {st["settle_time_s"]} s after its first sample); '
              'time saturated: samples with controller_state.saturated times the median '
              'sample period.',
              '- Direction: reverse when the median input shaft speed of the engagement is '
              'negative (the self-de-energizing case), else forward.', '']
    return '\n'.join(lines)
