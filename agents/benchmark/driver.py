"""The published results: ``python -m agents.benchmark --out docs/results``.

Every (task, agent, run) triple is one job on the job layer (:mod:`gear_env.parallel`,
local processes by default, Ray with ``--backend ray [--address auto]``):

- a learned agent (PPO, SAC, TD3, A2C; RecurrentPPO as ``ppo_lstm`` with the extra
  ``gear-env[recurrent]``, not in the default agents) is trained on the task's *train* env with
  training seed ``run`` and its budget, then evaluated on the task's *test* env on the
  held-out seeds ``task.eval_seed .. + episodes − 1``;
- a classical controller (``agents.controllers``) is not trained; run r is evaluated on
  the seeds ``task.eval_seed + r · episodes ..`` (run 0 sees the learned agents' seeds).

Each job writes ``OUT/jobs/<task>__<agent>__<run>.json`` atomically (tmp + ``os.replace``);
``--resume`` skips the jobs whose file exists with the same specification, so a killed
run continues where it stopped and ends with the same ``results.json``. Where a job file
is missing (``jobs/`` is git-ignored) but ``OUT/results.json`` published that job, it is
restored from there, so a published grid gains seeds or agents without rerunning it.
When every job is done, the runs are scored per task (:attr:`Task.normalize`), aggregated with rliable
(:mod:`agents.benchmark.stats`) and written::

    OUT/results.json        "aggregate", per-run score arrays ("runs"), per-task metrics, jobs
    OUT/timing.json         per-job wall times, machine (kept apart: results.json is reproducible)
    OUT/RESULTS.md          tables and figures
    OUT/aggregate.png, OUT/profiles.png, OUT/improvement.png

Tasks are data (:class:`Task`); :func:`default_tasks` is today's env configurations
(2 control modes × (3 ω0 × 3 variances + the run-up)). A registered suite plugs in by
passing its own list of :class:`Task` to :func:`run_benchmark`.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from agents.benchmark.jobs import (
    CLASSICAL,
    DEFAULT_EPISODES,
    DEFAULT_SEEDS,
    DEFAULT_VERSION,
    Task,
    _load_done,
    _load_published,
    _spec_hash,
    _write_json,
    default_budget,
    default_tasks,
    job_key,
    job_specs,
    parse_budget,
    run_job,
    suite_tasks,
)
from agents.benchmark.report import aggregate_results, with_learned, write_figures, write_results_md
from agents.envs import ALGOS, CORE_ALGOS
from agents.learning.training import check_algo_available
from gear_env import _validate as v
from gear_env import parallel
from gear_env.cli import output_dir
from gear_env.parallel import check_backend

# ----------------------------------------------------------------------------- driver


def run_benchmark(
    out: str | Path,
    *,
    tasks: Sequence[Task] | None = None,
    agents: Sequence[str] = (*CORE_ALGOS, *CLASSICAL),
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
    curves: bool = True,
) -> dict[str, Any] | None:
    """Run every job (or the missing ones), then score, aggregate and write the page.

    Args:
        out: Results directory (jobs/, results.json, timing.json, RESULTS.md, figures).
        tasks: The tasks; default :func:`default_tasks`.
        agents: Learned (``ALGOS``) and classical (``CLASSICAL``) agents; the default
            leaves out the algorithms of optional extras (``ppo_lstm``).
        seeds: Runs per (task, agent): training seeds 0..K−1, or evaluation-seed blocks.
        budgets: Training steps per algorithm; default each yml's ``n_timesteps``.
        runs: Directory of the trained models.
        backend: ``"local"`` or ``"ray"``.
        address: Ray cluster (``"auto"``, ``"HOST:PORT"``).
        workers: Local processes (default all CPUs).
        resume: Keep the finished jobs in ``out/jobs``, and those ``out/results.json``
            published whose job files are gone.
        max_jobs: Run at most this many missing jobs, then stop (a slice of the grid).
        reps: Bootstrap replicates.
        progress: Progress bar over the jobs.
        curves: Evaluate every learned run's checkpoints (the learning curves); with
            False only the final models (about a quarter of a PPO job's time less).

    Returns:
        The results dictionary, or ``None`` if jobs remain (``max_jobs``).
    """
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

    for a in learned:  # a missing extra fails here, not in every job
        check_algo_available(a)
    budgets = {a: int((budgets or {}).get(a) or default_budget(a)) for a in learned}
    specs = job_specs(tasks, agents, seeds, budgets, runs, curves=curves)
    jobs_dir = out / "jobs"
    done = _load_done(jobs_dir, specs) if resume else {}
    if resume:  # a published grid whose job files are gone (git-ignored) extends, not reruns
        restored = _load_published(out, specs, skip=done)
        for i, rec in restored.items():
            _write_json(jobs_dir / f"{job_key(specs[i])}.json", rec)
        done.update(restored)
        if restored:
            print(f"[benchmark] restored {len(restored)} jobs from {out / 'results.json'}",
                  file=sys.stderr, flush=True)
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
        _log_call(out, time.perf_counter() - t0, len(todo), backend, workers, resume)
        print(f"[benchmark] {len(done)} of {len(specs)} jobs done; rerun with --resume to continue",
              file=sys.stderr)
        return None
    records = [done[i] for i in range(len(specs))]
    results = aggregate_results(tasks, records, seeds=seeds, budgets=budgets, reps=reps)
    out.mkdir(parents=True, exist_ok=True)
    _write_json(out / "results.json", results)
    wall = time.perf_counter() - t0  # this call's jobs and its scoring
    calls = _log_call(out, wall, len(todo), backend, workers, resume)
    timing = {"wall_seconds_this_call": round(wall, 1),
              "wall_seconds_all_calls": round(sum(c["wall_seconds"] for c in calls), 1),
              "calls": calls, "backend": backend, "jobs": {job_key(r): r["seconds"] for r in records},
              "machine": {"python": platform.python_version(), "cpus": parallel.default_workers(),
                          "platform": platform.platform()}}
    _write_json(out / "timing.json", timing)
    write_figures(out, results)
    write_results_md(out, results, timing)
    return results


def _log_call(out: Path, seconds: float, n_jobs: int, backend: str, workers: int | None,
              resume: bool) -> list[dict[str, Any]]:
    """Append this call (its jobs' wall time) to ``out/calls.json``; return every call.

    A grid run in slices (``--max-jobs``) or resumed after a kill is several calls:
    ``timing.json`` sums them, so its wall time is the whole grid's, not the last call's.
    A call without ``resume`` reruns every job and starts the list again.
    """
    path = out / "calls.json"
    calls = json.loads(path.read_text()) if resume and path.is_file() else []
    calls.append({"finished": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "wall_seconds": round(seconds, 1),
                  "jobs_run": n_jobs, "backend": backend, "workers": workers})
    out.mkdir(parents=True, exist_ok=True)
    _write_json(path, calls)
    return calls


def _split(text: str | None) -> list[str]:
    return [x.strip() for x in (text or "").split(",") if x.strip()]


def build_parser():
    """The ``python -m agents.benchmark`` parser."""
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
    p.add_argument("--version", type=int, default=DEFAULT_VERSION,
                   help=f"suite version with --suite: 1 (small authority, default "
                   f"{DEFAULT_VERSION}) or 0 (the large-authority tier)")
    p.add_argument("--tasks", default=None,
                   help="comma-separated task names or substrings (default: all; see --list-tasks)")
    p.add_argument("--agents", default=",".join((*CORE_ALGOS, *CLASSICAL)),
                   help="comma-separated agents (the classical references are always run; "
                   "ppo_lstm, RecurrentPPO, needs the extra gear-env[recurrent])")
    p.add_argument("--seeds", type=int, default=DEFAULT_SEEDS,
                   help=f"runs per (task, agent) (default {DEFAULT_SEEDS})")
    p.add_argument("--episodes", type=int, default=DEFAULT_EPISODES,
                   help=f"evaluation episodes per run (default {DEFAULT_EPISODES})")
    p.add_argument("--budget", default=None,
                   help="training steps per algorithm, e.g. ppo=200000,sac=50000 (default: the yml's)")
    p.add_argument("--curves", action=argparse.BooleanOptionalAction, default=True,
                   help="evaluate each learned run's log-spaced checkpoints, the learning curves "
                   "(default); --no-curves evaluates only the final models")
    p.add_argument("--backend", default="local", help="local (processes, default) or ray")
    p.add_argument("--address", default=None, help="Ray cluster: auto or HOST:PORT (default: a local Ray)")
    p.add_argument("--workers", type=int, default=None, help="local processes (default: all CPUs)")
    p.add_argument("--resume", action="store_true",
                   help="skip the jobs already in OUT/jobs or published in OUT/results.json")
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
        if "learned" not in results:  # pages published before the records (issue 27)
            results = with_learned(results)
            _write_json(src, results)
        timing_file = Path(args.out) / "timing.json"
        timing = json.loads(timing_file.read_text()) if timing_file.is_file() else None
        write_figures(Path(args.out), results)
        print(write_results_md(Path(args.out), results, timing))
        return 0
    try:
        episodes = v.integer_at_least("--episodes", args.episodes, 1)

        output_dir("--out", args.out)
        version = v.choice("--version", args.version, (0, 1))
        every = suite_tasks(episodes, version) if args.suite else default_tasks(episodes=episodes)
        tasks = select_tasks(every, args.tasks)
        if args.list_tasks:
            print("\n".join(t.name for t in tasks))
            return 0
        agents = _split(args.agents)
        for a in agents:
            v.choice("--agents", a, (*ALGOS, *CLASSICAL))

        check_backend(args.backend, args.address, name="--backend")
        workers = None if args.workers is None else v.integer_at_least("--workers", args.workers, 1)
        res = run_benchmark(
            args.out, tasks=tasks, agents=agents,
            seeds=v.integer_at_least("--seeds", args.seeds, 1), budgets=parse_budget(args.budget),
            runs=args.runs, backend=args.backend, address=args.address, workers=workers,
            resume=args.resume, max_jobs=args.max_jobs, reps=args.reps,
            progress=not args.no_progress and sys.stderr.isatty(), curves=args.curves,
        )
    except ValueError as exc:
        print(f"agents.benchmark: error: {exc}", file=sys.stderr)
        return 2
    if res is not None:
        print(Path(args.out) / "RESULTS.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
