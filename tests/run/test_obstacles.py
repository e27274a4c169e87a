"""The object box the run plans with: the body, and the panels flush with the target."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from yoeo_robot.parts import CLASS_IDS, PartEstimate
from yoeo_robot.planning.collision import ObjectBox
from yoeo_robot.run.obstacles import FLUSH_M, collision_box


def _grid(x: tuple[float, float], y: tuple[float, float], z: tuple[float, float], step=0.01):
    axes = [np.arange(lo, hi + 1e-9, step) if hi > lo else np.array([lo]) for lo, hi in (x, y, z)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def _chest():
    """A chest seen from the arm's side (base = camera frame): its front at x = 0.5 is two
    columns of drawers between thin frame strips (the only body points), its top a drawer's
    top going back to x = 0.9, and an open door stands 0.2 m proud of the front."""
    frame = np.concatenate(
        [_grid((0.5, 0.5), (y, y + 0.01), (0.0, 0.6)) for y in (-0.21, -0.005, 0.2)]
    )
    fronts = _grid((0.5, 0.5), (-0.2, 0.2), (0.0, 0.6))
    top = _grid((0.5, 0.9), (-0.2, 0.2), (0.6, 0.6))
    door = _grid((0.3, 0.3), (-0.45, -0.25), (0.0, 0.6))
    points = np.concatenate([frame, fronts, top, door])
    labels = np.concatenate(
        [
            np.full(len(frame), CLASS_IDS["background"]),
            np.full(len(fronts) + len(top), CLASS_IDS["slider_drawer"]),
            np.full(len(door), CLASS_IDS["hinge_door"]),
        ]
    )
    index = np.arange(len(points))
    capture = SimpleNamespace(points=points)
    segmentation = SimpleNamespace(
        object_index=index,
        object_box=ObjectBox(np.eye(4), np.array([0.4, 0.9, 0.6])),
        table=SimpleNamespace(height_m=0.0),
    )
    # the lower left drawer: pulled toward the arm (-x), its front at x = 0.5
    out = np.array([-1.0, 0.0, 0.0])
    R = np.column_stack([[0.0, 1.0, 0.0], np.cross(out, [0.0, 1.0, 0.0]), out])
    target = PartEstimate(
        class_id=CLASS_IDS["slider_drawer"],
        score=1.0,
        R=R,
        t=np.array([0.7, -0.1, 0.15]),
        scale=0.5,
        extents=np.array([0.19, 0.29, 0.4]),
        frame="base",
    )
    return capture, segmentation, index, labels, target


def test_the_body_alone_of_a_chest_is_a_slab_of_its_frame():
    capture, segmentation, view, labels, target = _chest()
    box = collision_box(capture, segmentation, view, labels, np.eye(4), exclude=[target])
    assert box.extents[0] < 0.03  # the frame strips on the front plane only


def test_the_panels_flush_with_the_target_are_body_and_a_door_standing_out_is_not():
    capture, segmentation, view, labels, target = _chest()
    box = collision_box(
        capture, segmentation, view, labels, np.eye(4), exclude=[target], front_of=target
    )
    x = box.base_T_box[0, 3]
    near, far = x - box.extents[0] / 2, x + box.extents[0] / 2
    # from the chest's front back to its top's far edge; the open door, 0.2 m out of the
    # target's front (more than FLUSH_M), stays out of the box
    assert abs(near - 0.5) < FLUSH_M
    assert far > 0.85
    assert box.base_T_box[1, 3] - box.extents[1] / 2 > -0.25
