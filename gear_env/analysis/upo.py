"""Unstable periodic orbits of the mesh-period (Poincaré) map, and their linearisation.

``find_periodic_orbit(x0, omega, period; params, steps_per_period, delta_xi, tol,
max_iter, h) -> PeriodicOrbit``

``search_periodic_orbit(omega; periods, params, steps_per_period, transient, n_points,
candidates) -> PeriodicOrbit``

``periodic_orbits(omega; the same, atol) -> tuple[PeriodicOrbit, ...]`` (every distinct
orbit found, as ChaosTools.jl's ``periodicorbits``)

The map is the kernel's RK4 period map ``F(x; Ω, Δξ)`` (`gear_env.dynamics.period_map`,
one mesh period θ: 0 → 2π at constant Ω), 14-dimensional. A period-p orbit is a zero of
``G(x) = F^p(x) − x``; Newton's method solves ``(M − I) δ = −G(x)`` with the monodromy
``M = A_{p−1} ⋯ A_0``, ``A_i = ∂F/∂x`` at the orbit's i-th point.

Jacobians are central finite differences of the map, all columns in one
`gear_env.dynamics.period_map_batch` call (no second copy of the physics):

    ∂F/∂x_j ≈ (F(x + h e_j) − F(x − h e_j)) / 2h,    ∂F/∂Ω ≈ (F(x; Ω + h) − F(x; Ω − h)) / 2h

and the same for Δξ. The truncation error is O(h²) and the rounding error O(ε/h), so
h = 1e-6 (states and Ω are O(1)) gives about 1e-10 in exact arithmetic;
``tests/test_upo.py`` checks that halving h changes the Jacobian by much less than its
entries. The map is smooth except where the mesh passes the backlash edges |x13| = b
(piecewise linear force): a difference that straddles such a crossing is still accurate
to O(h) in the crossing time, which is far below what OGY needs.

``search_periodic_orbit`` seeds Newton from close returns ``|x_{k+p} − x_k|`` of a
chaotic trajectory (the textbook method: P. So et al., Phys. Rev. Lett. 76 (1996)
4705; D. Auerbach et al., Phys. Rev. Lett. 58 (1987) 2387) and from the attractor's
mean, lowest p first.

Reference: E. Ott, C. Grebogi, J. A. Yorke, Phys. Rev. Lett. 64 (1990) 1196 (OGY);
ChaosTools.jl ``periodicorbits``/``ds_periodic_orbit``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gear_env import _validate as v
from gear_env import dynamics as dyn
from gear_env.params import ModelParams

#: Default finite-difference step of the Jacobians (see the module docstring).
DEFAULT_H = 1e-6
#: Newton converges when max |F^p(x) − x| falls below this (the issue asks for 1e-8).
DEFAULT_TOL = 1e-10


@dataclass(frozen=True)
class PeriodicOrbit:
    """A period-p orbit of the mesh-period map and its linearisation along the orbit.

    Attributes:
        omega: Mesh frequency Ω of every period of the orbit.
        delta_xi: Added mesh damping Δξ of every period.
        period: p.
        points: (p, 14) the Poincaré points x*_0 .. x*_{p−1}, F(x*_i) = x*_{i+1 mod p}.
        jacobians: (p, 14, 14) A_i = ∂F/∂x at x*_i.
        d_omega: (p, 14) ∂F/∂Ω at x*_i (the period that starts at x*_i).
        d_delta_xi: (p, 14) ∂F/∂Δξ at x*_i.
        monodromy: (14, 14) M = A_{p−1} ⋯ A_0, the Jacobian of F^p at x*_0.
        multipliers: (14,) complex Floquet multipliers (eigenvalues of M), |·| descending.
        residual: max |F^p(x*_0) − x*_0| at the returned point.
        iterations: Newton iterations used.
        steps_per_period: RK4 steps per mesh period of the map.
        params: The model.
        h: Finite-difference step used for the Jacobians.
    """

    omega: float
    delta_xi: float
    period: int
    points: np.ndarray
    jacobians: np.ndarray
    d_omega: np.ndarray
    d_delta_xi: np.ndarray
    monodromy: np.ndarray
    multipliers: np.ndarray
    residual: float
    iterations: int
    steps_per_period: int
    params: ModelParams
    h: float

    @property
    def unstable_multipliers(self) -> np.ndarray:
        """The multipliers with |λ| > 1 (the orbit is unstable when there is one)."""
        return self.multipliers[np.abs(self.multipliers) > 1.0]

    @property
    def n_unstable(self) -> int:
        """Dimension of the unstable subspace."""
        return int(np.sum(np.abs(self.multipliers) > 1.0))


def _params(params, delta_xi) -> tuple[ModelParams, float]:
    params = ModelParams() if params is None else params
    dxi = v.nonnegative("delta_xi", delta_xi)
    return (params.replace(delta_xi=dxi) if dxi != params.delta_xi else params), dxi


def map_jacobian(
    x,
    omega: float,
    *,
    params: ModelParams | None = None,
    steps_per_period: int = 128,
    delta_xi: float = 0.0,
    h: float = DEFAULT_H,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One mesh period's image and its central-difference Jacobians.

    ``map_jacobian(x, Ω; params, steps_per_period=128, delta_xi=0, h=1e-6)
    -> (F(x), ∂F/∂x, ∂F/∂Ω, ∂F/∂Δξ)``

    Args:
        x: (14,) state at θ = 0.
        omega: Mesh frequency Ω of the period (> 0).
        params: The model; MODEL.md defaults if None.
        steps_per_period: RK4 steps per period (the env's default is 128).
        delta_xi: Added mesh damping Δξ over the period (>= 0).
        h: Finite-difference step (> 0), absolute, for x, Ω and Δξ alike.

    Returns:
        ``(fx, A, b_omega, b_xi)``: (14,) F(x), (14, 14) ∂F/∂x, (14,) ∂F/∂Ω and
        (14,) ∂F/∂Δξ. For Δξ = 0 the Δξ derivative is one-sided (Δξ < 0 is not a damper).
    """
    params, dxi = _params(params, delta_xi)
    omega = v.positive("omega", omega)
    h = v.positive("h", h)
    n = dyn._steps(steps_per_period)
    x = dyn._state("x", x, batch=False)
    ns = dyn.N_STATE
    # Rows: F(x), x ± h e_j (2·14), Ω ± h (2), Δξ + h and Δξ − h (or Δξ itself).
    rows = 1 + 2 * ns + 2 + 2
    xs = np.repeat(x[None, :], rows, axis=0)
    for j in range(ns):
        xs[1 + 2 * j, j] += h
        xs[2 + 2 * j, j] -= h
    om = np.full((rows, 1), omega)
    io = 1 + 2 * ns
    om[io, 0] += h
    om[io + 1, 0] -= h
    cs = np.repeat(params.pack()[None, :], rows, axis=0)
    ix = io + 2
    xi_hi, xi_lo = dxi + h, max(dxi - h, 0.0)
    cs[ix, dyn.C_DXI] = xi_hi
    cs[ix + 1, dyn.C_DXI] = xi_lo
    out = dyn.period_map_batch(xs, om, cs, dyn.mesh_tables(params, n), n)[:, 0, :]
    jac = np.empty((ns, ns))
    for j in range(ns):
        jac[:, j] = (out[1 + 2 * j] - out[2 + 2 * j]) / (2.0 * h)
    b_om = (out[io] - out[io + 1]) / (2.0 * h)
    b_xi = (out[ix] - out[ix + 1]) / (xi_hi - xi_lo)
    return out[0].copy(), jac, b_om, b_xi


def _orbit_linearisation(x0, omega, period, params, n, dxi, h):
    pts = np.empty((period, dyn.N_STATE))
    jacs = np.empty((period, dyn.N_STATE, dyn.N_STATE))
    b_om = np.empty((period, dyn.N_STATE))
    b_xi = np.empty((period, dyn.N_STATE))
    x = np.array(x0, dtype=np.float64)
    mono = np.eye(dyn.N_STATE)
    for i in range(period):
        pts[i] = x
        fx, jacs[i], b_om[i], b_xi[i] = map_jacobian(
            x, omega, params=params, steps_per_period=n, delta_xi=dxi, h=h)
        mono = jacs[i] @ mono
        x = fx
    return pts, jacs, b_om, b_xi, mono, x


def find_periodic_orbit(
    x0,
    omega: float,
    period: int = 1,
    *,
    params: ModelParams | None = None,
    steps_per_period: int = 128,
    delta_xi: float = 0.0,
    tol: float = DEFAULT_TOL,
    max_iter: int = 40,
    h: float = DEFAULT_H,
) -> PeriodicOrbit:
    """Newton's method for a period-p orbit of the mesh-period map.

    ``find_periodic_orbit(x0, Ω, p; params, steps_per_period=128, delta_xi=0,
    tol=1e-10, max_iter=40, h=1e-6) -> PeriodicOrbit``

    Solves ``F^p(x) = x`` with ``x ← x − (M − I)^{-1} (F^p(x) − x)``; a step that does
    not reduce the residual is halved (up to 20 times), which keeps the iteration from
    jumping off the attractor from a rough seed. The orbit is linearised (Jacobians,
    ∂F/∂Ω, ∂F/∂Δξ, multipliers) at the converged point.

    Args:
        x0: (14,) initial guess.
        omega: Mesh frequency Ω (> 0), the same every period.
        period: p (>= 1).
        params: The model; MODEL.md defaults if None.
        steps_per_period: RK4 steps per period; use the env's to control the env.
        delta_xi: Added mesh damping Δξ (>= 0).
        tol: Convergence threshold on max |F^p(x) − x|.
        max_iter: Newton iterations at most.
        h: Finite-difference step of the Jacobians.

    Returns:
        The :class:`PeriodicOrbit`.

    Raises:
        ValueError: If Newton does not reach ``tol`` within ``max_iter`` iterations
            (the message gives the residual reached).
    """
    params, dxi = _params(params, delta_xi)
    omega = v.positive("omega", omega)
    period = v.integer_at_least("period", period, 1)
    tol = v.positive("tol", tol)
    max_iter = v.integer_at_least("max_iter", max_iter, 1)
    n = dyn._steps(steps_per_period)
    x = dyn._state("x0", x0, batch=False)
    eye = np.eye(dyn.N_STATE)

    def residual_of(z):
        end = dyn.period_map(z, np.full(period, omega), params=params, steps_per_period=n,
                             record=1)[0]
        return end - z

    g = residual_of(x)
    res = float(np.max(np.abs(g))) if np.all(np.isfinite(g)) else np.inf
    it = 0
    while res > tol and it < max_iter:
        it += 1
        *_, mono, _ = _orbit_linearisation(x, omega, period, params, n, dxi, h)
        try:
            step = np.linalg.solve(mono - eye, -g)
        except np.linalg.LinAlgError:
            break  # M has the multiplier 1: not an isolated orbit
        t = 1.0
        for _ in range(20):
            trial = x + t * step
            g_t = residual_of(trial)
            r_t = float(np.max(np.abs(g_t))) if np.all(np.isfinite(g_t)) else np.inf
            if r_t < res:
                break
            t *= 0.5
        else:
            break  # no descent along the Newton direction
        x, g, res = trial, g_t, r_t
    if not res <= tol:
        raise ValueError(
            f"`x0` must be near a period-{period} orbit at omega={omega:g}: Newton stopped "
            f"at residual {res:.3g} after {it} iterations (tol {tol:g})."
        )
    pts, jacs, b_om, b_xi, mono, _ = _orbit_linearisation(x, omega, period, params, n, dxi, h)
    mult = np.linalg.eigvals(mono)
    mult = mult[np.argsort(-np.abs(mult))]
    for a in (pts, jacs, b_om, b_xi, mono, mult):
        a.setflags(write=False)
    return PeriodicOrbit(
        omega=omega, delta_xi=dxi, period=period, points=pts, jacobians=jacs, d_omega=b_om,
        d_delta_xi=b_xi, monodromy=mono, multipliers=mult, residual=res, iterations=it,
        steps_per_period=n, params=params, h=float(h),
    )


def minimal_period(orbit: PeriodicOrbit, atol: float = 1e-6) -> int:
    """The smallest q dividing p with x*_q = x*_0 (to ``atol``): the orbit's true period."""
    p = orbit.period
    for q in range(1, p):
        if p % q == 0 and np.max(np.abs(orbit.points[q] - orbit.points[0])) < atol:
            return q
    return p


def close_returns(points, period: int, k: int = 8) -> np.ndarray:
    """Indices i of the ``k`` closest returns ``|x_{i+p} − x_i|`` of a trajectory.

    Args:
        points: (P, 14) consecutive Poincaré points.
        period: p (>= 1).
        k: How many seeds (>= 1); returns closer than p steps to a better one are dropped.

    Returns:
        Indices into ``points``, closest return first.
    """
    pts = np.asarray(points, dtype=np.float64)
    period = v.integer_at_least("period", period, 1)
    k = v.integer_at_least("k", k, 1)
    if pts.ndim != 2 or pts.shape[0] <= period:
        raise ValueError(f"`points` must be (P, 14) with P > period={period}, got {pts.shape}.")
    d = np.linalg.norm(pts[period:] - pts[:-period], axis=1)
    chosen: list[int] = []
    for i in np.argsort(d):
        if all(abs(int(i) - j) > period for j in chosen):
            chosen.append(int(i))
        if len(chosen) == k:
            break
    return np.array(chosen, dtype=int)


def _orbits_near(traj, omega, periods, params, steps_per_period, dxi, candidates, tol,
                 unstable_only):
    """Yield the orbits Newton finds from ``traj``'s close returns, lowest p first.

    For each p in ``periods``, in order, Newton starts from the attractor's mean (p = 1
    only) and from the ``candidates`` closest returns; an orbit is yielded when it is of
    minimal period p (and has a multiplier |λ| > 1 if ``unstable_only``). Repeats of one
    orbit are yielded again: the callers decide what is distinct.
    """
    for p in periods:
        p = v.integer_at_least("period", p, 1)
        if p >= len(traj):
            continue
        seeds = [traj[i] for i in close_returns(traj, p, candidates)]
        if p == 1:
            seeds.insert(0, traj.mean(axis=0))
        for s in seeds:
            try:
                orbit = find_periodic_orbit(s, omega, p, params=params,
                                            steps_per_period=steps_per_period, delta_xi=dxi,
                                            tol=tol)
            except ValueError:
                continue
            if orbit.n_unstable == 0 and unstable_only:
                continue
            if minimal_period(orbit) < p:
                continue  # a lower-period orbit repeated: found (or missed) under its own p
            yield orbit


def _trajectory(omega, params, steps_per_period, x0, transient, n_points):
    """The ``n_points`` Poincaré points after ``transient`` periods from ``x0`` (zeros)."""
    transient = v.integer_at_least("transient", transient, 0)
    n_points = v.integer_at_least("n_points", n_points, 2)
    x_start = np.zeros(dyn.N_STATE) if x0 is None else dyn._state("x0", x0, batch=False)
    return dyn.period_map(x_start, np.full(transient + n_points, omega), params=params,
                          steps_per_period=steps_per_period, record=n_points)


def search_periodic_orbit(
    omega: float,
    *,
    periods=(1, 2, 3, 4, 5, 6, 7, 8),
    params: ModelParams | None = None,
    steps_per_period: int = 128,
    delta_xi: float = 0.0,
    x0=None,
    transient: int = 200,
    n_points: int = 2000,
    candidates: int = 8,
    tol: float = DEFAULT_TOL,
    unstable_only: bool = True,
) -> PeriodicOrbit:
    """The lowest-period (unstable) orbit found near a trajectory at Ω.

    ``search_periodic_orbit(Ω; periods=1..8, params, steps_per_period=128, delta_xi=0,
    x0=zeros, transient=200, n_points=2000, candidates=8, tol=1e-10)
    -> PeriodicOrbit``

    The trajectory from ``x0`` (MODEL.md's zero state by default) is run for
    ``transient`` periods (the env's warm-up) and then ``n_points`` periods. For each p
    in ``periods``, in order, Newton starts from the attractor's mean (p = 1 only; the
    period-1 saddle of a period-doubled attractor often lies between its bands, where
    no close return comes) and from the ``candidates`` closest returns; the first orbit
    found is returned, so among the orbits found the lowest period wins.
    :func:`periodic_orbits` returns every distinct one instead.

    Args:
        omega: Mesh frequency Ω (> 0).
        periods: Periods to try, in order.
        params: The model.
        steps_per_period: RK4 steps per period.
        delta_xi: Added mesh damping.
        x0: (14,) start of the trajectory; zeros if None.
        transient: Periods discarded before the close returns are looked for.
        n_points: Periods searched for close returns.
        candidates: Close returns tried per period.
        tol: Newton's tolerance.
        unstable_only: Skip orbits without a multiplier |λ| > 1 (e.g. a periodic window).

    Returns:
        The :class:`PeriodicOrbit`.

    Raises:
        ValueError: If no orbit of the given periods is found.
    """
    params, dxi = _params(params, delta_xi)
    omega = v.positive("omega", omega)
    traj = _trajectory(omega, params, steps_per_period, x0, transient, n_points)
    for orbit in _orbits_near(traj, omega, periods, params, steps_per_period, dxi,
                              candidates, tol, unstable_only):
        return orbit
    raise ValueError(
        f"`omega` must have an unstable periodic orbit of period in {tuple(periods)}, "
        f"none found at omega={omega:g} from {candidates} close returns each."
    )


def same_orbit(a: PeriodicOrbit, b: PeriodicOrbit, atol: float = 1e-6) -> bool:
    """Whether two orbits are one: the same period, and b's first point is one of a's."""
    return (a.period == b.period
            and bool(np.any(np.max(np.abs(a.points - b.points[0]), axis=1) < atol)))


def periodic_orbits(
    omega: float,
    *,
    periods=(1, 2, 3, 4, 5, 6, 7, 8),
    params: ModelParams | None = None,
    steps_per_period: int = 128,
    delta_xi: float = 0.0,
    x0=None,
    transient: int = 200,
    n_points: int = 2000,
    candidates: int = 8,
    tol: float = DEFAULT_TOL,
    unstable_only: bool = True,
    atol: float = 1e-6,
) -> tuple[PeriodicOrbit, ...]:
    """Every distinct (unstable) orbit found near a trajectory at Ω, lowest period first.

    ``periodic_orbits(Ω; periods=1..8, ..., atol=1e-6) -> tuple[PeriodicOrbit, ...]``

    The search of :func:`search_periodic_orbit` (the same trajectory, seeds and Newton),
    run over all ``periods`` and all ``candidates`` seeds instead of stopping at the
    first orbit, as ChaosTools.jl's ``periodicorbits`` lists all the orbits it finds.
    Two finds are one orbit when they have the same period and a point in common to
    ``atol`` (:func:`same_orbit`: an orbit started at another of its points). What it
    finds depends on the trajectory: more ``n_points`` and ``candidates`` find more
    orbits; an empty tuple means none was found, not that none exists.

    Args:
        omega: Mesh frequency Ω (> 0).
        periods: Periods to try, in order.
        params: The model.
        steps_per_period: RK4 steps per period.
        delta_xi: Added mesh damping.
        x0: (14,) start of the trajectory; zeros if None.
        transient: Periods discarded before the close returns are looked for.
        n_points: Periods searched for close returns.
        candidates: Close returns tried per period.
        tol: Newton's tolerance.
        unstable_only: Skip orbits without a multiplier |λ| > 1.
        atol: Max-norm distance under which two points are one.

    Returns:
        The distinct orbits, in the order found (period by period, closest return first).
    """
    params, dxi = _params(params, delta_xi)
    omega = v.positive("omega", omega)
    atol = v.positive("atol", atol)
    traj = _trajectory(omega, params, steps_per_period, x0, transient, n_points)
    found: list[PeriodicOrbit] = []
    for orbit in _orbits_near(traj, omega, periods, params, steps_per_period, dxi,
                              candidates, tol, unstable_only):
        if not any(same_orbit(f, orbit, atol) for f in found):
            found.append(orbit)
    return tuple(found)
