"""Speed of the RK4 kernel: scalar, SIMD-batched on 1 and on all cores, against C anchors.

Part 1 (issue 12), a batch of B = 64 trajectories, N = 128 RK4 steps per period,
P = 200 periods, ω_j = 1.2 + 0.001 j (a different ω per trajectory), MODEL.md's model:
  * the scalar kernel, one trajectory at a time (`dynamics.advance`);
  * the SIMD batched kernel (`dynamics.advance_batch`) on 1 core, once with one shared
    coefficient row (every block runs the uniform-coefficient lane loop) and once with
    rows that differ bitwise (f_m one ulp up in every other row: the per-lane loop, the
    same work), and with the shared row on all cores;
  * the C anchor ../shared/anchors/kernel_avx2.c (beside the project directory; the
    environment variable GEAR_ENV_C_ANCHOR names another file), built with gcc into a temporary
    directory in this run: the same RK4 once scalar and once with 4 trajectories per
    AVX2 register (if gcc or the file is missing, this is said and the rest printed);
  * the same anchor with its check widened from x13 to all 14 states ("all states",
    generated from the anchor's text in the temporary directory): as shipped, the anchor
    reads only x13 at the end, so gcc drops the 8 states X1, Z1, X2, Z2 (and their
    velocities), which never feed back into x13 and x14 (385 instead of 185 packed
    operations per step); gear_env computes all 14, so this is the like-for-like anchor;
all timed interleaved, best of ``--repeats`` rounds, so that the ratios compare runs
under the same load. Then the flops per RK4 step (counted from the right-hand side as
written, and as compiled), the GFLOP/s reached and the fraction of the core's
double-precision peak (assumptions printed).

Part 2 (``--baselines``, default on): mesh periods/s of `dynamics.period_map` at N = 256
on one core against `scipy.integrate.solve_ivp` (DOP853) and a Python/numpy RK4 loop;
both baselines call the kernel's own compiled RHS (`dynamics.make_rhs`), so no second copy
of the physics exists and the ratios are lower bounds.

Numba's cold compile time (fresh process, empty cache) is measured separately and
printed; every figure above is taken after compilation.

Usage: python benchmarks/bench_kernel.py [--repeats 5] [--periods 200] [--no-baselines] [--quick]
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numba
import numpy as np
from _timing import best_of, cold_compile_seconds
from scipy.integrate import solve_ivp

from gear_env import dynamics as dyn
from gear_env.params import ModelParams

# The C anchor beside the project (``../shared/anchors`` from the repository root).
ANCHOR = Path(os.environ.get("GEAR_ENV_C_ANCHOR", "")
              or Path(__file__).resolve().parents[1].parent / "shared" / "anchors" / "kernel_avx2.c")
B, N_BATCH = 64, 128  # the operating point (also the anchor's)
N = 256  # part 2
OMEGA = 1.2  # chaotic under MODEL.md's defaults: the hard case for adaptive steps

# Flops of one RHS evaluation as written in dynamics._rhs_s (adds, subtractions and
# multiplications; the backlash's two selects are not counted):
#   backlash x − clamp: 1; κ f: 1; M_i = (2ξ_i2) x14 + k_i2 κf: 4 × 7 = 28;
#   x2', x8' (with μ λ M): 7 × 2 = 14; x4', x6', x10', x12': 5 × 4 = 20; x14': 14.
FLOPS_RHS = 1 + 1 + 28 + 14 + 20 + 14
# One RK4 step: 4 RHS, three stage states s + a k (2 × 14 each), and the update
# s + h/6 (k1 + 2 (k2 + k3) + k4) (6 × 14).
FLOPS_STEP = 4 * FLOPS_RHS + 3 * 2 * 14 + 6 * 14

# A dependent chain of integer multiplies, 3 cycles each on every x86-64 core since
# Nehalem and Zen (Agner Fog's instruction tables; an add chain is no use: recent Intel
# cores fold immediate adds at rename), timed in thread CPU time so that time spent
# descheduled on a shared machine does not count: its rate is the core's clock.
CLOCK_PROBE = r"""
#include <stdio.h>
#include <time.h>
int main(void) {
  struct timespec a, b; long x = 3, n = 100000000;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &a);
  for (long i = 0; i < n; i += 8)
    __asm__ volatile("imul $3,%0\n\timul $3,%0\n\timul $3,%0\n\timul $3,%0\n\t"
                     "imul $3,%0\n\timul $3,%0\n\timul $3,%0\n\timul $3,%0" : "+r"(x));
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &b);
  printf("%f\n", 3.0 * n / ((b.tv_sec - a.tv_sec) + 1e-9 * (b.tv_nsec - a.tv_nsec)) / 1e9);
  return x == 0;
}
"""

COMPILE_CODE = (
    "import time, numpy as np; t = time.perf_counter();"
    "from gear_env import dynamics as dyn; from gear_env.params import ModelParams;"
    "dyn.period_map(np.zeros(14), np.ones(1), steps_per_period=8);"
    "dyn.period_map_batch(np.zeros((5, 14)), np.ones((5, 1)), ModelParams().pack(),"
    " dyn.mesh_tables(ModelParams(), 8), 8);"
    "print(time.perf_counter() - t)"
)


def _build(tmp: Path) -> tuple[Path | None, Path | None, str]:
    """Compile the anchor and the clock probe; (anchor, probe, message)."""
    gcc = shutil.which("gcc")
    if gcc is None:
        return None, None, "gcc not found: the C anchor is not built"
    probe_src = tmp / "clock.c"
    probe_src.write_text(CLOCK_PROBE)
    probe = tmp / "clock"
    ok = subprocess.run([gcc, "-O1", "-o", str(probe), str(probe_src)], capture_output=True)
    probe = probe if ok.returncode == 0 else None
    if not ANCHOR.is_file():
        return None, probe, f"{ANCHOR} not found: the C anchor is not built"
    exe = tmp / "kernel_avx2"
    cmd = [gcc, "-O3", "-march=native", "-ffp-contract=off", "-o", str(exe), str(ANCHOR), "-lm"]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        return None, probe, f"the C anchor did not build: {res.stderr.strip().splitlines()[-1:]}"
    return exe, probe, "built with: " + " ".join(cmd[:5]) + " (in a temporary directory)"


# The anchor's check reads only s[12]; these edits make it keep and compare all 14 states.
_FULL_STATE_EDITS = (
    ("double ssum=0, res[1024];", "double ssum=0, res[1024][NS];"),
    ("res[l]=s[12]; }", "for(int i=0;i<NS;i++) res[l][i]=s[i]; }"),
    ("for(int q=0;q<4;q++) if (s[12][q]!=res[4*g+q]) bad++; }",
     "for(int q=0;q<4;q++) for(int i=0;i<NS;i++) if (s[i][q]!=res[4*g+q][i]) bad++; }"),
)


def _build_full_state(tmp: Path) -> Path | None:
    """The anchor with all 14 states kept (see the module docstring), or None."""
    gcc = shutil.which("gcc")
    if gcc is None or not ANCHOR.is_file():
        return None
    text = ANCHOR.read_text()
    for old, new in _FULL_STATE_EDITS:
        if text.count(old) != 1:
            return None  # the anchor changed: no like-for-like variant
        text = text.replace(old, new)
    src, exe = tmp / "kernel_avx2_full.c", tmp / "kernel_avx2_full"
    src.write_text(text)
    cmd = [gcc, "-O3", "-march=native", "-ffp-contract=off", "-o", str(exe), str(src), "-lm"]
    return exe if subprocess.run(cmd, capture_output=True).returncode == 0 else None


def _run_anchor(exe: Path, periods: int) -> tuple[float, float, int]:
    out = subprocess.run([str(exe), str(N_BATCH), str(periods), str(B)], capture_output=True,
                         text=True, check=True).stdout
    m = re.search(r"scalar ([\d.]+) us.*AVX2x4 ([\d.]+) us.*bit-identical: (\d+)", out)
    return float(m.group(1)), float(m.group(2)), int(m.group(3))


def _cpu() -> tuple[str, float, set[str]]:
    name, mhz, flags = "unknown CPU", float("nan"), set()
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return name, mhz, flags
    if m := re.search(r"model name\s*:\s*(.+)", text):
        name = m.group(1).strip()
    if m := re.search(r"cpu MHz\s*:\s*([\d.]+)", text):
        mhz = float(m.group(1))
    if m := re.search(r"flags\s*:\s*(.+)", text):
        flags = set(m.group(1).split())
    return name, mhz, flags


def _compiled_flops_per_step(uniform: bool) -> tuple[int, str]:
    """Packed add/sub/mul instructions of one step of a SIMD lane loop (per LANES lanes)."""
    w, tab = np.zeros(dyn.W_SIZE), dyn.mesh_tables(ModelParams(), 8)
    if uniform:  # a fresh compile: cached code has no asm
        block = numba.njit(dyn._ublock_steps.py_func)
        block(w, w[dyn.W_C * dyn.LANES : (dyn.W_C + dyn.NC) * dyn.LANES : dyn.LANES], tab, 8)
    else:
        block = numba.njit(dyn._block_steps.py_func)
        block(w, tab, 8)
    asm = block.inspect_asm(block.signatures[0])
    packed = sum(len(re.findall(rf"\b{op}pd\b", asm)) for op in ("vmul", "vadd", "vsub"))
    scalar = sum(len(re.findall(rf"\b{op}sd\b", asm)) for op in ("vmul", "vadd", "vsub"))
    regs = "zmm" if "zmm" in asm else ("ymm" if "ymm" in asm else "xmm")
    fused = len(re.findall(r"\bvfn?m(add|sub)", asm))
    return packed, (f"{packed} packed add/sub/mul on {regs} per {dyn.LANES} lanes, {scalar} scalar "
                    f"(once per step for all lanes if uniform), {fused} fma")


def part1(args) -> None:
    threads = numba.config.NUMBA_NUM_THREADS
    p = ModelParams()
    tab = dyn.mesh_tables(p, N_BATCH)
    P = args.periods
    om = np.ascontiguousarray((1.2 + 0.001 * np.arange(B))[:, None] * np.ones((1, P)))
    cs = np.ascontiguousarray(np.repeat(p.pack()[None, :], B, axis=0))  # one shared row
    cs_lane = cs.copy()  # rows that differ bitwise, the same work: the per-lane loop
    cs_lane[1::2, dyn.C_FM] = np.nextafter(cs_lane[1::2, dyn.C_FM], np.inf)
    x0 = np.zeros((B, dyn.N_STATE))
    out = np.empty((B, P, dyn.N_STATE))
    out1 = np.empty((P, dyn.N_STATE))

    def scalar():
        for j in range(B):
            dyn.advance(x0[j].copy(), om[j], cs[j], tab, N_BATCH, out1)

    def batch(n_threads, coefs=cs):
        numba.set_num_threads(n_threads)
        dyn.advance_batch(x0.copy(), om, coefs, tab, N_BATCH, out)

    t = time.perf_counter()
    scalar()
    batch(1, cs_lane)
    batch(threads)
    batch(1)
    warm = time.perf_counter() - t  # loads the cache (or compiles); not in any figure below
    # both lane loops are bit-identical to the scalar kernel (asserted, not assumed)
    ref = np.empty((P, dyn.N_STATE))
    for coefs in (cs, cs_lane):
        batch(1, coefs)
        dyn.advance(x0[B - 1].copy(), om[B - 1], coefs[B - 1], tab, N_BATCH, ref)
        assert np.array_equal(out[B - 1], ref)

    with tempfile.TemporaryDirectory() as tmp:
        exe, probe, msg = _build(Path(tmp))
        full = _build_full_state(Path(tmp)) if exe is not None else None
        keys = ("scalar", "batch1", "batch1_lane", "batchN", "c_scalar", "c_avx2", "c_scalar_full",
                "c_avx2_full", "ghz")
        times = {k: [] for k in keys}
        bad = 0
        for _ in range(args.repeats):  # interleaved rounds: every method sees the same load
            times["scalar"].append(best_of(scalar, 1))
            times["batch1"].append(best_of(lambda: batch(1), 1))
            times["batch1_lane"].append(best_of(lambda: batch(1, cs_lane), 1))
            times["batchN"].append(best_of(lambda: batch(threads), 1))
            for suffix, path in (("", exe), ("_full", full)):
                if path is not None:
                    cs_us, cv_us, nbad = _run_anchor(path, P)
                    times["c_scalar" + suffix].append(cs_us)
                    times["c_avx2" + suffix].append(cv_us)
                    bad = max(bad, nbad)
            if probe is not None:
                ghz = subprocess.run([str(probe)], capture_output=True, text=True).stdout
                times["ghz"].append(float(ghz))
    numba.set_num_threads(threads)

    per = B * P
    us = {k: min(v) / per * 1e6 for k, v in times.items()
          if v and k in ("scalar", "batch1", "batch1_lane", "batchN")}
    for k in ("c_scalar", "c_avx2", "c_scalar_full", "c_avx2_full"):
        if times[k]:
            us[k] = min(times[k])
    name, mhz, flags = _cpu()
    print(f"part 1: B = {B} trajectories, N = {N_BATCH} steps/period, P = {P} periods, "
          f"ω differs per trajectory; best of {args.repeats} interleaved rounds")
    print(f"CPU: {name}, {os.cpu_count()} logical CPUs, numba threads {threads}")
    print(f"C anchor: {msg}")
    rows = [
        ("gear_env scalar kernel (dynamics.advance), 1 core", "scalar"),
        ("gear_env SIMD batch, per-lane coefficients, 1 core", "batch1_lane"),
        ("gear_env SIMD batch, uniform coefficients, 1 core", "batch1"),
        (f"gear_env SIMD batch, uniform coefficients, {threads} threads", "batchN"),
        ("C anchor as shipped (x13 only), scalar, gcc -O3", "c_scalar"),
        ("C anchor as shipped (x13 only), AVX2 4 lanes", "c_avx2"),
        ("C anchor, all 14 states kept, scalar, gcc -O3", "c_scalar_full"),
        ("C anchor, all 14 states kept, AVX2 4 lanes", "c_avx2_full"),
    ]
    print(f"{'kernel':58s} {'µs/traj-period':>15s} {'ns/RK4 step':>12s}")
    for label, key in rows:
        if key in us:
            print(f"{label:58s} {us[key]:15.2f} {us[key] * 1e3 / N_BATCH:12.1f}")
    print(f"SIMD batch (1 core) vs gear_env scalar: {us['scalar'] / us['batch1']:.2f}x faster uniform, "
          f"{us['scalar'] / us['batch1_lane']:.2f}x per-lane; uniform vs per-lane: "
          f"{us['batch1_lane'] / us['batch1']:.2f}x; uniform, {threads} threads vs 1: "
          f"{us['batch1'] / us['batchN']:.2f}x")
    for suffix, what in (("", "as shipped"), ("_full", "all 14 states")):
        if "c_avx2" + suffix not in us:
            continue
        c_s, c_v = us["c_scalar" + suffix], us["c_avx2" + suffix]
        print(f"vs C anchor {what}: uniform batch {c_s / us['batch1']:.2f}x C scalar (target >= 3), "
              f"{c_v / us['batch1']:.2f} of C AVX2's rate (target >= 0.8); per-lane batch "
              f"{c_s / us['batch1_lane']:.2f}x C scalar, {c_v / us['batch1_lane']:.2f} of C AVX2; "
              f"C AVX2 vs C scalar {c_s / c_v:.2f}x; gear_env scalar {c_s / us['scalar']:.2f} of C scalar")
    if "c_avx2_full" not in us and exe is not None:
        print("C anchor with all 14 states: not built (the anchor's text changed)")
    if exe is not None:
        print(f"C lanes not bit-identical: {bad}")

    compiled, how = _compiled_flops_per_step(uniform=True)
    compiled_lane, how_lane = _compiled_flops_per_step(uniform=False)
    gflops = FLOPS_STEP * N_BATCH / (us["batch1"] * 1e-6) / 1e9
    print(f"flops per RK4 step: {FLOPS_STEP} as written (RHS {FLOPS_RHS} × 4 + stage updates "
          f"{FLOPS_STEP - 4 * FLOPS_RHS}); compiled, uniform loop: {how}; per-lane loop: "
          f"{how_lane} ({compiled} and {compiled_lane} per lane-step: common subexpressions merged, "
          "coefficient-only products scalar in the uniform loop)")
    width = 8 if "avx512f" in flags else (4 if "avx2" in flags or "avx" in flags else 2)
    fma = 2 if "fma" in flags else 1
    units = 2
    ghz = max(times["ghz"]) if times["ghz"] else mhz / 1e3
    src = "measured by a chain of 3-cycle integer multiplies" if times["ghz"] else "cpuinfo 'cpu MHz'"
    peak = ghz * width * fma * units
    ceiling = ghz * 4 * units  # 256-bit add/mul on 2 ports, no contraction (bit-identity)
    print(f"GFLOP/s, uniform batch, 1 core: {gflops:.1f} (as written), "
          f"{compiled * N_BATCH / us['batch1'] / 1e3:.1f} "
          f"(as compiled); SIMD batch on {threads} threads: {gflops * us['batch1'] / us['batchN']:.1f}")
    print(f"peak, 1 core: {peak:.1f} GFLOP/s = {ghz:.2f} GHz ({src}; cpuinfo says {mhz / 1e3:.2f}) "
          f"× {width} doubles ({'AVX-512' if width == 8 else 'AVX2'}) × {fma} (FMA) × {units} FMA units "
          f"(assumed: Skylake-SP and later server cores have 2) -> {gflops / peak:.1%} of peak "
          f"(as written), {compiled * N_BATCH / us['batch1'] / 1e3 / peak:.1%} (as compiled)")
    print(f"ceiling for this kernel's arithmetic (no contraction, 4-lane ymm, {units} add/mul ports "
          f"assumed): {ceiling:.1f} GFLOP/s -> "
          f"{compiled * N_BATCH / us['batch1'] / 1e3 / ceiling:.1%} of it as compiled")
    print(f"cache load / first call before timing: {warm:.1f} s (not in the figures)")


def part2(args) -> None:
    numba.set_num_threads(1)
    p = ModelParams()
    x0 = np.zeros(dyn.N_STATE)
    periods = 1000 if args.quick else 4000
    dyn.period_map(x0, np.full(2, OMEGA), params=p, steps_per_period=N)  # compile/load
    kernel = best_of(lambda: dyn.period_map(x0, np.full(periods, OMEGA), params=p, steps_per_period=N), 5)
    k_rate = periods / kernel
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

    np_rate = n_np / best_of(numpy_rk4, 2)
    print(f"\npart 2: one trajectory, ω = {OMEGA}, N = {N} RK4 steps/period, 1 core")
    print(f"{'method':44s} {'periods/s':>12s} {'µs/period':>11s} {'kernel is x faster':>19s}")
    for name, rate in [
        ("gear_env numba RK4 (dynamics.period_map)", k_rate),
        ("scipy solve_ivp DOP853 rtol=1e-8 atol=1e-10", ivp_rate),
        ("scipy solve_ivp DOP853 rtol=1e-10 (tests)", ivp_tight_rate),
        ("Python/numpy RK4 loop, same RHS", np_rate),
    ]:
        print(f"{name:44s} {rate:12.1f} {1e6 / rate:11.2f} {k_rate / rate:19.1f}")
    print(f"kernel: {kernel / (periods * N) * 1e9:.1f} ns per RK4 step (4 RHS evaluations)")
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5, help="interleaved timing rounds (best of)")
    ap.add_argument("--periods", type=int, default=200, help="periods per trajectory in part 1")
    ap.add_argument("--no-baselines", action="store_true", help="skip part 2 (solve_ivp, numpy)")
    ap.add_argument("--quick", action="store_true", help="fewer periods in part 2")
    args = ap.parse_args()
    if args.repeats < 1 or args.periods < 1:
        ap.error(f"--repeats and --periods must be >= 1, got {args.repeats} and {args.periods}")
    part1(args)
    if not args.no_baselines:
        part2(args)
    compile_s = cold_compile_seconds(COMPILE_CODE)
    print(f"\nnumba cold compile of the scalar and batched kernels (empty cache, fresh process): "
          f"{compile_s:.1f} s; later runs load the cache")


if __name__ == "__main__":
    main()
