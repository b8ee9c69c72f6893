"""An independent numpy oracle of the two-stage RHS (docs/MODEL.md, "Two-stage train").

The oracle reads only `TwoStageParams`' dataclass fields (never ``pack()``) and writes
every equation of the section term by term: stage 2's coefficients converted from its own
units (time by ω_r = sqrt(ρ_k / μ_e), lengths by β_r), the base radii and G from the gear
table, the mean loads of the train, the shaft. It shares no code with the kernel; the
phase functions (λ, Λ, κ) are inputs, as in tests/test_oracle.py, with the same values on
both sides. The kernel's RHS must match to 1e-12 of the sum of |terms| of each equation;
a mutated oracle (one sign, one ratio, one index) must not.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from gear_env import train_dynamics as td
from gear_env.params import ModelParams
from gear_env.train_params import TwoStageParams

RTOL = 1e-12


def _base_radius(z, m_n, beta_deg, alpha_n_deg):
    # MODEL.md, "Gear geometry": r_b = (z m_n / cos β / 2) cos α_t, α_t = atan(tan α_n / cos β).
    beta = math.radians(beta_deg)
    alpha_t = math.atan(math.tan(math.radians(alpha_n_deg)) / math.cos(beta))
    return z * m_n / math.cos(beta) / 2 * math.cos(alpha_t)


def _backlash(x, b):
    return x - b if x > b else (x + b if x < -b else 0.0)


def _stage(x, c, lam, big_lam, kappa, cos_te, omega, extra, mutation=None):
    """One stage's 14 equations of MODEL.md (the single pair), + ``extra`` on the mesh equation.

    ``c`` holds the stage's coefficients in stage-1 units: xi1, xi2 (7), k1 (6), k71, k2 (7),
    f_at, f_m, mu, b, dxi, linear (bool). Returns (derivatives, sums of |terms|).
    """
    x1, x2, x3, x4, x5, x6, x7, x8, x9, x10, x11, x12, x13, x14 = x
    f = _backlash(x13, c["b"])
    fc = x13 if c["linear"] else f
    mm = [2 * c["xi2"][i] * x14 + c["k2"][i] * kappa * fc for i in range(7)]
    mu = c["mu"]

    def eq(terms):
        return sum(terms), sum(abs(t) for t in terms)

    d2 = eq([-2 * c["xi1"][0] * x2, -c["k1"][0] * x1, -mu * lam * mm[0]])
    d4 = eq([-2 * c["xi1"][1] * x4, -c["k1"][1] * x3, -mm[1]])
    d6 = eq([-2 * c["xi1"][2] * x6, -c["k1"][2] * x5, +mm[2]])
    d8 = eq([-2 * c["xi1"][3] * x8, -c["k1"][3] * x7, +mu * lam * mm[3]])
    d10 = eq([-2 * c["xi1"][4] * x10, -c["k1"][4] * x9, +mm[4]])
    d12 = eq([-2 * c["xi1"][5] * x12, -c["k1"][5] * x11, -mm[5]])
    sign10 = +1 if mutation == "Y2 sign" else -1
    terms = [
        -2 * (c["xi1"][6] + c["dxi"]) * x14,
        -c["k71"] * kappa * f,
        c["f_at"] * omega**2 * cos_te,
        c["f_m"],
        -mu * big_lam * mm[6],
        extra,
    ]
    d14 = (d4[0] + sign10 * d10[0] + sum(terms), d4[1] + d10[1] + sum(abs(t) for t in terms))
    vals = [x2, d2, x4, d4, x6, d6, x8, d8, x10, d10, x12, d12, x14, d14]
    out = [v[0] if isinstance(v, tuple) else v for v in vals]
    scale = [v[1] if isinstance(v, tuple) else abs(v) for v in vals]
    return out, scale, f


def _coefs(m: ModelParams, time=1.0, length=1.0, f_m=None):
    # A stage's coefficients in stage-1 units: damping × ω_r, stiffness × ω_r², b and f_at × β_r.
    k2 = m.k2 if m.k2 is not None else tuple(m.k71 * v / m.xi1[6] for v in m.xi2)  # k_i2 = k71 ξ_i2/ξ71
    return {
        "xi1": [time * v for v in m.xi1],
        "xi2": [time * v for v in m.xi2],
        "k1": [time**2 * v for v in m.k1],
        "k71": time**2 * m.k71,
        "k2": [time**2 * v for v in k2],
        "f_at": length * m.f_at,
        "f_m": m.f_m if f_m is None else f_m,
        "mu": m.mu**2 if m.friction == "eta-mu2" else m.mu,
        "b": length * m.b,
        "dxi": time * m.delta_xi,
        "linear": m.coupling == "linear",
    }


def oracle_rhs(x, p: TwoStageParams, t1, t2, omega1, mutation=None):
    """dx/dτ of the 30 equations; t1, t2 = (λ, Λ, κ, cos) of each mesh; Ω1 = ``omega1``."""
    s1, s2 = p.stage1, p.stage2
    g1, g2 = s1.geometry, s2.geometry
    r2b = _base_radius(g1.z2, g1.m_n, g1.beta_deg, g1.alpha_n_deg)
    r3b = _base_radius(g2.z1, g2.m_n, g2.beta_deg, g2.alpha_n_deg)
    big_g = r2b / r3b
    w = math.sqrt(p.k_ratio / p.mass_ratio)
    e2, e3, mu_e = p.eps2, p.eps3, p.mass_ratio
    fm = s1.f_m
    t2_load = p.load_on_gear2 * fm
    shaft_static = (1 - p.load_on_gear2) * fm
    c1 = _coefs(s1, f_m=(1 - e2) * fm + e2 * t2_load)  # torque on gear 1 + ε2 t_2
    c2 = _coefs(s2, time=w, length=p.backlash_ratio, f_m=big_g * (1 - e3) * shaft_static / mu_e)
    omega2 = omega1 * g1.z2 ** -1 * g2.z1  # Ω2 = (z3/z2) Ω1
    # Mesh forces A_j = k71 κ f + 2 (ξ71 + Δξ) x'.
    f1 = _backlash(x[12], c1["b"])
    f2 = _backlash(x[26], c2["b"])
    a1 = c1["k71"] * t1[2] * f1 + 2 * (c1["xi1"][6] + c1["dxi"]) * x[13]
    a2 = c2["k71"] * t2[2] * f2 + 2 * (c2["xi1"][6] + c2["dxi"]) * x[27]
    k_big = e2 + big_g**2 * e3 / mu_e
    in_a = big_g * e3 / mu_e if mutation == "A2 ratio" else big_g * e3
    if p.rigid_shaft:
        s_force = (e2 * a1 + in_a * a2 - e2 * t2_load) / k_big
        ds, dsd, sd_scale = 0.0, 0.0, 0.0
    else:
        s_force = p.shaft_stiffness * x[28] + 2 * p.shaft_damping * x[29]
        terms = [e2 * a1, in_a * a2, -k_big * s_force, -e2 * t2_load]
        ds, dsd, sd_scale = x[29], sum(terms), sum(abs(t) for t in terms)
    into2 = -1 if mutation == "shaft sign" else 1
    o1, sc1, _ = _stage(x[0:14], c1, t1[0], t1[1], t1[2], t1[3], omega1, e2 * s_force, mutation)
    o2, sc2, _ = _stage(x[14:28], c2, t2[0], t2[1], t2[2], t2[3], omega2, into2 * big_g * e3 / mu_e * s_force)
    out = np.array(o1 + o2 + [ds, dsd])
    scale = np.array(sc1 + sc2 + [abs(ds), sd_scale])
    return out, scale


def _random_train(rng, rigid):
    def stage(f_m):
        return ModelParams(
            xi1=tuple(rng.uniform(0.001, 0.1, 7)),
            xi2=tuple(rng.uniform(0.001, 0.1, 7)),
            k1=tuple(rng.uniform(0.2, 1.5, 6)),
            k71=float(rng.uniform(0.5, 2.0)),
            f_at=float(rng.uniform(-0.5, 0.5)),
            f_m=f_m,
            mu=float(rng.choice([0.0, 0.01, 0.3])),
            b=float(rng.uniform(0.3, 2.0)),
            phi=float(rng.uniform(-1, 1)),
            coupling=str(rng.choice(["backlash", "linear"])),
            delta_xi=float(rng.choice([0.0, 0.1])),
            geometry=base.stage2.geometry if f_m == 0.0 else base.stage1.geometry,
        )

    base = TwoStageParams()
    return TwoStageParams(
        stage1=stage(float(rng.uniform(-0.3, 0.3))),
        stage2=stage(0.0),
        k_ratio=float(rng.uniform(0.3, 3.0)),
        mass_ratio=float(rng.uniform(0.3, 3.0)),
        backlash_ratio=float(rng.uniform(0.5, 2.0)),
        eps2=float(rng.uniform(0.05, 0.95)),
        eps3=float(rng.uniform(0.05, 0.95)),
        shaft_stiffness=float(rng.uniform(0.0, 5.0)),
        shaft_damping=float(rng.uniform(0.0, 0.1)),
        rigid_shaft=rigid,
        phase23=float(rng.uniform(-3, 3)),
        load_on_gear2=float(rng.choice([0.0, 1.0, rng.uniform(0, 1)])),
    )


def _cases(n=200, seed=20261221):
    rng = np.random.default_rng(seed)
    for trial in range(n):
        p = _random_train(rng, rigid=trial % 4 == 3)
        x = rng.normal(0.0, 1.5, 30)
        for j, b in ((12, p.stage1.b), (26, p.stage2.b * p.backlash_ratio)):
            sides = (b + rng.uniform(1e-6, 2), -b - rng.uniform(1e-6, 2), rng.uniform(-b, b))
            x[j] = sides[(trial + (j == 26)) % 3]  # above, below and inside each backlash
        if p.rigid_shaft:
            x[28:] = 0.0
        t1 = np.array([rng.uniform(-0.2, 0.1), rng.uniform(-1, 1), rng.uniform(0.9, 1.1), rng.uniform(-1, 1)])
        t2 = np.array([rng.uniform(-0.2, 0.1), rng.uniform(-1, 1), rng.uniform(0.9, 1.1), rng.uniform(-1, 1)])
        yield p, x, t1, t2, float(rng.uniform(0.05, 3.0))


def _kernel(p, x, t1, t2, omega):
    sc, shc = p.pack()
    out = np.empty(30)
    td.rhs_nb(x, sc, shc[0], t1, t2, omega, out)
    return out


def test_kernel_rhs_matches_oracle():
    worst, n, rigid = 0.0, 0, set()
    for p, x, t1, t2, omega in _cases():
        want, scale = oracle_rhs(x, p, t1, t2, omega)
        got = _kernel(p, x, t1, t2, omega)
        err = np.abs(got - want) / np.maximum(scale, 1e-300)
        worst = max(worst, float(err.max()))
        assert np.all(np.abs(got - want) <= RTOL * scale), (n, int(np.argmax(err)), err.max())
        n += 1
        rigid.add(p.rigid_shaft)
    assert n == 200 and rigid == {False, True} and worst <= RTOL


@pytest.mark.parametrize("mutation", ["shaft sign", "A2 ratio", "Y2 sign"])
def test_mutated_oracle_is_rejected(mutation):
    bad = 0
    for p, x, t1, t2, omega in _cases(n=40):
        want, scale = oracle_rhs(x, p, t1, t2, omega, mutation=mutation)
        got = _kernel(p, x, t1, t2, omega)
        bad += not np.all(np.abs(got - want) <= RTOL * scale)
    assert bad >= 30, bad


def test_public_rhs_evaluates_mesh2_at_its_phase():
    # td.rhs builds the tables itself: mesh 2 at θ2 = (z3/z2) θ1 + φ23, exact contact functions.
    from gear_env.geometry import contact_functions

    p = TwoStageParams(phase23=0.7, stage1=ModelParams(stiffness="contact-length"))
    x = np.random.default_rng(2).normal(0, 1, 30)
    x[12], x[26] = 1.6, 1.9
    theta1, omega = 2.3, 0.9
    l1, lam1, bl1 = contact_functions(theta1, p.stage1.geometry)
    th2 = 0.4 * theta1 + 0.7
    _, lam2, bl2 = contact_functions(th2, p.stage2.geometry)
    t1 = np.array([lam1, bl1, l1 / (p.stage1.geometry.contact_width * p.stage1.geometry.eps_alpha),
                   math.cos(theta1)])  # fmt: skip
    t2 = np.array([lam2, bl2, 1.0, math.cos(th2)])
    want, scale = oracle_rhs(x, p, t1, t2, omega)
    assert np.all(np.abs(td.rhs(x, params=p, theta1=theta1, omega=omega) - want) <= 1e-12 * scale)
