import math

import numpy as np
import pytest

from gear_env.geometry import contact_functions, mean_contact_length
from gear_env.params import GearGeometry

G = GearGeometry()


def test_standard_gear_figures_quoted_in_model_md():
    assert G.g_alpha == pytest.approx(19.779, abs=5e-4)
    assert G.p_bt == pytest.approx(12.340, abs=5e-4)
    assert G.u_pitch == pytest.approx(10.329, abs=5e-4)
    assert G.eps_alpha == pytest.approx(1.603, abs=5e-4)
    assert G.eps_beta == pytest.approx(1.598, abs=5e-4)
    # Independent textbook form of the overlap ratio: B sin β / (π m_n).
    assert G.eps_beta == pytest.approx(65 * math.sin(math.radians(18)) / (math.pi * 4), rel=1e-12)


def test_ranges_quoted_in_model_md():
    theta = np.linspace(0.0, 2 * np.pi, 20001)
    length, lam, _ = contact_functions(theta)
    kappa = length / mean_contact_length()
    assert lam.min() == pytest.approx(-0.119, abs=1e-3)
    assert lam.max() == pytest.approx(0.035, abs=1e-3)
    assert kappa.min() == pytest.approx(0.94, abs=5e-3)
    assert kappa.max() == pytest.approx(1.09, abs=5e-3)


def test_mean_length_is_b_eps_alpha():
    theta = (np.arange(200000) + 0.5) * 2 * np.pi / 200000
    length, _, _ = contact_functions(theta)
    assert length.mean() == pytest.approx(G.contact_width * G.eps_alpha, rel=1e-6)


def test_periodic():
    theta = np.linspace(-3.0, 3.0, 101)
    for a, b in zip(contact_functions(theta), contact_functions(theta + 2 * np.pi), strict=True):
        assert np.allclose(a, b, rtol=0, atol=1e-12)


def test_continuous():
    # Piecewise smooth and continuous: on a fine grid the largest jump shrinks with the step.
    jumps = []
    for n in (20000, 40000):
        theta = np.linspace(0.0, 2 * np.pi, n + 1)
        jumps.append([np.abs(np.diff(f)).max() for f in contact_functions(theta)])
    jumps = np.array(jumps)
    assert np.all(jumps[1] < 0.6 * jumps[0])  # ~halves: no discontinuity
    assert np.all(jumps[1] < 1e-2)


def _quadrature(theta: float, n: int = 200000):
    """Brute-force midpoint quadrature over the face width, independent of the closed forms."""
    phase = (theta / (2 * np.pi)) % 1.0
    y = (np.arange(n) + 0.5) * G.contact_width / n
    dy = G.contact_width / n
    tb = math.tan(G.beta_b)
    length = right = arm = 0.0
    for j in range(-2, 6):
        u = (phase + j) * G.p_bt - y * tb
        inside = (u >= 0) & (u <= G.g_alpha)
        sign = np.sign(u - G.u_pitch)
        s = (G.n1a + u) / G.r1b + (G.n2a - u) / G.r2b
        length += inside.sum() * dy
        right += (inside * sign).sum() * dy
        arm += (inside * sign * s).sum() * dy
    return length, right / length, arm / length


@pytest.mark.parametrize("theta", [0.0, 0.7, 1.9, 3.3, 4.4, 5.9])
def test_closed_form_agrees_with_direct_quadrature(theta):
    exact = contact_functions(theta)
    approx = _quadrature(theta)
    assert exact[0] == pytest.approx(approx[0], rel=1e-4)
    assert float(exact[1]) == pytest.approx(approx[1], abs=1e-4)
    assert float(exact[2]) == pytest.approx(approx[2], abs=1e-4)


def test_rejects_nonfinite_theta():
    with pytest.raises(ValueError, match="`theta`"):
        contact_functions(np.array([0.0, np.nan]))
