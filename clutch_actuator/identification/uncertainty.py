# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""
Confidence intervals that hold for correlated residuals: a block sandwich estimator.

The residuals of an identification fit are not independent: a simulation's
error, a sensor's lag or an unmodelled term (the hub's inertia, a stick a
sub-step early) stays for many samples. A covariance from (J^T J)^-1 s^2
then counts every sample as new information and the interval shrinks with
the record length whatever the error is (F_n(2 mm) = 1782.5 +/- 0.23 N
against the true 1800 N). Here:

* the **block length** comes from the residuals themselves: the integrated
  autocorrelation time tau = 1 + 2 sum rho(k), summed up to the first lag
  whose autocorrelation is not positive (Geyer's initial positive sequence),
  pooled over the records; a block is ``BLOCK_FACTOR`` (5) tau samples long,
  at least ``min_length``, so that blocks are nearly independent;
* the **covariance** is the cluster-robust sandwich over those blocks,
  (J^T J)^-1 (sum_b J_b^T r_b r_b^T J_b) (J^T J)^-1 times G / (G - 1) for G
  blocks (non-overlapping batch means; for white residuals the usual
  (J^T J)^-1 s^2);
* the **quantile** is Student's t with G_j - 1 degrees of freedom instead of
  1.96, G_j the number of blocks that effectively inform parameter j
  (:func:`effective_blocks`, Satterthwaite): with few independent blocks the
  variance itself is uncertain, and the interval widens honestly (12.7 at two
  blocks, 2.0 at sixty).

It is deterministic (no resampling, no seed): the same data give the same
intervals. A bootstrap would need a fit per resample (several seconds per
fit of the free-motion parameters); the sandwich needs the Jacobian of the
one fit.
"""

import math

import numpy as np
from scipy.stats import t as student_t

#: Block length over the integrated autocorrelation time.
BLOCK_FACTOR = 5.0
#: Confidence level of every interval.
LEVEL = 0.95


def autocorrelation_time(series):
    """
    Return the integrated autocorrelation time of residual series [samples], >= 1.

    tau = 1 + 2 sum_{k >= 1} rho(k) up to the first lag whose autocorrelation
    is not positive; rho is pooled over the series (each weighted by its
    length), each series with its mean removed.

    :param series: list of one-dimensional arrays in time order
    """
    series = [np.asarray(x, float) for x in series if np.asarray(x).size > 2]
    if not series:
        return 1.0
    longest = max(x.size for x in series)
    acov = np.zeros(longest)
    count = np.zeros(longest)
    for x in series:
        x = x - x.mean()
        n = x.size
        spec = np.fft.rfft(x, 2 * n)
        full = np.fft.irfft(spec * np.conj(spec))[:n]
        acov[:n] += full
        count[:n] += np.arange(n, 0, -1)
    if acov[0] <= 0.0:
        return 1.0
    rho = (acov / np.maximum(count, 1.0)) / (acov[0] / count[0])
    nonpositive = np.flatnonzero(rho[1:] <= 0.0)
    stop = int(nonpositive[0]) + 1 if nonpositive.size else rho.size
    return max(1.0, 1.0 + 2.0 * float(np.sum(rho[1:stop])))


def block_length(series, min_length=1, factor=BLOCK_FACTOR):
    """
    Return the block length for :func:`sandwich` from the residuals [samples].

    :param series: residual series in time order (see :func:`autocorrelation_time`)
    :param min_length: shortest block (e.g. the fit's window)
    :param factor: block length over the autocorrelation time
    """
    return max(int(min_length), int(math.ceil(factor * autocorrelation_time(series))))


def block_ids(lengths, length):
    """
    Return the block of every residual row: consecutive runs of ``length`` per series.

    A series' last, shorter run joins its previous block when it is under half a
    block; blocks never span two series.

    :param lengths: number of rows of each series, in row order
    :param length: block length [rows]
    """
    ids, offset = [], 0
    for n in lengths:
        n = int(n)
        if n <= 0:
            continue
        count = max(1, n // length + (1 if n % length >= length / 2 else 0))
        local = np.minimum(np.arange(n) // length, count - 1)
        ids.append(offset + local)
        offset += count
    return np.concatenate(ids) if ids else np.zeros(0, int)


def sandwich(jac, res, blocks):
    """
    Return the block-robust covariance of least-squares parameters and the block count.

    (J^T J)^-1 S (J^T J)^-1 G / (G - 1), S = sum_b g_b g_b^T, g_b = J_b^T r_b,
    over the G blocks that carry information (a block where J is 0 does not count).

    :param jac: Jacobian of the residuals (rows: residuals; columns: parameters)
    :param res: residuals at the solution
    :param blocks: block index of every row (:func:`block_ids`)
    :return: (covariance, G)
    """
    jac = np.asarray(jac, float)
    res = np.asarray(res, float)
    bread = np.linalg.pinv(jac.T @ jac)
    scores = np.zeros((int(blocks.max()) + 1, jac.shape[1]))
    np.add.at(scores, blocks, jac * res[:, None])
    informed = np.zeros(scores.shape[0], bool)
    np.logical_or.at(informed, blocks, np.any(jac != 0.0, axis=1))
    used = int(informed.sum())
    meat = scores.T @ scores
    return used / max(used - 1, 1) * bread @ meat @ bread, used


def effective_blocks(jac, blocks):
    """
    Return per parameter how many independent blocks inform it (Satterthwaite).

    The sandwich's variance of parameter j is a sum over blocks of (a_b^T r_b)^2
    with a_b the block's rows of J (J^T J)^-1; for residuals of equal variance
    block b contributes v_bj = ||a_bj||^2 to it, and the sum has about
    (sum_b v_bj)^2 / sum_b v_bj^2 degrees of freedom: G when every block informs
    j alike, 1 when one block does. A parameter that rests on a few events
    (a breakaway, the stretch of stroke next to a table point) gets few, its
    variance estimate is itself uncertain, and its t quantile wide.

    :param jac: Jacobian of the residuals
    :param blocks: block index of every row
    :return: array of degrees of freedom, one per parameter (>= 1)
    """
    jac = np.asarray(jac, float)
    lever = jac @ np.linalg.pinv(jac.T @ jac)
    v = np.zeros((int(blocks.max()) + 1, jac.shape[1]))
    np.add.at(v, blocks, lever ** 2)
    total = v.sum(axis=0)
    square = (v ** 2).sum(axis=0)
    with np.errstate(divide='ignore', invalid='ignore'):
        dof = np.where(square > 0.0, total ** 2 / square, 1.0)
    return np.maximum(dof, 1.0)


def quantile(blocks_used, level=LEVEL):
    """
    Return the two-sided ``level`` quantile of Student's t with G - 1 degrees of freedom.

    :param blocks_used: G, the number of (effective) informative blocks; an
        array gives one quantile per entry; below 2: inf
    :param level: confidence level
    """
    g = np.asarray(blocks_used, float)
    out = np.where(g >= 2.0, student_t.ppf(0.5 + level / 2.0, np.maximum(g - 1.0, 1.0)),
                   np.inf)
    return float(out) if out.ndim == 0 else out


def correlation(cov):
    """Return the correlation matrix of a covariance (0 where a variance is 0)."""
    std = np.sqrt(np.abs(np.diag(cov)))
    with np.errstate(divide='ignore', invalid='ignore'):
        corr = np.where(np.outer(std, std) > 0.0, cov / np.outer(std, std), 0.0)
    np.fill_diagonal(corr, 1.0)
    return corr


__all__ = ['BLOCK_FACTOR', 'LEVEL', 'autocorrelation_time', 'block_ids', 'block_length',
           'correlation', 'effective_blocks', 'quantile', 'sandwich']
