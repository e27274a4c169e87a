"""Helpers for the driver tests: an FK of the j2n6s300, simulated mock arms, the emulator."""

from __future__ import annotations

import ctypes
import os
from pathlib import Path

import numpy as np

from yoeo_robot.drivers import SimClock, open_driver
from yoeo_robot.drivers.config import MockDriverConfig, MockFaultConfig, MockSimConfig
from yoeo_robot.drivers.motion import plan_joint_move

HOME_DEG = np.array([275.0, 167.5, 57.5, 241.0, 82.7, 75.5])
EMULATOR_SOURCE = Path(__file__).parent / "emulator" / "kinova_emulator.c"


def j2n6s300_fk(q: np.ndarray) -> np.ndarray:
    """base_T_tool of a j2n6s300 by Kinova's classic DH table (API angles in rad).

    Written here, independent of the planning package, so the driver tests do not depend on
    it: the safety layer only needs some correct-shaped forward kinematics.
    """
    d1, d2, d3, d4, d5, d6, e2 = 0.2755, 0.41, 0.2073, 0.0741, 0.0741, 0.16, 0.0098
    aa = np.deg2rad(30.0)
    ca = np.sin(aa) / np.sin(2 * aa)
    alpha = [np.pi / 2, np.pi, np.pi / 2, 2 * aa, 2 * aa, np.pi]
    a = [0.0, d2, 0.0, 0.0, 0.0, 0.0]
    d = [d1, 0.0, -e2, -(d3 + ca * d4), -ca * (d4 + d5), -(ca * d5 + d6)]
    theta = [-q[0], q[1] - np.pi / 2, q[2] + np.pi / 2, q[3], q[4] - np.pi, q[5] + np.pi / 2]
    T = np.eye(4)
    for th, al, ai, di in zip(theta, alpha, a, d, strict=True):
        ct, st, cal, sal = np.cos(th), np.sin(th), np.cos(al), np.sin(al)
        T = T @ np.array(
            [
                [ct, -st * cal, st * sal, ai * ct],
                [st, ct * cal, -ct * sal, ai * st],
                [0.0, sal, cal, di],
                [0.0, 0.0, 0.0, 1.0],
            ]
        )
    return T


def mock_config(**sections) -> MockDriverConfig:
    """A mock config with a simulated clock; ``faults=dict(...)`` and ``mock=dict(...)``."""
    mock = dict(simulated_clock=True)
    mock.update(sections.pop("mock", {}))
    faults = sections.pop("faults", None)
    if faults:
        mock["faults"] = MockFaultConfig(**faults)
    return MockDriverConfig(mock=MockSimConfig(**mock), **sections)


def make_arm(config: MockDriverConfig | None = None, *, clock=None, **sections):
    """A connected mock arm on a simulated clock (or ``clock``) with the test FK."""
    config = config or mock_config(**sections)
    arm = open_driver(
        config,
        clock=clock or SimClock(),
        fk=j2n6s300_fk,
        home_q=np.deg2rad(HOME_DEG),
    )
    arm.connect()
    return arm


def move(arm, delta_deg, *, scale: float = 0.8):
    """A quintic move of ``delta_deg`` (6,) from the arm's measured position."""
    q0 = arm.joint_positions()
    q1 = q0 + np.deg2rad(np.asarray(delta_deg, float))
    return plan_joint_move(
        q0, q1, max_speed=arm.limits.max_speed, max_accel=arm.limits.max_accel, scale=scale
    )


class Emulator:
    """The emulator's extra (Emu*) functions, for reading and steering the emulated arm."""

    def __init__(self, path: Path) -> None:
        # the same handle the driver gets: ctypes.CDLL of one path is one loaded library
        self.lib = ctypes.CDLL(str(path))
        self.lib.EmuSizeof.argtypes = [ctypes.c_char_p]
        self.lib.EmuOffsetof.argtypes = [ctypes.c_char_p]
        self.lib.EmuFailNext.argtypes = [ctypes.c_char_p, ctypes.c_int, ctypes.c_int]
        self.lib.EmuSetDevices.argtypes = [ctypes.c_int, ctypes.c_char_p]
        self.lib.EmuAdvance.argtypes = [ctypes.c_double]
        self.lib.EmuSetFingerObject.argtypes = [ctypes.c_float]
        self.lib.EmuDisconnectAfterSends.argtypes = [ctypes.c_long]
        self.lib.EmuReceivedCount.restype = ctypes.c_long
        self.lib.EmuEraseCount.restype = ctypes.c_long
        self.lib.EmuGetPoint.argtypes = [ctypes.c_long, ctypes.c_void_p]
        self.lib.EmuBlockJoint.argtypes = [ctypes.c_int, ctypes.c_float]
        self.lib.EmuLagDeg.argtypes = [ctypes.c_int]
        self.lib.EmuLagDeg.restype = ctypes.c_float
        self.lib.EmuForceReads.restype = ctypes.c_long
        self.lib.EmuGravityFreeReads.restype = ctypes.c_long
        self.lib.EmuReset()

    def set_torque(self, torque_nm) -> None:
        """The load each actuator reports through GetAngularForce [N m] (up to 7 values)."""
        values = [float(v) for v in torque_nm]
        self.lib.EmuSetTorque((ctypes.c_float * len(values))(*values), len(values))

    def set_gravity(self, torque_nm) -> None:
        """The share of the load GetAngularForceGravityFree takes out [N m]."""
        values = [float(v) for v in torque_nm]
        self.lib.EmuSetGravity((ctypes.c_float * len(values))(*values), len(values))

    def block_joint(self, joint: int, stiffness_nm_per_deg: float) -> None:
        """Block ``joint`` (1-based) where it is: its torque then grows by
        ``stiffness_nm_per_deg`` per degree of commanded motion it cannot make."""
        self.lib.EmuBlockJoint(joint, stiffness_nm_per_deg)

    def unblock_joint(self, joint: int) -> None:
        self.lib.EmuBlockJoint(joint, 0.0)

    def lag_deg(self, joint: int) -> float:
        """Commanded motion a blocked ``joint`` (1-based) could not make [deg]."""
        return float(self.lib.EmuLagDeg(joint))

    def call_log(self) -> list[str]:
        buf = ctypes.create_string_buffer(65536)
        self.lib.EmuGetCallLog(buf, len(buf))
        return [c for c in buf.value.decode().split(";") if c]

    def point(self, index: int):
        from yoeo_robot.drivers.kinova_sdk import TrajectoryPoint

        out = TrajectoryPoint()
        assert self.lib.EmuGetPoint(index, ctypes.byref(out)) == 1
        return out

    def true_velocity_deg_s(self) -> np.ndarray:
        out = (ctypes.c_float * 7)()
        self.lib.EmuGetTrueVelocity(out)
        return np.array(out[:6])

    def true_angles_deg(self) -> np.ndarray:
        out = (ctypes.c_float * 7)()
        self.lib.EmuGetTrueAngles(out)
        return np.array(out[:6])


class PtyPort:
    """The master end of a pseudo-terminal as a serial-like port (non-blocking reads)."""

    def __init__(self, fd: int) -> None:
        self.fd = fd
        os.set_blocking(fd, False)

    def fileno(self) -> int:
        return self.fd

    def read(self, n: int) -> bytes:
        try:
            return os.read(self.fd, n)
        except BlockingIOError:
            return b""

    def write(self, data: bytes) -> int:
        return os.write(self.fd, data)

    def close(self) -> None:
        os.close(self.fd)


def open_pty_pair() -> tuple[PtyPort, str, int]:
    """A pseudo-terminal: (master port, slave device path, slave fd).

    The slave fd stays open (close it after use) so the master never sees a hung-up line
    while pyserial reopens the slave by its path.
    """
    import tty

    master, slave = os.openpty()
    tty.setraw(master)
    return PtyPort(master), os.ttyname(slave), slave
