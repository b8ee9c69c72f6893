"""``ogy-delay``: data-driven OGY in delay coordinates, with no model (observation only).

Experimental chaos control has no equations of the plant: Ditto, Rauseo and Spano
(1990) held a period-1 orbit of a magnetoelastic ribbon with OGY from measured
Poincaré points, and Dressler and Nitsche (1992) showed that in delay coordinates the
next point depends on the current *and the previous* parameter value. This controller
does the same with the gear's observed Poincaré samples of x13:

1. **Learning phase** (:func:`collect`), on the train split and training seeds
   (``agents.controllers.tuning``): ``episodes`` episodes with a small dithered action,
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

from agents.controllers.base import Controller, EnvInfo
from agents.controllers.privileged import _lqr_gains, _ogy_gains
from agents.controllers.tuning import (
    TUNE_SEED,
    check_tuning_seeds,
    config_key,
    make_train_env,
    resolve_train_split,
)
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
    """The learning phase's record, one entry per episode.

    Attributes:
        x13: Per episode, the observed x13 samples: the K of the first observation,
            oldest first, then the newest sample of every later observation.
        u: Per episode, the control coordinate applied before the first step (u_{−1},
            read from the first observation) and then on every step, as the next
            observation reports it.
        history: K.
    """

    x13: tuple[np.ndarray, ...]
    u: tuple[np.ndarray, ...]
    history: int

    def rows(self, m: int, q: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Regression rows: ``(xi, lags, u_now, nxt, episode)``.

        ``xi`` (n, m): x13_k .. x13_{k−m+1}; ``lags`` (n, q − 1): u_{k−1} .. u_{k−q+1};
        ``u_now`` (n,): u_k; ``nxt`` (n,): x13_{k+1}; ``episode`` (n,).
        """
        xi, lags, now, nxt, ep = [], [], [], [], []
        k0 = self.history - 1  # index of the current sample at step 0
        for e, (x, u) in enumerate(zip(self.x13, self.u, strict=True)):
            steps = u.shape[0] - 1
            for k in range(steps):
                t = k0 + k
                if t - m + 1 < 0 or k - q + 2 < 0:
                    continue
                xi.append(x[t - m + 1 : t + 1][::-1])
                lags.append(u[k - q + 2 : k + 1][::-1])  # u_{k−1} .. u_{k−q+1}
                now.append(u[k + 1])
                nxt.append(x[t + 1])
                ep.append(e)
        return (np.array(xi), np.array(lags).reshape(len(xi), q - 1), np.array(now),
                np.array(nxt), np.array(ep))


@dataclasses.dataclass(frozen=True)
class DelayOGYDesign:
    """An orbit identified in delay coordinates and its OGY gains.

    The augmented state is z = (x13_k .. x13_{k−m+1}, u_{k−1} .. u_{k−q+1}).

    Attributes:
        period: p.
        embedding: m, the x13 delays.
        action_lags: q, the actions in the regression (u_k .. u_{k−q+1}).
        points: (p, m + q − 1) z*_i (the actions 0 on the orbit).
        jacobians: (p, m + q − 1, m + q − 1) J_i of the augmented map.
        b: (p, m + q − 1) ∂z_{k+1}/∂u_k.
        gains: (p, m + q − 1) K_i.
        multiplier: The largest |eigenvalue| of the identified monodromy J_{p−1}⋯J_0.
        close_return: The smallest close return that seeded the orbit.
        fit_radius: Largest distance of a neighbour used in the fits.
        n_data: Regression rows of the learning phase.
    """

    period: int
    embedding: int
    action_lags: int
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


def _u_of_action(kind: str, a):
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
    xs, us = [], []
    for j in range(episodes):
        obs, _ = env.reset(seed=seed + j)
        o2 = np.asarray(obs, dtype=np.float64)[None, :]
        x = list(info.x13(o2)[0])
        u = [float(_u_of_action(kind, o2[0, ia]))]
        done = False
        while not done:
            a = info.neutral_action().astype(np.float64)
            r = rng.uniform(0.0, dither) if kind == "damping" else rng.uniform(-dither, dither)
            a[idx] = _action_of_u(kind, r)
            obs, _, terminated, truncated, _ = env.step(a.astype(np.float32))
            o2 = np.asarray(obs, dtype=np.float64)[None, :]
            u.append(float(_u_of_action(kind, o2[0, ia])))  # as applied (rate limit)
            x.append(float(info.x13(o2)[0][-1]))
            done = terminated or truncated
        xs.append(np.array(x))
        us.append(np.array(u))
    return DelayData(tuple(xs), tuple(us), int(info.history))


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


def identify(
    data: DelayData,
    *,
    embedding: int = 4,
    action_lags: int = 4,
    periods=PERIODS,
    tolerance: float = 0.02,
    min_returns: int = 20,
    neighbours: int = 60,
    iterations: int = 5,
    law: str = "lqr",
    weight: float = 1.0,
) -> DelayOGYDesign:
    """The lowest-period orbit of the recorded delay vectors and its OGY gains.

    ``identify(data; embedding=4, action_lags=4, periods=1..8, tolerance=0.02,
    min_returns=20, neighbours=60, iterations=5, law="lqr", weight=1) -> DelayOGYDesign``
    (see the module docstring; the regression of x13_{k+1} takes the m x13 delays and
    the q actions u_k .. u_{k−q+1}). A period is accepted when the learning phase
    returns within ``tolerance`` at least ``min_returns`` times (the motion visits the
    orbit, as the model-based OGY's ``min_reach``); the closest return seeds it.

    Raises:
        ValueError: If no period has a close return below ``tolerance``, or the data are
            too few for the fit, or the identified orbit is not unstable.
    """
    m = v.integer_at_least("embedding", embedding, 1)
    q = v.integer_at_least("action_lags", action_lags, 1)
    if m > data.history:
        raise ValueError(f"`embedding` must be at most the env's history {data.history}, "
                         f"got {embedding!r}.")
    tolerance = v.positive("tolerance", tolerance)
    min_returns = v.integer_at_least("min_returns", min_returns, 1)
    neighbours = v.integer_at_least("neighbours", neighbours, m + q + 2)
    iterations = v.integer_at_least("iterations", iterations, 1)
    law = v.choice("law", law, ("ogy", "lqr"))
    z, lags, now, nxt, episode = data.rows(m, q)
    if z.shape[0] < neighbours:
        raise ValueError(f"`neighbours` must be at most the learning phase's {z.shape[0]} "
                         f"rows, got {neighbours!r}.")
    found = None
    best_seen = []
    for p in periods:
        p = v.integer_at_least("periods", p, 1)
        r = _close_returns(z, episode, p)
        if r.size and np.isfinite(r).any():
            k = int(np.argmin(r))
            count = int(np.sum(r <= tolerance))
            best_seen.append((p, round(float(r[k]), 4), count))
            if count >= min_returns:
                found = (p, k, float(r[k]))
                break
    if found is None:
        raise ValueError(f"`tolerance` {tolerance:g} admits fewer than {min_returns} close "
                         f"returns for each of periods {tuple(periods)} in the learning phase "
                         f"((p, smallest return, count): {best_seen}).")
    p, k, ret = found
    ns = m + q - 1
    orbit = np.zeros((p, ns))
    orbit[:, :m] = z[k : k + p]
    for _ in range(iterations):
        jac = np.zeros((p, ns, ns))
        bvec = np.zeros((p, ns))
        offs = np.zeros((p, ns))
        fit_r = 0.0
        for i in range(p):
            dist = np.linalg.norm(z - orbit[i][None, :m], axis=1)
            idx = np.argsort(dist)[:neighbours]
            fit_r = max(fit_r, float(dist[idx].max()))
            cols = np.column_stack([np.ones(idx.size), z[idx] - orbit[i, :m], now[idx], lags[idx]])
            coef, *_ = np.linalg.lstsq(cols, nxt[idx], rcond=None)
            c, alpha, beta0, betas = coef[0], coef[1 : 1 + m], coef[1 + m], coef[2 + m :]
            # x13_{k+1} = c + α·(ξ − ξ*_i) + β0 u_k + Σ β_j u_{k−j}
            jac[i, 0, :m] = alpha
            jac[i, 0, m:] = betas
            jac[i, 1:m, : m - 1] = np.eye(m - 1)  # the older samples shift by one
            if q > 1:
                jac[i, m + 1 :, m : ns - 1] = np.eye(q - 2)  # the older actions shift
            bvec[i, 0] = beta0
            if q > 1:
                bvec[i, m] = 1.0  # u_k becomes the next step's u_{k−1}
            offs[i, 0] = c - alpha @ orbit[i, :m]
        # The periodic orbit of the fitted affine maps z' = J_i z + off_i (u = 0).
        mono, shift = np.eye(ns), np.zeros(ns)
        for i in range(p):
            mono, shift = jac[i] @ mono, jac[i] @ shift + offs[i]
        try:
            z0 = np.linalg.solve(np.eye(ns) - mono, shift)
        except np.linalg.LinAlgError:
            raise ValueError(f"`embedding` {m} gives a singular orbit equation for the "
                             f"period-{p} close return.") from None
        new = [z0]
        for i in range(p - 1):
            new.append(jac[i] @ new[-1] + offs[i])
        orbit = np.array(new)
        orbit[:, m:] = 0.0
    mult = float(np.max(np.abs(np.linalg.eigvals(mono))))
    if not mult > 1.0:
        raise ValueError(f"`periods` {tuple(periods)}: the identified period-{p} orbit is not "
                         f"unstable (largest multiplier {mult:.3g}); nothing for OGY to hold.")
    shim = _Orbit(period=p, points=orbit, jacobians=jac, omega=math.nan)
    gains = _ogy_gains(shim, bvec) if law == "ogy" else _lqr_gains(shim, bvec, weight)
    return DelayOGYDesign(period=p, embedding=m, action_lags=q, points=orbit, jacobians=jac,
                          b=bvec, gains=gains, multiplier=mult, close_return=ret,
                          fit_radius=fit_r, n_data=int(z.shape[0]))


@dataclasses.dataclass(frozen=True)
class _Orbit:
    """The fields of ``upo.PeriodicOrbit`` that the project's gain designs read."""

    period: int
    points: np.ndarray
    jacobians: np.ndarray
    omega: float


class OGYDelay(Controller):
    """Data-driven OGY on delay coordinates of the observed x13.

    Reads: the observation only (``reads = "observation"``); identified on the train split.

    See the module docstring for the method. The design is made once per (train
    configuration, options) and cached for the process. Besides the observation's K x13
    samples and last applied action it keeps its own record of the last applied actions
    of the episode (from the observations), for the ``action_lags`` regressors.

    Args:
        info: The env.
        env: The env it acts on (made with ``gymnasium.make``); its train split
            (``agents.controllers.tuning.train_env_of``) runs the learning phase. Or give
            ``train_env_id`` (and ``train_env_kwargs``) directly.
        train_env_id: The env id of the learning phase.
        train_env_kwargs: Its keywords.
        episodes: Learning-phase episodes (default 100).
        dither: Learning-phase action amplitude, in action units (default 0.5).
        seed: First learning-phase seed (default ``agents.controllers.tuning.TUNE_SEED``).
        embedding: m, the x13 delays (≤ the env's history; default 4).
        action_lags: q, the actions u_k .. u_{k−q+1} in the regression (default 2:
            Dressler and Nitsche's current and previous parameter).
        periods: Periods tried, lowest first.
        tolerance: Close-return distance of the orbit search (default 0.02, x13 units).
        min_returns: Close returns within ``tolerance`` a period needs (default 20).
        neighbours: Rows per phase in the local fits (default 300).
        radius: ‖ξ − ξ*_i‖ inside which it acts (default 0.1, x13 units).
        law: "lqr" (default: periodic LQR on the identified augmented map, i.e. pole
            placement on every identified direction) or "ogy" (the stable-manifold kick);
            both saturated at the band.
        weight: Law "lqr": the action weight.
        design: A :class:`DelayOGYDesign` made before (e.g. the one a residual agent was
            trained on top of, ``agents.hybrid.residual``): used as it is, without the
            learning phase; None (default) identifies it.
    """

    name = "ogy-delay"
    reads = "observation"

    def __init__(self, info: EnvInfo, *, env=None, train_env_id: str | None = None,
                 train_env_kwargs=None, episodes: int = 100, dither: float = 0.5,
                 seed: int = TUNE_SEED, embedding: int = 4, action_lags: int = 4,
                 periods=PERIODS, tolerance: float = 0.02, min_returns: int = 20,
                 neighbours: int = 300,
                 radius: float = 0.1, law: str = "lqr", weight: float = 1.0,
                 design: DelayOGYDesign | None = None):
        super().__init__(info)
        if info.periods_per_step != 1:
            raise ValueError(f"`periods_per_step` must be 1 for agent 'ogy-delay' (one kick per "
                             f"mesh period), got {info.periods_per_step}.")
        self.train_env_id, self.train_env_kwargs = resolve_train_split(
            "ogy-delay", env, train_env_id, train_env_kwargs)
        self.seed, self.episodes = check_tuning_seeds(seed, episodes)
        self.dither = v.in_range("dither", dither, 0.0, 1.0)
        if self.dither == 0.0:
            raise ValueError("`dither` must be > 0 (the action sensitivity is fitted from "
                             "it), got 0.")
        self.embedding = v.integer_at_least("embedding", embedding, 1)
        if self.embedding > info.history:
            raise ValueError(f"`embedding` must be at most the env's history {info.history}, "
                             f"got {embedding!r}.")
        self.action_lags = v.integer_at_least("action_lags", action_lags, 1)
        self.periods = tuple(v.integer_at_least("periods", p, 1) for p in periods)
        self.tolerance = v.positive("tolerance", tolerance)
        self.min_returns = v.integer_at_least("min_returns", min_returns, 1)
        self.neighbours = v.integer_at_least("neighbours", neighbours,
                                             self.embedding + self.action_lags + 2)
        self.radius = v.positive("radius", radius)
        self.law = v.choice("law", law, ("ogy", "lqr"))
        self.weight = v.positive("weight", weight)
        self.kind, self.index = _channel(info)
        self.no_orbit: str | None = None
        if design is not None and not isinstance(design, DelayOGYDesign):
            raise ValueError(f"`design` must be a DelayOGYDesign or None, got "
                             f"{type(design).__name__}.")
        self.design = design if design is not None else self._design()
        self.reset()

    def _design(self) -> DelayOGYDesign | None:
        cfg = config_key(self.train_env_id, self.train_env_kwargs)
        dkey = (cfg, self.episodes, self.dither, self.seed)
        key = (dkey, self.embedding, self.action_lags, self.periods, self.tolerance,
               self.min_returns, self.neighbours, self.law, self.weight)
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
            design = identify(_DATA_CACHE[dkey], embedding=self.embedding,
                              action_lags=self.action_lags, periods=self.periods,
                              tolerance=self.tolerance, min_returns=self.min_returns,
                              neighbours=self.neighbours,
                              law=self.law, weight=self.weight)
        except ValueError as exc:
            self.no_orbit = str(exc)  # e.g. a periodic plant: no orbit to hold, no control
            return None
        _DESIGN_CACHE[key] = design
        return design

    def reset(self, seed: int | None = None) -> None:
        """Start a new episode: forget the recorded actions, zero the counters."""
        self.memory: list[np.ndarray] = []  # applied u of earlier steps, newest first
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
        n = obs.shape[0]
        ia = _last_action_index(self.info, self.index)
        u_last = np.asarray(_u_of_action(self.kind, obs[:, ia]), dtype=np.float64)
        if not self.memory or self.memory[0].shape[0] != n:
            # Before the first step the warm-up ran uncontrolled: u = 0 (no detuning).
            self.memory = [np.zeros(n)] * max(self.action_lags - 1, 1)
        self.memory = [u_last, *self.memory][: max(self.action_lags - 1, 1)]
        xi = self.info.x13(obs)[:, ::-1][:, : self.embedding]
        out = np.empty((n, self.info.action_dim))
        for j in range(n):
            a = self.info.neutral_action().astype(np.float64)
            self.steps += 1
            self.active = False
            if self.design is not None:
                z = np.concatenate([xi[j], [m[j] for m in self.memory][: self.action_lags - 1]])
                _, dist, kick = self.design.kick(z)
                if dist <= self.radius and np.isfinite(kick):
                    lo = 0.0 if self.kind == "damping" else -1.0  # the damper only adds
                    u = min(max(kick, lo), 1.0)
                    self.active = u != 0.0
                    a[self.index] = _action_of_u(self.kind, u)
            self.active_steps += int(self.active)
            out[j] = a
        return out

    def describe(self) -> dict[str, Any]:
        """Settings for the results page (and the identified orbit)."""
        out = {"name": self.name, "reads": self.reads, "train_env": self.train_env_id,
               "episodes": self.episodes, "dither": self.dither, "seed": self.seed,
               "embedding": self.embedding, "action_lags": self.action_lags,
               "radius": self.radius, "law": self.law, "tolerance": self.tolerance,
               "min_returns": self.min_returns, "neighbours": self.neighbours}
        if self.design is None:
            out["no_orbit"] = self.no_orbit
        else:
            out.update(period=self.design.period, multiplier=self.design.multiplier,
                       close_return=self.design.close_return)
        return out
