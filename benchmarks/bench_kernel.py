"""Mesh periods per second of the RK4 kernel against what a user would otherwise write.

Prints, at N = 256 RK4 steps per mesh period on one core, after compilation:
  * gear_env's numba kernel (`dynamics.period_map`);
  * `scipy.integrate.solve_ivp` (DOP853) on the same model and the same periods;
  * a plain Python/numpy RK4 loop over the same RHS;
and each one's ratio to the kernel, plus numba's cold compile time (measured in a
fresh process with an empty cache directory).

Both baselines call the kernel's own right-hand side (`dynamics.make_rhs`, a compiled
function) so that no second copy of the physics exists; a pure-numpy RHS would only be
slower, so the ratios printed are lower bounds of the speed-up.

Usage: python benchmarks/bench_kernel.py [--periods 4000] [--quick]
"""

from __future__ import annotations

import argparse
import os

import numpy as np

os.environ.setdefault("NUMBA_NUM_THREADS", "1")  # one core for every figure here

from _timing import best_of, cold_compile_seconds  # noqa: E402
from scipy.integrate import solve_ivp  # noqa: E402

from gear_env import dynamics as dyn  # noqa: E402
from gear_env.params import ModelParams  # noqa: E402

N = 256
OMEGA = 1.2  # chaotic under MODEL.md's defaults: the hard case for adaptive steps


COMPILE_CODE = (
    "import time, numpy as np; t = time.perf_counter();"
    "from gear_env import dynamics as dyn;"
    "dyn.period_map(np.zeros(14), np.ones(1), steps_per_period=8);"
    "print(time.perf_counter() - t)"
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--periods", type=int, default=4000, help="periods for the kernel timing")
    ap.add_argument("--quick", action="store_true", help="fewer baseline periods")
    args = ap.parse_args()

    p = ModelParams()
    x0 = np.zeros(dyn.N_STATE)
    dyn.period_map(x0, np.full(2, OMEGA), params=p, steps_per_period=N)  # compile/load
    kernel = best_of(
        lambda: dyn.period_map(x0, np.full(args.periods, OMEGA), params=p, steps_per_period=N), 5
    )
    k_rate = args.periods / kernel

    f = dyn.make_rhs(p, OMEGA)
    T = 2 * np.pi / OMEGA
    n_ivp = 5 if args.quick else 20

    def ivp(rtol, atol):
        y = x0.copy()
        for _ in range(n_ivp):
            y = solve_ivp(f, (0.0, T), y, method="DOP853", rtol=rtol, atol=atol).y[:, -1]

    ivp_rate = n_ivp / best_of(lambda: ivp(1e-8, 1e-10), 2)
    ivp_tight_rate = n_ivp / best_of(lambda: ivp(1e-10, 1e-12), 2)

    n_np = 5 if args.quick else 20
    h = T / N

    def numpy_rk4():
        y = x0.copy()
        t = 0.0
        for _ in range(n_np):
            for _ in range(N):
                k1 = f(t, y)
                k2 = f(t + h / 2, y + h / 2 * k1)
                k3 = f(t + h / 2, y + h / 2 * k2)
                k4 = f(t + h, y + h * k3)
                y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
                t += h
        return y

    np_t = best_of(numpy_rk4, 2)
    np_rate = n_np / np_t

    compile_s = cold_compile_seconds(COMPILE_CODE)
    step_ns = kernel / (args.periods * N) * 1e9
    print(f"gear_env kernel benchmark: ω = {OMEGA}, N = {N} RK4 steps/period, 1 core")
    print(f"{'method':42s} {'periods/s':>12s} {'µs/period':>11s} {'kernel is x faster':>19s}")
    rows = [
        ("gear_env numba RK4 (dynamics.period_map)", k_rate),
        ("scipy solve_ivp DOP853 rtol=1e-8 atol=1e-10", ivp_rate),
        ("scipy solve_ivp DOP853 rtol=1e-10 (tests)", ivp_tight_rate),
        ("Python/numpy RK4 loop, same RHS", np_rate),
    ]
    for name, rate in rows:
        print(f"{name:42s} {rate:12.1f} {1e6 / rate:11.2f} {k_rate / rate:19.1f}")
    print(f"kernel: {step_ns:.1f} ns per RK4 step (4 RHS evaluations)")
    print("reference: C, gcc -O3, same RK4: ~80 ns/step, ~21 µs/period (issue 2, same machines)")
    print(f"numba cold compile (empty cache, fresh process): {compile_s:.1f} s; later runs load it")


if __name__ == "__main__":
    main()
