"""The stochastic mesh frequency of MODEL.md, and the optional noise models.

``noise=`` chooses how Δω enters Ω = ω + Δω (MODEL.md, "Stochastic mesh frequency"):

- ``"iid-period"`` (the paper's and the default): Δω_k i.i.d. N(0, variance), one draw
  per mesh period k, held over the period's N RK4 steps. Arrays are (P,).
- ``"iid-step"``: one i.i.d. N(0, variance) draw per RK4 step, so Var(Δω) is given
  *per step* and the phase noise accumulated over a period is about N times smaller.
  Arrays are (P, N): row k holds the N step frequencies of period k.
- ``"ou"``: an Ornstein–Uhlenbeck speed fluctuation with correlation time
  ``noise_tau`` in mesh periods and stationary variance ``variance``, sampled once per
  mesh period by its exact AR(1) discretisation
  Δω_k = ρ Δω_{k−1} + sqrt(1 − ρ²) σ ε_k,  ρ = exp(−1/noise_tau),
  started stationary (Δω_0 = σ ε_0) and held over each period. Arrays are (P,).

The 0.05ω floor (MODEL.md: Ω < 0.05ω is drawn again). For the i.i.d. models the draw
that would put Ω (of the period, or of the step) below 0.05ω is drawn again. For
"ou" the *innovation* ε_k is drawn again, so the process stays Markov, every applied
Ω_k ≥ 0.05ω, and a rejected value never becomes the next period's memory. At the
paper's variances the floor sits ≥ 1.9 standard deviations below ω for ω ≥ 0.46
(0.0522, ω = 0.46) and far below otherwise.

Draws come from a user-seeded ``numpy.random.Generator`` in stream order: the i.i.d.
models take the next accepted normal of ``rng.normal(0, sd)``, exactly as a scalar
loop ``while True: d = rng.normal(0, sd); if ω + d >= 0.05 ω: break`` would; "ou" takes
standard normals ``rng.standard_normal`` in order. With variance 0 nothing is drawn
and the generator is left untouched. Consecutive calls continue one stream, so a run
drawn in blocks equals the run drawn at once (for "ou", pass the previous block's
last Δω as ``state``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from gear_env import _validate as v

MIN_FREQUENCY_FRACTION = 0.05  # MODEL.md: redraw when Ω_k < 0.05 ω
NOISE_MODELS = ("iid-period", "iid-step", "ou")


def check_noise(noise: str, noise_tau) -> tuple[str, float | None]:
    """Validate ``(noise, noise_tau)``: the tau is required by "ou" and refused otherwise.

    Returns:
        ``(noise, noise_tau)`` with ``noise_tau`` a float for "ou", else None.

    Raises:
        ValueError: For an unknown model, a missing or non-positive tau for "ou", or a
            tau given with another model.
    """
    v.choice("noise", noise, NOISE_MODELS)
    if noise == "ou":
        if noise_tau is None:
            raise ValueError(
                "`noise_tau` must be a correlation time > 0 (mesh periods) for noise='ou', got None."
            )
        return noise, v.positive("noise_tau", noise_tau)
    if noise_tau is not None:
        raise ValueError(
            f"`noise_tau` is only used by noise='ou'; expected None with noise={noise!r}, got {noise_tau!r}."
        )
    return noise, None


def _iid(rng: np.random.Generator, sd: float, floor: float, n: int) -> np.ndarray:
    out = np.empty(n)
    filled = 0
    while filled < n:
        # Consecutive blocks continue one stream, so skipping the rejected values of
        # each block, in order, is exactly the scalar redraw loop.
        block = rng.normal(0.0, sd, size=n - filled)
        good = block[block >= floor]
        out[filled : filled + good.shape[0]] = good
        filled += good.shape[0]
    return out


@njit(cache=True)
def ou_next_nb(z, pos, prev, rho, a, sd, floor):
    """The next accepted OU value from the standard normals ``z[pos:]`` (numba).

    Returns ``(d, pos)``: d = σ z (stationary start, ``prev`` NaN) or ρ prev + a z,
    skipping (drawing again) the innovations that put Δω below ``floor``; ``d`` is NaN
    when ``z`` runs out first (``pos`` then unchanged: refill and call again). The one
    place the OU recursion is written, for `draw_delta_omega` and the env's step.
    """
    p = pos
    while p < z.shape[0]:
        d = sd * z[p] if math.isnan(prev) else rho * prev + a * z[p]
        p += 1
        if d >= floor:
            return d, p
    return math.nan, pos


@njit(cache=True)
def _ou_fill(z, out, filled, prev, rho, a, sd, floor):
    # Consume the standard normals z in order; a value below the floor is skipped (its
    # innovation is drawn again). prev is NaN before the first (stationary) value.
    pos = 0
    while filled < out.shape[0]:
        d, p = ou_next_nb(z, pos, prev, rho, a, sd, floor)
        if math.isnan(d):
            break
        out[filled] = d
        filled += 1
        prev = d
        pos = p
    return filled, prev


def _ou(rng, sd, floor, n, tau, state):
    rho = math.exp(-1.0 / tau)
    a = sd * math.sqrt(-math.expm1(-2.0 / tau))  # sqrt(1 − ρ²) σ, accurate for large τ
    out = np.empty(n)
    filled = 0
    prev = math.nan if state is None else float(state)
    while filled < n:
        # Exactly n − filled normals: each is accepted or rejected, none is left over.
        filled, prev = _ou_fill(rng.standard_normal(n - filled), out, filled, prev, rho, a, sd, floor)
    return out


def draw_delta_omega(
    rng: np.random.Generator,
    omega: float,
    variance: float,
    n: int,
    *,
    noise: str = "iid-period",
    noise_tau: float | None = None,
    steps_per_period: int | None = None,
    state: float | None = None,
) -> np.ndarray:
    """Draw the frequency disturbances Δω for n mesh periods.

    Args:
        rng: The generator all draws come from.
        omega: The nominal mesh frequency ω (> 0).
        variance: Var(Δω) (>= 0): per period ("iid-period"), per RK4 step
            ("iid-step") or stationary ("ou"). The standard deviation is sqrt(variance).
        n: How many mesh periods.
        noise: "iid-period" (default), "iid-step" or "ou" (module docstring).
        noise_tau: Correlation time of "ou" in mesh periods (> 0); None otherwise.
        steps_per_period: N, RK4 steps per period; required by "iid-step".
        state: "ou" only: the Δω of the period before the first, to continue a run
            drawn in blocks; None starts from the stationary distribution.

    Returns:
        (n,) float64 array of Δω_k, or (n, N) for "iid-step"; every ω + Δω >= 0.05 ω.
    """
    omega = v.positive("omega", omega)
    variance = v.nonnegative("variance", variance)
    n = v.integer_at_least("n", n, 0)
    noise, noise_tau = check_noise(noise, noise_tau)
    shape: tuple[int, ...] = (n,)
    if noise == "iid-step":
        if steps_per_period is None:
            raise ValueError("`steps_per_period` must be given for noise='iid-step', got None.")
        shape = (n, v.integer_at_least("steps_per_period", steps_per_period, 1))
    if state is not None and noise != "ou":
        raise ValueError(
            f"`state` is only used by noise='ou'; expected None with noise={noise!r}, got {state!r}."
        )
    if variance == 0.0 or n == 0:
        return np.zeros(shape)
    sd = math.sqrt(variance)
    floor = (MIN_FREQUENCY_FRACTION - 1.0) * omega  # Δω below this is drawn again
    if noise == "ou":
        if state is not None:
            state = v.finite("state", state)
        return _ou(rng, sd, floor, n, noise_tau, state)
    return _iid(rng, sd, floor, math.prod(shape)).reshape(shape)


def mesh_frequencies(
    omega: float,
    variance: float,
    n: int,
    rng: np.random.Generator | None = None,
    *,
    noise: str = "iid-period",
    noise_tau: float | None = None,
    steps_per_period: int | None = None,
) -> np.ndarray:
    """Return Ω = ω + Δω for n mesh periods (ω itself when variance is 0).

    (n,) for "iid-period" and "ou", (n, N) for "iid-step" (N = ``steps_per_period``).
    Every kernel entry point (``gear_env.dynamics.period_map`` and the analysis) accepts
    both shapes.
    """
    if rng is None and float(variance) != 0.0:
        raise ValueError("`rng` must be a numpy Generator when `variance` > 0, got None.")
    d = draw_delta_omega(rng, omega, variance, n, noise=noise, noise_tau=noise_tau,
                         steps_per_period=steps_per_period)
    return float(omega) + d


def period_durations(omegas: np.ndarray) -> np.ndarray:
    """Nondimensional duration of each mesh period: 2π/Ω_k, or Σ_s 2π/(N Ω_ks) for (P, N)."""
    om = np.asarray(omegas, dtype=np.float64)
    if om.ndim == 1:
        return 2.0 * np.pi / om
    return (2.0 * np.pi / (om * om.shape[1])).sum(axis=1)  # the kernel's h, summed
