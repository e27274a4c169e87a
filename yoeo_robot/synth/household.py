"""Laptops (hinged screen, power button) and toilets (hinged cover lid, flush buttons).

Object frame as in :mod:`yoeo_robot.synth.articulated` (z up, floor z = 0, front -y).
Both lids are hinged at the back: x = -x, y = -y (toward the free front edge), z = +z.
Buttons on a top surface: x = +x, y = +y, z = +z.
"""

from __future__ import annotations

import numpy as np
import trimesh

from yoeo_robot.synth.articulated import ObjectBuilder
from yoeo_robot.synth.fixtures import add_fixture, button_meshes, color, mount_T
from yoeo_robot.synth.furniture import LID_BACK_R, X, Z
from yoeo_robot.synth.shapes import box_lohi, cylinder, revolve

__all__ = ["build_laptop", "build_toilet"]


def build_laptop(
    rng: np.random.Generator, require: int | None = None, *, wide: bool = False
) -> ObjectBuilder:
    """A laptop: base with keyboard, screen lid hinged at the back (classes 3, 7)."""
    b = ObjectBuilder("laptop", wide=wide)
    W = rng.uniform(0.28, 0.42)
    D = W * rng.uniform(0.65, 0.72)
    tb = rng.uniform(0.012, 0.022)
    tl = rng.uniform(0.005, 0.01)
    gap = rng.uniform(0.0015, 0.003)
    b.body_color = color(rng, "metal" if rng.random() < 0.6 else "dark")
    key_h = 0.0006
    b.add_body(
        box_lohi((-W / 2, -D / 2, 0.0), (W / 2, D / 2, tb)),
        box_lohi((-0.42 * W, -D / 2 + 0.38 * D, tb), (0.42 * W, D / 2 - 0.025, tb + key_h)),
        box_lohi((-0.15 * W, -D / 2 + 0.04 * D, tb), (0.15 * W, -D / 2 + 0.32 * D, tb + key_h)),
    )
    z_lid = tb + gap
    screen = 0.0004
    b.add_part(
        7,
        "screen",
        [
            box_lohi((-W / 2, -D / 2, z_lid), (W / 2, D / 2, z_lid + tl)),
            box_lohi(
                (-0.46 * W, -D / 2 + 0.05 * D, z_lid - screen), (0.46 * W, D / 2 - 0.02, z_lid)
            ),
        ],
        LID_BACK_R,
        limits=(0.0, rng.uniform(1.9, 2.4)),
        color=b.body_color,
        closed_probability=0.12,
    )
    if require == 3 or rng.random() < 0.6:
        protrusion = rng.uniform(0.0004, gap - screen - 0.0003)
        r = rng.uniform(0.003, 0.006)
        button = cylinder(r, protrusion, (0.0, 0.0, protrusion / 2), sections=24)
        add_fixture(
            b,
            3,
            "power_button",
            [button],
            mount_T((0.44 * W - r, D / 2 - 0.012, tb), X, Z),
            parent=-1,
            color_rgb=color(rng, "dark"),
            limits=(0.0, protrusion * 0.8),
            closed_probability=0.9,
        )
    b.params.update({"width_m": W, "depth_m": D, "base_m": tb, "lid_m": tl})
    return b


def _ellipse_slab(a: float, c: float, z0: float, thickness: float, hole: float = 0.0):
    """An elliptic slab (semi-axes a along x, c along y) from z0 up, optionally a ring."""
    from shapely import affinity
    from shapely.geometry import Point

    outer = affinity.scale(Point(0.0, 0.0).buffer(1.0, quad_segs=16), a, c)
    if hole > 0:
        outer = outer.difference(
            affinity.scale(Point(0.0, 0.0).buffer(1.0, quad_segs=16), a * hole, c * hole)
        )
    mesh = trimesh.creation.extrude_polygon(outer, thickness)
    mesh.apply_translation((0.0, 0.0, z0))
    return mesh, outer


def build_toilet(
    rng: np.random.Generator, require: int | None = None, *, wide: bool = False
) -> ObjectBuilder:
    """A floor toilet: bowl, seat ring, tank, cover lid hinged at the back (classes 3, 7)."""
    from shapely import affinity
    from shapely.geometry import Point
    from shapely.geometry import box as shapely_box

    b = ObjectBuilder("toilet", wide=wide)
    b.body_color = color(rng, "ceramic")
    r_top = rng.uniform(0.15, 0.19)
    k = rng.uniform(1.2, 1.4)
    h_seat = rng.uniform(0.36, 0.42)
    bowl_h = rng.uniform(0.16, 0.22)
    wall = rng.uniform(0.01, 0.02)
    bowl = revolve(
        [
            (0, 0),
            (r_top * 0.55, 0),
            (r_top, bowl_h),
            (r_top - wall, bowl_h),
            (r_top * 0.55 - wall, wall),
            (0, wall),
        ],
        sections=48,
    )
    bowl.apply_transform(np.diag([1.0, k, 1.0, 1.0]))
    bowl.apply_translation((0.0, 0.0, h_seat - bowl_h))
    ped_w = r_top * rng.uniform(0.8, 1.1)
    ped_d = r_top * k * rng.uniform(1.0, 1.4)
    b.add_body(
        bowl,
        box_lohi((-ped_w / 2, -ped_d / 2, 0.0), (ped_w / 2, ped_d / 2 + 0.05, h_seat - bowl_h)),
    )
    seat_t = rng.uniform(0.015, 0.025)
    a_out, c_out = r_top + 0.01, r_top * k + 0.01
    seat, _ = _ellipse_slab(a_out, c_out, h_seat, seat_t, hole=0.68)
    b.add_body(seat)
    lid_t = rng.uniform(0.012, 0.025)
    tab = rng.uniform(0.015, 0.03)
    tab_w = a_out * rng.uniform(0.5, 0.8)
    z_lid = h_seat + seat_t
    lid_shape = affinity.scale(Point(0.0, 0.0).buffer(1.0, quad_segs=16), a_out, c_out).union(
        shapely_box(-tab_w, 0.0, tab_w, c_out + tab)
    )
    lid_mesh = trimesh.creation.extrude_polygon(lid_shape, lid_t)
    lid_mesh.apply_translation((0.0, 0.0, z_lid))
    y_hinge = c_out + tab
    # Hinge block under the tab, linking the seat to the tank.
    b.add_body(box_lohi((-tab_w, c_out - 0.01, h_seat - 0.03), (tab_w, y_hinge + 0.02, z_lid)))
    tank_lid_over = 0.01
    gap = lid_t / 2 + tank_lid_over + rng.uniform(0.003, 0.025)
    tank_y0 = y_hinge + gap
    tank_d = rng.uniform(0.15, 0.22)
    tank_w = rng.uniform(0.36, 0.48)
    tank_top = h_seat + rng.uniform(0.3, 0.42)
    b.add_body(
        box_lohi((-tank_w / 2, tank_y0, h_seat - 0.06), (tank_w / 2, tank_y0 + tank_d, tank_top)),
        box_lohi(
            (-tank_w / 2 - tank_lid_over, tank_y0 - tank_lid_over, tank_top),
            (tank_w / 2 + tank_lid_over, tank_y0 + tank_d + tank_lid_over, tank_top + 0.02),
        ),
        box_lohi((-ped_w / 2, ped_d / 2, 0.0), (ped_w / 2, tank_y0 + 0.02, h_seat - 0.06)),
    )
    lid_len = 2 * c_out + tab
    # Opened past vertical, the lid leans back until its top face meets the tank lid's
    # front edge: lid_len * sin(lean) + lid_t / 2 * cos(lean) <= clearance.
    clearance = gap - tank_lid_over
    lean = np.arcsin(np.clip((clearance - lid_t / 2) / lid_len, 0.0, 0.5))
    b.add_part(
        7,
        "lid",
        [lid_mesh],
        LID_BACK_R,
        limits=(0.0, np.pi / 2 + 0.95 * lean),
        color=color(rng, "ceramic") if rng.random() < 0.8 else color(rng, "dark"),
        closed_probability=0.5,
    )
    if require == 3 or rng.random() < 0.7:
        dual = rng.random() < 0.4
        size = rng.uniform(0.02, 0.04)
        xs = [-0.6 * size, 0.6 * size] if dual else [0.0]
        button_color = color(rng, "metal")
        for i, x in enumerate(xs):
            meshes, travel = button_meshes(rng, size if not dual else size * 0.9, wide=wide)
            add_fixture(
                b,
                3,
                f"flush_button{i}",
                meshes,
                mount_T((x, tank_y0 + tank_d / 2, tank_top + 0.02), X, Z),
                parent=-1,
                color_rgb=button_color,
                limits=(0.0, travel),
                closed_probability=0.9,
            )
    b.params.update({"seat_height_m": h_seat, "tank_top_m": tank_top + 0.02})
    return b
