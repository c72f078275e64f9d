# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
``plant_sim``: the simulated actuator, clutch and rig behind the sensor topics.

Subscribes ``motor_voltage`` (std_msgs/Float64); publishes ``joint_states``
(joint ``motor``: encoder position, differenced velocity, effort k_t i from the
amplifier's current measurement), ``drivetrain_state`` (joints ``input_shaft``,
``output_shaft``, ``inertia_disk``: speeds, and in effort the torque-sensor
readings; the disk has no torque sensor, effort 0) and ``actuator_state``
(ground truth; only built and published while it has a subscriber, since
nothing in the control loop needs it). Each sample rewrites one message per
topic instead of building new ones. A command older than ``command_timeout``
counts as 0 V, as a real amplifier's command watchdog does.

Time: real time by default (a timer at the sample period). With ``lockstep``
the plant publishes ``/clock`` (while it has a subscriber) and advances one
sample only once the controller has answered the current one. The answer is
the controller's ``controller_state`` stamped with the sample's time
(std_msgs/Float64 on ``motor_voltage`` carries no stamp to match); the voltage
applied is the one it reports, the value the controller also puts on
``motor_voltage`` when that topic has a subscriber.
"""

import math
import time

from clutch_actuator import graph
from clutch_actuator.core.plant import ClutchPlant
from clutch_actuator.nodes.cli import node_main
from clutch_actuator.nodes.common import (
    CONTROL_QOS, declare_node_params, DiagnosticsPublisher, model_param_specs,
    model_params_from_values, ParamSpec, sec_to_ns, set_stamp, stamp_to_ns)
from clutch_actuator.nodes.guard import GUARD_SPECS, GuardedNode
from clutch_actuator.nodes.realtime import apply_realtime, REALTIME_SPECS
from clutch_actuator_interfaces.msg import ActuatorState, ControllerState
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

TOPICS = graph.node_topics('plant_sim')

NODE_SPECS = [
    ParamSpec('lockstep', False, 'publish /clock and advance one sample per controller '
              'answer (deterministic, faster than real time)', '-', None, read_only=True),
    ParamSpec('command_timeout', 0.02, 'a motor_voltage command older than this is '
              'replaced by 0 V (amplifier watchdog)', 's', (1e-4, 10.0)),
    ParamSpec('lockstep_resend_period', 0.05, 'lockstep: wall time after which an '
              'unanswered sample is published again (covers a lost message)', 's',
              (1e-3, 10.0), read_only=True),
    ParamSpec('lockstep_min_subscribers', 0, 'lockstep: stay at the first sample until '
              'joint_states has this many subscribers (so a recorder misses nothing)', '-',
              (0, 100), read_only=True, integer=True),
    ParamSpec('frame_id', '', 'frame_id of the published headers', '-', None, read_only=True),
] + GUARD_SPECS + REALTIME_SPECS


def parameter_specs():
    """Return the ParamSpecs of ``plant_sim``: the model tree and its own settings."""
    return model_param_specs() + NODE_SPECS


class PlantSimNode(GuardedNode, Node):
    """Thin adapter: ``ClutchPlant.step`` driven by a timer or by the controller's answers."""

    def __init__(self, node_name='plant_sim', topics=None, qos=CONTROL_QOS, **kwargs):
        """
        Create the node.

        :param node_name: ROS node name
        :param topics: overrides of the topic names in :data:`TOPICS`
        :param qos: QoS of the control-rate topics
        :param kwargs: passed to ``rclpy.node.Node`` (context, namespace, cli_args, ...)
        """
        super().__init__(node_name, **kwargs)
        topics = {**TOPICS, **(topics or {})}
        specs = parameter_specs()
        values = declare_node_params(self, specs, on_change=self._on_change)
        self.init_guard(values['handle_exceptions'])
        self.realtime = apply_realtime(values, self.get_logger())
        self.params = model_params_from_values(values)
        self.cfg = values
        self.plant = ClutchPlant(self.params)
        self.dt = self.params.sensors.sample_period
        self.dt_ns = sec_to_ns(self.dt)
        self.lockstep = bool(values['lockstep'])
        self.sequence = 0
        self.voltage = 0.0
        self.voltage_time = None
        self.timeouts = 0
        self.refused = 0            # samples at 0 V because a second commander was present
        self.steps = 0
        self._sim_ns = 0
        self._sent_at = None
        self._msgs = self._make_messages(values['frame_id'])

        self.pub_js = self.create_publisher(JointState, topics['joint_states'], qos)
        self.pub_dt = self.create_publisher(JointState, topics['drivetrain_state'], qos)
        self.pub_truth = self.create_publisher(ActuatorState, topics['actuator_state'], qos)
        if self.lockstep:
            self.pub_clock = self.create_publisher(ClockMsg, topics['clock'],
                                                   graph.qos_profile('CLOCK'))
            self.create_subscription(ControllerState, topics['controller_state'],
                                     self._on_answer, qos)
            self.create_timer(values['lockstep_resend_period'], self._resend,
                              clock=Clock(clock_type=ClockType.STEADY_TIME))
            self._publish(self.plant.last)
        else:
            self.create_subscription(Float64, topics['motor_voltage'], self._on_voltage, qos)
            self.create_timer(self.dt, self._tick)
        # A second commander (motor_voltage, or in lockstep controller_state) or a
        # second plant on joint_states: the simulated amplifier applies 0 V meanwhile.
        self.watch_single_writers([topics['joint_states'], topics['motor_voltage']] +
                                  ([topics['controller_state']] if self.lockstep else []))
        self.diagnostics = DiagnosticsPublisher(self, f'{self.get_name()}: plant simulator',
                                                hardware_id='simulated plant')
        self.diagnostics.set_callback(self._diagnose)

    # --- parameters ---------------------------------------------------------

    def _on_change(self, changes):
        if 'model.drivetrain.engine_speed' in changes:
            self.plant.engine_speed_setpoint = float(changes['model.drivetrain.engine_speed'])
        if 'command_timeout' in changes:
            self.cfg['command_timeout'] = float(changes['command_timeout'])
        return None

    # --- inputs -------------------------------------------------------------

    def _now_ns(self):
        return self._sim_ns if self.lockstep else self.get_clock().now().nanoseconds

    def _on_voltage(self, msg):
        self.voltage = msg.data
        self.voltage_time = time.monotonic()

    def _on_answer(self, msg):
        if abs(stamp_to_ns(msg.header.stamp) - self._sim_ns) * 4 > self.dt_ns:
            return          # an answer to an earlier sample (duplicate or late)
        if self.steps == 0 and self.pub_js.get_subscription_count() < \
                self.cfg['lockstep_min_subscribers']:
            return          # not everyone is listening yet: sample 0 is sent again
        v = msg.voltage if math.isfinite(msg.voltage) else 0.0
        self._advance(self._allowed(v))

    # --- stepping -----------------------------------------------------------

    def _tick(self):
        now = time.monotonic()
        fresh = self.voltage_time is not None and \
            now - self.voltage_time <= self.cfg['command_timeout']
        if not fresh and self.voltage_time is not None and self.voltage != 0.0:
            self.timeouts += 1
        self._advance(self._allowed(self.voltage if fresh else 0.0))

    def _allowed(self, voltage):
        """Return ``voltage``, or 0 V while a second commander is present."""
        if self.writer_conflicts:
            self.refused += 1
            return 0.0
        return voltage

    def _advance(self, voltage):
        sample = self.plant.step(voltage, self.dt)
        self.steps += 1
        self._sim_ns = self.steps * self.dt_ns
        self._publish(sample)

    def _resend(self):
        """Lockstep: publish the current sample again if nobody answered it."""
        if self._sent_at is not None and time.monotonic() - self._sent_at >= \
                self.cfg['lockstep_resend_period']:
            self._publish(self.plant.last)

    # --- publishing ---------------------------------------------------------

    @staticmethod
    def _make_messages(frame_id):
        """Build the published messages once; each sample only rewrites their values."""
        js = JointState()
        js.header.frame_id = frame_id
        js.name = ['motor']
        js.position, js.velocity, js.effort = [0.0], [0.0], [0.0]
        dts = JointState()
        dts.header.frame_id = frame_id
        dts.name = ['input_shaft', 'output_shaft', 'inertia_disk']
        dts.velocity, dts.effort = [0.0] * 3, [0.0] * 3
        truth = ActuatorState()
        truth.header.frame_id = frame_id
        return js, dts, truth, ClockMsg()

    TRUTH_FIELDS = ('motor_current', 'motor_position', 'motor_velocity', 'plate_angle',
                    'plate_velocity', 'stroke', 'normal_force', 'link_torque',
                    'clutch_torque', 'slip_speed', 'slip_power', 'dissipated_energy')

    def _publish(self, sample):
        ns = self._now_ns()
        s = sample.sensed
        js, dts, truth, clock = self._msgs
        if self.lockstep and self.pub_clock.get_subscription_count():
            # Only nodes with use_sim_time (and recorders) listen; the graph's nodes
            # take the time from the stamps.
            set_stamp(clock.clock, ns)
            self.pub_clock.publish(clock)
        if self.pub_truth.get_subscription_count():
            # Ground truth is for recording and tests: built only when someone listens.
            tr = sample.truth
            set_stamp(truth.header.stamp, ns)
            for name in self.TRUTH_FIELDS:
                setattr(truth, name, float(getattr(tr, name)))
            truth.phase = int(tr.phase)
            truth.self_energizing = bool(tr.self_energizing)
            truth.sequence = self.sequence
            self.sequence += 1
            self.pub_truth.publish(truth)
        set_stamp(dts.header.stamp, ns)
        v, e = dts.velocity, dts.effort
        v[0], v[1], v[2] = s.input_speed, s.output_speed, s.disk_speed
        e[0], e[1] = s.input_torque, s.output_torque
        self.pub_dt.publish(dts)
        set_stamp(js.header.stamp, ns)
        js.position[0] = s.motor_position
        js.velocity[0] = s.motor_velocity
        js.effort[0] = self.params.motor.torque_constant * s.motor_current
        self.pub_js.publish(js)
        self._sent_at = time.monotonic()

    def _diagnose(self):
        level = DiagnosticsPublisher.OK
        message = 'lockstep' if self.lockstep else 'real time'
        if self.timeouts:
            level, message = DiagnosticsPublisher.WARN, f'{self.timeouts} command timeouts'
        return level, message, {'samples': self.steps, 'sim_time_s': f'{self._sim_ns * 1e-9:.3f}',
                                'voltage_v': f'{self.voltage:.3f}',
                                'command_timeouts': self.timeouts,
                                'refused_samples': self.refused,
                                **self.realtime.diagnostic_values(),
                                'engine_speed_setpoint': self.plant.engine_speed_setpoint}

    def enter_safe_state(self, reason):
        """Apply 0 V until the next command arrives."""
        super().enter_safe_state(reason)
        self.voltage, self.voltage_time = 0.0, None

    def on_shutdown(self):
        """Nothing to make safe: the plant is simulated (its amplifier times out)."""


def main(args=None):
    """Run ``plant_sim`` alone (``ros2 run clutch_actuator plant_sim``)."""
    return node_main('plant_sim', lambda context: PlantSimNode(context=context), args)


if __name__ == '__main__':
    raise SystemExit(main())
