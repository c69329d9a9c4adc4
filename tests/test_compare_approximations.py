"""Smoke test of ``baselines/compare_approximations.py`` (Table I and Fig. 5 reproduction)."""

from __future__ import annotations

import numpy as np
import pytest

from baselines import compare_approximations as ca


def _angle(g, ref) -> float:
    """Signed angle (degrees) from ``ref`` to ``g``, through complex numbers (independent of
    ``ca.angle_error``)."""
    return float(np.degrees(np.angle(complex(*g) / complex(*ref))))


def test_quick_run_writes_outputs(tmp_path, capsys):
    result = ca.main(["--quick", "--out", str(tmp_path)])
    for name in ("approximations.md", "fig5_boxplot.png", "errors.npz"):
        assert (tmp_path / name).stat().st_size > 0
    report = (tmp_path / "approximations.md").read_text()
    assert "Table I" in report and "Fig. 5" in report
    assert "Table I" in capsys.readouterr().out
    t_err, f_err = result["table1_errors"], result["fig5_errors"]
    assert t_err.shape == (5, 4) and f_err.shape == (20, 4)
    saved = np.load(tmp_path / "errors.npz")
    for key, value in result.items():
        np.testing.assert_array_equal(saved[key], value)
    n_sets = 6885
    np.testing.assert_array_equal(result["fig5_sets"],
                                  np.linspace(0, n_sets - 1, 20).astype(int))

    # the errors are what the documented beliefs give: recompute a few, angle computed apart
    setup = ca.fig4_setup()
    rng = np.random.default_rng(0)  # --seed 0: Table I's beliefs in order
    table = [p / p.sum() for p in (rng.uniform(0.0, 1.0, n_sets) for _ in range(2))]
    for b, probs in enumerate(table):
        full = setup.gradient("full", probs)
        for k, m in enumerate(ca.APPROXIMATIONS):
            assert t_err[b, k] == pytest.approx(_angle(setup.gradient(m, probs), full),
                                                abs=1e-9)
    for row in (0, 7, 19):
        probs = np.full(n_sets, 0.05 / (n_sets - 1))
        probs[result["fig5_sets"][row]] = 0.95
        full = setup.gradient("full", probs)
        for k, m in enumerate(ca.APPROXIMATIONS):
            assert f_err[row, k] == pytest.approx(_angle(setup.gradient(m, probs), full),
                                                  abs=1e-9)

    # Table I's finding on near-uniform beliefs (paper: SN -10.8 deg, the others ~0.5 deg):
    # single-node is off by degrees, the clique and pairwise methods by well under one
    assert np.all(np.abs(t_err[:, 0]) > 1.0)
    assert np.all(np.abs(t_err[:, 1:]) < 1.0)
    assert f"{t_err[:, 0].mean():+.4f}" in report  # the table shows these numbers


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
