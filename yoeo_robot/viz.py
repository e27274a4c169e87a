"""Pictures of labelled point clouds: camera view and top view, with part boxes and axes.

General input (so ground truth, predictions and planned tool paths share one drawer):
points (N,3) in one frame (the camera frame for the camera panel), one integer label per
point, a list of :class:`BoxDraw` (R, t, extents, class id, text) and optional
:class:`Polyline` paths. Boxes get their 12 edges in the class colour and their x, y, z
axes in red, green, blue. Matplotlib with the Agg canvas only (no display needed).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from yoeo_robot.errors import InputError
from yoeo_robot.parts import CLASS_NAMES
from yoeo_robot.scene import Scene

__all__ = [
    "CLASS_COLORS",
    "BoxDraw",
    "Polyline",
    "boxes_from_scene",
    "draw_camera_panel",
    "draw_top_panel",
    "save_points_png",
    "save_scene_grid",
    "save_scene_png",
    "scene_up_vector",
]

CLASS_COLORS: dict[int, tuple[float, float, float]] = {
    0: (0.62, 0.62, 0.62),
    1: (0.12, 0.47, 0.71),
    2: (1.0, 0.5, 0.05),
    3: (0.17, 0.63, 0.17),
    4: (0.84, 0.15, 0.16),
    5: (0.58, 0.4, 0.74),
    6: (0.55, 0.34, 0.29),
    7: (0.89, 0.47, 0.76),
    8: (0.74, 0.74, 0.13),
    9: (0.09, 0.75, 0.81),
}
"""Colour of each class id (0 = background) in every picture."""

_INSTANCE_CMAP = "tab20"
_AXIS_COLORS = ("red", "green", "blue")
_BOX_EDGES = (
    (0, 1), (2, 3), (4, 5), (6, 7),
    (0, 2), (1, 3), (4, 6), (5, 7),
    (0, 4), (1, 5), (2, 6), (3, 7),
)  # fmt: skip


@dataclass(frozen=True)
class BoxDraw:
    """An oriented box to draw: ``p = R @ (u * extents) + t`` for u in [-0.5, 0.5]^3."""

    R: np.ndarray
    t: np.ndarray
    extents: np.ndarray
    class_id: int
    label: str = ""

    def corners(self) -> np.ndarray:
        """The 8 corners (8,3); bit 0 of the index picks +x, bit 1 +y, bit 2 +z."""
        signs = np.array([[(i >> 0) & 1, (i >> 1) & 1, (i >> 2) & 1] for i in range(8)]) - 0.5
        return (signs * np.asarray(self.extents)) @ np.asarray(self.R).T + np.asarray(self.t)

    def axes(self, min_length_m: float = 0.025) -> np.ndarray:
        """Start and end of the x, y, z axis arrows (3,2,3), 0.4 x the largest extent long."""
        length = max(0.4 * float(np.max(self.extents)), min_length_m)
        start = np.asarray(self.t, dtype=float)
        return np.stack(
            [np.stack([start, start + length * np.asarray(self.R)[:, i]]) for i in range(3)]
        )


@dataclass(frozen=True)
class Polyline:
    """A 3D path (M,3) drawn as a line, e.g. a planned tool path."""

    points: np.ndarray
    color: str = "magenta"
    label: str = ""


def boxes_from_scene(scene: Scene, *, visible_only: bool = False) -> list[BoxDraw]:
    """Ground-truth boxes of a scene (camera frame), labelled ``k: class_name``."""
    out = []
    for k in range(scene.num_parts):
        if visible_only and not np.any(scene.instance == k):
            continue
        cid = int(scene.part_class[k])
        out.append(
            BoxDraw(
                R=np.asarray(scene.part_R[k], dtype=float),
                t=np.asarray(scene.part_t[k], dtype=float),
                extents=np.asarray(scene.part_size[k], dtype=float),
                class_id=cid,
                label=f"{k}: {CLASS_NAMES.get(cid, cid)}",
            )
        )
    return out


def scene_up_vector(scene: Scene) -> np.ndarray:
    """World up (+z) in the scene's camera frame, from ``meta['world_T_camera']``.

    Falls back to the camera's own up (-y) when the scene does not say.
    """
    T = scene.meta.get("world_T_camera")
    if T is None:
        return np.array([0.0, -1.0, 0.0])
    R = np.asarray(T, dtype=float)[:3, :3]
    return R.T @ np.array([0.0, 0.0, 1.0])


def _label_gap(image_size: tuple[int, int]) -> tuple[float, float]:
    """How far apart (u, v) [px] two box labels must stand not to overlap: in the zoomed
    panel a label spans about an eighth of the image's width and under a fiftieth of it in
    height."""
    w = float(image_size[0])
    return 0.12 * w, 0.018 * w


def _free_spot(
    x: float, y: float, placed: list[tuple[float, float]], gap: tuple[float, float]
) -> tuple[float, float]:
    """(x, y), or the nearest spot above it, that keeps ``gap`` from each label already
    ``placed`` (appended to it): boxes of parts found at the same place otherwise write
    their labels over each other."""
    while any(abs(x - px) < gap[0] and abs(y - py) < gap[1] for px, py in placed):
        y -= gap[1]
    placed.append((x, y))
    return x, y


def _label_colors(labels: np.ndarray, color_by: str) -> np.ndarray:
    from matplotlib import colormaps

    labels = np.asarray(labels)
    if color_by == "class":
        table = np.array([CLASS_COLORS.get(i, (0.0, 0.0, 0.0)) for i in range(10)])
        return table[np.clip(labels, 0, 9)]
    cmap = colormaps[_INSTANCE_CMAP]
    out = np.tile(np.array(CLASS_COLORS[0]), (len(labels), 1))
    fg = labels >= 0
    out[fg] = np.asarray(cmap((labels[fg] % 20) / 19.0))[:, :3]
    return out


def _project(points: np.ndarray, K: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    z = points[:, 2]
    ok = z > 1e-6
    uv = np.full((len(points), 2), np.nan)
    uv[ok, 0] = K[0, 0] * points[ok, 0] / z[ok] + K[0, 2]
    uv[ok, 1] = K[1, 1] * points[ok, 1] / z[ok] + K[1, 2]
    return uv, ok


def _top_basis(up: np.ndarray) -> np.ndarray:
    """Rows (right, forward): horizontal axes of a view from above, camera at the bottom."""
    up = np.asarray(up, dtype=float)
    up = up / np.linalg.norm(up)
    forward = np.array([0.0, 0.0, 1.0]) - up[2] * up
    if np.linalg.norm(forward) < 1e-6:
        forward = np.array([0.0, -1.0, 0.0]) - up[1] * up
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, up)
    return np.stack([right, forward])


def draw_camera_panel(
    ax,
    points: np.ndarray,
    point_colors: np.ndarray,
    boxes: Sequence[BoxDraw],
    K: np.ndarray,
    image_size: tuple[int, int],
    polylines: Sequence[Polyline] = (),
    point_size: float = 1.5,
    zoom: bool = True,
) -> None:
    """Points, boxes and paths projected through ``K`` onto an image of ``image_size`` (w, h).

    With ``zoom`` the panel shows the square around the points instead of the whole image.
    """
    uv, ok = _project(points, K)
    order = np.argsort(-points[:, 2])
    order = order[ok[order]]
    ax.scatter(uv[order, 0], uv[order, 1], c=point_colors[order], s=point_size, linewidths=0)
    placed: list[tuple[float, float]] = []
    gap = _label_gap(image_size)
    for box in boxes:
        corners_uv, cok = _project(box.corners(), K)
        color = CLASS_COLORS.get(box.class_id, (0, 0, 0))
        for a, b in _BOX_EDGES:
            if cok[a] and cok[b]:
                ax.plot(*zip(corners_uv[a], corners_uv[b], strict=True), color=color, lw=1.3)
        for i, (start, end) in enumerate(box.axes()):
            seg, sok = _project(np.stack([start, end]), K)
            if sok.all():
                ax.plot(seg[:, 0], seg[:, 1], color=_AXIS_COLORS[i], lw=1.6)
        if box.label and cok.any():
            top = corners_uv[cok][np.argmin(corners_uv[cok, 1])]
            x, y = _free_spot(float(top[0]), float(top[1]) - 2, placed, gap)
            ax.text(x, y, box.label, fontsize=5, color=color, ha="center")
    for line in polylines:
        seg, sok = _project(np.asarray(line.points, dtype=float), K)
        ax.plot(seg[sok, 0], seg[sok, 1], color=line.color, lw=1.8, label=line.label or None)
    w, h = image_size
    x0, x1, y0, y1 = 0.0, float(w), 0.0, float(h)
    if zoom and ok.any():
        # Zoom onto the points (a small object fills little of the image), same aspect.
        lo = np.clip(np.nanmin(uv[ok], axis=0), 0, [w, h])
        hi = np.clip(np.nanmax(uv[ok], axis=0), 0, [w, h])
        centre = (lo + hi) / 2
        half = max((hi - lo).max() / 2 * 1.08, 40.0)
        x0, x1 = centre[0] - half, centre[0] + half
        y0, y1 = centre[1] - half, centre[1] + half
    ax.set_xlim(x0, x1)
    ax.set_ylim(y1, y0)
    ax.set_aspect("equal")
    ax.set_title("camera view", fontsize=9)
    ax.tick_params(labelsize=6)


def draw_top_panel(
    ax,
    points: np.ndarray,
    point_colors: np.ndarray,
    boxes: Sequence[BoxDraw],
    up: np.ndarray,
    polylines: Sequence[Polyline] = (),
    point_size: float = 1.5,
) -> None:
    """Orthographic view from above (``up`` in the points' frame), camera at the bottom."""
    basis = _top_basis(up)
    up_n = np.asarray(up, dtype=float) / np.linalg.norm(up)
    xy = points @ basis.T
    order = np.argsort(points @ up_n)
    ax.scatter(xy[order, 0], xy[order, 1], c=point_colors[order], s=point_size, linewidths=0)
    for box in boxes:
        c2 = box.corners() @ basis.T
        color = CLASS_COLORS.get(box.class_id, (0, 0, 0))
        for a, b in _BOX_EDGES:
            ax.plot(*zip(c2[a], c2[b], strict=True), color=color, lw=1.1)
        for i, seg in enumerate(box.axes()):
            s2 = seg @ basis.T
            ax.plot(s2[:, 0], s2[:, 1], color=_AXIS_COLORS[i], lw=1.4)
    for line in polylines:
        p2 = np.asarray(line.points, dtype=float) @ basis.T
        ax.plot(p2[:, 0], p2[:, 1], color=line.color, lw=1.8)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title("from above (camera at the bottom) [m]", fontsize=9)
    ax.tick_params(labelsize=6)


def _legend_handles(labels: np.ndarray, color_by: str, boxes: Sequence[BoxDraw]):
    from matplotlib.patches import Patch

    handles = []
    if color_by == "class":
        present = sorted(set(np.unique(labels).tolist()) | {b.class_id for b in boxes})
        for cid in present:
            handles.append(
                Patch(color=CLASS_COLORS.get(cid, (0, 0, 0)), label=CLASS_NAMES.get(cid, str(cid)))
            )
    else:
        from matplotlib import colormaps

        cmap = colormaps[_INSTANCE_CMAP]
        handles.append(Patch(color=CLASS_COLORS[0], label="not a part"))
        for k, box in enumerate(boxes):
            handles.append(Patch(color=cmap((k % 20) / 19.0), label=box.label or str(k)))
        for cid in sorted({b.class_id for b in boxes}):
            handles.append(
                Patch(
                    facecolor="none", edgecolor=CLASS_COLORS[cid], label=f"box: {CLASS_NAMES[cid]}"
                )
            )
    return handles


def save_points_png(
    path: str | Path,
    points: np.ndarray,
    labels: np.ndarray,
    boxes: Sequence[BoxDraw] = (),
    *,
    K: np.ndarray | None = None,
    image_size: tuple[int, int] = (640, 480),
    up: np.ndarray | None = None,
    color_by: str = "class",
    polylines: Sequence[Polyline] = (),
    title: str = "",
    dpi: int = 110,
) -> Path:
    """Write a two-panel PNG (camera view, top view) of labelled points; returns the path.

    ``labels`` are class ids (``color_by="class"``) or part indices, -1 for none
    (``color_by="instance"``; the k-th box is then part k). ``K`` defaults to fx = fy = 600
    at the image centre; ``up`` (the world's up in the points' frame) to -y.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    if color_by not in ("class", "instance"):
        raise InputError(f"must be 'class' or 'instance', got {color_by!r}", key="color_by")
    points = np.asarray(points, dtype=float)
    labels = np.asarray(labels)
    if K is None:
        w, h = image_size
        K = np.array([[600.0, 0, (w - 1) / 2], [0, 600.0, (h - 1) / 2], [0, 0, 1]])
    up = np.array([0.0, -1.0, 0.0]) if up is None else np.asarray(up, dtype=float)
    colors = _label_colors(labels, color_by)
    fig = Figure(figsize=(14, 5.6), dpi=dpi)
    FigureCanvasAgg(fig)
    ax_cam = fig.add_axes((0.03, 0.08, 0.44, 0.84))
    ax_top = fig.add_axes((0.5, 0.08, 0.3, 0.84))
    draw_camera_panel(
        ax_cam, points, colors, boxes, np.asarray(K, dtype=float), image_size, polylines
    )
    draw_top_panel(ax_top, points, colors, boxes, up, polylines)
    handles = _legend_handles(labels, color_by, boxes)
    handles += [_line_handle(c, f"{a} axis") for a, c in zip("xyz", _AXIS_COLORS, strict=True)]
    handles += [_line_handle(p.color, p.label) for p in polylines if p.label]
    fig.legend(
        handles=handles, loc="center left", bbox_to_anchor=(0.81, 0.5), fontsize=7, frameon=False
    )
    if title:
        fig.suptitle(title, fontsize=10)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    return path


def _line_handle(color: str, label: str):
    from matplotlib.lines import Line2D

    return Line2D([0], [0], color=color, lw=2, label=label)


def save_scene_png(
    scene: Scene,
    path: str | Path,
    *,
    color_by: str = "instance",
    polylines: Sequence[Polyline] = (),
    title: str | None = None,
    extra_boxes: Sequence[BoxDraw] = (),
) -> Path:
    """Ground-truth picture of a scene: points by part, every part's box and axes."""
    labels = scene.instance if color_by == "instance" else scene.semantic
    size = tuple(scene.meta.get("image_size", (640, 480)))
    if title is None:
        meta = scene.meta
        title = (
            f"{meta.get('category', '?')}  object {meta.get('object_index', '?')} "
            f"view {meta.get('view', '?')}  {scene.num_points} points, {scene.num_parts} parts"
        )
    return save_points_png(
        path,
        scene.points,
        labels,
        [*boxes_from_scene(scene), *extra_boxes],
        K=scene.intrinsics,
        image_size=(int(size[0]), int(size[1])),
        up=scene_up_vector(scene),
        color_by=color_by,
        polylines=polylines,
        title=title,
    )


def save_scene_grid(
    scenes: Sequence[Scene], path: str | Path, *, columns: int = 3, dpi: int = 100
) -> Path:
    """Camera views of several scenes side by side (points by class, boxes and axes)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    if not scenes:
        raise InputError("no scenes to draw", key="scenes")
    columns = max(1, min(columns, len(scenes)))
    rows = int(np.ceil(len(scenes) / columns))
    fig = Figure(figsize=(4.6 * columns, 3.8 * rows), dpi=dpi)
    FigureCanvasAgg(fig)
    for i, scene in enumerate(scenes):
        ax = fig.add_subplot(rows, columns, i + 1)
        size = tuple(scene.meta.get("image_size", (640, 480)))
        K = (
            scene.intrinsics
            if scene.intrinsics is not None
            else np.array([[600.0, 0, (size[0] - 1) / 2], [0, 600.0, (size[1] - 1) / 2], [0, 0, 1]])
        )
        colors = _label_colors(scene.semantic, "class")
        draw_camera_panel(
            ax,
            scene.points.astype(float),
            colors,
            boxes_from_scene(scene, visible_only=True),
            np.asarray(K, dtype=float),
            (int(size[0]), int(size[1])),
            point_size=0.8,
        )
        ax.set_title(
            f"{scene.meta.get('category', '?')} #{scene.meta.get('object_index', i)}", fontsize=8
        )
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path)
    return path
