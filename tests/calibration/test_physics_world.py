"""``calibrate --mock-arm --world physics``: a MuJoCo arm in a world with a lab's errors.

The board is drawn where the physics arm's tool truly is (its MuJoCo tool site, which
carries the encoder offsets and link lengths), the images through the camera's true
intrinsics; the calibration works from the encoder readings and the camera's reported
(nominal) intrinsics, as a lab's does, solves the intrinsics from its board views, refines
the joint zero offsets and link lengths with the camera pose, and is measured against the
true camera pose.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from yoeo_robot.sim.lab import LabErrorSpec
from yoeo_robot.sim.world import default_world


def _run(*args: str, capsys) -> tuple[int, str]:
    from yoeo_robot.cli.app import main

    capsys.readouterr()
    try:
        main(list(args))
        code = 0
    except SystemExit as exc:
        code = int(exc.code or 0)
    captured = capsys.readouterr()
    return code, captured.out + captured.err


def test_physics_world_calibrates_against_the_truth_with_the_physics_arm(tmp_path, capsys):
    out = tmp_path / "camera_to_base.yaml"
    code, text = _run(
        "calibrate",
        "--mock-arm",
        "--world",
        "physics",
        "--seed",
        "3",
        "--count",
        "10",
        "--out",
        str(out),
        "--json",
        capsys=capsys,
    )
    assert code == 0, text
    report = json.loads([line for line in text.splitlines() if line.startswith("{")][-1])
    assert report["samples"] >= 8
    truth = default_world(3).base_T_camera  # the lab's errors do not move the camera
    T = np.array(report["camera_to_base"])
    assert 1e3 * np.linalg.norm(T[:3, 3] - truth[:3, 3]) == pytest.approx(
        report["error_mm"], abs=1e-3
    )
    # a lab's errors leave millimetres, not the simulation's tenths nor centimetres
    assert 0.3 < report["error_mm"] < 30.0 and report["error_deg"] < 2.0
    from yoeo_robot.calibration.result import load_calibration

    loaded = load_calibration(out, expect_camera="sim-tripod", expect_robot="j2n6s300")
    assert loaded.robot_id == "physics"
    # the camera reports (and the calibration records) the nominal intrinsics, and beside
    # them the ones solved from the board views, nearer the true ones
    assert loaded.camera.intrinsics == default_world(3).intrinsics
    assert report["intrinsics"]["source"] == "solved" and loaded.intrinsics.source == "solved"
    true = default_world(3, lab=LabErrorSpec()).true_intrinsics
    nominal = loaded.camera.intrinsics
    for key in ("fx", "fy"):
        solved = getattr(loaded.intrinsics.intrinsics, key)
        assert abs(solved - getattr(true, key)) < abs(getattr(nominal, key) - getattr(true, key))
    assert report["intrinsics"]["fx"] == pytest.approx(loaded.intrinsics.intrinsics.fx)
    # the joint zero offsets of joints 2-5 and the link lengths come out near the lab's, and
    # with them the camera moves toward the truth the robot model's base frame sees
    offsets = report["joint_offsets"]
    assert offsets["source"] == "solved", offsets["note"]
    lab = default_world(3, lab=LabErrorSpec()).lab
    np.testing.assert_allclose(
        offsets["offset_deg"], np.degrees(lab.encoder_offset_rad[1:5]), atol=0.02
    )
    np.testing.assert_allclose(
        offsets["length_delta_mm"], lab.link_length_delta_m[2:6] * 1e3, atol=0.2
    )
    assert report["true_joint_offsets_deg"] == pytest.approx(
        np.degrees(lab.encoder_offset_rad).tolist(), abs=1e-4
    )
    assert report["model_frame_error_mm"] < 0.6 * report["hand_eye_model_frame_error_mm"]
    assert report["error_mm"] < report["hand_eye_error_mm"]
    assert loaded.joint_offsets.solved and loaded.joint_offsets.offset_deg == tuple(
        offsets["offset_deg"]
    )


def test_the_exact_physics_arm_calibrates_like_the_kinematic_world(tmp_path):
    """Without a lab's errors the physics arm's tool site is the planner's FK: the
    calibration is as good as the kinematic world's (what is left is image noise)."""
    from yoeo_robot.calibration.board import load_board
    from yoeo_robot.calibration.poses import default_poses
    from yoeo_robot.calibration.session import calibrate, open_rig

    board = load_board("board")
    targets = default_poses(board, count=8)
    with open_rig(
        mock_arm=True,
        driver_config=None,
        camera_spec=None,
        board=board,
        seed=1,
        world="physics",
        lab=LabErrorSpec.zero(),
    ) as rig:
        assert rig.arm.backend_name == "physics"
        outcome = calibrate(rig, board, targets=targets, out_path=tmp_path / "c.yaml")
    assert outcome.calibration.simulation["error_mm"] < 1.5
    assert outcome.calibration.simulation["error_deg"] < 0.1


def test_world_option_is_checked(tmp_path, capsys):
    out = str(tmp_path / "c.yaml")
    code, text = _run("calibrate", "--mock-arm", "--world", "physic", "--out", out, capsys=capsys)
    assert code == 2 and "physic" in text
    code, text = _run(
        "calibrate", "--from-samples", str(tmp_path), "--world", "physics", "--out", out,
        capsys=capsys,
    )  # fmt: skip
    assert code == 2 and "--world" in text
    code, text = _run(
        "calibrate", "--mock-arm", "--intrinsics", "guess", "--out", out, capsys=capsys
    )  # fmt: skip
    assert code == 2 and "--intrinsics" in text


def test_a_lab_is_only_for_the_physics_world():
    from yoeo_robot.calibration.board import load_board
    from yoeo_robot.calibration.session import open_rig
    from yoeo_robot.errors import UsageError

    with pytest.raises(UsageError):
        with open_rig(
            mock_arm=True,
            driver_config=None,
            camera_spec=None,
            board=load_board("board"),
            lab=LabErrorSpec(),
        ):
            pass
