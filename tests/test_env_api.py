"""API tier of gear_env/HelicalGear-v0: registration, checkers, spaces, bad input, render."""

from __future__ import annotations

import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import gear_env
from gear_env.envs import HelicalGearEnv
from gear_env.envs.config import OBS_CENTER, OBS_SCALE

CONTROLS = ("frequency", "damping", "both")
# Short episodes keep the checkers fast; the physics is the same as the defaults.
FAST = {"warmup_periods": 40}


def test_make_registered_id_without_explicit_import():
    code = (
        "import gymnasium as gym\n"
        "env = gym.make('gear_env:gear_env/HelicalGear-v0', warmup_periods=5)\n"
        "obs, info = env.reset(seed=0)\n"
        "print(type(env.unwrapped).__name__, env.spec.max_episode_steps, obs.shape)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["HelicalGearEnv", "256", "(19,)"]


def test_make_after_import_has_time_limit_256():
    env = gym.make(gear_env.ENV_ID, **FAST)
    assert env.spec.max_episode_steps == 256
    env.reset(seed=0)
    for t in range(256):
        _, _, terminated, truncated, _ = env.step(np.zeros(1, dtype=np.float32))
        assert not terminated
        assert truncated == (t == 255)


@pytest.mark.parametrize("control", CONTROLS)
def test_gymnasium_check_env_passes_without_warnings(control):
    env = HelicalGearEnv(control=control, **FAST)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym_check_env(env, skip_render_check=True)
    # Made through gym.make so that the checker can also build the other render modes.
    env_r = gym.make(
        gear_env.ENV_ID, control=control, render_mode="rgb_array", warmup_periods=5
    ).unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym_check_env(env_r)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"scenario": "run-up"},
        {"omega0": (0.5, 1.5), "variance": [0.0, 0.0522], "periods_per_step": 3,
         "stiffness": "contact-length", "mu": 0.5},
        # the windows of MODEL.md's defaults are computed once (and cached on disk)
        {"omega0": "chaotic", "control": "both"},
    ],
)
def test_both_checkers_pass_for_other_scenarios(kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym_check_env(HelicalGearEnv(**kwargs, **FAST), skip_render_check=True)
        sb3_check_env(HelicalGearEnv(**kwargs, **FAST), warn=True)


@pytest.mark.parametrize("control", CONTROLS)
def test_sb3_check_env_passes_without_warnings(control):
    env = HelicalGearEnv(control=control, **FAST)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_check_env(env, warn=True)


@pytest.mark.parametrize(("control", "n_act"), [("frequency", 1), ("damping", 1), ("both", 2)])
def test_spaces_shapes_and_dtypes(control, n_act):
    env = HelicalGearEnv(control=control, history=5, **FAST)
    assert env.action_space.shape == (n_act,)
    assert env.action_space.dtype == np.float32
    assert np.all(env.action_space.low == -1.0) and np.all(env.action_space.high == 1.0)
    assert env.observation_space.shape == (2 * 5 + n_act + 2,)
    assert env.observation_space.dtype == np.float32
    obs, _ = env.reset(seed=1)
    assert obs.dtype == np.float32 and env.observation_space.contains(obs)
    assert env.periods_per_step == 1 and env.steps_per_period == 128


def test_observation_layout_matches_documented_scaling():
    env = HelicalGearEnv(control="both", history=4, **FAST)
    env.reset(seed=2)
    states = []
    for _ in range(6):
        a = np.array([0.3, -0.2], dtype=np.float32)
        obs, _, _, _, info = env.step(a)
        states.append(env.unwrapped.state)
    last4 = np.array(states[-4:])
    expect_x13 = np.clip((last4[:, 12] - OBS_CENTER[0]) / OBS_SCALE[0], -5, 5)
    expect_x14 = np.clip((last4[:, 13] - OBS_CENTER[1]) / OBS_SCALE[1], -5, 5)
    np.testing.assert_array_equal(obs[0:8:2], expect_x13.astype(np.float32))
    np.testing.assert_array_equal(obs[1:8:2], expect_x14.astype(np.float32))
    np.testing.assert_array_equal(obs[8:10], np.array([0.3, -0.2], dtype=np.float32))
    assert obs[10] == np.float32(0.2)  # (1.2 - 1) / 1
    assert obs[11] == np.float32(info["dispersion"])


def test_out_of_range_action_is_clipped():
    a = HelicalGearEnv(**FAST)
    b = HelicalGearEnv(**FAST)
    a.reset(seed=3)
    b.reset(seed=3)
    oa, ra, _, _, ia = a.step(np.array([7.5], dtype=np.float32))
    ob, rb, _, _, ib = b.step(np.array([1.0], dtype=np.float32))
    np.testing.assert_array_equal(oa, ob)
    assert ra == rb and ia["omega"] == ib["omega"]
    assert ia["omega"] - ia["delta_omega"] == pytest.approx(1.2 * 1.05, abs=1e-12)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_action_raises_clear_error(bad):
    env = HelicalGearEnv(**FAST)
    env.reset(seed=0)
    before = env.unwrapped.state
    with pytest.raises(ValueError, match=r"`action` must be finite"):
        env.step(np.array([bad], dtype=np.float32))
    np.testing.assert_array_equal(env.unwrapped.state, before)  # nothing advanced
    env.step(np.zeros(1, dtype=np.float32))  # and the env still works


def test_wrong_action_shape_raises():
    env = HelicalGearEnv(control="both", **FAST)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"`action` must be an array of shape \(2,\)"):
        env.step(np.zeros(3))
    with pytest.raises(ValueError, match="`action`"):
        env.step("left")


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"control": "torque"}, "control"),
        ({"omega0": -1.0}, "omega0"),
        ({"omega0": "periodic"}, "omega0"),
        ({"omega0": (1.5, 1.0)}, "omega0"),
        ({"omega0": (0.5, 1.0, 2.0)}, "omega0"),
        ({"variance": -0.1}, "variance"),
        ({"variance": []}, "variance"),
        ({"variance": [0.1, float("nan")]}, r"variance\[1\]"),
        ({"mu": -0.5}, "mu"),
        ({"stiffness": "soft"}, "stiffness"),
        ({"max_detuning": 1.5}, "max_detuning"),
        ({"max_damping": -0.1}, "max_damping"),
        ({"periods_per_step": 0}, "periods_per_step"),
        ({"steps_per_period": 4}, "steps_per_period"),
        ({"history": 0}, "history"),
        ({"warmup_periods": -1}, "warmup_periods"),
        ({"effort_weight": float("inf")}, "effort_weight"),
        ({"scenario": "run-down"}, "scenario"),
        ({"run_up": (0.0, 0.5)}, r"run_up\[0\]"),
        ({"run_up": 1.0}, "run_up"),
        ({"run_up": "fast"}, "run_up"),
        ({"run_up_steps": 0}, "run_up_steps"),
        ({"dispersion_window": 1}, "dispersion_window"),
        ({"render_mode": "ansi"}, "render_mode"),
    ],
)
def test_bad_constructor_arguments_raise_one_sentence(kwargs, name):
    with pytest.raises(ValueError, match=f"`{name}`") as err:
        HelicalGearEnv(**kwargs)
    msg = str(err.value)
    assert msg.endswith(".") and "\n" not in msg


def test_misspelt_keyword_fails_loudly():
    with pytest.raises(TypeError):
        HelicalGearEnv(omega_0=1.0)


def test_reset_options_fix_omega0_and_variance():
    env = HelicalGearEnv(omega0=(0.5, 1.5), variance=[0.0, 0.0522], **FAST)
    _, info = env.reset(seed=0, options={"omega0": 0.9, "variance": 0.0})
    assert info["omega0"] == 0.9 and info["variance"] == 0.0
    _, _, _, _, info = env.step(np.zeros(1))
    assert info["delta_omega"] == 0.0 and info["omega"] == 0.9
    with pytest.raises(ValueError, match="options"):
        env.reset(options={"omega": 1.0})
    with pytest.raises(ValueError, match=r"options\['variance'\]"):
        env.reset(options={"variance": -1.0})


def test_episode_sampling_of_range_and_variance_list():
    env = HelicalGearEnv(omega0=(0.6, 0.7), variance=[0.0, 0.000522], warmup_periods=2)
    seen_w, seen_s = [], set()
    for k in range(30):
        _, info = env.reset(seed=k)
        seen_w.append(info["omega0"])
        seen_s.add(info["variance"])
    assert 0.6 <= min(seen_w) and max(seen_w) <= 0.7 and np.std(seen_w) > 0.01
    assert seen_s == {0.0, 0.000522}


def test_info_keys_at_reset_and_step():
    env = HelicalGearEnv(periods_per_step=3, **FAST)
    _, info = env.reset(seed=0)
    keys = {"omega", "mesh_frequencies", "delta_omega", "delta_xi", "dispersion", "effort",
            "lyapunov_rate", "period", "omega0", "variance", "diverged", "state"}
    assert set(info) == keys
    assert info["state"].shape == (14,) and info["mesh_frequencies"].shape == (3,)
    assert np.all(np.isfinite(info["mesh_frequencies"]))  # issue 11: no NaN padding
    np.testing.assert_array_equal(info["state"], env.state)
    _, reward, _, _, info = env.step(np.array([0.5]))
    assert set(info) == keys  # issue 11: the same keys on every step and at reset
    for key, value in info.items():  # numbers, booleans and numeric arrays only
        assert isinstance(value, (int, float, bool, np.ndarray)), key
    assert info["omega"] == info["mesh_frequencies"][-1]
    assert info["effort"] == 0.25 and info["delta_xi"] == 0.0
    assert reward == -info["dispersion"] - 0.01 * 0.25
    assert isinstance(info["period"], int)


def test_damping_action_maps_to_added_damping():
    env = HelicalGearEnv(control="damping", max_damping=0.04, **FAST)
    env.reset(seed=0)
    for a, dxi, effort in [(-1.0, 0.0, 0.0), (0.0, 0.02, 0.25), (1.0, 0.04, 1.0)]:
        _, _, _, _, info = env.step(np.array([a]))
        assert info["delta_xi"] == pytest.approx(dxi, abs=1e-15)
        assert info["effort"] == pytest.approx(effort, abs=1e-15)
        assert info["omega"] - info["delta_omega"] == pytest.approx(1.2, abs=1e-12)


def test_render_rgb_array_shape_and_dtype():
    env = HelicalGearEnv(render_mode="rgb_array", warmup_periods=20)
    env.reset(seed=0)
    for _ in range(3):
        env.step(env.action_space.sample())
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.shape[:2] == (320, 640)
    assert frame.std() > 0  # something was drawn
    assert "rgb_array" in env.metadata["render_modes"] and env.metadata["render_fps"] > 0


def test_render_human_draws_the_rgb_frame_into_a_readable_canvas():
    import matplotlib

    matplotlib.use("Agg")
    env = HelicalGearEnv(render_mode="human", warmup_periods=5)
    twin = HelicalGearEnv(render_mode="rgb_array", warmup_periods=5)
    for e in (env, twin):
        e.reset(seed=0)
        e.step(np.zeros(1))
    assert env.render() is None
    # Read the window back: its image is the rgb_array frame of the same episode, and the
    # rendered canvas is not blank.
    frame = twin.render()
    np.testing.assert_array_equal(np.asarray(env.viewer._image.get_array()), frame)
    canvas = env.viewer._fig.canvas
    canvas.draw()
    shown = np.asarray(canvas.buffer_rgba())[..., :3]
    assert shown.std() > 10
    env.close()
    assert env.viewer is None


def test_importing_envs_does_not_import_matplotlib():
    code = (
        "import sys, gymnasium as gym, gear_env\n"
        "env = gym.make('gear_env/HelicalGear-v0', warmup_periods=2); env.reset(seed=0)\n"
        "print('matplotlib' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
