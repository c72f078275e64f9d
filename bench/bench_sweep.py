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
speed-up over serial, the scaling of 2 workers over 1 worker of the same
engine (paired per round: the target is >= 1.8x; the serial runs share this
process with the engines' client threads, so they are slower per case),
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


def cpu_share(pool, workers, seconds=0.5):
    """Return the cores ``workers`` spinning processes get now (the rest is others' load)."""
    return sum(pool.map(spin, [seconds] * workers)) / seconds


def have_closed_loop():
    try:
        import clutch_actuator.core.closed_loop  # noqa: F401
    except ImportError:
        return False
    return True


def cases(n, scenario, tag):
    mus = [round(0.27 + 0.18 * i / max(1, n - 1), 9) for i in range(n)]
    return [make_case(f'{tag}-{i:06d}', scenario, {MU: mu}) for i, mu in enumerate(mus)]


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
                           dashboard_address='127.0.0.1:0')
    engine = dask_engine(cluster.scheduler_address)
    close = engine.close

    def close_both():
        close()
        cluster.close()
    engine.close = close_both
    return engine


class Serial:
    """The serial engine: the runner called here, one case after another."""

    workers = 1

    def __init__(self, runner, scenario):
        runner(cases(1, scenario, 'serial-warm')[0])     # imports, JIT
        self.startup = 0.0

    def run(self, batch, runner):
        return [runner(case) for case in batch]

    def rss(self):
        return [psutil.Process().memory_info().rss]

    def pids(self):
        return []

    def close(self):
        pass


class Parallel:
    """A pool or Dask engine, started and warmed up (one case per worker) once."""

    def __init__(self, factory, workers, rss_of, pids_of, runner, scenario):
        start = time.perf_counter()
        self.engine = factory()
        self.pinned = Pinned(self.engine)
        self.workers = workers
        self.rss_of = rss_of
        self.run(cases(workers, scenario, 'warm'), runner)
        self.startup = time.perf_counter() - start
        self.worker_pids = pids_of(self.pinned)

    def pids(self):
        return self.worker_pids

    def run(self, batch, runner):
        rows = []
        run_cases(batch, runner, self.pinned.view(), rows.append)
        return rows

    def rss(self):
        return self.rss_of(self.pinned)

    def close(self):
        self.pinned.executor.shutdown(wait=True)
        self.engine.close()


def cpu_seconds(pids):
    """
    Return the CPU seconds of this process (all threads) and the worker processes ``pids``.

    (A LocalCluster's scheduler runs in this process, so its CPU counts too.)
    """
    return time.process_time() + sum(sum(psutil.Process(pid).cpu_times()[:2]) for pid in pids)


def round_of(engines, per_worker, scenario, runner, index, spinners):
    """Time one batch on every engine; return {name: (elapsed, rows, CPU)} and the core share."""
    out = {'share': cpu_share(spinners, 2) / cpu_share(spinners, 1)}
    for name, engine in engines.items():
        batch = cases(per_worker * engine.workers, scenario, f'{name}-{index}')
        cpu, start = cpu_seconds(engine.pids()), time.perf_counter()
        rows = engine.run(batch, runner)
        out[name] = (time.perf_counter() - start, rows, cpu_seconds(engine.pids()) - cpu)
        bad = [r for r in rows if r['status'] != 'ok']
        if bad:
            print(f'  note: {name}: {len(bad)} of {len(rows)} cases not ok, e.g. '
                  f'{bad[0]["status"]}: {bad[0]["reason"]}')
    return out


def spread(values, scale=1.0, digits=2):
    values = [v * scale for v in values]
    return (f'{statistics.median(values):.{digits}f} '
            f'[{min(values):.{digits}f}-{max(values):.{digits}f}]')


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--cases', type=int, default=4,
                        help='timed cases per worker and round (default: %(default)s)')
    parser.add_argument('--rounds', type=int, default=5,
                        help='rounds, every engine once per round (default: %(default)s)')
    parser.add_argument('--scenario', default='launch', help='closed-loop scenario')
    parser.add_argument('--stand-in', type=float, default=None, metavar='SECONDS',
                        help='use a CPU-bound stand-in of this cost per case')
    parser.add_argument('--skip-dask', action='store_true', help='serial and pool only')
    parser.add_argument('--dask-profiler', choices=('on', 'off'), default='on',
                        help="Dask workers' statistical profiler (distributed.worker.profile."
                             'enabled; default: %(default)s, as Dask)')
    args = parser.parse_args()
    if args.dask_profiler == 'off':
        import dask
        dask.config.set({'distributed.worker.profile.enabled': False})
    if args.stand_in is None and have_closed_loop():
        runner, what = run_case, f'the closed loop, scenario {args.scenario}'
    else:
        seconds = args.stand_in or 0.2
        runner = functools.partial(stand_in_runner, seconds=seconds)
        what = f'a CPU-bound stand-in of {seconds * 1e3:.0f} ms per case'
    print(f'cases: {what}; {os.cpu_count()} cores, load average '
          f'{os.getloadavg()[0]:.2f} at start; Dask profiler {args.dask_profiler}')
    spinners = ProcessPoolExecutor(2)
    list(spinners.map(spin, [0.05] * 2))       # start the processes
    engines = {'serial': Serial(runner, args.scenario)}
    for workers in (1, 2):
        engines[f'pool {workers}'] = Parallel(functools.partial(local_engine, workers), workers,
                                              lambda p: pool_rss(p.executor),
                                              lambda p: list(p.executor._processes), runner,
                                              args.scenario)
    if not args.skip_dask:
        for workers in (1, 2):
            engines[f'dask {workers}'] = Parallel(
                functools.partial(local_cluster_engine, workers), workers,
                lambda p: dask_rss(p.executor._client),
                lambda p: list(p.executor._client.run(os.getpid).values()), runner,
                args.scenario)
    # This process's CPU while every engine idles (the LocalClusters' schedulers and the
    # clients live here): subtracted from each batch's CPU by its duration.
    before = cpu_seconds([])
    time.sleep(2.0)
    background = (cpu_seconds([]) - before) / 2.0
    rounds = [round_of(engines, args.cases, args.scenario, runner, i, spinners)
              for i in range(args.rounds)]
    spinners.shutdown()
    possible = [r['share'] for r in rounds]
    print(f'the best speed-up of 2 processes on these shared cores, measured each round (CPU '
          f'that 2 spinning processes got / what 1 got): {spread(possible)}x')
    serial_cost = [r['serial'][0] / len(r['serial'][1]) for r in rounds]
    print(f'{args.rounds} rounds of {args.cases} cases per worker; median [min-max] over the '
          "rounds; speed-up and overhead paired with the same round's serial run")
    print("CPU overhead: CPU of this process and the workers beyond the cases' own, less "
          f'the background of the idle engines here ({background * 1e3:.0f} ms/s)')
    print(f'{"engine":8} {"cases/s":>18} {"speed-up":>18} {"overhead/case [ms]":>22} '
          f'{"CPU/case":>9} {"CPU overhead":>13} {"start":>6} {"RSS/worker":>10}')
    overheads, efficiency, cpu_overhead, case_cpu = {}, {}, {}, {}
    for name, engine in engines.items():
        rates = [len(r[name][1]) / r[name][0] for r in rounds]
        speedups = [rate / (1.0 / cost) for rate, cost in zip(rates, serial_cost)]
        efficiency[name] = [s / min(engine.workers, p) for s, p in zip(speedups, possible)]
        overheads[name] = [r[name][0] * engine.workers / len(r[name][1]) - cost
                           for r, cost in zip(rounds, serial_cost)]
        cpu = statistics.mean(row['cpu_time_s'] for r in rounds for row in r[name][1])
        case_cpu[name] = cpu
        # CPU of this process and the workers beyond the cases' own: the engine's work.
        cpu_overhead[name] = statistics.median(
            (r[name][2] - background * r[name][0] - sum(row['cpu_time_s'] for row in r[name][1]))
            / len(r[name][1]) for r in rounds)
        rss = statistics.mean(engine.rss()) / 2**20
        print(f'{name:8} {spread(rates):>18} {spread(speedups):>17}x '
              f'{spread(overheads[name], 1e3, 1):>22} {cpu * 1e3:6.0f} ms '
              f'{cpu_overhead[name] * 1e3:7.1f} ms {engine.startup:5.1f}s {rss:7.0f} MiB')
    for engine in engines.values():
        engine.close()
    for name in ('pool 2', 'dask 2'):
        if name in efficiency:
            c, o = case_cpu[name], max(0.0, cpu_overhead[name])
            print(f'{name}: speed-up / the best possible that round: '
                  f'{spread(efficiency[name])}; on 2 free cores, from the CPU it takes '
                  f'(2 c / (c + o), c = {c * 1e3:.0f} ms per case, o = {o * 1e3:.1f} ms): '
                  f'{2 * c / (c + o):.2f}x')
    possible_text = spread([r['share'] for r in rounds])
    for kind in ('pool', 'dask'):
        one, two = f'{kind} 1', f'{kind} 2'
        if one in engines and two in engines:
            # Scaling efficiency as 2 workers over 1 worker of the same engine, paired per
            # round: the serial runs share this process with the engines' client threads.
            scaling = [(len(r[two][1]) / r[two][0]) / (len(r[one][1]) / r[one][0])
                       for r in rounds]
            print(f'{kind}: 2 workers over 1 worker, paired per round: {spread(scaling)}x '
                  f'(target >= 1.8x; 2 spinning processes got {possible_text}x of one)')
    print(f'serial wall time per case: {spread(serial_cost, 1e3, 1)} ms (CPU '
          f'{case_cpu["serial"] * 1e3:.0f} ms: the rest is other load on these cores)')
    best = 'dask 2' if 'dask 2' in engines else 'pool 2'
    # The CPU of a case in a worker of its own (the serial runs share this process with
    # the engines' client threads, which slows them).
    own = 'pool 1' if 'pool 1' in case_cpu else 'serial'
    c, o = case_cpu[own], max(0.0, cpu_overhead[best])
    wall = statistics.median(serial_cost) + max(0.0, statistics.median(overheads[best]))
    print(f'10^5 cases on N dedicated workers, from the CPU per case ({own}: {c * 1e3:.0f} ms) '
          f'and '
          f"the engine's CPU per case ({best}: {o * 1e3:.1f} ms), without start-up; in "
          f"brackets from this run's wall times ({wall * 1e3:.0f} ms per case and worker):")
    for workers in (1, 2, 8, 32, 128):
        print(f'  {workers:4d} workers: {1e5 * (c + o) / workers / 3600:7.2f} h  '
              f'[{1e5 * wall / workers / 3600:.2f} h]')
    print(f'load average at the end: {os.getloadavg()[0]:.2f} (the cores are shared: '
          f'run it a few times)')


if __name__ == '__main__':
    main()
