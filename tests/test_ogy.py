"""OGY control (agents.controllers.OGY): the law, the design, the closed loop, the CLI."""

from __future__ import annotations

import copy
import json
import math

import gymnasium as gym
import numpy as np
import pytest

import gear_env  # noqa: F401  (registers the env)
from agents.controllers import OGY, EnvInfo, make_controller, ogy_design, static_design
from agents.controllers.privileged import _ogy_gains
from gear_env.analysis import upo

ENV_ID = "gear_env/HelicalGear-v0"
OMEGA = 1.2


def _env(variance=0.0, **kw):
    return gym.make(ENV_ID, omega0=OMEGA, variance=variance, **kw)


@pytest.fixture(scope="module")
def design():
    return ogy_design(EnvInfo.from_env(_env()), OMEGA)


def test_gain_is_the_classic_ogy_formula_for_a_period_one_saddle():
    from test_upo import SEED_P1  # tests/ is on sys.path (pytest prepend import mode)

    o = upo.find_periodic_orbit(SEED_P1, OMEGA, 1)
    b = np.asarray(o.d_omega[0]) * OMEGA * 0.05  # ∂F/∂a: Ω = ω0 (1 + 0.05 a)
    k = _ogy_gains(o, b[None, :])[0]
    a = o.jacobians[0]
    w, vecs = np.linalg.eig(a.T)
    i = int(np.argmax(np.abs(w)))
    lam, fu = w[i].real, vecs[:, i].real
    wvec = np.linalg.solve(np.eye(14) - a, b)  # ∂x*/∂a
    dx = 1e-3 * np.random.default_rng(1).standard_normal(14)
    classic = lam / (lam - 1.0) * (fu @ dx) / (fu @ wvec)
    assert k @ dx == pytest.approx(classic, rel=1e-9)
    # ... and the linearised next point lies on the stable manifold (fu · δx' = 0).
    assert abs(fu @ (a @ dx + b * (k @ dx))) < 1e-12 * np.linalg.norm(dx)


def test_design_picks_the_lowest_period_the_attractor_visits(design):
    o = design.orbit
    # Period 1 and 2 saddles exist but lie between the attractor's bands: rejected,
    # with the smallest kick they would need (in units of the whole band) above 1.
    assert [r[0] for r in design.rejected] == [1, 2]
    assert all(r[1] > 1.0 and r[2] == 0.0 for r in design.rejected)
    assert o.period == 4 and o.residual < 1e-8 and o.n_unstable == 1
    assert design.reach >= 0.01
    # orbit_design on the same orbit and trajectory is the design, reach included
    from agents.controllers.privileged import orbit_design
    from gear_env import dynamics as dyn

    info = EnvInfo.from_env(_env())
    traj = dyn.period_map(np.zeros(14), np.full(info.warmup_periods + 2000, OMEGA),
                          params=info.params, steps_per_period=info.steps_per_period, record=2000)
    again, min_kick = orbit_design(info, o, OMEGA, traj)
    assert again.reach == design.reach and min_kick >= 0.0
    np.testing.assert_array_equal(again.gains, design.gains)
    # Every phase's kick puts the linearised next point on the stable manifold.
    for i in range(4):
        j = (i + 1) % 4
        m = np.eye(14)
        for s in range(4):
            m = o.jacobians[(j + s) % 4] @ m
        w, vecs = np.linalg.eig(m.T)
        fu = vecs[:, int(np.argmax(np.abs(w)))].real
        dx = 1e-3 * np.random.default_rng(i).standard_normal(14)
        nxt = o.jacobians[i] @ dx + design.b_action[i] * (design.gains[i] @ dx)
        assert abs(fu @ nxt) < 1e-10 * np.linalg.norm(dx)


def _x(u):
    """The 14-state of a single env (its EnvState is a batch of one)."""
    return u.get_state().x[0].copy()


def _set_x(u, x):
    s = u.get_state()
    s.x[0] = x
    u.set_state(s)


def test_ogy_captures_the_orbit_with_a_negative_closed_loop_exponent(design):
    env = _env()
    u = env.unwrapped
    info = EnvInfo.from_env(env)
    active, dists = [], []

    def record(ctl, inf):
        active.append(ctl.active)
        dists.append(design.kick(u.state)[1])

    lam, effort, inf, x_free = _closed_loop_run(env, 128, 3, on_step=record)
    assert lam < 0.0  # the closed loop is contracting
    # Held on the period-4 orbit: D is 0.1 - 0.3 for the chaos; the residual decays with
    # the slowest stable multiplier 0.943 per 4 periods.
    assert all(active[-64:]) and inf["dispersion"] < 1e-4
    # ... and converging to it: 64 periods at 0.943 per 4 periods shrink by 0.39.
    assert dists[-1] < 0.5 * dists[63] < 0.01
    # The same start without control stays chaotic (the exponent is positive).
    from gear_env.analysis.lyapunov import finite_time_lyapunov

    assert finite_time_lyapunov(x_free, np.full(128, OMEGA), steps_per_period=128) > 0.0
    # OGY's effort is a small fraction of the static detuning's (variance 0: one seed is
    # the whole distribution).
    kind, value, _ = static_design(info, OMEGA, 0.0, n_seeds=1)
    assert kind == "frequency" and value != 0.0
    assert effort < 0.2 * value**2


def test_agent_ogy_through_agents_evaluate_cli(capsys):
    from agents.evaluate import main

    code = main(["--agent", "ogy", "--env-kwargs", "variance=0", "--episodes", "1",
                 "--json", "--no-progress"])
    assert code == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert out["agent"]["name"] == "ogy"
    assert 0.0 < out["mean_effort"] < 0.01
    assert out["mean_dispersion"] < 0.1
    # The closed-loop judge sees the orbit OGY holds; replaying its actions open loop
    # measures the orbit's own instability, ln 1.62 / (4 · 2π / 1.2) ≈ +0.023 per τ.
    assert out["regular_fraction"] == 1.0 and out["mean_lyapunov"] < 0.0
    assert out["open_loop_regular_fraction"] == 0.0 and out["mean_open_loop_lyapunov"] > 0.01


def test_ogy_refuses_what_it_cannot_do():
    env = _env()
    info = EnvInfo.from_env(env)
    with pytest.raises(ValueError, match="`env` must be given"):
        make_controller("ogy", info)
    with pytest.raises(ValueError, match="`periods_per_step` must be 1"):
        OGY(EnvInfo.from_env(_env(periods_per_step=2)), env=env)
    ctl = OGY(info, env=env)
    obs, _ = env.reset(seed=0)
    with pytest.raises(ValueError, match="batch of 2"):
        ctl.predict(np.stack([obs, obs]))


def test_damping_ogy_only_adds_damping():
    env = _env(control="damping")
    info = EnvInfo.from_env(env)
    ctl = OGY(info, env=env)
    obs, _ = env.reset(seed=0)
    kicks = 0
    for _ in range(64):
        a, _ = ctl.predict(obs)
        assert a[0] >= -1.0
        kicks += ctl.active
        if not ctl.active:
            assert a[0] == -1.0  # no kick: no added damping
        obs, _, _, _, inf = env.step(a)
        assert inf["delta_xi"] >= 0.0
    assert kicks > 0


def _closed_loop_run(env, steps, seed, on_step=None, **ogy):
    """Benettin exponent of the closed loop: a twin env with its own OGY, same noise.

    Returns ``(λ, mean effort, the last step's info, the state at reset)``; ``on_step(ctl,
    info)`` sees the main controller after every step.
    """
    u = env.unwrapped
    info = EnvInfo.from_env(env)
    obs, _ = env.reset(seed=seed)
    x_free = u.state
    twin = copy.deepcopy(u)
    d0 = 1e-8
    _set_x(twin, _x(u) + d0 / math.sqrt(14))
    ctl = OGY(info, env=env, **ogy)
    ctl_t = OGY(info, state_fn=lambda: twin.state, **ogy)
    obs_t = obs.copy()
    sum_log, tau, effort = 0.0, 0.0, []
    for _ in range(steps):
        a, _ = ctl.predict(obs)
        a_t, _ = ctl_t.predict(obs_t)
        obs, _, _, _, inf = env.step(a)
        obs_t, *_ = twin.step(a_t)
        d = _x(twin) - _x(u)
        sum_log += math.log(np.linalg.norm(d) / d0)
        _set_x(twin, _x(u) + d * (d0 / np.linalg.norm(d)))
        tau += 2 * math.pi / float(inf["mesh_frequencies"][0])
        effort.append(inf["effort"])
        if on_step is not None:
            on_step(ctl, inf)
    return sum_log / tau, float(np.mean(effort)), inf, x_free


def _closed_loop_exponent(env, steps, seed, **ogy):
    """``(λ, mean effort)`` of `_closed_loop_run`."""
    lam, effort, _, _ = _closed_loop_run(env, steps, seed, **ogy)
    return lam, effort


def test_lqr_gains_stabilise_the_linearised_orbit(design):
    from agents.controllers.privileged import _lqr_gains

    o = design.orbit
    k = _lqr_gains(o, design.b_action, 1.0)
    m = np.eye(14)
    for i in range(o.period):
        m = (o.jacobians[i] + np.outer(design.b_action[i], k[i])) @ m
    assert np.max(np.abs(np.linalg.eigvals(m))) < 1.0 < np.max(np.abs(o.multipliers))


def test_lqr_law_keeps_the_closed_loop_contracting_under_the_low_noise():
    # The paper's lower level: classic OGY loses the orbit (benchmarks/ogy_closed_loop.py:
    # λ < 0 in 1/10), the LQR law on all 14 states keeps λ < 0 (10/10 there).
    env = _env(variance=0.000522)
    lam_lqr, _ = _closed_loop_exponent(env, 128, 7, law="lqr", radius=0.1)
    lam_ogy, _ = _closed_loop_exponent(env, 128, 7)
    assert lam_lqr < 0.0 < lam_ogy


def test_kicks_outside_the_band_are_skipped_or_clipped(design):
    # A state on the orbit moved along the phase-0 gain direction until the kick is 3
    # bands: classic OGY does nothing, saturate=True applies the clipped kick.
    env = _env()
    info = EnvInfo.from_env(env)
    k = design.gains[0]
    x = design.orbit.points[0] + 3.0 * k / float(k @ k)
    assert np.linalg.norm(x - design.orbit.points[0]) < design.radius
    assert design.kick(x)[2] == pytest.approx(3.0)
    obs, _ = env.reset(seed=0)
    classic = OGY(info, state_fn=lambda: x)
    assert classic.predict(obs)[0][0] == 0.0 and not classic.active
    sat = OGY(info, state_fn=lambda: x, saturate=True)
    assert sat.predict(obs)[0][0] == 1.0 and sat.active
