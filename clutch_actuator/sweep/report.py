# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The report of a parameter sweep: KPI maps, Fig. 10 from simulation, a Monte Carlo summary.

``python -m clutch_actuator.sweep.report RESULTS_DIR [--out DIR] [--x NAME] [--y NAME]
[--engage-within S]``; the ``sweep`` executable calls :func:`write_report` when a
sweep ends. It reads the results directory (:mod:`.report_data`) and writes into
``--out`` (default ``RESULTS_DIR/report``), on matplotlib's Agg canvas:

* ``map_<scenario>[_s<k>].png`` (:mod:`.maps`): sync time, max power, slip energy
  and peak current over two swept parameters (``--x``/``--y``; by default mu and
  alpha when both are swept, else the first two of the design), heatmap or
  scatter, marked cases, the boundary of eq. (27); ``profile_<scenario>.png`` when
  one parameter varies;
* ``fig10.png`` (:mod:`.amplification`): Fig. 10 beside eq. (16), when alpha is
  swept;
* ``montecarlo_<scenario>.png`` (:mod:`.montecarlo`) for a sobol, lhs or random
  design: ENGAGED within ``--engage-within`` and the tracking-error distribution;
* ``report.md``: the design, the status counts with example reasons, self-locking
  against eq. (22), the Monte Carlo tables, each figure with what it shows, the
  figures skipped with the reason; ``summary.json``: the same as data (strict JSON,
  null for what does not apply).

No ROS. Exit codes of the command: 0 report written, 2 bad input (no such
directory, no table, an unreadable table, an unknown ``--x``/``--y``, a bad
``--engage-within``); the error is one line.
"""

import argparse
from dataclasses import dataclass, field
import json
import math
from pathlib import Path
import sys
import warnings

from clutch_actuator.analysis.jsonable import jsonable
from clutch_actuator.sweep.amplification import fig10_figure, locking_check
from clutch_actuator.sweep.maps import (
    choose_axes, gridded, map_figure, MAX_SLICES, profile_figure, Skipped, slices)
from clutch_actuator.sweep.montecarlo import (
    DEFAULT_ENGAGE_WITHIN, LAUNCH_SCENARIOS, monte_carlo, montecarlo_figure, QUANTILES)
from clutch_actuator.sweep.report_data import (
    case_marks, design_kind, design_summary, distinct, load_results, MARKS, RANDOM_KINDS,
    ResultsError, status_counts, varying)
import numpy as np
import yaml

PROG = 'sweep_report'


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


def _fmt(value, spec='{:.4g}'):
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return '-'
    if isinstance(value, str):
        return value
    if isinstance(value, (bool, np.bool_)):
        return 'true' if value else 'false'
    return spec.format(value)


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
            vx = distinct(results.column(xp.name)[mask]).size
            vy = distinct(results.column(yp.name)[mask]).size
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
        if xp is None or (yp is None and distinct(results.column(xp.name)[mask]).size < 2):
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


def _mark_names(which):
    """Return the marks as text with their hatch (``which`` 0) or marker (1)."""
    return ', '.join(f'{text} ({style[which]})' for text, style in
                     ((v[2], v[:2]) for v in MARKS.values()))


def _map_text(data, subtitle):
    kind = data['display']
    text = (f'Sync time, max power, slip energy and peak current of {data["cases"]} '
            f'case(s) over {data["x"]} (x) and {data["y"]} (y). ')
    if kind == 'heatmap':
        text += ('One cell per pair of values (its value written in it when the grid is '
                 'small); gray: no value (the KPI does not apply, or no case). Hatched '
                 f'cells hold a case: {_mark_names(0)}. ')
        if subtitle.startswith('median'):
            text += ('The other swept parameters take more than '
                     f'{MAX_SLICES} combinations: each cell is the median over them, and '
                     'hatched when any of its cases is marked. ')
    else:
        text += ('A scattered design: each point is one case colored by its own value '
                 f'(not interpolated); hollow gray: no value; markers: {_mark_names(1)}. ')
    if data['boundary']:
        text += 'Red: ' + '; '.join(b['label'] for b in data['boundary']) + '. '
    else:
        text += 'No boundary line: the axes are not mu (or mu_max) and alpha. '
    if kind == 'heatmap':
        text += f'{len(data["marked_cells"])} marked cell(s).'
    else:
        text += f'{data["marked_total"]} marked case(s).'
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
            f'the line through the medians per value, marked cases on the x axis '
            f'({_mark_names(1)}).')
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
            f'of mu = 2 tan(alpha)) and {data["drawn"]} simulated '
            'ratio(s) of the forward cases (points, T_c / T_a measured while slipping, '
            'colored by mu)')
    if data['self_locked_total']:
        text += (f'; {data["self_locked_total"]} forward case(s) self-locked (X on '
                 'the top edge; they measure T_c / T_a < 0 or none: the motor holds the '
                 'plate back)')
    text += '. '
    if dev is not None:
        off = data['inverse_offset']
        text += (f'Simulation against eq. (16): median |deviation| {dev:.1%}, max '
                 f'{data["max_abs_deviation"]:.1%}; in the inverse, T_a / T_c (simulation) '
                 f'- T_a / T_c (16) = {off["median"]:.3g} (median; {off["min"]:.3g} to '
                 f'{off["max"]:.3g}): the plate torque also carries the worm-shaft friction '
                 'and the return spring that (16) neglects, (T_fa + T_rs) / T_c, which '
                 'weighs more as gamma_2 - gamma_1 goes to 0 near the boundary. ')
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
    (out / 'summary.json').write_text(json.dumps(jsonable(summary), indent=2) + '\n')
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
    if isinstance(spec, str):
        return spec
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
              'not reached (status not_engaged), refused (status refused: the closed loop '
              'rejected the parameters, e.g. (22) with mu_max), diverged or error (status '
              'diverged or error, or the diverged flag); a cell with several shows the '
              'first in this order.',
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


def _positive(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected a number of seconds, got {text!r}') \
            from None
    if not math.isfinite(value) or value <= 0.0:
        raise argparse.ArgumentTypeError(f'expected a time > 0 s, got {text!r}')
    return value


def build_parser():
    """Return the command-line parser of the report."""
    from clutch_actuator.nodes.cli import OneLineParser, tool_text
    parser = OneLineParser(prog=PROG, allow_abbrev=False,
                           formatter_class=argparse.RawDescriptionHelpFormatter,
                           description='Write the report of a parameter sweep: KPI maps, Fig. 10 '
                           'from simulation, a Monte Carlo summary, report.md and summary.json '
                           '(the sweep writes it at its end; this rewrites it, e.g. with other '
                           'axes).', epilog=tool_text())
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
