"""Model directories are data: the shipped models act as before their conversion, nothing is
unpickled, and every corrupted file is refused with a ``ValueError`` naming it."""

from __future__ import annotations

import json
import os
import pickle
import re
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")

from agents import model_files as mf  # noqa: E402
from agents.learned import LearnedPolicy  # noqa: E402
from agents.ppo import PPOPolicy  # noqa: E402
from hazard_search_env.env.parallel import HazardSearchParallelEnv  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
MODELS = {"ppo": ROOT / "models" / "ppo_default", "learned": ROOT / "models" / "learned_default"}
#: Actions of the shipped models, recorded with the loaders before the conversion to data files
#: (PPO: ``PPO.load`` of model.zip and the unpickled vecnormalize.pkl).
REFERENCE = ROOT / "tests" / "data" / "shipped_model_actions.npz"
SEEDS, STEPS = (0, 7), 12


def shipped_actions(kind: str, load) -> np.ndarray:
    """``(seeds, STEPS, robots, 2)`` actions of the model driving its own episodes."""
    torch.set_num_threads(1)
    pol = load(MODELS[kind])
    out = []
    for seed in SEEDS:
        env = HazardSearchParallelEnv(pol.config)
        obs, _ = env.reset(seed=seed)
        pol.reset(seed)
        rows = []
        for _ in range(STEPS):
            acts = pol.act({a: env.view(a) for a in obs}, obs)
            rows.append(np.stack([acts[a] for a in env.possible_agents]))
            obs, *_ = env.step(acts)
        out.append(np.stack(rows))
    return np.stack(out).astype(np.float32)


# ---- small model directories to corrupt -----------------------------------------------------
SMALL = dict(n_robots=2, width=10.0, height=10.0, root_cells=(2, 2), max_leaves=16,
             max_targets=2, max_hazards=1, hazard_cells=(4, 4), hazard_base_clearance=2.0,
             max_cycles=6)


def _config():
    from hazard_search_env.core.config import HazardSearchConfig

    return HazardSearchConfig(**SMALL)


@pytest.fixture(scope="module")
def learned_dir(tmp_path_factory):
    from agents.learned.features import NEIGHBOUR_DIM, self_size
    from agents.learned.net import DeepSetPolicyNet

    cfg = _config()
    torch.manual_seed(0)
    net = DeepSetPolicyNet(self_size(cfg), NEIGHBOUR_DIM, (8,), (4,), 4)
    net.set_normalization(np.zeros(self_size(cfg)), np.ones(self_size(cfg)))
    return LearnedPolicy(net, config=cfg).save(tmp_path_factory.mktemp("learned"))


def _ppo_model(cfg, cnn: bool):
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from agents.ppo import RasterFeaturesExtractor, layout_spec
    from agents.vec_env import ParallelEnvVecEnv

    venv = VecNormalize(ParallelEnvVecEnv([lambda: HazardSearchParallelEnv(cfg)]))
    kw = {"net_arch": [8]}
    if cnn:
        kw.update(features_extractor_class=RasterFeaturesExtractor,
                  features_extractor_kwargs={"layout": layout_spec(cfg), "features_dim": 8,
                                             "ego_channels": 2, "global_channels": 2})
    model = PPO("MlpPolicy", venv, policy_kwargs=kw, n_steps=8, batch_size=8, n_epochs=1,
                seed=0, device="cpu")
    model.learn(16)
    return model, venv


@pytest.fixture(scope="module")
def ppo_dir(tmp_path_factory):
    from agents.ppo import save_policy_dir

    cfg = _config()
    model, venv = _ppo_model(cfg, cnn=True)
    out = save_policy_dir(tmp_path_factory.mktemp("ppo"), model, venv, cfg)
    return out


def _copy(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst


def _observations(seed=0):
    env = HazardSearchParallelEnv(_config())
    obs, _ = env.reset(seed=seed)
    return env, obs


def _acts(pol, seed=0):
    env, obs = _observations(seed)
    return pol.act({a: env.view(a) for a in obs}, obs)


# ---- the shipped models ----------------------------------------------------------------------
def test_shipped_models_act_as_before_the_conversion():
    ref = np.load(REFERENCE)
    np.testing.assert_array_equal(shipped_actions("ppo", PPOPolicy.load), ref["ppo"])
    np.testing.assert_array_equal(shipped_actions("learned", LearnedPolicy.load), ref["learned"])


def test_shipped_model_directories_hold_no_pickle():
    for kind, path in MODELS.items():
        names = {p.name for p in path.iterdir()}
        assert not names & {"model.zip", "vecnormalize.pkl"}, kind
        for p in path.iterdir():
            if p.suffix == ".npz":
                with np.load(p, allow_pickle=False) as z:
                    for k in z.files:
                        assert z[k].dtype != object
            if p.suffix == ".pt":
                torch.load(p, weights_only=True)


def test_saved_ppo_round_trip_and_the_old_format_needs_trust(ppo_dir, tmp_path):
    pol = PPOPolicy.load(ppo_dir)
    old = PPOPolicy.load(ppo_dir, trust_pickle=True)  # data files win when both are present
    assert type(old.model).__name__ == "ActorCriticPolicy"
    legacy = _copy(ppo_dir, tmp_path / "legacy")
    for name in ("policy.json", "policy.pt", "normalization.npz"):
        (legacy / name).unlink()
    with pytest.raises(ValueError, match=r"model\.zip.*unpickled.*trust_pickle=True"):
        PPOPolicy.load(legacy)
    trusted = PPOPolicy.load(legacy, trust_pickle=True)
    assert type(trusted.model).__name__ == "PPO"
    a, b = _acts(pol), _acts(trusted)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    converted = trusted.save(tmp_path / "converted")
    c = _acts(PPOPolicy.load(converted))
    for k in a:
        np.testing.assert_array_equal(a[k], c[k])


def test_mlp_ppo_saves_as_data(tmp_path):
    from agents.ppo import save_policy_dir

    cfg = _config()
    model, venv = _ppo_model(cfg, cnn=False)
    out = save_policy_dir(tmp_path / "mlp", model, venv, cfg)
    pol = PPOPolicy.load(out)
    assert json.loads((out / "policy.json").read_text())["features"] == "flatten"
    env, obs = _observations()
    expect, _ = model.predict(pol.normalize(np.stack([obs[a] for a in sorted(obs)])),
                              deterministic=True)
    got = pol.act({a: env.view(a) for a in obs}, obs)
    np.testing.assert_array_equal(np.stack([got[a] for a in sorted(obs)]),
                                  np.clip(expect, -1, 1))


# ---- corrupted files: named ValueErrors -------------------------------------------------------
def _edit_json(path: Path, fn) -> None:
    data = json.loads(path.read_text())
    fn(data)
    path.write_text(json.dumps(data))


def _npz(path: Path, **arrays) -> None:
    with np.load(path) as z:
        data = {k: z[k] for k in z.files}
    data.update(arrays)
    data = {k: v for k, v in data.items() if v is not None}
    path.unlink()
    np.savez(path, **data)


def _drop(path: Path, key: str) -> None:
    with np.load(path) as z:
        data = {k: z[k] for k in z.files if k != key}
    path.unlink()
    np.savez(path, **data)


LEARNED_CASES = {
    "truncated weights": ("weights.pt", lambda p: p.write_bytes(p.read_bytes()[:100]),
                          "not a readable torch state_dict"),
    "empty weights": ("weights.pt", lambda p: p.write_bytes(b""), "not a readable"),
    "bad json": ("net.json", lambda p: p.write_text("{'self_dim': 3"), "not valid JSON"),
    "json list": ("net.json", lambda p: p.write_text("[1, 2]"), "expected a JSON object"),
    "NaN in json": ("net.json", lambda p: p.write_text(p.read_text().replace(
        '"clip": 10.0', '"clip": NaN')), "not a JSON number"),
    "missing hidden": ("net.json", lambda p: _edit_json(p, lambda d: d.pop("hidden")),
                       "missing field(s) ['hidden']"),
    "unknown key": ("net.json", lambda p: _edit_json(p, lambda d: d.update(extra=1)),
                    "unknown field(s) ['extra']"),
    "huge float widths": ("net.json", lambda p: _edit_json(p, lambda d: d.update(
        hidden=[1e6, 1e6])), "field 'hidden' must be a list of 1 to 16 integers"),
    "huge int widths": ("net.json", lambda p: _edit_json(p, lambda d: d.update(
        hidden=[60000, 60000, 60000])), "parameters, expected at most"),
    "bool width": ("net.json", lambda p: _edit_json(p, lambda d: d.update(head_hidden=True)),
                   "field 'head_hidden' must be an integer"),
    "zero clip": ("net.json", lambda p: _edit_json(p, lambda d: d.update(clip=0)),
                  "field 'clip' must be a finite number in (0.0"),
    "wrong self_dim": ("net.json", lambda p: _edit_json(p, lambda d: d.update(self_dim=7)),
                       "field 'self_dim' must be"),
    "wrong nbr_dim": ("net.json", lambda p: _edit_json(p, lambda d: d.update(nbr_dim=5)),
                      "field 'nbr_dim' must be 4"),
    "wider net than weights": ("net.json", lambda p: _edit_json(p, lambda d: d.update(
        hidden=[9])), "must have shape"),
    "NaN mean": ("normalization.npz", lambda p: _npz(p, mean=np.full(
        json.loads((p.parent / "net.json").read_text())["self_dim"], np.nan)),
        "field 'mean' must be finite"),
    "std zero": ("normalization.npz", lambda p: _npz(p, std=np.zeros(
        json.loads((p.parent / "net.json").read_text())["self_dim"])), "field 'std' must be > 0"),
    "std wrong shape": ("normalization.npz", lambda p: _npz(p, std=np.ones(3)),
                        "field 'std' must have shape"),
    "std missing": ("normalization.npz", lambda p: _drop(p, "std"), "missing field(s) ['std']"),
    "npz garbage": ("normalization.npz", lambda p: p.write_bytes(b"PK\x03\x04garbage"),
                    "not a readable .npz"),
    "object array npz": ("normalization.npz", lambda p: _npz(p, mean=np.array(
        [{"a": 1}], dtype=object)), "not a readable .npz"),
    "config bad field": ("config.json", lambda p: _edit_json(p, lambda d: d.update(width=-1)),
                         "config.json: not a valid env config"),
    "config unknown field": ("config.json", lambda p: _edit_json(p, lambda d: d.update(
        warp=9)), "not a valid env config"),
    "weights wrong shape": ("weights.pt", lambda p: torch.save(
        {k: (v[:1] if v.dim() else v) for k, v in torch.load(p, weights_only=True).items()}, p),
        "must have shape"),
    "weights missing key": ("weights.pt", lambda p: torch.save(
        {k: v for k, v in list(torch.load(p, weights_only=True).items())[1:]}, p),
        "missing field(s)"),
    "weights NaN": ("weights.pt", lambda p: torch.save(
        {k: v * np.nan for k, v in torch.load(p, weights_only=True).items()}, p),
        "must be finite"),
    "weights std zero": ("weights.pt", lambda p: torch.save(
        {k: (v * 0 if k == "std" else v) for k, v in torch.load(p, weights_only=True).items()},
        p), "field 'std' must be > 0"),
    "weights float64": ("weights.pt", lambda p: torch.save(
        {k: v.double() for k, v in torch.load(p, weights_only=True).items()}, p),
        "must be a float32 tensor"),
    "weights not a dict": ("weights.pt", lambda p: torch.save([torch.zeros(2)], p),
                           "expected a state_dict"),
}


@pytest.mark.parametrize("case", sorted(LEARNED_CASES))
def test_corrupted_learned_directory_is_refused_by_name(case, learned_dir, tmp_path):
    name, corrupt, match = LEARNED_CASES[case]
    d = _copy(learned_dir, tmp_path / "m")
    corrupt(d / name)
    with pytest.raises(ValueError, match=re.escape(match)) as err:
        LearnedPolicy.load(d)
    assert name in str(err.value)


PPO_CASES = {
    "truncated weights": ("policy.pt", lambda p: p.write_bytes(p.read_bytes()[:-200]),
                          "not a readable torch state_dict"),
    "bad json": ("policy.json", lambda p: p.write_text("{"), "not valid JSON"),
    "missing net_arch": ("policy.json", lambda p: _edit_json(p, lambda d: d.pop("net_arch")),
                         "missing field(s) ['net_arch']"),
    "huge net_arch": ("policy.json", lambda p: _edit_json(p, lambda d: d.update(
        net_arch={"pi": [60000, 60000], "vf": [8]})), "parameters, expected at most"),
    "float width": ("policy.json", lambda p: _edit_json(p, lambda d: d.update(
        net_arch={"pi": [1e6], "vf": [8]})), "field 'pi' must be a list"),
    "unknown activation": ("policy.json", lambda p: _edit_json(p, lambda d: d.update(
        activation="os.system")), "field 'activation' must be one of"),
    "obs_dim off the layout": ("policy.json", lambda p: _edit_json(p, lambda d: d.update(
        obs_dim=d["obs_dim"] + 1)), "field 'obs_dim' must be"),
    "config differs from the weights": ("config.json", lambda p: _edit_json(p, lambda d: d.update(
        sensor_radius=4.0)), "field 'obs_dim' must be"),
    "NaN mean": ("normalization.npz", lambda p: _npz(p, mean=np.full(
        json.loads((p.parent / "policy.json").read_text())["obs_dim"], np.nan)),
        "field 'mean' must be finite"),
    "negative var": ("normalization.npz", lambda p: _npz(p, var=-np.ones(
        json.loads((p.parent / "policy.json").read_text())["obs_dim"])),
        "field 'var' must be >= 0"),
    "epsilon zero": ("normalization.npz", lambda p: _npz(p, epsilon=np.float64(0.0)),
                     "field 'epsilon' must be > 0"),
    "clip missing": ("normalization.npz", lambda p: _drop(p, "clip_obs"),
                     "missing field(s) ['clip_obs']"),
    "missing config": ("config.json", lambda p: p.unlink(), "config.json: missing"),
    "weights wrong shape": ("policy.pt", lambda p: torch.save(
        {k: (v[:1] if v.dim() else v) for k, v in torch.load(p, weights_only=True).items()}, p),
        "must have shape"),
}


@pytest.mark.parametrize("case", sorted(PPO_CASES))
def test_corrupted_ppo_directory_is_refused_by_name(case, ppo_dir, tmp_path):
    name, corrupt, match = PPO_CASES[case]
    d = _copy(ppo_dir, tmp_path / "m")
    corrupt(d / name)
    with pytest.raises(ValueError, match=re.escape(match)) as err:
        PPOPolicy.load(d)
    assert name in str(err.value)


class _RunsCode:
    """A pickle that would run ``touch MARKER`` when unpickled."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


@pytest.mark.parametrize("kind", ["learned", "ppo", "ppo-legacy"])
def test_a_crafted_pickle_is_never_run(kind, learned_dir, ppo_dir, tmp_path):
    marker = tmp_path / "ran"
    if kind == "learned":
        d = _copy(learned_dir, tmp_path / "m")
        torch.save({"w": _RunsCode(marker)}, d / "weights.pt")
        with pytest.raises(ValueError, match="weights.pt: not a readable torch state_dict"):
            LearnedPolicy.load(d)
    elif kind == "ppo":
        d = _copy(ppo_dir, tmp_path / "m")
        torch.save(_RunsCode(marker), d / "policy.pt")
        with pytest.raises(ValueError, match="policy.pt: not a readable torch state_dict"):
            PPOPolicy.load(d)
    else:  # the old format: a vecnormalize.pkl that runs code, without trust_pickle
        d = _copy(ppo_dir, tmp_path / "m")
        for name in ("policy.json", "policy.pt", "normalization.npz"):
            (d / name).unlink()
        (d / "vecnormalize.pkl").write_bytes(pickle.dumps(_RunsCode(marker)))
        with pytest.raises(ValueError, match="trust_pickle=True"):
            PPOPolicy.load(d)
    assert not marker.exists()
    # the crafted pickle does run when unpickled: the test would see it
    pickle.loads(pickle.dumps(_RunsCode(marker)))
    assert marker.exists()


def test_learned_config_differs_in_a_field_it_is_built_on():
    from agents.learned.features import NEIGHBOUR_DIM, self_size
    from agents.learned.net import DeepSetPolicyNet

    cfg = _config()
    pol = LearnedPolicy(DeepSetPolicyNet(self_size(cfg), NEIGHBOUR_DIM, (8,), (4,), 4),
                        config=cfg.replace(comm_radius=5.0))
    with pytest.raises(ValueError, match=r"comm_radius=12\.0 \(trained: 5\.0\)"):
        _acts(pol)
    wide = LearnedPolicy(pol.net, config=cfg.replace(width=30.0))  # scaled by: not refused
    assert set(_acts(wide)) == {"robot_0", "robot_1"}


def test_readers_refuse_oversized_files_before_reading(tmp_path):
    big = tmp_path / "net.json"
    big.write_text(" " * (mf.MAX_JSON_BYTES + 1) + "{}")
    with pytest.raises(ValueError, match="bytes, expected at most"):
        mf.read_json(big)
    w = tmp_path / "weights.pt"
    w.write_bytes(b"\0" * (2 ** 20 + 100))
    with pytest.raises(ValueError, match="weights.pt: .* bytes, expected at most"):
        mf.read_state_dict(w, {"a": (4,)})
    with pytest.raises(ValueError, match="describes a network of 4294967296 parameters"):
        mf.check_budget(2 ** 32, tmp_path / "net.json")


# ---- a fuzz over the model directories' files ------------------------------------------------
FUZZ_COUNTS: dict[str, int] = {}


def _mutations():
    from hypothesis import strategies as st

    return st.one_of(
        st.tuples(st.just("truncate"), st.floats(0.0, 1.0)),
        st.tuples(st.just("flip"), st.lists(st.tuples(st.floats(0.0, 1.0),
                                                      st.integers(1, 255)), min_size=1,
                                            max_size=8)),
        st.tuples(st.just("json"), st.recursive(
            st.none() | st.booleans() | st.integers(-2 ** 70, 2 ** 70) | st.floats()
            | st.text(max_size=8), lambda c: st.lists(c, max_size=4)
            | st.dictionaries(st.text(max_size=8), c, max_size=4), max_leaves=8)),
        st.tuples(st.just("field"), st.sampled_from(["self_dim", "nbr_dim", "hidden",
                                                     "nbr_hidden", "head_hidden", "clip",
                                                     "obs_dim", "net_arch", "features",
                                                     "features_dim", "ego_channels",
                                                     "activation", "log_std_init", "width"]),
                  st.one_of(st.integers(-10, 10 ** 7), st.floats(), st.text(max_size=6),
                            st.lists(st.integers(-5, 10 ** 6), max_size=4), st.none())),
    )


def _mutate(path: Path, mutation) -> None:
    kind = mutation[0]
    data = path.read_bytes()
    if kind == "truncate":
        path.write_bytes(data[:int(mutation[1] * len(data))])
    elif kind == "flip":
        b = bytearray(data)
        for pos, x in mutation[1]:
            if b:
                b[min(int(pos * len(b)), len(b) - 1)] ^= x
        path.write_bytes(bytes(b))
    elif kind == "json":
        path.write_text(json.dumps(mutation[1], allow_nan=True))
    elif path.suffix == ".json":
        d = json.loads(data)
        d[mutation[1]] = mutation[2]
        path.write_text(json.dumps(d, allow_nan=True))


def _fuzz(kind: str, base: Path, load, files, tmp_path, examples: int) -> None:
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st

    counter = iter(range(10 ** 9))

    @settings(max_examples=examples, deadline=None, database=None,
              derandomize=not os.environ.get("FUZZ_RANDOM"),  # FUZZ_RANDOM=1: explore anew
              suppress_health_check=list(HealthCheck))
    @given(name=st.sampled_from(files), mutation=_mutations())
    def run(name, mutation):
        d = tmp_path / f"f{next(counter)}"
        shutil.copytree(base, d)
        _mutate(d / name, mutation)
        FUZZ_COUNTS[kind] = FUZZ_COUNTS.get(kind, 0) + 1
        try:
            pol = load(d)
        except ValueError as err:
            assert str(d) in str(err), err  # the message names the file
            return
        try:  # a mutation that still loads gives finite actions in the box, or is refused
            acts = _acts(pol)  # at act time (a config.json that is valid but another env's)
        except ValueError as err:
            assert str(d) in str(err) and "differs from the training config" in str(err), err
            return
        for a in acts.values():
            assert a.shape == (2,) and np.all(np.isfinite(a)) and np.all(np.abs(a) <= 1.0 + 1e-6)
        shutil.rmtree(d)

    run()


def test_fuzz_learned_directory_files(learned_dir, tmp_path):
    _fuzz("learned", learned_dir, LearnedPolicy.load,
          ["net.json", "weights.pt", "normalization.npz", "config.json"], tmp_path,
          examples=int(os.environ.get("FUZZ_EXAMPLES", "150")))
    print("fuzzed learned directories:", FUZZ_COUNTS["learned"])


def test_fuzz_ppo_directory_files(ppo_dir, tmp_path):
    _fuzz("ppo", ppo_dir, PPOPolicy.load,
          ["policy.json", "policy.pt", "normalization.npz", "config.json"], tmp_path,
          examples=int(os.environ.get("FUZZ_EXAMPLES", "150")))
    print("fuzzed ppo directories:", FUZZ_COUNTS["ppo"])


if __name__ == "__main__" and sys.argv[1:] == ["record"]:  # run once, before the conversion
    np.savez(REFERENCE, ppo=shipped_actions("ppo", PPOPolicy.load),
             learned=shipped_actions("learned", LearnedPolicy.load))
    print("wrote", REFERENCE)
