"""One-sentence argument checks shared by every layer.

Each helper returns the value converted to the expected type, or raises ``ValueError``
with a sentence naming the argument, its value and what was expected. The CLI prints
that sentence and exits with code 2.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

import numpy as np


def _number(name: str, value: Any) -> float:
    if isinstance(value, bool):
        raise ValueError(f"`{name}` must be a number, got {value!r}.")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"`{name}` must be a number, got {value!r}.") from None
    if not math.isfinite(x):
        raise ValueError(f"`{name}` must be a finite number, got {value!r}.")
    return x


def finite(name: str, value: Any) -> float:
    """Return ``value`` as a float, or raise if it is not a finite number."""
    return _number(name, value)


def positive(name: str, value: Any) -> float:
    """Return ``value`` as a float, or raise unless it is finite and > 0."""
    x = _number(name, value)
    if x <= 0.0:
        raise ValueError(f"`{name}` must be a finite number > 0, got {value!r}.")
    return x


def nonnegative(name: str, value: Any) -> float:
    """Return ``value`` as a float, or raise unless it is finite and >= 0."""
    x = _number(name, value)
    if x < 0.0:
        raise ValueError(f"`{name}` must be a finite number >= 0, got {value!r}.")
    return x


def in_range(name: str, value: Any, lo: float, hi: float) -> float:
    """Return ``value`` as a float, or raise unless lo <= value <= hi."""
    x = _number(name, value)
    if not lo <= x <= hi:
        raise ValueError(f"`{name}` must be between {lo} and {hi}, got {value!r}.")
    return x


def integer_at_least(name: str, value: Any, lo: int) -> int:
    """Return ``value`` as an int, or raise unless it is an integer >= lo."""
    if isinstance(value, bool):
        raise ValueError(f"`{name}` must be an integer >= {lo}, got {value!r}.")
    try:
        as_float = float(value)
        as_int = int(as_float)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"`{name}` must be an integer >= {lo}, got {value!r}.") from None
    if as_int != as_float or as_int < lo:
        raise ValueError(f"`{name}` must be an integer >= {lo}, got {value!r}.")
    return as_int


def choice(name: str, value: Any, options: Iterable[str]) -> str:
    """Return ``value``, or raise unless it is one of ``options``."""
    opts = tuple(options)
    if value not in opts:
        listed = ", ".join(repr(o) for o in opts)
        raise ValueError(f"`{name}` must be one of {listed}, got {value!r}.")
    return value


# ----------------------------------------------------------------------------------
# Divergence (issue 11): a run that blows up is reported, never returned as NaN
# ----------------------------------------------------------------------------------

DIVERGENCE_LIMIT = 1e3  # |x| beyond this counts as blown up: the env's limit
# RK4 is stable for |λ h| < 2.78; the fastest mode of the default model has
# |λ| ≈ sqrt(k71 + k22 + k52) ≈ 1.25, so steps h = 2π/(Ω N) above 1 are the likely
# cause of a blow-up (measured: N = 256 diverges for ω ≤ 0.008, h ≥ 3.1).
COARSE_STEP = 1.0


class DivergenceError(ValueError):
    """The integration left the finite, bounded region (|x| ≤ 1e3) of the model.

    Attributes:
        period: 1-based mesh period at whose end the state was first non-finite or
            beyond `DIVERGENCE_LIMIT`.
        cause: What went wrong, in words (names ω and the step when it is the step).
        fix: What to change.
        omega: The nominal mesh frequency of the run.
    """

    def __init__(self, period: int, cause: str, fix: str, omega: float | None = None):
        self.period = int(period)
        self.cause = cause
        self.fix = fix
        self.omega = omega
        super().__init__(f"diverged at period {self.period}: {cause}; {fix}.")


def bad_rows(states) -> np.ndarray:
    """Boolean mask over the last axis' rows: non-finite or |x| > `DIVERGENCE_LIMIT`."""
    s = np.asarray(states, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        return ~np.all(np.isfinite(s) & (np.abs(s) <= DIVERGENCE_LIMIT), axis=-1)


def divergence_error(period: int, omega: float, steps_per_period: int, state=None) -> DivergenceError:
    """The `DivergenceError` for a run at ω with N steps that broke down at ``period``."""
    h = 2.0 * math.pi / (omega * steps_per_period)
    if state is not None and np.all(np.isfinite(state)):
        what = f"|x| reached {float(np.max(np.abs(state))):.3g} > {DIVERGENCE_LIMIT:g}"
    else:
        what = "the state became non-finite"
    if h > COARSE_STEP:
        need = math.ceil(2.0 * math.pi / (omega * COARSE_STEP))
        return DivergenceError(
            period,
            f"ω = {omega:g} with {steps_per_period} steps per period is too coarse "
            f"(RK4 step h = 2π/(ωN) = {h:.3g} in τ; {what})",
            f"raise `steps_per_period` to at least {need}",
            omega,
        )
    return DivergenceError(
        period,
        f"at ω = {omega:g} {what} with a fine step (h = {h:.3g})",
        "check the model parameters (forcing f_at Ω², damping) and the initial state",
        omega,
    )
