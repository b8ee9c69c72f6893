"""Bifurcation (orbit) diagrams over ω or any model parameter.

``bifurcation(params, values; parameter="omega", direction="up", fresh=False, ...)
-> BifurcationResult``

Shaped like ChaosTools' ``orbitdiagram(ds, i, p_index, pvalues; n, Ttr, u0)``: at each
parameter value the Poincaré map (θ ≡ 0) is iterated ``transient`` periods and the next
``n_points`` points are kept.

* Continuation (``fresh=False``, the default): the state is carried from one value to
  the next, starting from ``u0`` (zero if ``None``) at the first value of the sweep.
  ``direction="up"`` sweeps increasing values, ``"down"`` decreasing, ``"both"`` runs the
  two in parallel, so jumps and hysteresis show.
* Fresh starts (``fresh=True``): every value starts from ``u0``; all values run in
  parallel through ``gear_env.dynamics.period_map_batch``.

Under noise every value draws its Δω sequence from a fresh ``default_rng(seed)``
(common random numbers, as in :func:`~.lyapunov.lyapunov_sweep`), so the diagram is
not made rough by different noise at neighbouring values.

A value whose run diverges (non-finite state or |x| > 1e3, ``_validate.DIVERGENCE_LIMIT``)
does not fail the sweep: its points are NaN, it is flagged in
``BifurcationResult.diverged``, and a continuation restarts from ``u0`` at the next value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numba import njit, prange

from gear_env import _validate as v
from gear_env import dynamics as dyn
from gear_env.analysis.lyapunov import _params, _state
from gear_env.noise import check_noise, mesh_frequencies
from gear_env.params import ModelParams

DIRECTIONS = ("up", "down", "both")
# One mesh period for a scalar Ω_k or an (N,) row of step Ω's (noise="iid-step").
_rk4_period = dyn.period_nb
_LIMIT = v.DIVERGENCE_LIMIT


@njit(cache=True)
def _continuation(x, x0, omegas, coefs, tab, n_steps, transient, out):
    """Carry ``x`` through the values in order: omegas (W, T+N), coefs (W, NC).

    After a value whose state left |x| ≤ `_LIMIT` (or became NaN), ``x`` restarts from
    ``x0``, so one diverged value does not poison the rest of the sweep.
    """
    k1 = np.empty(14)
    k2 = np.empty(14)
    k3 = np.empty(14)
    k4 = np.empty(14)
    tmp = np.empty(14)
    n_keep = out.shape[1]
    for w in range(omegas.shape[0]):
        for k in range(omegas.shape[1]):
            _rk4_period(x, coefs[w], tab, omegas[w, k], n_steps, k1, k2, k3, k4, tmp)
            if k >= transient:
                j = k - transient
                if j < n_keep:
                    out[w, j] = x
        bad = False
        for i in range(14):
            if not abs(x[i]) <= _LIMIT:  # also true for NaN
                bad = True
        if bad:
            for i in range(14):
                x[i] = x0[i]


@njit(cache=True, parallel=True)
def _continuation_batch(X, x0, omegas, coefs, tab, n_steps, transient, out):
    """Run :func:`_continuation` for every sweep (direction) d in parallel."""
    for d in prange(X.shape[0]):
        _continuation(X[d], x0, omegas[d], coefs[d], tab, n_steps, transient, out[d])


@dataclass(frozen=True)
class BifurcationResult:
    """A bifurcation diagram.

    Attributes:
        parameter: Name of the swept parameter ("omega" or a ModelParams field).
        values: (W,) parameter values, increasing.
        up: (W, n_points, 14) points of the upward sweep (or of the fresh starts), or None.
        down: (W, n_points, 14) points of the downward sweep, stored in increasing
            value order like ``values``, or None.
        direction: "up", "down", "both" (continuation) or "fresh".
        omega: ω when another parameter is swept, else NaN.
        variance: Var(Δω).
        seed: Noise seed.
        meta: Other inputs (transient, steps per period, μ), for the saved file.
        diverged: (W,) True where a run (any direction) diverged at that value; its
            points are NaN. All False when none did.
    """

    parameter: str
    values: np.ndarray
    up: np.ndarray | None
    down: np.ndarray | None
    direction: str
    omega: float
    variance: float
    seed: int
    meta: dict = field(default_factory=dict)
    diverged: np.ndarray | None = None

    @property
    def n_diverged(self) -> int:
        """How many values diverged (their points are NaN)."""
        return 0 if self.diverged is None else int(np.count_nonzero(self.diverged))

    def save(self, path) -> Path:
        """Write the diagram to ``path`` as ``.npz`` (``np.load`` reads it back)."""
        path = Path(path)
        data = {
            "parameter": np.array(self.parameter),
            "values": self.values,
            "direction": np.array(self.direction),
            "omega": np.array(self.omega),
            "variance": np.array(self.variance),
            "seed": np.array(self.seed),
        }
        for k, val in self.meta.items():
            data[f"meta_{k}"] = np.array(val)
        if self.up is not None:
            data["up"] = self.up
        if self.down is not None:
            data["down"] = self.down
        if self.diverged is not None:
            data["diverged"] = self.diverged
        try:
            np.savez_compressed(path, **data)
        except OSError as exc:
            raise ValueError(f"`data` path {str(path)!r} cannot be written: {exc.strerror}.") from None
        return path if path.suffix == ".npz" else path.with_suffix(path.suffix + ".npz")


def _values(values) -> np.ndarray:
    try:
        arr = np.array(values, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"`values` must be an array of numbers, got {values!r}.") from None
    if arr.shape[0] < 1 or not np.all(np.isfinite(arr)):
        raise ValueError(f"`values` must be a non-empty array of finite numbers, got {arr!r}.")
    if np.any(np.diff(arr) <= 0):
        raise ValueError("`values` must be strictly increasing, got an unsorted or repeated grid.")
    return arr


def bifurcation(
    params: ModelParams | None = None,
    values=(),
    *,
    parameter: str = "omega",
    omega: float = 1.0,
    variance: float = 0.0,
    seed: int = 0,
    transient: int = 300,
    n_points: int = 100,
    steps_per_period: int = 256,
    direction: str = "up",
    fresh: bool = False,
    u0=None,
    progress: bool = False,
    noise: str = "iid-period",
    noise_tau: float | None = None,
) -> BifurcationResult:
    """Bifurcation diagram of the Poincaré map over ``values`` of ``parameter``.

    ``bifurcation(params, values; parameter="omega", omega=1.0, variance=0, seed=0,
    transient=300, n_points=100, steps_per_period=256, direction="up", fresh=False,
    u0=None, progress=False) -> BifurcationResult``

    Args:
        params: Model parameters; ``None`` means ``ModelParams()``.
        values: Strictly increasing parameter values (W,).
        parameter: "omega" (the mesh frequency) or a numeric ModelParams field or
            scalar name accepted by ``ModelParams.replace`` (e.g. "mu", "f_m", "xi71").
        omega: The mesh frequency when ``parameter`` is not "omega". Default 1.0.
        variance: Var(Δω). Default 0.
        seed: Noise seed. Default 0.
        transient: Mesh periods dropped at each value. Default 300 (continuation
            starts close to the previous attractor; use more with ``fresh``).
        n_points: Poincaré points kept per value. Default 100.
        steps_per_period: RK4 steps per mesh period. Default 256.
        direction: "up", "down" or "both" (continuation only). Default "up".
        fresh: Start every value from ``u0`` instead of carrying the state. Default False.
        u0: Initial state (14,); ``None`` is zero.
        progress: Show a tqdm progress bar (over blocks of values). Default False.
        noise: Noise model, "iid-period" (default), "iid-step" or "ou"
            (:mod:`gear_env.noise`).
        noise_tau: Correlation time of "ou" in mesh periods; None otherwise.

    Returns:
        A :class:`BifurcationResult`.

    Raises:
        ValueError: For an invalid argument.
    """
    params = _params(params)
    grid = _values(values)
    parameter = str(parameter)
    variance = v.nonnegative("variance", variance)
    transient = v.integer_at_least("transient", transient, 0)
    n_points = v.integer_at_least("n_points", n_points, 1)
    steps = v.integer_at_least("steps_per_period", steps_per_period, dyn.MIN_STEPS_PER_PERIOD)
    direction = v.choice("direction", direction, DIRECTIONS)
    x0 = _state("u0", u0)
    tab = dyn.mesh_tables(params, steps)
    n_total = transient + n_points
    if parameter == "omega":
        if np.any(grid <= 0):
            raise ValueError(f"`values` of omega must be > 0, got {grid.min()!r}.")
        omega_fixed = math.nan
        coefs = np.repeat(params.pack()[None, :], grid.shape[0], axis=0)
        noms = grid
    else:
        omega_fixed = v.positive("omega", omega)
        rows = []
        for val in grid:
            p = params.replace(**{parameter: float(val)})
            if not np.array_equal(dyn.mesh_tables(p, steps), tab):
                raise ValueError(
                    f"`parameter` must not change the mesh tables (geometry, stiffness, phi), "
                    f"got {parameter!r}."
                )
            rows.append(p.pack())
        coefs = np.array(rows)
        noms = np.full(grid.shape[0], omega_fixed)
    noise, noise_tau = check_noise(noise, noise_tau)
    om = np.empty((grid.shape[0], n_total) + ((steps,) if noise == "iid-step" else ()))
    for i, w in enumerate(noms):
        om[i] = mesh_frequencies(float(w), variance, n_total, np.random.default_rng(seed),
                                 noise=noise, noise_tau=noise_tau, steps_per_period=steps)

    up = down = None
    bar = _bar(progress, grid.shape[0], f"bifurcation {parameter}")
    # Blocks of values, so the progress bar moves; the state is carried across blocks.
    # A multiple of the kernel's SIMD width, so fresh starts fill every lane.
    block = max(1, min(grid.shape[0], 6 * dyn.LANES))
    if fresh:
        up = np.empty((grid.shape[0], n_points, 14))
        for s in range(0, grid.shape[0], block):
            e = min(grid.shape[0], s + block)
            up[s:e] = dyn.period_map_batch(
                np.repeat(x0[None, :], e - s, axis=0), om[s:e], coefs[s:e], tab, steps,
                record=n_points,
            )
            bar.update(e - s)
        bar.close()
        diverged = _mark_diverged(up)
        return BifurcationResult(parameter, grid, up, None, "fresh", omega_fixed, variance,
                                 int(seed), _meta(transient, steps, params), diverged)
    dirs = ["up", "down"] if direction == "both" else [direction]
    order = {"up": np.arange(grid.shape[0]), "down": np.arange(grid.shape[0])[::-1]}
    X = np.repeat(x0[None, :], len(dirs), axis=0)
    out = np.empty((len(dirs), grid.shape[0], n_points, 14))
    for s in range(0, grid.shape[0], block):
        e = min(grid.shape[0], s + block)
        idx = [order[d][s:e] for d in dirs]
        om_b = np.ascontiguousarray(np.stack([om[i] for i in idx]))
        co_b = np.ascontiguousarray(np.stack([coefs[i] for i in idx]))
        res = np.empty((len(dirs), e - s, n_points, 14))
        _continuation_batch(X, x0, om_b, co_b, tab, steps, transient, res)
        for j, i in enumerate(idx):
            out[j, i] = res[j]
        bar.update(e - s)
    bar.close()
    diverged = np.zeros(grid.shape[0], dtype=bool)
    for j, d in enumerate(dirs):
        diverged |= _mark_diverged(out[j])
        if d == "up":
            up = out[j]
        else:
            down = out[j]
    return BifurcationResult(parameter, grid, up, down, direction, omega_fixed, variance,
                             int(seed), _meta(transient, steps, params), diverged)


def _mark_diverged(points: np.ndarray) -> np.ndarray:
    """(W,) mask of values whose points left |x| ≤ 1e3; their points become NaN in place."""
    bad = np.any(v.bad_rows(points), axis=1)
    points[bad] = np.nan
    return bad


def _meta(transient: int, steps: int, params: ModelParams) -> dict:
    return {"transient": transient, "steps_per_period": steps, "mu": params.mu,
            "params": repr(params), "model": params.model_label}


class _NoBar:
    def update(self, n: int) -> None:
        """Do nothing."""

    def close(self) -> None:
        """Do nothing."""


def _bar(progress: bool, total: int, desc: str):
    if not progress:
        return _NoBar()
    try:
        from tqdm.auto import tqdm
    except ImportError:  # tqdm is optional: no bar
        return _NoBar()
    return tqdm(total=total, desc=desc, unit="pt", leave=False)
