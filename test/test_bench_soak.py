# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""The soak benchmark's own logic on made-up data: schedule, tallies, verdicts. No processes."""

import importlib
import math
from pathlib import Path
import random
import sys

from clutch_actuator.core.supervisor import Fault
from clutch_actuator.nodes import realtime
from clutch_actuator_interfaces.msg import EngagementCommand, EngagementStatus
import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / 'bench'))
try:
    bench_soak = importlib.import_module('bench_soak')
finally:
    sys.path.remove(str(ROOT / 'bench'))
classify_fault, Command, engage_argv = (bench_soak.classify_fault, bench_soak.Command,
                                        bench_soak.engage_argv)
make_schedule, read_timeouts, voltage_after = (bench_soak.make_schedule,
                                               bench_soak.read_timeouts, bench_soak.voltage_after)
SoakTally, StallTally = bench_soak.SoakTally, bench_soak.StallTally

MS = 1_000_000          # ns
DEFINED = {EngagementCommand.DISENGAGE, EngagementCommand.LAUNCH, EngagementCommand.HOLD,
           EngagementCommand.RESET}


def status(state, count, accepted=True, detail='', fault_code=0):
    return EngagementStatus(state=state, command_count=count, command_accepted=accepted,
                            detail=detail, fault_code=fault_code)


# --- the schedule --------------------------------------------------------------

def test_the_same_seed_gives_the_same_schedule_and_another_seed_another():
    a = make_schedule(random.Random(7), 600.0)
    b = make_schedule(random.Random(7), 600.0)
    c = make_schedule(random.Random(8), 600.0)
    assert [(t, cmd.label, cmd.via) for t, cmd in a] == [(t, cmd.label, cmd.via) for t, cmd in b]
    assert [cmd.label for _, cmd in a] != [cmd.label for _, cmd in c]


def test_every_cycle_starts_with_a_valid_launch_and_releases_at_15_s():
    duration = 1800.0
    schedule = make_schedule(random.Random(3), duration)
    times = [t for t, _ in schedule]
    assert times == sorted(times) and 0.0 <= times[0] and times[-1] < duration
    cycles = int(duration // bench_soak.ENGAGEMENT_PERIOD)
    for k in range(cycles):
        start = k * bench_soak.ENGAGEMENT_PERIOD
        cycle = [(t - start, cmd) for t, cmd in schedule
                 if start <= t < start + bench_soak.ENGAGEMENT_PERIOD]
        first_t, first = cycle[0]
        assert first_t == 0.0 and first.code == EngagementCommand.LAUNCH
        assert math.isfinite(first.torque) and 0.0 <= first.torque <= 110.0
        assert first.engage_time == 0.0 or 0.3 <= first.engage_time <= 2.0
        assert first.wait == (first.via == 'engage')
        assert (bench_soak.RELEASE_AT, EngagementCommand.DISENGAGE) in \
            [(t, cmd.code) for t, cmd in cycle]
        between = [cmd for t, cmd in cycle if 0.0 < t < bench_soak.RELEASE_AT]
        assert bench_soak.NOISE_COUNT[0] <= len(between) <= bench_soak.NOISE_COUNT[1] + 1


def test_the_schedule_holds_every_kind_of_invalid_command_and_uses_engage():
    schedule = make_schedule(random.Random(1), 1800.0)
    commands = [cmd for _, cmd in schedule]
    torques = {cmd.torque for cmd in commands if cmd.code == EngagementCommand.LAUNCH}
    times = {cmd.engage_time for cmd in commands if cmd.code == EngagementCommand.LAUNCH}
    assert any(math.isnan(x) for x in torques) and any(math.isnan(x) for x in times)
    assert {math.inf, -math.inf, 1e6, 1e308, -5.0} <= torques
    assert {math.inf, -math.inf, 1e6, -1.0, 0.01} <= times
    assert set(bench_soak.UNDEFINED_CODES) <= {cmd.code for cmd in commands}
    assert DEFINED <= {cmd.code for cmd in commands}
    via = [cmd.via for cmd in commands]
    assert 0.15 < via.count('engage') / len(via) < 0.45
    # What goes through engage is what engage can send; the rest from the monitor.
    assert all(engage_argv(cmd) is not None for cmd in commands if cmd.via == 'engage')


def test_engage_argv_is_what_a_user_types_and_none_where_engage_refuses():
    launch = Command(EngagementCommand.LAUNCH, 80.0, 1.5, via='engage', wait=True)
    assert engage_argv(launch) == ['--torque', '80', '--time', '1.5', '--timeout',
                                   f'{bench_soak.ENGAGE_WAIT_TIMEOUT:g}']
    assert engage_argv(Command(EngagementCommand.LAUNCH, 0.0, 0.0), timeout=3.0) == \
        ['--launch', '--timeout', '3', '--no-wait']
    assert engage_argv(Command(EngagementCommand.LAUNCH, 1e6))[:2] == ['--torque', '1e+06']
    for code, flag in ((EngagementCommand.DISENGAGE, '--release'),
                       (EngagementCommand.HOLD, '--hold'), (EngagementCommand.RESET, '--reset')):
        assert engage_argv(Command(code))[0] == flag
    for torque, engage_time in ((math.nan, 0.0), (math.inf, 0.0), (-5.0, 0.0), (80.0, -1.0),
                                (80.0, math.nan)):
        assert engage_argv(Command(EngagementCommand.LAUNCH, torque, engage_time)) is None
    assert engage_argv(Command(42)) is None
    assert Command(42).label == 'code 42'
    assert Command(EngagementCommand.LAUNCH, math.nan, 0.0).label == 'LAUNCH torque=nan time=0'


# --- the tally of statuses -----------------------------------------------------

def test_answers_go_to_the_command_sent_and_rejections_keep_their_detail():
    tally = SoakTally()
    assert tally.status(0.0, status(EngagementStatus.DISENGAGED, 5)) is None   # history
    tally.sent(1.0, Command(EngagementCommand.HOLD), timeout=5.0)
    tally.status(1.2, status(EngagementStatus.DISENGAGED, 6, False,
                             'rejected: nothing to hold in DISENGAGED'))
    tally.sent(2.0, Command(EngagementCommand.LAUNCH, 80.0), timeout=5.0)
    tally.status(2.1, status(EngagementStatus.APPROACH, 7, True, 'approach'))
    tally.status(2.2, status(EngagementStatus.APPROACH, 7, True, 'approach'))   # steady
    tally.status(8.0, status(EngagementStatus.SLIPPING, 7))
    tally.status(9.0, status(EngagementStatus.ENGAGED, 7))
    tally.sent(10.0, Command(EngagementCommand.LAUNCH, math.nan), timeout=5.0)
    tally.status(10.5, status(EngagementStatus.ENGAGED, 8, False,
                              'rejected: target_torque nan is not finite'))
    f = tally.figures(sensor_timeout=0.05)
    assert (f['sent'], f['answered'], f['accepted'], f['rejected']) == (3, 3, 1, 2)
    assert f['rejections'] == {'rejected: nothing to hold in DISENGAGED': 1,
                               'rejected: target_torque nan is not finite': 1}
    assert f['engagements_completed'] == 1
    assert (f['launches_sent'], f['launches_accepted']) == (2, 1)
    assert f['per_command']['HOLD'] == {'rejected': 1}
    assert f['faults'] == [] and f['foreign_answers'] == 0
    answered = tally.commands[1]
    assert answered['outcome'] == 'accepted' and answered['answer_s'] == pytest.approx(0.1)
    assert answered['state'] == 'DISENGAGED'


def test_overdue_jumped_and_foreign_answers_are_told_apart():
    tally = SoakTally()
    tally.status(0.0, status(EngagementStatus.DISENGAGED, 0))
    tally.sent(1.0, Command(EngagementCommand.RESET), timeout=2.0)
    tally.expire(2.9)
    assert tally.commands[0]['outcome'] == 'pending'
    tally.expire(3.0)
    assert tally.commands[0]['outcome'] == 'unanswered' and not tally.pending
    tally.status(3.5, status(EngagementStatus.DISENGAGED, 1))        # late, or someone else's
    tally.sent(4.0, Command(7), timeout=2.0)
    tally.sent(4.1, Command(EngagementCommand.RESET), timeout=2.0)
    tally.status(4.2, status(EngagementStatus.DISENGAGED, 3, True, 'reset: no fault latched'))
    f = tally.figures(0.05)
    assert f['foreign_answers'] == 1 and f['unanswered'] == 1
    assert [c['outcome'] for c in tally.commands] == ['unanswered', 'unseen', 'accepted']


def test_a_fault_cleared_by_reset_and_one_ended_by_a_crash():
    tally = SoakTally()
    tally.status(0.0, status(EngagementStatus.APPROACH, 1))
    latched = tally.status(3.0, status(EngagementStatus.FAULT, 1, True,
                                       'FAULT STALE_SENSORS: joint_states 63 ms old',
                                       Fault.STALE_SENSORS))
    assert latched is not None and tally.latched() is latched
    assert latched['name'] == 'STALE_SENSORS' and latched['before'] == 'APPROACH'
    tally.sent(3.5, Command(EngagementCommand.LAUNCH), timeout=5.0)
    tally.status(3.6, status(EngagementStatus.FAULT, 2, False, 'rejected: a fault is latched'))
    tally.sent(4.0, Command(EngagementCommand.RESET), timeout=5.0)
    tally.status(4.1, status(EngagementStatus.RELEASING, 3, True, 'fault reset'))
    assert latched['cleared_by'] == 'RESET' and latched['cleared_t'] == 4.1
    assert latched['reset_t'] == 4.0 and latched['resets'] == 1 and tally.latched() is None
    second = tally.status(9.0, status(EngagementStatus.FAULT, 3, True, 'FAULT TRACKING: ...',
                                      Fault.TRACKING))
    tally.sent(10.0, Command(EngagementCommand.RESET), timeout=5.0)
    tally.restarted(10.2)          # the supervisor died on the RESET
    assert second['cleared_by'] == 'crash' and tally.commands[-1]['outcome'] == 'unanswered'
    tally.status(15.0, status(EngagementStatus.DISENGAGED, 0))      # the new supervisor
    f = tally.figures(0.05)
    assert [x['cleared_by'] for x in f['faults']] == ['RESET', 'crash']
    assert f['supervisor_crashes_seen'] == 1 and f['foreign_answers'] == 0
    assert f['faults'][1]['verdict'] == 'not checked'


def test_a_count_that_goes_down_is_a_new_supervisor():
    tally = SoakTally()
    tally.status(0.0, status(EngagementStatus.DISENGAGED, 4))
    tally.status(1.0, status(EngagementStatus.FAULT, 4, fault_code=Fault.STALE_SENSORS))
    tally.sent(2.0, Command(EngagementCommand.RESET), timeout=5.0)
    tally.status(6.0, status(EngagementStatus.DISENGAGED, 1, True, 'reset: no fault latched'))
    f = tally.figures(0.05)
    assert f['supervisor_count_resets'] == 1
    assert f['faults'][0]['cleared_by'] == 'restart'     # not the RESET: it met no fault
    assert tally.commands[0]['outcome'] == 'accepted'


# --- stalls and verdicts ---------------------------------------------------------

def test_stall_tally_keeps_the_largest_gaps_and_the_evidence_before_a_fault():
    stall = StallTally(thresholds_ns=(10 * MS, 50 * MS))
    recv = stamp = 0
    for _ in range(100):
        recv += MS
        stamp += MS
        stall.add(recv, stamp)
    recv += 70 * MS                 # the plant published nothing for 60 ms ...
    stamp += 60 * MS
    stall.add(recv, stamp)
    recv += 2 * MS
    stall.add(recv, stamp)          # ... and a repeated stamp
    f = stall.figures(t0_ns=0)
    assert f['samples'] == 102
    assert f['max_recv_gap_ms'] == pytest.approx(70.0)
    assert f['max_stamp_gap_ms'] == pytest.approx(60.0)
    assert f['max_recv_gap_at_s'] == pytest.approx(0.170)
    assert f['stamps_not_increasing'] == 1
    assert f['gaps_over'] == {'10 ms': {'arrivals': 1, 'stamps': 1},
                              '50 ms': {'arrivals': 1, 'stamps': 1}}
    ev = stall.evidence(recv + MS, stamp + 3 * MS, window_ns=500 * MS)
    assert ev['recv_gap_ms'] == pytest.approx(70.0) and ev['stamp_gap_ms'] == pytest.approx(60.0)
    late = stall.evidence(recv + 2000 * MS, stamp + 5 * MS, window_ns=500 * MS)
    assert late['recv_gap_ms'] == pytest.approx(2000.0)      # the gap still open
    assert late['stamp_gap_ms'] == pytest.approx(5.0)
    stall.interrupt()               # the plant's process died: no gap across the restart
    stall.add(recv + 9000 * MS, stamp + 9000 * MS)
    assert stall.figures(0)['max_recv_gap_ms'] == pytest.approx(70.0)


def _fault(code=Fault.STALE_SENSORS, killed=False, stamp_gap=None, recv_gap=None):
    evidence = None if stamp_gap is None else {'stamp_gap_ms': stamp_gap,
                                               'recv_gap_ms': recv_gap, 'samples': 10}
    return {'code': int(code), 'name': Fault(code).name, 'plant_killed': killed,
            'evidence': evidence}


def test_classify_fault_tells_true_from_spurious_stale_sensors():
    assert classify_fault(_fault(killed=True), 0.05)[0] == 'true'
    verdict, why = classify_fault(_fault(stamp_gap=80.0, recv_gap=85.0), 0.05)
    assert verdict == 'true' and '80.0 ms' in why
    verdict, why = classify_fault(_fault(stamp_gap=12.0, recv_gap=300.0), 0.05)
    assert verdict == 'spurious' and '12.0 ms' in why and '300.0 ms' in why
    # In bringup the plant's silence is the supervisor's own process stalling.
    assert classify_fault(_fault(stamp_gap=80.0, recv_gap=85.0), 0.05,
                          shared_process=True)[0] == 'spurious'
    assert classify_fault(_fault(), 0.05)[0] == 'not checked'
    assert classify_fault(_fault(Fault.TRACKING, stamp_gap=1.0, recv_gap=1.0),
                          0.05)[0] == 'not checked'


def test_voltage_after_a_kill_finds_the_zero_that_holds_and_what_came_before():
    volts = [(0.990, 3.5), (0.995, 0.0), (0.999, 3.4), (1.004, 3.4), (1.012, 0.0),
             (1.017, 0.0), (1.022, 0.7), (1.027, 0.0), (1.032, 0.0)]
    v = voltage_after(1.0, volts)
    assert v['before'] == 3 and v['after'] == 6
    assert v['last_nonzero_before'] == 3.4
    assert v['zero_share_before'] == pytest.approx(1 / 3)
    assert v['first_after_ms'] == pytest.approx(4.0)
    assert v['first_zero_ms'] == pytest.approx(12.0)
    assert v['zero_held_ms'] == pytest.approx(27.0)     # the 0.7 V at 22 ms breaks the first
    assert v['nonzero_after_zero'] == 1
    assert v['last_ms'] == pytest.approx(32.0) and v['last_value'] == 0.0
    never = voltage_after(1.0, [(0.5, 2.0), (1.5, 2.0)])
    assert never['first_zero_ms'] is None and never['zero_held_ms'] is None
    assert never['last_value'] == 2.0
    idle = voltage_after(1.0, [(0.5, 0.0), (1.5, 0.0)])
    assert idle['last_nonzero_before'] is None and idle['zero_share_before'] == 1.0
    silent = voltage_after(1.0, [(0.5, 2.0)])
    assert silent['after'] == 0 and silent['last_ms'] is None


# --- the params file -------------------------------------------------------------

def test_read_timeouts_from_the_shipped_file_and_from_made_up_ones(tmp_path):
    from clutch_actuator.core.controller import ControllerGains
    from clutch_actuator.core.supervisor import SupervisorConfig
    defaults = (ControllerGains().stale_timeout, SupervisorConfig().sensor_timeout)
    stale, sensor, sources = read_timeouts(ROOT / 'config' / 'clutch_actuator.yaml')
    assert (stale, sensor) == defaults          # the shipped file holds the defaults
    assert all('clutch_actuator.yaml' in v for v in sources.values())
    flat = tmp_path / 'flat.yaml'
    flat.write_text('/**/controller:\n  ros__parameters:\n    controller.stale_timeout: 0.02\n'
                    '/**:\n  ros__parameters:\n    supervisor:\n      sensor_timeout: 0.2\n')
    stale, sensor, sources = read_timeouts(flat)
    assert (stale, sensor) == (0.02, 0.2)
    empty = tmp_path / 'empty.yaml'
    empty.write_text('/**:\n  ros__parameters:\n    lockstep: false\n')
    stale, sensor, sources = read_timeouts(empty)
    assert (stale, sensor) == defaults                  # the nodes' defaults
    assert sources['supervisor.sensor_timeout'].startswith('default')
    bad = tmp_path / 'bad.yaml'
    bad.write_text('- a list\n')
    with pytest.raises(ValueError, match='bad.yaml'):
        read_timeouts(bad)
    with pytest.raises(ValueError, match='missing.yaml'):
        read_timeouts(tmp_path / 'missing.yaml')


def test_targets_table_reads_the_figures():
    tally = SoakTally()
    tally.status(0.0, status(EngagementStatus.DISENGAGED, 0))
    run = {'mode': 'processes', 'crashes': [], 'tally': tally.figures(0.05),
           'stall': StallTally().figures(0),
           'kill': {'driven': True, 'voltage': {'zero_held_ms': 14.0}, 'fault_ms': 48.0,
                    'stale_timeout_ms': 10.0, 'sensor_timeout_ms': 50.0,
                    'state_at_kill': 'APPROACH', 'voltage_before': 4.2}}
    rows = {figure: (measured, met) for figure, measured, _, met in bench_soak.targets(run)}
    assert rows['crashes'] == ('0', True)
    assert rows['FAULTs during the soak with a true reason'] == ('0 of 0', True)
    assert rows['killed plant -> 0 V (from outside)'] == ('14.0 ms', False)
    assert rows['killed plant -> FAULT (from outside)'] == ('48.0 ms', True)
    run['kill']['driven'] = False
    rows = {figure: (measured, met) for figure, measured, _, met in bench_soak.targets(run)}
    assert rows['killed plant -> 0 V (from outside)'][1] is None     # nothing to measure


def test_a_later_params_file_overrides_the_timeouts_and_reaches_every_node(tmp_path):
    overlay = tmp_path / 'overlay.yaml'
    overlay.write_text('/**/supervisor:\n  ros__parameters:\n    supervisor:\n'
                       '      sensor_timeout: 0.25\n')
    stale, sensor, sources = read_timeouts(ROOT / 'config' / 'clutch_actuator.yaml', overlay)
    assert sensor == 0.25 and sources['supervisor.sensor_timeout'] == str(overlay)
    assert 'clutch_actuator.yaml' in sources['controller.stale_timeout']
    for mode in ('bringup', 'processes'):
        for argv in bench_soak.graph_commands(mode, [overlay]).values():
            files = [argv[i + 1] for i, a in enumerate(argv) if a == '--params-file']
            assert files == [bench_soak.PARAMS_FILE, str(overlay)]


def test_the_monitor_priority_is_refused_with_a_reason_not_an_exception(monkeypatch):
    calls = []

    def refuse(tid, policy, param):
        calls.append((tid, policy, param.sched_priority))
        raise PermissionError(1, 'Operation not permitted')
    monkeypatch.setattr(bench_soak.os, 'sched_setscheduler', refuse)
    text = bench_soak.raise_monitor_priority(60)
    assert text.startswith('refused (Operation not permitted)')
    assert calls and calls[0][1:] == (bench_soak.os.SCHED_FIFO, 60)
    assert bench_soak.CHILD_SCHEDULING == []        # refused: the children are left alone


def test_a_thread_refusing_fifo_is_counted_and_the_children_still_run_at_normal(monkeypatch):
    def refuse_others(tid, policy, param):
        if tid != 0:
            raise PermissionError(1, 'Operation not permitted')
    monkeypatch.setattr(bench_soak.os, 'sched_setscheduler', refuse_others)
    monkeypatch.setattr(realtime, '_thread_ids', lambda: [100, 101])
    monkeypatch.setattr(bench_soak, 'CHILD_SCHEDULING', [])
    assert bench_soak.raise_monitor_priority(60) == (
        'SCHED_FIFO 60 on 1 of 2 threads, the others refused (Operation not permitted) '
        '(processes it starts: chrt --other 0)')
    # the monitor's own thread is SCHED_FIFO: what it starts must not inherit that
    assert bench_soak.CHILD_SCHEDULING == ['chrt', '--other', '0']


def test_once_the_monitor_is_fifo_every_child_runs_at_normal_priority(monkeypatch):
    monkeypatch.setattr(bench_soak.os, 'sched_setscheduler', lambda *args: None)
    monkeypatch.setattr(bench_soak, 'CHILD_SCHEDULING', [])
    assert 'SCHED_FIFO 60' in bench_soak.raise_monitor_priority(60)
    assert bench_soak.CHILD_SCHEDULING == ['chrt', '--other', '0']
