"""``extremum-seeking``: perturbation extremum seeking of the detuning on the measured dispersion.

Krstić and Wang (2000), in discrete time, one step per agent step k:

    u_k     = θ_k + α sin(ω k)                        (dithered parameter, applied)
    J_k     = the cost measured after u_k acted        (here: from the observation)
    θ_{k+1} = sat(θ_k − g (J_k − η_{k−1}) sin(ω k − φ))   (high-pass, demodulate, integrate)
    η_k     = η_{k−1} + h (J_k − η_{k−1})             (low-pass; J − η is the high-pass)

with the dither period ``period`` = 2π/ω steps, the demodulation phase lag φ, and the
saturation keeping θ ± α inside the band [−1, 1]. The gradient estimate averages to
(α/2) ∂J/∂θ, so θ descends the (slowly varying) map θ ↦ E J. :class:`ExtremumSeeker`
is the algorithm alone, on any cost (tests/test_baselines.py: it converges to the
minimum of a static map).

On the gear (:class:`ExtremumSeeking`), J is the dispersion
(``gear_env.analysis.indicators.dispersion``, the env's reward signal) of the last
``window`` observed x13 Poincaré samples, the controller's own record of the
observations, or its logarithm (``cost="log-dispersion"``, the default: D spans
~1e-5 for a held orbit to ~0.02 for the chaotic bands, and the logarithm gives both
ends a usable gradient). It reads the observation only; θ acts on the frequency
channel (control "frequency" or "both"); for "damping" θ is the damping level,
u = Δξ / max_damping, kept in [0, 1].

ESC finds the best *constant* operating point by trial: it cannot hold an unstable
orbit, and it spends the dither. It needs several dither periods to move θ; an
episode of 256 steps is 8 periods of the default 32.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from agents.controllers.base import Controller, EnvInfo
from gear_env import _validate as v

COSTS = ("log-dispersion", "dispersion")
#: Added to D before the logarithm: below any D the judge can tell from a held orbit.
LOG_FLOOR = 1e-6


class ExtremumSeeker:
    """Sinusoidal-perturbation extremum seeking of one bounded parameter (the algorithm).

    ``seeker.update(J) -> u``: feed the cost measured after the last output (index k,
    starting with θ0 at k = 0), get the next output u = θ + α sin(ω (k + 1)). The first
    call only initialises the filter.

    Args:
        amplitude: α, the dither amplitude.
        period: 2π/ω, the dither period in updates (≥ 2).
        gain: g, the integrator gain.
        highpass: h ∈ (0, 1], the pole of the washout filter (h = 1: no memory).
        phase: φ, the demodulation phase lag in radians (the plant's delay at ω).
        theta0: The initial θ.
        lower: Lower bound of u.
        upper: Upper bound of u.
    """

    def __init__(self, *, amplitude: float, period: float, gain: float, highpass: float = 0.2,
                 phase: float = 0.0, theta0: float = 0.0, lower: float = -1.0,
                 upper: float = 1.0):
        self.amplitude = v.positive("amplitude", amplitude)
        self.period = v.in_range("period", period, 2.0, math.inf)
        self.gain = v.nonnegative("gain", gain)
        self.highpass = v.in_range("highpass", highpass, 0.0, 1.0)
        if self.highpass == 0.0:
            raise ValueError("`highpass` must be in (0, 1], got 0.")
        self.phase = v.finite("phase", phase)
        self.lower, self.upper = v.finite("lower", lower), v.finite("upper", upper)
        if not self.upper - self.lower > 2.0 * self.amplitude:
            raise ValueError(f"`amplitude` must be below half the range [{self.lower:g}, "
                             f"{self.upper:g}], got {amplitude!r}.")
        self.theta0 = min(max(v.finite("theta0", theta0), self.lower + self.amplitude),
                          self.upper - self.amplitude)
        self.reset()

    def reset(self) -> None:
        """Back to θ0 with an empty filter."""
        self.theta = self.theta0
        self.eta: float | None = None
        self.k = 0

    def output(self) -> float:
        """The current u = θ + α sin(ω k)."""
        return self.theta + self.amplitude * math.sin(2.0 * math.pi * self.k / self.period)

    def update(self, cost: float) -> float:
        """Take the cost measured after the last output; advance; return the next output."""
        cost = float(cost)
        if self.eta is None:
            self.eta = cost
        elif math.isfinite(cost):
            # J followed the output of index k: demodulate with that output's dither.
            w = 2.0 * math.pi / self.period
            demod = (cost - self.eta) * math.sin(w * self.k - self.phase)
            self.eta += self.highpass * (cost - self.eta)
            theta = self.theta - self.gain * demod
            self.theta = min(max(theta, self.lower + self.amplitude), self.upper - self.amplitude)
        self.k += 1
        return self.output()


class ExtremumSeeking(Controller):
    """Extremum seeking of the detuning on the observed dispersion.

    Reads: the observation only (``reads = "observation"``).

    Args:
        info: The env.
        amplitude: α in action units (default 0.2).
        period: Dither period in steps (default 32).
        gain: g (default 0.05, for the default log-dispersion cost).
        highpass: Washout pole h (default 0.2).
        phase: Demodulation phase lag φ in radians (default 0).
        window: Observed x13 samples per cost evaluation (default 16, ≥ 4).
        cost: "log-dispersion" (default) or "dispersion".
        theta0: Initial θ, in action units (default 0: no detuning).
    """

    name = "extremum-seeking"
    reads = "observation"

    def __init__(self, info: EnvInfo, *, amplitude: float = 0.2, period: float = 32.0,
                 gain: float = 0.05, highpass: float = 0.2, phase: float = 0.0,
                 window: int = 16, cost: str = "log-dispersion", theta0: float = 0.0):
        super().__init__(info)
        self.kind = "frequency" if info.freq_index is not None else "damping"
        self.index = info.freq_index if self.kind == "frequency" else info.damp_index
        lo, hi = (-1.0, 1.0) if self.kind == "frequency" else (0.0, 1.0)
        self.options = {"amplitude": amplitude, "period": period, "gain": gain,
                        "highpass": highpass, "phase": phase, "theta0": theta0}
        ExtremumSeeker(**self.options, lower=lo, upper=hi)  # validates the options
        self.bounds = (lo, hi)
        self.window = v.integer_at_least("window", window, 4)
        self.cost = v.choice("cost", cost, COSTS)
        self.seekers: list[ExtremumSeeker] = []
        self.buffers: list[list[float]] = []
        self.started: list[bool] = []

    def reset(self, seed: int | None = None) -> None:
        """A new episode: θ back to θ0, empty records."""
        self.seekers, self.buffers, self.started = [], [], []

    def measure(self, samples) -> float:
        """The cost of a window of x13 samples (dispersion or its logarithm)."""
        from gear_env.analysis.indicators import dispersion  # keeps `import agents` light: this loads numba

        d = dispersion(np.asarray(samples, dtype=np.float64)[:, None])
        return math.log(d + LOG_FLOOR) if self.cost == "log-dispersion" else d

    def _act(self, obs):
        n = obs.shape[0]
        if len(self.seekers) != n:
            lo, hi = self.bounds
            self.seekers = [ExtremumSeeker(**self.options, lower=lo, upper=hi) for _ in range(n)]
            self.buffers = [[] for _ in range(n)]
            self.started = [False] * n
        x = self.info.x13(obs)
        out = np.empty((n, self.info.action_dim))
        for j in range(n):
            buf = self.buffers[j]
            if not self.started[j]:
                buf.extend(float(s) for s in x[j])  # the observation's K samples, oldest first
                self.started[j] = True
            else:
                buf.append(float(x[j, -1]))
            del buf[: max(0, len(buf) - self.window)]
            s = self.seekers[j]
            u = s.update(self.measure(buf)) if len(buf) >= self.window else s.output()
            a = self.info.neutral_action().astype(np.float64)
            a[self.index] = u if self.kind == "frequency" else 2.0 * u - 1.0
            out[j] = a
        return out

    @property
    def theta(self) -> float | None:
        """θ of the first env (None before the first step)."""
        return self.seekers[0].theta if self.seekers else None

    def describe(self) -> dict[str, Any]:
        """Settings for the results page."""
        return {"name": self.name, "reads": self.reads, **self.options,
                "window": self.window, "cost": self.cost}
