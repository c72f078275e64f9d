# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Engagements of a recording and their KPIs, on top of :mod:`clutch_actuator.core.kpi`.

An engagement runs from a LAUNCH, seen as the supervisor's ``EngagementStatus``
leaving DISENGAGED for APPROACH, to the next DISENGAGED status or the end of the
bag. Its KPIs are those of :func:`clutch_actuator.core.kpi.engagement_kpis`
over the engagement's samples (tracking RMS over the whole engagement), plus:

* kiss time: the first status in the engagement with ``kiss_point_detected``,
  absolute and from the launch;
* lock-up time: the first time |slip| < 0.5 rad/s holds for 0.3 s after the
  kiss (``kpi.sync_time``), absolute and from the launch; None if never;
* max jerk of the output shaft: the largest |d^3 theta_o / dt^3| = |d^2 omega_o / dt^2|,
  from a Savitzky-Golay filter (``scipy.signal.savgol_filter``, cubic, 51 ms
  window) applied to the measured output speed, which smooths and
  differentiates in one step (differencing the 1 kHz speed twice would
  amplify its quantization a millionfold);
* peak current: |joint_states effort| / k_t (k_t from the params stored with
  the bag, else the defaults), or ``actuator_state.motor_current`` when the bag
  has no joint_states; the simulator's true current is reported beside it;
* direction: ``reverse`` when the input shaft turns backwards (median input
  speed < 0), the de-energizing case of Fig. 17 and Table II, else ``forward``.

:func:`analyze_bag` returns these for every engagement and the KPIs of the
whole recording (comparable to those ``run_scenario`` computes live).
"""

import math

from clutch_actuator.analysis.bagdata import signals
from clutch_actuator.core import kpi
from clutch_actuator.core.supervisor import State
import numpy as np

SLIP_THRESHOLD = 0.5     # rad/s, as the supervisor's ENGAGED condition
LOCKUP_DWELL = 0.3       # s
JERK_WINDOW = 0.051      # s, Savitzky-Golay window
JERK_ORDER = 3

# KPI -> signals it needs (None when one is missing from the bag).
_NEEDS = {
    'sync_time_s': ('input_speed', 'output_speed'),
    'tracking_rms_rad': ('error',),
    'steady_state_error_rad': ('error',),
    'max_power_w': ('output_torque', 'output_speed'),
    'slip_energy_j': ('output_torque', 'input_speed', 'output_speed'),
    'max_voltage_v': ('voltage',),
    'time_saturated_s': ('saturated',),
}


def _finite_or_none(value):
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def max_jerk(t, speed, window=JERK_WINDOW, order=JERK_ORDER):
    """
    Return max |d^2 speed / dt^2| (the jerk of the shaft whose speed is given), or None.

    A Savitzky-Golay filter of polynomial ``order`` over ``window`` seconds fits
    and differentiates in one step; the sampling is taken as uniform at the
    median period.

    :param t: sample times [s]
    :param speed: shaft speed [rad/s]
    :param window: filter window [s] (rounded to an odd number of samples)
    :param order: polynomial order (>= 2)
    """
    from scipy.signal import savgol_filter
    t, speed = np.asarray(t, dtype=float), np.asarray(speed, dtype=float)
    ok = np.isfinite(speed)
    t, speed = t[ok], speed[ok]
    if t.size < order + 2:
        return None
    dt = float(np.median(np.diff(t)))
    if not dt > 0.0:
        return None
    n = max(order + 2, int(round(window / dt)))
    n += 1 - n % 2
    if n > t.size:
        n = t.size if t.size % 2 else t.size - 1
        if n <= order:
            return None
    second = savgol_filter(speed, n, order, deriv=2, delta=dt, mode='interp')
    return float(np.max(np.abs(second)))


def _state_name(value):
    """Return the supervisor state's name, or the number if it is not a known state."""
    try:
        return State(int(value)).name
    except ValueError:
        return str(int(value))


def find_engagements(status):
    """
    Return the engagements as dicts: start, end (None: end of bag), end state, states.

    ``start`` and ``end`` are the status stamps [s], ``start_ns`` and ``end_ns`` the same
    in integer nanoseconds.

    :param status: TopicData of ``engagement_status`` (or None)
    """
    if status is None or len(status) == 0 or 'state' not in status:
        return []
    states = status['state'].astype(int)
    out, current = [], None
    previous = None
    for ns, state in zip(status.stamp_ns, states):
        ns = int(ns)
        launch = state == State.APPROACH and (previous == State.DISENGAGED or
                                              (previous is None and current is None))
        if current is not None and state == State.DISENGAGED:
            current['end'], current['end_ns'] = ns / 1e9, ns
            current['end_reason'] = 'DISENGAGED'
            out.append(current)
            current = None
        elif launch and current is None:
            current = {'start': ns / 1e9, 'start_ns': ns, 'end': None, 'end_ns': None,
                       'end_reason': 'end of bag', 'states': []}
        if current is not None and (not current['states'] or
                                    current['states'][-1] != _state_name(state)):
            current['states'].append(_state_name(state))
        previous = state
    if current is not None:
        out.append(current)
    return out


def _kiss_time(t_status, status, start, end):
    if status is None or 'kiss_point_detected' not in status:
        return None
    inside = (t_status >= start) & ((t_status <= end) if end is not None else True)
    return kpi.first_time(t_status[inside], status['kiss_point_detected'][inside])


#: KPIs of position control: absent when the bag is not closed loop.
CLOSED_LOOP_KPIS = ('tracking_rms_rad', 'steady_state_error_rad', 'time_saturated_s')
#: KPIs of an engagement: absent over a recording without one.
ENGAGEMENT_KPIS = ('sync_time_s', 'kiss_time_s', 'max_power_w', 'slip_energy_j',
                   'max_jerk_rad_s3')


def _kpis(bag, s, mask, kiss_time, settle_time, desc, engaged):
    """
    Return core.kpi.engagement_kpis over the masked samples; None where it does not apply.

    A KPI is None when a signal it needs is missing, when it is a position-control KPI
    of a bag that is not closed loop (:data:`CLOSED_LOOP_KPIS`), or an engagement KPI
    outside an engagement (:data:`ENGAGEMENT_KPIS`), never 0.
    """
    t = s['t'][mask]
    nan = np.full(t.size, math.nan)

    def get(name):
        return s[name][mask] if name in s else nan

    kt = bag.params.motor.torque_constant
    if 'effort' in s:
        current, source = get('effort') / kt, f'joint_states effort / k_t (k_t = {kt:g} N*m/A)'
    elif 'motor_current' in s:
        current, source = get('motor_current'), 'actuator_state.motor_current'
    else:
        current, source = nan, None
    slip = get('slip') if 'slip' in s else nan
    saturated = s['saturated'][mask] if 'saturated' in s else np.zeros(t.size, dtype=bool)
    if t.size == 0:
        return None
    metrics = kpi.engagement_kpis(t, slip, get('output_torque'), get('output_speed'),
                                  get('voltage'), current, get('error'), saturated,
                                  kiss_time=kiss_time, slip_threshold=SLIP_THRESHOLD,
                                  sync_dwell=LOCKUP_DWELL, settle_time=settle_time)
    for key, needs in _NEEDS.items():
        if any(name not in s for name in needs):
            metrics[key] = None
    if 'error' in s and not np.isfinite(get('error')).any():
        metrics['tracking_rms_rad'] = None
    if source is None:
        metrics['peak_current_a'] = None
    metrics['peak_current_source'] = source
    truth = np.abs(get('motor_current'))
    if 'motor_current' in s and np.isfinite(truth).any():
        metrics['peak_current_truth_a'] = float(np.nanmax(truth))
    metrics['max_jerk_rad_s3'] = max_jerk(t, get('output_speed')) \
        if 'output_speed' in s else None
    if not desc.closed_loop:
        for key in CLOSED_LOOP_KPIS:
            metrics[key] = None
    if not engaged:
        for key in ENGAGEMENT_KPIS:
            metrics[key] = None
    metrics['samples'] = int(t.size)
    metrics['start_time_s'] = float(t[0])
    metrics['end_time_s'] = float(t[-1])
    return {k: (_finite_or_none(v) if isinstance(v, (float, np.floating)) else v)
            for k, v in metrics.items()}


def relative_signals(s, desc):
    """Return the signals with ``t`` in seconds from the recording's first sample."""
    out = dict(s)
    out['t'] = desc.rel(s['t_ns'])
    return out


def analyze_bag(bag, settle_time=0.5, description=None, s=None):
    """
    Return the KPIs of a bag: ``overall`` (the whole recording) and ``engagements``.

    Every time is in seconds from the recording's first sample (``description.origin_ns``);
    ``*_from_launch_s`` from the engagement's LAUNCH command (its status leaving
    DISENGAGED when the bag holds no command).

    :param bag: :class:`~clutch_actuator.analysis.bagdata.BagData`
    :param settle_time: ``overall`` tracking RMS counts from this long after the first
        sample [s] (the scenarios use 0.5 s for a launch, 1 s in free motion); an
        engagement's counts from its launch
    :param description: the bag's :class:`~clutch_actuator.analysis.description.BagDescription`
        (computed if None)
    :param s: the bag's signals (computed if None)
    """
    from clutch_actuator.analysis.description import describe
    s = signals(bag) if s is None else s
    desc = describe(bag, s) if description is None else description
    s = relative_signals(s, desc)
    status = bag.topic('engagement_status')
    out = {'overall': None, 'engagements': []}
    if s['t'].size == 0:
        return out
    t_status = desc.rel(status.stamp_ns) if status is not None else None
    everything = np.ones(s['t'].size, dtype=bool)
    kiss_any = None
    if status is not None and 'kiss_point_detected' in status:
        kiss_any = kpi.first_time(t_status, status['kiss_point_detected'])
    out['overall'] = _kpis(bag, s, everything, kiss_any, settle_time, desc,
                           bool(desc.engagements))
    for index, eng in enumerate(desc.engagements, start=1):
        start = float(desc.rel(eng['start_ns']))
        end = None if eng['end_ns'] is None else float(desc.rel(eng['end_ns']))
        launch = float(desc.rel(eng['launch_ns']))
        mask = (s['t'] >= start) & ((s['t'] <= end) if end is not None else True)
        kiss = _kiss_time(t_status, status, start, end)
        metrics = _kpis(bag, s, mask, kiss, 0.0, desc, True) or {}
        metrics.pop('start_time_s', None)
        last_sample = metrics.pop('end_time_s', start)
        sync = metrics.get('sync_time_s')
        inputs = s['input_speed'][mask] if 'input_speed' in s else np.zeros(0)
        direction = None
        if inputs.size and np.isfinite(inputs).any():
            direction = 'reverse' if np.nanmedian(inputs) < 0.0 else 'forward'
        record = {
            'index': index,
            'launch_time_s': launch,
            'launch_source': ('engagement_command (LAUNCH)' if eng['launch_command_ns']
                              is not None else 'engagement_status leaving DISENGAGED'),
            'approach_time_s': start,
            'end_time_s': end if end is not None else last_sample,
            'end': eng['end_reason'],
            'states': eng['states'],
            'final_state': _final_state(t_status, status, start, end),
            'direction': direction,
            'kiss_time_s': kiss,
            'kiss_time_from_launch_s': None if kiss is None else kiss - launch,
            'lockup_time_s': sync,
            'lockup_time_from_launch_s': None if sync is None else sync - launch,
        }
        record.update(metrics)
        out['engagements'].append(record)
    return out


def _final_state(t, status, start, end):
    inside = (t >= start) & ((t < end) if end is not None else True)
    if not inside.any():
        return None
    return _state_name(status['state'][inside][-1])
