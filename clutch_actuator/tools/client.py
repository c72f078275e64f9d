# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""The shared ``main`` of the command-line clients that talk to a running graph."""

import sys
import time

from clutch_actuator.core.errors import ConfigError
from clutch_actuator.nodes.cli import non_ros_args
from clutch_actuator.nodes.common import init_rclpy
import rclpy
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException

EXIT_USAGE = 2
EXIT_INTERRUPTED = 130


class UsageError(Exception):
    """A client cannot be made from the arguments (the message says which)."""


def run_client(prog, args, parse_args, make_client, run):
    """
    Parse the command line, initialise rclpy, make the client, run it; return the exit code.

    :param prog: the program's name, for error lines
    :param args: full command line including the program name, ROS arguments allowed
        (None: ``sys.argv``)
    :param parse_args: ``callable(argv) -> options`` for the program's own arguments
    :param make_client: ``callable(context, options) -> client`` (with ``destroy()``);
        raises :class:`UsageError` for arguments only the client can check
    :param run: ``callable(client, options) -> exit code``
    :return: ``run``'s code; 2 on a usage error; 130 on SIGINT or an external shutdown
    """
    args = list(sys.argv if args is None else args)
    opts = parse_args(non_ros_args(args)[1:])
    context = Context()
    try:
        init_rclpy(args, context=context)
    except ConfigError as err:
        print(f'{prog}: error: {err}', file=sys.stderr)
        return EXIT_USAGE
    client = None
    try:
        try:
            client = make_client(context, opts)
        except UsageError as err:
            print(f'{prog}: error: {err}', file=sys.stderr)
            return EXIT_USAGE
        return run(client, opts)
    except (KeyboardInterrupt, ExternalShutdownException):
        return EXIT_INTERRUPTED
    finally:
        if client is not None:
            client.destroy()
        rclpy.try_shutdown(context=context)


def spin_until(executor, done, deadline, period):
    """
    Spin ``executor`` until ``done()`` or the monotonic ``deadline``; return ``done()``.

    :param done: callable checked before each ``spin_once``
    :param deadline: ``time.monotonic()`` value to give up at
    :param period: longest single wait [s]
    """
    while not done():
        remaining = deadline - time.monotonic()
        if remaining <= 0.0:
            return done()
        executor.spin_once(timeout_sec=min(period, remaining))
    return True
