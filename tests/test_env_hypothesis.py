"""Property test: random accepted parameters and actions give in-space observations that
equal a re-simulation with the kernel."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gear_env import dynamics as dyn
from gear_env.envs import HelicalGearEnv
from gear_env.envs.config import DIVERGENCE_LIMIT, OBS_CENTER, OBS_SCALE, OMEGA0_MAX, POINT_BOUND, omega_min

VARIANCES = (0.0, 0.000522, 0.00522, 0.0522)  # the paper's levels and no noise

env_kwargs = st.fixed_dictionaries(
    {
        "control": st.sampled_from(["frequency", "damping", "both"]),
        # ω0 as a fraction of the accepted range [omega_min(N), 2] (mapped in the test).
        "omega0": st.one_of(
            st.floats(0.0, 1.0),
            st.tuples(st.floats(0.0, 0.5), st.floats(0.5, 1.0)),
        ),
        "variance": st.one_of(st.sampled_from(VARIANCES), st.lists(st.sampled_from(VARIANCES),
                                                                  min_size=1, max_size=3)),
        "mu": st.floats(0.0, 0.5),
        "stiffness": st.sampled_from(["constant", "contact-length"]),
        "max_detuning": st.floats(0.0, 0.9),
        "max_damping": st.floats(0.0, 1.0),
        "periods_per_step": st.integers(1, 3),
        # Few steps per period and low ω make RK4 diverge: divergence is in scope.
        "steps_per_period": st.integers(8, 48),
        "history": st.integers(1, 10),
        "warmup_periods": st.integers(3, 40),  # >= periods_per_step (issue 14)
        "effort_weight": st.floats(0.0, 2.0),
        "scenario": st.sampled_from(["constant"]),
        "dispersion_window": st.integers(2, 40),
    }
)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(kw=env_kwargs, seed=st.integers(0, 2**31 - 1),
       actions=st.lists(st.lists(st.floats(-10.0, 10.0), min_size=2, max_size=2),
                        min_size=1, max_size=25))
def test_observations_stay_in_space_and_equal_a_resimulation(kw, seed, actions):
    lo = omega_min(kw["steps_per_period"])
    span = OMEGA0_MAX - lo
    w = kw["omega0"]
    kw = {**kw, "omega0": (lo + span * w[0], lo + span * w[1]) if isinstance(w, tuple)
          else lo + span * w}
    env = HelicalGearEnv(**kw)
    obs, info = env.reset(seed=seed)
    assert env.observation_space.contains(obs), obs
    if info["diverged"]:  # in scope near the lower ω0 bound with noise; nothing to step
        assert np.all(np.isfinite(obs))
        return
    k = kw["history"]
    for a in actions:
        act = np.asarray(a[: env.action_space.shape[0]], dtype=np.float32)
        x_prev = info["state"]
        obs, reward, terminated, truncated, info = env.step(act)
        assert env.observation_space.contains(obs), obs
        # Truth from the kernel's public API: the step's periods from the previous state,
        # under the reported Ω_k and Δξ, give the new state and the newest observed point.
        params = env.params.replace(delta_xi=info["delta_xi"])
        pts = dyn.period_map(x_prev, info["mesh_frequencies"], params=params,
                             steps_per_period=kw["steps_per_period"])
        x = pts[-1]
        np.testing.assert_array_equal(x, info["state"])
        x13, x14 = (np.nan_to_num(x[12], nan=np.inf), np.nan_to_num(x[13], nan=np.inf))
        want = np.clip([(x13 - OBS_CENTER[0]) / OBS_SCALE[0],
                        (x14 - OBS_CENTER[1]) / OBS_SCALE[1]],
                       -POINT_BOUND, POINT_BOUND).astype(np.float32)
        if np.isnan(x[12]) or np.isnan(x[13]):
            want = np.where(np.isnan(x[12:14]), np.float32(POINT_BOUND), want)
        np.testing.assert_array_equal(obs[2 * k - 2 : 2 * k], want)
        assert info["diverged"] == (not np.all(np.abs(pts) <= DIVERGENCE_LIMIT))
        assert reward <= 0.0 and not truncated
        if terminated:
            break
