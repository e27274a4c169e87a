"""Which parts the run tries to plan on, and in which order (:func:`target_candidates`).

The planner takes one target at a time; the run tries the candidates in turn until one can
be planned on, so this order decides which part the arm works when several fit the task.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from yoeo_robot.partfit.mounted import is_upright_pull

if TYPE_CHECKING:
    from yoeo_robot.partfit.protocol import Refinement
    from yoeo_robot.parts import PartEstimate
    from yoeo_robot.planning.task import TaskSpec

__all__ = ["target_candidates"]


def target_candidates(
    task: TaskSpec,
    parts: list[PartEstimate],
    limit: int,
    centre: np.ndarray,
    score_ratio: float = 1.5,
    notes: Sequence[Refinement | None] | None = None,
) -> list[int]:
    """Indices of the parts of the task's class to plan on, in order, by what the refinement says
    of each (``notes``, one :class:`~yoeo_robot.partfit.protocol.Refinement` per part; None: no
    refinement ran): those fitted whole to their points first (a bucket handle's arch), then
    those whose box was snapped onto their own points (a box its points contradict is the less
    trustworthy), then by score (in bands each ``score_ratio`` times below the best candidate's,
    so that near-equal scores do not decide, whatever the class's scale: knobs score 0.05-0.3,
    doors up to 0.9), then nearest the workspace ``centre`` (base frame [m]); the last resorts
    (a drawer's front fitted to the drawer points) after all others. Before all of that, where
    the task grasps a handle: the parts with a handle on their face come before those without (a
    handle seen makes the part surer, and its grasp too: a drawer without one is pinched by its
    front's top edge from above, where a cabinet's top or a plinth's recess often leaves no
    room), and last of all the drawers whose handle is an upright pull
    (:func:`is_upright_pull`): a drawer's pull runs level, a door's stands upright by its free
    edge, and the network often takes a cabinet's door for a drawer (labelling its points
    drawer). At most ``limit``. Raises :class:`InputError` naming what was found when no part
    fits."""
    from yoeo_robot.parts import CLASS_IDS
    from yoeo_robot.planning.policy import choose_target, find_handle

    choose_target(task, parts)  # raises, naming what was found, when nothing fits
    wanted = CLASS_IDS[task.target_class]

    drawer = CLASS_IDS["slider_drawer"]
    candidates = [i for i, p in enumerate(parts) if int(p.class_id) == wanted]
    # the handle the task would grasp on each (None: none seen, or the task grasps none)
    grasps_handle = task.handle is not None
    handles = {i: find_handle(task, parts, i) if grasps_handle else None for i in candidates}
    best = max((float(parts[i].score) for i in candidates), default=1.0)
    best = max(best, 1e-9)

    def key(i: int) -> tuple[float, ...]:
        part = parts[i]
        handle = handles[i]
        no_handle = 1.0 if grasps_handle and handle is None else 0.0
        door_pull = (
            1.0
            if handle is not None
            and int(part.class_id) == drawer
            and is_upright_pull(parts[handle])
            else 0.0
        )
        below = np.log(best / max(float(part.score), 1e-9)) / np.log(score_ratio)
        score_bin = -float(np.floor(below + 1e-9))
        note = None if notes is None else notes[i]
        unsnapped = 0.0 if note is None or note.applied else 1.0
        unfitted = 0.0 if note is not None and note.fitted else 1.0
        resort = 1.0 if note is not None and note.last_resort else 0.0
        distance = float(np.linalg.norm(np.asarray(part.t) - centre))
        return door_pull, no_handle, resort, unfitted, unsnapped, -score_bin, distance

    return sorted(candidates, key=key)[:limit]
