"""gear_env: nonlinear helical-gear dynamics, chaos analysis and a Gymnasium benchmark.

Importing the package registers ``gear_env/HelicalGear-v0`` with Gymnasium.
"""

from __future__ import annotations

import os

# The batched kernel runs in numba's OpenMP layer. With libgomp's default (active,
# spinning) wait policy, a parallel region on a busy 2-core machine waits for a
# descheduled thread: a 16-env, one-period advance_batch took 4.4 ms instead of 0.14 ms
# under load ~4 (measured; see the closing note of issue 4). The policy is read when
# OpenMP starts, so it is set here, before anything of ours imports numba, unless the
# user chose one.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

from gymnasium.envs.registration import register, registry  # noqa: E402

from gear_env.params import GearGeometry, ModelParams  # noqa: E402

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
