"""Configuration of the helical-gear envs: `EnvConfig`, option parsing and the bounds.

The single and the vector env validate their constructor keywords here, into one frozen
:class:`EnvConfig`, and read the constants of the observation, the dispersion and the
operating bounds from here (so both envs agree bit for bit). No njit code, no state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from gear_env import _validate as v
from gear_env import dynamics as dyn
from gear_env.analysis.indicators import DEFAULT_FLOOR, DEFAULT_MAX_PERIOD
from gear_env.noise import NOISE_MODELS, check_noise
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
# The frequency band stays below 90 % of ω0, so that ω = ω0 (1 + max_detuning a) > 0.
MAX_DETUNING_MAX = 0.9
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
    observe_plant: bool = False
    model: str = "default"  # gear_env.params.MODEL_NAMES: the named model of params()

    @classmethod
    def build(cls, **kw: Any) -> EnvConfig:
        """Validate the raw constructor keywords; raise ``ValueError`` with one sentence."""
        control = v.choice("control", kw["control"], CONTROL_MODES)
        scenario = v.choice("scenario", kw["scenario"], SCENARIOS)
        omega0 = _number_or_range("omega0", kw["omega0"], allow_name="chaotic")
        run_up = _pair("run_up", kw["run_up"])
        max_detuning = v.in_range("max_detuning", kw["max_detuning"], 0.0, MAX_DETUNING_MAX)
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
        observe_plant = kw.get("observe_plant", False)
        if not isinstance(observe_plant, (bool, np.bool_)):
            raise ValueError(f"`observe_plant` must be True or False, got {observe_plant!r}.")
        if observe_plant and not kw.get("plant"):
            raise ValueError("`observe_plant` needs a plant= to draw and show, got "
                             f"plant={kw.get('plant')!r}.")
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
            observe_plant=bool(observe_plant),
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
        """Observation length: 2 K points, the last action, ω0 and D ("x13": K, a, ω0).

        With ``observe_plant`` the plant draws (`plant_observation`) follow.
        """
        if self.observe == "x13":
            return self.history + self.n_act + 1 + self.plant_obs_dim
        return self.full_obs_dim + self.plant_obs_dim

    @property
    def plant_obs_dim(self) -> int:
        """Entries of the drawn plant in the observation: one per ``plant=`` key, or 0."""
        return len(self.plant) if self.observe_plant else 0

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
        # The plant entries (observe_plant) are the last ones, in [-1, 1].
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
        low[self.full_obs_dim :] = -1.0
        high[self.full_obs_dim :] = 1.0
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
