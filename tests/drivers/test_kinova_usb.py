"""The kinova_usb backend through ctypes against the compiled SDK emulator."""

from __future__ import annotations

import ctypes
import ctypes.util

import numpy as np
import pytest
from driver_helpers import HOME_DEG, j2n6s300_fk, move

from yoeo_robot.drivers import kinova_sdk as sdk
from yoeo_robot.drivers import load_driver_config, open_driver
from yoeo_robot.drivers.config import KinovaUsbConfig
from yoeo_robot.drivers.errors import FifoFull, KinovaApiError, LinkLost, MotionFault
from yoeo_robot.errors import ConfigError

STRUCTS = [
    "AngularInfo",
    "CartesianInfo",
    "FingersPosition",
    "AngularPosition",
    "Limitation",
    "UserPosition",
    "TrajectoryPoint",
    "TrajectoryFIFO",
    "KinovaDevice",
]
OFFSETS = {
    "UserPosition.Actuators": sdk.UserPosition.Actuators.offset,
    "UserPosition.HandMode": sdk.UserPosition.HandMode.offset,
    "UserPosition.Fingers": sdk.UserPosition.Fingers.offset,
    "TrajectoryPoint.LimitationsActive": sdk.TrajectoryPoint.LimitationsActive.offset,
    "TrajectoryPoint.Limitations": sdk.TrajectoryPoint.Limitations.offset,
    "KinovaDevice.DeviceID": sdk.KinovaDevice.DeviceID.offset,
}


def _arm(library, **fields):
    # the emulated arm runs in real time on a shared, busy test machine: a watchdog with a
    # wide margin (the YAML ships 50 ms); the tests check behaviour, not timing
    fields.setdefault("safety", {"watchdog_ms": 500.0})
    config = KinovaUsbConfig(library_path=str(library), **fields)
    return open_driver(config, fk=j2n6s300_fk, home_q=np.deg2rad(HOME_DEG))


@pytest.mark.parametrize("name", STRUCTS)
def test_struct_sizes_match_the_c_layout(emulator, name):
    assert ctypes.sizeof(getattr(sdk, name)) == emulator.lib.EmuSizeof(name.encode())


def test_field_offsets_match_the_c_layout(emulator):
    for name, offset in OFFSETS.items():
        assert emulator.lib.EmuOffsetof(name.encode()) == offset, name
    assert ctypes.sizeof(sdk.TrajectoryPoint) == 120


def test_missing_library_is_a_one_line_config_error(tmp_path):
    yaml_file = tmp_path / "kinova_usb.yaml"
    yaml_file.write_text("type: kinova_usb\nlibrary_path: /nonexistent/USBCommandLayerUbuntu.so\n")
    arm = open_driver(load_driver_config(yaml_file), fk=j2n6s300_fk, home_q=np.zeros(6))
    with pytest.raises(ConfigError) as info:
        arm.connect()
    line = info.value.one_line()
    assert "\n" not in line
    assert str(yaml_file) in line and "library_path" in line
    assert "/nonexistent/USBCommandLayerUbuntu.so" in line
    assert info.value.exit_code == 3


def test_wrong_library_is_a_config_error(tmp_path):
    not_a_library = tmp_path / "USBCommandLayerUbuntu.so"
    not_a_library.write_text("not an ELF file")
    with pytest.raises(ConfigError, match="cannot load"):
        _arm(not_a_library).connect()
    libm = ctypes.util.find_library("m")
    if libm:
        import os

        path = next(
            (p for p in ("/lib/x86_64-linux-gnu/" + libm, "/usr/lib/" + libm) if os.path.exists(p)),
            None,
        )
        if path:
            with pytest.raises(ConfigError, match="lacks Kinova SDK function"):
                _arm(path).connect()


def test_connect_sequence_and_close(emulator, emulator_library):
    arm = _arm(emulator_library)
    arm.connect()
    assert emulator.call_log() == [
        "InitAPI",
        "GetDevices",
        "SetActiveDevice",
        "StartControlAPI",
        "SetAngularControl",
        "EraseAllTrajectories",
    ]
    assert emulator.lib.EmuControlStarted() == 1
    assert arm.status().extra["serial"] == "PJ00900006161920"
    emulator.lib.EmuClearCallLog()
    arm.close()
    assert emulator.call_log() == [
        "SendAdvanceTrajectory",
        "EraseAllTrajectories",
        "StopControlAPI",
        "CloseAPI",
    ]


def test_choose_arm_by_serial(emulator, emulator_library):
    emulator.lib.EmuSetDevices(2, b"PJ001;PJ002")
    with pytest.raises(ConfigError, match="PJ001, PJ002") as info:
        _arm(emulator_library).connect()
    assert info.value.key == "serial"
    with pytest.raises(ConfigError, match="no arm with serial 'PJ009'"):
        _arm(emulator_library, serial="PJ009").connect()
    with _arm(emulator_library, serial="PJ002") as arm:
        assert arm.serial == "PJ002"


def test_angles_in_degrees_and_velocity_x2(emulator, emulator_library):
    with _arm(emulator_library) as arm:
        state = arm.read_state()
        assert np.allclose(np.rad2deg(state.q), HOME_DEG, atol=1e-4)
        sent = arm.send_velocity(np.deg2rad([1.0, 0, 0, 0, 0, -1.5]))
        point = emulator.point(emulator.lib.EmuReceivedCount() - 1)
        assert point.Position.Type == sdk.ANGULAR_VELOCITY
        assert point.Position.HandMode == sdk.HAND_NOMOVEMENT
        assert point.Position.Actuators.Actuator1 == pytest.approx(1.0)
        assert point.Position.Actuators.Actuator6 == pytest.approx(-1.5)
        assert sent[0] == pytest.approx(np.deg2rad(1.0))
        arm.stop()
        # the emulated arm's clock stands still; one tick takes the point into effect
        emulator.lib.EmuSetManualClock(1)
        arm._send_velocity(np.deg2rad([1.0, 0, 0, 0, 0, -1.5]))
        emulator.lib.EmuAdvance(0.011)
        raw = arm._sdk.angular("GetAngularVelocity")
        true_deg_s = emulator.true_velocity_deg_s()
        assert true_deg_s[0] == pytest.approx(1.0)
        assert raw.Actuators.Actuator1 == pytest.approx(0.5)  # the firmware reports half
        assert np.rad2deg(arm.read_state().qd[0]) == pytest.approx(1.0)  # the driver's x2
        assert np.rad2deg(arm.read_state().qd[5]) == pytest.approx(-1.5)
        emulator.lib.EmuSetManualClock(0)
        arm.stop()


def test_execute_streams_velocity_points_and_ends_with_the_stop_sequence(
    emulator, emulator_library
):
    with _arm(emulator_library) as arm:
        traj = move(arm, [4, -3, 3, 5, -5, 6])
        start = emulator.lib.EmuReceivedCount()
        emulator.lib.EmuClearCallLog()
        log = arm.execute(traj)
        assert log.status == "completed"
        received = emulator.lib.EmuReceivedCount() - start
        motion_rows = int((log.phase != 2).sum())
        assert received == motion_rows + 1  # one point per cycle, then the zero point
        for k in range(motion_rows):
            point = emulator.point(start + k)
            assert point.Position.Type == sdk.ANGULAR_VELOCITY
            got = [getattr(point.Position.Actuators, f"Actuator{j + 1}") for j in range(6)]
            assert np.allclose(got, np.rad2deg(log.qd_commanded[k]), atol=1e-4)
        last = emulator.point(start + received - 1)
        assert not any(getattr(last.Position.Actuators, f"Actuator{j + 1}") for j in range(7))
        calls = [c for c in emulator.call_log() if not c.startswith("GetAngular")]
        assert calls[-2:] == ["SendAdvanceTrajectory", "EraseAllTrajectories"]
        assert np.allclose(emulator.true_angles_deg(), np.rad2deg(traj.q[-1]), atol=0.2)
        assert np.rad2deg(log.error_at_end_of_plan_rad()).max() < 0.5


def test_stop_is_zero_point_then_erase(emulator, emulator_library):
    with _arm(emulator_library) as arm:
        arm.send_velocity(np.deg2rad([2, 0, 0, 0, 0, 0]))
        erased = emulator.lib.EmuEraseCount()
        emulator.lib.EmuClearCallLog()
        arm.stop()
        assert emulator.call_log() == ["SendAdvanceTrajectory", "EraseAllTrajectories"]
        assert emulator.lib.EmuEraseCount() == erased + 1
        assert emulator.lib.EmuFifoDepth() == 0
        last = emulator.point(emulator.lib.EmuReceivedCount() - 1)
        assert last.Position.Type == sdk.ANGULAR_VELOCITY
        assert last.Position.Actuators.Actuator1 == 0.0


def test_return_codes_become_typed_errors(emulator, emulator_library):
    emulator.lib.EmuFailNext(b"InitAPI", 2001, 1)
    with pytest.raises(KinovaApiError) as info:
        _arm(emulator_library).connect()
    assert info.value.code == 2001 and info.value.code_name == "ERROR_INIT_API"
    assert "InitAPI" in str(info.value) and info.value.exit_code == 5
    emulator.lib.EmuFailNext(b"StartControlAPI", 2100, 1)
    with pytest.raises(KinovaApiError, match="StartControlAPI failed: ERROR_INVALID_PARAM"):
        _arm(emulator_library).connect()
    assert emulator.call_log()[-1] == "CloseAPI"  # released after the failed connect
    with _arm(emulator_library) as arm:
        emulator.lib.EmuFailNext(b"GetAngularPosition", 1014, 1)
        with pytest.raises(KinovaApiError, match="ERROR_SENDPACKET_UNKNOWN"):
            arm.read_state()


def test_disconnect_mid_trajectory(emulator, emulator_library):
    arm = _arm(emulator_library)
    arm.connect()
    traj = move(arm, [5, 0, 0, 0, 0, 0])
    emulator.lib.EmuDisconnectAfterSends(30)
    with pytest.raises(MotionFault) as info:
        arm.execute(traj)
    err = info.value
    assert err.reason == "link" and isinstance(err.__cause__, LinkLost)
    assert "ERROR_JACO_CONNECTION" in str(err)
    assert len(err.log) == 30
    arm.close()  # the link is known lost: releasing it fails quietly
    assert not arm.is_connected


def test_close_after_a_fault_does_not_mask_it(emulator, emulator_library):
    emulator.lib.EmuDisconnectAfterSends(20)
    with pytest.raises(MotionFault) as info, _arm(emulator_library) as arm:
        arm.execute(move(arm, [5, 0, 0, 0, 0, 0]))
    assert info.value.reason == "link" and not arm.is_connected


def test_fifo_full(emulator, emulator_library):
    with _arm(emulator_library) as arm:
        emulator.lib.EmuSetManualClock(1)  # the emulated arm's loop stands still
        for _ in range(2000):
            arm._send_velocity(np.zeros(6))
        assert emulator.lib.EmuFifoDepth() == 2000
        assert arm.status().extra["fifo_depth"] == 2000
        with pytest.raises(FifoFull):
            arm._send_velocity(np.zeros(6))
        emulator.lib.EmuClearCallLog()
        arm.stop()  # the zero point finds no room: erase, zero point, erase
        assert emulator.call_log() == [
            "SendAdvanceTrajectory",
            "EraseAllTrajectories",
            "SendAdvanceTrajectory",
            "EraseAllTrajectories",
        ]
        assert emulator.lib.EmuFifoDepth() == 0
        emulator.lib.EmuSetManualClock(0)


def test_fingers(emulator, emulator_library):
    emulator.lib.EmuSetFingerObject(2000.0)  # an object between the fingers
    with _arm(emulator_library) as arm:
        state = arm.close_gripper(mode="position", closure=1.0)
        assert state.contact and np.allclose(state.closure, 2000 / 6800, atol=1e-3)
        calls = emulator.call_log()
        assert "GetAngularCommand" in calls
        point = emulator.point(emulator.lib.EmuReceivedCount() - 1)
        assert point.Position.Type == sdk.ANGULAR_POSITION
        assert point.Position.HandMode == sdk.POSITION_MODE
        assert point.Position.Fingers.Finger1 == pytest.approx(6800.0)
        assert point.Position.Actuators.Actuator2 == pytest.approx(HOME_DEG[1], abs=1e-3)
        emulator.lib.EmuSetFingerObject(6800.0)
        arm.open_gripper()
        emulator.lib.EmuSetFingerObject(1500.0)
        forced = arm.close_gripper(mode="force")
        assert forced.contact and np.allclose(forced.closure, 1500 / 6800, atol=1e-3)
        velocity_points = [
            emulator.point(i)
            for i in range(emulator.lib.EmuReceivedCount() - 5, emulator.lib.EmuReceivedCount())
        ]
        assert any(p.Position.HandMode == sdk.VELOCITY_MODE for p in velocity_points)


def test_firmware_home(emulator, emulator_library):
    with _arm(emulator_library, home_mode="firmware") as arm:
        angles = (ctypes.c_float * 6)(*np.add(HOME_DEG, [6, -4, 5, 0, 0, 3]))
        emulator.lib.EmuSetAngles(angles, 6)
        assert arm.home() is None
        assert "MoveHome" in emulator.call_log()
        assert np.allclose(np.rad2deg(arm.joint_positions()), HOME_DEG, atol=0.01)


# ---------------------------------------------------------------------------- joint torques
TORQUE_LIMIT_NM = [20.0, 20.0, 20.0, 5.0, 5.0, 5.0]
# what a j2n6s300 might carry at rest: gravity on the shoulder and elbow, little on the wrist
LOAD_NM = [0.25, -12.5, 6.75, 0.5, -0.25, 0.125]


def _torque_arm(library, limit=TORQUE_LIMIT_NM):
    return _arm(library, safety={"watchdog_ms": 500.0, "max_torque_nm": limit})


def test_joint_torques_arrive_per_joint_in_newton_metres(emulator, emulator_library):
    emulator.set_torque([*LOAD_NM, 9.0])  # a 7th actuator value the 6-joint arm ignores
    with _torque_arm(emulator_library) as arm:  # the limit is accepted for this backend
        state = arm.read_state()
        assert state.torque is not None and state.torque.shape == (6,)
        np.testing.assert_array_equal(state.torque, LOAD_NM)  # N m as the SDK gives them
        np.testing.assert_array_equal(arm.joint_torques(), LOAD_NM)
        extra = arm.status().extra
        assert extra["torque_nm"] == LOAD_NM and extra["torque_limit_nm"] == TORQUE_LIMIT_NM


def test_without_the_limit_the_loop_skips_the_torque_call(emulator, emulator_library):
    emulator.set_torque(LOAD_NM)
    with _arm(emulator_library) as arm:
        reads = emulator.lib.EmuForceReads()
        assert arm.execute(move(arm, [2, 0, 0, 0, 0, 0])).status == "completed"
        assert arm.read_state().torque is None
        assert emulator.lib.EmuForceReads() == reads  # no GetAngularForce in the loop
        np.testing.assert_array_equal(arm.joint_torques(), LOAD_NM)  # on demand it is there


def test_torque_under_the_limit_completes(emulator, emulator_library):
    emulator.set_torque(LOAD_NM)
    with _torque_arm(emulator_library) as arm:
        reads = emulator.lib.EmuForceReads()
        log = arm.execute(move(arm, [3, -2, 2, 4, -4, 5]))
        assert log.status == "completed"
        assert emulator.lib.EmuForceReads() - reads >= len(log)  # read every cycle


def test_a_blocked_joint_trips_the_torque_limit_and_the_arm_stops(emulator, emulator_library):
    emulator.set_torque(LOAD_NM)
    arm = _torque_arm(emulator_library)
    arm.connect()
    traj = move(arm, [0, 0, 0, 12, 0, 0])
    # joint 4 meets an obstacle: 2 N m per degree it is pushed, so the 5 N m limit is
    # reached about 2.25 deg into the move, well before the 5 deg tracking limit
    emulator.block_joint(4, 2.0)
    emulator.lib.EmuClearCallLog()
    with pytest.raises(MotionFault) as info:
        arm.execute(traj)
    err = info.value
    assert err.reason == "torque" and err.exit_code == 5
    assert "joint 4 torque" in str(err) and "over its limit 5.00 N m" in str(err)
    assert "arm stopped: at rest" in str(err) and err.stop_check["confirmed"] is True
    # it stopped mid-trajectory, pushed 2.25-5 deg: the torque tripped, not the tracking
    assert 10 < int((err.log.phase == 0).sum()) < len(traj)
    assert 2.2 < emulator.lag_deg(4) < 5.0
    # the stop sequence went out: a zero point, then the FIFO emptied
    calls = [c for c in emulator.call_log() if not c.startswith("GetAngular")]
    assert calls[-2:] == ["SendAdvanceTrajectory", "EraseAllTrajectories"]
    last = emulator.point(emulator.lib.EmuReceivedCount() - 1)
    assert not any(getattr(last.Position.Actuators, f"Actuator{j + 1}") for j in range(7))
    assert emulator.lib.EmuFifoDepth() == 0
    np.testing.assert_array_equal(emulator.true_velocity_deg_s(), np.zeros(6))
    assert arm.fault is not None and "torque" in arm.fault
    emulator.unblock_joint(4)
    arm.clear_fault()
    arm.close()


def test_a_compliant_motion_reads_the_gravity_free_torque_and_yields(emulator, emulator_library):
    """GetAngularForceGravityFree is read in every cycle of a compliant motion only: the
    load less the firmware's gravity share. A steady external torque on joint 1 (a force
    across the path) offsets the motion; the stiff move beside it does not read it."""
    from yoeo_robot.drivers.config import ComplianceConfig

    emulator.set_torque([1.5, *LOAD_NM[1:]])
    emulator.set_gravity([0.0, *LOAD_NM[1:]])  # the firmware takes out all but joint 1's
    with _arm(emulator_library) as arm:
        reads = emulator.lib.EmuGravityFreeReads()
        assert arm.execute(move(arm, [0, 0, 0, 0, 3, 0])).status == "completed"
        assert emulator.lib.EmuGravityFreeReads() == reads
        assert arm.read_state().torque_gravity_free is None
        log = arm.execute(move(arm, [0, 0, 0, 0, -3, 0]), compliance=ComplianceConfig())
        assert log.status == "completed"
        assert emulator.lib.EmuGravityFreeReads() - reads >= len(log)
        assert log.compliance["active"] and log.compliance["peak_force_n"] > 1.0
        assert log.compliance["offset_norm_mm"] > 0.5
