"""What a closed-loop judged episode costs, against the plain episode it judges.

    python benchmarks/bench_judge.py [--env gear_env/Fixed-test-small-v1] [--repeats 5]

Every score in the benchmark is an episode run by ``agents.evaluation.judge.run_episode``:
the env's 256 steps, a twin stepped beside them for the closed-loop exponent (renormalised
in place through ``peek_state``, with no copy of either state per step) and the replays of
the engineering KPIs.
One run prints, interleaved over ``--repeats`` and best of them (the machine is shared):

- ``plain episode``: the env's 256 steps under the neutral action, nothing else;
- ``judged episode``: ``run_episode`` of ``no-control`` on the same seed, and its ratio to
  the plain one;
- ``EnvState.copy``: one copy of the single env's state (a ``get_state``), against a judged
  step: the judge made three per step before ``peek_state``;
- ``deepcopy(rng lists)``: the copy of its generators as ``EnvState.copy`` made it before
  ``gear_env.envs.state.copy_generator`` (``copy.deepcopy`` of the two lists), against
  ``copy_generator`` on the same lists.

Compilation is excluded: one untimed judged episode runs first (numba's cached kernels
load there).
"""

from __future__ import annotations

import argparse
import copy
import time

import gymnasium as gym
import numpy as np
from _timing import best_of

import gear_env  # noqa: F401  (registers the ids)
from agents.controllers import EnvInfo, make_controller
from agents.evaluation.judge import run_episode
from gear_env.envs.state import copy_generator

SEED = 7


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--env", default="gear_env/Fixed-test-small-v1", help="a gear_env id")
    parser.add_argument("--repeats", type=int, default=5, help="timed repeats (best of)")
    args = parser.parse_args()
    if args.repeats < 1:
        parser.error(f"argument --repeats: must be >= 1, got {args.repeats}.")

    env = gym.make(args.env)
    agent = make_controller("no-control", EnvInfo.from_env(env))
    neutral = env.unwrapped.config.neutral_action().astype(np.float32)
    run_episode(agent, env, seed=SEED)  # untimed: loads the compiled kernels

    def plain() -> None:
        env.reset(seed=SEED)
        for _ in range(256):
            env.step(neutral)

    judged = {}
    times = {"plain": [], "judged": []}
    for _ in range(args.repeats):
        times["plain"].append(best_of(plain, 1))
        t = time.perf_counter()
        judged["ep"] = run_episode(agent, env, seed=SEED)
        times["judged"].append(time.perf_counter() - t)
    t_plain, t_judged = min(times["plain"]), min(times["judged"])

    env.reset(seed=SEED)
    state = env.unwrapped.get_state()
    n = 2000
    t_copy = best_of(lambda: [state.copy() for _ in range(n)], args.repeats) / n
    lists = (state.rng, state.srng)
    t_deep = best_of(lambda: [copy.deepcopy(lists) for _ in range(n)], args.repeats) / n
    t_gen = best_of(lambda: [[[copy_generator(g) for g in li] for li in lists]
                             for _ in range(n)], args.repeats) / n
    per_step = t_judged / judged["ep"].length

    print(f"env {args.env}, seed {SEED}, best of {args.repeats} (compile excluded)")
    print(f"{'figure':<24}{'time':>14}{'ratio':>10}")
    print(f"{'plain episode':<24}{t_plain * 1e3:>11.1f} ms{1.0:>10.2f}")
    print(f"{'judged episode':<24}{t_judged * 1e3:>11.1f} ms{t_judged / t_plain:>10.2f}  "
          f"(vs plain)")
    print(f"{'EnvState.copy':<24}{t_copy * 1e6:>11.1f} us{t_copy / per_step:>10.2f}  "
          f"(vs a judged step, {per_step * 1e6:.0f} us)")
    print(f"{'deepcopy(rng lists)':<24}{t_deep * 1e6:>11.1f} us{t_deep / t_gen:>10.2f}  "
          f"(vs copy_generator, {t_gen * 1e6:.1f} us)")


if __name__ == "__main__":
    main()
