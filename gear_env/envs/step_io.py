"""What each per-env phase of the step core reads and writes, out of its five inputs.

`step.step_serial`, `step.step_parallel_scalar` and `step.step_parallel` take the named
tuples `step.StepConfig`, `StepState`, `NoiseStream`, `StepOut` and `StepWork`
(`Core.run` builds them) and, once per call, take out of them the arrays of each per-env
phase: `PreIO` for `step._step_pre`, `PostIO` for `step._step_post`, `KernelIO` for the
kernel between them in `step._step_env` (the SIMD blocks of `step.step_parallel` take
the kernel's arrays as local variables instead: read as tuple fields in that loop's body
they cost 11 % of a step at 1024 envs). A compiled call passes a tuple field by field
(each array as its pointer, shape, strides, ...): with all five tuples a per-env call of
`_step_pre` passed ~290 values and cost ~360 ns (numba parallel loop, 1 thread), against
~170 ns for the separate arrays of the step core before the named tuples; with `PreIO`,
~140 values and ~170 ns. Only which arrays a phase is handed changes: the same arrays,
the same arithmetic, the same bits.

The builders are inlined (numba IR, ``inline="always"``) into the step loops: a parallel
loop passes a named tuple to its body field by field and rebuilds it there from the
constructor call that defines it, which it must find in the function of the loop.
"""

from __future__ import annotations

from collections import namedtuple

from numba import njit

PreIO = namedtuple("PreIO", (
    "a_in", "a", "omega0", "coef", "t", "z", "zlen", "zpos", "sd", "prev", "delta",
    "omegas", "om_steps", "status", "effort", "dxi",
))
PostIO = namedtuple("PostIO", (
    "pts", "win", "obs", "a", "omega0_n", "ratios", "x", "y", "t", "d", "period",
    "diverged", "effort", "rate", "rewards", "terminated", "truncated", "snoise", "snew",
))
KernelIO = namedtuple("KernelIO", (
    "x", "y", "omegas", "om_steps", "coef", "tab_index", "pts", "ypts", "kpi",
))


@njit(cache=True, inline="always")
def pre_io(st, noise, out, work):
    """The `PreIO` of a step's `StepState`, `NoiseStream`, `StepOut` and `StepWork`."""
    return PreIO(work.a_in, st.a, st.omega0, st.coef, st.t, noise.z, noise.zlen, noise.zpos,
                 noise.sd, noise.prev, out.delta, out.omegas, out.om_steps, out.status,
                 out.effort, out.dxi)


@njit(cache=True, inline="always")
def post_io(st, out, work):
    """The `PostIO` of a step's `StepState`, `StepOut` and `StepWork`."""
    return PostIO(work.pts, st.win, st.obs, st.a, st.omega0_n, work.ratios, st.x, st.y, st.t,
                  out.d, out.period, out.diverged, out.effort, out.rate, out.rewards,
                  out.terminated, out.truncated, st.snoise, work.snew)


@njit(cache=True, inline="always")
def kernel_io(st, out, work):
    """The `KernelIO` of a step's `StepState`, `StepOut` and `StepWork`."""
    return KernelIO(st.x, st.y, out.omegas, out.om_steps, st.coef, st.tab_index, work.pts,
                    work.ypts, st.kpi)
