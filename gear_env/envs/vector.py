"""Native vector env: N helical gears stepped in one parallel region per step.

Each step is one parallel region (numba ``prange``) that runs the kernel's per-env map
``dyn.advance_nb`` and the per-env reward/observation work (`_step_batch`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numba import njit, prange

from gear_env import _validate as v
from gear_env import dynamics as dyn
from gear_env.envs import _common as cm
from gear_env.envs._common import EnvConfig


@njit(cache=True, parallel=True)
def _step_batch(a_in, a, mode, omega0, max_det, max_damp, sd, z, zlen, zpos, delta, omegas,
                coef, c_dxi, run, do_pre, status, effort, dxi, x, tab, n_steps, pts, win, obs,
                omega0_n, k_hist, n_win, max_period, floor, tol, c13, c14, s13, s14, d_out,
                period_out, div_out, effort_weight, t, limit, rewards, terminated, truncated,
                ratios):
    """One env step of the sub-envs ``run``, in one parallel region (``prange`` over envs).

    Sub-env ``i`` runs, on one thread: `_common._pre` (if ``do_pre``), the kernel's
    per-env map ``dyn.advance_nb`` over the step's periods, `_common._post`, its reward
    and its episode-end flags. Every write goes to row ``i`` of the arrays (``ratios``
    is an (num_envs, max_period) scratch), so the threads share nothing and each
    sub-env's numbers are those of a single env, bit for bit.

    With ``do_pre``, sub-envs outside ``run`` get Ω_k = ω0, reward 0 and no episode
    end; without it (the second call for the sub-envs whose noise block ran out, whose
    `_pre` the caller did after a refill) they are left untouched.

    Returns:
        ``(n_refill, n_done)``: ``(-1, 0)`` (and nothing changed) if an action is not
        finite; else the number of sub-envs whose noise block ran out (status 2: they
        were not advanced; refill, draw and call again for them without ``do_pre``)
        and the number of advanced sub-envs that terminated or were truncated.
    """
    n = a_in.shape[0]
    # Validate every action before any sub-env changes.
    if do_pre:
        for i in range(n):
            for j in range(a_in.shape[1]):
                if not np.isfinite(a_in[i, j]):
                    return -1, 0
    for i in prange(n):
        if not run[i]:
            if do_pre:
                status[i] = 0
                for k in range(omegas.shape[1]):
                    omegas[i, k] = omega0[i]
                rewards[i] = 0.0
                terminated[i] = False
                truncated[i] = False
            continue
        if do_pre:
            st, pos, eff, _, dx = cm._pre(a_in[i], a[i], mode, omega0[i], max_det, max_damp,
                                          sd[i], z[i, : zlen[i]], zpos[i], delta[i],
                                          omegas[i], coef[i], c_dxi)
            status[i] = st
            if st != 0:
                continue
            zpos[i] = pos
            effort[i] = eff
            dxi[i] = dx
        dyn.advance_nb(x[i], omegas[i], coef[i], tab, n_steps, pts[i], 0)
        d, p, dv = cm._post(pts[i], win[i], obs[i], a[i], omega0_n[i], k_hist, n_win,
                            max_period, floor, tol, c13, c14, s13, s14, ratios[i])
        d_out[i] = d
        period_out[i] = p
        div_out[i] = dv
        rewards[i] = -d - effort_weight * effort[i]
        terminated[i] = dv
        truncated[i] = t[i] >= limit
    n_refill = 0
    n_done = 0
    for i in range(n):
        if run[i]:
            if do_pre and status[i] != 0:
                n_refill += 1
            elif terminated[i] or truncated[i]:
                n_done += 1
    return n_refill, n_done


#: ``cm.HINTS`` as an object array, indexed by the (num_envs,) best periods at once.
_HINTS = np.array(cm.HINTS, dtype=object)
#: The ``_key`` masks of a step's info, in the order of `_step_info`'s keys.
_STEP_MASK_KEYS = tuple(
    "_" + key
    for key in ("omega", "mesh_frequencies", "delta_omega", "delta_xi", "dispersion", "effort",
                "regime_hint", "period", "omega0", "variance", "diverged")
)


class HelicalGearVectorEnv(VectorEnv):
    """``num_envs`` independent :class:`~gear_env.envs.helical_gear.HelicalGearEnv` copies.

    A step is **one** parallel region (numba ``prange`` over the envs, `_step_batch`)
    that runs, per env, the action mapping and noise, the kernel's per-env map
    ``gear_env.dynamics.advance_nb`` and the window/dispersion/observation/reward
    update. Only the episode sampling at reset (whose warm-up is one
    ``gear_env.dynamics.advance_batch`` call) and the rare refill of a sub-env's noise
    block loop over sub-envs in Python.

    Sub-env ``i`` has its own generator. ``reset(seed=s)`` seeds it with ``s + i``, as
    Gymnasium's ``SyncVectorEnv`` does, so sub-env ``i`` reproduces bit for bit a single
    ``HelicalGearEnv`` reset with seed ``s + i`` (the tests check this, autoresets
    included). The keywords are those of ``HelicalGearEnv`` plus:

    Args:
        num_envs: Number of sub-envs (>= 1).
        max_episode_steps: Steps before truncation (256, the registered limit); None
            for no limit. ``gym.make_vec`` passes the registered value.
        autoreset_mode: ``AutoresetMode.NEXT_STEP`` (default, as ``SyncVectorEnv``),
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
        stiffness: str = "constant",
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
        max_episode_steps: int | None = 256,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        render_mode: str | None = None,
    ) -> None:
        cfg = EnvConfig.build(
            control=control, omega0=omega0, variance=variance, mu=mu, stiffness=stiffness,
            max_detuning=max_detuning, max_damping=max_damping,
            periods_per_step=periods_per_step, steps_per_period=steps_per_period,
            history=history, warmup_periods=warmup_periods, effort_weight=effort_weight,
            scenario=scenario, run_up=run_up, run_up_steps=run_up_steps,
            dispersion_window=dispersion_window,
        )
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
                cm.chaotic_windows_cached(self.params, s2, cfg.steps_per_period)

        p = cfg.periods_per_step
        self._tab = dyn.mesh_tables(self.params, cfg.steps_per_period)
        self._coef = np.ascontiguousarray(np.tile(self.params.pack(), (n, 1)))
        self._x = np.zeros((n, dyn.N_STATE))
        self._pts = np.empty((n, p, dyn.N_STATE))
        self._omegas = np.empty((n, p))
        self._delta = np.zeros((n, p))
        self._a_in = np.empty((n, cfg.n_act))
        self._a = np.tile(cfg.neutral_action(), (n, 1))
        self._win = np.zeros((n, cfg.buffer_len, 2))
        self._obs = np.zeros((n, cfg.obs_dim), dtype=np.float32)
        self._ratios = np.zeros(cm.MAX_PERIOD)
        self._ratios_batch = np.zeros((n, cm.MAX_PERIOD))  # a row per env: threads share none
        self._z = np.zeros((n, 2 * cm.NOISE_BLOCK))
        self._zlen = np.zeros(n, dtype=np.int64)
        self._zpos = np.zeros(n, dtype=np.int64)
        self._sd = np.zeros(n)
        self._omega0 = np.ones(n)
        self._omega0_n = np.zeros(n)
        self._episode_omega0 = np.ones(n)
        self._variance = np.zeros(n)
        self._t = np.zeros(n, dtype=np.int64)
        self._status = np.zeros(n, dtype=np.int64)
        self._effort = np.zeros(n)
        self._dxi = np.zeros(n)
        self._d = np.zeros(n)
        self._period = np.zeros(n, dtype=np.int64)
        self._diverged = np.zeros(n, dtype=np.bool_)
        self._all = np.ones(n, dtype=np.bool_)
        self._autoreset = np.zeros(n, dtype=np.bool_)
        self._autoreset_any = False
        self._mode = cfg.mode
        # No time limit is an unreachable limit (int64 step counters).
        self._limit = np.iinfo(np.int64).max if max_episode_steps is None else max_episode_steps
        self._rngs: list[np.random.Generator | None] = [None] * n
        self._rng_seeds: list[int | None] = [None] * n
        self._recorders = None
        if render_mode is not None:
            from gear_env.envs.rendering import RenderRecorder

            self._recorders = [RenderRecorder() for _ in range(n)]

    # ------------------------------------------------------------------------------
    @property
    def state(self) -> np.ndarray:
        """A copy of the (num_envs, 14) states."""
        return self._x.copy()

    @property
    def np_random_seed(self) -> tuple[int | None, ...]:
        """The seeds of the sub-envs' generators (None before the first reset)."""
        return tuple(self._rng_seeds)

    def _rng(self, i: int) -> np.random.Generator:
        if self._rngs[i] is None:
            self._rngs[i], self._rng_seeds[i] = seeding.np_random()
        return self._rngs[i]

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
                self._rngs[i], self._rng_seeds[i] = seeding.np_random(int(seeds[i]))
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
        return self._obs.copy(), infos

    def _reset_envs(self, idx: np.ndarray, per_env: list[dict]) -> dict[str, Any]:
        """Sample, warm up and observe the sub-envs ``idx``; return their vector info."""
        cfg = self.config
        w = cfg.warmup_periods
        m = idx.shape[0]
        omegas = np.empty((m, w))
        delta = np.empty((m, w))
        for j, i in enumerate(idx):
            rng = self._rng(i)
            omega0, variance = cm.sample_episode(cfg, rng, self.params, per_env[j])
            self._episode_omega0[i] = omega0
            self._variance[i] = variance
            self._sd[i] = float(np.sqrt(variance))
            self._t[i] = 0
            self._omega0[i] = cfg.omega0_at(0, omega0)
            self._omega0_n[i] = cm.omega0_obs(self._omega0[i])
            self._zlen[i] = 0
            self._zpos[i] = 0
            if self._sd[i] > 0.0:
                self._refill(i)
            self._x[i] = 0.0
            self._win[i] = 0.0
            self._a[i] = cfg.neutral_action()
            if w > 0:
                self._draw_one(i, self._a[i].copy(), delta[j], omegas[j])
        xs = np.zeros((m, dyn.N_STATE))
        pts = np.empty((m, w, dyn.N_STATE))
        if w > 0:
            coefs = np.ascontiguousarray(self._coef[idx])
            dyn.advance_batch(xs, omegas, coefs, self._tab, cfg.steps_per_period, pts)
            self._coef[idx] = coefs
        self._x[idx] = xs
        for j, i in enumerate(idx):
            d, period, diverged = cm._post(
                pts[j], self._win[i], self._obs[i], self._a[i], self._omega0_n[i],
                cfg.history, cfg.dispersion_window, cm.MAX_PERIOD, cm.FLOOR, cm.HINT_TOL,
                cm.OBS_CENTER[0], cm.OBS_CENTER[1], cm.OBS_SCALE[0], cm.OBS_SCALE[1],
                self._ratios,
            )
            self._d[i], self._period[i], self._diverged[i] = d, period, diverged
            self._effort[i] = 0.0
            self._dxi[i] = 0.0
            if self._recorders is not None:
                self._recorders[i].start(np.zeros(dyn.N_STATE), pts[j], omegas[j])
        p = cfg.periods_per_step
        mesh = np.full((m, p), np.nan)
        dlast = np.zeros(m)
        if w > 0:
            mesh[:, max(p - w, 0) :] = omegas[:, max(w - p, 0) :]
            dlast = delta[:, -1].copy()
        return self._vector_info(idx, mesh, dlast, state=xs)

    def _refill(self, i: int) -> None:
        """Append a block of normals to sub-env i's Δω stream (compacting the row)."""
        block = cm.noise_block(self._rng(i), self._sd[i])
        rest = self._z[i, self._zpos[i] : self._zlen[i]].copy()
        need = rest.shape[0] + block.shape[0]
        if need > self._z.shape[1]:
            z = np.zeros((self.num_envs, 2 * need))
            z[:, : self._z.shape[1]] = self._z
            self._z = z
        self._z[i, : rest.shape[0]] = rest
        self._z[i, rest.shape[0] : need] = block
        self._zlen[i] = need
        self._zpos[i] = 0

    def _draw_one(self, i: int, a_in: np.ndarray, delta: np.ndarray, omegas: np.ndarray):
        cfg = self.config
        while True:
            status, pos, effort, _, dxi = cm._pre(
                a_in, self._a[i], cfg.mode, self._omega0[i], cfg.max_detuning,
                cfg.max_damping, self._sd[i], self._z[i, : self._zlen[i]],
                int(self._zpos[i]), delta, omegas, self._coef[i], dyn.C_DXI,
            )
            if status == 0:
                self._zpos[i] = pos
                self._effort[i] = effort
                self._dxi[i] = dxi
                return
            self._refill(i)

    def _vector_info(self, idx, mesh, dlast, state=None) -> dict[str, Any]:
        """Vector info of the sub-envs ``idx`` (all keys of the single env's info)."""
        n = self.num_envs
        full = idx.shape[0] == n
        mask = np.ones(n, dtype=np.bool_) if full else np.zeros(n, dtype=np.bool_)
        mask[idx] = True

        def put(values, dtype, shape=()):
            if full:
                return np.array(values, dtype=dtype, copy=True)
            arr = np.zeros((n, *shape), dtype=dtype)
            arr[idx] = values
            return arr

        p = self.config.periods_per_step
        hints = np.full(n, None, dtype=object)
        for i in idx:
            hints[i] = cm.HINTS[self._period[i]]
        mf = put(mesh, np.float64, (p,))
        info = {
            "omega": put(mesh[:, -1], np.float64),
            "mesh_frequencies": mf,
            "delta_omega": put(dlast, np.float64),
            "delta_xi": put(self._dxi[idx], np.float64),
            "dispersion": put(self._d[idx], np.float64),
            "effort": put(self._effort[idx], np.float64),
            "regime_hint": hints,
            "period": put(self._period[idx], np.int64),
            "omega0": put(self._omega0[idx], np.float64),
            "variance": put(self._variance[idx], np.float64),
            "diverged": put(self._diverged[idx], np.bool_),
        }
        if state is not None:
            info["state"] = put(state, np.float64, (dyn.N_STATE,))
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
            ValueError: For a wrong shape or a NaN / infinite action.
        """
        cfg = self.config
        n = self.num_envs
        try:
            self._a_in[:] = actions
        except (ValueError, TypeError):
            raise ValueError(
                f"`actions` must be an array of shape {self.action_space.shape}, "
                f"got {np.shape(actions)!r}."
            ) from None
        pending = self._autoreset_any
        if self.autoreset_mode == AutoresetMode.DISABLED and pending:
            raise ValueError(
                "`step` was called on finished sub-envs with autoreset_mode DISABLED; "
                "reset them first with options={'reset_mask': ...}."
            )
        # NEXT_STEP: the sub-envs that finished last step are reset instead of stepped.
        all_active = not (pending and self.autoreset_mode == AutoresetMode.NEXT_STEP)
        active = self._all if all_active else ~self._autoreset
        t = self._t
        if all_active:
            t += 1
        else:
            t[active] += 1
        if cfg.scenario == "run-up":
            for i in np.flatnonzero(active):
                self._omega0[i] = cfg.omega0_at(int(t[i]), self._episode_omega0[i])
                self._omega0_n[i] = cm.omega0_obs(self._omega0[i])
        rewards = np.empty(n)
        terminated = np.empty(n, dtype=np.bool_)
        truncated = np.empty(n, dtype=np.bool_)
        n_refill, n_done = self._run_step(active, True, rewards, terminated, truncated)
        if n_refill < 0:  # nothing was drawn or advanced: undo the step count
            if all_active:
                t -= 1
            else:
                t[active] -= 1
            raise ValueError(f"`actions` must be finite, got {np.asarray(actions).tolist()!r}.")
        if n_refill:
            # Rare (a noise block lasts NOISE_BLOCK draws): refill these sub-envs' streams
            # in Python, then advance just them.
            refill = self._status != 0
            for i in np.flatnonzero(refill):
                self._refill(i)
                self._draw_one(i, self._a_in[i], self._delta[i], self._omegas[i])
            n_done += self._run_step(refill, False, rewards, terminated, truncated)[1]
        infos = self._step_info()
        if self._recorders is not None:
            for i in np.flatnonzero(active):
                self._recorders[i].push(self._pts[i], self._omegas[i], self._dxi[i])
        done = terminated | truncated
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
                    final_obs[i] = self._obs[i].copy()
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
        return self._obs.copy(), rewards, terminated, truncated, infos

    def _run_step(self, run, do_pre, rewards, terminated, truncated) -> tuple[int, int]:
        """Call the module's `_step_batch` on this env's buffers (see there)."""
        cfg = self.config
        return _step_batch(
            self._a_in, self._a, self._mode, self._omega0, cfg.max_detuning, cfg.max_damping,
            self._sd, self._z, self._zlen, self._zpos, self._delta, self._omegas, self._coef,
            dyn.C_DXI, run, do_pre, self._status, self._effort, self._dxi, self._x, self._tab,
            cfg.steps_per_period, self._pts, self._win, self._obs, self._omega0_n, cfg.history,
            cfg.dispersion_window, cm.MAX_PERIOD, cm.FLOOR, cm.HINT_TOL, cm.OBS_CENTER[0],
            cm.OBS_CENTER[1], cm.OBS_SCALE[0], cm.OBS_SCALE[1], self._d, self._period,
            self._diverged, cfg.effort_weight, self._t, self._limit, rewards, terminated,
            truncated, self._ratios_batch,
        )

    def _step_info(self) -> dict[str, Any]:
        """Vector info of a step of every sub-env (the fast path of `_vector_info`)."""
        n = self.num_envs
        info = {
            "omega": self._omegas[:, -1].copy(),
            "mesh_frequencies": self._omegas.copy(),
            "delta_omega": self._delta[:, -1].copy(),
            "delta_xi": self._dxi.copy(),
            "dispersion": self._d.copy(),
            "effort": self._effort.copy(),
            "regime_hint": _HINTS[self._period],
            "period": self._period.copy(),
            "omega0": self._omega0.copy(),
            "variance": self._variance.copy(),
            "diverged": self._diverged.copy(),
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
                         title=f"HelicalGear-v0 env {i}  ω0={self._omega0[i]:.3f}")
            for i, rec in enumerate(self._recorders)
        )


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
