# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""Shared scenario helpers for the plant-model tests (no ROS)."""

from clutch_actuator.core.params import ModelParams
from clutch_actuator.core.plant import ClutchPlant
from clutch_actuator.core.trajectory import Quintic
import numpy as np


def frictionless(params=None, springs=False, **changes):
    """Return parameters with every friction and drag term (and the springs) switched off."""
    params = params or ModelParams()
    zero = {'coulomb_pos': 0.0, 'coulomb_neg': 0.0, 'breakaway': 0.0, 'viscous': 0.0}
    dotted = {f'{body}.friction.{k}': v for body in ('motor', 'plate') for k, v in zero.items()}
    dotted.update({'drivetrain.drag_coulomb': 0.0, 'drivetrain.drag_viscous': 0.0})
    if not springs:
        dotted.update({'plate.return_spring_preload': 0.0, 'plate.return_spring_rate': 0.0})
    dotted.update(changes)
    return params.with_changes(**dotted)


def launch_trajectory(clamp_position, home=-3.0, t_start=0.2, approach=5.0, stroke=1.0):
    """Home -> kiss point (0 rad) -> clamp position, as in the engagement test of Sec. V-D."""
    approach_seg = Quintic(t_start, approach, home, 0.0)
    stroke_seg = Quintic(t_start + approach, stroke, 0.0, clamp_position)

    def target(t):
        return (approach_seg if t < stroke_seg.t0 else stroke_seg).sample(t)
    return target


class PositionPid:
    """
    A plain PID position loop on the encoder signals, standing in for a controller.

    The plant tests only need *a* closed loop that follows the same position
    trajectory in every case; the sliding-mode law has its own tests.
    """

    def __init__(self, kp=25.0, kd=0.05, ki=60.0, limit=12.0):
        self.kp, self.kd, self.ki, self.limit = kp, kd, ki, limit
        self.integral = 0.0

    def __call__(self, target, sensed, dt):
        pos, vel, _ = target
        err = pos - sensed.motor_position
        self.integral += err * dt
        v = self.kp * err + self.kd * (vel - sensed.motor_velocity) + self.ki * self.integral
        return max(-self.limit, min(self.limit, v))


def run_launch(params=None, engine_speed=None, clamp_position=2.15, duration=12.0):
    """
    Run the launch trajectory in closed loop; return a dict of numpy arrays.

    Keys: t, voltage, motor_torque, clutch_torque, slip, phase, normal_force,
    transmitted_power, output_speed, error.
    """
    plant = ClutchPlant(params or ModelParams())
    plant.reset(engine_speed=engine_speed)
    target = launch_trajectory(clamp_position)
    pid = PositionPid()
    dt = plant.params.sensors.sample_period
    sensed = plant.last.sensed
    rows = []
    for k in range(int(round(duration / dt))):
        ref = target(k * dt)
        sample = plant.step(pid(ref, sensed, dt), dt)
        sensed, truth = sample.sensed, sample.truth
        rows.append((truth.time, truth.voltage, truth.motor_torque, truth.clutch_torque,
                     truth.slip_speed, truth.phase, truth.normal_force,
                     sensed.output_torque * sensed.output_speed, truth.output_speed,
                     ref[0] - truth.motor_position))
    names = ('t', 'voltage', 'motor_torque', 'clutch_torque', 'slip', 'phase',
             'normal_force', 'transmitted_power', 'output_speed', 'error')
    data = np.array(rows)
    out = {name: data[:, i] for i, name in enumerate(names)}
    out['plant'] = plant
    return out
