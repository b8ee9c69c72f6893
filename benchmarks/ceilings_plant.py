"""The privileged ceilings on the Plant task: closed-loop regular fraction per controller.

    python benchmarks/ceilings_plant.py [--episodes 10] [--out docs/results/ceilings_plant.json]
        [--agents lqr ogy ogy-saturated oracle no-control constant:-1 constant:1]

Configurations: ``gear_env/Plant-test-v0`` as registered (ω0 ~ U(1.19, 1.23), variance
0.00522, max detuning 5 %, the held-out plant ranges), and the same with max detuning
1 % and variance 5.22e-5 (issue 20's small-authority regime). Each agent is scored by
``agents.evaluate.evaluate`` (the closed-loop judge) over ``--episodes`` episodes from the
split's eval seed, so every agent sees the same episodes. The results file is written
atomically after every cell and a rerun skips the cells it already holds (resume after a
kill).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

CONFIGS = {
    "Plant-test-v0": {},
    "Plant-test-v0, max_detuning 0.01, variance 5.22e-5": {"max_detuning": 0.01,
                                                           "variance": 5.22e-5},
}
ENV_ID = "gear_env/Plant-test-v0"
AGENTS = ("lqr", "ogy", "ogy-saturated", "oracle", "no-control", "constant:-1", "constant:1")


def _write(path: str, data: dict) -> None:
    tmp = f"{path}.tmp"
    with open(tmp, "w") as fh:
        json.dump(data, fh, indent=1)
    os.replace(tmp, path)


def main(argv=None) -> int:
    """Entry point."""
    p = argparse.ArgumentParser(prog="python benchmarks/ceilings_plant.py",
                                description=__doc__.split("\n")[0])
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--agents", nargs="+", default=list(AGENTS))
    p.add_argument("--out", default="docs/results/ceilings_plant.json")
    args = p.parse_args(argv)

    import gear_env  # noqa: F401  (registers the ids)
    from agents.evaluate import evaluate
    from gear_env import suite

    seed = suite.get(ENV_ID).eval_seed
    data = {"env_id": ENV_ID, "seed": seed, "episodes": args.episodes, "cells": {}}
    if os.path.exists(args.out):
        with open(args.out) as fh:
            old = json.load(fh)
        if old.get("episodes") == args.episodes and old.get("seed") == seed:
            data = old
    for label, kw in CONFIGS.items():
        for agent in args.agents:
            key = f"{label} | {agent}"
            if key in data["cells"]:
                continue
            t0 = time.perf_counter()
            res = evaluate(agent, env_id=ENV_ID, env_kwargs=kw, episodes=args.episodes,
                           seed=seed)
            cell = {"config": label, "env_kwargs": kw, "agent": agent,
                    "regular_fraction": res.regular_fraction,
                    "mean_lyapunov": res.mean_lyapunov, "mean_effort": res.mean_effort,
                    "describe": dict(res.agent), "seconds": time.perf_counter() - t0}
            data["cells"][key] = cell
            _write(args.out, data)
            print(f"{label:<52} {agent:<14} regular {res.regular_fraction:.2f}  "
                  f"effort {res.mean_effort:.3f}  ({cell['seconds']:.0f} s)", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
