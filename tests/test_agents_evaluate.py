"""agents.evaluate: JSON schema, determinism, the Lyapunov protocol, the plot, CLI errors."""

from __future__ import annotations

import json
import math

import gymnasium as gym
import numpy as np
import pytest

import gear_env  # noqa: F401
from agents.controllers import EnvInfo, make_controller
from agents.evaluate import JSON_KEYS, evaluate, main

ENV_ID = "gear_env/HelicalGear-v0"


def _cli(capsys, *args):
    code = main(list(args) + ["--no-progress"])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_json_last_line_schema(capsys):
    code, out, _ = _cli(capsys, "--agent", "no-control", "--episodes", "2", "--seed", "7",
                        "--env-kwargs", "warmup_periods=20", "--json")
    assert code == 0
    summary = json.loads(out.strip().splitlines()[-1])
    for key in JSON_KEYS:
        assert key in summary, key
    for key in ("mean_return", "std_return", "regular_fraction", "mean_effort",
                "mean_dispersion", "mean_lyapunov"):
        assert isinstance(summary[key], float) and math.isfinite(summary[key]), key
    assert summary["episodes"] == 2 and summary["seed"] == 7
    assert 0.0 <= summary["regular_fraction"] <= 1.0
    assert summary["mean_effort"] == 0.0  # no control costs nothing
    assert len(summary["lyapunov"]) == 2


def test_evaluation_is_deterministic_and_lyapunov_matches_the_analysis():
    from gear_env.analysis.lyapunov import finite_time_lyapunov

    env = gym.make(ENV_ID, control="both", warmup_periods=30, max_episode_steps=40)
    info = EnvInfo.from_env(env)
    agent = make_controller("random", info, seed=1)
    a = evaluate(agent, env=env, episodes=2, seed=11)
    b = evaluate(agent, env=env, episodes=2, seed=11)
    assert a.to_dict() == b.to_dict()
    ep = a.per_episode[0]
    assert ep.omegas.shape == (40,) and ep.delta_xi.shape == (40,) and ep.length == 40
    # The twin trajectory sees the recorded Ω_k and Δξ_k: recompute it independently.
    lam = finite_time_lyapunov(ep.x0, ep.omegas, params=info.params, steps_per_period=128,
                               delta_xi=ep.delta_xi)
    assert ep.lyapunov == lam
    # The recorded frequencies are the env's: ω0 (1 + 0.05 a) + Δω.
    np.testing.assert_allclose(ep.omegas, ep.omega0 * (1 + 0.05 * np.clip(ep.actions[:, 0], -1, 1))
                               + ep.delta_omega, rtol=0, atol=1e-12)
    c = evaluate(agent, env=env, episodes=2, seed=12)
    assert c.per_episode[0].ret != a.per_episode[0].ret


def test_plot_writes_a_png(tmp_path, capsys):
    out = tmp_path / "fig.png"
    code, stdout, _ = _cli(capsys, "--agent", "constant:-0.4", "--episodes", "1",
                           "--env-kwargs", "warmup_periods=20", "--plot", str(out))
    assert code == 0 and out.is_file() and out.stat().st_size > 10_000
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--agent", "pid"], "--agent"),
        (["--agent", "sb3:/nonexistent/run"], "sb3:DIR"),
        (["--agent", "no-control", "--env", "CartPole-v9"], "--env"),
        (["--agent", "no-control", "--env-kwargs", "omega=1.2"], "omega"),
        (["--agent", "no-control", "--env-kwargs", "variance=-1"], "variance"),
        (["--agent", "no-control", "--episodes", "0"], "--episodes"),
        (["--agent", "max-damping"], "max-damping"),
        (["--agent", "delayed-feedback", "--delay", "8"], "delay"),
        (["--agent", "constant:abc"], "constant"),
    ],
)
def test_cli_bad_input_is_one_line_and_exit_2(args, needle, capsys):
    code, out, err = _cli(capsys, *args)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], err
    assert out == ""
