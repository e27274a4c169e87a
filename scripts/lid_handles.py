"""How often the lid-handle search finds a lid's handle, on labelled dataset splits.

    .venv/bin/python scripts/lid_handles.py data/synth_v1/val data/evalsets_v1/val

For every hinged lid of a view (at least 30 of its points seen), its true box is snapped as
the run's base stage snaps a lid (:class:`yoeo_robot.partfit.lid.LidSnap`, the world's up and
the object's front from the lid's true frame and opening) onto the observed object points,
and :func:`yoeo_robot.partfit.lid.lid_handles` searches it. A find within 3 cm of a true
fixed handle standing on the lid's free edge or top (10 or more of its points seen) is a
true find, any other a false one. This isolates the geometric step from the network: it is
a check of the step on both families' validation splits, never of a test split.
Prints one JSON object per split.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from yoeo_robot.geometry import rotation_about
from yoeo_robot.partfit.lid import LidSnap, lid_handles
from yoeo_robot.partfit.protocol import FitContext
from yoeo_robot.parts import CLASS_IDS, PartEstimate

MATCH_M = 0.03
"""A find this close to a true handle's box centre is that handle [m]."""


def _lid_handles_true(view: dict, k: int, R: np.ndarray, t: np.ndarray, e: np.ndarray) -> list:
    """Box centres and classes of the fixed handles seen on lid ``k``'s free edge or top."""
    out = []
    fixed = [CLASS_IDS["line_fixed_handle"], CLASS_IDS["round_fixed_handle"]]
    for j in np.flatnonzero(np.isin(view["part_class"], fixed)):
        local = R.T @ (view["part_t"][j] - t)
        near = np.all(np.abs(local) <= e / 2.0 + 0.06)
        on_face = local[1] > e[1] / 2.0 - 0.01 or local[2] > e[2] / 2.0 - 0.005
        if near and on_face and np.count_nonzero(view["instance"] == j) >= 10:
            out.append((view["part_t"][j], int(view["part_class"][j])))
    return out


def measure(split: Path) -> dict:
    snapper = LidSnap()
    counts = dict(lids=0, snapped=0, lids_with_handle=0, true_finds=0, class_right=0, false_finds=0)
    for path in sorted(split.glob("*.npz")):
        with np.load(path) as z:
            view = {key: z[key] for key in z.files if key != "meta"}
        points = view["points"].astype(float)
        context = points[view["object_mask"]]
        for k in np.flatnonzero(view["part_class"] == CLASS_IDS["hinge_lid"]):
            own = points[view["instance"] == k]
            if len(own) < 30:
                continue
            R = view["part_R"][k].astype(float)
            t = view["part_t"][k].astype(float)
            e = view["part_size"][k].astype(float)
            truth = _lid_handles_true(view, k, R, t, e)
            counts["lids"] += 1
            counts["lids_with_handle"] += bool(truth)
            # the lid's frame shut: its opening undone about its hinge (+x)
            closed = R @ rotation_about(np.array([1.0, 0.0, 0.0]), -float(view["joint_state"][k]))
            up, front = closed[:, 2], closed[:, 1]
            lid = PartEstimate(CLASS_IDS["hinge_lid"], 1.0, R, t, float(np.linalg.norm(e)), e)
            fit = snapper(lid, FitContext("base", context, own=own, up=up, front=front))
            if not fit.note.applied:
                continue
            counts["snapped"] += 1
            for _, handle in lid_handles(fit.parts[0], context, up):
                centre = np.asarray(handle.t)
                d, cls = min(
                    ((float(np.linalg.norm(centre - c)), j) for c, j in truth),
                    default=(np.inf, -1),
                )
                counts["true_finds" if d < MATCH_M else "false_finds"] += 1
                counts["class_right"] += bool(d < MATCH_M and cls == int(handle.class_id))
    return {"split": str(split), **counts}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("splits", nargs="+", type=Path, help="dataset split folders (.npz views)")
    for split in parser.parse_args().splits:
        print(json.dumps(measure(split)))


if __name__ == "__main__":
    main()
