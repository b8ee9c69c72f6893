"""Observation-only baselines: best-constant, ogy-delay, extremum-seeking (issue 20, item 5)."""

from __future__ import annotations

import json
import math

import gymnasium as gym
import numpy as np
import pytest

import gear_env  # noqa: F401  (registers the envs)
from agents.controllers import CONTROLLER_NAMES, DelayedFeedback, EnvInfo, make_controller
from agents.controllers import best_constant as bc
from agents.controllers import ogy_delay as od
from agents.controllers.extremum_seeking import ExtremumSeeker, ExtremumSeeking
from agents.controllers.tuning import check_tuning_seeds, train_env_of
from agents.evaluate import evaluate, main, parse_agent
from gear_env import suite

ENV_ID = "gear_env/HelicalGear-v0"
OMEGA = 1.2


def _env(variance=0.0, max_detuning=0.01, **kw):
    return gym.make(ENV_ID, omega0=OMEGA, variance=variance, max_detuning=max_detuning, **kw)


# ------------------------------------------------------------------- conventions


def test_every_baseline_says_it_reads_the_observation_only():
    for cls in (bc.BestConstant, od.OGYDelay, ExtremumSeeking, DelayedFeedback):
        assert cls.reads == "observation"
        assert "reads" in (cls.__doc__ or "").lower()
    for name in ("best-constant", "ogy-delay", "extremum-seeking"):
        assert name in CONTROLLER_NAMES
    info = EnvInfo.from_env(_env())
    assert ExtremumSeeking(info).describe()["reads"] == "observation"
    assert DelayedFeedback(info).describe()["reads"] == "observation"


def test_tuning_uses_the_train_split_and_training_seeds_only():
    test = suite.get("gear_env/Fixed-test-v0")
    env = gym.make(test.id)
    assert train_env_of(env) == ("gear_env/Fixed-train-v0", {})
    # A keyword the caller changed on the test split is changed on the train split too.
    env = gym.make(test.id, max_detuning=0.01)
    assert train_env_of(env) == ("gear_env/Fixed-train-v0", {"max_detuning": 0.01})
    # A v1 test split tunes on v1's train split of its task, never on v0's.
    for s in suite.SPLITS_V1:
        env = gym.make(s.id)
        assert train_env_of(env) == (suite.splits_of(s.task, 1)[0].id, {}), s.id
        assert train_env_of(env)[0].endswith("-train-small-v1")
        env.close()
    # Any other env tunes on its own configuration.
    assert train_env_of(_env()) == (ENV_ID, {"omega0": OMEGA, "variance": 0.0,
                                             "max_detuning": 0.01})
    with pytest.raises(ValueError, match="`seed` must leave every tuning seed below 1000000"):
        check_tuning_seeds(999_998, 5)
    assert check_tuning_seeds(0, 5) == (0, 5)


@pytest.mark.parametrize("name, options, match", [
    ("best-constant", ["gird=5"], "`gird` is not an option of agent 'best-constant'"),
    ("best-constant", ["grid=1"], "`grid` must be an integer >= 2"),
    ("best-constant", ["criterion=fast"], "`criterion` must be one of"),
    ("ogy-delay", ["law=foo"], "`law` must be one of"),
    ("ogy-delay", ["embedding=9"], "`embedding` must be at most the env's history 8"),
    ("ogy-delay", ["seed=999999"], "`seed` must leave every tuning seed below"),
    ("extremum-seeking", ["amplitude=1.0"], "`amplitude` must be below half the range"),
    ("extremum-seeking", ["window=2"], "`window` must be an integer >= 4"),
    ("extremum-seeking", ["radius=1"], "`radius` is not an option of agent 'extremum-seeking'"),
])
def test_bad_options_exit_2_with_one_sentence(name, options, match, capsys):
    code = main(["--agent", name, "--env-kwargs", "variance=0", "--episodes", "1",
                 "--no-progress", "--agent-kwargs", *options])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert match in err and len(err.splitlines()) == 1 and "Traceback" not in err


def test_agent_kwargs_only_for_the_baselines(capsys):
    assert main(["--agent", "no-control", "--episodes", "1", "--agent-kwargs", "grid=3"]) == 2
    assert "`--agent-kwargs` applies to" in capsys.readouterr().err


# ------------------------------------------------------------------- extremum seeking


def _run_static(seeker: ExtremumSeeker, cost, updates: int) -> np.ndarray:
    u = seeker.output()
    thetas = []
    for _ in range(updates):
        u = seeker.update(cost(u))
        thetas.append(seeker.theta)
    return np.array(thetas)


@pytest.mark.parametrize("theta0", [-0.8, 0.9])
def test_esc_converges_to_the_minimum_of_a_static_map(theta0):
    # J(u) = (u − 0.3)² + 1: the gradient estimate averages to (α/2) J'(θ).
    s = ExtremumSeeker(amplitude=0.1, period=16, gain=0.2, highpass=0.2, theta0=theta0)
    th = _run_static(s, lambda u: (u - 0.3) ** 2 + 1.0, 1000)
    assert abs(th[:16].mean() - 0.3) > 0.5  # it starts far from the minimum
    assert np.abs(np.diff(th)).max() < 0.06  # moves smoothly (no jump to a rail)
    assert abs(th[-32:].mean() - 0.3) < 0.005  # and ends on it (mean over two periods)
    assert np.ptp(th[-32:]) < 0.01  # with a small ripple


def test_esc_stops_at_the_band_when_the_minimum_is_outside():
    s = ExtremumSeeker(amplitude=0.1, period=16, gain=0.2, theta0=0.0)
    th = _run_static(s, lambda u: (u + 2.0) ** 2, 800)
    # θ is held at −0.9, so that θ − α = −1: the dithered output stays in the band.
    assert th.min() == pytest.approx(-0.9) and th[-64:].max() < -0.89
    assert abs(s.output()) <= 1.0


def test_esc_on_the_gear_follows_the_dispersion_through_agents_evaluate():
    # What it does on the gear, 2 % authority, variance 5.22e-5: θ starts at 0 and the
    # dithered action moves it; the applied action stays in the band, and the dither
    # is visible in the actions.
    env = _env(variance=5.22e-5, max_detuning=0.02)
    ctl = make_controller("extremum-seeking", EnvInfo.from_env(env))
    res = evaluate(ctl, env=env, episodes=1, seed=1_000_000)
    a = res.per_episode[0].actions[:, 0]
    assert np.all(np.abs(a) <= 1.0)
    assert a.std() > 0.1  # the dither α = 0.2 (std α/√2 ≈ 0.14 about a moving θ)
    assert ctl.theta is not None and ctl.theta != 0.0
    assert res.agent["name"] == "extremum-seeking"
    assert math.isfinite(res.per_episode[0].closed_loop_lyapunov)
    # A new episode starts again from θ0.
    ctl.reset(0)
    assert ctl.theta is None


# ------------------------------------------------------------------- best constant


def test_best_constant_picks_the_regularising_rail_on_the_train_seeds(tmp_path, monkeypatch):
    # At 2 % authority and variance 5.22e-5, a = −1 regularises (issue 20's table).
    env = _env(variance=5.22e-5, max_detuning=0.02)
    bc.clear_cache()
    cache = tmp_path / "choices.json"
    ctl = make_controller("best-constant", EnvInfo.from_env(env), env=env, grid=[-1.0, 0.0, 1.0],
                          episodes=2, cache=str(cache))
    assert ctl.action.tolist() == [-1.0]
    assert ctl.choice["regular_fraction"] == 1.0
    assert [r["action"] for r in ctl.choice["rows"]] == [[-1.0], [0.0], [1.0]]
    assert ctl.choice["rows"][1]["regular_fraction"] == 0.0  # no control: chaotic
    res = evaluate(ctl, env=env, episodes=2, seed=1_000_000)
    assert res.regular_fraction == 1.0 and res.agent["action"] == [-1.0]
    # The choice is cached: in the process, and in the file for a new process.

    def fail(*a, **k):
        raise AssertionError("the cached choice was evaluated again")

    monkeypatch.setattr(bc, "evaluate", fail)  # the judge best-constant tunes with
    again = bc.BestConstant(EnvInfo.from_env(env), env=env, grid=[-1.0, 0.0, 1.0], episodes=2)
    assert again.action.tolist() == [-1.0]
    bc.clear_cache()
    from_file = bc.BestConstant(EnvInfo.from_env(env), env=env, grid=[-1.0, 0.0, 1.0],
                                episodes=2, cache=str(cache))
    assert from_file.action.tolist() == [-1.0]
    assert json.loads(cache.read_text())


def test_best_constant_grid_values():
    assert bc.grid_values(5) == (-1.0, -0.5, 0.0, 0.5, 1.0)
    with pytest.raises(ValueError, match="`grid` must be a number of points"):
        bc.grid_values([0.5, 2.0])


# ------------------------------------------------------------------- ogy-delay


@pytest.fixture(scope="module")
def held():
    """ogy-delay at ω0 = 1.2, variance 0, 1 % authority, and the model's true orbit."""
    from agents.controllers import ogy_design
    from gear_env import dynamics as dyn

    env = _env()
    info = EnvInfo.from_env(env)
    ctl = make_controller("ogy-delay", info, env=env)
    true = ogy_design(info, OMEGA).orbit
    return env, ctl, true, true.points[:, dyn.X13]


def test_ogy_delay_identifies_the_period_4_orbit_without_the_model(held):
    _, ctl, true, x13 = held
    d = ctl.design
    assert d.period == true.period == 4
    # Its delay vectors (x13_i, x13_{i−1}, ...) match the model's orbit, in some phase.
    want = np.array([[x13[(i - j) % 4] for j in range(d.embedding)] for i in range(4)])
    errs = [np.abs(np.roll(want, s, axis=0) - d.points[:, : d.embedding]).max() for s in range(4)]
    assert min(errs) < 0.01  # x13 in half-backlash units, the orbit spans 0.50 - 1.17
    # One unstable multiplier, close to the model's 1.62 per 4 periods.
    assert d.multiplier == pytest.approx(float(np.max(np.abs(true.multipliers))), rel=0.1)


def test_ogy_delay_holds_the_noise_free_orbit_where_no_control_is_chaotic(held):
    env, ctl, _, _ = held
    # Variance 0: every seed is the same episode, so one episode is the distribution.
    res = evaluate(ctl, env=env, episodes=1, seed=1_000_000)
    free = evaluate(parse_agent("no-control", env), env=env, episodes=1, seed=1_000_000)
    assert free.regular_fraction == 0.0 and free.mean_lyapunov > 0.01
    assert res.regular_fraction == 1.0 and res.mean_lyapunov < 0.0
    ep = res.per_episode[0]
    assert ep.dispersion < 0.5 * free.per_episode[0].dispersion
    assert np.all(np.abs(ep.actions) <= 1.0)
    assert res.mean_effort < 0.1  # a small fraction of the rail (effort 1)
    assert ctl.active_steps > 0.9 * ctl.steps  # it holds the orbit nearly all episode
    assert res.agent["period"] == 4 and res.agent["reads"] == "observation"


def test_ogy_delay_through_the_cli_and_for_twin(held):
    env, ctl, _, _ = held
    twin = ctl.for_twin(_env())
    assert twin.design is ctl.design and twin is not ctl
    code = main(["--agent", "ogy-delay", "--env-kwargs", "omega0=1.2", "variance=0.0",
                 "max_detuning=0.01", "--episodes", "1", "--json", "--no-progress"])
    assert code == 0


def test_ogy_delay_without_an_orbit_applies_no_control():
    # ω0 = 1.26 is regular without control at variance 0 (issue 20): no close returns of
    # an unstable orbit; the controller says why and applies the neutral action.
    env = gym.make(ENV_ID, omega0=1.26, variance=0.0, max_detuning=0.01)
    ctl = od.OGYDelay(EnvInfo.from_env(env), env=env, episodes=10)
    assert ctl.design is None and ctl.no_orbit
    obs, _ = env.reset(seed=0)
    assert ctl.predict(obs)[0].tolist() == [0.0]
    assert "no_orbit" in ctl.describe()


@pytest.mark.slow
def test_ogy_delay_needs_only_the_x13_sensor():
    # observe="x13": the observation holds the x13 samples, the action and ω0, nothing
    # else; the learning phase and the hold are the same as with the full observation.
    env = _env(observe="x13")
    res = evaluate(parse_agent("ogy-delay", env), env=env, episodes=1, seed=1_000_000)
    assert res.regular_fraction == 1.0 and res.agent["period"] == 4
