"""SB3 training: smoke runs of every algorithm, determinism, resume, train.py errors."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from agents.learning.training import train
from agents.learning.zoo import load_hyperparams, split_hyperparams

ROOT = Path(__file__).resolve().parents[1]
# Tiny networks and rollouts so that each smoke run takes a few seconds.
TINY = {
    "ppo": {"policy_kwargs": "dict(net_arch=[8])", "n_steps": 32, "batch_size": 32, "n_epochs": 1},
    "a2c": {"policy_kwargs": "dict(net_arch=[8])", "n_steps": 8},
    "sac": {"policy_kwargs": "dict(net_arch=[8])", "learning_starts": 64, "batch_size": 32,
            "buffer_size": 1000},
    "td3": {"policy_kwargs": "dict(net_arch=[8])", "learning_starts": 64, "batch_size": 32,
            "buffer_size": 1000},
    "ppo_lstm": {"policy_kwargs": "dict(lstm_hidden_size=8, net_arch=[8])", "n_steps": 32,
                 "batch_size": 32, "n_epochs": 1},
}
FAST_ENV = {"warmup_periods": 20, "steps_per_period": 32}
# The yml entries' training reward: the env's own Lyapunov shaping.
SHAPING = {"reward": "lyapunov", "lyapunov_weight": 4.0, "effort_weight": 0.3}


def _tiny_train(algo, out, **kw):
    kw.setdefault("timesteps", 256)
    kw.setdefault("hyperparams", TINY[algo])
    return train(algo, out=out, n_envs=2, env_kwargs=FAST_ENV,
                 progress_bar=False, tensorboard=False, eval_freq=10**9, **kw)


@pytest.mark.parametrize("algo", ["ppo", "a2c", "sac", "td3", "ppo_lstm"])
def test_smoke_train_every_algorithm(algo, tmp_path):
    if algo == "ppo_lstm":
        pytest.importorskip("sb3_contrib", reason="needs the optional extra gear-env[recurrent]")
    res = _tiny_train(algo, tmp_path / algo)
    assert res.num_timesteps >= 256
    assert res.model_path.is_file() and res.config_path.is_file()
    assert res.vecnormalize_path is not None and res.vecnormalize_path.is_file()
    cfg = yaml.safe_load(res.config_path.read_text())
    assert cfg["algo"] == algo and cfg["env_kwargs"] == {**SHAPING, **FAST_ENV} and cfg["n_envs"] == 2
    assert cfg["hyperparams"]["policy_kwargs"] == TINY[algo]["policy_kwargs"]
    from agents.evaluate import SB3Agent

    agent = SB3Agent(res.out)
    obs = np.zeros((3, 19), dtype=np.float32)
    act, _ = agent.predict(obs)
    assert act.shape == (3, 1) and np.all(np.abs(act) <= 1.0)


def test_ppo_same_seed_gives_identical_parameters(tmp_path):
    import torch
    from stable_baselines3 import PPO

    a = _tiny_train("ppo", tmp_path / "a", seed=3)
    b = _tiny_train("ppo", tmp_path / "b", seed=3)
    c = _tiny_train("ppo", tmp_path / "c", seed=4)
    pa = PPO.load(a.model_path).policy.state_dict()
    pb = PPO.load(b.model_path).policy.state_dict()
    pc = PPO.load(c.model_path).policy.state_dict()
    assert pa.keys() == pb.keys()
    for k in pa:
        assert torch.equal(pa[k], pb[k]), k
    assert any(not torch.equal(pa[k], pc[k]) for k in pa)  # the seed matters


def test_resume_continues_from_the_newest_checkpoint(tmp_path):
    from stable_baselines3 import PPO

    out = tmp_path / "run"
    first = _tiny_train("ppo", out, timesteps=128, save_freq=64)
    ckpts = sorted((out / "checkpoints").glob("model_*_steps.zip"))
    assert [p.name for p in ckpts] == ["model_128_steps.zip", "model_64_steps.zip"]
    assert (out / "checkpoints" / "model_vecnormalize_128_steps.pkl").is_file()
    second = _tiny_train("ppo", out, timesteps=256, save_freq=64, resume=True)
    assert second.resumed_from == out / "checkpoints" / "model_128_steps.zip"
    assert first.num_timesteps == 128 and second.num_timesteps == 256
    assert PPO.load(second.model_path).num_timesteps == 256
    cfg = yaml.safe_load(second.config_path.read_text())
    assert cfg["resumed_from"].endswith("model_128_steps.zip")


def test_sbx_backend_without_the_extra_falls_back_to_sb3_naming_the_extra(monkeypatch, tmp_path):
    import agents.learning.training as tr

    monkeypatch.setattr(tr, "sbx_available", lambda: False)
    with pytest.raises(ValueError, match=r"gear-env\[sbx\]"):
        tr.algo_class("sac", "sbx")
    with pytest.warns(UserWarning, match=r"gear-env\[sbx\]"):
        res = _tiny_train("sac", tmp_path / "sac", hyperparams={**TINY["sac"], "backend": "sbx"})
    cfg = yaml.safe_load(res.config_path.read_text())
    assert cfg["hyperparams"]["backend"] == "sb3" and "sbx" not in cfg["versions"]


def test_sac_on_sbx_trains_and_loads_for_evaluation(tmp_path):
    pytest.importorskip("sbx", reason="needs the optional extra gear-env[sbx]")
    from agents.evaluate import SB3Agent

    res = _tiny_train("sac", tmp_path / "sbx", hyperparams={**TINY["sac"], "backend": "sbx"})
    cfg = yaml.safe_load(res.config_path.read_text())
    assert cfg["hyperparams"]["backend"] == "sbx" and "jax" in cfg["versions"]
    agent = SB3Agent(res.out)
    assert type(agent.model).__module__.startswith("sbx")
    act, _ = agent.predict(np.zeros((2, 19), dtype=np.float32))
    assert act.shape == (2, 1) and np.all(np.abs(act) <= 1.0)


def test_resume_without_checkpoint_is_an_error(tmp_path):
    with pytest.raises(ValueError, match="`resume` needs a checkpoint"):
        _tiny_train("ppo", tmp_path / "none", resume=True)


def test_zoo_entries_parse_and_hold_a_budget():
    for algo in ("ppo", "sac", "td3", "a2c", "ppo_lstm"):
        raw = load_hyperparams(algo)
        assert int(float(raw["n_timesteps"])) >= 10_000
        kwargs, meta = split_hyperparams(raw, n_actions=1)
        assert meta["normalize"] is not None
        assert "n_timesteps" not in kwargs and "vec_env_wrapper" not in kwargs
        # The Lyapunov shaping inside the env (pinned equal to agents.learning.rewards.LyapunovReward
        # with these weights by tests/test_agents_rewards.py), not a Python wrapper.
        assert meta["vec_env_wrapper"] == []
        assert meta["env_kwargs"] == {"reward": "lyapunov", "lyapunov_weight": 4.0, "effort_weight": 0.3}
    # The suite's standard budgets (issue 17): PPO >= 1M env-steps, SAC >= 200k.
    assert int(float(load_hyperparams("ppo")["n_timesteps"])) >= 1_000_000
    assert int(float(load_hyperparams("ppo_lstm")["n_timesteps"])) >= 1_000_000
    assert int(float(load_hyperparams("sac")["n_timesteps"])) >= 200_000
    wrapped = {"vec_env_wrapper": [{"agents.learning.rewards.LyapunovReward": {"lyapunov_weight": 4.0}}]}
    _, meta = split_hyperparams({"n_timesteps": 10, **wrapped}, 1)
    assert [cls.__name__ for cls, _ in meta["vec_env_wrapper"]] == ["LyapunovReward"]
    kwargs, _ = split_hyperparams({"n_timesteps": 10, "learning_rate": "lin_1e-3"}, 1)
    assert kwargs["learning_rate"](0.5) == pytest.approx(5e-4)


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--algo", "dqn"], "--algo"),
        (["--algo", "ppo", "--env", "Nope-v9"], "--env"),
        (["--algo", "ppo", "--env-kwargs", "omgea0=1.2"], "omgea0"),
        (["--algo", "ppo", "--env-kwargs", "omega0=-1"], "omega0"),
        (["--algo", "ppo", "--env-kwargs", "control=speed"], "control"),
        (["--algo", "ppo", "--env-kwargs", "omega0"], "KEY=VALUE"),
        (["--algo", "ppo", "--timesteps", "0"], "--timesteps"),
        (["--algo", "ppo", "--hyperparams", "n_envs=0"], "n_envs"),
    ],
)
def test_train_cli_bad_input_is_one_line_and_exit_2(args, needle, tmp_path, capsys):
    from agents.learning.training import main

    code = main([*args, "--out", str(tmp_path / "x"), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], err


def test_train_py_shim_exits_2_with_one_line(tmp_path):
    proc = subprocess.run([sys.executable, "train.py", "--algo", "ppo", "--env-kwargs",
                           "variance=-1", "--out", str(tmp_path)], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "variance" in lines[0] and "Traceback" not in proc.stderr


@pytest.mark.slow
def test_ppo_default_budget_reaches_the_targets(tmp_path):
    """The issue's targets at ω0 = 1.2, variance = 0.00522, frequency control, 10 seeds."""
    from agents.envs import make_env
    from agents.evaluate import evaluate, parse_agent

    res = train("ppo", out=tmp_path / "ppo", progress_bar=False)
    assert res.train_seconds <= 600
    env = make_env("gear_env/HelicalGear-v0")
    ppo = evaluate(parse_agent(f"sb3:{res.out}", env), env=env, episodes=10)
    free = evaluate(parse_agent("no-control", env), env=env, episodes=10)
    static = evaluate(parse_agent("static-detuning", env), env=env, episodes=10)
    assert ppo.regular_fraction >= 0.8
    assert free.regular_fraction <= 0.2
    assert ppo.mean_effort < static.mean_effort


def test_evaluate_cli_scores_a_trained_model_on_its_own_control_mode(tmp_path, capsys):
    import json

    from agents.evaluate import main

    res = train("ppo", out=tmp_path / "damp", n_envs=2, timesteps=64, progress_bar=False,
                tensorboard=False, eval_freq=10**9,
                env_kwargs={**FAST_ENV, "control": "damping"}, hyperparams=TINY["ppo"])
    # No --env-kwargs: the model's control mode (and steps per period) come from config.yml.
    code = main(["--agent", f"sb3:{res.out}", "--episodes", "1", "--json", "--no-progress",
                 "--env-kwargs", "warmup_periods=10"])
    out = capsys.readouterr().out
    assert code == 0
    summary = json.loads(out.strip().splitlines()[-1])
    assert summary["agent"]["name"] == "sb3:ppo" and summary["episodes"] == 1
    assert 0.0 <= summary["mean_effort"] <= 1.0


def test_small_ppo_learns_to_regularise_the_noise_free_chaotic_window(tmp_path):
    """Learning, in the default run: the shipped PPO entry (256 envs, 16-step rollouts,
    4 epochs of 1024) at 102,400 steps on ω0 ∈ [1.19, 1.23] without noise (the chaotic
    window, where no-control is irregular), 3 training seeds, makes the closed loop
    regular on held-out seeds, which ω0 is drawn from. The assertion is on the median.

    Measured (10 episodes each, NUMBA_NUM_THREADS=1): seeds 0, 1, 2 → 1.0, 0.8, 0.8
    closed-loop regular (median 0.8; at 200,704 steps 0.9, 0.9, 1.0); no-control 0.0.
    Margin: the median is 0.2 (two episodes) above the 0.6 bound, and every seed is;
    the old single-seed test (24,576 steps) once measured 0.4.
    """
    from agents.envs import make_env
    from agents.evaluate import evaluate, parse_agent

    kw = {"variance": 0.0, "omega0": (1.19, 1.23)}
    env = make_env("gear_env/HelicalGear-v0", kw)
    fractions, efforts = [], []
    for seed in (0, 1, 2):
        res = train("ppo", out=tmp_path / f"ppo{seed}", env_kwargs=kw, timesteps=102_400, seed=seed,
                    progress_bar=False, tensorboard=False, eval_freq=10**9, save_freq=10**9)
        ppo = evaluate(parse_agent(f"sb3:{res.out}", env), env=env, episodes=10)
        fractions.append(ppo.regular_fraction)
        efforts.append(ppo.mean_effort)
    free = evaluate(parse_agent("no-control", env), env=env, episodes=10)
    median = float(np.median(fractions))
    assert free.regular_fraction <= 0.2
    assert median >= 0.6 and median >= free.regular_fraction + 0.5, fractions
    assert min(efforts) > 0.0  # it regularises by acting, not by an accident of the seeds
