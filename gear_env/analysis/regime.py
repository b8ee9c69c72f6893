"""Regime classification: periodic (with its period), quasi-periodic or chaotic.

``classify(params, ω; variance, seed, transient, n_periods, ...) -> RegimeResult``

The rule combines the largest Lyapunov exponent λ (:mod:`.lyapunov`, per unit τ) and
the dispersion of the Poincaré points (:mod:`.indicators`):

1. ``λ > lyapunov_tol`` → **chaotic** (a positive exponent).
2. else, if the last ``window`` (x13, x14) points repeat with a lag p ≤ 16 within
   ``period_tol`` → **periodic** with period p.
3. else, if ``λ < −lyapunov_tol`` → **periodic**: an attracting orbit whose period is
   beyond 16, or, under noise, a noisy periodic orbit (its period is then the
   noise-tolerant :func:`~.indicators.best_period` with ``rel_tol=1.5``, or ``None``).
4. else (λ ≈ 0, points do not repeat) → **quasi-periodic**.

Why ``lyapunov_tol = 1e-3``: in this model the axial and friction-direction coordinates
are driven by the mesh but do not act back on it (MODEL.md's equations: x13's equation
contains only x4' and x10'), so they add exponents −ξ_i1 to the spectrum and the
largest exponent of a periodic orbit is −ξ61 = −0.0028 (measured: −0.0028 to −0.0030
across 0.46..1.6). A torus has λ = 0; over the default 2000 periods its finite-time
estimate lies within ±5e-4. Chaotic windows give +0.003 to +0.025.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import tempfile
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from gear_env import _validate as v
from gear_env import dynamics as dyn
from gear_env.analysis import indicators as ind
from gear_env.analysis.lyapunov import DEFAULT_D0, _params, lyapunov_sweep
from gear_env.params import ModelParams

REGIMES = ("periodic", "quasi-periodic", "chaotic")
#: Transient (mesh periods) discarded by default: long enough after the jumps at
#: 0.52 and 1.12 for the Poincaré points to settle to < 1e-4 (checked on the sweep).
DEFAULT_TRANSIENT = 1000
#: Averaging length (mesh periods): λ of a torus within ±5e-4 of 0 on the sweep.
DEFAULT_N_PERIODS = 2000
DEFAULT_LYAPUNOV_TOL = 1e-3
DEFAULT_WINDOW = 64
#: Dispersion above which the *dispersion criterion* calls a point chaotic (see
#: :func:`chaos_onset`). On the deterministic sweep (η = 1): periodic orbits < 1e-4,
#: tori 0.004-0.019, chaotic bands 0.001-0.024; Δω noise of variance 5.22e-4 gives
#: noisy periodic orbits a median of ~0.03. 0.02 marks a Poincaré map scattered by
#: about 2 % of its size, what a reader of a bifurcation diagram calls "spread".
DEFAULT_DISPERSION_THRESHOLD = 0.02
_CACHE_VERSION = 1
_MEMO: dict[str, tuple[tuple[float, float], ...]] = {}


@dataclass(frozen=True)
class RegimeResult:
    """The regime at one operating point.

    Attributes:
        regime: "periodic", "quasi-periodic" or "chaotic".
        period: The period in mesh periods for a periodic orbit found with lag ≤ 16,
            else ``None``.
        lyapunov: Largest Lyapunov exponent per unit nondimensional time.
        dispersion: :func:`~.indicators.dispersion` of the last 32 (x13, x14) points
            (the env's window).
        omega: Nominal mesh frequency.
        variance: Var(Δω).
    """

    regime: str
    period: int | None
    lyapunov: float
    dispersion: float
    omega: float = math.nan
    variance: float = 0.0

    def to_json(self) -> dict:
        """The CLI's JSON object: regime, period, lyapunov, dispersion."""
        return {
            "regime": self.regime,
            "period": self.period,
            "lyapunov": float(self.lyapunov),
            "dispersion": float(self.dispersion),
        }


def _decide(lam, pts, variance, lyapunov_tol, period_tol) -> tuple[str, int | None]:
    """The rule of the module docstring, on λ and the window of (x13, x14) points."""
    if lam > lyapunov_tol:
        return "chaotic", None
    p = ind.best_period_nb(pts, ind.DEFAULT_MAX_PERIOD, ind.DEFAULT_FLOOR, period_tol, 0.0)
    if p > 0:
        return "periodic", int(p)
    if lam < -lyapunov_tol:
        if variance > 0.0:
            q = ind.best_period_nb(
                pts, ind.DEFAULT_MAX_PERIOD, ind.DEFAULT_FLOOR, period_tol, 1.5
            )
            return "periodic", (int(q) if q > 0 else None)
        return "periodic", None
    return "quasi-periodic", None


def classify_points(lam: float, xy: np.ndarray, omega: float, variance: float,
                    lyapunov_tol: float, period_tol: float) -> RegimeResult:
    """The rule of the module docstring on λ and a window of Poincaré points.

    ``xy`` is (n, k) C-contiguous: the points' mesh coordinates ((x13, x14) for the
    single pair, (x_a, x_a', x_b, x_b') for the two-stage train); the period is
    searched over all n, the dispersion is that of the last 32.
    """
    regime, period = _decide(float(lam), xy, variance, lyapunov_tol, period_tol)
    disp = float(ind.dispersion_nb(xy[-32:], ind.DEFAULT_MAX_PERIOD, ind.DEFAULT_FLOOR))
    return RegimeResult(regime, period, float(lam), disp, omega, variance)


def _check(variance, transient, n_periods, steps_per_period, lyapunov_tol, period_tol, window):
    variance = v.nonnegative("variance", variance)
    transient = v.integer_at_least("transient", transient, 0)
    n_periods = v.integer_at_least("n_periods", n_periods, 64)
    steps_per_period = v.integer_at_least(
        "steps_per_period", steps_per_period, dyn.MIN_STEPS_PER_PERIOD
    )
    lyapunov_tol = v.nonnegative("lyapunov_tol", lyapunov_tol)
    period_tol = v.nonnegative("period_tol", period_tol)
    window = v.integer_at_least("window", window, 32)
    if window > n_periods:
        raise ValueError(f"`window` must be at most `n_periods` = {n_periods}, got {window}.")
    return variance, transient, n_periods, steps_per_period, lyapunov_tol, period_tol, window


def classify_sweep(
    params: ModelParams | None = None,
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
    """:func:`classify` at every ω of ``omegas``, in parallel (numba prange).

    Each point starts from the zero state and draws its Δω with ``seed`` (the
    same draws as ``classify(params, ω, seed=seed)``, so results are identical).
    ``noise``/``noise_tau`` choose the noise model (:mod:`gear_env.noise`).

    Returns:
        One :class:`RegimeResult` per ω.
    """
    params = _params(params)
    variance, transient, n_periods, steps_per_period, lyapunov_tol, period_tol, window = _check(
        variance, transient, n_periods, steps_per_period, lyapunov_tol, period_tol, window
    )
    lam, pts = lyapunov_sweep(
        params, omegas, variance=variance, seed=seed, transient=transient,
        n_periods=n_periods, steps_per_period=steps_per_period, d0=DEFAULT_D0,
        record=window, noise=noise, noise_tau=noise_tau,
    )
    grid = np.array(omegas, dtype=np.float64).reshape(-1)
    return tuple(
        classify_points(float(lam[i]), np.ascontiguousarray(pts[i][:, dyn.X13 : dyn.X14 + 1]),
                        float(grid[i]), variance, lyapunov_tol, period_tol)
        for i in range(grid.shape[0])
    )


def classify(
    params: ModelParams | None = None,
    omega: float = 1.0,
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
) -> RegimeResult:
    """Classify the motion at mesh frequency ω as periodic, quasi-periodic or chaotic.

    ``classify(params, ω; variance=0, seed=0, transient=1000, n_periods=2000,
    steps_per_period=256, lyapunov_tol=1e-3, period_tol=1e-3, window=64) -> RegimeResult``

    Args:
        params: Model parameters; ``None`` means ``ModelParams()`` (MODEL.md).
        omega: Nominal nondimensional mesh frequency ω > 0.
        variance: Var(Δω), iid per mesh period (MODEL.md). Default 0.
        seed: Seed of the Δω generator. Default 0.
        transient: Mesh periods discarded first. Default 1000.
        n_periods: Mesh periods over which λ is averaged (≥ 64). Default 2000.
        steps_per_period: RK4 steps per mesh period. Default 256.
        lyapunov_tol: |λ| below this counts as zero (see module docstring). Default 1e-3.
        period_tol: Lag ratio counted as a return (:func:`~.indicators.best_period`).
            Default 1e-3.
        window: Poincaré points (x13, x14) searched for a period. Default 64.
        noise: Noise model, "iid-period" (default), "iid-step" or "ou".
        noise_tau: Correlation time of "ou" in mesh periods; None otherwise.

    Returns:
        A :class:`RegimeResult`.

    Raises:
        ValueError: For an invalid argument.

    Example:
        >>> classify(omega=0.7).regime
        'periodic'
    """
    omega = v.positive("omega", omega)
    return classify_sweep(
        params, [omega], variance=variance, seed=seed, transient=transient,
        n_periods=n_periods, steps_per_period=steps_per_period, lyapunov_tol=lyapunov_tol,
        period_tol=period_tol, window=window, noise=noise, noise_tau=noise_tau,
    )[0]


# chaotic_windows refuses larger variances up front: a standard deviation of 1 already
# exceeds the swept ω range (0.46..1.6); the paper's largest level is 0.0522. Beyond it
# the Ω draws reach f_at Ω² ≫ 1 and the sweep would only blow up after minutes of work.
MAX_WINDOW_VARIANCE = 1.0


def cache_dir() -> Path:
    """``$GEAR_ENV_CACHE_DIR``, or ``~/.cache/gear_env``."""
    env = os.environ.get("GEAR_ENV_CACHE_DIR")
    return Path(env) if env else Path.home() / ".cache" / "gear_env"


def _grid(omega_min, omega_max, step) -> np.ndarray:
    omega_min = v.positive("omega_min", omega_min)
    omega_max = v.positive("omega_max", omega_max)
    step = v.positive("step", step)
    if omega_max < omega_min:
        raise ValueError(
            f"`omega_max` must be >= `omega_min` = {omega_min}, got {omega_max}."
        )
    n = int(math.floor((omega_max - omega_min) / step + 1e-9)) + 1
    if n > 100_000:
        raise ValueError(f"`step` gives {n} grid points; expected at most 100000, got {step}.")
    return np.round(omega_min + step * np.arange(n), 12)


def _key(kind: str, params: ModelParams, **inputs) -> str:
    blob = json.dumps(
        {"kind": kind, "version": _CACHE_VERSION, "params": repr(params), **inputs},
        sort_keys=True, default=repr,
    )
    return hashlib.sha256(blob.encode()).hexdigest()[:32]


def _load(key: str):
    if key in _MEMO:
        return _MEMO[key]
    path = cache_dir() / f"windows-{key}.json"
    try:
        data = json.loads(path.read_text())
        value = tuple((float(a), float(b)) for a, b in data["windows"])
    except (OSError, ValueError, KeyError, TypeError):
        return None
    _MEMO[key] = value
    return value


def _store(key: str, value, meta: dict) -> None:
    _MEMO[key] = value
    directory = cache_dir()
    try:
        directory.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=directory, suffix=".tmp")
        with os.fdopen(fd, "w") as fh:
            json.dump({"windows": [list(w) for w in value], **meta}, fh, default=repr)
        os.replace(tmp, directory / f"windows-{key}.json")
    except OSError:
        pass  # an unwritable cache only costs recomputation


def _intervals(grid: np.ndarray, flags: np.ndarray) -> tuple[tuple[float, float], ...]:
    out = []
    start = None
    for i, f in enumerate(flags):
        if f and start is None:
            start = i
        if start is not None and (not f or i == len(flags) - 1):
            end = i if f else i - 1
            out.append((float(grid[start]), float(grid[end])))
            start = None
    return tuple(out)


def chaotic_windows(
    params: ModelParams | None = None,
    *,
    variance: float = 0.0,
    omega_min: float = 0.46,
    omega_max: float = 1.6,
    step: float = 0.01,
    steps_per_period: int = 256,
    seed: int = 0,
    transient: int = DEFAULT_TRANSIENT,
    n_periods: int = DEFAULT_N_PERIODS,
    noise: str = "iid-period",
    noise_tau: float | None = None,
) -> tuple[tuple[float, float], ...]:
    """The ω intervals whose motion is chaotic or quasi-periodic.

    ``chaotic_windows(params; variance=0, omega_min=0.46, omega_max=1.6, step=0.01,
    steps_per_period=256, seed=0, transient=1000, n_periods=2000) -> ((a, b), ...)``

    Classifies every grid point ω = omega_min + i·step with :func:`classify_sweep` and
    merges runs of consecutive non-periodic points into closed intervals ``(a, b)``
    of grid values (a single point gives ``(a, a)``). Memoised in memory and on disk
    (``$GEAR_ENV_CACHE_DIR`` or ``~/.cache/gear_env``), keyed by a hash of every input
    including the parameters.

    Returns:
        Tuple of ``(omega_start, omega_end)`` pairs in increasing order; empty if the
        whole grid is periodic.

    Raises:
        DivergenceError: If a grid point's run blows up (nothing is cached then).
        ValueError: For an invalid argument, or a variance above `MAX_WINDOW_VARIANCE`.
    """
    params = _params(params)
    grid = _grid(omega_min, omega_max, step)
    variance = v.nonnegative("variance", variance)
    if variance > MAX_WINDOW_VARIANCE:
        raise ValueError(
            f"`variance` must be at most {MAX_WINDOW_VARIANCE:g} (a standard deviation above the "
            f"swept ω range; the paper's largest is 0.0522), got {variance!r}."
        )
    steps_per_period = v.integer_at_least(
        "steps_per_period", steps_per_period, dyn.MIN_STEPS_PER_PERIOD
    )
    seed = int(v.integer_at_least("seed", seed, 0))
    inputs = dict(
        variance=variance, grid=[float(g) for g in grid], steps=steps_per_period,
        seed=seed, transient=int(transient), n_periods=int(n_periods),
    )
    if noise != "iid-period":  # the default model keeps its cache keys
        inputs.update(noise=noise, noise_tau=noise_tau)
    key = _key("chaotic_windows", params, **inputs)
    cached = _load(key)
    if cached is not None:
        return cached
    res = classify_sweep(
        params, grid, variance=variance, seed=seed, transient=transient,
        n_periods=n_periods, steps_per_period=steps_per_period, noise=noise, noise_tau=noise_tau,
    )
    flags = np.array([r.regime != "periodic" for r in res])
    value = _intervals(grid, flags)
    if value:
        # Never cache an empty result: it is also what a broken run looks like, and a
        # cached one would be served for good. (A failed sweep raises before this.)
        _store(key, value, {"inputs": inputs, "params": repr(params)})
    return value


@dataclass(frozen=True)
class OnsetResult:
    """Chaos onset: the lowest ω ≥ ``omega_from`` judged chaotic, by two criteria.

    Attributes:
        variance: Var(Δω).
        omega_lyapunov: First ω with λ > lyapunov_tol, refined to ``refine`` (``None``
            if none on the grid).
        omega_dispersion: First ω with dispersion > the threshold (``None`` if none).
        lyapunov_at_onset: λ at ``omega_lyapunov``.
        dispersion_at_onset: Dispersion at ``omega_dispersion``.
    """

    variance: float
    omega_lyapunov: float | None
    omega_dispersion: float | None
    lyapunov_at_onset: float | None
    dispersion_at_onset: float | None

    def as_dict(self) -> dict:
        """Plain dict (for JSON)."""
        return asdict(self)


def _first(grid, values, threshold):
    idx = np.flatnonzero(values > threshold)
    return None if idx.size == 0 else int(idx[0])


def chaos_onset(
    params: ModelParams | None = None,
    *,
    variance: float = 0.0,
    omega_from: float = 0.46,
    omega_max: float = 1.6,
    step: float = 0.01,
    refine: float = 0.001,
    seed: int = 0,
    transient: int = DEFAULT_TRANSIENT,
    n_periods: int = DEFAULT_N_PERIODS,
    steps_per_period: int = 256,
    lyapunov_tol: float = DEFAULT_LYAPUNOV_TOL,
    dispersion_threshold: float = DEFAULT_DISPERSION_THRESHOLD,
    noise: str = "iid-period",
    noise_tau: float | None = None,
) -> OnsetResult:
    """Lowest ω ≥ ``omega_from`` at which the motion is chaotic, by λ and by dispersion.

    ``chaos_onset(params; variance=0, omega_from=0.46, omega_max=1.6, step=0.01,
    refine=0.001, seed=0, ...) -> OnsetResult``

    Scans the grid ``omega_from : step : omega_max``; the first point past a threshold
    is refined on a ``refine`` grid over the preceding step. Two criteria, reported
    side by side: the **Lyapunov** one (λ > ``lyapunov_tol``, the definition of chaos
    used by :func:`classify`) and the **dispersion** one (dispersion of the last 32
    (x13, x14) points > ``dispersion_threshold``: the "scattered Poincaré map" a reader
    of a bifurcation diagram sees, which under noise also counts noisy periodic orbits).

    Returns:
        An :class:`OnsetResult`.

    Raises:
        ValueError: For an invalid argument.
    """
    params = _params(params)
    kw = dict(
        variance=variance, seed=seed, transient=transient, n_periods=n_periods,
        steps_per_period=steps_per_period, lyapunov_tol=lyapunov_tol, noise=noise,
        noise_tau=noise_tau,
    )
    return onset_from_sweep(
        lambda grid: classify_sweep(params, grid, **kw), variance=variance,
        omega_from=omega_from, omega_max=omega_max, step=step, refine=refine,
        lyapunov_tol=lyapunov_tol, dispersion_threshold=dispersion_threshold,
    )


def onset_from_sweep(
    sweep,
    *,
    variance: float,
    omega_from: float,
    omega_max: float,
    step: float,
    refine: float,
    lyapunov_tol: float = DEFAULT_LYAPUNOV_TOL,
    dispersion_threshold: float = DEFAULT_DISPERSION_THRESHOLD,
) -> OnsetResult:
    """:func:`chaos_onset`'s scan and refinement for any system.

    ``sweep(grid) -> sequence of RegimeResult`` classifies an ω grid (the single pair's
    :func:`classify_sweep`, or the two-stage train's
    ``gear_env.analysis.two_stage.classify_sweep``); the rest is :func:`chaos_onset`'s
    rule: the first grid point past each threshold, refined on a ``refine`` grid over the
    preceding step.
    """
    grid = _grid(omega_from, omega_max, step)
    refine = v.positive("refine", refine)
    dispersion_threshold = v.nonnegative("dispersion_threshold", dispersion_threshold)
    res = sweep(grid)
    lam = np.array([r.lyapunov for r in res])
    disp = np.array([r.dispersion for r in res])

    def refined(values, threshold, attr):
        i = _first(grid, values, threshold)
        if i is None:
            return None, None
        if i == 0 or refine >= step:
            return float(grid[i]), float(values[i])
        fine = np.round(np.arange(grid[i - 1] + refine, grid[i] + 0.5 * refine, refine), 12)
        sub = sweep(fine)
        sv = np.array([getattr(r, attr) for r in sub])
        j = _first(fine, sv, threshold)
        if j is None:  # the refinement disagrees at the grid point itself: keep it
            return float(grid[i]), float(values[i])
        return float(fine[j]), float(sv[j])

    w_l, l_l = refined(lam, lyapunov_tol, "lyapunov")
    w_d, d_d = refined(disp, dispersion_threshold, "dispersion")
    return OnsetResult(float(variance), w_l, w_d, l_l, d_d)
