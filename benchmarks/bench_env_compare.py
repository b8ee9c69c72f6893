"""bench_env.py on two checkouts, interleaved: the before/after table of a change.

Runs ``benchmarks/bench_env.py`` (short settings) alternately from checkout A and
checkout B, ``--rounds`` times each (A, B, A, B, ...: both see the same load), each run
in its own process with that checkout first on ``PYTHONPATH`` and as working directory.
Prints, per figure, each checkout's median rate over rounds, and the round-paired ratio
B / A (round r's B over round r's A, which saw the same load) as its median with the
interquartile range over rounds; also each checkout's median "x kernel" ratio (the env's
rate over the raw kernel's, timed right before it in the same process), which cancels
most of a shared machine's load.

With ``--no-aslr`` every run goes through ``setarch -R``: address-space randomisation
off, so each process gets the same memory layout. The 1024-env figure moved by +-25 %
between rounds of the same code with ASLR on (the layout of the large state arrays
against the cache), far above a 5 % budget.

Usage: python benchmarks/bench_env_compare.py A_DIR B_DIR [--rounds 5] [--repeats 3]
       [--sizes 16 1024] [--batch-repeats 3] [--no-aslr] [--log FILE]
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import statistics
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
    prefix = ["setarch", os.uname().machine, "-R"] if args.no_aslr else []
    cmd = [*prefix, sys.executable, "benchmarks/bench_env.py", "--no-compile", "--repeats",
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
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--sizes", type=int, nargs="+", default=[16, 1024])
    ap.add_argument("--batch-repeats", type=int, default=3)
    ap.add_argument("--no-aslr", action="store_true",
                    help="run each process under setarch -R (same memory layout every run)")
    ap.add_argument("--log", type=Path, default=None, help="append every run's output here")
    args = ap.parse_args()
    for name in ("rounds", "repeats", "batch_repeats"):
        if getattr(args, name) < 1:
            ap.error(f"--{name.replace('_', '-')} is {getattr(args, name)}; expected >= 1")
    for path in (args.a, args.b):
        if not (path / "benchmarks" / "bench_env.py").is_file():
            ap.error(f"checkout {path} has no benchmarks/bench_env.py; expected a gear_env checkout")
    if args.no_aslr and shutil.which("setarch") is None:
        ap.error("--no-aslr needs setarch (util-linux), which is not on PATH")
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
          f"ASLR {'off' if args.no_aslr else 'on'}; load average "
          f"{min(loads):.1f} - {max(loads):.1f}")
    print(f"{'figure':44}{'A median':>11}{'B median':>11}{'B/A median':>11}"
          f"{'B/A IQR':>15}{'A ratio':>9}{'B ratio':>9}")
    for k in names:
        a = statistics.median(x[k][0] for x in runs["A"])
        b = statistics.median(x[k][0] for x in runs["B"])
        paired = [xb[k][0] / xa[k][0] for xa, xb in zip(runs["A"], runs["B"], strict=True)]
        q1, _, q3 = (statistics.quantiles(paired, n=4, method="inclusive")
                     if len(paired) > 1 else (paired[0],) * 3)
        ra = statistics.median(x[k][1] for x in runs["A"])
        rb = statistics.median(x[k][1] for x in runs["B"])
        print(f"{k:44}{a:11,.0f}{b:11,.0f}{statistics.median(paired):11.3f}"
              f"{f'{q1:.3f} - {q3:.3f}':>15}{ra:9.2f}{rb:9.2f}")
    print("B/A: round r's B over round r's A; ratio: x kernel (single / 16-env rows) or "
          "SIMD/scalar core (env-steps/s rows), medians over rounds")

if __name__ == "__main__":
    main()
