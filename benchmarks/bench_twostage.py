"""Speed of the two-stage kernel beside the single pair's, in one run (issue 26, item 7).

Both at N = 256 RK4 steps per (stage-1) mesh period, MODEL.md's / TwoStageParams'
defaults, ω_j = 1.2 + 0.001 j per trajectory, the same number of stage-1 mesh periods:

  * single trajectory: `dynamics.advance` (one mesh period = one map step) against
    `train_dynamics.advance_nb` (one common period = q = 5 stage-1 mesh periods);
  * batch of B = 64 on one thread and on all threads: `dynamics.advance_batch` (SIMD
    blocks of 4 lanes) against `train_dynamics.advance_batch` (prange over rows, scalar:
    no SIMD block for the train yet).

Timed interleaved, best of ``--repeats`` rounds, after compilation. One-thread rows are
timed in process CPU time (time.process_time), so that time spent descheduled on a shared
machine does not count; the all-threads rows are wall time. A single-trajectory row runs
``SINGLE_CALLS`` calls back to back, so that every row lasts long enough to time. Numba's cold compile
time of the two-stage entry points (fresh process, empty cache) is measured separately
and printed (``--no-compile`` skips it).

The cost ratio per mesh period, from the code: one RK4 step is 4 RHS evaluations plus
the stage updates (3 stage states s + a k and the final s + h/6 (...): 12 flops per
state). The single pair's RHS is 78 flops on 14 states: 4 × 78 + 12 × 14 = 480 flops
per step. The train's RHS is two single-pair RHS (156), plus both mesh forces A_j
(2 × 7), the shaft torque, the twist equation and the two coupling terms (14): 184
flops on 30 states, so 4 × 184 + 12 × 30 = 1096 flops per step. That is 2.28 × the
single pair per stage-1 mesh period; both read one table row per stage (the train's
row has 8 entries instead of 4).

Usage: python benchmarks/bench_twostage.py [--repeats 5] [--periods 200] [--no-compile] [--quick]
"""

from __future__ import annotations

import argparse
import time

import numba
import numpy as np
from _timing import best_of, cold_compile_seconds

from gear_env import dynamics as dyn
from gear_env import train_dynamics as td
from gear_env.params import ModelParams
from gear_env.train_params import TwoStageParams

N = 256
B = 64
SINGLE_CALLS = 8
OMEGA = 1.2
FLOPS_SINGLE = 4 * 78 + 12 * 14
FLOPS_TRAIN = 4 * (2 * 78 + 14 + 14) + 12 * 30

COMPILE_CODE = """
import time
import numpy as np
t = time.perf_counter()
from gear_env import train_dynamics as td
from gear_env.train_params import TwoStageParams
p = TwoStageParams()
tab = td.train_tables(p, 16)
sc, shc = p.pack()
td.period_map(np.zeros(30), np.ones((1, 5)), params=p, steps_per_period=16)
td.period_map_batch(np.zeros((2, 30)), np.ones((2, 1, 5)), sc, shc, tab, 16)
print(time.perf_counter() - t)
"""


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--periods", type=int, default=200,
                    help="stage-1 mesh periods per trajectory (a multiple of 5)")
    ap.add_argument("--no-compile", action="store_true", help="skip the cold-compile measurement")
    ap.add_argument("--quick", action="store_true", help="--repeats 2 --periods 50")
    args = ap.parse_args(argv)
    if args.quick:
        args.repeats, args.periods = 2, 50
    p2 = TwoStageParams()
    q = p2.mesh1_periods
    if args.periods % q:
        ap.error(f"--periods must be a multiple of {q}, got {args.periods}")
    m_periods, c_periods = args.periods, args.periods // q

    # Single pair.
    p1 = ModelParams()
    coef, tab1 = p1.pack(), dyn.mesh_tables(p1, N)
    om1 = np.full(m_periods, OMEGA)
    out1 = np.empty((m_periods, 14))
    omb1 = np.ascontiguousarray(OMEGA + 0.001 * np.arange(B)[:, None] * np.ones((1, m_periods)))
    coefs = np.ascontiguousarray(np.broadcast_to(coef, (B, dyn.NC)))
    outb1 = np.empty((B, m_periods, 14))

    # Two-stage train.
    sc, shc = p2.pack()
    tab2 = td.train_tables(p2, N)
    om2 = np.full((c_periods, q), OMEGA)
    out2 = np.empty((c_periods, 30))
    omb2 = np.ascontiguousarray(omb1.reshape(B, c_periods, q))
    scs = np.ascontiguousarray(np.broadcast_to(sc, (B, *sc.shape)))
    shs = np.ascontiguousarray(np.broadcast_to(shc, (B, *shc.shape)))
    outb2 = np.empty((B, c_periods, 30))

    def single1():
        for _ in range(SINGLE_CALLS):
            dyn.advance(np.zeros(14), om1, coef, tab1, N, out1)

    def single2():
        for _ in range(SINGLE_CALLS):
            td.advance_nb(np.zeros(30), om2, sc, shc[0], tab2, N, 0, out2, 0)

    runs = {
        "single pair, 1 trajectory": single1,
        "two-stage, 1 trajectory": single2,
        "single pair, batch": lambda: dyn.advance_batch(np.zeros((B, 14)), omb1, coefs, tab1, N, outb1),
        "two-stage, batch": lambda: td.advance_batch(np.zeros((B, 30)), omb2, scs, shs, tab2, N, 0, outb2),
    }
    for fn in runs.values():  # compile (or load the cache) and warm up
        fn()
    n_threads = numba.config.NUMBA_NUM_THREADS
    times: dict[tuple[str, int], float] = {}
    for _ in range(args.repeats):  # interleaved rounds
        for name, fn in runs.items():
            for threads in ((1, n_threads) if "batch" in name else (1,)):
                numba.set_num_threads(threads)
                if threads == 1:
                    c0 = time.process_time()
                    fn()
                    t = time.process_time() - c0
                else:
                    t = best_of(fn, 1)
                key = (name, threads)
                times[key] = min(times.get(key, np.inf), t)
    numba.set_num_threads(n_threads)

    print(f"N = {N} RK4 steps per stage-1 mesh period, ω = {OMEGA} (+0.001 j in the batch), "
          f"{m_periods} stage-1 mesh periods = {c_periods} common periods (q = {q}) per trajectory, "
          f"B = {B}, best of {args.repeats} interleaved rounds, compile time excluded; 1 thread: CPU "
          f"time, {n_threads} threads: wall time; '1 trajectory' = {SINGLE_CALLS} calls in a row.")
    print()
    header = (f"{'kernel':<28} {'threads':>7} {'time [s]':>10} {'mesh periods/s':>15} "
              f"{'common periods/s':>17} {'cost / mesh period':>19}")
    print(header)
    print("-" * len(header))
    for form in ("1 trajectory", "batch"):
        for threads in ((1, n_threads) if form == "batch" else (1,)):
            ts = times[(f"single pair, {form}", threads)]
            tt = times[(f"two-stage, {form}", threads)]
            traj = B if form == "batch" else SINGLE_CALLS
            rate_s = traj * m_periods / ts
            rate_t = traj * m_periods / tt
            print(f"{'single pair, ' + form:<28} {threads:>7} {ts:>10.4f} {rate_s:>15.4g} "
                  f"{'—':>17} {'1':>19}")
            print(f"{'two-stage, ' + form:<28} {threads:>7} {tt:>10.4f} {rate_t:>15.4g} "
                  f"{rate_t / q:>17.4g} {rate_s / rate_t:>18.2f}x")
    print()
    print(f"Expected cost ratio per mesh period from the flop count: {FLOPS_TRAIN} / {FLOPS_SINGLE} = "
          f"{FLOPS_TRAIN / FLOPS_SINGLE:.2f} (30 states and two RHS + shaft against 14 states and one RHS).")
    print("The batched single pair runs 4 trajectories per SIMD register; the two-stage batch is scalar per "
          "row, so its batch ratio also carries the SIMD factor.", flush=True)
    if not args.no_compile:
        secs = cold_compile_seconds(COMPILE_CODE)
        print(f"Cold compile of the two-stage entry points (period_map, period_map_batch; fresh process, "
              f"empty numba cache): {secs:.1f} s, excluded above.")


if __name__ == "__main__":
    main()
