"""The Gymnasium envs ``gear_env/TwoStage-v0``: keep a chaotic two-stage helical train periodic.

:class:`TwoStageEnv` (single) and :class:`TwoStageVectorEnv` (native vector). They are
the single pair's env classes over a :class:`~gear_env.envs.twostage_state.TwoStageCore`:
reset, step, seeding, ``get_state``/``set_state``, ``info`` and (vector) autoreset are
``HelicalGearEnv``'s and ``HelicalGearVectorEnv``'s code, unchanged; only the
constructor (validation, spaces, the core) is here.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces
from gymnasium.error import DependencyNotInstalled
from gymnasium.vector.utils import batch_space

from gear_env._compat import FALLBACK_NOTE, GYMNASIUM_VERSION, NATIVE_VECTOR, AutoresetMode
from gear_env.envs.helical_gear import HelicalGearEnv
from gear_env.envs.twostage_state import TwoStageConfig, TwoStageCore, TwoStageState
from gear_env.envs.vector import HelicalGearVectorEnv, vector_options
from gear_env.train_params import TwoStageParams

TWO_STAGE_ID = "gear_env/TwoStage-v0"


def _config(**kw) -> TwoStageConfig:
    return TwoStageConfig.build_two_stage(**kw)


class TwoStageEnv(HelicalGearEnv):
    r"""A two-stage helical gear train with backlash on both meshes and a noisy input speed.

    ## Description

    The plant is the two-stage train of MODEL.md, "Two-stage train"
    (:class:`gear_env.train_params.TwoStageParams`): gear 1 (input) meshes gear 2, gears
    2 and 3 sit on a torsionally flexible intermediate shaft, gear 3 meshes gear 4. Each
    mesh is the single pair's model with its own backlash, stiffness, friction and
    transmission error; 30 states in stage 1's units (x_a = mesh-1 DTE at index 12, x_b =
    mesh-2 DTE at 26, the shaft twist at 28). The input mesh frequency is
    ``Ω1 = ω + Δω_k`` per stage-1 mesh period, ``Δω_k ~ N(0, variance)`` (the noise on
    the input speed: both meshes carry it, Ω2 = (z3/z2) Ω1 exactly). The agent sees the
    Poincaré points of both meshes strobed at the **common period** (q = 5 stage-1 =
    p = 2 stage-2 mesh periods by default) and acts once per ``periods_per_step``
    common periods. Every period is integrated by the one two-stage kernel,
    ``gear_env.train_dynamics.advance_nb`` (RK4, ``steps_per_period`` steps per stage-1
    mesh period). At the default ω0 = 1.2 the train is chaotic (closed-loop-free λ ≈
    +0.023 per unit τ at variance 0, N = 128, measured over 200 common periods).

    ## Action Space

    ``Box(-1, 1, shape=(n,), float32)``; clipped to [-1, 1] (NaN or inf raises
    ``ValueError``), exactly as ``HelicalGear-v0``:

    | control       | n | index 0                                       | index 1            |
    |---------------|---|-----------------------------------------------|--------------------|
    | "frequency"   | 1 | a: input speed ω = ω0 (1 + max_detuning · a)   |                    |
    | "damping"     | 1 | a: Δξ = max_damping · (a + 1) / 2 on mesh ``damped_mesh`` |         |
    | "both"        | 2 | a_ω: as "frequency"                           | a_ξ: as "damping"  |

    Δξ is an added damping ratio of the damped mesh in that mesh's own units (for mesh 2:
    of stage 2's nondimensionalisation; the kernel reads ω_r Δξ in stage-1 units).
    "No control" is a = 0 (frequency) and a = -1 (damping).

    ## Observation Space

    ``Box(low, high, shape=(4K + n + 2,), float32)``, K = ``history``:

    | index              | observation                                        | min | max |
    |--------------------|----------------------------------------------------|-----|-----|
    | 4j, j = 0..K-1     | (x_a,j - 0.75) / 0.5, common-period point j (oldest first) | -5 | 5 |
    | 4j + 1             | (x_a',j - 0.15) / 0.5                              | -5  | 5   |
    | 4j + 2             | (x_b,j - 1.25) / 0.5                               | -5  | 5   |
    | 4j + 3             | (x_b',j - 0.15) / 0.5                              | -5  | 5   |
    | 4K .. 4K + n - 1   | the last (clipped) action                          | -1  | 1   |
    | 4K + n             | ω0 normalised: (ω0 - 1) / 1                        | -1  | 1   |
    | 4K + n + 1         | the train's dispersion D                           | 0   | 1   |

    (``gear_env.envs.twostage_step.TS_OBS_CENTER``: measured ranges over ω = 0.5 - 1.62.)

    ## Rewards

    ``r = -min(D, 1) - effort_weight · effort``. D combines the two meshes lag by lag:
    with R_a(p), R_b(p) the single env's lag ratios of mesh 1's (x_a, x_a') and mesh 2's
    (x_b, x_b') points over the last ``dispersion_window`` common periods,
    ``D = min_p max(R_a(p), R_b(p))`` (p = 1..16): 0 exactly on a period-p orbit of the
    train, and the single env's D for one mesh alone. The effort is the single env's.
    Hence ``-1 - effort_weight ≤ r ≤ 0``.

    ## Starting State, Episode End, Info, State

    All 30 states zero at θ1 = 0, then ``warmup_periods`` uncontrolled common periods.
    Truncation after 256 steps (``gymnasium.make``'s TimeLimit); termination only on
    divergence (a state non-finite or |x| > 1e3). ``info`` has the single env's keys:
    ``mesh_frequencies`` holds the Ω1 of the step's P q stage-1 periods, ``delta_xi`` the
    damped mesh's Δξ, ``state`` the 30 states, ``lyapunov_rate`` is always 0.
    ``env.unwrapped.get_state()`` returns a
    :class:`~gear_env.envs.twostage_state.TwoStageState` (a deep copy of everything that
    fixes the future: states, window, last action, Δω stream and generator, counters,
    coefficients); ``set_state`` continues from it; ``copy.deepcopy(env)`` is a twin.

    ## Arguments

    ``control`` ("frequency" | "damping" | "both"), ``damped_mesh`` (1 | 2: the mesh the
    damping action acts on), ``omega0`` (1.2, or a (low, high) range), ``variance``
    (0.00522, or a list), ``max_detuning`` (0.05), ``max_damping`` (0.05),
    ``periods_per_step`` (1 common period), ``steps_per_period`` (128 per stage-1
    mesh period), ``history`` (8), ``warmup_periods`` (100 common periods = 500 stage-1
    periods), ``effort_weight`` (0.01), ``dispersion_window`` (32), ``noise``
    ("iid-period" | "ou"), ``noise_tau``, ``params`` (a ``TwoStageParams``, default the
    documented train). Validation and bounds are ``HelicalGear-v0``'s
    (``EnvConfig.build``); ``render_mode`` must be None (no renderer for the train yet).

    ## Version History

    - v0: initial version.

    ## Example

    >>> import gymnasium as gym
    >>> import gear_env
    >>> env = gym.make("gear_env/TwoStage-v0", warmup_periods=10)
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, info["state"].shape
    ((35,), (30,))
    """

    metadata = {"render_modes": [], "render_fps": 15}

    def __init__(
        self,
        *,
        control: str = "frequency",
        damped_mesh: int = 1,
        omega0: float | tuple[float, float] = 1.2,
        variance: float | list[float] = 0.00522,
        max_detuning: float = 0.05,
        max_damping: float = 0.05,
        periods_per_step: int = 1,
        steps_per_period: int = 128,
        history: int = 8,
        warmup_periods: int = 100,
        effort_weight: float = 0.01,
        dispersion_window: int = 32,
        noise: str = "iid-period",
        noise_tau: float | None = None,
        params: TwoStageParams | None = None,
        render_mode: str | None = None,
    ) -> None:
        cfg = _config(control=control, omega0=omega0, variance=variance,
                      max_detuning=max_detuning, max_damping=max_damping,
                      damped_mesh=damped_mesh, periods_per_step=periods_per_step,
                      steps_per_period=steps_per_period, history=history,
                      warmup_periods=warmup_periods, effort_weight=effort_weight,
                      dispersion_window=dispersion_window, noise=noise, noise_tau=noise_tau,
                      params=params)
        if render_mode is not None:
            raise ValueError(f"`render_mode` must be None (the two-stage env has no "
                             f"renderer), got {render_mode!r}.")
        self.render_mode = None
        self.config = cfg
        self.reward = "dispersion"
        self.lyapunov_weight = 0.0
        self.params = cfg.train
        self.periods_per_step = cfg.periods_per_step
        self.steps_per_period = cfg.steps_per_period
        self.action_space = spaces.Box(-1.0, 1.0, shape=(cfg.n_act,), dtype=np.float32)
        low, high = cfg.observation_bounds()
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self._core = TwoStageCore(cfg, 1, limit=np.iinfo(np.int64).max, parallel=False)
        self._run = np.ones(1, dtype=np.bool_)
        self._rewards = np.zeros(1)
        self._terminated = np.zeros(1, dtype=np.bool_)
        self._truncated = np.zeros(1, dtype=np.bool_)
        self._recorder = None
        self._viewer = None

    def set_state(self, state: TwoStageState) -> None:
        """Continue from ``state`` (copied); the generator becomes the state's own.

        Raises:
            ValueError: If ``state`` is not a TwoStageState of this env's layout.
        """
        super().set_state(state)

    def render(self) -> None:
        """No renderer for the train (``render_mode`` is always None)."""
        return None


class TwoStageVectorEnv(HelicalGearVectorEnv):
    """``num_envs`` independent :class:`TwoStageEnv` copies in one parallel region per step.

    ``HelicalGearVectorEnv``'s reset, step, autoreset modes and vector infos over a
    parallel :class:`~gear_env.envs.twostage_state.TwoStageCore` (``ts_step_parallel``:
    a ``prange`` over sub-envs). Sub-env i reset with seed s equals a ``TwoStageEnv``
    reset with s + i, bit for bit. Keywords: ``TwoStageEnv``'s plus ``num_envs``,
    ``max_episode_steps`` (256) and ``autoreset_mode`` (as ``HelicalGearVectorEnv``).
    Needs Gymnasium's 1.x vector API.

    Example:
        >>> import gymnasium as gym
        >>> import gear_env
        >>> envs = gym.make_vec("gear_env/TwoStage-v0", num_envs=2, warmup_periods=10,
        ...                     vectorization_mode="vector_entry_point")
        >>> envs.reset(seed=0)[0].shape
        (2, 35)
    """

    metadata = {"render_modes": [], "render_fps": 15, "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int = 1,
        *,
        control: str = "frequency",
        damped_mesh: int = 1,
        omega0: float | tuple[float, float] = 1.2,
        variance: float | list[float] = 0.00522,
        max_detuning: float = 0.05,
        max_damping: float = 0.05,
        periods_per_step: int = 1,
        steps_per_period: int = 128,
        history: int = 8,
        warmup_periods: int = 100,
        effort_weight: float = 0.01,
        dispersion_window: int = 32,
        noise: str = "iid-period",
        noise_tau: float | None = None,
        params: TwoStageParams | None = None,
        max_episode_steps: int | None = 256,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        render_mode: str | None = None,
    ) -> None:
        if not NATIVE_VECTOR:
            raise DependencyNotInstalled(
                f"TwoStageVectorEnv needs Gymnasium >= 1.0, found {GYMNASIUM_VERSION}. "
                + FALLBACK_NOTE
            )
        cfg = _config(control=control, omega0=omega0, variance=variance,
                      max_detuning=max_detuning, max_damping=max_damping,
                      damped_mesh=damped_mesh, periods_per_step=periods_per_step,
                      steps_per_period=steps_per_period, history=history,
                      warmup_periods=warmup_periods, effort_weight=effort_weight,
                      dispersion_window=dispersion_window, noise=noise, noise_tau=noise_tau,
                      params=params)
        n, max_episode_steps, mode = vector_options(num_envs, max_episode_steps, autoreset_mode)
        if render_mode is not None:
            raise ValueError(f"`render_mode` must be None (the two-stage env has no "
                             f"renderer), got {render_mode!r}.")
        self.metadata = {**type(self).metadata, "autoreset_mode": mode}
        self.autoreset_mode = mode
        self.render_mode = None
        self.num_envs = n
        self.config = cfg
        self.params = cfg.train
        self.periods_per_step = cfg.periods_per_step
        self.steps_per_period = cfg.steps_per_period
        self.max_episode_steps = max_episode_steps
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(cfg.n_act,), dtype=np.float32)
        low, high = cfg.observation_bounds()
        self.single_observation_space = spaces.Box(low, high, dtype=np.float32)
        self.action_space = batch_space(self.single_action_space, n)
        self.observation_space = batch_space(self.single_observation_space, n)
        self.reward = "dispersion"
        self.lyapunov_weight = 0.0
        limit = np.iinfo(np.int64).max if max_episode_steps is None else max_episode_steps
        self._core = TwoStageCore(cfg, n, limit=limit, parallel=True)
        self._all = np.ones(n, dtype=np.bool_)
        self._autoreset = np.zeros(n, dtype=np.bool_)
        self._autoreset_any = False
        self._rng_seeds: list[int | None] = [None] * n
        self._recorders = None

    def render(self) -> None:
        """No renderer for the train."""
        return None
