"""The njit step core of the two-stage envs: action → two-stage kernel → observation, reward.

One core serves the single env (`ts_step_serial`, a batch of one) and the vector env
(`ts_step_parallel`, a ``prange`` over sub-envs): both run `_ts_step_env` on row i.
Its three phases:

- the action mapping and the Δω noise are the single pair's ``step._pre`` (the same
  clipping, effort, Ω = ω0 (1 + max_det a), Δξ = max_damp (a + 1)/2 and noise models;
  it reads only the six action and noise fields of `TSStepConfig`), applied to the
  P·q stage-1 mesh periods of the step; the Δξ is then written, in stage-1 units, into
  the damped mesh's coefficient row ``stages[i, j, C_DXI]``;
- the kernel is ``gear_env.train_dynamics.advance_nb`` over the step's P common periods
  (each q = ``params.mesh1_periods`` stage-1 periods, from slot 0: a step always starts
  at θ1 ≡ 0 mod 2π q);
- `_ts_post`: the window of both meshes' Poincaré points, the dispersion, the
  observation, the reward and the flags.

Why a core of its own instead of the single pair's ``step._step_env``: that core is
built around the 14-state SIMD lanes of ``gear_env.dynamics`` (its blocks, its
(x13, x14) window, its twin of reward="lyapunov", its KPI accumulator at every RK4
step), and a two-stage variant inside it would change the single env's compiled code.
Here only ``_pre`` is shared, unchanged. No physics is here.

The dispersion of the train. Each mesh's lag ratios are the single env's
(``gear_env.analysis.indicators.period_ratios_nb`` on that mesh's raw (x, x') points of
the window, the analysis' defaults), R_a(p) and R_b(p); the train's D is

    D = min_{p = 1..16} max(R_a(p), R_b(p))

the lag at which the worse mesh repeats best: D = 0 exactly on a period-p orbit of the
train (both meshes repeat at lag p), and for one mesh alone it is the single env's D.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit, prange

from gear_env import train_dynamics as td
from gear_env.analysis.indicators import period_ratios_nb
from gear_env.envs import step as sc
from gear_env.envs.config import (
    D_MAX,
    DIVERGENCE_LIMIT,
    FLOOR,
    HINT_REL_TOL,
    HINT_TOL,
    MAX_PERIOD,
    POINT_BOUND,
)
from gear_env.params import C_DXI

# Observation scaling of the Poincaré points (x_a, x_a', x_b, x_b'), stage-1 units.
# Measured once with the default train (N = 128, ω = 0.50 .. 1.62 in steps of 0.02,
# variance 0, 200 common periods after a 300-period transient): x_a in [0.08, 1.32],
# x_a' in [-0.11, 0.52] (the single pair's ranges, so its centre and scale are kept),
# x_b in [0.84, 1.62], x_b' in [-0.09, 0.37] (mesh 2's backlash is ±1.25 here).
TS_OBS_CENTER = (0.75, 0.15, 1.25, 0.15)
TS_OBS_SCALE = (0.5, 0.5, 0.5, 0.5)
#: The window's columns: the state indices of x_a, x_a', x_b, x_b'.
TS_POINT_COLUMNS = (td.XA, td.XA_DOT, td.XB, td.XB_DOT)

#: The two-stage env's configuration, fixed for the core's life. The first six fields
#: are those ``step._pre`` reads (control ``mode``, ``max_det``, ``max_damp``, the noise
#: model); ``damped`` is the row of ``stages`` that the damping action writes (0: mesh
#: 1, 1: mesh 2) and ``dxi_scale`` its factor into stage-1 units (1, or ω_r for mesh
#: 2); ``tab`` the kernel's tables, ``n_steps`` N, ``q`` stage-1 periods per common
#: period, ``k_hist`` and ``n_win`` the observation and dispersion windows, then the
#: reward's effort weight and the episode length ``limit``.
TSStepConfig = namedtuple("TSStepConfig", (
    "mode", "max_det", "max_damp", "noise_mode", "rho", "q_ou", "damped", "dxi_scale",
    "tab", "n_steps", "q", "k_hist", "n_win", "effort_weight", "limit",
))
#: The batch's state (row i = env i): the 30-state ``x``, the clipped action ``a``, the
#: window ``win`` (L, 4), the observation, ω0 in force and observed, the step counter and
#: each episode's packed coefficients ``stages`` (2, NTS) and ``shafts`` (1, NSH).
TSStepState = namedtuple("TSStepState", (
    "x", "a", "win", "obs", "omega0", "omega0_n", "t", "stages", "shafts",
))
#: What a step writes per env: reward, flags, D, the period hint, divergence, effort,
#: Δξ (in the damped mesh's own units), the stage-1 periods' Ω and Δω (P·q each) and
#: ``status`` (0 ok, 1 non-finite action, 2 noise block used up).
TSStepOut = namedtuple("TSStepOut", (
    "rewards", "terminated", "truncated", "d", "period", "diverged", "effort", "dxi",
    "omegas", "delta", "status",
))
#: Scratch: the actions in, the step's common-period points (n, P, 30), the two meshes'
#: lag ratios (n, 2, MAX_PERIOD) and the empty per-step Ω's ``_pre`` takes (n, P·q, 0).
TSStepWork = namedtuple("TSStepWork", ("a_in", "pts", "ratios", "om_steps"))


@njit(cache=True)
def _clip_finite(x, bound):
    if x != x:
        return bound
    return min(max(x, -bound), bound)


@njit(cache=True)
def _ts_post(pts, win, obs, a, omega0_n, k_hist, n_win, ratios):
    """Append the step's common-period points to the window and fill the observation.

    Args:
        pts: (P, 30) the states at the ends of the step's common periods.
        win: (L, 4) raw (x_a, x_a', x_b, x_b') of the last L points, oldest first.
        obs: float32 observation, written in place (layout: ``TwoStageEnv``).
        a: The clipped action shown in the observation.
        omega0_n: ω0 as observed.
        k_hist: K, the points in the observation.
        n_win: Points of the dispersion window.
        ratios: (2, >= MAX_PERIOD) scratch, the lag ratios of mesh 1 and mesh 2.

    Returns:
        ``(D, period, diverged)``: the train's dispersion (module docstring) clipped to
        [0, D_MAX], its period hint (0 if none) and whether a state left |x| <= 1e3.
    """
    n_new = pts.shape[0]
    big_l = win.shape[0]
    diverged = False
    for k in range(n_new):
        for i in range(pts.shape[1]):
            if not abs(pts[k, i]) <= DIVERGENCE_LIMIT:  # also catches NaN
                diverged = True
    cols = TS_POINT_COLUMNS
    if n_new >= big_l:
        for j in range(big_l):
            for c in range(4):
                win[j, c] = pts[n_new - big_l + j, cols[c]]
    else:
        for j in range(big_l - n_new):
            for c in range(4):
                win[j, c] = win[j + n_new, c]
        for j in range(n_new):
            for c in range(4):
                win[big_l - n_new + j, c] = pts[j, cols[c]]
    window = win[big_l - n_win :]
    finite = True
    for j in range(n_win):
        for c in range(4):
            if not np.isfinite(window[j, c]):
                finite = False
    d = D_MAX
    period = 0
    if not (diverged or not finite):
        ra = ratios[0]
        rb = ratios[1]
        pmax = period_ratios_nb(window[:, 0:2], MAX_PERIOD, FLOOR, ra)
        period_ratios_nb(window[:, 2:4], MAX_PERIOD, FLOOR, rb)
        d = 0.0
        if pmax > 0:
            d = max(ra[0], rb[0])
            for p in range(1, pmax):
                r = max(ra[p], rb[p])
                if r < d:
                    d = r
            # The single env's recipe for the hint, on the lag-wise worse mesh.
            if d <= HINT_TOL:
                threshold = max(HINT_TOL, HINT_REL_TOL * d)
                for p in range(pmax):
                    if max(ra[p], rb[p]) <= threshold:
                        period = p + 1
                        break
        if not d <= D_MAX:
            d = D_MAX
        if d < 0.0:
            d = 0.0
    for j in range(k_hist):
        row = big_l - k_hist + j
        for c in range(4):
            obs[4 * j + c] = _clip_finite((win[row, c] - TS_OBS_CENTER[c]) / TS_OBS_SCALE[c],
                                          POINT_BOUND)
    n_act = a.shape[0]
    for i in range(n_act):
        obs[4 * k_hist + i] = a[i]
    obs[4 * k_hist + n_act] = omega0_n
    obs[4 * k_hist + n_act + 1] = d
    return d, period, diverged


@njit(cache=True)
def _ts_step_env(i, do_pre, cfg, st, noise, out, work):
    """THE two-stage env step of sub-env ``i``; row ``i`` is written only.

    ``step._pre`` (if ``do_pre``: action → Ω of the step's P·q stage-1 periods and Δξ;
    status 1 or 2 leaves row i unchanged), the Δξ into the damped mesh's row in stage-1
    units, ``train_dynamics.advance_nb`` over the step's common periods, `_ts_post`, the
    reward ``-D - effort_weight · effort`` and the flags.
    """
    if do_pre:
        stream = noise.z[i, : noise.zlen[i]]
        status, pos, eff, _, dx, pv = sc._pre(cfg, work.a_in[i], st.a[i], st.omega0[i],
                                              noise.sd[i], stream, noise.zpos[i],
                                              noise.prev[i], out.delta[i], out.omegas[i],
                                              work.om_steps[i], st.stages[i, cfg.damped])
        out.status[i] = status
        if status != 0:
            return
        noise.zpos[i] = pos
        noise.prev[i] = pv
        out.effort[i] = eff
        out.dxi[i] = dx
    # _pre wrote Δξ in the mesh's own units; the kernel reads stage-1 units.
    st.stages[i, cfg.damped, C_DXI] = out.dxi[i] * cfg.dxi_scale
    st.t[i] += 1
    n_common = work.pts.shape[1]
    td.advance_nb(st.x[i], out.omegas[i].reshape((n_common, cfg.q)), st.stages[i],
                  st.shafts[i, 0], cfg.tab, cfg.n_steps, 0, work.pts[i], 0)
    d, p, dv = _ts_post(work.pts[i], st.win[i], st.obs[i], st.a[i], st.omega0_n[i],
                        cfg.k_hist, cfg.n_win, work.ratios[i])
    out.d[i] = d
    out.period[i] = p
    out.diverged[i] = dv
    out.rewards[i] = -d - cfg.effort_weight * out.effort[i]
    out.terminated[i] = dv
    out.truncated[i] = st.t[i] >= cfg.limit


@njit(cache=True)
def ts_step_serial(run, do_pre, cfg, st, noise, out, work):
    """`_ts_step_env` over the sub-envs ``run``, one after another (the single env).

    ``cfg`` a `TSStepConfig`, ``st`` a `TSStepState`, ``noise`` a ``step.NoiseStream``,
    ``out`` a `TSStepOut`, ``work`` a `TSStepWork`. Returns ``(n_refill, n_bad)`` as
    ``step.step_serial`` does.
    """
    for i in range(run.shape[0]):
        if run[i]:
            _ts_step_env(i, do_pre, cfg, st, noise, out, work)
    return sc._count_status(run, do_pre, out.status)


@njit(cache=True, parallel=True)
def ts_step_parallel(run, do_pre, cfg, st, noise, out, work):
    """`_ts_step_env` over the sub-envs ``run`` in one parallel region (the vector env).

    Every write goes to row ``i``, so each sub-env's numbers are `ts_step_serial`'s.
    """
    for i in prange(run.shape[0]):
        if run[i]:
            _ts_step_env(i, do_pre, cfg, st, noise, out, work)
    return sc._count_status(run, do_pre, out.status)
