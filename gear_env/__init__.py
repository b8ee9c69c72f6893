"""gear_env: nonlinear helical-gear dynamics, chaos analysis and a Gymnasium benchmark.

Importing the package registers ``gear_env/HelicalGear-v0`` with Gymnasium.
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

from gear_env.params import GearGeometry, ModelParams

__all__ = ["GearGeometry", "ModelParams", "__version__"]
__version__ = "0.1.0"

ENV_ID = "gear_env/HelicalGear-v0"

if ENV_ID not in registry:
    register(
        id=ENV_ID,
        entry_point="gear_env.envs.helical_gear:HelicalGearEnv",
        vector_entry_point="gear_env.envs.vector:HelicalGearVectorEnv",
        max_episode_steps=256,
    )
