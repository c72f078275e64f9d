# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
``identification``: one open-loop identification program against the actuator, under safety limits.

``ros2 run clutch_actuator identification [--setup actuator|motor] [--seed N]
[--duration S] [--bag DIR] [--backend sim|can] [--can-transport ...] --ros-args
--params-file config/clutch_actuator.yaml [--params-file rig.yaml]`` composes
the actuator side of the graph (``bringup.actuator_nodes``: ``plant_sim``, or
``can_bridge`` on the rig's CAN with ``amplifier_emulator`` beside it only on a
virtual bus), the node ``identification_driver`` and the ``recorder``, in one
process. The driver plays the excitation program open loop in real time (the
actuator program of :func:`~clutch_actuator.identification.excitation.identification_sequence`
or the motor-alone one of
:func:`~clutch_actuator.identification.excitation.motor_bench_sequence`), one
voltage per ``joint_states`` sample, and checks every sample against the
safety limits (:mod:`clutch_actuator.identification.safety`): the motor
position window, the motor current, non-finite readings, and a stale or
missing sample. A limit crossed gives 0 V at once and stops the program; the
reason (which limit, the value, the limit, the time) is printed, written into
the bag's ``run_info.yaml`` and the run exits with code 1. The bag holds what
``identify`` reads; the last lines print where it is and the next command.

``--check S`` plays no program: 0 V for S seconds with the amplifier enabled
and the limits applied, then it prints the encoder reading, whether it lies in
the window, and the actuator's last ``/diagnostics`` from the bag (frame
rates, drops, faults): the first checks on a rig before anything moves.

No controller and no supervisor run: nothing else may command the motor. A
second writer on ``motor_voltage``, ``controller_state`` or ``joint_states``
(a ``bringup`` left running in the same namespace and domain) stops the run.
``-p lockstep:=true`` runs the same in simulated time, for dry runs against
``plant_sim`` or the emulator (on a virtual bus of the run's own unless
``--can-transport socketcand``).

The node (:class:`ExcitationDriver`) stands where the controller stands: it
answers every ``joint_states`` sample with the voltage of its program for that
sample, as a ``controller_state`` stamped with the sample's time (the answer a
lockstep actuator waits for, and the voltage ``identify`` reads) and on
``motor_voltage`` (what the actuator applies in real time). Sample k of the
program plays ``excitation.voltage(k * dt)``: in lockstep k is the sample's
stamp over the sample period; in real time the samples are counted from the
first one after the actuator and the recorder are listening (the stamps are
receive times and jitter; the actuator's samples are dt apart).
"""

import math
import sys
import time

from clutch_actuator import graph
from clutch_actuator.identification.safety import SafetyLimits, SafetyMonitor
from clutch_actuator.nodes.cli import HelpParser, node_epilog, non_ros_args, summary
from clutch_actuator.nodes.common import (
    CONTROL_QOS, declare_node_params, model_param_specs, model_params_from_values,
    MONITOR_QOS, ParamSpec, stamp_to_sec)
from clutch_actuator.nodes.guard import GUARD_SPECS, GuardedNode
from clutch_actuator_interfaces.msg import ControllerState
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.task import Future
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

DEFAULT_NAMESPACE = '/clutch'
NODE_NAME = 'identification_driver'
TOPICS = graph.node_topics(NODE_NAME)
SETUPS = ('actuator', 'motor')

#: Exit codes of the executable besides 0 (the program ran to its end).
EXIT_STOPPED = 1        # a safety limit, a stale or missing actuator, an error: 0 V, bag kept
EXIT_USAGE = 2          # bad arguments or parameters: nothing moved

_SRC = 'source: estimated'

SAFETY_SPECS = [
    ParamSpec('safety.actuator.position_min', -3.8, 'actuator program: lowest encoder '
              'position allowed; below it 0 V and the run stops. A reading below the released '
              f'end stop means a wrong encoder offset ({_SRC}: 0.1 rad past the released stop '
              'at -3.7 rad of the default model; home is -3 rad)', 'rad', (-1e4, 1e4),
              read_only=True),
    ParamSpec('safety.actuator.position_max', -0.3, 'actuator program: highest encoder '
              'position allowed; above it 0 V and the run stops before the clutch closes '
              f'({_SRC}: 0.3 rad, 43 counts, before the kiss point at 0 rad; the default '
              'program reaches -0.79 rad, -0.45 rad with every friction level 30 % off, and '
              'the motor stops within about 0.1 rad from 14 rad/s at 0 V)', 'rad',
              (-1e4, 1e4), read_only=True),
    ParamSpec('safety.actuator.current_limit', 6.0, 'actuator program: largest motor current '
              '|effort| / k_t allowed; beyond it 0 V and the run stops (the CAN bridge: the '
              f"amplifier's measured current) ({_SRC}: the default program peaks at 3.9 A; "
              'the stall current at 12 V is 10 A)', 'A', (0.01, 500.0), read_only=True),
    ParamSpec('safety.motor.travel_min', -30.0, 'motor alone: lowest encoder position '
              'allowed, relative to the position at the first sample ('
              f'{_SRC}: the default program travels -11.3 to +23.1 rad over 60 PRBS seeds)',
              'rad', (-1e4, 0.0), read_only=True),
    ParamSpec('safety.motor.travel_max', 40.0, 'motor alone: highest encoder position '
              f'allowed, relative to the position at the first sample ({_SRC}: see '
              'travel_min; 40 rad is under 1 s at the no-load speed of 48 rad/s)', 'rad',
              (0.0, 1e4), read_only=True),
    ParamSpec('safety.motor.current_limit', 14.0, 'motor alone: largest motor current '
              f'|effort| / k_t allowed ({_SRC}: the default program peaks at 10.6 A at the '
              'reversals of its +/-8 V PRBS)', 'A', (0.01, 500.0), read_only=True),
    ParamSpec('safety.stale_timeout', 0.05, 'real time: no joint_states sample for this long '
              'once samples flow gives 0 V and stops the run (a stall of this process itself '
              f'is told apart for up to four timeouts) ({_SRC}: 50 samples; the CAN bridge '
              'faults on its own after its receive_timeout of 20 ms)', 's', (0.002, 10.0),
              read_only=True),
    ParamSpec('safety.start_timeout', 2.0, 'real time: no joint_states sample, or nobody '
              'subscribed to the voltage, this long after the start stops the run ('
              f'{_SRC}: the CAN bridge waits 1 s for its first encoder frame)', 's',
              (0.01, 60.0), read_only=True),
]

NODE_SPECS = [
    ParamSpec('lockstep', False, 'answer samples by their stamps (simulated time, with a '
              'lockstep actuator) instead of counting them in real time', '-', None,
              read_only=True),
] + SAFETY_SPECS + [
    ParamSpec('stop_hold_time', 0.2, 'after a stop, 0 V is answered this long before the run '
              f'ends, so the bag shows the motor come to rest ({_SRC}: 40 mechanical time '
              'constants of the default motor, 5 ms each)', 's', (0.0, 10.0), read_only=True),
] + GUARD_SPECS


def parameter_specs():
    """Return the ParamSpecs of ``identification_driver``: the model tree and its settings."""
    return model_param_specs() + NODE_SPECS


def safety_limits(values, setup):
    """
    Return the :class:`SafetyLimits` of ``setup`` from the node's parameter values.

    :param values: parameter name -> value (as :func:`declare_node_params` returns)
    :param setup: ``actuator`` (absolute window) or ``motor`` (window around the start)
    :raises ParameterError: a bound above the other, naming the parameters
    """
    if setup not in SETUPS:
        raise ValueError(f'setup {setup!r}: expected one of {", ".join(SETUPS)}')
    prefix = f'safety.{setup}.'
    lo, hi = ('travel_min', 'travel_max') if setup == 'motor' else \
        ('position_min', 'position_max')
    names = {'position_min': prefix + lo, 'position_max': prefix + hi,
             'current_limit': prefix + 'current_limit',
             'stale_timeout': 'safety.stale_timeout', 'start_timeout': 'safety.start_timeout'}
    return SafetyLimits(values[prefix + lo], values[prefix + hi], values[prefix + 'current_limit'],
                        relative=setup == 'motor', stale_timeout=values['safety.stale_timeout'],
                        start_timeout=values['safety.start_timeout'], names=names)


class ExcitationDriver(GuardedNode, Node):
    """Answer each ``joint_states`` sample with the open-loop voltage, under safety limits."""

    # No supervisor runs beside it: its stops are the run's result, not a safe_state.
    ANNOUNCE_SAFE_STATE = False

    def __init__(self, excitation=None, duration=None, sample_period=None,
                 namespace=DEFAULT_NAMESPACE, setup='actuator', seed=0, wait_for=None,
                 progress=None, node_name=NODE_NAME, **kwargs):
        """
        Create the driver.

        :param excitation: ``voltage(t)`` of the program (an Excitation); None: the
            default program of ``setup`` on the node's model parameters
        :param duration: answer 0 V from this program time on [s] (None: the program's)
        :param sample_period: the actuator's sample period [s] (None: the model's);
            sample k's voltage is ``excitation.voltage(k * sample_period)``
        :param namespace: namespace of the graph
        :param setup: ``actuator`` or ``motor``: which safety limits apply and which
            default program plays
        :param seed: seed of the PRBS of the default program
        :param wait_for: real time: topic key -> subscribers each of ``joint_states``,
            ``motor_voltage`` and ``controller_state`` must have before the program
            starts (default: ``motor_voltage`` 1, the actuator)
        :param progress: ``callable(text)`` told when a segment starts and when the
            run stops (None: nothing)
        :param node_name: ROS node name
        :param kwargs: passed to ``rclpy.node.Node``
        :raises ParameterError: a bad parameter or limit
        """
        super().__init__(node_name, namespace=namespace, **kwargs)
        values = declare_node_params(self, parameter_specs())
        self.init_guard(values['handle_exceptions'])
        self.cfg = values
        self.params = model_params_from_values(values)
        self.setup = setup
        self.limits = safety_limits(values, setup)
        self.kt = self.params.motor.torque_constant
        self.supply = self.params.motor.supply_voltage
        self.lockstep = bool(values['lockstep'])
        if excitation is None:
            from clutch_actuator.identification.excitation import (
                identification_sequence, motor_bench_sequence)
            excitation = identification_sequence(self.params, seed) if setup == 'actuator' \
                else motor_bench_sequence(seed)
        self.excitation = excitation
        self.duration = float(excitation.duration if duration is None else duration)
        self.dt = float(sample_period or self.params.sensors.sample_period)
        self.samples_needed = int(round(self.duration / self.dt))
        self.monitor = SafetyMonitor(self.limits, self.kt)
        self.wait_for = dict({'motor_voltage': 1} if wait_for is None else wait_for)
        self.progress = progress
        self.samples = {}           # program sample index -> (stamp, voltage, pos, vel, eff)
        self.last_index = -1
        self.started = False        # the program's sample 0 has arrived
        self.start_count = 0        # real time: samples answered before the program started
        self.count = 0              # real time: samples since the program started
        self.sequence = 0
        self.segment = ''
        self.stopped_at = None      # steady time of the stop
        self.outcome = None         # 'completed' or 'stopped', once finished
        self.finished = Future()    # done when the program ended, or the hold after a stop
        self.pub_state = self.create_publisher(ControllerState, TOPICS['controller_state'],
                                               CONTROL_QOS)
        self.pub_voltage = self.create_publisher(Float64, TOPICS['motor_voltage'], CONTROL_QOS)
        # Best effort like the actuator's publisher, deep enough to keep every sample.
        self.create_subscription(JointState, TOPICS['joint_states'], self._on_joints,
                                 MONITOR_QOS)
        self._topics = {key: self.resolve_topic_name(TOPICS[key]) for key in
                        ('joint_states', 'motor_voltage', 'controller_state')}
        self.watch_single_writers([TOPICS['joint_states'], TOPICS['motor_voltage'],
                                   TOPICS['controller_state']])
        self._steady = time.monotonic
        if not self.lockstep:
            # The start timeout runs from the first check, once the executor spins.
            self.create_timer(self.monitor.check_period, self._watch,
                              clock=Clock(clock_type=ClockType.STEADY_TIME))

    # --- the program ----------------------------------------------------------

    @property
    def stop(self):
        """Return the latched :class:`~clutch_actuator.identification.safety.Stop`, or None."""
        return self.monitor.stop

    def voltage_for(self, index):
        """
        Return the program's voltage of sample ``index`` (0 V from ``duration`` on).

        :param index: sample number (0 at the start)
        """
        t = index * self.dt
        return float(self.excitation.voltage(t)) if 0.0 <= t < self.duration else 0.0

    def ready(self):
        """Return True once every topic of ``wait_for`` has its subscribers (real time)."""
        return all(self.count_subscribers(self._topics[key]) >= n
                   for key, n in self.wait_for.items())

    def _missing(self):
        """Return which subscribers the program still waits for, in words."""
        return ', '.join(f'{self._topics[key]} has {self.count_subscribers(self._topics[key])} '
                         f'of {n} subscribers' for key, n in self.wait_for.items()
                         if self.count_subscribers(self._topics[key]) < n)

    def _on_joints(self, msg):
        if self.outcome is not None:
            return
        now = self._steady()
        try:
            i = list(msg.name).index('motor')
            reading = (float(msg.position[i]), float(msg.velocity[i]), float(msg.effort[i]))
        except (ValueError, IndexError):
            return          # not the actuator's joint
        stamp = stamp_to_sec(msg.header.stamp)
        if self.lockstep:
            index = int(round(stamp / self.dt))
            if index in self.samples:       # the plant sent it again: the same answer
                self._answer(msg.header.stamp, self.samples[index][1], index, reading[0])
                return
        elif not self.started:
            if not self.ready():
                self._answer(msg.header.stamp, 0.0, self.start_count, reading[0])
                self.start_count += 1
                return
            index = 0
        else:
            index = self.count
        if not self.lockstep:
            self.count = index + 1
            self.monitor.feed(now)
        self.started = True
        t = index * self.dt
        stop = self.monitor.check(t, *reading)
        if stop is not None and self.stopped_at is None:
            self._stopped(now)
        voltage = 0.0 if stop is not None else self._checked(self.voltage_for(index), t)
        self.samples[index] = (stamp, voltage) + reading
        self.last_index = max(self.last_index, index)
        self._answer(msg.header.stamp, voltage, index + self.start_count, reading[0])
        if stop is None:
            self._report_segment(t)
        if stop is None and index >= self.samples_needed - 1:
            self._finish('completed')
        elif stop is not None and self._held(now, t):
            self._finish('stopped')

    def _checked(self, voltage, t):
        """Return the voltage if finite and within the supply, else stop (0 V)."""
        if math.isfinite(voltage) and abs(voltage) <= self.supply:
            return voltage
        self.monitor.stop_now('internal', f'the program asks for {voltage!r} V at t = {t:.3f} s, '
                              f'outside the supply of +/-{self.supply:g} V', t)
        self._stopped(self._steady())
        return 0.0

    def _answer(self, stamp, voltage, sequence, position):
        answer = ControllerState()
        answer.header.stamp = stamp
        answer.position = position
        answer.voltage = voltage
        answer.period = self.dt
        answer.sequence = sequence
        self.pub_voltage.publish(Float64(data=voltage))
        self.pub_state.publish(answer)

    def _report_segment(self, t):
        if self.progress is None or not hasattr(self.excitation, 'segment_at'):
            return
        segment = self.excitation.segment_at(t)
        if segment != self.segment:
            self.segment = segment
            if segment:
                self.progress(f't = {t:7.3f} s: {segment}')

    # --- stopping -------------------------------------------------------------

    def _stopped(self, now):
        """Note the stop: from now on 0 V; tell the user once."""
        self.stopped_at = now
        self.pub_voltage.publish(Float64(data=0.0))
        if self.progress is not None:
            self.progress(f'STOP: {self.stop.message}; 0 V')

    def _held(self, now, t):
        """Return True once 0 V has been answered for ``stop_hold_time`` after the stop."""
        hold = self.cfg['stop_hold_time']
        if self.lockstep:
            t_stop = self.stop.t if math.isfinite(self.stop.t) else t
            return t - t_stop >= hold - 0.5 * self.dt
        return now - self.stopped_at >= hold

    def _finish(self, outcome):
        if self.outcome is None:
            self.outcome = outcome
            self.finished.set_result(outcome)

    def request_stop(self, limit, message):
        """
        Stop the program now (0 V) for a reason outside the limits; the run ends after the hold.

        :param limit: ``interrupted``, ``internal`` or ``writer_conflict``
        :param message: one line for the user
        """
        if self.outcome is not None:
            return
        t = self.last_index * self.dt if self.last_index >= 0 else math.nan
        self.monitor.stop_now(limit, message, t)
        if self.stopped_at is None:
            self._stopped(self._steady())
        if not self.started or self.cfg['stop_hold_time'] == 0.0:
            self._finish('stopped')

    def enter_safe_state(self, reason):
        """Stop the program with 0 V (the guard caught an exception)."""
        super().enter_safe_state(reason)
        self.request_stop('internal', reason)

    def on_writer_conflicts(self):
        """Stop the program: another node writes the motor's topics."""
        if self.writer_conflicts:
            self.request_stop('writer_conflict', self.writer_conflict_reason() +
                              ': another node commands the motor (a bringup or controller in '
                              'this namespace and domain?)')

    def _watch(self):
        """Real time: judge the silence since the last sample; end the hold after a stop."""
        if self.outcome is not None:
            return
        now = self._steady()
        if self.monitor.silence is None:
            self.monitor.start(now)
        if self.stop is None:
            t = self.last_index * self.dt if self.last_index >= 0 else math.nan
            if not self.monitor.fed:
                missing = self._missing()
                hint = (f'waiting for subscribers: {missing}' if missing else
                        f'is the actuator running and publishing {self._topics["joint_states"]}'
                        "? (CAN: the bridge's /diagnostics tell whether frames arrive)")
            else:
                hint = ("the actuator stopped publishing; on CAN the bridge's log and "
                        '/diagnostics say why (a FAULT: no encoder frame, bus-off, lost '
                        'connection)')
            if self.monitor.check_silence(now, t, hint) is not None:
                self._stopped(now)
        if self.stop is not None and (not self.started or
                                      now - self.stopped_at >= self.cfg['stop_hold_time']):
            self._finish('stopped')         # nothing was driven before: no hold

    def on_shutdown(self):
        """Leave the actuator at 0 V: publish it now."""
        self.pub_voltage.publish(Float64(data=0.0))

    # --- results --------------------------------------------------------------

    def arrays(self, n=None):
        """
        Return the program's samples as arrays: t, voltage, position, velocity, effort.

        :param n: number of samples (None: all up to the last answered one)
        :raises IdentificationError: a sample is missing (lockstep: every one is answered)
        """
        import numpy as np
        from clutch_actuator.identification.fit import IdentificationError
        n = self.last_index + 1 if n is None else n
        missing = [k for k in range(n) if k not in self.samples]
        if missing:
            raise IdentificationError(f'identification run: sample {missing[0]} never arrived '
                                      f'({len(missing)} missing)')
        rows = np.array([self.samples[k] for k in range(n)], dtype=float).reshape(n, 5)
        return {'t': rows[:, 0], 'voltage': rows[:, 1], 'position': rows[:, 2],
                'velocity': rows[:, 3], 'effort': rows[:, 4]}

    def result(self):
        """Return how the run went, as plain YAML values (for run_info.yaml and the user)."""
        out = {'setup': self.setup, 'outcome': self.outcome or 'not finished',
               'clock': 'lockstep' if self.lockstep else 'real time',
               'program_s': self.duration, 'sample_period_s': self.dt,
               'samples': self.last_index + 1, 'limits': {
                   name: float(getattr(self.limits, key)) for key, name in
                   self.limits.names.items()}}
        out.update(self.monitor.summary())
        out['stop'] = self.stop.as_dict() if self.stop is not None else None
        return out


# --- the executable -------------------------------------------------------------

def _parser():
    from clutch_actuator.nodes.bringup import BACKENDS, CAN_TRANSPORTS
    nodes = [NODE_NAME, 'plant_sim', 'can_bridge', 'amplifier_emulator', 'recorder']
    parser = HelpParser(
        prog='identification', description=summary(__doc__),
        epilog=EPILOG, epilog_factory=lambda: node_epilog(nodes, graph=True))
    parser.add_argument('--setup', choices=SETUPS, default='actuator',
                        help='actuator: the assembled actuator in its clearance (absolute '
                        'window safety.actuator.*); motor: the motor alone, uncoupled from the '
                        'screw (window safety.motor.* around the start position); default '
                        'actuator')
    parser.add_argument('--seed', type=int, default=0, metavar='N',
                        help='seed of the PRBS of the program (default 0)')
    parser.add_argument('--duration', type=float, metavar='S',
                        help='play only the first S seconds of the program (default: all of '
                        'it, about 17 s for the actuator, 26 s for the motor)')
    parser.add_argument('--check', type=float, metavar='S',
                        help='first checks on a rig: 0 V for S seconds instead of a program '
                        '(the amplifier enabled, the safety limits applied), then the encoder '
                        "reading, the sample rate and the actuator's /diagnostics from the bag")
    parser.add_argument('--bag', metavar='DIR',
                        help='bag folder to create (default out/identification/<setup>/'
                        '<timestamp>)')
    parser.add_argument('--namespace', default=DEFAULT_NAMESPACE,
                        help=f'namespace of the nodes (default {DEFAULT_NAMESPACE})')
    parser.add_argument('--backend', choices=BACKENDS, default='sim',
                        help='sim: plant_sim (a dry run); can: can_bridge on the CAN of '
                        'can.interface / can.channel (the rig), with amplifier_emulator '
                        'beside it only on a virtual bus; default sim')
    parser.add_argument('--can-transport', choices=sorted(CAN_TRANSPORTS),
                        help="with --backend can: 'socketcand' (can0 of the socketcand daemon "
                        "or can_hub at can.host:can.port) or 'virtual' (amplifier_emulator in "
                        'this process); default: the params file decides (socketcan can0 on '
                        'a local rig)')
    return parser


EPILOG = """\
The program plays open loop: no controller, no supervisor. Safety limits (block
/**/identification_driver below): a limit crossed gives 0 V at once, stops the
program, prints the reason and exits 1; the bag is kept and its run_info.yaml says
why it stopped. Ctrl-C does the same (exit 130). Exit 2: bad arguments or
parameters (nothing moved).

On a rig with can0 behind a socketcand daemon, first 0 V and the checks, then the program:
  ros2 run clutch_actuator identification --check 3 --backend can \\
      --can-transport socketcand --ros-args \\
      --params-file config/clutch_actuator.yaml --params-file rig.yaml
  ros2 run clutch_actuator identification --setup actuator --backend can \\
      --can-transport socketcand --bag out/rig/actuator --ros-args \\
      --params-file config/clutch_actuator.yaml --params-file rig.yaml"""


def _check_args(parser, opts):
    if opts.can_transport and opts.backend != 'can':
        parser.error('--can-transport needs --backend can')
    if opts.seed < 0 or opts.seed > 2 ** 31 - 1:
        parser.error(f'--seed {opts.seed}: expected 0 to {2 ** 31 - 1}')
    for name in ('duration', 'check'):
        value = getattr(opts, name)
        if value is not None and not (math.isfinite(value) and value > 0):
            parser.error(f'--{name} {value!r}: expected a positive number of seconds')
    if opts.check is not None and opts.duration is not None:
        parser.error('--check plays no program: give --check S or --duration S, not both')


def main(args=None):
    """Run one identification program; return 0 (done), 1 (stopped) or 2 (bad input)."""
    from pathlib import Path
    argv = list(sys.argv if args is None else args)
    parser = _parser()
    opts = parser.parse_args(non_ros_args(argv)[1:])
    _check_args(parser, opts)
    from clutch_actuator.identification.scenario import run_on_command_line
    bag = Path(opts.bag) if opts.bag else None
    return run_on_command_line(argv, setup=opts.setup, seed=opts.seed, duration=opts.duration,
                               bag=bag, namespace=opts.namespace, backend=opts.backend,
                               can_transport=opts.can_transport, prog='identification',
                               check=opts.check)


if __name__ == '__main__':
    raise SystemExit(main())
