"""The YOEO network: a RandLA-Net encoder-decoder with three per-point heads.

Backbone (RandLA-Net): a first shared MLP lifts the input features to 8 channels; four
encoder levels each apply a dilated residual block (two local feature aggregation units:
relative point position encoding + attentive pooling) on k = 16 neighbours and then
random sub-sampling by 4 (max-pooling over the neighbours of each kept point); the
decoder upsamples by nearest neighbour with skip links back to the input resolution.

Heads (shared MLPs on the 64-channel decoder output):

- semantic: ``num_classes`` logits per point (0 = background, 1..9 = part classes),
- offset: the vector from the point to its part's box centre (normalised units),
- NPCS: classification into ``npcs_bins`` bins per axis, predicted per part class
  (9 x 3 x bins). A shared trunk is followed by one final linear layer per class; a
  point only goes through the layer of the class it is gathered by (true class in
  training, predicted class at inference), so the 2700-channel output is never built.

All geometry entering the network is normalised (:func:`normalize_points`): centred on
the cloud's centroid and divided by its radius. Offsets come out in those units; the
caller multiplies them by the scale to get metres. NPCS is scale-free.

Tensors are channel-last: features (B, N, C).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import torch
from torch import nn

from yoeo_robot.perception.neighbors import DEFAULT_K, DEFAULT_RATIOS, Pyramid

__all__ = [
    "HEADS",
    "ModelConfig",
    "NetworkMismatch",
    "SeparateHeadNets",
    "YoeoNet",
    "count_parameters",
    "decode_npcs",
    "fuse_batchnorm",
    "normalize_points",
    "npcs_to_bins",
]

HEADS = ("semantic", "offset", "npcs")


@dataclass(frozen=True)
class ModelConfig:
    """Architecture hyper-parameters (saved in every checkpoint)."""

    use_colors: bool = False
    """Feed RGB (scaled to [0, 1]) beside the normalised xyz."""
    d_out: tuple[int, ...] = (32, 64, 128, 256)
    """Channels of the attentive pooling of each encoder level (the block outputs 2x)."""
    ratios: tuple[int, ...] = DEFAULT_RATIOS
    """Random sub-sampling ratio after each encoder level."""
    k: int = DEFAULT_K
    """Neighbours per point for local feature aggregation."""
    num_classes: int = 10
    """Semantic classes: background + 9 part classes."""
    npcs_bins: int = 100
    """Bins per NPCS axis over [-0.5, 0.5]."""
    head_hidden: int = 64
    """Hidden channels of the semantic and offset heads."""
    npcs_hidden: int = 128
    """Channels of the NPCS trunk feeding the per-class layers."""
    dropout: float = 0.3
    """Dropout before the last layer of every head (training only)."""

    @property
    def d_in(self) -> int:
        return 6 if self.use_colors else 3

    @property
    def num_part_classes(self) -> int:
        return self.num_classes - 1

    def to_dict(self) -> dict[str, Any]:
        data = asdict(self)
        data["d_out"] = list(self.d_out)
        data["ratios"] = list(self.ratios)
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ModelConfig:
        known = {f for f in cls.__dataclass_fields__}
        values = {k: v for k, v in data.items() if k in known}
        for key in ("d_out", "ratios"):
            if key in values:
                values[key] = tuple(int(v) for v in values[key])
        return cls(**values)


def normalize_points(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Centre a cloud (N,3) [m] on its centroid and divide by its radius.

    Returns ``(normalised (N,3) float32, centre (3,) [m], scale [m])`` with
    ``points = normalised * scale + centre``. A cloud of identical points gets scale 1.
    """
    pts = np.asarray(points, dtype=np.float64)
    centre = pts.mean(axis=0)
    radius = float(np.sqrt(((pts - centre) ** 2).sum(axis=1).max()))
    scale = radius if radius > 1e-9 else 1.0
    return ((pts - centre) / scale).astype(np.float32), centre, scale


def npcs_to_bins(npcs: torch.Tensor, bins: int) -> torch.Tensor:
    """Bin index (long, same shape) of NPCS coordinates in [-0.5, 0.5]."""
    return ((npcs + 0.5) * bins).floor().clamp_(0, bins - 1).long()


def decode_npcs(logits: torch.Tensor) -> torch.Tensor:
    """NPCS coordinates (M,3) from bin logits (M,3,bins).

    The arg-max bin is refined by the softmax-weighted mean of it and its two neighbours,
    which gives sub-bin precision without the pull toward 0 of a full expectation.
    """
    bins = logits.shape[-1]
    best = logits.argmax(dim=-1, keepdim=True)
    window = (best + torch.arange(-1, 2, device=logits.device)).clamp_(0, bins - 1)
    weights = torch.softmax(torch.gather(logits.float(), -1, window), dim=-1)
    centres = (window.float() + 0.5) / bins - 0.5
    return (weights * centres).sum(dim=-1)


class SharedMLP(nn.Module):
    """Per-point linear layer + batch norm + leaky ReLU on channel-last tensors."""

    def __init__(self, c_in: int, c_out: int, *, bn: bool = True, act: bool = True) -> None:
        super().__init__()
        self.linear = nn.Linear(c_in, c_out, bias=not bn)
        self.bn = nn.BatchNorm1d(c_out, momentum=0.1) if bn else None
        self.act = nn.LeakyReLU(0.2) if act else None

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.finish(self.linear(x))

    def finish(self, y: torch.Tensor) -> torch.Tensor:
        """Batch norm and activation of the linear layer's output ``y``."""
        if self.bn is not None:
            shape = y.shape
            y = self.bn(y.reshape(-1, shape[-1])).reshape(shape)
        if self.act is not None:
            if torch.is_grad_enabled():
                y = self.act(y)
            else:  # inference: y is a fresh intermediate, overwrite it
                y = nn.functional.leaky_relu(y, self.act.negative_slope, inplace=True)
        return y


def gather_neighbors(feat: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
    """Features (B,M,K,C) of the points ``index`` (B,M,K) in ``feat`` (B,N,C)."""
    b, n, c = feat.shape
    offsets = (torch.arange(b, device=index.device) * n).view(b, 1, 1)
    flat = (index + offsets).reshape(-1)
    return feat.reshape(b * n, c).index_select(0, flat).reshape(*index.shape, c)


class AttentivePooling(nn.Module):
    """Softmax attention over the K neighbours, then a shared MLP."""

    def __init__(self, c_in: int, c_out: int) -> None:
        super().__init__()
        self.score = nn.Linear(c_in, c_in, bias=False)
        self.mlp = SharedMLP(c_in, c_out)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        scores = self.score(x)
        if torch.is_grad_enabled():
            weights = torch.softmax(scores, dim=2)
            return self.mlp((x * weights).sum(dim=2))
        # inference: the same softmax with fewer passes over the (B,N,K,C) tensor, in place
        weights = scores.sub_(scores.amax(dim=2, keepdim=True)).exp_()
        pooled = x.mul_(weights).sum(dim=2).div_(weights.sum(dim=2))
        return self.mlp(pooled)

    def pool_gathered(
        self, f: torch.Tensor, neigh: torch.Tensor, pos: torch.Tensor, *, reuse_pos: bool = False
    ) -> torch.Tensor:
        """Inference: ``forward(cat([gather_neighbors(f, neigh), pos], -1))`` without the
        concatenation.

        The score layer is split into its feature and position columns; the feature columns
        act on the N points before they are gathered (K times fewer rows), so the (B,N,K,2C)
        input is never built. ``f`` (B,N,C), ``neigh`` (B,N,K), ``pos`` (B,N,K,C);
        ``reuse_pos`` lets ``pos`` be overwritten.
        """
        c = f.shape[-1]
        weight = self.score.weight
        scores = gather_neighbors(f @ weight[:, :c].t().to(f.dtype), neigh)
        width = scores.shape[-1]
        pos = pos.to(scores.dtype)
        scores.view(-1, width).addmm_(pos.reshape(-1, c), weight[:, c:].t().to(scores.dtype))
        weights = scores.sub_(scores.amax(dim=2, keepdim=True)).exp_()
        total = weights.sum(dim=2)
        pooled_f = gather_neighbors(f.to(weights.dtype), neigh).mul_(weights[..., :c]).sum(dim=2)
        on_pos = weights[..., c:]
        pooled_p = (pos.mul_(on_pos) if reuse_pos else pos * on_pos).sum(dim=2)
        return self.mlp(torch.cat([pooled_f, pooled_p], dim=-1).div_(total))


class DilatedResidualBlock(nn.Module):
    """Two local feature aggregation units with a residual shortcut (RandLA-Net)."""

    def __init__(self, c_in: int, d_out: int) -> None:
        super().__init__()
        half = d_out // 2
        self.mlp1 = SharedMLP(c_in, half)
        self.pos1 = SharedMLP(10, half)
        self.att1 = AttentivePooling(2 * half, half)
        self.pos2 = SharedMLP(half, half)
        self.att2 = AttentivePooling(2 * half, d_out)
        self.mlp2 = SharedMLP(d_out, 2 * d_out, act=False)
        self.shortcut = SharedMLP(c_in, 2 * d_out, act=False)
        self.act = nn.LeakyReLU(0.2)

    def forward(self, feat: torch.Tensor, xyz: torch.Tensor, neigh: torch.Tensor) -> torch.Tensor:
        if not torch.is_grad_enabled():
            return self._infer(feat, xyz, neigh)
        k = neigh.shape[-1]
        n_xyz = gather_neighbors(xyz, neigh)
        centre = xyz.unsqueeze(2).expand(-1, -1, k, -1)
        rel = centre - n_xyz
        dist = rel.norm(dim=-1, keepdim=True)
        pos = self.pos1(torch.cat([dist, rel, centre, n_xyz], dim=-1))
        f = self.mlp1(feat)
        f = self.att1(torch.cat([gather_neighbors(f, neigh), pos], dim=-1))
        pos = self.pos2(pos)
        f = self.att2(torch.cat([gather_neighbors(f, neigh), pos], dim=-1))
        return self.act(self.mlp2(f) + self.shortcut(feat))

    def _infer(self, feat: torch.Tensor, xyz: torch.Tensor, neigh: torch.Tensor) -> torch.Tensor:
        """:meth:`forward` without autograd, reordered so that no (B,N,K,·) concatenation is
        built: the position encoding's linear layer on ``[dist, rel, centre, neighbour]`` is
        ``dist w_d + centre (W_r + W_c) + neighbour (W_n - W_r) + b`` (``rel = centre -
        neighbour``), whose last two terms are per point; the attention is split likewise
        (:meth:`AttentivePooling.pool_gathered`)."""
        w = self.pos1.linear.weight  # (half, 10): columns dist | rel | centre | neighbour
        b = self.pos1.linear.bias
        per_centre = xyz @ (w[:, 1:4] + w[:, 4:7]).t().to(xyz.dtype)
        if b is not None:
            per_centre = per_centre + b.to(per_centre.dtype)
        per_neighbour = xyz @ (w[:, 7:10] - w[:, 1:4]).t().to(xyz.dtype)
        rel = xyz.unsqueeze(2) - gather_neighbors(xyz, neigh)
        dist = rel.norm(dim=-1, keepdim=True)
        pre = gather_neighbors(per_neighbour, neigh).add_(per_centre.unsqueeze(2))
        pre = pre.to(torch.promote_types(pre.dtype, dist.dtype))
        pre.addcmul_(dist.to(pre.dtype), w[:, 0].to(pre.dtype))
        pos = self.pos1.finish(pre)
        f = self.att1.pool_gathered(self.mlp1(feat), neigh, pos)
        pos = self.pos2(pos)
        f = self.att2.pool_gathered(f, neigh, pos, reuse_pos=True)
        return self.act(self.mlp2(f) + self.shortcut(feat))


class PerClassLinear(nn.Module):
    """One linear layer per class; each row only goes through its own class's layer."""

    def __init__(self, num_classes: int, c_in: int, c_out: int) -> None:
        super().__init__()
        bound = 1.0 / np.sqrt(c_in)
        self.weight = nn.Parameter(torch.empty(num_classes, c_out, c_in).uniform_(-bound, bound))
        self.bias = nn.Parameter(torch.zeros(num_classes, c_out))

    def forward(self, x: torch.Tensor, cls: torch.Tensor) -> torch.Tensor:
        """``x`` (M, c_in), ``cls`` (M,) in [0, num_classes) -> (M, c_out)."""
        if x.shape[0] == 0:
            return x.new_zeros(0, self.weight.shape[1]) + 0.0 * self.weight.sum()
        order = torch.argsort(cls)
        sorted_cls = cls[order]
        classes, counts = torch.unique_consecutive(sorted_cls, return_counts=True)
        chunks = torch.split(x[order], counts.tolist())
        outs = [
            torch.nn.functional.linear(chunk, self.weight[c], self.bias[c])
            for chunk, c in zip(chunks, classes.tolist(), strict=True)
        ]
        out = torch.cat(outs, dim=0)
        inverse = torch.empty_like(order)
        inverse[order] = torch.arange(len(order), device=order.device)
        return out[inverse]


def _head(c_in: int, hidden: int, c_out: int, dropout: float) -> nn.Sequential:
    return nn.Sequential(
        SharedMLP(c_in, hidden),
        SharedMLP(hidden, hidden // 2),
        nn.Dropout(dropout),
        nn.Linear(hidden // 2, c_out),
    )


@dataclass
class NetOutput:
    """Raw network outputs for a batch (normalised units, channel-last)."""

    sem_logits: torch.Tensor
    """(B, N, num_classes)"""
    offsets: torch.Tensor
    """(B, N, 3) point -> part box centre, in normalised units"""
    npcs_logits: torch.Tensor
    """(M, 3, bins) for the selected points"""
    npcs_index: torch.Tensor
    """(M,) flat index ``b * N + n`` of each selected point"""
    npcs_class: torch.Tensor
    """(M,) part class 1..9 each selected point was gathered by"""
    extras: dict[str, torch.Tensor] = field(default_factory=dict)


class _HeadsForward(nn.Module):
    """The forward pass shared by :class:`YoeoNet` and :class:`SeparateHeadNets`: the
    subclass gives ``config``, ``dense`` (trunk features, semantic logits, offsets) and
    ``_npcs_output`` (the NPCS of the selected points from trunk features)."""

    config: ModelConfig

    def forward(
        self,
        features: torch.Tensor,
        xyz: tuple[torch.Tensor, ...],
        neighbors: tuple[torch.Tensor, ...],
        pool: tuple[torch.Tensor, ...],
        up: tuple[torch.Tensor, ...],
        npcs_class: torch.Tensor | None = None,
        class_bias: torch.Tensor | None = None,
    ) -> NetOutput:
        """Run the network on a batch.

        ``features`` (B,N,d_in): normalised xyz (+ colours); the pyramid tensors as in
        :mod:`yoeo_robot.perception.neighbors`, built on the normalised xyz.
        ``npcs_class`` (B,N) long: the class (1..9) each point's NPCS is gathered by, 0 to
        skip the point; ``None`` gathers by the predicted class.
        ``class_bias`` (num_classes,): log-odds added to the semantic logits (returned
        with them) before the predicted class is taken: a prior on which classes the
        object holds (inference only).
        """
        trunk, sem_logits, offsets = self.dense(features, xyz, neighbors, pool, up)
        if class_bias is not None:
            sem_logits = sem_logits + class_bias.to(sem_logits.dtype)
        if npcs_class is None:
            npcs_class = sem_logits.argmax(dim=-1)
        flat_cls = npcs_class.reshape(-1)
        index = torch.nonzero(flat_cls > 0).squeeze(1)
        cls = flat_cls[index]
        picked = trunk.reshape(-1, trunk.shape[-1]).index_select(0, index)
        if picked.device.type == "cpu" and torch.is_autocast_enabled("cpu"):
            # the NPCS rows vary in number from cloud to cloud (the per-class layers run on
            # varying shapes) and their 100-bin logits are decoded by arg-max: this part is
            # kept float32 on the CPU rather than cast per cloud (not timed on its own)
            with torch.autocast("cpu", enabled=False):
                return self._npcs_output(sem_logits, offsets, picked.float(), index, cls)
        return self._npcs_output(sem_logits, offsets, picked, index, cls)

    def pyramid_forward(
        self,
        features: torch.Tensor,
        pyramid: Pyramid,
        npcs_class: torch.Tensor | None = None,
        class_bias: torch.Tensor | None = None,
    ) -> NetOutput:
        """:meth:`forward` with the indices taken from a :class:`Pyramid`."""
        return self(
            features,
            pyramid.xyz,
            pyramid.neighbors,
            pyramid.pool,
            pyramid.up,
            npcs_class,
            class_bias,
        )


class YoeoNet(_HeadsForward):
    """RandLA-Net backbone + semantic, offset and per-class NPCS heads."""

    def __init__(self, config: ModelConfig | None = None) -> None:
        super().__init__()
        self.config = config or ModelConfig()
        cfg = self.config
        if len(cfg.d_out) != len(cfg.ratios):
            raise ValueError(f"d_out {cfg.d_out} and ratios {cfg.ratios} differ in length")
        self.fc0 = SharedMLP(cfg.d_in, 8)
        self.encoder = nn.ModuleList()
        channels = [8]
        c_in = 8
        for d in cfg.d_out:
            self.encoder.append(DilatedResidualBlock(c_in, d))
            c_in = 2 * d
            channels.append(c_in)
        # skip features: the first block's output at full resolution, then every pooled level
        skips = [channels[1], *channels[1:]]
        self.bottleneck = SharedMLP(c_in, c_in)
        self.decoder = nn.ModuleList()
        for skip in reversed(skips[:-1]):
            self.decoder.append(SharedMLP(skip + c_in, skip))
            c_in = skip
        self.trunk_channels = c_in
        self.semantic_head = _head(c_in, cfg.head_hidden, cfg.num_classes, cfg.dropout)
        self.offset_head = _head(c_in, cfg.head_hidden, 3, cfg.dropout)
        self.npcs_trunk = nn.Sequential(
            SharedMLP(c_in, cfg.npcs_hidden),
            SharedMLP(cfg.npcs_hidden, cfg.npcs_hidden),
            nn.Dropout(cfg.dropout),
        )
        self.npcs_head = PerClassLinear(cfg.num_part_classes, cfg.npcs_hidden, 3 * cfg.npcs_bins)

    def head_modules(self, head: str) -> list[nn.Module]:
        """The modules that belong to one head (``semantic``, ``offset`` or ``npcs``)."""
        return {
            "semantic": [self.semantic_head],
            "offset": [self.offset_head],
            "npcs": [self.npcs_trunk, self.npcs_head],
        }[head]

    def backbone(
        self,
        features: torch.Tensor,
        xyz: tuple[torch.Tensor, ...],
        neighbors: tuple[torch.Tensor, ...],
        pool: tuple[torch.Tensor, ...],
        up: tuple[torch.Tensor, ...],
    ) -> torch.Tensor:
        """Per-point trunk features (B, N, 64) of the RandLA-Net encoder-decoder."""
        f = self.fc0(features)
        skips = []
        for level, block in enumerate(self.encoder):
            f = block(f, xyz[level], neighbors[level])
            if level == 0:
                skips.append(f)
            pooled = gather_neighbors(f, pool[level])
            # amax: the same values without the arg-max indices (which backward needs)
            f = pooled.max(dim=2).values if torch.is_grad_enabled() else pooled.amax(dim=2)
            skips.append(f)
        f = self.bottleneck(f)
        for j, layer in enumerate(self.decoder):
            level = len(self.encoder) - 1 - j
            upsampled = gather_neighbors(f, up[level].unsqueeze(-1)).squeeze(2)
            f = layer(torch.cat([skips[-j - 2], upsampled], dim=-1))
        return f

    def dense(
        self,
        features: torch.Tensor,
        xyz: tuple[torch.Tensor, ...],
        neighbors: tuple[torch.Tensor, ...],
        pool: tuple[torch.Tensor, ...],
        up: tuple[torch.Tensor, ...],
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """The part of :meth:`forward` whose shapes depend only on the point count: trunk
        features (B,N,64), semantic logits (B,N,num_classes) and offsets (B,N,3)."""
        trunk = self.backbone(features, xyz, neighbors, pool, up)
        return trunk, self.semantic_head(trunk), self.offset_head(trunk)

    def _npcs_output(
        self,
        sem_logits: torch.Tensor,
        offsets: torch.Tensor,
        picked: torch.Tensor,
        index: torch.Tensor,
        cls: torch.Tensor,
    ) -> NetOutput:
        if len(index) == 0:
            # keep every NPCS parameter in the graph so distributed gradients stay in step
            touch = sum(p.sum() for p in self.npcs_trunk.parameters()) * 0.0
            npcs_feat = picked.new_zeros(0, self.config.npcs_hidden) + touch
        elif self.training and len(index) == 1:
            # batch norm cannot train on one row: use its running statistics for it
            npcs_feat = _eval_forward(self.npcs_trunk, picked)
        else:
            npcs_feat = self.npcs_trunk(picked)
        logits = self.npcs_head(npcs_feat, cls - 1)
        bins = self.config.npcs_bins
        return NetOutput(
            sem_logits=sem_logits,
            offsets=offsets,
            npcs_logits=logits.reshape(-1, 3, bins),
            npcs_index=index,
            npcs_class=cls,
        )


class NetworkMismatch(ValueError):
    """One of :class:`SeparateHeadNets`' networks does not fit the semantic one."""

    def __init__(self, head: str, message: str) -> None:
        super().__init__(message)
        self.head = head


class SeparateHeadNets(_HeadsForward):
    """Three networks used as one, each for the head it was trained for: the individual
    training of the paper's ablation (``train --heads semantic`` / ``offset`` / ``npcs``).

    Each runs its own backbone on the same input and pyramid: the semantic network gives
    the classes (which also pick each point's NPCS layer), the offset network the offsets,
    the NPCS network the NPCS. Three backbones: about three times the joint network's
    time and parameters.
    """

    def __init__(self, nets: dict[str, YoeoNet]) -> None:
        super().__init__()
        missing = [h for h in HEADS if h not in nets]
        if missing:
            raise ValueError(f"no network for the {', '.join(missing)} head(s)")
        self.nets = nn.ModuleDict({h: nets[h] for h in HEADS})
        self.config = nets["semantic"].config
        for head in HEADS[1:]:
            other = nets[head].config
            for key in ("d_in", "num_classes", "npcs_bins", "k", "ratios"):
                if getattr(other, key) != getattr(self.config, key):
                    raise NetworkMismatch(
                        head,
                        f"the {head} network's {key} {getattr(other, key)!r} differs from "
                        f"the semantic network's {getattr(self.config, key)!r}",
                    )

    def dense(
        self,
        features: torch.Tensor,
        xyz: tuple[torch.Tensor, ...],
        neighbors: tuple[torch.Tensor, ...],
        pool: tuple[torch.Tensor, ...],
        up: tuple[torch.Tensor, ...],
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """The NPCS network's trunk features, the semantic logits and the offsets."""
        nets = self.nets
        sem_logits = nets["semantic"].semantic_head(
            nets["semantic"].backbone(features, xyz, neighbors, pool, up)
        )
        offsets = nets["offset"].offset_head(
            nets["offset"].backbone(features, xyz, neighbors, pool, up)
        )
        trunk = nets["npcs"].backbone(features, xyz, neighbors, pool, up)
        return trunk, sem_logits, offsets

    def _npcs_output(
        self,
        sem_logits: torch.Tensor,
        offsets: torch.Tensor,
        picked: torch.Tensor,
        index: torch.Tensor,
        cls: torch.Tensor,
    ) -> NetOutput:
        return self.nets["npcs"]._npcs_output(sem_logits, offsets, picked, index, cls)


@torch.no_grad()
def fuse_batchnorm(model: nn.Module) -> nn.Module:
    """Fold every batch norm of ``model``'s shared MLPs into its linear layer, in place.

    For inference only (the folded model uses the running statistics); it removes one pass
    over every per-point and per-neighbour tensor. Returns ``model`` in eval mode.
    """
    model.eval()
    for module in model.modules():
        if isinstance(module, SharedMLP) and module.bn is not None:
            bn = module.bn
            factor = bn.weight / torch.sqrt(bn.running_var + bn.eps)
            fused = nn.Linear(module.linear.in_features, module.linear.out_features, bias=True)
            fused.weight.copy_(module.linear.weight * factor[:, None])
            bias = module.linear.bias if module.linear.bias is not None else 0.0
            fused.bias.copy_((bias - bn.running_mean) * factor + bn.bias)
            fused.to(module.linear.weight.device)
            module.linear = fused
            module.bn = None
    return model


def _eval_forward(module: nn.Module, x: torch.Tensor) -> torch.Tensor:
    was_training = module.training
    module.eval()
    try:
        return module(x)
    finally:
        module.train(was_training)


def count_parameters(model: nn.Module, prefix: str | None = None) -> int:
    """Number of parameters of ``model`` (of its sub-module ``prefix`` if given)."""
    target = model.get_submodule(prefix) if prefix else model
    return int(sum(p.numel() for p in target.parameters()))
