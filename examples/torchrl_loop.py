"""A TorchRL training loop over the batched simulator: a shared Gaussian policy trained by
REINFORCE with a mean baseline, a few iterations (a template to start from, not a tuned agent).

``HazardSearchTorchRLEnv`` lays the team out as TorchRL's ``VmasEnv`` does: batch
``[num_envs]``, one group ``"agents"`` with keys ``("agents", "observation")``,
``("agents", "action")`` and ``("agents", "reward")`` of shape ``(num_envs, N, ...)``.  From the
repository root (needs torch and torchrl: the ``train`` and ``dev`` extras)::

    python -m examples.torchrl_loop --iterations 20 --num-envs 16 --horizon 50
"""

from __future__ import annotations

import argparse

import torch
from tensordict.nn import NormalParamExtractor, TensorDictModule
from torch import nn
from torchrl.modules import ProbabilisticActor, TanhNormal

from hazard_search_env.vector.torchrl_env import HazardSearchTorchRLEnv


def build_policy(obs_dim: int, hidden: int = 64) -> ProbabilisticActor:
    """One network for every robot (parameter sharing): observation -> TanhNormal action."""
    net = nn.Sequential(nn.Linear(obs_dim, hidden), nn.Tanh(), nn.Linear(hidden, 2 * 2),
                        NormalParamExtractor())
    module = TensorDictModule(net, in_keys=[("agents", "observation")],
                              out_keys=[("agents", "loc"), ("agents", "scale")])
    return ProbabilisticActor(module, in_keys={"loc": ("agents", "loc"),
                                               "scale": ("agents", "scale")},
                              out_keys=[("agents", "action")], distribution_class=TanhNormal,
                              distribution_kwargs={"low": -1.0, "high": 1.0},
                              return_log_prob=True,
                              log_prob_key=("agents", "sample_log_prob"))


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--iterations", type=int, default=20)
    p.add_argument("--num-envs", type=int, default=16)
    p.add_argument("--horizon", type=int, default=50, help="steps per rollout")
    p.add_argument("--lr", type=float, default=3e-4)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    torch.manual_seed(args.seed)
    env = HazardSearchTorchRLEnv(args.num_envs, "paper", seed=args.seed)
    policy = build_policy(env.vec.obs_dim)
    opt = torch.optim.Adam(policy.parameters(), lr=args.lr)
    history = []
    for it in range(args.iterations):
        with torch.no_grad():  # collect; the log-probabilities are recomputed with grad below
            td = env.rollout(args.horizon, policy=policy, break_when_any_done=False)
        reward = td["next", "agents", "reward"].float().squeeze(-1)       # (E, T, N)
        dist = policy.get_dist(td)
        logp = dist.log_prob(td["agents", "action"])                       # (E, T, N)
        assert logp.shape == reward.shape, (logp.shape, reward.shape)
        ret = reward.flip(1).cumsum(1).flip(1)                             # reward-to-go
        adv = (ret - ret.mean()) / (ret.std() + 1e-8)
        loss = -(logp * adv.detach()).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        history.append(float(reward.sum(dim=(1, 2)).mean()))
        print(f"iteration {it + 1}/{args.iterations}: mean team return {history[-1]:.3f}")
    return {"returns": history, "batch": list(td.batch_size)}


if __name__ == "__main__":
    main()
