# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
What a bag's data are, described once: the facts every figure and KPI is selected by.

:func:`describe` looks at the loaded bag and its aligned signals and returns a
:class:`BagDescription` (no ROS needed):

* ``closed_loop``: the position reference (``controller_state.reference``, else
  ``position_target.position``) is finite and moves. The open-loop
  identification driver publishes a reference of 0.0 (or NaN), so having the
  topic is not the test;
* ``ground_truth``: the bag holds the simulator's ``actuator_state``;
* ``engagements``: those of :func:`~clutch_actuator.analysis.engagement.find_engagements`,
  each with the time of its LAUNCH command (``engagement_command``), the origin
  of its engagement figures;
* ``moving``: per signal its range and the threshold it must exceed to count
  as moving (:data:`MOVE_THRESHOLDS`, raised to 12 times the sample-to-sample
  noise of the signal itself); a quantity that does not move is not drawn;
* ``setup``: ``actuator`` or ``motor`` (the motor alone, uncoupled from the
  screw), from ``run_info.yaml`` when the recorder wrote one, else from the
  encoder (beyond the released end stop: the motor alone);
* ``origin_ns``: the recording's first sample (the earliest header stamp of the
  sample topics). Every time the report shows is relative to it.
"""

from dataclasses import dataclass, field
import math

import numpy as np

#: Signal -> (smallest range that counts as moving, unit). Below it, a signal is a
#: constant with sensor noise or round-off: e.g. the plate speed of a motor-alone test.
MOVE_THRESHOLDS = {
    'position': (2.0 / 145.0, 'rad'),        # two encoder counts
    'reference': (2.0 / 145.0, 'rad'),
    'error': (2.0 / 145.0, 'rad'),
    'velocity': (0.05, 'rad/s'),
    'effort': (1e-3, 'N*m'),
    'voltage': (0.01, 'V'),
    'input_speed': (0.05, 'rad/s'),
    'output_speed': (0.05, 'rad/s'),
    'disk_speed': (0.05, 'rad/s'),
    'slip': (0.05, 'rad/s'),
    'input_torque': (0.05, 'N*m'),
    'output_torque': (0.05, 'N*m'),
    'motor_current': (0.01, 'A'),
    'stroke': (1e-6, 'm'),
    'plate_angle': (1e-4, 'rad'),
    'plate_velocity': (1e-3, 'rad/s'),
    'link_torque': (0.01, 'N*m'),
    'clutch_torque': (0.05, 'N*m'),
}

#: Noise factor: a signal moves when its range exceeds this many noise standard deviations.
NOISE_FACTOR = 12.0

#: The encoder this far beyond the released end stop means the motor alone [rad].
STOP_MARGIN = 0.1

#: ``EngagementCommand.LAUNCH`` (the message package is not needed to read a bag).
LAUNCH = 1

#: A LAUNCH command this long after the status left DISENGAGED still is its command [s].
COMMAND_SLACK = 0.05


@dataclass(frozen=True)
class Motion:
    """Whether one signal moves: its range, the threshold, and the unit."""

    name: str
    span: float
    threshold: float
    unit: str

    @property
    def moves(self):
        """Return True if the range exceeds the threshold."""
        return self.span > self.threshold

    def why_not(self):
        """Return a sentence saying the signal does not move (for a skip reason)."""
        return (f'{self.name} does not move (range {self.span:.3g} {self.unit}, below the '
                f'{self.threshold:.3g} {self.unit} a moving signal exceeds)')


@dataclass
class BagDescription:
    """
    The facts of one bag that figures and KPIs are selected by.

    :param closed_loop: the reference is finite and moves
    :param closed_loop_why: one sentence on how that was decided
    :param ground_truth: ``actuator_state`` (the simulator's ground truth) is in the bag
    :param engagements: engagement dicts (start, end, states, launch_command_ns ...)
    :param motion: signal name -> :class:`Motion`
    :param setup: ``actuator``, ``motor`` (motor alone) or None (no encoder)
    :param setup_why: how the setup was decided
    :param origin_ns: time origin: the recording's first sample [ns]
    :param clock: ``lockstep``, ``real time`` or ``unknown`` (from run_info.yaml)
    """

    closed_loop: bool
    closed_loop_why: str
    ground_truth: bool
    engagements: list
    motion: dict
    setup: object
    setup_why: str
    origin_ns: int
    clock: str = 'unknown'
    signals: set = field(default_factory=set)

    def moves(self, name):
        """Return True if the signal is in the bag and moves."""
        m = self.motion.get(name)
        return m is not None and m.moves

    def rel(self, t_ns):
        """Return times [ns] as seconds from the origin."""
        return (np.asarray(t_ns, dtype=np.int64) - self.origin_ns) / 1e9

    def as_dict(self):
        """Return the description for metrics.json."""
        return {
            'closed_loop': self.closed_loop, 'closed_loop_why': self.closed_loop_why,
            'ground_truth': self.ground_truth, 'engagements': len(self.engagements),
            'setup': self.setup, 'setup_why': self.setup_why,
            'time_origin_ns': int(self.origin_ns), 'clock': self.clock,
            'moving': sorted(n for n, m in self.motion.items() if m.moves),
            'not_moving': {n: {'range': m.span, 'threshold': m.threshold, 'unit': m.unit}
                           for n, m in sorted(self.motion.items()) if not m.moves},
        }


def _noise(values):
    """Return a robust estimate of a signal's white noise (MAD of the differences / sqrt 2)."""
    d = np.diff(values)
    if d.size < 2:
        return 0.0
    mad = float(np.median(np.abs(d - np.median(d))))
    return 1.4826 * mad / math.sqrt(2.0)


def motion_of(name, values, threshold=None, unit=None):
    """
    Return the :class:`Motion` of a signal: range of its finite values against the threshold.

    :param name: signal name (a key of :data:`MOVE_THRESHOLDS` for the default threshold)
    :param values: samples
    :param threshold: smallest moving range (default: :data:`MOVE_THRESHOLDS`)
    :param unit: the unit, for messages
    """
    floor, default_unit = MOVE_THRESHOLDS.get(name, (0.0, ''))
    floor = floor if threshold is None else threshold
    values = np.asarray(values)
    if values.dtype.kind not in 'fiu':
        values = values.astype(float)
    values = values[np.isfinite(values)]
    span = float(values.max() - values.min()) if values.size else 0.0
    limit = max(floor, NOISE_FACTOR * _noise(values)) if values.size else floor
    return Motion(name, span, limit, unit or default_unit)


def origin_of(bag):
    """Return the recording's first sample [ns]: the earliest stamp of the sample topics."""
    from clutch_actuator.analysis.bagdata import SAMPLE_TOPICS
    firsts = [int(bag.topics[t].stamp_ns.min()) for t in SAMPLE_TOPICS
              if t in bag.topics and len(bag.topics[t])]
    if not firsts:
        firsts = [int(d.stamp_ns.min()) for d in bag.topics.values() if len(d)]
    return min(firsts) if firsts else int(bag.start_ns)


def _closed_loop(s):
    if 'reference' not in s:
        return False, 'no position reference in the bag (no controller_state or position_target)'
    ref = np.asarray(s['reference'], dtype=float)
    finite = np.isfinite(ref)
    if not finite.any():
        return False, 'the position reference is NaN throughout (an open-loop test)'
    m = motion_of('reference', ref)
    if not m.moves:
        value = float(np.median(ref[finite]))
        return False, (f'the position reference stays at {value:.3g} rad (range {m.span:.3g} '
                       'rad): an open-loop test, not position control')
    return True, f'the position reference moves over {m.span:.3g} rad'


def _setup(bag, s):
    info = (bag.run_info or {}).get('identification')
    if isinstance(info, dict) and info.get('setup') in ('actuator', 'motor'):
        return info['setup'], f'run_info.yaml identification.setup: {info["setup"]}'
    if 'position' not in s:
        return None, 'no encoder position in the bag'
    pos = np.asarray(s['position'], dtype=float)
    pos = pos[np.isfinite(pos)]
    if pos.size == 0:
        return None, 'the encoder position is NaN throughout'
    p = bag.params
    lower = p.plate.lower_stop * p.kinematics.conversion_ratio
    if float(pos.min()) < lower - STOP_MARGIN:
        return 'motor', (f'the encoder reads {pos.min():.2f} rad, beyond the released end stop '
                         f'of the actuator ({lower:.2f} rad): the motor alone')
    return 'actuator', "the encoder stays within the actuator's travel"


def _launch_commands(bag):
    """Return the stamps [ns] of the LAUNCH commands in the bag (sorted)."""
    cmd = bag.topic('engagement_command')
    if cmd is None or len(cmd) == 0 or 'command' not in cmd:
        return np.zeros(0, dtype=np.int64)
    launch = np.asarray(cmd['command']).astype(int) == LAUNCH
    return np.sort(cmd.stamp_ns[launch])


def describe(bag, s=None):
    """
    Return the :class:`BagDescription` of a bag.

    :param bag: :class:`~clutch_actuator.analysis.bagdata.BagData`
    :param s: its :func:`~clutch_actuator.analysis.bagdata.signals` (computed if None)
    """
    from clutch_actuator.analysis.bagdata import signals
    from clutch_actuator.analysis.engagement import find_engagements
    s = signals(bag) if s is None else s
    origin = origin_of(bag)
    closed, why = _closed_loop(s)
    motion = {name: motion_of(name, values) for name, values in s.items()
              if name not in ('t', 't_ns') and name in MOVE_THRESHOLDS}
    engagements = find_engagements(bag.topic('engagement_status'))
    commands = _launch_commands(bag)
    end_data = max((int(d.stamp_ns.max()) for d in bag.topics.values() if len(d)),
                   default=origin)
    previous_end = None
    for eng in engagements:
        start = eng['start_ns']
        ok = (commands <= start + int(COMMAND_SLACK * 1e9)) & (commands >= origin - 10 ** 9) & \
            (commands <= end_data)
        if previous_end is not None:
            ok &= commands > previous_end
        chosen = commands[ok]
        eng['launch_command_ns'] = int(chosen[-1]) if chosen.size else None
        eng['launch_ns'] = int(chosen[-1]) if chosen.size else start
        previous_end = eng['end_ns'] if eng['end_ns'] is not None else start
    setup, setup_why = _setup(bag, s)
    info = getattr(bag, 'run_info', None) or {}
    clock = 'unknown'
    ident = info.get('identification') if isinstance(info, dict) else None
    if isinstance(ident, dict) and ident.get('clock'):
        clock = str(ident['clock'])
    elif isinstance(info, dict) and info.get('clock'):
        clock = str(info['clock'])
    return BagDescription(
        closed_loop=closed, closed_loop_why=why, ground_truth=bag.has('actuator_state'),
        engagements=engagements, motion=motion, setup=setup, setup_why=setup_why,
        origin_ns=origin, clock=clock,
        signals={n for n in s if n not in ('t', 't_ns')})
