"""Every example in examples/ runs (each in a fresh interpreter, from the repository root, as
its docstring says), with small arguments."""

import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "OMP_NUM_THREADS": "1", "MPLBACKEND": "Agg"}


def _run(module: str, *args: str) -> dict:
    out = subprocess.run([sys.executable, "-m", module, *args], cwd=ROOT, env=ENV,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    return out.stdout


def _summary(stdout: str) -> dict:
    return ast.literal_eval(stdout.strip().splitlines()[-1])


def test_every_example_has_a_test():
    tested = {"my_policies", "large_scenario", "vector_stepping", "custom_scenario",
              "torchrl_loop",
              "rllib_local"}  # in tests/test_rllib.py, which runs in the RLlib venv
    present = {p.stem for p in (ROOT / "examples").glob("*.py") if p.stem != "__init__"}
    assert present == tested, present ^ tested


def test_my_policies_from_the_command_line(tmp_path):
    out = _run("baselines.evaluate", "--quick", "--policies",
               "examples.my_policies:Still,examples.my_policies:AwayFromBase", "--seeds", "1",
               "--workers", "1", "--out", str(tmp_path))
    assert "| examples.my_policies:Still | 1 |" in out
    assert (tmp_path / "results.md").is_file()


def test_large_scenario_writes_its_figure(tmp_path):
    s = _summary(_run("examples.large_scenario", "--steps", "4", "--robots", "8", "--out",
                      str(tmp_path)))
    assert s["steps"] == 4 and s["robots"] == 8 and 0.0 <= s["team_ospa"] <= 10.0
    assert (tmp_path / "large.png").stat().st_size > 10_000


def test_vector_stepping():
    pytest.importorskip("torch")
    s = _summary(_run("examples.vector_stepping", "--num-envs", "3", "--steps", "5"))
    assert s["obs_shape"] == (3, 4, 708) and s["obs_dtype"] == "torch.float32"
    assert len(s["reward_per_env"]) == 3 and s["channels"][0] == "ego_targets"


def test_custom_scenario_registers_and_runs_its_hook():
    s = _summary(_run("examples.custom_scenario", "--steps", "5"))
    assert s["scenario"] == "corridor" and s["world"] == (60.0, 10.0)
    assert s["hazards"] == [[30.0, 5.0]] and s["steps"] == 5


def test_torchrl_loop_trains():
    pytest.importorskip("torchrl")
    out = _run("examples.torchrl_loop", "--iterations", "2", "--num-envs", "2", "--horizon",
               "4")
    assert "iteration 2/2: mean team return" in out
