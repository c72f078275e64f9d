# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The sweep engine and its results: statuses, incremental writing, resume, lost workers.

The closed loop is the stand-in of test/sweep_helpers.py, injected as the runner,
so these tests do not depend on the simulation's cost or values.
"""

from concurrent.futures import ProcessPoolExecutor
import csv
import functools
import re
import subprocess
import sys
import time

from clutch_actuator.sweep import case as case_module, cli, results
from clutch_actuator.sweep.engine import Engine, local_engine, run_cases
from clutch_actuator.sweep.progress import duration, Progress
import psutil
import pyarrow.parquet as pq
import pytest
import sweep_helpers
from sweep_helpers import fake_runner, killing_runner, SCENARIOS

MU = 'model.clutch.friction_coefficient'
ALPHA = 'model.plate.inclined_angle_deg'


@pytest.fixture(autouse=True)
def fake_closed_loop(monkeypatch):
    monkeypatch.setattr(cli, 'parameter_table', sweep_helpers.parameter_table)
    monkeypatch.setattr(cli, 'scenario_names', lambda: list(SCENARIOS))


def table_rows(out):
    return {row['case_id']: row for row in results.read_results(out).to_pylist()}


def csv_rows(out):
    with (out / results.CSV).open() as stream:
        return list(csv.DictReader(stream))


def test_statuses_of_the_injected_closed_loop():
    make = functools.partial(case_module.make_case, scenario='launch')
    rows = {k_p: fake_runner(make(f'c{k_p}', overrides={'controller.k_p': k_p}))
            for k_p in (100, 0, 13, 7, 8, 9, 99)}
    assert {k: (r['status'], r['reason']) for k, r in rows.items()} == {
        100: ('ok', ''),
        0: ('not_engaged', 'never reached ENGAGED (final state APPROACH)'),
        13: ('diverged', 'a sample of the simulation is not finite'),
        7: ('refused', "ParameterError: parameter 'controller.k_p' = 7: expected not 7 (test)"),
        8: ('refused', 'ConfigError: unknown parameter (test)'),
        9: ('refused', 'DesignError: mu_max >= 2 tan(alpha) (test)'),
        99: ('error', 'ZeroDivisionError: division by zero (test)')}
    assert rows[13]['amplification_ratio'] is None          # NaN is stored as missing
    assert rows[100]['sync_time_s'] == pytest.approx(0.86)
    assert rows[7]['sync_time_s'] is None and rows[7]['worker'].endswith(':' + str(
        __import__('os').getpid()))
    locked = fake_runner(make('l', overrides={MU: 0.9, ALPHA: 20.0}))
    assert (locked['status'], locked['reason']) == (
        'self_locked', 'the clutch did not open after DISENGAGE (self-locking: condition (22) '
        'violated)')
    assert case_module.classify('launch', {'self_locked': True, 'amplification_ratio': -0.5,
                                           'engaged_time_s': 6.0}) == (
        'self_locked', 'negative amplification T_c/T_a = -0.5 while slipping: the friction '
        'drives the plate by itself (condition (22) violated)')
    free = case_module.classify('free_motion', {'engaged_time_s': None, 'final_state': 'HOLD'})
    assert free == ('ok', '')
    assert case_module.classify('launch', {'engaged_time_s': 1.0, 'final_state': 'FAULT'})[0] \
        == 'not_engaged'


def test_a_sweep_writes_one_row_per_case_with_its_inputs_and_statuses(tmp_path, capsys):
    out = tmp_path / 'sweep'
    code = cli.main(['--set', f'{MU}=0.3:0.9:3', '--set', 'controller.k_p=0,13,7,99,100',
                     '--out', out, '--workers', '2'], runner=fake_runner)
    err = capsys.readouterr().err
    assert code == 0, err
    rows = table_rows(out)
    assert len(rows) == 15
    row = rows['000004-launch']      # mu 0.3, k_p 100
    assert (row[MU], row['controller.k_p'], row['status'], row['attempts']) == \
        (0.3, 100.0, 'ok', 1)
    assert rows['000014-launch']['status'] == 'self_locked'      # mu 0.9
    statuses = sorted(r['status'] for r in rows.values())
    assert statuses.count('refused') == 3 and statuses.count('error') == 3
    assert 'sweep: 15 cases: 1 ok, 1 not_engaged, 4 self_locked, 3 diverged, 3 refused, ' \
        '3 error; results in' in err
    assert [r['case_id'] for r in csv_rows(out)] == sorted(rows)
    manifest = results.read_manifest(out)
    assert manifest['cases'] == 15 and manifest['scenarios'] == ['launch']
    assert manifest['design']['set'] == [f'{MU}=0.3:0.9:3', 'controller.k_p=0,13,7,99,100']
    assert manifest['versions']['pyarrow'] and manifest['engine'].startswith('local process')
    assert list((out / results.DATASET).iterdir()) == [out / results.DATASET /
                                                       'part-000000.parquet']


def test_rows_are_flushed_in_batches_by_count_and_by_age(tmp_path):
    now = [0.0]
    schema = results.columns([(MU, 'float')])
    writer = results.ResultWriter(tmp_path, schema, flush_rows=3, flush_seconds=2.0,
                                  clock=lambda: now[0])
    make = functools.partial(case_module.make_case, scenario='launch')
    rows = [dict(fake_runner(make(f'{i:06d}-launch', overrides={MU: 0.3})), attempts=1,
                 **{MU: 0.3}) for i in range(5)]
    for row in rows[:3]:
        writer.add(row)
    assert results.finished_ids(tmp_path) == {r['case_id'] for r in rows[:3]}
    assert len(csv_rows(tmp_path)) == 3
    writer.add(rows[3])
    now[0] = 1.9
    writer.tick()
    assert len(results.finished_ids(tmp_path)) == 3         # younger than 2 s
    now[0] = 2.0
    writer.tick()
    assert len(results.finished_ids(tmp_path)) == 4 and len(csv_rows(tmp_path)) == 4
    writer.add(rows[4])
    writer.compact()
    assert sorted(p.name for p in (tmp_path / results.DATASET).iterdir()) == \
        ['part-000000.parquet']
    assert pq.read_table(tmp_path / results.DATASET).num_rows == 5


def test_an_interrupted_sweep_resumes_without_rerunning_finished_cases(
        tmp_path, monkeypatch, capsys):
    out, ran = tmp_path / 'sweep', tmp_path / 'ran'
    ran.mkdir()
    argv = ['--set', f'{MU}=0.3:0.5:4', '--set', f'{ALPHA}=15,20,25', '--out', out,
            '--workers', '1']
    monkeypatch.setattr(results, 'FLUSH_ROWS', 3)
    calls = []
    original_add = Progress.add

    def interrupt_at_the_seventh(self, row):
        calls.append(row['case_id'])
        if len(calls) == 7:
            raise KeyboardInterrupt
        original_add(self, row)
    monkeypatch.setattr(Progress, 'add', interrupt_at_the_seventh)
    assert cli.main(argv, runner=fake_runner) == 130
    assert 'interrupted: the finished cases are in' in capsys.readouterr().err
    first = table_rows(out)
    assert len(first) == 7                   # 2 batches of 3, and the 7th flushed on the way out
    assert len(csv_rows(out)) == 7
    monkeypatch.setattr(Progress, 'add', original_add)
    runner = functools.partial(sweep_helpers.recording_runner, record_dir=ran)
    assert cli.main(argv, runner=runner) == 0
    assert 'sweep: 12 cases (7 done before, 5 to run)' in capsys.readouterr().err
    rerun = {path.name for path in ran.iterdir()}
    assert rerun == {f'{i:06d}-launch' for i in range(12)} - set(first)
    rows = table_rows(out)
    assert len(rows) == 12 and all(rows[k] == v for k, v in first.items())
    assert sorted(r['case_id'] for r in csv_rows(out)) == sorted(rows)
    # Nothing left to do: the same command runs no case.
    assert cli.main(argv, runner=runner) == 0
    assert 'sweep: 12 cases (12 done before, 0 to run)' in capsys.readouterr().err
    assert len({path.name for path in ran.iterdir()}) == 5


def test_another_design_in_the_same_out_is_refused_unless_forced(tmp_path, capsys):
    out = tmp_path / 'sweep'
    assert cli.main(['--set', f'{MU}=0.3,0.4', '--out', out], runner=fake_runner) == 0
    capsys.readouterr()
    assert cli.main(['--set', f'{MU}=0.3,0.5', '--out', out], runner=fake_runner) == 2
    err = capsys.readouterr().err.strip()
    assert err == (f'sweep: error: --out {out} holds the results of another sweep (different '
                   'design, scenarios or params file): choose another --out, or --force to '
                   'discard them')
    assert cli.main(['--set', f'{MU}=0.3,0.5', '--out', out, '--force'],
                    runner=fake_runner) == 0
    assert sorted(r[MU] for r in table_rows(out).values()) == [0.3, 0.5]


@pytest.mark.timeout(120)
def test_a_killed_pool_worker_breaks_the_pool_and_its_cases_run_again(tmp_path):
    cases = [case_module.make_case(f'{i:06d}-launch', 'launch', {MU: 0.3}) for i in range(8)]
    rows = []
    runner = functools.partial(killing_runner, marker_dir=tmp_path)
    restarts = run_cases(cases, runner, local_engine(2), rows.append)
    assert restarts == 1
    assert (tmp_path / 'killed-000003-launch').exists()
    assert sorted(r['case_id'] for r in rows) == [c['case_id'] for c in cases]
    assert all(r['status'] == 'ok' for r in rows)
    by_id = {r['case_id']: r for r in rows}
    assert by_id['000003-launch']['attempts'] == 2
    assert by_id['000003-launch']['worker'] != (tmp_path / 'killed-000003-launch').read_text()
    assert by_id['000000-launch']['attempts'] == 1


@pytest.mark.timeout(120)
def test_a_case_that_kills_every_worker_is_given_up_after_max_attempts(tmp_path):
    cases = [case_module.make_case(f'{i:06d}-launch', 'launch', {MU: 0.3}) for i in range(3)]
    engine = Engine(make_executor=lambda: ProcessPoolExecutor(1), window=1, label='one',
                    workers=1)
    rows = []
    runner = functools.partial(sweep_helpers.always_killing_runner, victim='000001-launch')
    restarts = run_cases(cases, runner, engine, rows.append, max_attempts=2)
    assert restarts == 2
    by_id = {r['case_id']: r for r in rows}
    assert [by_id[k]['status'] for k in sorted(by_id)] == ['ok', 'error', 'ok']
    lost = by_id['000001-launch']
    assert lost['attempts'] == 2 and lost['reason'].startswith(
        'worker lost on 2 attempts: BrokenProcessPool: ')


@pytest.mark.slow
@pytest.mark.timeout(180)
def test_a_sweep_on_a_dask_local_cluster_survives_a_killed_worker(tmp_path, capsys):
    cloudpickle = pytest.importorskip('cloudpickle')
    distributed = pytest.importorskip('distributed')
    # A Dask worker does not have test/ on its path: ship the helpers by value.
    cloudpickle.register_pickle_by_value(sweep_helpers)
    try:
        with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                      dashboard_address='127.0.0.1:0') as cluster:
            out = tmp_path / 'sweep'
            runner = functools.partial(killing_runner, marker_dir=tmp_path)
            code = cli.main(['--set', f'{MU}=0.3:0.35:6', '--out', out, '--scheduler',
                             cluster.scheduler_address], runner=runner)
            err = capsys.readouterr().err
    finally:
        cloudpickle.unregister_pickle_by_value(sweep_helpers)
    assert code == 0, err
    assert f'on Dask cluster {cluster.scheduler_address}, 2 worker threads' in err
    assert re.search(r'^sweep: Dask dashboard: http://127\.0\.0\.1:\d+/status$', err,
                     re.MULTILINE), err
    assert (tmp_path / 'killed-000003-launch').exists()       # the kill happened
    rows = table_rows(out)
    assert sorted(rows) == [f'{i:06d}-launch' for i in range(6)]
    assert {k: (r['status'], r['reason']) for k, r in rows.items()} == {
        k: ('ok', '') for k in rows}
    assert results.read_manifest(out)['engine'].startswith('Dask cluster')


def test_progress_lines_on_a_log_and_on_a_terminal():
    class Stream:

        def __init__(self):
            self.text = ''

        def write(self, text):
            self.text += text

        def flush(self):
            pass

        def isatty(self):
            return False

    now = [0.0]
    log = Stream()
    progress = Progress(10, skipped=2, stream=log, clock=lambda: now[0], log_period=5.0)
    for status in ('ok', 'ok', 'diverged', 'ok'):
        now[0] += 1.0
        progress.add({'status': status})
        progress.tick()
    assert log.text.splitlines() == [
        'sweep: 3/10 cases (30 %), 1.00 cases/s, ETA 7s, elapsed 1s, 0 not ok']
    now[0] = 5.9
    progress.tick()
    assert len(log.text.splitlines()) == 1        # 4.9 s after the first line
    now[0] = 6.0
    progress.tick()
    assert log.text.splitlines()[-1] == \
        'sweep: 6/10 cases (60 %), 0.67 cases/s, ETA 6s, elapsed 6s, 1 not ok'
    tty = Stream()
    progress = Progress(4, stream=tty, clock=lambda: now[0], tty=True)
    progress.add({'status': 'ok'})
    progress.tick(force=True)
    progress.finish()
    assert tty.text.startswith('\r\033[Ksweep: 1/4 cases (25 %)') and tty.text.endswith('\n')
    assert [duration(s) for s in (42, 185, 3725, None)] == ['42s', '3m05s', '1h02m', '?']


def test_the_sweep_ends_with_its_report_unless_told_not_to(tmp_path, capsys):
    out = tmp_path / 'sweep'
    argv = ['--set', f'{MU}=0.3:0.6:3', '--set', 'model.plate.inclined_angle_deg=15:25:2',
            '--out', out, '--workers', '1']
    assert cli.main(argv, runner=fake_runner) == 0
    err = capsys.readouterr().err
    assert f'report in {out / "report" / "report.md"}' in err
    assert (out / 'report' / 'report.md').is_file()
    assert (out / 'report' / 'summary.json').is_file()
    other = tmp_path / 'quiet'
    assert cli.main(argv[:-4] + ['--out', other, '--workers', '1', '--no-report'],
                    runner=fake_runner) == 0
    assert not (other / 'report').exists()


def test_a_report_axis_must_be_a_swept_parameter(tmp_path, capsys):
    code = cli.main(['--set', f'{MU}=0.3:0.6:3', '--x', 'controller.k_p', '--out',
                     tmp_path / 's'], runner=fake_runner)
    err = capsys.readouterr().err
    assert code == 2
    assert err.strip() == ('sweep: error: --x controller.k_p: not a swept parameter (swept: '
                           f'{MU})')
    assert not (tmp_path / 's').exists()


def test_ranges_come_from_a_file_as_from_range_options(tmp_path, capsys):
    ranges = tmp_path / 'ranges.yaml'
    ranges.write_text(f'# the stated uncertainty\n{MU}: [0.3, 0.4]\n'
                      'plant_sim:model.plate.inclined_angle_deg: [15, 25]\n')
    assert cli.main(['--samples', '4', '--design', 'lhs', '--ranges-file', ranges,
                     '--dry-run']) == 0
    out = capsys.readouterr().out
    assert out.startswith('4 cases')
    assert f'{MU}=0.3' in out and 'plant_sim:model.plate.inclined_angle_deg=' in out


@pytest.mark.parametrize('text, expected', [
    ('{MU}: [0.3]\n', 'expected [LO, HI], got [0.3]'),
    ('{MU}: [0.3, x]\n', "expected [LO, HI], got [0.3, 'x']"),
    ('[1, 2]\n', 'expected a mapping NAME: [LO, HI], got list'),
    ('{MU}: [0.3, 0.4\n', 'not YAML'),
])
def test_a_malformed_ranges_file_is_one_line_naming_it(tmp_path, capsys, text, expected):
    ranges = tmp_path / 'ranges.yaml'
    ranges.write_text(text.replace('{MU}', MU))
    code = cli.main(['--samples', '4', '--ranges-file', ranges, '--dry-run'])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1, err
    assert err.startswith(f'sweep: error: --ranges-file {ranges}') and expected in err, err


def test_the_packaged_uncertainty_ranges_are_parameters_within_their_ranges(capsys):
    from clutch_actuator.core.config import config_file
    code = cli.main(['--samples', '8', '--design', 'lhs', '--ranges-file',
                     config_file('uncertainty.yaml'), '--dry-run'])
    assert code == 0, capsys.readouterr().err
    assert capsys.readouterr().out.startswith('8 cases')


def test_a_second_sweep_on_the_same_out_is_refused_while_the_first_runs(tmp_path, capsys):
    # The lock is a POSIX record lock, per process: the first sweep is another process.
    out = tmp_path / 'sweep'
    first = subprocess.Popen(
        [sys.executable, '-c', 'import sys; from clutch_actuator.sweep import results; '
         f'held = results.lock_out({str(out)!r}); print("held", flush=True); '
         'sys.stdin.read()'], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert first.stdout.readline().strip() == 'held'
        code = cli.main(['--set', f'{MU}=0.3:0.6:3', '--out', out], runner=fake_runner)
        err = capsys.readouterr().err.strip()
        assert code == 2
        assert err == (f'sweep: error: --out {out} is in use by another sweep (pid '
                       f'{first.pid}): wait for it, or choose another --out')
    finally:
        first.kill()            # killed outright: the lock ends with it
        first.wait()
    assert cli.main(['--set', f'{MU}=0.3:0.6:3', '--out', out, '--no-report'],
                    runner=fake_runner) == 0


KILLED_PARENT = r"""
import os, sys, time
from clutch_actuator.sweep.engine import local_engine
engine = local_engine(2)
pool = engine.make_executor()
pids = sorted(pool.submit(os.getpid).result() for _ in range(8))
print(' '.join(str(p) for p in set(pids)), flush=True)
time.sleep(60)
"""


@pytest.mark.timeout(60)
def test_pool_workers_end_when_the_sweep_is_killed_outright():
    proc = subprocess.Popen([sys.executable, '-c', KILLED_PARENT], stdout=subprocess.PIPE,
                            text=True)
    try:
        workers = [int(p) for p in proc.stdout.readline().split()]
        assert workers
    finally:
        proc.kill()             # SIGKILL: no shutdown of the pool
        proc.wait()
    deadline = time.monotonic() + 30.0
    alive = workers
    while alive and time.monotonic() < deadline:
        alive = [p for p in alive if psutil.pid_exists(p) and
                 psutil.Process(p).status() != psutil.STATUS_ZOMBIE]
        time.sleep(0.1)
    assert not alive, f'pool workers {alive} outlived their sweep'
