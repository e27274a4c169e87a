"""Metrics on cases with known answers: IoU values, symmetric rotation errors, matching."""

from __future__ import annotations

import numpy as np
import pytest

from yoeo_robot.geometry import rotation_about
from yoeo_robot.parts import JointType, PartClass, PartEstimate
from yoeo_robot.perception.metrics import (
    MetricAccumulator,
    axis_line_distance_m,
    box_intersection_volume,
    box_iou,
    flips,
    match_parts,
    rotation_error_deg,
)
from yoeo_robot.scene import Scene

I3 = np.eye(3)
ONES = np.ones(3)
Z = np.zeros(3)


# ---------------------------------------------------------------- IoU


def test_iou_known_values():
    assert box_iou(I3, Z, ONES, I3, Z, ONES) == pytest.approx(1.0, abs=1e-12)
    assert box_iou(I3, Z, ONES, I3, [0.5, 0, 0], ONES) == pytest.approx(1 / 3, abs=1e-12)
    assert box_iou(I3, Z, ONES, I3, [0.5, 0.5, 0], ONES) == pytest.approx(0.25 / 1.75, abs=1e-12)
    assert box_iou(I3, Z, ONES, I3, Z, 0.5 * ONES) == pytest.approx(1 / 8, abs=1e-12)
    assert box_iou(I3, Z, ONES, I3, [1.0, 0, 0], ONES) == 0.0  # touching faces
    assert box_iou(I3, Z, ONES, I3, [3.0, 0, 0], ONES) == 0.0
    # unit cube and the same cube turned 45 deg about z: octagon prism of area 2(sqrt2 - 1)
    inter = 2 * (np.sqrt(2) - 1)
    R45 = rotation_about([0, 0, 1], np.pi / 4)
    assert box_iou(I3, Z, ONES, R45, Z, ONES) == pytest.approx(inter / (2 - inter), abs=1e-12)
    # a 2x1x1 box against itself turned 90 deg about z: a unit cube in common
    R90 = rotation_about([0, 0, 1], np.pi / 2)
    e = np.array([2.0, 1.0, 1.0])
    assert box_iou(I3, Z, e, R90, Z, e) == pytest.approx(1 / 3, abs=1e-12)


def test_iou_is_invariant_to_a_common_rigid_motion(rng):
    for _ in range(5):
        R = rotation_about(rng.normal(size=3), rng.uniform(0, np.pi))
        t = rng.normal(size=3)
        shift = R @ np.array([0.5, 0.0, 0.0])
        assert box_iou(R, t, ONES, R, t, ONES) == pytest.approx(1.0, abs=1e-9)
        assert box_iou(R, t, ONES, R, t + shift, ONES) == pytest.approx(1 / 3, abs=1e-9)


def test_intersection_volume_matches_monte_carlo(rng):
    R_a = rotation_about(rng.normal(size=3), 0.7)
    R_b = rotation_about(rng.normal(size=3), 1.9)
    e_a, e_b = np.array([0.5, 0.3, 0.2]), np.array([0.4, 0.4, 0.25])
    t_a, t_b = np.zeros(3), np.array([0.05, -0.04, 0.03])
    volume = box_intersection_volume(R_a, t_a, e_a, R_b, t_b, e_b)
    samples = (rng.random((400_000, 3)) - 0.5) * e_a @ R_a.T + t_a
    inside_b = np.all(np.abs((samples - t_b) @ R_b) <= e_b / 2, axis=1)
    estimate = inside_b.mean() * np.prod(e_a)
    assert volume == pytest.approx(estimate, rel=0.01)


# ---------------------------------------------------------------- rotation errors


def test_rotation_error_plain_and_symmetric():
    R = rotation_about([0.3, -0.2, 0.9], 1.1)
    drawer, handle, knob = (
        int(PartClass.slider_drawer),
        int(PartClass.hinge_handle),
        int(PartClass.round_fixed_handle),
    )
    tilt10 = R @ rotation_about([1, 0, 0], np.radians(10))
    assert rotation_error_deg(R, R, drawer) == pytest.approx(0.0, abs=1e-6)
    assert rotation_error_deg(tilt10, R, drawer) == pytest.approx(10.0, abs=1e-9)
    flipped = R @ rotation_about([0, 0, 1], np.pi)
    assert rotation_error_deg(flipped, R, drawer) == pytest.approx(180.0, abs=1e-6)
    assert rotation_error_deg(flipped, R, handle) == pytest.approx(0.0, abs=1e-6)
    flipped_tilted = flipped @ rotation_about([1, 0, 0], np.radians(10))
    assert rotation_error_deg(flipped_tilted, R, handle) == pytest.approx(10.0, abs=1e-6)
    spun = R @ rotation_about([0, 0, 1], 0.77)
    assert rotation_error_deg(spun, R, knob) == pytest.approx(0.0, abs=1e-6)
    assert rotation_error_deg(spun, R, drawer) == pytest.approx(np.degrees(0.77))
    assert rotation_error_deg(spun @ rotation_about([0, 1, 0], np.radians(10)), R, knob) == (
        pytest.approx(10.0, abs=1e-9)
    )


def test_axis_line_distance():
    d = axis_line_distance_m(
        origin_pred=np.array([0.0, 0.03, 5.0]),
        axis_pred=np.array([0.0, 0.0, 2.0]),
        origin_gt=np.zeros(3),
        axis_gt=np.array([0.0, 0.0, 1.0]),
        centre_gt=np.array([0.2, 0.0, 0.4]),
    )
    assert d == pytest.approx(0.03)


# ---------------------------------------------------------------- accumulator


def part_points(R, t, size, n, rng):
    """Points on the face at +z/2 of a box (its front), with their NPCS."""
    local = (rng.random((n, 3)) - 0.5) * size
    local[:, 2] = size[2] / 2
    return local @ R.T + t, local / np.linalg.norm(size)


def two_part_scene(rng, *, hidden_third: bool = False) -> Scene:
    """A door (revolute, hinge along its x) and a z180 bucket handle; a third part unseen."""
    R_door = rotation_about([0, 1, 0], 0.3) @ np.diag([1.0, -1.0, -1.0])
    R_handle = rotation_about([1, 0, 0], -0.4)
    specs = [
        (int(PartClass.hinge_door), R_door, np.array([0.0, 0.0, 1.0]), np.array([0.5, 0.4, 0.02])),
        (
            int(PartClass.hinge_handle),
            R_handle,
            np.array([0.5, 0.1, 1.2]),
            np.array([0.2, 0.02, 0.1]),
        ),
        (int(PartClass.slider_drawer), I3, np.array([-0.6, 0.0, 1.0]), np.array([0.3, 0.1, 0.3])),
    ]
    pts, sem, inst, npcs = [], [], [], []
    for k, (cls, R, t, size) in enumerate(specs):
        if k == 2 and hidden_third:
            continue
        p, q = part_points(R, t, size, 200, rng)
        pts.append(p)
        npcs.append(q)
        sem.append(np.full(200, cls))
        inst.append(np.full(200, k))
    pts.append(rng.normal(0, 0.05, (100, 3)) + np.array([0.0, 0.5, 1.5]))
    npcs.append(np.zeros((100, 3)))
    sem.append(np.zeros(100, int))
    inst.append(np.full(100, -1))
    k = len(specs)
    jt = np.array([JointType.revolute, JointType.revolute, JointType.prismatic], np.int8)
    axis = np.stack(
        [R[:, 0] if j == 1 else R[:, 2] for (_, R, _, _), j in zip(specs, jt, strict=True)]
    )
    origin = np.stack(
        [
            R @ np.array([0.0, -size[1] / 2, 0.0]) + t
            if c == PartClass.hinge_door
            else (R @ np.array([0, 0, -size[2] / 2]) + t if j == 1 else t)
            for (c, R, t, size), j in zip(specs, jt, strict=True)
        ]
    )
    return Scene(
        points=np.concatenate(pts).astype(np.float32),
        semantic=np.concatenate(sem).astype(np.int16),
        instance=np.concatenate(inst).astype(np.int16),
        npcs=np.concatenate(npcs).astype(np.float32),
        part_class=np.array([s[0] for s in specs], np.int16),
        part_R=np.stack([s[1] for s in specs]).astype(np.float32),
        part_t=np.stack([s[2] for s in specs]).astype(np.float32),
        part_scale=np.array([np.linalg.norm(s[3]) for s in specs], np.float32),
        part_size=np.stack([s[3] for s in specs]).astype(np.float32),
        joint_type=jt,
        joint_origin=origin.astype(np.float32),
        joint_axis=axis.astype(np.float32),
        joint_state=np.zeros(k, np.float32),
    )


def perfect(scene: Scene) -> list[PartEstimate]:
    visible = set(np.unique(scene.instance[scene.instance >= 0]).tolist())
    return [
        PartEstimate(
            class_id=int(scene.part_class[k]),
            score=0.9,
            R=scene.part_R[k].astype(float),
            t=scene.part_t[k].astype(float),
            scale=float(scene.part_scale[k]),
            extents=scene.part_size[k].astype(float),
        ).with_prior_joint()
        for k in range(scene.num_parts)
        if k in visible
    ]


def test_perfect_prediction_scores_perfectly(rng):
    scene = two_part_scene(rng)
    acc = MetricAccumulator()
    acc.add(scene, perfect(scene), scene.semantic.copy())
    s = acc.summary()
    o = s["overall"]
    assert o["n_gt"] == 3 and o["n_pred"] == 3 and o["n_matched"] == 3
    for key in ("R_e_deg", "T_e_m", "S_e_m", "axis_err_deg", "axis_dist_m"):
        assert o[key] == pytest.approx(0.0, abs=1e-4), key
    for key in ("miou", "a5", "a10", "recall", "precision", "seg_miou"):
        assert o[key] == pytest.approx(100.0, abs=1e-3), key
    assert set(s["per_class"]) == {"hinge_door", "hinge_handle", "slider_drawer"}
    assert s["per_class"]["hinge_door"]["seg_miou"] == pytest.approx(100.0)


def test_ten_degree_rotation_and_shift(rng):
    scene = two_part_scene(rng)
    preds = perfect(scene)
    door = preds[0]
    # turn the door 10 deg about its own hinge direction (x): the axis error stays 0
    preds[0] = PartEstimate(
        class_id=door.class_id,
        score=door.score,
        R=door.R @ rotation_about([1, 0, 0], np.radians(10)),
        t=door.t,
        scale=door.scale,
        extents=door.extents,
    ).with_prior_joint()
    # shift the drawer 6 cm: inside A10, outside A5
    drawer = preds[2]
    preds[2] = PartEstimate(
        class_id=drawer.class_id,
        score=drawer.score,
        R=drawer.R,
        t=drawer.t + np.array([0.06, 0.0, 0.0]),
        scale=drawer.scale,
        extents=drawer.extents,
    ).with_prior_joint()
    acc = MetricAccumulator()
    acc.add(scene, preds)
    s = acc.summary()
    door_block = s["per_class"]["hinge_door"]
    assert door_block["R_e_deg"] == pytest.approx(10.0, abs=1e-4)
    assert door_block["a5"] == 0.0 and door_block["a10"] == 100.0
    assert door_block["axis_err_deg"] == pytest.approx(0.0, abs=1e-3)
    drawer_block = s["per_class"]["slider_drawer"]
    assert drawer_block["T_e_m"] == pytest.approx(0.06, abs=1e-6)
    assert drawer_block["a5"] == 0.0 and drawer_block["a10"] == 100.0
    assert drawer_block["miou"] == pytest.approx(100 * 0.24 / 0.36, abs=1e-3)
    o = s["overall"]
    assert o["a5"] == pytest.approx(100 / 3)  # only the handle class
    assert o["a10"] == pytest.approx(100.0)
    assert o["R_e_deg"] == pytest.approx(10.0 / 3, abs=1e-4)
    assert s["per_class"]["hinge_door"]["seg_miou"] is None  # no labels given


def test_flipped_symmetric_handle_scores_zero_degrees(rng):
    scene = two_part_scene(rng)
    preds = perfect(scene)
    h = preds[1]
    flipped = PartEstimate(
        class_id=h.class_id,
        score=h.score,
        R=h.R @ rotation_about([0, 0, 1], np.pi),
        t=h.t,
        scale=h.scale,
        extents=h.extents,
    ).with_prior_joint()
    acc = MetricAccumulator()
    acc.add(scene, [preds[0], flipped, preds[2]])
    block = acc.summary()["per_class"]["hinge_handle"]
    assert block["R_e_deg"] == pytest.approx(0.0, abs=1e-4)
    assert block["miou"] == pytest.approx(100.0)
    assert block["axis_err_deg"] == pytest.approx(0.0, abs=1e-3)  # sign flip ignored (z180)
    assert block["axis_dist_m"] == pytest.approx(0.0, abs=1e-6)


def test_matching_false_positives_class_and_visibility(rng):
    scene = two_part_scene(rng, hidden_third=True)
    preds = perfect(scene)
    assert len(preds) == 2
    duplicate = preds[0]
    wrong_class = PartEstimate(
        class_id=int(PartClass.hinge_lid),
        score=0.99,
        R=preds[0].R,
        t=preds[0].t,
        scale=preds[0].scale,
        extents=preds[0].extents,
    )
    far = PartEstimate(
        class_id=int(PartClass.hinge_door),
        score=0.95,
        R=preds[0].R,
        t=preds[0].t + 2.0,
        scale=preds[0].scale,
        extents=preds[0].extents,
    )
    all_preds = [*preds, duplicate, wrong_class, far]
    matches = match_parts(all_preds, [preds[0], preds[1]])
    assert sorted((i, j) for i, j, _ in matches) == [(0, 0), (1, 1)]
    acc = MetricAccumulator()
    acc.add(scene, all_preds)
    o = acc.summary()["overall"]
    assert o["n_gt"] == 2  # the hidden drawer is ignored
    assert o["n_pred"] == 5 and o["n_matched"] == 2
    assert o["recall"] == pytest.approx(100.0)
    assert o["precision"] == pytest.approx(40.0)
    assert acc.summary()["per_class"]["hinge_lid"]["a5"] is None


def test_segmentation_miou_from_the_confusion_matrix(rng):
    scene = two_part_scene(rng)
    labels = scene.semantic.astype(int).copy()
    door = np.flatnonzero(labels == PartClass.hinge_door)
    labels[door[:50]] = 0  # 50 of 200 door points called background
    acc = MetricAccumulator()
    acc.add(scene, perfect(scene), labels)
    s = acc.summary()
    assert s["per_class"]["hinge_door"]["seg_miou"] == pytest.approx(75.0)
    background_iou = 100 / 150
    expected = (background_iou + 0.75 + 1.0 + 1.0) / 4 * 100
    assert s["overall"]["seg_miou"] == pytest.approx(expected)


# ---------------------------------------------------------------- flips


def turned(part: PartEstimate, axis, angle_deg: float) -> PartEstimate:
    """``part`` turned by ``angle_deg`` about its own ``axis`` (box-frame direction)."""
    return PartEstimate(
        class_id=part.class_id,
        score=part.score,
        R=part.R @ rotation_about(axis, np.radians(angle_deg)),
        t=part.t,
        scale=part.scale,
        extents=part.extents,
    ).with_prior_joint()


def test_flips_of_a_single_pair():
    R = rotation_about([0.2, 0.5, -0.3], 0.8)
    door, handle = int(PartClass.hinge_door), int(PartClass.hinge_handle)
    assert flips(R, R, door) == (False, False)
    assert flips(R @ rotation_about([1, 0, 0], np.pi), R, door) == (True, None)
    assert flips(R @ rotation_about([0, 0, 1], np.pi), R, door) == (False, True)
    # 91 deg about x reverses z; 89 deg does not, nor y
    assert flips(R @ rotation_about([1, 0, 0], np.radians(91)), R, door)[0] is True
    assert flips(R @ rotation_about([1, 0, 0], np.radians(89)), R, door) == (False, False)
    # a symmetric class has no flips
    assert flips(R @ rotation_about([1, 0, 0], np.pi), R, handle) == (None, None)


def test_flip_rates_per_class_and_overall(rng):
    scene = two_part_scene(rng)
    door, handle, drawer = perfect(scene)
    acc = MetricAccumulator()
    acc.add(scene, [door, handle, drawer])
    s = acc.summary()
    for name in ("hinge_door", "slider_drawer"):
        assert s["per_class"][name]["face_flip"] == 0.0
        assert s["per_class"][name]["edge_flip"] == 0.0
    assert s["per_class"]["hinge_handle"]["face_flip"] is None
    assert s["overall"]["face_flip"] == 0.0 and s["overall"]["edge_flip"] == 0.0

    # the door turned in its face (hinge on the free edge), the drawer front to back, the
    # bucket handle by its own symmetry: the boxes are the same, so all three still match
    acc = MetricAccumulator()
    acc.add(
        scene,
        [
            turned(door, [0, 0, 1], 180),
            turned(handle, [0, 0, 1], 180),
            turned(drawer, [0, 1, 0], 180),
        ],
    )
    s = acc.summary()
    assert s["overall"]["n_matched"] == 3
    assert s["per_class"]["hinge_door"]["face_flip"] == 0.0
    assert s["per_class"]["hinge_door"]["edge_flip"] == 100.0
    assert s["per_class"]["slider_drawer"]["face_flip"] == 100.0
    assert s["per_class"]["slider_drawer"]["edge_flip"] is None  # not judged when face-flipped
    assert s["per_class"]["hinge_handle"]["edge_flip"] is None
    # pooled over the door and the drawer: one of two face-flipped, the other edge-flipped
    assert s["overall"]["face_flip"] == pytest.approx(50.0)
    assert s["overall"]["edge_flip"] == pytest.approx(100.0)
