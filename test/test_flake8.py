# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
ament_flake8 over the package, tests, benchmarks and scripts, as in ros2/demos.

It runs in a fresh interpreter: flake8 forks worker processes, and forking a
test process whose earlier tests left DDS threads behind can deadlock the
children.
"""

from pathlib import Path
import subprocess
import sys

import pytest

ROOT = Path(__file__).resolve().parent.parent
PATHS = ['clutch_actuator', 'test', 'bench', 'scripts', 'setup.py']
RUN = 'import sys; from ament_flake8.main import main; sys.exit(main(sys.argv[1:]))'


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8():
    paths = [str(ROOT / p) for p in PATHS if (ROOT / p).exists()]
    result = subprocess.run([sys.executable, '-c', RUN, *paths], capture_output=True,
                            text=True, timeout=110, check=False)
    assert result.returncode == 0, 'code style errors / warnings:\n' + result.stdout + \
        result.stderr
