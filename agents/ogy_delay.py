"""``ogy-delay``: data-driven OGY in delay coordinates, with no model (observation only).

Experimental chaos control has no equations of the plant: Ditto, Rauseo and Spano
(1990) held a period-1 orbit of a magnetoelastic ribbon with OGY from measured
Poincaré points, and Dressler and Nitsche (1992) showed that in delay coordinates the
next point depends on the current *and the previous* parameter value. This controller
does the same with the gear's observed Poincaré samples of x13:

1. **Learning phase** (:func:`collect`), on the train split and training seeds
   (``agents.tuning``): ``episodes`` episodes with a small dithered action,
   u ~ U(−dither, dither), record the delay vector ξ_k = (x13_k, x13_{k−1}, ...,
   x13_{k−m+1}) from the observation, the action u_k the env applied and the one before,
   u_{k−1} (both read back from the observation), and the next sample x13_{k+1}.
2. **Orbit** (:func:`identify`): for p = 1, 2, ... the close returns |ξ_{k+p} − ξ_k|
   (Lathrop and Kostelich 1989) that are not returns of a divisor of p; the lowest p
   with one below ``tolerance`` seeds the orbit ξ*_0 .. ξ*_{p−1}.
3. **Linearisation**: at each phase i, least squares on the ``neighbours`` data points
   nearest to ξ*_i, x13_{k+1} = c_i + α_i·(ξ_k − ξ*_i) + β_i u_k + γ_i u_{k−1}; the
   other components of ξ_{k+1} are ξ_k shifted. The orbit is then re-solved as the
   periodic orbit of the p fitted affine maps (u = 0) and the fit repeated around it
   (``iterations`` times).
4. **Control**: on the augmented state z = (ξ, u_{k−1}), with Jacobians
   J_i = [[A_i, γ_i e_1], [0, 0]] and action column b_i = (β_i e_1, 1), the kick is the
   project's OGY law ``agents.controllers._ogy_gains`` (the smallest kick that puts
   the next point on the identified orbit's stable manifold) or, with ``law="lqr"``,
   its periodic-LQR gains. At phase i nearest to ξ (‖ξ − ξ*_i‖ ≤ ``radius``) the
   action is u = K_i (z − z*_i), saturated at the band; elsewhere no control.

Reads the observation only: the K x13 samples (either observation mode, ``observe=
"full"`` or ``"x13"``) and the last applied action. Its learning phase runs the train
split's env with its own dithered actions, as an experimenter would; it never reads
the env's state, its model or the episode being scored.

For control "damping" the damper only adds damping: u = Δξ / max_damping ∈ [0, 1], the
dither is one-sided (u ~ U(0, dither)) and only kicks u > 0 are applied. For "both" the
frequency channel is used.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from typing import Any

import numpy as np

from agents.controllers import Controller, EnvInfo
from agents.tuning import TUNE_SEED, check_tuning_seeds, config_key, make_train_env, train_env_of
from gear_env import _validate as v

#: Periods tried for the orbit, lowest first (as the model-based OGY).
PERIODS = (1, 2, 3, 4, 5, 6, 7, 8)

# Process-wide caches: the learning phase's data and the designs made from it.
_DATA_CACHE: dict[tuple, DelayData] = {}
_DESIGN_CACHE: dict[tuple, DelayOGYDesign] = {}


def clear_cache() -> None:
    """Forget every cached learning phase and design."""
    _DATA_CACHE.clear()
    _DESIGN_CACHE.clear()


@dataclasses.dataclass(frozen=True)
class DelayData:
    """The learning phase's record, one row per step.

    Attributes:
        xi: (n, H) observed x13 samples, newest first (H = the env's history).
        u: (n,) control coordinate the env applied on that step (u_k).
        u_prev: (n,) the one applied on the step before (u_{k−1}).
        nxt: (n,) the next x13 sample, x13_{k+1}.
        episode: (n,) episode index (returns never cross episodes).
    """

    xi: np.ndarray
    u: np.ndarray
    u_prev: np.ndarray
    nxt: np.ndarray
    episode: np.ndarray


@dataclasses.dataclass(frozen=True)
class DelayOGYDesign:
    """An orbit identified in delay coordinates and its OGY gains.

    Attributes:
        period: p.
        embedding: m, the delay vector's length.
        points: (p, m + 1) z*_i = (ξ*_i, 0).
        jacobians: (p, m + 1, m + 1) J_i of the augmented map.
        b: (p, m + 1) ∂z_{k+1}/∂u_k.
        gains: (p, m + 1) K_i.
        multiplier: The largest |eigenvalue| of the identified monodromy J_{p−1}⋯J_0.
        close_return: The smallest close return that seeded the orbit.
        fit_radius: Largest distance of a neighbour used in the fits.
        n_data: Rows of the learning phase.
    """

    period: int
    embedding: int
    points: np.ndarray
    jacobians: np.ndarray
    b: np.ndarray
    gains: np.ndarray
    multiplier: float
    close_return: float
    fit_radius: float
    n_data: int

    def kick(self, z: np.ndarray) -> tuple[int, float, float]:
        """``(phase i, ‖ξ − ξ*_i‖, K_i·(z − z*_i))`` at the orbit point nearest to ξ."""
        m = self.embedding
        d = np.linalg.norm(z[None, :m] - self.points[:, :m], axis=1)
        i = int(np.argmin(d))
        return i, float(d[i]), float(self.gains[i] @ (z - self.points[i]))


def _channel(info: EnvInfo) -> tuple[str, int]:
    """(kind, action index) of the channel the controller uses."""
    if info.freq_index is not None:
        return "frequency", info.freq_index
    return "damping", info.damp_index


def _u_of_action(kind: str, a: np.ndarray) -> np.ndarray:
    """Control coordinate of action values: a itself, or Δξ / max = (a + 1)/2."""
    return a if kind == "frequency" else 0.5 * (a + 1.0)


def _action_of_u(kind: str, u: float) -> float:
    return u if kind == "frequency" else 2.0 * u - 1.0


def _last_action_index(info: EnvInfo, index: int) -> int:
    """Position of action component ``index`` in the observation (before ω0)."""
    return info.omega0_index - info.action_dim + index


def collect(env, info: EnvInfo, *, episodes: int, dither: float, seed: int) -> DelayData:
    """The learning phase: ``episodes`` episodes of dithered actions from seed ``seed``.

    Episode j is ``env.reset(seed=seed + j)``; the dither is drawn from
    ``numpy.random.default_rng(seed)``. Channels other than the controller's stay neutral.
    """
    kind, idx = _channel(info)
    rng = np.random.default_rng(seed)
    ia = _last_action_index(info, idx)
    xi, u, up, nxt, ep = [], [], [], [], []
    for j in range(episodes):
        obs, _ = env.reset(seed=seed + j)
        done = False
        while not done:
            a = info.neutral_action().astype(np.float64)
            r = rng.uniform(0.0, dither) if kind == "damping" else rng.uniform(-dither, dither)
            a[idx] = _action_of_u(kind, r)
            o2 = np.asarray(obs, dtype=np.float64)[None, :]
            xi.append(info.x13(o2)[0][::-1])
            up.append(float(_u_of_action(kind, o2[0, ia])))
            obs, _, terminated, truncated, _ = env.step(a.astype(np.float32))
            o3 = np.asarray(obs, dtype=np.float64)[None, :]
            u.append(float(_u_of_action(kind, o3[0, ia])))  # as applied (rate limit)
            nxt.append(float(info.x13(o3)[0][-1]))
            ep.append(j)
            done = terminated or truncated
    return DelayData(np.array(xi), np.array(u), np.array(up), np.array(nxt), np.array(ep))


def _close_returns(z: np.ndarray, episode: np.ndarray, p: int) -> np.ndarray:
    """|z_{k+p} − z_k| for returns inside one episode that no divisor of p explains."""
    n = z.shape[0]
    if n <= p:
        return np.full(0, np.inf)
    r = np.linalg.norm(z[p:] - z[:-p], axis=1)
    r[episode[p:] != episode[:-p]] = np.inf
    for q in range(1, p):
        if p % q == 0:
            # A period-q point returns after p too: keep only returns far better than q's.
            rq = np.linalg.norm(z[q : n - p + q] - z[: n - p], axis=1)
            r[rq < 5.0 * r] = np.inf
    return r


def _fit_phase(data: DelayData, z: np.ndarray, centre: np.ndarray, neighbours: int):
    """Least squares x13_{k+1} = c + α·(ξ − ξ*) + β u + γ u_prev on the nearest rows."""
    m = centre.shape[0]
    dist = np.linalg.norm(z - centre[None, :], axis=1)
    idx = np.argsort(dist)[:neighbours]
    design = np.column_stack([np.ones(idx.size), z[idx] - centre, data.u[idx], data.u_prev[idx]])
    coef, *_ = np.linalg.lstsq(design, data.nxt[idx], rcond=None)
    return coef[0], coef[1 : 1 + m], float(coef[1 + m]), float(coef[2 + m]), float(dist[idx].max())


def identify(
    data: DelayData,
    *,
    embedding: int = 4,
    periods=PERIODS,
    tolerance: float = 0.02,
    neighbours: int = 60,
    iterations: int = 5,
    law: str = "ogy",
    weight: float = 1.0,
) -> DelayOGYDesign:
    """The lowest-period orbit of the recorded delay vectors and its OGY gains.

    ``identify(data; embedding=4, periods=1..8, tolerance=0.02, neighbours=60,
    iterations=5, law="ogy", weight=1) -> DelayOGYDesign`` (see the module docstring).

    Raises:
        ValueError: If no period has a close return below ``tolerance``, or the data are
            too few for the fit, or the identified orbit is not unstable.
    """
    from agents.controllers import _lqr_gains, _ogy_gains

    m = v.integer_at_least("embedding", embedding, 1)
    if m > data.xi.shape[1]:
        raise ValueError(f"`embedding` must be at most the env's history {data.xi.shape[1]}, "
                         f"got {embedding!r}.")
    tolerance = v.positive("tolerance", tolerance)
    neighbours = v.integer_at_least("neighbours", neighbours, m + 3)
    iterations = v.integer_at_least("iterations", iterations, 1)
    law = v.choice("law", law, ("ogy", "lqr"))
    z = data.xi[:, :m]
    if z.shape[0] < neighbours:
        raise ValueError(f"`neighbours` must be at most the learning phase's {z.shape[0]} "
                         f"rows, got {neighbours!r}.")
    found = None
    best_seen = []
    for p in periods:
        p = v.integer_at_least("periods", p, 1)
        r = _close_returns(z, data.episode, p)
        if r.size and np.isfinite(r).any():
            k = int(np.argmin(r))
            best_seen.append((p, float(r[k])))
            if r[k] <= tolerance:
                found = (p, k, float(r[k]))
                break
    if found is None:
        raise ValueError(f"`tolerance` {tolerance:g} admits no close return of periods "
                         f"{tuple(periods)} in the learning phase (smallest (p, return): "
                         f"{best_seen}).")
    p, k, ret = found
    orbit = z[k : k + p].copy()
    eye = np.eye(m)
    for _ in range(iterations):
        maps, fit_r = [], 0.0
        for i in range(p):
            c, alpha, beta, gamma, rad = _fit_phase(data, z, orbit[i], neighbours)
            a = np.zeros((m, m))
            a[0] = alpha
            if m > 1:
                a[1:, :-1] = np.eye(m - 1)  # the older samples shift by one
            off = np.zeros(m)
            off[0] = c - alpha @ orbit[i]
            maps.append((a, off, beta, gamma))
            fit_r = max(fit_r, rad)
        mono, shift = np.eye(m), np.zeros(m)
        for a, off, _, _ in maps:
            mono, shift = a @ mono, a @ shift + off
        try:
            z0 = np.linalg.solve(eye - mono, shift)
        except np.linalg.LinAlgError:
            raise ValueError(f"`embedding` {m} gives a singular orbit equation for the "
                             f"period-{p} close return.") from None
        new = [z0]
        for a, off, _, _ in maps[:-1]:
            new.append(a @ new[-1] + off)
        orbit = np.array(new)
    ns = m + 1
    jac = np.zeros((p, ns, ns))
    bvec = np.zeros((p, ns))
    for i, (a, _, beta, gamma) in enumerate(maps):
        jac[i, :m, :m] = a
        jac[i, 0, m] = gamma
        bvec[i, 0] = beta
        bvec[i, m] = 1.0
    mono = np.eye(ns)
    for i in range(p):
        mono = jac[i] @ mono
    mult = float(np.max(np.abs(np.linalg.eigvals(mono))))
    if not mult > 1.0:
        raise ValueError(f"`periods` {tuple(periods)}: the identified period-{p} orbit is not "
                         f"unstable (largest multiplier {mult:.3g}); nothing for OGY to hold.")
    points = np.column_stack([orbit, np.zeros(p)])
    shim = _Orbit(period=p, points=points, jacobians=jac, omega=math.nan)
    gains = _ogy_gains(shim, bvec) if law == "ogy" else _lqr_gains(shim, bvec, weight)
    return DelayOGYDesign(period=p, embedding=m, points=points, jacobians=jac, b=bvec,
                          gains=gains, multiplier=mult, close_return=ret, fit_radius=fit_r,
                          n_data=int(z.shape[0]))


@dataclasses.dataclass(frozen=True)
class _Orbit:
    """The fields of ``upo.PeriodicOrbit`` that the project's gain designs read."""

    period: int
    points: np.ndarray
    jacobians: np.ndarray
    omega: float


class OGYDelay(Controller):
    """Data-driven OGY on delay coordinates of the observed x13 (reads: observation only).

    See the module docstring for the method. The design is made once per (train
    configuration, options) and cached for the process.

    Args:
        info: The env.
        env: The env it acts on (made with ``gymnasium.make``); its train split
            (``agents.tuning.train_env_of``) runs the learning phase. Or give
            ``train_env_id`` (and ``train_env_kwargs``) directly.
        train_env_id: The env id of the learning phase.
        train_env_kwargs: Its keywords.
        episodes: Learning-phase episodes (default 20).
        dither: Learning-phase action amplitude, in action units (default 0.5).
        seed: First learning-phase seed (default ``agents.tuning.TUNE_SEED``).
        embedding: m, the delay vector's length (≤ the env's history; default 4).
        periods: Periods tried, lowest first.
        tolerance: Largest close return accepted as an orbit (default 0.02, x13 units).
        neighbours: Rows per phase in the local fits (default 60).
        radius: ‖ξ − ξ*_i‖ inside which it acts (default 0.05, x13 units).
        law: "ogy" (default: the stable-manifold kick, saturated at the band) or "lqr".
        weight: Law "lqr": the action weight.
    """

    name = "ogy-delay"
    reads = "observation"

    def __init__(self, info: EnvInfo, *, env=None, train_env_id: str | None = None,
                 train_env_kwargs=None, episodes: int = 20, dither: float = 0.5,
                 seed: int = TUNE_SEED, embedding: int = 4, periods=PERIODS,
                 tolerance: float = 0.02, neighbours: int = 60, radius: float = 0.05,
                 law: str = "ogy", weight: float = 1.0):
        super().__init__(info)
        if info.periods_per_step != 1:
            raise ValueError(f"`periods_per_step` must be 1 for agent 'ogy-delay' (one kick per "
                             f"mesh period), got {info.periods_per_step}.")
        if train_env_id is None:
            if env is None:
                raise ValueError("`env` must be given for agent 'ogy-delay' (its train split "
                                 "runs the learning phase), got None.")
            train_env_id, train_env_kwargs = train_env_of(env)
        self.train_env_id = str(train_env_id)
        self.train_env_kwargs = dict(train_env_kwargs or {})
        self.seed, self.episodes = check_tuning_seeds(seed, episodes)
        self.dither = v.in_range("dither", dither, 0.0, 1.0)
        if self.dither == 0.0:
            raise ValueError("`dither` must be > 0 (the action sensitivity is fitted from "
                             "it), got 0.")
        self.embedding = v.integer_at_least("embedding", embedding, 1)
        if self.embedding > info.history:
            raise ValueError(f"`embedding` must be at most the env's history {info.history}, "
                             f"got {embedding!r}.")
        self.periods = tuple(v.integer_at_least("periods", p, 1) for p in periods)
        self.tolerance = v.positive("tolerance", tolerance)
        self.neighbours = v.integer_at_least("neighbours", neighbours, self.embedding + 3)
        self.radius = v.positive("radius", radius)
        self.law = v.choice("law", law, ("ogy", "lqr"))
        self.weight = v.positive("weight", weight)
        self.kind, self.index = _channel(info)
        self.no_orbit: str | None = None
        self.design = self._design()
        self.active = False
        self.active_steps = 0
        self.steps = 0

    def _design(self) -> DelayOGYDesign | None:
        cfg = config_key(self.train_env_id, self.train_env_kwargs)
        dkey = (cfg, self.episodes, self.dither, self.seed)
        key = (dkey, self.embedding, self.periods, self.tolerance, self.neighbours, self.law,
               self.weight)
        if key in _DESIGN_CACHE:
            return _DESIGN_CACHE[key]
        if dkey not in _DATA_CACHE:
            env = make_train_env(self.train_env_id, self.train_env_kwargs)
            try:
                tinfo = EnvInfo.from_env(env)
                if (tinfo.history, tinfo.control) != (self.info.history, self.info.control):
                    raise ValueError(f"`train_env_id` {self.train_env_id!r} must have the env's "
                                     f"history and control ({self.info.history}, "
                                     f"{self.info.control!r}), got ({tinfo.history}, "
                                     f"{tinfo.control!r}).")
                _DATA_CACHE[dkey] = collect(env, tinfo, episodes=self.episodes,
                                            dither=self.dither, seed=self.seed)
            finally:
                env.close()
        try:
            design = identify(_DATA_CACHE[dkey], embedding=self.embedding, periods=self.periods,
                              tolerance=self.tolerance, neighbours=self.neighbours,
                              law=self.law, weight=self.weight)
        except ValueError as exc:
            self.no_orbit = str(exc)  # e.g. a periodic plant: no orbit to hold, no control
            return None
        _DESIGN_CACHE[key] = design
        return design

    def reset(self, seed: int | None = None) -> None:
        """Start a new evaluation: zero the activity counters."""
        self.active = False
        self.active_steps = 0
        self.steps = 0

    def for_twin(self, env) -> OGYDelay:
        """An independent copy (the design is shared: it is read-only)."""
        design, self.design = self.design, None
        try:
            twin = copy.deepcopy(self)
        finally:
            self.design = design
        twin.design = design
        return twin

    def _act(self, obs):
        out = np.empty((obs.shape[0], self.info.action_dim))
        ia = _last_action_index(self.info, self.index)
        xi = self.info.x13(obs)[:, ::-1][:, : self.embedding]
        for j in range(obs.shape[0]):
            a = self.info.neutral_action().astype(np.float64)
            self.steps += 1
            self.active = False
            if self.design is not None:
                z = np.append(xi[j], _u_of_action(self.kind, obs[j, ia]))
                _, dist, kick = self.design.kick(z)
                if dist <= self.radius and np.isfinite(kick):
                    u = min(max(kick, -1.0), 1.0)
                    if self.kind == "damping":
                        u = min(max(kick, 0.0), 1.0)  # the damper only adds damping
                    self.active = u != 0.0
                    a[self.index] = _action_of_u(self.kind, u)
            self.active_steps += int(self.active)
            out[j] = a
        return out

    def describe(self) -> dict[str, Any]:
        """Settings for the results page (and the identified orbit)."""
        out = {"name": self.name, "reads": self.reads, "train_env": self.train_env_id,
               "episodes": self.episodes, "dither": self.dither, "seed": self.seed,
               "embedding": self.embedding, "radius": self.radius, "law": self.law,
               "tolerance": self.tolerance, "neighbours": self.neighbours}
        if self.design is None:
            out["no_orbit"] = self.no_orbit
        else:
            out.update(period=self.design.period, multiplier=self.design.multiplier,
                       close_return=self.design.close_return)
        return out
