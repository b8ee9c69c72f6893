"""Unstable periodic orbits of the two-stage train's common-period map, and their linearisation.

``train_map_jacobian(x, omega; params, steps_per_period, delta_xi, h) -> (F(x), A, b_omega,
b_xi)`` and ``find_train_orbit`` / ``search_train_orbit``: the single pair's
``gear_env.analysis.upo`` for the map F of one common period of
``gear_env.train_dynamics`` (30 states, Ω1 held over the common period). Every
evaluation is one ``train_dynamics.period_map_batch`` call (the kernel; no copy of the
physics): F(x) and the central differences of the 30 states, of Ω1 and of an added
damping Δξ on one mesh (stage-1 units, the coefficient ``stages[j, C_DXI]``), 65 rows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gear_env import _validate as v
from gear_env import train_dynamics as td
from gear_env.analysis.upo import close_returns
from gear_env.params import C_DXI
from gear_env.train_params import TwoStageParams


@dataclass(frozen=True)
class TrainOrbit:
    """A period-p orbit of the common-period map and its linearisation.

    Attributes:
        omega: Ω1 of every stage-1 mesh period of the orbit.
        period: p (common periods).
        points: (p, 30) x*_0 .. x*_{p−1}, F(x*_i) = x*_{i+1 mod p}.
        jacobians: (p, 30, 30) A_i = ∂F/∂x at x*_i.
        d_omega: (p, 30) ∂F/∂Ω1 at x*_i.
        d_delta_xi: (p, 2, 30) ∂F/∂Δξ_j at x*_i for mesh j (stage-1 units).
        multipliers: (30,) eigenvalues of A_{p−1} ⋯ A_0, |·| descending.
        residual: max |F^p(x*_0) − x*_0|.
    """

    omega: float
    period: int
    points: np.ndarray
    jacobians: np.ndarray
    d_omega: np.ndarray
    d_delta_xi: np.ndarray
    multipliers: np.ndarray
    residual: float


def _params(params) -> TwoStageParams:
    params = TwoStageParams() if params is None else params
    if not isinstance(params, TwoStageParams):
        raise ValueError(f"`params` must be a TwoStageParams, got {params!r}.")
    return params


def train_map_jacobian(x, omega: float, *, params: TwoStageParams | None = None,
                       steps_per_period: int = 128, h: float = 1e-6):
    """F(x), ∂F/∂x (30, 30), ∂F/∂Ω1 (30,) and ∂F/∂Δξ_j (2, 30) of one common period.

    Central differences with step ``h``, all in one ``period_map_batch`` call.
    """
    params = _params(params)
    omega = v.positive("omega", omega)
    h = v.positive("h", h)
    x = np.asarray(x, dtype=np.float64)
    if x.shape != (td.N_STATE,):
        raise ValueError(f"`x` must have shape ({td.N_STATE},), got {x.shape}.")
    n, q = int(steps_per_period), params.mesh1_periods
    stages, shafts = params.pack()
    rows = 1 + 2 * td.N_STATE + 2 + 4
    xs = np.tile(x, (rows, 1))
    om = np.full((rows, 1, q), omega)
    sc = np.tile(stages, (rows, 1, 1))
    for k in range(td.N_STATE):
        xs[1 + 2 * k, k] += h
        xs[2 + 2 * k, k] -= h
    r = 1 + 2 * td.N_STATE
    om[r] += h
    om[r + 1] -= h
    for j in range(2):
        sc[r + 2 + 2 * j, j, C_DXI] += h
        sc[r + 3 + 2 * j, j, C_DXI] -= h
    out = td.period_map_batch(xs, om, sc, shafts, td.train_tables(params, n), n)[:, 0]
    a = ((out[1 : r : 2] - out[2 : r : 2]) / (2.0 * h)).T
    b_om = (out[r] - out[r + 1]) / (2.0 * h)
    b_xi = np.array([(out[r + 2 + 2 * j] - out[r + 3 + 2 * j]) / (2.0 * h) for j in range(2)])
    return out[0], a, b_om, b_xi


def _orbit_linearisation(x0, omega, period, params, n):
    pts, jacs, b_om, b_xi = [], [], [], []
    x = x0
    for _ in range(period):
        fx, a, bo, bx = train_map_jacobian(x, omega, params=params, steps_per_period=n)
        pts.append(x)
        jacs.append(a)
        b_om.append(bo)
        b_xi.append(bx)
        x = fx
    return np.array(pts), np.array(jacs), np.array(b_om), np.array(b_xi), x


def find_train_orbit(x0, omega: float, period: int, *, params: TwoStageParams | None = None,
                     steps_per_period: int = 128, tol: float = 1e-9,
                     max_iter: int = 30) -> TrainOrbit:
    """Newton (with backtracking) on F^p(x) = x from ``x0``.

    Raises:
        ValueError: If Newton does not reach ``tol`` within ``max_iter`` iterations.
    """
    params = _params(params)
    period = v.integer_at_least("period", period, 1)
    n = int(steps_per_period)
    x = np.asarray(x0, dtype=np.float64).copy()
    eye = np.eye(td.N_STATE)
    for _ in range(max_iter):
        pts, jacs, b_om, b_xi, end = _orbit_linearisation(x, omega, period, params, n)
        g = end - x
        res = float(np.max(np.abs(g)))
        if res <= tol:
            mono = eye
            for a in jacs:
                mono = a @ mono
            mult = np.linalg.eigvals(mono)
            mult = mult[np.argsort(-np.abs(mult))]
            return TrainOrbit(float(omega), period, pts, jacs, b_om, b_xi, mult, res)
        mono = eye
        for a in jacs:
            mono = a @ mono
        try:
            step = np.linalg.solve(mono - eye, -g)
        except np.linalg.LinAlgError:
            break
        t = 1.0
        while t > 1e-4:
            y = x + t * step
            om = np.full((period, params.mesh1_periods), omega)
            gy = td.period_map(y, om, params=params, steps_per_period=n, record=1)[0] - y
            if np.all(np.isfinite(gy)) and float(np.max(np.abs(gy))) < res:
                break
            t *= 0.5
        x = x + t * step
    raise ValueError(f"`x0` leads Newton to no period-{period} orbit at omega={omega:g} "
                     f"within {max_iter} iterations.")


def search_train_orbit(omega: float, *, periods=(1, 2, 3, 4, 5, 6, 7, 8),
                       params: TwoStageParams | None = None, steps_per_period: int = 128,
                       transient: int = 200, n_points: int = 1000, seeds: int = 6,
                       accept=None) -> tuple[TrainOrbit, np.ndarray]:
    """The lowest-period unstable orbit near the attractor at ``omega`` (variance 0).

    Newton from the ``seeds`` closest returns of the trajectory after ``transient``
    common periods, for p in ``periods``, lowest first. ``accept(orbit, trajectory) ->
    bool`` (None: every unstable orbit) may reject an orbit, e.g. one that the motion
    never comes near; the next seed, then the next period, is tried.

    Returns:
        ``(orbit, trajectory)``: the orbit and the (n_points, 30) uncontrolled points.

    Raises:
        ValueError: If no unstable orbit of these periods is found.
    """
    params = _params(params)
    n = int(steps_per_period)
    om = np.full((transient + n_points, params.mesh1_periods), float(omega))
    traj = td.period_map(np.zeros(td.N_STATE), om, params=params, steps_per_period=n,
                         record=n_points)
    for p in periods:
        for i in close_returns(traj, p, seeds):
            try:
                orbit = find_train_orbit(traj[i], omega, p, params=params, steps_per_period=n)
            except ValueError:
                continue
            if np.abs(orbit.multipliers[0]) > 1.0 and (accept is None or accept(orbit, traj)):
                return orbit, traj
    raise ValueError(f"`omega` {omega:g} has no unstable orbit of periods {tuple(periods)} near "
                     f"the attractor of the two-stage train.")
