# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Turn a fresh clone into a built ROS 2 Jazzy workspace, idempotently.

Run with the system Python (stdlib only): ``python3 scripts/workspace.py setup``.

Steps, each skipped when its inputs have not changed since it last succeeded:

1. ``tools``: Python 3.11 (the ROS wheels are cp311), cmake, make, a C and a
   C++ compiler.
2. ``venv``: ``.venv`` with pip.
3. ``pip``: ``requirements/requirements.in`` under the exact pins of
   ``requirements/constraints.txt``.
4. ``cmake-paths``: the wheels' exported cmake files name the paths of the
   machine that built them (``/opt/python/cp311-cp311/...``); they are
   rewritten to this venv's include and site-packages directories.
5. ``config``: every YAML file under ``config/`` must parse.
6. ``colcon``: ``colcon build`` of the packages whose sources changed.

A failing step prints its name, the command, the tail of its log and the
log's path, then exits with status 1.
"""

import argparse
import hashlib
import json
import os
from pathlib import Path
import shutil
import subprocess
import sys
import time

ROOT = Path(__file__).resolve().parent.parent
VENV = ROOT / '.venv'
STATE = VENV / 'clutch-setup-state.json'
LOGS = ROOT / 'log' / 'setup'
REQUIREMENTS = ROOT / 'requirements' / 'requirements.in'
CONSTRAINTS = ROOT / 'requirements' / 'constraints.txt'

# colcon packages: name -> source folder, and which folders make up its inputs.
PACKAGES = {
    'clutch_actuator_interfaces': (ROOT / 'clutch_actuator_interfaces', ['.']),
    'clutch_actuator': (ROOT, ['package.xml', 'setup.py', 'setup.cfg', 'resource',
                               'clutch_actuator', 'config', 'launch']),
}
BUILD_DIRS = ('build', 'install', 'log')

# Paths baked into the wheels' cmake exports at wheel-build time.
WHEEL_PY_INCLUDE = '/opt/python/cp311-cp311/include/python3.11'
WHEEL_SITE_PACKAGES = '/opt/python/cp311-cp311/lib/python3.11/site-packages'

REQUIRED_PYTHON = (3, 11)


class SetupError(Exception):
    """A setup step failed; the message says which and why."""

    def __init__(self, step, message, log=None):
        super().__init__(message)
        self.step = step
        self.log = log


def say(message):
    print(f'[setup] {message}', flush=True)


def load_state():
    try:
        return json.loads(STATE.read_text())
    except (OSError, ValueError):
        return {}


def save_state(state):
    STATE.write_text(json.dumps(state, indent=2, sort_keys=True))


def digest_paths(paths):
    """Hash file names and contents below the given paths (sorted, stable)."""
    sha = hashlib.sha256()
    for top in paths:
        if top.is_file():
            files = [top]
        elif top.is_dir():
            files = []
            for dirpath, dirnames, filenames in os.walk(top):
                dirnames[:] = sorted(d for d in dirnames
                                     if d not in ('__pycache__', '.pytest_cache'))
                files.extend(Path(dirpath) / f for f in sorted(filenames)
                             if not f.endswith('.pyc'))
        else:
            files = []
        for path in files:
            sha.update(str(path.relative_to(ROOT)).encode())
            sha.update(b'\0')
            sha.update(path.read_bytes())
            sha.update(b'\0')
    return sha.hexdigest()


def run_logged(step, cmd, log_name, env=None, cwd=ROOT):
    """Run ``cmd`` with its output in a log file; raise SetupError on failure."""
    LOGS.mkdir(parents=True, exist_ok=True)
    log = LOGS / log_name
    with open(log, 'w') as out:
        out.write('$ ' + ' '.join(str(c) for c in cmd) + '\n')
        out.flush()
        try:
            result = subprocess.run(cmd, stdout=out, stderr=subprocess.STDOUT,
                                    env=env, cwd=cwd, stdin=subprocess.DEVNULL)
        except OSError as err:
            raise SetupError(step, f'cannot run {cmd[0]}: {err}', log) from err
    if result.returncode != 0:
        raise SetupError(step, f'`{" ".join(str(c) for c in cmd)}` exited with '
                               f'status {result.returncode}', log)
    return log


def venv_python():
    return VENV / 'bin' / 'python'


def step_tools():
    if sys.version_info[:2] != REQUIRED_PYTHON:
        raise SetupError('tools', f'Python {REQUIRED_PYTHON[0]}.{REQUIRED_PYTHON[1]} is required '
                                  f'(the ros-jazzy wheels are cp311); this is '
                                  f'{sys.version.split()[0]} at {sys.executable}')
    missing = []
    for what, candidates in (('cmake', ['cmake']), ('make', ['make']),
                             ('a C compiler', ['cc', 'gcc', 'clang']),
                             ('a C++ compiler', ['c++', 'g++', 'clang++'])):
        if not any(shutil.which(c) for c in candidates):
            missing.append(f'{what} ({" or ".join(candidates)})')
    if missing:
        raise SetupError('tools', 'missing build tools: ' + ', '.join(missing) +
                         '. On Debian: apt-get install cmake make gcc g++')


def step_venv(state):
    if venv_python().exists():
        return False
    say('creating .venv')
    run_logged('venv', [sys.executable, '-m', 'venv', str(VENV)], 'venv.log')
    state.clear()
    return True


def step_pip(state):
    key = digest_paths([REQUIREMENTS, CONSTRAINTS]) + sys.version
    if state.get('pip') == key:
        return False
    say('installing pinned Python packages (log: log/setup/pip.log)')
    run_logged('pip', [str(venv_python()), '-m', 'pip', 'install', '--disable-pip-version-check',
                       '-r', str(REQUIREMENTS), '-c', str(CONSTRAINTS)], 'pip.log')
    state['pip'] = key
    state.pop('cmake-paths', None)
    state.pop('colcon', None)
    return True


def step_cmake_paths(state):
    if state.get('cmake-paths') == state.get('pip'):
        return False
    out = subprocess.run([str(venv_python()), '-c',
                          'import sysconfig, json; p = sysconfig.get_paths(); '
                          'print(json.dumps([p["include"], p["purelib"]]))'],
                         capture_output=True, text=True, check=False)
    if out.returncode != 0:
        raise SetupError('cmake-paths', f'cannot query the venv Python: {out.stderr.strip()}')
    include, site = json.loads(out.stdout)
    fixed = 0
    for path in (VENV / 'share').rglob('*.cmake'):
        text = path.read_text(errors='surrogateescape')
        if WHEEL_PY_INCLUDE in text or WHEEL_SITE_PACKAGES in text:
            text = text.replace(WHEEL_PY_INCLUDE, include).replace(WHEEL_SITE_PACKAGES, site)
            path.write_text(text, errors='surrogateescape')
            fixed += 1
    say(f'rewrote wheel build paths in {fixed} cmake files')
    state['cmake-paths'] = state.get('pip')
    return True


def step_config(config_dir=ROOT / 'config'):
    check = ('import sys, yaml\n'
             'bad = []\n'
             'for name in sys.argv[1:]:\n'
             '    try:\n'
             '        with open(name) as f:\n'
             '            yaml.safe_load(f)\n'
             '    except yaml.YAMLError as err:\n'
             '        bad.append(f"{name}: {err}")\n'
             'print("\\n".join(bad))\n'
             'sys.exit(1 if bad else 0)\n')
    files = sorted(str(p) for p in Path(config_dir).glob('*.yaml'))
    if not files:
        return
    out = subprocess.run([str(venv_python()), '-c', check, *files],
                         capture_output=True, text=True, check=False)
    if out.returncode != 0:
        raise SetupError('config', f'malformed YAML in {config_dir}:\n' +
                         (out.stdout.strip() or out.stderr.strip()))


def build_env():
    env = dict(os.environ)
    env['VIRTUAL_ENV'] = str(VENV)
    env['PATH'] = f'{VENV / "bin"}{os.pathsep}{env.get("PATH", "")}'
    env['AMENT_PREFIX_PATH'] = str(VENV)
    env['CMAKE_PREFIX_PATH'] = str(VENV)
    env.pop('PYTHONPATH', None)
    env['PYTHONWARNINGS'] = 'ignore'
    return env


def step_colcon(state, force=False):
    built = state.get('colcon', {})
    install_ok = (ROOT / 'install' / 'setup.bash').exists()
    keys = {name: digest_paths([src / p for p in parts])
            for name, (src, parts) in PACKAGES.items()}
    stale = [name for name in PACKAGES
             if force or not install_ok or built.get(name) != keys[name]]
    if not stale:
        return False
    for d in BUILD_DIRS:
        (ROOT / d).mkdir(exist_ok=True)
        (ROOT / d / 'COLCON_IGNORE').touch()
    say('colcon build: ' + ', '.join(stale) + ' (log: log/setup/colcon.log)')
    paths = [str(PACKAGES[name][0]) for name in PACKAGES]
    cmd = [str(VENV / 'bin' / 'colcon'), '--log-base', str(ROOT / 'log' / 'colcon'),
           'build', '--paths', *paths, '--packages-select', *stale,
           '--event-handlers', 'console_cohesion+', 'summary+',
           '--cmake-args', '-DBUILD_TESTING=OFF', '-Wno-dev']
    try:
        run_logged('colcon', cmd, 'colcon.log', env=build_env())
    except SetupError as err:
        failed = [name for name in stale
                  if (ROOT / 'log' / 'colcon' / 'latest_build' / name / 'stderr.log').exists()
                  and (ROOT / 'log' / 'colcon' / 'latest_build' / name / 'stderr.log')
                  .stat().st_size]
        if failed:
            err.args = (f'{err.args[0]}; packages with errors: {", ".join(failed)}',)
        raise
    built.update({name: keys[name] for name in stale})
    state['colcon'] = built
    return True


def tail(path, lines=25):
    try:
        text = Path(path).read_text(errors='replace').splitlines()
    except OSError:
        return ''
    return '\n'.join(text[-lines:])


def setup(force_build=False):
    started = time.monotonic()
    step_tools()
    VENV.parent.mkdir(exist_ok=True)
    state = load_state()
    step_venv(state)
    changed = False
    for step in (step_pip, step_cmake_paths):
        changed |= step(state)
        save_state(state)
    step_config()
    changed |= step_colcon(state, force=force_build)
    save_state(state)
    verdict = 'workspace ready' if changed else 'workspace up to date'
    say(f'{verdict} ({time.monotonic() - started:.1f} s)')


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('command', choices=['setup'], help='what to do')
    parser.add_argument('--force-build', action='store_true',
                        help='run colcon build even when no source changed')
    args = parser.parse_args(argv)
    try:
        setup(force_build=args.force_build)
    except SetupError as err:
        print(f'\n[setup] FAILED at step "{err.step}": {err}', file=sys.stderr)
        if err.log:
            print(f'[setup] last lines of {err.log.relative_to(ROOT)}:\n{tail(err.log)}',
                  file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print('\n[setup] interrupted', file=sys.stderr)
        return 130
    return 0


if __name__ == '__main__':
    sys.exit(main())
