# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The execution engine of a sweep, written against ``concurrent.futures.Executor`` only.

Two engines share :func:`run_cases`, the one code path:

* :func:`local_engine`: a ``ProcessPoolExecutor`` with one worker per core
  (``os.cpu_count()``) or ``--workers N``;
* :func:`dask_engine`: a Dask distributed cluster, ``distributed.Client(address)
  .get_executor(pure=False)`` (``--scheduler tcp://HOST:8786`` or Dask's own
  ``DASK_SCHEDULER_ADDRESS``).

At most ``window`` cases are in flight at once, so that a sweep of 10^5 cases
holds a few futures, not 10^5. A result of the runner is handed to
``on_result`` as soon as it comes. The runner (:func:`..case.run_case`) turns
whatever a case does into a row, so a future that fails means its worker was
lost, not the case: the case goes back into the queue and runs again, up to
``max_attempts`` times (a row with status ``error`` after that).

* A lost process-pool worker breaks the whole pool (``BrokenProcessPool`` on
  every unfinished future): a new pool is made and the unfinished cases are
  resubmitted, each counting an attempt.
* A lost Dask worker: the scheduler itself reruns its tasks elsewhere (up to
  ``distributed.scheduler.allowed-failures`` times, then ``KilledWorker``, which
  the engine retries like any failed future).
"""

from collections import deque
from concurrent.futures import CancelledError, FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
import os
from typing import Any, Callable, Optional

from .case import lost_row

#: Environment variable Dask reads for its scheduler (``dask.config`` 'scheduler-address').
SCHEDULER_ENV = 'DASK_SCHEDULER_ADDRESS'
#: How often run_cases wakes up without a result (progress updates) [s].
POLL_PERIOD = 0.5


@dataclass
class Engine:
    """
    Where the cases run: a factory of executors and how many cases to keep in flight.

    :ivar make_executor: returns a new ``concurrent.futures.Executor`` (called again
        after a process pool broke)
    :ivar window: cases in flight at once
    :ivar label: one line for the progress report ('local pool, 2 workers')
    :ivar workers: number of workers (processes or Dask worker threads)
    :ivar dashboard: the Dask dashboard address, or None
    :ivar close: called once when the sweep ends (closes a Dask client)
    """

    make_executor: Callable[[], Any]
    window: int
    label: str
    workers: int
    dashboard: Optional[str] = None
    close: Callable[[], None] = field(default=lambda: None)

    def __enter__(self):
        """Return the engine."""
        return self

    def __exit__(self, *exc):
        """Close what the engine opened."""
        self.close()


PARENT_CHECK_PERIOD = 1.0
"""How often a pool worker checks that the sweep that started it still runs [s]."""


def _exit_with_parent(parent):
    """
    Pool initializer: end this worker once ``parent`` (the sweep) is gone.

    A sweep killed outright (SIGKILL, a crash) cannot shut its pool down, and its
    workers would wait for work forever. Linux ends them at once with the parent
    (``prctl(PR_SET_PDEATHSIG, SIGTERM)``); elsewhere, and as well, a daemon thread
    sees the new parent within :data:`PARENT_CHECK_PERIOD`.
    """
    import signal
    import threading
    import time
    try:
        import ctypes
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGTERM), 0, 0, 0)     # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass
    if os.getppid() != parent:      # gone already, between the fork and the prctl
        os._exit(1)

    def watch():
        while True:
            time.sleep(PARENT_CHECK_PERIOD)
            if os.getppid() != parent:
                os._exit(1)
    threading.Thread(target=watch, name='parent-watch', daemon=True).start()


def local_engine(workers=None):
    """Return the embedded engine: a process pool of ``workers`` (default: one per core)."""
    count = workers or os.cpu_count() or 1

    def make_executor():
        return ProcessPoolExecutor(max_workers=count, initializer=_exit_with_parent,
                                   initargs=(os.getpid(),))
    return Engine(make_executor=make_executor, window=2 * count,
                  label=f'local process pool, {count} workers', workers=count)


def scheduler_address(option=None):
    """Return the Dask scheduler to use: the option, else $DASK_SCHEDULER_ADDRESS, else None."""
    return option or os.environ.get(SCHEDULER_ENV) or None


def dask_engine(address, timeout=10.0):
    """
    Connect to the Dask scheduler at ``address`` and return its engine.

    :raises OSError: when the scheduler cannot be reached within ``timeout`` seconds
    """
    from distributed import Client

    try:
        client = Client(address, timeout=timeout)
    except (OSError, TimeoutError) as err:
        raise OSError(f'cannot reach the Dask scheduler at {address}: {err}') from None
    threads = sum(client.nthreads().values())
    served = 'dashboard' in client.scheduler_info().get('services', {})
    return Engine(make_executor=lambda: client.get_executor(pure=False),
                  window=max(8, 4 * threads),
                  label=f'Dask cluster {client.scheduler.address}, {threads} worker threads',
                  workers=threads, dashboard=client.dashboard_link if served else None,
                  close=client.close)


def _stop(executor, futures, wait_for_running):
    """
    Cancel the futures not started yet and shut the executor down.

    (``Executor.shutdown`` of Dask's ClientExecutor has no ``cancel_futures``:
    the futures are cancelled one by one, which both executors support.)
    """
    for future in futures:
        future.cancel()
    executor.shutdown(wait=wait_for_running)


def _renew(executor, engine):
    """Shut a broken executor down (without waiting) and return a new one."""
    _stop(executor, (), False)
    return engine.make_executor()


def run_cases(cases, runner, engine, on_result, max_attempts=3, on_tick=None):
    """
    Run every case on the engine; call ``on_result(row)`` as each finishes.

    :param cases: iterable of case dicts (see :func:`..case.make_case`)
    :param runner: picklable ``runner(case) -> row dict`` (never raises)
    :param engine: an :class:`Engine`
    :param on_result: called in this process with each row (``attempts`` added)
    :param max_attempts: runs of a case whose worker is lost before it is given up
    :param on_tick: called about every POLL_PERIOD seconds (progress), or None
    :return: number of executor restarts (broken process pools)
    """
    pending = deque(cases)
    attempts = {}
    inflight = {}       # future -> (case, executor generation)
    generation, restarts = 0, 0
    executor = engine.make_executor()
    try:
        while pending or inflight:
            while pending and len(inflight) < engine.window:
                case = pending.popleft()
                try:
                    future = executor.submit(runner, case)
                except BrokenProcessPool:
                    pending.appendleft(case)
                    executor, generation, restarts = (_renew(executor, engine), generation + 1,
                                                      restarts + 1)
                    continue
                attempts[case['case_id']] = attempts.get(case['case_id'], 0) + 1
                inflight[future] = (case, generation)
            done, _ = wait(list(inflight), timeout=POLL_PERIOD, return_when=FIRST_COMPLETED)
            broken = False
            for future in done:
                case, gen = inflight.pop(future)
                count = attempts[case['case_id']]
                try:
                    row = future.result()
                except (Exception, CancelledError) as err:  # noqa: B902 - the worker, not the case
                    broken = broken or (isinstance(err, BrokenProcessPool) and gen == generation)
                    if count >= max_attempts:
                        del attempts[case['case_id']]
                        on_result(lost_row(case, count, f'{type(err).__name__}: {err}'))
                    else:
                        pending.appendleft(case)
                    continue
                del attempts[case['case_id']]
                row['attempts'] = count
                on_result(row)
            if broken:
                executor, generation, restarts = (_renew(executor, engine), generation + 1,
                                                  restarts + 1)
            if on_tick is not None:
                on_tick()
    finally:
        _stop(executor, list(inflight), not inflight)
    return restarts
