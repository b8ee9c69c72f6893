"""What every controller shares: :class:`EnvInfo` (the env's layout) and :class:`Controller`.

:class:`EnvInfo` reads the observation layout and the action mapping from the env
itself, so the controllers follow the env instead of copying it; :class:`Controller`
gives them batching, clipping, SB3's ``predict`` protocol and ``describe``, with the
class attribute ``reads`` saying what a controller reads.
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np

#: What a controller may read, from least to most privileged: the observation only
#: (and the reset ``info``), the model (the env's ModelParams and its analysis), the
#: model and the env's true 14-state, or the true plant of the episode.
READS = ("observation", "model", "model+true state", "model+true state+true plant")


@dataclasses.dataclass(frozen=True)
class EnvInfo:
    """What a controller needs to know about one configured env.

    Built by :meth:`from_env` from the env's own attributes, so the controllers follow the
    env's observation layout and action mapping instead of copying them.

    Attributes:
        control: "frequency", "damping" or "both".
        action_dim: 1 or 2.
        freq_index: Index of the frequency action, or None.
        damp_index: Index of the damping action, or None.
        max_detuning: Relative frequency band: Ω = ω0 (1 + max_detuning a).
        max_damping: Largest added Δξ.
        history: Poincaré points K in the observation.
        x13_slice: Indices of the K scaled x13 samples in the observation, oldest first.
        x13_centre: Centring of x13 in the observation.
        x13_scale: Scale of x13 in the observation: obs = (x13 − centre) / scale.
        omega0_index: Index of the normalised ω0 in the observation.
        omega0_centre: Centring of ω0 in the observation.
        omega0_scale: Scale of ω0 in the observation.
        omega0: The env's ω0 argument (float, range or "chaotic").
        variance: The env's variance argument (float or list).
        steps_per_period: RK4 steps per mesh period of the env.
        periods_per_step: Mesh periods per agent step.
        warmup_periods: Uncontrolled periods before the first observation.
        episode_steps: Steps per episode (TimeLimit).
        params: The env's ``ModelParams``.
        sensor_noise: Standard deviation of the x13 sensor's noise (observe="x13"; half-
            backlash units), part of the sensor's specification; 0 for a clean sensor.
    """

    control: str
    action_dim: int
    freq_index: int | None
    damp_index: int | None
    max_detuning: float
    max_damping: float
    history: int
    x13_slice: tuple[int, ...]
    x13_centre: float
    x13_scale: float
    omega0_index: int
    omega0_centre: float
    omega0_scale: float
    omega0: Any
    variance: Any
    steps_per_period: int
    periods_per_step: int
    warmup_periods: int
    episode_steps: int
    params: Any
    sensor_noise: float = 0.0

    @classmethod
    def from_env(cls, env) -> EnvInfo:
        """Read the layout from a ``HelicalGearEnv`` (wrapped or not).

        The observation is ``gear_env.envs.step._post``'s: K interleaved scaled points
        (x13, x14), oldest first, then the last action, the normalised ω0 and D; under
        ``observe="x13"`` K scaled x13 readings, the last action and ω0.
        """
        from gear_env.envs import config as ec  # keeps `import agents` light: this loads numba

        u = env.unwrapped
        cfg = _config_of(u)
        spec = getattr(env, "spec", None)
        steps = getattr(spec, "max_episode_steps", None) or 256
        k, na = cfg.history, cfg.n_act
        # observe="x13": K sensed x13 values, the action and ω0 (no x14, no D).
        x13_only = getattr(cfg, "observe", "full") == "x13"
        return cls(
            control=cfg.control,
            action_dim=na,
            freq_index=0 if cfg.control in ("frequency", "both") else None,
            damp_index={"frequency": None, "damping": 0, "both": 1}[cfg.control],
            max_detuning=float(cfg.max_detuning),
            max_damping=float(cfg.max_damping),
            history=int(k),
            x13_slice=tuple(j if x13_only else 2 * j for j in range(k)),
            x13_centre=float(ec.OBS_CENTER[0]),
            x13_scale=float(ec.OBS_SCALE[0]),
            omega0_index=(k if x13_only else 2 * k) + na,
            omega0_centre=float(ec.OMEGA_REF),
            omega0_scale=float(ec.OMEGA_REF),
            omega0=cfg.omega0,
            variance=cfg.variance,
            steps_per_period=int(cfg.steps_per_period),
            periods_per_step=int(cfg.periods_per_step),
            warmup_periods=int(cfg.warmup_periods),
            episode_steps=int(steps),
            params=cfg.params(),
            sensor_noise=float(getattr(cfg, "sensor_noise", 0.0)) if x13_only else 0.0,
        )

    def x13(self, obs: np.ndarray) -> np.ndarray:
        """(n, K) raw x13 Poincaré samples from (n, obs_dim) observations, oldest first."""
        return obs[:, list(self.x13_slice)] * self.x13_scale + self.x13_centre

    def omega0_of(self, obs: np.ndarray) -> np.ndarray:
        """(n,) nominal ω0 decoded from (n, obs_dim) observations."""
        return obs[:, self.omega0_index] * self.omega0_scale + self.omega0_centre

    def damping_action(self, delta_xi: float) -> float:
        """The action value that sets the added damping to ``delta_xi`` (a = 2 Δξ/max − 1)."""
        return float(np.clip(2.0 * delta_xi / self.max_damping - 1.0, -1.0, 1.0))

    def neutral_action(self) -> np.ndarray:
        """The action that applies no control: no detuning, no added damping."""
        a = np.zeros(self.action_dim, dtype=np.float32)
        if self.damp_index is not None:
            a[self.damp_index] = self.damping_action(0.0)
        return a

    def fixed_variance(self) -> float:
        """The variance a model-based controller designs for: the largest it may meet."""
        var = self.variance
        if isinstance(var, (list, tuple, np.ndarray)):
            return float(max(var))
        return float(var)


def _config_of(env):
    """The ``EnvConfig`` held by an unwrapped gear env."""
    from gear_env.envs.config import EnvConfig  # keeps `import agents` light: this loads numba

    for name in ("config", "cfg", "_cfg", "_config"):
        cfg = getattr(env, name, None)
        if isinstance(cfg, EnvConfig):
            return cfg
    for value in vars(env).values():
        if isinstance(value, EnvConfig):
            return value
    raise ValueError(f"`env` must be a gear_env HelicalGear env, got {type(env).__name__}.")


def _state_reader(env):
    """A callable returning ``env``'s current 14-state (a copy)."""
    u = env.unwrapped

    def state_fn():
        return u.state

    return state_fn


class Controller:
    """Base class: batching, clipping and the SB3 ``predict`` signature.

    Subclasses implement ``_act(obs2d) -> (n, act_dim)`` and say in ``reads`` what
    they read (one of ``READS``).
    """

    name = "controller"
    reads = "observation"

    def __init__(self, info: EnvInfo):
        self.info = info

    def reset(self, seed: int | None = None) -> None:
        """Start a new evaluation (seeded controllers reseed here)."""

    def on_reset(self, reset_info: Mapping[str, Any]) -> None:
        """Receive the env's reset ``info`` (``agents.evaluate`` calls this per episode)."""

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, None]:
        """SB3's policy protocol.

        Args:
            observation: (obs_dim,) or (n, obs_dim).
            state: Unused (no recurrent state).
            episode_start: Unused; the controllers are memoryless beyond the observation.
            deterministic: Unused except by ``random``.

        Returns:
            ``(actions, None)``, float32, inside ``Box(-1, 1)``.
        """
        obs = np.asarray(observation, dtype=np.float64)
        single = obs.ndim == 1
        obs2 = obs[None, :] if single else obs
        act = np.clip(self._act(obs2), -1.0, 1.0).astype(np.float32)
        return (act[0] if single else act), None

    def _act(self, obs: np.ndarray) -> np.ndarray:
        raise NotImplementedError  # pragma: no cover - abstract

    def describe(self) -> dict[str, Any]:
        """Settings for the results page: the name, what it reads, and its options."""
        return {"name": self.name, "reads": self.reads}

    def for_twin(self, env) -> Controller:
        """An independent copy that acts on ``env``, a twin of the env this one acts on.

        ``agents.evaluate``'s closed-loop judge steps a twin env beside each episode and
        needs the same controller acting on the twin's own signals. Controllers that
        read only the observation are deep-copied; a controller that reads its env's
        state (OGY) rebinds to ``env``.
        """
        return copy.deepcopy(self)
