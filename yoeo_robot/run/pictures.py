"""Pictures of a run: the camera view and the view from above, with the detected parts,
the target's box and joint axis, its grasp, the object box, the planned and the executed
tool path.

``scene.png`` (matplotlib, no display needed; :func:`run_figure`) and, on request, a rerun
recording with the same content (:func:`log_rerun`, optional extra ``viz``: rerun-sdk).
Everything is collected in the camera frame; base-frame data (plan, object box) go through
``camera_T_base``, and the view from above is drawn in the robot base frame.

What matters stands out: the target part thick with its axes and a bold label, its grasp
a star, the planned tool path solid with the executed one dashed over it; the other parts
thin and light, labelled by their number in the list of parts beside the panels. The
points take the colour of their predicted class (the object's points that the network did
not see, that of the nearest one it saw); the rest of the object is grey, the surroundings
light grey. Text is readable at 100 % (:data:`yoeo_robot.viz.MIN_FONT_PT`), and every box
is inside its panel.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from yoeo_robot.errors import ConfigError, YoeoError
from yoeo_robot.geometry import invert, transform_points
from yoeo_robot.parts import CLASS_NAMES, JointType, PartEstimate

if TYPE_CHECKING:
    from yoeo_robot.run.config import RunConfig
    from yoeo_robot.runs import RunRecord

__all__ = [
    "RunPicture",
    "check_rerun_available",
    "log_rerun",
    "run_figure",
    "run_picture",
    "save_run_png",
    "write_run_pictures",
]

_MAX_DRAWN_POINTS = 30000
_SURROUNDING_M = 0.25
_UNSEEN_REACH_M = 0.02
_MAX_LISTED_PARTS = 14
# colours off the class palette, so that no path hides in the points of a class
_PLANNED_COLOR = "#7a0177"
_EXECUTED_COLOR = "#ffc400"
_AXIS_COLOR = "black"
_SURROUNDINGS_GREY = (0.85, 0.85, 0.85)
_BODY_GREY = (0.55, 0.55, 0.55)
_RERUN_HINT = "install the viz extra: pip install 'yoeo-robot[viz]' (rerun-sdk)"


@dataclass(frozen=True)
class RunPicture:
    """What a run picture shows, all in the camera frame [m].

    Attributes:
        points, labels: the drawn points (M,3) and their predicted class ids (0 = not a
            part; the object's points the network did not see take the class of the
            nearest one it saw).
        parts: detected parts (camera frame); ``target`` the index of the target or None,
            ``handle`` the index of the handle grasped for it or None.
        object_box: (R, t, extents) of the object box, or None.
        planned, executed: tool paths (K,3), or None.
        axis: (2,3) the target's joint axis segment, or None.
        K, image_size, up: camera matrix, (w, h) [px], the world's up in the camera frame.
        on_object: (M,) True for the points of the segmented object (None: not known).
        grasp: (2,3) the tool's pre-grasp and grasp positions, or None.
        base_T_camera: (4,4) the calibration, for the view from above in the base frame
            (None: that view is levelled in the camera frame).
    """

    points: np.ndarray
    labels: np.ndarray
    parts: list[PartEstimate]
    target: int | None
    object_box: tuple[np.ndarray, np.ndarray, np.ndarray] | None
    planned: np.ndarray | None
    executed: np.ndarray | None
    axis: np.ndarray | None
    K: np.ndarray
    image_size: tuple[int, int]
    up: np.ndarray
    on_object: np.ndarray | None = None
    grasp: np.ndarray | None = None
    base_T_camera: np.ndarray | None = None
    handle: int | None = None


def _tool_path(fk, q: np.ndarray, camera_T_base: np.ndarray, stride: int = 4) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    if len(q) == 0:
        return np.zeros((0, 3))
    picks = list(range(0, len(q), stride))
    if picks[-1] != len(q) - 1:
        picks.append(len(q) - 1)
    base = np.array([fk(q[i])[:3, 3] for i in picks])
    return transform_points(camera_T_base, base)


def run_picture(
    *,
    capture: Any,
    base_T_camera: np.ndarray,
    segmentation: Any = None,
    prediction: Any = None,
    view_index: np.ndarray | None = None,
    parts: Sequence[PartEstimate] = (),
    target: int | None = None,
    plan: Any = None,
    executed_q: np.ndarray | None = None,
    fk=None,
    rng: np.random.Generator | None = None,
) -> RunPicture:
    """Collect what the pictures show from the run's stage outputs (any may be missing)."""
    rng = rng if rng is not None else np.random.default_rng(0)
    camera_T_base = invert(np.asarray(base_T_camera, dtype=float))
    labels = np.zeros(capture.num_points, dtype=np.int64)
    if prediction is not None and view_index is not None:
        labels[np.asarray(view_index)] = np.asarray(prediction.sem_label)
        if segmentation is not None:
            _label_unseen(capture.points, labels, view_index, segmentation.object_index)
    keep = np.arange(capture.num_points)
    if segmentation is not None:
        # the object and its surroundings: a whole table would shrink the object to a dot
        from yoeo_robot.geometry import transform_points

        box = segmentation.object_box
        local = transform_points(invert(box.base_T_box) @ base_T_camera, capture.points)
        near = np.all(np.abs(local) <= np.asarray(box.extents) / 2.0 + _SURROUNDING_M, axis=1)
        keep = np.flatnonzero(near)
    if len(keep) > _MAX_DRAWN_POINTS:
        priority = np.zeros(capture.num_points, bool)
        if segmentation is not None:
            priority[segmentation.object_index] = True
        forced = keep[priority[keep]]
        rest = keep[~priority[keep]]
        room = max(0, _MAX_DRAWN_POINTS - len(forced))
        if len(forced) > _MAX_DRAWN_POINTS:
            forced = rng.choice(forced, _MAX_DRAWN_POINTS, replace=False)
            room = 0
        keep = np.sort(np.concatenate([forced, rng.choice(rest, min(room, len(rest)), False)]))
    box = None
    if segmentation is not None:
        T = camera_T_base @ segmentation.object_box.base_T_box
        box = (T[:3, :3], T[:3, 3], np.asarray(segmentation.object_box.extents))
    axis = None
    if target is not None and 0 <= target < len(parts):
        part = parts[target]
        if part.joint_axis is None or part.joint_type == int(JointType.fixed):
            part = part.with_prior_joint()
        if part.joint_type != int(JointType.fixed) and part.joint_axis is not None:
            a = np.asarray(part.joint_axis, float)
            a = a / max(np.linalg.norm(a), 1e-12)
            o = np.asarray(part.joint_origin, float)
            length = max(0.6 * float(np.max(part.extents)), 0.1)
            axis = np.stack([o - 0.5 * length * a, o + 0.5 * length * a])
    planned = grasp = None
    if plan is not None and fk is not None:
        planned = _tool_path(fk, plan.trajectory.q, camera_T_base)
    if plan is not None:
        tool = np.stack([plan.pre_grasp_pose[:3, 3], plan.grasp_pose[:3, 3]])
        grasp = transform_points(camera_T_base, tool)
    executed = None
    if executed_q is not None and fk is not None and len(executed_q):
        executed = _tool_path(fk, executed_q, camera_T_base)
    K = capture.intrinsics
    size = capture.image_size or (640, 480)
    if K is None:
        from yoeo_robot.camera import CameraIntrinsics

        # the nominal camera (fx = fy = 600 at the image centre), as viz draws a view
        K = CameraIntrinsics(width=size[0], height=size[1]).matrix
    up = camera_T_base[:3, :3] @ np.array([0.0, 0.0, 1.0])
    on_object = None
    if segmentation is not None:
        on_object = np.zeros(capture.num_points, bool)
        on_object[np.asarray(segmentation.object_index)] = True
        on_object = on_object[keep]
    return RunPicture(
        points=np.asarray(capture.points)[keep],
        labels=labels[keep],
        parts=list(parts),
        target=target,
        object_box=box,
        planned=planned,
        executed=executed,
        axis=axis,
        K=np.asarray(K, dtype=float),
        image_size=(int(size[0]), int(size[1])),
        up=up,
        on_object=on_object,
        grasp=grasp,
        base_T_camera=np.asarray(base_T_camera, dtype=float),
        handle=None if plan is None else plan.handle_index,
    )


def _label_unseen(
    points: np.ndarray, labels: np.ndarray, view_index: np.ndarray, object_index: np.ndarray
) -> None:
    """Give the object's points that the network did not see (it sees a subset) the class
    of the nearest point it saw, up to :data:`_UNSEEN_REACH_M` away (in place)."""
    from scipy.spatial import cKDTree

    view_index = np.asarray(view_index)
    unseen = np.setdiff1d(np.asarray(object_index), view_index)
    if len(view_index) == 0 or len(unseen) == 0:
        return
    points = np.asarray(points, dtype=float)
    distance, nearest = cKDTree(points[view_index]).query(
        points[unseen], distance_upper_bound=_UNSEEN_REACH_M, workers=-1
    )
    found = np.isfinite(distance)
    labels[unseen[found]] = labels[view_index[nearest[found]]]


def _point_style(picture: RunPicture) -> tuple[np.ndarray, np.ndarray]:
    """Colours (M,3) and sizes (M,) of the drawn points: each part's points in its class's
    colour, the rest of the object mid grey, the surroundings light grey and small."""
    from yoeo_robot.viz import CLASS_COLORS

    table = np.array([CLASS_COLORS.get(i, (0.0, 0.0, 0.0)) for i in range(10)])
    labels = np.clip(np.asarray(picture.labels), 0, 9)
    colors = table[labels]
    sizes = np.where(labels > 0, 2.2, 1.2)
    background = labels == 0
    colors[background] = _BODY_GREY
    if picture.on_object is not None:
        off = ~np.asarray(picture.on_object, bool)
        colors[off & background] = _SURROUNDINGS_GREY
        sizes = np.where(off & background, 0.7, sizes)
    return colors, sizes


def _part_boxes(picture: RunPicture) -> list:
    """The boxes to draw: the target strong, the handle grasped for it normal, the other
    parts faint (a busy view stays readable); with no target, a few parts are drawn
    normal and many faint."""
    from yoeo_robot.perception.plot import part_box

    boxes = []
    crowded = len(picture.parts) > 4
    for i, part in enumerate(picture.parts):
        if i == picture.target:
            boxes.append(replace(part_box(part, f"TARGET {i}: "), emphasis="strong"))
        elif i == picture.handle:
            boxes.append(replace(part_box(part, f"{i}: grasped "), emphasis="normal"))
        elif picture.target is not None or crowded:
            boxes.append(replace(part_box(part), label=str(i), emphasis="faint"))
        else:
            boxes.append(part_box(part, f"{i}: "))
    return boxes


def _parts_list(picture: RunPicture) -> str:
    """The side text: every part found, by index (the labels in the camera view)."""
    if not picture.parts:
        return "no parts found"
    lines = ["parts found", f"{'#':>2} {'class':<18} score"]
    for i, part in enumerate(picture.parts[:_MAX_LISTED_PARTS]):
        mark = " target" if i == picture.target else (" grasped" if i == picture.handle else "")
        lines.append(f"{i:>2} {part.class_name:<18} {part.score:.2f}{mark}")
    if len(picture.parts) > _MAX_LISTED_PARTS:
        lines.append(f"... and {len(picture.parts) - _MAX_LISTED_PARTS} more")
    return "\n".join(lines)


def run_figure(picture: RunPicture, *, title: str = "") -> Any:
    """The figure of ``scene.png`` (not saved): the camera view and the view from above in
    the robot base frame. The target part (thick, its axes, a bold label), its grasp (a
    star), the planned tool path (solid) and the executed one (dashed, drawn over it) stand
    out; the other parts are thin and light, labelled by their index in the parts list;
    the points take their predicted class's colour."""
    from matplotlib.patches import Patch

    from yoeo_robot.viz import (
        CLASS_COLORS,
        BoxDraw,
        Polyline,
        TopView,
        legend_line,
        points_figure,
    )

    boxes = _part_boxes(picture)
    if picture.object_box is not None:
        R, t, extents = picture.object_box
        boxes.append(BoxDraw(R=R, t=t, extents=extents, class_id=0, label="", emphasis="context"))
    lines = []
    if picture.planned is not None:
        lines.append(
            Polyline(picture.planned, _PLANNED_COLOR, "planned tool path", width=3.4, zorder=5)
        )
    if picture.executed is not None:  # dashed over the planned path it should follow
        lines.append(
            Polyline(
                picture.executed,
                _EXECUTED_COLOR,
                "executed tool path",
                width=1.9,
                style="--",
                zorder=6,
            )
        )
    if picture.axis is not None:
        lines.append(
            Polyline(picture.axis, _AXIS_COLOR, "target joint axis", width=2.4, zorder=5.5)
        )
    if picture.grasp is not None:
        lines.append(
            Polyline(
                picture.grasp[1:],
                _EXECUTED_COLOR,
                "grasp (tool centre)",
                width=0,
                zorder=7,
                marker="*",
                marker_size=18,
            )
        )
    colors, sizes = _point_style(picture)
    present = sorted(set(np.unique(picture.labels).tolist()) - {0})
    legend: list[Any] = [
        Patch(color=CLASS_COLORS[c], label=CLASS_NAMES.get(c, str(c))) for c in present
    ]
    legend.append(Patch(color=_BODY_GREY, label="object, not a part"))
    if picture.on_object is not None:
        legend.append(Patch(color=_SURROUNDINGS_GREY, label="surroundings"))
    if picture.target is not None:
        legend.append(legend_line("0.3", "target part box", width=2.8))
    if picture.target is not None and len(picture.parts) > 1:
        legend.append(legend_line("0.3", "other parts (# as listed)", width=0.8))
    if picture.object_box is not None:
        legend.append(legend_line(CLASS_COLORS[0], "object box", width=1.1, style=":"))
    with_axes = [b for b in boxes if b.emphasis in ("strong", "normal")]
    if with_axes:
        whose = "target" if picture.target is not None else "part"
        legend += [
            legend_line(c, f"{whose} {a} axis", width=1.6)
            for a, c in zip("xyz", ("red", "green", "blue"), strict=True)
        ]
    legend += [
        legend_line(p.color, p.label, width=p.width, style=p.style, marker=p.marker) for p in lines
    ]
    top = (
        TopView.of_frame(picture.base_T_camera, "robot base")
        if picture.base_T_camera is not None
        else None
    )
    return points_figure(
        picture.points,
        picture.labels,
        boxes,
        K=picture.K,
        image_size=picture.image_size,
        up=picture.up,
        top_view=top,
        point_colors=colors,
        point_sizes=sizes,
        polylines=lines,
        legend=legend,
        side_text=_parts_list(picture),
        title=title,
    )


def save_run_png(path: str | Path, picture: RunPicture, *, title: str = "") -> Path:
    """Write ``scene.png`` (:func:`run_figure`)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig = run_figure(picture, title=title)
    fig.savefig(path, dpi=fig.dpi)
    return path


def check_rerun_available() -> None:
    """Raise :class:`ConfigError` with the install hint when rerun-sdk is missing."""
    try:
        import rerun  # noqa: F401
    except ImportError:
        raise ConfigError(
            "--rerun needs rerun-sdk, which is not installed", field="--rerun", hint=_RERUN_HINT
        ) from None


def log_rerun(path: str | Path, picture: RunPicture, *, name: str = "yoeo-robot run") -> Path:
    """Write the picture's content to a rerun recording ``path`` (.rrd), camera frame."""
    check_rerun_available()
    import rerun as rr

    from yoeo_robot.viz import CLASS_COLORS

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    rr.init(name, spawn=False)
    rr.save(str(path))
    table = np.array([CLASS_COLORS.get(i, (0.0, 0.0, 0.0)) for i in range(10)])
    colors = (table[np.clip(picture.labels, 0, 9)] * 255).astype(np.uint8)
    rr.log("camera/points", rr.Points3D(picture.points, colors=colors, radii=0.002))
    for i, part in enumerate(picture.parts):
        entity = f"camera/parts/{i}_{part.class_name}"
        rr.log(entity, rr.Transform3D(translation=np.asarray(part.t), mat3x3=np.asarray(part.R)))
        color = (np.array(CLASS_COLORS[int(part.class_id)]) * 255).astype(np.uint8)
        tag = "TARGET " if i == picture.target else ""
        rr.log(
            entity,
            rr.Boxes3D(
                half_sizes=[np.asarray(part.extents) / 2.0],
                colors=[color],
                labels=[f"{tag}{part.class_name} {part.score:.2f}"],
            ),
        )
    if picture.object_box is not None:
        R, t, extents = picture.object_box
        rr.log("camera/object_box", rr.Transform3D(translation=t, mat3x3=R))
        rr.log("camera/object_box", rr.Boxes3D(half_sizes=[np.asarray(extents) / 2.0]))
    if picture.axis is not None:
        rr.log(
            "camera/target_axis",
            rr.Arrows3D(origins=[picture.axis[0]], vectors=[picture.axis[1] - picture.axis[0]]),
        )
    if picture.planned is not None:
        rr.log("camera/planned_tool_path", rr.LineStrips3D([picture.planned]))
    if picture.executed is not None:
        rr.log("camera/executed_tool_path", rr.LineStrips3D([picture.executed]))
    return path


def write_run_pictures(
    config: RunConfig,
    record: RunRecord,
    state: dict[str, Any],
    report: dict[str, Any],
    *,
    base_T_camera: np.ndarray,
    fk: Callable[[np.ndarray], np.ndarray],
    task_name: str,
) -> None:
    """Write the pictures of whatever the run got to (``scene.png``, the rerun recording, as
    ``config`` asks); a drawing error is logged, not raised.

    ``state`` holds the stage outputs the run got to (``capture``, ``segmentation``,
    ``prediction``, ``view``, ``parts_cam``, ``target``, ``plan``, ``runs``); ``report`` gets
    the picture's time (``timings_ms.pictures``) and any drawing error.
    """
    capture = state.get("capture")
    if capture is None or not (config.pictures or config.rerun):
        return
    start = time.perf_counter()
    try:
        runs = state.get("runs") or []
        moves = [np.asarray(r.log.q_measured) for r in runs if r.log is not None]
        picture = run_picture(
            capture=capture,
            base_T_camera=base_T_camera,
            segmentation=state.get("segmentation"),
            prediction=state.get("prediction"),
            view_index=state.get("view"),
            parts=state.get("parts_cam", ()),
            target=state.get("target"),
            plan=state.get("plan"),
            executed_q=np.concatenate(moves) if moves else None,
            fk=fk,
        )
        title = f"{task_name} on {capture.source}: {report.get('status')}" + (
            f" at {report['stopped_at']}" if report.get("stopped_at") else ""
        )
        if config.pictures:
            record.write_with(
                "scene.png",
                lambda tmp: save_run_png(tmp, picture, title=title),
                key="picture",
            )
            physical = state.get("physical")
            if physical is not None and physical.recorder is not None:
                # the physical scene before the grasp, at it and at the end; joint and force
                record.write_with(
                    "physics.png",
                    lambda tmp: physical.draw(tmp, title=title),
                    key="physics_picture",
                )
        if config.rerun:
            log_rerun(config.rerun, picture, name=f"yoeo-robot {task_name}")
            report["rerun"] = str(config.rerun)
    except (YoeoError, ValueError, OSError) as exc:
        text = exc.one_line() if isinstance(exc, YoeoError) else f"{type(exc).__name__}: {exc}"
        record.event("pictures", "error", error=text)
        report["pictures_error"] = text
    report.setdefault("timings_ms", {})["pictures"] = round((time.perf_counter() - start) * 1e3, 3)
