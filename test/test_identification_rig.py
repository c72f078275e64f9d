# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Identification on the rig path: the actuator through bringup's nodes, safety stops, the executable.

* Through the graph in lockstep, on ``plant_sim`` and over CAN (``can_bridge``
  and ``amplifier_emulator`` on a virtual bus): a narrow position window and a
  low current limit (parameters of ``identification_driver``) stop the program
  at the sample that crossed them, the voltage is 0 V from that sample on, the
  motor comes to rest, the bag's run_info.yaml says why, and the executable
  exits 1.
* Over CAN the lockstep run gives the arrays of ``plant_sim`` within the frames'
  resolution, and its bag identifies the plant.
* The driver in real time, with made-up steady time: a stale actuator, a
  second commander, an exception and a program outside the supply give 0 V and
  stop; samples are counted, not timed by their jittering stamps.
* ``identify`` times a real-time recording by counting samples and refuses one
  that lost a sample.
* ``identification --help`` and wrong arguments.
"""

import os
from pathlib import Path
import subprocess

from clutch_actuator.core.params import ModelParams
from clutch_actuator.identification.excitation import identification_sequence
import numpy as np
import pytest
import yaml

ROOT = Path(__file__).resolve().parent.parent
DEFAULTS = ModelParams()
KT = DEFAULTS.motor.torque_constant
DT = DEFAULTS.sensors.sample_period
COUNT = 1.0 / DEFAULTS.sensors.encoder_resolution
# A domain of this test process's own: the driver refuses to run beside a second
# commander, and a graph of another test in the same namespace would be one.
DOMAIN = 150 + os.getpid() % 80
LIMITS = {'window': ('safety.actuator.position_max', -2.5, 'position_max'),
          'current': ('safety.actuator.current_limit', 0.3, 'current')}


def overrides(**values):
    from rclpy.parameter import Parameter
    return {'identification_driver': [Parameter(k, value=v) for k, v in values.items()]}


def run(duration, backend='sim', bag=None, **safety):
    from clutch_actuator.identification.scenario import run_identification
    return run_identification(duration=duration, backend=backend, bag=bag, wall_timeout=90.0,
                              domain_id=DOMAIN, parameter_overrides=overrides(**safety))


def bag_voltages(bag):
    """Return (stamps [s], voltages) of the bag's controller_state answers."""
    from clutch_actuator.tools.identify import read_bag
    kind, stamps, volts = read_bag(bag)['voltage']
    assert kind == 'state'
    return stamps / 1e9, volts


# -- safety stops through the graph, lockstep ---------------------------------------------

@pytest.mark.ros
@pytest.mark.timeout(180)
@pytest.mark.parametrize('backend', ['sim', 'can'])
@pytest.mark.parametrize('case', ['window', 'current'])
def test_a_limit_gives_0_v_at_once_stops_the_program_and_the_bag_says_why(
        backend, case, tmp_path):
    name, limit, kind = LIMITS[case]
    bag = tmp_path / 'bag'
    out = run(1.5, backend, bag, **{name: limit})
    stop = out['stop']
    assert stop is not None and stop.limit == kind and stop.parameter == name
    assert stop.threshold == limit
    k = int(round(stop.t / DT))
    # The sample that crossed the limit is the one named; the one before was inside.
    if case == 'window':
        assert out['position'][k] > limit >= out['position'][k - 1]
        assert stop.value == out['position'][k]
    else:
        assert abs(out['effort'][k]) / KT > limit >= abs(out['effort'][k - 1]) / KT
        assert stop.value == pytest.approx(out['effort'][k] / KT)
    # The program played up to that sample, 0 V from it on, where it would drive on.
    program = identification_sequence(DEFAULTS).samples(duration=1.5)
    n = out['t'].size
    assert np.array_equal(out['voltage'][:k], program[:k])
    assert np.all(out['voltage'][k:] == 0.0) and np.any(program[k:n] != 0.0)
    # 0 V held for stop_hold_time (0.2 s); the actuator applied it: the motor is at rest.
    assert n == k + 1 + round(0.2 / DT)
    assert np.all(out['velocity'][-50:] == 0.0)
    assert np.all(np.abs(out['effort'][-50:]) / KT < 0.02)
    # The bag: every answer after the stop is 0 V, and run_info.yaml says why.
    stamps, volts = bag_voltages(bag)
    after = stamps >= stop.t - 0.25 * DT
    assert after.sum() >= n - k and np.all(volts[after] == 0.0)
    assert np.any(volts[~after] != 0.0)
    info = yaml.safe_load((bag / 'run_info.yaml').read_text())['identification']
    assert info['outcome'] == 'stopped' and info['backend'] == backend
    assert info['stop']['limit'] == kind and info['stop']['parameter'] == name
    assert info['stop']['threshold'] == limit and info['stop']['t_s'] == pytest.approx(stop.t)
    assert info['stop']['message'] == stop.message
    assert info['limits'][name] == limit
    assert (bag / 'model.yaml').is_file()


@pytest.mark.ros
@pytest.mark.timeout(120)
def test_the_motor_alone_window_is_around_its_start():
    from clutch_actuator.identification.scenario import run_identification
    out = run_identification(duration=3.0, setup='motor', wall_timeout=90.0, domain_id=DOMAIN,
                             parameter_overrides=overrides(**{'safety.motor.travel_max': 2.0}))
    stop = out['stop']
    assert stop.limit == 'position_max' and stop.parameter == 'safety.motor.travel_max'
    start = out['position'][0]
    assert start == pytest.approx(-50.0, abs=COUNT)
    assert stop.threshold == pytest.approx(start + 2.0)
    k = int(round(stop.t / DT))
    assert out['position'][k] > start + 2.0 >= out['position'][k - 1]
    assert np.all(out['voltage'][k:] == 0.0)


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.timeout(120)
def test_defaults_never_stop_the_programs_on_the_default_model():
    """The whole default programs with the default limits: no stop (figures in the README)."""
    for setup in ('actuator', 'motor'):
        from clutch_actuator.identification.scenario import run_identification
        out = run_identification(setup=setup, wall_timeout=110.0, domain_id=DOMAIN)
        assert out['stop'] is None, out['stop']
        assert out['result']['outcome'] == 'completed'


# -- over CAN in lockstep: the arrays identify fits ----------------------------------------

@pytest.mark.ros
@pytest.mark.timeout(120)
def test_lockstep_over_can_gives_the_sim_arrays_within_the_frames_resolution():
    sim = run(2.0, 'sim')
    can = run(2.0, 'can')
    assert sim['stop'] is None and can['stop'] is None
    assert can['t'].size == sim['t'].size == 2000
    assert np.array_equal(can['t'], sim['t'])
    assert np.array_equal(can['voltage'], sim['voltage'])      # the driver's program
    # The command frame carries 0.025 V steps and the current 0.01 A: over 2 s the
    # encoder differs by a count at 3 % of the samples, the current by 0.017 A (measured).
    # Over the whole program the voltage steps move the stick-slip events, and the
    # positions part by up to 18 counts; the fit below still agrees.
    assert np.max(np.abs(can['position'] - sim['position'])) <= 1.5 * COUNT
    assert np.mean(can['position'] != sim['position']) < 0.06
    assert np.mean(can['velocity'] != sim['velocity']) < 0.1
    assert np.max(np.abs(can['effort'] - sim['effort'])) / KT < 0.05
    assert np.ptp(can['position']) > 100 * COUNT


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.timeout(240)
def test_a_lockstep_can_bag_identifies_the_plant(tmp_path):
    """The whole actuator program over CAN; the model is the truth (defaults)."""
    from clutch_actuator.core.config import load_model_params
    from clutch_actuator.identification.excitation import motor_referred_coulomb
    from clutch_actuator.tools.identify import main
    bag = tmp_path / 'can'
    out = run(None, 'can', bag)
    assert out['stop'] is None and out['t'].size == round(
        identification_sequence(DEFAULTS).duration / DT)
    target = tmp_path / 'identified.yaml'
    assert main([str(bag), '--params', str(bag / 'model.yaml'), '--out', str(target)]) == 0
    fitted = load_model_params(target)
    # Measured: J_m 0.8 % off, the Coulomb levels 0.9 % and 1.5 % (the frames' 0.025 V
    # command and 0.01 A current steps); from a plant_sim bag 0.03 %, 0.05 % and 0.12 %.
    assert fitted.motor.inertia == pytest.approx(DEFAULTS.motor.inertia, rel=0.02)
    for got, want in zip(motor_referred_coulomb(fitted), motor_referred_coulomb(DEFAULTS)):
        assert got == pytest.approx(want, rel=0.03)


# -- the driver in real time, made-up steady time -----------------------------------------

class FakePublisher:
    """Keeps what the driver publishes."""

    def __init__(self):
        self.messages = []

    def publish(self, msg):
        self.messages.append(msg)

    def get_subscription_count(self):
        return 1


class Clock:
    """A steady clock that moves only when the test moves it."""

    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


def joint_state(stamp_s, position=-3.0, velocity=0.0, effort=0.0):
    from clutch_actuator.nodes.common import sec_to_stamp
    from sensor_msgs.msg import JointState
    msg = JointState(name=['motor'], position=[position], velocity=[velocity],
                     effort=[effort])
    msg.header.stamp = sec_to_stamp(stamp_s)
    return msg


@pytest.fixture
def driver(ros_context):
    """Make identification_drivers in real time, their publishers and steady clock replaced."""
    from clutch_actuator.nodes.identification import ExcitationDriver
    made = []

    def make(excitation=None, **kwargs):
        node = ExcitationDriver(excitation, namespace='/made_up', context=ros_context,
                                wait_for={}, **kwargs)
        made.append(node)
        node.pub_voltage, node.pub_state = FakePublisher(), FakePublisher()
        node._steady = Clock()
        return node
    yield make
    for node in made:
        node.destroy_node()


def feed(node, n, start=0, jitter=None, **reading):
    """Deliver samples start .. start + n - 1, one per 1 ms of the made-up clock."""
    rng = np.random.default_rng(3)
    for k in range(start, start + n):
        node._steady.now += DT
        stamp = 1.7e9 + k * DT + (rng.uniform(-0.4, 0.4) * DT if jitter else 0.0)
        node._on_joints(joint_state(stamp, **reading))
        node._watch()                               # its timer, on time


def volts(node):
    return [m.data for m in node.pub_voltage.messages]


@pytest.mark.ros
def test_real_time_samples_are_counted_not_timed_by_their_jittering_stamps(driver):
    node = driver()
    feed(node, 1000, jitter=True)
    program = identification_sequence(DEFAULTS).samples(duration=1.0)
    assert node.stop is None
    assert np.array_equal([m.voltage for m in node.pub_state.messages], program)
    assert [m.sequence for m in node.pub_state.messages] == list(range(1000))
    assert node.arrays()['voltage'].size == 1000


@pytest.mark.ros
def test_real_time_a_stale_actuator_gives_0_v_and_ends_the_run_after_the_hold(driver):
    node = driver()
    feed(node, 400)                                 # into the 6 V sine
    assert volts(node)[-1] != 0.0
    published = len(volts(node))
    for _ in range(40):                             # the timer, every check period
        node._steady.now += node.monitor.check_period
        node._watch()
        if node.stop is not None:
            break
    assert node.stop.limit == 'stale' and node.stop.parameter == 'safety.stale_timeout'
    assert node.stop.value <= 0.05
    assert volts(node)[published:] == [0.0]         # 0 V at once
    assert not node.finished.done()
    node._steady.now += 0.2                         # stop_hold_time
    node._watch()
    assert node.finished.result() == 'stopped' and node.result()['outcome'] == 'stopped'
    node.on_shutdown()
    assert volts(node)[-1] == 0.0


@pytest.mark.ros
def test_real_time_no_sample_at_all_is_a_missing_actuator(driver):
    node = driver()
    node._watch()                                   # the first check starts the clock
    stop = None
    for _ in range(2000):
        node._steady.now += node.monitor.check_period
        node._watch()
        stop = node.stop
        if stop is not None:
            break
    assert stop.limit == 'no_actuator' and 'safety.start_timeout' in stop.message
    assert 'is the actuator running and publishing /made_up/joint_states' in stop.message
    assert node.finished.result() == 'stopped'      # nothing started: no hold


@pytest.mark.ros
def test_real_time_the_program_waits_for_its_listeners_with_0_v(driver):
    node = driver()
    node.wait_for = {'controller_state': 5}         # never there
    feed(node, 50, effort=0.0)
    assert set(volts(node)) == {0.0} and not node.started
    node.wait_for = {}
    feed(node, 400, start=50)
    assert node.started and node.count == 400
    assert volts(node)[50:] == list(identification_sequence(DEFAULTS).samples(duration=0.4))


@pytest.mark.ros
def test_real_time_a_current_beyond_the_limit_answers_that_sample_with_0_v(driver):
    node = driver()
    feed(node, 350)
    feed(node, 1, start=350, effort=7.0 * KT)
    assert node.stop.limit == 'current' and volts(node)[-2:] == [0.0, 0.0]
    feed(node, 10, start=351)
    assert set(volts(node)[-10:]) == {0.0}


@pytest.mark.ros
@pytest.mark.parametrize('cause', ['writer', 'exception', 'supply', 'signal'])
def test_other_reasons_stop_the_program_with_0_v(driver, cause):
    class Program:
        duration = 1.0

        def voltage(self, t):
            if cause == 'exception' and t >= 0.3:
                raise RuntimeError('broken program')
            return 20.0 if cause == 'supply' and t >= 0.3 else 1.0
    node = driver(Program())
    feed(node, 200)
    assert volts(node)[-1] == 1.0
    if cause == 'writer':
        node.writer_conflicts = {'/made_up/motor_voltage': 2}
        node.on_writer_conflicts()
    elif cause == 'signal':
        node.request_stop('interrupted', 'interrupted by SIGINT')
    guarded = node.guarded(node._on_joints, 'subscription joint_states')
    for k in range(200, 600):
        node._steady.now += DT
        guarded(joint_state(1.7e9 + k * DT))
    limit = {'writer': 'writer_conflict', 'exception': 'internal', 'supply': 'internal',
             'signal': 'interrupted'}[cause]
    assert node.stop.limit == limit
    words = {'writer': 'another writer on /made_up/motor_voltage (2 publishers)',
             'exception': 'RuntimeError: broken program',
             'supply': 'asks for 20.0 V at t = 0.300 s, outside the supply of +/-12 V',
             'signal': 'SIGINT'}[cause]
    assert words in node.stop.message
    assert volts(node)[-1] == 0.0 and 1.0 not in volts(node)[-150:]
    assert node.finished.done()


# -- identify on a real-time recording ------------------------------------------------------

def _real_time_bag(path, drop=()):
    """Write a bag as a real-time run records it: receive stamps, run_info saying so."""
    from test_identify import run_open_loop, write_bag
    volts = identification_sequence(DEFAULTS).samples(duration=3.0)
    arrays = run_open_loop(DEFAULTS, volts)
    rng = np.random.default_rng(5)
    delay = rng.uniform(0.0, 0.9, arrays['t'].size) * DT
    delay[::97] += 6 * DT                           # stalls: a late sample, then a burst
    # Receive times: in arrival order, each a microsecond after the one before at least.
    arrival = np.maximum.accumulate(arrays['t'] + delay)
    arrays['t'] = arrival + np.arange(arrival.size) * 1e-6
    write_bag(path, arrays, drop=drop)
    (path / 'run_info.yaml').write_text(yaml.safe_dump(
        {'identification': {'setup': 'actuator', 'clock': 'real time'}}))
    return arrays


def test_identify_counts_the_samples_of_a_real_time_recording(tmp_path, capsys):
    from clutch_actuator.tools.identify import main, records_from_bag
    arrays = _real_time_bag(tmp_path / 'rt')
    kind, record = records_from_bag(tmp_path / 'rt', DEFAULTS)
    assert kind == 'free'
    assert np.allclose(np.diff(record.t), DT)
    assert main([str(tmp_path / 'rt')]) == 0
    assert 'counted: a real-time recording' in capsys.readouterr().out
    # The same bag without its run_info: the stamps are taken as times, and refused.
    (tmp_path / 'rt' / 'run_info.yaml').unlink()
    assert main([str(tmp_path / 'rt')]) == 2
    assert 'lost samples?' in capsys.readouterr().err
    assert arrays['t'].size == 3000


def test_identify_refuses_a_real_time_recording_that_lost_a_sample(tmp_path, capsys):
    from clutch_actuator.tools.identify import main
    _real_time_bag(tmp_path / 'lost', drop=(1500,))
    assert main([str(tmp_path / 'lost')]) == 2
    err = capsys.readouterr().err
    assert 'controller_state answers to joint_states samples the bag lacks' in err
    assert 'samples were lost in recording' in err


# -- the executable ---------------------------------------------------------------------

def identification(argv, monkeypatch):
    """
    Run the executable's main in this process; return its exit code.

    Its output is read with capfd, not capsys: the EventsExecutor enables
    faulthandler, which needs a real stderr.
    """
    from clutch_actuator.nodes.identification import main
    monkeypatch.setenv('ROS_DOMAIN_ID', str(DOMAIN))
    try:
        return main(['identification'] + argv)
    except SystemExit as exit_:
        return exit_.code


def params_file(tmp_path, **safety):
    path = tmp_path / 'rig.yaml'
    lines = ['/**/identification_driver:', '  ros__parameters:']
    lines += [f'    {name}: {value}' for name, value in safety.items()]
    path.write_text('\n'.join(lines) + '\n')
    return path


@pytest.mark.ros
@pytest.mark.timeout(120)
@pytest.mark.parametrize('backend', ['sim', 'can'])
def test_the_executable_exits_1_on_a_stop_and_keeps_the_bag(backend, tmp_path, monkeypatch,
                                                            capfd):
    rig = params_file(tmp_path, **{'safety.actuator.position_max': -2.5})
    bag = tmp_path / 'bag'
    code = identification(['--duration', '1.0', '--backend', backend, '--bag', str(bag),
                           '--ros-args', '--params-file', str(rig), '-p', 'lockstep:=true'],
                          monkeypatch)
    out = capfd.readouterr().out
    assert code == 1, out
    assert 'identification: STOPPED: motor position -2.497 rad above the window maximum ' \
        '-2.500 rad (safety.actuator.position_max) at t = 0.413 s; the motor got 0 V' in out
    assert f'bag: {bag} (run_info.yaml: identification.outcome stopped' in out
    assert 'warning: that leaves the safety window [-3.8, -2.5] rad' in out
    info = yaml.safe_load((bag / 'run_info.yaml').read_text())
    assert info['identification']['stop']['limit'] == 'position_max'
    assert info['command'].startswith('identification --duration 1.0')


@pytest.mark.ros
@pytest.mark.timeout(120)
def test_the_executable_prints_the_bag_and_the_identify_command(tmp_path, monkeypatch,
                                                                capfd):
    bag = tmp_path / 'motor'
    code = identification(['--setup', 'motor', '--duration', '0.8', '--bag', str(bag),
                           '--ros-args', '-p', 'lockstep:=true'], monkeypatch)
    out = capfd.readouterr().out
    assert code == 0, out
    assert 'identification: completed: 800 samples (0.800 s of the program)' in out
    assert (f'next: ros2 run clutch_actuator identify ACTUATOR_BAG --motor {bag} --params '
            f'{bag / "model.yaml"} --out identified.yaml') in out
    info = yaml.safe_load((bag / 'run_info.yaml').read_text())['identification']
    assert info['outcome'] == 'completed' and info['setup'] == 'motor'
    assert info['limits']['safety.motor.travel_max'] == 40.0


@pytest.mark.parametrize('argv, words', [
    (['--setup', 'engine'], "argument --setup: invalid choice: 'engine'"),
    (['--can-transport', 'virtual'], '--can-transport needs --backend can'),
    (['--duration', '-1'], '--duration -1.0: expected a positive number of seconds'),
    (['--duration', 'nan'], '--duration nan: expected a positive number of seconds'),
    (['--seed', '-3'], '--seed -3: expected 0 to 2147483647'),
    (['--backend', 'canopen'], "argument --backend: invalid choice: 'canopen'"),
    (['--setu', 'motor'], 'unrecognized arguments: --setu'),
])
def test_wrong_arguments_are_usage_errors_naming_the_argument(argv, words, monkeypatch,
                                                              capfd):
    import rclpy
    monkeypatch.setattr(rclpy, 'init', lambda *a, **k: pytest.fail('rclpy started'))
    assert identification(argv, monkeypatch) == 2
    err = capfd.readouterr().err
    assert err.startswith('usage: identification ') and f'identification: error: {words}' in err


@pytest.mark.ros
@pytest.mark.timeout(60)
@pytest.mark.parametrize('case', ['typo', 'range', 'order', 'bag exists'])
def test_bad_parameters_exit_2_before_anything_moves(case, tmp_path, monkeypatch, capfd):
    bag = tmp_path / 'bag'
    if case == 'typo':
        rig = params_file(tmp_path, **{'safety.actuator.position_mx': -1.0})
        words = 'unknown parameter `safety.actuator.position_mx`'
    elif case == 'range':
        rig = params_file(tmp_path, **{'safety.actuator.current_limit': 0.0})
        words = 'safety.actuator.current_limit'
    elif case == 'order':
        rig = params_file(tmp_path, **{'safety.actuator.position_min': -0.1})
        words = "parameter 'safety.actuator.position_min' = -0.1: expected a value below " \
            'safety.actuator.position_max = -0.3'
    else:
        rig = params_file(tmp_path)
        bag.mkdir()
        words = f'bag folder {bag} exists already'
    code = identification(['--bag', str(bag), '--ros-args', '--params-file', str(rig),
                           '-p', 'lockstep:=true'], monkeypatch)
    err = capfd.readouterr().err
    assert code == 2, err
    line = [x for x in err.splitlines() if x.startswith('identification: error: ')]
    assert len(line) == 1 and words in line[0], err
    assert case == 'bag exists' or not bag.exists()


@pytest.mark.ros
@pytest.mark.timeout(120)
def test_help_through_ros2_run_lists_the_options_and_the_safety_parameters():
    result = subprocess.run([str(ROOT / 'scripts' / 'ros2'), 'run', 'clutch_actuator',
                             'identification', '--help'], capture_output=True, text=True,
                            timeout=90, env=dict(os.environ, ROS_DOMAIN_ID='not-a-number'))
    assert result.returncode == 0, result.stderr
    text = result.stdout
    assert text.startswith('usage: identification ')
    for words in ('--setup {actuator,motor}', '--backend {sim,can}', '--bag DIR',
                  '--can-transport', 'exits 1', 'block /**/identification_driver (read by',
                  'safety.actuator.position_max = -0.3  [rad', 'safety.stale_timeout = 0.05',
                  'block /**/can_bridge (read by', 'block /**/plant_sim (read by'):
        assert words in text, words


@pytest.mark.ros
@pytest.mark.timeout(120)
@pytest.mark.parametrize('case', ['fine', 'offset'])
def test_the_first_check_holds_0_v_and_reports_the_encoder(case, tmp_path, monkeypatch, capfd):
    bag = tmp_path / 'check'
    argv = ['--check', '1.0', '--backend', 'can', '--bag', str(bag), '--ros-args',
            '-p', 'lockstep:=true']
    if case == 'offset':      # as if the encoder offset were wrong: home reads above the window
        argv[7:7] = ['--params-file', str(params_file(
            tmp_path, **{'safety.actuator.position_max': -3.5}))]
    code = identification(argv, monkeypatch)
    out = capfd.readouterr().out
    assert 'identification: check: 0 V for 1 s, lockstep (simulated time), can_bridge on ' \
        'virtual' in out
    if case == 'fine':
        assert code == 0, out
        assert 'check: 1000 joint_states samples' in out
        assert 'the encoder reads -3.000 to -3.000 rad at 0 V; the actuator window is ' \
            '[-3.8, -0.3] rad; peak current 0.00 A' in out
        assert 'next: ros2 run clutch_actuator identification --backend can --ros-args -p ' \
            'lockstep:=true' in out
        stamps, volts = bag_voltages(bag)
        assert volts.size >= 1000 and np.all(volts == 0.0)
    else:
        assert code == 1, out
        assert 'check STOPPED: motor position -3.000 rad above the window maximum -3.500 rad ' \
            '(safety.actuator.position_max) at t = 0.000 s' in out


def test_the_actuators_last_diagnostics_are_read_from_the_bag(tmp_path):
    from clutch_actuator.identification.scenario import actuator_diagnostics
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import get_typestore, Stores
    store = get_typestore(Stores.ROS2_JAZZY)
    Array = store.types['diagnostic_msgs/msg/DiagnosticArray']
    Status = store.types['diagnostic_msgs/msg/DiagnosticStatus']
    KeyValue = store.types['diagnostic_msgs/msg/KeyValue']
    Header = store.types['std_msgs/msg/Header']
    Time = store.types['builtin_interfaces/msg/Time']
    with Writer(tmp_path / 'bag', version=8, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection('/diagnostics', Array.__msgtype__, typestore=store)
        for k, (level, message) in enumerate([(0, 'real time'), (2, 'FAULT: bus-off')]):
            statuses = [Status(level=level, name='can_bridge: CAN bridge',
                               message=message, hardware_id='',
                               values=[KeyValue(key='rate.rx_encoder', value=str(k))]),
                        Status(level=0, name='controller: sliding mode',
                               message='ok', hardware_id='', values=[])]
            msg = Array(header=Header(stamp=Time(sec=k, nanosec=0), frame_id=''),
                        status=statuses)
            writer.write(conn, k + 1, store.serialize_cdr(msg, msg.__msgtype__))
    assert actuator_diagnostics(tmp_path / 'bag') == (
        'ERROR', 'FAULT: bus-off', {'rate.rx_encoder': '1'})
    assert actuator_diagnostics(tmp_path / 'bag', names=('plant_sim',)) is None
