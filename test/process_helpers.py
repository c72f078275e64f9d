# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""Nodes of the graph as separate processes, started and stopped the way a user does."""

import os
from pathlib import Path
import signal
import subprocess

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / 'config' / 'clutch_actuator.yaml'


def start_executable(exe, args=()):
    """
    Start ``ros2 run clutch_actuator <exe> [args]`` in a session of its own; return the Popen.

    Its stdout and stderr go to one pipe (``proc.stdout``); :func:`stop_nodes`
    stops it and :func:`output_tails` reads what it printed.

    :param args: the whole rest of the command line
    """
    cmd = [str(ROOT / 'scripts' / 'ros2'), 'run', 'clutch_actuator', exe, *args]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            env=dict(os.environ), start_new_session=True)


def run_executable(exe, args=(), timeout=90.0):
    """
    Run ``ros2 run clutch_actuator <exe> [args]`` to its end; return the CompletedProcess.

    :param args: the whole rest of the command line
    :param timeout: longest run [s] (subprocess.TimeoutExpired beyond)
    """
    cmd = [str(ROOT / 'scripts' / 'ros2'), 'run', 'clutch_actuator', exe, *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout,
                          env=dict(os.environ))


def start_node(exe, params=CONFIG, namespace='/clutch', lockstep=True, args=(), overlays=()):
    """
    Start the node executable ``exe`` with the params files and a namespace; return the Popen.

    :param args: the executable's own arguments (before ``--ros-args``)
    :param overlays: further params files, read after ``params``
    """
    ros = ['--ros-args', '--params-file', str(params)]
    for overlay in overlays:
        ros += ['--params-file', str(overlay)]
    if lockstep:
        ros += ['-p', 'lockstep:=true']
    ros += ['-r', f'__ns:={namespace}']
    return start_executable(exe, [*args, *ros])


def stop_nodes(procs, timeout=15.0):
    """SIGTERM every process still running, SIGKILL what outlasts ``timeout``; return codes."""
    for p in procs:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGTERM)
    codes = []
    for p in procs:
        try:
            codes.append(p.wait(timeout=timeout))
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            codes.append(p.wait(timeout=5))
    return codes


def output_tails(procs, chars=2000):
    """Return the end of each process's output (after it ended)."""
    return [p.stdout.read().decode(errors='replace')[-chars:] for p in procs]
