# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The supervisor's torque mode (core/tcu.py) in the ROS-free closed loop, lockstep (no ROS).

One test per target of the TCU engagement: the fill within 150 ms, the contact
transition's tracking error at least 5x below the paper launch's largest (0.056 rad),
the torque phase's error against the true clutch torque, the adaptation following the
clutch's wear over a short series (the full 50-launch figures come from
``ros2 run clutch_actuator tcu_series``), the gearshift to 80 N*m within 300 ms and the
release in both directions; and the bad input: undeliverable profiles and fills, the
learnt state outside the ranges, the default staying the paper's position mode.
"""

import functools
import math

from clutch_actuator.core.adaptation import LearntState
from clutch_actuator.core.closed_loop import simulate
from clutch_actuator.core.errors import ParameterError
from clutch_actuator.core.params import ModelParams
from clutch_actuator.core.supervisor import (
    Command, Measurement, State, Supervisor, SupervisorConfig, TRANSITIONS)
from clutch_actuator.core.tcu import (
    FillTrajectory, holding_capacity, TcuConfig, TorqueMap, TorqueProfile)
from clutch_actuator.tcu_series import CONTACT_WINDOW, gearshift, launch_series
import numpy as np
import pytest

TORQUE = {'tcu.mode': 'torque'}
PAPER_LAUNCH_MAX_ERROR = 0.056     # rad: the largest |e_m| of out/demo's launch (at lock-up)


@functools.lru_cache(maxsize=None)
def _run(name, mode='torque'):
    return simulate(name, {'tcu.mode': mode} if name == 'launch' else None)


def _contact(series):
    return int(np.flatnonzero(series['true_normal_force'] > 0.0)[0])


# --- the default stays the paper's ---------------------------------------------------

def test_the_default_mode_is_the_papers_position_engagement():
    assert TcuConfig().mode == 'position'
    sup = Supervisor()
    assert not sup.torque_mode
    sup.command(Command.LAUNCH, t=0.0)
    assert sup.state == State.APPROACH and sup.plan.kind == 'approach'


def test_every_state_and_command_is_in_the_table():
    for state in State:
        assert set(TRANSITIONS[state]) == set(Command), state.name


# --- fast fill and contact transition -----------------------------------------------

def test_the_fill_reaches_just_short_of_the_learnt_kiss_point_within_150_ms():
    learnt = LearntState(0.2, 0.36, 4)
    sup = Supervisor(tcu=TcuConfig(mode='torque'), learnt=learnt)
    sup.step(Measurement(0.0, sup.config.home, engine_torque=0.0))
    ok, detail = sup.command(Command.LAUNCH, t=0.0)
    assert ok, detail
    fill = sup.plan.trajectory.first
    assert isinstance(fill, FillTrajectory)
    assert fill.t_fill - fill.t0 <= 0.150
    assert fill.sample(fill.t_fill)[0] == pytest.approx(0.2 - sup.tcu.fill_margin)
    # The fill ends at the contact speed, not at rest, and the speed is continuous.
    assert fill.sample(fill.t_fill - 1e-6)[1] == pytest.approx(fill.speed, rel=1e-3)


def test_the_fill_is_tracked_without_saturating_the_supply():
    r = _run('launch')
    s = r.series
    before = s['t'] < s['t'][_contact(s)]
    assert np.max(np.abs(s['voltage'][before])) < ModelParams().motor.supply_voltage
    assert not s['saturated'][before].any()


def test_the_contact_spike_is_five_times_below_the_paper_launch():
    s = _run('launch').series
    t, c = s['t'], _contact(s)
    window = (t >= t[c] + CONTACT_WINDOW[0]) & (t < t[c] + CONTACT_WINDOW[1])
    spike = np.max(np.abs(s['error'][window]))
    assert spike <= PAPER_LAUNCH_MAX_ERROR / 5.0, spike
    paper = _run('launch', 'position').series
    assert np.max(np.abs(paper['error'])) == pytest.approx(PAPER_LAUNCH_MAX_ERROR, abs=1e-3)


def test_the_torque_mode_engages_sooner_than_the_paper_approach():
    torque, paper = _run('launch').metrics, _run('launch', 'position').metrics
    assert torque['final_state'] == paper['final_state'] == 'ENGAGED'
    assert torque['engaged_time_s'] < paper['engaged_time_s'] - 4.0


# --- torque phase --------------------------------------------------------------------

def test_the_torque_phase_tracks_the_profile_within_five_percent():
    s = _run('launch').series
    phase = np.isfinite(s['torque_target']) & (np.abs(s['slip']) > 0.5)
    assert phase.sum() > 500
    err = s['torque_target'][phase] - np.abs(s['true_clutch_torque'][phase])
    assert np.sqrt(np.mean(err ** 2)) <= 0.05 * 80.0
    # The estimate is built from the engine torque and speed, not from the torque sensor.
    est = s['torque_estimate'][phase]
    assert np.sqrt(np.mean((est - np.abs(s['true_clutch_torque'][phase])) ** 2)) < 1.0


def test_the_torque_profile_is_continuous_and_reaches_its_target_on_time():
    p = TorqueProfile(1.0, 0.5, 0.0, 80.0, 40.0, 0.05)
    ts = np.linspace(0.9, 1.6, 7001)
    values = np.array([p.sample(t) for t in ts])
    assert values[0, 0] == 0.0 and values[-1, 0] == 80.0
    assert p.sample(1.5)[0] == pytest.approx(80.0)
    assert np.max(np.abs(np.diff(values[:, 0]))) < 0.1      # no jump in torque
    assert np.max(np.abs(np.diff(values[ts > 1.0, 1]))) < 1.0  # nor in its rate


def test_the_map_inverts_the_supervisors_characteristic():
    params = ModelParams()
    tmap = TorqueMap(params)
    sup = Supervisor(params)
    for torque in (5.0, 40.0, 80.0, 110.0):
        travel, _ = tmap.travel(torque, params.clutch.friction_coefficient)
        assert travel == pytest.approx(sup.characteristic.travel_for(torque), rel=1e-9)


# --- adaptation over a short series ---------------------------------------------------

COUNT = 1.0 / 145.0      # rad: one encoder count


@functools.lru_cache(maxsize=None)
def _series(adaptation, launches=16):
    return launch_series(launches, adaptation)[0]


def test_the_adaptation_follows_the_worn_kiss_point():
    rows = _series(True)
    drift = rows[-1]['true_kiss_rad'] - rows[0]['true_kiss_rad']
    assert drift >= 3 * COUNT                          # the wear moved it this far
    # The learnt point lags the true one by a few counts (the detector places the
    # contact 2-5 counts early at the torque mode's contact speed; the filter adds the
    # drift of one launch), bounded, while the calibration's error grows with the wear.
    for row in rows:
        assert abs(row['learnt_kiss_rad'] - row['true_kiss_rad']) <= 8 * COUNT, row
    fixed = _series(False)[-1]
    assert fixed['learnt_kiss_rad'] == 0.0            # the calibration, unchanged
    assert fixed['true_kiss_rad'] - fixed['learnt_kiss_rad'] >= 10 * COUNT


@pytest.mark.parametrize('overrides', [
    {'plant_sim:model.wear.initial_shift': 3e-4},             # worn 0.3 mm: 38 counts late
    {'supervisor:supervisor.kiss_position_nominal': 0.18},    # calibrated 26 counts late
], ids=['worn', 'miscalibrated'])
def test_the_learnt_kiss_point_converges_after_a_jump(overrides):
    rows = launch_series(8, True, {'plant_sim:model.wear.rate': 0.0, **overrides})[0]
    errors = [abs(r['learnt_kiss_rad'] - r['true_kiss_rad']) for r in rows]
    assert errors[0] > 20 * COUNT
    assert errors[-1] <= 6 * COUNT
    steps = np.diff([r['learnt_kiss_rad'] for r in rows])
    assert np.max(np.abs(steps)) <= TcuConfig().kiss_step_limit + 1e-12
    assert all(r['final_state'] == 'DISENGAGED' and r['engaged_time_s'] for r in rows)


def test_the_adaptive_series_meets_the_torque_and_spread_targets():
    rows = _series(True)
    assert max(r['torque_error_rms_pct'] for r in rows) <= 5.0
    times = [r['time_to_target_s'] for r in rows]
    assert None not in times
    assert (max(times) - min(times)) / np.mean(times) <= 0.10
    # Without adaptation the correction has to make up the drift: it needs more and more.
    fixed = _series(False)
    assert fixed[-1]['correction_pct'] > 2.0 * fixed[0]['correction_pct']
    assert fixed[-1]['correction_pct'] > rows[-1]['correction_pct']


def test_mu_is_learnt_within_five_percent():
    rows = _series(True)
    for row in rows[3:]:
        assert abs(row['learnt_mu'] - row['true_mu']) <= 0.05 * row['true_mu'], row


# --- gearshift -----------------------------------------------------------------------

def test_gearshift_reaches_80_nm_within_300_ms_and_releases_faster_in_reverse():
    forward, _ = gearshift('gearshift')
    reverse, _ = gearshift('gearshift_reverse')
    assert forward['target_torque'] == 80.0
    assert forward['time_to_target_s'] <= 0.300
    assert forward['release_time_s'] is not None and reverse['release_time_s'] is not None
    # De-energizing helps the release (Sec. V-E).
    assert reverse['release_time_s'] < forward['release_time_s']


def test_prefill_holds_short_of_the_kiss_point():
    sup = Supervisor(tcu=TcuConfig(mode='torque'))
    sup.step(Measurement(0.0, sup.config.home, engine_torque=0.0))
    ok, _ = sup.command(Command.PREFILL, t=0.0)
    assert ok and sup.state == State.FILLED
    end = sup.target_at(10.0)
    assert end == (pytest.approx(-sup.tcu.fill_margin), 0.0, 0.0)
    ok, detail = sup.command(Command.PREFILL, t=0.5)
    assert ok and detail == 'already filled'


# --- bad input -------------------------------------------------------------------------

def _torque_sup(**kw):
    sup = Supervisor(tcu=TcuConfig(mode='torque', **kw))
    sup.step(Measurement(0.0, sup.config.home, input_speed=18.0, engine_torque=0.0))
    return sup


def test_a_ramp_faster_than_the_motor_is_rejected_with_the_reason():
    sup = _torque_sup()
    ok, detail = sup.command(Command.LAUNCH, 110.0, 0.1, t=0.0)
    assert not ok
    assert 'rad/s of motor speed' in detail and 'engage_time' in detail
    assert sup.state == State.DISENGAGED


def test_a_target_the_motor_cannot_hold_in_reverse_is_rejected():
    sup = Supervisor(tcu=TcuConfig(mode='torque'))
    sup.step(Measurement(0.0, sup.config.home, input_speed=-18.0, engine_torque=0.0))
    ok, detail = sup.command(Command.LAUNCH, 80.0, 1.0, t=0.0)
    assert not ok and 'in reverse' in detail, detail
    limit = holding_capacity(sup.params, sup.tcu, 0.38, reverse=True)
    assert 30.0 < limit < 40.0
    assert sup.command(Command.LAUNCH, 30.0, 1.0, t=0.0)[0]


def test_a_launch_without_engine_torque_is_rejected():
    sup = Supervisor(tcu=TcuConfig(mode='torque'))
    sup.step(Measurement(0.0, sup.config.home, engine_torque=math.nan))
    ok, detail = sup.command(Command.LAUNCH, t=0.0)
    assert not ok and "joint 'engine'" in detail


def test_a_fill_the_supply_cannot_deliver_is_refused_at_construction():
    with pytest.raises(ParameterError) as err:
        Supervisor(tcu=TcuConfig(mode='torque', fill_time=0.05))
    assert 'tcu.fill_time' in str(err.value) and 'no-load speed' in str(err.value)


@pytest.mark.parametrize('learnt', [LearntState(50.0, 0.38, 1), LearntState(0.0, 0.9, 1),
                                    LearntState(0.0, 0.2, 1)])
def test_a_learnt_state_outside_the_ranges_is_refused(learnt):
    with pytest.raises(ParameterError) as err:
        Supervisor(tcu=TcuConfig(mode='torque'), learnt=learnt)
    assert 'outside' in str(err.value)


@pytest.mark.parametrize('name, value', [('mode', 'torq'), ('mode', 1),
                                         ('torque_source', 'both'), ('adaptation', 'yes'),
                                         ('fill_time', math.nan), ('kiss_gain', 2.0)])
def test_settings_out_of_range_are_refused_with_their_name(name, value):
    with pytest.raises(ParameterError) as err:
        TcuConfig(**{name: value})
    assert f'tcu.{name}' in str(err.value)


def test_forget_goes_back_to_the_calibration_and_is_refused_while_engaging():
    sup = Supervisor(tcu=TcuConfig(mode='torque'), learnt=LearntState(0.3, 0.33, 9),
                     config=SupervisorConfig())
    sup.step(Measurement(0.0, sup.config.home, engine_torque=0.0))
    changes = sup.learnt_changes
    assert sup.command(Command.FORGET, t=0.0)[0]
    assert sup.learnt == LearntState(0.0, 0.38, 0) and sup.learnt_changes == changes + 1
    sup.command(Command.LAUNCH, t=0.0)
    ok, detail = sup.command(Command.FORGET, t=0.01)
    assert not ok and 'in progress' in detail


def test_a_release_during_the_fill_learns_nothing():
    sup = _torque_sup()
    before, changes = sup.learnt, sup.learnt_changes
    assert sup.command(Command.LAUNCH, t=0.0)[0]
    for k in range(1, 60):                      # 59 ms into the 150 ms fill
        t = k * 1e-3
        sup.step(Measurement(t, sup.target_at(t)[0], input_speed=18.0, engine_torque=0.0))
    assert sup.state == State.APPROACH
    assert sup.command(Command.DISENGAGE, t=0.06)[0]
    assert sup.learnt == before and sup.learnt_changes == changes


@pytest.mark.parametrize('field, value', [('motor_effort', 1e6), ('engine_torque', -1e7)])
def test_an_implausible_effort_or_engine_torque_latches_the_measurement_fault(field, value):
    sup = _torque_sup()
    status = sup.step(Measurement(0.001, sup.config.home, **{field: value}))
    assert status.state == State.FAULT and field in status.detail


def test_absent_optional_signals_are_no_fault():
    sup = Supervisor()
    status = sup.step(Measurement(0.001, sup.config.home, motor_effort=math.nan,
                                  engine_torque=math.nan))
    assert status.state == State.DISENGAGED
