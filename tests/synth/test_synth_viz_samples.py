"""Pictures (viz) and the packaged sample scenes."""

from __future__ import annotations

import numpy as np
import pytest

from yoeo_robot.errors import InputError
from yoeo_robot.scene import read_scene
from yoeo_robot.synth.samples import SAMPLES, make_sample, samples_dir
from yoeo_robot.viz import (
    BoxDraw,
    Polyline,
    boxes_from_scene,
    save_points_png,
    save_scene_grid,
    save_scene_png,
    scene_up_vector,
)

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def test_box_corners_and_axes():
    R = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    box = BoxDraw(R=R, t=np.array([1.0, 2.0, 3.0]), extents=np.array([0.2, 0.4, 0.6]), class_id=5)
    corners = box.corners()
    local = (corners - box.t) @ R
    assert np.allclose(np.abs(local), [0.1, 0.2, 0.3])
    assert len({tuple(np.sign(v)) for v in local}) == 8
    axes = box.axes()
    assert np.allclose(axes[:, 0], box.t)
    assert np.allclose(axes[2, 1] - axes[2, 0], 0.24 * R[:, 2])


def test_points_png_with_boxes_and_a_path(tmp_path):
    rng = np.random.default_rng(0)
    points = rng.uniform([-0.3, -0.2, 0.8], [0.3, 0.2, 1.2], size=(500, 3))
    labels = rng.integers(-1, 2, size=500)
    boxes = [
        BoxDraw(np.eye(3), np.array([0.0, 0.0, 1.0]), np.array([0.2, 0.1, 0.05]), 5, "0: drawer"),
        BoxDraw(np.eye(3), np.array([0.1, 0.0, 0.9]), np.array([0.1, 0.02, 0.03]), 1, "1: handle"),
    ]
    path = Polyline(np.array([[0.0, 0.0, 0.7], [0.1, 0.0, 0.9]]), label="tool path")
    out = save_points_png(
        tmp_path / "p.png", points, labels, boxes, color_by="instance", polylines=[path], title="t"
    )
    assert out.read_bytes()[:8] == PNG_MAGIC
    with pytest.raises(InputError, match="color_by"):
        save_points_png(tmp_path / "q.png", points, labels, boxes, color_by="depth")


@pytest.mark.parametrize("spec", SAMPLES, ids=[s.name for s in SAMPLES])
def test_packaged_samples(spec, tmp_path):
    path = samples_dir() / f"{spec.name}.npz"
    assert path.stat().st_size < 700 * 1024
    scene = read_scene(path)
    assert scene.num_points == 16384
    assert np.count_nonzero(scene.semantic == spec.target_class) >= 50
    assert scene.meta["generator"] == "yoeo_robot.synth"
    assert scene.meta["sample"] == spec.name
    # The generator rebuilds the same object and pose (the command is reproducible).
    again = read_scene(make_sample(spec, tmp_path, n_points=2048))
    assert np.array_equal(again.part_class, scene.part_class)
    assert np.allclose(again.part_size, scene.part_size, atol=1e-6)
    assert np.allclose(again.joint_state, scene.joint_state, atol=1e-6)
    assert np.allclose(again.part_t, scene.part_t, atol=1e-5)


def test_scene_pictures(tmp_path):
    scenes = [read_scene(samples_dir() / f"{s.name}.npz") for s in SAMPLES]
    up = scene_up_vector(scenes[0])
    assert up @ np.array([0.0, -1.0, 0.0]) > 0.3, "world up is roughly camera up"
    assert len(boxes_from_scene(scenes[0])) == scenes[0].num_parts
    out = save_scene_png(scenes[0], tmp_path / "one.png", color_by="class")
    assert out.read_bytes()[:8] == PNG_MAGIC
    grid = save_scene_grid(scenes, tmp_path / "grid.png")
    assert grid.read_bytes()[:8] == PNG_MAGIC


def test_labels_of_boxes_at_one_place_do_not_overlap():
    """Two parts found at the same place (a network estimate and a fit to its points) get
    their labels one above the other; a label far from the others stays where it is."""
    from yoeo_robot.viz import _free_spot

    placed: list[tuple[float, float]] = []
    gap = (80.0, 10.0)
    assert _free_spot(300.0, 100.0, placed, gap) == (300.0, 100.0)
    assert _free_spot(310.0, 100.0, placed, gap) == (310.0, 90.0)
    assert _free_spot(305.0, 100.0, placed, gap) == (305.0, 80.0)
    assert _free_spot(500.0, 100.0, placed, gap) == (500.0, 100.0)
    assert len(placed) == 4
