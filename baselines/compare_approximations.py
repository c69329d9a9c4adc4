"""Compare the mutual-information gradient approximations of Sec. VI: Table I and Fig. 5.

Robot 1 computes its control direction (the gradient of eq. 23) with each method of
:func:`hazard_search_env.information.approximate_gradient`; the error of a method is the signed
angle (degrees, counter-clockwise positive) from the Full direction to the method's direction.

Configuration (the paper's Fig. 4 gives no numbers; this is our choice)
-----------------------------------------------------------------------
- World 20 m x 20 m; target grid = the default quadtree's root grid, 4 x 4 cells of 5 m (16
  cells), at most 5 targets, so the belief has ``sum_{j<=5} C(16, j) = 6,885`` sets (the paper's
  "~7000 data points per box").  Default models: ``g_s`` (0.05, 2 m, 6 m), ``g_h`` (0.1, 1.5 m,
  2 m), ``p_fp = 0.01``, ``p_f = 0.001``, sample lattice spacing 0.75 m.
- Hazards: the default 8 x 8 grid of 2.5 m cells, at most 2 hazards, the default prior (uniform
  over the cardinality 0..2, then uniform over the sets of each size), the same in every trial.
- Robots (1-based as in the paper) at ``ROBOTS``: robot 1 near the top-left corner, robot 2 in
  the lower left, robot 3 in the lower right, robot 4 in the top right.  Footprints ``F_i`` (cells
  with some sample point within 6 m): 1-2 and 2-3 overlap, 1-3 do not, 4 overlaps nobody, and
  together they cover all 16 cells.  Robot 1's cliques: SN {1}, FI {1, 2}, FF {1, 2, 3}, Full
  {1, 2, 3, 4}; PW pairs robot 1 with each of 2, 3, 4.  Communication range is unlimited.

Experiments
-----------
- Table I: ``--n-beliefs`` (500) near-uniform target beliefs, each set's probability drawn
  uniformly in [0, 1] and normalized; mean time per method (one call of ``approximate_gradient``
  from the whole-world belief, ``mu``/``alpha`` precomputed) and mean and standard deviation of
  the angle error.
- Fig. 5: for every set of at most five targets (6,885), the belief with 95% of its mass on that
  set and the rest uniform over the other sets; box plots of the angle errors, the maximum
  errors and the share of "large control deviations", ``|error| > LARGE_DEG`` (45 degrees).  The
  paper leaves those off its plot without saying where it cut; its FF maximum of -65.3 degrees
  lies in the 0.04% not shown, so its cut is below 65 degrees; we cut at 45 degrees (half of the
  90 degrees at which a step starts to lose information) and also report the share beyond 90.

Writes ``approximations.md`` (tables next to the paper's numbers), ``fig5_boxplot.png`` and
``errors.npz`` into ``--out`` and prints the markdown.  ``--quick`` runs a few beliefs only.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hazard_search_env.beliefs.exact import information
from hazard_search_env.beliefs.exact.rfs import enumerate_sets
from hazard_search_env.core.config import HazardSearchConfig
from hazard_search_env.core.models import cell_average_and_gradient, lattice_samples

ROBOTS = np.array([[18.3, 5.2], [16.3, 10.3], [10.1, 18.7], [3.0, 4.5]])
"""Robot positions (m) of our Fig. 4 configuration; row 0 is the paper's robot 1."""

MAX_TARGETS = 5
LARGE_DEG = 45.0
APPROXIMATIONS = ("sn", "pw", "fi", "ff")
LABELS = {"full": "Full", "sn": "SN", "pw": "PW", "fi": "FI", "ff": "FF"}
PAPER_TIME = {"full": 0.2061, "sn": 0.0201, "pw": 0.0705, "fi": 0.0217, "ff": 0.0346}
PAPER_MEAN_ERR = {"sn": -10.848, "pw": -0.500, "fi": -0.501, "ff": 0.492}
PAPER_MAX_ERR = {"sn": 136.1, "pw": -115.2, "fi": -84.95, "ff": -65.3}
PAPER_NOT_SHOWN = {"sn": 15.8, "pw": 1.80, "fi": 0.08, "ff": 0.04}


@dataclass(frozen=True, eq=False)
class Setup:
    """Everything the comparison needs except the target belief."""

    positions: np.ndarray
    target_sets: np.ndarray
    hazard_sets: np.ndarray
    hazard_probs: np.ndarray
    mu: np.ndarray
    alpha: np.ndarray
    dmu: np.ndarray
    dalpha: np.ndarray
    footprints: np.ndarray
    p_fp: float
    p_f: float
    robot: int = 0

    def gradient(self, method: str, target_probs: np.ndarray) -> np.ndarray:
        """Robot ``robot``'s gradient under ``method`` for the target belief ``target_probs``."""
        return information.approximate_gradient(
            method, self.robot, self.target_sets, target_probs, self.hazard_sets,
            self.hazard_probs, self.mu, self.alpha, self.dmu, self.dalpha,
            footprints=self.footprints, p_fp=self.p_fp, p_f=self.p_f,
        )

    def method_robots(self, method: str) -> list[int]:
        """Robot ``robot``'s clique (0-based) under ``method``."""
        return information.method_robots(method, self.robot, self.footprints).tolist()


def grid_bounds(nx: int, ny: int, width: float, height: float) -> np.ndarray:
    """Cells ``[x0, y0, x1, y1]`` of an ``nx x ny`` grid, row by row from the lower left."""
    xs, ys = np.linspace(0, width, nx + 1), np.linspace(0, height, ny + 1)
    return np.array([[xs[i], ys[j], xs[i + 1], ys[j + 1]] for j in range(ny) for i in range(nx)])


def cardinality_prior(sets: np.ndarray) -> np.ndarray:
    """Uniform over the cardinality, then uniform over the sets of each cardinality."""
    size = (np.asarray(sets) >= 0).sum(axis=1)
    counts = np.bincount(size)
    probs = 1.0 / counts[size]
    return probs / probs.sum()


def fig4_setup(config: HazardSearchConfig | None = None, positions=ROBOTS) -> Setup:
    """Our Fig. 4 configuration (see the module docstring)."""
    cfg = HazardSearchConfig() if config is None else config
    q = np.asarray(positions, dtype=np.float64)
    tcells = lattice_samples(grid_bounds(*cfg.root_cells, cfg.width, cfg.height),
                             cfg.sample_spacing)
    hcells = lattice_samples(grid_bounds(*cfg.hazard_cells, cfg.width, cfg.height),
                             cfg.sample_spacing)
    mu, dmu = cell_average_and_gradient(cfg.sensor_model, q, tcells)
    alpha, dalpha = cell_average_and_gradient(cfg.failure_model, q, hcells)
    hazard_sets = np.array(enumerate_sets(hcells.n_cells, cfg.max_hazards))
    return Setup(
        positions=q,
        target_sets=np.array(enumerate_sets(tcells.n_cells, MAX_TARGETS)),
        hazard_sets=hazard_sets,
        hazard_probs=cardinality_prior(hazard_sets),
        mu=mu, alpha=alpha, dmu=dmu, dalpha=dalpha,
        footprints=mu > 0.0,
        p_fp=cfg.p_fp, p_f=cfg.p_f,
    )


def angle_error(g: np.ndarray, reference: np.ndarray) -> float:
    """Signed angle (degrees, counter-clockwise positive) from ``reference`` to ``g``."""
    cross = reference[0] * g[1] - reference[1] * g[0]
    return float(np.degrees(np.arctan2(cross, reference @ g)))


def evaluate(setup: Setup, beliefs, n: int, progress: str):
    """Angle errors ``(n, 4)`` of SN, PW, FI, FF and call times ``(n, 5)`` (Full first)."""
    from .progress import progress as show_progress

    methods = ("full", *APPROXIMATIONS)
    errors = np.zeros((n, len(APPROXIMATIONS)))
    times = np.zeros((n, len(methods)))
    with show_progress(progress, n, "beliefs", transient=True) as prog:
        for b, probs in enumerate(beliefs):
            _one_belief(setup, methods, probs, b, errors, times)
            prog.advance(1)
    return errors, times


def _one_belief(setup: Setup, methods, probs, b: int, errors, times) -> None:
    """Row ``b`` of ``errors`` and ``times``: every method's gradient on belief ``probs``."""
    grads = {}
    for m, method in enumerate(methods):
        t0 = time.perf_counter()
        grads[method] = setup.gradient(method, probs)
        times[b, m] = time.perf_counter() - t0
    for m, method in enumerate(APPROXIMATIONS):
        errors[b, m] = angle_error(grads[method], grads["full"])


def near_uniform_beliefs(n_sets: int, n: int, rng: np.random.Generator):
    """Table I beliefs: each set's probability uniform in [0, 1], normalized."""
    for _ in range(n):
        p = rng.uniform(0.0, 1.0, n_sets)
        yield p / p.sum()


def concentrated_beliefs(n_sets: int, indices, mass: float = 0.95):
    """Fig. 5 beliefs: ``mass`` on one set, the rest uniform over the other sets."""
    for s in indices:
        p = np.full(n_sets, (1.0 - mass) / (n_sets - 1))
        p[s] = mass
        yield p


def _signed_max(x: np.ndarray) -> float:
    return float(x[np.argmax(np.abs(x))])


def markdown(setup: Setup, t_err, t_time, f_err, quick: bool) -> str:
    """The report: configuration, Table I and Fig. 5 summaries next to the paper's numbers."""
    methods = ("full", *APPROXIMATIONS)
    lines = ["# MI gradient approximations (Table I, Fig. 5)", ""]
    if quick:
        lines += ["**Quick run (smoke test): too few beliefs for meaningful statistics.**", ""]
    pos = ", ".join(f"{i + 1}: ({x:.1f}, {y:.1f})" for i, (x, y) in enumerate(setup.positions))
    cl = ", ".join(
        f"{LABELS[m]} {{{', '.join(str(r + 1) for r in setup.method_robots(m))}}}"
        for m in ("sn", "fi", "ff", "full")
    )
    lines += [
        f"Robots (m) {pos}; 4 x 4 cells of 5 m, at most {MAX_TARGETS} targets "
        f"({len(setup.target_sets)} sets); hazards 8 x 8 cells of 2.5 m, at most 2, "
        f"{len(setup.hazard_sets)} sets (cardinality prior). Robot 1's cliques: {cl}.",
        "",
        f"## Table I ({len(t_err)} near-uniform beliefs)",
        "",
        "| | " + " | ".join(LABELS[m] for m in methods) + " |",
        "|---|" + "---|" * len(methods),
        "| time (ms), ours | " + " | ".join(f"{1e3 * t_time[:, k].mean():.2f}"
                                         for k in range(len(methods))) + " |",
        "| time ratio to Full, ours | " + " | ".join(
            f"{t_time[:, k].mean() / t_time[:, 0].mean():.3f}" for k in range(len(methods))
        ) + " |",
        "| time (ms), paper | " + " | ".join(f"{1e3 * PAPER_TIME[m]:.1f}" for m in methods)
        + " |",
        "| time ratio to Full, paper | " + " | ".join(
            f"{PAPER_TIME[m] / PAPER_TIME['full']:.3f}" for m in methods) + " |",
        "| mean error (deg), ours | N/A | " + " | ".join(
            f"{t_err[:, k].mean():+.4f}" for k in range(len(APPROXIMATIONS))) + " |",
        "| std error (deg), ours | N/A | " + " | ".join(
            f"{t_err[:, k].std():.4f}" for k in range(len(APPROXIMATIONS))) + " |",
        "| mean error (deg), paper | N/A | " + " | ".join(
            f"{PAPER_MEAN_ERR[m]:+.3f}" for m in APPROXIMATIONS) + " |",
        "| std error (deg), paper | N/A | ~0.1 | ~0.1 | ~0.1 | ~0.1 |",
        "",
        f"## Fig. 5 ({len(f_err)} beliefs with 95% on one set)",
        "",
        "| | " + " | ".join(LABELS[m] for m in APPROXIMATIONS) + " |",
        "|---|" + "---|" * len(APPROXIMATIONS),
    ]
    q = np.percentile(f_err, [25, 50, 75], axis=0)
    rows = [
        ("median (deg)", [f"{v:+.3f}" for v in q[1]]),
        ("quartiles (deg)", [f"[{a:+.2f}, {b:+.2f}]" for a, b in zip(q[0], q[2], strict=True)]),
        ("mean abs (deg)", [f"{v:.3f}" for v in np.abs(f_err).mean(axis=0)]),
        ("max error (deg), ours", [f"{_signed_max(f_err[:, k]):+.2f}"
                                   for k in range(len(APPROXIMATIONS))]),
        ("max error (deg), paper", [f"{PAPER_MAX_ERR[m]:+.2f}" for m in APPROXIMATIONS]),
        (f"share abs > {LARGE_DEG:g} deg (%), ours",
         [f"{100 * np.mean(np.abs(f_err[:, k]) > LARGE_DEG):.2f}"
          for k in range(len(APPROXIMATIONS))]),
        ("share abs > 90 deg (%), ours", [f"{100 * np.mean(np.abs(f_err[:, k]) > 90):.2f}"
                                          for k in range(len(APPROXIMATIONS))]),
        ("not shown (%), paper", [f"{PAPER_NOT_SHOWN[m]:.2f}" for m in APPROXIMATIONS]),
    ]
    lines += [f"| {name} | " + " | ".join(vals) + " |" for name, vals in rows]
    lines += ["", f"Box plot: `fig5_boxplot.png` (errors beyond +-{LARGE_DEG:g} deg are not "
              "shown, as in the paper)."]
    return "\n".join(lines) + "\n"


def boxplot(f_err: np.ndarray, path: Path) -> None:
    """Fig. 5: box plots of the angle errors, large deviations left off the plot."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.0, 3.6))
    shown = [f_err[np.abs(f_err[:, k]) <= LARGE_DEG, k] for k in range(f_err.shape[1])]
    ax.boxplot(shown, whis=1.5, flierprops={"markersize": 2})
    ax.set_xticks(range(1, len(APPROXIMATIONS) + 1), [LABELS[m] for m in APPROXIMATIONS])
    reach = max((np.abs(x).max() for x in shown if x.size), default=LARGE_DEG)
    lim = min(LARGE_DEG, 1.1 * reach) if reach > 0 else LARGE_DEG
    ax.set_ylim(-lim, lim)  # tight to the data shown; never beyond the cut
    ax.axhline(0.0, color="0.7", lw=0.8, zorder=0)
    ax.set_ylabel("error in control direction (deg)")
    notes = ", ".join(
        f"{LABELS[m]} {100 * np.mean(np.abs(f_err[:, k]) > LARGE_DEG):.2f}%"
        for k, m in enumerate(APPROXIMATIONS)
    )
    ax.set_title(f"not shown (|err| > {LARGE_DEG:g} deg): {notes}", fontsize=7)
    ax.set_xlabel("approximation of the MI gradient")
    fig.text(0.01, 0.01, f"Fig. 5: signed angle from the Full direction to each method's, robot "
             f"1, {len(f_err)} beliefs with 95% on one set; box: quartiles, whiskers: 1.5 IQR.",
             fontsize=6, ha="left", va="bottom", wrap=True)
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    fig.savefig(path, dpi=150)
    plt.close(fig)


def main(argv=None) -> dict:
    """Run both experiments; return the arrays written to ``errors.npz``."""
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n")[0],
        epilog="writes OUT/approximations.md (Table I and Fig. 5 next to the paper's numbers), "
               "OUT/fig5_boxplot.png and OUT/errors.npz, and prints the tables",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    parser.add_argument("--out", type=Path, default=Path("out/approximations"),
                        help="output directory")
    parser.add_argument("--n-beliefs", type=int, default=500,
                        help="near-uniform beliefs for Table I")
    parser.add_argument("--seed", type=int, default=0, help="seed of the Table I beliefs")
    parser.add_argument("--quick", action="store_true",
                        help="smoke test: 5 Table I beliefs and 20 Fig. 5 beliefs")
    args = parser.parse_args(argv)
    if args.n_beliefs < 1:
        parser.error("--n-beliefs must be >= 1")

    setup = fig4_setup()
    n_sets = len(setup.target_sets)
    n_table = 5 if args.quick else args.n_beliefs
    fig5_idx = np.linspace(0, n_sets - 1, 20).astype(int) if args.quick else np.arange(n_sets)
    rng = np.random.default_rng(args.seed)
    for method in ("full", *APPROXIMATIONS):  # warm-up so the first timing is not an outlier
        setup.gradient(method, np.full(n_sets, 1.0 / n_sets))

    t_err, t_time = evaluate(setup, near_uniform_beliefs(n_sets, n_table, rng), n_table,
                             "Table I")
    f_err, _ = evaluate(setup, concentrated_beliefs(n_sets, fig5_idx), len(fig5_idx), "Fig. 5")

    args.out.mkdir(parents=True, exist_ok=True)
    report = markdown(setup, t_err, t_time, f_err, args.quick)
    (args.out / "approximations.md").write_text(report)
    boxplot(f_err, args.out / "fig5_boxplot.png")
    result = {"table1_errors": t_err, "table1_times": t_time, "fig5_errors": f_err,
              "fig5_sets": fig5_idx}
    np.savez(args.out / "errors.npz", **result)
    print(report)
    print(f"wrote {args.out / 'approximations.md'}, {args.out / 'fig5_boxplot.png'}, "
          f"{args.out / 'errors.npz'}")
    return result


if __name__ == "__main__":
    from .cli import script_main

    raise SystemExit(script_main(main, "baselines.compare_approximations"))
