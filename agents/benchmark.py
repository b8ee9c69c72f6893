"""The published results: ``python -m agents.benchmark --out docs/results``.

Every (task, agent, run) triple is one job on the job layer (:mod:`gear_env.parallel`,
local processes by default, Ray with ``--backend ray [--address auto]``):

- a learned agent (PPO, SAC, TD3, A2C) is trained on the task's *train* env with
  training seed ``run`` and its budget, then evaluated on the task's *test* env on the
  held-out seeds ``task.eval_seed .. + episodes − 1``;
- a classical controller (``agents.controllers``) is not trained; run r is evaluated on
  the seeds ``task.eval_seed + r · episodes ..`` (run 0 sees the learned agents' seeds).

Each job writes ``OUT/jobs/<task>__<agent>__<run>.json`` atomically (tmp + ``os.replace``);
``--resume`` skips the jobs whose file exists with the same specification, so a killed
run continues where it stopped and ends with the same ``results.json``. When every job
is done, the runs are scored per task (:attr:`Task.normalize`), aggregated with rliable
(:mod:`agents.stats`) and written::

    OUT/results.json        "aggregate", per-run score arrays ("runs"), per-task metrics, jobs
    OUT/timing.json         per-job wall times, machine (kept apart: results.json is reproducible)
    OUT/RESULTS.md          tables and figures
    OUT/aggregate.png, OUT/profiles.png, OUT/improvement.png

Tasks are data (:class:`Task`); :func:`default_tasks` is today's env configurations
(2 control modes × (3 ω0 × 3 variances + the run-up)). A registered suite plugs in by
passing its own list of :class:`Task` to :func:`run_benchmark`.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import platform
import re
import shutil
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from agents._common import ALGOS, DEFAULT_ENV_ID, HELD_OUT_SEED
from gear_env import _validate as v

if TYPE_CHECKING:
    from agents.controllers import EnvInfo

MODES = ("frequency", "damping")
OMEGAS = (0.64, 1.2, "chaotic")
VARIANCES = (0.0, 0.000522, 0.00522)  # the paper's levels (MODEL.md)
CLASSICAL = ("no-control", "random", "static-detuning", "max-damping", "delayed-feedback")
#: Pyragas gain K and delay p per control mode: the best of the grid K ∈ {0.25 .. 4},
#: p ∈ {1 .. 4} on 5 tuning episodes (seeds 2,000,000 on) at ω0 = 1.2, variance 0.00522,
#: published in docs/results/results.json ("delayed_feedback" → "best") before this layout;
#: :func:`tune_delayed_feedback` reproduces the search.
DELAYED_FEEDBACK = {"frequency": {"gain": 0.5, "delay": 2}, "damping": {"gain": 0.25, "delay": 1}}
DEFAULT_SEEDS = 5
DEFAULT_EPISODES = 10
#: Scores are clipped to this range: a run can neither cancel nor dominate the
#: aggregate by one extreme task (the reference gap is 1).
SCORE_CLIP = (-1.0, 2.0)

Normalizer = Callable[[Mapping[str, Any], Mapping[str, Mapping[str, Any]]], float]


def reference_score(metric: str = "regular_fraction", *, episodes: int = DEFAULT_EPISODES) -> Normalizer:
    """The default normaliser: 0 = no control, 1 = the best classical controller.

    ``score = clip((m − m_nc) / max(m_best − m_nc, 1/episodes), −1, 2)`` where ``m`` is the
    run's ``metric``, ``m_nc`` the mean of no-control's runs on the task and ``m_best``
    the highest mean of a classical controller. The floor ``1/episodes`` (one episode of
    regular_fraction) keeps a task where nothing beats no control from dividing by ~0.

    Returns:
        ``normalize(metrics, references) -> float``; ``references`` maps each classical
        controller to the mean of its runs' metrics on the task.
    """

    def normalize(metrics: Mapping[str, Any], references: Mapping[str, Mapping[str, Any]]) -> float:
        base = float(references["no-control"][metric])
        best = max(float(r[metric]) for r in references.values())
        gap = max(best - base, 1.0 / episodes)
        x = metrics.get(metric)
        if x is None or not math.isfinite(float(x)):
            return SCORE_CLIP[0]  # a diverged evaluation scores as badly as allowed
        return float(np.clip((float(x) - base) / gap, *SCORE_CLIP))

    normalize.__qualname__ = f"reference_score({metric!r})"
    return normalize


def suite_score(env_id: str) -> Normalizer:
    """The normaliser of a suite task: ``gear_env.suite.normalized_score`` on ``env_id``.

    Scores against the published references of the suite (not this run's own
    classical runs, which ``references`` still receives), clipped to ``SCORE_CLIP``;
    a diverged evaluation (no finite regular fraction) scores ``SCORE_CLIP[0]``.
    """
    from gear_env import suite

    suite.get(env_id)

    def normalize(metrics: Mapping[str, Any], references: Mapping[str, Mapping[str, Any]]) -> float:
        x = metrics.get("regular_fraction")
        if x is None or not math.isfinite(float(x)):
            return SCORE_CLIP[0]
        return float(np.clip(suite.normalized_score(env_id, float(x)), *SCORE_CLIP))

    normalize.__qualname__ = f"suite_score({env_id!r})"
    return normalize


@dataclasses.dataclass(frozen=True)
class Task:
    """One benchmark task: where agents train, where they are tested, how runs score.

    Attributes:
        name: Identifier (file names, tables): letters, digits, ``.``, ``=``, ``-``, ``_``.
        train_env_id: Gymnasium id of the training env.
        train_kwargs: Its keywords (e.g. ``{"control": "frequency", "omega0": 1.2}``).
        test_env_id: Gymnasium id of the evaluation env (the test split).
        test_kwargs: Its keywords.
        eval_seed: First held-out evaluation seed (disjoint from training seeds).
        episodes: Evaluation episodes per run (seeds ``eval_seed .. + episodes − 1``).
        normalize: ``(metrics, references) -> score``, 1 = reference performance.
        controller_options: Options of classical controllers on this task, by name.
        controllers: The classical controllers that apply (``max-damping`` needs the
            damping action); they are the references of ``normalize``.
    """

    name: str
    train_env_id: str
    train_kwargs: Mapping[str, Any]
    test_env_id: str
    test_kwargs: Mapping[str, Any]
    eval_seed: int = HELD_OUT_SEED
    episodes: int = DEFAULT_EPISODES
    normalize: Normalizer = dataclasses.field(default_factory=reference_score, compare=False)
    controller_options: Mapping[str, Mapping[str, Any]] = dataclasses.field(default_factory=dict)
    controllers: tuple[str, ...] = ("no-control", "random", "static-detuning", "delayed-feedback")

    def __post_init__(self) -> None:
        if not re.fullmatch(r"[A-Za-z0-9._=-]+", str(self.name)):
            raise ValueError(f"`name` must use letters, digits and . = - _ only, got {self.name!r}.")
        v.integer_at_least("eval_seed", self.eval_seed, 0)
        v.integer_at_least("episodes", self.episodes, 1)
        if "no-control" not in self.controllers:
            raise ValueError(f"`controllers` must include 'no-control' (the score's zero), "
                             f"got {self.controllers!r}.")


def default_tasks(episodes: int = DEFAULT_EPISODES, eval_seed: int = HELD_OUT_SEED) -> list[Task]:
    """Today's env configurations as tasks: control mode × (ω0 × variance, run-up).

    Train and test env are the same configuration; the split is by seeds (training
    seeds 0..K−1 with their sub-env and EvalCallback seeds, evaluation from
    ``HELD_OUT_SEED``).
    """
    tasks = []
    for mode in MODES:
        cases = [(f"omega{w}-var{var:g}", {"omega0": w, "variance": var})
                 for w in OMEGAS for var in VARIANCES]
        cases.append(("runup-var0.00522", {"scenario": "run-up", "variance": 0.00522}))
        for label, kw in cases:
            env_kw = {**kw, "control": mode}
            opts: dict[str, dict[str, Any]] = {"delayed-feedback": dict(DELAYED_FEEDBACK[mode])}
            if kw.get("scenario") == "run-up":
                opts["static-detuning"] = {"omega_step": 0.02}  # the ramp visits many ω0
            ctl = ("no-control", "random", "static-detuning", "delayed-feedback")
            if mode == "damping":
                ctl = (*ctl, "max-damping")
            tasks.append(Task(f"{mode}-{label}", DEFAULT_ENV_ID, env_kw, DEFAULT_ENV_ID, env_kw,
                              eval_seed=eval_seed, episodes=episodes,
                              normalize=reference_score(episodes=episodes),
                              controller_options=opts, controllers=ctl))
    return tasks


def suite_tasks(episodes: int = DEFAULT_EPISODES) -> list[Task]:
    """The registered suite (``gear_env.suite``) as tasks: one per (task, test split).

    Each task trains on the suite task's train id and tests on one of its test ids, from
    that split's ``eval_seed``; the registered defaults *are* the configuration, so
    both kwargs are empty. Runs are scored by :func:`suite_score`: the suite's
    ``normalized_score`` of the test split (0 = no control, 1 = the best classical
    controller of ``gear_env/suite_reference.json``), clipped to ``SCORE_CLIP``.
    """
    from gear_env import suite

    tasks = []
    for name in suite.TASKS:
        splits = suite.splits_of(name)
        train = next(s for s in splits if s.split == "train")
        for test in (s for s in splits if s.split != "train"):
            mode = test.kwargs.get("control", "frequency")
            ctl = ("no-control", "random", "static-detuning", "delayed-feedback")
            if mode == "damping":
                ctl = (*ctl, "max-damping")
            tasks.append(Task(f"{name}-{test.split}", train.id, {}, test.id, {},
                              eval_seed=test.eval_seed, episodes=episodes,
                              normalize=suite_score(test.id),
                              controller_options={"delayed-feedback": dict(DELAYED_FEEDBACK[mode])},
                              controllers=ctl))
    return tasks


def default_budget(algo: str, env_id: str = DEFAULT_ENV_ID) -> int:
    """``n_timesteps`` of ``agents/hyperparams/<algo>.yml`` for ``env_id``."""
    from agents.training import load_hyperparams

    return int(float(load_hyperparams(algo, env_id)["n_timesteps"]))


def parse_budget(text: str | None) -> dict[str, int]:
    """``"ppo=200000,sac=50000"`` → ``{"ppo": 200000, "sac": 50000}`` (validated)."""
    out: dict[str, int] = {}
    for item in (text or "").split(","):
        if not item.strip():
            continue
        algo, sep, steps = item.partition("=")
        algo = algo.strip()
        if not sep:
            raise ValueError(f"`--budget` items must be ALGO=STEPS (e.g. ppo=200000), got {item!r}.")
        v.choice("--budget", algo, ALGOS)
        out[algo] = v.integer_at_least(f"--budget {algo}", steps.strip(), 1)
    return out


# ----------------------------------------------------------------------------- tuning

#: Delayed-feedback tuning uses its own seeds, disjoint from training and evaluation.
TUNE_SEED = 2_000_000
DF_GAINS = (0.25, 0.5, 1.0, 2.0, 4.0)
DF_DELAYS = (1, 2, 3, 4)
TARGET = {"omega0": 1.2, "variance": 0.00522}


def tune_delayed_feedback(
    control: str,
    *,
    gains: Sequence[float] = DF_GAINS,
    delays: Sequence[int] = DF_DELAYS,
    episodes: int = 5,
    seed: int = TUNE_SEED,
    env_kwargs: Mapping[str, Any] = TARGET,
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """Grid-search the Pyragas gain K and delay p on tuning seeds at the target case.

    The criterion is the regular fraction (exponent < 0), then the lower mean effort,
    then the env's mean return, on ``episodes`` episodes from seed ``seed`` on, which no
    training or evaluation run uses.

    Returns:
        ``(best, rows)``: best ``{"gain", "delay"}`` and one row per grid point with its
        mean_return, regular_fraction, mean_effort, mean_dispersion and the residual
        control signal mean |a| over the second half of the episodes.
    """
    from agents._common import make_env
    from agents.controllers import EnvInfo, make_controller
    from agents.evaluate import evaluate

    env = make_env(DEFAULT_ENV_ID, {**env_kwargs, "control": control})
    info = EnvInfo.from_env(env)
    rows = []
    for p in delays:
        if p >= info.history:
            continue
        for k in gains:
            ctl = make_controller("delayed-feedback", info, gain=k, delay=p)
            res = evaluate(ctl, env=env, episodes=episodes, seed=seed)
            rows.append({"gain": k, "delay": p, **_metrics(res), "residual": _residual(res, info)})
    env.close()
    # Regularise first, cheaply second (the same order as static detuning's design);
    # the env's return breaks the remaining ties.
    best = max(rows, key=lambda r: (r["regular_fraction"], -r["mean_effort"], r["mean_return"]))
    return {"gain": best["gain"], "delay": best["delay"]}, rows


def _residual(res, info: EnvInfo) -> float:
    """Mean |control action| over the second half of the episodes (0 if it vanished)."""
    vals = []
    for ep in res.per_episode:
        a = ep.actions[ep.actions.shape[0] // 2 :]
        neutral = info.neutral_action()
        vals.append(float(np.mean(np.abs(a - neutral))))
    return float(np.mean(vals))


def _metrics(res) -> dict[str, Any]:
    # Every scalar metric evaluate() reports: its names are data (new keys pass through).
    return {k: x for k, x in res.to_dict().items()
            if isinstance(x, (int, float)) and not isinstance(x, bool) and k not in ("episodes", "seed")}


# ----------------------------------------------------------------------------- jobs


def run_job(*, task: str, agent: str, run: int, kind: str, train_env_id: str,
            train_kwargs: Mapping[str, Any], test_env_id: str, test_kwargs: Mapping[str, Any],
            eval_seed: int, episodes: int, budget: int | None, options: Mapping[str, Any],
            run_dir: str | None) -> dict[str, Any]:
    """One job: train (learned agents) and evaluate on the test env's held-out seeds.

    Returns:
        ``{"metrics": evaluate(...).to_dict(), "train": {...} or None, "seconds": {...}}``.
    """
    from agents._common import make_env
    from agents.controllers import EnvInfo, make_controller
    from agents.evaluate import SB3Agent, evaluate

    t0 = time.perf_counter()
    train_info = None
    env = make_env(test_env_id, dict(test_kwargs))
    if kind == "learned":
        from agents.training import train

        out = Path(run_dir)
        if out.exists():
            shutil.rmtree(out)  # a run killed mid-training restarts from scratch: same result
        res = train(agent, env_id=train_env_id, env_kwargs=dict(train_kwargs), out=out, seed=run,
                    timesteps=budget, progress_bar=False, tensorboard=False)
        train_info = {"steps": int(res.num_timesteps), "dir": str(out)}
        policy = SB3Agent(out)
        first = eval_seed
    else:
        info = EnvInfo.from_env(env)
        opts = dict(options)
        if agent == "random":
            opts.setdefault("seed", run)
        policy = make_controller(agent, info, **opts)
        first = eval_seed + run * episodes
    t1 = time.perf_counter()
    result = evaluate(policy, env=env, episodes=episodes, seed=first)
    env.close()
    return {"metrics": _finite(result.to_dict()), "train": train_info,
            "seconds": {"train": round(t1 - t0, 3), "evaluate": round(time.perf_counter() - t1, 3)}}


def _finite(obj):
    """JSON-safe copy: non-finite floats become None (a diverged run is reported, never NaN)."""
    if isinstance(obj, Mapping):
        return {str(k): _finite(x) for k, x in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(x) for x in obj]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def job_specs(tasks: Sequence[Task], agents: Sequence[str], seeds: int,
              budgets: Mapping[str, int], runs_dir: Path) -> list[dict[str, Any]]:
    """Every (task, agent, run) job as the keyword arguments of :func:`run_job`.

    The classical references of each task (its ``controllers``) are always included:
    the score needs them.
    """
    specs = []
    for t in tasks:
        names = [a for a in agents if a in ALGOS or a in t.controllers]
        names += [c for c in t.controllers if c not in names]
        for a in names:
            kind = "learned" if a in ALGOS else "classical"
            for r in range(seeds):
                specs.append(dict(
                    task=t.name, agent=a, run=r, kind=kind, train_env_id=t.train_env_id,
                    train_kwargs=dict(t.train_kwargs), test_env_id=t.test_env_id,
                    test_kwargs=dict(t.test_kwargs), eval_seed=t.eval_seed, episodes=t.episodes,
                    budget=budgets[a] if kind == "learned" else None,
                    options=dict(t.controller_options.get(a, {})),
                    run_dir=str(runs_dir / t.name / a / f"seed{r}") if kind == "learned" else None))
    return specs


def job_key(spec: Mapping[str, Any]) -> str:
    """The job's file stem: ``<task>__<agent>__<run>``."""
    return f"{spec['task']}__{spec['agent']}__{spec['run']}"


def _spec_hash(spec: Mapping[str, Any]) -> str:
    return hashlib.sha256(json.dumps(spec, sort_keys=True, default=str).encode()).hexdigest()[:16]


def _write_json(path: Path, obj: Any) -> None:
    from gear_env.parallel import atomic_write_bytes

    atomic_write_bytes(path, (json.dumps(obj, indent=1, allow_nan=False) + "\n").encode())


def _load_done(jobs_dir: Path, specs: Sequence[Mapping[str, Any]]) -> dict[int, dict[str, Any]]:
    done = {}
    for i, s in enumerate(specs):
        f = jobs_dir / f"{job_key(s)}.json"
        if f.is_file():
            try:
                rec = json.loads(f.read_text())
            except json.JSONDecodeError:
                continue  # cannot happen with atomic writes; recompute if it does
            if rec.get("spec_hash") == _spec_hash(s):
                done[i] = rec
    return done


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


# ----------------------------------------------------------------------------- driver


def run_benchmark(
    out: str | Path,
    *,
    tasks: Sequence[Task] | None = None,
    agents: Sequence[str] = (*ALGOS, *CLASSICAL),
    seeds: int = DEFAULT_SEEDS,
    budgets: Mapping[str, int] | None = None,
    runs: str | Path = "runs/benchmark",
    backend: str = "local",
    address: str | None = None,
    workers: int | None = None,
    resume: bool = False,
    max_jobs: int | None = None,
    reps: int = 2000,
    progress: bool = False,
) -> dict[str, Any] | None:
    """Run every job (or the missing ones), then score, aggregate and write the page.

    Args:
        out: Results directory (jobs/, results.json, timing.json, RESULTS.md, figures).
        tasks: The tasks; default :func:`default_tasks`.
        agents: Learned (``ALGOS``) and classical (``CLASSICAL``) agents.
        seeds: Runs per (task, agent): training seeds 0..K−1, or evaluation-seed blocks.
        budgets: Training steps per algorithm; default each yml's ``n_timesteps``.
        runs: Directory of the trained models.
        backend: ``"local"`` or ``"ray"``.
        address: Ray cluster (``"auto"``, ``"HOST:PORT"``).
        workers: Local processes (default all CPUs).
        resume: Keep the finished jobs in ``out/jobs``.
        max_jobs: Run at most this many missing jobs, then stop (a slice of the grid).
        reps: Bootstrap replicates.
        progress: Progress bar over the jobs.

    Returns:
        The results dictionary, or ``None`` if jobs remain (``max_jobs``).
    """
    from gear_env import parallel

    out, runs = Path(out), Path(runs).resolve()
    tasks = default_tasks() if tasks is None else list(tasks)
    if not tasks:
        raise ValueError("`tasks` must name at least one task, got none.")
    for a in agents:
        v.choice("agents", a, (*ALGOS, *CLASSICAL))
    seeds = v.integer_at_least("seeds", seeds, 1)
    reps = v.integer_at_least("reps", reps, 100)
    parallel.check_backend(backend, address)
    learned = [a for a in agents if a in ALGOS]
    budgets = {a: int((budgets or {}).get(a) or default_budget(a)) for a in learned}
    specs = job_specs(tasks, agents, seeds, budgets, runs)
    jobs_dir = out / "jobs"
    done = _load_done(jobs_dir, specs) if resume else {}
    todo = [i for i in range(len(specs)) if i not in done]
    if max_jobs is not None:
        todo = todo[: v.integer_at_least("max_jobs", max_jobs, 0)]
    t0 = time.perf_counter()

    def finished(t: int, res: dict[str, Any]) -> None:
        i = todo[t]
        rec = {"spec_hash": _spec_hash(specs[i]), **specs[i], **res}
        _write_json(jobs_dir / f"{job_key(specs[i])}.json", rec)
        done[i] = rec

    print(f"[benchmark] {len(specs)} jobs ({len(done)} done before), running {len(todo)} "
          f"on {backend}" + (f" at {address}" if address else ""), file=sys.stderr, flush=True)
    parallel.run_jobs(run_job, [specs[i] for i in todo], backend=backend, address=address,
                      workers=workers, progress=progress, desc="benchmark jobs", on_result=finished)
    if len(done) < len(specs):
        print(f"[benchmark] {len(done)} of {len(specs)} jobs done; rerun with --resume to continue",
              file=sys.stderr)
        return None
    records = [done[i] for i in range(len(specs))]
    results = aggregate_results(tasks, records, seeds=seeds, budgets=budgets, reps=reps)
    out.mkdir(parents=True, exist_ok=True)
    _write_json(out / "results.json", results)
    timing = {"wall_seconds_this_call": round(time.perf_counter() - t0, 1),
              "backend": backend, "jobs": {job_key(r): r["seconds"] for r in records},
              "machine": {"python": platform.python_version(), "cpus": parallel.default_workers(),
                          "platform": platform.platform()}}
    _write_json(out / "timing.json", timing)
    write_figures(out, results)
    write_results_md(out, results, timing)
    return results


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


def _split(text: str | None) -> list[str]:
    return [x.strip() for x in (text or "").split(",") if x.strip()]


def build_parser():
    """The ``python -m agents.benchmark`` parser."""
    import argparse

    p = argparse.ArgumentParser(
        prog="python -m agents.benchmark",
        description="Train and evaluate every (task, agent, seed) as one job (local processes "
        "or Ray), then aggregate the normalised scores with rliable and write RESULTS.md.",
    )
    p.add_argument("--out", required=True, help="results directory (e.g. docs/results)")
    p.add_argument("--runs", default="runs/benchmark", help="trained models (git-ignored)")
    p.add_argument("--suite", action=argparse.BooleanOptionalAction, default=True,
                   help="the registered task suite (gear_env.suite; default) or, with --no-suite, "
                   "the v0 env configurations")
    p.add_argument("--tasks", default=None,
                   help="comma-separated task names or substrings (default: all; see --list-tasks)")
    p.add_argument("--agents", default=",".join((*ALGOS, *CLASSICAL)),
                   help="comma-separated agents (the classical references are always run)")
    p.add_argument("--seeds", type=int, default=DEFAULT_SEEDS,
                   help=f"runs per (task, agent) (default {DEFAULT_SEEDS})")
    p.add_argument("--episodes", type=int, default=DEFAULT_EPISODES,
                   help=f"evaluation episodes per run (default {DEFAULT_EPISODES})")
    p.add_argument("--budget", default=None,
                   help="training steps per algorithm, e.g. ppo=200000,sac=50000 (default: the yml's)")
    p.add_argument("--backend", default="local", help="local (processes, default) or ray")
    p.add_argument("--address", default=None, help="Ray cluster: auto or HOST:PORT (default: a local Ray)")
    p.add_argument("--workers", type=int, default=None, help="local processes (default: all CPUs)")
    p.add_argument("--resume", action="store_true", help="skip the jobs already in OUT/jobs")
    p.add_argument("--max-jobs", type=int, default=None, help="run at most this many missing jobs")
    p.add_argument("--reps", type=int, default=2000, help="bootstrap replicates (default 2000)")
    p.add_argument("--list-tasks", action="store_true", help="print the task names and exit")
    p.add_argument("--render-only", action="store_true",
                   help="rewrite OUT/RESULTS.md and its figures from OUT/results.json, run nothing")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def select_tasks(tasks: Sequence[Task], spec: str | None) -> list[Task]:
    """Tasks named by the comma-separated ``spec``: an exact name, else every name containing it."""
    items = _split(spec)
    if not items:
        return list(tasks)
    names = {t.name for t in tasks}
    wanted = set()
    for i in items:
        hits = {i} if i in names else {t.name for t in tasks if i in t.name}
        if not hits:
            raise ValueError(f"`--tasks` item {i!r} matches no task; expected a name or part of "
                             f"one of {', '.join(t.name for t in tasks)}.")
        wanted |= hits
    return [t for t in tasks if t.name in wanted]


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``python -m agents.benchmark``."""
    args = build_parser().parse_args(argv)
    if args.render_only:
        src = Path(args.out) / "results.json"
        if not src.is_file():
            print(f"agents.benchmark: error: `--render-only` needs {src}, found none.", file=sys.stderr)
            return 2
        results = json.loads(src.read_text())
        timing_file = Path(args.out) / "timing.json"
        timing = json.loads(timing_file.read_text()) if timing_file.is_file() else None
        write_figures(Path(args.out), results)
        print(write_results_md(Path(args.out), results, timing))
        return 0
    try:
        episodes = v.integer_at_least("--episodes", args.episodes, 1)
        from gear_env.cli import output_dir

        output_dir("--out", args.out)
        every = suite_tasks(episodes) if args.suite else default_tasks(episodes=episodes)
        tasks = select_tasks(every, args.tasks)
        if args.list_tasks:
            print("\n".join(t.name for t in tasks))
            return 0
        agents = _split(args.agents)
        for a in agents:
            v.choice("--agents", a, (*ALGOS, *CLASSICAL))
        from gear_env.parallel import check_backend

        check_backend(args.backend, args.address, name="--backend")
        workers = None if args.workers is None else v.integer_at_least("--workers", args.workers, 1)
        res = run_benchmark(
            args.out, tasks=tasks, agents=agents,
            seeds=v.integer_at_least("--seeds", args.seeds, 1), budgets=parse_budget(args.budget),
            runs=args.runs, backend=args.backend, address=args.address, workers=workers,
            resume=args.resume, max_jobs=args.max_jobs, reps=args.reps,
            progress=not args.no_progress and sys.stderr.isatty(),
        )
    except ValueError as exc:
        print(f"agents.benchmark: error: {exc}", file=sys.stderr)
        return 2
    if res is not None:
        print(Path(args.out) / "RESULTS.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
