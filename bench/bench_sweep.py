# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Sweep throughput: cases per second serial, on the local pool and on Dask LocalClusters.

Run: ``.venv/bin/python bench/bench_sweep.py`` (about 2-3 min on 2 cores).
Prints figures; asserts nothing. Every engine runs the same cases through
:func:`clutch_actuator.sweep.engine.run_cases` (the sweep's one code path):

* serial: the runner called in this process, one case after another;
* pool N: the local ``ProcessPoolExecutor`` of the sweep with N workers;
* dask N: a ``distributed.LocalCluster`` of N single-threaded worker processes.

Each engine is warmed up first (one case per worker: process start, imports,
JIT) and that start time is reported apart. Figures: cases per second, the
speed-up over serial (scaling efficiency: the target is >= 1.8x on 2 workers),
the overhead per case (worker time per case minus the serial time per case),
the resident memory of each worker, and the time 10^5 cases would take on N
workers from the measured per-case cost. The cases are the real closed loop
(``launch`` with mu spread over [0.27, 0.45]) when
``clutch_actuator.core.closed_loop`` exists, else a CPU-bound stand-in of
``--stand-in`` seconds per case.
"""

import argparse
from concurrent.futures import ProcessPoolExecutor
import functools
import os
from pathlib import Path
import statistics
import sys
import time

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from clutch_actuator.sweep.case import make_case, run_case  # noqa: E402
from clutch_actuator.sweep.engine import (  # noqa: E402
    dask_engine, Engine, local_engine, run_cases)
import psutil  # noqa: E402

MU = 'model.clutch.friction_coefficient'


def stand_in_runner(case, seconds):
    """Burn ``seconds`` of CPU and return a row shaped like run_case's."""
    end = time.thread_time() + seconds
    total = 0.0
    while time.thread_time() < end:
        for i in range(1000):
            total += i * 1e-9
    return {'case_id': case['case_id'], 'scenario': case['scenario'], 'status': 'ok',
            'reason': '', 'wall_time_s': seconds, 'cpu_time_s': seconds,
            'worker': f'{os.getpid()}'}


def spin(seconds):
    """Spin for ``seconds`` of wall time; return the CPU time this process got."""
    start, cpu = time.perf_counter(), time.process_time()
    while time.perf_counter() - start < seconds:
        sum(range(1000))
    return time.process_time() - cpu


def cpu_share(workers, seconds=2.0):
    """Return the cores ``workers`` spinning processes get now (the rest is others' load)."""
    with ProcessPoolExecutor(workers) as pool:
        list(pool.map(spin, [0.05] * workers))       # start the processes
        return sum(pool.map(spin, [seconds] * workers)) / seconds


def have_closed_loop():
    try:
        import clutch_actuator.core.closed_loop  # noqa: F401
    except ImportError:
        return False
    return True


def cases(n, scenario, tag):
    mus = [0.27 + 0.18 * i / max(1, n - 1) for i in range(n)]
    return [make_case(f'{tag}-{i:06d}', scenario, {MU: mu}) for i, mu in enumerate(mus)]


def timed(engine, batch, runner):
    rows = []
    start = time.perf_counter()
    run_cases(batch, runner, engine, rows.append)
    elapsed = time.perf_counter() - start
    bad = [r for r in rows if r['status'] != 'ok']
    if bad:
        print(f'  note: {len(bad)} of {len(rows)} cases not ok, e.g. {bad[0]["status"]}: '
              f'{bad[0]["reason"]}')
    return elapsed, rows


class Pinned:
    """An engine whose executor is made once and kept (warm-up and timing share it)."""

    def __init__(self, engine):
        self.engine = engine
        self.executor = engine.make_executor()

    def view(self):
        """Return an Engine that hands out the kept executor without closing it."""
        executor = self.executor

        class Keep:
            submit = executor.submit

            def shutdown(self, wait=True):
                pass
        return Engine(make_executor=Keep, window=self.engine.window, label=self.engine.label,
                      workers=self.engine.workers)


def pool_rss(executor):
    return [psutil.Process(pid).memory_info().rss for pid in executor._processes]


def dask_rss(client):
    return list(client.run(lambda: __import__('psutil').Process().memory_info().rss).values())


def local_cluster_engine(workers):
    """Start a LocalCluster of single-threaded worker processes; return its engine."""
    from distributed import LocalCluster
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           dashboard_address=None)
    engine = dask_engine(cluster.scheduler_address)
    close = engine.close

    def close_both():
        close()
        cluster.close()
    engine.close = close_both
    return engine


def measure(name, engine_factory, workers, n_per_worker, scenario, runner, rss_of):
    start = time.perf_counter()
    engine = engine_factory()
    pinned = Pinned(engine)
    timed(pinned.view(), cases(workers, scenario, f'{name}-warm'), runner)
    startup = time.perf_counter() - start
    elapsed, rows = timed(pinned.view(), cases(n_per_worker * workers, scenario, name), runner)
    rss = rss_of(pinned)
    pinned.executor.shutdown(wait=True)
    engine.close()
    return {'name': name, 'workers': workers, 'cases': len(rows), 'elapsed': elapsed,
            'rate': len(rows) / elapsed, 'startup': startup, 'rss': rss,
            'case_time': statistics.mean(r['wall_time_s'] for r in rows),
            'case_cpu': statistics.mean(r['cpu_time_s'] for r in rows)}


def serial(n, scenario, runner):
    runner(cases(1, scenario, 'serial-warm')[0])     # imports, JIT
    batch = cases(n, scenario, 'serial')
    start = time.perf_counter()
    rows = [runner(case) for case in batch]
    elapsed = time.perf_counter() - start
    return {'name': 'serial', 'workers': 1, 'cases': len(rows), 'elapsed': elapsed,
            'rate': len(rows) / elapsed, 'startup': 0.0,
            'rss': [psutil.Process().memory_info().rss], 'case_time': elapsed / len(rows),
            'case_cpu': statistics.mean(r['cpu_time_s'] for r in rows)}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--cases', type=int, default=12,
                        help='timed cases per worker (default: %(default)s)')
    parser.add_argument('--scenario', default='launch', help='closed-loop scenario')
    parser.add_argument('--stand-in', type=float, default=None, metavar='SECONDS',
                        help='use a CPU-bound stand-in of this cost per case')
    parser.add_argument('--skip-dask', action='store_true', help='serial and pool only')
    args = parser.parse_args()
    if args.stand_in is None and have_closed_loop():
        runner, what = run_case, f'the closed loop, scenario {args.scenario}'
    else:
        seconds = args.stand_in or 0.2
        runner = functools.partial(stand_in_runner, seconds=seconds)
        what = f'a CPU-bound stand-in of {seconds * 1e3:.0f} ms per case'
    print(f'cases: {what}; {os.cpu_count()} cores, load average '
          f'{os.getloadavg()[0]:.2f} at start')
    shares = {n: cpu_share(n) for n in (1, 2)}
    print(f'cores we get now: {shares[1]:.2f} with 1 spinning process, {shares[2]:.2f} with 2 '
          f'(the best speed-up of 2 workers now: {shares[2] / shares[1]:.2f}x)')
    base = serial(args.cases, args.scenario, runner)
    figures = [base]
    for workers in (1, 2):
        figures.append(measure(f'pool {workers}', functools.partial(local_engine, workers),
                               workers, args.cases, args.scenario, runner,
                               lambda p: pool_rss(p.executor)))
    if not args.skip_dask:
        for workers in (1, 2):
            figures.append(measure(
                f'dask {workers}', functools.partial(local_cluster_engine, workers), workers,
                args.cases, args.scenario, runner, lambda p: dask_rss(p.executor._client)))
    per_case = base['elapsed'] / base['cases']
    print(f'{"engine":8} {"cases":>5} {"cases/s":>8} {"speed-up":>8} {"overhead/case":>13} '
          f'{"CPU/case":>9} {"start":>6} {"RSS/worker":>10}')
    for fig in figures:
        overhead = fig['elapsed'] * fig['workers'] / fig['cases'] - per_case
        rss = statistics.mean(fig['rss']) / 2**20
        print(f'{fig["name"]:8} {fig["cases"]:5d} {fig["rate"]:8.2f} '
              f'{fig["rate"] / base["rate"]:7.2f}x {overhead * 1e3:10.1f} ms '
              f'{fig["case_cpu"] * 1e3:6.0f} ms {fig["startup"]:5.1f}s {rss:7.0f} MiB')
    print(f'serial cost per case: {per_case * 1e3:.1f} ms (run_case wall time '
          f'{base["case_time"] * 1e3:.1f} ms)')
    dask2 = next((f for f in figures if f['name'] == 'dask 2'), None)
    best = dask2 or figures[-1]
    efficiency = best['rate'] / base['rate'] / best['workers']
    overhead = max(0.0, best['elapsed'] * best['workers'] / best['cases'] - per_case)
    print(f'10^5 cases, from {per_case * 1e3:.1f} ms per case + {overhead * 1e3:.1f} ms '
          f'overhead ({best["name"]}, per-worker efficiency {efficiency:.2f}):')
    for workers in (1, 2, 8, 32, 128):
        hours = 1e5 * (per_case + overhead) / workers / 3600
        print(f'  {workers:4d} workers: {hours:7.2f} h')
    print(f'load average at the end: {os.getloadavg()[0]:.2f} (the cores are shared: '
          f'run it a few times)')


if __name__ == '__main__':
    main()
