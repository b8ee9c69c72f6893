"""The env's noise= / noise_tau= options: each model is noise.py's stream, bit for bit."""

from __future__ import annotations

import copy

import numpy as np
import pytest
from gymnasium.utils import seeding

from gear_env import dynamics as dyn
from gear_env._compat import NATIVE_VECTOR
from gear_env.envs import HelicalGearEnv, HelicalGearVectorEnv
from gear_env.noise import draw_delta_omega

N, P, W, VAR, OMEGA0 = 16, 2, 6, 0.0522, 0.5
MODELS = [("iid-period", None), ("iid-step", None), ("ou", 5.0)]


def _omega0(noise):
    # At ω0 = 0.5 about 2 % of the i.i.d. draws fall below the 0.05 ω floor (the skip
    # path runs). A correlated OU excursion that low stays there for τ periods and N = 16
    # steps per period then diverge (ω_min(16) = 0.2), so OU runs at 1.2.
    return 1.2 if noise == "ou" else OMEGA0


def _kw(noise, tau):
    return {"periods_per_step": P, "warmup_periods": W, "variance": VAR,
            "omega0": _omega0(noise), "steps_per_period": N, "noise": noise, "noise_tau": tau}


@pytest.mark.parametrize(("noise", "tau"), MODELS)
def test_env_equals_a_resimulation_with_draw_delta_omega(noise, tau):
    """Warm-up and 300 steps (past one noise block, so the refill is exercised) equal
    dynamics.period_map fed draw_delta_omega(np_random, ω_cmd, ...) step by step."""
    env = HelicalGearEnv(**_kw(noise, tau))
    _, info = env.reset(seed=4)
    rng, _ = seeding.np_random(4)  # what super().reset(seed=4) builds
    kw = {"noise": noise, "noise_tau": tau, "steps_per_period": N if noise == "iid-step" else None}
    w0 = _omega0(noise)
    d = draw_delta_omega(rng, w0, VAR, W, **kw)
    prev = float(d[-1]) if noise == "ou" else None
    x = dyn.period_map(np.zeros(dyn.N_STATE), w0 + d, params=env.unwrapped.params,
                       steps_per_period=N)[-1]
    np.testing.assert_array_equal(info["state"], x)
    act = np.random.default_rng(0)
    for _ in range(300):
        a = act.uniform(-1, 1, 1).astype(np.float32)
        _, _, _, _, info = env.step(a)
        omega_cmd = w0 * (1.0 + 0.05 * float(a[0]))
        d = draw_delta_omega(rng, omega_cmd, VAR, P, **kw, **({"state": prev} if prev is not None else {}))
        om = omega_cmd + d
        if noise == "ou":
            prev = float(d[-1])
        if noise == "iid-step":
            np.testing.assert_array_equal(env.unwrapped.get_state().omegas_step[0], om)
            # the reported per-period Ω is the effective one, 2π / the period's duration
            np.testing.assert_allclose(2 * np.pi / info["mesh_frequencies"],
                                       (2 * np.pi / (om * N)).sum(axis=1), rtol=1e-14)
        else:
            np.testing.assert_array_equal(info["mesh_frequencies"], om)
        x = dyn.period_map(x, om, params=env.unwrapped.params, steps_per_period=N)[-1]
        np.testing.assert_array_equal(info["state"], x)


def test_iid_step_has_step_frequencies_and_ou_is_correlated():
    # Not the default stream: the per-step Ω's vary inside a period; OU's Δω are
    # strongly correlated at τ = 50 (lag-1 ρ = e^(-1/50) = 0.98), iid's are not.
    env = HelicalGearEnv(**_kw("iid-step", None))
    env.reset(seed=1)
    om = env.unwrapped.get_state().omegas_step[0]
    assert om.shape == (P, N) and np.std(om[0]) > 0.1
    lag1 = {}
    for noise, tau in (("iid-period", None), ("ou", 50.0)):
        env = HelicalGearEnv(**{**_kw(noise, tau), "periods_per_step": 1, "variance": 0.00522,
                                "omega0": 1.2})
        env.reset(seed=2)
        d = np.array([env.step(np.zeros(1, np.float32))[4]["delta_omega"] for _ in range(400)])
        lag1[noise] = np.corrcoef(d[:-1], d[1:])[0, 1]
    assert lag1["ou"] > 0.9 and abs(lag1["iid-period"]) < 0.2


def test_ou_state_round_trip_and_deepcopy():
    env = HelicalGearEnv(**_kw("ou", 3.0))
    env.reset(seed=7)
    act = np.random.default_rng(1).uniform(-1, 1, (40, 1)).astype(np.float32)
    for a in act[:10]:
        env.step(a)
    state = env.unwrapped.get_state()
    assert np.isfinite(state.prev[0])
    twin = copy.deepcopy(env)
    other = HelicalGearEnv(**_kw("ou", 3.0))  # never reset
    other.unwrapped.set_state(state)
    runs = []
    for e in (env, twin, other):
        runs.append([e.step(a)[:2] for a in act[10:]])
    for run in runs[1:]:
        for (o1, r1), (o2, r2) in zip(runs[0], run, strict=True):
            assert np.array_equal(o1, o2) and r1 == r2


@pytest.mark.skipif(not NATIVE_VECTOR, reason="HelicalGearVectorEnv needs Gymnasium's 1.x "
                    "vector API (gymnasium.vector.VectorEnv), missing on 0.29")
@pytest.mark.parametrize(("noise", "tau"), MODELS)
def test_vector_env_equals_single_env(noise, tau):
    kw = {**_kw(noise, tau), "omega0": 1.2}  # no divergence, so no autoreset either
    vec = HelicalGearVectorEnv(3, **kw)
    obs_v, _ = vec.reset(seed=10)
    singles = [HelicalGearEnv(**kw) for _ in range(3)]
    obs_s = [e.reset(seed=10 + i)[0] for i, e in enumerate(singles)]
    assert np.array_equal(obs_v, np.stack(obs_s))
    act = np.random.default_rng(2).uniform(-1, 1, (30, 3, 1)).astype(np.float32)
    for a in act:
        obs_v, r_v, _, _, info_v = vec.step(a)
        for i, e in enumerate(singles):
            o, r, _, _, info = e.step(a[i])
            assert np.array_equal(obs_v[i], o) and r_v[i] == r and not info["diverged"]
            assert np.array_equal(info_v["state"][i], info["state"])
    vec.close()


@pytest.mark.parametrize(
    ("kw", "match"),
    [({"noise": "pink"}, "`noise` must be one of"),
     ({"noise": "ou"}, "`noise_tau` must be a correlation time > 0"),
     ({"noise": "ou", "noise_tau": -1.0}, "`noise_tau`"),
     ({"noise": "iid-step", "noise_tau": 2.0}, "`noise_tau` is only used by noise='ou'")],
)
def test_bad_noise_options_are_one_sentence(kw, match):
    with pytest.raises(ValueError, match=match):
        HelicalGearEnv(**kw)
