"""A decentralized, permutation-invariant learned policy (trained by imitation of the reference).

Each robot acts from its own view and observation only: the features of
:mod:`agents.learned.features` (the env's observation, an egocentric entropy raster and a few
local vector features of its own belief) and one row per robot it knows of (within ``R_c``),
pooled by the deep set of :mod:`agents.learned.net`.  Nothing depends on the team size or the
world size, so one model runs with 1 to 64 robots and in every scenario.  The action is the unit
vector along the network's output (the reference's actions are unit vectors ``g / |g|``).

A model lives in a directory (:meth:`LearnedPolicy.save`, :meth:`LearnedPolicy.load`) of data
files only: loading unpickles nothing and checks every file (:mod:`agents.model_files`), so a
bad one raises a ``ValueError`` naming the file, the field and what was expected:

=======================  ========================================================================
file                     content
=======================  ========================================================================
``config.json``          the env config it was trained on (a ``HazardSearchConfig``)
``net.json``             the network's sizes (``self_dim``, ``nbr_dim``, widths, clip)
``weights.pt``           the network's ``state_dict`` (torch, read with ``weights_only=True``)
``normalization.npz``    ``mean`` and ``std`` (> 0) of the self features, applied frozen
``meta.json``            the training report (commands, seeds, labels, wall time, curves), optional
=======================  ========================================================================
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import torch

from hazard_search_env.core.config import HazardSearchConfig

from .. import model_files as mf
from ..base import check_trained_config, views_for
from .features import NEIGHBOUR_DIM, FeatureExtractor, self_size
from .net import DeepSetPolicyNet, NumpyForward

__all__ = ["LearnedPolicy", "batch_arrays", "batch_inputs", "unit_actions", "read_net_spec",
           "LEARNED_FIELDS", "CONFIG_FILE", "NET_FILE", "WEIGHTS_FILE", "NORM_FILE", "META_FILE"]

#: The config fields the learned policy's inputs are built on in absolute units: an env that
#: differs from the training config in one of them is refused.  The world's size, the team
#: size, the horizon and the target and hazard caps are not among them: the inputs are scaled
#: by them, and the model is meant to run in every world (docs/learned.md).
LEARNED_FIELDS = ("sensor_radius", "sensor_p_fn", "sensor_sigma", "hazard_p_s", "hazard_sigma",
                  "hazard_radius", "comm_radius", "step_size")

CONFIG_FILE = "config.json"
NET_FILE = "net.json"
WEIGHTS_FILE = "weights.pt"
NORM_FILE = "normalization.npz"
META_FILE = "meta.json"


def batch_arrays(selfs: list[np.ndarray], nbrs: list[np.ndarray]
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Stack self vectors and pad the neighbour rows: ``x (B, D)``, ``nbr (B, K, F)``,
    ``mask (B, K)`` with ``K`` the largest neighbour count (numpy)."""
    k = max((len(n) for n in nbrs), default=0)
    nbr = np.zeros((len(nbrs), k, NEIGHBOUR_DIM), dtype=np.float32)
    mask = np.zeros((len(nbrs), k), dtype=bool)
    for i, n in enumerate(nbrs):
        nbr[i, :len(n)] = n
        mask[i, :len(n)] = True
    return np.stack(selfs).astype(np.float32), nbr, mask


def batch_inputs(selfs: list[np.ndarray], nbrs: list[np.ndarray]
                 ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """:func:`batch_arrays` as torch tensors."""
    return tuple(torch.from_numpy(a) for a in batch_arrays(selfs, nbrs))


def unit_actions(out: np.ndarray) -> np.ndarray:
    """Rows of ``out`` scaled to unit length (zero rows stay zero), ``float32``."""
    n = np.linalg.norm(out, axis=1, keepdims=True)
    return (out / np.maximum(n, 1e-6)).astype(np.float32)


class LearnedPolicy:
    """The network of :mod:`agents.learned.net` as a policy of :mod:`agents.base`.

    Parameters
    ----------
    net : the trained network (its normalization set).
    config : the env config it was trained on (for the check of :func:`check_trained_config`).
    name : the policy's name in results.
    inputs : ``"env"`` (default): the inputs come from the robot's env belief, as given;
        ``"factored"``: in an env of another belief, from the policy's own factored belief of
        each robot's readings (:mod:`agents.learned.shadow`), the distribution a model trained
        on the batched simulator saw (measured in docs/learned.md: in the paper world's exact
        env it moved the PPO model's final OSPA by -0.15 +- 0.74 m, not resolved, and made
        its decisions about 7x slower).
    """

    INPUTS = ("env", "factored")

    def __init__(self, net: DeepSetPolicyNet, config: HazardSearchConfig | None = None,
                 name: str = "learned", inputs: str = "env") -> None:
        if inputs not in self.INPUTS:
            raise ValueError(f"inputs must be one of {self.INPUTS}, got {inputs!r}")
        self.net = net.eval()
        self.fast = NumpyForward(self.net)
        self.config = config
        self.name = name
        self.inputs_from = inputs
        self.features = FeatureExtractor()
        self._checked: set[HazardSearchConfig] = set()
        self._shadows: dict[HazardSearchConfig, object] = {}

    # ---- the policy interface
    def reset(self, seed: int | None = None) -> None:
        """Deterministic; the only state is the shadow beliefs of an episode (forgotten)."""
        for sh in self._shadows.values():
            sh.reset()

    def shadow_for(self, env_config: HazardSearchConfig):
        """The :class:`~agents.learned.shadow.ShadowBeliefs` used in an env of
        ``env_config``, or ``None`` where the inputs come from the env's belief."""
        if self.inputs_from != "factored" or env_config.belief == "factored":
            return None
        sh = self._shadows.get(env_config)
        if sh is None:
            from .shadow import ShadowBeliefs

            sh = self._shadows[env_config] = ShadowBeliefs(env_config)
        return sh

    def inputs(self, views: Mapping, observations: dict[str, np.ndarray], agents: list[str]
               ) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """The self vectors and neighbour rows of ``agents`` (from the shadow beliefs where
        :meth:`shadow_for` gives some)."""
        selfs, nbrs = [], []
        for a in agents:
            view, obs = views[a], observations[a]
            shadow = self.shadow_for(view.config)
            if shadow is not None:
                view, obs = shadow.inputs(view, obs)
            s, n = self.features(view, obs)
            selfs.append(s)
            nbrs.append(n)
        return selfs, nbrs

    def predict(self, selfs: list[np.ndarray], nbrs: list[np.ndarray]) -> np.ndarray:
        """The network's raw outputs ``(B, 2)`` for prepared inputs (the numpy forward pass
        of :class:`~agents.learned.net.NumpyForward`; :meth:`predict_torch` is the same in
        torch)."""
        return self.fast(*batch_arrays(selfs, nbrs))

    def predict_torch(self, selfs: list[np.ndarray], nbrs: list[np.ndarray]) -> np.ndarray:
        """:meth:`predict` through the torch module."""
        x, nbr, mask = batch_inputs(selfs, nbrs)
        with torch.inference_mode():
            return self.net(x, nbr, mask).numpy()

    def act(self, views, observations: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Unit actions for every agent in ``observations`` from its own view."""
        agents = list(observations)
        if not agents:
            return {}
        views = views_for(views, observations)
        selfs, nbrs = self.inputs(views, observations, agents)
        check_trained_config(self.name, views, selfs[0].shape[0], self.net.self_dim,
                             self.config, self._checked, fields=LEARNED_FIELDS)
        acts = unit_actions(self.predict(selfs, nbrs))
        return {a: acts[i] for i, a in enumerate(agents)}

    # ---- saving and loading
    def save(self, path: str | Path, meta: dict | None = None) -> Path:
        """Write the model directory (see the module docstring)."""
        path = Path(path)
        path.mkdir(parents=True, exist_ok=True)
        net = self.net
        spec = {"self_dim": net.self_dim, "nbr_dim": net.nbr_dim,
                "hidden": [m.out_features for m in net.f if isinstance(m, torch.nn.Linear)],
                "nbr_hidden": [m.out_features for m in net.g if isinstance(m, torch.nn.Linear)],
                "head_hidden": net.head[0].out_features, "clip": net.clip}
        (path / NET_FILE).write_text(json.dumps(spec, indent=2) + "\n")
        torch.save(net.state_dict(), path / WEIGHTS_FILE)
        np.savez(path / NORM_FILE, mean=net.mean.numpy(), std=net.std.numpy())
        if self.config is not None:
            (path / CONFIG_FILE).write_text(json.dumps(self.config.to_dict(), indent=2) + "\n")
        if meta is not None:
            (path / META_FILE).write_text(json.dumps(meta, indent=2, default=str) + "\n")
        return path

    @classmethod
    def load(cls, path: str | Path, threads: int | None = 1, inputs: str = "env"
             ) -> LearnedPolicy:
        """Load a model directory written by :meth:`save`, checking every file (see the module
        docstring; a bad one raises a ``ValueError`` naming it); ``threads`` sets
        ``torch.set_num_threads`` (default 1; ``None`` leaves it alone); ``inputs`` as for the
        class."""
        path = Path(path)
        if not (path / WEIGHTS_FILE).exists() or not (path / NET_FILE).exists():
            raise FileNotFoundError(f"no {WEIGHTS_FILE}/{NET_FILE} in {path}; train one with "
                                    "`python -m baselines.imitate --out DIR`")
        config = mf.read_config(path / CONFIG_FILE) if (path / CONFIG_FILE).exists() else None
        spec = read_net_spec(path / NET_FILE, config)
        args = (spec["self_dim"], spec["nbr_dim"], tuple(spec["hidden"]),
                tuple(spec["nbr_hidden"]), spec["head_hidden"], spec["clip"])
        shapes = mf.count_parameters(lambda: DeepSetPolicyNet(*args), path / NET_FILE)
        state = mf.read_state_dict(path / WEIGHTS_FILE, shapes, path / NET_FILE)
        if not bool((state["std"] > 0).all()):
            raise ValueError(f"{path / WEIGHTS_FILE}: field 'std' must be > 0 everywhere")
        norm = None
        if (path / NORM_FILE).exists():
            d = spec["self_dim"]
            norm = mf.read_arrays(path / NORM_FILE, {"mean": (d,), "std": (d,)},
                                  positive=("std",))
        if threads is not None:
            torch.set_num_threads(int(threads))
        net = DeepSetPolicyNet(*args)
        net.load_state_dict(state)
        if norm is not None:
            net.set_normalization(norm["mean"], norm["std"])
        name = f"learned:{path}" + ("" if inputs == "env" else f"?inputs={inputs}")
        return cls(net, config=config, name=name, inputs=inputs)


def read_net_spec(path: Path, config: HazardSearchConfig | None = None) -> dict:
    """``net.json``, checked: its fields, their types and ranges, and (with the training
    ``config``) ``self_dim`` against the feature layout and ``nbr_dim`` against the neighbour
    rows."""
    spec = mf.read_json(path)
    mf.check_keys(spec, path, {"self_dim", "nbr_dim", "hidden", "nbr_hidden", "head_hidden",
                               "clip"})
    out = {"self_dim": mf.int_field(spec, "self_dim", path, hi=2 ** 20),
           "nbr_dim": mf.int_field(spec, "nbr_dim", path),
           "hidden": mf.int_list_field(spec, "hidden", path),
           "nbr_hidden": mf.int_list_field(spec, "nbr_hidden", path),
           "head_hidden": mf.int_field(spec, "head_hidden", path),
           "clip": mf.float_field(spec, "clip", path, lo=0.0, lo_open=True)}
    if out["nbr_dim"] != NEIGHBOUR_DIM:
        raise ValueError(f"{path}: field 'nbr_dim' must be {NEIGHBOUR_DIM} (the neighbour "
                         f"rows of agents.learned.features), got {out['nbr_dim']}")
    if config is not None and out["self_dim"] != self_size(config):
        raise ValueError(f"{path}: field 'self_dim' must be {self_size(config)} (the feature "
                         f"layout of its config.json), got {out['self_dim']}")
    return out
