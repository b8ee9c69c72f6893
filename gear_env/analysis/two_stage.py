"""Chaos and vibration analysis of the two-stage train (docs/MODEL.md, "Two-stage train").

Built on the public API of :mod:`gear_env.train_dynamics` (the kernel is not copied):
every function here iterates ``td.period_map`` / ``td.advance_nb`` (the map of the
COMMON period, q = 5 stage-1 mesh periods by default) or reads ``td.time_history``.

Strobing. A Poincaré point is the state at the end of a common period (θ1 ≡ 0 mod 2π q,
θ2 ≡ φ23 mod 2π p), never at the end of each stage-1 mesh period: without the slot in
the state, a period-1 motion of the train would show as a ring of q points that looks
quasi-periodic (docs/MODEL.md; the notes' pitfall). Periods and counts below are in
common periods unless said otherwise.

Functions (keyword-only options with documented defaults, ChaosTools-style):

- :func:`poincare_section`, :func:`bifurcation` (ω swept up and down, continuation);
- :func:`lyapunov`, :func:`lyapunov_sweep`: Benettin on the common-period map
  (:func:`gear_env.analysis.lyapunov.benettin_map`, the generic form of the single
  pair's method), per unit τ (stage-1 time);
- :func:`classify`, :func:`classify_sweep`, :func:`chaos_onset`: the single pair's rule
  (:mod:`gear_env.analysis.regime`) on the common-period points (x_a, x_a', x_b, x_b').

The vibration quantities (DTE per mesh, frequency response, order spectra, contact
loss) are in :mod:`gear_env.analysis.vibration`, which runs both trains.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from gear_env import _validate as v
from gear_env import dynamics as dyn
from gear_env import train_dynamics as td
from gear_env.analysis import indicators as ind
from gear_env.analysis import regime as reg
from gear_env.analysis.bifurcation import DIRECTIONS, BifurcationResult
from gear_env.analysis.lyapunov import DEFAULT_D0, LyapunovResult, benettin_map
from gear_env.analysis.poincare import PoincareSection
from gear_env.analysis.regime import (
    DEFAULT_DISPERSION_THRESHOLD,
    DEFAULT_LYAPUNOV_TOL,
    DEFAULT_WINDOW,
    OnsetResult,
    RegimeResult,
    onset_from_sweep,
)
from gear_env.noise import check_noise, mesh_frequencies
from gear_env.params import ModelParams
from gear_env.train_params import TwoStageParams

TRAINS = ("single", "two-stage")
#: Transient of classify and lyapunov, in common periods: 200 = 1000 stage-1 mesh periods,
#: the single pair's classify default, so both see the same stage-1 time.
DEFAULT_TRANSIENT = 200
#: Averaging common periods: 400 = the single pair's 2000 stage-1 mesh periods.
DEFAULT_N_PERIODS = 400
#: The coordinates whose common-period points the period test and the dispersion read.
MESH_COORDS = (td.XA, td.XA_DOT, td.XB, td.XB_DOT)


@njit(cache=True)
def _advance_rows(X, omegas, scs, shcs, tab, n_steps, out):
    """``td.advance_nb`` on each row of X (B, 30) in turn, over omegas[b] (P, q).

    Serial on purpose: the Benettin loop calls it once per common period with a few
    rows, where ``td.advance_batch``'s prange costs more in thread start-up than it saves
    (measured 8 ms against 1 ms per call for 2 rows on the shared 2-core machine).
    """
    for b in range(X.shape[0]):
        td.advance_nb(X[b], omegas[b], scs[b], shcs[b, 0], tab, n_steps, 0, out[b], 0)


def _params(params) -> TwoStageParams:
    if params is None:
        return TwoStageParams()
    if not isinstance(params, TwoStageParams):
        raise ValueError(f"`params` must be a TwoStageParams or None, got {type(params).__name__}.")
    return params


def train_record(params: TwoStageParams) -> dict:
    """``{"train": "two-stage", "train_params": {...}}`` for a run's JSON record."""
    p = _params(params)
    g1, g2 = p.stage1.geometry, p.stage2.geometry
    return {
        "train": "two-stage",
        "train_params": {
            "teeth": [g1.z1, g1.z2, g2.z1, g2.z2],
            "ratio": str(p.ratio),
            "mesh1_periods": p.mesh1_periods,
            "mesh2_periods": p.mesh2_periods,
            "phase23": p.phase23,
            "shaft_stiffness": p.shaft_stiffness,
            "shaft_damping": p.shaft_damping,
            "rigid_shaft": p.rigid_shaft,
            "k_ratio": p.k_ratio,
            "mass_ratio": p.mass_ratio,
            "backlash_ratio": p.backlash_ratio,
            "eps2": p.eps2,
            "eps3": p.eps3,
            "load_on_gear2": p.load_on_gear2,
            "mu": [p.stage1.mu, p.stage2.mu],
            "stiffness": [p.stage1.stiffness, p.stage2.stiffness],
        },
    }


def _any_params(params):
    """A TwoStageParams, or a ModelParams: the single pair as a one-mesh train."""
    if isinstance(params, ModelParams):
        return params
    return _params(params)


def common_periods(params) -> int:
    """Stage-1 mesh periods per strobe: q of the train, 1 for the single pair."""
    return 1 if isinstance(params, ModelParams) else _params(params).mesh1_periods


def frequencies(params: TwoStageParams, omega: float, variance: float, n_common: int, seed: int, *,
                noise: str = "iid-period", noise_tau: float | None = None) -> np.ndarray:
    """(n_common, q) Ω1 per stage-1 mesh period: the single pair's draws, reshaped.

    The flat sequence is ``mesh_frequencies(ω, var, n q, default_rng(seed))``, so the
    stage-1 clock sees exactly what the single pair would (noise on the input speed).
    """
    noise, noise_tau = check_noise(noise, noise_tau)
    if noise == "iid-step":
        raise ValueError(
            "`noise` must be 'iid-period' or 'ou' here (the two-stage kernel and these analyses "
            "hold Ω1 over each stage-1 mesh period), got 'iid-step'."
        )
    q = common_periods(params)
    flat = mesh_frequencies(omega, variance, n_common * q, np.random.default_rng(seed),
                            noise=noise, noise_tau=noise_tau)
    return np.ascontiguousarray(flat.reshape(n_common, q))


def _x0(params, u0) -> np.ndarray:
    n = dyn.N_STATE if isinstance(params, ModelParams) else td.N_STATE
    if u0 is None:
        return np.zeros(n)
    arr = np.array(u0, dtype=np.float64).reshape(-1)
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"`u0` must be {n} finite numbers, got shape {arr.shape}.")
    return arr


def _raise_if_diverged(points: np.ndarray, omega: float, steps: int, q: int, offset: int = 0) -> None:
    """DivergenceError naming the first bad common period (as its last stage-1 mesh period)."""
    bad = v.bad_rows(points)
    if np.any(bad):
        k = int(np.flatnonzero(bad)[0])
        raise v.divergence_error((offset + k + 1) * q, omega, steps, points[k])


# ----------------------------------------------------------------------------------
# Poincaré section and bifurcation diagram (common-period map)
# ----------------------------------------------------------------------------------


def poincare_section(
    params: TwoStageParams | None = None,
    omega: float = 1.0,
    *,
    variance: float = 0.0,
    seed: int = 0,
    transient: int = 100,
    n_points: int = 100,
    steps_per_period: int = 256,
    u0=None,
    noise: str = "iid-period",
    noise_tau: float | None = None,
) -> PoincareSection:
    """Poincaré points of the train at the common period, after a transient.

    ``poincare_section(params, ω; variance=0, seed=0, transient=100, n_points=100,
    steps_per_period=256, u0=None) -> PoincareSection``

    Args:
        params: The train; ``None`` is ``TwoStageParams()``.
        omega: Nominal stage-1 mesh frequency ω > 0 (the input speed).
        variance: Var(Δω) per stage-1 mesh period. Default 0.
        seed: Noise seed. Default 0.
        transient: Common periods dropped. Default 100 (500 stage-1 mesh periods).
        n_points: Points kept (one per common period). Default 100.
        steps_per_period: RK4 steps per stage-1 mesh period. Default 256.
        u0: (30,) initial state at θ1 = 0; ``None`` is zero.
        noise: "iid-period" (default) or "ou".
        noise_tau: Correlation time of "ou" in stage-1 mesh periods.

    Returns:
        A :class:`~gear_env.analysis.poincare.PoincareSection` with (n_points, 30)
        points and (n_points, q) frequencies.

    Raises:
        DivergenceError: If the run leaves |x| ≤ 1e3; its period is the last stage-1
            mesh period of the first bad common period.
        ValueError: For an invalid argument.
    """
    params = _params(params)
    omega = v.positive("omega", omega)
    variance = v.nonnegative("variance", variance)
    transient = v.integer_at_least("transient", transient, 0)
    n_points = v.integer_at_least("n_points", n_points, 1)
    steps = v.integer_at_least("steps_per_period", steps_per_period, 8)
    x0 = _x0(params, u0)
    om = frequencies(params, omega, variance, transient + n_points, seed, noise=noise,
                     noise_tau=noise_tau)
    pts = td.period_map(x0, om, params=params, steps_per_period=steps, record=None)
    _raise_if_diverged(pts, omega, steps, params.mesh1_periods)
    pts = pts[transient:]
    return PoincareSection(pts, om[transient:], pts[-1].copy(), omega, variance)


def bifurcation(
    params: TwoStageParams | None = None,
    values=(),
    *,
    variance: float = 0.0,
    seed: int = 0,
    transient: int = 60,
    n_points: int = 40,
    steps_per_period: int = 256,
    direction: str = "both",
    fresh: bool = False,
    u0=None,
    noise: str = "iid-period",
    noise_tau: float | None = None,
) -> BifurcationResult:
    """Bifurcation diagram of the common-period map over the input speed ω.

    ``bifurcation(params, ωs; variance=0, seed=0, transient=60, n_points=40,
    steps_per_period=256, direction="both", fresh=False, u0=None) -> BifurcationResult``

    Continuation (default): the state is carried from one ω to the next (``u0`` at the
    first ω of each sweep), up and down in parallel, so jumps and hysteresis show. After
    a value whose run diverged, the sweep restarts from ``u0`` and the value is flagged.
    Every ω draws its Δω from a fresh ``default_rng(seed)`` (common random numbers).

    Args:
        params: The train; ``None`` is ``TwoStageParams()``.
        values: Strictly increasing ω grid (W,), all > 0.
        variance: Var(Δω). Default 0.
        seed: Noise seed. Default 0.
        transient: Common periods dropped at each ω. Default 60 (300 stage-1 periods).
        n_points: Points kept per ω. Default 40.
        steps_per_period: RK4 steps per stage-1 mesh period. Default 256.
        direction: "up", "down" or "both". Default "both".
        fresh: Start every ω from ``u0`` (``direction`` is then "fresh"). Default False.
        u0: (30,) initial state; ``None`` is zero.
        noise: "iid-period" (default) or "ou".
        noise_tau: Correlation time of "ou".

    Returns:
        A :class:`~gear_env.analysis.bifurcation.BifurcationResult` whose points are
        (W, n_points, 30) train states; ``meta`` records the train.

    Raises:
        ValueError: For an invalid argument.
    """
    params = _params(params)
    grid = _grid(values)
    variance = v.nonnegative("variance", variance)
    transient = v.integer_at_least("transient", transient, 0)
    n_points = v.integer_at_least("n_points", n_points, 1)
    steps = v.integer_at_least("steps_per_period", steps_per_period, 8)
    direction = v.choice("direction", direction, DIRECTIONS)
    x0 = _x0(params, u0)
    n_total = transient + n_points
    om = np.stack([frequencies(params, float(w), variance, n_total, seed, noise=noise,
                               noise_tau=noise_tau) for w in grid])
    sc, shc = params.pack()
    tab = td.train_tables(params, steps)
    meta = {"transient": transient, "steps_per_period": steps, "params": repr(params),
            "train": "two-stage", "model": params.stage1.model_label}
    if fresh:
        pts = td.period_map_batch(np.repeat(x0[None], grid.shape[0], axis=0), om, sc, shc, tab,
                                  steps, record=n_points)
        bad = _mark(pts)
        return BifurcationResult("omega", grid, pts, None, "fresh", math.nan, variance, int(seed),
                                 meta, bad)
    dirs = ["up", "down"] if direction == "both" else [direction]
    order = {"up": np.arange(grid.shape[0]), "down": np.arange(grid.shape[0])[::-1]}
    X = np.repeat(x0[None], len(dirs), axis=0)
    out = np.empty((len(dirs), grid.shape[0], n_points, td.N_STATE))
    for s in range(grid.shape[0]):
        idx = [order[d][s] for d in dirs]
        rec = np.empty((len(dirs), n_total, td.N_STATE))
        _advance_rows(X, np.ascontiguousarray(om[idx]), np.repeat(sc[None], len(dirs), axis=0),
                      np.repeat(shc[None], len(dirs), axis=0), tab, steps, rec)
        for j, i in enumerate(idx):
            out[j, i] = rec[j, transient:]
            if np.any(v.bad_rows(X[j])):
                X[j] = x0  # one diverged value does not poison the rest of the sweep
    diverged = np.zeros(grid.shape[0], dtype=bool)
    res = {}
    for j, d in enumerate(dirs):
        diverged |= _mark(out[j])
        res[d] = out[j]
    return BifurcationResult("omega", grid, res.get("up"), res.get("down"), direction, math.nan,
                             variance, int(seed), meta, diverged)


def _mark(points: np.ndarray) -> np.ndarray:
    bad = np.any(v.bad_rows(points), axis=1)
    points[bad] = np.nan
    return bad


def _grid(values) -> np.ndarray:
    try:
        arr = np.array(values, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"`values` must be an array of numbers, got {values!r}.") from None
    if arr.shape[0] < 1 or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ValueError(f"`values` must be a non-empty array of finite ω > 0, got {arr!r}.")
    if np.any(np.diff(arr) <= 0):
        raise ValueError("`values` must be strictly increasing, got an unsorted or repeated grid.")
    return arr


# ----------------------------------------------------------------------------------
# Lyapunov exponent and regimes
# ----------------------------------------------------------------------------------


def _durations(om: np.ndarray) -> np.ndarray:
    """(..., P) duration in τ of each common period: Σ_j 2π/Ω1_j (the kernel's sum of h)."""
    return (2.0 * np.pi / om).sum(axis=-1)


def lyapunov_sweep(
    params: TwoStageParams | None = None,
    omegas=(),
    *,
    variance: float = 0.0,
    seed: int = 0,
    transient: int = DEFAULT_TRANSIENT,
    n_periods: int = DEFAULT_N_PERIODS,
    steps_per_period: int = 256,
    d0: float = DEFAULT_D0,
    renorm_every: int = 1,
    u0=None,
    record: int = 0,
    noise: str = "iid-period",
    noise_tau: float | None = None,
    stages=None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Largest Lyapunov exponent of the common-period map at many ω (fresh starts).

    ``lyapunov_sweep(params, ωs; variance=0, seed=0, transient=200, n_periods=400,
    steps_per_period=256, d0=1e-8, renorm_every=1, u0=None, record=0)
    -> (λs (W,), points (W, record, 30), final (W, 30))``

    Benettin (:func:`~gear_env.analysis.lyapunov.benettin_map`) with the reference and
    its twin advanced together by ``td.advance_nb`` (one row after the other),
    both seeing the same Ω1 sequence. The twin starts along (1, .., 1) over the 30
    coordinates (the shaft's two zeroed for a rigid shaft). λ is per unit τ (stage-1
    time); a value whose run diverged gets NaN.

    Args:
        params: The train; ``None`` is ``TwoStageParams()``.
        omegas: (W,) nominal ω, all > 0.
        variance: Var(Δω). Default 0.
        seed: Noise seed (the same draws at every ω). Default 0.
        transient: Common periods before the twin starts. Default 200.
        n_periods: Common periods averaged. Default 400.
        steps_per_period: RK4 steps per stage-1 mesh period. Default 256.
        d0: Separation. Default 1e-8.
        renorm_every: Common periods between renormalisations. Default 1.
        u0: (30,) initial state; ``None`` is zero.
        record: Last common-period points of each reference to return. Default 0.
        noise: "iid-period" (default) or "ou".
        noise_tau: Correlation time of "ou".
        stages: (W, 2, NTS) per-ω stage rows instead of ``params.pack()``'s (e.g. an
            added mesh damping); ``None`` uses the params'.

    Returns:
        ``(exponents, points, final_states)``.

    Raises:
        ValueError: For an invalid argument.
    """
    params = _params(params)
    grid = np.array(omegas, dtype=np.float64).reshape(-1)
    if grid.shape[0] < 1 or not np.all(np.isfinite(grid)) or np.any(grid <= 0):
        raise ValueError(f"`omegas` must be a non-empty array of finite ω > 0, got {grid!r}.")
    variance = v.nonnegative("variance", variance)
    transient = v.integer_at_least("transient", transient, 0)
    n_periods = v.integer_at_least("n_periods", n_periods, 1)
    steps = v.integer_at_least("steps_per_period", steps_per_period, 8)
    x0 = _x0(params, u0)
    b = grid.shape[0]
    n = transient + n_periods
    om = np.stack([frequencies(params, float(w), variance, n, seed, noise=noise,
                               noise_tau=noise_tau) for w in grid])
    # om2[k]: common period k for rows i and b + i (the same noise), contiguous for the kernel.
    om2 = np.ascontiguousarray(np.concatenate([om, om]).transpose(1, 0, 2))[:, :, None, :]
    sc, shc = params.pack()
    sc_b = np.repeat(sc[None], b, axis=0) if stages is None else np.asarray(stages, dtype=np.float64)
    sc2 = np.ascontiguousarray(np.concatenate([sc_b, sc_b]))
    sh2 = np.ascontiguousarray(np.repeat(shc[None], 2 * b, axis=0))
    tab = td.train_tables(params, steps)
    out = np.empty((2 * b, 1, td.N_STATE))

    def step(X, k):
        _advance_rows(X, om2[k], sc2, sh2, tab, steps, out)

    direction = np.ones(td.N_STATE)
    if params.rigid_shaft:
        direction[td.SHAFT:] = 0.0  # the rigid shaft's twist is a constraint, not a coordinate
    lam, final, pts = benettin_map(step, np.repeat(x0[None], b, axis=0), _durations(om),
                                   transient=transient, d0=v.positive("d0", d0),
                                   renorm_every=renorm_every, direction=direction, record=record)
    return lam, pts, final


def lyapunov(
    params: TwoStageParams | None = None,
    omega: float = 1.0,
    *,
    variance: float = 0.0,
    seed: int = 0,
    transient: int = DEFAULT_TRANSIENT,
    n_periods: int = DEFAULT_N_PERIODS,
    steps_per_period: int = 256,
    d0: float = DEFAULT_D0,
    u0=None,
    noise: str = "iid-period",
    noise_tau: float | None = None,
) -> LyapunovResult:
    """Largest Lyapunov exponent of the train at ω, with its convergence.

    ``lyapunov(params, ω; variance=0, seed=0, transient=200, n_periods=400,
    steps_per_period=256, d0=1e-8, u0=None) -> LyapunovResult``

    :func:`lyapunov_sweep` at one ω, renormalised every common period; ``history`` is
    the running estimate after each one and ``tau`` its elapsed τ. ``per_period`` of the
    result is per STAGE-1 mesh period (2π/ω), as for the single pair.

    Raises:
        DivergenceError: If the run leaves |x| ≤ 1e3.
        ValueError: For an invalid argument.
    """
    params = _params(params)
    omega = v.positive("omega", omega)
    steps = v.integer_at_least("steps_per_period", steps_per_period, 8)
    n_periods = v.integer_at_least("n_periods", n_periods, 1)
    transient = v.integer_at_least("transient", transient, 0)
    # The running estimate λ_m: the step logs each period's separation before
    # benettin_map renormalises it (renormalisation every common period).
    om = frequencies(params, omega, variance, transient + n_periods, seed, noise=noise,
                     noise_tau=noise_tau)
    sc, shc = params.pack()
    tab = td.train_tables(params, steps)
    sc2 = np.ascontiguousarray(np.repeat(sc[None], 2, axis=0))
    sh2 = np.ascontiguousarray(np.repeat(shc[None], 2, axis=0))
    om2 = np.ascontiguousarray(np.stack([om, om]).transpose(1, 0, 2))[:, :, None, :]
    out = np.empty((2, 1, td.N_STATE))
    logs = []
    d0 = v.positive("d0", d0)

    def step(X, k):
        _advance_rows(X, om2[k], sc2, sh2, tab, steps, out)
        if k >= transient:
            dist = float(np.sqrt(np.sum((X[1] - X[0]) ** 2)))
            logs.append(math.log(dist / d0) if dist > 0 and math.isfinite(dist)
                        else math.log(2.2e-16 / d0))

    direction = np.ones(td.N_STATE)
    if params.rigid_shaft:
        direction[td.SHAFT:] = 0.0
    x0 = _x0(params, u0)
    lam, final, pts = benettin_map(step, x0[None], _durations(om)[None], transient=transient,
                                   d0=d0, direction=direction, record=n_periods)
    _raise_if_diverged(np.vstack([pts[0], final]), omega, steps, params.mesh1_periods, transient)
    tau = np.cumsum(_durations(om)[transient:])
    hist = np.cumsum(logs) / tau
    return LyapunovResult(float(lam[0]), hist, tau, pts[0], final[0].copy(), omega,
                          float(variance))


def classify_points(lam: float, pts: np.ndarray, omega: float, variance: float,
                     lyapunov_tol: float, period_tol: float) -> RegimeResult:
    """The regime rule on λ and a window of common-period points (n, 30); "diverged" if NaN.

    :func:`gear_env.analysis.regime.classify_points` (the single pair's rule) on the
    points' :data:`MESH_COORDS`.
    """
    xy = np.ascontiguousarray(pts[:, list(MESH_COORDS)])
    if not (np.isfinite(lam) and np.all(np.isfinite(xy))):
        return RegimeResult("diverged", None, math.nan, math.nan, omega, variance)
    return reg.classify_points(lam, xy, omega, variance, lyapunov_tol, period_tol)


def classify_sweep(
    params: TwoStageParams | None = None,
    omegas=(),
    *,
    variance: float = 0.0,
    seed: int = 0,
    transient: int = DEFAULT_TRANSIENT,
    n_periods: int = DEFAULT_N_PERIODS,
    steps_per_period: int = 256,
    lyapunov_tol: float = DEFAULT_LYAPUNOV_TOL,
    period_tol: float = ind.DEFAULT_PERIOD_TOL,
    window: int = DEFAULT_WINDOW,
    noise: str = "iid-period",
    noise_tau: float | None = None,
) -> tuple[RegimeResult, ...]:
    """Regime of the train at every ω: the single pair's rule at the common period.

    ``classify_sweep(params, ωs; variance=0, seed=0, transient=200, n_periods=400,
    steps_per_period=256, lyapunov_tol=1e-3, period_tol=1e-3, window=64)
    -> (RegimeResult, ...)``

    :func:`gear_env.analysis.regime.classify`'s rule (λ > tol: chaotic; the last
    ``window`` points repeat with a lag p ≤ 16: periodic-p; λ < −tol: periodic; else
    quasi-periodic) with λ from :func:`lyapunov_sweep` and the points (x_a, x_a', x_b,
    x_b') of the COMMON period: "periodic, period p" is p common periods. The
    dispersion is that of the last 32 such points. Why the single pair's tolerance
    holds: a periodic orbit's largest exponent is the slowest bearing decay, −ξ61 of
    stage 1 (−0.0028) or of stage 2 in stage-1 units (−0.0023), both below −1e-3.

    Returns:
        One :class:`~gear_env.analysis.regime.RegimeResult` per ω; a run that
        diverged has regime "diverged" and NaN λ and dispersion.
    """
    window = v.integer_at_least("window", window, 32)
    n_periods = v.integer_at_least("n_periods", n_periods, 64)
    if window > n_periods:
        raise ValueError(f"`window` must be at most `n_periods` = {n_periods}, got {window}.")
    lyapunov_tol = v.nonnegative("lyapunov_tol", lyapunov_tol)
    period_tol = v.nonnegative("period_tol", period_tol)
    lam, pts, _ = lyapunov_sweep(params, omegas, variance=variance, seed=seed, transient=transient,
                                 n_periods=n_periods, steps_per_period=steps_per_period,
                                 record=window, noise=noise, noise_tau=noise_tau)
    grid = np.array(omegas, dtype=np.float64).reshape(-1)
    return tuple(classify_points(float(lam[i]), pts[i], float(grid[i]), float(variance),
                                  lyapunov_tol, period_tol) for i in range(grid.shape[0]))


def classify(params: TwoStageParams | None = None, omega: float = 1.0, **options) -> RegimeResult:
    """:func:`classify_sweep` at one ω (same keyword options)."""
    return classify_sweep(params, [v.positive("omega", omega)], **options)[0]


def chaos_onset(
    params: TwoStageParams | None = None,
    *,
    variance: float = 0.0,
    omega_from: float = 0.8,
    omega_max: float = 1.6,
    step: float = 0.01,
    refine: float = 0.001,
    seed: int = 0,
    transient: int = DEFAULT_TRANSIENT,
    n_periods: int = DEFAULT_N_PERIODS,
    steps_per_period: int = 256,
    lyapunov_tol: float = DEFAULT_LYAPUNOV_TOL,
    dispersion_threshold: float = DEFAULT_DISPERSION_THRESHOLD,
) -> OnsetResult:
    """Lowest ω ≥ ``omega_from`` at which the train is chaotic (λ and dispersion criteria).

    The single pair's :func:`gear_env.analysis.regime.chaos_onset` (same scan, same
    refinement, via ``regime.onset_from_sweep``) on :func:`classify_sweep`. Defaults
    as the single pair's onset of 1.183 is measured (from 0.8, step 0.01, refined to
    0.001), with the train's transient and averaging in common periods.
    """
    params = _params(params)

    def sweep(grid):
        return classify_sweep(params, grid, variance=variance, seed=seed, transient=transient,
                              n_periods=n_periods, steps_per_period=steps_per_period,
                              lyapunov_tol=lyapunov_tol)

    return onset_from_sweep(sweep, variance=variance, omega_from=omega_from, omega_max=omega_max,
                            step=step, refine=refine, lyapunov_tol=lyapunov_tol,
                            dispersion_threshold=dispersion_threshold)
