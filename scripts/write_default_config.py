# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Write ``config/clutch_actuator.yaml`` from the declared defaults, with comments.

Run after changing a default (parameter dataclasses, controller gains,
supervisor settings or a node's own parameters):
``source scripts/env.sh && python scripts/write_default_config.py``.
``test_params`` and ``test_graph`` keep the file equal to the defaults.
"""

from pathlib import Path
import sys

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from clutch_actuator.core.config import to_yaml  # noqa: E402
from clutch_actuator.nodes import (  # noqa: E402
    amplifier_emulator, can_bridge, controller, identification, live_view, plant_sim,
    supervisor)
from clutch_actuator.nodes.cli import is_shared  # noqa: E402
from clutch_actuator.nodes.parameters import STRICT_SPEC  # noqa: E402

HEADER = """\
# Parameters of the clutch_actuator node graph, in ROS 2 params-file format:
#   ros2 run clutch_actuator bringup --ros-args --params-file config/clutch_actuator.yaml
#
# `/**` is read by every node: the `model` block is the plant (motor, link,
# plate, clutch, rig, sensors); the controller derives its bounds from it and
# the supervisor its torque characteristic. The paper's parameter table lost
# its values; each comment gives the unit, the allowed range, the source
# (paper or estimated) and the reasoning behind an estimated value.
# The node blocks hold each node's own settings. Generated from the defaults
# by scripts/write_default_config.py (the tests keep them equal).
"""


def _value(value):
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(repr(v) if isinstance(v, str) else repr(float(v))
                               for v in value) + ']'
    return repr(value)


def node_block(name, specs):
    """Render one node's parameters (dotted names nested) with a comment each."""
    lines = [f'/**/{name}:', '  ros__parameters:']
    opened = []
    for spec in specs:
        parts = spec.name.split('.')
        prefix = parts[:-1]
        common = 0
        while common < min(len(prefix), len(opened)) and prefix[common] == opened[common]:
            common += 1
        opened = opened[:common]
        for part in prefix[common:]:
            lines.append('    ' + '  ' * len(opened) + f'{part}:')
            opened.append(part)
        pad = '    ' + '  ' * len(prefix)
        rng = f', {spec.range[0]} to {spec.range[1]}' if spec.range else ''
        ro = ', read-only' if spec.read_only else ''
        lines.append(f'{pad}# {spec.description} [{spec.unit or "-"}{rng}{ro}]')
        lines.append(f'{pad}{parts[-1]}: {_value(spec.default)}')
    return '\n'.join(lines) + '\n'


def render():
    """Return the whole params file."""
    text = HEADER + '/**:\n  ros__parameters:\n    use_sim_time: false\n'
    text += ('    # every node: lockstep simulated time (plant_sim publishes /clock and waits '
             'for the\n    # controller; -p lockstep:=true on the command line switches '
             'it on) [-, read-only]\n    lockstep: false\n')
    text += ('    # every node: ' + STRICT_SPEC.description + ' [-, read-only]\n'
             '    ' + STRICT_SPEC.name + ': ' + _value(STRICT_SPEC.default) + '\n')
    text += '    model:\n' + to_yaml()
    for module in (plant_sim, controller, supervisor, can_bridge, amplifier_emulator,
                   identification, live_view):
        name = getattr(module, 'NODE_NAME', module.__name__.rsplit('.', 1)[-1])
        own = [spec for spec in module.parameter_specs() if not is_shared(spec.name)]
        text += '\n' + node_block(name, own)
    return text


def main():
    path = ROOT / 'config' / 'clutch_actuator.yaml'
    path.write_text(render())
    print(f'wrote {path}')


if __name__ == '__main__':
    main()
