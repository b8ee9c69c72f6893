"""Chaos analysis of the helical-gear model, shaped like ChaosTools.jl.

Submodules, imported on first use so that ``import gear_env.analysis`` stays cheap:

- :mod:`~gear_env.analysis.indicators`: the dispersion indicator and period finder.
- :mod:`~gear_env.analysis.lyapunov`: largest Lyapunov exponent (Benettin).
- :mod:`~gear_env.analysis.poincare`: Poincaré (stroboscopic) sections.
- :mod:`~gear_env.analysis.bifurcation`: bifurcation (orbit) diagrams.
- :mod:`~gear_env.analysis.regime`: regime classifier, chaotic windows, chaos onset.
- :mod:`~gear_env.analysis.timeseries`: time history, phase portrait, spectrum.
- :mod:`~gear_env.analysis.chaosmap`: 2-D chaos maps over ω × a parameter (``gear-env map``).
- :mod:`~gear_env.analysis.plotting`: figures (matplotlib, imported lazily).
- :mod:`~gear_env.analysis.reproduce`: ``gear-env reproduce`` (the driver); the paper's
  claims and the claim table in :mod:`~gear_env.analysis.claims`, the rendering of
  REPORT.md in :mod:`~gear_env.analysis.report`.
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "dispersion": "indicators",
    "best_period": "indicators",
    "dispersion_nb": "indicators",
    "lyapunov": "lyapunov",
    "finite_time_lyapunov": "lyapunov",
    "lyapunov_sweep": "lyapunov",
    "LyapunovResult": "lyapunov",
    "poincare_section": "poincare",
    "PoincareSection": "poincare",
    "bifurcation": "bifurcation",
    "BifurcationResult": "bifurcation",
    "classify": "regime",
    "classify_sweep": "regime",
    "RegimeResult": "regime",
    "chaotic_windows": "regime",
    "chaos_onset": "regime",
    "time_series": "timeseries",
    "chaos_map": "chaosmap",
    "ChaosMap": "chaosmap",
    "TimeSeries": "timeseries",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    """Import the submodule that defines ``name`` on first access."""
    if name in _EXPORTS:
        module = importlib.import_module(f"gear_env.analysis.{_EXPORTS[name]}")
        return getattr(module, name)
    raise AttributeError(f"module 'gear_env.analysis' has no attribute {name!r}")
