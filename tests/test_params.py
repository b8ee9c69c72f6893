import math

import numpy as np
import pytest

from gear_env import dynamics as dyn
from gear_env.params import GearGeometry, ModelParams


def test_defaults_are_model_md():
    p = ModelParams()
    assert p.xi1 == (0.043, 0.043, 0.016, 0.0076, 0.0076, 0.0028, 0.084)
    assert p.xi2 == (0.041, 0.041, 0.013, 0.0071, 0.0071, 0.002, 0.084)
    assert p.k1 == (0.98, 0.98, 0.61, 0.92, 0.92, 0.61)
    assert (p.k71, p.f_at, p.f_m, p.mu, p.b, p.phi) == (1.0, 0.2, 0.1, 0.01, 1.0, 0.0)
    assert p.stiffness == "constant" and p.delta_xi == 0.0


def test_k2_derivation_matches_model_md_table():
    # MODEL.md quotes k_i2 = k71 xi_i2 / xi71 to 5 decimals.
    expected = (0.48810, 0.48810, 0.15476, 0.08452, 0.08452, 0.02381, 1.0)
    assert np.allclose(ModelParams().k2_values, expected, atol=5e-6)
    # The derivation follows xi71 and k71, it is not a literal.
    p = ModelParams().replace(xi71=0.168, k71=2.0)
    assert p.k2_values[0] == pytest.approx(2.0 * 0.041 / 0.168)


def test_pack_layout():
    p = ModelParams(mu=0.3, delta_xi=0.02)
    c = p.pack()
    assert c.shape == (dyn.NC,) and c.dtype == np.float64
    assert c[dyn.C_MU] == 0.3 and c[dyn.C_DXI] == 0.02
    assert c[dyn.C_XI1 + 6] == 0.084 and c[dyn.C_K1 + 6] == 1.0
    assert c[dyn.C_K2 + 5] == pytest.approx(0.023809523809523808)


def test_replace_by_scalar_name():
    p = ModelParams().replace(xi31=0.02, xi52=0.009, k41=0.5, mu=0.2)
    assert p.xi1[2] == 0.02 and p.xi2[4] == 0.009 and p.k1[3] == 0.5 and p.mu == 0.2


@pytest.mark.parametrize(
    ("kwargs", "fragment"),
    [
        ({"xi1": (-0.1, 0.043, 0.016, 0.0076, 0.0076, 0.0028, 0.084)}, "xi1[0]"),
        ({"k1": (0.98, 0.98, -0.61, 0.92, 0.92, 0.61)}, "k1[2]"),
        ({"mu": -0.01}, "`mu`"),
        ({"b": 0.0}, "`b`"),
        ({"f_at": math.nan}, "`f_at`"),
        ({"f_m": math.inf}, "`f_m`"),
        ({"stiffness": "quadratic"}, "`stiffness`"),
        ({"k1": (1.0, 2.0)}, "6 entries"),
        ({"delta_xi": -1.0}, "`delta_xi`"),
    ],
)
def test_invalid_params_raise_one_sentence(kwargs, fragment):
    with pytest.raises(ValueError) as err:
        ModelParams(**kwargs)
    msg = str(err.value)
    assert fragment in msg and "\n" not in msg


def test_unknown_option_name_raises():
    with pytest.raises(ValueError, match="unknown model parameter 'gamma'"):
        ModelParams().replace(gamma=1.0)
    with pytest.raises(TypeError):
        ModelParams(gamma=1.0)  # dataclass keywords are explicit


def test_geometry_validation():
    with pytest.raises(ValueError, match="`m_n`"):
        GearGeometry(m_n=-4.0)
    with pytest.raises(ValueError, match="`z1`"):
        GearGeometry(z1=2.5)


def test_frozen():
    with pytest.raises(AttributeError):
        ModelParams().mu = 0.5  # type: ignore[misc]


def test_replace_takes_whole_coefficient_tuples():
    # replace(xi1=...) used to collide with the scalar-name lists (a raw TypeError).
    p = ModelParams()
    q = p.replace(xi1=tuple(2.0 * x for x in p.xi1), k1=p.k1, mu=0.1)
    assert q.xi1 == tuple(2.0 * x for x in p.xi1) and q.k1 == p.k1 and q.mu == 0.1
    assert q.replace(xi11=0.5).xi1[0] == 0.5
    with pytest.raises(ValueError, match="xi1"):
        p.replace(xi1=(1.0, 2.0))
    with pytest.raises(ValueError, match="`xi2` must be a sequence"):
        p.replace(xi2=3.0)
