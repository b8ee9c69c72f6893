"""Shared plumbing for ``agents``: env ids, ``--env-kwargs`` parsing, env construction.

Every function here turns a user mistake into a ``ValueError`` with one sentence, which
``train.py`` and ``python -m agents.evaluate`` print on one line before exiting with
code 2.
"""

from __future__ import annotations

import ast
import importlib
import inspect
from collections.abc import Iterable, Mapping
from typing import Any

import gymnasium as gym

DEFAULT_ENV_ID = "gear_env/HelicalGear-v0"
#: train.py's default agent (issue 27 item 6): SAC from scratch on the observation-only
#: reward="return", the one learned agent that holds suite v1's orbits
#: (docs/results/from-scratch.md); one entry serves every split.
DEFAULT_ALGO = "sac-obs"
#: Training methods on top of the SB3 algorithms (agents.learning.learned names each one's
#: algorithm, teacher and training reads): imitation of ogy-delay (BC, DAgger), RLPD-style
#: SAC with its demonstrations, and DAgger distillation of lqr.
METHODS = ("bc-ogy", "dagger-ogy", "rlpd-ogy", "dagger-lqr")
#: Named training methods of issue 27 (residual, privileged critic or resets, from-scratch
#: observation-only settings), each an SB3 algorithm with its own yml
#: (``agents/learning/hyperparams/<name>.yml``): the name and its SB3 algorithm. The module
#: of each (``agents.hybrid.residual``, ``agents.learning.asymmetric``,
#: ``agents.learning.curriculum``, ``agents.learning.authority`` for ``ppo-band``'s authority
#: curriculum; the ``-obs`` entries are ymls only) holds its ``READS``.
RL_METHODS = {"ogy-delay+ppo": "ppo", "ppo-asym": "ppo", "ppo-orbit": "ppo",
              "ppo-obs": "ppo", "sac-obs": "sac", "td3-obs": "td3", "sac-obs-economy": "sac",
              "ppo-band": "ppo",
              "ppo-band-lyap": "ppo"}
ALGOS = ("ppo", "sac", "td3", "a2c", "ppo_lstm", *METHODS, *RL_METHODS)
#: Algorithms that need an optional extra, and the extra: ``ppo_lstm`` is sb3-contrib's
#: RecurrentPPO (an LSTM policy, for the partially observed tasks). The names are accepted
#: everywhere; the benchmark's default agents are ``CORE_ALGOS``, which ``gear-env[train]``
#: trains alone.
ALGO_EXTRAS = {"ppo_lstm": "gear-env[recurrent]",
               # the `imitation` library (BC, DAgger); see docs/ARCHITECTURE.md for its install
               "bc-ogy": "gear-env[imitation]", "dagger-ogy": "gear-env[imitation]",
               "dagger-lqr": "gear-env[imitation]"}
CORE_ALGOS = tuple(a for a in ALGOS if a not in ALGO_EXTRAS and a not in METHODS
                   and a not in RL_METHODS)
#: Algorithms whose policy carries a memory (an LSTM state) from step to step.
RECURRENT_ALGOS = ("ppo_lstm",)

# Seeds: training uses seed, seed + 1, ... for its n_envs sub-environments and its
# EvalCallback uses TRAIN_EVAL_SEED_OFFSET + seed; the published evaluation uses seeds
# from HELD_OUT_SEED on, far from both, so that no evaluation episode was ever seen in
# training.
TRAIN_EVAL_SEED_OFFSET = 500_000
HELD_OUT_SEED = 1_000_000


def parse_env_kwargs(items: Iterable[str] | None) -> dict[str, Any]:
    """Parse ``KEY=VALUE`` strings into a dict.

    Values are Python literals where they parse as one (``1.2``, ``(1.0, 1.3)``,
    ``[0, 0.00522]``, ``None``, ``True``) and plain strings otherwise
    (``control=damping``, ``omega0=chaotic``).

    Args:
        items: The strings, e.g. ``["omega0=1.2", "control=damping"]``.

    Returns:
        The keyword arguments, in the order given.

    Raises:
        ValueError: If an item has no ``=`` or an empty key.
    """
    out: dict[str, Any] = {}
    for item in items or ():
        key, sep, raw = str(item).partition("=")
        key = key.strip()
        if not sep or not key.isidentifier():
            raise ValueError(
                f"`--env-kwargs` items must look like KEY=VALUE (e.g. omega0=1.2), got {item!r}."
            )
        raw = raw.strip()
        try:
            value: Any = ast.literal_eval(raw)
        except (ValueError, SyntaxError):
            value = raw
        out[key] = value
    return out


def check_env_id(env_id: str) -> str:
    """Return ``env_id`` if Gymnasium knows it (after importing ``gear_env``), else raise."""
    import gear_env  # noqa: F401  (registers gear_env/HelicalGear-v0)

    try:
        gym.spec(env_id)
    except Exception:  # gymnasium raises several error types (NameNotFound, VersionNotFound...)
        raise ValueError(
            f"`--env` must be a registered Gymnasium id such as {DEFAULT_ENV_ID!r}, got {env_id!r}."
        ) from None
    return env_id


def env_class(env_id: str) -> type:
    """The class that ``gym.make(env_id)`` instantiates."""
    spec = gym.spec(check_env_id(env_id))
    entry = spec.entry_point
    if callable(entry):
        return entry
    module, _, name = str(entry).partition(":")

    return getattr(importlib.import_module(module), name)


def check_env_kwargs(env_id: str, env_kwargs: Mapping[str, Any]) -> dict[str, Any]:
    """Reject keyword arguments that the env's constructor does not take.

    Values are validated by the env itself when it is built (``make_env``).
    """
    cls = env_class(env_id)
    params = inspect.signature(cls.__init__).parameters
    takes_var = any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values())
    allowed = [n for n, p in params.items() if n != "self" and p.kind is not p.VAR_KEYWORD]
    for key in env_kwargs:
        if key not in params and not takes_var:
            raise ValueError(
                f"`--env-kwargs` key {key!r} is not an argument of {env_id}; "
                f"expected one of {', '.join(allowed)}."
            )
    return dict(env_kwargs)


def make_env(env_id: str = DEFAULT_ENV_ID, env_kwargs: Mapping[str, Any] | None = None, **extra):
    """Build one env with ``gym.make``, turning constructor errors into one-sentence ValueErrors.

    Args:
        env_id: A registered id.
        env_kwargs: Constructor keywords of the env.
        **extra: Further ``gym.make`` keywords (``render_mode``, ``max_episode_steps``).

    Returns:
        The wrapped env.
    """
    kwargs = check_env_kwargs(env_id, env_kwargs or {})
    try:
        return gym.make(env_id, **kwargs, **extra)
    except ValueError:
        raise
    except TypeError as exc:  # a value of the wrong type that the env did not catch itself
        raise ValueError(f"`--env-kwargs` {kwargs!r} were rejected by {env_id}: {exc}.") from None
