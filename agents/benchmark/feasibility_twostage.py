"""The feasibility map of a small-authority two-stage task (issue 26, item 6), with suite v1's rules.

    python -m agents.feasibility_twostage [--cell KEY ...] [--episodes 20]
        [--out docs/results/feasibility_twostage.json] [--report]

The task is ``TwoStage-Fixed``: ``gear_env/TwoStage-v0`` at its chaotic default ω0 = 1.2
with input-speed detuning (``control="frequency"``). A cell is authority
(``max_detuning``) × noise variance. Every controller is scored closed loop as
``agents.feasibility`` scores the single pair's cells: ``--episodes`` episodes from
seed ``gear_env.suite.TEST_SEED``, each regular when its closed-loop finite-time
exponent is < 0, measured by the judge's ``agents.judge.ClosedLoopTwin`` (a twin env at
separation 1e-5 along (1, ..., 1)/√30, driven by the same controller on its own
observations, Benettin renormalisation of state, window and action) with the
two-stage env's re-observation (`TrainClosedLoopTwin`).

Controllers: observation-only ``no-control``, ``random`` and the constants of
``agents.feasibility.CONSTANT_GRID`` (their best is the "best constant" baseline: the
best fixed action on the test seeds themselves, an upper bound of any tuned constant);
privileged ``train-lqr`` (``agents.controllers.train_lqr``: model + true 30-state).
Feasible, as in v1: no-control, random and every constant ≤ ``MAX_OPEN`` (0.3) regular
and the ceiling ≥ ``MIN_CEILING`` (0.8); the same pruning (ceiling first, then the
observation-only controllers until one exceeds 0.3). Results are stored per controller,
atomically, with resume (``agents.feasibility.store``).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import gear_env  # noqa: F401  (registers the id)
from agents.benchmark.feasibility import (
    CONSTANT_GRID,
    MAX_OPEN,
    MIN_CEILING,
    TEST_SEED,
    constant_column,
    store,
)
from agents.controllers.base import EnvInfo
from agents.controllers.observation import ConstantController, NoControl, RandomController
from agents.controllers.train_lqr import TrainLQR
from agents.evaluation.judge import ClosedLoopTwin, _predict_pair, _reset_agent
from gear_env import _validate as v
from gear_env.envs.twostage_state import reobserve_two_stage
from gear_env.parallel import atomic_write_bytes

ENV_ID = "gear_env/TwoStage-v0"
MODEL = "two-stage"
EPISODES = 20
OUT = Path("docs/results/feasibility_twostage.json")
#: The task's env keywords without authority and noise.
TASKS: dict[str, dict[str, Any]] = {"TwoStage-Fixed": {"omega0": 1.2, "control": "frequency"}}
CEILINGS = ("train-lqr",)
AUTHORITIES = (0.005, 0.01, 0.02)
# The noise levels: v1's 5.22e-5, a fifth of it and none (the train's slow modes and a
# noise of sd 0.0072 per stage-1 period against a 1 % band make noise the hard part).
VARIANCES = (0.0, 1e-5, 5.22e-5)


def cell_key(task: str, authority: float, variance: float) -> str:
    """``two-stage|task|authority|variance`` (``agents.feasibility.cell_key``'s layout)."""
    return f"{MODEL}|{task}|{authority:g}|{variance:g}"


def parse_key(key: str) -> tuple[str, float, float]:
    """``(task, authority, variance)`` of a cell key."""
    model, task, a, var = key.split("|")
    if model != MODEL or task not in TASKS:
        raise ValueError(f"`--cell` must be {MODEL}|<task in {tuple(TASKS)}>|authority|variance, "
                         f"got {key!r}.")
    return task, float(a), float(var)


def env_kwargs(task: str, authority: float, variance: float) -> dict[str, Any]:
    """The env keywords of a cell."""
    return {**TASKS[task], "max_detuning": float(authority), "variance": float(variance)}


class TrainClosedLoopTwin(ClosedLoopTwin):
    """The judge's closed-loop twin with the two-stage env's re-observation."""

    def _reobserve(self, s) -> None:

        reobserve_two_stage(self.cfg, s)


def run_episode(agent, env, seed: int) -> dict[str, float]:
    """One seeded episode: closed-loop exponent (NaN if diverged), mean D and effort."""
    u = env.unwrapped
    obs, info = env.reset(seed=seed)
    _reset_agent(agent, seed, info)
    twin = TrainClosedLoopTwin(env, agent)
    disps, efforts, diverged = [], [], False
    while True:
        action, twin_action = _predict_pair(agent, twin.agent, obs, twin.obs, True)
        obs, _, terminated, truncated, info = env.step(action)
        main_state = u.get_state()
        if twin.ok and not terminated:
            tau = float(np.sum(2.0 * np.pi / np.asarray(info["mesh_frequencies"])))
            twin.step(twin_action, main_state, tau)
        disps.append(float(info["dispersion"]))
        efforts.append(float(info["effort"]))
        if terminated or truncated:
            diverged = bool(info["diverged"])
            break
    lam = math.nan if diverged else twin.exponent
    return {"closed_loop_lyapunov": lam, "dispersion": float(np.mean(disps)),
            "effort": float(np.mean(efforts)), "diverged": diverged}


def make_agent(name: str, env):
    """``no-control``, ``random``, ``constant:A`` (observation-only) or ``train-lqr``."""
    info = EnvInfo.from_env(env)
    if name == "no-control":
        return NoControl(info)
    if name == "random":
        return RandomController(info)
    if name == "train-lqr":
        return TrainLQR(info, env=env)
    if name.startswith("constant:"):
        return ConstantController(info, action=float(name.split(":", 1)[1]))
    raise ValueError(f"`agent` must be no-control, random, constant:A or train-lqr, got {name!r}.")


def measure(key: str, name: str, episodes: int) -> dict[str, Any]:
    """One controller on one cell: regular fraction, mean closed-loop λ, effort, D."""
    t0 = time.time()
    env = gym.make(ENV_ID, **env_kwargs(*parse_key(key)))
    agent = make_agent(name, env)
    eps = [run_episode(agent, env, TEST_SEED + i) for i in range(episodes)]
    env.close()
    lam = np.array([e["closed_loop_lyapunov"] for e in eps])
    out = {"regular_fraction": float(np.mean(lam < 0.0)),  # NaN (diverged) is not regular
           "mean_lyapunov": float(np.nanmean(lam)) if np.isfinite(lam).any() else None,
           "mean_effort": float(np.mean([e["effort"] for e in eps])),
           "mean_dispersion": float(np.mean([e["dispersion"] for e in eps])),
           "diverged": int(sum(e["diverged"] for e in eps)), "episodes": episodes,
           "seconds": round(time.time() - t0, 1)}
    if hasattr(agent, "describe") and name == "train-lqr":
        out["design"] = agent.describe()
    return out


def _open_names() -> tuple[str, ...]:
    return ("no-control", "random", *(f"constant:{a:g}" for a in CONSTANT_GRID))


def verdict(cell: dict[str, Any]) -> tuple[str, float | None, float | None]:
    """``(status, best observation-only, best ceiling)``, ``agents.feasibility.verdict``'s rule."""
    def val(n):
        x = cell.get(n)
        return x["regular_fraction"] if isinstance(x, dict) else None

    cvals = [val(n) for n in CEILINGS if val(n) is not None]
    ovals = [val(n) for n in _open_names() if val(n) is not None]
    best_c = max(cvals) if cvals else None
    best_o = max(ovals) if ovals else None
    if best_o is not None and best_o > MAX_OPEN:
        return "open-wins", best_o, best_c
    if best_c is not None and len(cvals) == len(CEILINGS) and best_c < MIN_CEILING:
        return "no-ceiling", best_o, best_c
    if best_c is not None and best_c >= MIN_CEILING and len(ovals) == len(_open_names()):
        return "feasible", best_o, best_c
    return "incomplete", best_o, best_c


def _load(path: Path) -> dict[str, Any]:
    if path.is_file():
        return json.loads(path.read_text())
    return {"cells": {}}


def run_cell(path: Path, key: str, episodes: int, prune: bool = True) -> None:
    """Measure one cell with v1's pruning rule (resumable); ``prune=False`` measures all.

    Without pruning, an entry stored as "pruned" is measured and replaced.
    """
    order = ["no-control", *CEILINGS, *[n for n in _open_names() if n != "no-control"]]
    for name in order:
        cell = _load(path)["cells"].get(key, {})
        if name in cell and (prune or cell[name] != "pruned"):
            continue
        status = verdict(cell)[0]
        decided = status == "open-wins" or (all(n in cell for n in CEILINGS)
                                            and status == "no-ceiling")
        if prune and decided:
            store(path, key, name, "pruned")
            continue
        result = measure(key, name, episodes)
        store(path, key, name, result)
        print(f"{key} {name}: {result['regular_fraction']:.2f} ({result['seconds']} s)", flush=True)


def _fmt(x) -> str:
    if x is None:
        return "–"
    return "pruned" if x == "pruned" else f"{x['regular_fraction']:.2f}"


def table(data: dict[str, Any]) -> str:
    """The markdown table of every stored cell."""
    rows = ["| task | authority | variance | no-control | random | best constant (a) | "
            "train-lqr | verdict |", "|---|---|---|---|---|---|---|---|"]
    for key in sorted(data["cells"], key=parse_key):
        cell = data["cells"][key]
        task, a, var = parse_key(key)
        const = constant_column(cell)
        rows.append(f"| {task} | {a:g} | {var:g} | {_fmt(cell.get('no-control'))} | "
                    f"{_fmt(cell.get('random'))} | {const} | {_fmt(cell.get('train-lqr'))} | "
                    f"{verdict(cell)[0]} |")
    return "\n".join(rows) + "\n"


def report(path: Path) -> None:
    """Write the markdown table beside the JSON."""
    data = _load(path)
    text = ("# Feasibility map of the two-stage task (suite v1's rules)\n\nWritten by "
            f"`python -m agents.feasibility_twostage --report` from `{path.name}`: closed-loop "
            f"regular fraction over the episodes from seed {TEST_SEED} on `{ENV_ID}` "
            "(ω0 = 1.2, input-speed detuning); feasible = no-control, random and every "
            f"constant ≤ {MAX_OPEN} and the privileged `train-lqr` ≥ {MIN_CEILING}. 'pruned': "
            "not measured, the verdict was already decided (agents/feasibility.py's rule).\n\n"
            + table(data))
    atomic_write_bytes(path.with_suffix(".md"), text.encode())


def plan_cells() -> list[str]:
    """Every cell, v1's setting (1 %, variance 5.22e-5) first."""
    first = cell_key("TwoStage-Fixed", 0.01, 5.22e-5)
    rest = [cell_key("TwoStage-Fixed", a, var) for a in (0.01, 0.005, 0.02) for var in VARIANCES]
    return [first, *[k for k in rest if k != first]]


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    p = argparse.ArgumentParser(prog="python -m agents.feasibility_twostage",
                                description="Measure the two-stage task's feasibility map "
                                            "(suite v1's rules). Resumable.")
    p.add_argument("--cell", nargs="*", default=None, metavar="KEY",
                   help=f"cells {MODEL}|TwoStage-Fixed|authority|variance (default: all)")
    p.add_argument("--episodes", type=int, default=EPISODES)
    p.add_argument("--out", default=str(OUT))
    p.add_argument("--report", action="store_true", help="only rebuild the markdown table")
    p.add_argument("--no-prune", action="store_true",
                   help="measure every controller of the cells, also where the verdict is decided")
    args = p.parse_args(argv)
    path = Path(args.out)
    try:
        episodes = v.integer_at_least("--episodes", args.episodes, 1)
        keys = args.cell if args.cell else plan_cells()
        for k in keys:
            try:
                _, a, var = parse_key(k)
            except ValueError as exc:
                if "must be" in str(exc):
                    raise
                raise ValueError(f"`--cell` must be model|task|authority|variance, got {k!r}.") from None
            if not (math.isfinite(a) and a > 0 and math.isfinite(var) and var >= 0):
                raise ValueError(f"`--cell` needs authority > 0 and variance >= 0, got {k!r}.")
    except ValueError as exc:
        print(f"agents.feasibility_twostage: error: {exc}", file=sys.stderr)
        return 2
    if not args.report:
        if not path.is_file():  # the header; agents.feasibility.store then adds the cells
            head = {"env": ENV_ID, "tasks": TASKS, "episodes": episodes, "seed": TEST_SEED,
                    "max_open": MAX_OPEN, "min_ceiling": MIN_CEILING, "cells": {}}
            path.parent.mkdir(parents=True, exist_ok=True)
            atomic_write_bytes(path, (json.dumps(head, indent=1) + "\n").encode())
        for k in keys:
            run_cell(path, k, episodes, prune=not args.no_prune)
    report(path)
    print(f"wrote {path}, {path.with_suffix('.md')}")
    return 0


if __name__ == "__main__":
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")
    sys.exit(main())
