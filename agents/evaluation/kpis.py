"""Engineering KPIs of an episode against no control: DTE RMS and the mesh harmonics of x13.

Gear-vibration work reports what control does to the transmission error in two numbers:
the change of its RMS, in %, and the change of its spectral lines at the mesh frequency
and its 2nd harmonic, in dB. Both need samples inside the mesh period (the Poincaré
points alias every mesh harmonic to DC), so they are computed from an exact replay of
the episode with ``gear_env.dynamics.time_history``: from the state at the end of the
warm-up, under the recorded Ω_k (or, for noise="iid-step", the Ω of every RK4 step) and
Δξ_k. The replay takes the same RK4 steps as the env's kernel, so it is the episode's
own trajectory bit for bit (the env's ``dte_rms`` is reproduced to rounding;
tests/test_agents_kpis.py).

For the RK4 step-end samples x13_j at mesh phase θ_j = 2π (s_j + 1)/N (step s_j of its
period) and step durations h_j = 2π/(Ω N):

- ``dte_rms`` = sqrt(Σ h (x13 − m)² / Σ h), m = Σ h x13 / Σ h (the env's definition);
- ``x13_1x``, ``x13_2x`` = |2 Σ h x13 e^{−i k θ} / Σ h| for k = 1, 2: the amplitude of
  the Fourier component at k× the mesh frequency, exact for x13 = c + a cos(θ + φ) +
  b cos(2θ + ψ) (discrete orthogonality over the N phases, N > 4).

Against the no-control episode of the same seed (same warm-up and Δω stream, neutral
action): ``dte_rms_change_pct`` = 100 (rms / rms_nc − 1) and ``x13_kx_change_db`` =
20 log10(A_k / A_k,nc).
"""

from __future__ import annotations

import math

import numpy as np

#: The per-episode engineering keys (``agents.evaluate``'s JSON, per episode and mean).
CHANGE_KEYS = ("dte_rms_change_pct", "x13_1x_change_db", "x13_2x_change_db")
LEVEL_KEYS = ("dte_rms", "x13_1x", "x13_2x")


def replay_x13(x0, omegas, delta_xi, params, steps_per_period: int):
    """x13 at every RK4 step of the recorded periods, and each step's duration h.

    Args:
        x0: (14,) state at the start of the first period.
        omegas: (P,) Ω per period, or (P, N) Ω per RK4 step (noise="iid-step").
        delta_xi: (P,) added damping per period.
        params: The episode's ModelParams.
        steps_per_period: N.

    Returns:
        ``(x13, h)``: (P N,) each, the step-end samples in time order.
    """
    from gear_env import dynamics as dyn  # keeps `import agents` light: this loads numba

    n = int(steps_per_period)
    om = np.asarray(omegas, dtype=np.float64)
    dxi = np.asarray(delta_xi, dtype=np.float64)
    x = np.array(x0, dtype=np.float64)
    xs, hs = [], []
    k = 0
    while k < om.shape[0]:  # runs of constant Δξ: one kernel call each
        j = k + 1
        while j < om.shape[0] and dxi[j] == dxi[k]:
            j += 1
        p = params.replace(delta_xi=float(dxi[k])) if dxi[k] else params
        _, states = dyn.time_history(x, om[k:j], params=p, steps_per_period=n)
        xs.append(states[1:, dyn.X13])
        step_om = om[k:j] if om.ndim == 2 else np.repeat(om[k:j], n).reshape(-1, n)
        hs.append((2.0 * math.pi / (step_om * n)).reshape(-1))
        x = states[-1].copy()
        k = j
    return np.concatenate(xs), np.concatenate(hs)


def x13_levels(x13, h, steps_per_period: int) -> dict[str, float]:
    """``dte_rms``, ``x13_1x`` and ``x13_2x`` of step-end samples (see the module doc)."""
    x13 = np.asarray(x13, dtype=np.float64)
    h = np.asarray(h, dtype=np.float64)
    n = int(steps_per_period)
    if x13.size == 0 or x13.size % n or not np.all(np.isfinite(x13)):
        return dict.fromkeys(LEVEL_KEYS, math.nan)
    # numpy's own (pairwise) sums, not np.dot: BLAS' summation order depends on its
    # threads, and the results must be bit-identical on every backend (local, Ray).
    big_t = float(np.sum(h))
    hx = h * x13
    mean = float(np.sum(hx)) / big_t
    var = max(float(np.sum(hx * x13)) / big_t - mean * mean, 0.0)
    theta = 2.0 * math.pi * (np.arange(x13.size) % n + 1) / n
    out = {"dte_rms": math.sqrt(var)}
    for k, key in ((1, "x13_1x"), (2, "x13_2x")):
        re = float(np.sum(hx * np.cos(k * theta))) / big_t
        im = float(np.sum(hx * np.sin(k * theta))) / big_t
        out[key] = 2.0 * math.hypot(re, im)
    return out


def changes(levels: dict[str, float], reference: dict[str, float]) -> dict[str, float]:
    """The three changes against no control (NaN where either level is not finite or 0)."""

    def ratio(a, b):
        ok = math.isfinite(a) and math.isfinite(b) and a > 0.0 and b > 0.0
        return a / b if ok else math.nan

    r = ratio(levels["dte_rms"], reference["dte_rms"])
    r1 = ratio(levels["x13_1x"], reference["x13_1x"])
    r2 = ratio(levels["x13_2x"], reference["x13_2x"])
    return {
        "dte_rms_change_pct": 100.0 * (r - 1.0),
        "x13_1x_change_db": 20.0 * math.log10(r1) if math.isfinite(r1) else math.nan,
        "x13_2x_change_db": 20.0 * math.log10(r2) if math.isfinite(r2) else math.nan,
    }
