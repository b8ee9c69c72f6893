"""Classical controllers: the SB3 predict protocol, their logic, and static detuning."""

from __future__ import annotations

import copy

import gymnasium as gym
import numpy as np
import pytest

import gear_env  # noqa: F401  (registers the env)
from agents.ceilings import PRIVILEGED_NAMES
from agents.controllers import (
    CONTROLLER_NAMES,
    DelayedFeedback,
    EnvInfo,
    make_controller,
    static_design,
)

ENV_ID = "gear_env/HelicalGear-v0"


def _env(control="frequency", steps=16, **kw):
    kw.setdefault("warmup_periods", 50)
    return gym.make(ENV_ID, control=control, max_episode_steps=steps, **kw)


@pytest.mark.parametrize("control", ["frequency", "damping", "both"])
def test_every_controller_runs_through_sb3_evaluate_policy(control):
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.monitor import Monitor

    env = Monitor(_env(control, steps=8, omega0=1.2, variance=0.00522))
    info = EnvInfo.from_env(env)
    for name in CONTROLLER_NAMES:
        if name == "max-damping" and control == "frequency":
            with pytest.raises(ValueError, match="max-damping"):
                make_controller(name, info)
            continue
        opts = {"action": info.neutral_action()} if name == "constant" else {}
        # The privileged ceilings (OGY, LQR, the oracle) read the env's state.
        opts = {"env": env} if name in PRIVILEGED_NAMES else opts
        ctl = make_controller(name, info, **opts)
        env.reset(seed=21)  # seeds the generator the episodes continue
        twin_env = copy.deepcopy(env)
        twin_ctl = ctl.for_twin(twin_env)  # OGY reads the twin's state, the rest copy
        rewards, lengths = evaluate_policy(ctl, env, n_eval_episodes=2,
                                           return_episode_rewards=True)
        assert lengths == [8, 8], name
        # Oracle: SB3's protocol returns what a plain predict/step loop of the same
        # controller on a twin env (same generator) sums, exactly.
        for want in rewards:
            obs, _ = twin_env.reset()
            total, done = 0.0, False
            while not done:
                act, _ = twin_ctl.predict(obs)
                obs, r, term, trunc, _ = twin_env.step(act)
                total += r
                done = term or trunc
            assert np.float32(total) == pytest.approx(want, rel=1e-6), name
        act, state = ctl.predict(env.observation_space.sample())
        assert state is None
        assert act.shape == env.action_space.shape and act.dtype == np.float32
        assert env.action_space.contains(act), name


def test_no_control_applies_no_control():
    for control, neutral in (("frequency", [0.0]), ("damping", [-1.0]), ("both", [0.0, -1.0])):
        env = _env(control)
        ctl = make_controller("no-control", EnvInfo.from_env(env))
        obs, _ = env.reset(seed=3)
        act, _ = ctl.predict(obs)
        np.testing.assert_array_equal(act, np.array(neutral, dtype=np.float32))
        _, _, _, _, info = env.step(act)
        assert info["effort"] == 0.0 and info["delta_xi"] == 0.0


def test_max_damping_sets_the_largest_damping():
    env = _env("damping", max_damping=0.04)
    ctl = make_controller("max-damping", EnvInfo.from_env(env))
    obs, _ = env.reset(seed=0)
    _, _, _, _, info = env.step(ctl.predict(obs)[0])
    assert info["delta_xi"] == pytest.approx(0.04)


def test_random_is_seeded_and_batched():
    info = EnvInfo.from_env(_env("both"))
    a = make_controller("random", info, seed=5)
    b = make_controller("random", info, seed=5)
    obs = np.zeros((4, 2 * info.history + 4), dtype=np.float32)
    xa, xb = a.predict(obs)[0], b.predict(obs)[0]
    np.testing.assert_array_equal(xa, xb)
    assert xa.shape == (4, 2) and np.all(np.abs(xa) <= 1)
    a.reset(5)
    np.testing.assert_array_equal(a.predict(obs)[0], xa)


def test_delayed_feedback_is_pyragas_on_the_x13_samples():
    env = _env("frequency", history=4)
    info = EnvInfo.from_env(env)
    ctl = DelayedFeedback(info, gain=0.8, delay=2)
    obs = np.zeros(info.history * 2 + 3, dtype=np.float32)
    x13 = np.array([0.9, 1.1, 0.7, 1.0])  # raw, oldest first
    obs[list(info.x13_slice)] = (x13 - info.x13_centre) / info.x13_scale
    obs[1::2][: info.history] = 7.0  # x14 entries must not matter... (clipped later)
    obs[info.x13_slice[-1] + 1] = 0.0
    act, _ = ctl.predict(obs)
    # u = K (x13[k-2] - x13[k]) = 0.8 (1.1 - 1.0)
    assert act[0] == pytest.approx(0.8 * (1.1 - 1.0), abs=1e-6)
    # A period-2 sequence makes the delay-2 signal vanish.
    x13 = np.array([0.9, 1.2, 0.9, 1.2])
    obs[list(info.x13_slice)] = (x13 - info.x13_centre) / info.x13_scale
    assert ctl.predict(obs)[0][0] == pytest.approx(0.0, abs=1e-6)
    with pytest.raises(ValueError, match="delay"):
        DelayedFeedback(info, gain=1.0, delay=4)


def test_controller_input_errors_are_one_sentence():
    info = EnvInfo.from_env(_env("frequency"))
    with pytest.raises(ValueError, match="`action` must be 1 number"):
        make_controller("constant", info, action=[0.1, 0.2])
    with pytest.raises(ValueError, match="`agent` must be one of"):
        make_controller("pid", info)
    with pytest.raises(ValueError, match="`gain`"):
        make_controller("delayed-feedback", info, gain=float("nan"))


def test_static_detuning_regularises_omega_1_2():
    """The design found at ω0 = 1.2 (chaotic uncontrolled) has a negative exponent.

    The check is the exponent of the evaluated episodes: held-out seeds, twin trajectory
    under the same noise and actions (agents.evaluate); no-control at the same seeds must
    stay positive, so the test fails if either side is wrong.
    """
    from agents.evaluate import evaluate

    env = gym.make(ENV_ID, omega0=1.2, variance=0.00522)
    info = EnvInfo.from_env(env)
    kind, value, lam = static_design(info, 1.2, 0.00522)
    assert kind == "frequency" and lam < 0.0 and 0.0 < abs(value) <= 1.0
    res = evaluate(make_controller("static-detuning", info), env=env, episodes=5, seed=10_000)
    free = evaluate(make_controller("no-control", info), env=env, episodes=5, seed=10_000)
    lams = [e.lyapunov for e in res.per_episode]
    # Under noise the design is a probability, not a certainty: >= 4 of 5 regular.
    assert res.regular_fraction >= 0.8 and res.mean_lyapunov < 0.0, lams
    assert all(e.lyapunov > 0.0 for e in free.per_episode)
    assert res.mean_effort == pytest.approx(value**2, rel=1e-6)
    # The cache answers the second request without a new search.
    assert static_design(info, 1.2, 0.00522) == (kind, value, lam)


def test_static_design_keeps_no_control_where_the_gear_is_already_regular():
    # At ω0 = 0.64 with the paper's middle noise level the uncontrolled motion has a
    # negative exponent (benchmark table, no-control row), so nothing should be added.
    info = EnvInfo.from_env(gym.make(ENV_ID, control="damping"))
    kind, value, lam = static_design(info, 0.64, 0.00522)
    assert (kind, value) == ("damping", -1.0) and lam < 0.0
    # At ω0 = 1.2 it must add damping: the same search cannot return "no control".
    kind, value, lam = static_design(info, 1.2, 0.00522)
    assert kind == "damping" and value > -1.0 and lam < 0.0
