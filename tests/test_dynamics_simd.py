"""The SIMD block kernel is bit-identical to the scalar kernel, lane by lane (issue 12).

The reference for every lane is the scalar one-trajectory loop (``dyn.advance``), run on
that lane's own state, coefficients and mesh frequencies. Equality is exact
(``np.array_equal`` with NaN positions compared), never a tolerance.
"""

import math

import numba
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gear_env import dynamics as dyn
from gear_env.noise import mesh_frequencies
from gear_env.params import ModelParams

N = 16  # few steps per period keep the suite fast; the arithmetic is the same for any N


def _scalar(x0, omegas, coefs, tab, n):
    """Each row alone through the scalar kernel: (B, P, 14) points."""
    out = np.empty((x0.shape[0], omegas.shape[1], dyn.N_STATE))
    for j in range(x0.shape[0]):
        x = x0[j].copy()
        dyn.advance(x, omegas[j], np.ascontiguousarray(coefs[j]), tab, n, out[j])
    return out


def _uniform_batch(batch: int, periods: int, seed: int):
    """Random states and noisy Ω_k per row, one shared coefficient row (the uniform block)."""
    rng = np.random.default_rng(seed)
    p = ModelParams(mu=rng.uniform(0.0, 1.0), f_m=rng.uniform(0.0, 0.3))
    nominal = rng.uniform(0.4, 1.6, batch)
    variance = rng.choice([0.0, 0.00522, 0.0522], batch)
    omegas = np.stack([mesh_frequencies(w, v, periods, rng) for w, v in zip(nominal, variance, strict=True)])
    x0 = rng.normal(0.0, 0.5, (batch, dyn.N_STATE))
    return x0, omegas, p.pack(), dyn.mesh_tables(p, N)


def _mixed_batch(batch: int, periods: int, seed: int):
    """Random states, per-row μ, Δξ, f_m, b, k_i2 and noisy Ω_k: nothing shared by rows."""
    rng = np.random.default_rng(seed)
    p = ModelParams()
    coefs = np.repeat(p.pack()[None, :], batch, axis=0)
    coefs[:, dyn.C_MU] = rng.uniform(0.0, 1.0, batch)
    coefs[:, dyn.C_DXI] = rng.uniform(0.0, 0.2, batch)
    coefs[:, dyn.C_FM] = rng.uniform(0.0, 0.3, batch)
    coefs[:, dyn.C_B] = rng.uniform(0.5, 1.5, batch)
    coefs[:, dyn.C_K2 : dyn.C_K2 + 7] *= rng.uniform(0.8, 1.2, (batch, 7))
    nominal = rng.uniform(0.4, 1.6, batch)
    variance = rng.choice([0.0, 0.00522, 0.0522], batch)
    omegas = np.stack([mesh_frequencies(w, v, periods, rng) for w, v in zip(nominal, variance, strict=True)])
    x0 = rng.normal(0.0, 0.5, (batch, dyn.N_STATE))
    return x0, omegas, coefs, dyn.mesh_tables(p, N)


@pytest.mark.parametrize("batch", [1, 2, 3, 4, 5, 7, 9, 13])
def test_batch_bit_identical_to_scalar_for_any_batch_size(batch):
    x0, om, cs, tab = _mixed_batch(batch, 40, seed=batch)
    got = dyn.period_map_batch(x0, om, cs, tab, N)
    assert np.array_equal(got, _scalar(x0, om, cs, tab, N))


def test_block_forms_agree_and_advance_in_place():
    x0, om, cs, tab = _mixed_batch(6, 25, seed=3)
    ref = _scalar(x0, om, cs, tab, N)
    # rows form, two calls over disjoint row ranges, recording from period 5 on
    xs = x0.copy()
    out = np.full((6, 20, dyn.N_STATE), np.nan)
    dyn.advance_rows_nb(xs, om, cs, 0, 1, tab, N, out, 5)
    dyn.advance_rows_nb(xs, om, cs, 1, 6, tab, N, out, 5)
    assert np.array_equal(out, ref[:, 5:]) and np.array_equal(xs, ref[:, -1])
    # structure-of-arrays form
    X = np.ascontiguousarray(x0.T)
    out_soa = np.empty((25, dyn.N_STATE, 6))
    dyn.advance_block_nb(X, np.ascontiguousarray(om.T), np.ascontiguousarray(cs.T), tab, N, out_soa, 0)
    assert np.array_equal(out_soa, ref.transpose(1, 2, 0)) and np.array_equal(X.T, ref[:, -1])
    # the hot-loop wrapper
    xs = x0.copy()
    out = np.empty((6, 25, dyn.N_STATE))
    dyn.advance_batch(xs, om, cs, tab, N, out)
    assert np.array_equal(out, ref)


def test_diverging_lane_leaves_the_others_alone_and_matches_scalar():
    x0, om, cs, tab = _mixed_batch(7, 60, seed=5)
    cs[2, dyn.C_XI1 : dyn.C_XI1 + 7] = -3.0  # negative damping: lane 2 grows without bound
    x0[5] = 1e308  # lane 5 overflows to inf, then inf - inf = NaN
    got = dyn.period_map_batch(x0, om, cs, tab, N)
    ref = _scalar(x0, om, cs, tab, N)
    assert not np.all(np.isfinite(got[2, -1])) and not np.all(np.isfinite(got[5, -1]))
    assert np.array_equal(got, ref, equal_nan=True)
    assert np.array_equal(np.signbit(got), np.signbit(ref))  # same ±inf (and NaN signs)
    healthy = [0, 1, 3, 4, 6]
    assert np.all(np.isfinite(got[healthy]))
    alone = dyn.period_map_batch(x0[healthy], om[healthy], cs[healthy], tab, N)
    assert np.array_equal(got[healthy], alone)


@pytest.mark.parametrize("batch", [1, 3, 4, 5, 7, 9, 13])
def test_uniform_coefficient_block_bit_identical_to_scalar(batch):
    # One (NC,) row for every trajectory: the blocks run the uniform-coefficient loop.
    x0, om, c, tab = _uniform_batch(batch, 40, seed=100 + batch)
    rows = np.repeat(c[None, :], batch, axis=0)
    ref = _scalar(x0, om, rows, tab, N)
    assert np.array_equal(dyn.period_map_batch(x0, om, c, tab, N), ref)
    assert np.array_equal(dyn.period_map_batch(x0, om, rows, tab, N), ref)  # equal (B, NC) rows


def test_uniform_block_with_diverging_lanes_matches_scalar():
    x0, om, c, tab = _uniform_batch(7, 60, seed=11)
    c = c.copy()
    c[dyn.C_XI1 : dyn.C_XI1 + 7] = -0.2  # negative damping for all: every lane grows
    x0[5] = 1e308  # lane 5 overflows to inf, then NaN, in the first block's second half
    x0[0] = 0.0  # and lane 0 starts at rest
    got = dyn.period_map_batch(x0, om, c, tab, N)
    ref = _scalar(x0, om, np.repeat(c[None, :], 7, axis=0), tab, N)
    assert not np.all(np.isfinite(got[5, -1]))
    assert np.array_equal(got, ref, equal_nan=True)
    assert np.array_equal(np.signbit(got), np.signbit(ref))
    alone = dyn.period_map_batch(x0[[1, 2, 3]], om[[1, 2, 3]], c, tab, N)
    assert np.array_equal(got[[1, 2, 3]], alone, equal_nan=True)


def test_lane_loop_choice_follows_the_coefficient_rows_bit_for_bit():
    # The uniform loop runs only if all lanes' rows are the same float64s: a row that
    # differs in one ulp, or in the sign of a zero, or holds a NaN, selects the per-lane
    # loop; either way the block's result is the scalar kernel's.
    x0, om, c, tab = _uniform_batch(4, 3, seed=2)
    c = c.copy()
    c[dyn.C_FM] = 0.0
    w = np.empty(dyn.W_SIZE)
    for q in range(dyn.LANES):
        dyn.set_lane_coefs_nb(w, q, c)
    assert dyn.lanes_share_coefs_nb(w)
    variants = []
    for k, value in ((dyn.C_MU, np.nextafter(c[dyn.C_MU], 2.0)), (dyn.C_FM, -0.0), (dyn.C_MU, np.nan)):
        d = c.copy()
        d[k] = value
        dyn.set_lane_coefs_nb(w, 3, d)
        assert not dyn.lanes_share_coefs_nb(w), value
        dyn.set_lane_coefs_nb(w, 3, c)
        variants.append(np.stack([c, c, c, d]))
    assert dyn.lanes_share_coefs_nb(w)
    for rows in [np.stack([c] * 4), *variants]:
        got = dyn.period_map_batch(x0, om, rows, tab, N)
        assert np.array_equal(got, _scalar(x0, om, rows, tab, N), equal_nan=True)


def test_block_primitives_give_the_same_bits_in_either_lane_loop():
    # block_period_nb on four lanes that share a row (the uniform loop), then on the
    # same lanes with lane 3's Δξ changed (the per-lane loop): lanes 0..2 must not
    # change a bit, and every lane is the scalar kernel's.
    x0, om, c, tab = _uniform_batch(4, 5, seed=8)
    d = c.copy()
    d[dyn.C_DXI] += 0.05
    runs = []
    for last in (c, d):
        w = np.empty(dyn.W_SIZE)
        for q in range(dyn.LANES):
            dyn.set_lane_state_nb(w, q, x0[q])
            dyn.set_lane_coefs_nb(w, q, c if q < 3 else last)
        for k in range(om.shape[1]):
            for q in range(dyn.LANES):
                dyn.set_lane_period_nb(w, q, om[q, k], N)
            dyn.block_period_nb(w, tab, N)
        xs = np.empty((dyn.LANES, dyn.N_STATE))
        for q in range(dyn.LANES):
            dyn.get_lane_state_nb(w, q, xs[q])
        runs.append(xs)
    ref = _scalar(x0, om, np.stack([c, c, c, d]), tab, N)[:, -1]
    assert np.array_equal(runs[0][:3], runs[1][:3]) and np.array_equal(runs[1], ref)
    assert not np.array_equal(runs[0][3], runs[1][3])  # lane 3 did get its own Δξ


def test_backlash_is_the_three_branch_form():
    # f(x) = x − clamp(x, −b, b), branch-free, equals x − b / 0 / x + b bit for bit
    # (sign of zero included) for finite and infinite x.
    rng = np.random.default_rng(0)
    for b in (1.0, 0.37):
        xs = np.concatenate([
            rng.normal(0.0, 2.0, 2000),
            [-b, b, -0.0, 0.0, np.nextafter(b, 2), np.nextafter(b, 0), np.nextafter(-b, -2),
             np.nextafter(-b, 0), 1e300, -1e300, np.inf, -np.inf],
        ])  # fmt: skip
        for x in xs:
            want = x - b if x > b else (x + b if x < -b else 0.0)
            got = dyn._backlash(x, b)
            assert got == want and np.signbit(got) == np.signbit(want), (x, b)
    assert np.isnan(dyn._backlash(np.nan, 1.0))  # a NaN state stays NaN in every lane


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    batch=st.integers(1, 11),
    seed=st.integers(0, 2**31 - 1),
    mu=st.floats(0.0, 2.0),
    dxi=st.floats(0.0, 1.0),
    b=st.floats(0.1, 2.0),
)
def test_property_uniform_coefficients_bit_identical(batch, seed, mu, dxi, b):
    x0, om, c, tab = _uniform_batch(batch, 6, seed)
    c = c.copy()
    c[dyn.C_MU], c[dyn.C_DXI], c[dyn.C_B] = mu, dxi, b
    got = dyn.period_map_batch(x0, om, c, tab, N)
    assert np.array_equal(got, _scalar(x0, om, np.repeat(c[None, :], batch, axis=0), tab, N), equal_nan=True)


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    batch=st.integers(1, 11),
    seed=st.integers(0, 2**31 - 1),
    omega=st.floats(0.05, 3.0),
    mu=st.floats(0.0, 2.0),
    dxi=st.floats(0.0, 1.0),
)
def test_property_any_parameters_bit_identical(batch, seed, omega, mu, dxi):
    x0, om, cs, tab = _mixed_batch(batch, 6, seed)
    om[0] = omega
    cs[-1, dyn.C_MU] = mu
    cs[-1, dyn.C_DXI] = dxi
    got = dyn.period_map_batch(x0, om, cs, tab, N)
    assert np.array_equal(got, _scalar(x0, om, cs, tab, N), equal_nan=True)


def _host_has_avx2() -> bool:
    try:
        with open("/proc/cpuinfo") as fh:
            return " avx2" in fh.read()
    except OSError:
        return False


@pytest.mark.skipif(not _host_has_avx2(), reason="the packed-register check needs an AVX2 host")
def test_lane_loop_is_vectorised_and_nothing_is_fused():
    # numba cannot inspect cached code, so the kernel's own Python bodies are compiled
    # afresh here (same source, same flags: fastmath off).
    w = np.zeros(dyn.W_SIZE)
    tab = dyn.mesh_tables(ModelParams(), 8)
    block = numba.njit(dyn._block_steps.py_func)
    block(w, tab, 8)
    asm = block.inspect_asm(block.signatures[0])
    assert asm.count("vmulpd") >= 100 and asm.count("vmulsd") < 10  # packed, not scalar
    assert "ymm" in asm or "zmm" in asm
    assert "vfmadd" not in asm  # no contraction: the same roundings as the scalar loop
    ublock = numba.njit(dyn._ublock_steps.py_func)
    ublock(w, w[dyn.W_C * dyn.LANES : (dyn.W_C + dyn.NC) * dyn.LANES : dyn.LANES], tab, 8)
    asm = ublock.inspect_asm(ublock.signatures[0])
    # packed lanes; the few scalar products are the coefficient-only ones (2 ξ, μ λ, ...)
    # computed once per step for all lanes
    assert asm.count("vmulpd") >= 100 and asm.count("vmulsd") < 40
    assert "vbroadcastsd" in asm and "vfmadd" not in asm
    scalar = numba.njit(dyn._advance.py_func)
    scalar(np.zeros(14), np.ones(1), ModelParams().pack(), tab, 8, np.empty((1, 14)), 0)
    asm = scalar.inspect_asm(scalar.signatures[0])
    assert asm.count("vmulsd") >= 100 and "vfmadd" not in asm


def test_lyapunov_twins_in_lanes_match_a_scalar_benettin_run():
    # Benettin's method written out with the scalar kernel, one period at a time, against
    # the sweep (twins and 2 runs per SIMD block, an odd count of runs): equal exponents.
    from gear_env.analysis.lyapunov import lyapunov_sweep

    p, n, transient, periods, d0 = ModelParams(), 16, 5, 12, 1e-8
    grid = [0.55, 1.07, 1.2]
    lam, _ = lyapunov_sweep(p, grid, variance=0.00522, seed=4, transient=transient,
                            n_periods=periods, steps_per_period=n, d0=d0)
    tab, c = dyn.mesh_tables(p, n), p.pack()
    e = d0 / np.sqrt(dyn.N_STATE)
    for w, got in zip(grid, lam, strict=True):
        om = mesh_frequencies(w, 0.00522, transient + periods, np.random.default_rng(4))
        x, one = np.zeros(dyn.N_STATE), np.empty((1, dyn.N_STATE))
        dyn.advance(x, om[:transient], c, tab, n, np.empty((transient, dyn.N_STATE)))
        y, s, tau = x + e, 0.0, 0.0
        for k in range(transient, transient + periods):
            dyn.advance(x, om[k : k + 1], c, tab, n, one)
            dyn.advance(y, om[k : k + 1], c, tab, n, one)
            tau += 2.0 * math.pi / om[k]
            d2 = 0.0
            for i in range(dyn.N_STATE):  # the kernel's summation order
                d2 += (y[i] - x[i]) * (y[i] - x[i])
            d = math.sqrt(d2)
            s += math.log(d / d0)
            y = x + (y - x) * (d0 / d)
        assert got == s / tau
