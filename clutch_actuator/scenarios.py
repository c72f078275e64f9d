# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The paper's experiments as named scenarios, run through the node graph.

Each scenario composes the graph (``nodes.bringup.build_graph``) in lockstep
simulated time with a driver node that commands it as a user would
(EngagementCommand on ``engagement_command``, or position targets for the
free-motion test) and collects what the graph publishes. The scenarios are
defined ROS-free in :mod:`clutch_actuator.core.experiments` (``free_motion``,
``launch``, ``reverse``, ``release``), where the closed loop without ROS
(:mod:`clutch_actuator.core.closed_loop`) takes them too; the KPIs come from
:func:`clutch_actuator.core.closed_loop.scenario_metrics` for both.

Over CAN (``backend='can'``) a run recorded into a bag also writes the raw CAN
log of the bridge beside it (``<bag>.blf``), and ``can_replay=LOG`` runs the
scenario against a recorded log instead of the emulator (the bridge on
interface 'replay', :class:`clutch_actuator.can.canlog.ReplayBus`): the
regression test of the graph against a recorded device.
"""

import time

from clutch_actuator.core.closed_loop import scenario_metrics
from clutch_actuator.core.experiments import (  # noqa: F401 (the graph's names for them)
    free_motion_target, Scenario, SCENARIOS)
from clutch_actuator.nodes.bringup import bag_can_log_overrides, build_graph, DEFAULT_NAMESPACE
from clutch_actuator.nodes.common import (
    COMMAND_QOS, CONTROL_QOS, make_executor, MONITOR_QOS, sec_to_stamp, spin_until_complete,
    stamp_to_sec, STATUS_QOS)
from clutch_actuator_interfaces.msg import (
    ControllerState, EngagementCommand, EngagementStatus, PositionTarget)
import numpy as np
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.task import Future
from sensor_msgs.msg import JointState


class ScenarioDriver(Node):
    """Commands the graph like a user and keeps every sample it publishes."""

    def __init__(self, scenario, namespace=DEFAULT_NAMESPACE, **kwargs):
        """
        Create the driver.

        :param scenario: :class:`Scenario`
        :param namespace: namespace of the graph
        :param kwargs: passed to ``rclpy.node.Node``
        """
        super().__init__('scenario_driver', namespace=namespace, **kwargs)
        self.scenario = scenario
        self.joints, self.drive, self.ctl = {}, {}, {}
        self.statuses = []
        self.last_stamp = self.last_drive = self.last_ctl = -1.0
        self.cmd_pub = self.create_publisher(EngagementCommand, 'engagement_command',
                                             COMMAND_QOS)
        self.target_pub = None
        if scenario.target is not None:
            self.target_pub = self.create_publisher(PositionTarget, 'position_target',
                                                    CONTROL_QOS)
        depth = MONITOR_QOS
        self.create_subscription(JointState, 'joint_states', self._on_joints, depth)
        self.create_subscription(JointState, 'drivetrain_state', self._on_drive, depth)
        self.create_subscription(ControllerState, 'controller_state', self._on_ctl, depth)
        self.create_subscription(EngagementStatus, 'engagement_status', self._on_status,
                                 STATUS_QOS)
        self.dt = 1e-3
        self.sequence = 0
        self.commands_sent = False
        self.finished = Future()    # done once a sample at or after the scenario's end arrived
        self.matched = Future()     # done once the graph subscribes to the driver's topics
        self._match_timer = self.create_timer(0.01, self._check_matched,
                                              clock=Clock(clock_type=ClockType.STEADY_TIME))

    def send_commands(self):
        """Publish the scenario's commands, each stamped with the time it must act."""
        for t, code, torque, engage_time in self.scenario.commands:
            msg = EngagementCommand()
            msg.header.stamp = sec_to_stamp(t)
            msg.command, msg.target_torque, msg.engage_time = code, float(torque), \
                float(engage_time)
            self.cmd_pub.publish(msg)
        self.commands_sent = True

    def ready(self):
        """Return True once the graph's subscriptions to the driver's topics are matched."""
        if self.scenario.commands and self.cmd_pub.get_subscription_count() == 0:
            return False
        return self.target_pub is None or self.target_pub.get_subscription_count() > 0

    def _check_matched(self):
        if self.ready():
            self._match_timer.cancel()
            self.matched.set_result(True)

    def _on_joints(self, msg):
        t = stamp_to_sec(msg.header.stamp)
        self.joints[t] = (msg.position[0], msg.velocity[0], msg.effort[0])
        self.last_stamp = max(self.last_stamp, t)
        self._check_finished()
        if self.target_pub is not None:
            for when in ((t, t + self.dt) if self.sequence == 0 else (t + self.dt,)):
                p, v, a = self.scenario.target(when)
                target = PositionTarget()
                target.header.stamp = sec_to_stamp(when)
                target.position, target.velocity, target.acceleration = p, v, a
                target.sequence = self.sequence
                self.sequence += 1
                self.target_pub.publish(target)

    def _on_drive(self, msg):
        t = stamp_to_sec(msg.header.stamp)
        self.drive[t] = (tuple(msg.velocity), tuple(msg.effort))
        self.last_drive = max(self.last_drive, t)
        self._check_finished()

    def _on_ctl(self, msg):
        t = stamp_to_sec(msg.header.stamp)
        self.ctl[t] = (msg.voltage, msg.error, msg.saturated, msg.reference)
        self.last_ctl = max(self.last_ctl, t)
        self._check_finished()

    def _check_finished(self):
        # Done once the sample at the scenario's end came on all three topics, so the
        # series ends there whatever order the executor took the callbacks in.
        end = self.scenario.duration - 1e-9
        if min(self.last_stamp, self.last_drive, self.last_ctl) >= end and \
                not self.finished.done():
            self.finished.set_result(True)

    def _on_status(self, msg):
        self.statuses.append((stamp_to_sec(msg.header.stamp), msg.state, msg.kiss_point_detected,
                              msg.detail))

    def series(self):
        """Return the collected samples as numpy arrays on the common time base."""
        end = self.scenario.duration + 1e-9
        times = sorted(t for t in set(self.joints) & set(self.drive) & set(self.ctl)
                       if t <= end)
        out = {'t': np.array(times)}
        out['position'] = np.array([self.joints[t][0] for t in times])
        out['input_speed'] = np.array([self.drive[t][0][0] for t in times])
        out['output_speed'] = np.array([self.drive[t][0][1] for t in times])
        out['input_torque'] = np.array([self.drive[t][1][0] for t in times])
        out['output_torque'] = np.array([self.drive[t][1][1] for t in times])
        out['voltage'] = np.array([self.ctl[t][0] for t in times])
        out['error'] = np.array([self.ctl[t][1] for t in times])
        out['saturated'] = np.array([self.ctl[t][2] for t in times])
        out['reference'] = np.array([self.ctl[t][3] for t in times])
        out['effort'] = np.array([self.joints[t][2] for t in times])
        out['slip'] = out['input_speed'] - out['output_speed']
        return out


LOCKSTEP_CAN_POLL_PERIOD = 1e-4
"""``can.poll_period`` [s] of ``can_bridge`` and ``amplifier_emulator`` in a lockstep run.

Each lockstep sample over CAN waits for a receive poll of each node (the
emulator's for the command frame, the bridge's for the device's frames): at
the default 0.5 ms the polls alone would hold the run below 2x real time. At
the parameter's lower end the wait is short; the timers cannot fire more than
once per turn of the executor's queue, so a sample costs two polls of each
node (one finds nothing, about 20 us each here) whatever the period.
"""


REPLAY_IDLE_CHECKS = 3
"""A replay ends the run once its log was finished at this many checks in a row (0.1 s apart)."""


def run_scenario(scenario, params_file=None, wall_timeout=600.0, domain_id=None, bag=None,
                 backend='sim', can_replay=None):
    """
    Run one scenario in its own context; return (KPI dict, series dict, statuses).

    Over CAN the KPI dict also has ``can_log`` (the raw CAN log written, or
    None) and, with ``can_replay``, ``can_replay`` (the replay's counts,
    :meth:`clutch_actuator.can.canlog.ReplayBus.summary`: ``mismatches`` are
    the command frames that differ from the recorded ones).

    :param scenario: :class:`Scenario` or its name (``overrides`` may hold a
        ``can_bridge`` block, applied last)
    :param params_file: ROS params file (None: the packaged config)
    :param wall_timeout: give up after this many wall seconds
    :param domain_id: ROS domain of the run (None: ROS_DOMAIN_ID)
    :param bag: if given, record the run into this bag folder (rosbag2, MCAP);
        over CAN the bridge's raw log goes beside it, ``<bag>.blf``, unless
        the params file or the scenario set ``can.log_file``
    :param backend: 'sim' (``plant_sim``) or 'can' (``can_bridge`` and
        ``amplifier_emulator`` on a virtual CAN bus of the run's own)
    :param can_replay: with backend 'can': a raw CAN log of an earlier lockstep
        run, played to the bridge instead of the emulator (the run also ends
        when the log is finished)
    """
    from clutch_actuator.core.config import default_config_path, params_file_entries
    scenario = SCENARIOS[scenario] if isinstance(scenario, str) else scenario
    if can_replay is not None and backend != 'can':
        raise ValueError(f"can_replay needs backend 'can', not {backend!r}")
    params_file = str(params_file or default_config_path())
    context = Context()
    rclpy.init(args=['--ros-args', '--params-file', params_file], context=context,
               domain_id=domain_id)
    overrides = {'plant_sim': [], 'controller': [], 'supervisor': []}
    for node in overrides:
        overrides[node].append(Parameter('lockstep', value=True))
        for name, value in scenario.overrides.get(node, {}).items():
            overrides[node].append(Parameter(name, value=value))
    # joint_states subscribers before the plant may start: controller, driver,
    # supervisor (unless replaced by the driver's targets), recorder.
    listeners = 2 + (scenario.target is None) + (bag is not None)
    overrides['plant_sim'].append(Parameter('lockstep_min_subscribers', value=listeners))
    if backend == 'can':
        import uuid
        channel = Parameter('can.channel', value=f'scenario-{uuid.uuid4().hex}')
        virtual = Parameter('can.interface', value='virtual')
        poll = Parameter('can.poll_period', value=LOCKSTEP_CAN_POLL_PERIOD)
        overrides['amplifier_emulator'] = [p for p in overrides.pop('plant_sim')
                                           if p.name != 'lockstep_min_subscribers'] + \
            [channel, virtual, poll]
        if can_replay is not None:      # no emulator: the bridge alone, on the log
            channel = Parameter('can.channel', value=str(can_replay))
            virtual = Parameter('can.interface', value='replay')
        overrides['can_bridge'] = [Parameter('lockstep', value=True), channel, virtual, poll,
                                   Parameter('lockstep_min_subscribers', value=listeners)]
        if bag is not None:
            overrides['can_bridge'] += bag_can_log_overrides(
                bag, params_file_entries(params_file)).get('can_bridge', [])
        overrides['can_bridge'] += [Parameter(name, value=value) for name, value in
                                    scenario.overrides.get('can_bridge', {}).items()]
    nodes, executor = [], None
    actuator_bus = None
    try:
        nodes = build_graph(context, parameter_overrides=overrides,
                            with_supervisor=scenario.target is None, backend=backend)
        driver = ScenarioDriver(scenario, context=context)
        nodes.append(driver)
        if bag is not None:
            from clutch_actuator.nodes.recorder import RecorderNode
            nodes.append(RecorderNode(str(bag), context=context, params_file=params_file,
                                      run_info={'scenario': scenario.name},
                                      parameter_overrides=[Parameter(
                                          'use_sim_time', value=can_replay is None)]))
        executor = make_executor(context)
        for node in nodes:
            executor.add_node(node)
        if can_replay is not None:
            _end_with_the_log(driver, nodes[0])
        deadline = time.monotonic() + wall_timeout
        started = time.monotonic()
        spin_until_complete(executor, context, driver.matched, timeout_sec=wall_timeout)
        driver.send_commands()
        spin_until_complete(executor, context, driver.finished,
                            timeout_sec=max(0.0, deadline - time.monotonic()))
        wall = time.monotonic() - started
        actuator_bus = getattr(nodes[0].backend, 'bus', None)
        series = driver.series()
        statuses = list(driver.statuses)
    finally:
        if executor is not None:
            executor.shutdown()
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=context)
    metrics = scenario_metrics(series, statuses, scenario.settle_time,
                               nodes[0].params.motor.torque_constant)
    metrics['samples'] = int(series['t'].size)
    metrics['wall_time_s'] = wall
    metrics['real_time_factor'] = scenario.duration / wall if wall > 0 else None
    if backend == 'can':
        # Read after the nodes are destroyed: the bridge's last frame (0 V,
        # disabled) is in the log and compared with the recorded one.
        from clutch_actuator.can.canlog import LoggingBus, replay_of
        logged = actuator_bus if isinstance(actuator_bus, LoggingBus) else None
        metrics['can_log'] = str(logged.path) if logged is not None else None
        replay = replay_of(actuator_bus)
        if replay is not None:
            metrics['can_replay'] = replay.summary()
    return metrics, series, statuses


def _end_with_the_log(driver, bridge):
    """Finish the driver once the bridge's replayed log has nothing more to give."""
    from clutch_actuator.can.canlog import replay_of
    idle = [0]

    def check():
        replay = replay_of(getattr(bridge.backend, 'bus', None))
        idle[0] = idle[0] + 1 if replay is not None and replay.finished else 0
        if idle[0] >= REPLAY_IDLE_CHECKS and not driver.finished.done():
            driver.finished.set_result(True)
    driver.create_timer(0.1, check, clock=Clock(clock_type=ClockType.STEADY_TIME))
