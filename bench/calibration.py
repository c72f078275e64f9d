# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Calibration figures of the default parameter set: forward vs reverse launch.

Run: ``.venv/bin/python bench/calibration.py``. The same position trajectory
as ``test/test_calibration.py``, printed beside the paper's Table II.
"""

from pathlib import Path
import sys

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / 'test'))

from clutch_actuator.core.params import ModelParams  # noqa: E402
from clutch_actuator.core.plant import SLIPPING  # noqa: E402
import numpy as np  # noqa: E402
from plant_helpers import run_launch  # noqa: E402

PAPER = {'forward': 1460.0, 'reverse': 297.5}


def main():
    speed = ModelParams().drivetrain.engine_speed
    print(f'{"case":8} {"max|V| V":>9} {"sat %":>6} {"max|T_m| N*m":>13} {"max T_c N*m":>12} '
          f'{"slip s":>7} {"synced":>7} {"max P W":>8} {"paper W":>8}')
    for case, w in (('forward', speed), ('reverse', -speed)):
        r = run_launch(engine_speed=w)
        print(f'{case:8} {np.max(np.abs(r["voltage"])):9.2f} '
              f'{100 * np.mean(np.abs(r["voltage"]) >= 12.0):6.1f} '
              f'{np.max(np.abs(r["motor_torque"])):13.2f} '
              f'{np.max(np.abs(r["clutch_torque"])):12.1f} '
              f'{np.count_nonzero(r["phase"] == SLIPPING) * 1e-3:7.2f} '
              f'{str(bool(r["slip"][-1] == 0.0)):>7} '
              f'{np.max(np.abs(r["transmitted_power"])):8.0f} {PAPER[case]:8.1f}')


if __name__ == '__main__':
    main()
