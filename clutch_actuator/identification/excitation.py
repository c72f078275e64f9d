# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Open-loop voltage programs for identifying the actuator (Sec. V-B of the paper).

The paper excites the actuator open loop with a 0.15 Hz sine of 6 V and of 3 V
peak to peak (Fig. 13) and the motor with a pseudorandom binary signal (PRBS).
Here a program is a list of segments played back to back
(:class:`Excitation`); each segment's voltage is a function of time only.

**Staying in free motion.** The actuator's clearance is small: the home
position is 3 rad (motor) before the kiss point and the released end stop
about 3.7 rad before it. The voltage commands a speed (the back EMF makes the
motor settle to about 3.9 rad/s per volt within 5 ms), so a sine of voltage
swings the motor by 2 w_peak / (2 pi f): at the paper's 0.15 Hz, 6 V peak to
peak would carry it about 22 rad, six times the clearance. The actuator
program :func:`identification_sequence` therefore keeps the paper's voltages
(and with them its speed range, which is what friction depends on) and raises
the frequency until the swing fits between home and 0.8 rad before the kiss
point (6 V at 1.5 Hz, 3 V at 0.75 Hz), and adds the paper's 0.15 Hz at the
1 V the clearance allows, which crosses zero speed slowly (breakaway). Each
sine starts at zero phase from home, so it swings from home towards the kiss
point and back; a constant offset (:func:`friction_offset`) balances the
asymmetric Coulomb levels and the return springs, so the motor comes back to
home instead of drifting one way per cycle. The PRBS is a seeded random
binary sequence whose running sum is bounded (:class:`Prbs`), so it cannot
walk out of the clearance either. :func:`free_motion_range` checks a program
on :class:`~clutch_actuator.core.plant.ClutchPlant`.

**Motor alone.** The paper identifies the motor "separately from any external
load". :func:`motor_bench_params` is the plant with the motor's gear head
uncoupled from the ball screw, and :func:`motor_bench_sequence` the paper's
inputs as printed (0.15 Hz at 6 V and 3 V peak to peak, then a PRBS), which
need no clearance there, with a faster low-voltage sine (eight breakaways)
and a fast PRBS (speeds where viscous friction shows) added.
"""

from dataclasses import dataclass
import math

from clutch_actuator.core.errors import ParameterError
from clutch_actuator.core.params import ModelParams
from clutch_actuator.core.plant import ClutchPlant
import numpy as np

#: Frequency of the paper's sine tests [Hz] (Fig. 13).
PAPER_FREQUENCY = 0.15
#: Peak-to-peak voltages of the paper's sine tests [V] (Fig. 13 (a) and (b)).
PAPER_PEAK_TO_PEAK = (6.0, 3.0)


def _positive(name, value):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or \
            not math.isfinite(value) or value <= 0.0:
        raise ParameterError(name, value, 'a positive, finite number')
    return float(value)


def _finite(name, value):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or \
            not math.isfinite(value):
        raise ParameterError(name, value, 'a finite number')
    return float(value)


@dataclass(frozen=True)
class Rest:
    """
    A constant voltage (0 V: the motor stands still) for ``duration`` seconds.

    :param duration: length [s]
    :param level: voltage [V]
    """

    duration: float
    level: float = 0.0
    name: str = 'rest'

    def __post_init__(self):
        _positive('rest.duration', self.duration)
        _finite('rest.level', self.level)

    def voltage(self, tau):
        """
        Return the voltage at ``tau`` seconds into the segment.

        :param tau: time since the segment's start [s]
        """
        return self.level

    __call__ = voltage


@dataclass(frozen=True)
class Sine:
    """
    ``offset + peak_to_peak / 2 * sin(2 pi f tau)`` for a whole number of cycles.

    :param peak_to_peak: peak-to-peak voltage [V]
    :param frequency: frequency f [Hz]
    :param cycles: number of cycles (the segment lasts ``cycles / f``)
    :param offset: constant added to the sine [V]
    """

    peak_to_peak: float
    frequency: float = PAPER_FREQUENCY
    cycles: int = 1
    offset: float = 0.0
    name: str = 'sine'

    def __post_init__(self):
        _positive('sine.peak_to_peak', self.peak_to_peak)
        _positive('sine.frequency', self.frequency)
        _finite('sine.offset', self.offset)
        if isinstance(self.cycles, bool) or not isinstance(self.cycles, int) or \
                self.cycles < 1:
            raise ParameterError('sine.cycles', self.cycles, 'a whole number of cycles >= 1')

    @property
    def duration(self):
        """Length of the segment [s]."""
        return self.cycles / self.frequency

    def voltage(self, tau):
        """
        Return the voltage at ``tau`` seconds into the segment.

        :param tau: time since the segment's start [s]
        """
        return self.offset + 0.5 * self.peak_to_peak * math.sin(
            2.0 * math.pi * self.frequency * tau)

    __call__ = voltage


def prbs_bits(n_bits, seed=0, max_excursion=None):
    """
    Return a seeded pseudorandom binary sequence of +1/-1, optionally with a bounded sum.

    Each bit repeats the previous one or switches with probability 1/2 (a white
    binary signal up to the bit rate). With ``max_excursion`` = K the running
    sum of the bits is kept within [0, K] by flipping a bit that would leave
    that band, which bounds the travel of a motor whose speed follows the sign
    of the voltage.

    :param n_bits: number of bits
    :param seed: seed of ``numpy.random.default_rng``
    :param max_excursion: bound K of the running sum, or None for none
    :return: int8 array of +1 and -1
    """
    if isinstance(n_bits, bool) or not isinstance(n_bits, int) or n_bits < 1:
        raise ParameterError('prbs.n_bits', n_bits, 'a whole number of bits >= 1')
    if max_excursion is not None and (isinstance(max_excursion, bool) or
                                      not isinstance(max_excursion, int) or
                                      max_excursion < 1):
        raise ParameterError('prbs.max_excursion', max_excursion, 'a whole number >= 1')
    rng = np.random.default_rng(seed)
    draws = rng.integers(0, 2, size=n_bits) * 2 - 1
    bits = np.empty(n_bits, dtype=np.int8)
    total = 0
    for i, bit in enumerate(draws):
        if max_excursion is not None and not 0 <= total + bit <= max_excursion:
            bit = -bit
        bits[i] = bit
        total += bit
    return bits


@dataclass(frozen=True)
class Prbs:
    """
    A PRBS of ``offset +/- amplitude`` with one bit every ``bit_time`` seconds.

    :param amplitude: voltage of a bit around the offset [V]
    :param bit_time: duration of one bit [s]
    :param n_bits: number of bits
    :param seed: seed of the bit sequence
    :param max_excursion: bound of the running sum of the bits (None: unbounded),
        see :func:`prbs_bits`
    :param offset: constant added to every bit [V]
    """

    amplitude: float
    bit_time: float
    n_bits: int
    seed: int = 0
    max_excursion: object = None
    offset: float = 0.0
    name: str = 'prbs'

    def __post_init__(self):
        _positive('prbs.amplitude', self.amplitude)
        _positive('prbs.bit_time', self.bit_time)
        _finite('prbs.offset', self.offset)
        object.__setattr__(self, '_bits', prbs_bits(self.n_bits, self.seed,
                                                    self.max_excursion))

    @property
    def bits(self):
        """Return a copy of the +1/-1 sequence."""
        return self._bits.copy()

    @property
    def duration(self):
        """Length of the segment [s]."""
        return self.n_bits * self.bit_time

    def voltage(self, tau):
        """
        Return the voltage at ``tau`` seconds into the segment.

        :param tau: time since the segment's start [s]
        """
        i = min(max(int(math.floor(tau / self.bit_time + 1e-9)), 0), self.n_bits - 1)
        return self.offset + self.amplitude * float(self._bits[i])

    __call__ = voltage


class Excitation:
    """An open-loop voltage program: segments played back to back, then 0 V."""

    def __init__(self, segments):
        """
        Build the program.

        :param segments: :class:`Rest`, :class:`Sine`, :class:`Prbs` (anything with
            ``duration``, ``name`` and ``voltage(tau)``)
        """
        self.segments = tuple(segments)
        if not self.segments:
            raise ParameterError('excitation.segments', (), 'at least one segment')
        starts, t = [], 0.0
        for seg in self.segments:
            starts.append(t)
            t += seg.duration
        self.starts = tuple(starts)
        self.duration = t

    def voltage(self, t):
        """
        Return the voltage command at time ``t`` (0 V before 0 and after the end).

        :param t: time since the start of the program [s]
        """
        if not (t >= 0.0) or t >= self.duration:
            return 0.0
        i = int(np.searchsorted(self.starts, t, side='right')) - 1
        return self.segments[i].voltage(t - self.starts[i])

    __call__ = voltage

    def samples(self, sample_period=1e-3, duration=None):
        """
        Return the voltage at ``k * sample_period`` for every sample of the program.

        Sample k's voltage is held from ``t_k`` to ``t_(k+1)`` (zero-order hold,
        as the amplifier does).

        :param sample_period: sample period [s]
        :param duration: length [s] (default: the program's)
        """
        _positive('sample_period', sample_period)
        duration = self.duration if duration is None else _positive('duration', duration)
        n = int(round(duration / sample_period))
        return np.array([self.voltage(k * sample_period) for k in range(n)])

    def segment_at(self, t):
        """
        Return the name of the segment playing at ``t`` ('' outside the program).

        :param t: time [s]
        """
        if not (t >= 0.0) or t >= self.duration:
            return ''
        return self.segments[int(np.searchsorted(self.starts, t, side='right')) - 1].name


def motor_referred_coulomb(params, motor_position=None):
    """
    Return the Coulomb levels (T_c+, T_c-) the motor feels in free motion [N*m].

    Motor friction (5) plus worm-shaft friction (7) and the return-spring torque
    referred through N_g: T_cm+- + (T_ca+- + T_rs) / N_g, with the spring at
    ``motor_position`` (default: the middle of the clearance). The link is stiff
    enough that in free motion the two bodies move as one.

    :param params: :class:`ModelParams`
    :param motor_position: motor angle for the spring torque [rad]
    """
    m, pl = params.motor, params.plate
    ng = params.kinematics.conversion_ratio
    if motor_position is None:
        motor_position = 0.5 * pl.lower_stop * ng
    t_rs = pl.return_spring_preload + pl.return_spring_rate * (motor_position / ng -
                                                               pl.lower_stop)
    return (m.friction.coulomb_pos + (pl.friction.coulomb_pos + t_rs) / ng,
            m.friction.coulomb_neg + (pl.friction.coulomb_neg + t_rs) / ng)


def friction_offset(params=None):
    """
    Return the voltage offset that balances the Coulomb levels in free motion [V].

    With this offset a voltage of +A and -A around it drive the motor at the
    same speed in both directions: R_m / k_t * (T_c+ + T_c-) / 2 with the
    motor-referred levels of :func:`motor_referred_coulomb`.

    :param params: :class:`ModelParams` (default: the defaults)
    """
    params = params or ModelParams()
    c_pos, c_neg = motor_referred_coulomb(params)
    return params.motor.resistance / params.motor.torque_constant * 0.5 * (c_pos + c_neg)


def identification_sequence(params=None, seed=0):
    """
    Return the actuator's identification program, all in the clearance (about 17 s).

    Segments (names in brackets): rest 0.3 s; [sine_6v] 6 V peak to peak at
    1.5 Hz, 2 cycles; rest 0.5 s; [sine_3v] 3 V at 0.75 Hz, 2 cycles; rest 0.5 s;
    [sine_slow] 1 V at the paper's 0.15 Hz, 1 cycle; rest 0.5 s; [prbs] +/- 3 V,
    10 ms bits, 400 bits, running sum within [0, 16] bits (about 1.7 rad of
    travel with the default parameters); rest 0.5 s. Every sine and the PRBS
    ride on :func:`friction_offset` of ``params``. With the default parameters
    the motor stays between home (-3 rad) and -0.79 rad; with every friction
    level 30 % off it still stays 0.45 rad before the kiss point and 0.65 rad
    after the released stop (``test_identify`` checks it).

    :param params: :class:`ModelParams` whose friction sets the offset (default:
        the defaults)
    :param seed: seed of the PRBS
    """
    offset = friction_offset(params)
    return Excitation([
        Rest(0.3),
        Sine(6.0, 1.5, 2, offset, name='sine_6v'),
        Rest(0.5),
        Sine(3.0, 0.75, 2, offset, name='sine_3v'),
        Rest(0.5),
        Sine(1.0, PAPER_FREQUENCY, 1, offset, name='sine_slow'),
        Rest(0.5),
        Prbs(3.0, 0.01, 400, seed, 16, offset, name='prbs'),
        Rest(0.5),
    ])


def motor_bench_sequence(seed=0):
    """
    Return the motor-alone program: the paper's inputs as printed, and more (about 26 s).

    rest 0.3 s; [sine_6v] 6 V peak to peak at 0.15 Hz, 1 cycle; rest 0.5 s;
    [sine_3v] 3 V at 0.15 Hz, 1 cycle; rest 0.5 s; [breakaway] 1.2 V at 1 Hz,
    4 cycles (the motor sticks and breaks away eight times); rest 0.5 s; [prbs]
    +/- 3 V, 10 ms bits, 400 bits; [prbs_fast] +/- 8 V, 10 ms bits, 200 bits
    (speeds up to 30 rad/s, where viscous friction shows); rest 0.5 s.
    Uncoupled from the screw the motor may turn as far as it likes (about 23 rad
    at 6 V).

    :param seed: seed of the PRBS (the fast one uses ``seed + 1``)
    """
    return Excitation([
        Rest(0.3),
        Sine(PAPER_PEAK_TO_PEAK[0], PAPER_FREQUENCY, 1, name='sine_6v'),
        Rest(0.5),
        Sine(PAPER_PEAK_TO_PEAK[1], PAPER_FREQUENCY, 1, name='sine_3v'),
        Rest(0.5),
        Sine(1.2, 1.0, 4, name='breakaway'),
        Rest(0.5),
        Prbs(3.0, 0.01, 400, seed, name='prbs'),
        Prbs(8.0, 0.01, 200, seed + 1, name='prbs_fast'),
        Rest(0.5),
    ])


#: Kinematics that uncouple the motor: the largest conversion ratio the ranges
#: allow (N_g = 7.2e6), so the link's stiffness seen by the motor, k_a / N_g^2,
#: is 4e-10 N*m/rad and the plate's inertia 2e-16 kg*m^2.
_BENCH_KINEMATICS = {'kinematics.ball_screw_lead': 1e-4, 'kinematics.lever_ratio': 0.1,
                     'kinematics.slot_joint_angle_deg': 1.0,
                     'kinematics.worm_shaft_radius': 0.2}


def motor_bench_params(params=None):
    """
    Return the plant with the motor uncoupled from the ball screw (the motor-alone test).

    The motor keeps its own parameters; the conversion ratio is made so large
    that the link passes on no torque, the plate is frictionless and without
    return springs, and the motor starts at -50 rad, so no end stop or kiss
    point is ever reached. Only the motor's parameters (J_m, b_m, T_cm+-,
    T_fsm; R_m, L_m, k_t, k_m) shape its motion.

    :param params: :class:`ModelParams` (default: the defaults)
    """
    params = params or ModelParams()
    changes = dict(_BENCH_KINEMATICS)
    changes.update({'plate.friction.coulomb_pos': 0.0, 'plate.friction.coulomb_neg': 0.0,
                    'plate.friction.breakaway': 0.0, 'plate.friction.viscous': 0.0,
                    'plate.return_spring_preload': 0.0, 'plate.return_spring_rate': 0.0,
                    'simulation.initial_motor_position': -50.0})
    return params.with_changes(**changes)


def free_motion_range(excitation, params=None, start=None):
    """
    Play a program open loop on :class:`ClutchPlant` and return the motor's range.

    :param excitation: :class:`Excitation` (or any ``voltage(t)`` with ``duration``)
    :param params: :class:`ModelParams` (default: the defaults)
    :param start: motor angle at the start [rad] (default: the params' initial one)
    :return: dict with ``min`` and ``max`` motor angle [rad], ``max_normal_force``
        [N] (0 in free motion), ``at_stop`` (True if the plate touched the
        released end stop) and ``kiss_margin`` / ``stop_margin``, the smallest
        distance to the kiss point and to the released stop [rad, motor]
    """
    plant = ClutchPlant(params or ModelParams())
    plant.reset(motor_position=start)
    dt = plant.params.sensors.sample_period
    ng = plant.params.kinematics.conversion_ratio
    lower = plant.params.plate.lower_stop
    lo = hi = plant.last.truth.motor_position
    f_max, at_stop, plate_min = 0.0, False, plant.last.truth.plate_angle
    for k in range(int(round(excitation.duration / dt))):
        tr = plant.step(excitation.voltage(k * dt), dt).truth
        lo, hi = min(lo, tr.motor_position), max(hi, tr.motor_position)
        f_max = max(f_max, tr.normal_force)
        plate_min = min(plate_min, tr.plate_angle)
        at_stop = at_stop or tr.plate_angle <= lower
    return {'min': lo, 'max': hi, 'max_normal_force': f_max, 'at_stop': at_stop,
            'kiss_margin': -hi, 'stop_margin': (plate_min - lower) * ng}


__all__ = ['Excitation', 'PAPER_FREQUENCY', 'PAPER_PEAK_TO_PEAK', 'Prbs', 'Rest', 'Sine',
           'free_motion_range', 'friction_offset', 'identification_sequence',
           'motor_bench_params', 'motor_bench_sequence', 'motor_referred_coulomb',
           'prbs_bits']
