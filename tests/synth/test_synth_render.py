"""Rendering: exact labels from the hit geometry, joint motion seen in the points, noise."""

from __future__ import annotations

import numpy as np
import pytest

from yoeo_robot.camera import CameraIntrinsics
from yoeo_robot.errors import RuntimeFailure
from yoeo_robot.geometry import invert, rotation_about, transform_points
from yoeo_robot.synth.noise import DepthNoise
from yoeo_robot.synth.objects import categories_with, generate_object
from yoeo_robot.synth.render import (
    look_at,
    render_rgbd,
    render_view,
    sample_camera_pose,
)
from yoeo_robot.synth.sampling import sample_indices

SMALL = CameraIntrinsics(320, 240, 300.0, 300.0)


def _rebuilt(scene):
    lab = scene.instance >= 0
    k = scene.instance[lab].astype(int)
    p = np.einsum(
        "nij,nj->ni", scene.part_R[k].astype(float), scene.npcs[lab] * scene.part_scale[k, None]
    )
    return lab, p + scene.part_t[k]


def _front_camera(obj, azimuth_deg=15.0, elevation_deg=35.0, distance=None):
    bounds = obj.bounds()
    centre = bounds.mean(axis=0)
    radius = float(np.linalg.norm(bounds[1] - bounds[0]) / 2)
    d = distance or max(0.6, 1.3 * radius / np.tan(SMALL.half_fov_rad))
    az, el = np.radians(azimuth_deg), np.radians(elevation_deg)
    eye = centre + d * np.array([np.sin(az) * np.cos(el), -np.cos(az) * np.cos(el), np.sin(el)])
    return look_at(eye, centre)


@pytest.mark.parametrize("class_id", range(1, 10))
def test_noise_free_labels_rebuild_points(class_id):
    """p = part_R (npcs * part_scale) + part_t holds within 1 mm; NPCS lie in [-0.5, 0.5]."""
    category = categories_with({class_id})[0]
    for attempt in range(4):
        rng = np.random.default_rng([class_id, attempt])
        obj = generate_object(category, rng, require_class=class_id)
        obj.sample_joint_states(rng)
        scene = render_view(
            obj,
            sample_camera_pose(obj, rng, intrinsics=SMALL),
            SMALL,
            rng,
            noise=DepthNoise.none(),
            n_points=4096,
        )
        lab, rebuilt = _rebuilt(scene)
        assert np.abs(scene.npcs).max() <= 0.5
        if lab.any():
            assert np.abs(rebuilt - scene.points[lab]).max() < 1e-3
        assert np.all(scene.npcs[~lab] == 0)
        if np.any(scene.semantic == class_id):
            return
    pytest.fail(f"class {class_id} never visible in {category} views")


def _motion_check(category, class_id, q_fractions, seed):
    rng = np.random.default_rng(seed)
    obj = generate_object(category, rng, require_class=class_id)
    k = next(i for i, p in enumerate(obj.parts) if p.class_id == class_id)
    joint = obj.parts[k].joint
    cam = _front_camera(obj)
    scenes = []
    for f in q_fractions:
        obj.set_joint_state(k, joint.lower + f * (joint.upper - joint.lower))
        scenes.append(
            render_view(
                obj,
                cam,
                SMALL,
                np.random.default_rng(1),
                noise=DepthNoise.none(),
                table=False,
                distractors=0,
                n_points=4096,
            )
        )
    s1, s2 = scenes
    sel = s2.instance == k
    assert sel.sum() > 30, "the moving part must be visible"
    # Where the observed material points of part k sat in the first state:
    p1 = (s2.npcs[sel] * s1.part_scale[k]) @ s1.part_R[k].T.astype(float) + s1.part_t[k]
    p2 = s2.points[sel].astype(float)
    dq = float(s2.joint_state[k] - s1.joint_state[k])
    axis = s2.joint_axis[k].astype(float)
    if s2.joint_type[k] == 2:
        expect = p1 + dq * axis
    else:
        origin = s2.joint_origin[k].astype(float)
        expect = (p1 - origin) @ rotation_about(axis, dq).T + origin
    assert np.abs(p2 - expect).max() < 1e-3
    assert np.abs(p2 - p1).max() > 0.01, "the part really moved"


def test_drawer_points_translate_along_the_axis():
    _motion_check("cabinet", 5, (0.1, 0.7), seed=21)


def test_lid_points_rotate_about_the_hinge():
    _motion_check("box", 7, (0.1, 0.5), seed=22)


def test_door_points_rotate_about_the_hinge():
    _motion_check("microwave", 4, (0.05, 0.35), seed=23)


def test_noisy_points_keep_exact_labels():
    rng = np.random.default_rng(30)
    obj = generate_object("cabinet", rng)
    obj.sample_joint_states(rng)
    cam = sample_camera_pose(obj, rng, intrinsics=SMALL)
    frame = render_rgbd(obj, cam, SMALL, np.random.default_rng(2))
    assert frame.flying.any()
    assert np.any((frame.depth_m > 0) & (frame.depth_m != frame.depth_clean_m))
    assert np.count_nonzero(frame.depth_m) < np.count_nonzero(frame.depth_clean_m)
    scene = render_view(obj, cam, SMALL, np.random.default_rng(2), n_points=4096)
    lab, rebuilt = _rebuilt(scene)
    err = np.linalg.norm(rebuilt - scene.points[lab], axis=1)
    assert np.median(err) < 0.005
    assert err.max() < 0.05, "flying pixels must not carry part labels"
    assert np.abs(scene.npcs).max() <= 0.5


def test_rgbd_images_are_consistent():
    rng = np.random.default_rng(31)
    obj = generate_object("oven", rng)
    cam = sample_camera_pose(obj, rng, intrinsics=SMALL)
    frame = render_rgbd(obj, cam, SMALL, rng, noise=DepthNoise.none())
    assert frame.color.shape == (240, 320, 3) and frame.color.dtype == np.uint8
    assert np.array_equal(frame.depth_m, frame.depth_clean_m)
    assert not frame.flying.any()
    assert np.all(frame.depth_clean_m[frame.object_mask] > 0)
    assert np.all((frame.instance >= 0) <= frame.object_mask)
    # A labelled pixel back-projects onto its part's box surface point.
    v, u = np.argwhere(frame.instance >= 0)[0]
    k = int(frame.instance[v, u])
    ray = np.array([(u - SMALL.cx) / SMALL.fx, (v - SMALL.cy) / SMALL.fy, 1.0])
    p_cam = ray * frame.depth_clean_m[v, u]
    R, t, s = frame.parts.part_R[k], frame.parts.part_t[k], frame.parts.part_scale[k]
    assert np.allclose(R @ (frame.npcs[v, u] * s) + t, p_cam, atol=1e-4)


def test_same_seed_same_scene():
    def make():
        rng = np.random.default_rng(40)
        obj = generate_object("bucket", rng)
        obj.sample_joint_states(rng)
        return render_view(
            obj, sample_camera_pose(obj, rng, intrinsics=SMALL), SMALL, rng, n_points=1024
        )

    a, b = make(), make()
    for key in ("points", "colors", "semantic", "instance", "npcs", "part_R", "joint_axis"):
        assert np.array_equal(getattr(a, key), getattr(b, key)), key


def test_a_view_without_the_object_is_a_clear_error():
    rng = np.random.default_rng(32)
    obj = generate_object("jar", rng)
    away = look_at(np.array([0.0, -1.0, 0.3]), np.array([0.0, -3.0, 0.3]))
    with pytest.raises(RuntimeFailure, match="no depth returns near the object"):
        render_view(obj, away, SMALL, rng, table=False, distractors=0, n_points=256)


def test_package_exports_load_lazily():
    import yoeo_robot.synth as synth

    assert synth.generate_object is generate_object
    assert synth.render_view is render_view
    with pytest.raises(AttributeError):
        _ = synth.no_such_name


def test_camera_poses_face_the_object_from_the_front():
    rng = np.random.default_rng(50)
    obj = generate_object("chest", rng)
    centre = obj.bounds().mean(axis=0)
    for _ in range(20):
        world_T_camera = sample_camera_pose(obj, rng, intrinsics=SMALL)
        eye = world_T_camera[:3, 3]
        assert eye[1] < centre[1], "camera in front (-y side)"
        assert eye[2] > 0.05, "camera above the table"
        assert 0.45 <= np.linalg.norm(eye - centre) <= 3.1
        c_cam = transform_points(invert(world_T_camera), centre[None])[0]
        u = SMALL.fx * c_cam[0] / c_cam[2] + SMALL.cx
        v = SMALL.fy * c_cam[1] / c_cam[2] + SMALL.cy
        assert abs(u - SMALL.cx) < 0.3 * SMALL.width and abs(v - SMALL.cy) < 0.3 * SMALL.height
        assert np.linalg.det(world_T_camera[:3, :3]) == pytest.approx(1.0)


@pytest.mark.parametrize("method", ["fps", "fps_exact", "random"])
def test_sampling_counts_and_spread(method):
    rng = np.random.default_rng(60)
    # A dense blob and a sparse sheet: FPS must not follow the density.
    dense = rng.normal(0.0, 0.01, size=(20000, 3))
    sheet = np.column_stack(
        [rng.uniform(0.1, 1.0, 4000), rng.uniform(0.1, 1.0, 4000), np.zeros(4000)]
    )
    points = np.vstack([dense, sheet])
    idx = sample_indices(points, 2000, method, rng)
    assert len(idx) == 2000 and len(np.unique(idx)) == 2000
    assert np.all(np.diff(idx) > 0)
    dense_share = float(np.mean(idx < len(dense)))
    if method == "random":
        assert dense_share > 0.7
    else:
        assert dense_share < 0.2
    assert np.array_equal(sample_indices(points[:100], 2000, method, rng), np.arange(100))


def _occluded_pair(seed: int):
    """One view of a wide cabinet rendered without and with an occluder (exact depth)."""
    obj = generate_object("cabinet", np.random.default_rng([31, seed]), variety="wide")
    obj.sample_joint_states(np.random.default_rng(seed))
    T = _front_camera(obj, azimuth_deg=10.0, elevation_deg=25.0)
    frames = [
        render_rgbd(
            obj, T, SMALL, np.random.default_rng(7), noise=DepthNoise.none(), occluder=occluder
        )
        for occluder in (False, True)
    ]
    return obj, T, frames


def test_occluder_hides_the_object_and_is_background():
    hidden_total = 0
    for seed in range(3):
        obj, T, (plain, occluded) = _occluded_pair(seed)
        assert occluded.meta["occluder"] > 0
        nearer = (occluded.depth_clean_m > 0) & (
            (plain.depth_clean_m == 0) | (occluded.depth_clean_m < plain.depth_clean_m - 0.005)
        )
        assert nearer.sum() > 50, "the occluder is seen"
        assert np.all(occluded.semantic[nearer] == 0)
        assert np.all(occluded.instance[nearer] == -1)
        assert not occluded.object_mask[nearer].any()
        hidden_total += int((plain.object_mask & nearer).sum())
        scene = render_view(
            obj, T, SMALL, np.random.default_rng(7), noise=DepthNoise.none(), occluder=True,
            n_points=100_000, crop_margin_m=None,
        )  # fmt: skip
        assert scene.num_points == int((occluded.depth_m > 0).sum())
        u = np.round(scene.points[:, 0] / scene.points[:, 2] * SMALL.fx + SMALL.cx).astype(int)
        v = np.round(scene.points[:, 1] / scene.points[:, 2] * SMALL.fy + SMALL.cy).astype(int)
        on_occluder = nearer[v, u]
        assert on_occluder.any()
        assert np.all(scene.semantic[on_occluder] == 0) and np.all(
            scene.instance[on_occluder] == -1
        )
        assert not scene.object_mask[on_occluder].any()
    assert hidden_total > 100, "the occluders hide some of the objects"


def test_occluder_stays_out_of_the_object_and_off_the_camera():
    from yoeo_robot.synth.render import occluder_meshes

    bounds = np.array([[-0.3, -0.2, 0.0], [0.3, 0.2, 0.8]])
    eye = np.array([0.2, -1.4, 0.9])
    made = 0
    for seed in range(20):
        meshes = occluder_meshes(np.random.default_rng(seed), eye, bounds)
        if not meshes:
            continue
        made += 1
        v = np.vstack([m.vertices for m in meshes])
        inside = np.all((v > bounds[0] + 1e-6) & (v < bounds[1] - 1e-6), axis=1)
        assert not inside.any()
        assert np.linalg.norm(v - eye, axis=1).min() > 0.2
        # toward the camera: the chain's end nearest the object lies in front of its face
        assert v[:, 1].min() < bounds[0, 1]
    assert made >= 15
