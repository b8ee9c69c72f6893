"""Cost of the job layer: Ray vs local, 1 → 2 workers, and the full benchmark's wall time.

Prints, on this machine:
  * one chaos map (default 60 ω × 12 variances × 2 seeds, N = 128 RK4 steps per period,
    300 + 700 mesh periods: the grid `gear-env reproduce` will use) with the local backend
    on 1 and on 2 worker processes, and with Ray on 2 CPUs; the arrays must be
    bit-identical. Ratios: local(1) / local(2) (speed-up) and ray / local(2) (overhead,
    target <= 1.3), the latter with and without `ray.init()` (Ray's start-up is a fixed
    cost per session, printed apart);
  * per-job times of agents.benchmark, measured on one thread (what each worker uses) at
    small budgets, extrapolated to the default budgets, and from them the wall time of
    the full default benchmark on 2, 64 and 512 cores (method printed with the figures).

Numba compilation is kept out: every kernel is called once first (and the numba cache
is on disk, so worker processes load rather than compile).

Usage: python benchmarks/bench_parallel.py [--quick] [--skip-jobs]
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")

import numpy as np  # noqa: E402


def _same(a, b) -> bool:
    return all(np.array_equal(getattr(a, k), getattr(b, k), equal_nan=getattr(a, k).dtype.kind == "f")
               for k in ("lyapunov", "regime", "dispersion", "diverged"))


def bench_map(quick: bool, repeats: int) -> None:
    from gear_env.analysis.chaosmap import chaos_map, map_chunk
    from gear_env.params import ModelParams

    n_om, n_var, seeds = (20, 4, 2) if quick else (60, 12, 2)
    grid = dict(omegas=np.linspace(0.46, 1.6, n_om), param="variance",
                values=np.linspace(0.0, 0.0522, n_var), seeds=seeds, transient=300, n_periods=700,
                steps_per_period=128, chunk=16)
    # Warm-up in this process (compile or load the numba cache).
    map_chunk(params=ModelParams(), omegas=[0.8], variance=0.0, seed=0, transient=1, n_periods=64,
              steps_per_period=128)
    cells = n_om * n_var * seeds
    print(f"map: {n_om} ω × {n_var} variances × {seeds} seeds = {cells} trajectories, N = 128, "
          f"300 + 700 periods, chunks of 16 ω; best of {repeats} interleaved repeats")
    import ray

    # Interleaved repeats, best of each: the machine is shared, and a burst of someone
    # else's load would otherwise land on one backend only.
    best = {"l1": np.inf, "l2": np.inf, "r2": np.inf}
    arrays = {}
    t_init = np.inf
    for _ in range(repeats):
        for key, kw in (("l1", dict(workers=1)), ("l2", dict(workers=2))):
            t = time.perf_counter()
            arrays[key] = chaos_map(None, **kw, **grid)
            best[key] = min(best[key], time.perf_counter() - t)
        t = time.perf_counter()
        ray.init(num_cpus=2, include_dashboard=False, _node_ip_address="127.0.0.1", log_to_driver=False)
        t_init = min(t_init, time.perf_counter() - t)
        try:
            t = time.perf_counter()
            arrays["r2"] = chaos_map(None, backend="ray", **grid)
            best["r2"] = min(best["r2"], time.perf_counter() - t)
        finally:
            ray.shutdown()
    l1, l2, r2 = arrays["l1"], arrays["l2"], arrays["r2"]
    t_l1, t_l2, t_r2 = best["l1"], best["l2"], best["r2"]
    ident = _same(l1, l2) and _same(l2, r2)
    print(f"  {'backend':<28s} {'wall [s]':>9s} {'per trajectory [ms]':>20s}")
    for name, sec in (("local, 1 worker", t_l1), ("local, 2 workers", t_l2),
                      ("ray, 2 CPUs (session up)", t_r2), ("ray, 2 CPUs + ray.init()", t_r2 + t_init)):
        print(f"  {name:<28s} {sec:9.2f} {1e3 * sec / cells:20.2f}")
    print(f"  speed-up 1 → 2 local workers: {t_l1 / t_l2:.2f}x (ideal 2.00x on 2 idle cores)")
    print(f"  ray / local (2 workers): {t_r2 / t_l2:.2f}x without ray.init(), "
          f"{(t_r2 + t_init) / t_l2:.2f}x with it (ray.init() took {t_init:.1f} s); target <= 1.3x")
    print(f"  arrays bit-identical across the three runs: {ident}")
    print(f"  (each local worker is a fresh spawned process: its imports and numba cache loads, "
          f"~1-3 s, are in these figures; load average at the end: {os.getloadavg()[0]:.1f})")


def _time_job(spec) -> float:
    from agents.benchmark.jobs import run_job

    t = time.perf_counter()
    run_job(**spec)
    return time.perf_counter() - t


def bench_jobs(quick: bool) -> None:
    import tempfile
    from pathlib import Path

    import numba
    import torch

    from agents import jobs

    numba.set_num_threads(1)  # what each worker of the job layer runs with
    torch.set_num_threads(1)
    tasks = jobs.default_tasks()
    task = next(t for t in tasks if t.name == "frequency-omega1.2-var0.00522")
    # Small budgets per algorithm, two each: the marginal cost per step is their slope.
    # SAC/TD3 start gradient steps at learning_starts = 2000 (their yml), so both
    # budgets lie beyond it.
    small = {"ppo": (2048, 10240), "a2c": (2048, 10240), "sac": (2100, 3100), "td3": (2100, 3100)}
    if quick:
        small = {"ppo": (2048, 6144), "sac": (2100, 2600)}
    print("\nper-job times (one thread, task frequency-omega1.2-var0.00522, 10 evaluation episodes):")
    with tempfile.TemporaryDirectory() as tmp:
        warm = jobs.job_specs([task], ["no-control"], 1, {}, Path(tmp))
        _time_job(warm[0])  # imports and numba cache loads
        per_classical = {}
        for spec in jobs.job_specs([task], [], 1, {}, Path(tmp)):
            per_classical[spec["agent"]] = _time_job(spec)
        for name, sec in per_classical.items():
            print(f"  {name:<18s} {sec:7.2f} s (evaluation only)")
        per_learned = {}
        for algo, (b1, b2) in small.items():
            times = []
            for b in (b1, b1, b2):  # the first run only warms up (imports, torch, numba)
                spec = next(s for s in jobs.job_specs([task], [algo], 1, {algo: b}, Path(tmp))
                            if s["agent"] == algo)
                times.append(_time_job(spec))
            times = times[1:]
            slope = (times[1] - times[0]) / (b2 - b1)
            full = jobs.default_budget(algo)
            est = times[1] + slope * (full - b2)
            per_learned[algo] = est
            print(f"  {algo:<18s} {times[0]:6.2f} s at {b1} steps, {times[1]:6.2f} s at {b2}: "
                  f"{1e3 * slope:.3f} ms/step → {est:7.1f} s at the default {full} steps")
    n_tasks, seeds = len(tasks), jobs.DEFAULT_SEEDS
    n_ctl = sum(len(t.controllers) for t in tasks)
    classical_mean = float(np.mean(list(per_classical.values())))
    work_learned = sum(per_learned.values()) * n_tasks * seeds
    work_classical = classical_mean * n_ctl * seeds
    work = work_learned + work_classical
    longest = max(per_learned.values())
    n_jobs = (len(per_learned) * n_tasks + n_ctl) * seeds
    print(f"\nfull default benchmark: {n_tasks} tasks × ({len(per_learned)} algorithms + their "
          f"classical references) × {seeds} seeds = {n_jobs} jobs")
    print(f"  total work W = {work / 3600:.2f} core-hours ({work_learned / 3600:.2f} h training, "
          f"{work_classical / 3600:.3f} h classical evaluation)")
    print("  method: each job runs on one core; its time is the measured time at the small budget "
          "plus the measured marginal cost per step times the remaining steps (linear in the "
          "budget, which holds for on-policy PPO/A2C and, past learning_starts, for SAC/TD3's "
          "one gradient step per env step); classical jobs use their measured time. Greedy list "
          "scheduling of independent jobs finishes within W/P + t_max (Graham's bound), and never "
          "before max(W/P, t_max), with t_max the longest job.")
    for p in (2, 64, 512):
        lo = max(work / p, longest)
        hi = work / p + longest
        print(f"  {p:4d} cores: {lo / 60:8.1f} .. {hi / 60:8.1f} min")
    if quick:
        print("  (--quick: TD3 and A2C were not measured and are left out of W)")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="smaller map and fewer budgets")
    p.add_argument("--skip-jobs", action="store_true", help="only the map")
    p.add_argument("--repeats", type=int, default=2, help="interleaved repeats of each map run (best kept)")
    args = p.parse_args()
    bench_map(args.quick, args.repeats)
    if not args.skip_jobs:
        bench_jobs(args.quick)


if __name__ == "__main__":
    main()
