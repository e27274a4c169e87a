"""Driver configuration: one YAML per backend (``drivers/mock.yaml`` ...), keyed by ``type``.

Every file holds the safety section (joint limits with a margin, speed/acceleration/step
caps, the tool workspace box, the watchdog); its defaults are the j2n6s300 facts and every
check is on unless switched off in the file. Angles are degrees in the YAML (the unit of
Kinova's documentation); the driver converts them to radians once, in
:func:`yoeo_robot.drivers.safety.SafetyLimits.from_config`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import yaml
from pydantic import Field, PrivateAttr, model_validator

from yoeo_robot.config import StrictModel, find_config_file, parse_yaml_model
from yoeo_robot.errors import ConfigError

__all__ = [
    "DRIVER_TYPES",
    "ComplianceConfig",
    "ContactGuardConfig",
    "ControlConfig",
    "DriverConfig",
    "DriverConfigBase",
    "GripperConfig",
    "KinovaRs485Config",
    "KinovaUsbConfig",
    "MockDriverConfig",
    "MockFaultConfig",
    "MockSimConfig",
    "Rs485BusConfig",
    "SafetyConfig",
    "WorkspaceConfig",
    "load_driver_config",
    "resolve_driver_config_path",
]

N_JOINTS = 6
# j2n6s300 (ARCHITECTURE.md facts): joints 2 and 3 bounded, 1, 4, 5, 6 continuous.
J2N6S300_LOWER_DEG: list[float | None] = [None, 47.0, 19.0, None, None, None]
J2N6S300_UPPER_DEG: list[float | None] = [None, 313.0, 341.0, None, None, None]
J2N6S300_SPEED_DEG_S = [36.0, 36.0, 36.0, 48.0, 48.0, 48.0]
# No published acceleration limit: 120/160 deg/s^2 reaches full speed in 0.3 s, gentle
# against what the actuators can do and still fast enough for the planner's trajectories.
DEFAULT_ACCEL_DEG_S2 = [120.0, 120.0, 120.0, 160.0, 160.0, 160.0]


class WorkspaceConfig(StrictModel):
    """Axis-aligned box in the robot base frame that the tool centre must stay inside."""

    enabled: bool = True
    min_m: tuple[float, float, float] = (-0.85, -0.85, 0.0)
    max_m: tuple[float, float, float] = (0.85, 0.85, 1.15)

    @model_validator(mode="after")
    def _ordered(self) -> WorkspaceConfig:
        for axis, lo, hi in zip("xyz", self.min_m, self.max_m, strict=True):
            if not lo < hi:
                raise ValueError(f"min_m.{axis} ({lo}) must be < max_m.{axis} ({hi})")
        return self


class SafetyConfig(StrictModel):
    """Limits the driver enforces below every caller (angles in degrees, as Kinova writes them).

    ``None`` in ``lower_deg``/``upper_deg`` marks a continuous joint.
    """

    lower_deg: list[float | None] = Field(default_factory=lambda: list(J2N6S300_LOWER_DEG))
    upper_deg: list[float | None] = Field(default_factory=lambda: list(J2N6S300_UPPER_DEG))
    joint_margin_deg: float = Field(2.0, ge=0.0, le=20.0)
    max_speed_deg_s: list[float] = Field(default_factory=lambda: list(J2N6S300_SPEED_DEG_S))
    speed_scale: float = Field(1.0, gt=0.0, le=1.0)
    max_accel_deg_s2: list[float] = Field(default_factory=lambda: list(DEFAULT_ACCEL_DEG_S2))
    # per 10 ms cycle; the cap that applies is the smaller of this and the speed cap's
    # distance in one cycle (36 deg/s: 0.36 deg)
    max_step_deg: float = Field(0.6, gt=0.0, le=5.0)
    workspace: WorkspaceConfig = Field(default_factory=WorkspaceConfig)
    watchdog_ms: float = Field(50.0, gt=0.0, le=500.0)
    start_tolerance_deg: float = Field(2.0, gt=0.0, le=30.0)
    max_tracking_error_deg: float = Field(5.0, gt=0.0, le=90.0)
    braking_lag_ms: float = Field(60.0, ge=0.0, le=500.0)
    # after a stop the driver reads the arm until every joint is slower than this, for at
    # most rest_timeout_s; still moving then: the stop is not confirmed (exit 6)
    rest_speed_deg_s: float = Field(0.5, gt=0.0, le=10.0)
    rest_timeout_s: float = Field(1.0, gt=0.0, le=10.0)
    # joint torque limit per joint [N m], checked every cycle against the torques the arm
    # reports (Kinova's angular force); above it the arm stops like any fault (exit 5).
    # None: off (backends that report no torque need it off)
    max_torque_nm: list[float] | None = None

    @model_validator(mode="after")
    def _consistent(self) -> SafetyConfig:
        n = len(self.lower_deg)
        if self.max_torque_nm is not None:
            if len(self.max_torque_nm) != n:
                raise ValueError(
                    f"max_torque_nm has {len(self.max_torque_nm)} entries, lower_deg has {n}"
                )
            for j, v in enumerate(self.max_torque_nm):
                if not v > 0:
                    raise ValueError(f"max_torque_nm[{j}] must be > 0 N m, got {v}")
        for name in ("upper_deg", "max_speed_deg_s", "max_accel_deg_s2"):
            if len(getattr(self, name)) != n:
                raise ValueError(
                    f"{name} has {len(getattr(self, name))} entries, lower_deg has {n}"
                )
        for j, (lo, hi) in enumerate(zip(self.lower_deg, self.upper_deg, strict=True)):
            if (lo is None) != (hi is None):
                raise ValueError(
                    f"joint {j + 1}: lower_deg and upper_deg must both be null (continuous) "
                    "or both be numbers"
                )
            if lo is not None and hi is not None and not lo + 2 * self.joint_margin_deg < hi:
                raise ValueError(
                    f"joint {j + 1}: lower_deg + 2 * joint_margin_deg ({lo} + "
                    f"{2 * self.joint_margin_deg}) must be < upper_deg ({hi})"
                )
        for name in ("max_speed_deg_s", "max_accel_deg_s2"):
            for j, v in enumerate(getattr(self, name)):
                if not v > 0:
                    raise ValueError(f"{name}[{j}] must be > 0, got {v}")
        return self


class ComplianceConfig(StrictModel):
    """Admittance on a task's constrained motion (the hand holding the part): the tool
    yields to the force across its planned path (:mod:`yoeo_robot.drivers.compliance`).
    Needs a backend that reports gravity-free joint torques; elsewhere the motion is stiff."""

    enabled: bool = True
    gain_mm_s_per_n: float = Field(2.0, ge=0.0, le=20.0)
    deadband_n: float = Field(3.0, ge=0.0, le=50.0)
    max_offset_mm: float = Field(40.0, ge=0.0, le=100.0)
    max_speed_mm_s: float = Field(30.0, gt=0.0, le=100.0)


class ContactGuardConfig(StrictModel):
    """Stop a reach onto a grasp at contact (:class:`~yoeo_robot.drivers.compliance.
    ContactGuard`): when the force on the tool grows by ``force_n`` over the reach's start,
    within ``max_short_mm`` of the grasp the hand closes there, further out the arm stops
    (exit 5, reason ``contact``). Needs gravity-free joint torques, as compliance does."""

    enabled: bool = True
    force_n: float = Field(8.0, gt=0.0, le=100.0)
    max_short_mm: float = Field(30.0, ge=0.0, le=200.0)
    baseline_cycles: int = Field(5, ge=1, le=100)


class ControlConfig(StrictModel):
    """The 100 Hz streaming loop: velocity = planned qd + kp * (planned q - measured q)."""

    kp_per_s: float = Field(6.0, ge=0.0, le=30.0)
    settle_s: float = Field(0.5, ge=0.0, le=5.0)
    settle_tolerance_deg: float = Field(0.05, gt=0.0, le=5.0)
    compliance: ComplianceConfig = Field(default_factory=ComplianceConfig)
    guard: ContactGuardConfig = Field(default_factory=ContactGuardConfig)


class GripperConfig(StrictModel):
    """Three-finger gripper; closure is a fraction: 0 = open, 1 = fully closed."""

    timeout_s: float = Field(4.0, gt=0.0, le=30.0)
    force_close_speed_per_s: float = Field(0.6, gt=0.0, le=2.0)
    stall_s: float = Field(0.2, gt=0.0, le=2.0)
    # fingers that moved less than this in stall_s have stopped: 0.005 in 0.2 s, 4 % of the
    # closing speed (two fingers on a held part slowly back-drive the third, 0.0035 per
    # 0.2 s in the physics world, and a grasp must not wait on that creep to time out)
    stall_tolerance: float = Field(0.005, gt=0.0, le=0.1)


class DriverConfigBase(StrictModel):
    """Fields shared by every backend."""

    type: str
    robot: str = "j2n6s300"
    home_deg: list[float] | None = None
    safety: SafetyConfig = Field(default_factory=SafetyConfig)
    control: ControlConfig = Field(default_factory=ControlConfig)
    gripper: GripperConfig = Field(default_factory=GripperConfig)

    _source: Path | None = PrivateAttr(default=None)

    @property
    def source(self) -> Path | None:
        """The YAML file this config was read from (None when built in code)."""
        return self._source

    @model_validator(mode="after")
    def _joint_count(self) -> DriverConfigBase:
        if len(self.safety.lower_deg) != N_JOINTS:
            raise ValueError(
                f"safety.lower_deg has {len(self.safety.lower_deg)} entries; "
                f"the {self.robot} driver drives {N_JOINTS} joints"
            )
        if self.home_deg is not None and len(self.home_deg) != N_JOINTS:
            raise ValueError(f"home_deg needs {N_JOINTS} angles, got {len(self.home_deg)}")
        return self


class MockFaultConfig(StrictModel):
    """Fault injection for the mock arm (all off by default)."""

    disconnect_after_commands: int | None = Field(None, ge=0)
    stall_feedback_after_reads: int | None = Field(None, ge=0)
    stall_feedback_s: float = Field(0.2, gt=0.0, le=10.0)
    joint_error_after_commands: int | None = Field(None, ge=0)
    joint_error_joint: int = Field(2, ge=1, le=N_JOINTS)


class MockSimConfig(StrictModel):
    """Simulated arm: 10 ms control loop, FIFO, first-order velocity lag, fingers."""

    simulated_clock: bool = False
    time_constant_s: float = Field(0.04, gt=0.0, le=1.0)
    actuator_accel_deg_s2: float = Field(600.0, gt=0.0)
    fifo_size: int = Field(2000, ge=1, le=100000)
    fifo_policy: Literal["reject", "block"] = "reject"
    # a slow consumer: the arm takes one FIFO point every this many 10 ms ticks (each point
    # held that long), so a 100 Hz stream fills the FIFO; 1 is the real arm
    consume_every_ticks: int = Field(1, ge=1, le=100)
    # the arm's serial number: names its lock (on the real clock) and its calibration
    serial: str = Field("mock", min_length=1, max_length=64)
    initial_deg: list[float] | None = None
    finger_speed_per_s: float = Field(0.7, gt=0.0, le=10.0)
    object_closure: float | None = Field(None, gt=0.0, le=1.0)
    position_noise_deg: float = Field(0.0, ge=0.0, le=1.0)
    seed: int = 0
    faults: MockFaultConfig = Field(default_factory=MockFaultConfig)

    @model_validator(mode="after")
    def _initial(self) -> MockSimConfig:
        if self.initial_deg is not None and len(self.initial_deg) != N_JOINTS:
            raise ValueError(f"initial_deg needs {N_JOINTS} angles, got {len(self.initial_deg)}")
        return self


class MockDriverConfig(DriverConfigBase):
    """``type: mock``: the simulated arm shipped in the package (dry runs, tests)."""

    type: Literal["mock"] = "mock"
    mock: MockSimConfig = Field(default_factory=MockSimConfig)


class KinovaUsbConfig(DriverConfigBase):
    """``type: kinova_usb``: Kinova's Gen2 USB SDK through ctypes."""

    type: Literal["kinova_usb"] = "kinova_usb"
    library_path: str = "/opt/JACO2SDK/API/USBCommandLayerUbuntu.so"
    serial: str | None = None
    init_fingers_on_connect: bool = False
    finger_max: float = Field(6800.0, gt=0.0)
    home_mode: Literal["trajectory", "firmware"] = "trajectory"
    home_timeout_s: float = Field(30.0, gt=0.0, le=120.0)


class Rs485BusConfig(StrictModel):
    """The USB-to-RS-485 bridge (or python-can's virtual bus for tests and dry runs)."""

    interface: Literal["serial", "virtual"] = "serial"
    channel: str = "/dev/ttyUSB0"
    baudrate: int = Field(115200, ge=9600, le=12_000_000)
    reply_timeout_ms: float = Field(20.0, gt=0.0, le=1000.0)
    bus_log: str | None = None


class KinovaRs485Config(DriverConfigBase):
    """``type: kinova_rs485``: position streaming to the actuators over RS-485."""

    type: Literal["kinova_rs485"] = "kinova_rs485"
    bus: Rs485BusConfig = Field(default_factory=Rs485BusConfig)
    addresses: list[int] = Field(default_factory=lambda: [0x10, 0x11, 0x12, 0x13, 0x14, 0x15])
    position_command: Literal[16, 20] = 16
    max_lead_deg: float = Field(3.0, gt=0.0, le=20.0)
    angle_offset_deg: list[float] = Field(default_factory=lambda: [0.0] * N_JOINTS)
    clear_faults_on_connect: bool = True
    max_bus_load: float = Field(0.9, gt=0.1, le=1.0)

    @model_validator(mode="after")
    def _addresses(self) -> KinovaRs485Config:
        if len(self.addresses) != N_JOINTS:
            raise ValueError(f"addresses needs {N_JOINTS} entries, got {len(self.addresses)}")
        if len(set(self.addresses)) != N_JOINTS:
            raise ValueError("addresses must be distinct")
        for a in self.addresses:
            if not 0x10 <= a <= 0x1F:
                raise ValueError(f"actuator address {a:#04x} outside 0x10..0x1f")
        if len(self.angle_offset_deg) != N_JOINTS:
            raise ValueError(f"angle_offset_deg needs {N_JOINTS} entries")
        return self


DriverConfig = MockDriverConfig | KinovaUsbConfig | KinovaRs485Config

_MODELS: dict[str, type[DriverConfigBase]] = {
    "mock": MockDriverConfig,
    "kinova_usb": KinovaUsbConfig,
    "kinova_rs485": KinovaRs485Config,
}
DRIVER_TYPES = tuple(_MODELS)


def _type_position(text: str) -> tuple[int | None, int | None]:
    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError:
        return None, None
    if isinstance(root, yaml.MappingNode):
        for key, value in root.value:
            if key.value == "type":
                return value.start_mark.line + 1, value.start_mark.column + 1
    return None, None


def load_driver_config(path: str | Path) -> DriverConfig:
    """Read a driver YAML; its ``type`` picks the model. Errors name file:line:col."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError("file not found", path=path) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"cannot read: {exc}", path=path) from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError:
        # the shared parser reports the syntax error with its line and column
        return parse_yaml_model(text, MockDriverConfig, path=path)
    kind = data.get("type") if isinstance(data, dict) else None
    if kind not in _MODELS:
        line, column = _type_position(text)
        what = "missing" if kind is None else f"unknown driver type {kind!r}"
        raise ConfigError(
            f"{what} (valid: {', '.join(DRIVER_TYPES)})",
            path=path,
            line=line or 1,
            column=column or 1,
            field="type",
        )
    config = parse_yaml_model(text, _MODELS[kind], path=path)
    config._source = path
    return config  # type: ignore[return-value]


def resolve_driver_config_path(name_or_path: str | Path, explicit_dir: str | Path | None = None):
    """A driver file from a path or a name (``mock`` -> ``drivers/mock.yaml``, search order)."""
    candidate = Path(name_or_path)
    if candidate.suffix in (".yaml", ".yml"):
        if not candidate.is_file():
            raise ConfigError("file not found", path=candidate)
        return candidate
    return find_config_file("drivers", str(name_or_path), explicit_dir)
