# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Write ``test/data/paper_baseline.json``: the paper's scenarios as the closed loop runs them.

For each of ``free_motion``, ``launch`` and ``reverse`` it stores every metric of
:func:`clutch_actuator.core.closed_loop.simulate` except the timing ones
(``wall_time_s``, ``real_time_factor``) and a sha256 of every series array's bytes.
``test_plant_heat_wear`` recomputes them and asserts equality (of the metrics, and of
the series the file records: a series added later, such as ``engine_torque``, is a new
column, not a change), so a change of the plant that leaves its new features off cannot
move the paper's results by one bit.

The committed file was written from commit 5d5fa8c (before the clutch heat and wear
model). Rewrite it only for a change that is meant to move the paper's scenarios:
``source scripts/env.sh && python scripts/write_paper_baseline.py``.
"""

import hashlib
import json
from pathlib import Path
import sys

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from clutch_actuator.core.closed_loop import simulate  # noqa: E402

SCENARIOS = ('free_motion', 'launch', 'reverse')
TIMING = ('wall_time_s', 'real_time_factor')
OUT = ROOT / 'test' / 'data' / 'paper_baseline.json'


def series_hashes(series):
    """Return {name: sha256 hex of the array's dtype and bytes} for one run's series."""
    out = {}
    for name in sorted(series):
        array = series[name]
        digest = hashlib.sha256(str(array.dtype).encode())
        digest.update(array.tobytes())
        out[name] = digest.hexdigest()
    return out


def baseline(name):
    """Return {'metrics': ..., 'series_sha256': ...} of one scenario run now."""
    result = simulate(name)
    metrics = {k: v for k, v in result.metrics.items() if k not in TIMING}
    return {'metrics': metrics, 'series_sha256': series_hashes(result.series)}


def main():
    """Run the scenarios and write the file."""
    data = {name: baseline(name) for name in SCENARIOS}
    OUT.write_text(json.dumps(data, indent=1, sort_keys=True) + '\n')
    print(f'wrote {OUT}')


if __name__ == '__main__':
    main()
