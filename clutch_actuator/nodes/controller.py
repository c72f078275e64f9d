# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
``controller``: the 1 kHz sliding-mode position controller (eqs 28-35) as a node.

Subscribes ``joint_states`` (joint ``motor``) and ``position_target``; publishes
``motor_voltage`` (std_msgs/Float64) and ``controller_state``. The update runs
when a joint_states sample arrives (the 1 kHz sensor clocks the loop, so the
command follows the measurement with the least delay), with the measured period
between updates. A watchdog timer at ``rate`` runs the update without a new
sample once none has come for 1.5 periods (it ticks at half the stale timeout):
the law then outputs 0 V with a reason as soon as the measurement is older
than ``controller.stale_timeout``. Non-finite inputs give 0 V too (STYLE 8).
``controller_state`` goes out with every update in lockstep (the plant waits
for it) and in real time while it has a subscriber; ``motor_voltage`` while it
has one (the plant or the CAN bridge in real time; in lockstep, where both take
the voltage from ``controller_state``, only a recorder).

The reference of a sample comes from the ``position_target`` samples around
its stamp (the newest 16 are kept, sorted by stamp): the supervisor sends one per TCU cycle
(10 ms), a cycle ahead, and the controller fills in the 1 kHz reference with
the quintic Hermite through the two (position, velocity, acceleration)
samples (``core.trajectory.hermite5``), so the reference and its first two
derivatives stay continuous. Targets sent every sample (the free-motion
scenario) are used as they are.

With ``lockstep`` the update runs once per joint_states sample instead, as soon
as a position target stamped at or after that sample has arrived (the
supervisor publishes them a cycle ahead), so the result does not depend on
message arrival order; a repeated sample is answered again with the same output.
"""

from dataclasses import fields
import math
import time

from clutch_actuator import graph
from clutch_actuator.core.controller import (
    bounds_from_params, ControllerGains, SlidingModeController)
from clutch_actuator.core.targets import TargetBook
from clutch_actuator.core.watchdog import watchdog_timing
from clutch_actuator.nodes.cli import node_main
from clutch_actuator.nodes.common import (
    CONTROL_QOS, declare_node_params, DiagnosticsPublisher, model_param_specs,
    model_params_from_values, ParamSpec, set_stamp, stamp_to_ns, stamp_to_sec)
from clutch_actuator.nodes.guard import GUARD_SPECS, GuardedNode
from clutch_actuator.nodes.realtime import apply_realtime, REALTIME_SPECS
from clutch_actuator_interfaces.msg import ControllerState, PositionTarget
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

TOPICS = graph.node_topics('controller')

GAIN_DOC = {
    'k_p': 'K_P of the sliding surface (30)', 'k_i': 'K_I of the sliding surface (30)',
    'k_v': 'K_v of the control law (32)', 'boundary_layer': 'boundary layer Phi of sat, (35)',
    'margin_inertia': 'uncertainty margin of P1_bar (Assumption 3)',
    'margin_viscous': 'uncertainty margin of P2_bar', 'margin_friction':
    'uncertainty margin of P3_bar', 'margin_load': 'uncertainty margin of P4_bar',
    'velocity_filter': 'low-pass time constant on the differenced encoder velocity (0: off)',
    'stale_timeout': 'joint_states older than this give 0 V',
}


def gain_specs():
    """Return the ParamSpecs of the controller gains (ControllerGains, with ranges)."""
    default = ControllerGains()
    specs = []
    for f in fields(ControllerGains):
        lo, hi, unit = ControllerGains.RANGES[f.name]
        specs.append(ParamSpec(f'controller.{f.name}', getattr(default, f.name),
                               GAIN_DOC[f.name], unit, (lo, hi)))
    return specs


NODE_SPECS = [
    ParamSpec('rate', 1000.0, 'control rate', 'Hz', (1.0, 10000.0), read_only=True),
    ParamSpec('lockstep', False, 'update once per joint_states sample (simulated time, '
              'deterministic) instead of on a timer', '-', None, read_only=True),
    ParamSpec('joint', 'motor', 'name of the motor joint in joint_states', '-', None,
              read_only=True),
] + GUARD_SPECS + REALTIME_SPECS


def parameter_specs():
    """Return the ParamSpecs of ``controller``: the model tree, the gains, its settings."""
    return model_param_specs() + gain_specs() + NODE_SPECS


class ControllerNode(GuardedNode, Node):
    """Thin adapter around :class:`SlidingModeController`."""

    def __init__(self, node_name='controller', topics=None, qos=CONTROL_QOS, **kwargs):
        """
        Create the node.

        :param node_name: ROS node name
        :param topics: overrides of the topic names in :data:`TOPICS`
        :param qos: QoS of the control-rate topics
        :param kwargs: passed to ``rclpy.node.Node``
        """
        super().__init__(node_name, **kwargs)
        topics = {**TOPICS, **(topics or {})}
        specs = parameter_specs()
        values = declare_node_params(self, specs, on_change=self._on_change)
        self.init_guard(values['handle_exceptions'])
        self.realtime = apply_realtime(values, self.get_logger())
        self.values = values
        self.ctl = SlidingModeController(model_params_from_values(values), self._gains(values))
        self.joint = values['joint']
        self.lockstep = bool(values['lockstep'])
        self.period = 1.0 / values['rate']
        self.measurement = None     # (stamp s, position, velocity, stamp ns)
        self.targets = TargetBook()     # (stamp s, (p, v, a), motor_off), ascending stamps
        self.sequence = 0
        self.answered = None        # lockstep: stamp of the last answered sample
        self.last_msgs = None
        self._out = (Float64(), ControllerState())   # rewritten by every update
        self.stats = {'updates': 0, 'sample_updates': 0, 'overruns': 0, 'faults': 0,
                      'max_period': 0.0}
        self.last_from_sample = False   # the previous update was clocked by a sample
        self.last_fault = ''
        self.fault_logged_at = -math.inf    # steady time of the last '0 V: ...' warning
        self.last_update = None
        self.shut_down = False      # after on_shutdown: every update outputs 0 V
        self.pub_v = self.create_publisher(Float64, topics['motor_voltage'], qos)
        self.pub_state = self.create_publisher(ControllerState, topics['controller_state'], qos)
        self.create_subscription(JointState, topics['joint_states'], self._on_joints, qos)
        self.create_subscription(PositionTarget, topics['position_target'], self._on_target,
                                 qos)
        if not self.lockstep:
            # The watchdog ticks four times per stale timeout (a 1 kHz timer would cost
            # several % of a core here) and looks two ticks ahead: the 0 V goes out
            # within the timeout even when a tick comes a period late or the 0 V takes
            # that long to arrive (core.watchdog.watchdog_timing).
            self.tick_period, self.tick_lookahead = watchdog_timing(
                self.ctl.gains.stale_timeout, self.period)
            self.timer = self.create_timer(self.tick_period, self._tick)
        # Two controllers (or any other writer) on motor_voltage, two plants on
        # joint_states or two supervisors on position_target: drive 0 V meanwhile.
        self.watch_single_writers([topics[key] for key in
                                   graph.checked_topics('controller', self.lockstep)])
        self.diagnostics = DiagnosticsPublisher(self, f'{self.get_name()}: sliding-mode '
                                                      'controller')
        self.diagnostics.set_callback(self._diagnose)

    @staticmethod
    def _gains(values):
        return ControllerGains(**{f.name: float(values[f'controller.{f.name}'])
                                  for f in fields(ControllerGains)})

    def _on_change(self, changes):
        merged = {**self.values, **changes}
        try:
            gains = self._gains(merged)
        except ValueError as err:
            return str(err)
        self.values = merged
        self.ctl.gains = gains
        self.ctl.bounds = bounds_from_params(self.ctl.params, gains)
        return None

    # --- inputs -------------------------------------------------------------

    def _on_joints(self, msg):
        try:
            i = list(msg.name).index(self.joint)
            position, velocity = msg.position[i], msg.velocity[i]
        except (ValueError, IndexError):
            position = velocity = math.nan
        stamp_ns = stamp_to_ns(msg.header.stamp)
        stamp = stamp_ns / 1e9
        if self.lockstep and self.answered is not None and abs(stamp - self.answered) < 1e-9:
            if self.last_msgs is not None:       # the plant sent the sample again
                for pub, out in zip((self.pub_v, self.pub_state), self.last_msgs):
                    pub.publish(out)
            return
        self.measurement = (stamp, position, velocity, stamp_ns)
        if self.lockstep:
            self._lockstep_update()
        else:
            self._update(*self._clock_now(), self._target_at(stamp), from_sample=True)

    def _on_target(self, msg):
        self.targets.add(stamp_to_sec(msg.header.stamp),
                         (msg.position, msg.velocity, msg.acceleration), msg.motor_off)
        if self.lockstep:
            self._lockstep_update()

    # --- updates ------------------------------------------------------------

    def _lockstep_update(self):
        if self.measurement is None:
            return
        stamp = self.measurement[0]
        if self.answered is not None and abs(stamp - self.answered) < 1e-9:
            return                               # this sample is answered already
        target = self._target_for(stamp)
        if target is None:
            return                               # wait for this sample's target
        self.answered = stamp
        self._update(stamp, self.measurement[3], target, from_sample=True)

    def _target_for(self, stamp):
        """Lockstep: the reference of this sample, once a target at or after it has come."""
        return self.targets.at(stamp) if self.targets.ready_for(stamp, self.period) else None

    def _target_at(self, t):
        """Return the reference at ``t`` as (t, (p, v, a), motor_off), or None without targets."""
        return self.targets.at(t)

    def _clock_now(self):
        """Return the node's clock as (float s, int ns)."""
        ns = self.get_clock().now().nanoseconds
        return ns * 1e-9, ns

    def _tick(self):
        """Watchdog: update without a new sample when none came for 1.5 periods."""
        now, now_ns = self._clock_now()
        if self.last_update is None or now - self.last_update > 1.5 * self.period:
            self._update(now, now_ns, self._target_at(now), lookahead=self.tick_lookahead)

    def _update(self, now, now_ns, target_msg, from_sample=False, lookahead=0.0):
        """
        Run the law at ``now`` [s]; publish stamped ``now_ns`` (lockstep: the sample's).

        :param from_sample: a joint_states sample clocks this update (False: the
            watchdog); only consecutive sample-clocked updates can overrun
        :param lookahead: how far the watchdog looks ahead, passed to the law's stale check
        """
        self.last_update = now
        conflict = self.writer_conflict_reason()
        if self.shut_down:
            out = self.ctl.safe('shutting down', self.period)
        elif conflict:
            out = self.ctl.safe(conflict, self.period)
        elif self.measurement is None:
            out = self.ctl.step(now, math.nan, math.nan, now, None)
        else:
            stamp, position, velocity, _ = self.measurement
            out = self.ctl.cycle(now, position, velocity, stamp, target_msg, self.period,
                                 lookahead)
        self.stats['updates'] += 1
        if from_sample:
            self.stats['sample_updates'] += 1
            if self.last_from_sample and out.period > 1.5 * self.period:
                self.stats['overruns'] += 1
        self.last_from_sample = from_sample
        self.stats['max_period'] = max(self.stats['max_period'], out.period)
        if out.fault:
            self.stats['faults'] += 1
            if out.fault != self.last_fault and not self.shut_down:
                # Throttled here, once a second: rclpy's own throttle resolves the
                # caller's source file first, milliseconds on the control path.
                wall = time.monotonic()
                if wall - self.fault_logged_at >= 1.0:
                    self.fault_logged_at = wall
                    self.get_logger().warning(f'0 V: {out.fault}')
        self.last_fault = out.fault
        self._publish(out, now_ns)

    def _publish(self, out, stamp_ns):
        checked = self.ctl.checked(out)
        if checked is not out:
            out = checked
            self.last_fault = out.fault
        v, state = self._out
        v.data = float(out.voltage)
        if self.pub_v.get_subscription_count():
            # In lockstep the plant (or the CAN bridge) takes the voltage from
            # controller_state; only a recorder listens here then.
            self.pub_v.publish(v)
        if self.lockstep or self.pub_state.get_subscription_count():
            self._publish_state(out, stamp_ns)
        self.last_msgs = (v, state)

    def _publish_state(self, out, stamp_ns):
        # In real time only built when someone listens (recorder, monitor, test);
        # in lockstep it is the plant's answer, so always.
        state = self._out[1]
        set_stamp(state.header.stamp, stamp_ns)
        state.reference = float(out.reference)
        state.position = float(out.position)
        state.error = float(out.error)
        state.sliding_surface = float(out.sliding_surface)
        state.voltage = float(out.voltage)
        state.saturated = bool(out.saturated)
        state.period = float(out.period)
        state.sequence = self.sequence
        self.sequence += 1
        self.pub_state.publish(state)

    def _diagnose(self):
        s = self.stats
        level = DiagnosticsPublisher.OK
        message = 'tracking'
        if self.last_fault:
            level, message = DiagnosticsPublisher.ERROR, f'0 V: {self.last_fault}'
        elif s['overruns']:
            level, message = DiagnosticsPublisher.WARN, f'{s["overruns"]} overruns'
        return level, message, {**s, 'mode': 'lockstep' if self.lockstep else 'timer',
                                **self.realtime.diagnostic_values()}

    def enter_safe_state(self, reason):
        """0 V at once (answering the current sample in lockstep), the law's state reset."""
        super().enter_safe_state(reason)
        self.ctl.reset()
        out = self.ctl.safe(reason, self.period)
        self.last_fault = reason
        if self.lockstep and self.measurement is not None:
            self.answered = self.measurement[0]
            stamp_ns = self.measurement[3]
        else:
            stamp_ns = self._clock_now()[1]
        self._publish(out, stamp_ns)

    def on_shutdown(self):
        """Leave the actuator at 0 V: publish it now, and only 0 V from any later update."""
        self.shut_down = True
        v, state = self._out    # also what a lockstep resend of the last sample repeats
        v.data = 0.0
        state.voltage = 0.0
        self.pub_v.publish(v)
        # The last controller_state says so too: the timers stop before the final
        # flush, so no later update would publish one (a bag would end on the drive).
        set_stamp(state.header.stamp, self._clock_now()[1])
        state.sequence = self.sequence
        self.sequence += 1
        self.pub_state.publish(state)


def main(args=None):
    """Run ``controller`` alone (``ros2 run clutch_actuator controller``)."""
    return node_main('controller', lambda context: ControllerNode(context=context), args)


if __name__ == '__main__':
    raise SystemExit(main())
