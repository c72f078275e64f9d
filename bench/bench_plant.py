# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Plant-model speed: microseconds per 1 ms step and simulated seconds per wall second.

Run: ``make bench-plant`` (or ``.venv/bin/python bench/bench_plant.py``). Prints
figures; asserts nothing. The engagement is the calibration launch (5 s
approach, 1 s stroke) closed through a PID on the encoder, model alone.
"""

import argparse
from pathlib import Path
import statistics
import sys
import time

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / 'test'))

from clutch_actuator.core.params import ModelParams  # noqa: E402
from clutch_actuator.core.plant import ClutchPlant  # noqa: E402
from plant_helpers import launch_trajectory, PositionPid  # noqa: E402


def time_steps(plant, n, voltage=3.0):
    start = time.perf_counter()
    for _ in range(n):
        plant.step(voltage)
    return (time.perf_counter() - start) / n


def engagement(seconds):
    plant = ClutchPlant(ModelParams())
    target = launch_trajectory(2.15)
    pid = PositionPid()
    sensed = plant.last.sensed
    dt = 1e-3
    start = time.perf_counter()
    for k in range(int(seconds / dt)):
        sensed = plant.step(pid(target(k * dt), sensed, dt), dt).sensed
    return seconds / (time.perf_counter() - start)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--repeat', type=int, default=5, help='timing repetitions')
    args = parser.parse_args()
    plant = ClutchPlant(ModelParams())
    time_steps(plant, 2000)          # compile / warm up
    per_step = [time_steps(plant, 20000) * 1e6 for _ in range(args.repeat)]
    plant.reset()
    rates = [engagement(10.0) for _ in range(args.repeat)]
    print(f'plant step (1 ms sample, {plant.substeps(1e-3)} sub-steps): '
          f'median {statistics.median(per_step):.2f} us, min {min(per_step):.2f} us '
          f'over {args.repeat} x 20000 steps')
    print(f'10 s engagement with a PID on the encoder: median '
          f'{statistics.median(rates):.0f}x real time, min {min(rates):.0f}x')


if __name__ == '__main__':
    main()
