"""Engineering KPIs (agents.evaluation.kpis): known answers, the exact replay, and agents.evaluate's keys."""

import math

import gymnasium as gym
import numpy as np
import pytest

import gear_env  # noqa: F401  (registers the env)
from agents.evaluate import parse_agent
from agents.evaluation import kpis
from agents.evaluation.scores import ENGINEERING_ALL, JSON_KEYS, evaluate

FAST = {"warmup_periods": 20, "steps_per_period": 32}


def test_harmonics_of_a_synthetic_x13_are_its_amplitudes():
    n, a, b = 32, 0.3, 0.07
    omegas = np.array([1.1, 1.2, 1.31])  # each period its own Ω: unequal step durations
    s = np.tile(np.arange(n), omegas.size)
    theta = 2 * np.pi * (s + 1) / n
    x13 = 0.8 + a * np.cos(theta + 0.4) + b * np.cos(2 * theta - 1.1) + 0.05 * np.sin(5 * theta)
    h = 2 * np.pi / (np.repeat(omegas, n) * n)
    got = kpis.x13_levels(x13, h, n)
    assert got["x13_1x"] == pytest.approx(a, rel=1e-12)
    assert got["x13_2x"] == pytest.approx(b, rel=1e-12)
    assert got["dte_rms"] == pytest.approx(math.sqrt((a**2 + b**2 + 0.05**2) / 2), rel=1e-12)
    # Against a reference with half the 1x line, twice the 2x line and the same rms:
    ref = {"dte_rms": got["dte_rms"], "x13_1x": 2 * a, "x13_2x": b / 2}
    ch = kpis.changes(got, ref)
    assert ch["dte_rms_change_pct"] == pytest.approx(0.0, abs=1e-12)
    assert ch["x13_1x_change_db"] == pytest.approx(-20 * math.log10(2), rel=1e-12)
    assert ch["x13_2x_change_db"] == pytest.approx(20 * math.log10(2), rel=1e-12)


@pytest.mark.parametrize(("control", "noise"), [("both", "iid-period"),
                                                ("frequency", "iid-step")])
def test_the_replay_is_the_episode_the_env_recorded(control, noise):
    env = gym.make("gear_env/HelicalGear-v0", control=control, noise=noise, omega0=1.2,
                   max_damping=0.05, max_episode_steps=12, **FAST)
    u = env.unwrapped
    u.record_kpis = True
    _, info = env.reset(seed=4)
    x0 = info["state"].copy()
    rng = np.random.default_rng(0)
    om, dxi, steps, last = [], [], [], None
    for _ in range(12):
        _, _, _, _, info = env.step(rng.uniform(-1, 1, u.action_space.shape))
        s = u.get_state()
        om.append(s.omegas[0].copy())
        dxi.append(np.full(s.omegas.shape[1], s.dxi[0]))
        steps.append(s.omegas_step[0].copy())
        last = info["state"]
    omegas = np.concatenate(steps) if noise == "iid-step" else np.concatenate(om)
    dxi = np.concatenate(dxi)
    assert control == "frequency" or len(set(dxi)) > 2  # several runs of Δξ replayed
    x13, h = kpis.replay_x13(x0, omegas, dxi, u.episode_params, 32)
    # The same RK4 steps as the env's kernel: the final state bit for bit, and the env's
    # own KPI accumulator to rounding.
    from gear_env import dynamics as dyn

    assert x13[-1] == last[dyn.X13]
    got = kpis.x13_levels(x13, h, 32)
    assert got["dte_rms"] == pytest.approx(u.kpis()["dte_rms"], rel=1e-12)


@pytest.mark.parametrize("noise", ["iid-period", "iid-step"])
def test_evaluate_reports_the_changes_against_no_control_on_the_same_seeds(noise):
    # iid-period: the reference is the replay at ω0 + Δω_k; iid-step: a neutral twin env.
    kw = {"omega0": 1.2, "variance": 0.00522, "max_episode_steps": 24, "noise": noise, **FAST}
    env = gym.make("gear_env/HelicalGear-v0", **kw)
    none = evaluate(parse_agent("no-control", env), env=env, episodes=2, seed=3)
    # No control is its own reference: every change is exactly 0.
    for e in none.per_episode:
        assert e.engineering["dte_rms_change_pct"] == 0.0
        assert e.engineering["x13_1x_change_db"] == 0.0 == e.engineering["x13_2x_change_db"]
        assert e.engineering["dte_rms"] == pytest.approx(e.kpis["dte_rms"], rel=1e-12)
    env = gym.make("gear_env/HelicalGear-v0", **kw)
    const = evaluate(parse_agent("constant:1", env), env=env, episodes=2, seed=3)
    out = const.to_dict()
    assert {"mean_dte_rms_change_pct", "mean_x13_1x_change_db",
            "mean_x13_2x_change_db"} <= set(JSON_KEYS) <= set(out)
    assert set(out["engineering"]) == set(ENGINEERING_ALL)
    for e, ref, row in zip(const.per_episode, none.per_episode, out["per_episode_engineering"],
                           strict=True):
        # The reference levels are those of the no-control evaluation of the same seed.
        for key in kpis.LEVEL_KEYS:
            assert e.engineering[f"nc_{key}"] == ref.engineering[key]
        want = 100 * (e.engineering["dte_rms"] / ref.engineering["dte_rms"] - 1)
        assert row["dte_rms_change_pct"] == pytest.approx(want, rel=1e-12)
        assert row["dte_rms_change_pct"] != 0.0
