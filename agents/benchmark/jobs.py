"""The benchmark's grid of jobs and how one job runs.

Tasks are data (:class:`Task`, with its score normaliser); :func:`default_tasks` and
:func:`suite_tasks` list them, :func:`job_specs` expands tasks × agents × runs into job
specifications and :func:`run_job` runs one (train a learned agent and evaluate it, or
evaluate a classical controller). Job files are written atomically and found again on
``--resume`` (:func:`job_key`, ``_load_done``). The driver is :mod:`agents.benchmark`,
the report :mod:`agents.benchmark.report`.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import re
import shutil
import time
from collections.abc import Callable, Collection, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from agents.benchmark.curves import checkpoints, curve_callback, log_budgets
from agents.benchmark.suite_reference import DELAYED_FEEDBACK, V1_BASELINES
from agents.controllers import EnvInfo, make_controller
from agents.envs import ALGOS, DEFAULT_ENV_ID, HELD_OUT_SEED, make_env
from agents.evaluate import TUNED_ON_TRAIN, SB3Agent, evaluate, parse_agent
from agents.learning.zoo import HYPERPARAMS_DIR, load_hyperparams
from agents.teaching import train_agent
from gear_env import _validate as v
from gear_env import suite
from gear_env.parallel import atomic_write_bytes

MODES = ("frequency", "damping")
OMEGAS = (0.64, 1.2, "chaotic")
VARIANCES = (0.0, 0.000522, 0.00522)  # the paper's levels (MODEL.md)
CLASSICAL = ("no-control", "random", "static-detuning", "max-damping", "delayed-feedback",
             "best-constant", "ogy-delay", "extremum-seeking", "ogy-saturated", "lqr")
#: The suite version the benchmark runs by default (``--version``).
DEFAULT_VERSION = 1
#: The first budget of a learned run's learning curve (then ×3, ×10, ... up to the budget).
CURVE_FIRST = 10_000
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


def suite_tasks(episodes: int = DEFAULT_EPISODES, version: int = DEFAULT_VERSION) -> list[Task]:
    """The registered suite (``gear_env.suite``) of ``version`` as tasks: one per test split.

    Each task trains on the suite task's train id and tests on one of its test ids, from
    that split's ``eval_seed``; the registered defaults *are* the configuration, so
    both kwargs are empty. Runs are scored by :func:`suite_score`: the suite's
    ``normalized_score`` of the test split, clipped to ``SCORE_CLIP``. In v1, 0 is no
    control and 1 the split's privileged ceiling (``Split.ceiling``); the references run
    beside the learned agents are no-control, random, the observation-only baselines
    ``agents.benchmark.suite_reference.V1_BASELINES`` and that ceiling. In v0, 1 is the best classical
    controller of ``gear_env/suite_reference.json``; the references are no-control,
    random, static-detuning, the same observation-only baselines (so that a learned agent
    meets the best constant, which regularises most v0 splits) and, on Damping,
    max-damping.
    """
    version = v.choice("version", version, (0, 1))
    tasks = []
    for name in (suite.TASKS_V1 if version == 1 else suite.TASKS):
        splits = suite.splits_of(name, version)
        train = next(s for s in splits if s.split == "train")
        for test in (s for s in splits if s.split != "train"):
            mode = test.kwargs.get("control", "frequency")
            if version == 1:
                ctl = ("no-control", "random", *V1_BASELINES, test.ceiling)
            else:
                # v0's own best classical (static-detuning, privileged: it reads the
                # model's chaos map) beside the same observation-only baselines as v1.
                ctl = ("no-control", "random", "static-detuning", *V1_BASELINES)
                if mode == "damping":
                    ctl = (*ctl, "max-damping")
            label = test.id.split("/")[-1] if version == 1 else f"{name}-{test.split}"
            tasks.append(Task(label, train.id, {}, test.id, {},
                              eval_seed=test.eval_seed, episodes=episodes,
                              normalize=suite_score(test.id),
                              controller_options={"delayed-feedback": dict(DELAYED_FEEDBACK[mode])},
                              controllers=ctl))
    return tasks


def default_budget(algo: str, env_id: str | None = None) -> int:
    """``n_timesteps`` of ``agents/learning/hyperparams/<algo>.yml`` for ``env_id``.

    Without ``env_id``: the entry of ``gear_env/HelicalGear-v0``, or, for a yml that has
    only suite entries (the imitation agents'), the first of them (one entry serves the
    suite, so they share the budget).
    """
    if env_id is not None:
        return int(float(load_hyperparams(algo, env_id)["n_timesteps"]))
    with open(HYPERPARAMS_DIR / f"{algo}.yml") as fh:
        ids = list(yaml.safe_load(fh) or {})
    first = DEFAULT_ENV_ID if DEFAULT_ENV_ID in ids or not ids else ids[0]
    return int(float(load_hyperparams(algo, first)["n_timesteps"]))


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


def curve_budgets(budget: int) -> tuple[int, ...]:
    """The env-steps of a learned run's curve: its checkpoints (from ``CURVE_FIRST``), then the budget."""
    return log_budgets(budget, first=min(CURVE_FIRST, budget))


def run_job(*, task: str, agent: str, run: int, kind: str, train_env_id: str,
            train_kwargs: Mapping[str, Any], test_env_id: str, test_kwargs: Mapping[str, Any],
            eval_seed: int, episodes: int, budget: int | None, options: Mapping[str, Any],
            run_dir: str | None, curves: bool = True) -> dict[str, Any]:
    """One job: train (learned agents) and evaluate on the test env's held-out seeds.

    A learned agent saves a checkpoint at each log-spaced budget below ``budget``
    (:func:`agents.benchmark.curves.log_budgets` from ``CURVE_FIRST``); each checkpoint and the
    final model are evaluated in the closed loop on the same held-out seeds, which makes
    the run's learning curve. With ``curves=False`` only the final model is (the curve
    is its one point). Classical controllers are built by
    :func:`agents.evaluate.parse_agent`, so the privileged ones get the env they read.

    Returns:
        ``{"metrics": evaluate(...).to_dict(), "train": {...} or None, "curve": [{"steps",
        <scalar metrics>}, ...] or None (learned agents; the last point is the final
        model), "seconds": {"train", "evaluate"}}``.
    """
    t0 = time.perf_counter()
    train_info = None
    curve: list[dict[str, Any]] = []
    env = make_env(test_env_id, dict(test_kwargs))
    if kind == "learned":
        out = Path(run_dir)
        if out.exists():
            shutil.rmtree(out)  # a run killed mid-training restarts from scratch: same result
        marks = curve_budgets(budget)[:-1] if curves else []
        res = train_agent(agent, env_id=train_env_id, env_kwargs=dict(train_kwargs), out=out, seed=run,
                    timesteps=budget, progress_bar=False, tensorboard=False,
                    extra_callbacks=[curve_callback(marks, out / "curve")] if marks else None)
        train_info = {"steps": int(res.num_timesteps), "dir": str(out)}
        policy = SB3Agent(out)
        first = eval_seed
        t1 = time.perf_counter()
        # The learning curve: every checkpoint on the same held-out seeds as the final model.
        for steps, path in checkpoints(out):
            if steps >= res.num_timesteps:
                continue  # the final model is the curve's last point
            r = evaluate(SB3Agent(path), env=env, episodes=episodes, seed=first)
            curve.append({"steps": steps, **_finite(_metrics(r))})
    else:
        opts = dict(options)
        if agent == "random":
            opts.setdefault("seed", run)
        if agent in TUNED_ON_TRAIN:  # observation-only baselines tune on the task's train split
            opts.setdefault("train_env_id", train_env_id)
            opts.setdefault("train_env_kwargs", dict(train_kwargs))
        # parse_agent gives the privileged controllers (ogy, lqr, ...) the env they read
        policy = parse_agent(agent, env, **opts)
        first = eval_seed + run * episodes
        t1 = time.perf_counter()
    result = evaluate(policy, env=env, episodes=episodes, seed=first)
    env.close()
    metrics = _finite(result.to_dict())
    if kind == "learned":
        curve.append({"steps": train_info["steps"], **_finite(_metrics(result))})
    t_train = (t1 - t0) if kind == "learned" else 0.0
    return {"metrics": metrics, "train": train_info, "curve": curve or None,
            "seconds": {"train": round(t_train, 3),
                        "evaluate": round(time.perf_counter() - t0 - t_train, 3)}}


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
              budgets: Mapping[str, int], runs_dir: Path,
              curves: bool = True) -> list[dict[str, Any]]:
    """Every (task, agent, run) job as the keyword arguments of :func:`run_job`.

    The classical references of each task (its ``controllers``) are always included:
    the score needs them. ``curves=False`` (learned jobs evaluate only their final
    model) enters a learned spec as ``"curves": False``; the default leaves the key out,
    so the specs, and the hashes ``--resume`` matches, of runs with curves stay as they were.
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
                if kind == "learned" and not curves:
                    specs[-1]["curves"] = False
    return specs


def job_key(spec: Mapping[str, Any]) -> str:
    """The job's file stem: ``<task>__<agent>__<run>``."""
    return f"{spec['task']}__{spec['agent']}__{spec['run']}"


def _spec_hash(spec: Mapping[str, Any]) -> str:
    return hashlib.sha256(json.dumps(spec, sort_keys=True, default=str).encode()).hexdigest()[:16]


def _write_json(path: Path, obj: Any) -> None:
    atomic_write_bytes(path, (json.dumps(obj, indent=1, allow_nan=False) + "\n").encode())


#: The spec fields a published task records, compared before one of its jobs is restored.
_TASK_FIELDS = ("train_env_id", "train_kwargs", "test_env_id", "test_kwargs", "eval_seed", "episodes")


def _load_published(out: Path, specs: Sequence[Mapping[str, Any]],
                    skip: Collection[int] = ()) -> dict[int, dict[str, Any]]:
    """The jobs of a published ``out/results.json`` as job records, by spec index.

    ``out/jobs`` is git-ignored, so a published grid's job files are gone in a fresh
    checkout; ``results.json`` still holds every job's metrics (``jobs``), every learned
    run's curve (``curves.runs``) and ``timing.json`` its seconds. A job is restored when
    its task was published with the same envs, seeds and episodes and, for a learned
    agent, the same budget and (with curves) a published curve of every checkpoint; any
    other job is left to run. So ``--resume --seeds 10`` on a published 5-seed grid runs only seeds 5-9.
    """
    path = out / "results.json"
    if not path.is_file():
        return {}
    try:
        pub = json.loads(path.read_text())
        timing = json.loads((out / "timing.json").read_text()) if (out / "timing.json").is_file() else {}
    except json.JSONDecodeError:
        return {}
    tasks = {t.get("name"): t for t in pub.get("tasks", [])}
    budgets = pub.get("budgets", {})
    jobs = {(j["task"], j["agent"], j["run"]): j for j in pub.get("jobs", [])}
    runs = pub.get("curves", {}).get("runs", [])
    curves = {(c["task"], c["algo"], c["seed"]): c["points"] for c in runs}
    seconds = timing.get("jobs", {})
    restored = {}
    for i, s in enumerate(specs):
        key = (s["task"], s["agent"], s["run"])
        t, j = tasks.get(s["task"]), jobs.get(key)
        if i in skip or t is None or j is None or any(t.get(f) != s[f] for f in _TASK_FIELDS):
            continue
        curve = None
        if s["kind"] == "learned":
            points = curves.get(key)
            if budgets.get(s["agent"]) != s["budget"] or points is None or not j.get("train"):
                continue
            if s.get("curves", True) is False:
                points = points[-1:]  # a run without curves keeps only its final model
            elif len(points) != len(curve_budgets(s["budget"])):
                continue  # published without its curve (--no-curves): this spec wants one
            curve = [{k: x for k, x in p.items() if k != "score"} for p in points]
        restored[i] = {"spec_hash": _spec_hash(s), **s, "metrics": j["metrics"],
                       "train": j.get("train"), "curve": curve,
                       "seconds": seconds.get(job_key(s), {"train": 0.0, "evaluate": 0.0}),
                       "restored_from": str(path)}
    return restored


def _load_done(jobs_dir: Path, specs: Sequence[Mapping[str, Any]]) -> dict[int, dict[str, Any]]:
    done = {}
    for i, s in enumerate(specs):
        f = jobs_dir / f"{job_key(s)}.json"
        if f.is_file():
            try:
                rec = json.loads(f.read_text())
            except json.JSONDecodeError:
                continue  # cannot happen with atomic writes; recompute if it does
            # The runs directory says where the model was kept, not what it scored: a job
            # trained under another --runs is the same job.
            if rec.get("spec_hash") == _spec_hash({**s, "run_dir": rec.get("run_dir")}):
                done[i] = rec
    return done
