"""agents.evaluate: JSON schema, determinism, the Lyapunov protocol, the plot, CLI errors."""

from __future__ import annotations

import dataclasses
import json
import math

import gymnasium as gym
import numpy as np
import pytest

import gear_env  # noqa: F401
from agents.controllers import EnvInfo, make_controller
from agents.evaluate import JSON_KEYS, evaluate, main
from gear_env import dynamics as dyn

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
                "mean_dispersion", "mean_lyapunov", "open_loop_regular_fraction",
                "mean_open_loop_lyapunov", "mean_dte_rms", "mean_contact_loss",
                "mean_backside_impacts", "mean_peak_mesh_force"):
        assert isinstance(summary[key], float) and math.isfinite(summary[key]), key
    assert summary["episodes"] == 2 and summary["seed"] == 7
    assert 0.0 <= summary["regular_fraction"] <= 1.0
    assert summary["mean_effort"] == 0.0  # no control costs nothing
    assert len(summary["lyapunov"]) == 2


def test_a_non_finite_score_is_null_in_strict_json():
    # A diverged evaluation must still print valid JSON: every non-finite float is null.
    res = evaluate(lambda obs: np.zeros(1, dtype=np.float32), env_id=ENV_ID,
                   env_kwargs={"warmup_periods": 20}, episodes=1, seed=3)
    nan = float("nan")
    bad = dataclasses.replace(res, mean_return=nan, std_return=math.inf, mean_effort=nan,
                              mean_dispersion=-math.inf,
                              mean_kpis={k: nan for k in res.mean_kpis},
                              mean_engineering={k: nan for k in res.mean_engineering})
    summary = json.loads(json.dumps(bad.to_dict(), allow_nan=False))
    assert summary["mean_return"] is summary["std_return"] is summary["mean_dispersion"] is None
    assert summary["mean_effort"] is None and summary["mean_dte_rms"] is None
    assert all(x is None for x in summary["engineering"].values())
    assert summary["regular_fraction"] == res.regular_fraction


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
    # The open-loop twin sees the recorded Ω_k and Δξ_k: recompute it independently.
    lam = finite_time_lyapunov(ep.x0, ep.omegas, params=info.params, steps_per_period=128,
                               delta_xi=ep.delta_xi)
    assert ep.open_loop_lyapunov == lam
    # The random controller ignores the observation: the closed loop is the open loop
    # (up to the closed loop's larger d0 = 1e-5 in a piecewise-linear model).
    assert ep.closed_loop_lyapunov == pytest.approx(lam, rel=1e-3)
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


def _direct_closed_loop_exponent(env, agent, seed, steps, d0):
    """Truth: two closed loops from states d0 apart, never renormalised (short horizon)."""
    import copy

    obs, _ = env.reset(seed=seed)
    twin = copy.deepcopy(env)
    s = twin.unwrapped.get_state()
    s.x[0] += d0 / math.sqrt(14)
    twin.unwrapped.set_state(s)
    obs2, agent2, tau = s.obs[0].copy(), copy.deepcopy(agent), 0.0
    for _ in range(steps):
        a, _ = agent.predict(obs)
        b, _ = agent2.predict(obs2)
        obs, _, _, _, info = env.step(a)
        obs2, *_ = twin.step(b)
        tau += float(np.sum(2 * np.pi / info["mesh_frequencies"]))
    d = np.linalg.norm(twin.unwrapped.state - env.unwrapped.state)
    return math.log(d / d0) / tau


@pytest.mark.parametrize("env_id", [ENV_ID, "gear_env/Plant-test-v0"])
def test_closed_loop_equals_open_loop_for_a_constant_action(env_id):
    # Also under plant= draws: the open-loop replay must integrate the episode's model.
    env = gym.make(env_id, warmup_periods=50, max_episode_steps=120)
    agent = make_controller("constant", EnvInfo.from_env(env), action=[-0.35])
    res = evaluate(agent, env=env, episodes=3, seed=1000)
    # rel 1e-5 at the (regular) default point. In the strongly chaotic plant episodes
    # (λ ≈ 0.05) the closed loop's separation d0 = 1e-5 (float32 observations) and the
    # open loop's 1e-8 feel the backlash kink differently: measured 2e-3 and 7e-9 on the
    # two episodes of seed 1000; a replay on the nominal model instead of the episode's
    # drawn one differed by O(1) (regular 0.84 open loop against 0.0 closed).
    rel = 1e-5 if env_id == ENV_ID else 5e-3
    for ep in res.per_episode:
        assert ep.closed_loop_lyapunov == pytest.approx(ep.open_loop_lyapunov, rel=rel)
    assert res.regular_fraction == res.open_loop_regular_fraction


def test_closed_loop_exponent_of_a_feedback_law_is_the_true_one():
    # Delayed feedback K = 6, p = 1 at the default chaotic point: the action follows the
    # observation, so replaying it open loop (finite_time_lyapunov) measures another
    # system. The truth is the direct growth of a d0 displacement between two closed
    # loops over 30 steps (measured: closed 0.00431, direct 0.00431, open 0.00573).
    env = gym.make(ENV_ID, max_episode_steps=30)
    agent = make_controller("delayed-feedback", EnvInfo.from_env(env), gain=6.0, delay=1)
    ep = evaluate(agent, env=env, episodes=1, seed=5).per_episode[0]
    truth = _direct_closed_loop_exponent(env, agent, 5, 30, 1e-5)
    assert ep.closed_loop_lyapunov == pytest.approx(truth, abs=2e-5)
    assert abs(ep.open_loop_lyapunov - truth) > 5e-4


def test_kpis_of_free_flight_and_static_contact():
    from gear_env.envs import HelicalGearEnv

    # Free flight: no load, no excitation, teeth apart at the zero state -> it stays there.
    env = HelicalGearEnv(variance=0.0, mu=0.0, warmup_periods=1)
    env.reset(seed=0)
    s = env.get_state()
    s.coef[:, dyn.C_FAT] = 0.0
    s.coef[:, dyn.C_FM] = 0.0
    s.x[:] = 0.0
    env.set_state(s)
    env.record_kpis = True
    for _ in range(5):
        env.step(np.zeros(1))
    k = env.kpis()
    assert k == {"dte_rms": 0.0, "contact_loss": 1.0, "backside_impacts": 0.0,
                 "peak_mesh_force": 0.0}
    # Static deflection: the static load f_m alone, settled -> always in contact, F = f_m.
    env = HelicalGearEnv(variance=0.0, mu=0.0, warmup_periods=1)
    env.reset(seed=0)
    s = env.get_state()
    s.coef[:, dyn.C_FAT] = 0.0
    env.set_state(s)
    for _ in range(1500):  # let the damped transient die out (ξ ~ 0.02 - 0.1)
        env.step(np.zeros(1))
    env.record_kpis = True
    for _ in range(5):
        env.step(np.zeros(1))
    k = env.kpis()
    c = env.params.pack()
    assert k["contact_loss"] == 0.0 and k["backside_impacts"] == 0.0
    assert k["dte_rms"] < 1e-9
    assert k["peak_mesh_force"] == pytest.approx(c[dyn.C_FM], rel=1e-6)


def test_kpis_equal_those_of_the_kernel_time_history():
    from gear_env.envs import HelicalGearEnv

    env = HelicalGearEnv(warmup_periods=50)
    env.reset(seed=1)
    x0 = env.state
    env.record_kpis = True
    om = []
    for a in np.linspace(-1, 1, 12):
        _, _, _, _, info = env.step(np.array([a]))
        om.append(info["mesh_frequencies"][0])
    k = env.kpis()
    tau, xs = dyn.time_history(x0, np.array(om), params=env.params, steps_per_period=128)
    np.testing.assert_array_equal(xs[-1], env.state)
    h = np.diff(tau)
    x13, x14 = xs[1:, dyn.X13], xs[1:, dyn.X14]
    b = env.params.b
    assert k["contact_loss"] == pytest.approx(np.sum(h * (np.abs(x13) <= b)) / tau[-1])
    assert k["backside_impacts"] == pytest.approx(np.sum(h * (x13 < -b)) / tau[-1])
    mean = np.sum(h * x13) / tau[-1]
    assert k["dte_rms"] == pytest.approx(np.sqrt(np.sum(h * (x13 - mean) ** 2) / tau[-1]),
                                         rel=1e-9)
    f = np.where(x13 > b, x13 - b, np.where(x13 < -b, x13 + b, 0.0))
    c = env.params.pack()
    force = c[dyn.C_K1 + 6] * f + 2 * c[dyn.C_XI1 + 6] * x14  # κ = 1: "constant" stiffness
    assert k["peak_mesh_force"] == pytest.approx(np.max(np.abs(force)), rel=1e-12)
    assert 0.0 < k["contact_loss"] < 1.0


def test_stochastic_policy_twin_draws_the_same_action_noise(tmp_path):
    # An (untrained) SB3 PPO sampled stochastically: if the twin drew its own action
    # noise the separation would jump to the action noise (~0.1) every step, λ ~ 1 per
    # unit τ. With the shared draws it stays the small closed-loop exponent.
    import yaml
    from stable_baselines3 import PPO

    from agents.evaluate import SB3Agent

    env = gym.make(ENV_ID, warmup_periods=30, max_episode_steps=30)
    PPO("MlpPolicy", env, seed=0, device="cpu").save(tmp_path / "model.zip")
    (tmp_path / "config.yml").write_text(yaml.safe_dump({"algo": "ppo"}))
    agent = SB3Agent(tmp_path)
    ep = evaluate(agent, env=env, episodes=1, seed=3, deterministic=False).per_episode[0]
    assert abs(ep.closed_loop_lyapunov) < 0.05
    assert np.std(ep.actions) > 0.05  # the policy really was sampled


def test_a_plain_callable_scores_exactly_as_the_equivalent_controller():
    # Pyragas delayed feedback written as a function of the observation alone (what a
    # network from CleanRL or TorchRL wrapped in a function is): the same law as the
    # delayed-feedback controller, so the same closed loop, twin and exponents, bit for bit.
    from agents.evaluation.scores import CallablePolicy
    from agents.evaluation.scores import evaluate as score

    env = gym.make(ENV_ID, omega0=1.2, variance=0.00522, warmup_periods=30, max_episode_steps=40)
    info = EnvInfo.from_env(env)
    assert info.action_dim == 1 and info.freq_index == 0
    gain, delay = 0.5, 2

    def pyragas(obs):  # in float64, as the controller computes
        x13 = np.asarray(obs, dtype=np.float64)[list(info.x13_slice)] * info.x13_scale + info.x13_centre
        return np.clip([gain * (x13[-1 - delay] - x13[-1])], -1.0, 1.0).astype(np.float32)

    ctl = make_controller("delayed-feedback", info, gain=gain, delay=delay)
    by_fn = score(pyragas, env=env, episodes=2, seed=5)
    by_ctl = score(ctl, env=env, episodes=2, seed=5)
    assert by_fn.agent == {"name": "pyragas", "kind": "callable"}
    for e, f in zip(by_fn.per_episode, by_ctl.per_episode, strict=True):
        assert np.array_equal(e.actions, f.actions)
        assert e.closed_loop_lyapunov == f.closed_loop_lyapunov
        assert e.open_loop_lyapunov == f.open_loop_lyapunov and e.ret == f.ret
    assert {k: x for k, x in by_fn.to_dict().items() if k != "agent"} == \
        {k: x for k, x in by_ctl.to_dict().items() if k != "agent"}
    assert np.any(by_fn.per_episode[0].actions != 0.0)  # it acted
    # The judge layer's evaluate wraps a callable itself; batches are mapped row by row.
    pol = CallablePolicy(pyragas)
    obs = np.stack([env.reset(seed=s)[0] for s in (0, 1)])
    assert np.array_equal(pol.predict(obs)[0], np.stack([pyragas(o) for o in obs]))
    with pytest.raises(ValueError, match="`agent` must be an object with predict or a callable"):
        score(42, env=env, episodes=1)
    with pytest.raises(ValueError, match="parse_agent"):
        score("no-control", env=env, episodes=1)
