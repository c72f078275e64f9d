# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
The Monte Carlo summary of a sobol, lhs or random design over uncertainty ranges.

Per launch scenario: the share of launches reaching ENGAGED within a stated time,
with its 95 % Wilson interval (``scipy.stats.binomtest``), and the distribution of
the tracking RMS error (histogram and quantiles).
"""

import math

from clutch_actuator.sweep.maps import make_figure
import numpy as np

#: Scenarios that command a LAUNCH: the Monte Carlo share of ENGAGED.
LAUNCH_SCENARIOS = ('launch', 'reverse', 'release')
#: Default stated time [s from the scenario start]. The default launch plans ENGAGED
#: at 0.2 s (LAUNCH) + 5 s (approach) + 1 s (stroke) + 0.3 s (sync dwell) = 6.5 s (the
#: graph gives 6.65 s: sync at 6.35 s, README); one more stroke time (1 s) covers a
#: later kiss point or a slower synchronization under the uncertainty.
DEFAULT_ENGAGE_WITHIN = 7.5
#: Statuses that are not an outcome of the plant (the case did not run): left out of
#: the share and counted beside it.
NOT_RUN = ('refused', 'error')
QUANTILES = (0.05, 0.25, 0.5, 0.75, 0.95)


def monte_carlo(results, scenario, within):
    """
    Return the Monte Carlo summary of one launch scenario.

    A case reached ENGAGED in time when ``engaged_time_s`` <= ``within``. Cases
    with status ``refused`` or ``error`` did not run the plant and are left out of the
    share (counted in ``not_run``); self-locked, diverged and not engaged cases count
    as not engaged. The 95 % interval is Wilson's
    (``scipy.stats.binomtest(k, n).proportion_ci(0.95, 'wilson')``).

    :param within: the stated time [s from the scenario start]
    :return: dict ``scenario``, ``engage_within_s``, ``runs`` (n), ``engaged_in_time``
        (k), ``share``, ``ci95`` ([low, high]), ``not_run`` (status -> count),
        ``never_engaged``, ``engaged_late``, ``tracking_rms`` (``cases``, ``mean``,
        ``max``, ``quantiles`` {q: value})
    """
    from scipy.stats import binomtest
    sel = results.columns['scenario'] == scenario
    status = results.columns['status'][sel]
    ran = ~np.isin(status, NOT_RUN)
    t = results.column('engaged_time_s')[sel]
    in_time = ran & np.isfinite(t) & (t <= within)
    n, k = int(np.count_nonzero(ran)), int(np.count_nonzero(in_time))
    out = {'scenario': scenario, 'engage_within_s': float(within), 'runs': n,
           'engaged_in_time': k, 'share': None, 'ci95': None,
           'not_run': {s: int(np.count_nonzero(status == s)) for s in NOT_RUN
                       if np.any(status == s)},
           'never_engaged': int(np.count_nonzero(ran & ~np.isfinite(t))),
           'engaged_late': int(np.count_nonzero(ran & np.isfinite(t) & (t > within)))}
    if n:
        ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method='wilson')
        out.update(share=k / n, ci95=[float(ci.low), float(ci.high)])
    rms = results.column('tracking_rms_rad')[sel]
    rms = rms[ran & np.isfinite(rms)]
    out['tracking_rms'] = {'cases': int(rms.size),
                           'mean': float(rms.mean()) if rms.size else None,
                           'max': float(rms.max()) if rms.size else None,
                           'quantiles': {str(q): float(np.quantile(rms, q)) if rms.size
                                         else None for q in QUANTILES}}
    return out


def montecarlo_figure(results, summary):
    """Draw the engaged-time and tracking-error distributions of one Monte Carlo scenario."""
    scenario, within = summary['scenario'], summary['engage_within_s']
    sel = results.columns['scenario'] == scenario
    ran = ~np.isin(results.columns['status'][sel], NOT_RUN)
    t = np.where(ran, results.column('engaged_time_s')[sel], np.nan)
    rms = np.where(ran, results.column('tracking_rms_rad')[sel], np.nan)
    in_time = np.isfinite(t) & (t <= within)
    fig = make_figure((12.0, 5.0))
    left, right = fig.subplots(1, 2)
    finite = np.isfinite(t)
    if finite.any():
        left.hist(t[finite], bins=_bins(t[finite]), color='C0')
    left.axvline(within, color='tab:red', linewidth=1.6,
                 label=f'stated time {within:g} s')
    share = summary['share']
    text = ('no case ran' if share is None else
            f'{summary["engaged_in_time"]} of {summary["runs"]} in time: {share:.1%} '
            f'(95 % Wilson {summary["ci95"][0]:.1%} to {summary["ci95"][1]:.1%}), '
            f'never ENGAGED: {summary["never_engaged"]}')
    left.set(title='time of the first ENGAGED state\n' + text,
             xlabel='time from the scenario start [s]', ylabel='cases')
    left.legend(loc='upper right', fontsize='small')
    left.grid(True, alpha=0.3)
    ok = np.isfinite(rms)
    if ok.any():
        bins = _bins(rms[ok])
        right.hist([rms[ok & in_time], rms[ok & ~in_time]], bins=bins, stacked=True,
                   color=['C0', 'C1'], label=[f'ENGAGED within {within:g} s', 'not in time'])
        styles = {'0.05': ':', '0.5': '--', '0.95': ':'}
        for q, style in styles.items():
            value = summary['tracking_rms']['quantiles'][q]
            right.axvline(value, color='k', linestyle=style, linewidth=1.0,
                          label=f'{float(q):.0%} quantile {value:.3g} rad')
        right.legend(loc='upper right', fontsize='small')
    else:
        right.text(0.5, 0.5, 'tracking_rms_rad: no value in any case', ha='center',
                   va='center', transform=right.transAxes)
    right.set(title='tracking error: RMS of e_m over each case',
              xlabel='tracking RMS error [rad]', ylabel='cases')
    right.grid(True, alpha=0.3)
    fig.suptitle(f'Monte Carlo ({results.kind}, {summary["runs"]} runs), scenario {scenario}')
    return fig


def _bins(values):
    return int(min(40, max(5, math.ceil(math.sqrt(values.size)))))
