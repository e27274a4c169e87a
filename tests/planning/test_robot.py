"""Robot models: the generated URDFs against an independent DH implementation, against
example-robot-data's Kinova model, the API-angle conventions and the public attributes."""

from __future__ import annotations

import importlib.metadata
import math
from pathlib import Path

import numpy as np
import pytest

from yoeo_robot.errors import InputError
from yoeo_robot.planning.robot import load_robot
from yoeo_robot.planning.urdf_gen import ARM_SPECS, generate_urdf, urdf_dir

ROBOTS = ["j2n6s300", "j2s6s300", "j2s6s200"]
PI = math.pi


def _dh(a, alpha, d, theta):
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0, sa, ca, d],
            [0, 0, 0, 1],
        ]
    )


def _kinova_table(name: str):
    """Kinova's classic DH rows (a, alpha, d, theta(q)) typed in from the published numbers."""
    D1, D2, D3, D6, e2 = 0.2755, 0.41, 0.2073, 0.16, 0.0098
    if name.startswith("j2n6"):
        aa = PI / 6  # 60 deg wrist
        k = math.sin(aa) / math.sin(2 * aa)
        D4 = D5 = 0.0741
        return [
            (0, PI / 2, D1, lambda q: -q[0]),
            (D2, PI, 0, lambda q: q[1] - PI / 2),
            (0, PI / 2, -e2, lambda q: q[2] + PI / 2),
            (0, 2 * aa, -(D3 + k * D4), lambda q: q[3]),
            (0, 2 * aa, -(k * D4 + k * D5), lambda q: q[4] - PI),
            (0, PI, -(k * D5 + D6), lambda q: q[5] + PI / 2),
        ]
    D4 = D5 = 0.10375
    return [
        (0, PI / 2, D1, lambda q: -q[0]),
        (D2, PI, 0, lambda q: q[1] - PI / 2),
        (0, PI / 2, -e2, lambda q: q[2] + PI / 2),
        (0, PI / 2, -(D3 + D4), lambda q: q[3]),
        (0, -PI / 2, 0, lambda q: q[4] - PI),
        (0, PI, -(D5 + D6), lambda q: q[5] + PI / 2),
    ]


def _dh_fk(name: str, q: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    for a, alpha, d, theta in _kinova_table(name):
        T = T @ _dh(a, alpha, d, theta(q))
    return T


def _random_q(robot, rng, n):
    lo = np.where(robot.continuous, -2 * PI, robot.lower)
    hi = np.where(robot.continuous, 2 * PI, robot.upper)
    return rng.uniform(lo, hi, size=(n, robot.n_joints))


@pytest.mark.parametrize("name", ROBOTS)
def test_fk_matches_dh_table(name):
    robot = load_robot(name)
    rng = np.random.default_rng(1)
    worst_m = worst_rot = 0.0
    for q in _random_q(robot, rng, 100):
        ours, ref = robot.fk(q), _dh_fk(name, q)
        worst_m = max(worst_m, float(np.linalg.norm(ours[:3, 3] - ref[:3, 3])))
        worst_rot = max(worst_rot, float(np.abs(ours[:3, :3] - ref[:3, :3]).max()))
    assert worst_m < 1e-4
    assert worst_rot < 1e-6


@pytest.mark.parametrize("name", ROBOTS)
def test_shipped_urdf_is_generator_output(name):
    shipped = (urdf_dir() / f"{name}.urdf").read_text(encoding="utf-8")
    assert shipped == generate_urdf(ARM_SPECS[name])


def _erd_kinova_urdf() -> Path:
    try:
        files = importlib.metadata.files("example-robot-data") or []
    except importlib.metadata.PackageNotFoundError:
        pytest.skip("example-robot-data is not installed")
    for f in files:
        if str(f).endswith("kinova_description/robots/kinova.urdf"):
            return Path(f.locate())
    pytest.skip("kinova.urdf not found in example-robot-data")


def test_j2s6s200_agrees_with_example_robot_data():
    """Positions agree within 1 mm; the frames differ by one constant rotation.

    example-robot-data's j2s6s200 is Kinova's own description (joint positions = API
    angles); its end-effector frame has other axes than Kinova's DH frame 6 (our tool
    frame), so the relative rotation is a constant, checked to be the same everywhere, and
    our tool x (the closing axis) is its link_6 y (finger 1 side).
    """
    import pinocchio as pin

    path = _erd_kinova_urdf()
    ref = pin.buildModelFromUrdf(str(path))
    data = ref.createData()
    base = ref.getFrameId("j2s6s200_link_base")
    ee = ref.getFrameId("j2s6s200_end_effector")
    link6 = ref.getFrameId("j2s6s200_link_6")
    ours = load_robot("j2s6s200")
    rng = np.random.default_rng(2)
    rotations = []
    for q in _random_q(ours, rng, 100):
        q_ref = np.zeros(ref.nq)
        for i in range(6):
            joint = ref.joints[ref.getJointId(f"j2s6s200_joint_{i + 1}")]
            if joint.nq == 2:
                q_ref[joint.idx_q : joint.idx_q + 2] = (np.cos(q[i]), np.sin(q[i]))
            else:
                q_ref[joint.idx_q] = q[i]
        pin.framesForwardKinematics(ref, data, q_ref)
        base_T_ee = (data.oMf[base].inverse() * data.oMf[ee]).homogeneous
        base_T_link6 = (data.oMf[base].inverse() * data.oMf[link6]).homogeneous
        tool = ours.fk(q)
        assert np.linalg.norm(tool[:3, 3] - base_T_ee[:3, 3]) < 1e-3
        rotations.append(tool[:3, :3].T @ base_T_ee[:3, :3])
        assert tool[:3, 0] @ base_T_link6[:3, 1] > 0.999
        assert tool[:3, 2] @ base_T_link6[:3, 2] < -0.999
    spread = max(np.abs(R - rotations[0]).max() for R in rotations)
    assert spread < 1e-6


@pytest.mark.parametrize("name", ROBOTS)
def test_vertical_pose_at_api_180(name):
    """The constant offsets: at API angles 180 deg on joints 1-3 the arm stands upright."""
    robot = load_robot(name)
    poses = robot.link_poses(np.radians([180.0, 180.0, 180.0, 180.0, 180.0, 180.0]))
    shoulder = poses["link_2"][:3, 3]
    elbow = poses["link_3"][:3, 3]
    wrist = poses["link_5"][:3, 3]
    assert shoulder[2] == pytest.approx(0.2755, abs=1e-9)
    assert elbow[2] == pytest.approx(0.2755 + 0.41, abs=1e-9)
    for p in (shoulder, elbow, wrist):
        assert np.hypot(p[0], p[1]) < 0.0098 + 1e-9
    assert wrist[2] > elbow[2] + 0.2


def test_n_wrist_model_attributes():
    robot = load_robot()
    assert robot.name == "j2n6s300"
    assert robot.joint_names == tuple(f"joint_{i}" for i in range(1, 7))
    assert robot.n_joints == 6
    assert robot.model.nq == 10 and robot.model.nv == 6
    np.testing.assert_array_equal(robot.continuous, [True, False, False, True, True, True])
    np.testing.assert_allclose(np.degrees(robot.lower[1:3]), [47.0, 19.0])
    np.testing.assert_allclose(np.degrees(robot.upper[1:3]), [313.0, 341.0])
    assert np.all(np.isinf(robot.lower[robot.continuous]))
    assert np.all(np.isinf(robot.upper[robot.continuous]))
    np.testing.assert_allclose(np.degrees(robot.velocity_limit), [36, 36, 36, 48, 48, 48])
    assert np.all(robot.acceleration_limit > 0)
    assert robot.within_limits(robot.home_q)
    # Kinova's Home puts the hand about 0.21 m forward, 0.26 m to the side, 0.51 m up
    np.testing.assert_allclose(robot.fk(robot.home_q)[:3, 3], [0.213, -0.257, 0.507], atol=2e-3)


def test_s_wrist_joint5_bounded_and_home_matches_n_wrist():
    s_wrist = load_robot("j2s6s300")
    assert not s_wrist.continuous[4]
    np.testing.assert_allclose(np.degrees([s_wrist.lower[4], s_wrist.upper[4]]), [30.0, 330.0])
    n_home = load_robot("j2n6s300")
    np.testing.assert_allclose(s_wrist.fk(s_wrist.home_q), n_home.fk(n_home.home_q), atol=1e-4)


def test_api_angle_conversions_and_integrate():
    robot = load_robot()
    q = np.radians([275.0, 167.0, 57.0, -120.0, 443.0, 75.0])
    q_pin = robot.to_pin(q)
    assert q_pin.shape == (10,)
    back = robot.from_pin(q_pin, near=q)
    np.testing.assert_allclose(back, q, atol=1e-12)
    wrapped = robot.from_pin(q_pin)
    assert np.all(np.abs(wrapped[robot.continuous]) <= PI)
    dq = np.radians([10.0, -5.0, 3.0, 200.0, -1.0, 0.5])
    np.testing.assert_allclose(robot.integrate(q, dq), q + dq, atol=1e-12)
    np.testing.assert_allclose(robot.fk(q + 2 * PI * robot.continuous), robot.fk(q), atol=1e-12)
    near = robot.wrap_near(q, q + np.radians([350, 0, 0, 350, 350, 350]))
    np.testing.assert_allclose(near[robot.continuous], q[robot.continuous] + 2 * PI)


def test_limit_helpers():
    robot = load_robot()
    q = robot.home_q.copy()
    q[1] = np.radians(40.0)
    assert not robot.within_limits(q)
    (message,) = robot.limit_violations(q)
    assert message.startswith("joint_2=40.0 deg outside [47.0, 313.0]")
    assert robot.within_limits(robot.clamp(q, np.radians(1.0)), np.radians(1.0) - 1e-12)


def test_unknown_robot_lists_known_names():
    with pytest.raises(InputError) as info:
        load_robot("j2n7s300")
    assert "j2n6s300, j2s6s300, j2s6s200" in info.value.one_line()
    assert info.value.exit_code == 3


@pytest.mark.parametrize("name", ROBOTS)
def test_collision_geometry_and_tool(name):
    robot = load_robot(name)
    links = {robot.model.frames[g.parentFrame].name for g in robot.collision_model.geometryObjects}
    assert links == {"base_link", *(f"link_{i}" for i in range(1, 7)), "fingers"}
    poses = robot.link_poses(robot.home_q)
    np.testing.assert_allclose(poses["tool"], robot.fk(robot.home_q), atol=1e-12)
    np.testing.assert_allclose(poses["fingers"], poses["tool"], atol=1e-12)
    # the grasp centre is D6 = 0.16 m beyond the wrist on the last axis (s-wrist: from the
    # joint 5/6 crossing; n-wrist: d6b from the last axis crossing)
    link6_to_tool = np.linalg.norm(poses["tool"][:3, 3] - poses["link_6"][:3, 3])
    expected = 0.10375 + 0.16 if name.startswith("j2s") else 0.0741 * 0.5 / math.sin(PI / 3) + 0.16
    assert link6_to_tool == pytest.approx(expected, abs=1e-9)


def test_a_corrected_model_is_the_calibrations_chain_and_leaves_the_original(robot):
    """with_corrections: FK, and so IK and collisions, follow a calibration's encoder zero
    offsets and link lengths, as the calibration's own chain computes them."""
    from yoeo_robot.calibration.joint_offsets import KinematicChain

    offsets = {2: np.radians(0.3), 3: np.radians(-0.2), 4: np.radians(0.25), 5: np.radians(-0.1)}
    lengths = {3: 0.0012, 4: -0.0008, 5: 0.0015, 6: -0.001}
    corrected = robot.with_corrections(offsets, lengths)
    chain = KinematicChain(robot)
    chain.set_lengths(np.array([lengths.get(k, 0.0) for k in range(1, 7)]))
    offset_vec = np.array([offsets.get(k, 0.0) for k in range(1, 7)])
    rng = np.random.default_rng(4)
    moved = []
    for _ in range(5):
        q = robot.home_q + rng.uniform(-0.5, 0.5, 6)
        np.testing.assert_allclose(corrected.fk(q), chain.fk(q, offset_vec), atol=1e-9)
        moved.append(np.linalg.norm(corrected.fk(q)[:3, 3] - robot.fk(q)[:3, 3]))
    assert min(moved) > 1e-3, "the corrections move the tool by millimetres"
    # the original model is untouched, and no corrections is the same model
    np.testing.assert_allclose(robot.fk(robot.home_q), KinematicChain(robot).fk(robot.home_q))
    assert robot.corrections is None and corrected.corrections["offset_deg"][2] == pytest.approx(
        0.3
    )
    same = robot.with_corrections()
    np.testing.assert_allclose(same.fk(robot.home_q), robot.fk(robot.home_q), atol=1e-12)


def test_a_run_plans_with_the_calibrations_solved_corrections(robot):
    from types import SimpleNamespace

    from yoeo_robot.calibration.result import SolvedJointOffsets
    from yoeo_robot.run.resources import corrected_robot

    solved = SolvedJointOffsets(
        "solved", joints=(2, 3), offset_deg=(0.3, -0.2), length_joints=(4,), length_delta_mm=(1.5,)
    )
    used = corrected_robot(robot, SimpleNamespace(joint_offsets=solved))
    assert used is not robot and used.corrections["length_delta_mm"] == {4: pytest.approx(1.5)}
    expected = robot.with_corrections({2: np.radians(0.3), 3: np.radians(-0.2)}, {4: 0.0015})
    np.testing.assert_allclose(used.fk(robot.home_q), expected.fk(robot.home_q), atol=1e-12)
    for source in ("refused", "off"):
        plain = SimpleNamespace(joint_offsets=SolvedJointOffsets(source))
        assert corrected_robot(robot, plain) is robot
    assert corrected_robot(robot, SimpleNamespace(joint_offsets=None)) is robot
