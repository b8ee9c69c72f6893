"""``observe_plant=True``: the drawn plant appended to the observation (CARL's visible mode).

Checked by hand: the entries against the episode's draws and the ``plant=`` ranges; the
trajectory, reward and the rest of the observation bit for bit against
``observe_plant=False``; the vector env against the single env; both env checkers.
"""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import gear_env  # noqa: F401  (registers the ids)
from gear_env._compat import NATIVE_VECTOR
from gear_env.envs.helical_gear import HelicalGearEnv
from gear_env.envs.vector import HelicalGearVectorEnv

FAST = {"warmup_periods": 20, "steps_per_period": 32, "omega0": (1.19, 1.23)}
PLANT = {"mu": (0.0, 0.3), "xi_scale": (0.85, 1.05), "f_at": (0.2, 0.23),
         "stiffness": ("constant", "contact-length")}


def _expected(env):
    """The four entries computed here from the episode's model and the ranges."""
    p = env.episode_params
    scale = p.xi1[0] / HelicalGearEnv(**FAST).params.xi1[0]
    row = ("constant", "contact-length").index(p.stiffness)
    raw = [(p.mu, PLANT["mu"]), (scale, PLANT["xi_scale"]), (p.f_at, PLANT["f_at"])]
    return np.array([2 * (x - lo) / (hi - lo) - 1 for x, (lo, hi) in raw] + [2.0 * row - 1],
                    dtype=np.float32)


@pytest.mark.parametrize("observe", ["full", "x13"])
def test_plant_entries_and_a_bit_identical_future(observe):
    kw = {"plant": PLANT, "observe": observe, "sensor_noise": 0.02, **FAST}
    off, on = HelicalGearEnv(**kw), HelicalGearEnv(observe_plant=True, **kw)
    n = off.observation_space.shape[0]
    assert on.observation_space.shape == (n + 4,)
    np.testing.assert_array_equal(on.observation_space.low[n:], -1.0)
    np.testing.assert_array_equal(on.observation_space.high[n:], 1.0)
    np.testing.assert_array_equal(on.observation_space.low[:n], off.observation_space.low)
    rng = np.random.default_rng(0)
    rows = set()
    for seed in range(3, 7):  # new draws every episode (seed 5: contact-length)
        o_off, i_off = off.reset(seed=seed)
        o_on, i_on = on.reset(seed=seed)
        tail = o_on[n:].copy()
        np.testing.assert_allclose(tail, _expected(on), rtol=0, atol=1e-6)
        rows.add(float(tail[3]))
        np.testing.assert_array_equal(o_on[:n], o_off)
        assert on.observation_space.contains(o_on)
        for _ in range(5):
            a = rng.uniform(-1, 1, 1)
            o_off, r_off, _, _, i_off = off.step(a)
            o_on, r_on, _, _, i_on = on.step(a)
            np.testing.assert_array_equal(o_on[:n], o_off)
            np.testing.assert_array_equal(o_on[n:], tail)  # constant over the episode
            np.testing.assert_array_equal(i_on["state"], i_off["state"])
            assert r_on == r_off
    assert rows == {-1.0, 1.0}  # both stiffness modes were drawn


@pytest.mark.skipif(not NATIVE_VECTOR, reason="HelicalGearVectorEnv needs Gymnasium's 1.x "
                    "gymnasium.vector.VectorEnv (absent on 0.29)")
def test_vector_env_i_equals_single_env_with_observe_plant():
    n, s = 3, 7
    kw = {"plant": PLANT, "observe_plant": True, **FAST}
    vec = HelicalGearVectorEnv(n, max_episode_steps=4, **kw)
    obs, _ = vec.reset(seed=s)
    singles = [gym.make("gear_env/HelicalGear-v0", max_episode_steps=4, **kw) for _ in range(n)]
    np.testing.assert_array_equal(obs, np.array([e.reset(seed=s + i)[0]
                                                 for i, e in enumerate(singles)]))
    rng = np.random.default_rng(1)
    for _ in range(4):  # up to the truncation (the next step autoresets)
        a = rng.uniform(-1, 1, (n, 1))
        obs, rew, *_ = vec.step(a)
        assert vec.single_observation_space.contains(obs[0])
        for i, e in enumerate(singles):
            o, r, *_ = e.step(a[i])
            np.testing.assert_array_equal(obs[i], o)
            assert rew[i] == r
    # The autoreset draws a new plant into the tail.
    obs, *_ = vec.step(np.zeros((n, 1)))
    for i in range(n):
        np.testing.assert_allclose(obs[i, -4:], _expected(vec_env_unwrapped(vec, i)), atol=1e-6)


def vec_env_unwrapped(vec, i):
    """A stand-in with ``episode_params`` of sub-env i (what `_expected` reads)."""

    class _Sub:
        episode_params = vec._core.episode_params(i)

    return _Sub()


def test_both_checkers_pass_with_observe_plant():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for observe in ("full", "x13"):
            gym_check_env(gym.make("gear_env/Plant-test-v0", observe_plant=True,
                                   observe=observe).unwrapped, skip_render_check=True)
            sb3_check_env(gym.make("gear_env/Plant-train-v0", observe_plant=True,
                                   observe=observe).unwrapped, warn=True)


@pytest.mark.parametrize(("kwargs", "word"), [
    ({"observe_plant": True}, "needs a plant"),
    ({"observe_plant": "yes", "plant": PLANT}, "True or False"),
])
def test_bad_observe_plant_is_one_sentence(kwargs, word):
    with pytest.raises(ValueError, match=word):
        HelicalGearEnv(**kwargs)
