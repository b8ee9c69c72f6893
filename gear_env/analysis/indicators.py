"""Chaos indicators computed from a window of Poincaré points.

The dispersion indicator is the env's reward signal and the regime classifier's
periodicity test, so it is written as an ``@njit`` core (:func:`dispersion_nb`,
:func:`period_ratios_nb`) that other numba code can call, with thin validating
Python wrappers (:func:`dispersion`, :func:`best_period`).

The formula
-----------
For Poincaré points ``x_0 .. x_{n-1}`` (rows of an ``(n, d)`` array) define

    R_p = sqrt( mean_{k=0..n-p-1} |x_{k+p} - x_k|² )      (return distance at lag p)
    S   = sqrt( mean_k |x_k - x̄|² )                        (spread about the mean x̄)
    M   = sqrt( mean_k |x_k|² )                            (size of the points, ≥ S)

    D = min_{p = 1..P'} R_p / (√2 · S + η · M),   P' = min(max_period, n // 2)

with Euclidean norms over the ``d`` coordinates and ``η = floor`` (default 1).

* Period-p orbit, p ≤ P': ``R_p = 0`` exactly, so ``D = 0``.
* Independent random points about the origin: ``E R_p² = 2 S²`` and ``M = S``, so
  ``D ≈ √2 / (√2 + η) ≈ 0.59`` (a little less: minimum over p); with an offset, less.
* Range: ``R_p ≤ 2 S sqrt(n / (n - p))`` (triangle inequality) and ``M ≥ S``, hence
  ``0 ≤ D ≤ 2 sqrt(n / (n - 1)) / (√2 + η)``, i.e. ``[0, 0.84]`` for n = 32, η = 1.
* Unit-free: ``D(c · x) = D(x)`` for any scale c > 0 (every term is a length).
* The floor ``η M`` handles the period-1 case and makes ``D`` noise-aware. At a fixed
  point both ``R_1`` and ``S`` vanish, and under Δω noise the points form a cloud of
  size σ for which the pure ratio ``R_1 / (√2 S)`` is O(1) whatever σ is, as large as
  for chaos. Measured against the size of the points, the cloud gives
  ``D ≈ √2 σ / (√2 σ + η M)``, which is small while σ ≪ M. In gear_env's states
  ``M`` is the distance from the centre of the backlash gap, ≈ b = 1 whenever the
  teeth are in contact, so ``D`` is essentially the return distance in units of the
  backlash. η = 1 was chosen on the model's ω sweep 0.46..1.6 (step 0.01, 500 + 1000
  periods, seed 0, chaos = λ > 1e-3): the probability that a chaotic point has a larger
  ``D`` than a non-chaotic one is 0.90, 0.89, 0.74, 0.61 at variances 1e-5, 5.22e-5,
  5.22e-4, 5.22e-3 with η = 1, against 0.41, 0.33, 0.28, 0.09 with η = 0.05 and
  0.28, 0.29, 0.20, 0.09 with η = 0 (the pure ratio ranks noise *above* chaos). A
  periodic orbit still gives exactly 0. Limits: this model's chaotic attractors are
  thin bands that return within ~2 % of their size after 4, 8 or 16 periods
  (``D`` ≈ 0.001-0.025 deterministic), so at the paper's larger variances a noisy
  periodic orbit can reach the same ``D``; use the Lyapunov exponent
  (:mod:`gear_env.analysis.regime`) to tell them apart. ``floor=0`` gives the pure,
  translation-invariant ratio.

The window should contain two repetitions of the longest period sought (``n ≥ 2 P``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from gear_env import _validate as v

#: Default η of the floor ``η · M`` in the denominator (see module docstring).
DEFAULT_FLOOR = 1.0
#: Default longest period tested.
DEFAULT_MAX_PERIOD = 16
#: Default tolerance of :func:`best_period` on the lag ratio ``R_p / (√2 S + η M)``.
DEFAULT_PERIOD_TOL = 1e-3


@njit(cache=True)
def period_ratios_nb(points, max_period, floor, out):
    """Fill ``out[p-1] = R_p / (√2 S + η M)`` for p = 1..P' and return P' (njit).

    Args:
        points: ``(n, d)`` float64 array of Poincaré points.
        max_period: Longest lag P tested; capped at ``n // 2``.
        floor: η, the floor fraction of the points' size M.
        out: float64 work array of length ≥ P'; entries past P' are untouched.

    Returns:
        P' = min(max_period, n // 2), the number of lags written (0 if n < 2).
    """
    n = points.shape[0]
    d = points.shape[1]
    pmax = min(max_period, n // 2)
    if pmax < 1:
        return 0
    # Mean, spread S and size M in one pass over the window.
    s2 = 0.0
    m2 = 0.0
    for j in range(d):
        mean = 0.0
        for k in range(n):
            mean += points[k, j]
        mean /= n
        for k in range(n):
            x = points[k, j]
            dx = x - mean
            s2 += dx * dx
            m2 += x * x
    denom = math.sqrt(2.0) * math.sqrt(s2 / n) + floor * math.sqrt(m2 / n)
    if denom <= 0.0:
        # All points are exactly at the origin: a fixed point, every lag returns.
        for p in range(pmax):
            out[p] = 0.0
        return pmax
    # Four lags at a time: four independent sums (each in its own order, k ascending, j
    # inner, as one lag alone) keep the FP adder busy instead of waiting on one chain of
    # dependent additions; the env's step pays this per env and step (issue 12).
    p = 1
    while p + 3 <= pmax:
        r0 = 0.0
        r1 = 0.0
        r2 = 0.0
        r3 = 0.0
        m = n - p - 3
        for k in range(m):
            for j in range(d):
                x = points[k, j]
                d0 = points[k + p, j] - x
                d1 = points[k + p + 1, j] - x
                d2 = points[k + p + 2, j] - x
                d3 = points[k + p + 3, j] - x
                r0 += d0 * d0
                r1 += d1 * d1
                r2 += d2 * d2
                r3 += d3 * d3
        for k in range(m, n - p):  # the longer lags' last terms, in order
            for j in range(d):
                x = points[k, j]
                d0 = points[k + p, j] - x
                r0 += d0 * d0
                if k < m + 2:
                    d1 = points[k + p + 1, j] - x
                    r1 += d1 * d1
                if k < m + 1:
                    d2 = points[k + p + 2, j] - x
                    r2 += d2 * d2
        out[p - 1] = math.sqrt(r0 / (n - p)) / denom
        out[p] = math.sqrt(r1 / (n - p - 1)) / denom
        out[p + 1] = math.sqrt(r2 / (n - p - 2)) / denom
        out[p + 2] = math.sqrt(r3 / (n - p - 3)) / denom
        p += 4
    for q in range(p, pmax + 1):
        r = 0.0
        for k in range(n - q):
            for j in range(d):
                dx = points[k + q, j] - points[k, j]
                r += dx * dx
        out[q - 1] = math.sqrt(r / (n - q)) / denom
    return pmax


@njit(cache=True)
def _ratios_and_min(points, max_period, floor):
    # The lag ratios R_p / (√2 S + η M) for p = 1..min(P, n // 2), and their minimum
    # (0.0 with no lag to test, i.e. fewer than 2 points).
    pmax = min(max_period, points.shape[0] // 2)
    ratios = np.empty(max(pmax, 0))
    if pmax < 1:
        return ratios, 0.0
    period_ratios_nb(points, max_period, floor, ratios)
    best = ratios[0]
    for p in range(1, pmax):
        if ratios[p] < best:
            best = ratios[p]
    return ratios, best


@njit(cache=True)
def dispersion_nb(points, max_period, floor):
    """Dispersion ``D`` of a window of Poincaré points (njit core, no validation).

    Args:
        points: ``(n, d)`` float64 array, C-contiguous or not.
        max_period: Longest lag P tested (capped at ``n // 2``).
        floor: η of the floor ``η · M``.

    Returns:
        ``min_p R_p / (√2 S + η M)``; 0.0 for fewer than 2 points.
    """
    _, best = _ratios_and_min(points, max_period, floor)
    return best


@njit(cache=True)
def best_period_nb(points, max_period, floor, tol, rel_tol):
    """Smallest lag p whose ratio is ≤ max(tol, rel_tol · min ratio), or 0 (njit core)."""
    ratios, best = _ratios_and_min(points, max_period, floor)
    threshold = max(tol, rel_tol * best)
    for p in range(ratios.shape[0]):
        if ratios[p] <= threshold:
            return p + 1
    return 0


def _as_points(points) -> np.ndarray:
    try:
        arr = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(
            f"`points` must be an (n, d) array of numbers, got {type(points).__name__}."
        ) from None
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2 or arr.shape[0] < 2 or arr.shape[1] < 1:
        raise ValueError(
            f"`points` must be an (n, d) array with n >= 2 points, got shape {arr.shape}."
        )
    if not np.all(np.isfinite(arr)):
        raise ValueError("`points` must be finite, got NaN or infinite entries.")
    return arr


def _options(max_period, floor) -> tuple[int, float]:
    return v.integer_at_least("max_period", max_period, 1), v.nonnegative("floor", floor)


def dispersion(
    points, *, max_period: int = DEFAULT_MAX_PERIOD, floor: float = DEFAULT_FLOOR
) -> float:
    """Dispersion of a window of Poincaré points: ≈ 0 if periodic, O(1) if chaotic.

    ``dispersion(points; max_period=16, floor=1) -> D``

    ``D = min_{p=1..P'} R_p / (√2 S + η M)``, where ``R_p`` is the RMS distance between
    points p steps apart, ``S`` the RMS spread about the mean, ``M`` the RMS size of the
    points, ``η = floor`` and ``P' = min(max_period, n // 2)``. See the module docstring
    for the derivation; ``0 ≤ D ≤ 2√(n/(n-1))/(√2+η)``, ``D = 0`` for a period-p orbit with
    p ≤ P', ``D ≈ 0.59`` for independent random points about the origin.

    Args:
        points: ``(n, d)`` array of Poincaré points, ``n ≥ 2`` (a 1-D array is one
            coordinate). For the env: the last ~32 (x13, x14) points.
        max_period: Longest period tested, P. Default 16.
        floor: η, the floor as a fraction of the points' RMS size; makes a noisy
            fixed point read as periodic. Default 1; 0 gives the pure ratio.

    Returns:
        The dispersion D as a float, in ``[0, 2√(n/(n-1))/(√2+η)]`` (``[0, 0.84]`` for
        n = 32 and the default η).

    Raises:
        ValueError: For a malformed ``points`` array or invalid options.

    Example:
        >>> import numpy as np
        >>> pts = np.tile([[1.0, 0.2], [1.5, -0.1]], (16, 1))   # period 2
        >>> dispersion(pts)
        0.0
    """
    arr = _as_points(points)
    max_period, floor = _options(max_period, floor)
    return float(dispersion_nb(arr, max_period, floor))


def best_period(
    points,
    *,
    max_period: int = DEFAULT_MAX_PERIOD,
    floor: float = DEFAULT_FLOOR,
    tol: float = DEFAULT_PERIOD_TOL,
    rel_tol: float = 0.0,
) -> int | None:
    """Smallest period p ≤ P' whose lag ratio ``R_p / (√2 S + η M)`` is at most ``tol``.

    With ``rel_tol > 0`` the threshold is ``max(tol, rel_tol · min_p ratio_p)``.

    ``best_period(points; max_period=16, floor=1, tol=1e-3, rel_tol=0) -> p or None``

    Args:
        points: ``(n, d)`` array of Poincaré points, ``n ≥ 2``.
        max_period: Longest period tested, P (capped at ``n // 2``). Default 16.
        floor: η as in :func:`dispersion`. Default 1.
        tol: Largest ratio still counted as a return. Default 1e-3: the points return
            to within 0.1 % of the attractor's scale (deterministic periodic orbits of
            the gear give < 1e-4, its tori > 3e-3).
        rel_tol: Also accept any lag within ``rel_tol`` times the best lag's ratio.
            0 (default) for clean orbits; about 1.5 for a noisy periodic orbit, whose
            lags all have ratios of the noise's size and whose true period is the
            smallest lag near the minimum.

    Returns:
        The period as an int, or ``None`` if no lag up to P' returns within ``tol``.

    Raises:
        ValueError: For a malformed ``points`` array or invalid options.

    Example:
        >>> import numpy as np
        >>> best_period(np.tile([[0.0], [1.0], [3.0]], (8, 1)))
        3
    """
    arr = _as_points(points)
    max_period, floor = _options(max_period, floor)
    tol = v.nonnegative("tol", tol)
    rel_tol = v.nonnegative("rel_tol", rel_tol)
    p = int(best_period_nb(arr, max_period, floor, tol, rel_tol))
    return p if p > 0 else None
