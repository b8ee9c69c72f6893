"""The rl-zoo3 entries of ``hyperparams/``: read, merged with our trainer's keys, turned into SB3's.

``hyperparams/<algo>.yml`` is rl-baselines3-zoo's format (one entry per env id; rl-zoo3
reads it as it is: tests/test_rl_zoo.py trains every shipped entry through
``rl_zoo3.train``); ``hyperparams/<algo>.train.yml`` holds, under the same env ids, the
keys of our trainer that rl-zoo3 does not know (``TRAIN_KEYS``). :func:`load_hyperparams`
merges the two; :func:`split_hyperparams` turns the result into the algorithm's
constructor keywords and our run settings, the way rl-zoo3's ExperimentManager does.
"""

from __future__ import annotations

import importlib
import os
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from agents.envs import ALGOS, DEFAULT_ENV_ID
from gear_env import _validate as v

HYPERPARAMS_DIR = Path(__file__).resolve().parent / "hyperparams"

# Keys of a zoo entry that are not constructor arguments of the SB3 algorithm.
_META_KEYS = (
    "n_timesteps",
    "n_envs",
    "normalize",
    "env_kwargs",
    "noise_type",
    "noise_std",
    "policy",
    "eval_freq",
    "eval_episodes",
    "save_freq",
    "vec_env_wrapper",
    "backend",
    "imitation",  # bc-ogy, dagger-ogy, dagger-lqr (agents.teaching.imitation)
    "rlpd",  # rlpd-ogy's demonstrations (agents.teaching.rlpd)
    "authority",  # ppo-band's authority curriculum (agents.learning.authority)
    "effort_ramp",  # the effort ramp (agents.learning.effort)
    "effort_adapt",  # the adaptive (hold-constrained) effort weight (agents.learning.effort)
    "frame_stack",  # rl-zoo3's own key: the policy reads the last k observations
)


#: The keys of our trainer that rl-zoo3 does not know (its ExperimentManager hands every
#: unknown key to the algorithm's constructor): they live in ``<algo>.train.yml``.
TRAIN_KEYS = ("backend", "eval_freq", "eval_episodes", "save_freq", "imitation", "rlpd",
              "authority", "effort_ramp", "effort_adapt")


def _entry(file: Path, env_id: str) -> dict[str, Any] | None:
    with open(file) as fh:
        table = yaml.safe_load(fh) or {}
    if env_id in table:
        return dict(table[env_id])
    if "default" in table:
        return dict(table["default"])
    return None


def train_yml(path: str | os.PathLike) -> Path:
    """The side file of a zoo yml: ``ppo.yml`` → ``ppo.train.yml`` (our trainer's keys)."""
    p = Path(path)
    return p.with_name(f"{p.stem}.train.yml")


def load_hyperparams(
    algo: str, env_id: str = DEFAULT_ENV_ID, *, path: str | os.PathLike | None = None
) -> dict[str, Any]:
    """The entry of ``env_id`` in ``agents/learning/hyperparams/<algo>.yml``, with our keys.

    ``<algo>.yml`` is rl-zoo3's format and holds only keys rl-zoo3 knows, so
    ``rl_zoo3.train -conf <algo>.yml`` reads it; the trainer's own keys (``TRAIN_KEYS``:
    ``backend``, ``eval_freq``, ``eval_episodes``, ``save_freq``) are the same env id's
    entry in ``<algo>.train.yml`` beside it (:func:`train_yml`; optional, for ``path``
    too), merged in here.

    Args:
        algo: One of ``ALGOS``.
        env_id: The key of the entry.
        path: Another yml file in the same format.

    Returns:
        The raw entry (strings such as ``lin_3e-4`` and ``dict(net_arch=[64])`` kept).
    """
    v.choice("algo", algo, ALGOS)
    file = Path(path) if path is not None else HYPERPARAMS_DIR / f"{algo}.yml"
    if not file.is_file():
        raise ValueError(f"`hyperparams` must be an existing yml file, got {str(file)!r}.")
    entry = _entry(file, env_id)
    if entry is None:
        with open(file) as fh:
            names = ", ".join(yaml.safe_load(fh) or {})
        raise ValueError(f"`env` must have an entry in {file.name}, got {env_id!r} (entries: {names}).")
    side = train_yml(file)
    extra = (_entry(side, env_id) or {}) if side.is_file() else {}
    wrong = sorted(set(extra) - set(TRAIN_KEYS)) + sorted(set(entry) & set(TRAIN_KEYS))
    if wrong:
        raise ValueError(f"`hyperparams` keys {', '.join(TRAIN_KEYS)} belong in {side.name} and "
                         f"only there (rl-zoo3 reads {file.name}), got {', '.join(wrong)} "
                         f"for {env_id!r}.")
    return {**entry, **extra}


def _schedule(name: str, value: Any):
    """Zoo schedules: ``lin_X`` decays linearly from X to 0; a number is constant."""
    if isinstance(value, str):
        m = re.fullmatch(r"lin_([0-9.eE+-]+)", value.strip())
        if m is None:
            raise ValueError(f"`{name}` must be a number or 'lin_<number>', got {value!r}.")
        start = float(m.group(1))
        return lambda progress_remaining: progress_remaining * start
    return float(value)


def _eval_python(name: str, text: Any) -> Any:
    """Evaluate a zoo string such as ``dict(net_arch=[64, 64])`` in a small namespace."""
    if not isinstance(text, str):
        return text
    import torch  # optional (the `train` extra): torch loads only when a model is trained or loaded

    namespace = {"dict": dict, "nn": torch.nn, "th": torch, "__builtins__": {}}
    try:
        return eval(text, namespace)  # noqa: S307 - the zoo's own format; namespace restricted
    except Exception as exc:
        raise ValueError(f"`{name}` must be a Python expression like dict(...), got {text!r}.") from exc


def split_hyperparams(raw: Mapping[str, Any], n_actions: int) -> tuple[dict[str, Any], dict]:
    """Turn a zoo entry into (SB3 constructor kwargs, meta settings).

    Args:
        raw: The entry, after overrides.
        n_actions: The action dimension (for ``noise_type``).

    Returns:
        ``(model_kwargs, meta)`` where meta has ``n_timesteps``, ``n_envs``, ``policy``,
        ``normalize`` (a dict of VecNormalize kwargs, or None), ``env_kwargs``,
        ``eval_freq``, ``eval_episodes``, ``save_freq``, ``vec_env_wrapper`` and
        ``authority`` (the authority curriculum's schedule, or None), ``effort_ramp``
        (the effort ramp's, or None), ``effort_adapt`` (the adaptive weight's, or None)
        and ``frame_stack`` (observations stacked, 1 = none).
    """
    # optional (the `train` extra): SB3 loads only when training
    from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise

    raw = dict(raw)
    meta: dict[str, Any] = {
        "n_timesteps": v.integer_at_least("n_timesteps", float(raw.get("n_timesteps", 0)), 1),
        "n_envs": v.integer_at_least("n_envs", raw.get("n_envs", 1), 1),
        "policy": raw.get("policy", "MlpPolicy"),
        "env_kwargs": dict(raw.get("env_kwargs") or {}),
        "eval_freq": v.integer_at_least("eval_freq", raw.get("eval_freq", 10_000), 1),
        "eval_episodes": v.integer_at_least("eval_episodes", raw.get("eval_episodes", 5), 1),
        "save_freq": v.integer_at_least("save_freq", raw.get("save_freq", 50_000), 1),
    }
    meta["vec_env_wrapper"] = wrapper_specs(raw.get("vec_env_wrapper"))
    # The authority curriculum's schedule (agents.learning.authority.check_schedule reads it).
    meta["authority"] = raw.get("authority")
    # The effort ramp's (agents.learning.effort.check_ramp reads it).
    meta["effort_ramp"] = raw.get("effort_ramp")
    meta["effort_adapt"] = raw.get("effort_adapt")
    if meta["effort_ramp"] is not None and meta["effort_adapt"] is not None:
        raise ValueError("`effort_ramp` and `effort_adapt` both set the effort weight; expected "
                         "one of them.")
    # rl-zoo3's frame_stack: SB3's VecFrameStack of the last k observations (memory).
    meta["frame_stack"] = v.integer_at_least("frame_stack", raw.get("frame_stack", 1), 1)
    norm = raw.get("normalize", False)
    if isinstance(norm, str):
        norm = _eval_python("normalize", norm)
    if norm is True:
        norm = {}
    meta["normalize"] = dict(norm) if isinstance(norm, Mapping) else None
    if meta["normalize"] is not None and "gamma" in raw:
        meta["normalize"]["gamma"] = float(raw["gamma"])  # the zoo does the same

    kwargs = {k: val for k, val in raw.items() if k not in _META_KEYS}
    for key in ("learning_rate", "clip_range", "clip_range_vf"):
        if key in kwargs:
            kwargs[key] = _schedule(key, kwargs[key])
    if "policy_kwargs" in kwargs:
        kwargs["policy_kwargs"] = _eval_python("policy_kwargs", kwargs["policy_kwargs"])
    if "train_freq" in kwargs and isinstance(kwargs["train_freq"], list):
        kwargs["train_freq"] = tuple(kwargs["train_freq"])
    noise_type = raw.get("noise_type")
    if noise_type is not None:
        sigma = float(raw.get("noise_std", 0.1)) * np.ones(n_actions)
        mean = np.zeros(n_actions)
        if noise_type == "normal":
            kwargs["action_noise"] = NormalActionNoise(mean, sigma)
        elif noise_type == "ornstein-uhlenbeck":
            kwargs["action_noise"] = OrnsteinUhlenbeckActionNoise(mean, sigma)
        else:
            raise ValueError(
                f"`noise_type` must be 'normal' or 'ornstein-uhlenbeck', got {noise_type!r}."
            )
    return kwargs, meta


def wrapper_specs(spec: Any) -> list[tuple[type, dict[str, Any]]]:
    """The zoo's ``vec_env_wrapper``: a class path, or a list of paths / {path: kwargs}."""
    if spec is None:
        return []
    items = spec if isinstance(spec, list) else [spec]
    out = []
    for item in items:
        if isinstance(item, Mapping):
            (path, kwargs), = item.items()
        else:
            path, kwargs = item, {}
        module, _, name = str(path).rpartition(".")
        try:
            cls = getattr(importlib.import_module(module), name)
        except (ImportError, AttributeError, ValueError):
            raise ValueError(
                f"`vec_env_wrapper` must name an importable class, got {path!r}."
            ) from None
        out.append((cls, dict(kwargs or {})))
    return out
