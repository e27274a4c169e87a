"""Calibration samples (joint state, tool pose, image, board detection) and their folder.

A samples folder holds everything a calibration is computed from, so it can be recomputed
offline (``yoeo-robot calibrate --from-samples DIR``)::

    DIR/samples.json       camera (serial, intrinsics), robot, per sample: pose name,
                           joint angles [rad], base_T_tool, image file, detection summary;
                           poses that were skipped and why; in simulation the true
                           base_T_camera and the arm's true encoder offsets and link
                           length errors (for the report only)
    DIR/board.yaml         the board the images show
    DIR/images/NN.jpg      the colour images, one per sample (JPEG, quality 95; folders
                           written before held lossless NN.png, read the same way)

The board is detected in the image as stored (:func:`compress_image`: the JPEG, decoded),
so a calibration recomputed from its folder is the same calibration. A 1280 x 720 view of
the simulated camera takes about 220 KB so (1.4 MB as PNG: the sensor noise does not
compress without loss); against the lossless image the calibration moves by about
0.02 mm / 0.002 deg, a tenth of its error in simulation.

Loading re-detects the board in every image and recomputes ``base_T_tool`` from the joint
angles with the robot model (the stored one is kept for reference).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import yaml

from yoeo_robot.calibration.board import Board, load_board
from yoeo_robot.calibration.detect import BoardDetection, DetectionConfig, detect_board
from yoeo_robot.camera import CameraInfo
from yoeo_robot.errors import InputError

__all__ = [
    "SAMPLES_FORMAT_VERSION",
    "SAMPLE_IMAGE_QUALITY",
    "SAMPLE_IMAGE_SUFFIX",
    "CalibrationSample",
    "SampleSet",
    "compress_image",
    "load_samples",
    "save_samples",
    "utc_now",
]

SAMPLES_FORMAT_VERSION = 1
SAMPLE_IMAGE_QUALITY = 95
"""JPEG quality of the stored sample images (0-100)."""
SAMPLE_IMAGE_SUFFIX = ".jpg"


def compress_image(image_rgb: np.ndarray) -> tuple[bytes, np.ndarray]:
    """A colour image (H,W,3) RGB as its stored file (JPEG, :data:`SAMPLE_IMAGE_QUALITY`)
    and that file decoded (H,W,3) RGB: the image the board is detected in."""
    import cv2

    bgr = np.ascontiguousarray(np.asarray(image_rgb)[..., ::-1])
    ok, encoded = cv2.imencode(
        SAMPLE_IMAGE_SUFFIX, bgr, [cv2.IMWRITE_JPEG_QUALITY, SAMPLE_IMAGE_QUALITY]
    )
    if not ok:
        raise InputError("cannot encode the camera image as JPEG")
    data = encoded.tobytes()
    decoded = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_COLOR)
    return data, np.ascontiguousarray(decoded[..., ::-1])


def utc_now() -> str:
    """The current UTC time, ISO 8601 with a Z."""
    return datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")


@dataclass(frozen=True)
class CalibrationSample:
    """One visited pose.

    Attributes:
        index: position in the collected set (0-based).
        name: the pose's name.
        q_rad: measured joint angles (6,) [rad] after settling.
        base_T_tool: forward kinematics at ``q_rad`` (4,4).
        detection: the board in this view (``detection.ok`` says if usable).
        image: the colour image (H,W,3) RGB (None once only the file is kept).
        image_file: the image's path relative to the samples folder.
        image_bytes: the image file's content, when made at capture
            (:func:`compress_image`); saved as is.
    """

    index: int
    name: str
    q_rad: np.ndarray
    base_T_tool: np.ndarray
    detection: BoardDetection
    image: np.ndarray | None = field(default=None, repr=False)
    image_file: str | None = None
    image_bytes: bytes | None = field(default=None, repr=False)


@dataclass(frozen=True)
class SampleSet:
    """A collected (or reloaded) set of samples with what they need for a solve.

    Attributes:
        camera: the camera the images came from.
        robot: robot model name; robot_id: the arm's serial (or backend name), if known.
        board: the board in the images.
        samples: every visited pose, usable or not.
        skipped: (pose name, reason) of poses that were not visited (unreachable ...).
        created_utc: collection time.
        truth_base_T_camera: the true camera pose (simulation only).
        truth_encoder_offset_rad: the arm's true encoder zero offsets (6,) [rad]
            (simulation only; for the report, never the solve).
        truth_link_length_delta_m: the arm's true joint origin length errors, joint_1 ..
            joint_6 then the tool frame (7,) [m] (simulation only, as the offsets).
    """

    camera: CameraInfo
    robot: str
    robot_id: str | None
    board: Board
    samples: tuple[CalibrationSample, ...]
    skipped: tuple[tuple[str, str], ...] = ()
    created_utc: str = field(default_factory=utc_now)
    truth_base_T_camera: np.ndarray | None = None
    truth_encoder_offset_rad: np.ndarray | None = None
    truth_link_length_delta_m: np.ndarray | None = None

    @property
    def usable(self) -> list[CalibrationSample]:
        return [s for s in self.samples if s.detection.ok]

    @property
    def rejected(self) -> list[CalibrationSample]:
        return [s for s in self.samples if not s.detection.ok]


def _board_yaml(board: Board) -> str:
    data = board.describe()
    data.pop("source", None)
    return yaml.safe_dump(data, sort_keys=False)


def _simulation_block(sample_set: SampleSet) -> dict | None:
    if sample_set.truth_base_T_camera is None:
        return None
    block = {"true_base_T_camera": np.round(sample_set.truth_base_T_camera, 12).tolist()}
    if sample_set.truth_encoder_offset_rad is not None:
        block["true_encoder_offset_rad"] = np.round(
            sample_set.truth_encoder_offset_rad, 12
        ).tolist()
    if sample_set.truth_link_length_delta_m is not None:
        block["true_link_length_delta_m"] = np.round(
            sample_set.truth_link_length_delta_m, 12
        ).tolist()
    return block


def save_samples(sample_set: SampleSet, folder: str | Path) -> Path:
    """Write ``sample_set`` into a new folder (refuses a folder that already holds samples)."""
    import cv2

    folder = Path(folder)
    if (folder / "samples.json").exists():
        raise InputError("already holds samples; choose a new folder", path=folder)
    (folder / "images").mkdir(parents=True, exist_ok=True)
    entries = []
    for s in sample_set.samples:
        name = s.image_file or f"images/{s.index:02d}{SAMPLE_IMAGE_SUFFIX}"
        if s.image_bytes is not None:
            (folder / name).write_bytes(s.image_bytes)
        elif s.image is not None:
            params = [cv2.IMWRITE_JPEG_QUALITY, SAMPLE_IMAGE_QUALITY]
            bgr = np.ascontiguousarray(s.image[..., ::-1])
            if not cv2.imwrite(str(folder / name), bgr, params):
                raise InputError("cannot write the image", path=folder / name)
        entries.append(
            {
                "index": s.index,
                "name": s.name,
                "q_rad": [float(v) for v in s.q_rad],
                "base_T_tool": np.round(s.base_T_tool, 12).tolist(),
                "image": name,
                "detection": s.detection.to_dict(),
            }
        )
    data = {
        "format_version": SAMPLES_FORMAT_VERSION,
        "created_utc": sample_set.created_utc,
        "camera": sample_set.camera.to_dict(),
        "robot": {"model": sample_set.robot, "id": sample_set.robot_id},
        "samples": entries,
        "skipped": [{"name": n, "reason": r} for n, r in sample_set.skipped],
        "simulation": _simulation_block(sample_set),
    }
    (folder / "board.yaml").write_text(_board_yaml(sample_set.board), encoding="utf-8")
    (folder / "samples.json").write_text(json.dumps(data, indent=1), encoding="utf-8")
    return folder


def load_samples(
    folder: str | Path, *, detection: DetectionConfig = DetectionConfig()
) -> SampleSet:
    """Read a samples folder, re-detect the board in its images, recompute the tool poses.

    Raises :class:`InputError` naming the file and key for a missing or malformed part.
    """
    import cv2

    from yoeo_robot.planning.robot import load_robot

    folder = Path(folder)
    meta_path = folder / "samples.json"
    if not meta_path.is_file():
        raise InputError("no samples.json here (not a samples folder)", path=folder)
    try:
        data = json.loads(meta_path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise InputError(f"cannot read: {exc}", path=meta_path) from None
    if data.get("format_version") != SAMPLES_FORMAT_VERSION:
        raise InputError(
            f"unsupported format_version {data.get('format_version')!r} "
            f"(valid: {SAMPLES_FORMAT_VERSION})",
            path=meta_path,
            key="format_version",
        )
    board_path = folder / "board.yaml"
    board = load_board(board_path) if board_path.is_file() else None
    if board is None:
        raise InputError("board.yaml missing from the samples folder", path=folder)
    try:
        camera = CameraInfo.from_dict(data["camera"])
        robot_name = str(data["robot"]["model"])
        robot_id = data["robot"].get("id")
        entries = list(data["samples"])
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"malformed entry: {exc}", path=meta_path, key="camera/robot") from None
    robot = load_robot(robot_name)
    samples = []
    for k, entry in enumerate(entries):
        try:
            q = np.asarray(entry["q_rad"], dtype=float).reshape(robot.n_joints)
            image_name = str(entry["image"])
            name = str(entry.get("name", f"sample {k}"))
            index = int(entry.get("index", k))
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(
                f"malformed entry: {exc}", path=meta_path, key=f"samples[{k}]"
            ) from None
        image_bgr = cv2.imread(str(folder / image_name), cv2.IMREAD_COLOR)
        if image_bgr is None:
            raise InputError("image missing or unreadable", path=folder / image_name)
        image = image_bgr[..., ::-1]
        found = detect_board(image, board, camera.intrinsics, camera.dist_coeffs, detection)
        samples.append(
            CalibrationSample(
                index, name, q, robot.fk(q), found, image=image, image_file=image_name
            )
        )
    truth = offsets = lengths = None
    simulation = data.get("simulation")
    if simulation:
        truth = np.asarray(simulation["true_base_T_camera"], dtype=float)
        if simulation.get("true_encoder_offset_rad") is not None:
            offsets = np.asarray(simulation["true_encoder_offset_rad"], dtype=float)
        if simulation.get("true_link_length_delta_m") is not None:
            lengths = np.asarray(simulation["true_link_length_delta_m"], dtype=float)
    skipped = tuple((str(s["name"]), str(s["reason"])) for s in data.get("skipped", []))
    return SampleSet(
        camera=camera,
        robot=robot_name,
        robot_id=None if robot_id is None else str(robot_id),
        board=replace(board, source=str(board_path)),
        samples=tuple(samples),
        skipped=skipped,
        created_utc=str(data.get("created_utc", "")),
        truth_base_T_camera=truth,
        truth_encoder_offset_rad=offsets,
        truth_link_length_delta_m=lengths,
    )
