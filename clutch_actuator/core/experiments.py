# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The paper's experiments as named scenarios (ROS-free definitions).

The node graph runs them through :func:`clutch_actuator.scenarios.run_scenario`,
the ROS-free closed loop through :func:`clutch_actuator.core.closed_loop.simulate`:
one definition for both.

* ``free_motion`` (Sec. V-C, Fig. 15): position tracking in the clearance, the
  controller alone; the reference starts at 0.1 s with a jump, which saturates
  the voltage for a moment as in the paper.
* ``launch`` (Sec. V-D, Fig. 16): LAUNCH at 0.2 s from home, 3 rad before the kiss
  point.
* ``reverse`` (Sec. V-E, Fig. 17): the same with the engine turning backwards.
* ``release``: the launch, then DISENGAGE at 7 s: how long the clutch takes to
  open (self-energizing resists the release; a self-locking design never opens).

Beyond the paper (the supervisor's ``tcu.mode: torque``, :mod:`clutch_actuator.core.tcu`;
the plant's heat and wear on):

* ``tcu_launch``: one launch of a series (:mod:`clutch_actuator.tcu_series`): LAUNCH
  at 0.2 s, DISENGAGE at 2.6 s, open by the end; the clutch's heat and wear carry over
  from one launch to the next (``heat_wear``), and the learnt state (``learnt``).
* ``gearshift``: PREFILL at 0.2 s, LAUNCH to 80 N*m in 0.15 s at 0.6 s (the oncoming
  clutch of a shift), DISENGAGE at 1.8 s; the fill ends 0.3 rad short of the kiss point
  and the contact is passed at up to 8 rad/s.
* ``gearshift_reverse``: the same with the engine turning backwards (de-energizing), to
  30 N*m: in reverse the motor holds at most 31.6 N*m.
"""

from dataclasses import dataclass, field
import math

from clutch_actuator.core.supervisor import Command


def free_motion_target(t):
    """Return the free-motion reference: hold home, then a 0.5 Hz sine from 0.1 s."""
    if t < 0.1:
        return -3.0, 0.0, 0.0
    w = 2.0 * math.pi * 0.5
    x = t - 0.1
    return -2.0 + 0.8 * math.sin(w * x), 0.8 * w * math.cos(w * x), -0.8 * w * w * math.sin(w * x)


@dataclass(frozen=True)
class Scenario:
    """A named experiment: duration, commands, overrides, and whether the supervisor runs."""

    name: str
    duration: float
    commands: tuple = ()            # (time s, command code, target torque, engage time)
    overrides: dict = field(default_factory=dict)  # node -> {param: value}
    target: object = None           # callable(t) -> (p, v, a) replacing the supervisor
    settle_time: float = 1.0
    description: str = ''


TCU = {'tcu.mode': 'torque'}
HEAT_WEAR = {'model.thermal.enabled': True, 'model.wear.enabled': True}
SERIES_HEAT = {**HEAT_WEAR, 'model.thermal.heat_capacity': 80.0,
               'model.thermal.conductance': 0.57}
"""``tcu_launch``'s plant: heat and wear on, and the thermal mass scaled to the rig's launch.
The rig's inertia disk takes about 0.5 kJ of slip per launch, a car's launch 8-9 kJ; C and G
scaled by that ratio (1400 -> 80 J/K, 10 -> 0.57 W/K, the same 140 s cooling time constant)
heat the clutch per launch as a car's launch heats its plate (about 6 K)."""
GEARSHIFT = {**TCU, 'tcu.fill_margin': 0.3, 'tcu.contact_speed': 8.0}
SHIFT_AT = 0.6
"""Time of the ``gearshift`` scenarios' LAUNCH [s] (the PREFILL is done by then)."""

REVERSE_SHIFT_TORQUE = 30.0
"""``gearshift_reverse``'s target [N*m]: de-energized, the motor holds at most 31.6 N*m
(:func:`clutch_actuator.core.tcu.holding_capacity`); 80 N*m is rejected with that reason."""

SHIFT_RELEASE_AT = 1.8
"""Time of the ``gearshift`` scenarios' DISENGAGE [s]."""

PAPER_SCENARIOS = ('free_motion', 'launch', 'reverse')
"""The paper's experiments (Figs. 15-17): what ``make demo`` runs by default."""

RELEASE_AT = 7.0
"""Time of the ``release`` scenario's DISENGAGE [s]: the launch has engaged by then."""

SCENARIOS = {
    'free_motion': Scenario('free_motion', 6.0, target=free_motion_target, settle_time=1.0,
                            description='position tracking in free motion (Fig. 15)'),
    'launch': Scenario('launch', 10.0, commands=((0.2, int(Command.LAUNCH), 0.0, 0.0),),
                       settle_time=0.5, description='self-energizing launch (Fig. 16)'),
    'reverse': Scenario('reverse', 10.0,
                        commands=((0.2, int(Command.LAUNCH), 0.0, 0.0),),
                        overrides={'plant_sim': {'model.drivetrain.engine_speed': -18.0}},
                        settle_time=0.5,
                        description='reverse rotation, de-energizing (Fig. 17)'),
    'release': Scenario('release', 10.0,
                        commands=((0.2, int(Command.LAUNCH), 0.0, 0.0),
                                  (RELEASE_AT, int(Command.DISENGAGE), 0.0, 0.0)),
                        settle_time=0.5,
                        description='launch, then DISENGAGE at 7 s: the release time'),
    'tcu_launch': Scenario('tcu_launch', 3.2,
                           commands=((0.2, int(Command.LAUNCH), 0.0, 0.0),
                                     (2.6, int(Command.DISENGAGE), 0.0, 0.0)),
                           overrides={'supervisor': TCU, 'plant_sim': SERIES_HEAT},
                           settle_time=0.5,
                           description='TCU launch of a series: torque mode, heat and wear'),
    'gearshift': Scenario('gearshift', 2.5,
                          commands=((0.2, int(Command.PREFILL), 0.0, 0.0),
                                    (SHIFT_AT, int(Command.LAUNCH), 80.0, 0.15),
                                    (SHIFT_RELEASE_AT, int(Command.DISENGAGE), 0.0, 0.0)),
                          overrides={'supervisor': GEARSHIFT}, settle_time=0.5,
                          description='filled clutch to 80 N*m in 0.15 s, then released'),
    'gearshift_reverse': Scenario(
        'gearshift_reverse', 2.5,
        commands=((0.2, int(Command.PREFILL), 0.0, 0.0),
                  (SHIFT_AT, int(Command.LAUNCH), REVERSE_SHIFT_TORQUE, 0.15),
                  (SHIFT_RELEASE_AT, int(Command.DISENGAGE), 0.0, 0.0)),
        overrides={'supervisor': GEARSHIFT,
                   'plant_sim': {'model.drivetrain.engine_speed': -18.0}},
        settle_time=0.5, description='the gearshift with the engine turning backwards'),
}
