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


def add_model_options(parser: argparse.ArgumentParser, *, omega: bool = True) -> None:
    """The operating-point options shared by the simulation subcommands.

    Args:
        parser: The subcommand's parser.
        omega: Add the required ``--omega``; sweeps over ω (``bifurcation``) set False.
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
    add_model_options(p)
    p.add_argument("--transient", type=int, default=500, help="transient mesh periods (default 500)")
    p.add_argument("--periods", type=int, default=100, help="Poincaré points to print (default 100)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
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
