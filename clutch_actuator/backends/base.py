# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The backend interface: configure, activate, ``write`` the voltage, ``read`` the samples.

A backend never looks at a clock of its own: every call gets ``now``, the
node's steady time [s], so that tests step it with made-up time. It never
raises into the node for something the device or the bus did: a failure that
needs the safe state is latched in :attr:`ActuatorBackend.failure` (the node
checks it after each call and latches FAULT naming it), counts go to
:attr:`ActuatorBackend.stats`. Only :meth:`ActuatorBackend.configure` raises,
a :class:`~clutch_actuator.core.errors.ParameterError` naming the bad setting.
"""

from abc import ABC, abstractmethod
from collections import Counter
from dataclasses import dataclass

from clutch_actuator.core.errors import ClutchActuatorError


class BackendError(ClutchActuatorError):
    """A backend cannot be used as configured."""


def setting(name, default, description, unit='', range=None,  # noqa: A002 (ROS's term)
            read_only=False, integer=False, validator=None):
    """
    Describe one parameter of a backend, ROS-free.

    The arguments are those of the nodes' ``ParamSpec``
    (:mod:`clutch_actuator.nodes.parameters`), which documents them.
    """
    return {'name': name, 'default': default, 'description': description, 'unit': unit,
            'range': range, 'read_only': read_only, 'integer': integer,
            'validator': validator}


@dataclass(slots=True)
class Reading:
    """
    One sample of the sensors, what ``joint_states`` and ``drivetrain_state`` carry.

    :param position: motor position from the encoder [rad]
    :param velocity: differenced encoder velocity [rad/s]
    :param current: the amplifier's current measurement [A]
    :param speeds: input shaft, output shaft and inertia disk speeds [rad/s]
        (None: the backend has no drivetrain sensors)
    :param torques: input and output shaft torque sensors, 0 for the disk [N*m]
    :param engine_torque: the engine's torque as its ECU reports it [N*m] (None: the
        backend has no engine-torque signal; see :attr:`ActuatorBackend.HAS_ENGINE_TORQUE`)
    :param truth: ground truth (:class:`~clutch_actuator.core.plant.Truth`), from a
        simulated backend only
    :param at: steady time [s] the sample was due at, for a sample produced late
        (caught up after a late poll); None: the time of the read
    """

    position: float
    velocity: float
    current: float
    speeds: tuple = None
    torques: tuple = None
    truth: object = None
    at: float = None
    engine_torque: float = None


class ActuatorBackend(ABC):
    """
    What the actuator node drives.

    Subclasses set the class attributes and implement :meth:`write` and :meth:`read`.

    :param params: the model parameters (:class:`~clutch_actuator.core.params.ModelParams`)
    :param cfg: the node's parameter values (a dict, updated in place on changes)
    :param lockstep: the node runs in lockstep (one sample per answered command)
    """

    #: Parameters of the backend (:func:`setting` dicts), added to the node's.
    SPECS = ()
    #: What the diagnostics call the node and its hardware.
    DESCRIPTION = 'actuator'
    HARDWARE_ID = 'actuator'
    #: What the watchdog's FAULT says is missing.
    SILENCE = 'no sample'
    #: The backend's readings carry ground truth (the node publishes ``actuator_state``).
    HAS_TRUTH = False
    #: In lockstep the backend's time is the simulation's (the node publishes ``/clock``).
    PROVIDES_CLOCK = False
    #: The readings carry the ECU's engine torque (``Reading.engine_torque``): the node
    #: publishes the ``engine`` joint on ``drivetrain_state`` (the TCU's torque estimate).
    HAS_ENGINE_TORQUE = False

    def __init__(self, params, cfg, lockstep=False):
        """Keep the parameters; nothing is opened before :meth:`configure`."""
        self.params = params
        self.cfg = cfg
        self.lockstep = bool(lockstep)
        self.stats = Counter()
        self.failure = ''
        self.active = False

    @property
    def poll_period(self):
        """Return the period [s] of the :meth:`read` calls needed (None: only after a write)."""
        return None

    def voltage_limits(self):
        """Return the commandable voltage range (lo, hi) [V]."""
        supply = self.params.motor.supply_voltage
        return -supply, supply

    def configure(self):
        """
        Open what the backend needs (files, buses).

        :raises ParameterError: a setting is wrong (the message names it)
        """

    def activate(self, now):
        """Start a run at steady time ``now`` [s]: reset the run's state, clear :attr:`failure`."""
        self.failure = ''
        self.active = True

    def deactivate(self, now):
        """Stop the run: 0 V, disabled."""
        self.active = False
        self.write(0.0, False, now, new=True)

    def cleanup(self):
        """Close what :meth:`configure` opened (0 V, disabled, first)."""
        self.active = False

    def fail(self, reason):
        """Latch a failure that needs the safe state (the first reason is kept)."""
        if not self.failure:
            self.failure = reason

    @abstractmethod
    def write(self, voltage, enable, now, new):
        """
        Command the motor.

        :param voltage: armature voltage [V], checked by the node
        :param enable: amplifier enabled
        :param now: steady time [s]
        :param new: a new command (False: the node's periodic call, for keep-alive)
        :return: True if the device took it
        """

    @abstractmethod
    def read(self, now):
        """
        Return the samples completed since the last call (a list of :class:`Reading`).

        :param now: steady time [s]
        """

    def start_receiving(self, wake):
        """
        Real time: wake the node (``wake()``, from another thread) when data arrives.

        The node then polls at once; its timer only keeps the watchdog and the
        keep-alive going. A backend that cannot (the default) returns False and is
        polled every :attr:`poll_period`.

        :param wake: callable, thread-safe, that makes the node poll soon
        :return: True if the backend now wakes the node
        """
        return False

    def stop_receiving(self):
        """Stop what :meth:`start_receiving` started (a bounded wait)."""

    @property
    def receiving(self):
        """Return True while the backend wakes the node on arrival."""
        return False

    def on_change(self, changes):
        """Take changed parameter values (the node's ``cfg`` holds them already)."""

    def opened_text(self):
        """Return the log line of a configured backend, or ''."""
        return ''

    def configure_warning(self, own_process):
        """
        Return a warning about the configuration, or ''.

        :param own_process: the node is alone in its process (its executable)
        """
        return ''

    def silence_hint(self):
        """Return a hint for a FAULT on silence (why nothing may arrive), or ''."""
        return ''

    def diagnostics(self):
        """Return (warning or '', values) for the node's diagnostics."""
        return '', dict(sorted(self.stats.items()))
