"""Time history, phase portrait, Poincaré map and amplitude spectrum at one operating point.

``time_series(params, ω; variance, seed, transient, n_periods, n_points,
steps_per_period, u0) -> TimeSeries``

The dense history is the kernel's ``gear_env.dynamics.time_history`` (every RK4 step,
the same steps as the period map); the Poincaré points are its rows at the ends of
the mesh periods, extended by ``n_points`` further periods of the period map.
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
class TimeSeries:
    """Dense history and Poincaré points after a transient.

    Attributes:
        tau: (n_periods·N + 1,) nondimensional time, from the end of the transient.
        states: (n_periods·N + 1, 14) the state at every RK4 step.
        points: (n_points, 14) Poincaré points (θ ≡ 0) after the transient.
        omega: Nominal ω.
        variance: Var(Δω).
        steps_per_period: N.
    """

    tau: np.ndarray
    states: np.ndarray
    points: np.ndarray
    omega: float
    variance: float
    steps_per_period: int

    def spectrum(self, index: int = dyn.X13) -> tuple[np.ndarray, np.ndarray]:
        """One-sided amplitude spectrum of state ``index`` (mean removed, Hann window).

        Returns:
            ``(orders, amplitude)``: frequency in multiples of the nominal mesh frequency
            ω (order 1 is the mesh frequency), and the amplitude of a sinusoid of that
            frequency (the Hann window's coherent gain 0.5 is divided out).
        """
        x = self.states[:-1, index] - self.states[:-1, index].mean()
        n = x.shape[0]
        win = np.hanning(n)
        amp = 2.0 * np.abs(np.fft.rfft(x * win)) / (0.5 * n)
        dt = (self.tau[-1] - self.tau[0]) / n  # mean step; exact without noise
        freq = np.fft.rfftfreq(n, d=dt)  # cycles per unit τ
        return freq * 2.0 * np.pi / self.omega, amp


def time_series(
    params: ModelParams | None = None,
    omega: float = 1.0,
    *,
    variance: float = 0.0,
    seed: int = 0,
    transient: int = 500,
    n_periods: int = 64,
    n_points: int = 500,
    steps_per_period: int = 256,
    u0=None,
    noise: str = "iid-period",
    noise_tau: float | None = None,
) -> TimeSeries:
    """Dense time history and Poincaré points at mesh frequency ω.

    ``time_series(params, ω; variance=0, seed=0, transient=500, n_periods=64,
    n_points=500, steps_per_period=256, u0=None) -> TimeSeries``

    Args:
        params: Model parameters; ``None`` means ``ModelParams()``.
        omega: Nominal nondimensional mesh frequency ω > 0.
        variance: Var(Δω). Default 0.
        seed: Noise seed. Default 0.
        transient: Mesh periods dropped first. Default 500.
        n_periods: Mesh periods of dense history kept. Default 64.
        n_points: Poincaré points (≥ n_periods; the first n_periods coincide with the
            dense history's period ends). Default 500.
        steps_per_period: RK4 steps per mesh period. Default 256.
        u0: Initial state (14,); ``None`` is zero.
        noise: Noise model, "iid-period" (default), "iid-step" or "ou"
            (:mod:`gear_env.noise`).
        noise_tau: Correlation time of "ou" in mesh periods; None otherwise.

    Returns:
        A :class:`TimeSeries`.

    Raises:
        DivergenceError: If the run blows up (non-finite or |x| > 1e3), with its period.
        ValueError: For an invalid argument.
    """
    params = _params(params)
    omega = v.positive("omega", omega)
    variance = v.nonnegative("variance", variance)
    transient = v.integer_at_least("transient", transient, 0)
    n_periods = v.integer_at_least("n_periods", n_periods, 1)
    n_points = v.integer_at_least("n_points", n_points, n_periods)
    steps = v.integer_at_least("steps_per_period", steps_per_period, dyn.MIN_STEPS_PER_PERIOD)
    x0 = _state("u0", u0)
    om = mesh_frequencies(omega, variance, transient + n_points, np.random.default_rng(seed),
                          noise=noise, noise_tau=noise_tau, steps_per_period=steps)
    x = x0
    if transient:
        x = dyn.period_map(x0, om[:transient], params=params, steps_per_period=steps, record=1)[-1]
        divergence.check_run(x[None, :], x0=x0, omegas=om[:transient], params=params,
                    steps_per_period=steps, omega=omega)
    tau, states = dyn.time_history(x, om[transient : transient + n_periods], params=params,
                                   steps_per_period=steps)
    if np.any(v.bad_rows(states)):
        # The dense history holds every step: name the period of the first bad one.
        row = int(np.flatnonzero(v.bad_rows(states))[0])
        raise v.divergence_error(transient + (row - 1) // steps + 1, omega, steps, states[row])
    pts_dense = states[steps::steps]
    rest = om[transient + n_periods :]
    if rest.shape[0]:
        more = dyn.period_map(states[-1], rest, params=params, steps_per_period=steps)
        if np.any(v.bad_rows(more)):
            k = int(np.flatnonzero(v.bad_rows(more))[0])
            raise v.divergence_error(transient + n_periods + k + 1, omega, steps, more[k])
        points = np.concatenate([pts_dense, more])
    else:
        points = pts_dense
    return TimeSeries(tau, states, points, omega, variance, steps)
