"""Throughput of gear_env/HelicalGear-v0 in mesh periods per second (issue 4).

Prints, at the env's default 128 RK4 steps per period and after compilation:

- the raw kernel ``gear_env.dynamics.advance`` on one core (one call of 250 periods,
  and one call per period, which is what an env step pays);
- the single env with random actions (through ``gym.make``'s wrappers, and unwrapped);
- the native vector env with 16 envs (numba prange over all threads: 2 cores here);
- ``SyncVectorEnv`` over 16 single envs (what a user gets without the native one);
- the SB3 adapter over the native vector env;

each with its ratio to the raw kernel's one-core rate. Then, in env-steps per second
(one mesh period per step), the native vector env at 16, 64, 256 and 1024 envs on its
SIMD step core (issue 12 item 2), beside the same env on the scalar-kernel step core it
replaced (``Core.simd = False``, the same bits) and the raw SIMD kernel
``dynamics.advance_batch`` over the same batch (one period per call: the ceiling).
 The machine is shared, so the
timings are interleaved: every repeat times the raw kernel right before each figure,
and the ratio printed is the median over repeats of (figure rate / kernel rate of the
same repeat); the best and median absolute rates are printed too. Timed steps stay
inside one 256-step episode (no autoreset and its 200-period warm-up); the reset cost
is printed separately. The numba compile time is measured in a fresh process with an
empty cache.

Usage: python benchmarks/bench_env.py [--steps 250] [--num-envs 16] [--repeats 7] [--no-compile]
       [--sizes 16 64 256 1024] [--batch-steps 100] [--batch-repeats 5]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import gymnasium as gym
import numba
import numpy as np
from _timing import cold_compile_seconds

import gear_env
from gear_env import dynamics as dyn
from gear_env.envs.sb3 import make_sb3_vec_env

N_STEPS = 128  # the env's default steps_per_period
KERNEL_PERIODS = 250  # periods per raw-kernel timing


class Kernel:
    """The raw one-core kernel, timed on the same state and parameters as the env."""

    def __init__(self) -> None:
        params = gear_env.ModelParams()
        self.tab = dyn.mesh_tables(params, N_STEPS)
        self.coef = params.pack()
        self.x = np.zeros(14)
        self.om = np.full(KERNEL_PERIODS, 1.2)
        self.out = np.empty((KERNEL_PERIODS, 14))
        self.one = np.full(1, 1.2)
        self.out1 = np.empty((1, 14))
        self.long_call()

    def long_call(self) -> float:
        t0 = time.perf_counter()
        dyn.advance(self.x, self.om, self.coef, self.tab, N_STEPS, self.out)
        return KERNEL_PERIODS / (time.perf_counter() - t0)

    def per_period(self) -> float:
        t0 = time.perf_counter()
        for _ in range(KERNEL_PERIODS):
            dyn.advance(self.x, self.one, self.coef, self.tab, N_STEPS, self.out1)
        return KERNEL_PERIODS / (time.perf_counter() - t0)


def single_runner(env, steps):
    acts = np.random.default_rng(0).uniform(-1, 1, (steps, *env.action_space.shape))
    acts = acts.astype(np.float32)
    env.reset(seed=0)

    def run(r: int) -> float:
        env.reset(seed=r)  # not timed
        t0 = time.perf_counter()
        for a in acts:
            env.step(a)
        return steps * env.unwrapped.periods_per_step / (time.perf_counter() - t0)

    run(0)
    return run


def vector_runner(envs, steps, n, *, reset):
    acts = np.random.default_rng(0).uniform(-1, 1, (steps, n, 1)).astype(np.float32)

    def run(r: int) -> float:
        reset(r)  # not timed
        t0 = time.perf_counter()
        for a in acts:
            envs.step(a)
        return steps * n / (time.perf_counter() - t0)

    run(0)
    return run


def batch_table(sizes, steps: int, rep: int) -> None:
    """Env-steps/s of the native vector env by batch size: SIMD core, scalar core, kernel."""
    print(f"\nnative vector env by batch size ({steps} steps per timing, one mesh period per "
          f"step, median of {rep} interleaved repeats; load average "
          f"{os.getloadavg()[0]:.2f})")
    head = (f"{'envs':>6}{'SIMD env-steps/s':>18}{'best':>10}{'us/step':>9}"
            f"{'scalar core':>13}{'SIMD/scalar':>13}{'SIMD kernel':>13}{'env/kernel':>12}")
    print(head)
    params = gear_env.ModelParams()
    tab = dyn.mesh_tables(params, N_STEPS)
    for n in sizes:
        venv = gym.make_vec(gear_env.ENV_ID, num_envs=n, vectorization_mode="vector_entry_point")
        core = venv.unwrapped._core
        acts = np.random.default_rng(0).uniform(-1, 1, (steps, n, 1)).astype(np.float32)
        xs = np.zeros((n, dyn.N_STATE))
        om = np.full((n, 1), 1.2)
        coefs = np.ascontiguousarray(np.tile(params.pack(), (n, 1)))
        out = np.empty((n, 1, dyn.N_STATE))

        def env_rate(simd: bool, r: int, venv=venv, core=core, acts=acts, n=n) -> float:
            core.simd = simd
            venv.reset(seed=r)  # not timed
            t0 = time.perf_counter()
            for a in acts:
                venv.step(a)
            return steps * n / (time.perf_counter() - t0)

        def kernel_rate(xs=xs, om=om, coefs=coefs, out=out, n=n) -> float:
            xs[:] = 0.0
            t0 = time.perf_counter()
            for _ in range(steps):
                dyn.advance_batch(xs, om, coefs, tab, N_STEPS, out)
            return steps * n / (time.perf_counter() - t0)

        env_rate(True, 0)
        env_rate(False, 0)
        kernel_rate()
        simd, scalar, kern, vs_scalar, vs_kern = [], [], [], [], []
        for r in range(rep):
            k = kernel_rate()
            a = env_rate(True, r)
            b = env_rate(False, r)
            simd.append(a)
            scalar.append(b)
            kern.append(k)
            vs_scalar.append(a / b)
            vs_kern.append(a / k)
        core.simd = True
        venv.close()
        med = statistics.median(simd)
        print(f"{n:6d}{med:18,.0f}{max(simd):10,.0f}{1e6 / med:9.2f}"
              f"{statistics.median(scalar):13,.0f}{statistics.median(vs_scalar):13.2f}"
              f"{statistics.median(kern):13,.0f}{statistics.median(vs_kern):12.2f}")
    print("target (issue 12 item 2): >= 500,000 env-steps/s at 1024 envs on 2 cores")


COMPILE_CODE = (
        "import time, numpy as np, gymnasium as gym, gear_env\n"
        "t = time.perf_counter()\n"
        "env = gym.make('gear_env/HelicalGear-v0', warmup_periods=1)\n"
        "env.reset(seed=0); env.step(np.zeros(1, dtype=np.float32))\n"
        "v = gym.make_vec('gear_env/HelicalGear-v0', num_envs=2,\n"
        "                 vectorization_mode='vector_entry_point', warmup_periods=1)\n"
        "v.reset(seed=0); v.step(np.zeros((2, 1), dtype=np.float32))\n"
        "print(time.perf_counter() - t)\n"
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=250, help="agent steps per timing (<= 250)")
    ap.add_argument("--num-envs", type=int, default=16, help="envs of the vector benchmarks")
    ap.add_argument("--repeats", type=int, default=7, help="interleaved timings per figure")
    ap.add_argument("--no-compile", action="store_true", help="skip the compile-time probe")
    ap.add_argument("--sizes", type=int, nargs="+", default=[16, 64, 256, 1024],
                    help="batch sizes of the env-steps/s table")
    ap.add_argument("--batch-steps", type=int, default=100,
                    help="vector steps per timing in that table (<= 250)")
    ap.add_argument("--batch-repeats", type=int, default=5, help="repeats in that table")
    ap.add_argument("--table-only", action="store_true",
                    help="print only the compile time and the batch-size table")
    args = ap.parse_args()
    n, rep = args.num_envs, args.repeats
    steps = min(args.steps, 250)  # inside one 256-step episode

    print(
        f"gear_env bench_env: N = {N_STEPS} RK4 steps/period, numba threads = "
        f"{numba.get_num_threads()}, os.cpu_count = {os.cpu_count()}, "
        f"load average = {os.getloadavg()[0]:.2f}"
    )
    if not args.no_compile:
        compile_s = cold_compile_seconds(COMPILE_CODE)
        print(f"numba compile time (env + vector env, empty cache): {compile_s:.1f} s")

    if args.table_only:
        batch_table(args.sizes, min(args.batch_steps, 250), args.batch_repeats)
        return
    kernel = Kernel()
    env = gym.make(gear_env.ENV_ID)
    native = gym.make_vec(gear_env.ENV_ID, num_envs=n, vectorization_mode="vector_entry_point")
    sync = gym.make_vec(gear_env.ENV_ID, num_envs=n, vectorization_mode="sync")
    sb3 = make_sb3_vec_env(n, seed=0)
    figures = [
        ("raw kernel, 1 core, one call per period", lambda r: kernel.per_period()),
        ("single env (gym.make wrappers), random actions", single_runner(env, steps)),
        ("single env unwrapped, random actions", single_runner(env.unwrapped, steps)),
        (f"native vector env, {n} envs, all threads",
         vector_runner(native, steps, n, reset=lambda r: native.reset(seed=r))),
        (f"SyncVectorEnv over {n} single envs",
         vector_runner(sync, steps, n, reset=lambda r: sync.reset(seed=r))),
        (f"SB3 adapter over the native vector env, {n} envs",
         vector_runner(sb3, steps, n, reset=lambda r: sb3.reset())),
    ]
    kernel_rates = []
    results = {name: ([], []) for name, _ in figures}
    for r in range(rep):
        for name, run in figures:
            k = kernel.long_call()
            kernel_rates.append(k)
            rate = run(r)
            results[name][0].append(rate)
            results[name][1].append(rate / k)

    width = max(len(name) for name, _ in figures) + 2
    print(f"{'':{width}}{'periods/s best':>15}{'median':>10}{'x kernel':>10}")
    print(f"{'raw kernel, 1 core, one call of 250 periods':{width}}"
          f"{max(kernel_rates):15,.0f}{statistics.median(kernel_rates):10,.0f}{1.0:10.2f}")
    for name, _ in figures:
        rates, ratios = results[name]
        print(f"{name:{width}}{max(rates):15,.0f}{statistics.median(rates):10,.0f}"
              f"{statistics.median(ratios):10.2f}")

    times = []
    for r in range(rep):
        t0 = time.perf_counter()
        env.reset(seed=r)
        times.append(time.perf_counter() - t0)
    print(f"single env reset (200 warm-up periods): {1e3 * min(times):.2f} ms best, "
          f"{1e3 * statistics.median(times):.2f} ms median")
    print(f"raw kernel: {1e6 / statistics.median(kernel_rates):.2f} us per mesh period (median)")
    print("targets (issue 4): single env >= 0.30 x kernel, native vector env >= 1.2 x kernel")
    batch_table(args.sizes, min(args.batch_steps, 250), args.batch_repeats)
    print(f"OMP_WAIT_POLICY={os.environ.get('OMP_WAIT_POLICY')}, "
          f"GOMP_SPINCOUNT={os.environ.get('GOMP_SPINCOUNT')} (importing gear_env bounds the spin "
          f"unless a policy is set); numba layer: {numba.threading_layer()}")


if __name__ == "__main__":
    main()
