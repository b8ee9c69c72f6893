"""Speed of the chaos analysis against the same work done with scipy/numpy.

Prints, after compilation (numba's cold compile time is measured separately in a fresh
process with an empty cache and printed):
  * a 400-point deterministic bifurcation over ω 0.46..1.6, 500 mesh periods per point,
    256 RK4 steps per period, on 2 cores (fresh starts through `period_map_batch`, and
    the up+down continuation sweep): target <= 10 s;
  * the largest Lyapunov exponent at one ω over 1000 periods (two trajectories):
    target <= 1 s;
  * the dispersion indicator on a 32 x 2 window (the env's per-step call);
and, next to each, `scipy.integrate.solve_ivp` (DOP853, rtol 1e-8, atol 1e-10) on the
same work, timed on a few mesh periods and extrapolated, and a vectorised numpy version
of the dispersion. solve_ivp integrates the kernel's own RHS (`dynamics.make_rhs`), so no
second copy of the physics exists.

Usage: python benchmarks/bench_analysis.py [--quick]
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "2")  # the "2 cores"

import numpy as np  # noqa: E402
from _timing import best_of, cold_compile_seconds  # noqa: E402
from scipy.integrate import solve_ivp  # noqa: E402

from gear_env import dynamics as dyn  # noqa: E402
from gear_env.analysis.bifurcation import bifurcation  # noqa: E402
from gear_env.analysis.indicators import dispersion, dispersion_nb  # noqa: E402
from gear_env.analysis.lyapunov import lyapunov  # noqa: E402
from gear_env.params import ModelParams  # noqa: E402

N = 256


COMPILE_CODE = (
        "import time, numpy as np; t = time.perf_counter();"
        "from gear_env.analysis.bifurcation import bifurcation;"
        "from gear_env.analysis.lyapunov import lyapunov, lyapunov_sweep;"
        "from gear_env.analysis.indicators import dispersion;"
        "bifurcation(values=[0.5, 0.6], direction='both', transient=1, n_points=1, steps_per_period=8);"
        "bifurcation(values=[0.5, 0.6], fresh=True, transient=1, n_points=1, steps_per_period=8);"
        "lyapunov(omega=1.0, transient=0, n_periods=1, steps_per_period=8);"
        "lyapunov_sweep(omegas=[1.0], transient=0, n_periods=1, steps_per_period=8);"
        "dispersion(np.zeros((4, 2)));"
        "print(time.perf_counter() - t)"
)


def ivp_seconds_per_period(params, omega: float, n: int) -> float:
    f = dyn.make_rhs(params, omega)
    period = 2 * np.pi / omega
    y = np.zeros(dyn.N_STATE)
    for _ in range(20):  # leave the initial transient, where steps are cheap
        y = solve_ivp(f, (0.0, period), y, method="DOP853", rtol=1e-8, atol=1e-10).y[:, -1]
    t = time.perf_counter()
    for _ in range(n):
        y = solve_ivp(f, (0.0, period), y, method="DOP853", rtol=1e-8, atol=1e-10).y[:, -1]
    return (time.perf_counter() - t) / n


def dispersion_numpy(points: np.ndarray, max_period: int = 16, floor: float = 1.0) -> float:
    n = points.shape[0]
    s = np.sqrt(((points - points.mean(axis=0)) ** 2).sum(axis=1).mean())
    m = np.sqrt((points**2).sum(axis=1).mean())
    r = [np.sqrt(((points[p:] - points[:-p]) ** 2).sum(axis=1).mean())
         for p in range(1, min(max_period, n // 2) + 1)]
    return min(r) / (np.sqrt(2.0) * s + floor * m)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer solve_ivp periods")
    args = ap.parse_args()
    p = ModelParams()
    grid = np.linspace(0.46, 1.6, 400)

    # Compile / load from cache first; none of the timings below include it.
    bifurcation(p, grid[:2], direction="both", transient=1, n_points=1)
    bifurcation(p, grid[:2], fresh=True, transient=1, n_points=1)
    lyapunov(p, 1.2, transient=0, n_periods=2)
    window = lyapunov(p, 1.2, transient=500, n_periods=32).points[:, 12:14].copy()
    dispersion(window)

    fresh = best_of(lambda: bifurcation(p, grid, fresh=True, transient=400, n_points=100), 2)
    cont = best_of(lambda: bifurcation(p, grid, direction="both", transient=400, n_points=100), 2)
    lyap = best_of(lambda: lyapunov(p, 1.2, transient=0, n_periods=1000), 3)
    lyap_tr = best_of(lambda: lyapunov(p, 1.2, transient=500, n_periods=1000), 3)

    n_ivp = 3 if args.quick else 10
    # solve_ivp cost per period at a few ω spread over the grid (chaotic 1.2 included).
    samples = [0.5, 0.8, 1.2, 1.5]
    per_period = float(np.mean([ivp_seconds_per_period(p, w, n_ivp) for w in samples]))
    ivp_bif = per_period * 400 * 500 / 2  # two processes on two cores, at best
    ivp_lyap = ivp_seconds_per_period(p, 1.2, n_ivp) * 2 * 1000

    reps = 20000
    t = time.perf_counter()
    for _ in range(reps):
        dispersion_nb(window, 16, 1.0)
    d_nb = (time.perf_counter() - t) / reps
    t = time.perf_counter()
    for _ in range(reps):
        dispersion(window)
    d_py = (time.perf_counter() - t) / reps
    t = time.perf_counter()
    for _ in range(2000):
        dispersion_numpy(window)
    d_np = (time.perf_counter() - t) / 2000
    assert abs(dispersion_numpy(window) - dispersion(window)) < 1e-12

    compile_s = cold_compile_seconds(COMPILE_CODE)
    print(f"gear_env analysis benchmark, NUMBA_NUM_THREADS={os.environ['NUMBA_NUM_THREADS']}, "
          f"N = {N} RK4 steps per mesh period, after compilation")
    print(f"{'task':58s} {'gear_env':>10s} {'solve_ivp':>11s} {'ratio':>8s}")
    rows = [
        ("bifurcation 400 pts x 500 periods, fresh (target 10 s)", fresh, ivp_bif),
        ("bifurcation 400 pts x 500 periods, up+down continuation", cont, 2 * ivp_bif),
        ("Lyapunov, 1000 periods, 2 trajectories (target 1 s)", lyap, ivp_lyap),
        ("Lyapunov, 500 transient + 1000 periods", lyap_tr, ivp_lyap * 1.25),
    ]
    for name, ours, ref in rows:
        print(f"{name:58s} {ours:9.3f}s {ref:10.1f}s {ref / ours:7.0f}x")
    print(f"solve_ivp DOP853 (rtol 1e-8, atol 1e-10): {1e3 * per_period:.1f} ms per mesh period, "
          f"mean over ω = {samples}, {n_ivp} periods each, extrapolated (bifurcation assumes "
          "perfect 2-core parallelism for scipy)")
    print(f"{'dispersion, 32 x 2 window':58s} {'µs/call':>10s}")
    print(f"{'  njit core dispersion_nb':58s} {1e6 * d_nb:10.2f}")
    print(f"{'  Python wrapper dispersion (validates input)':58s} {1e6 * d_py:10.2f}")
    print(f"{'  vectorised numpy, same formula':58s} {1e6 * d_np:10.2f}   "
          f"({d_np / d_nb:.0f}x the njit core)")
    print(f"numba cold compile of the analysis kernels (empty cache, fresh process): {compile_s:.1f} s")


if __name__ == "__main__":
    main()
