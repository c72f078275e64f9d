# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Real-time scheduling of a node's process, as ``ros2_control_node`` offers it.

Three read-only parameters (:data:`REALTIME_SPECS`), applied once at start by
:func:`apply_realtime`:

* ``realtime.lock_memory``: ``mlockall(MCL_CURRENT | MCL_FUTURE)``, so that no
  page fault stalls the control path;
* ``realtime.cpu_affinity``: the CPUs every thread of the process may run on,
  in the cpuset list form of ``taskset -c`` and ``isolcpus`` (``'2'``,
  ``'2-3'``, ``'0,2'``); a string because a ROS params file cannot hold an
  empty list;
* ``realtime.priority``: SCHED_FIFO at this priority for every thread of the
  process (``chrt -a``); threads created later inherit it.

The defaults change nothing, so ``chrt``, ``taskset`` or a systemd unit can
still set the process up from outside. A setting the machine refuses (no
capability, a limit, a CPU that does not exist) gives one warning line naming
the setting, the reason and how to allow it, never an exception: the node runs
as it would without it. :class:`RealtimeReport` says what was applied, for
``/diagnostics``.
"""

import ctypes
from dataclasses import dataclass, field
import errno
import os
import resource
import threading

from clutch_actuator.core.errors import ParameterError
from clutch_actuator.nodes.parameters import ParamSpec

MCL_CURRENT = 1
"""``mlockall`` flag (Linux ``sys/mman.h``): lock the pages mapped now."""
MCL_FUTURE = 2
"""``mlockall`` flag: lock the pages mapped from now on."""
MAX_CPU = 4095
"""Highest CPU index accepted in ``realtime.cpu_affinity``."""

_CAP_IPC_LOCK = 14      # linux/capability.h
_CAP_SYS_NICE = 23


def parse_cpu_list(text):
    """
    Parse a CPU list in cpuset form (``'2'``, ``'2-3'``, ``'0,2-3'``; ``''`` for none).

    :param text: the list
    :return: frozenset of CPU indices (empty for ``''``)
    :raises ValueError: the text is not such a list; the message says what is wrong
    """
    if not isinstance(text, str):
        raise ValueError(f'{text!r} is not a string')
    cpus = set()
    if not text.strip():
        return frozenset()
    for part in text.split(','):
        lo_text, dash, hi_text = part.strip().partition('-')
        try:
            lo = int(lo_text, 10)
            hi = int(hi_text, 10) if dash else lo
        except ValueError:
            raise ValueError(f'{part.strip()!r} is not a CPU index or a range a-b') from None
        if lo < 0 or hi < 0 or hi > MAX_CPU or lo > MAX_CPU:
            raise ValueError(f'{part.strip()!r} is outside the CPU indices 0 to {MAX_CPU}')
        if lo > hi:
            raise ValueError(f'range {part.strip()!r} runs backwards')
        cpus.update(range(lo, hi + 1))
    return frozenset(cpus)


def format_cpu_list(cpus):
    """Return CPU indices in cpuset form, ranges joined: ``{0, 1, 2, 5}`` -> ``'0-2,5'``."""
    parts, run = [], []
    for cpu in sorted(cpus):
        if run and cpu == run[-1] + 1:
            run.append(cpu)
            continue
        if run:
            parts.append(_run_words(run))
        run = [cpu]
    if run:
        parts.append(_run_words(run))
    return ','.join(parts)


def _run_words(run):
    return str(run[0]) if len(run) == 1 else f'{run[0]}-{run[-1]}'


def _cpu_list_problem(text):
    try:
        parse_cpu_list(text)
    except ValueError as err:
        return f"a CPU list such as '2', '2-3' or '0,2' ('': off); {err}"
    return None


REALTIME_SPECS = [
    ParamSpec('realtime.priority', 0, 'SCHED_FIFO priority given at start to every thread of '
              'the process (threads created later inherit it); 0: leave the scheduling as it '
              'is (e.g. set by chrt)', '-', (0, 99), read_only=True, integer=True),
    ParamSpec('realtime.lock_memory', False, 'lock all present and future memory of the '
              'process in RAM at start (mlockall MCL_CURRENT | MCL_FUTURE), so no page fault '
              'stalls the control path', '-', None, read_only=True),
    ParamSpec('realtime.cpu_affinity', '', 'CPUs every thread of the process may run on, '
              "in the form of taskset -c and isolcpus, e.g. '2', '2-3' or '0,2'; a string: "
              "quote a single CPU on the command line; '': leave the affinity as it is",
              '-', None, read_only=True, validator=_cpu_list_problem),
]
"""The real-time parameters of the control-rate nodes: plant_sim, controller, can_bridge."""

_NAMES = [spec.name for spec in REALTIME_SPECS]
_DEFAULTS = {spec.name: spec.default for spec in REALTIME_SPECS}


@dataclass
class RealtimeReport:
    """
    What :func:`apply_realtime` did: per setting applied, refused or off, and what holds now.

    :param applied: setting -> what was done (``'SCHED_FIFO 80 on 14 threads'``)
    :param refused: setting -> why not and how to allow it
    :param scheduling: the calling thread's policy afterwards, e.g. ``'SCHED_FIFO 80'``
    :param cpus: the CPUs the calling thread may run on afterwards, cpuset form
    :param locked: locked memory of the process afterwards (``VmLck``), e.g. ``'512 MiB'``
    :param kernel: ``'PREEMPT_RT'`` or ``'not PREEMPT_RT'``
    """

    applied: dict = field(default_factory=dict)
    refused: dict = field(default_factory=dict)
    scheduling: str = ''
    cpus: str = ''
    locked: str = ''
    kernel: str = ''

    @property
    def ok(self):
        """Return True when every requested setting was applied."""
        return not self.refused

    def diagnostic_values(self):
        """
        Return the report as ``/diagnostics`` key-value pairs.

        One entry per setting (what was applied, ``'not applied: <reason>'`` or
        ``'off'``) and the state afterwards: ``realtime.scheduling``,
        ``realtime.cpus``, ``realtime.locked_memory``, ``realtime.kernel``.
        """
        values = {}
        for name in _NAMES:
            if name in self.refused:
                values[name] = 'not applied: ' + self.refused[name]
            else:
                values[name] = self.applied.get(name, 'off')
        values.update({'realtime.scheduling': self.scheduling, 'realtime.cpus': self.cpus,
                       'realtime.locked_memory': self.locked, 'realtime.kernel': self.kernel})
        return values


# -- the operating system's side (module functions, so tests can replace them) --

def _mlockall(flags):
    """Call ``mlockall(flags)``; raise OSError with the errno on failure."""
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.mlockall(ctypes.c_int(flags)) != 0:
        number = ctypes.get_errno()
        raise OSError(number, os.strerror(number))


def _thread_ids():
    """Return the kernel ids of every thread of this process (the caller's first)."""
    own = threading.get_native_id()
    try:
        others = sorted(int(tid) for tid in os.listdir('/proc/self/task') if int(tid) != own)
    except OSError:
        others = []
    return [own] + others


def _status_field(name):
    """Return a field of ``/proc/self/status`` (e.g. ``VmLck``) as text, or ''."""
    try:
        with open('/proc/self/status') as status:
            for line in status:
                key, _, value = line.partition(':')
                if key == name:
                    return value.strip()
    except OSError:
        pass
    return ''


def _mib(kb_text):
    """Return a ``/proc`` size such as ``'220516 kB'`` in MiB, e.g. ``'215 MiB'``."""
    number, _, unit = kb_text.partition(' ')
    if unit != 'kB' or not number.isdigit():
        return kb_text or 'unknown'
    return f'{int(number) // 1024} MiB'


def _has_capability(bit):
    text = _status_field('CapEff')
    try:
        return bool(int(text, 16) >> bit & 1)
    except ValueError:
        return False


def _realtime_kernel():
    try:
        with open('/sys/kernel/realtime') as flag:
            if flag.read().strip() == '1':
                return True
    except OSError:
        pass
    return 'PREEMPT_RT' in os.uname().version


def _limit_words(limit, unit=''):
    soft, _ = resource.getrlimit(limit)
    if soft == resource.RLIM_INFINITY:
        return 'unlimited'
    return f'{soft}{unit}'


def _errno_name(err):
    return errno.errorcode.get(err.errno, str(err.errno))


def _scheduling_words(tid=0):
    try:
        policy = os.sched_getscheduler(tid)
        priority = os.sched_getparam(tid).sched_priority
    except (AttributeError, OSError):
        return 'unknown'
    names = {getattr(os, n): n for n in ('SCHED_OTHER', 'SCHED_FIFO', 'SCHED_RR', 'SCHED_BATCH',
                                         'SCHED_IDLE') if hasattr(os, n)}
    name = names.get(policy, f'policy {policy}')
    return f'{name} {priority}' if policy in (getattr(os, 'SCHED_FIFO', None),
                                              getattr(os, 'SCHED_RR', None)) else name


def _current_cpus():
    try:
        return format_cpu_list(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return 'unknown'


# -- the three settings -----------------------------------------------------------

def _lock_memory():
    """Lock the memory; return (applied text, refusal text, warning text), one of them ''."""
    try:
        _mlockall(MCL_CURRENT | MCL_FUTURE)
    except OSError as err:
        limit = _limit_words(resource.RLIMIT_MEMLOCK)
        limit = limit if limit == 'unlimited' else f'{int(limit) // 1024} KiB'
        return '', (f'mlockall(MCL_CURRENT | MCL_FUTURE) failed ({_errno_name(err)}: '
                    f'{_mib(_status_field("VmSize"))} mapped, ulimit -l is {limit}); allow it '
                    'with "memlock unlimited" for the user in /etc/security/limits.conf or '
                    'CAP_IPC_LOCK '
                    '(containers: --cap-add IPC_LOCK --ulimit memlock=-1); the memory stays '
                    'pageable'), ''
    except AttributeError:
        return '', 'mlockall is not available on this platform', ''
    applied = 'locked (MCL_CURRENT | MCL_FUTURE)'
    soft, _ = resource.getrlimit(resource.RLIMIT_MEMLOCK)
    if soft != resource.RLIM_INFINITY and not _has_capability(_CAP_IPC_LOCK):
        return applied, '', (f'realtime.lock_memory: memory locked, but ulimit -l '
                             f'({soft // 1024} KiB) now caps every further allocation of the '
                             'process; set "memlock unlimited" in /etc/security/limits.conf')
    return applied, '', ''


def _set_affinity(cpus):
    """Pin every thread to ``cpus``; return (applied text, refusal text)."""
    if not hasattr(os, 'sched_setaffinity'):
        return '', 'sched_setaffinity is not available on this platform'
    before = os.sched_getaffinity(0)
    wanted = format_cpu_list(cpus)
    try:
        os.sched_setaffinity(0, cpus)
    except OSError as err:
        return '', (f'sched_setaffinity({wanted}) refused ({_errno_name(err)}: no CPU of '
                    f"{wanted} is online and in this process's cpuset; it may use "
                    f'{format_cpu_list(before)}, see nproc and taskset -p); the threads keep '
                    f'CPUs {format_cpu_list(before)}')
    granted = os.sched_getaffinity(0)
    threads, failed = _for_other_threads(lambda tid: os.sched_setaffinity(tid, granted))
    missing = set(cpus) - set(granted)
    if missing:
        return '', (f'CPUs {format_cpu_list(missing)} are not online or not in this '
                    f"process's cpuset (see nproc and taskset -p); {threads} threads run on "
                    f'CPUs {format_cpu_list(granted)} only')
    if failed:
        return '', (f'CPUs {format_cpu_list(granted)} set on {threads} of '
                    f'{threads + len(failed)} threads; the others refused '
                    f'({_errno_name(failed[0])})')
    return f'CPUs {format_cpu_list(granted)} on {threads} threads', ''


def set_fifo_every_thread(priority):
    """
    Put every thread of this process at SCHED_FIFO ``priority``, the calling thread first.

    Threads created later inherit the policy of the thread that creates them. A
    thread that ends meanwhile is skipped. ``apply_realtime`` (``realtime.priority``)
    and the soak benchmark's monitor (``bench/bench_soak.py``) both use it.

    :param priority: SCHED_FIFO priority (1-99)
    :return: (threads now at SCHED_FIFO, OSErrors of the other threads that refused)
    :raises OSError: the calling thread was refused (then no thread was changed)
    """
    param = os.sched_param(priority)
    os.sched_setscheduler(0, os.SCHED_FIFO, param)
    return _for_other_threads(lambda tid: os.sched_setscheduler(tid, os.SCHED_FIFO, param))


def _set_priority(priority):
    """Give every thread SCHED_FIFO ``priority``; return (applied text, refusal text)."""
    if not hasattr(os, 'sched_setscheduler'):
        return '', 'sched_setscheduler is not available on this platform'
    before = _scheduling_words()
    try:
        threads, failed = set_fifo_every_thread(priority)
    except OSError as err:
        if err.errno == errno.EPERM:
            return '', (f'SCHED_FIFO {priority} refused (EPERM, ulimit -r is '
                        f'{_limit_words(resource.RLIMIT_RTPRIO)}'
                        f'{", CAP_SYS_NICE held" if _has_capability(_CAP_SYS_NICE) else ""}); '
                        'allow it with "rtprio 99" for the user in '
                        '/etc/security/limits.conf or CAP_SYS_NICE (containers: --cap-add '
                        'SYS_NICE --ulimit rtprio=99; with RT group scheduling also '
                        f'cpu.rt_runtime_us); the threads stay {before}')
        return '', f'SCHED_FIFO {priority} refused ({_errno_name(err)}: {err.strerror}); ' \
                   f'the threads stay {before}'
    if failed:
        return '', (f'SCHED_FIFO {priority} on {threads} of {threads + len(failed)} threads; '
                    f'the others refused ({_errno_name(failed[0])})')
    return f'SCHED_FIFO {priority} on {threads} threads', ''


def _for_other_threads(call):
    """Apply ``call(tid)`` to every thread but the caller; return (threads done, errors)."""
    done, failed = 1, []
    for tid in _thread_ids()[1:]:
        try:
            call(tid)
        except ProcessLookupError:
            continue                # the thread ended meanwhile
        except OSError as err:
            failed.append(err)
        else:
            done += 1
    return done, failed


def _checked(values):
    """Return (priority, lock_memory, cpus) from ``values``; raise ParameterError if bad."""
    settings = {name: values.get(name, default) for name, default in _DEFAULTS.items()}
    priority = settings['realtime.priority']
    if isinstance(priority, bool) or not isinstance(priority, int) or not 0 <= priority <= 99:
        raise ParameterError('realtime.priority', priority, 'an integer from 0 to 99')
    lock = settings['realtime.lock_memory']
    if not isinstance(lock, bool):
        raise ParameterError('realtime.lock_memory', lock, 'true or false')
    text = settings['realtime.cpu_affinity']
    problem = _cpu_list_problem(text)
    if problem is not None:
        raise ParameterError('realtime.cpu_affinity', text, problem)
    return priority, lock, parse_cpu_list(text)


def apply_realtime(values, logger):
    """
    Apply the real-time settings asked for in ``values`` to this process.

    In this order, as ``ros2_control_node``: lock the memory, pin the threads
    to the CPUs, then SCHED_FIFO. Settings at their defaults are left alone.
    Each refused setting logs one warning line (what failed, the limit in
    force, how to allow it) and the node goes on without it; what was applied
    is logged in one info line.

    :param values: dict with the ``realtime.*`` parameters (missing keys: the
        defaults), e.g. what ``declare_node_params`` returned
    :param logger: anything with ``info(str)`` and ``warning(str)`` (an rclpy
        node's logger, a ``logging.Logger``)
    :return: :class:`RealtimeReport`
    :raises ParameterError: a value is of the wrong type or out of range
    """
    priority, lock, cpus = _checked(values)
    report = RealtimeReport()
    caveats = []
    if lock:
        applied, refused, caveat = _lock_memory()
        _record(report, 'realtime.lock_memory', applied, refused)
        if caveat:
            caveats.append(caveat)
    if cpus:
        _record(report, 'realtime.cpu_affinity', *_set_affinity(cpus))
    if priority:
        _record(report, 'realtime.priority', *_set_priority(priority))
    report.scheduling = _scheduling_words()
    report.cpus = _current_cpus()
    report.locked = _mib(_status_field('VmLck'))
    report.kernel = 'PREEMPT_RT' if _realtime_kernel() else 'not PREEMPT_RT'
    wanted = {'realtime.priority': priority, 'realtime.lock_memory': 'true',
              'realtime.cpu_affinity': repr(format_cpu_list(cpus))}
    for name, reason in report.refused.items():
        logger.warning(f'{name} = {wanted[name]} not applied: {reason}')
    for caveat in caveats:
        logger.warning(caveat)
    if report.applied:
        logger.info('real-time settings applied: ' + '; '.join(
            f'{name}: {text}' for name, text in report.applied.items()) +
            f' ({report.kernel} kernel)')
    return report


def _record(report, name, applied, refused):
    if refused:
        report.refused[name] = refused
    else:
        report.applied[name] = applied
