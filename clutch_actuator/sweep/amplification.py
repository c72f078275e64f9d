# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Fig. 10 of the paper from the sweep beside eq. (16), and self-locking against eq. (22).

:func:`fig10_figure`: (left) the gain characteristics gamma_1 = mu R_c and
gamma_2 = 2 r_p tan(alpha) over alpha, from the equations alone; (right) the
torque amplification Upsilon = T_c / T_a of eq. (16) over alpha for the swept mu
as lines, the simulated ``amplification_ratio`` of the forward cases as points.
:func:`locking_check` counts the self-locked cases against the prediction of (22).
Equations from :mod:`clutch_actuator.core.design`.
"""

import math

from clutch_actuator.core.design import gain_characteristics, releasable, torque_amplification
from clutch_actuator.sweep.maps import make_figure, MAX_LISTED, Skipped
from clutch_actuator.sweep.report_data import (
    ALPHA_NAME, case_values, distinct, MU_NOMINAL, plant_first, role)
import numpy as np

#: Scenarios whose clutch slips forward (self-energizing): the points of Fig. 10.
FORWARD_SCENARIOS = ('launch', 'release')


def eq16(mu, alpha_deg, clutch_radius, pinion_radius):
    """
    Return Upsilon of eq. (16) per case (:func:`torque_amplification`), inf where self-locking.

    :param mu: mu per case [-]; ``alpha_deg`` [deg], ``clutch_radius`` and
        ``pinion_radius`` [m] likewise (arrays of one length)
    """
    out = np.full(np.shape(mu), np.nan)
    ok = (np.isfinite(mu) & (mu >= 0) & np.isfinite(alpha_deg) & (alpha_deg >= 0)
          & (alpha_deg < 90) & (clutch_radius > 0) & (pinion_radius > 0))
    for radii in {(a, b) for a, b in zip(clutch_radius[ok], pinion_radius[ok])}:
        group = ok & (clutch_radius == radii[0]) & (pinion_radius == radii[1])
        out[group] = torque_amplification(mu[group], alpha_deg[group], *radii)
    return out


def _curve_mus(mu):
    mus = distinct(mu)
    if mus.size <= 8:
        return mus
    return np.unique(np.round(np.linspace(mus[0], mus[-1], 5), 4))


def fig10_figure(results, marks):
    """
    Draw Fig. 10 from simulation beside eq. (16).

    Left: gamma_1 = mu R_c (the base mu_min and mu_max of Assumption 1, and each mu of
    the right panel) and gamma_2 = 2 r_p tan(alpha) over alpha
    (:func:`gain_characteristics`); the design is releasable (22) where gamma_2 lies
    above gamma_1max. Right: Upsilon = T_c / T_a of eq. (16), exact form
    (:func:`torque_amplification`), over alpha for each mu (the swept values, five over
    their range when more than eight, else the base mu), with the simulated
    ``amplification_ratio`` of the forward cases (scenarios :data:`FORWARD_SCENARIOS`)
    as points and the forward cases that self-locked on the top edge.

    The comparison with eq. (16) is given per point as the relative deviation
    Upsilon_sim / Upsilon_16 - 1 and as the offset of the inverse, T_a / T_c (sim) -
    T_a / T_c (16): the simulated plate torque also carries the worm-shaft friction
    and the return spring that (16) neglects, (T_fa + T_rs) / T_c, a nearly constant
    offset of the inverse that makes the relative deviation grow toward the boundary,
    where (16)'s gamma_2 - gamma_1 goes to 0.

    :return: (matplotlib Figure, data dict with the points and their eq. (16) values)
    :raises Skipped: alpha is not swept, or no forward case measured Upsilon or self-locked
    """
    alphas = [p for p in plant_first(results.parameters) if role(p) == 'alpha']
    alpha_p = next((p for p in alphas if distinct(results.column(p.name)).size > 1),
                   alphas[0] if alphas else None)
    if alpha_p is None:
        raise Skipped(f'the design does not sweep the inclined angle alpha (model.{ALPHA_NAME})'
                      '; Fig. 10 is drawn over it')
    fwd = np.isin(results.columns['scenario'], FORWARD_SCENARIOS)
    if not fwd.any():
        raise Skipped('no case of a forward (self-energizing) scenario (' +
                      ', '.join(FORWARD_SCENARIOS) + '): eq. (16) is the forward ratio')
    if distinct(results.column(alpha_p.name)[fwd]).size < 2:
        raise Skipped(f'{alpha_p.name} takes a single value in the forward cases')
    ups = results.column('amplification_ratio')[fwd]
    locked = marks[fwd] == 'self_locked'
    if not np.isfinite(ups).any() and not locked.any():
        raise Skipped('no forward case measured amplification_ratio (T_c / T_a while '
                      'slipping) and none self-locked: nothing from simulation to draw')
    alpha = results.column(alpha_p.name)[fwd]
    mu = case_values(results, MU_NOMINAL, fwd)
    r_c = case_values(results, 'clutch.radius', fwd)
    r_p = case_values(results, 'plate.pinion_radius', fwd)
    base = results.base
    base_rc, base_rp = base.clutch.radius, base.plate.pinion_radius
    mus = _curve_mus(mu)
    a_hi = max(30.0, float(np.nanmax(alpha)) + 2.0)
    grid = np.linspace(0.05, a_hi, 600)
    from matplotlib import colormaps
    from matplotlib.colors import Normalize
    cmap = colormaps['viridis']
    norm = Normalize(float(mus.min()), float(mus.max()) if mus.max() > mus.min()
                     else float(mus.min()) + 1e-9)

    def color(value):
        return cmap(norm(value)) if mus.size > 1 else 'C0'

    fig = make_figure((13.0, 5.8))
    left, right = fig.subplots(1, 2)
    gains = gain_characteristics(grid, base.clutch.friction_coefficient_min,
                                 base.clutch.friction_coefficient_max, base_rc, base_rp)
    left.plot(grid, gains['gamma2'] * 1e3, color='k', linewidth=2.0,
              label=r'$\gamma_2 = 2 r_p \tan\alpha$')
    left.plot(grid, gains['gamma1_max'] * 1e3, 'k--',
              label=rf'$\gamma_{{1\max}}$ ($\mu_{{\max}}$ = '
                    f'{base.clutch.friction_coefficient_max:g})')
    left.plot(grid, gains['gamma1_min'] * 1e3, 'k:',
              label=rf'$\gamma_{{1\min}}$ ($\mu_{{\min}}$ = '
                    f'{base.clutch.friction_coefficient_min:g})')
    left.axvspan(0.0, gains['alpha_min_deg'], color='tab:red', alpha=0.12,
                 label=rf'violates (22): $\alpha$ < {gains["alpha_min_deg"]:.2f} deg')
    for k, value in enumerate(mus):
        left.axhline(value * base_rc * 1e3, color=color(value), linewidth=0.9, alpha=0.8,
                     label=r'$\gamma_1 = \mu R_c$ of the $\mu$ on the right' if k == 0 else None)
    left.vlines(distinct(alpha), 0.0, 0.03, transform=left.get_xaxis_transform(),
                color='0.6', linewidth=0.5)
    left.set(title='Fig. 10 (left): gain characteristics, eqs (15), (17), (22)',
             xlabel=r'inclined surface angle $\alpha$ [deg]', ylabel=r'gain $\gamma$ [mm]',
             xlim=(0.0, a_hi), ylim=(0.0, float(gains['gamma2'][-1]) * 1e3 * 1.05))
    left.grid(True, alpha=0.3)
    left.legend(loc='upper left', fontsize='small')

    curves = {}
    top = 100.0
    many = mus.size > 4
    for k, value in enumerate(mus):
        curve = np.asarray(torque_amplification(float(value), grid, base_rc, base_rp),
                           dtype=float)
        curves[float(value)] = curve
        shown = np.where(np.isfinite(curve) & (curve <= top * 10), curve, np.nan)
        label = (r'eq. (16), one line per $\mu$' if k == 0 else None) if many else \
            rf'eq. (16), $\mu$ = {value:g}'
        right.plot(grid, shown, color=color(value), linewidth=1.4, label=label,
                   gid=f'eq16:{float(value)!r}')
    if mus.size > 1:
        from matplotlib.cm import ScalarMappable
        fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=right,
                     label=r'friction coefficient $\mu$ [-] (lines and points)')
    # Self-locked cases measure T_c / T_a < 0 (the motor holds the plate back): drawn as
    # X on the top edge, not on the log axis.
    finite = np.isfinite(ups) & (ups > 0) & ~locked
    expected = eq16(mu, alpha, r_c, r_p)
    if finite.any():
        right.scatter(alpha[finite], ups[finite], c=mu[finite] if mus.size > 1 else 'C0',
                      cmap=cmap if mus.size > 1 else None, norm=norm if mus.size > 1 else None,
                      edgecolors='k', linewidths=0.6, s=30, zorder=4,
                      label='simulation: T_c / T_a while slipping', gid='simulated')
    if locked.any():
        right.scatter(alpha[locked], np.full(int(locked.sum()), top * 0.8), marker='X',
                      color='k', s=40, zorder=5, clip_on=False,
                      label='self-locked in simulation (eq. 16: infinite)', gid='locked')
    values = np.concatenate([ups[finite], *[c[np.isfinite(c)] for c in curves.values()]])
    low = float(values[values > 0].min()) if np.any(values > 0) else 0.1
    right.set_yscale('log')
    right.set(title='Fig. 10 (right): torque amplification ratio, eq. (16) and simulation',
              xlabel=r'inclined surface angle $\alpha$ [deg]',
              ylabel=r'$\Upsilon = T_c / T_a$ [-]', xlim=(0.0, a_hi),
              ylim=(10 ** math.floor(math.log10(low)), top))
    right.grid(True, which='both', alpha=0.3)
    right.legend(loc='lower left', fontsize='small')
    fig.suptitle(f'Fig. 10 from simulation: R_c = {base_rc:g} m, r_p = {base_rp:g} m'
                 + ('' if np.allclose(r_c, base_rc) and np.allclose(r_p, base_rp)
                    else ' (lines; the points use their own R_c, r_p)'))
    ids = np.asarray(results.columns['case_id'])[fwd]
    scen = results.columns['scenario'][fwd]
    compared = finite & np.isfinite(expected) & (expected > 0)
    with np.errstate(divide='ignore', invalid='ignore'):
        deviation = np.where(compared, ups / expected - 1.0, np.nan)
        offset = np.where(compared, 1.0 / ups - 1.0 / expected, np.nan)
    listed = np.flatnonzero(np.isfinite(ups))
    points = [{'case_id': ids[i], 'scenario': scen[i], 'mu': float(mu[i]),
               'alpha_deg': float(alpha[i]), 'simulated': float(ups[i]),
               'eq16': float(expected[i]), 'drawn': bool(finite[i]),
               'deviation': float(deviation[i]) if compared[i] else None,
               'inverse_offset': float(offset[i]) if compared[i] else None}
              for i in listed[:MAX_LISTED]]
    devs, offsets = deviation[compared], offset[compared]
    data = {'alpha': alpha_p.name, 'mu_curves': [float(v) for v in mus], 'points': points,
            'points_total': int(listed.size), 'drawn': int(np.count_nonzero(finite)),
            'self_locked_case_ids': ids[locked][:MAX_LISTED].tolist(),
            'self_locked_total': int(np.count_nonzero(locked)),
            'self_locked_eq16_finite': int(np.count_nonzero(np.isfinite(expected[locked]))),
            'median_abs_deviation': float(np.median(np.abs(devs))) if devs.size else None,
            'max_abs_deviation': float(np.max(np.abs(devs))) if devs.size else None,
            'inverse_offset': ({'median': float(np.median(offsets)), 'min': float(offsets.min()),
                                'max': float(offsets.max())} if offsets.size else None)}
    return fig, data


def locking_check(results, marks):
    """
    Return per scenario the self-locked cases against eq. (22) with the simulated mu.

    Predicted: ``releasable(mu, alpha, R_c, r_p)`` of :mod:`clutch_actuator.core.design`
    is False for the case's own mu (the simulated friction, in place of mu_max), alpha,
    R_c and r_p (swept columns, else the base). Observed: the case is marked
    self-locked. Only when mu or alpha is swept.

    :return: dict scenario -> {``both``, ``predicted_only``, ``observed_only``,
        ``neither`` (counts), ``observed_only_ids``, ``predicted_only_ids`` (up to 20
        case ids each)}; {} when neither mu nor alpha is swept
    """
    if not any(role(p) for p in results.parameters) or not len(results):
        return {}
    out = {}
    ids = np.asarray(results.columns['case_id'])
    for scenario in results.scenarios:
        sel = results.columns['scenario'] == scenario
        mu = case_values(results, MU_NOMINAL, sel)
        alpha = case_values(results, ALPHA_NAME, sel)
        r_c = case_values(results, 'clutch.radius', sel)
        r_p = case_values(results, 'plate.pinion_radius', sel)
        ok = np.isfinite(mu) & np.isfinite(alpha) & (alpha > 0) & (alpha < 90) & (mu >= 0)
        predicted = np.zeros(mu.size, dtype=bool)
        for radii in {(a, b) for a, b in zip(r_c[ok], r_p[ok]) if a > 0 and b > 0}:
            group = ok & (r_c == radii[0]) & (r_p == radii[1])
            predicted[group] = ~np.atleast_1d(releasable(mu[group], alpha[group], *radii))
        observed = marks[sel] == 'self_locked'
        scen_ids = ids[sel]
        out[scenario] = {
            'both': int(np.count_nonzero(predicted & observed)),
            'predicted_only': int(np.count_nonzero(predicted & ~observed)),
            'observed_only': int(np.count_nonzero(~predicted & observed)),
            'neither': int(np.count_nonzero(~predicted & ~observed)),
            'predicted_only_ids': scen_ids[predicted & ~observed][:20].tolist(),
            'observed_only_ids': scen_ids[~predicted & observed][:20].tolist()}
    return out
