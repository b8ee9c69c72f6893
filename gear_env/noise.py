"""The stochastic mesh frequency of MODEL.md.

Ω_k = ω + Δω_k, with Δω_k i.i.d. N(0, variance) for each mesh period k. A draw with
Ω_k < 0.05 ω is drawn again. Draws come from a user-seeded ``numpy.random.Generator``
in stream order: period k takes the next accepted normal of the stream, exactly as a
scalar loop ``while True: d = rng.normal(0, sd); if ω + d >= 0.05 ω: break`` would.
With variance 0 nothing is drawn and the generator is left untouched.
"""

from __future__ import annotations

import math

import numpy as np

from gear_env import _validate as v

MIN_FREQUENCY_FRACTION = 0.05  # MODEL.md: redraw when Ω_k < 0.05 ω


def draw_delta_omega(rng: np.random.Generator, omega: float, variance: float, n: int) -> np.ndarray:
    """Draw the frequency disturbances Δω_1 .. Δω_n.

    Args:
        rng: The generator all draws come from.
        omega: The nominal mesh frequency ω (> 0).
        variance: Var(Δω) (>= 0). The standard deviation is sqrt(variance).
        n: How many mesh periods.

    Returns:
        (n,) float64 array of Δω_k, each with ω + Δω_k >= 0.05 ω.
    """
    omega = v.positive("omega", omega)
    variance = v.nonnegative("variance", variance)
    n = v.integer_at_least("n", n, 0)
    if variance == 0.0 or n == 0:
        return np.zeros(n)
    sd = math.sqrt(variance)
    floor = (MIN_FREQUENCY_FRACTION - 1.0) * omega  # Δω below this is redrawn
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


def mesh_frequencies(
    omega: float, variance: float, n: int, rng: np.random.Generator | None = None
) -> np.ndarray:
    """Return Ω_k = ω + Δω_k for n mesh periods (ω itself when variance is 0)."""
    if rng is None and float(variance) != 0.0:
        raise ValueError("`rng` must be a numpy Generator when `variance` > 0, got None.")
    d = draw_delta_omega(rng, omega, variance, n)
    return float(omega) + d
