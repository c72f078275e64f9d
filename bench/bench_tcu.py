# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The supervisor's cost per 1 ms sample in the paper's position mode and in the TCU torque mode.

Run: ``.venv/bin/python bench/bench_tcu.py`` (about 3 s). Prints figures; asserts
nothing. The measurements of a closed-loop launch (``simulate('launch')``, recorded
once per mode) are replayed into a fresh :class:`Supervisor` with the same commands;
the time of every ``step`` is taken (median, 99th percentile and largest, in µs), the
share of the 1 ms period it uses, and the wall time of one ``tcu_launch`` of a series
(the ROS-free closed loop, all three cores) against its simulated duration.
"""

from pathlib import Path
import sys
import time

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from clutch_actuator.core.closed_loop import ClosedLoop, simulate  # noqa: E402
from clutch_actuator.core.supervisor import Command, Measurement  # noqa: E402
import numpy as np  # noqa: E402

REPEAT = 3


def replay(mode):
    """Return the per-step times [s] of the supervisor over a recorded launch."""
    r = simulate('launch', {'tcu.mode': mode})
    s = r.series
    rows = list(zip(s['t'], s['position'], s['input_speed'], s['output_speed'],
                    s['input_torque'], s['output_torque'], s['effort'], s['engine_torque']))
    times = []
    for _ in range(REPEAT):
        sup = ClosedLoop('launch', {'tcu.mode': mode}).sup
        launched = False
        out = []
        for row in rows:
            t = float(row[0])
            if not launched and t >= 0.2:
                sup.command(Command.LAUNCH, 0.0, 0.0, t)
                launched = True
            meas = Measurement(*(float(v) for v in row))
            start = time.perf_counter()
            sup.step(meas, t=t)
            out.append(time.perf_counter() - start)
        times.append(np.array(out))
    return np.min(np.stack(times), axis=0)       # the least disturbed of the repeats


def main():
    """Print the figures."""
    print('supervisor step per 1 ms sample, launch (us): median / p99 / max, share of 1 ms')
    for mode in ('position', 'torque'):
        dt = replay(mode) * 1e6
        print(f'  {mode:8s}: {np.median(dt):6.1f} / {np.percentile(dt, 99):6.1f} / '
              f'{np.max(dt):7.1f}   {np.median(dt) / 10:.2f} % of the period')
    start = time.perf_counter()
    r = simulate('tcu_launch')
    wall = time.perf_counter() - start
    print(f'one tcu_launch ({r.metrics["samples"]} samples, 3.2 s simulated): {wall:.2f} s '
          f'wall, {3.2 / wall:.1f}x real time')


if __name__ == '__main__':
    main()
