"""The two-stage task's ceiling and map: orbits of the train's map, train-lqr, the verdict rule."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import gear_env
from agents.benchmark.feasibility_twostage import cell_key, main, parse_key, run_episode, verdict
from agents.controllers.base import EnvInfo
from agents.controllers.train_lqr import TrainLQR
from gear_env import train_dynamics as td
from gear_env.analysis.train_upo import find_train_orbit, train_map_jacobian
from gear_env.train_params import TwoStageParams

N = 32  # coarse RK4: the checks are of the orbit and Jacobian code, not of the physics


def test_period_one_orbit_is_a_fixed_point_of_the_kernel_map():
    p = TwoStageParams()
    om = np.full((160, p.mesh1_periods), 1.2)
    traj = td.period_map(np.zeros(td.N_STATE), om, params=p, steps_per_period=N, record=60)
    seed = traj[np.argmin(np.linalg.norm(traj[1:] - traj[:-1], axis=1))]
    orbit = find_train_orbit(seed, 1.2, 1, params=p, steps_per_period=N)
    back = td.period_map(orbit.points[0], om[:1], params=p, steps_per_period=N)[0]
    assert np.max(np.abs(back - orbit.points[0])) <= 1e-9
    assert abs(orbit.multipliers[0]) > 1.0  # unstable: chaos lives around it
    # The Jacobian against forward differences of the kernel map (independent step).
    fx, a, b_om, b_xi = train_map_jacobian(orbit.points[0], 1.2, params=p, steps_per_period=N)
    assert np.array_equal(fx, back)
    eps = 1e-5
    for k in (12, 26, 28):
        x = orbit.points[0].copy()
        x[k] += eps
        fd = (td.period_map(x, om[:1], params=p, steps_per_period=N)[0] - fx) / eps
        np.testing.assert_allclose(a[:, k], fd, atol=2e-4 * max(1.0, np.abs(fd).max()))
    fd_om = (td.period_map(orbit.points[0], om[:1] + eps, params=p, steps_per_period=N)[0]
             - fx) / eps
    np.testing.assert_allclose(b_om, fd_om, atol=2e-4 * np.abs(fd_om).max())
    assert np.abs(b_xi[1]).max() > 0.0 and b_xi.shape == (2, td.N_STATE)


def test_train_lqr_reads_its_own_env_and_holds_a_noise_free_episode_near_the_orbit():
    env = gym.make(gear_env.TWO_STAGE_ID, max_detuning=0.01, variance=0.0)
    agent = TrainLQR(EnvInfo.from_env(env), env=env)
    assert agent.reads == "model+true state"
    env.reset(seed=0)
    d = agent.design()  # at the ω0 in force, 1.2
    assert d.orbit.period == 2 and d.reach >= 0.01
    twin_env = gym.make(gear_env.TWO_STAGE_ID, max_detuning=0.01, variance=0.0)
    twin = agent.for_twin(twin_env)
    assert twin.u is twin_env.unwrapped and agent.u is env.unwrapped
    dist = []
    for _ in range(512):  # two episodes' worth of steps: the transient's length is chaotic
        a, _ = agent.predict(env.unwrapped.get_state().obs[0])
        dist.append(d.action(env.unwrapped.state)[0])
        env.step(a)
    # Measured at ω0 = 1.2, 1 %, variance 0 (see docs/SUITE.md): captured near step 118
    # with numba 0.61, near step 252 with numba 0.68.1 / numpy 2.4.6 (the chaotic
    # transient before capture amplifies the last bits of the design); once captured the
    # float32 action leaves a residual of ~2e-5.
    far = [k for k, x in enumerate(dist) if x >= 1e-3]
    assert min(dist[:20]) > 0.01 and far[-1] < 400 and max(dist[-64:]) < 1e-3
    with pytest.raises(ValueError, match="^`env` must have control='frequency'"):
        TrainLQR(EnvInfo.from_env(gym.make(gear_env.TWO_STAGE_ID, control="damping")), env=env)


def test_closed_loop_episode_of_no_control_is_chaotic():
    env = gym.make(gear_env.TWO_STAGE_ID, max_detuning=0.01, variance=5.22e-5,
                   steps_per_period=N, warmup_periods=20, max_episode_steps=40)
    from agents.controllers.observation import NoControl

    ep = run_episode(NoControl(EnvInfo.from_env(env)), env, 0)
    assert ep["closed_loop_lyapunov"] > 0.005 and ep["effort"] == 0.0 and not ep["diverged"]


def test_verdict_is_suite_v1s_rule():
    def r(x):
        return {"regular_fraction": x}

    opens = {"no-control": r(0.0), "random": r(0.1),
             **{f"constant:{a:g}": r(0.3) for a in (-1, -0.75, -0.5, -0.25, 0.25, 0.5, 0.75, 1)}}
    assert verdict({**opens, "train-lqr": r(0.8)})[0] == "feasible"
    assert verdict({**opens, "train-lqr": r(0.75)})[0] == "no-ceiling"
    assert verdict({**opens, "constant:1": r(0.35), "train-lqr": r(1.0)})[0] == "open-wins"
    assert verdict({"no-control": r(0.0), "train-lqr": r(0.0)})[0] == "no-ceiling"
    assert verdict({"no-control": r(0.0), "train-lqr": r(0.9)})[0] == "incomplete"
    key = cell_key("TwoStage-Fixed", 0.01, 5.22e-5)
    assert parse_key(key) == ("TwoStage-Fixed", 0.01, 5.22e-5)


def test_cli_refuses_a_bad_cell_in_one_line(capsys):
    assert main(["--cell", "default|Fixed|0.01|0", "--report"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("agents.feasibility_twostage: error: `--cell`")
