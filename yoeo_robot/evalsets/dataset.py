"""Evaluation datasets: scene files in split folders and their ``index.json``.

The layout is that of ``yoeo-robot synth`` (``<out>/<split>/<category>_<object>_<view>.npz``
and ``<out>/index.json`` with ``generator``, ``version``, ``format_version``,
``parameters``, ``splits`` and ``totals``), so ``yoeo-robot eval --data <out>/test`` and
every reader of a synth index work on it. The splits differ: half of the objects go to
``val`` and half to ``test`` by a hash of (seed, object); ``train`` is always empty,
because this family is never trained on.

Every file depends only on (seed, object index, view): the same configuration gives the
same bytes, with any number of workers.
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from yoeo_robot import __version__
from yoeo_robot.errors import InputError, UsageError
from yoeo_robot.evalsets.assembly import sample_states
from yoeo_robot.evalsets.mujoco_objects import (
    MUJOCO_OBJECTS,
    SOURCES,
    build_mujoco_object,
    check_source,
)
from yoeo_robot.evalsets.objects import CATEGORIES, WALL_MOUNTED, build_object
from yoeo_robot.evalsets.sensor import STEREO_INTRINSICS, StereoSensor
from yoeo_robot.evalsets.views import GENERATOR, render_eval_view
from yoeo_robot.parts import CLASS_NAMES
from yoeo_robot.scene import write_scene
from yoeo_robot.synth.dataset import SPLITS, build_index, empty_split

__all__ = [
    "OBJECT_SOURCES",
    "SPLITS",
    "EvalSetConfig",
    "EvalSetResult",
    "build_any",
    "generate_evalset",
    "object_category",
    "object_split",
]


OBJECT_SOURCES: tuple[str, ...] = ("procedural", *SOURCES)
"""Where objects come from: this family's own builders (``procedural``) or the MuJoCo
models of an optional package (:data:`.mujoco_objects.SOURCES`)."""


@dataclass(frozen=True)
class EvalSetConfig:
    """Everything that determines an evaluation dataset's files.

    ``objects`` objects (categories in turn, so every category gets its share), ``views``
    views of each at fresh joint states and camera poses, ``n_points`` points per view;
    ``sources`` (:data:`OBJECT_SOURCES`) say whose objects make the categories.
    A MuJoCo source whose package is missing raises
    :class:`~yoeo_robot.evalsets.mujoco_geoms.MissingModelPackage`.
    """

    objects: int
    views: int
    seed: int = 0
    n_points: int = 16384
    sensor: StereoSensor = field(default_factory=StereoSensor)
    sources: tuple[str, ...] = ("procedural",)

    def __post_init__(self) -> None:
        for name in ("objects", "views", "n_points"):
            if getattr(self, name) < 1:
                raise InputError(f"must be >= 1, got {getattr(self, name)}", key=name)
        if not self.sources or len(set(self.sources)) != len(self.sources):
            raise UsageError(f"--sources needs distinct sources, got {list(self.sources)}")
        for source in self.sources:
            if source != "procedural":
                check_source(source)

    @property
    def categories(self) -> tuple[str, ...]:
        """The categories taken in turn: each source's, in the order of ``sources``."""
        out: list[str] = []
        for source in self.sources:
            out.extend(CATEGORIES if source == "procedural" else SOURCES[source])
        return tuple(out)

    def parameters(self) -> dict[str, Any]:
        """The JSON record of this configuration written into the index."""
        k = STEREO_INTRINSICS
        return {
            "objects": self.objects,
            "views": self.views,
            "seed": self.seed,
            "points": self.n_points,
            "sampling": "fps",
            "sources": list(self.sources),
            "categories": list(self.categories),
            "intrinsics": {
                "width": k.width,
                "height": k.height,
                "fx": k.fx,
                "fy": k.fy,
                "cx": k.cx,
                "cy": k.cy,
            },
            "noise": self.sensor.to_dict(),
            "evaluation_only": True,
        }


def object_split(seed: int, index: int) -> str:
    """``val`` or ``test`` for object ``index`` (50/50 by hash); never ``train``."""
    digest = hashlib.sha256(f"yoeo-evalsets:{seed}:{index}".encode()).digest()
    return "val" if int.from_bytes(digest[:8], "big") % 2 == 0 else "test"


def object_category(seed: int, index: int, categories: tuple[str, ...] = CATEGORIES) -> str:
    """The category of object ``index``: ``categories`` in turn from a seed-chosen start."""
    start = int(np.random.default_rng([seed, 7919]).integers(len(categories)))
    return categories[(start + index) % len(categories)]


def build_any(category: str, rng: np.random.Generator):
    """An object of ``category``, this family's own or a MuJoCo model's, and whether it
    hangs on a wall."""
    if category in MUJOCO_OBJECTS:
        return build_mujoco_object(category, rng), MUJOCO_OBJECTS[category].wall
    return build_object(category, rng), category in WALL_MOUNTED


@dataclass(frozen=True)
class _ObjectResult:
    index: int
    split: str
    files: tuple[str, ...]
    stats: dict[str, Any]


def _make_object(config: EvalSetConfig, out_dir: Path, index: int, threads: int) -> _ObjectResult:
    category = object_category(config.seed, index, config.categories)
    obj, wall = build_any(category, np.random.default_rng([config.seed, index, 0]))
    split = object_split(config.seed, index)
    stats = empty_split()
    stats["objects"] = 1
    stats["categories"] = {category: config.views}
    files = []
    for view in range(config.views):
        rng = np.random.default_rng([config.seed, index, view + 1])
        sample_states(obj, rng)
        description = obj.describe()
        scene = render_eval_view(
            obj,
            rng,
            wall=wall,
            sensor=config.sensor,
            n_points=config.n_points,
            threads=threads,
            meta={
                "seed": config.seed,
                "object_index": index,
                "view": view,
                "split": split,
                "category": category,
                "parts": [
                    {k: p[k] for k in ("name", "class_name", "parent", "limits", "state")}
                    for p in description["parts"]
                ],
                "params": description["params"],
                "version": __version__,
            },
        )
        rel = f"{split}/{category}_{index:05d}_{view:02d}.npz"
        write_scene(out_dir / rel, scene)
        files.append(rel)
        stats["views"] += 1
        stats["points"] += scene.num_points
        visible = np.unique(scene.instance[scene.instance >= 0])
        for k in visible:
            entry = stats["classes"][CLASS_NAMES[int(scene.part_class[k])]]
            entry["parts"] += 1
            entry["points"] += int(np.count_nonzero(scene.instance == k))
        for cid in {int(c) for c in scene.part_class[visible]}:
            stats["classes"][CLASS_NAMES[cid]]["views"] += 1
    return _ObjectResult(index, split, tuple(files), stats)


def _worker(task: tuple[EvalSetConfig, str, int, int]) -> _ObjectResult:
    config, out_dir, index, threads = task
    return _make_object(config, Path(out_dir), index, threads)


def _run(config: EvalSetConfig, out_dir: Path, workers: int) -> Iterator[_ObjectResult]:
    indices = range(config.objects)
    if workers <= 1 or config.objects <= 1:
        for i in indices:
            yield _make_object(config, out_dir, i, 0)
        return
    ctx = multiprocessing.get_context("spawn")
    tasks = [(config, str(out_dir), i, 1) for i in indices]
    with ctx.Pool(processes=min(workers, config.objects)) as pool:
        yield from pool.imap(_worker, tasks, chunksize=1)


@dataclass(frozen=True)
class EvalSetResult:
    """What :func:`generate_evalset` made: the index (as written), its path, the files."""

    index: dict[str, Any]
    index_path: Path
    files: tuple[Path, ...]
    seconds: float


def generate_evalset(
    config: EvalSetConfig,
    out_dir: str | Path,
    *,
    workers: int = 1,
    on_object: Callable[[int], None] | None = None,
) -> EvalSetResult:
    """Make the dataset of ``config`` under ``out_dir`` and write its ``index.json``.

    ``workers`` > 1 renders objects in that many spawned processes (same files).
    ``on_object(views_done)`` is called after each object.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    results = []
    for result in _run(config, out_dir, workers):
        results.append(result)
        if on_object is not None:
            on_object(len(result.files))
    seconds = time.perf_counter() - start
    index = build_index(config.parameters(), results, GENERATOR)
    index_path = out_dir / "index.json"
    index_path.write_text(json.dumps(index, indent=1, sort_keys=True) + "\n")
    files = tuple(out_dir / f for r in sorted(results, key=lambda r: r.index) for f in r.files)
    return EvalSetResult(index=index, index_path=index_path, files=files, seconds=seconds)
