"""The privileged ceilings (agents.controllers.ceilings) through agents.evaluate: known outcomes.

At ω0 = 1.2 with 1 % authority and no noise (one episode is the whole distribution at
variance 0), periodic LQR and saturated OGY hold the period-4 orbit while classic OGY
(its kicks almost never fit the band) and the saturated constants do not (issue 20's
measurement). On the Plant task the oracle, designed on each episode's drawn plant,
holds what the nominal model's LQR cannot.
"""

import copy
import json

import gymnasium as gym
import pytest

import gear_env  # noqa: F401  (registers the ids)
from agents.controllers import CONTROLLER_NAMES, PRIVILEGED_NAMES, EnvInfo, make_controller
from agents.controllers.ceilings import PlantOracle
from agents.evaluate import evaluate, main, parse_agent

SMALL = ["omega0=1.2", "max_detuning=0.01", "variance=0"]


def _cli(agent, capsys, kwargs=SMALL, episodes=1):
    code = main(["--agent", agent, "--env-kwargs", *kwargs, "--episodes", str(episodes),
                 "--json", "--no-progress"])
    assert code == 0
    return json.loads(capsys.readouterr().out.strip().splitlines()[-1])


@pytest.mark.parametrize(("agent", "regular"), [
    ("lqr", 1.0), ("ogy-saturated", 1.0), ("ogy", 0.0), ("constant:1", 0.0), ("constant:-1", 0.0),
])
def test_small_authority_ceilings_against_constants(agent, regular, capsys):
    out = _cli(agent, capsys)
    assert out["regular_fraction"] == regular
    if agent in PRIVILEGED_NAMES:
        assert out["agent"]["name"] == agent
        assert out["agent"]["reads"] == "model+true state"
    if regular:
        # Held by feedback, not by moving the operating point: small effort, and the
        # replayed actions open loop see the orbit's own instability.
        assert out["mean_effort"] < 0.1 and out["open_loop_regular_fraction"] == 0.0


def test_the_oracle_reads_the_true_plant_and_beats_the_nominal_design():
    # Plant-test-v0 without noise, 2 episodes: the nominal model's orbit is not the drawn
    # plant's (unstable multiplier ≈ 3.3 per 4 periods against 1.62), so LQR on it never
    # acts; the oracle's per-episode design holds both (measured).
    seed, n = 2_000_001, 2
    env = gym.make("gear_env/Plant-test-v0", variance=0.0)
    lqr = evaluate(parse_agent("lqr", env), env=env, episodes=n, seed=seed)
    oracle = make_controller("oracle", EnvInfo.from_env(env), env=env)
    res = evaluate(oracle, env=env, episodes=n, seed=seed)
    assert lqr.regular_fraction == 0.0 and res.regular_fraction == 1.0
    assert res.agent["reads"] == "model+true state+true plant"
    assert len(res.agent["design_seconds"]) == n  # one design per episode's plant
    # It designed on the episode's own model and ω0, and its twin reads the twin's.
    u = env.unwrapped
    (w, params), _ = oracle._last
    assert params == u.episode_params and w == round(u.omega0, 6)
    twin_env = copy.deepcopy(env)
    twin = oracle.for_twin(twin_env)
    assert twin.plant_fn()[1] == u.episode_params
    twin_env.reset(seed=seed + 10)
    assert twin.plant_fn()[1] == twin_env.unwrapped.episode_params != u.episode_params


def test_ceilings_need_the_env_and_are_listed():
    assert set(PRIVILEGED_NAMES) <= set(CONTROLLER_NAMES)
    env = gym.make("gear_env/HelicalGear-v0")
    info = EnvInfo.from_env(env)
    for name in PRIVILEGED_NAMES:
        with pytest.raises(ValueError, match="`env` must be given"):
            make_controller(name, info)
    assert isinstance(make_controller("oracle", info, env=env), PlantOracle)
