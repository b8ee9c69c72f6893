"""``gear-env reproduce --out DIR``: every result of the paper, recomputed with this model.

``reproduce(out; progress=True, quick=False) -> Path`` writes ``DIR/REPORT.md`` and its
PNG figures. Nothing here is tuned to the paper: the model is MODEL.md's with its
defaults, and the numbers in the report are whatever the model gives. Section 8 runs
the readings × claims study of :mod:`.sensitivity` (cached on disk per sweep).

This module is the driver: the settings and the computation of every section, in the
order of the run. The paper's claims and the claim table of section 0 are in
:mod:`.claims`, the rendering of REPORT.md from the collected results in :mod:`.report`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gear_env import _validate as v
from gear_env.analysis import bifurcation as bif
from gear_env.analysis import plotting
from gear_env.analysis import regime as reg
from gear_env.analysis import sensitivity as sens
from gear_env.analysis.chaosmap import chaos_map, map_figure
from gear_env.analysis.claims import (  # noqa: F401  (_regime_short: re-exported for callers)
    PAPER_OMEGAS,
    PAPER_ONSET,
    PAPER_VARIANCES,
    _agrees_regime,
    _claims,
    _hausdorff,
    _regime_short,
)
from gear_env.analysis.poincare import poincare_section
from gear_env.analysis.report import _render
from gear_env.analysis.timeseries import time_series
from gear_env.params import MODEL_NAMES, ModelParams


@dataclass(frozen=True)
class _Settings:
    n_bif: int
    n_bif_noise: int
    bif_transient: int
    bif_points: int
    step: float
    refine: float
    transient: int
    n_periods: int


FULL = _Settings(400, 230, 300, 150, 0.01, 0.001, reg.DEFAULT_TRANSIENT, reg.DEFAULT_N_PERIODS)
QUICK = _Settings(40, 30, 100, 40, 0.05, 0.01, 300, 400)


#: Section 9, the (ω, variance) chaos map (gear-env map): rows of Var(Δω), the paper's
#: three among them, on a log-like ladder from 1e-5 to 0.1 plus 0.
MAP_VARIANCES = (0.0, 1e-5, 5.22e-5, 0.000522, 0.0015, 0.00522, 0.015, 0.0522, 0.1)
#: (transient, averaging periods, seeds per cell) of the map, full and quick.
MAP_FULL = (500, 1000, 2)
MAP_QUICK = (100, 200, 1)


def reproduce(out, *, progress: bool = True, quick: bool = False, model: str = "default") -> Path:
    """Regenerate the paper's figures and table with this model into ``out/REPORT.md``.

    ``reproduce(out; progress=True, quick=False, model="default") -> Path``

    Args:
        out: Output directory (created if missing).
        progress: Show a tqdm progress bar over the tasks. Default True.
        quick: Coarse grids and short runs (for tests); the report says so. Default False.
        model: The named model (``ModelParams.preset``) every figure and table is drawn
            from: "default" (MODEL.md) or "printed". The first table compares both
            named models with the paper, claim by claim. Default "default".

    Returns:
        The path of REPORT.md.

    Raises:
        ValueError: If ``out`` cannot be created.
    """
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ValueError(f"`out` directory {str(out)!r} cannot be created: {exc.strerror}.") from None
    v.choice("model", model, MODEL_NAMES)
    s = QUICK if quick else FULL
    t_start = time.perf_counter()
    # ModelParams() is ModelParams.preset("default"); the call keeps tests' stand-ins working.
    base = ModelParams() if model == "default" else ModelParams.preset(model)
    tag = "" if model == "default" else f" [model {model}]"  # default figures unchanged
    variances = (0.0, *PAPER_VARIANCES)
    grid = reg._grid(0.46, 1.6, s.step)
    tasks = 5 + len(PAPER_OMEGAS) + 2 * len(PAPER_VARIANCES) + 1 + 4 + 2 * len(variances)
    tasks += sens.n_units(len(PAPER_VARIANCES)) + 1 + 2 * len(MODEL_NAMES)
    from tqdm.auto import tqdm

    bar = tqdm(total=tasks, desc="reproduce", unit="task", disable=not progress)
    figs: dict[str, str] = {}

    def step(desc: str) -> None:
        bar.set_postfix_str(desc)
        bar.update(1)

    # 1. Deterministic bifurcation diagram, up and down sweeps.
    w_bif = np.linspace(0.46, 1.6, s.n_bif)
    det = bif.bifurcation(base, w_bif, transient=s.bif_transient, n_points=s.bif_points,
                          direction="both")
    diverged = {"deterministic": det.n_diverged}
    figs["bif_det"] = plotting.bifurcation_figure(
        det, out / "bifurcation_deterministic.png",
        title="Deterministic bifurcation diagram (μ = 0.01), up (blue) and down (red) sweeps" + tag).name
    jump = np.array([_hausdorff(u[-32:, 12], d[-32:, 12]) > 0.02
                     for u, d in zip(det.up, det.down, strict=True)])
    hyst = reg._intervals(w_bif, jump)
    step("deterministic bifurcation")

    # 2. Regime sweep and Lyapunov curves at every variance (seed 0).
    sweeps = {}
    for var in variances:
        sweeps[var] = reg.classify_sweep(base, grid, variance=var, transient=s.transient,
                                         n_periods=s.n_periods)
        step(f"regime sweep, variance {var:g}")
    figs["lyap"] = plotting.lyapunov_figure(
        grid, {f"variance {var:g}": [r.lyapunov for r in sweeps[var]] for var in variances},
        out / "lyapunov_vs_omega.png", tol=reg.DEFAULT_LYAPUNOV_TOL,
        title="Largest Lyapunov exponent over ω (fresh start, seed 0)" + tag).name
    step("Lyapunov curves")

    # 3. The paper's ω values: 4-panel figures and regimes.
    named = []
    for w, paper_says in PAPER_OMEGAS:
        ts = time_series(base, w, transient=s.transient, n_periods=40, n_points=400)
        name = f"timeseries_omega_{w:.3f}.png"
        plotting.timeseries_figure(ts, out / name, title=f"ω = {w} (deterministic, μ = 0.01)" + tag)
        r = reg.classify(base, w, transient=s.transient, n_periods=s.n_periods)
        named.append((w, paper_says, r, name))
        step(f"ω = {w}")

    # 4. Stochastic bifurcation diagrams.
    w_noise = np.linspace(0.46, 1.6, s.n_bif_noise)
    noisy = {}
    for var in PAPER_VARIANCES:
        res = bif.bifurcation(base, w_noise, variance=var, transient=s.bif_transient,
                              n_points=s.bif_points, direction="both")
        diverged[f"variance {var:g}"] = res.n_diverged
        noisy[var] = plotting.bifurcation_figure(
            res, out / f"bifurcation_variance_{var:g}.png",
            title=f"Stochastic bifurcation diagram, Δω ~ N(0, {var:g}), seed 0" + tag).name
        step(f"stochastic bifurcation {var:g}")

    # 5. Poincaré maps at ω = 0.464 for each variance.
    secs = [poincare_section(base, 0.464, variance=var, transient=s.transient, n_points=500)
            for var in variances]
    figs["p464"] = plotting.poincare_grid_figure(
        secs, [f"variance {var:g}" for var in variances], out / "poincare_0.464_variances.png",
        title="Poincaré maps at ω = 0.464" + tag).name
    step("Poincaré maps at 0.464")

    # 6. Friction: μ = 0 against μ = 0.5.
    fric = {}
    for mu in (0.0, 0.5):
        p = base.replace(mu=mu)
        res = bif.bifurcation(p, w_bif, transient=s.bif_transient, n_points=s.bif_points,
                              direction="both")
        diverged[f"μ = {mu:g}"] = res.n_diverged
        b_name = plotting.bifurcation_figure(
            res, out / f"bifurcation_mu_{mu:g}.png",
            title=f"Deterministic bifurcation diagram, μ = {mu:g}" + tag).name
        step(f"bifurcation μ = {mu:g}")
        ts = time_series(p, 1.07, transient=s.transient, n_periods=40, n_points=400)
        t_name = f"timeseries_omega_1.07_mu_{mu:g}.png"
        plotting.timeseries_figure(ts, out / t_name, title=f"ω = 1.07, μ = {mu:g}" + tag)
        r = reg.classify(p, 1.07, transient=s.transient, n_periods=s.n_periods)
        amp = float(np.ptp(ts.states[:, 12]))
        fric[mu] = (b_name, t_name, r, amp, res)
        step(f"ω = 1.07, μ = {mu:g}")
    mu_sweeps = {mu: reg.classify_sweep(base.replace(mu=mu), grid, transient=s.transient,
                                        n_periods=s.n_periods) for mu in (0.0, 0.5)}
    same = [a.regime == b.regime and a.period == b.period
            for a, b in zip(mu_sweeps[0.0], mu_sweeps[0.5], strict=True)]
    mu_diff = (float(np.mean(same)), [float(w) for w, ok in zip(grid, same, strict=True) if not ok])
    step("regime sweeps μ = 0, 0.5")

    # 7. Chaos onset per variance: from 0.46, and from 0.8 (above this model's low window).
    onsets = {}
    for var in variances:
        for start in (0.46, 0.8):
            onsets[(var, start)] = reg.chaos_onset(
                base, variance=var, omega_from=start, step=s.step, refine=s.refine,
                transient=s.transient, n_periods=s.n_periods)
            step(f"onset, variance {var:g}, from {start}")
    # Seed dependence of the λ onset under noise (from 0.8, grid resolution only).
    seed_onsets = {}
    for var in PAPER_VARIANCES:
        seed_onsets[var] = [
            reg.chaos_onset(base, variance=var, omega_from=0.8, step=s.step, refine=s.step,
                            seed=seed, transient=s.transient, n_periods=s.n_periods).omega_lyapunov
            for seed in (1, 2)
        ]
        step(f"onset seeds, variance {var:g}")

    # 0. The claim-by-claim table: every named model, the run's own from sections 2, 5 and 7.
    claims = {}
    for name in MODEL_NAMES:
        own = name == model
        claims[name] = _claims(base if own else ModelParams.preset(name), s, w_bif,
                               onsets={var: onsets[(var, 0.8)] for var in variances} if own else None,
                               named=named if own else None, fric=fric if own else None,
                               variances=variances, tick=step)

    # 8. Sensitivity to the readings of the paper (issue 13), cached on disk per sweep.
    t_sens = time.perf_counter()
    study = sens.sensitivity_study(
        PAPER_VARIANCES, [w for w, _ in PAPER_OMEGAS], PAPER_ONSET, PAPER_OMEGAS, _agrees_regime,
        settings=sens.QUICK if quick else sens.FULL, tick=step)
    figs["sens_lyap"] = sens.lyapunov_figure(study, out / "sensitivity_lyapunov.png",
                                             PAPER_ONSET[0.0]).name
    figs["sens_onset"] = sens.onset_figure(study, out / "sensitivity_onsets.png", PAPER_ONSET).name
    sens_elapsed = time.perf_counter() - t_sens

    # 9. The (ω, variance) chaos map on the job layer (gear_env.analysis.chaosmap).
    t_map = time.perf_counter()
    m_tr, m_np, m_seeds = MAP_QUICK if quick else MAP_FULL
    cmap = chaos_map(base, grid, "variance", MAP_VARIANCES, seeds=m_seeds, transient=m_tr,
                     n_periods=m_np, workers=1 if quick else None)
    cmap.save(out / "chaos_map_variance.npz")
    figs["map"] = map_figure(cmap, out / "chaos_map_variance.png",
                             title="Chaos map over (ω, Var Δω): seed-mean λ and chaotic fraction" + tag).name
    map_elapsed = time.perf_counter() - t_map
    step("chaos map (ω, variance)")
    bar.close()
    elapsed = time.perf_counter() - t_start

    # Sweep statistics for the text.
    stats = {}
    for var in variances:
        res = sweeps[var]
        lam = np.array([r.lyapunov for r in res])
        disp = np.array([r.dispersion for r in res])
        chaotic = np.array([r.regime == "chaotic" for r in res])
        stats[var] = dict(
            n=len(res), chaotic=int(chaotic.sum()),
            qp=sum(r.regime == "quasi-periodic" for r in res),
            periodic=sum(r.regime == "periodic" for r in res),
            d_non=np.median(disp[~chaotic]) if (~chaotic).any() else math.nan,
            d_non90=np.quantile(disp[~chaotic], 0.9) if (~chaotic).any() else math.nan,
            d_ch=np.median(disp[chaotic]) if chaotic.any() else math.nan,
            lam_min=float(lam.min()), lam_max=float(lam.max()),
            windows=reg._intervals(grid, np.array([r.regime != "periodic" for r in res])),
            chaos_windows=reg._intervals(grid, chaotic),
        )

    text = _render(dict(
        model=model, s=s, quick=quick, elapsed=elapsed, figs=figs, named=named, noisy=noisy,
        fric=fric, mu_diff=mu_diff, onsets=onsets, stats=stats, variances=variances, hyst=hyst,
        seed_onsets=seed_onsets, claims=claims, study=study, sens_elapsed=sens_elapsed, cmap=cmap,
        map_elapsed=map_elapsed, diverged=diverged, sweeps=sweeps, grid=grid, mu_sweeps=mu_sweeps))
    path = out / "REPORT.md"
    tmp = path.with_suffix(".md.tmp")
    tmp.write_text(text)
    tmp.replace(path)  # atomic: a killed run never leaves half a report
    return path
