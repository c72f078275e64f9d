# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The ``sim`` backend: :class:`~clutch_actuator.core.plant.ClutchPlant`, one step per sample.

Real time: the plant keeps its own clock (:class:`~clutch_actuator.core.pacing.
SampleClock`, started by the first read after activation): every :meth:`SimBackend.read` (the
node calls it every sample period) steps the plant once per sample period
due by then, with the voltage last written, so that a late timer callback
catches up the samples it missed (at most :data:`~clutch_actuator.core.pacing.
MAX_CATCH_UP`; beyond, an overrun skips them) and the plant makes one sample
per sample period of wall time on average. A caught-up sample carries its
due time (``Reading.at``). Lockstep: the
first read after activation gives the current sample again (the one the run
starts from), and each new command written steps the plant once; reads
without a new command give nothing. A disabled amplifier applies 0 V; the
plant runs on at 0 V while the node is inactive (real time), as a rig does.
Each reading carries the engine torque the ECU would report (``Sensed.engine_torque``),
which the node publishes as the ``engine`` joint of ``drivetrain_state``.
"""

from clutch_actuator.backends.base import ActuatorBackend, Reading
from clutch_actuator.core.pacing import SampleClock
from clutch_actuator.core.plant import ClutchPlant


def reading_of(sample):
    """Return the :class:`Reading` of a :class:`~clutch_actuator.core.plant.Sample`."""
    s = sample.sensed
    return Reading(s.motor_position, s.motor_velocity, s.motor_current,
                   (s.input_speed, s.output_speed, s.disk_speed),
                   (s.input_torque, s.output_torque, 0.0), sample.truth,
                   engine_torque=s.engine_torque)


class SimBackend(ActuatorBackend):
    """The simulated actuator, clutch and rig (eqs 2-15 through ``ClutchPlant``)."""

    DESCRIPTION = 'plant simulator'
    HARDWARE_ID = 'simulated plant'
    SILENCE = 'no step of the simulated plant'
    HAS_TRUTH = True
    PROVIDES_CLOCK = True
    HAS_ENGINE_TORQUE = True

    def __init__(self, params, cfg, lockstep=False):
        """Create the plant (it keeps its state across deactivate / activate)."""
        super().__init__(params, cfg, lockstep)
        self.plant = ClutchPlant(params)
        self.dt = params.sensors.sample_period
        self.voltage = 0.0
        self.steps = 0
        self.clock = SampleClock(self.dt)
        self._pending = False
        self._again = False

    @property
    def poll_period(self):
        """Return the sample period in real time; None in lockstep (steps follow commands)."""
        return None if self.lockstep else self.dt

    def activate(self, now):
        """Start from the current sample (lockstep: it is given once more)."""
        super().activate(now)
        self.voltage = 0.0
        self._pending = False
        self._again = self.lockstep
        if not self.lockstep:
            # From the first read on (the node may spin only later): no overrun at start.
            self.clock.reset()

    def write(self, voltage, enable, now, new):
        """Apply ``voltage`` from the next step on (0 V while disabled)."""
        self.voltage = float(voltage) if enable else 0.0
        if new and self.lockstep:
            self._pending = True
        return True

    def read(self, now):
        """Step the plant (real time: once per sample due; lockstep: a new command)."""
        if self.lockstep:
            if self._again:
                self._again = False
                return [reading_of(self.plant.last)]
            if not self._pending:
                return []
            self._pending = False
            self.steps += 1
            return [reading_of(self.plant.step(self.voltage, self.dt))]
        due = self.clock.due(now)
        out = []
        for at in due:
            self.steps += 1
            reading = reading_of(self.plant.step(self.voltage, self.dt))
            reading.at = at
            out.append(reading)
        return out

    def on_change(self, changes):
        """Take a new engine speed setpoint while running."""
        if 'model.drivetrain.engine_speed' in changes:
            self.plant.engine_speed_setpoint = float(changes['model.drivetrain.engine_speed'])

    def diagnostics(self):
        """Return the plant's step count, simulated time and engine speed setpoint."""
        values = {'steps': self.steps, 'sim_time_s': f'{self.plant.last.sensed.time:.3f}',
                  'engine_speed_setpoint': self.plant.engine_speed_setpoint}
        if not self.lockstep:
            values.update(self.clock.diagnostic_values())
        return '', values
