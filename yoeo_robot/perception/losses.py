"""Training losses of the three YOEO heads.

- semantic: focal loss over the 10 classes,
- offset: L1 on the part points of the vector point -> part box centre (normalised units),
- NPCS: softmax cross-entropy over the bins of each axis on the part points, minimised per
  part instance over the class's symmetry set (``yoeo_robot.parts.SYMMETRY``): one
  candidate for ``none``, two for ``z180``, ``zinf_samples`` rotations about z for ``zinf``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F

from yoeo_robot.parts import NUM_CLASSES, symmetry_rotations
from yoeo_robot.perception.model import HEADS, NetOutput, npcs_to_bins

__all__ = [
    "LossWeights",
    "candidate_rotations",
    "focal_loss",
    "offset_l1_loss",
    "symmetric_npcs_loss",
    "symmetry_candidates",
    "yoeo_loss",
]


@dataclass(frozen=True)
class LossWeights:
    """Weights of the loss terms and their shape parameters."""

    semantic: float = 1.0
    offset: float = 1.0
    npcs: float = 1.0
    focal_gamma: float = 2.0
    """Focusing exponent of the focal loss (0 = plain cross-entropy)."""
    zinf_samples: int = 12
    """Rotations about z tried for classes with a continuous symmetry."""
    class_weights: tuple[float, ...] = ()
    """Focal-loss weight of each semantic class, by class id (``NUM_CLASSES`` values); empty
    weighs every class 1. Raises a rare class's pull (a button is 0.1 % of the points)."""

    def __post_init__(self) -> None:
        if self.class_weights and len(self.class_weights) != NUM_CLASSES:
            raise ValueError(
                f"class_weights has {len(self.class_weights)} values, expected {NUM_CLASSES}"
            )


def focal_loss(
    logits: torch.Tensor,
    target: torch.Tensor,
    gamma: float = 2.0,
    alpha: torch.Tensor | None = None,
) -> torch.Tensor:
    """Mean focal loss ``-(1 - p_t)^gamma log p_t`` of logits (M,C) for labels (M,).

    ``alpha`` (C,) optionally weights each class.
    """
    logp = F.log_softmax(logits.float(), dim=-1)
    logp_t = logp.gather(-1, target[:, None]).squeeze(1)
    loss = -((1.0 - logp_t.exp()).clamp(min=0.0) ** gamma) * logp_t
    if alpha is not None:
        loss = loss * alpha[target]
    return loss.mean() if loss.numel() else logits.sum() * 0.0


def offset_l1_loss(pred: torch.Tensor, target: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """L1 distance (summed over x, y, z, mean over the masked points) of offsets (..., 3)."""
    picked = mask.reshape(-1)
    diff = (pred.reshape(-1, 3)[picked].float() - target.reshape(-1, 3)[picked]).abs().sum(-1)
    return diff.mean() if diff.numel() else pred.sum() * 0.0


def symmetry_candidates(zinf_samples: int = 12) -> np.ndarray:
    """Rotations (NUM_CLASSES, S, 3, 3) of each class's symmetry set, padded to S.

    S is ``max(2, zinf_samples)``; a class with fewer rotations repeats them, which leaves
    the minimum over candidates unchanged. Row 0 (background) is the identity.
    """
    count = max(2, int(zinf_samples))
    out = np.tile(np.eye(3), (NUM_CLASSES, count, 1, 1))
    for cls in range(1, NUM_CLASSES):
        rots = symmetry_rotations(cls, n_continuous=count)
        out[cls] = rots[np.arange(count) % len(rots)]
    return out


_ROTATION_CACHE: dict[tuple[int, str], torch.Tensor] = {}


def candidate_rotations(zinf_samples: int, device: torch.device) -> torch.Tensor:
    """:func:`symmetry_candidates` as a cached float32 tensor on ``device``."""
    key = (int(zinf_samples), str(device))
    if key not in _ROTATION_CACHE:
        _ROTATION_CACHE[key] = torch.as_tensor(
            symmetry_candidates(zinf_samples), dtype=torch.float32, device=device
        )
    return _ROTATION_CACHE[key]


def symmetric_npcs_loss(
    logits: torch.Tensor,
    target: torch.Tensor,
    cls: torch.Tensor,
    instance: torch.Tensor,
    zinf_samples: int = 12,
) -> torch.Tensor:
    """NPCS bin cross-entropy minimised per instance over the class's symmetry set.

    ``logits`` (M,3,bins), ``target`` (M,3) true NPCS in [-0.5, 0.5], ``cls`` (M,) true
    class 1..9, ``instance`` (M,) an id unique to each part instance of the batch. The loss
    of an instance is the mean over its points of the cross-entropy averaged over x, y, z,
    for the symmetry candidate that makes it smallest; the result is the mean over instances.
    """
    if logits.shape[0] == 0:
        return logits.sum() * 0.0
    bins = logits.shape[-1]
    rots = candidate_rotations(zinf_samples, logits.device)[cls]  # (M,S,3,3)
    targets = torch.einsum("msij,mj->msi", rots, target.float()).clamp(-0.5, 0.5)
    target_bins = npcs_to_bins(targets, bins)  # (M,S,3)
    logp = F.log_softmax(logits.float(), dim=-1)  # (M,3,bins)
    count = target_bins.shape[1]
    picked = logp.unsqueeze(1).expand(-1, count, -1, -1).gather(-1, target_bins.unsqueeze(-1))
    per_point = -picked.squeeze(-1).mean(-1)  # (M,S), mean over the three axes
    ids, inverse = torch.unique(instance, return_inverse=True)
    sums = per_point.new_zeros(len(ids), count).index_add_(0, inverse, per_point)
    counts = torch.bincount(inverse, minlength=len(ids)).clamp(min=1).to(per_point.dtype)
    per_instance = sums / counts[:, None]
    return per_instance.min(dim=1).values.mean()


def yoeo_loss(
    out: NetOutput,
    semantic: torch.Tensor,
    offsets: torch.Tensor,
    npcs: torch.Tensor,
    instance: torch.Tensor,
    weights: LossWeights | None = None,
    heads: tuple[str, ...] = HEADS,
) -> dict[str, torch.Tensor]:
    """Loss terms and their weighted sum (``total``) for the heads being trained.

    Targets per point (B,N): ``semantic`` class, ``offsets`` (B,N,3) normalised units,
    ``npcs`` (B,N,3), ``instance`` part index within its cloud (-1 off parts). The NPCS
    logits of ``out`` must have been gathered by the true class (``npcs_class=semantic``).
    """
    weights = weights or LossWeights()
    terms: dict[str, torch.Tensor] = {}
    total = out.sem_logits.sum() * 0.0
    part = semantic > 0
    if "semantic" in heads:
        alpha = None
        if weights.class_weights:
            alpha = torch.tensor(weights.class_weights, device=out.sem_logits.device)
        terms["semantic"] = focal_loss(
            out.sem_logits.reshape(-1, out.sem_logits.shape[-1]),
            semantic.reshape(-1),
            weights.focal_gamma,
            alpha,
        )
        total = total + weights.semantic * terms["semantic"]
    if "offset" in heads:
        terms["offset"] = offset_l1_loss(out.offsets, offsets, part)
        total = total + weights.offset * terms["offset"]
    if "npcs" in heads:
        n = semantic.shape[1]
        flat_instance = instance.reshape(-1)[out.npcs_index]
        batch_index = torch.div(out.npcs_index, n, rounding_mode="floor")
        unique_instance = batch_index * 10_000 + flat_instance
        terms["npcs"] = symmetric_npcs_loss(
            out.npcs_logits,
            npcs.reshape(-1, 3)[out.npcs_index],
            out.npcs_class,
            unique_instance,
            weights.zinf_samples,
        )
        total = total + weights.npcs * terms["npcs"]
    terms["total"] = total
    return terms
