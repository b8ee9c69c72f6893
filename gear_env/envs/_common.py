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

from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit

from gear_env import _validate as v
from gear_env import dynamics as dyn
from gear_env.analysis.indicators import (
    DEFAULT_FLOOR,
    DEFAULT_MAX_PERIOD,
    period_ratios_nb,
)
from gear_env.noise import MIN_FREQUENCY_FRACTION
from gear_env.params import STIFFNESS_MODES, ModelParams

CONTROL_MODES = ("frequency", "damping", "both")
SCENARIOS = ("constant", "run-up")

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
# info["regime_hint"] reads "period-p" only where D <= HINT_TOL (and then p is
# best_period's, with this tolerance). The analysis default (2e-3) is for noise-free
# orbits; at the default variance 0.00522 noisy period-1 orbits gave D = 0.05 - 0.09 and
# the non-periodic points 0.11 - 0.28 (omega 0.46 - 1.6, step 0.02, measured here).
HINT_TOL = 0.1
# best_period's rel_tol for noisy orbits: "about 1.5" (gear_env.analysis.indicators).
HINT_REL_TOL = 1.5
# Grid step of gear_env.analysis.regime.chaotic_windows (its default, used here).
WINDOW_STEP = 0.01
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


def _variances(value: Any) -> tuple[float, ...]:
    """Parse a variance or a non-empty list of variances to sample from."""
    if isinstance(value, (tuple, list, np.ndarray)):
        items = list(value)
        if not items:
            raise ValueError(f"`variance` must be a number >= 0 or a non-empty list, got {value!r}.")
        return tuple(v.nonnegative(f"variance[{i}]", x) for i, x in enumerate(items))
    return (v.nonnegative("variance", value),)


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

    @classmethod
    def build(cls, **kw: Any) -> EnvConfig:
        """Validate the raw constructor keywords; raise ``ValueError`` with one sentence."""
        control = v.choice("control", kw["control"], CONTROL_MODES)
        scenario = v.choice("scenario", kw["scenario"], SCENARIOS)
        omega0 = _number_or_range("omega0", kw["omega0"], allow_name="chaotic")
        run_up = _pair("run_up", kw["run_up"])
        max_detuning = v.in_range("max_detuning", kw["max_detuning"], 0.0, 0.9)
        cfg = cls(
            control=control,
            omega0=omega0,
            variance=_variances(kw["variance"]),
            mu=v.nonnegative("mu", kw["mu"]),
            stiffness=v.choice("stiffness", kw["stiffness"], STIFFNESS_MODES),
            max_detuning=max_detuning,
            max_damping=v.nonnegative("max_damping", kw["max_damping"]),
            periods_per_step=v.integer_at_least("periods_per_step", kw["periods_per_step"], 1),
            steps_per_period=v.integer_at_least(
                "steps_per_period", kw["steps_per_period"], dyn.MIN_STEPS_PER_PERIOD
            ),
            history=v.integer_at_least("history", kw["history"], 1),
            warmup_periods=v.integer_at_least("warmup_periods", kw["warmup_periods"], 0),
            effort_weight=v.nonnegative("effort_weight", kw["effort_weight"]),
            scenario=scenario,
            run_up=run_up,
            run_up_steps=v.integer_at_least("run_up_steps", kw["run_up_steps"], 1),
            dispersion_window=v.integer_at_least("dispersion_window", kw["dispersion_window"], 2),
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
    def obs_dim(self) -> int:
        """Observation length: 2 K points, the last action, ω0 and D."""
        return 2 * self.history + self.n_act + 2

    @property
    def buffer_len(self) -> int:
        """Rows of the Poincaré-point window kept per env."""
        return max(self.history, self.dispersion_window)

    def params(self) -> ModelParams:
        """The model of this env: MODEL.md defaults with ``mu`` and ``stiffness`` set."""
        return ModelParams(mu=self.mu, stiffness=self.stiffness)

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
            lo, hi = self.run_up
            return lo + (hi - lo) * min(step / self.run_up_steps, 1.0)
        return episode_omega0

    def observation_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Low and high float32 bounds of the observation (see the env's table)."""
        k, na = self.history, self.n_act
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
    key = (params, float(variance), int(steps_per_period))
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
        variance = v.nonnegative("options['variance']", options["variance"])
    elif len(cfg.variance) == 1:
        variance = cfg.variance[0]
    else:
        variance = cfg.variance[int(rng.integers(len(cfg.variance)))]
    if cfg.scenario == "run-up":
        if "omega0" in options:
            raise ValueError(
                f"`options['omega0']` cannot be set under scenario 'run-up' (ω0 follows "
                f"`run_up`), got {options['omega0']!r}."
            )
        return cfg.run_up[0], variance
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
    if isinstance(spec, tuple):
        return float(rng.uniform(spec[0], spec[1])), variance
    return float(spec), variance


def noise_block(rng: np.random.Generator, sd: float) -> np.ndarray:
    """The next NOISE_BLOCK normals N(0, sd²) of the env's stream, drawn as noise.py does.

    Normals of a ``Generator`` form one sequence whatever the block sizes, so reading
    ahead in blocks and skipping the draws below the floor in order (``_pre``) gives
    exactly the Δω of ``draw_delta_omega(rng, ω, variance, n)`` called step by step.
    """
    return rng.normal(0.0, sd, size=NOISE_BLOCK)


# ----------------------------------------------------------------------------------
# njit helpers around the kernel call
# ----------------------------------------------------------------------------------


@njit(cache=True)
def _pre(a_in, a, mode, omega0, max_det, max_damp, sd, z, pos, delta, omegas, coef, c_dxi):
    """Action → clipped action, Ω_k of the step's periods and Δξ (in place).

    Returns ``(status, pos, effort, omega_cmd, dxi)``; status 0 is ok, 1 a non-finite
    action, 2 an exhausted noise block (nothing consumed: refill and call again).
    """
    n_act = a_in.shape[0]
    for i in range(n_act):
        if not np.isfinite(a_in[i]):
            return 1, pos, 0.0, 0.0, 0.0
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
    if sd > 0.0:
        # noise.py: Δω ~ N(0, sd²), a draw with Ω < 0.05 ω is skipped for the next one.
        floor = (MIN_FREQUENCY_FRACTION - 1.0) * omega_cmd
        p = pos
        m = z.shape[0]
        k = 0
        while k < n:
            if p >= m:
                return 2, pos, effort, omega_cmd, dxi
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
    return 0, pos, effort, omega_cmd, dxi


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


def omega0_obs(omega0: float) -> float:
    """ω0 as observed: (ω0 - OMEGA_REF) / OMEGA_REF clipped to [-1, 1]."""
    x = (omega0 - OMEGA_REF) / OMEGA_REF
    return -1.0 if x < -1.0 else (1.0 if x > 1.0 else x)


#: The strings of ``info["regime_hint"]``, by best period (0: none found).
HINTS = ("aperiodic",) + tuple(f"period-{p}" for p in range(1, 257))


def hint(period: int) -> str:
    """``info["regime_hint"]`` for a best period (0 means none up to ``max_period``)."""
    return HINTS[period] if period < len(HINTS) else f"period-{period}"


MAX_PERIOD = DEFAULT_MAX_PERIOD  # the analysis' default: periods up to 16 read as periodic
FLOOR = DEFAULT_FLOOR  # the analysis' default noise floor η = 0.05
