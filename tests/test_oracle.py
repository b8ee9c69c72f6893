"""An independent oracle of MODEL.md's right-hand side, checked against the kernel.

Everything on the oracle side is transcribed from ``/work/shared/MODEL.md`` (copy in
docs/MODEL.md) and shares no code with ``gear_env.dynamics`` or ``gear_env.geometry``:

- `oracle_rhs` is the "Equations" section written out in plain numpy, term by term,
  with k_i2 = k71 ξ_i2 / ξ71 derived here from the "Parameters" section.
- `oracle_contact` computes L, λ and Λ by numerical quadrature over the contact lines
  on the plane of action ("Gear geometry"), from the gear table alone; the kernel uses
  the closed forms of ``gear_env.geometry``.

The kernel's RHS is compared at the same (λ, Λ, κ, cos) values to 1e-12 relative to
the sum of the magnitudes of each equation's terms (floating-point reordering is the
only allowed difference). The quadrature is a midpoint rule in y with `N_QUAD` nodes
per contact line; its integrand has jumps where a line enters or leaves the zone of
action or crosses the pitch line, so its error is O(1/N_QUAD) ≈ 1e-5 of the face width
(measured against the kernel's tables at 65 phases: λ 8.9e-6, Λ 6.8e-6, κ 6.0e-6; the
mean of L 2.8e-7 relative); it is compared with the kernel's tables at `QUAD_TOL`.

Mutations checked by hand (flip one sign in dynamics.py, run this file, revert), each
caught by `test_kernel_rhs_matches_oracle` and by the continuous-phase test: −μλM_1 and
+μλM_4 (also the pitch-line sign test), −μΛM_7, each backlash branch x − b, x + b and 0
(also the backlash-edge spot values), and the TE forcing +f_at Ω² cos (also the θ = 0, π
spot values).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit

from gear_env import dynamics as dyn
from gear_env.params import GearGeometry, ModelParams

N_QUAD = 100_000  # midpoint nodes per contact line across the face width
QUAD_TOL = 5e-5  # stated accuracy of the quadrature for λ, Λ, κ (absolute); measured ≤ 9e-6
RTOL = 1e-12


# ----------------------------------------------------------------------------------
# The oracle (MODEL.md, transcribed)
# ----------------------------------------------------------------------------------


def oracle_backlash(x, b):
    """MODEL.md: f(x) = x − b (x > b), 0 (|x| ≤ b), x + b (x < −b)."""
    if x > b:
        return x - b
    if x < -b:
        return x + b
    return 0.0


def oracle_rhs(x, p: ModelParams, lam, big_lam, kappa, theta, omega):
    """dx/dτ of MODEL.md's 14 equations, plus the sum of |terms| of each equation.

    Reads the dataclass fields only (not ``pack()``); k_i2 is derived from MODEL.md's
    rule unless ``p.k2`` is given explicitly. ``p.coupling == "linear"`` is the paper's
    printed reading (MODEL.md, "Readings"): k_i2 κ x13 in M_i, the mesh spring keeps f.
    """
    xi1 = list(p.xi1)  # ξ11..ξ71
    xi2 = list(p.xi2)  # ξ12..ξ72
    k_sup = list(p.k1)  # k11..k61
    k71 = p.k71
    if p.k2 is None:
        k_2 = [k71 * xi2[i] / xi1[6] for i in range(7)]  # MODEL.md: k_i2 = k71 ξ_i2 / ξ71
    else:
        k_2 = list(p.k2)
    mu, fat, fm, phi, dxi = p.mu, p.f_at, p.f_m, p.phi, p.delta_xi
    x1, x2, x3, x4, x5, x6, x7, x8, x9, x10, x11, x12, x13, x14 = (float(v) for v in x)
    f = oracle_backlash(x13, p.b)
    fc = x13 if p.coupling == "linear" else f  # the bearing-coupling displacement
    M = [2.0 * xi2[i] * x14 + k_2[i] * kappa * fc for i in range(7)]  # M_1..M_7

    def eq(terms):
        return sum(terms), sum(abs(t) for t in terms)

    d2 = eq([-2 * xi1[0] * x2, -k_sup[0] * x1, -mu * lam * M[0]])
    d4 = eq([-2 * xi1[1] * x4, -k_sup[1] * x3, -M[1]])
    d6 = eq([-2 * xi1[2] * x6, -k_sup[2] * x5, +M[2]])
    d8 = eq([-2 * xi1[3] * x8, -k_sup[3] * x7, +mu * lam * M[3]])
    d10 = eq([-2 * xi1[4] * x10, -k_sup[4] * x9, +M[4]])
    d12 = eq([-2 * xi1[5] * x12, -k_sup[5] * x11, -M[5]])
    d14_terms = [
        d4[0],
        -d10[0],
        -2 * (xi1[6] + dxi) * x14,
        -k71 * kappa * f,
        fat * omega**2 * math.cos(theta + phi),
        fm,
        -mu * big_lam * M[6],
    ]
    d14 = (sum(d14_terms), d4[1] + d10[1] + sum(abs(t) for t in d14_terms[2:]))
    vals = [x2, d2, x4, d4, x6, d6, x8, d8, x10, d10, x12, d12, x14, d14]
    out = np.array([v[0] if isinstance(v, tuple) else v for v in vals])
    scale = np.array([v[1] if isinstance(v, tuple) else abs(v) for v in vals])
    return out, scale


class OracleGeometry:
    """MODEL.md's "Gear geometry" formulas, from the paper's gear table."""

    def __init__(self, z1=28, z2=70, m_n=4.0, beta_deg=18.0, alpha_n_deg=20.0, width=65.0):
        beta = math.radians(beta_deg)
        alpha_n = math.radians(alpha_n_deg)
        self.alpha_t = math.atan(math.tan(alpha_n) / math.cos(beta))
        m_t = m_n / math.cos(beta)
        r1, r2 = z1 * m_t / 2, z2 * m_t / 2
        self.r1b, self.r2b = r1 * math.cos(self.alpha_t), r2 * math.cos(self.alpha_t)
        r1a, r2a = r1 + m_n, r2 + m_n
        self.n1a = (self.r1b + self.r2b) * math.tan(self.alpha_t) - math.sqrt(r2a**2 - self.r2b**2)
        self.n2a = math.sqrt(r2a**2 - self.r2b**2)
        self.g_alpha = (
            math.sqrt(r1a**2 - self.r1b**2) + math.sqrt(r2a**2 - self.r2b**2)
            - (self.r1b + self.r2b) * math.tan(self.alpha_t)
        )
        self.p_bt = math.pi * m_t * math.cos(self.alpha_t)
        self.beta_b = math.atan(math.tan(beta) * math.cos(self.alpha_t))
        self.u_p = self.r1b * math.tan(self.alpha_t) - self.n1a
        self.width = width
        self.eps_alpha = self.g_alpha / self.p_bt
        self.eps_beta = width * math.tan(self.beta_b) / self.p_bt


def oracle_contact(theta, g: OracleGeometry, n=N_QUAD):
    """(L, λ, Λ) at mesh phase θ by midpoint quadrature over the contact lines.

    L is in units of face width [mm]; the arc-length factor 1/cos β_b is left out
    because it cancels in every ratio (MODEL.md).
    """
    phase = (theta / (2 * math.pi)) % 1.0
    dy = g.width / n
    y = (np.arange(n) + 0.5) * dy
    tb = math.tan(g.beta_b)
    j_lo = -1
    j_hi = int(math.ceil((g.g_alpha + g.width * tb) / g.p_bt)) + 1
    length = right = left = arm = 0.0
    for j in range(j_lo, j_hi + 1):
        u = (phase + j) * g.p_bt - y * tb
        inside = (u >= 0.0) & (u <= g.g_alpha)
        if not inside.any():
            continue
        ui = u[inside]
        sgn = np.sign(ui - g.u_p)
        s1 = (g.n1a + ui) / g.r1b
        s2 = (g.n2a - ui) / g.r2b
        length += ui.size * dy
        right += np.count_nonzero(ui > g.u_p) * dy
        left += np.count_nonzero(ui < g.u_p) * dy
        arm += float(np.sum(sgn * (s1 + s2))) * dy
    return length, (right - left) / length, arm / length


def oracle_mean_length(g: OracleGeometry, n_phase=400, n=20_000):
    """Mean of L over a mesh period, by the midpoint rule in the phase too."""
    phases = (np.arange(n_phase) + 0.5) / n_phase
    return float(np.mean([oracle_contact(2 * math.pi * ph, g, n)[0] for ph in phases]))


# Not cached: numba's cache is keyed on this file only, and the inlined kernel RHS lives
# in dynamics.py; a cached copy would hide a change there.
@njit(cache=False)
def _kernel_rhs(x, c, lam, big_lam, kappa, cos_te, omega2):
    # The kernel's one RHS (dynamics._rhs_s) on a (NC,) coefficient row: base 0, stride 1.
    s = (x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7], x[8], x[9], x[10], x[11], x[12], x[13])
    d = dyn._rhs_s(s, c, 0, 1, lam, big_lam, kappa, cos_te, omega2)
    out = np.empty(14)
    for i in range(14):
        out[i] = d[i]
    return out


# ----------------------------------------------------------------------------------
# Random operating points
# ----------------------------------------------------------------------------------


def _random_params(rng, stiffness, coupling="backlash"):
    xi1 = tuple(rng.uniform(0.001, 0.1, 7))
    xi2 = tuple(rng.uniform(0.001, 0.1, 7))
    k1 = tuple(rng.uniform(0.2, 1.5, 6))
    explicit_k2 = rng.random() < 0.25
    return ModelParams(
        xi1=xi1,
        xi2=xi2,
        k1=k1,
        k71=float(rng.uniform(0.5, 2.0)),
        k2=tuple(rng.uniform(0.0, 1.0, 7)) if explicit_k2 else None,
        f_at=float(rng.uniform(-0.5, 0.5)),
        f_m=float(rng.uniform(-0.3, 0.3)),
        mu=float(rng.choice([0.0, 0.01, rng.uniform(0.0, 0.5), 0.5])),
        b=float(rng.uniform(0.2, 2.0)),
        phi=float(rng.uniform(-math.pi, math.pi)),
        stiffness=stiffness,
        coupling=coupling,
        delta_xi=float(rng.choice([0.0, rng.uniform(0.0, 0.2)])),
    )


def _random_state(rng, b, side):
    x = rng.normal(0.0, 1.5, 14)
    if side == "above":
        x[12] = b + rng.uniform(1e-6, 3.0)
    elif side == "below":
        x[12] = -b - rng.uniform(1e-6, 3.0)
    else:  # inside the backlash gap
        x[12] = rng.uniform(-b, b)
    return x


@pytest.fixture(scope="module")
def geometry():
    return OracleGeometry()


def test_oracle_geometry_matches_model_md_figures(geometry):
    # MODEL.md: g_α ≈ 19.779 mm, p_bt ≈ 12.340 mm, u_P ≈ 10.329 mm, ε_α ≈ 1.603, ε_β ≈ 1.598.
    assert geometry.g_alpha == pytest.approx(19.779, abs=5e-4)
    assert geometry.p_bt == pytest.approx(12.340, abs=5e-4)
    assert geometry.u_p == pytest.approx(10.329, abs=5e-4)
    assert geometry.eps_alpha == pytest.approx(1.603, abs=5e-4)
    assert geometry.eps_beta == pytest.approx(1.598, abs=5e-4)


def test_kernel_rhs_matches_oracle(geometry):
    """≥ 200 random states × phases × parameter sets: kernel RHS = oracle RHS to 1e-12."""
    rng = np.random.default_rng(20261214)
    n_cases = 0
    sides_seen = set()
    lam_signs = set()
    couplings = set()
    worst = 0.0
    for trial in range(240):
        stiffness = "contact-length" if trial % 2 else "constant"
        coupling = "linear" if trial % 5 == 4 else "backlash"
        p = _random_params(rng, stiffness, coupling)
        side = ("above", "below", "gap")[trial % 3]
        x = _random_state(rng, p.b, side)
        theta = float(rng.uniform(0.0, 2 * math.pi))
        omega = float(rng.uniform(0.05, 3.0))
        # λ, Λ, κ: a coarse quadrature of the oracle (the same values go to both sides).
        length, lam, big_lam = oracle_contact(theta, geometry, n=2000)
        kappa = length / (geometry.width * geometry.eps_alpha) if stiffness == "contact-length" else 1.0
        want, scale = oracle_rhs(x, p, lam, big_lam, kappa, theta, omega)
        got = _kernel_rhs(x, p.pack(), lam, big_lam, kappa, math.cos(theta + p.phi), omega * omega)
        err = np.abs(got - want) / np.maximum(scale, 1e-300)
        worst = max(worst, float(err.max()))
        assert np.all(np.abs(got - want) <= RTOL * scale), (trial, np.argmax(err), err.max())
        n_cases += 1
        sides_seen.add(side)
        lam_signs.add(np.sign(lam))
        couplings.add(coupling)
    assert n_cases >= 200 and couplings == {"backlash", "linear"}
    assert sides_seen == {"above", "below", "gap"}
    assert lam_signs >= {-1.0, 1.0}  # both friction directions were exercised
    assert worst <= RTOL


def test_quadrature_matches_kernel_tables(geometry):
    """Own quadrature of L, λ, Λ vs the kernel's exact tables, to the quadrature's accuracy."""
    n = 32
    p = ModelParams(stiffness="contact-length")
    tab = dyn.mesh_tables(p, n)
    mean_len = geometry.width * geometry.eps_alpha  # checked by quadrature below
    thetas = np.pi * np.arange(2 * n + 1) / n
    q = np.array([oracle_contact(th, geometry) for th in thetas])
    assert np.max(np.abs(q[:, 1] - tab[:, dyn.T_LAM])) < QUAD_TOL
    assert np.max(np.abs(q[:, 2] - tab[:, dyn.T_BIGLAM])) < QUAD_TOL
    assert np.max(np.abs(q[:, 0] / mean_len - tab[:, dyn.T_KAPPA])) < QUAD_TOL
    assert np.array_equal(tab[:, dyn.T_COS], np.cos(thetas))
    # MODEL.md's ranges: λ in about [−0.119, 0.035], L / mean L in about [0.94, 1.09].
    assert q[:, 1].min() == pytest.approx(-0.119, abs=5e-3)
    assert q[:, 1].max() == pytest.approx(0.035, abs=5e-3)
    assert 0.93 < (q[:, 0] / mean_len).min() < 0.95
    assert 1.08 < (q[:, 0] / mean_len).max() < 1.10


def test_mean_contact_length_by_quadrature(geometry):
    # κ's normaliser: the phase-average of L, by quadrature, vs B ε_α.
    assert oracle_mean_length(geometry) == pytest.approx(geometry.width * geometry.eps_alpha, rel=1e-5)


def test_continuous_rhs_matches_oracle_with_quadrature(geometry):
    """make_rhs (exact λ, Λ, κ at continuous phase) vs the oracle with quadrature values."""
    rng = np.random.default_rng(7)
    mean_len = geometry.width * geometry.eps_alpha
    for trial in range(12):
        p = _random_params(rng, "contact-length").replace(geometry=GearGeometry())
        x = _random_state(rng, p.b, ("above", "below", "gap")[trial % 3])
        omega = float(rng.uniform(0.3, 2.0))
        t = float(rng.uniform(0.0, 2 * math.pi / omega))
        length, lam, big_lam = oracle_contact(omega * t, geometry)
        want, scale = oracle_rhs(x, p, lam, big_lam, length / mean_len, omega * t, omega)
        got = dyn.make_rhs(p, omega)(t, x)
        # The quadrature error QUAD_TOL in λ, Λ, κ enters through μ λ M, μ Λ M and κ f.
        f = abs(oracle_backlash(x[12], p.b))
        bound = QUAD_TOL * (1 + p.mu) * (sum(p.k2_values) + p.k71) * f
        bound += QUAD_TOL * p.mu * 2 * sum(p.xi2) * abs(x[13])
        assert np.all(np.abs(got - want) <= 3 * bound + RTOL * scale), trial


# ----------------------------------------------------------------------------------
# Hand-derived spot values
# ----------------------------------------------------------------------------------

# MODEL.md defaults: k_i2 = ξ_i2 / ξ71 with ξ71 = 0.084.
K22 = 0.041 / 0.084
K52 = 0.0071 / 0.084


@pytest.mark.parametrize("eps", [1e-3, 0.25])
def test_mesh_force_at_the_backlash_edges(eps):
    # μ = 0, no excitation, no load: only the mesh spring acts on x14'.
    # x14' = x4' − x10' − k71 f = (−k22 f) − (+k52 f) − f = −(1 + k22 + k52) f.
    p = ModelParams(mu=0.0, f_at=0.0, f_m=0.0)
    c = p.pack()
    for x13, f in [(1 + eps, eps), (1 - eps, 0.0), (-1 + eps, 0.0), (-1 - eps, -eps)]:
        x = np.zeros(14)
        x[12] = x13
        out = _kernel_rhs(x, c, 0.0, 0.0, 1.0, 1.0, 1.0)
        assert out[13] == pytest.approx(-(1 + K22 + K52) * f, rel=1e-12, abs=1e-15)
        assert out[3] == pytest.approx(-K22 * f, rel=1e-12, abs=1e-15)
        assert out[9] == pytest.approx(K52 * f, rel=1e-12, abs=1e-15)


def test_friction_sign_on_each_side_of_the_pitch_line():
    """A spur pair (β = 0) has straight contact lines: λ = ±1 when one tooth pair meshes.

    With a compressed mesh (f > 0, M_1 > 0), friction pushes gear 1 along −X in recess
    (contact beyond the pitch point, λ = +1) and along +X in approach (λ = −1); gear 2
    sees the opposite (MODEL.md: −μλM_1 on x2', +μλM_4 on x8').
    """
    g = OracleGeometry(beta_deg=0.0)
    p = ModelParams(mu=0.3, f_at=0.0, f_m=0.0, geometry=GearGeometry(beta_deg=0.0))
    omega = 1.0
    rhs = dyn.make_rhs(p, omega)
    x = np.zeros(14)
    x[12] = 1.5  # f = 0.5
    k12, k42 = 0.041 / 0.084, 0.0071 / 0.084
    seen = set()
    for phase in np.linspace(0.01, 0.99, 99):
        length, lam, _ = oracle_contact(2 * math.pi * phase, g, n=50)
        if abs(abs(lam) - 1.0) > 1e-12:
            continue  # two pairs in contact, or on the pitch point
        out = rhs(2 * math.pi * phase / omega, x)
        assert out[1] == pytest.approx(-0.3 * lam * k12 * 0.5, rel=1e-12)
        assert out[7] == pytest.approx(+0.3 * lam * k42 * 0.5, rel=1e-12)
        assert np.sign(out[1]) == -lam
        seen.add(lam)
    assert seen == {-1.0, 1.0}


@pytest.mark.parametrize("omega", [0.7, 1.3])
def test_te_forcing_at_zero_and_pi(omega):
    # Zero state: f = 0, so x14' = f_at Ω² cos θ + f_m: 0.2 Ω² + 0.1 at θ = 0, −0.2 Ω² + 0.1 at θ = π.
    rhs = dyn.make_rhs(ModelParams(), omega)
    x = np.zeros(14)
    assert rhs(0.0, x)[13] == pytest.approx(0.2 * omega**2 + 0.1, rel=1e-14)
    assert rhs(math.pi / omega, x)[13] == pytest.approx(-0.2 * omega**2 + 0.1, rel=1e-14)
    assert np.all(rhs(0.0, x)[:13] == 0.0)
