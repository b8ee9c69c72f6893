"""Timing helpers shared by the benchmark scripts (run them as `python benchmarks/X.py`)."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time


def best_of(fn, repeats: int) -> float:
    """The shortest wall time of ``repeats`` calls of ``fn`` [s]: the least-disturbed one."""
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def cold_compile_seconds(code: str) -> float:
    """Run ``code`` in a fresh process with an empty numba cache; it must print seconds.

    This is numba's first-call compile time, kept out of every throughput figure.
    """
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        out = subprocess.run(
            [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
        )
    return float(out.stdout.strip().splitlines()[-1])
