# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The closed loop without ROS: plant, controller and supervisor in one process.

:func:`simulate` runs a scenario (:mod:`clutch_actuator.core.experiments`) with
the same code the nodes run, in the order the graph runs it in lockstep, sample
for sample:

1. the plant's sample ``n`` (stamped ``n * dt``; sample 0 is the state at rest);
2. the supervisor: the commands due at that stamp, then
   :meth:`Supervisor.step`, then the targets its
   :class:`~clutch_actuator.core.targets.TargetCadence` sends (a TCU cycle ahead)
   into the controller's :class:`~clutch_actuator.core.targets.TargetBook`
   (``free_motion``: the scenario's reference, one sample ahead, as its driver
   node sends it);
3. the controller: :meth:`SlidingModeController.cycle` on the reference the book
   interpolates at the stamp (motor_off, the law (28)-(35), the last check);
4. the plant: :meth:`ClutchPlant.step` with that voltage (0 V if beyond the
   plant's supply, as the actuator node's command check), eqs (2)-(15).

Every time goes through integer nanoseconds as a message stamp does, so the
series, the KPIs and the statuses are those of
:func:`clutch_actuator.scenarios.run_scenario` (``test_closed_loop`` compares
them). Parameters resolve as the graph's nodes resolve them: the defaults, the
params file's ``/**`` block and each node's own block (``/clutch/plant_sim``,
``/clutch/controller``, ``/clutch/supervisor``), the scenario's overrides, then
``overrides``, where a plain name (``model.clutch.friction_coefficient``) goes
to every node that reads it and ``plant_sim:model.clutch.friction_coefficient``
(ROS's ``-p node:name:=value``) to that node alone: a robustness study perturbs
the plant while the controller and the supervisor keep the nominal values.

No rclpy: this module and everything it imports run in a process pool or on a
Dask worker.
"""

from dataclasses import dataclass, fields
import difflib
import math
import time

from clutch_actuator.core import kpi
from clutch_actuator.core.config import (
    ConfigError, default_config_path, describe, effective_entries, model_params_from_values,
    params_file_entries)
from clutch_actuator.core.controller import ControllerGains, SlidingModeController
from clutch_actuator.core.errors import ParameterError
from clutch_actuator.core.experiments import SCENARIOS
from clutch_actuator.core.overrides import FACTOR, NODES, split_name  # noqa: F401 (names)
from clutch_actuator.core.plant import ClutchPlant, SLIPPING
from clutch_actuator.core.supervisor import (
    Command, Measurement, State, Supervisor, SupervisorConfig)
from clutch_actuator.core.targets import TargetBook, TargetCadence
from clutch_actuator.core.tcu import TcuConfig
from clutch_actuator.core.timebase import sec_to_ns
import numpy as np

NAMESPACE = '/clutch'

TARGET_PERIOD = 0.01
"""The supervisor's ``target_period`` default [s] (its node setting; TCU cycle)."""

CONTROL_RATE = 1000.0
"""The controller's ``rate`` default [Hz]."""

AMPLIFICATION_MIN_SAMPLES = 20
"""Quasi-static slipping samples needed for :func:`amplification_ratio`."""


@dataclass(frozen=True)
class ParamInfo:
    """One parameter the closed loop takes: its name as in the params file, and its bounds."""

    name: str
    default: object
    low: object
    high: object
    unit: str
    description: str
    kind: str           # 'float', 'int', 'bool', 'list' or 'str'
    nodes: tuple        # the nodes that read it


def _kind(value):
    if isinstance(value, bool):
        return 'bool'
    if isinstance(value, int):
        return 'int'
    if isinstance(value, float):
        return 'float'
    if isinstance(value, (tuple, list)):
        return 'list'
    return 'str'


def parameter_table():
    """
    Return every parameter the closed loop takes: {name: :class:`ParamInfo`}.

    ``model.*`` (every node reads the model), ``controller.*`` (the gains),
    ``supervisor.*`` and ``tcu.*`` (its settings) and ``target_period`` (the
    supervisor's TCU cycle); names, units and ranges as in
    ``config/clutch_actuator.yaml``.
    """
    table = {}
    for row in describe():
        lo, hi = row['range'] if row['range'] else (None, None)
        table['model.' + row['name']] = ParamInfo(
            'model.' + row['name'], row['value'], lo, hi, row['unit'], row['description'],
            _kind(row['value']), NODES)
    for cls, prefix, node in ((ControllerGains, 'controller.', 'controller'),
                              (SupervisorConfig, 'supervisor.', 'supervisor')):
        default = cls()
        for f in fields(cls):
            lo, hi, unit = cls.RANGES[f.name]
            value = getattr(default, f.name)
            table[prefix + f.name] = ParamInfo(prefix + f.name, value, lo, hi, unit,
                                               f'{node} setting {f.name}', _kind(value), (node,))
    default = TcuConfig()
    for f in fields(TcuConfig):
        value = getattr(default, f.name)
        lo, hi, unit = TcuConfig.RANGES.get(f.name, (None, None, TcuConfig.UNITS.get(f.name)))
        table['tcu.' + f.name] = ParamInfo('tcu.' + f.name, value, lo, hi, unit,
                                           f'supervisor TCU setting {f.name}', _kind(value),
                                           ('supervisor',))
    table['target_period'] = ParamInfo(
        'target_period', TARGET_PERIOD, 1e-4, 0.1, 's',
        'TCU cycle: the supervisor sends a position target every this long, one cycle ahead',
        'float', ('supervisor',))
    return table


def check_overrides(overrides, table=None):
    """
    Check override names against the table; return {key: (node or None, name, factor)}.

    :raises ConfigError: an unknown name (with the closest known one) or node, a
        node that does not read the parameter, a factor on a parameter that is no
        number or list of numbers
    :raises ParameterError: a factor that is not a positive, finite number
    """
    table = parameter_table() if table is None else table
    out = {}
    for key in overrides or {}:
        node, name, factor = split_name(str(key))
        if name not in table:
            close = difflib.get_close_matches(name, list(table), n=1)
            hint = f'; did you mean {close[0]}?' if close else ''
            raise ConfigError(f'unknown parameter {name!r}{hint} (names as in the params file: '
                              f'model.*, controller.*, supervisor.*, tcu.*, target_period)')
        if node is not None and node not in NODES:
            raise ConfigError(f'{key!r}: unknown node {node!r} (one of {", ".join(NODES)})')
        if node is not None and node not in table[name].nodes:
            raise ConfigError(f'{key!r}: {node} does not read {name} (read by '
                              f'{", ".join(table[name].nodes)})')
        if factor:
            value = overrides[key]
            if table[name].kind not in ('float', 'list'):
                raise ConfigError(f'{key!r}: a factor scales a number or a list of numbers; '
                                  f'{name} is {table[name].kind}')
            if isinstance(value, bool) or not isinstance(value, (int, float)) or \
                    not (math.isfinite(value) and value > 0):
                raise ParameterError(key, value, 'a positive, finite factor')
        out[key] = (node, name, factor)
    return out


def _coerce(info, value):
    """Return ``value`` as the parameter's type where that loses nothing (5.0 -> 5)."""
    if info.kind == 'int' and isinstance(value, float) and value.is_integer():
        return int(value)
    if info.kind == 'float' and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if info.kind == 'list' and isinstance(value, (tuple, list)):
        return [float(v) for v in value]
    return value


def node_values(params_file=None, overrides=None, scenario=None):
    """
    Return {node: {name: value}} as the graph's nodes would declare them.

    :param params_file: ROS params file (None: the packaged config)
    :param overrides: {key: value}, keys as :func:`check_overrides` takes them; a
        factor (``name*``) applies after every value set
    :param scenario: a :class:`~clutch_actuator.core.experiments.Scenario` whose
        ``overrides`` apply before ``overrides``
    :raises ConfigError: unreadable params file, unknown override name
    """
    table = parameter_table()
    checked = check_overrides(overrides, table)
    entries = params_file_entries(str(params_file or default_config_path()))
    values = {}
    for node in NODES:
        mine = {name: info.default for name, info in table.items() if node in info.nodes}
        for name, entry in effective_entries(entries, f'{NAMESPACE}/{node}').items():
            if name in mine:
                mine[name] = entry.value
        if scenario is not None:
            for name, value in scenario.overrides.get(node, {}).items():
                if name in mine:
                    mine[name] = value
        for key, (only, name, factor) in checked.items():
            if name in mine and only in (None, node) and not factor:
                mine[name] = _coerce(table[name], overrides[key])
        for key, (only, name, factor) in checked.items():
            # Factors last: they scale whatever the node would take.
            if name in mine and only in (None, node) and factor:
                base, k = mine[name], float(overrides[key])
                mine[name] = [float(v) * k for v in base] if isinstance(base, (list, tuple)) \
                    else float(base) * k
        values[node] = mine
    return values


def _settings(cls, prefix, values):
    return cls(**{f.name: values[prefix + f.name] for f in fields(cls)})


@dataclass
class ClosedLoopResult:
    """What :func:`simulate` returns."""

    metrics: dict       # KPIs (core.kpi), final_state, engaged_time_s, ... (see simulate)
    series: dict        # numpy arrays, one value per sample
    statuses: list      # (t, state, kiss_point_detected, detail), as the node publishes them
    heat_wear: object = None    # the clutch's HeatWearState at the end (for the next run)
    learnt: object = None       # the supervisor's LearntState at the end (for the next run)


def wire_time(t):
    """Return ``t`` [s] as it arrives in a message stamp: rounded to the nanosecond."""
    return sec_to_ns(t) / 1_000_000_000        # as pair_to_sec: the float nearest


class ClosedLoop:
    """
    The plant, controller and supervisor of one scenario, stepped sample by sample.

    >>> loop = ClosedLoop('launch')
    >>> while loop.step():
    ...     pass
    """

    def __init__(self, scenario, overrides=None, params_file=None, heat_wear=None,
                 learnt=None):
        """
        Resolve the parameters and build the three cores.

        :param scenario: a scenario name or :class:`Scenario`
        :param heat_wear: a :class:`~clutch_actuator.core.plant.HeatWearState` the plant's
            clutch starts from (the end of the previous scenario of a series), or None
        :param learnt: the supervisor's :class:`~clutch_actuator.core.adaptation.LearntState`
            to start from (torque mode: what the previous run of a series learnt), or None
        :raises ConfigError: unknown scenario, parameter or node; unreadable params file
        :raises ParameterError: a value out of range or of the wrong type
        :raises DesignError: a design violating condition (22) without
            ``model.allow_self_locking``
        """
        if isinstance(scenario, str):
            if scenario not in SCENARIOS:
                raise ConfigError(f'unknown scenario {scenario!r} (one of '
                                  f'{", ".join(SCENARIOS)})')
            scenario = SCENARIOS[scenario]
        self.scenario = scenario
        values = node_values(params_file, overrides, scenario)
        self.values = values
        self.plant_params = model_params_from_values(values['plant_sim'])
        self.plant = ClutchPlant(self.plant_params)
        if heat_wear is not None:
            self.plant.reset(heat_wear=heat_wear)
        self.dt = self.plant_params.sensors.sample_period
        self.dt_ns = sec_to_ns(self.dt)
        self.kt = self.plant_params.motor.torque_constant
        self.v_limit = self.plant_params.motor.supply_voltage
        self.ctl = SlidingModeController(model_params_from_values(values['controller']),
                                         _settings(ControllerGains, 'controller.',
                                                   values['controller']))
        self.period = 1.0 / CONTROL_RATE
        self.book = TargetBook()
        self.sup = None
        if scenario.target is None:
            config = _settings(SupervisorConfig, 'supervisor.', values['supervisor'])
            self.sup = Supervisor(model_params_from_values(values['supervisor']), config,
                                  _settings(TcuConfig, 'tcu.', values['supervisor']), learnt)
            sup_dt = self.sup.params.sensors.sample_period
            horizon = max(1, round(values['supervisor']['target_period'] / sup_dt)) * sup_dt
            self.cadence = TargetCadence(horizon, sup_dt)
        self.pending = sorted((wire_time(t), i, code, torque, engage)
                              for i, (t, code, torque, engage) in enumerate(scenario.commands))
        self.n = 0
        self.sample = self.plant.last
        self.samples_total = math.ceil(scenario.duration / self.dt - 1e-9) + 1
        self.statuses = []
        self._last_key = None
        self.command_times = {}
        self.diverged = False
        self.rows = []
        self.sup_rows = []

    def _status(self, t, status):
        key = status.change_key
        if key != self._last_key:       # the supervisor node publishes it at once
            self._last_key = key
            self.statuses.append((t, int(status.state), bool(status.kiss_point_detected),
                                  status.detail))

    def step(self):
        """Run one sample (supervisor, controller, plant); return False once the run is over."""
        if self.n >= self.samples_total:
            return False
        ns = self.n * self.dt_ns
        t = ns / 1e9
        sensed = self.sample.sensed
        position, velocity = sensed.motor_position, sensed.motor_velocity
        sup = self.sup
        state = -1
        if sup is not None:
            # t = ns / 1e9 is already the time a stamp of ns carries (wire_time(t) == t).
            while self.pending and self.pending[0][0] <= t + 1e-9:
                _, _, code, torque, engage = self.pending.pop(0)
                sup.command(code, torque, engage, t)
                self.command_times.setdefault(code, t)
                # The node answers at once, stamped with its time: the last sample's.
                self._status(sup.time, sup.status(t))
            status = sup.step(Measurement(t, position, sensed.input_speed, sensed.output_speed,
                                          sensed.input_torque, sensed.output_torque,
                                          self.kt * sensed.motor_current,
                                          sensed.engine_torque), t=t)
            if sup.torque_mode:
                phase = sup.torque_phase
                self.sup_rows.append((status.clutch_torque_estimate,
                                      status.clutch_torque_target,
                                      phase.trim if phase is not None else math.nan))
            for when in self.cadence.due(t):
                self.book.add(wire_time(when), sup.target_at(when), status.motor_off)
            self._status(t, status)
            state = int(status.state)
        else:
            for when in ((t, t + self.dt) if self.n == 0 else (t + self.dt,)):
                self.book.add(wire_time(when), self.scenario.target(when), False)
        out = self.ctl.cycle(t, position, velocity, t, self.book.at(t), self.period)
        truth = self.sample.truth
        self.rows.append((t, position, sensed.input_speed, sensed.output_speed,
                          sensed.input_torque, sensed.output_torque, out.voltage, out.error,
                          out.saturated, out.reference, self.kt * sensed.motor_current, state,
                          truth.clutch_torque, truth.link_torque, truth.normal_force,
                          truth.stroke, truth.plate_angle, truth.plate_velocity, truth.phase,
                          truth.self_energizing, truth.motor_current, sensed.engine_torque))
        if not math.isfinite(truth.motor_position + truth.plate_angle + truth.clutch_torque):
            self.diverged = True
            self.n = self.samples_total
            return False
        voltage = out.voltage if abs(out.voltage) <= self.v_limit else 0.0
        self.n += 1
        if self.n < self.samples_total:
            self.sample = self.plant.step(voltage, self.dt)
        return self.n < self.samples_total

    SERIES = ('t', 'position', 'input_speed', 'output_speed', 'input_torque', 'output_torque',
              'voltage', 'error', 'saturated', 'reference', 'effort', 'state',
              'true_clutch_torque', 'true_link_torque', 'true_normal_force', 'true_stroke',
              'true_plate_angle', 'true_plate_velocity', 'true_phase', 'true_self_energizing',
              'true_motor_current', 'engine_torque')
    """Names of :meth:`series`: the scenario driver's, the supervisor state, the ground truth,
    the ECU's engine torque (sensed)."""

    def series(self):
        """Return the samples so far as numpy arrays (bool for ``saturated`` and the flags)."""
        columns = list(zip(*self.rows)) if self.rows else [()] * len(self.SERIES)
        out = {}
        for name, column in zip(self.SERIES, columns):
            kind = bool if name in ('saturated', 'true_self_energizing') else \
                int if name in ('state', 'true_phase') else float
            out[name] = np.array(column, dtype=kind)
        out['slip'] = out['input_speed'] - out['output_speed']
        if self.sup is not None and self.sup.torque_mode:
            rows = np.array(self.sup_rows, dtype=float).reshape(-1, 3)[:out['t'].size]
            out['torque_estimate'], out['torque_target'] = rows[:, 0], rows[:, 1]
            out['torque_trim'] = rows[:, 2]
        return out


def scenario_metrics(series, statuses, settle_time, kt):
    """
    Return the KPIs of one run from its series and statuses (graph and closed loop alike).

    :param series: the scenario driver's arrays (``t``, ``slip``, ``output_torque``, ...)
    :param statuses: (t, state, kiss_point_detected, detail) as published
    :param settle_time: the scenario's settle time [s]
    :param kt: the plant's torque constant [N*m/A] (effort / k_t is the current)
    """
    kiss = next((t for t, _, detected, _ in statuses if detected), None)
    metrics = kpi.engagement_kpis(series['t'], series['slip'], series['output_torque'],
                                  series['output_speed'], series['voltage'],
                                  series['effort'] / kt, series['error'], series['saturated'],
                                  kiss_time=kiss, settle_time=settle_time)
    metrics['final_state'] = State(statuses[-1][1]).name if statuses else None
    metrics['engaged_time_s'] = next((t for t, state, _, _ in statuses
                                      if state == State.ENGAGED), None)
    return metrics


def amplification_ratio(series, plate_speed=1e-3, min_link_torque=1e-3):
    """
    Return |T_c| / T_a measured while slipping quasi-statically (eq. (16)'s steady state), or None.

    The median over the samples that slip with the plate at rest (|plate velocity| below
    ``plate_speed`` [rad/s]) and a link torque above ``min_link_torque`` [N*m]; None with fewer
    than :data:`AMPLIFICATION_MIN_SAMPLES` such samples. The clutch torque counts by its
    magnitude, T_a with its sign (positive: the link pushes the plate into engagement): forward
    slip gives eq. (16), reverse slip the de-energized ratio mu / (2 tan(alpha) + mu) (both
    positive); a negative ratio means the link holds the plate back, self-locking.
    """
    ta = series['true_link_torque']
    still = np.abs(series['true_plate_velocity']) < plate_speed
    use = (series['true_phase'] == SLIPPING) & still & (np.abs(ta) > min_link_torque)
    if np.count_nonzero(use) < AMPLIFICATION_MIN_SAMPLES:
        return None
    return float(np.median(np.abs(series['true_clutch_torque'][use]) / ta[use]))


def self_locked(ratio, released, opened_after):
    """
    Return whether the run self-locked, or None when it cannot tell.

    Self-locked: the measured amplification ratio is negative (the link holds the plate
    back: the clutch's friction drives it into engagement by itself, condition (22)
    violated, eq. (16) below zero; in either slip direction, since the ratio takes |T_c|),
    or a DISENGAGE never opened the clutch.

    :param ratio: :func:`amplification_ratio`, or None
    :param released: a DISENGAGE came during the run
    :param opened_after: :func:`release_time` of that DISENGAGE, or None
    """
    if released and opened_after is None:
        return True
    if ratio is None:
        return False if released else None
    return ratio < 0.0


def release_time(series, since):
    """Return how long after ``since`` [s] the clutch is open (ground truth F_n = 0), or None."""
    t = series['t']
    after = t >= since - 1e-12
    open_ = after & (series['true_normal_force'] <= 0.0)
    idx = np.flatnonzero(open_)
    return float(t[idx[0]] - since) if idx.size else None


def simulate(scenario, overrides=None, params_file=None, heat_wear=None, learnt=None):
    """
    Run a scenario in the ROS-free closed loop; return a :class:`ClosedLoopResult`.

    ``metrics``: the KPIs of :func:`scenario_metrics` (those of ``run_scenario``) and
    ``engaged_time_s``; ``amplification_ratio`` (:func:`amplification_ratio`);
    ``release_time_s`` for a scenario with a DISENGAGE (the time from the DISENGAGE
    until the clutch is open), None otherwise; ``self_locked`` (:func:`self_locked`);
    ``diverged`` (a non-finite plant state: the run stops there);
    ``samples``, ``wall_time_s``, ``real_time_factor``.

    :param scenario: a name of :data:`~clutch_actuator.core.experiments.SCENARIOS` or a
        :class:`~clutch_actuator.core.experiments.Scenario`
    :param overrides: {name or node:name: value}, see the module docstring
    :param params_file: ROS params file (None: the packaged config)
    :param heat_wear: the clutch's :class:`~clutch_actuator.core.plant.HeatWearState` to
        start from (``result.heat_wear`` of the previous run of a series), or None
    :param learnt: the supervisor's learnt state to start from (``result.learnt`` of the
        previous run), or None
    :raises ConfigError: unknown scenario, parameter or node; unreadable params file
    :raises ParameterError: a value out of range or of the wrong type
    :raises DesignError: condition (22) violated without ``model.allow_self_locking``
    """
    started = time.perf_counter()
    loop = ClosedLoop(scenario, overrides, params_file, heat_wear, learnt)
    while loop.step():
        pass
    wall = time.perf_counter() - started
    series = loop.series()
    metrics = scenario_metrics(series, loop.statuses, loop.scenario.settle_time, loop.kt) \
        if series['t'].size else {'final_state': None, 'engaged_time_s': None}
    metrics['amplification_ratio'] = amplification_ratio(series) if series['t'].size else None
    released = loop.command_times.get(int(Command.DISENGAGE))
    metrics['release_time_s'] = release_time(series, released) \
        if released is not None and not loop.diverged else None
    metrics['self_locked'] = self_locked(metrics['amplification_ratio'],
                                         released is not None and not loop.diverged,
                                         metrics['release_time_s'])
    metrics['diverged'] = loop.diverged
    metrics['samples'] = int(series['t'].size)
    metrics['wall_time_s'] = wall
    metrics['real_time_factor'] = loop.scenario.duration / wall if wall > 0 else None
    return ClosedLoopResult(metrics, series, loop.statuses, loop.plant.heat_wear_state(),
                            loop.sup.learnt if loop.sup is not None else None)
