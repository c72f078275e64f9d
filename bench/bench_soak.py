# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Soak: the real-time graph in a user's hands, on a loaded machine, for a stated time.

Run ``source scripts/env.sh && python bench/bench_soak.py [--quick | --duration S]
[--seed N] [--mode both|bringup|processes] [--json FILE] [--domain-id N]``
after ``make setup`` (the nodes run from ``install/``). It prints figures
beside the targets of issue 10 and asserts nothing.

Each run mode starts the graph as a user does, in real time, without lockstep:
``bringup`` is ``scripts/ros2 run clutch_actuator bringup --ros-args
--params-file config/clutch_actuator.yaml`` (one process); ``processes`` is
``plant_sim``, ``controller`` and ``supervisor``, each ``scripts/ros2 run
clutch_actuator <exe> --ros-args --params-file config/clutch_actuator.yaml -r
__ns:=/clutch``. Then, for ``--duration`` seconds per mode (default 30 min;
``--quick``: 25 s):

* the load: one busy process per core (``os.cpu_count()``), at normal
  priority, started with multiprocessing before the first graph and stopped
  at the end whatever happens; each also ends itself once this process is gone;
* an engagement every 20 s: a valid LAUNCH at the start of the cycle,
  DISENGAGE 15 s in, and between them, drawn by a seeded RNG (``--seed``),
  2 to 5 commands that should change nothing (LAUNCH with NaN, inf, 1e6,
  1e308 or negative torque or time, undefined command codes, RESET) and, in
  half of the cycles, one that does (HOLD, DISENGAGE or a valid LAUNCH) 10 to
  14 s in. About a third go out through the ``engage`` executable as a
  user runs it (``scripts/ros2 run clutch_actuator engage ...``), the others
  from this process's monitor node (EngagementCommand on
  ``/clutch/engagement_command``, COMMAND_QOS), one at a time: the next waits
  for the answer to the previous one or its timeout. A latched FAULT is
  answered with RESET a second later;
* the monitor reads ``/clutch/engagement_status`` (STATUS_QOS): commands
  accepted and rejected (``command_count``, ``command_accepted``, ``detail``),
  engagements completed (ENGAGED reached), FAULTs with ``fault_code`` and
  ``detail`` and whether RESET cleared them; it notes crashes (a node process
  that exited: exit code and the tail of its output; it is started again), the
  gaps between consecutive ``joint_states`` arrivals and between their stamps,
  and ERROR / FATAL records on ``/rosout``;
* at the end, ``processes``: while a LAUNCH drives the motor the plant gets
  SIGKILL, and the time from the kill to the first 0.0 on
  ``/clutch/motor_voltage`` (the controller publishes it while it has a
  subscriber) and to FAULT on engagement_status is measured here, from
  outside, against ``controller.stale_timeout`` and
  ``supervisor.sensor_timeout`` read from the params file; ``bringup``: SIGTERM
  while a LAUNCH drives the motor, and the time to the last motor_voltage (it
  should read 0.0) and to the process's exit.

The bench checks a FAULT's reason where it can: STALE_SENSORS is true once
the plant was killed, or when the joint_states stamps show a gap of at least
``sensor_timeout`` in the second before the FAULT arrived (the plant published
nothing that long); otherwise it is spurious (the sensor kept publishing).
Other codes are listed as not checked.

Every process it starts (graph, engage, load) runs in this run's ROS_DOMAIN_ID
(random in 150-229 unless ``--domain-id``) with LOCALHOST discovery, gets
SIGKILL when this process dies (``setpriv --pdeathsig``, where installed), and
is ended on every way out: the end, an error, SIGINT, SIGTERM, SIGHUP.
"""

import argparse
import collections
import filecmp
import json
import math
import multiprocessing
import os
from pathlib import Path
import random
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import traceback
from typing import NamedTuple

from clutch_actuator.core.controller import ControllerGains
from clutch_actuator.core.supervisor import Fault, SupervisorConfig
from clutch_actuator.nodes.common import (
    COMMAND_QOS, make_executor, MONITOR_QOS, spin_until_complete, stamp_to_ns, STATUS_QOS,
    stop_future_on_signals)
from clutch_actuator.nodes.realtime import set_fifo_every_thread
from clutch_actuator_interfaces.msg import (
    ControllerState, EngagementCommand, EngagementStatus)
from graph_probe import ProcessCpu, ROSOUT_QOS, STATE_NAMES
from rcl_interfaces.msg import Log
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.context import Context
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
import yaml

ROOT = Path(__file__).resolve().parent.parent
PARAMS_FILE = 'config/clutch_actuator.yaml'      # relative to ROOT, as a user types it
NAMESPACE = '/clutch'
MODES = ('bringup', 'processes')

DEFAULT_DURATION = 1800.0       # soak per run mode [s]
QUICK_DURATION = 25.0
ENGAGEMENT_PERIOD = 20.0        # a LAUNCH this often [s]
RELEASE_AT = 15.0               # DISENGAGE this long into each cycle [s]
NOISE_WINDOW = (1.0, 14.0)      # commands that change nothing, at random times in here
NOISE_COUNT = (2, 5)            # how many of them per cycle (inclusive)
DISRUPT_WINDOW = (10.0, 14.0)   # HOLD, DISENGAGE or a new LAUNCH in here (after ENGAGED) ...
DISRUPT_SHARE = 0.5             # ... in this share of the cycles
ENGAGE_SHARE = 0.3              # share of the commands that go out through `engage`
RESET_DELAY = 1.0               # a latched FAULT is answered with RESET after this long [s]
RESET_RETRY = 3.0               # and again after this long while it stays latched [s]
MONITOR_ANSWER_TIMEOUT = 5.0    # wait this long for the answer to a monitor command [s]
ENGAGE_TIMEOUT = 10.0           # --timeout of an `engage --no-wait` [s]
ENGAGE_WAIT_TIMEOUT = 20.0      # --timeout of an `engage` that waits for ENGAGED [s]
ENGAGE_ANSWER_TIMEOUT = 15.0    # wait this long for the answer to an `engage` command [s]
STARTUP_TIMEOUT = 120.0         # the graph must answer within this [s]
STOP_WINDOW = 5.0               # watch this long after the kill or SIGTERM [s]
MAX_RESTARTS = 10               # crashed node processes started again per run
GAP_RECORD_NS = 10_000_000      # joint_states gaps above this are kept with their time
# A FAULT's evidence: the joint_states gaps in the second before it arrived, and in
# the 0.3 s after (taken then, so the samples queued here behind the status count).
EVIDENCE_WINDOW_NS = 1_000_000_000
EVIDENCE_DELAY_NS = 300_000_000
POLL_PERIOD = 0.01              # the monitor's scheduling timer [s]

LAUNCH, DISENGAGE, HOLD, RESET = (EngagementCommand.LAUNCH, EngagementCommand.DISENGAGE,
                                  EngagementCommand.HOLD, EngagementCommand.RESET)
COMMAND_NAMES = {DISENGAGE: 'DISENGAGE', LAUNCH: 'LAUNCH', HOLD: 'HOLD', RESET: 'RESET'}
ENGAGED, FAULT, DISENGAGED = (EngagementStatus.ENGAGED, EngagementStatus.FAULT,
                              EngagementStatus.DISENGAGED)
APPROACH = EngagementStatus.APPROACH
# States in which the controller drives the motor: a stop is measured in one of them.
DRIVEN = (APPROACH, EngagementStatus.SLIPPING, ENGAGED, EngagementStatus.HOLDING)

BAD_TORQUES = (math.nan, math.inf, -math.inf, 1e6, 1e308, -5.0)
BAD_TIMES = (math.nan, math.inf, -math.inf, 1e6, -1.0, 0.01)
UNDEFINED_CODES = (4, 5, 7, 42, 255)
# Commands between LAUNCH and DISENGAGE that should change nothing, with their weights.
NOISE_KINDS = (('launch bad torque', 30), ('launch bad time', 25), ('undefined code', 25),
               ('reset', 20))
# Commands that change the engagement (at most one per cycle, once ENGAGED is likely).
DISRUPT_KINDS = (('hold', 1), ('disengage', 1), ('launch', 1))

# setpriv makes the kernel send SIGKILL to a child when this process dies.
PDEATHSIG = ['setpriv', '--pdeathsig', 'KILL', '--'] if shutil.which('setpriv') else []


class Stopped(Exception):
    """SIGINT, SIGTERM or SIGHUP arrived: unwind so that every finally block runs."""


# --- the commands ---------------------------------------------------------------

class Command(NamedTuple):
    """One command of the schedule."""

    code: int
    torque: float = 0.0
    engage_time: float = 0.0
    via: str = 'monitor'        # 'monitor' (this process's node) or 'engage' (the executable)
    wait: bool = False          # engage: wait for the goal state (else --no-wait)

    @property
    def name(self):
        """Return the command's name, or ``code N`` for an undefined one."""
        return COMMAND_NAMES.get(self.code, f'code {self.code}')

    @property
    def label(self):
        """Return the name with the values that matter, e.g. ``LAUNCH torque=nan time=0``."""
        if self.code == LAUNCH:
            return f'LAUNCH torque={self.torque:g} time={self.engage_time:g}'
        return self.name


def engage_argv(command, timeout=None):
    """
    Return the ``engage`` arguments that send ``command``, or None if engage cannot.

    engage takes finite torques and times >= 0 (0: the supervisor default) and
    the four defined commands; anything else it refuses as a usage error
    before sending, so such commands go out from the monitor.

    :param command: :class:`Command`
    :param timeout: ``--timeout`` [s] (None: ENGAGE_WAIT_TIMEOUT when waiting, else
        ENGAGE_TIMEOUT)
    """
    if command.code == LAUNCH:
        values = (command.torque, command.engage_time)
        if not all(math.isfinite(v) and v >= 0.0 for v in values):
            return None
        args = ['--torque', f'{command.torque:g}'] if command.torque > 0.0 else ['--launch']
        if command.engage_time > 0.0:
            args += ['--time', f'{command.engage_time:g}']
    elif command.code in (DISENGAGE, HOLD, RESET):
        args = [{DISENGAGE: '--release', HOLD: '--hold', RESET: '--reset'}[command.code]]
    else:
        return None
    if timeout is None:
        timeout = ENGAGE_WAIT_TIMEOUT if command.wait else ENGAGE_TIMEOUT
    args += ['--timeout', f'{timeout:g}']
    if not command.wait:
        args.append('--no-wait')
    return args


def _valid_launch(rng):
    torque = rng.choice((0.0, round(rng.uniform(20.0, 110.0), 1)))
    engage_time = rng.choice((0.0, round(rng.uniform(0.3, 2.0), 2)))
    return torque, engage_time


def noise_command(rng, kinds=NOISE_KINDS):
    """
    Draw one command of the kinds in ``kinds`` (:data:`NOISE_KINDS` or :data:`DISRUPT_KINDS`).

    :param rng: ``random.Random``
    :param kinds: ``((kind, weight), ...)``
    :return: :class:`Command` (via the monitor; :func:`make_schedule` routes some to engage)
    """
    names, weights = zip(*kinds)
    kind = rng.choices(names, weights)[0]
    if kind == 'launch bad torque':
        return Command(LAUNCH, rng.choice(BAD_TORQUES), 0.0)
    if kind == 'launch bad time':
        return Command(LAUNCH, _valid_launch(rng)[0], rng.choice(BAD_TIMES))
    if kind == 'launch':
        return Command(LAUNCH, *_valid_launch(rng))
    if kind == 'undefined code':
        return Command(rng.choice(UNDEFINED_CODES))
    return Command({'reset': RESET, 'hold': HOLD, 'disengage': DISENGAGE}[kind])


def _route(rng, command):
    if engage_argv(command) is not None and rng.random() < ENGAGE_SHARE:
        return command._replace(via='engage')
    return command


def make_schedule(rng, duration, period=ENGAGEMENT_PERIOD, release_at=RELEASE_AT):
    """
    Return the soak's commands as ``[(offset s, Command), ...]``, sorted by offset.

    Every ``period`` s a cycle: a valid LAUNCH at its start (through engage it
    waits for ENGAGED, as a user does); 2 to 5 commands of :data:`NOISE_KINDS`
    (invalid values, undefined codes, RESET) at random times in
    :data:`NOISE_WINDOW`; in :data:`DISRUPT_SHARE` of the cycles one of
    :data:`DISRUPT_KINDS` (HOLD, DISENGAGE, a valid LAUNCH) in
    :data:`DISRUPT_WINDOW`; DISENGAGE at ``release_at``. Offsets at or past
    ``duration`` are left out.

    :param rng: ``random.Random`` (seeded: the same seed gives the same schedule)
    :param duration: soak time [s]
    :param period: time between two LAUNCHes [s]
    :param release_at: DISENGAGE this long into each cycle [s]
    """
    schedule = []
    start = 0.0
    while start < duration:
        main = _route(rng, Command(LAUNCH, *_valid_launch(rng)))
        schedule.append((start, main._replace(wait=main.via == 'engage')))
        cycle = [(rng.uniform(*NOISE_WINDOW), noise_command(rng))
                 for _ in range(rng.randint(*NOISE_COUNT))]
        if rng.random() < DISRUPT_SHARE:
            cycle.append((rng.uniform(*DISRUPT_WINDOW), noise_command(rng, DISRUPT_KINDS)))
        cycle.sort(key=lambda item: item[0])
        schedule += [(start + off, _route(rng, command)) for off, command in cycle]
        schedule.append((start + release_at, _route(rng, Command(DISENGAGE))))
        start += period
    return [(t, c) for t, c in schedule if t < duration]


# --- the tallies ----------------------------------------------------------------

class StallTally:
    """Gaps between consecutive joint_states: between arrivals here and between stamps."""

    def __init__(self, thresholds_ns=(), record_above_ns=GAP_RECORD_NS):
        """
        Start empty.

        :param thresholds_ns: gaps above each of these are counted [ns]
        :param record_above_ns: gaps above this are kept with their arrival time [ns]
        """
        self.record_above = record_above_ns
        self.count = 0
        self.last_recv = self.last_stamp = None
        self.max_recv = self.max_stamp = 0
        self.max_recv_at = self.max_stamp_at = None     # arrival [ns] that ended the gap
        self.backwards = 0          # stamps not later than the previous one
        self.over = {int(th): [0, 0] for th in thresholds_ns}   # th -> [arrival, stamp]
        self.gaps = collections.deque(maxlen=100_000)   # (arrival ns, arrival gap, stamp gap)

    def add(self, recv_ns, stamp_ns):
        """
        Take one joint_states sample.

        :param recv_ns: its arrival here, ``time.perf_counter_ns()``
        :param stamp_ns: its header stamp [ns]
        """
        if self.last_recv is not None:
            d_recv, d_stamp = recv_ns - self.last_recv, stamp_ns - self.last_stamp
            if d_stamp <= 0:
                self.backwards += 1
            if d_recv > self.max_recv:
                self.max_recv, self.max_recv_at = d_recv, recv_ns
            if d_stamp > self.max_stamp:
                self.max_stamp, self.max_stamp_at = d_stamp, recv_ns
            for th, counts in self.over.items():
                counts[0] += d_recv > th
                counts[1] += d_stamp > th
            if d_recv > self.record_above or d_stamp > self.record_above:
                self.gaps.append((recv_ns, d_recv, d_stamp))
        self.count += 1
        self.last_recv, self.last_stamp = recv_ns, stamp_ns

    def interrupt(self):
        """Forget the last sample: the plant's process ended, the next gap is no stall."""
        self.last_recv = self.last_stamp = None

    def evidence(self, now_recv_ns, now_wall_ns, window_ns=EVIDENCE_WINDOW_NS):
        """
        Return the largest gaps that ended in the window before now, or are still open.

        :param now_recv_ns: ``time.perf_counter_ns()`` now
        :param now_wall_ns: ``time.time_ns()`` now (the stamps' clock)
        :param window_ns: how far back to look [ns]
        :return: dict with ``recv_gap_ms``, ``stamp_gap_ms`` and ``samples`` so far
        """
        lo = now_recv_ns - window_ns
        recent = [g for g in self.gaps if g[0] >= lo]
        recv = max((g[1] for g in recent), default=0)
        stamp = max((g[2] for g in recent), default=0)
        if self.last_recv is not None:
            recv = max(recv, now_recv_ns - self.last_recv)
            stamp = max(stamp, now_wall_ns - self.last_stamp)
        return {'recv_gap_ms': recv * 1e-6, 'stamp_gap_ms': stamp * 1e-6, 'samples': self.count}

    def figures(self, t0_ns):
        """
        Return the figures: samples, largest gaps (and when they ended), counts over thresholds.

        :param t0_ns: ``perf_counter_ns`` of the run's start (times are given after it)
        """
        def at(ns):
            return None if ns is None else (ns - t0_ns) * 1e-9
        return {'samples': self.count,
                'max_recv_gap_ms': self.max_recv * 1e-6, 'max_recv_gap_at_s': at(self.max_recv_at),
                'max_stamp_gap_ms': self.max_stamp * 1e-6,
                'max_stamp_gap_at_s': at(self.max_stamp_at),
                'stamps_not_increasing': self.backwards,
                'gaps_over': {f'{th * 1e-6:g} ms': {'arrivals': c[0], 'stamps': c[1]}
                              for th, c in self.over.items()}}


def fault_name(code):
    """Return the name of a fault code (``Fault`` of the supervisor core), or the number."""
    try:
        return Fault(int(code)).name
    except ValueError:
        return str(code)


class SoakTally:
    """
    Turn the commands sent and the EngagementStatus messages received into figures.

    The answer to a command is the first status whose ``command_count`` is
    larger than before; it goes to the oldest command still waiting (the bench
    sends one at a time). A count that jumps by more than one means commands
    handled without a status of their own (outcome unseen); an answer with no
    command waiting comes from another commander, or late. A new supervisor
    (the caller saw the old one crash: :meth:`restarted`; or the count went
    down) ends the latched FAULT without a RESET, and the commands still
    waiting count as unanswered. Times are seconds on the caller's clock.
    """

    def __init__(self):
        """Start with nothing sent and no status."""
        self.commands = []          # dicts, see sent()
        self.pending = collections.deque()
        self.count = None           # command_count of the newest status
        self.state = None
        self.transitions = []       # (t, from state, to state, detail)
        self.faults = []            # dicts, see status()
        self.engaged = 0            # transitions into ENGAGED
        self.foreign = 0            # answers with no command of ours waiting
        self.count_resets = 0       # command_count went down: a new supervisor
        self.restarts = 0           # the caller saw the supervisor crash
        self.statuses = 0
        self.plant_killed = False   # set by the caller once it killed the plant
        self.phase = 'soak'         # set by the caller; stored with each fault
        self._fault = None          # the latched fault's record

    def sent(self, t, command, timeout, state=None):
        """
        Note a command sent at ``t``; return its record.

        :param t: time it was sent [s]
        :param command: :class:`Command`
        :param timeout: it counts as unanswered after this long [s]
        :param state: supervisor state when it was sent (default: the newest seen)
        """
        record = {'t': t, 'label': command.label, 'name': command.name, 'via': command.via,
                  'state': STATE_NAMES.get(self.state if state is None else state),
                  'deadline': t + timeout, 'outcome': 'pending', 'detail': '',
                  'answer_s': None, 'phase': self.phase}
        self.commands.append(record)
        self.pending.append(record)
        if command.code == RESET and self._fault is not None:
            self._fault['resets'] += 1
            self._fault['last_reset_t'] = t
            if self._fault['reset_t'] is None:
                self._fault['reset_t'] = t
        return record

    def latched(self):
        """Return the record of the FAULT latched now, or None."""
        return self._fault

    def expire(self, t):
        """
        Mark the commands whose answer is overdue at ``t`` as unanswered.

        :param t: now [s]
        """
        while self.pending and self.pending[0]['deadline'] <= t:
            self.pending.popleft()['outcome'] = 'unanswered'

    def _new_supervisor(self, t, why):
        if self._fault is not None:
            self._fault['cleared_t'], self._fault['cleared_by'] = t, why
            self._fault = None
        self.state = None

    def restarted(self, t):
        """
        Note that the supervisor crashed at ``t`` (and is started again).

        :param t: when the crash was seen [s]
        """
        self.restarts += 1
        self._new_supervisor(t, 'crash')
        self.count = None
        while self.pending:
            self.pending.popleft()['outcome'] = 'unanswered'

    def _answer(self, t, accepted, detail):
        if not self.pending:
            self.foreign += 1
            return
        record = self.pending.popleft()
        record['answer_s'] = t - record['t']
        if accepted is None:
            record['outcome'] = 'unseen'
            return
        record['outcome'] = 'accepted' if accepted else 'rejected'
        record['detail'] = detail
        if accepted and record['name'] == 'RESET' and self._fault is not None:
            self._fault['reset_accepted'] = True

    def status(self, t, msg):
        """
        Take one EngagementStatus received at ``t``; return the fault record it latched, if any.

        :param t: arrival time [s]
        :param msg: EngagementStatus (or anything with its fields)
        """
        self.statuses += 1
        count = int(msg.command_count)
        if self.count is None:
            self.count = count          # the history before this run: nothing of ours
        elif count < self.count:
            self.count_resets += 1
            self._new_supervisor(t, 'restart')
            self.count = 0
        if count > self.count:
            for _ in range(count - self.count - 1):
                self._answer(t, None, '')
            self._answer(t, bool(msg.command_accepted), msg.detail)
            self.count = count
        latched = None
        if msg.state != self.state:
            self.transitions.append((t, self.state, msg.state, msg.detail))
            if self._fault is not None:
                fault = self._fault
                fault['cleared_t'] = t
                fault['cleared_by'] = 'RESET' if fault['reset_accepted'] else 'other'
                self._fault = None
            if msg.state == ENGAGED:
                self.engaged += 1
            if msg.state == FAULT:
                before = 'a new supervisor' if self.state is None else \
                    STATE_NAMES.get(self.state, str(self.state))
                latched = {'t': t, 'code': int(msg.fault_code),
                           'name': fault_name(msg.fault_code), 'detail': msg.detail,
                           'before': before, 'phase': self.phase,
                           'plant_killed': self.plant_killed, 'evidence': None,
                           'reset_t': None, 'last_reset_t': None, 'resets': 0,
                           'reset_accepted': False, 'cleared_t': None, 'cleared_by': None}
                self.faults.append(latched)
                self._fault = latched
            self.state = msg.state
        return latched

    def figures(self, sensor_timeout, shared_process=False):
        """
        Return the figures of the run as a dict (commands, engagements, faults).

        :param sensor_timeout: the supervisor's sensor_timeout [s], for :func:`classify_fault`
        :param shared_process: the plant runs in the supervisor's process (bringup)
        """
        outcomes = collections.Counter(c['outcome'] for c in self.commands)
        by_via = collections.Counter(c['via'] for c in self.commands)
        rejections = collections.Counter(c['detail'] for c in self.commands
                                         if c['outcome'] == 'rejected')
        per_command = collections.defaultdict(collections.Counter)
        for c in self.commands:
            per_command[c['label'] if c['name'] == 'LAUNCH' else c['name']][c['outcome']] += 1
        faults = []
        for f in self.faults:
            verdict, why = classify_fault(f, sensor_timeout, shared_process)
            faults.append(dict(f, verdict=verdict, why=why))
        launches = sum(1 for c in self.commands if c['name'] == 'LAUNCH')
        return {'sent': len(self.commands), 'by_via': dict(by_via),
                'answered': sum(outcomes[k] for k in ('accepted', 'rejected', 'unseen')),
                'accepted': outcomes['accepted'], 'rejected': outcomes['rejected'],
                'unseen': outcomes['unseen'], 'unanswered': outcomes['unanswered'],
                'pending': outcomes['pending'], 'foreign_answers': self.foreign,
                'supervisor_crashes_seen': self.restarts,
                'supervisor_count_resets': self.count_resets, 'statuses': self.statuses,
                'rejections': dict(rejections.most_common()),
                'per_command': {k: dict(v) for k, v in sorted(per_command.items())},
                'launches_sent': launches,
                'launches_accepted': sum(1 for c in self.commands if c['name'] == 'LAUNCH' and
                                         c['outcome'] == 'accepted'),
                'engagements_completed': self.engaged, 'faults': faults}


def classify_fault(fault, sensor_timeout, shared_process=False):
    """
    Return (verdict, why) for a FAULT: 'true', 'spurious' or 'not checked'.

    STALE_SENSORS is true once the plant was killed, or when the stamps of
    joint_states show a gap of at least ``sensor_timeout`` in the evidence
    window (the plant published nothing that long) and the plant runs in a
    process of its own; otherwise spurious: the sensor kept publishing, or
    (``shared_process``) the gap was the stall of the supervisor's own process.

    :param fault: record from :meth:`SoakTally.status`, with ``evidence`` from
        :meth:`StallTally.evidence` (or None)
    :param sensor_timeout: the supervisor's sensor_timeout [s]
    :param shared_process: the plant runs in the supervisor's process (bringup)
    """
    if fault['code'] != Fault.STALE_SENSORS:
        return 'not checked', f'{fault["name"]}: the bench has no evidence for this code'
    if fault['plant_killed']:
        return 'true', 'the plant was killed'
    ev = fault['evidence']
    if ev is None:
        return 'not checked', 'no joint_states seen before it'
    limit = sensor_timeout * 1e3
    if ev['stamp_gap_ms'] >= limit and shared_process:
        return 'spurious', (f'a gap of {ev["stamp_gap_ms"]:.1f} ms in the stamps of a plant '
                            f'that runs in the process of the supervisor: its own stall, nothing '
                            f'physical (timeout {limit:g} ms)')
    if ev['stamp_gap_ms'] >= limit:
        return 'true', (f'the plant published nothing for {ev["stamp_gap_ms"]:.1f} ms '
                        f'(stamps; timeout {limit:g} ms)')
    return 'spurious', (f'joint_states kept coming: largest gap {ev["stamp_gap_ms"]:.1f} ms '
                        f'in the stamps, {ev["recv_gap_ms"]:.1f} ms at the monitor '
                        f'(timeout {limit:g} ms)')


def voltage_after(t0, volts):
    """
    Return what motor_voltage did after ``t0`` (a kill or SIGTERM), from its arrivals here.

    A controller short of fresh samples already answers 0.0 now and then
    before the event, so the reaction is ``zero_held_ms``: from the first 0.0
    after which every value is 0.0.

    :param t0: the event [s]
    :param volts: ``[(arrival s, value), ...]`` in arrival order
    :return: dict: ``first_zero_ms`` (first 0.0 at or after t0, None if none),
        ``zero_held_ms`` (first 0.0 that no non-zero value follows, None if
        none), ``nonzero_after_zero`` (non-zero values after the first 0.0),
        ``after`` (messages at or after t0), ``first_after_ms`` (the first of
        them, of any value: how late this process itself took messages),
        ``last_ms`` and ``last_value`` (the last one), ``before`` (messages
        before t0), ``zero_share_before`` (their share of 0.0),
        ``last_nonzero_before`` (the last non-zero value before t0: the drive)
    """
    before = [v for t, v in volts if t < t0]
    after = [(t, v) for t, v in volts if t >= t0]
    zero = next((i for i, (_, v) in enumerate(after) if v == 0.0), None)
    held = None
    for i in range(len(after) - 1, -1, -1):
        if after[i][1] != 0.0:
            break
        held = i
    nonzero_before = [v for v in before if v != 0.0]
    ms = (lambda i: None if i is None else (after[i][0] - t0) * 1e3)
    return {'after': len(after), 'before': len(before),
            'zero_share_before': (len(before) - len(nonzero_before)) / len(before)
            if before else None,
            'last_nonzero_before': nonzero_before[-1] if nonzero_before else None,
            'first_zero_ms': ms(zero), 'zero_held_ms': ms(held),
            'first_after_ms': ms(0 if after else None),
            'nonzero_after_zero': 0 if zero is None else
            sum(1 for _, v in after[zero + 1:] if v != 0.0),
            'last_ms': ms(len(after) - 1 if after else None),
            'last_value': after[-1][1] if after else None}


def _param(doc, node, key):
    """Find ``key`` (dotted) of ``node`` in a params file: the node block first, then /**."""
    blocks = [f'/**/{node}', f'{NAMESPACE}/{node}', node, '/**']
    for block in blocks:
        params = (doc.get(block) or {}).get('ros__parameters') or {}
        if key in params:
            return params[key]
        value = params
        for part in key.split('.'):
            if not isinstance(value, dict) or part not in value:
                break
            value = value[part]
        else:
            return value
    return None


def read_timeouts(*paths):
    """
    Return (controller.stale_timeout, supervisor.sensor_timeout, sources) from params files.

    A later file overrides an earlier one, as a second ``--params-file`` does; a value no
    file holds is the node's default, and its source says so.

    :param paths: the params files, in the order they are given to the nodes
    :raises ValueError: a file is missing or no YAML mapping (one line, names the file)
    """
    docs = []
    for path in paths:
        try:
            with open(path) as f:
                doc = yaml.safe_load(f)
        except (OSError, yaml.YAMLError) as err:
            raise ValueError(f'params file {path}: {" ".join(str(err).split())}') from None
        if not isinstance(doc, dict):
            raise ValueError(f'params file {path}: expected a mapping of node blocks')
        docs.append((path, doc))
    out, sources = [], {}
    for node, key, default in (('controller', 'controller.stale_timeout',
                                ControllerGains().stale_timeout),
                               ('supervisor', 'supervisor.sensor_timeout',
                                SupervisorConfig().sensor_timeout)):
        value, source = None, 'default (not in the file)'
        for path, doc in docs:
            found = _param(doc, node, key)
            if found is not None:
                value, source = found, str(path)
        sources[key] = source
        out.append(float(default if value is None else value))
    return out[0], out[1], sources


# --- processes ------------------------------------------------------------------

def _busy(stop, parent):
    """Burn one core until ``stop`` is set or the parent is gone (a load process)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)     # the bench stops us
    x = 0
    while not stop.is_set() and os.getppid() == parent:
        for _ in range(100_000):
            x += 1


class LoadGenerator:
    """One busy process per core at normal priority, started with multiprocessing."""

    def __init__(self, processes=None):
        """
        Prepare the load.

        :param processes: how many (default ``os.cpu_count()``); 0: no load
        """
        self.n = (os.cpu_count() or 1) if processes is None else int(processes)
        self.procs, self._stop, self._cpu, self._t0 = [], None, [], None

    def start(self):
        """Start the busy processes (spawned: a fresh interpreter, no inherited threads)."""
        ctx = multiprocessing.get_context('spawn')
        self._stop = ctx.Event()
        for i in range(self.n):
            proc = ctx.Process(target=_busy, args=(self._stop, os.getpid()),
                               name=f'soak-load-{i}', daemon=True)
            proc.start()
            self.procs.append(proc)
        self._cpu = [ProcessCpu(p.pid) for p in self.procs]
        self._t0 = time.monotonic()

    def cpu_share(self):
        """Return the CPU each busy process got so far, in % of one core."""
        wall = time.monotonic() - self._t0 if self._t0 is not None else 0.0
        return [100.0 * c.seconds() / wall if wall > 0 else math.nan for c in self._cpu]

    def stop(self):
        """Stop every busy process: the event, then SIGTERM, then SIGKILL; never raises."""
        if self._stop is not None:
            self._stop.set()
        for proc in self.procs:
            try:
                proc.join(2.0)
                if proc.is_alive():
                    proc.terminate()
                    proc.join(2.0)
                if proc.is_alive():
                    proc.kill()
                    proc.join(2.0)
            except Exception as err:  # go on with the others
                print(f'bench_soak: stopping load process {proc.pid}: {err}', file=sys.stderr)
        self.procs = []


class Child:
    """A process this bench started: its own session, its output in a file, its exit watched."""

    def __init__(self, name, argv, env, t0_ns):
        """
        Start it.

        :param name: for the report, e.g. ``plant_sim``
        :param argv: command line (``scripts/ros2 run ...``)
        :param env: environment
        :param t0_ns: ``perf_counter_ns`` of the run's start (times are given after it)
        """
        self.name, self.argv, self.t0_ns = name, list(argv), t0_ns
        self.expected_exit = False      # set before the bench stops or kills it
        self._had_exited = self._terminated = False
        self.reported = False
        self.log = tempfile.TemporaryFile()
        self.started_s = (time.perf_counter_ns() - t0_ns) * 1e-9
        self.exit_ns = None
        self.exited = threading.Event()
        self.proc = subprocess.Popen(PDEATHSIG + CHILD_SCHEDULING + self.argv, cwd=str(ROOT),
                                     env=env,
                                     stdout=self.log, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, start_new_session=True)
        threading.Thread(target=self._watch, name=f'watch-{name}', daemon=True).start()

    def _watch(self):
        self.proc.wait()
        self.exit_ns = time.perf_counter_ns()
        self.exited.set()

    @property
    def returncode(self):
        """Return the exit code once it exited (negative: the signal), else None."""
        return self.proc.returncode if self.exited.is_set() else None

    @property
    def exit_s(self):
        """Return when it exited [s after the run's start], or None."""
        return None if self.exit_ns is None else (self.exit_ns - self.t0_ns) * 1e-9

    def signal(self, signum):
        """
        Send ``signum`` to its process group (it and anything it started) while it runs.

        Never once it exited: its group id could then name someone else's group.
        """
        if self.exited.is_set() or self.proc.returncode is not None:
            return
        try:
            os.killpg(self.proc.pid, signum)
        except (ProcessLookupError, PermissionError):
            pass

    def terminate(self):
        """Send SIGTERM unless it exited already (the first half of :meth:`stop`)."""
        self.expected_exit = self._terminated = True
        self._had_exited = self.exited.is_set()
        if not self._had_exited:
            self.signal(signal.SIGTERM)

    def stop(self, timeout=5.0):
        """End it: SIGTERM (unless :meth:`terminate` sent it), SIGKILL after ``timeout``."""
        if not self._terminated:
            self.terminate()
        if self._had_exited:
            return f'had exited with {self.returncode}'
        if self.exited.wait(timeout):
            return f'exited with {self.returncode} after SIGTERM'
        self.signal(signal.SIGKILL)
        self.exited.wait(5.0)
        return f'killed (SIGKILL) {timeout:g} s after SIGTERM, rc {self.returncode}'

    def output(self):
        """Return everything it printed so far."""
        try:
            self.log.seek(0)
            return self.log.read().decode(errors='replace')
        except (OSError, ValueError):
            return ''

    def tail(self, lines=15):
        """Return the last ``lines`` lines of its output."""
        return self.output().splitlines()[-lines:]

    def close(self):
        """Close its output file."""
        self.log.close()


CHILD_SCHEDULING = []
"""Prefix of every command the bench starts: ``chrt --other 0`` once the monitor is
SCHED_FIFO, so that the graph, engage and the load run at normal priority."""


def raise_monitor_priority(priority):
    """
    Put every thread of this process (the monitor's middleware threads too) at SCHED_FIFO.

    Threads started later inherit it (a deadline timer at normal priority holding the
    GIL would stall the monitor behind the load: priority inversion); every process
    started later runs under ``chrt --other 0`` (:data:`CHILD_SCHEDULING`), so nothing
    else inherits it. The monitor then measures from outside without queueing behind
    the load, as the nodes do with ``realtime.priority``.

    :param priority: SCHED_FIFO priority (1-99)
    :return: what was done, or why not, for the printout
    """
    try:
        done, failed = set_fifo_every_thread(priority)
    except OSError as err:
        return f'refused ({err.strerror}): the monitor runs at normal priority'
    # The calling thread is SCHED_FIFO now, and what it starts would inherit it.
    CHILD_SCHEDULING[:] = ['chrt', '--other', '0']
    if failed:
        return (f'SCHED_FIFO {priority} on {done} of {done + len(failed)} threads, the others '
                f'refused ({failed[0].strerror}) (processes it starts: chrt --other 0)')
    return f'SCHED_FIFO {priority} on {done} threads (processes it starts: chrt --other 0)'


def graph_commands(mode, extra_params=()):
    """
    Return ``{name: argv}`` of the node processes of a run mode, as a user starts them.

    :param mode: 'bringup' or 'processes'
    :param extra_params: params files given after the shipped one (they override it)
    """
    run = [str(ROOT / 'scripts' / 'ros2'), 'run', 'clutch_actuator']
    files = []
    for path in (PARAMS_FILE,) + tuple(extra_params):
        files += ['--params-file', str(path)]
    if mode == 'bringup':
        return {'bringup': run + ['bringup', '--ros-args'] + files}
    return {exe: run + [exe, '--ros-args'] + files + ['-r', f'__ns:={NAMESPACE}']
            for exe in ('plant_sim', 'controller', 'supervisor')}


def install_differs():
    """Return the source files of clutch_actuator that differ from the installed copy."""
    lib = ROOT / 'install' / 'clutch_actuator' / 'lib'
    installed = next(lib.glob('python3*/site-packages/clutch_actuator'), None)
    if installed is None:
        return ['(no installed package: run make setup)']
    source = ROOT / 'clutch_actuator'
    return [str(p.relative_to(ROOT)) for p in sorted(source.rglob('*.py'))
            if not (installed / p.relative_to(source)).exists() or
            not filecmp.cmp(p, installed / p.relative_to(source), shallow=False)]


# --- the monitor node -----------------------------------------------------------

class SoakMonitor(Node):
    """Send commands, read the status, time joint_states and motor_voltage, keep ERROR logs."""

    def __init__(self, tally, stall, t0_ns, context):
        """
        Create the publisher and the subscriptions.

        :param tally: :class:`SoakTally` fed with every status
        :param stall: :class:`StallTally` fed with joint_states while ``recording``
        :param t0_ns: ``perf_counter_ns`` of the run's start
        :param context: rclpy Context
        """
        super().__init__('soak_monitor', namespace=NAMESPACE, context=context)
        self.tally, self.stall, self.t0_ns = tally, stall, t0_ns
        self.recording = True
        self.volts = None           # [(s, value)] while a stop is measured
        self.decided = None         # [(controller_state stamp s, voltage)] meanwhile
        self.joint_count = self.voltage_count = 0
        self.last_joint_s = None
        self.last_voltage = None
        self.latest = None
        self.last_status_t = None
        self.awaiting = collections.deque()     # (fault record, when to take its evidence)
        self.errors = []            # (s, level, logger, message) of ERROR and FATAL, first 50
        self.error_count = 0
        self.cmd_pub = self.create_publisher(EngagementCommand, 'engagement_command',
                                             COMMAND_QOS)
        self.create_subscription(EngagementStatus, 'engagement_status', self._on_status,
                                 STATUS_QOS)
        self.create_subscription(JointState, 'joint_states', self._on_joints, MONITOR_QOS)
        self.create_subscription(Float64, 'motor_voltage', self._on_voltage, MONITOR_QOS)
        self.create_subscription(ControllerState, 'controller_state', self._on_controller,
                                 MONITOR_QOS)
        self.create_subscription(Log, '/rosout', self._on_log, ROSOUT_QOS)

    def now(self):
        """Return the time since the run's start [s]."""
        return (time.perf_counter_ns() - self.t0_ns) * 1e-9

    def _on_joints(self, msg):
        recv = time.perf_counter_ns()
        self.joint_count += 1
        self.last_joint_s = (recv - self.t0_ns) * 1e-9
        if self.recording:
            self.stall.add(recv, stamp_to_ns(msg.header.stamp))

    def _on_voltage(self, msg):
        self.voltage_count += 1
        self.last_voltage = msg.data
        if self.volts is not None:
            self.volts.append((self.now(), msg.data))

    def _on_controller(self, msg):
        if self.decided is not None:        # when the controller decided: its stamp
            self.decided.append((stamp_to_ns(msg.header.stamp) * 1e-9, msg.voltage))

    def _on_status(self, msg):
        self.latest = msg
        self.last_status_t = self.now()
        fault = self.tally.status(self.now(), msg)
        if fault is not None:
            self.awaiting.append((fault, time.perf_counter_ns() + EVIDENCE_DELAY_NS))

    def take_evidence(self):
        """Attach the joint_states gaps around each new FAULT once EVIDENCE_DELAY_NS passed."""
        now = time.perf_counter_ns()
        while self.awaiting and self.awaiting[0][1] <= now:
            fault, _ = self.awaiting.popleft()
            fault['evidence'] = self.stall.evidence(
                now, time.time_ns(), EVIDENCE_WINDOW_NS + EVIDENCE_DELAY_NS) \
                if self.stall.count else None

    def _on_log(self, msg):
        level = msg.level[0] if isinstance(msg.level, (bytes, bytearray)) else int(msg.level)
        if level >= Log.ERROR:
            self.error_count += 1
            if len(self.errors) < 50:
                self.errors.append((self.now(), level, msg.name, msg.msg[:400]))

    def send(self, command):
        """
        Publish a command stamped now, as engage does.

        :param command: :class:`Command`
        """
        msg = EngagementCommand(command=int(command.code), target_torque=float(command.torque),
                                engage_time=float(command.engage_time))
        msg.header.stamp = self.get_clock().now().to_msg()
        self.cmd_pub.publish(msg)

    def ready(self):
        """Return True once the graph answers: sensors, voltage, a status, a command reader."""
        return (self.joint_count > 0 and self.voltage_count > 0 and self.latest is not None and
                self.cmd_pub.get_subscription_count() > 0)


# --- one run --------------------------------------------------------------------

class SoakRun:
    """One run mode from start to stop: the graph, the schedule, the figures."""

    def __init__(self, mode, duration, seed, domain_id, timeouts, stopped, extra_params=(),
                 monitor_priority=0):
        """
        Prepare a run.

        :param mode: 'bringup' or 'processes'
        :param duration: soak time [s]
        :param seed: RNG seed of the schedule and of the RESET routing
        :param domain_id: ROS_DOMAIN_ID of every participant
        :param timeouts: (stale_timeout, sensor_timeout) [s]
        :param stopped: Future a signal completes
        :param extra_params: params files the nodes get after the shipped one
        :param monitor_priority: SCHED_FIFO priority of the monitor (0: normal priority)
        """
        self.mode, self.duration, self.domain_id = mode, duration, domain_id
        self.extra_params = tuple(extra_params)
        self.monitor_priority = monitor_priority
        self.stale_timeout, self.sensor_timeout = timeouts
        self.stopped = stopped
        self.schedule = make_schedule(random.Random(seed), duration)
        self.rng = random.Random(seed + 1)
        self.env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id),
                        ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1')
        self.t0_ns = time.perf_counter_ns()
        self.tally = SoakTally()
        ths = sorted({int(self.stale_timeout * 1e9), int(self.sensor_timeout * 1e9)})
        self.stall = StallTally(thresholds_ns=ths)
        self.children = {}          # name -> Child (the graph)
        self.engages = []           # (record, Child) running
        self.engage_runs = []       # dicts of finished engage runs
        self.crashes = []
        self.restarts = 0
        self.scheduling = False
        self.next_index = 0
        self.supervisor_started = 0.0   # the newest supervisor process started [s]
        self.soak_start = None
        self.aborted = None
        self.monitor = self.executor = self.context = None

    # --- spinning ---

    def spin_for(self, condition, timeout):
        """
        Spin the monitor until ``condition()`` or ``timeout`` s; return ``condition()``.

        A steady-clock timer runs :meth:`poll` every POLL_PERIOD and ends the
        wait once the condition holds, a signal arrived or the run was aborted.

        :raises Stopped: a signal arrived
        """
        done = Future()

        def check():
            self.poll()
            if not done.done() and (condition() or self.stopped.done() or self.aborted):
                done.set_result(True)
        timer = self.monitor.create_timer(POLL_PERIOD, check,
                                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        try:
            spin_until_complete(self.executor, self.context, done, timeout_sec=timeout)
        finally:
            self.monitor.destroy_timer(timer)
        if self.stopped.done():
            raise Stopped(self.stopped.result())
        return bool(condition())

    def poll(self):
        """Housekeeping every tick: crashes, engage exits, overdue answers, the schedule."""
        now = self.monitor.now()
        for name, child in list(self.children.items()):
            if child.exited.is_set() and not child.expected_exit and not child.reported:
                child.reported = True
                self.crashes.append({'t': child.exit_s, 'name': name, 'rc': child.returncode,
                                     'tail': child.tail(), 'phase': self.tally.phase})
                if name in ('bringup', 'supervisor'):
                    self.tally.restarted(now)
                    self.supervisor_started = now
                if name in ('bringup', 'plant_sim'):
                    self.stall.interrupt()
                if self.restarts < MAX_RESTARTS:
                    self.restarts += 1
                    child.close()
                    self.children[name] = Child(name, child.argv, self.env, self.t0_ns)
                else:
                    self.aborted = f'more than {MAX_RESTARTS} crashes'
        for item in list(self.engages):
            record, child = item
            if child.exited.is_set():
                self.engages.remove(item)
                lines = child.output().strip().splitlines()
                run = {'t': record['t'], 'label': record['label'], 'rc': child.returncode,
                       'last_line': lines[-1] if lines else '', 'phase': self.tally.phase,
                       'duration_s': child.exit_s - child.started_s}
                record['engage_rc'] = child.returncode
                self.engage_runs.append(run)
                child.close()
        self.monitor.take_evidence()
        self.tally.expire(now)
        if self.scheduling and not self.tally.pending:
            self._schedule(now)

    def _schedule(self, now):
        fault = self.tally.latched()
        if fault is not None:
            since = fault['last_reset_t'] if fault['last_reset_t'] is not None else fault['t']
            delay = RESET_RETRY if fault['resets'] else RESET_DELAY
            if now - since >= delay and fault['resets'] < 5:
                via = 'engage' if self.rng.random() < ENGAGE_SHARE else 'monitor'
                self.send(Command(RESET, via=via))
                return
        if self.next_index < len(self.schedule):
            offset, command = self.schedule[self.next_index]
            if now - self.soak_start >= offset:
                self.next_index += 1
                self.send(command)

    def send(self, command):
        """Send a command from the monitor or through engage; note it in the tally."""
        now = self.monitor.now()
        if command.via == 'engage':
            argv = [str(ROOT / 'scripts' / 'ros2'), 'run', 'clutch_actuator', 'engage',
                    *engage_argv(command)]
            record = self.tally.sent(now, command, ENGAGE_ANSWER_TIMEOUT)
            record['argv'] = ' '.join(argv[1:])
            self.engages.append((record, Child('engage', argv, self.env, self.t0_ns)))
        else:
            self.tally.sent(now, command, MONITOR_ANSWER_TIMEOUT)
            self.monitor.send(command)

    def state(self):
        """Return the newest supervisor state seen (None: none yet)."""
        return self.tally.state

    # --- the run ---

    def run(self):
        """Run the mode from start to stop; return its figures (also after an error)."""
        result = {'mode': self.mode, 'duration_s': self.duration,
                  'commands_started': {k: ' '.join(shlex.quote(a) for a in v)
                                       for k, v in graph_commands(
                                           self.mode, self.extra_params).items()}}
        self.context = Context()
        rclpy.init(args=[], context=self.context, domain_id=self.domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        try:
            self.monitor = SoakMonitor(self.tally, self.stall, self.t0_ns, self.context)
            self.executor = make_executor(self.context)
            self.executor.add_node(self.monitor)
            if self.monitor_priority:
                result['monitor_priority'] = raise_monitor_priority(self.monitor_priority)
                print(f'{self.mode}: monitor {result["monitor_priority"]}', flush=True)
            try:
                for name, argv in graph_commands(self.mode, self.extra_params).items():
                    self.children[name] = Child(name, argv, self.env, self.t0_ns)
                self._soak(result)
                if not self.aborted:
                    self._final(result)
            except Stopped as err:
                result['stopped'] = f'by {err}'
            except Exception as err:  # report what was measured so far
                result['error'] = f'{type(err).__name__}: {err}'
                result['traceback'] = traceback.format_exc().splitlines()[-8:]
            finally:
                result['stops'] = self._stop_all()
                result.update(self._figures())
        finally:
            if self.executor is not None:
                self.executor.shutdown()
            if self.monitor is not None:
                self.monitor.destroy_node()
            rclpy.try_shutdown(context=self.context)
        return result

    def _soak(self, result):
        if not self.spin_for(self.monitor.ready, STARTUP_TIMEOUT):
            raise RuntimeError(f'the graph did not answer within {STARTUP_TIMEOUT:g} s '
                               f'(joint_states {self.monitor.joint_count}, motor_voltage '
                               f'{self.monitor.voltage_count}, status '
                               f'{self.monitor.latest is not None})')
        result['startup_s'] = self.monitor.now()
        self.soak_start = self.monitor.now()
        self.scheduling = True
        self.spin_for(lambda: False, self.duration)
        self.scheduling = False
        result['soak_s'] = self.monitor.now() - self.soak_start
        result['scheduled'] = len(self.schedule)
        result['schedule_sent'] = self.next_index
        if self.aborted:
            result['aborted'] = self.aborted

    def supervisor_alive(self):
        """Return True while a supervisor reads commands and its status came in the last second."""
        t = self.monitor.last_status_t
        return (t is not None and t > self.supervisor_started and t > self.monitor.now() - 1.0
                and self.monitor.cmd_pub.get_subscription_count() > 0)

    def _drive_for_stop(self):
        """
        Bring the motor into motion for a stop measurement (RESET, LAUNCH); return the state.

        Up to three attempts, each waiting for a live supervisor first (it may
        have crashed and be starting again).
        """
        self.tally.phase = 'final'
        self.spin_for(lambda: not self.tally.pending, ENGAGE_ANSWER_TIMEOUT)
        for _ in range(3):
            if not self.spin_for(self.supervisor_alive, STARTUP_TIMEOUT):
                break
            if self.state() in DRIVEN:
                break
            if self.state() == FAULT:
                self.send(Command(RESET))
                self.spin_for(lambda: self.state() != FAULT, STOP_WINDOW)
            self.spin_for(lambda: self.state() in (DISENGAGED, FAULT), STOP_WINDOW)
            if self.state() == DISENGAGED and self.supervisor_alive():
                self.send(Command(LAUNCH, 80.0))
                self.spin_for(lambda: self.state() in (APPROACH, FAULT), STOP_WINDOW)
        self.monitor.volts = []
        self.spin_for(lambda: False, 0.5)       # the motor is driven now, or not
        return STATE_NAMES.get(self.state())

    def _final(self, result):
        if self.mode == 'processes':
            result['kill'] = self._kill_plant()
        else:
            result['sigterm'] = self._terminate('bringup')

    def _kill_plant(self):
        """SIGKILL the plant while driving; time 0 V and FAULT from here."""
        state = self._drive_for_stop()
        monitor, plant = self.monitor, self.children['plant_sim']
        last_js = monitor.last_joint_s
        monitor.recording = False
        plant.expected_exit = True
        monitor.decided = []
        t_kill_wall = time.time_ns() * 1e-9        # the nodes' clock: system time
        t_kill = monitor.now()
        plant.signal(signal.SIGKILL)
        self.tally.plant_killed = True

        def seen():
            v = voltage_after(t_kill, monitor.volts)
            return v['first_zero_ms'] is not None and self._fault_after(t_kill) is not None
        if self.spin_for(seen, STOP_WINDOW):
            self.spin_for(lambda: False, 0.5)      # does the 0 V hold?
        volts = voltage_after(t_kill, monitor.volts)
        decided = voltage_after(t_kill_wall, monitor.decided)
        fault = self._fault_after(t_kill)
        monitor.volts = monitor.decided = None
        zero = volts['zero_held_ms']
        out = {'state_at_kill': state, 'kill_s': t_kill, 'voltage': volts,
               'decided_zero_held_ms': decided['zero_held_ms'],
               'voltage_before': volts['last_nonzero_before'],
               'driven': volts['last_nonzero_before'] is not None,
               'last_joint_states_before_kill_ms': None if last_js is None else
               (t_kill - last_js) * 1e3,
               'zero_after_last_joint_states_ms': None if zero is None or last_js is None
               else zero + (t_kill - last_js) * 1e3,
               'fault_ms': None if fault is None else (fault[0] - t_kill) * 1e3,
               'fault_detail': None if fault is None else fault[1],
               'plant_rc': plant.returncode,
               'stale_timeout_ms': self.stale_timeout * 1e3,
               'sensor_timeout_ms': self.sensor_timeout * 1e3}
        out['controller'] = self._terminate('controller', drive=False)
        out['supervisor'] = self._terminate('supervisor', drive=False, voltage=False)
        return out

    def _fault_after(self, t0):
        for t, _, to, detail in self.tally.transitions:
            if t >= t0 and to == FAULT:
                return t, detail
        return None

    def _terminate(self, name, drive=True, voltage=True):
        """
        SIGTERM one process; time its exit and (``voltage``) the last motor_voltage.

        :param name: which child
        :param drive: bring the motor into motion first (a LAUNCH)
        :param voltage: report motor_voltage after the signal
        """
        state = self._drive_for_stop() if drive else STATE_NAMES.get(self.state())
        monitor, child = self.monitor, self.children[name]
        if child.exited.is_set():
            return {'already_exited': child.returncode}
        if monitor.volts is None:
            monitor.volts = []
        monitor.recording = False
        child.expected_exit = True
        t_term = monitor.now()
        child.signal(signal.SIGTERM)
        exited = self.spin_for(child.exited.is_set, 2 * STOP_WINDOW)
        if exited:
            self.spin_for(lambda: False, 0.3)     # what was on its way
        else:
            child.signal(signal.SIGKILL)
            child.exited.wait(5.0)
        volts = voltage_after(t_term, monitor.volts) if voltage else None
        monitor.volts = None
        return {'state_at_sigterm': state, 'voltage': volts,
                'voltage_before': volts and volts['last_nonzero_before'],
                'driven': bool(volts) and volts['last_nonzero_before'] is not None,
                'rc': child.returncode,
                'exit_ms': None if child.exit_s is None else (child.exit_s - t_term) * 1e3,
                'needed_sigkill': not exited, 'tail': child.tail(8)}

    def _stop_all(self):
        """End every process of the run; return how each ended. Never raises."""
        self.scheduling = False
        out = {}
        for child in [c for _, c in self.engages] + list(self.children.values()):
            child.terminate()           # all at once; then wait for each
        for record, child in self.engages:
            how = child.stop(3.0)
            self.engage_runs.append({'t': record['t'], 'label': record['label'],
                                     'rc': child.returncode, 'last_line': how,
                                     'phase': 'stopped at the end', 'duration_s': None})
            child.close()
        self.engages = []
        for name, child in self.children.items():
            try:
                out[name] = child.stop(5.0)
            except Exception as err:  # the others still get theirs
                out[name] = f'{type(err).__name__}: {err}'
        return out

    def _figures(self):
        tally = self.tally.figures(self.sensor_timeout, shared_process=self.mode == 'bringup')
        runs = collections.Counter(r['rc'] for r in self.engage_runs
                                   if r['phase'] != 'stopped at the end')
        examples = {}
        for r in self.engage_runs:
            examples.setdefault(str(r['rc']), f'{r["label"]}: {r["last_line"]}')
        errors = self.monitor.errors if self.monitor is not None else []
        return {'tally': tally, 'crashes': self.crashes, 'restarts': self.restarts,
                'stall': self.stall.figures(self.t0_ns),
                'engage_runs': {'count': sum(runs.values()),
                                'exit_codes': {str(k): v for k, v in sorted(runs.items(),
                                                                            key=str)},
                                'examples': examples},
                'rosout_errors': {'count': self.monitor.error_count if self.monitor else 0,
                                  'first': [{'t': t, 'level': lv, 'logger': n, 'msg': m}
                                            for t, lv, n, m in errors[:10]]},
                'transitions': [(t, STATE_NAMES.get(a), STATE_NAMES.get(b), d)
                                for t, a, b, d in self.tally.transitions][:500],
                'commands': self.tally.commands[:2000]}


# --- the report -----------------------------------------------------------------

def _line(label, value):
    print(f'  {label:<48} {value}')


def _ms(value):
    return 'n/a' if value is None else f'{value:.1f} ms'


def print_run(r):
    """Print the figures of one run mode."""
    t = r['tally']
    what = 'the graph in one process' if r['mode'] == 'bringup' else \
        'plant_sim, controller, supervisor as three processes'
    print(f'\n[{r["mode"]}] {what}')
    for name, cmd in r['commands_started'].items():
        _line(f'started {name}', cmd)
    if 'startup_s' in r:
        _line('up after (joint_states, motor_voltage, status)', f'{r["startup_s"]:.1f} s')
    for key in ('error', 'aborted', 'stopped'):
        if key in r:
            _line(key.upper(), r[key])
    for row in r.get('traceback', []):
        print(f'        | {row}')
    if 'soak_s' in r:
        _line('soak', f'{r["soak_s"]:.1f} s, {r["schedule_sent"]} of {r["scheduled"]} scheduled '
              f'commands sent')
    _line('commands sent (monitor / engage)',
          f'{t["sent"]} ({t["by_via"].get("monitor", 0)} / {t["by_via"].get("engage", 0)})')
    _line('answered: accepted / rejected / outcome unseen',
          f'{t["answered"]}: {t["accepted"]} / {t["rejected"]} / {t["unseen"]}')
    _line('unanswered (no status within the timeout)', f'{t["unanswered"]}'
          + (f', {t["pending"]} still waiting at the end' if t['pending'] else ''))
    if t['foreign_answers'] or t['supervisor_count_resets']:
        _line('answers with no command waiting / count resets',
              f'{t["foreign_answers"]} / {t["supervisor_count_resets"]}')
    for detail, n in list(t['rejections'].items())[:12]:
        _line(f'  rejected {n}x', detail)
    e = r['engage_runs']
    _line('engage runs, exit codes (0 ok, 1 rejected, 3 fault, 4 timeout, 6 replaced or canceled)',
          f'{e["count"]}: ' + ', '.join(f'{k}: {v}' for k, v in e['exit_codes'].items()))
    for rc, text in e['examples'].items():
        _line(f'  e.g. exit {rc}', text[:110])
    _line('engagements completed (LAUNCH reached ENGAGED)',
          f'{t["engagements_completed"]} ({t["launches_accepted"]} of {t["launches_sent"]} '
          f'LAUNCH accepted)')
    _line('FAULTs latched', str(len(t['faults'])))
    for f in t['faults']:
        cleared = (f'cleared by {f["cleared_by"]} {f["cleared_t"] - f["t"]:.1f} s later'
                   if f['cleared_t'] is not None else
                   f'not cleared ({f["resets"]} RESET sent)')
        _line(f'  {f["t"]:7.1f} s {f["name"]} ({f["code"]}) in {f["before"]}, {f["phase"]}',
              f'{f["detail"]}')
        _line('', f'-> {f["verdict"]}: {f["why"]}; {cleared}')
    _line('crashes (a node process exited)', str(len(r['crashes'])))
    shown = set()
    for c in r['crashes']:
        last = c['tail'][-1] if c['tail'] else '(no output)'
        _line(f'  {c["t"]:7.1f} s {c["name"]}', f'exit code {c["rc"]} ({c["phase"]}): {last}')
        if last not in shown:
            shown.add(last)
            for row in c['tail'][-8:-1]:
                print(f'        | {row[:150]}')
    s = r['stall']
    _line('longest stall: joint_states arrivals / stamps',
          f'{s["max_recv_gap_ms"]:.1f} / {s["max_stamp_gap_ms"]:.1f} ms '
          f'({s["samples"]} samples)')
    for th, c in s['gaps_over'].items():
        _line(f'  gaps over {th}: arrivals / stamps', f'{c["arrivals"]} / {c["stamps"]}')
    _line('ERROR / FATAL records on /rosout', str(r['rosout_errors']['count']))
    for e in r['rosout_errors']['first'][:5]:
        print(f'        {e["t"]:7.1f} s [{e["logger"]}] {e["msg"][:140]}')
    if 'kill' in r:
        k = r['kill']
        v = k['voltage']
        share = v['zero_share_before']
        _line('plant SIGKILL while', f'{k["state_at_kill"]}, the motor at '
              f'{_fmt(k["voltage_before"])} V' + ('' if k['driven'] else
                                                  ' (not driven: 0 V not measured)') +
              ('' if share is None else f'; 0.0 in {100 * share:.0f} % of the '
               f'{v["before"]} motor_voltage before'))
        _line('  kill -> 0.0 V held on motor_voltage',
              f'{_ms(v["zero_held_ms"])}, first 0.0 after {_ms(v["first_zero_ms"])} '
              f'(controller.stale_timeout {k["stale_timeout_ms"]:g} ms; the last joint_states '
              f'came {_ms(k["last_joint_states_before_kill_ms"])} before the kill; the first '
              f'motor_voltage after it, of any value, after {_ms(v["first_after_ms"])})')
        _line('  kill -> 0.0 V decided by the controller',
              f'{_ms(k.get("decided_zero_held_ms"))} (the stamp of its controller_state, '
              f'on the system clock; the rest of the figure above is delivery to here)')
        _line('  kill -> FAULT on engagement_status',
              f'{_ms(k["fault_ms"])} (supervisor.sensor_timeout {k["sensor_timeout_ms"]:g} ms): '
              f'{k["fault_detail"]}')
        for name in ('controller', 'supervisor'):
            _print_term(f'  then SIGTERM {name}', k[name])
    if 'sigterm' in r:
        _print_term('bringup SIGTERM', r['sigterm'])
    _line('how the processes ended', '; '.join(f'{k}: {v}' for k, v in r['stops'].items()))


def _fmt(value):
    return 'n/a' if value is None else f'{value:.3f}'


def _print_term(label, s):
    if 'already_exited' in s:
        _line(label, f'not measured: it had exited already with {s["already_exited"]}')
        return
    v = s['voltage']
    ended = f'exit {s["rc"]} after {_ms(s["exit_ms"])}' + \
        (' (needed SIGKILL)' if s['needed_sigkill'] else '')
    if v is None:
        _line(f'{label} (while {s["state_at_sigterm"]})', ended)
        return
    _line(f'{label} (while {s["state_at_sigterm"]}, {_fmt(s["voltage_before"])} V)',
          f'0.0 V held after {_ms(v["zero_held_ms"])} (first 0.0 after '
          f'{_ms(v["first_zero_ms"])}), last motor_voltage after {_ms(v["last_ms"])} reading '
          f'{_fmt(v["last_value"])} V; {ended}')


def targets(r):
    """
    Return the rows ``(figure, measured, target, verdict)`` of one run against issue 10.

    :param r: figures of a run
    """
    t = r['tally']
    rows = [('crashes', str(len(r['crashes'])), '0', not r['crashes'])]
    soak = [f for f in t['faults'] if f['phase'] == 'soak']
    if r['mode'] == 'bringup':
        rows.append(('FAULTs', str(len(t['faults'])), '0', not t['faults']))
    else:
        true = sum(f['verdict'] == 'true' for f in soak)
        cleared = sum(f['cleared_by'] == 'RESET' for f in soak)
        rows.append(('FAULTs during the soak with a true reason', f'{true} of {len(soak)}',
                     'all', true == len(soak)))
        rows.append(('FAULTs during the soak cleared by RESET', f'{cleared} of {len(soak)}',
                     'all', cleared == len(soak)))
    rows.append(('engagements completed', f'{t["engagements_completed"]} of '
                 f'{t["launches_accepted"]} LAUNCH accepted', '-', None))
    rows.append(('longest joint_states gap (arrivals / stamps)',
                 f'{r["stall"]["max_recv_gap_ms"]:.1f} / {r["stall"]["max_stamp_gap_ms"]:.1f} ms',
                 '-', None))
    if 'kill' in r:
        k = r['kill']
        zero, fault = k['voltage']['zero_held_ms'], k['fault_ms']
        if k['driven']:
            rows.append(('killed plant -> 0 V (from outside)', _ms(zero),
                         f'<= {k["stale_timeout_ms"]:g} ms',
                         zero is not None and zero <= k['stale_timeout_ms']))
        else:
            rows.append(('killed plant -> 0 V (from outside)',
                         f'not measured: 0 V before, {k["state_at_kill"]}',
                         f'<= {k["stale_timeout_ms"]:g} ms', None))
        rows.append(('killed plant -> FAULT (from outside)',
                     _ms(fault) + ('' if k['driven'] else f' (in {k["state_at_kill"]})'),
                     f'<= {k["sensor_timeout_ms"]:g} ms',
                     fault is not None and fault <= k['sensor_timeout_ms']))
    s = r.get('sigterm')
    if s is not None and 'already_exited' not in s:
        v = s['voltage']
        rows.append(('SIGTERM -> last motor_voltage reads', f'{_fmt(v["last_value"])} V after '
                     f'{_ms(v["last_ms"])}' + ('' if s['driven'] else ' (not driven)'),
                     '0.0 V', v['last_value'] == 0.0))
        rows.append(('SIGTERM -> 0.0 V held', _ms(v['zero_held_ms']), '-', None))
        rows.append(('SIGTERM -> exit', f'{_ms(s["exit_ms"])}, code {s["rc"]}', 'code 0',
                     s['rc'] == 0))
    return rows


def print_targets(results):
    """Print the summary table of every run against the targets."""
    print('\nsummary against the targets of issue 10')
    print(f'| {"run":<9} | {"figure":<44} | {"measured":<30} | {"target":<10} | verdict |')
    print(f'|{"-" * 11}|{"-" * 46}|{"-" * 32}|{"-" * 12}|---------|')
    for r in results:
        for figure, measured, target, met in targets(r):
            verdict = '' if met is None else 'met' if met else 'NOT MET'
            print(f'| {r["mode"]:<9} | {figure:<44} | {measured:<30} | {target:<10} | '
                  f'{verdict:<7} |')


def _clean(value):
    """Make figures JSON-safe: NaN and inf become None, tuples lists, keys strings."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    return value


# --- main -----------------------------------------------------------------------

def build_parser():
    """Return the argument parser."""
    parser = argparse.ArgumentParser(
        prog='bench_soak', description='Soak the real-time graph under CPU load with valid and '
        'invalid commands; print figures against the targets of issue 10 (asserts nothing).')
    parser.add_argument('--duration', type=float, default=DEFAULT_DURATION, metavar='SECONDS',
                        help=f'soak time per run mode (default {DEFAULT_DURATION:g} s)')
    parser.add_argument('--quick', action='store_true',
                        help=f'smoke run: {QUICK_DURATION:g} s per run mode (about 90 s in all)')
    parser.add_argument('--mode', choices=('both',) + MODES, default='both',
                        help='bringup (one process), processes (three), or both (default)')
    parser.add_argument('--seed', type=int, default=1, help='RNG seed of the commands (default 1)')
    parser.add_argument('--load', type=int, default=None, metavar='N',
                        help='busy processes of the load generator (default: one per core; '
                        '0: none)')
    parser.add_argument('--domain-id', type=int, default=None,
                        help='ROS_DOMAIN_ID of the run (default: random in 150-229)')
    parser.add_argument('--params-file', action='append', default=[], metavar='FILE',
                        help='a params file the nodes get after the shipped one, which '
                             'overrides it (repeatable), e.g. config/soak_realtime.yaml')
    parser.add_argument('--monitor-priority', type=int, default=0, metavar='N',
                        help="SCHED_FIFO priority of the bench's own monitor (1-99; default 0: "
                             'normal priority); with a realtime params file, so that the '
                             'figures measured from outside do not queue behind the load')
    parser.add_argument('--json', metavar='FILE', help='also write the figures to FILE as JSON')
    return parser


def main(argv=None):
    """Parse the options, run the modes, print the figures; return the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    duration = QUICK_DURATION if args.quick else args.duration
    if not (math.isfinite(duration) and duration > 0.0):
        parser.error(f'--duration {args.duration!r}: expected a positive number of seconds')
    if args.load is not None and args.load < 0:
        parser.error(f'--load {args.load}: expected 0 or more processes')
    if not 0 <= args.monitor_priority <= 99:
        parser.error(f'--monitor-priority {args.monitor_priority}: expected 0 to 99')
    if args.domain_id is not None and not 0 <= args.domain_id <= 232:
        parser.error(f'--domain-id {args.domain_id}: expected 0 to 232')
    extra_params = [os.path.abspath(p) for p in args.params_file]
    try:
        timeouts = read_timeouts(ROOT / PARAMS_FILE, *extra_params)
    except ValueError as err:
        print(f'bench_soak: error: {err}', file=sys.stderr)
        return 2
    domain_id = args.domain_id if args.domain_id is not None else random.randint(150, 229)
    os.environ['ROS_DOMAIN_ID'] = str(domain_id)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    stopped, _ = stop_future_on_signals((signal.SIGINT, signal.SIGTERM, signal.SIGHUP))
    modes = MODES if args.mode == 'both' else (args.mode,)
    load = LoadGenerator(args.load)
    print('bench_soak: the real-time graph under load with valid and invalid commands '
          '(figures only, no assertions)')
    print(f'command: {" ".join(shlex.quote(a) for a in [sys.executable] + sys.argv)}')
    avg = os.getloadavg()
    print(f'os.cpu_count(): {os.cpu_count()}, load average at start: {avg[0]:.2f} {avg[1]:.2f} '
          f'{avg[2]:.2f}; ROS_DOMAIN_ID={domain_id}, LOCALHOST discovery, '
          f'RMW_IMPLEMENTATION={os.environ.get("RMW_IMPLEMENTATION", "(default)")}')
    print(f'soak {duration:g} s per run mode ({", ".join(modes)}), an engagement every '
          f'{ENGAGEMENT_PERIOD:g} s, seed {args.seed}; load: {load.n} busy process(es) at '
          f'normal priority; parent-death signal: {"setpriv" if PDEATHSIG else "none"}')
    print(f'from {" + ".join([PARAMS_FILE] + extra_params)}: '
          f'controller.stale_timeout {timeouts[0] * 1e3:g} ms, '
          f'supervisor.sensor_timeout {timeouts[1] * 1e3:g} ms '
          f'({", ".join(f"{k}: {v}" for k, v in timeouts[2].items())})')
    differ = install_differs()
    if differ:
        print(f'note: install/ differs from the source tree in {", ".join(differ[:6])}'
              f'{" ..." if len(differ) > 6 else ""}; the nodes run the installed copy '
              f'(make setup updates it)')
    results = []
    code = 0
    try:
        if load.n:
            load.start()
        for mode in modes:
            run = SoakRun(mode, duration, args.seed, domain_id, timeouts[:2], stopped,
                          extra_params, args.monitor_priority)
            results.append(run.run())
            if 'stopped' in results[-1]:
                code = 130
                break
        if load.n:
            share = load.cpu_share()
            print(f'\nload generator: {len(share)} busy process(es) got '
                  + ', '.join(f'{s:.0f} %' for s in share) + ' of a core')
    finally:
        load.stop()
    for r in results:
        print_run(r)
    if results:
        print_targets(results)
    if code:
        print('bench_soak: stopped by a signal; the figures above are those of the finished '
              'runs', file=sys.stderr)
    if args.json:
        doc = {'duration_s': duration, 'seed': args.seed, 'domain_id': domain_id,
               'load_processes': load.n, 'params_files': [PARAMS_FILE] + extra_params,
               'stale_timeout_s': timeouts[0],
               'sensor_timeout_s': timeouts[1], 'install_differs': differ,
               'runs': results, 'targets': {r['mode']: [dict(zip(
                   ('figure', 'measured', 'target', 'met'), row)) for row in targets(r)]
                   for r in results}}
        with open(args.json, 'w') as f:
            json.dump(_clean(doc), f, indent=1)
        print(f'figures written to {args.json}')
    return code


if __name__ == '__main__':
    sys.exit(main())
