# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The actuator's backends: what reads the sensors and writes the motor voltage.

ROS-free. The actuator node (:mod:`clutch_actuator.nodes.actuator`) owns time
(lockstep or real time), the topics, the command checks, the watchdog,
diagnostics and the safe state; a backend only reads and writes, as
ros2_control's hardware interfaces do under the controller manager:

* ``sim`` (:class:`~clutch_actuator.backends.sim.SimBackend`): the simulated
  plant, :class:`~clutch_actuator.core.plant.ClutchPlant`, stepped once per sample;
* ``can`` (:class:`~clutch_actuator.backends.canbus.CanBackend`): the motor
  amplifier and Hall encoder on a CAN bus, through python-can and the DBC.

:data:`BACKENDS` maps each name to its class; the node looks the name up there.
"""

from clutch_actuator.backends.base import ActuatorBackend, BackendError, Reading


def backend_class(name):
    """
    Return the class of the backend ``name`` (imported on first use).

    :raises ValueError: no such backend
    """
    if name == 'sim':
        from clutch_actuator.backends.sim import SimBackend
        return SimBackend
    if name == 'can':
        from clutch_actuator.backends.canbus import CanBackend
        return CanBackend
    raise ValueError(f'backend {name!r}: expected one of {", ".join(BACKENDS)}')


#: The backends by name, with the node name of the actuator on each.
BACKENDS = {'sim': 'plant_sim', 'can': 'can_bridge'}

__all__ = ['ActuatorBackend', 'BACKENDS', 'backend_class', 'BackendError', 'Reading']
