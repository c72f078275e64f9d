# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The ``sweep`` executable: a design study over the ROS-free closed loop.

``ros2 run clutch_actuator sweep --set NAME=LO:HI:N ... [--samples N --design
sobol|lhs|random --seed S --range NAME=LO:HI ...] [--scenario launch ...]
[--params-file FILE] [--out DIR] [--workers N | --scheduler tcp://HOST:8786]``
(also ``python -m clutch_actuator.sweep``).

Exit codes: 0 the sweep finished (whatever the cases' statuses), 1 the Dask
scheduler cannot be reached, 2 bad input (one line on stderr: an unknown
name with the closest one, a value outside its declared range, an empty
design, another sweep in ``--out`` without ``--force``), 130 interrupted (the
flushed results stay; the same command resumes). No ROS needed: rclpy is not
imported.
"""

import argparse
from collections import Counter
import math
import os
from pathlib import Path
import sys
import textwrap

from clutch_actuator.core.config import (
    closest_name, default_config_path, params_file_entries, STRICT_PARAMETER,
    unknown_parameter_message, UnknownParameterError, warn_to_stderr)
from clutch_actuator.core.errors import ConfigError
from clutch_actuator.nodes.cli import RaisingParser as _Parser, tool_text, UsageError

from . import results
from .case import make_case, run_case, STATUSES
from .design import build_design, DesignError, DESIGNS, lookup
from .engine import dask_engine, local_engine, run_cases, scheduler_address, SCHEDULER_ENV
from .montecarlo import DEFAULT_ENGAGE_WITHIN
from .progress import Progress

PROG = 'sweep'
#: The keys of the base params file that are checked against the parameter table.
PREFIXES = ('model', 'controller', 'supervisor', 'tcu')
CHECKED = 'its model, controller, supervisor and tcu trees'

EXAMPLES = f"""\
examples:
  # sync time, max power, slip energy over mu x alpha (10 x 6 launches)
  sweep --set model.clutch.friction_coefficient=0.27:0.45:10 \\
        --set model.plate.inclined_angle_deg=14:24:6 --out out/sweep/mu_alpha

  # a list, two scenarios, a base params file
  sweep --set controller.k_p=25,50,100 --scenario launch --scenario reverse \\
        --params-file my_rig.yaml --out out/sweep/kp

  # Monte Carlo of the plant only (controller and supervisor keep the nominal model)
  sweep --samples 256 --design sobol --seed 1 \\
        --range plant_sim:model.clutch.friction_coefficient=0.27:0.45 \\
        --range plant_sim:model.plate.friction.coulomb_pos=0.6:1.0 \\
        --range 'plant_sim:model.motor.inertia*=0.8:1.2' \\
        --range 'plant_sim:model.clutch.normal_force_points*=0.9:1.1' --out out/sweep/mc

  # the same sweep on a Dask cluster (dask scheduler; dask worker tcp://HOST:8786)
  sweep ... --scheduler tcp://HOST:8786        # or export {SCHEDULER_ENV}=tcp://HOST:8786

Rerun the same command with the same --out to resume: finished cases are not run again.
"""


def _integer(text, least):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not an integer: {text!r}') from None
    if value < least:
        raise argparse.ArgumentTypeError(f'must be >= {least}, got {value}')
    return value


def _count(text):
    """Parse an integer >= 0 (argparse ``type``)."""
    return _integer(text, 0)


def _positive(text):
    """Parse an integer >= 1 (argparse ``type``)."""
    return _integer(text, 1)


def build_parser():
    """Return the argument parser of the ``sweep`` executable."""
    parser = _Parser(
        prog=PROG, allow_abbrev=False, formatter_class=argparse.RawDescriptionHelpFormatter,
        description=textwrap.fill(
            'Run the closed loop (plant, controller, supervisor; no ROS) over a design of '
            'parameter values, on this machine (a process pool) or a Dask cluster, and '
            'write one row per case (inputs, status, KPIs) to DIR/cases.parquet and '
            'DIR/cases.csv as cases finish. Names are those of the params file '
            '(model.<dotted>, controller.<gain>, supervisor.<setting>), optionally for one '
            'node only: plant_sim:NAME, controller:NAME, supervisor:NAME; NAME* makes the '
            'values factors on the parameter (a number or each element of a list).', 79),
        epilog=EXAMPLES + '\n' + tool_text('--params-file', checked=CHECKED))
    design = parser.add_argument_group('design')
    design.add_argument('--set', dest='sets', action='append', default=[],
                        metavar='NAME=LO:HI:N|V1,V2',
                        help='a grid (N points from LO to HI inclusive) or a list of values; '
                             'several --set form the full factorial')
    design.add_argument('--samples', type=_count, metavar='N',
                        help='N sampled points over the --range box (with --set: each grid '
                             'point with each sample)')
    design.add_argument('--design', choices=DESIGNS, default='sobol',
                        help='sampling design: scrambled Sobol, Latin hypercube, uniform '
                             'random (scipy.stats.qmc; default: %(default)s)')
    design.add_argument('--seed', type=int, default=0,
                        help='seed of the sampling design (default: %(default)s)')
    design.add_argument('--range', dest='ranges', action='append', default=[],
                        metavar='NAME=LO:HI', help='a sampled parameter and its interval')
    design.add_argument('--ranges-file', type=Path, metavar='FILE',
                        help='sampled parameters and their intervals from a YAML mapping '
                             'NAME: [LO, HI] (e.g. the packaged config/uncertainty.yaml), '
                             'added to the --range ones')
    design.add_argument('--scenario', dest='scenarios', action='append', metavar='NAME',
                        help='scenario to run every point in (repeatable; default: launch)')
    design.add_argument('--params-file', type=Path, metavar='FILE',
                        help='base params file (default: the packaged one)')
    run = parser.add_argument_group('execution and results')
    run.add_argument('--out', type=Path, default=Path('out/sweep'), metavar='DIR',
                     help='results directory (default: %(default)s); an existing sweep of the '
                          'same design there is resumed')
    run.add_argument('--force', action='store_true',
                     help='discard the results of a different sweep in --out')
    run.add_argument('--workers', type=_positive, metavar='N',
                     help='local process-pool workers (default: one per core, '
                          f'{os.cpu_count()} here)')
    run.add_argument('--scheduler', metavar='ADDRESS',
                     help='run on the Dask cluster of this scheduler, e.g. tcp://HOST:8786 '
                          f'(default: ${SCHEDULER_ENV} when set, else the local pool)')
    run.add_argument('--max-attempts', type=_positive, default=3, metavar='N',
                     help='runs of a case whose worker is lost (default: %(default)s)')
    run.add_argument('--dry-run', action='store_true',
                     help='print the number of cases and the first ones; run nothing')
    report = parser.add_argument_group('report (written to DIR/report when the sweep ends)')
    report.add_argument('--no-report', action='store_true', help='write no report')
    report.add_argument('--x', metavar='NAME', help='x parameter of the KPI maps (a swept '
                        'name; default: mu when mu and alpha are swept, else the first)')
    report.add_argument('--y', metavar='NAME', help='y parameter of the KPI maps')
    report.add_argument('--engage-within', type=_time, default=DEFAULT_ENGAGE_WITHIN,
                        metavar='S', help='Monte Carlo: the share of launches ENGAGED at most '
                        'S s after the scenario start (default: %(default)s)')
    return parser


def _time(text):
    """Parse a time > 0 s (argparse ``type``)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not a number: {text!r}') from None
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f'expected a time > 0 s, got {text!r}')
    return value


def read_ranges_file(path):
    """
    Return the ``--range`` texts of a ranges file: a YAML mapping ``NAME: [LO, HI]``.

    :raises DesignError: unreadable or malformed file, an entry that is no pair of numbers
        (one line naming the file and the entry)
    """
    import yaml
    try:
        data = yaml.safe_load(Path(path).read_text())
    except OSError as err:
        raise DesignError(f'--ranges-file {path}: {err.strerror or err}') from None
    except yaml.YAMLError as err:
        mark = getattr(err, 'problem_mark', None)
        where = f':{mark.line + 1}' if mark is not None else ''
        raise DesignError(f'--ranges-file {path}{where}: not YAML ({getattr(err, "problem", err)})'
                          ) from None
    if not isinstance(data, dict) or not data:
        raise DesignError(f'--ranges-file {path}: expected a mapping NAME: [LO, HI], got '
                          f'{type(data).__name__}')
    texts = []
    for name, pair in data.items():
        if not (isinstance(pair, list) and len(pair) == 2 and
                all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in pair)):
            raise DesignError(f'--ranges-file {path}: {name}: expected [LO, HI], got {pair!r}')
        texts.append(f'{name}={pair[0]!r}:{pair[1]!r}')
    return texts


def parameter_table():
    """Return the closed loop's table of sweepable parameters."""
    from clutch_actuator.core.closed_loop import parameter_table as table
    return table()


def scenario_names():
    """Return the closed loop's scenario names."""
    from clutch_actuator.core.closed_loop import SCENARIOS
    return list(SCENARIOS)


def check_scenarios(names, known):
    """Return the scenarios to run, each checked (one line naming an unknown one)."""
    names = names or ['launch']
    for name in names:
        if name not in known:
            closest = closest_name(name, known)
            hint = f' (closest: {closest})' if closest else ''
            raise DesignError(f'unknown scenario {name!r}{hint}; the scenarios are '
                              f'{", ".join(known)}')
    duplicates = sorted({name for name in names if names.count(name) > 1})
    if duplicates:
        raise DesignError(f'--scenario {duplicates[0]} is given more than once')
    return names


def check_params_file(path, table, prog=PROG):
    """
    Refuse a key of the base params file that the closed loop would silently ignore.

    Every ``model.*``, ``controller.*``, ``supervisor.*`` and ``tcu.*`` key, in any
    block, must be a name of the parameter table (other keys are the nodes' own
    settings, which the closed loop does not read); ``strict_parameters: false`` in
    ``/**`` makes it a warning, as for the nodes.

    :param prog: the command named in the messages

    :raises ConfigError: unreadable file; UnknownParameterError naming the key, its
        line and the closest name
    """
    entries = params_file_entries(str(path))
    unknown = [e for e in entries if e.name.split('.')[0] in PREFIXES and e.name not in table]
    if not unknown:
        return
    problems = [unknown_parameter_message(e, prog, list(table)) for e in unknown]
    strict = [e.value for e in entries if e.block == '/**' and e.name == STRICT_PARAMETER]
    if not strict or strict[-1] is not False:
        raise UnknownParameterError(problems)
    for problem in problems:
        warn_to_stderr(prog)(problem)


def make_cases(design, scenarios, params_file):
    """Return every case: each design point in each scenario, ids ``NNNNNN-scenario``."""
    return [make_case(f'{index:06d}-{scenario}', scenario, design.overrides(index), params_file)
            for index in range(len(design.points)) for scenario in scenarios]


def _manifest(opts, design, scenarios, cases, params_path, params_sha):
    return {
        'fingerprint': results.design_fingerprint(cases, params_sha),
        'cases': len(cases),
        'scenarios': scenarios,
        'params_file': str(params_path),
        'params_sha256': params_sha,
        'design': {'set': list(opts.sets), 'range': list(opts.ranges),
                   'samples': opts.samples, 'design': opts.design if opts.samples else None,
                   'seed': opts.seed if opts.samples else None, 'names': list(design.names),
                   'points': len(design.points)},
        'versions': results.versions(),
    }


def _check_out(out, manifest, force):
    """Refuse a different sweep in ``out`` unless ``force`` (then discard it)."""
    old = results.read_manifest(out)
    has_rows = (Path(out) / results.DATASET).exists()
    if old is None and not has_rows:
        return
    if old is not None and old.get('fingerprint') == manifest['fingerprint']:
        return
    if not force:
        raise DesignError(f'--out {out} holds the results of another sweep (different design, '
                          f'scenarios or params file): choose another --out, or --force to '
                          f'discard them')
    results.clear(out)


def _print_dry_run(cases, total):
    print(f'{total} cases')
    for case in cases[:10]:
        settings = ', '.join(f'{k}={v}' for k, v in case['overrides'].items())
        print(f'{case["case_id"]}: {settings}')
    if len(cases) > 10:
        print(f'... ({len(cases) - 10} more)')


def _summary(counts, total, out):
    parts = ', '.join(f'{counts[s]} {s}' for s in STATUSES if counts.get(s))
    return (f'{PROG}: {total} cases: {parts or "none run"}; results in '
            f'{out / results.DATASET} and {out / results.CSV}')


def prepare(opts):
    """Check the options and return (design, scenarios, cases, manifest)."""
    table = parameter_table()
    if opts.ranges_file is not None:
        opts.ranges = list(opts.ranges) + read_ranges_file(opts.ranges_file)
    design = build_design(opts.sets, opts.ranges, opts.samples, opts.design, opts.seed, table)
    for option, name in (('--x', opts.x), ('--y', opts.y)):
        if name is not None and name not in design.names:
            raise DesignError(f'{option} {name}: not a swept parameter (swept: '
                              f'{", ".join(design.names) or "none"})')
    scenarios = check_scenarios(opts.scenarios, scenario_names())
    params_path = opts.params_file or default_config_path()
    try:
        params_sha = results.file_sha256(params_path)
    except OSError as err:
        raise DesignError(f'--params-file {params_path}: {err.strerror or err}') from None
    try:
        check_params_file(params_path, table)
    except ConfigError as err:
        raise DesignError(' '.join(str(err).split())) from None
    cases = make_cases(design, scenarios, opts.params_file)
    manifest = _manifest(opts, design, scenarios, cases, params_path, params_sha)
    kinds = {name: lookup(name, table).kind for name in design.names}
    return design, kinds, cases, manifest


def execute(opts, cases, kinds, manifest, runner):
    """Run the cases not yet in ``--out`` and write their rows; return the status counts."""
    out = opts.out
    try:
        lock = results.lock_out(out)
    except results.OutInUse as err:
        raise DesignError(str(err)) from None
    try:
        return _execute(opts, cases, kinds, manifest, runner, out)
    finally:
        lock.close()


def _execute(opts, cases, kinds, manifest, runner, out):
    _check_out(out, manifest, opts.force)
    done = results.finished_ids(out)
    todo = [case for case in cases if case['case_id'] not in done]
    address = scheduler_address(opts.scheduler)
    engine = dask_engine(address) if address else local_engine(opts.workers)
    with engine:
        results.write_manifest(out, dict(manifest, engine=engine.label))
        writer = results.ResultWriter(out, results.columns(list(kinds.items())))
        progress = Progress(len(cases), skipped=len(done), prog=PROG)
        progress.note(f'{len(cases)} cases ({len(done)} done before, {len(todo)} to run) on '
                      f'{engine.label}')
        if engine.dashboard:
            progress.note(f'Dask dashboard: {engine.dashboard}')
        by_id = {case['case_id']: case for case in todo}
        counts = Counter()

        def on_result(row):
            row.update(by_id[row['case_id']]['overrides'])
            writer.add(row)
            progress.add(row)
            counts[row['status']] += 1

        def on_tick():
            writer.tick()
            progress.tick()

        try:
            run_cases(todo, runner, engine, on_result, max_attempts=opts.max_attempts,
                      on_tick=on_tick)
        finally:
            writer.flush()
            progress.finish()
        writer.compact()
    table = results.read_results(out)
    return Counter(table.column('status').to_pylist()) if table is not None else counts


def main(args=None, runner=None):
    """
    Run the ``sweep`` executable.

    :param args: command-line arguments without the program name (default: sys.argv[1:])
    :param runner: the case runner (default: :func:`..case.run_case`); tests inject theirs
    :return: exit code
    """
    argv = sys.argv[1:] if args is None else [str(a) for a in args]
    try:
        opts = build_parser().parse_args(argv)
        design, kinds, cases, manifest = prepare(opts)
    except SystemExit as exc:   # --help
        return exc.code if isinstance(exc.code, int) else 0
    except (UsageError, DesignError) as err:
        print(f'{PROG}: error: {err}', file=sys.stderr)
        return 2
    for note in design.warnings:
        print(f'{PROG}: warning: {note}', file=sys.stderr)
    if opts.dry_run:
        _print_dry_run(cases, len(cases))
        return 0
    try:
        counts = execute(opts, cases, kinds, manifest, runner or run_case)
    except DesignError as err:
        print(f'{PROG}: error: {err}', file=sys.stderr)
        return 2
    except OSError as err:
        print(f'{PROG}: error: {err}', file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f'\n{PROG}: interrupted: the finished cases are in {opts.out}; the same command '
              f'resumes', file=sys.stderr)
        return 130
    print(_summary(counts, len(cases), opts.out), file=sys.stderr)
    if not opts.no_report:
        write_report_of(opts)
    return 0


def write_report_of(opts):
    """Write the report of the sweep in ``--out``; a report that fails is a warning."""
    from .report import ResultsError, write_report
    try:
        summary = write_report(opts.out, None, opts.x, opts.y, opts.engage_within)
    except (ResultsError, OSError) as err:
        print(f'{PROG}: warning: no report: {err}', file=sys.stderr)
        return
    print(f'{PROG}: report in {opts.out / "report" / "report.md"} '
          f'({len(summary["figures"])} figures, {len(summary["skipped"])} skipped)',
          file=sys.stderr)


if __name__ == '__main__':
    sys.exit(main())
