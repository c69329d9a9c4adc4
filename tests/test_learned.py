"""The learned (imitation) policy: invariances, team and world sizes, saving, determinism, and
the dataset -> behaviour cloning -> DAgger -> evaluate pipeline on a tiny config."""

import csv
import json
import warnings

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from agents.base import Policy  # noqa: E402
from agents.learned import LearnedPolicy, batch_arrays, batch_inputs  # noqa: E402
from agents.learned.features import NEIGHBOUR_DIM, FeatureExtractor, self_size  # noqa: E402
from agents.learned.net import DeepSetPolicyNet  # noqa: E402
from baselines import evaluate, imitate  # noqa: E402
from baselines.behaviour_cloning import TrainSettings, reflection, split_by_seed, train  # noqa: E402
from baselines.common import check_policy_spec, make_policy  # noqa: E402
from baselines.evaluate import QUICK  # noqa: E402
from baselines.imitation_data import concat, load_dataset, rollout, save_dataset  # noqa: E402
from hazard_search_env.core.config import HazardSearchConfig  # noqa: E402
from hazard_search_env.env.parallel import HazardSearchParallelEnv  # noqa: E402

torch.set_num_threads(1)


def _policy(config: HazardSearchConfig, seed: int = 0) -> LearnedPolicy:
    torch.manual_seed(seed)
    net = DeepSetPolicyNet(self_size(config), NEIGHBOUR_DIM, (32, 32), (16, 16), 16)
    rng = np.random.default_rng(seed)
    net.set_normalization(rng.normal(0, 0.1, self_size(config)),
                          rng.uniform(0.5, 2.0, self_size(config)))
    return LearnedPolicy(net, config=config)


def _inputs(rng, b=3, k=5, d=40):
    x = rng.normal(size=(b, d)).astype(np.float32)
    nbr = rng.normal(size=(b, k, NEIGHBOUR_DIM)).astype(np.float32)
    mask = np.ones((b, k), dtype=bool)
    mask[1, 3:] = False
    mask[2, :] = False
    return x, nbr, mask


def test_outputs_do_not_depend_on_the_neighbour_order_nor_on_padding():
    rng = np.random.default_rng(0)
    net = DeepSetPolicyNet(40, NEIGHBOUR_DIM, (32, 32), (16, 16), 16).eval()
    x, nbr, mask = _inputs(rng)
    pol = LearnedPolicy(net)
    with torch.no_grad():
        ref = net(*map(torch.from_numpy, (x, nbr, mask))).numpy()
    for _ in range(5):
        perm = rng.permutation(nbr.shape[1])
        with torch.no_grad():
            out = net(*map(torch.from_numpy, (x, nbr[:, perm], mask[:, perm]))).numpy()
        np.testing.assert_allclose(out, ref, rtol=0, atol=1e-6)
        np.testing.assert_allclose(pol.fast(x, nbr[:, perm], mask[:, perm]), ref, atol=1e-5)
    padded = np.concatenate([nbr, rng.normal(size=(3, 2, NEIGHBOUR_DIM)).astype(np.float32)], 1)
    pmask = np.concatenate([mask, np.zeros((3, 2), bool)], 1)
    with torch.no_grad():
        out = net(*map(torch.from_numpy, (x, padded, pmask))).numpy()
    np.testing.assert_allclose(out, ref, rtol=0, atol=1e-6)
    # no neighbour at all: the same as a row whose mask is all False
    with torch.no_grad():
        none = net(torch.from_numpy(x[2:]), torch.zeros(1, 0, NEIGHBOUR_DIM),
                   torch.zeros(1, 0, dtype=torch.bool)).numpy()
    np.testing.assert_allclose(none, ref[2:], atol=1e-6)


def test_policy_actions_are_invariant_to_the_order_of_the_views_neighbours():
    cfg = HazardSearchConfig(n_robots=5)
    env = HazardSearchParallelEnv(cfg)
    obs, _ = env.reset(seed=10000)
    pol = _policy(cfg)
    fx = FeatureExtractor()
    views = {a: env.view(a) for a in obs}
    selfs, nbrs = zip(*(fx(views[a], obs[a]) for a in obs), strict=True)
    rng = np.random.default_rng(1)
    shuffled = [n[rng.permutation(len(n))] for n in nbrs]
    assert any(len(n) > 1 for n in nbrs)
    np.testing.assert_allclose(pol.predict(list(selfs), shuffled), pol.predict(list(selfs),
                               list(nbrs)), rtol=0, atol=1e-6)
    np.testing.assert_allclose(pol.predict_torch(list(selfs), shuffled),
                               pol.predict(list(selfs), list(nbrs)), atol=1e-5)


@pytest.mark.parametrize("overrides", [{"n_robots": 1}, {"n_robots": 2}, {"n_robots": 8},
                                       {"width": 30.0, "height": 24.0, "n_robots": 3}])
def test_runs_with_any_team_size_and_world(overrides):
    trained = HazardSearchConfig()
    pol = _policy(trained)
    assert isinstance(pol, Policy)
    env = HazardSearchParallelEnv(HazardSearchConfig(**overrides, max_cycles=4))
    obs, _ = env.reset(seed=10001)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # another world size warns (OBS_FIELDS)
        while env.agents:
            acts = pol.act({a: env.view(a) for a in obs}, obs)
            assert set(acts) == set(obs)
            for a in acts.values():
                assert a.shape == (2,) and a.dtype == np.float32
                assert np.linalg.norm(a) == pytest.approx(1.0, abs=1e-5)
            obs, *_ = env.step(acts)
    assert len(pol.features(env.view("robot_0"), obs["robot_0"])[0]) == self_size(trained)


def test_save_and_load_round_trip(tmp_path):
    cfg = HazardSearchConfig(**QUICK)
    pol = _policy(cfg, seed=3)
    pol.save(tmp_path, meta={"note": "test"})
    back = LearnedPolicy.load(tmp_path)
    assert back.config == cfg
    assert json.loads((tmp_path / "meta.json").read_text())["note"] == "test"
    rng = np.random.default_rng(2)
    selfs = [rng.normal(size=self_size(cfg)).astype(np.float32) for _ in range(3)]
    nbrs = [rng.normal(size=(k, NEIGHBOUR_DIM)).astype(np.float32) for k in (0, 1, 2)]
    np.testing.assert_array_equal(back.predict(selfs, nbrs), pol.predict(selfs, nbrs))
    for k, v in pol.net.state_dict().items():
        assert torch.equal(v, back.net.state_dict()[k]), k
    with pytest.raises(FileNotFoundError, match="weights.pt"):
        LearnedPolicy.load(tmp_path / "nothing")


def test_observation_size_mismatch_is_refused():
    pol = _policy(HazardSearchConfig())
    env = HazardSearchParallelEnv(HazardSearchConfig(sensor_radius=4.0, max_cycles=2))
    obs, _ = env.reset(seed=10002)
    with pytest.raises(ValueError, match="observation size"):
        pol.act({a: env.view(a) for a in obs}, obs)


def test_fast_ego_spread_equals_the_observation_raster_code():
    env = HazardSearchParallelEnv(HazardSearchConfig(max_cycles=3))
    obs, _ = env.reset(seed=10003)
    fx = FeatureExtractor()
    for _ in range(2):
        obs, *_ = env.step({a: np.array([0.7, 0.3], np.float32) for a in obs})
    for a in obs:
        v = env.view(a)
        lay = fx.layout(v.config)
        vals = np.random.default_rng(0).random(v.belief.n_target_cells)
        np.testing.assert_allclose(fx.ego_spread(lay, v.position, v.belief.target_bounds, vals),
                                   lay.ego_grid(v.position).spread(v.belief.target_bounds, vals),
                                   rtol=1e-12, atol=1e-15)
        # the ego_targets channel is the same spread of the occupancies
        np.testing.assert_allclose(
            fx.ego_spread(lay, v.position, v.belief.target_bounds, v.belief.target_occupancy()),
            obs[a][lay["ego_targets"].slice], rtol=1e-5, atol=1e-7)


def test_reflection_is_an_involution_of_the_features():
    cfg = HazardSearchConfig()
    perm, nbr_perm = reflection(cfg)
    assert sorted(perm) == list(range(self_size(cfg)))
    np.testing.assert_array_equal(perm[perm], np.arange(len(perm)))
    np.testing.assert_array_equal(nbr_perm[nbr_perm], np.arange(NEIGHBOUR_DIM))


@pytest.fixture(scope="module")
def tiny_data():
    cfg = HazardSearchConfig(**QUICK, max_cycles=6)
    parts = [rollout(cfg, s)[0] for s in (10000, 10001, 10002)]
    return cfg, concat(parts)


def test_dataset_holds_inputs_and_reference_labels(tiny_data, tmp_path):
    cfg, data = tiny_data
    assert data["x"].shape == (3 * 6 * cfg.n_robots, self_size(cfg))
    assert data["nbr"].shape[1:] == (cfg.n_robots - 1, NEIGHBOUR_DIM)
    norms = np.linalg.norm(data["y"], axis=1)
    assert np.all(norms <= 1 + 1e-5) and np.mean(norms > 0.99) > 0.5  # g / (|g| + eps)
    path = save_dataset(tmp_path / "d.npz", data, cfg)
    back = load_dataset(path)
    for k in data:
        np.testing.assert_array_equal(back[k], data[k])
    assert HazardSearchConfig.from_dict(json.loads((tmp_path / "config.json").read_text())) == cfg
    tr, va = split_by_seed(data, 0.34, 0)
    assert set(data["seed"][tr]).isdisjoint(set(data["seed"][va])) and len(va)


def test_training_is_deterministic_on_one_thread(tiny_data):
    cfg, data = tiny_data
    tr, va = split_by_seed(data, 0.34, 0)
    settings = dict(epochs=2, batch_size=16, hidden=(32, 32), nbr_hidden=(8, 8), head_hidden=16)
    a, curve_a = train(data, cfg, TrainSettings(**settings), tr, va)
    b, curve_b = train(data, cfg, TrainSettings(**settings), tr, va)
    for k, v in a.state_dict().items():
        assert torch.equal(v, b.state_dict()[k]), k
    assert [c["train_loss"] for c in curve_a] == [c["train_loss"] for c in curve_b]
    c, _ = train(data, cfg, TrainSettings(**settings, seed=1), tr, va)
    assert not torch.equal(a.head[2].weight, c.head[2].weight)


def test_finetune_starts_at_the_clone_and_saves_a_learned_dir(tmp_path):
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO

    from agents.learned.rl import FeatureObsEnv, init_from, policy_kwargs_for, split_flat, to_net
    from agents.vec_env import ParallelEnvVecEnv
    from baselines import finetune_learned

    cfg = HazardSearchConfig(**QUICK, max_cycles=8)
    init = _policy(cfg, seed=4)
    venv = ParallelEnvVecEnv([lambda: FeatureObsEnv(HazardSearchParallelEnv(cfg))])
    model = PPO("MlpPolicy", venv, n_steps=16, batch_size=16, device="cpu", seed=0,
                policy_kwargs=policy_kwargs_for(init.net, cfg.n_robots - 1))
    init_from(model, init.net)
    venv.seed(10004)
    flat = torch.from_numpy(venv.reset())
    x, nbr, mask = split_flat(flat, self_size(cfg), cfg.n_robots - 1)
    with torch.no_grad():
        mean = model.policy.get_distribution(flat).distribution.mean
        np.testing.assert_allclose(mean.numpy(), init.net(x, nbr, mask).numpy(), atol=1e-6)
    for k, v in to_net(model).state_dict().items():
        assert torch.equal(v, init.net.state_dict()[k]), k
    env = HazardSearchParallelEnv(cfg)
    obs, _ = env.reset(seed=10004)
    s, n = FeatureExtractor()(env.view("robot_0"), obs["robot_0"])
    np.testing.assert_array_equal(x[0].numpy(), s)
    assert int(mask[0].sum()) == len(n)
    init.save(tmp_path / "init")
    pol = finetune_learned.main(["--init", str(tmp_path / "init"), "--out", str(tmp_path / "ft"),
                                 "--total-timesteps", "32", "--n-steps", "16",
                                 "--batch-size", "16", "--epochs", "1"])
    back = make_policy(f"learned:{tmp_path / 'ft'}")
    assert isinstance(back, LearnedPolicy) and isinstance(pol, LearnedPolicy)
    assert (tmp_path / "ft" / "progress.csv").exists()
    # the same fine-tuning with its two env copies stepped in two worker processes
    par = finetune_learned.main(["--init", str(tmp_path / "init"), "--out", str(tmp_path / "p"),
                                 "--total-timesteps", "32", "--n-steps", "16", "--n-envs", "2",
                                 "--workers", "2", "--batch-size", "16", "--epochs", "1"])
    assert isinstance(par, LearnedPolicy) and (tmp_path / "p" / "progress.csv").exists()


def test_batch_inputs_pads_neighbours():
    x, nbr, mask = batch_inputs([np.zeros(3), np.ones(3)], [np.zeros((0, 4)), np.ones((2, 4))])
    assert nbr.shape == (2, 2, 4) and mask.tolist() == [[False, False], [True, True]]
    assert batch_arrays([np.zeros(3)], [np.zeros((0, 4))])[1].shape == (1, 0, 4)


def test_imitate_end_to_end_then_evaluate_and_make_policy(tmp_path):
    out = tmp_path / "model"
    pol = imitate.main(["--quick", "--out", str(out)])
    for name in ("config.json", "net.json", "weights.pt", "normalization.npz", "meta.json",
                 "curves.csv", "rounds.csv", "learning_curve.png", "data/round_0.npz",
                 "data/round_1.npz", "data/config.json", "rounds/round_0/weights.pt",
                 "rounds/round_1/weights.pt"):
        assert (out / name).stat().st_size > 0, name
    meta = json.loads((out / "meta.json").read_text())
    assert meta["reference_labels"] == sum(meta["labels_per_round"]) > 0
    assert len(meta["rounds"]) == 2 and all(s >= 10000 for s in meta["expert_seeds"])
    with open(out / "rounds.csv") as fh:
        rounds = list(csv.DictReader(fh))
    assert [int(r["round"]) for r in rounds] == [0, 1]
    d1 = load_dataset(out / "data" / "round_1.npz")
    assert set(d1["round"].tolist()) == {1}
    loaded = make_policy(f"learned:{out}")
    assert isinstance(loaded, LearnedPolicy)
    check_policy_spec(f"learned:{out}")
    with pytest.raises(ValueError, match="no learned model directory"):
        check_policy_spec(f"learned:{tmp_path / 'missing'}")
    np.testing.assert_array_equal(loaded.net.head[2].weight.detach().numpy(),
                                  pol.net.head[2].weight.detach().numpy())
    rows = evaluate.main(["--quick", "--policies", f"learned:{out},random", "--out",
                          str(tmp_path / "eval"), "--workers", "1"])
    learned = [r for r in rows if r["policy"].startswith("learned:")]
    assert len(learned) == 2
    from ospa_reference import replay

    quick = HazardSearchConfig(**QUICK, max_cycles=15)
    for r in learned:  # each final OSPA recomputed on a replay of its episode
        ref = replay(quick, make_policy(f"learned:{out}"), int(r["seed"]))
        assert r["final_ospa"] == pytest.approx(ref["robots"], abs=1e-9), r
        assert r["team_final_ospa"] == pytest.approx(ref["team"], abs=1e-9), r
    assert all(r["act_seconds"] >= 0 for r in learned)


@pytest.mark.parametrize("model", ["learned_default", "rl_paper", "learned_large"])
def test_shipped_model_loads_and_acts(model):
    from pathlib import Path

    root = Path(__file__).resolve().parents[1] / "models" / model
    if not (root / "weights.pt").exists():
        pytest.skip("no shipped model")
    pol = make_policy(f"learned:{root}")
    env = HazardSearchParallelEnv(HazardSearchConfig(max_cycles=200))
    obs, _ = env.reset(seed=10005)
    acts = pol.act({a: env.view(a) for a in obs}, obs)
    assert all(np.linalg.norm(a) == pytest.approx(1.0, abs=1e-5) for a in acts.values())
    assert sum(p.stat().st_size for p in root.iterdir()) < 5 * 2 ** 20


def test_the_clone_term_keeps_ppo_near_the_clone():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO

    from agents.learned.rl import FeatureObsEnv, add_clone_term, init_from, policy_kwargs_for
    from agents.vec_env import ParallelEnvVecEnv

    torch.set_num_threads(1)
    cfg = HazardSearchConfig(**QUICK, max_cycles=8)
    init = _policy(cfg, seed=4)

    def tuned(coef):
        venv = ParallelEnvVecEnv([lambda: FeatureObsEnv(HazardSearchParallelEnv(cfg))])
        model = PPO("MlpPolicy", venv, n_steps=16, batch_size=16, n_epochs=4,
                    learning_rate=3e-3, device="cpu", seed=0,
                    policy_kwargs=policy_kwargs_for(init.net, cfg.n_robots - 1))
        init_from(model, init.net)
        opt = add_clone_term(model, init.net, coef)
        venv.seed(10004)
        obs = torch.from_numpy(venv.reset())
        assert float(opt.term(obs)) == 0.0  # PPO starts at the clone
        model.learn(total_timesteps=64)
        opt.coef = 1.0  # measure the squared distance itself
        return float(opt.term(obs)), model

    plain, _ = tuned(0.0)
    held, _ = tuned(50.0)
    assert held < plain  # the term pulls the policy's means back to the clone's
    with pytest.raises(ValueError, match="coef"):
        add_clone_term(None, init.net, -1.0)


def test_the_large_model_records_its_stages():
    """``models/learned_large``: DAgger in ``large`` from the paper world's clone, every
    stage's command, seeds and label counts kept beside it (data, read without unpickling)."""
    import json
    from pathlib import Path

    root = Path(__file__).resolve().parents[1] / "models" / "learned_large"
    if not (root / "weights.pt").exists():
        pytest.skip("no shipped model")
    meta = json.loads((root / "meta.json").read_text())
    stages = json.loads((root / "stages.json").read_text())["stages"]
    assert meta["init"] == "models/learned_default" and meta["sim"] == "vector"
    assert meta["args"]["scenario"] == "large"
    assert meta["labels_per_round"] == [230400, 76800]
    assert [sum(stages[k]["labels_per_round"]) for k in "bcd"] == [76800] * 3
    assert all("--scenario large" in stages[k]["command"] for k in "bcde")
    seeds = [s for k in "bcd" for s in stages[k]["expert_seeds"]]
    assert min(seeds) >= 10000 * 1000 and not any(9000 <= s // 1000 <= 9999 for s in seeds)
    pol = make_policy(f"learned:{root}")
    env = HazardSearchParallelEnv(HazardSearchConfig.from_scenario("large", max_cycles=5))
    obs, _ = env.reset(seed=10007)
    acts = pol.act({a: env.view(a) for a in obs}, obs)
    assert len(acts) == 32
    assert all(np.linalg.norm(a) == pytest.approx(1.0, abs=1e-5) for a in acts.values())
