"""gear_env/TwoStage-v0: checkers, determinism, single == vector, state, the kernel, bad input."""

from __future__ import annotations

import copy
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import gear_env
from gear_env import train_dynamics as td
from gear_env._compat import NATIVE_VECTOR
from gear_env.analysis.indicators import DEFAULT_FLOOR, DEFAULT_MAX_PERIOD, period_ratios_nb
from gear_env.envs.twostage import TwoStageEnv, TwoStageVectorEnv
from gear_env.envs.twostage_state import TwoStageState
from gear_env.envs.twostage_step import TS_OBS_CENTER, TS_OBS_SCALE
from gear_env.params import C_DXI
from gear_env.train_params import TwoStageParams

native_only = pytest.mark.skipif(not NATIVE_VECTOR, reason="the native vector env needs "
                                 "Gymnasium's 1.x vector API (absent on 0.29)")
FAST = {"warmup_periods": 12, "steps_per_period": 32}
CONTROLS = ({"control": "frequency"}, {"control": "damping"},
            {"control": "damping", "damped_mesh": 2}, {"control": "both"})


def _rollout(env, seed, n, rng_seed=0):
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng(rng_seed)
    out = [(obs, info["state"])]
    for _ in range(n):
        a = rng.uniform(-1.2, 1.2, env.action_space.shape).astype(np.float32)
        obs, r, te, tr, info = env.step(a)
        out.append((obs, r, te, info["state"], info["mesh_frequencies"], info["dispersion"]))
    return out


def _same(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        for u, w in zip(x, y, strict=True):
            assert np.array_equal(np.asarray(u), np.asarray(w))


def test_registered_with_time_limit_and_documented_spaces():
    env = gym.make(gear_env.TWO_STAGE_ID, history=3, **FAST)
    assert env.spec.max_episode_steps == 256
    assert isinstance(env.unwrapped, TwoStageEnv)
    assert env.observation_space.shape == (4 * 3 + 1 + 2,)
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs) and info["state"].shape == (td.N_STATE,)
    # The observation is the documented scaling of the window's (x_a, x_a', x_b, x_b').
    s = env.unwrapped.get_state()
    want = (s.win[0, -3:] - np.array(TS_OBS_CENTER)) / np.array(TS_OBS_SCALE)
    assert np.array_equal(obs[:12], want.reshape(-1).astype(np.float32))
    assert obs[-1] == np.float32(info["dispersion"]) and obs[-2] == np.float32(0.2)
    assert np.array_equal(s.win[0, -1], info["state"][[td.XA, td.XA_DOT, td.XB, td.XB_DOT]])


@pytest.mark.parametrize("kw", CONTROLS)
def test_gymnasium_and_sb3_checkers_pass_without_warnings(kw):
    env = TwoStageEnv(**kw, **FAST)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym_check_env(env, skip_render_check=True)
        sb3_check_env(env, warn=True)


def test_same_seed_gives_the_same_rollout_bit_for_bit():
    kw = {"control": "both", "variance": 0.0522, **FAST}
    a = _rollout(TwoStageEnv(**kw), 5, 30)
    b = _rollout(TwoStageEnv(**kw), 5, 30)
    _same(a, b)
    c = _rollout(TwoStageEnv(**kw), 6, 30)
    assert not np.array_equal(a[-1][3], c[-1][3])


def test_step_is_the_kernel_map_of_the_recorded_frequencies():
    # Damping on mesh 2: the kernel reads ω_r Δξ in stage-1 units (train_params).
    env = TwoStageEnv(control="both", damped_mesh=2, periods_per_step=2, **FAST)
    _, info = env.reset(seed=3)
    x0 = info["state"]
    a = np.array([0.4, 0.2], dtype=np.float32)
    _, _, _, _, info = env.step(a)
    p = TwoStageParams()
    dxi = 0.05 * (float(a[1]) + 1.0) / 2.0
    assert info["delta_xi"] == dxi
    stages, shafts = p.pack()
    stages[1, C_DXI] = dxi * p.time_ratio
    assert env.get_state().stages[0, 1, C_DXI] == stages[1, C_DXI]
    om = info["mesh_frequencies"].reshape(1, 2, 5)
    np.testing.assert_allclose(om, 1.2 * (1 + 0.05 * float(a[0])), atol=0.3)
    want = td.period_map_batch(x0[None], om, stages, shafts, td.train_tables(p, 32), 32)[0, -1]
    assert np.array_equal(info["state"], want)


def test_reward_is_the_lagwise_worse_mesh_dispersion():
    env = TwoStageEnv(dispersion_window=24, **FAST)
    env.reset(seed=1)
    for _ in range(3):
        _, r, _, _, info = env.step(np.array([0.3], dtype=np.float32))
    win = env.get_state().win[0][-24:]
    ra, rb = np.zeros(DEFAULT_MAX_PERIOD), np.zeros(DEFAULT_MAX_PERIOD)
    n = period_ratios_nb(np.ascontiguousarray(win[:, :2]), DEFAULT_MAX_PERIOD, DEFAULT_FLOOR, ra)
    period_ratios_nb(np.ascontiguousarray(win[:, 2:]), DEFAULT_MAX_PERIOD, DEFAULT_FLOOR, rb)
    d = float(np.min(np.maximum(ra[:n], rb[:n])))
    assert info["dispersion"] == d and d > 0.0
    assert info["effort"] == float(np.float32(0.3)) ** 2 and r == -d - 0.01 * info["effort"]


def test_get_state_set_state_reproduce_the_future_exactly():
    env = TwoStageEnv(control="both", variance=0.0522, **FAST)
    env.reset(seed=7)
    for _ in range(4):
        env.step(np.array([0.1, -0.5], dtype=np.float32))
    snap = env.unwrapped.get_state()
    assert isinstance(snap, TwoStageState)
    future = _future(env, 25)
    env.set_state(snap)
    assert np.array_equal(_future(env, 25), future)
    fresh = TwoStageEnv(control="both", variance=0.0522, **FAST)  # never reset
    fresh.set_state(snap)
    assert np.array_equal(_future(fresh, 25), future)
    twin = copy.deepcopy(env)
    assert np.array_equal(_future(twin, 5), _future(env, 5))
    with pytest.raises(ValueError, match="^`state` must be a TwoStageState"):
        env.set_state(gym.make(gear_env.ENV_ID, warmup_periods=5).unwrapped.get_state())


def _future(env, n):
    rng = np.random.default_rng(1)
    return np.array([env.step(rng.uniform(-1, 1, 2).astype(np.float32))[0] for _ in range(n)])


def test_out_of_range_action_is_clipped_and_bad_actions_raise_one_sentence():
    env = TwoStageEnv(**FAST)
    env.reset(seed=0)
    obs, _, _, _, info = env.step(np.array([7.0], dtype=np.float32))
    assert obs[4 * 8] == 1.0 and info["effort"] == 1.0
    np.testing.assert_allclose(info["mesh_frequencies"], 1.2 * 1.05, atol=0.3)
    before = env.get_state()
    for bad in (np.nan, np.inf):
        with pytest.raises(ValueError, match=r"^`action` must be finite, got \[.*\]\.$"):
            env.step(np.array([bad], dtype=np.float32))
    assert np.array_equal(env.get_state().x, before.x)  # nothing advanced
    with pytest.raises(ValueError, match=r"^`action` must be an array of shape \(1,\)"):
        env.step(np.zeros(3, dtype=np.float32))


@pytest.mark.parametrize(("kw", "name"), [
    ({"omega0": "chaotic"}, "omega0"), ({"omega0": -1.0}, "omega0"),
    ({"noise": "iid-step"}, "noise"), ({"damped_mesh": 3}, "damped_mesh"),
    ({"params": "default"}, "params"), ({"render_mode": "human"}, "render_mode"),
    ({"max_detuning": 2.0}, "max_detuning"), ({"control": "torque"}, "control"),
    ({"warmup_periods": 0}, "warmup_periods"), ({"variance": -0.1}, "variance"),
])
def test_bad_constructor_arguments_raise_one_sentence(kw, name):
    with pytest.raises(ValueError) as exc:
        TwoStageEnv(**kw)
    msg = str(exc.value)
    assert msg.startswith(f"`{name}") and msg.endswith(".") and msg.count(". ") == 0, msg


def test_bad_reset_options_raise_one_sentence():
    env = TwoStageEnv(**FAST)
    with pytest.raises(ValueError, match=r"^`options` may hold 'omega0' and 'variance' only"):
        env.reset(seed=0, options={"omega": 1.0})
    with pytest.raises(ValueError, match=r"^`options\['variance'\]` must"):
        env.reset(seed=0, options={"variance": 5.0})
    _, info = env.reset(seed=0, options={"omega0": 0.9, "variance": 0.0})
    assert info["omega0"] == 0.9 and info["variance"] == 0.0


@native_only
def test_vector_env_rows_equal_single_envs_bit_for_bit():
    kw = {"control": "both", "variance": [0.00522, 0.0522], "omega0": (1.0, 1.3), **FAST}
    n, steps = 3, 24
    envs = gym.make_vec(gear_env.TWO_STAGE_ID, num_envs=n, vectorization_mode="vector_entry_point",
                        max_episode_steps=10, **kw)
    assert isinstance(envs.unwrapped, TwoStageVectorEnv)
    singles = [gym.make(gear_env.TWO_STAGE_ID, max_episode_steps=10, **kw) for _ in range(n)]
    obs, info = envs.reset(seed=11)
    outs = [e.reset(seed=11 + i) for i, e in enumerate(singles)]
    for i in range(n):
        assert np.array_equal(obs[i], outs[i][0])
        assert np.array_equal(info["state"][i], outs[i][1]["state"])
    rng = np.random.default_rng(0)
    pending = np.zeros(n, dtype=bool)
    resets = 0
    for _ in range(steps):  # through NEXT_STEP autoresets at step 10
        a = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
        obs, rew, te, tr, info = envs.step(a)
        for i, e in enumerate(singles):
            if pending[i]:
                resets += 1
                o, inf = e.reset()
                r1 = 0.0
            else:
                o, r1, _, _, inf = e.step(a[i])
            assert np.array_equal(obs[i], o) and rew[i] == r1
            assert np.array_equal(info["state"][i], inf["state"])
        pending = te | tr
    assert resets == 2 * n  # every sub-env truncated at steps 10 and 21 and was reset
    # A partial reset keeps the 30-state info of the others (vector info's state shape).
    mask = np.array([True, False, False])
    _, info = envs.reset(options={"reset_mask": mask})
    assert info["state"].shape == (n, td.N_STATE) and info["_state"].tolist() == mask.tolist()


@native_only
def test_vector_env_bad_actions_raise_one_sentence():
    envs = TwoStageVectorEnv(num_envs=2, **FAST)
    envs.reset(seed=0)
    with pytest.raises(ValueError, match=r"^`actions` must be finite"):
        envs.step(np.array([[0.0], [np.nan]], dtype=np.float32))
    with pytest.raises(ValueError, match=r"^`actions` must be an array of shape"):
        envs.step(np.zeros((3, 1), dtype=np.float32))


@pytest.mark.skipif(NATIVE_VECTOR, reason="Gymnasium 0.29 only")
def test_vector_env_names_the_fallback_on_gymnasium_029():
    from gymnasium.error import DependencyNotInstalled

    with pytest.raises(DependencyNotInstalled, match="Gymnasium >= 1.0"):
        TwoStageVectorEnv(num_envs=2, **FAST)
