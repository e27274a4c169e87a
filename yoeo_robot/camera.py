"""Camera types every stage shares: the pinhole model, one colour frame, a device's identity.

On the ground floor so that capture (RealSense, files), calibration, the simulated lab and
the renderer all use the same types without importing one another. Frames: OpenCV (x right,
y down, z forward); pixel (u, v) with integers at pixel centres.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from yoeo_robot.errors import InputError

__all__ = [
    "DEFAULT_INTRINSICS",
    "CameraImage",
    "CameraInfo",
    "CameraIntrinsics",
    "ColorCamera",
    "aligned_depth_intrinsics",
]


@functools.lru_cache(maxsize=8)
def _ray_directions(
    width: int, height: int, fx: float, fy: float, cx: float, cy: float
) -> np.ndarray:
    u, v = np.meshgrid(np.arange(width), np.arange(height))
    dirs = np.stack([(u - cx) / fx, (v - cy) / fy, np.ones(u.shape)], axis=-1)
    dirs.setflags(write=False)
    return dirs


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole camera: image size [px], focal lengths and principal point [px].

    ``cx``/``cy`` default to the image centre ((width - 1) / 2, (height - 1) / 2).
    """

    width: int = 640
    height: int = 480
    fx: float = 600.0
    fy: float = 600.0
    cx: float | None = None
    cy: float | None = None

    def __post_init__(self) -> None:
        if self.width < 8 or self.height < 8:
            raise InputError(
                f"image size {self.width}x{self.height} is too small (min 8x8)", key="intrinsics"
            )
        if not (self.fx > 0 and self.fy > 0):
            raise InputError(
                f"focal lengths must be positive, got fx={self.fx}, fy={self.fy}", key="intrinsics"
            )
        if self.cx is None:
            object.__setattr__(self, "cx", (self.width - 1) / 2.0)
        if self.cy is None:
            object.__setattr__(self, "cy", (self.height - 1) / 2.0)

    @property
    def matrix(self) -> np.ndarray:
        """The 3x3 pinhole matrix K."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @classmethod
    def from_matrix(cls, K: np.ndarray, width: int, height: int) -> CameraIntrinsics:
        K = np.asarray(K, dtype=float)
        return cls(width, height, float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]))

    def ray_directions(self) -> np.ndarray:
        """Camera-frame ray of every pixel (H,W,3) with z = 1, so depth = ray parameter.

        The array is shared between calls: treat it as read-only.
        """
        return _ray_directions(self.width, self.height, self.fx, self.fy, self.cx, self.cy)

    @property
    def half_fov_rad(self) -> float:
        """The smaller of the horizontal and vertical half fields of view [rad]."""
        return float(
            min(np.arctan(self.width / 2.0 / self.fx), np.arctan(self.height / 2.0 / self.fy))
        )


@dataclass(frozen=True)
class CameraInfo:
    """Identity and model of a colour camera.

    Attributes:
        serial: serial number (``sim-tripod`` for the simulated one).
        model: product name.
        intrinsics: pinhole model of the colour stream [px].
        dist_coeffs: OpenCV distortion (k1, k2, p1, p2, k3) of the colour stream.
    """

    serial: str
    model: str
    intrinsics: CameraIntrinsics
    dist_coeffs: np.ndarray

    def to_dict(self) -> dict:
        K = self.intrinsics
        return {
            "serial": self.serial,
            "model": self.model,
            "width": K.width,
            "height": K.height,
            "fx": float(K.fx),
            "fy": float(K.fy),
            "cx": float(K.cx),
            "cy": float(K.cy),
            "dist_coeffs": [float(v) for v in np.asarray(self.dist_coeffs).ravel()],
        }

    @classmethod
    def from_dict(cls, data: dict) -> CameraInfo:
        K = CameraIntrinsics(
            int(data["width"]),
            int(data["height"]),
            float(data["fx"]),
            float(data["fy"]),
            float(data["cx"]),
            float(data["cy"]),
        )
        return cls(
            str(data["serial"]), str(data["model"]), K, np.asarray(data["dist_coeffs"], float)
        )


@dataclass(frozen=True)
class CameraImage:
    """One colour frame: (H,W,3) uint8 RGB, the camera it came from, its time [s]."""

    image: np.ndarray
    info: CameraInfo
    t: float


class ColorCamera(Protocol):
    """What the calibration needs from a camera."""

    info: CameraInfo

    def grab(self) -> CameraImage:
        """A fresh colour frame."""
        ...

    def close(self) -> None:
        """Release the device."""
        ...


DEFAULT_INTRINSICS = CameraIntrinsics(1280, 720, 912.4, 910.8, 645.3, 362.7)
"""The default tripod colour camera: 1280x720 like a RealSense D435's colour stream."""


def aligned_depth_intrinsics(colour: CameraIntrinsics, factor: int = 2) -> CameraIntrinsics:
    """The colour intrinsics at 1/``factor`` resolution (pixel centres stay consistent)."""
    return CameraIntrinsics(
        width=colour.width // factor,
        height=colour.height // factor,
        fx=colour.fx / factor,
        fy=colour.fy / factor,
        cx=(colour.cx + 0.5) / factor - 0.5,
        cy=(colour.cy + 0.5) / factor - 0.5,
    )
