"""The two-stage kernel's API: shapes, finiteness, batch = single bit for bit, tables, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gear_env import dynamics as dyn
from gear_env import train_dynamics as td
from gear_env.params import GearGeometry, ModelParams
from gear_env.train_params import NSH, NTS, TwoStageParams

N = 32


def test_defaults_common_period_and_layout():
    p = TwoStageParams()
    assert (p.mesh1_periods, p.mesh2_periods) == (5, 2)  # z3/z2 = 28/70 = 2/5
    sc, shc = p.pack()
    assert sc.shape == (2, NTS) and shc.shape == (1, NSH)
    keep = np.arange(dyn.NC) != dyn.C_FM  # stage 1's row is the single pair's (its f_m: the train's load)
    assert np.array_equal(sc[0, : dyn.NC][keep], ModelParams().pack()[keep])
    assert sc[0, dyn.C_FM] == pytest.approx(0.1 * (1 - 0.147), rel=1e-15)
    assert sc[1, td.TS_RATIO] == 0.4 and sc[0, td.TS_RATIO] == 1.0
    assert td.N_STATE == 30 == len(td.STATE_NAMES)
    assert td.STATE_NAMES[:4] == ("X1", "X1'", "Y1", "Y1'") and td.STATE_NAMES[14] == "X3"
    assert (td.STATE_NAMES[td.XA], td.STATE_NAMES[td.XB], td.STATE_NAMES[td.S_TWIST]) == ("x_a", "x_b", "s")


def test_period_map_shapes_and_finite():
    p = TwoStageParams()
    om = np.full((6, 5), 0.9)
    pts = td.period_map(np.zeros(30), om, params=p, steps_per_period=N)
    assert pts.shape == (6, 30) and np.all(np.isfinite(pts))
    assert np.any(pts[:, td.XB] != 0.0) and np.any(pts[:, td.S_TWIST] != 0.0)  # both meshes, the shaft
    assert td.period_map(np.zeros(30), om, params=p, steps_per_period=N, record=2).shape == (2, 30)
    # The common-period points are rows of the mesh-period and time-history outputs, bit for bit.
    mp = td.mesh_period_map(np.zeros(30), om.reshape(-1), params=p, steps_per_period=N)
    assert np.array_equal(mp[4::5], pts)
    mp2 = td.mesh_period_map(np.zeros(30), om.reshape(-1), params=p, steps_per_period=N, start=2)
    pts2 = td.period_map(np.zeros(30), om, params=p, steps_per_period=N, start=2)
    assert np.array_equal(mp2[4::5], pts2) and not np.array_equal(pts2, pts)  # the slot matters
    tau, xs = td.time_history(np.zeros(30), om[:2], params=p, steps_per_period=N)
    assert xs.shape == (2 * 5 * N + 1, 30) and np.array_equal(xs[5 * N :: 5 * N], pts[:2])
    assert tau[-1] == pytest.approx(2 * 5 * 2 * math.pi / 0.9, rel=1e-13)


def test_batch_rows_are_bit_identical_to_single():
    p = TwoStageParams()
    rng = np.random.default_rng(3)
    b = 5
    x0 = rng.normal(0, 0.3, (b, 30))
    om = rng.uniform(0.6, 1.4, (b, 4, 5))
    sc, shc = p.pack()
    scs = np.repeat(sc[None], b, axis=0)
    scs[2, 1, dyn.C_DXI] = 0.05  # per-row damping on mesh 2
    shs = np.repeat(shc[None], b, axis=0)
    shs[3, 0, td.SH_KS] = 0.5  # per-row shaft
    tab = td.train_tables(p, N)
    out = td.period_map_batch(x0, om, scs, shs, tab, N)
    assert out.shape == (b, 4, 30)
    for j in range(b):
        pj = p.replace(shaft_stiffness=0.5) if j == 3 else p
        want = np.empty((4, 30))
        td.advance_nb(x0[j].copy(), om[j], scs[j], shs[j, 0], tab, N, 0, want, 0)
        assert np.array_equal(out[j], want)
        if j != 2:  # row 2's Δξ is set on the packed row only
            assert np.array_equal(out[j], td.period_map(x0[j], om[j], params=pj, steps_per_period=N))
    shared = td.period_map_batch(x0, om, sc, shc, tab, N, record=1)
    assert np.array_equal(shared[0], td.period_map(x0[0], om[0], params=p, steps_per_period=N, record=1))


def test_tables_stage1_is_the_single_pair_and_stage2_on_its_grid():
    p = TwoStageParams(stage2=TwoStageParams().stage2.replace(stiffness="contact-length"))
    tab = td.train_tables(p, N)
    assert tab.shape == (5, 2 * N + 1, 2, 4)
    for k in range(5):
        assert np.array_equal(tab[k, :, 0], dyn.mesh_tables(p.stage1, N))
    # q N / p = 80 steps per stage-2 period: with φ23 = 0 mesh 2 sits on mesh_tables(stage2, 80).
    n2 = 5 * N // 2
    t2 = dyn.mesh_tables(p.stage2, n2)
    flat = np.concatenate([tab[k, :-1, 1] for k in range(5)] + [tab[4, -1:, 1]])  # 2 q N + 1 rows
    idx = np.arange(flat.shape[0]) % (2 * n2)  # θ1 = π m / N is θ2 = (p/q) π m / N = π m / N2
    assert np.allclose(flat, t2[idx], rtol=0, atol=1e-13)
    assert np.abs(flat[:, dyn.T_KAPPA] - 1.0).max() > 0.03  # the contact-length mode is on
    # Slot boundaries agree (the end of slot k is the start of slot k + 1).
    assert np.array_equal(tab[:-1, -1, 1], tab[1:, 0, 1])


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: td.period_map(np.zeros(14), np.ones((2, 5))), r"`x0` must have shape \(30,\)"),
        (lambda: td.period_map(np.zeros(30), np.ones((2, 4))), r"`omegas` must have shape \(P, 5\)"),
        (lambda: td.period_map(np.zeros(30), -np.ones((2, 5))), r"`omegas` must be finite mesh frequencies"),
        (lambda: td.period_map(np.full(30, np.nan), np.ones((2, 5))), r"`x0` must be finite"),
        (lambda: td.period_map(np.zeros(30), np.ones((2, 5)), steps_per_period=7.5), r"`steps_per_period`"),
        (lambda: td.period_map(np.zeros(30), np.ones((2, 5)), start=5), r"`start` must be a slot"),
        (lambda: TwoStageParams(eps2=1.2), r"`eps2` must be a compliance share"),
        (lambda: TwoStageParams(k_ratio=float("nan")), r"`k_ratio` must be a finite number"),
        (lambda: TwoStageParams(stage2=ModelParams()), r"`stage2.f_m` must be 0"),
        (lambda: TwoStageParams().replace(z3=29), r"unknown two-stage parameter 'z3'"),
        (lambda: GearGeometry(z1=28.5), r"`z1` must be an integer"),
        (lambda: td.period_map(np.ones(30), np.ones((2, 5)), params=TwoStageParams(rigid_shaft=True)),
         r"shaft twist x\[28:30\] = 0"),
    ],
)
def test_bad_input_is_one_sentence(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def _dop853(p, y0, omega, n_mesh):
    from scipy.integrate import solve_ivp

    y = np.array(y0, dtype=float)
    for k in range(n_mesh):
        def f(t, yy, k=k):
            return td.rhs(yy, params=p, theta1=2 * math.pi * k + omega * t, omega=omega)

        y = solve_ivp(f, (0.0, 2 * math.pi / omega), y, method="DOP853", rtol=1e-11, atol=1e-13).y[:, -1]
    return y


def test_fourth_order_and_dop853_agreement_on_a_smooth_case():
    """The tabulated RK4 map against an adaptive integrator of the same RHS at continuous θ1.

    `td.rhs` evaluates mesh 2 at θ2 = (z3/z2) θ1 + φ23 directly (no table), so a table
    row at a wrong stage-2 phase would show here. Smooth case: μ = 0, constant κ, both
    meshes loaded beyond their backlash (f_m = 3), the TE of both meshes acting, φ23 = 0.4.
    Measured: 2.8e-6, 1.8e-7, 1.1e-8 at N = 64, 128, 256 (ratios 16.0, 16.0).
    """
    base = TwoStageParams()
    p = TwoStageParams(phase23=0.4, stage1=ModelParams(mu=0.0, f_m=3.0), stage2=base.stage2.replace(mu=0.0))
    y0 = np.zeros(30)
    y0[td.XA], y0[td.XB] = 4.0, 1.25 + 0.5
    ref = _dop853(p, y0, 0.85, 10)
    errs = [np.abs(td.mesh_period_map(y0, np.full(10, 0.85), params=p, steps_per_period=n)[-1] - ref).max()
            for n in (64, 128, 256)]  # fmt: skip
    ratios = [errs[0] / errs[1], errs[1] / errs[2]]
    assert all(13.0 < r < 19.0 for r in ratios), (errs, ratios)
    assert errs[-1] < 3e-8


def test_dop853_agreement_with_friction_and_contact_length_stiffness():
    # λ, Λ and κ = L/mean L have kinks where contact lines enter or leave the zone, so RK4
    # is below fourth order here (measured 2.0e-6, 5.4e-7, 1.5e-7 at N = 256, 512, 1024,
    # the shaft twist, the slowest and least damped mode, carrying the largest error).
    p = TwoStageParams(phase23=0.4, stage1=ModelParams(stiffness="contact-length"))
    ref = _dop853(p, np.zeros(30), 0.85, 10)
    pts = td.period_map(np.zeros(30), np.full((2, 5), 0.85), params=p, steps_per_period=256)
    assert np.abs(pts[-1] - ref).max() < 5e-6, np.abs(pts[-1] - ref).max()


@pytest.mark.parametrize("alpha", [0.0, 0.5])
def test_static_equilibrium_of_the_loaded_train(alpha):
    """By hand from the statics of the train: F1 = T_1/r1b, T_s = r2b F1 (1 − α), F2 = T_s / r3b.

    Nondimensionally: mesh 1 carries f1 = f_m beyond its backlash, the shaft twists by
    s = (1 − α) f_m / k_s, mesh 2 carries F2 / (k_m2 b_1) = G (1 − α) f_m / ρ_k beyond
    β_r, and each bearing balances its share k_i2 f of its mesh force. With no TE and no
    friction the RHS vanishes there.
    """
    base = TwoStageParams()
    p = TwoStageParams(stage1=ModelParams(f_at=0.0, mu=0.0), stage2=base.stage2.replace(f_at=0.0, mu=0.0),
                       load_on_gear2=alpha)  # fmt: skip
    g = p.stage1.geometry.r2b / p.stage2.geometry.r1b
    x = np.zeros(30)
    for off, mp, f, b in ((0, p.stage1, 0.1, 1.0),
                          (14, p.stage2, g * (1 - alpha) * 0.1 / p.k_ratio, p.backlash_ratio)):  # fmt: skip
        k1, k2 = mp.k1, mp.k2_values
        x[off + 2] = -k2[1] * f / k1[1]
        x[off + 4] = k2[2] * f / k1[2]
        x[off + 8] = k2[4] * f / k1[4]
        x[off + 10] = -k2[5] * f / k1[5]
        x[off + 12] = b + f
    x[td.S_TWIST] = (1 - alpha) * 0.1 / p.shaft_stiffness
    d = td.rhs(x, params=p, theta1=0.3, omega=0.9)
    assert np.abs(d).max() < 1e-15, np.abs(d).max()
    # The same statics hold with a rigid shaft (the twist state unused).
    x[td.S_TWIST] = 0.0
    assert np.abs(td.rhs(x, params=p.replace(rigid_shaft=True), theta1=0.3, omega=0.9)).max() < 1e-15
