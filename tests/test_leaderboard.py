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


def test_resume_runs_only_the_missing_episodes(tmp_path, monkeypatch):
    out = tmp_path / "board"
    common = ["--policies", "random", "--scenarios", "paper", "--steps", "3", "--workers", "1",
              "--out", str(out)]
    first = leaderboard.main([*common, "--seeds", "1"])
    ran = []
    real = leaderboard.evaluate._run_process

    def counting(jobs, workers, advance):
        ran.extend((j[1], j[2]) for j in jobs)
        return real(jobs, workers, advance)

    monkeypatch.setattr(leaderboard.evaluate, "_run_process", counting)
    rows = leaderboard.main([*common, "--seeds", "2", "--resume"])
    assert ran == [("random", 1)]  # seed 0 came from the CSV
    assert [r["seed"] for r in rows] == ["0", 1]
    assert float(rows[0]["score"]) == first[0]["score"]
    with open(out / "leaderboard.csv") as fh:
        assert [r["seed"] for r in csv.DictReader(fh)] == ["0", "1"]
    # another horizon is another episode: nothing is reused
    ran.clear()
    leaderboard.main(["--policies", "random", "--scenarios", "paper", "--steps", "4",
                      "--workers", "1", "--out", str(out), "--seeds", "1", "--resume"])
    assert ran == [("random", 0)]
    with open(out / "leaderboard.csv") as fh:  # the 3-step rows are kept beside the 4-step one
        assert sorted((r["horizon"], r["seed"]) for r in csv.DictReader(fh)) == [
            ("3", "0"), ("3", "1"), ("4", "0")]
    (out / "leaderboard.csv").write_text("policy,seed\nrandom,0\n")
    with pytest.raises(ValueError, match="--resume"):
        leaderboard.main([*common, "--seeds", "1", "--resume"])


def test_table_only_runs_nothing_and_counts_each_cells_seeds(tmp_path, monkeypatch):
    out = tmp_path / "board"
    common = ["--scenarios", "paper", "--steps", "3", "--workers", "1", "--out", str(out)]
    leaderboard.main([*common, "--policies", "random", "--seeds", "2"])
    leaderboard.main([*common, "--policies", "lawnmower", "--seeds", "1", "--resume"])

    def refuse(*a, **k):
        raise AssertionError("--table-only ran an episode")

    monkeypatch.setattr(leaderboard.evaluate, "_run_process", refuse)
    before = (out / "leaderboard.csv").read_bytes()
    rows = leaderboard.main([*common, "--policies", "random,lawnmower,mi_gradient", "--seeds", "2",
                             "--table-only"])
    assert (out / "leaderboard.csv").read_bytes() == before  # read, never rewritten
    assert sorted((r["policy"], str(r["seed"])) for r in rows) == [
        ("lawnmower", "0"), ("random", "0"), ("random", "1")]
    md = (out / "leaderboard.md").read_text()
    line = {ln.split("|")[1].strip(): ln for ln in md.splitlines() if ln.startswith("| ")}
    assert "(n=1)" in line["lawnmower"] and "(n=" not in line["random"]
    assert line["mi_gradient"].split("|")[2].strip() == "-"
    assert "- mi_gradient on paper" in md and "no episode run" in md
    assert "fewer where (n=k) says" in md
    with pytest.raises(ValueError, match="--table-only"):
        leaderboard.main([*common, "--policies", "random", "--table-only", "--out",
                          str(tmp_path / "none")])


@pytest.mark.slow
def test_the_quick_board_runs_every_shipped_policy_where_it_can(tmp_path):
    """``--quick`` end to end (about 2 minutes on 2 cores; ``pytest -m slow``): every
    scenario, every default policy, each cell run or skipped with its reason."""
    out = tmp_path / "quick"
    rows = leaderboard.main(["--quick", "--out", str(out)])
    md = (out / "leaderboard.md").read_text()
    ran = {(r["policy"], r["scenario"]) for r in rows}
    for p in leaderboard.DEFAULT_POLICIES:
        for sc in leaderboard.QUICK_SCENARIOS:
            assert (p, sc) in ran or f"- {p} on {sc}:" in md, (p, sc)
    assert ("mi_gradient", "huge") in ran and ("learned:models/rl_paper", "paper") in ran
    assert all(len([r for r in rows if (r["policy"], r["scenario"]) == c]) == 2 for c in ran)
    assert "Not run" not in md
