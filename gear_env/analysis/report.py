"""The text of REPORT.md of ``gear-env reproduce`` from the results the driver computed.

`_render(d)` is the whole report from the dict :func:`.reproduce.reproduce` collects
(saved results can be re-rendered with it): the header and sections 1–7 (`_report`),
section 0 (:func:`.claims._claims_report`), section 8, the sensitivity study
(`_sensitivity_report`), section 9, the chaos map (`_map_report`), and the divergence check.
"""

from __future__ import annotations

import platform

import numpy as np

from gear_env.analysis import regime as reg
from gear_env.analysis import sensitivity as sens
from gear_env.analysis.claims import (
    PAPER_OMEGAS,
    PAPER_ONSET,
    PAPER_VARIANCES,
    _agrees_regime,
    _claims_report,
    _fmt,
    _windows_text,
)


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
