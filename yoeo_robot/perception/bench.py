"""Points-to-poses speed of the estimator: neighbours, network, clustering, alignment.

The input is one object cloud of ``points`` points (what the segmentation stage hands to
perception): the object points of a scene file (by default the packaged sample
``data/samples/drawer_cabinet.npz``, a cabinet with four drawers and handles), drawn with
replacement when the file has fewer; :func:`make_box_scene` when no file is there.
By default the network runs on all of them; with ``network_points`` below ``points``
the estimator subsamples the cloud for the network and propagates its outputs back to
every point (as it does for clouds larger than its training size). After warm-up runs,
``repeat`` timed runs.
"""

from __future__ import annotations

import platform
import resource
import time
from pathlib import Path
from typing import Any

import numpy as np

from yoeo_robot.errors import InputError

__all__ = ["SAMPLE_SCENE", "bench_cloud", "bench_perception", "device_name"]

SAMPLE_SCENE = Path(__file__).resolve().parent.parent / "data" / "samples" / "drawer_cabinet.npz"


def bench_cloud(
    points: int, scene: str | Path | None = None, seed: int = 0
) -> tuple[np.ndarray, str]:
    """An object cloud (points, 3) [m] for timing and the name of where it came from."""
    from yoeo_robot.perception.boxscene import make_box_scene
    from yoeo_robot.scene import read_scene

    rng = np.random.default_rng(seed)
    path = Path(scene) if scene is not None else SAMPLE_SCENE
    if scene is None and not path.is_file():
        cloud = make_box_scene(rng, num_points=points, background_points=0).points
        return cloud.astype(np.float64), "boxscene cabinet"
    view = read_scene(path)
    obj = view.points if view.object_mask is None else view.points[view.object_mask]
    index = rng.choice(len(obj), points, replace=len(obj) < points)
    return obj[index].astype(np.float64), str(path.name)


def device_name(device: str) -> str:
    """Human name of the CPU or GPU that runs ``device``."""
    if device.startswith("cuda"):
        import torch

        return torch.cuda.get_device_name(torch.device(device))
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _estimator(
    model: Any, device: str, points: int, precision: str, compile: bool = False, dense: bool = False
) -> tuple[Any, str]:
    """The estimator to time (its network point count set to ``points``) and its weights."""
    from yoeo_robot.perception.estimator import SHIPPED_MODEL, Estimator, load_estimator
    from yoeo_robot.perception.model import YoeoNet

    if isinstance(model, Estimator):
        model.num_points = points
        model.dense = dense
        return model, str(model.path) if model.path else "in-memory model"
    if model is None:
        if not SHIPPED_MODEL.is_file():
            # speed does not depend on the weights for the network; flagged in the result
            untrained = Estimator(
                YoeoNet(),
                device=device,
                num_points=points,
                precision=precision,
                compile=compile,
                dense=dense,
            )
            return untrained, "untrained"
        model = SHIPPED_MODEL
    estimator = load_estimator(
        model, device=device, num_points=points, precision=precision, compile=compile, dense=dense
    )
    return estimator, str(model)


def bench_perception(
    points: int = 8192,
    device: str = "cpu",
    repeat: int = 50,
    threads: int | None = None,
    model: Any = None,
    warmup: int = 5,
    seed: int = 0,
    network_points: int | None = None,
    scene: str | Path | None = None,
    precision: str = "auto",
    compile: bool = False,
    dense: bool = False,
) -> dict[str, Any]:
    """Median points-to-poses rate and per-stage times of one estimator call.

    Args:
        points: points in the object cloud (the network sees all of them).
        device: ``cpu``, ``cuda`` or ``auto``.
        repeat: timed runs (at least 50 for the reported figures).
        threads: torch intra-op threads (None = leave torch's setting).
        model: checkpoint path, an :class:`~yoeo_robot.perception.estimator.Estimator`, or
            None for the shipped model (an untrained network when none is installed; the
            result's ``weights`` says which).
        network_points: points the network sees (None = ``points``).
        scene: scene file whose object points are timed (None = the packaged sample).
        precision: ``auto``, ``fp32`` or ``bf16`` (an Estimator passed in keeps its own).
        compile: compile the network with ``torch.compile`` at load (not timed).
        dense: with ``network_points`` below ``points``, every point goes through the
            network, in ``ceil(points / network_points)`` subsets (dense inference).

    Returns a dict with ``hz`` (median), ``hz_p90`` (rate at the 90th-percentile latency),
    ``points``, ``device``, ``device_name``, ``threads``, ``params_m``, ``stages_ms``
    (median per stage [ms]), ``total_ms`` (median), ``peak_mem_mb`` (RSS high-water on the
    CPU, ``torch.cuda.max_memory_allocated`` on a GPU), ``weights``, ``repeat`` and
    ``parts_found`` (median count), ``network_points``, ``cloud`` (its source), ``precision``,
    ``compiled`` and ``compile_error`` (why compiling failed, or ""), ``dense`` and
    ``network_passes`` (subsets of ``network_points`` per call).
    """
    import torch

    from yoeo_robot.perception.estimator import resolve_device

    if points < 64:
        raise InputError(f"{points} points is too few (at least 64)", key="points")
    if repeat < 1:
        raise InputError(f"repeat must be at least 1, got {repeat}", key="repeat")
    dev = resolve_device(device)
    if threads is not None:
        if threads < 1:
            raise InputError(f"threads must be at least 1, got {threads}", key="threads")
        torch.set_num_threads(int(threads))
    net_points = int(network_points or points)
    estimator, weights = _estimator(model, dev, net_points, precision, compile, dense)
    cloud, cloud_name = bench_cloud(points, scene, seed)
    if dev.startswith("cuda"):
        torch.cuda.reset_peak_memory_stats()
    for _ in range(max(0, warmup)):
        estimator.predict(cloud)
    totals, stages, parts = [], [], []
    for _ in range(repeat):
        start = time.perf_counter()
        prediction = estimator.predict(cloud)
        totals.append((time.perf_counter() - start) * 1e3)
        stages.append(prediction.stages_ms)
        parts.append(len(prediction.parts))
    if dev.startswith("cuda"):
        peak_mb = torch.cuda.max_memory_allocated() / 2**20
    else:
        peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    total = float(np.median(totals))
    return {
        "hz": 1000.0 / total,
        "hz_p90": 1000.0 / float(np.percentile(totals, 90)),
        "total_ms": total,
        "points": int(points),
        "network_points": min(net_points, int(points)),
        "device": dev,
        "device_name": device_name(dev),
        "threads": int(torch.get_num_threads()),
        "params_m": estimator.params_m,
        "stages_ms": {k: float(np.median([s[k] for s in stages])) for k in stages[0]},
        "peak_mem_mb": float(peak_mb),
        "weights": weights,
        "repeat": int(repeat),
        "parts_found": float(np.median(parts)),
        "cloud": cloud_name,
        "precision": estimator.precision,
        "compiled": bool(estimator.compiled),
        "compile_error": estimator.compile_error,
        "dense": bool(dense),
        "network_passes": len(estimator.network_subsets(int(points))[1]),
    }
