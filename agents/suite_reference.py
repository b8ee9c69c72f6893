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
``agents.jobs.DELAYED_FEEDBACK``), max-damping where the control is damping, and
OGY on the Fixed task only: OGY is designed per ω0 on the noise-free map (a design per
episode under an ω0 range or profile is minutes each) and needs the privileged
14-state, which only the Fixed task's full observation setting leaves meaningful.
static-detuning runs with its defaults (8 noise seeds, a grid of 20, ω0 rounded to
0.005); on the plant and sensing tasks it designs on the nominal model from the
observed ω0, as an engineer without the hidden parameters would. The whole run took
about 3 minutes on one core (10 episodes; the per-pair wall time is in the JSON).

``--markdown`` prints the README's suite table from the JSON (no evaluation).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

OUT = Path(__file__).resolve().parents[1] / "gear_env" / "suite_reference.json"
#: A test split no classical controller regularises in this fraction of episodes is "open".
OPEN_THRESHOLD = 0.8
#: Difficulty target: no-control and random at most this regular on every test split.
DIFFICULTY = 0.3
STATIC_OPTIONS: dict[str, Any] = {}  # the controller's defaults (see the module doc)


def controllers_of(split) -> dict[str, dict[str, Any]]:
    """The classical controllers evaluated on ``split`` and their options."""
    from agents.jobs import DELAYED_FEEDBACK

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
    from agents.controllers import EnvInfo, make_controller

    info = EnvInfo.from_env(env)
    if name == "ogy":
        return make_controller(name, info, env=env, **options)
    return make_controller(name, info, **options)


def evaluate_pair(split, name: str, options: dict[str, Any], episodes: int) -> dict[str, Any]:
    """One controller on one split: the JSON record."""
    import gymnasium as gym

    import gear_env  # noqa: F401  (registers the suite)
    from agents.evaluate import evaluate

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
    from gear_env.parallel import atomic_write_bytes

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
    from tqdm.auto import tqdm

    from gear_env import suite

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
    """The ``agents.feasibility`` cell that measured a v1 test split.

    Raises:
        ValueError: If the split's registered keywords are not those of a map cell (the
            reference would then not be the split's).
    """
    from agents import feasibility as fz

    kw = split.kwargs
    authority = kw.get("max_damping") if kw.get("control") == "damping" else kw["max_detuning"]
    a, var = float(authority), float(kw["variance"])
    # The map's task variants of this task ("Sensing", "Sensing-rate1", ...).
    for task in fz.TASKS:
        if task.split("-")[0] == split.task and fz.env_kwargs(task, a, var) == dict(kw):
            return fz.cell_key(split.model, task, a, var)
    raise ValueError(f"`split` {split.id} has keywords {kw!r}, which are not those of "
                     f"any feasibility cell of task {split.task!r}.")


def v1_block(feasibility: dict[str, Any]) -> dict[str, Any]:
    """The ``"v1"`` block of the reference JSON from the feasibility map's JSON.

    Per v1 test split: every controller's record of its cell, and the references
    ``no_control``, ``random``, ``best_constant`` (its regular fraction and action),
    ``ceiling`` (``Split.ceiling``) and ``ceiling_regular_fraction``, and whether the
    split meets issue 20's rules (``feasible``).

    Raises:
        ValueError: If a v1 test split's cell is missing or incomplete.
    """
    from agents import feasibility as fz
    from gear_env import suite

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
    return out


def write_v1(feasibility_path: Path, out: Path) -> dict[str, Any]:
    """Put the v1 block into ``out`` (the v0 entries are left as they are)."""
    from gear_env.parallel import atomic_write_bytes

    block = v1_block(json.loads(Path(feasibility_path).read_text()))
    data = json.loads(out.read_text()) if out.exists() else {"version": 0, "splits": {}}
    data["v1"] = block
    atomic_write_bytes(out, (json.dumps(data, indent=1, allow_nan=False) + "\n").encode())
    return block


def markdown_v1(data: dict[str, Any]) -> str:
    """The README's v1 suite table from the reference JSON's ``"v1"`` block."""
    from gear_env import suite

    block = data.get("v1") or {"references": {}, "episodes": "?"}
    lines = ["| id | model | varies | split | generalisation | no-control | random "
             "| best constant (a) | ceiling |",
             "|---|---|---|---|---|---|---|---|---|"]
    for s in suite.SPLITS_V1:
        r = block["references"].get(s.id)
        varies = s.varies.replace("|", "\\|")
        if r is None:
            cells = ("—", "—", "—", f"{s.ceiling} —")
        else:
            rnd = "—" if r["random"] is None else f"{r['random']:.2f}"
            bc = "—" if r["best_constant"] is None else (
                f"{r['best_constant']:.2f} ({r['best_constant_action']:g})")
            cells = (f"{r['no_control']:.2f}", rnd, bc,
                     f"{r['ceiling']} {r['ceiling_regular_fraction']:.2f}")
        lines.append(f"| `{s.id}` | {s.model} | {varies} | {s.split} | "
                     f"{s.generalisation or '—'} | " + " | ".join(cells) + " |")
    lines.append("")
    lines.append(f"Closed-loop regular fraction (λ < 0) over {block['episodes']} episodes from "
                 "each test split's eval seed (`python -m agents.feasibility`); train splits "
                 "are not measured (—).")
    return "\n".join(lines)


LEARNED = ("ppo", "sac", "td3", "a2c")


def best_trained(results: dict[str, Any] | None, split) -> str:
    """The best learned agent on a test split, as "ALGO value (K seeds)".

    Read from a benchmark ``results.json`` (``per_task``: means over training seeds);
    "—" where the split has no learned agent.
    """
    if not results or split.split == "train":
        return "—"
    entry = (results.get("per_task") or {}).get(f"{split.task}-{split.split}")
    if not entry:
        return "—"
    rows = [(a, m) for a, m in entry["agents"].items() if a in LEARNED]
    if not rows:
        return "—"
    a, m = max(rows, key=lambda r: r[1]["regular_fraction"])
    return f"{a.upper()} {m['regular_fraction']:.2f} ({len(m['scores'])} seeds)"


def markdown(data: dict[str, Any], results: dict[str, Any] | None = None) -> str:
    """The README's suite table (one row per split) from the reference JSON.

    The "best trained" column comes from a benchmark ``results.json`` when given.
    """
    from gear_env import suite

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
    p.add_argument("--episodes", type=int, default=10, help="episodes per split (default 10)")
    p.add_argument("--out", type=Path, default=OUT, help=f"output JSON (default {OUT})")
    p.add_argument("--resume", action="store_true", help="keep the pairs already in --out")
    p.add_argument("--splits", default=None, help="comma-separated suite ids (default all)")
    p.add_argument("--markdown", action="store_true",
                   help="print the README suite tables (v0, then v1) from --out and exit")
    p.add_argument("--v1-from", type=Path, default=None, metavar="FEASIBILITY.json",
                   help="write the v1 block of --out from agents.feasibility's JSON and exit")
    p.add_argument("--results", type=Path, default=None,
                   help="with --markdown: a benchmark results.json for the best-trained column")
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point; exits 2 with one line on bad input."""
    args = build_parser().parse_args(argv)
    try:
        if args.markdown:
            results = json.loads(args.results.read_text()) if args.results else None
            data = json.loads(Path(args.out).read_text())
            print(markdown(data, results))
            print()
            print(markdown_v1(data))
            return 0
        if args.v1_from:
            write_v1(args.v1_from, Path(args.out))
            return 0
        from gear_env import _validate as v
        from gear_env import suite

        episodes = v.integer_at_least("episodes", args.episodes, 1)
        only = None
        if args.splits:
            only = [suite.get(x.strip()).id for x in args.splits.split(",") if x.strip()]
        run(episodes, Path(args.out), args.resume, only)
    except (ValueError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
