"""Storage furniture: cabinets (drawers and doors), chests of drawers, chests with a lid.

Object frame as in :mod:`yoeo_robot.synth.articulated`: z up, floor at z = 0, front at
y = -depth/2 facing -y, x to the right of a viewer in front.

Canonical frames used here (columns in the object frame):
- drawer: x = +x, y = +z (up), z = -y (pull direction).
- door hinged on the viewer's left: x = -z, y = +x (toward the free edge), z = -y;
  hinged on the right: x = +z, y = -x, z = -y; at the bottom (a drop-down door):
  x = +x, y = +z, z = -y; at the top (a flap): x = -x, y = -z, z = -y. The hinge line is
  the box edge (y = -ey/2, z = 0), so opening (+ about x) swings the free edge out toward -y.
- doors are overlay (a slab in front of the carcass) or, in the wide variety, also flush
  (inset in the carcass, its face in the front plane).
- lid hinged at the back: x = -x, y = -y (toward the front, free edge), z = +z.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import trimesh

from yoeo_robot.synth.articulated import Color, ObjectBuilder
from yoeo_robot.synth.fixtures import (
    LINE_HANDLE_STYLES,
    ROUND_HANDLE_STYLES,
    WIDE_LINE_HANDLE_STYLES,
    WIDE_ROUND_HANDLE_STYLES,
    add_fixture,
    color,
    line_handle_meshes,
    mount_T,
    round_handle_meshes,
)
from yoeo_robot.synth.shapes import box_lohi, rotation_from_xz, rotation_from_yz

__all__ = [
    "DOOR_BOTTOM_R",
    "DOOR_LEFT_R",
    "DOOR_RIGHT_R",
    "DOOR_SIDES",
    "DOOR_TOP_R",
    "DRAWER_R",
    "LID_BACK_R",
    "add_door",
    "add_drawer",
    "add_front_handle",
    "add_lidded_box",
    "build_cabinet",
    "build_chest",
    "build_drawer_chest",
    "build_storage_box",
    "handle_class",
]

X = np.array([1.0, 0.0, 0.0])
Y = np.array([0.0, 1.0, 0.0])
Z = np.array([0.0, 0.0, 1.0])

DRAWER_R = rotation_from_xz(X, -Y)
DOOR_LEFT_R = rotation_from_yz(X, -Y)
DOOR_RIGHT_R = rotation_from_yz(-X, -Y)
DOOR_BOTTOM_R = rotation_from_yz(Z, -Y)
DOOR_TOP_R = rotation_from_yz(-Z, -Y)
DOOR_SIDES: dict[str, np.ndarray] = {
    "left": DOOR_LEFT_R,
    "right": DOOR_RIGHT_R,
    "bottom": DOOR_BOTTOM_R,
    "top": DOOR_TOP_R,
}
"""The hinge side of a front door (as a viewer in front sees it) -> its canonical axes."""
LID_BACK_R = rotation_from_yz(-Y, Z)


def handle_class(rng: np.random.Generator, require: int | None, p_line: float = 0.6) -> int:
    """1 (line handle) or 2 (round handle); ``require`` forces one of them."""
    if require in (1, 2):
        return int(require)
    return 1 if rng.random() < p_line else 2


@dataclass(frozen=True)
class _Style:
    handle_cls: int
    line_style: str
    round_style: str
    handle_color: Color
    front_color: Color


def _style(
    rng: np.random.Generator, require: int | None, front_color: Color, *, wide: bool = False
) -> _Style:
    lines = WIDE_LINE_HANDLE_STYLES if wide else LINE_HANDLE_STYLES
    rounds = WIDE_ROUND_HANDLE_STYLES if wide else ROUND_HANDLE_STYLES
    return _Style(
        handle_cls=handle_class(rng, require),
        line_style=lines[int(rng.integers(len(lines)))],
        round_style=rounds[int(rng.integers(len(rounds)))],
        handle_color=color(rng, "metal" if rng.random() < 0.7 else "dark"),
        front_color=front_color,
    )


def add_front_handle(
    b: ObjectBuilder,
    rng: np.random.Generator,
    parent: int,
    center: np.ndarray,
    x_dir: np.ndarray,
    z_dir: np.ndarray,
    panel_length_m: float,
    style: _Style,
    *,
    name: str,
    count: int = 1,
    spacing_m: float = 0.0,
) -> list[int]:
    """Mount ``count`` handles of the object's style on a panel; returns their indices.

    ``center`` lies on the panel's outer surface, ``x_dir`` along the handle bar,
    ``z_dir`` the panel's outward normal; several handles are spaced along ``x_dir``.
    In the builder's wide variety a line handle's length is 12-85 % of ``panel_length_m``
    (4-70 cm) instead of 25-60 % (5-45 cm).
    """
    out = []
    offsets = [0.0] if count == 1 else list(np.linspace(-spacing_m / 2, spacing_m / 2, count))
    for i, off in enumerate(offsets):
        c = np.asarray(center, dtype=float) + off * np.asarray(x_dir, dtype=float)
        if style.handle_cls == 1:
            if b.wide:
                length = float(np.clip(rng.uniform(0.12, 0.85) * panel_length_m, 0.04, 0.7))
            else:
                length = float(np.clip(rng.uniform(0.25, 0.6) * panel_length_m, 0.05, 0.45))
            meshes, _ = line_handle_meshes(rng, length, style.line_style, wide=b.wide)
        else:
            meshes, _ = round_handle_meshes(rng, None, style.round_style, wide=b.wide)
        out.append(
            add_fixture(
                b,
                style.handle_cls,
                f"{name}_handle{i}" if count > 1 else f"{name}_handle",
                meshes,
                mount_T(c, x_dir, z_dir),
                parent=parent,
                color_rgb=style.handle_color,
            )
        )
    return out


def add_drawer(
    b: ObjectBuilder,
    rng: np.random.Generator,
    name: str,
    front_lo: np.ndarray,
    front_hi: np.ndarray,
    cell_lo: np.ndarray,
    cell_hi: np.ndarray,
    back_y: float,
    style: _Style | None,
    *,
    with_handle: bool = True,
) -> int:
    """A drawer: front panel ``front_lo..front_hi`` and an open tray inside the cell.

    The tray fits in ``cell_lo..cell_hi`` (x, z used) and reaches back toward ``back_y``;
    the drawer slides out along -y up to most of its depth. Returns the drawer's index.
    """
    front_back_y = float(front_hi[1])
    cell_w = cell_hi[0] - cell_lo[0]
    cell_h = cell_hi[2] - cell_lo[2]
    side_gap = min(rng.uniform(0.004, 0.01), 0.1 * cell_w)
    top_gap = min(rng.uniform(0.008, 0.03), 0.25 * cell_h)
    wall = min(rng.uniform(0.008, 0.015), 0.15 * cell_w, 0.15 * cell_h)
    depth_max = back_y - front_back_y - 0.005
    depth = depth_max * rng.uniform(0.75, 0.98)
    x0, x1 = cell_lo[0] + side_gap, cell_hi[0] - side_gap
    z0, z1 = cell_lo[2] + side_gap * 0.5, cell_hi[2] - top_gap
    y0, y1 = front_back_y, front_back_y + depth
    meshes = [
        box_lohi(front_lo, front_hi),
        box_lohi((x0, y0, z0), (x1, y1, z0 + wall)),
        box_lohi((x0, y0, z0 + wall), (x0 + wall, y1, z1)),
        box_lohi((x1 - wall, y0, z0 + wall), (x1, y1, z1)),
        box_lohi((x0 + wall, y1 - wall, z0 + wall), (x1 - wall, y1, z1)),
    ]
    front_color = style.front_color if style is not None else color(rng, "wood")
    k = b.add_part(
        5,
        name,
        meshes,
        DRAWER_R,
        limits=(0.0, depth * rng.uniform(0.7, 0.95)),
        color=front_color,
    )
    if with_handle and style is not None:
        fw = front_hi[0] - front_lo[0]
        fh = front_hi[2] - front_lo[2]
        cx = (front_lo[0] + front_hi[0]) / 2
        cz = (front_lo[2] + front_hi[2]) / 2
        if fh > 0.25:
            cz = front_hi[2] - fh * rng.uniform(0.15, 0.3)
        two = style.handle_cls == 2 and fw > 0.5 and rng.random() < 0.7
        add_front_handle(
            b,
            rng,
            k,
            np.array([cx, front_lo[1], cz]),
            X,
            -Y,
            fw,
            style,
            name=name,
            count=2 if two else 1,
            spacing_m=fw * 0.5,
        )
    return k


def add_door(
    b: ObjectBuilder,
    rng: np.random.Generator,
    name: str,
    lo: np.ndarray,
    hi: np.ndarray,
    hinge: str,
    style: _Style | None,
    *,
    with_handle: bool = True,
    max_angle_rad: float | None = None,
    handle_height_frac: float | None = None,
    extra_meshes: Sequence[trimesh.Trimesh] = (),
) -> int:
    """A door slab ``lo..hi`` hinged on its ``left``, ``right``, ``bottom`` or ``top`` edge.

    The slab is overlay or flush as the caller places it (the hinge line runs along the
    hinge edge through the slab's mid-thickness either way). ``extra_meshes`` (a window
    pane ...) belong to the door and must lie within its outer face's outline, so the hinge
    edge stays the box edge. The handle goes near the free edge; in the builder's wide
    variety its distance from that edge, its height along it and its direction (along or
    across the edge) vary more.
    """
    if hinge not in DOOR_SIDES:
        raise ValueError(f"unknown hinge side {hinge!r} (valid: {', '.join(DOOR_SIDES)})")
    R = DOOR_SIDES[hinge]
    upper = max_angle_rad if max_angle_rad is not None else rng.uniform(1.4, 2.0)
    door_color = style.front_color if style is not None else color(rng, "paint")
    meshes = [box_lohi(lo, hi), *extra_meshes]
    k = b.add_part(4, name, meshes, R, limits=(0.0, upper), color=door_color)
    if with_handle and style is not None:
        w = hi[0] - lo[0]
        h = hi[2] - lo[2]
        across = w if hinge in ("left", "right") else h
        if b.wide:
            margin = min(rng.uniform(0.02, 0.12), 0.25 * across)
        else:
            margin = min(rng.uniform(0.03, 0.07), 0.2 * across)
        frac = handle_height_frac if handle_height_frac is not None else rng.uniform(0.45, 0.8)
        if b.wide and handle_height_frac is None:
            frac = rng.uniform(0.2, 0.9)
        if hinge in ("bottom", "top"):
            z = hi[2] - margin if hinge == "bottom" else lo[2] + margin
            x = (lo[0] + hi[0]) / 2
            if b.wide and rng.random() < 0.3:
                x = lo[0] + w * frac
            c = np.array([x, lo[1], z])
            add_front_handle(b, rng, k, c, X, -Y, w, style, name=name)
        else:
            x = hi[0] - margin if hinge == "left" else lo[0] + margin
            c = np.array([x, lo[1], lo[2] + frac * h])
            if b.wide and style.handle_cls == 1 and rng.random() < 0.25:
                # a short bar across the free edge rather than along it
                add_front_handle(b, rng, k, c, X, -Y, min(2 * margin, w / 2), style, name=name)
            else:
                add_front_handle(b, rng, k, c, Z, -Y, min(h, 0.6), style, name=name)
    return k


def _split(total: float, n: int, rng: np.random.Generator, spread: float = 0.4) -> np.ndarray:
    weights = rng.uniform(1.0 - spread, 1.0 + spread, size=n)
    return total * weights / weights.sum()


def _cabinet_body(
    b: ObjectBuilder, rng: np.random.Generator, W: float, D: float, H: float
) -> dict[str, float]:
    """Carcass panels; returns the interior box and panel thickness."""
    scale = float(np.clip(min(W, H) / 0.5, 0.5, 1.0))
    t = rng.uniform(0.012, 0.022) * scale
    tb = rng.uniform(0.004, 0.01)
    zb = rng.uniform(0.04, 0.1) if (H > 0.5 and rng.random() < 0.6) else 0.0
    if zb > 0:
        inset = rng.uniform(0.02, 0.05)
        b.add_body(box_lohi((-W / 2 + inset, -D / 2 + inset, 0.0), (W / 2 - inset, D / 2, zb)))
    top_over = rng.uniform(0.0, 0.02) if rng.random() < 0.4 else 0.0
    b.add_body(
        box_lohi((-W / 2, -D / 2, zb), (-W / 2 + t, D / 2, H - t)),
        box_lohi((W / 2 - t, -D / 2, zb), (W / 2, D / 2, H - t)),
        box_lohi((-W / 2 - top_over, -D / 2 - top_over, H - t), (W / 2 + top_over, D / 2, H)),
        box_lohi((-W / 2 + t, -D / 2, zb), (W / 2 - t, D / 2, zb + t)),
        box_lohi((-W / 2 + t, D / 2 - tb, zb + t), (W / 2 - t, D / 2, H - t)),
    )
    return {"t": t, "tb": tb, "x0": -W / 2 + t, "x1": W / 2 - t, "z0": zb + t, "z1": H - t}


def _frontal_storage(
    b: ObjectBuilder,
    rng: np.random.Generator,
    W: float,
    D: float,
    H: float,
    *,
    allow_doors: bool,
    require: int | None,
) -> None:
    inner = _cabinet_body(b, rng, W, D, H)
    t = inner["t"]
    carcass_color = color(rng, "wood" if rng.random() < 0.5 else "paint")
    front_color = carcass_color if rng.random() < 0.6 else color(rng, "paint")
    style = _style(rng, require, front_color, wide=b.wide)
    overlay = rng.random() < 0.7
    gap = rng.uniform(0.002, 0.004)
    back_y = D / 2 - inner["tb"]
    y_face = -D / 2
    tf = rng.uniform(0.012, 0.025) * float(np.clip(min(W, H) / 0.5, 0.5, 1.0))

    inner_w = inner["x1"] - inner["x0"]
    inner_h = inner["z1"] - inner["z0"]
    if W < 0.55:
        n_cols = 1
    elif W < 0.9:
        n_cols = int(rng.integers(1, 3))
    else:
        n_cols = int(rng.integers(1, 4))
    widths = _split(inner_w - (n_cols - 1) * t, n_cols, rng, 0.25)
    cells = []  # (x0, x1, z0, z1)
    column_of: list[int] = []
    row_of: list[tuple[int, int]] = []  # (row from the bottom, rows in the column)
    x = inner["x0"]
    for ci, w in enumerate(widths):
        if ci > 0:
            b.add_body(box_lohi((x, y_face, inner["z0"]), (x + t, back_y, inner["z1"])))
            x += t
        max_rows = max(1, int(inner_h / 0.11))
        if allow_doors:
            n_rows = int(rng.integers(1, min(5, max_rows) + 1))
        else:
            n_rows = int(rng.integers(min(2, max_rows), min(6, max_rows) + 1))
        heights = _split(inner_h - (n_rows - 1) * t, n_rows, rng, 0.35)
        z = inner["z0"]
        for ri, h in enumerate(heights):
            if ri > 0:
                b.add_body(box_lohi((x, y_face, z), (x + w, back_y, z + t)))
                z += t
            cells.append([x, x + w, z, z + h])
            column_of.append(ci)
            row_of.append((ri, n_rows))
            z += h
        x += w

    kinds = []
    for _x0, _x1, z0, z1 in cells:
        h = z1 - z0
        if not allow_doors:
            kinds.append("drawer")
        elif h < 0.2:
            kinds.append("drawer" if rng.random() < 0.85 else "open")
        else:
            r = rng.random()
            kinds.append("door" if r < 0.6 else ("drawer" if r < 0.85 and h < 0.45 else "open"))
    heights_all = [c[3] - c[2] for c in cells]
    if require == 4 and "door" not in kinds:
        kinds[int(np.argmax(heights_all))] = "door"
    if require == 5 and "drawer" not in kinds:
        kinds[int(np.argmin(heights_all))] = "drawer"
    if all(k == "open" for k in kinds):
        kinds[0] = "drawer"
    if require in (1, 2) and all(k == "open" for k in kinds):
        kinds[0] = "drawer"
    # Push-to-open furniture has no handle on any front.
    with_handle = require in (1, 2) or rng.random() >= 0.05

    for i, ((x0, x1, z0, z1), kind) in enumerate(zip(cells, kinds, strict=True)):
        if overlay:
            flo = np.array([x0 - t / 2 + gap, y_face - tf, z0 - t / 2 + gap])
            fhi = np.array([x1 + t / 2 - gap, y_face, z1 + t / 2 - gap])
        else:
            flo = np.array([x0 + gap, y_face, z0 + gap])
            fhi = np.array([x1 - gap, y_face + tf, z1 - gap])
        if kind == "drawer":
            add_drawer(
                b,
                rng,
                f"drawer{i}",
                flo,
                fhi,
                np.array([x0, y_face, z0]),
                np.array([x1, back_y, z1]),
                back_y,
                style,
                with_handle=with_handle,
            )
        elif kind == "door":
            # Classic doors are always overlay: the hinge line on the slab's mid-plane then
            # clears the carcass at every angle. Wide ones follow the fronts: a flush door's
            # hinge-side corners sweep at most half its thickness into the carcass beside
            # it, behind the front plane where no camera sees them.
            flush = b.wide and not overlay
            if flush:
                dlo, dhi = flo.copy(), fhi.copy()
            else:
                dlo = np.array([x0 - t / 2 + gap, y_face - tf, z0 - t / 2 + gap])
                dhi = np.array([x1 + t / 2 - gap, y_face, z1 + t / 2 - gap])
            if rng.random() < 0.5 and z1 - z0 > 0.3:
                shelf_z = z0 + (z1 - z0) * rng.uniform(0.4, 0.6)
                shelf_y = y_face + max(0.02, tf + 0.005) if flush else y_face + 0.02
                b.add_body(box_lohi((x0, shelf_y, shelf_z), (x1, back_y, shelf_z + t)))
            if b.wide:
                _add_wide_doors(
                    b, rng, i, dlo, dhi, gap, style, with_handle, column_of[i], n_cols,
                    row_of[i], flush=flush, tall=H >= 1.0,
                )  # fmt: skip
            elif (x1 - x0) > 0.45 and rng.random() < 0.6:
                mid = (dlo[0] + dhi[0]) / 2
                col = column_of[i]
                for side, lo_x, hi_x in (("left", dlo[0], mid - gap), ("right", mid + gap, dhi[0])):
                    inner = (side == "left" and col > 0) or (side == "right" and col < n_cols - 1)
                    add_door(
                        b,
                        rng,
                        f"door{i}_{side}",
                        np.array([lo_x, dlo[1], dlo[2]]),
                        np.array([hi_x, dhi[1], dhi[2]]),
                        side,
                        style,
                        with_handle=with_handle,
                        handle_height_frac=0.5 if H < 1.0 else None,
                        max_angle_rad=rng.uniform(1.3, np.pi / 2 - 0.05) if inner else None,
                    )
            else:
                # Hinges on the carcass's outer sides where possible; a door hinged on an
                # inner divider stops at 90 deg so it cannot swing over the next column.
                col = column_of[i]
                if n_cols > 1 and col == 0:
                    hinge, limit = "left", None
                elif n_cols > 1 and col == n_cols - 1:
                    hinge, limit = "right", None
                else:
                    hinge = "left" if rng.random() < 0.5 else "right"
                    limit = None if n_cols == 1 else rng.uniform(1.3, np.pi / 2 - 0.05)
                add_door(
                    b,
                    rng,
                    f"door{i}",
                    dlo,
                    dhi,
                    hinge,
                    style,
                    with_handle=with_handle,
                    max_angle_rad=limit,
                )
        else:
            continue
    b.params.update(
        {
            "width_m": W,
            "depth_m": D,
            "height_m": H,
            "panel_m": t,
            "cells": len(cells),
            "kinds": kinds,
            "overlay": bool(overlay),
            "handle_class": style.handle_cls,
        }
    )
    b.body_color = carcass_color


def _add_wide_doors(
    b: ObjectBuilder,
    rng: np.random.Generator,
    i: int,
    dlo: np.ndarray,
    dhi: np.ndarray,
    gap: float,
    style: _Style,
    with_handle: bool,
    col: int,
    n_cols: int,
    row: tuple[int, int],
    *,
    flush: bool,
    tall: bool,
) -> None:
    """The door(s) of one cell in the wide variety: a pair, or one door hinged on any side.

    A wide, low cell mostly gets a flap (top-hinged) or a drop-down door (bottom-hinged),
    a tall one a side-hinged door. A door stops at 90 deg where it would swing over a
    neighbour (hinged on an inner divider, or a flap under another cell, any drop-down
    door); a flush door stops short of 92 deg (its hinge-side edge runs into the carcass).
    """
    w, h = dhi[0] - dlo[0], dhi[2] - dlo[2]
    ri, n_rows = row
    flush_cap = rng.uniform(1.35, 1.6) if flush else None
    if w > 0.45 and rng.random() < 0.45:
        mid = (dlo[0] + dhi[0]) / 2
        for side, lo_x, hi_x in (("left", dlo[0], mid - gap), ("right", mid + gap, dhi[0])):
            inner = (side == "left" and col > 0) or (side == "right" and col < n_cols - 1)
            limit = rng.uniform(1.3, np.pi / 2 - 0.05) if inner else flush_cap
            add_door(
                b,
                rng,
                f"door{i}_{side}",
                np.array([lo_x, dlo[1], dlo[2]]),
                np.array([hi_x, dhi[1], dhi[2]]),
                side,
                style,
                with_handle=with_handle,
                handle_height_frac=0.5 if not tall and rng.random() < 0.5 else None,
                max_angle_rad=limit,
            )
        return
    r = rng.random()
    if w > 1.3 * h:
        hinge = "top" if r < 0.4 else ("bottom" if r < 0.7 else "side")
    else:
        hinge = "top" if r < 0.1 else ("bottom" if r < 0.2 else "side")
    limit: float | None
    if hinge == "side":
        if n_cols > 1 and col == 0:
            hinge = "left" if rng.random() < 0.7 else "right"
        elif n_cols > 1 and col == n_cols - 1:
            hinge = "right" if rng.random() < 0.7 else "left"
        else:
            hinge = "left" if rng.random() < 0.5 else "right"
        inner = (hinge == "left" and col > 0) or (hinge == "right" and col < n_cols - 1)
        limit = rng.uniform(1.3, np.pi / 2 - 0.05) if inner else flush_cap
    elif hinge == "top":
        topmost = ri == n_rows - 1
        limit = rng.uniform(1.3, 1.9) if topmost else rng.uniform(1.2, np.pi / 2 - 0.05)
        if flush_cap is not None:
            limit = min(limit, flush_cap)
    else:
        limit = rng.uniform(1.2, np.pi / 2 - 0.05)
    add_door(
        b, rng, f"door{i}", dlo, dhi, hinge, style, with_handle=with_handle, max_angle_rad=limit
    )


def build_cabinet(
    rng: np.random.Generator, require: int | None = None, *, wide: bool = False
) -> ObjectBuilder:
    """A cabinet with doors, drawers and open cells (classes 1, 2, 4, 5).

    Wide: 0.25-1.6 m wide and high, 0.2-0.7 m deep (classic 0.35-1.2 and 0.3-0.65), doors
    hinged on any side, flush or overlay.
    """
    b = ObjectBuilder("cabinet", wide=wide)
    if wide:
        W, H, D = rng.uniform(0.25, 1.6), rng.uniform(0.25, 1.6), rng.uniform(0.2, 0.7)
    else:
        W = rng.uniform(0.35, 1.2)
        H = rng.uniform(0.35, 1.2)
        D = rng.uniform(0.3, 0.65)
    _frontal_storage(b, rng, W, D, H, allow_doors=True, require=require)
    return b


def build_drawer_chest(
    rng: np.random.Generator, require: int | None = None, *, wide: bool = False
) -> ObjectBuilder:
    """A chest of drawers, from a small jewellery chest to a dresser (classes 1, 2, 5)."""
    b = ObjectBuilder("drawer_chest", wide=wide)
    if rng.random() < 0.3:
        W, H, D = rng.uniform(0.18, 0.4), rng.uniform(0.15, 0.4), rng.uniform(0.15, 0.35)
    elif wide:
        W, H, D = rng.uniform(0.4, 1.8), rng.uniform(0.3, 1.5), rng.uniform(0.25, 0.65)
    else:
        W, H, D = rng.uniform(0.4, 1.2), rng.uniform(0.4, 1.2), rng.uniform(0.3, 0.6)
    _frontal_storage(b, rng, W, D, H, allow_doors=False, require=require)
    return b


def add_lidded_box(
    b: ObjectBuilder,
    rng: np.random.Generator,
    W: float,
    D: float,
    H: float,
    *,
    wall_m: float,
    lid_m: float,
    require: int | None,
    handle_p: float,
    side_handles_p: float,
    body_kind: str,
) -> int:
    """An open box with a flat lid hinged along its back edge; returns the lid's index."""
    t = wall_m
    body_color = color(rng, body_kind)
    b.add_body(
        box_lohi((-W / 2, -D / 2, 0.0), (W / 2, D / 2, t)),
        box_lohi((-W / 2, -D / 2, t), (-W / 2 + t, D / 2, H)),
        box_lohi((W / 2 - t, -D / 2, t), (W / 2, D / 2, H)),
        box_lohi((-W / 2 + t, -D / 2, t), (W / 2 - t, -D / 2 + t, H)),
        box_lohi((-W / 2 + t, D / 2 - t, t), (W / 2 - t, D / 2, H)),
    )
    over = rng.uniform(0.0, 0.015) if rng.random() < 0.6 else 0.0
    lid_color = body_color if rng.random() < 0.7 else color(rng, body_kind)
    lid = b.add_part(
        7,
        "lid",
        [box_lohi((-W / 2 - over, -D / 2 - over, H), (W / 2 + over, D / 2 + over, H + lid_m))],
        LID_BACK_R,
        limits=(0.0, rng.uniform(1.3, 1.9)),
        color=lid_color,
    )
    wants_handle = require in (1, 2) or rng.random() < handle_p
    if wants_handle:
        style = _style(rng, require, lid_color, wide=b.wide)
        if lid_m >= 0.012 and rng.random() < 0.6:
            c = np.array([0.0, -D / 2 - over, H + lid_m / 2])
            add_front_handle(b, rng, lid, c, X, -Y, W * 0.6, style, name="lid")
        else:
            c = np.array([0.0, -D / 2 + D * rng.uniform(0.15, 0.3), H + lid_m])
            add_front_handle(b, rng, lid, c, X, Z, W * 0.6, style, name="lid")
        if rng.random() < side_handles_p:
            for side, sx in (("left", -1.0), ("right", 1.0)):
                c = np.array([sx * W / 2, 0.0, H * rng.uniform(0.6, 0.8)])
                add_front_handle(
                    b, rng, -1, c, np.array([0.0, sx, 0.0]), sx * X, D * 0.6, style, name=side
                )
    b.params.update({"width_m": W, "depth_m": D, "height_m": H + lid_m, "wall_m": t})
    b.body_color = body_color
    return lid


def build_chest(
    rng: np.random.Generator, require: int | None = None, *, wide: bool = False
) -> ObjectBuilder:
    """A trunk-style chest with a hinged lid, lid handle and side handles (classes 1, 2, 7)."""
    b = ObjectBuilder("chest", wide=wide)
    W, D, H = rng.uniform(0.4, 1.0), rng.uniform(0.3, 0.6), rng.uniform(0.3, 0.6)
    add_lidded_box(
        b,
        rng,
        W,
        D,
        H,
        wall_m=rng.uniform(0.012, 0.03),
        lid_m=rng.uniform(0.015, 0.05),
        require=require,
        handle_p=0.85,
        side_handles_p=0.5,
        body_kind="wood" if rng.random() < 0.7 else "paint",
    )
    return b


def build_storage_box(
    rng: np.random.Generator, require: int | None = None, *, wide: bool = False
) -> ObjectBuilder:
    """A small box with a hinged lid, sometimes a knob or handle (classes 1, 2, 7)."""
    b = ObjectBuilder("box", wide=wide)
    W = rng.uniform(0.1, 0.5)
    D = W * rng.uniform(0.5, 1.0)
    H = max(0.05, W * rng.uniform(0.3, 0.9))
    add_lidded_box(
        b,
        rng,
        W,
        D,
        H,
        wall_m=rng.uniform(0.003, 0.012),
        lid_m=rng.uniform(0.004, 0.02),
        require=require,
        handle_p=0.5,
        side_handles_p=0.1,
        body_kind=("wood", "paint", "plastic")[int(rng.integers(3))],
    )
    return b
