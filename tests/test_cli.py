"""What a user touches: the console command, help texts, user policies, figures, summaries."""

import csv
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rich.console import Console

from baselines import cli, evaluate, run_gradient_policy
from baselines.common import check_policy_spec, make_policy
from hazard_search_env import hazard_search_v0
from hazard_search_env.core.config import HazardSearchConfig
from hazard_search_env.env.observation import ObservationLayout
from hazard_search_env.env.parallel import HazardSearchParallelEnv

ROOT = Path(__file__).resolve().parents[1]
SMALL = dict(n_robots=2, width=10.0, height=10.0, root_cells=(2, 2), max_leaves=16,
             max_targets=2, max_hazards=1, hazard_cells=(4, 4), max_cycles=30,
             hazard_base_clearance=2.0)


# ---- the console command ------------------------------------------------------------------
def test_console_script_is_declared_and_resolves():
    tomllib = pytest.importorskip("tomllib")  # Python 3.11+
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())
    target = meta["project"]["scripts"]["hazard-search"]
    module, _, func = target.partition(":")
    assert module == "baselines.cli" and getattr(cli, func) is cli.main


def test_help_lists_every_subcommand_and_its_module(capsys):
    assert cli.main(["--help"]) == 0
    text = capsys.readouterr().out
    for name in ("demo", "evaluate", "train-ppo", "train-rllib", "imitate",
                 "compare-approximations", "compare-refinement", "bench"):
        assert re.search(rf"^  {re.escape(name)}\s", text, re.M), name
    for module, _ in cli.COMMANDS.values():
        if module != "benchmarks":
            assert f"python -m {module}" in text


def test_unknown_subcommand_is_named(capsys):
    assert cli.main(["teleport"]) == 2
    assert "unknown subcommand 'teleport'" in capsys.readouterr().err
    assert cli.main(["bench", "gpu"]) == 2
    assert "unknown benchmark 'gpu'" in capsys.readouterr().err


@pytest.mark.parametrize("cmd", ["demo", "evaluate", "train-ppo", "train-rllib", "train-benchmarl",
                                 "imitate", "finetune-learned", "train-rl", "rl-report",
                                 "paired", "stage-figure",
                                 "compare-approximations", "compare-refinement",
                                 "bench env", "bench filters", "bench information"])
def test_every_subcommand_has_help_with_its_outputs(cmd, capsys):
    if cmd == "train-ppo":
        pytest.importorskip("stable_baselines3")  # the train extra (absent from .venv-rllib)
    with pytest.raises(SystemExit) as exc:
        cli.main([*cmd.split(), "--help"])
    assert exc.value.code == 0
    text = capsys.readouterr().out
    assert text.startswith(f"usage: hazard-search {cmd}")
    if not cmd.startswith("bench"):
        assert re.search(r"writes|outputs", text, re.I), "help does not say where it writes"


def test_evaluate_help_lists_policy_specs_defaults_and_outputs():
    text = evaluate.build_parser().format_help()
    for spec in ("mi_gradient[:ff|full|sn|pw|fi]", "random", "lawnmower[:SPACING]", "ppo:DIR",
                 "rllib:DIR", "package.module:ClassName"):
        assert spec in text
    for default in ("(default: 20)", "(default: out/eval)", "(default: process)"):
        assert default in text
    for out in ("results.csv", "results.md", "ospa.png", "final_ospa.png", "curves.npz"):
        assert out in text
    assert "(default: None)" not in text


def test_ray_commands_say_what_to_install_without_ray(tmp_path):
    import importlib.util

    if importlib.util.find_spec("ray") is not None:
        pytest.skip("Ray is installed here")
    from baselines import train_rllib

    with pytest.raises(SystemExit, match="needs Ray"):
        evaluate.main(["--quick", "--policies", "random", "--backend", "ray", "--out",
                       str(tmp_path)])
    with pytest.raises(SystemExit, match="needs Ray RLlib"):
        train_rllib.main(["--quick", "--out", str(tmp_path)])
    with pytest.raises(SystemExit, match="--iterations must be >= 1"):
        train_rllib.main(["--iterations", "0"])


def test_train_benchmarl_says_what_to_install_without_benchmarl(tmp_path):
    import importlib.util

    if importlib.util.find_spec("benchmarl") is not None:
        pytest.skip("BenchMARL is installed here")
    from baselines import train_benchmarl

    with pytest.raises(SystemExit, match="needs BenchMARL"):
        train_benchmarl.main(["--out", str(tmp_path)])
    with pytest.raises(SystemExit, match="--iterations must be >= 1"):
        train_benchmarl.main(["--iterations", "0"])
    from baselines.benchmarl_task import HazardSearchTask

    with pytest.raises(ImportError, match="make venv-benchmarl"):  # the module imports
        HazardSearchTask.PAPER.get_task()


def test_python_m_still_works():
    out = subprocess.run([sys.executable, "-m", "baselines.cli", "evaluate", "--help"],
                         cwd=ROOT, capture_output=True, text=True, timeout=120, check=True)
    assert "rllib:DIR" in out.stdout


# ---- user policies from the command line ---------------------------------------------------
USER_MODULE = '''
import numpy as np

class Still:
    """Never moves."""
    name = "still"

    def reset(self, seed=None):
        self.seed = seed

    def act(self, views, observations):
        return {a: np.zeros(2, dtype=np.float32) for a in observations}

class NeedsArgs:
    def __init__(self, speed):
        self.speed = speed

class NoAct:
    def reset(self, seed=None):
        pass
'''


def test_user_policy_class_from_the_command_line(tmp_path, monkeypatch):
    """The README's example spec runs through ``evaluate``: its rows are the user class's own
    episodes (equal to running the class directly, unlike random motion's), and a class that
    never moves leaves every robot where it started."""
    from baselines.common import QUICK, run_episode
    from examples.my_policies import Still

    monkeypatch.chdir(ROOT)
    spec = "examples.my_policies:Still"
    pol = make_policy(spec)
    assert isinstance(pol, Still) and pol.name == "still"
    rows = evaluate.main(["--quick", "--policies", f"{spec},random", "--seeds", "2",
                          "--workers", "1", "--out", str(tmp_path / "eval")])
    assert [r["policy"] for r in rows] == [spec, spec, "random", "random"]
    config = HazardSearchConfig(**QUICK)
    for row in rows:
        policy = Still() if row["policy"] == spec else make_policy("random")
        res, env = run_episode(config, policy, row["seed"], steps=15)
        assert row["final_ospa"] == float(res.ospa[-1].mean())
        assert row["final_entropy"] == float(res.entropy[-1].mean())
        assert row["failures"] == res.failures and row["steps"] == 15
        if row["policy"] == spec:  # never moved: a failed robot restarts at the base
            start = HazardSearchParallelEnv(config)
            start.reset(seed=row["seed"])
            never_failed = env.world.failures == 0
            moved = np.linalg.norm(env.world.positions - start.world.positions, axis=1)
            assert never_failed.any() and np.all(moved[never_failed] == 0.0)
    still = {r["seed"]: r["final_entropy"] for r in rows if r["policy"] == spec}
    rand = {r["seed"]: r["final_entropy"] for r in rows if r["policy"] == "random"}
    assert still != rand  # the spec was not resolved to another policy
    with open(tmp_path / "eval" / "results.csv") as fh:
        data = list(csv.DictReader(fh))
    assert list(data[0]) == evaluate.COLUMNS  # columns and their order unchanged
    assert float(data[0]["final_ospa"]) == rows[0]["final_ospa"]


def test_the_readme_names_a_user_policy_that_exists():
    import importlib

    text = (ROOT / "README.md").read_text()
    specs = set(re.findall(r"--policies ([\w.]+:[A-Z]\w*)", text))
    assert specs, "the README shows no user-class spec"
    for spec in specs:
        module, _, cls = spec.partition(":")
        assert hasattr(importlib.import_module(module), cls), spec


@pytest.mark.parametrize(("spec", "match"), [
    ("no_such_module_xyz:Policy", "cannot import module 'no_such_module_xyz'"),
    ("my_policies:Missing", "has no 'Missing'"),
    ("my_policies:NeedsArgs", "must build without arguments"),
    ("my_policies:NoAct", "lacks act"),
    ("teleport", "unknown policy 'teleport'"),
    ("lawnmower:wide", "spacing must be a number"),
    ("lawnmower:-1", "spacing must be > 0 m"),
    ("mi_gradient:bogus", "got 'bogus'"),
    ("ppo:/no/such/dir", "no PPO model directory"),
    ("learned:/no/such/dir", "no learned model directory"),
    ("learned:", "no learned model directory"),
    ("rllib:/no/such/dir", "no RLlib module"),
])
def test_bad_policy_specs_are_named(spec, match, tmp_path, monkeypatch):
    (tmp_path / "my_policies.py").write_text(USER_MODULE)
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(ValueError, match=re.escape(match)):
        check_policy_spec(spec)


# ---- figures, summaries, reprs ---------------------------------------------------------------
def _env_with_a_failure():
    env = hazard_search_v0.parallel_env(render_mode="rgb_array", **SMALL)
    env.reset(seed=0, options={"targets": [[7.0, 7.0]], "hazards": [[3.0, 3.0]],
                               "robots": [[3.0, 3.0], [1.0, 1.0]]})
    for _ in range(30):
        env.step({"robot_0": np.zeros(2), "robot_1": np.zeros(2)})
        if env.world.failures.sum():
            return env
    raise AssertionError("no failure next to the hazard")


def _texts(fig):
    out = []
    for ax in fig.axes:
        leg = ax.get_legend()
        if leg is not None:
            out += [t.get_text() for t in leg.get_texts()]
        out.append(ax.get_ylabel())
    for leg in fig.legends:
        out += [t.get_text() for t in leg.get_texts()]
    out += [t.get_text() for t in fig.texts]
    return " | ".join(out)


def test_fig6_has_legends_colourbars_failures_and_a_caption(tmp_path):
    from hazard_search_env.env.rendering import failure_points, fig6

    env = _env_with_a_failure()
    fp = failure_points(env.world)
    assert len(fp) == int(env.world.failures.sum())
    np.testing.assert_allclose(fp[0], [3.0, 3.0], atol=env.config.step_size * 30)
    fig = fig6(env.world, env.beliefs[0], env.entropy_history[0], env.cells_history[0],
               path=tmp_path / "fig6.png")
    text = _texts(fig)
    for label in ("true target", "true hazard", "robot failure", "robot path", "robot",
                  "base station", "target entropy", "number of cells",
                  "probability the cell holds a target", "probability the cell holds a hazard",
                  "background failure"):
        assert label in text, label
    assert len(fig.axes) == 4 + 2 + 1  # four panels, two colourbars, the cell-count twin axis
    assert (tmp_path / "fig6.png").stat().st_size > 0


def test_frames_have_a_legend_with_footprints_and_a_colourbar():
    from hazard_search_env.env.rendering import render_frame

    env = _env_with_a_failure()
    fig = render_frame(env.world, env.beliefs[0], env.entropy_history[0], env.cells_history[0])
    text = _texts(fig)
    for label in ("sensor footprint", "robot failure", "true target", "target occupancy"):
        assert label in text, label


def test_render_tolerates_a_wrappers_mode_argument():
    env = hazard_search_v0.parallel_env(render_mode="rgb_array", **SMALL)
    env.reset(seed=0)
    frame = env.render()
    np.testing.assert_array_equal(env.render(None), frame)  # RLlib's wrapper passes None
    np.testing.assert_array_equal(env.render("rgb_array"), frame)
    plain = hazard_search_v0.parallel_env(**SMALL)
    plain.reset(seed=0)
    assert plain.render() is None and plain.render(None) is None
    assert plain.render("rgb_array").shape == frame.shape
    with pytest.raises(ValueError, match="render mode"):
        env.render("ascii")


def test_demo_summary_has_units_and_rounding(tmp_path):
    summary = run_gradient_policy.main(["--steps", "4", "--no-gif", "--out", str(tmp_path),
                                        "--config", "n_robots=2", "width=10", "height=10",
                                        "root_cells=2,2", "max_leaves=16", "max_targets=2",
                                        "max_hazards=1", "hazard_cells=4,4",
                                        "hazard_base_clearance=2"])
    console = Console(record=True, width=120)
    console.print(run_gradient_policy.summary_table(summary, "t"))
    text = console.export_text()
    assert " m" in text and " nats" in text and " s" in text
    assert not re.search(r"\d\.\d{4,}", text), text  # no raw floats
    assert isinstance(summary["final_ospa_mean"], float)  # summary.json keeps plain numbers


def test_observation_layout_repr_lists_the_channels():
    text = repr(ObservationLayout(HazardSearchConfig()))
    assert "object at 0x" not in text and text.startswith("ObservationLayout(size=708")
    for name in ("ego_targets", "ego_hazards", "ego_outside", "ego_robots", "global_targets",
                 "global_hazards", "state"):
        assert name in text
    assert "[704:708)" in text


def test_ospa_band_is_clipped_to_what_is_possible():
    curves = [np.array([0.0, 0.0, 9.9]), np.array([0.0, 3.0, 10.0]),
              np.array([0.1, 0.0, 10.0])]
    m, lo, hi = evaluate.ospa_band(curves, 10.0)
    assert lo.min() >= 0.0 and hi.max() <= 10.0
    assert lo[1] == 0.0 and m[1] - 1.96 * np.std([0, 3, 0], ddof=1) / np.sqrt(3) < 0


def test_summary_intervals_show_the_clipped_range_where_they_leave_it():
    assert evaluate.format_interval(1.964, 0.575) == "1.964 ± 0.575"  # unchanged inside
    assert evaluate.format_interval(6.027, 7.786, 0.0, 10.0) == \
        "6.027 ± 7.786 [0.000, 10.000]"
    assert evaluate.format_interval(0.2, 0.5) == "0.200 ± 0.500 [0.000, 0.700]"
    rows = [{"policy": "p", "final_ospa": v, "final_entropy": 0.0, "cardinality_error": 0.0,
             "failures": f, "steps_to_ospa_1m": ""} for v, f in ((0.0, 0), (9.0, 3))]
    table = evaluate.summarize(rows, ["p"])
    assert "4.500 ± 8.820 [0.000, 10.000]" in table and "1.500 ± 2.940 [0.000, 4.440]" in table


def test_no_issue_references_in_help_texts_and_docs():
    files = subprocess.run(["git", "ls-files", "*.py", "*.md", "*.toml", "Makefile"], cwd=ROOT,
                           capture_output=True, text=True, check=True).stdout.split()
    assert files
    hits = [f for f in files if f != "tests/test_cli.py"
            and re.search(r"\(issue\b", (ROOT / f).read_text())]
    assert not hits, hits
