"""Ray RLlib smoke test: train on a local Ray, restore, act, evaluate (also on Ray).

Needs the ``rllib`` extra, which pins gymnasium 1.2.2, so it runs in its own venv: ``make
test-rllib`` (part of ``make test``) builds ``.venv-rllib`` from ``constraints-rllib.txt`` and
runs this file there; in the main venv it is skipped.
"""

import csv
import os

import numpy as np
import pytest

os.environ["RAY_USAGE_STATS_ENABLED"] = "0"  # no network here, and no reporting anyway
ray = pytest.importorskip("ray")
pytest.importorskip("ray.rllib")

from agents.rllib import RLlibPolicy, env_creator, module_path  # noqa: E402
from baselines import evaluate, train_rllib  # noqa: E402
from baselines.common import make_policy  # noqa: E402
from hazard_search_env.core.config import HazardSearchConfig  # noqa: E402
from hazard_search_env.env.parallel import HazardSearchParallelEnv  # noqa: E402

QUICK = {**evaluate.QUICK, "max_cycles": 25}


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    out = tmp_path_factory.mktemp("rllib")
    train_rllib.main(["--quick", "--iterations", "2", "--num-cpus", "2", "--env-runners", "1",
                      "--seed", "0", "--out", str(out)])
    assert not ray.is_initialized()  # the local Ray it started is shut down
    return out


def test_wrapper_render_and_fixed_info_shapes_through_rllibs_env():
    env = env_creator({**QUICK, "render_mode": "rgb_array"})
    obs, infos = env.reset(seed=0)
    frame = env.render()  # ParallelPettingZooEnv.render passes its own render_mode (None)
    assert frame.dtype == np.uint8 and frame.ndim == 3
    shapes = {a: i["map_targets"].shape for a, i in infos.items()}
    for _ in range(30):
        acts = {a: np.zeros(2, dtype=np.float32) for a in obs}
        obs, rew, term, trunc, infos = env.step(acts)
        assert {a: i["map_targets"].shape for a, i in infos.items()} == shapes
        if term["__all__"] or trunc["__all__"]:
            obs, infos = env.reset()
    env.close()


def test_training_writes_a_checkpoint_that_restores_and_acts(trained):
    for name in ("checkpoint", "config.json", "progress.csv", "meta.json"):
        assert (trained / name).exists(), name
    with open(trained / "progress.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [int(r["iteration"]) for r in rows] == [1, 2]
    assert float(rows[-1]["env_steps"]) > float(rows[0]["env_steps"]) > 0
    assert module_path(trained).is_dir()

    policy = make_policy(f"rllib:{trained}")
    assert isinstance(policy, RLlibPolicy)
    assert policy.config == HazardSearchConfig.from_dict(
        {**HazardSearchConfig().replace(**QUICK).to_dict(), "metrics_every": 25})
    env = HazardSearchParallelEnv(policy.config)
    obs, _ = env.reset(seed=0)
    policy.reset(0)
    views = {a: env.view(a) for a in obs}
    a1, a2 = policy.act(views, obs), policy.act(views, obs)
    assert set(a1) == set(env.agents)
    for a in a1:
        assert a1[a].shape == (2,) and a1[a].dtype == np.float32
        assert np.all(np.abs(a1[a]) <= 1.0)
        np.testing.assert_array_equal(a1[a], a2[a])  # deterministic
    while env.agents:
        obs, *_ = env.step(policy.act({a: env.view(a) for a in obs}, obs))
    # the same checkpoint restored through RLlib itself gives the same module weights
    from ray.rllib.core.rl_module.rl_module import RLModule

    again = RLModule.from_checkpoint(module_path(trained))
    for (k, v), (k2, v2) in zip(policy.module.state_dict().items(),
                                again.state_dict().items(), strict=True):
        assert k == k2 and np.array_equal(v.numpy(), v2.numpy())
    # the observation does not depend on the world: another world runs (with a warning);
    # another sensor radius changes the egocentric rasters and raises
    big = HazardSearchParallelEnv(HazardSearchConfig())
    big_obs, _ = big.reset(seed=0)
    with pytest.warns(UserWarning, match="width"):
        policy.act({a: big.view(a) for a in big_obs}, big_obs)
    with pytest.raises(ValueError, match="observation size"):
        odd = HazardSearchParallelEnv(policy.config.replace(sensor_radius=4.0))
        odd_obs, _ = odd.reset(seed=0)
        policy.act({a: odd.view(a) for a in odd_obs}, odd_obs)


def test_evaluate_rllib_policy_and_the_ray_backend_agree_with_the_process_pool(trained,
                                                                               tmp_path):
    specs = f"rllib:{trained},random"
    common = ["--quick", "--policies", specs, "--seeds", "2", "--steps", "25"]
    local = evaluate.main([*common, "--workers", "1", "--out", str(tmp_path / "local")])
    on_ray = evaluate.main([*common, "--backend", "ray", "--workers", "2",
                            "--out", str(tmp_path / "ray")])
    assert not ray.is_initialized()
    assert [r["policy"] for r in local] == [f"rllib:{trained}"] * 2 + ["random"] * 2
    timing = {"wall_time_s", "act_seconds"}  # the only columns that may differ
    strip = [{k: v for k, v in r.items() if k not in timing} for r in local]
    assert strip == [{k: v for k, v in r.items() if k not in timing} for r in on_ray]
    assert (tmp_path / "ray" / "results.csv").stat().st_size > 0


def test_the_rllib_example_evaluates_a_checkpoint(trained):
    # examples/rllib_local.py, from the repository root as its docstring says, on the fixture's
    # training directory (the training path it calls is train_rllib.main, run by the fixture)
    import ast
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    env = {**os.environ, "OMP_NUM_THREADS": "1", "RAY_USAGE_STATS_ENABLED": "0"}
    out = subprocess.run([sys.executable, "-m", "examples.rllib_local", "--checkpoint",
                          str(trained), "--steps", "10"], cwd=root, env=env,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    summary = ast.literal_eval(out.stdout.strip().splitlines()[-1])
    assert summary["steps"] == 10 and summary["policy"].startswith("rllib:")
    from baselines.common import run_episode

    policy = RLlibPolicy.load(trained)
    direct, _ = run_episode(policy.config, policy, seed=0, steps=10)  # the same episode here
    assert summary["final_ospa"] == round(float(direct.ospa[-1].mean()), 3)
    assert summary["failures"] == direct.failures
