"""SE(3) and Sim(3) helpers on 4x4 numpy arrays.

A transform is named ``a_T_b``: it maps points in frame b to frame a.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "angle_between_rad",
    "dominant_plane",
    "first_outside_box",
    "invert",
    "make_T",
    "plane_hypotheses",
    "rotation_about",
    "rotation_angle_rad",
    "transform_points",
    "transform_vectors",
    "wrap_to_pi",
]


def make_T(R: np.ndarray | None = None, t: np.ndarray | None = None) -> np.ndarray:
    """A 4x4 homogeneous transform from a rotation (3,3) and a translation (3,) [m]."""
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    if t is not None:
        T[:3, 3] = np.asarray(t, dtype=float).reshape(3)
    return T


def invert(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid transform (4,4)."""
    R = T[:3, :3]
    t = T[:3, 3]
    out = np.eye(4)
    out[:3, :3] = R.T
    out[:3, 3] = -R.T @ t
    return out


def transform_points(a_T_b: np.ndarray, points_b: np.ndarray) -> np.ndarray:
    """Map points (N,3) from frame b to frame a, by columns: on a busy CPU the threaded BLAS
    product of an (N,3) by a (3,3) array costs ten times more than three scaled adds."""
    p = np.asarray(points_b, dtype=float)
    R, t = a_T_b[:3, :3], a_T_b[:3, 3]
    return p[:, 0:1] * R[:, 0] + p[:, 1:2] * R[:, 1] + p[:, 2:3] * R[:, 2] + t


def transform_vectors(a_T_b: np.ndarray, vectors_b: np.ndarray) -> np.ndarray:
    """Rotate direction vectors (N,3) from frame b to frame a (no translation)."""
    return np.asarray(vectors_b, dtype=float) @ a_T_b[:3, :3].T


def rotation_about(axis: np.ndarray, angle_rad: float) -> np.ndarray:
    """Rotation matrix about a unit ``axis`` by ``angle_rad`` (Rodrigues)."""
    axis = np.asarray(axis, dtype=float)
    axis = axis / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle_rad) * K + (1 - np.cos(angle_rad)) * (K @ K)


def rotation_angle_rad(R: np.ndarray) -> float:
    """Geodesic angle of a rotation matrix [rad].

    atan2 of the skew and symmetric parts keeps full precision near 0 and pi, where
    arccos of the trace loses about half the digits.
    """
    R = np.asarray(R, dtype=float)
    skew = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return float(np.arctan2(np.linalg.norm(skew) / 2.0, (np.trace(R) - 1.0) / 2.0))


def wrap_to_pi(angle_rad: np.ndarray | float) -> np.ndarray:
    """Angles wrapped into [-pi, pi) [rad]."""
    return (np.asarray(angle_rad, dtype=float) + np.pi) % (2.0 * np.pi) - np.pi


def angle_between_rad(a: np.ndarray, b: np.ndarray) -> float:
    """Angle between two vectors [rad]."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    return float(np.arctan2(np.linalg.norm(np.cross(a, b)), float(a @ b)))


def first_outside_box(
    points: np.ndarray, lo: np.ndarray, hi: np.ndarray, tol: float = 0.0
) -> tuple[int, str] | None:
    """(index, crossed face such as ``'z = 1.145 m > 1.140 m'``) of the first point (N,3)
    more than ``tol`` outside the axis-aligned box ``lo``..``hi``, or None when all are in."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    bad = np.any((pts < lo - tol) | (pts > hi + tol), axis=1)
    if not bad.any():
        return None
    k = int(np.argmax(bad))
    for axis, p, a, b in zip("xyz", pts[k], lo, hi, strict=True):
        if p < a - tol:
            return k, f"{axis} = {p:.3f} m < {a:.3f} m"
        if p > b + tol:
            return k, f"{axis} = {p:.3f} m > {b:.3f} m"
    raise AssertionError("unreachable")


def plane_hypotheses(
    points: np.ndarray, rng: np.random.Generator, count: int
) -> tuple[np.ndarray, np.ndarray]:
    """RANSAC plane hypotheses through ``count`` random triples of ``points`` (N,3): the unit
    normals (K,3) and a point on each plane (K,3) of the K triples that are not degenerate."""
    triples = points[rng.integers(0, len(points), size=(count, 3))]
    normals = np.cross(triples[:, 1] - triples[:, 0], triples[:, 2] - triples[:, 0])
    norms = np.linalg.norm(normals, axis=1)
    keep = norms > 1e-9
    return normals[keep] / norms[keep, None], triples[keep, 0]


def dominant_plane(
    points: np.ndarray,
    rng: np.random.Generator,
    hypotheses: int,
    tolerance_m: float,
    score_points: int,
) -> np.ndarray | None:
    """Mask (N,) of the points (N,3) within ``tolerance_m`` of the plane that holds most of
    them: RANSAC over ``hypotheses`` planes through three points (:func:`plane_hypotheses`),
    each scored on at most ``score_points`` random points (a plane through most of thousands
    of points is as clear on a few hundred), the best one's inliers taken from all. None when
    every triple drawn is degenerate."""
    normals, anchors = plane_hypotheses(points, rng, hypotheses)
    if len(normals) == 0:
        return None
    offsets = np.einsum("ij,ij->i", normals, anchors)
    scored = points
    if len(points) > score_points:
        scored = points[rng.choice(len(points), score_points, False)]
    counts = (np.abs(scored @ normals.T - offsets) < tolerance_m).sum(axis=0)
    best = int(np.argmax(counts))
    return np.abs(points @ normals[best] - offsets[best]) < tolerance_m


def box_half_extents(
    local: np.ndarray, quantile: float, one_sided: float | None = None, face_axis: int = 2
) -> np.ndarray:
    """Half extents (3,) of a box from points (N,3) in its own frame (centre at the origin).

    Per axis, the ``quantile`` of ``|coordinate|``. With ``one_sided``, when at least that
    fraction of the points lie on one side of the centre along ``face_axis`` (a panel's
    normal), that axis takes their median ``|coordinate|`` instead: the points show one face
    across it (a drawer's front, a lid's top), and the face's distance from the centre is
    the half extent; a high quantile would add the noise and any tilt of the face to it.
    """
    half = np.quantile(np.abs(local), quantile, axis=0)
    if one_sided is None or len(local) == 0:
        return half
    positive = float(np.mean(local[:, face_axis] > 0))
    if max(positive, 1.0 - positive) >= one_sided:
        half[face_axis] = abs(float(np.median(local[:, face_axis])))
    return half
