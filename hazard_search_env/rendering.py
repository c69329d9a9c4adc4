"""Matplotlib figures in the style of the paper's Fig. 1 and Fig. 6, and ``rgb_array`` frames.

Everything reads the beliefs through the :class:`~.belief.Belief` protocol (cells, occupancies),
as the metrics do, and the ground truth (:class:`~.world.World`); nothing here changes state.
Works with no display (the Agg canvas is used to rasterize).
"""

from __future__ import annotations

from collections.abc import Sequence

import matplotlib
import numpy as np
from matplotlib.collections import PatchCollection
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Rectangle

__all__ = ["draw_cells", "draw_scene", "render_frame", "figure_to_rgb", "fig6", "HumanViewer"]

TARGET_COLOR = "#f28e2b"
HAZARD_COLOR = "#d62728"
ROBOT_COLOR = "#2ca02c"


def draw_cells(ax, bounds: np.ndarray, values: np.ndarray, cmap: str = "Greys",
               vmax: float = 1.0, alpha: float = 1.0, edgecolor: str = "0.6") -> PatchCollection:
    """Shade cells ``bounds (m, 4)`` by ``values (m,)`` in ``[0, vmax]`` (white 0, dark 1)."""
    rects = [Rectangle((b[0], b[1]), b[2] - b[0], b[3] - b[1]) for b in bounds]
    pc = PatchCollection(rects, cmap=cmap, alpha=alpha, edgecolor=edgecolor, linewidth=0.4)
    pc.set_array(np.asarray(values, dtype=float))
    pc.set_clim(0.0, vmax)
    ax.add_collection(pc)
    return pc


def draw_scene(ax, world, estimator, *, show_footprints: bool = True,
               show_hazard_belief: bool = True, title: str | None = None) -> None:
    """The world as in Fig. 1: target cells by occupancy, hazard belief, robots, truth, paths."""
    cfg = world.config
    draw_cells(ax, estimator.target_bounds, estimator.target_occupancy())
    if show_hazard_belief:
        occ_h = estimator.hazard_occupancy()
        keep = occ_h > 0.05
        if keep.any():
            draw_cells(ax, estimator.hazard_bounds[keep], occ_h[keep], cmap="Reds",
                       alpha=0.45, edgecolor="none")
    for traj in world.trajectories:
        t = np.asarray(traj)
        ax.plot(t[:, 0], t[:, 1], "-", color=ROBOT_COLOR, lw=0.8, alpha=0.7)
    if len(world.targets):
        ax.plot(world.targets[:, 0], world.targets[:, 1], "D", color=TARGET_COLOR, ms=7,
                mec="k", label="target")
    if len(world.hazards):
        ax.plot(world.hazards[:, 0], world.hazards[:, 1], "s", color=HAZARD_COLOR, ms=7,
                mec="k", label="hazard")
    p = world.positions
    ax.plot(p[:, 0], p[:, 1], "s", color=ROBOT_COLOR, ms=6, mec="k", label="robot")
    if show_footprints:
        for q in p:
            ax.add_patch(Circle(q, cfg.sensor_radius, fill=False, ec=ROBOT_COLOR, lw=0.6,
                                alpha=0.6))
    ax.plot(*cfg.base_station, "^", color="tab:blue", ms=8, mec="k", label="base")
    ax.set_xlim(0, cfg.width)
    ax.set_ylim(0, cfg.height)
    ax.set_aspect("equal")
    if title:
        ax.set_title(title, fontsize=9)


def _entropy_panel(ax, entropy: Sequence[float], n_cells: Sequence[int] | None) -> None:
    ax.plot(np.arange(len(entropy)), entropy, "k-", lw=1.0, label="entropy of $\\varphi$")
    ax.set_xlabel("step")
    ax.set_ylabel("entropy (nats)")
    if n_cells is not None and len(n_cells):
        ax2 = ax.twinx()
        ax2.plot(np.arange(len(n_cells)), n_cells, "k--", lw=1.0)
        ax2.set_ylabel("number of cells $m_T$")


def render_frame(world, estimator, entropy: Sequence[float], n_cells: Sequence[int] | None = None,
                 fig: Figure | None = None, step: int | None = None) -> Figure:
    """A two-panel frame: the scene (Fig. 1 style) and the entropy / cell-count history."""
    if fig is None:
        fig = Figure(figsize=(8.0, 4.0), dpi=80)
    fig.clear()
    ax0, ax1 = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.1, 1.0]})
    draw_scene(ax0, world, estimator, title=None if step is None else f"step {step}")
    _entropy_panel(ax1, entropy, n_cells)
    fig.tight_layout()
    return fig


def figure_to_rgb(fig: Figure) -> np.ndarray:
    """Rasterize a figure to an ``(H, W, 3) uint8`` array (Agg canvas, no display needed)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = fig.canvas if isinstance(fig.canvas, FigureCanvasAgg) else FigureCanvasAgg(fig)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()


def fig6(world, estimator, entropy: Sequence[float], n_cells: Sequence[int], path=None) -> Figure:
    """The paper's Fig. 6 as one figure: (a) paths with truth, (b) target occupancy on the
    adaptive grid, (c) entropy and number of cells over time, (d) hazard occupancy."""
    fig = Figure(figsize=(12.0, 3.4), dpi=110)  # no pyplot: works with no display
    axes = fig.subplots(1, 4)
    cfg = world.config
    draw_scene(axes[0], world, estimator, show_footprints=False, show_hazard_belief=False,
               title="(a) paths, targets, hazards")
    draw_cells(axes[1], estimator.target_bounds, estimator.target_occupancy())
    axes[1].set_title("(b) target occupancy $\\varphi(j \\in X)$", fontsize=9)
    _entropy_panel(axes[2], entropy, n_cells)
    axes[2].set_title("(c) entropy and cells", fontsize=9)
    draw_cells(axes[3], estimator.hazard_bounds, estimator.hazard_occupancy())
    axes[3].set_title("(d) hazard occupancy $\\psi(j \\in H)$", fontsize=9)
    for ax in (axes[1], axes[3]):
        if len(world.targets):
            ax.plot(world.targets[:, 0], world.targets[:, 1], "D", color=TARGET_COLOR, ms=5,
                    mec="k")
        if len(world.hazards):
            ax.plot(world.hazards[:, 0], world.hazards[:, 1], "s", color=HAZARD_COLOR, ms=5,
                    mec="k")
        ax.set_xlim(0, cfg.width)
        ax.set_ylim(0, cfg.height)
        ax.set_aspect("equal")
    fig.tight_layout()
    if path is not None:
        fig.savefig(path)
    return fig


class HumanViewer:
    """``render_mode="human"``: shows frames in a pyplot window when the backend is interactive;
    with no display (a non-interactive backend such as Agg) it only keeps the last frame."""

    def __init__(self, fps: int) -> None:
        self.fps = fps
        self.last_frame: np.ndarray | None = None
        self._fig = None
        self._img = None

    @staticmethod
    def interactive() -> bool:
        backend = matplotlib.get_backend().lower()
        return backend not in {"agg", "pdf", "ps", "svg", "cairo", "template"} and \
            "inline" not in backend

    def show(self, frame: np.ndarray) -> None:
        self.last_frame = frame
        if not self.interactive():
            return
        import matplotlib.pyplot as plt

        if self._fig is None or not plt.fignum_exists(self._fig.number):
            self._fig = plt.figure("hazard_search_v0")
            self._img = self._fig.gca().imshow(frame)
            self._fig.gca().set_axis_off()
        else:
            self._img.set_data(frame)
        plt.pause(1.0 / self.fps)

    def close(self) -> None:
        if self._fig is not None:
            import matplotlib.pyplot as plt

            plt.close(self._fig)
            self._fig = None
