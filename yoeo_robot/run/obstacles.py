"""The obstacle the run's planner keeps the arm out of: the object's body as one box.

:func:`collision_box` builds it from the points perception labels as no part (base frame),
and, for a panel target, the other panels flush with its front;
the margins here also size the box a simulated scene is accepted with
(:func:`yoeo_robot.run.stages.sim_scene`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from yoeo_robot.partfit.base import labelled_points

if TYPE_CHECKING:
    from yoeo_robot.capture.base import Capture
    from yoeo_robot.parts import PartEstimate
    from yoeo_robot.planning.collision import ObjectBox
    from yoeo_robot.segmentation.base import Segmentation

__all__ = [
    "BODY_BOX_TRIM",
    "EXCLUDE_MARGIN_M",
    "FLUSH_M",
    "PANEL_CLASSES",
    "SCENE_BACK_OFF_SHARES",
    "SCENE_BOX_MARGIN_M",
    "collision_box",
]

EXCLUDE_MARGIN_M = 0.015
"""Body points within this of the target's (or the grasped handle's) box are left out."""
BODY_BOX_TRIM = 0.02
"""Share of the body points left out on each side of the collision box: a face seen from
1-1.5 m scatters by 3-5 mm of depth noise, which would otherwise push the box out by about
two standard deviations."""
SCENE_BACK_OFF_SHARES = (1.0,)
"""A simulated scene is accepted with the full back-off after the release: the scenes a seed
gives then stay the same whatever the run's planner settings (a shorter back-off lets the
run's planner plan where the acceptance would otherwise have drawn another scene)."""
SCENE_BOX_MARGIN_M = 0.01
"""A sim scene is kept only if the task can be planned with the true body box grown by this
on every side: room for the perception's error in the box and the part poses."""


PANEL_CLASSES = ("slider_drawer", "hinge_door", "slider_lid", "hinge_lid")
"""Parts as solid as the body: the other drawers of a chest, its doors, its lids."""
FLUSH_M = 0.02
"""A panel's point standing no further than this out of the target's front counts as body."""


def collision_box(
    capture: Capture,
    segmentation: Segmentation,
    view: np.ndarray,
    sem_label: np.ndarray,
    base_T_camera: np.ndarray,
    exclude: Sequence[PartEstimate] = (),
    front_of: PartEstimate | None = None,
) -> ObjectBox:
    """The object box the planner keeps the arm out of (base frame): the box of the object's
    body, its points that perception labels as no part, turned like the whole object's box.

    One box cannot follow the object's shape: a door standing proud of the drawer below it,
    or a handle, would stretch its front over the whole face the hand works at. The parts
    are what the hand touches and what moves out of the body; the body is the obstacle.
    With ``front_of`` (the target, when it is a panel itself), the other panels' points
    (:data:`PANEL_CLASSES`) that stand no further out than the target's front
    (:data:`FLUSH_M`, along its outward axis) are body too: a chest whose front is all
    drawers shows little else, and its body's box was a slab of the frame the hand swept
    through to reach the drawer it pulled. Points inside the boxes of the ``exclude`` parts
    (the target and the handle grasped, base frame, grown by 1.5 cm) are never body,
    whatever their label: a part the network labelled only in part must not become its own
    obstacle. Falls back to the whole object's box when fewer than 50 body points are seen.
    """
    from yoeo_robot.geometry import transform_points
    from yoeo_robot.segmentation import object_box_from_points

    body = labelled_points(view, sem_label, segmentation, ("background",))
    points = transform_points(base_T_camera, capture.points[body])
    if front_of is not None:
        panels = labelled_points(view, sem_label, segmentation, PANEL_CLASSES)
        seen = transform_points(base_T_camera, capture.points[panels])
        out = np.asarray(front_of.R, float)[:, 2]
        front = np.asarray(front_of.t, float) + out * float(front_of.extents[2]) / 2.0
        points = np.concatenate([points, seen[(seen - front) @ out <= FLUSH_M]])
    for part in exclude:
        local = (points - np.asarray(part.t)) @ np.asarray(part.R)
        inside = np.all(np.abs(local) <= np.asarray(part.extents) / 2.0 + EXCLUDE_MARGIN_M, axis=1)
        points = points[~inside]
    if len(points) < 50:
        return segmentation.object_box
    R = segmentation.object_box.base_T_box
    yaw = float(np.arctan2(R[1, 0], R[0, 0]))
    return object_box_from_points(
        points, segmentation.table.height_m, yaw_rad=yaw, trim=BODY_BOX_TRIM
    )
