"""Controllers that read only the observation (and the reset ``info``).

``no-control``, ``random``, ``constant``, ``max-damping`` and ``delayed-feedback``:
they decode the observation with :class:`~agents.controllers.base.EnvInfo` and read
nothing of the env's model or state.
"""

from __future__ import annotations

import numpy as np

from agents.controllers.base import Controller, EnvInfo
from gear_env import _validate as v


class NoControl(Controller):
    """The action that applies no control: Ω = ω0 and Δξ = 0 (the zero action in frequency).

    Reads: nothing but the env's layout (``reads = "observation"``).
    """

    name = "no-control"
    reads = "observation"

    def _act(self, obs):
        return np.broadcast_to(self.info.neutral_action(), (obs.shape[0], self.info.action_dim))


class RandomController(Controller):
    """Uniform actions in Box(−1, 1) from ``numpy.random.default_rng(seed)``.

    ``reset(seed)`` reseeds, so an evaluation is deterministic for its seed.

    Reads: nothing but the env's layout (``reads = "observation"``).
    """

    name = "random"
    reads = "observation"

    def __init__(self, info: EnvInfo, *, seed: int = 0):
        super().__init__(info)
        self.seed = v.integer_at_least("seed", seed, 0)
        self.rng = np.random.default_rng(self.seed)

    def reset(self, seed: int | None = None) -> None:
        """Reseed the generator (``seed`` None keeps the constructor's)."""
        self.rng = np.random.default_rng(self.seed if seed is None else seed)

    def _act(self, obs):
        return self.rng.uniform(-1.0, 1.0, size=(obs.shape[0], self.info.action_dim))


class ConstantController(Controller):
    """One fixed action, e.g. ``constant:-0.3`` (detune by −0.3 max_detuning).

    Reads: nothing but the env's layout (``reads = "observation"``).
    """

    name = "constant"
    reads = "observation"

    def __init__(self, info: EnvInfo, *, action):
        super().__init__(info)
        a = np.atleast_1d(np.asarray(action, dtype=np.float64))
        if a.shape != (info.action_dim,) or not np.all(np.isfinite(a)) or np.any(np.abs(a) > 1):
            raise ValueError(
                f"`action` must be {info.action_dim} number(s) in [-1, 1], got {action!r}."
            )
        self.action = a.astype(np.float32)

    def _act(self, obs):
        return np.broadcast_to(self.action, (obs.shape[0], self.info.action_dim))

    def describe(self):
        """Settings for the results page."""
        return {**super().describe(), "action": self.action.tolist()}


class MaxDamping(Controller):
    """The largest added mesh damping the env allows (Δξ = max_damping), no detuning.

    Reads: nothing but the env's layout (``reads = "observation"``).
    """

    name = "max-damping"
    reads = "observation"

    def __init__(self, info: EnvInfo):
        if info.damp_index is None:
            raise ValueError(
                f"`agent` 'max-damping' needs control 'damping' or 'both', got {info.control!r}."
            )
        super().__init__(info)

    def _act(self, obs):
        a = self.info.neutral_action()
        a[self.info.damp_index] = 1.0
        return np.broadcast_to(a, (obs.shape[0], self.info.action_dim))


class DelayedFeedback(Controller):
    """Pyragas delayed feedback on the Poincaré samples: u = K (x13[k−p] − x13[k]).

    ``x13[k]`` is the newest Poincaré sample in the observation and ``x13[k−p]`` the one
    ``p`` samples earlier (``p < history``). For control "frequency" the detuning action
    is a = clip(u, −1, 1); for "damping", where the damper can only add damping, the
    action is the damping level |u| (clipped to [0, 1], i.e. Δξ = |u| max_damping); for
    "both" the frequency channel takes u and the damping channel stays off.

    On a period-p orbit x13[k−p] = x13[k], so the control vanishes once the orbit is
    held: that is why Pyragas control is cheap. It vanishes only if the delay matches the
    orbit's period and the orbit is undisturbed; with a detuned delay, or under the
    stochastic Δω, the signal stays finite (``agents.benchmark`` reports its residual).

    Reads: the observation only (its last Poincaré samples; ``reads = "observation"``).

    Args:
        info: The env.
        gain: K, in action units per unit of x13 (half backlash). Tuned by
            ``agents.benchmark.jobs.tune_delayed_feedback``.
        delay: p, in Poincaré samples.
    """

    name = "delayed-feedback"
    reads = "observation"

    def __init__(self, info: EnvInfo, *, gain: float = 0.5, delay: int = 1):
        super().__init__(info)
        self.gain = v.finite("gain", gain)
        self.delay = v.integer_at_least("delay", delay, 1)
        if self.delay >= info.history:
            raise ValueError(
                f"`delay` must be smaller than the env's history {info.history}, got {delay!r}."
            )

    def _act(self, obs):
        x = self.info.x13(obs)
        u = self.gain * (x[:, -1 - self.delay] - x[:, -1])
        out = np.broadcast_to(self.info.neutral_action(), (obs.shape[0], self.info.action_dim))
        out = np.array(out, dtype=np.float64)
        if self.info.freq_index is not None:
            out[:, self.info.freq_index] = u
        else:
            out[:, self.info.damp_index] = 2.0 * np.clip(np.abs(u), 0.0, 1.0) - 1.0
        return out

    def describe(self):
        """Settings for the results page."""
        return {**super().describe(), "gain": self.gain, "delay": self.delay}
