"""Appliances: ovens (ranges), microwaves and washers with doors, knobs and buttons.

Object frame as in :mod:`yoeo_robot.synth.articulated` (z up, floor z = 0, front -y).
Knobs and buttons on a front panel use the mount frame x = +x, y = +z, z = -y (outward);
on a top surface x = +x, y = +y, z = +z. Door and drawer frames are those of
:mod:`yoeo_robot.synth.furniture` (an oven door is hinged at its bottom edge:
x = +x, y = +z toward the free top edge, z = -y).

In the wide variety a microwave's control panel is on either side (its door then hinged on
the other), a washer's round door is hinged on either side, and knob, button and handle
sizes and styles are broader.
"""

from __future__ import annotations

import numpy as np

from yoeo_robot.synth.articulated import ObjectBuilder
from yoeo_robot.synth.fixtures import (
    add_fixture,
    button_meshes,
    color,
    knob_meshes,
    line_handle_meshes,
    mount_T,
)
from yoeo_robot.synth.furniture import (
    DOOR_LEFT_R,
    DOOR_RIGHT_R,
    LID_BACK_R,
    X,
    Y,
    Z,
    _style,
    add_door,
    add_drawer,
)
from yoeo_robot.synth.shapes import (
    box_lohi,
    cylinder,
    extrude_xz_with_holes,
    revolve,
)

__all__ = ["build_microwave", "build_oven", "build_washer"]


def _shell(b: ObjectBuilder, W: float, D: float, z0: float, H: float, t: float) -> None:
    """Sides, top, bottom and back of a box open at the front (y = -D/2)."""
    b.add_body(
        box_lohi((-W / 2, -D / 2, z0), (-W / 2 + t, D / 2, H)),
        box_lohi((W / 2 - t, -D / 2, z0), (W / 2, D / 2, H)),
        box_lohi((-W / 2 + t, -D / 2, H - t), (W / 2 - t, D / 2, H)),
        box_lohi((-W / 2 + t, -D / 2, z0), (W / 2 - t, D / 2, z0 + t)),
        box_lohi((-W / 2 + t, D / 2 - t, z0 + t), (W / 2 - t, D / 2, H - t)),
    )


def _panel_controls(
    b: ObjectBuilder,
    rng: np.random.Generator,
    xs_knobs: list[float],
    xs_buttons: list[float],
    y_face: float,
    z_row: float,
    knob_r: float,
    *,
    z_dir: np.ndarray,
    x_dir: np.ndarray = X,
    z_buttons: float | None = None,
) -> None:
    knob_color = color(rng, "dark" if rng.random() < 0.6 else "metal")
    for i, x in enumerate(xs_knobs):
        meshes, _ = knob_meshes(rng, knob_r, wide=b.wide)
        add_fixture(
            b,
            8,
            f"knob{i}",
            meshes,
            mount_T((x, y_face, z_row), x_dir, z_dir),
            parent=-1,
            color_rgb=knob_color,
            limits=(0.0, rng.uniform(4.0, 5.5)),
        )
    size = rng.uniform(*((0.006, 0.028) if b.wide else (0.008, 0.018)))
    button_color = color(rng, "dark" if rng.random() < 0.5 else "appliance")
    zb = z_row if z_buttons is None else z_buttons
    for i, x in enumerate(xs_buttons):
        meshes, travel = button_meshes(rng, size, wide=b.wide)
        add_fixture(
            b,
            3,
            f"button{i}",
            meshes,
            mount_T((x, y_face, zb), x_dir, z_dir),
            parent=-1,
            color_rgb=button_color,
            limits=(0.0, travel),
            closed_probability=0.8,
        )


def build_oven(
    rng: np.random.Generator, require: int | None = None, *, wide: bool = False
) -> ObjectBuilder:
    """A range: bottom-hinged oven door, control knobs and buttons, storage drawer, cooktop.

    Classes 1, 3, 4, 5, 8.
    """
    b = ObjectBuilder("oven", wide=wide)
    W, D, H = rng.uniform(0.5, 0.9), rng.uniform(0.5, 0.68), rng.uniform(0.6, 0.95)
    t = rng.uniform(0.01, 0.02)
    zb = rng.uniform(0.0, 0.05)
    b.body_color = color(rng, "appliance")
    if zb > 0:
        b.add_body(box_lohi((-W / 2 + 0.03, -D / 2 + 0.05, 0.0), (W / 2 - 0.03, D / 2, zb)))
    _shell(b, W, D, zb, H, t)
    hp = rng.uniform(0.08, 0.14)
    has_drawer = require == 5 or rng.random() < 0.5
    hd = rng.uniform(0.1, 0.16) if has_drawer else 0.0
    z_div = zb + t + hd
    z_panel = H - hp
    # Control panel block and the floors between the sections.
    b.add_body(box_lohi((-W / 2 + t, -D / 2, z_panel), (W / 2 - t, -D / 2 + 0.08, H - t)))
    b.add_body(box_lohi((-W / 2 + t, -D / 2, z_panel - t), (W / 2 - t, D / 2 - t, z_panel)))
    if has_drawer:
        b.add_body(box_lohi((-W / 2 + t, -D / 2, z_div), (W / 2 - t, D / 2 - t, z_div + t)))
    style = _style(rng, 1, color(rng, "appliance"), wide=wide)
    gap = rng.uniform(0.002, 0.004)
    td = rng.uniform(0.03, 0.05)
    z_door0 = z_div + (t if has_drawer else 0.0)
    door_lo = np.array([-W / 2 + gap, -D / 2 - td, z_door0 + gap])
    door_hi = np.array([W / 2 - gap, -D / 2, z_panel - t / 2 - gap])
    door_h = door_hi[2] - door_lo[2]
    window_lo = np.array([door_lo[0] + 0.12 * W, door_lo[1] - 0.001, door_lo[2] + 0.15 * door_h])
    window_hi = np.array([door_hi[0] - 0.12 * W, door_lo[1], door_hi[2] - 0.3 * door_h])
    window = [box_lohi(window_lo, window_hi)] if np.all(window_hi > window_lo) else []
    add_door(
        b,
        rng,
        "door",
        door_lo,
        door_hi,
        "bottom",
        style if (require == 1 or rng.random() < 0.9) else None,
        max_angle_rad=rng.uniform(1.35, 1.6),
        extra_meshes=window,
    )
    if has_drawer:
        # The drawer front stays below the door's swing: opened, the door's outer hinge
        # edge dips td / 2 below the hinge line.
        front_top = z_door0 + gap - td / 2 - 0.003
        add_drawer(
            b,
            rng,
            "drawer",
            np.array([-W / 2 + gap, -D / 2 - 0.02, zb + gap]),
            np.array([W / 2 - gap, -D / 2, front_top]),
            np.array([-W / 2 + t, -D / 2, zb + t]),
            np.array([W / 2 - t, D / 2 - t, min(z_div, front_top)]),
            D / 2 - t,
            style,
            with_handle=rng.random() < 0.8 or require == 1,
        )
    n_knobs = int(rng.integers(2, 7))
    if require == 8:
        n_knobs = max(n_knobs, 2)
    n_buttons = int(rng.integers(0, 4))
    if require == 3:
        n_buttons = max(n_buttons, 1)
    span = W - 2 * t - 0.08
    slots = np.linspace(-span / 2, span / 2, n_knobs + n_buttons)
    order = rng.permutation(len(slots)) if rng.random() < 0.3 else np.arange(len(slots))
    xs = slots[order]
    knob_r = min(rng.uniform(0.014, 0.026), 0.4 * hp, 0.4 * span / max(1, len(slots)))
    _panel_controls(
        b,
        rng,
        list(xs[:n_knobs]),
        list(xs[n_knobs:]),
        -D / 2,
        z_panel + hp / 2,
        knob_r,
        z_dir=-Y,
    )
    for bx in (-W / 4, W / 4):
        for by in (-D / 5, D / 5):
            rr = rng.uniform(0.05, 0.1)
            b.add_body(cylinder(rr, 0.008, (bx, by, H + 0.004)))
    b.params.update(
        {"width_m": W, "depth_m": D, "height_m": H, "drawer": has_drawer, "knobs": n_knobs}
    )
    return b


def build_microwave(
    rng: np.random.Generator, require: int | None = None, *, wide: bool = False
) -> ObjectBuilder:
    """A microwave: side-hinged door, buttons and dials on the panel beside it (1, 3, 4, 8).

    Classic: the panel on the right, the door hinged on the left; wide: either way round.
    """
    b = ObjectBuilder("microwave", wide=wide)
    W, H, D = rng.uniform(0.4, 0.6), rng.uniform(0.25, 0.38), rng.uniform(0.3, 0.45)
    t = rng.uniform(0.008, 0.015)
    feet = 0.01
    b.body_color = color(rng, "appliance")
    for sx in (-1.0, 1.0):
        for sy in (-1.0, 1.0):
            c = (sx * (W / 2 - 0.04), sy * (D / 2 - 0.04), feet / 2)
            b.add_body(cylinder(0.012, feet, c, sections=16))
    _shell(b, W, D, feet, H, t)
    x_split = -W / 2 + W * rng.uniform(0.62, 0.75)
    # mirrored (wide only): the panel on the left, the door hinged on the right
    sx = -1.0 if wide and rng.random() < 0.45 else 1.0

    def span(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if sx > 0:
            return lo, hi
        return np.array([-hi[0], lo[1], lo[2]]), np.array([-lo[0], hi[1], hi[2]])

    b.add_body(
        box_lohi(
            *span(np.array([x_split, -D / 2, feet + t]), np.array([W / 2 - t, D / 2 - t, H - t]))
        )
    )
    gap = rng.uniform(0.002, 0.004)
    td = rng.uniform(0.02, 0.035)
    handle = require == 1 or rng.random() < 0.6
    style = _style(rng, 1, color(rng, "appliance" if rng.random() < 0.5 else "dark"), wide=wide)
    add_door(
        b,
        rng,
        "door",
        *span(
            np.array([-W / 2 + gap, -D / 2 - td, feet + gap]),
            np.array([x_split - gap, -D / 2, H - gap]),
        ),
        "left" if sx > 0 else "right",
        style if handle else None,
        max_angle_rad=rng.uniform(1.4, 1.9),
        handle_height_frac=0.5,
    )
    panel_w = W / 2 - x_split
    n_knobs = int(rng.integers(0, 3))
    if require == 8:
        n_knobs = max(n_knobs, 1)
    cols = 1 if panel_w < 0.1 else int(rng.integers(1, 4))
    rows = int(rng.integers(2, 6)) if n_knobs < 2 else int(rng.integers(0, 3))
    if require == 3:
        rows = max(rows, 1)
    if n_knobs == 0 and rows == 0:
        rows = 2
    x_mid = (x_split + W / 2) / 2
    knob_r = min(rng.uniform(*((0.01, 0.03) if wide else (0.014, 0.024))), 0.3 * panel_w)
    z_top = H - 0.04
    z_bottom = feet + 0.04
    knob_zs = list(np.linspace(z_bottom + knob_r + 0.02, H * 0.55, n_knobs)) if n_knobs else []
    button_top = z_top
    button_bottom = (max(knob_zs) + knob_r + 0.02) if knob_zs else z_bottom
    size = min(
        rng.uniform(*((0.007, 0.026) if wide else (0.01, 0.02))), 0.6 * panel_w / max(cols, 1)
    )
    pitch_x = min(panel_w * 0.8 / max(cols, 1), 2.2 * size)
    xs_b, zs_b = [], []
    if rows:
        zs = np.linspace(button_top, button_top - (rows - 1) * 2.0 * size, rows)
        zs = zs[zs >= button_bottom + size]
        for z in zs:
            for ci in range(cols):
                xs_b.append(x_mid + (ci - (cols - 1) / 2) * pitch_x)
                zs_b.append(float(z))
    if require == 3 and not xs_b:
        xs_b, zs_b = [x_mid], [button_top]
    knob_color = color(rng, "dark")
    for i, z in enumerate(knob_zs):
        meshes, _ = knob_meshes(rng, knob_r, wide=wide)
        add_fixture(
            b,
            8,
            f"knob{i}",
            meshes,
            mount_T((sx * x_mid, -D / 2, z), X, -Y),
            parent=-1,
            color_rgb=knob_color,
            limits=(0.0, rng.uniform(3.0, 5.5)),
        )
    button_color = color(rng, "dark" if rng.random() < 0.5 else "appliance")
    for i, (x, z) in enumerate(zip(xs_b, zs_b, strict=True)):
        meshes, travel = button_meshes(rng, size, wide=wide)
        add_fixture(
            b,
            3,
            f"button{i}",
            meshes,
            mount_T((sx * x, -D / 2, z), X, -Y),
            parent=-1,
            color_rgb=button_color,
            limits=(0.0, travel),
            closed_probability=0.8,
        )
    b.params.update({"width_m": W, "depth_m": D, "height_m": H, "buttons": len(xs_b)})
    if wide:
        b.params["panel_side"] = "right" if sx > 0 else "left"
    return b


def build_washer(
    rng: np.random.Generator, require: int | None = None, *, wide: bool = False
) -> ObjectBuilder:
    """A washing machine, front-loading (round door, detergent drawer) or top-loading (lid).

    Classes 1, 3, 4, 5, 7, 8.
    """
    from shapely.geometry import Point
    from shapely.geometry import box as shapely_box

    b = ObjectBuilder("washer", wide=wide)
    W, D, H = rng.uniform(0.55, 0.7), rng.uniform(0.5, 0.65), rng.uniform(0.8, 0.9)
    t = rng.uniform(0.01, 0.018)
    b.body_color = color(rng, "appliance")
    top_loader = require == 7 or (require not in (1, 4, 5) and rng.random() < 0.35)
    drum_wall = 0.004
    if top_loader:
        b.add_body(
            box_lohi((-W / 2, -D / 2, 0.0), (-W / 2 + t, D / 2, H - t)),
            box_lohi((W / 2 - t, -D / 2, 0.0), (W / 2, D / 2, H - t)),
            box_lohi((-W / 2 + t, -D / 2, 0.0), (W / 2 - t, -D / 2 + t, H - t)),
            box_lohi((-W / 2 + t, D / 2 - t, 0.0), (W / 2 - t, D / 2, H - t)),
            box_lohi((-W / 2 + t, -D / 2 + t, 0.0), (W / 2 - t, D / 2 - t, t)),
        )
        import trimesh

        bs_d = rng.uniform(0.08, 0.14)
        bs_h = rng.uniform(0.08, 0.16)
        lid_t = rng.uniform(0.015, 0.03)
        # Stood up, the lid must clear the dials on the backsplash (at most 45 mm deep).
        y_lid0 = -D / 2 + 0.02
        y_lid1 = D / 2 - bs_d - lid_t / 2 - 0.045 - rng.uniform(0.0, 0.01)
        yc = (y_lid0 + y_lid1) / 2
        r_hole = min(W / 2 - 0.04, (y_lid1 - y_lid0) / 2 - 0.015) * rng.uniform(0.8, 0.95)
        top = shapely_box(-W / 2, -D / 2, W / 2, D / 2).difference(
            Point(0.0, yc).buffer(r_hole, quad_segs=16)
        )
        top_mesh = trimesh.creation.extrude_polygon(top, t)
        top_mesh.apply_translation((0.0, 0.0, H - t))
        b.add_body(top_mesh)
        drum = revolve(
            [
                (0, 0),
                (r_hole, 0),
                (r_hole, H - t - 0.1),
                (r_hole - drum_wall, H - t - 0.1),
                (r_hole - drum_wall, drum_wall),
                (0, drum_wall),
            ],
            sections=48,
        )
        drum.apply_translation((0.0, yc, 0.1))
        b.add_body(drum)
        b.add_body(box_lohi((-W / 2, D / 2 - bs_d, H), (W / 2, D / 2, H + bs_h)))
        b.add_part(
            7,
            "lid",
            [box_lohi((-W / 2 + 0.02, y_lid0, H), (W / 2 - 0.02, y_lid1, H + lid_t))],
            LID_BACK_R,
            limits=(0.0, rng.uniform(1.2, 1.5)),
            color=color(rng, "appliance"),
        )
        n_knobs = int(rng.integers(1, 3))
        n_buttons = int(rng.integers(0 if require != 3 else 1, 5))
        slots = np.linspace(-W / 2 + 0.08, W / 2 - 0.08, n_knobs + n_buttons)
        _panel_controls(
            b,
            rng,
            list(slots[:n_knobs]),
            list(slots[n_knobs:]),
            D / 2 - bs_d,
            H + bs_h / 2,
            min(rng.uniform(0.015, 0.03), 0.35 * bs_h),
            z_dir=-Y,
        )
        b.params.update({"width_m": W, "depth_m": D, "height_m": H + bs_h, "loading": "top"})
        return b

    hp = rng.uniform(0.1, 0.16)
    avail = H - hp
    zc = avail * rng.uniform(0.47, 0.53)
    r_hole = min(W * 0.3, avail * 0.33)
    rd = min(r_hole * rng.uniform(1.15, 1.35), zc - 0.03, avail - zc - 0.02, W / 2 - 0.07)
    r_hole = min(r_hole, rd - 0.02)
    tf = t
    has_drawer = require == 5 or rng.random() < 0.6
    holes = [Point(0.0, zc).buffer(r_hole, quad_segs=16)]
    dx0 = -W / 2 + 0.03
    dx1 = dx0 + W * rng.uniform(0.25, 0.35)
    dz0 = H - hp + 0.02
    dz1 = H - 0.02
    if has_drawer:
        holes.append(shapely_box(dx0, dz0, dx1, dz1))
    b.add_body(extrude_xz_with_holes((-W / 2, 0.0, W / 2, H), holes, -D / 2, tf))
    b.add_body(
        box_lohi((-W / 2, -D / 2 + tf, 0.0), (-W / 2 + t, D / 2, H - t)),
        box_lohi((W / 2 - t, -D / 2 + tf, 0.0), (W / 2, D / 2, H - t)),
        box_lohi((-W / 2, -D / 2 + tf, H - t), (W / 2, D / 2, H)),
        box_lohi((-W / 2 + t, -D / 2 + tf, 0.0), (W / 2 - t, D / 2, t)),
        box_lohi((-W / 2 + t, D / 2 - t, t), (W / 2 - t, D / 2, H - t)),
    )
    drum_len = D - tf - 0.08
    drum = revolve(
        [
            (0, 0),
            (r_hole + drum_wall, 0),
            (r_hole + drum_wall, drum_len),
            (r_hole, drum_len),
            (r_hole, drum_wall),
            (0, drum_wall),
        ],
        sections=48,
    )
    # Cup axis +z -> -y (open toward the front), then into place behind the hole.
    drum.apply_transform(
        np.array([[1, 0, 0, 0], [0, 0, -1, -D / 2 + tf + drum_len], [0, 1, 0, zc], [0, 0, 0, 1.0]])
    )
    b.add_body(drum)
    if has_drawer:
        b.add_body(box_lohi((dx0, -D / 2 + tf, dz0 - t), (dx1, -D / 2 + 0.35, dz0)))
    td = rng.uniform(0.03, 0.06)
    bulge = rng.uniform(0.005, 0.015)
    hinge_w = rng.uniform(0.02, 0.04)
    # hinged on the right (wide only): the hinge block and the handle change sides
    sx = -1.0 if wide and rng.random() < 0.4 else 1.0
    y_door = -D / 2 - td / 2
    door_meshes = [
        cylinder(rd, td, (0.0, y_door, zc), axis=(0.0, 1.0, 0.0), sections=48),
        cylinder(
            rd * 0.72, bulge, (0.0, -D / 2 - td - bulge / 2, zc), axis=(0.0, 1.0, 0.0), sections=48
        ),
        box_lohi((-rd - hinge_w, -D / 2 - td, zc - 0.04), (-rd + 0.01, -D / 2, zc + 0.04))
        if sx > 0
        else box_lohi((rd - 0.01, -D / 2 - td, zc - 0.04), (rd + hinge_w, -D / 2, zc + 0.04)),
    ]
    door = b.add_part(
        4,
        "door",
        door_meshes,
        DOOR_LEFT_R if sx > 0 else DOOR_RIGHT_R,
        limits=(0.0, rng.uniform(1.4, 1.9)),
        color=color(rng, "appliance" if rng.random() < 0.5 else "glass"),
    )
    if require == 1 or rng.random() < 0.3:
        meshes, _ = line_handle_meshes(rng, rng.uniform(0.06, 0.12), wide=wide)
        add_fixture(
            b,
            1,
            "door_handle",
            meshes,
            mount_T((sx * rd * 0.8, -D / 2 - td, zc), Z, -Y),
            parent=door,
            color_rgb=color(rng, "dark"),
        )
    if has_drawer:
        style = _style(rng, None, color(rng, "appliance"), wide=wide)
        add_drawer(
            b,
            rng,
            "detergent_drawer",
            np.array([dx0 - 0.005, -D / 2 - 0.015, dz0 - 0.005]),
            np.array([dx1 + 0.005, -D / 2, dz1 + 0.005]),
            np.array([dx0, -D / 2, dz0]),
            np.array([dx1, -D / 2 + 0.35, dz1]),
            -D / 2 + 0.35,
            style,
            with_handle=False,
        )
    n_knobs = int(rng.integers(1, 3))
    n_buttons = int(rng.integers(0 if require != 3 else 1, 5))
    x_start = (dx1 + 0.04) if has_drawer else (-W / 2 + 0.06)
    slots = np.linspace(x_start, W / 2 - 0.06, n_knobs + n_buttons)
    _panel_controls(
        b,
        rng,
        list(slots[:n_knobs]),
        list(slots[n_knobs:]),
        -D / 2,
        H - hp / 2,
        min(
            rng.uniform(0.015, 0.03),
            0.3 * hp,
            0.35 * (slots[1] - slots[0]) if len(slots) > 1 else 1.0,
        ),
        z_dir=-Y,
    )
    b.params.update({"width_m": W, "depth_m": D, "height_m": H, "loading": "front"})
    return b
