"""ppo-obs, sac-obs, td3-obs: SB3 from scratch on the env's observation-only reward."""

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from agents.envs import RL_METHODS, make_env  # noqa: E402
from agents.evaluate import SB3Agent  # noqa: E402
from agents.evaluation.judge import run_episode  # noqa: E402
from agents.learning import from_scratch  # noqa: E402
from agents.learning.training import load_hyperparams, train  # noqa: E402
from gear_env._compat import NATIVE_VECTOR  # noqa: E402

ENV = "gear_env/HelicalGear-v0"
CHEAP = {"omega0": 1.2, "max_detuning": 0.01, "variance": 5.22e-5, "steps_per_period": 32,
         "warmup_periods": 20}
TINY = {
    "ppo-obs": {"n_steps": 16, "batch_size": 64, "policy_kwargs": "dict(net_arch=[8])"},
    "sac-obs": {"learning_starts": 64, "batch_size": 32, "gradient_steps": 1, "buffer_size": 1000,
                "policy_kwargs": "dict(net_arch=[8])"},
    "sac-obs-economy": {"learning_starts": 64, "batch_size": 32, "gradient_steps": 1,
                        "buffer_size": 1000, "policy_kwargs": "dict(net_arch=[8])"},
    "td3-obs": {"learning_starts": 64, "batch_size": 32, "gradient_steps": 1, "buffer_size": 1000,
                "policy_kwargs": "dict(net_arch=[8])"},
}


def test_entries_train_on_the_observation_only():
    assert from_scratch.READS == {"training_reads": "observation", "teacher": None,
                                  "hybrid": False}
    for name, algo in from_scratch.NAMES.items():
        assert RL_METHODS[name] == algo
        for split in ("Fixed", "Windows", "Sensing", "Damping"):
            entry = load_hyperparams(name, f"gear_env/{split}-train-small-v1")
            from_scratch.check_observation_only(name, entry)
            assert entry["env_kwargs"]["reward"] == "return"
    # today's published entries read the twin of the true state: not from scratch
    with pytest.raises(ValueError, match="`reward` of 'ppo' must be one of return, dispersion"):
        from_scratch.check_observation_only("ppo", load_hyperparams("ppo", ENV))
    with pytest.raises(ValueError, match="`vec_env_wrapper` of 'x' must be empty"):
        from_scratch.check_observation_only("x", {"vec_env_wrapper": "a.B"})


# sac-obs-economy's effort weight is set on the native vector env while it trains
# (agents.learning.schedule.native_env), which Gymnasium 0.29 does not have.
@pytest.mark.parametrize("name", [
    pytest.param(n, marks=pytest.mark.skipif(
        n == "sac-obs-economy" and not NATIVE_VECTOR,
        reason="the adaptive effort weight needs the native vector env (Gymnasium 1.x)"))
    for n in sorted(from_scratch.NAMES)])
def test_entry_trains_saves_loads_and_reads_the_observation(tmp_path, name):
    res = train(name, env_id=ENV, env_kwargs=CHEAP, out=tmp_path / name, timesteps=256, n_envs=4,
                seed=0, hyperparams=TINY[name], progress_bar=False, tensorboard=False,
                eval_freq=10**9, save_freq=10**9)
    assert res.num_timesteps >= 256
    agent = SB3Agent(res.out)
    assert agent.deployment is None and agent.config["algo"] == name
    assert agent.config["env_kwargs"]["reward"] == "return"
    env = make_env(ENV, {**CHEAP, "reward": "return"})
    obs, _ = env.reset(seed=1_000_000)
    assert agent.model.observation_space.shape == obs.shape  # the observation, nothing else
    a, _ = agent.predict(obs)
    assert a.shape == (1,) and np.all(np.abs(a) <= 1.0)
    assert run_episode(agent, env, seed=1_000_000).length == 256


def test_benchmark_runs_the_named_methods_as_learned_agents(tmp_path):
    from agents.benchmark.jobs import default_budget, job_specs, parse_budget, suite_tasks

    names = sorted(RL_METHODS)
    budgets = parse_budget(",".join(f"{n}=1000" for n in names))
    specs = job_specs(suite_tasks()[:1], names, 1, budgets, tmp_path)
    learned = {s["agent"]: s for s in specs if s["kind"] == "learned"}
    assert sorted(learned) == names
    assert all(s["budget"] == 1000 and s["train_env_id"] == "gear_env/Fixed-train-small-v1"
               for s in learned.values())
    assert default_budget("ogy-delay+ppo") == 1_000_000 and default_budget("sac-obs") == 200_000
    # a yml with suite entries only (the imitation agents') gives its first entry's budget
    assert default_budget("dagger-lqr") == 16384 and default_budget("bc-ogy") == 8192


def test_train_py_trains_sac_obs_by_default(tmp_path):
    """Issue 27 item 6: the learned agent that holds suite v1 is train.py's default."""
    import yaml

    from agents.envs import DEFAULT_ALGO
    from agents.teaching import main

    assert DEFAULT_ALGO == "sac-obs"
    out = tmp_path / "default"
    assert main(["--env-kwargs", "warmup_periods=20", "steps_per_period=32", "--timesteps", "256",
                 "--n-envs", "4", "--out", str(out), "--no-progress", "--no-tensorboard"]) == 0
    cfg = yaml.safe_load((out / "config.yml").read_text())
    assert cfg["algo"] == "sac-obs" and cfg["env_kwargs"]["reward"] == "return"
    assert cfg["learned"] == {"training_reads": "observation", "teacher": None, "hybrid": False}


def test_frame_stack_gives_the_policy_memory_of_the_last_k_observations(tmp_path):
    # rl-zoo3's frame_stack key: VecFrameStack in training; SB3Agent stacks the same way
    kw = {**CHEAP, "observe": "x13", "sensor_noise": 0.02}
    res = train("sac-obs", env_id=ENV, env_kwargs=kw, out=tmp_path / "fs", timesteps=128,
                n_envs=4, seed=0, hyperparams={**TINY["sac-obs"], "frame_stack": 3},
                progress_bar=False, tensorboard=False, eval_freq=10**9, save_freq=10**9)
    agent = SB3Agent(res.out)
    assert agent.config["frame_stack"] == 3
    env = make_env(ENV, {**kw, "reward": "return"})
    obs, _ = env.reset(seed=1_000_000)
    assert agent.model.observation_space.shape == (3 * obs.shape[0],)
    a, _ = agent.predict(obs)
    assert a.shape == (1,) and np.all(np.abs(a) <= 1.0)
    # zeros before the first observation, the newest last (VecFrameStack's layout)
    assert np.all(agent.frames[: 2 * obs.shape[0]] == 0.0)
    np.testing.assert_array_equal(agent.frames[2 * obs.shape[0]:], obs.astype(np.float32))
    with pytest.raises(ValueError, match="`frame_stack` must be an integer >= 1"):
        train("sac-obs", env_id=ENV, env_kwargs=kw, out=tmp_path / "bad", timesteps=8,
              n_envs=1, hyperparams={"frame_stack": 0}, progress_bar=False, tensorboard=False)
