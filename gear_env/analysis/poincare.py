"""Poincaré (stroboscopic) sections at θ ≡ 0 (mod 2π).

``poincare_section(params, ω; variance, seed, transient, n_points, steps_per_period, u0)
-> PoincareSection``

Point k is the state at the end of mesh period k (MODEL.md), computed by the kernel's
RK4 period map ``gear_env.dynamics.period_map``. The first ``transient`` periods are
integrated and dropped.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gear_env import _validate as v
from gear_env import divergence
from gear_env import dynamics as dyn
from gear_env.analysis.lyapunov import _params, _state
from gear_env.noise import mesh_frequencies
from gear_env.params import ModelParams


@dataclass(frozen=True)
class PoincareSection:
    """Poincaré points at one operating point.

    Attributes:
        points: (n_points, 14) states at θ ≡ 0 after the transient.
        omegas: (n_points,) the mesh frequencies Ω_k of the recorded periods.
        final_state: (14,) the last point (to continue from).
        omega: Nominal ω.
        variance: Var(Δω).
    """

    points: np.ndarray
    omegas: np.ndarray
    final_state: np.ndarray
    omega: float
    variance: float


def poincare_section(
    params: ModelParams | None = None,
    omega: float = 1.0,
    *,
    variance: float = 0.0,
    seed: int = 0,
    transient: int = 500,
    n_points: int = 500,
    steps_per_period: int = 256,
    u0=None,
    noise: str = "iid-period",
    noise_tau: float | None = None,
) -> PoincareSection:
    """Stroboscopic Poincaré points at mesh frequency ω, after a transient.

    ``poincare_section(params, ω; variance=0, seed=0, transient=500, n_points=500,
    steps_per_period=256, u0=None) -> PoincareSection``

    Args:
        params: Model parameters; ``None`` means ``ModelParams()``.
        omega: Nominal nondimensional mesh frequency ω > 0.
        variance: Var(Δω), iid per mesh period. Default 0.
        seed: Seed of the Δω generator. Default 0.
        transient: Mesh periods integrated and dropped. Default 500.
        n_points: Points recorded. Default 500.
        steps_per_period: RK4 steps per mesh period. Default 256.
        u0: Initial state (14,) at θ = 0; ``None`` is zero (MODEL.md).
        noise: Noise model, "iid-period" (default), "iid-step" or "ou"
            (:mod:`gear_env.noise`); ``omegas`` of the result is then (P, N) for "iid-step".
        noise_tau: Correlation time of "ou" in mesh periods; None otherwise.

    Returns:
        A :class:`PoincareSection`.

    Raises:
        DivergenceError: If the run blows up (non-finite or |x| > 1e3), with its period.
        ValueError: For an invalid argument.
    """
    params = _params(params)
    omega = v.positive("omega", omega)
    variance = v.nonnegative("variance", variance)
    transient = v.integer_at_least("transient", transient, 0)
    n_points = v.integer_at_least("n_points", n_points, 1)
    x0 = _state("u0", u0)
    om = mesh_frequencies(omega, variance, transient + n_points, np.random.default_rng(seed),
                          noise=noise, noise_tau=noise_tau, steps_per_period=steps_per_period)
    pts = dyn.period_map(x0, om, params=params, steps_per_period=steps_per_period, record=n_points)
    divergence.check_run(pts, x0=x0, omegas=om, params=params, steps_per_period=steps_per_period, omega=omega)
    return PoincareSection(pts, om[transient:], pts[-1].copy(), omega, variance)
