"""Residual RL on top of ogy-delay (agents.hybrid.residual, the agent ``ogy-delay+ppo``).

A cheap env (64 RK4 steps per period, a short warm-up, v1's 1 % band and noise) whose
ogy-delay learning phase of 8 episodes identifies a period-4 orbit in well under a second.
"""

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from agents.controllers import EnvInfo  # noqa: E402
from agents.envs import RL_METHODS, make_env  # noqa: E402
from agents.evaluate import SB3Agent  # noqa: E402
from agents.evaluation.judge import run_episode  # noqa: E402
from agents.hybrid import residual  # noqa: E402
from agents.learning.training import load_hyperparams, train  # noqa: E402

ENV = "gear_env/HelicalGear-v0"
CHEAP = {"omega0": 1.2, "max_detuning": 0.01, "variance": 5.22e-5, "steps_per_period": 64,
         "warmup_periods": 50, "reward": "return"}
BASE = {"episodes": 8}
WRAPPER = [{"agents.hybrid.residual.ResidualVecEnv": {
    "train_env_id": ENV, "train_env_kwargs": CHEAP, "base_options": BASE, "bound": 0.25}}]
TINY = {"n_steps": 16, "batch_size": 64, "policy_kwargs": "dict(net_arch=[8], log_std_init=-2.0)",
        "vec_env_wrapper": WRAPPER}


def _train(tmp_path, name, **hyper):
    return train("ogy-delay+ppo", env_id=ENV, env_kwargs=CHEAP, out=tmp_path / name,
                 timesteps=256, n_envs=8, seed=0, hyperparams={**TINY, **hyper},
                 progress_bar=False, tensorboard=False, eval_freq=10**9, save_freq=10**9)


def test_residual_record_and_yml():
    assert residual.READS == {"training_reads": "observation", "teacher": None,
                              "hybrid": "ogy-delay"}
    assert RL_METHODS["ogy-delay+ppo"] == "ppo"
    for split in ("Fixed", "Windows", "Sensing", "Damping"):
        entry = load_hyperparams("ogy-delay+ppo", f"gear_env/{split}-train-small-v1")
        (path, kw), = entry["vec_env_wrapper"][0].items()
        assert path == "agents.hybrid.residual.ResidualVecEnv"
        assert kw["train_env_id"] == f"gear_env/{split}-train-small-v1" and 0 < kw["bound"] <= 1
        assert entry["env_kwargs"]["reward"] == "return"  # observation-only training reward


def test_combine_bounds_the_residual():
    base = np.array([0.9, -0.2, 0.0], dtype=np.float32)
    out = residual.combine(base, np.array([1.0, -5.0, 0.0]), 0.25)
    # the residual is clipped to [-1, 1] before scaling, the sum to the band
    assert np.allclose(out, [1.0, -0.45, 0.0]) and out.dtype == np.float32
    assert np.array_equal(residual.combine(base, np.zeros(3), 0.25), base)


def test_zero_residual_is_ogy_delay_in_the_closed_loop(tmp_path):
    """An untrained residual (learning rate 0: the zeroed action mean stays 0) is ogy-delay."""
    res = _train(tmp_path, "zero", learning_rate=0.0)
    agent = SB3Agent(res.out)
    assert isinstance(agent.deployment, residual.ResidualDeployment)
    w = agent.model.policy.action_net.weight.detach().numpy()
    assert not np.any(w)  # the zero start survives save and load
    env = make_env(ENV, CHEAP)
    base = residual.make_base(ENV, CHEAP, options=BASE)
    assert base.design is not None and base.design.period >= 1  # a real orbit is held
    ep_hybrid = run_episode(agent, env, seed=1_000_003)
    ep_base = run_episode(base, env, seed=1_000_003)
    assert np.array_equal(ep_hybrid.actions, ep_base.actions)
    assert np.any(ep_base.actions != 0.0)  # the base acted: not two neutral episodes
    assert ep_hybrid.closed_loop_lyapunov == ep_base.closed_loop_lyapunov


def test_residual_trains_saves_loads_and_reads_the_observation(tmp_path):
    res = _train(tmp_path, "trained")
    agent = SB3Agent(res.out)
    w = agent.model.policy.action_net.weight.detach().numpy()
    assert np.any(w)  # training moved the residual off zero
    env = make_env(ENV, CHEAP)
    obs, _ = env.reset(seed=1_000_000)
    base = residual.make_base(ENV, CHEAP, options=BASE)
    a, _ = agent.predict(obs)
    b, _ = base.predict(obs)
    r, _ = agent.model.predict(agent.normalize(obs), deterministic=True)
    # the deployed action is the base's plus the bounded residual, from the observation alone
    assert np.array_equal(a, residual.combine(b, r, 0.25))
    assert np.all(np.abs(a - b) <= 0.25 + 1e-7)
    ep = run_episode(agent, env, seed=1_000_000)
    assert ep.length == 256 and np.all(np.abs(ep.actions) <= 1.0)
    assert EnvInfo.from_env(env).history == 8


def test_residual_refuses_a_zero_bound_and_another_layout(tmp_path):
    with pytest.raises(ValueError, match="`bound` must be > 0"):
        _train(tmp_path, "b0", vec_env_wrapper=[{"agents.hybrid.residual.ResidualVecEnv": {
            "train_env_id": ENV, "train_env_kwargs": CHEAP, "base_options": BASE, "bound": 0.0}}])
    with pytest.raises(ValueError, match="must have the observation"):
        _train(tmp_path, "layout", vec_env_wrapper=[{"agents.hybrid.residual.ResidualVecEnv": {
            "train_env_id": ENV, "train_env_kwargs": {**CHEAP, "history": 4},
            "base_options": BASE}}])
