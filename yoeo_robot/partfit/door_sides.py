"""Door sides: which face of a door is its outer one and which long edge is its hinge.

A door's own points are a flat slab: they show its plane and its outline, and next to
nothing of which face is the outer one or which edge carries the hinge. The network's
answer to that comes from the category it learnt (training doors are almost all hinged on
the left or at the bottom). What does show it lies around the door, in the camera frame:

- the **body**: the object's other points. The door closes the front of a body that lies
  behind it, so the body points seen across the door's own outline lie behind its outer
  face (z < 0), be it closed (the carcass around an inset door) or open (the compartment it
  uncovers, seen past its edge);
- a **handle** (a detected fixed handle whose centre stands on the door's outer face,
  within its outline) sits near the free edge, away from the hinge (y > 0);
- an **open** door's hinge edge stays at the body while its free edge swings away from it:
  the body points in front of its outer face near each edge (the front beside the hinge;
  a closed door's frame strips lie in its plane and its carcass behind it, and say
  nothing) crowd the hinge edge.

Body points exclude the door's own cluster and every point the network labelled as a
mounted part (handles, knobs, buttons), which stands off whatever face it is on.

:func:`orient_sides` turns a door's frame by 180 deg about its y (the face reversed, the
hinge edge kept) or its z (the hinge moved to the other edge, the face kept) when that
evidence is strong, and leaves the network's answer otherwise. A 180-deg turn about an
axis of the box maps the box onto itself: centre and extents stay, only the axes (and the
joint read from them) change, and the frame stays right-handed.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from yoeo_robot.partfit.geometry import to_local
from yoeo_robot.parts import CLASS_IDS, PartEstimate

__all__ = [
    "DoorSides",
    "SideConfig",
    "SideEvidence",
    "flip_edge",
    "flip_face",
    "orient_sides",
    "side_evidence",
]

_HANDLES = frozenset({CLASS_IDS["line_fixed_handle"], CLASS_IDS["round_fixed_handle"]})
_MOUNTED = frozenset(
    {
        CLASS_IDS["line_fixed_handle"],
        CLASS_IDS["round_fixed_handle"],
        CLASS_IDS["slider_button"],
        CLASS_IDS["hinge_knob"],
        CLASS_IDS["hinge_handle"],
    }
)
"""Classes whose points stand off the face they are mounted on: never body evidence (a
handle on the door itself stands in front of its outer face)."""


@dataclass(frozen=True)
class SideConfig:
    """:func:`orient_sides`: how strong the evidence must be to turn a door's frame.

    The counts and ratios were chosen on the validation splits of both scene families
    (``synth_v1/val``, ``evalsets_v1/val``); docs/model-card.md has the figures.
    """

    face_gap_m: float = 0.01
    """Points within this of the door's slab (its faces at z = +-ez/2) are its own or its
    frame's, neither in front of nor behind it: about twice the depth noise at 1 m [m]."""
    face_depth_m: float = 0.30
    """Body points up to this far in front of or behind the door count: a cabinet's depth;
    farther ones belong to other furniture [m]."""
    face_band: float = 0.5
    """Only body points across this central share of the outline (along x and y) count for
    the face: a box grown past its hinge edge takes in the front beside it."""
    face_ratio: float = 6.0
    """The face is reversed only when this many times more body points lie in front of it
    than behind it: past a rightly turned open door, a neighbour's parts reached 5.7 times."""
    face_min_points: int = 150
    """Fewer body points in front of the door than this tell nothing: a neighbour's open
    door or drawer seen through the outline gave up to 106 on rightly turned doors."""
    handle_margin_m: float = 0.02
    """A handle's centre may lie this far outside the door's outline (a bar on its rim) [m]."""
    handle_reach_m: float = 0.10
    """A handle's centre stands at most this far in front of the door's outer face [m]."""
    handle_offset: float = 0.15
    """Handles nearer the door's middle than this share of its width (along y) tell no
    edge (a knob in the middle of a safe's door)."""
    edge_radius_m: float = 0.04
    """Body points within this of an edge line are next to it: a carcass wall's thickness
    and then some [m]."""
    edge_ratio: float = 4.0
    """The hinge moves only when the predicted free edge has this many times the body
    points of the predicted hinge edge (an open door's free edge has next to none)."""
    edge_min_points: int = 50
    """Fewer body points at the crowded edge than this tell nothing: a closed door's frame
    gave up to 45 in front of one edge on the validation splits' true frames."""
    body_edges: bool = True
    """Read the hinge edge from the body when no handle tells it (an open door)."""
    edge_front_only: bool = True
    """Count only the body points in front of the outer face near an edge: a closed door's
    body lies behind it along both edges, while the front beside an open door's hinge
    stands in front of it."""
    skip_own_class: bool = True
    """Leave the points labelled with the door's own class out of the face's body: another
    open door hinged at the same divider stands in front of this one's outer face."""

    def __post_init__(self) -> None:
        for name in ("face_band", "handle_offset"):
            value = getattr(self, name)
            if not 0.0 < value <= 1.0:
                raise ValueError(f"{name} must be in (0, 1], got {value}")
        for name in ("face_ratio", "edge_ratio"):
            if getattr(self, name) < 1.0:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")


@dataclass(frozen=True)
class SideEvidence:
    """What :func:`side_evidence` counted around a door, in its frame as given.

    ``front`` / ``behind``: body points across its outline in front of its outer face /
    behind its inner one; ``handle_y``: the mean y of the handles on it as a share of its
    width (None: no handle on it); ``hinge_edge`` / ``free_edge``: body points off its plane
    (in front of it, with ``edge_front_only``) near the edge at y = -ey/2 / +ey/2.
    """

    front: int
    behind: int
    handle_y: float | None
    hinge_edge: int
    free_edge: int


def flip_face(part: PartEstimate) -> PartEstimate:
    """``part`` turned 180 deg about its y: z (and x) reversed, the hinge edge kept."""
    R = np.asarray(part.R, dtype=float) @ np.diag([-1.0, 1.0, -1.0])
    return replace(part, R=R, joint_axis=None, joint_origin=None).with_prior_joint()


def flip_edge(part: PartEstimate) -> PartEstimate:
    """``part`` turned 180 deg about its z: y (and x) reversed, the hinge on the other
    edge, the outer face kept."""
    R = np.asarray(part.R, dtype=float) @ np.diag([-1.0, -1.0, 1.0])
    return replace(part, R=R, joint_axis=None, joint_origin=None).with_prior_joint()


def side_evidence(
    part: PartEstimate,
    points: np.ndarray,
    labels: np.ndarray | None,
    others: Sequence[PartEstimate],
    config: SideConfig = SideConfig(),
) -> SideEvidence:
    """The evidence of :class:`SideEvidence` for ``part`` (a door) in ``points`` (N,3, the
    object's points that ``part.point_index`` indexes, metres), with the network's
    ``labels`` (N,) when known (mounted parts' points are left out of the body) and the
    other parts found in the same points (their handles)."""
    points = np.asarray(points, dtype=float)
    R, t = np.asarray(part.R, dtype=float), np.asarray(part.t, dtype=float)
    half = np.asarray(part.extents, dtype=float) / 2.0
    body = np.ones(len(points), dtype=bool)
    if part.point_index is not None:
        body[np.asarray(part.point_index)] = False
    if labels is not None:
        body &= ~np.isin(np.asarray(labels), list(_MOUNTED))
    face_body = body.copy()
    if labels is not None and config.skip_own_class:
        face_body &= np.asarray(labels) != int(part.class_id)
    local = to_local(points, R, t)
    x, y, z = local[:, 0], local[:, 1], local[:, 2]
    band = config.face_band * half[:2]
    across = (np.abs(x) <= band[0]) & (np.abs(y) <= band[1]) & face_body
    off = np.abs(z) - half[2]
    beyond = (off > config.face_gap_m) & (off <= config.face_depth_m)
    front = int(np.count_nonzero(across & beyond & (z > 0)))
    behind = int(np.count_nonzero(across & beyond & (z < 0)))

    handle_ys = []
    for other in others:
        if int(other.class_id) not in _HANDLES or other is part:
            continue
        c = to_local(np.asarray(other.t, dtype=float)[None], R, t)[0]
        on_outline = np.all(np.abs(c[:2]) <= half[:2] + config.handle_margin_m)
        if on_outline and -config.face_gap_m <= c[2] - half[2] <= config.handle_reach_m:
            handle_ys.append(c[1] / (2.0 * half[1]))
    handle_y = float(np.mean(handle_ys)) if handle_ys else None

    along = (np.abs(x) <= half[0]) & body
    off_plane = off > config.face_gap_m
    if config.edge_front_only:
        off_plane &= z > 0
    near = along & off_plane
    r = config.edge_radius_m
    hinge_edge = int(np.count_nonzero(near & (np.hypot(y + half[1], z) < r)))
    free_edge = int(np.count_nonzero(near & (np.hypot(y - half[1], z) < r)))
    return SideEvidence(front, behind, handle_y, hinge_edge, free_edge)


def orient_sides(
    part: PartEstimate,
    points: np.ndarray,
    labels: np.ndarray | None,
    others: Sequence[PartEstimate],
    config: SideConfig = SideConfig(),
) -> tuple[PartEstimate, str]:
    """``part`` (a door) with its outer face and its hinge edge read from around it (see
    the module docstring), and a one-line note of what was done and why.

    First the face: reversed (:func:`flip_face`) when ``face_ratio`` times more body points
    lie in front of it than behind it. Then, in that frame, the edge: a handle on the door
    past ``handle_offset`` of its width on the hinge side moves the hinge
    (:func:`flip_edge`), one on the free side keeps it; with no handle, the hinge moves when
    the predicted free edge has ``edge_ratio`` times the body points of the hinge edge
    (``body_edges``).
    """
    notes = []
    ev = side_evidence(part, points, labels, others, config)
    if ev.front >= config.face_min_points and ev.front >= config.face_ratio * ev.behind:
        part = flip_face(part)
        notes.append(f"face reversed ({ev.front} body points in front, {ev.behind} behind)")
        ev = side_evidence(part, points, labels, others, config)
    if ev.handle_y is not None and abs(ev.handle_y) >= config.handle_offset:
        if ev.handle_y < 0:
            part = flip_edge(part)
            notes.append(f"hinge moved (handle at y = {ev.handle_y:+.2f} of the width)")
    elif (
        config.body_edges
        and ev.free_edge >= config.edge_min_points
        and ev.free_edge >= config.edge_ratio * ev.hinge_edge
    ):
        part = flip_edge(part)
        notes.append(f"hinge moved (body points at the edges {ev.hinge_edge} / {ev.free_edge})")
    return part, "; ".join(notes) or "left as it was"


@dataclass(frozen=True)
class DoorSides:
    """Camera stage: :func:`orient_sides` on every door of a view, after the other fits."""

    config: SideConfig = field(default_factory=SideConfig)
    name: str = "door sides"

    def __call__(
        self,
        parts: Sequence[PartEstimate],
        points: np.ndarray,
        labels: np.ndarray | None,
        classes: Sequence[int],
    ) -> tuple[list[PartEstimate], list[str]]:
        """``parts`` with each one of ``classes`` oriented, and one note per part turned."""
        out, notes = [], []
        for part in parts:
            if int(part.class_id) in classes:
                turned, note = orient_sides(part, points, labels, parts, self.config)
                if turned is not part:
                    notes.append(f"{part.class_name}: {note}")
                part = turned
            out.append(part)
        return out, notes
