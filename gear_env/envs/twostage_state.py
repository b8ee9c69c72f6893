"""Config, state and the Python side of the core of the two-stage envs.

:class:`TwoStageConfig` (the single env's :class:`~gear_env.envs.config.EnvConfig`
validation, plus the train and the damped mesh), :class:`TwoStageState` (everything
that fixes a batch's future) and :class:`TwoStageCore` (reset, step, stream refills
around the njit core of :mod:`gear_env.envs.twostage_step`). Episode sampling and the
Δω stream are the single env's (`episodes.sample_episode`, `episodes.refill_stream`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gear_env import train_dynamics as td
from gear_env.envs import step as sc
from gear_env.envs import twostage_step as ts
from gear_env.envs.config import D_MAX, MAX_PERIOD, NOISE_BLOCK, POINT_BOUND, EnvConfig
from gear_env.envs.episodes import sample_episode
from gear_env.envs.state import BatchCore, BatchStateFields, copy_generator, omega0_obs
from gear_env.params import C_DXI
from gear_env.train_params import TwoStageParams

#: ``damped_mesh=`` options: which mesh the damping action acts on.
DAMPED_MESHES = (1, 2)


@dataclass(frozen=True)
class TwoStageConfig(EnvConfig):
    """The validated keywords of the two-stage envs: `EnvConfig`'s, the train, the mesh.

    The shared keywords are validated by ``EnvConfig.build`` (the same one-sentence
    errors and bounds: the train's fastest linear mode in contact is stage 1's, |λ| =
    1.44, the value of ``config.FASTEST_MODE``, so ω0's RK4 bound is the single env's).
    ``periods_per_step``, ``warmup_periods`` and the windows count **common periods**
    (q = ``train.mesh1_periods`` stage-1 mesh periods each). The single pair's options
    that have no two-stage meaning yet (plant, sensing, scenarios, named models) keep
    their defaults and are not accepted by the envs.
    """

    train: TwoStageParams = field(default_factory=TwoStageParams)
    damped_mesh: int = 1

    @classmethod
    def build_two_stage(cls, *, control: str, omega0: Any, variance: Any, max_detuning: float,
                        max_damping: float, damped_mesh: int, periods_per_step: int,
                        steps_per_period: int, history: int, warmup_periods: int,
                        effort_weight: float, dispersion_window: int, noise: str,
                        noise_tau: float | None, params: TwoStageParams | None) -> TwoStageConfig:
        """Validate the two-stage env's keywords; raise ``ValueError`` with one sentence."""
        if isinstance(omega0, str):
            raise ValueError(f"`omega0` must be a number > 0 or a (low, high) range (the "
                             f"two-stage env has no 'chaotic' sampling), got {omega0!r}.")
        if noise == "iid-step":
            raise ValueError("`noise` must be 'iid-period' or 'ou' (the two-stage kernel "
                             "holds Ω over a stage-1 mesh period), got 'iid-step'.")
        train = TwoStageParams() if params is None else params
        if not isinstance(train, TwoStageParams):
            raise ValueError(f"`params` must be a TwoStageParams or None, got {train!r}.")
        if damped_mesh not in DAMPED_MESHES or isinstance(damped_mesh, bool):
            raise ValueError(f"`damped_mesh` must be 1 or 2, got {damped_mesh!r}.")
        base = cls.build(
            control=control, omega0=omega0, variance=variance, mu=train.stage1.mu,
            stiffness=train.stage1.stiffness, max_detuning=max_detuning,
            max_damping=max_damping, periods_per_step=periods_per_step,
            steps_per_period=steps_per_period, history=history, warmup_periods=warmup_periods,
            effort_weight=effort_weight, scenario="constant", run_up=(0.5, 1.6),
            run_up_steps=256, dispersion_window=dispersion_window, noise=noise,
            noise_tau=noise_tau,
        )
        return dataclasses.replace(base, train=train, damped_mesh=int(damped_mesh))

    @property
    def q(self) -> int:
        """Stage-1 mesh periods per common period."""
        return self.train.mesh1_periods

    @property
    def full_obs_dim(self) -> int:
        """4 K points (x_a, x_a', x_b, x_b'), the last action, ω0 and D."""
        return 4 * self.history + self.n_act + 2

    @property
    def obs_dim(self) -> int:
        """Observation length (= `full_obs_dim`)."""
        return self.full_obs_dim

    def params(self) -> TwoStageParams:  # type: ignore[override]
        """The train of this env."""
        return self.train

    def observation_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Low and high float32 bounds of the observation (see ``TwoStageEnv``)."""
        k, na = self.history, self.n_act
        low = np.full(self.obs_dim, -1.0, dtype=np.float32)
        high = np.full(self.obs_dim, 1.0, dtype=np.float32)
        low[: 4 * k] = -POINT_BOUND
        high[: 4 * k] = POINT_BOUND
        low[4 * k + na + 1] = 0.0
        high[4 * k + na + 1] = D_MAX
        return low, high


@dataclass
class TwoStageState(BatchStateFields):
    """Everything that fixes the future of a batch of ``n`` two-stage episodes (row i = env i).

    A value as ``EnvState`` is: ``get_state()`` returns a deep copy, ``set_state(s)``
    installs one. Fields as ``EnvState``'s of the same name, with:

    Attributes:
        x: (n, 30) the train's states (``gear_env.train_dynamics`` layout).
        win: (n, L, 4) raw (x_a, x_a', x_b, x_b') of the last L common-period points.
        stages: (n, 2, NTS), shafts: (n, 1, NSH) the packed coefficients of each episode
            (``stages[:, j, C_DXI]`` holds the last Δξ of mesh j, stage-1 units).
        omegas, delta: (n, P q) Ω1 and Δω of the last step's stage-1 mesh periods.
        dxi: (n,) the last Δξ in the damped mesh's own units.
        rate: (n,) zeros (the single env's ``lyapunov_rate``; no such reward here).
    """

    stages: np.ndarray
    shafts: np.ndarray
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

    @classmethod
    def empty(cls, cfg: TwoStageConfig, n: int, stages: np.ndarray,
              shafts: np.ndarray) -> TwoStageState:
        """A batch of ``n`` envs before their first reset."""
        m = cfg.periods_per_step * cfg.q
        return cls(
            x=np.zeros((n, td.N_STATE)), win=np.zeros((n, cfg.buffer_len, 4)),
            obs=np.zeros((n, cfg.obs_dim), dtype=np.float32),
            a=np.tile(cfg.neutral_action(), (n, 1)), z=np.zeros((n, 2 * NOISE_BLOCK)),
            zlen=np.zeros(n, dtype=np.int64), zpos=np.zeros(n, dtype=np.int64),
            rng=[None] * n, sd=np.zeros(n), variance=np.zeros(n), omega0=np.ones(n),
            omega0_n=np.zeros(n), episode_omega0=np.ones(n), t=np.zeros(n, dtype=np.int64),
            stages=np.ascontiguousarray(np.tile(stages, (n, 1, 1))),
            shafts=np.ascontiguousarray(np.tile(shafts, (n, 1, 1))),
            d=np.zeros(n), period=np.zeros(n, dtype=np.int64),
            diverged=np.zeros(n, dtype=np.bool_), effort=np.zeros(n), dxi=np.zeros(n),
            rate=np.zeros(n), omegas=np.ones((n, m)), delta=np.zeros((n, m)),
            started=np.zeros(n, dtype=np.bool_), prev=np.full(n, np.nan),
        )

    @property
    def num_envs(self) -> int:
        """The batch size n."""
        return self.x.shape[0]

    def copy(self) -> TwoStageState:
        """A deep copy (arrays and generators), sharing nothing with ``self``."""
        return TwoStageState(**{
            f.name: ([copy_generator(g) for g in self.rng] if f.name == "rng"
                     else getattr(self, f.name).copy())
            for f in dataclasses.fields(self)})

    def check_like(self, other: Any) -> None:
        """Raise ``ValueError`` unless ``other`` is a TwoStageState of this layout."""
        if not isinstance(other, TwoStageState):
            raise ValueError(f"`state` must be a TwoStageState, got {type(other).__name__}.")
        for f in dataclasses.fields(self):
            mine, theirs = getattr(self, f.name), getattr(other, f.name)
            if f.name == "rng":
                ok = isinstance(theirs, list) and len(theirs) == len(mine)
            elif f.name == "z":
                ok = (isinstance(theirs, np.ndarray) and theirs.ndim == 2
                      and theirs.shape[0] == mine.shape[0] and theirs.dtype == mine.dtype)
            else:
                ok = (isinstance(theirs, np.ndarray) and theirs.shape == mine.shape
                      and theirs.dtype == mine.dtype)
            if not ok:
                raise ValueError(f"`state` must be a TwoStageState of this env's layout; its "
                                 f"field {f.name!r} does not match.")


class TwoStageCore(BatchCore):
    """The Python side of the two-stage step core over one :class:`TwoStageState` batch.

    The interface of ``gear_env.envs.state.Core`` (``reset``, ``step``, ``install``,
    ``state``, ``a_in``, ``pts``), so the single and vector envs' Python code serves the
    two-stage envs unchanged.
    """

    def __init__(self, cfg: TwoStageConfig, n: int, *, limit: int, parallel: bool):
        self.cfg = cfg
        self.params = cfg.train
        n_steps = cfg.steps_per_period
        self.tables = td.train_tables(self.params, n_steps)
        stages, shafts = self.params.pack()
        self.state = TwoStageState.empty(cfg, n, stages, shafts)
        self.limit = int(limit)
        self.parallel = bool(parallel)
        self.record_kpis = False  # no KPIs of the train yet; kept for CoreAccess
        p, q = cfg.periods_per_step, cfg.q
        self.a_in = np.empty((n, cfg.n_act))
        self.pts = np.empty((n, p, td.N_STATE))
        self.ratios = np.zeros((n, 2, MAX_PERIOD))
        self.status = np.zeros(n, dtype=np.int64)
        self.om_steps = np.empty((n, p * q, 0))
        mode, rho, q_ou, _ = cfg.noise_args
        # Mesh 2's own damping ratio in stage-1 units: × ω_r (train_params.pack_stages).
        damped = cfg.damped_mesh - 1
        self.step_cfg = ts.TSStepConfig(
            mode=cfg.mode, max_det=cfg.max_detuning, max_damp=cfg.max_damping,
            noise_mode=mode, rho=rho, q_ou=q_ou, damped=damped,
            dxi_scale=1.0 if damped == 0 else self.params.time_ratio, tab=self.tables,
            n_steps=n_steps, q=q, k_hist=cfg.history, n_win=cfg.dispersion_window,
            effort_weight=cfg.effort_weight, limit=self.limit,
        )
        self.work = ts.TSStepWork(a_in=self.a_in, pts=self.pts, ratios=self.ratios,
                                  om_steps=self.om_steps)
        self._entries: dict = {}

    def draw(self, i: int, a_in: np.ndarray, delta: np.ndarray, omegas: np.ndarray) -> None:
        """``step._pre`` for env i over ``omegas.shape[0]`` stage-1 periods (refilling)."""
        s = self.state
        row = s.stages[i, self.step_cfg.damped]
        no_steps = np.empty((omegas.shape[0], 0))
        while True:
            status, pos, effort, _, dxi, prev = sc._pre(
                self.step_cfg, a_in, s.a[i], s.omega0[i], s.sd[i], s.z[i, : s.zlen[i]],
                int(s.zpos[i]), s.prev[i], delta, omegas, no_steps, row,
            )
            if status == 0:
                s.zpos[i], s.prev[i], s.effort[i], s.dxi[i] = pos, prev, effort, dxi
                return
            if status == 1:
                raise ValueError(f"`action` must be finite, got {np.asarray(a_in).tolist()!r}.")
            self.refill(i)

    def reset(self, idx: np.ndarray, rngs: list, per_env: list[dict]):
        """Sample, warm up (``td.advance_batch``) and observe the envs ``idx``.

        Returns:
            ``(pts, omegas, delta)`` of the warm-up: (m, W, 30), (m, W q), (m, W q).
        """
        s, cfg = self.state, self.cfg
        w, q, p = cfg.warmup_periods, cfg.q, cfg.periods_per_step
        m = idx.shape[0]
        omegas = np.empty((m, w * q))
        delta = np.empty((m, w * q))
        stages0, _ = self.params.pack()
        for j, i in enumerate(idx):
            rng = rngs[j]
            s.rng[i] = rng
            omega0, variance = sample_episode(cfg, rng, self.params, per_env[j])
            s.episode_omega0[i] = omega0
            s.variance[i] = variance
            s.sd[i] = float(np.sqrt(variance))
            s.t[i] = 0
            s.omega0[i] = omega0
            s.omega0_n[i] = omega0_obs(omega0)
            s.zlen[i] = 0
            s.zpos[i] = 0
            s.prev[i] = np.nan
            if s.sd[i] > 0.0:
                self.refill(i)
            s.stages[i] = stages0
            s.x[i] = 0.0
            s.win[i] = 0.0
            s.a[i] = cfg.neutral_action()
            self.draw(i, s.a[i].copy(), delta[j], omegas[j])
            s.stages[i, self.step_cfg.damped, C_DXI] = 0.0
            s.effort[i] = 0.0
            s.dxi[i] = 0.0
            s.started[i] = True
        xs = np.zeros((m, td.N_STATE))
        pts = np.empty((m, w, td.N_STATE))
        td.advance_batch(xs, omegas.reshape(m, w, q), np.ascontiguousarray(s.stages[idx]),
                         np.ascontiguousarray(s.shafts[idx]), self.tables,
                         cfg.steps_per_period, 0, pts)
        s.x[idx] = xs
        for j, i in enumerate(idx):
            d, period, diverged = ts._ts_post(pts[j], s.win[i], s.obs[i], s.a[i], s.omega0_n[i],
                                              cfg.history, cfg.dispersion_window, self.ratios[i])
            s.d[i], s.period[i], s.diverged[i] = d, period, diverged
            s.omegas[i] = omegas[j, (w - p) * q :]
            s.delta[i] = delta[j, (w - p) * q :]
        return pts, omegas, delta

    def run(self, run: np.ndarray, do_pre: bool, rewards, terminated,
            truncated) -> tuple[int, int]:
        """Call the njit core (serial or parallel) on the envs ``run``: (n_refill, n_bad)."""
        s = self.state
        fn = ts.ts_step_parallel if self.parallel else ts.ts_step_serial
        st = ts.TSStepState(s.x, s.a, s.win, s.obs, s.omega0, s.omega0_n, s.t, s.stages,
                            s.shafts)
        noise = sc.NoiseStream(s.z, s.zlen, s.zpos, s.sd, s.prev)
        out = ts.TSStepOut(rewards, terminated, truncated, s.d, s.period, s.diverged,
                           s.effort, s.dxi, s.omegas, s.delta, self.status)
        args = (run, do_pre, self.step_cfg, st, noise, out, self.work)
        entry = self._entries.get(fn)
        if entry is None:
            entry = self._entries[fn] = sc.entry_point(fn, args)
        return entry(*args)

    def step(self, active: np.ndarray, rewards, terminated, truncated) -> None:
        """Step the envs ``active`` with the actions in ``self.a_in``.

        Raises:
            ValueError: If an active env's action is not finite; then no env changed.
        """
        if not np.isfinite(self.a_in[active]).all():
            raise ValueError(f"`action` must be finite, got {self.a_in[active].tolist()!r}.")
        n_refill, _ = self.run(active, True, rewards, terminated, truncated)
        if n_refill:
            # Rare: refill these streams in Python, draw, and advance just these envs.
            s = self.state
            refill = active & (self.status == 2)
            for i in np.flatnonzero(refill):
                self.refill(i)
                self.draw(i, self.a_in[i], s.delta[i], s.omegas[i])
            self.run(refill, False, rewards, terminated, truncated)

    def episode_params(self, i: int = 0) -> TwoStageParams:
        """The train of env i's episode (the env's; no per-episode plant draws)."""
        return self.params

    def install(self, state: TwoStageState) -> None:
        """Continue from ``state`` (copied in).

        Raises:
            ValueError: If ``state`` is not a TwoStageState of this core's layout.
        """
        self.state.check_like(state)
        self.state = state.copy()

    def kpis(self, i: int = 0) -> dict[str, float]:
        """Not available for the train (no per-RK4-step accumulator in its kernel)."""
        raise ValueError("`kpis` is not available for the two-stage env (its kernel has no "
                         "per-RK4-step KPI accumulator); use gear_env.train_dynamics.time_history.")



def reobserve_two_stage(cfg: TwoStageConfig, state: TwoStageState) -> None:
    """Recompute every env's observation, D and period from its window (in place).

    The two-stage form of ``gear_env.envs.state.reobserve``: `_ts_post` with no new
    points, for a state whose window or last action was edited (the closed-loop twin).
    """
    none = np.empty((0, td.N_STATE))
    ratios = np.zeros((2, MAX_PERIOD))
    for i in range(state.num_envs):
        d, period, _ = ts._ts_post(none, state.win[i], state.obs[i], state.a[i],
                                   state.omega0_n[i], cfg.history, cfg.dispersion_window, ratios)
        state.d[i], state.period[i] = d, period
