# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Identification (Sec. V-B): excitation, fit, params file, graph run and ``identify``.

The recordings are simulated on a "true" plant that differs from the
defaults (J_m x1.15, b_m x0.8, every friction level x1.2, b_a x0.9, a
different clutch spring), with the encoder's quantization and noise on the
torque and speed sensors; identification starts from the defaults and must
land within 5 % of the truth for every parameter it claims.
"""

from pathlib import Path
import re

from clutch_actuator.core.config import load_model_params
from clutch_actuator.core.params import ModelParams
from clutch_actuator.core.plant import ClutchPlant
from clutch_actuator.identification.excitation import (
    free_motion_range, identification_sequence, motor_bench_params, motor_bench_sequence,
    motor_referred_coulomb, PAPER_FREQUENCY, Prbs, prbs_bits, Sine)
from clutch_actuator.identification.fit import (
    FREE_MOTION_PARAMETERS, IdentificationError, identify_from_arrays, simulate_positions)
import numpy as np
from plant_helpers import PositionPid
import pytest

DEFAULTS = ModelParams()
TRUE_TABLE = (0.0, 650.0, 2000.0, 3900.0, 8600.0)
TRUE_FREE = {
    'motor.inertia': 2.5e-4 * 1.15, 'motor.friction.viscous': 1e-3 * 0.8,
    'motor.friction.coulomb_pos': 0.03 * 1.2, 'motor.friction.coulomb_neg': -0.025 * 1.2,
    'motor.friction.breakaway': 0.045 * 1.2, 'plate.friction.coulomb_pos': 0.8 * 1.2,
    'plate.friction.coulomb_neg': -0.6 * 1.2, 'plate.friction.breakaway': 1.1 * 1.2,
    'plate.friction.viscous': 0.4 * 0.9}
NOISE = {'sensors.torque_noise': 0.5, 'sensors.speed_noise': 0.05, 'sensors.seed': 11}
TRUE = DEFAULTS.with_changes(**TRUE_FREE, **NOISE,
                             **{'clutch.normal_force_points': TRUE_TABLE})
# The engagement rig: output held (a huge inertia disk), an inverter strong enough
# to keep the clutch slipping up to the last table point.
RIG = {'drivetrain.disk_inertia': 1e9, 'drivetrain.engine_torque_limit': 400.0}
COUNT = 1.0 / 145.0


def _lookup(params, name):
    for part in name.split('.'):
        params = getattr(params, part)
    return params


def run_open_loop(params, voltages):
    """Step ClutchPlant with each voltage; return what joint_states would carry."""
    plant = ClutchPlant(params)
    s = plant.last.sensed
    rows = [(0.0, s.motor_position, s.motor_velocity, s.motor_current)]
    for k, v in enumerate(voltages[:-1]):
        s = plant.step(v).sensed
        rows.append(((k + 1) * 1e-3, s.motor_position, s.motor_velocity, s.motor_current))
    data = np.array(rows)
    kt = params.motor.torque_constant
    return {'t': data[:, 0], 'voltage': np.asarray(voltages, float), 'position': data[:, 1],
            'velocity': data[:, 2], 'effort': kt * data[:, 3]}


def run_press(params, top=4.0, ramp=6.0):
    """Press into the clutch and back (PID on a slow ramp, output held); sensor arrays."""
    plant = ClutchPlant(params)
    pid = PositionPid()
    sensed = plant.last.sensed
    kt = params.motor.torque_constant
    rows = []
    total = 1.0 + 2.0 * ramp
    for k in range(int(round(total / 1e-3))):
        t = k * 1e-3
        if t < 0.5:
            ref = -3.0
        elif t < 0.5 + ramp:
            ref = -3.0 + (top + 3.0) * (t - 0.5) / ramp
        elif t < 1.0 + ramp:
            ref = top
        else:
            ref = top - (top + 3.0) * (t - 1.0 - ramp) / ramp
        sample = plant.step(pid((ref, 0.0, 0.0), sensed, 1e-3))
        sensed = sample.sensed
        rows.append((sample.truth.time, sensed.motor_position, kt * sensed.motor_current,
                     sensed.input_speed, sensed.output_speed, sensed.output_torque,
                     sample.truth.stroke))
    data = np.array(rows)
    keys = ('t', 'position', 'effort', 'input_speed', 'output_speed', 'output_torque',
            'stroke')
    return {key: data[:, i] for i, key in enumerate(keys)}


@pytest.fixture(scope='module')
def recordings():
    """Simulate the tests on the true plant: actuator, motor alone, engagement."""
    actuator = run_open_loop(TRUE, identification_sequence(DEFAULTS).samples())
    bench = run_open_loop(motor_bench_params(TRUE), motor_bench_sequence().samples())
    press = run_press(TRUE.with_changes(**RIG))
    return {'actuator': actuator, 'bench': bench, 'press': press}


def _engagement(press):
    """Return the engagement as ``identify`` takes it from a bag without ground truth."""
    from clutch_actuator.identification.fit import stroke_error_from_encoder, \
        stroke_from_encoder
    stroke = stroke_from_encoder(press['position'], press['effort'], DEFAULTS)
    return {'stroke': stroke, 'torque': press['output_torque'],
            'slip': press['input_speed'] - press['output_speed'],
            'output_speed': press['output_speed'],
            'stroke_error': stroke_error_from_encoder(DEFAULTS)}


@pytest.fixture(scope='module')
def full(recordings):
    """Identification from all three tests, starting from the defaults."""
    a = recordings['actuator']
    return identify_from_arrays(a['t'], a['voltage'], a['position'], a['velocity'],
                                bench=recordings['bench'],
                                engagement=_engagement(recordings['press']))


@pytest.fixture(scope='module')
def actuator_only(recordings):
    """Identification from the actuator's free-motion test alone."""
    a = recordings['actuator']
    return identify_from_arrays(a['t'], a['voltage'], a['position'], a['velocity'])


# -- excitation ---------------------------------------------------------------------

def _scaled_friction(params, factor):
    changes = {}
    for body in ('motor', 'plate'):
        for key in ('coulomb_pos', 'coulomb_neg', 'breakaway'):
            changes[f'{body}.friction.{key}'] = getattr(getattr(params, body).friction,
                                                        key) * factor
    return params.with_changes(**changes)


@pytest.mark.parametrize('plant', ['defaults', 'truth', 'friction x0.7', 'friction x1.3'])
def test_identification_sequence_stays_in_free_motion(plant):
    params = {'defaults': DEFAULTS, 'truth': TRUE,
              'friction x0.7': _scaled_friction(DEFAULTS, 0.7),
              'friction x1.3': _scaled_friction(DEFAULTS, 1.3)}[plant]
    sequence = identification_sequence(DEFAULTS)
    span = free_motion_range(sequence, params)
    assert span['max_normal_force'] == 0.0
    assert not span['at_stop']
    assert span['kiss_margin'] > 0.4          # rad before the kiss point
    assert span['stop_margin'] > 0.4          # rad after the released stop
    assert span['max'] - span['min'] > 2.0    # and it does move across the clearance


def test_sequences_carry_the_papers_inputs():
    sequence = identification_sequence()
    sines = {s.name: s for s in sequence.segments if isinstance(s, Sine)}
    assert sines['sine_6v'].peak_to_peak == 6.0 and sines['sine_3v'].peak_to_peak == 3.0
    assert sines['sine_slow'].frequency == PAPER_FREQUENCY
    bench = motor_bench_sequence()
    paper = {s.name: (s.peak_to_peak, s.frequency) for s in bench.segments
             if isinstance(s, Sine)}
    assert paper['sine_6v'] == (6.0, PAPER_FREQUENCY) and paper['sine_3v'] == (3.0, 0.15)
    assert any(isinstance(s, Prbs) for s in bench.segments)
    # The motor alone turns freely: far from any stop, no clutch force.
    span = free_motion_range(bench, motor_bench_params())
    assert span['max_normal_force'] == 0.0 and not span['at_stop']
    assert span['max'] - span['min'] > 15.0
    volts = sequence.samples()
    assert volts.size == round(sequence.duration / 1e-3)
    assert np.max(np.abs(volts)) <= 3.2        # 6 V peak to peak plus the offset


def test_prbs_is_seeded_binary_and_bounded():
    a, b, c = prbs_bits(500, 3, 20), prbs_bits(500, 3, 20), prbs_bits(500, 4, 20)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert set(np.unique(a)) == {-1, 1}
    total = np.cumsum(a)
    assert total.min() >= 0 and total.max() <= 20
    prbs = Prbs(2.0, 0.01, 50, seed=3, max_excursion=20, offset=0.1)
    levels = {round(prbs.voltage(0.01 * k + 0.005), 9) for k in range(50)}
    assert levels <= {2.1, -1.9}
    with pytest.raises(ValueError, match='n_bits'):
        prbs_bits(0)


def test_compiled_simulation_equals_plant_steps():
    volts = identification_sequence().samples(duration=1.5)
    plant = ClutchPlant(TRUE)
    stepped = [plant.step(v).truth.motor_position for v in volts]
    assert np.array_equal(simulate_positions(TRUE, volts, -3.0), stepped)


# -- fit ----------------------------------------------------------------------------------

def _within(value, truth, tol=0.05):
    return abs(value - truth) <= tol * abs(truth)


def test_recovers_the_truth_from_motor_alone_and_actuator_tests(full):
    # Everything but b_a and the breakaways is determined; b_a reaches the motor
    # as b_a / N_g^2, half a percent of the back-EMF damping; a breakaway rests on
    # a few stick events, too few independent stretches for a trusted interval.
    weak = {'plate.friction.viscous', 'motor.friction.breakaway', 'plate.friction.breakaway'}
    must = set(FREE_MOTION_PARAMETERS) - weak
    assert must <= set(full.identified()), full.report()
    assert 'weakly identifiable' in full.report()
    for name in FREE_MOTION_PARAMETERS:
        e = full.estimates[name]
        if e.identified:
            assert _within(e.value, TRUE_FREE[name]), (name, e.value, TRUE_FREE[name])
            assert e.relative_half_width <= 0.05 and e.source
        else:
            assert 'identifiable' in e.note and e.status != 'identified'
            assert e.relative_half_width > 0.05 or 'independent stretches' in e.note
    assert 'not claimed' in full.report() or not full.weak()


def test_actuator_alone_determines_inertia_and_lumped_friction(actuator_only):
    est = actuator_only.estimates
    assert est['motor.inertia'].identified
    assert _within(est['motor.inertia'].value, TRUE_FREE['motor.inertia'])
    for name in ('plate.friction.coulomb_pos', 'plate.friction.coulomb_neg',
                 'plate.friction.breakaway', 'plate.friction.viscous'):
        assert not est[name].identified and 'motor-alone' in est[name].note
    assert est['motor.friction.coulomb_pos'].source == 'actuator, lumped'
    # What the data do determine: the friction the motor feels, both bodies together.
    c_pos, c_neg = motor_referred_coulomb(actuator_only.params)
    t_pos, t_neg = motor_referred_coulomb(TRUE)
    assert _within(c_pos, t_pos) and _within(c_neg, t_neg)
    ng = TRUE.kinematics.conversion_ratio
    fitted = actuator_only.params
    assert _within(fitted.motor.friction.breakaway + fitted.plate.friction.breakaway / ng,
                   TRUE.motor.friction.breakaway + TRUE.plate.friction.breakaway / ng)


def test_clutch_characteristic_recovered_at_the_table_points(full):
    table = full.params.clutch.normal_force_points
    assert table[0] == 0.0
    for k in range(1, len(TRUE_TABLE)):
        e = full.estimates[f'clutch.normal_force_points[{k}]']
        assert e.identified and _within(e.value, TRUE_TABLE[k]), (k, e.value)
        assert table[k] == e.value


def test_params_file_loads_and_equals_the_estimates(full, tmp_path):
    path = tmp_path / 'identified.yaml'
    full.write(path)
    loaded = load_model_params(path)
    assert loaded == full.params
    for name, e in full.estimates.items():
        if name.startswith('clutch.normal_force_points'):
            k = int(name[name.index('[') + 1:-1])
            assert loaded.clutch.normal_force_points[k] == e.value
        else:
            assert _lookup(loaded, name) == e.value
    # Everything not identified is the starting set's.
    assert loaded.motor.resistance == DEFAULTS.motor.resistance
    assert loaded.sensors == DEFAULTS.sensors
    assert path.read_text().startswith('# Model parameters identified')


# -- bad input -------------------------------------------------------------------------

@pytest.mark.parametrize('case, match', [
    ('nan position', 'position: non-finite value nan at sample 700'),
    ('inf voltage', 'voltage: non-finite value inf'),
    ('too short', 'too short'),
    ('length', 'position: 999 values, expected 1000'),
    ('no voltage', 'voltage is 0 throughout'),
    ('moving start', 'must start at rest'),
    ('gap', 'lost samples'),
])
def test_bad_arrays_give_a_clear_error(recordings, case, match):
    a = {k: v[:1000].copy() for k, v in recordings['actuator'].items()}
    if case == 'nan position':
        a['position'][700] = np.nan
    elif case == 'inf voltage':
        a['voltage'][10] = np.inf
    elif case == 'too short':
        a = {k: v[:100] for k, v in a.items()}
    elif case == 'length':
        a['position'] = a['position'][:-1]
    elif case == 'no voltage':
        a['voltage'][:] = 0.0
    elif case == 'moving start':
        a['velocity'][0] = 6.9
    elif case == 'gap':
        a['t'][500:] += 0.01
    with pytest.raises(IdentificationError, match=match):
        identify_from_arrays(a['t'], a['voltage'], a['position'], a['velocity'])


def test_engagement_without_slip_is_refused(recordings):
    a = recordings['actuator']
    eng = _engagement(recordings['press'])
    eng['slip'] = np.zeros_like(eng['slip'])
    with pytest.raises(IdentificationError, match='slipping samples'):
        identify_from_arrays(a['t'][:600], a['voltage'][:600], a['position'][:600],
                             engagement=eng, names=())


# -- bags and the command line -------------------------------------------------------------

def _typestore():
    from rosbags.typesys import get_typestore, get_types_from_msg, Stores
    store = get_typestore(Stores.ROS2_JAZZY)
    root = Path(__file__).resolve().parent.parent / 'clutch_actuator_interfaces' / 'msg'
    text = (root / 'ControllerState.msg').read_text()
    store.register(get_types_from_msg(text, 'clutch_actuator_interfaces/msg/ControllerState'))
    return store


def write_bag(path, arrays, voltage_topic='controller_state', drive=False,
              namespace='/clutch', drop=()):
    """
    Write a rosbag2 (MCAP) bag as a recorder of the graph would see these samples.

    ``drop``: sample numbers whose joint_states message the bag loses (their
    answers stay).
    """
    from rosbags.rosbag2 import StoragePlugin, Writer
    store = _typestore()
    JointState = store.types['sensor_msgs/msg/JointState']
    Header = store.types['std_msgs/msg/Header']
    Time = store.types['builtin_interfaces/msg/Time']
    Float64 = store.types['std_msgs/msg/Float64']
    State = store.types['clutch_actuator_interfaces/msg/ControllerState']
    with Writer(path, version=8, storage_plugin=StoragePlugin.MCAP) as writer:
        conns = {'js': writer.add_connection(namespace + '/joint_states',
                                             'sensor_msgs/msg/JointState', typestore=store)}
        if voltage_topic == 'controller_state':
            conns['cs'] = writer.add_connection(namespace + '/controller_state',
                                                State.__msgtype__, typestore=store)
        elif voltage_topic == 'motor_voltage':
            conns['mv'] = writer.add_connection(namespace + '/motor_voltage',
                                                'std_msgs/msg/Float64', typestore=store)
        if drive:
            conns['dr'] = writer.add_connection(namespace + '/drivetrain_state',
                                                'sensor_msgs/msg/JointState', typestore=store)
        t0 = 1_000_000_000
        for k, t in enumerate(arrays['t']):
            ns = int(round(t * 1e9))
            header = Header(stamp=Time(sec=ns // 10 ** 9, nanosec=ns % 10 ** 9), frame_id='')
            js = JointState(header=header, name=['motor'],
                            position=np.array([arrays['position'][k]]),
                            velocity=np.array([arrays['velocity'][k]]
                                              if 'velocity' in arrays else [0.0]),
                            effort=np.array([arrays['effort'][k]]))
            if k not in drop:
                writer.write(conns['js'], t0 + ns, store.serialize_cdr(js, js.__msgtype__))
            if drive:
                dr = JointState(header=header, name=['input_shaft', 'output_shaft',
                                                     'inertia_disk'],
                                position=np.zeros(0),
                                velocity=np.array([arrays['input_speed'][k],
                                                   arrays['output_speed'][k], 0.0]),
                                effort=np.array([0.0, arrays['output_torque'][k], 0.0]))
                writer.write(conns['dr'], t0 + ns + 1000,
                             store.serialize_cdr(dr, dr.__msgtype__))
            if 'cs' in conns:
                cs = State(header=header, reference=0.0, position=arrays['position'][k],
                           error=0.0, sliding_surface=0.0, voltage=arrays['voltage'][k],
                           saturated=False, period=1e-3, sequence=k)
                writer.write(conns['cs'], t0 + ns + 400_000,
                             store.serialize_cdr(cs, cs.__msgtype__))
            elif 'mv' in conns:
                mv = Float64(data=arrays['voltage'][k])
                writer.write(conns['mv'], t0 + ns + 500_000,
                             store.serialize_cdr(mv, mv.__msgtype__))


@pytest.fixture(scope='module')
def bags(recordings, tmp_path_factory):
    root = tmp_path_factory.mktemp('bags')
    write_bag(root / 'actuator', recordings['actuator'], 'controller_state')
    write_bag(root / 'motor', recordings['bench'], 'motor_voltage')
    write_bag(root / 'press', recordings['press'], None, drive=True)
    write_bag(root / 'no_voltage', recordings['actuator'], None)
    return root


def test_identify_from_bags_equals_the_arrays(bags, full, tmp_path, capsys):
    from clutch_actuator.tools.identify import main
    import json
    out = tmp_path / 'identified.yaml'
    summary = tmp_path / 'identified.json'
    code = main([str(bags / 'actuator'), str(bags / 'press'), '--motor', str(bags / 'motor'),
                 '--out', str(out), '--json', str(summary)])
    text = capsys.readouterr().out
    assert code == 0, text
    assert 'free motion' in text and 'engagement' in text and 'motor alone' in text
    loaded = load_model_params(out)
    for name in FREE_MOTION_PARAMETERS:
        assert _lookup(loaded, name) == pytest.approx(_lookup(full.params, name), rel=1e-9)
    assert loaded.clutch.normal_force_points == pytest.approx(
        full.params.clutch.normal_force_points, rel=1e-9)
    # The intervals, their method and its settings: in the report, the params file and
    # the JSON, the same as from the arrays (deterministic: no resampling, no seed).
    assert '95 % intervals of "joint": block sandwich' in text
    assert '95 % intervals of "clutch characteristic"' in text and 'model error' in text
    assert 'weakly identifiable' in text
    head = out.read_text()
    assert '# 95 % intervals of "joint"' in head and 'deterministic' in head
    data = json.loads(summary.read_text())
    want = full.summary()
    for name, entry in want['parameters'].items():
        got = data['parameters'][name]
        assert got['status'] == entry['status'], name
        if entry['half_width'] is None:
            assert got['half_width'] is None
        else:
            assert got['half_width'] == pytest.approx(entry['half_width'], rel=1e-9)
            assert got['interval'] == pytest.approx(entry['interval'], rel=1e-9)
    for fit_name in ('motor alone', 'actuator', 'joint', 'clutch characteristic'):
        settings = data['uncertainty'][fit_name]
        assert settings['block_length_samples'] >= 1 and settings['deterministic']
        assert settings['t_quantile'] == want['uncertainty'][fit_name]['t_quantile']
    assert data['uncertainty']['clutch characteristic']['model_error'].startswith(
        'hub inertia')


@pytest.mark.parametrize('case, match', [
    ('missing', 'no such bag'),
    ('no voltage', 'neither controller_state nor motor_voltage'),
    ('no joint_states', 'no joint_states topic'),
    ('none', 'give at least one bag'),
    ('press as motor', 'neither controller_state nor motor_voltage'),
    ('motor as actuator', 'beyond the released end stop .* --motor'),
])
def test_identify_bad_bags_exit_2(bags, case, match, capsys, tmp_path):
    from clutch_actuator.tools.identify import main
    if case == 'missing':
        argv = [str(tmp_path / 'nothing')]
    elif case == 'no voltage':
        argv = [str(bags / 'no_voltage')]
    elif case == 'no joint_states':
        from rosbags.rosbag2 import StoragePlugin, Writer
        store = _typestore()
        Float64 = store.types['std_msgs/msg/Float64']
        with Writer(tmp_path / 'only_voltage', version=8,
                    storage_plugin=StoragePlugin.MCAP) as writer:
            conn = writer.add_connection('/clutch/motor_voltage', 'std_msgs/msg/Float64',
                                         typestore=store)
            writer.write(conn, 1, store.serialize_cdr(Float64(data=1.0), Float64.__msgtype__))
        argv = [str(tmp_path / 'only_voltage')]
    elif case == 'none':
        argv = []
    elif case == 'motor as actuator':
        argv = [str(bags / 'motor')]
    else:
        argv = ['--motor', str(bags / 'press')]
    assert main(argv) == 2
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert last.startswith('identify: error: ')
    assert re.search(match, last), last


# -- the graph ---------------------------------------------------------------------------

@pytest.mark.ros
@pytest.mark.parametrize('setup', ['actuator', 'motor'])
def test_lockstep_graph_run_equals_plant_steps(ros_context, setup):
    from clutch_actuator.identification.scenario import run_identification
    out = run_identification(duration=1.2, setup=setup, context=ros_context,
                             wall_timeout=60.0)
    params = DEFAULTS if setup == 'actuator' else motor_bench_params(DEFAULTS)
    sequence = identification_sequence(DEFAULTS) if setup == 'actuator' else \
        motor_bench_sequence()
    volts = sequence.samples(duration=1.2)
    direct = run_open_loop(params, volts)
    assert np.array_equal(out['voltage'], volts)
    assert np.array_equal(out['position'], direct['position'])
    assert np.array_equal(out['velocity'], direct['velocity'])
    assert np.allclose(out['t'], direct['t'], atol=1e-12)
    assert np.ptp(out['position']) > 50 * COUNT      # it did move


@pytest.mark.ros
def test_recorded_graph_run_identifies_the_plant(ros_context, tmp_path):
    from clutch_actuator.core.config import to_yaml
    from clutch_actuator.identification.scenario import run_identification
    from clutch_actuator.tools.identify import main
    params_file = tmp_path / 'true.yaml'
    params_file.write_text('/**:\n  ros__parameters:\n    model:\n' + to_yaml(TRUE, indent=6))
    bag = tmp_path / 'identification'
    out = run_identification(params_file, excitation=identification_sequence(DEFAULTS),
                             context=ros_context, bag=bag, wall_timeout=60.0)
    assert out['t'].size == round(identification_sequence(DEFAULTS).duration / 1e-3)
    result = tmp_path / 'identified.yaml'
    assert main([str(bag), '--out', str(result)]) == 0
    fitted = load_model_params(result)
    assert _within(fitted.motor.inertia, TRUE.motor.inertia)
    for got, want in zip(motor_referred_coulomb(fitted), motor_referred_coulomb(TRUE)):
        assert _within(got, want)
