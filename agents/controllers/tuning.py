"""Where the observation-only baselines tune: the train split of the env they act on.

``best-constant`` and ``ogy-delay`` learn something before they act (the constant; the
orbit and its linearisation). They learn it as an agent trains, on the *train* split of
the task and on training seeds, never on the env's evaluation episodes:

- an env made from a suite id (``gear_env.suite``) tunes on its task's "train" split of
  the same suite version (a ``-v1`` test split on the ``-train-small-v1`` split),
  with the keywords the caller changed from the registered ones applied to it as well;
- any other env tunes on the same id and keywords (its own configuration);
- the tuning episodes are ``reset(seed=s)`` for s = ``seed``, ``seed + 1``, ..., which
  must stay below ``agents.envs.HELD_OUT_SEED`` (1 000 000): the first evaluation
  seed of a train split; test splits start at ``gear_env.suite.TEST_SEED``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from agents.envs import HELD_OUT_SEED, make_env
from gear_env import _validate as v
from gear_env import suite

#: First tuning seed: the training seeds (``train.py`` uses 0, 1, ... for its envs).
TUNE_SEED = 0


def train_env_of(env) -> tuple[str, dict[str, Any]]:
    """``(env_id, env_kwargs)`` of the train split on which a controller for ``env`` tunes.

    Args:
        env: An env made with ``gymnasium.make`` (its ``spec`` names the id and keywords).

    Raises:
        ValueError: If ``env`` has no Gymnasium spec.
    """
    spec = getattr(env, "spec", None)
    if spec is None or getattr(spec, "id", None) is None:
        raise ValueError(f"`env` must be made with gymnasium.make (its spec names the train "
                         f"split), got {type(env).__name__} without a spec.")
    env_id, kwargs = str(spec.id), dict(spec.kwargs or {})
    if env_id not in {s.id for s in suite.SPLITS}:
        return env_id, kwargs
    split = suite.get(env_id)
    train = suite.splits_of(split.task, split.version)[0]  # the same tier's train split
    changed = {k: x for k, x in kwargs.items() if k not in split.kwargs or split.kwargs[k] != x}
    return train.id, changed


def resolve_train_split(agent: str, env, train_env_id, train_env_kwargs,
                        ) -> tuple[str, dict[str, Any]]:
    """``(train_env_id, train_env_kwargs)`` as given, or `train_env_of` ``env``'s.

    Raises:
        ValueError: If neither ``train_env_id`` nor ``env`` is given (names ``agent``).
    """
    if train_env_id is None:
        if env is None:
            raise ValueError(f"`env` must be given for agent {agent!r} (it tunes on the env's "
                             "train split), got None.")
        train_env_id, train_env_kwargs = train_env_of(env)
    return str(train_env_id), dict(train_env_kwargs or {})


def check_tuning_seeds(seed: int, episodes: int) -> tuple[int, int]:
    """Validate ``seed`` and ``episodes``: every tuning seed below ``HELD_OUT_SEED``."""
    seed = v.integer_at_least("seed", seed, 0)
    episodes = v.integer_at_least("episodes", episodes, 1)
    if seed + episodes > HELD_OUT_SEED:
        raise ValueError(f"`seed` must leave every tuning seed below {HELD_OUT_SEED} (the first "
                         f"evaluation seed), got seed={seed} with {episodes} episodes.")
    return seed, episodes


def make_train_env(env_id: str, env_kwargs: Mapping[str, Any]):
    """The train split's env (``agents.envs.make_env``)."""
    return make_env(env_id, dict(env_kwargs))


def config_key(env_id: str, env_kwargs: Mapping[str, Any]) -> tuple:
    """A hashable key of an env configuration (for the process-wide design caches)."""
    return (env_id, repr(sorted((str(k), repr(x)) for k, x in env_kwargs.items())))
