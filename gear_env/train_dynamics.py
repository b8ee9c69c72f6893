"""The two-stage train's kernel: its RHS and the RK4 map of the common period.

docs/MODEL.md, "Two-stage train". The state is 30 floats (`N_STATE`), in stage 1's
nondimensional units (τ = ω_n1 t, lengths / b_1):

    x[0:14]   stage 1: X1, X1', Y1, Y1', Z1, Z1', X2, X2', Y2, Y2', Z2, Z2', x_a, x_a'
    x[14:28]  stage 2: X3, X3', Y3, Y3', Z3, Z3', X4, X4', Y4, Y4', Z4, Z4', x_b, x_b'
    x[28:30]  the intermediate shaft's twist s = r2b (θ2 − θ3) / b_1 and s'

Each stage block is the single pair's 14-state layout, and its derivatives are the single
pair's right-hand side ``gear_env.dynamics._rhs_s`` on that block with the stage's
coefficient row (`gear_env.train_params.TwoStageParams.pack_stages`); the shaft adds

    A_j  = k71_j κ_j f(x_j; b_j) + 2 (ξ71_j + Δξ_j) x_j'     (stage j's mesh force term)
    S    = k_s s + 2 ξ_s s'                                   (flexible shaft)
    S    = (ε2 A_1 + G ε3 A_2 − ε2 t_2) / K                    (rigid shaft: s'' = 0)
    x_a'' += ε2 S      x_b'' += (G ε3 / μ_e) S
    s''   = ε2 A_1 + G ε3 A_2 − K S − ε2 t_2                   (rigid: s' = s'' = 0)

with K = ε2 + G² ε3 / μ_e. Stage 1 is the paper's pair bit for bit: with a shaft that
transmits no torque (S = 0) the stage-1 block is `gear_env.dynamics.period_map`'s
trajectory to the bit (tests/test_train_dynamics.py).

The clocks. θ1' = Ω1 with Ω1 = ω + Δω_k held over stage-1 mesh period k (MODEL.md's
noise on the input speed); θ2 = (z3/z2) θ1 + φ23, so Ω2 = (z3/z2) Ω1 exactly. The common
period is q = z2 / gcd(z2, z3) stage-1 mesh periods (5 by default), p = z3 / gcd stage-2
periods (2). Each stage-1 period is N RK4 steps (h = 2π/(Ω_k N)), so the RK4 stage
phases are θ1 = 2π k + π m / N, m = 0..2N, whatever Ω_k is, and θ2 follows. `train_tables`
evaluates both meshes' λ, Λ, κ, cos exactly there, over the whole common period
(``(q, 2N+1, 2, 4)``: slot k of the common period, local stage phase m, mesh j), so the
kernel never interpolates, for any N and any φ23. If q N / p is an integer N2 (N even by
default), mesh 2's phases are exactly the grid π m' / N2 + φ23 of a stage-2 period.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from numba import njit, prange

from gear_env import _validate as v
from gear_env import dynamics as dyn
from gear_env.dynamics import T_COS, TWO_PI
from gear_env.params import C_B, C_DXI, C_K1, C_XI1
from gear_env.train_params import (  # noqa: F401  (re-exported layouts)
    NSH,
    NTS,
    SH_IN_A,
    SH_IN_S,
    SH_K,
    SH_KS,
    SH_LOAD,
    SH_OUT,
    SH_RIGID,
    SH_XIS,
    TS_RATIO,
    TwoStageParams,
)

N_STATE = 30
N_STAGES = 2
STAGE1, STAGE2, SHAFT = 0, 14, 28  # offsets of the blocks in the state
XA, XA_DOT, XB, XB_DOT, S_TWIST, S_DOT = 12, 13, 26, 27, 28, 29  # mesh and shaft coordinates
#: Labels of the 30 states, in order (module docstring), for tables and plots.
STATE_NAMES = tuple(
    f"{c}{g}{d}" for g in (1, 2) for c in "XYZ" for d in ("", "'")
) + ("x_a", "x_a'") + tuple(
    f"{c}{g}{d}" for g in (3, 4) for c in "XYZ" for d in ("", "'")
) + ("x_b", "x_b'", "s", "s'")

# ----------------------------------------------------------------------------------
# The right-hand side: the single pair's `_rhs_s` per stage, plus the shaft
# ----------------------------------------------------------------------------------


@njit(cache=True, inline="always")
def _mesh_force(c, x, xd, kappa):
    # A_j: the mesh-force term of stage j's mesh equation (MODEL.md: k71 κ f + 2 (ξ71 + Δξ) x').
    return c[C_K1 + 6] * kappa * dyn._backlash(x, c[C_B]) + 2.0 * (c[C_XI1 + 6] + c[C_DXI]) * xd


@njit(cache=True, inline="always")
def _rhs3(s1, s2, sh, c1, c2, csh, t1, t2, om2_1, om2_2):
    """(d s1, d s2, d sh): the train's derivatives; s1, s2 14-tuples, sh the (s, s') pair."""
    d1 = dyn._rhs_s(s1, c1, 0, 1, t1[0], t1[1], t1[2], t1[3], om2_1)
    d2 = dyn._rhs_s(s2, c2, 0, 1, t2[0], t2[1], t2[2], t2[3], om2_2)
    a1 = _mesh_force(c1, s1[12], s1[13], t1[2])
    a2 = _mesh_force(c2, s2[12], s2[13], t2[2])
    drive = csh[SH_OUT] * a1 + csh[SH_IN_A] * a2 - csh[SH_LOAD]
    if csh[SH_RIGID] != 0.0:
        big_s = drive / csh[SH_K]
        dsh = (0.0, 0.0)
    else:
        big_s = csh[SH_KS] * sh[0] + 2.0 * csh[SH_XIS] * sh[1]
        dsh = (sh[1], drive - csh[SH_K] * big_s)
    d1 = d1[:13] + (d1[13] + csh[SH_OUT] * big_s,)
    d2 = d2[:13] + (d2[13] + csh[SH_IN_S] * big_s,)
    return d1, d2, dsh


@njit(cache=True, inline="always")
def _axpy2(s, a, k):
    return (s[0] + a * k[0], s[1] + a * k[1])


@njit(cache=True, inline="always")
def _combine14(s, h6, k1, k2, k3, k4):
    # s + h/6 (k1 + 2 (k2 + k3) + k4), in the single pair's order (dynamics._rk4_step_s).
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
def _row(tab, slot, m, j):
    return (tab[slot, m, j, 0], tab[slot, m, j, 1], tab[slot, m, j, 2], tab[slot, m, j, 3])


@njit(cache=True, inline="always")
def _get(x):
    s1 = (x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7], x[8], x[9], x[10], x[11], x[12], x[13])
    s2 = (x[14], x[15], x[16], x[17], x[18], x[19], x[20], x[21], x[22], x[23], x[24], x[25],
          x[26], x[27])  # fmt: skip
    return s1, s2, (x[28], x[29])


@njit(cache=True, inline="always")
def _put(x, s1, s2, sh):
    for i in range(14):
        x[i] = s1[i]
        x[14 + i] = s2[i]
    x[28] = sh[0]
    x[29] = sh[1]


@njit(cache=True, inline="always")
def _rk4_step3(s1, s2, sh, c1, c2, shc, tab, slot, m, h, hh, h6, om2_1, om2_2):
    """One classical RK4 step from stage phase m (even) of slot ``slot``; the new state.

    The stage-1 and stage-2 blocks are combined in the single pair's order
    (``dynamics._rk4_step_s``): the stage-1 block is that function's arithmetic exactly.
    """
    a0, b0 = _row(tab, slot, m, 0), _row(tab, slot, m, 1)
    a1, b1 = _row(tab, slot, m + 1, 0), _row(tab, slot, m + 1, 1)
    a2, b2 = _row(tab, slot, m + 2, 0), _row(tab, slot, m + 2, 1)
    p1, q1, r1 = _rhs3(s1, s2, sh, c1, c2, shc, a0, b0, om2_1, om2_2)
    p2, q2, r2 = _rhs3(dyn._axpy(s1, hh, p1), dyn._axpy(s2, hh, q1), _axpy2(sh, hh, r1),
                       c1, c2, shc, a1, b1, om2_1, om2_2)  # fmt: skip
    p3, q3, r3 = _rhs3(dyn._axpy(s1, hh, p2), dyn._axpy(s2, hh, q2), _axpy2(sh, hh, r2),
                       c1, c2, shc, a1, b1, om2_1, om2_2)  # fmt: skip
    p4, q4, r4 = _rhs3(dyn._axpy(s1, h, p3), dyn._axpy(s2, h, q3), _axpy2(sh, h, r3),
                       c1, c2, shc, a2, b2, om2_1, om2_2)  # fmt: skip
    return (
        _combine14(s1, h6, p1, p2, p3, p4),
        _combine14(s2, h6, q1, q2, q3, q4),
        (sh[0] + h6 * (r1[0] + 2.0 * (r2[0] + r3[0]) + r4[0]),
         sh[1] + h6 * (r1[1] + 2.0 * (r2[1] + r3[1]) + r4[1])),
    )  # fmt: skip


@njit(cache=True)
def mesh_period_nb(x, sc, shc, tab, omega, n_steps, slot):
    """Advance the (30,) state ``x`` in place by one stage-1 mesh period, slot ``slot``.

    ``sc`` (2, NTS) and ``shc`` (NSH,) are the packed coefficients, ``tab`` the
    (q, 2N+1, 2, 4) `train_tables`, ``omega`` the period's Ω1, ``slot`` = which stage-1
    period of the common period (θ1 from 2π slot to 2π (slot+1)). Returns 2π/Ω1.
    """
    c1 = sc[0]
    c2 = sc[1]
    h = TWO_PI / (omega * n_steps)
    hh = 0.5 * h
    h6 = h / 6.0
    om2_1 = omega * omega
    om_2 = c2[TS_RATIO] * omega
    om2_2 = om_2 * om_2
    s1, s2, sh = _get(x)
    for s in range(n_steps):
        s1, s2, sh = _rk4_step3(s1, s2, sh, c1, c2, shc, tab, slot, 2 * s, h, hh, h6, om2_1, om2_2)
    _put(x, s1, s2, sh)
    return TWO_PI / omega


@njit(cache=True)
def advance_nb(x, omegas, sc, shc, tab, n_steps, start, out, skip):
    """Advance ``x`` (30,) over ``omegas`` (P, q) common periods from slot ``start``.

    Stage-1 mesh period j of common period k runs at Ω1 = omegas[k, j] in slot
    (start + j) mod q. ``out[k - skip]`` receives the state at the end of common period
    k, for k >= skip. njit building block (in place; `period_map` validates).
    """
    q = omegas.shape[1]
    for k in range(omegas.shape[0]):
        for j in range(q):
            mesh_period_nb(x, sc, shc, tab, omegas[k, j], n_steps, (start + j) % q)
        if k >= skip:
            for i in range(N_STATE):
                out[k - skip, i] = x[i]


@njit(cache=True)
def advance_mesh_nb(x, omegas, sc, shc, tab, n_steps, start, out):
    """Advance ``x`` over ``omegas`` (M,) stage-1 mesh periods; ``out[i]`` after period i.

    Period i runs in slot (start + i) mod q, so point i lies at θ1 = 2π (start + i + 1),
    θ2 = (z3/z2) θ1 + φ23: the slot is part of the state (docs/MODEL.md: strobe at the
    common period, or carry the slot).
    """
    q = tab.shape[0]
    for i in range(omegas.shape[0]):
        mesh_period_nb(x, sc, shc, tab, omegas[i], n_steps, (start + i) % q)
        for k in range(N_STATE):
            out[i, k] = x[k]


@njit(cache=True, parallel=True)
def _advance_batch(xs, omegas, scs, shcs, tab, n_steps, start, out, skip):
    for b in prange(xs.shape[0]):
        advance_nb(xs[b], omegas[b], scs[b], shcs[b, 0], tab, n_steps, start, out[b], skip)


@njit(cache=True)
def _time_history(x, omegas, sc, shc, tab, n_steps, start, tau_out, x_out):
    # The state after every RK4 step: each step is a one-step "period" of N steps' h.
    q = omegas.shape[1]
    row = 0
    tau = 0.0
    tau_out[0] = 0.0
    for i in range(N_STATE):
        x_out[0, i] = x[i]
    for k in range(omegas.shape[0]):
        for j in range(q):
            om = omegas[k, j]
            slot = (start + j) % q
            h = TWO_PI / (om * n_steps)
            for s in range(n_steps):
                _steps_one(x, sc, shc, tab, om, n_steps, slot, s)
                row += 1
                tau_out[row] = tau + (s + 1) * h
                for i in range(N_STATE):
                    x_out[row, i] = x[i]
            tau += TWO_PI / om


@njit(cache=True)
def _steps_one(x, sc, shc, tab, omega, n_steps, slot, s):
    # RK4 step s alone of slot `slot` (the same arithmetic as `mesh_period_nb`'s loop).
    c1 = sc[0]
    c2 = sc[1]
    h = TWO_PI / (omega * n_steps)
    om_2 = c2[TS_RATIO] * omega
    s1, s2, sh = _get(x)
    s1, s2, sh = _rk4_step3(s1, s2, sh, c1, c2, shc, tab, slot, 2 * s, h, 0.5 * h, h / 6.0,
                            omega * omega, om_2 * om_2)  # fmt: skip
    _put(x, s1, s2, sh)


@njit(cache=True)
def rhs_nb(x, sc, shc, t1, t2, omega, out):
    """The train's RHS at one point: ``t1``, ``t2`` the (4,) table values (λ, Λ, κ, cos)."""
    s1, s2, sh = _get(x)
    om_2 = sc[1][TS_RATIO] * omega
    d1, d2, dsh = _rhs3(s1, s2, sh, sc[0], sc[1], shc, (t1[0], t1[1], t1[2], t1[3]),
                        (t2[0], t2[1], t2[2], t2[3]), omega * omega, om_2 * om_2)  # fmt: skip
    _put(out, d1, d2, dsh)


# ----------------------------------------------------------------------------------
# Python API
# ----------------------------------------------------------------------------------


def _steps(steps_per_period) -> int:
    return v.integer_at_least("steps_per_period", steps_per_period, dyn.MIN_STEPS_PER_PERIOD)


def _mesh2_phases(params: TwoStageParams, n: int) -> np.ndarray:
    """(q, 2N+1) fractional phases θ2/2π − φ23/2π of mesh 2 at the RK4 stage phases."""
    q, p = params.mesh1_periods, params.mesh2_periods
    per = 2 * q * n  # stage phases per common period; θ2/2π advances p per `per` of them
    idx = (2 * n * np.arange(q)[:, None] + np.arange(2 * n + 1)[None, :]) * p % per
    return idx / per  # exact integers first, one rounding: the same in every slot


@lru_cache(maxsize=32)
def _tables(params: TwoStageParams, n: int) -> np.ndarray:
    q = params.mesh1_periods
    tab = np.empty((q, 2 * n + 1, 2, 4))
    tab[:, :, 0, :] = dyn.mesh_tables(params.stage1, n)[None]  # stage 1: the single pair's, bit for bit
    frac = _mesh2_phases(params, n)
    p2 = params.stage2
    cols = np.empty((frac.size, 4))
    phases = frac.reshape(-1) + params.phase23 / TWO_PI
    dyn.contact_columns(p2.geometry, p2.stiffness, p2.friction, phases, cols)
    cols[:, T_COS] = np.cos(TWO_PI * frac.reshape(-1) + params.phase23 + p2.phi)
    tab[:, :, 1, :] = cols.reshape(q, 2 * n + 1, 4)
    tab.setflags(write=False)
    return tab


def train_tables(params: TwoStageParams | None = None, steps_per_period: int = 256) -> np.ndarray:
    """Both meshes' λ, Λ, κ, cos at every RK4 stage phase of the common period.

    Returns:
        Read-only (q, 2N+1, 2, 4) float64: ``[slot, m, j, col]`` is mesh j's column
        ``col`` (``dynamics.T_LAM``, ``T_BIGLAM``, ``T_KAPPA``, ``T_COS``) at θ1 =
        2π slot + π m / N. ``[:, :, 0]`` is ``dynamics.mesh_tables(stage1, N)`` in every
        slot, bit for bit; ``[:, :, 1]`` is mesh 2 at θ2 = (z3/z2) θ1 + φ23 (exact, from
        ``gear_env.geometry``). Cached per (params, N).
    """
    params = TwoStageParams() if params is None else params
    if not isinstance(params, TwoStageParams):
        raise ValueError(f"`params` must be a TwoStageParams, got {params!r}.")
    return _tables(params, _steps(steps_per_period))


def _state(name: str, x, batch: bool, rigid: bool | None = None) -> np.ndarray:
    arr = np.array(x, dtype=np.float64)
    expected = f"(B, {N_STATE})" if batch else f"({N_STATE},)"
    if arr.ndim != (2 if batch else 1) or arr.shape[-1] != N_STATE:
        raise ValueError(f"`{name}` must have shape {expected}, got {arr.shape}.")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"`{name}` must be finite, got non-finite entries.")
    if rigid and np.any(arr[..., SHAFT:] != 0.0):
        raise ValueError(f"`{name}` must have the shaft twist x[28:30] = 0 with a rigid shaft.")
    return arr


def _frequencies(omegas, q: int, batch: int | None) -> np.ndarray:
    om = np.ascontiguousarray(omegas, dtype=np.float64)
    want = f"(P, {q})" if batch is None else f"({batch}, P, {q})"
    wrong_rows = batch is not None and om.shape[:1] != (batch,)
    if om.ndim != (2 if batch is None else 3) or om.shape[-1] != q or wrong_rows:
        raise ValueError(
            f"`omegas` must have shape {want} (one Ω1 per stage-1 mesh period, {q} per common period), "
            f"got {om.shape}."
        )
    if om.size and not (np.all(np.isfinite(om)) and om.min() > 0.0):
        bad = om[~(np.isfinite(om) & (om > 0.0))].flat[0]
        raise ValueError(f"`omegas` must be finite mesh frequencies > 0, got {bad!r}.")
    return om


def _start(start, q: int) -> int:
    s = v.integer_at_least("start", start, 0)
    if s >= q:
        raise ValueError(f"`start` must be a slot of the common period, 0..{q - 1}, got {s}.")
    return s


def _record(record, n: int) -> int:
    if record is None:
        return n
    r = v.integer_at_least("record", record, 0)
    if r > n:
        raise ValueError(f"`record` must be at most the number of common periods {n}, got {r}.")
    return r


def _params(params) -> TwoStageParams:
    params = TwoStageParams() if params is None else params
    if not isinstance(params, TwoStageParams):
        raise ValueError(f"`params` must be a TwoStageParams, got {params!r}.")
    return params


def period_map(
    x0,
    omegas,
    *,
    params: TwoStageParams | None = None,
    steps_per_period: int = 256,
    record: int | None = None,
    start: int = 0,
) -> np.ndarray:
    """Iterate the map of the common period from ``x0``.

    Args:
        x0: (30,) state at θ1 = 2π ``start`` (layout: module docstring; zeros is the default).
        omegas: (P, q) Ω1 = ω + Δω of each stage-1 mesh period, q = ``params.mesh1_periods``
            per common period (e.g. ``mesh_frequencies(ω, var, P q, rng).reshape(P, q)``).
        params: The train; `TwoStageParams` defaults if None.
        steps_per_period: N, RK4 steps per stage-1 mesh period (>= 8).
        record: Keep only the last ``record`` points (default: all P).
        start: The slot (0..q-1) of the common period at which ``x0`` sits: θ1 = 2π start.

    Returns:
        (record, 30): the states at the ends of the last ``record`` common periods.
    """
    params = _params(params)
    n = _steps(steps_per_period)
    q = params.mesh1_periods
    x = _state("x0", x0, batch=False, rigid=params.rigid_shaft)
    om = _frequencies(omegas, q, None)
    k0 = _start(start, q)
    r = _record(record, om.shape[0])
    sc, shc = params.pack()
    out = np.empty((r, N_STATE))
    advance_nb(x, om, sc, shc[0], train_tables(params, n), n, k0, out, om.shape[0] - r)
    return out


def mesh_period_map(
    x0,
    omegas,
    *,
    params: TwoStageParams | None = None,
    steps_per_period: int = 256,
    start: int = 0,
) -> np.ndarray:
    """The state at the end of every stage-1 mesh period (not a map: the slot moves).

    Args:
        x0: (30,) state at θ1 = 2π ``start``.
        omegas: (M,) Ω1 of each stage-1 mesh period (any M).
        params: The train; defaults if None.
        steps_per_period: N (>= 8).
        start: Slot of ``x0`` (0..q-1).

    Returns:
        (M, 30); row i at θ1 = 2π (start + i + 1), in slot (start + i + 1) mod q. Rows
        i ≡ q − 1 (mod q) are the points of `period_map` from the same ``start``, bit for bit.
    """
    params = _params(params)
    n = _steps(steps_per_period)
    q = params.mesh1_periods
    x = _state("x0", x0, batch=False, rigid=params.rigid_shaft)
    om = np.ascontiguousarray(omegas, dtype=np.float64)
    if om.ndim != 1:
        raise ValueError(f"`omegas` must have shape (M,), one Ω1 per stage-1 mesh period, got {om.shape}.")
    _frequencies(om.reshape(-1, 1), 1, None)
    k0 = _start(start, q)
    sc, shc = params.pack()
    out = np.empty((om.shape[0], N_STATE))
    advance_mesh_nb(x, om, sc, shc[0], train_tables(params, n), n, k0, out)
    return out


def _batch_coefs(name: str, c, batch: int, shape: tuple[int, int]) -> np.ndarray:
    arr = np.asarray(c, dtype=np.float64)
    if arr.shape == shape:
        arr = np.broadcast_to(arr, (batch, *shape))
    if arr.shape != (batch, *shape):
        raise ValueError(
            f"`{name}` must have shape {shape} or ({batch}, {shape[0]}, {shape[1]}), got {arr.shape}."
        )
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"`{name}` must be finite, got non-finite entries.")
    return np.ascontiguousarray(arr)


def period_map_batch(
    x0,
    omegas,
    stages,
    shafts,
    tables: np.ndarray,
    steps_per_period: int,
    *,
    record: int | None = None,
    start: int = 0,
) -> np.ndarray:
    """B independent trajectories of the common-period map, in parallel (numba prange).

    Args:
        x0: (B, 30) initial states.
        omegas: (B, P, q) Ω1 per trajectory, common period and stage-1 mesh period.
        stages: (2, NTS) ``params.pack_stages()`` shared, or (B, 2, NTS) per row.
        shafts: (1, NSH) ``params.pack_shafts()`` shared, or (B, 1, NSH) per row.
        tables: (q, 2N+1, 2, 4) ``train_tables(params, N)``, shared by the batch (the
            geometry, stiffness/friction modes and φ23 are the tables').
        steps_per_period: N; must match ``tables``.
        record: Keep only the last ``record`` points of each trajectory.
        start: Slot of the initial states (0..q-1), shared.

    Returns:
        (B, record, 30). Row j is bit-identical to `period_map` on trajectory j.
    """
    n = _steps(steps_per_period)
    if not isinstance(tables, np.ndarray) or tables.ndim != 4 or tables.shape[1:] != (2 * n + 1, 2, 4):
        got = getattr(tables, "shape", type(tables).__name__)
        raise ValueError(
            f"`tables` must be train_tables(params, {n}) of shape (q, {2 * n + 1}, 2, 4), got {got}."
        )
    q = tables.shape[0]
    xs = _state("x0", x0, batch=True)
    b = xs.shape[0]
    om = _frequencies(omegas, q, b)
    sc = _batch_coefs("stages", stages, b, (N_STAGES, NTS))
    shc = _batch_coefs("shafts", shafts, b, (N_STAGES - 1, NSH))
    if np.any((shc[:, 0, SH_RIGID] != 0.0) & np.any(xs[:, SHAFT:] != 0.0, axis=1)):
        raise ValueError("`x0` must have the shaft twist x[28:30] = 0 in rows with a rigid shaft.")
    k0 = _start(start, q)
    r = _record(record, om.shape[1])
    out = np.empty((b, r, N_STATE))
    _advance_batch(xs, om, sc, shc, tables, n, k0, out, om.shape[1] - r)
    return out


def advance_batch(xs, omegas, stages, shafts, tables, steps_per_period, start, out) -> None:
    """Hot-loop form of `period_map_batch`: ``xs`` (B, 30) advanced in place, no checks.

    ``omegas`` (B, P, q), ``stages`` (B, 2, NTS), ``shafts`` (B, 1, NSH), ``out``
    (B, P, 30); contiguous float64, validated by the caller.
    """
    _advance_batch(xs, omegas, stages, shafts, tables, steps_per_period, start, out, 0)


def time_history(
    x0,
    omegas,
    *,
    params: TwoStageParams | None = None,
    steps_per_period: int = 256,
    start: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """The state after every RK4 step over ``omegas`` (P, q).

    Returns:
        ``(tau, X)``: (P q N + 1,) times and (P q N + 1, 30) states; ``X[q N k]`` are the
        points of `period_map` (bit-identical). Row i lies at θ1 = 2π start + 2π i / N.
    """
    params = _params(params)
    n = _steps(steps_per_period)
    q = params.mesh1_periods
    x = _state("x0", x0, batch=False, rigid=params.rigid_shaft)
    om = _frequencies(omegas, q, None)
    k0 = _start(start, q)
    sc, shc = params.pack()
    rows = om.shape[0] * q * n + 1
    tau = np.empty(rows)
    xs = np.empty((rows, N_STATE))
    _time_history(x, om, sc, shc[0], train_tables(params, n), n, k0, tau, xs)
    return tau, xs


def rhs(x, *, params: TwoStageParams | None = None, theta1: float = 0.0, omega: float = 1.0) -> np.ndarray:
    """The kernel's RHS at state ``x`` (30,), input mesh phase θ1 and Ω1, with exact tables.

    Mesh 2 is evaluated at θ2 = (z3/z2) θ1 + φ23. For references and checks (the oracle,
    the Jacobian); it calls the kernel's compiled RHS, so it is no second copy.
    """
    params = _params(params)
    x = _state("x", x, batch=False)
    theta1 = v.finite("theta1", theta1)
    omega = v.positive("omega", omega)
    t = np.empty((2, 4))
    p1, p2 = params.stage1, params.stage2
    th2 = float(params.ratio) * theta1 + params.phase23
    dyn.contact_columns(p1.geometry, p1.stiffness, p1.friction, np.array([theta1 / TWO_PI]), t[0:1])
    dyn.contact_columns(p2.geometry, p2.stiffness, p2.friction, np.array([th2 / TWO_PI]), t[1:2])
    t[0, T_COS] = math.cos(theta1 + p1.phi)
    t[1, T_COS] = math.cos(th2 + p2.phi)
    sc, shc = params.pack()
    out = np.empty(N_STATE)
    rhs_nb(x, sc, shc[0], t[0], t[1], omega, out)
    return out
