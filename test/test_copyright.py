# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
License and copyright of every file, checked with REUSE.

ament_copyright has no wheel; ``reuse lint`` checks that every file carries
copyright and license information (in its header, or for data files through
``REUSE.toml``) and that every license used is in ``LICENSES/``.
"""

import os
from pathlib import Path
import shutil
import subprocess
import sys

import pytest

ROOT = Path(__file__).resolve().parent.parent
TAG = 'SPDX-License-' + 'Identifier:'  # split, so REUSE does not read it as a header


def needs_header(path):
    """Code, build files and executables carry their own SPDX header."""
    return path.is_file() and (path.suffix in ('.py', '.sh', '.cmake')
                               or path.name in ('Makefile', 'CMakeLists.txt')
                               or os.access(path, os.X_OK))


def reuse_command():
    exe = shutil.which('reuse') or str(Path(sys.executable).parent / 'reuse')
    return [exe]


@pytest.mark.copyright
@pytest.mark.linter
def test_reuse_lint():
    result = subprocess.run(reuse_command() + ['--root', str(ROOT), 'lint'],
                            capture_output=True, text=True, timeout=60, check=False)
    assert result.returncode == 0, result.stdout + result.stderr


@pytest.mark.copyright
@pytest.mark.linter
def test_source_files_carry_their_own_header():
    """Code states its license in its own header, not only through REUSE.toml."""
    listed = subprocess.run(['git', 'ls-files', '--cached', '--others', '--exclude-standard'],
                            cwd=ROOT, capture_output=True, text=True, check=False)
    if listed.returncode != 0:
        pytest.skip('not a git checkout')
    missing = [name for name in listed.stdout.splitlines()
               if needs_header(ROOT / name)
               and TAG not in
               (ROOT / name).read_text(errors='replace')[:600]]
    assert not missing, 'files without an SPDX header: ' + ', '.join(missing)
