"""What the return residual says about a hold: the classical controllers on reward="return".

    python benchmarks/residual_gauge.py [--episodes 10]
        [--out docs/results/residual_gauge.json] [--table]

``sac-obs-economy`` raises its effort weight while its own return residual R (the
observation-only ``reward="return"`` without its effort term) stays within ``slack`` of
the best it has reached, and lowers it beyond (``agents.learning.effort.EffortAdapt``).
So the slack sets how far from its tightest hold the agent may go to save effort. This
script measures what R a hold costs: on each train split the agent learns from and each
test split it is scored on, the mean R per step over ``--episodes`` episodes (the
split's eval seed on test splits, seed 0 on train splits) of ``no-control`` (the
chaotic motion), of ``lqr`` (the least-effort classical controller that holds Fixed and
Windows-extrap) and of ``ogy-delay`` (the least-effort one on Damping), beside their
regular fraction and effort. The env runs with ``reward="return"`` and effort weight 0,
so an episode's return is minus the sum of its residuals. The results file is written
atomically after every cell and a rerun skips the cells it already holds.
"""

from __future__ import annotations

import sys

from _results import parse_results_args, read_results, results_parser, resumed, score_cell

SPLITS = ("gear_env/Fixed-train-small-v1", "gear_env/Fixed-test-small-v1",
          "gear_env/Windows-train-small-v1", "gear_env/Windows-extrap-small-v1",
          "gear_env/Damping-train-small-v1", "gear_env/Damping-test-small-v1")
AGENTS = ("no-control", "lqr", "ogy-delay")
ENV_KWARGS = {"reward": "return", "effort_weight": 0.0}


def _residual(res) -> dict:
    """Mean R per step, over all episodes and over the regular ones (None if none is)."""
    per = [-e.ret / e.length for e in res.per_episode]
    held = [r for r, e in zip(per, res.per_episode, strict=True) if e.regular]
    return {"mean_residual": sum(per) / len(per),
            "mean_residual_regular": sum(held) / len(held) if held else None}


def gauge_table(data: dict) -> str:
    """Per split: each agent's regular fraction, mean R (regular episodes) and effort."""
    lines = ["| split | agent | regular | mean R per step (regular episodes) | mean effort | "
             "R / no-control's R |", "|---|---|---|---|---|---|"]
    for split in SPLITS:
        chaos = data["cells"].get(f"{split} | no-control")
        for agent in AGENTS:
            c = data["cells"].get(f"{split} | {agent}")
            if c is None:
                continue
            held = c["mean_residual_regular"]
            ratio = "–" if chaos is None else f"{c['mean_residual'] / chaos['mean_residual']:.2f}"
            lines.append(f"| {split.split('/')[1]} | {agent} | {c['regular_fraction']:.2f} | "
                         f"{c['mean_residual']:.4f} ({'–' if held is None else f'{held:.4f}'}) | "
                         f"{c['mean_effort']:.3f} | {ratio} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    """Entry point."""
    p = results_parser("residual_gauge.py", __doc__, "docs/results/residual_gauge.json")
    args = parse_results_args(p, argv)
    if args.table:
        data = read_results(p, args.out)
        print(f"The return residual R of reward=\"return\" per step, {data['episodes']} episodes "
              f"per cell (python benchmarks/residual_gauge.py):\n")
        print(gauge_table(data))
        return 0

    from gear_env import suite

    data = resumed(args.out, {"episodes": args.episodes, "env_kwargs": ENV_KWARGS, "cells": {}},
                   "episodes")
    for split in SPLITS:
        seed = 0 if "-train-" in split else suite.get(split).eval_seed
        for agent in AGENTS:
            if f"{split} | {agent}" in data["cells"]:
                continue
            if agent == "lqr" and "Damping" in split:
                continue  # lqr detunes the frequency; Damping's holder is ogy-delay
            score_cell(data, args.out, split, split, ENV_KWARGS, agent, agent, width=36,
                       extra=_residual, seed=seed)
    return 0


if __name__ == "__main__":
    sys.exit(main())
