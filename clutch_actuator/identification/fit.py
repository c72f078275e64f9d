# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Plant parameters from recordings by nonlinear least squares (Sec. V-B of the paper).

**Free motion.** A record is an open-loop test: the voltage command of every
sample and the encoder position it produced (:class:`Record`). For candidate
parameters the plant is simulated open loop from the record's first position
with the recorded voltages (the compiled equations of
:class:`~clutch_actuator.core.plant.ClutchPlant`, eqs 2-15, bit for bit).
The residuals are the simulated motor angle minus the encoder position, the
half count of a truncating encoder added back, in windows of
``position_window`` samples with each window's mean removed, and optionally
the velocity over ``velocity_window`` samples; each is divided by the standard
deviation quantization alone gives (1 / (145 sqrt 12) rad for position).
Removing each window's mean keeps what the parameters do to the motion
(speed, lag, where it sticks) and drops the offset that a stick or breakaway
a sub-step earlier or later carries on for the rest of the record: the
motor's speed forgets within its 5 ms time constant, its position never.
``scipy.optimize.least_squares`` (trust-region reflective, forward
differences with a 1 % step, which steps over that remaining roughness)
solves for the parameters scaled by their starting values, within the ranges
of the parameter metadata.

**Which test determines what.** In free motion the stiff link (k_a / N_g^2 =
15 N*m/rad at the motor) makes the motor and the worm shaft one body: their
Coulomb levels, breakaway torques and viscous coefficients only add,
T_cm + T_ca / N_g and b_m + b_a / N_g^2. So, as the paper does, the motor is
identified alone first (``setup='motor'`` records, simulated with
:func:`~clutch_actuator.identification.excitation.motor_bench_params`): J_m,
b_m, T_cm+, T_cm-, T_fsm; then, with those fixed, the actuator's free-motion
records give the worm shaft's T_ca+, T_ca-, T_fsa and b_a; then all of them
are fitted together on every record, and that fit's posterior gives the
intervals. Without a motor-alone record the actuator records give J_m and the
motor's parameters *lumped* with the worm shaft's (which keep their starting
values), which is what such data determine.

**Confidence, and what is claimed.** Each fit carries a weak prior, the
starting values believed within ``prior_sigma`` (50 %, one standard
deviation): residual rows (p / p_start - 1) / 0.5, which keep a parameter the
data do not inform near where it started instead of letting it wander. The
95 % half-widths come from the posterior covariance (I_data + I_prior)^-1,
whose data part is the block sandwich of
:mod:`~clutch_actuator.identification.uncertainty`: (J^T J)^-1 S (J^T J)^-1
with S summing J_b^T r_b r_b^T J_b over blocks b as long as five times the
residuals' autocorrelation time, at least one position window; Student's t
with the degrees of freedom of the blocks that inform each parameter; and, in
quadrature, the Gauss-Newton step still left at the solution (what the
optimizer, stopped after ``max_nfev``, did not finish). The Jacobian is taken
by central differences over 2 %, 5 % and 20 % of each value and each
parameter keeps its widest variance, because a small step can land on the
roughness of stick-slip events and make a parameter look determined. A
parameter is *identified* (claimed) when its half-width is at most
``max_relative_ci`` (5 %) of its value and at least ``min_effective_blocks``
(15) independent blocks inform it (the sandwich's variance then has 14 degrees
of freedom or more, and the half-width itself is known to about 20 %: sqrt(2 /
14) / 2); otherwise the report calls it weakly identifiable (the
data move it; the estimate is written, not claimed: the breakaways, which a
few stick events inform) or not identifiable (the prior sets most of it), and
names parameters the fit cannot tell apart (|correlation| above 0.95).
``test_identification_coverage`` checks over 20 seeded perturbed truths that
each claimed interval contains the truth in at least 90 % of the cases.

**Clutch characteristic.** From engagement data (stroke x_p and clutch torque
while the clutch slips, Fig. 14) :func:`fit_clutch_table` fits the
normal-force table F_n = T_c / (mu R_c) at the table's stroke points by
linear least squares (F_n is linear in the table values, Assumption 2), the
transducer's reading corrected for the hub's inertia, with the block
sandwich's intervals and model-error terms for that correction and for a
stroke computed from the encoder.

**Cost.** One simulated 1 ms sample costs about 0.3 us here (the kernel is
looped in compiled code), so a 17 s record is one evaluation of about 5 ms;
each stage takes a few tens of evaluations.
"""

from dataclasses import dataclass, field
import datetime
import math
from pathlib import Path
import time

from clutch_actuator.core import dynamics as dyn
from clutch_actuator.core.config import to_yaml
from clutch_actuator.core.errors import ClutchActuatorError
from clutch_actuator.core.params import ModelParams
from clutch_actuator.core.plant import ClutchPlant
from clutch_actuator.identification import uncertainty as unc
from clutch_actuator.identification.excitation import motor_bench_params, \
    motor_referred_coulomb
from numba import njit
import numpy as np
from scipy.optimize import least_squares

MOTOR_PARAMETERS = ('motor.inertia', 'motor.friction.viscous', 'motor.friction.coulomb_pos',
                    'motor.friction.coulomb_neg', 'motor.friction.breakaway')
WORM_PARAMETERS = ('plate.friction.coulomb_pos', 'plate.friction.coulomb_neg',
                   'plate.friction.breakaway', 'plate.friction.viscous')
#: The parameters the free-motion tests can inform, by their dotted names.
FREE_MOTION_PARAMETERS = MOTOR_PARAMETERS + WORM_PARAMETERS

#: The paper's symbols, for the report.
SYMBOLS = {
    'motor.inertia': 'J_m', 'motor.friction.viscous': 'b_m',
    'motor.friction.coulomb_pos': 'T_cm+', 'motor.friction.coulomb_neg': 'T_cm-',
    'motor.friction.breakaway': 'T_fsm', 'plate.friction.coulomb_pos': 'T_ca+',
    'plate.friction.coulomb_neg': 'T_ca-', 'plate.friction.breakaway': 'T_fsa',
    'plate.friction.viscous': 'b_a'}

#: ``actuator``: the assembled actuator in its clearance; ``motor``: the motor alone.
SETUPS = ('actuator', 'motor')

#: Shortest free-motion record accepted [samples].
MIN_SAMPLES = 500
#: Fewest slipping samples past the kiss point an engagement fit accepts.
MIN_ENGAGEMENT_SAMPLES = 20

TABLE = 'clutch.normal_force_points'
#: Relative uncertainty (one standard deviation) of the hub inertia J_o, for the model error.
HUB_INERTIA_SIGMA = 0.5
#: Savitzky-Golay window of the output's acceleration [samples].
ACCELERATION_WINDOW = 51
#: |correlation| above which the report names the parameters a fit cannot tell apart.
HIGH_CORRELATION = 0.95


class IdentificationError(ClutchActuatorError, ValueError):
    """The data cannot be used for identification; the message says what is wrong."""


# -- simulation ---------------------------------------------------------------

@njit(cache=True)
def _simulate(s, p, xs, fs, volts, dt, n_sub, out):
    """Advance the plant once per voltage and store the motor angle after each sample."""
    for k in range(volts.shape[0]):
        dyn.advance(s, p, xs, fs, volts[k], dt, n_sub)
        out[k] = s[dyn.TH_M]


def simulate_positions(params, voltage, start):
    """
    Return the motor angle after each sample of an open-loop run [rad].

    The same numbers as stepping :class:`ClutchPlant` with ``voltage[k]`` and
    reading ``truth.motor_position``, looped in compiled code.

    :param params: :class:`ModelParams`
    :param voltage: voltage of each sample [V], finite
    :param start: motor angle at the start, at rest [rad]
    """
    plant = ClutchPlant(params)
    plant.reset(motor_position=start)
    dt = params.sensors.sample_period
    volts = np.ascontiguousarray(voltage, dtype=float)
    out = np.empty(volts.size)
    _simulate(plant.state_vector(), plant._p, plant._xs, plant._fs, volts, dt,
              plant.substeps(dt), out)
    return out


# -- input records ------------------------------------------------------------

def _array(name, value, n=None):
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise IdentificationError(f'{name}: expected an array of numbers') from None
    if arr.ndim != 1:
        raise IdentificationError(f'{name}: expected a one-dimensional array, got shape '
                                  f'{arr.shape}')
    if n is not None and arr.size != n:
        raise IdentificationError(f'{name}: {arr.size} values, expected {n} (one per '
                                  f'sample)')
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        raise IdentificationError(f'{name}: non-finite value {float(arr[bad[0]])!r} at sample '
                                  f'{bad[0]} ({bad.size} in all)')
    return arr


@dataclass(frozen=True)
class Record:
    """
    One open-loop test, built by :func:`make_record`.

    Sample k's ``voltage`` is the command applied from ``t[k]`` to ``t[k+1]``;
    ``position[k]`` is the encoder reading at ``t[k]``; the motor is at rest at
    ``t[0]``.

    :param t: sample times [s], one sample period apart
    :param voltage: voltage command of each sample [V]
    :param position: encoder position of each sample [rad]
    :param setup: ``actuator`` or ``motor`` (see :data:`SETUPS`)
    :param name: label for messages and the report
    """

    t: np.ndarray
    voltage: np.ndarray
    position: np.ndarray
    setup: str = 'actuator'
    name: str = 'record'


def make_record(t, voltage, position, setup='actuator', name='record', sample_period=1e-3,
                velocity=None):
    """
    Check and build a :class:`Record`; raise IdentificationError naming what is wrong.

    :param t: sample times [s]
    :param voltage: voltage command of each sample [V]
    :param position: encoder position of each sample [rad]
    :param setup: ``actuator`` or ``motor``
    :param name: label for messages
    :param sample_period: the plant's sample period; ``t`` must be spaced by it
        within 25 % (None: not checked)
    :param velocity: differenced encoder velocity [rad/s]; when given it must be
        finite, one per sample, and 0 at the first sample (the test starts at rest)
    """
    if setup not in SETUPS:
        raise IdentificationError(f'{name}: setup {setup!r}: expected one of '
                                  f'{", ".join(SETUPS)}')
    t = _array(f'{name}: t', t)
    n = t.size
    if n < MIN_SAMPLES:
        raise IdentificationError(f'{name}: {n} samples, too short to identify from '
                                  f'(at least {MIN_SAMPLES})')
    voltage = _array(f'{name}: voltage', voltage, n)
    position = _array(f'{name}: position', position, n)
    if velocity is not None:
        velocity = _array(f'{name}: velocity', velocity, n)
        if velocity[0] != 0.0:
            raise IdentificationError(f'{name}: the motor moves at the first sample '
                                      f'({velocity[0]!r} rad/s); a record must start at rest')
    step = np.diff(t)
    if np.any(step <= 0.0):
        k = int(np.flatnonzero(step <= 0.0)[0])
        raise IdentificationError(f'{name}: t does not increase at sample {k + 1} '
                                  f'({t[k]!r} s, then {t[k + 1]!r} s)')
    if sample_period is not None:
        off = np.abs(step - sample_period) > 0.25 * sample_period
        if np.any(off):
            k = int(np.flatnonzero(off)[0])
            raise IdentificationError(
                f'{name}: samples {k} and {k + 1} are {step[k] * 1e3:.3f} ms apart, expected '
                f'the sample period {sample_period * 1e3:.3f} ms (lost samples?)')
    if not np.any(voltage != 0.0):
        raise IdentificationError(f'{name}: the voltage is 0 throughout; nothing excited the '
                                  'motor')
    if np.ptp(position) == 0.0:
        raise IdentificationError(f'{name}: the encoder never changed; the motor did not move')
    return Record(t, voltage, position, setup, name)


@dataclass(frozen=True)
class EngagementRecord:
    """
    Engagement data for the clutch characteristic, built by :func:`make_engagement`.

    :param stroke: axial stroke x_p of each sample [m] (0 at the kiss point)
    :param torque: clutch torque measured at each sample [N*m]
    :param slip: slip speed of each sample [rad/s], or None when all samples slip
    :param name: label for messages
    :param output_speed: speed of the output shaft at each sample, one sample
        period apart [rad/s], or None (the hub's inertia is then not corrected for)
    :param stroke_error: bound of a systematic error of the stroke [m] (0 for a
        measured stroke; :func:`stroke_error_from_encoder` for one from the encoder)
    """

    stroke: np.ndarray
    torque: np.ndarray
    slip: object = None
    name: str = 'engagement'
    output_speed: object = None
    stroke_error: float = 0.0


def make_engagement(stroke, torque, slip=None, name='engagement', output_speed=None,
                    stroke_error=0.0):
    """
    Check and build an :class:`EngagementRecord`; raise IdentificationError if unusable.

    :param stroke: axial stroke x_p [m], one sample per sample period, in time order
    :param torque: torque of the transducer on the output shaft [N*m]
    :param slip: slip speed [rad/s] (None: every sample is taken as slipping)
    :param name: label for messages
    :param output_speed: output shaft speed [rad/s] (None: no correction for the
        hub's inertia between the clutch face and the transducer)
    :param stroke_error: bound of the stroke's systematic error [m], >= 0
    """
    if not (isinstance(stroke_error, (int, float)) and math.isfinite(stroke_error)
            and stroke_error >= 0.0):
        raise IdentificationError(f'{name}: stroke_error {stroke_error!r}: expected a finite '
                                  'number >= 0 [m]')
    stroke = _array(f'{name}: stroke', stroke)
    if stroke.size == 0:
        raise IdentificationError(f'{name}: no samples')
    torque = _array(f'{name}: torque', torque, stroke.size)
    if slip is not None:
        slip = _array(f'{name}: slip', slip, stroke.size)
    if output_speed is not None:
        output_speed = _array(f'{name}: output_speed', output_speed, stroke.size)
    return EngagementRecord(stroke, torque, slip, name, output_speed, float(stroke_error))


def stroke_error_from_encoder(params):
    """
    Return the bound of the error of :func:`stroke_from_encoder` [m].

    The quasi-static link torque N_g k_t i_m omits the torque the motor's own
    friction takes before the link, at most its breakaway T_fsm; the stroke is
    then off by up to gamma_2 N_g T_fsm / k_a (2.5 um with the defaults, 0.2 %
    of F_n at 1 mm).

    :param params: :class:`ModelParams`
    """
    kin = params.kinematics
    return float(params.gamma2 * kin.conversion_ratio * abs(params.motor.friction.breakaway)
                 / kin.link_stiffness)


def stroke_from_encoder(position, motor_torque, params):
    """
    Return the stroke x_p from the encoder when no ground truth is recorded [m].

    x_p = gamma_2 theta_a (13) with theta_a = theta_m / N_g - T_a / k_a (9), the
    motor angle taken half a count above the truncating encoder's reading and
    the link torque as T_a = N_g k_t i_m, the measured motor torque through the
    conversion ratio (quasi-static: the motor's friction and inertia, below 2 %
    of the torque while pressing, are neglected).

    :param position: encoder position [rad] (0 at the kiss point of the unloaded link)
    :param motor_torque: measured motor torque k_t i_m [N*m] (``joint_states`` effort)
    :param params: :class:`ModelParams`
    """
    ng = params.kinematics.conversion_ratio
    ka = params.kinematics.link_stiffness
    theta_m = np.asarray(position, float) + 0.5 / params.sensors.encoder_resolution
    theta_a = theta_m / ng - ng * np.asarray(motor_torque, float) / ka
    return params.gamma2 * theta_a


# -- results ------------------------------------------------------------------

@dataclass(frozen=True)
class Estimate:
    """
    One parameter after identification.

    :param name: dotted parameter name (``clutch.normal_force_points[2]`` for a table point)
    :param symbol: the paper's symbol
    :param value: the estimate (the starting value when no record informs it)
    :param start: starting value
    :param half_width: 95 % confidence half-width (same unit); inf when no record
        informs it
    :param identified: True if claimed: the half-width is within ``max_relative_ci``
    :param source: the records that determined it (``motor alone``, ``actuator``,
        ``actuator, lumped``, ``actuator, motor alone``, ``engagement``); '' when
        not claimed
    :param note: why it is not claimed, or what a lumped value contains
    """

    name: str
    symbol: str
    value: float
    start: float
    half_width: float
    identified: bool
    source: str = ''
    note: str = ''

    @property
    def status(self):
        """Return ``identified``, ``weakly identifiable`` or ``not identifiable``."""
        if self.identified:
            return 'identified'
        return 'weakly identifiable' if 'weakly identifiable' in self.note else \
            'not identifiable'

    @property
    def relative_half_width(self):
        """Return the 95 % half-width over the magnitude of the value (inf for 0)."""
        return self.half_width / abs(self.value) if self.value else math.inf

    @property
    def interval(self):
        """Return the lower and upper ends of the 95 % confidence interval."""
        return self.value - self.half_width, self.value + self.half_width


@dataclass
class Stage:
    """One least-squares fit: which records, which parameters, how well, how long."""

    name: str
    records: tuple
    fitted: tuple
    not_claimed: tuple
    rms_position: float
    evaluations: int
    wall_time: float
    correlation: np.ndarray
    uncertainty: dict = field(default_factory=dict)


@dataclass
class Identification:
    """
    The outcome of :func:`identify`: the parameters, every estimate, how they were obtained.

    ``params`` is the starting parameter set with the estimates in place (of the
    parameters not claimed too: the best the data and the prior give; those no
    record informs keep their starting values); :meth:`params_yaml` renders it
    as a params file the graph loads.
    """

    params: ModelParams
    estimates: dict
    stages: list = field(default_factory=list)
    derived: dict = field(default_factory=dict)
    table_rms: float = None
    table_samples: int = 0
    wall_time: float = 0.0
    sources: tuple = ()
    methods: dict = field(default_factory=dict)

    def uncertainty(self):
        """Return per fit how its intervals were computed (method and settings)."""
        out = {st.name: st.uncertainty for st in self.stages if st.uncertainty}
        out.update(self.methods)
        return out

    def summary(self):
        """
        Return the estimates, their 95 % intervals and the interval methods, as plain data.

        For JSON: per parameter ``value``, ``start``, ``half_width`` and
        ``interval`` (null when no record informs it), ``status`` (``identified``,
        ``weakly identifiable`` or ``not identifiable``), ``source`` and ``note``;
        ``uncertainty``: per fit the method and its settings.
        """
        params = {}
        for e in self.estimates.values():
            finite = math.isfinite(e.half_width)
            params[e.name] = {
                'symbol': e.symbol, 'value': e.value, 'start': e.start,
                'half_width': e.half_width if finite else None,
                'interval': list(e.interval) if finite else None,
                'relative_half_width': e.relative_half_width
                if math.isfinite(e.relative_half_width) else None,
                'status': e.status, 'source': e.source, 'note': e.note}
        return {'level': 0.95, 'parameters': params, 'uncertainty': self.uncertainty(),
                'sources': list(self.sources)}

    def identified(self):
        """Return the names of the parameters the data determined."""
        return [name for name, e in self.estimates.items() if e.identified]

    def weak(self):
        """Return the names of the parameters not claimed (the data do not determine them)."""
        return [name for name, e in self.estimates.items() if not e.identified]

    def weakly_identifiable(self):
        """Return the names the data move but do not determine to the threshold, or link."""
        return [name for name, e in self.estimates.items()
                if e.status == 'weakly identifiable' or 'correlated with' in e.note]

    def report(self):
        """Return a text report: one line per estimate, then the fits and derived values."""
        lines = [f'{"parameter":34s} {"symbol":7s} {"start":>11s} {"estimate":>11s} '
                 f'{"95% CI +/-":>11s} {"rel":>7s}  status']
        for e in self.estimates.values():
            rel = e.relative_half_width
            rel_text = f'{rel:7.2%}' if math.isfinite(rel) else '    inf'
            status = f'identified ({e.source})' if e.identified else 'not claimed: ' + e.note
            if e.identified and e.note:
                status += '; ' + e.note
            lines.append(f'{e.name:34s} {e.symbol:7s} {e.start:11.5g} {e.value:11.5g} '
                         f'{e.half_width:11.3g} {rel_text}  {status}')
        for st in self.stages:
            lines.append(f'fit "{st.name}": {len(st.records)} record(s) '
                         f'({", ".join(st.records)}), {len(st.fitted)} parameter(s), '
                         f'RMS position error {st.rms_position * 1e3:.2f} mrad, '
                         f'{st.evaluations} simulations, {st.wall_time:.2f} s')
        if self.table_samples:
            lines.append(f'clutch characteristic: {self.table_samples} slipping samples, '
                         f'RMS normal-force error {self.table_rms:.1f} N')
        for key, value in self.derived.items():
            lines.append(f'{key}: {value:.6g}')
        lines.extend(self._uncertainty_lines())
        weak = [self.estimates[n] for n in self.weakly_identifiable()]
        if weak:
            lines.append('weakly identifiable (estimate not claimed, or claimed only as a '
                         'combination):')
            lines.extend(f'  {e.symbol}: {e.note}' for e in weak)
        return '\n'.join(lines)

    def _uncertainty_lines(self):
        lines = []
        for name, u in self.uncertainty().items():
            q = u['t_quantile']
            q_text = f'{q:.3f}' if not isinstance(q, dict) else \
                f'{min(q.values()):.3f} to {max(q.values()):.3f}'
            text = (f'95 % intervals of "{name}": {u["method"]}; blocks of '
                    f'{u["block_length_samples"]} samples ({u["blocks"]} blocks, residual '
                    f'autocorrelation time {u["autocorrelation_time_samples"]:g} samples), '
                    f't quantile {q_text}')
            if u.get('model_error'):
                text += f'; model error: {u["model_error"]}'
            lines.append(text + '; deterministic (no resampling, no seed)')
        return lines

    def params_yaml(self, header=''):
        """
        Render the identified parameters as a ROS params file (``/**: ros__parameters: model:``).

        :param header: extra comment text for the top of the file
        """
        stamp = datetime.datetime.now(datetime.timezone.utc).strftime('%Y-%m-%d %H:%M UTC')
        head = ['# Model parameters identified from recordings (identify), ' + stamp + '.']
        if self.sources:
            head.append('# Sources: ' + ', '.join(self.sources))
        head.extend('# ' + line for line in header.splitlines())
        head.append('# Estimates with 95 % confidence half-widths; "not claimed": the data do '
                    'not determine it to the threshold:')
        for e in self.estimates.values():
            state = 'identified' if e.identified else 'not claimed, ' + e.status
            head.append(f'#   {e.name} ({e.symbol}) = {e.value!r} +/- {e.half_width:.3g} '
                        f'[{state}]')
        head.extend('# ' + line for line in self._uncertainty_lines())
        body = '/**:\n  ros__parameters:\n    model:\n' + to_yaml(self.params, indent=6)
        return '\n'.join(head) + '\n' + body

    def write(self, path, header=''):
        """
        Write :meth:`params_yaml` to ``path``.

        :param path: output file
        :param header: extra comment text
        """
        Path(path).write_text(self.params_yaml(header))


# -- parameter helpers ---------------------------------------------------------

def _lookup(params, name):
    obj = params
    for part in name.split('.'):
        obj = getattr(obj, part)
    return obj


def _range(name):
    obj = ModelParams()
    parts = name.split('.')
    for part in parts[:-1]:
        obj = getattr(obj, part)
    return type(obj).__dataclass_fields__[parts[-1]].metadata['range']


class _Problem:
    """
    Residuals of records for parameters scaled by their starting values, z = p / p_start.

    The last rows are the prior, (z - 1) / prior_sigma: the starting values
    believed to within ``prior_sigma`` (relative, one standard deviation).
    """

    def __init__(self, records, base, start, names, options):
        self.records = records
        self.base = base
        self.names = tuple(names)
        self.scale = np.array([_lookup(start, name) for name in self.names], dtype=float)
        for i, name in enumerate(self.names):
            if self.scale[i] == 0.0:
                lo, hi = _range(name)
                self.scale[i] = 1e-3 * (hi if hi > 0.0 else lo)
        sens = base.sensors
        self.res = sens.encoder_resolution
        self.dt = sens.sample_period
        self.sigma_x = 1.0 / (self.res * math.sqrt(12.0))
        self.window = int(options['position_window'])
        self.v_window = int(options['velocity_window'])
        self.sigma_v = math.sqrt(2.0) * self.sigma_x / (self.v_window * self.dt)
        self.velocity_weight = float(options['velocity_weight'])
        self.prior_sigma = float(options['prior_sigma'])
        self.evaluations = 0
        self.block_length = self.window
        self.blocks = self.block_ids(self.window)

    def block_ids(self, length):
        """Return the block of every data residual row: runs of ``length`` samples per record."""
        ids, offset = [], 0
        for rec in self.records:
            n = rec.position.size - 1
            count = max(1, n // length)
            pos_blocks = np.minimum(np.arange(n) // length, count - 1)
            ids.append(offset + pos_blocks)
            if self.velocity_weight > 0.0:
                m = n // self.v_window
                ids.append(offset + np.minimum((np.arange(m) * self.v_window) // length,
                                               count - 1))
            offset += count
        return np.concatenate(ids)

    def position_series(self, res):
        """Split data residual rows into each record's position residuals, in time order."""
        out, offset = [], 0
        for rec in self.records:
            n = rec.position.size - 1
            out.append(res[offset:offset + n])
            offset += n
            if self.velocity_weight > 0.0:
                offset += n // self.v_window
        return out

    def z_of(self, params):
        return np.array([_lookup(params, name) for name in self.names]) / self.scale

    def params(self, z):
        changes = {name: float(v) for name, v in zip(self.names, z * self.scale)}
        return self.base.with_changes(**changes)

    def bounds(self):
        lo, hi = [], []
        for name, sc in zip(self.names, self.scale):
            a, b = _range(name)
            lo.append(min(a / sc, b / sc))
            hi.append(max(a / sc, b / sc))
        return np.array(lo), np.array(hi)

    def errors(self, params):
        """Return per record the simulated minus the measured position [rad]."""
        out = []
        for rec in self.records:
            sim_params = motor_bench_params(params) if rec.setup == 'motor' else params
            measured = rec.position + 0.5 / self.res
            sim = simulate_positions(sim_params, rec.voltage[:-1], measured[0])
            out.append(sim - measured[1:])
        return out

    def _windowed(self, err):
        m = err.size // self.window
        head = err[:m * self.window].reshape(m, self.window)
        head = head - head.mean(axis=1, keepdims=True)
        tail = err[m * self.window:]
        return np.concatenate([head.ravel(), tail - tail.mean()]) if tail.size else \
            head.ravel()

    def data_residuals(self, z):
        self.evaluations += 1
        parts = []
        for err in self.errors(self.params(z)):
            parts.append(self._windowed(err) / self.sigma_x)
            if self.velocity_weight > 0.0:
                full = np.concatenate([[0.0], err])
                m = err.size // self.v_window
                span = self.v_window * self.dt
                vel = np.diff(full[np.arange(m + 1) * self.v_window]) / span
                parts.append(self.velocity_weight * vel / self.sigma_v)
        return np.concatenate(parts)

    def residuals(self, z):
        data = self.data_residuals(z)
        # A candidate that makes the simulation blow up is merely very bad.
        data = np.where(np.isfinite(data), data, 1e6)
        return np.concatenate([data, (z - 1.0) / self.prior_sigma])

    def rms_position(self, z):
        errs = [self._windowed(e) for e in self.errors(self.params(z))]
        return float(np.sqrt(np.mean(np.concatenate(errs) ** 2)))

    def central_jacobian(self, z, step, lo, hi):
        """Return the data Jacobian by central differences with a relative step."""
        jac = None
        for i in range(z.size):
            h = step * max(abs(z[i]), 1e-3)
            up, down = z.copy(), z.copy()
            up[i] = min(z[i] + h, hi[i])
            down[i] = max(z[i] - h, lo[i])
            col = (self.data_residuals(up) - self.data_residuals(down)) / (up[i] - down[i])
            if jac is None:
                jac = np.empty((col.size, z.size))
            jac[:, i] = col
        return jac


def _posterior(prob, z, lo, hi, steps):
    """
    Return the posterior covariance of z: the data's robust information plus the prior's.

    The simulated motion depends on the parameters smoothly only above a
    sub-step's worth of stick or breakaway timing (and in the actuator the worm
    shaft sticks and slips against the link at every reversal), so a derivative
    over a small step can be steep by accident and make a parameter look
    determined. The data covariance is computed with central differences over
    each relative step in ``steps``; each parameter keeps the wider variance
    (the correlations come from the widest step).

    The blocks of the sandwich (:mod:`~clutch_actuator.identification.uncertainty`)
    are ``BLOCK_FACTOR`` times the residuals' autocorrelation time long, at
    least one position window; the t quantile has G - 1 degrees of freedom.

    :return: (posterior covariance, data share of each parameter's information:
        1 - posterior variance / prior variance, t quantile, dict of the settings)
    """
    res = prob.data_residuals(z)
    series = prob.position_series(res)
    tau = unc.autocorrelation_time(series)
    length = unc.block_length(series, min_length=prob.window)
    prob.block_length = length
    prob.blocks = prob.block_ids(length)
    variances, cov_d, used, dof = None, None, 0, None
    newton = np.zeros(z.size)
    prior_info = np.eye(z.size) / prob.prior_sigma ** 2
    for step in steps:
        jac = prob.central_jacobian(z, step, lo, hi)
        # The Gauss-Newton step left from the solution: what the optimizer did not finish.
        grad = jac.T @ res + prior_info @ (z - 1.0)
        left = -np.linalg.pinv(jac.T @ jac + prior_info, hermitian=True) @ grad
        newton = np.maximum(newton, np.abs(left))
        cov_d, used = unc.sandwich(jac, res, prob.blocks)
        var = np.abs(np.diag(cov_d))
        variances = var if variances is None else np.maximum(variances, var)
        eff = unc.effective_blocks(jac, prob.blocks)
        dof = eff if dof is None else np.minimum(dof, eff)
    corr = unc.correlation(cov_d)
    cov_d = corr * np.sqrt(np.outer(variances, variances))
    info = np.linalg.pinv(cov_d, hermitian=True)
    prior = np.eye(z.size) / prob.prior_sigma ** 2
    post = np.linalg.pinv(info + prior, hermitian=True)
    share = 1.0 - np.diag(post) * prob.prior_sigma ** 2
    q = unc.quantile(dof)
    settings = {'method': 'block sandwich on the least-squares Jacobian (cluster-robust), '
                          'Student t on the blocks informing each parameter, widest of the '
                          'central-difference steps',
                'block_length_samples': int(length),
                'autocorrelation_time_samples': round(tau, 2), 'blocks': int(used),
                'effective_blocks': {n: round(float(g), 1) for n, g in zip(prob.names, dof)},
                't_quantile': {n: round(float(v), 4) for n, v in zip(prob.names, q)},
                'jacobian_steps': list(steps),
                'prior_sigma': prob.prior_sigma, 'deterministic': True}
    settings['unconverged_step'] = {n: float(v) for n, v in zip(prob.names, newton)}
    return post, share, q, settings


def _fit_stage(stage_name, records, current, start, names, options):
    """
    Fit ``names`` on ``records`` from ``current``, with the prior centred on ``start``.

    :return: (parameters, dict name -> (value, half_width, identified, note), Stage)
    """
    t0 = time.perf_counter()
    prob = _Problem(records, current, start, names, options)
    lo, hi = prob.bounds()
    z0 = np.clip(prob.z_of(current), lo, hi)
    sol = least_squares(prob.residuals, z0, bounds=(lo, hi), method='trf',
                        diff_step=options['diff_step'], x_scale=1.0,
                        max_nfev=options['max_nfev'])
    post, share, q, settings = _posterior(prob, sol.x, lo, hi, options['ci_steps'])
    dof = np.array([settings['effective_blocks'][n] for n in names])
    left = np.array([settings['unconverged_step'][n] for n in names])
    std = np.sqrt(np.abs(np.diag(post)))
    value = sol.x * prob.scale
    # The statistical half-width and, in quadrature, the step the fit left undone.
    half = np.sqrt((q * std) ** 2 + left ** 2) * np.abs(prob.scale)
    with np.errstate(divide='ignore', invalid='ignore'):
        rel = np.where(value != 0.0, half / np.abs(value), np.inf)
        corr = post / np.outer(std, std)
    out = {}
    for i, name in enumerate(names):
        narrow = bool(rel[i] <= options['max_relative_ci'])
        ok = narrow and dof[i] >= options['min_effective_blocks']
        note = ''
        if narrow and not ok:
            note = (f'weakly identifiable from the {stage_name} records: about {dof[i]:.0f} '
                    f'independent stretches of {prob.block_length} samples inform it (at '
                    f'least {options["min_effective_blocks"]:g} needed), so the interval '
                    'from the local derivatives is not trusted (the estimate of the fit, '
                    'not claimed)')
        elif not ok and share[i] < 0.5:
            note = (f'not identifiable from the {stage_name} records: they hardly inform it '
                    f'(the starting value, believed within +/-{prob.prior_sigma:.0%}, sets '
                    f'{1.0 - share[i]:.0%} of the estimate)')
        elif not ok:
            note = (f'weakly identifiable from the {stage_name} records: 95 % half-width '
                    f'{rel[i]:.0%} of the value, above {options["max_relative_ci"]:.0%} '
                    '(the estimate of the fit, not claimed)')
        linked = _correlation_note(list(names), i, corr)
        if linked:
            note = note + '; ' + linked if note else linked
        out[name] = (float(value[i]), float(half[i]), ok, note)
    settings['correlation'] = {'parameters': list(names), 'matrix': np.round(corr, 4).tolist()}
    stage = Stage(stage_name, tuple(r.name for r in records), tuple(names),
                  tuple(n for n in names if not out[n][2]), prob.rms_position(sol.x),
                  prob.evaluations, time.perf_counter() - t0, corr, settings)
    return prob.params(sol.x), out, stage


DEFAULT_OPTIONS = {'max_relative_ci': 0.05, 'prior_sigma': 0.5, 'position_window': 200,
                   'velocity_window': 10, 'velocity_weight': 0.0, 'diff_step': 1e-2,
                   'ci_steps': (0.02, 0.05, 0.2), 'max_nfev': 60, 'joint': True,
                   'min_effective_blocks': 15.0}


def fit_free_motion(records, params=None, names=FREE_MOTION_PARAMETERS, **options):
    """
    Identify the free-motion parameters from open-loop records.

    With motor-alone records: the motor's parameters from them, then the worm
    shaft's from the actuator records with the motor's fixed, then all of them
    together from every record (``joint``), whose posterior gives the
    intervals. Without: the motor's parameters from the actuator records,
    lumped with the worm shaft's, which keep their starting values.

    :param records: list of :class:`Record` (``actuator`` and/or ``motor`` setup)
    :param params: :class:`ModelParams` with the known parameters and the
        starting values (default: the defaults)
    :param names: dotted names to identify, some of :data:`FREE_MOTION_PARAMETERS`
    :param options: ``max_relative_ci`` (0.05: claim a parameter when its 95 %
        half-width is at most this fraction of its value), ``prior_sigma`` (0.5:
        the starting values are believed within 50 %, one standard deviation),
        ``position_window`` (200 samples), ``velocity_window`` (10),
        ``velocity_weight`` (0: positions only), ``diff_step`` (0.01),
        ``ci_steps`` ((0.02, 0.05, 0.2)), ``max_nfev`` (60 per fit), ``joint`` (True),
        ``min_effective_blocks`` (15: claim only a parameter that many independent
        blocks inform)
    :return: (parameters, dict name -> :class:`Estimate`, list of :class:`Stage`)
    """
    opts = dict(DEFAULT_OPTIONS)
    unknown_opts = sorted(set(options) - set(opts))
    if unknown_opts:
        raise IdentificationError(f'unknown option {unknown_opts[0]!r}: expected some of '
                                  f'{", ".join(sorted(opts))}')
    opts.update(options)
    params = params or ModelParams()
    unknown = [n for n in names if n not in SYMBOLS]
    if unknown:
        raise IdentificationError(f'cannot identify {unknown[0]!r}: expected some of '
                                  f'{", ".join(FREE_MOTION_PARAMETERS)}')
    motor_recs = [r for r in records if r.setup == 'motor']
    act_recs = [r for r in records if r.setup == 'actuator']
    if not records:
        raise IdentificationError('no free-motion record to identify from')
    motor_names = [n for n in names if n in MOTOR_PARAMETERS]
    worm_names = [n for n in names if n in WORM_PARAMETERS]
    current, raw, stages, sources = params, {}, [], {}

    def run(stage, recs, stage_names, source):
        nonlocal current
        current, out, st = _fit_stage(stage, recs, current, params, stage_names, opts)
        stages.append(st)
        raw.update(out)
        sources.update({n: source(n) for n in stage_names})

    if motor_recs and motor_names:
        run('motor alone', motor_recs, motor_names, lambda n: 'motor alone')
    if act_recs:
        if motor_recs and worm_names:
            run('actuator', act_recs, worm_names, lambda n: 'actuator')
        elif not motor_recs and motor_names:
            run('actuator', act_recs, motor_names,
                lambda n: 'actuator' if n == 'motor.inertia' else 'actuator, lumped')
    if motor_recs and act_recs and opts['joint'] and motor_names + worm_names:
        run('joint', motor_recs + act_recs, motor_names + worm_names,
            lambda n: 'motor alone' if n in MOTOR_PARAMETERS else 'actuator, motor alone')
    results = {}
    for name in names:
        start = float(_lookup(params, name))
        if name in raw:
            value, half, ok, note = raw[name]
            source = sources[name]
            if ok and source == 'actuator, lumped':
                lumped = ('includes the share of the worm shaft referred to the motor (the '
                          'worm shaft keeps its starting values); a motor-alone record '
                          'separates them')
                note = note + '; ' + lumped if note else lumped
            results[name] = Estimate(name, SYMBOLS[name], value, start, half, ok,
                                     source if ok else '', note)
            continue
        if name in WORM_PARAMETERS and act_recs:
            why = ('in free motion the friction of the worm shaft only adds to that of the '
                   'motor (stiff link); separating them needs a motor-alone record')
        else:
            why = 'no record informs it (' + ('no actuator record' if name in WORM_PARAMETERS
                                              else 'no motor record') + ')'
        results[name] = Estimate(name, SYMBOLS[name], start, start, math.inf, False, '',
                                 why + ': kept at the starting value')
    return current, results, stages


# -- clutch characteristic --------------------------------------------------------

def _basis(stroke, xs):
    """Return the matrix of F_n(x_p) per unit table value: hat functions, last one extended."""
    n = xs.size
    phi = np.zeros((stroke.size, n))
    for k in range(n):
        unit = np.zeros(n)
        unit[k] = 1.0
        phi[:, k] = np.interp(stroke, xs, unit)
    beyond = stroke > xs[-1]
    if np.any(beyond):
        u = (stroke[beyond] - xs[-1]) / (xs[-1] - xs[-2])
        phi[beyond, :] = 0.0
        phi[beyond, -1] = 1.0 + u
        phi[beyond, -2] = -u
    phi[stroke <= 0.0, :] = 0.0
    return phi


def _output_acceleration(speed, dt):
    """Return d(speed)/dt from a Savitzky-Golay filter (cubic, about 51 ms) [rad/s^2]."""
    from scipy.signal import savgol_filter
    n = min(ACCELERATION_WINDOW, speed.size if speed.size % 2 else speed.size - 1)
    if n < 5:
        return np.gradient(speed, dt) if speed.size > 1 else np.zeros_like(speed)
    return savgol_filter(speed, n, 3, deriv=1, delta=dt, mode='interp')


def fit_clutch_table(engagements, params=None, min_slip=1.0, max_relative_ci=0.05,
                     min_samples=MIN_ENGAGEMENT_SAMPLES, hub_inertia_sigma=HUB_INERTIA_SIGMA):
    """
    Fit the normal-force table F_n(x_p) at the table's stroke points from engagement data.

    Samples past the kiss point (x_p > 0) with |slip| >= ``min_slip`` give
    F_n = |T_c| / (mu R_c) (eq. 11 with the configured mu and R_c); the table
    values are the linear least-squares solution of F_n(x_p) = sum_k f_k
    phi_k(x_p) with f_0 = 0 at the kiss point.

    **The hub's inertia.** The transducer sits on the output shaft behind the
    clutch hub, so it reads T_c - J_o dw_o/dt (``drivetrain.output_inertia``);
    when the output speed is recorded the clutch torque is taken as the
    reading plus J_o times the output's acceleration (Savitzky-Golay
    derivative). In a launch that is 1 % of the torque, 80 half-widths of the
    old interval.

    **Intervals** (:mod:`~clutch_actuator.identification.uncertainty`): the
    block sandwich over blocks of the residuals' own correlation length, with
    Student's t quantile, plus model-error terms: J_o is an estimated
    parameter, believed within ``hub_inertia_sigma`` (one standard deviation,
    relative), so each value's variance includes (sigma * delta)^2, delta being
    what the inertia correction moved it; and a stroke with a systematic error
    bound (``stroke_error``, from the encoder) adds what the fit moves when
    every stroke is at that bound, in full, to the half-width (in quadrature).
    A point without enough data next to it, or whose 95 % half-width exceeds
    ``max_relative_ci`` of its value, is held at its starting value and
    reported weakly identifiable.

    :param engagements: list of :class:`EngagementRecord`
    :param params: :class:`ModelParams` (stroke points, mu, R_c, J_o, starting table)
    :param min_slip: smallest slip speed taken as slipping [rad/s]
    :param max_relative_ci: see above
    :param min_samples: fewest usable samples
    :param hub_inertia_sigma: relative uncertainty of ``drivetrain.output_inertia``
    :return: (parameters with the table replaced, dict name -> :class:`Estimate`,
        RMS normal-force error [N], number of samples used, dict describing the
        interval method and its settings)
    """
    params = params or ModelParams()
    c = params.clutch
    xs = np.asarray(c.stroke_points, float)
    start = np.asarray(c.normal_force_points, float)
    g1 = c.friction_coefficient * c.radius
    j_hub = params.drivetrain.output_inertia
    dt = params.sensors.sample_period
    strokes, shifted, forces, shifts, lengths = [], [], [], [], []
    corrected = 0
    for eng in engagements:
        keep = eng.stroke > 0.0
        if eng.slip is not None:
            keep &= np.abs(eng.slip) >= min_slip
        measured = np.abs(eng.torque) / g1
        force = measured
        if eng.output_speed is not None and j_hub > 0.0:
            clutch = eng.torque + j_hub * _output_acceleration(eng.output_speed, dt)
            force = np.abs(clutch) / g1
            corrected += 1
        strokes.append(eng.stroke[keep])
        shifted.append(eng.stroke[keep] + eng.stroke_error)
        forces.append(force[keep])
        shifts.append((force - measured)[keep])
        lengths.append(int(keep.sum()))
    x = np.concatenate(strokes) if strokes else np.zeros(0)
    f = np.concatenate(forces) if forces else np.zeros(0)
    shift = np.concatenate(shifts) if shifts else np.zeros(0)
    x_shifted = np.concatenate(shifted) if shifted else np.zeros(0)
    max_stroke_error = max((e.stroke_error for e in engagements), default=0.0)
    if x.size < min_samples:
        raise IdentificationError(
            f'engagement data: {x.size} slipping samples past the kiss point, at least '
            f'{min_samples} needed (is the clutch slipping, |slip| >= {min_slip} rad/s?)')
    phi = _basis(x, xs)
    free = [k for k in range(1, xs.size) if np.count_nonzero(phi[:, k] > 0.05) >= 5]
    held = {k: math.inf for k in range(1, xs.size) if k not in free}
    nodata = set(held)
    values = start.copy()
    half = np.full(xs.size, math.inf)
    half[0] = 0.0
    rms = math.nan
    info = {}
    corr = np.eye(0)
    while free:
        fixed = [k for k in range(xs.size) if k not in free]
        rhs = f - phi[:, fixed] @ values[fixed]
        a = phi[:, free]
        sol, *_ = np.linalg.lstsq(a, rhs, rcond=None)
        resid = rhs - a @ sol
        pieces = np.split(resid, np.cumsum(lengths)[:-1])
        length = unc.block_length(pieces)
        blocks = unc.block_ids(lengths, length)
        cov, used = unc.sandwich(a, resid, blocks)
        moved, *_ = np.linalg.lstsq(a, shift, rcond=None)
        dof = unc.effective_blocks(a, blocks)
        q = unc.quantile(dof)
        # The same data with every stroke at the end of its error bound.
        phi_s = _basis(x_shifted, xs)
        sol_s, *_ = np.linalg.lstsq(phi_s[:, free], f - phi_s[:, fixed] @ values[fixed],
                                    rcond=None)
        hw = np.sqrt((q ** 2) * np.abs(np.diag(cov)) +
                     (1.96 * hub_inertia_sigma * moved) ** 2 + (sol_s - sol) ** 2)
        values[free] = sol
        half[free] = hw
        rms = math.sqrt(float(resid @ resid) / x.size)
        corr = unc.correlation(cov)
        table_names = [f'{TABLE}[{k}]' for k in free]
        info = {'method': 'block sandwich (cluster-robust least squares), Student t on the '
                          'blocks informing each point',
                'block_length_samples': int(length),
                'autocorrelation_time_samples': round(unc.autocorrelation_time(pieces), 2),
                'blocks': int(used),
                'effective_blocks': {n: round(float(g), 1) for n, g in zip(table_names, dof)},
                't_quantile': {n: round(float(v), 4) for n, v in zip(table_names, q)},
                'model_error': (f'hub inertia correction ({corrected} of '
                                f'{len(engagements)} engagement(s)), J_o believed within '
                                f'{hub_inertia_sigma:.0%}; ' + (
                                    f'stroke error bound up to {max_stroke_error * 1e6:.2f} '
                                    'um (stroke from the encoder) added in full'
                                    if max_stroke_error > 0.0 else 'stroke measured')),
                'deterministic': True}
        with np.errstate(divide='ignore', invalid='ignore'):
            rel = np.where(sol != 0.0, hw / np.abs(sol), np.inf)
        worst = int(np.argmax(rel))
        if rel[worst] <= max_relative_ci:
            break
        k = free.pop(worst)
        held[k] = float(rel[worst])
        values[k] = start[k]
    names = [f'{TABLE}[{k}]' for k in free]
    estimates = {}
    for k in range(1, xs.size):
        name = f'{TABLE}[{k}]'
        symbol = f'F_n({xs[k] * 1e3:g} mm)'
        if k in held:
            if k in nodata:
                why = 'not identifiable: no slipping data near this stroke'
            elif math.isinf(held[k]):
                why = (f'weakly identifiable: the residuals are correlated over '
                       f'{info["block_length_samples"]} samples, too few independent blocks '
                       'for an interval')
            else:
                why = (f'weakly identifiable: 95 % half-width {held[k]:.0%} of the value, '
                       f'above {max_relative_ci:.0%}')
            estimates[name] = Estimate(name, symbol, float(start[k]), float(start[k]),
                                       math.inf, False, '', why + ': held at the start value')
        else:
            i = free.index(k)
            note = _correlation_note(names, i, corr)
            estimates[name] = Estimate(name, symbol, float(values[k]), float(start[k]),
                                       float(half[k]), True, 'engagement', note)
    if np.any(np.diff(values) <= 0.0):
        k = int(np.flatnonzero(np.diff(values) <= 0.0)[0]) + 1
        raise IdentificationError(
            f'engagement data: the fitted normal force does not increase with the stroke '
            f'({values[k - 1]:.1f} N at {xs[k - 1] * 1e3:g} mm, {values[k]:.1f} N at '
            f'{xs[k] * 1e3:g} mm); check the stroke and torque signals')
    new = params.with_changes(**{TABLE: tuple(float(v) for v in values)})
    info['correlation'] = {'parameters': names, 'matrix': np.round(corr, 4).tolist()}
    return new, estimates, rms, int(x.size), info


def _correlation_note(names, i, corr, limit=None):
    """Return a note naming the parameters correlated with ``names[i]`` beyond ``limit``."""
    limit = HIGH_CORRELATION if limit is None else limit
    if corr.size == 0:
        return ''
    others = [(names[j], corr[i, j]) for j in range(len(names))
              if j != i and abs(corr[i, j]) > limit]
    if not others:
        return ''
    text = ', '.join(f'{SYMBOLS.get(n, n)} ({r:+.2f})' for n, r in others)
    return (f'correlated with {text}: the data determine a combination; the interval '
            'accounts for it')


# -- everything ------------------------------------------------------------------

def identify(records=(), engagements=(), params=None, names=FREE_MOTION_PARAMETERS,
             min_slip=1.0, sources=(), **options):
    """
    Identify the plant parameters from free-motion records and engagement data.

    :param records: list of :class:`Record`
    :param engagements: list of :class:`EngagementRecord`
    :param params: known parameters and starting values (default: the defaults)
    :param names: free-motion parameters to identify
    :param min_slip: see :func:`fit_clutch_table`
    :param sources: labels of the data (bag paths) for the report and the YAML
    :param options: see :func:`fit_free_motion`
    :return: :class:`Identification`
    """
    t0 = time.perf_counter()
    params = params or ModelParams()
    records, engagements = list(records), list(engagements)
    if not records and not engagements:
        raise IdentificationError('nothing to identify from: no free-motion record and no '
                                  'engagement data')
    estimates, stages, methods = {}, [], {}
    current = params
    if records:
        current, estimates, stages = fit_free_motion(records, current, names, **options)
    table_rms, table_n = None, 0
    if engagements:
        current, table, table_rms, table_n, table_info = fit_clutch_table(
            engagements, current, min_slip, options.get('max_relative_ci', 0.05))
        estimates.update(table)
        methods['clutch characteristic'] = table_info
    derived = {}
    if records:
        c_pos, c_neg = motor_referred_coulomb(current)
        ng = current.kinematics.conversion_ratio
        derived = {
            'motor-referred Coulomb level T_c+ [N*m]': c_pos,
            'motor-referred Coulomb level T_c- [N*m]': c_neg,
            'motor-referred breakaway T_fs [N*m]': (current.motor.friction.breakaway +
                                                    current.plate.friction.breakaway / ng),
            'motor-referred viscous b [N*m*s/rad]': (current.motor.friction.viscous +
                                                     current.plate.friction.viscous / ng ** 2),
        }
    return Identification(current, estimates, stages, derived, table_rms, table_n,
                          time.perf_counter() - t0, tuple(sources), methods)


def _as_record(data, setup, name, sample_period):
    if isinstance(data, Record):
        return data
    if isinstance(data, dict):
        return make_record(data.get('t'), data.get('voltage'), data.get('position'), setup,
                           name, sample_period, data.get('velocity'))
    try:
        t, voltage, position, *rest = data
    except (TypeError, ValueError):
        raise IdentificationError(f'{name}: expected (t, voltage, position[, velocity]) or a '
                                  'dict with those keys') from None
    return make_record(t, voltage, position, setup, name, sample_period,
                       rest[0] if rest else None)


def _as_engagement(data, name):
    if isinstance(data, EngagementRecord):
        return data
    if isinstance(data, dict):
        return make_engagement(data.get('stroke'), data.get('torque'), data.get('slip'), name,
                               data.get('output_speed'), data.get('stroke_error', 0.0))
    try:
        stroke, torque, *rest = data
    except (TypeError, ValueError):
        raise IdentificationError(f'{name}: expected (stroke, torque[, slip]) or a dict with '
                                  'those keys') from None
    return make_engagement(stroke, torque, rest[0] if rest else None, name)


def identify_from_arrays(t, voltage, position, velocity=None, params=None, setup='actuator',
                         bench=None, engagement=None, **options):
    """
    Identify from arrays, without ROS: one open-loop record, optionally more data.

    :param t: sample times [s]
    :param voltage: voltage command of each sample, held until the next [V]
    :param position: encoder position of each sample [rad]
    :param velocity: differenced encoder velocity [rad/s] (optional, checked only)
    :param params: known parameters and starting values (default: the defaults)
    :param setup: ``actuator`` or ``motor`` for this record
    :param bench: a motor-alone record: (t, voltage, position[, velocity]) or a
        dict with those keys
    :param engagement: engagement data, (stroke, torque[, slip]) or a dict with
        ``stroke``, ``torque``, ``slip``, or a list of those
    :param options: ``names``, ``min_slip`` and the options of :func:`fit_free_motion`
    :return: :class:`Identification`
    """
    params = params or ModelParams()
    dt = params.sensors.sample_period
    records = [_as_record((t, voltage, position, velocity), setup, 'record', dt)]
    if bench is not None:
        records.append(_as_record(bench, 'motor', 'motor-alone record', dt))
    engagements = []
    if engagement is not None:
        items = engagement if isinstance(engagement, list) else [engagement]
        engagements = [_as_engagement(item, f'engagement {i + 1}')
                       for i, item in enumerate(items)]
    return identify(records, engagements, params, **options)


__all__ = ['EngagementRecord', 'Estimate', 'FREE_MOTION_PARAMETERS', 'Identification',
           'IdentificationError', 'MOTOR_PARAMETERS', 'Record', 'SETUPS', 'SYMBOLS', 'Stage',
           'WORM_PARAMETERS', 'fit_clutch_table', 'fit_free_motion', 'identify',
           'identify_from_arrays', 'make_engagement', 'make_record', 'simulate_positions',
           'stroke_error_from_encoder', 'stroke_from_encoder']
