"""LyapunovReward: its twin trajectory is the evaluation's, so its rates sum to λ τ."""

from __future__ import annotations

import numpy as np
import pytest

from agents.learning.rewards import INFO_KEYS, LyapunovReward
from gear_env.analysis.lyapunov import finite_time_lyapunov
from gear_env.envs.sb3 import make_sb3_vec_env


def test_rates_sum_to_the_finite_time_exponent_and_reward_is_shaped():
    steps = 24
    base = make_sb3_vec_env(2, seed=5, info_keys=INFO_KEYS, warmup_periods=30,
                            max_episode_steps=steps, effort_weight=0.01)
    venv = LyapunovReward(base, lyapunov_weight=2.0, effort_weight=0.5)
    venv.reset()
    # _states: the (n, 14) states from either adapter (the native one returns the batch
    # per index, the DummyVecEnv fallback of Gymnasium 0.29 one state per sub-env).
    x0 = venv._states()[1].copy()
    actions = np.array([[0.0], [-0.6]], dtype=np.float32)
    rates, omegas, shaped = [], [], []
    for t in range(steps):
        # The unshaped reward of the same step, from a twin adapter with the same seed.
        obs, rew, dones, infos = venv.step(actions)
        rates.append(venv.last_rates[1])
        omegas.append(infos[1]["mesh_frequencies"][0])
        shaped.append((rew[1], infos[1]["effort"]))
        if t < steps - 1:
            assert not dones.any()
            # The twin's reference trajectory is the env's own state, bit for bit.
            np.testing.assert_array_equal(venv._x, venv._states())
    assert dones.all()  # the time limit; the twins restart with the new episodes
    omegas = np.array(omegas)
    lam = finite_time_lyapunov(x0, omegas, params=venv.params, steps_per_period=128)
    tau = np.sum(2 * np.pi / omegas)
    assert np.sum(rates) / tau == pytest.approx(lam, rel=1e-9, abs=1e-12)
    # Shaping: r' = r_env - 2 rate - (0.5 - 0.01) effort, checked against a plain adapter.
    plain = make_sb3_vec_env(2, seed=5, info_keys=INFO_KEYS, warmup_periods=30,
                             max_episode_steps=steps, effort_weight=0.01)
    plain.reset()
    for t in range(steps):
        _, r_env, _, _ = plain.step(actions)
        r_shaped, effort = shaped[t]
        assert effort == pytest.approx(0.36)
        assert r_shaped == pytest.approx(r_env[1] - 2.0 * rates[t] - 0.49 * effort, abs=1e-5)


def test_bad_weights_are_rejected():
    base = make_sb3_vec_env(1, seed=0, info_keys=INFO_KEYS, warmup_periods=5)
    with pytest.raises(ValueError, match="lyapunov_weight"):
        LyapunovReward(base, lyapunov_weight=-1.0)


def test_env_option_reward_lyapunov_equals_the_wrapper():
    # The same shaping, now inside the env's step core: any client gets it.
    steps = 40
    kw = {"warmup_periods": 30, "max_episode_steps": steps}
    wrapped = LyapunovReward(make_sb3_vec_env(2, seed=3, info_keys=INFO_KEYS, **kw))
    native = make_sb3_vec_env(2, seed=3, info_keys=(*INFO_KEYS, "lyapunov_rate"),
                              reward="lyapunov", **kw)
    wrapped.reset()
    native.reset()
    acts = np.random.default_rng(0).uniform(-1, 1, (steps + 5, 2, 1)).astype(np.float32)
    for a in acts:  # across the time limit: the twins restart with the reset
        _, r1, d1, _ = wrapped.step(a)
        _, r2, d2, i2 = native.step(a)
        np.testing.assert_array_equal(d1, d2)
        np.testing.assert_allclose(r2, r1, rtol=1e-6, atol=1e-7)  # float32 rewards
        # The rates agree to rounding (np.linalg.norm vs the core's sum of squares).
        np.testing.assert_allclose([i["lyapunov_rate"] for i in i2], wrapped.last_rates,
                                   rtol=1e-9, atol=1e-12)


def test_single_env_lyapunov_reward_is_documented_shaping():
    from gear_env.envs import HelicalGearEnv

    env = HelicalGearEnv(reward="lyapunov", lyapunov_weight=2.0, warmup_periods=20)
    env.reset(seed=0)
    for _ in range(5):
        _, r, _, _, info = env.step(np.array([0.3]))
        assert r == -info["dispersion"] - 0.01 * info["effort"] - 2.0 * info["lyapunov_rate"]
        assert -2.0 <= info["lyapunov_rate"] <= 2.0 and info["lyapunov_rate"] != 0.0
