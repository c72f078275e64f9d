# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The plant's equations of motion as compiled kernels (numba), equation by equation.

Symbols follow the paper (SI units, motor angles on the gear-head output):

* (2)  L_m di_m/dt + R_m i_m + k_m w_m = V_s, with V_s saturated at the supply;
  integrated exactly over a sub-step with w_m frozen (exponential update).
* (3), (4)  J_m dw_m/dt = k_t i_m - T_fm(w_m) - T_L,  T_L = T_a / N_g.
* (5), (7)  Karnopp friction with the errata of model-notes: T_c+ + b w for
  w > eps, T_c- + b w for w < -eps; inside the band the friction equals the
  net applied torque while that is below T_fs, else T_fs sgn(applied).
* (8), (9)  T_a = k_a (theta_m / N_g - theta_a), k_a = (1/k_bs + 1/k_l)^-1.
* (10)-(15) J_a dw_a/dt = T_a + T_cl - gamma_2 F_n - T_rs - T_fa(w_a), where
  T_cl is the torque the clutch transmits (positive when the engine side drives
  the output forward). While slipping T_cl = mu R_c F_n sgn(slip), eq. (11), so
  forward slip gives the paper's +gamma_1 F_n (self-energizing, eq. 15) and
  reverse slip -gamma_1 F_n (de-energizing, model-notes); while locked only the
  transmitted torque acts back. gamma_2 F_n = 2 r_p F_p sin(alpha) with
  F_p = F_n / cos(alpha), eq. (12). x_p = gamma_2 theta_a, eq. (13); F_n(x_p)
  piecewise linear (Assumption 2; eq. (14) with one segment), 0 for x_p <= 0.
  T_rs: return springs A9 (omitted by the paper's equations). End stops are
  inelastic.
* Rig (Sec. V-A): engine J_e dw_e/dt = T_e - b_e w_e - T_cl with T_e from a
  PI speed loop with a torque limit; output J_o dw_o/dt = T_cl - T_drag / i_g,
  J_o = J_shaft + J_disk / i_g^2. The clutch locks when the slip crosses zero
  (momentum is shared; the kinetic energy lost counts as slip energy) and
  unlocks when the torque needed to stay locked exceeds the static capacity.

Positions use the updated velocity (semi-implicit Euler), which keeps the stiff
link stable for sub-steps below 2/omega_link.

State and parameter vectors are float64 arrays indexed by the constants below.
"""

import math

from numba import njit

# --- state vector -----------------------------------------------------------
(I_M, TH_M, W_M, TH_A, W_A, W_E, W_O, X_I, LOCKED,
 T_CL, F_N, T_A, T_E, T_M, T_DRAG, ACC_E, ACC_O, V_APPLIED,
 E_SLIP, E_ENGINE, E_DRAG, E_ELEC, E_SUPPLY_A, TIME, W_SET, P_SLIP, SELF_ENERGIZING,
 N_STATE) = range(28)

# --- parameter vector -------------------------------------------------------
(P_VSUP, P_R, P_L, P_KT, P_KM, P_JM, P_ILIM,
 P_FM_CP, P_FM_CN, P_FM_S, P_FM_B, P_FM_EPS,
 P_NG, P_KA,
 P_JA, P_G1, P_G2, P_RS0, P_KRS, P_LO, P_HI,
 P_FA_CP, P_FA_CN, P_FA_S, P_FA_B, P_FA_EPS,
 P_CAP_STATIC,
 P_JE, P_TEMAX, P_KP, P_KI, P_BE, P_JO, P_IG, P_DRAG_C, P_DRAG_V,
 N_PARAM) = range(37)


@njit(cache=True)
def normal_force(x_p, xs, fs):
    """
    F_n(x_p): piecewise linear through (xs, fs), 0 before the kiss point (Assumption 2).

    The kiss point is ``xs[0]``: 0 for the new clutch, moved deeper by facing wear.
    """
    if x_p <= xs[0]:
        return 0.0
    n = xs.shape[0]
    for k in range(1, n):
        if x_p <= xs[k]:
            return fs[k - 1] + (fs[k] - fs[k - 1]) * (x_p - xs[k - 1]) / (xs[k] - xs[k - 1])
    # Beyond the table: continue the last segment's slope.
    return fs[n - 1] + (fs[n - 1] - fs[n - 2]) * (x_p - xs[n - 1]) / (xs[n - 1] - xs[n - 2])


@njit(cache=True)
def karnopp(w, applied, c_pos, c_neg, breakaway, viscous, eps):
    """
    Karnopp friction torque, eqs (5) and (7) with the errata of model-notes.

    :param w: body speed [rad/s]
    :param applied: net torque on the body except friction [N*m]
    :return: friction torque, opposing motion (positive for w > 0)
    """
    if w > eps:
        return c_pos + viscous * w
    if w < -eps:
        return c_neg + viscous * w
    if abs(applied) < breakaway:
        return applied
    return breakaway if applied > 0.0 else -breakaway


@njit(cache=True)
def _friction_step(w, applied, inertia, h, c_pos, c_neg, breakaway, viscous, eps):
    """Advance one body's speed by a sub-step under Karnopp friction; sticks exactly."""
    tf = karnopp(w, applied, c_pos, c_neg, breakaway, viscous, eps)
    w_new = w + h * (applied - tf) / inertia
    stuck = abs(applied) < breakaway
    if stuck and (abs(w) <= eps or w * w_new < 0.0):
        # Inside the band (or crossing zero in one sub-step) below breakaway:
        # the body sticks. The velocity is reset so it does not creep.
        return 0.0
    return w_new


@njit(cache=True)
def advance(s, p, xs, fs, voltage, dt, n_sub):
    """
    Integrate the plant over one sample ``dt`` in ``n_sub`` equal sub-steps.

    :param s: state vector, updated in place
    :param p: parameter vector
    :param xs: stroke points of the F_n table [m]
    :param fs: normal-force points [N]
    :param voltage: commanded motor voltage [V], saturated here at the supply
    :param dt: sample period [s]
    :param n_sub: number of sub-steps
    """
    vs = min(max(voltage, -p[P_VSUP]), p[P_VSUP])
    s[V_APPLIED] = vs
    h = dt / n_sub
    decay = math.exp(-h * p[P_R] / p[P_L])
    j_o = p[P_JO]
    j_e = p[P_JE]
    cap_factor = p[P_CAP_STATIC]
    for _ in range(n_sub):
        i_m, th_m, w_m = s[I_M], s[TH_M], s[W_M]
        th_a, w_a = s[TH_A], s[W_A]
        w_e, w_o = s[W_E], s[W_O]

        # (2) armature current, exact for frozen w_m; optional current limit.
        i_ss = (vs - p[P_KM] * w_m) / p[P_R]
        i_new = i_ss + (i_m - i_ss) * decay
        if p[P_ILIM] > 0.0:
            i_new = min(max(i_new, -p[P_ILIM]), p[P_ILIM])
        s[E_ELEC] += vs * 0.5 * (i_m + i_new) * h
        i_m = i_new
        t_m = p[P_KT] * i_m                                   # (4)

        # (9) compliant link, (13)-(14) stroke and normal force.
        t_a = p[P_KA] * (th_m / p[P_NG] - th_a)
        f_n = normal_force(p[P_G2] * th_a, xs, fs)
        cap = p[P_G1] * f_n                                    # (11) mu R_c F_n

        # Rig: engine speed loop (PI with torque limit, conditional integration).
        err = s[W_SET] - w_e
        t_e = p[P_KP] * err + s[X_I]
        if t_e > p[P_TEMAX]:
            t_e = p[P_TEMAX]
        elif t_e < -p[P_TEMAX]:
            t_e = -p[P_TEMAX]
        else:
            s[X_I] += p[P_KI] * err * h
        # Drag on the inertia disk, reflected to the clutch output (Karnopp on the disk).
        w_disk = w_o / p[P_IG]

        # Clutch: locked or slipping, eq. (11) and stick/slip.
        locked = s[LOCKED] > 0.5
        unlocked_now = False
        if locked:
            drag = karnopp(w_disk, 0.0, p[P_DRAG_C], -p[P_DRAG_C], p[P_DRAG_C],
                           p[P_DRAG_V], 1e-3) / p[P_IG]
            acc = (t_e - p[P_BE] * w_e - drag) / (j_e + j_o)
            t_need = t_e - p[P_BE] * w_e - j_e * acc
            if f_n > 0.0 and abs(t_need) <= cap_factor * cap:
                t_cl = t_need
            else:
                locked = False
                unlocked_now = True
                t_cl = cap if t_need > 0.0 else -cap
        else:
            slip = w_e - w_o
            if slip > 0.0:
                t_cl = cap
            elif slip < 0.0:
                t_cl = -cap
            else:
                t_cl = 0.0

        # (10)/(15) plate with return springs, worm-shaft friction (7) and stops.
        t_rs = p[P_RS0] + p[P_KRS] * (th_a - p[P_LO])
        applied_a = t_a + t_cl - p[P_G2] * f_n - t_rs
        w_a_new = _friction_step(w_a, applied_a, p[P_JA], h, p[P_FA_CP], p[P_FA_CN],
                                 p[P_FA_S], p[P_FA_B], p[P_FA_EPS])
        th_a_new = th_a + h * w_a_new
        if th_a_new <= p[P_LO]:
            th_a_new = p[P_LO]
            if w_a_new < 0.0:
                w_a_new = 0.0
        elif th_a_new >= p[P_HI]:
            th_a_new = p[P_HI]
            if w_a_new > 0.0:
                w_a_new = 0.0
        s[E_SUPPLY_A] += t_a * 0.5 * (w_a + w_a_new) * h

        # (3) motor with T_L = T_a / N_g and friction (5).
        applied_m = t_m - t_a / p[P_NG]
        w_m_new = _friction_step(w_m, applied_m, p[P_JM], h, p[P_FM_CP], p[P_FM_CN],
                                 p[P_FM_S], p[P_FM_B], p[P_FM_EPS])
        th_m_new = th_m + h * w_m_new

        # Rig bodies.
        if locked:
            w_new = w_e + h * acc
            w_e_new = w_new
            w_o_new = w_new
            s[E_DRAG] += (p[P_BE] * w_e + drag) * 0.5 * (w_e + w_new) * h
            s[E_ENGINE] += t_e * 0.5 * (w_e + w_new) * h
            p_slip = 0.0
        else:
            w_e_new = w_e + h * (t_e - p[P_BE] * w_e - t_cl) / j_e
            applied_o = t_cl
            drag = karnopp(w_disk, applied_o * p[P_IG], p[P_DRAG_C], -p[P_DRAG_C],
                           p[P_DRAG_C], p[P_DRAG_V], 1e-3) / p[P_IG]
            w_o_new = w_o + h * (applied_o - drag) / j_o
            w_e_mid = 0.5 * (w_e + w_e_new)
            w_o_mid = 0.5 * (w_o + w_o_new)
            s[E_ENGINE] += t_e * w_e_mid * h
            s[E_DRAG] += p[P_BE] * w_e * w_e_mid * h + drag * w_o_mid * h
            if abs(applied_o * p[P_IG]) < p[P_DRAG_C] and (abs(w_disk) <= 1e-3
                                                           or w_o * w_o_new < 0.0):
                # The disk sticks against its drag: its kinetic energy is lost to drag.
                s[E_DRAG] += 0.5 * j_o * w_o_new * w_o_new
                w_o_new = 0.0
            p_slip = t_cl * (w_e_mid - w_o_mid)
            s[E_SLIP] += p_slip * h
            if f_n > 0.0 and not unlocked_now and (w_e - w_o) * (w_e_new - w_o_new) <= 0.0:
                # The slip crossed zero: lock, sharing momentum; the lost kinetic
                # energy is dissipated in the clutch.
                w_lock = (j_e * w_e_new + j_o * w_o_new) / (j_e + j_o)
                s[E_SLIP] += (0.5 * j_e * w_e_new * w_e_new + 0.5 * j_o * w_o_new * w_o_new
                              - 0.5 * (j_e + j_o) * w_lock * w_lock)
                w_e_new = w_lock
                w_o_new = w_lock
                locked = True

        s[ACC_E] = (w_e_new - w_e) / h
        s[ACC_O] = (w_o_new - w_o) / h
        s[I_M] = i_m
        s[TH_M] = th_m_new
        s[W_M] = w_m_new
        s[TH_A] = th_a_new
        s[W_A] = w_a_new
        s[W_E] = w_e_new
        s[W_O] = w_o_new
        s[LOCKED] = 1.0 if locked else 0.0
        s[T_CL] = t_cl
        s[F_N] = f_n
        s[T_A] = t_a
        s[T_E] = t_e
        s[T_M] = t_m
        s[T_DRAG] = drag
        s[P_SLIP] = p_slip
        # Self-energizing while the friction torque on the plate assists engagement.
        s[SELF_ENERGIZING] = 1.0 if (f_n > 0.0 and t_cl > 0.0) else 0.0
        s[TIME] += h
