"""Synthetic datasets: many objects, several views each, split by object, sharded, indexed.

Layout: ``DIR/<split>/<category>_<objectidx>_<view>.npz`` and ``DIR/index.json`` (or
``DIR/index.shard-K-of-N.json`` for shard K of N; :func:`merge_shard_indexes` joins them).

Determinism: object i draws from ``default_rng([seed, i, 0])`` and its view j from
``default_rng([seed, i, j + 1])``, so a file depends on (seed, i, j) and the generation
parameters only: not on the worker count, the shard or the order of work. Files are
written byte-reproducibly (:func:`yoeo_robot.scene.write_scene`) and the index holds no times.
Splits are disjoint by object: a hash of (seed, i) sends 80% of the objects to ``train``,
10% to ``val`` and 10% to ``test``.

Breadth (:class:`SynthConfig`): the ``wide`` object variety with wider camera poses and
one view in eight without a table (seen from below as well), the ``mix`` of the two sensor
models, and an arm-like occluder in a quarter of the views are the defaults. The draws
they add come from a third generator per view, ``default_rng([seed, i, j + 1, 1])``, so
``variety="classic", sensor="classic", occluder=0`` makes exactly the data the shipped
checkpoint was trained on (the same files as before these options existed).
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from yoeo_robot import __version__
from yoeo_robot.camera import CameraIntrinsics
from yoeo_robot.errors import InputError
from yoeo_robot.parts import CLASS_NAMES
from yoeo_robot.scene import FORMAT_VERSION, write_scene
from yoeo_robot.synth.noise import SENSORS, DepthNoise, StereoNoise
from yoeo_robot.synth.objects import (
    CATEGORIES,
    CATEGORY_CLASSES,
    VARIETIES,
    categories_with,
    generate_object,
)
from yoeo_robot.synth.render import GENERATOR, EmptyView, render_view, sample_camera_pose
from yoeo_robot.synth.sampling import SAMPLING_METHODS

__all__ = [
    "SPLITS",
    "DatasetResult",
    "SynthConfig",
    "add_split",
    "build_index",
    "empty_split",
    "generate_dataset",
    "index_name",
    "merge_shard_indexes",
    "object_category",
    "object_split",
    "parse_shard",
    "plan_objects",
    "write_merged_index",
]

SPLITS = ("train", "val", "test")

WIDE_CAMERA: dict[str, Any] = {
    "distance_m": (0.4, 2.0),
    "azimuth_deg": (-85.0, 85.0),
    "elevation_deg": (0.0, 70.0),
    "roll_deg": 8.0,
    "far_fit": 3.0,
}
"""Camera pose ranges of the wide variety (classic: 0.5-1.5 m, +-75 deg, 10-60 deg, 3 deg;
no farther than 3 times the distance at which the object fills the view)."""
NO_TABLE_ELEVATION_DEG = (-25.0, 70.0)
"""Elevation range of a wide view without a table (a wall cabinet is seen from below too)."""
NO_TABLE_PROBABILITY = 0.125
VIEW_ATTEMPTS = 4
"""Draws of a view before an empty one (no depth near the object) stops the dataset."""


@dataclass(frozen=True)
class SynthConfig:
    """Everything that determines a dataset's files (not how fast they are made).

    ``shard`` is (K, N): this run makes the objects i with i % N == K (0 <= K < N).
    ``classes`` restricts the objects to categories that contain at least one of them.
    ``closed`` is the probability that a door, drawer, lid or button is closed in a view
    (None: each part's own, mostly 0.35); a robot usually meets its drawers closed.
    ``variety`` is the object variety (:data:`~yoeo_robot.synth.objects.VARIETIES`; the
    wide one also widens the camera poses and leaves the table out of one view in eight);
    ``sensor`` the depth sensor (:data:`~yoeo_robot.synth.noise.SENSORS`): ``classic``
    uses ``noise``, ``stereo`` uses ``stereo``, ``mix`` either at even odds per view;
    ``occluder`` the probability of an arm-like occluder in front of the object per view.
    """

    objects: int
    views: int
    seed: int = 0
    classes: tuple[int, ...] | None = None
    n_points: int = 16384
    sampling: str = "fps"
    shard: tuple[int, int] = (0, 1)
    intrinsics: CameraIntrinsics = field(default_factory=CameraIntrinsics)
    noise: DepthNoise = field(default_factory=DepthNoise)
    table: bool = True
    distractors: int = 2
    crop_margin_m: float | None = 0.05
    closed: float | None = None
    variety: str = "wide"
    sensor: str = "mix"
    stereo: StereoNoise = field(default_factory=StereoNoise)
    occluder: float = 0.25

    @property
    def classic(self) -> bool:
        """True when these settings make the data the shipped checkpoint was trained on."""
        return self.variety == "classic" and self.sensor == "classic" and self.occluder == 0

    def __post_init__(self) -> None:
        if self.objects < 1:
            raise InputError(f"must be >= 1, got {self.objects}", key="objects")
        if self.views < 1:
            raise InputError(f"must be >= 1, got {self.views}", key="views")
        if self.n_points < 1:
            raise InputError(f"must be >= 1, got {self.n_points}", key="points")
        if self.sampling not in SAMPLING_METHODS:
            raise InputError(
                f"unknown sampling {self.sampling!r} (valid: {', '.join(SAMPLING_METHODS)})",
                key="sampling",
            )
        k, n = self.shard
        if not (n >= 1 and 0 <= k < n):
            raise InputError(f"shard {k}/{n} is not K/N with 0 <= K < N", key="shard")
        if self.classes is not None:
            bad = [c for c in self.classes if c not in CLASS_NAMES or c == 0]
            if bad or not self.classes:
                raise InputError(f"unknown class ids {bad} (valid 1-9)", key="classes")
        if self.distractors < 0:
            raise InputError(f"must be >= 0, got {self.distractors}", key="distractors")
        if self.closed is not None and not 0.0 <= self.closed <= 1.0:
            raise InputError(f"must be in [0, 1], got {self.closed}", key="closed")
        if self.variety not in VARIETIES:
            raise InputError(
                f"unknown variety {self.variety!r} (valid: {', '.join(VARIETIES)})", key="variety"
            )
        if self.sensor not in SENSORS:
            raise InputError(
                f"unknown sensor {self.sensor!r} (valid: {', '.join(SENSORS)})", key="sensor"
            )
        if not 0.0 <= self.occluder <= 1.0:
            raise InputError(f"must be in [0, 1], got {self.occluder}", key="occluder")

    def parameters(self) -> dict[str, Any]:
        """The JSON record of this configuration written into the index."""
        return (
            {
                "objects": self.objects,
                "views": self.views,
                "seed": self.seed,
                "classes": None
                if self.classes is None
                else [CLASS_NAMES[c] for c in sorted(self.classes)],
                "points": self.n_points,
                "sampling": self.sampling,
                "shard": None if self.shard[1] == 1 else f"{self.shard[0]}/{self.shard[1]}",
                "intrinsics": {
                    "width": self.intrinsics.width,
                    "height": self.intrinsics.height,
                    "fx": self.intrinsics.fx,
                    "fy": self.intrinsics.fy,
                    "cx": self.intrinsics.cx,
                    "cy": self.intrinsics.cy,
                },
                "noise": self.noise.to_dict(),
                "table": self.table,
                "distractors": self.distractors,
                "crop_margin_m": self.crop_margin_m,
            }
            | ({} if self.closed is None else {"closed": self.closed})
            | self._breadth()
        )

    def _breadth(self) -> dict[str, Any]:
        # left out at the classic values, so a classic index reads as it always did
        out: dict[str, Any] = {}
        if self.variety != "classic":
            out["variety"] = self.variety
        if self.sensor != "classic":
            out["sensor"] = self.sensor
            out["stereo"] = self.stereo.to_dict()
        if self.occluder:
            out["occluder"] = self.occluder
        return out


def parse_shard(text: str | None) -> tuple[int, int]:
    """``"K/N"`` -> (K, N) with 0 <= K < N; None -> (0, 1). Raises InputError otherwise."""
    if text is None or text == "":
        return (0, 1)
    try:
        k_text, n_text = text.split("/")
        k, n = int(k_text), int(n_text)
    except ValueError:
        raise InputError(f"{text!r} is not K/N (e.g. 0/4)", key="--shard") from None
    if not (n >= 1 and 0 <= k < n):
        raise InputError(f"{text!r}: need 0 <= K < N (shards are numbered from 0)", key="--shard")
    return (k, n)


def index_name(shard: tuple[int, int]) -> str:
    """``index.json`` for a whole dataset, ``index.shard-K-of-N.json`` for one shard."""
    k, n = shard
    return "index.json" if n == 1 else f"index.shard-{k}-of-{n}.json"


def object_split(seed: int, index: int) -> str:
    """The split of object ``index`` of the dataset with ``seed`` (80/10/10 by hash)."""
    digest = hashlib.sha256(f"yoeo-synth:{seed}:{index}".encode()).digest()
    bucket = int.from_bytes(digest[:8], "big") % 100
    return "train" if bucket < 80 else ("val" if bucket < 90 else "test")


def object_category(
    seed: int, index: int, classes: Sequence[int] | None
) -> tuple[str, int | None, np.random.Generator]:
    """(category, required class or None, the object's generator) for object ``index``."""
    rng = np.random.default_rng([seed, index, 0])
    if classes:
        pool = categories_with(set(classes))
        category = pool[int(rng.integers(len(pool)))]
        options = sorted(set(classes) & CATEGORY_CLASSES[category])
        require: int | None = int(options[int(rng.integers(len(options)))])
    else:
        category = CATEGORIES[int(rng.integers(len(CATEGORIES)))]
        require = None
    return category, require, rng


def plan_objects(config: SynthConfig) -> list[int]:
    """Indices of the objects this configuration's shard makes."""
    k, n = config.shard
    return [i for i in range(config.objects) if i % n == k]


def empty_split() -> dict[str, Any]:
    """The statistics of an empty split: counts of objects, views, points, parts per class."""
    return {
        "objects": 0,
        "views": 0,
        "points": 0,
        "classes": {CLASS_NAMES[c]: {"parts": 0, "points": 0, "views": 0} for c in range(1, 10)},
        "categories": {},
    }


@dataclass(frozen=True)
class _ObjectResult:
    index: int
    split: str
    category: str
    files: tuple[str, ...]
    stats: dict[str, Any]


def _make_object(config: SynthConfig, out_dir: Path, index: int, threads: int) -> _ObjectResult:
    category, require, rng = object_category(config.seed, index, config.classes)
    obj = generate_object(category, rng, require_class=require, variety=config.variety)
    split = object_split(config.seed, index)
    stats = empty_split()
    stats["objects"] = 1
    stats["categories"] = {category: config.views}
    files = []
    for view in range(config.views):
        view_rng = np.random.default_rng([config.seed, index, view + 1])
        breadth_rng = np.random.default_rng([config.seed, index, view + 1, 1])
        wide = config.variety == "wide"
        table = config.table and not (wide and breadth_rng.random() < NO_TABLE_PROBABILITY)
        stereo = config.sensor == "stereo" or (
            config.sensor == "mix" and breadth_rng.random() < 0.5
        )
        occluder = config.occluder > 0 and breadth_rng.random() < config.occluder
        camera: dict[str, Any] = dict(WIDE_CAMERA) if wide else {}
        if wide and not table:
            camera["elevation_deg"] = NO_TABLE_ELEVATION_DEG
        for attempt in range(VIEW_ATTEMPTS):
            if attempt:
                # an empty view (the camera looked past the object): draw the view again
                view_rng = np.random.default_rng([config.seed, index, view + 1, 100 + attempt])
            try:
                scene = _render_one(
                    config,
                    obj,
                    (index, view, split, category, require),
                    camera,
                    view_rng,
                    table=table,
                    stereo=stereo,
                    occluder=occluder,
                    threads=threads,
                )
                break
            except EmptyView:
                if attempt == VIEW_ATTEMPTS - 1:
                    raise
        rel = f"{split}/{category}_{index:05d}_{view:02d}.npz"
        write_scene(out_dir / rel, scene)
        files.append(rel)
        stats["views"] += 1
        stats["points"] += scene.num_points
        for k in range(scene.num_parts):
            n_k = int(np.count_nonzero(scene.instance == k))
            if n_k:
                entry = stats["classes"][CLASS_NAMES[int(scene.part_class[k])]]
                entry["parts"] += 1
                entry["points"] += n_k
        for cid in set(
            int(c) for c in scene.part_class[np.unique(scene.instance[scene.instance >= 0])]
        ):
            stats["classes"][CLASS_NAMES[cid]]["views"] += 1
    return _ObjectResult(index, split, category, tuple(files), stats)


def _render_one(
    config: SynthConfig,
    obj: Any,
    which: tuple[int, int, str, str, Any],
    camera: dict[str, Any],
    view_rng: np.random.Generator,
    *,
    table: bool,
    stereo: bool,
    occluder: bool,
    threads: int,
):
    """One view of ``obj`` (``which``: object index, view, split, category, required
    class): joint states, camera pose, render, labelled scene."""
    index, view, split, category, require = which
    obj.sample_joint_states(view_rng, config.closed)
    world_T_camera = sample_camera_pose(obj, view_rng, intrinsics=config.intrinsics, **camera)
    description = obj.describe()
    extra_meta: dict[str, Any] = {}
    if not config.classic:
        extra_meta = {
            "variety": config.variety,
            "sensor": "stereo" if stereo else "classic",
            "table": table,
        }
    scene = render_view(
        obj,
        world_T_camera,
        config.intrinsics,
        view_rng,
        noise=config.stereo if stereo else config.noise,
        table=table,
        distractors=config.distractors if table else 0,
        occluder=occluder,
        n_points=config.n_points,
        sampling=config.sampling,
        crop_margin_m=config.crop_margin_m,
        threads=threads,
        meta={
            "seed": config.seed,
            "object_index": index,
            "view": view,
            "split": split,
            "category": category,
            "required_class": require,
            "parts": [
                {k: p[k] for k in ("name", "class_name", "parent", "limits")}
                for p in description["parts"]
            ],
            "params": description["params"],
            "version": __version__,
            **extra_meta,
        },
    )
    return scene


def _worker(task: tuple[SynthConfig, str, int, int]) -> _ObjectResult:
    config, out_dir, index, threads = task
    return _make_object(config, Path(out_dir), index, threads)


def add_split(total: dict[str, Any], part: dict[str, Any]) -> None:
    """Add the split statistics ``part`` into ``total``."""
    for key in ("objects", "views", "points"):
        total[key] += part[key]
    for name, entry in part["classes"].items():
        for key, value in entry.items():
            total["classes"][name][key] += value
    for cat, value in part["categories"].items():
        total["categories"][cat] = total["categories"].get(cat, 0) + value
    total["categories"] = dict(sorted(total["categories"].items()))


def build_index(
    parameters: dict[str, Any], results: Sequence[Any], generator: str = GENERATOR
) -> dict[str, Any]:
    """The dataset index: ``results`` (each with ``index``, ``split`` and ``stats``) summed
    per split and in total, with the generator and its ``parameters``."""
    splits = {s: empty_split() for s in SPLITS}
    for result in sorted(results, key=lambda r: r.index):
        add_split(splits[result.split], result.stats)
    totals = empty_split()
    for s in SPLITS:
        add_split(totals, splits[s])
    return {
        "generator": generator,
        "version": __version__,
        "format_version": FORMAT_VERSION,
        "parameters": parameters,
        "splits": splits,
        "totals": totals,
    }


@dataclass(frozen=True)
class DatasetResult:
    """What :func:`generate_dataset` made: the index (as written), its path, the files."""

    index: dict[str, Any]
    index_path: Path
    files: tuple[Path, ...]
    seconds: float

    @property
    def views_per_second(self) -> float:
        return self.index["totals"]["views"] / self.seconds if self.seconds > 0 else 0.0


def _run_tasks(
    config: SynthConfig, out_dir: Path, indices: Sequence[int], workers: int
) -> Iterator[_ObjectResult]:
    if workers <= 1 or len(indices) <= 1:
        for i in indices:
            yield _make_object(config, out_dir, i, 0)
        return
    ctx = multiprocessing.get_context("spawn")
    tasks = [(config, str(out_dir), i, 1) for i in indices]
    with ctx.Pool(processes=min(workers, len(indices))) as pool:
        yield from pool.imap(_worker, tasks, chunksize=1)


def generate_dataset(
    config: SynthConfig,
    out_dir: str | Path,
    *,
    workers: int = 1,
    on_object: Callable[[int], None] | None = None,
) -> DatasetResult:
    """Make this configuration's shard of the dataset under ``out_dir`` and its index.

    ``workers`` > 1 renders objects in that many spawned processes; the files do not
    depend on it. ``on_object(views_done)`` is called after each object (progress).
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    indices = plan_objects(config)
    start = time.perf_counter()
    results = []
    for result in _run_tasks(config, out_dir, indices, workers):
        results.append(result)
        if on_object is not None:
            on_object(len(result.files))
    seconds = time.perf_counter() - start
    index = build_index(config.parameters(), results)
    index_path = out_dir / index_name(config.shard)
    index_path.write_text(json.dumps(index, indent=1, sort_keys=True) + "\n")
    files = tuple(out_dir / f for r in sorted(results, key=lambda r: r.index) for f in r.files)
    return DatasetResult(index=index, index_path=index_path, files=files, seconds=seconds)


def merge_shard_indexes(out_dir: str | Path) -> dict[str, Any]:
    """The index of the whole dataset from every ``index.shard-K-of-N.json`` in ``out_dir``.

    All N shards must be present and agree on every parameter but the shard; raises
    :class:`InputError` naming the missing shard or the disagreeing file otherwise. The
    result equals the index an unsharded run writes.
    """
    out_dir = Path(out_dir)
    paths = sorted(out_dir.glob("index.shard-*-of-*.json"))
    if not paths:
        raise InputError("no index.shard-K-of-N.json files to merge", path=out_dir)
    indexes = {}
    for path in paths:
        try:
            data = json.loads(path.read_text())
            k, n = parse_shard(data["parameters"]["shard"])
        except (ValueError, KeyError, TypeError) as exc:
            raise InputError(f"not a shard index ({exc})", path=path) from None
        indexes[(k, n)] = (path, data)
    counts = {n for (_, n) in indexes}
    if len(counts) != 1:
        raise InputError(f"shard indexes of different shard counts {sorted(counts)}", path=out_dir)
    n = counts.pop()
    missing = [k for k in range(n) if (k, n) not in indexes]
    if missing:
        raise InputError(
            f"missing shard(s) {', '.join(f'{k}/{n}' for k in missing)} of {n}", path=out_dir
        )
    first_path, first = indexes[(0, n)]
    reference = {**first["parameters"], "shard": None}
    splits = {s: empty_split() for s in SPLITS}
    for k in range(n):
        path, data = indexes[(k, n)]
        params = {**data["parameters"], "shard": None}
        if params != reference or data.get("version") != first.get("version"):
            raise InputError(f"parameters differ from {first_path.name}", path=path)
        for s in SPLITS:
            add_split(splits[s], data["splits"][s])
    totals = empty_split()
    for s in SPLITS:
        add_split(totals, splits[s])
    return {
        "generator": first["generator"],
        "version": first["version"],
        "format_version": first["format_version"],
        "parameters": reference,
        "splits": splits,
        "totals": totals,
    }


def write_merged_index(out_dir: str | Path) -> Path:
    """Merge the shard indexes in ``out_dir`` into ``out_dir/index.json``; returns its path."""
    out_dir = Path(out_dir)
    index = merge_shard_indexes(out_dir)
    path = out_dir / "index.json"
    path.write_text(json.dumps(index, indent=1, sort_keys=True) + "\n")
    return path
