"""What a newcomer meets in the first hour: progress under a pipe, tables that do not wrap,
one-line user errors with "did you mean", the layout as a mapping, the same env options on
every command, results.md's legend, the team OSPA plot, figures with integer ticks and a real
entropy axis at step 0."""

import io
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rich.console import Console

from baselines import cli, evaluate
from baselines.common import horizon_note
from baselines.progress import progress
from hazard_search_env import hazard_search_v0
from hazard_search_env.core.config import HazardSearchConfig
from hazard_search_env.env.observation import Channel, ObservationLayout

ROOT = Path(__file__).resolve().parents[1]
SMALL = dict(n_robots=2, width=10.0, height=10.0, root_cells=(2, 2), max_leaves=16,
             max_targets=2, max_hazards=1, hazard_cells=(4, 4), max_cycles=30,
             hazard_base_clearance=2.0)


# ---- progress and tables under a pipe -------------------------------------------------------
def test_progress_prints_plain_lines_when_not_a_terminal():
    buf = io.StringIO()
    console = Console(file=buf, width=60)  # a StringIO is not a terminal
    with progress("trial", 200, "steps", console) as prog:
        for t in range(200):
            prog.advance(1, f"OSPA {t:.2f} m")
    lines = buf.getvalue().splitlines()
    assert lines[0].startswith("trial: 0/200 steps (0%)")
    assert lines[-1].startswith("trial: 200/200 steps (100%)") and "OSPA 199.00 m" in lines[-1]
    assert len(lines) == 11  # the start and every tenth: never silent, never a flood
    assert all("\x1b" not in line for line in lines)  # no escape codes in a log


def test_evaluate_under_a_pipe_prints_progress_and_unwrapped_rows(tmp_path):
    out = subprocess.run(
        [sys.executable, "-m", "baselines.evaluate", "--quick", "--policies",
         "random,lawnmower", "--workers", "1", "--out", str(tmp_path)],
        cwd=ROOT, capture_output=True, text=True, timeout=300, check=True,
        env={"OMP_NUM_THREADS": "1", "MPLBACKEND": "Agg", "PATH": "/usr/bin:/bin",
             "COLUMNS": "80"})
    lines = out.stdout.splitlines()
    assert any(re.match(r"evaluate: 4/4 episodes \(100%\)", x) for x in lines), out.stdout
    rows = [x for x in lines if x.startswith("|")]
    assert len(rows) == 4 and all(x.endswith("|") for x in rows)  # header, rule, 2 policies
    assert max(map(len, rows)) > 80  # longer than the pipe's 80 columns, still one line each


def test_one_progress_library_no_tqdm():
    hits = []
    for folder in ("baselines", "agents", "hazard_search_env", "benchmarks", "examples"):
        for f in (ROOT / folder).rglob("*.py"):
            if re.search(r"^\s*(from|import) tqdm", f.read_text(), re.M):
                hits.append(str(f.relative_to(ROOT)))
    assert not hits, hits


# ---- user errors -------------------------------------------------------------------------
def _cli_error(argv, capsys) -> list[str]:
    with pytest.raises(SystemExit) as exc:
        cli.main(argv)
    assert exc.value.code == 2
    return capsys.readouterr().err.strip().splitlines()


def test_a_config_typo_is_one_line_with_did_you_mean_and_a_hint(capsys, tmp_path):
    err = _cli_error(["evaluate", "--quick", "--config", "n_robot=3", "--out", str(tmp_path)],
                     capsys)
    assert len(err) == 2, err
    assert err[0].startswith("hazard-search evaluate: error: unknown config keys: 'n_robot' "
                             "(did you mean 'n_robots'?)")
    assert "allowed" not in err[0]  # the suggestion, not all 48 fields
    assert err[1].startswith("hint:") and "--debug" in err[1]
    with pytest.raises(ValueError, match="did you mean 'n_robots'"):
        cli.main(["evaluate", "--debug", "--quick", "--config", "n_robot=3"])


def test_config_keys_policy_specs_and_scenarios_suggest_the_closest(capsys):
    with pytest.raises(ValueError, match=r"'sensor_radus' \(did you mean 'sensor_radius'\?\)"):
        HazardSearchConfig().replace(sensor_radus=3.0)
    with pytest.raises(ValueError, match="unknown config keys: 'zzz'; allowed: "):
        HazardSearchConfig.from_dict({"zzz": 1})  # nothing close: the fields are listed
    err = _cli_error(["evaluate", "--quick", "--policies", "lawnmover:2"], capsys)
    assert "unknown policy 'lawnmover:2' (did you mean 'lawnmower:2'?)" in err[0]
    err = _cli_error(["evaluate", "--scenario", "larg"], capsys)
    assert any("did you mean 'large'?" in x for x in err), err


def test_a_missing_extra_names_it(capsys):
    err = ModuleNotFoundError("No module named 'stable_baselines3'", name="stable_baselines3")
    msg, hint = cli.error_lines(err, "hazard-search train-ppo")
    assert "'train' extra" in msg and "pip install -e '.[train]'" in hint


def test_python_m_scripts_give_the_same_one_line_errors(tmp_path):
    out = subprocess.run([sys.executable, "-m", "baselines.run_gradient_policy", "--config",
                          "n_robots=0", "--out", str(tmp_path)], cwd=ROOT, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 2
    err = out.stderr.strip().splitlines()
    assert len(err) == 2 and "n_robots" in err[0] and "Traceback" not in out.stderr, out.stderr


def test_a_learned_policy_off_its_horizon_gets_a_hint():
    note = horizon_note("ppo:models/ppo_default", 50)
    assert "max_cycles=200" in note and "--steps 200" in note
    assert horizon_note("ppo:models/ppo_default", 200) is None
    assert horizon_note("random", 50) is None
    with pytest.raises(ValueError, match="use --steps 200"):
        evaluate.main(["--policies", "ppo:models/ppo_default", "--steps", "50", "--seeds", "1",
                       "--out", "/nonexistent/never-written"])


# ---- the observation layout is a mapping ---------------------------------------------------
def test_observation_layout_is_a_read_only_mapping():
    from collections.abc import Mapping

    lay = ObservationLayout(HazardSearchConfig())
    assert isinstance(lay, Mapping)
    names = ["ego_targets", "ego_hazards", "ego_outside", "ego_robots", "global_targets",
             "global_hazards", "state"]
    assert list(lay) == names and list(lay.keys()) == names and len(lay) == 7
    assert all(isinstance(c, Channel) for c in lay.values())
    assert dict(lay.items())["state"].slice == slice(704, 708) and "state" in lay
    assert lay.get("nothing") is None
    assert sum(c.size for c in lay.values()) == lay.size == 708
    assert lay.channels["ego_targets"] is lay["ego_targets"]  # the old attribute still works
    with pytest.raises(TypeError):
        lay["state"] = None
    with pytest.raises(TypeError):
        lay.channels["state"] = None
    assert lay == ObservationLayout(HazardSearchConfig()) and len({lay, lay}) == 1
    assert lay != ObservationLayout(HazardSearchConfig(sensor_radius=3.0))


# ---- the same env options everywhere -------------------------------------------------------
ENV_COMMANDS = ["demo", "evaluate", "train-ppo", "imitate", "finetune-learned", "train-rllib",
                "compare-refinement", "validate-factored"]


@pytest.mark.parametrize("cmd", ENV_COMMANDS)
def test_every_command_that_builds_an_env_takes_scenario_and_config(cmd, capsys):
    if cmd in ("train-ppo", "finetune-learned"):
        pytest.importorskip("stable_baselines3")
    with pytest.raises(SystemExit):
        cli.main([cmd, "--help"])
    text = capsys.readouterr().out
    assert "--scenario NAME" in text and "--config [KEY=VALUE ...]" in text, cmd


def test_train_ppo_builds_its_config_from_the_scenario():
    pytest.importorskip("stable_baselines3")
    from baselines import train_ppo

    train_cfg, eval_cfg = train_ppo.make_configs(
        train_ppo.parse_args(["--scenario", "large", "--config", "n_robots=8"]))
    assert eval_cfg.width == 100.0 and eval_cfg.n_robots == 8 and eval_cfg.belief == "factored"


# ---- results.md and the plots ------------------------------------------------------------
def test_results_md_says_what_the_numbers_mean_and_one_run_has_no_interval(tmp_path):
    evaluate.main(["--quick", "--policies", "random", "--seeds", "1", "--workers", "1",
                   "--out", str(tmp_path)])
    text = (tmp_path / "results.md").read_text()
    assert "± 0.000" not in text and "±" not in text.split("\n\n")[1]
    flat = " ".join(text.split())
    assert "half-width of the 95% interval" in flat and "`[a, b]`" in flat
    assert "With one run there is no interval" in flat
    curves = np.load(tmp_path / "curves.npz")
    assert {"random|0", "team|random|0"} <= set(curves.files)
    import matplotlib.image as mpimg

    h, w = mpimg.imread(tmp_path / "ospa.png").shape[:2]
    assert w > 1.8 * h  # two panels: the robots' own estimates and the team belief's


def test_format_interval_with_one_run_is_the_value_alone():
    assert evaluate.format_interval(1.5, float("nan")) == "1.500"
    m, h = evaluate._ci95(np.array([2.0]))
    assert m == 2.0 and np.isnan(h)


# ---- figures ---------------------------------------------------------------------------------
def _panel(fig, ylabel):
    return next(ax for ax in fig.axes if ax.get_ylabel() == ylabel)


def _integer_ticks(ax_axis, lo, hi):
    ticks = [t for t in ax_axis.get_majorticklocs() if lo - 1e-9 <= t <= hi + 1e-9]
    return ticks and all(float(t).is_integer() for t in ticks)


def test_fig6_has_integer_ticks_one_font_size_and_a_legend_off_the_curves(tmp_path):
    from hazard_search_env.env.rendering import FONT_SIZE, fig6

    env = hazard_search_v0.parallel_env(**SMALL)
    env.reset(seed=0)
    for _ in range(6):
        env.step({a: np.array([0.3, 0.2]) for a in env.agents})
    cells = [16, 16, 17, 17, 17, 18, 18]  # a small range: the default locator gives 16.5
    fig = fig6(env.world, env.beliefs[0], env.entropy_history[0], cells,
               path=tmp_path / "fig6.png")
    ax2 = _panel(fig, "number of cells $m_T$")
    assert _integer_ticks(ax2.yaxis, *ax2.get_ylim())
    ax = _panel(fig, "entropy (nats)")
    assert _integer_ticks(ax.xaxis, *ax.get_xlim())
    sizes = {t.get_fontsize() for a in fig.axes for t in
             [a.xaxis.label, a.yaxis.label, *a.get_xticklabels(), *a.get_yticklabels()]
             if t.get_text()}
    assert sizes == {FONT_SIZE}, sizes
    h = np.asarray(env.entropy_history[0])
    assert h.max() < ax.get_ylim()[1] / 1.2  # headroom above the curve holds the legend


def test_render_at_step_0_has_a_real_entropy_axis():
    env = hazard_search_v0.parallel_env(render_mode="rgb_array", **SMALL)
    env.reset(seed=0)
    frame = env.render()
    assert frame.ndim == 3 and frame.dtype == np.uint8
    fig = env._fig
    ax = _panel(fig, "entropy (nats)")
    h0 = float(env.entropy_history[0][0])
    lo, hi = ax.get_ylim()
    assert lo == 0.0 and hi > h0 > 0.0 and hi - lo >= 1.0  # not -0.04..0.04
    x0, x1 = ax.get_xlim()
    assert x0 == 0.0 and x1 >= 1.0
    line = ax.get_lines()[0]
    assert len(line.get_xdata()) == 1 and line.get_marker() == "o"  # the one value, visible
    ax2 = _panel(fig, "number of cells $m_T$")
    assert _integer_ticks(ax2.yaxis, *ax2.get_ylim())

