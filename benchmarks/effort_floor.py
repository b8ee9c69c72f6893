"""What holding the orbit costs: the held phase's effort against the floor of the physics.

    python benchmarks/effort_floor.py [--runs runs/benchmark] [--agent sac-obs-economy]
        [--episodes 10] [--out docs/results/effort_floor.json] [--table]

Issue 27's economy criterion asks a learned agent to hold the v1 orbits with no more mean
effort than the least-effort classical controller that also holds (``lqr`` on Fixed-test
and Windows-extrap). This script asks how close either is to what the physics asks. On
each of those test splits, episode by episode (the split's eval seed, ``--episodes``):

- **the floor** at the episode's ω0: ``agents.controllers.lqr_ekf.lqg_floor`` with the true
  state, the least mean a² with which any controller, privileged or not, holds the
  linearised orbit against the mesh-frequency noise in the stationary regime (the
  minimum-energy gains), for the usable orbit of ``lqr``'s design (its lowest period);
- **the held phase**: the mean a² over the last ``HELD`` steps of each regular episode
  (clipped to the band, as the env's effort is), for ``lqr`` and for every trained run
  of ``--agent`` under ``RUNS/<split>/<agent>/seed*`` (``agents.benchmark``'s layout);
- the whole episode's mean effort, the criterion's figure.

Each run is scored by the closed-loop judge (``agents.evaluation.scores.evaluate``), so
"regular" is the benchmark's. The results file is written atomically after every run and
a rerun skips the runs it already holds (resume after a kill).
"""

from __future__ import annotations

import sys
from pathlib import Path

from _results import parse_results_args, read_results, results_parser, resumed, write_atomic

SPLITS = ("gear_env/Fixed-test-small-v1", "gear_env/Windows-extrap-small-v1")
#: Steps at the end of a regular episode taken as its held phase (of 256).
HELD = 128


def _floors(env, omegas, cache):
    """The true-state floor (mean a², lowest usable period) at each ω0."""
    from agents.controllers import ogy_design
    from agents.controllers.base import EnvInfo
    from agents.controllers.lqr_ekf import lqg_floor
    from agents.controllers.privileged import _lqr_gains

    info = EnvInfo.from_env(env)
    out = []
    for w in omegas:
        key = round(float(w), 6)
        if key not in cache:
            try:
                d = ogy_design(info, key)
            except ValueError:
                cache[key] = None
            else:
                f = lqg_floor(d.orbit, d.b_action, _lqr_gains(d.orbit, d.b_action, 1.0),
                              process_variance=info.fixed_variance(), sensor_noise=0.0,
                              observe=None)
                cache[key] = {"period": int(d.orbit.period), "effort": f.rms_action ** 2}
        out.append(cache[key])
    return out


def score_run(env_id: str, name: str, agent, episodes: int, seed: int, cache: dict) -> dict:
    """One run's episodes: regular, effort, held-phase effort and the floor at its ω0."""
    import numpy as np

    from agents.envs import make_env
    from agents.evaluate import parse_agent
    from agents.evaluation.scores import evaluate

    env = make_env(env_id, {})
    built = parse_agent(agent, env) if isinstance(agent, str) else agent
    res = evaluate(built, env=env, episodes=episodes, seed=seed, progress=False)
    floors = _floors(env, [e.omega0[0] for e in res.per_episode], cache)
    rows = []
    for e, f in zip(res.per_episode, floors, strict=True):
        a = np.clip(np.asarray(e.actions, dtype=np.float64), -1.0, 1.0)
        regular = e.regular
        rows.append({"seed": e.seed, "omega0": float(e.omega0[0]), "regular": regular,
                     "effort": float(e.effort),
                     "held_effort": float(np.mean(a[-HELD:] ** 2)) if regular else None,
                     "floor": None if f is None else f["effort"],
                     "floor_period": None if f is None else f["period"]})
    return {"env_id": env_id, "agent": name, "regular_fraction": res.regular_fraction,
            "mean_effort": res.mean_effort, "episodes": rows}


def summary(cell: dict) -> dict:
    """Means over a run's regular episodes: held effort, floor, and their ratio."""
    held = [r for r in cell["episodes"] if r["regular"] and r["floor"] is not None]
    if not held:
        return {"held": None, "floor": None, "ratio": None}
    h = sum(r["held_effort"] for r in held) / len(held)
    f = sum(r["floor"] for r in held) / len(held)
    return {"held": h, "floor": f, "ratio": h / f}


def table(data: dict) -> str:
    """One row per split and agent (runs pooled): the criterion's and the held phase's figures."""
    lines = ["| test split | agent | runs | regular | mean effort (episode) | held-phase effort "
             "(regular episodes) | floor at their ω0 | held / floor |",
             "|---|---|---|---|---|---|---|---|"]
    groups: dict[tuple, list] = {}
    for c in data["cells"].values():
        groups.setdefault((c["env_id"], c["agent"].split("/")[0]), []).append(c)
    for (env_id, agent), cells in groups.items():
        reg = sum(c["regular_fraction"] for c in cells) / len(cells)
        eff = sum(c["mean_effort"] for c in cells) / len(cells)
        s = summary({"episodes": [r for c in cells for r in c["episodes"]]})  # runs pooled
        tail = "– | – | –" if s["held"] is None else f"{s['held']:.3f} | {s['floor']:.3f} | {s['ratio']:.2f}x"
        lines.append(f"| {env_id.split('/')[-1]} | {agent} | {len(cells)} | {reg:.2f} | {eff:.3f} | "
                     f"{tail} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    """Entry point."""
    p = results_parser("effort_floor.py", __doc__, "docs/results/effort_floor.json")
    p.add_argument("--runs", default="runs/benchmark",
                   help="agents.benchmark's --runs: RUNS/<split>/<agent>/seed*/ (default runs/benchmark)")
    p.add_argument("--agent", default="sac-obs-economy", help="the learned agent's runs to score")
    args = parse_results_args(p, argv)
    if args.table:
        data = read_results(p, args.out)
        print(f"Held-phase effort (mean a² of the last {data['held']} steps of each regular "
              f"episode) against the true-state floor, {data['episodes']} episodes per run "
              f"(python benchmarks/effort_floor.py):\n")
        print(table(data))
        return 0
    runs = {env_id: sorted(Path(args.runs, env_id.split("/")[-1], args.agent).glob("seed*"))
            for env_id in SPLITS}
    if not any(runs.values()):
        p.error(f"--runs {args.runs!r} holds no run of {args.agent!r}: expected "
                f"{args.runs}/<split>/{args.agent}/seed*/ (agents.benchmark --runs)")

    data = resumed(args.out, {"held": HELD, "episodes": args.episodes, "cells": {}},
                   "episodes", "held")
    cache: dict = {}
    try:
        _score_all(data, args, runs, cache)
    except ValueError as exc:  # a run that cannot be loaded or scored: one sentence
        print(f"effort_floor.py: error: {exc}", file=sys.stderr)
        return 2
    return 0


def _score_all(data: dict, args, runs: dict, cache: dict) -> None:
    from gear_env import suite

    for env_id in SPLITS:
        seed = suite.get(env_id).eval_seed
        jobs = [("lqr", "lqr")] + [(f"{args.agent}/{d.name}", f"sb3:{d}") for d in runs[env_id]]
        for name, agent in jobs:
            key = f"{env_id} | {name}"
            if key in data["cells"]:
                continue
            data["cells"][key] = cell = score_run(env_id, name, agent, args.episodes, seed, cache)
            write_atomic(args.out, data)
            s = summary(cell)
            held = "–" if s["held"] is None else f"{s['held']:.3f} (floor {s['floor']:.3f})"
            print(f"{env_id.split('/')[-1]:<26} {name:<26} regular {cell['regular_fraction']:.2f}  "
                  f"effort {cell['mean_effort']:.3f}  held {held}", flush=True)


if __name__ == "__main__":
    sys.exit(main())
