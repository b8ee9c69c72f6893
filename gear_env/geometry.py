"""Helical contact lines on the plane of action: L(θ), λ(θ) and Λ(θ), computed exactly.

MODEL.md, "Gear geometry": at mesh phase θ, with φ_m = (θ / 2π) mod 1, contact line j is
u_j(y) = (φ_m + j) p_bt − y tan β_b for y in [0, B]; only 0 ≤ u ≤ g_α is in contact.
Along a line u is linear in y, so every integral below is a closed form on each
segment, split at the pitch point u_P:

    L(θ) = Σ_j |{y : 0 ≤ u_j(y) ≤ g_α}|                      (in units of face width)
    λ(θ) = (L_right − L_left) / L,   right: u > u_P (recess)
    Λ(θ) = (1/L) ∫ sign(u − u_P) (S1(u) + S2(u)) dl,  S1 + S2 = N1A/r1b + N2A/r2b + u (1/r1b − 1/r2b)

The arc-length factor 1/cos β_b cancels in every ratio. The mean of L over a mesh
period is B ε_α exactly (integrate the indicator over the (u, y) rectangle), which
normalises κ(θ) = L(θ)/mean L in the "contact-length" stiffness mode.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from gear_env.params import GearGeometry

# Layout of the packed geometry vector read by `contact_nb`.
G_PBT, G_TANB, G_B, G_GA, G_UP, G_S0, G_S1, G_LMEAN = range(8)
NG = 8


def pack_geometry(geometry: GearGeometry) -> np.ndarray:
    """Pack the plane-of-action constants for `contact_nb` (layout ``G_*``)."""
    g = np.empty(NG, dtype=np.float64)
    g[G_PBT] = geometry.p_bt
    g[G_TANB] = math.tan(geometry.beta_b)
    g[G_B] = geometry.contact_width
    g[G_GA] = geometry.g_alpha
    g[G_UP] = geometry.u_pitch
    g[G_S0] = geometry.n1a / geometry.r1b + geometry.n2a / geometry.r2b
    g[G_S1] = 1.0 / geometry.r1b - 1.0 / geometry.r2b
    g[G_LMEAN] = geometry.contact_width * geometry.eps_alpha
    return g


@njit(cache=True)
def _arm_integral(s0: float, s1: float, lo: float, hi: float) -> float:
    # ∫_lo^hi (s0 + s1 u) du
    return s0 * (hi - lo) + 0.5 * s1 * (hi * hi - lo * lo)


@njit(cache=True)
def contact_nb(phase: float, g: np.ndarray) -> tuple[float, float, float]:
    """Exact (L, λ, Λ) at the fractional mesh phase ``phase`` = θ/2π (numba).

    ``L`` is in units of face width (mm); divide by ``g[G_LMEAN]`` for L / mean L.
    """
    p = g[G_PBT]
    t = g[G_TANB]
    width = g[G_B]
    ga = g[G_GA]
    up = g[G_UP]
    s0 = g[G_S0]
    s1 = g[G_S1]
    ph = phase - math.floor(phase)
    total = 0.0
    diff = 0.0
    arm = 0.0
    if t == 0.0:
        # Spur limit: each line is parallel to the face, at one u for all y.
        for j in range(-1, int(ga / p) + 2):
            s = (ph + j) * p
            if 0.0 <= s <= ga:
                sg = 1.0 if s > up else (-1.0 if s < up else 0.0)
                total += width
                diff += sg * width
                arm += sg * width * (s0 + s1 * s)
    else:
        jmax = int((ga + width * t) / p) + 2
        for j in range(-1, jmax + 1):
            s = (ph + j) * p
            ua = max(0.0, s - width * t)
            ub = min(ga, s)
            if ub <= ua:
                continue
            total += (ub - ua) / t
            r0 = max(ua, up)
            if ub > r0:  # recess side, u > u_P
                diff += (ub - r0) / t
                arm += _arm_integral(s0, s1, r0, ub) / t
            l1 = min(ub, up)
            if l1 > ua:  # approach side, u < u_P
                diff -= (l1 - ua) / t
                arm -= _arm_integral(s0, s1, ua, l1) / t
    return total, diff / total, arm / total


@njit(cache=True)
def _contact_many(phases: np.ndarray, g: np.ndarray, out: np.ndarray) -> None:
    for i in range(phases.shape[0]):
        length, lam, big_lam = contact_nb(phases[i], g)
        out[i, 0] = length
        out[i, 1] = lam
        out[i, 2] = big_lam


def contact_functions(
    theta: np.ndarray | float, geometry: GearGeometry | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact contact length and friction functions at mesh phases ``theta``.

    Args:
        theta: Mesh phase θ [rad], scalar or array. The functions are 2π-periodic.
        geometry: The gear pair; the paper's by default.

    Returns:
        ``(L, lam, Lam)``: total contact length L(θ) in mm of face width, the signed
        sliding-direction weight λ(θ) and the signed friction-arm weight Λ(θ), each
        with the shape of ``theta``.
    """
    geometry = GearGeometry() if geometry is None else geometry
    th = np.asarray(theta, dtype=np.float64)
    if not np.all(np.isfinite(th)):
        raise ValueError("`theta` must be finite.")
    flat = np.ascontiguousarray(th.reshape(-1) / (2.0 * np.pi))
    out = np.empty((flat.shape[0], 3))
    _contact_many(flat, pack_geometry(geometry), out)
    shape = th.shape
    return out[:, 0].reshape(shape), out[:, 1].reshape(shape), out[:, 2].reshape(shape)


def mean_contact_length(geometry: GearGeometry | None = None) -> float:
    """Mean of L over a mesh period: B ε_α exactly [mm of face width]."""
    geometry = GearGeometry() if geometry is None else geometry
    return geometry.contact_width * geometry.eps_alpha


@njit(cache=True)
def sliding_sign_nb(phase: float, g: np.ndarray) -> tuple[float, float]:
    """(η, η (S1 + S2)) of the paper's single contact point at ``phase`` = θ/2π (numba).

    The reading ``friction="eta"`` of MODEL.md ("Readings of the paper"): the paper's
    friction arms s1(t) = N1A + ω1 r1b t and s2(t) = N2A − ω1 r1b t follow one contact
    point from the start of contact A; ω1 r1b t = p_bt θ/2π, and the point restarts at
    A each mesh period (the next tooth), so u(θ) = p_bt φ_m. η is the sign of the
    sliding velocity there: −1 on the approach side (u < u_P), +1 in the recess
    (u > u_P), 0 exactly at the pitch line. S1 + S2 = s0 + s1 u as in `contact_nb`.
    """
    ph = phase - math.floor(phase)
    u = ph * g[G_PBT]
    up = g[G_UP]
    eta = 1.0 if u > up else (-1.0 if u < up else 0.0)
    return eta, eta * (g[G_S0] + g[G_S1] * u)
