"""Observation-only baselines at small authority: closed-loop regular fraction at ω0 = 1.2.

    PYTHONPATH=. python benchmarks/baselines_small_authority.py [--episodes 20]
        [--out docs/results/baselines_small_authority.json]

For max detuning 1 % and 2 % and variance 0 and 5.22e-5 (issue 20's small-authority
regime), every agent is scored with ``agents.evaluate`` (closed loop) on
``gear_env/HelicalGear-v0`` with ``omega0=1.2, variance=V, max_detuning=M``, episodes
from ``agents._common.HELD_OUT_SEED``. ``best-constant`` and ``ogy-delay`` tune on the
same configuration with training seeds from 0 (``agents.tuning``). Each cell is written
to the JSON file as soon as it is measured (atomic replace), and a rerun skips the cells
already there, so a killed run resumes. At the end a markdown table is printed.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

AGENTS = ("no-control", "constant:1", "constant:-1", "best-constant", "delayed-feedback",
          "ogy-delay", "extremum-seeking")
DETUNINGS = (0.01, 0.02)
VARIANCES = (0.0, 5.22e-5)


def _save(path: Path, data) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    with os.fdopen(fd, "w") as fh:
        json.dump(data, fh, indent=1)
    os.replace(tmp, path)


def main() -> None:
    """Measure every (agent, max detuning, variance) cell missing from the output file."""
    from agents.envs import HELD_OUT_SEED, make_env
    from agents.evaluate import evaluate, parse_agent

    p = argparse.ArgumentParser()
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--out", default="docs/results/baselines_small_authority.json")
    args = p.parse_args()
    out = Path(args.out)
    data = json.loads(out.read_text()) if out.is_file() else {}
    for md in DETUNINGS:
        for var in VARIANCES:
            for agent in AGENTS:
                key = f"{agent}|{md}|{var}"
                if key in data:
                    continue
                env = make_env("gear_env/HelicalGear-v0",
                               {"omega0": 1.2, "variance": var, "max_detuning": md})
                t0 = time.perf_counter()
                policy = parse_agent(agent, env)
                t1 = time.perf_counter()
                res = evaluate(policy, env=env, episodes=args.episodes, seed=HELD_OUT_SEED)
                env.close()
                d = res.to_dict()
                data[key] = {"agent": agent, "max_detuning": md, "variance": var,
                             "episodes": args.episodes, "seed": HELD_OUT_SEED,
                             "regular_fraction": d["regular_fraction"],
                             "mean_lyapunov": d["mean_lyapunov"],
                             "mean_effort": d["mean_effort"],
                             "mean_dispersion": d["mean_dispersion"],
                             "describe": d["agent"],
                             "seconds": {"tune": round(t1 - t0, 1),
                                         "evaluate": round(time.perf_counter() - t1, 1)}}
                _save(out, data)
                print(key, data[key]["regular_fraction"], flush=True)
    cols = [(md, var) for md in DETUNINGS for var in VARIANCES]
    print("| agent | " + " | ".join(f"{md:.0%}, var {var:g}" for md, var in cols) + " |")
    print("|---" * (len(cols) + 1) + "|")
    for agent in AGENTS:
        cells = []
        for md, var in cols:
            r = data[f"{agent}|{md}|{var}"]
            cells.append(f"{r['regular_fraction']:.2f} (effort {r['mean_effort']:.3f})")
        print(f"| {agent} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
