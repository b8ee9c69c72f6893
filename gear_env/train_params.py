"""Parameters of the two-stage helical train (docs/MODEL.md, "Two-stage train").

Gear 1 (input) meshes gear 2; gears 2 and 3 sit on the intermediate shaft; gear 3
meshes gear 4 (output). Each stage is a `ModelParams` in its own nondimensional units
(stage 1: the paper's pair, τ = ω_n1 t, lengths / b_1; stage 2: τ2 = ω_n2 t, lengths / b_2);
`TwoStageParams` adds the ratios that put stage 2 into stage 1's units and the shaft.
``pack()`` returns the two arrays the kernel (`gear_env.train_dynamics`) reads:

- ``stages`` (2, NTS): row j is stage j's single-pair coefficient vector (layout
  ``gear_env.params.C_*``, read by ``gear_env.dynamics._rhs_s``) in stage-1 units, plus
  ``TS_RATIO``: stage j's mesh frequency over stage 1's (1 and z3/z2);
- ``shafts`` (1, NSH): the intermediate shaft's coefficients, layout ``SH_*``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from fractions import Fraction
from functools import cached_property

import numpy as np

from gear_env import _validate as v
from gear_env.params import C_B, C_DXI, C_FAT, C_FM, C_K1, C_K2, C_XI1, C_XI2, NC, GearGeometry, ModelParams

# Stage row: the single-pair coefficient vector (NC entries) and the stage's mesh-frequency ratio.
TS_RATIO = NC  # Ω_j / Ω_1: 1 for stage 1, z3/z2 for stage 2
NTS = NC + 1

# Shaft row (docs/MODEL.md, "Two-stage train": S = k_s s + 2 ξ_s s').
SH_KS = 0  # k_s: torsional stiffness as a force at gear 2's base circle, over k_m1
SH_XIS = 1  # ξ_s: torsional damping, c_t / (2 r2b² m_e1 ω_n1)
SH_OUT = 2  # ε2: S into mesh 1's equation and A_1 into the twist equation
SH_IN_S = 3  # G ε3 / μ_e: S into mesh 2's equation
SH_IN_A = 4  # G ε3: A_2 into the twist equation
SH_K = 5  # K = ε2 + G² ε3 / μ_e: S into the twist equation
SH_LOAD = 6  # ε2 t_2: the load torque on gear 2 (as a force at r2b) in the twist equation
SH_RIGID = 7  # 1.0: rigid shaft (S from the constraint s'' = 0), 0.0: flexible
NSH = 8

#: Stage 2's gears (gear 3 = its driving gear, `z1`; gear 4 = its driven gear, `z2`):
#: z3/z2 = 28/70 = 2/5, so 5 stage-1 mesh periods are 2 stage-2 periods. A slower, larger
#: second stage (m_n 5 mm, β 15°), an assumed design; no source.
STAGE2_GEOMETRY = GearGeometry(z1=28, z2=61, m_n=5.0, beta_deg=15.0, alpha_n_deg=20.0,
                               face_width_1=85.0, face_width_2=80.0)


def _stage2_default() -> ModelParams:
    # The paper's nondimensional coefficients in stage 2's own units; its mean load comes
    # through the shaft, so its own f_m is 0 (MODEL.md, "Two-stage train").
    return ModelParams(f_m=0.0, geometry=STAGE2_GEOMETRY)


@dataclass(frozen=True)
class TwoStageParams:
    """The two-stage train: two `ModelParams` stages, their ratios and the shaft.

    Defaults: docs/MODEL.md, "Two-stage train", where the estimates below are derived
    (solid steel discs of the gears' pitch radii and face widths for the inertias;
    mesh stiffness ∝ total mean contact length B ε_α / cos β_b; backlash ∝ module).

    Attributes:
        stage1: Gears 1-2, the paper's pair; its ``f_m`` is the stage-1 mean mesh force
            of the loaded train. Bit for bit the single-pair defaults.
        stage2: Gears 3-4 in stage 2's own units (τ2 = ω_n2 t, lengths / b_2); its
            ``geometry.z1`` is z3, ``geometry.z2`` is z4. ``f_m`` must be 0 (the load
            flows through the shaft).
        k_ratio: ρ_k = k_m2 / k_m1, the mesh-stiffness ratio. Estimate 1.235.
        mass_ratio: μ_e = m_e2 / m_e1, the effective-mass ratio. Estimate 1.755.
        backlash_ratio: β_r = b_2 / b_1. 1.25 = m_n2 / m_n1.
        eps2: ε2 = (r2b²/I2) / (r1b²/I1 + r2b²/I2), gear 2's share of mesh 1's
            torsional compliance, in (0, 1). Estimate 0.147.
        eps3: ε3 = (r3b²/I3) / (r3b²/I3 + r4b²/I4), gear 3's share of mesh 2's, in (0, 1).
            Estimate 0.817.
        shaft_stiffness: k_s = k_t / (r2b² k_m1). Estimate 0.087 (d 80 mm, 150 mm long).
        shaft_damping: ξ_s = c_t / (2 r2b² m_e1 ω_n1). Assumed (about 2 % of critical
            in the shaft's torsional mode).
        rigid_shaft: True: θ2 = θ3 (the twist s ≡ 0, the shaft torque a constraint force).
        phase23: φ23 [rad], the assembly phase: θ2 = (z3/z2) θ1 + φ23.
        load_on_gear2: α in [0, 1], the share of the mean load taken by a torque on gear 2
            instead of gear 4. 1 with a shaft of k_s = ξ_s = 0 is the single-pair limit.
    """

    stage1: ModelParams = field(default_factory=ModelParams)
    stage2: ModelParams = field(default_factory=_stage2_default)
    k_ratio: float = 1.235  # MODEL.md, two-stage: contact-length estimate
    mass_ratio: float = 1.755  # MODEL.md, two-stage: solid-disc estimate
    backlash_ratio: float = 1.25  # MODEL.md, two-stage: m_n2 / m_n1
    eps2: float = 0.147  # MODEL.md, two-stage: solid-disc estimate
    eps3: float = 0.817  # MODEL.md, two-stage: solid-disc estimate
    shaft_stiffness: float = 0.1  # MODEL.md, two-stage: estimate 0.087, rounded
    shaft_damping: float = 0.005  # MODEL.md, two-stage: assumed
    rigid_shaft: bool = False
    phase23: float = 0.0
    load_on_gear2: float = 0.0

    def __post_init__(self) -> None:
        for name in ("stage1", "stage2"):
            if not isinstance(getattr(self, name), ModelParams):
                raise ValueError(f"`{name}` must be a ModelParams, got {getattr(self, name)!r}.")
        if self.stage2.f_m != 0.0:
            raise ValueError(
                f"`stage2.f_m` must be 0 (stage 2's mean load comes through the shaft; set "
                f"stage1.f_m and load_on_gear2), got {self.stage2.f_m!r}."
            )
        set_ = object.__setattr__
        set_(self, "k_ratio", v.positive("k_ratio", self.k_ratio))
        set_(self, "mass_ratio", v.positive("mass_ratio", self.mass_ratio))
        set_(self, "backlash_ratio", v.positive("backlash_ratio", self.backlash_ratio))
        for name in ("eps2", "eps3"):
            x = v.finite(name, getattr(self, name))
            if not 0.0 < x < 1.0:
                raise ValueError(f"`{name}` must be a compliance share strictly between 0 and 1, got {x!r}.")
            set_(self, name, x)
        set_(self, "shaft_stiffness", v.nonnegative("shaft_stiffness", self.shaft_stiffness))
        set_(self, "shaft_damping", v.nonnegative("shaft_damping", self.shaft_damping))
        if not isinstance(self.rigid_shaft, bool):
            raise ValueError(f"`rigid_shaft` must be True or False, got {self.rigid_shaft!r}.")
        set_(self, "phase23", v.finite("phase23", self.phase23))
        set_(self, "load_on_gear2", v.in_range("load_on_gear2", self.load_on_gear2, 0.0, 1.0))

    def replace(self, **changes) -> TwoStageParams:
        """A copy with ``changes`` (field names) applied and validated."""
        names = {f.name for f in dataclasses.fields(self)}
        for k in changes:
            if k not in names:
                known = ", ".join(sorted(names))
                raise ValueError(f"unknown two-stage parameter {k!r}; expected one of {known}.")
        return dataclasses.replace(self, **changes)

    # -- derived quantities -----------------------------------------------------------

    @cached_property
    def ratio(self) -> Fraction:
        """z3 / z2 in lowest terms: Ω2 / Ω1, the stage-2 over the stage-1 mesh frequency."""
        return Fraction(self.stage2.geometry.z1, self.stage1.geometry.z2)

    @property
    def mesh1_periods(self) -> int:
        """Q = z2 / gcd(z2, z3): stage-1 mesh periods per common period (5 by default)."""
        return self.ratio.denominator

    @property
    def mesh2_periods(self) -> int:
        """P = z3 / gcd(z2, z3): stage-2 mesh periods per common period (2 by default)."""
        return self.ratio.numerator

    @property
    def radius_ratio(self) -> float:
        """G = r2b / r3b, gear 2's over gear 3's base radius (from the two geometries)."""
        return self.stage1.geometry.r2b / self.stage2.geometry.r1b

    @property
    def time_ratio(self) -> float:
        """ω_r = ω_n2 / ω_n1 = sqrt(k_ratio / mass_ratio)."""
        return math.sqrt(self.k_ratio / self.mass_ratio)

    @property
    def shaft_force_static(self) -> float:
        """S̄ = (1 − α) f_m: the mean shaft torque as a force at r2b, over k_m1 b_1."""
        return (1.0 - self.load_on_gear2) * self.stage1.f_m

    def pack_stages(self) -> np.ndarray:
        """(2, NTS): each stage's coefficient row in stage-1 units (module docstring)."""
        f_m = self.stage1.f_m
        t2 = self.load_on_gear2 * f_m  # the load torque on gear 2, as a force at r2b
        out = np.zeros((2, NTS))
        out[0, :NC] = self.stage1.pack()
        # f_m − ε2 (f_m − t2): the torque on gear 1 plus ε2 t2; exactly f_m when t2 = f_m.
        out[0, C_FM] = f_m - self.eps2 * (f_m - t2)
        out[0, TS_RATIO] = 1.0
        c2 = self.stage2.pack()
        w, b = self.time_ratio, self.backlash_ratio
        # Stage 2's own units → stage 1's: time by ω_r, lengths by β_r (MODEL.md).
        c2[C_XI1 : C_XI1 + 7] *= w
        c2[C_XI2 : C_XI2 + 7] *= w
        c2[C_DXI] *= w
        c2[C_K1 : C_K1 + 7] *= w * w
        c2[C_K2 : C_K2 + 7] *= w * w
        c2[C_FAT] *= b
        c2[C_B] *= b
        g = self.radius_ratio
        c2[C_FM] = g * (1.0 - self.eps3) * self.shaft_force_static / self.mass_ratio
        out[1, :NC] = c2
        out[1, TS_RATIO] = float(self.ratio)
        return out

    def pack_shafts(self) -> np.ndarray:
        """(1, NSH): the intermediate shaft's row, layout ``SH_*``."""
        g, e2, e3, mu = self.radius_ratio, self.eps2, self.eps3, self.mass_ratio
        out = np.zeros((1, NSH))
        out[0, SH_KS] = self.shaft_stiffness
        out[0, SH_XIS] = self.shaft_damping
        out[0, SH_OUT] = e2
        out[0, SH_IN_S] = g * e3 / mu
        out[0, SH_IN_A] = g * e3
        out[0, SH_K] = e2 + g * g * e3 / mu
        out[0, SH_LOAD] = e2 * self.load_on_gear2 * self.stage1.f_m
        out[0, SH_RIGID] = 1.0 if self.rigid_shaft else 0.0
        return out

    def pack(self) -> tuple[np.ndarray, np.ndarray]:
        """``(pack_stages(), pack_shafts())``, the kernel's two coefficient arrays."""
        return self.pack_stages(), self.pack_shafts()

    @classmethod
    def single_pair_limit(cls, stage1: ModelParams | None = None, **changes) -> TwoStageParams:
        """The documented setting in which stage 2 does not act on stage 1 (MODEL.md).

        A shaft that transmits no torque (k_s = ξ_s = 0, flexible) and the whole mean load
        on gear 2 (α = 1): stage 1 is then the single pair `stage1` exactly.
        """
        base = {"shaft_stiffness": 0.0, "shaft_damping": 0.0, "rigid_shaft": False, "load_on_gear2": 1.0}
        base.update(changes)
        return cls(stage1=ModelParams() if stage1 is None else stage1, **base)
