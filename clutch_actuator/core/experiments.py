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
}
