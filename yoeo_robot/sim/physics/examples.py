"""Hand-built objects for scripting the physics world (as :mod:`yoeo_robot.planning.examples`
gives the planner example scenes): a cabinet with one drawer and a mushroom knob, a box with
a hinged lid and a small knob. Object frame: front toward -y, standing on z = 0.

Built from boxes and cylinders with the project's ObjectBuilder; the physics tests and the
driver backend's tests grasp, pull and lift them.
"""

from __future__ import annotations

import numpy as np

from yoeo_robot.synth.articulated import ObjectBuilder
from yoeo_robot.synth.furniture import DRAWER_R, LID_BACK_R
from yoeo_robot.synth.shapes import box_lohi, cylinder, rotation_from_xz

__all__ = ["KNOB_RIM_M", "cabinet_with_drawer", "knob", "lidded_box"]

KNOB_RIM_M = 0.016
"""The radius of the cabinet knob's cap [m]."""

_X = np.array([1.0, 0.0, 0.0])
_Y = np.array([0.0, 1.0, 0.0])


def knob(front_y: float, cx: float, cz: float, rim: float = KNOB_RIM_M, stem: float = 0.022):
    """A mushroom knob standing out of a front at y = ``front_y`` toward -y (object frame)."""
    cap = 0.01
    return [
        cylinder(0.007, stem, (cx, front_y - stem / 2, cz), axis=(0, -1, 0), sections=16),
        cylinder(rim, cap, (cx, front_y - stem - cap / 2, cz), axis=(0, -1, 0), sections=32),
    ]


def cabinet_with_drawer():
    """A 0.5 x 0.4 x 0.3 m carcass, one drawer (front and open tray, 0.3 m travel) and a
    mushroom knob on its front."""
    W, D, H, t = 0.5, 0.4, 0.3, 0.015
    b = ObjectBuilder("cabinet")
    b.add_body(
        box_lohi((-W / 2, -D / 2, 0), (-W / 2 + t, D / 2, H)),
        box_lohi((W / 2 - t, -D / 2, 0), (W / 2, D / 2, H)),
        box_lohi((-W / 2 + t, -D / 2, H - t), (W / 2 - t, D / 2, H)),
        box_lohi((-W / 2 + t, -D / 2, 0), (W / 2 - t, D / 2, t)),
        box_lohi((-W / 2 + t, D / 2 - t, t), (W / 2 - t, D / 2, H - t)),
    )
    fy0, fy1 = -D / 2 - 0.018, -D / 2
    x0, x1, z0, z1 = -W / 2 + t + 0.005, W / 2 - t - 0.005, t + 0.005, H - t - 0.01
    w, y1 = 0.012, fy1 + 0.33
    drawer = b.add_part(
        5,
        "drawer",
        [
            box_lohi((-W / 2 + 0.003, fy0, 0.003), (W / 2 - 0.003, fy1, H - 0.003)),
            box_lohi((x0, fy1, z0), (x1, y1, z0 + w)),
            box_lohi((x0, fy1, z0 + w), (x0 + w, y1, z1)),
            box_lohi((x1 - w, fy1, z0 + w), (x1, y1, z1)),
            box_lohi((x0 + w, y1 - w, z0 + w), (x1 - w, y1, z1)),
        ],
        DRAWER_R,
        limits=(0.0, 0.3),
    )
    b.add_part(2, "drawer_knob", knob(fy0, 0.0, 0.2), rotation_from_xz(_X, -_Y), parent=drawer)
    return b.build()


def lidded_box():
    """A 0.4 x 0.3 x 0.2 m open box with a 2 cm lid hinged at the back and a small knob."""
    W, D, H, t, lid_t = 0.4, 0.3, 0.2, 0.012, 0.02
    b = ObjectBuilder("box")
    b.add_body(
        box_lohi((-W / 2, -D / 2, 0), (W / 2, D / 2, t)),
        box_lohi((-W / 2, -D / 2, t), (-W / 2 + t, D / 2, H)),
        box_lohi((W / 2 - t, -D / 2, t), (W / 2, D / 2, H)),
        box_lohi((-W / 2 + t, -D / 2, t), (W / 2 - t, -D / 2 + t, H)),
        box_lohi((-W / 2 + t, D / 2 - t, t), (W / 2 - t, D / 2, H)),
    )
    lid = b.add_part(
        7,
        "lid",
        [box_lohi((-W / 2, -D / 2, H), (W / 2, D / 2, H + lid_t))],
        LID_BACK_R,
        limits=(0.0, 1.6),
    )
    b.add_part(
        2,
        "lid_knob",
        knob(-D / 2, 0.0, H + lid_t / 2, rim=0.012),
        rotation_from_xz(_X, -_Y),
        parent=lid,
    )
    return b.build()
