# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""Static design relations (eqs 1, 15, 16, 22, 27) and the ``design`` executable, no ROS."""

import json
import math

from clutch_actuator.core.design import (
    actuation_torques, admissible_alpha_deg, almen_laszlo_k1, amplification_curves,
    belleville_extrema, belleville_force, DEFAULT_DIAPHRAGM_SPRING, design_table,
    gain_characteristics, gamma1, gamma2, passivity_margin, releasable, torque_amplification,
    torque_amplification_approx)
from clutch_actuator.core.errors import ParameterError
from clutch_actuator.core.params import ModelParams, to_dict
from clutch_actuator.tools.design import main
import numpy as np
import pytest
import yaml

TAN14 = 0.24932800284318068  # tan(14 deg)
R = 0.085  # R_c = r_p [m], Remark 2
PNG_SIGNATURE = b'\x89PNG\r\n\x1a\n'

TABLE_KEYS = {
    'alpha_deg', 'mu_min', 'mu_max', 'mu', 'gamma1_min', 'gamma1_max', 'gamma2',
    'passivity_margin', 'releasable', 'upsilon_min', 'upsilon_max', 'upsilon_nominal',
    'alpha_min_deg', 'conversion_ratio', 'target_torque', 'normal_force',
    'motor_torque_forward', 'motor_torque_reverse', 'motor_torque_without_wedge'}


# --- gains (15), (17) -------------------------------------------------------------------

def test_gains_by_hand():
    # gamma_1 = mu R_c = 0.38 * 0.085 = 0.0323 m
    assert gamma1(0.38, R) == pytest.approx(0.0323, rel=1e-12)
    # gamma_2 = 2 r_p tan(14 deg) = 0.17 * 0.249328 = 0.0423858 m
    assert gamma2(14.0, R) == pytest.approx(0.17 * TAN14, rel=1e-12)
    # tan(45 deg) = 1: gamma_2 = 2 * 0.1 * 1 = 0.2 m
    assert gamma2(45.0, 0.1) == pytest.approx(0.2, rel=1e-12)
    assert gamma2(0.0, 0.1) == 0.0


def test_gain_characteristics_fig10_left():
    alphas = np.array([0.0, 10.0, 14.0, 30.0])
    gains = gain_characteristics(alphas, 0.27, 0.45, R, R)
    assert gains['gamma1_min'] == pytest.approx([0.27 * R] * 4)  # flat in alpha
    assert gains['gamma1_max'] == pytest.approx([0.45 * R] * 4)
    assert gains['gamma2'] == pytest.approx(2 * R * np.tan(np.radians(alphas)))
    assert np.all(np.diff(gains['gamma2']) > 0)
    # gamma_2 crosses gamma_1max at alpha_min = atan(0.45 / 2) = 12.68 deg
    assert gains['alpha_min_deg'] == pytest.approx(math.degrees(math.atan(0.225)))


# --- torque amplification (16) ----------------------------------------------------------

def test_amplification_by_hand():
    # approximate form: 0.38 / (2 tan 14 - 0.38) = 0.38 / 0.118656 = 3.20253
    assert torque_amplification_approx(0.38, 14.0) == pytest.approx(
        0.38 / (2 * TAN14 - 0.38), rel=1e-12)
    assert torque_amplification_approx(0.38, 14.0) == pytest.approx(3.20253, rel=1e-5)
    # exact form, R_c != r_p: mu R_c = 0.3 * 0.1 = 0.03 m, 2 r_p tan 30 = 0.1 * 0.57735
    # = 0.057735 m, Upsilon = 0.03 / 0.027735 = 1.08166
    assert torque_amplification(0.3, 30.0, 0.1, 0.05) == pytest.approx(1.08166, rel=1e-5)
    # R_c = r_p: the exact form equals the approximate one
    assert torque_amplification(0.38, 14.0, R, R) == pytest.approx(
        torque_amplification_approx(0.38, 14.0), rel=1e-12)
    assert isinstance(torque_amplification(0.38, 14.0, R, R), float)


def test_amplification_monotone_in_mu_and_infinite_past_2_tan_alpha():
    mu = np.linspace(0.0, 0.8, 801)
    ups = torque_amplification_approx(mu, 14.0)
    assert isinstance(ups, np.ndarray) and ups.shape == mu.shape
    assert not np.any(np.isnan(ups))
    finite = mu < 2 * TAN14  # 0.49866
    assert np.all(np.isfinite(ups[finite])) and np.all(np.isinf(ups[~finite]))
    assert ups[0] == 0.0
    assert np.all(np.diff(ups[finite]) > 0)
    # exactly at the boundary gamma_2 = gamma_1: self-locking, inf (not a division error)
    assert torque_amplification(0.5, 45.0, 0.4, 0.1) == math.inf  # 0.2 m vs 0.2 m
    assert torque_amplification(0.3, 0.0, R, R) == math.inf  # no gamma_2 at all


def test_amplification_curves_fig10_right():
    mu = np.linspace(0.27, 0.45, 10)
    curves = amplification_curves(mu, [12.0, 14.0, 16.0], R, R)
    assert sorted(curves) == [12.0, 14.0, 16.0]
    # a steeper wedge amplifies less at every mu
    assert np.all(curves[16.0] < curves[14.0])
    # 2 tan 12 deg = 0.4251 < 0.45: the alpha = 12 deg curve self-locks in the range
    assert math.isinf(curves[12.0][-1]) and np.all(np.isfinite(curves[14.0]))


def test_amplification_rejects_bad_input():
    with pytest.raises(ParameterError, match='mu'):
        torque_amplification_approx(-0.1, 14.0)
    with pytest.raises(ParameterError, match='alpha_deg'):
        torque_amplification_approx(0.3, 90.0)
    with pytest.raises(ParameterError, match='mu'):
        torque_amplification_approx(float('nan'), 14.0)


# --- releasable-locking condition (22), (27) --------------------------------------------

def test_paper_design_alpha_14_is_releasable():
    # margin = 1 - mu_max R_c / (2 r_p tan 14) = 1 - 0.45 / 0.498656 = 0.097574
    margin = passivity_margin(0.45, 14.0, R, R)
    assert margin == pytest.approx(1 - 0.45 / (2 * TAN14), rel=1e-12)
    assert margin == pytest.approx(0.097574, rel=1e-5)
    assert releasable(0.45, 14.0, R, R) is True
    # 2 tan 12 deg = 0.42511 < 0.45: violated
    assert releasable(0.45, 12.0, R, R) is False
    assert passivity_margin(0.45, 12.0, R, R) < 0
    flags = releasable(0.45, np.array([12.0, 14.0]), R, R)
    assert flags.tolist() == [False, True]


def test_admissible_alpha():
    # eq. (27): alpha_min = atan(mu_max / 2) = atan(0.225) = 12.6804 deg
    assert admissible_alpha_deg(0.45) == pytest.approx(math.degrees(math.atan(0.225)),
                                                       rel=1e-12)
    assert admissible_alpha_deg(0.45) == pytest.approx(12.6804, abs=1e-4)
    # R_c = 2 r_p: atan(0.45 * 2 / 2) = atan(0.45) = 24.2277 deg
    assert admissible_alpha_deg(0.45, 0.2, 0.1) == pytest.approx(24.2277, abs=1e-4)
    # at alpha_min the margin is zero: the boundary itself is not releasable
    a_min = admissible_alpha_deg(0.45, R, R)
    assert passivity_margin(0.45, a_min, R, R) == pytest.approx(0.0, abs=1e-12)
    assert releasable(0.45, a_min + 1e-6, R, R)


# --- motor torque for a target clutch torque --------------------------------------------

def test_actuation_torques_by_hand():
    # mu R_c = 0.5 * 0.2 = 0.1 m, 2 r_p tan 45 = 0.2 m, T_c = 100 N*m, N_g = 10:
    # F_n = 100 / 0.1 = 1000 N; forward T_a = 100 (0.2 - 0.1) / 0.1 = 100 N*m;
    # reverse T_a = 100 (0.1 + 0.2) / 0.1 = 300 N*m; without wedge T_a = T_c = 100 N*m
    out = actuation_torques(100.0, 0.5, 45.0, 0.2, 0.1, 10.0)
    assert out['normal_force'] == pytest.approx(1000.0)
    assert out['actuator_torque_forward'] == pytest.approx(100.0)
    assert out['actuator_torque_reverse'] == pytest.approx(300.0)
    assert out['actuator_torque_without_wedge'] == pytest.approx(100.0)
    assert out['motor_torque_forward'] == pytest.approx(10.0)
    assert out['motor_torque_reverse'] == pytest.approx(30.0)
    assert out['motor_torque_without_wedge'] == pytest.approx(10.0)


def test_wedge_helps_forward_and_hurts_reverse():
    # paper design: gamma_1 = 0.0323 m, gamma_2 = 0.0423858 m, T_c = 80 N*m:
    # forward 80 * 0.0100858 / 0.0323 = 24.98 N*m, reverse 80 * 0.0746858 / 0.0323 = 184.98
    out = actuation_torques(80.0, 0.38, 14.0, R, R, 37.0)
    assert out['actuator_torque_forward'] == pytest.approx(24.980, abs=1e-3)
    assert out['actuator_torque_reverse'] == pytest.approx(184.980, abs=1e-3)
    assert out['normal_force'] == pytest.approx(80.0 / 0.0323)
    assert out['motor_torque_forward'] < out['motor_torque_without_wedge']
    assert out['motor_torque_reverse'] > out['motor_torque_without_wedge']
    # forward torque times Upsilon gives the clutch torque back, eq. (16)
    assert out['actuator_torque_forward'] * torque_amplification(0.38, 14.0, R, R) == (
        pytest.approx(80.0))
    # self-locking (mu > 2 tan alpha): the actuator has to pull back, T_a < 0
    assert actuation_torques(80.0, 0.45, 12.0, R, R, 37.0)['actuator_torque_forward'] < 0


# --- diaphragm (Belleville) spring, eq. (1) ---------------------------------------------

def test_almen_laszlo_k1_by_hand():
    # D/d = 2: K1 = (1/pi) (1/2)^2 / (3 - 2/ln 2) = 0.25 / (pi * 0.114610) = 0.694333
    assert almen_laszlo_k1(0.2, 0.1) == pytest.approx(0.694333, rel=1e-5)
    with pytest.raises(ParameterError, match='inner_diameter'):
        almen_laszlo_k1(0.1, 0.2)


def test_belleville_force_by_hand():
    # D = 0.2 m, d = 0.1 m (C = 1/K1 = 1.440231), E = 206 GPa, nu = 0.3, e = 2 mm,
    # h = 3 mm, delta = 1 mm:
    # 4 E C / (1 - nu^2) = 4 * 206e9 * 1.440231 / 0.91 = 1.304120e12 Pa
    # e delta / D^2 = 2e-3 * 1e-3 / 0.04 = 5e-5
    # (h - delta)(h - delta/2) + e^2 = 2 mm * 2.5 mm + 4 mm^2 = 9e-6 m^2
    # F = 1.304120e12 * 5e-5 * 9e-6 = 586.85 N
    force = belleville_force(1e-3, 0.2, 0.1, 2e-3, 3e-3)
    assert force == pytest.approx(586.85, rel=1e-4)
    assert belleville_force(0.0, 0.2, 0.1, 2e-3, 3e-3) == 0.0
    # flat position delta = h: F = 4 E C e^3 h / ((1 - nu^2) D^2)
    #   = 1.304120e12 * 8e-9 * 3e-3 / 0.04 = 782.47 N
    assert belleville_force(3e-3, 0.2, 0.1, 2e-3, 3e-3) == pytest.approx(782.47, rel=1e-4)


def test_belleville_characteristic_shapes_fig2():
    e = 1.5e-3
    for ratio in (0.5, 1.0, math.sqrt(2.0)):  # h/e <= sqrt(2): monotone
        delta = np.linspace(0.0, 2 * ratio * e, 401)
        force = belleville_force(delta, 0.2, 0.15, e, ratio * e)
        assert np.all(np.diff(force) > -1e-9 * force.max()), ratio
        assert belleville_extrema(e, ratio * e) is None
    for ratio in (1.6, 2.0, 2.83):  # h/e > sqrt(2): local max, then a falling branch
        h = ratio * e
        d_max, d_min = belleville_extrema(e, h)
        # delta = h -/+ sqrt((h^2 - 2 e^2) / 3)
        half = math.sqrt((h * h - 2 * e * e) / 3)
        assert (d_max, d_min) == pytest.approx((h - half, h + half))
        delta = np.linspace(d_max, d_min, 101)
        force = belleville_force(delta, 0.2, 0.15, e, h)
        assert np.all(np.diff(force) < 0), ratio
        eps = 1e-7
        assert belleville_force(d_max - eps, 0.2, 0.15, e, h) < belleville_force(
            d_max, 0.2, 0.15, e, h)
        assert belleville_force(d_min + eps, 0.2, 0.15, e, h) > belleville_force(
            d_min, 0.2, 0.15, e, h)


def test_default_diaphragm_spring_is_about_400_n():
    spring = DEFAULT_DIAPHRAGM_SPRING
    assert spring.outer_diameter == 0.2  # 200 mm clutch
    assert spring.height / spring.thickness > math.sqrt(2.0)  # degressive (Fig. 2)
    # 4 * 206e9 / (0.91 * 0.4155) * (1.5e-3)^3 * 2.4e-3 / 0.04 = 441.3 N
    assert spring.preload == pytest.approx(441.3, abs=0.1)
    assert 350.0 < spring.preload < 500.0


# --- design table -----------------------------------------------------------------------

def paper_params(**changes):
    base = {'plate.inclined_angle_deg': 14.0, 'clutch.friction_coefficient_min': 0.27,
            'clutch.friction_coefficient_max': 0.45, 'clutch.radius': R,
            'plate.pinion_radius': R}
    base.update(changes)
    return ModelParams().with_changes(**base)


def test_design_table_of_the_paper_design():
    params = paper_params()
    table = design_table(params)
    assert TABLE_KEYS <= set(table)
    assert table['releasable'] is True
    assert table['passivity_margin'] == pytest.approx(1 - 0.45 / (2 * TAN14))
    assert table['alpha_min_deg'] == pytest.approx(math.degrees(math.atan(0.225)))
    assert table['upsilon_min'] < table['upsilon_nominal'] < table['upsilon_max'] < math.inf
    assert table['upsilon_max'] == pytest.approx(0.45 / (2 * TAN14 - 0.45))
    assert table['conversion_ratio'] == pytest.approx(params.kinematics.conversion_ratio)
    assert table['target_torque'] == 80.0
    assert table['motor_torque_forward'] == pytest.approx(
        table['actuator_torque_forward'] / table['conversion_ratio'])
    assert table['gamma2'] == pytest.approx(params.gamma2)
    assert table['gamma1_max'] == pytest.approx(params.gamma1_max)


def test_design_table_of_a_self_locking_design():
    table = design_table(paper_params(**{'plate.inclined_angle_deg': 12.0,
                                         'allow_self_locking': True}))
    assert table['releasable'] is False
    assert table['upsilon_max'] == math.inf
    assert math.isfinite(table['upsilon_min'])


# --- the design executable --------------------------------------------------------------

def test_cli_table(capsys):
    assert main([]) == 0
    out = capsys.readouterr().out
    assert '(22)' in out and 'N*m' in out and 'releasable' in out


def test_cli_json_has_the_keys(capsys):
    assert main(['--json']) == 0
    data = json.loads(capsys.readouterr().out)
    assert TABLE_KEYS <= set(data)
    assert data['releasable'] is True


def test_cli_plot_writes_a_png(tmp_path, capsys):
    path = tmp_path / 'x.png'
    assert main(['--plot', path]) == 0
    assert path.read_bytes()[:8] == PNG_SIGNATURE
    assert str(path) in capsys.readouterr().out


def test_cli_rejects_alpha_violating_22(capsys):
    # 2 tan 12 deg = 0.4251 < mu_max = 0.45
    assert main(['--alpha', '12']) == 2
    captured = capsys.readouterr()
    assert '(22)' in captured.err and 'Traceback' not in captured.err
    assert len(captured.err.strip().splitlines()) == 1
    assert captured.out == ''


def test_cli_allow_self_locking(capsys):
    assert main(['--alpha', '12', '--allow-self-locking']) == 0
    capsys.readouterr()
    assert main(['--alpha', '12', '--allow-self-locking', '--json']) == 0
    data = json.loads(capsys.readouterr().out)  # strict JSON: inf encoded as null
    assert data['releasable'] is False
    assert data['upsilon_max'] is None
    assert data['passivity_margin'] < 0


def test_cli_overrides(capsys):
    assert main(['--alpha', '16', '--mu-min', '0.2', '--mu-max', '0.5', '--mu', '0.3',
                 '--target-torque', '100', '--json']) == 0
    data = json.loads(capsys.readouterr().out)
    assert (data['alpha_deg'], data['mu_min'], data['mu_max'], data['mu']) == (
        16.0, 0.2, 0.5, 0.3)
    assert data['target_torque'] == 100.0
    # alpha_min = atan(0.5 R_c / (2 r_p)), R_c = r_p in the defaults
    assert data['alpha_min_deg'] == pytest.approx(
        math.degrees(math.atan(0.5 * data['clutch_radius'] / (2 * data['pinion_radius']))))


def write_params(tmp_path, model):
    path = tmp_path / 'params.yaml'
    path.write_text(yaml.safe_dump({'/**': {'ros__parameters': {'model': model}}}))
    return path


def test_cli_params_file(tmp_path, capsys):
    model = to_dict(ModelParams().with_changes(**{'plate.inclined_angle_deg': 20.0}))
    assert main(['--params', write_params(tmp_path, model), '--json']) == 0
    assert json.loads(capsys.readouterr().out)['alpha_deg'] == 20.0
    # a file that violates (22) can be studied, or repaired on the command line
    model['plate']['inclined_angle_deg'] = 10.0
    path = write_params(tmp_path, model)
    assert main(['--params', path]) == 2
    assert '(22)' in capsys.readouterr().err
    assert main(['--params', path, '--allow-self-locking']) == 0
    assert main(['--params', path, '--alpha', '14']) == 0


@pytest.mark.parametrize('argv, needle', [
    (['--alpha', '0'], 'plate.inclined_angle_deg'),
    (['--alpha', 'nan'], 'not a finite number'),
    (['--alpha', 'steep'], 'not a number'),
    (['--mu-max', '0.35'], 'clutch.friction_coefficient'),
    (['--mu-min', '0.5', '--mu-max', '0.4'], '--mu-min'),
    (['--target-torque', '-5'], '>= 0'),
    (['--plot', 'x.pdf'], '.png'),
    (['--no-such-option'], '--no-such-option'),
])
def test_cli_bad_input_is_one_line_and_exit_2(argv, needle, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert needle in err and 'Traceback' not in err
    assert len(err.strip().splitlines()) == 1


def test_cli_bad_params_files(tmp_path, capsys):
    missing = tmp_path / 'missing.yaml'
    assert main(['--params', missing]) == 2
    assert 'missing.yaml' in capsys.readouterr().err
    broken = tmp_path / 'broken.yaml'
    broken.write_text('/**: {ros__parameters: [unclosed\n')
    assert main(['--params', broken]) == 2
    assert 'YAML' in capsys.readouterr().err
    model = to_dict(ModelParams())
    model['clutch']['radius'] = 'wide'
    assert main(['--params', write_params(tmp_path, model)]) == 2
    assert 'clutch.radius' in capsys.readouterr().err
    unwritable = tmp_path / 'no_dir' / 'x.png'
    assert main(['--plot', unwritable]) == 2
    assert 'x.png' in capsys.readouterr().err


def test_cli_help_returns_zero(capsys):
    assert main(['--help']) == 0
    assert '--allow-self-locking' in capsys.readouterr().out
