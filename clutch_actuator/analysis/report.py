# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The paper's figures, Table II, ``metrics.json`` and ``report.md`` from analysed bags.

:func:`write_report` takes :class:`~clutch_actuator.analysis.bagdata.BagData`
objects and writes into one folder:

* ``metrics.json``: per bag its KPIs over the whole recording (``overall``)
  and per engagement (``engagements``, see :mod:`.engagement`), plus Table II;
* PNG figures (matplotlib, Agg canvas), each drawn only when the bag holds the
  data it needs:

  - ``<bag>_fig13.png``, Fig. 13: open-loop tests (no position target in the
    bag): (a) voltage and motor position vs time; (b) worm-shaft friction
    hysteresis from ``actuator_state`` (needs the simulator's ground truth);
  - ``fig14.png``, Fig. 14: clutch torque vs stroke, every slipping sample of
    every bag (``actuator_state.stroke`` vs the output-shaft torque sensor)
    with a fitted piecewise-linear characteristic and the model's
    mu R_c F_n(x_p);
  - ``<bag>_fig15.png``, Fig. 15: free-motion tracking (a bag without engagements);
  - ``<bag>_e<k>_fig16.png``, Fig. 16: a forward engagement;
  - ``<bag>_e<k>_fig17.png``, Fig. 17: a reverse engagement;
  - ``table2.png``: Table II, max power of the forward and reverse engagements
    beside the paper's 1460 W and 297.5 W;

* ``report.md``: the KPI tables, Table II, the figures with a description each
  and the figures that were skipped, with the reason.
"""

from dataclasses import dataclass
import json
import math
from pathlib import Path

from clutch_actuator.analysis.bagdata import signals
from clutch_actuator.analysis.engagement import (
    analyze_bag, JERK_ORDER, JERK_WINDOW, LOCKUP_DWELL, SLIP_THRESHOLD)
import numpy as np

#: Table II of the paper: maximum power during the engagement [W].
PAPER_TABLE2 = {'forward': ('Self-energizing', 1460.0),
                'reverse': ('Self de-energizing', 297.5)}

FIG_SIZE = (9.0, 6.5)
DPI = 110
MAX_POINTS = 4000       # scatter points per bag in Fig. 13(b) and Fig. 14


class Skipped(Exception):
    """A figure cannot be drawn from this bag; the message says why."""


@dataclass
class FigureInfo:
    """A written figure: file name, paper figure, bag, title and a description."""

    file: str
    figure: str
    bag: str
    title: str
    description: str


# -- Helpers ------------------------------------------------------------------------

def _figure(rows, cols=1, size=FIG_SIZE):
    from matplotlib.figure import Figure
    fig = Figure(figsize=size, dpi=DPI, layout='constrained')
    axes = fig.subplots(rows, cols, squeeze=False)
    return fig, axes.ravel()


def _save(fig, out, name):
    fig.savefig(out / name, format='png')
    return name


def _need(s, names, what):
    missing = [n for n in names if n not in s]
    if missing:
        raise Skipped(f'no {what} in the bag (missing: {", ".join(missing)})')


def _thin(n, limit=MAX_POINTS):
    """Return indices of at most ``limit`` evenly spread samples out of ``n``."""
    if n <= limit:
        return np.arange(n)
    return np.linspace(0, n - 1, limit).astype(int)


def _events(ax, eng):
    """Mark launch, kiss and lock-up on an axis."""
    marks = [('launch_time_s', 'launch', ':'), ('kiss_time_s', 'kiss point', '--'),
             ('lockup_time_s', 'lock-up', '-.')]
    for key, label, style in marks:
        value = eng.get(key)
        if value is not None:
            ax.axvline(value, color='0.4', linestyle=style, linewidth=0.9, label=label)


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


# -- Figures ------------------------------------------------------------------------

def _worm_friction(bag, s):
    """Return (plate speed, friction torque, accelerating) of the free plate, eq. (7)."""
    need = ('plate_velocity', 'link_torque', 'plate_angle')
    _need(s, need, 'actuator_state ground truth (link_torque, plate_velocity, plate_angle)')
    p = bag.params.plate
    t, w, ta, th = s['t'], s['plate_velocity'], s['link_torque'], s['plate_angle']
    free = np.isfinite(w) & np.isfinite(ta) & (th > p.lower_stop + 1e-4) & \
        (th < min(0.0, p.upper_stop) - 1e-6)
    if 'phase' in s:
        free &= s['phase'] == 0
    if np.count_nonzero(free) < 20:
        raise Skipped('the plate never moved freely between the stops (Fig. 13(b) needs the '
                      'clearance before the kiss point)')
    accel = np.gradient(w, t)
    # J_a dw_a/dt = T_a - T_rs - T_fa in the clearance (eq. 6 with the return springs).
    spring = p.return_spring_preload + p.return_spring_rate * (th - p.lower_stop)
    friction = ta - spring - p.inertia * accel
    return w[free], friction[free], accel[free] >= 0.0


def fig13(bag, stem, s, out):
    """Draw Fig. 13: open-loop voltage and motor position, worm-shaft friction hysteresis."""
    if bag.has('position_target') or bag.has('engagement_status'):
        raise Skipped('not an open-loop test (the bag has position targets or supervisor '
                      'status: a closed-loop run)')
    _need(s, ('voltage', 'position'), 'open-loop voltage and motor position')
    try:
        hysteresis = _worm_friction(bag, s)
        why_not = None
    except Skipped as err:
        hysteresis, why_not = None, str(err)
    fig, axes = _figure(3 if hysteresis else 2, 1, (9.0, 9.0 if hysteresis else 6.0))
    t = s['t']
    axes[0].plot(t, s['voltage'], label='input voltage V_s')
    axes[0].set_ylabel('voltage [V]')
    axes[0].set_title('Fig. 13(a): open-loop voltage input')
    axes[1].plot(t, s['position'], color='C1', label='motor position (encoder)')
    axes[1].set_ylabel('motor position [rad]')
    axes[1].set_xlabel('time [s]')
    for ax in axes[:2]:
        ax.legend(loc='best')
        ax.grid(True, alpha=0.3)
    text = ('Fig. 13(a): the open-loop voltage applied to the motor amplifier and the '
            'motor position from the Hall encoder (145 count/rad).')
    if hysteresis:
        w, friction, up = hysteresis
        idx = _thin(w.size)
        ax = axes[2]
        ax.scatter(w[idx][up[idx]], friction[idx][up[idx]], s=3, label='accelerating')
        ax.scatter(w[idx][~up[idx]], friction[idx][~up[idx]], s=3, label='decelerating')
        ax.set_xlabel('actuation plate speed omega_a [rad/s]')
        ax.set_ylabel('worm-shaft friction T_fa [N*m]')
        ax.set_title('Fig. 13(b): worm-shaft friction hysteresis')
        ax.legend(loc='best')
        ax.grid(True, alpha=0.3)
        text += (' Fig. 13(b): the worm-shaft friction torque T_fa = T_a - T_rs - '
                 'J_a d(omega_a)/dt of the free plate (eq. 6 with the return springs, '
                 'from actuator_state link_torque, plate_angle and plate_velocity; samples '
                 'at the end stops left out) against the plate speed; the two Coulomb levels '
                 'and the stick band make the hysteresis loop.')
    else:
        text += f' Fig. 13(b) not drawn: {why_not}.'
    fig.suptitle(f'Fig. 13: open-loop identification test ({stem})')
    name = _save(fig, out, f'{stem}_fig13.png')
    return [FigureInfo(name, 'Fig. 13', stem, 'Open-loop test', text)]


def fig14_points(bag, s):
    """Return (stroke [m], |output torque| [N*m], direction) of the slipping samples."""
    _need(s, ('stroke', 'output_torque', 'input_speed', 'output_speed'),
          'stroke (actuator_state) with the output torque and shaft speeds')
    slipping = (s['stroke'] > 0.0) & (np.abs(s['slip']) > SLIP_THRESHOLD) & \
        np.isfinite(s['output_torque'])
    if 'phase' in s:
        slipping &= s['phase'] == 1
    if np.count_nonzero(slipping) < 10:
        raise Skipped('no slipping samples past the kiss point')
    reverse = s['input_speed'][slipping] < 0.0
    return s['stroke'][slipping], np.abs(s['output_torque'][slipping]), reverse


def fig14(points, params, out):
    """Draw Fig. 14 from the points of every bag; return (FigureInfo, fit) or raise Skipped."""
    if not points:
        raise Skipped('no bag has slipping samples with stroke and output torque')
    x = np.concatenate([p[1] for p in points])
    y = np.concatenate([p[2] for p in points])
    try:
        fit = fit_torque_characteristic(x, y)
    except ValueError as err:
        raise Skipped(str(err)) from None
    fig, (ax,) = _figure(1, 1, (8.0, 5.5))
    for i, (bag, px, py, rev) in enumerate(points):
        idx = _thin(px.size)
        for mask, label in ((~rev[idx], 'forward slip'), (rev[idx], 'reverse slip')):
            if mask.any():
                ax.scatter(px[idx][mask] * 1e3, py[idx][mask], s=3, alpha=0.5,
                           label=f'measured, {bag} ({label})')
    grid = np.linspace(0.0, float(x.max()), 200)
    ax.plot(grid * 1e3, fit(grid), 'k-.', linewidth=1.8,
            label=f'fitted characteristic (piecewise linear, {fit.knots_x.size - 1} segments)')
    c = params.clutch
    model = params.clutch.friction_coefficient * c.radius * np.interp(
        grid, c.stroke_points, c.normal_force_points)
    ax.plot(grid * 1e3, model, color='C3', linewidth=1.0,
            label='model mu R_c F_n(x_p) (params)')
    ax.set_xlabel('clutch actuator stroke x_p [mm]')
    ax.set_ylabel('clutch torque |T_c| [N*m]')
    ax.set_title('Fig. 14: clutch torque characteristic T_c(x_p)')
    ax.grid(True, alpha=0.3)
    ax.legend(loc='upper left', fontsize='small')
    name = _save(fig, out, 'fig14.png')
    knots = ', '.join(f'{kx * 1e3:.2f} mm: {ky:.1f} N*m'
                      for kx, ky in zip(fit.knots_x, fit.knots_y))
    text = ('Clutch torque against the actuator stroke while the clutch slips: the output-'
            'shaft torque sensor against actuator_state.stroke, from every bag '
            '(magnitudes; reverse slip gives negative torque), with the characteristic '
            'T_c(x_p) fitted by linear least squares as a continuous piecewise-linear curve '
            f'through the kiss point (knots {knots}), and the model curve of the params '
            'for comparison. The sensor includes the output hub inertia torque.')
    return FigureInfo(name, 'Fig. 14', 'all', 'Clutch torque characteristic', text), fit


def fig15(bag, stem, s, result, out):
    """Draw Fig. 15: free-motion tracking (reference, position) and the input voltage."""
    if result['engagements']:
        raise Skipped('the bag holds engagements (see Figs. 16 and 17), not a free-motion test')
    if bag.has('engagement_status') or not (bag.has('position_target') or
                                            bag.has('controller_state', 'reference')):
        raise Skipped('no position reference in the bag (an open-loop test)')
    _need(s, ('reference', 'position', 'voltage'), 'reference, position and voltage')
    t = s['t']
    fig, axes = _figure(2, 1)
    axes[0].plot(t, s['reference'], 'k--', label='reference theta_md')
    axes[0].plot(t, s['position'], color='C0', label='motor position theta_m')
    axes[0].set_ylabel('motor position [rad]')
    axes[0].set_title('(a) position tracking control')
    axes[1].plot(t, s['voltage'], color='C2', label='input voltage V_s')
    axes[1].set_ylabel('voltage [V]')
    axes[1].set_xlabel('time [s]')
    axes[1].set_title('(b) control input voltage')
    for ax in axes:
        ax.legend(loc='best')
        ax.grid(True, alpha=0.3)
    fig.suptitle(f'Fig. 15: sliding-mode position control in free motion ({stem})')
    name = _save(fig, out, f'{stem}_fig15.png')
    rms = result['overall'].get('tracking_rms_rad') if result['overall'] else None
    text = ('Free-motion position control: the reference and the measured motor position '
            '(a), and the voltage of the controller (b), saturated at the 12 V supply while '
            f'the initial error is large. Tracking RMS after settling: {_fmt(rms)} rad.')
    return [FigureInfo(name, 'Fig. 15', stem, 'Free-motion tracking', text)]


def fig16(bag, stem, s, eng, out):
    """Draw Fig. 16 for one forward engagement."""
    _need(s, ('position', 'reference', 'error', 'input_speed', 'output_speed', 'disk_speed'),
          'controller_state and drivetrain_state')
    mask = _window(s, eng)
    t = s['t'][mask]
    fig, axes = _figure(4, 1, (9.0, 10.0))
    axes[0].plot(t, s['reference'][mask], 'k--', label='reference theta_md')
    axes[0].plot(t, s['position'][mask], color='C0', label='motor position theta_m')
    axes[0].set_ylabel('motor position [rad]')
    axes[0].set_title('(a) clutch positioning')
    axes[1].plot(t, s['error'][mask], color='C3', label='tracking error e_m')
    axes[1].set_ylabel('error [rad]')
    axes[1].set_title('(b) motor position tracking error')
    _speed_panels(axes[2], axes[3], t, s, mask, 'cd')
    _finish(axes, eng)
    fig.suptitle(f'Fig. 16: clutch engagement by actuator positioning ({stem}, '
                 f'engagement {eng["index"]})')
    name = _save(fig, out, f'{stem}_e{eng["index"]}_fig16.png')
    text = (f'Engagement {eng["index"]} of {stem} (forward, self-energizing): motor '
            'position and reference (a), tracking error (b), input and output shaft speeds '
            '(c) and the inertia disk speed (d); dotted: launch, dashed: kiss point '
            f'({_fmt(eng.get("kiss_time_s"), "{:.3f}")} s), dash-dotted: lock-up '
            f'({_fmt(eng.get("lockup_time_s"), "{:.3f}")} s). Max power '
            f'{_fmt(eng.get("max_power_w"), "{:.0f}")} W, slip energy '
            f'{_fmt(eng.get("slip_energy_j"), "{:.0f}")} J.')
    return [FigureInfo(name, 'Fig. 16', stem, f'Engagement {eng["index"]}', text)]


def _speed_panels(ax_shafts, ax_disk, t, s, mask, letters):
    """Draw the shaft-speed and inertia-disk-speed panels of Figs. 16 and 17."""
    ax_shafts.plot(t, s['input_speed'][mask], label='input shaft (engine side)')
    ax_shafts.plot(t, s['output_speed'][mask], label='output shaft')
    ax_shafts.set_ylabel('speed [rad/s]')
    ax_shafts.set_title(f'({letters[0]}) input and output shaft speed')
    ax_disk.plot(t, s['disk_speed'][mask], color='C4', label='inertia disk')
    ax_disk.set_ylabel('speed [rad/s]')
    ax_disk.set_title(f'({letters[1]}) equivalent inertia disk speed')
    ax_disk.set_xlabel('time [s]')


def _finish(axes, eng):
    """Mark the engagement's events, add legends and grids."""
    for ax in axes:
        _events(ax, eng)
        ax.legend(loc='best', fontsize='small')
        ax.grid(True, alpha=0.3)


def fig17(bag, stem, s, eng, out):
    """Draw Fig. 17 for one reverse engagement."""
    _need(s, ('input_speed', 'output_speed', 'disk_speed'), 'drivetrain_state')
    mask = _window(s, eng)
    t = s['t'][mask]
    fig, axes = _figure(2, 1)
    _speed_panels(axes[0], axes[1], t, s, mask, 'ab')
    _finish(axes, eng)
    fig.suptitle(f'Fig. 17: reverse rotation, self-de-energizing ({stem}, '
                 f'engagement {eng["index"]})')
    name = _save(fig, out, f'{stem}_e{eng["index"]}_fig17.png')
    sync = eng.get('lockup_time_s')
    text = (f'Engagement {eng["index"]} of {stem} with the engine turning backwards '
            '(de-energizing): input and output shaft speeds (a) and the inertia disk speed '
            '(b). ' + ('The clutch never locks up within the recording' if sync is None else
                       f'Lock-up at {sync:.3f} s') +
            f'; max power {_fmt(eng.get("max_power_w"), "{:.0f}")} W, slip energy '
            f'{_fmt(eng.get("slip_energy_j"), "{:.0f}")} J.')
    return [FigureInfo(name, 'Fig. 17', stem, f'Engagement {eng["index"]}', text)]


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
    """Draw Table II as bars: measured max power beside the paper's, per case."""
    if not rows:
        raise Skipped('no engagement with shaft speeds and output torque')
    fig, (ax,) = _figure(1, 1, (7.5, 4.5))
    labels = [f'{r["label"]}\n{r["bag"]} #{r["engagement"]}' for r in rows]
    xs = np.arange(len(rows))
    ax.bar(xs - 0.2, [r['max_power_w'] for r in rows], 0.4, label='this analysis')
    ax.bar(xs + 0.2, [r['paper_w'] for r in rows], 0.4, label='paper, Table II')
    ax.set_xticks(xs, labels, fontsize='small')
    ax.set_ylabel('max transmitted power [W]')
    ax.set_title('Table II: performance of engagement tests (max power)')
    ax.legend(loc='best')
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


def analyze(bags, out, settle_time=0.5, errors=(), metrics_file='metrics.json'):
    """
    Analyse bags and write the metrics, report.md and the figures into ``out``.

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
        s = signals(bag)
        result = analyze_bag(bag, settle_time=settle_time)
        results[key] = result
        per_bag[key] = (bag, s)
        for label, draw in (('Fig. 13', lambda: fig13(bag, key, s, out)),
                            ('Fig. 15', lambda: fig15(bag, key, s, result, out))):
            try:
                figures.extend(draw())
            except Skipped as err:
                skipped.append((label, key, str(err)))
        engagements = result['engagements']
        if not engagements:
            why = ('no engagement in the bag (no engagement_status leaving DISENGAGED for '
                   'APPROACH)')
            skipped.append(('Fig. 16', key, why))
            skipped.append(('Fig. 17', key, why))
        forward = [e for e in engagements if e['direction'] != 'reverse']
        reverse = [e for e in engagements if e['direction'] == 'reverse']
        if engagements and not forward:
            skipped.append(('Fig. 16', key, 'no forward engagement (see Fig. 17)'))
        if engagements and not reverse:
            skipped.append(('Fig. 17', key, 'no reverse engagement (the input shaft '
                            'never turns backwards)'))
        for eng in engagements:
            label, draw = ('Fig. 17', fig17) if eng['direction'] == 'reverse' else \
                ('Fig. 16', fig16)
            try:
                figures.extend(draw(bag, key, s, eng, out))
            except Skipped as err:
                skipped.append((label, f'{key} #{eng["index"]}', str(err)))
        try:
            x, y, rev = fig14_points(bag, s)
            points.append((key, x, y, rev))
        except Skipped as err:
            skipped.append(('Fig. 14', key, str(err)))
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
    order = ['Fig. 13', 'Fig. 14', 'Fig. 15', 'Fig. 16', 'Fig. 17', 'Table II']
    figures.sort(key=lambda f: order.index(f.figure))
    skipped.sort(key=lambda item: order.index(item[0]))
    metrics = {
        'bags': {key: {'path': str(bag.path), 'storage': bag.storage,
                       'duration_s': bag.duration_s, 'messages': bag.message_count,
                       'topics': {name: {'type': kind, 'messages': n}
                                  for name, (kind, n) in sorted(bag.topic_counts.items())},
                       'params': bag.params_source, 'notes': list(bag.notes),
                       'overall': results[key]['overall'],
                       'engagements': results[key]['engagements']}
                 for key, (bag, _) in per_bag.items()},
        'table2': rows,
        'torque_characteristic': None if fit is None else {
            'stroke_m': fit.knots_x.tolist(), 'torque_nm': fit.knots_y.tolist()},
        'figures': [{'file': f.file, 'figure': f.figure, 'bag': f.bag} for f in figures],
        'skipped': [{'figure': fig, 'bag': bag, 'reason': why} for fig, bag, why in skipped],
        'errors': [{'path': str(p), 'error': msg} for p, msg in errors],
        'settings': {'slip_threshold_rad_s': SLIP_THRESHOLD, 'lockup_dwell_s': LOCKUP_DWELL,
                     'jerk_savgol_window_s': JERK_WINDOW, 'jerk_savgol_order': JERK_ORDER,
                     'settle_time_s': settle_time},
    }
    (out / metrics_file).write_text(json.dumps(_jsonable(metrics), indent=2) + '\n')
    (out / 'report.md').write_text(markdown(metrics, figures, skipped))
    return metrics


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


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
              'the header stamps of the messages (simulated time in lockstep runs).',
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
