"""Gear-vibration quantities of a train: DTE per mesh, frequency response, order spectra.

What users of gear-dynamics tools read, for the two-stage train (``TwoStageParams``,
docs/MODEL.md "Two-stage train") and the single pair as a one-mesh train
(``ModelParams``), from the dense RK4 history (``train_dynamics.time_history`` /
``dynamics.time_history``; the kernels are not copied):

- :func:`dte_statistics`, :func:`frequency_response`: RMS and peak-to-peak dynamic
  transmission error per mesh, in each mesh's own backlash units (x_a / b_1, x_b / b_2),
  with the contact-loss and back-side shares (fraction of RK4 samples with |x| < b and
  x < −b), swept up and down in ω;
- :func:`order_spectrum`: amplitude spectra of each mesh's DTE in orders of the INPUT
  shaft, with the mesh orders, their combination tones and the shaft orders.

Counts are in strobe periods: common periods of the train (5 stage-1 mesh periods), mesh
periods of the single pair.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from gear_env import _validate as v
from gear_env import dynamics as dyn
from gear_env import train_dynamics as td
from gear_env.analysis.bifurcation import DIRECTIONS
from gear_env.analysis.two_stage import (
    _any_params,
    _grid,
    _params,
    _raise_if_diverged,
    _x0,
    common_periods,
    frequencies,
)
from gear_env.params import C_B, ModelParams
from gear_env.train_params import TwoStageParams

#: The DTE coordinates of the train's two meshes.
DTE_COORDS = (td.XA, td.XB)


def dte_coords(params) -> tuple[int, ...]:
    """The DTE coordinates: (x_a, x_b) of the train, (x13,) of the single pair."""
    return (dyn.X13,) if isinstance(params, ModelParams) else DTE_COORDS


def backlashes(params) -> np.ndarray:
    """Each mesh's backlash in stage-1 units: (b_1 = 1, b_2 = β_r), or (b,) of a single pair."""
    if isinstance(params, ModelParams):
        return np.array([params.pack()[C_B]])
    sc, _ = _params(params).pack()
    return sc[:, C_B].copy()


# ----------------------------------------------------------------------------------
# Dynamic transmission error, contact loss, frequency response
# ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class DTEStatistics:
    """Per-mesh statistics of the dense history, each mesh in its own backlash units.

    Attributes (each (2,): mesh 1, mesh 2):
        mean: Mean of x / b.
        rms: RMS of the fluctuating part, sqrt(mean((x/b − mean)²)).
        peak_to_peak: max(x/b) − min(x/b).
        contact_loss: Share of RK4 samples with |x| < b (teeth apart).
        back_side: Share of RK4 samples with x < −b (back-side contact).
    """

    mean: np.ndarray
    rms: np.ndarray
    peak_to_peak: np.ndarray
    contact_loss: np.ndarray
    back_side: np.ndarray

    def to_json(self) -> dict:
        """Plain lists (mesh 1, mesh 2) for JSON."""
        return {k.name: [float(x) for x in getattr(self, k.name)] for k in dataclasses.fields(self)}


def dte_statistics(states: np.ndarray, params=None) -> DTEStatistics:
    """:class:`DTEStatistics` of the rows of a dense history (x_a, x_b over their backlash).

    Args:
        states: (n, 30) states (e.g. ``td.time_history(...)[1][1:]``: every RK4 step), or
            (n, 14) of a single pair.
        params: The train (for the backlashes b_1 = 1 and b_2 = β_r), or the single
            pair's ``ModelParams`` (one mesh, x13).
    """
    params = _any_params(params)
    b = backlashes(params)
    x = np.asarray(states)[:, list(dte_coords(params))] / b[None, :]
    mean = x.mean(axis=0)
    return DTEStatistics(
        mean=mean,
        rms=np.sqrt(np.mean((x - mean) ** 2, axis=0)),
        peak_to_peak=x.max(axis=0) - x.min(axis=0),
        contact_loss=np.mean(np.abs(x) < 1.0, axis=0),
        back_side=np.mean(x < -1.0, axis=0),
    )


def dense_history(params, x0, om: np.ndarray, steps: int, omega: float,
                  transient: int) -> tuple[np.ndarray, np.ndarray]:
    """Transient on the period map, then every RK4 step over the rest of ``om`` (P, q).

    Returns ``(tau, X)`` of ``td.time_history`` over ``om[transient:]`` (for a single
    pair's ``ModelParams``, of ``dynamics.time_history`` with q = 1).

    Raises:
        DivergenceError: If the run leaves |x| ≤ 1e3.
    """
    single = isinstance(params, ModelParams)
    q = common_periods(params)
    x = np.array(x0, dtype=np.float64)
    if transient:
        if single:
            x = dyn.period_map(x, om[:transient].reshape(-1), params=params, steps_per_period=steps,
                               record=1)[-1]
        else:
            x = td.period_map(x, om[:transient], params=params, steps_per_period=steps, record=1)[-1]
        _raise_if_diverged(x[None], omega, steps, q, transient - 1)
    if single:
        tau, X = dyn.time_history(x, om[transient:].reshape(-1), params=params, steps_per_period=steps)
    else:
        tau, X = td.time_history(x, om[transient:], params=params, steps_per_period=steps)
    bad = v.bad_rows(X)
    if np.any(bad):
        row = int(np.flatnonzero(bad)[0])
        raise v.divergence_error(transient * q + (row - 1) // steps + 1, omega, steps, X[row])
    return tau, X


@dataclass(frozen=True)
class FrequencyResponse:
    """DTE statistics per mesh against ω, for each sweep direction.

    Attributes:
        values: (W,) ω, increasing.
        sweeps: direction ("up"/"down") -> {statistic name -> (W, 2) array}; NaN where
            the run diverged (see ``diverged``).
        diverged: direction -> (W,) bool.
        meta: Inputs (transient, periods, steps per period, variance, seed).
    """

    values: np.ndarray
    sweeps: dict
    diverged: dict
    meta: dict

    def to_json(self) -> dict:
        """JSON-safe dict: diverged entries are null, never NaN."""
        def clean(a):
            return [[None if not math.isfinite(x) else float(x) for x in row] for row in a]

        return {
            "omega": [float(w) for w in self.values],
            "sweeps": {d: {k: clean(a) for k, a in s.items()} for d, s in self.sweeps.items()},
            "diverged": {d: [bool(b) for b in m] for d, m in self.diverged.items()},
            **self.meta,
        }


def frequency_response(
    params: TwoStageParams | ModelParams | None = None,
    values=(),
    *,
    variance: float = 0.0,
    seed: int = 0,
    transient: int = 40,
    n_periods: int = 8,
    steps_per_period: int = 256,
    direction: str = "both",
    u0=None,
    noise: str = "iid-period",
    noise_tau: float | None = None,
) -> FrequencyResponse:
    """RMS and peak-to-peak DTE per mesh against ω, swept up and down (continuation).

    ``frequency_response(params, ωs; variance=0, seed=0, transient=40, n_periods=8,
    steps_per_period=256, direction="both", u0=None) -> FrequencyResponse``

    ``params`` is the train (``TwoStageParams``; counts in common periods) or a single
    pair (``ModelParams``; counts in mesh periods, one mesh), for side-by-side curves.

    At each ω the state continues from the previous ω's end, runs ``transient`` common
    periods, and every RK4 step of the next ``n_periods`` common periods is summarised by
    :func:`dte_statistics` (RMS, peak-to-peak, contact-loss and back-side shares per
    mesh). Sweeping up and down shows the jumps of the nonlinear response. A value whose
    run diverges is NaN and flagged, and its sweep restarts from ``u0``.

    Raises:
        ValueError: For an invalid argument.
    """
    params = _any_params(params)
    grid = _grid(values)
    variance = v.nonnegative("variance", variance)
    transient = v.integer_at_least("transient", transient, 0)
    n_periods = v.integer_at_least("n_periods", n_periods, 1)
    steps = v.integer_at_least("steps_per_period", steps_per_period, 8)
    direction = v.choice("direction", direction, DIRECTIONS)
    x0 = _x0(params, u0)
    n_mesh = len(dte_coords(params))
    dirs = ["up", "down"] if direction == "both" else [direction]
    names = [f.name for f in dataclasses.fields(DTEStatistics)]
    sweeps, diverged = {}, {}
    for d in dirs:
        stats = {k: np.full((grid.shape[0], n_mesh), np.nan) for k in names}
        bad = np.zeros(grid.shape[0], dtype=bool)
        x = x0.copy()
        for i in (range(grid.shape[0]) if d == "up" else range(grid.shape[0] - 1, -1, -1)):
            om = frequencies(params, float(grid[i]), variance, transient + n_periods, seed,
                             noise=noise, noise_tau=noise_tau)
            try:
                _, X = dense_history(params, x, om, steps, float(grid[i]), transient)
            except v.DivergenceError:
                bad[i] = True
                x = x0.copy()
                continue
            s = dte_statistics(X[1:], params)
            for k in names:
                stats[k][i] = getattr(s, k)
            x = X[-1].copy()
        sweeps[d] = stats
        diverged[d] = bad
    meta = {"transient": transient, "periods": n_periods, "steps_per_period": steps,
            "variance": variance, "seed": int(seed)}
    return FrequencyResponse(grid, sweeps, diverged, meta)


# ----------------------------------------------------------------------------------
# Order spectra
# ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class OrderSpectrum:
    """Amplitude spectra of both meshes' DTE, in orders of the input shaft.

    Attributes:
        orders: (F,) frequency / input-shaft rotation frequency (order 1 = one input
            revolution; mesh 1 is order z1, mesh 2 order z1 z3 / z2).
        amplitude: (2, F) one-sided amplitude of x_a / b_1 and x_b / b_2 (mean removed,
            Hann window, its coherent gain divided out).
        lines: name -> order of the labelled lines (meshes, combination tones, shafts).
        omega: Nominal ω.
        statistics: :class:`DTEStatistics` of the same samples.
    """

    orders: np.ndarray
    amplitude: np.ndarray
    lines: dict
    omega: float
    statistics: DTEStatistics

    def peaks(self, mesh: int, n: int = 5) -> list[tuple[float, float]]:
        """The ``n`` largest local maxima of mesh ``mesh`` (0 or 1) as (order, amplitude)."""
        a = self.amplitude[mesh]
        inner = np.flatnonzero((a[1:-1] > a[:-2]) & (a[1:-1] >= a[2:])) + 1
        top = inner[np.argsort(a[inner])[::-1][:n]]
        return [(float(self.orders[i]), float(a[i])) for i in top]


def spectrum_lines(params, *, max_combination: int = 2) -> dict:
    """Orders (of the input shaft) of the lines to label.

    Mesh 1 at z1, mesh 2 at z1·z3/z2, the combination tones m·f1 ± n·f2 for
    1 ≤ m, n ≤ ``max_combination`` (positive ones only), and the shaft orders: input 1,
    intermediate z1/z2, output z1 z3/(z2 z4). Each mesh order is exact (rational).
    """
    if isinstance(params, ModelParams):
        g = params.geometry
        return {"f1 (mesh)": float(g.z1), "2f1": 2.0 * g.z1, "input shaft": 1.0,
                "output shaft": g.z1 / g.z2}
    g1, g2 = params.stage1.geometry, params.stage2.geometry
    f1 = float(g1.z1)
    f2 = float(g1.z1 * params.ratio)
    lines = {"f1 (mesh 1)": f1, "f2 (mesh 2)": f2}
    for m in range(1, max_combination + 1):
        for n in range(1, max_combination + 1):
            for sign, name in ((1, "+"), (-1, "−")):
                val = m * f1 + sign * n * f2
                if val > 0:
                    lines[f"{m}f1{name}{n}f2"] = val
    lines["input shaft"] = 1.0
    lines["intermediate shaft"] = g1.z1 / g1.z2
    lines["output shaft"] = g1.z1 * g2.z1 / (g1.z2 * g2.z2)
    return lines


def order_spectrum(
    params: TwoStageParams | ModelParams | None = None,
    omega: float = 1.0,
    *,
    variance: float = 0.0,
    seed: int = 0,
    transient: int = 100,
    n_periods: int = 64,
    steps_per_period: int = 256,
    u0=None,
    noise: str = "iid-period",
    noise_tau: float | None = None,
) -> OrderSpectrum:
    """Order spectra of both meshes' DTE at ω, from the dense history ``td.time_history``.

    ``order_spectrum(params, ω; variance=0, seed=0, transient=100, n_periods=64,
    steps_per_period=256, u0=None) -> OrderSpectrum``

    The frequency axis: the sample interval is the mean RK4 step (exact without noise),
    f in cycles per unit τ, and the input shaft turns at Ω1 / (2π z1) cycles per τ
    (Ω1 = ω is stage 1's mesh frequency, z1 the input gear's teeth), so order =
    f · 2π z1 / ω. The resolution is z1 / (q · n_periods) orders (0.0875 by default).

    Raises:
        DivergenceError: If the run leaves |x| ≤ 1e3.
        ValueError: For an invalid argument.
    """
    params = _any_params(params)
    omega = v.positive("omega", omega)
    variance = v.nonnegative("variance", variance)
    transient = v.integer_at_least("transient", transient, 0)
    n_periods = v.integer_at_least("n_periods", n_periods, 1)
    steps = v.integer_at_least("steps_per_period", steps_per_period, 8)
    om = frequencies(params, omega, variance, transient + n_periods, seed, noise=noise,
                     noise_tau=noise_tau)
    tau, X = dense_history(params, _x0(params, u0), om, steps, omega, transient)
    x = X[:-1, list(dte_coords(params))] / backlashes(params)[None, :]
    x = x - x.mean(axis=0)
    n = x.shape[0]
    win = np.hanning(n)
    amp = 2.0 * np.abs(np.fft.rfft(x * win[:, None], axis=0)) / (0.5 * n)
    dt = (tau[-1] - tau[0]) / n
    z1 = (params.geometry if isinstance(params, ModelParams) else params.stage1.geometry).z1
    orders = np.fft.rfftfreq(n, d=dt) * 2.0 * np.pi * z1 / omega
    return OrderSpectrum(orders, amp.T.copy(), spectrum_lines(params), omega,
                         dte_statistics(X[1:], params))
