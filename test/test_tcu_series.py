# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""``tcu_series`` as a user runs it: the files it writes, and what it does with bad input."""

import json

from clutch_actuator.tcu_series import main
import pytest


@pytest.mark.timeout(120)
def test_a_short_series_writes_its_results_report_and_figures(tmp_path, capsys):
    out = tmp_path / 'tcu'
    assert main(['--launches', '2', '--out', str(out)]) == 0
    data = json.loads((out / 'series.json').read_text())
    assert [r['launch'] for r in data['adaptive']] == [1, 2]
    assert [r['adaptation'] for r in data['fixed']] == [False, False]
    assert {g['scenario'] for g in data['gearshifts']} == {'gearshift', 'gearshift_reverse'}
    for name in ('torque_phase.png', 'series_kpis.png', 'learnt_vs_true.png'):
        assert (out / name).read_bytes()[:8] == b'\x89PNG\r\n\x1a\n', name
    lines = (out / 'series.csv').read_text().splitlines()
    assert len(lines) == 1 + 4 and lines[0].startswith('launch,adaptation,')
    report = (out / 'report.md').read_text()
    assert '| torque error RMS, largest [% of target] |' in report
    text = capsys.readouterr().out
    assert 'adaptive: torque error RMS max' in text and 'gearshift' in text


@pytest.mark.parametrize('argv, message', [
    (['--launches', '0'], '--launches 0: expected 1 to 10000'),
    (['--launche', '3'], 'unrecognized arguments: --launche 3'),
    (['--launches', 'many'], "invalid int value: 'many'"),
])
def test_bad_arguments_are_refused_with_the_reason(capsys, argv, message):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith('tcu_series: error: ') and message in err


def test_a_typo_in_the_params_file_names_the_closest_key(tmp_path, capsys):
    params = tmp_path / 'p.yaml'
    params.write_text('/**:\n  ros__parameters:\n    tcu:\n      fill_tme: 0.1\n')
    assert main(['--launches', '1', '--params-file', str(params),
                 '--out', str(tmp_path / 'o')]) == 2
    err = capsys.readouterr().err
    assert 'tcu.fill_tme' in err and 'did you mean `tcu.fill_time`' in err
    assert not (tmp_path / 'o').exists()


def test_an_unwritable_output_is_an_error_not_a_traceback(tmp_path, capsys):
    blocker = tmp_path / 'file'
    blocker.write_text('')
    assert main(['--launches', '1', '--out', str(blocker / 'sub')]) == 2
    assert capsys.readouterr().err.startswith('tcu_series: error: ')
