"""Stable-Baselines3 ``VecEnv`` over the native vector env (SB3 rejects Gymnasium vector envs).

Where the native vector env is unavailable (Gymnasium 0.29, ``gear_env._compat``),
:func:`make_sb3_vec_env` returns :class:`GearDummyVecEnv`, SB3's ``DummyVecEnv`` over
single envs, with the same seeding, episodes and info keys.

Example:
    >>> from gear_env.envs.sb3 import make_sb3_vec_env
    >>> venv = make_sb3_vec_env(num_envs=4, seed=0)
    >>> venv.reset().shape
    (4, 19)
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv
from stable_baselines3.common.vec_env.base_vec_env import (
    VecEnv,
    VecEnvIndices,
    VecEnvObs,
    VecEnvStepReturn,
)

from gear_env import _validate as v
from gear_env._compat import NATIVE_VECTOR, AutoresetMode
from gear_env.envs.helical_gear import HelicalGearEnv
from gear_env.envs.vector import HelicalGearVectorEnv


class GearSB3VecEnv(VecEnv):
    """SB3 ``VecEnv`` adapter of :class:`~gear_env.envs.vector.HelicalGearVectorEnv`.

    The vector env runs with ``AutoresetMode.SAME_STEP``, which is SB3's convention: a
    finished sub-env is reset inside ``step_wait``, its last observation is in
    ``infos[i]["terminal_observation"]`` and ``infos[i]["TimeLimit.truncated"]`` says
    whether the episode was cut by the time limit rather than by divergence.

    Args:
        venv: The native vector env; it must use ``autoreset_mode=SAME_STEP``.
        info_keys: Keys of the env's info copied into SB3's per-env info dicts; None
            (default) copies all of them, ``()`` none (fastest).

    Seeding follows SB3: ``seed(s)`` makes the next ``reset()`` seed sub-env i with
    ``s + i``, i.e. exactly a single ``HelicalGearEnv`` reset with that seed.
    """

    def __init__(self, venv: HelicalGearVectorEnv, *, info_keys: Sequence[str] | None = None):
        if not isinstance(venv, HelicalGearVectorEnv):
            raise ValueError(f"`venv` must be a HelicalGearVectorEnv, got {type(venv).__name__}.")
        if venv.autoreset_mode != AutoresetMode.SAME_STEP:
            raise ValueError(
                f"`venv` must use autoreset_mode SAME_STEP, got {venv.autoreset_mode.value!r}."
            )
        self.venv = venv
        self.info_keys = None if info_keys is None else tuple(info_keys)
        self._actions: np.ndarray | None = None
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)
        self.render_mode = venv.render_mode

    def _infos(self, infos: dict[str, Any], idx: Sequence[int]) -> list[dict[str, Any]]:
        """Split Gymnasium vector infos into SB3's per-env dicts (only set entries)."""
        keys = [k for k in infos if not k.startswith("_") and k not in ("final_obs", "final_info")]
        if self.info_keys is not None:
            keys = [k for k in keys if k in self.info_keys]
        idx = list(idx)
        out: list[dict[str, Any]] = [{} for _ in idx]
        for k in keys:
            values = infos[k]
            # Python scalars for 1-D numeric columns (one conversion per column), rows
            # (arrays) for the others.
            col = values.tolist() if values.ndim == 1 and values.dtype != object else values
            mask = infos["_" + k]
            if mask.all():
                for d, i in zip(out, idx, strict=True):
                    d[k] = col[i]
            else:
                for d, i in zip(out, idx, strict=True):
                    if mask[i]:
                        d[k] = col[i]
        return out

    def reset(self) -> VecEnvObs:
        """Reset every sub-env with the seeds/options set by ``seed``/``set_options``."""
        seeds = self._seeds if any(s is not None for s in self._seeds) else None
        options: dict[str, Any] = {}
        for key in ("omega0", "variance"):
            vals = [o.get(key) for o in self._options]
            if all(x is None for x in vals):
                continue
            if any(x is None for x in vals):
                raise ValueError(
                    f"`options['{key}']` must be set for every sub-env or none, got {vals!r}."
                )
            per_env = np.empty(self.num_envs, dtype=object)  # an array: one value per env
            per_env[:] = vals
            options[key] = per_env
        obs, infos = self.venv.reset(seed=seeds, options=options or None)
        self.reset_infos = self._infos(infos, range(self.num_envs))
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        """Store the actions of the next ``step_wait``."""
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        """Step all sub-envs; finished ones are reset in the same call (SB3 semantics)."""
        obs, rewards, terminated, truncated, infos = self.venv.step(self._actions)
        dones = terminated | truncated
        out = self._infos(infos, range(self.num_envs))
        if dones.any():
            final = infos["final_info"]
            final_obs = infos["final_obs"]
            for i in np.flatnonzero(dones):
                ep = {
                    k: final[k][i]
                    for k in final
                    if not k.startswith("_")
                    and final["_" + k][i]
                    and (self.info_keys is None or k in self.info_keys)
                }
                ep["terminal_observation"] = final_obs[i]
                ep["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
                out[i] = ep
        return obs, rewards.astype(np.float32), dones, out

    def close(self) -> None:
        """Close the vector env."""
        self.venv.close()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """Attribute of the vector env, once per requested sub-env."""
        value = getattr(self.venv, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set an attribute of the vector env (shared by all sub-envs)."""
        setattr(self.venv, attr_name, value)

    def env_method(
        self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs
    ) -> list[Any]:
        """Call a method of the vector env once per requested sub-env index."""
        method = getattr(self.venv, method_name)
        return [method(*method_args, **method_kwargs) for _ in self._get_indices(indices)]

    def env_is_wrapped(
        self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None
    ) -> list[bool]:
        """Sub-envs are not Gymnasium-wrapped (the time limit is built in)."""
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        """The sub-envs' frames (render_mode "rgb_array")."""
        frames = self.venv.render()
        return [None] * self.num_envs if frames is None else list(frames)


class GearDummyVecEnv(DummyVecEnv):
    """SB3's ``DummyVecEnv`` over single envs: `make_sb3_vec_env` without the native vector env.

    Sub-env i is a ``HelicalGearEnv`` behind Gymnasium's ``TimeLimit``; SB3 seeds it with
    ``s + i`` and resets it inside ``step_wait``, so its episodes are those of the native
    adapter bit for bit, one Python step per sub-env instead of one parallel region.

    Args:
        env_fns: Callables that build the sub-envs.
        info_keys: As for :class:`GearSB3VecEnv`; SB3's own keys
            (``terminal_observation``, ``TimeLimit.truncated``) are always kept.
    """

    _SB3_KEYS = frozenset(("terminal_observation", "TimeLimit.truncated"))

    def __init__(self, env_fns, *, info_keys: Sequence[str] | None = None):
        super().__init__(env_fns)
        self.info_keys = None if info_keys is None else frozenset(info_keys)

    def _keep(self, info: dict[str, Any]) -> dict[str, Any]:
        return {k: x for k, x in info.items() if k in self.info_keys or k in self._SB3_KEYS}

    def reset(self) -> VecEnvObs:
        """Reset every sub-env with the seeds/options set by ``seed``/``set_options``."""
        obs = super().reset()
        if self.info_keys is not None:
            self.reset_infos = [self._keep(info) for info in self.reset_infos]
        return obs

    def step_wait(self) -> VecEnvStepReturn:
        """Step all sub-envs; finished ones are reset in the same call (SB3 semantics)."""
        obs, rewards, dones, infos = super().step_wait()
        if self.info_keys is not None:
            infos = [self._keep(info) for info in infos]
        return obs, rewards, dones, infos


def _single_env(max_episode_steps: int | None, env_kwargs: dict[str, Any]) -> gym.Env:
    env = HelicalGearEnv(**env_kwargs)
    return env if max_episode_steps is None else gym.wrappers.TimeLimit(env, max_episode_steps)


def make_sb3_vec_env(
    num_envs: int = 8,
    *,
    seed: int | None = None,
    info_keys: Sequence[str] | None = None,
    **env_kwargs: Any,
) -> GearSB3VecEnv:
    """Build the SB3 adapter over a new native vector env.

    Args:
        num_envs: Number of sub-envs.
        seed: If given, the first ``reset()`` seeds sub-env i with ``seed + i``.
        info_keys: See :class:`GearSB3VecEnv`.
        **env_kwargs: Keywords of ``HelicalGearVectorEnv`` (control, omega0, ...);
            ``autoreset_mode`` is fixed to SAME_STEP.

    Returns:
        The SB3 ``VecEnv``: a :class:`GearSB3VecEnv`, or where the native vector env is
        unavailable (``gear_env._compat.FALLBACK_NOTE``) a :class:`GearDummyVecEnv`.
    """
    if "autoreset_mode" in env_kwargs:
        raise ValueError(
            f"`autoreset_mode` is fixed to SAME_STEP for SB3, got {env_kwargs['autoreset_mode']!r}."
        )
    if not NATIVE_VECTOR:
        n = v.integer_at_least("num_envs", num_envs, 1)
        limit = env_kwargs.pop("max_episode_steps", 256)  # the native env's default
        if limit is not None:
            limit = v.integer_at_least("max_episode_steps", limit, 1)
        HelicalGearEnv(**env_kwargs)  # bad keywords fail here, not in the first sub-env
        fns = [functools.partial(_single_env, limit, env_kwargs) for _ in range(n)]
        fallback = GearDummyVecEnv(fns, info_keys=info_keys)
        if seed is not None:
            fallback.seed(seed)
        return fallback
    venv = HelicalGearVectorEnv(num_envs, autoreset_mode=AutoresetMode.SAME_STEP, **env_kwargs)
    adapter = GearSB3VecEnv(venv, info_keys=info_keys)
    if seed is not None:
        adapter.seed(seed)
    return adapter
