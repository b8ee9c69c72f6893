"""Figures of the analysis (matplotlib, Agg backend, imported only inside each function)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gear_env import dynamics as dyn

UP_COLOUR = "tab:blue"
DOWN_COLOUR = "tab:red"
_LABELS = {0: "$x_1$ (gear 1, friction direction)", 12: "$x_{13}$ (mesh displacement)",
           13: "$x_{14}$ (mesh velocity)"}


def pyplot():
    """``matplotlib.pyplot`` on the non-interactive Agg backend (one sentence if missing)."""
    try:
        import matplotlib
    except ImportError:
        raise ValueError("figures need matplotlib: pip install matplotlib") from None
    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _min_span(ax, x, y, span: float = 0.05) -> None:
    """Keep a single Poincaré point (or round-off cloud) from being magnified to 1e-16."""
    ax.ticklabel_format(useOffset=False)
    for data, setter in ((x, ax.set_xlim), (y, ax.set_ylim)):
        lo, hi = float(np.min(data)), float(np.max(data))
        if np.isfinite(lo) and np.isfinite(hi) and hi - lo < span:
            mid = 0.5 * (lo + hi)
            setter(mid - span, mid + span)


def save_figure(fig, path, dpi: int, *, make_parent: bool = False) -> Path:
    """Write ``fig`` to ``path`` and close it; an unwritable path is one sentence (ValueError)."""
    path = Path(path)
    if make_parent:
        path.parent.mkdir(parents=True, exist_ok=True)
    try:
        fig.savefig(path, dpi=dpi)
    except OSError as exc:
        raise ValueError(f"`out` path {str(path)!r} cannot be written: {exc.strerror}.") from None
    finally:
        import matplotlib.pyplot as plt

        plt.close(fig)
    return path


def bifurcation_figure(result, path, *, coords=(dyn.X1, dyn.X13), title: str | None = None,
                       dpi: int = 100) -> Path:
    """Plot a :class:`~.bifurcation.BifurcationResult`: one panel per coordinate.

    Up sweeps (or fresh starts) are blue, down sweeps red; x1 and x13 against the
    parameter by default, as in the paper.

    Returns:
        The path written (PNG).
    """
    plt = pyplot()
    fig, axes = plt.subplots(len(coords), 1, figsize=(8, 2.6 * len(coords)), sharex=True,
                             squeeze=False)
    vals = result.values
    for ax, c in zip(axes[:, 0], coords, strict=True):
        for data, colour, label in ((result.up, UP_COLOUR, "up"), (result.down, DOWN_COLOUR, "down")):
            if data is None:
                continue
            n = data.shape[1]
            lab = "fresh start" if result.direction == "fresh" else f"sweep {label}"
            ax.plot(np.repeat(vals, n), data[:, :, c].reshape(-1), ",", color=colour, alpha=0.6,
                    rasterized=True)
            ax.plot([], [], "o", ms=3, color=colour, label=lab)
        ax.set_ylabel(_LABELS.get(c, f"$x_{{{c + 1}}}$"))
        ax.legend(loc="upper right", fontsize=8, markerscale=1)
    xlabel = "ω (mesh frequency)" if result.parameter == "omega" else result.parameter
    axes[-1, 0].set_xlabel(xlabel)
    if title is None:
        title = f"Bifurcation diagram, variance {result.variance:g}"
    axes[0, 0].set_title(title)
    fig.tight_layout()
    return save_figure(fig, path, dpi)


def timeseries_figure(ts, path, *, title: str | None = None, history_periods: int = 20,
                      dpi: int = 100) -> Path:
    """Four panels: time history of x13, phase portrait (x13, x14), Poincaré map, spectrum.

    Returns:
        The path written (PNG).
    """
    plt = pyplot()
    fig, ax = plt.subplots(2, 2, figsize=(9, 6.5))
    n = ts.steps_per_period
    last = min(ts.states.shape[0], history_periods * n + 1)
    tau, xs = ts.tau[-last:], ts.states[-last:]
    ax[0, 0].plot(tau, xs[:, dyn.X13], lw=0.7)
    ax[0, 0].set_xlabel("τ")
    ax[0, 0].set_ylabel("$x_{13}$")
    ax[0, 0].set_title("time history")
    ax[0, 1].plot(ts.states[:, dyn.X13], ts.states[:, dyn.X14], lw=0.4)
    ax[0, 1].set_xlabel("$x_{13}$")
    ax[0, 1].set_ylabel("$x_{14}$")
    ax[0, 1].set_title("phase portrait")
    ax[1, 0].plot(ts.points[:, dyn.X13], ts.points[:, dyn.X14], ".", ms=2.5, color="k")
    _min_span(ax[1, 0], ts.points[:, dyn.X13], ts.points[:, dyn.X14])
    ax[1, 0].set_xlabel("$x_{13}$")
    ax[1, 0].set_ylabel("$x_{14}$")
    ax[1, 0].set_title(f"Poincaré map ({ts.points.shape[0]} points, θ ≡ 0)")
    orders, amp = ts.spectrum(dyn.X13)
    keep = orders <= 4.0
    ax[1, 1].semilogy(orders[keep][1:], np.maximum(amp[keep][1:], 1e-12), lw=0.7)
    ax[1, 1].set_xlabel("frequency / ω (mesh orders)")
    ax[1, 1].set_ylabel("amplitude of $x_{13}$")
    ax[1, 1].set_title("amplitude spectrum")
    if title is None:
        title = f"ω = {ts.omega:g}, variance {ts.variance:g}"
    fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, path, dpi)


def poincare_grid_figure(sections, labels, path, *, title: str = "", dpi: int = 100) -> Path:
    """Poincaré maps (x13, x14) side by side, one panel per section.

    Returns:
        The path written (PNG).
    """
    plt = pyplot()
    n = len(sections)
    fig, axes = plt.subplots(1, n, figsize=(3.2 * n, 3.2), squeeze=False)
    for ax, s, lab in zip(axes[0], sections, labels, strict=True):
        ax.plot(s.points[:, dyn.X13], s.points[:, dyn.X14], ".", ms=2, color="k")
        _min_span(ax, s.points[:, dyn.X13], s.points[:, dyn.X14])
        ax.set_title(lab, fontsize=9)
        ax.set_xlabel("$x_{13}$")
    axes[0, 0].set_ylabel("$x_{14}$")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, path, dpi)


def lyapunov_figure(omegas, curves, path, *, tol: float, title: str = "", dpi: int = 100) -> Path:
    """λ(ω) curves, one per label in ``curves`` (dict label -> (W,) exponents).

    Returns:
        The path written (PNG).
    """
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8, 3.4))
    for label, lam in curves.items():
        ax.plot(omegas, lam, lw=0.9, marker=".", ms=3, label=label)
    ax.axhline(0.0, color="k", lw=0.6)
    ax.axhline(tol, color="grey", lw=0.6, ls="--", label=f"chaos threshold {tol:g}")
    ax.set_xlabel("ω")
    ax.set_ylabel("largest Lyapunov exponent λ (per unit τ)")
    ax.legend(fontsize=8)
    if title:
        ax.set_title(title)
    fig.tight_layout()
    return save_figure(fig, path, dpi)
