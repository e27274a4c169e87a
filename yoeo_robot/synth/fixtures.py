"""Handles, knobs and buttons shared by every object family, and the material colours.

Each fixture is built in a *mount frame*: origin on the mounting surface, x along the
fixture (the bar of a handle), z outward from the surface, y = z × x. :func:`add_fixture`
places it with ``object_T_mount`` and registers it as a part whose canonical axes are the
mount axes, which is exactly the spec's frame for handles, knobs and buttons.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import trimesh

from yoeo_robot.geometry import make_T
from yoeo_robot.synth.articulated import Color, ObjectBuilder
from yoeo_robot.synth.shapes import (
    box_lohi,
    cylinder,
    revolve,
    rotation_from_xz,
    sphere,
    transformed,
)

__all__ = [
    "KNOB_STYLES",
    "LINE_HANDLE_STYLES",
    "ROUND_HANDLE_STYLES",
    "WIDE_KNOB_STYLES",
    "WIDE_LINE_HANDLE_STYLES",
    "WIDE_ROUND_HANDLE_STYLES",
    "add_fixture",
    "button_meshes",
    "color",
    "knob_meshes",
    "line_handle_meshes",
    "mount_T",
    "round_handle_meshes",
]

LINE_HANDLE_STYLES = ("bar", "box_bar", "bow")
ROUND_HANDLE_STYLES = ("mushroom", "ball", "ss_knob")
KNOB_STYLES = ("grip", "skirt", "ss_knob")
# The wide variety (``yoeo-robot synth --variety wide``) adds styles and widens every range;
# the classic one draws exactly what the shipped checkpoint was trained on.
WIDE_LINE_HANDLE_STYLES = (*LINE_HANDLE_STYLES, "flat_pull", "rail")
WIDE_ROUND_HANDLE_STYLES = (*ROUND_HANDLE_STYLES, "cylinder", "cone")
WIDE_KNOB_STYLES = (*KNOB_STYLES, "tall", "cone")

_PALETTES: dict[str, list[Color]] = {
    "wood": [(150, 111, 51), (181, 136, 99), (120, 81, 45), (205, 170, 125), (92, 64, 51)],
    "paint": [(235, 235, 230), (200, 205, 210), (70, 90, 120), (160, 60, 50), (90, 120, 90)],
    "metal": [(190, 190, 195), (150, 150, 155), (210, 200, 170), (120, 120, 125)],
    "dark": [(35, 35, 38), (60, 60, 65), (25, 25, 30)],
    "appliance": [(240, 240, 240), (200, 200, 205), (45, 45, 50), (170, 172, 175)],
    "plastic": [(220, 60, 50), (50, 120, 200), (240, 200, 60), (70, 170, 90), (230, 230, 225)],
    "ceramic": [(245, 245, 242), (235, 232, 225), (220, 225, 228)],
    "glass": [(80, 95, 105), (40, 50, 55)],
}


def color(rng: np.random.Generator, kind: str) -> Color:
    """A material colour of ``kind`` (one of the palette names), slightly varied."""
    base = np.array(_PALETTES[kind][int(rng.integers(len(_PALETTES[kind])))], dtype=float)
    jitter = rng.uniform(-12.0, 12.0, size=3)
    r, g, b = np.clip(base + jitter, 0, 255).astype(int)
    return (int(r), int(g), int(b))


def mount_T(center: Sequence[float], x_dir: Sequence[float], z_dir: Sequence[float]) -> np.ndarray:
    """``object_T_mount``: origin ``center`` on a surface, x along ``x_dir``, z = ``z_dir`` out."""
    return make_T(rotation_from_xz(x_dir, z_dir), np.asarray(center, dtype=float))


def add_fixture(
    builder: ObjectBuilder,
    class_id: int,
    name: str,
    local_meshes: Sequence[trimesh.Trimesh],
    object_T_mount: np.ndarray,
    *,
    parent: int,
    color_rgb: Color,
    limits: tuple[float, float] = (0.0, 0.0),
    closed_probability: float = 0.35,
) -> int:
    """Place fixture meshes (mount frame) and add them as one part; returns its index."""
    meshes = [transformed(m, object_T_mount) for m in local_meshes]
    return builder.add_part(
        class_id,
        name,
        meshes,
        object_T_mount[:3, :3],
        parent=parent,
        limits=limits,
        color=color_rgb,
        closed_probability=closed_probability,
    )


def _wide_or(wide: bool, classic: tuple[float, float], broad: tuple[float, float]):
    """The classic range, or the broad one in the wide variety."""
    return broad if wide else classic


def line_handle_meshes(
    rng: np.random.Generator, length_m: float, style: str | None = None, *, wide: bool = False
) -> tuple[list[trimesh.Trimesh], str]:
    """A bar handle of overall length ``length_m`` (mount frame); returns (meshes, style).

    Styles: ``bar`` (round bar on two posts), ``box_bar`` (rectangular bar and posts),
    ``bow`` (scene-synthesizer's curved handle, its legs standing on the surface); with
    ``wide`` also ``flat_pull`` (a flat plate on one central block, pinched rather than
    hooked) and ``rail`` (a thick tube on posts at its very ends), and every size range
    (bar radius, stand-off, post inset) is broader.
    """
    styles = WIDE_LINE_HANDLE_STYLES if wide else LINE_HANDLE_STYLES
    style = style or styles[int(rng.integers(len(styles)))]
    half = length_m / 2.0
    if style == "bar":
        r = rng.uniform(*_wide_or(wide, (0.004, 0.008), (0.003, 0.011)))
        standoff = rng.uniform(*_wide_or(wide, (0.018, 0.035), (0.015, 0.045)))
        r_post = r * rng.uniform(0.7, 1.0)
        inset = r_post + rng.uniform(0.0, 0.2 if wide else 0.15) * length_m
        meshes = [cylinder(r, length_m, (0.0, 0.0, standoff), axis=(1.0, 0.0, 0.0), sections=16)]
        for sx in (-1.0, 1.0):
            x = sx * (half - inset)
            meshes.append(cylinder(r_post, standoff, (x, 0.0, standoff / 2.0), sections=12))
        return meshes, style
    if style == "box_bar":
        width = rng.uniform(*_wide_or(wide, (0.008, 0.02), (0.006, 0.03)))
        thick = rng.uniform(*_wide_or(wide, (0.005, 0.012), (0.004, 0.015)))
        standoff = rng.uniform(*_wide_or(wide, (0.015, 0.03), (0.012, 0.04)))
        post = rng.uniform(0.006, 0.012)
        inset = rng.uniform(0.0, 0.12) * length_m
        meshes = [box_lohi((-half, -width / 2, standoff), (half, width / 2, standoff + thick))]
        for sx in (-1.0, 1.0):
            x_out = sx * (half - inset)
            x_in = x_out - sx * post
            lo_x, hi_x = min(x_out, x_in), max(x_out, x_in)
            meshes.append(box_lohi((lo_x, -post / 2, 0.0), (hi_x, post / 2, standoff)))
        return meshes, style
    if style == "bow":
        from scene_synthesizer import procedural_assets

        # scene-synthesizer's ``height`` is how far the grip stands off the surface (its
        # spine's depth), its ``depth`` the bar's cross-section
        standoff = rng.uniform(*_wide_or(wide, (0.02, 0.04), (0.018, 0.05)))
        thickness = rng.uniform(*_wide_or(wide, (0.008, 0.016), (0.006, 0.02)))
        asset = procedural_assets.HandleAsset(
            width=length_m,
            height=standoff,
            depth=thickness,
            straight_ratio=rng.uniform(0.3, 0.8),
            curvature_ratio=rng.uniform(0.3, 0.9),
            num_segments_curvature=6,
            num_segments_cross_section=8,
        )
        mesh = trimesh.util.concatenate(list(asset.as_trimesh_scene().dump()))
        # The asset's grip lies toward -y and its legs end at max y: turn -y into +z (outward)
        # and put the leg ends on the surface z = 0.
        y_max = float(mesh.vertices[:, 1].max())
        to_mount = np.array(
            [
                [1.0, 0.0, 0.0, 0.0],
                [0.0, 0.0, 1.0, 0.0],
                [0.0, -1.0, 0.0, y_max],
                [0.0, 0.0, 0.0, 1.0],
            ]
        )
        return [transformed(mesh, to_mount)], style
    if style == "flat_pull":
        width = rng.uniform(0.015, 0.035)
        thick = rng.uniform(0.003, 0.007)
        standoff = rng.uniform(0.015, 0.03)
        block = min(rng.uniform(0.2, 0.45) * length_m, length_m - 0.01)
        meshes = [box_lohi((-half, -width / 2, standoff), (half, width / 2, standoff + thick))]
        meshes.append(box_lohi((-block / 2, -width / 3, 0.0), (block / 2, width / 3, standoff)))
        return meshes, style
    if style == "rail":
        r = rng.uniform(0.007, 0.014)
        standoff = rng.uniform(0.03, 0.055)
        meshes = [
            cylinder(r, length_m - 2 * r, (0.0, 0.0, standoff), axis=(1.0, 0.0, 0.0), sections=16)
        ]
        for sx in (-1.0, 1.0):
            x = sx * (half - r)
            meshes.append(cylinder(r, standoff, (x, 0.0, standoff / 2.0), sections=16))
            meshes.append(sphere(r, (x, 0.0, standoff)))
        return meshes, style
    raise ValueError(f"unknown line handle style {style!r} (valid: {', '.join(styles)})")


def round_handle_meshes(
    rng: np.random.Generator,
    radius_m: float | None = None,
    style: str | None = None,
    *,
    wide: bool = False,
) -> tuple[list[trimesh.Trimesh], str]:
    """A round knob-like fixed handle (mount frame, axis z); returns (meshes, style).

    Styles: ``mushroom`` (stem and disc cap), ``ball`` (stem and sphere),
    ``ss_knob`` (scene-synthesizer's turned knob); with ``wide`` also ``cylinder`` (a plain
    drum) and ``cone`` (a flared frustum, wider at its face), and broader sizes.
    """
    styles = WIDE_ROUND_HANDLE_STYLES if wide else ROUND_HANDLE_STYLES
    style = style or styles[int(rng.integers(len(styles)))]
    rc = (
        radius_m
        if radius_m is not None
        else rng.uniform(*_wide_or(wide, (0.009, 0.02), (0.007, 0.03)))
    )
    stem_h = rng.uniform(*_wide_or(wide, (0.012, 0.025), (0.008, 0.035)))
    r_stem = rc * rng.uniform(0.35, 0.6)
    if style == "mushroom":
        cap_t = rng.uniform(0.006, 0.014)
        return [
            cylinder(r_stem, stem_h, (0.0, 0.0, stem_h / 2.0), sections=16),
            cylinder(rc, cap_t, (0.0, 0.0, stem_h + cap_t / 2.0), sections=32),
        ], style
    if style == "ball":
        return [
            cylinder(r_stem, stem_h, (0.0, 0.0, stem_h / 2.0), sections=16),
            sphere(rc, (0.0, 0.0, stem_h + 0.8 * rc)),
        ], style
    if style == "ss_knob":
        from scene_synthesizer import procedural_assets

        asset = procedural_assets.KnobAsset(
            width=2 * rc, height=2 * rc, depth=stem_h + rc, num_sections=32, num_depth_sections=12
        )
        return [trimesh.util.concatenate(list(asset.as_trimesh_scene().dump()))], style
    if style == "cylinder":
        height = stem_h + rng.uniform(0.004, 0.012)
        return [cylinder(rc, height, (0.0, 0.0, height / 2.0), sections=32)], style
    if style == "cone":
        height = stem_h + rng.uniform(0.004, 0.012)
        return [revolve([(0.0, 0.0), (r_stem, 0.0), (rc, height), (0.0, height)], 32)], style
    raise ValueError(f"unknown round handle style {style!r} (valid: {', '.join(styles)})")


def knob_meshes(
    rng: np.random.Generator, radius_m: float | None = None, *, wide: bool = False
) -> tuple[list[trimesh.Trimesh], str]:
    """An appliance dial (mount frame, rotation axis z through the origin).

    The shape is symmetric under x -> -x and y -> -y, so its box centre lies on the axis.
    With ``wide`` the heights are broader and ``tall`` (a narrow drum with a ridge across
    it) and ``cone`` (a frustum with a ridge) join the styles.
    """
    r = (
        radius_m
        if radius_m is not None
        else rng.uniform(*_wide_or(wide, (0.012, 0.028), (0.008, 0.035)))
    )
    height = rng.uniform(*_wide_or(wide, (0.012, 0.028), (0.008, 0.035)))
    styles = WIDE_KNOB_STYLES if wide else KNOB_STYLES
    style = styles[int(rng.integers(len(styles)))]
    if style == "ss_knob":
        from scene_synthesizer import procedural_assets

        asset = procedural_assets.KnobAsset(
            width=2 * r, height=2 * r, depth=height, num_sections=32, num_depth_sections=12
        )
        return [trimesh.util.concatenate(list(asset.as_trimesh_scene().dump()))], style
    if style == "tall":
        r = min(r, rng.uniform(0.006, 0.013))
        height = max(height, rng.uniform(0.02, 0.04))
    if style == "cone":
        meshes = [revolve([(0.0, 0.0), (r, 0.0), (0.6 * r, height), (0.0, height)], 32)]
    else:
        meshes = [cylinder(r, height, (0.0, 0.0, height / 2.0), sections=32)]
    if style in ("grip", "tall", "cone"):
        grip_h = rng.uniform(0.006, 0.014) if style == "grip" else rng.uniform(0.002, 0.005)
        grip_w = r * rng.uniform(0.25, 0.45)
        reach = 0.9 * r if style != "cone" else 0.55 * r
        meshes.append(box_lohi((-reach, -grip_w / 2, height), (reach, grip_w / 2, height + grip_h)))
    else:
        skirt_t = rng.uniform(0.002, 0.004)
        meshes.append(cylinder(1.25 * r, skirt_t, (0.0, 0.0, skirt_t / 2.0), sections=32))
    return meshes, style


def button_meshes(
    rng: np.random.Generator, size_m: float | None = None, *, wide: bool = False
) -> tuple[list[trimesh.Trimesh], float]:
    """A push button standing on the surface (mount frame); returns (meshes, travel [m]).

    With ``wide`` buttons stand further out, come larger and smaller, and a third are domed.
    """
    protrusion = rng.uniform(*_wide_or(wide, (0.003, 0.008), (0.002, 0.014)))
    travel = protrusion * rng.uniform(0.4, 0.8)
    if wide and rng.random() < 0.33:
        r = size_m / 2.0 if size_m is not None else rng.uniform(0.004, 0.016)
        dome = [(0.0, 0.0), (r, 0.0), (r, 0.4 * protrusion)]
        dome += [(r * np.cos(a), 0.4 * protrusion + 0.6 * protrusion * np.sin(a))
                 for a in np.linspace(0.3, np.pi / 2, 5)]  # fmt: skip
        dome[-1] = (0.0, protrusion)
        return [revolve(dome, 24)], travel
    if rng.random() < 0.5:
        r = (
            size_m / 2.0
            if size_m is not None
            else rng.uniform(*_wide_or(wide, (0.004, 0.011), (0.003, 0.016)))
        )
        return [cylinder(r, protrusion, (0.0, 0.0, protrusion / 2.0), sections=24)], travel
    w = (
        size_m
        if size_m is not None
        else rng.uniform(*_wide_or(wide, (0.008, 0.025), (0.006, 0.035)))
    )
    h = w * rng.uniform(0.5, 1.0)
    return [box_lohi((-w / 2, -h / 2, 0.0), (w / 2, h / 2, protrusion))], travel
