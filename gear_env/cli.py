"""The ``gear-env`` command line.

Each subcommand lives in a module listed in `COMMAND_MODULES` that exposes
``register(subparsers)``; the parsers it adds set ``func(args) -> int``.

Exit codes: 0 success; 2 bad input (a ``ValueError`` from a command, or a malformed
option), printed as ONE line on stderr; 3 a run that diverged
(``gear_env.DivergenceError``), one line naming the period, the cause and the fix.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from gear_env.params import MODEL_NAMES

EXIT_BAD_INPUT = 2
EXIT_DIVERGED = 3


class OneLineParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line on stderr and exit 2 (no usage dump)."""

    def error(self, message: str):  # noqa: D102  (argparse's hook)
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def output_path(option: str, value, suffixes: tuple[str, ...]) -> Path:
    """Check a file to be written BEFORE the work starts; return it as a Path.

    Args:
        option: The option's name as typed (for the message), e.g. ``"--out"``.
        value: The path given.
        suffixes: Accepted extensions, e.g. ``(".png", ".pdf")``.

    Raises:
        ValueError: If the extension is not one of ``suffixes``, the path is a
            directory, or its parent directory does not exist or is not writable.
    """
    import os

    path = Path(value)
    if path.suffix.lower() not in suffixes:
        raise ValueError(
            f"`{option}` must end in {' or '.join(suffixes)}, got {str(value)!r}."
        )
    if path.is_dir():
        raise ValueError(f"`{option}` must be a file, got the directory {str(value)!r}.")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise ValueError(
            f"`{option}` must be in an existing directory, got {str(value)!r} "
            f"({str(parent)!r} does not exist)."
        )
    if not os.access(parent, os.W_OK):
        raise ValueError(f"`{option}` must be in a writable directory, got {str(value)!r}.")
    return path


def output_dir(option: str, value) -> Path:
    """Check an output directory (created later) BEFORE the work starts."""
    import os

    path = Path(value)
    if path.exists() and not path.is_dir():
        raise ValueError(f"`{option}` must be a directory, got the file {str(value)!r}.")
    probe = path
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir() or not os.access(probe, os.W_OK):
        raise ValueError(
            f"`{option}` must be creatable, got {str(value)!r} ({str(probe)!r} is not writable)."
        )
    return path


def dump_json(obj) -> None:
    """Print ``obj`` as one line of strict JSON (NaN/inf raise instead of printing)."""
    json.dump(obj, sys.stdout, allow_nan=False)
    sys.stdout.write("\n")

COMMAND_MODULES: tuple[str, ...] = (
    "gear_env.cli",
    "gear_env.analysis.commands",
    "gear_env.suite",
    "gear_env.analysis.chaosmap",
)


def add_model_options(parser: argparse.ArgumentParser, *, omega: bool = True,
                      train: bool = False) -> None:
    """The operating-point options shared by the simulation subcommands.

    Args:
        parser: The subcommand's parser.
        omega: Add the required ``--omega``; sweeps over ω (``bifurcation``) set False.
        train: Add ``--train`` and the two-stage options (`add_train_options`), for the
            commands that run both trains.
    """
    g = parser.add_argument_group("model (defaults: MODEL.md)")
    if omega:
        g.add_argument("--omega", type=float, required=True, help="nondimensional mesh frequency ω")
    g.add_argument("--model", choices=MODEL_NAMES, default="default",
                   help="named model: default (MODEL.md, for control work) or printed (the paper's "
                   "equations as printed, k_i2 x13, with the contact-length stiffness: to compare "
                   "with the paper); --coupling/--stiffness/--friction override one of its fields")
    g.add_argument("--mu", type=float, default=None, help="friction coefficient μ (default 0.01)")
    g.add_argument("--variance", type=float, default=0.0, help="variance of Δω per mesh period (default 0)")
    g.add_argument("--seed", type=int, default=0, help="seed of the Δω generator (default 0)")
    g.add_argument(
        "--stiffness",
        choices=("constant", "contact-length"),
        default=None,
        help="mesh-stiffness shape κ(θ) (default: the --model's; constant for default)",
    )
    g.add_argument(
        "--steps-per-period",
        type=int,
        default=256,
        help="RK4 steps per mesh period (default 256)",
    )
    g.add_argument(
        "--noise",
        choices=("iid-period", "iid-step", "ou"),
        default="iid-period",
        help="noise model of Δω: one draw per mesh period (default), per RK4 step "
        "(--variance per step), or Ornstein-Uhlenbeck (--variance stationary)",
    )
    g.add_argument("--noise-tau", type=float, default=None,
                   help="correlation time of --noise ou, in mesh periods (required by ou)")
    g.add_argument("--coupling", choices=("backlash", "linear"), default=None,
                   help="reading of the bearing coupling: k_i2 f(x13) (MODEL.md) or the "
                   "paper's printed k_i2 x13 (default: the --model's)")
    g.add_argument("--friction", choices=("lambda", "eta", "eta-mu2"), default=None,
                   help="reading of the friction factor: μλ(θ) (MODEL.md), μη with η = ±1, "
                   "or μ²η (MODEL.md, Readings; default: the --model's)")
    if train:
        add_train_options(parser)


TRAINS = ("single", "two-stage")


def add_train_options(parser: argparse.ArgumentParser, *, default: str = "single") -> None:
    """``--train`` and the two-stage train's options (docs/MODEL.md, "Two-stage train")."""
    g = parser.add_argument_group("train (two-stage: docs/MODEL.md, 'Two-stage train')")
    g.add_argument("--train", choices=TRAINS, default=default,
                   help=f"single: the paper's pair; two-stage: gears 1-2 and 3-4 on an intermediate "
                   f"shaft, strobed at the common period (5 stage-1 mesh periods; --transient and "
                   f"--periods then count common periods) (default {default})")
    g.add_argument("--phase23", type=float, default=None,
                   help="two-stage: assembly phase φ23 [rad] of mesh 2 (default 0; it acts modulo "
                   "2π/5 for 28/70 teeth)")
    g.add_argument("--shaft-stiffness", type=float, default=None,
                   help="two-stage: intermediate shaft stiffness k_s (default 0.1)")
    g.add_argument("--shaft-damping", type=float, default=None,
                   help="two-stage: intermediate shaft damping ξ_s (default 0.005)")
    g.add_argument("--rigid-shaft", action="store_true",
                   help="two-stage: rigid intermediate shaft (θ2 = θ3)")


_TRAIN_ONLY = (("phase23", "--phase23"), ("shaft_stiffness", "--shaft-stiffness"),
               ("shaft_damping", "--shaft-damping"))


def train_from_args(args: argparse.Namespace):
    """``TwoStageParams`` from `add_model_options` arguments, or None for ``--train single``.

    Raises:
        ValueError: For a two-stage option with ``--train single``, or a single-pair-only
            option (``--model`` other than default, ``--coupling``/``--stiffness``/
            ``--friction``, ``--noise iid-step``) with ``--train two-stage``.
    """
    from gear_env import _validate as v

    if args.train == "single":
        for attr, opt in _TRAIN_ONLY:
            if getattr(args, attr) is not None:
                raise ValueError(
                    f"`{opt}` is only used with --train two-stage, got {getattr(args, attr)!r} "
                    "with --train single."
                )
        if args.rigid_shaft:
            raise ValueError("`--rigid-shaft` is only used with --train two-stage, got it with "
                             "--train single.")
        return None
    from gear_env.train_params import TwoStageParams

    if getattr(args, "model", "default") != "default":
        raise ValueError(f"`--model` must be default with --train two-stage (its stage 1 is the "
                         f"default pair), got {args.model!r}.")
    for k in ("stiffness", "coupling", "friction"):
        if getattr(args, k, None) is not None:
            raise ValueError(f"`--{k}` is a single-pair reading, not available with --train "
                             f"two-stage, got {getattr(args, k)!r}.")
    if getattr(args, "noise", "iid-period") == "iid-step":
        raise ValueError("`--noise` must be iid-period or ou with --train two-stage (Ω1 is held "
                         "over each stage-1 mesh period), got 'iid-step'.")
    p = TwoStageParams()
    changes = {}
    if args.phase23 is not None:
        changes["phase23"] = v.finite("--phase23", args.phase23)
    if args.shaft_stiffness is not None:
        changes["shaft_stiffness"] = v.nonnegative("--shaft-stiffness", args.shaft_stiffness)
    if args.shaft_damping is not None:
        changes["shaft_damping"] = v.nonnegative("--shaft-damping", args.shaft_damping)
    if args.rigid_shaft:
        changes["rigid_shaft"] = True
    if getattr(args, "mu", None) is not None:
        mu = v.nonnegative("--mu", args.mu)
        changes["stage1"] = p.stage1.replace(mu=mu)
        changes["stage2"] = p.stage2.replace(mu=mu)
    return p.replace(**changes) if changes else p


def resolve_counts(args: argparse.Namespace, single: dict, two_stage: dict) -> None:
    """Fill ``None`` count options (e.g. ``transient``) with the train's default, in place."""
    table = single if args.train == "single" else two_stage
    for k, val in table.items():
        if getattr(args, k) is None:
            setattr(args, k, val)


def model_from_args(args: argparse.Namespace):
    """Build ``ModelParams`` from `add_model_options` arguments (validated)."""
    from gear_env import _validate as v
    from gear_env.params import ModelParams

    # An explicit --coupling/--stiffness/--friction overrides that field of --model's preset;
    # the returned parameters' `model_overrides` records it.
    changes = {k: getattr(args, k) for k in ("stiffness", "coupling", "friction")
               if getattr(args, k) is not None}
    if args.mu is not None:
        changes["mu"] = v.nonnegative("--mu", args.mu)  # named as the user typed it
    return ModelParams.preset(args.model, **changes)


def operating_options_from_args(args: argparse.Namespace) -> tuple[float, int, int]:
    """Validated ``(variance, seed, steps_per_period)`` from `add_model_options` arguments."""
    from gear_env import _validate as v
    from gear_env.dynamics import MIN_STEPS_PER_PERIOD

    return (
        v.nonnegative("--variance", args.variance),
        v.integer_at_least("--seed", args.seed, 0),
        v.integer_at_least("--steps-per-period", args.steps_per_period, MIN_STEPS_PER_PERIOD),
    )


def noise_options_from_args(args: argparse.Namespace) -> dict:
    """Validated ``{"noise", "noise_tau"}`` keywords from `add_model_options` arguments."""
    from gear_env.noise import check_noise

    if args.noise == "ou" and args.noise_tau is None:
        raise ValueError(
            "`--noise-tau` must be given (a correlation time > 0 in mesh periods) with --noise ou, got none."
        )
    if args.noise != "ou" and args.noise_tau is not None:
        raise ValueError(
            f"`--noise-tau` is only used by --noise ou, got {args.noise_tau!r} with --noise {args.noise}."
        )
    try:
        noise, tau = check_noise(args.noise, args.noise_tau)
    except ValueError:
        raise ValueError(f"`--noise-tau` must be a number > 0, got {args.noise_tau!r}.") from None
    return {"noise": noise, "noise_tau": tau}


def _poincare(args: argparse.Namespace) -> int:
    from gear_env import _validate as v
    from gear_env import divergence
    from gear_env import dynamics as dyn
    from gear_env.noise import mesh_frequencies

    train = train_from_args(args)
    resolve_counts(args, {"transient": 500, "periods": 100}, {"transient": 100, "periods": 100})
    if args.out is not None:
        output_path("--out", args.out, (".png", ".pdf", ".svg"))
    if train is not None:
        return _poincare_train(args, train)
    params = model_from_args(args)
    omega = v.positive("--omega", args.omega)
    variance, seed, steps = operating_options_from_args(args)
    transient = v.integer_at_least("--transient", args.transient, 0)
    periods = v.integer_at_least("--periods", args.periods, 1)
    rng = np.random.default_rng(seed)
    omegas = mesh_frequencies(omega, variance, transient + periods, rng, steps_per_period=steps,
                              **noise_options_from_args(args))
    x0 = np.zeros(dyn.N_STATE)
    pts = dyn.period_map(x0, omegas, params=params, steps_per_period=steps, record=periods)
    divergence.check_run(pts, x0=x0, omegas=omegas, params=params, steps_per_period=steps, omega=omega)
    if args.out is not None:
        from gear_env.analysis.plotting import poincare_panels_figure

        path = poincare_panels_figure(pts, [(dyn.X13, dyn.X14)], args.out,
                                      title=f"ω = {omega:g}, variance {variance:g}")
        print(f"wrote {path}", file=sys.stderr if args.json else sys.stdout)
    if args.json:
        dump_json({"omega": omega, "mu": params.mu, "variance": variance, **params.model_record(),
                   "points": pts.tolist()})
        return 0
    print(
        f"# Poincaré points (θ ≡ 0 mod 2π), model {params.model_label}, ω = {omega}, "
        f"μ = {params.mu}, variance = {variance}, "
        f"periods {transient + 1}..{transient + periods}"
    )
    header = "period " + " ".join(f"{'x' + str(i + 1):>12s}" for i in range(dyn.N_STATE))
    print(header)
    for k, row in enumerate(pts, start=transient + 1):
        print(f"{k:6d} " + " ".join(f"{x:12.6g}" for x in row))
    return 0


def _poincare_train(args: argparse.Namespace, train) -> int:
    from gear_env import _validate as v
    from gear_env import train_dynamics as td
    from gear_env.analysis import two_stage as ts

    omega = v.positive("--omega", args.omega)
    variance, seed, steps = operating_options_from_args(args)
    transient = v.integer_at_least("--transient", args.transient, 0)
    periods = v.integer_at_least("--periods", args.periods, 1)
    sec = ts.poincare_section(train, omega, variance=variance, seed=seed, transient=transient,
                              n_points=periods, steps_per_period=steps,
                              **noise_options_from_args(args))
    if args.out is not None:
        from gear_env.analysis.plotting import poincare_panels_figure

        path = poincare_panels_figure(
            sec.points, [(td.XA, td.XA_DOT), (td.XB, td.XB_DOT)], args.out,
            title=f"two-stage, ω = {omega:g}, variance {variance:g}, φ23 = {train.phase23:g} "
                  f"(common period = {train.mesh1_periods} stage-1 mesh periods)")
        print(f"wrote {path}", file=sys.stderr if args.json else sys.stdout)
    if args.json:
        dump_json({"omega": omega, "variance": variance, **ts.train_record(train),
                   "strobe": "common period", "points": sec.points.tolist()})
        return 0
    print(f"# Poincaré points at the common period ({train.mesh1_periods} stage-1 mesh periods), "
          f"two-stage train, ω = {omega}, variance = {variance}, φ23 = {train.phase23}, "
          f"common periods {transient + 1}..{transient + periods}")
    print("period " + " ".join(f"{'x' + str(i + 1):>12s}" for i in range(td.N_STATE)))
    for k, row in enumerate(sec.points, start=transient + 1):
        print(f"{k:6d} " + " ".join(f"{x:12.6g}" for x in row))
    return 0


def register(subparsers) -> None:
    """Add the ``poincare`` subcommand."""
    p = subparsers.add_parser(
        "poincare",
        help="print the stroboscopic Poincaré points (θ ≡ 0 mod 2π) at one operating point",
        description=(
            "Integrate from the zero state at θ = 0 for T transient mesh periods, then print the "
            "P states that end periods T+1 .. T+P."
        ),
    )
    add_model_options(p, train=True)
    p.add_argument("--transient", type=int, default=None,
                   help="transient mesh periods (default 500; two-stage: 100 common periods)")
    p.add_argument("--periods", type=int, default=None,
                   help="Poincaré points to print (default 100; two-stage: 100 common periods)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    p.add_argument("--out", default=None, help="also write a figure of the Poincaré map (.png, .pdf or .svg)")
    p.set_defaults(func=_poincare)


def build_parser() -> argparse.ArgumentParser:
    """The full ``gear-env`` parser, with every registered subcommand."""
    parser = OneLineParser(
        prog="gear-env",
        description="Helical-gear dynamics: Poincaré maps, bifurcations, Lyapunov exponents, regimes.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name is not None and name.startswith(exc.name):
                continue  # an optional command module that is not installed
            raise
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``gear-env``; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except ValueError as exc:
        from gear_env._validate import DivergenceError

        # API messages name `steps_per_period`; the user typed --steps-per-period.
        msg = str(exc).replace("`steps_per_period`", "--steps-per-period")
        print(f"gear-env {args.command}: error: {msg}", file=sys.stderr)
        return EXIT_DIVERGED if isinstance(exc, DivergenceError) else EXIT_BAD_INPUT
    except BrokenPipeError:
        # The reader (e.g. `| head`) went away: not an error of ours.
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:
        print(f"gear-env {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
