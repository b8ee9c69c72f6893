"""Largest Lyapunov exponent: analytic linear limit, consistency and bad input."""

from __future__ import annotations

import numpy as np
import pytest

from gear_env.analysis.lyapunov import finite_time_lyapunov, lyapunov, lyapunov_sweep
from gear_env.params import ModelParams

# MODEL.md, "Parameters (defaults)", typed in again so the matrix below does not depend
# on ModelParams or the kernel.
XI1 = [0.043, 0.043, 0.016, 0.0076, 0.0076, 0.0028, 0.084]
XI2 = [0.041, 0.041, 0.013, 0.0071, 0.0071, 0.002, 0.084]
K1 = [0.98, 0.98, 0.61, 0.92, 0.92, 0.61, 1.0]
F_M, B = 0.1, 1.0
K2 = [K1[6] * x / XI1[6] for x in XI2]  # MODEL.md: k_i2 = k71 xi_i2 / xi71


def linear_system():
    """(A, c) of dx/dτ = A x + c for MODEL.md's equations with μ = 0, f_at = 0, κ = 1,
    and the mesh in contact (x13 > b, so f(x13) = x13 − b)."""
    a = np.zeros((14, 14))
    c = np.zeros(14)
    # (row of the acceleration, sign of the mesh term M_i) for i = 2, 3, 5, 6 (1-based);
    # i = 1 and 4 carry μ λ(θ) and vanish at μ = 0.
    sign = {1: 0.0, 2: -1.0, 3: +1.0, 4: 0.0, 5: +1.0, 6: -1.0}
    for i in range(1, 7):
        pos, vel = 2 * (i - 1), 2 * (i - 1) + 1
        a[pos, vel] = 1.0
        a[vel, vel] = -2.0 * XI1[i - 1]
        a[vel, pos] = -K1[i - 1]
        s = sign[i]
        a[vel, 13] += s * 2.0 * XI2[i - 1]  # M_i = 2 ξ_i2 x14 + k_i2 (x13 − b)
        a[vel, 12] += s * K2[i - 1]
        c[vel] += -s * K2[i - 1] * B
    a[12, 13] = 1.0
    a[13] = a[3] - a[9]  # dx14 = dx4 − dx10 − 2 ξ71 x14 − k71 (x13 − b) + f_m
    c[13] = c[3] - c[9]
    a[13, 13] -= 2.0 * XI1[6]
    a[13, 12] -= K1[6]
    c[13] += K1[6] * B + F_M
    return a, c


def test_damped_linear_case_matches_slowest_decay_rate():
    a, c = linear_system()
    rate = np.linalg.eigvals(a).real.max()
    x_eq = np.linalg.solve(a, -c)
    assert x_eq[12] > 1.05  # the mesh stays in contact: the system really is linear
    params = ModelParams(f_at=0.0, mu=0.0)
    r = lyapunov(params, 0.5, transient=0, n_periods=6000, steps_per_period=32, u0=x_eq)
    # Finite-time bias ~ log(projection) / τ with τ = 6000 · 4π ≈ 7.5e4.
    assert r.exponent == pytest.approx(rate, rel=0.03)
    assert r.history.shape == (6000,) and r.tau[-1] == pytest.approx(6000 * 4 * np.pi)
    assert abs(r.history[-1] - rate) < abs(r.history[100] - rate)  # it converges
    assert np.all(np.abs(r.points[:, 12] - x_eq[12]) < 1e-6)


def test_finite_time_matches_lyapunov_and_delta_xi_damps():
    params = ModelParams()
    x0 = lyapunov(params, 1.2, transient=300, n_periods=1).final_state
    om = np.full(400, 1.2)
    lam = finite_time_lyapunov(x0, om, params=params)
    ref = lyapunov(params, 1.2, transient=0, n_periods=400, u0=x0).exponent
    assert lam == pytest.approx(ref, rel=1e-12)
    assert lam > 0.005  # ω = 1.2 is chaotic (see test_analysis_regime)
    damped = finite_time_lyapunov(x0, om, params=params, delta_xi=np.full(400, 0.3))
    assert damped < 0.0  # strong added mesh damping kills the chaos


def test_sweep_equals_single_calls_with_noise():
    w = [0.7, 1.21]
    lam, pts = lyapunov_sweep(omegas=w, variance=0.000522, seed=3, transient=50,
                              n_periods=100, record=5)
    for i, wi in enumerate(w):
        r = lyapunov(omega=wi, variance=0.000522, seed=3, transient=50, n_periods=100)
        assert lam[i] == r.exponent
        np.testing.assert_array_equal(pts[i], r.points[-5:])


def test_same_seed_same_result_and_seed_matters():
    a = lyapunov(omega=1.0, variance=0.00522, seed=1, transient=50, n_periods=100).exponent
    b = lyapunov(omega=1.0, variance=0.00522, seed=1, transient=50, n_periods=100).exponent
    c = lyapunov(omega=1.0, variance=0.00522, seed=2, transient=50, n_periods=100).exponent
    assert a == b and a != c


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"omega": -1.0}, "`omega`"),
        ({"variance": -0.1}, "`variance`"),
        ({"n_periods": 0}, "`n_periods`"),
        ({"d0": 0.0}, "`d0`"),
        ({"steps_per_period": 2}, "`steps_per_period`"),
        ({"u0": [1.0, 2.0]}, "`u0`"),
        ({"renorm_every": 0}, "`renorm_every`"),
    ],
)
def test_bad_input(kwargs, match):
    args = {"omega": 1.0, "n_periods": 10, "transient": 0} | kwargs
    with pytest.raises(ValueError, match=match):
        lyapunov(**args)


def test_finite_time_bad_input():
    with pytest.raises(ValueError, match="`omegas`"):
        finite_time_lyapunov(np.zeros(14), [1.0, -1.0])
    with pytest.raises(ValueError, match="`delta_xi`"):
        finite_time_lyapunov(np.zeros(14), [1.0, 1.0], delta_xi=[0.1])
    with pytest.raises(ValueError, match="`x0`"):
        finite_time_lyapunov(np.zeros(3), [1.0])


def test_divergence_is_a_clear_value_error():
    with pytest.raises(ValueError, match="diverge"):
        lyapunov(omega=1e200, transient=0, n_periods=5)
