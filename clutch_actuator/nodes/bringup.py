# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
``bringup``: the whole graph in one process and one executor, standing in for launch.

``ros2 run clutch_actuator bringup --ros-args --params-file config/clutch_actuator.yaml``
composes ``plant_sim``, ``controller`` and ``supervisor`` in the namespace
``/clutch`` (``--namespace`` changes it), and with ``--record DIR`` the
``recorder`` writing a bag to DIR. Every node reads the same params file.

``--backend can`` replaces ``plant_sim`` by ``can_bridge``, and, while its
``can.interface`` is 'virtual', by ``amplifier_emulator`` on the same
in-process bus (with ``socketcan`` / ``can0`` the bridge alone talks to the rig).
``--can-transport socketcand`` runs the bridge alone on a socketcand server's
``can0`` (``can.host`` / ``can.port``, by default the local ``can_hub``), the
device in its own process: ``ros2 run clutch_actuator can_hub``, then
``ros2 run clutch_actuator amplifier_emulator --ros-args -r __ns:=/clutch
--params-file config/clutch_actuator.yaml --params-file config/socketcand.yaml``
(the overlay switches the emulator to the hub's can0), then this.
``--can-transport virtual`` forces the in-process pair.

``--live-view [PORT]`` adds ``live_view``: the graph's topics over the Foxglove
WebSocket protocol on 127.0.0.1 (PORT, else its ``port`` parameter, 8765 by
default; 0 takes any free port, logged). In this process it costs least: the
middleware hands the 1 kHz samples over within the process, and the live view
takes only the newest at ``max_rate`` (README, "Live view", for the figures;
``ros2 run clutch_actuator live_view`` as a process of its own costs several
times more, the 1 kHz topics crossing to it over UDP).

With ``--backend can --record DIR`` the bridge also writes every frame it
sends and receives to the raw CAN log ``DIR.blf``, beside the bag folder
(:func:`clutch_actuator.can.canlog.bag_log_path`); a ``can.log_file`` set in
the params or with ``-p`` wins.
"""

import argparse
from pathlib import Path
import sys

from clutch_actuator.nodes.cli import HelpParser, node_epilog, non_ros_args, summary
from clutch_actuator.nodes.common import run_nodes
from clutch_actuator.nodes.controller import ControllerNode
from clutch_actuator.nodes.plant_sim import PlantSimNode
from clutch_actuator.nodes.supervisor import SupervisorNode

DEFAULT_NAMESPACE = '/clutch'


BACKENDS = ('sim', 'can')
CAN_TRANSPORTS = {
    # transport -> can_bridge overrides (None: the params file decides)
    'virtual': {'can.interface': 'virtual'},
    'socketcand': {'can.interface': 'socketcand', 'can.channel': 'can0'},
}
BRIDGE = 'can_bridge'
"""Node name of the CAN bridge (its parameter overrides are keyed by it)."""
# Every node bringup may compose (--backend can, --record), for --help.
GRAPH_NODES = ('plant_sim', 'controller', 'supervisor', 'can_bridge', 'amplifier_emulator',
               'recorder', 'live_view')
LIVE_VIEW_PARAM = -1
"""``--live-view`` without PORT: the node's ``port`` parameter decides."""


def actuator_nodes(context, backend='sim', namespace=DEFAULT_NAMESPACE,
                   parameter_overrides=None, can_transport=None, **node_kwargs):
    """
    Create the actuator side of the graph: what publishes ``joint_states``.

    :param context: initialised rclpy Context
    :param backend: 'sim' (``plant_sim``) or 'can' (``can_bridge``, plus
        ``amplifier_emulator`` when the bridge's ``can.interface`` is 'virtual')
    :param namespace: namespace of the nodes
    :param parameter_overrides: dict node name -> list of rclpy Parameters
    :param can_transport: None (the params decide), or a key of :data:`CAN_TRANSPORTS`
    :param node_kwargs: passed to every node (for example ``cli_args``)
    :return: list of nodes, the actuator first
    """
    if backend not in BACKENDS:
        raise ValueError(f'backend {backend!r}: expected one of {", ".join(BACKENDS)}')
    if can_transport is not None and can_transport not in CAN_TRANSPORTS:
        raise ValueError(f'can_transport {can_transport!r}: expected one of '
                         f'{", ".join(CAN_TRANSPORTS)}')
    overrides = parameter_overrides or {}
    if backend == 'sim':
        return [PlantSimNode(context=context, namespace=namespace,
                             parameter_overrides=overrides.get('plant_sim', []), **node_kwargs)]
    from clutch_actuator.nodes.amplifier_emulator import AmplifierEmulatorNode
    from clutch_actuator.nodes.can_bridge import CanBridgeNode
    from rclpy.parameter import Parameter
    transport = [Parameter(name, value=value)
                 for name, value in CAN_TRANSPORTS.get(can_transport, {}).items()]
    bridge = CanBridgeNode(context=context, namespace=namespace,
                           parameter_overrides=overrides.get('can_bridge', []) + transport,
                           **node_kwargs)
    nodes = [bridge]
    if bridge.cfg['can.interface'] == 'virtual':
        nodes.append(AmplifierEmulatorNode(
            context=context, namespace=namespace,
            parameter_overrides=overrides.get('amplifier_emulator', []), **node_kwargs))
    return nodes


def bag_can_log_overrides(bag, entries, namespace=DEFAULT_NAMESPACE):
    """
    Return the bridge's overrides for a run recorded into ``bag``: its raw CAN log beside it.

    ``{'can_bridge': [can.log_file = <bag>.blf]}``, or ``{}`` when the params
    (``entries``) give the bridge a non-empty ``can.log_file`` of their own, or
    when the bag folder exists already (the recorder refuses it, and the log
    of the run that made it stays as it is).

    :param bag: bag folder of the run
    :param entries: the run's parameter entries
        (:func:`clutch_actuator.core.config.ros_argument_entries` or
        ``params_file_entries``)
    :param namespace: namespace of the bridge
    """
    from clutch_actuator.can.canlog import bag_log_path
    from clutch_actuator.core.config import effective_entries
    from rclpy.parameter import Parameter
    fqn = '/' + '/'.join(part for part in (namespace.strip('/'), BRIDGE) if part)
    own = effective_entries(entries, fqn).get('can.log_file')
    if (own is not None and own.value) or Path(bag).exists():
        return {}
    return {BRIDGE: [Parameter('can.log_file', value=str(bag_log_path(bag)))]}


def build_graph(context, namespace=DEFAULT_NAMESPACE, parameter_overrides=None,
                with_supervisor=True, backend='sim', can_transport=None):
    """
    Create the graph's nodes on a context (the caller adds them to an executor).

    :param context: initialised rclpy Context
    :param namespace: namespace of every node
    :param parameter_overrides: dict node name -> list of rclpy Parameters
    :param with_supervisor: include the supervisor (scenarios that publish targets
        themselves leave it out)
    :param backend: 'sim' or 'can', see :func:`actuator_nodes`
    :param can_transport: None (the params decide), or a key of :data:`CAN_TRANSPORTS`
    """
    overrides = parameter_overrides or {}
    nodes = actuator_nodes(context, backend, namespace, overrides, can_transport)
    nodes.append(ControllerNode(context=context, namespace=namespace,
                                parameter_overrides=overrides.get('controller', [])))
    if with_supervisor:
        nodes.append(SupervisorNode(context=context, namespace=namespace,
                                    parameter_overrides=overrides.get('supervisor', [])))
    return nodes


def _port(text):
    try:
        port = int(text)
    except ValueError:
        port = -1
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f'{text!r}: expected a TCP port, 0 to 65535')
    return port


def live_view_node(context, namespace=DEFAULT_NAMESPACE, port=LIVE_VIEW_PARAM):
    """
    Create ``live_view`` for the graph in ``namespace``.

    :param context: initialised rclpy Context
    :param namespace: the graph's namespace
    :param port: TCP port, or :data:`LIVE_VIEW_PARAM` for the node's ``port`` parameter
    """
    from clutch_actuator.nodes.live_view import LiveViewNode
    from rclpy.parameter import Parameter
    overrides = [] if port == LIVE_VIEW_PARAM else [Parameter('port', value=port)]
    return LiveViewNode(namespace=namespace, context=context, parameter_overrides=overrides)


def main(args=None):
    """Run the composed graph until SIGINT or SIGTERM."""
    argv = sys.argv if args is None else args
    parser = HelpParser(prog='bringup', description=summary(__doc__),
                        epilog_factory=lambda: node_epilog(GRAPH_NODES, graph=True))
    parser.add_argument('--namespace', default=DEFAULT_NAMESPACE,
                        help=f'namespace of the graph (default {DEFAULT_NAMESPACE})')
    parser.add_argument('--record', metavar='DIR', help='also record a bag into DIR (with '
                        '--backend can also the raw CAN log DIR.blf, unless can.log_file '
                        'is set)')
    parser.add_argument('--backend', choices=BACKENDS, default='sim',
                        help='sim: plant_sim; can: can_bridge (+ amplifier_emulator on a '
                        'virtual bus)')
    parser.add_argument('--can-transport', choices=sorted(CAN_TRANSPORTS),
                        help="with --backend can: 'virtual' (amplifier_emulator in this "
                        "process) or 'socketcand' (can_bridge alone on can0 of the can_hub "
                        'or socketcand daemon at can.host:can.port; start the hub and '
                        'amplifier_emulator yourself); default: the params file decides')
    parser.add_argument('--live-view', nargs='?', type=_port, const=LIVE_VIEW_PARAM,
                        metavar='PORT', help='also serve the topics over the Foxglove WebSocket '
                        'protocol on 127.0.0.1:PORT (default: the live_view port parameter, '
                        '8765; 0: any free port)')
    opts = parser.parse_args(non_ros_args(argv)[1:])
    if opts.can_transport and opts.backend != 'can':
        parser.error('--can-transport needs --backend can')

    def build(context):
        # The live view first: a port in use stops bringup before the graph's nodes
        # exist (they would be seen, for a moment, by a graph already running there).
        live = None
        if opts.live_view is not None:
            live = live_view_node(context, opts.namespace, opts.live_view)
        try:
            overrides = {}
            if opts.record and opts.backend == 'can':
                from clutch_actuator.core.config import ros_argument_entries
                overrides = bag_can_log_overrides(opts.record, ros_argument_entries(argv),
                                                  opts.namespace)
            nodes = build_graph(context, opts.namespace, parameter_overrides=overrides,
                                backend=opts.backend, can_transport=opts.can_transport)
            if opts.record:
                from clutch_actuator.nodes.recorder import params_files_from_args, RecorderNode
                nodes.append(RecorderNode(opts.record, namespace=opts.namespace,
                                          context=context,
                                          params_file=params_files_from_args(argv)))
        except BaseException:
            if live is not None:
                live.destroy_node()
            raise
        if live is not None:
            nodes.append(live)
        return nodes
    return run_nodes(build, args=argv, prog='bringup')


if __name__ == '__main__':
    raise SystemExit(main())
