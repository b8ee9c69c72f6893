"""The from-scratch observation-only entries ``ppo-obs``, ``sac-obs``, ``td3-obs``, ``sac-obs-economy``.

Plain PPO (SB3), SAC and TD3 (SBX's, JAX, where the extra ``gear-env[sbx]`` is installed,
else SB3's: their ``.train.yml`` says ``backend: sbx``; config.yml records which ran), with
their ymls in ``agents/learning/hyperparams``, trained on one of the env's observation-only
rewards, with the env's own resets, no teacher and no base
controller: issue 27's "from scratch". What keeps them so is in the yml, and
:func:`check_observation_only` reads it: the entry's ``reward`` is one the env computes
from the observation (``"return"``, the period-p return residual, or ``"dispersion"``),
and no wrapper changes the observation, the reward or the resets.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

#: What each of ``NAMES`` reads (issue 27's "learned" record).
READS = {"training_reads": "observation", "teacher": None, "hybrid": False}
#: The entries, and their SB3 algorithm.
NAMES = {"ppo-obs": "ppo", "sac-obs": "sac", "td3-obs": "td3", "sac-obs-economy": "sac"}
#: The env rewards computed from the observation alone (``reward="lyapunov"`` reads a twin
#: of the true state).
OBSERVATION_REWARDS = ("return", "dispersion")


def check_observation_only(name: str, entry: Mapping[str, Any]) -> Mapping[str, Any]:
    """Return the zoo ``entry`` of ``name`` if it trains on the observation alone, else raise.

    Raises:
        ValueError: If its reward is not one of ``OBSERVATION_REWARDS`` (the env's default
            is "dispersion") or it has a ``vec_env_wrapper``.
    """
    reward = (entry.get("env_kwargs") or {}).get("reward", "dispersion")
    if reward not in OBSERVATION_REWARDS:
        raise ValueError(f"`reward` of {name!r} must be one of {', '.join(OBSERVATION_REWARDS)} "
                         f"(observation-only), got {reward!r}.")
    if entry.get("vec_env_wrapper"):
        raise ValueError(f"`vec_env_wrapper` of {name!r} must be empty (a from-scratch entry "
                         f"sees the env as it is), got {entry['vec_env_wrapper']!r}.")
    return entry
