"""Gymnasium envs of the helical gear: ``gear_env/HelicalGear-v0``, single and vector.

- :class:`~gear_env.envs.helical_gear.HelicalGearEnv`: the single env (registered).
- :class:`~gear_env.envs.vector.HelicalGearVectorEnv`: the native vector env, all
  sub-envs in one parallel region per step (``gym.make_vec(..., vectorization_mode=
  "vector_entry_point")``).
- :class:`~gear_env.envs.sb3.GearSB3VecEnv` and :func:`~gear_env.envs.sb3.make_sb3_vec_env`:
  the Stable-Baselines3 adapter (imports stable-baselines3, so it loads on first use).
"""

from __future__ import annotations

import importlib

from gear_env.envs.helical_gear import HelicalGearEnv
from gear_env.envs.vector import HelicalGearVectorEnv

__all__ = ["GearSB3VecEnv", "HelicalGearEnv", "HelicalGearVectorEnv", "make_sb3_vec_env"]


def __getattr__(name: str):
    """Load the SB3 adapter lazily (stable-baselines3 is an optional dependency)."""
    if name in ("GearSB3VecEnv", "make_sb3_vec_env"):
        return getattr(importlib.import_module("gear_env.envs.sb3"), name)
    raise AttributeError(f"module 'gear_env.envs' has no attribute {name!r}")
