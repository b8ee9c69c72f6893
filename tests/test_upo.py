"""Unstable periodic orbits of the mesh-period map (gear_env.analysis.upo)."""

from __future__ import annotations

import numpy as np
import pytest

from gear_env import dynamics as dyn
from gear_env.analysis import upo

OMEGA = 1.2  # the env's default, chaotic operating point
N = 128  # the env's steps_per_period
# Seeds for Newton: the period-1 and period-4 orbits at ω = 1.2, N = 128, found by
# search_periodic_orbit(1.2) and rounded to 7 decimals (so Newton has work to do).
SEED_P1 = [-3.86e-05, -5.12e-05, -1.20368e-02, 2.061976e-01, 2.51178e-02, -3.62402e-02,
           4.3e-06, 9.7e-06, 8.7768e-03, -3.29748e-02, -4.0609e-03, 5.5835e-03,
           7.880325e-01, 3.644418e-01]
SEED_P4 = [-1.238e-04, -3.95e-05, 1.779423e-01, 1.698953e-01, -7.66579e-02, -7.20851e-02,
           2.16e-05, 5.4e-06, -2.69722e-02, -2.65044e-02, 1.2143e-02, 1.07055e-02,
           4.975913e-01, 1.100588e-01]


@pytest.fixture(scope="module")
def orbit4():
    return upo.find_periodic_orbit(SEED_P4, OMEGA, 4, steps_per_period=N)


@pytest.fixture(scope="module")
def orbit1():
    return upo.find_periodic_orbit(SEED_P1, OMEGA, 1, steps_per_period=N)


@pytest.mark.parametrize("which", ["orbit1", "orbit4"])
def test_orbit_is_a_fixed_point_of_the_period_p_map_to_1e_8(which, request):
    o = request.getfixturevalue(which)
    p = o.period
    # Independently of Newton's own residual: iterate the kernel's map from x*_0.
    pts = dyn.period_map(o.points[0], np.full(p, OMEGA), steps_per_period=N)
    assert np.max(np.abs(pts[-1] - o.points[0])) < 1e-8
    assert o.residual < 1e-8
    # Consecutive points are images of each other, and the orbit is not a shorter one.
    for i in range(p - 1):
        assert np.max(np.abs(pts[i] - o.points[i + 1])) < 1e-8
    assert upo.minimal_period(o) == p
    # Newton moved from the 1e-7-rounded seed (the seed itself is not a fixed point).
    seed = np.array(SEED_P1 if p == 1 else SEED_P4)
    seed_res = dyn.period_map(seed, np.full(p, OMEGA), steps_per_period=N)[-1] - seed
    assert np.max(np.abs(seed_res)) > 1e-8


def test_orbits_are_saddles_with_one_unstable_multiplier(orbit1, orbit4):
    # One real unstable multiplier (flip saddle); everything else inside the unit circle.
    for o, lo, hi in ((orbit1, -1.45, -1.35), (orbit4, -1.67, -1.57)):
        assert o.n_unstable == 1
        mu = o.unstable_multipliers[0]
        assert abs(mu.imag) < 1e-9 and lo < mu.real < hi
        assert np.all(np.abs(o.multipliers[1:]) < 1.0)
    # The multipliers are those of the product of the per-point Jacobians.
    m = np.eye(14)
    for a in orbit4.jacobians:
        m = a @ m
    np.testing.assert_allclose(m, orbit4.monodromy, atol=1e-12)


def test_finite_difference_jacobian_converges_and_predicts_the_map(orbit4):
    x = orbit4.points[0]
    f0, a1, b1, c1 = upo.map_jacobian(x, OMEGA, steps_per_period=N, h=1e-6)
    _, a2, b2, c2 = upo.map_jacobian(x, OMEGA, steps_per_period=N, h=2e-6)
    _, a3, b3, _ = upo.map_jacobian(x, OMEGA, steps_per_period=N, h=1e-5)
    # Changing the step by 2x and 10x moves the Jacobian by ~1e-10 of its size
    # (measured: 6e-11 .. 2e-10 for h = 1e-5 .. 5e-7): converged, O(h²) + rounding.
    scale = np.max(np.abs(a1))
    assert np.max(np.abs(a1 - a2)) < 1e-8 * scale
    assert np.max(np.abs(a1 - a3)) < 1e-8 * scale
    assert np.max(np.abs(b1 - b2)) < 1e-8 * np.max(np.abs(b1))
    assert np.max(np.abs(b1 - b3)) < 1e-8 * np.max(np.abs(b1))
    np.testing.assert_allclose(f0, orbit4.points[1], atol=1e-8)
    # First-order prediction of a real perturbed step: error O(|δ|²), not O(|δ|).
    rng = np.random.default_rng(0)
    for eps in (1e-4, 1e-5):
        dx = eps * rng.standard_normal(14)
        dw = eps
        fx = dyn.period_map(x + dx, [OMEGA + dw], steps_per_period=N)[0]
        err = np.max(np.abs(fx - f0 - a1 @ dx - b1 * dw))
        assert err < 50.0 * eps**2
    # Δξ: the same check on the damping derivative (one-sided at Δξ = 0).
    p = orbit4.params.replace(delta_xi=1e-5)
    fx = dyn.period_map(x, [OMEGA], params=p, steps_per_period=N)[0]
    assert np.max(np.abs(fx - f0 - c1 * 1e-5)) < 1e-7
    assert np.max(np.abs(c1 - c2)) < 1e-4 * np.max(np.abs(c1))


def test_search_finds_the_period_one_saddle_first():
    o = upo.search_periodic_orbit(OMEGA, periods=(1,), steps_per_period=N, n_points=300)
    assert o.period == 1 and o.residual < 1e-8
    np.testing.assert_allclose(o.points[0], SEED_P1, atol=1e-6)


def test_close_returns_are_ordered_and_separated():
    pts = dyn.period_map(np.zeros(14), np.full(400, OMEGA), steps_per_period=N, record=300)
    idx = upo.close_returns(pts, 4, k=5)
    d = np.linalg.norm(pts[idx + 4] - pts[idx], axis=1)
    assert np.all(np.diff(d) >= 0.0)
    all_d = np.linalg.norm(pts[4:] - pts[:-4], axis=1)
    assert d[0] == pytest.approx(all_d.min())
    assert np.all(np.abs(np.subtract.outer(idx, idx))[~np.eye(5, dtype=bool)] > 4)


def test_bad_input_is_one_sentence():
    with pytest.raises(ValueError, match="`period` must be"):
        upo.find_periodic_orbit(SEED_P1, OMEGA, 0)
    with pytest.raises(ValueError, match="`omega` must be"):
        upo.find_periodic_orbit(SEED_P1, -1.0, 1)
    with pytest.raises(ValueError, match=r"`x0` must have shape \(14,\)"):
        upo.find_periodic_orbit(np.zeros(3), OMEGA, 1)
    # Newton from the zero state with one iteration cannot reach 1e-10: it says so.
    with pytest.raises(ValueError, match="Newton stopped at residual"):
        upo.find_periodic_orbit(np.zeros(14), OMEGA, 3, max_iter=1, steps_per_period=N)
    with pytest.raises(ValueError, match="`h` must be"):
        upo.map_jacobian(SEED_P1, OMEGA, h=0.0)


def test_periodic_orbits_lists_each_distinct_orbit_once():
    found = upo.periodic_orbits(OMEGA, periods=(1, 4), steps_per_period=N, n_points=300)
    # the first is the one search_periodic_orbit returns; the period-1 saddle is there
    first = upo.search_periodic_orbit(OMEGA, periods=(1, 4), steps_per_period=N, n_points=300)
    np.testing.assert_array_equal(found[0].points, first.points)
    assert [o.period for o in found] == sorted(o.period for o in found)
    np.testing.assert_allclose(found[0].points[0], SEED_P1, atol=1e-6)
    p4 = [o for o in found if o.period == 4]
    assert p4 and all(upo.minimal_period(o) == 4 and o.n_unstable >= 1 for o in p4)
    # no two are one orbit, and one orbit started at another of its points is the same
    for i, a in enumerate(found):
        for b in found[i + 1:]:
            assert not upo.same_orbit(a, b)
    shifted = upo.find_periodic_orbit(p4[0].points[2], OMEGA, 4, steps_per_period=N)
    assert upo.same_orbit(p4[0], shifted)
    with pytest.raises(ValueError, match="`atol` must be"):
        upo.periodic_orbits(OMEGA, periods=(1,), atol=0.0)
