"""Schedules over the train env's own settings while an agent trains (SB3 callbacks).

A schedule maps the run's progress (the model's steps / the budget) to a value of one
setting of the native vector env, and sets it at the start of every rollout through
the env's setter: the band (``set_authority``, :mod:`agents.learning.authority`) or
the reward's effort weight (``set_effort_weight``, :mod:`agents.learning.effort`).
The resets, the observation and the reward's form stay the env's own, so an agent
trained under a schedule is still trained on what the env gives it.
"""

from __future__ import annotations

import abc

from stable_baselines3.common.callbacks import BaseCallback

from gear_env import _validate as v


def native_env(venv, schedule: str = "a schedule"):
    """The native vector env under SB3's wrappers (VecNormalize, VecMonitor, the adapter).

    Args:
        venv: The train env as SB3 holds it.
        schedule: What needs it, for the error (e.g. "`effort_adapt`").

    Raises:
        ValueError: ``venv`` wraps no native vector env (Gymnasium 0.29, where SB3's
            DummyVecEnv stands in, has none).
    """
    env, inner = venv, venv
    while env is not None and not hasattr(env, "set_authority"):
        inner, env = env, getattr(env, "venv", None)
    if env is None:
        raise ValueError(f"{schedule} sets the train env's own setting (the band or the effort "
                         f"weight) through the native vector env, which `env` does not wrap: "
                         f"got {type(inner).__name__}; Gymnasium 0.29 has none (SB3's "
                         f"DummyVecEnv stands in), so it needs Gymnasium 1.x.")
    return env


class SettingSchedule(BaseCallback, abc.ABC):
    """Set one setting of the train env from the progress, at every rollout's start.

    A subclass gives :meth:`value` (the setting now), :meth:`apply_value` (set it on the
    native env) and, if it needs the env as built, :meth:`read_env`.

    Args:
        total_timesteps: The run's budget (progress = the model's steps / this).

    Attributes:
        history: ``(steps, value)`` at each change.
    """

    def __init__(self, total_timesteps: int, verbose: int = 0):
        super().__init__(verbose)
        self.total_timesteps = v.integer_at_least("total_timesteps", total_timesteps, 1)
        self.history: list[tuple[int, float]] = []
        self._native = None

    @property
    def progress(self) -> float:
        """The model's steps / the budget."""
        return self.num_timesteps / self.total_timesteps

    @abc.abstractmethod
    def value(self) -> float:
        """The setting's value now."""

    @abc.abstractmethod
    def apply_value(self, value: float) -> None:
        """Set ``value`` on the native env (``self._native``)."""

    def read_env(self, native) -> None:  # noqa: B027 (optional hook)
        """Read what the schedule needs of the env as built (at the first call)."""

    def _init_callback(self) -> None:
        self._native = native_env(self.training_env, type(self).__name__)
        self.read_env(self._native)

    def _apply(self) -> None:
        x = self.value()
        if self.history and self.history[-1][1] == x:
            return
        self.apply_value(x)
        self.history.append((int(self.num_timesteps), x))

    def _on_training_start(self) -> None:
        self._apply()

    def _on_rollout_start(self) -> None:
        self._apply()

    def _on_step(self) -> bool:
        return True
