"""Behaviour cloning of the reference's actions with torch on the CPU, seeded and deterministic
on one thread.

The loss is the mean squared error between the network's 2-D output and the reference's action
(a unit vector, or zero where its gradient vanished); the policy acts along the output's
direction, so the reported metric is the cosine between output and label.  Validation holds out
whole episodes (by seed); by default the weights of the epoch with the best held-out cosine are
kept.  With ``augment`` each batch reflects a random half of its samples
across the world's diagonal ``x = y`` (rasters transposed, x and y of every vector swapped), a
symmetry of square worlds whose base station lies on the diagonal (the default scenario).
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from agents.learned.features import block_slices
from agents.learned.net import DeepSetPolicyNet
from hazard_search_env.core.config import HazardSearchConfig
from hazard_search_env.env.observation import ObservationLayout

__all__ = ["TrainSettings", "split_by_seed", "fit_normalization", "reflection", "train",
           "evaluate_cosine"]


@dataclass
class TrainSettings:
    """Hyper-parameters of one behaviour-cloning fit."""

    epochs: int = 30
    batch_size: int = 256
    lr: float = 1e-3
    weight_decay: float = 1e-5
    seed: int = 10000
    augment: bool = True
    hidden: tuple[int, ...] = (256, 256)
    nbr_hidden: tuple[int, ...] = (64, 64)
    head_hidden: int = 128
    explore_weight: float = 1.0
    #: keep the weights of the epoch with the best held-out cosine (else the last epoch's)
    keep_best: bool = True


def split_by_seed(data: dict, val_share: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Indices of training and validation samples; validation holds whole episodes."""
    seeds = np.unique(data["seed"])
    rng = np.random.default_rng(seed)
    n_val = int(round(val_share * len(seeds)))
    if len(seeds) > 1:
        n_val = min(max(n_val, 1 if val_share > 0 else 0), len(seeds) - 1)
    val = set(rng.permutation(seeds)[:n_val].tolist())
    is_val = np.isin(data["seed"], list(val))
    return np.flatnonzero(~is_val), np.flatnonzero(is_val)


def fit_normalization(x: np.ndarray, floor: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    """Mean and floored standard deviation of each self feature."""
    x64 = x.astype(np.float64)
    return x64.mean(axis=0).astype(np.float32), np.maximum(x64.std(axis=0), floor).astype(
        np.float32)


def reflection(config: HazardSearchConfig) -> tuple[np.ndarray, np.ndarray]:
    """The reflection ``x <-> y`` as a permutation of the self features and a sign-free swap:
    ``perm`` with ``x_reflected = x[:, perm]``; and for neighbour rows the column order."""
    lay = ObservationLayout(config)
    sl = block_slices(config)
    perm = np.arange(sl["summary"].stop)
    for ch in lay.channels.values():
        if len(ch.shape) == 2:
            idx = np.arange(ch.offset, ch.offset + ch.size).reshape(ch.shape)
            perm[ch.slice] = idx.T.ravel()
    st = lay["state"].offset
    perm[st], perm[st + 1] = st + 1, st
    p = lay.ego_pixels
    e = sl["ego_entropy"]
    perm[e] = np.arange(e.start, e.stop).reshape(p, p).T.ravel()
    for name, pairs in (("mf_info", (1,)), ("seen_entropy", (1,)), ("risk", (1,)),
                        ("goal", (0, 4))):
        base = sl[name].start
        for o in pairs:
            perm[base + o], perm[base + o + 1] = base + o + 1, base + o
    nbr_perm = np.array([1, 0, 2, 3])
    return perm, nbr_perm


def _tensors(data: dict, idx: np.ndarray):
    return (torch.from_numpy(data["x"][idx]), torch.from_numpy(data["nbr"][idx]),
            torch.from_numpy(np.arange(data["nbr"].shape[1])[None, :]
                             < data["count"][idx, None]),
            torch.from_numpy(data["y"][idx]), torch.from_numpy(data["explore"][idx]))


def evaluate_cosine(net: DeepSetPolicyNet, data: dict, idx: np.ndarray,
                    batch: int = 4096) -> dict:
    """Validation loss (MSE), mean cosine, and the cosine on gradient and planner labels."""
    if len(idx) == 0:
        return {"loss": float("nan"), "cos": float("nan"), "cos_gradient": float("nan"),
                "cos_explore": float("nan")}
    net.eval()
    outs, ys, ex = [], [], []
    with torch.no_grad():
        for lo in range(0, len(idx), batch):
            x, nbr, mask, y, e = _tensors(data, idx[lo:lo + batch])
            outs.append(net(x, nbr, mask))
            ys.append(y)
            ex.append(e)
    out, y, e = torch.cat(outs), torch.cat(ys), torch.cat(ex)
    loss = float(((out - y) ** 2).sum(dim=1).mean())
    valid = y.norm(dim=1) > 0.5
    cos = nn.functional.cosine_similarity(out, y, dim=1, eps=1e-8)
    def m(sel):
        sel = sel & valid
        return float(cos[sel].mean()) if bool(sel.any()) else float("nan")
    return {"loss": loss, "cos": m(torch.ones_like(valid)), "cos_gradient": m(~e),
            "cos_explore": m(e)}


def train(data: dict, config: HazardSearchConfig, settings: TrainSettings,
          train_idx: np.ndarray, val_idx: np.ndarray, net: DeepSetPolicyNet | None = None,
          progress=None) -> tuple[DeepSetPolicyNet, list[dict]]:
    """Fit (or continue fitting) ``net`` on ``data[train_idx]``; returns the net and one
    record per epoch (training loss, validation loss and cosines, seconds).

    A new net takes its normalization from the training samples.  Deterministic for a given
    ``settings.seed`` on one thread.
    """
    torch.manual_seed(settings.seed)
    gen = torch.Generator().manual_seed(settings.seed)
    if net is None:
        net = DeepSetPolicyNet(data["x"].shape[1], data["nbr"].shape[2], settings.hidden,
                               settings.nbr_hidden, settings.head_hidden)
        net.set_normalization(*fit_normalization(data["x"][train_idx]))
    perm, nbr_perm = reflection(config)
    perm_t, nbr_perm_t = torch.from_numpy(perm), torch.from_numpy(nbr_perm)
    opt = torch.optim.Adam(net.parameters(), lr=settings.lr, weight_decay=settings.weight_decay)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=max(settings.epochs, 1))
    curve = []
    best: tuple[float, dict] | None = None
    n = len(train_idx)
    for epoch in range(settings.epochs):
        t0 = time.perf_counter()
        net.train()
        order = train_idx[torch.randperm(n, generator=gen).numpy()]
        total = 0.0
        for lo in range(0, n, settings.batch_size):
            x, nbr, mask, y, e = _tensors(data, order[lo:lo + settings.batch_size])
            if settings.augment:
                flip = torch.rand(len(y), generator=gen) < 0.5
                x = torch.where(flip[:, None], x[:, perm_t], x)
                nbr = torch.where(flip[:, None, None], nbr[:, :, nbr_perm_t], nbr)
                y = torch.where(flip[:, None], y.flip(1), y)
            out = net(x, nbr, mask)
            w = torch.where(e, settings.explore_weight, 1.0)
            loss = (((out - y) ** 2).sum(dim=1) * w).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += loss.item() * len(y)
        sched.step()
        rec = {"epoch": epoch, "train_loss": total / max(n, 1),
               **{f"val_{k}": v for k, v in evaluate_cosine(net, data, val_idx).items()},
               "seconds": time.perf_counter() - t0}
        curve.append(rec)
        if progress is not None:
            progress(rec)
        score = rec["val_cos"]
        if settings.keep_best and score == score and (best is None or score > best[0]):
            best = (score, copy.deepcopy(net.state_dict()))
    if best is not None:
        net.load_state_dict(best[1])
    net.eval()
    return net, curve
