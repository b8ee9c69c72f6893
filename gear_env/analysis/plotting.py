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


# ----------------------------------------------------------------------------------
# Figures of any train (the single pair's x13, the two-stage train's x_a and x_b)
# ----------------------------------------------------------------------------------

_TRAIN_LABELS = {12: "$x_a$ (mesh 1)", 13: "$x_a'$", 26: "$x_b$ (mesh 2)", 27: "$x_b'$"}


def _coord_label(c: int, n_state: int) -> str:
    if n_state == 14:
        return _LABELS.get(c, f"$x_{{{c + 1}}}$")
    return _TRAIN_LABELS.get(c, f"$x_{{{c + 1}}}$")


def poincare_panels_figure(points, pairs, path, *, title: str = "", dpi: int = 100) -> Path:
    """One Poincaré panel per coordinate pair of ``points`` (n, d), e.g. one per mesh.

    Returns:
        The path written.
    """
    plt = pyplot()
    pts = np.asarray(points)
    fig, axes = plt.subplots(1, len(pairs), figsize=(4.2 * len(pairs), 3.8), squeeze=False)
    for ax, (i, j) in zip(axes[0], pairs, strict=True):
        ax.plot(pts[:, i], pts[:, j], ".", ms=2.5, color="k")
        _min_span(ax, pts[:, i], pts[:, j])
        ax.set_xlabel(_coord_label(i, pts.shape[1]))
        ax.set_ylabel(_coord_label(j, pts.shape[1]))
    if title:
        fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    return save_figure(fig, path, dpi)


def convergence_figure(tau, history, path, *, tol: float, title: str = "", dpi: int = 100) -> Path:
    """The running Lyapunov estimate λ_m against the elapsed τ.

    Returns:
        The path written.
    """
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 3.2))
    ax.plot(tau, history, lw=0.9)
    ax.axhline(0.0, color="k", lw=0.6)
    ax.axhline(tol, color="grey", lw=0.6, ls="--", label=f"chaos threshold {tol:g}")
    ax.axhline(-tol, color="grey", lw=0.6, ls=":")
    ax.set_xlabel("τ after the transient")
    ax.set_ylabel("running λ (per unit τ)")
    ax.legend(fontsize=8)
    if title:
        ax.set_title(title, fontsize=9)
    fig.tight_layout()
    return save_figure(fig, path, dpi)


def train_bifurcation_figure(result, path, *, coords, labels, title: str = "", dpi: int = 100) -> Path:
    """Bifurcation panels of ``result`` (a BifurcationResult) for ``coords``, up blue, down red.

    Returns:
        The path written.
    """
    plt = pyplot()
    fig, axes = plt.subplots(len(coords), 1, figsize=(8, 2.6 * len(coords)), sharex=True,
                             squeeze=False)
    vals = result.values
    for ax, c, lab in zip(axes[:, 0], coords, labels, strict=True):
        for data, colour, name in ((result.up, UP_COLOUR, "up"), (result.down, DOWN_COLOUR, "down")):
            if data is None:
                continue
            n = data.shape[1]
            ax.plot(np.repeat(vals, n), data[:, :, c].reshape(-1), ",", color=colour, alpha=0.6,
                    rasterized=True)
            ax.plot([], [], "o", ms=3, color=colour,
                    label="fresh start" if result.direction == "fresh" else f"sweep {name}")
        ax.set_ylabel(lab)
        ax.legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel("ω (stage-1 mesh frequency)")
    if title:
        axes[0, 0].set_title(title, fontsize=9)
    fig.tight_layout()
    return save_figure(fig, path, dpi)


def frequency_response_figure(fr, path, *, mesh_labels, title: str = "", dpi: int = 100) -> Path:
    """RMS and peak-to-peak DTE per mesh against ω, up (blue) and down (red).

    Returns:
        The path written.
    """
    plt = pyplot()
    n = len(mesh_labels)
    fig, axes = plt.subplots(3, n, figsize=(4.6 * n, 7.5), sharex=True, squeeze=False)
    for d, (colour, marker) in (("up", (UP_COLOUR, "^")), ("down", (DOWN_COLOUR, "v"))):
        if d not in fr.sweeps:
            continue
        s = fr.sweeps[d]
        for m in range(n):
            for row, key, lab in ((0, "rms", "RMS DTE / b"), (1, "peak_to_peak", "peak-to-peak DTE / b"),
                                  (2, "contact_loss", "contact-loss share")):
                axes[row, m].plot(fr.values, s[key][:, m], marker=marker, ms=3, lw=0.8,
                                  color=colour, label=f"sweep {d}")
                axes[row, m].set_ylabel(lab)
            axes[2, m].plot(fr.values, s["back_side"][:, m], ls=":", lw=0.8, color=colour,
                            label=f"back side, {d}")
    for m, lab in enumerate(mesh_labels):
        axes[0, m].set_title(lab)
        axes[-1, m].set_xlabel("ω (stage-1 mesh frequency)")
        axes[0, m].legend(fontsize=7)
        axes[2, m].legend(fontsize=7)
    if title:
        fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    return save_figure(fig, path, dpi)


def order_spectrum_figure(spec, path, *, mesh_labels, max_order: float, title: str = "",
                          dpi: int = 100) -> Path:
    """Amplitude spectra per mesh against input-shaft orders, with the labelled lines.

    Returns:
        The path written.
    """
    plt = pyplot()
    n = len(mesh_labels)
    fig, axes = plt.subplots(n, 1, figsize=(9, 3.0 * n), sharex=True, squeeze=False)
    keep = (spec.orders > 0) & (spec.orders <= max_order)
    colours = {"f1": "tab:red", "f2": "tab:green", "shaft": "tab:grey", "comb": "tab:purple"}
    for m, ax in enumerate(axes[:, 0]):
        amp = np.maximum(spec.amplitude[m][keep], 1e-14)
        ax.semilogy(spec.orders[keep], amp, lw=0.7, color="k")
        top = float(amp.max())
        for name, order in spec.lines.items():
            if order > max_order:
                continue
            kind = ("f1" if name.startswith("f1") else "f2" if name.startswith("f2")
                    else "shaft" if "shaft" in name else "comb")
            ax.axvline(order, color=colours[kind], lw=0.6, ls="-" if kind in ("f1", "f2") else ":",
                       alpha=0.8)
            if m == 0:
                ax.text(order, top * 3, name, rotation=90, fontsize=6, ha="center", va="bottom",
                        color=colours[kind])
        ax.set_ylim(top * 1e-7, top * 30)
        ax.set_ylabel(f"amplitude, {mesh_labels[m]}")
    axes[-1, 0].set_xlabel("order of the input shaft (f / f_in)")
    if title:
        fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    return save_figure(fig, path, dpi)


def dte_history_figure(tau, dte, path, *, mesh_labels, title: str = "", dpi: int = 100) -> Path:
    """DTE time histories per mesh (own backlash units), with the contact boundaries ±1.

    Returns:
        The path written.
    """
    plt = pyplot()
    n = dte.shape[1]
    fig, axes = plt.subplots(n, 1, figsize=(9, 2.6 * n), sharex=True, squeeze=False)
    for m, ax in enumerate(axes[:, 0]):
        ax.plot(tau, dte[:, m], lw=0.6, color="k")
        for y, ls in ((1.0, "--"), (-1.0, ":")):
            ax.axhline(y, color="tab:red", lw=0.7, ls=ls)
        ax.set_ylabel(f"{mesh_labels[m]} / b")
    axes[-1, 0].set_xlabel("τ (stage-1 time)")
    axes[0, 0].plot([], [], "--", color="tab:red", label="x = b (drive side)")
    axes[0, 0].plot([], [], ":", color="tab:red", label="x = −b (back side)")
    axes[0, 0].legend(fontsize=7, loc="upper right")
    if title:
        fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    return save_figure(fig, path, dpi)
