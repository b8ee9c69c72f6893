"""The feasibility map that picks suite v1's authority and noise (issue 20).

    python -m agents.feasibility [--plan fixed|tasks|printed|all] [--cell KEY ...]
        [--episodes 20] [--out docs/results/feasibility.json] [--report]

For each cell, model (``default``, ``printed``) × task × authority (``max_detuning``;
``max_damping`` for Damping) × noise variance, every controller is scored closed loop
with ``agents.evaluate``'s judge (``regular_fraction``: closed-loop λ < 0) over
``--episodes`` episodes from the candidate test split's eval seed
(``gear_env.suite.TEST_SEED``), reset from the env's own distribution:

- observation-only: ``no-control``, ``random`` and every constant of
  :data:`CONSTANT_GRID` (a = 0 is no-control and is not repeated; for Damping, where
  a = −1 is no damping, a = 0, i.e. Δξ = max/2, is added);
- privileged (``agents.controllers.ceilings``: read the true 14-state, and the episode's true
  plant): ``lqr`` (periodic LQR on the 14-state), ``ogy-saturated`` and, for Plant,
  ``oracle`` (the periodic LQR designed per episode on that episode's drawn plant).

Each is built by ``agents.evaluate.parse_agent``, so ``python -m agents.evaluate --agent
NAME --env gear_env/HelicalGear-v0 --env-kwargs ... --episodes 20 --seed 2000000``
reproduces a number (a v1 test split's cell: ``--env`` its id).

A cell is **feasible** when no-control, random and every constant are ≤
:data:`MAX_OPEN` regular and the best privileged ceiling is ≥ :data:`MIN_CEILING`.

**Pruning** (the machine has 2 shared cores): within a cell the ceilings are measured
first; if none reaches ``MIN_CEILING`` the cell is infeasible and its remaining
controllers are recorded as ``"pruned"``. Otherwise random and the constants are
measured, and the first constant above ``MAX_OPEN`` ends the cell (infeasible; the
remaining constants are ``"pruned"``). A pruned entry is never a number.

Every controller's result is written to the JSON at once (atomically, under a file
lock, so two workers may share it), and a rerun skips what is there: a kill loses at
most the controller being measured. ``--report`` only rebuilds the figure
(``feasibility.png``) and the markdown table (``feasibility.md``) from the JSON.

The model of a cell is the env's ``model=`` keyword (``ModelParams.preset``: "default",
or "printed", the paper's printed equations with the contact-length stiffness).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

from tqdm.auto import tqdm

from agents.envs import make_env
from agents.evaluate import evaluate, parse_agent
from gear_env import _validate as v
from gear_env import suite
from gear_env.analysis.plotting import pyplot, save_figure
from gear_env.parallel import atomic_write_bytes

#: Constants tried in every cell (a = 0 is no-control).
CONSTANT_GRID = (-1.0, -0.75, -0.5, -0.25, 0.25, 0.5, 0.75, 1.0)
VARIANCES = (0.0, 5.22e-5, 1e-4, 2e-4, 5.22e-4)
AUTHORITIES = (0.005, 0.01, 0.02)
DAMPING_BUDGETS = (0.005, 0.01, 0.02)
MAX_OPEN = 0.3
MIN_CEILING = 0.8
MODELS = ("default", "printed")
TEST_SEED = 2_000_000
EPISODES = 20
OUT = Path("docs/results/feasibility.json")

# Candidate v1 test splits, as env keywords without authority and noise.
_PLANT_TEST = suite._PLANT_TEST  # v0's held-out plant ranges (gear_env.suite), not a copy
_PLANT_NEAR_TEST = {
    "mu": (0.05, 0.15),
    "xi_scale": (0.9, 0.95),
    "f_at": (0.2, 0.21),
    "stiffness": ("constant", "contact-length"),
}
# Nearer still, and the constant stiffness only.
_PLANT_NARROW_TEST = {
    "mu": (0.02, 0.04),
    "xi_scale": (0.95, 0.98),
    "f_at": (0.2, 0.205),
    "stiffness": ("constant",),
}
TASKS: dict[str, dict[str, Any]] = {
    "Fixed": {"omega0": 1.2},
    # In the default model at small noise the chaotic window is ~1.19-1.23 and its edges
    # are left by a 1 % constant: the candidate test range is the window's core beyond a
    # train range 1.195-1.205 (extrapolation).
    "Windows": {"omega0": (1.205, 1.215)},
    "Plant": {"omega0": 1.2, "plant": _PLANT_TEST},
    # Plant ranges nearer the nominal model (v0's test ranges leave the chaotic motion
    # near the period-4 orbit 1.3-1.9 % of the time and, for some draws, no usable orbit).
    "Plant-near": {"omega0": 1.2, "plant": _PLANT_NEAR_TEST},
    "Plant-narrow": {"omega0": 1.2, "plant": _PLANT_NARROW_TEST},
    "Sensing": {"omega0": 1.2, "observe": "x13", "sensor_noise": 0.04, "rate_limit": 0.1},
    # The rate limit is what the privileged feedback cannot live with: wider limits.
    "Sensing-rate0.3": {"omega0": 1.2, "observe": "x13", "sensor_noise": 0.04, "rate_limit": 0.3},
    "Sensing-rate1": {"omega0": 1.2, "observe": "x13", "sensor_noise": 0.04, "rate_limit": 1.0},
    "Damping": {"omega0": 1.2, "control": "damping"},
}
CEILINGS = {t: ("oracle", "lqr") for t in ("Plant", "Plant-near", "Plant-narrow")}
DEFAULT_CEILINGS = ("lqr", "ogy-saturated")


def cell_key(model: str, task: str, authority: float, variance: float) -> str:
    """``model|task|authority|variance``."""
    return f"{model}|{task}|{authority:g}|{variance:g}"


def parse_key(key: str) -> tuple[str, str, float, float]:
    """The inverse of :func:`cell_key`."""
    model, task, a, var = key.split("|")
    return model, task, float(a), float(var)


def env_kwargs(task: str, authority: float, variance: float) -> dict[str, Any]:
    """The env keywords of a cell."""
    kw = dict(TASKS[task])
    kw["variance"] = float(variance)
    kw["max_damping" if task == "Damping" else "max_detuning"] = float(authority)
    return kw


def make_agent(name: str, env):
    """A controller of the map by its ``agents.evaluate --agent`` name (``constant:A`` too)."""
    return parse_agent(name, env)


def measure(key: str, name: str, episodes: int) -> dict[str, Any]:
    """One controller on one cell: regular fraction, mean closed-loop λ, effort."""
    model, task, authority, variance = parse_key(key)
    t0 = time.time()
    env = make_env("gear_env/HelicalGear-v0", {**env_kwargs(task, authority, variance),
                                                "model": model})
    agent = make_agent(name, env)
    r = evaluate(agent, env=env, episodes=episodes, seed=TEST_SEED)
    env.close()
    return {"regular_fraction": r.regular_fraction, "mean_lyapunov": r.mean_lyapunov,
            "mean_effort": r.mean_effort, "episodes": episodes,
            "seconds": round(time.time() - t0, 1)}


# ----------------------------------------------------------------------------------
# the JSON store
# ----------------------------------------------------------------------------------


@contextlib.contextmanager
def _locked(path: Path):
    import fcntl  # POSIX only; the lock is taken only when a run writes

    path.parent.mkdir(parents=True, exist_ok=True)
    with open(str(path) + ".lock", "a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def load(path: Path) -> dict[str, Any]:
    """The stored map (``{"cells": {key: {controller: result}}}``)."""
    if path.is_file():
        return json.loads(path.read_text())
    return {"episodes": EPISODES, "seed": TEST_SEED, "max_open": MAX_OPEN,
            "min_ceiling": MIN_CEILING, "tasks": TASKS, "cells": {}}


def store(path: Path, key: str, name: str, result: Any) -> None:
    """Add one result to the JSON at ``path`` (read-modify-write under a lock)."""
    with _locked(path):
        data = load(path)
        data["cells"].setdefault(key, {})[name] = result
        atomic_write_bytes(path, (json.dumps(data, indent=1, allow_nan=False) + "\n").encode())


def controllers_of(task: str) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(ceilings, observation-only controllers) of a task's cell."""
    grid = CONSTANT_GRID
    if task == "Damping":  # a = -1 is no damping (no-control's action); a = 0 is Δξ = max/2
        grid = (*CONSTANT_GRID, 0.0)
    open_ = ("no-control", "random", *(f"constant:{a:g}" for a in grid))
    return CEILINGS.get(task, DEFAULT_CEILINGS), open_


def verdict(cell: dict[str, Any], task: str) -> tuple[str, float | None, float | None, str]:
    """``(status, best open, best ceiling, best open's name)`` of a stored cell.

    status: "feasible", "open-wins" (an observation-only controller > MAX_OPEN),
    "no-ceiling" (every ceiling < MIN_CEILING) or "incomplete".
    """
    ceil, open_ = controllers_of(task)

    def val(n):
        x = cell.get(n)
        return x["regular_fraction"] if isinstance(x, dict) else None

    cvals = [val(n) for n in ceil if val(n) is not None]
    ovals = [(val(n), n) for n in open_ if val(n) is not None]
    best_c = max(cvals) if cvals else None
    best_o, best_n = max(ovals) if ovals else (None, "")
    if best_o is not None and best_o > MAX_OPEN:
        return "open-wins", best_o, best_c, best_n
    if best_c is not None and len(cvals) == len(ceil) and best_c < MIN_CEILING:
        return "no-ceiling", best_o, best_c, best_n
    if best_c is not None and best_c >= MIN_CEILING and len(ovals) == len(open_):
        return "feasible", best_o, best_c, best_n
    return "incomplete", best_o, best_c, best_n


def run_cell(path: Path, key: str, episodes: int, bar=None) -> None:
    """Measure one cell with the pruning rule of the module docstring (resumable)."""
    task = parse_key(key)[1]
    ceil, open_ = controllers_of(task)
    order = ["no-control", *ceil, *[n for n in open_ if n != "no-control"]]
    for name in order:
        cell = load(path)["cells"].get(key, {})
        if name in cell:
            continue
        status = verdict(cell, task)[0]
        done_ceilings = all(n in cell for n in ceil)
        if status == "open-wins" or (done_ceilings and status == "no-ceiling"):
            store(path, key, name, "pruned")
            continue
        if bar is not None:
            bar.set_postfix_str(f"{key} {name}")
        store(path, key, name, measure(key, name, episodes))
        if bar is not None:
            bar.update(1)


# Which cells each plan measures, in order.
def plan_cells(plan: str) -> list[str]:
    """The cell keys of a plan (see ``--help``)."""
    # 1 % first (the candidate), lowest noise above 0 first.
    order = (5.22e-5, 1e-4, 2e-4, 0.0, 5.22e-4)
    fixed = [cell_key("default", "Fixed", a, var) for a in (0.01, 0.005, 0.02) for var in order]
    # The cells of the other tasks at the Fixed point's feasible setting, and its neighbours.
    tasks = [cell_key("default", t, 0.01, 5.22e-5)
             for t in ("Plant", "Sensing", "Plant-near", "Sensing-rate0.3", "Sensing-rate1",
                       "Plant-narrow", "Windows")]
    tasks += [cell_key("default", "Damping", b, 5.22e-5) for b in DAMPING_BUDGETS]
    tasks += [cell_key("default", t, 0.01, 1e-4) for t in ("Plant", "Sensing", "Windows")]
    printed = [cell_key("printed", "Fixed", 0.01, var) for var in (5.22e-5, 1e-4, 2e-4, 5.22e-4)]
    return {"fixed": fixed, "tasks": tasks, "printed": printed,
            "all": fixed + tasks + printed}[plan]


# ----------------------------------------------------------------------------------
# report: figure and markdown table
# ----------------------------------------------------------------------------------


def _fmt(x) -> str:
    if x is None:
        return "–"
    if x == "pruned":
        return "pruned"
    return f"{x['regular_fraction']:.2f}"


def constant_column(cell: dict[str, Any]) -> str:
    """A cell's "best constant" column: its best ``constant:a`` fraction and a, and how many were pruned."""
    consts = [(c["regular_fraction"], n) for n, c in cell.items()
              if n.startswith("constant:") and isinstance(c, dict)]
    pruned = sum(1 for n, c in cell.items() if n.startswith("constant:") and c == "pruned")
    if consts:
        bc, bn = max(consts)
        return f"{bc:.2f} ({bn.split(':')[1]})" + (f", {pruned} pruned" if pruned else "")
    return "pruned" if pruned else "–"


def table(data: dict[str, Any]) -> str:
    """The markdown table of every stored cell."""
    rows = ["| model | task | authority | variance | no-control | random | best constant (a) "
            "| lqr | ogy-saturated | oracle | verdict |",
            "|---|---|---|---|---|---|---|---|---|---|---|"]
    for key in sorted(data["cells"], key=lambda k: (parse_key(k)[0], parse_key(k)[1],
                                                    parse_key(k)[2], parse_key(k)[3])):
        cell = data["cells"][key]
        model, task, a, var = parse_key(key)
        status, best_o, _, _ = verdict(cell, task)
        const = constant_column(cell)
        rows.append(f"| {model} | {task} | {a:g} | {var:g} | {_fmt(cell.get('no-control'))} "
                    f"| {_fmt(cell.get('random'))} | {const} | {_fmt(cell.get('lqr'))} "
                    f"| {_fmt(cell.get('ogy-saturated'))} | {_fmt(cell.get('oracle'))} "
                    f"| {status} |")
    return "\n".join(rows) + "\n"


def figure(data: dict[str, Any], path: Path) -> Path:
    """Panels per (model, task): authority × variance, coloured by the verdict."""
    plt = pyplot()
    groups: dict[tuple[str, str], list[str]] = {}
    for key in data["cells"]:
        model, task, _, _ = parse_key(key)
        groups.setdefault((model, task), []).append(key)
    names = sorted(groups)
    fig, axes = plt.subplots(1, len(names), figsize=(3.4 * len(names), 3.4), squeeze=False)
    colours = {"feasible": "tab:green", "open-wins": "tab:red", "no-ceiling": "tab:gray",
               "incomplete": "white"}
    for ax, (model, task) in zip(axes[0], names, strict=True):
        keys = groups[(model, task)]
        auths = sorted({parse_key(k)[2] for k in keys})
        vars_ = sorted({parse_key(k)[3] for k in keys})
        for k in keys:
            _, _, a, var = parse_key(k)
            status, best_o, best_c, _ = verdict(data["cells"][k], task)
            x, y = vars_.index(var), auths.index(a)
            ax.add_patch(plt.Rectangle((x - 0.5, y - 0.5), 1, 1, color=colours[status],
                                       alpha=0.6, ec="k"))
            o = "–" if best_o is None else f"{best_o:.2f}"
            c = "–" if best_c is None else f"{best_c:.2f}"
            ax.text(x, y, f"open {o}\nceil {c}", ha="center", va="center", fontsize=7)
        ax.set_xlim(-0.5, len(vars_) - 0.5)
        ax.set_ylim(-0.5, len(auths) - 0.5)
        ax.set_xticks(range(len(vars_)), [f"{x:g}" for x in vars_], rotation=45, fontsize=7)
        ax.set_yticks(range(len(auths)), [f"{x:g}" for x in auths], fontsize=7)
        ax.set_xlabel("noise variance")
        ax.set_ylabel("max damping" if task == "Damping" else "max detuning")
        ax.set_title(f"{task} ({model})", fontsize=9)
    fig.suptitle("Feasibility: green = every observation-only controller ≤ 0.3 and a "
                 "privileged ceiling ≥ 0.8; red = one observation-only > 0.3; grey = no "
                 "ceiling ≥ 0.8", fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path, 90, make_parent=True)


def report(path: Path) -> None:
    """Write ``feasibility.md`` and ``feasibility.png`` beside the JSON."""
    data = load(path)
    text = ("# Feasibility map (suite v1)\n\nWritten by `python -m agents.feasibility --report` "
            f"from `{path.name}`: closed-loop regular fraction over {data['episodes']} "
            f"episodes from seed {data['seed']}; feasible = no-control, random and every "
            f"constant ≤ {MAX_OPEN} and a privileged ceiling ≥ {MIN_CEILING}. 'pruned': not "
            "measured, because the cell's verdict was already decided (see the module "
            "docstring of agents/benchmark/feasibility.py).\n\n" + table(data))
    atomic_write_bytes(path.with_suffix(".md"), text.encode())
    if data["cells"]:
        figure(data, path.with_suffix(".png"))


def build_parser() -> argparse.ArgumentParser:
    """The ``python -m agents.feasibility`` parser."""
    p = argparse.ArgumentParser(
        prog="python -m agents.feasibility",
        description="Measure the suite-v1 feasibility map: per cell (model × task × "
        "authority × noise variance) the closed-loop regular fraction of no-control, "
        "random, a constant grid and the privileged ceilings. Resumable: a rerun skips "
        "what the JSON holds.")
    p.add_argument("--plan", default="fixed", choices=("fixed", "tasks", "printed", "all"),
                   help="which cells: fixed = every (authority, variance) of the Fixed point "
                        "in the default model; tasks = the other tasks near the feasible "
                        "setting; printed = the Fixed point in the printed model")
    p.add_argument("--cell", nargs="*", default=None, metavar="KEY",
                   help="explicit cells model|task|authority|variance (instead of --plan)")
    p.add_argument("--episodes", type=int, default=EPISODES, help=f"episodes (default {EPISODES})")
    p.add_argument("--out", default=str(OUT), help=f"results JSON (default {OUT})")
    p.add_argument("--report", action="store_true", help="only rebuild the table and figure")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    args = build_parser().parse_args(argv)
    path = Path(args.out)
    try:
        episodes = v.integer_at_least("--episodes", args.episodes, 1)
        keys = args.cell if args.cell else plan_cells(args.plan)
        for k in keys:
            try:
                model, task, a, var = parse_key(k)
            except ValueError:
                raise ValueError(f"`--cell` must be model|task|authority|variance, got {k!r}.") from None
            v.choice("--cell model", model, MODELS)
            v.choice("--cell task", task, tuple(TASKS))
            if not (math.isfinite(a) and a > 0 and math.isfinite(var) and var >= 0):
                raise ValueError(f"`--cell` needs authority > 0 and variance >= 0, got {k!r}.")
    except ValueError as exc:
        print(f"agents.benchmark.feasibility: error: {exc}", file=sys.stderr)
        return 2
    if not args.report:
        total = sum(len(controllers_of(parse_key(k)[1])[0]) + 10 for k in keys)
        with tqdm(total=total, desc="feasibility", disable=args.no_progress) as bar:
            for k in keys:
                run_cell(path, k, episodes, bar)
    report(path)
    print(f"wrote {path}, {path.with_suffix('.md')}, {path.with_suffix('.png')}")
    return 0


if __name__ == "__main__":
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")
    sys.exit(main())
