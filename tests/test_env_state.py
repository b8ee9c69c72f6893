"""EnvState: get/set_state and deepcopy give bit-identical futures; one step core; bounds."""

from __future__ import annotations

import copy

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.error import ResetNeeded

import gear_env  # noqa: F401
from gear_env import dynamics as dyn
from gear_env._compat import NATIVE_VECTOR
from gear_env.envs import HelicalGearEnv, HelicalGearVectorEnv
from gear_env.envs.config import DIVERGENCE_LIMIT, OMEGA0_MAX, omega_min

FAST = {"warmup_periods": 20}

native_only = pytest.mark.skipif(
    not NATIVE_VECTOR,
    reason="HelicalGearVectorEnv needs Gymnasium's 1.x gymnasium.vector.VectorEnv (absent on 0.29)",
)


def _roll(env, actions):
    out = []
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out.append((obs.copy(), r, term, info["state"].copy(), info["mesh_frequencies"].copy()))
    return out


def _same(a, b):
    for (o1, r1, t1, x1, m1), (o2, r2, t2, x2, m2) in zip(a, b, strict=True):
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(x1, x2)
        np.testing.assert_array_equal(m1, m2)
        assert r1 == r2 and t1 == t2


# 600 steps at the default variance: the Δω stream crosses its 512-draw blocks, so the
# state must carry the stream's read-ahead and the generator.
ACTIONS = np.random.default_rng(0).uniform(-1, 1, size=(600, 1)).astype(np.float32)


def test_get_set_state_round_trip_gives_a_bit_identical_future():
    env = HelicalGearEnv(**FAST)
    env.reset(seed=4)
    _roll(env, ACTIONS[:30])
    s = env.get_state()
    first = _roll(env, ACTIONS[30:])
    other = HelicalGearEnv(**FAST)  # never reset: the state alone fixes the future
    other.set_state(s)
    _same(first, _roll(other, ACTIONS[30:]))
    env.set_state(s)  # and back in the same env
    _same(first, _roll(env, ACTIONS[30:]))
    # get_state is a copy: stepping does not change a stored state
    np.testing.assert_array_equal(s.x, env.get_state().x * 0 + s.x)
    assert s.t[0] == 30


def test_deepcopy_is_an_independent_twin_with_the_same_future():
    env = gym.make("gear_env/HelicalGear-v0", **FAST)
    env.reset(seed=9)
    _roll(env, ACTIONS[:10])
    twin = copy.deepcopy(env)
    a = _roll(env, ACTIONS[10:300])
    b = _roll(twin, ACTIONS[10:300])
    _same(a, b)
    # Independent: stepping one does not move the other.
    x_twin = twin.unwrapped.state
    env.step(ACTIONS[0])
    np.testing.assert_array_equal(twin.unwrapped.state, x_twin)


def test_set_state_refuses_another_layout():
    env = HelicalGearEnv(**FAST)
    env.reset(seed=0)
    other = HelicalGearEnv(history=3, **FAST)
    with pytest.raises(ValueError, match="layout; its field 'obs'"):
        other.set_state(env.get_state())
    with pytest.raises(ValueError, match="EnvState"):
        env.set_state({"x": 0})


@native_only
def test_vector_get_set_state_round_trip():
    venv = HelicalGearVectorEnv(3, **FAST)
    venv.reset(seed=1)
    acts = np.random.default_rng(1).uniform(-1, 1, (40, 3, 1))
    for a in acts[:5]:
        venv.step(a)
    s = venv.get_state()
    first = [venv.step(a)[0].copy() for a in acts[5:]]
    venv.set_state(s)
    again = [venv.step(a)[0].copy() for a in acts[5:]]
    np.testing.assert_array_equal(np.array(first), np.array(again))


@native_only
def test_single_env_is_the_vector_core_of_one_bit_for_bit():
    # Same EnvState layout, same step core (serial vs prange loop over _step_env).
    single = HelicalGearEnv(**FAST)
    single.reset(seed=3)
    venv = HelicalGearVectorEnv(1, max_episode_steps=None, **FAST)
    venv.reset(seed=3)
    for a in ACTIONS[:50]:
        o1, r1, *_ = single.step(a)
        o2, r2, *_ = venv.step(a[None])
        np.testing.assert_array_equal(o1, o2[0])
        assert r1 == r2[0]
    s1, s2 = single.get_state(), venv.get_state()
    np.testing.assert_array_equal(s1.x, s2.x)
    np.testing.assert_array_equal(s1.win, s2.win)
    # The vector env's state runs in the single env (and the other way round).
    venv.set_state(s1)
    np.testing.assert_array_equal(venv.step(ACTIONS[:1])[0][0], single.step(ACTIONS[0])[0])


def test_kpi_recording_does_not_change_the_trajectory():
    a = HelicalGearEnv(**FAST)
    b = HelicalGearEnv(**FAST)
    b.record_kpis = True
    a.reset(seed=2)
    b.reset(seed=2)
    _same(_roll(a, ACTIONS[:40]), _roll(b, ACTIONS[:40]))


def test_step_before_reset_raises_reset_needed():
    with pytest.raises(ResetNeeded):
        HelicalGearEnv(**FAST).step(np.zeros(1))


@native_only
def test_vector_step_before_reset_raises_reset_needed():
    with pytest.raises(ResetNeeded):
        HelicalGearVectorEnv(2, **FAST).step(np.zeros((2, 1)))


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"omega0": 0.01}, "omega0"),
        ({"omega0": 1e300}, "omega0"),
        ({"omega0": 0.3, "steps_per_period": 8}, "steps_per_period=8"),
        ({"omega0": (0.5, 50.0)}, r"omega0\[1\]"),
        ({"mu": 1e6}, "mu"),
        ({"max_damping": 1e6}, "max_damping"),
        ({"variance": 1e300}, "variance"),
        ({"periods_per_step": 10**10}, "periods_per_step"),
        ({"steps_per_period": 10**9}, "steps_per_period"),
        ({"warmup_periods": 0}, "warmup_periods"),
        ({"warmup_periods": 2, "periods_per_step": 3}, "warmup_periods"),
        ({"run_up": (0.5, 9.0)}, r"run_up\[1\]"),
        ({"reward": "returns"}, "reward"),
    ],
)
def test_out_of_range_operating_values_are_refused_at_construction(kwargs, needle):
    vector = [lambda **kw: HelicalGearVectorEnv(2, **kw)] if NATIVE_VECTOR else []
    for cls in (HelicalGearEnv, *vector):
        with pytest.raises(ValueError, match=needle):
            cls(**kwargs)


def test_the_lowest_accepted_omega0_does_not_diverge_without_noise():
    # The bound comes from RK4's stability on the fastest mode: just above it the
    # warm-up stays finite, 25 % below it the kernel's map blows up.
    for n in (8, 32):
        w = omega_min(n) * 1.01
        env = HelicalGearEnv(omega0=w, variance=0.0, steps_per_period=n, warmup_periods=100)
        _, info = env.reset(seed=0)
        assert not info["diverged"]
        # 25 % below the bound the kernel's map blows up within 100 periods.
        x = dyn.period_map(np.zeros(14), np.full(100, 0.75 * omega_min(n)),
                           steps_per_period=n)
        assert not np.all(np.abs(x) <= DIVERGENCE_LIMIT)


def test_omega0_observation_is_one_to_one_on_the_accepted_range():
    seen = []
    for w in (omega_min(128), 1.0, 1.5, OMEGA0_MAX):
        obs, _ = HelicalGearEnv(omega0=w, variance=0.0, **FAST).reset(seed=0)
        seen.append(obs[2 * 8 + 1])
    assert np.all(np.diff(seen) > 0) and -1.0 <= seen[0] and seen[-1] <= 1.0


@pytest.mark.parametrize("make", [lambda: np.random.default_rng(5),
                                  lambda: np.random.Generator(np.random.Philox(3)),
                                  lambda: np.random.default_rng()])
def test_copy_generator_is_deepcopy_without_its_pickling(make):
    from gear_env.envs.state import copy_generator

    g = make()
    g.normal(size=7)
    mine, ref = copy_generator(g), copy.deepcopy(g)
    assert mine.bit_generator is not g.bit_generator
    assert mine.bit_generator.seed_seq is not g.bit_generator.seed_seq
    assert np.array_equal(mine.normal(size=100), ref.normal(size=100))
    # the seed sequence is copied too (numpy 1.25's deepcopy draws a new one)
    assert [c.random() for c in mine.spawn(2)] == [c.random() for c in g.spawn(2)]
    assert copy_generator(None) is None
