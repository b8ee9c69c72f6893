"""Reference scores of the task suite: every classical controller on every split.

``python -m agents.suite_reference [--episodes 10] [--out gear_env/suite_reference.json]
[--resume] [--splits ID,...] [--markdown]``

Each (split, controller) pair is evaluated in the closed loop with
:func:`agents.evaluate.evaluate` over ``episodes`` episodes from the split's
``eval_seed`` and written to the JSON at once (atomically, so a killed run resumes with
``--resume`` where it stopped). Per split the file holds each controller's
``regular_fraction`` (closed-loop λ < 0), ``mean_lyapunov``, ``mean_effort``, the KPI
means and the wall time; per task and test split the normalisation references:
``no_control`` and the best classical controller. A test split on which no classical
controller reaches ``OPEN_THRESHOLD`` is labelled "open".

The controllers: no-control, random, static-detuning, delayed-feedback (the gains of
``DELAYED_FEEDBACK``), max-damping where the control is damping, and
OGY on the Fixed task only: OGY is designed per ω0 on the noise-free map (a design per
episode under an ω0 range or profile is minutes each) and needs the privileged
14-state, which only the Fixed task's full observation setting leaves meaningful.
static-detuning runs with its defaults (8 noise seeds, a grid of 20, ω0 rounded to
0.005); on the plant and sensing tasks it designs on the nominal model from the
observed ω0, as an engineer without the hidden parameters would. The whole run took
about 3 minutes on one core (10 episodes; the per-pair wall time is in the JSON).

``--markdown`` prints the suite tables of the README and docs/SUITE.md from the JSON (no evaluation).

Suite v1: ``--v1-from docs/results/feasibility.json`` writes the ``"v1"`` block from the
feasibility map (no-control, random, the constant grid, the privileged ceiling; 20
episodes). ``--v1-baselines [--baselines NAME,...] [--splits ID,...]`` then measures the
observation-only baselines (``V1_BASELINES``) on every v1 test split, 20 episodes from
its ``eval_seed``, each built as ``agents.evaluate --agent NAME`` builds it (the tuned
ones on the task's train split), and writes each record to ``v1.baselines`` as it
completes (atomically; a rerun skips the pairs already there) with the summary
``observation`` and ``best_observation`` in ``v1.references``. Neither step touches the
v0 entries, and the baselines step leaves the map's v1 numbers as they are.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
from tqdm.auto import tqdm

import gear_env  # noqa: F401  (registers the suite)
from agents.benchmark import feasibility as fz
from agents.controllers import CONTROLLER_READS, EnvInfo, make_controller
from agents.envs import ALGOS
from agents.evaluate import evaluate, parse_agent
from agents.learning.learned import kind_of
from gear_env import _validate as v
from gear_env import suite
from gear_env.parallel import atomic_write_bytes

#: Pyragas gain K and delay p per control mode: the best of the grid K ∈ {0.25 .. 4},
#: p ∈ {1 .. 4} on 5 tuning episodes (seeds 2,000,000 on) at ω0 = 1.2, variance 0.00522,
#: published in docs/results/results.json ("delayed_feedback" → "best") before this layout;
#: :func:`agents.benchmark.jobs.tune_delayed_feedback` reproduces the search.
DELAYED_FEEDBACK = {"frequency": {"gain": 0.5, "delay": 2}, "damping": {"gain": 0.25, "delay": 1}}

OUT = Path(__file__).resolve().parents[2] / "gear_env" / "suite_reference.json"
#: A test split no classical controller regularises in this fraction of episodes is "open".
OPEN_THRESHOLD = 0.8
#: Difficulty target: no-control and random at most this regular on every test split.
DIFFICULTY = 0.3
STATIC_OPTIONS: dict[str, Any] = {}  # the controller's defaults (see the module doc)


def controllers_of(split) -> dict[str, dict[str, Any]]:
    """The classical controllers evaluated on ``split`` and their options."""
    mode = split.kwargs.get("control", "frequency")
    out: dict[str, dict[str, Any]] = {
        "no-control": {},
        "random": {"seed": 0},
        "static-detuning": dict(STATIC_OPTIONS),
        "delayed-feedback": dict(DELAYED_FEEDBACK[mode]),
    }
    if mode in ("damping", "both"):
        out["max-damping"] = {}
    if split.task == "Fixed":
        out["ogy"] = {}
    return out


def _build(name: str, options: dict[str, Any], env):
    info = EnvInfo.from_env(env)
    if name == "ogy":
        return make_controller(name, info, env=env, **options)
    return make_controller(name, info, **options)


def evaluate_pair(split, name: str, options: dict[str, Any], episodes: int) -> dict[str, Any]:
    """One controller on one split: the JSON record."""
    env = gym.make(split.id)
    try:
        agent = _build(name, options, env)
        t0 = time.perf_counter()
        res = evaluate(agent, env=env, episodes=episodes, seed=split.eval_seed)
        seconds = time.perf_counter() - t0
    finally:
        env.close()
    return {
        "regular_fraction": res.regular_fraction,
        "mean_lyapunov": res.mean_lyapunov,
        "mean_effort": res.mean_effort,
        "mean_kpis": res.mean_kpis,
        "options": options,
        "seconds": round(seconds, 1),
    }


def references(data: dict[str, Any]) -> dict[str, Any]:
    """Per split: no-control's regular fraction and the best classical controller's."""
    out = {}
    for sid, ctl in data["splits"].items():
        if "no-control" not in ctl or sid.endswith("-v1"):
            continue
        best = max(ctl, key=lambda c: (ctl[c]["regular_fraction"], c == "no-control"))
        out[sid] = {
            "no_control": ctl["no-control"]["regular_fraction"],
            "random": ctl.get("random", {}).get("regular_fraction"),
            "best": best,
            "best_regular_fraction": ctl[best]["regular_fraction"],
            "open": ctl[best]["regular_fraction"] < OPEN_THRESHOLD,
        }
    return out


def _write(path: Path, data: dict[str, Any]) -> None:
    data["references"] = references(data)
    text = json.dumps(data, indent=1, allow_nan=False, sort_keys=False) + "\n"
    atomic_write_bytes(path, text.encode())


def _clean(x):
    """NaN (e.g. a KPI of a diverged run) → None, so the JSON stays valid."""
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def run(episodes: int, out: Path, resume: bool, only: list[str] | None) -> dict[str, Any]:
    """Evaluate every missing (split, controller) pair and write ``out`` after each."""
    data: dict[str, Any] = {"version": 0, "episodes": episodes, "splits": {}}
    if out.exists():
        old = json.loads(out.read_text())
        if "v1" in old:
            data["v1"] = old["v1"]  # the v1 block (python -m agents.feasibility) is kept
        if resume and old.get("episodes") == episodes and old.get("version") == 0:
            data = old
    pairs = [(s, n, o) for s in suite.SPLITS_V0 if only is None or s.id in only
             for n, o in controllers_of(s).items()
             if n not in data["splits"].get(s.id, {})]
    for split, name, options in tqdm(pairs, desc="suite reference"):
        rec = _clean(evaluate_pair(split, name, options, episodes))
        data["splits"].setdefault(split.id, {})[name] = rec
        _write(out, data)
    if not pairs:
        _write(out, data)
    return data


# ----------------------------------------------------------------------------------
# suite v1: the references come from the feasibility map's cells (20 episodes)
# ----------------------------------------------------------------------------------


def v1_cell(split) -> str:
    """The ``agents.benchmark.feasibility`` cell that measured a v1 test split.

    Raises:
        ValueError: If the split's registered keywords are not those of a map cell (the
            reference would then not be the split's).
    """
    kw = split.kwargs
    authority = kw.get("max_damping") if kw.get("control") == "damping" else kw["max_detuning"]
    a, var = float(authority), float(kw["variance"])
    # The map's task variants of this task ("Sensing", "Sensing-rate1", ...).
    for task in fz.TASKS:
        if task.split("-")[0] == split.task and fz.env_kwargs(task, a, var) == dict(kw):
            return fz.cell_key(split.model, task, a, var)
    raise ValueError(f"`split` {split.id} has keywords {kw!r}, which are not those of "
                     f"any feasibility cell of task {split.task!r}.")


def v1_block(feasibility: dict[str, Any],
             baselines: dict[str, Any] | None = None) -> dict[str, Any]:
    """The ``"v1"`` block of the reference JSON from the feasibility map's JSON.

    Per v1 test split: every controller's record of its cell, and the references
    ``no_control``, ``random``, ``best_constant`` (its regular fraction and action),
    ``ceiling`` (``Split.ceiling``) and ``ceiling_regular_fraction``, and whether the
    split meets issue 20's rules (``feasible``). ``baselines``, the observation-only
    baselines' records by split (``--v1-baselines``), are kept in the block as
    ``"baselines"`` and summarised in the references (:func:`v1_observation_references`).

    Raises:
        ValueError: If a v1 test split's cell is missing or incomplete.
    """
    out: dict[str, Any] = {"version": 1, "episodes": feasibility["episodes"],
                           "seed": feasibility["seed"], "splits": {}, "references": {}}
    for s in suite.SPLITS_V1:
        if s.split == "train":
            continue
        key = v1_cell(s)
        cell = feasibility["cells"].get(key)
        status = fz.verdict(cell or {}, fz.parse_key(key)[1])[0]
        if cell is None or status == "incomplete":
            raise ValueError(f"`feasibility` has no complete cell {key!r} for {s.id}; run "
                             f"python -m agents.feasibility --cell '{key}'.")
        consts = [(c["regular_fraction"], n) for n, c in cell.items()
                  if n.startswith("constant:") and isinstance(c, dict)]
        best_c, best_n = max(consts) if consts else (None, None)
        out["splits"][s.id] = {"cell": key, **cell}
        out["references"][s.id] = {
            "no_control": cell["no-control"]["regular_fraction"],
            "random": (cell.get("random") or {}).get("regular_fraction")
            if isinstance(cell.get("random"), dict) else None,
            "best_constant": best_c,
            "best_constant_action": None if best_n is None else float(best_n.split(":")[1]),
            "ceiling": s.ceiling,
            "ceiling_regular_fraction": cell[s.ceiling]["regular_fraction"],
            "feasible": status == "feasible",
        }
    out["baselines"] = dict(baselines or {})
    v1_observation_references(out)
    return out


def write_v1(feasibility_path: Path, out: Path) -> dict[str, Any]:
    """Put the v1 block into ``out`` (the v0 entries are left as they are).

    The observation-only baselines already measured (``--v1-baselines``) are kept.
    """
    data = json.loads(out.read_text()) if out.exists() else {"version": 0, "splits": {}}
    block = v1_block(json.loads(Path(feasibility_path).read_text()),
                     (data.get("v1") or {}).get("baselines"))
    data["v1"] = block
    _write_json(out, data)
    return block


def _write_json(path: Path, data: dict[str, Any]) -> None:
    atomic_write_bytes(path, (json.dumps(data, indent=1, allow_nan=False) + "\n").encode())


# ----------------------------------------------------------------------------------
# suite v1: the observation-only (non-privileged) classical baselines
# ----------------------------------------------------------------------------------

#: The observation-only baselines a learned v1 agent must beat (issue 20, item 5).
#: ``best-constant`` and ``ogy-delay`` tune on the task's train split (training seeds,
#: ``agents.controllers.tuning``); ``delayed-feedback`` runs v0's gains
#: (``DELAYED_FEEDBACK`` above) and ``extremum-seeking`` its defaults: neither tunes.
V1_BASELINES = ("best-constant", "ogy-delay", "delayed-feedback", "extremum-seeking")


def v1_baseline_options(split, name: str) -> dict[str, Any]:
    """The options of baseline ``name`` on ``split`` (the defaults but delayed feedback's)."""
    if name == "delayed-feedback":
        return dict(DELAYED_FEEDBACK[split.kwargs.get("control", "frequency")])
    return {}


def evaluate_v1_baseline(split, name: str, episodes: int) -> dict[str, Any]:
    """One observation-only baseline on one v1 test split: the JSON record.

    The agent is built as ``python -m agents.evaluate --agent NAME --env ID`` builds it
    (tuned on the train split where it tunes; its tuning time is in ``tune_seconds``),
    then judged in the closed loop over ``episodes`` episodes from the split's
    ``eval_seed``.
    """
    options = v1_baseline_options(split, name)
    env = gym.make(split.id)
    try:
        t0 = time.perf_counter()
        agent = parse_agent(name, env, **options)
        t1 = time.perf_counter()
        res = evaluate(agent, env=env, episodes=episodes, seed=split.eval_seed)
        t2 = time.perf_counter()
    finally:
        env.close()
    return _clean({
        "regular_fraction": res.regular_fraction,
        "mean_lyapunov": res.mean_lyapunov,
        "mean_effort": res.mean_effort,
        "mean_kpis": res.mean_kpis,
        "reads": CONTROLLER_READS[name],
        "options": options,
        "agent": agent.describe(),
        "episodes": episodes,
        "seed": split.eval_seed,
        "tune_seconds": round(t1 - t0, 1),
        "seconds": round(t2 - t1, 1),
    })


def v1_observation_references(block: dict[str, Any]) -> None:
    """Per v1 test split, put the baselines' regular fractions into ``references``.

    ``observation``: every measured baseline's regular fraction; ``best_observation``:
    the best of them (``{"name", "regular_fraction"}``, ties to the first of
    ``V1_BASELINES``), or None while none is measured.
    """
    for sid, ref in block["references"].items():
        recs = (block.get("baselines") or {}).get(sid, {})
        fr = {n: recs[n]["regular_fraction"] for n in V1_BASELINES if n in recs}
        ref["observation"] = fr
        if fr:
            best = max(fr, key=lambda n: (fr[n], -V1_BASELINES.index(n)))
            ref["best_observation"] = {"name": best, "regular_fraction": fr[best]}
        else:
            ref["best_observation"] = None


def run_v1_baselines(out: Path, episodes: int = 20, only: list[str] | None = None,
                     names: tuple[str, ...] = V1_BASELINES) -> dict[str, Any]:
    """Measure every missing (v1 test split, baseline) pair and write ``out`` after each.

    Resumable: the pairs already in ``out``'s ``v1.baselines`` with the same number of
    episodes are skipped. The v0 entries and the v1 cells' numbers are left as they are.

    Raises:
        ValueError: If ``out`` has no v1 block (``--v1-from`` writes it).
    """
    data = json.loads(out.read_text()) if out.exists() else {}
    block = data.get("v1")
    if not block:
        raise ValueError(f"`--out` {out} has no v1 block; write it first with --v1-from.")
    base = block.setdefault("baselines", {})
    # The cheap ones first (no tuning), so a short run leaves whole columns.
    order = sorted(names, key=lambda n: (n in ("best-constant", "ogy-delay"), n))
    todo = [(s, n) for n in order for s in suite.SPLITS_V1 if s.id in block["references"]
            and (only is None or s.id in only)
            if (base.get(s.id, {}).get(n) or {}).get("episodes") != episodes]
    for split, name in todo:
        t0 = time.perf_counter()
        rec = evaluate_v1_baseline(split, name, episodes)
        print(f"{split.id} {name}: regular {rec['regular_fraction']:.2f} "
              f"({time.perf_counter() - t0:.0f} s)", file=sys.stderr, flush=True)
        data = json.loads(out.read_text())  # re-read: only this block's entries change
        block = data["v1"]
        block.setdefault("baselines", {}).setdefault(split.id, {})[name] = rec
        v1_observation_references(block)
        _write_json(out, data)
    v1_observation_references(block)
    _write_json(out, data)
    return block


def markdown_v1(data: dict[str, Any], results: Any = None) -> str:
    """The README's v1 suite table from the reference JSON's ``"v1"`` block.

    Each named controller carries what it reads (``CONTROLLER_READS``). The "best
    trained" column comes from benchmark ``results.json`` dictionaries when given
    (:func:`best_trained`); a split no learned agent ran on says "not trained yet".
    """
    block = data.get("v1") or {"references": {}, "episodes": "?"}
    base_eps = sorted({r.get("episodes") for recs in (block.get("baselines") or {}).values()
                       for r in recs.values()} - {None})
    lines = ["| id | model | varies | split | generalisation | no-control | random "
             "| best constant (a) | best non-privileged classical | privileged ceiling "
             "| best trained |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for s in suite.SPLITS_V1:
        r = block["references"].get(s.id)
        varies = s.varies.replace("|", "\\|")
        if r is None:
            cells = ("—", "—", "—", "—", f"`{s.ceiling}` —", "—")
        else:
            rnd = "—" if r["random"] is None else f"{r['random']:.2f}"
            bc = "—" if r["best_constant"] is None else (
                f"{r['best_constant']:.2f} ({r['best_constant_action']:g})")
            bo = r.get("best_observation")
            if not bo:
                obs = "not measured"
            elif bo["regular_fraction"] == 0.0 and len(r["observation"]) > 1:
                obs = f"0.00 (all {len(r['observation'])})"  # no single best to name
            else:
                obs = f"`{bo['name']}` {bo['regular_fraction']:.2f}"
            cells = (f"{r['no_control']:.2f}", rnd, bc, obs,
                     f"`{r['ceiling']}` {r['ceiling_regular_fraction']:.2f}",
                     best_trained(results, s, empty="not trained yet"))
        lines.append(f"| `{s.id}` | {s.model} | {varies} | {s.split} | "
                     f"{s.generalisation or '—'} | " + " | ".join(cells) + " |")
    named = dict.fromkeys(["best-constant", *V1_BASELINES,
                           *(s.ceiling for s in suite.SPLITS_V1 if s.ceiling)])
    reads = "; ".join(f"`{n}` reads {CONTROLLER_READS[n]}" for n in named)
    lines.append("")
    lines.append(f"Closed-loop regular fraction (λ < 0) over {block['episodes']} episodes from "
                 "each test split's eval seed: no-control, random, the constants and the "
                 "ceiling from `python -m agents.feasibility`; the non-privileged classical "
                 f"column is the best of {', '.join(f'`{n}`' for n in V1_BASELINES)} "
                 f"({'/'.join(map(str, base_eps)) or '?'} episodes, "
                 "`python -m agents.suite_reference --v1-baselines`; `best-constant` and "
                 "`ogy-delay` tune on the train split). Train splits are not measured (—). "
                 f"What each reads: {reads}.")
    return "\n".join(lines)


def markdown_v1_baselines(data: dict[str, Any]) -> str:
    """Every observation-only baseline on every v1 test split (docs/SUITE.md's table)."""
    block = data.get("v1") or {}
    base = block.get("baselines") or {}
    lines = ["| test split | " + " | ".join(f"`{n}`" for n in V1_BASELINES) + " |",
             "|---|" + "---|" * len(V1_BASELINES)]
    for s in suite.SPLITS_V1:
        if s.id not in (block.get("references") or {}):
            continue
        recs = base.get(s.id, {})
        cells = []
        for n in V1_BASELINES:
            rec = recs.get(n)
            if rec is None:
                cells.append("not measured")
                continue
            extra = ""
            if n == "best-constant":
                extra = f" (a = {', '.join(f'{a:g}' for a in rec['agent']['action'])})"
            elif n == "ogy-delay":
                ag = rec["agent"]
                extra = (f" (period {ag['period']})" if "period" in ag
                         else " (no orbit found)")
            cells.append(f"{rec['regular_fraction']:.2f}{extra}")
        lines.append(f"| `{s.id}` | " + " | ".join(cells) + " |")
    return "\n".join(lines)


LEARNED = ALGOS


def best_trained(results: Any, split, empty: str = "—") -> str:
    """The best learned agent on a test split: "`agent` value (K seeds, kind)".

    Read from benchmark ``results.json`` dictionaries (one, or a list: v0's, v1's and any
    other run of v1's splits), the task whose ``test_env_id`` is the split's (``per_task``:
    means over training seeds); the highest mean regular fraction over all of them wins
    (the first listed on a tie). The kind is what the agent read in training
    (``results.json`` → ``learned``, :func:`agents.learning.learned.kind_of`). ``empty``
    where no learned agent ran on the split.
    """
    if split.split == "train":
        return "—"
    best = None
    for res in ([results] if isinstance(results, Mapping) else list(results or ())):
        task = next((t["name"] for t in res.get("tasks", ()) if t.get("test_env_id") == split.id), None)
        entry = (res.get("per_task") or {}).get(task)
        for a, m in (entry or {}).get("agents", {}).items():
            if a in LEARNED and (best is None or m["regular_fraction"] > best[1]["regular_fraction"]):
                best = (a, m, (res.get("learned") or {}).get(a))
    if best is None:
        return empty
    a, m, record = best
    kind = f", {kind_of(record)}" if record else ""
    return f"`{a}` {m['regular_fraction']:.2f} ({len(m['scores'])} seeds{kind})"


def markdown(data: dict[str, Any], results: dict[str, Any] | None = None) -> str:
    """The v0 suite table of docs/SUITE.md (one row per split) from the reference JSON.

    The "best trained" column comes from a benchmark ``results.json`` when given.
    """
    refs = data.get("references") or references(data)
    lines = [
        "| id | varies | split | no-control | random | best classical | best trained |",
        "|---|---|---|---|---|---|---|",
    ]
    for s in suite.SPLITS_V0:
        r = refs.get(s.id)
        if r is None:
            cells = ("—", "—", "—")
        else:
            best = f"{r['best']} {r['best_regular_fraction']:.1f}"
            if r["open"] and s.split != "train":
                best += " (open)"
            rnd = "—" if r["random"] is None else f"{r['random']:.1f}"
            cells = (f"{r['no_control']:.1f}", rnd, best)
        varies = s.varies.replace("|", "\\|")  # a literal bar inside a table cell
        lines.append(f"| `{s.id}` | {varies} | {s.split} | {cells[0]} | {cells[1]} | "
                     f"{cells[2]} | {best_trained(results, s)} |")
    n = data.get("episodes", "?")
    lines.append("")
    lines.append(f"Closed-loop regular fraction (λ < 0) over {n} episodes from each split's "
                 f"eval seed; \"open\": no classical controller reaches {OPEN_THRESHOLD}.")
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    """The command line."""
    p = argparse.ArgumentParser(
        prog="python -m agents.suite_reference",
        description="Evaluate the classical controllers on every suite split and write "
                    "the reference JSON (regular fraction, closed-loop λ, effort, KPIs).",
    )
    p.add_argument("--episodes", type=int, default=None,
                   help="episodes per split (default 10; 20 with --v1-baselines)")
    p.add_argument("--out", type=Path, default=OUT, help=f"output JSON (default {OUT})")
    p.add_argument("--resume", action="store_true", help="keep the pairs already in --out")
    p.add_argument("--splits", default=None, help="comma-separated suite ids (default all)")
    p.add_argument("--markdown", action="store_true",
                   help="print the suite tables of README.md and docs/SUITE.md (v0, then v1) "
                        "from --out and exit")
    p.add_argument("--v1-from", type=Path, default=None, metavar="FEASIBILITY.json",
                   help="write the v1 block of --out from agents.benchmark.feasibility's JSON and exit")
    p.add_argument("--v1-baselines", action="store_true",
                   help="measure the observation-only baselines on every v1 test split "
                        "(resumable; --episodes, default 20 here, and --splits apply) and "
                        "write them into --out's v1 block")
    p.add_argument("--baselines", default=None, metavar="NAME,...",
                   help="with --v1-baselines: only these of "
                        f"{', '.join(V1_BASELINES)} (default all)")
    p.add_argument("--results", type=Path, action="append", default=None,
                   help="with --markdown: a benchmark results.json for the best-trained column "
                   "(repeat it for v0's and v1's)")
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point; exits 2 with one line on bad input."""
    args = build_parser().parse_args(argv)
    try:
        if args.markdown:
            results = [json.loads(f.read_text()) for f in args.results or ()]
            data = json.loads(Path(args.out).read_text())
            print(markdown(data, results))
            print()
            print(markdown_v1(data, results))
            print()
            print(markdown_v1_baselines(data))
            return 0
        if args.v1_from:
            write_v1(args.v1_from, Path(args.out))
            return 0

        default = 20 if args.v1_baselines else 10
        episodes = v.integer_at_least("episodes", default if args.episodes is None
                                      else args.episodes, 1)
        only = None
        if args.splits:
            only = [suite.get(x.strip()).id for x in args.splits.split(",") if x.strip()]
        if args.v1_baselines:
            names = V1_BASELINES
            if args.baselines:
                names = tuple(v.choice("--baselines", x.strip(), V1_BASELINES)
                              for x in args.baselines.split(",") if x.strip())
            run_v1_baselines(Path(args.out), episodes, only, names)
            return 0
        run(episodes, Path(args.out), args.resume, only)
    except (ValueError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
