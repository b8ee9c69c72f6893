"""Divergence checks of a finished kernel run: find the period that blew up, and raise.

The error and its wording are :mod:`gear_env._validate`'s (``DivergenceError``,
``divergence_error``), which imports nothing of the package; this module re-runs the
trajectory with :mod:`gear_env.dynamics` to name the period.
"""

from __future__ import annotations

import numpy as np

from gear_env import _validate as v
from gear_env import dynamics as dyn
from gear_env._validate import DivergenceError

__all__ = ["DivergenceError", "check_run", "locate_divergence"]


def locate_divergence(x0, omegas, params, steps_per_period: int) -> tuple[int, np.ndarray]:
    """Re-run one trajectory, recording every period; return (1-based period, state).

    Only called after a run was found diverged, so its cost is that of the run once.
    """
    om = np.asarray(omegas, dtype=np.float64)
    pts = dyn.period_map(x0, om, params=params, steps_per_period=steps_per_period)
    bad = np.flatnonzero(v.bad_rows(pts))
    k = int(bad[0]) if bad.size else om.shape[0] - 1
    return k + 1, pts[k]


def check_run(states, *, x0, omegas, params, steps_per_period: int, omega: float) -> None:
    """Raise `DivergenceError` if any row of ``states`` (from the run x0, omegas) diverged."""
    if not np.any(v.bad_rows(states)):
        return
    period, state = locate_divergence(x0, omegas, params, steps_per_period)
    raise v.divergence_error(period, omega, steps_per_period, state)
