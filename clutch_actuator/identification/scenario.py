# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The identification tests through the node graph: ``plant_sim`` driven open loop.

:func:`run_identification` composes ``plant_sim`` in lockstep time with
:class:`ExcitationDriver`, which stands where the controller stands: it
answers every ``joint_states`` sample with the open-loop voltage of an
:class:`~clutch_actuator.identification.excitation.Excitation` for that
sample, as a ``controller_state`` stamped with the sample's time (what
lockstep advances on) and as ``motor_voltage`` (what a recorder or a real
amplifier sees). The run is deterministic: it gives the same arrays as
stepping :class:`~clutch_actuator.core.plant.ClutchPlant` with the same
voltages.
"""

from clutch_actuator.core.config import default_config_path, load_model_params
from clutch_actuator.identification.excitation import (
    identification_sequence, motor_bench_params, motor_bench_sequence)
from clutch_actuator.identification.fit import IdentificationError, SETUPS
from clutch_actuator.nodes.bringup import DEFAULT_NAMESPACE
from clutch_actuator.nodes.common import (
    CONTROL_QOS, make_executor, MONITOR_QOS, spin_until_complete, stamp_to_sec)
from clutch_actuator.nodes.plant_sim import PlantSimNode
from clutch_actuator_interfaces.msg import ControllerState
import numpy as np
import rclpy
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.task import Future
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64


class ExcitationDriver(Node):
    """Answer each ``joint_states`` sample with the open-loop voltage; keep every sample."""

    def __init__(self, excitation, duration, sample_period, namespace=DEFAULT_NAMESPACE,
                 **kwargs):
        """
        Create the driver.

        :param excitation: ``voltage(t)`` of the program (an Excitation)
        :param duration: answer 0 V from this time on [s]
        :param sample_period: the plant's sample period [s]; sample k's voltage is
            ``excitation.voltage(k * sample_period)``, as ``Excitation.samples`` gives
        :param namespace: namespace of the graph
        :param kwargs: passed to ``rclpy.node.Node``
        """
        super().__init__('identification_driver', namespace=namespace, **kwargs)
        self.excitation = excitation
        self.duration = float(duration)
        self.dt = float(sample_period)
        self.samples = {}
        self.last_index = -1
        self.samples_needed = int(round(self.duration / self.dt))
        self.finished = Future()    # done once the sample of index ``samples_needed - 1`` arrived
        self.pub_state = self.create_publisher(ControllerState, 'controller_state',
                                               CONTROL_QOS)
        self.pub_voltage = self.create_publisher(Float64, 'motor_voltage', CONTROL_QOS)
        # Best effort like the plant's publisher, deep enough to keep every sample.
        depth = MONITOR_QOS
        self.create_subscription(JointState, 'joint_states', self._on_joints, depth)

    def voltage_for(self, index):
        """
        Return the voltage of sample ``index``.

        :param index: sample number (0 at the start)
        """
        t = index * self.dt
        return float(self.excitation.voltage(t)) if t < self.duration else 0.0

    def _on_joints(self, msg):
        stamp = stamp_to_sec(msg.header.stamp)
        index = int(round(stamp / self.dt))
        try:
            i = list(msg.name).index('motor')
            sample = (msg.position[i], msg.velocity[i], msg.effort[i])
        except (ValueError, IndexError):
            return
        voltage = self.voltage_for(index)
        self.samples.setdefault(index, (stamp, voltage) + tuple(sample))
        self.last_index = max(self.last_index, index)
        if self.last_index >= self.samples_needed - 1 and not self.finished.done():
            self.finished.set_result(True)
        answer = ControllerState()
        answer.header.stamp = msg.header.stamp
        answer.position = float(sample[0])
        answer.voltage = voltage
        answer.period = self.dt
        answer.sequence = index
        self.pub_voltage.publish(Float64(data=voltage))
        self.pub_state.publish(answer)

    def arrays(self, n):
        """
        Return the first ``n`` samples as arrays: t, voltage, position, velocity, effort.

        :param n: number of samples
        :raises IdentificationError: a sample is missing
        """
        missing = [k for k in range(n) if k not in self.samples]
        if missing:
            raise IdentificationError(f'identification run: sample {missing[0]} never arrived '
                                      f'({len(missing)} missing)')
        rows = np.array([self.samples[k] for k in range(n)], dtype=float)
        return {'t': rows[:, 0], 'voltage': rows[:, 1], 'position': rows[:, 2],
                'velocity': rows[:, 3], 'effort': rows[:, 4]}


def run_identification(params_file=None, duration=None, excitation=None, setup='actuator',
                       seed=0, namespace=DEFAULT_NAMESPACE, context=None, wall_timeout=300.0,
                       domain_id=None, bag=None):
    """
    Run an identification program through ``plant_sim`` in lockstep; return the arrays.

    :param params_file: ROS params file of the plant (None: the packaged config)
    :param duration: seconds of the program to run (default: all of it)
    :param excitation: the program (default: :func:`identification_sequence` of the
        file's parameters for ``setup='actuator'``, :func:`motor_bench_sequence`
        for ``setup='motor'``)
    :param setup: ``actuator`` (the plant as configured) or ``motor`` (the motor
        uncoupled from the screw, :func:`motor_bench_params`)
    :param seed: seed of the PRBS of the default programs
    :param namespace: namespace of the nodes
    :param context: an initialised rclpy Context to use (default: one of the run's own)
    :param wall_timeout: give up after this many wall seconds
    :param domain_id: ROS domain of the run's own context (None: ROS_DOMAIN_ID)
    :param bag: if given, also record the run into this bag folder (the recorder node)
    :return: dict of arrays ``t``, ``voltage`` (held from t[k] to t[k+1]), ``position``
        (encoder), ``velocity`` (differenced encoder), ``effort`` (k_t i_m), one
        entry per sample, and ``setup``
    :raises IdentificationError: the run timed out or lost samples
    """
    if setup not in SETUPS:
        raise IdentificationError(f'setup {setup!r}: expected one of {", ".join(SETUPS)}')
    params_file = str(params_file or default_config_path())
    params = load_model_params(params_file)
    overrides = [Parameter('lockstep', value=True)]
    if setup == 'motor':
        bench = motor_bench_params(params)
        for name, value in _changed(params, bench).items():
            overrides.append(Parameter('model.' + name, value=value))
        params = bench
    if excitation is None:
        excitation = (identification_sequence(params, seed) if setup == 'actuator' else
                      motor_bench_sequence(seed))
    duration = excitation.duration if duration is None else float(duration)
    if not duration > 0.0:
        raise IdentificationError(f'duration {duration!r}: expected a positive number of s')
    dt = params.sensors.sample_period
    n = int(round(duration / dt))
    overrides.append(Parameter('lockstep_min_subscribers', value=1 + (bag is not None)))
    own = context is None
    if own:
        context = Context()
        rclpy.init(args=['--ros-args', '--params-file', params_file], context=context,
                   domain_id=domain_id)
        cli_args = None
    else:
        cli_args = ['--ros-args', '--params-file', params_file]
    nodes, executor = [], None
    try:
        plant = PlantSimNode(context=context, namespace=namespace, cli_args=cli_args,
                             parameter_overrides=overrides)
        driver = ExcitationDriver(excitation, duration, dt, namespace=namespace,
                                  context=context)
        nodes = [plant, driver]
        if bag is not None:
            from clutch_actuator.nodes.recorder import RecorderNode
            nodes.append(RecorderNode(str(bag), namespace=namespace, context=context,
                                      params_file=params_file,
                                      run_info={'identification': setup},
                                      parameter_overrides=[Parameter('use_sim_time',
                                                                     value=True)]))
        executor = make_executor(context)
        for node in nodes:
            executor.add_node(node)
        if not spin_until_complete(executor, context, driver.finished, timeout_sec=wall_timeout):
            raise IdentificationError(
                f'identification run: timed out after {wall_timeout:.0f} s at sample '
                f'{driver.last_index + 1} of {n}')
        out = driver.arrays(n)
        if bag is not None:
            # Let the recorder take what is still queued before its bag closes.
            spin_until_complete(executor, context, Future(), timeout_sec=0.2, idle_period=0.01)
    finally:
        if executor is not None:
            executor.shutdown()
        for node in nodes:
            node.destroy_node()    # the recorder closes its bag here
        if own:
            rclpy.try_shutdown(context=context)
    out['setup'] = setup
    return out


def _changed(base, other, prefix=''):
    """Return the dotted names and values where ``other`` differs from ``base``."""
    from clutch_actuator.core.params import to_dict
    a, b = to_dict(base), to_dict(other)
    out = {}

    def walk(x, y, pre):
        for key, value in y.items():
            if isinstance(value, dict):
                walk(x[key], value, pre + key + '.')
            elif x[key] != value:
                out[pre + key] = value
    walk(a, b, prefix)
    return out


__all__ = ['ExcitationDriver', 'run_identification']
