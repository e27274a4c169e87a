"""Door sides on hand-built views: a door on a cabinet body, a handle near its free edge.

The cabinet frame has x to the right, y up and z toward the camera; its front face is the
plane z = 0 and its body lies behind it. The door is hinged on its right edge (the side
the shipped network gets wrong), so its spec frame has x up (along the hinge), y from the
hinge toward the free edge (to the left) and z outward.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from yoeo_robot.geometry import rotation_about
from yoeo_robot.partfit.door_sides import (
    DoorSides,
    SideConfig,
    flip_edge,
    flip_face,
    orient_sides,
    side_evidence,
)
from yoeo_robot.parts import PartClass, PartEstimate
from yoeo_robot.perception.metrics import box_corners, flips, rotation_error_deg
from yoeo_robot.perception.postprocess import PostprocessConfig, run_postprocess

DOOR = int(PartClass.hinge_door)
HANDLE = int(PartClass.line_fixed_handle)
WIDTH, HEIGHT, THICK = 0.40, 0.60, 0.02  # door [m]
DEPTH = 0.25  # cabinet body behind the front [m]
HINGE_X = WIDTH / 2  # the hinge line runs up the door's right edge
# the camera looks at the cabinet from 1.2 m, turned 20 deg and tilted 15 deg
CAM_R = rotation_about([1, 0, 0], np.radians(15)) @ rotation_about([0, 1, 0], np.radians(20))
CAM_T = np.array([0.0, 0.0, 1.2])
# door frame -> cabinet frame when closed: x up, y to the left, z out
CLOSED_R = np.column_stack([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])


def to_camera(cab: np.ndarray) -> np.ndarray:
    """Cabinet-frame points (N,3) -> camera frame (x right, y down, z forward)."""
    flip = np.diag([1.0, -1.0, -1.0])  # cabinet z toward the camera = camera -z
    return (cab @ flip.T) @ CAM_R.T + CAM_T


def grid(lo, hi, step: float) -> np.ndarray:
    """Points (N,3) on a regular grid over the box [lo, hi] (one of its sides may be flat)."""
    pairs = zip(lo, hi, strict=True)
    axes = [np.arange(a, b + 1e-9, step) if b > a else np.array([a]) for a, b in pairs]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def door_view(open_deg: float, *, body: str = "box", handle: bool = True):
    """(points (N,3) camera frame, labels (N,), the true door, the true handle or None).

    ``body``: ``"box"`` the cabinet's back, sides, top and bottom behind the front, and the
    front strips around the door (its frame); ``"front"`` the front alone, a panel beside
    the hinge and the frame; ``"none"`` no body at all.
    """
    # door, open by open_deg about its hinge line (vertical, at x = HINGE_X, z = THICK/2)
    hinge = np.array([HINGE_X, 0.0, THICK / 2])
    swing = rotation_about([0.0, 1.0, 0.0], np.radians(open_deg))
    R_cab = swing @ CLOSED_R
    centre = swing @ (np.array([0.0, 0.0, THICK / 2]) - hinge) + hinge
    extents = np.array([HEIGHT, WIDTH, THICK])
    face = grid([-HEIGHT / 2, -WIDTH / 2, THICK / 2], [HEIGHT / 2, WIDTH / 2, THICK / 2], 0.01)
    door_cab = face @ R_cab.T + centre
    parts_cab = [door_cab]
    labels = [np.full(len(door_cab), DOOR)]
    if body in ("box", "front"):
        w, h = WIDTH / 2, HEIGHT / 2
        strips = [
            grid([-w - 0.03, -h - 0.03, 0], [w + 0.03, -h, 0], 0.01),  # the frame below
            grid([-w - 0.03, h, 0], [w + 0.03, h + 0.03, 0], 0.01),  # above
            grid([-w - 0.03, -h, 0], [-w, h, 0], 0.01),  # left
        ]
        if body == "front":
            strips.append(grid([w, -h, 0], [w + 0.30, h, 0], 0.01))  # a panel beside the hinge
        else:
            strips.append(grid([w, -h, 0], [w + 0.03, h, 0], 0.01))
            strips += [
                grid([-w, -h, -DEPTH], [w, h, -DEPTH], 0.02),  # back
                grid([-w, -h, -DEPTH], [-w, h, 0], 0.02),  # sides
                grid([w, -h, -DEPTH], [w, h, 0], 0.02),
                grid([-w, -h, -DEPTH], [w, -h, 0], 0.02),  # bottom and top
                grid([-w, h, -DEPTH], [w, h, 0], 0.02),
            ]
        body_cab = np.concatenate(strips)
        parts_cab.append(body_cab)
        labels.append(np.zeros(len(body_cab), int))
    true_handle = None
    if handle:
        # a bar along the free edge, 5 cm in from it, standing 2.5 cm off the outer face
        local = grid([-0.08, 0.15 - 0.01, 0.025], [0.08, 0.15 + 0.01, 0.045], 0.005)
        handle_cab = local @ R_cab.T + centre
        parts_cab.append(handle_cab)
        labels.append(np.full(len(handle_cab), HANDLE))
    points = to_camera(np.concatenate(parts_cab))
    labels = np.concatenate(labels)
    flip = np.diag([1.0, -1.0, -1.0])
    cam_R = CAM_R @ flip @ R_cab
    door = PartEstimate(
        class_id=DOOR,
        score=0.9,
        R=cam_R,
        t=to_camera(centre[None])[0],
        scale=float(np.linalg.norm(extents)),
        extents=extents,
        point_index=np.flatnonzero(labels == DOOR),
    ).with_prior_joint()
    if handle:
        index = np.flatnonzero(labels == HANDLE)
        true_handle = PartEstimate(
            class_id=HANDLE,
            score=0.9,
            R=cam_R,
            t=points[index].mean(axis=0),
            scale=0.17,
            extents=np.array([0.16, 0.02, 0.02]),
            point_index=index,
        ).with_prior_joint()
    return points, labels, door, true_handle


def assert_same_frame(a: PartEstimate, b: PartEstimate) -> None:
    assert rotation_error_deg(a.R, b.R, DOOR) == pytest.approx(0.0, abs=1e-6)
    np.testing.assert_allclose(a.t, b.t, atol=1e-12)
    np.testing.assert_allclose(a.extents, b.extents, atol=1e-12)
    np.testing.assert_allclose(a.joint_origin, b.joint_origin, atol=1e-9)
    np.testing.assert_allclose(a.joint_axis, b.joint_axis, atol=1e-9)


def test_flips_are_proper_rotations_that_keep_the_box():
    _, _, door, _ = door_view(0.0)
    corners = box_corners(door.R, door.t, door.extents)
    for flipped, face, edge in ((flip_face(door), True, None), (flip_edge(door), False, True)):
        assert np.linalg.det(flipped.R) == pytest.approx(1.0)
        np.testing.assert_allclose(flipped.R.T @ flipped.R, np.eye(3), atol=1e-12)
        assert flips(flipped.R, door.R, DOOR) == (face, edge)
        # the same box: same centre and extents, the same eight corners
        np.testing.assert_allclose(flipped.extents, door.extents)
        moved = box_corners(flipped.R, flipped.t, flipped.extents)
        gaps = np.linalg.norm(moved[:, None] - corners[None], axis=2).min(axis=1)
        assert gaps.max() < 1e-12
    # the hinge moves to the other long edge, the face keeps it
    width = door.extents[1]
    assert np.linalg.norm(flip_edge(door).joint_origin - door.joint_origin) == pytest.approx(width)
    assert np.linalg.norm(flip_face(door).joint_origin - door.joint_origin) == pytest.approx(0.0)


def test_a_handle_puts_the_hinge_on_the_far_edge():
    points, labels, door, handle = door_view(0.0)
    wrong = flip_edge(door)  # hinged on the left, as training doors are
    turned, note = orient_sides(wrong, points, labels, [wrong, handle])
    assert "handle" in note
    assert_same_frame(turned, door)
    # the right frame is left as it is (the same object)
    kept, note = orient_sides(door, points, labels, [door, handle])
    assert kept is door and note == "left as it was"


def test_the_body_behind_turns_a_reversed_face_back():
    points, labels, door, handle = door_view(0.0)
    wrong = flip_face(door)  # inner face taken for the outer one, hinge edge right
    evidence = side_evidence(wrong, points, labels, [])
    assert evidence.front > 6 * max(evidence.behind, 1)
    turned, note = orient_sides(wrong, points, labels, [wrong, handle])
    assert "face reversed" in note
    assert_same_frame(turned, door)
    assert orient_sides(door, points, labels, [door, handle])[0] is door


def test_both_sides_wrong_are_both_turned_back():
    points, labels, door, handle = door_view(0.0)
    wrong = flip_edge(flip_face(door))  # 180 deg about x
    turned, _ = orient_sides(wrong, points, labels, [wrong, handle])
    assert_same_frame(turned, door)


def test_an_open_doors_hinge_is_the_edge_beside_the_body():
    points, labels, door, _ = door_view(60.0, body="front", handle=False)
    evidence = side_evidence(door, points, labels, [])
    assert evidence.hinge_edge >= 50 and evidence.free_edge == 0
    wrong = flip_edge(door)
    turned, note = orient_sides(wrong, points, labels, [wrong])
    assert "body points at the edges" in note
    assert_same_frame(turned, door)
    assert orient_sides(door, points, labels, [door])[0] is door
    # the body's reading can be switched off
    off = SideConfig(body_edges=False)
    assert orient_sides(wrong, points, labels, [wrong], off)[0] is wrong


def test_a_closed_door_without_handle_keeps_the_networks_hinge():
    # a closed door's frame and carcass say nothing about its hinge: either frame stays
    points, labels, door, _ = door_view(0.0, handle=False)
    for frame in (door, flip_edge(door)):
        assert orient_sides(frame, points, labels, [frame])[0] is frame


def test_weak_evidence_leaves_the_networks_answer():
    points, labels, door, handle = door_view(0.0, body="none")
    wrong = flip_face(door)
    assert orient_sides(wrong, points, labels, [wrong])[0] is wrong  # no body, no handle
    # a handle in the middle of the door tells no edge
    middle = replace(handle, t=door.t + door.R[:, 2] * 0.035)
    wrong = flip_edge(door)
    assert orient_sides(wrong, points, labels, [wrong, middle])[0] is wrong
    # nor does one that is not on the door (a neighbour's, 30 cm beside it)
    beside = replace(handle, t=handle.t + door.R[:, 1] * 0.30)
    assert orient_sides(wrong, points, labels, [wrong, beside])[0] is wrong


def test_door_sides_turns_only_the_classes_given():
    points, labels, door, handle = door_view(0.0)
    wrong = flip_edge(door)
    parts, notes = DoorSides()([wrong, handle], points, labels, [DOOR])
    assert_same_frame(parts[0], door)
    assert parts[1] is handle and len(notes) == 1
    parts, notes = DoorSides()([wrong, handle], points, labels, [int(PartClass.hinge_lid)])
    assert parts[0] is wrong and notes == []


def network_outputs(points, labels, parts):
    """Per-point outputs a network would give for ``parts`` (offsets, NPCS in their frame)."""
    offsets = np.zeros_like(points)
    npcs = np.zeros_like(points)
    for part in parts:
        index = part.point_index
        offsets[index] = part.t - points[index]
        npcs[index] = (points[index] - part.t) @ part.R / part.scale
    return offsets, npcs


def test_postprocess_turns_the_door_unless_switched_off():
    points, labels, door, handle = door_view(0.0)
    wrong = flip_edge(door)  # the network's frame: hinged on the wrong edge
    offsets, npcs = network_outputs(points, labels, [wrong, handle])
    score = np.full(len(points), 0.9)

    def the_door(config):
        parts = run_postprocess(points, labels, score, offsets, npcs, config).parts
        doors = [p for p in parts if p.class_id == DOOR]
        assert len(doors) == 1
        return doors[0]

    on = the_door(PostprocessConfig())
    assert rotation_error_deg(on.R, door.R, DOOR) < 5.0
    assert flips(on.R, door.R, DOOR) == (False, False)
    off = the_door(PostprocessConfig(side_classes=[]))
    assert flips(off.R, door.R, DOOR) == (False, True)
    # the box itself is the same either way
    np.testing.assert_allclose(on.t, off.t, atol=1e-9)
    np.testing.assert_allclose(on.extents, off.extents, atol=1e-9)
