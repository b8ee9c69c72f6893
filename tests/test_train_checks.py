"""Checks of the two-stage train that an error could not pass (issue 26, item 3).

Each check runs once on the kernel as built and once on a deliberately wrong term (a
sign, an index, a ratio), which it must reject. The mutations are built here, as wrong
packed coefficients handed to the kernel's public njit entry points or as a wrong
parameter shift; no source is edited at test time.

a. Single-pair limit (docs/MODEL.md, "Two-stage train", limits): a shaft that transmits
   no torque and the whole mean load on gear 2: stage 1 is `dynamics.period_map`'s
   trajectory over 1,000 stage-1 mesh periods with noise, to ≤ 1e-12 (measured: 0, bit
   for bit). Mutation: the mean-load term of mesh 1 with the wrong sign of gear 2's load
   (error 0.61 within 200 periods).
b. Rigid-shaft limit: the flexible shaft converges to the rigid one as k_s grows, error
   ≈ C / k_s (measured slopes −1.03, −1.00 over k_s = 10, 100, 1000; C ≈ 0.41 at
   ω = 0.8 over 8 common periods). Mutations: the rigid constraint with G ε3 / μ_e for
   G ε3 on A_2 (error plateaus at 0.54), and with K 1 % off (plateau 0.063).
c. Linear modes: the 15 natural frequencies from the mass and stiffness matrices of the
   16 physical coordinates (X, Y, Z of four gears and the four rotations r_b θ; one
   rigid-body mode) against the eigenvalues of the kernel RHS's Jacobian in the reduced
   coordinates, to ≤ 1e-9 (measured ≈ 2e-13). Mutation: the shaft torque into mesh 2
   without the mass ratio (G ε3 for G ε3 / μ_e): error 0.21.
d. Phase invariance: φ23 + 2π k z3/z2 from slot 0 equals φ23 from slot k, same Δω, to
   round-off (measured ≈ 2e-14 over 150 stage-1 periods). Mutations: the shift with
   z2/z3 for z3/z2, and with the wrong sign (errors 1.2 to 2.5).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from gear_env import dynamics as dyn
from gear_env import train_dynamics as td
from gear_env.noise import mesh_frequencies
from gear_env.train_params import SH_IN_A, SH_IN_S, SH_K, TwoStageParams

# ----------------------------------------------------------------------------------
# a. single-pair limit
# ----------------------------------------------------------------------------------


def _limit_run(stages=None, shafts=None, n_periods=1000, steps=256):
    p = TwoStageParams.single_pair_limit()
    sc, shc = p.pack()
    sc = sc if stages is None else stages
    shc = shc if shafts is None else shafts
    rng = np.random.default_rng(20261221)
    om = mesh_frequencies(1.2, 0.00522, n_periods, rng)  # ω = 1.2: chaotic under MODEL.md's defaults
    out = np.empty((n_periods, td.N_STATE))
    x = np.zeros(td.N_STATE)
    td.advance_mesh_nb(x, om, sc, shc[0], td.train_tables(p, steps), steps, 0, out)
    single = dyn.period_map(np.zeros(14), om, steps_per_period=steps)
    return np.abs(out[:, :14] - single).max(), p


def test_single_pair_limit_reproduces_the_single_stage_model():
    err, p = _limit_run()
    assert err <= 1e-12, err
    assert err == 0.0  # in fact bit for bit: S = 0 adds +0.0 to mesh 1's equation


def test_single_pair_limit_mutation_fails():
    p = TwoStageParams.single_pair_limit()
    sc, shc = p.pack()
    wrong = sc.copy()
    f_m, t2 = p.stage1.f_m, p.load_on_gear2 * p.stage1.f_m
    wrong[0, dyn.C_FM] = f_m - p.eps2 * (f_m + t2)  # sign of gear 2's load term flipped
    err, _ = _limit_run(stages=wrong, n_periods=200)
    assert err > 1e-3, err


# ----------------------------------------------------------------------------------
# b. rigid-shaft limit
# ----------------------------------------------------------------------------------

OMEGA_B, P_B, N_B = 0.8, 8, 256
K_SHAFT = (10.0, 100.0, 1000.0)  # 1000: ω_s = sqrt(K k_s) ≈ 45, ω_s h ≈ 1.4 < 2.78 (RK4 stable)


def _run_packed(p: TwoStageParams, stages, shafts, omega, periods, steps):
    om = np.full((1, periods, p.mesh1_periods), omega)
    return td.period_map_batch(np.zeros((1, 30)), om, stages, shafts, td.train_tables(p, steps), steps)[0]


def _rigid_errors(rigid_shafts=None):
    pr = TwoStageParams(rigid_shaft=True)
    sc, shc = pr.pack()
    ref = _run_packed(pr, sc, shc if rigid_shafts is None else rigid_shafts, OMEGA_B, P_B, N_B)
    errs = []
    for ks in K_SHAFT:
        pf = TwoStageParams(shaft_stiffness=ks)
        got = td.period_map(np.zeros(30), np.full((P_B, 5), OMEGA_B), params=pf, steps_per_period=N_B)
        errs.append(np.abs(got[:, :28] - ref[:, :28]).max())
    return np.array(errs)


def test_rigid_shaft_limit_converges_as_one_over_k():
    errs = _rigid_errors()
    slopes = np.diff(np.log(errs)) / np.diff(np.log(K_SHAFT))
    assert np.all(np.abs(slopes + 1.0) < 0.1), (errs, slopes)  # error ~ C / k_s
    assert errs[-1] < 1e-3, errs


@pytest.mark.parametrize("mutation", ["mass ratio in A_2", "K 1 % off"])
def test_rigid_shaft_limit_mutation_fails(mutation):
    pr = TwoStageParams(rigid_shaft=True)
    shc = pr.pack_shafts().copy()
    g = pr.radius_ratio
    if mutation == "mass ratio in A_2":
        shc[0, SH_IN_A] = g * pr.eps3 / pr.mass_ratio  # G ε3 / μ_e for G ε3 (measured plateau 0.54)
    else:
        shc[0, SH_K] *= 1.01  # measured plateau 0.063
    errs = _rigid_errors(rigid_shafts=shc)
    slopes = np.diff(np.log(errs)) / np.diff(np.log(K_SHAFT))
    assert not (np.all(np.abs(slopes + 1.0) < 0.1) and errs[-1] < 1e-3), (errs, slopes)
    assert errs[-1] > 1e-2


# ----------------------------------------------------------------------------------
# c. linear modes: physical M, K against the kernel's Jacobian
# ----------------------------------------------------------------------------------


def _undamped(mp):
    # No damping, no friction: the natural frequencies (k_i2 kept at their derived values).
    return mp.replace(xi1=(0.0,) * 7, xi2=(0.0,) * 7, k2=mp.k2_values, mu=0.0)


def _mode_params(**kw):
    p0 = TwoStageParams(**kw)
    return p0.replace(stage1=_undamped(p0.stage1), stage2=_undamped(p0.stage2), shaft_damping=0.0)


def _mass_stiffness(p: TwoStageParams):
    """M q'' + K q = 0 in q = (X1 Y1 Z1 X2 Y2 Z2 X3 Y3 Z3 X4 Y4 Z4 u1 u2 u3 u4), u_i = r_ib θ_i / b_1.

    From docs/MODEL.md, "Two-stage train": bearing masses m_i / m_e1 = 1/k_i2 (stage 1) and
    μ_e / k_i2' (stage 2, k_i2' its own-unit coupling), bearing stiffnesses k_i1 m_i
    (stage 2: × ω_r²); inertias I_i / (r_ib² m_e1) = 1/(1 − ε2), 1/ε2, μ_e/ε3, μ_e/(1 − ε3);
    mesh stiffnesses 1 and ρ_k on δ1 = u1 − u2 + Y1 − Y2, δ2 = u3 − u4 + Y3 − Y4; the
    shaft k_s on s = u2 − G u3 (force k_s s at r2b, G k_s s at r3b). Z is driven by the
    mesh (k_i2 δ per unit mass, MODEL.md's one-way coupling); X is free (μ = 0).
    """
    s1, s2 = p.stage1, p.stage2
    w2, g, e2, e3, mu = p.time_ratio**2, p.radius_ratio, p.eps2, p.eps3, p.mass_ratio
    ks, rk = p.shaft_stiffness, p.k_ratio
    n = 16
    m = np.zeros((n, n))
    k = np.zeros((n, n))
    d1 = np.zeros(n)
    d1[[12, 1]], d1[[13, 4]] = 1.0, -1.0
    d2 = np.zeros(n)
    d2[[14, 7]], d2[[15, 10]] = 1.0, -1.0
    sh = np.zeros(n)
    sh[13], sh[14] = 1.0, -g
    ka1, ka2, kb1, kb2 = s1.k1, s1.k2_values, s2.k1, s2.k2_values
    for o, kk1, kk2, scale, mass, rho, d in ((0, ka1, ka2, 1.0, 1.0, 1.0, d1), (6, kb1, kb2, w2, mu, rk, d2)):
        m[o, o], k[o, o] = 1.0, scale * kk1[0]  # X, driving gear
        m[o + 1, o + 1] = mass / kk2[1]  # Y, driving gear: m Y'' = −k_b Y − P
        k[o + 1, o + 1] = scale * kk1[1] * mass / kk2[1]
        k[o + 1] += rho * d
        m[o + 2, o + 2], k[o + 2, o + 2] = 1.0, scale * kk1[2]  # Z'' = −k Z + k_32 δ
        k[o + 2] -= scale * kk2[2] * d
        m[o + 3, o + 3], k[o + 3, o + 3] = 1.0, scale * kk1[3]  # X, driven gear
        m[o + 4, o + 4] = mass / kk2[4]  # Y, driven gear: m Y'' = −k_b Y + P
        k[o + 4, o + 4] = scale * kk1[4] * mass / kk2[4]
        k[o + 4] -= rho * d
        m[o + 5, o + 5], k[o + 5, o + 5] = 1.0, scale * kk1[5]  # Z'' = −k Z − k_62 δ
        k[o + 5] += scale * kk2[5] * d
    m[12, 12] = 1.0 / (1.0 - e2)
    k[12] += d1
    m[13, 13] = 1.0 / e2
    k[13] += -d1 + ks * sh
    m[14, 14] = mu / e3
    k[14] += rk * d2 - g * ks * sh
    m[15, 15] = mu / (1.0 - e3)
    k[15] -= rk * d2
    return m, k


def _route_matrices(p):
    lam = np.linalg.eigvals(np.linalg.solve(*_mass_stiffness(p)))
    assert np.abs(lam.imag).max() < 1e-12 and lam.real.min() > -1e-12
    w = np.sort(np.sqrt(np.abs(lam.real)))
    assert w[0] < 1e-6  # the rigid-body rotation of the train
    return w[1:]


def _route_jacobian(stages, shafts, d=1e-3):
    # The kernel's RHS is affine in contact (κ = 1, μ = 0): central differences are exact
    # up to round-off. Both meshes far beyond their backlash.
    x0 = np.zeros(30)
    x0[td.XA], x0[td.XB] = 5.0, 5.0
    t = np.array([0.0, 0.0, 1.0, 1.0])
    jac = np.empty((30, 30))
    fa, fb = np.empty(30), np.empty(30)
    for i in range(30):
        a, b = x0.copy(), x0.copy()
        a[i] += d
        b[i] -= d
        td.rhs_nb(a, stages, shafts[0], t, t, 1.0, fa)
        td.rhs_nb(b, stages, shafts[0], t, t, 1.0, fb)
        jac[:, i] = (fa - fb) / (2 * d)
    return np.linalg.eigvals(jac)


def _mode_error(p, stages, shafts):
    """Max distance between the Jacobian's eigenvalues and ±i ω of the M, K route."""
    w_m = _route_matrices(p)
    ev = _route_jacobian(stages, shafts)
    w_j = np.sort(np.abs(ev.imag))[::2]  # each ±i ω pair once
    return max(np.abs(ev.real).max(), np.abs(w_m - w_j).max()), w_m


@pytest.mark.parametrize("shaft_stiffness", [0.1, 2.0])
def test_linear_modes_two_routes_agree(shaft_stiffness):
    p = _mode_params(shaft_stiffness=shaft_stiffness)
    err, w_m = _mode_error(p, *p.pack())
    assert w_m.shape == (15,)
    assert err <= 1e-9, err
    # The torsional mode of the shaft is the lowest with the default shaft.
    if shaft_stiffness == 0.1:
        assert w_m[0] < 0.3


def test_linear_modes_mutation_fails():
    p = _mode_params()
    sc, shc = p.pack()
    wrong = shc.copy()
    wrong[0, SH_IN_S] = p.radius_ratio * p.eps3  # μ_e dropped from the shaft torque on mesh 2
    err, _ = _mode_error(p, sc, wrong)
    assert err > 1e-3, err


# ----------------------------------------------------------------------------------
# d. phase invariance
# ----------------------------------------------------------------------------------

PHI23 = 0.37


def _phase_pair(k, shift):
    om = mesh_frequencies(0.8, 0.00522, 150, np.random.default_rng(5))
    x0 = np.random.default_rng(1).normal(0.0, 0.2, 30)
    a = td.mesh_period_map(x0, om, params=TwoStageParams(phase23=PHI23 + shift), steps_per_period=64, start=0)
    b = td.mesh_period_map(x0, om, params=TwoStageParams(phase23=PHI23), steps_per_period=64, start=k)
    return np.abs(a - b).max()


@pytest.mark.parametrize("k", [1, 2, 3])
def test_phase_invariance(k):
    assert _phase_pair(k, 2 * math.pi * k * 28 / 70) <= 1e-11


@pytest.mark.parametrize("k", [1, 3])
def test_phase_invariance_mutations_fail(k):
    assert _phase_pair(k, 2 * math.pi * k * 70 / 28) > 1e-3  # the inverse ratio
    assert _phase_pair(k, -2 * math.pi * k * 28 / 70) > 1e-3  # the wrong sign
