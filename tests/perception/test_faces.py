"""Parts mounted on a face: z from the face's plane, a line handle's x along its bar."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from yoeo_robot.geometry import rotation_about
from yoeo_robot.partfit import mounted
from yoeo_robot.partfit.drawer import depth_from_body
from yoeo_robot.partfit.geometry import face_plane
from yoeo_robot.partfit.mounted import DISK_SPAN_FRACTION, disk_span_fraction, split_on_face
from yoeo_robot.partfit.panels import centre_on_outline, snap_to_outline, square_to_face
from yoeo_robot.partfit.registry import DRAWER_DEPTH_RATIO, mount_fitter
from yoeo_robot.parts import PartClass, PartEstimate
from yoeo_robot.perception.postprocess import PostprocessConfig, run_postprocess


def mount_on_face(part, points, label, npcs, rng):
    """The camera stage's fitter of the part's class, with the generator given."""
    fitter = mount_fitter(part.class_name)
    return mounted.mount_on_face(
        part, points, label, npcs, rng, shape=fitter.shape, spans_face=fitter.spans_face
    )


# a door 1 m in front of the camera, turned 30 deg about the vertical; its outward normal
# points back toward the camera
DOOR_R = rotation_about([0, 1, 0], np.deg2rad(30.0)) @ np.diag([1.0, -1.0, -1.0])
DOOR_T = np.array([0.0, 0.0, 1.0])


def _on_door(local: np.ndarray) -> np.ndarray:
    return local @ DOOR_R.T + DOOR_T


def _scene(rng, size, n_part=60, n_face=1500, noise=0.001):
    """Door points (label 4) around a box part standing on it (size (3,), label given
    later): part points on its front and sides, door points on the plane z = 0 of the door."""
    face = np.column_stack([rng.uniform(-0.25, 0.25, (n_face, 2)), np.zeros(n_face)])
    box = (rng.random((n_part, 3)) - 0.5) * size
    box[:, 2] = size[2] / 2  # the part's front face
    box[: n_part // 3, 0] = np.sign(box[: n_part // 3, 0]) * size[0] / 2  # its sides
    part_local = box + np.array([0.0, 0.0, size[2] / 2])  # standing on the door
    local = np.concatenate([part_local, face])
    points = _on_door(local) + rng.normal(0.0, noise, local.shape)
    npcs = np.zeros_like(points)
    npcs[:n_part] = (part_local - [0.0, 0.0, size[2] / 2]) / np.linalg.norm(size)
    return points, npcs


def _estimate(class_id, R, size, n_part=60):
    t = _on_door(np.array([0.0, 0.0, size[2] / 2]))
    return PartEstimate(
        class_id=int(class_id),
        score=0.5,
        R=R,
        t=t + 0.01,
        scale=float(np.linalg.norm(size)),
        extents=np.asarray(size, float),
        point_index=np.arange(n_part),
    ).with_prior_joint()


def _angle(a, b):
    return float(np.rad2deg(np.arccos(np.clip(abs(np.dot(a, b)), 0.0, 1.0))))


def test_a_knob_takes_the_doors_normal_as_its_axis():
    rng = np.random.default_rng(0)
    size = np.array([0.035, 0.035, 0.03])
    points, npcs = _scene(rng, size)
    label = np.r_[np.full(60, int(PartClass.hinge_knob)), np.full(len(points) - 60, 4)]
    tilted = DOOR_R @ rotation_about([1, 0, 0], np.deg2rad(35.0))  # the network's 35 deg off
    part = _estimate(PartClass.hinge_knob, tilted, size)
    mounted = mount_on_face(part, points, label, npcs, rng)
    outward = DOOR_R[:, 2]
    assert _angle(mounted.R[:, 2], outward) < 1.0
    assert np.dot(mounted.R[:, 2], outward) > 0  # outward, toward the camera
    assert np.allclose(mounted.R.T @ mounted.R, np.eye(3), atol=1e-9)
    assert np.linalg.det(mounted.R) > 0
    # the centre comes from the part's NPCS in the new frame: the knob's true centre
    assert np.linalg.norm(mounted.t - _on_door(np.array([0.0, 0.0, size[2] / 2]))) < 0.003
    # the knob's joint (the class prior: about z) follows the new axis
    assert _angle(mounted.joint_axis, outward) < 1.0


@pytest.mark.parametrize(("turn_deg", "along_bar"), [(40.0, True), (5.0, False)])
def test_a_line_handle_runs_along_its_bar_unless_the_network_is_close(turn_deg, along_bar):
    rng = np.random.default_rng(1)
    size = np.array([0.16, 0.02, 0.03])
    points, npcs = _scene(rng, size, n_part=120)
    label = np.r_[np.full(120, 1), np.full(len(points) - 120, 4)]
    turned = DOOR_R @ rotation_about([0, 0, 1], np.deg2rad(turn_deg))
    part = _estimate(PartClass.line_fixed_handle, turned, size, n_part=120)
    mounted = mount_on_face(part, points, label, npcs, rng)
    bar = DOOR_R[:, 0]
    assert _angle(mounted.R[:, 2], DOOR_R[:, 2]) < 1.0
    if along_bar:
        assert _angle(mounted.R[:, 0], bar) < 2.0
    else:  # the network's x, only made normal to the face's normal
        assert abs(_angle(mounted.R[:, 0], bar) - turn_deg) < 1.0


def test_a_mounted_parts_extents_leave_out_the_face_points_it_took_in():
    rng = np.random.default_rng(4)
    size = np.array([0.16, 0.02, 0.03])
    points, npcs = _scene(rng, size, n_part=120)
    # the clustering took in 12 door points beside the bar, 3-5 cm across it
    beside = np.column_stack(
        [rng.uniform(-0.08, 0.08, 12), rng.choice([-1, 1], 12) * rng.uniform(0.03, 0.05, 12)]
    )
    leaked = _on_door(np.column_stack([beside, np.zeros(12)]))
    points = np.concatenate([points[:120], leaked, points[120:]])
    npcs = np.concatenate([npcs[:120], np.zeros((12, 3)), npcs[120:]])
    label = np.r_[np.full(132, 1), np.full(len(points) - 132, 4)]
    turned = DOOR_R @ rotation_about([1, 0, 0], np.deg2rad(20.0))
    part = replace(_estimate(PartClass.line_fixed_handle, turned, size), point_index=np.arange(132))
    mounted = mount_on_face(part, points, label, npcs, rng)
    assert _angle(mounted.R[:, 2], DOOR_R[:, 2]) < 1.0
    # across the bar: its own 2 cm, not the 6-10 cm the leaked points span
    assert mounted.extents[1] == pytest.approx(size[1], abs=0.004)


def test_a_mounted_parts_box_stands_on_its_face():
    """Aligned as the face says (the rotation stays), but its centre 1 cm off the face and
    its front blurred by 3 mm of depth noise: the box reaches from the face's plane to the
    front."""
    rng = np.random.default_rng(5)
    size = np.array([0.035, 0.035, 0.03])
    points, npcs = _scene(rng, size)
    points[:60] += np.outer(rng.normal(0.0, 0.003, 60), DOOR_R[:, 2])
    label = np.r_[np.full(60, int(PartClass.hinge_knob)), np.full(len(points) - 60, 4)]
    part = _estimate(PartClass.hinge_knob, DOOR_R, size)
    mounted = mount_on_face(part, points, label, npcs, rng)
    np.testing.assert_allclose(mounted.R, DOOR_R)
    height = (mounted.t - DOOR_T) @ DOOR_R[:, 2]  # of its centre above the door's plane
    assert height - mounted.extents[2] / 2 == pytest.approx(0.0, abs=0.002)  # its back
    assert mounted.extents[2] == pytest.approx(size[2], abs=0.005)  # 1.3 sigma of noise
    assert abs(height - size[2] / 2) < 0.003
    assert np.linalg.norm(part.t - mounted.t) > 0.005


def test_a_plane_far_behind_the_part_is_not_its_back():
    """A wall 7 cm behind a handle (the body behind a recessed panel) gives its axis, not
    its box: the box keeps its depth from the handle's own points."""
    rng = np.random.default_rng(7)
    size = np.array([0.16, 0.02, 0.03])
    points, npcs = _scene(rng, size, n_part=120)
    points[120:] -= 0.07 * DOOR_R[:, 2]  # the face's points 7 cm further back
    label = np.r_[np.full(120, 1), np.full(len(points) - 120, 4)]
    part = _estimate(PartClass.line_fixed_handle, DOOR_R, size, n_part=120)
    mounted = mount_on_face(part, points, label, npcs, rng)
    height = (mounted.t - DOOR_T) @ DOOR_R[:, 2]  # of its centre above the true face
    assert height - mounted.extents[2] / 2 > -0.05  # its back short of the wall at -7 cm
    assert abs(height - size[2] / 2) < 0.015  # the aligned centre's error (14 mm here) at most


def test_a_line_handles_box_holds_the_span_of_its_bar():
    rng = np.random.default_rng(6)
    size = np.array([0.16, 0.02, 0.03])
    points, npcs = _scene(rng, size, n_part=120)
    label = np.r_[np.full(120, 1), np.full(len(points) - 120, 4)]
    part = _estimate(PartClass.line_fixed_handle, DOOR_R, size, n_part=120)
    part = replace(part, t=part.t + 0.03 * DOOR_R[:, 0])  # 3 cm along the bar
    mounted = mount_on_face(part, points, label, npcs, rng)
    true_t = _on_door(np.array([0.0, 0.0, size[2] / 2]))
    along = (mounted.t - true_t) @ DOOR_R[:, 0]
    across = (mounted.t - true_t) @ DOOR_R[:, 1]
    assert abs(along) < 0.004 and abs(across) < 0.003
    np.testing.assert_allclose(mounted.extents[1:], size[1:], atol=0.005)
    # a third of this bar's points lie on its two ends, so its span, grown as for points
    # spread evenly along it (by 1 / 0.98), comes out 4 % long
    assert mounted.extents[0] == pytest.approx(size[0] / 0.98, abs=0.004)


def test_a_line_handles_box_leaves_out_the_depth_noise_of_its_side_seen_at_a_slant():
    """A 2 cm bar seen 45 deg off its face's normal, across the bar: the camera sees its top
    and the side facing it. The depth noise (2 mm, along the rays) pushes half of that
    side's points out toward the camera, past the bar; its box still spans the bar."""
    rng = np.random.default_rng(12)
    size = np.array([0.16, 0.02, 0.03])
    a = np.deg2rad(45.0)
    x, z = np.array([1.0, 0.0, 0.0]), np.array([0.0, -np.sin(a), -np.cos(a)])
    R = np.stack([x, np.cross(z, x), z], axis=1)  # y = z x x; the camera is on its -y side
    base = np.array([0.0, 0.0, 0.8])  # the face's point below the bar's middle
    top = np.column_stack(
        [rng.uniform(-0.08, 0.08, 150), rng.uniform(-0.01, 0.01, 150), np.full(150, 0.03)]
    )
    side = np.column_stack(
        [rng.uniform(-0.08, 0.08, 200), np.full(200, -0.01), rng.uniform(0.0, 0.03, 200)]
    )
    face = np.column_stack([rng.uniform(-0.2, 0.2, (4000, 2)), np.zeros(4000)])
    face = face[(np.abs(face[:, 0]) > 0.08) | (face[:, 1] < -0.01) | (face[:, 1] > 0.04)]
    local = np.concatenate([top, side, face])
    points = local @ R.T + base
    rays = points / np.linalg.norm(points, axis=1, keepdims=True)
    points += rays * rng.normal(0.0, 0.002, (len(points), 1))
    n_part = len(top) + len(side)
    centre = np.array([0.0, 0.0, size[2] / 2])
    npcs = np.zeros_like(points)
    npcs[:n_part] = (local[:n_part] - centre) / np.linalg.norm(size)
    label = np.r_[np.full(n_part, int(PartClass.line_fixed_handle)), np.full(len(face), 4)]
    true_t = base + R @ centre
    part = PartEstimate(
        class_id=int(PartClass.line_fixed_handle),
        score=0.5,
        R=R,
        t=true_t + 0.005,
        scale=float(np.linalg.norm(size)),
        extents=size,
        point_index=np.arange(n_part),
    ).with_prior_joint()
    mounted = mount_on_face(part, points, label, npcs, rng)
    assert mounted.extents[1] == pytest.approx(size[1], abs=0.002)
    assert abs((mounted.t - true_t) @ R[:, 1]) < 0.0015
    # and seen from the other side, the same: the camera's side is the bar's +y side
    flipped = replace(part, R=R @ np.diag([-1.0, -1.0, 1.0])).with_prior_joint()
    mounted = mount_on_face(flipped, points, label, npcs, rng)
    assert mounted.extents[1] == pytest.approx(size[1], abs=0.002)
    assert abs((mounted.t - true_t) @ R[:, 1]) < 0.0015


def _missed(points, n_part, keep, extra_local):
    """Only the part points with ``keep(local)`` labelled as the part, the rest of it as the
    door's, and ``extra_local`` (M,3) points of another protrusion added as the door's."""
    local = (points[:n_part] - DOOR_T) @ DOOR_R
    own = np.flatnonzero(keep(local))
    points = np.concatenate([points, _on_door(extra_local)])
    label = np.full(len(points), 4)
    return points, label, own


def test_a_knob_takes_in_the_points_of_it_the_network_missed():
    """The network labelled only the middle of a 4 cm knob: the points standing off the
    door beside it are its own too, up to 1 cm beyond them; a second knob 5 cm away is
    not. Its box is as wide along y as along x."""
    rng = np.random.default_rng(8)
    size = np.array([0.04, 0.04, 0.03])
    # the door as densely sampled as the knob, as a camera sees them
    points, npcs = _scene(rng, size, n_part=100, n_face=16000)
    other = np.column_stack([rng.uniform(0.06, 0.08, 30), rng.uniform(-0.01, 0.01, 30)])
    other = np.column_stack([other, np.full(30, 0.03)])
    points, label, own = _missed(
        points, 100, lambda q: np.all(np.abs(q[:, :2]) < 0.012, axis=1), other
    )
    npcs = np.concatenate([npcs, np.zeros((30, 3))])
    label[own] = int(PartClass.hinge_knob)
    part = replace(_estimate(PartClass.hinge_knob, DOOR_R, size), point_index=own)
    mounted = mount_on_face(part, points, label, npcs, rng)
    # its points span it whole (a third of them on its sides along x), and the box grows
    # that span as for a round face's (a disk's 1-99 % span is 0.934 of its width)
    assert mounted.extents[0] == pytest.approx(size[0] / DISK_SPAN_FRACTION, abs=0.004)
    assert mounted.extents[1] == pytest.approx(mounted.extents[0], abs=1e-12)
    true_t = _on_door(np.array([0.0, 0.0, size[2] / 2]))
    assert np.linalg.norm((mounted.t - true_t) @ DOOR_R[:, :2]) < 0.003


def _knob_row(rng, xs, radius=0.015, height=0.025, n_knob=80, noise=0.001, side=1 / 3):
    """Knobs (cylinders on the door, axes along its normal; ``side`` of their points on the
    side wall) at ``xs`` along the door's x, on a door sampled as densely; returns the
    points, the knobs' labels (ids 1, 2, ... by x; 0 for the door) and their true centres
    (camera frame)."""
    n_face = 12000
    face = np.column_stack([rng.uniform(-0.2, 0.2, (n_face, 2)), np.zeros(n_face)])
    local, which = [], []
    for k, x in enumerate(xs, start=1):
        angle = rng.uniform(0.0, 2.0 * np.pi, n_knob)
        r = radius * np.sqrt(rng.random(n_knob))
        cap = np.column_stack([x + r * np.cos(angle), r * np.sin(angle), np.full(n_knob, height)])
        wall = int(n_knob * side)  # on its side wall, seen at the view's slant
        cap[:wall, :2] = np.column_stack([np.cos(angle[:wall]), np.sin(angle[:wall])]) * radius
        cap[:wall, 0] += x
        cap[:wall, 2] = rng.uniform(0.0, height, wall)
        local.append(cap)
        which.append(np.full(n_knob, k))
        face = face[np.hypot(face[:, 0] - x, face[:, 1]) > radius]  # hidden under it
    local, which = (
        np.concatenate([face, *local]),
        np.concatenate([np.zeros(len(face), int), *which]),
    )
    points = _on_door(local) + rng.normal(0.0, noise, local.shape)
    centres = [_on_door(np.array([x, 0.0, height / 2])) for x in xs]
    return points, which, centres


def _knob_part(points, own, size):
    """A knob's estimate on the door, centred on the points ``own``."""
    part = _estimate(PartClass.hinge_knob, DOOR_R, np.asarray(size, float))
    return replace(part, t=points[own].mean(axis=0), point_index=own).with_prior_joint()


def test_a_row_of_knobs_clustered_as_one_splits_into_one_part_each():
    """Three 3 cm knobs 6 cm apart (3 cm between them), clustered as one part with some
    door points between them: one part per knob, each centred on it and as wide as it."""
    rng = np.random.default_rng(11)
    points, which, centres = _knob_row(rng, [-0.06, 0.0, 0.06])
    label = np.where(which > 0, int(PartClass.hinge_knob), 4)
    between = np.flatnonzero((which == 0) & (np.abs(((points - DOOR_T) @ DOOR_R)[:, 1]) < 0.01))
    own = np.sort(
        np.concatenate(
            [
                np.flatnonzero(which > 0),
                between[np.abs(((points[between] - DOOR_T) @ DOOR_R)[:, 0]) < 0.06],
            ]
        )
    )
    label[own] = int(PartClass.hinge_knob)
    npcs = np.zeros_like(points)
    part = _knob_part(points, own, [0.15, 0.03, 0.025])
    pieces = split_on_face(part, points, label, rng)
    assert len(pieces) == 3
    mounted = [mount_on_face(p, points, label, npcs, rng) for p in pieces]
    found = sorted(mounted, key=lambda p: float((p.t - DOOR_T) @ DOOR_R[:, 0]))
    for piece, centre in zip(found, centres, strict=True):
        assert piece.class_id == part.class_id and piece.score == part.score
        assert np.linalg.norm(piece.t - centre) < 0.003
        assert piece.extents[0] == pytest.approx(0.03, abs=0.004)
        assert piece.extents[2] == pytest.approx(0.025, abs=0.004)
    # every point of the part goes to one piece
    assert sorted(np.concatenate([p.point_index for p in pieces]).tolist()) == own.tolist()


def test_one_knob_is_not_split():
    rng = np.random.default_rng(12)
    points, which, _ = _knob_row(rng, [0.0], radius=0.028)
    label = np.where(which > 0, int(PartClass.hinge_knob), 4)
    part = _knob_part(points, np.flatnonzero(which > 0), [0.056, 0.056, 0.025])
    assert split_on_face(part, points, label, rng) == [part]


def test_the_postprocessing_splits_a_row_of_knobs_unless_told_not_to():
    """The network's votes of three knobs all at the middle one: one cluster, three parts."""
    rng = np.random.default_rng(13)
    points, which, centres = _knob_row(rng, [-0.06, 0.0, 0.06])
    label = np.where(which > 0, int(PartClass.hinge_knob), 0)
    offsets = np.where(which[:, None] > 0, centres[1] - points, 0.0)
    size = np.array([0.15, 0.03, 0.025])
    npcs = ((points - centres[1]) @ DOOR_R) / np.linalg.norm(size)
    score = np.ones(len(points))
    parts = run_postprocess(points, label, score, offsets, npcs).parts
    assert len(parts) == 3
    found = sorted(float((p.t - DOOR_T) @ DOOR_R[:, 0]) for p in parts)
    np.testing.assert_allclose(found, [-0.06, 0.0, 0.06], atol=0.003)
    one = run_postprocess(points, label, score, offsets, npcs, PostprocessConfig(split_classes=[]))
    assert len(one.parts) == 1


@pytest.mark.parametrize("chained", [False, True])
def test_a_row_of_knobs_no_single_box_fits_is_split_before_alignment(chained):
    """Three knobs voted into one cluster, each with its own NPCS (the network's, each about
    its own centre): a box aligns to one of them at most, a third of the cluster, below the
    inlier ratio asked here, so the cluster would be dropped; it is split into its blobs
    first (apart, or chained by face points labelled knob between them: then the blobs
    standing off the face) and each aligned alone."""
    rng = np.random.default_rng(14)
    points, which, centres = _knob_row(rng, [-0.06, 0.0, 0.06])
    knob = int(PartClass.hinge_knob)
    label = np.where(which > 0, knob, 0)
    if chained:
        local = (points - DOOR_T) @ DOOR_R
        label[(which == 0) & (np.abs(local[:, 1]) < 0.008) & (np.abs(local[:, 0]) < 0.06)] = knob
    offsets = np.where(label[:, None] == knob, centres[1] - points, 0.0)
    size = np.array([0.03, 0.03, 0.025])
    npcs = np.zeros_like(points)
    for k, centre in enumerate(centres, start=1):
        npcs[which == k] = ((points[which == k] - centre) @ DOOR_R) / np.linalg.norm(size)
    score = np.ones(len(points))
    config = PostprocessConfig(min_inlier_ratio=0.4)
    parts = run_postprocess(points, label, score, offsets, npcs, config).parts
    assert len(parts) == 3
    found = sorted(float((p.t - DOOR_T) @ DOOR_R[:, 0]) for p in parts)
    np.testing.assert_allclose(found, [-0.06, 0.0, 0.06], atol=0.004)
    unsplit = run_postprocess(
        points, label, score, offsets, npcs, config.model_copy(update={"split_classes": []})
    )
    assert unsplit.parts == [] and unsplit.dropped == 1


def test_a_line_handle_takes_in_the_ends_of_its_bar_the_network_missed():
    """The network labelled the middle 8 cm of a 16 cm bar: the bar's points standing off
    the door along it are its own too, up to a gap of 1 cm; a knob 3 cm beyond its end is
    not."""
    rng = np.random.default_rng(9)
    size = np.array([0.16, 0.02, 0.03])
    points, npcs = _scene(rng, size, n_part=240, n_face=6000)
    knob = np.column_stack([rng.uniform(0.11, 0.13, 30), rng.uniform(-0.01, 0.01, 30)])
    knob = np.column_stack([knob, np.full(30, 0.03)])
    points, label, own = _missed(points, 240, lambda q: np.abs(q[:, 0]) < 0.04, knob)
    npcs = np.concatenate([npcs, np.zeros((30, 3))])
    label[own] = int(PartClass.line_fixed_handle)
    part = replace(_estimate(PartClass.line_fixed_handle, DOOR_R, size), point_index=own)
    mounted = mount_on_face(part, points, label, npcs, rng)
    assert mounted.extents[0] == pytest.approx(size[0] / 0.98, abs=0.006)  # as above
    true_t = _on_door(np.array([0.0, 0.0, size[2] / 2]))
    assert abs((mounted.t - true_t) @ DOOR_R[:, 0]) < 0.004


def test_a_long_line_handle_takes_in_its_ends_beyond_the_reach_of_its_labelled_stretch():
    """The network labelled the middle 12 cm of a 36 cm bar, and the aligned box is that
    stretch's: the bar's ends, 18 cm from its middle, lie beyond the face's reach about the
    stretch (6 + 4 cm), and are taken in all the same. The stretch is sparse: between its
    span's end (a quantile) and its last point lies more than the 1 cm gap that ends a bar,
    which its own points bridge."""
    rng = np.random.default_rng(13)
    size = np.array([0.36, 0.02, 0.03])
    points, npcs = _scene(rng, size, n_part=540, n_face=8000)
    points, label, own = _missed(points, 540, lambda q: np.abs(q[:, 0]) < 0.06, np.zeros((0, 3)))
    label[own] = int(PartClass.line_fixed_handle)
    part = replace(
        _estimate(PartClass.line_fixed_handle, DOOR_R, size),
        extents=np.array([0.12, 0.02, 0.03]),
        point_index=own,
    )
    mounted = mount_on_face(part, points, label, npcs, rng)
    assert mounted.extents[0] == pytest.approx(size[0] / 0.98, abs=0.01)  # as above
    true_t = _on_door(np.array([0.0, 0.0, size[2] / 2]))
    assert abs((mounted.t - true_t) @ DOOR_R[:, 0]) < 0.005


def test_no_face_around_the_part_leaves_it_as_it_was():
    rng = np.random.default_rng(2)
    size = np.array([0.035, 0.035, 0.03])
    points, npcs = _scene(rng, size, n_face=10)
    label = np.r_[np.full(60, int(PartClass.hinge_knob)), np.full(len(points) - 60, 4)]
    part = _estimate(PartClass.hinge_knob, DOOR_R, size)
    assert mount_on_face(part, points, label, npcs, rng) is part
    assert face_plane(points[:5], rng) is None
    # points labelled as the part's own class are not its face
    label[:] = int(PartClass.hinge_knob)
    assert mount_on_face(part, points, label, npcs, rng) is part


def test_face_classes_are_configurable_and_checked():
    assert "hinge_knob" in PostprocessConfig().face_classes
    assert PostprocessConfig(face_classes=[]).face_classes == []
    assert PostprocessConfig().split_classes == ["hinge_knob"]
    with pytest.raises(ValueError, match="unknown part class"):
        PostprocessConfig(face_classes=["knobs"])
    with pytest.raises(ValueError, match="unknown part class"):
        PostprocessConfig(split_classes=["knobs"])


@pytest.mark.parametrize(("tilt_deg", "turned"), [(12.0, True), (45.0, False)])
def test_a_drawer_turns_onto_its_fronts_plane_unless_far_off(tilt_deg, turned):
    rng = np.random.default_rng(3)
    front = np.column_stack([rng.uniform(-0.2, 0.2, (800, 2)), np.zeros(800)])
    side = np.column_stack([np.full(150, 0.2), rng.uniform(-0.2, 0.2, 150), -rng.random(150) * 0.3])
    points = _on_door(np.concatenate([front, side])) + rng.normal(0.0, 0.001, (950, 3))
    tilted = DOOR_R @ rotation_about([1, 0, 0], np.deg2rad(tilt_deg))
    part = PartEstimate(
        class_id=int(PartClass.slider_drawer),
        score=0.5,
        R=tilted,
        t=DOOR_T + 0.02,
        scale=0.6,
        extents=np.array([0.4, 0.4, 0.3]),
        point_index=np.arange(950),
    ).with_prior_joint()
    squared = square_to_face(part, points, rng)
    if turned:
        assert _angle(squared.R[:, 2], DOOR_R[:, 2]) < 1.0
        assert np.dot(squared.R[:, 2], tilted[:, 2]) > 0  # on the network's side
        assert _angle(squared.joint_axis, DOOR_R[:, 2]) < 1.0  # the pull follows
        assert np.allclose(squared.R.T @ squared.R, np.eye(3), atol=1e-9)
        # centre and extents stay as aligned
        assert np.array_equal(squared.t, part.t) and np.array_equal(squared.extents, part.extents)
    else:
        assert squared is part


@pytest.mark.parametrize(("turn_deg", "snapped"), [(12.0, True), (-8.0, True), (35.0, False)])
def test_a_door_turns_onto_its_outline_unless_far_off(turn_deg, snapped):
    rng = np.random.default_rng(5)
    face = np.column_stack([(rng.random((900, 2)) - 0.5) * [0.45, 0.7], np.zeros(900)])
    points = _on_door(face)
    turned = DOOR_R @ rotation_about([0, 0, 1], np.deg2rad(turn_deg))
    part = PartEstimate(
        class_id=int(PartClass.hinge_door),
        score=0.5,
        R=turned,
        t=DOOR_T,
        scale=0.85,
        extents=np.array([0.45, 0.7, 0.02]),
        point_index=np.arange(900),
    ).with_prior_joint()
    out = snap_to_outline(part, points)
    if snapped:
        assert _angle(out.R[:, 0], DOOR_R[:, 0]) < 1.0
        assert _angle(out.R[:, 2], DOOR_R[:, 2]) < 1e-6  # about z only
        assert _angle(out.joint_axis, DOOR_R[:, 0]) < 1.0  # the hinge follows
    else:
        assert out is part
    # a box already on its outline stays exactly as aligned
    on = replace(part, R=DOOR_R)
    assert snap_to_outline(on, points) is on
    # and so does one whose points, seen along its z, span no area
    line = np.column_stack([np.linspace(-0.2, 0.2, 900), np.zeros(900), np.zeros(900)])
    assert snap_to_outline(part, _on_door(line)) is part


def test_a_panel_seen_whole_across_an_axis_is_centred_on_its_face_there():
    rng = np.random.default_rng(6)
    # a door 45 x 70 cm, seen whole across x but only its lower 40 cm along y
    face = np.column_stack(
        [rng.uniform(-0.225, 0.225, 900), rng.uniform(-0.35, 0.05, 900), np.zeros(900)]
    )
    points = _on_door(face)
    # the alignment put the centre 3 cm off along x and 2 cm along y
    off = DOOR_R @ np.array([0.03, 0.02, 0.0])
    part = PartEstimate(
        class_id=int(PartClass.hinge_door),
        score=0.5,
        R=DOOR_R,
        t=DOOR_T + off,
        scale=0.85,
        extents=np.array([0.45, 0.7, 0.02]),
        point_index=np.arange(900),
    ).with_prior_joint()
    out = centre_on_outline(part, points)
    local = DOOR_R.T @ (out.t - DOOR_T)
    assert abs(local[0]) < 0.005  # x: the face's middle
    assert local[1] == pytest.approx(0.02)  # y: half the face hidden, left as aligned
    assert local[2] == pytest.approx(0.0, abs=1e-12)  # never along the normal
    assert np.array_equal(out.R, part.R) and np.array_equal(out.extents, part.extents)
    # a span far from the box's extent on both axes (most of the face hidden): unchanged
    small = replace(part, extents=np.array([0.9, 0.7, 0.02]))
    assert centre_on_outline(small, points) is small


def test_a_drawers_depth_joins_the_bodys_extent_behind_its_front():
    """The network gives a 40 x 15 cm drawer 20 cm of depth; the cabinet's side shows 50 cm
    behind its front. The depth becomes sqrt(0.20 * 0.74 * 0.50) = 27 cm, the front stays."""
    rng = np.random.default_rng(10)
    front = np.column_stack([rng.uniform(-0.2, 0.2, 400), rng.uniform(-0.075, 0.075, 400)])
    front = np.column_stack([front, np.zeros(400)])
    side = np.column_stack(
        [np.full(300, 0.25), rng.uniform(-0.3, 0.3, 300), rng.uniform(-0.5, 0.0, 300)]
    )
    points = _on_door(np.concatenate([front, side]))
    part = PartEstimate(
        class_id=int(PartClass.slider_drawer),
        score=0.5,
        R=DOOR_R,
        t=_on_door(np.array([0.0, 0.0, -0.1])),
        scale=0.5,
        extents=np.array([0.4, 0.15, 0.2]),
        point_index=np.arange(400),
    ).with_prior_joint()
    out = depth_from_body(part, points)
    depth = np.sqrt(0.2 * DRAWER_DEPTH_RATIO * 0.5 * 0.99)  # the side's 0.99 quantile
    assert out.extents[2] == pytest.approx(depth, rel=0.01)
    np.testing.assert_allclose(out.extents[:2], part.extents[:2])
    np.testing.assert_allclose(out.R, part.R)
    front_of = lambda p: float(p.t @ p.R[:, 2]) + p.extents[2] / 2  # noqa: E731
    assert front_of(out) == pytest.approx(front_of(part), abs=1e-9)
    # only the drawer's front is seen, with 2 cm of frame behind it: no change
    frame = _on_door(np.column_stack([np.full(50, 0.21), np.zeros(50), np.linspace(-0.02, 0, 50)]))
    assert depth_from_body(part, np.concatenate([points[:400], frame])) is part


def test_a_drawer_narrower_than_its_points_takes_their_span():
    """The alignment gave a 40 x 15 cm drawer front a 12 cm height (its inliers a subset): its
    points' span, 1.25 times that, becomes the height; along x the span agrees and stays.
    A span over 1.6 times the extent (a neighbour's points taken in) changes nothing."""
    rng = np.random.default_rng(11)
    face = np.column_stack([rng.uniform(-0.2, 0.2, 900), rng.uniform(-0.075, 0.075, 900)])
    points = _on_door(np.column_stack([face, np.zeros(900)]))
    part = PartEstimate(
        class_id=int(PartClass.slider_drawer),
        score=0.5,
        R=DOOR_R,
        t=DOOR_T + DOOR_R @ np.array([0.0, 0.01, -0.15]),
        scale=0.5,
        extents=np.array([0.4, 0.12, 0.3]),
        point_index=np.arange(900),
    ).with_prior_joint()
    out = centre_on_outline(part, points, widen=True)
    assert out.extents[1] == pytest.approx(0.15 * 0.98, abs=0.003)  # the 1-99 % span
    assert out.extents[0] == part.extents[0] and out.extents[2] == part.extents[2]
    local = DOOR_R.T @ (out.t - DOOR_T)
    assert abs(local[1]) < 0.003  # centred on the span
    assert local[0] == pytest.approx(0.0) and local[2] == pytest.approx(-0.15)
    np.testing.assert_allclose(out.R, part.R)
    narrow = replace(part, extents=np.array([0.4, 0.08, 0.3]))  # 0.147 / 0.08 > 1.6
    assert centre_on_outline(narrow, points, widen=True) is narrow


def test_a_disks_quantile_span_is_the_fraction_of_its_width():
    rng = np.random.default_rng(14)
    angle = rng.uniform(0.0, 2.0 * np.pi, 400000)
    x = np.sqrt(rng.random(400000)) * np.cos(angle)  # over the unit disk
    for q in (0.01, 0.05):
        span = np.diff(np.quantile(x, [q, 1.0 - q]))[0] / 2.0
        assert disk_span_fraction(q) == pytest.approx(span, abs=0.003)
    assert DISK_SPAN_FRACTION == pytest.approx(0.934, abs=0.001)


def test_a_knobs_box_is_as_wide_as_the_knob_not_its_points_span():
    """A 5 cm knob's front seen head-on (its side wall unseen): its points' 1-99 % span
    is 4.67 cm."""
    rng = np.random.default_rng(15)
    points, which, _ = _knob_row(rng, [0.0], radius=0.025, n_knob=400, side=0.0)
    label = np.where(which > 0, int(PartClass.hinge_knob), 4)
    part = _knob_part(points, np.flatnonzero(which > 0), [0.05, 0.05, 0.025])
    mounted = mount_on_face(part, points, label, np.zeros_like(points), rng)
    assert mounted.extents[0] == pytest.approx(0.05, abs=0.0015)
    assert mounted.extents[1] == mounted.extents[0]
