"""ctypes bindings for Kinova's Gen2 USB SDK (``USBCommandLayerUbuntu.so``).

The structures follow the layout of the SDK's ``KinovaTypes.h`` and
``Kinova.API.CommLayerUbuntu.h`` field by field (all 4-byte members, no padding; enums are
C ints). Functions are ``extern "C"`` and return an int, ``1`` (NO_ERROR_KINOVA) meaning
success; C++ reference parameters are pointers at the ABI level, and
``TrajectoryPoint`` / ``KinovaDevice`` are passed by value.

:func:`load_sdk` loads the library and declares the signatures; :class:`KinovaSdk` wraps
each call so that a return code other than 1 raises
:class:`~yoeo_robot.drivers.errors.KinovaApiError` naming the function and the code.
Angles cross this boundary in degrees (and the SDK's GetAngularVelocity reports half the
true joint speed: the x2 is applied by the backend, not here); GetAngularForce reports each
actuator's torque in N m (kinova-ros's ``getJointTorques`` reads it the same way).
"""

from __future__ import annotations

import ctypes
from ctypes import POINTER, Structure, byref, c_char, c_float, c_int, c_uint
from pathlib import Path

from yoeo_robot.drivers.errors import FifoFull, KinovaApiError, LinkLost
from yoeo_robot.errors import ConfigError

__all__ = [
    "ANGULAR_POSITION",
    "ANGULAR_VELOCITY",
    "ERROR_NAMES",
    "FUNCTIONS",
    "HAND_NOMOVEMENT",
    "MAX_KINOVA_DEVICE",
    "NO_ERROR_KINOVA",
    "POSITION_MODE",
    "VELOCITY_MODE",
    "AngularInfo",
    "AngularPosition",
    "CartesianInfo",
    "FingersPosition",
    "KinovaDevice",
    "KinovaSdk",
    "Limitation",
    "TrajectoryFIFO",
    "TrajectoryPoint",
    "UserPosition",
    "load_sdk",
]

NO_ERROR_KINOVA = 1
MAX_KINOVA_DEVICE = 20
SERIAL_LENGTH = 20

# POSITION_TYPE
NOMOVEMENT_POSITION = 0
CARTESIAN_POSITION = 1
ANGULAR_POSITION = 2
CARTESIAN_VELOCITY = 7
ANGULAR_VELOCITY = 8

# HAND_MODE
HAND_NOMOVEMENT = 0
POSITION_MODE = 1
VELOCITY_MODE = 2

# error codes of the command and communication layers
ERROR_NAMES: dict[int, str] = {
    666: "UNKNOWN_ERROR",
    1001: "ERROR_LOAD_USB_LIBRARY",
    1002: "ERROR_OPEN_METHOD",
    1003: "ERROR_WRITE_METHOD",
    1004: "ERROR_READ_METHOD",
    1005: "ERROR_READ_INT_METHOD",
    1006: "ERROR_FREE_LIBRARY",
    1007: "ERROR_JACO_CONNECTION",
    1008: "ERROR_CLAIM_INTERFACE",
    1009: "ERROR_UNKNOWN_DEVICE",
    1010: "ERROR_NOT_INITIALIZED",
    1011: "ERROR_LIBUSB_NO_DEVICE",
    1012: "ERROR_LIBUSB_BUSY",
    1013: "ERROR_LIBUSB_NOT_SUPPORTED",
    1014: "ERROR_SENDPACKET_UNKNOWN",
    1015: "ERROR_NO_DEVICE_FOUND",
    1016: "ERROR_OPERATION_INCOMPLETED",
    1017: "ERROR_RS485_INVALID_HANDLE",
    1018: "ERROR_RS485_IO_PENDING",
    1019: "ERROR_RS485_NOT_ENOUGH_MEMORY",
    1020: "ERROR_RS485_TIMEOUT",
    1021: "ERROR_FUNCTION_NOT_ACCESSIBLE",
    2001: "ERROR_INIT_API",
    2002: "ERROR_LOAD_COMM_DLL",
    2003: "JACO_NACK_FIRST",
    2004: "JACO_COMM_FAILED",
    2005: "JACO_NACK_NORMAL",
    2006: "ERROR_INIT_COMM_METHOD",
    2007: "ERROR_CLOSE_METHOD",
    2008: "ERROR_GET_DEVICE_COUNT_METHOD",
    2009: "ERROR_SEND_PACKET_METHOD",
    2010: "ERROR_SET_ACTIVE_DEVICE_METHOD",
    2011: "ERROR_GET_DEVICES_LIST_METHOD",
    2012: "ERROR_SEMAPHORE_FAILED",
    2013: "ERROR_SCAN_FOR_NEW_DEVICE",
    2014: "ERROR_GET_ACTIVE_DEVICE_METHOD",
    2015: "ERROR_OPEN_RS485_ACTIVATE",
    2100: "ERROR_INVALID_PARAM",
    2101: "ERROR_API_NOT_INITIALIZED",
    2102: "ERROR_INIT_DATA_STRUCTURES_METHOD",
}
# codes that mean the USB link itself is gone
LINK_CODES = frozenset({1007, 1011, 1015, 2004})
# the SDK's answer when the trajectory FIFO cannot take another point
FIFO_CODES = frozenset({1016})


class AngularInfo(Structure):
    """Seven actuator values (deg, deg/s, N m ... depending on the call)."""

    _fields_ = [(f"Actuator{i}", c_float) for i in range(1, 8)]


class CartesianInfo(Structure):
    _fields_ = [(name, c_float) for name in ("X", "Y", "Z", "ThetaX", "ThetaY", "ThetaZ")]


class FingersPosition(Structure):
    _fields_ = [(f"Finger{i}", c_float) for i in range(1, 4)]


class AngularPosition(Structure):
    _fields_ = [("Actuators", AngularInfo), ("Fingers", FingersPosition)]


class Limitation(Structure):
    _fields_ = [
        (name, c_float)
        for name in (
            "speedParameter1",
            "speedParameter2",
            "speedParameter3",
            "forceParameter1",
            "forceParameter2",
            "forceParameter3",
            "accelerationParameter1",
            "accelerationParameter2",
            "accelerationParameter3",
        )
    ]


class UserPosition(Structure):
    _fields_ = [
        ("Type", c_int),  # POSITION_TYPE
        ("Delay", c_float),
        ("CartesianPosition", CartesianInfo),
        ("Actuators", AngularInfo),
        ("HandMode", c_int),  # HAND_MODE
        ("Fingers", FingersPosition),
    ]


class TrajectoryPoint(Structure):
    _fields_ = [
        ("Position", UserPosition),
        ("LimitationsActive", c_int),
        ("SynchroType", c_int),
        ("Limitations", Limitation),
    ]


class TrajectoryFIFO(Structure):
    _fields_ = [("TrajectoryCount", c_uint), ("UsedPercentage", c_float), ("MaxSize", c_uint)]


class KinovaDevice(Structure):
    _fields_ = [
        ("SerialNumber", c_char * SERIAL_LENGTH),
        ("Model", c_char * SERIAL_LENGTH),
        ("VersionMajor", c_int),
        ("VersionMinor", c_int),
        ("VersionRelease", c_int),
        ("DeviceType", c_int),
        ("DeviceID", c_int),
    ]


# name -> argument types (every function returns int)
FUNCTIONS: dict[str, list] = {
    "InitAPI": [],
    "CloseAPI": [],
    "GetDevices": [POINTER(KinovaDevice), POINTER(c_int)],
    "SetActiveDevice": [KinovaDevice],
    "GetAngularPosition": [POINTER(AngularPosition)],
    "GetAngularVelocity": [POINTER(AngularPosition)],
    # actuator torques [N m] in Actuators (gravity load included: the torque limit's reading)
    "GetAngularForce": [POINTER(AngularPosition)],
    # the same less the firmware's gravity model (compliance and the contact guard)
    "GetAngularForceGravityFree": [POINTER(AngularPosition)],
    "GetAngularCommand": [POINTER(AngularPosition)],
    "GetGlobalTrajectoryInfo": [POINTER(TrajectoryFIFO)],
    "SetAngularControl": [],
    "StartControlAPI": [],
    "StopControlAPI": [],
    "SendAdvanceTrajectory": [TrajectoryPoint],
    "SendBasicTrajectory": [TrajectoryPoint],
    "EraseAllTrajectories": [],
    "MoveHome": [],
    "InitFingers": [],
}


def angular_info(values_deg) -> AngularInfo:
    """An AngularInfo from up to seven values (missing actuators are 0)."""
    info = AngularInfo()
    for i, v in enumerate(values_deg):
        setattr(info, f"Actuator{i + 1}", float(v))
    return info


def angular_values(info: AngularInfo, n: int) -> list[float]:
    return [float(getattr(info, f"Actuator{i + 1}")) for i in range(n)]


def fingers_values(fingers: FingersPosition) -> list[float]:
    return [float(fingers.Finger1), float(fingers.Finger2), float(fingers.Finger3)]


def load_sdk(library_path: str | Path, *, config_path: str | Path | None = None) -> ctypes.CDLL:
    """Load the SDK library and declare every function's signature.

    Raises:
        ConfigError: naming the driver YAML and the path when the file is missing, is not a
            loadable library, or lacks one of the functions the driver uses.
    """
    where = config_path if config_path is not None else "<driver config>"
    path = Path(library_path).expanduser()
    if not path.is_file():
        raise ConfigError(
            f"Kinova SDK library not found at {path}",
            path=where,
            field="library_path",
            hint="install Kinova's Gen2 SDK and set library_path to its USBCommandLayerUbuntu.so",
        )
    try:
        lib = ctypes.CDLL(str(path))
    except OSError as exc:
        raise ConfigError(f"cannot load {path}: {exc}", path=where, field="library_path") from None
    missing = [name for name in FUNCTIONS if not hasattr(lib, name)]
    if missing:
        raise ConfigError(
            f"{path} lacks Kinova SDK function(s) {', '.join(missing)}",
            path=where,
            field="library_path",
        )
    for name, argtypes in FUNCTIONS.items():
        fn = getattr(lib, name)
        fn.argtypes = argtypes
        fn.restype = c_int
    return lib


def _raise_for(function: str, code: int) -> None:
    name = ERROR_NAMES.get(code)
    if code in LINK_CODES:
        raise LinkLost(f"Kinova SDK {function} failed: {name} ({code}): USB link lost")
    if code in FIFO_CODES and function in ("SendAdvanceTrajectory", "SendBasicTrajectory"):
        raise FifoFull(f"Kinova SDK {function} failed: {name} ({code}): trajectory FIFO full")
    raise KinovaApiError(function, code, name)


class KinovaSdk:
    """Checked calls into a loaded SDK: each returns normally or raises a typed error."""

    def __init__(self, lib: ctypes.CDLL) -> None:
        self.lib = lib

    def call(self, name: str, *args) -> None:
        code = getattr(self.lib, name)(*args)
        if code != NO_ERROR_KINOVA:
            _raise_for(name, int(code))

    def devices(self) -> list[KinovaDevice]:
        """GetDevices: the arms on USB."""
        array = (KinovaDevice * MAX_KINOVA_DEVICE)()
        result = c_int(0)
        count = int(self.lib.GetDevices(array, byref(result)))
        if result.value != NO_ERROR_KINOVA:
            _raise_for("GetDevices", result.value)
        return [array[i] for i in range(max(0, min(count, MAX_KINOVA_DEVICE)))]

    def angular(self, name: str) -> AngularPosition:
        """GetAngularPosition [deg] / GetAngularVelocity [deg/s, half the true speed] /
        GetAngularForce [N m] / GetAngularCommand [deg]: one value per actuator in
        ``Actuators`` (and the fingers' in ``Fingers`` for position and command)."""
        out = AngularPosition()
        self.call(name, byref(out))
        return out

    def fifo(self) -> TrajectoryFIFO:
        out = TrajectoryFIFO()
        self.call("GetGlobalTrajectoryInfo", byref(out))
        return out
