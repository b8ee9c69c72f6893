"""What the results scripts share: the atomic write and read of their file, and its Markdown table."""

from __future__ import annotations

import argparse
import json
import os


def write_atomic(path: str, data: dict) -> None:
    """Write ``data`` as JSON to ``path`` through a temporary file (a kill leaves the old one)."""
    tmp = f"{path}.tmp"
    with open(tmp, "w") as fh:
        json.dump(data, fh, indent=1)
    os.replace(tmp, path)


def results_parser(script: str, doc: str, out: str) -> argparse.ArgumentParser:
    """The parser every results script starts from: ``--episodes``, ``--out`` and ``--table``.

    Args:
        script: The script's file name (its ``prog``: ``python benchmarks/<script>``).
        doc: Its module docstring (the first line is the description).
        out: The default results file.
    """
    p = argparse.ArgumentParser(prog=f"python benchmarks/{script}", description=doc.split("\n")[0])
    p.add_argument("--episodes", type=int, default=10,
                   help="closed-loop episodes per cell (default 10)")
    p.add_argument("--out", default=out,
                   help=f"the results file, written atomically after each cell and resumed from "
                        f"(default {out})")
    p.add_argument("--table", action="store_true",
                   help="print the results file as Markdown tables and exit")
    return p


def parse_results_args(parser: argparse.ArgumentParser, argv) -> argparse.Namespace:
    """``parser``'s arguments; ``--episodes`` below 1 is one sentence and exit 2."""
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error(f"--episodes must be at least 1, got {args.episodes}")
    return args


def resumed(path: str, data: dict, *keys: str) -> dict:
    """``data`` updated from the results file at ``path`` when that file agrees on ``keys``.

    A rerun with the same settings (the values of ``keys``, e.g. episodes and seed)
    continues the file's cells; other settings, or no file, start from ``data``.
    """
    if not os.path.exists(path):
        return data
    with open(path) as fh:
        old = json.load(fh)
    return {**data, **old} if all(old.get(k) == data[k] for k in keys) else data


def read_results(parser, path: str) -> dict:
    """The results file at ``path`` (``--out``), or ``parser.error``: one sentence, exit 2."""
    try:
        with open(path) as fh:
            return json.load(fh)
    except FileNotFoundError:
        parser.error(f"--out {path!r} does not exist: expected the results file this script writes")
    except (OSError, json.JSONDecodeError) as exc:
        parser.error(f"--out {path!r} is not a results file of this script ({exc})")
    raise AssertionError  # parser.error exits


def table(data: dict) -> str:
    """The results as a Markdown table: regular fraction (mean effort) per config and agent."""
    cfgs, agents = [], []
    for c in data["cells"].values():
        cfgs += [c["config"]] if c["config"] not in cfgs else []
        agents += [c["agent"]] if c["agent"] not in agents else []
    lines = ["| config | " + " | ".join(agents) + " |", "|---" * (len(agents) + 1) + "|"]
    for cf in cfgs:
        row = []
        for a in agents:
            c = data["cells"].get(f"{cf} | {a}")
            row.append("–" if c is None else f"{c['regular_fraction']:.2f} ({c['mean_effort']:.3f})")
        lines.append(f"| {cf} | " + " | ".join(row) + " |")
    return "\n".join(lines)


def score_cell(data: dict, path: str, label: str, env_id: str, env_kwargs: dict, name: str,
               agent, *, width: int = 24, extra=None, seed: int | None = None) -> dict:
    """Score ``agent`` (an agents.evaluate spec or agent) in the closed loop, keep and print it.

    Builds ``env_id`` with ``env_kwargs``, scores ``data["episodes"]`` episodes from
    ``data["seed"]`` (or ``seed``) with ``agents.evaluate.evaluate``, stores the cell under
    ``"<label> | <name>"`` and writes ``data`` to ``path`` atomically. ``agent`` may be a
    callable of the env returning the agent; ``extra``, a callable of the
    ``EvaluationResult`` returning more keys for the cell.
    """
    import time

    from agents.envs import make_env
    from agents.evaluate import evaluate, parse_agent

    t0 = time.perf_counter()
    env = make_env(env_id, env_kwargs)
    built = agent(env) if callable(agent) else agent
    built = parse_agent(built, env) if isinstance(built, str) else built
    res = evaluate(built, env=env, episodes=data["episodes"],
                   seed=data["seed"] if seed is None else seed, progress=False)
    cell = {"config": label, "env_id": env_id, "env_kwargs": env_kwargs, "agent": name, "seed": res.seed,
            "regular_fraction": res.regular_fraction, "mean_lyapunov": res.mean_lyapunov,
            "mean_effort": res.mean_effort, "describe": dict(res.agent),
            "seconds": time.perf_counter() - t0, **(extra(res) if extra else {})}
    data["cells"][f"{label} | {name}"] = cell
    write_atomic(path, data)
    print(f"{label:<{width}} {name:<14} regular {res.regular_fraction:.2f}  effort "
          f"{res.mean_effort:.3f}  ({cell['seconds']:.0f} s)", flush=True)
    return cell
