"""Privileged controllers: they read the model, and OGY the env's true 14-state too.

``static-detuning`` searches the model (``gear_env.analysis.finite_time_lyapunov``)
for the smallest constant detuning that regularises; ``ogy`` designs an unstable
periodic orbit of the model's map (``gear_env.analysis.upo``) with its OGY and
periodic-LQR gains, and reads the env's 14-state each step.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from typing import Any

import numpy as np

from agents.controllers.base import Controller, EnvInfo, _state_reader
from gear_env import _validate as v

# ---------------------------------------------------------------- static detuning

# Process-wide cache of the static-detuning search, keyed by everything it depends on.
_STATIC_CACHE: dict[tuple, tuple[str, float, float]] = {}


def clear_static_cache() -> None:
    """Forget every cached static-detuning design."""
    _STATIC_CACHE.clear()


def static_design(
    info: EnvInfo,
    omega0: float,
    variance: float,
    *,
    n_seeds: int = 8,
    n_periods: int | None = None,
    grid: int = 20,
    seed: int = 12_345,
) -> tuple[str, float, float]:
    """The smallest constant detuning or damping that makes the motion regular.

    ``static_design(info, ω0, variance; n_seeds=8, n_periods=episode, grid=20, seed)
    -> (kind, action_value, exponent)``

    For each candidate, in order of increasing effort (|a| = 0, 1/grid, 2/grid, ... 1,
    the negative detuning first at equal size), the motion is warmed up uncontrolled for
    ``warmup_periods`` at ω0, as in the env, and then run for ``n_periods`` at the
    candidate, and ``gear_env.analysis.finite_time_lyapunov`` gives the exponent along it.
    The first candidate whose exponent is negative for every one of ``n_seeds`` noise
    realisations (seeds ``seed + j``, never an evaluation seed) is returned. The search
    covers the detuning for control "frequency", the damping for "damping", and both for
    "both", where the one with the smaller effort (a²) wins.

    Results are cached per (model, ω0, variance, band, steps) for the process.

    Returns:
        ``(kind, value, exponent)``: kind "frequency" or "damping"; ``value`` is the
        action component; ``exponent`` is the worst of the seeds' exponents. If nothing in
        the band is regular, the candidate with the smallest worst-case exponent.
    """
    from gear_env import dynamics as dyn  # keeps `import agents` light: this loads numba

    # keeps `import agents` light: this loads numba
    from gear_env.analysis.lyapunov import finite_time_lyapunov
    from gear_env.noise import draw_delta_omega  # keeps `import agents` light: this loads numba

    omega0 = v.positive("omega0", omega0)
    variance = v.nonnegative("variance", variance)
    n_periods = int(n_periods or info.episode_steps * info.periods_per_step)
    key = (info.control, info.params, round(omega0, 6), variance, info.max_detuning,
           info.max_damping, info.steps_per_period, info.warmup_periods, n_periods, n_seeds,
           grid, seed)
    if key in _STATIC_CACHE:
        return _STATIC_CACHE[key]

    starts, streams = [], []
    n = info.steps_per_period
    for j in range(n_seeds):
        rng = np.random.default_rng(seed + j)
        warm = omega0 + draw_delta_omega(rng, omega0, variance, info.warmup_periods)
        x = np.zeros(14)
        if info.warmup_periods > 0:
            x = dyn.period_map(x, warm, params=info.params, steps_per_period=n)[-1]
        starts.append(x)
        streams.append(rng.bit_generator.state)  # every candidate continues this stream

    def worst_exponent(omega: float, dxi: float) -> float:
        worst = -math.inf
        for j in range(n_seeds):
            # Common random numbers: every candidate sees the same Δω stream (MODEL.md's
            # iid N(0, variance) with the redraw below 0.05 ω), continued after warm-up.
            rng = np.random.default_rng()
            rng.bit_generator.state = streams[j]
            om = omega + draw_delta_omega(rng, omega, variance, n_periods)
            d = None if dxi == 0.0 else np.full(n_periods, dxi)
            if not np.all(np.isfinite(starts[j])):
                return math.inf  # the uncontrolled warm-up itself blew up
            try:
                lam = finite_time_lyapunov(starts[j], om, params=info.params,
                                           steps_per_period=n, delta_xi=d)
            except ValueError:  # the candidate's run left the finite region
                lam = math.inf
            worst = max(worst, lam if math.isfinite(lam) else math.inf)
            if worst >= 0.0:
                break  # already not regular for one realisation
        return worst

    candidates: list[tuple[float, str, float]] = []  # (effort a², kind, action value)
    steps = np.arange(grid + 1) / grid
    if info.freq_index is not None:
        for s in steps:
            for a in ((-s, s) if s > 0 else (0.0,)):
                candidates.append((a * a, "frequency", float(a)))
    if info.damp_index is not None:
        # s = 0 is "no control"; with a frequency channel too it is already listed there.
        for s in steps[1:] if info.freq_index is not None else steps:
            candidates.append((s * s, "damping", float(s)))
    candidates.sort(key=lambda c: (c[0], c[1] != "damping", c[2]))

    best: tuple[str, float, float] | None = None
    for _, kind, a in candidates:
        if kind == "frequency":
            lam = worst_exponent(omega0 * (1.0 + info.max_detuning * a), 0.0)
            value = a
        else:
            lam = worst_exponent(omega0, a * info.max_damping)
            value = info.damping_action(a * info.max_damping)
        if best is None or lam < best[2]:
            best = (kind, value, lam)
        if lam < 0.0:
            best = (kind, value, lam)
            break
    assert best is not None
    _STATIC_CACHE[key] = best
    return best


class StaticDetuning(Controller):
    """Model-based baseline: the smallest constant detuning (or damping) that regularises.

    At every step it decodes ω0 from the observation, takes the variance from the reset
    info (``on_reset``; else the largest the env may sample), and looks up
    :func:`static_design` for ω0 rounded to ``omega_step`` (default 0.005), so that the
    number of cached searches stays bounded. Within a constant-ω0 episode that is one
    design; under the "run-up" scenario the detuning follows the ramp.

    This is the baseline an engineer would pick first: move the operating point out of
    the chaotic window, then hold it.

    Reads: the model (a search on the env's ModelParams) and the observation's ω0
    (``reads = "model"``).
    """

    name = "static-detuning"
    reads = "model"

    def __init__(self, info: EnvInfo, *, omega_step: float = 0.005, n_seeds: int = 8,
                 grid: int = 20):
        super().__init__(info)
        self.omega_step = v.positive("omega_step", omega_step)
        self.n_seeds = v.integer_at_least("n_seeds", n_seeds, 1)
        self.grid = v.integer_at_least("grid", grid, 1)
        self.variance = info.fixed_variance()
        self.designs: dict[float, tuple[str, float, float]] = {}

    def on_reset(self, reset_info):
        """Use the episode's variance when the env reports it."""
        if "variance" in reset_info:
            self.variance = float(reset_info["variance"])

    def design(self, omega0: float) -> tuple[str, float, float]:
        """``static_design`` at ``omega0`` rounded to ``omega_step``."""
        w = round(round(float(omega0) / self.omega_step) * self.omega_step, 10)
        w = max(w, self.omega_step)  # the observation clips ω0 into (0, 2]
        return static_design(self.info, w, self.variance, n_seeds=self.n_seeds, grid=self.grid)

    def _act(self, obs):
        out = np.empty((obs.shape[0], self.info.action_dim))
        omegas = self.info.omega0_of(obs)
        for i, w in enumerate(omegas):
            kind, value, lam = self.design(w)
            self.designs[float(w)] = (kind, value, lam)
            a = self.info.neutral_action().astype(np.float64)
            a[self.info.freq_index if kind == "frequency" else self.info.damp_index] = value
            out[i] = a
        return out

    def describe(self):
        """Settings for the results page."""
        return {**super().describe(), "omega_step": self.omega_step,
                "n_seeds": self.n_seeds, "grid": self.grid}


# ---------------------------------------------------------------- OGY


# Process-wide cache of OGY designs, keyed by everything the design depends on.
_OGY_CACHE: dict[tuple, OGYDesign] = {}

#: Periods tried for the orbit, lowest first (issue 9: period 1 if usable, else lowest p).
OGY_PERIODS = (1, 2, 3, 4, 5, 6, 7, 8)
#: Default neighbourhood radius ‖x − x*_i‖ (Euclidean over the 14 states, half-backlash
#: units) inside which OGY acts. At ω0 = 1.2 the uncontrolled attractor comes within
#: 0.0037 of the period-4 orbit and is within 0.025 of it 10 % of the time
#: (N = 128, 6000 periods, measured with ``gear_env.analysis.upo``); linear
#: prediction of the next point is accurate there.
OGY_RADIUS = 0.05
#: An orbit is usable when the uncontrolled trajectory is inside the neighbourhood with a
#: kick inside the action band at least this often (else capture would take longer
#: than an episode: 1 % of steps is ~2.6 chances per 256-step episode).
OGY_MIN_REACH = 0.01


def clear_ogy_cache() -> None:
    """Forget every cached OGY design."""
    _OGY_CACHE.clear()


@dataclasses.dataclass(frozen=True)
class OGYDesign:
    """An unstable periodic orbit and the OGY gains along it.

    Attributes:
        orbit: The ``gear_env.analysis.upo.PeriodicOrbit`` (of the env's map, N steps).
        kind: "frequency" (the parameter is the detuning action) or "damping".
        gains: (p, 14) K_i; at phase i the kick is a = K_i · (x − x*_i).
        b_action: (p, 14) ∂F/∂a at x*_i (∂F/∂Ω · ω0 max_detuning, or ∂F/∂Δξ max_damping/2).
        reach: Fraction of an uncontrolled trajectory (variance 0) where the controller
            would act (inside ``radius`` and the kick inside the band).
        rejected: ((p, min |kick| needed, reach), ...) lower-period orbits found but not
            used because the chaotic motion never brings a kick inside the band often
            enough.
        radius: The neighbourhood radius.
    """

    orbit: Any
    kind: str
    gains: np.ndarray
    b_action: np.ndarray
    reach: float
    rejected: tuple
    radius: float

    def kick(self, x: np.ndarray) -> tuple[int, float, float]:
        """``(phase i, distance ‖x − x*_i‖, kick K_i·(x − x*_i))`` at the nearest orbit point."""
        d = x[None, :] - self.orbit.points
        dist = np.linalg.norm(d, axis=1)
        i = int(np.argmin(dist))
        return i, float(dist[i]), float(self.gains[i] @ d[i])


def _ogy_gains(orbit, b_action: np.ndarray) -> np.ndarray:
    """Per-phase OGY gains K_i (least squares on the unstable left subspace).

    At phase i the next point is, to first order, x*_{i+1} + A_i δx + b_i δa. The
    stable manifold of the orbit at phase j is {δ : U_j δ = 0}, with U_j a real basis
    (rows) of the left unstable subspace of the monodromy M_j = A_{j−1} ⋯ A_j (around
    the orbit from phase j). The kick minimises ‖U_{i+1}(A_i δx + b_i δa)‖, i.e.

        δa = K_i δx,    K_i = −(U_{i+1} b_i)ᵀ U_{i+1} A_i / ‖U_{i+1} b_i‖².

    With one unstable multiplier λu, left eigenvector f_u and p = 1 this is the classic
    OGY law δa = −λu (f_u·δx) / (f_u·b) = λu/(λu − 1) (f_u·δx) / (f_u·w) with
    w = ∂x*/∂a = (I − A)⁻¹ b, and the next point lands exactly on the stable manifold.
    """
    p, ns = orbit.period, orbit.points.shape[1]
    gains = np.zeros((p, ns))
    for i in range(p):
        j = (i + 1) % p
        mono = np.eye(ns)
        for step in range(p):
            mono = orbit.jacobians[(j + step) % p] @ mono
        w, vecs = np.linalg.eig(mono.T)  # columns: left eigenvectors of M_j
        rows = []
        for k in np.flatnonzero(np.abs(w) > 1.0):
            if abs(w[k].imag) > 0.0 and w[k].imag < 0.0:
                continue  # the conjugate's real and imaginary parts span the pair
            rows.append(vecs[:, k].real)
            if abs(w[k].imag) > 0.0:
                rows.append(vecs[:, k].imag)
        if not rows:
            continue  # a stable orbit needs no kick
        u = np.array(rows)
        ub = u @ b_action[i]
        gains[i] = -(ub @ (u @ orbit.jacobians[i])) / float(ub @ ub)
    return gains


def _lqr_gains(orbit, b_action: np.ndarray, weight: float, *, sweeps: int = 5000) -> np.ndarray:
    """Periodic LQR gains K_i (a = K_i δx) for the linearised orbit: all 14 directions.

    Minimises Σ_k ‖δx_k‖² + ``weight`` a_k² for δx_{k+1} = A_i δx_k + b_i a_k (i = k mod
    p) by the periodic discrete Riccati recursion, swept backwards around the orbit until
    the gains stop changing (rtol 1e-12):

        S = weight + b_iᵀ P_{i+1} b_i,   K_i = −b_iᵀ P_{i+1} A_i / S,
        P_i = I + weight K_iᵀ K_i + (A_i + b_i K_i)ᵀ P_{i+1} (A_i + b_i K_i).

    Unlike the OGY kick, which only cancels the unstable component, this feedback acts
    on every direction in proportion to its cost; at ω0 = 1.2 it stabilises the
    unstable multiplier and leaves the weakly stable ones (|μ| = 0.943 per 4 periods)
    nearly where they are (measured: 0.943 closed-loop, weight 1 and 0.1).

    Raises:
        ValueError: If the recursion does not converge (non-stabilisable orbit).
    """
    p, ns = orbit.period, orbit.points.shape[1]
    eye = np.eye(ns)
    pm = [eye.copy() for _ in range(p)]
    gains = np.zeros((p, ns))
    for _ in range(sweeps):
        old = gains.copy()
        for i in reversed(range(p)):
            a, b, pn = orbit.jacobians[i], b_action[i], pm[(i + 1) % p]
            pb = pn @ b
            s = weight + float(b @ pb)
            gains[i] = -(pb @ a) / s
            # Joseph form, symmetrised: the textbook P = I + AᵀPA − ... loses symmetry
            # and diverged after ~400 sweeps here (measured); this form converges in ~220.
            c = a + np.outer(b, gains[i])
            q = eye + weight * np.outer(gains[i], gains[i]) + c.T @ pn @ c
            pm[i] = 0.5 * (q + q.T)
        if not np.all(np.isfinite(gains)):
            break
        if np.allclose(gains, old, rtol=1e-12, atol=0.0):
            return gains
    raise ValueError(f"`weight` {weight!r} gives no converged periodic LQR for the period-{p} "
                     f"orbit at omega={orbit.omega:g} within {sweeps} sweeps.")


def orbit_design(info: EnvInfo, orbit, omega0: float, traj: np.ndarray, *,
                 radius: float = OGY_RADIUS) -> tuple[OGYDesign, float]:
    """The OGY design on a given orbit, and its reach along a trajectory.

    Args:
        info: The env's :class:`EnvInfo` (its band and control mode set ∂F/∂a).
        orbit: A ``gear_env.analysis.upo.PeriodicOrbit`` of the env's map at ω0.
        omega0: The operating point (∂Ω/∂a = ω0 max_detuning).
        traj: (P, 14) Poincaré points of an uncontrolled trajectory.
        radius: The neighbourhood radius.

    Returns:
        ``(design, min |kick|)``: the design with ``reach`` the fraction of ``traj``
        inside ``radius`` with its kick inside the band (``rejected`` empty), and the
        least |kick| along ``traj``.
    """
    if info.freq_index is not None:
        b = np.asarray(orbit.d_omega) * omega0 * info.max_detuning  # ∂Ω/∂a = ω0 max_det
        kind = "frequency"
    else:
        b = np.asarray(orbit.d_delta_xi) * 0.5 * info.max_damping  # ∂Δξ/∂a = max/2
        kind = "damping"
    design = OGYDesign(orbit=orbit, kind=kind, gains=_ogy_gains(orbit, b), b_action=b,
                       reach=0.0, rejected=(), radius=radius)
    kicks = np.array([design.kick(x)[1:] for x in traj])
    usable = (kicks[:, 0] <= radius) & (np.abs(kicks[:, 1]) <= 1.0)
    return (dataclasses.replace(design, reach=float(np.mean(usable))),
            float(np.min(np.abs(kicks[:, 1]))))


def ogy_design(
    info: EnvInfo,
    omega0: float,
    *,
    periods=OGY_PERIODS,
    radius: float = OGY_RADIUS,
    min_reach: float = OGY_MIN_REACH,
    n_points: int = 2000,
) -> OGYDesign:
    """The OGY design at ``omega0``: the lowest-period usable unstable orbit and its gains.

    ``ogy_design(info, ω0; periods=1..8, radius=0.05, min_reach=0.01, n_points=2000)
    -> OGYDesign``

    For each p in ``periods``, lowest first, ``gear_env.analysis.upo.
    search_periodic_orbit`` looks for an unstable period-p orbit of the env's map
    (its ``steps_per_period``, no noise, at Ω = ω0 for control "frequency"/"both",
    Δξ = 0) near the trajectory after the env's warm-up. The orbit is used if the
    uncontrolled trajectory (``n_points`` periods) is inside ``radius`` of it with a kick
    inside the band at least ``min_reach`` of the time; otherwise the next p is tried.
    Cached per (model, ω0, band, steps, radius) for the process.

    Raises:
        ValueError: If no usable orbit is found.
    """
    from gear_env import dynamics as dyn  # keeps `import agents` light: this loads numba
    from gear_env.analysis import upo  # keeps `import agents` light: this loads numba

    omega0 = v.positive("omega0", omega0)
    radius = v.positive("radius", radius)
    min_reach = v.in_range("min_reach", min_reach, 0.0, 1.0)
    kind = "frequency" if info.freq_index is not None else "damping"
    periods = tuple(periods)
    key = (kind, info.params, round(omega0, 6), info.max_detuning, info.max_damping,
           info.steps_per_period, info.warmup_periods, periods, radius, min_reach, n_points)
    if key in _OGY_CACHE:
        return _OGY_CACHE[key]
    n = info.steps_per_period
    traj = dyn.period_map(np.zeros(dyn.N_STATE), np.full(info.warmup_periods + n_points, omega0),
                          params=info.params, steps_per_period=n, record=n_points)
    rejected = []
    for p in periods:
        try:
            orbit = upo.search_periodic_orbit(
                omega0, periods=(p,), params=info.params, steps_per_period=n,
                transient=info.warmup_periods, n_points=n_points)
        except ValueError:
            continue
        design, min_kick = orbit_design(info, orbit, omega0, traj, radius=radius)
        if design.reach >= min_reach:
            design = dataclasses.replace(design, rejected=tuple(rejected))
            _OGY_CACHE[key] = design
            return design
        rejected.append((p, min_kick, design.reach))
    raise ValueError(
        f"`omega0` must have a usable unstable periodic orbit for OGY, none of periods "
        f"{periods} found at omega0={omega0:g} (rejected (p, min kick, reach): {rejected})."
    )


class OGY(Controller):
    """Ott-Grebogi-Yorke control of an unstable periodic orbit (model-based, full state).

    Reads: the model and the env's true 14-state (``reads = "model+true state"``).

    The design (:func:`ogy_design`) finds the lowest-period unstable orbit x*_0 ..
    x*_{p−1} of the env's mesh-period map that the chaotic motion visits, with the
    Jacobians A_i = ∂F/∂x and b_i = ∂F/∂a (a the action component) by finite
    differences of the kernel's map. Timing: the observation after step k carries the
    Poincaré point x_k, and the action chosen on it sets Ω (or Δξ) of the *next* mesh
    period, so x_{k+1} = F(x_k; a_k) exactly as linearised (``periods_per_step`` must be
    1). At every step, with i the orbit point nearest to the state x and δx = x − x*_i:

    - if ‖δx‖ ≤ ``radius`` and |K_i δx| ≤ 1, the action is a = K_i δx (see
      ``_ogy_gains``: the smallest kick that puts the next point on the orbit's stable
      manifold; the classic OGY formula for one unstable multiplier);
    - otherwise no control (a = 0; Δξ = 0): OGY waits for the ergodic motion to come
      near the orbit.

    ``law="lqr"`` replaces the kick by the periodic-LQR feedback a = clip(K_i δx) on
    all 14 directions (``_lqr_gains``, action weight ``weight``), applied whenever
    ‖δx‖ ≤ ``radius``, saturated at the band: a pole-placement generalisation of OGY
    that also damps the weakly stable modes, where the noise accumulates. It costs more
    effort; it is what holds the orbit under the paper's lower noise level.

    Where :func:`ogy_design` finds no usable orbit (e.g. ω0 in a periodic window) OGY
    applies no control and records why in ``no_orbit``. A design costs ~1 - 3 s per new
    ω0 (cached per ω0 to 1e-6), so the "run-up" scenario, whose ω0 changes every step,
    is impractical for OGY.

    For control "damping" the damper can only add damping, so only kicks with Δξ ≥ 0
    are applied (a one-sided OGY); for "both" the frequency channel is used.

    **Privileged input.** OGY reads the full 14-state each step, not the observation:
    ``state_fn()`` if given, else ``env.unwrapped.state`` (a copy of the kernel state
    after the last period). This is model-based, like ``static-detuning``; ω0 is
    decoded from the observation.

    Args:
        info: The env.
        env: The env whose state is read (single env, not a vector env).
        state_fn: Alternative to ``env``: a callable returning the (14,) state.
        radius: Neighbourhood radius (default ``OGY_RADIUS``).
        periods: Periods tried for the orbit, lowest first.
        saturate: Law "ogy": inside the radius, also apply kicks larger than the band,
            clipped to it (default False: classic OGY, no kick).
        law: "ogy" (default, the classic kick) or "lqr" (periodic LQR on all 14 states).
        weight: Law "lqr": the action weight R against ‖δx‖² (states O(1)).
    """

    name = "ogy"
    reads = "model+true state"

    def __init__(self, info: EnvInfo, *, env=None, state_fn=None, radius: float = OGY_RADIUS,
                 periods=OGY_PERIODS, saturate: bool = False, law: str = "ogy",
                 weight: float = 1.0):
        super().__init__(info)
        if state_fn is None:
            if env is None:
                raise ValueError("`env` must be given for agent 'ogy': it reads the env's "
                                 "14-state each step, got None.")
            state_fn = _state_reader(env)
            self._reads_env = True
        else:
            self._reads_env = False
        if info.periods_per_step != 1:
            raise ValueError(f"`periods_per_step` must be 1 for agent 'ogy' (one kick per mesh "
                             f"period), got {info.periods_per_step}.")
        self.state_fn = state_fn
        self.radius = v.positive("radius", radius)
        self.saturate = bool(saturate)
        self.law = v.choice("law", law, ("ogy", "lqr"))
        self.weight = v.positive("weight", weight)
        self._lqr: dict[tuple, np.ndarray] = {}  # (Ω, p, kind) of the design → gains
        self.periods = tuple(v.integer_at_least("periods", p, 1) for p in periods)
        self.active = False  # whether the last action was a kick
        self.distance = math.inf  # ‖x − x*_i‖ to the nearest orbit point at the last step
        self.no_orbit: dict[float, str] = {}  # ω0 without a usable orbit: why
        self.active_steps = 0
        self.steps = 0

    def design(self, omega0: float) -> OGYDesign | None:
        """``ogy_design`` at ``omega0`` rounded to 1e-6 (cached); None where there is none."""
        w = round(float(omega0), 6)
        if w in self.no_orbit:
            return None
        try:
            return ogy_design(self.info, w, periods=self.periods, radius=self.radius)
        except ValueError as exc:
            self.no_orbit[w] = str(exc)
            return None

    def for_twin(self, env) -> OGY:
        """A copy reading ``env``'s state (a ``state_fn`` given by the caller is kept)."""
        fn, self.state_fn = self.state_fn, None  # a closure over this env: not copied
        try:
            twin = copy.deepcopy(self)
        finally:
            self.state_fn = fn
        twin.state_fn = _state_reader(env) if self._reads_env else fn
        return twin

    def reset(self, seed: int | None = None) -> None:
        """Start a new evaluation: zero the activity counters."""
        self.active = False
        self.active_steps = 0
        self.steps = 0

    def _act(self, obs):
        if obs.shape[0] != 1:
            raise ValueError(f"`observation` must be one env's for agent 'ogy' (it reads one "
                             f"env's state), got a batch of {obs.shape[0]}.")
        d = self.design(self.info.omega0_of(obs)[0])
        a = self.info.neutral_action().astype(np.float64)
        self.steps += 1
        if d is None:  # no usable orbit at this ω0 (e.g. a periodic ω0): no control
            self.active = False
            return a[None, :]
        x = np.asarray(self.state_fn(), dtype=np.float64)
        i, dist, kick = d.kick(x)
        self.distance = dist
        if self.law == "lqr":
            key = (d.orbit.omega, d.orbit.period, d.kind)
            if key not in self._lqr:
                self._lqr[key] = _lqr_gains(d.orbit, d.b_action, self.weight)
            kick = float(self._lqr[key][i] @ (x - d.orbit.points[i]))
        self.active = bool(np.isfinite(kick) and dist <= self.radius
                           and (self.saturate or self.law == "lqr" or abs(kick) <= 1.0))
        kick = min(max(kick, -1.0), 1.0)
        if self.active and d.kind == "frequency":
            a[self.info.freq_index] = kick
        elif self.active:
            # a − (−1) = kick: Δξ = max (a + 1)/2 rises by max·kick/2 ≥ 0 only.
            self.active = kick > 0.0
            a[self.info.damp_index] = -1.0 + kick if self.active else -1.0
        self.active_steps += int(self.active)
        return a[None, :]

    def describe(self):
        """Settings for the results page."""
        out = {**super().describe(), "law": self.law, "radius": self.radius,
               "periods": list(self.periods), "saturate": self.saturate}
        if self.law == "lqr":
            out["weight"] = self.weight
        return out
