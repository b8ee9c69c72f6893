"""Learning curves: checkpoints at log-spaced training budgets, scored and aggregated with rliable.

The benchmark (``python -m agents.benchmark``) makes the curves: every learned job trains
once up to its budget, saving a checkpoint (model + VecNormalize statistics) through
:func:`curve_callback` the first time the step count reaches each budget of
:func:`log_budgets` (1e4, 3e4, 1e5, 3e5, ... below the budget); each checkpoint
(:func:`checkpoints`) and the final model are evaluated in the closed loop on the task's
held-out test seeds (``agents.benchmark.jobs.run_job``). The report scores every point like a
final model and calls :func:`aggregate_curves` (the IQM of the normalised score per
budget, 95 % stratified-bootstrap CI, over runs × tasks and per task) and
:func:`plot_curves` (``curves.png``: IQM against env-steps with 95 % bands).
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from agents.benchmark import stats
from gear_env import _validate as v
from gear_env.analysis.plotting import pyplot, save_figure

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
    # optional (the `train` extra): SB3 loads only when training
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
