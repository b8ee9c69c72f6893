"""The physics kernel: the one right-hand side of the model and its RK4 mesh-period map.

Everything that integrates the gear (the analysis, the env, the vector env, the
benchmarks' reference solvers) calls the functions in this module. The equations are
those of ``MODEL.md``, in nondimensional time τ = ω_n t, with the state
``x = (X1, X1', Y1, Y1', Z1, Z1', X2, X2', Y2, Y2', Z2, Z2', x_n, x_n')``:

    f(x)  = backlash: x − b (x > b), 0 (|x| ≤ b), x + b (x < −b), i.e. x − clamp(x, −b, b)
    M_i   = 2 ξ_i2 x14 + k_i2 κ(θ) f(x13)                    i = 1..7
    x2'   = −2ξ11 x2  − k11 x1  − μ λ(θ) M_1
    x4'   = −2ξ21 x4  − k21 x3  − M_2
    x6'   = −2ξ31 x6  − k31 x5  + M_3
    x8'   = −2ξ41 x8  − k41 x7  + μ λ(θ) M_4
    x10'  = −2ξ51 x10 − k51 x9  + M_5
    x12'  = −2ξ61 x12 − k61 x11 − M_6
    x14'  = x4' − x10' − 2(ξ71 + Δξ) x14 − k71 κ(θ) f(x13) + f_at Ω² cos(θ + φ) + f_m − μ Λ(θ) M_7

and x_{2i−1}' = x_{2i}. The mesh phase obeys θ' = Ω, with Ω = Ω_k constant over mesh
period k (θ from 2πk to 2π(k+1)).

Why tables are exact: classical RK4 with N steps per period (h = 2π/(Ω_k N)) only
evaluates the right-hand side at the phases θ = π m / N, m = 0..2N, whatever Ω_k is.
`mesh_tables` evaluates λ, Λ, κ and cos(θ + φ) there exactly (``gear_env.geometry``),
so the kernel never interpolates. The same fact lets a batch advance in lockstep: every
trajectory reads the same table row at the same stage, so `period_map_batch` runs
`LANES` trajectories per SIMD register (see "The SIMD block" below), each lane
bit-identical to the scalar loop.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from numba import njit, prange, types
from numba.extending import overload
from numba.np.unsafe.ndarray import to_fixed_tuple

from gear_env import _validate as v
from gear_env.geometry import G_LMEAN, contact_nb, pack_geometry, sliding_sign_nb
from gear_env.params import (  # noqa: F401  (re-exported coefficient layout)
    C_B,
    C_DXI,
    C_FAT,
    C_FM,
    C_K1,
    C_K2,
    C_LINCOUPLE,
    C_MU,
    C_XI1,
    C_XI2,
    NC,
    GearGeometry,
    ModelParams,
)

N_STATE = 14
X1, X2, X7, X8, X13, X14 = 0, 1, 6, 7, 12, 13  # 0-based indices of MODEL.md's x1, x2, ...
T_LAM, T_BIGLAM, T_KAPPA, T_COS = 0, 1, 2, 3  # columns of the mesh tables
TWO_PI = 2.0 * math.pi
MIN_STEPS_PER_PERIOD = 8  # issue 2: fewer steps per period is refused

# ----------------------------------------------------------------------------------
# The right-hand side (the only copy of the physics)
# ----------------------------------------------------------------------------------
#
# `_rhs_s` takes the state as a 14-tuple of scalars and reads coefficient k at
# ``c[cb + k * cs]``: a (NC,) row with (cb, cs) = (0, 1) for one trajectory, the SIMD
# block's work vector with (cb, cs) = (W_C · LANES + q, LANES) for lane q (per-lane
# coefficients), or the block's shared row as a tuple of NC scalars with (cb, cs) =
# (0, 1) (uniform coefficients). It returns the 14 derivatives as a tuple. All loops
# (the scalar `_rk4_steps` and the two lane loops of `_lane_steps`) call the same
# `_rk4_step_s`, which calls `_rhs_s` four times, so the scalar and the SIMD forms
# compile to the same IEEE operations in the same order (fastmath off: no fma
# contraction, no reassociation) and every lane is bit-identical to the scalar run.
# The coupling reading (issue 13) is one more coefficient ``c[cb + C_LINCOUPLE * cs]``
# and a select here (a blend in the per-lane loop, a select on a shared scalar in the
# uniform one; `to_fixed_tuple(c, NC)` follows NC); a per-step Ω (noise="iid-step")
# sets the lanes' step constants (`set_lane_period_nb`) before each step instead of
# each period (`block_step_nb`, `lanes_period_nb`).

@njit(cache=True, inline="always")
def _backlash(x, b):
    # x − clamp(x, −b, b): branch-free (two selects, vectorisable) and, for finite and
    # infinite x, bit-identical to the three-branch form x − b / 0 / x + b (x − x is +0).
    lo = -b
    y = x if x > lo else lo
    y = y if y < b else b
    return x - y


@njit(cache=True, inline="always")
def _rhs_s(s, c, cb, cs, lam, big_lam, kappa, cos_te, omega2):
    x14 = s[13]
    fb = _backlash(s[12], c[cb + (C_B) * cs])
    kf = kappa * fb
    # Reading coupling="linear": the paper's printed k_i2·x13 in M_i (MODEL.md, Readings).
    # A select, like the backlash clamp, so that the SIMD lane loop still vectorises.
    kc = kappa * s[12] if c[cb + (C_LINCOUPLE) * cs] != 0.0 else kf
    mu = c[cb + (C_MU) * cs]
    m1 = 2.0 * c[cb + (C_XI2 + 0) * cs] * x14 + c[cb + (C_K2 + 0) * cs] * kc
    m2 = 2.0 * c[cb + (C_XI2 + 1) * cs] * x14 + c[cb + (C_K2 + 1) * cs] * kc
    m3 = 2.0 * c[cb + (C_XI2 + 2) * cs] * x14 + c[cb + (C_K2 + 2) * cs] * kc
    m4 = 2.0 * c[cb + (C_XI2 + 3) * cs] * x14 + c[cb + (C_K2 + 3) * cs] * kc
    m5 = 2.0 * c[cb + (C_XI2 + 4) * cs] * x14 + c[cb + (C_K2 + 4) * cs] * kc
    m6 = 2.0 * c[cb + (C_XI2 + 5) * cs] * x14 + c[cb + (C_K2 + 5) * cs] * kc
    m7 = 2.0 * c[cb + (C_XI2 + 6) * cs] * x14 + c[cb + (C_K2 + 6) * cs] * kc
    a2 = -2.0 * c[cb + (C_XI1 + 0) * cs] * s[1] - c[cb + (C_K1 + 0) * cs] * s[0] - mu * lam * m1
    a4 = -2.0 * c[cb + (C_XI1 + 1) * cs] * s[3] - c[cb + (C_K1 + 1) * cs] * s[2] - m2
    a6 = -2.0 * c[cb + (C_XI1 + 2) * cs] * s[5] - c[cb + (C_K1 + 2) * cs] * s[4] + m3
    a8 = -2.0 * c[cb + (C_XI1 + 3) * cs] * s[7] - c[cb + (C_K1 + 3) * cs] * s[6] + mu * lam * m4
    a10 = -2.0 * c[cb + (C_XI1 + 4) * cs] * s[9] - c[cb + (C_K1 + 4) * cs] * s[8] + m5
    a12 = -2.0 * c[cb + (C_XI1 + 5) * cs] * s[11] - c[cb + (C_K1 + 5) * cs] * s[10] - m6
    a14 = (
        a4
        - a10
        - 2.0 * (c[cb + (C_XI1 + 6) * cs] + c[cb + (C_DXI) * cs]) * x14
        - c[cb + (C_K1 + 6) * cs] * kf
        + c[cb + (C_FAT) * cs] * omega2 * cos_te
        + c[cb + (C_FM) * cs]
        - mu * big_lam * m7
    )
    return (s[1], a2, s[3], a4, s[5], a6, s[7], a8, s[9], a10, s[11], a12, x14, a14)


@njit(cache=True, inline="always")
def _axpy(s, a, k):
    # s + a k, componentwise over the 14-tuples (the RK4 stage states).
    return (
        s[0] + a * k[0], s[1] + a * k[1], s[2] + a * k[2], s[3] + a * k[3],
        s[4] + a * k[4], s[5] + a * k[5], s[6] + a * k[6], s[7] + a * k[7],
        s[8] + a * k[8], s[9] + a * k[9], s[10] + a * k[10], s[11] + a * k[11],
        s[12] + a * k[12], s[13] + a * k[13],
    )  # fmt: skip


@njit(cache=True, inline="always")
def _rk4_step_s(s, c, cb, cs, t0, t1, t2, h, hh, h6, om2):
    """One classical RK4 step from stage phase θ_m = π m / N (m even); returns the state."""
    k1 = _rhs_s(s, c, cb, cs, t0[0], t0[1], t0[2], t0[3], om2)
    k2 = _rhs_s(_axpy(s, hh, k1), c, cb, cs, t1[0], t1[1], t1[2], t1[3], om2)
    k3 = _rhs_s(_axpy(s, hh, k2), c, cb, cs, t1[0], t1[1], t1[2], t1[3], om2)
    k4 = _rhs_s(_axpy(s, h, k3), c, cb, cs, t2[0], t2[1], t2[2], t2[3], om2)
    return (
        s[0] + h6 * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0]),
        s[1] + h6 * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1]),
        s[2] + h6 * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2]),
        s[3] + h6 * (k1[3] + 2.0 * (k2[3] + k3[3]) + k4[3]),
        s[4] + h6 * (k1[4] + 2.0 * (k2[4] + k3[4]) + k4[4]),
        s[5] + h6 * (k1[5] + 2.0 * (k2[5] + k3[5]) + k4[5]),
        s[6] + h6 * (k1[6] + 2.0 * (k2[6] + k3[6]) + k4[6]),
        s[7] + h6 * (k1[7] + 2.0 * (k2[7] + k3[7]) + k4[7]),
        s[8] + h6 * (k1[8] + 2.0 * (k2[8] + k3[8]) + k4[8]),
        s[9] + h6 * (k1[9] + 2.0 * (k2[9] + k3[9]) + k4[9]),
        s[10] + h6 * (k1[10] + 2.0 * (k2[10] + k3[10]) + k4[10]),
        s[11] + h6 * (k1[11] + 2.0 * (k2[11] + k3[11]) + k4[11]),
        s[12] + h6 * (k1[12] + 2.0 * (k2[12] + k3[12]) + k4[12]),
        s[13] + h6 * (k1[13] + 2.0 * (k2[13] + k3[13]) + k4[13]),
    )


@njit(cache=True, inline="always")
def _rk4_steps(x, c, tab, omega, n_steps, first, last):
    # Steps first..last-1 of the period's N steps on one trajectory (c: (NC,) row).
    h = TWO_PI / (omega * n_steps)
    hh = 0.5 * h
    h6 = h / 6.0
    om2 = omega * omega
    for s in range(first, last):
        m = 2 * s
        t0 = (tab[m, 0], tab[m, 1], tab[m, 2], tab[m, 3])
        t1 = (tab[m + 1, 0], tab[m + 1, 1], tab[m + 1, 2], tab[m + 1, 3])
        t2 = (tab[m + 2, 0], tab[m + 2, 1], tab[m + 2, 2], tab[m + 2, 3])
        st = (x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7], x[8], x[9], x[10], x[11], x[12], x[13])
        r = _rk4_step_s(st, c, 0, 1, t0, t1, t2, h, hh, h6, om2)
        x[0] = r[0]
        x[1] = r[1]
        x[2] = r[2]
        x[3] = r[3]
        x[4] = r[4]
        x[5] = r[5]
        x[6] = r[6]
        x[7] = r[7]
        x[8] = r[8]
        x[9] = r[9]
        x[10] = r[10]
        x[11] = r[11]
        x[12] = r[12]
        x[13] = r[13]


@njit(cache=True)
def rk4_period(x, c, tab, omega, n_steps, k1, k2, k3, k4, tmp):
    """Advance ``x`` in place by one mesh period (θ: 0 → 2π) with N classical RK4 steps.

    Args:
        x: (14,) state, overwritten with the Poincaré point at the period's end.
        c: (NC,) packed coefficients, ``ModelParams.pack()``.
        tab: (2N+1, 4) ``mesh_tables(params, N)``.
        omega: Ω_k, the mesh frequency over this period (> 0).
        n_steps: N, RK4 steps per period; must match ``tab``.
        k1: Unused (the stages live in registers since issue 12); kept so that the
            callers in ``gear_env.analysis`` need not change.
        k2: Unused, as ``k1``.
        k3: Unused, as ``k1``.
        k4: Unused, as ``k1``.
        tmp: Unused, as ``k1``.

    Returns:
        The nondimensional duration of the period, 2π / Ω_k.
    """
    _rk4_steps(x, c, tab, omega, n_steps, 0, n_steps)
    return TWO_PI / omega


@njit(cache=True)
def _advance(x, omegas, c, tab, n_steps, out, skip):
    """Advance one trajectory over ``omegas``; store the points from period ``skip`` on.

    An njit building block (like `rk4_period`) for other njit code that loops over many
    trajectories itself, e.g. a fused ``prange`` loop in the vector env. Exported as
    `advance_nb`.
    """
    for k in range(omegas.shape[0]):
        _rk4_steps(x, c, tab, omegas[k], n_steps, 0, n_steps)
        if k >= skip:
            for i in range(N_STATE):
                out[k - skip, i] = x[i]


advance_nb = _advance


# ----------------------------------------------------------------------------------
# The SIMD block: LANES trajectories in lockstep (issue 12)
# ----------------------------------------------------------------------------------
#
# A block is one flat float64 work vector ``w`` of W_SIZE = (14 + NC + 4) · LANES
# entries, structure of arrays with the lane innermost:
#
#     w[i · LANES + q]              state x_i of lane q               (i < 14)
#     w[(W_C + k) · LANES + q]      packed coefficient k of lane q    (k < NC)
#     w[(W_H + j) · LANES + q]      h, h/2, h/6, Ω² of lane q's period (j < 4)
#
# One base pointer and compile-time offsets let LLVM prove that the lane loop's loads
# and stores never overlap, so its loop vectoriser packs the LANES copies of
# `_rk4_step_s` into <4 x double> (ymm) operations; with separate arrays it would not
# vectorise. All lanes read the same table row at the same stage (the stage phases πm/N
# do not depend on Ω), so the block advances in lockstep.
#
# Two lane loops over the one `_rk4_step_s` (`_lane_steps` with two coefficient
# sources), chosen per period by `block_period_nb`:
#   * per-lane coefficients: lane q reads coefficient k from the work vector,
#     w[(W_C + k) · LANES + q], a packed load per coefficient and every product of
#     coefficients (2 ξ, μ λ, ...) computed once per lane;
#   * uniform coefficients (all lanes' rows equal bit for bit, the common case: one
#     ``ModelParams`` for a whole batch, the Lyapunov twins): the row is read once per
#     period into a tuple of NC scalars, so inside the loop the coefficients are SSA
#     values, not memory. LLVM broadcasts them and computes the products of coefficients
#     once per step as scalars, as the C anchor does with its compile-time constants
#     (a loop-invariant load from the work vector instead would make the loop vectoriser
#     give up: it cannot prove that load independent of the lanes' state stores).
# Both are the same IEEE operations in the same order as the scalar loop, so which one
# runs never changes a bit. LANES = 4 (one ymm per value): numba's LLVM prefers 256-bit
# vectors on AVX-512 hosts too, and 8 or 16 lanes per block of the uniform loop ran at
# the same speed as 4 (2.05, 2.00 and 2.01 µs per trajectory-period, B = 64, N = 128,
# best of 20 interleaved rounds in one process, 2026-12-14), so both loops share the
# work-vector layout and the lane primitives below.

LANES = 4
W_C = N_STATE
W_H = N_STATE + NC
W_SIZE = (N_STATE + NC + 4) * LANES


@njit(cache=True, inline="always")
def _lane_step(w, q, c, cb, cs, t0, t1, t2):
    # One RK4 step of lane q of the work vector w; coefficient k at c[cb + k cs].
    L = LANES
    st = (
        w[0 * L + q], w[1 * L + q], w[2 * L + q], w[3 * L + q], w[4 * L + q],
        w[5 * L + q], w[6 * L + q], w[7 * L + q], w[8 * L + q], w[9 * L + q],
        w[10 * L + q], w[11 * L + q], w[12 * L + q], w[13 * L + q],
    )  # fmt: skip
    r = _rk4_step_s(
        st, c, cb, cs, t0, t1, t2,
        w[W_H * L + q], w[(W_H + 1) * L + q], w[(W_H + 2) * L + q], w[(W_H + 3) * L + q],
    )  # fmt: skip
    w[0 * L + q] = r[0]
    w[1 * L + q] = r[1]
    w[2 * L + q] = r[2]
    w[3 * L + q] = r[3]
    w[4 * L + q] = r[4]
    w[5 * L + q] = r[5]
    w[6 * L + q] = r[6]
    w[7 * L + q] = r[7]
    w[8 * L + q] = r[8]
    w[9 * L + q] = r[9]
    w[10 * L + q] = r[10]
    w[11 * L + q] = r[11]
    w[12 * L + q] = r[12]
    w[13 * L + q] = r[13]


@njit(cache=True, inline="always")
def _lane_steps(w, c, c0, cq, cs, tab, first, last):
    # RK4 steps first..last-1 of the period (N steps: one mesh period) of the LANES
    # lanes of w; lane q's coefficient k is c[c0 + q cq + k cs]. Called with
    # compile-time constants (c0, cq, cs) only.
    for s in range(first, last):
        m = 2 * s
        t0 = (tab[m, 0], tab[m, 1], tab[m, 2], tab[m, 3])
        t1 = (tab[m + 1, 0], tab[m + 1, 1], tab[m + 1, 2], tab[m + 1, 3])
        t2 = (tab[m + 2, 0], tab[m + 2, 1], tab[m + 2, 2], tab[m + 2, 3])
        for q in range(LANES):
            _lane_step(w, q, c, c0 + q * cq, cs, t0, t1, t2)


@njit(cache=True)
def _block_steps(w, tab, n_steps):
    # Per-lane coefficients, from the work vector's rows W_C..W_C+NC-1.
    _lane_steps(w, w, W_C * LANES, 1, LANES, tab, 0, n_steps)


@njit(cache=True)
def _ublock_steps(w, c, tab, n_steps):
    # Uniform coefficients: the (NC,) row c, as NC scalars shared by the lanes.
    _lane_steps(w, to_fixed_tuple(c, NC), 0, 0, 1, tab, 0, n_steps)


@njit(cache=True)
def _block_step(w, tab, s):
    # Step s of the period alone, per-lane coefficients (noise="iid-step").
    _lane_steps(w, w, W_C * LANES, 1, LANES, tab, s, s + 1)


@njit(cache=True)
def _ublock_step(w, c, tab, s):
    # Step s of the period alone, uniform coefficients (noise="iid-step").
    _lane_steps(w, to_fixed_tuple(c, NC), 0, 0, 1, tab, s, s + 1)


@njit(cache=True, inline="always")
def _same_bits(a, b):
    # a and b are the same float64 (NaN is never the same: such lanes go per-lane).
    return a == b and math.copysign(1.0, a) == math.copysign(1.0, b)


@njit(cache=True)
def lanes_share_coefs_nb(w):
    """True if every lane of the work vector ``w`` holds the same coefficient row, bit for bit."""
    for k in range(NC):
        r = (W_C + k) * LANES
        for q in range(1, LANES):
            if not _same_bits(w[r + q], w[r]):
                return False
    return True


@njit(cache=True, inline="always")
def _period(w, tab, n_steps, uniform):
    # One mesh period of the block in the lane loop that fits its coefficients.
    if uniform:
        _ublock_steps(w, w[W_C * LANES : (W_C + NC) * LANES : LANES], tab, n_steps)
    else:
        _block_steps(w, tab, n_steps)


@njit(cache=True, inline="always")
def _step(w, tab, s, uniform):
    # RK4 step s of the period alone, in the lane loop that fits the coefficients.
    if uniform:
        _ublock_step(w, w[W_C * LANES : (W_C + NC) * LANES : LANES], tab, s)
    else:
        _block_step(w, tab, s)


@njit(cache=True)
def block_step_nb(w, tab, s):
    """Advance the LANES lanes of ``w`` by RK4 step ``s`` of the period only (in place).

    For a per-step Ω (noise="iid-step"): call `set_lane_period_nb` with step s's Ω of
    each lane, then this, for s = 0..N-1. Each lane is bit-identical to the scalar
    ``_rk4_steps(x, c, tab, Ω_s, N, s, s + 1)``. Like `block_period_nb` it runs the
    uniform-coefficient lane loop if `lanes_share_coefs_nb` (checked on every call;
    `lanes_period_nb` takes the flag from its caller instead).
    """
    _step(w, tab, s, lanes_share_coefs_nb(w))


@njit(cache=True)
def set_lane_period_nb(w, q, omega, n_steps):
    """Lane q of the work vector ``w`` integrates its next period at Ω = ``omega``.

    The step constants h, h/2, h/6 and Ω² are computed exactly as in the scalar loop.
    """
    h = TWO_PI / (omega * n_steps)
    w[W_H * LANES + q] = h
    w[(W_H + 1) * LANES + q] = 0.5 * h
    w[(W_H + 2) * LANES + q] = h / 6.0
    w[(W_H + 3) * LANES + q] = omega * omega


@njit(cache=True)
def set_lane_state_nb(w, q, x):
    """Copy the (14,) state ``x`` into lane q of ``w``."""
    for i in range(N_STATE):
        w[i * LANES + q] = x[i]


@njit(cache=True)
def get_lane_state_nb(w, q, x):
    """Copy lane q's state out of ``w`` into the (14,) array ``x``."""
    for i in range(N_STATE):
        x[i] = w[i * LANES + q]


@njit(cache=True)
def set_lane_coefs_nb(w, q, c):
    """Copy the (NC,) packed coefficients ``c`` into lane q of ``w``."""
    for k in range(NC):
        w[(W_C + k) * LANES + q] = c[k]


@njit(cache=True)
def block_period_nb(w, tab, n_steps):
    """Advance the LANES lanes of the work vector ``w`` by one mesh period, in place.

    The innermost njit building block, for njit code that keeps its own per-period
    bookkeeping between periods (the Lyapunov twins, the vector env's step): fill a
    ``w = np.empty(W_SIZE)`` with `set_lane_state_nb`, `set_lane_coefs_nb` and, before
    every period, `set_lane_period_nb`; read the states back with `get_lane_state_nb`.
    Unused lanes must hold a valid trajectory (e.g. a copy of a used one).

    If all lanes hold the same coefficient row (`lanes_share_coefs_nb`) the period runs
    in the uniform-coefficient lane loop, else in the per-lane one: the same arithmetic,
    so the result is the same to the bit either way; only the speed differs.
    """
    _period(w, tab, n_steps, lanes_share_coefs_nb(w))


@njit(cache=True)
def advance_rows_nb(xs, omegas, cs, j0, j1, tab, n_steps, out, skip):
    """Advance the rows j0..j1-1 of a (B, 14) batch in place, in SIMD blocks of LANES.

    The njit entry point for code that holds trajectories as rows (the vector env: one
    call per block inside its own ``prange``). Rows are bit-identical to `advance_nb`
    on each row alone, for any per-row Ω_k, coefficients and state; a row that blows
    up (inf/NaN) does not touch the other lanes. A block whose rows of ``cs`` are equal
    bit for bit runs the uniform-coefficient lane loop (checked once per block).

    Args:
        xs: (B, 14) states; rows j0..j1-1 are overwritten with the last period's end.
        omegas: (B, P) mesh frequency of each row in each period, or (B, P, N) one
            per RK4 step (noise="iid-step"; `lanes_period_nb`).
        cs: (B, NC) packed coefficients per row.
        j0: First row.
        j1: One past the last row (any count; a last partial block is padded with a
            copy of its first row, whose results are discarded).
        tab: (2N+1, 4) ``mesh_tables``.
        n_steps: N.
        out: (B, P - skip, 14) receives the Poincaré points from period ``skip`` on.
        skip: Periods not recorded.
    """
    w = np.empty(W_SIZE)
    rows = np.empty(LANES, dtype=np.int64)
    for g in range(j0, j1, LANES):
        n_live = min(LANES, j1 - g)
        for q in range(LANES):
            j = g + q if q < n_live else g
            set_lane_state_nb(w, q, xs[j])
            set_lane_coefs_nb(w, q, cs[j])
        for q in range(LANES):
            rows[q] = g + q if q < n_live else g
        uniform = lanes_share_coefs_nb(w)
        for k in range(omegas.shape[1]):
            lanes_period_nb(w, tab, n_steps, omegas, rows, k, uniform)
            if k >= skip:
                for q in range(n_live):
                    get_lane_state_nb(w, q, out[g + q, k - skip])
        for q in range(n_live):
            get_lane_state_nb(w, q, xs[g + q])


@njit(cache=True)
def advance_block_nb(X, omegas, C, tab, n_steps, out, skip):
    """Structure-of-arrays form of `advance_rows_nb`: trajectories on the last axis.

    Args:
        X: (14, W) states, trajectory j in column j; overwritten in place.
        omegas: (P, W) mesh frequencies.
        C: (NC, W) packed coefficients.
        tab: (2N+1, 4) ``mesh_tables``.
        n_steps: N.
        out: (P - skip, 14, W) Poincaré points from period ``skip`` on.
        skip: Periods not recorded.
    """
    W = X.shape[1]
    w = np.empty(W_SIZE)
    for g in range(0, W, LANES):
        n_live = min(LANES, W - g)
        for q in range(LANES):
            j = g + q if q < n_live else g
            set_lane_state_nb(w, q, X[:, j])
            set_lane_coefs_nb(w, q, C[:, j])
        uniform = lanes_share_coefs_nb(w)
        for k in range(omegas.shape[0]):
            for q in range(LANES):
                set_lane_period_nb(w, q, omegas[k, g + q if q < n_live else g], n_steps)
            _period(w, tab, n_steps, uniform)
            if k >= skip:
                for q in range(n_live):
                    get_lane_state_nb(w, q, out[k - skip, :, g + q])
        for q in range(n_live):
            get_lane_state_nb(w, q, X[:, g + q])


@njit(cache=True, parallel=True)
def _advance_batch(xs, omegas, cs, tab, n_steps, out, skip):
    # SIMD blocks of LANES rows, the blocks in parallel.
    n_blocks = (xs.shape[0] + LANES - 1) // LANES
    for b in prange(n_blocks):
        j0 = b * LANES
        advance_rows_nb(xs, omegas, cs, j0, min(xs.shape[0], j0 + LANES), tab, n_steps, out, skip)


@njit(cache=True)
def _time_history(x, omegas, c, tab, n_steps, tau_out, x_out):
    """Record the state at every RK4 step (the same steps as `rk4_period`)."""
    row = 0
    tau = 0.0
    tau_out[0] = 0.0
    x_out[0, :] = x
    for k in range(omegas.shape[0]):
        h = TWO_PI / (omegas[k] * n_steps)
        for s in range(n_steps):
            _rk4_steps(x, c, tab, omegas[k], n_steps, s, s + 1)
            row += 1
            tau_out[row] = tau + (s + 1) * h
            x_out[row, :] = x
        tau += TWO_PI / omegas[k]


# ----------------------------------------------------------------------------------
# Per-RK4-step frequencies (noise="iid-step"): new loops over the same `_rk4_steps`
# ----------------------------------------------------------------------------------


@njit(cache=True)
def rk4_period_steps(x, c, tab, omegas, n_steps, k1, k2, k3, k4, tmp):
    """`rk4_period` with its own Ω for each of the N steps: ``omegas`` is (N,).

    Step s covers the phases θ = 2π s/N .. 2π (s+1)/N at Ω = omegas[s], so the tables
    stay exact. ``k1`` .. ``tmp`` are unused, as in `rk4_period`. Returns the period's
    duration Σ_s 2π/(Ω_s N).
    """
    dur = 0.0
    for s in range(n_steps):
        _rk4_steps(x, c, tab, omegas[s], n_steps, s, s + 1)
        dur += TWO_PI / (omegas[s] * n_steps)
    return dur


def period_nb(x, c, tab, omega, n_steps, k1, k2, k3, k4, tmp):
    """One mesh period in njit code, for a scalar Ω_k or an (N,) row of step Ω's.

    Dispatches at compile time to `rk4_period` (scalar, bit-identical to it) or to
    `rk4_period_steps`, so one njit loop over ``omegas[k]`` serves (P,) and (P, N)
    frequency arrays. Returns the period's duration.
    """
    raise NotImplementedError("period_nb is only callable from numba-compiled code")


@overload(period_nb, jit_options={"cache": True})
def _period_nb_overload(x, c, tab, omega, n_steps, k1, k2, k3, k4, tmp):
    if isinstance(omega, types.Array):
        return lambda x, c, tab, omega, n_steps, k1, k2, k3, k4, tmp: rk4_period_steps(
            x, c, tab, omega, n_steps, k1, k2, k3, k4, tmp)
    return lambda x, c, tab, omega, n_steps, k1, k2, k3, k4, tmp: rk4_period(
        x, c, tab, omega, n_steps, k1, k2, k3, k4, tmp)


def lanes_period_nb(w, tab, n_steps, omegas, rows, k, uniform):
    """One mesh period of the SIMD block ``w``: lane q at the Ω's of ``omegas[rows[q], k]``.

    ``omegas`` is (B, P) (one Ω per period: `set_lane_period_nb` then the N steps, the
    default path) or (B, P, N) (one Ω per RK4 step, noise="iid-step":
    `set_lane_period_nb` before every step); the choice is made at compile time.
    ``rows`` is a (LANES,) int64 array. ``uniform`` is `lanes_share_coefs_nb(w)`,
    computed by the caller whenever it sets the lanes' coefficients (once per block
    for fixed coefficients): True runs the uniform-coefficient lane loop, which gives
    the same bits faster. Every lane is bit-identical to `period_nb` on its row alone.
    njit code only.
    """
    raise NotImplementedError("lanes_period_nb is only callable from numba-compiled code")


@overload(lanes_period_nb, jit_options={"cache": True})
def _lanes_period_nb_overload(w, tab, n_steps, omegas, rows, k, uniform):
    if omegas.ndim == 3:

        def steps(w, tab, n_steps, omegas, rows, k, uniform):
            for s in range(n_steps):
                for q in range(LANES):
                    set_lane_period_nb(w, q, omegas[rows[q], k, s], n_steps)
                _step(w, tab, s, uniform)

        return steps

    def period(w, tab, n_steps, omegas, rows, k, uniform):
        for q in range(LANES):
            set_lane_period_nb(w, q, omegas[rows[q], k], n_steps)
        _period(w, tab, n_steps, uniform)

    return period


def period_duration_nb(omega, n_steps):
    """Nondimensional duration of one period: 2π/Ω_k, or Σ_s 2π/(Ω_s N) for an (N,) row."""
    raise NotImplementedError("period_duration_nb is only callable from numba-compiled code")


@overload(period_duration_nb, jit_options={"cache": True})
def _period_duration_nb_overload(omega, n_steps):
    if isinstance(omega, types.Array):

        def steps(omega, n_steps):
            dur = 0.0
            for s in range(n_steps):
                dur += TWO_PI / (omega[s] * n_steps)
            return dur

        return steps
    return lambda omega, n_steps: TWO_PI / omega


@njit(cache=True)
def _advance_steps(x, omegas, c, tab, n_steps, out, skip):
    """`_advance` for (P, N) step frequencies."""
    for k in range(omegas.shape[0]):
        for s in range(n_steps):
            _rk4_steps(x, c, tab, omegas[k, s], n_steps, s, s + 1)
        if k >= skip:
            for i in range(N_STATE):
                out[k - skip, i] = x[i]


@njit(cache=True)
def _time_history_steps(x, omegas, c, tab, n_steps, tau_out, x_out):
    """`_time_history` for (P, N) step frequencies."""
    row = 0
    tau = 0.0
    tau_out[0] = 0.0
    x_out[0, :] = x
    for k in range(omegas.shape[0]):
        for s in range(n_steps):
            om = omegas[k, s]
            _rk4_steps(x, c, tab, om, n_steps, s, s + 1)
            tau += TWO_PI / (om * n_steps)
            row += 1
            tau_out[row] = tau
            x_out[row, :] = x


@njit(cache=True)
def _rhs_continuous(t, y, c, g, kappa_mode, phi, omega, out, eta_mode=0):
    """The same RHS at a continuous time t of a period that started at θ = 0."""
    theta = omega * t
    length, lam, big_lam = contact_nb(theta / TWO_PI, g)
    if eta_mode == 1:  # friction readings "eta", "eta-mu2"
        lam, big_lam = sliding_sign_nb(theta / TWO_PI, g)
    kappa = length / g[G_LMEAN] if kappa_mode == 1 else 1.0
    s = (y[0], y[1], y[2], y[3], y[4], y[5], y[6], y[7], y[8], y[9], y[10], y[11], y[12], y[13])
    r = _rhs_s(s, c, 0, 1, lam, big_lam, kappa, math.cos(theta + phi), omega * omega)
    for i in range(N_STATE):
        out[i] = r[i]


# ----------------------------------------------------------------------------------
# Python API
# ----------------------------------------------------------------------------------


def _steps(steps_per_period) -> int:
    return v.integer_at_least("steps_per_period", steps_per_period, MIN_STEPS_PER_PERIOD)


@lru_cache(maxsize=64)
def _tables(
    geometry: GearGeometry, stiffness: str, phi: float, n_steps: int, friction: str = "lambda"
) -> np.ndarray:
    theta = np.pi * np.arange(2 * n_steps + 1) / n_steps
    tab = np.empty((theta.shape[0], 4))
    contact_columns(geometry, stiffness, friction, theta / TWO_PI, tab)
    tab[:, T_COS] = np.cos(theta + phi)
    tab.setflags(write=False)
    return tab


def contact_columns(
    geometry: GearGeometry, stiffness: str, friction: str, phases: np.ndarray, out: np.ndarray
) -> None:
    """Fill ``out[:, T_LAM]``, ``out[:, T_BIGLAM]``, ``out[:, T_KAPPA]`` at fractional phases.

    ``phases`` are θ/2π (any real numbers; the functions are 1-periodic in them). The one
    place the table columns are defined: `mesh_tables` calls it on its grid θ = π m / N,
    the two-stage tables (``gear_env.train_dynamics``) at each mesh's own phases.
    """
    g = pack_geometry(geometry)
    for m, ph in enumerate(phases):
        length, lam, big_lam = contact_nb(ph, g)
        if friction != "lambda":  # the η readings replace λ, Λ (MODEL.md, Readings)
            lam, big_lam = sliding_sign_nb(ph, g)
        out[m, T_LAM] = lam
        out[m, T_BIGLAM] = big_lam
        out[m, T_KAPPA] = length / g[G_LMEAN] if stiffness == "contact-length" else 1.0


def mesh_tables(params: ModelParams, steps_per_period: int = 256) -> np.ndarray:
    """λ, Λ, κ and cos(θ + φ) at the 2N+1 RK4 stage phases θ_m = π m / N.

    Args:
        params: The model; only its geometry, stiffness and friction readings and φ
            matter here.
        steps_per_period: N, RK4 steps per mesh period (>= 8).

    Returns:
        Read-only (2N+1, 4) float64 array with columns ``T_LAM``, ``T_BIGLAM``,
        ``T_KAPPA``, ``T_COS``. Under ``friction="eta"``/``"eta-mu2"`` the first two
        columns hold η(θ) and η(θ)(S1 + S2)(θ) instead of λ and Λ
        (`gear_env.geometry.sliding_sign_nb`). Cached per (geometry, stiffness, φ, N,
        friction).
    """
    n = _steps(steps_per_period)
    return _tables(params.geometry, params.stiffness, float(params.phi), n, params.friction)


def _state(name: str, x, batch: bool) -> np.ndarray:
    arr = np.array(x, dtype=np.float64)  # a copy: callers' arrays are never modified
    expected = "(B, 14)" if batch else "(14,)"
    if arr.ndim != (2 if batch else 1) or arr.shape[-1] != N_STATE:
        raise ValueError(f"`{name}` must have shape {expected}, got {arr.shape}.")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"`{name}` must be finite, got non-finite entries.")
    return arr


def _frequencies(omegas, shape_desc: str, ndim: int) -> np.ndarray:
    om = np.ascontiguousarray(omegas, dtype=np.float64)
    if om.ndim != ndim:
        raise ValueError(f"`omegas` must have shape {shape_desc}, got {om.shape}.")
    if om.size and not (np.all(np.isfinite(om)) and om.min() > 0.0):
        bad = om[~(np.isfinite(om) & (om > 0.0))].flat[0]
        raise ValueError(f"`omegas` must be finite mesh frequencies > 0, got {bad!r}.")
    return om


def _record(record, n_periods: int) -> int:
    if record is None:
        return n_periods
    r = v.integer_at_least("record", record, 0)
    if r > n_periods:
        raise ValueError(f"`record` must be at most the number of periods {n_periods}, got {r}.")
    return r


def period_map(
    x0,
    omegas,
    *,
    params: ModelParams | None = None,
    steps_per_period: int = 256,
    record: int | None = None,
) -> np.ndarray:
    """Iterate the stroboscopic mesh-period map from ``x0``.

    Args:
        x0: (14,) initial state at θ = 0 (MODEL.md's default is zeros).
        omegas: (P,) the mesh frequency Ω_k of each period, ω + Δω_k; or (P, N), one
            Ω per RK4 step (``noise="iid-step"``).
        params: The model; MODEL.md defaults if None.
        steps_per_period: N, classical RK4 steps per mesh period (>= 8).
        record: Keep only the last ``record`` Poincaré points (default: all P).

    Returns:
        (record, 14) the states at the ends of the last ``record`` periods.
    """
    params = ModelParams() if params is None else params
    n = _steps(steps_per_period)
    x = _state("x0", x0, batch=False)
    om = _frequencies(omegas, "(P,) or (P, N)", _ndim(omegas, 1, n))
    r = _record(record, om.shape[0])
    out = np.empty((r, N_STATE))
    advance_ = _advance if om.ndim == 1 else _advance_steps
    advance_(x, om, params.pack(), mesh_tables(params, n), n, out, om.shape[0] - r)
    return out


def _ndim(omegas, base: int, n: int) -> int:
    # base dimensions for per-period Ω, base + 1 when the last axis holds the N step Ω's.
    shape = np.shape(omegas)
    if len(shape) == base + 1 and shape[-1] == n:
        return base + 1
    return base


def period_map_batch(
    x0,
    omegas,
    coefs,
    tables: np.ndarray,
    steps_per_period: int,
    *,
    record: int | None = None,
) -> np.ndarray:
    """Iterate B independent trajectories in one call: SIMD blocks of `LANES`, in parallel.

    Args:
        x0: (B, 14) initial states.
        omegas: (B, P) mesh frequencies per trajectory and period, or (B, P, N) per
            RK4 step (``noise="iid-step"``).
        coefs: (B, NC) packed coefficients (rows of ``ModelParams.pack()``), or one (NC,)
            row shared by every trajectory. Blocks whose rows are equal (always so for
            one row) run the faster uniform-coefficient lane loop; the result is the same.
        tables: (2N+1, 4) ``mesh_tables(params, N)``, shared by the batch.
        steps_per_period: N; must match ``tables``.
        record: Keep only the last ``record`` points of each trajectory.

    Returns:
        (B, record, 14) Poincaré points. Row j is bit-identical to ``period_map`` on
        trajectory j, whatever the other rows hold (a diverging row included).
    """
    n = _steps(steps_per_period)
    xs = _state("x0", x0, batch=True)
    om = _frequencies(omegas, "(B, P) or (B, P, N)", _ndim(omegas, 2, n))
    if om.shape[0] != xs.shape[0]:
        raise ValueError(f"`omegas` must have {xs.shape[0]} rows (one per state), got {om.shape[0]}.")
    cs = _coefs(coefs, xs.shape[0])
    _check_tables(tables, n)
    r = _record(record, om.shape[1])
    out = np.empty((xs.shape[0], r, N_STATE))
    _advance_batch(xs, om, cs, tables, n, out, om.shape[1] - r)  # SIMD for (B, P) and (B, P, N)
    return out


def _coefs(coefs, batch: int) -> np.ndarray:
    cs = np.asarray(coefs, dtype=np.float64)
    if cs.ndim == 1 and cs.shape[0] == NC:
        cs = np.broadcast_to(cs, (batch, NC))
    if cs.shape != (batch, NC):
        raise ValueError(f"`coefs` must have shape ({NC},) or ({batch}, {NC}), got {cs.shape}.")
    return np.ascontiguousarray(cs)


def _check_tables(tables: np.ndarray, n: int) -> None:
    if not isinstance(tables, np.ndarray) or tables.shape != (2 * n + 1, 4):
        got = getattr(tables, "shape", type(tables).__name__)
        raise ValueError(f"`tables` must be mesh_tables(params, {n}) of shape ({2 * n + 1}, 4), got {got}.")


def advance(x, omegas, coef, tables, steps_per_period, out) -> None:
    """Hot-loop form of `period_map`: no validation, no allocation of results.

    ``x`` (14,) is advanced in place over the periods ``omegas`` (P,), and ``out``
    (P, 14) receives the Poincaré points. All arrays must be contiguous float64; the
    caller (the env) has validated them once.
    """
    _advance(x, omegas, coef, tables, steps_per_period, out, 0)


def advance_batch(xs, omegas, coefs, tables, steps_per_period, out) -> None:
    """Hot-loop form of `period_map_batch`: ``xs`` (B, 14) is advanced in place.

    ``omegas`` (B, P), ``coefs`` (B, NC), ``out`` (B, P, 14); contiguous float64,
    validated by the caller.
    """
    _advance_batch(xs, omegas, coefs, tables, steps_per_period, out, 0)


def time_history(
    x0,
    omegas,
    *,
    params: ModelParams | None = None,
    steps_per_period: int = 256,
) -> tuple[np.ndarray, np.ndarray]:
    """The state at every RK4 step over the periods ``omegas`` ((P,), or (P, N) per step).

    Returns:
        ``(tau, X)``: (P N + 1,) nondimensional times and (P N + 1, 14) states; the
        rows ``X[N k]`` are the Poincaré points of `period_map` (bit-identical).
    """
    params = ModelParams() if params is None else params
    n = _steps(steps_per_period)
    x = _state("x0", x0, batch=False)
    om = _frequencies(omegas, "(P,) or (P, N)", _ndim(omegas, 1, n))
    rows = om.shape[0] * n + 1
    tau = np.empty(rows)
    xs = np.empty((rows, N_STATE))
    history_ = _time_history if om.ndim == 1 else _time_history_steps
    history_(x, om, params.pack(), mesh_tables(params, n), n, tau, xs)
    return tau, xs


def make_rhs(params: ModelParams | None = None, omega: float = 1.0):
    """The model's RHS as ``f(t, y)`` for ``scipy.integrate.solve_ivp`` (reference use).

    It evaluates λ, Λ and κ exactly at the continuous phase θ = Ω t, for one mesh
    period at constant Ω that starts at θ = 0 (t is measured from the period's start).
    It calls the same numba RHS as the kernel, so it is a different integrator of the
    same physics, not a second copy of it.
    """
    params = ModelParams() if params is None else params
    omega = v.positive("omega", omega)
    c = params.pack()
    g = pack_geometry(params.geometry)
    mode = 1 if params.stiffness == "contact-length" else 0
    eta_mode = 0 if params.friction == "lambda" else 1
    phi = float(params.phi)

    def f(t, y):
        out = np.empty(N_STATE)
        _rhs_continuous(t, y, c, g, mode, phi, omega, out, eta_mode)
        return out

    return f
