# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""`make setup` stops with a message naming the failed step, not a stack of tool output."""

import importlib.util
from pathlib import Path
import sys

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture
def workspace():
    spec = importlib.util.spec_from_file_location('workspace', ROOT / 'scripts' / 'workspace.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_broken_yaml_names_the_file_and_line(workspace, tmp_path, monkeypatch):
    (tmp_path / 'good.yaml').write_text('a: 1\n')
    (tmp_path / 'broken.yaml').write_text('node:\n  ros__parameters:\n    gain: [1, 2\n')
    monkeypatch.setattr(workspace, 'venv_python', lambda: Path(sys.executable))
    with pytest.raises(workspace.SetupError) as err:
        workspace.step_config(tmp_path)
    assert err.value.step == 'config'
    message = str(err.value)
    assert 'broken.yaml' in message and 'good.yaml' not in message
    assert 'line' in message


def test_missing_build_tool_is_named(workspace, monkeypatch):
    monkeypatch.setattr(workspace.shutil, 'which',
                        lambda name: None if name == 'cmake' else '/usr/bin/' + name)
    with pytest.raises(workspace.SetupError) as err:
        workspace.step_tools()
    assert err.value.step == 'tools'
    assert 'cmake' in str(err.value) and 'compiler' not in str(err.value)


def test_missing_compilers_are_named(workspace, monkeypatch):
    monkeypatch.setattr(workspace.shutil, 'which',
                        lambda name: '/usr/bin/' + name if name in ('cmake', 'make') else None)
    with pytest.raises(workspace.SetupError) as err:
        workspace.step_tools()
    assert 'a C compiler' in str(err.value) and 'a C++ compiler' in str(err.value)


def test_failed_command_reports_step_status_and_log(workspace, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(workspace, 'LOGS', tmp_path)
    with pytest.raises(workspace.SetupError) as err:
        workspace.run_logged('pip', [sys.executable, '-c',
                                     'import sys; print("no matching distribution"); '
                                     'sys.exit(3)'], 'pip.log')
    assert err.value.step == 'pip'
    assert 'status 3' in str(err.value)
    assert 'no matching distribution' in err.value.log.read_text()


def test_main_prints_the_failed_step(workspace, monkeypatch, capsys):
    def fail():
        raise workspace.SetupError('pip', 'could not install ros-jazzy-rclpy')
    monkeypatch.setattr(workspace, 'step_tools', fail)
    assert workspace.main(['setup']) == 1
    err = capsys.readouterr().err
    assert 'FAILED at step "pip"' in err and 'ros-jazzy-rclpy' in err


def test_source_digest_changes_with_content(workspace, tmp_path, monkeypatch):
    monkeypatch.setattr(workspace, 'ROOT', tmp_path)
    (tmp_path / 'a.py').write_text('x = 1\n')
    first = workspace.digest_paths([tmp_path])
    assert workspace.digest_paths([tmp_path]) == first
    (tmp_path / 'a.py').write_text('x = 2\n')
    assert workspace.digest_paths([tmp_path]) != first
