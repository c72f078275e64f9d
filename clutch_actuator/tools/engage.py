# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Send one command to the engagement supervisor and wait for its outcome.

``ros2 run clutch_actuator engage --torque 80 [--time 1.0]`` launches (LAUNCH),
``--launch`` launches to the supervisor's default torque, ``--release``
disengages, ``--hold`` holds, ``--reset`` clears a fault, ``--prefill`` fills the
clutch to just short of the learnt kiss point (FILLED), ``--forget`` clears what the
TCU learnt (kiss point, mu; back to the calibration and the supervisor's state file).

A launch is a goal of the supervisor's ``<namespace>/engage`` action
(``clutch_actuator_interfaces/action/Engage``, :mod:`clutch_actuator.nodes.engage_action`),
as ``ros2 action send_goal`` sends it, with the state changes printed from
``<namespace>/engagement_status``:

1. wait (up to about 2 s) for the action server and the supervisor's latest
   status (``command_count``, a latched FAULT), as step 1 below;
2. send the goal; rejected -> print the reason (the ``detail`` of the status
   that answers it, since ROS 2's goal response carries none), exit 1;
3. accepted -> with ``--no-wait`` print the state and exit 0; otherwise print a
   line per state change until the result: SUCCEEDED (ENGAGED) prints the kiss
   and lock-up times from the acceptance and the summary, exit 0; ABORTED by a
   FAULT exits 3; ABORTED because another command replaced the goal (a newer
   goal, a DISENGAGE or HOLD on the topic), or CANCELED by another client,
   prints the reason and exits 6.

``--topic`` sends the launch on ``engagement_command`` instead, the way every
other command goes. Like ``ros2 topic pub --once`` on
``<namespace>/engagement_command``, but closing the loop on
``<namespace>/engagement_status``:

1. wait (up to about 2 s) for the supervisor to subscribe and for its latest
   status, which arrives at once since the status is TRANSIENT_LOCAL; remember
   its ``command_count`` (0 if no status publisher exists; if one exists, wait
   for its status up to ``--timeout``, since the answer could not be told
   from an older status otherwise);
2. publish the command, stamped with the supervisor's time (the stamp of its
   latest status; the node clock's now when there is none), so it is carried
   out at once on a graph in real time and on one in lockstep simulated time
   alike (a wall-clock stamp lies far ahead of simulated time);
3. the first status with a larger ``command_count`` answers it: not accepted
   -> print ``detail``, exit 1; accepted -> with ``--no-wait`` exit 0,
   otherwise follow the states (a line per change) until the goal state
   (LAUNCH -> ENGAGED, DISENGAGE -> DISENGAGED, HOLD -> HOLDING, PREFILL ->
   FILLED, RESET -> any state but FAULT: with no fault latched a RESET changes
   nothing and is done at once; FORGET changes no state and is done once
   accepted), print a summary and exit 0.

FAULT while waiting exits 3, no answer within ``--timeout`` exits 4, a usage
error exits 2. A supervisor that stops answering while ``engage`` waits (no
``engagement_status`` for ``--status-timeout``, 1 s by default; the supervisor
publishes it at 10 Hz) exits 5 at once, saying whether the supervisor is gone
from the graph or only silent. A latched FAULT found at the start is printed
with its reason. Exit 6 (new with the action) is a goal that ended without
ENGAGED and without a FAULT: replaced or canceled. Leaving early (a timeout,
SIGINT) leaves the goal running, as a command on the topic would: ``engage
--release`` releases.
"""

import argparse
import math
import os
import sys
import time

from action_msgs.msg import GoalStatus
from clutch_actuator import graph
from clutch_actuator.nodes.cli import tool_text
from clutch_actuator.nodes.common import COMMAND_QOS, STATUS_QOS
from clutch_actuator.tools.client import run_client, spin_until, UsageError
from clutch_actuator_interfaces.action import Engage
from clutch_actuator_interfaces.msg import EngagementCommand, EngagementStatus
import rclpy
from rclpy.action import ActionClient
from rclpy.exceptions import NameValidationException
from rclpy.executors import SingleThreadedExecutor

EXIT_OK, EXIT_REJECTED, EXIT_USAGE, EXIT_FAULT, EXIT_TIMEOUT, EXIT_LOST, EXIT_ENDED = \
    0, 1, 2, 3, 4, 5, 6

ENGAGE_ACTION = graph.action('engage').name

COMMAND_NAMES = {EngagementCommand.DISENGAGE: 'DISENGAGE', EngagementCommand.LAUNCH: 'LAUNCH',
                 EngagementCommand.HOLD: 'HOLD', EngagementCommand.RESET: 'RESET',
                 EngagementCommand.PREFILL: 'PREFILL', EngagementCommand.FORGET: 'FORGET'}
STATE_NAMES = {EngagementStatus.DISENGAGED: 'DISENGAGED', EngagementStatus.APPROACH: 'APPROACH',
               EngagementStatus.SLIPPING: 'SLIPPING', EngagementStatus.ENGAGED: 'ENGAGED',
               EngagementStatus.RELEASING: 'RELEASING', EngagementStatus.HOLDING: 'HOLDING',
               EngagementStatus.FAULT: 'FAULT', EngagementStatus.FILLED: 'FILLED'}
# None: no state to wait for (FORGET changes none): done once accepted.
GOAL_STATES = {EngagementCommand.LAUNCH: EngagementStatus.ENGAGED,
               EngagementCommand.DISENGAGE: EngagementStatus.DISENGAGED,
               EngagementCommand.HOLD: EngagementStatus.HOLDING,
               EngagementCommand.RESET: EngagementStatus.DISENGAGED,
               EngagementCommand.PREFILL: EngagementStatus.FILLED,
               EngagementCommand.FORGET: None}

# How long to wait for the supervisor's subscription and first status before sending.
DISCOVERY_WAIT = 2.0
# How long to keep taking latched statuses after the first one.
SETTLE_TIME = 0.1
SPIN_PERIOD = 0.05


def state_name(status):
    """
    Return the state's name: the status's ``state_name``, else the constant's name.

    :param status: EngagementStatus
    """
    return status.state_name or STATE_NAMES.get(status.state, f'state {status.state}')


def summary(status):
    """
    Return the one-line summary of a status: state, slip, torque estimate, kiss point.

    :param status: EngagementStatus
    """
    kiss = (f'kiss point {status.kiss_point_position:.3f} rad' if status.kiss_point_detected
            else 'kiss point not detected')
    return (f'{state_name(status)}: slip {status.slip_speed:.3f} rad/s, torque estimate '
            f'{status.clutch_torque_estimate:.1f} N*m, {kiss}')


class CommandTracker:
    """
    Follow the statuses that answer one command, without ROS.

    Feed every status received after sending to :meth:`update`; it returns
    progress lines and, once decided, the exit code and the final message.
    """

    def __init__(self, command, baseline, wait=True):
        """
        Start tracking.

        :param command: EngagementCommand constant that was sent
        :param baseline: ``command_count`` of the latest status before sending (0 if none)
        :param wait: wait for the goal state (False: done once accepted)
        """
        self.command = command
        self.baseline = baseline
        self.wait = wait
        self.goal = GOAL_STATES[command]
        self.accepted = False
        self.last = None
        self.outcome = None

    def update(self, status):
        """
        Take one status; return the progress lines it gives (possibly none).

        :param status: EngagementStatus received after the command was sent
        """
        if self.outcome is not None or status.command_count <= self.baseline:
            return []  # decided already, or a status from before our command
        lines = []
        answer = not self.accepted
        changed = self.last is None or status.state != self.last.state
        self.last = status
        if answer:
            if not status.command_accepted:
                # The supervisor's detail reads 'rejected: <why>' already.
                why = status.detail.removeprefix('rejected: ') or '(no detail)'
                self.outcome = (EXIT_REJECTED, f'rejected: {why}')
                return lines
            self.accepted = True
            lines.append(f'{COMMAND_NAMES[self.command]} accepted')
            if self.goal is None:       # FORGET: its detail is what it did
                lines.append(state_name(status) + (f': {status.detail}' if status.detail
                                                   else ''))
            if not self.wait or self.goal is None:
                self.outcome = (EXIT_OK, summary(status))
                return lines
        if changed:
            lines.append(state_name(status) + (f': {status.detail}' if status.detail else ''))
        if status.state == self.goal or (self.command == EngagementCommand.RESET and
                                         status.state != EngagementStatus.FAULT):
            # A RESET is done once no fault shows: with none latched it changes nothing.
            self.outcome = (EXIT_OK, summary(status))
        elif status.state == EngagementStatus.FAULT and not (
                answer and self.command == EngagementCommand.RESET):
            # A RESET is answered while the fault still shows; only a later FAULT counts.
            self.outcome = (EXIT_FAULT, f'fault {status.fault_code}: '
                                        f'{status.detail or "(no detail)"}')
        return lines


def _finite(kind, allow_negative=False):
    def parse(text):
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f'{text!r} is not a number') from None
        if not math.isfinite(value) or (value < 0.0 and not allow_negative):
            raise argparse.ArgumentTypeError(f'{text!r}: expected a finite {kind} >= 0')
        return value
    return parse


def build_parser():
    """Return the argument parser of ``engage``."""
    parser = argparse.ArgumentParser(
        allow_abbrev=False,
        prog='engage', description='Send one engagement command to the clutch supervisor and '
        'wait for the result; a launch is a goal of its Engage action. Exit codes: 0 done, '
        '1 rejected, 2 usage error, 3 fault, 4 timeout, 5 the supervisor stopped answering, '
        '6 the goal was replaced by another command or canceled.',
        epilog=tool_text(None, ros='accepted'),
        formatter_class=argparse.RawDescriptionHelpFormatter)
    # Not required=True: argparse would report a missing command before an unknown
    # argument, so `engage --torqe 80` would say no command was given (parse_args).
    group = parser.add_mutually_exclusive_group()
    group.add_argument('--torque', type=_finite('torque'), metavar='N_M',
                       help='LAUNCH to this clutch torque [N*m] (0: the supervisor default)')
    group.add_argument('--launch', action='store_true',
                       help='LAUNCH to the supervisor default torque')
    group.add_argument('--release', action='store_true', help='DISENGAGE')
    group.add_argument('--hold', action='store_true', help='HOLD the current clamp')
    group.add_argument('--reset', action='store_true', help='RESET a latched fault')
    group.add_argument('--prefill', action='store_true',
                       help='PREFILL: fill to just short of the learnt kiss point and wait '
                       '(FILLED)')
    group.add_argument('--forget', action='store_true',
                       help='FORGET what the TCU learnt (kiss point, mu): back to the '
                       'calibration')
    parser.add_argument('--time', type=_finite('time'), default=0.0, metavar='S',
                        help='engagement stroke duration for LAUNCH [s] (0: the default)')
    parser.add_argument('--namespace', default='/clutch',
                        help='namespace of the supervisor topics (default: /clutch)')
    parser.add_argument('--timeout', type=_finite('timeout'), default=30.0, metavar='S',
                        help='give up after this many seconds (default: 30)')
    parser.add_argument('--no-wait', action='store_true',
                        help='return once the command is accepted')
    parser.add_argument('--topic', action='store_true',
                        help='send a launch on engagement_command instead of as a goal of '
                        'the Engage action')
    parser.add_argument('--status-timeout', type=_finite('time'), default=1.0, metavar='S',
                        help='exit 5 when no engagement_status came for this long while '
                        'waiting (default: 1; the supervisor publishes at 10 Hz)')
    return parser


def parse_args(argv):
    """
    Parse the non-ROS arguments; exit 2 with a usage message on an error.

    :param argv: arguments without the program name
    """
    parser = build_parser()
    opts, unknown = parser.parse_known_args(argv)
    if unknown:
        parser.error(f'unrecognized arguments: {" ".join(unknown)}')
    if not (opts.torque is not None or opts.launch or opts.release or opts.hold or opts.reset
            or opts.prefill or opts.forget):
        parser.error('one of the arguments --torque --launch --release --hold --reset '
                     '--prefill --forget is required')
    launch = opts.torque is not None or opts.launch
    if opts.time and not launch:
        parser.error('--time applies to a launch (--torque or --launch) only')
    if opts.topic and not launch:
        parser.error('--topic applies to a launch (--torque or --launch) only; the other '
                     'commands always go on engagement_command')
    if launch:
        opts.command = EngagementCommand.LAUNCH
    elif opts.release:
        opts.command = EngagementCommand.DISENGAGE
    elif opts.hold:
        opts.command = EngagementCommand.HOLD
    elif opts.prefill:
        opts.command = EngagementCommand.PREFILL
    elif opts.forget:
        opts.command = EngagementCommand.FORGET
    else:
        opts.command = EngagementCommand.RESET
    opts.torque = opts.torque or 0.0
    return opts


class EngageClient:
    """The node side: command publisher, Engage action client, status subscription."""

    def __init__(self, context, namespace):
        """
        Create the node, its publisher and subscription.

        :param context: initialised rclpy Context
        :param namespace: namespace of the supervisor's topics, e.g. ``/clutch``
        """
        self.node = rclpy.create_node(f'engage_{os.getpid()}', context=context)
        ns = namespace.rstrip('/')
        self.command_topic = f'{ns}/engagement_command'
        self.status_topic = f'{ns}/engagement_status'
        self.action_name = f'{ns}/{ENGAGE_ACTION}'
        self.action = ActionClient(self.node, Engage, self.action_name)
        self.feedback = []
        self.publisher = self.node.create_publisher(EngagementCommand, self.command_topic,
                                                    COMMAND_QOS)
        self.queue = []
        self.latest = None
        self.received_at = None     # monotonic time of the latest status
        self.node.create_subscription(EngagementStatus, self.status_topic, self._on_status,
                                      STATUS_QOS)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)

    def _on_status(self, msg):
        self.latest = msg
        self.received_at = time.monotonic()
        self.queue.append(msg)

    def spin_until(self, done, deadline):
        """
        Spin until ``done()`` or the monotonic ``deadline``; return ``done()``.

        :param done: callable checked before each spin_once
        :param deadline: ``time.monotonic()`` value to give up at
        """
        return spin_until(self.executor, done, deadline, SPIN_PERIOD)

    def send(self, command, torque, engage_time):
        """
        Publish one command stamped with the supervisor's time (see the module docstring).

        :param command: EngagementCommand constant
        :param torque: target_torque [N*m]
        :param engage_time: engage_time [s]
        """
        msg = EngagementCommand(command=command, target_torque=float(torque),
                                engage_time=float(engage_time))
        if self.latest is not None:
            msg.header.stamp = self.latest.header.stamp
        else:
            msg.header.stamp = self.node.get_clock().now().to_msg()
        self.publisher.publish(msg)

    def send_goal(self, torque, engage_time):
        """
        Send an Engage goal; return the Future of its ClientGoalHandle.

        :param torque: target_torque [N*m]
        :param engage_time: engage_time [s]
        """
        goal = Engage.Goal(target_torque=float(torque), engage_time=float(engage_time))
        return self.action.send_goal_async(goal, feedback_callback=self._on_feedback)

    def _on_feedback(self, msg):
        self.feedback.append(msg.feedback)
        self.received_at = time.monotonic()

    def destroy(self):
        """Destroy the executor, the action client and the node."""
        self.executor.shutdown()
        self.action.destroy()
        self.node.destroy_node()


def run(client, opts, out=None, err=None):
    """
    Run the protocol of the module docstring; return the exit code.

    :param client: EngageClient
    :param opts: parsed options (command, torque, time, timeout, no_wait)
    :param out: stream for progress and the summary (None: ``sys.stdout`` at call time)
    :param err: stream for failures (None: ``sys.stderr`` at call time)
    """
    out = sys.stdout if out is None else out
    err = sys.stderr if err is None else err
    start = time.monotonic()
    deadline = start + opts.timeout
    as_goal = opts.command == EngagementCommand.LAUNCH and not getattr(opts, 'topic', False)

    def matched():
        if as_goal:
            return client.action.server_is_ready()
        return client.publisher.get_subscription_count() > 0

    client.spin_until(lambda: matched() and client.latest is not None,
                      min(start + DISCOVERY_WAIT, deadline))
    if not client.spin_until(matched, deadline):
        what = (f'serves the action {client.action_name}' if as_goal else
                f'subscribed to {client.command_topic}')
        if as_goal and client.publisher.get_subscription_count() > 0:
            what += f' (a supervisor subscribes to {client.command_topic}: --topic launches there)'
        print(f'engage: timed out after {opts.timeout:g} s: no supervisor {what}', file=err)
        return EXIT_TIMEOUT
    if client.latest is None and client.node.count_publishers(client.status_topic) > 0:
        # The status is latched and on its way; without it the answer could not be
        # told from an older status (both would have a command_count above 0).
        if not client.spin_until(lambda: client.latest is not None, deadline):
            print(f'engage: timed out after {opts.timeout:g} s: no status on '
                  f'{client.status_topic}', file=err)
            return EXIT_TIMEOUT
    # A late subscriber gets up to STATUS_QOS.depth latched statuses; take them all, so
    # `latest` is the newest, and let discovery settle before sending a volatile command.
    client.spin_until(lambda: False, min(time.monotonic() + SETTLE_TIME, deadline))
    baseline = client.latest.command_count if client.latest is not None else 0
    if client.latest is not None:
        latched = client.latest.state == EngagementStatus.FAULT
        detail = f': {client.latest.detail}' if latched and client.latest.detail else ''
        print(f'supervisor: {state_name(client.latest)}{detail}', file=out, flush=True)
    if as_goal:
        return run_goal(client, opts, baseline, deadline, out, err)
    tracker = CommandTracker(opts.command, baseline, wait=not opts.no_wait)
    client.queue.clear()
    # Not followed by publisher.wait_for_all_acked(): with these wheels it runs to its
    # timeout even when the supervisor has already received and answered the command.
    client.send(opts.command, opts.torque, opts.time)

    sent_at = time.monotonic()
    lost = []

    def decided():
        while client.queue and tracker.outcome is None:
            for line in tracker.update(client.queue.pop(0)):
                print(line, file=out, flush=True)
        if tracker.outcome is None:
            last = client.received_at if client.received_at is not None else sent_at
            if time.monotonic() - max(last, sent_at) > opts.status_timeout:
                lost.append(supervisor_lost(client, opts.status_timeout))
        return tracker.outcome is not None or bool(lost)

    if not client.spin_until(decided, deadline):
        if not tracker.accepted:
            what = f'an answer to {COMMAND_NAMES[opts.command]} on {client.status_topic}'
        else:
            what = STATE_NAMES[tracker.goal]
        last = f' (last state: {state_name(tracker.last)})' if tracker.last else ''
        print(f'engage: timed out after {opts.timeout:g} s waiting for {what}{last}', file=err)
        return EXIT_TIMEOUT
    if lost and tracker.outcome is None:
        last = f' (last state: {state_name(tracker.last)})' if tracker.last else ''
        print(f'engage: {lost[0]}{last}', file=err, flush=True)
        return EXIT_LOST
    code, message = tracker.outcome
    print(message, file=out if code == EXIT_OK else err, flush=True)
    return code


def result_lines(response):
    """
    Return the exit code and the lines (the last one the message) of an Engage result.

    :param response: the GetResult response (``status``, ``result``)
    """
    r = response.result
    if response.status == GoalStatus.STATUS_SUCCEEDED:
        kiss = (f'kiss point {r.kiss_point_position:.3f} rad' if r.kiss_point_detected
                else 'kiss point not detected')
        times = ', '.join(f'{what} after {value:.3f} s' for what, value in (
            ('kiss point', r.kiss_time), ('lock-up', r.sync_time)) if math.isfinite(value))
        return EXIT_OK, ([f'{times} (from the acceptance)'] if times else []) + [
            f'{r.final_state_name}: slip {r.slip_speed:.3f} rad/s, torque estimate '
            f'{r.clutch_torque_estimate:.1f} N*m, {kiss}']
    if r.final_state == EngagementStatus.FAULT or r.fault_code:
        return EXIT_FAULT, [f'fault {r.fault_code}: {r.reason or "(no detail)"}']
    how = 'canceled' if response.status == GoalStatus.STATUS_CANCELED else 'aborted'
    return EXIT_ENDED, [f'{how} in {r.final_state_name or "state " + str(r.final_state)}: '
                        f'{r.reason or "(no reason)"}']


def run_goal(client, opts, baseline, deadline, out, err):
    """
    Send the launch as an Engage goal and follow it to its result; return the exit code.

    :param client: EngageClient (the action server discovered)
    :param opts: parsed options
    :param baseline: ``command_count`` of the latest status before sending (0 if none)
    :param deadline: ``time.monotonic()`` value to give up at
    """
    client.queue.clear()
    goal = client.send_goal(opts.torque, opts.time)
    if not client.spin_until(goal.done, deadline):
        print(f'engage: timed out after {opts.timeout:g} s waiting for the answer to the goal '
              f'on {client.action_name}', file=err)
        return EXIT_TIMEOUT
    handle = goal.result()

    def answer():
        return next((s for s in client.queue if s.command_count > baseline), None)

    if not handle.accepted:
        # The reason is the detail of the status that answers the goal.
        client.spin_until(lambda: answer() is not None,
                          min(time.monotonic() + max(opts.status_timeout, 0.5), deadline))
        status = answer()
        why = status.detail.removeprefix('rejected: ') if status is not None and \
            not status.command_accepted else '(no reason on engagement_status)'
        print(f'rejected: {why or "(no detail)"}', file=err, flush=True)
        return EXIT_REJECTED
    print('LAUNCH accepted', file=out, flush=True)
    if opts.no_wait:
        client.spin_until(lambda: answer() is not None,
                          min(time.monotonic() + opts.status_timeout, deadline))
        status = answer() or client.latest
        if status is not None:
            print(summary(status), file=out, flush=True)
        return EXIT_OK

    result = handle.get_result_async()
    sent_at = time.monotonic()
    last = [None]
    lost = []

    def progress():
        while client.queue:
            status = client.queue.pop(0)
            if status.command_count <= baseline:
                continue            # from before the goal
            if last[0] is None or status.state != last[0].state:
                print(state_name(status) + (f': {status.detail}' if status.detail else ''),
                      file=out, flush=True)
            last[0] = status

    def decided():
        progress()
        if result.done():
            return True
        heard = client.received_at if client.received_at is not None else sent_at
        if time.monotonic() - max(heard, sent_at) > opts.status_timeout:
            lost.append(supervisor_lost(client, opts.status_timeout, action=True))
        return bool(lost)

    if not client.spin_until(decided, deadline):
        state = f' (last state: {state_name(last[0])})' if last[0] else ''
        print(f'engage: timed out after {opts.timeout:g} s waiting for ENGAGED{state}',
              file=err)
        return EXIT_TIMEOUT
    if lost and not result.done():
        state = f' (last state: {state_name(last[0])})' if last[0] else ''
        print(f'engage: {lost[0]}{state}', file=err, flush=True)
        return EXIT_LOST
    # The statuses up to the end, for the lines of the last state changes.
    client.spin_until(lambda: False, min(time.monotonic() + SETTLE_TIME, deadline))
    progress()
    code, lines = result_lines(result.result())
    for line in lines[:-1]:
        print(line, file=out, flush=True)
    print(lines[-1], file=out if code == EXIT_OK else err, flush=True)
    return code


def supervisor_lost(client, silence, action=False):
    """
    Say why the supervisor stopped answering: gone from the graph, or only silent.

    :param client: EngageClient
    :param silence: how long no status came [s]
    :param action: waiting for an Engage goal (the action server is looked for)
    """
    if action and not client.action.server_is_ready():
        return (f'the supervisor is gone: no server of {client.action_name} and no status '
                f'for {silence:g} s')
    if client.publisher.get_subscription_count() == 0:
        return (f'the supervisor is gone: nothing subscribes to {client.command_topic} and '
                f'no status for {silence:g} s')
    return (f'no status on {client.status_topic} for {silence:g} s: the supervisor, or the '
            'sensors it steps on, stopped')


def _make_client(context, opts):
    try:
        return EngageClient(context, opts.namespace)
    except NameValidationException as err:
        raise UsageError(f'--namespace {opts.namespace!r}: {err}') from err


def main(args=None):
    """
    Run ``engage``; return the exit code.

    :param args: full command line including the program name, ROS arguments
        allowed (None: ``sys.argv``)
    """
    return run_client('engage', args, parse_args, _make_client, run)


if __name__ == '__main__':
    sys.exit(main())
