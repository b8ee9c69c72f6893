"""Learning curves: closed-loop test scores at log-spaced training budgets, with rliable.

    python -m agents.curves --out docs/results/curves [--tasks Fixed] [--algos ppo]
        [--seeds 3] [--budget 1000000] [--episodes 10] [--resume]

Every (task, algorithm, seed) run trains once on the task's train split up to the
budget, saving a checkpoint (model + VecNormalize statistics) the first time the step
count reaches each of the log-spaced budgets :func:`log_budgets` (1e4, 3e4, 1e5, 3e5,
1e6, ... up to the budget, and the budget itself). Each checkpoint is then evaluated
in the closed loop (``agents.evaluate``) on the task's test split, on its held-out
seeds, and scored with ``gear_env.suite.normalized_score`` (0 = no control, 1 = the
best classical controller of ``gear_env/suite_reference.json``), clipped to
``SCORE_CLIP``.

Each run writes ``OUT/runs/<task>__<algo>__<seed>.json`` atomically when its points are
all evaluated; ``--resume`` keeps those files, so a killed run loses at most the run in
progress (its checkpoints are deleted and it trains again from the start). At the end::

    OUT/results.json   every point of every run, and per (algo, budget) the rliable
                       IQM of the normalised score with its 95 % CI, aggregated over
                       tasks and per task
    OUT/curves.png     sample-efficiency curves: IQM against env-steps, 95 % bands

The IQM and its interval are :func:`agents.stats.aggregate` (stratified bootstrap over
runs within tasks) of the (seeds, tasks) score matrix at each budget.
"""

from __future__ import annotations

import json
import math
import os
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from gear_env import _validate as v

#: Scores are clipped to this range, as in ``agents.benchmark`` (``SCORE_CLIP``).
SCORE_CLIP = (-1.0, 2.0)
#: Log-spaced budgets: 1 and 3 per decade.
_MANTISSAS = (1, 3)


def log_budgets(total: int, *, first: int = 10_000) -> tuple[int, ...]:
    """The checkpoint budgets ``first, 3 first, 10 first, ...`` below ``total``, and ``total``.

    Example:
        >>> log_budgets(1_000_000)
        (10000, 30000, 100000, 300000, 1000000)
    """
    total = v.integer_at_least("total", total, 1)
    first = v.integer_at_least("first", first, 1)
    out = []
    decade = first
    while decade < total:
        out.extend(m * decade for m in _MANTISSAS if m * decade < total)
        decade *= 10
    return (*out, total)


def curve_callback(budgets: Sequence[int], path: str | os.PathLike):
    """An SB3 callback saving ``model_<N>_steps.zip`` (+ VecNormalize) when ``N`` is reached.

    ``N`` is the model's step count at the first rollout step at or past each budget
    (a multiple of ``n_envs``), so ``agents.evaluate.SB3Agent`` loads each file with
    its own statistics.
    """
    from stable_baselines3.common.callbacks import BaseCallback

    todo = sorted(int(b) for b in budgets)
    out = Path(path)

    class CurveCheckpoints(BaseCallback):
        """Save a checkpoint at each budget of the learning curve."""

        def _on_step(self) -> bool:
            while todo and self.num_timesteps >= todo[0]:
                todo.pop(0)
                out.mkdir(parents=True, exist_ok=True)
                n = self.num_timesteps
                self.model.save(str(out / f"model_{n}_steps.zip"))
                venv = self.model.get_vec_normalize_env()
                if venv is not None:
                    venv.save(str(out / f"model_vecnormalize_{n}_steps.pkl"))
            return True

    return CurveCheckpoints()


def checkpoints(run_dir: str | os.PathLike) -> list[tuple[int, Path]]:
    """The curve checkpoints of a run, ``[(steps, path)]`` in step order."""
    d = Path(run_dir) / "curve"
    found = []
    for f in d.glob("model_*_steps.zip") if d.is_dir() else ():
        steps = f.name[len("model_"):-len("_steps.zip")]
        if steps.isdigit():
            found.append((int(steps), f))
    return sorted(found)


def _write_json(path: Path, obj: Any) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(obj, indent=1, allow_nan=False) + "\n")
    os.replace(tmp, path)


def _score(env_id: str, regular_fraction: float) -> float:
    from gear_env import suite

    return float(np.clip(suite.normalized_score(env_id, regular_fraction), *SCORE_CLIP))


def run_curve(task: str, algo: str, seed: int, *, budget: int, out: str | os.PathLike,
              runs_dir: str | os.PathLike, episodes: int = 10, first: int = 10_000,
              hyperparams: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Train one run with curve checkpoints, evaluate each on the test split, write its JSON.

    Args:
        task: A suite task (``gear_env.suite.TASKS``); trains on its train split and
            tests on its first test split.
        algo: "ppo", "sac", "td3" or "a2c" (the entry of ``agents/hyperparams``).
        seed: Training seed.
        budget: Env-steps of training (the last point of the curve).
        out: The curves directory (``OUT/runs/<task>__<algo>__<seed>.json``).
        runs_dir: Where the trained models go (``<runs_dir>/<task>__<algo>__<seed>``).
        episodes: Closed-loop evaluation episodes per point, from the test split's seed.
        first: The first checkpoint budget.
        hyperparams: Overrides of the yml entry (``agents.training.train``).

    Returns:
        The run record: ``{"task", "algo", "seed", "test_env_id", "points": [{"steps",
        "regular_fraction", "score", "mean_effort"}], "train_seconds", "eval_seconds"}``.
    """
    import shutil
    import time

    from agents.evaluate import SB3Agent, evaluate
    from agents.training import train
    from gear_env import suite

    splits = suite.splits_of(task)
    train_split = next(s for s in splits if s.split == "train")
    test_split = next(s for s in splits if s.split != "train")
    name = f"{task}__{algo}__{seed}"
    run = Path(runs_dir) / name
    budgets = log_budgets(budget, first=first)
    shutil.rmtree(run / "curve", ignore_errors=True)  # a killed attempt's checkpoints
    t0 = time.perf_counter()
    res = train(algo, env_id=train_split.id, out=run, timesteps=budget, seed=seed,
                hyperparams=hyperparams, progress_bar=False, tensorboard=False,
                extra_callbacks=[curve_callback(budgets, run / "curve")])
    train_seconds = time.perf_counter() - t0
    t1 = time.perf_counter()
    points = []
    for steps, path in checkpoints(run):
        r = evaluate(SB3Agent(path), env_id=test_split.id, episodes=episodes, seed=test_split.eval_seed)
        points.append({"steps": steps, "regular_fraction": r.regular_fraction,
                       "score": _score(test_split.id, r.regular_fraction),
                       "mean_effort": r.mean_effort})
    record = {"task": task, "algo": algo, "seed": seed, "train_env_id": train_split.id,
              "test_env_id": test_split.id, "budget": budget, "budgets": list(budgets),
              "num_timesteps": res.num_timesteps, "episodes": episodes, "points": points,
              "train_seconds": round(train_seconds, 1),
              "eval_seconds": round(time.perf_counter() - t1, 1)}
    runs_out = Path(out) / "runs"
    runs_out.mkdir(parents=True, exist_ok=True)
    _write_json(runs_out / f"{name}.json", record)
    return record


def _nearest(points: Sequence[Mapping[str, Any]], budget: int) -> Mapping[str, Any] | None:
    """The point of a run saved at ``budget`` (the first at or past it)."""
    later = [p for p in points if p["steps"] >= budget]
    return min(later, key=lambda p: p["steps"]) if later else None


def aggregate_curves(records: Sequence[Mapping[str, Any]], *, reps: int = 2000) -> dict[str, Any]:
    """The IQM (95 % CI) of the normalised score per (algo, budget), over tasks and per task.

    Returns:
        ``{algo: {"budgets": [...], "iqm": [...], "iqm_ci": [[lo, hi], ...], "runs": [...],
        "per_task": {task: {"iqm": [...], "iqm_ci": [...]}}}}``; a budget enters only
        where every task has the same number of runs with a point there.
    """
    from agents import stats

    out: dict[str, Any] = {}
    for algo in sorted({r["algo"] for r in records}):
        mine = [r for r in records if r["algo"] == algo]
        tasks = sorted({r["task"] for r in mine})
        budgets = sorted({b for r in mine for b in r["budgets"]})
        entry: dict[str, Any] = {"budgets": [], "iqm": [], "iqm_ci": [], "runs": [],
                                 "per_task": {t: {"budgets": [], "iqm": [], "iqm_ci": []} for t in tasks}}
        for b in budgets:
            cols = []
            for t in tasks:
                col = [p["score"] for r in mine if r["task"] == t
                       for p in [_nearest(r["points"], b)] if p is not None]
                cols.append(col)
            if not cols or any(len(c) != len(cols[0]) for c in cols) or not cols[0]:
                continue
            steps = int(np.median([_nearest(r["points"], b)["steps"] for r in mine
                                   if _nearest(r["points"], b) is not None]))
            mat = np.array(cols, dtype=float).T  # (runs, tasks)
            agg = stats.aggregate({algo: mat}, reps=reps)[algo]
            entry["budgets"].append(steps)
            entry["iqm"].append(agg["iqm"])
            entry["iqm_ci"].append(list(agg["iqm_ci"]))
            entry["runs"].append(int(mat.shape[0]))
            for j, t in enumerate(tasks):
                one = stats.aggregate({algo: mat[:, j:j + 1]}, reps=reps)[algo]
                pt = entry["per_task"][t]
                pt["budgets"].append(steps)
                pt["iqm"].append(one["iqm"])
                pt["iqm_ci"].append(list(one["iqm_ci"]))
        out[algo] = entry
    return out


def plot_curves(curves: Mapping[str, Any], path: str | os.PathLike) -> Path:
    """IQM normalised score against env-steps (log axis), 95 % bands, aggregate and per task."""
    from gear_env.analysis.plotting import pyplot, save_figure

    plt = pyplot()
    tasks = sorted({t for c in curves.values() for t in c["per_task"]})
    panels = [("all tasks", None), *[(t, t) for t in tasks]] if len(tasks) > 1 else [(tasks[0], None)]
    fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 3.4), squeeze=False)
    for ax, (title, task) in zip(axes[0], panels, strict=True):
        for algo, c in curves.items():
            src = c if task is None else c["per_task"][task]
            if not src["budgets"]:
                continue
            x = np.array(src["budgets"], dtype=float)
            ci = np.array(src["iqm_ci"], dtype=float)
            ax.plot(x, src["iqm"], marker="o", label=algo.upper())
            ax.fill_between(x, ci[:, 0], ci[:, 1], alpha=0.25)
        ax.set_xscale("log")
        ax.axhline(1.0, color="k", lw=0.8, ls="--")
        ax.axhline(0.0, color="0.5", lw=0.8, ls=":")
        ax.set_xlabel("env-steps")
        ax.set_title(title)
    axes[0][0].set_ylabel("IQM normalised score (95 % CI)")
    axes[0][0].legend()
    fig.tight_layout()
    return save_figure(fig, Path(path), 90)


def run_curves(tasks: Sequence[str], algos: Sequence[str], seeds: int, *, budget: int,
               out: str | os.PathLike, runs_dir: str | os.PathLike, episodes: int = 10,
               resume: bool = False, reps: int = 2000, first: int = 10_000,
               hyperparams: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Every (task, algo, seed) run of :func:`run_curve`, then ``results.json`` and the figure."""
    out = Path(out)
    (out / "runs").mkdir(parents=True, exist_ok=True)
    records = []
    for task in tasks:
        for algo in algos:
            for seed in range(seeds):
                f = out / "runs" / f"{task}__{algo}__{seed}.json"
                if resume and f.is_file():
                    rec = json.loads(f.read_text())
                    if rec.get("budget") == budget and rec.get("episodes") == episodes:
                        records.append(rec)
                        continue
                records.append(run_curve(task, algo, seed, budget=budget, out=out, runs_dir=runs_dir,
                                         episodes=episodes, first=first, hyperparams=hyperparams))
    curves = aggregate_curves(records, reps=reps)
    results = {"protocol": {"budget": budget, "budgets": list(log_budgets(budget, first=first)),
                            "seeds": seeds, "episodes": episodes, "tasks": list(tasks),
                            "algos": list(algos), "score_clip": list(SCORE_CLIP)},
               "curves": curves, "runs": records}
    _write_json(out / "results.json", results)
    plot_curves(curves, out / "curves.png")
    return results


def main(argv: list[str] | None = None) -> int:
    """``python -m agents.curves``: train, checkpoint, evaluate, aggregate, plot."""
    import argparse

    from agents.envs import ALGOS
    from gear_env import suite

    p = argparse.ArgumentParser(prog="python -m agents.curves", description=__doc__.split("\n")[0])
    p.add_argument("--out", required=True, help="curves directory (results.json, curves.png)")
    p.add_argument("--runs", default="runs/curves", help="trained models (git-ignored)")
    p.add_argument("--tasks", default="Fixed", help=f"comma-separated suite tasks ({', '.join(suite.TASKS)})")
    p.add_argument("--algos", default="ppo", help="comma-separated algorithms")
    p.add_argument("--seeds", type=int, default=3, help="training seeds per (task, algo)")
    p.add_argument("--budget", type=int, default=None,
                   help="env-steps per run (default: the yml's n_timesteps of the first algo)")
    p.add_argument("--first", type=int, default=10_000, help="first checkpoint budget")
    p.add_argument("--episodes", type=int, default=10, help="evaluation episodes per point")
    p.add_argument("--reps", type=int, default=2000, help="bootstrap replicates")
    p.add_argument("--resume", action="store_true", help="keep the finished runs in OUT/runs")
    args = p.parse_args(argv)
    try:
        tasks = [t.strip() for t in args.tasks.split(",") if t.strip()]
        for t in tasks:
            suite.splits_of(t)
        algos = [a.strip() for a in args.algos.split(",") if a.strip()]
        for a in algos:
            v.choice("--algos", a, ALGOS)
        seeds = v.integer_at_least("--seeds", args.seeds, 1)
        episodes = v.integer_at_least("--episodes", args.episodes, 1)
        first = v.integer_at_least("--first", args.first, 1)
        if args.budget is None:
            from agents.training import load_hyperparams

            budget = int(float(load_hyperparams(algos[0])["n_timesteps"]))
        else:
            budget = v.integer_at_least("--budget", args.budget, 1)
    except ValueError as exc:
        print(f"agents.curves: error: {exc}", file=sys.stderr)
        return 2
    res = run_curves(tasks, algos, seeds, budget=budget, out=args.out, runs_dir=args.runs,
                     episodes=episodes, resume=args.resume, reps=args.reps, first=first)
    for algo, c in res["curves"].items():
        for b, iqm, ci in zip(c["budgets"], c["iqm"], c["iqm_ci"], strict=True):
            lo, hi = ci
            print(f"{algo} {b:>9,d} steps: IQM {iqm:.3f} [{lo:.3f}, {hi:.3f}]"
                  if math.isfinite(iqm) else f"{algo} {b} steps: no score")
    return 0


if __name__ == "__main__":
    sys.exit(main())
