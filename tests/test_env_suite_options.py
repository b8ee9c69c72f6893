"""The env options the task suite uses: profile, plant, observe="x13", rate_limit.

Each is checked by hand: the profile's ω0 at given steps, the plant draws against the
generator and a re-simulation with ``dynamics.period_map``, the x13 observation against
the state and its noise, the rate limit against |Δa|; and both env checkers on every
registered suite id.
"""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils import seeding
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import gear_env
from gear_env import dynamics as dyn
from gear_env import suite
from gear_env._compat import NATIVE_VECTOR
from gear_env.envs.config import OBS_CENTER, OBS_SCALE
from gear_env.envs.helical_gear import HelicalGearEnv
from gear_env.envs.vector import HelicalGearVectorEnv
from gear_env.params import ModelParams

FAST = {"warmup_periods": 20, "steps_per_period": 32}
PLANT = {"mu": (0.0, 0.3), "xi_scale": (0.85, 1.05), "f_at": (0.2, 0.23),
         "stiffness": ("constant", "contact-length")}


# ------------------------------------------------------------------ profile
def test_profile_omega0_at_the_knots_and_between():
    env = HelicalGearEnv(scenario="profile", profile=((0, 1.1), (4, 1.3), (8, 1.0)), **FAST)
    _, info = env.reset(seed=0)
    seen = [info["omega0"]]
    for _ in range(10):
        seen.append(env.step(np.zeros(1))[4]["omega0"])
    # 1.1 → 1.3 over steps 0..4 (+0.05 a step), → 1.0 over 4..8 (−0.075), then held.
    expected = [1.1, 1.15, 1.2, 1.25, 1.3, 1.225, 1.15, 1.075, 1.0, 1.0, 1.0]
    np.testing.assert_allclose(seen, expected, rtol=0, atol=1e-12)
    # The applied mesh frequency follows it (no action: Ω = ω0 + Δω).
    assert info["omega"] == pytest.approx(1.1 + info["delta_omega"], abs=1e-12)


def test_run_up_is_the_two_knot_profile_bit_for_bit():
    a = HelicalGearEnv(scenario="run-up", run_up=(0.9, 1.3), run_up_steps=5, **FAST)
    b = HelicalGearEnv(scenario="profile", profile=((0, 0.9), (5, 1.3)), **FAST)
    oa, ia = a.reset(seed=3)
    ob, ib = b.reset(seed=3)
    np.testing.assert_array_equal(oa, ob)
    rng = np.random.default_rng(0)
    for _ in range(8):
        act = rng.uniform(-1, 1, 1)
        oa, ra, _, _, ia = a.step(act)
        ob, rb, _, _, ib = b.step(act)
        np.testing.assert_array_equal(oa, ob)
        assert ra == rb and ia["omega0"] == ib["omega0"]
        np.testing.assert_array_equal(ia["state"], ib["state"])


@pytest.mark.parametrize("profile, word", [
    (((1, 1.1), (4, 1.2)), "increasing from 0"),
    (((0, 1.1), (0, 1.2)), "increasing from 0"),
    (((0, 1.1),), "at least two"),
    (((0, 1.1), (4, 3.0)), "profile[1][1]"),
])
def test_bad_profile_is_one_sentence(profile, word):
    with pytest.raises(ValueError, match="profile") as err:
        HelicalGearEnv(scenario="profile", profile=profile, **FAST)
    assert word in str(err.value)


def test_profile_needs_its_scenario_and_refuses_an_episode_omega0():
    with pytest.raises(ValueError, match="scenario='profile'"):
        HelicalGearEnv(profile=((0, 1.1), (4, 1.2)), **FAST)
    env = HelicalGearEnv(scenario="profile", profile=((0, 1.1), (4, 1.2)), **FAST)
    with pytest.raises(ValueError, match="options\\['omega0'\\]"):
        env.reset(seed=0, options={"omega0": 1.2})


# ------------------------------------------------------------------ plant
def _expected_draws(seed, omega0_range):
    """The documented order: (variance: one level, no draw), ω0, μ, xi_scale, f_at, mode."""
    rng, _ = seeding.np_random(seed)
    rng.uniform(*omega0_range)
    return (rng.uniform(*PLANT["mu"]), rng.uniform(*PLANT["xi_scale"]),
            rng.uniform(*PLANT["f_at"]), int(rng.integers(2)))


def test_plant_draws_follow_the_documented_order_and_are_applied_to_coef():
    env = HelicalGearEnv(omega0=(1.19, 1.23), plant=PLANT, **FAST)
    rows = set()
    for seed in range(6):
        env.reset(seed=seed)
        mu, scale, f_at, row = _expected_draws(seed, (1.19, 1.23))
        s = env.get_state()
        np.testing.assert_array_equal(s.plant[0], [mu, scale, f_at, row])
        base = ModelParams()
        want = ModelParams(mu=mu, f_at=f_at, stiffness=("constant", "contact-length")[row],
                           xi1=tuple(x * scale for x in base.xi1),
                           xi2=tuple(x * scale for x in base.xi2))
        assert env.episode_params == want
        np.testing.assert_array_equal(s.coef[0], want.pack())
        assert s.tab_index[0] == row
        np.testing.assert_array_equal(env.tables[row], dyn.mesh_tables(want, 32))
        rows.add(row)
    assert rows == {0, 1}  # both stiffness modes occur in six seeds


def test_plant_trajectory_equals_period_map_with_the_drawn_params():
    env = HelicalGearEnv(omega0=(1.19, 1.23), plant=PLANT, **FAST)
    for seed in (0, 1):  # seed 0 draws "constant", seed 1 "contact-length" (above)
        _, info = env.reset(seed=seed)
        params = env.episode_params
        x = info["state"]
        for a in (0.5, -1.0, 0.2):
            _, _, _, _, info = env.step(np.array([a]))
            x = dyn.period_map(x, info["mesh_frequencies"], params=params,
                               steps_per_period=32)[-1]
            np.testing.assert_array_equal(x, info["state"])


def test_plant_is_hidden_and_info_keys_do_not_change():
    plain = HelicalGearEnv(omega0=(1.19, 1.23), **FAST)
    env = HelicalGearEnv(omega0=(1.19, 1.23), plant=PLANT, **FAST)
    obs, info = env.reset(seed=0)
    _, info_plain = plain.reset(seed=0)
    assert obs.shape == plain.observation_space.shape
    assert set(info) == set(info_plain)
    assert set(env.step(np.zeros(1))[4]) == set(info)


@pytest.mark.parametrize("plant, word", [
    ({"nu": (0, 1)}, "keys"),
    ({"mu": (0.3, 0.1)}, "low <= high"),
    ({"mu": (0.0, 9.0)}, "plant['mu'][1]"),
    ({"stiffness": ("soft",)}, "plant['stiffness'][0]"),
    ({"f_at": 0.2}, "(low, high)"),
])
def test_bad_plant_is_one_sentence(plant, word):
    with pytest.raises(ValueError, match="plant") as err:
        HelicalGearEnv(plant=plant, **FAST)
    assert word in str(err.value)


# ------------------------------------------------------------------ observe="x13"
def test_x13_observation_is_the_state_x13_scaled_plus_sensor_noise():
    k = 4
    env = HelicalGearEnv(observe="x13", sensor_noise=0.05, history=k, **FAST)
    assert env.observation_space.shape == (k + 2,)
    obs, info = env.reset(seed=0)
    xs = [info["state"][12]]
    for _ in range(12):
        obs, _, _, _, info = env.step(np.array([0.3]))
        xs.append(info["state"][12])
    s = env.get_state()
    clean = (np.array(xs[-k:]) - OBS_CENTER[0]) / OBS_SCALE[0]
    np.testing.assert_allclose(obs[:k], clean + s.snoise[0] / OBS_SCALE[0], atol=1e-6)
    assert np.all(s.snoise[0] != 0.0) and np.all(np.abs(s.snoise[0]) < 5 * 0.05)
    assert obs[k] == pytest.approx(0.3) and obs[k + 1] == pytest.approx(0.2)


def test_sensor_noise_is_a_separate_stream_and_white():
    quiet = HelicalGearEnv(observe="x13", sensor_noise=0.0, **FAST)
    noisy = HelicalGearEnv(observe="x13", sensor_noise=0.1, **FAST)
    oq, iq = quiet.reset(seed=5)
    on, inn = noisy.reset(seed=5)
    diffs = []
    for _ in range(200):
        oq, _, _, _, iq = quiet.step(np.zeros(1))
        on, _, _, _, inn = noisy.step(np.zeros(1))
        # The plant's future does not depend on the sensor noise level.
        np.testing.assert_array_equal(iq["state"], inn["state"])
        diffs.append(on[7] - oq[7])  # the newest reading
    d = np.array(diffs) * OBS_SCALE[0]
    assert abs(d.std() - 0.1) < 0.02 and abs(d.mean()) < 0.03
    assert abs(np.corrcoef(d[:-1], d[1:])[0, 1]) < 0.2


def test_controllers_decode_the_x13_layout():
    from agents.controllers import EnvInfo

    env = HelicalGearEnv(observe="x13", sensor_noise=0.0, history=3, omega0=1.25, **FAST)
    obs, info = env.reset(seed=0)
    ei = EnvInfo.from_env(env)
    np.testing.assert_allclose(ei.omega0_of(obs[None]), [1.25], atol=1e-6)
    np.testing.assert_allclose(ei.x13(obs[None])[0, -1], info["state"][12], atol=1e-6)


# ------------------------------------------------------------------ rate_limit
def test_rate_limit_caps_the_applied_action_and_effort_counts_it():
    r = 0.25
    env = HelicalGearEnv(rate_limit=r, **FAST)
    obs, _ = env.reset(seed=0)
    applied = [0.0]
    for cmd in (1.0, 1.0, 1.0, 1.0, 1.0, -1.0, -1.0, 0.3, 7.0):
        obs, _, _, _, info = env.step(np.array([cmd]))
        a = float(obs[16])
        assert abs(a - applied[-1]) <= r + 1e-7
        assert info["effort"] == pytest.approx(a * a, abs=1e-6)
        omega_cmd = 1.2 * (1.0 + 0.05 * a)
        assert info["omega"] == pytest.approx(omega_cmd + info["delta_omega"], abs=1e-6)
        applied.append(a)
    np.testing.assert_allclose(applied, [0, .25, .5, .75, 1, 1, .75, .5, .3, .55], atol=1e-7)


def test_rate_limited_damping_starts_from_no_damping():
    env = HelicalGearEnv(control="damping", rate_limit=0.5, **FAST)
    env.reset(seed=0)
    info = env.step(np.array([1.0]))[4]
    assert info["delta_xi"] == pytest.approx(0.05 * 0.25)  # a: −1 → −0.5, u = 0.25


# ------------------------------------------------------------------ defaults, vector
def test_new_options_at_their_defaults_change_nothing():
    a = HelicalGearEnv(**FAST)
    b = HelicalGearEnv(profile=None, plant=None, observe="full", sensor_noise=0.0,
                       rate_limit=None, **FAST)
    oa, _ = a.reset(seed=1)
    ob, _ = b.reset(seed=1)
    for _ in range(5):
        oa, ra, *_ = a.step(np.array([0.7]))
        ob, rb, *_ = b.step(np.array([0.7]))
    np.testing.assert_array_equal(oa, ob)
    assert ra == rb


@pytest.mark.skipif(not NATIVE_VECTOR, reason="HelicalGearVectorEnv needs Gymnasium's 1.x "
                    "gymnasium.vector.VectorEnv (absent on 0.29)")
@pytest.mark.parametrize("kwargs", [
    {"observe": "x13", "sensor_noise": 0.03, "rate_limit": 0.1, "omega0": (1.19, 1.23)},
    {"plant": PLANT, "omega0": (1.19, 1.23)},
    {"scenario": "profile", "profile": ((0, 1.1), (3, 1.25), (6, 1.15))},
])
def test_vector_env_i_equals_single_env_under_the_new_options(kwargs):
    n, s = 3, 40
    vec = HelicalGearVectorEnv(n, **kwargs, **FAST)
    obs, _ = vec.reset(seed=s)
    singles = [HelicalGearEnv(**kwargs, **FAST) for _ in range(n)]
    np.testing.assert_array_equal(obs, np.array([e.reset(seed=s + i)[0]
                                                 for i, e in enumerate(singles)]))
    rng = np.random.default_rng(0)
    for _ in range(6):
        a = rng.uniform(-1, 1, (n, 1))
        obs, rew, *_ = vec.step(a)
        for i, e in enumerate(singles):
            o, r, *_ = e.step(a[i])
            np.testing.assert_array_equal(obs[i], o)
            assert rew[i] == r


def test_get_set_state_replays_sensing_and_plant():
    env = HelicalGearEnv(observe="x13", sensor_noise=0.05, rate_limit=0.2,
                         plant=PLANT, omega0=(1.19, 1.23), **FAST)
    env.reset(seed=2)
    env.step(np.array([0.5]))
    saved = env.get_state()
    first = [env.step(np.array([a]))[0] for a in (1.0, -1.0, 0.2)]
    env.set_state(saved)
    again = [env.step(np.array([a]))[0] for a in (1.0, -1.0, 0.2)]
    np.testing.assert_array_equal(np.array(first), np.array(again))


# ------------------------------------------------------------------ the suite ids
@pytest.mark.parametrize("split", suite.SPLITS, ids=lambda s: s.id.split("/")[1])
def test_both_checkers_pass_on_every_suite_id(split):
    assert gear_env.suite.get(split.id) is split
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym_check_env(gym.make(split.id).unwrapped, skip_render_check=True)
        sb3_check_env(gym.make(split.id).unwrapped, warn=True)
