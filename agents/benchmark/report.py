"""The benchmark's report: scores, rliable aggregates, RESULTS.md and the figures.

From the job records of :mod:`agents.benchmark.jobs`: the normalised scores per task
(:func:`score_runs`), ``results.json`` (:func:`aggregate_results`, reproducible bit for
bit), the figures (:func:`write_figures`) and ``RESULTS.md`` (:func:`write_results_md`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from agents.controllers import reads_of
from agents.envs import ALGOS
from agents.learning.learned import describe_record, kind_of, learned_record
from agents.learning.zoo import load_hyperparams

if TYPE_CHECKING:
    pass
from agents.benchmark import stats
from agents.benchmark.curves import aggregate_curves, plot_curves
from agents.benchmark.jobs import Task, default_budget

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


#: The composite references of the aggregate, one column per task: the best (highest mean
#: score on that task) classical controller that reads only the observation, and the best
#: privileged one (it reads the model, the true state or the true plant).
BEST_OBSERVATION = "best observation-only classical"
BEST_PRIVILEGED = "best privileged classical"


def best_classical(tasks: Sequence[Task], per_task: Mapping[str, Any], privileged: bool
                   ) -> tuple[np.ndarray, list[str]] | None:
    """Per task, the scores of the best classical controller of one kind: ``((runs, tasks), names)``.

    "Best" is the highest mean score on the task's own test runs, so the reference is
    chosen after seeing the test split: it favours the classical side of a comparison.
    None where a task has no controller of that kind (or the run counts differ).
    """
    cols, names = [], []
    for t in tasks:
        agents = per_task[t.name]["agents"]
        kind = [c for c in t.controllers if c in agents
                and (reads_of(c) != "observation") == privileged]
        if not kind:
            return None
        best = max(kind, key=lambda c: (float(np.mean(agents[c]["scores"])), -kind.index(c)))
        cols.append(agents[best]["scores"])
        names.append(best)
    if len({len(c) for c in cols}) != 1:
        return None
    return np.array(cols, dtype=float).T, names


def _verdict(ci: Sequence[float], learned: np.ndarray, reference: np.ndarray) -> str:
    lo, hi = ci
    if np.all(learned <= 0.0) and np.all(reference <= 0.0):
        return "neither regularises"
    if lo > 0.5:
        return "learning wins"
    if hi < 0.5:
        return "learning loses"
    return "no clear difference"


def learning_curves(tasks: Sequence[Task], records: Sequence[Mapping[str, Any]],
                    per_task: Mapping[str, Any], *, reps: int) -> dict[str, Any]:
    """The learned runs' curves, each point scored like the final model, and their IQM per budget."""
    by_name = {t.name: t for t in tasks}
    runs = []
    for rec in records:
        if not rec.get("curve") or rec["task"] not in by_name:
            continue
        t = by_name[rec["task"]]
        refs = per_task[t.name]["references"]
        points = [{**p, "score": t.normalize(p, refs)} for p in rec["curve"]]
        runs.append({"task": t.name, "algo": rec["agent"], "seed": rec["run"],
                     "budgets": [p["steps"] for p in points], "points": points})
    return {"aggregate": aggregate_curves(runs, reps=reps) if runs else {}, "runs": runs}


def learned_records(agents: Sequence[str], train_splits: Sequence[tuple[str, Mapping[str, Any]]]
                    ) -> dict[str, dict[str, Any]]:
    """What each learned agent read in training (``agents.learning.learned``), per agent.

    Derived from the shipped yml entry of every task's train split with the task's
    ``train_kwargs`` on top (as ``run_job`` trains); where tasks differ, the privileged
    items of all of them.
    """
    out = {}
    for a in agents:
        recs = [learned_record(a, {**dict(load_hyperparams(a, env_id).get("env_kwargs") or {}),
                                   **dict(kwargs)}) for env_id, kwargs in train_splits]
        items = sorted({i for r in recs if r["training_reads"] != "observation"
                        for i in r["training_reads"]})
        out[a] = {**recs[0], "training_reads": items or "observation"}
    return out


def with_learned(results: Mapping[str, Any]) -> dict[str, Any]:
    """``results`` with its ``learned`` records (derived from its tasks if it has none)."""
    if "learned" in results:
        return dict(results)
    splits = [(t["train_env_id"], t["train_kwargs"]) for t in results["tasks"]]
    records = learned_records(list(results["budgets"]), splits)
    out: dict[str, Any] = {}
    for key, value in results.items():  # where aggregate_results puts it
        out[key] = value
        if key == "default_budgets":
            out["learned"] = records
    out.setdefault("learned", records)
    return out


def aggregate_results(tasks: Sequence[Task], records: Sequence[Mapping[str, Any]], *, seeds: int,
                      budgets: Mapping[str, int], reps: int = 2000) -> dict[str, Any]:
    """results.json from the job records (no wall times: reproducible bit for bit).

    Beside every agent that ran on all tasks, the aggregate has the two composite
    references :data:`BEST_OBSERVATION` and :data:`BEST_PRIVILEGED`. Each learned agent
    gets rliable's probability of improvement over both (over all tasks and per task),
    and ``answer`` says per task whether learning beats the best observation-only
    classical controller (the CI of P(learned > it) above ½), loses (below ½) or neither.
    """
    scores, per_task = score_runs(tasks, records)
    best = {BEST_OBSERVATION: best_classical(tasks, per_task, privileged=False),
            BEST_PRIVILEGED: best_classical(tasks, per_task, privileged=True)}
    for name, found in best.items():
        if found is not None:
            scores[name] = found[0]
    agg = stats.aggregate(scores, reps=reps) if scores else {}
    taus = np.round(np.linspace(-0.5, 1.5, 41), 3)
    profiles = stats.performance_profiles(scores, taus, reps=reps) if scores else {}
    learned = [a for a in scores if a in ALGOS]
    pairs = [(x, y) for i, x in enumerate(learned) for y in learned[i + 1:]]
    pairs += [(x, ref) for x in learned for ref in best if ref in scores]
    poi = stats.probability_of_improvement(scores, pairs, reps=reps) if pairs else {}
    answer = []
    for j, t in enumerate(tasks):
        for a in learned:
            row = {"task": t.name, "agent": a}
            one = {a: scores[a][:, j:j + 1]}
            for ref, key in ((BEST_OBSERVATION, "observation"), (BEST_PRIVILEGED, "privileged")):
                if best[ref] is None:
                    continue
                one[ref] = best[ref][0][:, j:j + 1]
                p = stats.probability_of_improvement(one, [(a, ref)], reps=reps)[f"{a},{ref}"]
                row[key] = {"name": best[ref][1][j], "mean_score": float(np.mean(one[ref])),
                            "probability": p["probability"], "ci": p["ci"]}
            iqm = stats.aggregate(one, reps=reps)
            row["iqm"], row["iqm_ci"] = iqm[a]["iqm"], iqm[a]["iqm_ci"]
            if "observation" in row:
                row["verdict"] = _verdict(row["observation"]["ci"], one[a], one[BEST_OBSERVATION])
            answer.append(row)
    return {
        "tasks": [{"name": t.name, "train_env_id": t.train_env_id, "train_kwargs": dict(t.train_kwargs),
                   "test_env_id": t.test_env_id, "test_kwargs": dict(t.test_kwargs),
                   "eval_seed": t.eval_seed, "episodes": t.episodes,
                   "normalize": getattr(t.normalize, "__qualname__", str(t.normalize)),
                   "references": {c: reads_of(c) for c in t.controllers}}
                  for t in tasks],
        "seeds": seeds,
        "budgets": dict(budgets),
        "default_budgets": {a: default_budget(a) for a in budgets},
        "learned": learned_records(list(budgets), [(t.train_env_id, t.train_kwargs) for t in tasks]),
        "aggregate": agg,
        "best_classical": {ref: found[1] for ref, found in best.items() if found is not None},
        "runs": {a: {"tasks": [t.name for t in tasks], "scores": s.tolist()} for a, s in scores.items()},
        "performance_profiles": profiles,
        "probability_of_improvement": poi,
        "answer": answer,
        "curves": learning_curves(tasks, records, per_task, reps=reps),
        "per_task": per_task,
        "jobs": [{k: r.get(k) for k in ("task", "agent", "run", "metrics", "train")} for r in records],
    }


def write_figures(out: Path, results: Mapping[str, Any]) -> list[Path]:
    """aggregate.png, profiles.png and (with ≥ 2 learned agents) improvement.png."""
    paths = []
    if results["aggregate"]:
        paths.append(stats.plot_intervals(results["aggregate"], out / "aggregate.png"))
        paths.append(stats.plot_profiles(results["performance_profiles"], out / "profiles.png"))
    if results["probability_of_improvement"]:
        paths.append(stats.plot_improvement(results["probability_of_improvement"],
                                            out / "improvement.png"))
    curves = (results.get("curves") or {}).get("aggregate")
    if curves:
        paths.append(plot_curves(curves, out / "curves.png"))
    return paths


def _fmt(x, nd=3) -> str:
    if x is None:
        return "n/a"
    if isinstance(x, float):
        return f"{x:.{nd}f}"
    return str(x)


def _score_text(results: Mapping[str, Any]) -> str:
    ids = [t["test_env_id"] for t in results["tasks"]]
    tail = ("Aggregates over runs × tasks with rliable: IQM, mean and optimality gap, 95 % "
            "stratified-bootstrap confidence intervals.")
    if ids and all(i.endswith("-v1") for i in ids):
        return ("Score per run and task (suite v1, `gear_env.suite.normalized_score`): "
                "(regular_fraction − no-control) / (privileged ceiling − no-control), clipped to "
                "[−1, 2]; 0 = no control and 1 = the split's privileged ceiling (`lqr`, or "
                "`ogy-saturated` on Damping), both measured once over 20 episodes "
                "(`gear_env/suite_reference.json`). " + tail)
    return ("Score per run and task: (regular_fraction − no-control) / (best classical − "
            "no-control), clipped to [−1, 2] (the task's normaliser; 1 = the best classical "
            "controller). " + tail)


def _ci(x: float, ci: Sequence[float]) -> str:
    return f"{x:.2f} [{ci[0]:.2f}, {ci[1]:.2f}]"


def _answer_lines(results: Mapping[str, Any]) -> list[str]:
    rows = results.get("answer") or []
    if not rows:
        return []
    lines = ["## Does learning beat classical control?", "",
             f"Per task and learned agent: the IQM of its normalised score over its runs, and "
             f"rliable's probability of improvement P(learned > reference) with its 95 % CI "
             f"against the best classical controller of each kind on that task. "
             f"*{BEST_OBSERVATION}* reads what the agent reads (the observation); "
             f"*{BEST_PRIVILEGED}* reads the model and the true state. Both are the best on "
             f"the test runs themselves, which favours them. The verdict compares with the "
             f"observation-only one: *learning wins* where the CI lies above ½, *loses* where "
             f"it lies below, *neither regularises* where no run of either scores above 0, "
             f"otherwise *no clear difference*. Each verdict names the agent's kind, by what "
             f"it read in training (`results.json` → `learned`): *observation-trained*, "
             f"*privileged-trained* (naming what it read beyond the observation), *imitation* "
             f"(naming its teacher) or *hybrid* (built on a classical controller). At "
             f"deployment every learned agent reads only the observation.", "",
             *_kind_lines(results),
             "| task | agent | trained | IQM [95 % CI] | best observation-only (mean) "
             "| P(learned > it) | best privileged (mean) | P(learned > it) | verdict |",
             "|---|---|---|---|---|---|---|---|---|"]
    records = results.get("learned") or {}
    for r in rows:
        o, pv = r.get("observation"), r.get("privileged")
        rec = records.get(r["agent"])
        cells = [r["task"], r["agent"], describe_record(rec) if rec else "—",
                 _ci(r["iqm"], r["iqm_ci"])]
        for ref in (o, pv):
            if ref is None:
                cells += ["—", "—"]
                continue
            name = "none beats no control" if ref["name"] == "no-control" else f"`{ref['name']}`"
            cells += [f"{name} ({ref['mean_score']:.2f})", _ci(ref["probability"], ref["ci"])]
        kind = f"{kind_of(rec)}: " if rec else ""
        cells.append(f"**{kind}{r['verdict']}**" if "verdict" in r else "—")
        lines.append("| " + " | ".join(cells) + " |")
    return [*lines, ""]


def _kind_lines(results: Mapping[str, Any]) -> list[str]:
    """One line per kind of learned agent on the page: which agents, what they read."""
    records = results.get("learned") or {}
    by_kind: dict[str, list[str]] = {}
    for a, rec in records.items():
        reads = rec.get("training_reads")
        detail = describe_record(rec) if kind_of(rec) in ("hybrid", "imitation") else (
            "observation only" if reads == "observation" else ", ".join(reads))
        by_kind.setdefault(kind_of(rec), []).append(f"`{a}` ({detail})")
    return [*(f"- *{k}*: {', '.join(names)}" for k, names in by_kind.items()), ""] if by_kind else []


def _curve_lines(out: Path, results: Mapping[str, Any]) -> list[str]:
    curves = (results.get("curves") or {}).get("aggregate") or {}
    if not curves:
        return []
    lines = ["## Learning curves", "",
             "Every learned run saves a checkpoint at log-spaced budgets; each checkpoint is "
             "evaluated in the closed loop on the same held-out seeds as the final model and "
             "scored like it. IQM of the normalised score over runs × tasks, 95 % "
             "stratified-bootstrap CI (`results.json` → `curves` keeps every point).", ""]
    if (out / "curves.png").is_file():
        lines += ["![sample-efficiency curves](curves.png)", ""]
    lines += ["| agent | env-steps | runs | IQM [95 % CI] |", "|---|---|---|---|"]
    for algo, c in curves.items():
        for b, n, iqm, ci in zip(c["budgets"], c["runs"], c["iqm"], c["iqm_ci"], strict=True):
            lines.append(f"| {algo} | {b:,} | {n} | {_ci(iqm, ci)} |")
    return [*lines, ""]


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
        _score_text(results),
        "",
    ]
    if short:
        defaults = results.get("default_budgets") or {}
        lines += ["**Training budgets: " + ", ".join(
            f"{a} {b:,} steps" + (f" (the yml default is {defaults[a]:,})" if a in defaults else "")
            for a, b in short.items())
            + ". They are below the defaults so that the whole grid runs on 2 cores; the scores "
            "of the learned agents are those of these budgets.**", ""]
    lines += _answer_lines(results)
    lines += _curve_lines(out, results)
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
