"""Pictures of the helical-gear env: the Poincaré map and the x13 time history.

matplotlib is imported inside the functions only, so importing the env never pulls it
in. ``rgb_array`` frames are drawn on an Agg canvas; "human" shows the same frame in a
pyplot window (when the backend is interactive).
"""

from __future__ import annotations

import numpy as np

from gear_env import dynamics as dyn
from gear_env.params import ModelParams

#: Frame size in pixels (width, height) at DPI.
FRAME_SIZE = (640, 320)
DPI = 80
#: Poincaré points kept for the map panel.
MAP_POINTS = 512
#: Mesh periods re-simulated densely for the time-history panel.
HISTORY_PERIODS = 8


class RenderRecorder:
    """What a render needs, recorded step by step (only when a render mode is set).

    It keeps the last ``MAP_POINTS`` Poincaré points (x13, x14) and, for the last
    ``HISTORY_PERIODS`` mesh periods, the state at the start of the period, its Ω_k and
    its Δξ, so that the time history can be re-simulated with the kernel.
    """

    def __init__(self) -> None:
        self.points = np.full((MAP_POINTS, 2), np.nan)
        self.starts = np.full((HISTORY_PERIODS, dyn.N_STATE), np.nan)
        self.omegas = np.full(HISTORY_PERIODS, np.nan)
        self.dxi = np.zeros(HISTORY_PERIODS)
        self.last = np.zeros(dyn.N_STATE)
        self.count = 0

    def start(self, x0: np.ndarray, warm_points: np.ndarray, warm_omegas: np.ndarray) -> None:
        """Begin an episode from the initial state and the warm-up's points."""
        self.__init__()
        self.last[:] = x0
        self.push(warm_points, warm_omegas, 0.0)

    def push(self, pts: np.ndarray, omegas: np.ndarray, dxi: float) -> None:
        """Record the Poincaré points ``pts`` (P, 14) of periods with frequencies ``omegas``."""
        n = pts.shape[0]
        if n == 0:
            return
        starts = np.vstack([self.last[None, :], pts[:-1]])
        m = min(n, HISTORY_PERIODS)
        self.starts = np.vstack([self.starts, starts[-m:]])[-HISTORY_PERIODS:]
        self.omegas = np.concatenate([self.omegas, omegas[-m:]])[-HISTORY_PERIODS:]
        self.dxi = np.concatenate([self.dxi, np.full(m, dxi)])[-HISTORY_PERIODS:]
        k = min(n, MAP_POINTS)
        self.points = np.vstack([self.points, pts[-k:, dyn.X13 : dyn.X14 + 1]])[-MAP_POINTS:]
        self.last[:] = pts[-1]
        self.count += n

    def time_history(
        self, params: ModelParams, steps_per_period: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """Dense (τ, x13) over the recorded periods, re-simulated with the kernel."""
        taus, xs = [], []
        t0 = 0.0
        for x0, om, dxi in zip(self.starts, self.omegas, self.dxi, strict=True):
            if not (np.all(np.isfinite(x0)) and np.isfinite(om) and om > 0.0):
                continue
            tau, states = dyn.time_history(
                x0, [om], params=params.replace(delta_xi=float(dxi)),
                steps_per_period=steps_per_period,
            )
            taus.append(t0 + tau)
            xs.append(states[:, dyn.X13])
            t0 += float(tau[-1])
        if not taus:
            return np.zeros(0), np.zeros(0)
        return np.concatenate(taus), np.concatenate(xs)


def render_frame(
    recorder: RenderRecorder,
    params: ModelParams,
    steps_per_period: int,
    *,
    title: str,
) -> np.ndarray:
    """Draw the Poincaré map and the x13 time history; return an (H, W, 3) uint8 frame."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    w, h = FRAME_SIZE
    fig = Figure(figsize=(w / DPI, h / DPI), dpi=DPI)
    canvas = FigureCanvasAgg(fig)
    ax_map, ax_hist = fig.subplots(1, 2)
    pts = recorder.points[np.all(np.isfinite(recorder.points), axis=1)]
    ax_map.plot(pts[:, 0], pts[:, 1], ".", ms=2.5, color="tab:blue")
    if pts.shape[0]:
        ax_map.plot(pts[-1, 0], pts[-1, 1], "o", ms=5, color="tab:red")
    ax_map.set_xlabel("x13 (mesh displacement)")
    ax_map.set_ylabel("x14 (mesh velocity)")
    ax_map.set_title("Poincaré map θ ≡ 0")
    tau, x13 = recorder.time_history(params, steps_per_period)
    ax_hist.plot(tau, x13, lw=0.8, color="tab:green")
    ax_hist.axhline(params.b, lw=0.5, ls="--", color="grey")
    ax_hist.axhline(-params.b, lw=0.5, ls="--", color="grey")
    ax_hist.set_xlabel("τ over the last periods")
    ax_hist.set_ylabel("x13")
    ax_hist.set_title("Time history")
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    canvas.draw()
    frame = np.asarray(canvas.buffer_rgba())[:, :, :3].copy()
    return frame


class HumanViewer:
    """A pyplot window that shows the frames of ``render_mode="human"``."""

    def __init__(self, fps: int) -> None:
        self.fps = fps
        self._fig = None
        self._image = None

    def show(self, frame: np.ndarray) -> None:
        """Display ``frame``; with a non-interactive backend (Agg) it only draws it."""
        import matplotlib.pyplot as plt

        if self._fig is None:
            self._fig, ax = plt.subplots(figsize=(frame.shape[1] / DPI, frame.shape[0] / DPI))
            ax.axis("off")
            self._image = ax.imshow(frame)
        else:
            self._image.set_data(frame)
        backend = plt.get_backend().lower()
        if backend in ("agg", "pdf", "ps", "svg", "cairo", "template"):
            self._fig.canvas.draw()
        else:
            plt.pause(1.0 / self.fps)

    def close(self) -> None:
        """Close the window."""
        if self._fig is not None:
            import matplotlib.pyplot as plt

            plt.close(self._fig)
            self._fig = None
