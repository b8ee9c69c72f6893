"""The privileged ceilings on the Plant task: closed-loop regular fraction per controller.

    python benchmarks/ceilings_plant.py [--episodes 10] [--out docs/results/ceilings_plant.json]
        [--agents lqr ogy ogy-saturated oracle no-control constant:-1 constant:1]

Configurations: ``gear_env/Plant-test-v0`` as registered (ω0 ~ U(1.19, 1.23), variance
0.00522, max detuning 5 %, the held-out plant ranges), the same with max detuning 1 %
and variance 5.22e-5 (issue 20's small-authority regime), both without noise, and
``Fixed-test-v0`` (ω0 = 1.2, nominal plant) at 1 % and 5.22e-5 for comparison. Each agent is scored by
``agents.evaluate.evaluate`` (the closed-loop judge) over ``--episodes`` episodes from the
split's eval seed, so every agent sees the same episodes. The results file is written
atomically after every cell and a rerun skips the cells it already holds (resume after a
kill).
"""

from __future__ import annotations

import sys

from _results import parse_results_args, read_results, results_parser, resumed, score_cell, table

PLANT = "gear_env/Plant-test-v0"
# label: (env id, env keywords)
CONFIGS = {
    "Plant-test-v0": (PLANT, {}),
    "Plant-test-v0, max_detuning 0.01, variance 5.22e-5": (PLANT, {"max_detuning": 0.01,
                                                                   "variance": 5.22e-5}),
    "Plant-test-v0, variance 0": (PLANT, {"variance": 0.0}),
    "Plant-test-v0, max_detuning 0.01, variance 0": (PLANT, {"max_detuning": 0.01,
                                                             "variance": 0.0}),
    "Fixed-test-v0, max_detuning 0.01, variance 5.22e-5": (
        "gear_env/Fixed-test-v0", {"max_detuning": 0.01, "variance": 5.22e-5}),
}
ENV_ID = PLANT
# "oracle:radius=R": the oracle with neighbourhood radius R (benchmark-only spelling).
AGENTS = ("lqr", "ogy", "ogy-saturated", "oracle", "oracle:radius=0.05", "oracle:radius=0.2",
          "no-control", "constant:-1", "constant:1")


def _agent(spec: str, env):
    """An ``agents.evaluate`` agent spec, or ``oracle:radius=R``."""
    if spec.startswith("oracle:radius="):
        from agents.controllers import EnvInfo
        from agents.controllers.ceilings import PlantOracle

        return PlantOracle(EnvInfo.from_env(env), env=env,
                           radius=float(spec.split("=", 1)[1]))
    return spec


def main(argv=None) -> int:
    """Entry point."""
    p = results_parser("ceilings_plant.py", __doc__, "docs/results/ceilings_plant.json")
    p.add_argument("--agents", nargs="+", default=list(AGENTS))
    p.add_argument("--configs", nargs="+", default=list(CONFIGS), help="labels of CONFIGS")
    args = parse_results_args(p, argv)
    if args.table:
        data = read_results(p, args.out)
        print(f"Closed-loop regular fraction (mean effort), {data['episodes']} episodes from "
              f"seed {data['seed']} (python benchmarks/ceilings_plant.py):\n")
        print(table(data))
        return 0

    import gear_env  # noqa: F401  (registers the ids)
    from gear_env import suite

    seed = suite.get(ENV_ID).eval_seed  # TEST_SEED, the eval seed of every test split
    data = resumed(args.out, {"env_id": ENV_ID, "seed": seed, "episodes": args.episodes,
                              "cells": {}}, "episodes", "seed")
    for label in args.configs:
        env_id, kw = CONFIGS[label]
        for agent in args.agents:
            key = f"{label} | {agent}"
            if key in data["cells"]:
                continue
            score_cell(data, args.out, label, env_id, kw, agent,
                       lambda env, spec=agent: _agent(spec, env), width=52)
    return 0


if __name__ == "__main__":
    sys.exit(main())
