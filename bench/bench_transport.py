# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Fast DDS transport configurations: latency and CPU against robustness to a killed peer.

Run: ``python bench/bench_transport.py [--quick] [--cycles N] [--configs NAME ...]``
after ``source scripts/env.sh``. Prints figures and a table; asserts nothing.
Every configuration runs in a worker process of its own (Fast DDS loads an XML
profile once per process), in a ROS domain of its own, with discovery on
localhost. The worker starts ``plant_sim``, ``controller`` and ``supervisor``
as three processes the way ``ros2 run`` does (``scripts/ros2 run``, real time,
no lockstep) and watches them from outside with the probe of
``graph_probe.py``:

1. latency and CPU at 1 kHz: ``--window`` s of the idle graph (DISENGAGED,
   the controller holding home); joint_states -> motor_voltage at the probe
   (arrival to arrival), joint_states stamp -> controller update (both on the
   system clock), the controller's period, the CPU of the three processes;
2. robustness: ``--cycles`` times, SIGKILL the plant at a random moment, leave
   it dead ``--down`` s, start it again; the controller's watchdog keeps
   publishing while the plant is gone, so any gap in its output is a stall.
   Per cycle: the longest gap between two controller_state stamps (the
   controller's own silence) and between two arrivals at the probe, the plant's
   start-up time, and the time from the new plant's first sample to the
   controller's first answer (the first update stamped after that sample less
   than 1.5 ms after the previous one: the 5 ms watchdog never updates that
   soon, so it is an update on a sample). No answer within
   ``--answer-timeout`` s, or a controller that stops publishing, is a hang;
3. shutdown: SIGTERM to the controller, the supervisor and the plant, one after
   the other; the time to exit, the exit code, and whether the controller's
   last motor_voltage was 0 V. A process still there after ``--term-timeout``
   s is killed and reported as hung.

Configurations (``--configs``):

* ``shm``: ``FASTDDS_BUILTIN_TRANSPORTS=DEFAULT``; what rmw_fastrtps does under
  ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``: its own shared-memory and UDPv4
  transports, user data over shared memory;
* ``udp-env``: ``FASTDDS_BUILTIN_TRANSPORTS=UDPv4`` alone (an empty profile
  variable keeps ``scripts/env.sh`` from adding the profile);
* ``udp-profile``: ``FASTDDS_BUILTIN_TRANSPORTS=UDPv4`` and
  ``FASTRTPS_DEFAULT_PROFILES_FILE=config/fastdds_udp.xml``, which gives every
  participant a UDPv4 default unicast locator (what ``scripts/env.sh`` sets
  when the user chose nothing).

The table also shows how many Fast DDS shared-memory ports
(``/dev/shm/fastrtps_port*``) the controller process maps: the evidence of
which transport carried the data. The run ends by itself: every wait has a
limit, and a worker that overruns its budget is stopped (SIGTERM, then
SIGKILL of its process group, children included).
"""

import argparse
import json
import math
import os
from pathlib import Path
import random
import shlex
import signal
import subprocess
import sys
import tempfile
import time

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))   # the source tree's package, as the other benchmarks

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

from clutch_actuator.nodes.common import (  # noqa: E402
    make_executor, spin_until_complete, stop_future_on_signals)
from clutch_actuator_interfaces.msg import EngagementCommand  # noqa: E402
from graph_probe import (find_process, GraphProbe, own_cpu_seconds, pair_latencies,  # noqa: E402
                         ProcessCpu, summary, update_latencies)
import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.signals import SignalHandlerOptions  # noqa: E402
from rclpy.task import Future  # noqa: E402

PARAMS_FILE = ROOT / 'config' / 'clutch_actuator.yaml'
PROFILE = ROOT / 'config' / 'fastdds_udp.xml'
NAMESPACE = '/clutch'
NODES = ('plant_sim', 'controller', 'supervisor')
TRANSPORT_VARS = ('FASTDDS_BUILTIN_TRANSPORTS', 'FASTRTPS_DEFAULT_PROFILES_FILE',
                  'FASTDDS_DEFAULT_PROFILES_FILE')
CONFIGS = {
    'shm': ('rmw default under LOCALHOST: SHM + UDPv4, data over SHM',
            {'FASTDDS_BUILTIN_TRANSPORTS': 'DEFAULT'}),
    'udp-env': ('FASTDDS_BUILTIN_TRANSPORTS=UDPv4 alone',
                {'FASTDDS_BUILTIN_TRANSPORTS': 'UDPv4', 'FASTRTPS_DEFAULT_PROFILES_FILE': ''}),
    'udp-profile': ('UDPv4 + config/fastdds_udp.xml (scripts/env.sh default)',
                    {'FASTDDS_BUILTIN_TRANSPORTS': 'UDPv4',
                     'FASTRTPS_DEFAULT_PROFILES_FILE': str(PROFILE)}),
}
SILENCE_S = 0.1
LONG_S = 0.5                     # Fast DDS's shared-memory port check gives up after 1 s
ANSWER_GAP_NS = 1_500_000        # two updates closer than this: the second is on a sample
MOTOR_OFF = 0.0


class Stop(Exception):
    """SIGTERM, SIGINT or SIGHUP arrived: unwind so that every finally block runs."""


_STOP = Future()


def _check_stop():
    if _STOP.done():
        raise Stop(_STOP.result())


def _log(text):
    print(f'[{time.strftime("%H:%M:%S")}] {text}', file=sys.stderr, flush=True)


# --- the worker: one configuration ----------------------------------------------

class Child:
    """One node process started as ``scripts/ros2 run clutch_actuator <exe>`` does."""

    def __init__(self, exe, env):
        """
        Start the process; its output goes to a temporary file.

        :param exe: executable name (plant_sim, controller, supervisor)
        :param env: environment of the process
        """
        self.exe = exe
        self.log = tempfile.TemporaryFile(mode='w+')
        cmd = [str(ROOT / 'scripts' / 'ros2'), 'run', 'clutch_actuator', exe, '--ros-args',
               '--params-file', str(PARAMS_FILE), '-r', f'__ns:={NAMESPACE}']
        self.started = time.perf_counter_ns()
        self.proc = subprocess.Popen(cmd, cwd=str(ROOT), env=env, stdout=self.log,
                                     stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
        self.cpu = ProcessCpu(self.proc.pid)

    def alive(self):
        """Return True while the process runs."""
        return self.proc.poll() is None

    def kill(self):
        """SIGKILL the process and reap it."""
        if self.alive():
            self.proc.kill()
        self.proc.wait(timeout=10.0)

    def terminate(self, timeout):
        """
        Send SIGTERM; return (seconds to exit, exit code, hung).

        :param timeout: SIGKILL after this many seconds [s]
        """
        if not self.alive():
            return 0.0, self.proc.returncode, False
        t0 = time.perf_counter()
        self.proc.send_signal(signal.SIGTERM)
        try:
            code = self.proc.wait(timeout=timeout)
            return time.perf_counter() - t0, code, False
        except subprocess.TimeoutExpired:
            self.proc.kill()
            code = self.proc.wait(timeout=10.0)
            return time.perf_counter() - t0, code, True

    def tail(self, lines=8):
        """Return the last lines of the process's output."""
        self.log.seek(0)
        return self.log.read().splitlines()[-lines:]

    def shm_ports(self):
        """Return how many Fast DDS shared-memory ports the node's process maps."""
        pid = find_process(self.proc.pid, f'clutch_actuator/{self.exe}') or self.proc.pid
        try:
            with open(f'/proc/{pid}/maps') as f:
                names = {line.split()[-1] for line in f if '/dev/shm/fastrtps_port' in line}
        except OSError:
            return -1
        return len(names)


def run_witness(threshold_s=0.05):
    """
    Sleep 1 ms in a loop; print ``start_ns end_ns`` (system clock) of every longer gap.

    The machine's own stalls, seen by a process that does nothing else: a
    silence of the graph that the witness shared was the machine, not the
    middleware. Ends when its parent is gone.

    :param threshold_s: gaps longer than this are printed [s]
    """
    parent = os.getppid()
    limit = int(threshold_s * 1e9)
    last = time.time_ns()
    count = 0
    while True:
        time.sleep(0.001)
        now = time.time_ns()
        if now - last > limit:
            print(f'{last} {now}', flush=True)
        last = now
        count += 1
        if count % 1000 == 0 and os.getppid() != parent:
            return


class Witness:
    """A :func:`run_witness` process and the stalls it reported."""

    def __init__(self):
        """Start the witness process."""
        self.out = tempfile.TemporaryFile(mode='w+')
        self.proc = subprocess.Popen([sys.executable, str(Path(__file__).resolve()), '--witness'],
                                     stdout=self.out, stdin=subprocess.DEVNULL)

    def stalls(self):
        """Return the (start_ns, end_ns) stalls reported so far."""
        self.out.seek(0)
        return [tuple(int(x) for x in line.split()) for line in self.out.read().splitlines()
                if len(line.split()) == 2]

    def stop(self):
        """End the witness process."""
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait(timeout=10.0)


def silences(times_ns, limit_s, start=None):
    """
    Return the gaps longer than ``limit_s`` in a series of times as (start_ns, end_ns).

    :param times_ns: times [ns], any order
    :param limit_s: shortest gap reported [s]
    :param start: ignore times before this [ns]
    """
    a = np.sort(np.asarray(times_ns, dtype=np.int64))
    if start is not None:
        a = a[a >= start]
    if a.size < 2:
        return []
    gaps = np.flatnonzero(np.diff(a) > limit_s * 1e9)
    return [(int(a[i]), int(a[i + 1])) for i in gaps]


def machine_explains(silence, stalls):
    """
    Return True if the witness stalled for at least half of ``silence`` during it.

    :param silence: (start_ns, end_ns)
    :param stalls: the witness's (start_ns, end_ns) stalls
    """
    a, b = silence
    shared = sum(max(0, min(b, d) - max(a, c)) for c, d in stalls)
    return shared >= 0.5 * (b - a)


def _spin_for(executor, context, seconds):
    spin_until_complete(executor, context, _STOP, timeout_sec=seconds)
    _check_stop()


def _spin_until(executor, context, condition, timeout, step=0.02):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        _spin_for(executor, context, step)
    return condition()


class TransportProbe(GraphProbe):
    """The graph probe, which also keeps the last motor_voltage value."""

    def __init__(self, **kwargs):
        """
        Create the probe.

        :param kwargs: passed to :class:`GraphProbe`
        """
        self.last_voltage = None
        super().__init__(**kwargs)

    def _on_voltage(self, msg):
        super()._on_voltage(msg)
        self.last_voltage = msg.data


class AnswerFinder:
    """Find the controller's first update on a sample stamped at or after a given time."""

    def __init__(self, probe, after_stamp):
        """
        Start looking.

        :param probe: :class:`GraphProbe` recording controller_state stamps
        :param after_stamp: the new plant's first sample stamp [ns]
        """
        self.probe = probe
        self.after = after_stamp
        self.index = 1
        self.found = None

    def __call__(self):
        """Return the stamp of the answer [ns], or None while there is none."""
        stamps = self.probe.cs_stamp
        while self.found is None and self.index < len(stamps):
            now, before = stamps[self.index], stamps[self.index - 1]
            if now >= self.after and 0 <= now - before < ANSWER_GAP_NS:
                self.found = now
            self.index += 1
        return self.found


def _max_gap(values, start=None):
    a = np.asarray(values, dtype=np.int64)
    if start is not None:
        a = a[a >= start]
    if a.size < 2:
        return math.inf
    return float(np.diff(np.sort(a)).max()) * 1e-9


def measure_latency(executor, context, probe, children, window):
    """
    Record ``window`` s of the idle graph; return latency and CPU figures.

    :param executor: executor of the probe
    :param context: its context
    :param probe: :class:`GraphProbe`
    :param children: dict name -> :class:`Child`
    :param window: measured wall time [s]
    """
    probe.clear()
    probe.recording = True
    cpu0 = {name: c.cpu.seconds() for name, c in children.items()}
    own0, wall0 = own_cpu_seconds(), time.perf_counter()
    _spin_for(executor, context, window)
    probe.recording = False
    wall = time.perf_counter() - wall0
    cpu = {name: 100.0 * (c.cpu.seconds() - cpu0[name]) / wall for name, c in children.items()}
    recv_lat, _, unanswered, _ = pair_latencies(probe.js_recv, probe.js_stamp, probe.mv_recv,
                                                probe.mv_wall)
    periods = np.asarray(probe.cs_period, dtype=float)
    return {'wall': wall, 'js_rate': len(probe.js_recv) / wall,
            'latency': summary(recv_lat, 1e-3),
            'update': summary(update_latencies(probe.js_stamp, probe.cs_stamp), 1e-3),
            'unanswered': unanswered,
            'ctl_period_p99_ms': summary(periods, 1e3)['p99'],
            'missed_pct': 100.0 * float(np.mean(periods > 1.5e-3)) if periods.size else math.nan,
            'cpu': cpu, 'cpu_graph': sum(cpu.values()),
            'cpu_probe': 100.0 * (own_cpu_seconds() - own0) / wall}


def kill_cycle(executor, context, probe, children, env, args, rng):
    """
    Kill the plant, restart it, wait for the controller's answer; return the cycle's figures.

    :param executor: executor of the probe
    :param context: its context
    :param probe: :class:`GraphProbe`
    :param children: dict name -> :class:`Child`; the plant entry is replaced
    :param env: environment of the node processes
    :param args: parsed options
    :param rng: random.Random for the moment of the kill
    """
    controller = children['controller']
    probe.clear()
    probe.recording = True
    _spin_for(executor, context, rng.uniform(0.2, 0.8))
    kill_wall = time.time_ns()
    children['plant_sim'].kill()
    _spin_for(executor, context, args.down)
    restart_wall = time.time_ns()
    restart = time.perf_counter()
    children['plant_sim'] = plant = Child('plant_sim', env)
    out = {'hang': '', 'plant_up_s': math.nan, 'answer_ms': math.nan}

    def new_sample():
        return any(s >= restart_wall for s in probe.js_stamp[-50:])

    if not _spin_until(executor, context, lambda: new_sample() or not plant.alive(),
                       args.start_timeout):
        out['hang'] = f'plant_sim sent nothing within {args.start_timeout:g} s'
    elif not plant.alive():
        out['hang'] = f'plant_sim exited with {plant.proc.returncode}'
    else:
        out['plant_up_s'] = time.perf_counter() - restart
        first = min(s for s in probe.js_stamp if s >= restart_wall)
        finder = AnswerFinder(probe, first)
        _spin_until(executor, context, lambda: finder() is not None or not controller.alive(),
                    args.answer_timeout)
        answer = finder()
        if answer is not None:
            out['answer_ms'] = (answer - first) * 1e-6
        elif not controller.alive():
            out['hang'] = f'controller exited with {controller.proc.returncode}'
        else:
            out['hang'] = f'no answer within {args.answer_timeout:g} s'

    _spin_for(executor, context, args.after)
    probe.recording = False
    out['ctl_gap_s'] = _max_gap(probe.cs_stamp, kill_wall)
    out['arrival_gap_s'] = _max_gap(probe.mv_wall, kill_wall)
    out['ctl_silences'] = silences(probe.cs_stamp, SILENCE_S, kill_wall)
    out['arrival_silences'] = silences(probe.mv_wall, SILENCE_S, kill_wall)
    if not out['hang'] and _max_gap(probe.cs_stamp[-20:]) == math.inf:
        out['hang'] = 'controller silent at the end of the cycle'
    if probe.state == 6:                    # FAULT (stale sensors while the plant was gone)
        probe.send(EngagementCommand.RESET)
    return out


def run_worker(name, args):
    """
    Measure one configuration in this process; return its figures as a dict.

    :param name: key of :data:`CONFIGS`
    :param args: parsed options
    """
    env = {k: v for k, v in os.environ.items() if k not in TRANSPORT_VARS}
    env.update(CONFIGS[name][1])
    env.update(PYTHONUNBUFFERED='1', ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    for key in TRANSPORT_VARS:              # the probe uses the configuration too
        os.environ.pop(key, None)
    os.environ.update(CONFIGS[name][1])
    rng = random.Random(args.seed)
    context = Context()
    rclpy.init(context=context, domain_id=int(env['ROS_DOMAIN_ID']),
               signal_handler_options=SignalHandlerOptions.NO)
    children, executor, probe, witness = {}, None, None, Witness()
    result = {'config': name, 'cycles': []}
    try:
        probe = TransportProbe(namespace=NAMESPACE, context=context)
        executor = make_executor(context)
        executor.add_node(probe)
        for exe in NODES:
            children[exe] = Child(exe, env)

        def ready():
            dead = [n for n, c in children.items() if not c.alive()]
            if dead:
                raise RuntimeError(f'{dead[0]} exited: ' + ' | '.join(children[dead[0]].tail()))
            return probe.seen['controller_state'] > 0 and probe.seen['joint_states'] > 0 \
                and probe.supervisor_matched()
        if not _spin_until(executor, context, ready, args.start_timeout):
            raise RuntimeError(f'the graph did not come up within {args.start_timeout:g} s')
        _spin_for(executor, context, args.warmup)
        result['shm_ports'] = {n: c.shm_ports() for n, c in children.items()}
        _log(f'{name}: up; SHM ports mapped {result["shm_ports"]}; '
             f'measuring {args.window:g} s')
        result['latency'] = measure_latency(executor, context, probe, children, args.window)
        for i in range(args.cycles):
            cycle = kill_cycle(executor, context, probe, children, env, args, rng)
            result['cycles'].append(cycle)
            _log(f'{name}: kill {i + 1}/{args.cycles}: plant up {cycle["plant_up_s"]:.2f} s, '
                 f'answer {cycle["answer_ms"]:.1f} ms, controller gap '
                 f'{cycle["ctl_gap_s"] * 1e3:.0f} ms, at the probe '
                 f'{cycle["arrival_gap_s"] * 1e3:.0f} ms {cycle["hang"]}')
            if cycle['hang']:
                break
            _spin_for(executor, context, args.settle)
        result['shm_ports_end'] = {n: c.shm_ports() for n, c in children.items()}
        probe.clear()
        probe.recording = True
        shutdown = {}
        for exe in ('controller', 'supervisor', 'plant_sim'):
            seconds, code, hung = children[exe].terminate(args.term_timeout)
            _spin_for(executor, context, 0.2)
            shutdown[exe] = {'s': seconds, 'code': code, 'hung': hung}
            if exe == 'controller':
                shutdown[exe]['last_v'] = probe.last_voltage
        result['shutdown'] = shutdown
        stalls = witness.stalls()
        result['witness_stalls'] = len(stalls)
        for cycle in result['cycles']:
            for key in ('ctl_silences', 'arrival_silences'):
                cycle[key] = [(a, b, machine_explains((a, b), stalls)) for a, b in cycle[key]]
        return result
    finally:
        witness.stop()
        for child in children.values():
            if child.alive():
                child.kill()
        if executor is not None:
            executor.shutdown()
        if probe is not None:
            probe.destroy_node()
        rclpy.try_shutdown(context=context)


# --- the parent: one worker per configuration, and the table ---------------------

def _budget(args):
    return 3 * args.start_timeout + args.window + args.warmup + 2 * args.term_timeout * 3 + \
        args.cycles * (1.0 + args.down + args.start_timeout + args.answer_timeout +
                       args.after + args.settle) + 30.0


def run_parent(args):
    """Run one worker per configuration and round; print the table; return the results."""
    names = args.configs
    base = args.domain_id
    if base is None:
        base = random.Random().randrange(150, 231 - len(names) * args.rounds)
    results = []
    budget = _budget(args)
    for r in range(args.rounds):
        for i, name in enumerate(names):
            domain = base + r * len(names) + i
            env = dict(os.environ, ROS_DOMAIN_ID=str(domain), PYTHONUNBUFFERED='1')
            cmd = [sys.executable, str(Path(__file__).resolve()), '--worker', name,
                   '--options', json.dumps(vars(args))]
            _log(f'{name}: worker in ROS domain {domain}, budget {budget:.0f} s')
            out = tempfile.TemporaryFile(mode='w+')
            proc = subprocess.Popen(cmd, env=env, stdout=out, stdin=subprocess.DEVNULL,
                                    start_new_session=True)
            try:
                deadline = time.monotonic() + budget
                while proc.poll() is None and time.monotonic() < deadline and not _STOP.done():
                    time.sleep(0.2)
                if proc.poll() is None:
                    why = 'stopped' if _STOP.done() else f'over its budget of {budget:.0f} s'
                    _log(f'{name}: worker {why}; SIGTERM')
                    proc.send_signal(signal.SIGTERM)
                    try:
                        proc.wait(timeout=30.0)
                    except subprocess.TimeoutExpired:
                        os.killpg(proc.pid, signal.SIGKILL)
                        proc.wait(timeout=10.0)
            finally:
                if proc.poll() is None:
                    os.killpg(proc.pid, signal.SIGKILL)
                    proc.wait(timeout=10.0)
                try:                      # children left behind by a killed worker
                    os.killpg(proc.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
            out.seek(0)
            lines = [line for line in out.read().splitlines() if line.startswith('RESULT ')]
            if lines:
                results.append(json.loads(lines[-1][len('RESULT '):]))
            else:
                results.append({'config': name, 'error': f'worker exited {proc.returncode} '
                                                         'without a result'})
            if _STOP.done():
                return results
    return results


def _fmt(value, spec, missing='-'):
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return missing
    return format(value, spec)


def _silence_counts(cycles, key):
    """Return (cycles with a silence, those with one the witness did not share, longest [s])."""
    any_, unexplained, longest = 0, 0, 0.0
    for c in cycles:
        found = c[key]
        any_ += bool(found)
        alone = [(b - a) * 1e-9 for a, b, machine in found if not machine]
        unexplained += bool(alone)
        longest = max([longest] + alone)
    return any_, unexplained, longest


def _long_alone(cycles, limit_s=LONG_S):
    """Return how many cycles had a silence >= ``limit_s`` (controller or probe) alone."""
    return sum(any((b - a) * 1e-9 >= limit_s and not machine
                   for key in ('ctl_silences', 'arrival_silences') for a, b, machine in c[key])
               for c in cycles)


def print_table(results, args):
    """Print the per-configuration tables."""
    print(f'\nbench_transport: {args.cycles} kill/restart cycles of plant_sim per configuration '
          f'(down {args.down:g} s), latency window {args.window:g} s, '
          f'{os.cpu_count()} cores, load {" ".join(f"{x:.2f}" for x in os.getloadavg())}')
    print('\n1. latency and CPU, three processes at 1 kHz (idle graph, probe outside)\n')
    header = ('| config | SHM ports mapped by the controller | js -> mv p50 / p99 us | '
              'js stamp -> update p50 / p99 us | controller period p99 ms, > 1.5 ms | '
              'CPU % of a core: graph (plant / controller / supervisor) |')
    print(header)
    print('|' + '---|' * header.count(' | ') + '---|')
    for r in results:
        if 'error' in r:
            print(f'| {r["config"]} | error: {r["error"]} |')
            continue
        lat, cpu = r['latency'], r['latency']['cpu']
        print(f'| {r["config"]} | {r["shm_ports"].get("controller")} (after the kills '
              f'{r.get("shm_ports_end", {}).get("controller")}) '
              f'| {_fmt(lat["latency"]["p50"], ".0f")} / {_fmt(lat["latency"]["p99"], ".0f")} '
              f'| {_fmt(lat["update"]["p50"], ".0f")} / {_fmt(lat["update"]["p99"], ".0f")} '
              f'| {_fmt(lat["ctl_period_p99_ms"], ".2f")}, {_fmt(lat["missed_pct"], ".2f")} % '
              f'| {lat["cpu_graph"]:.0f} ({cpu.get("plant_sim", 0):.0f} / '
              f'{cpu.get("controller", 0):.0f} / {cpu.get("supervisor", 0):.0f}) |')
    print(f'\n2. robustness: SIGKILL of plant_sim, restart; a silence is a gap > '
          f'{SILENCE_S * 1e3:.0f} ms between two controller_state stamps (the controller) or '
          'two motor_voltage arrivals (the probe); "alone": the witness process saw no '
          'stall of the machine over at least half of it\n')
    header = ('| config | kills | hangs | cycles with a controller silence (alone) | '
              'with a probe silence (alone) | with one >= 0.5 s alone | '
              'longest silence alone ms | plant up s p50 / max | '
              'answer ms p50 / max, > 100 ms | witness stalls |')
    print(header)
    print('|' + '---|' * header.count(' | ') + '---|')
    for r in results:
        if 'error' in r:
            continue
        cycles = r['cycles']
        ctl = _silence_counts(cycles, 'ctl_silences')
        arr = _silence_counts(cycles, 'arrival_silences')
        up = [c['plant_up_s'] for c in cycles if math.isfinite(c['plant_up_s'])]
        ans = [c['answer_ms'] for c in cycles if math.isfinite(c['answer_ms'])]
        print(f'| {r["config"]} | {len(cycles)} | {sum(bool(c["hang"]) for c in cycles)} '
              f'| {ctl[0]} ({ctl[1]}) | {arr[0]} ({arr[1]}) | {_long_alone(cycles)} '
              f'| {max(ctl[2], arr[2]) * 1e3:.0f} '
              f'| {_fmt(float(np.median(up)) if up else None, ".2f")} / '
              f'{_fmt(max(up) if up else None, ".2f")} '
              f'| {_fmt(float(np.median(ans)) if ans else None, ".1f")} / '
              f'{_fmt(max(ans) if ans else None, ".1f")}, {sum(a > 100.0 for a in ans)} '
              f'| {r.get("witness_stalls", "-")} |')
    print('\n3. SIGTERM, one process after the other\n')
    header = '| config | controller s (code) | supervisor s (code) | plant_sim s (code) | ' \
        "controller's last motor_voltage |"
    print(header)
    print('|' + '---|' * header.count(' | ') + '---|')
    for r in results:
        sd = r.get('shutdown')
        if not sd:
            continue
        cells = ' | '.join(f'{sd[n]["s"]:.2f} ({sd[n]["code"]}{", hung" if sd[n]["hung"] else ""})'
                           for n in ('controller', 'supervisor', 'plant_sim'))
        last_v = sd['controller'].get('last_v')
        print(f'| {r["config"]} | {cells} | {_fmt(last_v, ".1f", "none")} V |')
    print()
    for r in results:
        for c in r.get('cycles', []):
            if c['hang']:
                print(f'{r["config"]}: hang: {c["hang"]}')
        for key, who in (('ctl_silences', 'controller'), ('arrival_silences', 'probe')):
            found = [f'{(b - a) * 1e-6:.0f}{"" if machine else " alone"}'
                     for c in r.get('cycles', []) for a, b, machine in c[key]]
            if found:
                print(f'{r["config"]}: {who} silences (ms): {", ".join(found)}')
    print('\nconfigurations:')
    for name in dict.fromkeys(r['config'] for r in results):
        env = ' '.join(f'{k}={shlex.quote(v)}' for k, v in CONFIGS[name][1].items())
        print(f'  {name:<12} {CONFIGS[name][0]}: {env}')


def main(argv=None):
    """Parse the options; run the parent or, with ``--worker``, one configuration."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--configs', nargs='+', choices=list(CONFIGS), default=list(CONFIGS),
                        help='configurations to measure, in this order (default: all)')
    parser.add_argument('--cycles', type=int, default=20, help='plant kills per configuration')
    parser.add_argument('--rounds', type=int, default=1,
                        help='run the configurations this many times, interleaved')
    parser.add_argument('--quick', action='store_true',
                        help='smoke run: 3 kills and a 3 s latency window')
    parser.add_argument('--window', type=float, default=15.0, help='latency window [s]')
    parser.add_argument('--warmup', type=float, default=2.0, help='spin before measuring [s]')
    parser.add_argument('--down', type=float, default=0.5, help='time the plant stays dead [s]')
    parser.add_argument('--after', type=float, default=1.0,
                        help='time watched after the controller answered [s]')
    parser.add_argument('--settle', type=float, default=0.5, help='pause between cycles [s]')
    parser.add_argument('--start-timeout', type=float, default=60.0,
                        help='limit for a process to come up [s]')
    parser.add_argument('--answer-timeout', type=float, default=10.0,
                        help='limit for the controller to answer the new plant [s]')
    parser.add_argument('--term-timeout', type=float, default=10.0,
                        help='SIGKILL a process this long after SIGTERM [s]')
    parser.add_argument('--seed', type=int, default=1, help='seed of the kill moments')
    parser.add_argument('--domain-id', type=int, default=None,
                        help='ROS domain of the first worker; the next ones count up '
                             '(default: random in 150-230)')
    parser.add_argument('--worker', choices=list(CONFIGS), help=argparse.SUPPRESS)
    parser.add_argument('--witness', action='store_true', help=argparse.SUPPRESS)
    parser.add_argument('--options', help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.witness:
        run_witness()
        return 0
    if args.options:
        args = argparse.Namespace(**{**json.loads(args.options), 'worker': args.worker})
    elif args.quick:
        args.cycles, args.window = min(args.cycles, 3), 3.0
    if args.cycles < 0 or args.rounds < 1:
        parser.error('--cycles must be >= 0 and --rounds >= 1')
    global _STOP
    _STOP, _ = stop_future_on_signals((signal.SIGINT, signal.SIGTERM, signal.SIGHUP))
    if args.worker:
        result = run_worker(args.worker, args)
        print('RESULT ' + json.dumps(result), flush=True)
        return 0
    print(f'command: {" ".join(shlex.quote(a) for a in [sys.executable] + sys.argv)}')
    results = run_parent(args)
    print_table(results, args)
    return 130 if _STOP.done() else 0


if __name__ == '__main__':
    try:
        sys.exit(main())
    except Stop as err:
        print(f'bench_transport: stopped ({err})', file=sys.stderr)
        sys.exit(130)
