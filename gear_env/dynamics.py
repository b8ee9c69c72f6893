"""The physics kernel: the one right-hand side of the model and its RK4 mesh-period map.

Everything that integrates the gear (the analysis, the env, the vector env, the
benchmarks' reference solvers) calls the functions in this module. The equations are
those of ``MODEL.md``, in nondimensional time τ = ω_n t, with the state
``x = (X1, X1', Y1, Y1', Z1, Z1', X2, X2', Y2, Y2', Z2, Z2', x_n, x_n')``:

    f(x)  = backlash: x − b (x > b), 0 (|x| ≤ b), x + b (x < −b)
    M_i   = 2 ξ_i2 x14 + k_i2 κ(θ) f(x13)                    i = 1..7
    x2'   = −2ξ11 x2  − k11 x1  − μ λ(θ) M_1
    x4'   = −2ξ21 x4  − k21 x3  − M_2
    x6'   = −2ξ31 x6  − k31 x5  + M_3
    x8'   = −2ξ41 x8  − k41 x7  + μ λ(θ) M_4
    x10'  = −2ξ51 x10 − k51 x9  + M_5
    x12'  = −2ξ61 x12 − k61 x11 − M_6
    x14'  = x4' − x10' − 2(ξ71 + Δξ) x14 − k71 κ(θ) f(x13) + f_at Ω² cos(θ + φ) + f_m − μ Λ(θ) M_7

and x_{2i−1}' = x_{2i}. The mesh phase obeys θ' = Ω, with Ω = Ω_k constant over mesh
period k (θ from 2πk to 2π(k+1)).

Why tables are exact: classical RK4 with N steps per period (h = 2π/(Ω_k N)) only
evaluates the right-hand side at the phases θ = π m / N, m = 0..2N, whatever Ω_k is.
`mesh_tables` evaluates λ, Λ, κ and cos(θ + φ) there exactly (``gear_env.geometry``),
so the kernel never interpolates.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from numba import njit, prange, types
from numba.extending import overload

from gear_env import _validate as v
from gear_env.geometry import G_LMEAN, contact_nb, pack_geometry, sliding_sign_nb
from gear_env.params import (  # noqa: F401  (re-exported coefficient layout)
    C_B,
    C_DXI,
    C_FAT,
    C_FM,
    C_K1,
    C_K2,
    C_LINCOUPLE,
    C_MU,
    C_XI1,
    C_XI2,
    NC,
    GearGeometry,
    ModelParams,
)

N_STATE = 14
X1, X2, X7, X8, X13, X14 = 0, 1, 6, 7, 12, 13  # 0-based indices of MODEL.md's x1, x2, ...
T_LAM, T_BIGLAM, T_KAPPA, T_COS = 0, 1, 2, 3  # columns of the mesh tables
TWO_PI = 2.0 * math.pi
MIN_STEPS_PER_PERIOD = 8  # issue 2: fewer steps per period is refused

# ----------------------------------------------------------------------------------
# The right-hand side (the only copy of the physics)
# ----------------------------------------------------------------------------------


@njit(cache=True, inline="always")
def _rhs(x, c, lam, big_lam, kappa, cos_te, omega2, out):
    x13 = x[12]
    x14 = x[13]
    b = c[C_B]
    if x13 > b:
        fb = x13 - b
    elif x13 < -b:
        fb = x13 + b
    else:
        fb = 0.0
    kf = kappa * fb
    # Reading coupling="linear": the paper's printed k_i2·x13 in M_i (MODEL.md, Readings).
    kc = kappa * x13 if c[C_LINCOUPLE] != 0.0 else kf
    mu = c[C_MU]
    m1 = 2.0 * c[C_XI2 + 0] * x14 + c[C_K2 + 0] * kc
    m2 = 2.0 * c[C_XI2 + 1] * x14 + c[C_K2 + 1] * kc
    m3 = 2.0 * c[C_XI2 + 2] * x14 + c[C_K2 + 2] * kc
    m4 = 2.0 * c[C_XI2 + 3] * x14 + c[C_K2 + 3] * kc
    m5 = 2.0 * c[C_XI2 + 4] * x14 + c[C_K2 + 4] * kc
    m6 = 2.0 * c[C_XI2 + 5] * x14 + c[C_K2 + 5] * kc
    m7 = 2.0 * c[C_XI2 + 6] * x14 + c[C_K2 + 6] * kc
    a2 = -2.0 * c[C_XI1 + 0] * x[1] - c[C_K1 + 0] * x[0] - mu * lam * m1
    a4 = -2.0 * c[C_XI1 + 1] * x[3] - c[C_K1 + 1] * x[2] - m2
    a6 = -2.0 * c[C_XI1 + 2] * x[5] - c[C_K1 + 2] * x[4] + m3
    a8 = -2.0 * c[C_XI1 + 3] * x[7] - c[C_K1 + 3] * x[6] + mu * lam * m4
    a10 = -2.0 * c[C_XI1 + 4] * x[9] - c[C_K1 + 4] * x[8] + m5
    a12 = -2.0 * c[C_XI1 + 5] * x[11] - c[C_K1 + 5] * x[10] - m6
    a14 = (
        a4
        - a10
        - 2.0 * (c[C_XI1 + 6] + c[C_DXI]) * x14
        - c[C_K1 + 6] * kf
        + c[C_FAT] * omega2 * cos_te
        + c[C_FM]
        - mu * big_lam * m7
    )
    out[0] = x[1]
    out[1] = a2
    out[2] = x[3]
    out[3] = a4
    out[4] = x[5]
    out[5] = a6
    out[6] = x[7]
    out[7] = a8
    out[8] = x[9]
    out[9] = a10
    out[10] = x[11]
    out[11] = a12
    out[12] = x14
    out[13] = a14


@njit(cache=True, inline="always")
def _rk4_steps(x, c, tab, omega, n_steps, first, last, k1, k2, k3, k4, tmp):
    # Steps first..last-1 of the period's N steps; stage phases come from the tables.
    h = TWO_PI / (omega * n_steps)
    hh = 0.5 * h
    h6 = h / 6.0
    om2 = omega * omega
    for s in range(first, last):
        m = 2 * s
        _rhs(x, c, tab[m, 0], tab[m, 1], tab[m, 2], tab[m, 3], om2, k1)
        for i in range(N_STATE):
            tmp[i] = x[i] + hh * k1[i]
        _rhs(tmp, c, tab[m + 1, 0], tab[m + 1, 1], tab[m + 1, 2], tab[m + 1, 3], om2, k2)
        for i in range(N_STATE):
            tmp[i] = x[i] + hh * k2[i]
        _rhs(tmp, c, tab[m + 1, 0], tab[m + 1, 1], tab[m + 1, 2], tab[m + 1, 3], om2, k3)
        for i in range(N_STATE):
            tmp[i] = x[i] + h * k3[i]
        _rhs(tmp, c, tab[m + 2, 0], tab[m + 2, 1], tab[m + 2, 2], tab[m + 2, 3], om2, k4)
        for i in range(N_STATE):
            x[i] += h6 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])


@njit(cache=True)
def rk4_period(x, c, tab, omega, n_steps, k1, k2, k3, k4, tmp):
    """Advance ``x`` in place by one mesh period (θ: 0 → 2π) with N classical RK4 steps.

    Args:
        x: (14,) state, overwritten with the Poincaré point at the period's end.
        c: (NC,) packed coefficients, ``ModelParams.pack()``.
        tab: (2N+1, 4) ``mesh_tables(params, N)``.
        omega: Ω_k, the mesh frequency over this period (> 0).
        n_steps: N, RK4 steps per period; must match ``tab``.
        k1: (14,) scratch array for the first RK4 stage.
        k2: (14,) scratch array for the second stage.
        k3: (14,) scratch array for the third stage.
        k4: (14,) scratch array for the fourth stage.
        tmp: (14,) scratch array for the stage states.

    Returns:
        The nondimensional duration of the period, 2π / Ω_k.
    """
    _rk4_steps(x, c, tab, omega, n_steps, 0, n_steps, k1, k2, k3, k4, tmp)
    return TWO_PI / omega


@njit(cache=True)
def _advance(x, omegas, c, tab, n_steps, out, skip):
    """Advance one trajectory over ``omegas``; store the points from period ``skip`` on.

    An njit building block (like `rk4_period`) for other njit code that loops over many
    trajectories itself, e.g. a fused ``prange`` loop in the vector env. Exported as
    `advance_nb`.
    """
    k1 = np.empty(N_STATE)
    k2 = np.empty(N_STATE)
    k3 = np.empty(N_STATE)
    k4 = np.empty(N_STATE)
    tmp = np.empty(N_STATE)
    for k in range(omegas.shape[0]):
        rk4_period(x, c, tab, omegas[k], n_steps, k1, k2, k3, k4, tmp)
        if k >= skip:
            for i in range(N_STATE):
                out[k - skip, i] = x[i]


advance_nb = _advance


@njit(cache=True, parallel=True)
def _advance_batch(xs, omegas, cs, tab, n_steps, out, skip):
    for j in prange(xs.shape[0]):
        _advance(xs[j], omegas[j], cs[j], tab, n_steps, out[j], skip)


@njit(cache=True)
def _time_history(x, omegas, c, tab, n_steps, tau_out, x_out):
    """Record the state at every RK4 step (the same steps as `rk4_period`)."""
    k1 = np.empty(N_STATE)
    k2 = np.empty(N_STATE)
    k3 = np.empty(N_STATE)
    k4 = np.empty(N_STATE)
    tmp = np.empty(N_STATE)
    row = 0
    tau = 0.0
    tau_out[0] = 0.0
    x_out[0, :] = x
    for k in range(omegas.shape[0]):
        h = TWO_PI / (omegas[k] * n_steps)
        for s in range(n_steps):
            _rk4_steps(x, c, tab, omegas[k], n_steps, s, s + 1, k1, k2, k3, k4, tmp)
            row += 1
            tau_out[row] = tau + (s + 1) * h
            x_out[row, :] = x
        tau += TWO_PI / omegas[k]


# ----------------------------------------------------------------------------------
# Per-RK4-step frequencies (noise="iid-step"): new loops over the same `_rk4_steps`
# ----------------------------------------------------------------------------------


@njit(cache=True)
def rk4_period_steps(x, c, tab, omegas, n_steps, k1, k2, k3, k4, tmp):
    """`rk4_period` with its own Ω for each of the N steps: ``omegas`` is (N,).

    Step s covers the phases θ = 2π s/N .. 2π (s+1)/N at Ω = omegas[s], so the tables
    stay exact. Returns the period's duration Σ_s 2π/(Ω_s N).
    """
    dur = 0.0
    for s in range(n_steps):
        _rk4_steps(x, c, tab, omegas[s], n_steps, s, s + 1, k1, k2, k3, k4, tmp)
        dur += TWO_PI / (omegas[s] * n_steps)
    return dur


def period_nb(x, c, tab, omega, n_steps, k1, k2, k3, k4, tmp):
    """One mesh period in njit code, for a scalar Ω_k or an (N,) row of step Ω's.

    Dispatches at compile time to `rk4_period` (scalar, bit-identical to it) or to
    `rk4_period_steps`, so one njit loop over ``omegas[k]`` serves (P,) and (P, N)
    frequency arrays. Returns the period's duration.
    """
    raise NotImplementedError("period_nb is only callable from numba-compiled code")


@overload(period_nb, jit_options={"cache": True})
def _period_nb_overload(x, c, tab, omega, n_steps, k1, k2, k3, k4, tmp):
    if isinstance(omega, types.Array):
        return lambda x, c, tab, omega, n_steps, k1, k2, k3, k4, tmp: rk4_period_steps(
            x, c, tab, omega, n_steps, k1, k2, k3, k4, tmp)
    return lambda x, c, tab, omega, n_steps, k1, k2, k3, k4, tmp: rk4_period(
        x, c, tab, omega, n_steps, k1, k2, k3, k4, tmp)


@njit(cache=True)
def _advance_steps(x, omegas, c, tab, n_steps, out, skip):
    """`_advance` for (P, N) step frequencies."""
    k1 = np.empty(N_STATE)
    k2 = np.empty(N_STATE)
    k3 = np.empty(N_STATE)
    k4 = np.empty(N_STATE)
    tmp = np.empty(N_STATE)
    for k in range(omegas.shape[0]):
        rk4_period_steps(x, c, tab, omegas[k], n_steps, k1, k2, k3, k4, tmp)
        if k >= skip:
            for i in range(N_STATE):
                out[k - skip, i] = x[i]


@njit(cache=True, parallel=True)
def _advance_steps_batch(xs, omegas, cs, tab, n_steps, out, skip):
    for j in prange(xs.shape[0]):
        _advance_steps(xs[j], omegas[j], cs[j], tab, n_steps, out[j], skip)


@njit(cache=True)
def _time_history_steps(x, omegas, c, tab, n_steps, tau_out, x_out):
    """`_time_history` for (P, N) step frequencies."""
    k1 = np.empty(N_STATE)
    k2 = np.empty(N_STATE)
    k3 = np.empty(N_STATE)
    k4 = np.empty(N_STATE)
    tmp = np.empty(N_STATE)
    row = 0
    tau = 0.0
    tau_out[0] = 0.0
    x_out[0, :] = x
    for k in range(omegas.shape[0]):
        for s in range(n_steps):
            om = omegas[k, s]
            _rk4_steps(x, c, tab, om, n_steps, s, s + 1, k1, k2, k3, k4, tmp)
            tau += TWO_PI / (om * n_steps)
            row += 1
            tau_out[row] = tau
            x_out[row, :] = x


@njit(cache=True)
def _rhs_continuous(t, y, c, g, kappa_mode, phi, omega, out, eta_mode=0):
    """The same RHS at a continuous time t of a period that started at θ = 0."""
    theta = omega * t
    length, lam, big_lam = contact_nb(theta / TWO_PI, g)
    if eta_mode == 1:  # friction readings "eta", "eta-mu2"
        lam, big_lam = sliding_sign_nb(theta / TWO_PI, g)
    kappa = length / g[G_LMEAN] if kappa_mode == 1 else 1.0
    _rhs(y, c, lam, big_lam, kappa, math.cos(theta + phi), omega * omega, out)


# ----------------------------------------------------------------------------------
# Python API
# ----------------------------------------------------------------------------------


def _steps(steps_per_period) -> int:
    return v.integer_at_least("steps_per_period", steps_per_period, MIN_STEPS_PER_PERIOD)


@lru_cache(maxsize=64)
def _tables(
    geometry: GearGeometry, stiffness: str, phi: float, n_steps: int, friction: str = "lambda"
) -> np.ndarray:
    theta = np.pi * np.arange(2 * n_steps + 1) / n_steps
    g = pack_geometry(geometry)
    tab = np.empty((theta.shape[0], 4))
    for m, th in enumerate(theta):
        length, lam, big_lam = contact_nb(th / TWO_PI, g)
        if friction != "lambda":  # the η readings replace λ, Λ (MODEL.md, Readings)
            lam, big_lam = sliding_sign_nb(th / TWO_PI, g)
        tab[m, T_LAM] = lam
        tab[m, T_BIGLAM] = big_lam
        tab[m, T_KAPPA] = length / g[G_LMEAN] if stiffness == "contact-length" else 1.0
    tab[:, T_COS] = np.cos(theta + phi)
    tab.setflags(write=False)
    return tab


def mesh_tables(params: ModelParams, steps_per_period: int = 256) -> np.ndarray:
    """λ, Λ, κ and cos(θ + φ) at the 2N+1 RK4 stage phases θ_m = π m / N.

    Args:
        params: The model; only its geometry, stiffness and friction readings and φ
            matter here.
        steps_per_period: N, RK4 steps per mesh period (>= 8).

    Returns:
        Read-only (2N+1, 4) float64 array with columns ``T_LAM``, ``T_BIGLAM``,
        ``T_KAPPA``, ``T_COS``. Under ``friction="eta"``/``"eta-mu2"`` the first two
        columns hold η(θ) and η(θ)(S1 + S2)(θ) instead of λ and Λ
        (`gear_env.geometry.sliding_sign_nb`). Cached per (geometry, stiffness, φ, N,
        friction).
    """
    n = _steps(steps_per_period)
    return _tables(params.geometry, params.stiffness, float(params.phi), n, params.friction)


def _state(name: str, x, batch: bool) -> np.ndarray:
    arr = np.array(x, dtype=np.float64)  # a copy: callers' arrays are never modified
    expected = "(B, 14)" if batch else "(14,)"
    if arr.ndim != (2 if batch else 1) or arr.shape[-1] != N_STATE:
        raise ValueError(f"`{name}` must have shape {expected}, got {arr.shape}.")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"`{name}` must be finite, got non-finite entries.")
    return arr


def _frequencies(omegas, shape_desc: str, ndim: int) -> np.ndarray:
    om = np.ascontiguousarray(omegas, dtype=np.float64)
    if om.ndim != ndim:
        raise ValueError(f"`omegas` must have shape {shape_desc}, got {om.shape}.")
    if om.size and not (np.all(np.isfinite(om)) and om.min() > 0.0):
        bad = om[~(np.isfinite(om) & (om > 0.0))].flat[0]
        raise ValueError(f"`omegas` must be finite mesh frequencies > 0, got {bad!r}.")
    return om


def _record(record, n_periods: int) -> int:
    if record is None:
        return n_periods
    r = v.integer_at_least("record", record, 0)
    if r > n_periods:
        raise ValueError(f"`record` must be at most the number of periods {n_periods}, got {r}.")
    return r


def period_map(
    x0,
    omegas,
    *,
    params: ModelParams | None = None,
    steps_per_period: int = 256,
    record: int | None = None,
) -> np.ndarray:
    """Iterate the stroboscopic mesh-period map from ``x0``.

    Args:
        x0: (14,) initial state at θ = 0 (MODEL.md's default is zeros).
        omegas: (P,) the mesh frequency Ω_k of each period, ω + Δω_k; or (P, N), one
            Ω per RK4 step (``noise="iid-step"``).
        params: The model; MODEL.md defaults if None.
        steps_per_period: N, classical RK4 steps per mesh period (>= 8).
        record: Keep only the last ``record`` Poincaré points (default: all P).

    Returns:
        (record, 14) the states at the ends of the last ``record`` periods.
    """
    params = ModelParams() if params is None else params
    n = _steps(steps_per_period)
    x = _state("x0", x0, batch=False)
    om = _frequencies(omegas, "(P,) or (P, N)", _ndim(omegas, 1, n))
    r = _record(record, om.shape[0])
    out = np.empty((r, N_STATE))
    advance_ = _advance if om.ndim == 1 else _advance_steps
    advance_(x, om, params.pack(), mesh_tables(params, n), n, out, om.shape[0] - r)
    return out


def _ndim(omegas, base: int, n: int) -> int:
    # base dimensions for per-period Ω, base + 1 when the last axis holds the N step Ω's.
    shape = np.shape(omegas)
    if len(shape) == base + 1 and shape[-1] == n:
        return base + 1
    return base


def period_map_batch(
    x0,
    omegas,
    coefs,
    tables: np.ndarray,
    steps_per_period: int,
    *,
    record: int | None = None,
) -> np.ndarray:
    """Iterate B independent trajectories in one call (numba ``prange`` over the batch).

    Args:
        x0: (B, 14) initial states.
        omegas: (B, P) mesh frequencies per trajectory and period, or (B, P, N) per
            RK4 step (``noise="iid-step"``).
        coefs: (B, NC) packed coefficients (rows of ``ModelParams.pack()``), or one (NC,)
            row shared by every trajectory.
        tables: (2N+1, 4) ``mesh_tables(params, N)``, shared by the batch.
        steps_per_period: N; must match ``tables``.
        record: Keep only the last ``record`` points of each trajectory.

    Returns:
        (B, record, 14) Poincaré points. Row j is bit-identical to ``period_map`` on
        trajectory j.
    """
    n = _steps(steps_per_period)
    xs = _state("x0", x0, batch=True)
    om = _frequencies(omegas, "(B, P) or (B, P, N)", _ndim(omegas, 2, n))
    if om.shape[0] != xs.shape[0]:
        raise ValueError(f"`omegas` must have {xs.shape[0]} rows (one per state), got {om.shape[0]}.")
    cs = _coefs(coefs, xs.shape[0])
    _check_tables(tables, n)
    r = _record(record, om.shape[1])
    out = np.empty((xs.shape[0], r, N_STATE))
    batch_ = _advance_batch if om.ndim == 2 else _advance_steps_batch
    batch_(xs, om, cs, tables, n, out, om.shape[1] - r)
    return out


def _coefs(coefs, batch: int) -> np.ndarray:
    cs = np.asarray(coefs, dtype=np.float64)
    if cs.ndim == 1 and cs.shape[0] == NC:
        cs = np.broadcast_to(cs, (batch, NC))
    if cs.shape != (batch, NC):
        raise ValueError(f"`coefs` must have shape ({NC},) or ({batch}, {NC}), got {cs.shape}.")
    return np.ascontiguousarray(cs)


def _check_tables(tables: np.ndarray, n: int) -> None:
    if not isinstance(tables, np.ndarray) or tables.shape != (2 * n + 1, 4):
        got = getattr(tables, "shape", type(tables).__name__)
        raise ValueError(f"`tables` must be mesh_tables(params, {n}) of shape ({2 * n + 1}, 4), got {got}.")


def advance(x, omegas, coef, tables, steps_per_period, out) -> None:
    """Hot-loop form of `period_map`: no validation, no allocation of results.

    ``x`` (14,) is advanced in place over the periods ``omegas`` (P,), and ``out``
    (P, 14) receives the Poincaré points. All arrays must be contiguous float64; the
    caller (the env) has validated them once.
    """
    _advance(x, omegas, coef, tables, steps_per_period, out, 0)


def advance_batch(xs, omegas, coefs, tables, steps_per_period, out) -> None:
    """Hot-loop form of `period_map_batch`: ``xs`` (B, 14) is advanced in place.

    ``omegas`` (B, P), ``coefs`` (B, NC), ``out`` (B, P, 14); contiguous float64,
    validated by the caller.
    """
    _advance_batch(xs, omegas, coefs, tables, steps_per_period, out, 0)


def time_history(
    x0,
    omegas,
    *,
    params: ModelParams | None = None,
    steps_per_period: int = 256,
) -> tuple[np.ndarray, np.ndarray]:
    """The state at every RK4 step over the periods ``omegas`` ((P,), or (P, N) per step).

    Returns:
        ``(tau, X)``: (P N + 1,) nondimensional times and (P N + 1, 14) states; the
        rows ``X[N k]`` are the Poincaré points of `period_map` (bit-identical).
    """
    params = ModelParams() if params is None else params
    n = _steps(steps_per_period)
    x = _state("x0", x0, batch=False)
    om = _frequencies(omegas, "(P,) or (P, N)", _ndim(omegas, 1, n))
    rows = om.shape[0] * n + 1
    tau = np.empty(rows)
    xs = np.empty((rows, N_STATE))
    history_ = _time_history if om.ndim == 1 else _time_history_steps
    history_(x, om, params.pack(), mesh_tables(params, n), n, tau, xs)
    return tau, xs


def make_rhs(params: ModelParams | None = None, omega: float = 1.0):
    """The model's RHS as ``f(t, y)`` for ``scipy.integrate.solve_ivp`` (reference use).

    It evaluates λ, Λ and κ exactly at the continuous phase θ = Ω t, for one mesh
    period at constant Ω that starts at θ = 0 (t is measured from the period's start).
    It calls the same numba RHS as the kernel, so it is a different integrator of the
    same physics, not a second copy of it.
    """
    params = ModelParams() if params is None else params
    omega = v.positive("omega", omega)
    c = params.pack()
    g = pack_geometry(params.geometry)
    mode = 1 if params.stiffness == "contact-length" else 0
    eta_mode = 0 if params.friction == "lambda" else 1
    phi = float(params.phi)

    def f(t, y):
        out = np.empty(N_STATE)
        _rhs_continuous(t, y, c, g, mode, phi, omega, out, eta_mode)
        return out

    return f
