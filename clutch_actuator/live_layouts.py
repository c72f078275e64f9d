# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The Foxglove layouts for the live view, described once (ROS-free).

Two layouts come from the one list of panels below:

* ``config/foxglove_layout.json`` (**rig**, the default): only what a rig
  measures and the graph publishes at every sample anyway (``joint_states``,
  ``drivetrain_state``, ``motor_voltage``, ``position_target``,
  ``engagement_status``). Subscribing to it makes no node build anything it
  would not build without the live view.
* ``config/foxglove_layout_sim.json`` (**sim**): the rig layout plus the
  simulator's ground truth (``actuator_state``) and the controller's update
  (``controller_state``). The plant and the controller build those two
  messages at 1 kHz only while something subscribes, so this layout costs the
  graph more (``bench/bench_live_view.py``; README, *Live view*).

``python -m clutch_actuator.live_layouts [DIR]`` writes both (``config/`` by
default); ``test_live_view`` keeps the files equal to this description.
"""

import argparse
import json
from pathlib import Path
import re
import sys

RIG = 'foxglove_layout.json'
SIM = 'foxglove_layout_sim.json'
LAYOUT_FILES = {'rig': RIG, 'sim': SIM}
"""Layout name -> file name under ``config/``."""

GROUND_TRUTH_TOPICS = ('actuator_state', 'controller_state')
"""Topics a series may read only in the sim layout (built only for a subscriber)."""

# (panel id, title, [(message path below the namespace, label), ...]).
PLOTS = [
    ('motorposition', 'Motor position and reference [rad]', [
        ('joint_states.position[0]', 'motor position, encoder (joint_states)'),
        ('position_target.position', 'trajectory target (position_target)'),
        ('controller_state.reference', 'controller reference (controller_state)'),
    ]),
    ('voltage', 'Armature voltage [V]', [
        ('motor_voltage.data', 'command (motor_voltage)'),
        ('controller_state.voltage', 'controller output (controller_state)'),
    ]),
    ('current', 'Motor torque k_t*i [N*m] and current [A]', [
        ('joint_states.effort[0]', 'k_t*i [N*m], measured current (joint_states effort)'),
        ('actuator_state.motor_current', 'current [A], simulator ground truth (actuator_state)'),
    ]),
    ('clutchtorque', 'Clutch torque [N*m]', [
        ('drivetrain_state.effort[1]', 'output shaft torque sensor (drivetrain_state)'),
        ('engagement_status.clutch_torque_estimate', 'supervisor estimate (engagement_status)'),
        ('actuator_state.clutch_torque', 'simulator ground truth (actuator_state)'),
    ]),
    ('shaftspeeds', 'Shaft speeds [rad/s]', [
        ('drivetrain_state.velocity[0]', 'input shaft (engine side)'),
        ('drivetrain_state.velocity[1]', 'output shaft'),
        ('drivetrain_state.velocity[2]', 'inertia disk (vehicle)'),
        ('engagement_status.slip_speed', 'slip speed (engagement_status)'),
    ]),
]

PLOT_OPTIONS = {
    'showXAxisLabels': True, 'showYAxisLabels': True, 'showLegend': True,
    'legendDisplay': 'floating', 'showPlotValuesInLegend': True, 'isSynced': True,
    'xAxisVal': 'timestamp', 'followingViewWidth': 10, 'sidebarDimension': 240,
}

TILES = {
    'direction': 'row', 'splitPercentage': 70,
    'first': {
        'direction': 'column', 'splitPercentage': 34,
        'first': {'direction': 'row', 'first': 'Plot!motorposition', 'second': 'Plot!voltage'},
        'second': {
            'direction': 'column', 'splitPercentage': 50,
            'first': {'direction': 'row', 'first': 'Plot!current',
                      'second': 'Plot!clutchtorque'},
            'second': 'Plot!shaftspeeds'}},
    'second': {'direction': 'column', 'splitPercentage': 40,
               'first': 'StateTransitions!supervisor', 'second': 'RawMessages!status'},
}


def _topic_key(path):
    return path.split('.', 1)[0]


def layout(kind, namespace='/clutch'):
    """
    Return the Foxglove layout ``kind`` ('rig' or 'sim') as a dict.

    :param namespace: the graph's namespace the message paths start with
    :raises ValueError: an unknown kind
    """
    if kind not in LAYOUT_FILES:
        raise ValueError(f'layout {kind!r}: expected one of {", ".join(LAYOUT_FILES)}')
    ns = namespace.rstrip('/')
    config = {}
    for panel, title, series in PLOTS:
        paths = [{'value': f'{ns}/{path}', 'enabled': True, 'timestampMethod': 'receiveTime',
                  'label': label}
                 for path, label in series
                 if kind == 'sim' or _topic_key(path) not in GROUND_TRUTH_TOPICS]
        config[f'Plot!{panel}'] = {'title': title, 'paths': paths, **PLOT_OPTIONS}
    config['StateTransitions!supervisor'] = {
        'title': 'Supervisor state', 'isSynced': True, 'showPoints': True,
        'paths': [{'value': f'{ns}/engagement_status.state_name',
                   'timestampMethod': 'receiveTime', 'label': 'supervisor state'}]}
    config['RawMessages!status'] = {
        'topicPath': f'{ns}/engagement_status', 'diffEnabled': False, 'diffMethod': 'custom',
        'diffTopicPath': '', 'showFullMessageForDiff': False, 'expansion': 'all'}
    return {'configById': config, 'globalVariables': {}, 'userNodes': {},
            'playbackConfig': {'speed': 1}, 'layout': TILES}


def layout_text(kind, namespace='/clutch'):
    """Return the layout as the JSON text written to its file."""
    return json.dumps(layout(kind, namespace), indent=2) + '\n'


_PATH = re.compile(r'^(/[A-Za-z0-9_/]+?)\.([A-Za-z0-9_.\[\]]+)$')


def message_paths(data):
    """Return every message path (``/topic.field[0]``, or a bare topic) of a layout dict."""
    paths = []
    for config in data['configById'].values():
        paths += [p['value'] for p in config.get('paths', [])]
        if 'topicPath' in config:
            paths.append(config['topicPath'])
    return paths


def layout_topics(data):
    """Return the sorted topic names a layout dict's panels read."""
    topics = set()
    for path in message_paths(data):
        match = _PATH.match(path)
        topics.add(match.group(1) if match else path)
    return sorted(topics)


def main(argv=None):
    """Write both layouts into a directory (``config/`` of the source tree by default)."""
    parser = argparse.ArgumentParser(description='Write the Foxglove layouts of the live view.')
    parser.add_argument('directory', nargs='?',
                        default=str(Path(__file__).resolve().parent.parent / 'config'),
                        help='where to write them (default: config/ of the source tree)')
    opts = parser.parse_args(argv)
    out = Path(opts.directory)
    if not out.is_dir():
        parser.error(f'{out}: not a directory')
    for kind, name in LAYOUT_FILES.items():
        (out / name).write_text(layout_text(kind))
        print(f'wrote {out / name}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
