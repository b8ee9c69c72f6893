"""The rewards of the step core: the ``reward=`` options and their njit formulas.

``reward="dispersion"`` is the env's own reward (the dispersion `_post` computes);
``"lyapunov"`` the privileged twin-rate shaping (its constants here, its twin in the
core); ``"return"`` the observation-only period-p return residual of the points the
agent observed (`return_residual_nb`, `observed_residual`). `clip_finite` is how an
observation holds a point, shared by `gear_env.envs.step._post` and the residual.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from gear_env import dynamics as dyn
from gear_env.envs.config import OBS_CENTER, OBS_SCALE, POINT_BOUND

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


@njit(cache=True)
def clip_finite(x, bound):
    """X clipped into [-bound, bound], NaN read as bound (how an observation holds a point)."""
    if x != x:
        return bound
    if x > bound:
        return bound
    if x < -bound:
        return -bound
    return x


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
def observed_residual(win, snoise, snew, n_new, k_hist, sensed):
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
            z[r, 0] = np.float32(clip_finite((win[row, 0] + eps - c13) / s13, POINT_BOUND))
        else:
            z[r, 0] = np.float32(clip_finite((win[row, 0] - c13) / s13, POINT_BOUND))
            z[r, 1] = np.float32(clip_finite((win[row, 1] - c14) / s14, POINT_BOUND))
    return return_residual_nb(z)
