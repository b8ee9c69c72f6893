"""The paper's claims and section 0 of ``gear-env reproduce``: the claim-by-claim table.

What the paper reports (`PAPER_OMEGAS`, `PAPER_VARIANCES`, `PAPER_ONSET`), how a regime
is matched to its words (`_agrees_regime`), each named model's answer to every claim
(`Claims`, computed by `_claims`) and the table of section 0 with its paragraph on which
chaos criterion the paper's judgement matches (`_claims_report`). The small formatting
helpers shared by every section of the report live here too. :mod:`.reproduce` runs the
computations, :mod:`.report` renders the other sections.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gear_env.analysis import bifurcation as bif
from gear_env.analysis import regime as reg
from gear_env.analysis import sensitivity as sens
from gear_env.analysis.timeseries import time_series
from gear_env.params import ModelParams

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


#: The ω values of the claim table: the paper's named points without 0.801 and 1.06
#: (quasi-periodic "multiple points" and the fractal map, both in section 2).
CLAIM_OMEGAS = (0.464, 0.473, 0.522, 0.636, 1.069, 1.194)
#: The local up/down sweep that looks for the jump near 0.522.
JUMP_RANGE = (0.46, 0.60)


def _fmt(x, spec=".3f") -> str:
    return "—" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, spec)


def _hausdorff(a: np.ndarray, b: np.ndarray) -> float:
    """Hausdorff distance of two 1-D point sets (phase-independent attractor comparison)."""
    d = np.abs(a[:, None] - b[None, :])
    return float(max(d.min(axis=1).max(), d.min(axis=0).max()))


def _windows_text(ws) -> str:
    if not ws:
        return "none"
    return ", ".join(f"{a:.2f}" if f"{a:.2f}" == f"{b:.2f}" else f"{a:.2f}–{b:.2f}" for a, b in ws)


def _agrees_regime(paper_says: str, regime: str) -> bool:
    says = paper_says.lower()
    if "chaos" in says:
        return regime == "chaotic"
    if "quasi" in says:
        return regime == "quasi-periodic"
    return regime == "periodic"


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


def _claims(params: ModelParams, s, w_bif: np.ndarray, *, onsets, named, fric,
            variances, tick) -> Claims:
    """The claims of the paper under ``params``; reuses the sections' results if given.

    ``s`` is the run's settings (:class:`.reproduce._Settings`).
    """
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
