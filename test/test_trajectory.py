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


@pytest.mark.parametrize('start,end,v0,a0,duration', [
    (0.0, 1.0, 0.0, 0.0, 1.0), (-0.279, 0.0, -9.43, -7.7, 5.0), (1.467, 0.0, -0.48, -30.0, 2.45),
    (-2.993, -3.0, -0.397, 15.0, 0.2), (2.0, 2.0, 0.0, 0.0, 0.5), (0.0, 0.0, 3.0, 0.0, 1e-3)])
def test_extent_is_the_range_the_samples_cover(start, end, v0, a0, duration):
    from clutch_actuator.core.trajectory import Quintic
    q = Quintic(1.0, duration, start, end, v0=v0, a0=a0)
    samples = [q.sample(t)[0] for t in np.linspace(q.t0, q.t_end, 20001)]
    low, high = q.extent()
    span = max(high - low, 1e-12)
    assert low == pytest.approx(min(samples), abs=1e-6 * span + 1e-12)
    assert high == pytest.approx(max(samples), abs=1e-6 * span + 1e-12)


def test_a_sequence_plays_its_segments_in_turn_and_refuses_a_gap():
    from clutch_actuator.core.trajectory import Quintic, Sequence
    first = Quintic(0.0, 0.2, -1.0, -1.1, v0=-1.0)
    second = Quintic(0.2, 1.0, -1.1, 0.0)
    seq = Sequence((first, second))
    assert seq.t0 == 0.0 and seq.t_end == pytest.approx(1.2) and seq.end == 0.0
    assert seq.sample(0.1) == first.sample(0.1)
    assert seq.sample(0.7) == second.sample(0.7)
    assert seq.sample(0.2) == pytest.approx(second.sample(0.2))
    assert seq.sample(5.0) == (0.0, 0.0, 0.0)
    assert seq.extent() == (pytest.approx(min(first.extent()[0], second.extent()[0])),
                            pytest.approx(max(first.extent()[1], second.extent()[1])))
    with pytest.raises(ValueError, match='where the previous one ends'):
        Sequence((first, Quintic(0.3, 1.0, -1.1, 0.0)))
    with pytest.raises(ValueError, match='at least one'):
        Sequence(())
