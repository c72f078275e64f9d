# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""Each executable in setup.py resolves the way `ros2 run clutch_actuator <exe>` resolves it."""

import ast
import os
from pathlib import Path
import subprocess

from ament_index_python.packages import get_package_prefix, get_package_share_directory
import pytest

ROOT = Path(__file__).resolve().parent.parent
pytestmark = pytest.mark.ros


def declared_executables():
    tree = ast.parse((ROOT / 'setup.py').read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign) and any(
                isinstance(t, ast.Name) and t.id == 'EXECUTABLES' for t in node.targets):
            return sorted(ast.literal_eval(node.value))
    raise AssertionError('setup.py declares no EXECUTABLES table')


def test_setup_declares_executables():
    assert 'demo' in declared_executables()


@pytest.mark.parametrize('exe', declared_executables())
def test_executable_resolves_like_ros2_run(exe):
    prefix = get_package_prefix('clutch_actuator')
    path = Path(prefix) / 'lib' / 'clutch_actuator' / exe
    assert path.is_file(), path
    assert os.access(path, os.X_OK), f'{path} is not executable'


def test_config_is_installed_to_share():
    share = Path(get_package_share_directory('clutch_actuator'))
    installed = {p.name for p in (share / 'config').iterdir()}
    assert {p.name for p in (ROOT / 'config').iterdir()} <= installed
    assert (share / 'package.xml').is_file()


def test_ros2_shim_lists_and_runs_executables():
    listed = subprocess.run([str(ROOT / 'scripts' / 'ros2'), 'pkg', 'executables',
                             'clutch_actuator'], capture_output=True, text=True, timeout=30,
                            check=True)
    assert {line.split()[1] for line in listed.stdout.splitlines()} == set(
        declared_executables())
    missing = subprocess.run([str(ROOT / 'scripts' / 'ros2'), 'run', 'clutch_actuator',
                              'no_such_exe'], capture_output=True, text=True, timeout=30)
    assert missing.returncode != 0 and 'No executable found: no_such_exe' in missing.stderr
    demo_help = subprocess.run([str(ROOT / 'scripts' / 'ros2'), 'run', 'clutch_actuator',
                                'demo', '--help'], capture_output=True, text=True, timeout=60)
    assert demo_help.returncode == 0 and '--scenario' in demo_help.stdout


def test_installed_design_runs_from_the_install_prefix():
    """The installed package carries the core: `design --json` runs through ros2 run."""
    import json
    result = subprocess.run([str(ROOT / 'scripts' / 'ros2'), 'run', 'clutch_actuator', 'design',
                             '--json'], capture_output=True, text=True, timeout=60,
                            cwd='/', check=False)
    assert result.returncode == 0, result.stderr
    table = json.loads(result.stdout)
    assert table['alpha_deg'] == 14.0 and table['releasable'] is True
