"""reward="return": the observation-only period-p return residual (issue 27 item 3).

The residual R = min_{p <= 8} |z_new - z_new-p| of the observed (scaled, clipped,
float32) Poincaré points: 0 on a period-p orbit for every p <= 8, > 0 on chaotic
motion, computed from exactly what the agent observes (rebuilt here from the
observations alone), the same bits in the single env (serial core), the native vector
env (SIMD core) and the scalar parallel core, and carried by get_state/set_state.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import SyncVectorEnv

import gear_env
from gear_env._compat import HAS_AUTORESET_MODE, NATIVE_VECTOR, AutoresetMode
from gear_env.envs import HelicalGearEnv, HelicalGearVectorEnv
from gear_env.envs.step import RETURN_MAX_PERIOD, return_residual_nb

SENSING = {"observe": "x13", "sensor_noise": 0.02, "rate_limit": 1.0}
native_only = pytest.mark.skipif(
    not NATIVE_VECTOR, reason="the native vector env needs Gymnasium's 1.x vector API")


@pytest.mark.parametrize("n_dim", [1, 2])
@pytest.mark.parametrize("p", range(1, RETURN_MAX_PERIOD + 1))
def test_the_residual_is_zero_on_every_period_p_sequence(p, n_dim):
    rng = np.random.default_rng(p)
    base = rng.uniform(-5.0, 5.0, (p, n_dim))  # p distinct points: a period-p orbit
    z = np.array([base[j % p] for j in range(RETURN_MAX_PERIOD + 1)])
    # Exactly 0: the newest point and the one p back are the same floats.
    assert return_residual_nb(z) == 0.0
    # Broken periodicity: the residual is the smallest distance to the earlier points.
    z[-1] += 0.25
    want = np.min(np.linalg.norm(z[-1] - z[:-1], axis=1))
    assert return_residual_nb(z) == pytest.approx(want, rel=1e-15)
    assert want > 0.0


def _observed_points(prev_obs, obs, cfg):
    """The agent's view: the K points of its last two observations, newest last."""
    k = cfg.history
    if cfg.observe == "x13":
        return np.concatenate([prev_obs[:k], obs[k - 1 : k]]).astype(np.float64)[:, None]
    prev = prev_obs[: 2 * k].reshape(k, 2)
    new = obs[2 * k - 2 : 2 * k].reshape(1, 2)
    return np.concatenate([prev, new]).astype(np.float64)


@pytest.mark.parametrize("kw", [{}, SENSING, {**SENSING, "sensor_noise": 0.0}],
                         ids=["full", "x13 noisy", "x13"])
def test_the_reward_is_minus_the_residual_of_the_observations(kw):
    # effort_weight 0: r = -R exactly; R rebuilt from the float32 observations alone.
    env = HelicalGearEnv(reward="return", effort_weight=0.0, warmup_periods=50, **kw)
    obs, _ = env.reset(seed=3)
    rng = np.random.default_rng(0)
    rewards = []
    for _ in range(40):
        prev = obs
        obs, r, _, _, _ = env.step(rng.uniform(-1, 1, 1))
        z = _observed_points(prev, obs, env.config)
        assert z.shape[0] == RETURN_MAX_PERIOD + 1
        assert r == -np.min(np.linalg.norm(z[-1] - z[:-1], axis=1))
        rewards.append(r)
    # Chaotic at the default ω0 = 1.2: never a repeat (> 0 at every step).
    assert max(rewards) < 0.0


def test_the_effort_enters_as_in_the_other_rewards():
    kw = {"warmup_periods": 50, "effort_weight": 0.3}
    a = HelicalGearEnv(reward="return", **kw)
    b = HelicalGearEnv(reward="return", **{**kw, "effort_weight": 0.0})
    d = HelicalGearEnv(reward="dispersion", **kw)
    for env in (a, b, d):
        env.reset(seed=5)
    for u in (0.9, -0.4, 0.0, 1.0):
        _, ra, _, _, info = a.step(np.array([u]))
        _, rb, _, _, _ = b.step(np.array([u]))
        _, rd, _, _, dinfo = d.step(np.array([u]))
        assert info["effort"] == pytest.approx(u * u)
        assert ra == rb - 0.3 * info["effort"]  # r = -R - effort_weight · effort, rb = -R
        assert rd == -dinfo["dispersion"] - 0.3 * dinfo["effort"]  # the same convention


def test_the_residual_is_zero_on_a_noise_free_periodic_orbit():
    # ω = 0.85 without noise is period-1 (HelicalGearEnv docstring, tests/test_env_accuracy);
    # after 2000 periods the orbit has converged below float32's resolution of the
    # observation, so the newest observed point repeats the previous one exactly.
    for kw in ({}, {**SENSING, "sensor_noise": 0.0}):
        env = HelicalGearEnv(reward="return", omega0=0.85, variance=0.0, effort_weight=0.0,
                             warmup_periods=2000, **kw)
        env.reset(seed=0)
        for _ in range(5):
            _, r, _, _, info = env.step(np.zeros(1))
            assert info["period"] == 1
            assert r == 0.0
        # The noisy sensor breaks the exact repeat: the residual sees what the agent sees.
        env = HelicalGearEnv(reward="return", omega0=0.85, variance=0.0, effort_weight=0.0,
                             warmup_periods=2000, **{**kw, "sensor_noise": 0.02,
                                                     "observe": "x13"})
        env.reset(seed=0)
        assert env.step(np.zeros(1))[1] < 0.0


def test_the_residual_is_positive_on_chaotic_motion():
    env = HelicalGearEnv(reward="return", effort_weight=0.0, warmup_periods=200)
    env.reset(seed=1)
    rs = np.array([env.step(np.zeros(1))[1] for _ in range(64)])
    assert (rs < 0.0).all()
    assert -rs.mean() > 0.05  # chaotic: the points never come back closely


def test_state_round_trip_carries_the_history():
    env = HelicalGearEnv(reward="return", warmup_periods=50, **SENSING)
    env.reset(seed=2)
    for _ in range(3):
        env.step(np.array([0.5]))
    state = env.unwrapped.get_state()
    twin = HelicalGearEnv(reward="return", warmup_periods=50, **SENSING)
    twin.set_state(state)
    for u in (0.3, -1.0, 0.7, 0.1):
        got, want = twin.step(np.array([u])), env.step(np.array([u]))
        assert got[1] == want[1]
        assert np.array_equal(got[0], want[0])


def test_bad_options_are_refused_with_one_sentence():
    with pytest.raises(ValueError, match=r"`reward` must be one of .*'return', got 'returns'\."):
        HelicalGearEnv(reward="returns")
    with pytest.raises(ValueError, match="periods_per_step <= history"):
        HelicalGearEnv(reward="return", history=2, periods_per_step=3, warmup_periods=3)
    # A refused action draws no sensor noise: the episode continues as if never tried.
    env = HelicalGearEnv(reward="return", warmup_periods=50, **SENSING)
    ref = HelicalGearEnv(reward="return", warmup_periods=50, **SENSING)
    env.reset(seed=4)
    ref.reset(seed=4)
    with pytest.raises(ValueError, match="action"):
        env.step(np.array([np.nan]))
    assert env.step(np.array([0.2]))[1] == ref.step(np.array([0.2]))[1]


@native_only
@pytest.mark.parametrize("simd", [True, False])
@pytest.mark.parametrize("kw", [{}, SENSING, {"periods_per_step": 2, "history": 3}],
                         ids=["full", "x13", "P=2 K=3"])
def test_single_and_vector_env_agree_bit_for_bit(kw, simd):
    kw = {"reward": "return", "warmup_periods": 6, "steps_per_period": 32,
          "omega0": (0.9, 1.3), **kw}
    n, limit = 5, 5
    native = HelicalGearVectorEnv(n, max_episode_steps=limit, **kw)
    native._core.simd = simd  # the SIMD core, or the scalar kernel per env
    sync_kw = {"autoreset_mode": AutoresetMode.NEXT_STEP} if HAS_AUTORESET_MODE else {}
    sync = SyncVectorEnv(
        [lambda: gym.make(gear_env.ENV_ID, max_episode_steps=limit, **kw) for _ in range(n)],
        **sync_kw)
    obs, _ = native.reset(seed=11)
    want, _ = sync.reset(seed=11)
    assert np.array_equal(obs, want)
    rng = np.random.default_rng(1)
    rewards = []
    for _ in range(12):
        a = rng.uniform(-1.2, 1.2, (n, 1))
        got, exp = native.step(a), sync.step(a)
        for j in range(4):
            assert np.array_equal(got[j], exp[j])
        rewards.append(got[1])
    assert (np.array(rewards) < 0.0).mean() > 0.5  # the autoreset steps read 0
