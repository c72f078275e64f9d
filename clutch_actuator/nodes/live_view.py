# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
``live_view``: the graph's topics served over the Foxglove WebSocket protocol.

``ros2 run clutch_actuator live_view [--ros-args -r __ns:=/clutch -p port:=8765]``
(or ``bringup --live-view [PORT]``) starts a WebSocket server of the
``foxglove-sdk`` package on ``host:port`` (127.0.0.1:8765 by default; port 0
takes any free port, which is logged). In the Foxglove app: *Open connection*,
*Foxglove WebSocket*, ``ws://127.0.0.1:8765``; ``config/foxglove_layout.json``
(what a rig measures) and ``config/foxglove_layout_sim.json`` (with the
simulator's ground truth) are layouts for it (:mod:`clutch_actuator.live_layouts`).

* **Topics**: the ``topics`` parameter, keys of the graph's table
  (:mod:`clutch_actuator.graph`): by default every topic the graph's nodes
  publish in its namespace (``joint_states``, ``drivetrain_state``,
  ``actuator_state``, ``motor_voltage``, ``position_target``,
  ``controller_state``, ``engagement_command``, ``engagement_status``,
  ``safe_state``) and ``/diagnostics``. Each is advertised as one channel named
  with its resolved name (``/clutch/joint_states``).
* **Encoding**: ``cdr`` messages with ``ros2msg`` schemas, as ROS's
  ``foxglove_bridge`` serves them: the Foxglove app decodes them natively, the
  bytes a raw subscription receives are forwarded untouched (no
  deserialization in Python), and the schema text of each type is the one the
  recorder writes into a bag's MCAP file (the same rosbags typestore, with the
  project's messages), so a layout works live and on recorded bags alike.
* **On demand**: the node subscribes to a topic, with the table's QoS, only
  while a client subscribes to its channel (checked every
  ``SUBSCRIPTION_CHECK_PERIOD`` on the steady clock). Without a client it
  costs nothing per message; ``actuator_state`` and ``controller_state``
  (built only while someone subscribes) stay unbuilt.
* **Decimation** of the 1 kHz topics (the table's CONTROL profile: best
  effort, depth 1): they are not taken message by message; a steady timer at
  ``max_rate`` takes the newest sample of each (100 Hz by default), so a client
  sees at most ``max_rate`` messages per second of each, always the latest.
  Their subscriptions belong to a second node, ``<name>_sampler``, which no
  executor spins: the middleware keeps the newest sample and Python touches
  only the ones taken (bench/bench_live_view.py: taking every 1 kHz message
  in Python costs about six times the CPU). ``max_rate`` 0 takes every
  message. The other topics (status, commands, safe states, diagnostics) are
  never decimated: every message is forwarded.
* **Log time** of each message: its receive time on the node clock (simulated
  time with ``use_sim_time``), as the recorder stamps it.
* **Bad input**: a port in use or an address that cannot be bound is one
  error naming them (exit 2); whatever a client sends is the SDK's to refuse
  (it answers with a status message or drops that client), never the node's.
* ``/diagnostics``: port, clients' subscriptions, per topic how it is taken and
  the forwarded count.
"""

import socket
import time

from clutch_actuator import graph
from clutch_actuator.core.errors import ClutchActuatorError
from clutch_actuator.nodes.cli import node_main
from clutch_actuator.nodes.common import (declare_node_params, DiagnosticsPublisher, OK,
                                          ParamSpec, WARN)
from clutch_actuator.nodes.guard import GUARD_SPECS, GuardedNode
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import InvalidHandle
from rclpy.node import Node

NODE_NAME = 'live_view'
DEFAULT_NAMESPACE = '/clutch'
DEFAULT_PORT = 8765

#: Topics of the table that are not served by default: rclpy's and rcl's own, the
#: lifecycle node's private events, and /clock (the channels carry their own log time).
NOT_SERVED = ('parameter_events', 'rosout', 'transition_event', 'clock')
DEFAULT_TOPICS = [t.key for t in graph.TABLE if t.key not in NOT_SERVED]

#: How often the node compares the clients' subscriptions with its own [s], steady clock.
SUBSCRIPTION_CHECK_PERIOD = 0.2

#: Default of ``max_rate`` [Hz]: 1 kHz topics reach a client at 100 Hz, plenty for a
#: plot a person watches; the live view's own work is then about 3 % of a core, against
#: about 18 % for every message (bench/bench_live_view.py --max-rates, README).
DEFAULT_MAX_RATE = 100.0

#: The QoS profile of the topics that are sampled at ``max_rate`` (depth 1: the newest).
SAMPLED_QOS = 'CONTROL'


def _topic_keys(value):
    unknown = [key for key in value if key not in {t.key for t in graph.TABLE}]
    if unknown:
        return (f'keys of the graph table ({", ".join(t.key for t in graph.TABLE)}); '
                f'unknown: {", ".join(unknown)}')
    return None


PARAM_SPECS = (
    ParamSpec('host', '127.0.0.1', 'address the WebSocket server listens on (127.0.0.1: this '
              'machine only; 0.0.0.0: every interface, without any authentication)', '-',
              read_only=True),
    ParamSpec('port', DEFAULT_PORT, 'TCP port of the WebSocket server (0: any free port, '
              'logged at start)', '-', range=(0, 65535), read_only=True, integer=True),
    ParamSpec('max_rate', DEFAULT_MAX_RATE, 'how often the newest sample of each 1 kHz topic '
              '(CONTROL QoS) is taken and forwarded; the others in between are skipped (0: '
              'take and forward every message; the other topics always are)', 'Hz',
              range=(0.0, 1000.0), read_only=True),
    ParamSpec('topics', list(DEFAULT_TOPICS), 'topics served, as keys of the graph table '
              '(clutch_actuator/graph.py); names resolve in the node namespace', '-',
              read_only=True, validator=_topic_keys),
)


def parameter_specs():
    """Return the ParamSpecs of ``live_view``."""
    return list(PARAM_SPECS) + GUARD_SPECS


class LiveViewError(ClutchActuatorError):
    """The live view cannot start: its address or port cannot be bound."""


def schema_text(typestore, msgtype):
    """
    Return the ``ros2msg`` schema of ``msgtype``: its definition and its dependencies'.

    The text the recorder's MCAP files carry (rosbags' ``generate_msgdef``).

    :param typestore: a typestore from :func:`clutch_actuator.recording.bag.make_typestore`
    :param msgtype: ``pkg/msg/Name``
    """
    from clutch_actuator.recording.bag import ensure_type
    ensure_type(typestore, msgtype)
    text, _ = typestore.generate_msgdef(msgtype, ros_version=2)
    return text


class _Served:
    """One served topic: its table entry, resolved name, channel, subscription and counts."""

    def __init__(self, entry, name, channel, sampled):
        self.entry = entry
        self.name = name
        self.channel = channel
        self.sampled = sampled      # taken by the sampling timer, not by callbacks
        self.subscription = None
        self.forwarded = 0


class LiveViewNode(GuardedNode, Node):
    """Serves the graph's topics to Foxglove clients over a local WebSocket."""

    # It drives nothing: an exception caught by the guard is logged and counted only.
    ANNOUNCE_SAFE_STATE = False

    def __init__(self, node_name=NODE_NAME, namespace=DEFAULT_NAMESPACE, **kwargs):
        """
        Declare the parameters, start the server and advertise one channel per topic.

        :param node_name: node name
        :param namespace: namespace of the node (the graph's)
        :param kwargs: passed to ``rclpy.node.Node`` (``context``, ``parameter_overrides``)
        :raises LiveViewError: the address or port cannot be bound
        :raises ParameterError: a parameter is out of range or names an unknown topic
        """
        super().__init__(node_name, namespace=namespace, **kwargs)
        self.server = None
        self.served = {}
        self._sampler = None
        values = declare_node_params(self, parameter_specs())
        self.init_guard(values['handle_exceptions'])
        self.host = values['host']
        self.max_rate = float(values['max_rate'])
        keys = list(dict.fromkeys(values['topics']))
        import foxglove
        from clutch_actuator.recording.bag import make_typestore
        self._foxglove = foxglove.Context()
        self.server = self._start_server(foxglove, values['host'], values['port'])
        self.port = self.server.port
        try:
            typestore = make_typestore()
            for key in keys:
                entry = graph.topic(key)
                name = self.resolve_topic_name(entry.name)
                schema = foxglove.Schema(name=entry.msgtype, encoding='ros2msg',
                                         data=schema_text(typestore, entry.msgtype).encode())
                channel = foxglove.Channel(name, schema=schema, message_encoding='cdr',
                                           context=self._foxglove)
                sampled = self.max_rate > 0 and entry.qos == SAMPLED_QOS
                self.served[key] = _Served(entry, name, channel, sampled)
        except Exception:
            self.server.stop()      # a half-built node must not keep the port
            self.server = None
            raise
        self._sim_time = self.get_clock().ros_time_is_active
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(SUBSCRIPTION_CHECK_PERIOD, self._check_subscriptions,
                          clock=self._steady)
        if any(s.sampled for s in self.served.values()):
            # Never added to an executor: its subscriptions are read by _sample only.
            self._sampler = Node(f'{self.get_name()}_sampler', namespace=self.get_namespace(),
                                 context=self.context, start_parameter_services=False,
                                 enable_rosout=False)
            self.create_timer(1.0 / self.max_rate, self._sample, clock=self._steady)
        self._diagnostics = DiagnosticsPublisher(self, f'{self.get_name()}: foxglove websocket',
                                                 callback=self._status)
        rate = f'1 kHz topics sampled at {self.max_rate:g} Hz' if self.max_rate > 0 else \
            'every message'
        self.get_logger().info(
            f'serving {len(self.served)} topics on ws://{self.host}:{self.port} '
            f'(Foxglove WebSocket, cdr/ros2msg; {rate}): '
            f'{", ".join(s.name for s in self.served.values())}')

    def _start_server(self, foxglove, host, port):
        try:
            socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
        except (socket.gaierror, UnicodeError) as err:
            raise LiveViewError(f'host {host!r}: not an address this machine can listen on '
                                f'({err})') from None
        try:
            return foxglove.start_server(name=f'clutch_actuator {self.get_fully_qualified_name()}',
                                         host=host, port=port, context=self._foxglove)
        except RuntimeError as err:
            text = str(err)
            if 'in use' in text.lower():
                raise LiveViewError(
                    f'port {port} on {host} is in use (another live view, foxglove_bridge?): '
                    f'choose another with -p port:=N, or port 0 for any free port') from None
            raise LiveViewError(f'cannot listen on {host}:{port}: {text}') from None

    # -- subscriptions, on demand -------------------------------------------------

    def _check_subscriptions(self):
        """Subscribe to the topics some client subscribed to; drop the others."""
        self._sim_time = self.get_clock().ros_time_is_active
        for served in self.served.values():
            wanted = served.channel.has_sinks()
            owner = self._sampler if served.sampled else self
            if wanted and served.subscription is None:
                served.subscription = owner.create_subscription(
                    served.entry.message_class(), served.name,
                    lambda raw, s=served: self._on_message(s, raw),
                    graph.qos_profile(served.entry.qos), raw=True)
                self.get_logger().info(f'a client subscribed to {served.name}: forwarding')
            elif not wanted and served.subscription is not None:
                owner.destroy_subscription(served.subscription)
                served.subscription = None
                self.get_logger().info(f'no client subscribes to {served.name}: stopped')

    def _sample(self):
        """Take the newest sample of each subscribed 1 kHz topic, if a new one came."""
        for served in self.served.values():
            sub = served.subscription
            if not served.sampled or sub is None:
                continue
            try:
                with sub.handle:
                    taken = sub.handle.take_message(sub.msg_type, True)
            except InvalidHandle:   # destroyed meanwhile
                continue
            if taken is not None:
                self._on_message(served, taken[0])

    def _on_message(self, served, raw):
        stamp = self.get_clock().now().nanoseconds if self._sim_time else time.time_ns()
        served.channel.log(raw, log_time=stamp)
        served.forwarded += 1

    # -- reporting ----------------------------------------------------------------

    def counts(self):
        """Return {resolved topic name: (forwarded, subscribed)}."""
        return {s.name: (s.forwarded, s.subscription is not None)
                for s in self.served.values()}

    def _status(self):
        values = {'url': f'ws://{self.host}:{self.port}', 'max_rate_hz': self.max_rate}
        active = [s for s in self.served.values() if s.subscription is not None]
        for s in self.served.values():
            state = 'subscribed' if s.subscription is not None else 'no client'
            how = f'sampled at {self.max_rate:g} Hz' if s.sampled else 'every message'
            values[s.name] = f'{state}; {how}; {s.forwarded} forwarded'
        level = OK if self.server is not None else WARN
        message = (f'serving ws://{self.host}:{self.port}: {len(active)} of '
                   f'{len(self.served)} topics subscribed by clients')
        return level, message, values

    def destroy_node(self):
        """Stop the server, close the channels, then destroy the node."""
        try:
            for served in self.served.values():
                served.channel.close()
            if self.server is not None:
                self.server.stop()
                self.server = None
            if self._sampler is not None:
                self._sampler.destroy_node()
                self._sampler = None
        finally:
            super().destroy_node()


def main(args=None):
    """Serve the graph's topics until SIGINT or SIGTERM."""
    return node_main(NODE_NAME, lambda context: LiveViewNode(context=context), args)


if __name__ == '__main__':
    raise SystemExit(main())
