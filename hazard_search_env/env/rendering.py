"""Matplotlib figures in the style of the paper's Fig. 1 and Fig. 6, and ``rgb_array`` frames.

Everything reads the beliefs through the :class:`~.belief.Belief` protocol (cells, occupancies),
as the metrics do, and the ground truth (:class:`~.world.World`); nothing here changes state.
Works with no display (the Agg canvas is used to rasterize).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import matplotlib
import numpy as np
from matplotlib.collections import PatchCollection
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Rectangle

__all__ = ["draw_cells", "draw_scene", "render_frame", "figure_to_rgb", "fig6", "HumanViewer",
           "failure_points"]

TARGET_COLOR = "#f28e2b"
HAZARD_COLOR = "#d62728"
ROBOT_COLOR = "#2ca02c"
#: One font size for every label, tick and legend of a panel (titles: ``TITLE_SIZE``).
FONT_SIZE = 7
TITLE_SIZE = 9


def draw_cells(ax, bounds: np.ndarray, values: np.ndarray, cmap: str = "Greys",
               vmax: float = 1.0, alpha: float = 1.0, edgecolor: str = "0.6") -> PatchCollection:
    """Shade cells ``bounds (m, 4)`` by ``values (m,)`` in ``[0, vmax]`` (white 0, dark 1)."""
    rects = [Rectangle((b[0], b[1]), b[2] - b[0], b[3] - b[1]) for b in bounds]
    pc = PatchCollection(rects, cmap=cmap, alpha=alpha, edgecolor=edgecolor, linewidth=0.4)
    pc.set_array(np.asarray(values, dtype=float))
    pc.set_clim(0.0, vmax)
    ax.add_collection(pc)
    return pc


ESTIMATE_COLOR = "#1f77b4"
FAILURE_COLOR = "#000000"


def failure_points(world) -> np.ndarray:
    """Where robots failed, ``(F, 2)``: the last point of each path before a replacement (the
    paths are broken by a NaN row at every failure)."""
    pts = []
    for traj in world.trajectories:
        t = np.asarray(traj, dtype=np.float64)
        gap = np.flatnonzero(np.isnan(t[:, 0]))
        pts.extend(t[g - 1] for g in gap if g > 0)
    return np.array(pts, dtype=np.float64).reshape(-1, 2)


def _plot_truth(ax, world, estimator=None, *, targets=True, hazards=True, failures=True,
                ms: float = 7.0) -> None:
    """True targets and hazards, the target-set estimate and the failure points, labelled."""
    if targets and len(world.targets):
        ax.plot(world.targets[:, 0], world.targets[:, 1], "D", color=TARGET_COLOR, ms=ms,
                mec="k", ls="none", label="true target")
    if estimator is not None:
        est = np.asarray(estimator.map_positions()).reshape(-1, 2)
        if len(est):
            ax.plot(est[:, 0], est[:, 1], "+", color=ESTIMATE_COLOR, ms=ms + 3, mew=2.0,
                    ls="none", label="estimate (marginal MAP)")
    if hazards and len(world.hazards):
        ax.plot(world.hazards[:, 0], world.hazards[:, 1], "s", color=HAZARD_COLOR, ms=ms,
                mec="k", ls="none", label="true hazard")
    if failures:
        fp = failure_points(world)
        if len(fp):
            ax.plot(fp[:, 0], fp[:, 1], "x", color=FAILURE_COLOR, ms=ms, mew=1.8, ls="none",
                    label=f"robot failure ({len(fp)})")


def _legend(ax, fontsize: float = FONT_SIZE, loc: str = "upper right") -> None:
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        ax.legend(handles, labels, fontsize=fontsize, loc=loc, framealpha=0.8,
                  handlelength=1.2, borderpad=0.3, labelspacing=0.25)


def _figure_legend(fig, axes, ncol: int, fontsize: float, y: float) -> None:
    """One legend for the figure, below the panels: every labelled artist of ``axes`` once."""
    seen: dict[str, object] = {}
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            seen.setdefault(lab, h)
    if seen:
        fig.legend(list(seen.values()), list(seen), loc="lower center", ncol=ncol,
                   fontsize=fontsize, frameon=False, bbox_to_anchor=(0.5, y),
                   handlelength=1.4, columnspacing=1.2)


def draw_scene(ax, world, estimator, *, show_footprints: bool = True,
               show_hazard_belief: bool = True, title: str | None = None,
               show_estimate: bool = True, legend: bool = True) -> PatchCollection:
    """The world as in Fig. 1: target cells by occupancy, hazard belief, robots, truth, the
    estimate, failures, paths and footprints, with a legend.  Returns the target-occupancy
    collection (for a colourbar)."""
    cfg = world.config
    pc = draw_cells(ax, estimator.target_bounds, estimator.target_occupancy())
    if show_hazard_belief:
        occ_h = estimator.hazard_occupancy()
        keep = occ_h > 0.05
        if keep.any():
            draw_cells(ax, estimator.hazard_bounds[keep], occ_h[keep], cmap="Reds",
                       alpha=0.45, edgecolor="none")
            ax.add_patch(Rectangle((0, 0), 0, 0, color="#f4a582", label="hazard belief > 0.05"))
    for k, traj in enumerate(world.trajectories):
        t = np.asarray(traj)
        ax.plot(t[:, 0], t[:, 1], "-", color=ROBOT_COLOR, lw=0.8, alpha=0.7,
                label="robot path" if k == 0 else None)
    _plot_truth(ax, world, estimator if show_estimate else None)
    p = world.positions
    ax.plot(p[:, 0], p[:, 1], "s", color=ROBOT_COLOR, ms=6, mec="k", ls="none", label="robot")
    if show_footprints:
        for k, q in enumerate(p):
            ax.add_patch(Circle(q, cfg.sensor_radius, fill=False, ec=ROBOT_COLOR, lw=0.6,
                                alpha=0.6,
                                label=f"sensor footprint (R = {cfg.sensor_radius:g} m)"
                                if k == 0 else None))
    ax.plot(*cfg.base_station, "^", color="tab:blue", ms=8, mec="k", ls="none",
            label="base station")
    ax.set_xlim(0, cfg.width)
    ax.set_ylim(0, cfg.height)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)", fontsize=FONT_SIZE)
    ax.set_ylabel("y (m)", fontsize=FONT_SIZE)
    ax.tick_params(labelsize=FONT_SIZE)
    if title:
        ax.set_title(title, fontsize=TITLE_SIZE)
    if legend:
        _legend(ax)
    return pc


def _colorbar(fig, mappable, ax, label: str) -> None:
    cb = fig.colorbar(mappable, ax=ax, fraction=0.046, pad=0.03)
    cb.set_label(label, fontsize=FONT_SIZE)
    cb.ax.tick_params(labelsize=FONT_SIZE)


def _entropy_panel(ax, entropy: Sequence[float], n_cells: Sequence[int] | None) -> None:
    """Entropy (solid) and number of cells (dashed, right axis) over the steps so far.

    Both y-axes start from the data's own range with headroom above it for the legend (which
    then never covers a curve); the x-axis spans at least one step, so at step 0 (one value)
    the panel shows that value as a dot on a real scale; step and cell ticks are integers."""
    from matplotlib.ticker import MaxNLocator

    entropy = np.asarray(entropy, dtype=float)
    steps = np.arange(len(entropy))
    marker = "o" if len(entropy) < 2 else None
    (h,) = ax.plot(steps, entropy, "k-", lw=1.0, marker=marker, ms=3, clip_on=marker is None,
                   label="target entropy (nats)")
    handles = [h]
    ax.set_xlabel("step", fontsize=FONT_SIZE)
    ax.set_ylabel("entropy (nats)", fontsize=FONT_SIZE)
    ax.tick_params(labelsize=FONT_SIZE)
    ax.set_xlim(0, max(len(entropy) - 1, 1))
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    top = float(np.nanmax(entropy)) if entropy.size and np.isfinite(entropy).any() else 0.0
    ax.set_ylim(0.0, max(top, 1.0) * 1.3)  # entropy >= 0; the top 23% holds the legend
    if n_cells is not None and len(n_cells):
        cells = np.asarray(n_cells, dtype=float)
        ax2 = ax.twinx()
        (c,) = ax2.plot(np.arange(len(cells)), cells, "k--", lw=1.0,
                        marker="s" if len(cells) < 2 else None, ms=3, clip_on=len(cells) > 1,
                        label="number of cells $m_T$")
        ax2.set_ylabel("number of cells $m_T$", fontsize=FONT_SIZE)
        ax2.tick_params(labelsize=FONT_SIZE)
        lo, hi = float(cells.min()), float(cells.max())
        span = max(hi - lo, 4.0)
        ax2.set_ylim(max(lo - 0.1 * span, 0.0), hi + 0.45 * span)
        ax2.yaxis.set_major_locator(MaxNLocator(integer=True))
        handles.append(c)
    ax.legend(handles=handles, fontsize=FONT_SIZE, loc="upper right", framealpha=0.9,
              handlelength=1.6, borderpad=0.3, labelspacing=0.25)


def render_frame(world, estimator, entropy: Sequence[float], n_cells: Sequence[int] | None = None,
                 fig: Figure | None = None, step: int | None = None) -> Figure:
    """A two-panel frame: the scene (Fig. 1 style, with a legend and an occupancy colourbar)
    and the entropy / cell-count history, drawn from ``estimator`` (robot 0's belief in the
    env)."""
    if fig is None:
        fig = Figure(figsize=(8.0, 4.6), dpi=80)
    fig.clear()
    ax0, ax1 = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.1, 1.0]})
    title = "robot 0's belief" + ("" if step is None else f", step {step}")
    pc = draw_scene(ax0, world, estimator, title=title, legend=False)
    _colorbar(fig, pc, ax0, "target occupancy $\\varphi(j \\in X)$")
    _entropy_panel(ax1, entropy, n_cells)
    _figure_legend(fig, [ax0], ncol=5, fontsize=FONT_SIZE, y=0.0)
    fig.tight_layout(rect=(0, 0.12, 1, 1))
    return fig


def figure_to_rgb(fig: Figure) -> np.ndarray:
    """Rasterize a figure to an ``(H, W, 3) uint8`` array (Agg canvas, no display needed)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = fig.canvas if isinstance(fig.canvas, FigureCanvasAgg) else FigureCanvasAgg(fig)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()


FIG6_CAPTION = (
    "Drawn from robot 0's belief. (a) robot paths (a break is a failure and a replacement at the "
    "base station), true targets and hazards, the estimate. (b) occupancy of each target cell "
    "of the adaptive grid. (c) entropy of the target belief and number of cells. (d) hazard "
    "occupancy: every failure (x) is evidence of a hazard near it, so the belief rises around a "
    "failure even where no hazard is (a background failure, probability p_f per step)."
)


def fig6(world, estimator, entropy: Sequence[float], n_cells: Sequence[int], path=None) -> Figure:
    """The paper's Fig. 6 as one figure: (a) paths with truth, (b) target occupancy on the
    adaptive grid, (c) entropy and number of cells over time, (d) hazard occupancy; legends,
    colourbars and a caption."""
    fig = Figure(figsize=(13.0, 4.6), dpi=110)  # no pyplot: works with no display
    axes = fig.subplots(1, 4)
    cfg = world.config
    draw_scene(axes[0], world, estimator, show_footprints=False, show_hazard_belief=False,
               title="(a) paths, targets, hazards", legend=False)
    pc_t = draw_cells(axes[1], estimator.target_bounds, estimator.target_occupancy())
    axes[1].set_title("(b) target occupancy $\\varphi(j \\in X)$", fontsize=TITLE_SIZE)
    _plot_truth(axes[1], world, estimator, hazards=False, failures=False, ms=5)
    _colorbar(fig, pc_t, axes[1], "probability the cell holds a target")
    _entropy_panel(axes[2], entropy, n_cells)
    axes[2].set_title("(c) entropy and cells", fontsize=TITLE_SIZE)
    pc_h = draw_cells(axes[3], estimator.hazard_bounds, estimator.hazard_occupancy())
    axes[3].set_title("(d) hazard occupancy $\\psi(j \\in H)$", fontsize=TITLE_SIZE)
    _plot_truth(axes[3], world, None, targets=False, ms=5)
    _colorbar(fig, pc_h, axes[3], "probability the cell holds a hazard")
    for ax in (axes[1], axes[3]):
        ax.set_xlim(0, cfg.width)
        ax.set_ylim(0, cfg.height)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)", fontsize=FONT_SIZE)
        ax.tick_params(labelsize=FONT_SIZE)
    _figure_legend(fig, [axes[0], axes[1], axes[3]], ncol=8, fontsize=FONT_SIZE, y=0.065)
    fig.text(0.01, 0.01, FIG6_CAPTION, fontsize=FONT_SIZE, wrap=True, va="bottom", ha="left")
    fig.tight_layout(rect=(0, 0.13, 1, 1))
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
        self._warned = False

    @staticmethod
    def interactive() -> bool:
        backend = matplotlib.get_backend().lower()
        return backend not in {"agg", "pdf", "ps", "svg", "cairo", "template"} and \
            "inline" not in backend

    def show(self, frame: np.ndarray) -> None:
        self.last_frame = frame
        if not self.interactive():
            if not self._warned:
                self._warned = True
                warnings.warn(
                    f"render_mode='human' but matplotlib's backend is "
                    f"{matplotlib.get_backend()!r}, which cannot open a window (no display?): "
                    "frames are drawn but not shown. Use render_mode='rgb_array' to get them, "
                    "or run with a display and an interactive backend (e.g. MPLBACKEND=TkAgg).",
                    UserWarning, stacklevel=4)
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
