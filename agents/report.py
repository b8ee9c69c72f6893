"""The benchmark's report: scores, rliable aggregates, RESULTS.md and the figures.

From the job records of :mod:`agents.jobs`: the normalised scores per task
(:func:`score_runs`), ``results.json`` (:func:`aggregate_results`, reproducible bit for
bit), the figures (:func:`write_figures`) and ``RESULTS.md`` (:func:`write_results_md`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from agents.envs import ALGOS

if TYPE_CHECKING:
    pass
from agents.jobs import Task, default_budget

# ----------------------------------------------------------------------------- scoring


def score_runs(tasks: Sequence[Task], records: Sequence[Mapping[str, Any]], metric_keys=None
               ) -> tuple[dict[str, np.ndarray], dict[str, dict[str, Any]]]:
    """Normalised scores ``{agent: (runs, tasks)}`` and per-task references and means.

    Agents present on every task enter the score arrays; the others (e.g. max-damping,
    which needs the damping action) appear in the per-task table only.
    """
    by = {}
    for rec in records:
        by.setdefault(rec["task"], {}).setdefault(rec["agent"], {})[rec["run"]] = rec["metrics"]
    per_task: dict[str, dict[str, Any]] = {}
    scores: dict[str, dict[str, list[float]]] = {}
    for t in tasks:
        runs = by.get(t.name, {})
        refs = {c: _mean_metrics([runs[c][r] for r in sorted(runs[c])]) for c in t.controllers
                if c in runs}
        entry = {"references": refs, "agents": {}}
        for agent, rr in runs.items():
            s = [t.normalize(rr[r], refs) for r in sorted(rr)]
            entry["agents"][agent] = {"scores": s, **_mean_metrics([rr[r] for r in sorted(rr)])}
            scores.setdefault(agent, {})[t.name] = s
        per_task[t.name] = entry
    names = [t.name for t in tasks]
    arrays = {a: np.array([per[n] for n in names]).T for a, per in scores.items()
              if all(n in per for n in names)}
    return arrays, per_task


def _mean_metrics(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Mean over runs of every numeric metric (None where a run has None)."""
    out = {}
    for k, x in rows[0].items():
        if isinstance(x, bool) or not isinstance(x, (int, float)):
            continue
        vals = [r.get(k) for r in rows]
        if any(val is None for val in vals):
            out[k] = None
        else:
            out[k] = float(np.mean(vals))
    return out


def aggregate_results(tasks: Sequence[Task], records: Sequence[Mapping[str, Any]], *, seeds: int,
                      budgets: Mapping[str, int], reps: int = 2000) -> dict[str, Any]:
    """results.json from the job records (no wall times: reproducible bit for bit)."""
    from agents import stats

    scores, per_task = score_runs(tasks, records)
    agg = stats.aggregate(scores, reps=reps) if scores else {}
    taus = np.round(np.linspace(-0.5, 1.5, 41), 3)
    profiles = stats.performance_profiles(scores, taus, reps=reps) if scores else {}
    learned = [a for a in scores if a in ALGOS]
    pairs = [(x, y) for i, x in enumerate(learned) for y in learned[i + 1:]]
    poi = stats.probability_of_improvement(scores, pairs, reps=reps) if pairs else {}
    return {
        "tasks": [{"name": t.name, "train_env_id": t.train_env_id, "train_kwargs": dict(t.train_kwargs),
                   "test_env_id": t.test_env_id, "test_kwargs": dict(t.test_kwargs),
                   "eval_seed": t.eval_seed, "episodes": t.episodes,
                   "normalize": getattr(t.normalize, "__qualname__", str(t.normalize))}
                  for t in tasks],
        "seeds": seeds,
        "budgets": dict(budgets),
        "default_budgets": {a: default_budget(a) for a in budgets},
        "aggregate": agg,
        "runs": {a: {"tasks": [t.name for t in tasks], "scores": s.tolist()} for a, s in scores.items()},
        "performance_profiles": profiles,
        "probability_of_improvement": poi,
        "per_task": per_task,
        "jobs": [{k: r[k] for k in ("task", "agent", "run", "metrics", "train")} for r in records],
    }


def write_figures(out: Path, results: Mapping[str, Any]) -> list[Path]:
    """aggregate.png, profiles.png and (with ≥ 2 learned agents) improvement.png."""
    from agents import stats

    paths = []
    if results["aggregate"]:
        paths.append(stats.plot_intervals(results["aggregate"], out / "aggregate.png"))
        paths.append(stats.plot_profiles(results["performance_profiles"], out / "profiles.png"))
    if results["probability_of_improvement"]:
        paths.append(stats.plot_improvement(results["probability_of_improvement"],
                                            out / "improvement.png"))
    return paths


def _fmt(x, nd=3) -> str:
    if x is None:
        return "n/a"
    if isinstance(x, float):
        return f"{x:.{nd}f}"
    return str(x)


def write_results_md(out: Path, results: Mapping[str, Any], timing: Mapping[str, Any] | None = None) -> Path:
    """Write ``OUT/RESULTS.md`` from a results dictionary."""
    short = {a: b for a, b in results["budgets"].items() if b != results["default_budgets"].get(a)}
    lines = [
        "# gear_env: benchmark results",
        "",
        "Generated by `python -m agents.benchmark`. Every (task, agent, run) is one job: "
        f"learned agents are trained with {results['seeds']} training seeds per task and "
        "evaluated on held-out seeds; classical controllers are evaluated on "
        f"{results['seeds']} disjoint blocks of evaluation seeds.",
        "",
        "Score per run and task: (regular_fraction − no-control) / (best classical − "
        "no-control), clipped to [−1, 2] (the task's normaliser; 1 = the best classical "
        "controller). Aggregates over runs × tasks with rliable: IQM, mean and optimality "
        "gap, 95 % stratified-bootstrap confidence intervals.",
        "",
    ]
    if short:
        defaults = results.get("default_budgets") or {}
        lines += ["**Training budgets: " + ", ".join(
            f"{a} {b:,} steps" + (f" (the yml default is {defaults[a]:,})" if a in defaults else "")
            for a, b in short.items())
            + ". They are below the defaults so that the whole grid runs on 2 cores; the scores "
            "of the learned agents are those of these budgets.**", ""]
    lines += ["## Aggregate", "",
              "| agent | runs | IQM [95 % CI] | mean [95 % CI] | optimality gap [95 % CI] |",
              "|---|---|---|---|---|"]
    for a, s in results["aggregate"].items():
        lines.append(
            f"| {a} | {s['runs']} | {s['iqm']:.3f} [{s['iqm_ci'][0]:.3f}, {s['iqm_ci'][1]:.3f}] | "
            f"{s['mean']:.3f} [{s['mean_ci'][0]:.3f}, {s['mean_ci'][1]:.3f}] | "
            f"{s['optimality_gap']:.3f} [{s['optimality_gap_ci'][0]:.3f}, "
            f"{s['optimality_gap_ci'][1]:.3f}] |")
    lines.append("")
    for name, title in (("aggregate.png", "aggregate scores"), ("profiles.png", "performance profiles"),
                        ("improvement.png", "probability of improvement")):
        if (out / name).is_file():
            lines.append(f"![{title}]({name})")
    poi = results.get("probability_of_improvement") or {}
    if poi:
        lines += ["", "## Probability of improvement", "", "| X | Y | P(X > Y) | 95 % CI |",
                  "|---|---|---|---|"]
        for p in poi.values():
            lines.append(f"| {p['x']} | {p['y']} | {p['probability']:.3f} | "
                         f"[{p['ci'][0]:.3f}, {p['ci'][1]:.3f}] |")
    lines += ["", "## Per task (means over runs)", "",
              "Closed loop: `regular_fraction` and `mean_lyapunov` (the twin env stepped by the same "
              "agent, `agents.evaluate`); open loop: the same actions replayed on a twin trajectory. "
              "The physical KPIs are means over episodes of the dense RK4 samples: `dte_rms` (RMS of "
              "x13 about its mean), `contact_loss` (share of time with |x13| ≤ b, teeth apart), "
              "`peak_mesh_force`.", "",
              "| task | agent | score | regular (closed) | regular (open) | λ closed | mean_effort "
              "| dte_rms | contact_loss | peak force | mean_return |",
              "|---|---|---|---|---|---|---|---|---|---|---|"]
    for task, entry in results["per_task"].items():
        first = True
        for a, m in entry["agents"].items():
            lines.append(f"| {task if first else ''} | {a} | {_fmt(float(np.mean(m['scores'])), 2)} | "
                         f"{_fmt(m.get('regular_fraction'), 2)} | "
                         f"{_fmt(m.get('open_loop_regular_fraction'), 2)} | "
                         f"{_fmt(m.get('mean_lyapunov'), 4)} | {_fmt(m.get('mean_effort'), 4)} | "
                         f"{_fmt(m.get('mean_dte_rms'), 3)} | {_fmt(m.get('mean_contact_loss'), 3)} | "
                         f"{_fmt(m.get('mean_peak_mesh_force'), 3)} | {_fmt(m.get('mean_return'), 1)} |")
            first = False
    if timing is not None:
        train_s = sum(s["train"] for s in timing["jobs"].values())
        eval_s = sum(s["evaluate"] for s in timing["jobs"].values())
        lines += ["", "## Cost", "",
                  f"{len(timing['jobs'])} jobs: {train_s / 3600:.2f} h of training and "
                  f"{eval_s / 3600:.2f} h of evaluation (CPU time per job, summed); backend "
                  f"{timing['backend']}, {timing['machine']['cpus']} CPUs."]
    path = out / "RESULTS.md"
    path.write_text("\n".join(lines) + "\n")
    return path
