"""The calibration file (``calibration/camera_to_base.yaml``): write it, and load it with the
checks ``run`` needs (same camera, same robot, not too old).

``base_T_camera`` maps points in the camera frame (OpenCV: x right, y down, z forward) into
the robot base frame [m]; the plan command reads this key. ``calibrate --json`` prints the
same matrix as ``camera_to_base``. Next to it the file keeps its metadata: camera serial
and intrinsics, robot model and id, the board, the method, the sample count, residuals,
the samples folder, the time it was made, the board's mount found (``tool_T_board``), and
in simulation the error against the truth.

``camera`` holds the intrinsics the camera reports; its optional ``intrinsics`` block
(:class:`UsedIntrinsics`) the ones the board poses were computed with: solved from the
calibration's own board views, or the reported (nominal) ones, with the reprojection RMS.
Files written before that block existed load without it (``Calibration.intrinsics`` None).

The optional ``joint_offsets`` block (:class:`SolvedJointOffsets`) holds the encoder zero
offsets [deg] and the link length errors [mm] the calibration refined with the camera and
the board mount (:mod:`yoeo_robot.calibration.joint_offsets`), their standard errors, the
corners' reprojection RMS before and after, or why the refinement was refused or left off;
files without it load with ``Calibration.joint_offsets`` None.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml
from pydantic import Field, field_validator, model_validator

from yoeo_robot.camera import CameraInfo, CameraIntrinsics
from yoeo_robot.config import StrictModel, load_yaml_model
from yoeo_robot.console import console
from yoeo_robot.errors import ConfigError
from yoeo_robot.geometry import rotation_angle_rad

__all__ = [
    "CALIBRATION_FORMAT_VERSION",
    "DEFAULT_CALIBRATION_NAME",
    "PREVIOUS_SUFFIX",
    "Calibration",
    "CalibrationRecord",
    "ReplacedCalibration",
    "SolvedJointOffsets",
    "UsedIntrinsics",
    "arm_id",
    "check_arm_id",
    "load_calibration",
    "replace_calibration",
    "write_calibration",
]

CALIBRATION_FORMAT_VERSION = 1
DEFAULT_CALIBRATION_NAME = "camera_to_base"
_RIGID_TOLERANCE = 1e-3
PREVIOUS_SUFFIX = ".prev"
"""The file a new calibration replaced is kept beside it as ``<name>.yaml.prev``."""


def _rigid(value: list[list[float]], name: str) -> list[list[float]]:
    T = np.asarray(value, dtype=float)
    if T.shape != (4, 4):
        raise ValueError(f"{name} must be a 4x4 matrix (4 rows of 4 numbers), got {T.shape}")
    if not np.all(np.isfinite(T)):
        raise ValueError(f"{name} must hold finite numbers")
    if not np.allclose(T[3], [0.0, 0.0, 0.0, 1.0], atol=1e-9):
        raise ValueError(f"{name}: last row must be [0, 0, 0, 1]")
    R = T[:3, :3]
    if np.abs(R.T @ R - np.eye(3)).max() > _RIGID_TOLERANCE or np.linalg.det(R) < 0:
        raise ValueError(f"{name}: rotation part is not a proper rotation (orthonormal, det +1)")
    return value


@dataclass(frozen=True)
class UsedIntrinsics:
    """The colour intrinsics the board poses (and so ``base_T_camera``) were computed with.

    Attributes:
        intrinsics: the pinhole model used [px].
        source: ``solved`` (from the calibration's board views) or ``nominal`` (the
            camera's reported ones).
        reprojection_rms_px: RMS distance of the board corners to their projection, over
            all views, each view's pose fitted with these intrinsics [px] (None: unknown).
        nominal_rms_px: the same with the nominal intrinsics [px].
        views: the board views they were solved or checked on.
        note: why the nominal ones were used (solve refused, or asked for), else None.
    """

    intrinsics: CameraIntrinsics
    source: str
    reprojection_rms_px: float | None = None
    nominal_rms_px: float | None = None
    views: int = 0
    note: str | None = None

    def to_dict(self) -> dict[str, Any]:
        K = self.intrinsics
        return {
            "source": self.source,
            "fx": round(float(K.fx), 4),
            "fy": round(float(K.fy), 4),
            "cx": round(float(K.cx), 4),
            "cy": round(float(K.cy), 4),
            "width": int(K.width),
            "height": int(K.height),
            "reprojection_rms_px": None
            if self.reprojection_rms_px is None
            else round(float(self.reprojection_rms_px), 5),
            "nominal_rms_px": None
            if self.nominal_rms_px is None
            else round(float(self.nominal_rms_px), 5),
            "views": int(self.views),
            "note": self.note,
        }

    def describe(self) -> str:
        """One line for the user."""
        K = self.intrinsics
        values = f"fx {K.fx:.2f}, fy {K.fy:.2f}, cx {K.cx:.2f}, cy {K.cy:.2f} px"
        rms = ""
        if self.reprojection_rms_px is not None:
            rms = f"; reprojection {self.reprojection_rms_px:.4f} px"
            if self.source == "solved" and self.nominal_rms_px is not None:
                rms += f" (nominal {self.nominal_rms_px:.4f} px)"
        if self.source == "solved":
            head = f"intrinsics solved from {self.views} board views: {values}{rms}"
        else:
            head = f"intrinsics nominal (the camera's): {values}{rms}"
        return head + (f"; {self.note}" if self.note else "")


@dataclass(frozen=True)
class SolvedJointOffsets:
    """The encoder zero offsets and link lengths the calibration refined (or why not).

    The arm's link ``k`` turns by ``q_k + offset_k`` when its encoder reads ``q_k``, and
    joint ``k``'s URDF origin (the link from joint k-1 to joint k) is longer by its length
    error along its own direction; the calibration's ``base_T_camera`` and
    ``tool_T_board`` go with these.

    Attributes:
        source: ``solved`` (``base_T_camera`` and ``tool_T_board`` come from the
            refinement), ``refused`` (the plain hand-eye kept, ``note`` says why) or ``off``
            (``calibrate --joint-offsets off``).
        joints: the joints whose zero was refined, 1-based (Kinova's actuator numbers).
        offset_deg, sd_deg: each one's offset and its standard error [deg] (empty unless
            solved).
        length_joints: the joints whose origin's length was refined, 1-based.
        length_delta_mm, length_sd_mm: each one's length error and its standard error
            [mm] (empty unless solved).
        prior_sd_deg, length_prior_sd_mm: the spreads they were regularised toward 0 with.
        reprojection_rms_px: RMS distance of every board corner to its projection through
            the refined model [px] (None unless solved).
        hand_eye_rms_px: the same through the plain hand-eye's camera, mount and the
            robot model's FK [px].
        camera_change_mm, camera_change_deg: how far the refinement moved
            ``base_T_camera`` from the hand-eye's (None unless solved).
        views: the board views used.
        note: why it was refused or left off, else None.
    """

    source: str
    joints: tuple[int, ...] = ()
    offset_deg: tuple[float, ...] = ()
    sd_deg: tuple[float, ...] = ()
    length_joints: tuple[int, ...] = ()
    length_delta_mm: tuple[float, ...] = ()
    length_sd_mm: tuple[float, ...] = ()
    prior_sd_deg: float | None = None
    length_prior_sd_mm: float | None = None
    reprojection_rms_px: float | None = None
    hand_eye_rms_px: float | None = None
    camera_change_mm: float | None = None
    camera_change_deg: float | None = None
    views: int = 0
    note: str | None = None

    @property
    def solved(self) -> bool:
        return self.source == "solved"

    def offsets_rad(self, n_joints: int = 6) -> np.ndarray:
        """Every joint's zero offset (n_joints,) [rad]: 0 for those not refined (for all
        unless solved)."""
        out = np.zeros(n_joints)
        if self.solved:
            for joint, value in zip(self.joints, self.offset_deg, strict=True):
                out[joint - 1] = np.radians(value)
        return out

    def length_deltas_m(self, n_joints: int = 6) -> np.ndarray:
        """Every joint origin's length error (n_joints,) [m]: 0 for those not refined."""
        out = np.zeros(n_joints)
        if self.solved:
            for joint, value in zip(self.length_joints, self.length_delta_mm, strict=True):
                out[joint - 1] = value * 1e-3
        return out

    def to_dict(self) -> dict[str, Any]:
        def rounded(value: float | None, digits: int) -> float | None:
            return None if value is None else round(float(value), digits)

        return {
            "source": self.source,
            "joints": [int(j) for j in self.joints],
            "offset_deg": [round(float(v), 5) for v in self.offset_deg],
            "sd_deg": [round(float(v), 5) for v in self.sd_deg],
            "length_joints": [int(j) for j in self.length_joints],
            "length_delta_mm": [round(float(v), 4) for v in self.length_delta_mm],
            "length_sd_mm": [round(float(v), 4) for v in self.length_sd_mm],
            "prior_sd_deg": rounded(self.prior_sd_deg, 4),
            "length_prior_sd_mm": rounded(self.length_prior_sd_mm, 4),
            "reprojection_rms_px": rounded(self.reprojection_rms_px, 5),
            "hand_eye_rms_px": rounded(self.hand_eye_rms_px, 5),
            "camera_change_mm": rounded(self.camera_change_mm, 4),
            "camera_change_deg": rounded(self.camera_change_deg, 5),
            "views": int(self.views),
            "note": self.note,
        }

    def describe(self) -> str:
        """One line for the user."""
        if not self.solved:
            what = "left off" if self.source == "off" else "not refined"
            return f"joint zero offsets {what}" + (f": {self.note}" if self.note else "")
        offsets = ", ".join(
            f"j{j} {v:+.3f} +- {sd:.3f}"
            for j, v, sd in zip(self.joints, self.offset_deg, self.sd_deg, strict=True)
        )
        lengths = ", ".join(
            f"j{j} {v:+.2f} +- {sd:.2f}"
            for j, v, sd in zip(
                self.length_joints, self.length_delta_mm, self.length_sd_mm, strict=True
            )
        )
        text = f"joint zero offsets (deg) solved from {self.views} views: {offsets or '-'}"
        if lengths:
            text += f"; link length errors (mm): {lengths}"
        if self.reprojection_rms_px is not None and self.hand_eye_rms_px is not None:
            text += (
                f"; corners {self.reprojection_rms_px:.4f} px (hand-eye "
                f"{self.hand_eye_rms_px:.4f} px)"
            )
        if self.camera_change_mm is not None and self.camera_change_deg is not None:
            text += (
                f"; camera moved {self.camera_change_mm:.2f} mm / "
                f"{self.camera_change_deg:.3f} deg from the hand-eye's"
            )
        return text


def _distinct_joints(v: list[int], name: str) -> list[int]:
    if any(j < 1 or j > 7 for j in v) or len(set(v)) != len(v):
        raise ValueError(f"{name} must be distinct actuator numbers 1..7, got {v}")
    return v


class JointOffsetsRecord(StrictModel):
    source: Literal["solved", "refused", "off"]
    joints: list[int] = Field(default_factory=list)
    offset_deg: list[float] = Field(default_factory=list)
    sd_deg: list[float] = Field(default_factory=list)
    length_joints: list[int] = Field(default_factory=list)
    length_delta_mm: list[float] = Field(default_factory=list)
    length_sd_mm: list[float] = Field(default_factory=list)
    prior_sd_deg: float | None = None
    length_prior_sd_mm: float | None = None
    reprojection_rms_px: float | None = None
    hand_eye_rms_px: float | None = None
    camera_change_mm: float | None = None
    camera_change_deg: float | None = None
    views: int = 0
    note: str | None = None

    @field_validator("joints", "length_joints")
    @classmethod
    def _joints(cls, v: list[int], info) -> list[int]:
        return _distinct_joints(v, info.field_name)

    @model_validator(mode="after")
    def _one_entry_per_joint(self) -> JointOffsetsRecord:
        if self.source == "solved" and not (
            len(self.joints) == len(self.offset_deg) == len(self.sd_deg)
            and len(self.length_joints) == len(self.length_delta_mm) == len(self.length_sd_mm)
        ):
            raise ValueError(
                "offset_deg and sd_deg need one entry per joint, length_delta_mm and "
                "length_sd_mm one per length_joints"
            )
        return self


class IntrinsicsRecord(StrictModel):
    source: Literal["solved", "nominal"]
    fx: float = Field(gt=0)
    fy: float = Field(gt=0)
    cx: float
    cy: float
    width: int = Field(gt=0)
    height: int = Field(gt=0)
    reprojection_rms_px: float | None = None
    nominal_rms_px: float | None = None
    views: int = 0
    note: str | None = None


class CameraRecord(StrictModel):
    serial: str
    model: str
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    dist_coeffs: list[float]
    intrinsics: IntrinsicsRecord | None = None


class RobotRecord(StrictModel):
    model: str
    id: str | None = None


class CalibrationRecord(StrictModel):
    """The calibration file's schema (every key the calibrate command writes)."""

    base_T_camera: list[list[float]]
    format_version: int
    created_utc: str
    camera: CameraRecord
    robot: RobotRecord
    board: dict[str, Any]
    method: str
    samples: int
    residual_mm: float
    residual_deg: float
    tool_T_board: list[list[float]] | None = None
    sample_residuals: list[dict[str, Any]] = Field(default_factory=list)
    dropped: list[int] = Field(default_factory=list)
    rejected: list[dict[str, Any]] = Field(default_factory=list)
    samples_dir: str | None = None
    simulation: dict[str, Any] | None = None
    joint_offsets: JointOffsetsRecord | None = None

    @field_validator("base_T_camera")
    @classmethod
    def _check_base_T_camera(cls, v: list[list[float]]) -> list[list[float]]:
        return _rigid(v, "base_T_camera")

    @field_validator("tool_T_board")
    @classmethod
    def _check_tool_T_board(cls, v: list[list[float]] | None) -> list[list[float]] | None:
        return None if v is None else _rigid(v, "tool_T_board")

    @field_validator("format_version")
    @classmethod
    def _version(cls, v: int) -> int:
        if v != CALIBRATION_FORMAT_VERSION:
            raise ValueError(
                f"unsupported format_version {v} (valid: {CALIBRATION_FORMAT_VERSION})"
            )
        return v

    @field_validator("created_utc")
    @classmethod
    def _time(cls, v: str) -> str:
        _parse_time(v)
        return v


def _parse_time(text: str) -> datetime:
    try:
        t = datetime.fromisoformat(text.replace("Z", "+00:00"))
    except ValueError:
        raise ValueError(f"not an ISO 8601 time: {text!r}") from None
    return t if t.tzinfo is not None else t.replace(tzinfo=timezone.utc)


@dataclass(frozen=True)
class Calibration:
    """A camera-to-base calibration and its metadata.

    Attributes:
        base_T_camera: (4,4) maps camera-frame points into the robot base frame.
        camera: serial, model and intrinsics of the calibrated camera.
        robot, robot_id: the arm's model and id (serial or backend name).
        board: the board description.
        method: the hand-eye method.
        samples: samples used in the solve.
        residual_mm, residual_deg: spread of the board-on-tool estimates (RMS).
        created_utc: when it was computed.
        tool_T_board: the board mount found (4,4), for ``calibrate --check``.
        sample_residuals, dropped, rejected: per-sample details.
        samples_dir: the samples folder it was computed from.
        simulation: in simulation, ``error_mm`` / ``error_deg`` against the truth.
        intrinsics: the intrinsics the board poses were computed with (the file's
            ``camera.intrinsics``; None in files written before it existed).
        joint_offsets: the encoder zero offsets refined with the camera pose (the file's
            ``joint_offsets``; None in files written before it existed).
        path: the file it was read from or written to.
        warnings: what :func:`load_calibration` warned about (old age ...).
    """

    base_T_camera: np.ndarray
    camera: CameraInfo
    robot: str
    robot_id: str | None
    board: dict[str, Any]
    method: str
    samples: int
    residual_mm: float
    residual_deg: float
    created_utc: str
    tool_T_board: np.ndarray | None = None
    sample_residuals: list[dict[str, Any]] = field(default_factory=list)
    dropped: list[int] = field(default_factory=list)
    rejected: list[dict[str, Any]] = field(default_factory=list)
    samples_dir: str | None = None
    simulation: dict[str, Any] | None = None
    intrinsics: UsedIntrinsics | None = None
    joint_offsets: SolvedJointOffsets | None = None
    path: Path | None = None
    warnings: tuple[str, ...] = ()

    @property
    def camera_to_base(self) -> np.ndarray:
        """The same matrix as ``base_T_camera`` (camera -> base), the JSON key's name."""
        return self.base_T_camera

    def age_days(self, now: datetime | None = None) -> float:
        """Days since it was computed."""
        now = now or datetime.now(timezone.utc)
        return (now - _parse_time(self.created_utc)).total_seconds() / 86400.0

    def to_record(self) -> dict[str, Any]:
        """The file's content as plain values."""
        camera = self.camera.to_dict()
        if self.intrinsics is not None:
            camera["intrinsics"] = self.intrinsics.to_dict()
        return {
            "base_T_camera": np.round(self.base_T_camera, 10).tolist(),
            "format_version": CALIBRATION_FORMAT_VERSION,
            "created_utc": self.created_utc,
            "camera": camera,
            "robot": {"model": self.robot, "id": self.robot_id},
            "board": self.board,
            "method": self.method,
            "samples": int(self.samples),
            "residual_mm": round(float(self.residual_mm), 4),
            "residual_deg": round(float(self.residual_deg), 5),
            "tool_T_board": None
            if self.tool_T_board is None
            else np.round(self.tool_T_board, 10).tolist(),
            "sample_residuals": self.sample_residuals,
            "dropped": [int(i) for i in self.dropped],
            "rejected": self.rejected,
            "samples_dir": self.samples_dir,
            "simulation": self.simulation,
            "joint_offsets": None if self.joint_offsets is None else self.joint_offsets.to_dict(),
        }


_HEADER = """\
# Camera-to-base calibration written by `yoeo-robot calibrate` ({created}).
# base_T_camera maps points in the camera frame (OpenCV: x right, y down, z forward) into
# the robot base frame, in metres; `calibrate --json` prints the same matrix as
# `camera_to_base`. Recompute from the saved samples: calibrate --from-samples {samples}
"""


class _Dumper(yaml.SafeDumper):
    pass


def _flow_rows(dumper: yaml.SafeDumper, data: list) -> yaml.Node:
    flow = all(isinstance(v, int | float) for v in data)
    return dumper.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=flow)


_Dumper.add_representer(list, _flow_rows)


def write_calibration(calibration: Calibration, path: str | Path) -> Path:
    """Write the file atomically (a temporary file renamed over ``path``), so an existing
    calibration is replaced only by a complete new one."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = _HEADER.format(
        created=calibration.created_utc, samples=calibration.samples_dir or "DIR"
    ) + yaml.dump(calibration.to_record(), Dumper=_Dumper, sort_keys=False)
    fd, tmp = tempfile.mkstemp(prefix=".calibration-", suffix=".yaml", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as handle:
            handle.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


@dataclass(frozen=True)
class ReplacedCalibration:
    """The calibration file that a new one replaced, kept beside it.

    Attributes:
        kept_as: where the old file now is (``<name>.yaml.prev``).
        created_utc: when the old calibration was made (its ``created_utc``, else the
            file's modification time).
        translation_mm, rotation_deg: how far the new ``base_T_camera`` lies from the old
            one (camera position [mm], camera orientation [deg]); None when the old file
            held no readable matrix.
        note: why the old file could not be compared (None when it could).
    """

    kept_as: Path
    created_utc: str
    translation_mm: float | None
    rotation_deg: float | None
    note: str | None = None

    def to_dict(self) -> dict[str, Any]:
        return {
            "kept_as": str(self.kept_as),
            "created_utc": self.created_utc,
            "translation_mm": None
            if self.translation_mm is None
            else round(self.translation_mm, 3),
            "rotation_deg": None if self.rotation_deg is None else round(self.rotation_deg, 4),
            "note": self.note,
        }

    def describe(self, path: Path) -> str:
        """One line for the user: what was replaced, how far the new one lies from it."""
        if self.translation_mm is None:
            diff = f"not compared: {self.note}"
        else:
            diff = (
                f"the new one differs by {self.translation_mm:.2f} mm / {self.rotation_deg:.3f} deg"
            )
        return f"replaced {path} of {self.created_utc} ({diff}); the old file is {self.kept_as}"


def _old_pose(path: Path) -> tuple[str, np.ndarray | None, str | None]:
    """The old file's date, its ``base_T_camera`` (None when unreadable) and why not."""
    modified = datetime.fromtimestamp(path.stat().st_mtime, timezone.utc)
    created = modified.strftime("%Y-%m-%dT%H:%M:%SZ")
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        return created, None, f"unreadable ({type(exc).__name__})"
    if not isinstance(data, dict):
        return created, None, "not a calibration file"
    if isinstance(data.get("created_utc"), str):
        created = data["created_utc"]
    try:
        T = np.asarray(data["base_T_camera"], dtype=float).reshape(4, 4)
    except (KeyError, TypeError, ValueError):
        return created, None, "no base_T_camera in it"
    if not np.all(np.isfinite(T)):
        return created, None, "its base_T_camera is not finite"
    return created, T, None


def replace_calibration(
    calibration: Calibration, path: str | Path
) -> tuple[Path, ReplacedCalibration | None]:
    """Write ``calibration`` to ``path`` (:func:`write_calibration`); an existing file is
    first kept as ``<path>.prev`` (the one kept before it is dropped). Returns the path
    written and what it replaced (None when there was no file)."""
    path = Path(path)
    if not path.is_file():
        return write_calibration(calibration, path), None
    created, old_T, note = _old_pose(path)
    kept = path.with_name(path.name + PREVIOUS_SUFFIX)
    fd, tmp = tempfile.mkstemp(prefix=".calibration-", suffix=".prev", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(path.read_bytes())
        os.chmod(tmp, path.stat().st_mode & 0o777)
        os.replace(tmp, kept)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    written = write_calibration(calibration, path)
    translation_mm = rotation_deg = None
    if old_T is not None:
        new_T = np.asarray(calibration.base_T_camera, dtype=float)
        translation_mm = float(np.linalg.norm(new_T[:3, 3] - old_T[:3, 3])) * 1e3
        U, _, Vt = np.linalg.svd(old_T[:3, :3])  # as load_calibration reads it
        rotation_deg = float(np.degrees(rotation_angle_rad((U @ Vt).T @ new_T[:3, :3])))
    return written, ReplacedCalibration(kept, created, translation_mm, rotation_deg, note)


def arm_id(arm: Any) -> str:
    """The id a calibration records for a connected ``arm`` (``robot.id``): its serial
    number when the backend reports one (the USB arm), else its backend name (``mock``,
    ``kinova_rs485``)."""
    serial = getattr(arm, "serial", None)
    return str(serial) if serial else str(arm.backend_name)


_RECALIBRATE = "recalibrate with `yoeo-robot calibrate` for this set-up, or pass the matching file"


def check_arm_id(calibration: Calibration, connected_id: str, *, hint: str | None = None) -> None:
    """The calibration must have been made with the connected arm (``connected_id``, from
    :func:`arm_id`), when it records which: another arm stands elsewhere, so its
    ``base_T_camera`` would put every part in the wrong place. Raises :class:`ConfigError`
    (exit 3) with the hint to calibrate (or ``hint``)."""
    if calibration.robot_id is None or calibration.robot_id == connected_id:
        return
    raise ConfigError(
        f"calibrated with arm {calibration.robot_id!r}, but arm {connected_id!r} is "
        "connected; nothing moved",
        path=calibration.path,
        field="robot.id",
        hint=hint
        or "recalibrate with this arm (`yoeo-robot calibrate`; `yoeo-robot calibrate "
        "--mock-arm` for the simulated one), or pass its calibration with --calibration FILE",
    )


def load_calibration(
    path: str | Path,
    *,
    expect_camera: str | None = None,
    expect_robot: str | None = None,
    expect_robot_id: str | None = None,
    max_age_days: float | None = None,
    now: datetime | None = None,
) -> Calibration:
    """Read a calibration file and check that it fits the set-up.

    ``expect_camera`` is the serial of the camera in use, ``expect_robot`` the robot model
    (and ``expect_robot_id`` the arm's id, see :func:`check_arm_id`). A mismatch
    raises :class:`ConfigError` (exit 3) with a hint to recalibrate; an invalid file raises
    it with file:line:col. A calibration older than ``max_age_days`` is returned with a
    warning (printed on stderr and kept in ``Calibration.warnings``).
    """
    path = Path(path)
    record = load_yaml_model(path, CalibrationRecord)
    hint = _RECALIBRATE
    if expect_camera is not None and record.camera.serial != expect_camera:
        raise ConfigError(
            f"calibrated for camera {record.camera.serial!r}, but camera {expect_camera!r} "
            "is in use",
            path=path,
            field="camera.serial",
            hint=hint,
        )
    if expect_robot is not None and record.robot.model != expect_robot:
        raise ConfigError(
            f"calibrated for robot {record.robot.model!r}, but robot {expect_robot!r} is in use",
            path=path,
            field="robot.model",
            hint=hint,
        )
    T = np.asarray(record.base_T_camera, dtype=float)
    U, _, Vt = np.linalg.svd(T[:3, :3])
    T[:3, :3] = U @ Vt
    c = record.camera
    used = None
    if c.intrinsics is not None:
        i = c.intrinsics
        used = UsedIntrinsics(
            intrinsics=CameraIntrinsics(i.width, i.height, i.fx, i.fy, i.cx, i.cy),
            source=i.source,
            reprojection_rms_px=i.reprojection_rms_px,
            nominal_rms_px=i.nominal_rms_px,
            views=i.views,
            note=i.note,
        )
    offsets = None
    if record.joint_offsets is not None:
        j = record.joint_offsets
        offsets = SolvedJointOffsets(
            source=j.source,
            joints=tuple(j.joints),
            offset_deg=tuple(j.offset_deg),
            sd_deg=tuple(j.sd_deg),
            length_joints=tuple(j.length_joints),
            length_delta_mm=tuple(j.length_delta_mm),
            length_sd_mm=tuple(j.length_sd_mm),
            prior_sd_deg=j.prior_sd_deg,
            length_prior_sd_mm=j.length_prior_sd_mm,
            reprojection_rms_px=j.reprojection_rms_px,
            hand_eye_rms_px=j.hand_eye_rms_px,
            camera_change_mm=j.camera_change_mm,
            camera_change_deg=j.camera_change_deg,
            views=j.views,
            note=j.note,
        )
    calibration = Calibration(
        base_T_camera=T,
        camera=CameraInfo.from_dict(c.model_dump(exclude={"intrinsics"})),
        robot=record.robot.model,
        robot_id=record.robot.id,
        board=record.board,
        method=record.method,
        samples=record.samples,
        residual_mm=record.residual_mm,
        residual_deg=record.residual_deg,
        created_utc=record.created_utc,
        tool_T_board=None
        if record.tool_T_board is None
        else np.asarray(record.tool_T_board, dtype=float),
        sample_residuals=record.sample_residuals,
        dropped=record.dropped,
        rejected=record.rejected,
        samples_dir=record.samples_dir,
        simulation=record.simulation,
        intrinsics=used,
        joint_offsets=offsets,
        path=path,
    )
    warnings: list[str] = []
    if max_age_days is not None:
        age = calibration.age_days(now)
        if age > max_age_days:
            warnings.append(
                f"{path}: calibration is {age:.0f} days old (more than {max_age_days:g}); "
                "recalibrate if the camera or the arm has moved"
            )
    if expect_robot_id is not None:
        check_arm_id(calibration, expect_robot_id)
    for text in warnings:
        console.print(f"[yellow]warning:[/yellow] {text}", soft_wrap=True)
    from dataclasses import replace

    return replace(calibration, warnings=tuple(warnings))
