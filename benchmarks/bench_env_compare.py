"""bench_env.py on two checkouts, interleaved: the before/after table of a change.

Runs ``benchmarks/bench_env.py`` (short settings) alternately from checkout A and
checkout B, ``--rounds`` times each (A, B, A, B, ...: both see the same load), each run
in its own process with that checkout first on ``PYTHONPATH`` and as working directory.
Prints, per figure, the best over rounds of each checkout's best rate and B / A; also
the best "x kernel" ratio (the env's rate over the raw kernel's, timed right before it
in the same process), which cancels most of a shared machine's load.

Usage: python benchmarks/bench_env_compare.py A_DIR B_DIR [--rounds 3] [--repeats 3]
       [--sizes 16 1024] [--batch-repeats 3] [--log FILE]
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
from pathlib import Path

FIGURES = {
    "single env (gym.make wrappers)": r"^single env \(gym\.make wrappers\)",
    "single env unwrapped": r"^single env unwrapped",
    "native vector env, 16 envs": r"^native vector env, \d+ envs",
}


def run_once(checkout: Path, args) -> str:
    """One bench_env.py run from ``checkout``: its stdout."""
    env = dict(os.environ, PYTHONPATH=str(checkout))
    cmd = [sys.executable, "benchmarks/bench_env.py", "--no-compile", "--repeats",
           str(args.repeats), "--num-envs", "16", "--sizes", *map(str, args.sizes),
           "--batch-repeats", str(args.batch_repeats)]
    return subprocess.run(cmd, cwd=checkout, env=env, capture_output=True, text=True,
                          check=True).stdout


def parse(text: str) -> dict[str, tuple[float, float]]:
    """``{figure: (best rate, x-kernel ratio or SIMD/scalar)}`` of one run's output."""
    out = {}
    for line in text.splitlines():
        for name, pat in FIGURES.items():
            if re.match(pat, line):
                nums = re.findall(r"\d[\d,]*\.?\d*", line[len(re.match(pat, line).group(0)):])
                vals = [float(x.replace(",", "")) for x in nums]
                # ..., best periods/s, median, x kernel (the last three numbers)
                out[name] = (vals[-3], vals[-1])
        m = re.match(r"^\s*(\d+)\s+([\d,]+)\s+([\d,]+)\s+([\d.]+)\s+([\d,]+)\s+([\d.]+)", line)
        if m:
            out[f"vector env, {m.group(1)} envs (env-steps/s)"] = (
                float(m.group(3).replace(",", "")), float(m.group(6)))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("a", type=Path, help="checkout A (before)")
    ap.add_argument("b", type=Path, help="checkout B (after)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--sizes", type=int, nargs="+", default=[16, 1024])
    ap.add_argument("--batch-repeats", type=int, default=3)
    ap.add_argument("--log", type=Path, default=None, help="append every run's output here")
    args = ap.parse_args()
    runs: dict[str, list[dict]] = {"A": [], "B": []}
    loads = []
    for r in range(args.rounds):
        for tag, path in (("A", args.a), ("B", args.b)):
            loads.append(os.getloadavg()[0])
            text = run_once(path.resolve(), args)
            if args.log:
                with open(args.log, "a") as f:
                    f.write(f"===== round {r} {tag} {path}\n{text}\n")
            runs[tag].append(parse(text))
            print(f"round {r} {tag} done (load {loads[-1]:.1f})", file=sys.stderr, flush=True)
    names = [k for k in runs["A"][0] if all(k in x for x in runs["A"] + runs["B"])]
    print(f"bench_env.py, A = {args.a}, B = {args.b}; {args.rounds} interleaved rounds, "
          f"best of rounds; load average {min(loads):.1f} - {max(loads):.1f}")
    print(f"{'figure':44}{'A best':>12}{'B best':>12}{'B/A':>7}{'A ratio':>9}{'B ratio':>9}")
    for k in names:
        a = max(x[k][0] for x in runs["A"])
        b = max(x[k][0] for x in runs["B"])
        ra = max(x[k][1] for x in runs["A"])
        rb = max(x[k][1] for x in runs["B"])
        print(f"{k:44}{a:12,.0f}{b:12,.0f}{b / a:7.3f}{ra:9.2f}{rb:9.2f}")
    print("ratio: x kernel (single / 16-env rows) or SIMD/scalar core (env-steps/s rows)")


if __name__ == "__main__":
    main()
