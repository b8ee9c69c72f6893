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
    resolve_counts,
    train_from_args,
)
from gear_env.params import MODEL_NAMES

FIGURE_SUFFIXES = (".png", ".pdf", ".svg")


def _model_prefix(params) -> str:
    """``"model printed: "`` for a named or overridden model; nothing for the plain default."""
    return "" if params.model_label == "default" else f"model {params.model_label}: "


def _figure_out(args) -> None:
    if getattr(args, "out", None) is not None:
        output_path("--out", args.out, FIGURE_SUFFIXES)


def _wrote(args, path) -> None:
    # With --json, stdout holds the JSON object alone.
    print(f"wrote {path}", file=sys.stderr if getattr(args, "json", False) else sys.stdout)


def _classify(args) -> int:
    from gear_env.analysis.regime import classify

    train = train_from_args(args)
    resolve_counts(args, {"transient": 1000, "periods": 2000}, {"transient": 200, "periods": 400})
    _figure_out(args)
    if train is not None:
        return _classify_train(args, train)
    omega = v.positive("--omega", args.omega)
    variance, seed, steps = operating_options_from_args(args)
    transient = v.integer_at_least("--transient", args.transient, 0)
    periods = v.integer_at_least("--periods", args.periods, 64)
    params = model_from_args(args)
    r = classify(params, omega, variance=variance, seed=seed, transient=transient,
                 n_periods=periods, steps_per_period=steps, **noise_options_from_args(args))
    if args.out is not None:
        from gear_env import dynamics as dyn
        from gear_env.analysis.plotting import poincare_panels_figure
        from gear_env.analysis.poincare import poincare_section

        sec = poincare_section(params, omega, variance=variance, seed=seed, transient=transient,
                               n_points=min(periods, 500), steps_per_period=steps,
                               **noise_options_from_args(args))
        _wrote(args, poincare_panels_figure(sec.points, [(dyn.X13, dyn.X14)], args.out,
                                            title=f"ω = {omega:g}: {r.regime}"))
    if args.json:
        dump_json({**r.to_json(), **params.model_record()})
    else:
        period = "" if r.period is None else f" (period {r.period})"
        print(f"{_model_prefix(params)}ω = {omega:g}, variance = {variance:g}: {r.regime}{period}; "
              f"λ = {r.lyapunov:+.5f} per unit τ, dispersion = {r.dispersion:.4g}")
    return 0


def _classify_train(args, train) -> int:
    import numpy as np

    from gear_env import train_dynamics as td
    from gear_env.analysis import indicators as ind
    from gear_env.analysis import regime as reg
    from gear_env.analysis import two_stage as ts

    omega = v.positive("--omega", args.omega)
    variance, seed, steps = operating_options_from_args(args)
    transient = v.integer_at_least("--transient", args.transient, 0)
    periods = v.integer_at_least("--periods", args.periods, 64)
    noise = noise_options_from_args(args)
    lam, pts, final = ts.lyapunov_sweep(train, [omega], variance=variance, seed=seed,
                                        transient=transient, n_periods=periods,
                                        steps_per_period=steps, record=min(periods, 500), **noise)
    if not np.isfinite(lam[0]):
        # Rerun the reference alone to name the first diverged period (raises DivergenceError).
        ts.poincare_section(train, omega, variance=variance, seed=seed, transient=0,
                            n_points=transient + periods, steps_per_period=steps, **noise)
    r = ts.classify_points(float(lam[0]), pts[0][-reg.DEFAULT_WINDOW:], omega, variance,
                            reg.DEFAULT_LYAPUNOV_TOL, ind.DEFAULT_PERIOD_TOL)
    if args.out is not None:
        from gear_env.analysis.plotting import poincare_panels_figure

        _wrote(args, poincare_panels_figure(
            pts[0], [(td.XA, td.XA_DOT), (td.XB, td.XB_DOT)], args.out,
            title=f"two-stage, ω = {omega:g}: {r.regime}"
                  + ("" if r.period is None else f" (period {r.period} common periods)")))
    if args.json:
        dump_json({**r.to_json(), "omega": omega, "variance": variance, **ts.train_record(train),
                   "period_unit": "common period"})
    else:
        period = "" if r.period is None else f" (period {r.period} common periods)"
        print(f"two-stage, ω = {omega:g}, variance = {variance:g}: {r.regime}{period}; "
              f"λ = {r.lyapunov:+.5f} per unit τ, dispersion = {r.dispersion:.4g}")
    return 0


def _lyapunov(args) -> int:
    from gear_env.analysis.lyapunov import lyapunov

    train = train_from_args(args)
    resolve_counts(args, {"transient": 500, "periods": 1000}, {"transient": 100, "periods": 200})
    _figure_out(args)
    if train is not None:
        return _lyapunov_train(args, train)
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
    if args.out is not None:
        from gear_env.analysis.plotting import convergence_figure

        _wrote(args, convergence_figure(r.tau, r.history, args.out, tol=1e-3,
                                        title=f"ω = {omega:g}, variance {variance:g}"))
    if args.json:
        dump_json({"omega": omega, "variance": variance, **params.model_record(),
                   "exponent": r.exponent, "per_period": r.per_period, "convergence": conv})
    else:
        print(f"{_model_prefix(params)}ω = {omega:g}, variance = {variance:g}: "
              f"λ = {r.exponent:+.6f} per unit τ ({r.per_period:+.6f} per mesh period)")
        for c in conv:
            print(f"  after τ = {c['tau']:10.1f}: λ = {c['exponent']:+.6f}")
    return 0


def _lyapunov_train(args, train) -> int:
    from gear_env.analysis import two_stage as ts

    omega = v.positive("--omega", args.omega)
    variance, seed, steps = operating_options_from_args(args)
    transient = v.integer_at_least("--transient", args.transient, 0)
    periods = v.integer_at_least("--periods", args.periods, 1)
    d0 = v.positive("--d0", args.d0)
    r = ts.lyapunov(train, omega, variance=variance, seed=seed, transient=transient,
                    n_periods=periods, steps_per_period=steps, d0=d0, **noise_options_from_args(args))
    checkpoints = sorted({max(1, len(r.history) * q // 4) for q in (1, 2, 3, 4)})
    conv = [{"tau": float(r.tau[i - 1]), "exponent": float(r.history[i - 1])} for i in checkpoints]
    if args.out is not None:
        from gear_env.analysis.plotting import convergence_figure

        _wrote(args, convergence_figure(r.tau, r.history, args.out, tol=1e-3,
                                        title=f"two-stage, ω = {omega:g}, variance {variance:g} "
                                              "(common-period map)"))
    if args.json:
        dump_json({"omega": omega, "variance": variance, **ts.train_record(train),
                   "exponent": r.exponent, "per_period": r.per_period,
                   "per_common_period": r.per_period * train.mesh1_periods, "convergence": conv})
    else:
        print(f"two-stage, ω = {omega:g}, variance = {variance:g}: λ = {r.exponent:+.6f} per unit τ "
              f"({r.per_period:+.6f} per stage-1 mesh period)")
        for c in conv:
            print(f"  after τ = {c['tau']:10.1f}: λ = {c['exponent']:+.6f}")
    return 0


def _sweep_grid(args):
    import numpy as np

    lo = v.positive("--omega-min", args.omega_min)
    hi = v.positive("--omega-max", args.omega_max)
    if hi <= lo:
        raise ValueError(f"`--omega-max` must be > `--omega-min` = {lo:g}, got {hi:g}.")
    num = v.integer_at_least("--num", args.num, 2)
    return np.linspace(lo, hi, num)


def _nulls(a) -> list:
    """A nested list with NaN as null (strict JSON)."""
    import numpy as np

    a = np.asarray(a, dtype=float)
    return np.where(np.isfinite(a), a, None).tolist()


def _bifurcation_train(args, train) -> int:
    from gear_env import train_dynamics as td
    from gear_env.analysis import two_stage as ts
    from gear_env.analysis.plotting import train_bifurcation_figure

    grid = _sweep_grid(args)
    variance, seed, steps = operating_options_from_args(args)
    transient = v.integer_at_least("--transient", args.transient, 0)
    points = v.integer_at_least("--points", args.points, 1)
    if args.out is None and args.data is None and not args.json:
        raise ValueError("`--out`, `--data` or `--json` must be given, got none.")
    _figure_out(args)
    if args.data is not None:
        output_path("--data", args.data, (".npz",))
    res = ts.bifurcation(train, grid, variance=variance, seed=seed, transient=transient,
                         n_points=points, steps_per_period=steps, direction=args.direction,
                         fresh=args.fresh, **noise_options_from_args(args))
    if args.data is not None:
        _wrote(args, res.save(args.data))
    if args.out is not None:
        _wrote(args, train_bifurcation_figure(
            res, args.out, coords=(td.XA, td.XB), labels=("$x_a$ (mesh 1)", "$x_b$ (mesh 2)"),
            title=f"two-stage train, common-period map, variance {variance:g}, φ23 = {train.phase23:g}"))
    if args.json:
        sweeps = {}
        for name, data in (("up", res.up), ("down", res.down)):
            if data is not None:
                key = "fresh" if res.direction == "fresh" else name
                sweeps[key] = {"x_a": _nulls(data[:, :, td.XA]), "x_b": _nulls(data[:, :, td.XB])}
        dump_json({"omega": grid.tolist(), "variance": variance, **ts.train_record(train),
                   "direction": res.direction, "strobe": "common period", "transient": transient,
                   "points": points, "sweeps": sweeps, "diverged": res.diverged.tolist()})
    if res.n_diverged:
        bad = ", ".join(f"{w:g}" for w in res.values[res.diverged])
        print(f"gear-env bifurcation: {res.n_diverged} of {res.values.shape[0]} ω values diverged "
              f"(null in the JSON, NaN in the data): ω = {bad}", file=sys.stderr)
    return 0


def _bifurcation(args) -> int:
    import numpy as np

    from gear_env.analysis.bifurcation import bifurcation
    from gear_env.analysis.plotting import bifurcation_figure

    train = train_from_args(args)
    resolve_counts(args, {"transient": 300, "points": 100}, {"transient": 60, "points": 40})
    if train is not None:
        return _bifurcation_train(args, train)
    if args.json:
        raise ValueError("`--json` is only available with --train two-stage (the single pair "
                         "writes --data .npz), got it with --train single.")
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
    add_model_options(p, train=True)
    p.add_argument("--transient", type=int, default=None,
                   help="transient mesh periods (default 1000; two-stage: 200 common periods)")
    p.add_argument("--periods", type=int, default=None,
                   help="averaging mesh periods (default 2000; two-stage: 400 common periods)")
    p.add_argument("--json", action="store_true",
                   help='print {"regime", "period", "lyapunov", "dispersion", "model", '
                   '"model_overrides"} as one JSON object (two-stage: "train", "train_params", '
                   'the period in common periods)')
    p.add_argument("--out", default=None, help="also write the Poincaré map (.png, .pdf or .svg)")
    p.set_defaults(func=_classify)

    p = subparsers.add_parser(
        "lyapunov", help="largest Lyapunov exponent at one ω (Benettin, shared noise)",
        description="Two trajectories with Benettin renormalisation every mesh period; under "
                    "noise both see the same Δω sequence. λ is per unit nondimensional time τ.",
    )
    add_model_options(p, train=True)
    p.add_argument("--transient", type=int, default=None,
                   help="transient mesh periods (default 500; two-stage: 100 common periods)")
    p.add_argument("--periods", type=int, default=None,
                   help="averaging mesh periods (default 1000; two-stage: 200 common periods, "
                   "renormalised every common period)")
    p.add_argument("--d0", type=float, default=1e-8, help="separation of the trajectories (default 1e-8)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--out", default=None,
                   help="also write the running estimate's convergence (.png, .pdf or .svg)")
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
    add_model_options(p, omega=False, train=True)
    p.add_argument("--direction", choices=("up", "down", "both"), default="both",
                   help="sweep direction (default both)")
    p.add_argument("--fresh", action="store_true", help="start every ω from the zero state")
    p.add_argument("--transient", type=int, default=None,
                   help="transient periods per ω (default 300; two-stage: 60 common periods)")
    p.add_argument("--points", type=int, default=None,
                   help="Poincaré points per ω (default 100; two-stage: 40, one per common period)")
    p.add_argument("--out", default=None, help="figure to write (.png, .pdf or .svg)")
    p.add_argument("--data", default=None, help=".npz file to write")
    p.add_argument("--json", action="store_true",
                   help="two-stage: print the points of x_a and x_b per ω and sweep as one JSON object "
                   "(diverged values are null)")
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

    _register_vibration(subparsers)


# ----------------------------------------------------------------------------------
# Vibration commands: frequency response, order spectrum, contact loss
# ----------------------------------------------------------------------------------


def _vibration_params(args):
    """The train's TwoStageParams, or the single pair's ModelParams (a one-mesh train)."""
    train = train_from_args(args)
    return (train if train is not None else model_from_args(args)), train


def _record(params, train) -> dict:
    from gear_env.analysis import two_stage as ts

    return ts.train_record(train) if train is not None else {"train": "single",
                                                            **params.model_record()}


def _mesh_labels(train) -> tuple[str, ...]:
    return ("mesh 1 (x_a / b_1)", "mesh 2 (x_b / b_2)") if train is not None else ("mesh (x13 / b)",)


def _frequency_response(args) -> int:
    from gear_env.analysis import vibration as vib
    from gear_env.analysis.plotting import frequency_response_figure

    params, train = _vibration_params(args)
    resolve_counts(args, {"transient": 200, "periods": 40}, {"transient": 40, "periods": 8})
    grid = _sweep_grid(args)
    variance, seed, steps = operating_options_from_args(args)
    transient = v.integer_at_least("--transient", args.transient, 0)
    periods = v.integer_at_least("--periods", args.periods, 1)
    _figure_out(args)
    fr = vib.frequency_response(params, grid, variance=variance, seed=seed, transient=transient,
                               n_periods=periods, steps_per_period=steps, direction=args.direction,
                               **noise_options_from_args(args))
    if args.out is not None:
        _wrote(args, frequency_response_figure(
            fr, args.out, mesh_labels=_mesh_labels(train),
            title=f"{'two-stage train' if train is not None else 'single pair'}: DTE against ω, "
                  f"swept up and down, variance {variance:g}"))
    n_bad = sum(int(m.sum()) for m in fr.diverged.values())
    if args.json:
        dump_json({**fr.to_json(), **_record(params, train),
                   "units": "each mesh's DTE over its own backlash", "meshes": list(_mesh_labels(train))})
    else:
        for d, st in fr.sweeps.items():
            print(f"# sweep {d}: ω, then per mesh RMS, peak-to-peak, contact loss, back side")
            for i, w in enumerate(fr.values):
                cells = " ".join(f"{st['rms'][i, m]:9.4g} {st['peak_to_peak'][i, m]:9.4g} "
                                 f"{st['contact_loss'][i, m]:7.4f} {st['back_side'][i, m]:7.4f}"
                                 for m in range(st["rms"].shape[1]))
                print(f"{w:8.4f} {cells}")
    if n_bad:
        print(f"gear-env frequency-response: {n_bad} runs diverged (null in the JSON)", file=sys.stderr)
    return 0


def _order_spectrum(args) -> int:
    from gear_env.analysis import vibration as vib
    from gear_env.analysis.plotting import order_spectrum_figure

    params, train = _vibration_params(args)
    resolve_counts(args, {"transient": 500, "periods": 320}, {"transient": 100, "periods": 64})
    omega = v.positive("--omega", args.omega)
    variance, seed, steps = operating_options_from_args(args)
    transient = v.integer_at_least("--transient", args.transient, 0)
    periods = v.integer_at_least("--periods", args.periods, 1)
    _figure_out(args)
    lines = vib.spectrum_lines(params)
    max_order = (v.positive("--max-order", args.max_order) if args.max_order is not None
                 else 2.5 * max(lines.values()) / 2.0)
    spec = vib.order_spectrum(params, omega, variance=variance, seed=seed, transient=transient,
                             n_periods=periods, steps_per_period=steps,
                             **noise_options_from_args(args))
    if args.out is not None:
        _wrote(args, order_spectrum_figure(
            spec, args.out, mesh_labels=_mesh_labels(train), max_order=max_order,
            title=f"{'two-stage train' if train is not None else 'single pair'}: order spectra of the "
                  f"DTE at ω = {omega:g} (order 1 = one input-shaft revolution)"))
    keep = (spec.orders <= max_order)
    peaks = [[{"order": o, "amplitude": a} for o, a in spec.peaks(m, args.peaks)]
             for m in range(spec.amplitude.shape[0])]
    if args.json:
        dump_json({"omega": omega, "variance": variance, **_record(params, train),
                   "axis": "orders of the input shaft", "resolution": float(spec.orders[1]),
                   "lines": lines, "peaks": peaks, "statistics": spec.statistics.to_json(),
                   "orders": spec.orders[keep].tolist(),
                   "amplitude": spec.amplitude[:, keep].tolist()})
    else:
        print(f"# order spectra at ω = {omega:g} (input-shaft orders, resolution "
              f"{spec.orders[1]:.4g}); lines: " + ", ".join(f"{k} {o:.4g}" for k, o in lines.items()))
        for m, lab in enumerate(_mesh_labels(train)):
            print(f"{lab}: largest peaks " + ", ".join(f"{o:.4g} ({a:.3g})" for o, a in
                                                       spec.peaks(m, args.peaks)))
    return 0


def _contact(args) -> int:
    from gear_env.analysis import two_stage as ts
    from gear_env.analysis import vibration as vib
    from gear_env.analysis.plotting import dte_history_figure

    params, train = _vibration_params(args)
    resolve_counts(args, {"transient": 500, "periods": 100}, {"transient": 100, "periods": 20})
    omega = v.positive("--omega", args.omega)
    variance, seed, steps = operating_options_from_args(args)
    transient = v.integer_at_least("--transient", args.transient, 0)
    periods = v.integer_at_least("--periods", args.periods, 1)
    _figure_out(args)
    om = ts.frequencies(params, omega, variance, transient + periods, seed,
                        **noise_options_from_args(args))
    tau, X = vib.dense_history(params, ts._x0(params, None), om, steps, omega, transient)
    st = vib.dte_statistics(X[1:], params)
    if args.out is not None:
        last = min(X.shape[0], 4 * ts.common_periods(params) * steps + 1)  # the last 4 strobes
        dte = X[-last:, list(vib.dte_coords(params))] / vib.backlashes(params)[None, :]
        _wrote(args, dte_history_figure(
            tau[-last:], dte, args.out, mesh_labels=_mesh_labels(train),
            title=f"ω = {omega:g}: contact loss {', '.join(f'{c:.3f}' for c in st.contact_loss)}, "
                  f"back side {', '.join(f'{c:.3f}' for c in st.back_side)}"))
    if args.json:
        dump_json({"omega": omega, "variance": variance, **_record(params, train),
                   "samples": int(X.shape[0] - 1), "meshes": list(_mesh_labels(train)),
                   **st.to_json()})
    else:
        for m, lab in enumerate(_mesh_labels(train)):
            print(f"{lab}: contact loss {st.contact_loss[m]:.4f}, back side {st.back_side[m]:.4f} "
                  f"of {X.shape[0] - 1} RK4 samples; RMS {st.rms[m]:.4g}, peak-to-peak "
                  f"{st.peak_to_peak[m]:.4g}")
    return 0


def _reproduce_two_stage(args) -> int:
    from gear_env.analysis.two_stage_report import reproduce_two_stage

    output_dir("--out", args.out)
    print(f"wrote {reproduce_two_stage(args.out, quick=args.quick, progress=not args.no_progress)}")
    return 0


def _register_vibration(subparsers) -> None:
    counts = ("in mesh periods for --train single, in common periods (5 stage-1 mesh periods) for "
              "--train two-stage")
    p = subparsers.add_parser(
        "frequency-response",
        help="RMS and peak-to-peak DTE per mesh against ω, swept up and down (jumps show)",
        description="At each ω of the grid the state continues from the previous ω's end, runs "
                    "--transient periods, and every RK4 step of the next --periods periods gives each "
                    "mesh's dynamic transmission error (its x over its own backlash): RMS of the "
                    f"fluctuation, peak-to-peak, and the contact-loss (|x| < b) and back-side (x < -b) "
                    f"shares. Counts are {counts}.",
    )
    p.add_argument("--omega-min", type=float, required=True, help="lowest ω")
    p.add_argument("--omega-max", type=float, required=True, help="highest ω")
    p.add_argument("--num", type=int, required=True, help="number of ω values (>= 2)")
    add_model_options(p, omega=False, train=True)
    p.add_argument("--direction", choices=("up", "down", "both"), default="both",
                   help="sweep direction (default both)")
    p.add_argument("--transient", type=int, default=None,
                   help="transient periods per ω (default 200 mesh / 40 common periods)")
    p.add_argument("--periods", type=int, default=None,
                   help="periods of dense history per ω (default 40 mesh / 8 common periods)")
    p.add_argument("--out", default=None, help="figure to write (.png, .pdf or .svg)")
    p.add_argument("--json", action="store_true", help="print one JSON object (diverged runs null)")
    p.set_defaults(func=_frequency_response)

    p = subparsers.add_parser(
        "order-spectrum",
        help="order spectra of each mesh's DTE, with mesh orders, combination tones and shaft orders",
        description="Amplitude spectrum (Hann window) of each mesh's DTE over its backlash, from every "
                    "RK4 step of --periods periods after --transient; the x-axis is in orders of the "
                    "input shaft (mesh 1 at z1 = 28, mesh 2 at z1 z3/z2 = 11.2), with lines at both "
                    "mesh orders, the combination tones m f1 ± n f2 (m, n ≤ 2) and the shaft orders. "
                    f"Counts are {counts}.",
    )
    add_model_options(p, train=True)
    p.add_argument("--transient", type=int, default=None,
                   help="transient periods (default 500 mesh / 100 common periods)")
    p.add_argument("--periods", type=int, default=None,
                   help="periods analysed (default 320 mesh / 64 common periods: 0.0875 orders resolution)")
    p.add_argument("--max-order", type=float, default=None,
                   help="highest order plotted and written (default 1.25 × the highest line)")
    p.add_argument("--peaks", type=int, default=8, help="largest peaks listed per mesh (default 8)")
    p.add_argument("--out", default=None, help="figure to write (.png, .pdf or .svg)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_order_spectrum)

    p = subparsers.add_parser(
        "contact", help="per-mesh contact-loss and back-side impact shares at one ω",
        description="Share of the RK4 samples of --periods periods after --transient in which each "
                    "mesh's teeth are apart (|x| < b: contact loss) or in back-side contact "
                    f"(x < -b), with the DTE statistics. Counts are {counts}.",
    )
    add_model_options(p, train=True)
    p.add_argument("--transient", type=int, default=None,
                   help="transient periods (default 500 mesh / 100 common periods)")
    p.add_argument("--periods", type=int, default=None,
                   help="periods sampled (default 100 mesh / 20 common periods)")
    p.add_argument("--out", default=None,
                   help="figure of the last 4 periods' DTE with the contact boundaries (.png, .pdf or .svg)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_contact)

    p = subparsers.add_parser(
        "reproduce-two-stage",
        help="the two-stage findings page (onset, new regimes, assembly phase) into DIR/README.md",
        description="Chaos onset at the paper's variances, regimes over ω, bifurcation diagrams, "
                    "frequency response, order spectra and the assembly phase φ23, for the two-stage "
                    "train beside the single pair at the same settings. Each block is cached under "
                    "DIR/cache (a killed run resumes). About 15-20 minutes of one core.",
    )
    p.add_argument("--out", required=True, help="output directory (created)")
    p.add_argument("--quick", action="store_true", help="coarse grids, for testing (not findings)")
    p.add_argument("--no-progress", action="store_true", help="no progress lines")
    p.set_defaults(func=_reproduce_two_stage)
