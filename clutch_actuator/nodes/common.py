# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
What the thin rclpy node adapters share.

* QoS profiles for the graph's topics (:data:`CONTROL_QOS`, :data:`STATUS_QOS`,
  :data:`COMMAND_QOS`, :data:`DIAGNOSTICS_QOS`) and for subscribers that keep
  every control-rate sample (:data:`MONITOR_QOS`), built from the graph's table
  (:mod:`clutch_actuator.graph`).
* Parameters (:mod:`clutch_actuator.nodes.parameters`, re-exported here):
  :class:`ParamSpec`, :func:`declare_params`, :func:`declare_node_params`,
  :func:`model_param_specs`, :func:`model_params_from_values`,
  :func:`unknown_parameter_overrides`.
* ``diagnostic_msgs`` on ``/diagnostics`` from a wall-clock timer
  (:class:`DiagnosticsPublisher`).
* The Jazzy ``main`` loop for one or several nodes in one process
  (:func:`run_nodes`, :func:`make_executor`, :func:`spin_until_complete`),
  stopped by SIGINT or SIGTERM with a bounded shutdown (:class:`StopSignals`,
  :func:`stop_future_on_signals`, :func:`shutdown_timeout`, re-exported from
  :mod:`clutch_actuator.nodes.shutdown`), rclpy initialised with the params
  files checked (:func:`init_rclpy`, from :mod:`clutch_actuator.nodes.rclinit`).
* ``builtin_interfaces/Time`` to and from float seconds (:func:`stamp_to_sec`,
  :func:`sec_to_stamp`) and integer nanoseconds (:func:`stamp_to_ns`,
  :func:`set_stamp`, :func:`sec_to_ns`), total for received values; the
  checked :func:`sec_to_ns_checked` for configuration
  (:mod:`clutch_actuator.core.timebase`).
"""

import gc
import math
import os
import sys
import threading

from builtin_interfaces.msg import Time
from clutch_actuator.core.errors import ClutchActuatorError, ConfigError
from clutch_actuator.core.timebase import (  # noqa: F401 (re-exported)
    ns_to_pair, pair_to_ns, pair_to_sec, sec_to_ns, sec_to_ns_checked)
from clutch_actuator.graph import qos_profile, topic
from clutch_actuator.nodes.parameters import (  # noqa: F401 (re-exported)
    declare_node_params, declare_params, model_param_specs, model_params_from_values,
    ParamSpec, unknown_parameter_overrides)
from clutch_actuator.nodes.rclinit import init_rclpy  # noqa: F401 (re-exported)
from clutch_actuator.nodes.shutdown import (  # noqa: F401 (re-exported)
    DEFAULT_SHUTDOWN_TIMEOUT, EXIT_SHUTDOWN_TIMEOUT, shutdown_timeout, SHUTDOWN_TIMEOUT_ENV,
    stop_future_on_signals, StopSignals)
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future


# -- QoS ----------------------------------------------------------------------

# The profiles, what each is for and which topic uses which, are the graph's
# table (clutch_actuator.graph); these are its rclpy objects, under their old names.
CONTROL_QOS = qos_profile('CONTROL')
MONITOR_QOS = qos_profile('MONITOR')
STATUS_QOS = qos_profile('STATUS')
COMMAND_QOS = qos_profile('COMMAND')
DIAGNOSTICS_QOS = qos_profile('DIAGNOSTICS')

# -- Diagnostics --------------------------------------------------------------

OK = DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN
ERROR = DiagnosticStatus.ERROR
STALE = DiagnosticStatus.STALE


def _level(level):
    if isinstance(level, (bytes, bytearray)) and len(level) == 1:
        return bytes(level)
    if isinstance(level, int) and 0 <= level <= 3:
        return bytes([level])
    raise ValueError(f'diagnostic level {level!r}: expected OK, WARN, ERROR or STALE')


class DiagnosticsPublisher:
    """
    Publish one DiagnosticStatus of a node on ``/diagnostics`` at a steady period.

    The timer runs on the steady (wall) clock, so diagnostics keep coming when
    ``use_sim_time`` is on and ``/clock`` stops. The status comes from a
    callback the node registers, ``callback() -> (level, message, dict)``;
    values are converted with ``str()``. A callback that raises is reported as
    ERROR with the exception, rather than stopping the node.
    """

    OK, WARN, ERROR, STALE = OK, WARN, ERROR, STALE

    def __init__(self, node, name, hardware_id='', period=1.0, callback=None):
        """
        Create the publisher and its timer.

        :param node: the rclpy node
        :param name: DiagnosticStatus name, e.g. ``clutch_supervisor: engagement``
        :param hardware_id: DiagnosticStatus hardware_id
        :param period: publishing period [s]
        :param callback: status callback; may also be set later with :meth:`set_callback`
        """
        if not (math.isfinite(period) and period > 0.0):
            raise ValueError(f'diagnostics period {period!r}: expected a positive number of s')
        self._node = node
        self.name = name
        self.hardware_id = hardware_id
        self.period = float(period)
        self._callback = callback
        self._publisher = node.create_publisher(DiagnosticArray, topic('diagnostics').name,
                                                DIAGNOSTICS_QOS)
        self._timer = node.create_timer(self.period, self.publish,
                                        clock=Clock(clock_type=ClockType.STEADY_TIME))

    def set_callback(self, callback):
        """
        Register the status callback.

        :param callback: ``callback() -> (level, message, dict of key -> value)``
        """
        self._callback = callback

    def status(self):
        """Build the DiagnosticStatus from the callback (STALE when none is registered)."""
        status = DiagnosticStatus(name=self.name, hardware_id=self.hardware_id)
        if self._callback is None:
            status.level, status.message = STALE, 'no status callback registered'
            return status
        try:
            level, message, values = self._callback()
            level = _level(level)
            guard_values = getattr(self._node, 'guard_values', None)
            if guard_values is not None:
                # The callback guard's figures (nodes/guard.py) in every node's status.
                extra, problems = guard_values()
                values = {**values, **extra}
                if problems:
                    level = max(level, ERROR)
                    message = '; '.join(problems + [str(message)])
            status.level = level
            status.message = str(message)
            status.values = [KeyValue(key=str(k), value=str(v)) for k, v in values.items()]
        except Exception as err:  # a broken callback must not stop the node
            status.level, status.message, status.values = ERROR, (
                f'diagnostics callback failed: {type(err).__name__}: {err}'), []
        return status

    def publish(self):
        """Publish the status now (the timer calls this every period)."""
        array = DiagnosticArray(status=[self.status()])
        array.header.stamp = self._node.get_clock().now().to_msg()
        self._publisher.publish(array)

    def destroy(self):
        """Destroy the timer and the publisher."""
        self._node.destroy_timer(self._timer)
        self._node.destroy_publisher(self._publisher)


# -- main ---------------------------------------------------------------------

def make_executor(context):
    """
    Return the executor for ``context``: EventsExecutor if importable, else single-threaded.

    Drive it with :func:`spin_until_complete` (or ``spin_once(timeout_sec=...)``
    in a loop): ``spin()`` of the EventsExecutor in these rclpy wheels hangs,
    and so does ``spin_until_future_complete`` without a timeout.

    :param context: an initialised rclpy Context
    """
    try:
        from rclpy.experimental import EventsExecutor
    except ImportError:
        return SingleThreadedExecutor(context=context)
    return EventsExecutor(context=context)


def spin_until_complete(executor, context, future, timeout_sec=None, idle_period=0.05):
    """
    Spin ``executor`` until ``future`` is done, ``timeout_sec`` has passed or the context ends.

    One ``spin_until_future_complete`` call dispatches event after event in the
    EventsExecutor's C++ loop, without a return to Python per event: about
    15 % fewer CPU cycles per callback than looping on ``spin_once``
    (``bench/bench_middleware.py`` measures both). Its own timeout is only
    looked at while no event is queued, so under continuous load (lockstep)
    the deadline comes from a timer thread that completes the wake-up future,
    which the executor notices between two events. A signal that completes
    ``future`` (:func:`stop_future_on_signals`) stops the spinning the same way.

    :param executor: executor from :func:`make_executor` with the nodes added
    :param context: its rclpy Context
    :param future: an ``rclpy.task.Future`` that some callback (or signal
        handler) completes when the caller's condition holds
    :param timeout_sec: give up after this many seconds (None: no limit)
    :param idle_period: longest wait while idle [s]; also how soon a Python
        signal handler runs when nothing else happens
    :return: True if ``future`` is done
    """
    expired = threading.Event()
    current = [None]        # the Future of the spin_until_future_complete call under way

    def wake(_=None):
        inner = current[0]
        if inner is not None:
            inner.set_result(True)

    def expire():
        expired.set()
        wake()

    future.add_done_callback(wake)
    timer = None
    if timeout_sec is not None:
        timer = threading.Timer(max(0.0, timeout_sec), expire)
        timer.daemon = True
        timer.start()
    try:
        while context.ok():
            # A fresh Future per call: the executor adds a done callback to it each
            # time, which must not pile up on one Future over a long run.
            current[0] = Future()
            # Checked after publishing the new Future: a wake-up that came just
            # before found the old one, but its flag is already set.
            if future.done() or expired.is_set():
                break
            try:
                executor.spin_until_future_complete(current[0], timeout_sec=idle_period)
            except ExternalShutdownException:
                break
    finally:
        current[0] = None
        if timer is not None:
            timer.cancel()
    return future.done()


def _cancel_timers(nodes):
    for node in nodes:
        for timer in list(node.timers):
            try:
                timer.cancel()
            except Exception:   # a timer destroyed meanwhile: nothing to stop
                pass


def _flush(executor, context, duration):
    spin_until_complete(executor, context, Future(), timeout_sec=duration, idle_period=0.01)


def _call_hooks(nodes, name, prog):
    for node in nodes:
        hook = getattr(node, name, None)
        if callable(hook):
            try:
                hook()
            except Exception as err:  # the other nodes still get theirs
                print(f'{prog}: error: {node.get_name()}.{name}: {type(err).__name__}: {err}',
                      file=sys.stderr)


class _Shutdown:
    """Where the way out of :func:`run_nodes` is, for the forced exit's message and 0 V."""

    def __init__(self, nodes, prog):
        self.nodes = nodes          # callable returning the list of nodes
        self.prog = prog
        self.step = 'spinning'
        self.hooks = 'not run'
        self._lock = threading.Lock()

    def claim_hooks(self):
        """Return True once: the caller runs the on_shutdown hooks."""
        with self._lock:
            if self.hooks != 'not run':
                return False
            self.hooks = 'running'
            return True

    def run_hooks(self):
        _call_hooks(self.nodes(), 'on_shutdown', self.prog)
        self.hooks = 'done'

    def before_exit(self):
        """Run the on_shutdown hooks (0 V) before a forced exit if the main thread never did."""
        if self.claim_hooks():
            thread = threading.Thread(target=self.run_hooks, daemon=True)
            thread.start()
            thread.join(timeout=0.5)
            if self.hooks != 'done':
                self.hooks = 'started by the forced exit, not finished in 0.5 s'
            else:
                self.hooks = 'run by the forced exit'

    def status(self):
        return f'stuck in: {self.step}; on_shutdown: {self.hooks}'


def freeze_start_up_heap():
    """
    Move every object alive now out of the garbage collector's way (``gc.freeze``).

    What a node process builds at its start (rclpy, numpy, cantools, the
    nodes) lives as long as the process; a full collection scans all of it:
    35-45 ms in ``amplifier_emulator``, more in ``bringup``, one stall of the
    control loop each time. Frozen after one last collection, a full
    collection scans only what came since. :func:`run_nodes` calls it once the
    nodes are built.
    """
    gc.collect()
    gc.freeze()


def run_nodes(build, args=None, spin_period=0.05, prog=None, shutdown_timeout_s=None):
    """
    Run one or several nodes in one process until SIGINT, SIGTERM or shutdown.

    The Jazzy main pattern: ``rclpy.init`` without rclpy's signal handlers;
    :class:`StopSignals` for SIGINT and SIGTERM, which only complete a stop
    future; ``build(context)``; the start-up heap frozen
    (:func:`freeze_start_up_heap`); the executor from :func:`make_executor` driven by
    :func:`spin_until_complete` until a signal completes the stop future. On
    the way out, while the context is still valid, ``node.on_shutdown()`` of
    every node that has one (to publish 0 V or a safe state) comes first,
    before anything that can hang; then about 50 ms of spinning so those
    messages go out and are delivered, ``node.on_flushed()`` of every node that
    has one (a recorder closes its bag there, with the final messages in it),
    then the nodes are destroyed and the context shut down.

    That way out is bounded: a second SIGINT or SIGTERM, or the shutdown
    deadline (``shutdown_timeout_s``, from the first signal, or from the start
    of the way out when it began otherwise), ends the process at once with one
    line on stderr and a non-zero code (128 + the signal's number, or
    :data:`EXIT_SHUTDOWN_TIMEOUT`), after running the on_shutdown hooks if
    they had not been started (see :class:`StopSignals`).

    :param build: ``callable(context) -> node or list of nodes``; it may raise
        ClutchActuatorError, ValueError or an rclpy ParameterException for bad
        parameters, which is printed as one line ``<prog>: error: <message>``,
        as is a missing or malformed params file (:func:`init_rclpy`)
    :param args: command line for ``rclpy.init`` (None: ``sys.argv``)
    :param spin_period: longest idle wait of the executor [s]; also how soon a
        signal is noticed
    :param prog: program name for error messages (default: ``sys.argv[0]``'s name)
    :param shutdown_timeout_s: shutdown deadline [s] (None:
        ``$CLUTCH_ACTUATOR_SHUTDOWN_TIMEOUT``, else :data:`DEFAULT_SHUTDOWN_TIMEOUT`)
    :return: exit code: 0 after a normal stop, 2 when a params file, a ROS argument
        or ``build`` refused the parameters, or the shutdown timeout is not a
        positive number
    """
    prog = prog or os.path.basename(sys.argv[0] or '') or 'clutch_actuator'
    try:
        deadline = shutdown_timeout(shutdown_timeout_s)
    except ValueError as err:
        print(f'{prog}: error: {err}', file=sys.stderr)
        return 2
    try:
        context = init_rclpy(args, signal_handler_options=SignalHandlerOptions.NO)
    except ConfigError as err:
        print(f'{prog}: error: {err}', file=sys.stderr)
        return 2
    way_out = _Shutdown(lambda: nodes, prog)
    signals = StopSignals(deadline=deadline, force_on_repeat=True, prog=prog,
                          before_exit=way_out.before_exit, status=way_out.status).install()
    stopped = signals.future
    nodes, executor = [], None
    try:
        try:
            built = build(context)
        except (ClutchActuatorError, ValueError, ParameterException) as err:
            message = ' '.join(str(err).split())
            print(f'{prog}: error: {message}', file=sys.stderr)
            return 2
        nodes = list(built) if isinstance(built, (list, tuple)) else [built]
        executor = make_executor(context)
        for node in nodes:
            executor.add_node(node)
        freeze_start_up_heap()
        while not stopped.done() and context.ok():
            spin_until_complete(executor, context, stopped, idle_period=spin_period)
        return 0
    finally:
        try:
            signals.arm()
            if context.ok():
                way_out.step = 'on_shutdown'
                if way_out.claim_hooks():
                    way_out.run_hooks()
                way_out.step = 'flushing the last messages'
                if executor is not None:
                    # The nodes' timers stop first: under load a 1 kHz timer's backlog
                    # kept the flush (and the process) busy past the shutdown deadline.
                    _cancel_timers(nodes)
                    _flush(executor, context, 0.05)
                way_out.step = 'on_flushed'
                _call_hooks(nodes, 'on_flushed', prog)
            way_out.step = 'destroying the nodes'
            for node in nodes:
                if executor is not None:
                    executor.remove_node(node)
                node.destroy_node()
            way_out.step = 'executor shutdown'
            if executor is not None:
                executor.shutdown()
        finally:
            way_out.step = 'rclpy shutdown'
            if context is rclpy.get_default_context():
                # rclpy replaces a default context shut down this way, so the process
                # can run nodes again (a shut-down context cannot be initialised twice).
                rclpy.try_shutdown()
            else:
                rclpy.try_shutdown(context=context)
            signals.close()


# -- Time stamps --------------------------------------------------------------
# The arithmetic is ROS-free in clutch_actuator.core.timebase (total, saturating
# conversions for received values; sec_to_ns_checked for configuration); these
# adapt it to builtin_interfaces/Time messages.


def stamp_to_sec(stamp):
    """
    Return a ``builtin_interfaces/Time`` (or Duration) as float seconds.

    Computed from the integer nanoseconds, so the result is the float nearest
    to the exact time; total (finite for every stamp a message can hold).

    :param stamp: message with ``sec`` and ``nanosec``
    """
    return pair_to_sec(stamp.sec, stamp.nanosec)


def stamp_to_ns(stamp):
    """
    Return a ``builtin_interfaces/Time`` as integer nanoseconds, exactly.

    :param stamp: message with ``sec`` and ``nanosec``
    """
    return pair_to_ns(stamp.sec, stamp.nanosec)


def set_stamp(stamp, ns):
    """
    Write integer nanoseconds into an existing ``builtin_interfaces/Time``.

    The control-rate publishers keep one message each and only rewrite its
    fields, which costs a fraction of building a new Header and Time per sample.
    A time outside the int32 seconds range is saturated to the nearest end.

    :param stamp: the Time to overwrite (e.g. ``msg.header.stamp``)
    :param ns: time [ns], an int
    """
    stamp.sec, stamp.nanosec = ns_to_pair(ns)


def sec_to_stamp(t):
    """
    Return float seconds as a ``builtin_interfaces/Time``, rounded to the nearest nanosecond.

    The rounding is done on the exact binary value of ``t`` (no float product),
    so ``stamp_to_sec(sec_to_stamp(t))`` is within half a nanosecond of ``t``.
    Total: beyond the int32 seconds range the nearest end, NaN the zero stamp
    (:func:`clutch_actuator.core.timebase.sec_to_ns`).

    :param t: time [s]; negative times give a negative ``sec`` and a
        ``nanosec`` in [0, 1e9)
    """
    sec, nanosec = ns_to_pair(sec_to_ns(t))
    return Time(sec=sec, nanosec=nanosec)


__all__ = ['COMMAND_QOS', 'CONTROL_QOS', 'DEFAULT_SHUTDOWN_TIMEOUT', 'DIAGNOSTICS_QOS',
           'DiagnosticsPublisher', 'ERROR', 'EXIT_SHUTDOWN_TIMEOUT', 'init_rclpy', 'MONITOR_QOS',
           'OK', 'ParamSpec', 'SHUTDOWN_TIMEOUT_ENV', 'STALE', 'STATUS_QOS', 'StopSignals',
           'WARN', 'declare_params', 'make_executor', 'model_param_specs',
           'model_params_from_values', 'run_nodes', 'sec_to_ns', 'sec_to_ns_checked',
           'sec_to_stamp', 'set_stamp', 'shutdown_timeout', 'spin_until_complete',
           'stamp_to_ns', 'stamp_to_sec', 'stop_future_on_signals',
           'unknown_parameter_overrides']
