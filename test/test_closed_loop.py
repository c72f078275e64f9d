# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The ROS-free closed loop: the graph's results without ROS, and its parameters.

* ``free_motion``, ``launch`` and ``reverse`` through the graph in lockstep
  (``run_scenario``) and through :func:`simulate` give the same series sample for
  sample and the same KPIs: identical values, compared with ``==`` (the same
  code runs in the same order on the same floats).
* Parameters resolve as the nodes resolve them: params-file blocks per node,
  plain names to every node that reads them, ``node:name`` to one node; unknown
  names, nodes and values out of range are refused naming them.
"""

from pathlib import Path

from clutch_actuator.core import closed_loop
from clutch_actuator.core.closed_loop import (
    ClosedLoop, parameter_table, simulate, wire_time)
from clutch_actuator.core.config import ConfigError, default_config_path
from clutch_actuator.core.errors import DesignError, ParameterError
from clutch_actuator.core.experiments import Scenario, SCENARIOS
from clutch_actuator.core.supervisor import Command
import numpy as np
import pytest

SERIES = ('t', 'position', 'input_speed', 'output_speed', 'input_torque', 'output_torque',
          'voltage', 'error', 'saturated', 'reference', 'effort', 'slip')
"""The series the scenario driver node collects (the graph's side of the comparison)."""

SHORT_LAUNCH = Scenario('short_launch', 1.2, commands=((0.1, int(Command.LAUNCH), 0.0, 0.0),),
                        settle_time=0.5)


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.timeout(300)
@pytest.mark.parametrize('name', ['free_motion', 'launch', 'reverse',
                                  'tcu_launch', 'gearshift'])
def test_the_closed_loop_gives_the_graphs_series_and_kpis_exactly(name):
    from clutch_actuator.scenarios import run_scenario
    graph_metrics, graph_series, graph_statuses = run_scenario(name, wall_timeout=240.0)
    result = simulate(name)
    assert graph_series['t'].size == result.metrics['samples'] == \
        round(SCENARIOS[name].duration / 1e-3) + 1
    for key in SERIES:
        assert np.array_equal(graph_series[key], result.series[key]), key
    common = set(graph_metrics) & set(result.metrics) - {'wall_time_s', 'real_time_factor'}
    assert {'kiss_time_s', 'sync_time_s', 'tracking_rms_rad', 'slip_energy_j', 'max_power_w',
            'peak_current_a', 'final_state', 'engaged_time_s', 'samples'} <= common
    assert {k: graph_metrics[k] for k in common} == {k: result.metrics[k] for k in common}
    # The published statuses: the same transitions at the same stamps.
    assert transitions(graph_statuses) == transitions(result.statuses)


def transitions(statuses):
    """Return (t, state, kiss_point_detected) where either changes (the node also repeats)."""
    out, last = [], None
    for t, state, kiss, _ in statuses:
        if (state, kiss) != last:
            out.append((t, state, kiss))
            last = (state, kiss)
    return out


def test_a_launch_engages_and_reports_its_kpis():
    m = simulate('launch').metrics
    assert m['final_state'] == 'ENGAGED'
    assert 5.0 < m['kiss_time_s'] < m['sync_time_s'] < m['engaged_time_s'] < 10.0
    assert m['diverged'] is False and m['self_locked'] is False
    assert m['release_time_s'] is None
    # eq. (16) at the default design: mu 0.38, alpha 14 deg -> about 3.2 (friction aside)
    assert 2.5 < m['amplification_ratio'] < 3.5
    assert m['samples'] == 10001 and m['real_time_factor'] > 0


def test_reverse_rotation_de_energizes_and_is_not_self_locking():
    m = simulate('reverse').metrics
    # mu / (2 tan(alpha) + mu) = 0.38 / (0.499 + 0.38) = 0.43 (friction aside): below one.
    assert 0.2 < m['amplification_ratio'] < 0.6
    assert m['self_locked'] is False


def test_the_release_scenario_measures_how_long_the_clutch_takes_to_open():
    m = simulate('release').metrics
    assert m['final_state'] == 'DISENGAGED'
    assert 0.0 < m['release_time_s'] < 1.0
    assert m['self_locked'] is False


def test_self_locking_shows_as_a_negative_amplification_in_simulation():
    # 2 tan(10 deg) = 0.353 < mu = 0.38: condition (22) violated.
    with pytest.raises(DesignError, match='releasable-locking'):
        ClosedLoop('launch', {'model.plate.inclined_angle_deg': 10.0})
    m = simulate('launch', {'model.plate.inclined_angle_deg': 10.0,
                            'model.allow_self_locking': True}).metrics
    assert m['amplification_ratio'] < 0.0 and m['self_locked'] is True


def test_free_motion_runs_without_the_supervisor():
    result = simulate('free_motion')
    assert result.statuses == [] and result.metrics['final_state'] is None
    assert set(result.series['state']) == {-1}
    assert result.metrics['self_locked'] is None and result.metrics['kiss_time_s'] is None


def test_a_short_scenario_is_one_sample_more_than_its_duration():
    loop = ClosedLoop(SHORT_LAUNCH)
    steps = 0
    while loop.step():
        steps += 1
    assert steps + 1 == loop.samples_total == 1201
    assert not loop.step()          # over: stepping again does nothing
    series = loop.series()
    assert series['t'][0] == 0.0 and series['t'][-1] == 1.2
    assert np.all(np.diff(series['t']) > 0)


# -- parameters -------------------------------------------------------------------

def test_the_parameter_table_names_every_parameter_as_the_params_file_does():
    table = parameter_table()
    mu = table['model.clutch.friction_coefficient']
    assert (mu.low, mu.high, mu.unit, mu.kind) == (0.05, 1.0, '-', 'float')
    assert mu.nodes == ('plant_sim', 'controller', 'supervisor')
    assert table['controller.k_p'].nodes == ('controller',)
    assert table['supervisor.kiss_confirm_samples'].kind == 'int'
    assert table['model.allow_self_locking'].kind == 'bool'
    assert table['target_period'].nodes == ('supervisor',)
    text = default_config_path().read_text()
    for name in table:
        assert name.rsplit('.', 1)[-1] + ':' in text, name


@pytest.mark.parametrize('key, match', [
    ('model.clutch.friction_coeficient', "unknown parameter 'model.clutch.friction_coeficient'"
                                         '; did you mean model.clutch.friction_coefficient'),
    ('plant:model.clutch.radius', "unknown node 'plant'"),
    ('plant_sim:controller.k_p', 'plant_sim does not read controller.k_p'),
])
def test_unknown_names_and_nodes_are_refused_naming_them(key, match):
    with pytest.raises(ConfigError, match=match):
        simulate('launch', {key: 1.0})


def test_a_value_out_of_range_is_refused_naming_the_parameter():
    with pytest.raises(ParameterError, match='controller.k_p'):
        ClosedLoop('launch', {'controller.k_p': -1.0})
    with pytest.raises(ParameterError, match='model.motor.resistance'):
        ClosedLoop('launch', {'model.motor.resistance': 1e6})
    with pytest.raises(ConfigError, match="unknown scenario 'lunch'"):
        ClosedLoop('lunch')


def test_a_node_qualified_override_reaches_that_node_alone():
    loop = ClosedLoop('launch', {'plant_sim:model.drivetrain.engine_inertia': 0.5,
                                 'model.clutch.friction_coefficient': 0.3})
    assert loop.plant_params.drivetrain.engine_inertia == 0.5
    assert loop.ctl.params.drivetrain.engine_inertia != 0.5
    assert loop.sup.params.drivetrain.engine_inertia != 0.5
    for params in (loop.plant_params, loop.ctl.params, loop.sup.params):
        assert params.clutch.friction_coefficient == 0.3


def test_a_factor_scales_a_number_or_every_element_of_a_list():
    base = ClosedLoop('launch')
    loop = ClosedLoop('launch', {'plant_sim:model.clutch.normal_force_points*': 1.25,
                                 'model.drivetrain.engine_inertia*': 2.0,
                                 'model.drivetrain.engine_inertia': 0.2})
    assert loop.plant_params.clutch.normal_force_points == tuple(
        1.25 * f for f in base.plant_params.clutch.normal_force_points)
    assert loop.sup.params.clutch.normal_force_points == \
        base.sup.params.clutch.normal_force_points
    # The factor scales the value set by the other override, whatever the dict's order.
    assert loop.plant_params.drivetrain.engine_inertia == loop.ctl.params.drivetrain. \
        engine_inertia == 0.4


@pytest.mark.parametrize('key, value, error, match', [
    ('model.allow_self_locking*', 2.0, ConfigError, 'a factor scales a number'),
    ('model.clutch.radius*', -1.0, ParameterError, 'a positive, finite factor'),
    ('model.clutch.radius*', float('nan'), ParameterError, 'a positive, finite factor'),
    ('model.clutch.radius*', 100.0, ParameterError, 'model.clutch.radius'),
])
def test_bad_factors_are_refused_naming_them(key, value, error, match):
    with pytest.raises(error, match=match):
        ClosedLoop('launch', {key: value})


def test_integral_values_are_taken_for_integer_parameters():
    loop = ClosedLoop('launch', {'supervisor.kiss_confirm_samples': 7.0})
    assert loop.sup.config.kiss_confirm_samples == 7


def test_params_file_blocks_apply_per_node_as_in_the_graph(tmp_path):
    text = Path(default_config_path()).read_text()
    params = tmp_path / 'params.yaml'
    params.write_text(text + '\n/**/plant_sim:\n  ros__parameters:\n    model:\n'
                      '      drivetrain:\n        engine_speed: -18.0\n')
    loop = ClosedLoop('launch', params_file=params)
    assert loop.plant_params.drivetrain.engine_speed == -18.0
    assert loop.sup.params.drivetrain.engine_speed != -18.0
    # The scenario's own overrides (reverse) reach the plant the same way.
    assert ClosedLoop('reverse').plant_params.drivetrain.engine_speed == -18.0


def test_a_malformed_params_file_is_one_error_naming_it(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/**:\n  ros__parameters: [\n')
    with pytest.raises(ConfigError, match='bad.yaml'):
        simulate('launch', params_file=bad)


def test_wire_time_rounds_to_the_nanosecond_as_a_stamp_does():
    assert wire_time(0.2) == 0.2
    assert wire_time(1e-10) == 0.0
    assert wire_time(0.0015000000004) == 0.0015


def test_a_diverging_plant_stops_the_run_and_says_so(monkeypatch):
    loop = ClosedLoop(SHORT_LAUNCH)
    real = loop.plant.step
    calls = [0]

    def blow_up(voltage, dt=None):
        calls[0] += 1
        sample = real(voltage, dt)
        if calls[0] == 50:
            sample.truth.clutch_torque = float('nan')
        return sample
    monkeypatch.setattr(loop.plant, 'step', blow_up)
    monkeypatch.setattr(closed_loop, 'ClosedLoop', lambda *a, **k: loop)
    result = simulate(SHORT_LAUNCH)
    assert result.metrics['diverged'] is True
    assert result.metrics['samples'] == 51


def test_a_series_carries_the_clutchs_heat_and_wear_from_run_to_run():
    # A short approach, so that the 1.2 s launch slips.
    on = {'model.thermal.enabled': True, 'model.wear.enabled': True,
          'supervisor.approach_time': 0.3}
    first = simulate(SHORT_LAUNCH, on)
    second = simulate(SHORT_LAUNCH, on, heat_wear=first.heat_wear)
    fresh = simulate(SHORT_LAUNCH, on)
    assert fresh.heat_wear == first.heat_wear           # deterministic, from the parameters
    assert second.heat_wear.slip_energy > first.heat_wear.slip_energy > 0.0
    assert second.heat_wear.kiss_point_shift > first.heat_wear.kiss_point_shift > 0.0
    # Off (the default): the state stays at its initial values.
    off = simulate(SHORT_LAUNCH)
    assert off.heat_wear.kiss_point_shift == 0.0
