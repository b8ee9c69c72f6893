"""Property test: random constructor parameters and actions stay inside the spaces."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gear_env.envs import HelicalGearEnv

VARIANCES = (0.0, 0.000522, 0.00522, 0.0522)  # the paper's levels and no noise

env_kwargs = st.fixed_dictionaries(
    {
        "control": st.sampled_from(["frequency", "damping", "both"]),
        "omega0": st.one_of(
            st.floats(0.05, 3.0),
            st.tuples(st.floats(0.05, 1.5), st.floats(1.5, 3.0)),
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
        "warmup_periods": st.integers(0, 40),
        "effort_weight": st.floats(0.0, 2.0),
        "scenario": st.sampled_from(["constant", "run-up"]),
        "dispersion_window": st.integers(2, 40),
    }
)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(kw=env_kwargs, seed=st.integers(0, 2**31 - 1),
       actions=st.lists(st.lists(st.floats(-10.0, 10.0), min_size=2, max_size=2),
                        min_size=1, max_size=25))
def test_observations_stay_in_space_and_nothing_crashes(kw, seed, actions):
    env = HelicalGearEnv(**kw)
    obs, info = env.reset(seed=seed)
    assert env.observation_space.contains(obs), obs
    low = -1.0 - kw["effort_weight"]
    for a in actions:
        act = np.asarray(a[: env.action_space.shape[0]], dtype=np.float32)
        obs, reward, terminated, truncated, info = env.step(act)
        assert env.observation_space.contains(obs), obs
        assert low - 1e-12 <= reward <= 0.0
        assert 0.0 <= info["dispersion"] <= 1.0
        assert terminated == info["diverged"] and not truncated
        if terminated:
            obs, info = env.reset()
            assert env.observation_space.contains(obs)
