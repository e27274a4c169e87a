"""The fitter protocol: a part and the points around it in, the part and a note out.

A fitter reads a part's box again from observed points after the network: the face a knob
stands on, a lid's outline, a drawer's front. Every fitter has one signature so that the
camera-frame stage (:mod:`yoeo_robot.perception.postprocess`) and the base-frame stage
(:mod:`yoeo_robot.partfit.base`) run whichever fitters :mod:`.registry` names for a class.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal, Protocol

import numpy as np

from yoeo_robot.parts import PartEstimate

__all__ = ["Fit", "FitContext", "Fitter", "Refinement", "unchanged"]

Frame = Literal["camera", "base"]


@dataclass(frozen=True)
class FitContext:
    """The points a fitter may read, all in ``frame`` (metres).

    Camera stage: ``points`` is the whole cloud that ``part.point_index`` indexes, with the
    network's ``labels`` and ``npcs`` per point. Base stage: ``own`` are the part's own
    points, ``points`` the whole object's, ``up`` the world's up and ``front`` the
    horizontal direction the object faces (toward the arm and the camera). ``seed`` seeds
    the fitter's random sampling (one generator per part, so that results do not depend on
    which other parts were fitted).
    """

    frame: Frame
    points: np.ndarray
    own: np.ndarray | None = None
    labels: np.ndarray | None = None
    npcs: np.ndarray | None = None
    up: np.ndarray | None = None
    front: np.ndarray | None = None
    seed: tuple[int, ...] = (0,)

    def rng(self, *stream: int) -> np.random.Generator:
        """A generator seeded by ``seed`` and ``stream`` (one stream per use)."""
        return np.random.default_rng([*self.seed, *stream])


@dataclass(frozen=True)
class Refinement:
    """What a fitter did: the turn [deg] and the shift (3,) [m, part axes] applied, or why
    nothing was; ``found_by`` what found the part: ``"network"``, or a step after it that
    added it (``"arch fit"``: fitted whole to its points, :mod:`yoeo_robot.partfit.arch`;
    ``"drawer front"``: standing off a drawer's front, :func:`~.drawer.panel_handle`;
    ``"front fit"``: a drawer's front fitted to the points labelled drawer,
    :func:`~.drawer.fit_front`; ``"lid free edge"``, ``"lid top"``: standing off a lid,
    :func:`~.lid.lid_handles`)."""

    shift_m: np.ndarray
    applied: bool
    reason: str = ""
    turn_deg: float = 0.0
    found_by: str = "network"

    @property
    def fitted(self) -> bool:
        """The part was fitted whole to its points rather than snapped."""
        return self.found_by == "arch fit"

    @property
    def last_resort(self) -> bool:
        """The part stands in for the network's when those fail: planned on after them."""
        return self.found_by == "front fit"

    def to_dict(self) -> dict:
        return {
            "shift_m": np.round(self.shift_m, 5).tolist(),
            "turn_deg": round(self.turn_deg, 3),
            "applied": self.applied,
            "fitted": self.fitted,
            "found_by": self.found_by,
            "reason": self.reason,
        }


def unchanged(reason: str) -> Refinement:
    """The note of a fitter that left the part as it was."""
    return Refinement(np.zeros(3), False, reason)


def change_note(before: PartEstimate, after: PartEstimate) -> Refinement:
    """The note of a camera-stage fitter, read from the part before and after it."""
    if after is before:
        return unchanged("left as it was")
    R0 = np.asarray(before.R, dtype=float)
    R1 = np.asarray(after.R, dtype=float)
    cos = (np.trace(R0.T @ R1) - 1.0) / 2.0
    turn = float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))
    shift = R0.T @ (np.asarray(after.t, dtype=float) - np.asarray(before.t, dtype=float))
    return Refinement(shift, True, turn_deg=turn)


@dataclass(frozen=True)
class Fit:
    """A fitter's result: the parts it made of the one given (one, or several when it
    split it) and its note."""

    parts: tuple[PartEstimate, ...]
    note: Refinement = field(default_factory=lambda: unchanged(""))


class Fitter(Protocol):
    """Reads a part's box again from the points of ``context``."""

    name: str

    def __call__(self, part: PartEstimate, context: FitContext) -> Fit: ...
