# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""The clutch heat, friction fade and facing wear of the plant (off by default; no ROS)."""

import importlib.util
import json
import math
from pathlib import Path

from clutch_actuator.core import dynamics as dyn
from clutch_actuator.core.errors import ParameterError
from clutch_actuator.core.params import ModelParams, ThermalParams, WearParams
from clutch_actuator.core.plant import ClutchPlant, HeatWearState, thermal_step
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
HEAT_WEAR = {'thermal.enabled': True, 'wear.enabled': True}


def _baseline_module():
    spec = importlib.util.spec_from_file_location(
        'write_paper_baseline', ROOT / 'scripts' / 'write_paper_baseline.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _engage(plant, voltage=4.0, seconds=1.5):
    """Drive the motor forward at a constant voltage: the clutch closes and slips."""
    for _ in range(round(seconds / plant.params.sensors.sample_period)):
        sample = plant.step(voltage)
    return sample


# --- the defaults leave the paper's scenarios exactly as they were ----------

@pytest.mark.timeout(120)
@pytest.mark.parametrize('name', ['free_motion', 'launch', 'reverse'])
def test_defaults_leave_the_paper_scenarios_bit_for_bit(name):
    baseline = _baseline_module()
    stored = json.loads((ROOT / 'test' / 'data' / 'paper_baseline.json').read_text())[name]
    now = baseline.baseline(name)
    assert now['metrics'] == stored['metrics']
    # The series recorded then, bit for bit; series added since (engine_torque) are new
    # columns that do not feed back into the loop.
    recorded = stored['series_sha256']
    assert set(recorded) <= set(now['series_sha256'])
    assert {key: now['series_sha256'][key] for key in recorded} == recorded


def test_defaults_are_off_and_the_truth_is_constant():
    params = ModelParams()
    assert not params.thermal.enabled and not params.wear.enabled
    plant = ClutchPlant(params)
    g1 = plant._p[dyn.P_G1]
    sample = _engage(plant)
    assert plant.energies()['slip'] > 100.0              # it slipped, then locked
    truth = sample.truth
    assert truth.clutch_temperature == params.thermal.initial_temperature
    assert truth.friction_coefficient == params.clutch.friction_coefficient
    assert truth.kiss_point_shift == 0.0
    assert plant._p[dyn.P_G1] == g1
    assert np.array_equal(plant._xs, np.asarray(params.clutch.stroke_points))


# --- heat -------------------------------------------------------------------

def test_thermal_step_matches_the_first_order_solution_for_a_constant_power():
    th = ThermalParams(enabled=True, heat_capacity=1400.0, conductance=10.0,
                       ambient_temperature=25.0, initial_temperature=40.0)
    power, dt, n = 2000.0, 1e-3, 60_000                 # 2 kW for 60 s
    temperature = th.initial_temperature
    for _ in range(n):
        temperature = thermal_step(temperature, power * dt, dt, th)
    tau = th.heat_capacity / th.conductance
    t_inf = th.ambient_temperature + power / th.conductance
    exact = t_inf + (th.initial_temperature - t_inf) * math.exp(-n * dt / tau)
    assert temperature == pytest.approx(exact, rel=1e-9)
    assert temperature > 100.0                          # it did heat up a lot


def test_slip_power_heats_the_clutch_by_the_energy_balance():
    plant = ClutchPlant(ModelParams().with_changes(**HEAT_WEAR))
    th = plant.params.thermal
    cooled = 0.0
    for _ in range(1500):
        sample = plant.step(4.0)
        cooled += th.conductance * (sample.truth.clutch_temperature
                                    - th.ambient_temperature) * 1e-3
    energy = plant.energies()['slip']
    assert energy > 100.0
    rise = sample.truth.clutch_temperature - th.initial_temperature
    # C dT = E_slip - int G (T - T_amb) dt, to the discretisation of the cooling sum.
    assert th.heat_capacity * rise == pytest.approx(energy - cooled, rel=1e-3)
    assert plant.heat_wear_state().slip_energy == pytest.approx(energy, rel=1e-12)


def test_an_open_clutch_cools_to_ambient_exponentially():
    plant = ClutchPlant(ModelParams().with_changes(**HEAT_WEAR))
    th = plant.params.thermal
    plant.reset(heat_wear=HeatWearState(200.0, 0.0))
    n = 20_000                                          # 20 s, clutch open
    for _ in range(n):
        sample = plant.step(0.0)
    assert sample.truth.slip_power == 0.0
    tau = th.heat_capacity / th.conductance
    exact = th.ambient_temperature + (200.0 - th.ambient_temperature) * math.exp(-n * 1e-3 / tau)
    assert sample.truth.clutch_temperature == pytest.approx(exact, rel=1e-9)


# --- fade -------------------------------------------------------------------

def test_mu_stays_inside_the_paper_range_over_the_service_range():
    plant = ClutchPlant(ModelParams().with_changes(**HEAT_WEAR))
    th, c = plant.params.thermal, plant.params.clutch
    w_max = type(plant.params.drivetrain).__dataclass_fields__[
        'engine_speed'].metadata['range'][1]
    for temperature in np.linspace(th.ambient_temperature, th.service_temperature_max, 23):
        for slip in np.linspace(-w_max, w_max, 29):
            unclamped = (c.friction_coefficient
                         * (1.0 + th.temperature_coefficient
                            * (temperature - th.reference_temperature))
                         * (1.0 + th.slip_speed_coefficient * abs(slip)))
            # The calibration itself keeps mu inside 0.27-0.45: the clamp is not needed.
            assert 0.27 <= unclamped <= 0.45
            assert plant.friction_coefficient(temperature, slip) == unclamped


def test_fade_direction_and_clamp():
    plant = ClutchPlant(ModelParams().with_changes(**HEAT_WEAR))
    mu = plant.friction_coefficient
    nominal = plant.params.clutch.friction_coefficient
    assert mu(25.0, 0.0) == nominal
    assert mu(300.0, 0.0) < mu(150.0, 0.0) < nominal          # hot: fade
    assert mu(25.0, 100.0) > nominal                          # faster slip: slightly more
    assert mu(25.0, -100.0) == mu(25.0, 100.0)
    assert mu(2000.0, 0.0) == plant.params.clutch.friction_coefficient_min   # clamped


def test_a_hot_clutch_transmits_less_torque_in_the_kernel():
    params = ModelParams().with_changes(**{'thermal.enabled': True})
    cold, hot = ClutchPlant(params), ClutchPlant(params)
    hot.reset(heat_wear=HeatWearState(300.0, 0.0))
    a, b = _engage(cold, seconds=0.6), _engage(hot, seconds=0.6)
    assert a.truth.normal_force > 0.0 and b.truth.normal_force > 0.0
    ratio_a = a.truth.clutch_torque / (a.truth.normal_force * params.clutch.radius)
    ratio_b = b.truth.clutch_torque / (b.truth.normal_force * params.clutch.radius)
    # The torque of a slipping sample is mu R_c F_n with the mu of the sample before.
    assert b.truth.friction_coefficient < a.truth.friction_coefficient
    assert ratio_b < ratio_a
    assert ratio_b == pytest.approx(b.truth.friction_coefficient, rel=1e-2)


# --- wear -------------------------------------------------------------------

def test_wear_is_proportional_to_the_slip_energy():
    plant = ClutchPlant(ModelParams().with_changes(**HEAT_WEAR))
    rate = plant.params.wear.rate
    sample = _engage(plant, seconds=0.45)               # slipping from 0.3 s to 0.8 s
    e1, s1 = plant.energies()['slip'], sample.truth.kiss_point_shift
    sample = _engage(plant, seconds=1.0)
    e2, s2 = plant.energies()['slip'], sample.truth.kiss_point_shift
    assert e2 > e1 > 0.0
    assert s1 == pytest.approx(rate * e1, rel=1e-9)
    assert s2 == pytest.approx(rate * e2, rel=1e-9)


def test_the_kiss_point_moves_by_the_shift():
    shift = 0.3e-3
    params = ModelParams().with_changes(**{'wear.enabled': True, 'wear.rate': 0.0,
                                           'wear.initial_shift': shift})
    new, worn = ClutchPlant(ModelParams()), ClutchPlant(params)
    assert worn.last.truth.kiss_point_shift == shift
    contact = {}
    for key, plant in (('new', new), ('worn', worn)):
        for _ in range(3000):
            sample = plant.step(1.0)
            if sample.truth.normal_force > 0.0:
                contact[key] = sample.truth.stroke
                break
    # Contact at the first sample past the (shifted) kiss point: within one sample's travel.
    travel = 5e-5
    assert 0.0 < contact['new'] < travel
    assert shift < contact['worn'] < shift + travel
    # The table itself: the same force curve, moved by the shift.
    assert np.allclose(worn._xs, np.asarray(params.clutch.stroke_points) + shift)
    x = 1.7e-3
    assert dyn.normal_force(x + shift, worn._xs, worn._fs) == pytest.approx(
        dyn.normal_force(x, new._xs, new._fs), rel=1e-12)
    assert dyn.normal_force(shift, worn._xs, worn._fs) == 0.0


# --- persistence across the scenarios of a series ---------------------------

def test_state_restores_across_resets():
    params = ModelParams().with_changes(**HEAT_WEAR)
    plant = ClutchPlant(params)
    _engage(plant)
    saved = plant.heat_wear_state()
    assert saved.temperature > params.thermal.initial_temperature
    assert saved.kiss_point_shift > 0.0
    plant.reset(heat_wear=saved)
    truth = plant.last.truth
    assert truth.clutch_temperature == saved.temperature
    assert truth.kiss_point_shift == saved.kiss_point_shift
    assert truth.friction_coefficient == plant.friction_coefficient(saved.temperature, 0.0)
    assert plant._xs[0] == saved.kiss_point_shift
    assert plant.heat_wear_state() == saved
    # A second engagement continues the series: more energy, more wear, hotter.
    _engage(plant)
    later = plant.heat_wear_state()
    assert later.slip_energy > saved.slip_energy
    assert later.kiss_point_shift > saved.kiss_point_shift
    # A fresh plant handed the state behaves as the one that was reset.
    other = ClutchPlant(params)
    other.reset(heat_wear=saved)
    _engage(other)
    assert other.heat_wear_state() == later
    # reset() without a state starts from the parameters again.
    plant.reset()
    assert plant.heat_wear_state() == HeatWearState(params.thermal.initial_temperature,
                                                    params.wear.initial_shift, 0.0)
    assert plant._xs[0] == params.wear.initial_shift


@pytest.mark.parametrize('state,name', [
    (HeatWearState(float('nan'), 0.0), 'heat_wear.temperature'),
    (HeatWearState(900.0, 0.0), 'heat_wear.temperature'),
    (HeatWearState(25.0, -1e-4), 'heat_wear.kiss_point_shift'),
    (HeatWearState(25.0, 0.01), 'heat_wear.kiss_point_shift'),
    (HeatWearState(25.0, 0.0, -1.0), 'heat_wear.slip_energy'),
    ({'temperature': 25.0}, 'heat_wear'),
])
def test_a_bad_state_is_refused_by_name(state, name):
    plant = ClutchPlant(ModelParams().with_changes(**HEAT_WEAR))
    with pytest.raises(ParameterError) as err:
        plant.reset(heat_wear=state)
    assert err.value.name == name


# --- parameters -------------------------------------------------------------

@pytest.mark.parametrize('name,value', [
    ('thermal.heat_capacity', 0.0),
    ('thermal.conductance', -1.0),
    ('thermal.ambient_temperature', 500.0),
    ('thermal.temperature_coefficient', 0.1),
    ('thermal.slip_speed_coefficient', float('inf')),
    ('thermal.service_temperature_max', 1000.0),
    ('wear.rate', 1e-3),
    ('wear.initial_shift', 0.01),
    ('thermal.enabled', 1),
])
def test_parameter_range_errors_name_the_parameter(name, value):
    with pytest.raises(ParameterError) as err:
        ModelParams().with_changes(**{name: value})
    assert err.value.name == name


def test_blocks_validate_on_their_own():
    with pytest.raises(ParameterError) as err:
        WearParams(rate=-1.0)
    assert err.value.name == 'rate'


# --- ground truth only ------------------------------------------------------

def test_heat_and_wear_are_ground_truth_only():
    from clutch_actuator.nodes.actuator import TRUTH_FIELDS
    from clutch_actuator.core.plant import Sensed
    from clutch_actuator_interfaces.msg import ActuatorState
    new = ('clutch_temperature', 'friction_coefficient', 'kiss_point_shift')
    types = ActuatorState.get_fields_and_field_types()
    for name in new:
        assert name in TRUTH_FIELDS and types[name] == 'double'
        assert name not in Sensed.__slots__
    plant = ClutchPlant(ModelParams().with_changes(**HEAT_WEAR))
    plant.reset(heat_wear=HeatWearState(150.0, 1e-4))
    truth = plant.last.truth
    message = ActuatorState()
    for name in TRUTH_FIELDS:
        setattr(message, name, float(getattr(truth, name)))
    assert (message.clutch_temperature, message.kiss_point_shift) == (150.0, 1e-4)
    assert message.friction_coefficient == plant.friction_coefficient(150.0, 0.0)
