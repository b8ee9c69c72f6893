"""The state of a batch of gear episodes and the Python side of the step core.

:class:`EnvState` (everything that fixes the future of a batch, row i = env i),
:class:`Core` (config, mesh tables, scratch arrays and the state; reset, step and the
stream refills around the njit core of :mod:`gear_env.envs.step`), the
:class:`CoreAccess` mixin of both envs, and `reobserve`/`sense`/`omega0_obs`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from gear_env import _validate as v
from gear_env import dynamics as dyn
from gear_env.envs import rewards as rw
from gear_env.envs import step as sc
from gear_env.envs.config import (
    MAX_DAMPING_MAX,
    MAX_DETUNING_MAX,
    MAX_PERIOD,
    NOISE_BLOCK,
    OBS_CENTER,
    OBS_SCALE,
    OMEGA_REF,
    POINT_BOUND,
    EnvConfig,
)
from gear_env.envs.episodes import (
    plant_observation,
    plant_params,
    refill_stream,
    sample_episode,
    sample_plant,
)
from gear_env.params import ModelParams


@dataclass
class BatchStateFields:
    """The fields every env batch state opens with, in this order (see :class:`EnvState`).

    The single pair's :class:`EnvState` and the two-stage train's ``TwoStageState``
    (``gear_env.envs.twostage_state``) both start with these and add their own.
    """

    x: np.ndarray
    win: np.ndarray
    obs: np.ndarray
    a: np.ndarray
    z: np.ndarray
    zlen: np.ndarray
    zpos: np.ndarray
    rng: list
    sd: np.ndarray
    variance: np.ndarray
    omega0: np.ndarray
    omega0_n: np.ndarray
    episode_omega0: np.ndarray
    t: np.ndarray


def copy_generator(g: np.random.Generator | None) -> np.random.Generator | None:
    """An independent generator in ``g``'s state: the stream of ``copy.deepcopy(g)``, faster.

    The bit generator of the same class gets ``g``'s state and a copy of its seed
    sequence, so spawning from either later gives the same children (numpy 1.25's
    ``copy.deepcopy`` draws a new seed sequence instead). ``copy.deepcopy`` pickles each
    generator: 2.8x this copy's time (``benchmarks/bench_judge.py``).
    """
    if g is None:
        return None
    bg = g.bit_generator
    ss = bg.seed_seq
    if isinstance(ss, np.random.SeedSequence):
        ss = np.random.SeedSequence(ss.entropy, spawn_key=ss.spawn_key, pool_size=ss.pool_size,
                                    n_children_spawned=ss.n_children_spawned)
    new = type(bg)(ss)
    new.state = bg.state
    return np.random.Generator(new)


@dataclass
class EnvState(BatchStateFields):
    """Everything that fixes the future of a batch of ``n`` gear episodes (row i = env i).

    The single env holds a batch of one. ``env.unwrapped.get_state()`` returns a deep
    copy and ``set_state(s)`` installs one (copied again), so a state is a value: two
    envs set to the same state have bit-identical futures under the same actions.

    Attributes:
        x: (n, 14) the model states (MODEL.md order, 0-based).
        win: (n, L, 2) raw (x13, x14) of the last L = max(history, dispersion_window)
            Poincaré points, oldest first (the observation and the dispersion window).
        obs: (n, obs_dim) float32 the current observation.
        a: (n, n_act) the last clipped action.
        z: (n, Z) the Δω stream read ahead (normals N(0, variance)); ``zlen`` (n,) of
            them are valid and ``zpos`` (n,) is the next to use.
        rng: The n generators the stream continues from (and episode sampling).
        sd: (n,) √variance. ``variance``: (n,) Var(Δω) of the episode.
        omega0: (n,) ω0 in force; ``omega0_n`` its observed value;
            ``episode_omega0`` (n,) the sampled ω0 (run-up: the ramp's start).
        t: (n,) int64 steps since reset.
        coef: (n, NC) the packed model coefficients of each episode
            (``ModelParams.pack()``; ``coef[:, C_DXI]`` is the last Δξ). Per-episode
            model parameters are written here.
        tab_index: (n,) int64 row of the env's mesh tables (``env.tables``, one per
            stiffness mode the env may sample) that episode i uses.
        y: (n, 14) the privileged twin of reward="lyapunov" (x + d0 e after reset).
        kpi: (n, N_KPI) the physical-KPI sums of the episode's controlled periods
            (filled only while ``env.record_kpis`` is on; see `_kpi_periods`).
        d, period, diverged, effort, dxi, rate: (n,) results of the last step.
        omegas, delta: (n, P) Ω_k and Δω_k of the last step's periods (noise="iid-step":
            each period's effective Ω = 2π / its duration).
        started: (n,) bool, whether each env has been reset.
        prev: (n,) the last Δω of noise="ou" (NaN before the first: stationary start).
        omegas_step: (n, P, M) Ω of every RK4 step of the last step's periods under
            noise="iid-step" (M = N); M = 0 for the other models.
        plant: (n, 4) the episode's plant draws (μ, xi_scale, f_at, stiffness row);
            the defaults' values when ``plant=`` is not used.
        srng: The n generators of the sensor noise of ``observe="x13"`` (seeded from
            ``np_random`` at reset, a stream apart from Δω's; None otherwise).
        snoise: (n, K) the sensor noise of the K x13 readings in the observation
            (reward="return" compares the step's new readings with these).
    """

    coef: np.ndarray
    tab_index: np.ndarray
    y: np.ndarray
    kpi: np.ndarray
    d: np.ndarray
    period: np.ndarray
    diverged: np.ndarray
    effort: np.ndarray
    dxi: np.ndarray
    rate: np.ndarray
    omegas: np.ndarray
    delta: np.ndarray
    started: np.ndarray
    prev: np.ndarray
    omegas_step: np.ndarray
    plant: np.ndarray
    srng: list
    snoise: np.ndarray

    @classmethod
    def empty(cls, cfg: EnvConfig, n: int, coef: np.ndarray) -> EnvState:
        """A batch of ``n`` envs before their first reset."""
        p = cfg.periods_per_step
        return cls(
            x=np.zeros((n, dyn.N_STATE)), win=np.zeros((n, cfg.buffer_len, 2)),
            obs=np.zeros((n, cfg.obs_dim), dtype=np.float32),
            a=np.tile(cfg.neutral_action(), (n, 1)), z=np.zeros((n, 2 * NOISE_BLOCK)),
            zlen=np.zeros(n, dtype=np.int64), zpos=np.zeros(n, dtype=np.int64),
            rng=[None] * n, sd=np.zeros(n), variance=np.zeros(n), omega0=np.ones(n),
            omega0_n=np.zeros(n), episode_omega0=np.ones(n), t=np.zeros(n, dtype=np.int64),
            coef=np.ascontiguousarray(np.tile(coef, (n, 1))),
            tab_index=np.zeros(n, dtype=np.int64), y=np.zeros((n, dyn.N_STATE)),
            kpi=np.zeros((n, sc.N_KPI)), d=np.zeros(n), period=np.zeros(n, dtype=np.int64),
            diverged=np.zeros(n, dtype=np.bool_), effort=np.zeros(n), dxi=np.zeros(n),
            rate=np.zeros(n), omegas=np.ones((n, p)), delta=np.zeros((n, p)),
            started=np.zeros(n, dtype=np.bool_), prev=np.full(n, np.nan),
            omegas_step=np.ones((n, p, cfg.noise_args[3])), plant=np.zeros((n, 4)),
            srng=[None] * n, snoise=np.zeros((n, cfg.history)),
        )

    @property
    def num_envs(self) -> int:
        """The batch size n."""
        return self.x.shape[0]

    def copy(self) -> EnvState:
        """A deep copy (arrays and generators), sharing nothing with ``self``."""
        out = {}
        for f in dataclasses.fields(self):
            val = getattr(self, f.name)
            out[f.name] = ([copy_generator(g) for g in val] if f.name in ("rng", "srng")
                           else val.copy())
        return EnvState(**out)

    def check_like(self, other: EnvState) -> None:
        """Raise ``ValueError`` unless ``other`` has this state's layout."""
        for f in dataclasses.fields(self):
            mine, theirs = getattr(self, f.name), getattr(other, f.name, None)
            if f.name in ("rng", "srng"):
                ok = isinstance(theirs, list) and len(theirs) == len(mine)
            elif f.name == "z":
                ok = (isinstance(theirs, np.ndarray) and theirs.ndim == 2
                      and theirs.shape[0] == mine.shape[0] and theirs.dtype == mine.dtype)
            else:
                ok = (isinstance(theirs, np.ndarray) and theirs.shape == mine.shape
                      and theirs.dtype == mine.dtype)
            if not ok:
                raise ValueError(
                    f"`state` must be an EnvState of this env's layout; its field "
                    f"{f.name!r} does not match."
                )


#: The config fields a running env may change (CoreAccess's setters) and their name in
#: the step core's StepConfig.
_STEP_FIELDS = {"max_detuning": "max_det", "max_damping": "max_damp",
                "effort_weight": "effort_weight"}


class CoreAccess:
    """What the single and the vector env expose of their :class:`Core` (``self._core``)."""

    _core: Core
    config: EnvConfig

    @property
    def tables(self) -> np.ndarray:
        """The mesh tables the episodes may use, (n_tables, 2N+1, 4); see EnvState."""
        return self._core.tables

    @property
    def record_kpis(self) -> bool:
        """Whether steps accumulate the physical KPIs (`kpis`); off by default (speed)."""
        return self._core.record_kpis

    @record_kpis.setter
    def record_kpis(self, on: bool) -> None:
        self._core.record_kpis = bool(on)

    @property
    def last_effort(self) -> np.ndarray:
        """(n,) the effort of each sub-env's last step: the reward's effort term, unweighted.

        The mean squared applied action; 0 after a reset.
        """
        return self._core.state.effort.copy()

    def set_authority(self, *, max_detuning: float | None = None,
                      max_damping: float | None = None) -> None:
        """Change the actuator's band from the next step on: the authority of the action.

        The action keeps its meaning relative to the band, a ∈ [-1, 1] of the current one
        (ω = ω0 (1 + max_detuning · a), Δξ = max_damping · (a + 1) / 2): a step after
        ``set_authority(max_detuning=b)`` is bit for bit a step of an env built with
        ``max_detuning=b`` from the same state. Nothing else changes: the episodes, their
        resets and the observation are the env's own. An authority curriculum
        (``agents.learning.authority``) narrows the band while an agent trains.

        Args:
            max_detuning: The relative frequency band, in [0, 0.9] (None: unchanged).
            max_damping: The largest added damping ratio Δξ, in [0, 20] (None: unchanged).
        """
        changes = {}
        if max_detuning is not None:
            changes["max_detuning"] = v.in_range("max_detuning", max_detuning, 0.0,
                                                 MAX_DETUNING_MAX)
        if max_damping is not None:
            changes["max_damping"] = v.in_range("max_damping", max_damping, 0.0, MAX_DAMPING_MAX)
        self._retune(**changes)

    def set_effort_weight(self, weight: float) -> None:
        """Change the reward's effort weight from the next step on.

        The reward is the env's own, ``r = -D - effort_weight · effort`` (``D`` the
        dispersion, or the return residual with ``reward="return"``): a step after
        ``set_effort_weight(w)`` is bit for bit a step of an env built with
        ``effort_weight=w`` from the same state. Nothing else changes. An effort ramp
        (``agents.learning.effort``) raises it while an agent trains.

        Args:
            weight: The weight, a finite number >= 0.
        """
        self._retune(effort_weight=v.nonnegative("effort_weight", weight))

    def _retune(self, **changes: float) -> None:
        """Replace validated config fields in the config and the step core's copy together.

        Controllers read the first (EnvInfo), the step the second, so they stay one.
        """
        if not changes:
            return
        core = self._core
        core.cfg = self.config = dataclasses.replace(core.cfg, **changes)
        core.step_cfg = core.step_cfg._replace(**{_STEP_FIELDS[k]: x for k, x in changes.items()})

    def get_state(self) -> EnvState:
        """A deep copy of everything that fixes the future of the env's episodes.

        The single env's state is a batch of one, the vector env's the whole batch.
        """
        return self._core.state.copy()

    def peek_state(self) -> EnvState:
        """The live state itself, not a copy (``get_state`` copies; ``set_state`` copies in).

        For a caller that reads it before the env's next step, or edits its ``x``, ``win``
        or ``a`` in place and then calls :func:`reobserve` on it: the same as
        ``get_state``, the edit and ``set_state``, without the two copies. The closed-loop
        judge (``agents.evaluation.judge``) reads the main env and renormalises its twin so.
        """
        return self._core.state


class BatchCore:
    """What both step cores (the pair's :class:`Core`, the train's ``TwoStageCore``) share.

    A subclass sets ``cfg`` (its config, whose ``noise_args`` give the Δω stream's
    mode and block), ``state`` (its batch state) and ``_entries`` (the compiled entry
    point of each step function, filled at the first call).
    """

    _entries: dict

    def __getstate__(self) -> dict:
        """Copy and pickle everything but the compiled entry points (looked up again)."""
        d = self.__dict__.copy()
        d["_entries"] = {}
        return d

    def refill(self, i: int) -> None:
        """Append a block of normals to env i's Δω stream (compacting its row)."""
        mode, _, _, n_sub = self.cfg.noise_args
        refill_stream(self.state, i, mode, n_sub)


class Core(BatchCore):
    """The Python side of the step core over one :class:`EnvState` batch.

    Holds what does not change during an episode (the config, the mesh tables and the
    step's scratch arrays) and the state; the single and the vector env both keep one
    and do nothing else but validation and ``info``.
    """

    def __init__(self, cfg: EnvConfig, n: int, params: ModelParams, *, reward: str,
                 lyapunov_weight: float, limit: int, parallel: bool):
        self.cfg = cfg
        self.params = params
        # One table per stiffness mode an episode may use (cfg.stiffness_modes).
        self.tables = np.ascontiguousarray(np.stack([
            dyn.mesh_tables(dataclasses.replace(params, stiffness=m), cfg.steps_per_period)
            for m in cfg.stiffness_modes]))
        self.coef = params.pack()
        self.state = EnvState.empty(cfg, n, self.coef)
        self.reward_mode = rw.REWARDS.index(reward)
        if reward == "return" and cfg.periods_per_step > cfg.history:
            # Its points must be ones the agent saw: those of its last two observations.
            raise ValueError(
                f"`reward='return'` needs periods_per_step <= history (it compares only "
                f"observed Poincaré points), got periods_per_step={cfg.periods_per_step} "
                f"and history={cfg.history}."
            )
        self.lyapunov_weight = float(lyapunov_weight)
        self.limit = int(limit)
        self.parallel = bool(parallel)
        # The parallel core's kernel: the SIMD blocks (True), or the scalar kernel per env
        # (False: the pre-SIMD step, kept for benchmarks/bench_env.py). Same bits.
        self.simd = True
        self.record_kpis = False
        p = cfg.periods_per_step
        self.a_in = np.empty((n, cfg.n_act))
        self.pts = np.empty((n, p, dyn.N_STATE))
        self.ypts = np.empty((n, p, dyn.N_STATE)) if self.reward_mode == 1 else self.pts
        self.ratios = np.zeros((n, MAX_PERIOD))  # a row per env: threads share none
        self.status = np.zeros(n, dtype=np.int64)
        # observe="x13": `_post` writes the full observation here; `sense` builds obs.
        self.sensed = cfg.observe == "x13"
        self.full_obs = (np.zeros((n, cfg.full_obs_dim), dtype=np.float32) if self.sensed
                         else None)
        # The sensor noise of a step's new x13 readings, drawn before the core runs (its
        # reward="return" reads them) and shifted into EnvState.snoise after it.
        self.snew = np.zeros((n, min(p, cfg.history) if self.sensed else 0))
        mode, rho, q_ou, _ = cfg.noise_args
        self.step_cfg = sc.StepConfig(
            mode=cfg.mode, max_det=cfg.max_detuning, max_damp=cfg.max_damping,
            noise_mode=mode, rho=rho, q_ou=q_ou, tabs=self.tables,
            n_steps=cfg.steps_per_period, k_hist=cfg.history, n_win=cfg.dispersion_window,
            sensed=self.sensed, effort_weight=cfg.effort_weight, reward_mode=self.reward_mode,
            lyap_weight=self.lyapunov_weight, limit=self.limit,
        )
        self.work = sc.StepWork(a_in=self.a_in, pts=self.pts, ypts=self.ypts,
                                ratios=self.ratios, snew=self.snew)
        # The compiled entry point of each step function for this core's argument types
        # (`sc.entry_point`: fixed for a core's life), filled at the first call.
        self._entries: dict = {}

    # ------------------------------------------------------------------ the stream
    def draw(self, i: int, a_in: np.ndarray, delta: np.ndarray, omegas: np.ndarray,
             om_steps: np.ndarray | None = None) -> None:
        """`_pre` for env i (refilling its stream as needed); raises on a bad action."""
        s = self.state
        om_steps = s.omegas_step[i] if om_steps is None else om_steps
        while True:
            status, pos, effort, _, dxi, prev = sc._pre(
                self.step_cfg, a_in, s.a[i], s.omega0[i], s.sd[i], s.z[i, : s.zlen[i]],
                int(s.zpos[i]), s.prev[i], delta, omegas, om_steps, s.coef[i],
            )
            if status == 0:
                s.zpos[i] = pos
                s.prev[i] = prev
                s.effort[i] = effort
                s.dxi[i] = dxi
                return
            if status == 1:
                raise ValueError(f"`action` must be finite, got {np.asarray(a_in).tolist()!r}.")
            self.refill(i)

    # ------------------------------------------------------------------ reset
    def reset(self, idx: np.ndarray, rngs: list, per_env: list[dict]):
        """Sample, warm up and observe the envs ``idx`` (with their generators ``rngs``).

        Returns:
            ``(pts, omegas, delta)`` of the warm-up, (m, w, 14), (m, w), (m, w).
        """
        s, cfg = self.state, self.cfg
        w = cfg.warmup_periods
        m = idx.shape[0]
        omegas = np.empty((m, w))
        delta = np.empty((m, w))
        om_steps = np.empty((m, w, cfg.noise_args[3]))
        for j, i in enumerate(idx):
            rng = rngs[j]
            s.rng[i] = rng
            omega0, variance = sample_episode(cfg, rng, self.params, per_env[j])
            # Then the plant, then the sensor's seed, then the Δω stream (refill).
            if cfg.plant:
                params, draws = sample_plant(cfg, rng, self.params)
            else:
                params, draws = self.params, (self.params.mu, 1.0, self.params.f_at, 0)
            s.plant[i] = draws
            row = draws[3]
            if self.sensed:
                s.srng[i] = np.random.default_rng(int(rng.integers(2**63)))
            s.episode_omega0[i] = omega0
            s.variance[i] = variance
            s.sd[i] = float(np.sqrt(variance))
            s.t[i] = 0
            s.omega0[i] = cfg.omega0_at(0, omega0)
            s.omega0_n[i] = omega0_obs(s.omega0[i])
            s.zlen[i] = 0
            s.zpos[i] = 0
            s.prev[i] = np.nan
            if s.sd[i] > 0.0:
                self.refill(i)
            s.coef[i] = params.pack() if cfg.plant else self.coef
            s.tab_index[i] = row
            s.x[i] = 0.0
            s.win[i] = 0.0
            s.kpi[i] = 0.0
            s.rate[i] = 0.0
            s.a[i] = cfg.neutral_action()
            self.draw(i, s.a[i].copy(), delta[j], omegas[j], om_steps[j])
            s.effort[i] = 0.0
            s.dxi[i] = 0.0
            s.started[i] = True
        xs = np.zeros((m, dyn.N_STATE))
        pts = np.empty((m, w, dyn.N_STATE))
        coefs = np.ascontiguousarray(s.coef[idx])
        sc.warmup_batch(xs, omegas, coefs, self.tables, np.ascontiguousarray(s.tab_index[idx]),
                     cfg.steps_per_period, pts, om_steps)
        s.x[idx] = xs
        s.y[idx] = xs + rw.LYAP_D0 * rw.LYAP_DIR
        p = cfg.periods_per_step
        for j, i in enumerate(idx):
            d, period, diverged = sc._post(
                pts[j], s.win[i], self._obs_row(i), s.a[i], s.omega0_n[i], cfg.history,
                cfg.dispersion_window, self.ratios[i],
            )
            s.d[i], s.period[i], s.diverged[i] = d, period, diverged
            # warmup_periods >= periods_per_step: the last step's worth of periods
            s.omegas[i] = omegas[j, w - p :]
            s.delta[i] = delta[j, w - p :]
            s.omegas_step[i] = om_steps[j, w - p :]
            if self.sensed:
                s.snoise[i] = s.srng[i].normal(0.0, cfg.sensor_noise, cfg.history)
                sense(cfg, s, i)
            if cfg.observe_plant:  # the tail of the row, which no step writes
                s.obs[i, cfg.obs_dim - cfg.plant_obs_dim :] = plant_observation(cfg, s.plant[i])
        return pts, omegas, delta

    def _obs_row(self, i: int) -> np.ndarray:
        """Where `_post` writes env i's full observation."""
        return self.full_obs[i] if self.sensed else self.state.obs[i]

    # ------------------------------------------------------------------ step
    def run(self, run: np.ndarray, do_pre: bool, rewards, terminated,
            truncated) -> tuple[int, int]:
        """Call the step core (serial or parallel) on the envs ``run``: (n_refill, n_bad)."""
        s = self.state
        if self.parallel:
            fn = sc.step_parallel if self.simd else sc.step_parallel_scalar
        else:
            fn = sc.step_serial
        st = sc.StepState(s.x, s.y, s.a, s.win, self.full_obs if self.sensed else s.obs,
                          s.omega0, s.omega0_n, s.t, s.coef, s.tab_index, s.kpi, s.snoise)
        noise = sc.NoiseStream(s.z, s.zlen, s.zpos, s.sd, s.prev)
        out = sc.StepOut(rewards, terminated, truncated, s.d, s.period, s.diverged, s.rate,
                         s.effort, s.dxi, s.omegas, s.delta, s.omegas_step, self.status)
        args = (run, do_pre, self.record_kpis, self.step_cfg, st, noise, out, self.work)
        entry = self._entries.get(fn)
        if entry is None:
            entry = self._entries[fn] = sc.entry_point(fn, args)
        return entry(*args)

    def step(self, active: np.ndarray, rewards, terminated, truncated) -> None:
        """Step the envs ``active`` with the actions in ``self.a_in``.

        Raises:
            ValueError: If an active env's action is not finite; then no env changed
                (the core checks every action before it draws or advances anything).
        """
        s, cfg = self.state, self.cfg
        if cfg.rate_limit is not None:
            # The applied action moves at most rate_limit towards the (clipped) command;
            # NaN stays NaN and is refused below.
            r = cfg.rate_limit
            cmd = np.clip(self.a_in[active], -1.0, 1.0)
            self.a_in[active] = np.clip(cmd, s.a[active] - r, s.a[active] + r)
        if cfg.scenario in ("run-up", "profile"):
            saved = (s.omega0.copy(), s.omega0_n.copy())
            for i in np.flatnonzero(active):
                s.omega0[i] = cfg.omega0_at(int(s.t[i]) + 1, s.episode_omega0[i])
                s.omega0_n[i] = omega0_obs(s.omega0[i])
        m = min(cfg.periods_per_step, cfg.history)
        if self.sensed and np.isfinite(self.a_in[active]).all():
            # The new readings' noise first (its own generator, so the same draws as
            # after the step); a refused action draws none.
            for i in np.flatnonzero(active):
                self.snew[i] = s.srng[i].normal(0.0, cfg.sensor_noise, m)
        if self.parallel and not np.isfinite(self.a_in[active]).all():
            bad = np.flatnonzero(~np.isfinite(self.a_in).all(axis=1) & active)
            n_refill, n_bad = 0, bad.size
        else:
            n_refill, n_bad = self.run(active, True, rewards, terminated, truncated)
        if n_bad:
            if cfg.scenario in ("run-up", "profile"):
                s.omega0[:], s.omega0_n[:] = saved
            raise ValueError(f"`action` must be finite, got {self.a_in[active].tolist()!r}.")
        if n_refill:
            # Rare (a noise block lasts NOISE_BLOCK draws): refill these streams in
            # Python, draw, and advance just these envs.
            refill = active & (self.status == 2)
            for i in np.flatnonzero(refill):
                self.refill(i)
                self.draw(i, self.a_in[i], s.delta[i], s.omegas[i], s.omegas_step[i])
            self.run(refill, False, rewards, terminated, truncated)
        if self.sensed:
            for i in np.flatnonzero(active):
                s.snoise[i, : cfg.history - m] = s.snoise[i, m:].copy()
                s.snoise[i, cfg.history - m :] = self.snew[i]
                sense(cfg, s, i)

    def episode_params(self, i: int = 0) -> ModelParams:
        """The model of env i's episode: ``plant=``'s draws on the env's model."""
        if not self.cfg.plant:
            return self.params
        mu, scale, f_at, row = self.state.plant[i]
        return plant_params(self.params, float(mu), float(scale), float(f_at),
                            self.cfg.stiffness_modes[int(row)])

    def install(self, state: EnvState) -> None:
        """Continue from ``state`` (copied in), the ``set_state`` of both envs.

        Raises:
            ValueError: If ``state`` is not an EnvState of this core's layout.
        """
        if not isinstance(state, EnvState):
            raise ValueError(f"`state` must be an EnvState, got {type(state).__name__}.")
        self.state.check_like(state)
        self.state = state.copy()

    def kpis(self, i: int = 0) -> dict[str, float]:
        """The physical KPIs of env i's controlled periods so far (NaN before any).

        ``dte_rms``: RMS of x13 about its mean (the dynamic transmission error);
        ``contact_loss``: fraction of τ with |x13| <= b (teeth apart);
        ``backside_impacts``: fraction of τ with x13 < -b; ``peak_mesh_force``: max |F|.
        All time averages weight the RK4 step-end samples by the step h.
        """
        k = self.state.kpi[i]
        big_t = k[sc.KPI_T]
        if not big_t > 0.0:
            return {"dte_rms": math.nan, "contact_loss": math.nan,
                    "backside_impacts": math.nan, "peak_mesh_force": math.nan}
        mean = k[sc.KPI_S1] / big_t
        var = max(k[sc.KPI_S2] / big_t - mean * mean, 0.0)
        return {"dte_rms": math.sqrt(var), "contact_loss": k[sc.KPI_LOSS] / big_t,
                "backside_impacts": k[sc.KPI_BACK] / big_t, "peak_mesh_force": float(k[sc.KPI_PEAK])}


def reobserve(cfg: EnvConfig, state: EnvState) -> None:
    """Recompute every env's observation, D and period from its window (in place).

    For a state whose window or last action was edited (e.g. a renormalised twin in a
    closed-loop Lyapunov exponent, `agents.evaluate`): `_post` with no new points.
    """
    none = np.empty((0, dyn.N_STATE))
    ratios = np.zeros(MAX_PERIOD)
    full = np.zeros(cfg.full_obs_dim, dtype=np.float32)
    for i in range(state.num_envs):
        d, period, _ = sc._post(
            none, state.win[i], full if cfg.observe == "x13" else state.obs[i], state.a[i],
            state.omega0_n[i], cfg.history, cfg.dispersion_window, ratios,
        )
        state.d[i], state.period[i] = d, period
        if cfg.observe == "x13":
            sense(cfg, state, i)


def sense(cfg: EnvConfig, state: EnvState, i: int) -> None:
    """The observation of ``observe="x13"`` of env i, from its window and sensor noise.

    ``obs = [(x13_k + ε_k - c13) / s13 for the last K points (clipped to ±POINT_BOUND),
    the applied action, ω0 as observed]``, with ε_k ~ N(0, sensor_noise²) in
    half-backlash units (``state.snoise``).
    """
    k = cfg.history
    x13 = state.win[i, -k:, 0] + state.snoise[i]
    z = (x13 - OBS_CENTER[0]) / OBS_SCALE[0]
    z = np.where(np.isnan(z), POINT_BOUND, z)  # as rewards.clip_finite
    obs = state.obs[i]
    obs[:k] = np.clip(z, -POINT_BOUND, POINT_BOUND)
    obs[k : k + cfg.n_act] = state.a[i]
    obs[k + cfg.n_act] = state.omega0_n[i]


def omega0_obs(omega0: float) -> float:
    """ω0 as observed: (ω0 - OMEGA_REF) / OMEGA_REF clipped to [-1, 1]."""
    x = (omega0 - OMEGA_REF) / OMEGA_REF
    return -1.0 if x < -1.0 else (1.0 if x > 1.0 else x)
