"""The stages of ``yoeo-robot run``, one function each, for :func:`~yoeo_robot.run.pipeline.
run_once` to time and record.

Each takes the run's configuration and :class:`~yoeo_robot.run.resources.RunResources` and
returns a typed result, so a stage can be run and tested on its own. Frames: the capture,
segmentation and perception work in the camera frame; the parts handed to the planner,
the plan and its checks are in the robot base frame.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from yoeo_robot.errors import ConfigError, SafetyRefusal, YoeoError
from yoeo_robot.partfit.base import labelled_points, object_labels, refine_in_base
from yoeo_robot.run.config import RunConfig
from yoeo_robot.run.obstacles import SCENE_BACK_OFF_SHARES, SCENE_BOX_MARGIN_M
from yoeo_robot.run.resources import RunResources

if TYPE_CHECKING:
    from yoeo_robot.capture.base import Capture
    from yoeo_robot.drivers.base import ArmDriver
    from yoeo_robot.drivers.safety import SafetyLimits
    from yoeo_robot.partfit.protocol import Refinement
    from yoeo_robot.parts import PartEstimate
    from yoeo_robot.perception.estimator import Prediction
    from yoeo_robot.planning.collision import ObjectBox, Table
    from yoeo_robot.planning.planner import TaskPlan
    from yoeo_robot.runs import RunRecord
    from yoeo_robot.segmentation.base import Segmentation
    from yoeo_robot.sim.world import PlacedObject, SimWorld

START_CLEARANCE_M = 0.02
"""A sim scene's object stands at least this far from the arm at its start pose (links and
the finger envelope, against the object's body box grown by the scene margin) [m]."""

__all__ = [
    "LocatedParts",
    "Perception",
    "SimScene",
    "camera_parts",
    "capture_view",
    "check_arm",
    "check_camera",
    "check_record_space",
    "check_safety",
    "close_arm",
    "locate_parts",
    "open_arm",
    "perceive",
    "plan_target",
    "segment",
    "sim_scene",
]


@dataclass(frozen=True, eq=False)
class SimScene:
    """A simulated scene from :func:`sim_scene`, as the sim capture renders it.

    Attributes:
        seed: the scene's seed.
        target_class: the task's target class id.
        world: the simulated workspace.
        placed: the object standing on the table.
        states: its joint states at capture.
    """

    seed: int
    target_class: int
    world: SimWorld
    placed: PlacedObject
    states: np.ndarray


@dataclass(frozen=True, eq=False)
class Perception:
    """What :func:`perceive` found.

    Attributes:
        view: indices into the capture's cloud of the points shown to the network.
        prediction: its output on them (point indices into ``view``).
    """

    view: np.ndarray
    prediction: Prediction


@dataclass(frozen=True, eq=False)
class LocatedParts:
    """The parts of :func:`locate_parts`, the same list in both frames.

    Attributes:
        camera: the parts in the camera frame, point indices into the capture's cloud.
        base: the same parts in the robot base frame (what the planner gets).
        refinements: one per part when the refinement ran, else empty.
    """

    camera: list[PartEstimate]
    base: list[PartEstimate]
    refinements: list[Refinement]


SETTLED_MOVE = 0.01
"""A scene whose parts moved more than this coming to rest [rad or m] is tested again."""


def sim_scene(config: RunConfig, res: RunResources, q_start: np.ndarray) -> SimScene:
    """Make the sim source's scene: only scenes whose target part (with its handles) is in
    the camera's view and can be planned on the true geometry are kept (the object at a
    reachable pose), so a failure later is the pipeline's own."""
    from yoeo_robot.capture.base import parse_source
    from yoeo_robot.capture.sim import body_box, in_view, make_sim_scene, true_parts
    from yoeo_robot.parts import CLASS_IDS
    from yoeo_robot.planning.collision import ObjectBox, Table, WorkspaceBox, clearance_at
    from yoeo_robot.planning.planner import PlannerConfig, plan_task
    from yoeo_robot.planning.policy import find_handle

    spec = parse_source(config.source)
    seed = spec.seed if spec.seed is not None else config.seed
    motion = res.task.motion
    travel = (
        float(motion.distance_m) if motion.type == "line" else float(np.radians(motion.angle_deg))
    )
    table = Table(float(res.world.table.top_z_m))

    def grown(box: ObjectBox) -> ObjectBox:
        return replace(box, extents=np.asarray(box.extents) + 2.0 * SCENE_BOX_MARGIN_M)

    handle_needed = res.task.handle is not None and res.task.handle.required_in_sim

    def keep(placed: PlacedObject) -> str | None:
        if handle_needed and find_handle(res.task, true_parts(placed), placed.target_part) is None:
            return "no handle on the target where the task grasps one (handle.required_in_sim)"
        return None

    physics = config.sim.world == "physics" and config.mode == "mock"

    def accept(placed: PlacedObject) -> str | None:
        reason = usable(placed)
        if reason is None and physics:
            from yoeo_robot.run.settle import settle_placed

            # the tests again where the object comes to rest (a drawn bucket handle may
            # fall flat on its rim): the camera sees it there, the arm meets it there
            if settle_placed(res, res.world, placed, q_start) > SETTLED_MOVE:
                reason = usable(placed)
                if reason is not None:
                    reason = f"at rest: {reason}"
        return reason

    def usable(placed: PlacedObject) -> str | None:
        if not in_view(res.world, placed, placed.target_part):
            return "the target part is not wholly in the camera's view"
        boxes = [grown(body_box(placed))] + [
            grown(ObjectBox(part.pose, part.extents)) for part in true_parts(placed)
        ]  # the body, and every part where it stands (a door left open sticks out)
        gap, link = min(clearance_at(res.robot, q_start, box) for box in boxes)
        if gap < START_CLEARANCE_M:
            # the object stands where the arm starts: in the physics world the hand would
            # start pressed into it
            return f"the arm's start pose leaves {link} {gap * 1000:.0f} mm from the object"
        try:
            plan_task(
                res.task,
                true_parts(placed),
                res.robot,
                q_start,
                table=table,
                object_box=grown(body_box(placed)),
                target_index=placed.target_part,
                workspace=WorkspaceBox.from_limits(res.limits),
                config=PlannerConfig(back_off_shares=SCENE_BACK_OFF_SHARES, stay_clear=False),
            )
        except YoeoError as exc:
            return f"no plan on the true geometry ({exc.one_line()})"
        return None

    target_class = CLASS_IDS[res.task.target_class]
    world, placed, states = make_sim_scene(
        seed, target_class, world=res.world, required_travel=travel, accept=accept, keep=keep
    )
    return SimScene(seed, target_class, world, placed, states)


def capture_view(
    config: RunConfig, res: RunResources, scene: SimScene | None, *, arm_meshes: Sequence = ()
) -> Capture:
    """One view from the run's source (camera frame [m]); a sim source renders ``scene``
    (with ``arm_meshes`` in front of it: the physics world's arm, base frame)."""
    from yoeo_robot.capture.base import parse_source

    spec = parse_source(config.source)
    if spec.kind == "sim":
        from yoeo_robot.capture.sim import render_sim_capture

        assert scene is not None
        return render_sim_capture(
            scene.world,
            scene.placed,
            scene.states,
            scene.seed,
            scene.target_class,
            n_points=config.sim.points,
            distractors=arm_meshes,
            depth_intrinsics=solved_depth_intrinsics(res, scene.world),
        )
    if spec.kind == "file":
        from yoeo_robot.capture.file import capture_from_file

        return capture_from_file(spec.argument, intrinsics=config.intrinsics)
    from yoeo_robot.capture.live import capture_realsense

    return capture_realsense(spec.argument)


def solved_depth_intrinsics(res: RunResources, world: Any) -> Any:
    """The aligned depth's intrinsics from the calibration's solved colour intrinsics (the
    depth image is registered to the colour camera, so it shares its model at its own
    resolution), when the calibration solved them for this camera; else None (the
    camera's nominal ones)."""
    from yoeo_robot.camera import aligned_depth_intrinsics

    used = getattr(res.calibration, "intrinsics", None)
    if used is None or used.source != "solved":
        return None
    colour = used.intrinsics
    nominal = world.intrinsics
    if (colour.width, colour.height) != (nominal.width, nominal.height):
        return None
    depth = world.depth_intrinsics
    factor = colour.width // depth.width
    return aligned_depth_intrinsics(colour, factor)


def check_camera(capture: Capture, res: RunResources) -> None:
    """The calibration must name the camera that took the view (when both are known)."""
    expected = res.calibration.camera.serial
    if capture.camera_id is None or expected is None:
        return
    if str(capture.camera_id) != str(expected):
        raise ConfigError(
            f"the calibration is for camera {expected!r} but the view comes from camera "
            f"{capture.camera_id!r}",
            path=res.calibration_path,
            field="camera.serial",
            hint="calibrate this camera or pass the matching --calibration FILE",
        )


def segment(
    config: RunConfig, capture: Capture, res: RunResources, arm_q: np.ndarray | None = None
) -> Segmentation:
    """Cut the object out of the view: the table plane and the object's points and box.

    ``arm_q``: the arm's joint angles at the capture [rad] when the arm can be in the view
    (a real camera, the physics world); its points then join no cluster
    (:mod:`yoeo_robot.segmentation.self_filter`)."""
    from yoeo_robot.segmentation import segment_tabletop

    seg_config = config.segmentation
    rng = np.random.default_rng([config.seed, 101])
    veil = capture.veil
    if arm_q is not None and seg_config.arm_margin_m is not None:
        from yoeo_robot.segmentation.self_filter import arm_point_mask

        arm = arm_point_mask(
            capture.points, res.base_T_camera, res.robot, arm_q, seg_config.arm_margin_m
        )
        veil = arm if veil is None else (np.asarray(veil, dtype=bool) | arm)
    if seg_config.method == "text":
        from yoeo_robot.segmentation.text import detect_object_pixels

        mask, detection = detect_object_pixels(capture, seg_config)
        result = segment_tabletop(
            capture.points,
            res.base_T_camera,
            seg_config,
            rng=rng,
            candidates=mask,
            veil=veil,
            method="text",
        )
        return replace(result, detection=detection)
    return segment_tabletop(capture.points, res.base_T_camera, seg_config, rng=rng, veil=veil)


def perceive(
    config: RunConfig, capture: Capture, segmentation: Segmentation, res: RunResources
) -> Perception:
    """The network's parts on the object's view (or the scene's own, with the oracle)."""
    from yoeo_robot.run.perception import object_view, oracle_prediction

    p = config.perception
    view = object_view(
        capture,
        segmentation.object_box,
        res.base_T_camera,
        context_margin_m=p.context_margin_m,
        input_points=p.input_points,
        rng=np.random.default_rng([config.seed, 202]),
        object_index=segmentation.object_index,
    )
    if res.estimator is None:
        return Perception(view, oracle_prediction(capture, view))
    from yoeo_robot.run.perception import predict_passes

    colors = None if capture.colors is None else capture.colors[view]
    prior = None
    if p.target_prior:
        from yoeo_robot.parts import CLASS_IDS

        prior = {CLASS_IDS[res.task.target_class]: p.target_prior}
    # the table and whatever else the view's margin takes in are the network's context, as
    # in training, but never a part's points
    on_object = np.isin(view, np.asarray(segmentation.object_index))
    return Perception(
        view,
        predict_passes(
            res.estimator,
            capture.points[view],
            colors,
            p.dense_passes if res.estimator.dense else p.passes,
            class_prior=prior,
            merge=p.merge,
            part_mask=on_object,
        ),
    )


def camera_parts(prediction: Prediction, view: np.ndarray) -> list[PartEstimate]:
    """The predicted parts with point indices into the capture's cloud."""
    parts = []
    for part in prediction.parts:
        index = None if part.point_index is None else np.asarray(view)[part.point_index]
        parts.append(replace(part, point_index=index))
    return parts


def locate_parts(
    config: RunConfig,
    res: RunResources,
    capture: Capture,
    segmentation: Segmentation,
    seen: Perception,
) -> LocatedParts:
    """The parts in the camera and base frames, each fitted to its own points when
    ``perception.refine`` is on."""
    view, prediction = seen.view, seen.prediction
    parts_cam = camera_parts(prediction, view)
    parts_base = [p.transformed(res.base_T_camera, "base") for p in parts_cam]
    refinements: list[Refinement] = []
    if config.perception.refine:
        parts_base, refinements = refine_in_base(
            capture,
            parts_base,
            res.base_T_camera,
            segmentation.object_index,
            # the oracle's parts are the scene's own boxes: nothing to fit; an arch
            # is fitted only where the task raises one
            labelled=None
            if config.perception.oracle or res.task.target_class != "hinge_handle"
            else object_labels(view, prediction.sem_label, segmentation),
            # a front stands in for a drawer only where the task pulls one
            front_index=None
            if config.perception.oracle or res.task.target_class != "slider_drawer"
            else labelled_points(view, prediction.sem_label, segmentation, ("slider_drawer",)),
        )
        camera_T_base = np.linalg.inv(res.base_T_camera)
        parts_cam = [p.transformed(camera_T_base, "camera") for p in parts_base]
    return LocatedParts(parts_cam, parts_base, refinements)


def plan_target(
    res: RunResources,
    parts_base: list[PartEstimate],
    candidates: list[int],
    table: Table,
    box_for: Callable[[int], ObjectBox] | None,
    q_start: np.ndarray,
    attempts: list[dict[str, Any]],
) -> TaskPlan:
    """The plan on the first of ``candidates`` that can be planned on, with the plain grasps;
    for a pull, then with the grasps turned about the vertical (``grasps``: ``plain`` or
    ``turned`` in each try). Each try is appended to ``attempts`` (the caller's: kept in the
    report whether or not one succeeds)."""
    from yoeo_robot.planning.collision import WorkspaceBox
    from yoeo_robot.planning.planner import YAW_FALLBACK_DEG, PlannerConfig, plan_task

    workspace = WorkspaceBox.from_limits(res.limits)
    first_error: SafetyRefusal | None = None
    # the plain grasps of every candidate first; then, for a pull, the grasps turned about
    # the vertical (a pull whose wrist would cross the base axis passes it beside)
    passes = [("plain", PlannerConfig())]
    if res.task.motion.type == "line":
        passes.append(("turned", PlannerConfig(grasp_yaws_deg=YAW_FALLBACK_DEG)))
    for grasps, config in passes:
        for index in candidates:
            box = None if box_for is None else box_for(index)
            try:
                plan = plan_task(
                    res.task,
                    parts_base,
                    res.robot,
                    q_start,
                    table=table,
                    object_box=box,
                    target_index=index,
                    workspace=workspace,
                    config=config,
                )
            except SafetyRefusal as exc:
                attempts.append(
                    {"target_index": index, "grasps": grasps, "refused": exc.one_line()}
                )
                first_error = first_error or exc
                continue
            attempts.append({"target_index": index, "grasps": grasps, "planned": True})
            return plan
    assert first_error is not None
    if len(candidates) > 1:
        first_error.message = (
            f"{first_error.message} ({len(candidates)} {res.task.target_class} parts tried)"
        )
        first_error.args = (first_error.message,)
    raise first_error


def check_safety(plan: TaskPlan, limits: SafetyLimits, q_start: np.ndarray) -> dict[str, Any]:
    """The driver-layer safety re-check of every move (see :mod:`yoeo_robot.run.execute`)."""
    from yoeo_robot.run.execute import check_plan_safety

    return check_plan_safety(plan, limits, q_start)


def open_arm(config: RunConfig, res: RunResources) -> ArmDriver:
    """Open and connect the run's driver."""
    from yoeo_robot.drivers.factory import open_driver

    arm = open_driver(res.driver_config, fk=res.robot.fk, home_q=res.robot.home_q)
    arm.connect()
    return arm


def check_arm(res: RunResources, arm: ArmDriver) -> str:
    """The connected ``arm`` must be the one the calibration was made with (its serial, or
    its backend name when it reports none, against ``robot.id``): :class:`ConfigError`
    (exit 3) otherwise, before anything moves. Returns the arm's id."""
    from yoeo_robot.calibration.result import arm_id, check_arm_id

    connected = arm_id(arm)
    check_arm_id(res.calibration, connected)
    return connected


def check_record_space(record: RunRecord, plan: TaskPlan, *, pictures: bool) -> dict[str, Any]:
    """The run record's disk must take what is written after the motion (the joint logs,
    the summaries, the pictures), so that a motion never runs unrecorded: a
    :class:`~yoeo_robot.runs.RecordError` (exit 3) otherwise, before anything moves.
    Returns the free and the needed space [bytes]."""
    from yoeo_robot.run.report import bytes_after_motion
    from yoeo_robot.runs import RecordError

    needed = bytes_after_motion(plan, pictures=pictures)
    free = record.free_bytes()
    if free < needed:
        raise RecordError(
            f"not enough free space for the run record: {free / 1e6:.2f} MB free on its disk, "
            f"about {needed / 1e6:.2f} MB needed for the joint logs"
            + (" and pictures" if pictures else "")
            + f" of {plan.summary.duration_s:.1f} s of motion; nothing moved",
            path=record.folder,
            hint="make room on that disk, or pass --runs-dir on another one",
        )
    return {"free_bytes": free, "needed_bytes": needed}


def close_arm(arm: ArmDriver | None, record: RunRecord) -> None:
    """Close ``arm`` (if one was opened); a failure to close is an event of the record, so the
    outcome keeps the first error."""
    if arm is None:
        return
    try:
        arm.close()
    except YoeoError as exc:
        record.event("connect", "close_error", error=exc.one_line())
