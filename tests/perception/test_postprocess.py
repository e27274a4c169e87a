"""Post-processing on per-point outputs generated from a labelled view of two drawers."""

from __future__ import annotations

import numpy as np
import pytest

from yoeo_robot.config import parse_yaml_model
from yoeo_robot.errors import ConfigError, InputError
from yoeo_robot.geometry import rotation_about
from yoeo_robot.parts import JointType, PartClass
from yoeo_robot.perception.metrics import MetricAccumulator, rotation_error_deg
from yoeo_robot.perception.postprocess import (
    DEFAULT_CLASS_PARAMS,
    PostprocessConfig,
    parts_from_predictions,
    run_postprocess,
)
from yoeo_robot.scene import Scene

# part frame -> cabinet frame for parts on the front face: x right, y up, z toward the camera
FRONT_R = np.diag([1.0, -1.0, -1.0])


def _face_points(size, faces, n, rng):
    """Points (n,3) on the given faces ((axis, sign) pairs) of a box, box frame."""
    areas = np.array([np.prod(np.delete(size, axis)) for axis, _ in faces])
    counts = rng.multinomial(n, areas / areas.sum())
    out = []
    for (axis, sign), count in zip(faces, counts, strict=True):
        local = (rng.random((count, 3)) - 0.5) * size
        local[:, axis] = sign * size[axis] / 2
        out.append(local)
    return np.concatenate(out)


def cabinet_view(rng: np.random.Generator, num_points: int = 2048) -> Scene:
    """Two touching drawers with a bar handle each, on a cabinet turned toward the camera.

    Visible faces only (fronts, the top of the upper drawer region, one side); the cabinet
    body's visible points are labelled 'not a part'.
    """
    yaw, pitch = rng.uniform(-0.5, 0.5), rng.uniform(0.2, 0.4)
    cam_R_cab = rotation_about([1, 0, 0], pitch) @ rotation_about([0, 1, 0], yaw)
    cam_t_cab = np.array([0.0, 0.0, 1.0])
    drawer = np.array([0.46, 0.16, 0.35])
    handle = np.array([0.16, 0.02, 0.03])
    parts = []  # (class, R_cab, t_cab, size, faces, share)
    for y in (-0.08, 0.08):  # upper and lower drawer, touching at y = 0
        t = np.array([0.0, y, -0.175 + 0.175])
        parts.append((int(PartClass.slider_drawer), FRONT_R, t, drawer, [(2, 1)], 0.32))
        t_h = t + np.array([0.0, 0.0, -0.175 - 0.015])
        parts.append(
            (int(PartClass.line_fixed_handle), FRONT_R, t_h, handle, [(2, 1), (1, 1), (0, 1)], 0.06)
        )
    body = np.array([0.5, 0.36, 0.4])
    pts, sem, inst, npcs = [], [], [], []
    k_R, k_t = [], []
    for k, (cls, R, t, size, faces, share) in enumerate(parts):
        local = _face_points(size, faces, int(num_points * share), rng)
        cab = local @ R.T + t
        pts.append(cab @ cam_R_cab.T + cam_t_cab)
        npcs.append(local / np.linalg.norm(size))
        sem.append(np.full(len(local), cls))
        inst.append(np.full(len(local), k))
        k_R.append(cam_R_cab @ R)
        k_t.append(cam_R_cab @ t + cam_t_cab)
    rest = num_points - sum(len(p) for p in pts)
    # top (-y) and side (+x) of the body, as seen from above and the side
    body_local = _face_points(body, [(1, -1), (0, 1)], rest, rng) + np.array([0, 0, 0.2])
    pts.append(body_local @ cam_R_cab.T + cam_t_cab)
    npcs.append(np.zeros((rest, 3)))
    sem.append(np.zeros(rest, int))
    inst.append(np.full(rest, -1))
    k = len(parts)
    size = np.stack([p[3] for p in parts])
    part_R = np.stack(k_R)
    joint_type = np.array(
        [JointType.prismatic if p[0] == PartClass.slider_drawer else 0 for p in parts], np.int8
    )
    axis = np.where((joint_type == JointType.prismatic)[:, None], part_R[:, :, 2], 0.0)
    origin = np.where((joint_type == JointType.prismatic)[:, None], np.stack(k_t), 0.0)
    return Scene(
        points=np.concatenate(pts).astype(np.float32),
        semantic=np.concatenate(sem).astype(np.int16),
        instance=np.concatenate(inst).astype(np.int16),
        npcs=np.concatenate(npcs).astype(np.float32),
        part_class=np.array([p[0] for p in parts], np.int16),
        part_R=part_R.astype(np.float32),
        part_t=np.stack(k_t).astype(np.float32),
        part_scale=np.linalg.norm(size, axis=1).astype(np.float32),
        part_size=size.astype(np.float32),
        joint_type=joint_type,
        joint_origin=origin.astype(np.float32),
        joint_axis=axis.astype(np.float32),
        joint_state=np.zeros(k, np.float32),
        meta={"generator": "tests.perception.test_postprocess"},
    )


def network_outputs(scene: Scene, rng, *, npcs_noise=0.0, offset_noise_m=0.0, outliers=0.0):
    """Per-point outputs a network would give: GT labels, offsets and NPCS, plus noise."""
    points = scene.points.astype(float)
    part = scene.instance >= 0
    offsets = np.zeros_like(points)
    offsets[part] = scene.part_t[scene.instance[part]] - points[part]
    offsets += rng.normal(0.0, offset_noise_m, points.shape) * part[:, None]
    npcs = scene.npcs.astype(float) + rng.normal(0.0, npcs_noise, points.shape) * part[:, None]
    bad = part & (rng.random(len(points)) < outliers)
    npcs[bad] = rng.uniform(-0.5, 0.5, (int(bad.sum()), 3))
    score = np.full(len(points), 0.9)
    return points, scene.semantic.astype(int), score, offsets, np.clip(npcs, -0.5, 0.5)


def _errors(scene: Scene, parts):
    acc = MetricAccumulator()
    acc.add(scene, parts)
    return acc, acc.summary()


# without the drawers' depth from the body behind them: a prior, which moves even a perfect
# drawer's box (test_a_drawers_depth_joins_the_body_its_front_stands_on)
EXACT = PostprocessConfig(drawer_depth_ratio=None)


def test_perfect_outputs_give_exact_parts(rng):
    scene = cabinet_view(rng)
    result = run_postprocess(*network_outputs(scene, rng), EXACT)
    assert len(result.parts) == 4 and result.dropped == 0
    _, summary = _errors(scene, result.parts)
    o = summary["overall"]
    assert o["n_matched"] == 4
    # a handle's box holds the 1-99 % span of its points along its bar and across it: its
    # points (front and two of its sides) put that span's middle a millimetre off
    assert o["R_e_deg"] < 0.01 and o["T_e_m"] < 0.002
    assert o["S_e_m"] < 0.003  # extents from the 0.99 quantile of |npcs|
    assert o["a5"] == 100.0 and o["axis_err_deg"] < 0.01
    for part in result.parts:
        assert part.joint_axis is not None
        assert np.all(scene.instance[part.point_index] == scene.instance[part.point_index[0]])


def test_noisy_outputs_still_give_accurate_parts(rng):
    scene = cabinet_view(rng)
    outputs = network_outputs(scene, rng, npcs_noise=0.01, offset_noise_m=0.01, outliers=0.25)
    parts = parts_from_predictions(*outputs, EXACT)
    assert len(parts) == 4
    acc, summary = _errors(scene, parts)
    assert summary["overall"]["n_matched"] == 4
    for record in acc.records:
        assert record.R_e_deg < 4.0
        assert record.T_e_m < 0.01
        # extents come from the observed points in the fitted frame, not the noisy NPCS
        assert record.S_e_m < 0.005
    assert summary["overall"]["a5"] == 100.0


def test_a_drawers_depth_joins_the_body_its_front_stands_on(rng):
    """With the defaults, a perfect drawer keeps its front, rotation, width and height; only
    its depth (and its centre along z) joins the cabinet's extent behind the front."""
    scene = cabinet_view(rng)
    outputs = network_outputs(scene, rng)
    exact = [p for p in run_postprocess(*outputs, EXACT).parts if p.class_id == 5]
    joined = [p for p in run_postprocess(*outputs).parts if p.class_id == 5]
    assert len(joined) == 2
    for part in joined:
        before = min(exact, key=lambda p: np.linalg.norm(p.t - part.t))
        front = lambda p: p.t @ p.R[:, 2] + p.extents[2] / 2  # noqa: E731
        assert front(part) == pytest.approx(front(before), abs=1e-6)
        np.testing.assert_allclose(part.R, before.R)
        np.testing.assert_allclose(part.extents[:2], before.extents[:2])
        assert abs(part.extents[2] - before.extents[2]) > 1e-3


def test_a_panels_depth_is_read_from_its_face_only_for_the_face_side_classes(rng):
    """A drawer's front seen alone (5 mm of depth noise along its normal) gives its half depth
    as the face's distance from the centre; a lid's (not a face-side class: the
    evaluation family's lids are thicker than the face shows) keeps the 0.99 quantile."""
    assert PostprocessConfig().face_side_classes == ["hinge_door", "slider_drawer"]
    scene = cabinet_view(rng)
    points, sem, score, offsets, npcs = network_outputs(scene, rng)
    drawer = sem == int(PartClass.slider_drawer)
    normal = scene.part_R[scene.instance[drawer]][:, :, 2]
    noise = rng.normal(0.0, 0.005, (int(drawer.sum()), 1)) * normal
    points[drawer] += noise
    offsets[drawer] -= noise
    true_depth = float(scene.part_size[0, 2])

    def depths(labels, config):
        parts = run_postprocess(points, labels, score, offsets, npcs, config).parts
        return [p.extents[2] for p in parts if p.class_id == labels[drawer][0]]

    as_drawers = depths(sem, EXACT)
    assert len(as_drawers) == 2 and np.allclose(as_drawers, true_depth, atol=0.005)
    lids = np.where(drawer, int(PartClass.hinge_lid), sem)
    as_lids = depths(lids, EXACT)
    assert len(as_lids) == 2 and min(as_lids) > true_depth + 0.01  # the noise added
    faced = EXACT.model_copy(update={"face_side_classes": ["hinge_lid"]})
    assert np.allclose(depths(lids, faced), true_depth, atol=0.005)
    with pytest.raises(ValueError, match="unknown part class"):
        PostprocessConfig(face_side_classes=["lid"])


def test_touching_drawers_become_two_parts_with_their_own_points(rng):
    scene = cabinet_view(rng)
    parts = parts_from_predictions(*network_outputs(scene, rng, offset_noise_m=0.01))
    drawers = [p for p in parts if p.class_id == PartClass.slider_drawer]
    assert len(drawers) == 2
    owners = [set(np.unique(scene.instance[p.point_index]).tolist()) for p in drawers]
    assert sorted(map(sorted, owners)) == [[0], [2]]
    for p in drawers:
        assert p.joint_type == JointType.prismatic
        k = int(scene.instance[p.point_index[0]])
        assert rotation_error_deg(p.R, scene.part_R[k], p.class_id) < 0.1
        assert np.allclose(p.joint_axis, scene.joint_axis[k], atol=1e-3)


def test_timings_scores_and_empty_input(rng):
    scene = cabinet_view(rng)
    timings: dict[str, float] = {}
    parts = parts_from_predictions(*network_outputs(scene, rng), timings=timings)
    assert set(timings) == {"cluster_s", "align_s"} and all(v > 0 for v in timings.values())
    assert [p.score for p in parts] == sorted((p.score for p in parts), reverse=True)
    assert all(0.0 < p.score <= 0.9 + 1e-9 for p in parts)
    n = 50
    none = run_postprocess(
        np.random.default_rng(1).normal(size=(n, 3)),
        np.zeros(n, int),
        np.ones(n),
        np.zeros((n, 3)),
        np.zeros((n, 3)),
    )
    assert none.parts == [] and none.clusters == []


def test_bad_inputs_are_input_errors(rng):
    scene = cabinet_view(rng, num_points=512)
    points, sem, score, offsets, npcs = network_outputs(scene, rng)
    with pytest.raises(InputError, match="offsets"):
        run_postprocess(points, sem, score, offsets[:-1], npcs)
    bad = npcs.copy()
    bad[0, 0] = np.inf
    with pytest.raises(InputError, match="npcs"):
        run_postprocess(points, sem, score, offsets, bad)
    with pytest.raises(InputError, match="sem_label"):
        run_postprocess(points, np.full(len(points), 12), score, offsets, npcs)


def test_config_from_yaml_overrides_a_class_and_rejects_unknown_names(rng):
    text = (
        "min_inlier_ratio: 0.5\n"
        "classes:\n"
        "  line_fixed_handle: {radius_m: 0.015, min_points: 100000, inlier_threshold_m: 0.006}\n"
    )
    config = parse_yaml_model(text, PostprocessConfig, path="post.yaml")
    scene = cabinet_view(rng)
    parts = parts_from_predictions(*network_outputs(scene, rng), config=config)
    assert sorted(p.class_id for p in parts) == [5, 5]  # no handle reaches 100000 points
    assert config.class_params(int(PartClass.hinge_knob)) == DEFAULT_CLASS_PARAMS["hinge_knob"]
    with pytest.raises(ConfigError, match="valid: line_fixed_handle"):
        parse_yaml_model(
            "classes:\n  drawer: {radius_m: 0.1, min_points: 3, inlier_threshold_m: 0.01}\n",
            PostprocessConfig,
            path="post.yaml",
        )
    with pytest.raises(ConfigError, match=r"post\.yaml:1"):
        parse_yaml_model("ransac_hypotheses: 0\n", PostprocessConfig, path="post.yaml")


@pytest.mark.slow
def test_bench_postprocess_8192_points_four_parts(rng):
    """Stage times for a typical 4-part object at 8192 points (printed; run with -m slow -s)."""
    scene = cabinet_view(rng, num_points=8192)
    outputs = network_outputs(scene, rng, npcs_noise=0.01, offset_noise_m=0.01, outliers=0.1)
    run_postprocess(*outputs)  # warm-up (imports)
    cluster_ms, align_ms = [], []
    for _ in range(30):
        result = run_postprocess(*outputs)
        cluster_ms.append(1e3 * result.timings.cluster_s)
        align_ms.append(1e3 * result.timings.align_s)
    assert len(result.parts) == 4
    print(
        f"\npostprocess 8192 points, 4 parts: cluster {np.median(cluster_ms):.2f} ms, "
        f"align {np.median(align_ms):.2f} ms (median of 30)"
    )


def test_point_counts_grow_with_the_density_of_a_dense_cloud():
    config = PostprocessConfig(
        classes={"slider_drawer": {"radius_m": 0.03, "min_points": 20, "inlier_threshold_m": 0.03}}
    )
    assert config.for_density(1.0) is config
    dense = config.for_density(6.0)
    drawer, knob = dense.class_params(5), dense.class_params(8)
    base_knob = DEFAULT_CLASS_PARAMS["hinge_knob"]
    assert (drawer.min_points, drawer.core_points) == (60, 15)  # the override, times 3
    base_knob = DEFAULT_CLASS_PARAMS["hinge_knob"]
    grown = (round(base_knob.min_points * 1.5), max(1, round(base_knob.core_points * 1.5)))
    assert (knob.min_points, knob.core_points) == grown  # a small part: times 1.5
    assert (knob.radius_m, knob.inlier_threshold_m) == (
        base_knob.radius_m,
        base_knob.inlier_threshold_m,
    )
    # never below the counts given
    assert dense.for_density(1.5).class_params(8).min_points == grown[0]
    assert config.for_density(1.5).class_params(8).min_points == base_knob.min_points
