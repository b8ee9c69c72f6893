"""The njit step core of the helical-gear envs: action → kernel → observation, reward.

``_pre`` (action → Ω_k, Δξ, with the noise models in ``_noise``) and ``_post``
(Poincaré points → window, dispersion, observation) around the kernel call of
:mod:`gear_env.dynamics`; ``_step_pre``/``_step_post``/``_step_env`` for sub-env i of a
batch; the loops over a batch (`step_serial`, `step_parallel_scalar`, `step_parallel`
on the SIMD kernel) and the warm-up (`warmup_batch`). No physics is here.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit, prange, typeof
from numba.core.typing.typeof import Purpose

from gear_env import dynamics as dyn
from gear_env.analysis.indicators import period_ratios_nb
from gear_env.envs import step_io as sio
from gear_env.envs.config import (
    D_MAX,
    DIVERGENCE_LIMIT,
    FLOOR,
    HINT_REL_TOL,
    HINT_TOL,
    MAX_PERIOD,
    OBS_CENTER,
    OBS_SCALE,
    POINT_BOUND,
)
from gear_env.noise import MIN_FREQUENCY_FRACTION, ou_next_nb

# ----------------------------------------------------------------------------------
# The named inputs of the step core: the arrays and numbers it reads and writes, by role
# ----------------------------------------------------------------------------------

#: The env's configuration, fixed for the core's life: the action mapping (control
#: ``mode`` 0 frequency / 1 damping / 2 both, ``max_det``, ``max_damp``), the noise
#: model (``noise_mode``, ``rho``, ``q_ou``: `EnvConfig.noise_args`), the mesh tables
#: ``tabs`` (one per stiffness mode) and RK4 steps per period ``n_steps``, the
#: observation (``k_hist`` points, dispersion window ``n_win``, ``sensed``: observe="x13"),
#: the reward (``effort_weight``; ``reward_mode`` 0 dispersion / 1 lyapunov / 2 return,
#: ``lyap_weight``) and the episode length ``limit``.
StepConfig = namedtuple("StepConfig", (
    "mode", "max_det", "max_damp", "noise_mode", "rho", "q_ou", "tabs", "n_steps",
    "k_hist", "n_win", "sensed", "effort_weight", "reward_mode", "lyap_weight", "limit",
))
#: The state of the batch the step advances (`EnvState`'s arrays, row i = env i): the
#: model state ``x`` and its twin ``y``, the clipped action ``a``, the Poincaré window
#: ``win``, the observation ``obs`` (observe="x13": the full one, `sense` reads it),
#: ω0 in force and observed, the step counter ``t``, the packed coefficients ``coef``
#: and mesh-table row ``tab_index`` of each episode, the KPI sums ``kpi`` and the
#: sensor noise ``snoise`` of the K readings of the last observation (observe="x13").
StepState = namedtuple("StepState", (
    "x", "y", "a", "win", "obs", "omega0", "omega0_n", "t", "coef", "tab_index", "kpi",
    "snoise",
))
#: The Δω stream of each env: the normals read ahead ``z`` (``zlen`` valid, ``zpos``
#: next), √variance ``sd`` and the last Δω ``prev`` of noise="ou".
NoiseStream = namedtuple("NoiseStream", ("z", "zlen", "zpos", "sd", "prev"))
#: What a step writes per env: the reward and episode-end flags, D, the period hint,
#: divergence, the twin's rate, the effort and Δξ of the action, the periods' Ω_k, Δω_k
#: and (noise="iid-step") every RK4 step's Ω, and ``status`` (0 ok, 1 non-finite
#: action, 2 noise block used up).
StepOut = namedtuple("StepOut", (
    "rewards", "terminated", "truncated", "d", "period", "diverged", "rate", "effort",
    "dxi", "omegas", "delta", "om_steps", "status",
))
#: The core's scratch: the actions in ``a_in``, the step's Poincaré points of x and of
#: the twin (``pts``, ``ypts``), a row of lag ratios per env (``ratios``) and the
#: sensor noise of the step's new x13 readings (``snew``, (n, min(P, K)); observe="x13",
#: drawn by `Core.step` before the core runs).
StepWork = namedtuple("StepWork", ("a_in", "pts", "ypts", "ratios", "snew"))


def entry_point(fn, args: tuple):
    """The compiled entry point of the njit function ``fn`` for the types of ``args``.

    Calling it runs ``fn(*args)`` without numba's per-call type dispatch, which for the
    five named tuples of a step costs more than the step's own Python side (~6 µs on
    this machine, measured). Valid for arguments of exactly these types: `Core` keeps
    one per step function, its arrays and numbers keep their types for its life.
    ``fn`` itself if it is not a numba dispatcher (e.g. a test's wrapper).
    """
    overloads = getattr(fn, "overloads", None)
    if overloads is None:
        return fn
    sig = tuple(typeof(a, Purpose.argument) for a in args)
    if sig not in overloads:
        fn.compile(sig)  # from numba's cache when it holds it (cache=True)
    return overloads[sig].entry_point


# ----------------------------------------------------------------------------------
# njit helpers around the kernel call
# ----------------------------------------------------------------------------------


@njit(cache=True)
def _pre(cfg, a_in, a, omega0, sd, z, pos, prev, delta, omegas, om_steps, coef):
    """Action → clipped action, Ω_k of the step's periods and Δξ (in place).

    ``cfg`` is the `StepConfig`; the rest are env i's rows (``z`` its valid stream).
    Returns ``(status, pos, effort, omega_cmd, dxi, prev)``; status 0 is ok, 1 a
    non-finite action, 2 an exhausted noise block (nothing consumed: refill and call
    again). The noise models other than "iid-period" are `_noise`.
    """
    mode, max_det, max_damp = cfg.mode, cfg.max_det, cfg.max_damp
    noise_mode, rho, q_ou = cfg.noise_mode, cfg.rho, cfg.q_ou
    c_dxi = dyn.C_DXI
    n_act = a_in.shape[0]
    for i in range(n_act):
        if not np.isfinite(a_in[i]):
            return 1, pos, 0.0, 0.0, 0.0, prev
    for i in range(n_act):
        x = a_in[i]
        a[i] = -1.0 if x < -1.0 else (1.0 if x > 1.0 else x)
    omega_cmd = omega0
    dxi = 0.0
    effort = 0.0
    if mode == 0 or mode == 2:
        omega_cmd = omega0 * (1.0 + max_det * a[0])
        effort += a[0] * a[0]
    if mode == 1 or mode == 2:
        u = 0.5 * (a[n_act - 1] + 1.0)
        dxi = max_damp * u
        effort += u * u
    effort /= n_act
    n = omegas.shape[0]
    if noise_mode != 0:
        st, pos, prev = _noise(noise_mode, sd, z, pos, prev, rho, q_ou, omega_cmd, delta,
                               omegas, om_steps)
        if st != 0:
            return st, pos, effort, omega_cmd, dxi, prev
        coef[c_dxi] = dxi
        return 0, pos, effort, omega_cmd, dxi, prev
    if sd > 0.0:
        # noise.py: Δω ~ N(0, sd²), a draw with Ω < 0.05 ω is skipped for the next one.
        floor = (MIN_FREQUENCY_FRACTION - 1.0) * omega_cmd
        p = pos
        m = z.shape[0]
        k = 0
        while k < n:
            if p >= m:
                return 2, pos, effort, omega_cmd, dxi, prev
            d = z[p]
            p += 1
            if d >= floor:
                delta[k] = d
                k += 1
        pos = p
    else:
        for k in range(n):
            delta[k] = 0.0
    for k in range(n):
        omegas[k] = omega_cmd + delta[k]
    coef[c_dxi] = dxi
    return 0, pos, effort, omega_cmd, dxi, prev


@njit(cache=True)
def _noise(noise_mode, sd, z, pos, prev, rho, q_ou, omega_cmd, delta, omegas, om_steps):
    """The Δω of the step's periods under noise="iid-step" (1) or "ou" (2), in place.

    Returns ``(status, pos, prev)`` (status 2: block used up, nothing consumed).
    "iid-step": the P × N step Δω's in order, each the next N(0, sd²) draw of ``z`` at
    or above the floor (as noise.py's ``draw_delta_omega(..., noise="iid-step")``) into
    ``om_steps`` (P, N) as Ω = ω_cmd + Δω; ``omegas[k]`` is period k's effective
    frequency 2π / duration = N / Σ_s 1/Ω_s, ``delta[k]`` = that − ω_cmd. "ou": per
    period ``noise.ou_next_nb`` on the standard normals ``z`` (ρ, a = sd·q), ``prev``
    the previous period's Δω (NaN: stationary start).
    """
    n = omegas.shape[0]
    floor = (MIN_FREQUENCY_FRACTION - 1.0) * omega_cmd
    if sd == 0.0:
        for k in range(n):
            delta[k] = 0.0
            omegas[k] = omega_cmd
            for j in range(om_steps.shape[1]):
                om_steps[k, j] = omega_cmd
        return 0, pos, prev
    p = pos
    if noise_mode == 1:
        m = z.shape[0]
        n_sub = om_steps.shape[1]
        for k in range(n):
            for j in range(n_sub):
                while True:
                    if p >= m:
                        return 2, pos, prev
                    d = z[p]
                    p += 1
                    if d >= floor:
                        break
                om_steps[k, j] = omega_cmd + d
        for k in range(n):
            inv = 0.0
            for j in range(n_sub):
                inv += 1.0 / om_steps[k, j]
            omegas[k] = n_sub / inv
            delta[k] = omegas[k] - omega_cmd
        return 0, p, prev
    a = sd * q_ou
    pr = prev
    for k in range(n):
        d, p = ou_next_nb(z, p, pr, rho, a, sd, floor)
        if math.isnan(d):
            return 2, pos, prev
        delta[k] = d
        pr = d
    for k in range(n):
        omegas[k] = omega_cmd + delta[k]
    return 0, p, pr


@njit(cache=True)
def _clip_finite(x, bound):
    if x != x:
        return bound
    if x > bound:
        return bound
    if x < -bound:
        return -bound
    return x


@njit(cache=True)
def _post(pts, win, obs, a, omega0_n, k_hist, n_win, ratios):
    """Append the step's Poincaré points to the window and fill the observation.

    The dispersion takes the analysis' defaults (periods up to MAX_PERIOD, floor FLOOR),
    a period reads only where D <= HINT_TOL, and the points are scaled by OBS_CENTER
    and OBS_SCALE.

    Args:
        pts: (P, 14) Poincaré points of this step (kernel output).
        win: (L, 2) raw (x13, x14) of the last L points, oldest first; shifted in place.
        obs: float32 observation, written in place.
        a: The clipped action shown in the observation.
        omega0_n: ω0 as observed (`omega0_obs`).
        k_hist: K, the points in the observation.
        n_win: Points of the dispersion window (the last ``n_win`` of ``win``).
        ratios: float64 scratch of length >= MAX_PERIOD (the lag ratios).

    Returns:
        ``(D, period, diverged)``: dispersion clipped to [0, D_MAX], best period (0 if
        none) and whether the state left the finite region |x| <= 1e3.
    """
    max_period, floor, tol = MAX_PERIOD, FLOOR, HINT_TOL
    c13, c14, s13, s14 = OBS_CENTER[0], OBS_CENTER[1], OBS_SCALE[0], OBS_SCALE[1]
    n_new = pts.shape[0]
    big_l = win.shape[0]
    diverged = False
    for k in range(n_new):
        for i in range(pts.shape[1]):
            if not abs(pts[k, i]) <= DIVERGENCE_LIMIT:  # also catches NaN
                diverged = True
    if n_new >= big_l:
        for j in range(big_l):
            win[j, 0] = pts[n_new - big_l + j, 12]
            win[j, 1] = pts[n_new - big_l + j, 13]
    else:
        for j in range(big_l - n_new):
            win[j, 0] = win[j + n_new, 0]
            win[j, 1] = win[j + n_new, 1]
        for j in range(n_new):
            win[big_l - n_new + j, 0] = pts[j, 12]
            win[big_l - n_new + j, 1] = pts[j, 13]
    window = win[big_l - n_win :]
    finite = True
    for j in range(n_win):
        if not (np.isfinite(window[j, 0]) and np.isfinite(window[j, 1])):
            finite = False
    if diverged or not finite:
        d = D_MAX
        period = 0
    else:
        # One pass of the analysis' lag ratios gives both numbers, exactly as
        # dispersion_nb (the minimum ratio) and best_period_nb(tol, HINT_REL_TOL) (the
        # first lag within max(tol, rel_tol * minimum)) compute them from the same
        # ratios; tests/test_env_episode.py checks the equality bit for bit.
        pmax = period_ratios_nb(window, max_period, floor, ratios)
        d = 0.0
        period = 0
        if pmax > 0:
            d = ratios[0]
            for p in range(1, pmax):
                if ratios[p] < d:
                    d = ratios[p]
            # A period only where D itself is small; within that, the smallest lag
            # close to the best one (the analysis' recipe for noisy periodic orbits).
            if d <= tol:
                threshold = max(tol, HINT_REL_TOL * d)
                for p in range(pmax):
                    if ratios[p] <= threshold:
                        period = p + 1
                        break
        if not d <= D_MAX:
            d = D_MAX
        if d < 0.0:
            d = 0.0
    for j in range(k_hist):
        row = big_l - k_hist + j
        obs[2 * j] = _clip_finite((win[row, 0] - c13) / s13, POINT_BOUND)
        obs[2 * j + 1] = _clip_finite((win[row, 1] - c14) / s14, POINT_BOUND)
    n_act = a.shape[0]
    for i in range(n_act):
        obs[2 * k_hist + i] = a[i]
    obs[2 * k_hist + n_act] = omega0_n
    obs[2 * k_hist + n_act + 1] = d
    return d, period, diverged


# ----------------------------------------------------------------------------------
# The step core: one njit function advances sub-env i of a batch of EnvStates
# ----------------------------------------------------------------------------------

#: ``reward=`` options and the integer the core reads.
REWARDS = ("dispersion", "lyapunov", "return")
#: reward="return": the longest return period p compared (lags 1 .. 8, the default
#: history's K = 8 points plus the newest one).
RETURN_MAX_PERIOD = 8
# The privileged twin-rate shaping (reward="lyapunov"): twin separation d0 (as
# gear_env.analysis.lyapunov) and the bound of |log(d/d0)| per step, so that a kernel
# blow-up cannot dominate the return (the values of agents.rewards.LyapunovReward).
LYAP_D0 = 1e-8
LYAP_RATE_CLIP = 2.0
#: Unit direction of the first twin separation (all 14 states alike).
LYAP_DIR = 1.0 / np.sqrt(dyn.N_STATE)
#: Columns of ``EnvState.kpi``: elapsed τ, ∫x13, ∫x13², τ with |x13| <= b, τ with
#: x13 < -b, and max |F_mesh| (see `_kpi_periods`).
KPI_T, KPI_S1, KPI_S2, KPI_LOSS, KPI_BACK, KPI_PEAK = range(6)
N_KPI = 6


@njit(cache=True)
def return_residual_nb(z):
    """The period-p return residual of observed points: min over p of |z_new - z_new-p|.

    Args:
        z: (M, d) float64 observed points, oldest first, M >= 2 (``reward="return"``
            passes the newest min(RETURN_MAX_PERIOD, K + P - 1) + 1 of them).

    Returns:
        ``min_{p = 1 .. M-1} ||z[M-1] - z[M-1-p]||_2`` (Euclidean over the d
        coordinates): exactly 0 when the newest point repeats one p <= M-1 steps back.
    """
    m, n_dim = z.shape
    best = np.inf
    for p in range(1, m):
        s2 = 0.0
        for j in range(n_dim):
            dz = z[m - 1, j] - z[m - 1 - p, j]
            s2 += dz * dz
        if s2 < best:
            best = s2
    return np.sqrt(best)


@njit(cache=True)
def _observed_residual(win, snoise, snew, n_new, k_hist, sensed):
    """`return_residual_nb` of the points the agent observed, from env i's rows.

    The newest ``m = min(RETURN_MAX_PERIOD, K + n_new - 1) + 1`` Poincaré points of the
    window ``win`` (after `_post` appended the step's ``n_new`` points), scaled as the
    observation scales them (OBS_CENTER, OBS_SCALE, clipped to ±POINT_BOUND, NaN read
    as POINT_BOUND) and rounded to float32 as the observation holds them: (x13, x14)
    for observe="full"; for observe="x13" (``sensed``) x13 plus its sensor noise, the
    step's new readings' from ``snew`` and the older ones' from ``snoise`` (the last
    observation's K readings), exactly `state.sense`'s readings. These are the points
    of the agent's last two observations (n_new <= K, checked at construction).
    """
    c13, c14, s13, s14 = OBS_CENTER[0], OBS_CENTER[1], OBS_SCALE[0], OBS_SCALE[1]
    m = min(RETURN_MAX_PERIOD, k_hist + n_new - 1) + 1
    big_l = win.shape[0]
    n_dim = 1 if sensed else 2
    z = np.empty((m, n_dim))
    for r in range(m):
        back = m - 1 - r  # 0 is the newest point
        row = big_l - 1 - back
        if sensed:
            eps = snew[n_new - 1 - back] if back < n_new else snoise[k_hist - 1 - (back - n_new)]
            z[r, 0] = np.float32(_clip_finite((win[row, 0] + eps - c13) / s13, POINT_BOUND))
        else:
            z[r, 0] = np.float32(_clip_finite((win[row, 0] - c13) / s13, POINT_BOUND))
            z[r, 1] = np.float32(_clip_finite((win[row, 1] - c14) / s14, POINT_BOUND))
    return return_residual_nb(z)


@njit(cache=True)
def _kpi_periods(x, omegas, om_steps, c, tab, n_steps, out, kpi):
    """`dyn.advance_nb` with a KPI accumulator at every RK4 step (same steps, same bits).

    The kernel's per-step building block ``_rk4_steps`` is called one step at a time
    (as ``dynamics._time_history`` does), so ``x`` and ``out`` equal ``advance_nb``'s
    bit for bit. After every step (time step h = 2π / (Ω N)) it adds h, h x13, h x13²,
    h [|x13| <= b] (teeth apart), h [x13 < -b] (back-side contact), and keeps the
    largest |F| of the mesh force F = k71 κ(θ) f(x13) + 2 (ξ71 + Δξ) x14 (MODEL.md: the
    elastic and damping force of the mesh in the x14 equation, both taken positive
    when the drive flanks are compressed).
    """
    b = c[dyn.C_B]
    k71 = c[dyn.C_K1 + 6]
    xi71 = c[dyn.C_XI1 + 6] + c[dyn.C_DXI]
    per_step = om_steps.shape[1] > 0  # noise="iid-step": Ω (and h) of each RK4 step
    for k in range(omegas.shape[0]):
        for s in range(n_steps):
            om = om_steps[k, s] if per_step else omegas[k]
            h = dyn.TWO_PI / (om * n_steps)
            dyn._rk4_steps(x, c, tab, om, n_steps, s, s + 1)
            q = x[12]
            if q > b:
                f = q - b
            elif q < -b:
                f = q + b
                kpi[KPI_BACK] += h
            else:
                f = 0.0
                kpi[KPI_LOSS] += h
            force = abs(k71 * tab[2 * s + 2, dyn.T_KAPPA] * f + 2.0 * xi71 * x[13])
            if force > kpi[KPI_PEAK] or force != force:
                kpi[KPI_PEAK] = force
            kpi[KPI_T] += h
            kpi[KPI_S1] += h * q
            kpi[KPI_S2] += h * q * q
        for i in range(dyn.N_STATE):
            out[k, i] = x[i]


@njit(cache=True)
def _advance_env(x, omegas, om_steps, c, tab, n_steps, out):
    # The kernel over the step's periods: per-period Ω, or (iid-step) Ω per RK4 step.
    if om_steps.shape[1] > 0:
        dyn._advance_steps(x, om_steps, c, tab, n_steps, out, 0)
    else:
        dyn.advance_nb(x, omegas, c, tab, n_steps, out, 0)


@njit(cache=True)
def _step_pre(i, do_pre, cfg, io):
    """The first part of sub-env i's step: action → Ω_k and Δξ (`_pre`, if ``do_pre``).

    Returns True if env i advances this step (then ``t[i]`` counts it); False if its
    action is not finite (status 1) or its noise block ran out (status 2): then nothing
    of row i changed. ``io`` is the `step_io.PreIO` of the step's inputs.
    """
    if do_pre:
        stream = io.z[i, : io.zlen[i]]
        status, pos, eff, _, dx, pv = _pre(cfg, io.a_in[i], io.a[i], io.omega0[i], io.sd[i],
                                           stream, io.zpos[i], io.prev[i], io.delta[i],
                                           io.omegas[i], io.om_steps[i], io.coef[i])
        io.status[i] = status
        if status != 0:
            return False
        io.zpos[i] = pos
        io.prev[i] = pv
        io.effort[i] = eff
        io.dxi[i] = dx
    io.t[i] += 1
    return True


@njit(cache=True)
def _step_post(i, cfg, io):
    """The last part of sub-env i's step, after the kernel advanced ``x[i]`` (and ``y[i]``).

    The window/dispersion/observation (`_post` on the step's points ``io.pts[i]``),
    the reward (with reward="lyapunov" the rate of the twin ``y[i]``, then its
    renormalisation; with reward="return" `_observed_residual` in place of D) and the
    episode-end flags. ``io`` is the `step_io.PostIO` of the inputs.
    """
    x, y = io.x, io.y
    d, p, dv = _post(io.pts[i], io.win[i], io.obs[i], io.a[i], io.omega0_n[i], cfg.k_hist,
                     cfg.n_win, io.ratios[i])
    io.d[i] = d
    io.period[i] = p
    io.diverged[i] = dv
    r = -d - cfg.effort_weight * io.effort[i]
    if cfg.reward_mode == 1:
        # agents.rewards.LyapunovReward's shaping, on a twin y = x + d0 e carried in the
        # state: the local rate log(|y - x| / d0) over the step, then renormalised.
        s2 = 0.0
        for j in range(dyn.N_STATE):
            s2 += (y[i, j] - x[i, j]) ** 2
        dist = np.sqrt(s2)
        rate = LYAP_RATE_CLIP
        if dist > 0.0 and np.isfinite(dist):
            rate = np.log(dist / LYAP_D0)
        if not np.isfinite(rate):
            rate = LYAP_RATE_CLIP
        rate = min(max(rate, -LYAP_RATE_CLIP), LYAP_RATE_CLIP)
        io.rate[i] = rate
        r = r - cfg.lyap_weight * rate
        if dist > 0.0:
            scale = LYAP_D0 / dist
            for j in range(dyn.N_STATE):
                y[i, j] = x[i, j] + (y[i, j] - x[i, j]) * scale
        else:
            for j in range(dyn.N_STATE):
                y[i, j] = x[i, j] + LYAP_D0 * LYAP_DIR
    elif cfg.reward_mode == 2:
        # reward="return": the observation-only return residual replaces D.
        r = -_observed_residual(io.win[i], io.snoise[i], io.snew[i], io.pts[i].shape[0],
                                cfg.k_hist, cfg.sensed) - cfg.effort_weight * io.effort[i]
    io.rewards[i] = r
    io.terminated[i] = dv
    t_now = io.t[i]
    io.truncated[i] = t_now >= cfg.limit


@njit(cache=True)
def _step_env(i, do_pre, kpi_on, cfg, pre, post, kern):
    """THE env step of sub-env ``i`` on the scalar kernel; row ``i`` is written only.

    `_step_pre` (action → Ω_k and Δξ; status 2 = noise block exhausted, then nothing
    changed), the kernel over the step's periods for ``x[i]`` (``dyn.advance_nb``, or
    `_kpi_periods` when ``kpi_on``) and the twin ``y[i]`` of reward="lyapunov", then
    `_step_post` (window, dispersion, observation, reward, flags). The single env calls
    it for its batch of one (`step_serial`); the vector env's `step_parallel` runs the
    same `_step_pre` and `_step_post` around the SIMD kernel (and this function when
    KPIs are recorded). The step counter ``t[i]`` counts the steps that advanced.
    ``pre``, ``post``, ``kern``: the `step_io.PreIO`, `step_io.PostIO` and `step_io.KernelIO` of the inputs.
    """
    if not _step_pre(i, do_pre, cfg, pre):
        return
    k = kern
    tab = cfg.tabs[k.tab_index[i]]
    if kpi_on:
        _kpi_periods(k.x[i], k.omegas[i], k.om_steps[i], k.coef[i], tab, cfg.n_steps, k.pts[i],
                     k.kpi[i])
    else:
        _advance_env(k.x[i], k.omegas[i], k.om_steps[i], k.coef[i], tab, cfg.n_steps, k.pts[i])
    if cfg.reward_mode == 1:
        _advance_env(k.y[i], k.omegas[i], k.om_steps[i], k.coef[i], tab, cfg.n_steps,
                     k.ypts[i])
    _step_post(i, cfg, post)


@njit(cache=True)
def step_serial(run, do_pre, kpi_on, cfg, st, noise, out, work):
    """`_step_env` over the sub-envs ``run``, one after another (the single env).

    The inputs by role: ``cfg`` a `StepConfig`, ``st`` a `StepState`, ``noise`` a
    `NoiseStream`, ``out`` a `StepOut`, ``work`` a `StepWork` (`Core.run` builds them);
    ``do_pre``: map the actions (False: `Core.draw` did, after a refill); ``kpi_on``:
    accumulate the physical KPIs.

    Returns:
        ``(n_refill, n_bad)``: envs whose noise block ran out (not advanced: refill,
        `_pre` and call again without ``do_pre``) and envs with a non-finite action
        (not advanced, nothing changed).
    """
    pre = sio.pre_io(st, noise, out, work)  # each phase's arrays (step_io), once per call
    post = sio.post_io(st, out, work)
    kern = sio.kernel_io(st, out, work)
    for i in range(run.shape[0]):
        if run[i]:
            _step_env(i, do_pre, kpi_on, cfg, pre, post, kern)
    return _count_status(run, do_pre, out.status)


@njit(cache=True)
def _count_status(run, do_pre, status):
    n_refill = 0
    n_bad = 0
    if do_pre:
        for i in range(run.shape[0]):
            if run[i]:
                if status[i] == 2:
                    n_refill += 1
                elif status[i] == 1:
                    n_bad += 1
    return n_refill, n_bad


@njit(cache=True, parallel=True)
def step_parallel_scalar(run, do_pre, kpi_on, cfg, st, noise, out, work):
    """`_step_env` over the sub-envs ``run`` in one parallel region (scalar kernel per env).

    The vector env's path while KPIs are recorded (`_kpi_periods` needs every RK4 step
    of one trajectory), and the pre-SIMD step kept for the benchmark (``Core.simd =
    False``). Every write goes to row ``i``: each sub-env's numbers are `step_serial`'s
    (same arguments).
    """
    pre = sio.pre_io(st, noise, out, work)
    post = sio.post_io(st, out, work)
    kern = sio.kernel_io(st, out, work)
    for i in prange(run.shape[0]):
        if run[i]:
            _step_env(i, do_pre, kpi_on, cfg, pre, post, kern)
    return _count_status(run, do_pre, out.status)


@njit(cache=True)
def _simd_blocks(go, tab_index, n_tabs, twin):
    """The SIMD blocks of the trajectories to advance: the rows ``go``, grouped by table.

    A trajectory is ``2 i`` (env i's state x) or ``2 i + 1`` (its twin y, if ``twin``).
    Trajectories are listed table by table (the lanes of a block must read one mesh
    table), env i's x and y side by side (they share coefficients, so a block of them
    takes the uniform-coefficient loop whenever its envs' rows agree). A group starts a
    new block and an env's two entries sit at an even offset in it, so an env's x and y
    always fall in the same block (`step_parallel` steps a whole env per block).

    Returns:
        ``(traj, blocks)``: the trajectory list and (n_blocks, 2) ``(start, n_live)``
        into it; a block's lanes n_live..LANES-1 are padding (copies of its first lane).
    """
    n = go.shape[0]
    per_env = 2 if twin else 1
    traj = np.empty(n * per_env, dtype=np.int64)
    blocks = np.empty((n * per_env // dyn.LANES + n_tabs, 2), dtype=np.int64)
    m = 0
    nb = 0
    for tb in range(n_tabs):
        g0 = m
        for i in range(n):
            if go[i] and tab_index[i] == tb:
                traj[m] = 2 * i
                m += 1
                if twin:
                    traj[m] = 2 * i + 1
                    m += 1
        for s in range(g0, m, dyn.LANES):
            blocks[nb, 0] = s
            blocks[nb, 1] = min(dyn.LANES, m - s)
            nb += 1
    return traj, blocks[:nb]


@njit(cache=True)
def _advance_block(block, x, y, omegas, om_steps, coef, tabs, tab_index, n_steps, pts, ypts):
    """The SIMD kernel over the step's periods for one block of `_simd_blocks`.

    ``block``: the block's live trajectories (at most LANES; the lanes past them are
    padding, copies of its first lane). Lane q holds trajectory ``block[q]`` (env i =
    block[q] // 2: x[i], or y[i] for an odd entry) with env i's coefficients and Ω's;
    every lane is bit-identical to `_advance_env` on that row alone
    (`dyn.lanes_period_nb`). Writes the points of x to ``pts[i]``, of y to
    ``ypts[i]``, and the final states to ``x[i]``, ``y[i]``.
    """
    n_live = block.shape[0]
    w = np.empty(dyn.W_SIZE)
    rows = np.empty(dyn.LANES, dtype=np.int64)
    for q in range(dyn.LANES):
        tr = block[q] if q < n_live else block[0]
        i = tr >> 1
        rows[q] = i
        if tr & 1:
            dyn.set_lane_state_nb(w, q, y[i])
        else:
            dyn.set_lane_state_nb(w, q, x[i])
        dyn.set_lane_coefs_nb(w, q, coef[i])
    uniform = dyn.lanes_share_coefs_nb(w)
    tab = tabs[tab_index[rows[0]]]
    per_step = om_steps.shape[2] > 0  # noise="iid-step": one Ω per RK4 step
    for k in range(omegas.shape[1]):
        if per_step:
            dyn.lanes_period_nb(w, tab, n_steps, om_steps, rows, k, uniform)
        else:
            dyn.lanes_period_nb(w, tab, n_steps, omegas, rows, k, uniform)
        for q in range(n_live):
            tr = block[q]
            if tr & 1:
                dyn.get_lane_state_nb(w, q, ypts[tr >> 1, k])
            else:
                dyn.get_lane_state_nb(w, q, pts[tr >> 1, k])
    for q in range(n_live):
        tr = block[q]
        if tr & 1:
            dyn.get_lane_state_nb(w, q, y[tr >> 1])
        else:
            dyn.get_lane_state_nb(w, q, x[tr >> 1])


@njit(cache=True, parallel=True)
def step_parallel(run, do_pre, kpi_on, cfg, st, noise, out, work):
    """The vector env's step of the sub-envs ``run``: per-env code around the SIMD kernel.

    The arguments are `step_serial`'s. One ``prange`` over SIMD blocks (`_simd_blocks`:
    the envs ``run``, grouped by mesh table; for reward="lyapunov" env i's x and twin y
    are lanes of the same block). A block runs `_step_pre` for its envs, the SIMD
    kernel (`_advance_block`) on the lanes of the envs that advance, then `_step_post`
    for those envs: the functions `_step_env` runs, and every lane is bit-identical to
    the scalar kernel, so each sub-env's numbers are those of `step_serial`, bit for
    bit. One parallel region per step, not one per phase: each region's fork and join
    costs ~0.1 - 0.3 ms on a shared 2-core machine (gear_env/__init__.py). While KPIs
    are recorded (``kpi_on``, evaluation) it is `step_parallel_scalar`'s loop.
    """
    n = run.shape[0]
    pre = sio.pre_io(st, noise, out, work)
    post = sio.post_io(st, out, work)
    if kpi_on:
        kern = sio.kernel_io(st, out, work)
        for i in prange(n):
            if run[i]:
                _step_env(i, do_pre, kpi_on, cfg, pre, post, kern)
        return _count_status(run, do_pre, out.status)
    # The kernel's arrays as locals of this function, not fields of a `KernelIO` read in
    # the loop body: read there they cost 11 % of a step at 1024 envs on 1 thread
    # (252k against 284k env-steps/s, ASLR off, benchmarks/bench_env_compare.py); as
    # locals the step is as fast as before the named tuples (283k).
    tabs, n_steps = cfg.tabs, cfg.n_steps
    x, y, coef, tab_index = st.x, st.y, st.coef, st.tab_index
    omegas, om_steps, pts, ypts = out.omegas, out.om_steps, work.pts, work.ypts
    traj, blocks = _simd_blocks(run, tab_index, tabs.shape[0], cfg.reward_mode == 1)
    for b in prange(blocks.shape[0]):
        start = blocks[b, 0]
        lanes = np.empty(dyn.LANES, dtype=np.int64)
        n_live = 0
        ok = False
        for q in range(blocks[b, 1]):
            tr = traj[start + q]
            if tr & 1 == 0:  # env i's x; its twin y (if any) is the next entry
                ok = _step_pre(tr >> 1, do_pre, cfg, pre)
            if ok:
                lanes[n_live] = tr
                n_live += 1
        if n_live == 0:
            continue
        _advance_block(lanes[:n_live], x, y, omegas, om_steps, coef, tabs, tab_index, n_steps,
                       pts, ypts)
        for q in range(n_live):
            tr = lanes[q]
            if tr & 1 == 0:
                _step_post(tr >> 1, cfg, post)
    return _count_status(run, do_pre, out.status)


@njit(cache=True, parallel=True)
def warmup_batch(xs, omegas, coefs, tabs, tab_index, n_steps, out, om_steps):
    """``dyn.advance_batch`` with a per-episode mesh table ``tabs[tab_index[j]]``.

    ``om_steps`` (m, W, N) are the step Ω's of noise="iid-step", else (m, W, 0). From
    `dyn.LANES` episodes on, the SIMD blocks of the vector step (`_simd_blocks`,
    `_advance_block`: grouped by table, same bits); fewer run the scalar kernel each
    (a single env's reset would fill one lane of four).
    """
    m = xs.shape[0]
    if m < dyn.LANES:
        for j in prange(m):
            _advance_env(xs[j], omegas[j], om_steps[j], coefs[j], tabs[tab_index[j]],
                         n_steps, out[j])
        return
    traj, blocks = _simd_blocks(np.ones(m, dtype=np.bool_), tab_index, tabs.shape[0], False)
    for b in prange(blocks.shape[0]):
        start = blocks[b, 0]
        _advance_block(traj[start : start + blocks[b, 1]], xs, xs, omegas, om_steps, coefs,
                       tabs, tab_index, n_steps, out, out)
