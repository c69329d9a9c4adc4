"""Counter-based uniform draws keyed by ``(seed, env, episode, step, purpose, index)``.

Every random number of the batched simulator is a hash of its key (SplitMix64's finalizer
applied field by field), so environment ``b``'s episode depends only on ``(seed, b)`` and the
actions, never on how many environments run beside it or in which order they are stepped.
The hash is plain integer arithmetic on int64 tensors (wrapping multiplication, logical shifts
by masking), the same on every device.
"""

from __future__ import annotations

import torch

__all__ = ["uniform", "PURPOSE"]

#: Purposes of the draws (the fifth field of a key).
PURPOSE = {"n_targets": 1, "targets": 2, "n_hazards": 3, "hazards": 4, "sense": 5}

_M1 = 0xBF58476D1CE4E5B9 - (1 << 64)
_M2 = 0x94D049BB133111EB - (1 << 64)
_GOLDEN = 0x9E3779B97F4A7C15 - (1 << 64)


def _shr(x: torch.Tensor, k: int) -> torch.Tensor:
    """Logical right shift of int64 ``x`` by ``k`` bits."""
    return (x >> k) & ((1 << (64 - k)) - 1)


def _mix(x: torch.Tensor) -> torch.Tensor:
    """SplitMix64's finalizer (a bijection of 64-bit words)."""
    x = (x ^ _shr(x, 30)) * _M1
    x = (x ^ _shr(x, 27)) * _M2
    return x ^ _shr(x, 31)


def uniform(seed: int, env: torch.Tensor, episode: torch.Tensor, step, purpose: int,
            shape: tuple[int, ...], dtype: torch.dtype = torch.float64) -> torch.Tensor:
    """Uniforms in ``[0, 1)`` of shape ``(len(env), *shape)`` for the keys ``(seed, env[b],
    episode[b], step[b], purpose, index)``, ``index`` the flat position in ``shape``.

    ``step`` is an int or an int64 tensor of shape ``(len(env),)``.  53 random bits per draw,
    computed in float64 and then cast to ``dtype``.
    """
    dev = env.device
    step = torch.as_tensor(step, dtype=torch.int64, device=dev).expand(env.shape)
    h = _mix(torch.full(env.shape, int(seed) + _GOLDEN, dtype=torch.int64, device=dev))
    for field in (env.to(torch.int64), episode.to(torch.int64), step):
        h = _mix(h ^ (field + _GOLDEN))
    h = _mix(h ^ (purpose + _GOLDEN))
    n = 1
    for s in shape:
        n *= s
    idx = torch.arange(n, dtype=torch.int64, device=dev)
    x = _mix(h[:, None] ^ (idx[None, :] * _GOLDEN + 1))
    u = _shr(x, 11).to(torch.float64) * (2.0 ** -53)
    return u.reshape(env.shape[0], *shape).to(dtype)
