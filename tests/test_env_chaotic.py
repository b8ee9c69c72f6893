"""omega0="chaotic": episodes start only at chaotic or quasi-periodic operating points."""

from __future__ import annotations

import numpy as np

from gear_env.analysis.regime import chaotic_windows, classify
from gear_env.envs import HelicalGearEnv


def test_chaotic_omega0_samples_only_non_periodic_points():
    variance = 0.00522
    env = HelicalGearEnv(omega0="chaotic", variance=variance, warmup_periods=5)
    windows = chaotic_windows(env.unwrapped.params, variance=variance, steps_per_period=128)
    assert windows  # the analysis finds some for MODEL.md's defaults
    samples = [env.reset(seed=s)[1]["omega0"] for s in range(40)]
    # every sample lies in a window the analysis found ...
    assert all(any(lo <= w <= hi for lo, hi in windows) for w in samples)
    # ... the samples spread over the windows ...
    assert len({round(w, 3) for w in samples}) > 20
    # ... and, re-classified independently (another noise seed), are not periodic. Only
    # interior grid points (both neighbours in the window too) are re-checked: at a
    # window's edge another noise realisation may legitimately tip the regime.
    def interior(w):
        return all(any(lo <= x + 1e-9 and x - 1e-9 <= hi for lo, hi in windows)
                   for x in (w - 0.01, w + 0.01))

    grid_points = sorted({round(w, 2) for w in samples if interior(round(w, 2))})[:4]
    assert grid_points
    for w in grid_points:
        r = classify(env.unwrapped.params, w, variance=variance, seed=1, steps_per_period=128)
        assert r.regime in ("chaotic", "quasi-periodic"), (w, r)
    _, info = env.reset(seed=0)
    assert np.isfinite(info["dispersion"])
