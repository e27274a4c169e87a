"""Containers: buckets and baskets (arc handles), jars and pots (lift-off lids), bins.

Object frame as in :mod:`yoeo_robot.synth.articulated` (z up, floor z = 0, front -y).

Canonical frames used here (columns in the object frame):
- bucket handle: x = +x (through both pivots), y = +y, z = +z (toward the apex when the
  handle stands upright, its rest state); the pivot line is the box's bottom edge line.
- basket handle: x = +y (its pivots sit on the long walls), y = -x, z = +z.
- jar and pot lid: x = +x, y = +y, z = +z (lift direction).
- bin lid: hinged at the back like every lid (x = -x, y = -y, z = +z).
"""

from __future__ import annotations

import numpy as np

from yoeo_robot.synth.articulated import ObjectBuilder
from yoeo_robot.synth.fixtures import (
    add_fixture,
    color,
    line_handle_meshes,
    mount_T,
    round_handle_meshes,
)
from yoeo_robot.synth.furniture import LID_BACK_R, X, Y, Z, add_lidded_box, handle_class
from yoeo_robot.synth.shapes import (
    arc_tube,
    box_lohi,
    cylinder,
    disc_cross_section,
    rect_cross_section,
    revolve,
)

__all__ = ["build_basket", "build_bin", "build_bucket", "build_jar", "build_pot"]

_HALF_PI = np.pi / 2.0


def _shell_profile(r_bottom: float, r_top: float, height: float, wall: float) -> list:
    """(r, z) profile of an open cup with a flat bottom, revolved about z."""
    return [
        (0.0, 0.0),
        (r_bottom, 0.0),
        (r_top, height),
        (r_top - wall, height),
        (r_bottom - wall, wall),
        (0.0, wall),
    ]


def _handle_cross_section(rng: np.random.Generator) -> tuple[np.ndarray, float]:
    """A wire or a flat strap cross-section; returns (offsets (S,2), max half-size [m])."""
    if rng.random() < 0.6:
        r = rng.uniform(0.002, 0.004)
        return disc_cross_section(r, 10), r
    thick = rng.uniform(0.003, 0.006)
    width = rng.uniform(0.012, 0.025)
    return rect_cross_section(thick, width), float(np.hypot(thick, width) / 2)


def build_bucket(
    rng: np.random.Generator, require: int | None = None, *, wide: bool = False
) -> ObjectBuilder:
    """A round bucket with an arc handle on two side pivots (class 9)."""
    b = ObjectBuilder("bucket", wide=wide)
    h = rng.uniform(0.16, 0.4)
    r_top = h * rng.uniform(0.38, 0.6)
    r_bot = r_top * rng.uniform(0.7, 0.95)
    wall = rng.uniform(0.002, 0.005)
    lip = rng.uniform(0.003, 0.008)
    lip_h = rng.uniform(0.006, 0.015)
    profile = [
        (0.0, 0.0),
        (r_bot, 0.0),
        (r_top, h - lip_h),
        (r_top + lip, h - lip_h),
        (r_top + lip, h),
        (r_top - wall, h),
        (r_bot - wall, wall),
        (0.0, wall),
    ]
    b.body_color = color(rng, "plastic" if rng.random() < 0.6 else "metal")
    b.add_body(revolve(profile, sections=48))
    z_pivot = h - lip_h - rng.uniform(0.008, 0.04)
    r_at_pivot = r_bot + (r_top - r_bot) * z_pivot / (h - lip_h)
    r_max = r_top + lip
    a = r_max + rng.uniform(0.006, 0.02)
    for sx in (-1.0, 1.0):
        lo_x, hi_x = sorted((sx * (r_at_pivot - 0.003), sx * (a + 0.005)))
        b.add_body(box_lohi((lo_x, -0.01, z_pivot - 0.015), (hi_x, 0.01, z_pivot + 0.012)))
    section, half = _handle_cross_section(rng)
    grip = rng.random() < 0.5
    r_grip = rng.uniform(0.008, 0.014) if grip else 0.0
    # Folded flat, the handle is a half ellipse at pivot height: it must clear the rim.
    c = max(a * rng.uniform(1.0, 1.15), r_max + r_grip + half + 0.006)
    meshes = [arc_tube(a, c, section)]
    if grip:
        meshes.append(
            cylinder(r_grip, rng.uniform(0.07, 0.12), (0.0, 0.0, c), axis=(1.0, 0.0, 0.0))
        )
    add_fixture(
        b,
        9,
        "handle",
        meshes,
        mount_T((0.0, 0.0, z_pivot), X, Z),
        parent=-1,
        color_rgb=color(rng, "metal" if len(section) > 4 else "plastic"),
        limits=(-_HALF_PI, _HALF_PI),
    )
    b.params.update({"height_m": h, "top_radius_m": r_top, "pivot_height_m": z_pivot})
    return b


def build_basket(
    rng: np.random.Generator, require: int | None = None, *, wide: bool = False
) -> ObjectBuilder:
    """A rectangular basket with an arc handle across it (class 9)."""
    b = ObjectBuilder("basket", wide=wide)
    length = rng.uniform(0.2, 0.5)
    width = length * rng.uniform(0.5, 0.8)
    h = rng.uniform(0.08, 0.3)
    t = rng.uniform(0.004, 0.01)
    b.body_color = color(rng, "wood" if rng.random() < 0.6 else "plastic")
    L2, W2 = length / 2, width / 2
    b.add_body(
        box_lohi((-L2, -W2, 0.0), (L2, W2, t)),
        box_lohi((-L2, -W2, t), (-L2 + t, W2, h)),
        box_lohi((L2 - t, -W2, t), (L2, W2, h)),
        box_lohi((-L2 + t, -W2, t), (L2 - t, -W2 + t, h)),
        box_lohi((-L2 + t, W2 - t, t), (L2 - t, W2, h)),
    )
    section, half = _handle_cross_section(rng)
    a = W2 + rng.uniform(0.006, 0.015)
    # Pivots stand above the rim, so the folded handle lies flat over the opening.
    z_pivot = h + half + rng.uniform(0.004, 0.015)
    for sy in (-1.0, 1.0):
        lo_y, hi_y = sorted((sy * (W2 - 0.002), sy * (a + 0.005)))
        b.add_body(box_lohi((-0.012, lo_y, h - 0.03), (0.012, hi_y, z_pivot + 0.008)))
    c = a * rng.uniform(0.6, 1.3)
    add_fixture(
        b,
        9,
        "handle",
        [arc_tube(a, c, section)],
        mount_T((0.0, 0.0, z_pivot), Y, Z),
        parent=-1,
        color_rgb=color(rng, "wood" if len(section) == 4 else "metal"),
        limits=(-_HALF_PI, _HALF_PI),
    )
    b.params.update({"length_m": length, "width_m": width, "height_m": h})
    return b


def build_jar(
    rng: np.random.Generator, require: int | None = None, *, wide: bool = False
) -> ObjectBuilder:
    """A jar with a screw-cap-like lid that lifts off along +z (class 6)."""
    b = ObjectBuilder("jar", wide=wide)
    r = rng.uniform(0.04, 0.11)
    h = rng.uniform(0.09, 0.25)
    wall = rng.uniform(0.002, 0.005)
    r_neck = r * rng.uniform(0.55, 0.95)
    neck_len = rng.uniform(0.015, 0.03)
    z_shoulder = (h - neck_len) * rng.uniform(0.75, 0.92)
    z_neck = h - neck_len
    profile = [
        (0.0, 0.0),
        (r, 0.0),
        (r, z_shoulder),
        (r_neck, z_neck),
        (r_neck, h),
        (r_neck - wall, h),
        (r_neck - wall, z_neck),
        (r - wall, z_shoulder),
        (r - wall, wall),
        (0.0, wall),
    ]
    b.body_color = color(rng, "glass" if rng.random() < 0.5 else "ceramic")
    b.add_body(revolve(profile, sections=48))
    clearance = rng.uniform(0.001, 0.003)
    skirt_t = rng.uniform(0.0015, 0.004)
    skirt_h = min(rng.uniform(0.006, 0.02), 0.8 * neck_len)
    lid_t = rng.uniform(0.003, 0.01)
    r_in = r_neck + clearance
    lid_profile = [
        (0.0, h),
        (r_in, h),
        (r_in, h - skirt_h),
        (r_in + skirt_t, h - skirt_h),
        (r_in + skirt_t, h + lid_t),
        (0.0, h + lid_t),
    ]
    b.add_part(
        6,
        "lid",
        [revolve(lid_profile, sections=48)],
        np.eye(3),
        limits=(0.0, rng.uniform(0.05, 0.2)),
        color=color(rng, "metal" if rng.random() < 0.5 else "plastic"),
    )
    b.params.update({"radius_m": r, "height_m": h + lid_t})
    return b


def build_pot(
    rng: np.random.Generator, require: int | None = None, *, wide: bool = False
) -> ObjectBuilder:
    """A cooking pot: side loop handles and a lid with a knob or bar (classes 1, 2, 6)."""
    b = ObjectBuilder("pot", wide=wide)
    r = rng.uniform(0.07, 0.16)
    h = rng.uniform(0.06, 0.18)
    wall = rng.uniform(0.002, 0.004)
    metal = color(rng, "metal")
    b.body_color = metal if rng.random() < 0.6 else color(rng, "dark")
    b.add_body(revolve(_shell_profile(r, r, h, wall), sections=48))
    handle_color = color(rng, "dark" if rng.random() < 0.6 else "metal")
    lid_handle_cls = handle_class(rng, require, p_line=0.3)
    loops = require == 1 or rng.random() < 0.8
    if loops:
        length = rng.uniform(0.05, 0.09)
        style = ("bar", "box_bar", "bow")[int(rng.integers(3))]
        z = h * rng.uniform(0.65, 0.85)
        for side, sx in (("left", -1.0), ("right", 1.0)):
            meshes, _ = line_handle_meshes(rng, length, style, wide=wide)
            add_fixture(
                b,
                1,
                f"{side}_handle",
                meshes,
                mount_T((sx * r, 0.0, z), (0.0, sx, 0.0), (sx, 0.0, 0.0)),
                parent=-1,
                color_rgb=handle_color,
            )
    over = rng.uniform(0.0, 0.006)
    lid_t = rng.uniform(0.002, 0.005)
    dome = rng.uniform(0.005, 0.03)
    r_lid = r + over
    lid_profile = [
        (0.0, h),
        (r_lid, h),
        (r_lid, h + lid_t),
        (r_lid * 0.8, h + lid_t + 0.5 * dome),
        (0.0, h + lid_t + dome),
    ]
    lid = b.add_part(
        6,
        "lid",
        [revolve(lid_profile, sections=48)],
        np.eye(3),
        limits=(0.0, rng.uniform(0.05, 0.2)),
        color=color(rng, "glass") if rng.random() < 0.4 else metal,
    )
    top = np.array([0.0, 0.0, h + lid_t + dome])
    if lid_handle_cls == 2:
        meshes, _ = round_handle_meshes(rng, rng.uniform(0.012, 0.025), wide=wide)
    else:
        meshes, _ = line_handle_meshes(rng, rng.uniform(0.06, 0.1), wide=wide)
    add_fixture(
        b,
        lid_handle_cls,
        "lid_handle",
        meshes,
        mount_T(top, X, Z),
        parent=lid,
        color_rgb=handle_color,
    )
    b.params.update({"radius_m": r, "height_m": float(top[2])})
    return b


def build_bin(
    rng: np.random.Generator, require: int | None = None, *, wide: bool = False
) -> ObjectBuilder:
    """A waste bin, round or square, with a lid hinged at the back (classes 1, 2, 7)."""
    b = ObjectBuilder("bin", wide=wide)
    h = rng.uniform(0.25, 0.7)
    if require == 2 or rng.random() < 0.4:
        W = rng.uniform(0.2, 0.45)
        add_lidded_box(
            b,
            rng,
            W,
            W * rng.uniform(0.7, 1.0),
            h,
            wall_m=rng.uniform(0.003, 0.008),
            lid_m=rng.uniform(0.006, 0.015),
            require=require if require in (1, 2) else None,
            handle_p=0.4,
            side_handles_p=0.0,
            body_kind="plastic" if rng.random() < 0.6 else "metal",
        )
        b.category = "bin"
        b.params["shape"] = "square"
        return b
    r_top = rng.uniform(0.1, 0.2)
    r_bot = r_top * rng.uniform(0.8, 1.0)
    wall = rng.uniform(0.002, 0.005)
    b.body_color = color(rng, "plastic" if rng.random() < 0.6 else "metal")
    b.add_body(revolve(_shell_profile(r_bot, r_top, h, wall), sections=48))
    r_lid = r_top + rng.uniform(0.003, 0.012)
    lid_t = rng.uniform(0.006, 0.015)
    tab_w = rng.uniform(0.02, 0.04)
    tab = rng.uniform(0.01, 0.02)
    y_hinge = r_lid + tab
    lid_meshes = [
        cylinder(r_lid, lid_t, (0.0, 0.0, h + lid_t / 2)),
        box_lohi((-tab_w, r_lid - 0.01, h), (tab_w, y_hinge, h + lid_t)),
    ]
    b.add_body(box_lohi((-tab_w - 0.01, r_top - 0.006, h - 0.04), (tab_w + 0.01, y_hinge, h)))
    lid_color = b.body_color if rng.random() < 0.6 else color(rng, "plastic")
    lid = b.add_part(
        7, "lid", lid_meshes, LID_BACK_R, limits=(0.0, rng.uniform(1.2, 1.8)), color=lid_color
    )
    if require == 1 or rng.random() < 0.4:
        meshes, _ = line_handle_meshes(rng, rng.uniform(0.06, 0.12), wide=wide)
        add_fixture(
            b,
            1,
            "lid_handle",
            meshes,
            mount_T((0.0, -r_lid * rng.uniform(0.5, 0.75), h + lid_t), X, Z),
            parent=lid,
            color_rgb=color(rng, "dark"),
        )
    b.params.update({"height_m": h + lid_t, "top_radius_m": r_top, "shape": "round"})
    return b
