"""Procedural objects: catalogue, exact canonical frames, joints as the spec defines them."""

from __future__ import annotations

import numpy as np
import pytest

from yoeo_robot.errors import InputError
from yoeo_robot.parts import JOINT_PRIORS, JointType
from yoeo_robot.synth.dataset import object_category
from yoeo_robot.synth.objects import CATEGORIES, CATEGORY_CLASSES, VARIETIES, generate_object

PAIRS = [(cat, cid) for cat in CATEGORIES for cid in sorted(CATEGORY_CLASSES[cat])]


def _objects(seeds=range(3), variety="classic"):
    for cat in CATEGORIES:
        for s in seeds:
            yield cat, generate_object(cat, np.random.default_rng([91, s]), variety=variety)


@pytest.fixture(scope="module", params=VARIETIES)
def objects(request):
    """Every category, three objects each, in each variety: every frame test runs on both."""
    return list(_objects(variety=request.param))


def test_categories_build_with_declared_classes(objects):
    wide = objects[0][1].params.get("variety") == "wide"
    for cat, obj in objects:
        assert obj.category == cat
        assert obj.classes <= CATEGORY_CLASSES[cat]
        bounds = obj.bounds()
        assert abs(bounds[0, 2]) < 1e-9, "object rests on z = 0"
        size = float(np.max(bounds[1] - bounds[0]))
        assert 0.07 <= size <= 2.6 if wide else 0.09 <= size <= 1.3, (cat, size)
        assert np.allclose((bounds[0, :2] + bounds[1, :2]) / 2, 0.0, atol=1e-9)


@pytest.mark.parametrize(("category", "class_id"), PAIRS)
def test_require_class(category, class_id):
    for s in range(2):
        obj = generate_object(category, np.random.default_rng([5, s]), require_class=class_id)
        assert class_id in obj.classes


def test_unknown_category_and_impossible_class():
    with pytest.raises(InputError, match="valid: cabinet"):
        generate_object("sofa", np.random.default_rng(0))
    with pytest.raises(InputError, match="valid: classic, wide"):
        generate_object("cabinet", np.random.default_rng(0), variety="huge")
    with pytest.raises(InputError, match="has no hinge_handle"):
        generate_object("cabinet", np.random.default_rng(0), require_class=9)


def test_same_generator_state_same_object():
    a = generate_object(None, np.random.default_rng(123))
    b = generate_object(None, np.random.default_rng(123))
    assert a.category == b.category
    assert len(a.parts) == len(b.parts)
    assert np.array_equal(a.mesh().vertices, b.mesh().vertices)


def test_meshes_fill_their_boxes_exactly(objects):
    for cat, obj in objects:
        for part in obj.parts:
            v = np.asarray(part.mesh.vertices)
            half = part.extents / 2
            assert np.all(np.abs(v) <= half + 1e-9), (cat, part.name)
            # Tight: the box is the bounding box of the mesh (centred, touching all faces).
            assert np.allclose(v.max(axis=0), half, atol=1e-9)
            assert np.allclose(v.min(axis=0), -half, atol=1e-9)
            npcs = v / part.scale
            assert np.all(np.abs(npcs) <= 0.5)


def test_frames_right_handed_at_any_state(objects):
    rng = np.random.default_rng(4)
    for _, obj in objects:
        for _ in range(2):
            obj.sample_joint_states(rng)
            for pose in obj.part_poses():
                R = pose[:3, :3]
                assert np.allclose(R.T @ R, np.eye(3), atol=1e-9)
                assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-9)
        obj.reset()


def _ray_hits(meshes, origin, direction) -> bool:
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    for m in meshes:
        scene.add_triangles(
            o3d.core.Tensor(np.asarray(m.vertices, np.float32)),
            o3d.core.Tensor(np.asarray(m.faces, np.uint32)),
        )
    rays = o3d.core.Tensor(np.array([[*origin, *direction]], np.float32))
    return bool(np.isfinite(scene.cast_rays(rays)["t_hit"].numpy()[0]))


def test_z_points_outward_for_every_class(objects):
    """At rest, free space lies beyond each part's +z face and the body behind its -z face."""
    seen = set()
    for cat, obj in objects:
        obj.reset()
        for k, part in enumerate(obj.parts):
            ancestors = []
            j = part.parent
            while j >= 0:
                ancestors.append(obj.part_mesh(j))
                j = obj.parts[j].parent
            support = [obj.body, *ancestors]
            pose = obj.part_pose(k)
            z = pose[:3, 2]
            half_z = part.extents[2] / 2
            outer = pose[:3, 3] + (half_z + 1e-4) * z
            inner = pose[:3, 3] - (half_z + 1e-4) * z
            assert not _ray_hits(support, outer, z), f"{cat} {part.name}: +z is not free"
            assert _ray_hits(support, inner, -z), f"{cat} {part.name}: nothing behind -z"
            seen.add(part.class_id)
    assert seen == set(range(1, 10))


def test_joints_follow_the_class_prior(objects):
    rng = np.random.default_rng(8)
    for cat, obj in objects:
        obj.sample_joint_states(rng)
        for k, part in enumerate(obj.parts):
            prior = JOINT_PRIORS[part.class_id]
            origin, axis = obj.joint_world(k)
            if prior.joint_type == JointType.fixed:
                assert not origin.any() and not axis.any()
                continue
            pose = obj.part_pose(k)
            axis_part = pose[:3, :3].T @ axis
            origin_part = pose[:3, :3].T @ (origin - pose[:3, 3])
            assert np.allclose(axis_part, prior.axis, atol=1e-9), (cat, part.name)
            if prior.joint_type == JointType.revolute:
                expect = np.asarray(prior.origin_extent) * part.extents
                off = origin_part - expect
                # On the prior's axis line: the offset is along the axis only.
                assert np.allclose(off - (off @ axis_part) * axis_part, 0.0, atol=1e-9)
        obj.reset()


def _moved(obj, k, local_points, value):
    obj.set_joint_state(k, value)
    pose = obj.part_pose(k)
    return local_points @ pose[:3, :3].T + pose[:3, 3]


def test_opening_moves_parts_as_the_spec_says(objects):
    checked = set()
    for cat, obj in objects:
        obj.reset()
        for k, part in enumerate(obj.parts):
            e = part.extents
            rest_pose = obj.part_pose(k)
            z_rest = rest_pose[:3, 2]
            lo, hi = part.joint.lower, part.joint.upper
            if part.class_id in (4, 7):
                free_edge = np.array([[0.0, e[1] / 2, 0.0]])
                hinge_edge = np.array([[-e[0] / 2, -e[1] / 2, 0.0], [e[0] / 2, -e[1] / 2, 0.0]])
                q = 0.5 * hi
                moved = _moved(obj, k, free_edge, q) - _moved(obj, k, free_edge, 0.0)
                assert moved[0] @ z_rest > 0.2 * e[1], f"{cat} {part.name} opens inward"
                h0 = _moved(obj, k, hinge_edge, 0.0)
                h1 = _moved(obj, k, hinge_edge, q)
                assert np.allclose(h0, h1, atol=1e-9), f"{cat} {part.name}: hinge edge moves"
            elif part.class_id in (5, 6):
                p0 = _moved(obj, k, np.zeros((1, 3)), 0.0)
                p1 = _moved(obj, k, np.zeros((1, 3)), hi)
                assert np.allclose(p1 - p0, hi * z_rest, atol=1e-9), f"{cat} {part.name}"
            elif part.class_id == 3:
                p0 = _moved(obj, k, np.zeros((1, 3)), 0.0)
                p1 = _moved(obj, k, np.zeros((1, 3)), hi)
                assert np.allclose(p1 - p0, -hi * z_rest, atol=1e-9)
            elif part.class_id == 8:
                centre_axis = np.array([[0.0, 0.0, -e[2] / 2], [0.0, 0.0, e[2] / 2]])
                assert np.allclose(
                    _moved(obj, k, centre_axis, hi), _moved(obj, k, centre_axis, 0.0), atol=1e-9
                )
            elif part.class_id == 9:
                pivots = np.array([[-e[0] / 2, 0.0, -e[2] / 2], [e[0] / 2, 0.0, -e[2] / 2]])
                assert np.allclose(
                    _moved(obj, k, pivots, lo), _moved(obj, k, pivots, 0.0), atol=1e-9
                )
                apex = np.array([[0.0, 0.0, e[2] / 2]])
                folded = _moved(obj, k, apex, lo)[0]
                assert folded[2] < rest_pose[2, 3], "a folded handle's apex drops"
            else:
                continue
            checked.add(part.class_id)
            obj.set_joint_state(k, 0.0)
    assert checked == {3, 4, 5, 6, 7, 8, 9}


def test_children_move_with_their_parent(objects):
    for cat, obj in objects:
        for k, part in enumerate(obj.parts):
            if part.parent < 0:
                continue
            parent = part.parent
            obj.reset()
            rel0 = np.linalg.inv(obj.part_pose(parent)) @ obj.part_pose(k)
            obj.set_joint_state(parent, obj.parts[parent].joint.upper)
            rel1 = np.linalg.inv(obj.part_pose(parent)) @ obj.part_pose(k)
            assert np.allclose(rel0, rel1, atol=1e-9), (cat, part.name)
            moved = obj.part_pose(k)
            obj.reset()
            assert not np.allclose(moved, obj.part_pose(k)), f"{cat} {part.name} stayed put"
        obj.reset()


def test_joint_limits_are_enforced():
    obj = generate_object("cabinet", np.random.default_rng(3), require_class=5)
    k = next(i for i, p in enumerate(obj.parts) if p.class_id == 5)
    upper = obj.parts[k].joint.upper
    with pytest.raises(InputError, match="outside its limits"):
        obj.set_joint_state(k, upper + 0.01)
    assert obj.set_joint_state(k, upper + 0.01, clip=True) == pytest.approx(upper)
    with pytest.raises(InputError, match="out of range"):
        obj.set_joint_state(len(obj.parts), 0.0)


def test_every_class_in_a_50_object_dataset():
    seen = set()
    for i in range(50):
        category, require, rng = object_category(0, i, None)
        seen |= generate_object(category, rng, require_class=require).classes
    assert seen == set(range(1, 10))


def test_closed_probability_overrides_every_part(objects):
    rng = np.random.default_rng(9)
    closable = (4, 5, 6, 7)  # door, drawer, slider lid, hinge lid: closed means 0
    counts = {1.0: [0, 0], 0.0: [0, 0]}
    for _ in range(3):
        for _, obj in objects:
            for closed, (n, at_zero) in counts.items():
                states = obj.sample_joint_states(rng, closed_probability=closed)
                for k, part in enumerate(obj.parts):
                    if part.class_id in closable and part.joint.upper > part.joint.lower:
                        n += 1
                        at_zero += int(states[k] == 0.0)
                counts[closed] = [n, at_zero]
            obj.reset()
    assert counts[1.0][0] > 50 and counts[1.0][1] == counts[1.0][0]  # all closed
    assert counts[0.0][1] == 0  # none closed


@pytest.mark.parametrize("style", ["bar", "box_bar", "bow"])
@pytest.mark.parametrize("seed", range(5))
def test_line_handles_stand_off_their_surface(style, seed):
    """Every bar handle's grip stands 1.5-5 cm off the surface it is mounted on (z = 0),
    with a gap behind it that fingers fit into: the middle of the bar has no material
    between the surface and the grip."""
    import trimesh

    from yoeo_robot.synth.fixtures import line_handle_meshes

    meshes, _ = line_handle_meshes(np.random.default_rng(seed), 0.3, style)
    v = np.concatenate([trimesh.sample.sample_surface(m, 4000, seed=0)[0] for m in meshes])
    assert min(m.vertices[:, 2].min() for m in meshes) == pytest.approx(0.0, abs=1e-6)
    middle = v[np.abs(v[:, 0]) < 0.05]
    assert len(middle) > 0
    assert 0.015 <= middle[:, 2].max() <= 0.05
    assert middle[:, 2].min() >= 0.01  # nothing but the grip in the middle


# ----- doors hinged on every side (the wide variety) ----------------------------------

# The hinge side as a viewer in front sees it -> (the hinge edge's direction from the door's
# centre, the object axis the hinge line runs along); object frame: x right, z up, front -y.
SIDES = {
    "left": (np.array([-1.0, 0.0, 0.0]), 2),
    "right": (np.array([1.0, 0.0, 0.0]), 2),
    "top": (np.array([0.0, 0.0, 1.0]), 0),
    "bottom": (np.array([0.0, 0.0, -1.0]), 0),
}


def _door_on_a_box(hinge: str, flush: bool):
    """A 0.5 x 0.02 x 0.35 m door on a carcass, hinged on ``hinge``; (object, door, lo, hi)."""
    from yoeo_robot.synth.articulated import ObjectBuilder
    from yoeo_robot.synth.furniture import add_door
    from yoeo_robot.synth.shapes import box_lohi

    b = ObjectBuilder("cabinet")
    b.add_body(box_lohi((-0.3, 0.0, 0.0), (0.3, 0.4, 0.45)))
    y0 = 0.0 if flush else -0.02
    lo, hi = np.array([-0.25, y0, 0.05]), np.array([0.25, y0 + 0.02, 0.4])
    k = add_door(b, np.random.default_rng(0), "door", lo, hi, hinge, None, max_angle_rad=1.5)
    obj = b.build()
    shift = np.asarray(obj.params["recentred_by_m"])
    return obj, k, lo + shift, hi + shift


@pytest.mark.parametrize("flush", [False, True])
@pytest.mark.parametrize("hinge", list(SIDES))
def test_door_frames_on_every_side(hinge, flush):
    """The spec's door frame on each side: z out of the front (-y), y from the hinge edge
    to the free edge, the hinge line the slab's edge through its mid-thickness, opening a
    positive turn about x that swings the free edge out of the front."""
    obj, k, lo, hi = _door_on_a_box(hinge, flush)
    part = obj.parts[k]
    pose = obj.part_pose(k)
    R, centre = pose[:3, :3], pose[:3, 3]
    towards_hinge, along = SIDES[hinge]
    assert np.allclose(R[:, 2], (0.0, -1.0, 0.0), atol=1e-12), "z is not the outward normal"
    assert np.allclose(R[:, 1], -towards_hinge, atol=1e-12), "y does not run hinge -> free"
    assert abs(R[along, 0]) == pytest.approx(1.0), "x is not parallel to the hinge edge"
    assert np.allclose(centre, (lo + hi) / 2, atol=1e-12)
    origin, axis = obj.joint_world(k)
    mid = (lo + hi) / 2
    edge = np.where(towards_hinge > 0, hi, np.where(towards_hinge < 0, lo, mid))
    off = origin - edge
    assert np.allclose(off - (off @ axis) * axis, 0.0, atol=1e-9), "hinge line off the edge"
    assert np.allclose(np.abs(axis), np.eye(3)[along], atol=1e-12)
    free_local = np.array([[0.0, part.extents[1] / 2, 0.0]])
    free_rest = _moved(obj, k, free_local, 0.0)[0]
    assert np.allclose(free_rest - mid, -towards_hinge * (hi - lo) / 2, atol=1e-9)
    free_open = _moved(obj, k, free_local, 1.2)[0]
    assert free_open[1] < free_rest[1] - 0.5 * part.extents[1] * np.sin(1.2) * 0.9, "opens in"
    hinge_local = np.array([[e, -part.extents[1] / 2, 0.0] for e in (-0.2, 0.2)])
    assert np.allclose(_moved(obj, k, hinge_local, 1.2), _moved(obj, k, hinge_local, 0.0))


def _hinge_side(obj, k) -> str:
    towards_hinge = -obj.part_pose(k)[:3, 1]
    for name, (direction, _) in SIDES.items():
        if np.allclose(towards_hinge, direction, atol=1e-9):
            return name
    raise AssertionError(f"{obj.category} {obj.parts[k].name}: hinge toward {towards_hinge}")


def _door_sides(variety: str, seeds) -> dict[str, set[str]]:
    sides: dict[str, set[str]] = {}
    for s in seeds:
        for cat in ("cabinet", "microwave", "washer", "oven"):
            obj = generate_object(cat, np.random.default_rng([17, s]), variety=variety)
            for k, part in enumerate(obj.parts):
                if part.class_id == 4:
                    sides.setdefault(cat, set()).add(_hinge_side(obj, k))
    return sides


def test_wide_doors_are_hinged_on_every_side_and_classic_ones_are_not():
    wide = _door_sides("wide", range(40))
    assert wide["cabinet"] == {"left", "right", "top", "bottom"}
    assert wide["microwave"] == {"left", "right"} and wide["washer"] == {"left", "right"}
    classic = _door_sides("classic", range(40))
    assert "top" not in set().union(*classic.values())
    assert classic["microwave"] == {"left"} and classic["washer"] == {"left"}


def test_wide_cabinets_have_flush_doors_and_scaled_objects():
    flush = overlay = 0
    scales = []
    for s in range(30):
        obj = generate_object("cabinet", np.random.default_rng([23, s]), variety="wide")
        scales.append(obj.params["scale"])
        front = obj.bounds()[0, 1]
        for k, part in enumerate(obj.parts):
            if part.class_id == 4:
                outer = obj.part_pose(k)[1, 3] - part.extents[2] / 2
                flush += int(outer > front + 1e-6)
                overlay += int(outer <= front + 1e-6)
    assert flush > 0 and overlay > 0
    assert 0.8 <= min(scales) < 0.9 and 1.15 < max(scales) <= 1.25
