"""SB3 training: smoke runs of every algorithm, determinism, resume, train.py errors."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from agents.training import load_hyperparams, split_hyperparams, train

ROOT = Path(__file__).resolve().parents[1]
# Tiny networks and rollouts so that each smoke run takes a few seconds.
TINY = {
    "ppo": {"policy_kwargs": "dict(net_arch=[8])", "n_steps": 32, "batch_size": 32, "n_epochs": 1},
    "a2c": {"policy_kwargs": "dict(net_arch=[8])", "n_steps": 8},
    "sac": {"policy_kwargs": "dict(net_arch=[8])", "learning_starts": 64, "batch_size": 32,
            "buffer_size": 1000},
    "td3": {"policy_kwargs": "dict(net_arch=[8])", "learning_starts": 64, "batch_size": 32,
            "buffer_size": 1000},
}
FAST_ENV = {"warmup_periods": 20, "steps_per_period": 32}


def _tiny_train(algo, out, **kw):
    kw.setdefault("timesteps", 256)
    return train(algo, out=out, n_envs=2, env_kwargs=FAST_ENV, hyperparams=TINY[algo],
                 progress_bar=False, tensorboard=False, eval_freq=10**9, **kw)


@pytest.mark.parametrize("algo", ["ppo", "a2c", "sac", "td3"])
def test_smoke_train_every_algorithm(algo, tmp_path):
    res = _tiny_train(algo, tmp_path / algo)
    assert res.num_timesteps >= 256
    assert res.model_path.is_file() and res.config_path.is_file()
    assert res.vecnormalize_path is not None and res.vecnormalize_path.is_file()
    cfg = yaml.safe_load(res.config_path.read_text())
    assert cfg["algo"] == algo and cfg["env_kwargs"] == FAST_ENV and cfg["n_envs"] == 2
    assert cfg["hyperparams"]["policy_kwargs"] == "dict(net_arch=[8])"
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


def test_resume_without_checkpoint_is_an_error(tmp_path):
    with pytest.raises(ValueError, match="`resume` needs a checkpoint"):
        _tiny_train("ppo", tmp_path / "none", resume=True)


def test_zoo_entries_parse_and_hold_a_budget():
    for algo in ("ppo", "sac", "td3", "a2c"):
        raw = load_hyperparams(algo)
        assert int(float(raw["n_timesteps"])) >= 10_000
        kwargs, meta = split_hyperparams(raw, n_actions=1)
        assert meta["normalize"] is not None
        assert "n_timesteps" not in kwargs and "vec_env_wrapper" not in kwargs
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
    from agents.training import main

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
    from agents.evaluate import evaluate

    res = train("ppo", out=tmp_path / "ppo", progress_bar=False)
    assert res.train_seconds <= 600
    ppo = evaluate(f"sb3:{res.out}", episodes=10)
    free = evaluate("no-control", episodes=10)
    static = evaluate("static-detuning", episodes=10)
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
    """Learning, in the default run (~20 s of CPU): PPO at 24,576 steps on ω0 ∈ [1.19, 1.23]
    without noise (the chaotic window, where no-control is irregular) makes the closed
    loop regular on held-out seeds, which ω0 is drawn from.

    Measured once: PPO 0.9 closed-loop regular against no-control 0.0 (10 episodes).
    """
    from agents.evaluate import evaluate

    kw = {"variance": 0.0, "omega0": (1.19, 1.23)}
    res = train("ppo", out=tmp_path / "ppo", env_kwargs=kw, timesteps=24_576, seed=0,
                hyperparams={"learning_rate": 1e-3, "n_steps": 64}, progress_bar=False,
                tensorboard=False, eval_freq=10**9)
    ppo = evaluate(f"sb3:{res.out}", env_kwargs=kw, episodes=10)
    free = evaluate("no-control", env_kwargs=kw, episodes=10)
    assert free.regular_fraction <= 0.2
    assert ppo.regular_fraction >= 0.6 and ppo.regular_fraction >= free.regular_fraction + 0.5
    assert ppo.mean_effort > 0.0  # it regularises by acting, not by an accident of the seeds
