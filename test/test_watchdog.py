# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""SilenceMonitor: a silent input told from the checking node's own stall, on made-up time."""

import math

from clutch_actuator.core.watchdog import SilenceMonitor
import pytest

TIMEOUT, PERIOD = 0.1, 0.01


def monitor():
    return SilenceMonitor(TIMEOUT, 2.5 * PERIOD)


def run(m, t0, t1, inputs=True):
    """Check every PERIOD from t0 to t1, feeding an input before each check if asked."""
    verdicts, t = [], t0
    while t < t1 - 1e-12:
        t += PERIOD
        if inputs:
            m.feed(t)
        verdicts.append((t, m.check(t)))
    return t, verdicts


def test_a_steady_input_is_never_silent():
    m = monitor()
    _, verdicts = run(m, 0.0, 1.0)
    assert not any(v.silent or v.deferred for _, v in verdicts)
    assert m.own_stalls == 0


def test_an_input_that_stops_is_silent_after_the_timeout():
    m = monitor()
    t, _ = run(m, 0.0, 0.5)
    stopped = t
    _, verdicts = run(m, t, t + 0.3, inputs=False)
    first = next(when for when, v in verdicts if v.silent)
    assert first - stopped == pytest.approx(TIMEOUT + PERIOD, abs=PERIOD + 1e-9)


def test_with_a_lookahead_the_verdict_comes_within_the_timeout():
    m = monitor()
    t, _ = run(m, 0.0, 0.5)
    stopped = t
    verdicts, now = [], t
    while now < t + 0.3:
        now += PERIOD
        verdicts.append((now, m.check(now, lookahead=PERIOD)))
    first = next(when for when, v in verdicts if v.silent)
    assert TIMEOUT - PERIOD < first - stopped <= TIMEOUT + 1e-9


@pytest.mark.parametrize('lookahead', [math.nan, -0.5, math.inf])
def test_a_nonsense_lookahead_is_harmless(lookahead):
    m = monitor()
    t, _ = run(m, 0.0, 0.5)
    verdict = m.check(t + PERIOD / 2, lookahead=lookahead)
    assert verdict.age == pytest.approx(PERIOD / 2)
    assert not verdict.silent and not verdict.deferred     # NaN, inf, negative: none


def test_the_nodes_own_stall_is_not_silence():
    m = monitor()
    t, _ = run(m, 0.0, 0.5)
    t += 0.3                                    # the node stalled 300 ms
    verdict = m.check(t)                        # the late check: old input, no verdict
    assert verdict.deferred and not verdict.silent and verdict.own_stall == pytest.approx(0.3)
    m.feed(t + 0.001)                           # the queued samples arrive behind it
    _, verdicts = run(m, t, t + 0.5)
    assert not any(v.silent for _, v in verdicts)
    assert m.own_stalls == 1 and m.longest_stall == pytest.approx(0.3)


def test_silence_right_after_an_own_stall_needs_a_whole_timely_timeout():
    m = monitor()
    t, _ = run(m, 0.0, 0.5)
    t += 0.3
    m.check(t)                                  # stalled, and the input is really gone
    _, verdicts = run(m, t, t + 0.3, inputs=False)
    first = next(when for when, v in verdicts if v.silent)
    assert first - t == pytest.approx(TIMEOUT, abs=1e-9)


def test_a_node_that_keeps_stalling_still_detects_a_dead_input():
    m = monitor()
    t, _ = run(m, 0.0, 0.5)
    stopped = t
    silent_at = None
    while silent_at is None and t < stopped + 5.0:
        t += 0.04                               # every check 40 ms late: always an own stall
        if m.check(t).silent:
            silent_at = t
    assert silent_at is not None
    assert silent_at - stopped <= TIMEOUT + m.max_grace + 0.04


def test_no_input_yet_is_silent_only_on_time_and_restart_starts_over():
    m = monitor()
    assert m.check(0.0).age == math.inf and m.check(0.0).silent
    m.restart(1.0)                              # e.g. activation: the input gets a timeout
    _, verdicts = run(m, 1.0, 1.3, inputs=False)
    first = next(when for when, v in verdicts if v.silent)
    assert first - 1.0 == pytest.approx(TIMEOUT + PERIOD, abs=PERIOD + 1e-9)


@pytest.mark.parametrize('timeout,stall_after', [(0.0, 0.01), (0.1, 0.0), (-1.0, 0.01)])
def test_bad_settings_are_refused(timeout, stall_after):
    with pytest.raises(ValueError, match='positive'):
        SilenceMonitor(timeout, stall_after)


@pytest.mark.parametrize('timeout,min_period,max_period', [
    (0.01, 0.001, math.inf), (0.1, 0.001, 0.01), (0.002, 0.001, math.inf),
    (10.0, 0.001, 0.01), (1e-4, 1e-3, 1.0)])
def test_watchdog_timing_checks_often_enough_and_never_acts_on_a_young_input(
        timeout, min_period, max_period):
    from clutch_actuator.core.watchdog import CHECKS_PER_TIMEOUT, watchdog_timing
    period, lookahead = watchdog_timing(timeout, min_period, max_period)
    assert min_period <= period <= max_period
    assert period <= timeout / CHECKS_PER_TIMEOUT or period == min_period
    assert 0.0 < lookahead <= 0.5 * timeout
    # a monitor with that lookahead never calls an input younger than half the timeout silent
    m = SilenceMonitor(timeout, 2.5 * period)
    m.feed(0.0)
    assert not m.check(0.49 * timeout, lookahead).silent


@pytest.mark.parametrize('args', [(0.0, 0.001), (math.nan, 0.001), (math.inf, 0.001),
                                  (0.1, 0.0), (0.1, 0.02, 0.01)])
def test_watchdog_timing_refuses_nonsense(args):
    from clutch_actuator.core.watchdog import watchdog_timing
    with pytest.raises(ValueError, match='positive'):
        watchdog_timing(*args)
