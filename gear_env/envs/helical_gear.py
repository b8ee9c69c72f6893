"""The Gymnasium env ``gear_env/HelicalGear-v0``: keep a chaotic helical gear periodic."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.error import ResetNeeded

from gear_env import _validate as v
from gear_env import dynamics as dyn
from gear_env.envs.config import EnvConfig
from gear_env.envs.episodes import chaotic_windows_cached
from gear_env.envs.state import Core, CoreAccess, EnvState
from gear_env.envs.step import REWARDS
from gear_env.params import ModelParams


class HelicalGearEnv(CoreAccess, gym.Env):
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
    | 2K + n           | ω0 normalised: (ω0 - 1) / 1 (ω0 ≤ 2 is accepted)    | -1   | 1   |
    | 2K + n + 1       | dispersion D of the last ``dispersion_window`` pts  | 0    | 1   |

    The centre and scale of (x13, x14) were measured with this model over ω = 0.2 - 2.5
    and all three variance levels (``gear_env.envs.config.OBS_CENTER``): normal
    operation reads as |value| ≲ 1.3.

    With ``observe="x13"`` (a transmission-error sensor) the observation is
    ``Box(low, high, shape=(K + n + 1,), float32)``: no x14 and no D.

    | index        | observation ("x13")                                      | min | max |
    |--------------|----------------------------------------------------------|-----|-----|
    | j = 0..K-1   | (x13_j + ε_j - 0.75) / 0.5, reading j (oldest first)     | -5  | 5   |
    | K .. K+n-1   | the last applied action (after ``rate_limit``)           | -1  | 1   |
    | K + n        | ω0 normalised, as above                                  | -1  | 1   |

    ε_j ~ N(0, ``sensor_noise``²) in half-backlash units, drawn once per reading from a
    generator of its own (seeded from ``np_random`` at reset), so the plant's
    trajectory does not depend on ``sensor_noise``.

    With ``observe_plant=True`` (CARL's "visible" context) the episode's ``plant=`` draws
    follow, one entry per key in the order μ, xi_scale, f_at, stiffness, each in [-1, 1]:
    a range (lo, hi) maps its draw to 2 (x − lo)/(hi − lo) − 1 and the stiffness mode r of
    m to 2 r/(m − 1) − 1 (``gear_env.envs.episodes.plant_observation``). They are set at
    reset and constant over the episode; only the observation grows, the trajectory is
    the same as with ``observe_plant=False``.

    ## Rewards

    ``reward="dispersion"`` (default): ``r = -min(D, 1) - effort_weight · effort``, where D is
    ``gear_env.analysis.indicators.dispersion`` (its defaults: max_period 16, floor η)
    of the raw (x13, x14) Poincaré points of the last ``dispersion_window`` (32)
    periods: 0 for a period-p orbit (p ≤ 16); at the default noise about 0.05 - 0.1
    for noisy periodic and 0.1 - 0.3 for chaotic motion; never above 0.84 for 32
    points, so the clip at 1 only acts on divergence (D = 1). The effort is the mean squared
    normalised action, u = a for the frequency action and u = (a + 1)/2 ∈ [0, 1] for the
    damping action, so it lies in [0, 1] and no control costs 0. Hence
    ``-1 - effort_weight ≤ r ≤ 0``; 0 is a periodic gear at no control cost.

    ``reward="lyapunov"`` (**privileged**: it uses the simulator's state, which no real
    sensor gives; for training only, evaluation scores closed-loop exponents):
    ``r - lyapunov_weight · clip(log(|y - x| / 1e-8), -2, 2)``, where a twin
    ``y = x + 1e-8 (1, ..., 1)/√14`` (set at reset) is advanced under the same Ω_k and
    Δξ and renormalised to 1e-8 after every step (Benettin), so the return is the
    dispersion return minus ``lyapunov_weight`` · λ · elapsed τ. It is
    ``agents.rewards.LyapunovReward`` (the SB3 wrapper) as an env option, for any
    client; ``-1 - effort_weight - 2 lyapunov_weight ≤ r ≤ 2 lyapunov_weight``.

    ``reward="return"`` (**observation-only**: a dense training signal from what the
    agent observes): ``r = -R - effort_weight · effort`` with the period-p return residual

        R = min_{p = 1 .. p_max} || z_t - z_{t-p} ||_2,   p_max = min(8, K + P - 1)

    (8 at the defaults), where z_j is Poincaré point j in the observation's scaling,
    exactly as the observation holds it: ((x13 - 0.75) / 0.5, (x14 - 0.15) / 0.5), each
    clipped to ±5 and rounded to float32; with ``observe="x13"`` the one coordinate
    (x13 + ε - 0.75) / 0.5 of the noisy reading. The points compared are those of the
    agent's last two observations (the newest K + P), so it needs
    ``periods_per_step ≤ history``. R = 0 on a period-p orbit, p ≤ 8 (the newest point
    repeats one seen p steps back), R > 0 otherwise; R ≤ 10 √2 (10 for "x13"), so
    ``-10√2 - effort_weight ≤ r ≤ 0``. No state of its own: the window and the sensor
    noise of the readings (``EnvState.win``, ``snoise``) carry it across get/set_state.

    ## Starting State

    All 14 states zero at θ = 0 (MODEL.md), then ``warmup_periods`` uncontrolled mesh
    periods at ω0 with the noise on (at least ``periods_per_step``, so that the first
    info describes real periods). The first observation is taken after the warm-up.
    Window points before the start count as the zero state.

    ## Episode End

    - Truncation: after 256 steps by the ``TimeLimit`` of ``gymnasium.make``.
    - Termination: only on divergence, when a state is non-finite or |x| > 1e3
      (e.g. a very low Ω_k with few RK4 steps). Then ``info["diverged"]`` is True, the
      reward is its minimum and the observation is still finite (clipped).

    ## Info

    The same keys at reset and on every step, each a number, a boolean or a float64
    array: ``omega`` (Ω of the step's last period), ``mesh_frequencies`` (Ω_k of all its
    periods; at reset the last ``periods_per_step`` warm-up periods), ``delta_omega``
    (Δω of the last period), ``delta_xi`` (added damping applied), ``dispersion``,
    ``effort``, ``lyapunov_rate`` (the clipped twin rate of ``reward="lyapunov"``, else
    0), ``period`` (p of ``best_period`` with tolerance 0.1 where D <= 0.1, 0 if
    aperiodic), ``omega0``, ``variance``, ``diverged`` and ``state`` (the 14 states at
    the end of the step). ``state``, ``mesh_frequencies`` and ``delta_xi`` let a twin
    trajectory be re-simulated with ``gear_env.dynamics`` exactly.

    ## State

    ``env.unwrapped.get_state()`` returns an :class:`~gear_env.envs.state.EnvState`
    (a deep copy of everything that fixes the episode's future: the 14 states, the
    window of Poincaré points, the last action, the Δω stream read ahead and its
    generator, the step counter, the episode's ω0, variance and packed model
    coefficients); ``set_state(s)`` continues from it, in this env or in another one
    built with the same arguments (even never reset). ``copy.deepcopy(env)`` is an
    independent twin with the same future. ``env.unwrapped.record_kpis = True`` makes
    the steps accumulate physical KPIs (``kpis()``: ``dte_rms``, ``contact_loss``,
    ``backside_impacts``, ``peak_mesh_force``) over every RK4 step, bit-identically.

    ## Arguments

    - ``control``: "frequency" (default), "damping" or "both".
    - ``omega0``: nominal mesh frequency; a float (default 1.2), a ``(low, high)`` range
      sampled uniformly each episode, or "chaotic": sampled (uniformly over their length)
      from the chaotic and quasi-periodic ω windows that
      ``gear_env.analysis.regime.chaotic_windows`` finds for these parameters (computed
      once per process and cached).
    - ``variance``: Var(Δω); a float (default 0.00522, the paper's middle level) or a list
      to sample from each episode.
    - ``model``: the named model, "default" (MODEL.md, for control work) or "printed"
      (the paper's equations as printed with the contact-length stiffness, to compare
      with the paper; ``gear_env.params.ModelParams.preset``). ``mu`` (0.01) and
      ``stiffness`` ("constant" or "contact-length"; default: the model's) set those
      fields of it.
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
    - ``noise``: how Δω enters Ω = ω_cmd + Δω (``gear_env.noise``): "iid-period"
      (default, the paper's: one N(0, variance) draw per mesh period), "iid-step" (one
      draw per RK4 step; ``info["mesh_frequencies"]`` then holds each period's effective
      Ω = 2π / its duration and ``get_state().omegas_step`` the step Ω's) or "ou" (an
      Ornstein–Uhlenbeck fluctuation of stationary variance ``variance`` and correlation
      time ``noise_tau`` mesh periods, started stationary at reset and carried across
      steps). ``noise_tau`` (None) is required by "ou" and refused otherwise. Each equals
      ``gear_env.noise.draw_delta_omega(np_random, ...)`` with the same ``noise=``.
    - ``scenario="profile"`` with ``profile=((step, ω0), ...)``: ω0 follows the
      piecewise-linear knots (steps increasing from 0; held after the last knot);
      "run-up" is the two-knot profile ((0, run_up[0]), (run_up_steps, run_up[1])),
      computed by the same code bit for bit.
    - ``plant``: None (default) or a dict of an unknown plant drawn per episode and
      hidden from the agent: ``{"mu": (lo, hi), "xi_scale": (lo, hi), "f_at": (lo, hi),
      "stiffness": ("constant", "contact-length")}`` (any subset). Drawn from
      ``np_random`` after ω0 in this order: μ, xi_scale (a factor on every ξ_i1, ξ_i2),
      f_at (uniform) and the stiffness mode (equally likely); they are written into
      ``EnvState.coef`` / ``tab_index`` and ``env.unwrapped.episode_params`` returns them
      (not in info; in the observation only with ``observe_plant``).
    - ``observe``: "full" (default) or "x13" (see Observation Space); ``sensor_noise``
      (0): σ of the x13 sensor in half backlashes.
    - ``rate_limit``: None (default) or r > 0: the applied action moves at most r per
      step towards the commanded (clipped) one; the effort and the observation use
      the applied action.
    - ``observe_plant``: False (default) or True: append the drawn plant to the
      observation (see Observation Space; needs ``plant``).
    - ``reward``: "dispersion" (default), "lyapunov" (privileged) or "return"
      (observation-only), see Rewards; ``lyapunov_weight`` (1).
    - ``render_mode``: None, "rgb_array" or "human".

    Operating values are refused at construction outside the range where the model is
    integrable: ω0 (and ``run_up``) in [2π · 1.44 / (2√2 N), 2] (RK4 stability on the
    fastest linear mode, 0.025 at N = 128; 2 keeps the observed ω0 one-to-one),
    ``mu`` ≤ 5, ``max_damping`` ≤ 20, ``variance`` ≤ 1 (measured integrable), at most
    1e5 ``periods_per_step`` / ``warmup_periods`` and 65536 ``steps_per_period``.

    ``reset(seed=..., options={"omega0": w, "variance": s})`` fixes ω0 and/or the
    variance for one episode. All randomness (episode sampling and the Δω stream) comes
    from ``self.np_random``, so a seed reproduces an episode bit for bit.

    ## Version History

    - v0: initial version (MODEL.md as of this release). Later changes that keep every
      trajectory, observation and reward of the default configuration bit-identical:
      ``info["regime_hint"]`` (a string) was replaced by the integer ``info["period"]``
      (already present; ``period == 0`` is "aperiodic"), ``info`` has the same keys at
      reset and step (``state`` and ``lyapunov_rate`` on every step; reset's
      ``mesh_frequencies`` holds real warm-up periods instead of NaN padding); the
      ``reward=`` option, get/set_state and the KPIs were added; out-of-range operating
      values, ``warmup_periods < periods_per_step`` and stepping before ``reset``
      (``gymnasium.error.ResetNeeded``) are now refused. A client that read
      ``info["regime_hint"]`` must read ``info["period"]``. The ``noise=`` /
      ``noise_tau=`` options (default "iid-period", the previous behaviour) were added;
      ``EnvState`` gained ``prev`` and ``omegas_step``. The options ``profile``,
      ``plant``, ``observe``/``sensor_noise`` and ``rate_limit`` (the task suite's,
      ``gear_env.suite``) were added, with ``EnvState`` fields ``plant``, ``srng`` and
      ``snoise``; at their defaults nothing changes. ``observe_plant`` (default False:
      nothing changes) appends the drawn plant to the observation. ``reward="return"``
      (the observation-only return residual) was added; the default reward is unchanged.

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
        render_mode: str | None = None,
    ) -> None:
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
        reward = v.choice("reward", reward, REWARDS)
        lyapunov_weight = v.nonnegative("lyapunov_weight", lyapunov_weight)
        if render_mode is not None:
            v.choice("render_mode", render_mode, self.metadata["render_modes"])
        self.render_mode = render_mode
        self.config = cfg
        self.reward = reward
        self.lyapunov_weight = lyapunov_weight
        self.params = cfg.params()
        self.periods_per_step = cfg.periods_per_step
        self.steps_per_period = cfg.steps_per_period
        self.action_space = spaces.Box(-1.0, 1.0, shape=(cfg.n_act,), dtype=np.float32)
        low, high = cfg.observation_bounds()
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        if isinstance(cfg.omega0, str):
            for s2 in cfg.variance:  # fail at construction, not at the first reset
                chaotic_windows_cached(self.params, s2, cfg.steps_per_period)
        # A batch of one on the shared step core; TimeLimit truncates, not the core.
        self._core = Core(cfg, 1, self.params, reward=reward,
                             lyapunov_weight=lyapunov_weight,
                             limit=np.iinfo(np.int64).max, parallel=False)
        self._run = np.ones(1, dtype=np.bool_)
        self._rewards = np.zeros(1)
        self._terminated = np.zeros(1, dtype=np.bool_)
        self._truncated = np.zeros(1, dtype=np.bool_)
        self._recorder = None
        self._viewer = None
        if render_mode is not None:
            from gear_env.envs.rendering import RenderRecorder

            self._recorder = RenderRecorder()

    # ------------------------------------------------------------------------------
    @property
    def state(self) -> np.ndarray:
        """A copy of the current 14-vector state (MODEL.md order, 0-based)."""
        return self._core.state.x[0].copy()

    @property
    def omega0(self) -> float:
        """ω0 in force at the current step."""
        return float(self._core.state.omega0[0])

    @property
    def variance(self) -> float:
        """Var(Δω) of the current episode."""
        return float(self._core.state.variance[0])

    @property
    def episode_params(self) -> ModelParams:
        """The current episode's model (the ``plant=`` draws; hidden from the agent)."""
        return self._core.episode_params(0)

    def kpis(self) -> dict[str, float]:
        """The physical KPIs of the periods stepped since reset while ``record_kpis``.

        ``dte_rms``, ``contact_loss``, ``backside_impacts``, ``peak_mesh_force``: see
        :meth:`gear_env.envs.state.Core.kpis`.
        """
        return self._core.kpis(0)

    def set_state(self, state: EnvState) -> None:
        """Continue from ``state`` (copied); the generator becomes the state's own.

        Raises:
            ValueError: If ``state`` is not an EnvState of this env's layout.
        """
        self._core.install(state)
        if state.started[0]:
            self._np_random = self._core.state.rng[0]

    def _info(self, reset: bool) -> dict[str, Any]:
        s = self._core.state
        info = {
            "omega": float(s.omegas[0, -1]),
            "mesh_frequencies": s.omegas[0].copy(),
            "delta_omega": float(s.delta[0, -1]),
            "delta_xi": float(s.dxi[0]),
            "dispersion": float(s.d[0]),
            "effort": float(s.effort[0]),
            "lyapunov_rate": float(s.rate[0]),
            "period": int(s.period[0]),
            "omega0": float(s.omega0[0]),
            "variance": float(s.variance[0]),
            "diverged": bool(s.diverged[0]),
            "state": s.x[0].copy(),
        }
        return info

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode: sample ω0 and the variance, warm up, observe.

        Args:
            seed: Seeds ``self.np_random`` (Gymnasium semantics).
            options: ``{"omega0": ..., "variance": ...}`` to fix either for this episode.

        Returns:
            The first observation and the info dict.
        """
        super().reset(seed=seed)
        pts, omegas, _ = self._core.reset(np.zeros(1, dtype=np.int64), [self.np_random],
                                          [options])
        if self._recorder is not None:
            self._recorder.start(np.zeros(dyn.N_STATE), pts[0], omegas[0])
            if self.render_mode == "human":
                self.render()
        return self._core.state.obs[0].copy(), self._info(True)

    def step(self, action) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Advance ``periods_per_step`` mesh periods under ``action``.

        Args:
            action: Array of shape ``action_space.shape``; clipped to [-1, 1].

        Returns:
            ``(observation, reward, terminated, truncated, info)``.

        Raises:
            gymnasium.error.ResetNeeded: Before the first ``reset``.
            ValueError: If the action has the wrong shape or is NaN / infinite.
        """
        core = self._core
        if not core.state.started[0]:
            raise ResetNeeded("Cannot call env.step() before calling env.reset()")
        try:
            core.a_in[0] = action
        except (ValueError, TypeError):
            raise ValueError(
                f"`action` must be an array of shape {self.action_space.shape} with "
                f"values in [-1, 1], got {action!r}."
            ) from None
        core.step(self._run, self._rewards, self._terminated, self._truncated)
        s = core.state
        if self._recorder is not None:
            self._recorder.push(core.pts[0], s.omegas[0], float(s.dxi[0]))
            if self.render_mode == "human":
                self.render()
        diverged = bool(s.diverged[0])
        return (s.obs[0].copy(), float(self._rewards[0]), diverged, False,
                self._info(False))

    def render(self) -> np.ndarray | None:
        """Draw the Poincaré map and the x13 time history.

        Returns:
            An (H, W, 3) uint8 frame for "rgb_array"; None for "human" (drawn into a
            matplotlib window, ``self.viewer``) and when no render mode is set.
        """
        if self.render_mode is None:
            gym.logger.warn(
                "Calling render without a render mode; pass render_mode='rgb_array' "
                "or 'human' to the constructor."
            )
            return None
        from gear_env.envs.rendering import HumanViewer, render_frame

        title = (
            f"HelicalGear-v0  ω0={self.omega0:.3f}  variance={self.variance:g}  "
            f"control={self.config.control}"
        )
        frame = render_frame(self._recorder, self.params, self.steps_per_period, title=title)
        if self.render_mode == "rgb_array":
            return frame
        if self._viewer is None:
            self._viewer = HumanViewer(self.metadata["render_fps"])
        self._viewer.show(frame)
        return None

    @property
    def viewer(self):
        """The "human" render window (None before the first frame)."""
        return self._viewer

    def __deepcopy__(self, memo):
        """An independent twin with the same future (the render window is not copied)."""
        import copy

        cls = type(self)
        twin = cls.__new__(cls)
        memo[id(self)] = twin
        for key, value in self.__dict__.items():
            setattr(twin, key, None if key == "_viewer" else copy.deepcopy(value, memo))
        return twin

    def close(self) -> None:
        """Close the render window, if any."""
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
