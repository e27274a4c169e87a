"""Datasets: same seed same bytes, workers and shards change nothing, index, CLI."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from yoeo_robot.camera import CameraIntrinsics
from yoeo_robot.errors import InputError
from yoeo_robot.parts import CLASS_NAMES
from yoeo_robot.scene import read_scene
from yoeo_robot.synth.dataset import (
    SynthConfig,
    generate_dataset,
    merge_shard_indexes,
    object_split,
    parse_shard,
    write_merged_index,
)
from yoeo_robot.synth.objects import categories_with

TINY = CameraIntrinsics(160, 120, 150.0, 150.0)


def _config(**kw) -> SynthConfig:
    base = {"objects": 5, "views": 2, "seed": 3, "n_points": 512, "intrinsics": TINY}
    return SynthConfig(**{**base, **kw})


def _tree(root: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()
    }


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("ref")
    result = generate_dataset(_config(), out)
    return out, result


def test_same_seed_same_bytes(reference, tmp_path):
    out, _ = reference
    generate_dataset(_config(), tmp_path)
    assert _tree(tmp_path) == _tree(out)


def test_other_seed_other_data(reference, tmp_path):
    out, _ = reference
    generate_dataset(_config(seed=4, objects=1, views=1), tmp_path)
    a = read_scene(next(tmp_path.rglob("*.npz")))
    b = read_scene(sorted(out.rglob("*.npz"))[0])
    assert a.points.shape != b.points.shape or not np.array_equal(a.points, b.points)


def test_two_workers_write_the_same_bytes(reference, tmp_path):
    out, _ = reference
    generate_dataset(_config(), tmp_path, workers=2)
    assert _tree(tmp_path) == _tree(out)


def test_shards_union_equals_the_whole(reference, tmp_path):
    out, result = reference
    for k in range(2):
        generate_dataset(_config(shard=(k, 2)), tmp_path)
    whole = {k: v for k, v in _tree(out).items() if k != "index.json"}
    sharded = {k: v for k, v in _tree(tmp_path).items() if not k.startswith("index")}
    assert sharded == whole
    assert merge_shard_indexes(tmp_path) == result.index
    merged = write_merged_index(tmp_path)
    assert json.loads(merged.read_text()) == json.loads((out / "index.json").read_text())


def test_merge_reports_a_missing_shard(tmp_path):
    generate_dataset(_config(objects=1, views=1, shard=(0, 3)), tmp_path)
    with pytest.raises(InputError, match="missing shard"):
        merge_shard_indexes(tmp_path)


def test_files_validate_and_index_counts_them(reference):
    out, result = reference
    files = sorted(out.rglob("*.npz"))
    assert len(files) == 10 == result.index["totals"]["views"]
    per_class_points: dict[str, int] = {}
    split_of_object: dict[int, str] = {}
    for path in files:
        scene = read_scene(path)
        meta = scene.meta
        split, name = path.parent.name, path.stem
        assert name == f"{meta['category']}_{meta['object_index']:05d}_{meta['view']:02d}"
        assert split == meta["split"] == object_split(3, meta["object_index"])
        assert split_of_object.setdefault(meta["object_index"], split) == split
        assert scene.num_points <= 512
        for k in range(scene.num_parts):
            n = int(np.count_nonzero(scene.instance == k))
            cname = CLASS_NAMES[int(scene.part_class[k])]
            per_class_points[cname] = per_class_points.get(cname, 0) + n
    index_points = {
        name: entry["points"]
        for name, entry in result.index["totals"]["classes"].items()
        if entry["points"]
    }
    assert index_points == {k: v for k, v in per_class_points.items() if v}
    assert result.index["parameters"]["seed"] == 3
    split_views = sum(result.index["splits"][s]["views"] for s in ("train", "val", "test"))
    assert split_views == 10


def test_classes_restrict_the_categories(tmp_path):
    result = generate_dataset(_config(objects=3, views=1, classes=(6,)), tmp_path)
    allowed = set(categories_with({6}))
    for path in result.files:
        scene = read_scene(path)
        assert scene.meta["category"] in allowed
        assert 6 in scene.part_class.tolist()


def test_bad_options_are_input_errors():
    with pytest.raises(InputError, match="0 <= K < N"):
        parse_shard("2/2")
    with pytest.raises(InputError, match="not K/N"):
        parse_shard("half")
    with pytest.raises(InputError, match="sampling"):
        _config(sampling="grid")


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "yoeo_robot.cli.app", *args],
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_cli_synth_json_preview_and_show(tmp_path):
    out = tmp_path / "ds"
    png = tmp_path / "preview.png"
    result = _cli(
        "synth", "--out", str(out), "--objects", "2", "--views", "1", "--points", "1024",
        "--seed", "5", "--preview", str(png), "--json",
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    lines = [line for line in result.stdout.splitlines() if line.strip()]
    assert len(lines) == 1
    report = json.loads(lines[0])
    assert report["index"]["totals"]["views"] == 2
    assert (out / "index.json").is_file()
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    scene_file = sorted(out.rglob("*.npz"))[0]
    shown = tmp_path / "show.png"
    result = _cli("show", str(scene_file), "--png", str(shown), "--json")
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)["points"] == read_scene(scene_file).num_points
    assert shown.stat().st_size > 10_000


def test_cli_rejects_bad_values(tmp_path):
    result = _cli("synth", "--out", str(tmp_path), "--classes", "sofa_leg")
    assert result.returncode == 2
    assert "valid:" in result.stderr
    result = _cli("synth", "--out", str(tmp_path), "--shard", "3/2")
    assert result.returncode == 3
    assert "--shard" in result.stderr
    result = _cli("show", str(tmp_path / "missing.npz"), "--png", str(tmp_path / "x.png"))
    assert result.returncode == 3


def test_closed_fraction_is_validated_and_recorded():
    with pytest.raises(InputError, match="closed"):
        SynthConfig(objects=1, views=1, closed=1.5)
    assert "closed" not in SynthConfig(objects=1, views=1).parameters()
    assert SynthConfig(objects=1, views=1, closed=0.75).parameters()["closed"] == 0.75


CLASSIC = {"variety": "classic", "sensor": "classic", "occluder": 0.0}
# sha256 of the label arrays of these 14 views, made before the wide variety, the stereo
# sensor and the occluder existed: the classic settings must keep making the data the
# shipped checkpoint was trained on.
CLASSIC_SHA256 = "b5395ec67eca0cbbcaf9973ffe176dc6e0f086b4108d07ed4e9ab2e9b82e30f5"


def _label_hash(files) -> str:
    import hashlib

    digest = hashlib.sha256()
    for path in files:
        s = read_scene(path)
        for a in (s.points, s.semantic, s.instance, s.npcs, s.part_R, s.part_t, s.part_size):
            digest.update(np.ascontiguousarray(a).tobytes())
    return digest.hexdigest()


def test_classic_settings_make_the_old_data(tmp_path):
    config = _config(objects=14, views=1, **CLASSIC)
    assert config.classic
    result = generate_dataset(config, tmp_path)
    assert _label_hash(result.files) == CLASSIC_SHA256
    params = result.index["parameters"]
    assert not {"variety", "sensor", "stereo", "occluder"} & set(params)
    assert "variety" not in read_scene(result.files[0]).meta


def test_breadth_is_the_default_and_recorded(tmp_path):
    config = _config(objects=8, views=2)
    assert (config.variety, config.sensor, config.occluder) == ("wide", "mix", 0.25)
    result = generate_dataset(config, tmp_path)
    assert _label_hash(result.files) != CLASSIC_SHA256
    params = result.index["parameters"]
    assert params["variety"] == "wide" and params["sensor"] == "mix"
    assert params["stereo"]["model"] == "stereo" and params["occluder"] == 0.25
    sensors = set()
    for path in result.files:
        meta = read_scene(path).meta
        assert meta["variety"] == "wide"
        sensors.add(meta["sensor"])
        assert (meta["noise"].get("model") == "stereo") == (meta["sensor"] == "stereo")
    assert sensors == {"stereo", "classic"}
    # the breadth draws come from their own generator: the classic sensor and no occluder
    # on the wide variety give the same objects, joint states and cameras
    other = generate_dataset(
        _config(objects=8, views=2, sensor="classic", occluder=0.0), tmp_path / "b"
    )
    for a, b in zip(result.files, other.files, strict=True):
        sa, sb = read_scene(a), read_scene(b)
        assert np.array_equal(sa.part_R, sb.part_R) and np.array_equal(
            sa.joint_state, sb.joint_state
        )


def test_breadth_options_are_validated():
    with pytest.raises(InputError, match="variety"):
        SynthConfig(objects=1, views=1, variety="huge")
    with pytest.raises(InputError, match="sensor"):
        SynthConfig(objects=1, views=1, sensor="lidar")
    with pytest.raises(InputError, match="occluder"):
        SynthConfig(objects=1, views=1, occluder=2.0)


def test_cli_breadth_options(tmp_path):
    result = _cli("synth", "--out", str(tmp_path), "--no-noise", "--sensor", "stereo")
    assert result.returncode == 2 and "--no-noise" in result.stderr
    result = _cli("synth", "--out", str(tmp_path), "--variety", "huge")
    assert result.returncode == 3 and "valid: classic, wide" in result.stderr
    result = _cli(
        "synth", "--out", str(tmp_path / "s"), "--objects", "1", "--views", "1", "--points",
        "256", "--sensor", "stereo", "--occluder", "1", "--variety", "classic", "--json",
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    params = json.loads(result.stdout)["index"]["parameters"]
    assert (params["sensor"], params["occluder"]) == ("stereo", 1.0)
    assert "variety" not in params


def test_an_empty_view_is_drawn_again(tmp_path, monkeypatch):
    """A view whose camera looked past the object (no depth near it) is drawn again from
    its own stream, instead of stopping the dataset; a view empty every time still stops
    it, naming the object."""
    import yoeo_robot.synth.dataset as dataset
    from yoeo_robot.errors import RuntimeFailure
    from yoeo_robot.synth.render import EmptyView

    real = dataset.render_view
    calls = {"n": 0}

    def first_empty(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 1:
            raise EmptyView("the cabinet view has no depth returns near the object")
        return real(*args, **kwargs)

    monkeypatch.setattr(dataset, "render_view", first_empty)
    result = generate_dataset(_config(objects=1, views=2), tmp_path / "a")
    assert result.index["totals"]["views"] == 2 and calls["n"] == 3
    again = generate_dataset(_config(objects=1, views=2), tmp_path / "b")  # no empty view
    first = sorted((tmp_path / "a").rglob("*.npz"))
    second = sorted((tmp_path / "b").rglob("*.npz"))
    # the redrawn view differs from the first draw; the other view is the same bytes
    same = [p.read_bytes() == q.read_bytes() for p, q in zip(first, second, strict=True)]
    assert same == [False, True]
    assert again.index["totals"]["views"] == 2

    def always_empty(*args, **kwargs):
        raise EmptyView("the cabinet view has no depth returns near the object")

    monkeypatch.setattr(dataset, "render_view", always_empty)
    with pytest.raises(RuntimeFailure, match="no depth returns"):
        generate_dataset(_config(objects=1, views=1), tmp_path / "c")
