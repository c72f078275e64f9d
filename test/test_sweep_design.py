# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The design of a sweep: grids, lists, factorials, seeded samples, and every bad input.

Bad input goes through the executable's ``main(argv)``: exit code 2 and one line
on stderr naming what was wrong. The parameter table is a stand-in
(test/sweep_helpers.py) so the ranges here do not move with the params file.
"""

from pathlib import Path
import re
import subprocess
import sys

from clutch_actuator.sweep import cli
from clutch_actuator.sweep.design import build_design, DesignError, parse_set
import numpy as np
import pytest
import sweep_helpers
from sweep_helpers import SCENARIOS, TABLE

MU = 'model.clutch.friction_coefficient'
ALPHA = 'model.plate.inclined_angle_deg'


@pytest.fixture(autouse=True)
def fake_closed_loop(monkeypatch):
    monkeypatch.setattr(cli, 'parameter_table', sweep_helpers.parameter_table)
    monkeypatch.setattr(cli, 'scenario_names', lambda: list(SCENARIOS))


def refused(capsys, argv):
    """Run the CLI; return its one line of stderr after checking exit code 2."""
    code = cli.main(argv)
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith('sweep: error: ')
    return lines[0]


def test_a_grid_is_an_inclusive_linspace():
    name, values = parse_set(f'{MU}=0.27:0.45:10', TABLE)
    assert name == MU
    assert values == list(np.linspace(0.27, 0.45, 10))
    assert values[0] == 0.27 and values[-1] == 0.45


def test_a_list_and_a_single_value_and_an_integer_parameter():
    assert parse_set('controller.k_p=50,100,200', TABLE) == ('controller.k_p',
                                                             [50.0, 100.0, 200.0])
    assert parse_set('supervisor.approach_time=3', TABLE) == ('supervisor.approach_time', [3.0])
    assert parse_set('model.motor.pole_pairs=2:8:4', TABLE) == \
        ('model.motor.pole_pairs', [2, 4, 6, 8])
    assert parse_set('model.allow_self_locking=true,false', TABLE)[1] == [True, False]


def test_a_list_parameter_takes_yaml_lists_separated_by_semicolons():
    name, values = parse_set('model.clutch.stroke_points=[0, 0.001];[0, 0.002, 0.004]', TABLE)
    assert values == [[0, 0.001], [0, 0.002, 0.004]]
    with pytest.raises(DesignError, match=r'stroke_points = 0.5 is outside its range'):
        parse_set('model.clutch.stroke_points=[0, 0.5]', TABLE)
    with pytest.raises(DesignError, match='is not a value of kind list'):
        parse_set('model.clutch.stroke_points=0.1', TABLE)


def test_several_sets_form_the_full_factorial_first_varying_slowest():
    design = build_design([f'{MU}=0.3:0.4:3', f'{ALPHA}=15,20'], table=TABLE)
    assert design.names == (MU, ALPHA)
    assert len(design.points) == 6
    assert design.points[:3] == ((0.3, 15.0), (0.3, 20.0), (0.35, 15.0))
    assert design.overrides(5) == {MU: 0.4, ALPHA: 20.0}


def test_node_qualified_names_are_checked_by_their_parameter():
    design = build_design([f'plant_sim:{MU}=0.3,0.4'], table=TABLE)
    assert design.names == (f'plant_sim:{MU}',)
    with pytest.raises(DesignError, match=r'outside its range \[0.05, 1\]'):
        build_design([f'plant_sim:{MU}=1.5'], table=TABLE)


@pytest.mark.parametrize('kind', ['sobol', 'lhs', 'random'])
def test_samples_have_the_size_the_box_and_a_seed_that_repeats_them(kind):
    ranges = [f'{MU}=0.27:0.45', f'{ALPHA}=14:24']
    one = build_design([], ranges, samples=16, design=kind, seed=3, table=TABLE)
    two = build_design([], ranges, samples=16, design=kind, seed=3, table=TABLE)
    other = build_design([], ranges, samples=16, design=kind, seed=4, table=TABLE)
    assert len(one.points) == 16 and one.points == two.points and one.points != other.points
    values = np.array(one.points)
    assert values[:, 0].min() >= 0.27 and values[:, 0].max() <= 0.45
    assert values[:, 1].min() >= 14.0 and values[:, 1].max() <= 24.0
    assert one.warnings == ()           # 16 is a power of 2


def test_lhs_puts_one_sample_in_each_stratum():
    design = build_design([], [f'{MU}=0.2:0.6'], samples=8, design='lhs', seed=0, table=TABLE)
    strata = sorted(int((mu - 0.2) / 0.05) for (mu,) in design.points)
    assert strata == list(range(8))


def test_sets_times_samples_and_integer_samples_are_rounded():
    design = build_design(['controller.k_p=50,100'], ['model.motor.pole_pairs=1:12'],
                          samples=4, design='random', seed=1, table=TABLE)
    assert len(design.points) == 8
    assert all(isinstance(poles, int) and 1 <= poles <= 12 for _, poles in design.points)
    assert [k for k, _ in design.points] == [50.0] * 4 + [100.0] * 4


def test_sobol_with_a_size_not_a_power_of_two_warns_in_one_line(capsys):
    code = cli.main(['--samples', '10', '--range', f'{MU}=0.27:0.45', '--dry-run'])
    captured = capsys.readouterr()
    assert code == 0
    assert captured.err == ("sweep: warning: The balance properties of Sobol' points require "
                            'n to be a power of 2.\n')
    assert captured.out.startswith('10 cases\n000000-launch: ')


def test_dry_run_counts_every_point_in_every_scenario(capsys):
    code = cli.main(['--set', f'{MU}=0.3:0.4:3', '--scenario', 'launch', '--scenario',
                     'reverse', '--dry-run'])
    out = capsys.readouterr().out.splitlines()
    assert code == 0
    assert out[0] == '6 cases'
    assert out[1:3] == [f'000000-launch: {MU}=0.3', f'000000-reverse: {MU}=0.3']


@pytest.mark.parametrize('argv, expected', [
    (['--set', 'model.clutch.friction_coef=0.3'],
     "unknown parameter 'model.clutch.friction_coef' (closest: "
     'model.clutch.friction_coefficient)'),
    (['--range', 'controller.kp=1:2', '--samples', '4'],
     "unknown parameter 'controller.kp' (closest: controller.k_p)"),
    (['--set', f'plant:{MU}=0.3'], "unknown node 'plant' in"),
    (['--set', f'{MU}=0.27:1.45:10'],
     'model.clutch.friction_coefficient = 1.45 is outside its range [0.05, 1]'),
    (['--set', f'{ALPHA}=0,20'], 'model.plate.inclined_angle_deg = 0 is outside its range '
                                 '[1, 45] deg'),
    (['--set', 'controller.k_p=-1'], 'controller.k_p = -1 is outside its range [0, inf]'),
    (['--samples', '4', '--range', f'{MU}=0.01:0.4'],
     'model.clutch.friction_coefficient = 0.01 is outside its range'),
    (['--set', f'{MU}=0.3:0.4:0'], f'empty design: --set {MU} has no value (N = 0)'),
    (['--samples', '0', '--range', f'{MU}=0.3:0.4'], 'empty design: --samples 0'),
    ([], 'empty design: give --set'),
    (['--set', f'{MU}=abc'], f"{MU}: 'abc' is not a value of kind float"),
    (['--set', f'{MU}=0.3:0.4'], 'a grid is LO:HI:N (N points, inclusive)'),
    (['--set', f'{MU}=0.3:0.4:x'], 'N must be an integer'),
    (['--set', 'model.motor.pole_pairs=1:4:3'], 'are not integers'),
    (['--set', f'{MU}'], 'expected NAME=VALUE'),
    (['--set', f'{MU}=0.3', '--set', f'{MU}=0.4'], 'given more than once'),
    (['--range', f'{MU}=0.3:0.4'], '--range needs --samples N'),
    (['--samples', '4'], '--samples needs at least one --range'),
    (['--samples', '4', '--range', f'{MU}=0.4:0.3'], 'LO must be below HI'),
    (['--set', f'{MU}=0.3', '--scenario', 'lanch'],
     "unknown scenario 'lanch' (closest: launch)"),
    (['--set', f'{MU}=0.3', '--design', 'halton'], 'argument --design: invalid choice'),
    (['--set', f'{MU}=0.3', '--params-file', '/nonexistent/p.yaml'],
     '--params-file /nonexistent/p.yaml: No such file or directory'),
    (['--set', f'{MU}=0.3', '--work'], 'unrecognized arguments: --work'),
    (['--set', f'{MU}=0.3', '--workers', '0'], 'argument --workers: must be >= 1, got 0'),
])
def test_bad_input_is_one_line_naming_it_and_exit_2(capsys, argv, expected):
    assert expected in refused(capsys, argv + ['--dry-run'])


def test_a_non_finite_value_is_outside_every_range(capsys):
    line = refused(capsys, ['--set', f'{MU}=nan', '--dry-run'])
    assert 'model.clutch.friction_coefficient = nan is outside its range' in line


def test_help_has_examples_and_the_params_file(capsys):
    assert cli.main(['--help']) == 0
    out = capsys.readouterr().out
    assert out.startswith('usage: sweep ')
    assert 'examples:' in out and '--scheduler tcp://HOST:8786' in out
    assert 'Params file: --params-file FILE' in ' '.join(out.split())


def test_the_sweep_imports_no_rclpy_and_dask_only_for_a_scheduler():
    code = ('import sys; import clutch_actuator.sweep.cli, clutch_actuator.sweep.engine, '
            'clutch_actuator.sweep.results, clutch_actuator.sweep.case; '
            'print(sorted(m for m in ("rclpy", "distributed") if m in sys.modules))')
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                            timeout=60, check=True)
    assert result.stdout.strip() == '[]'
    sources = (Path(cli.__file__).parent).glob('*.py')
    assert not [path.name for path in sources
                if re.search(r'^\s*(import|from) rclpy', path.read_text(), re.MULTILINE)]
