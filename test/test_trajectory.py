# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
"""Quintic segments and the fine interpolation between coarse target samples."""

import math

from clutch_actuator.core.trajectory import hermite5, Quintic, quintic_coefficients
import numpy as np
import pytest


def test_coefficients_meet_both_end_states():
    h, start, end = 0.3, (0.5, -2.0, 40.0), (1.7, 3.0, -25.0)
    c = quintic_coefficients(h, *start, *end)
    poly = np.polynomial.Polynomial(c)
    for k, (s0, s1) in enumerate(zip(start, end)):
        deriv = poly.deriv(k) if k else poly
        assert deriv(0.0) == pytest.approx(s0, abs=1e-12)
        assert deriv(h) == pytest.approx(s1, rel=1e-9, abs=1e-9)


def test_hermite_between_samples_of_a_quintic_reproduces_it():
    q = Quintic(t0=1.0, duration=0.5, start=-3.0, end=0.4, v0=1.5, a0=-20.0)
    knots = np.arange(1.0, 1.61, 0.01)          # the supervisor's 10 ms samples
    for t0, t1 in zip(knots[:-1], knots[1:]):
        for t in np.linspace(t0, t1, 11):
            got = hermite5(t0, q.sample(t0), t1, q.sample(t1), t)
            assert got == pytest.approx(q.sample(t), abs=1e-9)


def test_hermite_is_continuous_in_position_velocity_and_acceleration():
    # Samples of a trajectory that is not a single polynomial (re-plans inside cycles):
    # each segment's polynomial starts and ends in the knot states, so both sides of
    # every knot meet there in position, velocity and acceleration.
    rng = np.random.default_rng(3)
    times = np.cumsum(rng.uniform(0.005, 0.02, 12))
    states = [tuple(rng.normal(0.0, [1.0, 10.0, 100.0])) for _ in times]
    for i in range(len(times) - 1):
        h = times[i + 1] - times[i]
        poly = np.polynomial.Polynomial(quintic_coefficients(h, *states[i], *states[i + 1]))
        for k in range(3):
            deriv = poly.deriv(k) if k else poly
            assert deriv(0.0) == pytest.approx(states[i][k], rel=1e-9, abs=1e-9)
            assert deriv(h) == pytest.approx(states[i + 1][k], rel=1e-6, abs=1e-6)
        mid = times[i] + 0.5 * h
        assert hermite5(times[i], states[i], times[i + 1], states[i + 1], mid) == \
            pytest.approx((poly(0.5 * h), poly.deriv(1)(0.5 * h), poly.deriv(2)(0.5 * h)))


def test_hermite_holds_outside_its_interval_and_on_a_degenerate_one():
    s0, s1 = (1.0, 2.0, 3.0), (4.0, 5.0, 6.0)
    assert hermite5(0.0, s0, 1.0, s1, -1.0) == s0
    assert hermite5(0.0, s0, 1.0, s1, 2.0) == s1
    assert hermite5(1.0, s0, 1.0, s1, 1.5) == s0
    mid = hermite5(0.0, s0, 1.0, s1, 0.5)
    assert all(math.isfinite(x) for x in mid)


def test_quintic_from_rest_is_the_minimum_jerk_profile():
    q = Quintic(t0=0.0, duration=2.0, start=1.0, end=3.0)
    for s in (0.1, 0.5, 0.9):
        p, v, a = q.sample(2.0 * s)
        assert p == pytest.approx(1.0 + 2.0 * (10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5))
        assert v == pytest.approx(2.0 * (30 * s ** 2 - 60 * s ** 3 + 30 * s ** 4) / 2.0)
    assert q.sample(-1.0) == (1.0, 0.0, 0.0) and q.sample(5.0) == (3.0, 0.0, 0.0)
    with pytest.raises(ValueError, match='duration'):
        Quintic(t0=0.0, duration=0.0, start=0.0, end=1.0)
