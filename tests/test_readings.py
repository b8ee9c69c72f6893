"""Readings of the paper (issue 13): coupling, friction, and the untouched default model."""

import hashlib

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from gear_env import dynamics as dyn
from gear_env.analysis.lyapunov import lyapunov_sweep
from gear_env.geometry import GearGeometry, pack_geometry, sliding_sign_nb
from gear_env.noise import mesh_frequencies
from gear_env.params import C_LINCOUPLE, C_MU, NC, ModelParams

ZERO = np.zeros(dyn.N_STATE)
GEOM = GearGeometry()
PITCH_PHASE = GEOM.u_pitch / GEOM.p_bt  # φ_m at which the paper's contact point is at P


def _h(a) -> str:
    return hashlib.sha256(np.ascontiguousarray(a, dtype=np.float64).tobytes()).hexdigest()


# Computed on main at 7006504 (before the readings existed) with the script in the test
# body: the default model must stay bit-identical.
MAIN = {
    "pack": "3f254012d1370af8c4d70615e9cf1b5c4a734ffdf04f3d65c012de401513fed6",
    "tab-constant": "48a54aa8b34eb031f26f39c4fa2acbddc10716729beffdabd8d14f4feba4b113",
    "tab-contact-length": "f6d56c872caa6443ce6307b545db9865ed8d29f462a30b90fa0008b351eb37b0",
    "map-constant": "20f66d302ac813402c6a17b9c7180f5f96f4c7b54a291adf840ffebb9df6fac9",
    "map-contact-length": "0ed285dcc8ed1aa5027e74b4ea70c30464d2f50eb75524857e29911c00acb45b",
    "hist-constant": "ae88bfd867d77a4e40a462173541c90a310ac4b6ecb0d51bc7830f20c142e505",
    "hist-contact-length": "3b6953c7fd2c60e1b28cf2c3a5e29f8abce9c51c4b247742df8d975e1fbe2e8e",
    "lyapunov": ("-0x1.03adaa2174801p-8", "0x1.285d468932319p-6"),
}


@pytest.mark.parametrize("stiffness", ["constant", "contact-length"])
def test_default_model_is_bit_identical_to_main(stiffness):
    p = ModelParams(stiffness=stiffness)
    c = p.pack()
    assert c.shape == (NC,) and _h(c[:33]) == MAIN["pack"] and c[C_LINCOUPLE] == 0.0
    assert _h(dyn.mesh_tables(p, 64)) == MAIN[f"tab-{stiffness}"]
    om = mesh_frequencies(1.1, 0.00522, 60, np.random.default_rng(3))
    assert _h(dyn.period_map(ZERO, om, params=p, steps_per_period=64)) == MAIN[f"map-{stiffness}"]
    hist = dyn.time_history(ZERO, om[:5], params=p, steps_per_period=64)[1]
    assert _h(hist) == MAIN[f"hist-{stiffness}"]


def test_default_lyapunov_is_bit_identical_to_main():
    lam, _ = lyapunov_sweep(None, [0.7, 1.2], variance=0.00522, transient=50, n_periods=100,
                            steps_per_period=64)
    assert tuple(float(x).hex() for x in lam) == MAIN["lyapunov"]


@pytest.mark.parametrize("field, bad", [("coupling", "printed"), ("friction", "sign"),
                                        ("friction", None)])
def test_bad_reading_raises_one_sentence(field, bad):
    with pytest.raises(ValueError, match=f"`{field}` must be one of"):
        ModelParams(**{field: bad})


def _accel(p, x13, theta=1.0, x14=0.0, omega=1.0):
    f = dyn.make_rhs(p, omega)
    y = ZERO.copy()
    y[12], y[13] = x13, x14
    return f(theta / omega, y)


def test_linear_coupling_makes_the_bearing_coupling_linear():
    # Paper as printed: x4' = ... − k22 x13. Inside the backlash (|x13| < b) MODEL.md's
    # f(x13) = 0 exerts no bearing force; the printed reading does, linearly, everywhere.
    lin = ModelParams(coupling="linear", mu=0.0)
    dflt = ModelParams(mu=0.0)
    k22 = lin.k2_values[1]
    x13s = np.array([-3.0, -1.5, -0.5, 0.25, 0.9, 2.0, 4.0])
    a4 = np.array([_accel(lin, x)[3] for x in x13s])
    a0 = _accel(lin, 0.0)[3]
    assert np.allclose(a4 - a0, -k22 * x13s, rtol=1e-13, atol=1e-15)
    # Every bearing coordinate (i = 1..6) is linear: second differences vanish.
    acc = np.array([_accel(lin.replace(mu=0.01), x) for x in np.linspace(-3, 3, 7)])
    for i in (1, 3, 5, 7, 9, 11):
        assert np.abs(np.diff(acc[:, i], 2)).max() < 1e-12
    # The default has no bearing force inside the backlash.
    assert _accel(dflt, 0.5)[3] == _accel(dflt, 0.0)[3] == 0.0
    # The mesh spring keeps the backlash in both readings: inside |x13| < b the mesh
    # equation's x13-dependence is only the bearing feedback x4' − x10'.
    a = _accel(lin, 0.5)
    b = _accel(lin, 0.0)
    assert np.isclose(a[13] - b[13], (a[3] - a[9]) - (b[3] - b[9]), rtol=0, atol=1e-15)
    a = _accel(lin, 2.0)
    b = _accel(lin, 0.0)
    assert np.isclose(a[13] - b[13], (a[3] - a[9]) - (b[3] - b[9]) - lin.k71 * (2.0 - lin.b))


def test_eta_friction_flips_exactly_at_the_pitch_line():
    g = pack_geometry(GEOM)
    eps = 1e-12
    assert sliding_sign_nb(PITCH_PHASE - eps, g)[0] == -1.0
    assert sliding_sign_nb(PITCH_PHASE + eps, g)[0] == 1.0
    assert sliding_sign_nb(0.0, g)[0] == -1.0  # contact starts at A, on the approach side
    # The friction force on X1 (x2' = −μ η M_1 with M_1 = 2 ξ12 x14) flips there.
    p = ModelParams(friction="eta", mu=0.01)
    omega = 1.3
    m1 = 2.0 * p.xi2[0] * 1.0
    before = _accel(p, 0.0, theta=2 * np.pi * (PITCH_PHASE - 1e-9), x14=1.0, omega=omega)[1]
    after = _accel(p, 0.0, theta=2 * np.pi * (PITCH_PHASE + 1e-9), x14=1.0, omega=omega)[1]
    assert np.isclose(before, +p.mu * m1, rtol=1e-12) and np.isclose(after, -p.mu * m1, rtol=1e-12)
    # With μ² the same force is μ times smaller.
    p2 = ModelParams(friction="eta-mu2", mu=0.01)
    assert p2.pack()[C_MU] == 0.01 * 0.01
    after2 = _accel(p2, 0.0, theta=2 * np.pi * (PITCH_PHASE + 1e-9), x14=1.0, omega=omega)[1]
    assert np.isclose(after2, -p2.mu**2 * m1, rtol=1e-12)


def test_eta_tables_hold_the_sign_and_the_signed_arms():
    n = 64
    tab = dyn.mesh_tables(ModelParams(friction="eta"), n)
    phase = np.arange(2 * n + 1) / (2 * n)
    eta = np.where(phase % 1.0 * GEOM.p_bt > GEOM.u_pitch, 1.0, -1.0)
    assert np.array_equal(tab[:, dyn.T_LAM], eta)
    u = phase % 1.0 * GEOM.p_bt
    arms = (GEOM.n1a + u) / GEOM.r1b + (GEOM.n2a - u) / GEOM.r2b
    assert np.allclose(tab[:, dyn.T_BIGLAM], eta * arms, rtol=1e-14)
    # The sign changes only where the contact point crosses P, and back at θ = 2π ≡ 0
    # (the next tooth starts at A).
    flips = np.flatnonzero(np.diff(tab[:, dyn.T_LAM]) != 0)
    assert flips.tolist() == [int(np.floor(PITCH_PHASE * 2 * n)), 2 * n - 1]
    # κ and cos are untouched by the friction reading, and "eta-mu2" shares the tables.
    assert np.array_equal(tab[:, 2:], dyn.mesh_tables(ModelParams(), n)[:, 2:])
    assert np.array_equal(tab, dyn.mesh_tables(ModelParams(friction="eta-mu2"), n))


@pytest.mark.parametrize("kw, n, tol", [
    (dict(coupling="linear"), 512, 1e-6),
    (dict(friction="eta"), 512, 2e-6),
    (dict(friction="eta", mu=0.5), 2048, 1e-4),
    (dict(coupling="linear", friction="eta-mu2", stiffness="contact-length"), 512, 1e-6),
])
def test_readings_agree_with_scipy_reference(kw, n, tol):
    # The kernel (tables at the RK4 stage phases) and an adaptive integrator of the same
    # RHS at continuous θ (make_rhs) agree. η jumps at the pitch line, so DOP853 is run
    # piecewise on each side of the jump, and RK4 across the jump is only first order
    # (measured at μ = 0.5: 1.8e-4, 2.0e-4, 4.7e-5, 2.2e-5 for N = 256..2048).
    p = ModelParams(**kw)
    omega, periods = 0.85, 30
    f = dyn.make_rhs(p, omega)
    period = 2 * np.pi / omega
    cuts = [0.0, PITCH_PHASE * period, period] if p.friction != "lambda" else [0.0, period]
    y = ZERO.copy()
    for _ in range(periods):
        for a, b in zip(cuts[:-1], cuts[1:], strict=True):
            y = solve_ivp(f, (a, b), y, method="DOP853", rtol=1e-11, atol=1e-13).y[:, -1]
    pts = dyn.period_map(ZERO, np.full(periods, omega), params=p, steps_per_period=n)
    assert np.abs(pts[-1] - y).max() < tol


def test_readings_change_the_dynamics():
    om = np.full(200, 1.1)
    ref = dyn.period_map(ZERO, om, steps_per_period=64)
    for kw in (dict(coupling="linear"), dict(friction="eta"), dict(friction="eta-mu2")):
        pts = dyn.period_map(ZERO, om, params=ModelParams(**kw), steps_per_period=64)
        assert np.abs(pts - ref).max() > 1e-6, kw
