# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Helpers of ``bench_graph.py``: a probe node, the statistics and CPU accounting.

* :class:`GraphProbe` subscribes, best effort, to ``joint_states``,
  ``motor_voltage`` and ``controller_state`` of the graph (plus
  ``engagement_status`` and ``/rosout``) and keeps each arrival's
  ``time.perf_counter_ns()``; it also sends EngagementCommands and cycles
  LAUNCH / DISENGAGE (:class:`EngagementCycler`).
* :func:`pair_latencies` turns the arrival times into joint_states ->
  motor_voltage latencies.
* :func:`summary` gives p50 / p99 / max of a series.
* :func:`bare_sleep_loop` is the baseline: ``time.sleep(0.001)`` in a loop.
* :class:`ProcessCpu` reads user + system CPU time of a process tree from
  ``/proc``; :func:`own_cpu_seconds` that of this process.

Nothing here asserts on timing; the caller prints.
"""

import math
import os
import time

from clutch_actuator.nodes.common import COMMAND_QOS, MONITOR_QOS, STATUS_QOS
from clutch_actuator_interfaces.msg import ControllerState, EngagementCommand, EngagementStatus
import numpy as np
from rcl_interfaces.msg import Log
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

# Best effort like the graph's 1 kHz publishers (a reliable subscription would
# not match them), deep enough that the probe itself drops nothing.
PROBE_QOS = MONITOR_QOS

# /rosout is published reliable and transient-local; a volatile reader matches it.
ROSOUT_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE,
                        history=HistoryPolicy.KEEP_LAST, depth=100,
                        durability=DurabilityPolicy.VOLATILE)

STATE_NAMES = {0: 'DISENGAGED', 1: 'APPROACH', 2: 'SLIPPING', 3: 'ENGAGED', 4: 'RELEASING',
               5: 'HOLDING', 6: 'FAULT'}


class GraphProbe(Node):
    """Record when the graph's control-rate messages arrive; send engagement commands."""

    def __init__(self, namespace='/clutch', listen=True, **kwargs):
        """
        Create the probe's subscriptions and the command publisher.

        :param namespace: namespace of the graph
        :param listen: subscribe to the 1 kHz topics; False leaves only the
            command publisher and the status and /rosout subscriptions, to see
            what the probe itself costs
        :param kwargs: passed to ``rclpy.node.Node`` (context, ...)
        """
        super().__init__('bench_probe', namespace=namespace, **kwargs)
        self.recording = False
        self.state = None
        self.transitions = []       # (perf_counter_ns, state name, detail), always kept
        self.log_records = []       # (perf_counter_ns, level, logger name, message), >= WARN
        self.clear()
        self.cmd_pub = self.create_publisher(EngagementCommand, 'engagement_command',
                                             COMMAND_QOS)
        if listen:
            self.create_subscription(JointState, 'joint_states', self._on_joints, PROBE_QOS)
            self.create_subscription(Float64, 'motor_voltage', self._on_voltage, PROBE_QOS)
            self.create_subscription(ControllerState, 'controller_state', self._on_ctl,
                                     PROBE_QOS)
        self.create_subscription(EngagementStatus, 'engagement_status', self._on_status,
                                 STATUS_QOS)
        self.create_subscription(Log, '/rosout', self._on_log, ROSOUT_QOS)

    def clear(self):
        """Forget the recorded arrivals (the end of a warm-up)."""
        self.js_recv = []           # perf_counter_ns at arrival
        self.js_stamp = []          # header stamp [ns] (the plant's ROS clock, system time)
        self.js_wall = []           # time.time_ns() at arrival
        self.mv_recv = []           # perf_counter_ns at arrival
        self.mv_wall = []           # time.time_ns() at arrival (same clock as the stamps)
        self.cs_recv = []
        self.cs_period = []         # ControllerState.period [s]
        self.cs_stamp = []          # header stamp [ns]: the controller's clock at the update
        self.cs_state = []          # supervisor state when it arrived
        self.cs_saturated = 0
        self.cs_safe = 0            # 0 V safe outputs (stale or missing input): error is NaN
        self.seen = {'joint_states': 0, 'motor_voltage': 0, 'controller_state': 0}

    # --- callbacks: as little work as possible ------------------------------

    def _on_joints(self, msg):
        now = time.perf_counter_ns()
        wall = time.time_ns()
        self.seen['joint_states'] += 1
        if self.recording:
            self.js_recv.append(now)
            self.js_wall.append(wall)
            self.js_stamp.append(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)

    def _on_voltage(self, msg):
        now = time.perf_counter_ns()
        wall = time.time_ns()
        self.seen['motor_voltage'] += 1
        if self.recording:
            self.mv_recv.append(now)
            self.mv_wall.append(wall)

    def _on_ctl(self, msg):
        now = time.perf_counter_ns()
        self.seen['controller_state'] += 1
        if self.recording:
            self.cs_recv.append(now)
            self.cs_period.append(msg.period)
            self.cs_stamp.append(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)
            self.cs_state.append(self.state)
            self.cs_saturated += bool(msg.saturated)
            self.cs_safe += not math.isfinite(msg.error)

    def _on_status(self, msg):
        if msg.state != self.state:
            name = STATE_NAMES.get(msg.state, str(msg.state))
            self.transitions.append((time.perf_counter_ns(), name, msg.detail))
        self.state = msg.state

    def _on_log(self, msg):
        level = msg.level[0] if isinstance(msg.level, (bytes, bytearray)) else int(msg.level)
        if level >= Log.WARN:
            self.log_records.append((time.perf_counter_ns(), level, msg.name, msg.msg))

    # --- commands -----------------------------------------------------------

    def send(self, code):
        """
        Publish an EngagementCommand with a zero stamp (carried out at once).

        :param code: EngagementCommand.LAUNCH, DISENGAGE, HOLD or RESET
        """
        msg = EngagementCommand()
        msg.command = int(code)
        msg.target_torque = 0.0
        msg.engage_time = 0.0
        self.cmd_pub.publish(msg)

    def supervisor_matched(self):
        """Return True once a supervisor subscribes to the command topic."""
        return self.cmd_pub.get_subscription_count() > 0


class EngagementCycler:
    """
    Drive the supervisor through LAUNCH, ENGAGED, DISENGAGE, DISENGAGED, LAUNCH, ...

    The first LAUNCH goes out ``first_launch`` seconds after :meth:`start`;
    ENGAGED is held ``hold_engaged`` s, DISENGAGED ``rest`` s before the next
    LAUNCH. A latched FAULT (also one found at the start) is answered with
    RESET after ``rest`` s; DISENGAGED then follows the release.
    """

    def __init__(self, probe, first_launch=3.0, hold_engaged=3.0, rest=2.0):
        """
        Set up the cycle.

        :param probe: the :class:`GraphProbe` that sends the commands
        :param first_launch: delay of the first LAUNCH after :meth:`start` [s]
        :param hold_engaged: time to stay ENGAGED before DISENGAGE [s]
        :param rest: time to stay DISENGAGED (or in FAULT) before the next command [s]
        """
        self.probe = probe
        self.first_launch = first_launch
        self.hold_engaged = hold_engaged
        self.rest = rest
        self.sent = []              # (perf_counter_ns, command name)
        self._since = None          # (state, monotonic time it was first seen)
        self._start = None
        self._waiting = False       # a command is out and its effect not yet seen

    def start(self):
        """Start the schedule now."""
        self._start = time.monotonic()

    def poll(self):
        """Send the next command when it is due; call often from the spin loop."""
        if self._start is None:
            return
        now = time.monotonic()
        state = self.probe.state
        if self._since is None or self._since[0] != state:
            self._since = (state, now)
            self._waiting = False
        held = now - self._since[1]
        if self._waiting:
            return
        if state == 6:
            if held >= self.rest and now - self._start >= self.first_launch:
                self._send(EngagementCommand.RESET, 'RESET')
        elif not any(name == 'LAUNCH' for _, name in self.sent):
            if now - self._start >= self.first_launch and state in (0, None):
                self._send(EngagementCommand.LAUNCH, 'LAUNCH')
        elif state == 3 and held >= self.hold_engaged:
            self._send(EngagementCommand.DISENGAGE, 'DISENGAGE')
        elif state == 0 and held >= self.rest:
            self._send(EngagementCommand.LAUNCH, 'LAUNCH')

    def _send(self, code, name):
        self.probe.send(code)
        self.sent.append((time.perf_counter_ns(), name))
        self._waiting = True


def pair_latencies(js_recv, js_stamp, mv_recv, mv_wall):
    """
    Pair each joint_states arrival with the next motor_voltage arrival.

    A motor_voltage answers the newest joint_states that arrived before it, if
    no motor_voltage has answered that one yet. Returns the latencies measured
    in the probe (perf_counter, arrival to arrival), the latencies from the
    sample's stamp (taken by the plant just before publishing, system clock) to
    the motor_voltage arrival, the number of joint_states that no
    motor_voltage answered before the next one came, and the number of
    motor_voltages with no fresh joint_states before them (watchdog or timer
    updates).

    :param js_recv: perf_counter_ns of the joint_states arrivals, ascending
    :param js_stamp: header stamps of those joint_states [ns]
    :param mv_recv: perf_counter_ns of the motor_voltage arrivals, ascending
    :param mv_wall: time.time_ns() of those motor_voltage arrivals
    :return: (recv latencies [ns] array, stamp latencies [ns] array, unanswered, unsolicited)
    """
    recv_lat, stamp_lat = [], []
    unanswered = unsolicited = 0
    i = j = 0
    pending = None
    n_js, n_mv = len(js_recv), len(mv_recv)
    while j < n_mv:
        if i < n_js and js_recv[i] <= mv_recv[j]:
            if pending is not None:
                unanswered += 1
            pending = i
            i += 1
            continue
        if pending is None:
            unsolicited += 1
        else:
            recv_lat.append(mv_recv[j] - js_recv[pending])
            stamp_lat.append(mv_wall[j] - js_stamp[pending])
            pending = None
        j += 1
    return (np.asarray(recv_lat, dtype=np.int64), np.asarray(stamp_lat, dtype=np.int64),
            unanswered, unsolicited)


def update_latencies(js_stamp, cs_stamp):
    """
    Return, per joint_states sample, the time from its stamp to the first controller update.

    Both stamps are on the system clock (the plant's and the controller's ROS
    clock without sim time), so this holds across processes too, and it does
    not depend on where the probe's callback sits in the executor's queue.
    Each sample is paired with the first ControllerState stamped at or after
    it and before the next sample; updates with no new sample before them
    (watchdog or timer updates) are not paired.

    :param js_stamp: joint_states header stamps [ns], ascending
    :param cs_stamp: ControllerState header stamps [ns]
    :return: latencies [ns] as an array
    """
    js = np.asarray(js_stamp, dtype=np.int64)
    cs = np.sort(np.asarray(cs_stamp, dtype=np.int64))
    if js.size == 0 or cs.size == 0:
        return np.zeros(0, dtype=np.int64)
    first = np.searchsorted(cs, js, side='left')      # first update at or after each sample
    ok = first < cs.size
    nxt = np.append(js[1:], np.iinfo(np.int64).max)
    ok[ok] &= cs[first[ok]] < nxt[ok]
    return cs[first[ok]] - js[ok]


def summary(values, scale=1.0):
    """
    Return count, p50, p99 and max of a series, each multiplied by ``scale``.

    :param values: sequence of numbers
    :param scale: unit conversion, e.g. 1e-3 for ns to us
    :return: dict with n, p50, p99, max (NaN when empty)
    """
    a = np.asarray(values, dtype=float)
    if a.size == 0:
        return {'n': 0, 'p50': float('nan'), 'p99': float('nan'), 'max': float('nan')}
    p50, p99 = np.percentile(a, [50.0, 99.0])
    return {'n': int(a.size), 'p50': float(p50) * scale, 'p99': float(p99) * scale,
            'max': float(a.max()) * scale}


def bare_sleep_loop(duration, period=0.001, stop=None):
    """
    Run ``time.sleep(period)`` in a loop for ``duration`` s; return the periods in ns.

    :param duration: wall time to run [s]
    :param period: argument of time.sleep [s]
    :param stop: optional callable; the loop ends early once it returns True
        (checked every 1000 periods)
    """
    clock = time.perf_counter_ns
    end = clock() + int(duration * 1e9)
    stamps = [clock()]
    append = stamps.append
    while stamps[-1] < end:
        time.sleep(period)
        append(clock())
        if stop is not None and len(stamps) % 1000 == 0 and stop():
            break
    return np.diff(np.asarray(stamps, dtype=np.int64))


def own_cpu_seconds():
    """Return this process's user + system CPU time [s] (all its threads)."""
    t = os.times()
    return t.user + t.system


def descendants(pid):
    """
    Return ``pid`` and all its descendants, read from ``/proc/<pid>/task/*/children``.

    :param pid: process id
    """
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        out.append(p)
        try:
            tasks = os.listdir(f'/proc/{p}/task')
        except OSError:
            continue
        for task in tasks:
            try:
                with open(f'/proc/{p}/task/{task}/children') as f:
                    todo.extend(int(c) for c in f.read().split())
            except OSError:
                pass
    return out


def process_command(pid):
    """
    Return the command line of a process as a string ('' if it is gone).

    :param pid: process id
    """
    try:
        with open(f'/proc/{pid}/cmdline', 'rb') as f:
            return f.read().replace(b'\0', b' ').decode(errors='replace').strip()
    except OSError:
        return ''


def find_process(root, needle):
    """
    Return the pid in ``root``'s tree whose command line contains ``needle``, deepest last.

    ``scripts/ros2`` execs python, which execs the entry script, and
    ros-wheels-bootstrapper re-executes Python once: all of that normally
    keeps ``root``'s pid, but a wrapper that forks would not.

    :param root: pid of the process that was started
    :param needle: text to find in the command line
    :return: pid, or None when no process matches (yet)
    """
    found = None
    for pid in descendants(root):
        if needle in process_command(pid):
            found = pid
    return found


class ProcessCpu:
    """User + system CPU time of a process and its descendants, from ``/proc/<pid>/stat``."""

    TICK = os.sysconf('SC_CLK_TCK')

    def __init__(self, pid):
        """
        Watch a process.

        :param pid: process id of the tree's root
        """
        self.pid = pid

    def seconds(self):
        """Return the CPU time used so far by the tree's live processes [s]."""
        total = 0
        for pid in descendants(self.pid):
            try:
                with open(f'/proc/{pid}/stat') as f:
                    # comm (field 2) may hold spaces: split after its closing parenthesis.
                    rest = f.read().rsplit(')', 1)[1].split()
            except (OSError, IndexError):
                continue
            total += int(rest[11]) + int(rest[12])   # fields 14 utime and 15 stime
        return total / self.TICK
