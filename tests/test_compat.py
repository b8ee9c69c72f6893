"""gear_env._compat: one decision per Gymnasium difference, and the documented fallback.

These tests run on every supported Gymnasium line (.ci/run: the newest 1.x and 0.29.1);
each checks what the installed line must give.
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.error import DependencyNotInstalled

import gear_env
from gear_env import _compat, suite
from gear_env._compat import FALLBACK_NOTE, HAS_VECTOR_API, NATIVE_VECTOR, AutoresetMode
from gear_env.envs import HelicalGearEnv, HelicalGearVectorEnv
from gear_env.envs import sb3 as gear_sb3

ENV_PAGE = Path(__file__).resolve().parents[1] / "docs" / "ENV.md"
IDS = [gear_env.ENV_ID, *(s.id for s in suite.SPLITS)]


def _flat(text: str) -> str:
    return " ".join(text.split())


def test_flags_describe_the_installed_gymnasium():
    vector_api_1x = not hasattr(gym.vector.VectorEnv, "step_wait")
    assert HAS_VECTOR_API is vector_api_1x
    assert _compat.HAS_AUTORESET_MODE is hasattr(gym.vector, "AutoresetMode")
    assert NATIVE_VECTOR is (HAS_VECTOR_API and _compat.HAS_VECTOR_ENTRY_POINT)
    # Gymnasium 1.1's enum, or ours with the same members and values.
    assert {m.name: m.value for m in AutoresetMode} == {
        "NEXT_STEP": "NextStep", "SAME_STEP": "SameStep", "DISABLED": "Disabled"}
    if _compat.HAS_AUTORESET_MODE:
        assert AutoresetMode is gym.vector.AutoresetMode


def test_fallback_sentence_is_documented_on_the_env_page():
    assert FALLBACK_NOTE.count(". ") == 0 and FALLBACK_NOTE.endswith(".")  # one sentence
    assert _flat(FALLBACK_NOTE) in _flat(ENV_PAGE.read_text())


def test_every_id_is_registered_and_makes_a_single_env_on_this_line():
    assert len(IDS) == 14 + len(suite.SPLITS_V1)  # v0 and HelicalGear-v0: 14, as before
    for env_id in IDS:
        spec = gym.spec(env_id)
        # The native vector env is the vector entry point exactly where it can be built.
        expected = "gear_env.envs.vector:HelicalGearVectorEnv" if NATIVE_VECTOR else None
        assert spec.vector_entry_point == expected, env_id
        assert spec.max_episode_steps is not None
    env = gym.make(IDS[-1], warmup_periods=5)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    env.close()


@pytest.mark.skipif(NATIVE_VECTOR, reason="the native vector env is available on this Gymnasium")
def test_without_the_vector_api_the_native_env_names_the_fallback():
    with pytest.raises(DependencyNotInstalled) as err:
        HelicalGearVectorEnv(2)
    assert FALLBACK_NOTE in str(err.value) and gym.__version__ in str(err.value)
    with pytest.raises(gym.error.Error, match="vector entry point"):
        gym.make_vec(gear_env.ENV_ID, num_envs=2, vectorization_mode="custom")


def test_make_vec_sync_autoresets_as_this_line_documents():
    """Sub-env i == a single env seeded s + i; the autoreset step follows the line's rule.

    0.29's SyncVectorEnv resets a finished sub-env in the same step (its last
    observation in ``info["final_observation"]``); 1.x's resets it on the next step.
    """
    n, limit = 2, 4
    envs = gym.make_vec(gear_env.ENV_ID, num_envs=n, vectorization_mode="sync",
                        wrappers=[lambda e: gym.wrappers.TimeLimit(e, limit)], warmup_periods=5)
    singles = [HelicalGearEnv(warmup_periods=5) for _ in range(n)]
    obs, _ = envs.reset(seed=11)
    np.testing.assert_array_equal(obs, [e.reset(seed=11 + i)[0] for i, e in enumerate(singles)])
    act = np.full((n, 1), 0.2, dtype=np.float32)
    for _ in range(limit):
        obs, _, term, trunc, info = envs.step(act)
        last = [e.step(act[i])[0] for i, e in enumerate(singles)]
    assert trunc.all() and not term.any()
    restart = [e.reset()[0] for e in singles]  # the generator continues, as in an autoreset
    if HAS_VECTOR_API:  # NEXT_STEP
        np.testing.assert_array_equal(obs, last)
        obs, rew, *_ = envs.step(act)
        np.testing.assert_array_equal(rew, 0.0)
    else:  # 0.29: same step
        np.testing.assert_array_equal(np.stack(info["final_observation"]), last)
    np.testing.assert_array_equal(obs, restart)
    envs.close()


@pytest.mark.parametrize("info_keys", [None, ("effort", "mesh_frequencies")])
def test_sb3_fallback_gives_the_native_adapters_episodes_bit_for_bit(monkeypatch, info_keys):
    kw = {"seed": 3, "info_keys": info_keys, "max_episode_steps": 5, "warmup_periods": 10,
          "control": "both", "omega0": (0.9, 1.3)}
    # The native adapter where it exists; the single envs seeded s + i on every line.
    reference = gear_sb3.make_sb3_vec_env(3, **kw) if NATIVE_VECTOR else None
    monkeypatch.setattr(gear_sb3, "NATIVE_VECTOR", False)  # the 0.29 path, on any line
    fallback = gear_sb3.make_sb3_vec_env(3, **kw)
    assert isinstance(fallback, gear_sb3.GearDummyVecEnv)
    singles = [gym.wrappers.TimeLimit(HelicalGearEnv(**{k: kw[k] for k in
                                                        ("warmup_periods", "control", "omega0")}), 5)
               for _ in range(3)]
    obs = fallback.reset()
    np.testing.assert_array_equal(obs, [e.reset(seed=3 + i)[0] for i, e in enumerate(singles)])
    if reference is not None:
        np.testing.assert_array_equal(obs, reference.reset())
    acts = np.random.default_rng(0).uniform(-1, 1, (12, 3, 2)).astype(np.float32)
    for t, a in enumerate(acts):  # two autoresets (steps 5 and 10)
        obs, rew, dones, infos = fallback.step(a)
        assert rew.dtype == np.float32 and dones.dtype == np.bool_
        assert dones.all() == (t % 5 == 4)
        for info in infos:
            if info_keys is not None:
                assert set(info) - {"terminal_observation", "TimeLimit.truncated"} == set(info_keys)
        if reference is None:
            continue
        obs2, rew2, dones2, infos2 = reference.step(a)
        np.testing.assert_array_equal(obs, obs2)
        np.testing.assert_array_equal(rew, rew2)
        np.testing.assert_array_equal(dones, dones2)
        for i1, i2, done in zip(infos, infos2, dones, strict=True):
            if not done:  # DummyVecEnv flags every step; the native adapter only the last
                assert i1.pop("TimeLimit.truncated") is False
            assert set(i1) == set(i2)
            for k in i1:
                np.testing.assert_array_equal(i1[k], i2[k], err_msg=k)


def test_sb3_fallback_refuses_bad_arguments_in_one_sentence(monkeypatch):
    monkeypatch.setattr(gear_sb3, "NATIVE_VECTOR", False)
    with pytest.raises(ValueError, match="num_envs"):
        gear_sb3.make_sb3_vec_env(0)
    with pytest.raises(ValueError, match="max_episode_steps"):
        gear_sb3.make_sb3_vec_env(2, max_episode_steps=0)
    with pytest.raises(ValueError, match="control"):
        gear_sb3.make_sb3_vec_env(2, control="pitch")
