"""The learned policy's network: an MLP over a robot's own features and a deep set over its
neighbours.

``a = head([f(x_self), mean_k g(n_k), max_k g(n_k), log(1 + k)])``: ``f`` and ``g`` are MLPs,
the pools run over the ``k`` neighbour rows the mask marks valid (both are zero when there are
none), so the output does not depend on the order of the neighbours nor on their number's upper
bound (the padding).  The self features are standardized inside the module with frozen
statistics (buffers ``mean``, ``std``; clipped to ``+-clip``).  The output is a 2-D vector
whose direction is the action (the reference's actions are unit vectors).
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

__all__ = ["DeepSetPolicyNet", "NumpyForward"]


def _mlp(sizes: list[int]) -> nn.Sequential:
    layers: list[nn.Module] = []
    for a, b in zip(sizes[:-1], sizes[1:], strict=True):
        layers += [nn.Linear(a, b), nn.ReLU()]
    return nn.Sequential(*layers)


class DeepSetPolicyNet(nn.Module):
    """Self MLP + permutation-invariant neighbour pooling -> a 2-D action vector.

    Parameters
    ----------
    self_dim, nbr_dim : input sizes of the self vector and of one neighbour row.
    hidden : widths of the self MLP.
    nbr_hidden : widths of the per-neighbour MLP.
    head_hidden : width of the head's hidden layer.
    clip : standardized self features are clipped to ``[-clip, clip]``.
    """

    def __init__(self, self_dim: int, nbr_dim: int, hidden: tuple[int, ...] = (256, 256),
                 nbr_hidden: tuple[int, ...] = (64, 64), head_hidden: int = 128,
                 clip: float = 10.0) -> None:
        super().__init__()
        self.self_dim, self.nbr_dim = int(self_dim), int(nbr_dim)
        self.clip = float(clip)
        self.register_buffer("mean", torch.zeros(self_dim))
        self.register_buffer("std", torch.ones(self_dim))
        self.f = _mlp([self_dim, *hidden])
        self.g = _mlp([nbr_dim, *nbr_hidden])
        self.head = nn.Sequential(nn.Linear(hidden[-1] + 2 * nbr_hidden[-1] + 1, head_hidden),
                                  nn.ReLU(), nn.Linear(head_hidden, 2))

    def set_normalization(self, mean, std) -> None:
        """Freeze the self features' statistics (``std`` floored by the caller)."""
        self.mean.copy_(torch.as_tensor(mean, dtype=torch.float32))
        self.std.copy_(torch.as_tensor(std, dtype=torch.float32))

    def forward(self, x: torch.Tensor, nbr: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """``x (B, self_dim)``, ``nbr (B, K, nbr_dim)``, ``mask (B, K)`` bool -> ``(B, 2)``."""
        return self.head[2](self.hidden(x, nbr, mask))

    def hidden(self, x: torch.Tensor, nbr: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """The head's hidden layer (after its ReLU), ``(B, head_hidden)``."""
        z = torch.clamp((x - self.mean) / self.std, -self.clip, self.clip)
        hs = self.f(z)
        m = mask.to(hs.dtype).unsqueeze(-1)  # (B, K, 1)
        count = m.sum(dim=1)  # (B, 1)
        if nbr.shape[1]:
            hn = self.g(nbr)  # (B, K, H)
            mean = (hn * m).sum(dim=1) / count.clamp(min=1.0)
            mx = torch.where(m > 0, hn, torch.full_like(hn, -torch.inf)).amax(dim=1)
            mx = torch.where(count > 0, mx, torch.zeros_like(mx))
        else:
            width = self.head[0].in_features - hs.shape[1] - 1
            mean = mx = hs.new_zeros(hs.shape[0], width // 2)
        return self.head[1](self.head[0](torch.cat([hs, mean, mx, torch.log1p(count)], dim=1)))


class NumpyForward:
    """The same forward pass in numpy (float32) from a snapshot of a net's weights: for the few
    rows of one step it is several times faster than torch's per-call overhead.  Equal to
    :meth:`DeepSetPolicyNet.forward` up to float32 rounding (tested)."""

    def __init__(self, net: DeepSetPolicyNet) -> None:
        def layers(seq):
            return [(m.weight.detach().numpy().T.copy(), m.bias.detach().numpy().copy())
                    for m in seq if isinstance(m, nn.Linear)]

        self.mean = net.mean.numpy().copy()
        self.inv_std = (1.0 / net.std.numpy()).astype(np.float32)
        self.clip = np.float32(net.clip)
        self.f, self.g, self.head = layers(net.f), layers(net.g), layers(net.head)
        self.nbr_width = self.g[-1][0].shape[1]

    @staticmethod
    def _mlp(z: np.ndarray, layers, last_relu: bool = True) -> np.ndarray:
        for i, (w, b) in enumerate(layers):
            z = z @ w + b
            if last_relu or i < len(layers) - 1:
                np.maximum(z, 0.0, out=z)
        return z

    def __call__(self, x: np.ndarray, nbr: np.ndarray, mask: np.ndarray) -> np.ndarray:
        """``x (B, D)``, ``nbr (B, K, F)``, ``mask (B, K)`` -> ``(B, 2)``."""
        z = np.clip((x - self.mean) * self.inv_std, -self.clip, self.clip)
        hs = self._mlp(z, self.f)
        count = mask.sum(axis=1, keepdims=True).astype(np.float32)
        if nbr.shape[1]:
            b, k, _ = nbr.shape
            hn = self._mlp(nbr.reshape(b * k, -1), self.g).reshape(b, k, -1)
            m = mask[..., None]
            mean = np.where(m, hn, 0.0).sum(axis=1) / np.maximum(count, 1.0)
            mx = np.where(m, hn, -np.inf).max(axis=1)
            mx = np.where(count > 0, mx, 0.0)
        else:
            mean = mx = np.zeros((x.shape[0], self.nbr_width), dtype=np.float32)
        feats = np.concatenate([hs, mean, mx, np.log1p(count)], axis=1).astype(np.float32)
        return self._mlp(feats, self.head, last_relu=False)
