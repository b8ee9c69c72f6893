"""Poincaré sections, bifurcation diagrams, time series and their PNG figures."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from gear_env import dynamics as dyn
from gear_env.analysis import plotting
from gear_env.analysis.bifurcation import bifurcation
from gear_env.analysis.poincare import poincare_section
from gear_env.analysis.timeseries import time_series
from gear_env.params import ModelParams


def png_size(path):
    with open(path, "rb") as fh:
        head = fh.read(24)
    assert head[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", head[16:24])


def test_poincare_section_matches_kernel():
    s = poincare_section(omega=0.9, transient=20, n_points=5)
    ref = dyn.period_map(np.zeros(14), np.full(25, 0.9), record=5)
    np.testing.assert_array_equal(s.points, ref)


def test_bifurcation_fresh_equals_single_runs_and_continuation_carries_state():
    w = np.array([0.5, 0.52, 0.54])
    fresh = bifurcation(values=w, fresh=True, transient=30, n_points=4)
    for i, wi in enumerate(w):
        ref = dyn.period_map(np.zeros(14), np.full(34, wi), record=4)
        np.testing.assert_array_equal(fresh.up[i], ref)
    up = bifurcation(values=w, direction="up", transient=30, n_points=4)
    np.testing.assert_array_equal(up.up[0], fresh.up[0])  # first point starts fresh
    x = up.up[0, -1]
    ref1 = dyn.period_map(x, np.full(34, w[1]), record=4)
    np.testing.assert_array_equal(up.up[1], ref1)  # second continues from the first
    both = bifurcation(values=w, direction="both", transient=30, n_points=4)
    np.testing.assert_array_equal(both.up, up.up)
    down = bifurcation(values=w, direction="down", transient=30, n_points=4)
    np.testing.assert_array_equal(both.down, down.down)
    np.testing.assert_array_equal(down.down[-1], fresh.up[-1])  # down starts at the top


def test_hysteresis_near_jump():
    # Verified on the full sweep: up and down branches coexist at 0.50..0.52.
    r = bifurcation(values=np.linspace(0.46, 0.56, 11), direction="both", n_points=20)
    gap = np.abs(r.up[:, -1, dyn.X13] - r.down[:, -1, dyn.X13])
    assert gap.max() > 0.05


def test_bifurcation_over_mu_and_save(tmp_path):
    r = bifurcation(values=[0.0, 0.5], parameter="mu", omega=1.07, transient=50, n_points=8)
    assert r.up.shape == (2, 8, 14)
    assert np.all(r.up[0, :, 0] == 0.0)  # μ = 0: friction direction stays at exactly 0
    assert np.any(r.up[1, :, 0] != 0.0)
    path = r.save(tmp_path / "b.npz")
    data = np.load(path)
    np.testing.assert_array_equal(data["up"], r.up)
    assert str(data["parameter"]) == "mu"


def test_bifurcation_bad_input():
    with pytest.raises(ValueError, match="`values`"):
        bifurcation(values=[1.0, 0.5])
    with pytest.raises(ValueError, match="`direction`"):
        bifurcation(values=[0.5, 1.0], direction="sideways")
    with pytest.raises(ValueError, match="unknown model parameter"):
        bifurcation(values=[0.5, 1.0], parameter="nope")
    with pytest.raises(ValueError, match="`parameter`"):
        bifurcation(values=[0.0, 1.0], parameter="phi")


def test_time_series_consistent_and_spectrum_peak():
    ts = time_series(omega=0.7, transient=200, n_periods=32, n_points=40)
    n = ts.steps_per_period
    np.testing.assert_array_equal(ts.points[:32], ts.states[n::n])
    orders, amp = ts.spectrum()
    # A period-1 response at ω: the strongest line is at mesh order 1 (or its harmonic).
    peak = orders[1:][np.argmax(amp[1:])]
    assert min(abs(peak - 1.0), abs(peak - 2.0)) < 0.05


def test_figures_are_pngs_of_expected_size(tmp_path):
    ts = time_series(omega=1.2, transient=100, n_periods=16, n_points=100)
    p = plotting.timeseries_figure(ts, tmp_path / "ts.png")
    assert png_size(p) == (900, 650)
    r = bifurcation(values=np.linspace(1.1, 1.3, 6), direction="both", transient=40, n_points=10)
    p = plotting.bifurcation_figure(r, tmp_path / "bif.png")
    assert png_size(p) == (800, 520)
    s = [poincare_section(ModelParams(), 0.464, variance=v, transient=50, n_points=50)
         for v in (0.0, 0.0522)]
    p = plotting.poincare_grid_figure(s, ["a", "b"], tmp_path / "pg.png")
    assert png_size(p) == (640, 320)
    for f in ("ts.png", "bif.png", "pg.png"):
        assert 5_000 < (tmp_path / f).stat().st_size < 1_000_000


def test_figure_unwritable_path(tmp_path):
    ts = time_series(omega=1.0, transient=10, n_periods=2, n_points=2)
    with pytest.raises(ValueError, match="`out`"):
        plotting.timeseries_figure(ts, tmp_path / "missing_dir" / "x.png")
