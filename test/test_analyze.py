# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
``analyze`` on bags recorded from the lockstep scenarios and on made-up bags.

A module fixture runs the ``launch`` and ``reverse`` scenarios once through
``run_scenario`` with a driver that also keeps every message it receives, and
writes them into rosbag2 bags with rosbags' Writer (MCAP and sqlite3
storage). The KPIs ``analyze`` computes from the bags must equal those
``run_scenario`` computed live within 1 %.
"""

from dataclasses import replace
import json
import math
from pathlib import Path
import shutil
import sqlite3
import subprocess
import sys

from clutch_actuator import scenarios as scenario_module
from clutch_actuator.analysis import bagdata, description, engagement, report, rig
from clutch_actuator.core.params import ModelParams
from clutch_actuator.core.plant import ClutchPlant
from clutch_actuator.nodes.common import COMMAND_QOS, MONITOR_QOS, sec_to_stamp
from clutch_actuator.tools import analyze
from clutch_actuator_interfaces.msg import (
    ActuatorState, ControllerState, EngagementCommand, EngagementStatus, PositionTarget)
import numpy as np
import pytest
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

pytestmark = pytest.mark.ros
PNG = b'\x89PNG\r\n\x1a\n'
LIVE_KEYS = ('kiss_time_s', 'sync_time_s', 'max_power_w', 'slip_energy_j', 'peak_current_a',
             'max_voltage_v')


# -- Recording helper ------------------------------------------------------------

def _msgtype(msg):
    return f'{type(msg).__module__.split(".")[0]}/msg/{type(msg).__name__}'


class RecordingDriver(scenario_module.ScenarioDriver):
    """The scenario driver, also keeping every message it receives, serialized."""

    records = None      # set per run: list of (topic, type, log time ns, CDR bytes)

    def __init__(self, scenario, *args, **kwargs):
        super().__init__(scenario, *args, **kwargs)
        self._clock_ns = 0
        depth = MONITOR_QOS
        for topic, kind in (('actuator_state', ActuatorState),
                            ('position_target', PositionTarget),
                            ('motor_voltage', Float64)):
            self.create_subscription(kind, topic, self._keeper(topic), depth)
        self.create_subscription(EngagementCommand, 'engagement_command',
                                 self._keeper('engagement_command'), COMMAND_QOS)

    def _keeper(self, topic):
        return lambda msg: self._keep(topic, msg)

    def _keep(self, topic, msg):
        header = getattr(msg, 'header', None)
        if header is not None:
            stamp = header.stamp.sec * 10 ** 9 + header.stamp.nanosec
            self._clock_ns = max(self._clock_ns, stamp)
        else:
            stamp = self._clock_ns     # receive time on the simulated clock
        self.records.append((f'{self.get_namespace()}/{topic}', _msgtype(msg), stamp,
                             bytes(serialize_message(msg))))

    def _on_joints(self, msg):
        self._keep('joint_states', msg)
        super()._on_joints(msg)

    def _on_drive(self, msg):
        self._keep('drivetrain_state', msg)
        super()._on_drive(msg)

    def _on_ctl(self, msg):
        self._keep('controller_state', msg)
        super()._on_ctl(msg)

    def _on_status(self, msg):
        self._keep('engagement_status', msg)
        super()._on_status(msg)


def write_bag(path, records, storage='mcap', files=None, drop_definitions=()):
    """
    Write (topic, type, log time ns, CDR bytes) records into a rosbag2 bag.

    :param path: bag folder (must not exist)
    :param records: the messages
    :param storage: ``mcap`` or ``sqlite3``
    :param files: {file name: text} written beside the storage file
    :param drop_definitions: message types whose stored definitions are removed
        afterwards (sqlite3 only), as in bags of recorders that store none
    """
    from rosbags.rosbag2 import StoragePlugin, Writer
    plugin = StoragePlugin.MCAP if storage == 'mcap' else StoragePlugin.SQLITE3
    store = bagdata.interface_typestore()
    path = Path(path)
    with Writer(path, version=9, storage_plugin=plugin) as writer:
        connections = {}
        for topic, kind, stamp, raw in sorted(records, key=lambda r: r[2]):
            if (topic, kind) not in connections:
                connections[topic, kind] = writer.add_connection(topic, kind, typestore=store)
            writer.write(connections[topic, kind], stamp, raw)
    for name, text in (files or {}).items():
        (path / name).write_text(text)
    if drop_definitions:
        db = next(path.glob('*.db3'))
        with sqlite3.connect(db) as con:
            for kind in drop_definitions:
                con.execute('DELETE FROM message_definitions WHERE topic_type = ?', (kind,))
    return path


def record_scenario(scenario):
    """Run a scenario through ``run_scenario``; return (live metrics, records)."""
    records = []
    driver = type('Driver', (RecordingDriver,), {'records': records})
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(scenario_module, 'ScenarioDriver', driver)
        metrics, _, _ = scenario_module.run_scenario(scenario, wall_timeout=60.0)
    return metrics, records


@pytest.fixture(scope='module')
def recorded(tmp_path_factory):
    """Record the launch (7 s) and reverse (6.5 s) scenarios once; write their bags."""
    root = tmp_path_factory.mktemp('bags')
    launch = replace(scenario_module.SCENARIOS['launch'], duration=7.0)
    reverse = replace(scenario_module.SCENARIOS['reverse'], duration=6.5)
    out = {}
    for name, scenario in (('launch', launch), ('reverse', reverse)):
        metrics, records = record_scenario(scenario)
        out[name] = metrics
        out[name + '_records'] = records
    params = (Path(__file__).resolve().parent.parent / 'config' /
              'clutch_actuator.yaml').read_text()
    out['launch_bag'] = write_bag(root / 'launch', out['launch_records'],
                                  files={'params.yaml': params})
    out['reverse_bag'] = write_bag(root / 'reverse', out['reverse_records'])
    out['sqlite_bag'] = write_bag(root / 'launch_sqlite', out['launch_records'],
                                  storage='sqlite3')
    out['root'] = root
    return out


# -- Recorded scenarios ----------------------------------------------------------

def _close(a, b, rel=0.01):
    if a is None or b is None:
        return a is None and b is None
    return math.isclose(a, b, rel_tol=rel, abs_tol=1e-9)


def test_bag_kpis_equal_the_live_ones(recorded):
    bag = bagdata.read_bag(recorded['launch_bag'], progress=False)
    assert bag.storage == 'mcap'
    assert bag.params_source == 'params.yaml'
    result = engagement.analyze_bag(bag)
    live = recorded['launch']
    overall = result['overall']
    for key in LIVE_KEYS:
        assert _close(overall[key], live[key]), (key, overall[key], live[key])
    (eng,) = result['engagements']
    assert eng['direction'] == 'forward'
    assert eng['final_state'] == 'ENGAGED'
    assert 0.15 <= eng['launch_time_s'] <= 0.25
    for key in LIVE_KEYS:
        assert _close(eng[key], live[key]), (key, eng[key], live[key])
    assert _close(eng['lockup_time_s'], live['sync_time_s'])
    assert eng['kiss_time_from_launch_s'] == pytest.approx(
        eng['kiss_time_s'] - eng['launch_time_s'])
    assert eng['max_jerk_rad_s3'] > 0.0
    assert eng['tracking_rms_rad'] > 0.0
    assert eng['peak_current_truth_a'] == pytest.approx(eng['peak_current_a'], rel=0.05)


def test_reverse_bag_is_the_de_energizing_case(recorded):
    bag = bagdata.read_bag(recorded['reverse_bag'], progress=False)
    assert bag.params_source.startswith('defaults')
    result = engagement.analyze_bag(bag)
    (eng,) = result['engagements']
    assert eng['direction'] == 'reverse'
    assert eng['lockup_time_s'] is None
    for key in LIVE_KEYS:
        assert _close(eng[key], recorded['reverse'][key]), key


def test_sqlite3_bag_reads_the_same(recorded):
    mcap = bagdata.read_bag(recorded['launch_bag'], progress=False)
    lite = bagdata.read_bag(recorded['sqlite_bag'], progress=False)
    assert lite.storage == 'sqlite3'
    a, b = engagement.analyze_bag(mcap), engagement.analyze_bag(lite)
    for key in LIVE_KEYS:
        assert a['overall'][key] == b['overall'][key]
    assert set(mcap.topics) == set(lite.topics)


def test_missing_definitions_are_taken_from_the_installed_messages(recorded, tmp_path):
    custom = ['clutch_actuator_interfaces/msg/' + name for name in
              ('ControllerState', 'EngagementStatus', 'ActuatorState', 'PositionTarget',
               'EngagementCommand')]
    path = write_bag(tmp_path / 'nodefs', recorded['launch_records'], storage='sqlite3',
                     drop_definitions=custom)
    bag = bagdata.read_bag(path, progress=False)
    assert any('no message definition stored' in note for note in bag.notes)
    assert engagement.analyze_bag(bag)['overall']['max_voltage_v'] == \
        recorded['launch']['max_voltage_v']


def test_controller_stamps_off_the_sample_clock_are_held(recorded, tmp_path):
    # In real time the controller stamps its state with its own clock, not the sample's.
    from clutch_actuator_interfaces.msg import ControllerState
    from rclpy.serialization import deserialize_message
    shifted = []
    for topic, kind, ns, raw in recorded['launch_records']:
        if topic.endswith('/controller_state'):
            msg = deserialize_message(raw, ControllerState)
            ns += 300_000
            msg.header.stamp = sec_to_stamp(ns / 1e9)
            raw = bytes(serialize_message(msg))
        shifted.append((topic, kind, ns, raw))
    bag = bagdata.read_bag(write_bag(tmp_path / 'shifted', shifted), progress=False)
    overall = engagement.analyze_bag(bag)['overall']
    for key in LIVE_KEYS:
        assert _close(overall[key], recorded['launch'][key]), key


def test_progress_bar_goes_to_stderr(recorded, capsys):
    bagdata.read_bag(recorded['launch_bag'], progress=True)
    err = capsys.readouterr().err
    assert 'msg' in err


def test_analyze_writes_report_figures_and_metrics(recorded, tmp_path):
    out = tmp_path / 'analysis'
    rc = analyze.main(['analyze', str(recorded['launch_bag']), str(recorded['reverse_bag']),
                       '--out', str(out), '--no-progress'])
    assert rc == 0
    metrics = json.loads((out / 'metrics.json').read_text())
    assert set(metrics['bags']) == {'launch', 'reverse'}
    live = recorded['launch']
    eng = metrics['bags']['launch']['engagements'][0]
    for key in LIVE_KEYS:
        assert _close(eng[key], live[key]), key
    cases = {row['case']: row for row in metrics['table2']}
    assert cases['forward']['paper_w'] == 1460.0 and cases['reverse']['paper_w'] == 297.5
    assert cases['forward']['max_power_w'] > cases['reverse']['max_power_w']
    text = (out / 'report.md').read_text()
    assert '1460' in text and '297.5' in text and 'Table II' in text
    pngs = sorted(out.glob('*.png'))
    names = {p.name for p in pngs}
    for expected in ('launch_e1_fig16.png', 'reverse_e1_fig17.png', 'fig14.png'):
        assert expected in names
    for png in pngs:
        assert png.read_bytes()[:8] == PNG
        assert f']({png.name})' in text
    assert 'Skipped' in text and 'Fig. 13' in text


def test_executable_runs_as_a_process(recorded, tmp_path):
    out = tmp_path / 'proc'
    proc = subprocess.run([sys.executable, '-m', 'clutch_actuator.tools.analyze',
                           str(recorded['sqlite_bag']), '--out', str(out)],
                          capture_output=True, text=True, timeout=50)
    assert proc.returncode == 0, proc.stderr
    assert (out / 'report.md').is_file()
    assert 'Traceback' not in proc.stderr


# -- Made-up bags ----------------------------------------------------------------

def _stamped(msg, t):
    msg.header.stamp = sec_to_stamp(t)
    return msg


def open_loop_records(duration=8.0, amplitude=1.5, frequency=0.15, t0=0.0, truth=True,
                      reference=None, params=None):
    """
    Step ClutchPlant with an open-loop sine (Fig. 13) and keep what plant_sim would publish.

    :param t0: time of the first sample less one period [s] (1.797e9: a wall clock)
    :param truth: also keep actuator_state (the simulator's ground truth)
    :param reference: None, or a function of time whose value is published as
        controller_state.reference (0.0 as the open-loop driver does)
    :param params: ModelParams of the plant (default: the defaults)
    """
    plant = ClutchPlant(params)
    kt = plant.params.motor.torque_constant
    records, dt = [], plant.params.sensors.sample_period
    for k in range(int(duration / dt)):
        t = t0 + (k + 1) * dt
        v = amplitude * math.sin(2.0 * math.pi * frequency * k * dt)
        sample = plant.step(v, dt)
        s, tr = sample.sensed, sample.truth
        ns = round(t * 1e9)
        js = _stamped(JointState(), t)
        js.name, js.position, js.velocity = ['motor'], [s.motor_position], [s.motor_velocity]
        js.effort = [kt * s.motor_current]
        state = _stamped(ActuatorState(), t)
        for name in ('motor_current', 'motor_position', 'motor_velocity', 'plate_angle',
                     'plate_velocity', 'stroke', 'normal_force', 'link_torque',
                     'clutch_torque', 'slip_speed'):
            setattr(state, name, float(getattr(tr, name)))
        state.phase = int(tr.phase)
        voltage = Float64(data=v)
        msgs = [('joint_states', js), ('motor_voltage', voltage)]
        if truth:
            msgs.append(('actuator_state', state))
        if reference is not None:
            ctl = _stamped(ControllerState(), t)
            ctl.reference, ctl.position, ctl.voltage = reference(t - t0), s.motor_position, v
            ctl.error = ctl.reference - s.motor_position
            msgs.append(('controller_state', ctl))
        for topic, msg in msgs:
            records.append((f'/rig/{topic}', _msgtype(msg), ns, bytes(serialize_message(msg))))
    return records


def test_open_loop_bag_gives_fig13_and_nothing_it_cannot(tmp_path):
    path = write_bag(tmp_path / 'open_loop', open_loop_records())
    out = tmp_path / 'out'
    rc = analyze.main(['analyze', str(path), '--out', str(out), '--no-progress'])
    assert rc == 0
    assert (out / 'open_loop_fig13.png').read_bytes()[:8] == PNG
    text = (out / 'report.md').read_text()
    for fig in ('Fig. 15', 'Fig. 16', 'Fig. 17'):
        assert fig in text
    assert 'no engagement' in text
    metrics = json.loads((out / 'metrics.json').read_text())
    assert metrics['bags']['open_loop']['engagements'] == []


def test_wall_clock_log_times_are_mapped_onto_the_stamps(tmp_path):
    # As `ros2 bag record` without use_sim_time would log a lockstep run.
    offset = 1_700_000_000 * 10 ** 9
    records = [(topic, kind, ns + offset, raw) for topic, kind, ns, raw in
               open_loop_records(duration=1.0)]
    bag = bagdata.read_bag(write_bag(tmp_path / 'wall', records), progress=False)
    assert any('mapped onto the stamp clock' in note for note in bag.notes)
    s = bagdata.signals(bag)
    k = np.arange(s['t'].size)
    assert np.allclose(s['voltage'], 1.5 * np.sin(2.0 * math.pi * 0.15 * k * 1e-3))
    assert s['t'][0] == pytest.approx(1e-3)


def status_records(transitions, end, t0=0.0, engine=20.0, launches=()):
    """
    Return EngagementStatus records at the given (time, state, kiss) and a drivetrain.

    :param t0: offset of every stamp [s] (1.797e9: a wall clock)
    :param engine: input shaft speed [rad/s] (negative: the reverse case)
    :param launches: times of LAUNCH commands on engagement_command [s]
    """
    records = []
    for t, state, kiss in transitions:
        msg = _stamped(EngagementStatus(), t0 + t)
        msg.state, msg.kiss_point_detected = state, kiss
        records.append(('/clutch/engagement_status', _msgtype(msg), round((t0 + t) * 1e9),
                        bytes(serialize_message(msg))))
    for t in launches:
        msg = _stamped(EngagementCommand(), t0 + t)
        msg.command = EngagementCommand.LAUNCH
        records.append(('/clutch/engagement_command', _msgtype(msg), round((t0 + t) * 1e9),
                        bytes(serialize_message(msg))))
    for k in range(int(end / 0.01) + 1):
        t = k * 0.01
        drive = _stamped(JointState(), t0 + t)
        drive.name = ['input_shaft', 'output_shaft', 'inertia_disk']
        out = math.copysign(min(abs(engine), 4.0 * t), engine)
        drive.velocity = [engine, out, out / 4.0]
        drive.effort = [10.0, 10.0, 0.0]
        records.append(('/clutch/drivetrain_state', _msgtype(drive), round((t0 + t) * 1e9),
                        bytes(serialize_message(drive))))
    return records


def test_several_engagements_in_one_bag(tmp_path):
    transitions = [(0.0, 0, False), (1.0, 1, False), (2.0, 2, True), (3.0, 3, True),
                   (4.0, 4, True), (4.5, 0, False), (5.0, 1, False), (6.0, 2, True)]
    path = write_bag(tmp_path / 'two', status_records(transitions, 7.0))
    bag = bagdata.read_bag(path, progress=False)
    result = engagement.analyze_bag(bag)
    first, second = result['engagements']
    assert (first['launch_time_s'], first['end_time_s']) == (1.0, 4.5)
    assert first['end'] == 'DISENGAGED' and first['kiss_time_s'] == 2.0
    assert first['kiss_time_from_launch_s'] == pytest.approx(1.0)
    assert second['launch_time_s'] == 5.0 and second['end'] == 'end of bag'
    assert second['kiss_time_s'] == 6.0
    # Without controller_state and joint_states, what needs them is None.
    assert first['peak_current_a'] is None and first['max_voltage_v'] is None
    assert first['max_power_w'] == pytest.approx(180.0)     # 10 N*m x 18 rad/s at 4.5 s


# -- Bad input ---------------------------------------------------------------------

def _run_bad(args, capsys):
    rc = analyze.main(['analyze', *map(str, args), '--no-progress'])
    err = capsys.readouterr().err.strip().splitlines()
    return rc, err


def test_bad_input_exits_2_with_one_line(recorded, tmp_path, capsys):
    not_a_bag = tmp_path / 'folder'
    not_a_bag.mkdir()
    (not_a_bag / 'notes.txt').write_text('hello')
    empty = write_bag(tmp_path / 'empty', [])
    truncated = tmp_path / 'truncated'
    shutil.copytree(recorded['launch_bag'], truncated)
    mcap = next(truncated.glob('*.mcap'))
    mcap.write_bytes(mcap.read_bytes()[:mcap.stat().st_size // 2])
    garbage = tmp_path / 'garbage'
    shutil.copytree(recorded['sqlite_bag'], garbage)
    next(garbage.glob('*.db3')).write_bytes(b'\0garbage' * 512)
    killed = tmp_path / 'killed'
    killed.mkdir()
    shutil.copy(next(recorded['launch_bag'].glob('*.mcap')), killed / 'killed_0.mcap')
    other = write_bag(tmp_path / 'other', [('/chatter', 'std_msgs/msg/Float64', 1,
                                            bytes(serialize_message(Float64(data=1.0))))])
    cases = {tmp_path / 'missing': 'no such file',
             not_a_bag: 'not a rosbag2 bag',
             empty: 'empty bag',
             truncated: 'cannot',
             garbage: 'cannot',
             killed: 'recover',
             other: 'none of the graph topics'}
    for path, words in cases.items():
        rc, err = _run_bad([path, '--out', tmp_path / 'out'], capsys)
        assert rc == 2, path
        assert len(err) == 1, err
        assert str(path) in err[0] and words in err[0], err[0]
        assert 'Traceback' not in err[0]


def test_one_bad_bag_among_good_ones_still_reports_the_good(recorded, tmp_path, capsys):
    out = tmp_path / 'out'
    rc, err = _run_bad([recorded['reverse_bag'], tmp_path / 'nope', '--out', out], capsys)
    assert rc == 2 and len(err) == 1 and 'nope' in err[0]
    assert 'reverse' in json.loads((out / 'metrics.json').read_text())['bags']


def test_usage_errors_exit_2(capsys):
    with pytest.raises(SystemExit) as exc:
        analyze.main(['analyze'])
    assert exc.value.code == 2
    assert 'usage' in capsys.readouterr().err


def test_jerk_of_a_known_signal():
    t = np.arange(0.0, 2.0, 1e-3)
    speed = 5.0 * t ** 3            # d^2/dt^2 = 30 t
    jerk = engagement.max_jerk(t, speed)
    assert jerk == pytest.approx(30.0 * t[-1], rel=0.02)


def test_torque_characteristic_fit_recovers_a_piecewise_line():
    corners_x, corners_y = [0.0, 1e-3, 2e-3, 3e-3], [0.0, 20.0, 60.0, 140.0]
    x = np.linspace(1e-5, 3e-3, 600)
    noise = np.random.default_rng(1).normal(0.0, 0.2, x.size)
    fit = report.fit_torque_characteristic(x, np.interp(x, corners_x, corners_y) + noise,
                                           segments=3)
    assert fit.knots_x == pytest.approx(corners_x, abs=5e-5)
    grid = np.linspace(0.0, 3e-3, 13)
    assert np.allclose(fit(grid), np.interp(grid, corners_x, corners_y), atol=0.5)


# -- What each bag holds: figures by their needs, rig data without ground truth ----------

WALL_CLOCK = 1_797_363_460.0     # s: a real-time recording's stamps (2026-12-15)


def _without_truth(records):
    return [r for r in records if not r[0].endswith('/actuator_state')]


def _report(tmp_path, name, *paths):
    out = tmp_path / name
    rc = analyze.main(['analyze', *map(str, paths), '--out', str(out), '--no-progress'])
    assert rc == 0
    return json.loads((out / 'metrics.json').read_text()), (out / 'report.md').read_text()


def _figures(metrics):
    return {(f['figure'], f['bag']) for f in metrics['figures']}


def _skips(metrics, figure, bag):
    return [s['reason'] for s in metrics['skipped'] if s['figure'] == figure and
            s['bag'] == bag]


def test_engagement_bags_without_ground_truth_give_every_rig_figure(recorded, tmp_path):
    launch = write_bag(tmp_path / 'launch', _without_truth(recorded['launch_records']))
    reverse = write_bag(tmp_path / 'reverse', _without_truth(recorded['reverse_records']))
    metrics, text = _report(tmp_path, 'rig', launch, reverse)
    assert _figures(metrics) == {('Fig. 14', 'all'), ('Fig. 16', 'launch'),
                                 ('Fig. 17', 'reverse'), ('Table II', 'all')}
    assert all(f['sources'] == ['rig'] for f in metrics['figures'])
    for key in ('launch', 'reverse'):
        d = metrics['bags'][key]['description']
        assert d['ground_truth'] is False and d['closed_loop'] is True
        assert d['engagements'] == 1 and d['setup'] == 'actuator'
        # The kiss point the supervisor detected is where the stroke counts from.
        (kiss,) = metrics['bags'][key]['kiss_points_rad'].values()
        assert kiss is not None and abs(kiss) < 0.05
    assert _skips(metrics, 'Fig. 13', 'launch') == [
        'a closed-loop run, not an open-loop test (the position reference moves over '
        f'{metrics["bags"]["launch"]["description"]["closed_loop_why"].split()[-2]} rad)']
    assert not any('ground truth' in s['reason'] for s in metrics['skipped'])
    # KPIs from the rig signals equal those of the bag with the truth.
    for key in LIVE_KEYS:
        assert _close(metrics['bags']['launch']['engagements'][0][key],
                      recorded['launch'][key]), key
    assert 'no (rig signals only)' in text


def test_stroke_from_the_encoder_matches_the_ground_truth(recorded):
    bag = bagdata.read_bag(recorded['launch_bag'], progress=False)
    raw = bagdata.signals(bag)
    desc = description.describe(bag, raw)
    s = engagement.relative_signals(raw, desc)
    result = engagement.analyze_bag(bag, description=desc, s=raw)
    status = bag.topic('engagement_status')
    stroke, kiss = rig.engagement_stroke(s, desc.rel(status.stamp_ns), status,
                                         result['engagements'], bag.params)
    slipping = (s['stroke'] > 0.0) & (np.abs(s['slip']) > engagement.SLIP_THRESHOLD)
    assert np.count_nonzero(slipping) > 300
    error = stroke[slipping] - s['stroke'][slipping]
    # One encoder count is 7.9 um of stroke; the quasi-static link torque leaves a few more
    # while the plate accelerates. Over a 2.4 mm stroke:
    assert abs(float(np.mean(error))) < 2e-6
    assert float(np.max(np.abs(error))) < 35e-6
    # The characteristic fitted to the rig points is the model's within 1.5 N*m.
    points = report.fig14_points(bag, s, desc, result)
    fit = report.fit_torque_characteristic(points['rig'][0], points['rig'][1])
    c = bag.params.clutch
    grid = np.linspace(0.2e-3, 2.3e-3, 12)
    model = c.friction_coefficient * c.radius * np.interp(grid, c.stroke_points,
                                                          c.normal_force_points)
    assert np.max(np.abs(fit(grid) - model)) < 1.5


def test_open_loop_bag_without_ground_truth_gives_fig13_from_the_motor_side(tmp_path):
    # The identification driver publishes a reference of 0.0: not a closed loop.
    records = open_loop_records(duration=8.0, truth=False, reference=lambda t: 0.0)
    metrics, text = _report(tmp_path, 'open', write_bag(tmp_path / 'open_loop', records))
    assert _figures(metrics) == {('Fig. 13', 'open_loop')}
    (fig13,) = metrics['figures']
    assert fig13['sources'] == ['rig']
    assert fig13['time_from'] == 'recording' and fig13['time_range_s'][0] == 0.0
    assert fig13['time_range_s'][1] == pytest.approx(8.0 - 1e-3)
    d = metrics['bags']['open_loop']['description']
    assert d['closed_loop'] is False and 'stays at 0 rad' in d['closed_loop_why']
    assert d['ground_truth'] is False and d['setup'] == 'actuator'
    (why,) = _skips(metrics, 'Fig. 15', 'open_loop')
    assert why.startswith('not closed loop: the position reference stays at 0 rad')
    overall = metrics['bags']['open_loop']['overall']
    for key in ('tracking_rms_rad', 'steady_state_error_rad', 'time_saturated_s',
                'max_power_w', 'slip_energy_j', 'sync_time_s', 'max_jerk_rad_s3'):
        assert overall[key] is None, key
    assert overall['max_voltage_v'] == pytest.approx(1.5, abs=1e-3)
    assert 'Tracking RMS' not in text and '| - | - | - | - |' in text


def test_worm_friction_from_the_motor_side_matches_the_params(write_bag_tmp):
    params = ModelParams()
    # A 3 V, 0.5 Hz sine through the clearance (the stroke past the kiss is left out).
    records = open_loop_records(duration=8.0, amplitude=3.0, frequency=0.5, truth=False)
    bag = bagdata.read_bag(write_bag_tmp(records), progress=False)
    s = bagdata.signals(bag)
    found = rig.worm_friction_from_motor(s, params)
    w, f = found['plate_speed'], found['friction']
    assert w.size > 2000
    model = rig.friction_model(w, params)
    # The worm shaft's friction, T_ca+ = 0.8, T_ca- = -0.6 N*m and b_a = 0.4 N*m*s/rad:
    # the estimate from the motor side lies on it.
    assert float(np.median(np.abs(f - model))) < 0.05
    for side in (w > 0.02, w < -0.02):
        assert np.count_nonzero(side) > 500
        assert abs(float(np.median(f[side] - model[side]))) < 0.05
    left = found['left_out']
    assert left['outside the clearance (at an end stop or past the kiss point)'] > 1000


@pytest.fixture
def write_bag_tmp(tmp_path):
    count = iter(range(100))
    return lambda records: write_bag(tmp_path / f'bag{next(count)}', records)


def test_motor_alone_skips_the_worm_shaft_panel_with_its_reasons(tmp_path):
    from clutch_actuator.identification.excitation import motor_bench_params
    records = open_loop_records(duration=3.0, amplitude=3.0, truth=True,
                                reference=lambda t: 0.0, params=motor_bench_params())
    path = write_bag(tmp_path / 'motor', records)
    metrics, text = _report(tmp_path, 'motor', path)
    assert _figures(metrics) == {('Fig. 13', 'motor')}
    assert metrics['figures'][0]['sources'] == ['rig']      # panel (a) only
    d = metrics['bags']['motor']['description']
    assert d['setup'] == 'motor' and 'beyond the released end stop' in d['setup_why']
    assert 'plate_velocity' in d['not_moving']
    reasons = _skips(metrics, 'Fig. 13(b)', 'motor')
    assert len(reasons) == 2
    assert reasons[0].startswith('from the rig signals: the worm shaft is not coupled')
    assert reasons[1].startswith('ground truth: plate_velocity does not move (range')
    assert f'Fig. 13(b) (motor): {reasons[1]}' in text


def test_closed_loop_without_engagement_has_no_engagement_kpis(tmp_path):
    # Free motion: the reference moves, the clutch stays open.
    records = open_loop_records(duration=3.0, truth=False,
                                reference=lambda t: -3.0 + 0.5 * math.sin(t))
    metrics, _ = _report(tmp_path, 'free', write_bag(tmp_path / 'free', records))
    assert ('Fig. 15', 'free') in _figures(metrics)
    assert _skips(metrics, 'Fig. 13', 'free')[0].startswith('a closed-loop run')
    overall = metrics['bags']['free']['overall']
    assert overall['max_power_w'] is None and overall['slip_energy_j'] is None
    assert overall['tracking_rms_rad'] > 0.0


def test_a_real_time_bag_is_timed_from_its_first_sample(tmp_path):
    # Wall-clock stamps as a real-time recording has them; a reverse engagement.
    transitions = [(0.0, 0, False), (1.001, 1, False), (2.0, 2, True), (4.5, 0, False)]
    assert description.LAUNCH == EngagementCommand.LAUNCH
    records = status_records(transitions, 5.0, t0=WALL_CLOCK, engine=-20.0, launches=[1.0])
    metrics, text = _report(tmp_path, 'rt', write_bag(tmp_path / 'rt', records))
    bag = metrics['bags']['rt']
    assert bag['description']['time_origin_ns'] == round(WALL_CLOCK * 1e9)
    assert bag['time_origin'].startswith('2026-12-15T')
    (eng,) = bag['engagements']
    assert eng['launch_time_s'] == pytest.approx(1.0)
    assert eng['launch_source'] == 'engagement_command (LAUNCH)'
    assert eng['approach_time_s'] == pytest.approx(1.001)
    assert eng['kiss_time_s'] == pytest.approx(2.0)
    assert eng['kiss_time_from_launch_s'] == pytest.approx(1.0)
    assert eng['direction'] == 'reverse'
    (fig17,) = [f for f in metrics['figures'] if f['figure'] == 'Fig. 17']
    assert fig17['time_from'] == 'launch'
    assert fig17['time_range_s'][0] == pytest.approx(0.0, abs=0.011)
    assert fig17['time_range_s'][1] == pytest.approx(3.5, abs=0.011)
    # Closed-loop figures need a reference: none here.
    (why,) = _skips(metrics, 'Fig. 16', 'rt')
    assert why == 'no forward engagement (see Fig. 17)'
    assert '1797' not in text and '1.797e' not in text
    assert '| `rt` | 1 | reverse | 1.000 | 2.000 | 1.000 |' in text


def test_moving_quantities_need_more_than_their_noise():
    rng = np.random.default_rng(3)
    quiet = description.motion_of('plate_velocity', rng.normal(0.0, 1e-5, 5000))
    assert not quiet.moves and 'does not move' in quiet.why_not()
    noisy = description.motion_of('output_torque', rng.normal(5.0, 0.2, 5000))
    assert not noisy.moves and noisy.threshold == pytest.approx(12 * 0.2, rel=0.1)
    ramp = description.motion_of('output_torque', np.linspace(0.0, 10.0, 5000) +
                                 rng.normal(0.0, 0.2, 5000))
    assert ramp.moves


def test_samples_near_a_voltage_step_are_left_out_of_the_friction():
    # A PRBS the 51 ms filter cannot follow: the samples within half a window of a
    # step are left out, those far from it kept.
    params = ModelParams()
    t = np.arange(4000) * 1e-3
    position = -2.0 + 0.5 * np.sin(2.0 * math.pi * 0.5 * t)
    voltage = np.where(t < 2.0, np.sin(t), np.where((t * 20).astype(int) % 2, 3.0, -3.0))
    s = {'t': t, 'position': position, 'effort': np.full(t.size, 0.05), 'voltage': voltage}
    found = rig.worm_friction_from_motor(s, params)
    kept = found['mask']
    assert kept[(t > 0.2) & (t < 1.9) & (np.abs(np.cos(2 * math.pi * 0.5 * t)) > 0.2)].all()
    assert not kept[(t > 1.98) & (t < 3.95)].any()
    assert found['left_out']['within 26 ms of a voltage step'] > 1500


def test_demo_leaves_out_the_engagement_kpis_of_free_motion():
    from clutch_actuator.tools import demo
    live = {'max_power_w': 0.0, 'slip_energy_j': 0.0, 'sync_time_s': None,
            'tracking_rms_rad': 0.011, 'max_voltage_v': 12.0}
    demo.drop_inapplicable(scenario_module.SCENARIOS['free_motion'], live)
    assert live == {'max_power_w': None, 'slip_energy_j': None, 'sync_time_s': None,
                    'tracking_rms_rad': 0.011, 'max_voltage_v': 12.0}
    launch = {'max_power_w': 1426.0, 'slip_energy_j': 405.7}
    demo.drop_inapplicable(scenario_module.SCENARIOS['launch'], launch)
    assert launch == {'max_power_w': 1426.0, 'slip_energy_j': 405.7}


def test_demo_report_describes_the_bags_by_their_data(recorded, tmp_path):
    from clutch_actuator.tools import demo
    bags = {'launch': recorded['launch_bag'], 'reverse': recorded['reverse_bag']}
    analysis = demo.write_report(bags, tmp_path)
    assert (tmp_path / 'analysis.json').is_file() and (tmp_path / 'report.md').is_file()
    assert {f['file'] for f in analysis['figures']} == {
        'launch_e1_fig16.png', 'reverse_e1_fig17.png', 'fig14.png', 'table2.png'}
    for entry in analysis['bags'].values():
        assert entry['description']['closed_loop'] is True
        assert entry['description']['ground_truth'] is True
    (fig14,) = [f for f in analysis['figures'] if f['figure'] == 'Fig. 14']
    assert fig14['sources'] == ['rig', 'ground truth']
    (fig16,) = [f for f in analysis['figures'] if f['figure'] == 'Fig. 16']
    assert fig16['time_from'] == 'launch' and fig16['time_range_s'][0] == pytest.approx(0.0)


def test_a_launch_recorded_without_actuator_state_by_the_recorder(tmp_path):
    # The recorder told to leave the simulator's ground truth out, as on a rig.
    import yaml
    from clutch_actuator.nodes.recorder import DEFAULT_TOPICS
    config = Path(__file__).resolve().parent.parent / 'config' / 'clutch_actuator.yaml'
    topics = [t for t in DEFAULT_TOPICS if t != 'actuator_state']
    params = tmp_path / 'params.yaml'
    params.write_text(config.read_text() + '\n' + yaml.safe_dump(
        {'/**/recorder': {'ros__parameters': {'topics': topics}}}))
    launch = replace(scenario_module.SCENARIOS['launch'], duration=7.0)
    live, _, _ = scenario_module.run_scenario(launch, str(params), bag=tmp_path / 'rig',
                                              wall_timeout=120.0)
    metrics, text = _report(tmp_path, 'out', tmp_path / 'rig')
    bag = metrics['bags']['rig']
    assert not any(name.endswith('/actuator_state') for name in bag['topics'])
    assert bag['description']['ground_truth'] is False
    assert _figures(metrics) == {('Fig. 14', 'all'), ('Fig. 16', 'rig'), ('Table II', 'all')}
    assert {(s['figure'], s['reason'].split(' (')[0].split(':')[0]) for s in
            metrics['skipped']} == {
        ('Fig. 13', 'a closed-loop run, not an open-loop test'),
        ('Fig. 15', 'the bag holds 1 engagement(s)'),
        ('Fig. 17', 'no reverse engagement')}
    (eng,) = bag['engagements']
    for key in LIVE_KEYS:
        assert _close(eng[key], live[key]), key
    # The characteristic from the encoder's stroke is the model's within 1.5 N*m.
    knots = metrics['torque_characteristic']
    c = ModelParams().clutch
    model = c.friction_coefficient * c.radius * np.interp(
        knots['stroke_m'], c.stroke_points, c.normal_force_points)
    assert np.max(np.abs(np.array(knots['torque_nm']) - model)) < 1.5
    assert 'Fig. 14' in text and 'ground truth stroke' not in text
