"""Sensitivity of the paper's claims to the readings of its text (issue 13).

``sensitivity_study(settings; evaluate, progress) -> StudyResult``

The readings are the documented options of ``ModelParams`` (MODEL.md, "Readings of the
paper"): bearing coupling (``coupling``: "backlash" | "linear") × friction factor
(``friction``: "lambda" | "eta" | "eta-mu2") × stiffness (``stiffness``: "constant" |
"contact-length"), the full factorial of 12, plus the noise models ("iid-step", "ou")
on the default reading and on the reading closest to the paper. For each the study
measures, with the regime rules of :mod:`.regime` (λ > 1e-3 chaotic; dispersion >
0.02 for the dispersion criterion):

- the chaotic windows on a coarse ω grid over 0.46..1.6 (deterministic);
- the deterministic onset above 0.8, refined to 0.001 (multi-level scans of the
  bracket before the first chaotic coarse point);
- the onset above 0.8 at the paper's three variances, by the Lyapunov and by the
  dispersion criterion, refined the same way;
- the regimes at the paper's named ω values.

Nothing is fitted: every reading is a reading of the paper's text, every noise model is
physically motivated (the OU correlation time is one pinion revolution, z1 = 28 mesh
periods), and no number is chosen to approach the paper's.

The heavy loop is one function over (reading, ω grid, variance), :func:`evaluate`,
which returns λ, dispersion and regime at every ω and caches each call on disk
(``$GEAR_ENV_CACHE_DIR/sensitivity``, atomic writes), so a killed run resumes and a
rerun is quick. ``sensitivity_study(evaluate=...)`` accepts any function with its
signature (e.g. one that farms the grid out to a 2-D map job layer).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import tempfile
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np

from gear_env.analysis import regime as reg
from gear_env.analysis.plotting import pyplot, save_figure
from gear_env.params import COUPLING_MODES, FRICTION_MODES, STIFFNESS_MODES, ModelParams

_CACHE_VERSION = 1
#: One revolution of the pinion (z1 = 28 teeth): a shaft-speed fluctuation cannot be
#: correlated over less than the shaft's own period, so τ_OU = 28 mesh periods.
OU_TAU = 28.0


@dataclass(frozen=True)
class Reading:
    """One reading of the paper: the three model options and a noise model."""

    coupling: str = "backlash"
    friction: str = "lambda"
    stiffness: str = "constant"
    noise: str = "iid-period"
    noise_tau: float | None = None

    def params(self) -> ModelParams:
        """The ``ModelParams`` of this reading (MODEL.md defaults otherwise)."""
        return ModelParams(coupling=self.coupling, friction=self.friction, stiffness=self.stiffness)

    @property
    def model(self) -> Reading:
        """The same reading with the default noise model (its deterministic twin)."""
        return Reading(self.coupling, self.friction, self.stiffness)

    @property
    def label(self) -> str:
        """Short label, e.g. ``f(x13) · μλ · const``."""
        c = "f(x13)" if self.coupling == "backlash" else "x13"
        f = {"lambda": "μλ", "eta": "μη", "eta-mu2": "μ²η"}[self.friction]
        k = "const" if self.stiffness == "constant" else "L(θ)"
        noise = "" if self.noise == "iid-period" else (
            " · iid-step" if self.noise == "iid-step" else f" · OU τ={self.noise_tau:g}")
        return f"{c} · {f} · {k}{noise}"


def factorial() -> tuple[Reading, ...]:
    """The 12 readings coupling × friction × stiffness; MODEL.md's default first."""
    return tuple(Reading(c, f, k) for c in COUPLING_MODES for f in FRICTION_MODES
                 for k in STIFFNESS_MODES)


@dataclass(frozen=True)
class Settings:
    """Grids and run lengths of the study.

    Attributes:
        det_step: Step of the deterministic coarse grid over 0.46..1.6.
        noise_step: Step of the coarse grid over 0.8..1.6 under noise.
        det_refine: Scan steps refining the deterministic onset bracket, coarse to fine.
            One 0.001 level: λ is not monotone near the onset (1.183 chaotic, 1.184 not,
            1.185 chaotic for MODEL.md), so a coarser intermediate level can step over
            the first chaotic point that section 6's 0.001 scan finds.
        noise_refine: The same under noise.
        transient: Transient mesh periods per point (regime default 1000).
        n_periods: Averaging mesh periods per point (regime default 2000).
        steps_per_period: RK4 steps per mesh period.
        seed: Noise seed.
    """

    det_step: float = 0.02
    noise_step: float = 0.04
    det_refine: tuple[float, ...] = (0.001,)
    noise_refine: tuple[float, ...] = (0.008, 0.001)
    transient: int = reg.DEFAULT_TRANSIENT
    n_periods: int = reg.DEFAULT_N_PERIODS
    steps_per_period: int = 256
    seed: int = 0


FULL = Settings()
QUICK = Settings(det_step=0.1, noise_step=0.2, det_refine=(), noise_refine=(), transient=100,
                 n_periods=200, steps_per_period=64)


@dataclass(frozen=True)
class Sweep:
    """λ, dispersion and regime at every ω of one (reading, grid, variance)."""

    omegas: tuple[float, ...]
    lyapunov: tuple[float, ...]
    dispersion: tuple[float, ...]
    regimes: tuple[str, ...]
    seconds: float = 0.0  # wall time of the computation (kept in the cache record)


def cache_dir():
    """``$GEAR_ENV_CACHE_DIR/sensitivity`` (or ``~/.cache/gear_env/sensitivity``)."""
    return reg.cache_dir() / "sensitivity"


def _key(reading: Reading, omegas, variance: float, s: Settings) -> str:
    if variance == 0.0:  # no noise is drawn: every noise model is the same run
        reading = reading.model
    blob = json.dumps({"v": _CACHE_VERSION, "reading": asdict(reading),
                       "params": repr(reading.params()), "omegas": [float(w) for w in omegas],
                       "variance": float(variance), "transient": s.transient,
                       "n_periods": s.n_periods, "steps": s.steps_per_period, "seed": s.seed},
                      sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:32]


def evaluate(reading: Reading, omegas, variance: float, s: Settings = FULL) -> Sweep:
    """Classify every ω of ``omegas`` under ``reading`` at ``variance`` (cached on disk).

    The heavy loop of the study: one parallel :func:`~.regime.classify_sweep`.
    """
    omegas = tuple(float(w) for w in np.round(np.asarray(omegas, dtype=float), 12))
    path = cache_dir() / f"{_key(reading, omegas, variance, s)}.json"
    try:
        d = json.loads(path.read_text())
        return Sweep(tuple(d["omegas"]), tuple(d["lyapunov"]), tuple(d["dispersion"]),
                     tuple(d["regimes"]), float(d["seconds"]))
    except (OSError, ValueError, KeyError, TypeError):
        pass
    t0 = time.perf_counter()
    noise = reading if variance > 0.0 else reading.model
    res = reg.classify_sweep(reading.params(), omegas, variance=variance, seed=s.seed,
                             transient=s.transient, n_periods=s.n_periods,
                             steps_per_period=s.steps_per_period, noise=noise.noise,
                             noise_tau=noise.noise_tau)
    out = Sweep(omegas, tuple(r.lyapunov for r in res), tuple(r.dispersion for r in res),
                tuple(r.regime for r in res), time.perf_counter() - t0)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
        with os.fdopen(fd, "w") as fh:
            json.dump({**asdict(out), "reading": asdict(reading), "variance": variance}, fh)
        os.replace(tmp, path)
    except OSError:
        pass  # an unwritable cache only costs recomputation
    return out


Evaluator = Callable[[Reading, tuple, float, Settings], Sweep]


def _grid(lo: float, hi: float, step: float) -> np.ndarray:
    n = int(math.floor((hi - lo) / step + 1e-9)) + 1
    return np.round(lo + step * np.arange(n), 12)


def _first(values, threshold) -> int | None:
    idx = np.flatnonzero(np.asarray(values) > threshold)
    return None if idx.size == 0 else int(idx[0])


@dataclass(frozen=True)
class Onset:
    """First ω ≥ the grid start past a criterion's threshold (``None``: none below 1.6).

    ``at_start`` is True when the very first grid point (0.8) already fires: the
    criterion then gives no onset above the start.
    """

    omega: float | None
    value: float | None
    at_start: bool = False


def find_onset(reading: Reading, coarse: Sweep, variance: float, criterion: str,
               refine: tuple[float, ...], s: Settings, ev: Evaluator) -> Onset:
    """Refine the first coarse point past the threshold by scans of finer steps.

    Each level scans the open bracket (previous point, first point] at its step; the
    first point past the threshold there becomes the new upper end. If a level finds
    none (λ is not monotone in ω), the coarser point is kept.
    """
    attr, thr = (("lyapunov", reg.DEFAULT_LYAPUNOV_TOL) if criterion == "lyapunov"
                 else ("dispersion", reg.DEFAULT_DISPERSION_THRESHOLD))
    grid = np.array(coarse.omegas)
    vals = getattr(coarse, attr)
    i = _first(vals, thr)
    if i is None:
        return Onset(None, None)
    if i == 0:
        return Onset(float(grid[0]), float(vals[0]), at_start=True)
    lo, hi, val = float(grid[i - 1]), float(grid[i]), float(vals[i])
    for step in refine:
        fine = _grid(lo + step, hi - 0.5 * step, step)
        if fine.size == 0:
            continue
        sw = ev(reading, tuple(fine), variance, s)
        fv = getattr(sw, attr)
        j = _first(fv, thr)
        if j is None:
            lo = float(fine[-1])
            continue
        hi, val = float(fine[j]), float(fv[j])
        lo = float(fine[j - 1]) if j > 0 else lo
    return Onset(round(hi, 6), val)


@dataclass(frozen=True)
class ReadingResult:
    """Everything measured for one reading."""

    reading: Reading
    det: Sweep | None
    windows: tuple[tuple[float, float], ...]
    nonperiodic: tuple[tuple[float, float], ...]
    onset_det: Onset | None
    onsets: dict = field(default_factory=dict)  # (variance, criterion) -> Onset
    named: Sweep | None = None


def study_reading(reading: Reading, s: Settings, ev: Evaluator, variances, named_omegas,
                  *, deterministic: bool = True, tick=lambda desc: None) -> ReadingResult:
    """Measure one reading (the deterministic part only if ``deterministic``)."""
    det = windows = nonper = onset_det = named = None
    if deterministic:
        det = ev(reading, tuple(_grid(0.46, 1.6, s.det_step)), 0.0, s)
        grid = np.array(det.omegas)
        windows = reg._intervals(grid, np.array([r == "chaotic" for r in det.regimes]))
        nonper = reg._intervals(grid, np.array([r != "periodic" for r in det.regimes]))
        above = Sweep(*(tuple(x for w, x in zip(det.omegas, col, strict=True) if w >= 0.8 - 1e-9)
                        for col in (det.omegas, det.lyapunov, det.dispersion, det.regimes)))
        onset_det = find_onset(reading, above, 0.0, "lyapunov", s.det_refine, s, ev)
        named = ev(reading, tuple(named_omegas), 0.0, s)
        tick(f"{reading.label}: deterministic")
    onsets = {}
    for var in variances:
        coarse = ev(reading, tuple(_grid(0.8, 1.6, s.noise_step)), var, s)
        for crit in ("lyapunov", "dispersion"):
            onsets[(var, crit)] = find_onset(reading, coarse, var, crit, s.noise_refine, s, ev)
        tick(f"{reading.label}: variance {var:g}")
    return ReadingResult(reading, det, windows or (), nonper or (), onset_det, onsets, named)


@dataclass(frozen=True)
class StudyResult:
    """The factorial, the noise-model rows and the settings."""

    readings: tuple[ReadingResult, ...]
    noise_rows: tuple[ReadingResult, ...]
    closest: Reading
    settings: Settings
    compute_seconds: float = 0.0  # summed wall time of every sweep, cached or not
    n_points: int = 0  # ω points classified


def score(r: ReadingResult, paper_onset: dict, named_claims, agrees) -> tuple[int, float]:
    """(claims agreed, −|deterministic onset − paper|): larger is closer to the paper."""
    cells = claim_cells(r, paper_onset, named_claims, agrees, r)
    n = sum(ok for _, ok in cells)
    od = r.onset_det.omega if r.onset_det is not None else None
    return n, -(abs(od - paper_onset[0.0]) if od is not None else 9.0)


def _onset_ok(o: Onset | None, target: float, tol: float) -> bool:
    return o is not None and o.omega is not None and not o.at_start and abs(o.omega - target) <= tol + 1e-9


def onset_tolerance(variance: float) -> float:
    """Agreement tolerance on an onset at ``variance``.

    ±0.01 for 1.069 and 1.05 (printed to 0.01 or better), ±0.025 for 0.95 and 0.9
    (printed to 0.05: half of that).
    """
    return 0.01 if variance <= 0.000522 else 0.025


def falling(values) -> bool:
    """Strictly decreasing onset with variance (None, or 'at the start', is not an onset)."""
    if any(v is None for v in values):
        return False
    return all(b < a for a, b in zip(values[:-1], values[1:], strict=False))


def claim_cells(r: ReadingResult, paper_onset: dict, named_claims, agrees, det: ReadingResult):
    """The table's cells for one row: ``[(text, agrees?), ...]`` in column order."""
    cells = []
    od = det.onset_det
    cells.append((_fmt_onset(od), _onset_ok(od, paper_onset[0.0], 0.01)))
    for crit in ("lyapunov", "dispersion"):
        seq = [od.omega if od is not None and not od.at_start else None]
        for var in sorted(v for v in paper_onset if v > 0):
            o = r.onsets.get((var, crit))
            cells.append((_fmt_onset(o), _onset_ok(o, paper_onset[var], onset_tolerance(var))))
            seq.append(o.omega if o is not None and not o.at_start else None)
        cells.append(("yes" if falling(seq) else "no", falling(seq)))
    if det.named is not None:
        for (_, says), regime in zip(named_claims, det.named.regimes, strict=True):
            cells.append((_abbrev(regime), agrees(says, regime)))
    return cells


def _abbrev(regime: str) -> str:
    return {"periodic": "P", "quasi-periodic": "QP", "chaotic": "C"}[regime]


def _fmt_onset(o: Onset | None) -> str:
    if o is None or o.omega is None:
        return "none"
    return f"≤{o.omega:.2f}" if o.at_start else f"{o.omega:.3f}"


def sensitivity_study(variances, named_omegas, paper_onset, named_claims, agrees, *,
                      settings: Settings = FULL, evaluate: Evaluator = evaluate,
                      tick=lambda desc: None) -> StudyResult:
    """Run the factorial and the noise-model rows (see the module docstring).

    Args:
        variances: The paper's variances.
        named_omegas: The paper's named ω values.
        paper_onset: {variance: paper's onset}, with 0.0 the deterministic one.
        named_claims: ((ω, what the paper says), ...), in the order of ``named_omegas``.
        agrees: ``agrees(paper_says, regime) -> bool``.
        settings: Grids and run lengths.
        evaluate: The heavy function (reading, ω tuple, variance, settings) -> Sweep.
        tick: Called with a description after each unit of work (progress).
    """
    spent = [0.0, 0]

    def ev(reading, omegas, variance, s):
        sw = evaluate(reading, omegas, variance, s)
        spent[0] += sw.seconds
        spent[1] += len(sw.omegas)
        return sw

    rows = tuple(study_reading(r, settings, ev, variances, named_omegas, tick=tick)
                 for r in factorial())
    closest = max(rows, key=lambda r: score(r, paper_onset, named_claims, agrees)).reading
    noise_rows = []
    bases = [factorial()[0]] + ([closest] if closest != factorial()[0] else [])
    for base in bases:
        for noise, tau in (("iid-step", None), ("ou", OU_TAU)):
            rd = Reading(base.coupling, base.friction, base.stiffness, noise, tau)
            noise_rows.append(study_reading(rd, settings, ev, variances, named_omegas,
                                            deterministic=False, tick=tick))
    return StudyResult(rows, tuple(noise_rows), closest, settings, spent[0], spent[1])


def n_units(n_variances: int) -> int:
    """Progress units of a full study with ``n_variances`` variances (upper bound)."""
    per = 1 + n_variances
    return 12 * per + 4 * n_variances


def lyapunov_figure(study: StudyResult, path, paper_onset: float):
    """Deterministic λ(ω) of the 12 readings: coupling × friction panels, two stiffnesses."""
    plt = pyplot()

    fig, axes = plt.subplots(2, 3, figsize=(14, 7), sharex=True, sharey=True)
    for r in study.readings:
        ax = axes[COUPLING_MODES.index(r.reading.coupling), FRICTION_MODES.index(r.reading.friction)]
        ls = "-" if r.reading.stiffness == "constant" else "--"
        ax.plot(r.det.omegas, r.det.lyapunov, ls, lw=1.0,
                label=f"κ {'const' if r.reading.stiffness == 'constant' else 'L(θ)'}")
        ax.set_title(r.reading.label.rsplit(" · ", 1)[0], fontsize=10)
    for ax in axes.flat:
        ax.axhline(reg.DEFAULT_LYAPUNOV_TOL, color="k", lw=0.6, ls=":")
        ax.axvline(paper_onset, color="r", lw=0.6, ls=":")
        ax.legend(fontsize=8, loc="upper left")
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("ω")
    for ax in axes[:, 0]:
        ax.set_ylabel("λ per unit τ")
    fig.suptitle("Deterministic largest Lyapunov exponent under each reading "
                 "(dotted: λ = 1e-3 and the paper's onset 1.069)")
    fig.tight_layout()
    return save_figure(fig, path, 110)


def onset_figure(study: StudyResult, path, paper_onset: dict):
    """Onset (λ criterion) against variance for every row, with the paper's table."""
    plt = pyplot()

    variances = sorted(v for v in paper_onset if v > 0)
    xs = np.arange(len(variances) + 1)
    fig, ax = plt.subplots(figsize=(12, 6))
    det = {r.reading.model: r for r in study.readings}
    colors = plt.get_cmap("tab20").colors
    for i, r in enumerate((*study.readings, *study.noise_rows)):
        od = det[r.reading.model].onset_det
        ys = [od.omega if od is not None else np.nan]
        ys += [r.onsets[(v, "lyapunov")].omega or np.nan for v in variances]
        ax.plot(xs, ys, "o-" if r in study.readings else "s--", lw=1.0, ms=3.5,
                color=colors[i % len(colors)], label=r.reading.label)
    ax.plot(xs, [paper_onset[0.0]] + [paper_onset[v] for v in variances], "k*-", ms=10, lw=2,
            label="paper")
    ax.set_xticks(xs, ["0"] + [f"{v:g}" for v in variances])
    ax.set_xlabel("variance of Δω")
    ax.set_ylabel("chaos onset above 0.8 (λ > 1e-3)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7.5, loc="center left", bbox_to_anchor=(1.01, 0.5))
    ax.set_title("Chaos onset by the Lyapunov criterion: every reading and noise model")
    fig.tight_layout()
    return save_figure(fig, path, 110)
