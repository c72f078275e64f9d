# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The paper's rig quantities from what a rig measures, without the simulator's ground truth.

A rig records the encoder (``joint_states`` motor position, 145 count/rad), the
motor torque k_t i_m from the amplifier's current (``joint_states`` effort), the
shaft speeds and torques (``drivetrain_state``), the controller's voltage and
the supervisor's status with the detected kiss point. From those:

* :func:`stroke_from_encoder`: the axial stroke x_p = gamma_2 theta_a, eq. (13),
  with theta_a = (theta_m - theta_kiss) / N_g - T_a / k_a, eq. (9), the link
  torque T_a = N_g k_t i_m (quasi-static, as
  :func:`clutch_actuator.identification.fit.stroke_from_encoder`) and the motor
  angle taken half a count above the truncating encoder's reading; theta_kiss
  is the kiss point the supervisor detected in that engagement
  (``engagement_status.kiss_point_position``), else the encoder's zero (the
  kiss point of the unloaded link by calibration).
* :func:`worm_friction_from_motor`: the worm-shaft friction of Fig. 13(b) seen
  from the motor. In the clearance the stiff link makes motor and plate one
  body: J_m dw_m/dt = k_t i_m - T_fm(w_m) - T_a / N_g (3, 4) and
  J_a dw_a/dt = T_a - T_rs - T_fa (10 without the clutch), w_a = w_m / N_g, so
  T_fa = N_g (k_t i_m - T_fm(w_m) - J_m dw_m/dt) - T_rs(theta_a) - J_a dw_m/dt / N_g,
  with the motor's friction T_fm from the params (identified on the motor alone)
  and the encoder's speed and acceleration from one Savitzky-Golay filter.
"""

import math

import numpy as np

#: Savitzky-Golay window [s] and order for the encoder's speed and acceleration.
SMOOTH_WINDOW = 0.051
SMOOTH_ORDER = 3
#: A voltage change larger than this between samples is a step (PRBS) the filter
#: cannot follow: samples within half a window of one are left out [V].
VOLTAGE_STEP = 0.2
#: Motor speed below which motor and worm shaft stick together and their friction
#: cannot be told apart [rad/s] (the motor's Karnopp band is 0.02 rad/s; the
#: filtered encoder speed is good to about 0.05 rad/s).
REST_SPEED = 0.2
#: Plate-angle margin from the end stops and the kiss point [rad].
STOP_MARGIN = 1e-3


def _window_samples(t, window):
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    if not dt > 0.0:
        return 0, dt
    n = max(SMOOTH_ORDER + 2, int(round(window / dt)))
    return n + 1 - n % 2, dt


def encoder_derivatives(t, position, window=SMOOTH_WINDOW):
    """
    Return (speed, acceleration) of the encoder position from a Savitzky-Golay filter.

    :param t: sample times [s] (taken as uniform at the median period)
    :param position: encoder position [rad]
    :param window: filter window [s]
    """
    from scipy.signal import savgol_filter
    t, position = np.asarray(t, float), np.asarray(position, float)
    n, dt = _window_samples(t, window)
    if n == 0 or n > position.size:
        raise ValueError(f'{position.size} samples are too few for a {window * 1e3:.0f} ms '
                         'filter window')
    speed = savgol_filter(position, n, SMOOTH_ORDER, deriv=1, delta=dt, mode='interp')
    accel = savgol_filter(position, n, SMOOTH_ORDER, deriv=2, delta=dt, mode='interp')
    return speed, accel


def stroke_from_encoder(position, motor_torque, params, kiss_position=0.0):
    """
    Return the stroke x_p [m] from the encoder, eqs (9) and (13), past the kiss point.

    :param position: encoder reading [rad]
    :param motor_torque: k_t i_m [N*m] (``joint_states`` effort)
    :param params: :class:`~clutch_actuator.core.params.ModelParams`
    :param kiss_position: encoder reading at the kiss point [rad] (the detected one)
    """
    ng = params.kinematics.conversion_ratio
    ka = params.kinematics.link_stiffness
    half = 0.5 / params.sensors.encoder_resolution
    theta_a = (np.asarray(position, float) + half - kiss_position) / ng - \
        ng * np.asarray(motor_torque, float) / ka
    return params.gamma2 * theta_a


def engagement_stroke(s, status_t, status, engagements, params):
    """
    Return (stroke [m] per sample, kiss point per engagement) from the encoder.

    Each engagement's samples use the kiss point detected in it; samples outside an
    engagement, and engagements without a detected kiss point, the encoder's zero.

    :param s: signals with ``t`` relative, ``position`` and ``effort``
    :param status_t: engagement_status times on the same clock as ``s['t']`` [s]
    :param status: engagement_status TopicData (or None)
    :param engagements: the engagement records (``approach_time_s``, ``end_time_s``)
    :param params: ModelParams
    :return: (stroke array, list of (index, kiss position or None))
    """
    t = s['t']
    kiss = np.zeros(t.size)
    used = []
    for eng in engagements:
        start, end = eng['approach_time_s'], eng['end_time_s']
        inside = (t >= start) & (t <= end)
        value = None
        if status is not None and 'kiss_point_detected' in status and \
                'kiss_point_position' in status:
            sel = (status_t >= start) & (status_t <= end) & \
                np.asarray(status['kiss_point_detected'], bool)
            positions = np.asarray(status['kiss_point_position'], float)[sel]
            positions = positions[np.isfinite(positions)]
            if positions.size:
                value = float(positions[0])
                kiss[inside] = value
        used.append((eng['index'], value))
    return stroke_from_encoder(s['position'], s['effort'], params, kiss), used


def motor_friction(speed, params):
    """Return the motor's Karnopp friction outside its band, eq. (5): T_c+- + b w [N*m]."""
    f = params.motor.friction
    w = np.asarray(speed, float)
    return np.where(w > 0.0, f.coulomb_pos + f.viscous * w, f.coulomb_neg + f.viscous * w)


def worm_friction_from_motor(s, params):
    """
    Return the worm-shaft friction of the free plate from the motor side (Fig. 13(b)).

    Samples are kept where the plate is in its clearance (theta_a between the
    released end stop and the kiss point, with :data:`STOP_MARGIN`), the motor turns
    (|w_m| > :data:`REST_SPEED`) and no voltage step lies within half a filter window.

    :param s: signals with ``t``, ``position``, ``effort`` and (optional) ``voltage``
    :param params: ModelParams
    :return: dict with ``plate_speed`` [rad/s], ``friction`` [N*m], ``accelerating``
        (bool) of the kept samples, ``mask`` (the kept samples of ``s``) and ``left_out``
        (counts of the samples left out, by reason)
    """
    t = np.asarray(s['t'], float)
    ng = params.kinematics.conversion_ratio
    ka = params.kinematics.link_stiffness
    p, jm = params.plate, params.motor.inertia
    theta_m = np.asarray(s['position'], float) + 0.5 / params.sensors.encoder_resolution
    tau = np.asarray(s['effort'], float)
    speed, accel = encoder_derivatives(t, theta_m)
    link = ng * (tau - motor_friction(speed, params) - jm * accel)
    theta_a = theta_m / ng - link / ka
    spring = p.return_spring_preload + p.return_spring_rate * (theta_a - p.lower_stop)
    friction = link - spring - p.inertia * accel / ng
    clear = (theta_a > p.lower_stop + STOP_MARGIN) & (theta_a < -STOP_MARGIN)
    moving = np.abs(speed) > REST_SPEED
    smooth = np.ones(t.size, dtype=bool)
    if 'voltage' in s:
        volts = np.asarray(s['voltage'], float)
        steps = np.flatnonzero(np.abs(np.diff(volts)) > VOLTAGE_STEP)
        n, _ = _window_samples(t, SMOOTH_WINDOW)
        half = n // 2 + 1
        marks = np.zeros(t.size + 1, dtype=int)
        np.add.at(marks, np.clip(steps - half + 1, 0, t.size), 1)
        np.add.at(marks, np.clip(steps + half + 2, 0, t.size), -1)
        smooth = np.cumsum(marks)[:t.size] == 0
    ok = clear & moving & smooth & np.isfinite(friction)
    left_out = {'outside the clearance (at an end stop or past the kiss point)':
                int(np.count_nonzero(~clear)),
                f'motor at rest (|w_m| <= {REST_SPEED:g} rad/s: motor and worm shaft stick '
                'together)': int(np.count_nonzero(clear & ~moving)),
                f'within {SMOOTH_WINDOW * 500:.0f} ms of a voltage step': int(
                    np.count_nonzero(clear & moving & ~smooth))}
    return {'plate_speed': speed[ok] / ng, 'friction': friction[ok],
            'accelerating': (accel[ok] * np.sign(speed[ok])) >= 0.0, 'mask': ok,
            'left_out': left_out}


def worm_friction_truth(s, params):
    """
    Return the worm-shaft friction of the free plate from ``actuator_state`` (ground truth).

    T_fa = T_a - T_rs - J_a dw_a/dt (eq. 10 in the clearance) from the link torque,
    plate angle and plate speed; samples at the end stops left out.

    :return: dict with ``plate_speed``, ``friction``, ``accelerating``
    """
    p = params.plate
    t, w, ta, th = s['t'], s['plate_velocity'], s['link_torque'], s['plate_angle']
    free = np.isfinite(w) & np.isfinite(ta) & (th > p.lower_stop + 1e-4) & \
        (th < min(0.0, p.upper_stop) - 1e-6)
    if 'phase' in s:
        free &= s['phase'] == 0
    accel = np.gradient(w, t)
    spring = p.return_spring_preload + p.return_spring_rate * (th - p.lower_stop)
    friction = ta - spring - p.inertia * accel
    return {'plate_speed': w[free], 'friction': friction[free],
            'accelerating': (accel[free] * np.sign(w[free])) >= 0.0}


def friction_model(plate_speed, params):
    """Return the params' worm-shaft Coulomb and viscous friction at these plate speeds."""
    f = params.plate.friction
    w = np.asarray(plate_speed, float)
    return np.where(w > 0.0, f.coulomb_pos + f.viscous * w,
                    np.where(w < 0.0, f.coulomb_neg + f.viscous * w, math.nan))
