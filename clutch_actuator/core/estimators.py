# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The TCU's estimators, built only from what a car has (ROS-free; not yet used by the supervisor).

* :class:`ClutchTorqueEstimator`: the clutch torque from the ECU's engine torque and the
  input-shaft speed, T_c = T_e - b_e w_e - J_e dw_e/dt (the engine's equation of motion,
  :mod:`dynamics`), low-passed as one signal so that the torque and the derivative keep
  the same phase.
* :class:`ContactDetector`: the contact (kiss point) from the motor current and the
  encoder: the actuator load rises at contact; the rise is fitted as a line in the motor
  position and the onset is where that line leaves the free-motion level.
* :class:`FrictionEstimator`: mu from the torque estimate against the clutch's normal-force
  table at the stroke the encoder gives, per engagement by least squares, across
  engagements by exponential forgetting.

Each ``step`` takes and returns plain floats (1 kHz in the supervisor: no numpy per
sample). Each class takes a frozen settings dataclass whose ``RANGES`` give the unit and
the allowed range of every value, as :class:`~clutch_actuator.core.supervisor.SupervisorConfig`.
"""

from bisect import bisect_right
from dataclasses import dataclass
import math

from .errors import ParameterError
from .params import check_ranges


def _low_pass_gain(time_constant, dt):
    """Return the gain a of y += a (u - y), the exact discrete first-order lag for ``dt``."""
    return 1.0 - math.exp(-dt / time_constant) if time_constant > 0.0 else 1.0


# --- clutch torque from the engine ----------------------------------------------------

@dataclass(frozen=True)
class TorqueEstimatorConfig:
    """
    Settings of :class:`ClutchTorqueEstimator`.

    ``time_constant`` [s]: the first-order low-pass on T_e - b_e w_e - J_e dw_e/dt. The
    backward difference of a 1 kHz speed multiplies speed noise by J_e sqrt(2) / dt
    (0.42 N*m per mrad/s at J_e = 0.3 kg*m^2); the lag costs tau dT_c/dt (0.4 N*m on the
    default 80 N*m/s stroke at 5 ms). 5 ms: a 32 Hz bandwidth, above the 1 s torque phase
    and below the 1 kHz sampling. Range 0 (no filter) to 0.5 s.
    ``engine_viscous`` [N*m*s/rad]: the engine loss the ECU's torque does not include
    (its friction model), b_e; 0 to 100.
    """

    time_constant: float = 0.005
    engine_viscous: float = 0.01

    RANGES = {'time_constant': (0.0, 0.5, 's'), 'engine_viscous': (0.0, 100.0, 'N*m*s/rad')}

    def __post_init__(self):
        check_ranges(self, self.RANGES, 'torque_estimator.')


class ClutchTorqueEstimator:
    """
    The clutch torque from the ECU's engine torque and the input-shaft speed.

    The engine's equation of motion J_e dw_e/dt = T_e - b_e w_e - T_c gives
    T_c = T_e - b_e w_e - J_e dw_e/dt. The derivative is the backward difference of two
    samples, which is the mean acceleration over the sample; T_e and w_e are taken as the
    mean of the same two samples so the three terms belong to the same instant (half a
    sample back). The sum is low-passed by one first-order lag (exact discretization):
    filtering the whole right-hand side rather than the derivative alone keeps T_e and
    J_e dw/dt in phase, so the estimate is the true clutch torque through that lag. A
    first-order lag rather than a causal Savitzky-Golay: one multiply per sample, no
    window, and its one time constant is the only thing to trade noise against delay.

    >>> est = ClutchTorqueEstimator(0.3, 1e-3)
    >>> t_c = est.step(engine_torque, input_speed)
    """

    def __init__(self, engine_inertia, dt, config=None):
        """
        Build the estimator.

        :param engine_inertia: J_e, the engine side's inertia up to the clutch [kg*m^2]
        :param dt: sample period [s]
        :param config: :class:`TorqueEstimatorConfig` (default: its defaults)
        """
        for name, value in (('engine_inertia', engine_inertia), ('dt', dt)):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or \
                    not math.isfinite(value) or value <= 0.0:
                raise ParameterError(name, value, 'a positive, finite number')
        self.config = config if config is not None else TorqueEstimatorConfig()
        self.engine_inertia = float(engine_inertia)
        self.dt = float(dt)
        self._gain = _low_pass_gain(self.config.time_constant, self.dt)
        self._j_over_dt = self.engine_inertia / self.dt
        self.reset()

    def reset(self):
        """Forget the history: the next step starts the filter from its raw estimate."""
        self._last_torque = None
        self._last_speed = 0.0
        self.estimate = 0.0

    def step(self, engine_torque, input_speed):
        """
        Take one sample; return the clutch torque estimate [N*m].

        :param engine_torque: the ECU's engine torque T_e [N*m]
        :param input_speed: the input shaft (engine) speed w_e [rad/s]
        """
        if self._last_torque is None:       # no derivative yet: the engine taken at rest
            self._last_torque, self._last_speed = engine_torque, input_speed
            self.estimate = engine_torque - self.config.engine_viscous * input_speed
            return self.estimate
        raw = (0.5 * (engine_torque + self._last_torque)
               - self.config.engine_viscous * 0.5 * (input_speed + self._last_speed)
               - self._j_over_dt * (input_speed - self._last_speed))
        self._last_torque, self._last_speed = engine_torque, input_speed
        self.estimate += self._gain * (raw - self.estimate)
        return self.estimate
