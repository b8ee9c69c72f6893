"""Statistics over runs and tasks with rliable (Agarwal et al., NeurIPS 2021).

``aggregate(scores; reps=2000, seed=0) -> {agent: {"iqm", "iqm_ci", "mean", "mean_ci",
"optimality_gap", "optimality_gap_ci", "runs"}}``

``scores`` maps an agent to a ``(runs, tasks)`` array of normalised scores (1 = the
reference, see ``agents.benchmark``). The point estimates are rliable's
``aggregate_iqm`` (mean of the middle 50 % of all run × task scores), ``aggregate_mean``
and ``aggregate_optimality_gap`` (mean shortfall below γ = 1); the 95 % intervals are
percentile intervals of rliable's *stratified* bootstrap (runs resampled within each
task). ``performance_profiles`` gives the fraction of runs with a score above τ, with
bootstrap bands; ``probability_of_improvement`` P(X > Y) for each pair of agents.

The bootstrap draws from a ``RandomState(seed)``, so the same scores give the same
intervals, bit for bit.

Reference: R. Agarwal, M. Schwarzer, P. S. Castro, A. Courville, M. G. Bellemare,
"Deep Reinforcement Learning at the Edge of the Statistical Precipice", NeurIPS 2021.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from rliable import library, metrics

from gear_env.analysis.plotting import pyplot, save_figure

#: Bootstrap replicates: the CI endpoints move by < 0.005 between seeds at 2000 on
#: 5 runs × 20 tasks (rliable's own default is 50000, for the paper's figures).
DEFAULT_REPS = 2000
CONFIDENCE = 0.95


def _check(scores: Mapping[str, Any]) -> dict[str, np.ndarray]:
    out = {}
    for name, s in scores.items():
        arr = np.asarray(s, dtype=np.float64)
        if arr.ndim != 2 or arr.shape[0] < 1 or arr.shape[1] < 1:
            raise ValueError(f"`scores[{name!r}]` must be a (runs, tasks) array, got shape {arr.shape}.")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"`scores[{name!r}]` must be finite numbers, got {arr.tolist()!r}.")
        out[name] = arr
    return out


class _GlobalSeed:
    """Seed numpy's global generator for the block, then restore it.

    rliable's ``StratifiedBootstrap.update_indices`` draws from ``np.random`` itself,
    whatever ``random_state`` it was given, so reproducible intervals need the global seed.
    """

    def __init__(self, seed: int):
        self.seed = seed

    def __enter__(self):
        self.saved = np.random.get_state()  # noqa: NPY002 (rliable reads the legacy global)
        np.random.seed(self.seed)  # noqa: NPY002
        self.warn = warnings.catch_warnings()
        self.warn.__enter__()
        # arch deprecates RandomState in favour of Generator; rliable passes a RandomState.
        warnings.simplefilter("ignore", FutureWarning)
        return self

    def __exit__(self, *exc):
        self.warn.__exit__(*exc)
        np.random.set_state(self.saved)  # noqa: NPY002
        return False


def _interval(score_dict, func, reps, seed):
    with _GlobalSeed(seed):
        return library.get_interval_estimates(
            score_dict, func, reps=reps, confidence_interval_size=CONFIDENCE,
            random_state=np.random.RandomState(seed))


def aggregate(scores: Mapping[str, Any], *, reps: int = DEFAULT_REPS, seed: int = 0) -> dict[str, Any]:
    """IQM, mean and optimality gap with stratified-bootstrap 95 % CIs, per agent.

    Args:
        scores: ``{agent: (runs, tasks) array}`` of normalised scores.
        reps: Bootstrap replicates.
        seed: Seed of the bootstrap.

    Returns:
        ``{agent: {"iqm", "iqm_ci": [lo, hi], "mean", "mean_ci", "optimality_gap",
        "optimality_gap_ci", "runs", "tasks"}}``.
    """
    data = _check(scores)

    def func(x):
        return np.array([metrics.aggregate_iqm(x), metrics.aggregate_mean(x),
                         metrics.aggregate_optimality_gap(x)])

    point, ci = _interval(data, func, reps, seed)
    out = {}
    for name, arr in data.items():
        p, c = point[name], ci[name]
        out[name] = {
            "iqm": float(p[0]), "iqm_ci": [float(c[0, 0]), float(c[1, 0])],
            "mean": float(p[1]), "mean_ci": [float(c[0, 1]), float(c[1, 1])],
            "optimality_gap": float(p[2]),
            "optimality_gap_ci": [float(c[0, 2]), float(c[1, 2])],
            "runs": int(arr.shape[0]), "tasks": int(arr.shape[1]),
        }
    return out


def performance_profiles(scores: Mapping[str, Any], taus: Sequence[float], *,
                         reps: int = DEFAULT_REPS, seed: int = 0) -> dict[str, dict[str, list]]:
    """Score distributions: the fraction of runs scoring above each τ, with 95 % bands."""
    data = _check(scores)
    with _GlobalSeed(seed):  # rliable's profile bootstrap takes no random_state
        point, ci = library.create_performance_profile(data, np.asarray(taus, dtype=float), reps=reps)
    return {name: {"tau": [float(t) for t in taus], "fraction": [float(x) for x in point[name]],
                   "ci_low": [float(x) for x in ci[name][0]],
                   "ci_high": [float(x) for x in ci[name][1]]} for name in data}


def probability_of_improvement(scores: Mapping[str, Any], pairs: Sequence[tuple[str, str]], *,
                               reps: int = DEFAULT_REPS, seed: int = 0) -> dict[str, dict[str, Any]]:
    """P(X > Y) (ties count ½, averaged over tasks) for each pair, with a 95 % CI."""
    data = _check(scores)
    out = {}
    for x, y in pairs:
        key = f"{x},{y}"
        point, ci = _interval({key: (data[x], data[y])},
                              lambda a, b: np.array([metrics.probability_of_improvement(a, b)]),
                              reps, seed)
        out[key] = {"x": x, "y": y, "probability": float(point[key][0]),
                    "ci": [float(ci[key][0, 0]), float(ci[key][1, 0])]}
    return out


def plot_intervals(agg: Mapping[str, Mapping[str, Any]], path) -> Path:
    """Three panels (IQM, mean, optimality gap): point estimate and 95 % CI per agent."""
    plt = pyplot()

    names = list(agg)
    fig, axes = plt.subplots(1, 3, figsize=(11, 0.45 * len(names) + 1.5), sharey=True)
    for ax, (key, label) in zip(axes, (("iqm", "IQM"), ("mean", "mean"),
                                       ("optimality_gap", "optimality gap")), strict=True):
        for i, n in enumerate(names):
            lo, hi = agg[n][f"{key}_ci"]
            ax.plot([lo, hi], [i, i], lw=6, alpha=0.5, color=f"C{i % 10}")
            ax.plot([agg[n][key]], [i], "k|", ms=12)
        ax.set_title(label, fontsize=10)
        ax.set_xlabel("normalised score")
        ax.grid(axis="x", alpha=0.3)
    axes[0].set_yticks(range(len(names)), names)
    fig.suptitle("aggregate scores, 95 % stratified-bootstrap CIs (rliable)", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path, 90)


def plot_profiles(profiles: Mapping[str, Mapping[str, list]], path) -> Path:
    """Performance profiles: fraction of runs with score > τ against τ, with bands."""
    plt = pyplot()

    fig, ax = plt.subplots(figsize=(6.5, 4))
    for i, (name, p) in enumerate(profiles.items()):
        ax.plot(p["tau"], p["fraction"], color=f"C{i % 10}", label=name)
        ax.fill_between(p["tau"], p["ci_low"], p["ci_high"], color=f"C{i % 10}", alpha=0.15)
    ax.set_xlabel("normalised score τ")
    ax.set_ylabel("fraction of runs with score > τ")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, path, 90)


def plot_improvement(poi: Mapping[str, Mapping[str, Any]], path) -> Path:
    """Probability of improvement P(X > Y) per pair, with 95 % CIs."""
    plt = pyplot()

    keys = list(poi)
    fig, ax = plt.subplots(figsize=(6.5, 0.45 * len(keys) + 1.5))
    for i, k in enumerate(keys):
        lo, hi = poi[k]["ci"]
        ax.plot([lo, hi], [i, i], lw=6, alpha=0.5, color="C0")
        ax.plot([poi[k]["probability"]], [i], "k|", ms=12)
    ax.axvline(0.5, color="k", ls="--", lw=0.8)
    ax.set_yticks(range(len(keys)), [f"P({poi[k]['x']} > {poi[k]['y']})" for k in keys])
    ax.set_xlim(0, 1)
    ax.set_xlabel("probability of improvement")
    fig.tight_layout()
    return save_figure(fig, path, 90)
