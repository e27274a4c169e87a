"""An independent scene family for evaluation only: other objects, other parts, another sensor.

**Never trained on, never used to choose a step or a threshold.** Its test split measures
how the shipped estimator holds on shapes and a sensor it was not tuned on; its val split
exists only so that a later choice can be checked on both families' validation splits
(issue #27, item 5), never so that it can be tuned on this family alone. No training
command should be pointed at it (its index has an empty ``train`` split and
``"evaluation_only": true``).

It is written separately from the training family (:mod:`yoeo_robot.synth`): its own mesh
primitives (:mod:`.meshes`), part styles (:mod:`.styles`: arched and squared bow
handles, recessed cup pulls and edge grooves, square, trumpet and disc knobs, fluted,
pointer, wing and hex dials, keycaps, rockers, domes and bar buttons), objects
(:mod:`.objects`: wall cabinets, sideboards, nightstands, safes, combination microwaves,
coolers, toolboxes, tins, keepsake boxes, power strips; flush and overlay doors hinged on
the left, right, top or bottom, lids of other outlines), its own joint-state, camera and
clutter distributions (:mod:`.assembly`, :mod:`.views`) and a stereo depth sensor
(:mod:`.sensor`). What it shares with the training family is only what the scene format
fixes: the label conventions of the spec (each part's class, its canonical NPCS frame and
joint, checked at build time by :class:`.assembly.Assembly`), the articulated-object data
type, the ray-casting renderer and the scene writer.

Objects made by others join with ``--sources kitchen,robosuite,metaworld``: the articulated
MuJoCo models those optional packages ship, labelled body by body
(:mod:`.mujoco_objects`; only their asset files are read, see ``docs/evalsets.md``).

Make a dataset (split folders and ``index.json``, the layout of ``yoeo-robot synth``)::

    python -m yoeo_robot.evalsets --out DIR --objects N --views V --seed S \\
        [--points 16384] [--workers 1] [--sources procedural] [--json]

then measure: ``yoeo-robot eval --data DIR/test --json``. See ``docs/evalsets.md``.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "CATEGORIES": "objects",
    "CATEGORY_CLASSES": "objects",
    "build_object": "objects",
    "Assembly": "assembly",
    "Hinge": "assembly",
    "Slide": "assembly",
    "sample_states": "assembly",
    "STEREO_INTRINSICS": "sensor",
    "StereoSensor": "sensor",
    "apply_stereo": "sensor",
    "render_eval_view": "views",
    "EvalSetConfig": "dataset",
    "MUJOCO_CATEGORIES": "mujoco_objects",
    "build_mujoco_object": "mujoco_objects",
    "generate_evalset": "dataset",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{_EXPORTS[name]}"), name)
