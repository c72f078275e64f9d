# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
One guard around every callback of a node, one safe state, one writer per topic.

:class:`GuardedNode` is mixed into every node of the graph (before
``rclpy.node.Node`` or ``LifecycleNode``). It overrides ``create_subscription``,
``create_timer`` and ``create_service`` so that every callback the node
creates, including rclpy's own parameter services, runs inside one guard, as
ros2_control's controller manager catches around each update:

* an exception escaping a callback is caught, logged at ERROR with its
  traceback (the first time for each callback; then once a second with a
  count), counted on ``/diagnostics`` (:class:`~clutch_actuator.nodes.common.
  DiagnosticsPublisher` adds the counts to every node's status), and the node
  enters its safe state through :meth:`GuardedNode.enter_safe_state` with the
  reason ``INTERNAL: <callback>: <exception>``;
* the read-only parameter ``handle_exceptions`` (default true) turns the guard
  off for debugging: the exception then stops the process, as rclpy does by
  default.

:meth:`GuardedNode.enter_safe_state` is the one entry to a node's safe state:
each node overrides it with its own action (controller: 0 V; CAN bridge: 0 V,
amplifier disabled, FAULT latched; supervisor: FAULT; plant simulator: 0 V
applied) and calls this base, which logs the reason at ERROR and announces it
on ``safe_state`` (clutch_actuator_interfaces/SafeState) for the supervisor.

:meth:`GuardedNode.watch_single_writers` checks, twice a second, that topics
which must have one writer (:data:`SINGLE_WRITER_TOPICS`, from the graph's
table: ``joint_states``, ``motor_voltage``, ``position_target``,
``controller_state`` in lockstep, ``engagement_status``; which node watches
which is :func:`clutch_actuator.graph.checked_topics`) have at most one
publisher: a second one is an ERROR in the log and on ``/diagnostics``, and
:attr:`GuardedNode.writer_conflicts` names it, so that the controller and the
actuator side refuse to drive the motor while another commander is present.
"""

import time
import traceback

from clutch_actuator import graph
from clutch_actuator.nodes.parameters import ParamSpec
from clutch_actuator_interfaces.msg import SafeState
from rclpy.clock import Clock, ClockType

# Why these settings: the graph's table (clutch_actuator.graph.QOS).
SAFE_STATE_QOS = graph.qos_profile('SAFE_STATE')

SAFE_STATE_TOPIC = graph.topic('safe_state').name

# Topics of the graph that must have exactly one writer.
SINGLE_WRITER_TOPICS = graph.single_writer_topics()

GUARD_SPECS = [
    ParamSpec('handle_exceptions', True, 'catch an exception escaping any callback of this '
              'node: log its traceback at ERROR, count it on /diagnostics and enter the '
              "node's safe state (false: the exception stops the process, for debugging)",
              '-', None, read_only=True),
]

WRITER_CHECK_PERIOD = 0.5   # [s], steady clock


class GuardedNode:
    """
    Mixin for the graph's nodes: callbacks guarded, one safe state, single writers checked.

    Put it first among the bases (``class ControllerNode(GuardedNode, Node)``)
    and declare :data:`GUARD_SPECS` with the node's other parameters, then call
    :meth:`init_guard` with the declared value.
    """

    # Defaults until init_guard runs (rclpy's Node.__init__ already creates services).
    _guard_enabled = True
    _safe_pub = None
    # Nodes that drive nothing (recorder, device emulator) set this False: their
    # safe state is logged and counted but not announced on safe_state.
    ANNOUNCE_SAFE_STATE = True

    def init_guard(self, handle_exceptions=True):
        """
        Set the guard up; call it once the parameters are declared.

        :param handle_exceptions: the declared ``handle_exceptions`` value
        """
        self._guard_enabled = bool(handle_exceptions)
        self._exceptions = {}           # callback -> count
        self._exception_logged_at = {}  # callback -> monotonic time of the last log line
        self.last_exception = ''
        self.safe_state_count = 0
        self.safe_state_reason = ''
        self.writer_conflicts = {}      # topic -> publisher count (> 1)
        self._writer_topics = ()
        if self.ANNOUNCE_SAFE_STATE:
            self._safe_pub = self.create_publisher(SafeState, SAFE_STATE_TOPIC, SAFE_STATE_QOS)

    # --- the guard ----------------------------------------------------------

    def guarded(self, callback, where, fallback=None):
        """
        Wrap ``callback`` in the guard.

        :param callback: the callable
        :param where: name of the callback for the log, e.g. ``subscription joint_states``
        :param fallback: ``callable(*args)`` whose result is returned after an
            exception (None: return None)
        """
        def guarded_callback(*args):
            try:
                return callback(*args)
            except Exception as err:
                if not self._guard_enabled:
                    raise
                self._callback_failed(where, err)
                return fallback(*args) if fallback is not None else None
        guarded_callback.__wrapped__ = callback
        return guarded_callback

    def _callback_failed(self, where, err):
        counts = getattr(self, '_exceptions', None)
        if counts is None:          # before init_guard: nothing to count into yet
            counts = self._exceptions = {}
            self._exception_logged_at = {}
        counts[where] = counts.get(where, 0) + 1
        summary = f'{type(err).__name__}: {err}'
        self.last_exception = f'{where}: {summary}'
        now = time.monotonic()
        last = self._exception_logged_at.get(where)
        if last is None or now - last >= 1.0:
            self._exception_logged_at[where] = now
            detail = ''.join(traceback.format_exception(err)) if last is None else \
                f'({counts[where]} so far)'
            self.get_logger().error(f'exception in {where}: {summary}\n{detail}'.rstrip())
        try:
            self.enter_safe_state(f'INTERNAL: exception in {where}: {summary}')
        except Exception as inner:   # the safe state itself failed: say so, keep running
            self.get_logger().error(f'entering the safe state failed: '
                                    f'{type(inner).__name__}: {inner}')

    def create_subscription(self, msg_type, topic, callback, *args, **kwargs):
        """Create a subscription whose callback runs inside the guard."""
        return super().create_subscription(
            msg_type, topic, self.guarded(callback, f'subscription {topic}'), *args, **kwargs)

    def create_timer(self, timer_period_sec, callback, *args, **kwargs):
        """Create a timer whose callback runs inside the guard."""
        name = getattr(callback, '__name__', 'callback').lstrip('_')
        return super().create_timer(
            timer_period_sec, self.guarded(callback, f'timer {name}'), *args, **kwargs)

    def create_service(self, srv_type, srv_name, callback, *args, **kwargs):
        """Create a service whose callback runs inside the guard (an empty response after)."""
        return super().create_service(
            srv_type, srv_name,
            self.guarded(callback, f'service {srv_name}',
                         fallback=lambda request, response: response),
            *args, **kwargs)

    @property
    def callback_exceptions(self):
        """Exceptions caught by the guard so far, in all callbacks."""
        return sum(getattr(self, '_exceptions', {}).values())

    # --- the safe state -----------------------------------------------------

    def enter_safe_state(self, reason):
        """
        Enter the node's safe state; nodes override this with their action and call it.

        The base counts the entry, logs the reason at ERROR (once per new
        reason) and announces it on ``safe_state`` (unless
        :attr:`ANNOUNCE_SAFE_STATE` is False).

        :param reason: why, e.g. ``INTERNAL: exception in timer tick: ...``
        """
        self.safe_state_count = getattr(self, 'safe_state_count', 0) + 1
        if reason != getattr(self, 'safe_state_reason', ''):
            self.get_logger().error(f'safe state: {reason}')
        self.safe_state_reason = reason
        pub = self._safe_pub
        if pub is not None:
            msg = SafeState(node=self.get_fully_qualified_name(), reason=reason,
                            count=min(self.safe_state_count, 2 ** 32 - 1))
            msg.header.stamp = self.get_clock().now().to_msg()
            pub.publish(msg)

    # --- one writer per topic -----------------------------------------------

    def watch_single_writers(self, topics):
        """
        Check twice a second that each of ``topics`` has at most one publisher.

        :param topics: topic names as this node uses them (relative names are
            resolved in the node's namespace)
        """
        self._writer_topics = tuple(self.resolve_topic_name(t) for t in topics)
        self.create_timer(WRITER_CHECK_PERIOD, self._check_writers,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _check_writers(self):
        conflicts = {}
        for topic in self._writer_topics:
            count = self.count_publishers(topic)
            if count > 1:
                conflicts[topic] = count
        if conflicts != self.writer_conflicts:
            if conflicts:
                self.get_logger().error(
                    'more than one writer on ' + ', '.join(
                        f'{t} ({n} publishers)' for t, n in sorted(conflicts.items())) +
                    ': two graphs share this namespace and domain, another node '
                    'commands the motor, or a writer killed a moment ago is still listed '
                    '(the middleware drops it within its lease, 3 s with '
                    'config/fastdds_udp.xml); refusing to drive it until only one remains')
            else:
                self.get_logger().warning('one writer per topic again: '
                                          + ', '.join(sorted(self.writer_conflicts)))
            self.writer_conflicts = conflicts
            self.on_writer_conflicts()

    def on_writer_conflicts(self):
        """Override to react when :attr:`writer_conflicts` changes (the base does nothing)."""

    def writer_conflict_reason(self):
        """Return why the node refuses to drive (a second writer), or ''."""
        if not self.writer_conflicts:
            return ''
        return 'another writer on ' + ', '.join(
            f'{t} ({n} publishers)' for t, n in sorted(self.writer_conflicts.items()))

    def guard_values(self):
        """Return the guard's figures for /diagnostics, and the level they call for."""
        values = {'callback_exceptions': self.callback_exceptions,
                  'safe_state_entries': getattr(self, 'safe_state_count', 0)}
        if getattr(self, 'last_exception', ''):
            values['last_exception'] = self.last_exception
        if getattr(self, 'safe_state_reason', ''):
            values['safe_state_reason'] = self.safe_state_reason
        problems = []
        if self.callback_exceptions:
            problems.append(f'{self.callback_exceptions} callback exceptions')
        if getattr(self, 'writer_conflicts', None):
            problems.append(self.writer_conflict_reason())
        return values, problems


__all__ = ['GUARD_SPECS', 'GuardedNode', 'SAFE_STATE_QOS', 'SAFE_STATE_TOPIC',
           'SINGLE_WRITER_TOPICS']
