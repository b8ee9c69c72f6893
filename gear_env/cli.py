"""The ``gear-env`` command line.

Each subcommand lives in a module listed in `COMMAND_MODULES` that exposes
``register(subparsers)``; the parsers it adds set ``func(args) -> int``. A
``ValueError`` raised by a command (bad input) is printed as one line on stderr and
exits with code 2, the same code argparse uses for malformed options.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
from collections.abc import Sequence

import numpy as np

COMMAND_MODULES: tuple[str, ...] = (
    "gear_env.cli",
    "gear_env.analysis.commands",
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
    g.add_argument("--mu", type=float, default=None, help="friction coefficient μ (default 0.01)")
    g.add_argument("--variance", type=float, default=0.0, help="variance of Δω per mesh period (default 0)")
    g.add_argument("--seed", type=int, default=0, help="seed of the Δω generator (default 0)")
    g.add_argument(
        "--stiffness",
        choices=("constant", "contact-length"),
        default="constant",
        help="mesh-stiffness shape κ(θ) (default constant)",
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
    g.add_argument("--coupling", choices=("backlash", "linear"), default="backlash",
                   help="reading of the bearing coupling: k_i2 f(x13) (default, MODEL.md) or the "
                   "paper's printed k_i2 x13")
    g.add_argument("--friction", choices=("lambda", "eta", "eta-mu2"), default="lambda",
                   help="reading of the friction factor: μλ(θ) (default, MODEL.md), μη with η = ±1, "
                   "or μ²η (MODEL.md, Readings)")


def model_from_args(args: argparse.Namespace):
    """Build ``ModelParams`` from `add_model_options` arguments (validated)."""
    from gear_env import _validate as v
    from gear_env.params import ModelParams

    changes = {"stiffness": args.stiffness, "coupling": args.coupling, "friction": args.friction}
    if args.mu is not None:
        changes["mu"] = v.nonnegative("--mu", args.mu)  # named as the user typed it
    return ModelParams().replace(**changes)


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
    pts = dyn.period_map(np.zeros(dyn.N_STATE), omegas, params=params, steps_per_period=steps, record=periods)
    if args.json:
        out = {"omega": omega, "mu": params.mu, "variance": variance, "points": pts.tolist()}
        json.dump(out, sys.stdout)
        sys.stdout.write("\n")
        return 0
    print(
        f"# Poincaré points (θ ≡ 0 mod 2π), ω = {omega}, μ = {params.mu}, variance = {variance}, "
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
    parser = argparse.ArgumentParser(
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
        print(f"gear-env {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        # The reader (e.g. `| head`) went away: not an error of ours.
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:
        print(f"gear-env {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
