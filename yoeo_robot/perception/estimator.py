"""Points in, part poses out: the trained YOEO network plus post-processing.

``load_estimator(path)`` reads a checkpoint (``None`` = the shipped model) and returns an
:class:`Estimator`; ``Estimator.predict(points)`` runs, for one object cloud in the camera
frame [m]:

1. neighbours: normalisation (centroid, radius) and the neighbour pyramid of every level,
2. network: semantic class, offset and NPCS of every point the network sees (NPCS only
   through the predicted class's layer),
3. clustering and 4. alignment: :func:`yoeo_robot.perception.postprocess.run_postprocess`.

Point counts: the network sees at most ``num_points`` points (by default the count it
was trained with). A larger cloud is randomly subsampled (a fixed seed, so repeated calls
agree); the network's per-point outputs are then propagated to every input point from its
nearest sampled point (that search is timed with the neighbours stage), while clustering
and alignment run on the sampled points, and each part's ``point_index`` lists every
input point whose nearest sampled point belongs to the part. A cloud smaller than the
network's minimum (1024 points) is padded by repeating points; outputs are reported for
the original points only.

Dense inference (``dense=True``): every point of a larger cloud (up to ``max_points``, the
rest then propagated as above) goes through the network, at the density the network was
trained on: the points are split at random into ``ceil(N / num_points)`` subsets of
``num_points`` (the last topped up with points of the others), each normalised on its own,
and all subsets run as one batch. Clustering and alignment then run on every point, with
the post-processing's point counts grown for the denser cloud
(:meth:`~yoeo_robot.perception.postprocess.PostprocessConfig.for_density`). A small part
(a knob, a button, a handle: 1-2 % of an object's points) keeps all its points instead of a
sixth of them. It costs one network pass per subset.

Precision: the network runs in float32, or in bfloat16 (``torch.autocast``: matrix products
and most element-wise work in bfloat16, outputs read back as float32; on the CPU the NPCS
rows stay float32). ``auto``, the default, picks bfloat16 on a GPU that supports it and
float32 on the CPU: on this project's AMX CPU bfloat16 was within 5 % of float32 at 8192
points and slower at 2048 (README, Measured figures), so it is only taken when asked for.

Compilation (``compile=True``, off by default): the dense part of the network (the
encoder-decoder, where nearly all of its time goes, and the semantic and offset heads) is
compiled with ``torch.compile`` (inductor, which needs a C++ compiler on the CPU) and warmed
up at load on a cloud of ``num_points`` points, so the compile (tens of seconds the first
time; the compiled kernels are cached on disk) happens before the first real call. It pays
where the network's point count stays fixed (it is fixed at ``num_points`` for every cloud
at least that large); a new count compiles again once. When compiling fails the estimator
says why in a warning and in :attr:`Estimator.compile_error` and runs uncompiled.

Plausibility: a part whose fitted box is larger than twice the cloud's diameter, or whose
centre lies more than half a diameter outside the cloud's bounding box, is a failed
alignment (typically a handful of points with inconsistent NPCS); it is dropped and
counted in :attr:`Prediction.implausible`.
"""

from __future__ import annotations

import copy
import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from yoeo_robot.errors import InputError
from yoeo_robot.parts import PartEstimate

__all__ = [
    "MIN_INPUT_POINTS",
    "SHIPPED_MODEL",
    "Estimator",
    "Prediction",
    "check_points",
    "load_estimator",
    "load_network",
    "model_paths",
    "resolve_device",
    "resolve_precision",
]

log = logging.getLogger(__name__)

SHIPPED_MODEL = Path(__file__).resolve().parent.parent / "data" / "models" / "yoeo_synth.pt"
MIN_INPUT_POINTS = 64
STAGES = ("neighbours", "network", "clustering", "alignment")


@dataclass(frozen=True)
class Prediction:
    """Per-point outputs for every input point and the parts found (camera frame, m)."""

    parts: list[PartEstimate]
    sem_label: np.ndarray
    """(N,) predicted class id, 0 = not a part"""
    sem_score: np.ndarray
    """(N,) softmax probability of the predicted class"""
    offsets: np.ndarray
    """(N,3) predicted vector point -> part box centre [m]"""
    npcs: np.ndarray
    """(N,3) predicted NPCS in [-0.5, 0.5] (0 on background points)"""
    stages_ms: dict[str, float]
    """Wall-clock time of neighbours, network, clustering, alignment [ms]"""
    network_index: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    """Indices of the input points the network saw"""
    message: str = ""
    """Why ``parts`` is empty, when it is"""
    implausible: int = 0
    """Parts dropped as failed alignments (see the module docstring)"""

    @property
    def total_ms(self) -> float:
        return float(sum(self.stages_ms.values()))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (parts and timings; per-point arrays left out)."""
        counts = np.bincount(self.sem_label, minlength=10).tolist()
        return {
            "parts": [p.to_dict() for p in self.parts],
            "num_points": len(self.sem_label),
            "network_points": len(self.network_index),
            "points_per_class": counts,
            "stages_ms": dict(self.stages_ms),
            "total_ms": self.total_ms,
            "message": self.message,
            "implausible_parts_dropped": self.implausible,
        }


_MALLOC_TUNED = False


def _keep_freed_memory() -> None:
    """Ask glibc to serve large blocks from the heap instead of fresh ``mmap`` pages.

    The network frees and re-allocates many 10-20 MB tensors per call; with glibc's
    default threshold each one is a new mapping whose pages fault in again, which cost
    about a quarter of the CPU network time at 8192 points. Peak memory is unchanged.
    """
    global _MALLOC_TUNED
    if _MALLOC_TUNED:
        return
    _MALLOC_TUNED = True
    try:
        import ctypes

        libc = ctypes.CDLL("libc.so.6")
        m_trim_threshold, m_mmap_threshold = -1, -3
        libc.mallopt(m_mmap_threshold, 1 << 30)
        libc.mallopt(m_trim_threshold, 1 << 30)
    except (OSError, AttributeError):  # not glibc: keep the platform's allocator as it is
        log.debug("mallopt is not available; allocator left unchanged")


def check_points(points: Any, colors: Any = None) -> tuple[np.ndarray, np.ndarray | None]:
    """Validated float64 points (N,3) and float32 colours (N,3) in [0,1] or None.

    Raises :class:`InputError` for a wrong shape, fewer than 64 points, NaN/inf, or a
    cloud whose points are all identical.
    """
    try:
        pts = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"not a numeric array ({exc})", key="points") from None
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InputError(f"expected shape (N, 3), got {pts.shape}", key="points")
    if len(pts) < MIN_INPUT_POINTS:
        raise InputError(
            f"{len(pts)} points is too few (at least {MIN_INPUT_POINTS})", key="points"
        )
    finite = np.isfinite(pts).all(axis=1)
    if not finite.all():
        raise InputError(
            f"{int((~finite).sum())} point(s) have NaN or infinite coordinates", key="points"
        )
    if float(np.ptp(pts, axis=0).max()) < 1e-9:
        raise InputError("all points are identical (no geometry to see)", key="points")
    cols = None
    if colors is not None:
        cols = np.asarray(colors)
        if cols.shape != pts.shape:
            raise InputError(f"expected shape {pts.shape}, got {cols.shape}", key="colors")
        cols = cols.astype(np.float32) / (255.0 if cols.dtype.kind in "iu" else 1.0)
        if not np.isfinite(cols).all():
            raise InputError("contains NaN or infinite values", key="colors")
    return pts, cols


def resolve_device(device: str) -> str:
    """``cpu``, ``cuda``/``cuda:N`` or ``auto`` -> a torch device string."""
    import torch

    name = str(device).strip().lower()
    if name == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if name.startswith("cuda"):
        if not torch.cuda.is_available():
            raise InputError("no CUDA device is available (valid: cpu, auto)", key="device")
        return name
    if name != "cpu":
        raise InputError(f"unknown device {device!r} (valid: cpu, cuda, auto)", key="device")
    return name


PRECISIONS = ("auto", "fp32", "bf16")


def resolve_precision(precision: str, device: str) -> str:
    """``auto``, ``fp32`` or ``bf16`` on a resolved ``device`` -> ``fp32`` or ``bf16``."""
    name = str(precision).strip().lower()
    if name not in PRECISIONS:
        raise InputError(
            f"unknown precision {precision!r} (valid: {', '.join(PRECISIONS)})", key="precision"
        )
    if name != "auto":
        return name
    if device.startswith("cuda"):
        import torch

        return "bf16" if torch.cuda.is_bf16_supported() else "fp32"
    return "fp32"


class Estimator:
    """A loaded YOEO network with its post-processing (see the module docstring)."""

    def __init__(
        self,
        model: Any,
        checkpoint: dict[str, Any] | None = None,
        *,
        device: str = "cpu",
        num_points: int | None = None,
        postprocess: Any = None,
        seed: int = 0,
        path: Path | None = None,
        precision: str = "auto",
        compile: bool = False,
        dense: bool = False,
        max_points: int | None = None,
    ) -> None:
        from yoeo_robot.perception.model import count_parameters, fuse_batchnorm

        self.device = resolve_device(device)
        self.precision = resolve_precision(precision, self.device)
        if self.device == "cpu":
            _keep_freed_memory()
        self.parameters = count_parameters(model)
        # a private copy with its batch norms folded into the linear layers, for speed
        self.model = fuse_batchnorm(copy.deepcopy(model).to(self.device))
        self.config = model.config
        self.checkpoint_info = {
            k: v for k, v in (checkpoint or {}).items() if k not in ("state_dict", "optimizer")
        }
        default_points = int(self.checkpoint_info.get("num_points", 8192))
        self.num_points = int(num_points or default_points)
        self.postprocess = postprocess
        self.dense = bool(dense)
        self.max_points = None if max_points is None else int(max_points)
        self.seed = int(seed)
        self.path = path
        self.compiled = False
        self.compile_error = ""
        if compile:
            self._compile()

    def _compile(self) -> None:
        """Compile the dense part and warm it up (module docstring); on failure stay eager."""
        import torch

        rng = np.random.default_rng(self.seed)
        cloud = rng.normal(size=(max(self.num_points, MIN_INPUT_POINTS), 3))
        cloud = 0.2 * cloud / np.linalg.norm(cloud, axis=1, keepdims=True)  # a 0.2 m sphere
        try:
            self.model.dense = torch.compile(self.model.dense)
            self.predict(cloud)
        except Exception as exc:  # inductor raises many kinds (no compiler, unsupported op)
            del self.model.dense  # back to the eager method
            lines = str(exc).strip().splitlines()
            reason = lines[0] if lines else type(exc).__name__
            self.compile_error = f"{type(exc).__name__}: {reason}"[:300]
            log.warning("torch.compile failed, running uncompiled: %s", self.compile_error)
            return
        self.compiled = True

    @property
    def params_m(self) -> float:
        return self.parameters / 1e6

    def _sync(self) -> None:
        if self.device.startswith("cuda"):
            import torch

            torch.cuda.synchronize()

    def _class_bias(self, class_prior: dict[int, float] | None) -> Any:
        """The (num_classes,) log-odds tensor of ``class_prior`` (None when empty)."""
        if not class_prior:
            return None
        import torch

        bias = torch.zeros(self.config.num_classes, device=self.device)
        for class_id, log_odds in class_prior.items():
            if not 1 <= int(class_id) < self.config.num_classes:
                raise InputError(
                    f"class id {class_id} is not a part class (1..{self.config.num_classes - 1})",
                    key="class_prior",
                )
            if not np.isfinite(log_odds):
                raise InputError(f"log-odds {log_odds} is not finite", key="class_prior")
            bias[int(class_id)] = float(log_odds)
        return bias

    def network_subsets(self, n: int) -> tuple[np.ndarray, list[np.ndarray]]:
        """The points the network sees (sorted indices) and the subsets it sees them in.

        Sparse: one random subset of ``num_points`` (all points when there are no more).
        Dense: up to ``max_points`` points, split at random into ``ceil(M / num_points)``
        subsets of ``num_points``; the last is topped up with points of the others.
        """
        rng = np.random.default_rng(self.seed)
        m = self.num_points
        if n <= m:
            return np.arange(n), [np.arange(n)]
        if not self.dense:
            index = np.sort(rng.choice(n, m, replace=False))
            return index, [index]
        cap = n if self.max_points is None else min(n, max(m, int(self.max_points)))
        index = np.sort(rng.choice(n, cap, replace=False)) if cap < n else np.arange(n)
        count = -(-cap // m)
        order = rng.permutation(index)
        short = count * m - cap
        if short:
            order = np.concatenate([order, rng.choice(order[: cap - (cap % m)], short, False)])
        return index, [np.sort(chunk) for chunk in order.reshape(count, m)]

    def predict(
        self,
        points: Any,
        colors: Any = None,
        class_prior: dict[int, float] | None = None,
        part_mask: Any = None,
    ) -> Prediction:
        """Parts and per-point outputs for one object cloud (N,3) in the camera frame [m].

        ``colors`` (N,3) uint8 or float in [0,1] is used when the model was trained with
        colours (grey otherwise). ``class_prior`` maps class ids (1..9) to log-odds added
        to their semantic logits before the arg-max: what the caller knows the object
        holds (a task names its target class). ``part_mask`` (N,) bool marks the points
        that may belong to a part: the others (the table and anything else around the object
        that the network is shown as context, as in training) are labelled background before
        clustering, so no part is built on them. Raises :class:`InputError` on bad input.
        """
        import torch
        from scipy.spatial import cKDTree

        from yoeo_robot.perception.model import decode_npcs, normalize_points
        from yoeo_robot.perception.neighbors import build_pyramid, pad_to_min_points
        from yoeo_robot.perception.postprocess import PostprocessConfig, run_postprocess

        pts, cols = check_points(points, colors)
        if part_mask is not None:
            part_mask = np.asarray(part_mask, dtype=bool)
            if part_mask.shape != (len(pts),):
                raise InputError(
                    f"part_mask has shape {part_mask.shape}, expected ({len(pts)},)",
                    key="part_mask",
                )
        bias = self._class_bias(class_prior)
        n = len(pts)
        stages = dict.fromkeys(STAGES, 0.0)
        cfg = self.config

        t0 = time.perf_counter()
        net_index, subsets = self.network_subsets(n)
        net_pts = pts[net_index]
        # each subset padded to the network's minimum, then normalised on its own, as in
        # training: rows (B, M) are the input points the network sees, xyz_b their geometry
        rows = np.stack([s[pad_to_min_points(s, cfg.k, cfg.ratios)] for s in subsets])
        normalised = [normalize_points(pts[r]) for r in rows]
        xyz_b = np.stack([xyz for xyz, _, _ in normalised])
        scales = np.array([scale for _, _, scale in normalised])
        pyramid = build_pyramid(xyz_b, cfg.k, cfg.ratios, device=self.device, seed=self.seed)
        if cfg.use_colors:
            c_b = cols[rows] if cols is not None else np.full_like(xyz_b, 0.5)
            features_np = np.concatenate([xyz_b, c_b.astype(np.float32)], axis=2)
        else:
            features_np = xyz_b
        self._sync()
        t1 = time.perf_counter()

        device_type = "cuda" if self.device.startswith("cuda") else "cpu"
        with (
            torch.inference_mode(),
            torch.autocast(device_type, torch.bfloat16, enabled=self.precision == "bf16"),
        ):
            features = torch.from_numpy(features_np).to(self.device)
            out = self.model.pyramid_forward(features, pyramid, class_bias=bias)
            probs = torch.softmax(out.sem_logits.float(), dim=-1)
            score_t, label_t = probs.max(dim=-1)
            npcs_t = torch.zeros(xyz_b.shape[0] * xyz_b.shape[1], 3, device=self.device)
            if out.npcs_index.numel():
                npcs_t[out.npcs_index] = decode_npcs(out.npcs_logits)
            # every point of net_index once: the first row that holds it
            _, first = np.unique(rows.reshape(-1), return_index=True)
            first_t = torch.from_numpy(first).to(self.device)
            label = label_t.reshape(-1)[first_t].cpu().numpy().astype(np.int64)
            score = score_t.reshape(-1)[first_t].cpu().numpy().astype(np.float64)
            offsets = out.offsets.float().reshape(-1, 3)[first_t].cpu().numpy().astype(np.float64)
            offsets *= np.repeat(scales, rows.shape[1])[first][:, None]
            npcs = npcs_t[first_t].cpu().numpy().astype(np.float64)
        self._sync()
        t2 = time.perf_counter()

        raw_label = label
        if part_mask is not None:
            label = np.where(part_mask[net_index], label, 0)
        postprocess = self.postprocess or PostprocessConfig()
        if len(subsets) > 1:
            postprocess = postprocess.for_density(len(net_index) / self.num_points)
        result = run_postprocess(net_pts, label, score, offsets, npcs, postprocess)
        t3 = time.perf_counter()
        nearest = None
        if n > len(net_pts):
            _, nearest = cKDTree(net_pts).query(pts, k=1, workers=-1)
            label_all, score_all = raw_label[nearest], score[nearest]
            if part_mask is not None:
                label_all = np.where(part_mask, label_all, 0)
            offsets_all = offsets[nearest] + (net_pts[nearest] - pts)
            npcs_all = npcs[nearest]
        else:
            label_all, score_all, offsets_all, npcs_all = label, score, offsets, npcs
        parts = []
        lo, hi = net_pts.min(axis=0), net_pts.max(axis=0)
        diameter = float(np.linalg.norm(hi - lo))
        implausible = 0
        for part in result.parts:
            if not _plausible(part, lo, hi, diameter):
                implausible += 1
                continue
            if nearest is not None:
                member = np.zeros(len(net_pts), bool)
                member[part.point_index] = True
                joined = member[nearest]
                if part_mask is not None:
                    joined &= part_mask
                index = np.flatnonzero(joined)
            else:
                index = net_index[part.point_index]
            part.point_index = index
            parts.append(part)
        t4 = time.perf_counter()
        stages["neighbours"] = (t1 - t0 + t4 - t3) * 1e3
        stages["network"] = (t2 - t1) * 1e3
        stages["clustering"] = result.timings.cluster_s * 1e3
        stages["alignment"] = result.timings.align_s * 1e3

        message = ""
        if not parts:
            if not np.any(label > 0):
                message = "no visible part: the network labelled every point as not a part"
            else:
                message = (
                    f"no part found: {int(np.count_nonzero(label > 0))} point(s) were labelled "
                    f"as parts but no cluster survived ({result.dropped} dropped by alignment, "
                    f"{implausible} implausible)"
                )
            log.info(message)
        return Prediction(
            parts=parts,
            sem_label=label_all,
            sem_score=score_all,
            offsets=offsets_all,
            npcs=npcs_all,
            stages_ms=stages,
            network_index=net_index,
            message=message,
            implausible=implausible,
        )


def _plausible(part: PartEstimate, lo: np.ndarray, hi: np.ndarray, diameter: float) -> bool:
    """False for a fitted box far larger than the cloud or centred far outside it."""
    values = np.concatenate([np.ravel(part.t), np.ravel(part.extents), [part.scale]])
    if not np.all(np.isfinite(values)):
        return False
    if part.scale > 2.0 * diameter:
        return False
    margin = 0.5 * diameter
    return bool(np.all(part.t >= lo - margin) and np.all(part.t <= hi + margin))


def model_paths(path: str | Path | list | tuple | None) -> list[Path] | None:
    """``path`` as a list of checkpoint paths: one, or several joined by commas."""
    if path is None:
        return None
    items = path if isinstance(path, (list, tuple)) else str(path).split(",")
    paths = [Path(str(item).strip()) for item in items if str(item).strip()]
    if not paths:
        raise InputError("no checkpoint named", key="--model")
    return paths


def load_network(paths: list[Path]) -> tuple[Any, dict[str, Any]]:
    """The network of one checkpoint trained with every head, or of several that each
    trained some of them (each head from exactly one: the ablation's individual training,
    :class:`~yoeo_robot.perception.model.SeparateHeadNets`), with its checkpoint info.
    Raises :class:`InputError` when a file is bad or a head is missing or given twice."""
    from yoeo_robot.perception.checkpoint import build_model, load_checkpoint
    from yoeo_robot.perception.model import HEADS, NetworkMismatch, SeparateHeadNets

    ckpts = [load_checkpoint(p) for p in paths]
    owner: dict[str, Path] = {}
    for p, ckpt in zip(paths, ckpts, strict=True):
        for head in ckpt["heads"]:
            if head in owner:
                raise InputError(
                    f"the {head} head is in two checkpoints ({owner[head]} and {p}); "
                    "give each head once",
                    path=p,
                    key="heads",
                )
            owner[head] = p
    missing = [h for h in HEADS if h not in owner]
    if missing:
        trained = ", ".join(sorted(owner, key=HEADS.index))
        raise InputError(
            f"the model was trained without the {', '.join(missing)} head(s) "
            f"(trained: {trained}); the estimator needs all of {', '.join(HEADS)}",
            path=paths[0],
            key="heads",
        )
    if len(paths) == 1:
        return build_model(ckpts[0], paths[0]), ckpts[0]
    by_path = {p: build_model(c, p) for p, c in zip(paths, ckpts, strict=True)}
    try:
        model = SeparateHeadNets({h: by_path[owner[h]] for h in HEADS})
    except NetworkMismatch as exc:
        raise InputError(str(exc), path=owner[exc.head], key="model_config") from None
    first = ckpts[paths.index(owner["semantic"])]
    info = {k: v for k, v in first.items() if k not in ("state_dict", "optimizer")}
    info["heads"] = list(HEADS)
    info["networks"] = {h: str(owner[h]) for h in HEADS}
    return model, info


def load_estimator(
    path: str | Path | list | tuple | None = None,
    device: str = "cpu",
    num_points: int | None = None,
    postprocess: Any = None,
    precision: str = "auto",
    compile: bool = False,
    dense: bool = False,
    max_points: int | None = None,
) -> Estimator:
    """An :class:`Estimator` from a checkpoint (``None`` = the shipped ``yoeo_synth.pt``),
    or from one-head checkpoints, one per head, given as a list or joined by commas
    (the individually trained networks of the ablation).

    ``num_points`` overrides the network's point count (default: the training count);
    ``precision`` is ``auto``, ``fp32`` or ``bf16``; ``compile`` compiles the network;
    ``dense`` runs every point (up to ``max_points``) through the network (see the module
    docstring).
    Raises :class:`InputError` when a file is missing, unreadable, or a head is missing.
    """
    paths = model_paths(path)
    if paths is None:
        if not SHIPPED_MODEL.is_file():
            raise InputError(
                "the shipped model is not installed",
                path=SHIPPED_MODEL,
                hint="train one with `yoeo-robot train --data DIR --out model.pt` and pass "
                "its path (--model)",
            )
        paths = [SHIPPED_MODEL]
    dev = resolve_device(device)
    precision = resolve_precision(precision, dev)  # a bad name is reported before the read
    model, ckpt = load_network(paths)
    return Estimator(
        model,
        ckpt,
        device=dev,
        num_points=num_points,
        postprocess=postprocess,
        path=paths[0] if len(paths) == 1 else None,
        precision=precision,
        compile=compile,
        dense=dense,
        max_points=max_points,
    )
