"""Smoke test of ``baselines/compare_approximations.py`` (Table I and Fig. 5 reproduction)."""

from __future__ import annotations

import numpy as np

from baselines import compare_approximations as ca


def test_quick_run_writes_outputs(tmp_path, capsys):
    result = ca.main(["--quick", "--out", str(tmp_path)])
    for name in ("approximations.md", "fig5_boxplot.png", "errors.npz"):
        assert (tmp_path / name).stat().st_size > 0
    report = (tmp_path / "approximations.md").read_text()
    assert "Table I" in report and "Fig. 5" in report
    assert "Table I" in capsys.readouterr().out
    assert result["table1_errors"].shape == (5, 4)
    assert np.all(np.isfinite(result["fig5_errors"]))
    assert np.all(np.abs(result["fig5_errors"]) <= 180.0)


def test_fig4_configuration_cliques():
    setup = ca.fig4_setup()
    assert len(setup.target_sets) == 6885
    cliques = {m: setup.method_robots(m) for m in ("sn", "fi", "ff", "full")}
    assert cliques == {"sn": [0], "fi": [0, 1], "ff": [0, 1, 2], "full": [0, 1, 2, 3]}
    fp = setup.footprints
    assert fp.any(axis=0).all()  # the four footprints cover all 16 cells


def test_angle_error_sign():
    assert np.isclose(ca.angle_error(np.array([0.0, 1.0]), np.array([1.0, 0.0])), 90.0)
    assert np.isclose(ca.angle_error(np.array([1.0, -1.0]), np.array([1.0, 0.0])), -45.0)
