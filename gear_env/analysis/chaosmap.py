"""2-D chaos maps: the largest Lyapunov exponent and the regime over ω × one more parameter.

``chaos_map(params, omegas, param, values; seeds=1, seed=0, transient=500,
n_periods=1000, steps_per_period=256, backend="local", address=None, workers=None,
chunk=16, work_dir=None, progress=False) -> ChaosMap``

Every cell (value j, ω i, noise seed k) is :func:`~gear_env.analysis.regime.classify_sweep`
at ω_i with the parameter set to ``values[j]`` and Δω drawn with seed ``seed + k``
(common random numbers across the grid, as in ``lyapunov_sweep``). The grid is cut into
jobs of ``chunk`` ω values at one (value, seed) and mapped over :mod:`gear_env.parallel`,
so the same grid gives bit-identical arrays on every backend and with any chunking.
With ``work_dir`` each finished chunk is written there atomically and a rerun skips it.

``param`` is ``"variance"`` (Var Δω) or a scalar field of ``ModelParams``: ``mu``,
``f_at``, ``f_m``, ``delta_xi``, ``phi``, ``k71`` or a coefficient such as ``xi71``.

A cell whose integration leaves the finite numbers is *diverged*: its exponent and
dispersion are NaN in the arrays, its regime is −1, and ``diverged`` marks it.

``gear-env map ...`` is the command line (:func:`register`).
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gear_env import _validate as v
from gear_env._validate import DivergenceError
from gear_env.analysis import regime as _regime
from gear_env.analysis.plotting import pyplot, save_figure
from gear_env.noise import check_noise
from gear_env.params import ModelParams

#: The paper's three noise variances of Δω (MODEL.md), marked on variance maps.
PAPER_VARIANCES = (0.000522, 0.00522, 0.0522)
REGIME_CODES = {"periodic": 0, "quasi-periodic": 1, "chaotic": 2}
DIVERGED_CODE = -1
_SCALAR_FIELDS = ("mu", "f_at", "f_m", "delta_xi", "phi", "k71", "b")
_COEFFICIENT = r"^(xi[1-7][12]|k[1-6]1)$"


@dataclass(frozen=True)
class ChaosMap:
    """A chaos map over ``values`` (rows) × ``omega`` (columns) × noise seeds.

    Attributes:
        omega: (N,) mesh frequencies.
        values: (M,) values of ``param``.
        param: The second parameter's name.
        seeds: (K,) the Δω seeds.
        lyapunov: (M, N, K) largest exponent per unit τ (NaN where diverged).
        regime: (M, N, K) int8: 0 periodic, 1 quasi-periodic, 2 chaotic, −1 diverged.
        dispersion: (M, N, K) dispersion of the last 32 (x13, x14) points (NaN where diverged).
        diverged: (M, N, K) bool.
        options: The integration options (transient, n_periods, steps_per_period; noise
            and noise_tau unless the default "iid-period").
    """

    omega: np.ndarray
    values: np.ndarray
    param: str
    seeds: np.ndarray
    lyapunov: np.ndarray
    regime: np.ndarray
    dispersion: np.ndarray
    diverged: np.ndarray
    options: dict[str, Any] = field(default_factory=dict)

    def save(self, path) -> Path:
        """Write the arrays to ``path`` (.npz), atomically."""
        from gear_env.parallel import atomic_write_bytes

        buf = io.BytesIO()
        np.savez(buf, omega=self.omega, values=self.values, param=np.array(self.param),
                 seeds=self.seeds, lyapunov=self.lyapunov, regime=self.regime,
                 dispersion=self.dispersion, diverged=self.diverged,
                 options=np.array(json.dumps(self.options)))
        path = Path(path)
        atomic_write_bytes(path, buf.getvalue())
        return path

    def summary(self) -> dict[str, Any]:
        """JSON-safe summary: grid, counts per regime, diverged cells, chaotic fraction per value."""
        ok = ~self.diverged
        counts = {name: int(np.sum(self.regime == code)) for name, code in REGIME_CODES.items()}
        chaotic = np.where(ok, self.regime == REGIME_CODES["chaotic"], False)
        n_ok = ok.sum(axis=(1, 2))
        frac = [float(c / n) if n else None for c, n in zip(chaotic.sum(axis=(1, 2)), n_ok, strict=True)]
        lam = self.lyapunov[ok]
        return {
            "param": self.param,
            "omega": [float(self.omega[0]), float(self.omega[-1]), int(self.omega.size)],
            "values": [float(x) for x in self.values],
            "seeds": [int(s) for s in self.seeds],
            "cells": int(self.regime.size),
            "regimes": counts,
            "diverged": int(self.diverged.sum()),
            "chaotic_fraction_by_value": frac,
            "lyapunov_range": [float(lam.min()), float(lam.max())] if lam.size else None,
            **self.options,
        }


def _param_name(param: str) -> str:
    import re

    if param == "variance" or param in _SCALAR_FIELDS or re.match(_COEFFICIENT, str(param)):
        return param
    raise ValueError(
        f"`param` must be 'variance', one of {', '.join(_SCALAR_FIELDS)} or a coefficient "
        f"xi11..xi72 / k11..k61, got {param!r}."
    )


def _check_grid(name: str, values, *, positive: bool) -> np.ndarray:
    try:
        arr = np.array(values, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"`{name}` must be an array of numbers, got {values!r}.") from None
    if arr.size < 1 or not np.all(np.isfinite(arr)):
        raise ValueError(f"`{name}` must be a non-empty array of finite numbers, got {arr!r}.")
    if positive and np.any(arr <= 0):
        raise ValueError(f"`{name}` must contain numbers > 0 only, got {arr!r}.")
    return arr


def _cell_params(base: ModelParams, param: str, value: float) -> tuple[ModelParams, float | None]:
    """``(params, variance)`` of one row: variance rows keep ``base``."""
    if param == "variance":
        return base, value
    return base.replace(**{param: float(value)}), None


def map_chunk(*, params: ModelParams, omegas: list[float], variance: float, seed: int,
              transient: int, n_periods: int, steps_per_period: int, noise: str = "iid-period",
              noise_tau: float | None = None) -> dict[str, np.ndarray]:
    """One job: classify every ω of ``omegas`` at one parameter value and one seed.

    A chunk whose integration diverges (``DivergenceError``) is redone ω by ω so that
    only the diverging cells are lost (and marked); bad input raises as usual.

    Returns:
        ``{"lyapunov", "regime", "dispersion", "diverged"}``, each of length ``len(omegas)``.
    """
    kw = dict(variance=variance, seed=seed, transient=transient, n_periods=n_periods,
              steps_per_period=steps_per_period, noise=noise, noise_tau=noise_tau)
    n = len(omegas)
    lam = np.full(n, np.nan)
    reg = np.full(n, DIVERGED_CODE, dtype=np.int8)
    disp = np.full(n, np.nan)
    try:
        rows = list(_regime.classify_sweep(params, omegas, **kw))
    except DivergenceError:
        # The kernel's state left the finite numbers somewhere in the chunk (the sweep
        # refuses the whole batch): classify cell by cell to keep the others.
        rows = []
        for w in omegas:
            try:
                rows.append(_regime.classify_sweep(params, [w], **kw)[0])
            except DivergenceError:
                rows.append(None)
    for i, r in enumerate(rows):
        if r is None or not (math.isfinite(r.lyapunov) and math.isfinite(r.dispersion)):
            continue
        lam[i], reg[i], disp[i] = r.lyapunov, REGIME_CODES[r.regime], r.dispersion
    return {"lyapunov": lam, "regime": reg, "dispersion": disp, "diverged": reg == DIVERGED_CODE}


def _spec_key(params, omegas, param, values, seeds, opts, chunk) -> str:
    spec = json.dumps({"params": repr(params), "omega": omegas.tolist(), "param": param,
                       "values": values.tolist(), "seeds": seeds.tolist(), "chunk": chunk,
                       **opts}, sort_keys=True)
    return hashlib.sha256(spec.encode()).hexdigest()[:16]


def chaos_map(
    params: ModelParams | None = None,
    omegas=(),
    param: str = "variance",
    values=(),
    *,
    seeds: int = 1,
    seed: int = 0,
    variance: float = 0.0,
    noise: str = "iid-period",
    noise_tau: float | None = None,
    transient: int = 500,
    n_periods: int = 1000,
    steps_per_period: int = 256,
    backend: str = "local",
    address: str | None = None,
    workers: int | None = None,
    chunk: int = 16,
    work_dir=None,
    progress: bool = False,
) -> ChaosMap:
    """Largest Lyapunov exponent and regime over the grid ``values × omegas × seeds``.

    Args:
        params: Base model parameters; ``None`` means ``ModelParams()`` (MODEL.md).
        omegas: (N,) mesh frequencies, all > 0.
        param: The second parameter (see the module docstring). Default "variance".
        values: (M,) its values (variance ≥ 0; others as ``ModelParams`` accepts).
        seeds: K noise seeds per cell, ``seed .. seed + K − 1``. Default 1.
        seed: First noise seed. Default 0.
        variance: Var(Δω) of every cell when ``param`` is not "variance". Default 0.
        noise: Noise model of Δω, "iid-period" (default), "iid-step" or "ou"
            (:mod:`gear_env.noise`).
        noise_tau: Correlation time of "ou" in mesh periods; None otherwise.
        transient: Discarded mesh periods. Default 500.
        n_periods: Averaging mesh periods (≥ 64). Default 1000.
        steps_per_period: RK4 steps per period. Default 256.
        backend: ``"local"`` or ``"ray"`` (:func:`gear_env.parallel.run_jobs`).
        address: Ray cluster address (``"auto"``, ``"HOST:PORT"``); ``None`` = local Ray.
        workers: Local processes (default: all CPUs).
        chunk: ω values per job. Default 16.
        work_dir: Directory for the chunk results (resume after a kill); ``None`` keeps
            them in memory only.
        progress: Progress bar over the jobs.

    Returns:
        A :class:`ChaosMap`.

    Raises:
        ValueError: For an invalid argument (one sentence naming it).
    """
    from gear_env import parallel
    from gear_env.analysis.lyapunov import _params

    base = _params(params)
    grid = _check_grid("omegas", omegas, positive=True)
    param = _param_name(param)
    vals = _check_grid("values", values, positive=False)
    for x in vals:  # validate every row before any job starts
        if param == "variance":
            v.nonnegative("variance", x)
        else:
            _cell_params(base, param, x)
    base_variance = v.nonnegative("variance", variance)
    k = v.integer_at_least("seeds", seeds, 1)
    seed = v.integer_at_least("seed", seed, 0)
    transient = v.integer_at_least("transient", transient, 0)
    n_periods = v.integer_at_least("n_periods", n_periods, _regime.DEFAULT_WINDOW)
    from gear_env.dynamics import MIN_STEPS_PER_PERIOD

    steps_per_period = v.integer_at_least("steps_per_period", steps_per_period, MIN_STEPS_PER_PERIOD)
    chunk = v.integer_at_least("chunk", chunk, 1)
    parallel.check_backend(backend, address)
    seed_arr = np.arange(seed, seed + k, dtype=np.int64)
    noise, noise_tau = check_noise(noise, noise_tau)
    opts = {"transient": transient, "n_periods": n_periods, "steps_per_period": steps_per_period}
    if noise != "iid-period":  # the default keeps the options (and work-dir keys) as before
        opts = {**opts, "noise": noise, "noise_tau": noise_tau}
    m, n = vals.size, grid.size
    jobs, where = [], []
    for j, val in enumerate(vals):
        p, var = _cell_params(base, param, val)
        for kk, s in enumerate(seed_arr):
            for start in range(0, n, chunk):
                stop = min(start + chunk, n)
                row_var = float(var) if var is not None else base_variance
                jobs.append(dict(params=p, omegas=grid[start:stop].tolist(), variance=row_var,
                                 seed=int(s), **opts))
                where.append((j, kk, start, stop))
    out = {name: np.empty((m, n, k), dtype=dt) for name, dt in
           (("lyapunov", np.float64), ("regime", np.int8), ("dispersion", np.float64),
            ("diverged", bool))}

    def place(i: int, res: dict[str, np.ndarray]) -> None:
        j, kk, start, stop = where[i]
        for name in out:
            out[name][j, start:stop, kk] = res[name]

    todo = list(range(len(jobs)))
    wdir = None
    if work_dir is not None:
        wdir = Path(work_dir) / _spec_key(base, grid, param, vals, seed_arr,
                                          {**opts, "variance": base_variance}, chunk)
        wdir.mkdir(parents=True, exist_ok=True)
        todo = []
        for i in range(len(jobs)):
            f = wdir / _chunk_name(where[i])
            if f.is_file():
                with np.load(f) as d:
                    place(i, {name: d[name] for name in out})
            else:
                todo.append(i)

    def done(t: int, res: dict[str, np.ndarray]) -> None:
        i = todo[t]
        place(i, res)
        if wdir is not None:
            buf = io.BytesIO()
            np.savez(buf, **res)
            parallel.atomic_write_bytes(wdir / _chunk_name(where[i]), buf.getvalue())

    parallel.run_jobs(map_chunk, [jobs[i] for i in todo], backend=backend, address=address,
                      workers=workers, progress=progress, desc="map", on_result=done)
    if param != "variance":
        opts = {**opts, "variance": base_variance}
    opts = {**opts, **base.model_record()}  # the record only: not in the resume key
    return ChaosMap(omega=grid, values=vals, param=param, seeds=seed_arr, options=opts, **out)


def _chunk_name(w: tuple[int, int, int, int]) -> str:
    j, kk, start, stop = w
    return f"v{j:05d}_s{kk:04d}_w{start:06d}-{stop:06d}.npz"


def map_figure(cmap: ChaosMap, path, *, title: str | None = None) -> Path:
    """Heat maps of the seed-mean exponent and of the chaotic fraction; diverged cells marked.

    On a variance map the paper's three variances are drawn as dashed lines.
    """
    plt = pyplot()

    ok = ~cmap.diverged
    n_ok = ok.sum(axis=2)
    lam_sum = np.where(ok, cmap.lyapunov, 0.0).sum(axis=2)
    with np.errstate(invalid="ignore", divide="ignore"):
        lam = np.where(n_ok > 0, lam_sum / np.maximum(n_ok, 1), np.nan)
        chaotic = np.where(n_ok > 0, (cmap.regime == 2).sum(axis=2) / np.maximum(n_ok, 1), np.nan)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    finite = lam[np.isfinite(lam)]
    lim = float(np.max(np.abs(finite))) if finite.size else 1.0
    lim = lim if lim > 0 else 1e-3
    panels = ((axes[0], lam, "RdBu_r", -lim, lim, "mean λ per unit τ"),
              (axes[1], chaotic, "magma", 0.0, 1.0, "fraction of seeds chaotic"))
    for ax, data, cm, lo, hi, label in panels:
        im = ax.pcolormesh(cmap.omega, cmap.values, np.ma.masked_invalid(data), cmap=cm,
                           vmin=lo, vmax=hi, shading="nearest")
        fig.colorbar(im, ax=ax, label=label)
        bad = cmap.diverged.any(axis=2)
        if bad.any():
            jj, ii = np.nonzero(bad)
            ax.plot(cmap.omega[ii], cmap.values[jj], "kx", ms=4, label="diverged")
            ax.legend(loc="upper right", fontsize=7)
        ax.set_xlabel("ω")
        if cmap.param == "variance":
            for var in PAPER_VARIANCES:
                if cmap.values.min() <= var <= cmap.values.max():
                    ax.axhline(var, color="tab:green", ls="--", lw=1.0)  # visible on both colour maps
                    ax.annotate(f"paper: {var:g}", (cmap.omega[0], var), fontsize=7, va="bottom",
                                color="tab:green")
    axes[0].set_ylabel(cmap.param)
    o = cmap.options
    fig.suptitle(title or f"gear_env chaos map: ω × {cmap.param}, {cmap.seeds.size} seed(s), "
                 f"{o.get('transient')} + {o.get('n_periods')} periods, N = {o.get('steps_per_period')}",
                 fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path, 100, make_parent=True)


def _linspace(lo_name, lo, hi_name, hi, num_name, num, *, positive: bool) -> np.ndarray:
    lo = v.positive(lo_name, lo) if positive else v.finite(lo_name, lo)
    hi = v.positive(hi_name, hi) if positive else v.finite(hi_name, hi)
    num = v.integer_at_least(num_name, num, 1)
    if num > 1 and hi <= lo:
        raise ValueError(f"`{hi_name}` must be > `{lo_name}` = {lo:g}, got {hi:g}.")
    return np.linspace(lo, hi, num)


def _map_command(args) -> int:
    from gear_env.cli import model_from_args, noise_options_from_args, output_path

    omegas = _linspace("--omega-min", args.omega_min, "--omega-max", args.omega_max,
                       "--num-omega", args.num_omega, positive=True)
    try:
        param = _param_name(args.param)
    except ValueError:
        raise ValueError(
            f"`--param` must be 'variance', one of {', '.join(_SCALAR_FIELDS)} or a coefficient "
            f"xi11..xi72 / k11..k61, got {args.param!r}."
        ) from None
    values = _linspace("--param-min", args.param_min, "--param-max", args.param_max,
                       "--num-param", args.num_param, positive=False)
    if param == "variance" and values[0] < 0:
        raise ValueError(f"`--param-min` must be >= 0 for the variance, got {values[0]:g}.")
    seeds = v.integer_at_least("--seeds", args.seeds, 1)
    seed = v.integer_at_least("--seed", args.seed, 0)
    transient = v.integer_at_least("--transient", args.transient, 0)
    periods = v.integer_at_least("--periods", args.periods, _regime.DEFAULT_WINDOW)
    from gear_env.dynamics import MIN_STEPS_PER_PERIOD

    steps = v.integer_at_least("--steps-per-period", args.steps_per_period, MIN_STEPS_PER_PERIOD)
    workers = None if args.workers is None else v.integer_at_least("--workers", args.workers, 1)
    from gear_env.parallel import check_backend

    check_backend(args.backend, args.address, name="--backend")
    if args.address is not None and args.backend != "ray":
        raise ValueError(f"`--address` = {args.address!r} needs `--backend ray`.")
    data = output_path("--data", args.data, (".npz",))  # checked before any work
    if args.out is not None:
        output_path("--out", args.out, (".png", ".pdf", ".svg"))
    t0 = time.perf_counter()
    res = chaos_map(model_from_args(args), omegas, param, values, seeds=seeds, seed=seed,
                    variance=v.nonnegative("--variance", args.variance),
                    **noise_options_from_args(args), transient=transient, n_periods=periods,
                    steps_per_period=steps,
                    backend=args.backend, address=args.address, workers=workers,
                    chunk=args.chunk, work_dir=data.with_name(f".{data.name}.work"),
                    progress=not args.no_progress and sys.stderr.isatty())
    seconds = time.perf_counter() - t0
    res.save(data)
    _remove_work(data.with_name(f".{data.name}.work"))
    fig = map_figure(res, args.out) if args.out is not None else None
    summary = {**res.summary(), "seconds": round(seconds, 2), "data": str(data),
               "figure": None if fig is None else str(fig)}
    if args.json:
        sys.stdout.write(json.dumps(summary, allow_nan=False) + "\n")
    else:
        c = summary["regimes"]
        print(f"{summary['cells']} cells in {seconds:.1f} s: {c['periodic']} periodic, "
              f"{c['quasi-periodic']} quasi-periodic, {c['chaotic']} chaotic, "
              f"{summary['diverged']} diverged")
        print(f"wrote {data}" + (f" and {fig}" if fig is not None else ""))
    return 0


def _remove_work(wdir: Path) -> None:
    import shutil

    if wdir.is_dir():
        shutil.rmtree(wdir, ignore_errors=True)


def register(subparsers) -> None:
    """Add the ``map`` subcommand (listed in ``gear_env.cli.COMMAND_MODULES``)."""
    from gear_env.cli import add_model_options

    p = subparsers.add_parser(
        "map",
        help="2-D chaos map: Lyapunov exponent and regime over ω × a second parameter",
        description=(
            "Classify the motion on a grid of ω × PARAM with K noise seeds per cell, in "
            "parallel jobs (local processes or Ray). Chunk results are kept next to --data "
            "until the map is written, so a killed map resumes where it stopped."
        ),
    )
    add_model_options(p, omega=False)
    p.add_argument("--omega-min", type=float, required=True, help="lowest ω")
    p.add_argument("--omega-max", type=float, required=True, help="highest ω")
    p.add_argument("--num-omega", type=int, required=True, help="number of ω values")
    p.add_argument("--param", required=True,
                   help="second parameter: variance, mu, f_at, f_m, delta_xi, phi, k71, xi11..xi72")
    p.add_argument("--param-min", type=float, required=True, help="lowest value of PARAM")
    p.add_argument("--param-max", type=float, required=True, help="highest value of PARAM")
    p.add_argument("--num-param", type=int, required=True, help="number of PARAM values")
    p.add_argument("--seeds", type=int, default=1, help="noise seeds per cell, from --seed on (default 1)")
    p.add_argument("--transient", type=int, default=500, help="transient mesh periods (default 500)")
    p.add_argument("--periods", type=int, default=1000, help="averaging mesh periods (default 1000)")
    p.add_argument("--backend", default="local", help="local (processes, default) or ray")
    p.add_argument("--address", default=None, help="Ray cluster: auto or HOST:PORT (default: a local Ray)")
    p.add_argument("--workers", type=int, default=None, help="local processes (default: all CPUs)")
    p.add_argument("--chunk", type=int, default=16, help="ω values per job (default 16)")
    p.add_argument("--data", required=True, help=".npz file to write")
    p.add_argument("--out", default=None, help="PNG heat map to write")
    p.add_argument("--json", action="store_true", help="print one JSON summary")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_map_command)
