"""The scripts run end to end in their quick modes and write what they promise."""

import csv
import json

import pytest
from ospa_reference import C, brute_ospa, replay

from baselines import evaluate, run_gradient_policy
from baselines.common import make_policy
from hazard_search_env.core.config import HazardSearchConfig

SMALL = ["n_robots=2", "width=10", "height=10", "root_cells=2,2", "max_leaves=16",
         "max_targets=2", "max_hazards=1", "hazard_cells=4,4", "hazard_base_clearance=2"]


def test_evaluate_quick_writes_csv_table_and_plots(tmp_path):
    rows = evaluate.main(["--quick", "--policies", "mi_gradient:sn,random,lawnmower",
                          "--out", str(tmp_path), "--workers", "1"])
    assert len(rows) == 6
    with open(tmp_path / "results.csv") as fh:
        data = list(csv.DictReader(fh))
    assert {"policy", "seed", "final_ospa", "failures", "final_entropy"} <= set(data[0])
    assert {r["policy"] for r in data} == {"mi_gradient:sn", "random", "lawnmower"}
    # each row's final OSPA is the mean over the robots of the OSPA of their MAP estimates
    # against the truth: replay the episodes and recompute it apart from core.metrics
    quick = HazardSearchConfig(**evaluate.QUICK, max_cycles=15)
    for r in data:
        ref = replay(quick, make_policy(r["policy"]), int(r["seed"]))
        assert float(r["final_ospa"]) == pytest.approx(ref["robots"], abs=1e-9), r
        assert float(r["team_final_ospa"]) == pytest.approx(ref["team"], abs=1e-9), r
        assert int(r["n_true_targets"]) == ref["n_true"]
        assert r["steps_to_ospa_1m"] == "" or 0 <= int(r["steps_to_ospa_1m"]) <= 15
    for name in ("results.md", "ospa.png", "final_ospa.png", "curves.npz"):
        assert (tmp_path / name).stat().st_size > 0


def test_evaluate_rejects_bad_config_and_policy(tmp_path):
    import pytest

    with pytest.raises(ValueError, match="tau_o"):
        evaluate.main(["--quick", "--out", str(tmp_path), "--config", "tau_o=3"])
    with pytest.raises(ValueError, match="unknown policy"):
        evaluate.main(["--quick", "--out", str(tmp_path), "--policies", "teleport"])


def test_run_gradient_policy_writes_figure_gif_and_summary(tmp_path):
    summary = run_gradient_policy.main(["--steps", "6", "--out", str(tmp_path), "--gif-every",
                                        "3", "--config", *SMALL])
    assert (tmp_path / "fig6.png").stat().st_size > 0
    assert (tmp_path / "run.gif").stat().st_size > 0
    saved = json.loads((tmp_path / "summary.json").read_text())
    assert saved["steps"] == 6 == summary["steps"]
    for key in ("final_ospa_mean", "expected_targets_robot0", "true_targets", "failures",
                "wall_time_s"):
        assert key in saved


def test_compare_refinement_quick(tmp_path):
    from baselines import compare_refinement

    table = compare_refinement.main(["--quick", "--out", str(tmp_path), "--workers", "1"])
    assert "| paper | 0.6 | 0.05 |" in table and "| conserving | 0.6 | 0.05 |" in table
    assert (tmp_path / "refinement.md").read_text() == table


def test_results_record_the_decision_time_of_every_policy(tmp_path):
    import csv

    from baselines import evaluate

    evaluate.main(["--quick", "--policies", "mi_gradient,random", "--workers", "1", "--out",
                   str(tmp_path)])
    with open(tmp_path / "results.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0])[-2:] == ["act_seconds", "team_final_ospa"]  # new columns at the end
    t = {r["policy"]: float(r["act_seconds"]) for r in rows}
    assert t["mi_gradient"] > t["random"] > 0  # the controller's decisions cost more
    assert all(float(r["act_seconds"]) < float(r["wall_time_s"]) for r in rows)
    assert "decisions (s per episode)" in (tmp_path / "results.md").read_text()
    quick = HazardSearchConfig(**evaluate.QUICK, max_cycles=15)
    for r in rows:  # the team belief's OSPA, recomputed on a replay of the episode
        ref = replay(quick, make_policy(r["policy"]), int(r["seed"]))
        assert float(r["team_final_ospa"]) == pytest.approx(ref["team"], abs=1e-9), r


def test_the_reference_ospa_by_hand():
    assert brute_ospa([], []) == 0.0
    assert brute_ospa([[0, 0]], []) == C == evaluate.OSPA_C
    assert brute_ospa([[0, 0]], [[3, 4]]) == 5.0
    assert brute_ospa([[0, 0]], [[1, 0], [9, 9]]) == 5.5  # (1 + 10) / 2
    assert brute_ospa([[0, 0], [5, 5]], [[5, 6], [0, 1]]) == 1.0  # the crossed assignment


def test_scripts_run_blas_on_one_thread_unless_told_otherwise():
    """Two BLAS threads round a long dot product differently; the scripts' results (and the
    README's) are single-threaded whatever the caller's environment."""
    import os
    import subprocess
    import sys

    code = ("import sys\n"
            "if sys.argv[1] == 'scripts':\n    import baselines  # noqa: F401\n"
            "import numpy as np\n"
            "rng = np.random.default_rng(0)\n"
            "print(repr(float(np.dot(rng.random(300_000), rng.random(300_000)))))\n")
    clean = {k: v for k, v in os.environ.items()
             if k not in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}

    def run(mode, env):
        return subprocess.run([sys.executable, "-c", code, mode], env=env, check=True,
                              capture_output=True, text=True).stdout

    single = run("plain", {**clean, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"})
    assert run("scripts", clean) == single
