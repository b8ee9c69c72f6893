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
