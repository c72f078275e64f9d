# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
``plant_sim``: the simulated actuator, clutch and rig behind the sensor topics.

The actuator node (:mod:`clutch_actuator.nodes.actuator`) on the ``sim``
backend (:mod:`clutch_actuator.backends.sim`, ``ClutchPlant``, eqs 2-15).
Subscribes ``motor_voltage`` (std_msgs/Float64); publishes ``joint_states``
(joint ``motor``: encoder position, differenced velocity, effort k_t i from the
amplifier's current measurement), ``drivetrain_state`` (joints ``input_shaft``,
``output_shaft``, ``inertia_disk``: speeds, and in effort the torque-sensor
readings; the disk has no torque sensor, effort 0) and ``actuator_state``
(ground truth; only built and published while it has a subscriber, since
nothing in the control loop needs it). A command older than
``command_timeout`` counts as 0 V, as a real amplifier's command watchdog does.

Time: real time by default (one step per sample period on the steady clock).
With ``lockstep`` the plant publishes ``/clock`` (while it has a subscriber) and
advances one sample only once the controller has answered the current one. The
answer is the controller's ``controller_state`` stamped with the sample's time
(std_msgs/Float64 on ``motor_voltage`` carries no stamp to match); the voltage
applied is the one it reports. A lifecycle node, as ``can_bridge``: it
configures and activates itself (``autostart``).
"""

from clutch_actuator import graph
from clutch_actuator.nodes import actuator
from clutch_actuator.nodes.cli import node_main

TOPICS = graph.node_topics('plant_sim')


def parameter_specs():
    """Return the ParamSpecs of ``plant_sim``: the model tree and its own settings."""
    return actuator.parameter_specs('sim')


class PlantSimNode(actuator.ActuatorNode):
    """The actuator node on the ``sim`` backend."""

    BACKEND = 'sim'

    @property
    def plant(self):
        """Return the simulated ClutchPlant of the sim backend."""
        return self.backend.plant


def main(args=None):
    """Run ``plant_sim`` alone (``ros2 run clutch_actuator plant_sim``)."""
    return node_main('plant_sim', lambda context: PlantSimNode(context=context,
                                                               own_process=True), args)


if __name__ == '__main__':
    raise SystemExit(main())
