"""Physics of the dispersion indicator on synthetic sequences (no gear model needed)."""

from __future__ import annotations

import numpy as np
import pytest

from gear_env.analysis.indicators import best_period, best_period_nb, dispersion, dispersion_nb


@pytest.mark.parametrize("period", [1, 2, 3, 5, 7, 11, 16])
def test_exact_period_p_sequence_has_zero_dispersion(period):
    rng = np.random.default_rng(period)
    orbit = rng.normal(size=(period, 2)) + np.array([1.2, 0.0])
    pts = np.tile(orbit, (64 // period + 1, 1))[:40]
    assert dispersion(pts) == 0.0
    assert best_period(pts) == period


def test_period_17_is_beyond_max_period():
    rng = np.random.default_rng(17)
    pts = np.tile(rng.normal(size=(17, 2)), (3, 1))
    assert dispersion(pts, max_period=16) > 0.3
    assert best_period(pts, max_period=16) is None
    assert best_period(pts, max_period=17) == 17


def test_random_sequence_has_large_dispersion():
    rng = np.random.default_rng(0)
    values = [dispersion(rng.normal(size=(32, 2))) for _ in range(200)]
    # iid points about the origin: E R_p^2 = 2 S^2 and M = S, so D ~ sqrt2/(sqrt2+1) = 0.59,
    # a little less because of the minimum over 16 lags; a period-p orbit gives 0.
    assert 0.4 < np.median(values) < 0.59
    assert min(values) > 0.3


def test_logistic_map_chaos_is_large_and_period_two_window_is_zero():
    def logistic(r, n=32, burn=2000):
        x = 0.3
        for _ in range(burn):
            x = r * x * (1 - x)
        out = np.empty(n)
        for k in range(n):
            x = r * x * (1 - x)
            out[k] = x
        return out

    assert dispersion(logistic(4.0)) > 0.2
    assert dispersion(logistic(3.2)) < 1e-6  # period-2 window of the logistic map
    assert best_period(logistic(3.2)) == 2
    assert best_period(logistic(3.5)) == 4


def test_noisy_fixed_point_stays_below_chaos():
    # A fixed point at distance ~1 from the origin with a 1 % noise cloud: the floor
    # eta * M keeps D small although R_1 / S is O(1) for such a cloud, as for chaos.
    rng = np.random.default_rng(1)
    pts = np.array([1.0, 0.3]) + 0.01 * rng.normal(size=(32, 2))
    chaos = np.array([1.0, 0.3]) + 0.3 * rng.normal(size=(32, 2))
    assert dispersion(pts) < 0.02
    assert dispersion(chaos) > 10 * dispersion(pts)
    assert dispersion(pts, floor=0.0) > 0.5  # the pure ratio cannot tell them apart


def test_noisy_period_three_stays_below_chaos():
    rng = np.random.default_rng(2)
    orbit = np.array([[1.5, 0.1], [0.2, -0.4], [-0.8, 0.9]])
    pts = np.tile(orbit, (11, 1))[:32] + 0.01 * rng.normal(size=(32, 2))
    assert dispersion(pts) < 0.02
    assert best_period(pts) is None  # noise exceeds the clean-orbit tolerance
    assert best_period(pts, rel_tol=1.5) == 3


def test_scale_invariance_and_njit_core_agree():
    rng = np.random.default_rng(3)
    pts = rng.normal(size=(32, 2)) + 2.0
    d = dispersion(pts)
    assert dispersion(1e3 * pts) == pytest.approx(d, rel=1e-12)
    assert dispersion_nb(pts, 16, 1.0) == d
    assert best_period_nb(np.tile([[0.0], [1.0]], (5, 1)), 16, 1.0, 2e-3, 0.0) == 2


def test_upper_bound():
    # Alternating sign with a slow drift maximises R_1 relative to S.
    n = 32
    pts = np.array([[(-1.0) ** k] for k in range(n)])
    pts[:, 0] += np.linspace(0, 1e-3, n)
    assert dispersion(pts, max_period=1, floor=0.0) <= 2 * np.sqrt(n / (n - 1)) / np.sqrt(2) + 1e-12
    assert dispersion(pts, max_period=1) <= 2 * np.sqrt(n / (n - 1)) / (np.sqrt(2) + 1) + 1e-12


def test_fixed_point_at_origin_is_periodic():
    assert dispersion(np.zeros((32, 2))) == 0.0
    assert best_period(np.zeros((32, 2))) == 1


@pytest.mark.parametrize(
    ("points", "kwargs", "match"),
    [
        (np.zeros((1, 2)), {}, "`points`"),
        (np.zeros((4, 2, 2)), {}, "`points`"),
        (np.array([[np.nan, 0.0], [0.0, 0.0]]), {}, "`points` must be finite"),
        ("abc", {}, "`points`"),
        (np.zeros((8, 2)), {"max_period": 0}, "`max_period`"),
        (np.zeros((8, 2)), {"floor": -1.0}, "`floor`"),
    ],
)
def test_bad_input(points, kwargs, match):
    with pytest.raises(ValueError, match=match):
        dispersion(points, **kwargs)


def test_bad_tol():
    with pytest.raises(ValueError, match="`tol`"):
        best_period(np.zeros((8, 2)), tol=-0.1)
    with pytest.raises(ValueError, match="`rel_tol`"):
        best_period(np.zeros((8, 2)), rel_tol=-1)
