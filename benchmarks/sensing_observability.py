"""How much the Sensing split's observation allows: controllers against the sensor noise.

    python benchmarks/sensing_observability.py [--episodes 10]
        [--out docs/results/sensing_observability.json] [--table]

The Sensing split observes only x13, with sensor noise σ (0.02 on the train split, 0.04
on the test split). Its feasibility rule was met with ``lqr``, which reads the true
14-state and so never sees the sensor. This script asks what the observation itself
allows, on ``gear_env/Sensing-test-small-v1`` with σ from 0 to the split's 0.04:

- ``lqr`` (model + true state): the split's ceiling, blind to σ;
- ``lqr-ekf`` (model + observation): the same law on an extended-Kalman-filter estimate
  of the 14-state from the x13 readings, the model-based best a controller that reads
  the observation can do here (the separation principle's LQG);
- ``ogy-delay`` (observation only): the data-driven OGY in x13's delay coordinates.

It also prints the filter's estimate error ‖x̂ − x‖ (median and 90th percentile over steps
100-200 of a run with random actions, seed 3), against ``lqr``'s neighbourhood radius
0.05: where the error is as large as the radius, no estimate of the state tells whether
the orbit is near. Each agent is scored by ``agents.evaluate.evaluate`` (the closed-loop
judge) over ``--episodes`` episodes from the split's eval seed.

Last, the LQG floor (``agents.controllers.lqr_ekf.lqg_floor``): for each unstable orbit
that ``lqr``'s design can use at ω0 = 1.2 (periods 1-8), the least RMS action with which
any controller that reads this observation holds the linearised orbit in the stationary
regime (the Kalman filter and the minimum-energy gains, the LQG optimum), at each σ, and
the σ at which it reaches the band (RMS action 1). The results file is written atomically
after every cell and a rerun skips the cells it already holds (resume after a kill).
"""

from __future__ import annotations

import argparse
import json
import os
import sys

from _results import read_results, score_cell, table, write_atomic

ENV_ID = "gear_env/Sensing-test-small-v1"
SIGMAS = (0.0, 0.005, 0.01, 0.02, 0.04)
AGENTS = ("lqr", "lqr-ekf", "ogy-delay")
# the split's ω0, where lqr's orbits are designed
OMEGA0 = 1.2
# the filter's error run: random actions for ERROR_STEPS steps, error over the last half
ERROR_STEPS, ERROR_SEED = 200, 3


def _label(sigma: float) -> str:
    return f"σ = {sigma:g}" + (" (the split's)" if sigma == 0.04 else "")


def filter_error(sigma: float) -> dict:
    """Median and 90th percentile of lqr-ekf's ‖x̂ − x‖ over the second half of a random run."""
    import numpy as np

    from agents.controllers.lqr_ekf import estimate_errors
    from agents.envs import make_env

    env = make_env(ENV_ID, {"sensor_noise": sigma})
    errors = estimate_errors(env, steps=ERROR_STEPS, seed=ERROR_SEED, action_seed=ERROR_SEED)
    tail = errors[ERROR_STEPS // 2:]
    return {"median": float(np.median(tail)), "p90": float(np.percentile(tail, 90))}


def floor_cells(data: dict, path: str) -> None:
    """The LQG floor of every usable orbit at each σ, and the σ where it reaches the band."""
    from agents.controllers import ogy_design
    from agents.controllers.base import EnvInfo
    from agents.controllers.lqr_ekf import lqg_floor
    from agents.controllers.privileged import OGY_PERIODS, _lqr_gains
    from agents.envs import make_env

    info = EnvInfo.from_env(make_env(ENV_ID, {}))
    floors = data.setdefault("lqg_floor", {})
    for period in OGY_PERIODS:
        name = f"period {period}"
        if f"{name} | edge" in floors:
            continue
        try:
            d = ogy_design(info, OMEGA0, periods=(period,))
        except ValueError:
            floors[f"{name} | edge"] = None  # no usable orbit of this period
            write_atomic(path, data)
            continue
        gains = _lqr_gains(d.orbit, d.b_action, 1.0)

        def floor(sigma, d=d, gains=gains):
            return lqg_floor(d.orbit, d.b_action, gains, process_variance=info.fixed_variance(),
                             sensor_noise=sigma)

        for sigma in SIGMAS:
            f = floor(sigma)
            floors[f"{name} | {_label(sigma)}"] = {
                "period": period, "sigma": sigma,
                "multiplier": float(abs(d.orbit.multipliers[0])),
                "rms_action": f.rms_action, "rms_deviation": f.rms_deviation,
                "rms_error": f.rms_error}
        lo, hi = 0.0, max(SIGMAS)  # the σ where the floor's RMS action is the band's 1
        if floor(lo).rms_action >= 1.0 or floor(hi).rms_action <= 1.0:
            edge = lo if floor(lo).rms_action >= 1.0 else None
        else:
            while hi - lo > 1e-4:
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if floor(mid).rms_action < 1.0 else (lo, mid)
            edge = 0.5 * (lo + hi)
        floors[f"{name} | edge"] = edge
        write_atomic(path, data)


def floor_table(data: dict) -> str:
    """The LQG floor per usable orbit and σ as a Markdown table."""
    floors = data.get("lqg_floor", {})
    lines = ["| orbit | |μ| | σ | RMS action (band: 1) | RMS distance from the orbit | RMS filter error |",
             "|---|---|---|---|---|---|"]
    edges = []
    for key, f in floors.items():
        name, what = key.split(" | ", 1)
        if what == "edge":
            if f is not None:
                edges.append(f"{name}: σ = {f:.4f}")
            continue
        lines.append(f"| {name} | {f['multiplier']:.3g} | {f['sigma']:g} | {f['rms_action']:.3f} | "
                     f"{f['rms_deviation']:.4f} | {f['rms_error']:.4f} |")
    lines.append("")
    lines.append("The floor reaches the band (RMS action 1) at " +
                 ("; ".join(edges) if edges else "no σ of the grid") + ".")
    return "\n".join(lines)


def error_table(data: dict) -> str:
    """The filter's estimate error per σ as a Markdown table."""
    lines = ["| σ | median ‖x̂ − x‖ | 90th percentile |", "|---|---|---|"]
    for key, e in data.get("filter_error", {}).items():
        lines.append(f"| {key} | {e['median']:.4f} | {e['p90']:.4f} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    """Entry point."""
    p = argparse.ArgumentParser(prog="python benchmarks/sensing_observability.py",
                                description=__doc__.split("\n")[0])
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--agents", nargs="+", default=list(AGENTS), choices=AGENTS)
    p.add_argument("--out", default="docs/results/sensing_observability.json")
    p.add_argument("--table", action="store_true",
                   help="print the results file as Markdown tables and exit")
    args = p.parse_args(argv)
    if args.episodes < 1:
        p.error(f"--episodes must be at least 1, got {args.episodes}")
    if args.table:
        data = read_results(p, args.out)
        print(f"Closed-loop regular fraction (mean effort) on {ENV_ID} at sensor noise σ, "
              f"{data['episodes']} episodes from seed {data['seed']} "
              f"(python benchmarks/sensing_observability.py):\n")
        print(table(data))
        print(f"\nlqr-ekf's estimate error (random actions, seed {ERROR_SEED}, steps "
              f"{ERROR_STEPS // 2}-{ERROR_STEPS}; lqr's radius 0.05):\n")
        print(error_table(data))
        print("\nThe LQG floor: the least RMS action that holds each usable orbit of lqr's "
              "design, linearised, from this observation (Kalman filter and minimum-energy "
              "gains):\n")
        print(floor_table(data))
        return 0

    from gear_env import suite

    seed = suite.get(ENV_ID).eval_seed
    data = {"env_id": ENV_ID, "seed": seed, "episodes": args.episodes, "cells": {},
            "filter_error": {}}
    if os.path.exists(args.out):
        with open(args.out) as fh:
            old = json.load(fh)
        if old.get("episodes") == args.episodes and old.get("seed") == seed:
            data = {**data, **old}
    for sigma in SIGMAS:
        label = _label(sigma)
        if label not in data["filter_error"]:
            data["filter_error"][label] = filter_error(sigma)
            write_atomic(args.out, data)
        for agent in args.agents:
            key = f"{label} | {agent}"
            if key in data["cells"]:
                continue
            score_cell(data, args.out, label, ENV_ID, {"sensor_noise": sigma}, agent, agent)
    floor_cells(data, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
