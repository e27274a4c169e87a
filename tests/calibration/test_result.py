"""The calibration file: round trip, the plan command's reader, and the checks run needs."""

from __future__ import annotations

from datetime import datetime, timedelta, timezone
from pathlib import Path

import numpy as np
import pytest

from yoeo_robot.calibration.poses import load_poses
from yoeo_robot.calibration.result import Calibration, load_calibration, write_calibration
from yoeo_robot.camera import CameraInfo, CameraIntrinsics
from yoeo_robot.errors import ConfigError
from yoeo_robot.geometry import make_T, rotation_about


def _calibration(created: str = "2026-01-10T08:00:00Z") -> Calibration:
    return Calibration(
        base_T_camera=make_T(rotation_about([1.0, -0.5, 0.2], 2.1), [0.1, -1.3, 0.85]),
        camera=CameraInfo(
            "123456", "D435", CameraIntrinsics(1280, 720, 910.0, 909.0, 640.5, 360.5), np.zeros(5)
        ),
        robot="j2n6s300",
        robot_id="PJ00900006020731-0",
        board={"squares_x": 5, "squares_y": 7},
        method="park",
        samples=17,
        residual_mm=0.31,
        residual_deg=0.04,
        created_utc=created,
        tool_T_board=make_T(np.diag([1.0, -1.0, -1.0]), [-0.1, 0.14, 0.04]),
        sample_residuals=[{"index": 0, "translation_mm": 0.2, "rotation_deg": 0.01}],
        samples_dir="calibration/samples/x",
    )


def test_round_trip_and_plan_reads_it(tmp_path: Path):
    from yoeo_robot.planning.frames import load_base_T_camera

    original = _calibration()
    path = write_calibration(original, tmp_path / "camera_to_base.yaml")
    text = path.read_text()
    assert text.startswith("# Camera-to-base calibration")
    assert "camera_to_base" in text.splitlines()[3]  # the JSON name is explained
    loaded = load_calibration(path, expect_camera="123456", expect_robot="j2n6s300")
    assert np.allclose(loaded.base_T_camera, original.base_T_camera, atol=1e-9)
    assert np.allclose(loaded.camera_to_base, loaded.base_T_camera)
    assert np.allclose(loaded.tool_T_board, original.tool_T_board, atol=1e-9)
    assert loaded.camera.intrinsics == original.camera.intrinsics
    assert loaded.samples == 17 and loaded.method == "park" and loaded.path == path
    assert np.allclose(load_base_T_camera(path), original.base_T_camera, atol=1e-9)
    # no temporary files stay behind
    assert sorted(p.name for p in tmp_path.iterdir()) == ["camera_to_base.yaml"]


def test_a_replaced_calibration_is_kept_and_compared(tmp_path: Path):
    """Writing over a calibration keeps the old file as ``.prev`` and says how old it was
    and how far the new one lies from it (here: 5 mm and 1 deg)."""
    from dataclasses import replace

    from yoeo_robot.calibration.result import replace_calibration

    path = tmp_path / "camera_to_base.yaml"
    first = _calibration("2026-01-10T08:00:00Z")
    written, replaced = replace_calibration(first, path)
    assert written == path and replaced is None
    old_text = path.read_text()
    moved = first.base_T_camera @ make_T(rotation_about([0.0, 0.0, 1.0], np.radians(1.0)))
    moved[:3, 3] += [0.003, 0.004, 0.0]
    second = replace(first, base_T_camera=moved, created_utc="2026-02-01T09:30:00Z")
    written, replaced = replace_calibration(second, path)
    assert replaced is not None and replaced.kept_as == tmp_path / "camera_to_base.yaml.prev"
    assert replaced.kept_as.read_text() == old_text  # the old file, byte for byte
    assert replaced.created_utc == "2026-01-10T08:00:00Z"
    assert replaced.translation_mm == pytest.approx(5.0, abs=1e-6)
    assert replaced.rotation_deg == pytest.approx(1.0, abs=1e-6)
    line = replaced.describe(path)
    assert "2026-01-10T08:00:00Z" in line and "5.00 mm / 1.000 deg" in line
    assert str(replaced.kept_as) in line
    assert np.allclose(load_calibration(path).base_T_camera, moved, atol=1e-9)
    # a file that is not a calibration is kept too, and said to be not compared
    path.write_text("keep me\n")
    _, replaced = replace_calibration(first, path)
    assert replaced.kept_as.read_text() == "keep me\n" and replaced.translation_mm is None
    assert "not compared: not a calibration file" in replaced.describe(path)
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "camera_to_base.yaml",
        "camera_to_base.yaml.prev",
    ]


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"expect_camera": "999"}, "camera.serial"),
        ({"expect_robot": "j2s6s300"}, "robot.model"),
        ({"expect_robot_id": "other-arm"}, "robot.id"),
    ],
)
def test_mismatch_refused_with_hint(tmp_path: Path, kwargs, field):
    path = write_calibration(_calibration(), tmp_path / "c.yaml")
    with pytest.raises(ConfigError) as info:
        load_calibration(path, **kwargs)
    assert info.value.exit_code == 3
    text = info.value.one_line()
    assert field in text and str(path) in text and "recalibrate" in text


def test_old_calibration_warns(tmp_path: Path, capsys):
    path = write_calibration(_calibration("2026-01-01T00:00:00Z"), tmp_path / "c.yaml")
    now = datetime(2026, 3, 1, tzinfo=timezone.utc)
    old = load_calibration(path, max_age_days=30, now=now)
    assert len(old.warnings) == 1 and "59 days old" in old.warnings[0]
    assert "59 days old" in capsys.readouterr().err
    fresh = load_calibration(path, max_age_days=90, now=now)
    assert fresh.warnings == ()
    assert old.age_days(now) == pytest.approx(59.0)
    assert old.age_days(now + timedelta(days=1)) == pytest.approx(60.0)


@pytest.mark.parametrize(
    ("edit", "words"),
    [
        (("format_version: 1", "format_version: 7"), "unsupported format_version"),
        (("- [0.0, 0.0, 0.0, 1.0]", "- [0.0, 0.0, 0.5, 1.0]"), "last row"),
        (("method: park", "methd: park"), "unknown key"),
        (("created_utc: '2026-01-10T08:00:00Z'", "created_utc: yesterday"), "ISO 8601"),
    ],
)
def test_invalid_file_names_the_line(tmp_path: Path, edit, words):
    path = write_calibration(_calibration(), tmp_path / "c.yaml")
    text = path.read_text()
    assert edit[0] in text
    path.write_text(text.replace(edit[0], edit[1], 1))
    with pytest.raises(ConfigError) as info:
        load_calibration(path)
    assert words in info.value.one_line()
    assert info.value.line is not None


def test_poses_file_kinds(tmp_path: Path):
    from yoeo_robot.calibration.board import load_board

    board = load_board()
    listed = tmp_path / "poses.yaml"
    listed.write_text(
        "poses:\n"
        "  - {name: a, q_deg: [275, 167, 57, 241, 83, 76]}\n"
        "  - {position_m: [0.4, -0.4, 0.45], rpy_deg: [180, 0, 90]}\n"
    )
    targets = load_poses(listed, board)
    assert [t.name for t in targets] == ["a", "pose 02"]
    assert np.allclose(np.degrees(targets[0].q_rad), [275, 167, 57, 241, 83, 76])
    assert np.allclose(targets[1].base_T_tool[:3, 3], [0.4, -0.4, 0.45])
    assert np.allclose(targets[1].base_T_tool[:3, 0], [0.0, 1.0, 0.0], atol=1e-12)
    assert len(load_poses(listed, board, count=1)) == 1
    generated = tmp_path / "gen.yaml"
    generated.write_text(
        "generate:\n  camera_position_m: [0.1, -1.3, 0.85]\n  centre_m: [0.35, -0.45, 0.5]\n"
    )
    assert len(load_poses(generated, board)) == 18
    assert len(load_poses(generated, board, count=6)) == 6
    for bad, words in (
        ("poses:\n  - {q_deg: [1, 2, 3]}\n", "6 joint angles"),
        ("poses:\n  - {position_m: [0.4, 0, 0.4]}\n", "both position_m and rpy_deg"),
        ("poses: []\n", "empty"),
        ("{}\n", "exactly one of"),
    ):
        path = tmp_path / "bad.yaml"
        path.write_text(bad)
        with pytest.raises(ConfigError, match=words):
            load_poses(path, board)


def test_the_intrinsics_used_round_trip_in_the_camera_block(tmp_path: Path):
    from dataclasses import replace

    from yoeo_robot.calibration.result import UsedIntrinsics

    used = UsedIntrinsics(
        CameraIntrinsics(1280, 720, 915.25, 912.5, 642.0, 361.25), "solved", 0.045, 0.091, 18
    )
    path = write_calibration(replace(_calibration(), intrinsics=used), tmp_path / "c.yaml")
    import yaml

    block = yaml.safe_load(path.read_text())["camera"]["intrinsics"]
    assert block["source"] == "solved" and block["fx"] == 915.25 and block["width"] == 1280
    assert block["reprojection_rms_px"] == 0.045
    loaded = load_calibration(path)
    assert loaded.intrinsics == used
    # the camera's own (reported) intrinsics stay as they were
    assert loaded.camera.intrinsics == _calibration().camera.intrinsics


def test_a_calibration_file_without_the_intrinsics_block_loads(tmp_path: Path):
    import yaml

    path = write_calibration(_calibration(), tmp_path / "c.yaml")
    data = yaml.safe_load(path.read_text())
    assert "intrinsics" not in data["camera"]  # as files were written before the block
    loaded = load_calibration(path, expect_camera="123456")
    assert loaded.intrinsics is None
    assert loaded.camera.intrinsics == _calibration().camera.intrinsics


def _solved_offsets():
    from yoeo_robot.calibration.result import SolvedJointOffsets

    return SolvedJointOffsets(
        source="solved",
        joints=(2, 3, 4, 5),
        offset_deg=(-0.19634, -0.44823, 0.30217, 0.2672),
        sd_deg=(0.0012, 0.0013, 0.00127, 0.00189),
        length_joints=(3, 4, 5, 6),
        length_delta_mm=(-1.455, -1.5004, -0.0716, 0.5876),
        length_sd_mm=(0.0153, 0.0132, 0.0146, 0.0113),
        prior_sd_deg=0.2,
        length_prior_sd_mm=1.0,
        reprojection_rms_px=0.04807,
        hand_eye_rms_px=1.93903,
        camera_change_mm=6.3834,
        camera_change_deg=0.40205,
        views=18,
    )


def test_the_joint_offsets_round_trip(tmp_path: Path):
    from dataclasses import replace

    import yaml

    offsets = _solved_offsets()
    path = write_calibration(replace(_calibration(), joint_offsets=offsets), tmp_path / "c.yaml")
    block = yaml.safe_load(path.read_text())["joint_offsets"]
    assert block["source"] == "solved" and block["joints"] == [2, 3, 4, 5]
    assert block["offset_deg"][1] == -0.44823 and block["length_delta_mm"][3] == 0.5876
    loaded = load_calibration(path)
    assert loaded.joint_offsets == offsets
    np.testing.assert_allclose(
        np.degrees(loaded.joint_offsets.offsets_rad()), [0, *offsets.offset_deg, 0]
    )
    np.testing.assert_allclose(
        loaded.joint_offsets.length_deltas_m() * 1e3, [0, 0, *offsets.length_delta_mm]
    )
    assert "j3 -0.448 +- 0.001" in offsets.describe()


def test_a_file_without_the_joint_offsets_block_loads_and_a_bad_block_is_refused(tmp_path):
    from dataclasses import replace

    import yaml

    path = write_calibration(_calibration(), tmp_path / "c.yaml")
    data = yaml.safe_load(path.read_text())
    del data["joint_offsets"]  # as files were written before the block
    path.write_text(yaml.safe_dump(data))
    loaded = load_calibration(path)
    assert loaded.joint_offsets is None
    refused = replace(_solved_offsets(), source="refused", offset_deg=(), sd_deg=())
    path = write_calibration(replace(_calibration(), joint_offsets=refused), tmp_path / "r.yaml")
    loaded = load_calibration(path)
    assert loaded.joint_offsets.source == "refused"
    assert not np.any(loaded.joint_offsets.offsets_rad())
    text = path.read_text().replace("source: refused", "source: solved")
    path.write_text(text)  # solved, but no offset per joint
    with pytest.raises(ConfigError, match="one entry per joint"):
        load_calibration(path)
