# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Node-graph timing: 1 kHz loop period, latency, CPU, and lockstep speed.

Run: ``.venv/bin/python bench/bench_graph.py [--duration S] [--quick]`` after
``source scripts/env.sh``. Prints figures and a table against the targets;
asserts nothing. Phases, one after the other:

1. a bare ``time.sleep(0.001)`` loop, the machine's baseline;
2. the whole graph (``build_graph``: plant_sim, controller, supervisor in
   ``/clutch``) and a probe node in one EventsExecutor, real time, with
   LAUNCH / DISENGAGE cycles so the loop runs while engaging;
3. the controller in a process of its own (``scripts/ros2 run clutch_actuator
   controller``, and/or the source tree's module), plant_sim and supervisor
   here;
4. lockstep time: the graph alone (a LAUNCH, 10 s), then the ``launch`` and
   ``free_motion`` scenarios (with the scenario driver keeping every sample);
5. the floor: ``bench_middleware.py``'s hollow nodes (the graph's topics,
   types and QoS, no work in them) in real time and in lockstep, so each
   target can be read against what rclpy and Fast DDS alone cost here.

Every ROS participant, children included, uses this run's own ROS_DOMAIN_ID
(from the pid unless ``--domain-id``) with discovery on localhost. Children
get SIGTERM, then SIGKILL, on the way out.
"""

import argparse
import filecmp
import os
from pathlib import Path
import shlex
import signal
import subprocess
import sys
import tempfile
import time

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))   # the source tree's package, as bench_plant.py uses

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

from bench_middleware import run_phase as hollow_phase  # noqa: E402
from clutch_actuator.nodes.bringup import build_graph, DEFAULT_NAMESPACE  # noqa: E402
from clutch_actuator.nodes.common import (  # noqa: E402
    COMMAND_QOS, make_executor, spin_until_complete, stop_future_on_signals)
from clutch_actuator.nodes.plant_sim import PlantSimNode  # noqa: E402
from clutch_actuator.nodes.supervisor import SupervisorNode  # noqa: E402
from clutch_actuator.scenarios import run_scenario  # noqa: E402
from clutch_actuator_interfaces.msg import EngagementCommand  # noqa: E402
from graph_probe import (bare_sleep_loop, EngagementCycler, find_process, GraphProbe,  # noqa: E402
                         own_cpu_seconds, pair_latencies, process_command, ProcessCpu,
                         summary, update_latencies)
import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from rclpy.clock import Clock, ClockType  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.signals import SignalHandlerOptions  # noqa: E402
from rclpy.task import Future  # noqa: E402

PARAMS_FILE = ROOT / 'config' / 'clutch_actuator.yaml'
PERIOD_S = 1e-3
MISSED_S = 1.5e-3
MOVING = {1, 2, 4, 5}            # APPROACH, SLIPPING, RELEASING, HOLDING
CROSS_MAX_S = 20.0


class Stop(Exception):
    """SIGTERM or SIGHUP arrived: unwind so that every finally block runs."""


# Completed (with the signal's name) by SIGTERM / SIGHUP, from main(): ends a
# measured window early. Only noted there: raised inside a node's callback, the
# executor would log the exception and go on.
_STOP = Future()


def _check_stop():
    if _STOP.done():
        raise Stop(_STOP.result())


# --- formatting ---------------------------------------------------------------

def _ms(s):
    return f'{s["p50"]:.3f} / {s["p99"]:.3f} / {s["max"]:.3f} ms'


def _us(s):
    return f'{s["p50"]:.0f} / {s["p99"]:.0f} / {s["max"]:.0f} us'


def _pct(part, whole):
    return 100.0 * part / whole if whole else float('nan')


def _line(label, value):
    print(f'  {label:<44} {value}')


# --- ROS plumbing -------------------------------------------------------------

def _init_context(domain_id):
    context = Context()
    rclpy.init(args=['--ros-args', '--params-file', str(PARAMS_FILE)], context=context,
               domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
    return context


def _teardown(context, executor, nodes):
    try:
        for node in nodes:
            if executor is not None:
                try:
                    executor.remove_node(node)
                except Exception:  # best effort on the way out
                    pass
            node.destroy_node()
        if executor is not None:
            executor.shutdown()
    finally:
        rclpy.try_shutdown(context=context)


def _spin_until(executor, condition, timeout, poll=None):
    """
    Spin until ``condition()`` is true or ``timeout`` s have passed.

    :param executor: the executor to drive with spin_once
    :param condition: callable returning True when done
    :param timeout: wall-time limit [s]
    :param poll: optional callable run after every spin_once
    :return: True when the condition came true
    """
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        _check_stop()
        if condition():
            return True
        executor.spin_once(timeout_sec=0.05)
        if poll is not None:
            poll()
    return condition()


def _measure(executor, probe, duration, warmup, ready, extra_cpu=None):
    """
    Warm up, then record ``duration`` s with LAUNCH / DISENGAGE cycles; return the record.

    :param executor: executor holding the probe and the in-process nodes
    :param probe: :class:`GraphProbe`
    :param duration: measured wall time [s]
    :param warmup: time to spin after the graph answers, before recording [s]
    :param ready: callable, True once the graph is up
    :param extra_cpu: optional :class:`ProcessCpu` of a child to account too
    """
    if not _spin_until(executor, ready, 60.0):
        raise RuntimeError('the graph did not come up within 60 s (no controller_state, '
                           'or no supervisor on engagement_command)')
    _spin_until(executor, lambda: False, warmup)
    cycler = EngagementCycler(probe, first_launch=min(3.0, 0.2 * duration))
    probe.clear()
    probe.recording = True
    cpu0, child0, wall0 = own_cpu_seconds(), extra_cpu and extra_cpu.seconds(), time.perf_counter()
    start_ns = time.perf_counter_ns()
    cycler.start()
    # The run loop of every executable (run_nodes): spin_until_complete, with the
    # engagement schedule on a 50 Hz steady-clock timer of the probe.
    timer = probe.create_timer(0.02, cycler.poll, clock=Clock(clock_type=ClockType.STEADY_TIME))
    spin_until_complete(executor, probe.context, _STOP, timeout_sec=duration)
    probe.destroy_timer(timer)
    _check_stop()
    probe.recording = False
    wall = time.perf_counter() - wall0
    record = {'wall': wall, 'cpu': own_cpu_seconds() - cpu0, 'start_ns': start_ns,
              'commands': list(cycler.sent)}
    if extra_cpu is not None:
        record['child_cpu'] = extra_cpu.seconds() - child0
    return record


def _analyse(probe, record):
    """Turn the probe's arrivals into the figures of one phase."""
    wall = record['wall']
    out = {'wall': wall, 'cpu_pct': _pct(record['cpu'], wall)}
    if 'child_cpu' in record:
        out['child_cpu_pct'] = _pct(record['child_cpu'], wall)
    periods = np.asarray(probe.cs_period, dtype=float)
    out['ctl_period'] = summary(periods, 1e3)
    out['updates'] = int(periods.size)
    out['missed'] = int(np.count_nonzero(periods > MISSED_S))
    states = np.asarray([-1 if s is None else s for s in probe.cs_state], dtype=int)
    moving = np.isin(states, list(MOVING))
    for key, mask in (('moving', moving), ('still', ~moving)):
        out[f'ctl_period_{key}'] = summary(periods[mask], 1e3)
        out[f'missed_{key}'] = int(np.count_nonzero(periods[mask] > MISSED_S))
    out['saturated'] = probe.cs_saturated
    out['safe'] = probe.cs_safe
    js_recv = np.asarray(probe.js_recv, dtype=np.int64)
    js_stamp = np.asarray(probe.js_stamp, dtype=np.int64)
    out['js_count'] = int(js_recv.size)
    out['mv_count'] = len(probe.mv_recv)
    out['plant_stamp_period'] = summary(np.diff(js_stamp), 1e-6)
    out['plant_recv_period'] = summary(np.diff(js_recv), 1e-6)
    out['plant_late'] = int(np.count_nonzero(np.diff(js_stamp) > MISSED_S * 1e9))
    out['js_age'] = summary(np.asarray(probe.js_wall, dtype=np.int64) - js_stamp, 1e-3)
    recv_lat, stamp_lat, unanswered, unsolicited = pair_latencies(
        probe.js_recv, probe.js_stamp, probe.mv_recv, probe.mv_wall)
    out['latency'] = summary(recv_lat, 1e-3)
    out['latency_stamp'] = summary(stamp_lat, 1e-3)
    out['latency_update'] = summary(update_latencies(probe.js_stamp, probe.cs_stamp), 1e-3)
    out['unanswered'] = unanswered
    out['unsolicited'] = unsolicited
    t0 = record['start_ns']
    # Transitions before the window (negative times: warm-up) are kept: a FAULT
    # latched there explains a window without engagements.
    out['transitions'] = [((t - t0) * 1e-9, name, detail) for t, name, detail in
                          probe.transitions]
    out['commands'] = [((t - t0) * 1e-9, name) for t, name in record['commands']]
    out['logs'] = [((t - t0) * 1e-9, level, name, msg) for t, level, name, msg in
                   probe.log_records]
    return out


def _print_phase(r, in_process_controller):
    _line('measured wall time', f'{r["wall"]:.1f} s')
    _line('controller updates (controller_state msgs)',
          f'{r["updates"]} ({r["updates"] / r["wall"]:.0f}/s)')
    _line('controller period p50 / p99 / max', _ms(r['ctl_period']))
    _line('missed periods (> 1.5 ms)',
          f'{r["missed"]} ({_pct(r["missed"], r["updates"]):.3f} % of updates)')
    for key, words in (('moving', 'while APPROACH/SLIPPING/RELEASING/HOLDING'),
                       ('still', 'while DISENGAGED/ENGAGED/FAULT')):
        s = r[f'ctl_period_{key}']
        _line(f'  {words}', f'{s["n"]} updates, p99 {s["p99"]:.3f} ms, max {s["max"]:.3f} ms, '
              f'missed {r[f"missed_{key}"]}')
    _line('saturated updates', str(r['saturated']))
    _line('0 V safe outputs (stale / no target)', str(r['safe']))
    _line('joint_states received (plant ticks)',
          f'{r["js_count"]} ({r["js_count"] / r["wall"]:.1f}/s)')
    _line('plant period from stamps p50 / p99 / max', _ms(r['plant_stamp_period']))
    _line('plant period at the probe p50 / p99 / max', _ms(r['plant_recv_period']))
    _line('plant gaps > 1.5 ms (from stamps)', str(r['plant_late']))
    _line('js stamp -> js at the probe p50/p99/max', _us(r['js_age']))
    _line('motor_voltage received', str(r['mv_count']))
    _line('latency js -> mv, probe arrivals p50/p99/max', _us(r['latency']))
    _line('latency js stamp -> mv arrival p50/p99/max', _us(r['latency_stamp']))
    _line('latency js stamp -> ctl update p50/p99/max', _us(r['latency_update']))
    _line('joint_states with no motor_voltage before next', str(r['unanswered']))
    _line('motor_voltage with no fresh joint_states', str(r['unsolicited']))
    label = 'CPU of this process (graph + probe)' if in_process_controller else \
        'CPU of this process (plant, supervisor, probe)'
    _line(label, f'{r["cpu_pct"]:.1f} % of one core')
    if 'child_cpu_pct' in r:
        _line('CPU of the controller process', f'{r["child_cpu_pct"]:.1f} % of one core')
    _line('commands sent (s after start)',
          ', '.join(f'{name} {t:.1f}' for t, name in r['commands']) or 'none')
    _line('supervisor states (s after start)',
          ', '.join(f'{name} {t:.1f}' for t, name, _ in r['transitions']) or 'none')
    faults = [(t, d) for t, name, d in r['transitions'] if name == 'FAULT']
    for t, detail in faults:
        _line(f'  FAULT at {t:.1f} s', detail)
    if faults:
        print('  note: while FAULT is latched the controller outputs 0 V (motor off) and '
              'its figures are those of an idle loop')
    if r['logs']:
        _line('warnings/errors on /rosout', f'{len(r["logs"])}, first ones:')
        for t, level, name, msg in r['logs'][:8]:
            level_name = {30: 'WARN', 40: 'ERROR', 50: 'FATAL'}.get(level, str(level))
            print(f'      {t:8.2f} s  {level_name} [{name}] {msg}')
    else:
        _line('warnings/errors on /rosout', 'none')


# --- phases -------------------------------------------------------------------

def phase_bare(duration):
    """
    Run the bare sleep loop; return its figures.

    :param duration: wall time [s]
    """
    cpu0, wall0 = own_cpu_seconds(), time.perf_counter()
    periods = bare_sleep_loop(duration, stop=_STOP.done)
    _check_stop()
    cpu = _pct(own_cpu_seconds() - cpu0, time.perf_counter() - wall0)
    return {'period': summary(periods, 1e-6), 'n': int(periods.size),
            'over': int(np.count_nonzero(periods > MISSED_S * 1e9)), 'cpu_pct': cpu}


def phase_graph(duration, warmup, domain_id, listen=True):
    """
    Run the whole graph and the probe in one executor, real time; return the figures.

    :param duration: measured wall time [s]
    :param warmup: wall time spun before recording [s]
    :param domain_id: ROS domain of the run
    :param listen: the probe subscribes to the 1 kHz topics (False: only the
        controller's and the plant's own counters are available)
    """
    context = _init_context(domain_id)
    nodes, executor = [], None
    try:
        nodes = build_graph(context)
        probe = GraphProbe(namespace=DEFAULT_NAMESPACE, listen=listen, context=context)
        nodes.append(probe)
        plant, controller = nodes[0], nodes[1]
        executor = make_executor(context)
        for node in nodes:
            executor.add_node(node)

        def ready():
            return controller.stats['updates'] > 0 and probe.supervisor_matched()
        if not _spin_until(executor, ready, 60.0):
            raise RuntimeError('the graph did not come up within 60 s')
        _spin_until(executor, lambda: False, warmup)
        steps0, timeouts0 = plant.backend.steps, plant.stats['command_timeouts']
        stats0 = dict(controller.stats)
        record = _measure(executor, probe, duration, 0.0, ready)
        result = _analyse(probe, record)
        result['plant_steps'] = plant.backend.steps - steps0
        result['plant_timeouts'] = plant.stats['command_timeouts'] - timeouts0
        result['ctl_stats'] = {k: controller.stats[k] - stats0[k]
                               for k in ('updates', 'overruns', 'faults')}
        result['ctl_stats']['max_period'] = controller.stats['max_period']
        result['executor'] = type(executor).__name__
        return result
    finally:
        _teardown(context, executor, nodes)


def _child_command(kind):
    ros_args = ['--ros-args', '--params-file', str(PARAMS_FILE), '-r',
                f'__ns:={DEFAULT_NAMESPACE}']
    if kind == 'installed':
        return [str(ROOT / 'scripts' / 'ros2'), 'run', 'clutch_actuator', 'controller'] + \
            ros_args, 'lib/clutch_actuator/controller'
    return [sys.executable, '-m', 'clutch_actuator.nodes.controller'] + ros_args, \
        'clutch_actuator.nodes.controller'


def _stop_child(proc):
    """End a child: SIGTERM, then SIGKILL after 5 s; return how it ended."""
    if proc.poll() is not None:
        return f'had exited with {proc.returncode}'
    proc.send_signal(signal.SIGTERM)
    try:
        proc.wait(timeout=5.0)
        return f'exited with {proc.returncode} after SIGTERM'
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(timeout=5.0)
        return f'killed (SIGKILL) after SIGTERM was ignored for 5 s, rc {proc.returncode}'


def phase_cross(kind, duration, warmup, domain_id):
    """
    Run the controller in a child process, plant_sim, supervisor and the probe here.

    :param kind: 'installed' (``scripts/ros2 run``) or 'source' (``python -m`` in the tree)
    :param duration: measured wall time [s]
    :param warmup: wall time spun before recording [s]
    :param domain_id: ROS domain of the run (the child gets the same)
    """
    command, needle = _child_command(kind)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONUNBUFFERED='1')
    log = tempfile.TemporaryFile(mode='w+')
    proc = None
    context = _init_context(domain_id)
    nodes, executor = [], None
    try:
        proc = subprocess.Popen(command, cwd=str(ROOT), env=env, stdout=log,
                                stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                start_new_session=True)
        nodes = [PlantSimNode(context=context, namespace=DEFAULT_NAMESPACE),
                 SupervisorNode(context=context, namespace=DEFAULT_NAMESPACE)]
        probe = GraphProbe(namespace=DEFAULT_NAMESPACE, context=context)
        nodes.append(probe)
        plant = nodes[0]
        executor = make_executor(context)
        for node in nodes:
            executor.add_node(node)

        def ready():
            if proc.poll() is not None:
                raise RuntimeError(f'controller process exited with {proc.returncode}')
            return probe.seen['controller_state'] > 0 and probe.supervisor_matched()
        started = time.monotonic()
        if not _spin_until(executor, ready, 60.0):
            raise RuntimeError('no controller_state from the child within 60 s')
        startup = time.monotonic() - started
        pid = find_process(proc.pid, needle) or proc.pid
        cpu = ProcessCpu(proc.pid)
        _spin_until(executor, lambda: False, warmup)
        steps0, timeouts0 = plant.backend.steps, plant.stats['command_timeouts']
        record = _measure(executor, probe, duration, 0.0, ready, extra_cpu=cpu)
        result = _analyse(probe, record)
        result['plant_steps'] = plant.backend.steps - steps0
        result['plant_timeouts'] = plant.stats['command_timeouts'] - timeouts0
        result['child'] = {'command': ' '.join(shlex.quote(c) for c in command),
                           'started_pid': proc.pid, 'pid': pid,
                           'cmdline': process_command(pid), 'startup_s': startup}
        return result
    finally:
        try:
            if proc is not None:
                how = _stop_child(proc)
                log.seek(0)
                text = log.read().splitlines()
                print(f'  [child {kind}] {how}; its output ({len(text)} lines):')
                for row in text[:15]:
                    print(f'      | {row}')
                if len(text) > 15:
                    print(f'      | ... {len(text) - 15} more lines')
        finally:
            log.close()
            _teardown(context, executor, nodes)


def phase_lockstep(domain_id):
    """
    Run the lockstep scenarios; return name -> metrics (or the error).

    :param domain_id: ROS domain of the run
    """
    out = {}
    for name in ('launch', 'free_motion'):
        try:
            metrics, _, _ = run_scenario(name, params_file=PARAMS_FILE, wall_timeout=300.0,
                                         domain_id=domain_id)
            out[name] = metrics
        except Exception as err:  # report it and go on
            out[name] = {'error': f'{type(err).__name__}: {err}'}
    return out


def phase_lockstep_graph(domain_id, duration=10.0):
    """
    Run the graph alone in lockstep (no scenario driver): LAUNCH at 0.2 s, ``duration`` s.

    What the scenarios add on top (the driver keeps every sample of three
    topics) is then visible as the difference. Returns a dict with the
    simulated and wall time, the factor and the final state.

    :param domain_id: ROS domain of the run
    :param duration: simulated time [s]
    """
    context = Context()
    rclpy.init(context=context, domain_id=domain_id,
               args=['--ros-args', '--params-file', str(PARAMS_FILE)])
    nodes = []
    try:
        overrides = {name: [Parameter('lockstep', value=True)]
                     for name in ('plant_sim', 'controller', 'supervisor')}
        overrides['plant_sim'].append(Parameter('lockstep_min_subscribers', value=2))
        nodes = build_graph(context, parameter_overrides=overrides)
        plant, supervisor = nodes[0], nodes[2]
        commander = Node('bench_commander', namespace=DEFAULT_NAMESPACE, context=context)
        nodes.append(commander)
        pub = commander.create_publisher(EngagementCommand, 'engagement_command', COMMAND_QOS)
        executor = make_executor(context)
        for node in nodes:
            executor.add_node(node)
        steps = int(round(duration / plant.dt))
        done = Future()
        commander.create_timer(0.005, lambda: plant.steps >= steps and done.set_result(True),
                               clock=Clock(clock_type=ClockType.STEADY_TIME))
        if not _spin_until(executor, lambda: pub.get_subscription_count() > 0, 30.0):
            return {'error': 'the supervisor did not subscribe to engagement_command'}
        launch = EngagementCommand(command=EngagementCommand.LAUNCH)
        launch.header.stamp.nanosec = 200_000_000        # carried out at 0.2 s
        pub.publish(launch)
        first = plant.steps
        wall0 = time.monotonic()
        spin_until_complete(executor, context, done, timeout_sec=300.0)
        wall = time.monotonic() - wall0
        simulated = (plant.steps - first) * plant.dt
        executor.shutdown()
        return {'simulated_s': simulated, 'wall_s': wall, 'real_time_factor': simulated / wall,
                'final_state': supervisor.last_status.state_name
                if supervisor.last_status else None}
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=context)


# --- the run ------------------------------------------------------------------

def _installed_differs():
    site = ROOT / 'install' / 'clutch_actuator' / 'lib'
    installed = next(site.glob('python3*/site-packages/clutch_actuator'), None)
    if installed is None:
        return ['(no installed package found)']
    differ = []
    for sub in ('nodes', 'core'):
        for path in sorted((ROOT / 'clutch_actuator' / sub).glob('*.py')):
            other = installed / sub / path.name
            if not other.exists() or not filecmp.cmp(path, other, shallow=False):
                differ.append(f'clutch_actuator/{sub}/{path.name}')
    return differ


def _row(figure, measured, target, met):
    verdict = met if isinstance(met, str) else '' if met is None else \
        ('met' if met else 'NOT MET')
    print(f'| {figure:<46} | {measured:<24} | {target:<22} | {verdict:<7} |')


def main():
    """Parse the options, run the phases and print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--duration', type=float, default=60.0,
                        help='wall time of the baseline and the one-process graph phase [s]; '
                             f'the cross-process phase runs min(duration, {CROSS_MAX_S:g} s)')
    parser.add_argument('--quick', action='store_true', help='smoke run: 5 s per phase')
    parser.add_argument('--child', choices=('auto', 'installed', 'source', 'both', 'none'),
                        default='auto',
                        help='controller process of phase 3: scripts/ros2 run (the installed '
                             'copy), python -m from the source tree, both, none, or auto '
                             '(default: installed, and source too when install/ is stale)')
    parser.add_argument('--domain-id', type=int, default=None,
                        help='ROS_DOMAIN_ID of the run (default: from the pid, 1 to 100)')
    parser.add_argument('--skip-lockstep', action='store_true', help='leave out phase 4')
    parser.add_argument('--skip-floor', action='store_true', help='leave out phase 5')
    args = parser.parse_args()
    duration = 5.0 if args.quick else args.duration
    cross = min(duration, CROSS_MAX_S)
    warmup = 1.0 if args.quick else 2.0
    domain_id = args.domain_id if args.domain_id is not None else os.getpid() % 100 + 1
    os.environ['ROS_DOMAIN_ID'] = str(domain_id)
    global _STOP
    _STOP, _ = stop_future_on_signals((signal.SIGTERM, signal.SIGHUP))

    load = os.getloadavg()
    print('bench_graph: clutch_actuator node graph timing (figures only, no assertions)')
    print(f'command: {" ".join(shlex.quote(a) for a in [sys.executable] + sys.argv)}')
    print(f'os.cpu_count(): {os.cpu_count()}, load average at start: '
          f'{load[0]:.2f} {load[1]:.2f} {load[2]:.2f}')
    print(f'ROS_DOMAIN_ID={domain_id}, ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, '
          f'RMW_IMPLEMENTATION={os.environ.get("RMW_IMPLEMENTATION", "(default)")}')
    differ = _installed_differs()
    if args.child == 'auto':
        args.child = 'both' if differ else 'installed'
    print(f'phases: baseline {duration:g} s, one process {duration:g} s (+{warmup:g} s warm-up), '
          f'the same without the probe {cross:g} s, across processes {cross:g} s each '
          f'({args.child}), lockstep scenarios')
    if differ:
        print(f'note: install/ differs from the source tree in {", ".join(differ)}; the '
              f'nodes in this process come from the source tree, "scripts/ros2 run" runs '
              f'the installed copy')

    results = {}
    print(f'\n[1] bare loop: time.sleep(0.001) for {duration:g} s')
    bare = results['bare'] = phase_bare(duration)
    _line('periods', f'{bare["n"]}')
    _line('period p50 / p99 / max', _ms(bare['period']))
    _line('periods > 1.5 ms', f'{bare["over"]} ({_pct(bare["over"], bare["n"]):.3f} %)')
    _line('CPU of the loop', f'{bare["cpu_pct"]:.1f} % of one core')

    print(f'\n[2] whole graph in one process, real time, {duration:g} s')
    g = results['graph'] = phase_graph(duration, warmup, domain_id)
    _line('executor', g['executor'])
    _print_phase(g, True)
    _line('plant steps / command timeouts (plant_sim)',
          f'{g["plant_steps"]} / {g["plant_timeouts"]}')
    s = g['ctl_stats']
    _line('controller stats: updates / overruns / faults',
          f'{s["updates"]} / {s["overruns"]} / {s["faults"]} (max period since start '
          f'{s["max_period"] * 1e3:.3f} ms)')

    print(f'\n[2b] the same graph, the probe not subscribed to the 1 kHz topics '
          f'(what the probe costs), {cross:g} s')
    q = results['quiet'] = phase_graph(cross, warmup, domain_id, listen=False)
    s = q['ctl_stats']
    _line('measured wall time', f'{q["wall"]:.1f} s')
    _line('plant steps', f'{q["plant_steps"]} ({q["plant_steps"] / q["wall"]:.1f}/s), '
          f'command timeouts {q["plant_timeouts"]}')
    _line('controller updates / overruns (> 1.5 ms)',
          f'{s["updates"]} / {s["overruns"]} ({_pct(s["overruns"], s["updates"]):.3f} %), '
          f'0 V faults {s["faults"]}')
    _line('CPU of this process (graph only)', f'{q["cpu_pct"]:.1f} % of one core')
    _line('supervisor states (s after start)',
          ', '.join(f'{name} {t:.1f}' for t, name, _ in q['transitions']) or 'none')

    kinds = {'both': ('installed', 'source'), 'none': ()}.get(args.child, (args.child,))
    for index, kind in enumerate(kinds):
        print(f'\n[3{"ab"[index]}] controller in its own process ({kind}), plant_sim + '
              f'supervisor + probe here, {cross:g} s')
        try:
            r = results[f'cross_{kind}'] = phase_cross(kind, cross, warmup, domain_id)
        except RuntimeError as err:
            print(f'  failed: {err}')
            continue
        c = r['child']
        _line('child command', c['command'])
        _line('child pid (started / measured)',
              f'{c["started_pid"]} / {c["pid"]}: {c["cmdline"][:80]}')
        _line('child up after', f'{c["startup_s"]:.1f} s')
        _print_phase(r, False)
        _line('plant steps / command timeouts (plant_sim)',
              f'{r["plant_steps"]} / {r["plant_timeouts"]}')

    if not args.skip_lockstep:
        print('\n[4] lockstep scenarios (simulated seconds per wall second)')
        # No child is left; run_scenario's rclpy.init installs rclpy's own handlers.
        for signum in (signal.SIGTERM, signal.SIGHUP):
            signal.signal(signum, signal.SIG_DFL)
        lg = results['lockstep_graph'] = phase_lockstep_graph(domain_id)
        if 'error' in lg:
            _line('graph alone (launch)', f'failed: {lg["error"]}')
        else:
            _line('graph alone (launch, no driver)',
                  f'{lg["real_time_factor"]:.1f}x real time, {lg["simulated_s"]:.1f} s in '
                  f'{lg["wall_s"]:.2f} s, final state {lg["final_state"]}')
        results['lockstep'] = phase_lockstep(domain_id)
        for name, m in results['lockstep'].items():
            if 'error' in m:
                _line(name, f'failed: {m["error"]}')
                continue
            final = m['final_state'] or 'n/a (no supervisor)'
            _line(name, f'{m["real_time_factor"]:.1f}x real time, wall {m["wall_time_s"]:.2f} s, '
                  f'{m["samples"]} samples, final state {final}')

    floor = {}
    if not args.skip_floor:
        print(f"\n[5] the floor: hollow nodes with the graph's message pattern and no work, "
              f'{cross:g} s each (bench_middleware.py)')
        for name in ('graph', 'graph lockstep'):
            r = floor[name] = hollow_phase(name, cross, domain_id)
            text = f'CPU {r["cpu_pct"]:.1f} % of one core, round trip p50 / p99 ' \
                f'{r["latency_p50_us"]:.0f} / {r["latency_p99_us"]:.0f} us'
            if 'x_real_time' in r:
                text += f', {r["x_real_time"]:.1f}x real time'
            else:
                text += f', period p99 {r["period_p99_ms"]:.3f} ms, ' \
                    f'> 1.5 ms {r["missed_pct"]:.2f} %'
            _line(f'hollow {name}', text)

    print('\nsummary (one process unless stated; targets beside the measured values; the '
          'floor of [5] under the table)')
    _row('figure', 'measured', 'target', 'verdict')
    print(f'|{"-" * 48}|{"-" * 26}|{"-" * 24}|{"-" * 9}|')
    limit = 1.1 * bare['period']['p99']
    _row('bare sleep loop period p99', f'{bare["period"]["p99"]:.3f} ms', 'baseline', None)
    _row('controller period p99', f'{g["ctl_period"]["p99"]:.3f} ms',
         f'<= {limit:.3f} ms (1.1x)', g['ctl_period']['p99'] <= limit)
    missed = _pct(g['missed'], g['updates'])
    _row('missed periods (> 1.5 ms)', f'{g["missed"]} = {missed:.3f} %', '<= 0.1 %',
         missed <= 0.1)
    _row('CPU of the process', f'{g["cpu_pct"]:.1f} % of one core', '<= 30 %',
         g['cpu_pct'] <= 30.0)
    _row('latency js -> mv p50', f'{g["latency"]["p50"]:.0f} us', '<= 150 us',
         g['latency']['p50'] <= 150.0)
    _row('latency js -> mv p99', f'{g["latency"]["p99"]:.0f} us', '<= 500 us',
         g['latency']['p99'] <= 500.0)
    _row('  js stamp -> controller update p50 / p99',
         f'{g["latency_update"]["p50"]:.0f} / {g["latency_update"]["p99"]:.0f} us', '-', None)
    _row('  without the probe: CPU', f'{q["cpu_pct"]:.1f} % of one core', '<= 30 %',
         q['cpu_pct'] <= 30.0)
    missed_q = _pct(q['ctl_stats']['overruns'], q['ctl_stats']['updates'])
    _row('  without the probe: overruns (> 1.5 ms)', f'{missed_q:.3f} %', '<= 0.1 %',
         missed_q <= 0.1)
    for kind in kinds:
        r = results.get(f'cross_{kind}')
        if r is None:
            _row(f'across processes ({kind})', 'failed', '-', None)
            continue
        _row(f'across ({kind}): latency p50 / p99',
             f'{r["latency"]["p50"]:.0f} / {r["latency"]["p99"]:.0f} us', '-', None)
        _row(f'across ({kind}): stamp->update p50 / p99',
             f'{r["latency_update"]["p50"]:.0f} / {r["latency_update"]["p99"]:.0f} us', '-',
             None)
        _row(f'across ({kind}): period p99, missed',
             f'{r["ctl_period"]["p99"]:.3f} ms, {_pct(r["missed"], r["updates"]):.2f} %', '-',
             None)
        _row(f'across ({kind}): CPU here / controller',
             f'{r["cpu_pct"]:.1f} / {r["child_cpu_pct"]:.1f} %', '-', None)
    lg = results.get('lockstep_graph')
    if lg is not None:
        if 'error' in lg:
            _row('lockstep graph alone', 'failed', '>= 10x', False)
        else:
            _row('lockstep graph alone (launch)', f'{lg["real_time_factor"]:.1f}x', '>= 10x',
                 lg['real_time_factor'] >= 10.0)
    for name, m in results.get('lockstep', {}).items():
        if 'error' in m:
            _row(f'lockstep {name}', 'failed', '>= 10x', False)
        else:
            _row(f'lockstep {name}', f'{m["real_time_factor"]:.1f}x', '>= 10x',
                 m['real_time_factor'] >= 10.0)
    if floor:
        rt, ls = floor['graph'], floor['graph lockstep']
        print(f'floor (hollow graph, no work): CPU {rt["cpu_pct"]:.1f} %, period p99 '
              f'{rt["period_p99_ms"]:.3f} ms, > 1.5 ms {rt["missed_pct"]:.2f} %, '
              f'round trip p50 / p99 {rt["latency_p50_us"]:.0f} / {rt["latency_p99_us"]:.0f} us; '
              f'lockstep {ls["x_real_time"]:.1f}x')
    return 0


if __name__ == '__main__':
    try:
        sys.exit(main())
    except (KeyboardInterrupt, Stop) as err:
        print(f'bench_graph: stopped ({type(err).__name__} {err})', file=sys.stderr)
        sys.exit(130)
