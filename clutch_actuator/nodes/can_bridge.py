# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
``can_bridge``: the motor amplifier and Hall encoder on a CAN bus, as ``plant_sim`` is.

The actuator node (:mod:`clutch_actuator.nodes.actuator`) on the ``can``
backend (:mod:`clutch_actuator.backends.canbus`). ``configure`` loads the DBC
(``dbc_file``, '' for the packaged ``config/clutch_actuator.dbc``;
``can.mapping_file`` an optional YAML file with the logical-name mapping) and
opens the bus (``can.interface``, ``can.channel``, ``can.bitrate``; for
'socketcand' ``can.host`` and ``can.port``, see :mod:`clutch_actuator.can.bus`);
``activate`` enables the amplifier; ``deactivate`` sends 0 V with enable = 0;
``cleanup`` and ``shutdown`` send the same frame if the bus is open and close
it. With ``autostart`` (default) the node configures and activates itself.

Topics, as ``plant_sim``: subscribes ``motor_voltage`` (std_msgs/Float64;
non-finite or outside the DBC and supply range gives 0 V, counted); publishes
``joint_states`` (joint ``motor``: unwrapped encoder count / resolution +
offset, velocity by differencing counts per sample, effort k_t times the
amplifier's measured current), ``drivetrain_state`` (from the rig's sensor
frames, when the DBC has them) and ``/diagnostics``.

Frames: one AmplifierCommand per new voltage, and the same value again every
``keepalive_period`` while enabled, as long as the voltage is younger than
``command_timeout``: a controller that stops publishing gets 0 V from the
keep-alive. No valid encoder frame for ``receive_timeout`` while active
(before the first one after activation: 1 s at least): 0 V and disable,
FAULT, latched until an explicit deactivate / activate (``ros2 run
clutch_actuator lifecycle set /clutch/can_bridge deactivate``, then
``activate``). A bus-off error frame, repeated bus errors and a lost
socketcand connection are a fault too. A lost connection is reopened after
``restart_backoff`` (doubled per failed try), bus-off and repeated errors only
with ``restart_policy`` 'reopen'; the FAULT stays latched either way, and
``activate`` opens a closed bus at once (the transition fails, with the reason
in the log, while the server is still away).

Across processes: 'virtual' reaches only buses of this process. Run as its own
process on 'virtual' (``ros2 run clutch_actuator can_bridge``), the bridge
warns at configure, and a FAULT for a silent device while nobody else in the
process is on its channel names the socketcand alternative (a ``can_hub``).

Lockstep (deterministic, simulated time): ``amplifier_emulator`` steps exactly
once per accepted command frame and then sends the frames of the new sample.
The bridge publishes ``drivetrain_state`` and ``joint_states`` once every frame
of a sample has arrived, stamped ``n * dt`` for its ``n``-th sample (the same
time the emulator publishes on ``/clock``), and answers each sample with
exactly one command frame: the voltage of the controller's
``controller_state`` stamped with that sample's time. Keep-alive frames and
the receive timeout are off in lockstep; an unanswered sample is published
again after ``lockstep_resend_period``.
"""

from clutch_actuator import graph
from clutch_actuator.nodes import actuator
from clutch_actuator.nodes.cli import node_main

TOPICS = graph.node_topics('can_bridge')


def parameter_specs():
    """Return the ParamSpecs of ``can_bridge``: the model tree and its own settings."""
    return actuator.parameter_specs('can')


class CanBridgeNode(actuator.ActuatorNode):
    """The actuator node on the ``can`` backend."""

    BACKEND = 'can'


def main(args=None):
    """Run ``can_bridge`` alone (``ros2 run clutch_actuator can_bridge``)."""
    return node_main('can_bridge', lambda context: CanBridgeNode(context=context,
                                                                 own_process=True), args)


if __name__ == '__main__':
    raise SystemExit(main())
