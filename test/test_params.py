# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""Parameter tree: defaults, YAML loading, derived quantities and every bad-input case."""

import math
from pathlib import Path

from clutch_actuator.core.config import describe, load_model_params, UnknownParameterError
from clutch_actuator.core.errors import ConfigError, DesignError, ParameterError
from clutch_actuator.core.params import from_dict, ModelParams, to_dict
import pytest
import yaml

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / 'config' / 'clutch_actuator.yaml'


def write_params(tmp_path, model):
    path = tmp_path / 'params.yaml'
    path.write_text(yaml.safe_dump({'/**': {'ros__parameters': {'model': model}}}))
    return path


def test_config_file_equals_the_documented_defaults():
    assert load_model_params(CONFIG) == ModelParams()


def test_every_parameter_is_documented():
    rows = describe()
    assert len(rows) > 50
    for row in rows:
        assert row['unit'] and row['description'], row['name']
        assert row['source'] in ('paper', 'estimated'), row['name']
        if row['source'] == 'estimated' and row['name'] != 'allow_self_locking':
            parent = row['name'].rsplit('.', 1)[0]
            assert row['why'] or parent.endswith('friction'), row['name']


def test_paper_numbers_are_the_defaults():
    p = ModelParams()
    assert p.motor.supply_voltage == 12.0
    assert p.plate.inclined_angle_deg == 14.0
    assert (p.clutch.friction_coefficient_min, p.clutch.friction_coefficient_max) == (0.27, 0.45)
    assert p.clutch.radius == p.plate.pinion_radius
    assert p.sensors.encoder_resolution == 145.0
    assert p.sensors.sample_period == 1e-3


def test_conversion_ratio_from_the_kinematics():
    k = ModelParams().kinematics
    # (40): N_g = 2 pi r_ws / (l_bs tan alpha_ws) = 2 pi 0.017 / (0.005 tan 30 deg)
    #          = 0.106814 / 0.0028868 = 37.0015
    assert k.conversion_ratio == pytest.approx(37.0015, rel=1e-5)
    doubled = ModelParams().with_changes(**{'kinematics.ball_screw_lead': 0.01})
    assert doubled.kinematics.conversion_ratio == pytest.approx(k.conversion_ratio / 2)


def test_link_stiffness_is_the_series_combination():
    # (8): (1/6e4 + 1/3e4)^-1 = 2e4 N*m/rad
    assert ModelParams().kinematics.link_stiffness == pytest.approx(2e4)


def test_gains_of_eq_15():
    p = ModelParams()
    assert p.gamma1 == pytest.approx(0.38 * 0.085)
    assert p.gamma2 == pytest.approx(2 * 0.085 * math.tan(math.radians(14.0)))


def test_missing_parameter_is_named(tmp_path):
    model = to_dict(ModelParams())
    del model['motor']['resistance']
    with pytest.raises(ParameterError, match=r"'motor.resistance'.*missing"):
        load_model_params(write_params(tmp_path, model))


def test_partial_loading_takes_defaults(tmp_path):
    path = write_params(tmp_path, {'clutch': {'friction_coefficient': 0.3}})
    p = load_model_params(path, partial=True)
    assert p.clutch.friction_coefficient == 0.3 and p.motor == ModelParams().motor


@pytest.mark.parametrize('name,value,expected', [
    ('motor.resistance', float('nan'), 'finite'),
    ('motor.inductance', float('inf'), 'finite'),
    ('motor.resistance', 'one ohm', 'a number'),
    ('motor.resistance', True, 'a number'),
    ('motor.resistance', -1.0, r'\[0.001, 100.0\] ohm'),
    ('plate.inclined_angle_deg', 60.0, r'\[1.0, 45.0\] deg'),
    ('sensors.seed', 1.5, 'integer'),
    ('motor.friction.breakaway', -0.1, r'\[0.0, 60.0\]'),
    ('clutch.stroke_points', 'abc', 'list'),
    ('clutch.stroke_points', [0.0, 0.002, 0.001, 0.003, 0.004], 'increasing'),
    ('clutch.normal_force_points', [0.0, 1.0, 2.0], 'as many points'),
    ('clutch.friction_coefficient', 0.2, 'within'),
    ('allow_self_locking', 'yes', 'true or false'),
])
def test_bad_values_name_the_parameter_value_and_range(tmp_path, name, value, expected):
    model = to_dict(ModelParams())
    node = model
    parts = name.split('.')
    for part in parts[:-1]:
        node = node[part]
    node[parts[-1]] = value
    with pytest.raises(ParameterError) as err:
        load_model_params(write_params(tmp_path, model))
    assert name.split('.')[0] in str(err.value)
    assert parts[-1] in err.value.name
    assert __import__('re').search(expected, str(err.value)), str(err.value)


def test_unknown_key_is_refused(tmp_path):
    model = to_dict(ModelParams())
    model['motor']['resistence'] = 1.0
    with pytest.raises(UnknownParameterError,
                       match=r'unknown parameter `model.motor.resistence` in block `/\*\*`.*'
                             r'did you mean `model.motor.resistance`\?'):
        load_model_params(write_params(tmp_path, model))


def test_malformed_yaml_names_the_file(tmp_path):
    path = tmp_path / 'broken.yaml'
    path.write_text('/**:\n  ros__parameters:\n    model: {motor: [1, 2\n')
    with pytest.raises(ConfigError, match='broken.yaml'):
        load_model_params(path)


def test_missing_model_block_and_file(tmp_path):
    path = tmp_path / 'empty.yaml'
    path.write_text('controller:\n  ros__parameters: {}\n')
    with pytest.raises(ConfigError, match='/\\*\\*'):
        load_model_params(path)
    with pytest.raises(ConfigError, match='cannot read'):
        load_model_params(tmp_path / 'nope.yaml')
    with pytest.raises(ParameterError, match='mapping'):
        from_dict([1, 2])


def test_self_locking_design_is_refused_with_an_explanation():
    with pytest.raises(DesignError) as err:
        ModelParams().with_changes(**{'plate.inclined_angle_deg': 12.0})
    text = str(err.value)
    # 2 tan(12 deg) = 0.4251 < mu_max = 0.45
    assert '(22)' in text and '0.4251' in text and 'allow_self_locking' in text


def test_self_locking_design_allowed_for_study():
    p = ModelParams().with_changes(**{'plate.inclined_angle_deg': 12.0,
                                      'allow_self_locking': True})
    assert p.gamma1_max > p.gamma2
