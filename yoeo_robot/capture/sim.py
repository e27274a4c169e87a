"""``--source sim[:SEED]``: the simulated tripod camera's view of a procedural object.

One seed gives one scene, the same every time: an object with a part of the task's class
(:func:`yoeo_robot.synth.objects.generate_object`), its joints at rest except bucket-style
handles (folded down to one side, so that raising them is possible), standing at a random
reachable pose on the table in front of the simulated arm
(:func:`yoeo_robot.sim.world.place_object`), seen by the tripod camera at its TRUE pose
(:func:`yoeo_robot.sim.world.render_object_view`, sensor noise included). Objects whose
parts of the task's class cannot travel as far as the task moves them are drawn again,
so every scene can be solved. The ground truth travels with the capture (:class:`SimTruth`)
for the check after execution; nothing downstream of the capture reads it.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from yoeo_robot.capture.base import Capture, depth_veil, project_to_pixels
from yoeo_robot.errors import InputError, RuntimeFailure
from yoeo_robot.parts import CLASS_NAMES, JointType, PartEstimate

__all__ = [
    "HANDLE_FOLD_FRACTION",
    "SimTruth",
    "body_box",
    "capture_sim",
    "in_view",
    "make_sim_scene",
    "render_sim_capture",
    "true_parts",
]

HANDLE_FOLD_FRACTION = (0.4, 0.75)
"""A bucket-style handle starts folded to this fraction of its joint limit (uniform)."""

_MAX_OBJECTS = 100  # objects placed and tested
_MAX_DRAWS = 500  # objects drawn in all, those a cheap ``keep`` refused included


@dataclass(frozen=True, eq=False)
class SimTruth:
    """What the simulator knows about a sim capture.

    Attributes:
        world: the :class:`~yoeo_robot.sim.world.SimWorld` (true ``base_T_camera``).
        placed: the :class:`~yoeo_robot.sim.world.PlacedObject`; its object's joint values
            are the state at capture time (the check drives copies, never this one).
        seed: the scene seed.
        target_class: the class the scene was made for.
        target_part: the part of that class the placement kept within reach.
        initial_states: joint values at capture time (K,) [rad or m].
    """

    world: Any
    placed: Any
    seed: int
    target_class: int
    target_part: int | None
    initial_states: np.ndarray

    def describe(self) -> dict[str, Any]:
        """JSON-ready ground truth: object, placement, parts (base frame)."""
        placed = self.placed
        parts = []
        for k, part in enumerate(placed.obj.parts):
            T = placed.base_T_part(k)
            item: dict[str, Any] = {
                "index": k,
                "name": part.name,
                "class_name": part.class_name,
                "joint_state": float(self.initial_states[k]),
                "limits": [float(part.joint.lower), float(part.joint.upper)],
                "base_T_part": np.round(T, 6).tolist(),
                "extents_m": np.round(part.extents, 5).tolist(),
            }
            if part.joint.joint_type != JointType.fixed:
                origin, axis = placed.joint_axis_base(k)
                item["joint_origin_base_m"] = np.round(origin, 5).tolist()
                item["joint_axis_base"] = np.round(axis, 6).tolist()
            parts.append(item)
        return {
            "seed": self.seed,
            "category": placed.category,
            "target_class": CLASS_NAMES[self.target_class],
            "target_part": self.target_part,
            "base_T_object": np.round(placed.base_T_object, 6).tolist(),
            "base_T_camera_true": np.round(self.world.base_T_camera, 9).tolist(),
            "camera_serial": self.world.camera_serial,
            "world_seed": self.world.seed,
            "parts": parts,
        }


def _travel_ok(part, state: float, required: float | None) -> bool:
    """Whether ``part`` can move ``required`` (m or rad) from ``state`` in either sense."""
    if required is None or part.joint.joint_type == JointType.fixed:
        return True
    room = max(part.joint.upper - state, state - part.joint.lower)
    return room >= required


def _rest_states(obj, rng: np.random.Generator) -> np.ndarray:
    states = np.zeros(len(obj.parts))
    for k, part in enumerate(obj.parts):
        if part.class_id == 9:
            side = part.joint.upper if rng.random() < 0.5 else part.joint.lower
            states[k] = side * rng.uniform(*HANDLE_FOLD_FRACTION)
    obj.set_joint_states(states)
    return states


def make_sim_scene(
    seed: int,
    target_class: int,
    *,
    world: Any = None,
    required_travel: float | None = None,
    accept: Callable[[Any], str | None] | None = None,
    keep: Callable[[Any], str | None] | None = None,
):
    """The placed object of scene ``seed`` (deterministic): ``(world, placed, states)``.

    ``required_travel`` [m or rad]: every part of ``target_class`` must be able to move this
    far. ``accept(placed)`` returns None for a usable scene or the reason it is not (e.g.
    no plan exists on the true geometry). ``keep(placed)``: a cheap test of the same kind
    asked first (e.g. the target carries a handle), whose refusals do not count against
    the 100 objects (at most 500 drawn in all). Raises :class:`RuntimeFailure` when no
    usable scene is found.
    """
    from yoeo_robot.sim.world import default_world, place_object
    from yoeo_robot.synth.objects import generate_object

    if int(target_class) not in CLASS_NAMES or int(target_class) == 0:
        raise InputError(f"unknown part class {target_class!r} (valid 1-9)", key="target_class")
    world = world if world is not None else default_world(0)
    rng = np.random.default_rng([int(seed), 5501])
    reasons: list[str] = []
    tried = drawn = 0
    while tried < _MAX_OBJECTS and drawn < _MAX_DRAWS:
        drawn += 1
        obj = generate_object(None, rng, require_class=int(target_class))
        states = _rest_states(obj, rng)
        wanted = [k for k, p in enumerate(obj.parts) if p.class_id == int(target_class)]
        if not all(_travel_ok(obj.parts[k], states[k], required_travel) for k in wanted):
            reasons.append(f"{obj.category}: a part cannot travel {required_travel:.3g}")
            continue
        try:
            placed = place_object(world, obj, rng, require_class=int(target_class))
        except InputError as exc:
            tried += 1
            reasons.append(exc.one_line())
            continue
        kept = keep(placed) if keep is not None else None
        if kept is not None:
            reasons.append(f"{obj.category}: {kept}")
            obj.set_joint_states(states)
            continue
        tried += 1
        reason = accept(placed) if accept is not None else None
        if reason is not None:
            reasons.append(f"{obj.category}: {reason}")
            obj.set_joint_states(states)
            continue
        obj.set_joint_states(states)
        return world, placed, states
    raise RuntimeFailure(
        f"sim:{seed}: no usable {CLASS_NAMES[int(target_class)]} scene in {tried} "
        f"objects ({drawn} drawn; last: {reasons[-1] if reasons else 'none'})"
    )


def render_sim_capture(
    world: Any,
    placed: Any,
    states: np.ndarray,
    seed: int,
    target_class: int,
    *,
    n_points: int | None = None,
    threads: int = 0,
    distractors: Sequence = (),
    depth_intrinsics: Any = None,
) -> Capture:
    """The tripod camera's view of a scene from :func:`make_sim_scene`.

    ``distractors``: more meshes in the view (base frame; unlabelled), e.g. the physics
    world's arm where it stands. ``depth_intrinsics``: what the cloud is deprojected with
    instead of the world's nominal ones (the calibration's solved intrinsics).

    The cloud is the whole view (table and object, camera frame [m]): every valid depth
    pixel, or ``n_points`` of them drawn at random; the capture carries its labels
    (``scene``), its flying pixels (``veil``) and the ground truth (``truth``).
    """
    from yoeo_robot.sim.world import render_object_view

    start = time.perf_counter()
    rng = np.random.default_rng([int(seed), 5502])
    # every pixel is equally likely, as when a real sensor's cloud is thinned out
    every = world.depth_intrinsics.width * world.depth_intrinsics.height
    scene, frame = render_object_view(
        world,
        placed,
        rng,
        n_points or every,
        sampling="random",
        threads=threads,
        distractors=distractors,
        depth_intrinsics=depth_intrinsics,
    )
    K = frame.intrinsics.matrix
    size = (frame.intrinsics.width, frame.intrinsics.height)
    points = scene.points.astype(np.float64)
    pixels = project_to_pixels(points, K, size)
    veil = None
    if pixels is not None:
        veil = depth_veil(frame.depth_m, K).reshape(-1)[pixels]
    truth = SimTruth(
        world=world,
        placed=placed,
        seed=int(seed),
        target_class=int(target_class),
        target_part=placed.target_part,
        initial_states=np.asarray(states, dtype=float).copy(),
    )
    return Capture(
        points=points,
        colors=scene.colors,
        intrinsics=K,
        image_size=size,
        source=f"sim:{seed}",
        camera_id=world.camera_serial,
        pixel_index=pixels,
        color_image=frame.color,
        scene=scene,
        veil=veil,
        truth=truth,
        meta={
            "category": placed.category,
            "seed": int(seed),
            "world_seed": int(world.seed),
            "target_class": CLASS_NAMES[int(target_class)],
        },
        capture_ms=(time.perf_counter() - start) * 1e3,
    )


def capture_sim(
    seed: int,
    target_class: int,
    *,
    world: Any = None,
    required_travel: float | None = None,
    accept: Callable[[Any], str | None] | None = None,
    n_points: int | None = None,
    threads: int = 0,
) -> Capture:
    """Make scene ``seed`` (:func:`make_sim_scene`) and render it
    (:func:`render_sim_capture`)."""
    world, placed, states = make_sim_scene(
        seed, target_class, world=world, required_travel=required_travel, accept=accept
    )
    return render_sim_capture(
        world, placed, states, seed, target_class, n_points=n_points, threads=threads
    )


def in_view(world: Any, placed: Any, k: int, *, margin_px: float = 4.0) -> bool:
    """Whether part ``k`` and the parts mounted on it lie wholly inside the tripod camera's
    image (every box corner in front of the camera and ``margin_px`` inside the frame)."""
    from yoeo_robot.geometry import transform_points

    K = world.depth_intrinsics
    camera_T_base = world.camera_T_base
    signs = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)])
    for j in (k, *placed.obj.descendants(k)):
        corners = signs * placed.obj.parts[j].extents
        cam = transform_points(camera_T_base @ placed.base_T_part(j), corners)
        if np.any(cam[:, 2] <= 0.05):
            return False
        u = K.fx * cam[:, 0] / cam[:, 2] + K.cx
        v = K.fy * cam[:, 1] / cam[:, 2] + K.cy
        inside = (u >= margin_px) & (u <= K.width - 1 - margin_px)
        inside &= (v >= margin_px) & (v <= K.height - 1 - margin_px)
        if not inside.all():
            return False
    return True


def true_parts(placed: Any) -> list[PartEstimate]:
    """Every part of a placed object as the perfect perception would report it: base frame,
    true pose, box and joint axis (score 1)."""
    out = []
    for k, part in enumerate(placed.obj.parts):
        T = placed.base_T_part(k)
        joint = int(part.joint.joint_type)
        origin = axis = None
        if joint != JointType.fixed:
            origin, axis = placed.joint_axis_base(k)
        out.append(
            PartEstimate(
                class_id=int(part.class_id),
                score=1.0,
                R=T[:3, :3].copy(),
                t=T[:3, 3].copy(),
                scale=part.scale,
                extents=np.asarray(part.extents, dtype=float).copy(),
                joint_type=joint,
                joint_axis=axis,
                joint_origin=origin,
                frame="base",
            )
        )
    return out


def body_box(placed: Any):
    """The oriented box (base frame) of the object's static body, without its moving parts
    and handles: the obstacle the arm must keep clear of."""
    from yoeo_robot.geometry import make_T
    from yoeo_robot.planning.collision import ObjectBox

    bounds = placed.obj.body.bounds
    centre = (bounds[0] + bounds[1]) / 2.0
    return ObjectBox(placed.base_T_object @ make_T(None, centre), bounds[1] - bounds[0])
