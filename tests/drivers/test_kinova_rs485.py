"""The kinova_rs485 backend against emulated actuators: virtual bus and a pseudo-terminal."""

from __future__ import annotations

import itertools
import os
import threading

import can
import numpy as np
import pytest
from driver_helpers import HOME_DEG, j2n6s300_fk, move, open_pty_pair

from yoeo_robot.drivers import open_driver
from yoeo_robot.drivers.config import KinovaRs485Config
from yoeo_robot.drivers.errors import ActuatorNack, FeatureUnavailable, LinkTimeout, MotionFault
from yoeo_robot.drivers.kinova_rs485 import control_period_for
from yoeo_robot.drivers.rs485 import (
    POSITION_COMMAND,
    POSITION_COMMAND_ALL_VALUES,
    Rs485SerialBus,
    read_bus_log,
)
from yoeo_robot.drivers.rs485_emulator import ActuatorSetEmulator
from yoeo_robot.errors import ConfigError

_channels = itertools.count()


def _config(**fields) -> KinovaRs485Config:
    bus = dict(interface="virtual", channel=f"yoeo-test-{next(_channels)}", baudrate=115200)
    bus.update(fields.pop("bus", {}))
    # real time on a shared, busy test machine: a watchdog and a reply timeout with wide
    # margins (the YAML ships 80 ms and 20 ms; 300 ms was once not enough on a loaded 2-core
    # machine); the tests check behaviour, not timing. So is the tracking limit: the
    # emulated actuators follow in real time, and a 30 ms cycle delayed on a loaded machine
    # once left a joint 5.03 deg behind the plan (the shipped limit is 5 deg; the tracking
    # fault itself is tested in test_safety_layer.py)
    bus.setdefault("reply_timeout_ms", 1000.0)
    safety = dict(watchdog_ms=500.0, max_tracking_error_deg=15.0)
    safety.update(fields.pop("safety", {}))
    return KinovaRs485Config(bus=bus, safety=safety, **fields)


@pytest.fixture
def rig():
    """(config, emulator) on a fresh virtual channel; the emulator serves in a thread."""
    made = []

    def build(**fields):
        config = _config(**fields)
        bus = can.Bus(interface="virtual", channel=config.bus.channel, receive_own_messages=False)
        emulator = ActuatorSetEmulator(bus).start()
        made.append((emulator, bus))
        arm = open_driver(config, fk=j2n6s300_fk, home_q=np.deg2rad(HOME_DEG))
        return arm, emulator

    yield build
    for emulator, bus in made:
        emulator.stop()
        bus.shutdown()


def test_control_period_follows_the_bus_speed():
    assert control_period_for(115200, 6, 1, 0.9) == pytest.approx(0.03)
    assert control_period_for(115200, 6, 3, 0.9) == pytest.approx(0.06)
    assert control_period_for(1_000_000, 6, 1, 0.9) == pytest.approx(0.01)


def test_execute_streams_positions_to_every_actuator(rig):
    arm, emulator = rig()
    with arm:
        assert arm.control_period_s == pytest.approx(0.03)
        assert np.allclose(np.rad2deg(arm.joint_positions()), HOME_DEG, atol=1e-3)
        traj = move(arm, [8, -6, 6, 10, -10, 12])
        log = arm.execute(traj)
        assert log.status == "completed"
        assert np.allclose(emulator.positions_deg(), np.rad2deg(traj.q[-1]), atol=0.15)
        commands = [m for m in emulator.received if m.command == POSITION_COMMAND]
        assert len(commands) == 6 * len(log)  # one per joint per cycle, the stop included
        first = commands[:6]
        assert [m.destination for m in first] == list(range(0x10, 0x16))
        # what the backend reports as sent is what the actuators got, as a velocity
        sent_deg = np.array([[m.floats[0] for m in commands[6 * k : 6 * k + 6]] for k in range(3)])
        steps = np.diff(sent_deg, axis=0) / arm.control_period_s
        assert np.allclose(steps, np.rad2deg(log.qd_commanded[1:3]), atol=1e-3)


def test_extended_position_command(rig):
    arm, emulator = rig(position_command=0x14)
    with arm:
        assert arm.control_period_s == pytest.approx(0.06)
        log = arm.execute(move(arm, [0, 0, 0, 5, 0, 0]))
        assert log.status == "completed"
        assert any(m.command == POSITION_COMMAND_ALL_VALUES for m in emulator.received)


def test_position_target_never_leads_the_joint_by_more_than_max_lead(rig):
    arm, _ = rig(max_lead_deg=1.0)
    with arm:
        sent = arm._send_velocity(np.deg2rad([500.0, 0, 0, 0, 0, 0]))
        assert np.rad2deg(sent[0]) == pytest.approx(1.0 / arm.control_period_s, rel=1e-4)
        arm.stop()


def test_nack_during_motion_stops_and_raises(rig):
    arm, emulator = rig()
    arm.connect()
    traj = move(arm, [10, 0, 0, 0, 0, 0])
    emulator.nack_next(0x12, 1)
    with pytest.raises(MotionFault) as info:
        arm.execute(traj)
    assert info.value.reason == "link"
    assert isinstance(info.value.__cause__, ActuatorNack)
    assert info.value.__cause__.address == 0x12 and "0x12" in str(info.value)
    arm.clear_fault()
    arm.close()


def test_fault_cleared_on_connect(rig):
    arm, emulator = rig()
    emulator.inject_fault(0x13)
    with arm:
        assert not emulator.actuators[0x13].fault
        assert arm.execute(move(arm, [0, 0, 0, 3, 0, 0])).status == "completed"


def test_fault_without_clear_is_a_nack(rig):
    arm, emulator = rig(clear_faults_on_connect=False)
    emulator.inject_fault(0x14)
    with arm:
        with pytest.raises(MotionFault) as info:
            arm.execute(move(arm, [0, 0, 0, 0, 4, 0]))
        assert isinstance(info.value.__cause__, ActuatorNack)
        arm.clear_fault()
        assert not emulator.actuators[0x14].fault


def test_silent_actuator_times_out(rig):
    # a short timeout: the fault must stop the motion within its first third
    arm, emulator = rig(bus=dict(reply_timeout_ms=300.0))
    with arm:
        arm.read_state()  # takes the answers of the connect exchange
        emulator.silence(0x13)
        with pytest.raises(LinkTimeout, match="0x13"):
            arm.read_state()  # asks again: before any motion a plain link fault
        emulator.silence(0x13, False)
        traj = move(arm, [6, 0, 0, 0, 0, 0])
        timer = threading.Timer(0.3, emulator.silence, args=(0x13,))
        timer.start()
        with pytest.raises(MotionFault) as info:
            arm.execute(traj)
        timer.join()
        assert isinstance(info.value.__cause__, LinkTimeout) and "0x13" in str(info.value)
        assert 5 <= len(info.value.log) < len(traj) // 3
        emulator.silence(0x13, False)
        arm.clear_fault()


def test_watchdog_must_outlast_the_control_period(rig):
    arm, _ = rig(position_command=0x14, safety=dict(watchdog_ms=50.0))  # 60 ms cycle
    with pytest.raises(ConfigError, match="watchdog_ms"):
        arm.connect()
    assert not arm.is_connected


def test_no_fingers_on_this_channel(rig):
    arm, _ = rig()
    with arm:
        with pytest.raises(FeatureUnavailable, match="kinova_usb"):
            arm.close_gripper()
        assert arm.status().fingers is None


def test_bus_log_records_and_replays_the_traffic(rig, tmp_path):
    path = tmp_path / "rs485.asc"
    arm, emulator = rig(bus=dict(bus_log=str(path)))
    with arm:
        log = arm.execute(move(arm, [2, 0, 0, 0, 0, 0]))
    frames = read_bus_log(path)
    sent = [m for rx, m in frames if not rx]
    received = [m for rx, m in frames if rx]
    # one command per joint per cycle, and the hold sent by close()
    assert len([m for m in sent if m.command == POSITION_COMMAND]) == 6 * (len(log) + 1)
    assert len(received) == len(sent)
    assert [m for m in sent] == [m for m in emulator.received]


def test_over_a_pseudo_terminal_with_the_serial_framing():
    master, name, slave = open_pty_pair()
    device_bus = Rs485SerialBus(port=master)
    emulator = ActuatorSetEmulator(device_bus).start()
    config = KinovaRs485Config(
        bus=dict(interface="serial", channel=name, baudrate=115200, reply_timeout_ms=1000.0),
        safety=dict(watchdog_ms=500.0),
    )
    arm = open_driver(config, fk=j2n6s300_fk, home_q=np.deg2rad(HOME_DEG))
    try:
        with arm:
            log = arm.execute(move(arm, [5, 5, -5, 0, 0, 0]))
            assert log.status == "completed"
            status = arm.status().to_dict()
            assert status["extra"]["bus"]["rejected"] == 0
            assert status["extra"]["bus"]["rx"] >= 6 * len(log)
        assert np.allclose(
            emulator.positions_deg()[:3], np.add(HOME_DEG[:3], [5, 5, -5]), atol=0.15
        )
    finally:
        emulator.stop()
        device_bus.shutdown()
        os.close(slave)


# ---------------------------------------------------------------------------- joint torques
TORQUE_LIMIT_NM = [20.0, 20.0, 20.0, 5.0, 5.0, 5.0]
LOAD_NM = [0.25, -12.5, 6.75, 0.5, -0.25, 0.125]


def _load(emulator, torque_nm=LOAD_NM):
    for address, torque in zip(range(0x10, 0x16), torque_nm, strict=True):
        emulator.set_torque(address, torque)


def test_torques_come_with_the_extended_command(rig):
    arm, emulator = rig(position_command=0x14, safety=dict(max_torque_nm=TORQUE_LIMIT_NM))
    _load(emulator)
    with arm:  # the limit is accepted with 0x14
        state = arm.read_state()  # the 0x02 answers of the connect
        assert state.torque is not None and state.torque.shape == (6,)
        np.testing.assert_array_equal(state.torque, LOAD_NM)  # N m, per joint, unconverted
        emulator.set_torque(0x11, -13.0)
        log = arm.execute(move(arm, [0, 0, 0, 4, 0, 0]))  # under the limit: completes
        assert log.status == "completed"
        assert arm.read_state().torque[1] == -13.0  # the 0x15 answers carry it too
        assert arm.status().extra["torque_nm"][1] == -13.0


def test_a_torque_over_the_limit_stops_the_arm_mid_trajectory(rig):
    arm, emulator = rig(position_command=0x14, safety=dict(max_torque_nm=TORQUE_LIMIT_NM))
    _load(emulator)
    with arm:
        traj = move(arm, [0, 0, 0, 15, 0, 0])
        goal_deg = np.rad2deg(traj.q[-1][3])
        # joint 4 meets an obstacle 0.25 s into the move
        timer = threading.Timer(0.25, emulator.set_torque, args=(0x13, 6.5))
        timer.start()
        with pytest.raises(MotionFault) as info:
            arm.execute(traj)
        timer.join()
        err = info.value
        assert err.reason == "torque" and err.exit_code == 5
        assert "joint 4 torque 6.50 N m over its limit 5.00 N m" in str(err)
        assert "arm stopped: at rest" in str(err) and err.stop_check["confirmed"] is True
        assert abs(emulator.positions_deg()[3] - goal_deg) > 1.0  # stopped short of the goal
        # the stop held every joint where it was measured
        hold = [m for m in emulator.received if m.command == POSITION_COMMAND_ALL_VALUES][-6:]
        assert [m.destination for m in hold] == list(range(0x10, 0x16))
        assert np.allclose([m.floats[0] for m in hold], emulator.positions_deg(), atol=0.5)
        emulator.set_torque(0x13, 0.5)
        arm.clear_fault()


def test_the_plain_command_reports_no_torque_and_refuses_the_limit(rig):
    arm, emulator = rig()  # position_command 0x10: the 0x11 answers
    _load(emulator)
    with arm:
        assert arm.read_state().torque is None
        arm.execute(move(arm, [0, 0, 0, 2, 0, 0]))
        assert arm.read_state().torque is None  # even though the emulator sends one
    arm, _ = rig(safety=dict(max_torque_nm=TORQUE_LIMIT_NM))
    with pytest.raises(ConfigError, match="only with position_command 0x14") as info:
        arm.connect()
    assert info.value.key == "safety.max_torque_nm" and not arm.is_connected
