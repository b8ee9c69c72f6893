"""RecurrentPPO (``ppo_lstm``, the extra gear-env[recurrent]): the missing extra, train.py,
the LSTM state SB3Agent carries, the closed-loop judge's twin, a benchmark job's curve.

Every test but the missing-extra ones skips without sb3-contrib (CI installs ``.[dev]``).
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml

import gear_env  # noqa: F401

ENV_ID = "gear_env/HelicalGear-v0"
FAST_ENV = {"warmup_periods": 20, "steps_per_period": 32}
TINY_LSTM = "dict(lstm_hidden_size=8, net_arch=[8])"
HYPERPARAMS = Path(__file__).resolve().parents[1] / "agents" / "learning" / "hyperparams"


@pytest.fixture(autouse=True)
def _one_torch_thread():
    """Batch-1 LSTM steps on a shared machine: intra-op threads only cost (evaluate.main)."""
    torch = pytest.importorskip("torch")
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def _contrib():
    return pytest.importorskip("sb3_contrib", reason="needs the optional extra gear-env[recurrent]")


def _untrained_agent(tmp_path, env, **kwargs):
    """An untrained RecurrentPPO saved as a run directory, loaded as ``SB3Agent``."""
    sb3_contrib = _contrib()
    from agents.evaluate import SB3Agent

    model = sb3_contrib.RecurrentPPO("MlpLstmPolicy", env, seed=0, device="cpu", n_steps=16,
                                     batch_size=16, policy_kwargs={"lstm_hidden_size": 8,
                                                                   "net_arch": [8]}, **kwargs)
    model.save(tmp_path / "model.zip")
    (tmp_path / "config.yml").write_text(yaml.safe_dump({"algo": "ppo_lstm"}))
    return SB3Agent(tmp_path)


# ----------------------------------------------------------------------------- the extra


def test_without_the_extra_every_entry_point_names_it_in_one_sentence(monkeypatch, tmp_path, capsys):
    import agents.learning.training as tr
    from agents.benchmark import driver as benchmark
    from agents.benchmark import jobs

    monkeypatch.setattr(tr, "sb3_contrib_available", lambda: False)
    msg = r"`algo` 'ppo_lstm' \(RecurrentPPO\) needs the optional extra gear-env\[recurrent\]"
    with pytest.raises(ValueError, match=msg):
        tr.algo_class("ppo_lstm")
    with pytest.raises(ValueError, match=msg):
        tr.train("ppo_lstm", out=tmp_path / "t", timesteps=64, progress_bar=False)
    tr.check_algo_available("ppo")  # the others are unaffected
    assert tr.main(["--algo", "ppo_lstm", "--env-kwargs", "warmup_periods=20", "--out",
                    str(tmp_path / "cli"), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "gear-env[recurrent]" in err[0] and "pip install sb3-contrib" in err[0]
    assert not (tmp_path / "cli" / "model.zip").exists()
    # The benchmark fails before its first job (no job file, no run directory).
    task = jobs.Task("T", ENV_ID, {}, ENV_ID, {}, episodes=1, controllers=("no-control",))
    with pytest.raises(ValueError, match=msg):
        benchmark.run_benchmark(tmp_path / "b", tasks=[task], agents=["ppo_lstm"], seeds=1,
                                runs=tmp_path / "runs", workers=1)
    assert not (tmp_path / "b").exists() and not (tmp_path / "runs").exists()
    assert benchmark.main(["--out", str(tmp_path / "b"), "--tasks", "Fixed-test-small",
                           "--agents", "ppo_lstm", "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "gear-env[recurrent]" in err[0]


def test_the_default_benchmark_agents_leave_out_the_extra():
    from agents.benchmark.driver import build_parser
    from agents.envs import ALGOS, CORE_ALGOS

    assert "ppo_lstm" in ALGOS and "ppo_lstm" not in CORE_ALGOS
    assert "ppo_lstm" not in build_parser().parse_args(["--out", "x"]).agents.split(",")


def test_the_yml_has_ppo_entries_with_an_lstm_policy():
    from agents.learning.zoo import load_hyperparams, split_hyperparams

    ppo = yaml.safe_load((HYPERPARAMS / "ppo.yml").read_text())
    lstm = yaml.safe_load((HYPERPARAMS / "ppo_lstm.yml").read_text())
    assert list(lstm) == list(ppo)  # every env id, suite v1's included, in the same order
    for env_id, entry in lstm.items():
        assert entry["policy"] == "MlpLstmPolicy"
        assert entry["env_kwargs"] == ppo[env_id]["env_kwargs"]  # the in-env Lyapunov shaping
        assert float(entry["n_timesteps"]) == float(ppo[env_id]["n_timesteps"]) == 1e6
    kwargs, meta = split_hyperparams(load_hyperparams("ppo_lstm", "gear_env/Sensing-train-small-v1"), 1)
    assert meta["policy"] == "MlpLstmPolicy" and kwargs["policy_kwargs"]["lstm_hidden_size"] == 64


# ----------------------------------------------------------------------------- train, load, predict


def test_train_py_trains_saves_and_sb3agent_carries_the_lstm_state(tmp_path):
    sb3_contrib = _contrib()
    from agents.evaluate import SB3Agent
    from agents.learning.training import main

    out = tmp_path / "run"
    assert main(["--algo", "ppo_lstm", "--env-kwargs", "warmup_periods=20", "steps_per_period=32",
                 "--timesteps", "128", "--n-envs", "2", "--out", str(out), "--no-progress",
                 "--no-tensorboard", "--hyperparams", "n_steps=32", "batch_size=32", "n_epochs=1",
                 f"policy_kwargs={TINY_LSTM}", "eval_freq=64", "eval_episodes=2"]) == 0
    cfg = yaml.safe_load((out / "config.yml").read_text())
    assert cfg["algo"] == "ppo_lstm" and cfg["num_timesteps"] == 128
    assert cfg["hyperparams"]["policy"] == "MlpLstmPolicy" and "sb3_contrib" in cfg["versions"]
    agent = SB3Agent(out)
    assert isinstance(agent.model, sb3_contrib.RecurrentPPO) and agent.recurrent
    assert agent.name == "sb3:ppo_lstm" and agent.obs_norm is not None
    # EvalCallback ran the recurrent policy (SB3's evaluate_policy passes the state).
    assert SB3Agent(out / "best" / "best_model.zip").recurrent
    assert (out / "eval" / "evaluations.npz").is_file()

    obs = np.random.default_rng(0).normal(size=(6, 19)).astype(np.float32)
    carried = [agent.predict(o)[0] for o in obs]
    # The same as SB3's own protocol, the state passed by hand (normalised as SB3Agent does).
    state, start, by_hand = None, np.ones(1, dtype=bool), []
    for o in obs:
        a, state = agent.model.predict(agent.obs_norm.normalize_obs(o), state=state,
                                       episode_start=start, deterministic=True)
        start = np.zeros(1, dtype=bool)
        by_hand.append(a)
    np.testing.assert_array_equal(np.array(carried), np.array(by_hand))
    # The memory matters: the same observation again does not give the same action ...
    again = agent.predict(obs[0])[0]
    assert not np.array_equal(again, carried[0])
    # ... and reset (the judge's, before each episode) starts it from zeros again.
    agent.reset(seed=1)
    np.testing.assert_array_equal(agent.predict(obs[0])[0], carried[0])
    # Passing a state is SB3's protocol: used and returned, the carried one left alone.
    kept = agent.lstm_state
    a, s = agent.predict(obs[0], state=None, episode_start=np.ones(1, dtype=bool))
    np.testing.assert_array_equal(a, carried[0])
    assert agent.lstm_state is kept and s is not kept
    # A batch carries one state per row.
    agent.reset()
    act, st = agent.predict(obs[:3])
    assert act.shape == (3, 1) and np.all(np.abs(act) <= 1.0) and st[0].shape == (1, 3, 8)


# ----------------------------------------------------------------------------- the judge's twin


def _rollout(agent, env, seed):
    """The episode's actions without the judge: SB3's protocol, the state passed by hand."""
    obs, _ = env.reset(seed=seed)
    state, start, actions = None, np.ones(1, dtype=bool), []
    while True:
        a, state = agent.predict(obs, state=state, episode_start=start)
        start = np.zeros(1, dtype=bool)
        actions.append(np.asarray(a, dtype=np.float64).reshape(-1))
        obs, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            return np.array(actions)


def test_the_twin_has_its_own_lstm_state(tmp_path, monkeypatch):
    from agents.evaluate import SB3Agent
    from agents.evaluation.judge import ClosedLoopTwin, _predict_pair, run_episode

    env = gym.make(ENV_ID, **FAST_ENV, max_episode_steps=12)
    agent = _untrained_agent(tmp_path, env)
    # The main episode under the judge is the episode alone: the twin's steps do not
    # advance its memory (two episodes in a row: reset restarts it).
    for seed in (3, 4):
        ep = run_episode(agent, env, seed)
        np.testing.assert_array_equal(ep.actions, _rollout(agent, env, seed))
        assert np.isfinite(ep.closed_loop_lyapunov)

    def twin_actions():
        """Main and twin actions of a twin displaced by 0: the same closed loop twice."""
        obs, _ = env.reset(seed=5)
        agent.reset(5)
        twin = ClosedLoopTwin(env, agent, d0=0.0)
        pairs = []
        for _ in range(8):
            a, b = _predict_pair(agent, twin.agent, obs, twin.obs, True)
            pairs.append((a, b))
            if not np.array_equal(a, b):
                break  # the twin separates, and d0 = 0 cannot renormalise it
            obs, *_ = env.step(a)
            twin.step(b, env.unwrapped.get_state(), 1.0)
            np.testing.assert_array_equal(twin.obs, obs)
        return twin, pairs

    twin, pairs = twin_actions()
    assert twin.agent is not agent and twin.agent.model is agent.model  # shared network
    assert len(pairs) == 8
    for a, b in pairs:
        np.testing.assert_array_equal(a, b)
    assert not np.array_equal(pairs[0][0], pairs[1][0])  # the actions do change
    # The control: a twin sharing the agent (as a feed-forward policy's does) reads the
    # state the main step just wrote, and its first action already differs.
    monkeypatch.setattr(SB3Agent, "for_twin", lambda self, env: self)
    _, shared = twin_actions()
    assert len(shared) == 1 and not np.array_equal(*shared[0])


def test_a_sampled_recurrent_policy_twin_draws_the_same_noise(tmp_path):
    # As tests/test_agents_evaluate.py's PPO test: with its own LSTM state and the shared
    # torch draws, the twin's separation stays the small closed-loop one.
    from agents.evaluate import evaluate

    env = gym.make(ENV_ID, warmup_periods=30, max_episode_steps=30)
    agent = _untrained_agent(tmp_path, env)
    ep = evaluate(agent, env=env, episodes=1, seed=3, deterministic=False).per_episode[0]
    assert abs(ep.closed_loop_lyapunov) < 0.05
    assert np.std(ep.actions) > 0.05  # the policy really was sampled


# ----------------------------------------------------------------------------- the benchmark


def test_a_benchmark_job_trains_checkpoints_and_scores_ppo_lstm(tmp_path, monkeypatch):
    _contrib()
    from agents.benchmark import driver as benchmark
    from agents.benchmark import jobs
    from agents.benchmark.curves import checkpoints
    from agents.evaluate import SB3Agent
    from gear_env import suite

    # The yml entry (128 envs x 32 steps = 4096 per rollout), a curve mark at one rollout.
    monkeypatch.setattr(jobs, "CURVE_FIRST", 4096)
    split = suite.get("gear_env/Sensing-test-small-v1")
    task = jobs.Task("Sensing-small", "gear_env/Sensing-train-small-v1", {}, split.id, {},
                     eval_seed=split.eval_seed, episodes=1, normalize=jobs.suite_score(split.id),
                     controllers=("no-control",))
    res = benchmark.run_benchmark(tmp_path / "out", tasks=[task], agents=["ppo_lstm"], seeds=1,
                                  budgets={"ppo_lstm": 8192}, runs=tmp_path / "runs", workers=1,
                                  reps=100)
    run = tmp_path / "runs" / "Sensing-small" / "ppo_lstm" / "seed0"
    assert [s for s, _ in checkpoints(run)] == [4096]
    ckpt = SB3Agent(checkpoints(run)[0][1])  # the curve checkpoint, with its own statistics
    assert ckpt.recurrent and ckpt.obs_norm is not None and ckpt.model.num_timesteps == 4096
    (job,) = [j for j in res["jobs"] if j["agent"] == "ppo_lstm"]
    assert job["train"]["steps"] == 8192 and 0.0 <= job["metrics"]["regular_fraction"] <= 1.0
    (curve,) = res["curves"]["runs"]
    assert [p["steps"] for p in curve["points"]] == [4096, 8192]
    assert res["curves"]["aggregate"]["ppo_lstm"]["budgets"] == [4096, 8192]
    assert "ppo_lstm" in res["aggregate"]
    assert "ppo_lstm" in (tmp_path / "out" / "RESULTS.md").read_text()
