"""Episode sampling of the helical-gear envs: ω0, variance and plant; the Δω stream.

`sample_episode` draws an episode's (ω0, variance) and `sample_plant` its plant (the
``plant=`` draws) from the env's ``np_random``, in a fixed order; `noise_block` reads
the Δω stream ahead in blocks (the semantics of :mod:`gear_env.noise`).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from gear_env import _validate as v
from gear_env.envs.config import (
    NOISE_BLOCK,
    PLANT_KEYS,
    VARIANCE_MAX,
    WINDOW_STEP,
    EnvConfig,
    _number_or_range,
    _omega_in_range,
)
from gear_env.params import ModelParams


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


def plant_observation(cfg: EnvConfig, draws) -> np.ndarray:
    """The drawn plant as ``observe_plant`` shows it: one entry per ``plant=`` key, in [-1, 1].

    In the order of PLANT_KEYS: a range (lo, hi) maps its draw to 2 (x - lo)/(hi - lo) - 1
    (0 where lo = hi); the stiffness mode, row r of m modes, to 2 r/(m - 1) - 1 (0 for one
    mode). ``draws`` is ``(μ, xi_scale, f_at, row)`` as ``EnvState.plant`` keeps it.
    """
    values = dict(zip(PLANT_KEYS, draws, strict=True))
    out = np.empty(len(cfg.plant), dtype=np.float32)
    for j, (key, spec) in enumerate(cfg.plant):
        if key == "stiffness":
            lo, hi, x = 0.0, float(len(spec) - 1), float(values[key])
        else:
            (lo, hi), x = spec, float(values[key])
        out[j] = 0.0 if hi <= lo else min(max(2.0 * (x - lo) / (hi - lo) - 1.0, -1.0), 1.0)
    return out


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


def refill_stream(state, i: int, noise_mode: int, n_sub: int) -> None:
    """Append a block of normals to env i's Δω stream in ``state``, compacting its row.

    ``state`` holds the stream fields of ``EnvState`` (``z``, ``zlen``, ``zpos``, ``rng``,
    ``sd``); ``noise_mode`` and ``n_sub`` are ``EnvConfig.noise_args[0]`` and ``[3]``.
    The single-pair and the two-stage cores both refill through here.
    """
    s = state
    block = noise_block(s.rng[i], s.sd[i], noise_mode, NOISE_BLOCK * max(n_sub, 1))
    rest = s.z[i, s.zpos[i] : s.zlen[i]].copy()
    need = rest.shape[0] + block.shape[0]
    if need > s.z.shape[1]:
        z = np.zeros((s.z.shape[0], 2 * need))
        z[:, : s.z.shape[1]] = s.z
        s.z = z
    s.z[i, : rest.shape[0]] = rest
    s.z[i, rest.shape[0] : need] = block
    s.zlen[i] = need
    s.zpos[i] = 0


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
