# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""Real-time settings: applied where permitted, one warning line per setting where not."""

import errno
import json
import os
import resource
import shutil
import subprocess
import sys
import textwrap

from clutch_actuator.core.errors import ParameterError
from clutch_actuator.nodes import realtime
from clutch_actuator.nodes.parameters import declare_params
import pytest
import rclpy

pytestmark = pytest.mark.ros


class Log:
    """A logger that keeps what it was told."""

    def __init__(self):
        self.lines = []

    def info(self, message):
        self.lines.append(('info', message))

    def warning(self, message):
        self.lines.append(('warning', message))

    def warnings(self):
        return [message for level, message in self.lines if level == 'warning']


class FakeOs:
    """The scheduling calls of a process with threads 100 (caller), 101 and 102."""

    def __init__(self, monkeypatch, cpus=frozenset({0, 1, 2, 3})):
        self.cpus = set(cpus)
        self.online = set(cpus)
        self.policy = {}
        self.affinity = {}
        self.locked = []
        self.refuse_fifo = None
        self.refuse_affinity = None
        self.refuse_lock = None
        self.gone = set()
        monkeypatch.setattr(realtime, '_thread_ids', lambda: [100, 101, 102])
        monkeypatch.setattr(realtime, '_mlockall', self.mlockall)
        monkeypatch.setattr(realtime.os, 'sched_setscheduler', self.setscheduler)
        monkeypatch.setattr(realtime.os, 'sched_setaffinity', self.setaffinity)
        monkeypatch.setattr(realtime.os, 'sched_getaffinity', self.getaffinity)

    @staticmethod
    def _tid(tid):
        return 100 if tid == 0 else tid

    def setscheduler(self, tid, policy, param):
        if self.refuse_fifo is not None:
            raise OSError(self.refuse_fifo, os.strerror(self.refuse_fifo))
        if self._tid(tid) in self.gone:
            raise ProcessLookupError(errno.ESRCH, os.strerror(errno.ESRCH))
        self.policy[self._tid(tid)] = (policy, param.sched_priority)

    def setaffinity(self, tid, cpus):
        if self.refuse_affinity is not None:
            raise OSError(self.refuse_affinity, os.strerror(self.refuse_affinity))
        granted = set(cpus) & self.online
        if not granted:
            raise OSError(errno.EINVAL, os.strerror(errno.EINVAL))
        self.affinity[self._tid(tid)] = granted
        if self._tid(tid) == 100:
            self.cpus = granted

    def getaffinity(self, tid):
        return set(self.cpus)

    def mlockall(self, flags):
        if self.refuse_lock is not None:
            raise OSError(self.refuse_lock, os.strerror(self.refuse_lock))
        self.locked.append(flags)


ASK_ALL = {'realtime.priority': 80, 'realtime.lock_memory': True,
           'realtime.cpu_affinity': '2-3'}


def test_permitted_settings_are_applied_to_every_thread(monkeypatch):
    fake, log = FakeOs(monkeypatch), Log()
    report = realtime.apply_realtime(ASK_ALL, log)
    assert fake.locked == [realtime.MCL_CURRENT | realtime.MCL_FUTURE]
    assert fake.affinity == {100: {2, 3}, 101: {2, 3}, 102: {2, 3}}
    assert fake.policy == {100: (os.SCHED_FIFO, 80), 101: (os.SCHED_FIFO, 80),
                           102: (os.SCHED_FIFO, 80)}
    assert report.ok and report.refused == {}
    assert report.applied == {'realtime.lock_memory': 'locked (MCL_CURRENT | MCL_FUTURE)',
                              'realtime.cpu_affinity': 'CPUs 2-3 on 3 threads',
                              'realtime.priority': 'SCHED_FIFO 80 on 3 threads'}
    assert log.warnings() == []
    (level, line), = log.lines
    assert level == 'info' and 'SCHED_FIFO 80 on 3 threads' in line and 'CPUs 2-3' in line
    values = report.diagnostic_values()
    assert values['realtime.priority'] == 'SCHED_FIFO 80 on 3 threads'
    assert values['realtime.cpus'] == '2-3'
    assert set(values) == {'realtime.priority', 'realtime.lock_memory', 'realtime.cpu_affinity',
                           'realtime.scheduling', 'realtime.cpus', 'realtime.locked_memory',
                           'realtime.kernel'}


def test_defaults_change_nothing_and_log_nothing(monkeypatch):
    fake, log = FakeOs(monkeypatch), Log()
    report = realtime.apply_realtime({}, log)
    assert (fake.policy, fake.affinity, fake.locked, log.lines) == ({}, {}, [], [])
    assert report.ok and report.applied == {}
    values = report.diagnostic_values()
    assert [values[name] for name in ('realtime.priority', 'realtime.lock_memory',
                                      'realtime.cpu_affinity')] == ['off', 'off', 'off']


def test_fifo_refused_gives_one_warning_naming_the_limit_and_the_remedy(monkeypatch):
    fake, log = FakeOs(monkeypatch), Log()
    fake.refuse_fifo = errno.EPERM
    report = realtime.apply_realtime({'realtime.priority': 80}, log)
    (line,) = log.warnings()
    assert line.startswith('realtime.priority = 80 not applied: SCHED_FIFO 80 refused (EPERM')
    for hint in ('ulimit -r', '/etc/security/limits.conf', 'rtprio', 'CAP_SYS_NICE'):
        assert hint in line
    assert '\n' not in line
    assert fake.policy == {} and not report.ok
    assert set(report.refused) == {'realtime.priority'}
    assert report.diagnostic_values()['realtime.priority'].startswith('not applied: SCHED_FIFO')


def test_each_refused_setting_has_its_own_line_and_the_rest_still_applies(monkeypatch):
    fake, log = FakeOs(monkeypatch), Log()
    fake.refuse_fifo = errno.EPERM
    fake.refuse_lock = errno.ENOMEM
    report = realtime.apply_realtime(ASK_ALL, log)
    warnings = log.warnings()
    assert [line.split(' = ')[0] for line in warnings] == ['realtime.lock_memory',
                                                           'realtime.priority']
    lock_line = warnings[0]
    assert 'ENOMEM' in lock_line and 'ulimit -l' in lock_line and 'memlock' in lock_line
    assert 'CAP_IPC_LOCK' in lock_line
    assert fake.affinity == {100: {2, 3}, 101: {2, 3}, 102: {2, 3}}
    assert report.applied == {'realtime.cpu_affinity': 'CPUs 2-3 on 3 threads'}
    assert set(report.refused) == {'realtime.lock_memory', 'realtime.priority'}
    infos = [line for level, line in log.lines if level == 'info']
    assert len(infos) == 1 and 'CPUs 2-3' in infos[0]


def test_a_cpu_that_does_not_exist_is_a_warning_not_a_failure(monkeypatch):
    fake, log = FakeOs(monkeypatch, cpus={0, 1}), Log()
    report = realtime.apply_realtime({'realtime.cpu_affinity': '7'}, log)
    (line,) = log.warnings()
    assert line.startswith("realtime.cpu_affinity = '7' not applied: sched_setaffinity(7) "
                           'refused (EINVAL')
    assert 'it may use 0-1' in line and 'taskset -p' in line
    assert fake.affinity == {} and set(report.refused) == {'realtime.cpu_affinity'}


def test_cpus_partly_unavailable_are_named(monkeypatch):
    fake, log = FakeOs(monkeypatch, cpus={0, 1}), Log()
    report = realtime.apply_realtime({'realtime.cpu_affinity': '1,5-6'}, log)
    (line,) = log.warnings()
    assert 'CPUs 5-6 are not online' in line and 'run on CPUs 1 only' in line
    assert fake.affinity == {100: {1}, 101: {1}, 102: {1}}
    assert set(report.refused) == {'realtime.cpu_affinity'}


def test_a_thread_that_ended_meanwhile_is_skipped(monkeypatch):
    fake, log = FakeOs(monkeypatch), Log()
    fake.gone = {102}
    report = realtime.apply_realtime({'realtime.priority': 10}, log)
    assert report.applied == {'realtime.priority': 'SCHED_FIFO 10 on 2 threads'}
    assert log.warnings() == []


def test_fifo_every_thread_sets_the_caller_first_and_collects_the_others_refusals(monkeypatch):
    fake = FakeOs(monkeypatch)
    calls = []
    setscheduler = fake.setscheduler

    def record(tid, policy, param):
        calls.append(tid)
        if tid == 101:
            raise OSError(errno.EPERM, os.strerror(errno.EPERM))
        setscheduler(tid, policy, param)
    monkeypatch.setattr(realtime.os, 'sched_setscheduler', record)
    threads, failed = realtime.set_fifo_every_thread(30)
    assert calls == [0, 101, 102]
    assert threads == 2 and [err.errno for err in failed] == [errno.EPERM]
    assert fake.policy == {100: (os.SCHED_FIFO, 30), 102: (os.SCHED_FIFO, 30)}
    fake.refuse_fifo = errno.EPERM
    with pytest.raises(PermissionError):
        realtime.set_fifo_every_thread(30)      # the caller refused: nobody else is tried


def test_memory_locked_under_a_finite_limit_warns_about_later_allocations(monkeypatch):
    fake, log = FakeOs(monkeypatch), Log()
    monkeypatch.setattr(realtime.resource, 'getrlimit', lambda limit: (65536 * 1024, 65536 * 1024))
    monkeypatch.setattr(realtime, '_has_capability', lambda bit: False)
    report = realtime.apply_realtime({'realtime.lock_memory': True}, log)
    assert report.ok and fake.locked
    (line,) = log.warnings()
    assert 'memory locked, but ulimit -l (65536 KiB) now caps' in line


@pytest.mark.parametrize('values, name', [
    ({'realtime.priority': 100}, 'realtime.priority'),
    ({'realtime.priority': -1}, 'realtime.priority'),
    ({'realtime.priority': 1.5}, 'realtime.priority'),
    ({'realtime.priority': True}, 'realtime.priority'),
    ({'realtime.lock_memory': 1}, 'realtime.lock_memory'),
    ({'realtime.cpu_affinity': '2-'}, 'realtime.cpu_affinity'),
    ({'realtime.cpu_affinity': [2]}, 'realtime.cpu_affinity'),
])
def test_bad_values_are_a_parameter_error(monkeypatch, values, name):
    FakeOs(monkeypatch)
    with pytest.raises(ParameterError) as err:
        realtime.apply_realtime(values, Log())
    assert err.value.name == name


@pytest.mark.parametrize('text, cpus', [
    ('', set()), ('  ', set()), ('2', {2}), ('2-3', {2, 3}), ('0,2-4', {0, 2, 3, 4}),
    (' 1 , 3 ', {1, 3}), ('3-3', {3}),
])
def test_cpu_lists_parse_as_taskset_writes_them(text, cpus):
    assert realtime.parse_cpu_list(text) == cpus


@pytest.mark.parametrize('text, words', [
    ('a', "'a' is not a CPU index"), ('1,,2', "'' is not a CPU index"),
    ('3-1', "range '3-1' runs backwards"), ('-1', "'-1' is not a CPU index"),
    ('4096', 'outside the CPU indices 0 to 4095'), ('1-2-3', "'1-2-3' is not"),
])
def test_bad_cpu_lists_say_what_is_wrong(text, words):
    with pytest.raises(ValueError, match=words.replace('(', r'\(').replace(')', r'\)')):
        realtime.parse_cpu_list(text)


def test_cpu_lists_format_with_ranges():
    assert realtime.format_cpu_list({0, 1, 2, 5, 7, 8}) == '0-2,5,7-8'
    assert realtime.format_cpu_list(set()) == ''
    assert realtime.parse_cpu_list(realtime.format_cpu_list({3, 9, 10, 11})) == {3, 9, 10, 11}


def test_specs_declare_from_a_params_file_and_refuse_a_bad_list(ros_context, tmp_path):
    good = tmp_path / 'good.yaml'
    good.write_text(textwrap.dedent("""\
        /**:
          ros__parameters:
            realtime:
              priority: 70
              lock_memory: true
              cpu_affinity: '1'
        """))
    node = rclpy.create_node('rt_good', context=ros_context,
                             cli_args=['--ros-args', '--params-file', str(good)])
    try:
        values = declare_params(node, realtime.REALTIME_SPECS)
        assert values == {'realtime.priority': 70, 'realtime.lock_memory': True,
                          'realtime.cpu_affinity': '1'}
        descriptor = node.describe_parameter('realtime.priority')
        assert descriptor.read_only and 'Range: from 0 to 99' in descriptor.description
    finally:
        node.destroy_node()
    bad = tmp_path / 'bad.yaml'
    bad.write_text(good.read_text().replace("'1'", "'1-'"))
    node = rclpy.create_node('rt_bad', context=ros_context,
                             cli_args=['--ros-args', '--params-file', str(bad)])
    try:
        with pytest.raises(ParameterError, match=r"realtime.cpu_affinity' = '1-': expected a "
                                                 r"CPU list such as '2'"):
            declare_params(node, realtime.REALTIME_SPECS)
    finally:
        node.destroy_node()


# -- the real calls, each in a process of its own (what it changes stays there) ---------

PROBE = textwrap.dedent("""\
    import json, os, sys, threading
    from clutch_actuator.nodes import realtime

    class Log:
        lines = []
        def info(self, message): self.lines.append(['info', message])
        def warning(self, message): self.lines.append(['warning', message])

    started = threading.Event()
    worker = threading.Thread(target=started.wait, daemon=True)
    worker.start()
    before = {'policy': os.sched_getscheduler(0), 'cpus': sorted(os.sched_getaffinity(0))}
    report = realtime.apply_realtime(json.loads(sys.argv[1]), Log())
    after = {'policy': os.sched_getscheduler(0), 'cpus': sorted(os.sched_getaffinity(0)),
             'priority': os.sched_getparam(0).sched_priority,
             'worker_policy': os.sched_getscheduler(worker.native_id),
             'locked': realtime._status_field('VmLck')}
    started.set()
    print(json.dumps({'applied': report.applied, 'refused': report.refused, 'log': Log.lines,
                      'before': before, 'after': after}))
    """)


def run_probe(values, prefix=()):
    done = subprocess.run([*prefix, sys.executable, '-c', PROBE, json.dumps(values)],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def check_outcome(result):
    """Whatever this machine allows: applied means in force, refused means one warning."""
    after, warnings = result['after'], [m for level, m in result['log'] if level == 'warning']
    for name, reason in result['refused'].items():
        lines = [m for m in warnings if m.startswith(name + ' = ')]
        assert len(lines) == 1 and lines[0].endswith(' not applied: ' + reason), lines
    if 'realtime.priority' in result['applied']:
        assert (after['policy'], after['priority']) == (os.SCHED_FIFO, 1)
        assert after['worker_policy'] == os.SCHED_FIFO
    elif 'realtime.priority' in result['refused']:
        assert after['policy'] == result['before']['policy']
    if 'realtime.lock_memory' in result['applied']:
        assert int(after['locked'].split()[0]) > 0
    elif 'realtime.lock_memory' in result['refused']:
        assert after['locked'].split()[0] == '0'


def test_real_calls_on_this_machine_either_apply_or_warn():
    # priority 1 and a CPU that exists: harmless whether permitted or not.
    cpu = min(os.sched_getaffinity(0))
    result = run_probe({'realtime.priority': 1, 'realtime.lock_memory': True,
                        'realtime.cpu_affinity': str(cpu)})
    assert set(result['applied']) | set(result['refused']) == {
        'realtime.priority', 'realtime.lock_memory', 'realtime.cpu_affinity'}
    check_outcome(result)
    assert result['after']['cpus'] == [cpu]


def test_a_real_cpu_beyond_the_machine_is_refused_with_one_warning():
    result = run_probe({'realtime.cpu_affinity': str(realtime.MAX_CPU)})
    assert result['applied'] == {} and set(result['refused']) == {'realtime.cpu_affinity'}
    (line,) = [m for level, m in result['log'] if level == 'warning']
    assert line.startswith(f"realtime.cpu_affinity = '{realtime.MAX_CPU}' not applied")
    assert result['after']['cpus'] == result['before']['cpus']


@pytest.mark.skipif(os.geteuid() != 0 or shutil.which('setpriv') is None,
                    reason='needs root and setpriv to run without CAP_SYS_NICE / CAP_IPC_LOCK')
def test_real_calls_without_the_capabilities_warn_unless_the_limits_allow_them():
    # Without CAP_SYS_NICE and CAP_IPC_LOCK only ulimit -r / -l decide.
    result = run_probe({'realtime.priority': 1, 'realtime.lock_memory': True},
                       prefix=['setpriv', '--bounding-set=-sys_nice,-ipc_lock',
                               '--inh-caps=-sys_nice,-ipc_lock'])
    check_outcome(result)
    if resource.getrlimit(resource.RLIMIT_RTPRIO)[0] == 0:
        assert 'realtime.priority' in result['refused']
        assert 'ulimit -r is 0' in result['refused']['realtime.priority']


@pytest.mark.ros
@pytest.mark.parametrize('module,cls', [('plant_sim', 'PlantSimNode'),
                                        ('controller', 'ControllerNode'),
                                        ('supervisor', 'SupervisorNode')])
def test_the_control_rate_nodes_and_the_supervisor_apply_the_settings_and_report_them(
        ros_context, module, cls):
    import importlib
    from rclpy.parameter import Parameter
    cpus = ','.join(str(c) for c in sorted(os.sched_getaffinity(0)))   # changes nothing
    node_class = getattr(importlib.import_module(f'clutch_actuator.nodes.{module}'), cls)
    node = node_class(context=ros_context, parameter_overrides=[
        Parameter('realtime.cpu_affinity', value=cpus)])
    try:
        assert 'realtime.cpu_affinity' in node.realtime.applied
        values = node._diagnose()[2]
        assert values['realtime.cpu_affinity'] != 'off'
        assert values['realtime.priority'] == 'off'
    finally:
        node.destroy_node()
