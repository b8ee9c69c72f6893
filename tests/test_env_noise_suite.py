"""noise= / noise_tau= together with the task suite's plant=, observe="x13", rate_limit.

Both sides of the merge draw from the env's ``np_random``: at reset the variance, ω0, the
plant draws and the sensor's seed come first, then the Δω stream of the noise model. A
re-simulation with those draws in that order and ``dynamics.period_map`` on the drawn
plant must give the env's states bit for bit.
"""

import numpy as np
import pytest
from gymnasium.utils import seeding

from gear_env import dynamics as dyn
from gear_env._compat import NATIVE_VECTOR
from gear_env.envs.helical_gear import HelicalGearEnv
from gear_env.envs.vector import HelicalGearVectorEnv
from gear_env.noise import draw_delta_omega

N, P, W, K, VAR, RATE = 32, 2, 8, 6, 0.00522, 0.3
PLANT = {"mu": (0.0, 0.3), "xi_scale": (0.85, 1.05), "f_at": (0.2, 0.23),
         "stiffness": ("constant", "contact-length")}
MODELS = [("iid-step", None), ("ou", 5.0)]


def _kw(noise, tau):
    return {"periods_per_step": P, "warmup_periods": W, "history": K, "variance": VAR,
            "omega0": (1.19, 1.23), "steps_per_period": N, "noise": noise,
            "noise_tau": tau, "plant": PLANT, "observe": "x13", "sensor_noise": 0.03,
            "rate_limit": RATE}


@pytest.mark.parametrize(("noise", "tau"), MODELS)
def test_noise_with_plant_sensor_and_rate_limit_equals_a_resimulation(noise, tau):
    env = HelicalGearEnv(**_kw(noise, tau))
    for seed in (3, 4):  # both stiffness rows among the two seeds' plant draws
        obs, info = env.reset(seed=seed)
        rng, _ = seeding.np_random(seed)
        w0 = rng.uniform(1.19, 1.23)
        draws = (rng.uniform(*PLANT["mu"]), rng.uniform(*PLANT["xi_scale"]),
                 rng.uniform(*PLANT["f_at"]), int(rng.integers(2)))
        np.testing.assert_array_equal(env.get_state().plant[0], draws)
        rng.integers(2**63)  # the sensor's seed; the Δω stream follows
        params = env.episode_params
        kw = {"noise": noise, "noise_tau": tau,
              "steps_per_period": N if noise == "iid-step" else None}
        d = draw_delta_omega(rng, w0, VAR, W, **kw)
        prev = float(d[-1]) if noise == "ou" else None
        x = dyn.period_map(np.zeros(dyn.N_STATE), w0 + d, params=params, steps_per_period=N)[-1]
        np.testing.assert_array_equal(info["state"], x)
        act, a = np.random.default_rng(seed), 0.0
        for _ in range(25):
            cmd = float(act.uniform(-1.0, 1.0))
            obs, _, _, _, info = env.step(np.array([cmd]))
            a = min(max(cmd, a - RATE), a + RATE)  # the rate limit, as np.clip
            assert obs[K] == np.float32(a)  # the applied action
            omega_cmd = w0 * (1.0 + 0.05 * a)
            d = draw_delta_omega(rng, omega_cmd, VAR, P, **kw,
                                 **({"state": prev} if noise == "ou" else {}))
            prev = float(d[-1]) if noise == "ou" else None
            x = dyn.period_map(x, omega_cmd + d, params=params, steps_per_period=N)[-1]
            np.testing.assert_array_equal(info["state"], x)


@pytest.mark.skipif(not NATIVE_VECTOR, reason="HelicalGearVectorEnv needs Gymnasium's 1.x "
                    "vector API (gymnasium.vector.VectorEnv), missing on 0.29")
@pytest.mark.parametrize(("noise", "tau"), MODELS)
def test_vector_env_and_state_round_trip_under_noise_and_suite_options(noise, tau):
    n, s = 3, 11
    vec = HelicalGearVectorEnv(n, **_kw(noise, tau))
    obs, _ = vec.reset(seed=s)
    singles = [HelicalGearEnv(**_kw(noise, tau)) for _ in range(n)]
    np.testing.assert_array_equal(obs, np.array([e.reset(seed=s + i)[0]
                                                 for i, e in enumerate(singles)]))
    rng = np.random.default_rng(1)
    actions = rng.uniform(-1, 1, (8, n, 1))
    for a in actions[:3]:
        obs, rew, *_ = vec.step(a)
        for i, e in enumerate(singles):
            o, r, *_ = e.step(a[i])
            np.testing.assert_array_equal(obs[i], o)
            assert rew[i] == r
    saved = singles[0].get_state()  # carries prev / omegas_step, plant, srng / snoise
    first = [singles[0].step(a[0])[0] for a in actions[3:]]
    singles[0].set_state(saved)
    again = [singles[0].step(a[0])[0] for a in actions[3:]]
    np.testing.assert_array_equal(np.array(first), np.array(again))
