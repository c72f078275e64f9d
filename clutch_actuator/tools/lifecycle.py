# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Lifecycle transitions of the graph's lifecycle nodes, as the ``ros2 lifecycle`` verb makes them.

``ros2 run clutch_actuator lifecycle nodes | get [NODE] | list NODE | set NODE
TRANSITION`` has the verbs, arguments and output of ``ros2 lifecycle`` (ros2cli,
Jazzy), for machines without ros2cli. It calls the services every rclpy
``LifecycleNode`` offers (lifecycle_msgs): ``<node>/get_state``,
``<node>/get_available_transitions``, ``<node>/get_transition_graph`` and
``<node>/change_state``; a lifecycle node is a node that offers
``<node>/get_state``.

* ``nodes``: the fully qualified names of the lifecycle nodes, sorted, once the
  list has stopped growing for :data:`SETTLE_TIME` (or at ``--timeout``).
* ``get [NODE]``: ``label [id]`` of the node's state (every lifecycle node's,
  prefixed with its name, without NODE).
* ``list NODE``: the transitions available from the current state (``-a``: every
  transition), each as ``- label [id]`` with its start and goal state.
* ``set NODE TRANSITION``: the transition by label (configure, activate,
  deactivate, cleanup, shutdown) or id, checked against the available ones
  first, as ``ros2 lifecycle set`` does; then the node's new state.

A node name is accepted with or without the leading slash, as ``ros2 lifecycle``
does (``clutch/can_bridge`` is ``/clutch/can_bridge``); a bare name
(``can_bridge``, no slash) also finds the one lifecycle node of that name in any
namespace, and names them all when there are several. The ROS domain is the
user's (``ROS_DOMAIN_ID``), as for every node.

Beyond ``ros2 lifecycle``: a node not found within ``--timeout``, a transition
not valid from the current state, a transition the node refuses and a service
that does not answer each give one line on stderr naming the node, its state and
what is possible, and an exit code of their own (:data:`EXIT_CODES`). Two nodes
of one name would both take a transition: ``set`` refuses that name, ``get``
and ``list`` warn.
"""

import argparse
import math
import os
import sys
import time

from clutch_actuator.nodes.cli import tool_text
from clutch_actuator.tools.client import run_client, spin_until
from lifecycle_msgs.srv import ChangeState, GetAvailableTransitions, GetState
import rclpy
from rclpy.executors import SingleThreadedExecutor

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_NOT_FOUND, EXIT_INVALID, EXIT_NO_ANSWER = range(6)
EXIT_CODES = {
    EXIT_OK: 'done',
    EXIT_FAILED: 'the transition failed (the node refused it or its callback raised)',
    EXIT_USAGE: 'usage error',
    EXIT_NOT_FOUND: 'no such lifecycle node within --timeout, or no single one (a bare name '
                    'in several namespaces; for set, several nodes of that name)',
    EXIT_INVALID: 'the transition is not valid from the current state',
    EXIT_NO_ANSWER: "the node's lifecycle service did not answer within --timeout",
}

#: The transitions a user triggers, by label (rcl_lifecycle's default state machine).
TRANSITION_LABELS = ('configure', 'activate', 'deactivate', 'cleanup', 'shutdown')

GET_STATE_TYPE = 'lifecycle_msgs/srv/GetState'
DEFAULT_TIMEOUT = 5.0
"""Default ``--timeout`` [s]: discovery across processes on one machine takes well under it."""
SETTLE_TIME = 0.5
"""The graph is taken as discovered once unchanged this long [s] (``nodes``, ``set``)."""
RESEND_PERIOD = 1.0
"""A query without an answer is sent again after this long [s] (:meth:`LifecycleClient.call`)."""
SPIN_PERIOD = 0.05


# -- ROS-free: names, transitions, texts ------------------------------------------

def absolute_name(name):
    """
    Return a node name as ``ros2 lifecycle`` reads it: a leading slash added, none at the end.

    :param name: as the user typed it, e.g. ``clutch/can_bridge``
    """
    return '/' + name.strip('/')


def match_node(name, found):
    """
    Find ``name`` among the lifecycle nodes ``found``.

    The fully qualified name first (:func:`absolute_name`); a bare name (no
    slash at all) then matches the node of that base name in any namespace.

    :param name: as the user typed it
    :param found: fully qualified names of the lifecycle nodes
    :return: (the node's fully qualified name or None, every node of that base
        name when more than one has it)
    """
    wanted = absolute_name(name)
    if wanted in found:
        return wanted, []
    if name.startswith('/') or '/' in name.strip('/'):
        return None, []     # a namespace was given (the root one too): the exact name only
    same = sorted(n for n in found if n.rsplit('/', 1)[1] == wanted[1:])
    return (same[0], []) if len(same) == 1 else (None, same)


def find_transition(requested, available):
    """
    Return the TransitionDescription ``requested`` names, by label or by id, as ros2 does.

    :param requested: a label (``activate``) or an id (``3``)
    :param available: lifecycle_msgs/TransitionDescription list
    :return: the description, or None
    """
    for item in available:
        if item.transition.label == requested:
            return item
    for item in available:
        if str(item.transition.id) == requested:
            return item
    return None


def state_text(state):
    """Return a lifecycle_msgs/State as ``ros2 lifecycle get`` prints it: ``active [3]``."""
    return f'{state.label} [{state.id}]'


def transitions_text(available):
    """Return the transitions as ``label [id]``, comma-separated ('none' for none)."""
    return ', '.join(f'{t.transition.label} [{t.transition.id}]' for t in available) or 'none'


def not_found_text(name, found, lookalikes, timeout, domain, other_nodes=()):
    """
    Return the error line for a node that was not found.

    :param name: as the user typed it
    :param found: the lifecycle nodes that were found
    :param lookalikes: the nodes of that base name when the name was ambiguous
    :param timeout: how long it was looked for [s]
    :param domain: the ROS domain id
    :param other_nodes: fully qualified names of the nodes without lifecycle services
    """
    if lookalikes:
        return (f'{name!r} is ambiguous: {", ".join(lookalikes)} are lifecycle nodes of that '
                'name; give the full name')
    wanted = absolute_name(name)
    listed = ', '.join(found) if found else 'none'
    if wanted in other_nodes:
        return (f'{wanted} is a node but not a lifecycle node (it offers no {wanted}/get_state);'
                f' lifecycle nodes: {listed}')
    return (f'no lifecycle node {wanted} within {timeout:g} s on ROS domain {domain}; '
            f'lifecycle nodes found: {listed}')


def print_transitions(available, out):
    """Print transitions as ``ros2 lifecycle list`` does: label, id, start and goal state."""
    for t in available:
        print(f'- {t.transition.label} [{t.transition.id}]\n'
              f'\tStart: {t.start_state.label}\n'
              f'\tGoal: {t.goal_state.label}', file=out)


# -- the command line ------------------------------------------------------------

def _timeout(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r} is not a number') from None
    if not math.isfinite(value) or value <= 0.0:
        raise argparse.ArgumentTypeError(f'{text!r}: expected a finite time > 0 s')
    return value


RECOVERY = """\
  # the bridge latched FAULT (e.g. the amplifier emulator was restarted):
  lifecycle set /clutch/can_bridge deactivate      # 0 V, amplifier disabled
  lifecycle set /clutch/can_bridge activate        # FAULT cleared, amplifier enabled
"""

EXAMPLES = """\
Examples (`ros2 run clutch_actuator lifecycle ...`; bringup's graph runs in /clutch):
  lifecycle nodes
  lifecycle get /clutch/can_bridge                 # active [3]
  lifecycle list /clutch/can_bridge                # deactivate [4], shutdown [7]
""" + RECOVERY + """\
  # a rig's bridge started with autostart: false
  lifecycle set can_bridge configure               # opens the bus, loads the DBC
  lifecycle set can_bridge activate                # enables the amplifier
Where ROS is installed, `ros2 lifecycle VERB ...` takes the same arguments.

Exit codes:
""" + '\n'.join(f'  {code}  {text}' for code, text in EXIT_CODES.items())


def build_parser():
    """Return the argument parser of ``lifecycle``."""
    common = argparse.ArgumentParser(add_help=False, allow_abbrev=False)
    common.add_argument('--timeout', type=_timeout, default=DEFAULT_TIMEOUT, metavar='S',
                        help='how long to wait for the node to appear and for each of its '
                        f'answers [s] (default: {DEFAULT_TIMEOUT:g})')
    node_help = 'fully qualified node name, e.g. /clutch/can_bridge (leading slash optional)'
    hidden = {'action': 'store_true', 'help': 'consider hidden nodes (names starting with _)'}
    parser = argparse.ArgumentParser(
        prog='lifecycle', allow_abbrev=False,
        description='Get and change the state of lifecycle nodes (the CAN bridge) as\n'
        '`ros2 lifecycle` does where ROS is installed.',
        epilog=EXAMPLES + '\n\n' + tool_text(None, ros='accepted'),
        formatter_class=argparse.RawDescriptionHelpFormatter)
    verbs = parser.add_subparsers(dest='verb', metavar='VERB', required=True)
    nodes = verbs.add_parser('nodes', parents=[common], allow_abbrev=False,
                             help='output a list of the nodes with lifecycle')
    nodes.add_argument('-a', '--all', action='store_true', dest='include_hidden',
                       help='display all nodes, hidden ones too')
    nodes.add_argument('-c', '--count-nodes', action='store_true',
                       help='only display the number of lifecycle nodes found')
    get = verbs.add_parser('get', parents=[common], allow_abbrev=False,
                           help='get the lifecycle state (of every lifecycle node without NODE)')
    get.add_argument('node', nargs='?', metavar='NODE', help=node_help)
    get.add_argument('--include-hidden-nodes', dest='include_hidden', **hidden)
    listing = verbs.add_parser('list', parents=[common], allow_abbrev=False,
                               help='output the transitions available from the current state')
    listing.add_argument('node', metavar='NODE', help=node_help)
    listing.add_argument('--include-hidden-nodes', dest='include_hidden', **hidden)
    listing.add_argument('-a', '--all', action='store_true',
                         help='display all transitions of the state machine')
    change = verbs.add_parser('set', parents=[common], allow_abbrev=False,
                              help='trigger a lifecycle transition',
                              epilog='Example:\n' + RECOVERY,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    change.add_argument('node', metavar='NODE', help=node_help)
    change.add_argument('transition', metavar='TRANSITION',
                        help='label (' + ', '.join(TRANSITION_LABELS) + ') or id')
    change.add_argument('--include-hidden-nodes', dest='include_hidden', **hidden)
    return parser


def parse_args(argv):
    """
    Parse the non-ROS arguments; exit 2 with a usage message on an error.

    :param argv: arguments without the program name
    """
    return build_parser().parse_args(argv)


# -- the ROS side -------------------------------------------------------------------

class LifecycleClient:
    """A hidden node calling the lifecycle services of other nodes, with deadlines."""

    def __init__(self, context, executor=None):
        """
        Create the node.

        :param context: initialised rclpy Context
        :param executor: executor to spin (None: one of its own); a test passes the
            executor that also spins the lifecycle node under test
        """
        # Hidden, as ros2cli's own node: `nodes` does not list it, `ros2 node list` neither.
        self.node = rclpy.create_node(f'_lifecycle_{os.getpid()}', context=context)
        self.domain = context.get_domain_id()
        self.own_executor = executor is None
        self.executor = SingleThreadedExecutor(context=context) if executor is None \
            else executor
        self.executor.add_node(self.node)
        self.clients = {}

    def spin_until(self, done, deadline):
        """
        Spin until ``done()`` or the monotonic ``deadline``; return ``done()``.

        :param done: callable checked before each spin_once
        :param deadline: ``time.monotonic()`` value to give up at
        """
        return spin_until(self.executor, done, deadline, SPIN_PERIOD)

    def graph(self, include_hidden=False):
        """
        Return (lifecycle nodes, other nodes) of the graph now, fully qualified and sorted.

        :param include_hidden: list nodes whose name starts with ``_`` too
        """
        services = {name for name, types in self.node.get_service_names_and_types()
                    if GET_STATE_TYPE in types}
        lifecycle, other = set(), set()
        for name, namespace in self.node.get_node_names_and_namespaces():
            if name.startswith('_') and not include_hidden:
                continue
            fqn = namespace.rstrip('/') + '/' + name
            (lifecycle if f'{fqn}/get_state' in services else other).add(fqn)
        return sorted(lifecycle), sorted(other)

    def namesakes(self, node_name):
        """Return how many nodes of the graph have the fully qualified name ``node_name``."""
        return sum(1 for name, namespace in self.node.get_node_names_and_namespaces()
                   if namespace.rstrip('/') + '/' + name == node_name)

    def discover(self, deadline, include_hidden=False):
        """
        Return the lifecycle nodes once the list stopped growing for SETTLE_TIME (or at deadline).

        :param deadline: ``time.monotonic()`` value to give up at
        :param include_hidden: list hidden nodes too
        """
        seen = {'nodes': [], 'since': time.monotonic()}

        def settled():
            now = time.monotonic()
            nodes, _ = self.graph(include_hidden)
            if nodes != seen['nodes']:
                seen.update(nodes=nodes, since=now)
            return bool(nodes) and now - seen['since'] >= SETTLE_TIME
        self.spin_until(settled, deadline)
        return seen['nodes']

    def settle(self, deadline):
        """
        Spin until the graph's node list (namesakes included) stayed the same for SETTLE_TIME.

        Discovery brings the nodes of other processes in one by one; ``set``
        waits for it before counting the nodes of a name.

        :param deadline: ``time.monotonic()`` value to give up at
        """
        seen = {'nodes': None, 'since': time.monotonic()}

        def settled():
            now = time.monotonic()
            nodes = sorted(self.node.get_node_names_and_namespaces())
            if nodes != seen['nodes']:
                seen.update(nodes=nodes, since=now)
            return now - seen['since'] >= SETTLE_TIME
        self.spin_until(settled, deadline)

    def find(self, name, timeout, include_hidden=False):
        """
        Wait for the lifecycle node ``name``; return (its full name or None, the error text).

        :param name: as the user typed it
        :param timeout: how long to wait [s]
        :param include_hidden: consider hidden nodes too
        """
        found = {'match': None, 'lookalikes': [], 'nodes': [], 'other': []}

        def matched():
            found['nodes'], found['other'] = self.graph(include_hidden)
            found['match'], found['lookalikes'] = match_node(name, found['nodes'])
            return found['match'] is not None
        if self.spin_until(matched, time.monotonic() + timeout):
            return found['match'], ''
        return None, not_found_text(name, found['nodes'], found['lookalikes'], timeout,
                                    self.domain, found['other'])

    def call(self, node_name, service, srv_type, request, deadline, resend=False):
        """
        Call ``<node_name>/<service>``; return the response, or None at the deadline.

        A service counts as ready once any server of that name is matched. With
        two nodes of one name (a second one started by mistake; an rclpy
        lifecycle node destroyed while its object lives on, which stays in the
        graph) one may never answer, and a request sent before the other one
        matched never reaches it, so a query (``resend``) is sent again every
        :data:`RESEND_PERIOD`. A transition is sent once, and ``set`` refuses a
        name that several nodes have.

        :param node_name: fully qualified node name
        :param service: service name below the node, e.g. ``get_state``
        :param srv_type: the service class
        :param request: its request
        :param deadline: ``time.monotonic()`` value to give up at
        :param resend: the call has no effect on the node (a query): send it again
        """
        key = f'{node_name}/{service}'
        client = self.clients.get(key)
        if client is None:
            client = self.clients[key] = self.node.create_client(srv_type, key)
        if not self.spin_until(client.service_is_ready, deadline):
            return None
        while True:
            future = client.call_async(request)
            until = min(deadline, time.monotonic() + RESEND_PERIOD) if resend else deadline
            if self.spin_until(future.done, until):
                return future.result()
            client.remove_pending_request(future)
            if time.monotonic() >= deadline:
                return None

    def get_state(self, node_name, deadline):
        """Return the node's lifecycle_msgs/State, or None without an answer."""
        response = self.call(node_name, 'get_state', GetState, GetState.Request(), deadline,
                             resend=True)
        return None if response is None else response.current_state

    def transitions(self, node_name, deadline, every=False):
        """
        Return the transitions available now (with ``every``: all of them), or None.

        :param node_name: fully qualified node name
        :param deadline: ``time.monotonic()`` value to give up at
        :param every: the whole transition graph instead of those from the current state
        """
        service = 'get_transition_graph' if every else 'get_available_transitions'
        response = self.call(node_name, service, GetAvailableTransitions,
                             GetAvailableTransitions.Request(), deadline, resend=True)
        return None if response is None else list(response.available_transitions)

    def change_state(self, node_name, transition, deadline):
        """
        Trigger ``transition`` (lifecycle_msgs/Transition); return success, or None.

        :param node_name: fully qualified node name
        :param transition: the transition, id and label as the node listed it
        :param deadline: ``time.monotonic()`` value to give up at
        """
        request = ChangeState.Request()
        request.transition = transition
        response = self.call(node_name, 'change_state', ChangeState, request, deadline)
        return None if response is None else bool(response.success)

    def destroy(self):
        """Destroy the clients and the node (and the executor if it is the client's own)."""
        self.executor.remove_node(self.node)
        if self.own_executor:
            self.executor.shutdown()
        for client in self.clients.values():
            self.node.destroy_client(client)
        self.node.destroy_node()


# -- the verbs ----------------------------------------------------------------------

def _no_answer(node_name, service, timeout, err):
    print(f'lifecycle: {node_name}/{service} did not answer within {timeout:g} s',
          file=err, flush=True)
    return EXIT_NO_ANSWER


def _none_found(client, timeout, err):
    print(f'lifecycle: no lifecycle node found within {timeout:g} s on ROS domain '
          f'{client.domain}', file=err)


def _warn_namesakes(client, name, err):
    count = client.namesakes(name)
    if count > 1:
        print(f'lifecycle: warning: {count} nodes are named {name}; shown is the first '
              'answer', file=err)


def _find(client, opts, err):
    """Return the full name of the node ``opts.node`` names, or None (the problem printed)."""
    name, problem = client.find(opts.node, opts.timeout, opts.include_hidden)
    if name is None:
        print(f'lifecycle: {problem}', file=err)
    return name


def _nodes(client, opts, out, err):
    found = client.discover(time.monotonic() + opts.timeout, opts.include_hidden)
    if opts.count_nodes:
        print(len(found), file=out)
    else:
        for name in found:
            print(name, file=out)
    if not found:
        _none_found(client, opts.timeout, err)
    return EXIT_OK


def _get(client, opts, out, err):
    if opts.node is None:
        code = EXIT_OK
        found = client.discover(time.monotonic() + opts.timeout, opts.include_hidden)
        for name in found:
            state = client.get_state(name, time.monotonic() + opts.timeout)
            if state is None:
                code = _no_answer(name, 'get_state', opts.timeout, err)
            else:
                print(f'{name}: {state_text(state)}', file=out)
                _warn_namesakes(client, name, err)
        if not found:
            _none_found(client, opts.timeout, err)
        return code
    name = _find(client, opts, err)
    if name is None:
        return EXIT_NOT_FOUND
    state = client.get_state(name, time.monotonic() + opts.timeout)
    if state is None:
        return _no_answer(name, 'get_state', opts.timeout, err)
    print(state_text(state), file=out)
    _warn_namesakes(client, name, err)
    return EXIT_OK


def _list(client, opts, out, err):
    name = _find(client, opts, err)
    if name is None:
        return EXIT_NOT_FOUND
    available = client.transitions(name, time.monotonic() + opts.timeout, every=opts.all)
    if available is None:
        service = 'get_transition_graph' if opts.all else 'get_available_transitions'
        return _no_answer(name, service, opts.timeout, err)
    print_transitions(available, out)
    _warn_namesakes(client, name, err)
    if not available:
        state = client.get_state(name, time.monotonic() + opts.timeout)
        where = f' from {state_text(state)}' if state is not None else ''
        print(f'lifecycle: {name} has no transitions{where}', file=err)
    return EXIT_OK


def invalid_transition_text(requested, name, state, available):
    """
    Return the error line for a transition that is not available from ``state``.

    :param requested: the label or id the user gave
    :param name: the node's full name
    :param state: its lifecycle_msgs/State
    :param available: the transitions available from there
    """
    if requested in TRANSITION_LABELS:
        what = f'cannot {requested} {name}'
    elif requested.isdigit():
        what = f'cannot trigger transition {requested} of {name}'
    else:
        what = (f'unknown transition {requested!r} (the labels are '
                f'{", ".join(TRANSITION_LABELS)}; an id also works) for {name}')
    return (f'{what}: it is {state_text(state)}; valid from {state.label}: '
            f'{transitions_text(available)}')


def _set(client, opts, out, err):
    name = _find(client, opts, err)
    if name is None:
        return EXIT_NOT_FOUND
    before = client.get_state(name, time.monotonic() + opts.timeout)
    if before is None:
        return _no_answer(name, 'get_state', opts.timeout, err)
    available = client.transitions(name, time.monotonic() + opts.timeout)
    if available is None:
        return _no_answer(name, 'get_available_transitions', opts.timeout, err)
    client.settle(time.monotonic() + opts.timeout)
    count = client.namesakes(name)
    if count > 1:
        print(f'lifecycle: {count} nodes are named {name}: a transition would reach every one '
              'of them; stop the extra ones first', file=err)
        return EXIT_NOT_FOUND
    chosen = find_transition(opts.transition, available)
    if chosen is None:
        print('lifecycle: ' + invalid_transition_text(opts.transition, name, before, available),
              file=err)
        return EXIT_INVALID
    label = chosen.transition.label
    success = client.change_state(name, chosen.transition, time.monotonic() + opts.timeout)
    if success is None:
        print(f'lifecycle: {name}/change_state did not answer {label} within '
              f'{opts.timeout:g} s; the transition may still be running (lifecycle get '
              f'{name} shows the state)', file=err, flush=True)
        return EXIT_NO_ANSWER
    after = client.get_state(name, time.monotonic() + opts.timeout)
    now = state_text(after) if after is not None else 'in a state it did not report'
    if success:
        print(f'Transitioning successful: {name} is {now}', file=out)
        return EXIT_OK
    if after is not None and after.id == before.id:
        why = f'{name} refused {label} (its callback returned FAILURE); it is still {now}'
    else:
        why = (f'the {label} callback of {name} raised an error; its error handling left '
               f'it {now}')
    print(f"Transitioning failed: {why}; the node's log says why", file=err)
    return EXIT_FAILED


VERBS = {'nodes': _nodes, 'get': _get, 'list': _list, 'set': _set}


def run(client, opts, out=None, err=None):
    """
    Run one verb; return the exit code.

    :param client: LifecycleClient
    :param opts: parsed options (:func:`parse_args`)
    :param out: stream for the results (None: ``sys.stdout`` at call time)
    :param err: stream for errors (None: ``sys.stderr`` at call time)
    """
    out = sys.stdout if out is None else out
    err = sys.stderr if err is None else err
    return VERBS[opts.verb](client, opts, out, err)


def main(args=None):
    """
    Run ``lifecycle``; return the exit code.

    :param args: full command line including the program name, ROS arguments
        allowed (None: ``sys.argv``)
    """
    return run_client('lifecycle', args, parse_args,
                      lambda context, opts: LifecycleClient(context), run)


if __name__ == '__main__':
    sys.exit(main())
