"""Training samples from a folder of scene files, with augmentation for real sensors.

One sample = ``points`` points of one view. Where a scene has ``object_mask`` (the
segmented object, as the run-time pipeline delivers it) the sample takes object points
plus a small share of background, so the network also learns to reject stray points.

Augmentations, all applied consistently to the labels:

- partial crop: the points on one side of a random plane are removed (occlusion, a
  segmentation that cut the object),
- point dropout: a random share of points is removed before sampling (density change),
- rotation about the camera's up axis (-y in the OpenCV camera frame) through the
  object's centroid, by a small angle; isotropic scaling about the centroid,
- jitter: clipped Gaussian noise on every point (depth noise).

NPCS labels are invariant under these rigid motions and isotropic scaling; offsets are
recomputed from the transformed part centres and the (jittered) points, so they rotate and
scale with the cloud.
"""

from __future__ import annotations

import json
import zipfile
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from yoeo_robot.errors import InputError
from yoeo_robot.geometry import rotation_about
from yoeo_robot.parts import CLASS_NAMES
from yoeo_robot.scene import Scene, find_scene_files, read_scene

__all__ = [
    "AugmentConfig",
    "Batch",
    "Sample",
    "SceneDataset",
    "collate_samples",
    "sample_scene",
    "split_scene_files",
    "summarize_scenes",
]


@dataclass(frozen=True)
class AugmentConfig:
    """Augmentation settings; ``enabled=False`` gives plain sampling (validation)."""

    enabled: bool = True
    max_yaw_rad: float = 0.26
    """Largest rotation about the camera's up axis [rad] (about 15 deg)."""
    scale_range: tuple[float, float] = (0.9, 1.1)
    """Range of the isotropic scale factor."""
    jitter_sigma_m: float = 0.002
    jitter_clip_m: float = 0.006
    dropout_max: float = 0.2
    """Largest share of points dropped before sampling."""
    crop_probability: float = 0.3
    crop_keep_min: float = 0.7
    """A crop keeps at least this share of the object's points."""
    min_part_points: int = 0
    """Each part seen in the scene keeps at least this many of its points in the sample
    (all of them when it has fewer), the rest drawn as before: emphasis for small parts
    (a button is 5-7 of 2048 points drawn uniformly). 0 turns it off. It makes small parts
    denser in training than in uniform inference subsets."""


@dataclass(frozen=True)
class Sample:
    """One training sample in the camera frame [m]."""

    points: np.ndarray  # (P,3) float32
    colors: np.ndarray | None  # (P,3) float32 in [0,1]
    semantic: np.ndarray  # (P,) int64
    instance: np.ndarray  # (P,) int64, -1 off parts
    npcs: np.ndarray  # (P,3) float32
    offsets: np.ndarray  # (P,3) float32, point -> its part's box centre [m], 0 off parts


def _choose(rng: np.random.Generator, index: np.ndarray, count: int) -> np.ndarray:
    if count <= 0 or len(index) == 0:
        return index[:0]
    return rng.choice(index, count, replace=len(index) < count)


def _choose_with_parts(
    rng: np.random.Generator,
    index: np.ndarray,
    instance: np.ndarray,
    count: int,
    augment: AugmentConfig,
) -> np.ndarray:
    """``count`` of ``index`` with at least ``augment.min_part_points`` of every part's."""
    if count <= 0 or len(index) == 0:
        return index[:0]
    must = []
    for k in np.unique(instance[instance >= 0]):
        own = index[instance == k]
        must.append(rng.choice(own, min(len(own), augment.min_part_points), replace=False))
    kept = np.concatenate(must) if must else index[:0]
    if len(kept) >= count:
        return rng.choice(kept, count, replace=False)
    rest = np.setdiff1d(index, kept)
    if len(rest) == 0:
        return np.concatenate([kept, rng.choice(kept, count - len(kept))])
    return np.concatenate([kept, _choose(rng, rest, count - len(kept))])


def sample_scene(
    scene: Scene,
    num_points: int,
    rng: np.random.Generator,
    augment: AugmentConfig | None = None,
    background_fraction: float = 0.05,
) -> Sample:
    """Draw one (optionally augmented) sample of ``num_points`` points from ``scene``."""
    augment = augment or AugmentConfig(enabled=False)
    if scene.object_mask is not None and scene.object_mask.any():
        obj = np.flatnonzero(scene.object_mask)
        bg = np.flatnonzero(~scene.object_mask)
    else:
        obj = np.arange(scene.num_points)
        bg = obj[:0]
    points = scene.points.astype(np.float64)
    centroid = points[obj].mean(axis=0)

    if augment.enabled:
        if rng.random() < augment.crop_probability and len(obj) > 16:
            normal = rng.normal(size=3)
            normal /= np.linalg.norm(normal)
            side = (points[obj] - centroid) @ normal
            cut = np.quantile(side, rng.uniform(augment.crop_keep_min, 1.0))
            obj = obj[side <= cut]
            bg = bg[(points[bg] - centroid) @ normal <= cut] if len(bg) else bg
        if augment.dropout_max > 0:
            keep_share = 1.0 - rng.uniform(0.0, augment.dropout_max)
            obj = obj[rng.random(len(obj)) < keep_share] if len(obj) > 64 else obj
    n_bg = round(background_fraction * num_points) if len(bg) else 0
    if augment.enabled and augment.min_part_points > 0:
        picked = _choose_with_parts(rng, obj, scene.instance[obj], num_points - n_bg, augment)
    else:
        picked = _choose(rng, obj, num_points - n_bg)
    chosen = np.concatenate([picked, _choose(rng, bg, n_bg)])
    chosen = rng.permutation(chosen)

    pts = points[chosen]
    instance = scene.instance[chosen].astype(np.int64)
    centres = scene.part_t.astype(np.float64)
    if augment.enabled:
        R = rotation_about(np.array([0.0, 1.0, 0.0]), rng.uniform(-1, 1) * augment.max_yaw_rad)
        s = rng.uniform(*augment.scale_range)
        pts = (pts - centroid) @ R.T * s + centroid
        centres = (centres - centroid) @ R.T * s + centroid
        noise = rng.normal(scale=augment.jitter_sigma_m, size=pts.shape)
        pts = pts + np.clip(noise, -augment.jitter_clip_m, augment.jitter_clip_m)
    on_part = instance >= 0
    offsets = np.zeros_like(pts)
    offsets[on_part] = centres[instance[on_part]] - pts[on_part]
    colors = None
    if scene.colors is not None:
        colors = scene.colors[chosen].astype(np.float32) / 255.0
    return Sample(
        points=pts.astype(np.float32),
        colors=colors,
        semantic=scene.semantic[chosen].astype(np.int64),
        instance=instance,
        npcs=scene.npcs[chosen].astype(np.float32),
        offsets=offsets.astype(np.float32),
    )


def split_scene_files(
    root: str | Path, val_fraction: float = 0.1, seed: int = 0
) -> tuple[list[Path], list[Path]]:
    """Training and validation scene files of a data folder.

    ``root/train`` and ``root/val`` are used when present (the generator's layout); a
    folder without them is split deterministically, ``val_fraction`` going to validation.
    """
    root = Path(root)
    if (root / "train").is_dir():
        train = find_scene_files(root / "train")
        if (root / "val").is_dir():
            val = find_scene_files(root / "val")
        else:
            train, val = _split(train, val_fraction, seed)
    else:
        train, val = _split(find_scene_files(root), val_fraction, seed)
    if not train:
        raise InputError("no .npz scene files for training found", path=root)
    return train, val


def _split(files: list[Path], val_fraction: float, seed: int) -> tuple[list[Path], list[Path]]:
    if len(files) < 2:
        return files, []
    order = np.random.default_rng(seed).permutation(len(files))
    n_val = max(1, round(len(files) * val_fraction))
    val = sorted(files[i] for i in order[:n_val])
    train = sorted(files[i] for i in order[n_val:])
    return train, val


def summarize_scenes(files: list[Path]) -> dict[str, Any]:
    """Counts for a checkpoint's data summary: files, parts per class, object categories."""
    parts: Counter[str] = Counter()
    categories: Counter[str] = Counter()
    generators: Counter[str] = Counter()
    for path in files:
        try:
            with np.load(path, allow_pickle=False) as data:
                part_class = data["part_class"]
                meta = json.loads(str(data["meta"].item())) if "meta" in data.files else {}
        except (KeyError, ValueError, OSError, zipfile.BadZipFile) as exc:
            raise InputError(f"not a readable scene file ({exc})", path=path) from None
        for cls in part_class.tolist():
            parts[CLASS_NAMES.get(int(cls), str(cls))] += 1
        categories[str(meta.get("category", "unknown"))] += 1
        generators[str(meta.get("generator", "unknown"))] += 1
    return {
        "files": len(files),
        "parts_per_class": dict(sorted(parts.items())),
        "categories": dict(sorted(categories.items())),
        "generators": dict(sorted(generators.items())),
    }


class SceneDataset:
    """Map-style dataset of samples from scene files (a ``torch.utils.data.Dataset``).

    Sample ``i`` of epoch ``e`` is drawn with a generator seeded by ``(seed, e, i)``, so a
    run is reproducible whatever the number of loader workers.
    """

    def __init__(
        self,
        files: list[Path],
        num_points: int = 4096,
        augment: AugmentConfig | None = None,
        background_fraction: float = 0.05,
        seed: int = 0,
        cache: bool = False,
    ) -> None:
        self.files = [Path(f) for f in files]
        self.num_points = int(num_points)
        self.augment = augment or AugmentConfig(enabled=False)
        self.background_fraction = float(background_fraction)
        self.seed = int(seed)
        self.epoch = 0
        self._cache: dict[int, Scene] | None = {} if cache else None

    def __len__(self) -> int:
        return len(self.files)

    def set_epoch(self, epoch: int) -> None:
        self.epoch = int(epoch)

    def scene(self, index: int) -> Scene:
        if self._cache is None:
            return read_scene(self.files[index])
        if index not in self._cache:
            self._cache[index] = read_scene(self.files[index])
        return self._cache[index]

    def __getitem__(self, index: int) -> Sample:
        rng = np.random.default_rng([self.seed, self.epoch, int(index)])
        return sample_scene(
            self.scene(index), self.num_points, rng, self.augment, self.background_fraction
        )


@dataclass(frozen=True)
class Batch:
    """A collated batch: normalised network inputs, pyramid and targets (torch)."""

    features: Any  # (B,N,d_in) float32
    pyramid: Any  # neighbors.Pyramid, or None until built on the training device
    semantic: Any  # (B,N) int64
    instance: Any  # (B,N) int64
    npcs: Any  # (B,N,3) float32
    offsets: Any  # (B,N,3) float32, normalised units (metres / scale)
    centre: Any  # (B,3) float64 [m]
    scale: Any  # (B,) float64 [m]

    def to(self, device: Any) -> Batch:
        return Batch(
            features=self.features.to(device, non_blocking=True),
            pyramid=None if self.pyramid is None else self.pyramid.to(device),
            semantic=self.semantic.to(device, non_blocking=True),
            instance=self.instance.to(device, non_blocking=True),
            npcs=self.npcs.to(device, non_blocking=True),
            offsets=self.offsets.to(device, non_blocking=True),
            centre=self.centre.to(device),
            scale=self.scale.to(device),
        )

    def with_device_pyramid(self, k: int = 16, ratios: tuple[int, ...] = (4, 4, 4, 4)) -> Batch:
        """This batch with its pyramid built where its tensors are (chunked cdist + topk)."""
        from dataclasses import replace

        from yoeo_robot.perception.neighbors import build_pyramid_torch

        if self.pyramid is not None:
            return self
        return replace(self, pyramid=build_pyramid_torch(self.features[..., :3], k, ratios))


def collate_samples(
    samples: list[Sample],
    k: int = 16,
    ratios: tuple[int, ...] = (4, 4, 4, 4),
    use_colors: bool = False,
    seed: int | None = None,
    workers: int = 1,
    with_pyramid: bool = True,
) -> Batch:
    """Normalise every sample, build its neighbour pyramid on the CPU, stack to tensors.

    ``with_pyramid=False`` leaves ``pyramid`` None, for building it on a GPU
    (:meth:`Batch.with_device_pyramid`).
    """
    import torch

    from yoeo_robot.perception.model import normalize_points
    from yoeo_robot.perception.neighbors import build_pyramid_numpy, collate_pyramids

    rng = np.random.default_rng(seed)
    feats, pyramids, centres, scales, offsets = [], [], [], [], []
    for sample in samples:
        xyz, centre, scale = normalize_points(sample.points)
        if with_pyramid:
            pyramids.append(build_pyramid_numpy(xyz, k, ratios, rng, workers=workers))
        if use_colors:
            colors = sample.colors if sample.colors is not None else np.full_like(xyz, 0.5)
            feats.append(np.concatenate([xyz, colors.astype(np.float32)], axis=1))
        else:
            feats.append(xyz)
        centres.append(centre)
        scales.append(scale)
        offsets.append(sample.offsets / scale)
    return Batch(
        features=torch.from_numpy(np.stack(feats)),
        pyramid=collate_pyramids(pyramids) if with_pyramid else None,
        semantic=torch.from_numpy(np.stack([s.semantic for s in samples])),
        instance=torch.from_numpy(np.stack([s.instance for s in samples])),
        npcs=torch.from_numpy(np.stack([s.npcs for s in samples])),
        offsets=torch.from_numpy(np.stack(offsets).astype(np.float32)),
        centre=torch.from_numpy(np.stack(centres)),
        scale=torch.from_numpy(np.asarray(scales, dtype=np.float64)),
    )
