"""Noise models (issue 13): iid-period, iid-step, ou — statistics, seeding, kernel use."""

import json
import math

import numpy as np
import pytest

from gear_env import dynamics as dyn
from gear_env.analysis.bifurcation import bifurcation
from gear_env.analysis.lyapunov import lyapunov, lyapunov_sweep
from gear_env.analysis.poincare import poincare_section
from gear_env.analysis.regime import classify
from gear_env.analysis.timeseries import time_series
from gear_env.cli import main
from gear_env.noise import draw_delta_omega, mesh_frequencies, period_durations
from gear_env.params import ModelParams

ZERO = np.zeros(dyn.N_STATE)


def _lag1(x: np.ndarray) -> float:
    x = x - x.mean()
    return float(np.dot(x[:-1], x[1:]) / np.dot(x, x))


def test_iid_step_variance_per_step_and_no_memory():
    n, steps, var = 300, 64, 1e-3
    d = draw_delta_omega(np.random.default_rng(1), 1.0, var, n, noise="iid-step", steps_per_period=steps)
    assert d.shape == (n, steps)
    m = d.size
    assert abs(d.var() / var - 1.0) < 4 * math.sqrt(2 / m)  # 4 standard errors
    assert abs(_lag1(d.reshape(-1))) < 4 / math.sqrt(m)
    # In stream order: the same normals as "iid-period" over n·N periods.
    flat = draw_delta_omega(np.random.default_rng(1), 1.0, var, n * steps)
    assert np.array_equal(d.reshape(-1), flat)


@pytest.mark.parametrize("tau", [0.5, 5.0, 40.0])
def test_ou_stationary_variance_and_lag1_autocorrelation(tau):
    n, var = 40_000, 1e-4
    d = draw_delta_omega(np.random.default_rng(2), 1.0, var, n, noise="ou", noise_tau=tau)
    rho = math.exp(-1.0 / tau)
    # Sampling errors of an AR(1) sample: Var(s²) ≈ 2σ⁴(1 + ρ²)/(n(1 − ρ²)),
    # Var(r1) ≈ (1 − ρ²)/n (Bartlett).
    se_var = math.sqrt(2 * (1 + rho**2) / (n * (1 - rho**2)))
    assert abs(d.var() / var - 1.0) < 4 * se_var
    assert abs(_lag1(d) - rho) < 4 * math.sqrt((1 - rho**2) / n) + 4.0 / n
    assert abs(d.mean()) < 4 * math.sqrt(var * (1 + rho) / ((1 - rho) * n))


def test_ou_in_blocks_equals_one_run():
    rng = np.random.default_rng(5)
    whole = draw_delta_omega(rng, 0.9, 0.01, 500, noise="ou", noise_tau=3.0)
    rng = np.random.default_rng(5)
    a = draw_delta_omega(rng, 0.9, 0.01, 200, noise="ou", noise_tau=3.0)
    b = draw_delta_omega(rng, 0.9, 0.01, 300, noise="ou", noise_tau=3.0, state=a[-1])
    assert np.array_equal(np.concatenate([a, b]), whole)


@pytest.mark.parametrize("noise, tau", [("iid-period", None), ("iid-step", None), ("ou", 4.0)])
def test_floor_holds_for_every_model(noise, tau):
    # variance 1 at ω = 1: the floor 0.05 ω sits ~1 sd below the mean and bites often.
    om = mesh_frequencies(1.0, 1.0, 3000, np.random.default_rng(0), noise=noise, noise_tau=tau,
                          steps_per_period=16)
    assert om.min() >= 0.05
    assert (om < 0.3).any()  # the floor region is reached, so the test can fail
    if noise == "ou":
        assert _lag1(om) > 0.5  # innovation redraws keep the memory (ρ = e^-1/4 = 0.78)


@pytest.mark.parametrize("noise, tau", [("iid-period", None), ("iid-step", None), ("ou", 2.0)])
def test_same_seed_same_run_different_seed_differs(noise, tau):
    kw = dict(variance=0.00522, transient=30, n_periods=60, steps_per_period=32, noise=noise,
              noise_tau=tau)
    a = lyapunov(None, 1.1, seed=4, **kw)
    b = lyapunov(None, 1.1, seed=4, **kw)
    c = lyapunov(None, 1.1, seed=5, **kw)
    assert a.exponent == b.exponent and np.array_equal(a.points, b.points)
    assert not np.array_equal(a.points, c.points)
    sweep, _ = lyapunov_sweep(None, [1.1], seed=4, **kw)
    assert sweep[0] == a.exponent


def test_step_kernel_with_constant_steps_is_the_period_kernel():
    om = mesh_frequencies(1.05, 0.00522, 40, np.random.default_rng(1))
    steps = np.repeat(om[:, None], 32, axis=1)
    a = dyn.period_map(ZERO, om, steps_per_period=32)
    b = dyn.period_map(ZERO, steps, steps_per_period=32)
    assert np.array_equal(a, b)
    p = ModelParams()
    batch = dyn.period_map_batch(np.zeros((2, 14)), np.stack([steps, steps]), p.pack(),
                                 dyn.mesh_tables(p, 32), 32)
    assert np.array_equal(batch[1], a)
    tau, hist = dyn.time_history(ZERO, steps[:4], steps_per_period=32)
    assert np.array_equal(hist[32::32], a[:4])
    assert np.isclose(tau[-1], period_durations(om[:4]).sum(), rtol=1e-13)


def test_iid_step_phase_noise_per_period_is_much_smaller():
    n, steps, var, w = 2000, 64, 0.00522, 1.0
    per = period_durations(mesh_frequencies(w, var, n, np.random.default_rng(0)))
    stp = period_durations(mesh_frequencies(w, var, n, np.random.default_rng(0), noise="iid-step",
                                            steps_per_period=steps))
    ratio = per.std() / stp.std()
    assert 0.8 * math.sqrt(steps) < ratio < 1.25 * math.sqrt(steps)


def test_analysis_functions_take_the_noise_model():
    kw = dict(variance=0.00522, seed=1, steps_per_period=32)
    for noise, tau in (("iid-step", None), ("ou", 3.0)):
        r = classify(None, 1.1, transient=30, n_periods=80, noise=noise, noise_tau=tau, **kw)
        assert r.regime in ("periodic", "quasi-periodic", "chaotic")
        sec = poincare_section(None, 1.1, transient=10, n_points=20, noise=noise, noise_tau=tau, **kw)
        ts = time_series(None, 1.1, transient=10, n_periods=4, n_points=20, noise=noise,
                         noise_tau=tau, **kw)
        assert np.array_equal(sec.points, ts.points)  # same draws, same kernel
        res = bifurcation(None, [1.0, 1.1], transient=10, n_points=5, noise=noise, noise_tau=tau,
                          **kw)
        assert res.up.shape == (2, 5, 14) and np.all(np.isfinite(res.up))
    iid = poincare_section(None, 1.1, transient=10, n_points=20, **kw)
    assert not np.array_equal(iid.points, sec.points)


@pytest.mark.parametrize("kw, fragment", [
    (dict(noise="pink"), "`noise` must be one of"),
    (dict(noise="ou"), "`noise_tau` must be a correlation time > 0"),
    (dict(noise="ou", noise_tau=0.0), "`noise_tau` must be"),
    (dict(noise="iid-period", noise_tau=3.0), "`noise_tau` is only used by noise='ou'"),
    (dict(noise="iid-step"), "`steps_per_period` must be given"),
])
def test_bad_noise_arguments_raise_one_sentence(kw, fragment):
    with pytest.raises(ValueError, match=fragment.replace("(", r"\(").replace(")", r"\)")):
        draw_delta_omega(np.random.default_rng(0), 1.0, 0.01, 5, **kw)


@pytest.mark.parametrize("argv, fragment", [
    (["classify", "--omega", "1", "--noise", "ou"], "--noise-tau"),
    (["lyapunov", "--omega", "1", "--noise-tau", "2"], "--noise-tau"),
    (["poincare", "--omega", "1", "--noise", "ou", "--noise-tau", "-1"], "--noise-tau"),
])
def test_cli_noise_errors_exit_2_with_one_line(argv, fragment, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and fragment in err[0]


def test_cli_noise_runs(capsys):
    argv = ["poincare", "--omega", "1.1", "--variance", "0.001", "--noise", "ou", "--noise-tau", "3",
            "--transient", "5", "--periods", "3", "--steps-per-period", "16", "--json"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    om = mesh_frequencies(1.1, 0.001, 8, np.random.default_rng(0), noise="ou", noise_tau=3.0)
    ref = dyn.period_map(ZERO, om, steps_per_period=16, record=3)
    assert np.allclose(out["points"], ref, rtol=0, atol=0)
