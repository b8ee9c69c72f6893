"""Native vector env: N helical gears stepped in one parallel region per step.

Each step is one parallel region, the shared step core ``step.step_parallel``: numba
``prange`` over SIMD blocks of ``gear_env.dynamics.LANES`` envs (grouped by mesh table),
each running its envs' ``step._step_pre``, the SIMD kernel on the block's lanes, and
``step._step_post`` (the per-env halves of the single env's `step._step_env`).

It needs Gymnasium's 1.x vector API (``gear_env._compat.NATIVE_VECTOR``); on Gymnasium
0.29 the module imports but constructing the env raises, naming the fallback
(``gear_env._compat.FALLBACK_NOTE``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.error import DependencyNotInstalled, ResetNeeded
from gymnasium.utils import seeding
from gymnasium.vector import VectorEnv
from gymnasium.vector.utils import batch_space

from gear_env import _validate as v
from gear_env import dynamics as dyn
from gear_env._compat import FALLBACK_NOTE, GYMNASIUM_VERSION, NATIVE_VECTOR, AutoresetMode
from gear_env.envs.config import EnvConfig
from gear_env.envs.episodes import chaotic_windows_cached
from gear_env.envs.rewards import REWARDS
from gear_env.envs.state import Core, CoreAccess, EnvState

#: The ``_key`` masks of a step's info, in the order of `_step_info`'s keys.
_STEP_MASK_KEYS = tuple(
    "_" + key
    for key in ("omega", "mesh_frequencies", "delta_omega", "delta_xi", "dispersion", "effort",
                "lyapunov_rate", "period", "omega0", "variance", "diverged", "state")
)


class HelicalGearVectorEnv(CoreAccess, VectorEnv):
    """``num_envs`` independent :class:`~gear_env.envs.helical_gear.HelicalGearEnv` copies.

    A step is **one** parallel region (`step.step_parallel`, numba ``prange`` over SIMD
    blocks of envs) that runs, per env, the action mapping and noise (`step._step_pre`),
    the SIMD kernel on the block's lanes (bit-identical to the single env's scalar kernel),
    and the window/dispersion/observation/reward update (`step._step_post`). With KPI
    recording on (evaluation) it runs the scalar per-env step instead. Only the episode
    sampling at reset (its warm-up runs in SIMD blocks too) and the rare refill of a
    sub-env's noise block loop over sub-envs in Python.

    Sub-env ``i`` has its own generator. ``reset(seed=s)`` seeds it with ``s + i``, as
    Gymnasium's ``SyncVectorEnv`` does, so sub-env ``i`` reproduces bit for bit a single
    ``HelicalGearEnv`` reset with seed ``s + i`` (the tests check this, autoresets
    included). The keywords are those of ``HelicalGearEnv`` plus:

    Args:
        num_envs: Number of sub-envs (>= 1).
        max_episode_steps: Steps before truncation (256, the registered limit); None
            for no limit. ``gym.make_vec`` passes the registered value.
        autoreset_mode: ``AutoresetMode.NEXT_STEP`` (default, as ``SyncVectorEnv``; the
            enum is ``gear_env._compat.AutoresetMode``, Gymnasium's where it has one),
            ``SAME_STEP`` (``info["final_obs"]``/``info["final_info"]``; used by the
            SB3 adapter) or ``DISABLED`` (reset with ``options={"reset_mask": m}``).

    ``reset(options=...)`` accepts ``"omega0"`` and ``"variance"`` as one value or a
    sequence of ``num_envs`` values, and ``"reset_mask"``. Infos are Gymnasium vector
    infos: for every key of the single env an array over envs plus its ``_key`` mask.

    Example:
        >>> import gymnasium as gym
        >>> import gear_env
        >>> envs = gym.make_vec("gear_env/HelicalGear-v0", num_envs=4,
        ...                     vectorization_mode="vector_entry_point")
        >>> obs, info = envs.reset(seed=0)
        >>> obs.shape
        (4, 19)
    """

    metadata = {
        "render_modes": ["rgb_array"],
        "render_fps": 15,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int = 1,
        *,
        control: str = "frequency",
        omega0: float | tuple[float, float] | str = 1.2,
        variance: float | list[float] = 0.00522,
        mu: float = 0.01,
        stiffness: str | None = None,
        max_detuning: float = 0.05,
        max_damping: float = 0.05,
        periods_per_step: int = 1,
        steps_per_period: int = 128,
        history: int = 8,
        warmup_periods: int = 200,
        effort_weight: float = 0.01,
        scenario: str = "constant",
        run_up: tuple[float, float] = (0.5, 1.6),
        run_up_steps: int = 256,
        dispersion_window: int = 32,
        noise: str = "iid-period",
        noise_tau: float | None = None,
        profile: tuple[tuple[int, float], ...] | None = None,
        plant: dict[str, Any] | None = None,
        observe: str = "full",
        sensor_noise: float = 0.0,
        rate_limit: float | None = None,
        observe_plant: bool = False,
        model: str = "default",
        reward: str = "dispersion",
        lyapunov_weight: float = 1.0,
        max_episode_steps: int | None = 256,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        render_mode: str | None = None,
    ) -> None:
        if not NATIVE_VECTOR:
            raise DependencyNotInstalled(
                f"HelicalGearVectorEnv needs Gymnasium >= 1.0, found {GYMNASIUM_VERSION}. "
                + FALLBACK_NOTE
            )
        cfg = EnvConfig.build(
            control=control, omega0=omega0, variance=variance, mu=mu, stiffness=stiffness,
            max_detuning=max_detuning, max_damping=max_damping,
            periods_per_step=periods_per_step, steps_per_period=steps_per_period,
            history=history, warmup_periods=warmup_periods, effort_weight=effort_weight,
            scenario=scenario, run_up=run_up, run_up_steps=run_up_steps,
            dispersion_window=dispersion_window, noise=noise, noise_tau=noise_tau,
            profile=profile, plant=plant,
            observe=observe, sensor_noise=sensor_noise, rate_limit=rate_limit,
            observe_plant=observe_plant,
            model=model,
        )
        n, max_episode_steps, mode = vector_options(num_envs, max_episode_steps, autoreset_mode)
        if render_mode is not None:
            v.choice("render_mode", render_mode, self.metadata["render_modes"])
        self.metadata = {**type(self).metadata, "autoreset_mode": mode}
        self.autoreset_mode = mode
        self.render_mode = render_mode
        self.num_envs = n
        self.config = cfg
        self.params = cfg.params()
        self.periods_per_step = cfg.periods_per_step
        self.steps_per_period = cfg.steps_per_period
        self.max_episode_steps = max_episode_steps
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(cfg.n_act,), dtype=np.float32)
        low, high = cfg.observation_bounds()
        self.single_observation_space = spaces.Box(low, high, dtype=np.float32)
        self.action_space = batch_space(self.single_action_space, n)
        self.observation_space = batch_space(self.single_observation_space, n)
        if isinstance(cfg.omega0, str):
            for s2 in cfg.variance:
                chaotic_windows_cached(self.params, s2, cfg.steps_per_period)

        reward = v.choice("reward", reward, REWARDS)
        self.reward = reward
        self.lyapunov_weight = v.nonnegative("lyapunov_weight", lyapunov_weight)
        # No time limit is an unreachable limit (int64 step counters).
        limit = np.iinfo(np.int64).max if max_episode_steps is None else max_episode_steps
        self._core = Core(cfg, n, self.params, reward=reward,
                             lyapunov_weight=self.lyapunov_weight, limit=limit, parallel=True)
        self._all = np.ones(n, dtype=np.bool_)
        self._autoreset = np.zeros(n, dtype=np.bool_)
        self._autoreset_any = False
        self._rng_seeds: list[int | None] = [None] * n
        self._recorders = None
        if render_mode is not None:
            from gear_env.envs.rendering import RenderRecorder

            self._recorders = [RenderRecorder() for _ in range(n)]

    # ------------------------------------------------------------------------------
    @property
    def state(self) -> np.ndarray:
        """A copy of the (num_envs, 14) states."""
        return self._core.state.x.copy()

    @property
    def np_random_seed(self) -> tuple[int | None, ...]:
        """The seeds of the sub-envs' generators (None before the first reset)."""
        return tuple(self._rng_seeds)

    def kpis(self, i: int) -> dict[str, float]:
        """The physical KPIs of sub-env ``i`` since its reset (see ``Core.kpis``)."""
        return self._core.kpis(int(i))

    def set_state(self, state: EnvState) -> None:
        """Continue from ``state`` (copied); pending autoresets are cleared.

        Raises:
            ValueError: If ``state`` is not an EnvState of this env's layout.
        """
        self._core.install(state)
        self._autoreset[:] = False
        self._autoreset_any = False

    def _rng(self, i: int) -> np.random.Generator:
        rngs = self._core.state.rng
        if rngs[i] is None:
            rngs[i], self._rng_seeds[i] = seeding.np_random()
        return rngs[i]

    def _per_env(self, options: dict[str, Any], key: str, idx: np.ndarray) -> list[dict]:
        """Split an option given once or per env into per-env option dicts."""
        out = [{} for _ in idx]
        if key not in options:
            return out
        value = options[key]
        per_env = (
            isinstance(value, (list, np.ndarray))
            and np.ndim(value) >= 1
            and len(value) == self.num_envs
            and not (key == "omega0" and self.num_envs == 2 and np.ndim(value) == 1
                     and not isinstance(value, np.ndarray))
        )
        for j, i in enumerate(idx):
            out[j][key] = value[i] if per_env else value
        return out

    def reset(
        self,
        *,
        seed: int | list[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset all sub-envs (or those of ``options["reset_mask"]``).

        Args:
            seed: None, an int s (sub-env i gets s + i) or a list of per-env seeds.
            options: ``omega0`` / ``variance`` (one value, or one per env; a 2-env
                ``omega0`` list is read as a range, pass an array for per-env values)
                and ``reset_mask``.

        Returns:
            The batched observations and vector infos.
        """
        n = self.num_envs
        options = {} if options is None else dict(options)
        mask = options.pop("reset_mask", None)
        if mask is None:
            mask = np.ones(n, dtype=np.bool_)
        else:
            mask = np.asarray(mask)
            if mask.shape != (n,) or mask.dtype != np.bool_ or not mask.any():
                raise ValueError(
                    f"`options['reset_mask']` must be a boolean array of shape ({n},) "
                    f"with at least one True, got {mask!r}."
                )
        if seed is None:
            seeds = [None] * n
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(n)]
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise ValueError(
                    f"`seed` must be an int or a list of {n} seeds, got length {len(seeds)}."
                )
        idx = np.flatnonzero(mask)
        for i in idx:
            if seeds[i] is not None:
                self._core.state.rng[i], self._rng_seeds[i] = seeding.np_random(int(seeds[i]))
        opts_w = self._per_env(options, "omega0", idx)
        opts_s = self._per_env(options, "variance", idx)
        unknown = set(options) - {"omega0", "variance"}
        if unknown:
            raise ValueError(
                f"`options` may hold 'omega0', 'variance' and 'reset_mask' only, got "
                f"{sorted(unknown)!r}."
            )
        per_env = [{**a, **b} for a, b in zip(opts_w, opts_s, strict=True)]
        infos = self._reset_envs(idx, per_env)
        self._autoreset[idx] = False
        self._autoreset_any = bool(self._autoreset.any())
        return self._core.state.obs.copy(), infos

    def _reset_envs(self, idx: np.ndarray, per_env: list[dict]) -> dict[str, Any]:
        """Sample, warm up and observe the sub-envs ``idx``; return their vector info."""
        rngs = [self._rng(i) for i in idx]
        pts, omegas, _ = self._core.reset(idx, rngs, per_env)
        if self._recorders is not None:
            for j, i in enumerate(idx):
                self._recorders[i].start(np.zeros(dyn.N_STATE), pts[j], omegas[j])
        return self._vector_info(idx, state=self._core.state.x[idx])

    def _vector_info(self, idx, state=None) -> dict[str, Any]:
        """Vector info of the sub-envs ``idx`` (all keys of the single env's info)."""
        n = self.num_envs
        s = self._core.state
        full = idx.shape[0] == n
        mask = np.ones(n, dtype=np.bool_) if full else np.zeros(n, dtype=np.bool_)
        mask[idx] = True

        def put(values, dtype, shape=()):
            if full:
                return np.array(values, dtype=dtype, copy=True)
            arr = np.zeros((n, *shape), dtype=dtype)
            arr[idx] = values
            return arr

        info = {
            "omega": put(s.omegas[idx, -1], np.float64),
            "mesh_frequencies": put(s.omegas[idx], np.float64, s.omegas.shape[1:]),
            "delta_omega": put(s.delta[idx, -1], np.float64),
            "delta_xi": put(s.dxi[idx], np.float64),
            "dispersion": put(s.d[idx], np.float64),
            "effort": put(s.effort[idx], np.float64),
            "lyapunov_rate": put(s.rate[idx], np.float64),
            "period": put(s.period[idx], np.int64),
            "omega0": put(s.omega0[idx], np.float64),
            "variance": put(s.variance[idx], np.float64),
            "diverged": put(s.diverged[idx], np.bool_),
        }
        if state is not None:
            info["state"] = put(state, np.float64, state.shape[1:])
        for key in list(info):
            info["_" + key] = mask.copy()
        return info

    def step(self, actions) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        """Step every sub-env by ``periods_per_step`` mesh periods in one parallel region.

        Args:
            actions: (num_envs, n) array; clipped to [-1, 1].

        Returns:
            ``(observations, rewards, terminations, truncations, infos)``.

        Raises:
            gymnasium.error.ResetNeeded: If a sub-env has never been reset.
            ValueError: For a wrong shape or a NaN / infinite action.
        """
        n = self.num_envs
        core = self._core
        s = core.state
        if not s.started.all():
            raise ResetNeeded("Cannot call env.step() before calling env.reset()")
        try:
            core.a_in[:] = actions
        except (ValueError, TypeError):
            raise ValueError(
                f"`actions` must be an array of shape {self.action_space.shape}, "
                f"got {np.shape(actions)!r}."
            ) from None
        if not np.all(np.isfinite(core.a_in)):
            raise ValueError(f"`actions` must be finite, got {np.asarray(actions).tolist()!r}.")
        pending = self._autoreset_any
        if self.autoreset_mode == AutoresetMode.DISABLED and pending:
            raise ValueError(
                "`step` was called on finished sub-envs with autoreset_mode DISABLED; "
                "reset them first with options={'reset_mask': ...}."
            )
        # NEXT_STEP: the sub-envs that finished last step are reset instead of stepped.
        all_active = not (pending and self.autoreset_mode == AutoresetMode.NEXT_STEP)
        active = self._all if all_active else ~self._autoreset
        rewards = np.zeros(n)
        terminated = np.zeros(n, dtype=np.bool_)
        truncated = np.zeros(n, dtype=np.bool_)
        core.step(active, rewards, terminated, truncated)
        infos = self._step_info()
        if self._recorders is not None:
            for i in np.flatnonzero(active):
                self._recorders[i].push(core.pts[i], s.omegas[i], s.dxi[i])
        done = terminated | truncated
        n_done = int(done.sum())
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            if not all_active:
                waiting = np.flatnonzero(~active)
                rinfo = self._reset_envs(waiting, [{} for _ in waiting])
                _merge_info(infos, rinfo, waiting)
            self._autoreset = done
            self._autoreset_any = n_done > 0
        elif self.autoreset_mode == AutoresetMode.SAME_STEP:
            if n_done:
                finished = np.flatnonzero(done)
                final_obs = np.full(n, None, dtype=object)
                for i in finished:
                    final_obs[i] = s.obs[i].copy()
                final_info = _subset_info(infos, finished, n)
                rinfo = self._reset_envs(finished, [{} for _ in finished])
                _merge_info(infos, rinfo, finished)
                infos["final_obs"] = final_obs
                infos["_final_obs"] = done.copy()
                infos["final_info"] = final_info
                infos["_final_info"] = done.copy()
        else:
            self._autoreset = done
            self._autoreset_any = n_done > 0
        return s.obs.copy(), rewards, terminated, truncated, infos

    def _step_info(self) -> dict[str, Any]:
        """Vector info of a step of every sub-env (the fast path of `_vector_info`)."""
        n = self.num_envs
        s = self._core.state
        info = {
            "omega": s.omegas[:, -1].copy(),
            "mesh_frequencies": s.omegas.copy(),
            "delta_omega": s.delta[:, -1].copy(),
            "delta_xi": s.dxi.copy(),
            "dispersion": s.d.copy(),
            "effort": s.effort.copy(),
            "lyapunov_rate": s.rate.copy(),
            "period": s.period.copy(),
            "omega0": s.omega0.copy(),
            "variance": s.variance.copy(),
            "diverged": s.diverged.copy(),
            "state": s.x.copy(),
        }
        info.update(zip(_STEP_MASK_KEYS, np.ones((len(_STEP_MASK_KEYS), n), dtype=np.bool_),
                        strict=True))
        return info

    def render(self) -> tuple[np.ndarray, ...] | None:
        """The (H, W, 3) uint8 frames of every sub-env, for render_mode "rgb_array"."""
        if self._recorders is None:
            return None
        from gear_env.envs.rendering import render_frame

        return tuple(
            render_frame(rec, self.params, self.steps_per_period,
                         title=f"HelicalGear-v0 env {i}  ω0={self._core.state.omega0[i]:.3f}")
            for i, rec in enumerate(self._recorders)
        )


def vector_options(num_envs, max_episode_steps,
                   autoreset_mode) -> tuple[int, int | None, AutoresetMode]:
    """The checked ``num_envs``, ``max_episode_steps`` and ``autoreset_mode`` of a vector env.

    Raises:
        ValueError: One sentence naming the argument, its value and what was expected.
    """
    n = v.integer_at_least("num_envs", num_envs, 1)
    if max_episode_steps is not None:
        max_episode_steps = v.integer_at_least("max_episode_steps", max_episode_steps, 1)
    try:
        mode = AutoresetMode(autoreset_mode)
    except ValueError:
        names = [m.value for m in AutoresetMode]
        raise ValueError(
            f"`autoreset_mode` must be one of {names!r}, got {autoreset_mode!r}."
        ) from None
    return n, max_episode_steps, mode


def _merge_info(infos: dict[str, Any], rinfo: dict[str, Any], idx: np.ndarray) -> None:
    """Overwrite the entries of sub-envs ``idx`` in ``infos`` with their reset info."""
    for key, value in rinfo.items():
        if key.startswith("_"):
            continue
        if key not in infos:
            infos[key] = value
            infos["_" + key] = rinfo["_" + key].copy()
        else:
            infos[key][idx] = value[idx]
            infos["_" + key][idx] = True


def _subset_info(infos: dict[str, Any], idx: np.ndarray, n: int) -> dict[str, Any]:
    """The vector info restricted to sub-envs ``idx`` (others zeroed, masks False)."""
    mask = np.zeros(n, dtype=np.bool_)
    mask[idx] = True
    out = {}
    for key, value in infos.items():
        if key.startswith("_"):
            continue
        if value.dtype == object:
            arr = np.full(value.shape, None, dtype=object)
        else:
            arr = np.zeros_like(value)
        arr[idx] = value[idx]
        out[key] = arr
        out["_" + key] = mask.copy()
    return out
