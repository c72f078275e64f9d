# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""ament_pep257 docstring conventions, as in ros2/demos (in a fresh interpreter, as flake8)."""

from pathlib import Path
import subprocess
import sys

import pytest

ROOT = Path(__file__).resolve().parent.parent
RUN = 'import sys; from ament_pep257.main import main; sys.exit(main(sys.argv[1:]))'


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257():
    paths = [str(ROOT / p) for p in ('clutch_actuator', 'test', 'bench', 'scripts')
             if (ROOT / p).exists()]
    result = subprocess.run([sys.executable, '-c', RUN, *paths], capture_output=True,
                            text=True, timeout=110, check=False)
    assert result.returncode == 0, 'docstring errors:\n' + result.stdout + result.stderr
