"""The leaderboard: a tiny board writes its CSV, table and figure, and the table's numbers are
the CSV's means."""

import csv
import re

import numpy as np
import pytest

from baselines import cli, leaderboard


def test_tiny_leaderboard_table_matches_csv(tmp_path):
    out = tmp_path / "board"
    rows = leaderboard.main(["--policies", "random,lawnmower", "--scenarios", "paper,dense-hazards",
                             "--seeds", "1", "--steps", "3", "--workers", "1", "--out", str(out)])
    assert len(rows) == 2 * 2 * 1
    for name in ("leaderboard.csv", "leaderboard.md", "leaderboard.png"):
        assert (out / name).stat().st_size > 0, name
    with open(out / "leaderboard.csv") as fh:
        csv_rows = list(csv.DictReader(fh))
    assert {(r["policy"], r["scenario"], r["seed"]) for r in csv_rows} == {
        (p, s, "0") for p in ("random", "lawnmower") for s in ("paper", "dense-hazards")}
    assert all(r["metric"] == "team_final_ospa" for r in csv_rows)
    assert all(float(r["score"]) == float(r["team_final_ospa"]) for r in csv_rows)
    md = (out / "leaderboard.md").read_text()
    assert "Public seeds 0..0 (1 per cell)" in md and "total CPU time" in md
    lines = [ln for ln in md.splitlines() if ln.startswith("| ")]
    header = [c.strip() for c in lines[0].strip("|").split("|")]
    assert header == ["policy", "paper", "dense-hazards"]
    for ln in lines[1:]:
        cells = [c.strip() for c in ln.strip("|").split("|")]
        policy = cells[0]
        for scenario, text in zip(header[1:], cells[1:], strict=True):
            mean = np.mean([float(r["score"]) for r in csv_rows
                            if r["policy"] == policy and r["scenario"] == scenario])
            shown = float(re.match(r"[-\d.]+", text).group(0))
            assert shown == pytest.approx(round(mean, 3), abs=1e-9), (policy, scenario)


def test_refusals_are_skipped_with_a_reason():
    from hazard_search_env.core.config import HazardSearchConfig

    cfg = HazardSearchConfig.from_scenario("large")
    why = leaderboard.refusal("ppo:models/ppo_default", "large", cfg, 300, 0)
    assert why and "paper" in why
    paper = HazardSearchConfig.from_scenario("paper")
    assert "max_cycles" in leaderboard.refusal("ppo:models/ppo_default", "paper", paper, 20, 0)
    assert leaderboard.refusal("random", "large", cfg, 300, 0) is None


def test_public_seeds_avoid_the_held_out_range():
    assert leaderboard.public_seeds(3) == [0, 1, 2]
    with pytest.raises(ValueError):
        leaderboard.public_seeds(9001)
    assert "leaderboard" in cli.COMMANDS
