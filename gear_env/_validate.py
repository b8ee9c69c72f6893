"""One-sentence argument checks shared by every layer.

Each helper returns the value converted to the expected type, or raises ``ValueError``
with a sentence naming the argument, its value and what was expected. The CLI prints
that sentence and exits with code 2.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any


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
