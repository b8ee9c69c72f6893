"""``gear-env`` subcommands of the analysis: classify, lyapunov, bifurcation, timeseries, reproduce.

Registered through ``gear_env.cli.COMMAND_MODULES``. Bad input raises ``ValueError``
(one sentence naming the option); ``gear_env.cli.main`` prints it and exits with 2. A
run that diverges raises ``DivergenceError``: one line naming the period, the cause and
the fix, exit 3 (``bifurcation`` instead marks and counts the diverged ω values).
Output paths are checked before any integration starts; JSON is strict (no NaN).
"""

from __future__ import annotations

import sys

from gear_env import _validate as v
from gear_env.cli import (
    add_model_options,
    dump_json,
    model_from_args,
    noise_options_from_args,
    operating_options_from_args,
    output_dir,
    output_path,
)
from gear_env.params import MODEL_NAMES

FIGURE_SUFFIXES = (".png", ".pdf", ".svg")


def _model_prefix(params) -> str:
    """``"model printed: "`` for a named or overridden model; nothing for the plain default."""
    return "" if params.model_label == "default" else f"model {params.model_label}: "


def _classify(args) -> int:
    from gear_env.analysis.regime import classify

    omega = v.positive("--omega", args.omega)
    variance, seed, steps = operating_options_from_args(args)
    transient = v.integer_at_least("--transient", args.transient, 0)
    periods = v.integer_at_least("--periods", args.periods, 64)
    params = model_from_args(args)
    r = classify(params, omega, variance=variance, seed=seed, transient=transient,
                 n_periods=periods, steps_per_period=steps, **noise_options_from_args(args))
    if args.json:
        dump_json({**r.to_json(), **params.model_record()})
    else:
        period = "" if r.period is None else f" (period {r.period})"
        print(f"{_model_prefix(params)}ω = {omega:g}, variance = {variance:g}: {r.regime}{period}; "
              f"λ = {r.lyapunov:+.5f} per unit τ, dispersion = {r.dispersion:.4g}")
    return 0


def _lyapunov(args) -> int:
    from gear_env.analysis.lyapunov import lyapunov

    omega = v.positive("--omega", args.omega)
    variance, seed, steps = operating_options_from_args(args)
    transient = v.integer_at_least("--transient", args.transient, 0)
    periods = v.integer_at_least("--periods", args.periods, 1)
    d0 = v.positive("--d0", args.d0)
    params = model_from_args(args)
    r = lyapunov(params, omega, variance=variance, seed=seed, transient=transient,
                 n_periods=periods, steps_per_period=steps, d0=d0,
                 **noise_options_from_args(args))
    checkpoints = sorted({max(1, len(r.history) * q // 4) for q in (1, 2, 3, 4)})
    conv = [{"tau": float(r.tau[i - 1]), "exponent": float(r.history[i - 1])} for i in checkpoints]
    if args.json:
        dump_json({"omega": omega, "variance": variance, **params.model_record(),
                   "exponent": r.exponent, "per_period": r.per_period, "convergence": conv})
    else:
        print(f"{_model_prefix(params)}ω = {omega:g}, variance = {variance:g}: "
              f"λ = {r.exponent:+.6f} per unit τ ({r.per_period:+.6f} per mesh period)")
        for c in conv:
            print(f"  after τ = {c['tau']:10.1f}: λ = {c['exponent']:+.6f}")
    return 0


def _bifurcation(args) -> int:
    import numpy as np

    from gear_env.analysis.bifurcation import bifurcation
    from gear_env.analysis.plotting import bifurcation_figure

    lo = v.positive("--omega-min", args.omega_min)
    hi = v.positive("--omega-max", args.omega_max)
    if hi <= lo:
        raise ValueError(f"`--omega-max` must be > `--omega-min` = {lo:g}, got {hi:g}.")
    num = v.integer_at_least("--num", args.num, 2)
    variance, seed, steps = operating_options_from_args(args)
    transient = v.integer_at_least("--transient", args.transient, 0)
    points = v.integer_at_least("--points", args.points, 1)
    if args.out is None and args.data is None:
        raise ValueError("`--out` or `--data` must be given, got neither.")
    if args.out is not None:
        output_path("--out", args.out, FIGURE_SUFFIXES)
    if args.data is not None:
        output_path("--data", args.data, (".npz",))
    res = bifurcation(model_from_args(args), np.linspace(lo, hi, num), variance=variance, seed=seed,
                      transient=transient, n_points=points, steps_per_period=steps,
                      direction=args.direction, fresh=args.fresh, **noise_options_from_args(args),
                      progress=not args.no_progress and sys.stderr.isatty())
    if args.data is not None:
        print(f"wrote {res.save(args.data)}")
    if args.out is not None:
        print(f"wrote {bifurcation_figure(res, args.out)}")
    if res.n_diverged:
        bad = ", ".join(f"{w:g}" for w in res.values[res.diverged])
        print(f"gear-env bifurcation: {res.n_diverged} of {res.values.shape[0]} ω values diverged "
              f"(NaN in the data, left out of the figure): ω = {bad}; raise --steps-per-period "
              "for low ω", file=sys.stderr)
    return 0


def _timeseries(args) -> int:
    from gear_env.analysis.plotting import timeseries_figure
    from gear_env.analysis.timeseries import time_series

    omega = v.positive("--omega", args.omega)
    variance, seed, steps = operating_options_from_args(args)
    transient = v.integer_at_least("--transient", args.transient, 0)
    periods = v.integer_at_least("--periods", args.periods, 1)
    points = v.integer_at_least("--points", args.points, periods)
    output_path("--out", args.out, FIGURE_SUFFIXES)
    ts = time_series(model_from_args(args), omega, variance=variance, seed=seed, transient=transient,
                     n_periods=periods, n_points=points, steps_per_period=steps,
                     **noise_options_from_args(args))
    print(f"wrote {timeseries_figure(ts, args.out)}")
    return 0


def _reproduce(args) -> int:
    from gear_env.analysis.reproduce import reproduce

    output_dir("--out", args.out)
    path = reproduce(args.out, progress=not args.no_progress, quick=args.quick, model=args.model)
    print(f"wrote {path}")
    return 0


def register(subparsers) -> None:
    """Add ``classify``, ``lyapunov``, ``bifurcation``, ``timeseries`` and ``reproduce``."""
    p = subparsers.add_parser(
        "classify", help="regime at one ω: periodic (with period), quasi-periodic or chaotic",
        description="Classify the motion by the largest Lyapunov exponent (chaotic if λ > 1e-3 "
                    "per unit τ) and the dispersion of the Poincaré points (periodic if they repeat "
                    "with a period ≤ 16). The defaults (1000 transient + 2000 averaging periods) "
                    "agree with a 4000-period exponent at every point of the 0.46..1.6 sweep.",
    )
    add_model_options(p)
    p.add_argument("--transient", type=int, default=1000, help="transient mesh periods (default 1000)")
    p.add_argument("--periods", type=int, default=2000, help="averaging mesh periods (default 2000)")
    p.add_argument("--json", action="store_true",
                   help='print {"regime", "period", "lyapunov", "dispersion", "model", '
                   '"model_overrides"} as one JSON object')
    p.set_defaults(func=_classify)

    p = subparsers.add_parser(
        "lyapunov", help="largest Lyapunov exponent at one ω (Benettin, shared noise)",
        description="Two trajectories with Benettin renormalisation every mesh period; under "
                    "noise both see the same Δω sequence. λ is per unit nondimensional time τ.",
    )
    add_model_options(p)
    p.add_argument("--transient", type=int, default=500, help="transient mesh periods (default 500)")
    p.add_argument("--periods", type=int, default=1000, help="averaging mesh periods (default 1000)")
    p.add_argument("--d0", type=float, default=1e-8, help="separation of the trajectories (default 1e-8)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_lyapunov)

    p = subparsers.add_parser(
        "bifurcation", help="bifurcation diagram of x1 and x13 over ω (figure and/or .npz)",
        description="Poincaré points over an ω grid. By default the state is carried from one ω "
                    "to the next (continuation), so jumps and hysteresis show; --direction both "
                    "draws the up (blue) and down (red) sweeps; --fresh starts every ω from zero.",
    )
    p.add_argument("--omega-min", type=float, required=True, help="lowest ω")
    p.add_argument("--omega-max", type=float, required=True, help="highest ω")
    p.add_argument("--num", type=int, required=True, help="number of ω values (>= 2)")
    add_model_options(p, omega=False)
    p.add_argument("--direction", choices=("up", "down", "both"), default="both",
                   help="sweep direction (default both)")
    p.add_argument("--fresh", action="store_true", help="start every ω from the zero state")
    p.add_argument("--transient", type=int, default=300, help="transient periods per ω (default 300)")
    p.add_argument("--points", type=int, default=100, help="Poincaré points per ω (default 100)")
    p.add_argument("--out", default=None, help="figure to write (.png, .pdf or .svg)")
    p.add_argument("--data", default=None, help=".npz file to write")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_bifurcation)

    p = subparsers.add_parser(
        "timeseries", help="time history, phase portrait, Poincaré map and spectrum at one ω",
        description="Write one 4-panel figure: x13(τ), (x13, x14) phase portrait, Poincaré map "
                    "and the amplitude spectrum of x13 in mesh orders.",
    )
    add_model_options(p)
    p.add_argument("--transient", type=int, default=500, help="transient mesh periods (default 500)")
    p.add_argument("--periods", type=int, default=64, help="mesh periods of dense history (default 64)")
    p.add_argument("--points", type=int, default=500, help="Poincaré points (default 500)")
    p.add_argument("--out", required=True, help="figure to write (.png, .pdf or .svg)")
    p.set_defaults(func=_timeseries)

    p = subparsers.add_parser(
        "reproduce", help="regenerate every result of the paper with this model into DIR/REPORT.md",
        description="Bifurcation diagrams (deterministic, three noise levels, μ = 0 and 0.5), "
                    "Poincaré maps and time histories at the paper's ω values, Lyapunov curves and "
                    "the chaos-onset table against the paper's, and the sensitivity of the paper's "
                    "claims to the readings of its text and to the noise model (section 8; its sweeps "
                    "are cached under $GEAR_ENV_CACHE_DIR, so a rerun or a resumed run is quick). "
                    "About 6-12 minutes on 2 cores from a cold cache.",
    )
    p.add_argument("--out", required=True, help="output directory (created)")
    p.add_argument("--model", choices=MODEL_NAMES, default="default",
                   help="named model the report is drawn from: default (MODEL.md) or printed "
                   "(the paper's equations as printed, with the contact-length stiffness); its "
                   "first table compares both with the paper claim by claim")
    p.add_argument("--quick", action="store_true", help="coarse grids, for testing (< 1 minute)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_reproduce)
