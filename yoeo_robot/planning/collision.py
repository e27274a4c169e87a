"""Collision safety of a trajectory: every link above the table, outside the object's box.

The arm's collision cylinders (from the URDF) are checked against two obstacles with coal
distance queries (through Pinocchio's geometry model, one C++ call per sample): the table,
a half-space ``z <= height`` in the base frame, and the object's oriented box. The fingers
may touch the object during the ``contact`` phase (and any other link named in
``CollisionConfig.contact_exempt_links``); nothing may touch the table. The base and the
first link are mounted on the table and only turn about the vertical, so they are left out
of the table check.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from yoeo_robot.parts import PartEstimate
from yoeo_robot.planning.errors import CollisionRefusal
from yoeo_robot.planning.robot import RobotModel
from yoeo_robot.trajectory import JointTrajectory

__all__ = [
    "ClearanceReport",
    "CollisionConfig",
    "ObjectBox",
    "Table",
    "WorkspaceBox",
    "check_trajectory",
    "clearance_at",
    "link_displacement_bounds",
    "object_box_from_parts",
]


@dataclass(frozen=True)
class Table:
    """The table plane ``z = height_m`` in the robot base frame (the arm's mounting plane is
    z = 0); everything below it is solid."""

    height_m: float = 0.0


@dataclass(frozen=True)
class ObjectBox:
    """An oriented box around the object (base frame): ``base_T_box`` (4,4), centre at the
    origin, ``extents`` (3,) [m] along the box axes."""

    base_T_box: np.ndarray
    extents: np.ndarray

    def to_dict(self) -> dict:
        return {
            "base_T_box": np.asarray(self.base_T_box).tolist(),
            "extents": np.asarray(self.extents).tolist(),
        }

    @classmethod
    def from_dict(cls, data: dict) -> ObjectBox:
        """From ``{"base_T_box": 4x4, "extents": [3]}`` or ``{"R", "t", "extents"}``."""
        if "base_T_box" in data:
            T = np.asarray(data["base_T_box"], dtype=float).reshape(4, 4)
        else:
            T = np.eye(4)
            T[:3, :3] = np.asarray(data["R"], dtype=float).reshape(3, 3)
            T[:3, 3] = np.asarray(data["t"], dtype=float).reshape(3)
        return cls(T, np.asarray(data["extents"], dtype=float).reshape(3))

    def contains(self, points: np.ndarray, margin_m: float = 0.0) -> np.ndarray:
        """Whether points (N,3) in the base frame lie inside the box grown by ``margin_m``."""
        local = (np.asarray(points, dtype=float) - self.base_T_box[:3, 3]) @ self.base_T_box[:3, :3]
        return np.all(np.abs(local) <= self.extents / 2.0 + margin_m, axis=1)


@dataclass(frozen=True)
class WorkspaceBox:
    """The axis-aligned box (robot base frame) the tool centre must stay in: the driver's
    safety box (``safety.workspace``), known to the planner so that a plan leaving it is
    refused, and another alternative tried, before the driver would refuse it.

    ``margin_m`` keeps planned positions this far inside every face, so that the executed
    motion, which follows the plan within the tracking tolerance, stays inside too.
    """

    min_m: np.ndarray
    max_m: np.ndarray
    margin_m: float = 0.01

    @classmethod
    def from_limits(cls, limits, margin_m: float = 0.01) -> WorkspaceBox | None:
        """The box of driver safety limits (:class:`~yoeo_robot.drivers.safety.SafetyLimits`),
        None when the driver's box is off."""
        if getattr(limits, "workspace_min", None) is None:
            return None
        return cls(
            np.asarray(limits.workspace_min, float),
            np.asarray(limits.workspace_max, float),
            float(margin_m),
        )

    def first_exit(self, points: np.ndarray) -> tuple[int, str] | None:
        """(index, which face) of the first point (N,3) outside the shrunk box, else None."""
        from yoeo_robot.geometry import first_outside_box

        return first_outside_box(
            points,
            np.asarray(self.min_m, float) + self.margin_m,
            np.asarray(self.max_m, float) - self.margin_m,
        )


def object_box_from_parts(parts: list[PartEstimate], reference: PartEstimate) -> ObjectBox:
    """The box, aligned with ``reference``'s axes, that encloses every part's box (all in the
    same frame). Used when no object box is given: it holds the detected parts, not
    necessarily the whole object body."""
    R = np.asarray(reference.R, dtype=float)
    corners = []
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) / 2.0
    for part in parts:
        local = signs * np.asarray(part.extents, dtype=float)
        world = local @ np.asarray(part.R, dtype=float).T + np.asarray(part.t, dtype=float)
        corners.append(world)
    points = np.concatenate(corners) @ R
    lo, hi = points.min(axis=0), points.max(axis=0)
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = R @ ((lo + hi) / 2.0)
    return ObjectBox(T, hi - lo)


@dataclass(frozen=True)
class CollisionConfig:
    """Clearances and exemptions.

    Attributes:
        table_clearance_m: every checked link keeps this distance above the table [m].
        object_clearance_m: distance kept from the object's box [m].
        table_exempt_links: links mounted on the table, left out of the table check.
        contact_exempt_links: links allowed into the object's box during ``contact``.
        box_exempt_links: links left out of the box check in every phase (the table check
            still covers them).
        stride: check every ``stride``-th 100 Hz sample (1 = all); the last is always checked.
        coarse_stride: distance queries run on every ``coarse_stride``-th of those samples
            (and the last); every other sample is covered by a conservative bound (the
            query result at the neighbouring queried sample minus the largest displacement
            of the link between them, :func:`link_displacement_bounds`) and is queried
            itself only where that bound does not prove the clearance, so the verdict (and
            the first offending sample) is that of querying every sample. The samples
            around the smallest queried distance of each obstacle are queried too, so the
            reported minima are those of the neighbourhood where they occur. 1 queries
            every sample.
    """

    table_clearance_m: float = 0.01
    object_clearance_m: float = 0.005
    table_exempt_links: tuple[str, ...] = ("base_link", "link_1")
    contact_exempt_links: tuple[str, ...] = ("fingers",)
    box_exempt_links: tuple[str, ...] = ()
    stride: int = 1
    coarse_stride: int = 10


@dataclass(frozen=True)
class ClearanceReport:
    """Smallest distances found by the queries [m] (inf when an obstacle was absent) and
    where.

    ``samples_checked`` counts the samples whose clearance was established (by a query or by
    the displacement bound); ``distance_queries`` the samples actually queried.
    """

    min_table_clearance_m: float
    min_table_link: str
    min_object_clearance_m: float
    min_object_link: str
    samples_checked: int
    distance_queries: int = 0

    def to_dict(self) -> dict:
        return {
            "min_table_clearance_m": self.min_table_clearance_m,
            "min_table_link": self.min_table_link,
            "min_object_clearance_m": self.min_object_clearance_m,
            "min_object_link": self.min_object_link,
            "samples_checked": self.samples_checked,
            "distance_queries": self.distance_queries,
        }


@functools.lru_cache(maxsize=8)
def _cached_bounds(robot: RobotModel) -> np.ndarray:
    arms = link_displacement_bounds(robot)
    arms.setflags(write=False)
    return arms


def link_displacement_bounds(robot: RobotModel) -> np.ndarray:
    """Lever arms (n_joints, n_geometries) [m/rad]: no point of collision geometry ``g``
    moves further than ``sum_j |dq_j| * arms[j, g]`` when the joints move by ``dq`` [rad]
    (along any joint path whose per-joint travel is at most ``|dq_j|``), whatever the
    configuration.

    A rotation by ``a`` about joint ``j`` moves a point at distance ``r`` from its axis by
    ``2 r sin(a / 2) <= r |a|``; ``r`` is bounded, independently of the configuration, by the
    distance from the joint's origin along the kinematic chain (the lengths of the joint
    offsets after ``j``, then the geometry's offset) plus the geometry's bounding-sphere
    radius. Moving the joints one after the other adds these displacements (triangle
    inequality). Joints that do not carry the geometry contribute zero.
    """
    model = robot.model
    geoms = robot.collision_model.geometryObjects
    arms = np.zeros((robot.n_joints, len(geoms)))
    for g, go in enumerate(geoms):
        shape = go.geometry
        shape.computeLocalAABB()
        centre = go.placement.rotation @ np.asarray(shape.aabb_center) + go.placement.translation
        reach = float(np.linalg.norm(centre)) + float(shape.aabb_radius)
        chain = [int(j) for j in model.supports[go.parentJoint] if j > 0]
        for j in reversed(chain):
            arms[int(model.joints[j].idx_v), g] = reach
            reach += float(np.linalg.norm(model.jointPlacements[j].translation))
    return arms


class _Scene:
    """The arm's geometry plus the obstacles, with the link-obstacle pairs to query."""

    def __init__(self, robot: RobotModel, table: Table | None, box: ObjectBox | None) -> None:
        import coal
        import pinocchio as pin

        self.robot = robot
        self.geom_model = pin.GeometryModel()
        self.link_of: list[str] = []
        for go in robot.collision_model.geometryObjects:
            self.geom_model.addGeometryObject(pin.GeometryObject(go))
            self.link_of.append(robot.model.frames[go.parentFrame].name)
        n_links = len(self.link_of)
        self.table_pairs: list[tuple[int, str]] = []
        self.box_pairs: list[tuple[int, str]] = []
        if table is not None:
            halfspace = coal.Halfspace(np.array([0.0, 0.0, 1.0]), float(table.height_m))
            table_id = self.geom_model.addGeometryObject(
                pin.GeometryObject("table", 0, 0, pin.SE3.Identity(), halfspace)
            )
            self.table_pairs = [(i, self.link_of[i]) for i in range(n_links)]
            for i in range(n_links):
                self.geom_model.addCollisionPair(pin.CollisionPair(i, table_id))
        if box is not None:
            shape = coal.Box(*np.asarray(box.extents, dtype=float))
            box_id = self.geom_model.addGeometryObject(
                pin.GeometryObject("object", 0, 0, pin.SE3(np.asarray(box.base_T_box)), shape)
            )
            for i in range(n_links):
                self.geom_model.addCollisionPair(pin.CollisionPair(i, box_id))
            self.box_pairs = [(i, self.link_of[i]) for i in range(n_links)]
        self.geom_data = pin.GeometryData(self.geom_model)
        self.n_table = len(self.table_pairs)
        arms = _cached_bounds(robot)
        self.pair_arms = arms[:, [i for i, _ in self.table_pairs + self.box_pairs]]

    def distances(self, q: np.ndarray) -> np.ndarray:
        """Signed distances of every pair [m], table pairs first, then box pairs."""
        import pinocchio as pin

        pin.computeDistances(
            self.robot.model,
            self.robot.data,
            self.geom_model,
            self.geom_data,
            self.robot.to_pin(q),
        )
        return np.array([r.min_distance for r in self.geom_data.distanceResults])


def clearance_at(robot: RobotModel, q: np.ndarray, box: ObjectBox) -> tuple[float, str]:
    """The arm's (and the finger envelope's) closest approach to ``box`` at ``q`` [m, signed:
    negative inside] and the link that comes closest."""
    scene = _Scene(robot, None, box)
    d = scene.distances(np.asarray(q, dtype=float))
    i = int(np.argmin(d))
    return float(d[i]), scene.box_pairs[i][1]


def _lower_bounds(
    q: np.ndarray, queried: np.ndarray, d_queried: np.ndarray, arms: np.ndarray
) -> np.ndarray:
    """Lower bounds (N, P) of every pair's distance at samples ``q`` (N,6) from the exact
    distances ``d_queried`` (Q, P) at the sorted sample indices ``queried`` (first and last
    included): the better of the two neighbouring queried samples, each minus the link's
    displacement bound from there (:func:`link_displacement_bounds`)."""
    k = np.arange(len(q))
    right = np.clip(np.searchsorted(queried, k), 0, len(queried) - 1)
    left = np.clip(right - (queried[right] != k), 0, len(queried) - 1)
    from_left = d_queried[left] - np.abs(q - q[queried[left]]) @ arms
    from_right = d_queried[right] - np.abs(q - q[queried[right]]) @ arms
    return np.maximum(from_left, from_right)


def check_trajectory(
    robot: RobotModel,
    trajectory: JointTrajectory,
    *,
    table: Table | None = Table(),
    object_box: ObjectBox | None = None,
    config: CollisionConfig = CollisionConfig(),
    time_offset_s: float = 0.0,
    obstacle_name: str = "object box",
) -> ClearanceReport:
    """Check every sample (or every ``config.stride``-th) of a trajectory.

    ``obstacle_name`` names ``object_box`` in a refusal (another box than the object's body:
    a part where the task's motion left it).

    Distance queries run on every ``config.coarse_stride``-th of those samples; a sample in
    between is cleared by a conservative lower bound (see :class:`CollisionConfig`) or else
    queried, so the verdict equals that of querying every sample.

    Raises :class:`CollisionRefusal` (exit 4) naming the link, the obstacle and the time
    (``time_offset_s`` + sample time, so a segment can report plan time) of the first
    sample that comes closer than the clearance. Returns the smallest clearances.
    """
    scene = _Scene(robot, table, object_box)
    names = trajectory.phase_names
    contact_index = names.index("contact") if "contact" in names else -1
    phases = trajectory.phase if trajectory.phase is not None else np.zeros(len(trajectory), int)
    indices = np.arange(0, len(trajectory), max(1, config.stride))
    if indices[-1] != len(trajectory) - 1:
        indices = np.append(indices, len(trajectory) - 1)
    q = np.asarray(trajectory.q, dtype=float)[indices]
    in_contact = np.asarray(phases)[indices] == contact_index
    nt = scene.n_table
    table_ok = np.array([name not in config.table_exempt_links for _, name in scene.table_pairs])
    contact_exempt = np.array(
        [name in config.contact_exempt_links for _, name in scene.box_pairs], dtype=bool
    )
    box_exempt = np.array(
        [name in config.box_exempt_links for _, name in scene.box_pairs], dtype=bool
    )

    def masked(d: np.ndarray, contact: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(table, box) distances (N, pairs) with exempt pairs at inf."""
        dt_ = np.where(table_ok, d[:, :nt], np.inf)
        db = d[:, nt:].copy()
        if db.shape[1]:
            db[np.ix_(contact, contact_exempt)] = np.inf
            db[:, box_exempt] = np.inf
        return dt_, db

    n = len(indices)
    coarse = np.arange(0, n, max(1, config.coarse_stride))
    if coarse[-1] != n - 1:
        coarse = np.append(coarse, n - 1)
    exact: dict[int, np.ndarray] = {int(i): scene.distances(q[i]) for i in coarse}
    if len(coarse) < n:
        d_coarse = np.array([exact[int(i)] for i in coarse])
        lt, lb = masked(_lower_bounds(q, coarse, d_coarse, scene.pair_arms), in_contact)
        unproven = (lt.min(axis=1, initial=np.inf) < config.table_clearance_m) | (
            lb.min(axis=1, initial=np.inf) < config.object_clearance_m
        )
        # refine around the smallest queried distance of each obstacle, so the reported
        # minimum is that of the neighbourhood where it occurs, not just of the coarse grid
        ct, cb = masked(d_coarse, in_contact[coarse])
        for group in (ct, cb):
            if group.shape[1] and np.isfinite(group.min()):
                c = int(np.argmin(group.min(axis=1)))
                lo = int(coarse[max(c - 1, 0)])
                hi = int(coarse[min(c + 1, len(coarse) - 1)])
                unproven[lo : hi + 1] = True
        for i in np.flatnonzero(unproven):
            if int(i) not in exact:
                exact[int(i)] = scene.distances(q[i])
    best_table = (np.inf, "")
    best_box = (np.inf, "")
    for i in sorted(exact):
        dt_, db = masked(exact[i][None], in_contact[i : i + 1])
        dt_, db = dt_[0], db[0]
        k = int(indices[i])
        time_s = time_offset_s + float(trajectory.t[k])
        phase = names[phases[k]] if names else "approach"
        if nt:
            j = int(np.argmin(dt_))
            if dt_[j] < best_table[0]:
                best_table = (float(dt_[j]), scene.table_pairs[j][1])
            if dt_[j] < config.table_clearance_m:
                raise _refusal(
                    scene.table_pairs[j][1],
                    "table",
                    dt_[j],
                    config.table_clearance_m,
                    time_s,
                    phase,
                )
        if scene.box_pairs:
            j = int(np.argmin(db))
            if db[j] < best_box[0]:
                best_box = (float(db[j]), scene.box_pairs[j][1])
            if db[j] < config.object_clearance_m:
                raise _refusal(
                    scene.box_pairs[j][1],
                    obstacle_name,
                    db[j],
                    config.object_clearance_m,
                    time_s,
                    phase,
                )
    return ClearanceReport(
        best_table[0], best_table[1], best_box[0], best_box[1], n, distance_queries=len(exact)
    )


def _refusal(
    link: str, obstacle: str, distance_m: float, clearance_m: float, time_s: float, phase: str
) -> CollisionRefusal:
    where = (
        f"{-distance_m * 1000:.0f} mm into"
        if distance_m < 0
        else f"{distance_m * 1000:.0f} mm from"
    )
    return CollisionRefusal(
        f"{link} would come {where} the {obstacle} (clearance {clearance_m * 1000:.0f} mm "
        f"required) at t = {time_s:.2f} s ({phase} phase)",
        link=link,
        time_s=time_s,
        obstacle=obstacle,
    )
