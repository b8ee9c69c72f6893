"""Largest Lyapunov exponent of the mesh-period map, by Benettin's two-trajectory method.

``lyapunov(params, omega; variance, seed, transient, n_periods, ...) -> LyapunovResult``

A reference trajectory ``x`` and a neighbour ``y = x + d0 e`` are advanced together by
the kernel's RK4 mesh-period map (two lanes of one SIMD block, ``dyn.lanes_period_nb``,
bit-identical to ``dyn.rk4_period``), both with the same
mesh frequency ``Ω_k`` in period k: under noise this is the exponent of the random
dynamical system (one realisation of Δω, shared). Every ``renorm_every`` periods the
separation ``d = |y − x|`` (Euclidean over all 14 states) is measured, ``log(d / d0)`` is
accumulated and ``y`` is pulled back to distance ``d0`` along ``y − x``. After ``m``
renormalisations

    λ_m = Σ_{i ≤ m} log(d_i / d0) / τ_m,    τ_m = Σ_k 2π / Ω_k   (elapsed nondimensional time)

so the exponent is per unit of τ = ω_n t, not per mesh period. ``history`` holds λ_m.

Reference: G. Benettin, L. Galgani, A. Giorgilli, J.-M. Strelcyn, Meccanica 15 (1980) 9;
ChaosTools.jl ``lyapunov(ds, T; d0, Ttr, Δt)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from gear_env import _validate as v
from gear_env import divergence
from gear_env import dynamics as dyn
from gear_env.noise import check_noise, mesh_frequencies, period_durations
from gear_env.params import ModelParams

NSTATE = 14
#: Default transient, in mesh periods, before the exponent is accumulated.
DEFAULT_TRANSIENT = 500
#: Default initial separation (states are O(1): displacements over the half backlash).
DEFAULT_D0 = 1e-8

_TWINS = dyn.LANES // 2  # Benettin runs per SIMD block: lane 2q is x, lane 2q + 1 is y


@njit(cache=True)
def _benettin_block(X0, omegas, coefs, tab, n_steps, n_transient, d0, renorm_every, points,
                    hist, j0, j1, res):
    """Benettin runs j0..j1-1 (at most ``_TWINS``) in one SIMD block of the kernel.

    Run j's reference ``x`` and neighbour ``y`` are lanes 2q and 2q + 1 of one work
    vector (`dyn.lanes_period_nb`, per-period or per-step Ω; the uniform-coefficient
    lane loop when the rows agree), so the twins and up to ``_TWINS`` runs advance in
    lockstep, each lane bit-identical to ``dyn.rk4_period``. The first ``n_transient``
    periods move ``x`` (``y`` follows as an unused copy). Then ``y = x + d0 e`` with
    ``e = (1, .., 1)/√14``. ``coefs`` is (B, 1, NC), or (B, P, NC) with one row per
    period (for a per-period Δξ). ``X0[j]`` ends as x's final state; the last
    ``points.shape[1]`` Poincaré points of x go to ``points[j]``; ``hist[j, m]``
    receives the running estimate λ_m; ``res[j] = (Σ log(d/d0), τ, renormalisations)``.
    """
    n_total = omegas.shape[1]
    n_rec = points.shape[1]
    per_period = coefs.shape[1] > 1
    n_live = j1 - j0
    w = np.empty(dyn.W_SIZE)
    x = np.empty(NSTATE)
    y = np.empty(NSTATE)
    for q in range(_TWINS):
        j = j0 + q if q < n_live else j0
        dyn.set_lane_state_nb(w, 2 * q, X0[j])
        dyn.set_lane_state_nb(w, 2 * q + 1, X0[j])
    e = d0 / math.sqrt(NSTATE)
    sum_log = np.zeros(_TWINS)
    tau = np.zeros(_TWINS)
    m = np.zeros(_TWINS, dtype=np.int64)
    since = 0
    rows = np.empty(dyn.LANES, dtype=np.int64)  # lanes 2q, 2q + 1 read run j0 + q's Ω's
    for q in range(dyn.LANES):
        rows[q] = j0 + q // 2 if q // 2 < n_live else j0
    uniform = False
    for k in range(n_total):
        for q in range(_TWINS):
            j = j0 + q if q < n_live else j0
            if k == 0 or per_period:
                dyn.set_lane_coefs_nb(w, 2 * q, coefs[j, k if per_period else 0])
                dyn.set_lane_coefs_nb(w, 2 * q + 1, coefs[j, k if per_period else 0])
            if k == n_transient:
                dyn.get_lane_state_nb(w, 2 * q, x)
                for i in range(NSTATE):
                    y[i] = x[i] + e
                dyn.set_lane_state_nb(w, 2 * q + 1, y)
        if k == 0 or per_period:  # the lane loop that fits the rows just set
            uniform = dyn.lanes_share_coefs_nb(w)
        dyn.lanes_period_nb(w, tab, n_steps, omegas, rows, k, uniform)
        if k >= n_transient:
            since += 1
        renorm = k >= n_transient and (since == renorm_every or k == n_total - 1)
        for q in range(n_live):
            j = j0 + q
            dyn.get_lane_state_nb(w, 2 * q, x)
            if n_total - k <= n_rec:
                points[j, n_rec - (n_total - k)] = x
            if k < n_transient:
                continue
            tau[q] += dyn.period_duration_nb(omegas[j, k], n_steps)
            if not renorm:
                continue
            dyn.get_lane_state_nb(w, 2 * q + 1, y)
            d2 = 0.0
            for i in range(NSTATE):
                diff = y[i] - x[i]
                d2 += diff * diff
            d = math.sqrt(d2)
            if d > 0.0 and math.isfinite(d):
                sum_log[q] += math.log(d / d0)
                s = d0 / d
                for i in range(NSTATE):
                    y[i] = x[i] + (y[i] - x[i]) * s
            else:
                # Both trajectories coincide to the last bit (or blew up): restart the
                # neighbour; count the period at the machine-precision floor.
                sum_log[q] += math.log(2.2e-16 / d0)
                for i in range(NSTATE):
                    y[i] = x[i] + e
            dyn.set_lane_state_nb(w, 2 * q + 1, y)
            if m[q] < hist.shape[1]:
                hist[j, m[q]] = sum_log[q] / tau[q]
            m[q] += 1
        if renorm:
            since = 0
    for q in range(n_live):
        dyn.get_lane_state_nb(w, 2 * q, X0[j0 + q])
        res[j0 + q, 0] = sum_log[q]
        res[j0 + q, 1] = tau[q]
        res[j0 + q, 2] = m[q]


@njit(cache=True)
def _benettin_core(x, omegas, coefs, tab, n_steps, n_transient, d0, renorm_every, points, hist):
    """One Benettin run (`_benettin_block` with one run); return (Σ log(d/d0), τ, m).

    ``x`` (14,) is advanced in place; ``coefs`` is (1, NC) or (P, NC); ``points``
    (R, 14) and ``hist`` (H,) as in `_benettin_block`.
    """
    res = np.empty((1, 3))
    _benettin_block(x[np.newaxis, :], omegas[np.newaxis, :], coefs[np.newaxis, :, :], tab,
                    n_steps, n_transient, d0, renorm_every, points[np.newaxis, :, :],
                    hist[np.newaxis, :], 0, 1, res)
    return res[0, 0], res[0, 1], int(res[0, 2])


@njit(cache=True, parallel=True)
def _benettin_batch(X0, omegas, coef, tab, n_steps, n_transient, d0, renorm_every, points, hist):
    """Run the Benettin method for every row of X0/omegas, ``_TWINS`` rows per SIMD block.

    ``X0`` (B, 14) is updated in place; ``coef`` is (B, NC); ``points`` (B, R, 14);
    ``hist`` (B, H). The blocks run in parallel (prange). Returns the exponents (B,).
    """
    nb = X0.shape[0]
    res = np.empty((nb, 3))
    coefs = coef[:, np.newaxis, :]
    n_blocks = (nb + _TWINS - 1) // _TWINS
    for b in prange(n_blocks):
        j0 = b * _TWINS
        _benettin_block(X0, omegas, coefs, tab, n_steps, n_transient, d0, renorm_every,
                        points, hist, j0, min(nb, j0 + _TWINS), res)
    out = np.empty(nb)
    for b in range(nb):
        out[b] = res[b, 0] / res[b, 1] if res[b, 1] > 0.0 else np.nan
    return out


@dataclass(frozen=True)
class LyapunovResult:
    """Largest Lyapunov exponent and its convergence.

    Attributes:
        exponent: λ per unit nondimensional time τ (divide by ω_n for 1/s).
        history: (m,) running estimate λ_m after each renormalisation.
        tau: (m,) elapsed τ at each renormalisation (after the transient).
        points: (n_periods, 14) Poincaré points of the reference trajectory.
        final_state: (14,) state at the end, for continuation (``u0``).
        omega: Nominal mesh frequency ω.
        variance: Var(Δω).
        per_period: λ expressed per mesh period, ``exponent · 2π / ω``.
    """

    exponent: float
    history: np.ndarray
    tau: np.ndarray
    points: np.ndarray
    final_state: np.ndarray
    omega: float
    variance: float

    @property
    def per_period(self) -> float:
        """λ per nominal mesh period 2π/ω."""
        return self.exponent * 2.0 * math.pi / self.omega


def _params(params) -> ModelParams:
    if params is None:
        return ModelParams()
    if not isinstance(params, ModelParams):
        raise ValueError(f"`params` must be a ModelParams or None, got {type(params).__name__}.")
    return params


def _state(name: str, u0) -> np.ndarray:
    if u0 is None:
        return np.zeros(NSTATE)
    try:
        arr = np.array(u0, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"`{name}` must be a sequence of 14 numbers, got {u0!r}.") from None
    if arr.shape != (NSTATE,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"`{name}` must be 14 finite numbers, got shape {arr.shape}.")
    return arr


def _check_common(steps_per_period, d0, renorm_every):
    return (
        v.integer_at_least("steps_per_period", steps_per_period, dyn.MIN_STEPS_PER_PERIOD),
        v.positive("d0", d0),
        v.integer_at_least("renorm_every", renorm_every, 1),
    )


def _tau_grid(omegas: np.ndarray, n_transient: int, renorm_every: int, m: int) -> np.ndarray:
    dt = period_durations(omegas[n_transient:])
    cum = np.cumsum(dt)
    idx = np.minimum(np.arange(1, m + 1) * renorm_every, cum.shape[0]) - 1
    return cum[idx]


def lyapunov(
    params: ModelParams | None = None,
    omega: float = 1.0,
    *,
    variance: float = 0.0,
    seed: int = 0,
    transient: int = DEFAULT_TRANSIENT,
    n_periods: int = 1000,
    steps_per_period: int = 256,
    d0: float = DEFAULT_D0,
    renorm_every: int = 1,
    u0=None,
    noise: str = "iid-period",
    noise_tau: float | None = None,
) -> LyapunovResult:
    """Largest Lyapunov exponent at mesh frequency ω (Benettin, shared noise).

    ``lyapunov(params, ω; variance=0, seed=0, transient=500, n_periods=1000,
    steps_per_period=256, d0=1e-8, renorm_every=1, u0=None) -> LyapunovResult``

    ``λ = Σ log(d_i / d0) / Σ_k 2π/Ω_k`` over ``n_periods`` mesh periods after
    ``transient`` periods (see the module docstring).

    Args:
        params: Model parameters; ``None`` means ``ModelParams()`` (MODEL.md defaults).
        omega: Nominal nondimensional mesh frequency ω > 0.
        variance: Var(Δω) of the iid mesh-frequency noise (MODEL.md). Default 0.
        seed: Seed of the numpy Generator for Δω; one realisation drives both
            trajectories, transient included.
        transient: Mesh periods discarded before measuring. Default 500.
        n_periods: Mesh periods over which λ is averaged. Default 1000.
        steps_per_period: RK4 steps per mesh period N. Default 256 (MODEL.md).
        d0: Initial and renormalised separation. Default 1e-8.
        renorm_every: Periods between renormalisations. Default 1.
        u0: Initial state (14,), at θ = 0; ``None`` is the MODEL.md zero state.
        noise: Noise model, "iid-period" (default), "iid-step" or "ou"
            (:mod:`gear_env.noise`).
        noise_tau: Correlation time of "ou" in mesh periods; None otherwise.

    Returns:
        A :class:`LyapunovResult`.

    Raises:
        DivergenceError: If the run blows up (non-finite or |x| > 1e3), with its period.
        ValueError: For an invalid argument (one sentence naming it).

    Example:
        >>> r = lyapunov(omega=0.6, n_periods=200, transient=200)
        >>> r.exponent < 0     # a stable periodic orbit
        True
    """
    params = _params(params)
    omega = v.positive("omega", omega)
    variance = v.nonnegative("variance", variance)
    transient = v.integer_at_least("transient", transient, 0)
    n_periods = v.integer_at_least("n_periods", n_periods, 1)
    steps_per_period, d0, renorm_every = _check_common(steps_per_period, d0, renorm_every)
    x = _state("u0", u0)
    noise, noise_tau = check_noise(noise, noise_tau)
    rng = np.random.default_rng(seed)
    omegas = mesh_frequencies(omega, variance, transient + n_periods, rng, noise=noise,
                              noise_tau=noise_tau, steps_per_period=steps_per_period)
    coefs = params.pack()[None, :]
    tab = dyn.mesh_tables(params, steps_per_period)
    points = np.empty((n_periods, NSTATE))
    hist = np.empty(-(-n_periods // renorm_every))
    x_start = x.copy()
    s, tau, m = _benettin_core(
        x, omegas, coefs, tab, steps_per_period, transient, d0, renorm_every, points, hist
    )
    divergence.check_run(np.vstack([points, x[None, :]]), x0=x_start, omegas=omegas, params=params,
                steps_per_period=steps_per_period, omega=omega)
    return LyapunovResult(
        exponent=float(s / tau),
        history=hist[:m].copy(),
        tau=_tau_grid(omegas, transient, renorm_every, m),
        points=points,
        final_state=x.copy(),
        omega=omega,
        variance=variance,
    )


def finite_time_lyapunov(
    x0,
    omegas,
    *,
    params: ModelParams | None = None,
    steps_per_period: int = 256,
    delta_xi=None,
    d0: float = DEFAULT_D0,
) -> float:
    """Finite-time largest Lyapunov exponent along a given (e.g. controlled) run.

    ``finite_time_lyapunov(x0, omegas; params=None, steps_per_period=256,
    delta_xi=None, d0=1e-8) -> λ``

    Both trajectories start at ``x0`` (+ ``d0`` along (1..1)/√14) and see exactly the
    applied frequencies ``omegas`` and, if given, the added mesh damping ``delta_xi[k]``
    of period k (set as ``coef[C_DXI]``, replacing ``params.delta_xi``). Renormalised
    every period; no transient.

    Args:
        x0: (14,) state at the start of the first period.
        omegas: (P,) the Ω_k applied, all > 0.
        params: Model parameters; ``None`` means ``ModelParams()``.
        steps_per_period: RK4 steps per mesh period. Default 256.
        delta_xi: (P,) added mesh damping Δξ ≥ 0 per period, or ``None``.
        d0: Separation. Default 1e-8.

    Returns:
        λ per unit nondimensional time over the P periods.

    Raises:
        DivergenceError: If the run blows up (non-finite or |x| > 1e3), with its period.
        ValueError: For an invalid argument.
    """
    params = _params(params)
    x = _state("x0", x0)
    try:
        om = np.array(omegas, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"`omegas` must be an array of numbers, got {omegas!r}.") from None
    if om.shape[0] < 1 or not np.all(np.isfinite(om)) or np.any(om <= 0):
        raise ValueError(f"`omegas` must be a non-empty array of finite numbers > 0, got {om!r}.")
    steps_per_period, d0, _ = _check_common(steps_per_period, d0, 1)
    base = params.pack()
    if delta_xi is None:
        coefs = base[None, :]
    else:
        try:
            dxi = np.array(delta_xi, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            raise ValueError(f"`delta_xi` must be an array of numbers, got {delta_xi!r}.") from None
        if dxi.shape != om.shape or not np.all(np.isfinite(dxi)) or np.any(dxi < 0):
            raise ValueError(
                f"`delta_xi` must be {om.shape[0]} finite numbers >= 0 (one per period), "
                f"got shape {dxi.shape}."
            )
        coefs = np.repeat(base[None, :], om.shape[0], axis=0)
        coefs[:, dyn.C_DXI] = dxi
        if coefs.shape[0] == 1:
            coefs = coefs.copy()
    tab = dyn.mesh_tables(params, steps_per_period)
    points = np.empty((0, NSTATE))
    hist = np.empty(0)
    x_start = x.copy()
    s, tau, _ = _benettin_core(x, om, coefs, tab, steps_per_period, 0, d0, 1, points, hist)
    if np.any(v.bad_rows(x)):
        _raise_divergence(x_start, om, params, coefs, steps_per_period)
    return float(s / tau)


def lyapunov_sweep(
    params: ModelParams | None = None,
    omegas=(),
    *,
    variance: float = 0.0,
    seed: int = 0,
    transient: int = DEFAULT_TRANSIENT,
    n_periods: int = 1000,
    steps_per_period: int = 256,
    d0: float = DEFAULT_D0,
    renorm_every: int = 1,
    u0=None,
    record: int = 0,
    noise: str = "iid-period",
    noise_tau: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Largest Lyapunov exponent at many ω at once, in parallel (numba prange).

    ``lyapunov_sweep(params, ωs; variance=0, seed=0, transient=500, n_periods=1000,
    steps_per_period=256, d0=1e-8, renorm_every=1, u0=None, record=0) -> (λs, points)``

    Every grid point starts fresh from ``u0`` and uses the Δω sequence that
    ``lyapunov(params, ω, seed=seed, ...)`` would draw (common random numbers across ω),
    so ``lyapunov_sweep(p, [w])[0][0] == lyapunov(p, w).exponent``.

    Args:
        params: Model parameters; ``None`` means ``ModelParams()``.
        omegas: (W,) nominal mesh frequencies, all > 0.
        variance: Var(Δω). Default 0.
        seed: Noise seed. Default 0.
        transient: Discarded mesh periods. Default 500.
        n_periods: Averaging mesh periods. Default 1000.
        steps_per_period: RK4 steps per period. Default 256.
        d0: Separation. Default 1e-8.
        renorm_every: Periods between renormalisations. Default 1.
        u0: Initial state (14,) for every point; ``None`` is zero.
        record: How many final Poincaré points of each reference trajectory to return.
        noise: Noise model, "iid-period" (default), "iid-step" or "ou".
        noise_tau: Correlation time of "ou" in mesh periods; None otherwise.

    Returns:
        ``(exponents (W,), points (W, record, 14))``.

    Raises:
        DivergenceError: If the run blows up (non-finite or |x| > 1e3), with its period.
        ValueError: For an invalid argument.
    """
    params = _params(params)
    grid = _grid("omegas", omegas)
    variance = v.nonnegative("variance", variance)
    transient = v.integer_at_least("transient", transient, 0)
    n_periods = v.integer_at_least("n_periods", n_periods, 1)
    steps_per_period, d0, renorm_every = _check_common(steps_per_period, d0, renorm_every)
    record = min(v.integer_at_least("record", record, 0), n_periods)
    x0 = _state("u0", u0)
    noise, noise_tau = check_noise(noise, noise_tau)
    n = transient + n_periods
    om = np.empty((grid.shape[0], n) + ((steps_per_period,) if noise == "iid-step" else ()))
    for i, w in enumerate(grid):
        om[i] = mesh_frequencies(float(w), variance, n, np.random.default_rng(seed), noise=noise,
                                 noise_tau=noise_tau, steps_per_period=steps_per_period)
    X = np.repeat(x0[None, :], grid.shape[0], axis=0)
    coef = np.repeat(params.pack()[None, :], grid.shape[0], axis=0)
    tab = dyn.mesh_tables(params, steps_per_period)
    points = np.empty((grid.shape[0], record, NSTATE))
    hist = np.empty((grid.shape[0], 0))
    lam = _benettin_batch(
        X, om, coef, tab, steps_per_period, transient, d0, renorm_every, points, hist
    )
    for i in range(grid.shape[0]):
        if np.any(v.bad_rows(X[i])) or np.any(v.bad_rows(points[i])) or not np.isfinite(lam[i]):
            period, state = divergence.locate_divergence(x0, om[i], params, steps_per_period)
            raise v.divergence_error(period, float(grid[i]), steps_per_period, state)
    return lam, points


def _raise_divergence(x0, omegas, params, coefs, steps_per_period) -> None:
    """Find the first diverged period of a run with per-period coefficients and raise."""
    tab = dyn.mesh_tables(params, steps_per_period)
    x = np.array(x0, dtype=np.float64)
    out = np.empty((1, NSTATE))
    for k in range(omegas.shape[0]):
        dyn.advance(x, omegas[k : k + 1], coefs[min(k, coefs.shape[0] - 1)], tab, steps_per_period, out)
        if np.any(v.bad_rows(x)):
            raise v.divergence_error(k + 1, float(omegas[0]), steps_per_period, x)
    raise v.divergence_error(omegas.shape[0], float(omegas[0]), steps_per_period, x)


def _grid(name: str, values) -> np.ndarray:
    try:
        arr = np.array(values, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"`{name}` must be an array of numbers, got {values!r}.") from None
    if arr.shape[0] < 1 or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ValueError(f"`{name}` must be a non-empty array of finite numbers > 0, got {arr!r}.")
    return arr


def benettin_map(
    step,
    x0,
    durations,
    *,
    transient: int = 0,
    d0: float = DEFAULT_D0,
    renorm_every: int = 1,
    direction=None,
    record: int = 0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Benettin's largest exponent of ANY map, for a batch of B reference points.

    ``benettin_map(step, x0, durations; transient=0, d0=1e-8, renorm_every=1,
    direction=None, record=0) -> (exponents (B,), final (B, d), points (B, record, d))``

    The map is a system (ChaosTools' ``lyapunov(ds, T; d0, Ttr)`` on a discrete
    system): ``step(X, k)`` advances the (2B, d) float64 array ``X`` in place by
    iteration k (0-based) of the map, rows i and B + i with the same inputs (the same
    noise: one realisation shared by the reference and its twin). Rows 0..B-1 are the
    references, rows B..2B-1 their twins, started after ``transient`` iterations at
    ``x + d0 e`` (``e`` = ``direction``, normalised; default (1, .., 1)/√d) and pulled
    back to distance ``d0`` every ``renorm_every`` iterations. The exponent is
    ``Σ log(d_i/d0) / Σ durations`` over the iterations after the transient (per unit
    of the system's time, e.g. τ). A twin that coincides with its reference to the last
    bit, or a non-finite separation, counts at the machine-precision floor and is
    restarted, as in :func:`lyapunov`. The single pair's :func:`lyapunov` is this
    method on the mesh-period map, written in the kernel's SIMD lanes for speed
    (tests/test_analysis_two_stage.py checks the two agree).

    Args:
        step: ``step(X, k) -> None``, the map (in place, batched).
        x0: (B, d) or (d,) initial states.
        durations: (B, n) or (n,) duration of each iteration; n = the number of
            iterations run (transient included).
        transient: Iterations before the twin starts. Default 0.
        d0: Separation. Default 1e-8.
        renorm_every: Iterations between renormalisations. Default 1.
        direction: (d,) initial separation direction (e.g. zero on constrained
            coordinates); ``None`` is all ones.
        record: How many last points of each reference to return. Default 0.

    Returns:
        ``(exponents, final_states, points)``; a reference that left |x| ≤ 1e3 has
        exponent NaN (check ``final_states`` with ``_validate.bad_rows``).

    Raises:
        ValueError: For an invalid argument.
    """
    x = np.array(x0, dtype=np.float64)
    single = x.ndim == 1
    x = np.atleast_2d(x)
    b, d = x.shape
    dur = np.atleast_2d(np.asarray(durations, dtype=np.float64))
    if dur.shape[0] == 1 and b > 1:
        dur = np.repeat(dur, b, axis=0)
    if dur.shape[0] != b or not np.all(np.isfinite(dur)):
        raise ValueError(f"`durations` must be (n,) or ({b}, n) finite numbers, got {dur.shape}.")
    n_total = dur.shape[1]
    transient = v.integer_at_least("transient", transient, 0)
    if transient >= n_total:
        raise ValueError(f"`transient` must be below the {n_total} iterations, got {transient}.")
    d0 = v.positive("d0", d0)
    renorm_every = v.integer_at_least("renorm_every", renorm_every, 1)
    record = min(v.integer_at_least("record", record, 0), n_total - transient)
    e = np.ones(d) if direction is None else np.array(direction, dtype=np.float64).reshape(-1)
    if e.shape != (d,) or not np.all(np.isfinite(e)) or not np.any(e != 0.0):
        raise ValueError(f"`direction` must be {d} finite numbers, not all zero, got {direction!r}.")
    e = d0 * e / math.sqrt(float(e @ e))
    X = np.ascontiguousarray(np.vstack([x, x]))
    sum_log = np.zeros(b)
    tau = np.zeros(b)
    points = np.empty((b, record, d))
    since = 0
    floor = math.log(2.2e-16 / d0)
    for k in range(n_total):
        if k == transient:
            X[b:] = X[:b] + e
        step(X, k)
        if n_total - k <= record:
            points[:, record - (n_total - k)] = X[:b]
        if k < transient:
            continue
        tau += dur[:, k]
        since += 1
        if since < renorm_every and k < n_total - 1:
            continue
        since = 0
        diff = X[b:] - X[:b]
        with np.errstate(invalid="ignore", over="ignore"):
            dist = np.sqrt(np.sum(diff * diff, axis=1))
        ok = np.isfinite(dist) & (dist > 0.0)
        sum_log[ok] += np.log(dist[ok] / d0)
        sum_log[~ok] += floor
        X[b:][ok] = X[:b][ok] + diff[ok] * (d0 / dist[ok])[:, None]
        X[b:][~ok] = X[:b][~ok] + e
    lam = sum_log / tau
    lam[v.bad_rows(X[:b])] = np.nan
    final = X[:b].copy()
    if single:
        return lam[:1], final[:1], points[:1]
    return lam, final, points
