"""Scene format v1: round trip and every validation rule of the spec."""

from __future__ import annotations

import json

import numpy as np
import pytest

from yoeo_robot.errors import InputError
from yoeo_robot.scene import (
    Scene,
    find_scene_files,
    read_scene,
    validate_scene_arrays,
    write_scene,
)


def make_arrays(rng, n=200, k=2) -> dict:
    instance = rng.integers(-1, k, size=n).astype(np.int16)
    part_class = np.array([5, 1][:k], dtype=np.int16)
    semantic = np.where(instance >= 0, part_class[np.maximum(instance, 0)], 0).astype(np.int16)
    npcs = np.where(instance[:, None] >= 0, rng.uniform(-0.5, 0.5, (n, 3)), 0).astype(np.float32)
    return {
        "points": rng.normal(size=(n, 3)).astype(np.float32),
        "semantic": semantic,
        "instance": instance,
        "npcs": npcs,
        "part_class": part_class,
        "part_R": np.tile(np.eye(3, dtype=np.float32), (k, 1, 1)),
        "part_t": rng.normal(size=(k, 3)).astype(np.float32),
        "part_scale": np.full(k, 0.4, np.float32),
        "part_size": np.full((k, 3), 0.2, np.float32),
        "joint_type": np.array([2, 0][:k], np.int8),
        "joint_origin": np.zeros((k, 3), np.float32),
        "joint_axis": np.array([[0, 0, 1], [0, 0, 0]][:k], np.float32),
        "joint_state": np.zeros(k, np.float32),
        "colors": rng.integers(0, 255, (n, 3)).astype(np.uint8),
        "meta": np.array(json.dumps({"generator": "test", "format_version": 1})),
    }


def test_round_trip(tmp_path, rng):
    scene = validate_scene_arrays(make_arrays(rng))
    path = write_scene(tmp_path / "a" / "view.npz", scene)
    back = read_scene(path)
    for key in ("points", "semantic", "instance", "npcs", "part_R", "colors"):
        np.testing.assert_array_equal(getattr(back, key), getattr(scene, key))
    assert back.meta["generator"] == "test"
    assert back.object_mask is None
    assert find_scene_files(tmp_path) == [path]


def test_empty_parts_scene_is_valid(tmp_path, rng):
    scene = Scene.empty_parts(rng.normal(size=(100, 3)), meta={"generator": "test"})
    back = read_scene(write_scene(tmp_path / "s.npz", scene))
    assert back.num_parts == 0 and back.num_points == 100


def corrupt(rng, key, value):
    arrays = make_arrays(rng)
    if value is None:
        del arrays[key]
    else:
        arrays[key] = value(arrays) if callable(value) else value
    return arrays


@pytest.mark.parametrize(
    ("key", "mutate", "message"),
    [
        ("points", None, "required key is missing"),
        ("meta", None, "required key is missing"),
        ("npcs", lambda a: a["npcs"][:-1], "entries along axis 0"),
        ("points", lambda a: a["points"][:, :2], "expected shape"),
        ("part_t", lambda a: a["part_t"][:1], "entries along axis 0"),
        ("points", lambda a: np.where(np.arange(200)[:, None] == 3, np.nan, a["points"]), "NaN"),
        ("part_scale", lambda a: np.array([np.inf, 1.0], np.float32), "NaN or infinite"),
        ("instance", lambda a: np.where(a["instance"] >= 0, 7, -1).astype(np.int16), "range"),
        ("semantic", lambda a: np.where(a["semantic"] > 0, 12, 0).astype(np.int16), "unknown"),
        ("part_class", lambda a: np.array([5, 42], np.int16), "unknown class"),
        ("part_R", lambda a: a["part_R"] * 2, "proper rotation"),
        ("meta", np.array("{not json"), "JSON"),
        ("meta", np.array(json.dumps({"format_version": 9})), "unsupported format version"),
        ("points", np.array(["a"] * 200), "numeric"),
    ],
)
def test_validator_rejects(tmp_path, rng, key, mutate, message):
    arrays = corrupt(rng, key, mutate)
    path = tmp_path / "bad.npz"
    np.savez_compressed(path, **arrays)
    with pytest.raises(InputError) as info:
        read_scene(path)
    text = info.value.one_line()
    assert str(path) in text
    assert key in text
    assert message in text


def test_semantic_instance_disagreement(rng):
    arrays = make_arrays(rng)
    arrays["instance"] = arrays["instance"].copy()
    arrays["instance"][arrays["semantic"] == 0] = 0
    with pytest.raises(InputError, match="instance: must be -1 exactly where semantic is 0"):
        validate_scene_arrays(arrays, "x.npz")


def test_semantic_must_match_part_class(rng):
    arrays = make_arrays(rng)
    sem = arrays["semantic"].copy()
    sem[sem == 5] = 4
    arrays["semantic"] = sem
    with pytest.raises(InputError, match="differs from its part's part_class"):
        validate_scene_arrays(arrays, "x.npz")


def test_not_a_zip(tmp_path):
    path = tmp_path / "junk.npz"
    path.write_bytes(b"this is not a zip file")
    with pytest.raises(InputError, match=r"not a readable \.npz scene file \(not a zip archive\)"):
        read_scene(path)


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match="file not found"):
        read_scene(tmp_path / "none.npz")


def test_subset_keeps_parts(rng):
    scene = validate_scene_arrays(make_arrays(rng))
    sub = scene.subset(np.arange(10))
    assert sub.num_points == 10 and sub.num_parts == scene.num_parts
    assert sub.colors.shape == (10, 3)
