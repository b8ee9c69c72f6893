"""The published results: ``python -m agents.benchmark --out docs/results``.

One command trains PPO, SAC, TD3 and A2C with their default budgets (the
``n_timesteps`` of ``agents/hyperparams/<algo>.yml``) for each control mode, tunes the
delayed-feedback controller, evaluates every agent with ``agents.evaluate`` on every
case, and writes::

    OUT/RESULTS.md                      the tables (one per control mode) and the targets
    OUT/results.json                    every number of the tables
    OUT/learning_curves_<mode>.png      EvalCallback curves of the SB3 agents
    OUT/poincare_<mode>_<agent>.png     before/after Poincaré points and x13

The cases are ω0 ∈ {0.64, 1.2, "chaotic"} × variance ∈ {0, 0.000522, 0.00522} plus the
"run-up" scenario (ω0 ramps 0.5 → 1.6, variance 0.00522). Models, checkpoints and
TensorBoard logs go to ``--runs`` (default ``runs/benchmark``, git-ignored); an existing
run with the same budget is reused unless ``--retrain``.
"""

from __future__ import annotations

import json
import platform
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from agents._common import ALGOS, DEFAULT_ENV_ID, HELD_OUT_SEED, make_env
from agents.controllers import EnvInfo, make_controller
from gear_env import _validate as v

MODES = ("frequency", "damping")
OMEGAS = (0.64, 1.2, "chaotic")
VARIANCES = (0.0, 0.000522, 0.00522)  # the paper's levels (MODEL.md)
TARGET = {"omega0": 1.2, "variance": 0.00522}
# Delayed-feedback tuning uses its own seeds, disjoint from training and evaluation.
TUNE_SEED = 2_000_000
DF_GAINS = (0.25, 0.5, 1.0, 2.0, 4.0)
DF_DELAYS = (1, 2, 3, 4)
# Before/after figures: (ω0, variance, agent) -> file stem suffix.
PLOTS = {
    (1.2, 0.00522, "ppo"): "ppo",
    (1.2, 0.00522, "static-detuning"): "static-detuning",
    (1.2, 0.00522, "delayed-feedback"): "delayed-feedback",
    (1.2, 0.0, "ppo"): "ppo_var0",
    (1.2, 0.0, "static-detuning"): "static-detuning_var0",
}
CLASSICAL = ("no-control", "random", "static-detuning", "max-damping", "delayed-feedback")


def cases() -> list[tuple[str, dict[str, Any]]]:
    """The benchmark's (label, env kwargs) cases, in table order."""
    out = []
    for w in OMEGAS:
        for var in VARIANCES:
            out.append((f"ω0={w}, var={var:g}", {"omega0": w, "variance": var}))
    out.append(("run-up 0.5→1.6, var=0.00522", {"scenario": "run-up", "variance": 0.00522}))
    return out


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
    d = res.to_dict()
    return {k: d[k] for k in ("regular_fraction", "mean_lyapunov", "mean_effort",
                              "mean_return", "mean_dispersion")}


def _train_or_reuse(algo, mode, runs: Path, retrain: bool, progress: bool, log,
                    budget_scale: float = 1.0) -> dict[str, Any]:
    import yaml

    from agents.training import load_hyperparams, train

    out = runs / mode / algo
    budget = int(float(load_hyperparams(algo, DEFAULT_ENV_ID)["n_timesteps"]))
    budget = max(int(budget * budget_scale), 1)
    cfg_file = out / "config.yml"
    if not retrain and (out / "model.zip").is_file() and cfg_file.is_file():
        cfg = yaml.safe_load(cfg_file.read_text())
        if cfg.get("num_timesteps", 0) >= budget and cfg.get("env_kwargs") == {"control": mode}:
            log(f"reusing {out} ({cfg['num_timesteps']} steps, {cfg['train_seconds']} s)")
            return {"dir": str(out), "seconds": cfg["train_seconds"], "steps": cfg["num_timesteps"],
                    "reused": True}
    log(f"training {algo} ({mode}) for {budget} steps -> {out}")
    res = train(algo, env_id=DEFAULT_ENV_ID, env_kwargs={"control": mode}, out=out, seed=0,
                timesteps=budget, progress_bar=progress)
    log(f"  done in {res.train_seconds:.0f} s")
    return {"dir": str(out), "seconds": round(res.train_seconds, 1), "steps": res.num_timesteps,
            "reused": False}


def learning_curves(runs: Mapping[str, str], path: Path, title: str) -> Path | None:
    """Plot EvalCallback's mean evaluation return against timesteps for each algorithm."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4))
    drawn = False
    for algo, run in runs.items():
        f = Path(run) / "eval" / "evaluations.npz"
        if not f.is_file():
            continue
        data = np.load(f)
        r = data["results"]
        m, s = r.mean(axis=1), r.std(axis=1)
        ax.plot(data["timesteps"], m, label=algo.upper())
        ax.fill_between(data["timesteps"], m - s, m + s, alpha=0.2)
        drawn = True
    if not drawn:
        plt.close(fig)
        return None
    ax.set_xlabel("environment steps")
    ax.set_ylabel("return of the training reward (5 eval episodes)")
    ax.set_title(title, fontsize=10)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def run_benchmark(
    out: str | Path,
    *,
    runs: str | Path = "runs/benchmark",
    algos: Sequence[str] = ALGOS,
    modes: Sequence[str] = MODES,
    episodes: int = 10,
    seed: int = HELD_OUT_SEED,
    retrain: bool = False,
    progress: bool = False,
    case_filter: str | None = None,
    budget_scale: float = 1.0,
    df_gains: Sequence[float] = DF_GAINS,
    df_delays: Sequence[int] = DF_DELAYS,
    tune_episodes: int = 5,
) -> dict[str, Any]:
    """Train, tune, evaluate and write the results page (see the module docstring).

    Args:
        out: Results directory (RESULTS.md, results.json, figures).
        runs: Directory of the training runs.
        algos: SB3 algorithms to train and score.
        modes: Control modes, one table each.
        episodes: Evaluation episodes per agent and case (seeds ``seed`` .. ``seed + n − 1``).
        seed: First evaluation seed; held out from training and tuning.
        retrain: Retrain even if a finished run exists.
        progress: Progress bars.
        case_filter: Only cases whose label contains this string (for quick checks).
        budget_scale: Multiply every default budget (quick checks only; the page says so).
        df_gains: Delayed-feedback gains K to try.
        df_delays: Delayed-feedback delays p to try.
        tune_episodes: Episodes per delayed-feedback grid point.

    Returns:
        The results dictionary written to ``results.json``.
    """
    from tqdm.auto import tqdm

    from agents.evaluate import SB3Agent, evaluate, plot_episode

    t_start = time.perf_counter()
    out, runs = Path(out), Path(runs)
    out.mkdir(parents=True, exist_ok=True)
    episodes = v.integer_at_least("episodes", episodes, 1)
    for a in algos:
        v.choice("algos", a, ALGOS)
    for m in modes:
        v.choice("modes", m, MODES)
    log_lines: list[str] = []

    def log(msg: str) -> None:
        stamp = time.strftime("%H:%M:%S")
        log_lines.append(f"{stamp} {msg}")
        print(f"[benchmark {stamp}] {msg}", flush=True)

    budget_scale = v.positive("budget_scale", budget_scale)
    results: dict[str, Any] = {"episodes": episodes, "seed": seed, "modes": {}, "training": {},
                               "delayed_feedback": {}, "budget_scale": budget_scale}
    selected = [c for c in cases() if case_filter is None or case_filter in c[0]]
    for mode in modes:
        trained = {a: _train_or_reuse(a, mode, runs, retrain, progress, log, budget_scale)
                   for a in algos}
        results["training"][mode] = trained
        learning_curves({a: t["dir"] for a, t in trained.items()},
                        out / f"learning_curves_{mode}.png",
                        f"HelicalGear-v0, control={mode}: EvalCallback (LyapunovReward)")
        log(f"tuning delayed feedback ({mode})")
        best, rows = tune_delayed_feedback(mode, gains=df_gains, delays=df_delays,
                                           episodes=tune_episodes)
        results["delayed_feedback"][mode] = {"best": best, "grid": rows}
        log(f"  best gain {best['gain']}, delay {best['delay']}")
        sb3_agents = {a: SB3Agent(t["dir"]) for a, t in trained.items()}
        table = []
        for label, kw in tqdm(selected, desc=f"cases ({mode})", disable=not progress):
            env = make_env(DEFAULT_ENV_ID, {**kw, "control": mode})
            info = EnvInfo.from_env(env)
            agents: dict[str, Any] = {}
            for name in CLASSICAL:
                if name == "max-damping" and info.damp_index is None:
                    continue
                opts: dict[str, Any] = {}
                if name == "delayed-feedback":
                    opts = dict(best)
                if name == "static-detuning" and kw.get("scenario") == "run-up":
                    opts = {"omega_step": 0.02}  # the ramp visits many ω0: coarser design grid
                agents[name] = make_controller(name, info, **opts)
            agents.update(sb3_agents)
            for name, agent in agents.items():
                t0 = time.perf_counter()
                res = evaluate(agent, env=env, episodes=episodes, seed=seed)
                row = {"case": label, "agent": name, **_metrics(res),
                       "seconds": round(time.perf_counter() - t0, 2)}
                if name == "delayed-feedback":
                    row["residual"] = _residual(res, info)
                table.append(row)
                plot_name = PLOTS.get((kw.get("omega0"), kw.get("variance"), name))
                if plot_name is not None and kw.get("scenario") is None:
                    plot_episode(res.per_episode[0], info.params, info.steps_per_period,
                                 out / f"poincare_{mode}_{plot_name}.png",
                                 title=f"{name}, control={mode}, {label}, seed {seed}")
            env.close()
            log(f"  {mode}: {label} done")
        results["modes"][mode] = table
    probe = make_env(DEFAULT_ENV_ID, {})
    results["effort_weight"] = float(probe.unwrapped.config.effort_weight)
    probe.close()
    results["wall_seconds"] = round(time.perf_counter() - t_start, 1)
    results["machine"] = {"python": platform.python_version(), "cpu_count": _cpus(),
                          "platform": platform.platform()}
    results["log"] = log_lines
    (out / "results.json").write_text(json.dumps(results, indent=1, default=_json_default))
    write_results_md(out, results)
    log(f"wrote {out / 'RESULTS.md'} in {results['wall_seconds']:.0f} s")
    return results


def _cpus() -> int:
    import os

    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()


def _json_default(obj):
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def _fmt(x, nd=3) -> str:
    if x is None:
        return "n/a"
    if isinstance(x, float):
        return f"{x:.{nd}f}"
    return str(x)


def target_check(results: Mapping[str, Any]) -> list[tuple[str, str, str, bool | None]]:
    """The issue's targets at ω0 = 1.2, variance = 0.00522, control "frequency"."""
    rows = {r["agent"]: r for r in results["modes"].get("frequency", [])
            if r["case"] == "ω0=1.2, var=0.00522"}
    checks: list[tuple[str, str, str, bool | None]] = []
    ppo, nc, st = rows.get("ppo"), rows.get("no-control"), rows.get("static-detuning")
    if ppo is not None:
        checks.append(("PPO regular_fraction", _fmt(ppo["regular_fraction"], 2), "≥ 0.8",
                       ppo["regular_fraction"] >= 0.8))
    if nc is not None:
        checks.append(("no-control regular_fraction", _fmt(nc["regular_fraction"], 2), "≤ 0.2",
                       nc["regular_fraction"] <= 0.2))
    if ppo is not None and st is not None:
        checks.append(("PPO mean_effort vs static-detuning",
                       f"{_fmt(ppo['mean_effort'], 4)} vs {_fmt(st['mean_effort'], 4)}",
                       "PPO lower", ppo["mean_effort"] < st["mean_effort"]))
    tr = results["training"].get("frequency", {}).get("ppo")
    if tr is not None:
        checks.append(("PPO default-budget training time", f"{tr['seconds']:.0f} s "
                       f"({tr['steps']} steps)", "≤ 600 s", tr["seconds"] <= 600))
    return checks


def write_results_md(out: Path, results: Mapping[str, Any]) -> Path:
    """Write ``OUT/RESULTS.md`` from a results dictionary."""
    trained = [t for algos in results["training"].values() for t in algos.values()]
    reused = [t for t in trained if t["reused"]]
    train_s = sum(t["seconds"] for t in trained)
    timing = (f"in {results['wall_seconds'] / 60:.1f} min"
              if not reused else
              f"in {results['wall_seconds'] / 60:.1f} min of tuning and evaluation, reusing "
              f"the trained models of `runs/benchmark` (their training took "
              f"{train_s / 60:.1f} min, table below)")
    lines = [
        "# gear_env/HelicalGear-v0: baseline results",
        "",
        f"Generated by `python -m agents.benchmark --out docs/results` {timing}, on "
        f"{results['machine']['cpu_count']} cores (Python {results['machine']['python']}). "
        "Every number below is in `results.json`.",
        "",
        f"Protocol: `agents.evaluate`, {results['episodes']} episodes per agent and case, "
        f"seeds {results['seed']} .. {results['seed'] + results['episodes'] - 1} (held out: "
        "training uses seeds 0 .. n_envs − 1 and 500 000 for its EvalCallback, delayed-"
        f"feedback tuning {TUNE_SEED} ..). Episodes last 256 steps of one mesh period after "
        "200 uncontrolled warm-up periods. `regular_fraction` is the fraction of episodes "
        "whose finite-time largest Lyapunov exponent (twin trajectory, same noise, same "
        "actions, over the 256 controlled periods, per unit of τ) is < 0; `mean_effort` is "
        "the mean of the env's effort (a² for detuning, ((a+1)/2)² for damping); "
        "`mean_return` is the env's undiscounted return (−D − effort_weight·effort per step, "
        f"effort_weight = {results.get('effort_weight', 'the env default')}).",
        "",
        *([f"**Quick check: training budgets scaled by {results['budget_scale']}; these are "
            "not the published numbers.**", ""] if results.get("budget_scale", 1.0) != 1.0
          else []),
        "## Targets (ω0 = 1.2, variance = 0.00522, control = \"frequency\")",
        "",
        "| criterion | measured | target | met |",
        "|---|---|---|---|",
    ]
    for name, measured, target, ok in target_check(results):
        lines.append(f"| {name} | {measured} | {target} | {'yes' if ok else 'no'} |")
    lines += ["", "## Training (default budgets of agents/hyperparams/*.yml)", "",
              "| control | algo | steps | wall time [s] | reused |", "|---|---|---|---|---|"]
    for mode, algos in results["training"].items():
        for algo, t in algos.items():
            lines.append(f"| {mode} | {algo.upper()} | {t['steps']} | {t['seconds']} | "
                         f"{'yes' if t['reused'] else 'no'} |")
    lines.append("")
    for mode in results["training"]:
        if (out / f"learning_curves_{mode}.png").is_file():
            lines.append(f"![learning curves, {mode}](learning_curves_{mode}.png)")
    for mode, table in results["modes"].items():
        lines += ["", f"## Control = \"{mode}\"", "",
                  "| case | agent | regular_fraction | mean_lyapunov | mean_effort | mean_return |",
                  "|---|---|---|---|---|---|"]
        last_case = None
        for r in table:
            case = r["case"] if r["case"] != last_case else ""
            last_case = r["case"]
            lines.append(f"| {case} | {r['agent']} | {_fmt(r['regular_fraction'], 2)} | "
                         f"{_fmt(r['mean_lyapunov'], 4)} | {_fmt(r['mean_effort'], 4)} | "
                         f"{_fmt(r['mean_return'], 1)} |")
    lines += ["", "## Delayed feedback (Pyragas) tuning", "",
              "u = K (x13[k−p] − x13[k]) on the Poincaré samples; grid over K and p on "
              f"5 tuning episodes (seeds from {TUNE_SEED}) at the target case; the best has "
              "the highest regular_fraction, then the lowest mean_effort, then the best "
              "return. `residual` is the mean |a| over the second half of the episodes: it "
              "would be 0 if the control vanished on a held orbit.", ""]
    for mode, df in results["delayed_feedback"].items():
        lines += [f"### {mode}: best K = {df['best']['gain']}, p = {df['best']['delay']}", "",
                  "| K | p | mean_return | regular_fraction | mean_effort | residual |",
                  "|---|---|---|---|---|---|"]
        for r in df["grid"]:
            lines.append(f"| {r['gain']} | {r['delay']} | {_fmt(r['mean_return'], 1)} | "
                         f"{_fmt(r['regular_fraction'], 2)} | {_fmt(r['mean_effort'], 4)} | "
                         f"{_fmt(r['residual'], 3)} |")
        lines.append("")
    residual_rows = [(mode, r) for mode, table in results["modes"].items() for r in table
                     if r["agent"] == "delayed-feedback" and "residual" in r]
    if residual_rows:
        lines += ["### Residual control signal of the tuned controller, by case", "",
                  "Mean |a| over the second half of the evaluation episodes. It does not "
                  "vanish: under the stochastic Δω no orbit repeats exactly, and where the "
                  "delay p does not match the motion's period (a detuned delay) the "
                  "difference x13[k−p] − x13[k] stays finite even without noise.", "",
                  "| control | case | residual | regular_fraction |", "|---|---|---|---|"]
        for mode, r in residual_rows:
            lines.append(f"| {mode} | {r['case']} | {_fmt(r['residual'], 3)} | "
                         f"{_fmt(r['regular_fraction'], 2)} |")
        lines.append("")
    figs = sorted(out.glob("poincare_*.png"))
    if figs:
        lines += ["## Before and after (first evaluation episode, same noise)", ""]
        for f in figs:
            lines.append(f"![{f.stem}]({f.name})")
        lines.append("")
    lines += [
        "## Notes", "",
        "- The SB3 agents are trained once per control mode, at the env defaults (ω0 = 1.2, "
        "variance = 0.00522), with the default budgets, seed 0; every other case measures "
        "how they generalise.",
        "- Training reward (`agents.rewards.LyapunovReward`, set in the yml files): the env's "
        "reward − 4 × the per-step log-growth of a twin trajectory − 0.3 × effort in total. "
        "The env's dispersion D alone barely separates regular from chaotic motion at "
        "variance 0.00522 (mean D 0.135 uncontrolled vs 0.128 under a regularising constant "
        "detuning), so an agent trained on it has little to learn.",
        "- The exponent follows the twin under the *same actions*, replayed open loop. A "
        "feedback law that holds an unstable orbit (Pyragas, OGY) is therefore not counted as "
        "regular unless the applied Ω_k, Δξ_k sequence itself makes the motion contract; the "
        "delayed-feedback rows should be read with that in mind.",
        "- At variance 0.00522 the noise (standard deviation 0.072) is larger than the "
        "detuning band (±0.06 at ω0 = 1.2), so the Poincaré clouds look alike with and without "
        "control even where the exponent is negative (noise-driven synchronisation of the "
        "random dynamical system); the variance-0 figures show the difference.",
        "",
    ]
    path = out / "RESULTS.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``python -m agents.benchmark``."""
    import argparse

    p = argparse.ArgumentParser(
        prog="python -m agents.benchmark",
        description="Train the SB3 baselines with their default budgets, evaluate every "
        "agent on every case and write RESULTS.md with its figures.",
    )
    p.add_argument("--out", required=True, help="results directory (e.g. docs/results)")
    p.add_argument("--runs", default="runs/benchmark", help="training runs (git-ignored)")
    p.add_argument("--algos", default=",".join(ALGOS), help="comma-separated SB3 algorithms")
    p.add_argument("--modes", default=",".join(MODES), help="comma-separated control modes")
    p.add_argument("--episodes", type=int, default=10, help="evaluation episodes per case")
    p.add_argument("--seed", type=int, default=HELD_OUT_SEED, help="first evaluation seed")
    p.add_argument("--cases", default=None, help="only cases whose label contains this")
    p.add_argument("--retrain", action="store_true", help="retrain even if a run exists")
    p.add_argument("--budget-scale", type=float, default=1.0,
                   help="scale every default training budget (quick checks only)")
    p.add_argument("--no-progress", action="store_true", help="hide progress bars")
    p.add_argument("--render-only", action="store_true",
                   help="rewrite OUT/RESULTS.md from OUT/results.json without running anything")
    args = p.parse_args(argv)
    if args.render_only:
        src = Path(args.out) / "results.json"
        if not src.is_file():
            print(f"agents.benchmark: error: `--render-only` needs {src}, found none.",
                  file=sys.stderr)
            return 2
        results = json.loads(src.read_text())
        for mode, trained in results["training"].items():
            learning_curves({a: t["dir"] for a, t in trained.items()},
                            Path(args.out) / f"learning_curves_{mode}.png",
                            f"HelicalGear-v0, control={mode}: EvalCallback (LyapunovReward)")
        print(write_results_md(Path(args.out), results))
        return 0
    try:
        run_benchmark(
            args.out, runs=args.runs,
            algos=[a for a in args.algos.split(",") if a],
            modes=[m for m in args.modes.split(",") if m],
            episodes=args.episodes, seed=args.seed, retrain=args.retrain,
            progress=not args.no_progress and sys.stderr.isatty(), case_filter=args.cases,
            budget_scale=args.budget_scale,
        )
    except ValueError as exc:
        print(f"agents.benchmark: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
