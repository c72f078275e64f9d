# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
``tcu_series``: the TCU beyond the paper, measured: a launch series and the gearshifts (ROS-free).

``ros2 run clutch_actuator tcu_series --launches 50 --out out/tcu`` runs, in the ROS-free
closed loop (:func:`clutch_actuator.core.closed_loop.simulate`, the graph's code in
lockstep):

* ``launch_series``: ``--launches`` consecutive ``tcu_launch`` scenarios with the clutch's
  heat and wear on, once with the adaptation off (the calibration's kiss point and mu
  throughout) and once on; the clutch's temperature and wear and the TCU's learnt state
  carry over from one launch to the next.
* ``gearshift`` and ``gearshift_reverse``: a filled clutch to the target, then released.

It writes ``series.json`` (every launch's KPIs, both series, the gearshifts, the summary),
``series.csv``, ``report.md`` (the summary tables) and three figures
(``torque_phase.png``: target, estimate, sensor and true clutch torque of the last
adaptive launch; ``series_kpis.png``: the KPIs against the launch
number, adaptive against fixed; ``learnt_vs_true.png``: the learnt and the true kiss point
and mu over the series) and prints the summary.

KPIs of one launch (:func:`launch_kpis`): ``time_to_target_s``, from the LAUNCH until the
true clutch torque first reaches 95 % of the target; ``torque_error_rms`` (N*m and % of
the target), the RMS of the torque profile minus the true clutch torque over the torque
phase while slipping; ``slip_energy_j``; ``max_jerk`` (rad/s^3), the largest output-shaft
jerk, the output-shaft torque sensor's derivative over the disk inertia (10 ms
Savitzky-Golay); ``contact_spike_rad``, the largest |tracking error| from 20 ms before to
100 ms after the true contact; ``lockup_spike_rad``, the same from 50 ms before to 500 ms
after the lock-up; ``true_kiss_rad`` (the motor position at the first sample with a normal
force) and ``learnt_kiss_rad`` (what the TCU used); ``true_mu`` (median T_c / (R_c F_n)
while slipping) and ``learnt_mu``; ``correction_pct``, the largest torque correction the
estimate had to add to the map (% of the target): what a wrong kiss point or mu costs.
"""

import argparse
import csv
import json
from pathlib import Path
import sys

from clutch_actuator.analysis.jsonable import jsonable
from clutch_actuator.core.closed_loop import ClosedLoop, simulate
from clutch_actuator.core.experiments import SCENARIOS
from clutch_actuator.core.supervisor import Command
import numpy as np
from scipy.signal import savgol_filter

PROG = 'tcu_series'
TARGET_SHARE = 0.95
"""The target counts as reached at this share of it."""

CONTACT_WINDOW = (-0.02, 0.1)
LOCKUP_WINDOW = (-0.05, 0.5)
SLIP_MIN = 0.5      # [rad/s] the torque phase's error counts while slipping faster


def _window_peak(t, error, at, window):
    if at is None:
        return None
    use = (t >= at + window[0]) & (t < at + window[1])
    return float(np.max(np.abs(error[use]))) if use.any() else None


def launch_kpis(result, launch_at, target, disk_inertia, radius):
    """Return the KPIs of one torque-mode launch (see the module docstring)."""
    s, m = result.series, result.metrics
    t = s['t']
    true_torque = np.abs(s['true_clutch_torque'])
    after = np.flatnonzero((t >= launch_at) & (true_torque >= TARGET_SHARE * target))
    force = s['true_normal_force']
    contact = np.flatnonzero(force > 0.0)
    t_contact = float(t[contact[0]]) if contact.size else None
    goal = s.get('torque_target', np.full(t.shape, np.nan))
    phase = np.isfinite(goal) & (np.abs(s['slip']) > SLIP_MIN)
    err = goal[phase] - true_torque[phase]
    est = s.get('torque_estimate', np.full(t.shape, np.nan))
    slipping = (np.abs(s['slip']) > SLIP_MIN) & (force > 0.0)
    mu = true_torque[slipping] / (radius * force[slipping])
    dt = float(np.median(np.diff(t))) if t.size > 1 else 1e-3
    window = max(5, int(round(0.01 / dt)) | 1)
    jerk = savgol_filter(s['output_torque'], window, 2, deriv=1, delta=dt) / disk_inertia \
        if t.size > window else np.zeros(1)
    rms = float(np.sqrt(np.mean(err ** 2))) if err.size else None
    trim = s.get('torque_trim', np.full(t.shape, np.nan))
    trim = trim[np.isfinite(trim)]
    return {
        'time_to_target_s': float(t[after[0]] - launch_at) if after.size else None,
        'torque_error_rms': rms,
        'torque_error_rms_pct': 100.0 * rms / target if rms is not None else None,
        'estimate_error_rms': float(np.sqrt(np.mean((est[phase] - true_torque[phase]) ** 2)))
        if phase.any() else None,
        'correction_pct': 100.0 * float(np.max(np.abs(trim))) / target if trim.size else None,
        'slip_energy_j': m.get('slip_energy_j'),
        'max_jerk': float(np.max(np.abs(jerk))),
        'contact_spike_rad': _window_peak(t, s['error'], t_contact, CONTACT_WINDOW),
        'lockup_spike_rad': _window_peak(t, s['error'], m.get('sync_time_s'), LOCKUP_WINDOW),
        'true_kiss_rad': float(s['position'][contact[0]]) if contact.size else None,
        'true_mu': float(np.median(mu)) if mu.size else None,
        'engaged_time_s': m.get('engaged_time_s'),
        'final_state': m.get('final_state'),
    }


def _scenario_setting(name, command):
    """Return (time, target torque) of the scenario's first ``command``."""
    for t, code, torque, _ in SCENARIOS[name].commands:
        if code == int(command):
            return t, torque
    raise KeyError(command)


def launch_series(launches, adaptation, overrides=None, progress=None, params_file=None):
    """
    Run ``launches`` consecutive ``tcu_launch`` scenarios; return (per-launch KPIs, last result).

    :param adaptation: the supervisor's ``tcu.adaptation``
    :param overrides: further closed-loop overrides (as :func:`simulate` takes them)
    :param progress: callable(index, row) after each launch, or None
    :param params_file: ROS params file (None: the packaged one)
    """
    ov = {'supervisor:tcu.adaptation': bool(adaptation), **(overrides or {})}
    probe = ClosedLoop('tcu_launch', ov, params_file)
    target = probe.sup.config.default_target_torque
    disk, radius = probe.plant_params.drivetrain.disk_inertia, probe.plant_params.clutch.radius
    launch_at, _ = _scenario_setting('tcu_launch', Command.LAUNCH)
    heat_wear, learnt, rows, result = None, None, [], None
    for k in range(launches):
        used = learnt if learnt is not None else probe.sup.learnt
        result = simulate('tcu_launch', ov, params_file, heat_wear=heat_wear, learnt=learnt)
        row = {'launch': k + 1, 'adaptation': bool(adaptation),
               **launch_kpis(result, launch_at, target, disk, radius),
               'learnt_kiss_rad': used.kiss_position, 'learnt_mu': used.friction_coefficient,
               'temperature_c': result.heat_wear.temperature,
               'kiss_shift_mm': 1e3 * result.heat_wear.kiss_point_shift}
        rows.append(row)
        heat_wear, learnt = result.heat_wear, result.learnt
        if progress is not None:
            progress(k, row)
    return rows, result


def gearshift(name, params_file=None):
    """Run a gearshift scenario; return (its KPIs: time to target, release time; series)."""
    result = simulate(name, params_file=params_file)
    s, m = result.series, result.metrics
    launch_at, target = _scenario_setting(name, Command.LAUNCH)
    probe = ClosedLoop(name, params_file=params_file)
    kpis = launch_kpis(result, launch_at, target, probe.plant_params.drivetrain.disk_inertia,
                       probe.plant_params.clutch.radius)
    return {'scenario': name, 'target_torque': target,
            'time_to_target_s': kpis['time_to_target_s'],
            'release_time_s': m.get('release_time_s'),
            'max_voltage_v': m.get('max_voltage_v'),
            'time_saturated_s': m.get('time_saturated_s'),
            'final_state': m.get('final_state'),
            'statuses': [(round(t, 4), state, detail) for t, state, _, detail in
                         result.statuses]}, s


def _spread_pct(values):
    values = [v for v in values if v is not None]
    if not values:
        return None
    return 100.0 * (max(values) - min(values)) / float(np.mean(values))


def summarize(fixed, adaptive):
    """Return the series' headline figures for both series."""
    out = {}
    for name, rows in (('fixed', fixed), ('adaptive', adaptive)):
        if not rows:
            continue
        errors = [r['torque_error_rms_pct'] for r in rows if r['torque_error_rms_pct'] is not None]
        times = [r['time_to_target_s'] for r in rows]
        kiss_err = [abs(r['learnt_kiss_rad'] - r['true_kiss_rad']) for r in rows
                    if r['true_kiss_rad'] is not None]
        mu_err = [abs(r['learnt_mu'] - r['true_mu']) / r['true_mu'] for r in rows
                  if r['true_mu']]
        out[name] = {
            'launches': len(rows),
            'engaged': sum(r['final_state'] in ('ENGAGED', 'DISENGAGED', 'RELEASING')
                           and r['engaged_time_s'] is not None for r in rows),
            'torque_error_rms_pct_max': max(errors) if errors else None,
            'torque_error_rms_pct_mean': float(np.mean(errors)) if errors else None,
            'time_to_target_s_mean': float(np.mean([v for v in times if v is not None]))
            if any(v is not None for v in times) else None,
            'time_to_target_spread_pct': _spread_pct(times),
            'time_to_target_missed': sum(v is None for v in times),
            'contact_spike_rad_max': max((r['contact_spike_rad'] or 0.0) for r in rows),
            'correction_pct_max': max((r['correction_pct'] or 0.0) for r in rows),
            'correction_pct_last': rows[-1]['correction_pct'],
            'lockup_spike_rad_max': max((r['lockup_spike_rad'] or 0.0) for r in rows),
            'kiss_error_rad_last': kiss_err[-1] if kiss_err else None,
            'kiss_error_rad_max': max(kiss_err) if kiss_err else None,
            'mu_error_pct_last': 100.0 * mu_err[-1] if mu_err else None,
            'true_kiss_drift_rad': rows[-1]['true_kiss_rad'] - rows[0]['true_kiss_rad']
            if rows[-1]['true_kiss_rad'] is not None and rows[0]['true_kiss_rad'] is not None
            else None,
            'true_mu_first_last': (rows[0]['true_mu'], rows[-1]['true_mu']),
            'temperature_last_c': rows[-1]['temperature_c'],
        }
    return out


# --- figures -------------------------------------------------------------------------

def _figures(out, fixed, adaptive, last_series):
    from matplotlib.figure import Figure
    names = []
    s = last_series
    fig = Figure(figsize=(8, 4.5), layout='constrained')
    ax = fig.add_subplot()
    t = s['t']
    ax.plot(t, s['torque_target'], label='target (profile)')
    ax.plot(t, np.abs(s['torque_estimate']), label='estimate (engine torque, input speed)')
    ax.plot(t, np.abs(s['output_torque']), label='measured (output-shaft sensor)', alpha=0.7)
    ax.plot(t, np.abs(s['true_clutch_torque']), '--', label='true clutch torque')
    ax.set(xlabel='time [s]', ylabel='clutch torque [N*m]',
           title='Torque phase of the last adaptive launch')
    ax.set_xlim(0.0, min(float(t[-1]), 2.5))
    ax.legend(loc='lower right', fontsize=8)
    fig.savefig(out / 'torque_phase.png', format='png')
    names.append('torque_phase.png')

    fig = Figure(figsize=(9, 7), layout='constrained')
    panels = (('time_to_target_s', 'time to 95 % of target [s]'),
              ('torque_error_rms_pct', 'torque error RMS [% of target]'),
              ('slip_energy_j', 'slip energy [J]'), ('max_jerk', 'max output jerk [rad/s^3]'),
              ('correction_pct', 'torque correction needed [% of target]'),
              ('temperature_c', 'clutch temperature [degC]'))
    for i, (key, label) in enumerate(panels):
        ax = fig.add_subplot(3, 2, i + 1)
        for rows, style, name in ((fixed, 'o-', 'fixed'), (adaptive, 's-', 'adaptive')):
            xs = [r['launch'] for r in rows]
            ys = [np.nan if r[key] is None else r[key] for r in rows]
            ax.plot(xs, ys, style, markersize=3, label=name)
        ax.set(xlabel='launch', ylabel=label)
        ax.legend(fontsize=7)
    fig.savefig(out / 'series_kpis.png', format='png')
    names.append('series_kpis.png')

    fig = Figure(figsize=(9, 4), layout='constrained')
    ax1, ax2 = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    for rows, style, name in ((fixed, 'o', 'fixed'), (adaptive, 's', 'adaptive')):
        xs = [r['launch'] for r in rows]
        ax1.plot(xs, [r['learnt_kiss_rad'] for r in rows], style + '-', markersize=3,
                 label=f'learnt ({name})')
        ax2.plot(xs, [r['learnt_mu'] for r in rows], style + '-', markersize=3,
                 label=f'learnt ({name})')
    truth = adaptive or fixed       # the adaptive series' clutch (the fixed one's: mu within
    #                                 0.1 %, the kiss point within 1 count)
    xs = [r['launch'] for r in truth]
    for ax, key in ((ax1, 'true_kiss_rad'), (ax2, 'true_mu')):
        ax.plot(xs, [np.nan if r[key] is None else r[key] for r in truth], 'k--', label='true')
    ax1.set(xlabel='launch', ylabel='kiss point, motor angle [rad]')
    ax2.set(xlabel='launch', ylabel='friction coefficient [-]')
    ax1.legend(fontsize=7)
    ax2.legend(fontsize=7)
    fig.savefig(out / 'learnt_vs_true.png', format='png')
    names.append('learnt_vs_true.png')
    return names


def run(out, launches, figures=True, progress=None, params_file=None):
    """Run both series and the gearshifts; write the files into ``out``; return the data."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    fixed, _ = launch_series(launches, False, progress=progress, params_file=params_file)
    adaptive, last = launch_series(launches, True, progress=progress, params_file=params_file)
    shifts = [gearshift(name, params_file)[0] for name in ('gearshift', 'gearshift_reverse')]
    summary = summarize(fixed, adaptive)
    data = {'launches': launches, 'summary': summary, 'gearshifts': shifts,
            'fixed': fixed, 'adaptive': adaptive}
    (out / 'series.json').write_text(json.dumps(jsonable(data), indent=1) + '\n')
    with open(out / 'series.csv', 'w', newline='') as stream:
        writer = csv.DictWriter(stream, fieldnames=list(fixed[0]))
        writer.writeheader()
        writer.writerows(fixed + adaptive)
    if figures:
        data['figures'] = _figures(out, fixed, adaptive, last.series)
    (out / 'report.md').write_text(report_text(data))
    return data


SUMMARY_ROWS = (
    ('torque_error_rms_pct_max', 'torque error RMS, largest [% of target]', '.2f'),
    ('time_to_target_s_mean', 'time to 95 % of the target, mean [s]', '.3f'),
    ('time_to_target_spread_pct', 'time to target, spread [% of the mean]', '.1f'),
    ('time_to_target_missed', 'launches that never reached 95 %', 'd'),
    ('correction_pct_last', 'torque correction, last launch [% of target]', '.1f'),
    ('kiss_error_rad_last', 'learnt to true kiss point, abs. difference, last launch [rad]',
     '.3f'),
    ('mu_error_pct_last', 'learnt to true mu, abs. difference, last launch [%]', '.1f'),
    ('contact_spike_rad_max', 'contact spike, largest [rad]', '.4f'),
    ('lockup_spike_rad_max', 'lock-up spike, largest [rad]', '.4f'),
    ('temperature_last_c', 'clutch temperature after the series [degC]', '.0f'),
)


def report_text(data):
    """Return the Markdown report of a run (the summary, the gearshifts, the figures)."""
    summary = data['summary']
    names = [n for n in ('fixed', 'adaptive') if n in summary]
    lines = [f'# TCU launch series ({data["launches"]} launches) and gearshifts', '',
             '| | ' + ' | '.join(names) + ' |', '|---|' + '---|' * len(names)]
    for key, label, spec in SUMMARY_ROWS:
        lines.append(f'| {label} | ' + ' | '.join(_fmt(summary[n][key], spec) for n in names)
                     + ' |')
    lines += ['', '| gearshift | target [N*m] | LAUNCH to 95 % [s] | DISENGAGE to open [s] |',
              '|---|---|---|---|']
    for g in data['gearshifts']:
        lines.append(f'| {g["scenario"]} | {g["target_torque"]:g} | '
                     f'{_fmt(g["time_to_target_s"], ".3f")} | '
                     f'{_fmt(g["release_time_s"], ".3f")} |')
    if data.get('figures'):
        lines += ['', '## Figures', ''] + [f'![{name}]({name})' for name in data['figures']]
    return '\n'.join(lines) + '\n'


def build_parser():
    """Return the argument parser."""
    from clutch_actuator.nodes.cli import OneLineParser, tool_text
    from clutch_actuator.sweep.cli import CHECKED
    parser = OneLineParser(prog=PROG, allow_abbrev=False,
                           formatter_class=argparse.RawDescriptionHelpFormatter,
                           description='Run the TCU launch series (50 launches, heat and '
                           'wear on, adaptation off and on) and the gearshifts in the ROS-free '
                           'closed loop; write series.json, series.csv, report.md and the '
                           'figures.',
                           epilog=tool_text('--params-file', checked=CHECKED))
    parser.add_argument('--launches', type=int, default=50,
                        help='launches per series (default 50)')
    parser.add_argument('--out', type=Path, default=Path('out/tcu'),
                        help='output directory (default out/tcu)')
    parser.add_argument('--params-file', type=Path, metavar='FILE', default=None,
                        help='ROS params file the nodes would read (default: the packaged one)')
    parser.add_argument('--no-figures', action='store_true', help='write no figures')
    return parser


def _fmt(value, spec):
    return 'n/a' if value is None else format(value, spec)


def main(args=None):
    """Run the command; return 0, or 2 on bad input."""
    try:
        opts = build_parser().parse_args(args)
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else 0
    if not 1 <= opts.launches <= 10_000:
        print(f'{PROG}: error: --launches {opts.launches}: expected 1 to 10000', file=sys.stderr)
        return 2
    from clutch_actuator.core.closed_loop import parameter_table
    from clutch_actuator.core.config import ConfigError, default_config_path
    from clutch_actuator.core.errors import ParameterError
    from clutch_actuator.sweep.cli import check_params_file
    params = opts.params_file or default_config_path()
    try:
        check_params_file(params, parameter_table(), PROG)
        data = run(opts.out, opts.launches, figures=not opts.no_figures,
                   params_file=opts.params_file)
    except (ConfigError, ParameterError) as err:
        print(f'{PROG}: error: {" ".join(str(err).split())}', file=sys.stderr)
        return 2
    except OSError as err:
        print(f'{PROG}: error: {err.filename or opts.out}: {err.strerror or err}',
              file=sys.stderr)
        return 2
    for name, s in data['summary'].items():
        print(f'{name:8s}: torque error RMS max {_fmt(s["torque_error_rms_pct_max"], ".2f")} % '
              f'of the target, time to target {_fmt(s["time_to_target_s_mean"], ".3f")} s '
              f'(spread {_fmt(s["time_to_target_spread_pct"], ".1f")} %, missed '
              f'{s["time_to_target_missed"]}), contact spike max '
              f'{_fmt(s["contact_spike_rad_max"], ".4f")} rad, kiss error last '
              f'{_fmt(s["kiss_error_rad_last"], ".3f")} rad, mu error last '
              f'{_fmt(s["mu_error_pct_last"], ".1f")} %')
    for g in data['gearshifts']:
        print(f'{g["scenario"]:18s}: {g["target_torque"]:g} N*m reached '
              f'{_fmt(g["time_to_target_s"], ".3f")} s after the LAUNCH, open '
              f'{_fmt(g["release_time_s"], ".3f")} s after the DISENGAGE')
    print(f'wrote {opts.out / "series.json"}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
