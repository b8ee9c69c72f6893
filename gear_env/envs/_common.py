"""Shared machinery of the single and the vector helical-gear env.

Everything the two envs must do identically lives here, so that vector env ``i`` and a
single env seeded the same way agree bit for bit:

- :class:`EnvConfig`, the validated constructor keywords;
- episode sampling of ω0 and of the noise variance (from ``np_random``);
- the noise stream of Δω (the semantics of :mod:`gear_env.noise`, drawn in blocks);
- two ``@njit`` helpers around the kernel call: ``_pre`` (action → Ω_k, Δξ) and
  ``_post`` (Poincaré points → window, dispersion, observation).

No physics is here: the mesh periods are advanced by :mod:`gear_env.dynamics` only.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit, prange

from gear_env import _validate as v
from gear_env import dynamics as dyn
from gear_env.analysis.indicators import (
    DEFAULT_FLOOR,
    DEFAULT_MAX_PERIOD,
    period_ratios_nb,
)
from gear_env.noise import MIN_FREQUENCY_FRACTION, NOISE_MODELS, check_noise, ou_next_nb
from gear_env.params import MODEL_NAMES, PRESETS, STIFFNESS_MODES, ModelParams

CONTROL_MODES = ("frequency", "damping", "both")
SCENARIOS = ("constant", "run-up", "profile")
OBSERVE_MODES = ("full", "x13")
#: The plant draws of ``plant=``, in the order they are drawn from ``np_random``.
PLANT_KEYS = ("mu", "xi_scale", "f_at", "stiffness")
# Bounds of the plant draws: mu as MU_MAX; xi_scale and f_at keep every damping ratio
# and the TE amplitude within 10x the paper's values (beyond: untested integrability).
XI_SCALE_MAX = 10.0
F_AT_MAX = 2.0

# Observation scaling of the Poincaré points (x13, x14). Measured once with this model
# (N = 128, ω = 0.2 .. 2.5 in steps of 0.05, variance 0 and 0.0522, 300 periods after a
# 300-period transient): x13 stays in [0.14, 1.40] and x14 in [-0.27, 0.56]. The centre
# is the middle of those ranges, the scale about half their width, so normal operation
# reads as |value| <~ 1.3 and the clip bound POINT_BOUND leaves a wide margin.
OBS_CENTER = (0.75, 0.15)
OBS_SCALE = (0.5, 0.5)
POINT_BOUND = 5.0
# Observation of ω0: (ω0 - 1) / 1, clipped to [-1, 1]. τ is scaled by the mesh natural
# frequency, so 0 is the primary mesh resonance ω0 = 1 and [-1, 1] covers ω0 in (0, 2].
OMEGA_REF = 1.0
# Dispersion bound. The analysis bounds D by 2 sqrt(n/(n-1)) / (sqrt2 + eta) (0.84 for
# its defaults and n = 32) and measures ~0.59 for independent random points; the gear
# reads 0 when periodic, ~0.05 - 0.1 for noisy periodic and ~0.1 - 0.3 for chaotic
# motion (this env, variance 0.00522, omega 0.46 - 1.6). D_MAX = 1 lies above every
# possible value (so the clip only acts on divergence) and bounds the reward.
D_MAX = 1.0
# Divergence: MODEL.md states are O(1) (half-backlash units); 1e3 means the RK4 map blew
# up (e.g. steps_per_period too small for a very low Ω_k), issue 4.
DIVERGENCE_LIMIT = 1e3
# info["period"] is p > 0 only where D <= HINT_TOL (and then p is best_period's, with
# this tolerance). The analysis default (2e-3) is for noise-free
# orbits; at the default variance 0.00522 noisy period-1 orbits gave D = 0.05 - 0.09 and
# the non-periodic points 0.11 - 0.28 (omega 0.46 - 1.6, step 0.02, measured here).
HINT_TOL = 0.1
# best_period's rel_tol for noisy orbits: "about 1.5" (gear_env.analysis.indicators).
HINT_REL_TOL = 1.5
# Grid step of gear_env.analysis.regime.chaotic_windows (its default, used here).
WINDOW_STEP = 0.01
MAX_PERIOD = DEFAULT_MAX_PERIOD  # the analysis' default: periods up to 16 read as periodic
FLOOR = DEFAULT_FLOOR  # the analysis' default noise floor η = 0.05
# Bounds of the operating values, refused at construction outside them (issue 14).
# RK4 is stable for |h λ| <= 2 sqrt(2) on the imaginary axis; the fastest mode of the
# linearised model in contact (MODEL.md defaults, mu 0.01) has |λ| = 1.44 (eigenvalues
# of the finite-difference Jacobian of dynamics.make_rhs at x13 = 2), and h = 2π/(Ω N).
# Hence Ω >= 2π 1.44 / (2 sqrt2 N): 0.40 at N = 8 (measured: ω0 = 0.3 diverges in the
# warm-up of 3 of 3 seeds at N = 8, ω0 = 0.4 in none), 0.025 at N = 128.
FASTEST_MODE = 1.44
# The observation of ω0 is (ω0 - 1) / 1 on [-1, 1], so ω0 <= 2 keeps it one-to-one.
OMEGA0_MAX = 2.0
# Measured at N = 128, ω0 = 1.2, full action, 3 seeds x 100 steps: no divergence up to
# mu = 5, max_damping = 20 and variance = 1 (the paper's largest level is 0.0522);
# beyond these the model is not known to be integrable, so they are the bounds.
MU_MAX = 5.0
MAX_DAMPING_MAX = 20.0
VARIANCE_MAX = 1.0
# Sizes: periods_per_step and warmup_periods bound the (P, 14) point buffers (1e5
# periods: 11 MB), steps_per_period the (2N + 1, 4) mesh tables.
MAX_PERIODS = 100_000
MAX_STEPS_PER_PERIOD = 65_536
# Normal draws fetched from the generator at a time for the Δω stream.
NOISE_BLOCK = 512


def _number_or_range(name: str, value: Any, *, allow_name: str | None):
    """Parse a positive float, a (low, high) range of them, or a named option."""
    if isinstance(value, str):
        if allow_name is None:
            raise ValueError(f"`{name}` must be a number > 0 or a (low, high) range, got {value!r}.")
        v.choice(name, value, (allow_name,))
        return value
    if isinstance(value, (tuple, list, np.ndarray)):
        items = list(value)
        if len(items) != 2:
            raise ValueError(
                f"`{name}` must be a number > 0 or a (low, high) range, got {value!r}."
            )
        lo = v.positive(f"{name}[0]", items[0])
        hi = v.positive(f"{name}[1]", items[1])
        if hi < lo:
            raise ValueError(f"`{name}` must be a range with low <= high, got {value!r}.")
        return (lo, hi)
    return v.positive(name, value)


def _pair(name: str, value: Any) -> tuple[float, float]:
    """Parse a (start, end) pair of positive frequencies (either order)."""
    if isinstance(value, (str, bytes)) or not isinstance(value, (tuple, list, np.ndarray)):
        raise ValueError(f"`{name}` must be a (start, end) pair of frequencies > 0, got {value!r}.")
    items = list(value)
    if len(items) != 2:
        raise ValueError(f"`{name}` must be a (start, end) pair of frequencies > 0, got {value!r}.")
    return (v.positive(f"{name}[0]", items[0]), v.positive(f"{name}[1]", items[1]))


def _profile(value: Any) -> tuple[tuple[int, float], ...]:
    """Parse ``profile=((step, ω0), ...)``: at least two knots, steps from 0 increasing."""
    msg = ("`profile` must be a sequence of at least two (step, omega0) knots with integer "
           "steps increasing from 0")
    if isinstance(value, (str, bytes)) or not isinstance(value, (tuple, list)) or len(value) < 2:
        raise ValueError(f"{msg}, got {value!r}.")
    knots = []
    for j, knot in enumerate(value):
        if isinstance(knot, (str, bytes)) or not isinstance(knot, (tuple, list)) or len(knot) != 2:
            raise ValueError(f"{msg}, got {value!r}.")
        step = v.integer_at_least(f"profile[{j}][0]", knot[0], 0)
        knots.append((step, v.positive(f"profile[{j}][1]", knot[1])))
    if knots[0][0] != 0 or any(b[0] <= a[0] for a, b in zip(knots, knots[1:], strict=False)):
        raise ValueError(f"{msg}, got {value!r}.")
    return tuple(knots)


def _plant(value: Any) -> tuple[tuple[str, Any], ...]:
    """Parse ``plant=``: a dict of ranges (and stiffness modes), normalised to a tuple."""
    if value is None:
        return ()
    if not isinstance(value, dict):
        raise ValueError(f"`plant` must be None or a dict with keys in {PLANT_KEYS}, got {value!r}.")
    unknown = set(value) - set(PLANT_KEYS)
    if unknown:
        raise ValueError(f"`plant` may hold the keys {PLANT_KEYS} only, got {sorted(unknown)!r}.")
    bounds = {"mu": (0.0, MU_MAX), "xi_scale": (0.0, XI_SCALE_MAX), "f_at": (0.0, F_AT_MAX)}
    out = []
    for key in PLANT_KEYS:
        if key not in value:
            continue
        spec = value[key]
        if key == "stiffness":
            modes = (spec,) if isinstance(spec, str) else spec
            if not isinstance(modes, (tuple, list)) or not modes:
                raise ValueError(f"`plant['stiffness']` must be a non-empty tuple of modes, got {spec!r}.")
            out.append((key, tuple(v.choice(f"plant['stiffness'][{j}]", m, STIFFNESS_MODES)
                                   for j, m in enumerate(modes))))
            continue
        if isinstance(spec, (str, bytes)) or not isinstance(spec, (tuple, list)) or len(spec) != 2:
            raise ValueError(f"`plant[{key!r}]` must be a (low, high) range, got {spec!r}.")
        lo = v.in_range(f"plant[{key!r}][0]", spec[0], *bounds[key])
        hi = v.in_range(f"plant[{key!r}][1]", spec[1], *bounds[key])
        if hi < lo:
            raise ValueError(f"`plant[{key!r}]` must be a range with low <= high, got {spec!r}.")
        out.append((key, (lo, hi)))
    return tuple(out)


def omega_min(steps_per_period: int) -> float:
    """Smallest ω0 whose RK4 map is stable at ``steps_per_period`` (see FASTEST_MODE)."""
    return 2.0 * np.pi * FASTEST_MODE / (2.0 * np.sqrt(2.0) * steps_per_period)


def _omega_in_range(name: str, value: float, n_steps: int) -> None:
    lo = omega_min(n_steps)
    if not lo <= value <= OMEGA0_MAX:
        raise ValueError(
            f"`{name}` must lie in [{lo:.3g}, {OMEGA0_MAX}] (RK4 stability at "
            f"steps_per_period={n_steps}, and the observed ω0 range), got {value!r}."
        )


def _variances(value: Any) -> tuple[float, ...]:
    """Parse a variance or a non-empty list of variances to sample from."""
    if isinstance(value, (tuple, list, np.ndarray)):
        items = list(value)
        if not items:
            raise ValueError(f"`variance` must be a number >= 0 or a non-empty list, got {value!r}.")
        return tuple(v.in_range(f"variance[{i}]", x, 0.0, VARIANCE_MAX)
                     for i, x in enumerate(items))
    return (v.in_range("variance", value, 0.0, VARIANCE_MAX),)


@dataclass(frozen=True)
class EnvConfig:
    """The validated constructor keywords shared by the single and the vector env.

    See :class:`gear_env.envs.helical_gear.HelicalGearEnv` for their meaning.
    """

    control: str = "frequency"
    omega0: float | tuple[float, float] | str = 1.2
    variance: tuple[float, ...] = (0.00522,)
    mu: float = 0.01
    stiffness: str = "constant"
    max_detuning: float = 0.05
    max_damping: float = 0.05
    periods_per_step: int = 1
    steps_per_period: int = 128
    history: int = 8
    warmup_periods: int = 200
    effort_weight: float = 0.01
    scenario: str = "constant"
    run_up: tuple[float, float] = (0.5, 1.6)
    run_up_steps: int = 256
    dispersion_window: int = 32
    noise: str = "iid-period"  # gear_env.noise.NOISE_MODELS
    noise_tau: float | None = None  # correlation time of noise="ou", mesh periods
    profile: tuple[tuple[int, float], ...] = ()
    plant: tuple[tuple[str, Any], ...] = ()
    observe: str = "full"
    sensor_noise: float = 0.0
    rate_limit: float | None = None
    model: str = "default"  # gear_env.params.MODEL_NAMES: the named model of params()

    @classmethod
    def build(cls, **kw: Any) -> EnvConfig:
        """Validate the raw constructor keywords; raise ``ValueError`` with one sentence."""
        control = v.choice("control", kw["control"], CONTROL_MODES)
        scenario = v.choice("scenario", kw["scenario"], SCENARIOS)
        omega0 = _number_or_range("omega0", kw["omega0"], allow_name="chaotic")
        run_up = _pair("run_up", kw["run_up"])
        max_detuning = v.in_range("max_detuning", kw["max_detuning"], 0.0, 0.9)
        n_steps = v.integer_at_least("steps_per_period", kw["steps_per_period"],
                                     dyn.MIN_STEPS_PER_PERIOD)
        if n_steps > MAX_STEPS_PER_PERIOD:
            raise ValueError(f"`steps_per_period` must be at most {MAX_STEPS_PER_PERIOD}, "
                             f"got {n_steps!r}.")
        p = v.integer_at_least("periods_per_step", kw["periods_per_step"], 1)
        w = v.integer_at_least("warmup_periods", kw["warmup_periods"], 1)
        for name, val in (("periods_per_step", p), ("warmup_periods", w)):
            if val > MAX_PERIODS:
                raise ValueError(f"`{name}` must be at most {MAX_PERIODS}, got {val!r}.")
        if w < p:
            # The first observation and info need one step's worth of real periods.
            raise ValueError(f"`warmup_periods` must be at least periods_per_step ({p}), "
                             f"got {w!r}.")
        if isinstance(omega0, tuple):
            _omega_in_range("omega0[0]", omega0[0], n_steps)
            _omega_in_range("omega0[1]", omega0[1], n_steps)
        elif not isinstance(omega0, str):
            _omega_in_range("omega0", omega0, n_steps)
        _omega_in_range("run_up[0]", run_up[0], n_steps)
        _omega_in_range("run_up[1]", run_up[1], n_steps)
        noise, noise_tau = check_noise(kw.get("noise", "iid-period"), kw.get("noise_tau"))
        profile = ()
        if scenario == "profile":
            profile = _profile(kw.get("profile"))
            for j, (_, knot_omega) in enumerate(profile):
                _omega_in_range(f"profile[{j}][1]", knot_omega, n_steps)
        elif kw.get("profile") is not None:
            raise ValueError(f"`profile` needs scenario='profile', got scenario={scenario!r}.")
        rate_limit = kw.get("rate_limit")
        if rate_limit is not None:
            rate_limit = v.positive("rate_limit", rate_limit)
        model = v.choice("model", kw.get("model", "default"), MODEL_NAMES)
        stiffness = kw.get("stiffness")  # None: the named model's
        stiffness = PRESETS[model]["stiffness"] if stiffness is None else stiffness
        cfg = cls(
            control=control,
            omega0=omega0,
            variance=_variances(kw["variance"]),
            mu=v.in_range("mu", kw["mu"], 0.0, MU_MAX),
            stiffness=v.choice("stiffness", stiffness, STIFFNESS_MODES),
            max_detuning=max_detuning,
            max_damping=v.in_range("max_damping", kw["max_damping"], 0.0, MAX_DAMPING_MAX),
            periods_per_step=p,
            steps_per_period=n_steps,
            history=v.integer_at_least("history", kw["history"], 1),
            warmup_periods=w,
            effort_weight=v.nonnegative("effort_weight", kw["effort_weight"]),
            scenario=scenario,
            run_up=run_up,
            run_up_steps=v.integer_at_least("run_up_steps", kw["run_up_steps"], 1),
            dispersion_window=v.integer_at_least("dispersion_window", kw["dispersion_window"], 2),
            noise=noise,
            noise_tau=noise_tau,
            profile=profile,
            plant=_plant(kw.get("plant")),
            observe=v.choice("observe", kw.get("observe", "full"), OBSERVE_MODES),
            sensor_noise=v.nonnegative("sensor_noise", kw.get("sensor_noise", 0.0)),
            rate_limit=rate_limit,
            model=model,
        )
        return cfg

    @property
    def n_act(self) -> int:
        """Action dimension: 1 for "frequency" or "damping", 2 for "both"."""
        return 2 if self.control == "both" else 1

    @property
    def mode(self) -> int:
        """Control mode as the integer the njit helpers read (0, 1, 2)."""
        return CONTROL_MODES.index(self.control)

    @property
    def noise_args(self) -> tuple[int, float, float, int]:
        """``(mode, ρ, q, M)`` of the noise model for the njit core (see `_noise`).

        mode: index in ``NOISE_MODELS``; ρ = exp(−1/τ) and q = sqrt(1 − ρ²) of "ou"
        (written as gear_env.noise writes them, so a = sd·q has the same bits); M: Ω's
        per period held in ``EnvState.omegas_step`` (N for "iid-step", else 0).
        """
        mode = NOISE_MODELS.index(self.noise)
        if mode == 2:
            tau = float(self.noise_tau)
            return mode, math.exp(-1.0 / tau), math.sqrt(-math.expm1(-2.0 / tau)), 0
        return mode, 0.0, 0.0, self.steps_per_period if mode == 1 else 0

    @property
    def obs_dim(self) -> int:
        """Observation length: 2 K points, the last action, ω0 and D ("x13": K, a, ω0)."""
        if self.observe == "x13":
            return self.history + self.n_act + 1
        return self.full_obs_dim

    @property
    def full_obs_dim(self) -> int:
        """Length of the full observation `_post` writes (the "full" mode's)."""
        return 2 * self.history + self.n_act + 2

    @property
    def stiffness_modes(self) -> tuple[str, ...]:
        """The stiffness modes an episode may use: a row of ``Core.tables`` each."""
        return dict(self.plant).get("stiffness", (self.stiffness,))

    @property
    def buffer_len(self) -> int:
        """Rows of the Poincaré-point window kept per env."""
        return max(self.history, self.dispersion_window)

    def params(self) -> ModelParams:
        """The model of this env: the named ``model`` with ``mu`` and ``stiffness`` set."""
        return ModelParams.preset(self.model, mu=self.mu, stiffness=self.stiffness)

    def neutral_action(self) -> np.ndarray:
        """The action meaning "no control": no detuning (0) and no added damping (-1)."""
        if self.control == "frequency":
            return np.zeros(1)
        if self.control == "damping":
            return np.full(1, -1.0)
        return np.array([0.0, -1.0])

    def omega0_at(self, step: int, episode_omega0: float) -> float:
        """ω0 in force during agent step ``step`` (0 is the warm-up)."""
        if self.scenario == "run-up":
            # The two-knot profile ((0, lo), (run_up_steps, hi)).
            return _interp(((0, self.run_up[0]), (self.run_up_steps, self.run_up[1])), step)
        if self.scenario == "profile":
            return _interp(self.profile, step)
        return episode_omega0

    def observation_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Low and high float32 bounds of the observation (see the env's table)."""
        k, na = self.history, self.n_act
        if self.observe == "x13":
            low = np.full(self.obs_dim, -1.0, dtype=np.float32)
            high = np.full(self.obs_dim, 1.0, dtype=np.float32)
            low[:k] = -POINT_BOUND
            high[:k] = POINT_BOUND
            return low, high
        low = np.empty(self.obs_dim, dtype=np.float32)
        high = np.empty(self.obs_dim, dtype=np.float32)
        low[: 2 * k] = -POINT_BOUND
        high[: 2 * k] = POINT_BOUND
        low[2 * k : 2 * k + na] = -1.0
        high[2 * k : 2 * k + na] = 1.0
        low[2 * k + na] = -1.0
        high[2 * k + na] = 1.0
        low[2 * k + na + 1] = 0.0
        high[2 * k + na + 1] = D_MAX
        return low, high


def _interp(knots, step: int) -> float:
    """ω0 at ``step`` on the piecewise-linear ``knots`` (held after the last one).

    On segment (s0, w0) → (s1, w1) it is w0 + (w1 - w0) min((step - s0) / (s1 - s0), 1):
    for the two knots of "run-up" exactly the ramp's arithmetic of v0.
    """
    j = 0
    while j + 2 < len(knots) and step >= knots[j + 1][0]:
        j += 1
    (s0, w0), (s1, w1) = knots[j], knots[j + 1]
    return w0 + (w1 - w0) * min((step - s0) / (s1 - s0), 1.0)


def sample_plant(cfg: EnvConfig, rng: np.random.Generator, base: ModelParams):
    """Draw an episode's plant of ``plant=`` from ``rng``, in the order of PLANT_KEYS.

    Each range is drawn ``rng.uniform(lo, hi)`` and the stiffness mode
    ``rng.integers(len(modes))``; an absent key is not drawn and keeps ``base``'s value.
    ``xi_scale`` multiplies every damping ratio ξ_i1, ξ_i2 (the stiffnesses k_i2 =
    k71 ξ_i2 / ξ71 are unchanged by a common factor).

    Returns:
        ``(params, draws)``: the episode's ModelParams and ``(μ, xi_scale, f_at, row)``
        (``row``: its ``Core.tables`` row), as ``EnvState.plant`` keeps them.
    """
    spec = dict(cfg.plant)
    mu = float(rng.uniform(*spec["mu"])) if "mu" in spec else base.mu
    scale = float(rng.uniform(*spec["xi_scale"])) if "xi_scale" in spec else 1.0
    f_at = float(rng.uniform(*spec["f_at"])) if "f_at" in spec else base.f_at
    modes = cfg.stiffness_modes
    row = int(rng.integers(len(modes))) if "stiffness" in spec else 0
    return plant_params(base, mu, scale, f_at, modes[row]), (mu, scale, f_at, row)


def plant_params(base: ModelParams, mu: float, xi_scale: float, f_at: float,
                 stiffness: str) -> ModelParams:
    """``base`` with μ, f_at and the stiffness mode set and every ξ_i1, ξ_i2 scaled."""
    return dataclasses.replace(
        base, mu=mu, f_at=f_at, stiffness=stiffness,
        xi1=tuple(x * xi_scale for x in base.xi1), xi2=tuple(x * xi_scale for x in base.xi2),
    )


# ----------------------------------------------------------------------------------
# "chaotic" operating points, computed once per process by the analysis
# ----------------------------------------------------------------------------------

_WINDOW_CACHE: dict[tuple, tuple[tuple[float, float], ...]] = {}


def chaotic_windows_cached(
    params: ModelParams, variance: float, steps_per_period: int
) -> tuple[tuple[float, float], ...]:
    """The chaotic and quasi-periodic ω windows of the analysis, cached per process.

    Raises:
        ValueError: If the analysis finds no such window for these parameters.
    """
    key = (params, params.model, float(variance), int(steps_per_period))
    if key not in _WINDOW_CACHE:
        from gear_env.analysis.regime import chaotic_windows  # heavy: a Lyapunov sweep

        found = chaotic_windows(params, variance=variance, steps_per_period=steps_per_period)
        windows = tuple((float(lo), float(hi)) for lo, hi in found)
        if not windows:
            raise ValueError(
                f"`omega0` 'chaotic' needs a chaotic or quasi-periodic window, but the "
                f"analysis found none for variance {variance!r} and these parameters."
            )
        _WINDOW_CACHE[key] = windows
    return _WINDOW_CACHE[key]


def sample_episode(
    cfg: EnvConfig,
    rng: np.random.Generator,
    params: ModelParams,
    options: dict[str, Any] | None,
) -> tuple[float, float]:
    """Draw (ω0, variance) of a new episode, in a fixed order: variance, then ω0.

    ``options`` may fix either for this episode: ``{"omega0": w, "variance": s}``.
    """
    options = {} if options is None else options
    unknown = set(options) - {"omega0", "variance"}
    if unknown:
        raise ValueError(
            f"`options` may hold 'omega0' and 'variance' only, got {sorted(unknown)!r}."
        )
    if "variance" in options:
        variance = v.in_range("options['variance']", options["variance"], 0.0, VARIANCE_MAX)
    elif len(cfg.variance) == 1:
        variance = cfg.variance[0]
    else:
        variance = cfg.variance[int(rng.integers(len(cfg.variance)))]
    if cfg.scenario in ("run-up", "profile"):
        if "omega0" in options:
            raise ValueError(
                f"`options['omega0']` cannot be set under scenario {cfg.scenario!r} (ω0 "
                f"follows the speed profile), got {options['omega0']!r}."
            )
        return cfg.omega0_at(0, 0.0), variance
    spec = cfg.omega0
    if "omega0" in options:
        spec = _number_or_range("options['omega0']", options["omega0"], allow_name="chaotic")
    if isinstance(spec, str):
        # Pick a window with probability ∝ its number of classified grid points (a
        # single point counts once), then ω0 uniformly inside it.
        windows = chaotic_windows_cached(params, variance, cfg.steps_per_period)
        weights = np.array([(hi - lo) / WINDOW_STEP + 1.0 for lo, hi in windows])
        k = int(rng.choice(len(windows), p=weights / weights.sum()))
        lo, hi = windows[k]
        return (float(rng.uniform(lo, hi)) if hi > lo else lo), variance
    if "omega0" in options and not isinstance(spec, str):
        for j, w in enumerate(spec if isinstance(spec, tuple) else (spec,)):
            _omega_in_range("options['omega0']" + (f"[{j}]" if isinstance(spec, tuple) else ""),
                            w, cfg.steps_per_period)
    if isinstance(spec, tuple):
        return float(rng.uniform(spec[0], spec[1])), variance
    return float(spec), variance


def noise_block(rng: np.random.Generator, sd: float, noise_mode: int = 0,
                size: int = NOISE_BLOCK) -> np.ndarray:
    """The next ``size`` normals of the env's stream, drawn as noise.py does.

    N(0, sd²) for the i.i.d. models, standard normals for "ou" (``noise_mode`` 2).
    Normals of a ``Generator`` form one sequence whatever the block sizes, so reading
    ahead in blocks and skipping the draws below the floor in order (``_pre``) gives
    exactly the Δω of ``draw_delta_omega(rng, ω, variance, n, noise=...)`` called step
    by step (for "ou" with ``state`` = the previous step's last Δω).
    """
    if noise_mode == 2:
        return rng.standard_normal(size)
    return rng.normal(0.0, sd, size=size)


# ----------------------------------------------------------------------------------
# njit helpers around the kernel call
# ----------------------------------------------------------------------------------


@njit(cache=True)
def _pre(a_in, a, mode, omega0, max_det, max_damp, sd, z, pos, delta, omegas, coef, c_dxi,
         noise_mode, rho, q_ou, prev, om_steps):
    """Action → clipped action, Ω_k of the step's periods and Δξ (in place).

    Returns ``(status, pos, effort, omega_cmd, dxi, prev)``; status 0 is ok, 1 a
    non-finite action, 2 an exhausted noise block (nothing consumed: refill and call
    again). The noise models other than "iid-period" are `_noise`.
    """
    n_act = a_in.shape[0]
    for i in range(n_act):
        if not np.isfinite(a_in[i]):
            return 1, pos, 0.0, 0.0, 0.0, prev
    for i in range(n_act):
        x = a_in[i]
        a[i] = -1.0 if x < -1.0 else (1.0 if x > 1.0 else x)
    omega_cmd = omega0
    dxi = 0.0
    effort = 0.0
    if mode == 0 or mode == 2:
        omega_cmd = omega0 * (1.0 + max_det * a[0])
        effort += a[0] * a[0]
    if mode == 1 or mode == 2:
        u = 0.5 * (a[n_act - 1] + 1.0)
        dxi = max_damp * u
        effort += u * u
    effort /= n_act
    n = omegas.shape[0]
    if noise_mode != 0:
        st, pos, prev = _noise(noise_mode, sd, z, pos, prev, rho, q_ou, omega_cmd, delta,
                               omegas, om_steps)
        if st != 0:
            return st, pos, effort, omega_cmd, dxi, prev
        coef[c_dxi] = dxi
        return 0, pos, effort, omega_cmd, dxi, prev
    if sd > 0.0:
        # noise.py: Δω ~ N(0, sd²), a draw with Ω < 0.05 ω is skipped for the next one.
        floor = (MIN_FREQUENCY_FRACTION - 1.0) * omega_cmd
        p = pos
        m = z.shape[0]
        k = 0
        while k < n:
            if p >= m:
                return 2, pos, effort, omega_cmd, dxi, prev
            d = z[p]
            p += 1
            if d >= floor:
                delta[k] = d
                k += 1
        pos = p
    else:
        for k in range(n):
            delta[k] = 0.0
    for k in range(n):
        omegas[k] = omega_cmd + delta[k]
    coef[c_dxi] = dxi
    return 0, pos, effort, omega_cmd, dxi, prev


@njit(cache=True)
def _noise(noise_mode, sd, z, pos, prev, rho, q_ou, omega_cmd, delta, omegas, om_steps):
    """The Δω of the step's periods under noise="iid-step" (1) or "ou" (2), in place.

    Returns ``(status, pos, prev)`` (status 2: block used up, nothing consumed).
    "iid-step": the P × N step Δω's in order, each the next N(0, sd²) draw of ``z`` at
    or above the floor (as noise.py's ``draw_delta_omega(..., noise="iid-step")``) into
    ``om_steps`` (P, N) as Ω = ω_cmd + Δω; ``omegas[k]`` is period k's effective
    frequency 2π / duration = N / Σ_s 1/Ω_s, ``delta[k]`` = that − ω_cmd. "ou": per
    period ``noise.ou_next_nb`` on the standard normals ``z`` (ρ, a = sd·q), ``prev``
    the previous period's Δω (NaN: stationary start).
    """
    n = omegas.shape[0]
    floor = (MIN_FREQUENCY_FRACTION - 1.0) * omega_cmd
    if sd == 0.0:
        for k in range(n):
            delta[k] = 0.0
            omegas[k] = omega_cmd
            for j in range(om_steps.shape[1]):
                om_steps[k, j] = omega_cmd
        return 0, pos, prev
    p = pos
    if noise_mode == 1:
        m = z.shape[0]
        n_sub = om_steps.shape[1]
        for k in range(n):
            for j in range(n_sub):
                while True:
                    if p >= m:
                        return 2, pos, prev
                    d = z[p]
                    p += 1
                    if d >= floor:
                        break
                om_steps[k, j] = omega_cmd + d
        for k in range(n):
            inv = 0.0
            for j in range(n_sub):
                inv += 1.0 / om_steps[k, j]
            omegas[k] = n_sub / inv
            delta[k] = omegas[k] - omega_cmd
        return 0, p, prev
    a = sd * q_ou
    pr = prev
    for k in range(n):
        d, p = ou_next_nb(z, p, pr, rho, a, sd, floor)
        if math.isnan(d):
            return 2, pos, prev
        delta[k] = d
        pr = d
    for k in range(n):
        omegas[k] = omega_cmd + delta[k]
    return 0, p, pr


@njit(cache=True)
def _clip_finite(x, bound):
    if x != x:
        return bound
    if x > bound:
        return bound
    if x < -bound:
        return -bound
    return x


@njit(cache=True)
def _post(
    pts, win, obs, a, omega0_n, k_hist, n_win, max_period, floor, tol, c13, c14, s13, s14,
    ratios,
):
    """Append the step's Poincaré points to the window and fill the observation.

    Args:
        pts: (P, 14) Poincaré points of this step (kernel output).
        win: (L, 2) raw (x13, x14) of the last L points, oldest first; shifted in place.
        obs: float32 observation, written in place.
        a: The clipped action shown in the observation.
        omega0_n: ω0 as observed (`omega0_obs`).
        k_hist: K, the points in the observation.
        n_win: Points of the dispersion window (the last ``n_win`` of ``win``).
        max_period: Longest period of the dispersion (analysis default 16).
        floor: η of the dispersion (analysis default).
        tol: HINT_TOL, the largest D that can read as periodic.
        c13: Centre of x13 in the observation.
        c14: Centre of x14.
        s13: Scale of x13.
        s14: Scale of x14.
        ratios: float64 scratch of length >= max_period (the lag ratios).

    Returns:
        ``(D, period, diverged)``: dispersion clipped to [0, D_MAX], best period (0 if
        none) and whether the state left the finite region |x| <= 1e3.
    """
    n_new = pts.shape[0]
    big_l = win.shape[0]
    diverged = False
    for k in range(n_new):
        for i in range(pts.shape[1]):
            if not abs(pts[k, i]) <= DIVERGENCE_LIMIT:  # also catches NaN
                diverged = True
    if n_new >= big_l:
        for j in range(big_l):
            win[j, 0] = pts[n_new - big_l + j, 12]
            win[j, 1] = pts[n_new - big_l + j, 13]
    else:
        for j in range(big_l - n_new):
            win[j, 0] = win[j + n_new, 0]
            win[j, 1] = win[j + n_new, 1]
        for j in range(n_new):
            win[big_l - n_new + j, 0] = pts[j, 12]
            win[big_l - n_new + j, 1] = pts[j, 13]
    window = win[big_l - n_win :]
    finite = True
    for j in range(n_win):
        if not (np.isfinite(window[j, 0]) and np.isfinite(window[j, 1])):
            finite = False
    if diverged or not finite:
        d = D_MAX
        period = 0
    else:
        # One pass of the analysis' lag ratios gives both numbers, exactly as
        # dispersion_nb (the minimum ratio) and best_period_nb(tol, HINT_REL_TOL) (the
        # first lag within max(tol, rel_tol * minimum)) compute them from the same
        # ratios; tests/test_env_episode.py checks the equality bit for bit.
        pmax = period_ratios_nb(window, max_period, floor, ratios)
        d = 0.0
        period = 0
        if pmax > 0:
            d = ratios[0]
            for p in range(1, pmax):
                if ratios[p] < d:
                    d = ratios[p]
            # A period only where D itself is small; within that, the smallest lag
            # close to the best one (the analysis' recipe for noisy periodic orbits).
            if d <= tol:
                threshold = max(tol, HINT_REL_TOL * d)
                for p in range(pmax):
                    if ratios[p] <= threshold:
                        period = p + 1
                        break
        if not d <= D_MAX:
            d = D_MAX
        if d < 0.0:
            d = 0.0
    for j in range(k_hist):
        row = big_l - k_hist + j
        obs[2 * j] = _clip_finite((win[row, 0] - c13) / s13, POINT_BOUND)
        obs[2 * j + 1] = _clip_finite((win[row, 1] - c14) / s14, POINT_BOUND)
    n_act = a.shape[0]
    for i in range(n_act):
        obs[2 * k_hist + i] = a[i]
    obs[2 * k_hist + n_act] = omega0_n
    obs[2 * k_hist + n_act + 1] = d
    return d, period, diverged


# ----------------------------------------------------------------------------------
# The step core: one njit function advances sub-env i of a batch of EnvStates
# ----------------------------------------------------------------------------------

#: ``reward=`` options and the integer the core reads.
REWARDS = ("dispersion", "lyapunov")
# The privileged twin-rate shaping (reward="lyapunov"): twin separation d0 (as
# gear_env.analysis.lyapunov) and the bound of |log(d/d0)| per step, so that a kernel
# blow-up cannot dominate the return (the values of agents.rewards.LyapunovReward).
LYAP_D0 = 1e-8
LYAP_RATE_CLIP = 2.0
#: Unit direction of the first twin separation (all 14 states alike).
LYAP_DIR = 1.0 / np.sqrt(dyn.N_STATE)
#: Columns of ``EnvState.kpi``: elapsed τ, ∫x13, ∫x13², τ with |x13| <= b, τ with
#: x13 < -b, and max |F_mesh| (see `_kpi_periods`).
KPI_T, KPI_S1, KPI_S2, KPI_LOSS, KPI_BACK, KPI_PEAK = range(6)
N_KPI = 6


@njit(cache=True)
def _kpi_periods(x, omegas, om_steps, c, tab, n_steps, out, kpi):
    """`dyn.advance_nb` with a KPI accumulator at every RK4 step (same steps, same bits).

    The kernel's per-step building block ``_rk4_steps`` is called one step at a time
    (as ``dynamics._time_history`` does), so ``x`` and ``out`` equal ``advance_nb``'s
    bit for bit. After every step (time step h = 2π / (Ω N)) it adds h, h x13, h x13²,
    h [|x13| <= b] (teeth apart), h [x13 < -b] (back-side contact), and keeps the
    largest |F| of the mesh force F = k71 κ(θ) f(x13) + 2 (ξ71 + Δξ) x14 (MODEL.md: the
    elastic and damping force of the mesh in the x14 equation, both taken positive
    when the drive flanks are compressed).
    """
    b = c[dyn.C_B]
    k71 = c[dyn.C_K1 + 6]
    xi71 = c[dyn.C_XI1 + 6] + c[dyn.C_DXI]
    per_step = om_steps.shape[1] > 0  # noise="iid-step": Ω (and h) of each RK4 step
    for k in range(omegas.shape[0]):
        for s in range(n_steps):
            om = om_steps[k, s] if per_step else omegas[k]
            h = dyn.TWO_PI / (om * n_steps)
            dyn._rk4_steps(x, c, tab, om, n_steps, s, s + 1)
            q = x[12]
            if q > b:
                f = q - b
            elif q < -b:
                f = q + b
                kpi[KPI_BACK] += h
            else:
                f = 0.0
                kpi[KPI_LOSS] += h
            force = abs(k71 * tab[2 * s + 2, dyn.T_KAPPA] * f + 2.0 * xi71 * x[13])
            if force > kpi[KPI_PEAK] or force != force:
                kpi[KPI_PEAK] = force
            kpi[KPI_T] += h
            kpi[KPI_S1] += h * q
            kpi[KPI_S2] += h * q * q
        for i in range(dyn.N_STATE):
            out[k, i] = x[i]


@njit(cache=True)
def _advance_env(x, omegas, om_steps, c, tab, n_steps, out):
    # The kernel over the step's periods: per-period Ω, or (iid-step) Ω per RK4 step.
    if om_steps.shape[1] > 0:
        dyn._advance_steps(x, om_steps, c, tab, n_steps, out, 0)
    else:
        dyn.advance_nb(x, omegas, c, tab, n_steps, out, 0)


@njit(cache=True)
def _step_pre(i, do_pre, a_in, a, mode, omega0, max_det, max_damp, sd, z, zlen, zpos, delta,
              omegas, coef, status, effort, dxi, t, noise_mode, rho, q_ou, prev, om_steps):
    """The first part of sub-env i's step: action → Ω_k and Δξ (`_pre`, if ``do_pre``).

    Returns True if env i advances this step (then ``t[i]`` counts it); False if its
    action is not finite (status 1) or its noise block ran out (status 2): then nothing
    of row i changed.
    """
    if do_pre:
        st, pos, eff, _, dx, pv = _pre(a_in[i], a[i], mode, omega0[i], max_det, max_damp,
                                       sd[i], z[i, : zlen[i]], zpos[i], delta[i], omegas[i],
                                       coef[i], dyn.C_DXI, noise_mode, rho, q_ou, prev[i],
                                       om_steps[i])
        status[i] = st
        if st != 0:
            return False
        zpos[i] = pos
        prev[i] = pv
        effort[i] = eff
        dxi[i] = dx
    t[i] += 1
    return True


@njit(cache=True)
def _step_post(i, x, pts, win, obs, a, omega0_n, k_hist, n_win, d_out, period_out, div_out,
               effort, effort_weight, t, limit, rewards, terminated, truncated, ratios,
               reward_mode, lyap_weight, y, rate_out):
    """The last part of sub-env i's step, after the kernel advanced ``x[i]`` (and ``y[i]``).

    The window/dispersion/observation (`_post` on the step's points ``pts[i]``), the
    reward (with reward="lyapunov" the rate of the twin ``y[i]``, then its
    renormalisation) and the episode-end flags.
    """
    d, p, dv = _post(pts[i], win[i], obs[i], a[i], omega0_n[i], k_hist, n_win, MAX_PERIOD,
                     FLOOR, HINT_TOL, OBS_CENTER[0], OBS_CENTER[1], OBS_SCALE[0],
                     OBS_SCALE[1], ratios[i])
    d_out[i] = d
    period_out[i] = p
    div_out[i] = dv
    r = -d - effort_weight * effort[i]
    if reward_mode == 1:
        # agents.rewards.LyapunovReward's shaping, on a twin y = x + d0 e carried in the
        # state: the local rate log(|y - x| / d0) over the step, then renormalised.
        s2 = 0.0
        for j in range(dyn.N_STATE):
            s2 += (y[i, j] - x[i, j]) ** 2
        dist = np.sqrt(s2)
        rate = LYAP_RATE_CLIP
        if dist > 0.0 and np.isfinite(dist):
            rate = np.log(dist / LYAP_D0)
        if not np.isfinite(rate):
            rate = LYAP_RATE_CLIP
        rate = min(max(rate, -LYAP_RATE_CLIP), LYAP_RATE_CLIP)
        rate_out[i] = rate
        r = r - lyap_weight * rate
        if dist > 0.0:
            scale = LYAP_D0 / dist
            for j in range(dyn.N_STATE):
                y[i, j] = x[i, j] + (y[i, j] - x[i, j]) * scale
        else:
            for j in range(dyn.N_STATE):
                y[i, j] = x[i, j] + LYAP_D0 * LYAP_DIR
    rewards[i] = r
    terminated[i] = dv
    t_now = t[i]
    truncated[i] = t_now >= limit


@njit(cache=True)
def _step_env(i, do_pre, a_in, a, mode, omega0, max_det, max_damp, sd, z, zlen, zpos, delta,
              omegas, coef, status, effort, dxi, x, tabs, tab_index, n_steps, pts, win, obs,
              omega0_n, k_hist, n_win, d_out, period_out, div_out, effort_weight, t, limit,
              rewards, terminated, truncated, ratios, reward_mode, lyap_weight, y, ypts,
              rate_out, kpi_on, kpi, noise_mode, rho, q_ou, prev, om_steps):
    """THE env step of sub-env ``i`` on the scalar kernel; row ``i`` is written only.

    `_step_pre` (action → Ω_k and Δξ; status 2 = noise block exhausted, then nothing
    changed), the kernel over the step's periods for ``x[i]`` (``dyn.advance_nb``, or
    `_kpi_periods` when ``kpi_on``) and the twin ``y[i]`` of reward="lyapunov", then
    `_step_post` (window, dispersion, observation, reward, flags). The single env calls
    it for its batch of one (`step_serial`); the vector env's `step_parallel` runs the
    same `_step_pre` and `_step_post` around the SIMD kernel (and this function when
    KPIs are recorded). The step counter ``t[i]`` counts the steps that advanced.
    """
    if not _step_pre(i, do_pre, a_in, a, mode, omega0, max_det, max_damp, sd, z, zlen, zpos,
                     delta, omegas, coef, status, effort, dxi, t, noise_mode, rho, q_ou, prev,
                     om_steps):
        return
    tab = tabs[tab_index[i]]
    if kpi_on:
        _kpi_periods(x[i], omegas[i], om_steps[i], coef[i], tab, n_steps, pts[i], kpi[i])
    else:
        _advance_env(x[i], omegas[i], om_steps[i], coef[i], tab, n_steps, pts[i])
    if reward_mode == 1:
        _advance_env(y[i], omegas[i], om_steps[i], coef[i], tab, n_steps, ypts[i])
    _step_post(i, x, pts, win, obs, a, omega0_n, k_hist, n_win, d_out, period_out, div_out,
               effort, effort_weight, t, limit, rewards, terminated, truncated, ratios,
               reward_mode, lyap_weight, y, rate_out)


@njit(cache=True)
def step_serial(run, do_pre, a_in, a, mode, omega0, max_det, max_damp, sd, z, zlen, zpos,
                delta, omegas, coef, status, effort, dxi, x, tabs, tab_index, n_steps, pts,
                win, obs, omega0_n, k_hist, n_win, d_out, period_out, div_out, effort_weight,
                t, limit, rewards, terminated, truncated, ratios, reward_mode, lyap_weight, y,
                ypts, rate_out, kpi_on, kpi, noise_mode, rho, q_ou, prev, om_steps):
    """`_step_env` over the sub-envs ``run``, one after another (the single env).

    Returns:
        ``(n_refill, n_bad)``: envs whose noise block ran out (not advanced: refill,
        `_pre` and call again without ``do_pre``) and envs with a non-finite action
        (not advanced, nothing changed).
    """
    for i in range(a_in.shape[0]):
        if run[i]:
            _step_env(i, do_pre, a_in, a, mode, omega0, max_det, max_damp, sd, z, zlen, zpos,
                      delta, omegas, coef, status, effort, dxi, x, tabs, tab_index, n_steps,
                      pts, win, obs, omega0_n, k_hist, n_win, d_out, period_out, div_out,
                      effort_weight, t, limit, rewards, terminated, truncated, ratios,
                      reward_mode, lyap_weight, y, ypts, rate_out, kpi_on, kpi, noise_mode,
                      rho, q_ou, prev, om_steps)
    return _count_status(run, do_pre, status)


@njit(cache=True)
def _count_status(run, do_pre, status):
    n_refill = 0
    n_bad = 0
    if do_pre:
        for i in range(run.shape[0]):
            if run[i]:
                if status[i] == 2:
                    n_refill += 1
                elif status[i] == 1:
                    n_bad += 1
    return n_refill, n_bad


@njit(cache=True, parallel=True)
def step_parallel_scalar(run, do_pre, a_in, a, mode, omega0, max_det, max_damp, sd, z, zlen,
                         zpos, delta, omegas, coef, status, effort, dxi, x, tabs, tab_index,
                         n_steps, pts, win, obs, omega0_n, k_hist, n_win, d_out, period_out,
                         div_out, effort_weight, t, limit, rewards, terminated, truncated,
                         ratios, reward_mode, lyap_weight, y, ypts, rate_out, kpi_on, kpi,
                         noise_mode, rho, q_ou, prev, om_steps):
    """`_step_env` over the sub-envs ``run`` in one parallel region (scalar kernel per env).

    The vector env's path while KPIs are recorded (`_kpi_periods` needs every RK4 step
    of one trajectory), and the pre-SIMD step kept for the benchmark (``Core.simd =
    False``). Every write goes to row ``i``: each sub-env's numbers are `step_serial`'s.
    """
    for i in prange(a_in.shape[0]):
        if run[i]:
            _step_env(i, do_pre, a_in, a, mode, omega0, max_det, max_damp, sd, z, zlen, zpos,
                      delta, omegas, coef, status, effort, dxi, x, tabs, tab_index, n_steps,
                      pts, win, obs, omega0_n, k_hist, n_win, d_out, period_out, div_out,
                      effort_weight, t, limit, rewards, terminated, truncated, ratios,
                      reward_mode, lyap_weight, y, ypts, rate_out, kpi_on, kpi, noise_mode,
                      rho, q_ou, prev, om_steps)
    return _count_status(run, do_pre, status)


@njit(cache=True)
def _simd_blocks(go, tab_index, n_tabs, twin):
    """The SIMD blocks of the trajectories to advance: the rows ``go``, grouped by table.

    A trajectory is ``2 i`` (env i's state x) or ``2 i + 1`` (its twin y, if ``twin``).
    Trajectories are listed table by table (the lanes of a block must read one mesh
    table), env i's x and y side by side (they share coefficients, so a block of them
    takes the uniform-coefficient loop whenever its envs' rows agree). A group starts a
    new block and an env's two entries sit at an even offset in it, so an env's x and y
    always fall in the same block (`step_parallel` steps a whole env per block).

    Returns:
        ``(traj, blocks)``: the trajectory list and (n_blocks, 2) ``(start, n_live)``
        into it; a block's lanes n_live..LANES-1 are padding (copies of its first lane).
    """
    n = go.shape[0]
    per_env = 2 if twin else 1
    traj = np.empty(n * per_env, dtype=np.int64)
    blocks = np.empty((n * per_env // dyn.LANES + n_tabs, 2), dtype=np.int64)
    m = 0
    nb = 0
    for tb in range(n_tabs):
        g0 = m
        for i in range(n):
            if go[i] and tab_index[i] == tb:
                traj[m] = 2 * i
                m += 1
                if twin:
                    traj[m] = 2 * i + 1
                    m += 1
        for s in range(g0, m, dyn.LANES):
            blocks[nb, 0] = s
            blocks[nb, 1] = min(dyn.LANES, m - s)
            nb += 1
    return traj, blocks[:nb]


@njit(cache=True)
def _advance_block(traj, start, n_live, x, y, omegas, om_steps, coef, tabs, tab_index,
                   n_steps, pts, ypts):
    """The SIMD kernel over the step's periods for one block of `_simd_blocks`.

    Lane q holds trajectory ``traj[start + q]`` (env i = traj // 2: x[i], or y[i] for an
    odd entry) with env i's coefficients and Ω's; every lane is bit-identical to
    `_advance_env` on that row alone (`dyn.lanes_period_nb`). Writes the points of x to
    ``pts[i]``, of y to ``ypts[i]``, and the final states to ``x[i]``, ``y[i]``.
    """
    w = np.empty(dyn.W_SIZE)
    rows = np.empty(dyn.LANES, dtype=np.int64)
    for q in range(dyn.LANES):
        tr = traj[start + q] if q < n_live else traj[start]
        i = tr >> 1
        rows[q] = i
        if tr & 1:
            dyn.set_lane_state_nb(w, q, y[i])
        else:
            dyn.set_lane_state_nb(w, q, x[i])
        dyn.set_lane_coefs_nb(w, q, coef[i])
    uniform = dyn.lanes_share_coefs_nb(w)
    tab = tabs[tab_index[rows[0]]]
    per_step = om_steps.shape[2] > 0  # noise="iid-step": one Ω per RK4 step
    for k in range(omegas.shape[1]):
        if per_step:
            dyn.lanes_period_nb(w, tab, n_steps, om_steps, rows, k, uniform)
        else:
            dyn.lanes_period_nb(w, tab, n_steps, omegas, rows, k, uniform)
        for q in range(n_live):
            tr = traj[start + q]
            if tr & 1:
                dyn.get_lane_state_nb(w, q, ypts[tr >> 1, k])
            else:
                dyn.get_lane_state_nb(w, q, pts[tr >> 1, k])
    for q in range(n_live):
        tr = traj[start + q]
        if tr & 1:
            dyn.get_lane_state_nb(w, q, y[tr >> 1])
        else:
            dyn.get_lane_state_nb(w, q, x[tr >> 1])


@njit(cache=True, parallel=True)
def step_parallel(run, do_pre, a_in, a, mode, omega0, max_det, max_damp, sd, z, zlen, zpos,
                  delta, omegas, coef, status, effort, dxi, x, tabs, tab_index, n_steps, pts,
                  win, obs, omega0_n, k_hist, n_win, d_out, period_out, div_out,
                  effort_weight, t, limit, rewards, terminated, truncated, ratios,
                  reward_mode, lyap_weight, y, ypts, rate_out, kpi_on, kpi, noise_mode, rho,
                  q_ou, prev, om_steps):
    """The vector env's step of the sub-envs ``run``: per-env code around the SIMD kernel.

    One ``prange`` over SIMD blocks (`_simd_blocks`: the envs ``run``, grouped by mesh
    table; for reward="lyapunov" env i's x and twin y are lanes of the same block). A
    block runs `_step_pre` for its envs, the SIMD kernel (`_advance_block`) on the
    lanes of the envs that advance, then `_step_post` for those envs: the functions
    `_step_env` runs, and every lane is bit-identical to the scalar kernel, so each
    sub-env's numbers are those of `step_serial`, bit for bit. One parallel region per
    step, not one per phase: each region's fork and join costs ~0.1 - 0.3 ms on a
    shared 2-core machine (gear_env/__init__.py). While KPIs are recorded (``kpi_on``,
    evaluation) it is `step_parallel_scalar`'s loop.
    """
    n = a_in.shape[0]
    if kpi_on:
        for i in prange(n):
            if run[i]:
                _step_env(i, do_pre, a_in, a, mode, omega0, max_det, max_damp, sd, z, zlen,
                          zpos, delta, omegas, coef, status, effort, dxi, x, tabs, tab_index,
                          n_steps, pts, win, obs, omega0_n, k_hist, n_win, d_out, period_out,
                          div_out, effort_weight, t, limit, rewards, terminated, truncated,
                          ratios, reward_mode, lyap_weight, y, ypts, rate_out, kpi_on, kpi,
                          noise_mode, rho, q_ou, prev, om_steps)
        return _count_status(run, do_pre, status)
    traj, blocks = _simd_blocks(run, tab_index, tabs.shape[0], reward_mode == 1)
    for b in prange(blocks.shape[0]):
        start = blocks[b, 0]
        lanes = np.empty(dyn.LANES, dtype=np.int64)
        n_live = 0
        ok = False
        for q in range(blocks[b, 1]):
            tr = traj[start + q]
            if tr & 1 == 0:  # env i's x; its twin y (if any) is the next entry
                ok = _step_pre(tr >> 1, do_pre, a_in, a, mode, omega0, max_det, max_damp, sd,
                               z, zlen, zpos, delta, omegas, coef, status, effort, dxi, t,
                               noise_mode, rho, q_ou, prev, om_steps)
            if ok:
                lanes[n_live] = tr
                n_live += 1
        if n_live == 0:
            continue
        _advance_block(lanes, 0, n_live, x, y, omegas, om_steps, coef, tabs, tab_index,
                       n_steps, pts, ypts)
        for q in range(n_live):
            tr = lanes[q]
            if tr & 1 == 0:
                _step_post(tr >> 1, x, pts, win, obs, a, omega0_n, k_hist, n_win, d_out,
                           period_out, div_out, effort, effort_weight, t, limit, rewards,
                           terminated, truncated, ratios, reward_mode, lyap_weight, y,
                           rate_out)
    return _count_status(run, do_pre, status)


@njit(cache=True, parallel=True)
def warmup_batch(xs, omegas, coefs, tabs, tab_index, n_steps, out, om_steps):
    """``dyn.advance_batch`` with a per-episode mesh table ``tabs[tab_index[j]]``.

    ``om_steps`` (m, W, N) are the step Ω's of noise="iid-step", else (m, W, 0). From
    `dyn.LANES` episodes on, the SIMD blocks of the vector step (`_simd_blocks`,
    `_advance_block`: grouped by table, same bits); fewer run the scalar kernel each
    (a single env's reset would fill one lane of four).
    """
    m = xs.shape[0]
    if m < dyn.LANES:
        for j in prange(m):
            _advance_env(xs[j], omegas[j], om_steps[j], coefs[j], tabs[tab_index[j]],
                         n_steps, out[j])
        return
    traj, blocks = _simd_blocks(np.ones(m, dtype=np.bool_), tab_index, tabs.shape[0], False)
    for b in prange(blocks.shape[0]):
        _advance_block(traj, blocks[b, 0], blocks[b, 1], xs, xs, omegas, om_steps, coefs,
                       tabs, tab_index, n_steps, out, out)


@dataclass
class EnvState:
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
        snoise: (n, K) the sensor noise of the K x13 readings in the observation.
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
            kpi=np.zeros((n, N_KPI)), d=np.zeros(n), period=np.zeros(n, dtype=np.int64),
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
        import copy

        out = {}
        for f in dataclasses.fields(self):
            val = getattr(self, f.name)
            out[f.name] = copy.deepcopy(val) if f.name in ("rng", "srng") else val.copy()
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


class CoreAccess:
    """What the single and the vector env expose of their :class:`Core` (``self._core``)."""

    _core: Core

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

    def get_state(self) -> EnvState:
        """A deep copy of everything that fixes the future of the env's episodes.

        The single env's state is a batch of one, the vector env's the whole batch.
        """
        return self._core.state.copy()


class Core:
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
        self.reward_mode = REWARDS.index(reward)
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

    # ------------------------------------------------------------------ the stream
    def refill(self, i: int) -> None:
        """Append a block of normals to env i's Δω stream (compacting its row)."""
        s = self.state
        mode, _, _, n_sub = self.cfg.noise_args
        block = noise_block(s.rng[i], s.sd[i], mode, NOISE_BLOCK * max(n_sub, 1))
        rest = s.z[i, s.zpos[i] : s.zlen[i]].copy()
        need = rest.shape[0] + block.shape[0]
        if need > s.z.shape[1]:
            z = np.zeros((s.num_envs, 2 * need))
            z[:, : s.z.shape[1]] = s.z
            s.z = z
        s.z[i, : rest.shape[0]] = rest
        s.z[i, rest.shape[0] : need] = block
        s.zlen[i] = need
        s.zpos[i] = 0

    def draw(self, i: int, a_in: np.ndarray, delta: np.ndarray, omegas: np.ndarray,
             om_steps: np.ndarray | None = None) -> None:
        """`_pre` for env i (refilling its stream as needed); raises on a bad action."""
        s, cfg = self.state, self.cfg
        mode, rho, q_ou, _ = cfg.noise_args
        om_steps = s.omegas_step[i] if om_steps is None else om_steps
        while True:
            status, pos, effort, _, dxi, prev = _pre(
                a_in, s.a[i], cfg.mode, s.omega0[i], cfg.max_detuning, cfg.max_damping,
                s.sd[i], s.z[i, : s.zlen[i]], int(s.zpos[i]), delta, omegas, s.coef[i],
                dyn.C_DXI, mode, rho, q_ou, s.prev[i], om_steps,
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
        warmup_batch(xs, omegas, coefs, self.tables, np.ascontiguousarray(s.tab_index[idx]),
                     cfg.steps_per_period, pts, om_steps)
        s.x[idx] = xs
        s.y[idx] = xs + LYAP_D0 * LYAP_DIR
        p = cfg.periods_per_step
        for j, i in enumerate(idx):
            d, period, diverged = _post(
                pts[j], s.win[i], self._obs_row(i), s.a[i], s.omega0_n[i], cfg.history,
                cfg.dispersion_window, MAX_PERIOD, FLOOR, HINT_TOL, OBS_CENTER[0],
                OBS_CENTER[1], OBS_SCALE[0], OBS_SCALE[1], self.ratios[i],
            )
            s.d[i], s.period[i], s.diverged[i] = d, period, diverged
            # warmup_periods >= periods_per_step: the last step's worth of periods
            s.omegas[i] = omegas[j, w - p :]
            s.delta[i] = delta[j, w - p :]
            s.omegas_step[i] = om_steps[j, w - p :]
            if self.sensed:
                s.snoise[i] = s.srng[i].normal(0.0, cfg.sensor_noise, cfg.history)
                sense(cfg, s, i)
        return pts, omegas, delta

    def _obs_row(self, i: int) -> np.ndarray:
        """Where `_post` writes env i's full observation."""
        return self.full_obs[i] if self.sensed else self.state.obs[i]

    # ------------------------------------------------------------------ step
    def run(self, run: np.ndarray, do_pre: bool, rewards, terminated,
            truncated) -> tuple[int, int]:
        """Call the step core (serial or parallel) on the envs ``run``: (n_refill, n_bad)."""
        s, cfg = self.state, self.cfg
        if self.parallel:
            fn = step_parallel if self.simd else step_parallel_scalar
        else:
            fn = step_serial
        obs = self.full_obs if self.sensed else s.obs
        return fn(run, do_pre, self.a_in, s.a, cfg.mode, s.omega0, cfg.max_detuning,
           cfg.max_damping, s.sd, s.z, s.zlen, s.zpos, s.delta, s.omegas, s.coef,
           self.status, s.effort, s.dxi, s.x, self.tables, s.tab_index,
           cfg.steps_per_period, self.pts, s.win, obs, s.omega0_n, cfg.history,
           cfg.dispersion_window, s.d, s.period, s.diverged, cfg.effort_weight, s.t,
           self.limit, rewards, terminated, truncated, self.ratios, self.reward_mode,
           self.lyapunov_weight, s.y, self.ypts, s.rate, self.record_kpis, s.kpi,
           *cfg.noise_args[:3], s.prev, s.omegas_step)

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
            m = min(cfg.periods_per_step, cfg.history)
            for i in np.flatnonzero(active):
                s.snoise[i, : cfg.history - m] = s.snoise[i, m:].copy()
                s.snoise[i, cfg.history - m :] = s.srng[i].normal(0.0, cfg.sensor_noise, m)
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
        big_t = k[KPI_T]
        if not big_t > 0.0:
            return {"dte_rms": math.nan, "contact_loss": math.nan,
                    "backside_impacts": math.nan, "peak_mesh_force": math.nan}
        mean = k[KPI_S1] / big_t
        var = max(k[KPI_S2] / big_t - mean * mean, 0.0)
        return {"dte_rms": math.sqrt(var), "contact_loss": k[KPI_LOSS] / big_t,
                "backside_impacts": k[KPI_BACK] / big_t, "peak_mesh_force": float(k[KPI_PEAK])}


def reobserve(cfg: EnvConfig, state: EnvState) -> None:
    """Recompute every env's observation, D and period from its window (in place).

    For a state whose window or last action was edited (e.g. a renormalised twin in a
    closed-loop Lyapunov exponent, `agents.evaluate`): `_post` with no new points.
    """
    none = np.empty((0, dyn.N_STATE))
    ratios = np.zeros(MAX_PERIOD)
    full = np.zeros(cfg.full_obs_dim, dtype=np.float32)
    for i in range(state.num_envs):
        d, period, _ = _post(
            none, state.win[i], full if cfg.observe == "x13" else state.obs[i], state.a[i],
            state.omega0_n[i], cfg.history,
            cfg.dispersion_window, MAX_PERIOD, FLOOR, HINT_TOL, OBS_CENTER[0],
            OBS_CENTER[1], OBS_SCALE[0], OBS_SCALE[1], ratios,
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
    z = np.where(np.isnan(z), POINT_BOUND, z)  # as _clip_finite
    obs = state.obs[i]
    obs[:k] = np.clip(z, -POINT_BOUND, POINT_BOUND)
    obs[k : k + cfg.n_act] = state.a[i]
    obs[k + cfg.n_act] = state.omega0_n[i]


def omega0_obs(omega0: float) -> float:
    """ω0 as observed: (ω0 - OMEGA_REF) / OMEGA_REF clipped to [-1, 1]."""
    x = (omega0 - OMEGA_REF) / OMEGA_REF
    return -1.0 if x < -1.0 else (1.0 if x > 1.0 else x)


