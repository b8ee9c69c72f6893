"""Episode semantics: seeding, the noise stream, the reward, divergence, run-up, twins."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.utils import seeding

from gear_env import dynamics as dyn
from gear_env.analysis.indicators import best_period, dispersion
from gear_env.envs import HelicalGearEnv
from gear_env.envs.config import HINT_REL_TOL, HINT_TOL
from gear_env.noise import draw_delta_omega


def _rollout(env, seed, n_steps, action_seed=7):
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng(action_seed)
    out = [(obs, 0.0, False, info)]
    for _ in range(n_steps):
        a = rng.uniform(-1.2, 1.2, env.action_space.shape).astype(np.float32)
        obs, r, term, _, info = env.step(a)
        out.append((obs, r, term, info))
    return out


def _same(a, b):
    for (oa, ra, ta, ia), (ob, rb, tb, ib) in zip(a, b, strict=True):
        if not (np.array_equal(oa, ob) and ra == rb and ta == tb and ia.keys() == ib.keys()):
            return False
        for k in ia:
            if isinstance(ia[k], str):
                if ia[k] != ib[k]:
                    return False
            elif not np.array_equal(ia[k], ib[k], equal_nan=True):
                return False
    return True


@pytest.mark.parametrize("control", ["frequency", "damping", "both"])
def test_same_seed_gives_bit_identical_rollout(control):
    kw = {"control": control, "warmup_periods": 50, "omega0": (1.0, 1.3), "variance": [0.00522, 0.0522]}
    a = _rollout(HelicalGearEnv(**kw), 11, 40)
    b = _rollout(HelicalGearEnv(**kw), 11, 40)
    c = _rollout(HelicalGearEnv(**kw), 12, 40)
    assert _same(a, b)
    assert not _same(a, c)


def test_reset_with_same_seed_reproduces_on_the_same_instance():
    env = HelicalGearEnv(warmup_periods=30)
    a = _rollout(env, 5, 20)
    b = _rollout(env, 5, 20)
    assert _same(a, b)


def test_noise_is_draw_delta_omega_on_np_random_step_by_step():
    """The Δω stream is exactly noise.py's: draw_delta_omega(np_random, ω, v, P) per step."""
    env = HelicalGearEnv(control="frequency", periods_per_step=3, warmup_periods=17,
                         variance=0.0522, omega0=0.5)
    seed = 4
    _, info0 = env.reset(seed=seed)
    rng, _ = seeding.np_random(seed)  # what super().reset(seed=seed) builds
    warm = 0.5 + draw_delta_omega(rng, 0.5, 0.0522, 17)
    np.testing.assert_array_equal(info0["mesh_frequencies"], warm[-3:])
    # At ω ≈ 0.5 and sd 0.23 about 2 % of the normals fall below the redraw floor
    # -0.95 ω, so 900 draws exercise the skip path of the stream (checked here).
    probe, _ = seeding.np_random(seed)
    probe.normal(0.0, np.sqrt(0.0522), size=17 + 512)
    assert np.sum(probe.normal(0.0, np.sqrt(0.0522), size=900) < -0.95 * 0.475) > 0
    act = np.random.default_rng(0)
    for _ in range(300):  # > one block of 512 draws: exercises the refill
        a = act.uniform(-1, 1, 1)
        _, _, _, _, info = env.step(a.astype(np.float32))
        omega_cmd = 0.5 * (1.0 + 0.05 * float(np.float32(a[0])))
        expect = omega_cmd + draw_delta_omega(rng, omega_cmd, 0.0522, 3)
        np.testing.assert_array_equal(info["mesh_frequencies"], expect)


def test_no_noise_when_variance_is_zero():
    env = HelicalGearEnv(variance=0.0, warmup_periods=10)
    env.reset(seed=0)
    state = env.np_random.bit_generator.state
    for _ in range(5):
        _, _, _, _, info = env.step(np.array([0.2]))
        assert info["delta_omega"] == 0.0
        assert info["omega"] == 1.2 * (1.0 + 0.05 * 0.2)
    assert env.np_random.bit_generator.state == state  # nothing drawn


def test_twin_resimulation_from_info_is_exact():
    """A twin started from info["state"] and fed mesh_frequencies/delta_xi matches bitwise."""
    env = HelicalGearEnv(control="both", periods_per_step=2, warmup_periods=40)
    _, info = env.reset(seed=9)
    x = info["state"].copy()
    params = env.unwrapped.params
    rng = np.random.default_rng(3)
    for _ in range(25):
        _, _, _, _, info = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        pts = dyn.period_map(
            x, info["mesh_frequencies"], params=params.replace(delta_xi=info["delta_xi"]),
            steps_per_period=env.unwrapped.steps_per_period,
        )
        x = pts[-1]
    np.testing.assert_array_equal(x, env.unwrapped.state)


def test_reward_is_minus_analysis_dispersion_minus_effort():
    env = HelicalGearEnv(control="both", warmup_periods=50, effort_weight=0.3)
    env.reset(seed=1)
    pts = []
    rng = np.random.default_rng(0)
    for t in range(40):
        a = rng.uniform(-1, 1, 2).astype(np.float32)
        _, reward, _, _, info = env.step(a)
        pts.append(env.unwrapped.state[12:14])
        u = np.array([float(a[0]), 0.5 * (float(a[1]) + 1.0)])
        assert info["effort"] == pytest.approx(np.mean(u**2), rel=1e-12)
        assert reward == -info["dispersion"] - 0.3 * info["effort"]
        if t >= 31:  # the window holds 32 points of this episode's steps
            assert info["dispersion"] == dispersion(np.array(pts[-32:]))
    assert -1.3 <= reward <= 0.0


@pytest.mark.parametrize(("omega0", "variance"), [(0.85, 0.0), (0.9, 0.000522), (1.2, 0.00522)])
def test_period_is_analysis_best_period(omega0, variance):
    env = HelicalGearEnv(omega0=omega0, variance=variance, warmup_periods=100)
    env.reset(seed=3)
    pts = []
    for t in range(60):
        _, _, _, _, info = env.step(np.zeros(1))
        pts.append(env.unwrapped.state[12:14])
        if t >= 31:
            window = np.array(pts[-32:])
            d = dispersion(window)
            assert info["dispersion"] == d
            p = best_period(window, tol=HINT_TOL, rel_tol=HINT_REL_TOL) if d <= HINT_TOL else None
            assert info["period"] == (p or 0)


def test_periodic_operating_point_reads_periodic():
    # ω = 0.85 without noise is period-1 (MODEL.md defaults, 128 steps: see accuracy test).
    env = HelicalGearEnv(omega0=0.85, variance=0.0, warmup_periods=300)
    _, info = env.reset(seed=0)
    assert info["dispersion"] < 1e-6
    assert info["period"] == 1


def test_divergence_terminates_with_finite_observation():
    # Ω_k pushed by Δω below 0.40 with 8 RK4 steps per period: h Ω_n > 2.8, RK4 is
    # unstable (ω0 = 0.42 itself is accepted: config.omega_min(8) = 0.40).
    env = HelicalGearEnv(omega0=0.42, variance=0.0522, steps_per_period=8, warmup_periods=1,
                         effort_weight=0.5)
    env.reset(seed=0)
    for _ in range(50):
        obs, reward, terminated, truncated, info = env.step(np.array([1.0]))
        if terminated:
            break
    assert terminated and not truncated and info["diverged"]
    assert np.all(np.isfinite(obs)) and env.observation_space.contains(obs)
    assert reward == -1.0 - 0.5 * 1.0  # the documented minimum
    assert not np.all(np.abs(env.unwrapped.state) <= 1e3)


def test_divergence_during_warmup_is_reported_at_reset():
    env = HelicalGearEnv(omega0=0.42, variance=0.0522, steps_per_period=8, warmup_periods=100)
    obs, info = env.reset(seed=0)
    assert info["diverged"] and env.observation_space.contains(obs)
    _, _, terminated, _, info = env.step(np.zeros(1))
    assert terminated and info["diverged"]


def test_run_up_ramps_omega0_linearly_then_holds():
    env = HelicalGearEnv(scenario="run-up", run_up=(0.6, 1.4), run_up_steps=8,
                         variance=0.0, warmup_periods=10)
    obs, info = env.reset(seed=0)
    assert info["omega0"] == 0.6 and obs[-2] == np.float32(-0.4)
    seen = []
    for _ in range(12):
        obs, _, _, _, info = env.step(np.zeros(1))
        seen.append(info["omega0"])
        assert info["omega"] == info["omega0"]  # no detuning, no noise
        assert obs[-2] == np.float32(info["omega0"] - 1.0)
    np.testing.assert_allclose(seen[:8], 0.6 + 0.1 * np.arange(1, 9), rtol=0, atol=1e-12)
    assert seen[8:] == [1.4] * 4
    with pytest.raises(ValueError, match="run-up"):
        env.reset(options={"omega0": 1.0})
    down = HelicalGearEnv(scenario="run-up", run_up=(1.4, 0.6), run_up_steps=4, warmup_periods=2)
    down.reset(seed=0)
    seen = [down.step(np.zeros(1))[4]["omega0"] for _ in range(4)]
    np.testing.assert_allclose(seen, [1.2, 1.0, 0.8, 0.6], rtol=0, atol=1e-12)


def test_periods_per_step_advances_that_many_periods():
    one = HelicalGearEnv(periods_per_step=1, variance=0.0, warmup_periods=20)
    four = HelicalGearEnv(periods_per_step=4, variance=0.0, warmup_periods=20)
    one.reset(seed=0)
    four.reset(seed=0)
    for _ in range(4):
        one.step(np.array([0.5]))
    _, _, _, _, info = four.step(np.array([0.5]))
    np.testing.assert_array_equal(one.unwrapped.state, four.unwrapped.state)
    assert info["mesh_frequencies"].shape == (4,)
