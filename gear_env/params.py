"""Model parameters: the paper's gear table and the nondimensional coefficients.

Both are frozen dataclasses with the defaults of ``MODEL.md``. Derived quantities
(``k_i2`` and the contact geometry) are computed, never typed in. ``ModelParams.pack``
turns the coefficients into the float64 vector the numba kernel reads, at the fixed
indices ``gear_env.dynamics.C_*``.
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from gear_env import _validate as v

STIFFNESS_MODES = ("constant", "contact-length")
#: Readings of the paper's bearing-coupling terms k_i2·(...) (docs/MODEL.md, "Readings").
COUPLING_MODES = ("backlash", "linear")
#: Readings of the paper's friction factor μη (docs/MODEL.md, "Readings").
FRICTION_MODES = ("lambda", "eta", "eta-mu2")
#: The fields a named model sets (`ModelParams.preset`); anything else keeps MODEL.md's value.
PRESET_FIELDS = ("coupling", "stiffness", "friction")
#: Named models. "default": MODEL.md (the physically consistent bearing coupling k_i2·f(x13),
#: constant stiffness). "printed": the paper's nondimensional equations as printed (bearing
#: coupling k_i2·x13) with the contact-length stiffness L(θ) its text names, the reading
#: closest to the paper in docs/reproduction/REPORT.md, section 8.
PRESETS: dict[str, dict[str, str]] = {
    "default": {"coupling": "backlash", "stiffness": "constant", "friction": "lambda"},
    "printed": {"coupling": "linear", "stiffness": "contact-length", "friction": "lambda"},
}
MODEL_NAMES = tuple(PRESETS)

# Layout of the packed coefficient vector (see ModelParams.pack and dynamics.py).
C_XI1 = 0  # xi_11 .. xi_71  (7 entries)
C_XI2 = 7  # xi_12 .. xi_72  (7 entries)
C_K1 = 14  # k_11 .. k_61, k_71  (7 entries)
C_K2 = 21  # k_12 .. k_62, k_72  (7 entries)
C_FAT = 28
C_FM = 29
C_MU = 30
C_B = 31
C_DXI = 32
C_LINCOUPLE = 33  # 1.0: bearing coupling k_i2·κ·x13 (paper as printed); 0.0: k_i2·κ·f(x13)
NC = 34


@dataclass(frozen=True)
class GearGeometry:
    """The gear pair of the paper's table, with the standard-gear relations of MODEL.md.

    Lengths are in mm, angles in degrees. The gears are standard: no profile shift,
    addendum 1 m_n, standard centre distance, so the operating pressure angle equals
    the transverse pressure angle α_t.

    Attributes:
        z1: Teeth on gear 1 (driving). Paper, table: 28.
        z2: Teeth on gear 2 (driven). Paper, table: 70.
        m_n: Normal module [mm]. Paper, table: 4.
        beta_deg: Helix angle β [deg]. Paper, table: 18.
        alpha_n_deg: Normal pressure angle α_n [deg]. Paper, table: 20.
        face_width_1: Face width of gear 1 [mm]. Paper, table: 70.
        face_width_2: Face width of gear 2 [mm]. Paper, table: 65.
    """

    z1: int = 28  # paper, table
    z2: int = 70  # paper, table
    m_n: float = 4.0  # paper, table [mm]
    beta_deg: float = 18.0  # paper, table
    alpha_n_deg: float = 20.0  # paper, table
    face_width_1: float = 70.0  # paper, table [mm]
    face_width_2: float = 65.0  # paper, table [mm]

    def __post_init__(self) -> None:
        v.integer_at_least("z1", self.z1, 5)
        v.integer_at_least("z2", self.z2, 5)
        v.positive("m_n", self.m_n)
        v.in_range("beta_deg", self.beta_deg, 0.0, 45.0)
        v.in_range("alpha_n_deg", self.alpha_n_deg, 10.0, 35.0)
        v.positive("face_width_1", self.face_width_1)
        v.positive("face_width_2", self.face_width_2)

    @property
    def beta(self) -> float:
        """Helix angle β [rad]."""
        return math.radians(self.beta_deg)

    @property
    def alpha_t(self) -> float:
        """Transverse pressure angle α_t = atan(tan α_n / cos β) [rad]."""
        return math.atan(math.tan(math.radians(self.alpha_n_deg)) / math.cos(self.beta))

    @property
    def m_t(self) -> float:
        """Transverse module m_n / cos β [mm]."""
        return self.m_n / math.cos(self.beta)

    @property
    def r1(self) -> float:
        """Pitch radius of gear 1 [mm]."""
        return self.z1 * self.m_t / 2.0

    @property
    def r2(self) -> float:
        """Pitch radius of gear 2 [mm]."""
        return self.z2 * self.m_t / 2.0

    @property
    def r1b(self) -> float:
        """Base radius of gear 1 [mm]."""
        return self.r1 * math.cos(self.alpha_t)

    @property
    def r2b(self) -> float:
        """Base radius of gear 2 [mm]."""
        return self.r2 * math.cos(self.alpha_t)

    @property
    def r1a(self) -> float:
        """Addendum radius of gear 1, r1 + m_n [mm]."""
        return self.r1 + self.m_n

    @property
    def r2a(self) -> float:
        """Addendum radius of gear 2, r2 + m_n [mm]."""
        return self.r2 + self.m_n

    @property
    def contact_width(self) -> float:
        """Contact width B: the common face width [mm]."""
        return min(self.face_width_1, self.face_width_2)

    @property
    def n2a(self) -> float:
        """N2A = sqrt(r2a² − r2b²): from gear 2's tangent point to the start of contact [mm]."""
        return math.sqrt(self.r2a**2 - self.r2b**2)

    @property
    def n1a(self) -> float:
        """N1A = (r1b + r2b) tan α_t − N2A: from gear 1's tangent point to A [mm]."""
        return (self.r1b + self.r2b) * math.tan(self.alpha_t) - self.n2a

    @property
    def g_alpha(self) -> float:
        """Length of action g_α [mm]."""
        return (
            math.sqrt(self.r1a**2 - self.r1b**2) + self.n2a - (self.r1b + self.r2b) * math.tan(self.alpha_t)
        )

    @property
    def p_bt(self) -> float:
        """Transverse base pitch π m_t cos α_t [mm]."""
        return math.pi * self.m_t * math.cos(self.alpha_t)

    @property
    def beta_b(self) -> float:
        """Base helix angle atan(tan β cos α_t) [rad]."""
        return math.atan(math.tan(self.beta) * math.cos(self.alpha_t))

    @property
    def u_pitch(self) -> float:
        """Pitch point on the line of action, measured from A: r1b tan α_t − N1A [mm]."""
        return self.r1b * math.tan(self.alpha_t) - self.n1a

    @property
    def eps_alpha(self) -> float:
        """Transverse contact ratio g_α / p_bt."""
        return self.g_alpha / self.p_bt

    @property
    def eps_beta(self) -> float:
        """Overlap ratio B tan β_b / p_bt (= B sin β / (π m_n))."""
        return self.contact_width * math.tan(self.beta_b) / self.p_bt


def _tuple(name: str, values: tuple[float, ...], n: int, check) -> tuple[float, ...]:
    try:
        items = tuple(values)
    except TypeError:
        raise ValueError(f"`{name}` must be a sequence of {n} numbers, got {values!r}.") from None
    if len(items) != n:
        raise ValueError(f"`{name}` must have {n} entries, got {len(items)}.")
    return tuple(check(f"{name}[{i}]", x) for i, x in enumerate(items))


_SCALAR_NAME = re.compile(r"^(xi|k)([1-7])([12])$")


@dataclass(frozen=True)
class ModelParams:
    """Nondimensional coefficients of the 14-state helical-gear model (MODEL.md).

    Attributes:
        xi1: ξ11 .. ξ71, the support damping ratios, with ξ71 the mesh's. Paper.
        xi2: ξ12 .. ξ72, the mesh-damping coupling into each coordinate. Paper.
        k1: k11 .. k61, the support stiffnesses. Paper.
        k71: Mesh stiffness; 1 because τ is scaled by ω_n = sqrt(k_m / m_e). MODEL.md.
        k2: k12 .. k72, the mesh-stiffness coupling. ``None`` derives it as
            k_i2 = k71 ξ_i2 / ξ71 (MODEL.md: same projection in c_m and k_m).
        f_at: Transmission-error excitation amplitude. Paper: 0.2.
        f_m: Mean load (the paper's f_0). Paper: 0.1.
        mu: Tooth friction coefficient μ. Paper: 0.01.
        b: Nondimensional half backlash; 1 by the scaling with b_c. MODEL.md.
        phi: Phase of the transmission error φ [rad]; 0 by choice of time origin. MODEL.md.
        stiffness: κ(θ): "constant" (κ = 1, the paper's equations) or
            "contact-length" (κ = L(θ) / mean L).
        coupling: The mesh-force terms M_i: "backlash" (k_i2 κ f(x13), MODEL.md) or
            "linear" (k_i2 κ x13, the paper's equations as printed). The mesh spring
            k71 κ f(x13) keeps the backlash in both.
        friction: The friction factor: "lambda" (μ λ(θ) and μ Λ(θ), MODEL.md),
            "eta" (μ η(θ) and μ η(θ)(S1 + S2), η = ±1 the sliding direction of the
            paper's single contact point, flipping at the pitch line) or "eta-mu2"
            (the same with μ² for μ: the paper's μ η F_f with F_f = μ F_m).
        delta_xi: Added mesh damping Δξ (the env's damping action). 0 outside the env.
        geometry: The gear pair, for λ(θ), Λ(θ) and L(θ).
        model: The named model (`PRESETS`) these parameters were built from, for the
            record only: it never enters the dynamics, equality, hashing or ``repr``
            (so caches keyed by the parameters are shared). ``ModelParams.preset(name)``
            sets it with the preset's fields; `model_overrides` lists the preset fields
            changed since, so a record never claims a preset it does not follow.
    """

    xi1: tuple[float, ...] = (0.043, 0.043, 0.016, 0.0076, 0.0076, 0.0028, 0.084)  # paper
    xi2: tuple[float, ...] = (0.041, 0.041, 0.013, 0.0071, 0.0071, 0.002, 0.084)  # paper
    k1: tuple[float, ...] = (0.98, 0.98, 0.61, 0.92, 0.92, 0.61)  # paper
    k71: float = 1.0  # MODEL.md: τ scaled by ω_n
    k2: tuple[float, ...] | None = None  # MODEL.md: k_i2 = k71 ξ_i2 / ξ71
    f_at: float = 0.2  # paper
    f_m: float = 0.1  # paper (f_0)
    mu: float = 0.01  # paper
    b: float = 1.0  # MODEL.md: displacements scaled by the half backlash
    phi: float = 0.0  # MODEL.md
    stiffness: str = "constant"  # MODEL.md: the paper's equations
    coupling: str = "backlash"  # MODEL.md: the meshing force F_m = k_h f(x) + c_m x'
    friction: str = "lambda"  # MODEL.md: contact-line-weighted sliding direction
    delta_xi: float = 0.0  # MODEL.md: 0 outside the env
    geometry: GearGeometry = field(default_factory=GearGeometry)
    model: str = field(default="default", compare=False, repr=False)

    @classmethod
    def preset(cls, name: str = "default", **changes) -> ModelParams:
        """The named model ``name`` (`MODEL_NAMES`), with ``changes`` applied on top.

        ``ModelParams.preset(name="default", **changes) -> ModelParams``

        "default" is MODEL.md's model and packs bit-identically to ``ModelParams()``;
        "printed" is the paper's equations as printed (``coupling="linear"``) with the
        contact-length stiffness (``stiffness="contact-length"``). ``changes`` are
        `replace` keywords; a changed preset field shows in `model_overrides`.

        Raises:
            ValueError: For an unknown name or an invalid change.
        """
        v.choice("model", name, MODEL_NAMES)
        p = cls(model=name, **PRESETS[name])
        return p.replace(**changes) if changes else p

    @property
    def model_overrides(self) -> dict[str, str]:
        """The preset fields (`PRESET_FIELDS`) whose value differs from the named model's."""
        preset = PRESETS[self.model]
        return {k: getattr(self, k) for k in PRESET_FIELDS if getattr(self, k) != preset[k]}

    @property
    def model_label(self) -> str:
        """The model's name with its overrides, e.g. ``"printed"`` or ``"printed, friction=eta"``."""
        extra = self.model_overrides
        return ", ".join([self.model, *(f"{k}={val}" for k, val in extra.items())])

    def model_record(self) -> dict:
        """``{"model": name, "model_overrides": {field: value}}`` for a run's record."""
        return {"model": self.model, "model_overrides": self.model_overrides}

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "xi1", _tuple("xi1", self.xi1, 7, v.nonnegative))
        set_(self, "xi2", _tuple("xi2", self.xi2, 7, v.nonnegative))
        set_(self, "k1", _tuple("k1", self.k1, 6, v.nonnegative))
        set_(self, "k71", v.positive("k71", self.k71))
        if self.k2 is not None:
            set_(self, "k2", _tuple("k2", self.k2, 7, v.nonnegative))
        if self.xi1[6] <= 0.0 and self.k2 is None:
            raise ValueError(
                f"`xi1[6]` (ξ71) must be > 0 to derive k2 = k71 ξ_i2 / ξ71, got {self.xi1[6]!r}."
            )
        set_(self, "f_at", v.finite("f_at", self.f_at))
        set_(self, "f_m", v.finite("f_m", self.f_m))
        set_(self, "mu", v.nonnegative("mu", self.mu))
        set_(self, "b", v.positive("b", self.b))
        set_(self, "phi", v.finite("phi", self.phi))
        v.choice("stiffness", self.stiffness, STIFFNESS_MODES)
        v.choice("coupling", self.coupling, COUPLING_MODES)
        v.choice("friction", self.friction, FRICTION_MODES)
        set_(self, "delta_xi", v.nonnegative("delta_xi", self.delta_xi))
        v.choice("model", self.model, MODEL_NAMES)
        if not isinstance(self.geometry, GearGeometry):
            raise ValueError(f"`geometry` must be a GearGeometry, got {self.geometry!r}.")

    @cached_property
    def k2_values(self) -> tuple[float, ...]:
        """k12 .. k72: given, or derived as k71 ξ_i2 / ξ71 (MODEL.md)."""
        if self.k2 is not None:
            return self.k2
        return tuple(self.k71 * x / self.xi1[6] for x in self.xi2)

    def replace(self, **changes) -> ModelParams:
        """Return a copy with ``changes`` applied and validated.

        Besides field names, scalar names of single coefficients are accepted:
        ``xi11`` .. ``xi72`` and ``k11`` .. ``k61`` (for example ``replace(xi71=0.1)``).

        Raises:
            ValueError: For an unknown name or an invalid value.
        """
        fields = {f.name for f in dataclasses.fields(self)}
        direct = {}
        xi1, xi2, k1 = list(self.xi1), list(self.xi2), list(self.k1)
        for name, value in changes.items():
            if name in ("xi1", "xi2", "k1"):
                # Whole tuples replace the lists that scalar names (xi11, k21, ...) edit.
                try:
                    items = list(value)
                except TypeError:
                    raise ValueError(f"`{name}` must be a sequence of numbers, got {value!r}.") from None
                {"xi1": xi1, "xi2": xi2, "k1": k1}[name][:] = items
                continue
            if name in fields:
                direct[name] = value
                continue
            m = _SCALAR_NAME.match(name)
            if m is None or (m.group(1) == "k" and m.group(3) == "2") or name == "k71":
                known = ", ".join(sorted(fields | {"xi11..xi72", "k11..k61"}))
                raise ValueError(f"unknown model parameter {name!r}; expected one of {known}.")
            i = int(m.group(2)) - 1
            if m.group(1) == "xi":
                (xi1 if m.group(3) == "1" else xi2)[i] = value
            elif i == 6:
                direct["k71"] = value
            else:
                k1[i] = value
        return dataclasses.replace(self, xi1=tuple(xi1), xi2=tuple(xi2), k1=tuple(k1), **direct)

    def pack(self) -> np.ndarray:
        """Pack the coefficients into the float64 vector read by the numba kernel.

        The layout is fixed by the module constants ``C_XI1``, ``C_XI2``, ``C_K1``,
        ``C_K2``, ``C_FAT``, ``C_FM``, ``C_MU``, ``C_B``, ``C_DXI`` and ``C_LINCOUPLE``
        (length ``NC``). ``C_MU`` holds the friction coefficient the RHS multiplies by:
        μ, or μ² for ``friction="eta-mu2"``. Phase-dependent data (λ or η, Λ or
        η(S1 + S2), κ, the excitation phase φ) is in ``gear_env.dynamics.mesh_tables``.
        """
        c = np.zeros(NC, dtype=np.float64)
        c[C_XI1 : C_XI1 + 7] = self.xi1
        c[C_XI2 : C_XI2 + 7] = self.xi2
        c[C_K1 : C_K1 + 6] = self.k1
        c[C_K1 + 6] = self.k71
        c[C_K2 : C_K2 + 7] = self.k2_values
        c[C_FAT] = self.f_at
        c[C_FM] = self.f_m
        c[C_MU] = self.mu * self.mu if self.friction == "eta-mu2" else self.mu
        c[C_B] = self.b
        c[C_DXI] = self.delta_xi
        c[C_LINCOUPLE] = 1.0 if self.coupling == "linear" else 0.0
        return c
