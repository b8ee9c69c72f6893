"""The vector env's SIMD step (issue 12): every sub-env bit-identical to the scalar path.

The native vector env advances its sub-envs in SIMD blocks of ``dyn.LANES`` trajectories
(`step.step_parallel`), the single env one trajectory at a time on the scalar kernel
(`step.step_serial`). Batch sizes that are no multiple of LANES pad their last block;
``plant=`` with two stiffness modes gives two mesh tables, which a block never mixes;
control="both" gives per-env Δξ (the per-lane coefficient loop), the defaults one
shared row (the uniform loop); reward="lyapunov" adds the twins as more lanes.
The env tests skip on Gymnasium 0.29 (no native vector env there, `gear_env._compat`).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import SyncVectorEnv

import gear_env
from gear_env import dynamics as dyn
from gear_env._compat import HAS_AUTORESET_MODE, NATIVE_VECTOR, AutoresetMode
from gear_env.envs import HelicalGearEnv, HelicalGearVectorEnv
from gear_env.envs.step import _simd_blocks

# Short episodes (autoresets within the test), two periods per step, a small N.
BASE = {"periods_per_step": 2, "warmup_periods": 6, "steps_per_period": 32,
        "omega0": (0.9, 1.3)}
PLANT = {"mu": (0.0, 0.3), "xi_scale": (0.85, 1.05), "f_at": (0.2, 0.23),
         "stiffness": ("constant", "contact-length")}
CONFIGS = {
    "iid-period, plant, lyapunov, both": {"noise": "iid-period", "plant": PLANT,
                                           "reward": "lyapunov", "control": "both",
                                           "variance": [0.00522, 0.0522]},
    "iid-step, plant": {"noise": "iid-step", "plant": PLANT},
    "ou, lyapunov": {"noise": "ou", "noise_tau": 3.0, "reward": "lyapunov"},
    "defaults": {},
    # 128 periods per step use up a 512-draw noise block within an episode: the refill pass
    # (status 2) re-runs those envs alone, in partly filled blocks.
    "refills, lyapunov": {"periods_per_step": 128, "warmup_periods": 128,
                          "steps_per_period": 8, "reward": "lyapunov", "variance": 0.0522},
}
SIZES = (1, 3, 5, 6, 13)
native_only = pytest.mark.skipif(
    not NATIVE_VECTOR, reason="the native vector env needs Gymnasium's 1.x vector API")
LIMIT = 5
STEPS = 14


def _same(a, b, what):
    a, b = np.asarray(a), np.asarray(b)
    assert a.dtype == b.dtype and a.shape == b.shape, what
    assert np.array_equal(a, b, equal_nan=True), what


def _same_infos(got, want):
    assert set(got) == set(want), set(got) ^ set(want)
    for key, val in want.items():
        if isinstance(val, np.ndarray) and val.dtype != object:
            _same(got[key], val, key)


@native_only
@pytest.mark.parametrize("n", SIZES)
@pytest.mark.parametrize("name", list(CONFIGS))
def test_simd_vector_env_equals_single_envs_bit_for_bit(name, n):
    kw = {**BASE, **CONFIGS[name]}
    native = HelicalGearVectorEnv(n, max_episode_steps=LIMIT, **kw)
    assert native._core.simd and native._core.parallel
    # NEXT_STEP: the native env's default and SyncVectorEnv's (its only mode before 1.1).
    sync_kw = {"autoreset_mode": AutoresetMode.NEXT_STEP} if HAS_AUTORESET_MODE else {}
    sync = SyncVectorEnv(
        [lambda: gym.make(gear_env.ENV_ID, max_episode_steps=LIMIT, **kw) for _ in range(n)],
        **sync_kw,
    )
    obs, info = native.reset(seed=40)
    want_obs, want_info = sync.reset(seed=40)
    _same(obs, want_obs, "reset obs")
    _same_infos(info, want_info)
    rng = np.random.default_rng(n)
    act_dim = native.single_action_space.shape[0]
    resets, tables = 0, set()
    for _ in range(STEPS):
        tables.update(native.get_state().tab_index.tolist())
        a = rng.uniform(-1.2, 1.2, (n, act_dim))
        got, want = native.step(a), sync.step(a)
        for j, what in enumerate(("obs", "reward", "terminated", "truncated")):
            _same(got[j], want[j], what)
        _same_infos(got[4], want[4])
        resets += int(np.sum(want[2] | want[3]))
        state = native.get_state()
        for i, env in enumerate(sync.envs):
            single = env.unwrapped.get_state()
            for field in ("x", "y", "win", "coef", "tab_index", "rate"):
                _same(getattr(state, field)[i], getattr(single, field)[0], f"{field}[{i}]")
    assert resets >= n  # every sub-env went through an autoreset
    if "plant" in kw and n >= 5:
        assert tables == {0, 1}  # blocks were built from two mesh tables


@native_only
@pytest.mark.parametrize("name", ["iid-period, plant, lyapunov, both", "iid-step, plant"])
def test_simd_step_equals_scalar_parallel_step(name):
    """The same batch through step_parallel (SIMD) and step_parallel_scalar: same bits."""
    kw = {**BASE, **CONFIGS[name]}
    envs = [HelicalGearVectorEnv(7, max_episode_steps=LIMIT, **kw) for _ in range(2)]
    envs[1]._core.simd = False
    outs = [e.reset(seed=3) for e in envs]
    _same(outs[0][0], outs[1][0], "reset obs")
    rng = np.random.default_rng(1)
    for _ in range(8):
        a = rng.uniform(-1, 1, (7, envs[0].single_action_space.shape[0]))
        got, want = envs[0].step(a), envs[1].step(a)
        for j in range(4):
            _same(got[j], want[j], j)
        _same_infos(got[4], want[4])
    for field in ("x", "y", "win", "z", "zpos", "prev", "t"):
        _same(getattr(envs[0].get_state(), field), getattr(envs[1].get_state(), field), field)


@native_only
def test_kpi_recording_steps_equal_the_single_env():
    """record_kpis (the scalar per-step KPI path inside step_parallel) == the single env."""
    kw = {**BASE, "plant": PLANT}
    native = HelicalGearVectorEnv(5, **kw)
    singles = [HelicalGearEnv(**kw) for _ in range(5)]
    native.reset(seed=9)
    for i, e in enumerate(singles):
        e.reset(seed=9 + i)
    native.record_kpis = True
    for e in singles:
        e.record_kpis = True
    for a in np.random.default_rng(2).uniform(-1, 1, (4, 5, 1)):
        obs, *_ = native.step(a)
        for i, e in enumerate(singles):
            _same(obs[i], e.step(a[i])[0], f"obs[{i}]")
    for i, e in enumerate(singles):
        assert native.kpis(i) == e.kpis()
        assert np.isfinite(native.kpis(i)["dte_rms"])


@pytest.mark.parametrize("twin", [False, True])
def test_simd_blocks_cover_each_trajectory_once_and_never_mix_tables(twin):
    rng = np.random.default_rng(0)
    n, n_tabs = 37, 3
    go = rng.random(n) < 0.7
    tab_index = rng.integers(n_tabs, size=n)
    traj, blocks = _simd_blocks(go, tab_index, n_tabs, twin)
    seen = []
    for start, n_live in blocks:
        assert 1 <= n_live <= dyn.LANES
        lanes = traj[start : start + n_live]
        assert len(set(tab_index[lanes >> 1].tolist())) == 1  # one mesh table per block
        seen.extend(lanes.tolist())
        if twin:  # an env's x and its twin y share a block (step_parallel needs it)
            assert sorted(lanes.tolist()) == sorted({2 * (t >> 1) + w for t in lanes
                                                     for w in (0, 1)})
    want = [2 * i + w for i in np.flatnonzero(go) for w in ((0, 1) if twin else (0,))]
    assert sorted(seen) == sorted(want)  # each live trajectory in exactly one lane
    assert len(blocks) == sum(-(-(int(np.sum(go & (tab_index == t))) * (1 + twin))
                                // dyn.LANES) for t in range(n_tabs))
