# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Engagement KPIs from sampled signals, for live scenarios and recorded bags alike.

Every function takes numpy arrays on a common time base ``t`` [s] and returns
plain floats (``None`` where an event never happened), so the results go
straight into ``metrics.json``.
"""

import numpy as np


def _arr(x):
    return np.asarray(x, dtype=float)


def first_time(t, condition):
    """Return the first time at which ``condition`` holds, or None."""
    idx = np.flatnonzero(np.asarray(condition, dtype=bool))
    return float(_arr(t)[idx[0]]) if idx.size else None


def sync_time(t, slip, threshold, dwell, after=None):
    """
    Return the first time |slip| < threshold holds for ``dwell`` seconds, or None.

    :param t: time [s]
    :param slip: input minus output shaft speed [rad/s]
    :param threshold: synchronization threshold [rad/s]
    :param dwell: how long it must hold [s]
    :param after: ignore times before this (e.g. the kiss point) [s]
    """
    t, below = _arr(t), np.abs(_arr(slip)) < threshold
    if after is not None:
        below &= t >= after
    start = None
    for ti, b in zip(t, below):
        if b:
            start = ti if start is None else start
            if ti - start >= dwell:
                return float(start)
        else:
            start = None
    return None


def rms(x):
    """Root mean square (0 for an empty array)."""
    x = _arr(x)
    return float(np.sqrt(np.mean(x * x))) if x.size else 0.0


# numpy 2 renamed trapz to trapezoid; Ubuntu 24.04's python3-numpy (ROS Jazzy from
# apt) is 1.26 and has only trapz.
_trapezoid = getattr(np, 'trapezoid', None) or np.trapz


def integrate(t, y):
    """Trapezoidal integral of ``y`` over ``t``."""
    t, y = _arr(t), _arr(y)
    return float(_trapezoid(y, t)) if t.size > 1 else 0.0


def engagement_kpis(t, slip, output_torque, output_speed, voltage, current, error,
                    saturated, kiss_time=None, slip_threshold=0.5, sync_dwell=0.3,
                    settle_time=1.0, steady_window=1.0):
    """
    Return the KPIs of one run as a dict (see the README for their definitions).

    :param t: sample times [s]
    :param slip: measured slip speed [rad/s]
    :param output_torque: output-shaft torque sensor [N*m]
    :param output_speed: output-shaft speed [rad/s]
    :param voltage: motor voltage command [V]
    :param current: measured motor current [A]
    :param error: controller tracking error e_m [rad]
    :param saturated: controller output saturated (bool per sample)
    :param kiss_time: time the supervisor reported the kiss point [s], or None
    :param settle_time: tracking RMS counts from this time on [s]
    :param steady_window: the steady-state error is the mean |e_m| over this last window [s]
    """
    t = _arr(t)
    power = _arr(output_torque) * _arr(output_speed)
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    err = _arr(error)
    finite = np.isfinite(err)
    settled = finite & (t >= t[0] + settle_time) if t.size else finite
    steady = finite & (t >= t[-1] - steady_window) if t.size else finite
    return {
        'kiss_time_s': kiss_time,
        'sync_time_s': sync_time(t, slip, slip_threshold, sync_dwell, after=kiss_time)
        if kiss_time is not None else None,
        'tracking_rms_rad': rms(err[settled]),
        'steady_state_error_rad': float(np.mean(np.abs(err[steady]))) if steady.any() else None,
        'max_power_w': float(np.max(np.abs(power))) if power.size else 0.0,
        'slip_energy_j': integrate(t, np.abs(_arr(output_torque) * _arr(slip))),
        'peak_current_a': float(np.max(np.abs(_arr(current)))) if t.size else 0.0,
        'max_voltage_v': float(np.max(np.abs(_arr(voltage)))) if t.size else 0.0,
        'time_saturated_s': float(np.count_nonzero(np.asarray(saturated, dtype=bool)) * dt),
    }
