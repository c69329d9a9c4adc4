"""RL fine-tuning of the learned policy with stable-baselines3 PPO, from its cloned weights.

Two adapters:

* :class:`FeatureObsEnv` wraps a hazard-search parallel env so that each agent's observation is
  its learned-policy input, flattened: the self features, the neighbour rows zero-padded to
  ``K = n_robots - 1`` and their mask (``[x (D), nbr (K * 4), mask (K)]``).  With it the
  project's :class:`~agents.vec_env.ParallelEnvVecEnv` gives one slot per robot (parameter sharing).
* :class:`DeepSetExtractor` is an SB3 features extractor holding a
  :class:`~agents.learned.net.DeepSetPolicyNet` and returning its head's hidden layer, so that
  PPO's ``action_net`` (a linear layer) is the net's last layer.  :func:`init_from` copies a
  trained net into a PPO model and :func:`to_net` copies the fine-tuned weights back into a
  net that :class:`~agents.learned.policy.LearnedPolicy` saves and loads as usual.
"""

from __future__ import annotations

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

from .features import NEIGHBOUR_DIM, FeatureExtractor, self_size
from .net import DeepSetPolicyNet

__all__ = ["FeatureObsEnv", "DeepSetExtractor", "init_from", "to_net", "split_flat",
           "add_clone_term", "CloneTermOptimizer"]


class FeatureObsEnv:
    """A parallel env whose observations are the learned policy's flattened inputs."""

    def __init__(self, env) -> None:
        self.env = env
        self.config = env.config
        self.possible_agents = list(env.possible_agents)
        self.k = max(self.config.n_robots - 1, 0)
        self.self_dim = self_size(self.config)
        size = self.self_dim + self.k * (NEIGHBOUR_DIM + 1)
        self._space = spaces.Box(-np.inf, np.inf, (size,), np.float32)
        self.features = FeatureExtractor()
        self.metadata = getattr(env, "metadata", {})
        self.render_mode = getattr(env, "render_mode", None)

    @property
    def agents(self):
        return self.env.agents

    def observation_space(self, agent: str) -> spaces.Box:
        return self._space

    def action_space(self, agent: str):
        return self.env.action_space(agent)

    def _convert(self, obs: dict) -> dict:
        out = {}
        for a, o in obs.items():
            s, n = self.features(self.env.view(a), o)
            flat = np.zeros(self._space.shape, dtype=np.float32)
            flat[:self.self_dim] = s
            kk = min(len(n), self.k)
            off = self.self_dim
            flat[off:off + kk * NEIGHBOUR_DIM] = n[:kk].ravel()
            flat[off + self.k * NEIGHBOUR_DIM:off + self.k * NEIGHBOUR_DIM + kk] = 1.0
            out[a] = flat
        return out

    def reset(self, seed=None, options=None):
        obs, infos = self.env.reset(seed=seed, options=options)
        return self._convert(obs), infos

    def step(self, actions):
        obs, rew, term, trunc, infos = self.env.step(actions)
        return self._convert(obs), rew, term, trunc, infos

    def render(self):
        return self.env.render()

    def close(self) -> None:
        self.env.close()


def split_flat(obs: torch.Tensor, self_dim: int, k: int
               ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """A batch of :class:`FeatureObsEnv` observations back to ``(x, nbr, mask)``."""
    x = obs[:, :self_dim]
    nbr = obs[:, self_dim:self_dim + k * NEIGHBOUR_DIM].reshape(-1, k, NEIGHBOUR_DIM)
    mask = obs[:, self_dim + k * NEIGHBOUR_DIM:self_dim + k * (NEIGHBOUR_DIM + 1)] > 0.5
    return x, nbr, mask


class DeepSetExtractor(BaseFeaturesExtractor):
    """SB3 features extractor: the net's hidden head layer from a flat feature observation.

    Parameters
    ----------
    observation_space : the :class:`FeatureObsEnv` space.
    self_dim, k : the self vector's size and the padded neighbour count.
    spec : the net's sizes (``hidden``, ``nbr_hidden``, ``head_hidden``, ``clip``).
    """

    def __init__(self, observation_space, self_dim: int, k: int, spec: dict) -> None:
        super().__init__(observation_space, int(spec["head_hidden"]))
        self.self_dim, self.k = int(self_dim), int(k)
        self.net = DeepSetPolicyNet(self_dim, NEIGHBOUR_DIM, tuple(spec["hidden"]),
                                    tuple(spec["nbr_hidden"]), int(spec["head_hidden"]),
                                    float(spec["clip"]))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.net.hidden(*split_flat(obs, self.self_dim, self.k))


def _spec(net: DeepSetPolicyNet) -> dict:
    return {"hidden": [m.out_features for m in net.f if isinstance(m, torch.nn.Linear)],
            "nbr_hidden": [m.out_features for m in net.g if isinstance(m, torch.nn.Linear)],
            "head_hidden": net.head[0].out_features, "clip": net.clip}


def policy_kwargs_for(net: DeepSetPolicyNet, k: int, log_std_init: float = -1.0) -> dict:
    """``policy_kwargs`` of a PPO model whose policy is ``net`` (value head: 64 units)."""
    return {"features_extractor_class": DeepSetExtractor,
            "features_extractor_kwargs": {"self_dim": net.self_dim, "k": k, "spec": _spec(net)},
            "net_arch": {"pi": [], "vf": [64]}, "log_std_init": log_std_init}


def init_from(model, net: DeepSetPolicyNet) -> None:
    """Copy a trained net into a PPO model built with :func:`policy_kwargs_for`."""
    pol = model.policy
    pol.features_extractor.net.load_state_dict(net.state_dict())
    with torch.no_grad():
        pol.action_net.weight.copy_(net.head[2].weight)
        pol.action_net.bias.copy_(net.head[2].bias)


def to_net(model) -> DeepSetPolicyNet:
    """The PPO model's policy as a plain net (extractor weights plus ``action_net``)."""
    ext = model.policy.features_extractor.net
    net = DeepSetPolicyNet(ext.self_dim, ext.nbr_dim, **{k: tuple(v) if isinstance(v, list)
                                                        else v for k, v in _spec(ext).items()})
    net.load_state_dict(ext.state_dict())
    with torch.no_grad():
        net.head[2].weight.copy_(model.policy.action_net.weight)
        net.head[2].bias.copy_(model.policy.action_net.bias)
    return net.eval()


class CloneTermOptimizer:
    """The policy's optimizer with a behaviour-cloning term added before every step.

    PPO's ``train`` calls ``loss.backward()`` then ``optimizer.step()``; this wrapper's
    ``step`` first adds the gradient of ``coef * mean_b |mu_theta(o_b) - mu_clone(o_b)|^2``
    over the minibatch's observations (remembered by the policy's ``evaluate_actions``; added
    after PPO's gradient clipping), where
    ``mu`` is the action mean and ``mu_clone`` the frozen clone's output.  For Gaussian
    policies of equal standard deviation ``sigma`` this is ``2 sigma^2 coef`` times
    ``KL(pi_clone || pi_theta)``: it keeps PPO near the imitation policy it started from.
    Every other call goes to the wrapped optimizer.
    """

    def __init__(self, policy, inner, clone: DeepSetPolicyNet, coef: float) -> None:
        self.policy, self.inner, self.clone, self.coef = policy, inner, clone, float(coef)
        self.last_obs: torch.Tensor | None = None
        self.last_term = 0.0

    def term(self, obs: torch.Tensor) -> torch.Tensor:
        """The clone term on a batch of flat observations (differentiable in the policy)."""
        ext = self.policy.features_extractor
        with torch.no_grad():
            target = self.clone(*split_flat(obs, ext.self_dim, ext.k))
        mean = self.policy.get_distribution(obs).distribution.mean
        return self.coef * ((mean - target) ** 2).sum(dim=1).mean()

    def step(self, closure=None):
        if self.coef > 0.0 and self.last_obs is not None:
            t = self.term(self.last_obs)
            t.backward()
            self.last_term = float(t.detach())
        return self.inner.step(closure)

    def __getattr__(self, name):
        return getattr(self.inner, name)


def add_clone_term(model, clone: DeepSetPolicyNet, coef: float) -> CloneTermOptimizer:
    """Make PPO ``model`` minimize its loss plus the clone term of :class:`CloneTermOptimizer`
    (``coef = 0`` changes nothing).  ``clone`` is copied and frozen."""
    if not coef >= 0.0:
        raise ValueError(f"coef must be >= 0, got {coef!r}")
    frozen = DeepSetPolicyNet(clone.self_dim, clone.nbr_dim, **{
        k: tuple(v) if isinstance(v, list) else v for k, v in _spec(clone).items()})
    frozen.load_state_dict(clone.state_dict())
    frozen.eval()
    for prm in frozen.parameters():
        prm.requires_grad_(False)
    pol = model.policy
    opt = CloneTermOptimizer(pol, pol.optimizer, frozen, coef)
    evaluate = pol.evaluate_actions

    def remembering(obs, actions):
        opt.last_obs = obs
        return evaluate(obs, actions)

    pol.evaluate_actions = remembering
    pol.optimizer = opt
    return opt
