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
judge) over ``--episodes`` episodes from the split's eval seed. The results file is
written atomically after every cell and a rerun skips the cells it already holds
(resume after a kill).
"""

from __future__ import annotations

import argparse
import json
import os
import sys

from _results import score_cell, table, write_atomic

ENV_ID = "gear_env/Sensing-test-small-v1"
SIGMAS = (0.0, 0.005, 0.01, 0.02, 0.04)
AGENTS = ("lqr", "lqr-ekf", "ogy-delay")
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
        with open(args.out) as fh:
            data = json.load(fh)
        print(f"Closed-loop regular fraction (mean effort) on {ENV_ID} at sensor noise σ, "
              f"{data['episodes']} episodes from seed {data['seed']} "
              f"(python benchmarks/sensing_observability.py):\n")
        print(table(data))
        print(f"\nlqr-ekf's estimate error (random actions, seed {ERROR_SEED}, steps "
              f"{ERROR_STEPS // 2}-{ERROR_STEPS}; lqr's radius 0.05):\n")
        print(error_table(data))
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
    return 0


if __name__ == "__main__":
    sys.exit(main())
