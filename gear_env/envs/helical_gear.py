"""The Gymnasium env ``gear_env/HelicalGear-v0``: keep a chaotic helical gear periodic."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from gear_env import _validate as v
from gear_env import dynamics as dyn
from gear_env.envs import _common as cm
from gear_env.envs._common import EnvConfig


class HelicalGearEnv(gym.Env):
    r"""A helical gear pair with backlash, friction and a randomly disturbed mesh frequency.

    ## Description

    The plant is the 8-DOF nonlinear helical-gear transmission of MODEL.md (after the
    paper in ``paper/``): six support coordinates of the two gears and the relative mesh
    displacement ``x13`` along the line of action, 14 first-order states,
    nondimensional (displacements in half backlashes, τ = ω_n t). The mesh force has
    backlash ``f(x13)``, the helical contact gives the friction terms μ λ(θ), μ Λ(θ),
    and the transmission error excites ``f_at Ω² cos θ``. Mesh period k runs at
    ``Ω_k = ω + Δω_k`` with ``Δω_k ~ N(0, variance)`` i.i.d. (MODEL.md, "Stochastic mesh
    frequency"). The equation of the mesh coordinate is

        x14' = x4' - x10' - 2(ξ71 + Δξ) x14 - k71 κ(θ) f(x13)
               + f_at Ω² cos(θ + φ) + f_m - μ Λ(θ) (2 ξ72 x14 + k72 κ(θ) f(x13))

    At the default ω0 = 1.2 the gear is chaotic. The agent sees the stroboscopic
    Poincaré points (θ ≡ 0 mod 2π) and acts once per ``periods_per_step`` mesh periods,
    either by detuning the mesh frequency within a small band (speed control) or by
    adding mesh damping Δξ (a semi-active damper), to make the motion periodic. Every
    period is integrated by the one kernel, ``gear_env.dynamics.advance`` (classical RK4,
    ``steps_per_period`` steps per mesh period).

    **Accuracy of ``steps_per_period=128``** (the default; MODEL.md's reference is 256),
    measured against N = 256 without noise, from the zero state: at the periodic
    ω = 0.85 the Poincaré point (x13, x14) after 200 mesh periods differs by at most
    9.4e-7 (1.1e-5 for any state during the transient); on the ω grid 0.46 - 1.6
    (step 0.01, 536 transient periods) the best period of the last 64 points
    (``gear_env.analysis.best_period``) is the same at 115 of 115 grid points.
    ``tests/test_env_accuracy.py`` re-measures both. Halving N doubles the speed.

    ## Action Space

    ``Box(-1, 1, shape=(n,), float32)``; out-of-range values are **clipped** to [-1, 1]
    (NaN or inf raises ``ValueError``).

    | control       | n | index 0                                   | index 1                       |
    |---------------|---|-------------------------------------------|-------------------------------|
    | "frequency"   | 1 | a: ω = ω0 (1 + max_detuning · a)           |                               |
    | "damping"     | 1 | a: Δξ = max_damping · (a + 1) / 2          |                               |
    | "both"        | 2 | a_ω: as "frequency"                       | a_ξ: as "damping"             |

    "No control" is a = 0 for the frequency and a = -1 for the damping action.

    ## Observation Space

    ``Box(low, high, shape=(2K + n + 2,), float32)`` with K = ``history``; every entry is
    clipped into its bounds, so observations stay inside the space even on divergence.

    | index            | observation                                         | min  | max |
    |------------------|-----------------------------------------------------|------|-----|
    | 2j, j = 0..K-1   | (x13_j - 0.75) / 0.5, Poincaré point j (oldest 1st) | -5   | 5   |
    | 2j + 1           | (x14_j - 0.15) / 0.5                                | -5   | 5   |
    | 2K .. 2K + n - 1 | the last (clipped) action                           | -1   | 1   |
    | 2K + n           | ω0 normalised: (ω0 - 1) / 1, clipped                | -1   | 1   |
    | 2K + n + 1       | dispersion D of the last ``dispersion_window`` pts  | 0    | 1   |

    The centre and scale of (x13, x14) were measured with this model over ω = 0.2 - 2.5
    and all three variance levels (``gear_env.envs._common.OBS_CENTER``): normal
    operation reads as |value| ≲ 1.3.

    ## Rewards

    ``r = -min(D, 1) - effort_weight · effort``, where D is
    ``gear_env.analysis.indicators.dispersion`` (its defaults: max_period 16, floor η)
    of the raw (x13, x14) Poincaré points of the last ``dispersion_window`` (32)
    periods: 0 for a period-p orbit (p ≤ 16); at the default noise about 0.05 - 0.1
    for noisy periodic and 0.1 - 0.3 for chaotic motion; never above 0.84 for 32
    points, so the clip at 1 only acts on divergence (D = 1). The effort is the mean squared
    normalised action, u = a for the frequency action and u = (a + 1)/2 ∈ [0, 1] for the
    damping action, so it lies in [0, 1] and no control costs 0. Hence
    ``-1 - effort_weight ≤ r ≤ 0``; 0 is a periodic gear at no control cost.

    ## Starting State

    All 14 states zero at θ = 0 (MODEL.md), then ``warmup_periods`` uncontrolled mesh
    periods at ω0 with the noise on. The first observation is taken after the warm-up.
    Points before the start count as the zero state.

    ## Episode End

    - Truncation: after 256 steps by the ``TimeLimit`` of ``gymnasium.make``.
    - Termination: only on divergence, when a state is non-finite or |x| > 1e3
      (e.g. a very low Ω_k with few RK4 steps). Then ``info["diverged"]`` is True, the
      reward is its minimum and the observation is still finite (clipped).

    ## Info

    ``omega`` (Ω of the step's last period), ``mesh_frequencies`` (Ω_k of all its
    periods), ``delta_omega`` (Δω of the last period), ``delta_xi`` (added damping
    applied), ``dispersion``, ``effort``, ``regime_hint`` ("period-p" or "aperiodic",
    from ``best_period`` with tolerance 0.1), ``period`` (p, 0 if aperiodic), ``omega0``,
    ``variance`` and ``diverged``. ``reset`` also gives ``state``, the 14 states at the
    end of the warm-up; ``env.unwrapped.state`` is always a copy of the current state.
    Together with ``mesh_frequencies`` and ``delta_xi`` they let a twin trajectory be
    re-simulated with ``gear_env.dynamics`` exactly.

    ## Arguments

    - ``control``: "frequency" (default), "damping" or "both".
    - ``omega0``: nominal mesh frequency; a float (default 1.2), a ``(low, high)`` range
      sampled uniformly each episode, or "chaotic": sampled (uniformly over their length)
      from the chaotic and quasi-periodic ω windows that
      ``gear_env.analysis.regime.chaotic_windows`` finds for these parameters (computed
      once per process and cached).
    - ``variance``: Var(Δω); a float (default 0.00522, the paper's middle level) or a list
      to sample from each episode.
    - ``mu`` (0.01) and ``stiffness`` ("constant" or "contact-length"): the model.
    - ``max_detuning`` (0.05): relative frequency band. ``max_damping`` (0.05): largest Δξ.
    - ``periods_per_step`` (1), ``steps_per_period`` (128): mesh periods per agent step
      and RK4 steps per mesh period; both are attributes.
    - ``history`` (8): Poincaré points in the observation. ``warmup_periods`` (200).
    - ``effort_weight`` (0.01), ``dispersion_window`` (32, the analysis' recommended
      window: two repetitions of the longest period 16).
    - ``scenario``: "constant" (default) or "run-up": ω0 then ramps linearly from
      ``run_up[0]`` to ``run_up[1]`` (default 0.5 → 1.6, the paper's sweep; a
      decreasing pair is a coast-down) over ``run_up_steps`` (256) steps and stays
      there; the warm-up runs at ``run_up[0]`` and ``omega0`` is not used.
    - ``render_mode``: None, "rgb_array" or "human".

    ``reset(seed=..., options={"omega0": w, "variance": s})`` fixes ω0 and/or the
    variance for one episode. All randomness (episode sampling and the Δω stream) comes
    from ``self.np_random``, so a seed reproduces an episode bit for bit.

    ## Version History

    - v0: initial version (MODEL.md as of this release).

    ## Example

    >>> import gymnasium as gym
    >>> import gear_env
    >>> env = gym.make("gear_env/HelicalGear-v0")
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, obs.dtype
    ((19,), dtype('float32'))
    >>> obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    >>> -1.1 <= reward <= 0.0, terminated
    (True, False)
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 15}

    def __init__(
        self,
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
        if render_mode is not None:
            v.choice("render_mode", render_mode, self.metadata["render_modes"])
        self.render_mode = render_mode
        self.config = cfg
        self.params = cfg.params()
        self.periods_per_step = cfg.periods_per_step
        self.steps_per_period = cfg.steps_per_period
        self._mode = cfg.mode
        self.action_space = spaces.Box(-1.0, 1.0, shape=(cfg.n_act,), dtype=np.float32)
        low, high = cfg.observation_bounds()
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        if isinstance(cfg.omega0, str):
            for s2 in cfg.variance:  # fail at construction, not at the first reset
                cm.chaotic_windows_cached(self.params, s2, cfg.steps_per_period)

        # Preallocated buffers: the hot path allocates nothing but the info dict.
        p = cfg.periods_per_step
        self._tab = dyn.mesh_tables(self.params, cfg.steps_per_period)
        self._coef = self.params.pack()
        self._x = np.zeros(dyn.N_STATE)
        self._pts = np.empty((p, dyn.N_STATE))
        self._omegas = np.empty(p)
        self._delta = np.empty(p)
        self._a_in = np.empty(cfg.n_act)
        self._a = cfg.neutral_action()
        self._win = np.zeros((cfg.buffer_len, 2))
        self._obs = np.zeros(cfg.obs_dim, dtype=np.float32)
        self._ratios = np.zeros(cm.MAX_PERIOD)
        self._z = np.zeros(0)
        self._zpos = 0
        self._sd = 0.0
        self._omega0 = 1.0
        self._episode_omega0 = 1.0
        self._variance = 0.0
        self._t = 0
        self._recorder = None
        self._viewer = None
        if render_mode is not None:
            from gear_env.envs.rendering import RenderRecorder

            self._recorder = RenderRecorder()

    # ------------------------------------------------------------------------------
    @property
    def state(self) -> np.ndarray:
        """A copy of the current 14-vector state (MODEL.md order, 0-based)."""
        return self._x.copy()

    @property
    def omega0(self) -> float:
        """ω0 in force at the current step."""
        return self._omega0

    @property
    def variance(self) -> float:
        """Var(Δω) of the current episode."""
        return self._variance

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode: sample ω0 and the variance, warm up, observe.

        Args:
            seed: Seeds ``self.np_random`` (Gymnasium semantics).
            options: ``{"omega0": ..., "variance": ...}`` to fix either for this episode.

        Returns:
            The first observation and the info dict (with ``state``).
        """
        super().reset(seed=seed)
        cfg = self.config
        rng = self.np_random
        omega0, variance = cm.sample_episode(cfg, rng, self.params, options)
        self._episode_omega0 = omega0
        self._variance = variance
        self._sd = float(np.sqrt(variance))
        self._t = 0
        self._omega0 = cfg.omega0_at(0, omega0)
        self._z = cm.noise_block(rng, self._sd) if self._sd > 0.0 else np.zeros(0)
        self._zpos = 0
        self._x[:] = 0.0
        self._win[:] = 0.0
        self._a = cfg.neutral_action()
        p = cfg.periods_per_step
        w = cfg.warmup_periods
        pts = np.empty((w, dyn.N_STATE))
        omegas = np.empty(w)
        delta = np.empty(w)
        if w > 0:
            self._draw(self._a.copy(), self._omega0, delta, omegas)
            dyn.advance(self._x, omegas, self._coef, self._tab, cfg.steps_per_period, pts)
        d, period, diverged = cm._post(
            pts, self._win, self._obs, self._a, cm.omega0_obs(self._omega0),
            cfg.history, cfg.dispersion_window, cm.MAX_PERIOD, cm.FLOOR, cm.HINT_TOL,
            cm.OBS_CENTER[0], cm.OBS_CENTER[1], cm.OBS_SCALE[0], cm.OBS_SCALE[1],
            self._ratios,
        )
        mesh = np.full(p, np.nan)
        mesh[max(p - w, 0) :] = omegas[max(w - p, 0) :]
        info = {
            "omega": float(omegas[-1]) if w else self._omega0,
            "mesh_frequencies": mesh,
            "delta_omega": float(delta[-1]) if w else 0.0,
            "delta_xi": 0.0,
            "dispersion": float(d),
            "effort": 0.0,
            "regime_hint": cm.hint(period),
            "period": int(period),
            "omega0": self._omega0,
            "variance": variance,
            "diverged": bool(diverged),
            "state": self._x.copy(),
        }
        if self._recorder is not None:
            self._recorder.start(np.zeros(dyn.N_STATE), pts, omegas)
            if self.render_mode == "human":
                self.render()
        return self._obs.copy(), info

    def _draw(self, a_in, omega0, delta, omegas) -> tuple[float, float, float]:
        """Map the action and draw Δω for ``len(omegas)`` periods; refill the stream."""
        cfg = self.config
        while True:
            status, pos, effort, omega_cmd, dxi = cm._pre(
                a_in, self._a, self._mode, omega0, cfg.max_detuning, cfg.max_damping,
                self._sd, self._z, self._zpos, delta, omegas, self._coef, dyn.C_DXI,
            )
            if status == 0:
                self._zpos = pos
                return effort, omega_cmd, dxi
            if status == 1:
                raise ValueError(
                    f"`action` must be finite, got {np.asarray(a_in).tolist()!r}."
                )
            self._z = np.concatenate([self._z[self._zpos :], cm.noise_block(self.np_random, self._sd)])
            self._zpos = 0

    def step(self, action) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Advance ``periods_per_step`` mesh periods under ``action``.

        Args:
            action: Array of shape ``action_space.shape``; clipped to [-1, 1].

        Returns:
            ``(observation, reward, terminated, truncated, info)``.

        Raises:
            ValueError: If the action has the wrong shape or is NaN / infinite.
        """
        cfg = self.config
        a_in = self._a_in
        try:
            a_in[:] = action
        except (ValueError, TypeError):
            raise ValueError(
                f"`action` must be an array of shape {self.action_space.shape} with "
                f"values in [-1, 1], got {action!r}."
            ) from None
        self._t += 1
        if cfg.scenario == "run-up":
            self._omega0 = cfg.omega0_at(self._t, self._episode_omega0)
        try:
            effort, _, dxi = self._draw(a_in, self._omega0, self._delta, self._omegas)
        except ValueError:
            self._t -= 1
            raise
        dyn.advance(self._x, self._omegas, self._coef, self._tab, cfg.steps_per_period, self._pts)
        d, period, diverged = cm._post(
            self._pts, self._win, self._obs, self._a, cm.omega0_obs(self._omega0),
            cfg.history, cfg.dispersion_window, cm.MAX_PERIOD, cm.FLOOR, cm.HINT_TOL,
            cm.OBS_CENTER[0], cm.OBS_CENTER[1], cm.OBS_SCALE[0], cm.OBS_SCALE[1],
            self._ratios,
        )
        reward = -d - cfg.effort_weight * effort
        info = {
            "omega": float(self._omegas[-1]),
            "mesh_frequencies": self._omegas.copy(),
            "delta_omega": float(self._delta[-1]),
            "delta_xi": dxi,
            "dispersion": d,
            "effort": effort,
            "regime_hint": cm.HINTS[period],
            "period": period,
            "omega0": self._omega0,
            "variance": self._variance,
            "diverged": diverged,
        }
        if self._recorder is not None:
            self._recorder.push(self._pts, self._omegas, dxi)
            if self.render_mode == "human":
                self.render()
        return self._obs.copy(), reward, diverged, False, info

    def render(self) -> np.ndarray | None:
        """Draw the Poincaré map and the x13 time history.

        Returns:
            An (H, W, 3) uint8 frame for "rgb_array"; None for "human" (shown in a
            window) and when no render mode is set.
        """
        if self.render_mode is None:
            gym.logger.warn(
                "Calling render without a render mode; pass render_mode='rgb_array' "
                "or 'human' to the constructor."
            )
            return None
        from gear_env.envs.rendering import HumanViewer, render_frame

        title = (
            f"HelicalGear-v0  ω0={self._omega0:.3f}  variance={self._variance:g}  "
            f"control={self.config.control}"
        )
        frame = render_frame(self._recorder, self.params, self.steps_per_period, title=title)
        if self.render_mode == "rgb_array":
            return frame
        if self._viewer is None:
            self._viewer = HumanViewer(self.metadata["render_fps"])
        self._viewer.show(frame)
        return None

    def close(self) -> None:
        """Close the render window, if any."""
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
