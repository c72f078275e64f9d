# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
``rclpy.init`` with the params files checked first and rcl's errors in one line.

:func:`init_rclpy`, used by :func:`clutch_actuator.nodes.common.run_nodes` and
the tools that initialise rclpy themselves (``engage``).
"""

import os
import re
import sys
import tempfile

from clutch_actuator.core.config import ros_argument_entries
from clutch_actuator.core.errors import ConfigError
from clutch_actuator.nodes.parameters import remember_arguments
import rclpy
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

RCLError = _rclpy.RCLError
RCLInvalidROSArgsError = _rclpy.RCLInvalidROSArgsError
UnknownROSArgsError = _rclpy.UnknownROSArgsError


def _rcl_message(err):
    """Return an rcl error as one line, without rcl's source locations."""
    text = ' '.join(str(err).split())
    text = re.sub(r',? at /\S+:\d+', '', text)
    return text.replace('failed to initialize rcl: ', '')


def init_rclpy(args=None, context=None, **kwargs):
    """
    ``rclpy.init`` with the params files checked first and rcl's errors in one line.

    Every ``--params-file`` must exist and parse
    (:func:`clutch_actuator.core.config.ros_argument_entries`), so a missing
    or malformed file is one line naming the file and the line; whatever rcl
    still refuses (bad ``-p`` rule, unknown ROS argument) comes back as one
    line too, without rcl's own log line. The entries are remembered for the
    context, so the nodes can name the file and line of an unknown key.

    :param args: command line (None: ``sys.argv``)
    :param context: the Context to initialise (None: the default one)
    :param kwargs: more keyword arguments of ``rclpy.init``
    :return: the initialised context
    :raises ConfigError: a params file or a ROS argument is bad
    """
    argv = list(sys.argv if args is None else args)
    entries = ros_argument_entries(argv)
    with _StderrCapture() as captured:
        try:
            rclpy.init(args=argv, context=context, **kwargs)
        except UnknownROSArgsError as err:
            unknown = ' '.join(re.findall(r"'([^']*)'", str(err))) or _rcl_message(err)
            raise ConfigError(f'unknown ROS arguments: {unknown} (--help lists them)') from None
        except (RCLError, RCLInvalidROSArgsError) as err:
            raise ConfigError(_rcl_message(err)) from None
    if captured.text:
        sys.stderr.write(captured.text)
    context = context if context is not None else rclpy.get_default_context()
    remember_arguments(context, entries)
    return context


class _StderrCapture:
    """Collect what C code writes to file descriptor 2 (rcl logs an error before raising)."""

    def __enter__(self):
        self.text = ''
        try:
            sys.stderr.flush()
            self._saved = os.dup(2)
        except (OSError, ValueError):
            self._saved = None
            return self
        self._file = tempfile.TemporaryFile()
        os.dup2(self._file.fileno(), 2)
        return self

    def __exit__(self, *exc):
        if self._saved is not None:
            os.dup2(self._saved, 2)
            os.close(self._saved)
            self._file.seek(0)
            self.text = self._file.read().decode(errors='replace')
            self._file.close()
        return False


__all__ = ['init_rclpy']
