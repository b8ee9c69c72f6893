"""TorchRL: the registered env passes check_env_specs as a 4-env GymEnv (issue 11)."""

from __future__ import annotations

import pytest

torchrl_envs = pytest.importorskip("torchrl.envs")
pytest.importorskip("torchrl.envs.libs.gym")

import gear_env  # noqa: E402, F401


def test_torchrl_gymenv_num_envs_4_passes_check_env_specs():
    from torchrl.envs.libs.gym import GymEnv
    from torchrl.envs.utils import check_env_specs

    # "module:id" makes the AsyncVectorEnv workers import gear_env (which registers it).
    try:
        env = GymEnv("gear_env:gear_env/HelicalGear-v0", num_envs=4, warmup_periods=10)
    except ImportError as err:
        # TorchRL itself refuses Gymnasium [1.0, 1.1) ("TorchRL does not support gymnasium
        # 1.0 versions due to incompatible changes"); 0.29 and >= 1.1 are tested here.
        if "does not support gymnasium 1.0" not in str(err):
            raise
        pytest.skip("TorchRL refuses Gymnasium 1.0.x (its GYMNASIUM_1_ERROR)")
    check_env_specs(env)
    td = env.rollout(3)
    assert td.batch_size == (4, 3)
    assert "period" in td["next"].keys() and "dispersion" in td["next"].keys()
    env.close()
