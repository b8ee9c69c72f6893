"""The native vector env and the SB3 adapter: exact agreement with single envs.

The native vector env's tests skip on Gymnasium 0.29 (no 1.x vector API); the SB3
adapter's run on every line (on 0.29 `make_sb3_vec_env` is the DummyVecEnv fallback).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import SyncVectorEnv

import gear_env
from gear_env._compat import HAS_AUTORESET_MODE, NATIVE_VECTOR, AutoresetMode
from gear_env.envs import HelicalGearEnv, HelicalGearVectorEnv
from gear_env.envs import step as step_core
from gear_env.envs.sb3 import GearDummyVecEnv, GearSB3VecEnv, make_sb3_vec_env

native_only = pytest.mark.skipif(
    not NATIVE_VECTOR,
    reason="the native vector env needs Gymnasium's 1.x gymnasium.vector.VectorEnv and "
    "make_vec(vectorization_mode='vector_entry_point') (absent on 0.29)",
)

# Short episodes so that autoresets happen within the test; several periods per step
# and both actions exercise every buffer shape.
KW = {"control": "both", "periods_per_step": 2, "warmup_periods": 30,
      "omega0": (0.9, 1.3), "variance": [0.00522, 0.0522]}


def _assert_same(a, b, path="root"):
    """Exact (bitwise, dtype-aware) equality of nested Gymnasium vector results."""
    if isinstance(b, tuple):
        assert isinstance(a, tuple) and len(a) == len(b), path
        for j, (x, y) in enumerate(zip(a, b, strict=True)):
            _assert_same(x, y, f"{path}[{j}]")
    elif isinstance(b, dict):
        assert set(a) == set(b), (path, set(a) ^ set(b))
        for k in b:
            _assert_same(a[k], b[k], f"{path}/{k}")
    elif isinstance(b, np.ndarray) and b.dtype == object:
        assert isinstance(a, np.ndarray) and a.dtype == object and a.shape == b.shape, path
        for x, y in zip(a, b, strict=True):
            if isinstance(y, np.ndarray):
                assert np.array_equal(x, y) and x.dtype == y.dtype, path
            else:
                assert x == y, (path, x, y)
    else:
        a, b = np.asarray(a), np.asarray(b)
        assert a.dtype == b.dtype, (path, a.dtype, b.dtype)
        assert np.array_equal(a, b, equal_nan=True), (path, a, b)


@native_only
def test_make_vec_builds_the_native_vector_env():
    envs = gym.make_vec(gear_env.ENV_ID, num_envs=3, vectorization_mode="vector_entry_point",
                        warmup_periods=5)
    assert isinstance(envs.unwrapped, HelicalGearVectorEnv)
    assert envs.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert envs.unwrapped.max_episode_steps == 256
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (3, 19) and obs.dtype == np.float32
    assert envs.observation_space.contains(obs)


@native_only
@pytest.mark.parametrize("mode", [
    AutoresetMode.NEXT_STEP,
    pytest.param(AutoresetMode.SAME_STEP, marks=pytest.mark.skipif(
        not HAS_AUTORESET_MODE,
        reason="this Gymnasium's SyncVectorEnv has no autoreset_mode (AutoresetMode came in 1.1)")),
])
def test_vector_env_equals_sync_vector_env_bit_for_bit(mode):
    """Sub-env i seeded s + i == a single env seeded s + i, across autoresets."""
    n, limit = 3, 12
    native = HelicalGearVectorEnv(n, max_episode_steps=limit, autoreset_mode=mode, **KW)
    # Gymnasium 1.0's SyncVectorEnv always autoresets on the next step (NEXT_STEP).
    sync_kw = {"autoreset_mode": mode} if HAS_AUTORESET_MODE else {}
    sync = SyncVectorEnv(
        [lambda: gym.make(gear_env.ENV_ID, max_episode_steps=limit, **KW) for _ in range(n)],
        **sync_kw,
    )
    _assert_same(native.reset(seed=21), sync.reset(seed=21))
    rng = np.random.default_rng(5)
    resets = 0
    for _ in range(40):
        a = rng.uniform(-1.3, 1.3, (n, 2)).astype(np.float32)
        got, want = native.step(a), sync.step(a)
        _assert_same(got, want)
        resets += int(np.sum(want[3]))
    assert resets >= 2 * n  # several episodes per sub-env were compared


@native_only
def test_vector_env_i_equals_single_env_with_seed_s_plus_i():
    n, s = 4, 100
    native = HelicalGearVectorEnv(n, **KW)
    obs, _ = native.reset(seed=s)
    singles = [HelicalGearEnv(**KW) for _ in range(n)]
    single_obs = [e.reset(seed=s + i)[0] for i, e in enumerate(singles)]
    np.testing.assert_array_equal(obs, np.array(single_obs))
    rng = np.random.default_rng(0)
    for _ in range(10):
        a = rng.uniform(-1, 1, (n, 2))
        obs, rew, _, _, info = native.step(a)
        for i, e in enumerate(singles):
            o, r, _, _, inf = e.step(a[i])
            np.testing.assert_array_equal(obs[i], o)
            assert rew[i] == r and info["omega"][i] == inf["omega"]
    np.testing.assert_array_equal(native.state, np.array([e.state for e in singles]))


@native_only
def test_vector_step_is_one_fused_parallel_call(monkeypatch):
    # One step of N envs is one call of the parallel (prange) step core, which runs the
    # kernel's per-env map dyn.advance_nb; never N Python-level kernel calls. The single
    # env runs the same per-env function through the serial loop.
    calls = []
    real = step_core.step_parallel

    def counting(run, *args):
        calls.append(int(run.sum()))  # sub-envs stepped in this call
        return real(run, *args)

    def no_batch(*args):
        pytest.fail("step called dyn.advance_batch; the kernel runs inside the step core")

    monkeypatch.setattr(step_core, "step_parallel", counting)
    native = HelicalGearVectorEnv(8, warmup_periods=5)
    native.reset(seed=0)
    monkeypatch.setattr(step_core.dyn, "advance_batch", no_batch)
    native.step(np.zeros((8, 1)))
    assert calls == [8]
    assert real.targetoptions["parallel"]
    assert not step_core.step_serial.targetoptions.get("parallel", False)


@native_only
def test_vector_reset_options_per_env_and_reset_mask():
    native = HelicalGearVectorEnv(3, warmup_periods=10, autoreset_mode=AutoresetMode.DISABLED)
    _, info = native.reset(seed=0, options={"omega0": np.array([0.7, 0.8, 0.9]), "variance": 0.0})
    np.testing.assert_array_equal(info["omega0"], [0.7, 0.8, 0.9])
    before = native.state
    mask = np.array([False, True, False])
    _, info = native.reset(options={"reset_mask": mask, "omega0": 1.1})
    assert info["_omega0"].tolist() == [False, True, False] and info["omega0"][1] == 1.1
    np.testing.assert_array_equal(native.state[[0, 2]], before[[0, 2]])
    with pytest.raises(ValueError, match="reset_mask"):
        native.reset(options={"reset_mask": np.zeros(3, dtype=bool)})
    with pytest.raises(ValueError, match="seed"):
        native.reset(seed=[1, 2])


@native_only
def test_vector_bad_actions_and_arguments():
    native = HelicalGearVectorEnv(2, warmup_periods=5)
    native.reset(seed=0)
    before = native.state
    with pytest.raises(ValueError, match="finite"):
        native.step(np.array([[0.0], [np.nan]]))
    np.testing.assert_array_equal(native.state, before)
    assert native.get_state().t.tolist() == [0, 0]  # the failed step did not count
    with pytest.raises(ValueError, match=r"shape \(2, 1\)"):
        native.step(np.zeros((3, 1)))
    with pytest.raises(ValueError, match="num_envs"):
        HelicalGearVectorEnv(0)
    with pytest.raises(ValueError, match="autoreset_mode"):
        HelicalGearVectorEnv(2, autoreset_mode="sometimes")
    with pytest.raises(ValueError, match="control"):
        HelicalGearVectorEnv(2, control="pitch")


@native_only
def test_vector_divergence_terminates_and_autoresets():
    # ω0 = 0.42 is accepted at N = 8 (>= 0.40), but Δω draws push Ω_k below the RK4
    # stability bound within the step's 20 periods.
    native = HelicalGearVectorEnv(2, omega0=0.42, variance=0.0522, steps_per_period=8,
                                  periods_per_step=20, warmup_periods=20)
    native.reset(seed=0)
    obs, rew, term, trunc, info = native.step(np.zeros((2, 1)))
    assert term.all() and info["diverged"].all() and np.isfinite(obs).all()
    assert native.observation_space.contains(obs)
    obs, rew, term, trunc, info = native.step(np.zeros((2, 1)))  # next-step autoreset
    assert (rew == 0.0).all() and not term.any() and info["_state"].all()


@native_only
def test_vector_render_rgb_array():
    native = HelicalGearVectorEnv(2, warmup_periods=10, render_mode="rgb_array")
    native.reset(seed=0)
    native.step(np.zeros((2, 1)))
    frames = native.render()
    assert len(frames) == 2 and all(f.shape == (320, 640, 3) and f.dtype == np.uint8 for f in frames)


# ------------------------------------------------------------------------------------
# SB3 adapter
# ------------------------------------------------------------------------------------


def test_sb3_adapter_follows_vecenv_semantics():
    venv = make_sb3_vec_env(3, seed=7, max_episode_steps=5, warmup_periods=10)
    assert isinstance(venv, GearSB3VecEnv if NATIVE_VECTOR else GearDummyVecEnv)
    obs = venv.reset()
    singles = [HelicalGearEnv(warmup_periods=10) for _ in range(3)]
    np.testing.assert_array_equal(obs, np.array([e.reset(seed=7 + i)[0] for i, e in enumerate(singles)]))
    for t in range(5):
        obs, rewards, dones, infos = venv.step(np.full((3, 1), 0.3, dtype=np.float32))
        assert rewards.dtype == np.float32 and dones.dtype == np.bool_
        assert len(infos) == 3
        last = [e.step(np.full(1, 0.3, dtype=np.float32)) for e in singles]
        if t < 4:
            assert not dones.any()
            np.testing.assert_array_equal(obs, np.array([x[0] for x in last]))
    assert dones.all()
    for i in range(3):
        assert infos[i]["TimeLimit.truncated"] is True
        np.testing.assert_array_equal(infos[i]["terminal_observation"], last[i][0])
        assert infos[i]["dispersion"] == last[i][4]["dispersion"]
    assert venv.get_attr("steps_per_period") == [128, 128, 128]
    # The native env has its time limit built in; the fallback's single envs wear TimeLimit.
    assert venv.env_is_wrapped(gym.Wrapper) == [not NATIVE_VECTOR] * 3


def test_sb3_adapter_seed_and_set_options():
    venv = make_sb3_vec_env(2, warmup_periods=5)
    venv.seed(3)
    venv.set_options({"omega0": 0.8, "variance": 0.0})
    venv.reset()
    assert [info["omega0"] for info in venv.reset_infos] == [0.8, 0.8]
    assert [info["variance"] for info in venv.reset_infos] == [0.0, 0.0]
    single = HelicalGearEnv(warmup_periods=5)
    obs1, _ = single.reset(seed=4, options={"omega0": 0.8, "variance": 0.0})
    obs, _, _, _ = venv.step(np.zeros((2, 1), dtype=np.float32))
    o1, _, _, _, _ = single.step(np.zeros(1, dtype=np.float32))
    np.testing.assert_array_equal(obs[1], o1)


@native_only
def test_sb3_adapter_requires_same_step():
    with pytest.raises(ValueError, match="SAME_STEP"):
        GearSB3VecEnv(HelicalGearVectorEnv(2, warmup_periods=2))


def test_make_sb3_vec_env_fixes_the_autoreset_mode():
    with pytest.raises(ValueError, match="autoreset_mode"):
        make_sb3_vec_env(2, autoreset_mode=AutoresetMode.NEXT_STEP)


def test_sb3_ppo_smoke_trains_deterministically():
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor

    def train():
        venv = VecMonitor(make_sb3_vec_env(2, seed=0, warmup_periods=20, max_episode_steps=32))
        model = PPO("MlpPolicy", venv, n_steps=32, batch_size=32, n_epochs=1, seed=0,
                    policy_kwargs={"net_arch": [8]}, device="cpu")
        model.learn(128)
        return np.concatenate([p.detach().numpy().ravel() for p in model.policy.parameters()])

    a, b = train(), train()
    np.testing.assert_array_equal(a, b)
