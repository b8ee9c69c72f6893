"""``gear-env reproduce --out DIR``: every result of the paper, recomputed with this model.

``reproduce(out; progress=True, quick=False) -> Path`` writes ``DIR/REPORT.md`` and its
PNG figures. Nothing here is tuned to the paper: the model is MODEL.md's with its
defaults, and the numbers in the report are whatever the model gives. Section 8 runs
the readings × claims study of :mod:`.sensitivity` (cached on disk per sweep).
"""

from __future__ import annotations

import math
import platform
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
from gear_env.analysis.poincare import poincare_section
from gear_env.analysis.timeseries import time_series
from gear_env.params import MODEL_NAMES, ModelParams

#: The ω values the paper names, with what the paper reports there.
PAPER_OMEGAS = (
    (0.464, "single-period"),
    (0.473, "quasi-periodic"),
    (0.522, "single-period, after a jump"),
    (0.636, "2-period quasi-periodic"),
    (0.801, "quasi-periodic (multiple points)"),
    (1.06, "chaos (fractal Poincaré map)"),
    (1.069, "chaos onset"),
    (1.194, "periodic window"),
)
PAPER_VARIANCES = (0.000522, 0.00522, 0.0522)
#: Paper, table of critical meshing frequencies for chaos.
PAPER_ONSET = {0.0: 1.069, 0.000522: 1.05, 0.00522: 0.95, 0.0522: 0.9}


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


def _fmt(x, spec=".3f") -> str:
    return "—" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, spec)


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


def _render(d: dict) -> str:
    """The text of REPORT.md from the results `reproduce` computed."""
    text = _report(d["s"], d["quick"], d["elapsed"], d["figs"], d["named"], d["noisy"], d["fric"],
                   d["mu_diff"], d["onsets"], d["stats"], d["variances"], d["hyst"],
                   d["seed_onsets"], d,
                   _claims_report(d["model"], d["claims"], d["variances"], d["study"]))
    text += "\n" + _sensitivity_report(d["study"], d["figs"], d["sens_elapsed"])
    text += "\n" + _map_report(d["cmap"], d["figs"], d["map_elapsed"], d["onsets"])
    diverged = d["diverged"]
    n_div = sum(diverged.values())
    text += (
        "\n## Divergence check\n\n"
        + ("Every run stayed finite with |x| ≤ 1e3.\n" if n_div == 0 else
           f"{n_div} bifurcation values diverged (NaN, left out of the figures): "
           + ", ".join(f"{k}: {n}" for k, n in diverged.items() if n) + ".\n")
    )
    return text


#: How the report names its model (the first paragraph).
MODEL_TEXT = {
    "default": "The model is MODEL.md's with its default parameters",
    "printed": ("The model is the named model `printed` (`--model printed`, "
                "`ModelParams.preset(\"printed\")`): the paper's nondimensional equations as printed, "
                "with the bearing coupling k_i2·x13, and the contact-length mesh stiffness L(θ) its "
                "text names; every other parameter MODEL.md's"),
}

#: The ω values of the claim table: the paper's named points without 0.801 and 1.06
#: (quasi-periodic "multiple points" and the fractal map, both in section 2).
CLAIM_OMEGAS = (0.464, 0.473, 0.522, 0.636, 1.069, 1.194)
#: The local up/down sweep that looks for the jump near 0.522.
JUMP_RANGE = (0.46, 0.60)


@dataclass(frozen=True)
class Claims:
    """One named model's answer to each claim of the paper (the report's first table).

    Attributes:
        regimes: ω → ClassifyResult at the paper's ω values (`PAPER_OMEGAS`).
        jump: Intervals of the local sweep `JUMP_RANGE` where up and down differ.
        onsets: variance → OnsetResult of the scan from 0.8.
        friction: μ → (ClassifyResult at ω = 1.07, peak-to-peak x13 there).
    """

    regimes: dict
    jump: tuple
    onsets: dict
    friction: dict


def _claims(params: ModelParams, s: _Settings, w_bif: np.ndarray, *, onsets, named, fric,
            variances, tick) -> Claims:
    """The claims of the paper under ``params``; reuses the sections' results if given."""
    if named is not None:
        regimes = {w: r for w, _, r, _ in named}
    else:
        regimes = {w: reg.classify(params, w, transient=s.transient, n_periods=s.n_periods)
                   for w, _ in PAPER_OMEGAS}
    w_loc = w_bif[(w_bif >= JUMP_RANGE[0] - 1e-12) & (w_bif <= JUMP_RANGE[1] + 1e-12)]
    loc = bif.bifurcation(params, w_loc, transient=s.bif_transient, n_points=s.bif_points,
                          direction="both")
    jump = reg._intervals(w_loc, np.array([_hausdorff(u[-32:, 12], d[-32:, 12]) > 0.02
                                           for u, d in zip(loc.up, loc.down, strict=True)]))
    tick(f"claims {params.model}: regimes and jump")
    if onsets is None:
        onsets = {var: reg.chaos_onset(params, variance=var, omega_from=0.8, step=s.step,
                                       refine=s.refine, transient=s.transient,
                                       n_periods=s.n_periods) for var in variances}
    if fric is not None:
        friction = {mu: (f[2], f[3]) for mu, f in fric.items()}
    else:
        friction = {}
        for mu in (0.0, 0.5):
            p = params.replace(mu=mu)
            ts = time_series(p, 1.07, transient=s.transient, n_periods=40, n_points=400)
            r = reg.classify(p, 1.07, transient=s.transient, n_periods=s.n_periods)
            friction[mu] = (r, float(np.ptp(ts.states[:, 12])))
    tick(f"claims {params.model}: onsets and friction")
    return Claims(regimes, jump, onsets, friction)


def _map_onset(cmap, row: int, flags: np.ndarray, start: float = 0.8) -> float | None:
    """Lowest ω ≥ ``start`` of a map row where most seeds satisfy ``flags`` (M, N, K)."""
    ok = ~cmap.diverged[row]
    frac = np.where(ok, flags[row], False).sum(axis=1) / np.maximum(ok.sum(axis=1), 1)
    hits = np.flatnonzero((cmap.omega >= start - 1e-12) & (frac > 0.5))
    return float(cmap.omega[hits[0]]) if hits.size else None


def _map_report(cmap, figs: dict, elapsed: float, onsets) -> str:
    """Section 9: what the (ω, variance) map shows about the paper's onset table."""
    L: list[str] = []
    a = L.append
    o = cmap.options
    k = cmap.lyapunov.shape[2]
    chaotic = cmap.regime == 2
    scattered = np.nan_to_num(cmap.dispersion, nan=0.0) > reg.DEFAULT_DISPERSION_THRESHOLD
    a("## 9. The (ω, variance) chaos map")
    a("")
    a(f"`gear-env map` (the job layer, {elapsed:.0f} s): the regime of every cell of "
      f"{cmap.omega.size} ω values × {cmap.values.size} variances × {k} noise seed(s), from the "
      f"zero state, {o.get('transient')} transient + {o.get('n_periods')} averaging periods, "
      f"{o.get('steps_per_period')} RK4 steps per period. Chaotic = λ > "
      f"{reg.DEFAULT_LYAPUNOV_TOL:g} (the classifier of sections 1–6). The data are in "
      "`chaos_map_variance.npz`.")
    a("")
    a(f"![chaos map]({figs['map']})")
    a("")
    a("| variance | chaotic ω (majority of seeds) | λ onset from 0.8 | dispersion onset from 0.8 "
      "| paper's onset | section 6 (λ, from 0.8) |")
    a("|---|---|---|---|---|---|")
    rows = []
    for i, var in enumerate(cmap.values):
        ok = ~cmap.diverged[i]
        frac = np.where(ok, chaotic[i], False).sum(axis=1) / np.maximum(ok.sum(axis=1), 1)
        wins = _windows_text(reg._intervals(cmap.omega, frac > 0.5))
        lam_on = _map_onset(cmap, i, chaotic)
        d_on = _map_onset(cmap, i, scattered)
        paper = PAPER_ONSET.get(float(var))
        sec6 = onsets.get((float(var), 0.8))
        rows.append((float(var), lam_on, d_on))
        a(f"| {var:g} | {wins} | {_fmt(lam_on, '.2f')} | {_fmt(d_on, '.2f')} | "
          f"{'—' if paper is None else paper} | "
          f"{'—' if sec6 is None else _fmt(sec6.omega_lyapunov)} |")
    a("")
    det = next((w for v, w, _ in rows if v == 0.0), None)
    paper_rows = [(v, w) for v, w, _ in rows if v in PAPER_VARIANCES]
    first = float(cmap.omega[np.flatnonzero(cmap.omega >= 0.8 - 1e-12)[0]])
    at_start = [v for v, _, d in rows if d is not None and abs(d - first) < 1e-9]
    falls = all(w is not None and det is not None and w < det - 0.005 for _, w in paper_rows)
    below = [v for v, w in paper_rows if w is not None and det is not None and w < det - 0.005]
    shifts_up = bool(paper_rows) and paper_rows[-1][1] is not None and det is not None \
        and paper_rows[-1][1] > det + 0.005
    moved = ", ".join(f"{v:g}: {_fmt(w, '.2f')}" for v, w in paper_rows)
    a("**What it shows about the paper's onset table.** "
      f"By the exponent the first chaotic ω above 0.8 is {_fmt(det, '.2f')} without noise and "
      f"{moved} at the paper's three variances (paper: 1.069, 1.05, 0.95, 0.9). "
      + ("The exponent's onset does fall with the variance here. " if falls else
         "It does not fall towards the paper's values: the chaotic window above 0.8 stays near "
         "1.2 and, at the largest variances, narrows and shifts up (noise-induced order: two "
         "nearby states under the same Δω sequence synchronise). " if not below and shifts_up else
         "It does not fall below the noise-free value at every one of the paper's variances"
         + (f" (it does at {', '.join(f'{v:g}' for v in below)})" if below else "") + ". ")
      + f"The dispersion criterion (D > {reg.DEFAULT_DISPERSION_THRESHOLD:g}) already holds at "
      f"ω = {first:.2f}, the start of the search, for the variances "
      f"{', '.join(f'{v:g}' for v in at_start) or 'none'}: a scattered Poincaré map, which is "
      "what the paper's onset table reads, but which a noisy periodic orbit gives as well. "
      + ("Where the two criteria part, the table's falling onset is a property of the scatter "
         "criterion, not of the exponent, in this model (sections 6 and 8 reach the same answer)."
         if not falls and not below else
         "Here the exponent's onset moves below the noise-free value with the variance while the "
         "scatter criterion fires at the start: the falling onset of the paper's table is "
         "matched, in trend, by the exponent (section 0 compares both criteria with the paper)."))
    a("")
    return "\n".join(L)


def _hausdorff(a: np.ndarray, b: np.ndarray) -> float:
    """Hausdorff distance of two 1-D point sets (phase-independent attractor comparison)."""
    d = np.abs(a[:, None] - b[None, :])
    return float(max(d.min(axis=1).max(), d.min(axis=0).max()))


def _windows_text(ws) -> str:
    if not ws:
        return "none"
    return ", ".join(f"{a:.2f}" if f"{a:.2f}" == f"{b:.2f}" else f"{a:.2f}–{b:.2f}" for a, b in ws)


def _report(s, quick, elapsed, figs, named, noisy, fric, mu_diff, onsets, stats, variances,
            hyst, seed_onsets, d, claims_text) -> str:
    model = d["model"]
    L: list[str] = []
    a = L.append
    a("# Reproducing the paper with gear_env")
    a("")
    a("Generated by `gear-env reproduce` "
      f"({'QUICK mode: coarse grids, not the committed report' if quick else 'full settings'}; "
      f"{elapsed:.0f} s on {platform.machine()} with Python {platform.python_version()}). "
      + MODEL_TEXT[model] + "; nothing was tuned to the paper. "
      "Every number below is computed by this run.")
    a("")
    a("**How chaos is judged.** Two criteria are reported side by side:")
    a("")
    a(f"- *Lyapunov*: the largest Lyapunov exponent λ (Benettin, two trajectories sharing the Δω "
      f"sequence, per unit nondimensional time τ) exceeds {reg.DEFAULT_LYAPUNOV_TOL:g}. This is the "
      "definition used by `classify`.")
    a(f"- *Dispersion*: the dispersion of the last 32 Poincaré points (x13, x14) exceeds "
      f"{reg.DEFAULT_DISPERSION_THRESHOLD:g}, i.e. the Poincaré map is visibly scattered, which is "
      "what one reads off a bifurcation diagram. "
      "`D = min_{p≤16} RMS_k|x_{k+p}−x_k| / (√2·RMS_k|x_k−x̄| + RMS_k|x_k|)`, 0 for a period-p orbit.")
    a("")
    a(f"Sweeps: ω = 0.46 … 1.6 in steps of {s.step:g}, each point from the zero state, "
      f"{s.transient} transient + {s.n_periods} averaging mesh periods, 256 RK4 steps per period, "
      "noise seed 0. A periodic orbit of this model has λ ≈ −0.0028 = −ξ61, not a larger negative "
      "number: the axial and friction-direction coordinates are driven by the mesh but do not act "
      "back on it, so their damping rates −ξ_i1 are exponents of the full 14-state system.")
    a("")
    a(claims_text)

    a("## 1. Deterministic bifurcation diagram (ω 0.46–1.6)")
    a("")
    a(f"![deterministic bifurcation]({figs['bif_det']})")
    a("")
    st = stats[0.0]
    chaos_ws = st["chaos_windows"]
    a(f"Regimes on the grid ({st['n']} points): {st['periodic']} periodic, {st['qp']} quasi-periodic, "
      f"{st['chaotic']} chaotic. Chaotic ω: {_windows_text(chaos_ws)}; "
      f"all non-periodic windows: {_windows_text(st['windows'])}. "
      f"Up and down sweeps differ (coexisting attractors, jumps) at ω ∈ {_windows_text(hyst)}.")
    a("")
    a(f"![Lyapunov exponent]({figs['lyap']})")
    a("")

    a("## 2. Poincaré maps and time histories at the paper's ω values")
    a("")
    a("| ω | paper | this model | period | λ (per τ) | dispersion | agrees? |")
    a("|---|---|---|---|---|---|---|")
    for w, says, r, _ in named:
        agree = _agrees(says, r)
        a(f"| {w} | {says} | {r.regime} | {r.period if r.period is not None else '—'} | "
          f"{r.lyapunov:+.4f} | {r.dispersion:.2g} | {agree} |")
    a("")
    for w, _, _, name in named:
        a(f"![ω = {w}]({name})")
        a("")

    a("## 3. Stochastic bifurcation diagrams")
    a("")
    for var in PAPER_VARIANCES:
        st = stats[var]
        a(f"### Δω ~ N(0, {var:g})")
        a("")
        a(f"![variance {var:g}]({noisy[var]})")
        a("")
        a(f"Grid regimes: {st['periodic']} periodic, {st['qp']} quasi-periodic, {st['chaotic']} "
          f"chaotic (λ > {reg.DEFAULT_LYAPUNOV_TOL:g}). λ ranges over [{st['lam_min']:+.4f}, "
          f"{st['lam_max']:+.4f}]. Median dispersion: {_fmt(st['d_non'], '.3f')} at non-chaotic "
          f"points (90 % quantile {_fmt(st['d_non90'], '.3f')}), {_fmt(st['d_ch'], '.3f')} at "
          "chaotic points.")
        a("")

    a("## 4. Poincaré maps at ω = 0.464 for each variance")
    a("")
    a(f"![Poincaré 0.464]({figs['p464']})")
    a("")
    r464 = next(r for w, _, r, _ in named if w == 0.464)
    neg = all(d["sweeps"][var][0].lyapunov <= reg.DEFAULT_LYAPUNOV_TOL for var in variances)
    a(("The deterministic map is a single point (period 1, as in the paper). "
       if r464.regime == "periodic" and r464.period == 1 else
       f"The deterministic map is {r464.regime} (the paper: a single point). ")
      + ("Noise spreads it into a cloud whose size grows with the variance, while λ stays negative "
         f"(at ω = {d['grid'][0]:g} of the sweeps, every variance): the motion is a noisy periodic "
         "orbit, not chaos in the Lyapunov sense." if neg else
         "Noise spreads it into a cloud whose size grows with the variance; λ of the sweeps at "
         f"ω = {d['grid'][0]:g} is positive at some variance (section 6)."))
    a("")

    a("## 5. Friction: μ = 0 against μ = 0.5")
    a("")
    for mu in (0.0, 0.5):
        b_name, t_name, r, amp, _ = fric[mu]
        a(f"![bifurcation μ={mu:g}]({b_name})")
        a("")
        a(f"![ω = 1.07, μ={mu:g}]({t_name})")
        a("")
        a(f"At ω = 1.07, μ = {mu:g}: {r.regime}"
          f"{'' if r.period is None else f' (period {r.period})'}, λ = {r.lyapunov:+.4f}, "
          f"peak-to-peak x13 = {amp:.4f}.")
        a("")
    frac, differ = mu_diff
    a0, a5 = fric[0.0][3], fric[0.5][3]
    a(f"Peak-to-peak x13 at ω = 1.07 changes by {100 * (a5 / a0 - 1):+.2f} % from μ = 0 to μ = 0.5 "
      "(the paper: friction increases the amplitude in the meshing direction slightly).")
    a("")
    a(f"Regime and period agree between μ = 0 and μ = 0.5 at {100 * frac:.0f} % of the ω grid; "
      f"they differ at ω = {', '.join(f'{w:.2f}' for w in differ) if differ else 'no grid point'}. "
      "The friction terms enter only through μλ(θ) and μΛ(θ), and for this helical mesh λ(θ) lies "
      "in about [−0.12, 0.035] (friction largely cancels across the contact lines, MODEL.md), so "
      "even μ = 0.5 changes the mesh forces by a few per cent. "
      + ("This agrees with the paper's statement that friction does not alter the overall "
         "bifurcation structure but acts near the period-doubling and chaotic regions."
         if frac >= 0.9 else
         "The paper says friction does not alter the overall structure; here it changes the "
         "regime at more than 10 % of the grid."))
    a("")

    a("## 6. Chaos onset against noise variance")
    a("")
    a("Lowest ω above the start value at which the motion is chaotic, refined to "
      f"{s.refine:g}. The paper's numbers are in the second column.")
    a("")
    a("| variance | paper | λ criterion, from 0.46 | λ there | dispersion criterion, from 0.46 | "
      "λ criterion, from 0.8 | λ there | λ criterion from 0.8, seeds 1, 2 | "
      "dispersion criterion, from 0.8 | D there |")
    a("|---|---|---|---|---|---|---|---|---|---|")
    for var in variances:
        o1, o2 = onsets[(var, 0.46)], onsets[(var, 0.8)]
        seeds = ", ".join(_fmt(w, ".2f") for w in seed_onsets[var]) if var in seed_onsets else "—"
        a(f"| {var:g} | {PAPER_ONSET[var]} | {_fmt(o1.omega_lyapunov)} | "
          f"{_fmt(o1.lyapunov_at_onset, '+.4f')} | {_fmt(o1.omega_dispersion)} | "
          f"{_fmt(o2.omega_lyapunov)} | {_fmt(o2.lyapunov_at_onset, '+.4f')} | {seeds} | "
          f"{_fmt(o2.omega_dispersion)} | {_fmt(o2.dispersion_at_onset, '.3f')} |")
    a("")
    at_start = [f"{var:g}" for var in variances
                if onsets[(var, 0.8)].omega_dispersion is not None
                and abs(onsets[(var, 0.8)].omega_dispersion - 0.8) < 1e-9]
    if at_start:
        a(f"At variance {', '.join(at_start)} the dispersion criterion fires at the start value "
          "itself: the noise scatters the Poincaré map over the whole range, so this criterion "
          "gives no onset above the start, only 'scattered everywhere'.")
        a("")

    a("## 7. Where this model agrees with the paper, where it does not, and why")
    a("")
    det_chaos = onsets[(0.0, 0.8)].omega_lyapunov
    res = {w: r for w, _, r, _ in named}
    word = {"periodic": "periodic", "quasi-periodic": "quasi-periodic", "chaotic": "chaotic"}

    def at(w):
        r = res[w]
        return word[r.regime] + ("" if r.period is None else f" (period {r.period})")

    ok_named = [(w, says) for w, says, r, _ in named if _agrees_regime(says, r.regime)]
    bad_named = [(w, says) for w, says, r, _ in named if not _agrees_regime(says, r.regime)]
    # Period doubling before each deterministic chaotic window: period 2 or 4 orbits on the
    # grid within 0.05 below the window's start.
    g, det_sweep = d["grid"], d["sweeps"][0.0]
    doubled, plain = [], []
    for lo, hi in stats[0.0]["chaos_windows"]:
        before = [r.period for w, r in zip(g, det_sweep, strict=True) if lo - 0.05 - 1e-9 <= w < lo]
        (doubled if any(p in (2, 4, 8) for p in before) else plain).append((lo, hi))
    lam_seq = [onsets[(var, 0.8)].omega_lyapunov for var in variances]
    lam_falls = sens.falling([w for w in lam_seq])
    d46 = [onsets[(var, 0.46)].omega_dispersion for var in variances]
    d_falls = all(w is not None for w in d46) and d46[-1] < d46[0] and all(
        b <= a_ for a_, b in zip(d46[:-1], d46[1:], strict=False))
    a("**Agrees.**")
    a("")
    if ok_named:
        a("- The paper's regime at ω = " + ", ".join(f"{w} ({says})" for w, says in ok_named) + ".")
    jump = [h for h in hyst if h[1] < 0.6]
    if jump:
        a(f"- A jump near ω ≈ 0.52: up and down sweeps differ over {_windows_text(jump)}.")
    if doubled:
        a("- The route to chaos by period doubling: period-2 or period-4 orbits within 0.05 below "
          f"the chaotic window(s) {_windows_text(doubled)} (sweep of section 1, bifurcation "
          "diagram).")
    if mu_diff[0] >= 0.9:
        a(f"- Friction: μ = 0 and μ = 0.5 give the same regime at {100 * mu_diff[0]:.0f} % of the "
          "grid (section 5).")
    if d_falls:
        a("- Noise scatters the Poincaré map more as the variance grows, and the *dispersion* "
          "criterion therefore reports 'chaos' at lower ω for larger variance (from 0.46: "
          f"{', '.join(_fmt(w) for w in d46)}), the paper's trend.")
    if lam_falls:
        a("- The exponent's onset above 0.8 falls with the variance: "
          f"{', '.join(_fmt(w) for w in lam_seq)} against 1.069, 1.05, 0.95, 0.9 (the paper's "
          "trend, not its values).")
    a("")
    a("**Disagrees.**")
    a("")
    a(f"- Deterministic chaos onset above 0.8: {_fmt(det_chaos)} here against 1.069 in the paper; "
      f"this model is {at(1.06)} at ω = 1.06, {at(1.069)} at 1.069 and {at(1.194)} at 1.194 "
      "(the paper: chaos, chaos, a periodic window)."
      + (f" Chaotic windows without a period-2 or -4 orbit just below: {_windows_text(plain)}."
         if plain else ""))
    qp_bad = [w for w, says in bad_named if "quasi" in says.lower()]
    if qp_bad:
        a("- Quasi-periodic motion at " + ", ".join(f"{w}" for w in qp_bad) + " (paper) is "
          + "; ".join(f"{at(w)} at {w}" for w in qp_bad) + " here.")
    if not lam_falls:
        a("- With the Lyapunov criterion, noise does *not* move the onset down "
          f"({', '.join(_fmt(w) for w in lam_seq)} at variance 0 … 0.0522): with a shared Δω "
          "sequence the exponent of the random dynamical system stays at about −ξ61 over most of the "
          "range (noise-induced synchronisation: the noise scatters the state, but two nearby "
          "states scatter together). The paper's onset table matches the dispersion criterion (a "
          "scattered Poincaré map), which does not distinguish chaos from a noisy periodic orbit.")
    else:
        a("- The values of the noisy onsets: the exponent's "
          f"{', '.join(_fmt(w) for w in lam_seq[1:])} against 1.05, 0.95, 0.9; the dispersion "
          "criterion's from 0.8: "
          f"{', '.join(_fmt(onsets[(var, 0.8)].omega_dispersion) for var in variances[1:])} "
          "(section 0 compares both criteria with the paper).")
    a("")
    a("**Why.** The paper is incomplete, and MODEL.md records each choice that fills a gap: the "
      "paper prints k_i2·x13 where its own meshing force needs the backlash f(x13); its μη "
      "friction factor counts μ twice; the sliding-direction weighting, the stiffness k_i2, "
      "initial state, step size, transient and the way chaos was judged are not given. Any of "
      "these moves bifurcation points in ω. The paper judges chaos from figures; a Lyapunov "
      "exponent is the quantitative test, and under noise the two criteria answer different "
      "questions. The model was not adjusted to bring the numbers closer. Section 8 measures how "
      "far each documented reading of the paper moves these results."
      + (" This run uses the readings of the named model `printed` (the printed coupling k_i2·x13 "
         "and the contact-length stiffness), the closest of section 8; the other gaps remain."
         if model == "printed" else ""))
    a("")
    return "\n".join(L)


def _agrees(paper_says: str, r) -> str:
    return "yes" if _agrees_regime(paper_says, r.regime) else "no"


def _agrees_regime(paper_says: str, regime: str) -> bool:
    says = paper_says.lower()
    if "chaos" in says:
        return regime == "chaotic"
    if "quasi" in says:
        return regime == "quasi-periodic"
    return regime == "periodic"


def _sensitivity_report(study: sens.StudyResult, figs: dict, elapsed: float) -> str:
    L: list[str] = []
    a = L.append
    st = study.settings
    det = {r.reading.model: r for r in study.readings}
    rows = [(r, det[r.reading.model]) for r in (*study.readings, *study.noise_rows)]
    cells = {id(r): sens.claim_cells(r, PAPER_ONSET, PAPER_OMEGAS, _agrees_regime, d) for r, d in rows}
    n_claims = len(next(iter(cells.values())))
    a("## 8. Sensitivity: which reading of the paper gives its numbers?")
    a("")
    a("The paper leaves choices open (MODEL.md, \"Readings of the paper\"). Each reading is a "
      "documented option of `ModelParams` or of the noise model, with MODEL.md's choice the default; "
      "this section runs the full factorial — bearing coupling `k_i2·f(x13)` (MODEL.md) or "
      "`k_i2·x13` (printed) × friction factor μλ(θ) (MODEL.md), μη with η = ±1 (printed "
      "nondimensional equations), or μ²η (the printed μ η F_f with F_f = μ F_m) × stiffness constant "
      "or from the contact length — and each noise model (`iid-step`: the variance per RK4 step; "
      f"`ou`: Ornstein–Uhlenbeck with correlation time {sens.OU_TAU:g} mesh periods, one pinion "
      "revolution, stationary variance = the paper's) on the default and on the closest reading. "
      "**Nothing is fitted**: every option is a reading of the paper's text or a physically "
      "motivated noise model, and no parameter was tuned toward the paper's numbers.")
    a("")
    a(f"Method: deterministic sweep ω = 0.46 … 1.6 step {st.det_step:g}; onsets scanned above 0.8 "
      f"(deterministic on that grid, under noise on 0.8 … 1.6 step {st.noise_step:g}), the bracket "
      "before the first point past the threshold rescanned at "
      f"{', '.join(f'{x:g}' for x in st.det_refine) or 'no finer step'} (deterministic) and "
      f"{', '.join(f'{x:g}' for x in st.noise_refine) or 'no finer step'} (noise). Each point from "
      f"the zero state, {st.transient} + {st.n_periods} mesh periods, {st.steps_per_period} RK4 "
      f"steps per period, seed {st.seed}; the regime rules of sections 1–6. "
      f"{study.n_points} ω points; computing them took {study.compute_seconds:.0f} s (summed over "
      f"the sweeps, as recorded when each was computed); this run took {elapsed:.0f} s (every "
      "sweep is cached on disk, so a rerun or a resumed run takes seconds).")
    a("")
    a("Agreement: the deterministic onset within ±0.01 of 1.069; the onsets under noise within "
      "±0.01 of 1.05 (variance 0.000522) and ±0.025 of 0.95 and 0.9 (printed to 0.05); a criterion "
      "firing at the scan start 0.8 (≤0.80: the map is scattered everywhere) is no onset; 'falls' "
      "= strictly decreasing from variance 0 to 0.0522; regimes P periodic, QP quasi-periodic, "
      "C chaotic against the paper's words. ✓ agrees, ✗ does not.")
    a("")
    heads = (["reading", "onset det. (1.069)"]
             + [f"λ onset {v:g} ({PAPER_ONSET[v]})" for v in PAPER_VARIANCES] + ["λ onset falls"]
             + [f"D onset {v:g} ({PAPER_ONSET[v]})" for v in PAPER_VARIANCES] + ["D onset falls"]
             + [f"{w} ({_short(says)})" for w, says in PAPER_OMEGAS]
             + ["agreed", "chaotic windows (det., λ)"])
    a("| " + " | ".join(heads) + " |")
    a("|" + "---|" * len(heads))
    for r, d in rows:
        mark = " (MODEL.md)" if r.reading == sens.factorial()[0] else ""
        c = cells[id(r)]
        body = [f"{t} {'✓' if ok else '✗'}" for t, ok in c]
        n_ok = sum(ok for _, ok in c)
        a(f"| {r.reading.label}{mark} | " + " | ".join(body)
          + f" | {n_ok}/{n_claims} | {_windows_text(d.windows)} |")
    a("")
    a(f"![λ under each reading]({figs['sens_lyap']})")
    a("")
    a(f"![onsets under each reading]({figs['sens_onset']})")
    a("")
    both = [r for r, _ in rows if cells[id(r)][0][1] and (cells[id(r)][4][1] or cells[id(r)][8][1])]
    det_ok = [r for r, _ in rows if cells[id(r)][0][1]]
    fall_ok = [r for r, _ in rows if cells[id(r)][4][1] or cells[id(r)][8][1]]
    closest = next(r for r in study.readings if r.reading == study.closest)
    claim_names = heads[1:-2]
    hits = []
    for j, name in enumerate(claim_names):
        who = [r.reading.label for r, _ in rows if cells[id(r)][j][1]]
        if who and len(who) < len(rows):
            hits.append(f"{name}: {'; '.join(who)}")
    everyone = [name for j, name in enumerate(claim_names) if all(cells[id(r)][j][1] for r, _ in rows)]
    nobody = [name for j, name in enumerate(claim_names) if not any(cells[id(r)][j][1] for r, _ in rows)]
    cc = cells[id(closest)]
    a("**Answer.** " + (
        "Yes: " + "; ".join(r.reading.label for r in both) + " reproduce(s) both the deterministic "
        "onset 1.069 ± 0.01 and an onset that falls with the variance."
        if both else
        "No documented reading reproduces both the deterministic onset 1.069 ± 0.01 and an onset "
        "that falls with the variance."))
    a(f"Deterministic onset within ±0.01 of 1.069: "
      f"{'; '.join(r.reading.label for r in det_ok) if det_ok else 'no reading'}. "
      f"Onset falling with variance (either criterion): "
      f"{'; '.join(r.reading.label for r in fall_ok) if fall_ok else 'no reading or noise model'}. "
      f"The closest reading (most claims agreed, then nearest deterministic onset) is "
      f"**{study.closest.label}**: {sum(ok for _, ok in cc)}/{n_claims} claims, deterministic "
      f"onset {cc[0][0]} against 1.069, λ onsets {', '.join(t for t, _ in cc[1:4])} and "
      f"dispersion onsets {', '.join(t for t, _ in cc[5:8])} against 1.05, 0.95, 0.9.")
    a("")
    a(_main_effects(study))
    a("")
    a(_implication(study, cc, n_claims, bool(both), nobody))
    a("")
    a(f"Claims every row reproduces: {', '.join(everyone) or 'none'}. Claims no row reproduces: "
      f"{', '.join(nobody) or 'none'}. Claims only some rows reproduce:")
    a("")
    for h in hits:
        a(f"- {h}")
    a("")
    return "\n".join(L)


def _main_effects(study: sens.StudyResult) -> str:
    """Shift of the deterministic onset when one option changes, the others held."""
    od = {r.reading: r.onset_det.omega for r in study.readings if r.onset_det is not None}
    parts = []
    for name, base, alts in (("coupling", "backlash", ("linear",)),
                             ("friction", "lambda", ("eta", "eta-mu2")),
                             ("stiffness", "constant", ("contact-length",))):
        for alt in alts:
            d = []
            for r0, w0 in od.items():
                if getattr(r0, name) != base or w0 is None:
                    continue
                w1 = od.get(sens.Reading(**{**{k: getattr(r0, k) for k in
                                               ("coupling", "friction", "stiffness")}, name: alt}))
                if w1 is not None:
                    d.append(w1 - w0)
            if d:
                parts.append(f"{name} {base} → {alt}: {np.mean(d):+.3f} on average "
                             f"({min(d):+.3f} … {max(d):+.3f} over the other options)")
    return ("**What moves the onset.** Change of the deterministic onset when one option "
            "changes and the others are held: " + "; ".join(parts) + ".")


def _implication(study: sens.StudyResult, cc, n_claims: int, both: bool, nobody) -> str:
    c = study.closest
    falls = cc[4][1] or cc[8][1]
    text = (f"**What it implies.** The reading closest to the paper is {c.label}"
            + (" — the paper's equations as printed (k_i2·x13)" if c.coupling == "linear" else "")
            + (" with a contact-length (time-varying) mesh stiffness, which the paper's text names "
               "(\"time-varying meshing stiffness\") but its nondimensional equations do not print"
               if c.stiffness == "contact-length" else "")
            + f". It agrees with {sum(ok for _, ok in cc)} of {n_claims} claims: deterministic "
              f"onset {cc[0][0]} against 1.069")
    if falls:
        text += (", and an onset that falls with the variance by the Lyapunov criterion "
                 f"({cc[0][0]}, {', '.join(t for t, _ in cc[1:4])} against 1.069, 1.05, 0.95, 0.9): "
                 "the paper's trend, though not its values")
    if both:
        text += ". This reading reproduces the paper's onset and its fall with the variance."
        return text
    text += (". That the paper's numbers are closest under this reading suggests its figures were "
             "computed from the equations as printed rather than from its definition of F_m"
             if c.coupling == "linear" else ".")
    text += (f". No documented reading or noise model reproduces {', '.join(nobody)}"
             if nobody else ". Every claim is reproduced by some row, but no row reproduces all")
    text += (", so some choice the paper does not document (step size, transient, initial state, "
             "how chaos was judged from the figures) remains. The study uses one noise seed (0).")
    return text


def _short(says: str) -> str:
    s = says.lower()
    return "C" if "chaos" in s else ("QP" if "quasi" in s else "P")


def _regime_short(r) -> str:
    """P1, P2, ... (periodic with its period), QP or C."""
    short = {"periodic": "P", "quasi-periodic": "QP", "chaotic": "C"}[r.regime]
    return short + ("" if r.period is None else str(r.period))


def _onset_cell(w, target: float, tol: float, start: float = 0.8) -> tuple[str, bool, float | None]:
    """(text, agrees?, ω or None) of one onset: 'at the scan start' and none are no onset."""
    if w is None:
        return "none", False, None
    if abs(w - start) < 1e-9:
        return f"≤{start:.2f}", False, None
    return f"{w:.3f}", abs(w - target) <= tol + 1e-9, w


def _mark(text: str, ok: bool) -> str:
    return f"{text} {'✓' if ok else '✗'}"


def _claim_rows(c: Claims, variances) -> list[tuple[str, str, tuple[str, bool], tuple[str, bool]]]:
    """(claim, paper, λ cell, D cell) rows of one model; a cell is (text, agrees?)."""
    thr = reg.DEFAULT_DISPERSION_THRESHOLD
    rows = []

    def regime_cells(w):
        r = c.regimes[w]
        return f"{_regime_short(r)}, λ = {r.lyapunov:+.4f}", r, f"D = {r.dispersion:.2g}"

    for w, claim, says, want, scattered in (
        (0.464, "P1 at 0.464", "single-period", "P1", False),
        (0.473, "quasi-periodic at 0.473", "quasi-periodic", "QP", True),
        (0.636, "2-period quasi-periodic at 0.636", "2-period quasi-periodic", "QP", True),
        (1.069, "chaos at 1.069", "chaos", "C", True),
        (1.194, "periodic window at 1.194", "periodic window", "P", False),
    ):
        lt, r, dt = regime_cells(w)
        ok = {"P1": r.regime == "periodic" and r.period == 1, "QP": r.regime == "quasi-periodic",
              "C": r.regime == "chaotic", "P": r.regime == "periodic"}[want]
        d_ok = (r.dispersion > thr) == scattered
        rows.append((claim, says, (lt, ok), (dt + (" scattered" if r.dispersion > thr else ""), d_ok)))
    # The jump: up and down sweeps differ near 0.522, and the motion there is period 1.
    near = [(a, b) for a, b in c.jump if b >= 0.50 - 1e-9 and a <= 0.54 + 1e-9]
    lt, r, dt = regime_cells(0.522)
    ok = bool(near) and r.regime == "periodic" and r.period == 1
    rows.insert(2, ("jump at 0.522 (then P1)", "single-period, after a jump",
                 (f"up ≠ down at {_windows_text(near) or 'no ω in 0.50–0.54'}; {lt}", ok),
                 (dt, r.dispersion <= thr)))
    # The onsets, scanned from 0.8.
    seq = {"l": [], "d": []}
    for var in variances:
        o = c.onsets[var]
        tol = 0.01 if var == 0.0 else sens.onset_tolerance(var)
        lt, lok, lw = _onset_cell(o.omega_lyapunov, PAPER_ONSET[var], tol)
        dt, dok, dw = _onset_cell(o.omega_dispersion, PAPER_ONSET[var], tol)
        seq["l"].append(lw)
        seq["d"].append(dw)
        name = "chaos onset (no noise)" if var == 0.0 else f"onset, variance {var:g}"
        rows.append((name, f"{PAPER_ONSET[var]}", (lt, lok), (dt, dok)))
    fl, fd = sens.falling(seq["l"]), sens.falling(seq["d"])
    rows.append(("onset falls with the variance", "1.069 → 1.05 → 0.95 → 0.9",
                 ("yes" if fl else "no", fl), ("yes" if fd else "no", fd)))
    (r0, a0), (r5, a5) = c.friction[0.0], c.friction[0.5]
    change = 100 * (a5 / a0 - 1)
    same = r0.regime == r5.regime and r0.period == r5.period
    ok = 0 < change < 10 and same
    rows.append(("friction μ 0 → 0.5 at ω = 1.07", "amplitude slightly up, structure kept",
                 (f"p-p x13 {change:+.2f} %, regime {'kept' if same else 'changed'}", ok),
                 (f"D {r0.dispersion:.2g} → {r5.dispersion:.2g}",
                  (r0.dispersion > thr) == (r5.dispersion > thr))))
    return rows


def _claims_report(model: str, claims: dict, variances, study) -> str:
    """Section 0: the paper's claims against every named model, both chaos criteria."""
    L: list[str] = []
    a = L.append
    names = sorted(claims, key=lambda n: (n != "printed", n))  # printed first, as the paper's
    rows = {n: _claim_rows(claims[n], variances) for n in names}
    a("## 0. The paper's claims, claim by claim: the paper, `printed` and `default`")
    a("")
    a("Each named model (`--model`, `ModelParams.preset`) under the settings of sections 2, 5 "
      "and 6 (this run's model: the same results as those sections). λ: the exponent criterion "
      "(regime by `classify`, onset = first ω ≥ 0.8 with λ > "
      f"{reg.DEFAULT_LYAPUNOV_TOL:g}); D: the dispersion criterion (a scattered Poincaré map, D > "
      f"{reg.DEFAULT_DISPERSION_THRESHOLD:g}). Onsets refined to the step of section 6; "
      "'≤0.80': the criterion fires at the scan start (scattered everywhere, no onset); "
      "tolerances as in section 8 (±0.01 for 1.069 and 1.05, ±0.025 for 0.95 and 0.9); the jump "
      f"from a local up/down sweep over {JUMP_RANGE[0]}–{JUMP_RANGE[1]}; friction: peak-to-peak "
      "x13 and the regime at ω = 1.07, 'slightly' = between 0 and +10 %. ✓ agrees, ✗ does not.")
    a("")
    head = ["claim", "paper"]
    for n in names:
        head += [f"`{n}`: λ", f"`{n}`: D"]
    a("| " + " | ".join(head) + " |")
    a("|" + "---|" * len(head))
    first = rows[names[0]]
    for i, (claim, says, _, _) in enumerate(first):
        cells = [claim, says]
        for n in names:
            _, _, lc, dc = rows[n][i]
            cells += [_mark(*lc), _mark(*dc)]
        a("| " + " | ".join(cells) + " |")
    tot = ["**agreed**", ""]
    for n in names:
        tot += [f"{sum(r[2][1] for r in rows[n])}/{len(rows[n])}",
                f"{sum(r[3][1] for r in rows[n])}/{len(rows[n])}"]
    a("| " + " | ".join(tot) + " |")
    a("")
    a(_criterion_text(names, claims, variances, study))
    a("")
    return "\n".join(L)


def _criterion_text(names, claims, variances, study) -> str:
    """Which chaos criterion the paper's scatter-based judgement most likely matches."""
    noisy = [v for v in variances if v > 0]

    def dev(n, attr):
        """Mean |onset − paper| over the variances with an onset above the start, and misses."""
        ds, miss = [], 0
        for var in variances:
            w = getattr(claims[n].onsets[var], attr)
            if w is None or abs(w - 0.8) < 1e-9:
                miss += 1
            else:
                ds.append(abs(w - PAPER_ONSET[var]))
        return (float(np.mean(ds)) if ds else math.nan), miss

    parts = []
    for n in names:
        o = claims[n].onsets
        det_l, det_d = o[0.0].omega_lyapunov, o[0.0].omega_dispersion
        at_start = [f"{v:g}" for v in noisy if o[v].omega_dispersion is not None
                    and abs(o[v].omega_dispersion - 0.8) < 1e-9]
        (ml, nl), (md, nd) = dev(n, "omega_lyapunov"), dev(n, "omega_dispersion")
        parts.append(
            f"`{n}`: without noise λ onset {_fmt(det_l)} and D onset {_fmt(det_d)}; under noise D "
            + (f"fires at the scan start at variance {', '.join(at_start)}" if at_start else
               "gives an onset above the start at every variance")
            + f"; the λ onsets lie {_fmt(ml)} on average from the paper's ({nl} of "
            f"{len(variances)} missing), the D onsets {_fmt(md)} ({nd} missing)")
    ou_text, ou_hits = "", 0
    for r in study.noise_rows:
        if r.reading.noise != "ou":
            continue
        d = [r.onsets.get((v, "dispersion")) for v in noisy]
        hits = sum(sens._onset_ok(x, PAPER_ONSET[v], sens.onset_tolerance(v))
                   for x, v in zip(d, noisy, strict=True))
        ou_hits = max(ou_hits, hits)
        ou_text += (f" With Ornstein–Uhlenbeck noise (section 8, {r.reading.label}) the D onsets "
                    f"are {', '.join(sens._fmt_onset(x) for x in d)} against "
                    f"{', '.join(str(PAPER_ONSET[v]) for v in noisy)} ({hits} within tolerance).")
    close = all(o.omega_lyapunov is not None and o.omega_dispersion is not None
                and abs(o.omega_lyapunov - o.omega_dispersion) <= 0.01
                for o in (claims[n].onsets[0.0] for n in names))
    any_start = any(claims[n].onsets[v].omega_dispersion is not None
                    and abs(claims[n].onsets[v].omega_dispersion - 0.8) < 1e-9
                    for n in names for v in noisy)
    l_best = min(names, key=lambda n: (dev(n, "omega_lyapunov")[1], dev(n, "omega_lyapunov")[0]))
    text = (
        "**Which criterion matches the paper's judgement.** The paper judges chaos from its "
        "figures — a 'fractal' Poincaré map, a scattered bifurcation diagram — which is the "
        "dispersion criterion D by construction, not the exponent. " + "; ".join(parts) + ". "
        + ("Without noise the two criteria give the same onset within 0.01, so the deterministic "
           "claims do not separate them. " if close else
           "Even without noise the two criteria give different onsets. ")
    )
    if any_start:
        text += ("Under noise read as one Δω draw per mesh period a scattered map is not "
                 "necessarily chaos (a noisy periodic orbit, λ < 0, scatters too): where D fires "
                 "at the scan start, a scatter judgement finds 'chaos' everywhere, not an onset "
                 "that falls from 1.05 to 0.9.")
    text += ou_text
    if ou_hits >= 2:
        text += (" The paper's scatter-based judgement therefore most likely matches the "
                 "dispersion criterion on a noise correlated over many mesh periods (its falling "
                 "onsets come out of D there), while under an independent draw per period only "
                 f"the exponent gives a falling onset (closest: `{l_best}`); which noise the "
                 "paper integrated is not stated.")
    else:
        text += (" No noise model tried here gives the paper's onsets by the dispersion "
                 f"criterion; the exponent of `{l_best}` comes closest, so the paper's table is "
                 "matched in trend by the exponent, not by a scatter judgement of these maps.")
    return text
