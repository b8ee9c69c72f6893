"""``gear-env reproduce-two-stage --out DIR``: the two-stage findings page (issue 26, item 5).

``reproduce_two_stage(out; quick=False, progress=True) -> Path`` computes, side by side
with the single pair at the same settings,

(a) the chaos onset (λ and dispersion criteria, :func:`gear_env.analysis.regime.chaos_onset`
    for the pair, :func:`gear_env.analysis.two_stage.chaos_onset` for the train) at the
    paper's variances 0, 0.000522, 0.00522, 0.0522;
(b) the regime over an ω grid (periodic / quasi-periodic / chaotic), the up/down
    bifurcation diagrams, the DTE frequency response with its jumps, and order spectra;
(c) the regimes over ω for assembly phases φ23 across its meaningful range [0, 2π/5)
    (φ23 and φ23 + 2π k z3/z2 are the same train shifted by k stage-1 mesh periods,
    tests/test_train_checks.py), and writes ``DIR/README.md`` with the figures (PNG) and
    tables. Every number on the page is computed here; nothing is typed by hand.

Resumable: each block's result is cached as JSON under ``DIR/cache/`` (atomic writes,
keyed by a hash of its settings), so a killed run continues where it stopped and a
rerun only renders. The full run is about 15-20 minutes of one core on a quiet machine.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from gear_env import train_dynamics as td
from gear_env.analysis import plotting
from gear_env.analysis import regime as reg
from gear_env.analysis import two_stage as ts
from gear_env.analysis import vibration as vib
from gear_env.analysis.bifurcation import bifurcation as single_bifurcation
from gear_env.analysis.claims import PAPER_ONSET
from gear_env.parallel import atomic_write_bytes
from gear_env.params import ModelParams
from gear_env.train_params import TwoStageParams

VARIANCES = (0.0, 0.000522, 0.00522, 0.0522)
#: φ23 acts modulo 2π z3/z2 mod 2π = 2π/5 for the default 28/70 (MODEL.md, phase invariance).
PHASE_PERIOD = 2.0 * math.pi / 5.0


@dataclass(frozen=True)
class Settings:
    """Grids and run lengths of the page (stated on it).

    Counts for the train are in common periods (5 stage-1 mesh periods), chosen to give
    the same stage-1 time as the single pair's counts (in mesh periods).
    """

    steps: int = 256
    onset_from: float = 0.8
    onset_to: float = 1.6
    onset_step: float = 0.02
    onset_refine: float = 0.002
    single_transient: int = 1000
    single_periods: int = 2000
    train_transient: int = 200
    train_periods: int = 400
    map_min: float = 0.46
    map_max: float = 1.6
    map_step: float = 0.02
    phase_min: float = 0.8
    phase_max: float = 1.6
    phase_step: float = 0.04
    n_phases: int = 5
    bif_num: int = 58
    bif_train: tuple = (60, 40)
    bif_single: tuple = (300, 100)
    fr_num: int = 58
    fr_train: tuple = (40, 8)
    fr_single: tuple = (200, 40)
    spec_train: tuple = (100, 64)
    spec_single: tuple = (500, 320)


FULL = Settings()
QUICK = Settings(steps=64, onset_from=1.1, onset_to=1.3, onset_step=0.1, onset_refine=0.1,
                 single_transient=100, single_periods=100, train_transient=20, train_periods=64,
                 map_min=0.9, map_max=1.3, map_step=0.2, phase_min=1.1, phase_max=1.3,
                 phase_step=0.2, n_phases=2, bif_num=3, bif_train=(4, 3), bif_single=(10, 5),
                 fr_num=3, fr_train=(4, 2), fr_single=(10, 5), spec_train=(4, 8),
                 spec_single=(10, 20))


def _grid(lo: float, hi: float, step: float) -> np.ndarray:
    return np.round(lo + step * np.arange(int(math.floor((hi - lo) / step + 1e-9)) + 1), 12)


class _Cache:
    """JSON results under DIR/cache, one file per block and settings (atomic writes)."""

    def __init__(self, out: Path, settings: Settings, progress: bool):
        self.dir = out / "cache"
        self.settings = settings
        self.progress = progress
        self.t0 = time.time()
        self.cached = 0

    def _timing(self) -> dict:
        try:
            return json.loads((self.dir / "timing.json").read_text())
        except (OSError, ValueError):
            return {}

    def total_seconds(self) -> tuple[float, int]:
        """(Σ compute seconds of the cached blocks, how many blocks have a time)."""
        t = self._timing()
        return float(sum(t.values())), len(t)

    def get(self, name: str, compute, **key):
        blob = json.dumps({"name": name, "settings": asdict(self.settings), **key}, sort_keys=True,
                          default=repr)
        path = self.dir / f"{name}-{hashlib.sha256(blob.encode()).hexdigest()[:16]}.json"
        if path.exists():
            self.cached += 1
            return json.loads(path.read_text())
        t = time.time()
        value = compute()
        atomic_write_bytes(path, json.dumps(value, allow_nan=True).encode())
        timing = self._timing()
        timing[path.name] = time.time() - t
        atomic_write_bytes(self.dir / "timing.json", json.dumps(timing, indent=1).encode())
        if self.progress:
            print(f"[{time.time() - self.t0:7.1f} s] {name} {key or ''}", flush=True)
        return value


def _regimes_json(results) -> list[dict]:
    return [{"omega": float(r.omega), "regime": r.regime, "period": r.period,
             "lyapunov": float(r.lyapunov), "dispersion": float(r.dispersion)} for r in results]


def _short(r: dict) -> str:
    if r["regime"] == "periodic":
        return f"P{r['period']}" if r["period"] else "P"
    return {"quasi-periodic": "QP", "chaotic": "C"}.get(r["regime"], r["regime"])


def _fmt(x, spec=".3f") -> str:
    return "—" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, spec)


def _intervals_text(grid, flags) -> str:
    ws = reg._intervals(np.asarray(grid), np.asarray(flags))
    if not ws:
        return "none"
    return ", ".join(f"{a:.2f}" if a == b else f"{a:.2f}–{b:.2f}" for a, b in ws)


def reproduce_two_stage(out, *, quick: bool = False, progress: bool = True) -> Path:
    """Compute every block (cached) and write ``out/README.md`` with its figures.

    Returns:
        The path of README.md.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    s = QUICK if quick else FULL
    cache = _Cache(out, s, progress)
    single = ModelParams()
    train = TwoStageParams()
    t_start = time.time()

    # (a) Chaos onset and its noise trend.
    onsets = {}
    for var in VARIANCES:
        onsets[("single", var)] = cache.get("onset-single", lambda var=var: reg.chaos_onset(
            single, variance=var, omega_from=s.onset_from, omega_max=s.onset_to, step=s.onset_step,
            refine=s.onset_refine, transient=s.single_transient, n_periods=s.single_periods,
            steps_per_period=s.steps).as_dict(), variance=var)
        onsets[("train", var)] = cache.get("onset-train", lambda var=var: ts.chaos_onset(
            train, variance=var, omega_from=s.onset_from, omega_max=s.onset_to, step=s.onset_step,
            refine=s.onset_refine, transient=s.train_transient, n_periods=s.train_periods,
            steps_per_period=s.steps).as_dict(), variance=var)

    # The deterministic onset on the grid of `gear-env reproduce` (0.01, refined to 0.001).
    fine = {}
    if not quick:
        for name, fn in (("single", lambda: reg.chaos_onset(
                single, omega_from=s.onset_from, omega_max=s.onset_to, step=0.01, refine=0.001,
                transient=s.single_transient, n_periods=s.single_periods,
                steps_per_period=s.steps).as_dict()),
                         ("train", lambda: ts.chaos_onset(
                train, omega_from=s.onset_from, omega_max=s.onset_to, step=0.01, refine=0.001,
                transient=s.train_transient, n_periods=s.train_periods,
                steps_per_period=s.steps).as_dict())):
            fine[name] = cache.get(f"onset-fine-{name}", fn)

    # (b) Regime map over ω, both systems.
    grid = _grid(s.map_min, s.map_max, s.map_step)
    reg_single = cache.get("regimes-single", lambda: _regimes_json(reg.classify_sweep(
        single, grid, transient=s.single_transient, n_periods=s.single_periods,
        steps_per_period=s.steps)))
    reg_train = cache.get("regimes-train", lambda: _regimes_json(ts.classify_sweep(
        train, grid, transient=s.train_transient, n_periods=s.train_periods,
        steps_per_period=s.steps)))

    # (c) The assembly phase.
    pgrid = _grid(s.phase_min, s.phase_max, s.phase_step)
    phases = [PHASE_PERIOD * k / s.n_phases for k in range(s.n_phases)]
    reg_phase = {}
    for ph in phases:
        reg_phase[ph] = cache.get("regimes-phase", lambda ph=ph: _regimes_json(ts.classify_sweep(
            train.replace(phase23=ph), pgrid, transient=s.train_transient,
            n_periods=s.train_periods, steps_per_period=s.steps)), phase23=round(ph, 12))

    # Bifurcation diagrams, up and down.
    bgrid = np.linspace(s.map_min, s.map_max, s.bif_num)

    def bif_train():
        r = ts.bifurcation(train, bgrid, transient=s.bif_train[0], n_points=s.bif_train[1],
                           steps_per_period=s.steps, direction="both")
        return {d: {"x_a": getattr(r, d)[:, :, td.XA].tolist(), "x_b": getattr(r, d)[:, :, td.XB].tolist()}
                for d in ("up", "down")}

    def bif_single():
        r = single_bifurcation(single, bgrid, transient=s.bif_single[0], n_points=s.bif_single[1],
                               steps_per_period=s.steps, direction="both")
        return {d: {"x13": getattr(r, d)[:, :, 12].tolist()} for d in ("up", "down")}

    b_train = cache.get("bifurcation-train", bif_train)
    b_single = cache.get("bifurcation-single", bif_single)

    # Frequency response, up and down.
    fgrid = np.linspace(s.map_min, s.map_max, s.fr_num)
    fr_train = cache.get("response-train", lambda: vib.frequency_response(
        train, fgrid, transient=s.fr_train[0], n_periods=s.fr_train[1],
        steps_per_period=s.steps).to_json())
    fr_single = cache.get("response-single", lambda: vib.frequency_response(
        single, fgrid, transient=s.fr_single[0], n_periods=s.fr_single[1],
        steps_per_period=s.steps).to_json())

    # Order spectra at a periodic, a chaotic and (if any) a quasi-periodic ω of the train.
    spec_omegas = _spectrum_omegas(reg_train)
    specs = {}
    for w in spec_omegas:
        specs[w] = {
            "train": cache.get("spectrum-train", lambda w=w: _spectrum_json(vib.order_spectrum(
                train, w, transient=s.spec_train[0], n_periods=s.spec_train[1],
                steps_per_period=s.steps)), omega=w),
            "single": cache.get("spectrum-single", lambda w=w: _spectrum_json(vib.order_spectrum(
                single, w, transient=s.spec_single[0], n_periods=s.spec_single[1],
                steps_per_period=s.steps)), omega=w),
        }
    elapsed = time.time() - t_start
    total, n_timed = cache.total_seconds()

    figs = _figures(out, s, grid, reg_single, reg_train, pgrid, phases, reg_phase, bgrid, b_single,
                    b_train, fr_single, fr_train, specs, train)
    text = _render(s, onsets, fine, grid, reg_single, reg_train, pgrid, phases, reg_phase, fr_single,
                   fr_train, specs, figs, (elapsed, total, n_timed, cache.cached), quick)
    path = out / "README.md"
    atomic_write_bytes(path, text.encode())
    data = {"onsets": {f"{k[0]} {k[1]:g}": o for k, o in onsets.items()},
            "regimes_single": reg_single, "regimes_train": reg_train,
            "regimes_phase": {f"{ph:.6f}": r for ph, r in reg_phase.items()},
            "settings": asdict(s)}
    atomic_write_bytes(out / "findings.json", json.dumps(data, allow_nan=True, indent=1).encode())
    return path


def _spectrum_omegas(reg_train) -> list[float]:
    picks = []
    for kind in ("periodic", "chaotic", "quasi-periodic"):
        hits = [r["omega"] for r in reg_train if r["regime"] == kind]
        if hits:
            picks.append(float(hits[len(hits) // 2]))
    return picks


def _spectrum_json(spec) -> dict:
    keep = spec.orders <= 90.0
    return {"orders": spec.orders[keep].tolist(), "amplitude": spec.amplitude[:, keep].tolist(),
            "lines": spec.lines, "peaks": [spec.peaks(m, 6) for m in range(spec.amplitude.shape[0])],
            "statistics": spec.statistics.to_json()}


# ----------------------------------------------------------------------------------
# Figures
# ----------------------------------------------------------------------------------


def _figures(out, s, grid, reg_single, reg_train, pgrid, phases, reg_phase, bgrid, b_single, b_train,
             fr_single, fr_train, specs, train) -> dict:
    plt = plotting.pyplot()
    figs = {}

    # λ(ω): single vs train.
    figs["lyapunov"] = plotting.lyapunov_figure(
        grid, {"single pair": [r["lyapunov"] for r in reg_single],
               "two-stage train": [r["lyapunov"] for r in reg_train]},
        out / "lyapunov.png", tol=reg.DEFAULT_LYAPUNOV_TOL,
        title="largest Lyapunov exponent, single pair vs two-stage train (no noise)").name

    # Bifurcation: single x13, train x_a, x_b (up blue, down red).
    fig, axes = plt.subplots(3, 1, figsize=(9, 8.5), sharex=True)
    panels = ((b_single, "x13", "single pair: $x_{13}$"), (b_train, "x_a", "train: $x_a$ (mesh 1)"),
              (b_train, "x_b", "train: $x_b$ (mesh 2, stage-1 units)"))
    for ax, (data, key, lab) in zip(axes, panels, strict=True):
        for d, colour in (("up", plotting.UP_COLOUR), ("down", plotting.DOWN_COLOUR)):
            arr = np.asarray(data[d][key], dtype=float)
            ax.plot(np.repeat(bgrid, arr.shape[1]), arr.reshape(-1), ",", color=colour, alpha=0.6,
                    rasterized=True)
            ax.plot([], [], "o", ms=3, color=colour, label=f"sweep {d}")
        ax.set_ylabel(lab)
        ax.legend(loc="upper right", fontsize=7)
    axes[0].set_title("bifurcation diagrams (single pair: each mesh period; train: each common period)",
                      fontsize=9)
    axes[-1].set_xlabel("ω (stage-1 mesh frequency)")
    fig.tight_layout()
    figs["bifurcation"] = plotting.save_figure(fig, out / "bifurcation.png", 110).name

    # Frequency response: RMS DTE per mesh, up/down, single vs train; contact loss.
    fig, axes = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    w = np.asarray(fr_train["omega"])
    for d, ls in (("up", "-"), ("down", "--")):
        sgl = np.asarray(fr_single["sweeps"][d]["rms"], dtype=float)
        trn = np.asarray(fr_train["sweeps"][d]["rms"], dtype=float)
        axes[0].plot(w, sgl[:, 0], ls, color="k", lw=0.9, label=f"single pair, {d}")
        axes[0].plot(w, trn[:, 0], ls, color="tab:blue", lw=0.9, label=f"train mesh 1, {d}")
        axes[0].plot(w, trn[:, 1], ls, color="tab:green", lw=0.9, label=f"train mesh 2, {d}")
        cs = np.asarray(fr_single["sweeps"][d]["contact_loss"], dtype=float)
        ct = np.asarray(fr_train["sweeps"][d]["contact_loss"], dtype=float)
        axes[1].plot(w, cs[:, 0], ls, color="k", lw=0.9, label=f"single pair, {d}")
        axes[1].plot(w, ct[:, 0], ls, color="tab:blue", lw=0.9, label=f"train mesh 1, {d}")
        axes[1].plot(w, ct[:, 1], ls, color="tab:green", lw=0.9, label=f"train mesh 2, {d}")
    axes[0].set_ylabel("RMS DTE / backlash")
    axes[1].set_ylabel("contact-loss share")
    axes[1].set_xlabel("ω (stage-1 mesh frequency)")
    axes[0].legend(fontsize=7, ncol=3)
    axes[0].set_title("frequency response, swept up (solid) and down (dashed)", fontsize=9)
    fig.tight_layout()
    figs["response"] = plotting.save_figure(fig, out / "frequency_response.png", 110).name

    # Regimes against ω for each φ23.
    fig, ax = plt.subplots(figsize=(9, 0.5 + 0.45 * len(phases)))
    colours = {"periodic": "tab:green", "quasi-periodic": "tab:orange", "chaotic": "tab:red",
               "diverged": "k"}
    for i, ph in enumerate(phases):
        for r in reg_phase[ph]:
            ax.plot(r["omega"], i, "s", ms=6, color=colours.get(r["regime"], "k"))
    ax.set_yticks(range(len(phases)), [f"φ23 = {ph:.3f}" for ph in phases])
    for name, c in colours.items():
        ax.plot([], [], "s", color=c, label=name)
    ax.legend(fontsize=7, ncol=4, loc="upper left", bbox_to_anchor=(0, 1.25 + 0.1 / len(phases)))
    ax.set_xlabel("ω")
    fig.tight_layout()
    figs["phase"] = plotting.save_figure(fig, out / "phase23_regimes.png", 110).name

    # Order spectra.
    for w, pair in specs.items():
        fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
        rows = ((pair["single"], 0, "single pair: x13"), (pair["train"], 0, "train: mesh 1"),
                (pair["train"], 1, "train: mesh 2"))
        for ax, (sp, m, lab) in zip(axes, rows, strict=True):
            o = np.asarray(sp["orders"])
            a = np.maximum(np.asarray(sp["amplitude"][m]), 1e-14)
            ax.semilogy(o[1:], a[1:], lw=0.7, color="k")
            top = float(a[1:].max())
            for name, order in pair["train"]["lines"].items():
                if order > 90:
                    continue
                c = ("tab:red" if name.startswith("f1") else "tab:green" if name.startswith("f2")
                     else "tab:grey" if "shaft" in name else "tab:purple")
                ax.axvline(order, color=c, lw=0.6, ls="-" if name[:2] in ("f1", "f2") else ":")
                if ax is axes[0]:
                    ax.text(order, top * 3, name, rotation=90, fontsize=6, ha="center", va="bottom",
                            color=c)
            ax.set_ylim(top * 1e-7, top * 30)
            ax.set_ylabel(lab, fontsize=8)
        axes[-1].set_xlabel("order of the input shaft (mesh 1 at 28, mesh 2 at 11.2)")
        fig.suptitle(f"order spectra of the DTE / backlash at ω = {w:g}", fontsize=9)
        fig.tight_layout()
        figs[f"spectrum {w:g}"] = plotting.save_figure(fig, out / f"spectrum_{w:g}.png", 110).name
    return figs


# ----------------------------------------------------------------------------------
# The page
# ----------------------------------------------------------------------------------


def _hysteresis(fr: dict, mesh: int, tol: float = 0.02) -> list[float]:
    up = np.asarray(fr["sweeps"]["up"]["rms"], dtype=float)[:, mesh]
    dn = np.asarray(fr["sweeps"]["down"]["rms"], dtype=float)[:, mesh]
    w = np.asarray(fr["omega"])
    return [float(x) for x in w[np.abs(up - dn) > tol]]


def _onset(w, start: float) -> str:
    # The criterion firing at the scan start is no onset: scattered from the start on.
    if w is None:
        return "none"
    return f"≤{start:.2f}" if w <= start + 1e-12 else f"{w:.3f}"


def _render(s, onsets, fine, grid, reg_single, reg_train, pgrid, phases, reg_phase, fr_single,
            fr_train, specs, figs, timing, quick) -> str:
    elapsed, total, n_timed, n_cached = timing
    L = []
    add = L.append
    add("# The two-stage train: chaos onset, new regimes and the assembly phase")
    add("")
    add("Generated by `gear-env reproduce-two-stage --out docs/reproduction/two-stage`"
        + (" --quick (coarse grids: a test run, not findings)" if quick else "")
        + f" (gear_env/analysis/two_stage_report.py). Its {n_timed} blocks took {total:.0f} s of "
        f"compute in all (as logged in cache/timing.json, wall time on the shared 2-core machine); "
        f"this rendering read {n_cached} of them from the cache and took {elapsed:.0f} s. Every "
        "number below is computed by that command; the model is "
        "docs/MODEL.md's, section \"Two-stage train\", with `TwoStageParams()` defaults (stage 1 = "
        "the paper's pair, z = 28/70 and 28/61, flexible shaft k_s = 0.1, φ23 = 0), the single pair "
        "is `ModelParams()`.")
    add("")
    add("**Settings.** RK4 with "
        f"{s.steps} steps per stage-1 mesh period for both systems"
        + (" (the kernels' default, at which the single pair's published numbers were measured; no "
           "coarser step is used, so no step-size check is needed)" if s.steps == 256 else "")
        + ". The train is strobed at the COMMON period (5 stage-1 "
        "= 2 stage-2 mesh periods); its counts are in common periods and give the single pair's "
        f"stage-1 time: classify/onset {s.train_transient} + {s.train_periods} common periods against "
        f"{s.single_transient} + {s.single_periods} mesh periods. Regime rule: `classify`'s "
        "(λ > 1e-3 per unit τ: chaotic; points repeating with lag ≤ 16 strobes: periodic-n; λ < −1e-3: "
        "periodic; else quasi-periodic), on (x13, x14) for the pair and (x_a, x_a', x_b, x_b') for "
        "the train. Onset: first ω ≥ "
        f"{s.onset_from} with λ > 1e-3 (or dispersion > 0.02), step {s.onset_step}, refined to "
        f"{s.onset_refine}, as `gear-env reproduce` measures the single pair's 1.183. Noise: Δω iid "
        "per stage-1 mesh period, seed 0, on the input speed (both mesh frequencies move together). "
        f"Regime grid {s.map_min}..{s.map_max} step {s.map_step}; φ23 grid {s.phase_min}.."
        f"{s.phase_max} step {s.phase_step}.")
    add("")

    add("## (a) The chaos onset and its noise trend")
    add("")
    add("| variance | paper (single pair) | single pair λ onset | train λ onset | shift | "
        "single pair D onset | train D onset |")
    add("|---|---|---|---|---|---|---|")
    shifts = []
    for var in VARIANCES:
        a, b = onsets[("single", var)], onsets[("train", var)]
        sl, tl = a["omega_lyapunov"], b["omega_lyapunov"]
        shift = None if sl is None or tl is None else tl - sl
        shifts.append(shift)
        add(f"| {var:g} | {PAPER_ONSET[var]:g} | {_onset(sl, s.onset_from)} | "
            f"{_onset(tl, s.onset_from)} | {'—' if shift is None else f'{shift:+.3f}'} | "
            f"{_onset(a['omega_dispersion'], s.onset_from)} | "
            f"{_onset(b['omega_dispersion'], s.onset_from)} |")
    add("")
    add(f"'≤{s.onset_from:.2f}': the criterion fires at the scan start (scattered Poincaré points "
        "everywhere under noise: a noisy periodic orbit has dispersion > 0.02 too), so no onset; "
        "'none': no grid point passes. D is the dispersion criterion of `chaos_onset`.")
    add("")
    if fine:
        fs, ft = fine["single"]["omega_lyapunov"], fine["train"]["omega_lyapunov"]
        add(f"On `gear-env reproduce`'s grid (step 0.01, refined to 0.001, no noise) the single pair's "
            f"λ onset is {_onset(fs, s.onset_from)} and the train's {_onset(ft, s.onset_from)}"
            + ("" if fs is None or ft is None else f" (shift {ft - fs:+.3f})")
            + ". The two grids disagree by a few thousandths because λ is not monotone near the "
            "onset (a chaotic point followed by periodic ones: the first chaotic point found "
            "depends on the grid).")
        add("")
    sl = [onsets[("single", v)]["omega_lyapunov"] for v in VARIANCES]
    tl = [onsets[("train", v)]["omega_lyapunov"] for v in VARIANCES]

    def trend(xs):
        if any(x is None for x in xs):
            return "has a missing onset"
        d = np.diff(xs)
        if np.all(d <= 0):
            return "falls monotonically with the variance"
        if np.all(d >= 0):
            return "rises with the variance"
        return "is not monotone in the variance"

    add(f"The single pair's λ onset {trend(sl)} ({' → '.join(_fmt(x) for x in sl)}); the train's "
        f"{trend(tl)} ({' → '.join(_fmt(x) for x in tl)}). Onsets are on a {s.onset_step} grid "
        f"refined to {s.onset_refine}, so a shift below {s.onset_refine} is no shift. Without "
        f"noise the second stage moves stage 1's onset by {_fmt(shifts[0], '+.3f')} in ω.")
    add("")

    add("## (b) Regimes the single pair does not have")
    add("")
    add(f"![Lyapunov exponents]({figs['lyapunov']})")
    add("")
    flags = {}
    for name, rs in (("single pair", reg_single), ("two-stage train", reg_train)):
        flags[name] = {k: [r["regime"] == k for r in rs] for k in ("quasi-periodic", "chaotic")}
    add("| system | periodic points | quasi-periodic points | chaotic points | quasi-periodic ω | "
        "chaotic ω |")
    add("|---|---|---|---|---|---|")
    for name, rs in (("single pair", reg_single), ("two-stage train", reg_train)):
        n = {k: sum(r["regime"] == k for r in rs) for k in ("periodic", "quasi-periodic", "chaotic")}
        add(f"| {name} | {n['periodic']} | {n['quasi-periodic']} | {n['chaotic']} | "
            f"{_intervals_text(grid, flags[name]['quasi-periodic'])} | "
            f"{_intervals_text(grid, flags[name]['chaotic'])} |")
    add("")
    # Regime classes only: a pair's P1 repeats every mesh period, a train's every common period.
    diff = [(a, b) for a, b in zip(reg_single, reg_train, strict=True) if a["regime"] != b["regime"]]
    new_nonperiodic = [b for a, b in zip(reg_single, reg_train, strict=True)
                       if a["regime"] == "periodic" and b["regime"] != "periodic"]
    add(f"The regime classes (periodic / quasi-periodic / chaotic) differ at {len(diff)} of "
        f"{len(grid)} grid points, listed below. Where the pair is periodic "
        f"the train is quasi-periodic at "
        f"{_fmt_list([b['omega'] for b in new_nonperiodic if b['regime'] == 'quasi-periodic'])} and "
        f"chaotic at {_fmt_list([b['omega'] for b in new_nonperiodic if b['regime'] == 'chaotic'])}.")
    add("")
    add("| ω | single pair | train | λ single | λ train |")
    add("|---|---|---|---|---|")
    for a, b in diff:
        add(f"| {a['omega']:.2f} | {_short(a)} | {_short(b)} | {a['lyapunov']:+.4f} | "
            f"{b['lyapunov']:+.4f} |")
    add("")
    add("Regime codes: Pn periodic with period n strobes (mesh periods for the pair, common periods "
        "= 5 stage-1 mesh periods for the train; P alone: an attracting orbit whose period is beyond "
        "16 strobes, or not yet settled to 1e-3), QP quasi-periodic, C chaotic.")
    periods_train = sorted({r["period"] for r in reg_train if r["regime"] == "periodic" and r["period"]})
    add(f"Periods of the train's periodic orbits on the grid (common periods): "
        f"{', '.join(str(p) for p in periods_train) or 'none found'}.")
    add("")
    add(f"![Bifurcation diagrams]({figs['bifurcation']})")
    add("")
    add(f"![Frequency response]({figs['response']})")
    add("")
    w_fr = np.asarray(fr_train["omega"])
    cl2 = np.maximum(*(np.asarray(fr_train["sweeps"][d]["contact_loss"], dtype=float)[:, 1]
                       for d in ("up", "down")))
    cl_pair = np.maximum(*(np.asarray(fr_single["sweeps"][d]["contact_loss"], dtype=float)[:, 0]
                           for d in ("up", "down")))
    only2 = [float(x) for x in w_fr[(cl2 > 0) & (cl_pair == 0)]]
    hyst_pair, hyst_1 = set(_hysteresis(fr_single, 0)), set(_hysteresis(fr_train, 0))
    add(f"Mesh 2 loses contact at {_fmt_list([float(x) for x in w_fr[cl2 > 0]])}; of these the "
        f"single pair keeps contact at {_fmt_list(only2)}: impacts that only the second mesh has. "
        "The up and down sweeps of the pair differ (coexisting attractors) at "
        f"{_fmt_list(sorted(hyst_pair - hyst_1))} where the train's mesh 1 does not, and the train's "
        f"mesh 1 at {_fmt_list(sorted(hyst_1 - hyst_pair))} where the pair does not.")
    add("")
    add("| system | mesh | ω where the up and down sweeps' RMS DTE differ by > 0.02 (jumps, "
        "coexisting attractors) | peak RMS (up) at ω | largest contact-loss share (ω) | largest "
        "back-side share (ω) |")
    add("|---|---|---|---|---|---|")
    for name, fr, meshes in (("single pair", fr_single, ("x13",)),
                             ("two-stage train", fr_train, ("mesh 1", "mesh 2"))):
        w = np.asarray(fr["omega"])
        for m, lab in enumerate(meshes):
            rms = np.asarray(fr["sweeps"]["up"]["rms"], dtype=float)[:, m]
            cl = np.maximum(np.asarray(fr["sweeps"]["up"]["contact_loss"], dtype=float)[:, m],
                            np.asarray(fr["sweeps"]["down"]["contact_loss"], dtype=float)[:, m])
            bs = np.maximum(np.asarray(fr["sweeps"]["up"]["back_side"], dtype=float)[:, m],
                            np.asarray(fr["sweeps"]["down"]["back_side"], dtype=float)[:, m])
            i, j, k = int(np.nanargmax(rms)), int(np.nanargmax(cl)), int(np.nanargmax(bs))
            add(f"| {name} | {lab} | {_fmt_list(_hysteresis(fr, m))} | {rms[i]:.3f} at {w[i]:.3f} | "
                f"{cl[j]:.3f} ({w[j]:.3f}) | {bs[k]:.3f} ({w[k]:.3f}) |")
    add("")
    for w, pair in specs.items():
        tr = pair["train"]
        peaks1 = ", ".join(f"{o:.2f}" for o, _ in tr["peaks"][0][:4])
        peaks2 = ", ".join(f"{o:.2f}" for o, _ in tr["peaks"][1][:4])
        st = tr["statistics"]
        add(f"**Order spectra at ω = {w:g}** ![spectrum]({figs[f'spectrum {w:g}']}) — train mesh 1's "
            f"largest peaks at orders {peaks1}; mesh 2's at {peaks2} (input-shaft orders; mesh 1 = 28, "
            f"mesh 2 = 11.2, the common period's fundamental 5.6 = f1 − 2 f2); contact loss "
            f"{st['contact_loss'][0]:.3f} / {st['contact_loss'][1]:.3f}, back side "
            f"{st['back_side'][0]:.3f} / {st['back_side'][1]:.3f} (mesh 1 / mesh 2).")
        add("")

    add("## (c) What the assembly phase φ23 changes")
    add("")
    add("φ23 + 2π k z3/z2 is the same train started k stage-1 mesh periods later "
        "(tests/test_train_checks.py, phase invariance), so only φ23 modulo 2π/q matters, q = "
        "z2/gcd(z2, z3): with 28/70, gcd 14 and q = 5, the range is "
        f"[0, 2π/5) = [0, {PHASE_PERIOD:.4f}) rad. With coprime teeth (gcd 1, q = 70) the same "
        "argument would leave only [0, 2π/70): a large gcd is what leaves room for the phase to "
        f"matter (the notes' inference). The sweep takes {len(phases)} phases across the range.")
    add("")
    add(f"![Regimes against φ23]({figs['phase']})")
    add("")
    add("| φ23 [rad] | periodic | quasi-periodic | chaotic | first chaotic ω on the grid | "
        "points whose regime differs from φ23 = 0 |")
    add("|---|---|---|---|---|---|")
    base = reg_phase[phases[0]]
    for ph in phases:
        rs = reg_phase[ph]
        n = {k: sum(r["regime"] == k for r in rs) for k in ("periodic", "quasi-periodic", "chaotic")}
        first = next((r["omega"] for r in rs if r["regime"] == "chaotic"), None)
        nd = sum(_short(a) != _short(b) for a, b in zip(base, rs, strict=True))
        add(f"| {ph:.4f} | {n['periodic']} | {n['quasi-periodic']} | {n['chaotic']} | {_fmt(first, '.2f')} "
            f"| {nd} of {len(rs)} |")
    add("")
    firsts = [next((r["omega"] for r in reg_phase[ph] if r["regime"] == "chaotic"), None)
              for ph in phases]
    fs = [f for f in firsts if f is not None]
    spread = (max(fs) - min(fs)) if fs else None
    add("The first chaotic grid point moves over "
        f"{_fmt(spread, '.2f')} in ω across the phases"
        + (" (no phase is chaotic on the grid)." if not fs else "."))
    add("")

    add("## What is new, and what agrees with the literature")
    add("")
    n_qp_pair = sum(r["regime"] == "quasi-periodic" for r in reg_single)
    n_qp_train = sum(r["regime"] == "quasi-periodic" for r in reg_train)
    add(f"- **Quasi-periodic responses.** Quasi-periodic grid points: train {n_qp_train}, single "
        f"pair {n_qp_pair} (of {len(grid)}). The reverse-idler paper (JSV 182, 1995: two "
        "backlash nonlinearities, quasi-periodic responses prevalent) "
        + ("is consistent with this: the second clearance adds quasi-periodic motion."
           if n_qp_train > n_qp_pair else
           "found them prevalent; this train does not show more of them than the single pair at "
           "these settings (its two mesh frequencies are commensurate, 2/5, so a response locked to "
           "the common period is periodic, not quasi-periodic)."))
    add("- **Period counted at the common period.** Every train orbit is strobed every 5 stage-1 "
        "mesh periods; strobing per stage-1 period would turn the train's period-1 orbits into "
        "rings of 5 points that read as quasi-periodic (the notes' pitfall).")
    has = {"period-one": 1 in periods_train, "sub-harmonic": any(p > 1 for p in periods_train),
           "chaotic": any(r["regime"] == "chaotic" for r in reg_train)}
    found = [k for k, x in has.items() if x]
    missing = [k for k, x in has.items() if not x]
    known = [abs(x) for x in shifts if x is not None]
    fine_text = ("" if not fine else
                 f" ({_onset(fine['train']['omega_lyapunov'], s.onset_from)} against "
                 f"{_onset(fine['single']['omega_lyapunov'], s.onset_from)} on reproduce's finer grid)")
    add(f"- **Chaos onset.** Without noise the train's onset is {_fmt(tl[0])} against the pair's "
        f"{_fmt(sl[0])}{fine_text}: the second stage, coupled through a shaft that takes ε2 = "
        f"{TwoStageParams().eps2:g} of mesh 1's compliance, barely moves stage 1's onset. Under noise "
        f"the train's onset stays within {_fmt(max(known) if known else None)} of the pair's at "
        f"every variance, so the noise trend is the pair's: it {trend(tl)}, unlike the paper's "
        "falling onsets (1.069 → 0.9; this model's single pair, too, does not reproduce them: "
        "docs/reproduction/REPORT.md). "
        "Al-shyyab & Kahraman (2005, unchecked) report period-one, sub-harmonic and chaotic motions "
        "in a two-stage torsional train with backlash; on this grid the train shows "
        f"{', '.join(found) or 'none of them'}"
        + (f" (not found: {', '.join(missing)})." if missing else "."))
    most = max(sum(_short(a) != _short(b) for a, b in zip(base, reg_phase[ph], strict=True))
               for ph in phases)
    add("- **Assembly phase.** The phase acts only modulo 2π/5 here (derived and tested); across "
        f"that range the regimes change at up to {most}"
        f" of {len(base)} grid points. Kahraman (1994) finds the mesh phasing shapes a multi-mesh "
        "train's dynamic forces; the notes' inference that the phase matters most at a large "
        "gcd(z2, z3) is not tested here beyond this one gear set (gcd 14).")
    add("- **New.** A search of public code (issue 26) found no open nonlinear model of a two-stage "
        "train with backlash and time-varying mesh stiffness; the numbers above are this model's, "
        "at the stated settings, reproduced by one command. New here: the onset's insensitivity "
        "to the second stage, the impacts that only mesh 2 has, the coexisting attractors of the "
        "pair that the train loses, and the measured reach of the assembly phase.")
    add("")
    return "\n".join(L) + "\n"


def _fmt_list(xs) -> str:
    if not xs:
        return "none"
    return ", ".join(f"{x:.2f}" for x in xs)
