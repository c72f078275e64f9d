# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The sweep on the real closed loop (clutch_actuator.core.closed_loop), end to end.

Few cases each (a launch is about 0.3 s of CPU after the plant kernel is
compiled): the rows must be those of :func:`closed_loop.simulate` called
directly, value for value, and the parameter names of the help's examples must
be names of the parameter table.
"""

import re

from clutch_actuator.core.closed_loop import parameter_table, simulate
from clutch_actuator.core.config import default_config_path
from clutch_actuator.sweep import cli, results
from clutch_actuator.sweep.case import metric_columns, run_case
from clutch_actuator.sweep.design import build_design
import pytest
import yaml

MU = 'model.clutch.friction_coefficient'
ALPHA = 'model.plate.inclined_angle_deg'


def test_the_names_of_the_help_examples_are_parameters():
    found = re.findall(r"--(set|range) '?([^'\s]+=[^'\s]+)", cli.EXAMPLES)
    assert len(found) >= 6
    table = parameter_table()
    for option, text in found:
        if option == 'set':
            build_design([text], table=table)
        else:
            build_design([], [text], samples=2, table=table)


def test_a_node_qualified_name_must_name_a_node_that_reads_it(capsys):
    assert cli.main(['--set', 'plant_sim:controller.k_p=10', '--dry-run']) == 2
    assert capsys.readouterr().err == ('sweep: error: plant_sim:controller.k_p: plant_sim does '
                                       'not read controller.k_p (read by controller)\n')
    assert cli.main(['--set', 'model.clutch.friction_coefficient=0.3:1.2:4', '--dry-run']) == 2
    assert capsys.readouterr().err == ('sweep: error: model.clutch.friction_coefficient = 1.2 '
                                       'is outside its range [0.05, 1]\n')


def write_params(path, **shared):
    data = yaml.safe_load(default_config_path().read_text())
    data['/**']['ros__parameters'].update(shared)
    data['/**']['ros__parameters']['model']['clutch']['friction_coeficient'] = 0.3
    data.setdefault('/**/controller', {'ros__parameters': {}})['ros__parameters'][
        'controller'] = {'k_pp': 1.0}
    path.write_text(yaml.safe_dump(data))
    return path


def test_a_typo_in_the_base_params_file_is_refused_with_the_closest_name(tmp_path, capsys):
    path = write_params(tmp_path / 'typo.yaml')
    assert cli.main(['--set', f'{MU}=0.3', '--params-file', path, '--dry-run']) == 2
    err = capsys.readouterr().err
    assert err.startswith(f'sweep: error: {path}:')
    assert 'unknown parameter `model.clutch.friction_coeficient` in block `/**` read by sweep; '\
        'did you mean `model.clutch.friction_coefficient`?' in err
    assert '(and 1 more: `controller.k_pp`)' in err and len(err.splitlines()) == 1
    lenient = write_params(tmp_path / 'lenient.yaml', strict_parameters=False)
    assert cli.main(['--set', f'{MU}=0.3', '--params-file', lenient, '--dry-run']) == 0
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 2 and all(line.startswith('sweep: warning: ') for line in err)
    assert 'did you mean `controller.k_p`?' in err[1]


@pytest.mark.slow
@pytest.mark.timeout(120)
def test_a_sweep_on_the_closed_loop_gives_the_rows_of_simulate(tmp_path, capsys):
    out = tmp_path / 'sweep'
    code = cli.main(['--set', f'plant_sim:{MU}=0.3,0.42', '--scenario', 'launch',
                     '--scenario', 'release', '--out', out, '--workers', '2'])
    err = capsys.readouterr().err
    assert code == 0, err
    rows = {row['case_id']: row for row in results.read_results(out).to_pylist()}
    assert sorted(rows) == ['000000-launch', '000000-release', '000001-launch',
                            '000001-release']
    for case_id, mu in (('000000-launch', 0.3), ('000001-release', 0.42)):
        row = rows[case_id]
        scenario = case_id.split('-')[1]
        direct = metric_columns(simulate(scenario, {f'plant_sim:{MU}': mu}).metrics)
        assert row[f'plant_sim:{MU}'] == mu and row['scenario'] == scenario
        assert row['status'] == 'ok', row['reason']
        assert {k: row[k] for k in direct if k not in ('sim_wall_time_s', 'real_time_factor')} \
            == {k: v for k, v in direct.items() if k not in ('sim_wall_time_s',
                                                             'real_time_factor')}
    assert rows['000000-launch']['final_state'] == 'ENGAGED'
    assert rows['000000-release']['release_time_s'] > 0.0
    # Another friction coefficient of the plant, another launch.
    assert rows['000000-launch']['sync_time_s'] != rows['000001-launch']['sync_time_s']


def test_factors_scale_numbers_and_lists_and_must_be_positive(capsys):
    assert cli.main(['--set', 'plant_sim:model.clutch.normal_force_points*=0.9,1.1', '--range',
                     'model.motor.inertia*=0.8:1.2', '--samples', '2', '--dry-run']) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0] == '4 cases'
    assert out[1].startswith('000000-launch: plant_sim:model.clutch.normal_force_points*=0.9, '
                             'model.motor.inertia*=')
    for argv, line in (
            (['--set', 'model.sensors.seed*=2'], 'sweep: error: model.sensors.seed*: a factor '
             'scales a number or a list of numbers; model.sensors.seed is of kind int'),
            (['--set', 'model.plate.inertia*=0,1'], 'sweep: error: model.plate.inertia* = 0: '
             'a factor must be a positive, finite number'),
            (['--set', 'model.plate.inertia**=1'], 'sweep: error: unknown parameter '
             "'model.plate.inertia*' (closest: model.plate.inertia)")):
        assert cli.main(argv + ['--dry-run']) == 2
        assert capsys.readouterr().err.startswith(line)


@pytest.mark.slow
@pytest.mark.timeout(60)
def test_a_factor_case_runs_as_the_closed_loop_scales_it():
    key = 'plant_sim:model.clutch.normal_force_points*'
    row = run_case({'case_id': 'f', 'scenario': 'launch', 'params_file': None,
                    'overrides': {key: 1.2}})
    direct = metric_columns(simulate('launch', {key: 1.2}).metrics)
    assert row['status'] == 'ok', row['reason']
    assert row['sync_time_s'] == direct['sync_time_s']
    assert row['max_power_w'] == direct['max_power_w']
    refused = run_case({'case_id': 'g', 'scenario': 'launch', 'params_file': None,
                        'overrides': {'model.plate.inertia*': 1e6}})
    assert refused['status'] == 'refused' and 'model.plate.inertia' in refused['reason']


@pytest.mark.timeout(60)
def test_a_refused_design_and_a_bad_value_are_results_not_crashes():
    refused = run_case({'case_id': 'a', 'scenario': 'launch', 'params_file': None,
                        'overrides': {ALPHA: 5.0}})
    assert refused['status'] == 'refused'
    assert refused['reason'].startswith('DesignError: ')
    bad = run_case({'case_id': 'b', 'scenario': 'launch', 'params_file': None,
                    'overrides': {'model.motor.resistance': -1.0}})
    assert bad['status'] == 'refused' and 'model.motor.resistance' in bad['reason']
    unknown = run_case({'case_id': 'c', 'scenario': 'no_such_scenario', 'params_file': None,
                        'overrides': {}})
    assert unknown['status'] == 'refused' and 'no_such_scenario' in unknown['reason']


@pytest.mark.slow
@pytest.mark.timeout(60)
def test_self_locking_below_the_admissible_angle_is_a_status():
    def launch(alpha):
        return run_case({'case_id': f'a{alpha}', 'scenario': 'launch', 'params_file': None,
                         'overrides': {ALPHA: alpha, 'model.allow_self_locking': True}})
    locked, releasable = launch(10.0), launch(14.0)
    # mu R_c = 0.38 * 0.085 > 2 r_p tan(10 deg) = 0.030 m: the wedge locks (eq. (22)).
    assert locked['status'] == 'self_locked'
    assert locked['reason'].startswith('negative amplification T_c/T_a = -')
    assert locked['amplification_ratio'] < 0.0
    assert releasable['status'] == 'ok' and releasable['amplification_ratio'] > 1.0


@pytest.mark.slow
@pytest.mark.timeout(120)
def test_a_sweep_of_the_closed_loop_on_a_dask_local_cluster(tmp_path, capsys):
    distributed = pytest.importorskip('distributed')
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address='127.0.0.1:0') as cluster:
        out = tmp_path / 'sweep'
        code = cli.main(['--samples', '2', '--design', 'lhs', '--seed', '5', '--range',
                         f'plant_sim:{MU}=0.3:0.44', '--out', out, '--scheduler',
                         cluster.scheduler_address])
        err = capsys.readouterr().err
    assert code == 0, err
    rows = results.read_results(out).to_pylist()
    assert [(r['case_id'], r['status']) for r in rows] == [('000000-launch', 'ok'),
                                                           ('000001-launch', 'ok')]
    direct = simulate('launch', {f'plant_sim:{MU}': rows[1][f'plant_sim:{MU}']}).metrics
    assert rows[1]['sync_time_s'] == direct['sync_time_s']
    assert rows[1]['slip_energy_j'] == direct['slip_energy_j']
    assert results.read_manifest(out)['design'][
        'design'] == 'lhs'
