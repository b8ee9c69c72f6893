"""gear_env: nonlinear helical-gear dynamics, chaos analysis and a Gymnasium benchmark.

Importing the package registers ``gear_env/HelicalGear-v0``, ``gear_env/TwoStage-v0``
(the two-stage train) and the task suite
(:mod:`gear_env.suite`) with Gymnasium (>= 0.29.1; what differs between Gymnasium lines
is decided once in :mod:`gear_env._compat`).
"""

from __future__ import annotations

import os

# The batched kernel runs in numba's OpenMP layer, one short parallel region per env
# step. How idle OpenMP threads wait decides its speed on a 2-core machine (16-env,
# one-period advance_batch, measured; see benchmarks/bench_env.py):
#   libgomp's default, a long spin: 80 us when idle, but up to 4.4 ms under load ~4,
#     because a spinning thread holds the core a descheduled worker needs;
#   OMP_WAIT_POLICY=PASSIVE (sleep at once): 146 us idle, robust under load;
#   a bounded spin, GOMP_SPINCOUNT=30000: ~90 us idle, ~250 us with both cores busy.
# The bounded spin is used unless the user chose a policy. OpenMP reads it when it
# starts, so it is set here, before anything of ours imports numba.
if "OMP_WAIT_POLICY" not in os.environ and "GOMP_SPINCOUNT" not in os.environ:
    os.environ["GOMP_SPINCOUNT"] = "30000"

from gymnasium.envs.registration import register, registry  # noqa: E402

from gear_env._compat import vector_registration  # noqa: E402
from gear_env._validate import DivergenceError  # noqa: E402
from gear_env.params import GearGeometry, ModelParams  # noqa: E402

__all__ = ["DivergenceError", "GearGeometry", "ModelParams", "__version__"]
__version__ = "0.1.0"

ENV_ID = "gear_env/HelicalGear-v0"

if ENV_ID not in registry:
    register(
        id=ENV_ID,
        entry_point="gear_env.envs.helical_gear:HelicalGearEnv",
        # The native vector env where Gymnasium has the 1.x vector API (gear_env._compat).
        **vector_registration("gear_env.envs.vector:HelicalGearVectorEnv"),
        max_episode_steps=256,
    )

#: The two-stage train (docs/MODEL.md, "Two-stage train"), single and native vector env.
TWO_STAGE_ID = "gear_env/TwoStage-v0"

if TWO_STAGE_ID not in registry:
    register(
        id=TWO_STAGE_ID,
        entry_point="gear_env.envs.twostage:TwoStageEnv",
        **vector_registration("gear_env.envs.twostage:TwoStageVectorEnv"),
        max_episode_steps=256,
    )

from gear_env import suite as _suite  # noqa: E402

_suite.register_all()  # the benchmark's task suite: gear_env/<Task>-<split>-v0
