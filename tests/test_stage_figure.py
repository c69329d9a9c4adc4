"""``baselines.stage_figure``: stages from evaluate's CSVs, refused on mismatched seeds."""

from __future__ import annotations

import csv

import pytest

from baselines import stage_figure


def _csv(path, rows):
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=["policy", "seed", "final_ospa", "team_final_ospa"])
        w.writeheader()
        for r in rows:
            w.writerow(r)


def test_stage_figure_draws_stages_and_refuses_bad_input(tmp_path):
    rows = [{"policy": p, "seed": s, "final_ospa": 1.0 + s, "team_final_ospa": v + 0.1 * s}
            for p, v in (("a", 3.0), ("b", 2.0), ("ref", 2.5)) for s in (0, 1, 2)]
    _csv(tmp_path / "r1.csv", rows[:6])
    _csv(tmp_path / "r2.csv", rows[6:])
    out = stage_figure.main(["--results", str(tmp_path / "r1.csv"), str(tmp_path / "r2.csv"),
                             "--stage", "start=a@0", "--stage", "next=b@100",
                             "--baselines", "ref", "--metric", "team_final_ospa",
                             "--out", str(tmp_path / "f.png")])
    assert out.stat().st_size > 1000
    assert stage_figure.read_rows([str(tmp_path / "r1.csv")], "team_final_ospa")["b"][2] == \
        pytest.approx(2.2)
    with pytest.raises(ValueError, match="LABEL=POLICY@STEPS"):
        stage_figure.parse_stage("a@3")
    with pytest.raises(ValueError, match="STEPS must be a number"):
        stage_figure.parse_stage("x=a@many")
    with pytest.raises(ValueError, match=">= 0"):
        stage_figure.parse_stage("x=a@-1")
    with pytest.raises(ValueError, match="no rows of 'zz'"):
        stage_figure.main(["--results", str(tmp_path / "r1.csv"), "--stage", "s=zz@0",
                           "--baselines", "", "--out", str(tmp_path / "g.png")])
    _csv(tmp_path / "r3.csv", [{"policy": "c", "seed": 5, "final_ospa": 1,
                                "team_final_ospa": 1}])
    with pytest.raises(ValueError, match="other seeds"):
        stage_figure.main(["--results", str(tmp_path / "r1.csv"), str(tmp_path / "r3.csv"),
                           "--stage", "s=a@0", "--stage", "t=c@1", "--baselines", "",
                           "--out", str(tmp_path / "g.png")])
    with pytest.raises(ValueError, match="appears twice"):
        stage_figure.read_rows([str(tmp_path / "r1.csv")] * 2, "final_ospa")
