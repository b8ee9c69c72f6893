"""lqr-ekf: lqr's law on an extended-Kalman-filter estimate from the observed x13 only.

It reads the model and the observation, never the env's state: the filter converges to
the true state from x13 readings, and with a clean sensor it holds the orbit that ``lqr``
holds from the true state (ω0 = 1.2, 1 % band, no noise).
"""

import json

import numpy as np
import pytest

import gear_env  # noqa: F401  (registers the ids)
from agents.controllers import CONTROLLER_READS, PRIVILEGED_NAMES, EnvInfo, make_controller
from agents.controllers.lqr_ekf import estimate_errors
from agents.envs import make_env
from agents.evaluate import main

SMALL = {"omega0": 1.2, "max_detuning": 0.01, "variance": 0.0}


def test_reads_the_model_and_the_observation_only():
    assert CONTROLLER_READS["lqr-ekf"] == "model"
    assert "lqr-ekf" not in PRIVILEGED_NAMES  # built without the env: no state to read
    env = make_env("gear_env/HelicalGear-v0", {**SMALL, "observe": "x13", "sensor_noise": 0.03})
    info = EnvInfo.from_env(env)
    assert info.sensor_noise == 0.03
    ctrl = make_controller("lqr-ekf", info)
    assert ctrl.sensor_noise == 0.03 and ctrl.describe()["reads"] == "model"
    with pytest.raises(ValueError, match="`sensor_noise` must be"):
        make_controller("lqr-ekf", info, sensor_noise=-1.0)
    # the closed-loop judge's twin: its own filter, reading its own estimate
    obs, _ = env.reset(seed=0)
    ctrl._filter(np.asarray(obs, dtype=np.float64)[None, :])
    twin = ctrl.for_twin(make_env("gear_env/HelicalGear-v0", {**SMALL, "observe": "x13"}))
    assert twin.xhat is not ctrl.xhat and twin.state_fn() is twin.xhat
    twin.on_reset({})
    assert twin.state_fn() is None and ctrl.state_fn() is ctrl.xhat is not None


# measured (seed 3, 200 steps of random actions): median error 0.004 at σ = 0, 0.020 at
# σ = 0.02, from 0.063 at the prior
@pytest.mark.parametrize(("sigma", "tolerance"), [(0.0, 0.01), (0.02, 0.04)])
def test_the_filter_tracks_the_true_state_from_x13_readings(sigma, tolerance):
    env = make_env("gear_env/HelicalGear-v0", {**SMALL, "variance": 5.22e-5, "observe": "x13",
                                               "sensor_noise": sigma})
    errors = estimate_errors(env, steps=200, seed=3, action_seed=0)
    assert errors[0] > 0.05  # the prior: the attractor's mean
    assert np.median(errors[-100:]) < tolerance


def test_holds_the_orbit_lqr_holds_from_a_clean_x13_sensor(capsys):
    code = main(["--agent", "lqr-ekf", "--env-kwargs", "omega0=1.2", "max_detuning=0.01",
                 "variance=0", "observe=x13", "--episodes", "1", "--json", "--no-progress"])
    assert code == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert out["regular_fraction"] == 1.0
    assert out["agent"]["name"] == "lqr-ekf" and out["agent"]["reads"] == "model"
    # --agent-kwargs is for the controllers that take options: lqr-ekf does, lqr does not
    assert main(["--agent", "lqr", "--agent-kwargs", "radius=0.1"]) == 2


def _toy_orbit():
    """A period-2 linear map in 3 states, one direction unstable (|μ| = 2.9 per cycle)."""
    from types import SimpleNamespace

    from agents.controllers.privileged import _lqr_gains

    rng = np.random.default_rng(7)
    jac = np.array([[[1.6, 0.2, 0.0], [0.1, 0.5, 0.2], [0.0, -0.3, 0.4]],
                    [[1.7, -0.1, 0.1], [0.2, 0.6, 0.0], [0.1, 0.2, 0.3]]])
    orbit = SimpleNamespace(period=2, jacobians=jac, points=np.zeros((2, 3)),
                            d_omega=rng.normal(0.0, 1.0, (2, 3)))
    b_action = np.array([[0.5, 0.1, 0.0], [0.4, -0.2, 0.1]])
    return orbit, b_action, _lqr_gains(orbit, b_action, 1.0)


def test_the_lqg_floor_is_what_the_filtered_closed_loop_spends():
    from agents.controllers.lqr_ekf import lqg_floor

    orbit, b_action, gains = _toy_orbit()
    q, sigma = 0.01, 0.3
    floor = lqg_floor(orbit, b_action, gains, process_variance=q, sensor_noise=sigma, observe=0)
    # Monte Carlo of the same loop: 256 trajectories, the Kalman filter run step by step
    rng = np.random.default_rng(0)
    m, steps = 256, 4000
    x, xhat = np.zeros((m, 3)), np.zeros((m, 3))
    cov = np.eye(3) * 1e-4
    acts, devs, errs, phase = [], [], [], [[], []]
    for k in range(steps):
        i = k % 2
        y = x[:, 0] + rng.normal(0.0, sigma, m)
        s = cov[0, 0] + sigma ** 2
        g = cov[:, 0] / s
        xhat = xhat + np.outer(y - xhat[:, 0], g)
        cov = cov - np.outer(g, cov[0])
        a = xhat @ gains[i]
        if k >= 400:
            acts.append(np.mean(a ** 2))
            phase[i].append(np.mean(a ** 2))
            devs.append(np.mean(np.sum(x ** 2, axis=1)))
            errs.append(np.mean(np.sum((xhat - x) ** 2, axis=1)))
        w = rng.normal(0.0, np.sqrt(q), m)
        jac = orbit.jacobians[i]
        x = x @ jac.T + np.outer(a, b_action[i]) + np.outer(w, orbit.d_omega[i])
        xhat = xhat @ jac.T + np.outer(a, b_action[i])
        cov = jac @ cov @ jac.T + q * np.outer(orbit.d_omega[i], orbit.d_omega[i])
    mc = np.sqrt([np.mean(acts), np.mean(devs), np.mean(errs)])
    np.testing.assert_allclose([floor.rms_action, floor.rms_deviation, floor.rms_error], mc,
                               rtol=0.03)
    # the costliest phase's RMS action: the larger of the two phases' powers
    assert floor.peak_rms_action == pytest.approx(np.sqrt(max(map(np.mean, phase))), rel=0.03)
    assert floor.peak_rms_action >= floor.rms_action
    # with the true state (no filter): the same loop on a = K x, and less action
    true = lqg_floor(orbit, b_action, gains, process_variance=q, sensor_noise=sigma, observe=None)
    x, acts = np.zeros((m, 3)), []
    for k in range(steps):
        i = k % 2
        a = x @ gains[i]
        if k >= 400:
            acts.append(np.mean(a ** 2))
        x = (x @ orbit.jacobians[i].T + np.outer(a, b_action[i])
             + np.outer(rng.normal(0.0, np.sqrt(q), m), orbit.d_omega[i]))
    assert true.rms_error == 0.0 and true.rms_action < floor.rms_action
    assert true.rms_action == pytest.approx(np.sqrt(np.mean(acts)), rel=0.03)
    # noise-free, nothing to hold against; the floor grows with the sensor's noise
    quiet = lqg_floor(orbit, b_action, gains, process_variance=0.0, sensor_noise=0.0, observe=0)
    assert quiet.rms_action < 1e-5  # σ is floored at SIGMA_FLOOR: 3.2e-6 here, measured
    noisier = lqg_floor(orbit, b_action, gains, process_variance=q, sensor_noise=2 * sigma,
                        observe=0)
    assert noisier.rms_action > floor.rms_action


def test_the_lqg_floor_refuses_gains_that_do_not_stabilise():
    from agents.controllers.lqr_ekf import lqg_floor

    orbit, b_action, gains = _toy_orbit()
    with pytest.raises(ValueError, match="`gains` must stabilise the orbit"):
        lqg_floor(orbit, b_action, np.zeros_like(gains), process_variance=0.01,
                  sensor_noise=0.3, observe=0, max_cycles=2000)
