"""Regime classifier: regressions, agreement with the exponent sign, windows, onset."""

from __future__ import annotations

import numpy as np
import pytest

from gear_env.analysis import regime as reg
from gear_env.analysis.lyapunov import lyapunov_sweep
from gear_env.params import ModelParams

GRID = np.round(np.arange(0.46, 1.6 + 1e-9, 0.01), 2)


@pytest.mark.parametrize(
    ("omega", "regime", "period"),
    [
        # Each verified once (2026-12-13) by a 4000-period exponent (lyapunov_sweep with
        # transient 2000, d0 1e-9) and by the 4-panel figure of `gear-env timeseries`:
        (0.464, "periodic", 1),  # λ = -0.0028 (= -ξ61), single Poincaré point
        (0.62, "periodic", 2),  # λ = -0.0028, two points: first period doubling
        (0.64, "chaotic", None),  # λ = +0.022, four-band Poincaré map
        (1.15, "periodic", 2),  # λ = -0.0028, after the jump at 1.12
        (1.20, "chaotic", None),  # λ = +0.018, eight bands (figure at 1.194)
        (1.45, "periodic", 3),  # λ = -0.0029, three points
        (1.53, "quasi-periodic", None),  # λ = -2e-5 → 0, closed invariant curves
    ],
)
def test_regime_regressions(omega, regime, period):
    r = reg.classify(omega=omega)
    assert (r.regime, r.period) == (regime, period)
    if regime == "chaotic":
        assert r.lyapunov > 0.01
    elif regime == "periodic":
        assert r.lyapunov < -0.002 and r.dispersion < 1e-6


def test_classifier_agrees_with_exponent_sign_on_sweep():
    """Per class, not on average: 6 of 115 points are chaotic, so "never chaotic" would
    score 0.948 overall. Measured (2026-12-14) against the long exponent λ_long:
    chaotic 6/6 found (λ_long 0.00016..0.022, 0.64 and 1.19..1.23); periodic 103, all
    with λ_long < 0; quasi-periodic 6 (1.27, 1.28, 1.51..1.55), λ_long in (−2e-4, 0).
    """
    # Independent exponent: longer run, other d0 and renormalisation interval.
    res = reg.classify_sweep(omegas=GRID)
    lam_long, _ = lyapunov_sweep(omegas=GRID, transient=2000, n_periods=4000, d0=1e-9,
                                 renorm_every=2)
    said = np.array([r.regime for r in res])
    chaotic_truth = lam_long > 0.0
    # Every chaotic point is found ...
    assert np.all(said[chaotic_truth] == "chaotic"), GRID[chaotic_truth & (said != "chaotic")]
    # ... and nothing with λ_long <= 0 is called chaotic.
    assert not np.any(said[~chaotic_truth] == "chaotic"), GRID[~chaotic_truth & (said == "chaotic")]
    assert chaotic_truth.sum() >= 5  # the sweep does contain chaos (measured: 6)
    # Periodic points decay; quasi-periodic ones have λ_long ≈ 0 (|λ| below the tolerance).
    assert np.all(lam_long[said == "periodic"] < 0.0)
    assert np.all(np.abs(lam_long[said == "quasi-periodic"]) < reg.DEFAULT_LYAPUNOV_TOL)
    # Both criteria are used: the sweep contains each regime.
    assert set(said) == {"periodic", "quasi-periodic", "chaotic"}


def test_classify_equals_sweep_and_json_shape():
    one = reg.classify(omega=1.2, variance=0.000522, seed=4, transient=200, n_periods=300)
    two = reg.classify_sweep(omegas=[0.7, 1.2], variance=0.000522, seed=4, transient=200,
                             n_periods=300)[1]
    assert one == two
    d = one.to_json()
    assert set(d) == {"regime", "period", "lyapunov", "dispersion"}


def test_noisy_periodic_orbit_is_periodic_not_chaotic():
    r = reg.classify(omega=0.7, variance=0.000522, transient=500, n_periods=1000)
    assert r.regime == "periodic"
    assert r.lyapunov < 0


def test_chaotic_windows_cached(tmp_path, monkeypatch):
    monkeypatch.setenv("GEAR_ENV_CACHE_DIR", str(tmp_path))
    reg._MEMO.clear()
    kw = dict(omega_min=1.15, omega_max=1.25, step=0.01, transient=500, n_periods=800)
    w = reg.chaotic_windows(**kw)
    assert w and w[0][0] == pytest.approx(1.19) and w[0][1] >= 1.22
    files = list(tmp_path.glob("windows-*.json"))
    assert len(files) == 1
    reg._MEMO.clear()
    assert reg.chaotic_windows(**kw) == w  # read back from disk
    other = reg.chaotic_windows(ModelParams(mu=0.0), **kw)  # different key
    assert len(list(tmp_path.glob("windows-*.json"))) == 2
    assert isinstance(other, tuple)


def test_chaos_onset_deterministic_from_0_8():
    o = reg.chaos_onset(omega_from=1.1, omega_max=1.25, step=0.01, refine=0.005,
                        transient=500, n_periods=800)
    assert o.omega_lyapunov is not None and 1.18 <= o.omega_lyapunov <= 1.19
    assert o.lyapunov_at_onset > reg.DEFAULT_LYAPUNOV_TOL


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"omega": 0.0}, "`omega`"),
        ({"variance": -1.0}, "`variance`"),
        ({"n_periods": 10}, "`n_periods`"),
        ({"window": 500, "n_periods": 100}, "`window`"),
    ],
)
def test_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        reg.classify(**({"omega": 1.0} | kwargs))


def test_windows_bad_grid():
    with pytest.raises(ValueError, match="`omega_max`"):
        reg.chaotic_windows(omega_min=1.0, omega_max=0.5)
