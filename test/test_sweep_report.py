# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""The sweep report on synthetic results tables: maps, boundary, Fig. 10, Monte Carlo, errors."""

import itertools
import json
import math
from pathlib import Path

from clutch_actuator.core.design import torque_amplification
from clutch_actuator.sweep.amplification import fig10_figure
from clutch_actuator.sweep.maps import boundary_lines, map_figure
from clutch_actuator.sweep.montecarlo import DEFAULT_ENGAGE_WITHIN, monte_carlo
from clutch_actuator.sweep.report import main, write_report
from clutch_actuator.sweep.report_data import case_marks, load_results, ResultsError, role
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import yaml

MU = 'model.clutch.friction_coefficient'
ALPHA = 'model.plate.inclined_angle_deg'
INERTIA = 'plant_sim:model.drivetrain.engine_inertia'
MUS = [0.27, 0.33, 0.39, 0.45, 0.51, 0.57]
ALPHAS = [8.0, 11.0, 14.0, 17.0, 20.0]
PNG_SIGNATURE = b'\x89PNG\r\n\x1a\n'
R = 0.085  # default R_c = r_p [m]


def write_results(path, rows, design=None, schema=None):
    """Write a results directory: cases.parquet from rows, sweep.yaml from design."""
    path.mkdir(parents=True, exist_ok=True)
    table = pa.Table.from_pylist(rows, schema=schema) if rows else pa.table(
        {name: pa.array([], type=kind) for name, kind in (schema or {}).items()})
    pq.write_table(table, path / 'cases.parquet')
    if design is not None:
        (path / 'sweep.yaml').write_text(yaml.safe_dump(design))
    return path


def locks(mu, alpha_deg):
    """Self-locking by hand: mu >= 2 tan(alpha) (eq. 27, R_c = r_p)."""
    return mu >= 2.0 * math.tan(math.radians(alpha_deg))


def grid_rows(scenarios=('launch',)):
    """Cases of a mu x alpha grid: those beyond mu = 2 tan(alpha) self-locked, KPIs made up."""
    rows = []
    for scenario in scenarios:
        for alpha, mu in itertools.product(ALPHAS, MUS):
            locked = locks(mu, alpha)
            upsilon = None if locked else mu / (2.0 * math.tan(math.radians(alpha)) - mu)
            rows.append({
                'case_id': len(rows), 'scenario': scenario, MU: mu, ALPHA: alpha,
                'status': 'self_locked' if locked else 'ok',
                'reason': f'closed at 0 V, mu {mu} alpha {alpha}' if locked else '',
                'self_locked': locked, 'diverged': False,
                'sync_time_s': None if locked else 6.0 + mu + alpha / 100.0,
                'max_power_w': 1000.0 * mu + alpha, 'slip_energy_j': None,
                'peak_current_a': None if locked else 5.0 + alpha / 10.0,
                'engaged_time_s': None if locked else 6.3 + mu,
                'tracking_rms_rad': 0.01 * mu,
                'amplification_ratio': None if locked else 0.9 * upsilon})
    return rows


@pytest.fixture
def grid_dir(tmp_path):
    return write_results(tmp_path / 'grid', grid_rows(), {
        'kind': 'grid', 'scenarios': ['launch'],
        'parameters': {MU: {'values': MUS}, ALPHA: {'values': ALPHAS}}})


def figure_of(summary, name):
    return next(f for f in summary['figures'] if f['file'] == name)


def reasons(summary):
    return [s['reason'] for s in summary['skipped']]


def strict_json(path):
    def refuse(name):
        raise AssertionError(f'{path} holds {name}')
    return json.loads(path.read_text(), parse_constant=refuse)


# --- maps on a grid ---------------------------------------------------------------------

def test_grid_report_writes_figures_report_and_summary(grid_dir, tmp_path):
    out = tmp_path / 'out'
    summary = write_report(grid_dir, out)
    files = {f['file'] for f in summary['figures']}
    assert files == {'map_launch.png', 'fig10.png'}
    for name in files:
        assert (out / name).read_bytes()[:8] == PNG_SIGNATURE
    assert strict_json(out / 'summary.json')['design']['kind'] == 'grid'
    text = (out / 'report.md').read_text()
    for name in files:
        assert f']({name})' in text
    assert f'`{MU}`' in text and f'`{ALPHA}`' in text
    # slip energy is all null: that panel is skipped with the reason, the map is drawn
    assert any('slip_energy_j has no value' in r for r in reasons(summary))
    assert 'slip_energy_j' in text


def test_boundary_curve_is_mu_equal_two_tan_alpha_both_ways(grid_dir):
    results = load_results(grid_dir)
    mu_p, alpha_p = results.parameter(MU), results.parameter(ALPHA)
    assert (role(mu_p), role(alpha_p)) == ('mu', 'alpha')
    fixed = {'clutch.radius': R, 'plate.pinion_radius': R,
             'clutch.friction_coefficient_max': 0.45}
    line, design = boundary_lines(mu_p, alpha_p, fixed.__getitem__, (0.2, 0.6), (5.0, 25.0))
    assert line['axis'] is None and '2 tan(alpha) (27)' in line['label']
    np.testing.assert_allclose(2.0 * np.tan(np.radians(line['y'])), line['x'], rtol=1e-12)
    # the design condition on the fixed mu_max: alpha > atan(mu_max / 2) = 12.68 deg
    assert design['axis'] == 'y' and 'design condition' in design['label']
    assert design['at'] == pytest.approx(math.degrees(math.atan(0.45 / 2)))
    np.testing.assert_allclose(design['y'], design['at'])
    line, design = boundary_lines(alpha_p, mu_p, fixed.__getitem__, (5.0, 25.0), (0.2, 0.6))
    np.testing.assert_allclose(line['y'], 2.0 * np.tan(np.radians(line['x'])), rtol=1e-12)
    assert design['axis'] == 'x'
    np.testing.assert_allclose(design['x'], math.degrees(math.atan(0.45 / 2)))
    # R_c != r_p: eq. (22), mu R_c = 2 r_p tan(alpha)
    fixed.update({'clutch.radius': 0.1, 'plate.pinion_radius': 0.05})
    line, _ = boundary_lines(mu_p, alpha_p, fixed.__getitem__, (0.2, 0.6), (5.0, 25.0))
    assert '(22)' in line['label']
    np.testing.assert_allclose(line['x'] * 0.1, 2 * 0.05 * np.tan(np.radians(line['y'])),
                               rtol=1e-12)


def test_drawn_boundary_and_hatched_cells_are_the_self_locked_cases(grid_dir):
    results = load_results(grid_dir)
    marks = case_marks(results)
    sel = results.columns['scenario'] == 'launch'
    fig, data = map_figure(results, 'launch', results.parameter(MU), results.parameter(ALPHA),
                           sel, {}, '', True, marks)
    expected = {(mu, alpha) for alpha, mu in itertools.product(ALPHAS, MUS) if locks(mu, alpha)}
    assert 0 < len(expected) < len(MUS) * len(ALPHAS)
    assert {(c['x'], c['y']) for c in data['marked_cells']} == expected
    assert {c['mark'] for c in data['marked_cells']} == {'self_locked'}
    xs = np.array(MUS)
    ys = np.array(ALPHAS)
    drawn = 0
    for ax in fig.axes:
        lines = [ln for ln in ax.lines if ln.get_label().startswith('boundary')]
        if not lines:
            continue    # a colorbar, or the panel of the KPI without values
        (line,) = lines
        np.testing.assert_allclose(2.0 * np.tan(np.radians(line.get_ydata())),
                                   line.get_xdata(), rtol=1e-12)
        hatched = set()
        for patch in ax.patches:
            if patch.get_gid() == 'mark:self_locked':
                cx = patch.get_x() + patch.get_width() / 2
                cy = patch.get_y() + patch.get_height() / 2
                hatched.add((float(xs[np.argmin(abs(xs - cx))]),
                             float(ys[np.argmin(abs(ys - cy))])))
        assert hatched == expected
        drawn += 1
    assert drawn == 3   # sync time, max power, peak current (slip energy has no value)


def test_cells_are_medians_and_never_engaged_cells_marked(tmp_path):
    rows = []
    for rep in range(3):
        for mu, alpha in itertools.product([0.3, 0.4], [14.0, 16.0]):
            rows.append({'case_id': len(rows), 'scenario': 'launch', MU: mu, ALPHA: alpha,
                         INERTIA: [0.2, 0.3, 0.4][rep],
                         'status': 'not_engaged' if (mu, alpha, rep) == (0.4, 14.0, 2) else 'ok',
                         'reason': '', 'sync_time_s': 6.0 + rep, 'max_power_w': 100.0 * rep,
                         'slip_energy_j': 1.0, 'peak_current_a': 2.0})
    # 3 inertias: one figure per value (at most MAX_SLICES)
    summary = write_report(write_results(tmp_path / 'r', rows, {'kind': 'grid'}),
                           tmp_path / 'o1')
    maps = [f for f in summary['figures'] if f['kind'] == 'map']
    assert [f['file'] for f in maps] == ['map_launch_s1.png', 'map_launch_s2.png',
                                         'map_launch_s3.png']
    assert [f['data']['fixed'] for f in maps] == [{INERTIA: 0.2}, {INERTIA: 0.3},
                                                  {INERTIA: 0.4}]
    assert [len(f['data']['marked_cells']) for f in maps] == [0, 0, 1]
    # the inertia on an axis: the others (alpha) in slices, boundary at the fixed alpha
    summary = write_report(tmp_path / 'r', tmp_path / 'o2', x=INERTIA, y=MU)
    (first, second) = [f for f in summary['figures'] if f['kind'] == 'map']
    assert first['data']['fixed'] == {ALPHA: 14.0}
    (line,) = first['data']['boundary']
    assert line['axis'] == 'y' and line['at'] == pytest.approx(2 * math.tan(math.radians(14)))
    assert second['data']['boundary'][0]['at'] == pytest.approx(2 * math.tan(math.radians(16)))


def test_many_slices_become_a_median_per_cell(tmp_path):
    rows = []
    for mu, alpha, inertia in itertools.product([0.3, 0.4], [14.0, 16.0],
                                                [0.1, 0.2, 0.3, 0.4, 0.5]):
        rows.append({'case_id': len(rows), 'scenario': 'launch', MU: mu, ALPHA: alpha,
                     INERTIA: inertia, 'status': 'ok', 'reason': '',
                     'sync_time_s': 6.0 + inertia, 'max_power_w': 1.0, 'slip_energy_j': 1.0,
                     'peak_current_a': 1.0})
    summary = write_report(write_results(tmp_path / 'r', rows, {'kind': 'grid'}),
                           tmp_path / 'o')
    (fig,) = [f for f in summary['figures'] if f['kind'] == 'map']
    assert fig['title'].endswith(f'(median over the 5 combinations of {INERTIA})')
    np.testing.assert_allclose(fig['data']['medians']['sync_time_s'], 6.3)
    assert np.all(np.asarray(fig['data']['cases_per_cell']) == 5)


def test_one_axis_mu_with_alpha_from_the_base_params(tmp_path):
    rows = [{'case_id': i, 'scenario': 'launch', MU: mu, 'status': 'ok', 'reason': '',
             'sync_time_s': 6.0 + mu, 'max_power_w': 1.0, 'slip_energy_j': 1.0,
             'peak_current_a': 1.0} for i, mu in enumerate([0.3, 0.4, 0.45])]
    summary = write_report(write_results(tmp_path / 'r', rows, {'kind': 'list'}),
                           tmp_path / 'o')
    fig = figure_of(summary, 'profile_launch.png')
    (line,) = fig['data']['boundary']
    # the base alpha is 14 deg: mu_crit = 2 tan(14 deg) = 0.4987, outside 0.3..0.45
    assert line['at'] == pytest.approx(2 * math.tan(math.radians(14.0)))
    assert 'outside the plotted range' in line['label']
    assert any('does not sweep the inclined angle' in r for r in reasons(summary))


def test_one_axis_alpha_lines_at_the_admissible_angle(tmp_path):
    rows = [{'case_id': i, 'scenario': 'launch', ALPHA: a, 'status': 'ok', 'reason': '',
             'sync_time_s': 6.0, 'max_power_w': 1.0, 'slip_energy_j': 1.0,
             'peak_current_a': 1.0} for i, a in enumerate([9.0, 12.0, 15.0])]
    summary = write_report(write_results(tmp_path / 'r', rows), tmp_path / 'o')
    lines = figure_of(summary, 'profile_launch.png')['data']['boundary']
    # base mu_max 0.45 -> atan(0.225) = 12.68 deg; the simulated mu 0.38 -> 10.76 deg
    assert [ln['at'] for ln in lines] == pytest.approx(
        [math.degrees(math.atan(0.45 / 2)), math.degrees(math.atan(0.38 / 2))])


def test_scattered_design_is_a_scatter_with_its_marked_cases(tmp_path):
    rng = np.random.default_rng(3)
    rows = []
    for i in range(40):
        mu, alpha = float(rng.uniform(0.27, 0.6)), float(rng.uniform(8, 20))
        rows.append({'case_id': i, 'scenario': 'launch', MU: mu, ALPHA: alpha,
                     'status': 'self_locked' if locks(mu, alpha) else 'ok', 'reason': '',
                     'sync_time_s': 6.0 + mu, 'max_power_w': 1.0, 'slip_energy_j': 1.0,
                     'peak_current_a': 1.0})
    summary = write_report(write_results(tmp_path / 'r', rows, {'kind': 'sobol'}),
                           tmp_path / 'o')
    fig = figure_of(summary, 'map_launch.png')
    assert fig['data']['display'] == 'scatter'
    assert sorted(c['case_id'] for c in fig['data']['marked_cases']) == \
        [r['case_id'] for r in rows if r['status'] == 'self_locked']


# --- Fig. 10 ------------------------------------------------------------------------------

def test_fig10_lines_are_eq16_and_points_the_simulated_ratio(grid_dir):
    results = load_results(grid_dir)
    fig, data = fig10_figure(results, case_marks(results))
    right = fig.axes[1]
    curves = [ln for ln in right.lines if (ln.get_gid() or '').startswith('eq16:')]
    assert [float(ln.get_gid()[5:]) for ln in curves] == MUS
    for line in curves:
        mu = float(line.get_gid()[5:])
        alpha, shown = line.get_xdata(), line.get_ydata()
        expected = np.asarray(torque_amplification(mu, alpha, R, R))
        finite = np.isfinite(shown)
        assert finite.sum() > 100
        np.testing.assert_allclose(shown[finite], expected[finite], rtol=1e-12)
        # infinite (self-locking) exactly left of alpha_min = atan(mu / 2)
        assert np.all(alpha[~np.isfinite(expected)] <= math.degrees(math.atan(mu / 2)))
    ok = [r for r in grid_rows() if r['status'] == 'ok']
    assert sorted(p['case_id'] for p in data['points']) == [r['case_id'] for r in ok]
    for point in data['points']:
        assert point['eq16'] == pytest.approx(torque_amplification(point['mu'],
                                                                   point['alpha_deg'], R, R))
        assert point['deviation'] == pytest.approx(-0.1)
    assert data['self_locked_case_ids'] == [r['case_id'] for r in grid_rows()
                                            if r['status'] == 'self_locked']
    assert data['self_locked_eq16_finite'] == 0


def test_fig10_skipped_with_the_reason(tmp_path):
    rows = [dict(r, amplification_ratio=None) for r in grid_rows() if r['status'] == 'ok']
    summary = write_report(write_results(tmp_path / 'a', rows, {'kind': 'grid'}),
                           tmp_path / 'oa')
    assert any('no forward case measured amplification_ratio' in r for r in reasons(summary))
    rows = [dict(r, scenario='reverse') for r in grid_rows()]
    summary = write_report(write_results(tmp_path / 'b', rows, {'kind': 'grid'}),
                           tmp_path / 'ob')
    assert any('no case of a forward' in r for r in reasons(summary))
    assert 'fig10.png' not in {f['file'] for f in summary['figures']}


# --- Monte Carlo --------------------------------------------------------------------------

def mc_rows():
    """40 launches: 30 in time, 4 late, 3 never engaged, 2 errors, 1 refused."""
    rng = np.random.default_rng(7)
    rows = []
    plan = ['in'] * 30 + ['late'] * 4 + ['never'] * 3 + ['error'] * 2 + ['refused']
    for i, what in enumerate(plan):
        engaged = {'in': 6.6 + 0.02 * i, 'late': 7.6 + 0.1 * i}.get(what)
        status = {'never': 'not_engaged', 'error': 'error', 'refused': 'refused'}.get(what, 'ok')
        rows.append({'case_id': i, 'scenario': 'launch',
                     MU: float(rng.uniform(0.27, 0.45)), INERTIA: float(rng.uniform(0.2, 0.4)),
                     'status': status, 'reason': f'{status} #{i}' if status != 'ok' else '',
                     'engaged_time_s': engaged,
                     'tracking_rms_rad': None if status in ('error', 'refused') else 0.001 * i,
                     'sync_time_s': None, 'max_power_w': 1.0, 'slip_energy_j': 1.0,
                     'peak_current_a': 1.0})
    rows.append(dict(rows[0], case_id=99, scenario='free_motion'))
    return rows


def wilson(k, n, z=1.959963984540054):
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return centre - half, centre + half


def test_monte_carlo_share_and_interval_against_a_hand_count(tmp_path):
    path = write_results(tmp_path / 'mc', mc_rows(), {
        'kind': 'lhs', 'samples': 40, 'seed': 1, 'scenarios': ['launch', 'free_motion'],
        'parameters': {MU: {'low': 0.27, 'high': 0.45}, INERTIA: {'low': 0.2, 'high': 0.4}}})
    summary = write_report(path, tmp_path / 'out')
    mc = summary['monte_carlo']['launch']
    assert (mc['runs'], mc['engaged_in_time'], mc['engaged_late'], mc['never_engaged']) == \
        (37, 30, 4, 3)
    assert mc['not_run'] == {'refused': 1, 'error': 2}
    assert mc['share'] == pytest.approx(30 / 37)
    assert mc['ci95'] == pytest.approx(list(wilson(30, 37)), rel=1e-9)
    assert mc['engage_within_s'] == DEFAULT_ENGAGE_WITHIN
    rms = 0.001 * np.arange(37)
    assert mc['tracking_rms']['cases'] == 37
    assert mc['tracking_rms']['quantiles']['0.5'] == pytest.approx(np.quantile(rms, 0.5))
    assert mc['tracking_rms']['max'] == pytest.approx(0.036)
    assert 'free_motion' not in summary['monte_carlo']
    assert any("'free_motion' commands no LAUNCH" in r for r in reasons(summary))
    assert (tmp_path / 'out' / 'montecarlo_launch.png').read_bytes()[:8] == PNG_SIGNATURE
    text = (tmp_path / 'out' / 'report.md').read_text()
    lo, hi = wilson(30, 37)
    assert f'| launch | 37 | 30 | 81.1% | {lo:.1%} to {hi:.1%} | 4 | 3 | refused 1, error 2 |' \
        in text
    # statuses with example reasons
    counts = summary['status_counts']['launch']
    assert {s: c['count'] for s, c in counts.items()} == {
        'ok': 34, 'not_engaged': 3, 'refused': 1, 'error': 2}
    assert counts['error']['examples'] == [{'case_id': 37, 'reason': 'error #37'},
                                           {'case_id': 38, 'reason': 'error #38'}]
    # a later stated time counts the late ones too
    later = monte_carlo(load_results(path), 'launch', 100.0)
    assert later['engaged_in_time'] == 34


def test_monte_carlo_only_for_random_designs(grid_dir, tmp_path):
    summary = write_report(grid_dir, tmp_path / 'o')
    assert summary['monte_carlo'] == {}
    assert any('a grid design, not a sample of uncertainty ranges' in r
               for r in reasons(summary))


# --- robustness ---------------------------------------------------------------------------

def test_empty_table(tmp_path):
    path = write_results(tmp_path / 'e', [], {'kind': 'grid'}, schema={
        'case_id': pa.int64(), 'scenario': pa.string(), 'status': pa.string(), MU: pa.float64()})
    summary = write_report(path, tmp_path / 'o')
    assert summary['figures'] == []
    assert reasons(summary) == [f'the table {path / "cases.parquet"} holds no cases']
    assert 'No figure could be drawn.' in (tmp_path / 'o' / 'report.md').read_text()
    strict_json(tmp_path / 'o' / 'summary.json')


def test_all_cases_failed(tmp_path):
    rows = [dict(r, status='error', reason='RuntimeError: boom', self_locked=False,
                 sync_time_s=None,
                 max_power_w=None, peak_current_a=None, amplification_ratio=None)
            for r in grid_rows()]
    summary = write_report(write_results(tmp_path / 'f', rows, {'kind': 'grid'}),
                           tmp_path / 'o')
    assert summary['figures'] == []
    assert any('no KPI of the map' in r and '30 of 30 cases marked' in r
               for r in reasons(summary))
    assert summary['status_counts']['launch']['error']['count'] == 30
    assert summary['status_counts']['launch']['error']['examples'] == [
        {'case_id': 0, 'reason': 'RuntimeError: boom'}]


def test_single_value_axes(tmp_path):
    rows = [dict(r, **{ALPHA: 14.0}) for r in grid_rows() if r[ALPHA] == 14.0]
    path = write_results(tmp_path / 's', rows, {'kind': 'grid'})
    summary = write_report(path, tmp_path / 'o', x=ALPHA, y=MU)
    assert [f['file'] for f in summary['figures']] == ['profile_launch.png']
    assert any(f'{ALPHA} takes a single value' in r for r in reasons(summary))
    rows = rows[:1]
    summary = write_report(write_results(tmp_path / 't', rows, {'kind': 'grid'}),
                           tmp_path / 'o2')
    assert summary['figures'] == []
    assert any('no swept parameter takes more than one value' in r for r in reasons(summary))


def test_dataset_directory_and_duplicate_rows(tmp_path):
    rows = grid_rows()
    path = tmp_path / 'ds'
    (path / 'cases.parquet').mkdir(parents=True)
    pq.write_table(pa.Table.from_pylist(rows[:20]), path / 'cases.parquet' / 'part-0.parquet')
    pq.write_table(pa.Table.from_pylist(rows[15:]), path / 'cases.parquet' / 'part-1.parquet')
    results = load_results(path)
    assert len(results) == len(rows)
    assert sorted(results.columns['case_id'].tolist()) == list(range(len(rows)))
    assert any('5 row(s) repeat a case' in n for n in results.notes)
    assert [p.name for p in results.parameters] == [MU, ALPHA]   # inferred: no sweep.yaml


def test_main_exit_codes_and_one_line_errors(grid_dir, tmp_path, capsys):
    assert main([str(tmp_path / 'missing')]) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and f'{tmp_path / "missing"} does not exist' in err
    (tmp_path / 'bare').mkdir()
    assert main([str(tmp_path / 'bare')]) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and 'holds no results table' in err
    assert main([str(grid_dir), '--x', 'no.such.parameter']) == 2
    err = capsys.readouterr().err
    assert "'no.such.parameter' is not a swept parameter" in err and MU in err
    assert main([str(grid_dir), '--engage-within', '0']) == 2
    assert 'expected a time > 0 s' in capsys.readouterr().err
    assert main([str(grid_dir), '--out', str(tmp_path / 'o'), '--x', 'inclined_angle_deg',
                 '--y', 'clutch.friction_coefficient']) == 0
    assert 'wrote' in capsys.readouterr().out
    data = figure_of(strict_json(tmp_path / 'o' / 'summary.json'), 'map_launch.png')['data']
    assert (data['x'], data['y']) == (ALPHA, MU)
    with pytest.raises(ResultsError, match='not a sweep results table|no column status'):
        bad = tmp_path / 'bad'
        bad.mkdir()
        pq.write_table(pa.table({'case_id': [1], 'scenario': ['launch']}),
                       bad / 'cases.parquet')
        load_results(bad)


def test_reads_the_part_files_and_manifest_the_sweep_writes(tmp_path):
    from clutch_actuator.core.config import default_config_path
    params = yaml.safe_load(default_config_path().read_text())
    params['/**']['ros__parameters']['model']['plate']['inclined_angle_deg'] = 16.0
    params_file = tmp_path / 'base.yaml'
    params_file.write_text(yaml.safe_dump(params))
    rows = []
    for i, mu in enumerate([0.30, 0.40, 0.50, 0.60]):
        locked = locks(mu, 16.0)
        rows.append({'case_id': f'{i:06d}-launch', 'scenario': 'launch', MU: mu,
                     'status': 'self_locked' if locked else 'ok', 'reason': '',
                     'sync_time_s': 6.0, 'max_power_w': 1.0, 'slip_energy_j': 1.0,
                     'peak_current_a': 1.0, 'self_locked': locked, 'sim_wall_time_s': 0.1})
    path = tmp_path / 'sweep'
    (path / 'cases.parquet').mkdir(parents=True)
    pq.write_table(pa.Table.from_pylist(rows[:2]), path / 'cases.parquet' / 'part-000000.parquet')
    pq.write_table(pa.Table.from_pylist(rows[2:]), path / 'cases.parquet' / 'part-000001.parquet')
    (path / 'cases.parquet' / 'part-000002.parquet.tmp').write_bytes(b'half a part')
    (path / 'sweep.yaml').write_text(yaml.safe_dump({
        'fingerprint': '0' * 64, 'cases': 4, 'scenarios': ['launch'],
        'params_file': str(params_file), 'params_sha256': '0' * 64,
        'design': {'set': [f'{MU}=0.3,0.4,0.5,0.6'], 'range': [], 'samples': None,
                   'design': None, 'seed': None, 'names': [MU], 'points': 4}}))
    summary = write_report(path, tmp_path / 'out')
    design = summary['design']
    assert (design['kind'], design['kind_stated'], design['base_params']) == \
        ('grid', True, str(params_file))
    assert [(p['name'], p['spec']) for p in design['parameters']] == \
        [(MU, '--set 0.3,0.4,0.5,0.6')]
    fig = figure_of(summary, 'profile_launch.png')
    # alpha = 16 deg from the base params file: mu_crit = 2 tan(16 deg) = 0.5735
    assert fig['data']['boundary'][0]['at'] == pytest.approx(2 * math.tan(math.radians(16)))
    assert [c['case_id'] for c in fig['data']['marked_cases']] == ['000003-launch']
    assert summary['self_locking']['launch']['both'] == 1
    assert summary['self_locking']['launch']['observed_only'] == 0
    text = (tmp_path / 'out' / 'report.md').read_text()
    assert '`' + MU + '`' in text and '--set 0.3,0.4,0.5,0.6' in text
    # a sampled design is a Monte Carlo of its kind
    manifest = yaml.safe_load((path / 'sweep.yaml').read_text())
    manifest['design'].update(samples=4, design='lhs', seed=3, set=[],
                              range=[f'{MU}=0.3:0.6'])
    (path / 'sweep.yaml').write_text(yaml.safe_dump(manifest))
    summary = write_report(path, tmp_path / 'out2')
    assert (summary['design']['kind'], summary['design']['seed']) == ('lhs', 3)
    assert summary['design']['parameters'][0]['spec'] == '--range 0.3:0.6'
    assert summary['monte_carlo']['launch']['runs'] == 4


def test_reads_the_csv_when_there_is_no_parquet(tmp_path):
    path = tmp_path / 'csv'
    path.mkdir()
    lines = ['case_id,scenario,' + MU + ',status,reason,sync_time_s,self_locked']
    lines += [f'{i},launch,{mu},ok,,{6 + mu},False' for i, mu in enumerate([0.3, 0.4])]
    lines += ['2,launch,0.5,self_locked,closed,,True']
    (path / 'cases.csv').write_text('\n'.join(lines) + '\n')
    results = load_results(path)
    assert results.columns['case_id'].tolist() == [0, 1, 2]
    assert case_marks(results).tolist() == ['', '', 'self_locked']
    np.testing.assert_allclose(results.column('sync_time_s')[:2], [6.3, 6.4])
    assert np.isnan(results.column('sync_time_s')[2])


# --- against the closed loop --------------------------------------------------------------

def simulated_rows(points):
    """Launch each (mu, alpha) in the closed loop; rows as the sweep writes them."""
    from clutch_actuator.core.closed_loop import simulate
    from clutch_actuator.sweep.report_data import KPI_COLUMNS
    rows = []
    for i, (mu, alpha) in enumerate(points):
        metrics = simulate('launch', overrides={
            MU: mu, 'model.clutch.friction_coefficient_max': max(mu, 0.45), ALPHA: alpha,
            'model.allow_self_locking': True}).metrics
        status = 'self_locked' if metrics['self_locked'] else \
            'ok' if metrics['engaged_time_s'] is not None else 'not_engaged'
        rows.append({'case_id': i, 'scenario': 'launch', MU: mu, ALPHA: alpha,
                     'status': status, 'reason': '', 'final_state': metrics['final_state'],
                     'self_locked': bool(metrics['self_locked']),
                     'diverged': bool(metrics['diverged']),
                     **{k: metrics.get(k) for k in KPI_COLUMNS}})
    return rows


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_fig10_and_the_boundary_from_closed_loop_launches(tmp_path):
    # beyond mu = 2 tan(alpha): 2 tan 12 = 0.425, 2 tan 14 = 0.499, 2 tan 16 = 0.573
    points = [(0.30, 12.0), (0.45, 12.0), (0.38, 14.0), (0.55, 14.0), (0.45, 16.0),
              (0.60, 16.0)]
    rows = simulated_rows(points)
    assert [r['self_locked'] for r in rows] == [locks(mu, a) for mu, a in points]
    path = write_results(tmp_path / 'sim', rows, {
        'kind': 'grid', 'scenarios': ['launch'], 'parameters': {MU: None, ALPHA: None}})
    summary = write_report(path, tmp_path / 'out')
    fig10 = figure_of(summary, 'fig10.png')['data']
    drawn = [p for p in fig10['points'] if p['drawn']]
    assert sorted(p['case_id'] for p in drawn) == [0, 2, 4]
    for p in drawn:
        # the simulation has the worm-shaft friction and return springs (16) neglects
        assert p['eq16'] == pytest.approx(torque_amplification(p['mu'], p['alpha_deg'], R, R))
        assert abs(p['deviation']) < 0.2
        # T_a / T_c above (16) by (T_fa + T_rs) / T_c: a few hundredths at the 80 N*m clamp
        assert 0.0 < p['inverse_offset'] < 0.06
    assert fig10['self_locked_case_ids'] == [1, 3, 5]
    assert summary['self_locking']['launch'] == {
        'both': 3, 'predicted_only': 0, 'observed_only': 0, 'neither': 3,
        'predicted_only_ids': [], 'observed_only_ids': []}
    marked = figure_of(summary, 'map_launch.png')['data']['marked_cells']
    assert {(c['x'], c['y']) for c in marked} == {(mu, a) for mu, a in points if locks(mu, a)}


def test_python_dash_m_runs_the_report(grid_dir, tmp_path):
    import os
    import subprocess
    import sys
    source = str(Path(__file__).resolve().parents[1])
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [source] + os.environ.get('PYTHONPATH', '').split(os.pathsep)))
    done = subprocess.run([sys.executable, '-m', 'clutch_actuator.sweep.report', str(grid_dir),
                           '--out', str(tmp_path / 'o')], capture_output=True, text=True,
                          timeout=120, env=env)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith(f'wrote {tmp_path / "o" / "report.md"}: 2 figure(s)')
    done = subprocess.run([sys.executable, '-m', 'clutch_actuator.sweep.report',
                           str(tmp_path / 'nothing')], capture_output=True, text=True,
                          timeout=120, env=env)
    assert done.returncode == 2
    assert done.stderr == f'sweep_report: error: results directory {tmp_path / "nothing"} ' \
        'does not exist\n'
    # ROS-free: the report and what it imports never load rclpy
    code = ('import sys; from clutch_actuator.sweep.report import write_report; '
            f'write_report({str(grid_dir)!r}, {str(tmp_path / "o3")!r}); '
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('rclpy', 'rosbags')))")
    done = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=120, env=env)
    assert (done.returncode, done.stdout) == (0, '[]\n'), done.stderr


def test_a_one_value_override_column_is_the_fixed_value(tmp_path):
    rows = [{'case_id': i, 'scenario': 'launch', ALPHA: a,
             'model.clutch.friction_coefficient_max': 0.6,
             'controller:model.clutch.friction_coefficient_max': 0.3,
             'status': 'ok', 'reason': '', 'sync_time_s': 6.0, 'max_power_w': 1.0,
             'slip_energy_j': 1.0, 'peak_current_a': 1.0} for i, a in enumerate([14.0, 17.0])]
    summary = write_report(write_results(tmp_path / 'r', rows), tmp_path / 'o')
    lines = figure_of(summary, 'profile_launch.png')['data']['boundary']
    # mu_max = 0.6 from the column the plant gets (not the controller's 0.3):
    # alpha_min = atan(0.3) = 16.7 deg; the base mu 0.38 self-locks below 10.76 deg
    assert [ln['at'] for ln in lines] == pytest.approx(
        [math.degrees(math.atan(0.3)), math.degrees(math.atan(0.19))])


def test_a_factor_column_scales_the_base_value(tmp_path):
    rows = [{'case_id': i, 'scenario': 'launch', ALPHA: a,
             'plant_sim:model.clutch.friction_coefficient*': 1.1,
             'status': 'ok', 'reason': '', 'sync_time_s': 6.0, 'max_power_w': 1.0,
             'slip_energy_j': 1.0, 'peak_current_a': 1.0,
             'amplification_ratio': 1.0} for i, a in enumerate([14.0, 17.0])]
    summary = write_report(write_results(tmp_path / 'r', rows), tmp_path / 'o')
    (factor,) = [p for p in summary['design']['parameters'] if p['name'].endswith('*')]
    assert factor['model_name'] is None and factor['description'].startswith('factor on:')
    lines = figure_of(summary, 'profile_launch.png')['data']['boundary']
    # the simulated mu is 0.38 * 1.1 = 0.418: it self-locks below atan(0.209)
    assert lines[1]['at'] == pytest.approx(math.degrees(math.atan(0.418 / 2)))
    points = figure_of(summary, 'fig10.png')['data']['points']
    assert [p['mu'] for p in points] == pytest.approx([0.418, 0.418])


def test_a_list_parameter_is_noted_and_on_no_axis(tmp_path):
    rows = [{'case_id': i, 'scenario': 'launch', MU: mu,
             'model.clutch.normal_force_points': json.dumps([0, 600 * k, 1800, 3600, 8000]),
             'status': 'ok', 'reason': '', 'sync_time_s': 6.0, 'max_power_w': 1.0,
             'slip_energy_j': 1.0, 'peak_current_a': 1.0}
            for i, (mu, k) in enumerate(itertools.product([0.3, 0.4], [1.0, 1.1]))]
    path = write_results(tmp_path / 'r', rows, {'design': {
        'names': [MU, 'model.clutch.normal_force_points'], 'set': [], 'range': []}})
    summary = write_report(path, tmp_path / 'o')
    assert [p['name'] for p in summary['design']['parameters']] == [MU]
    assert summary['notes'] == ['swept but not numbers (lists or text), so on no axis: '
                                'model.clutch.normal_force_points']
    assert 'so on no axis' in (tmp_path / 'o' / 'report.md').read_text()
