"""A picture of a physics run: the tripod's view at three moments, and the run over time.

:func:`draw_physical_run` writes one PNG: on top, the physical scene as the tripod camera
sees it at named moments of a :class:`~yoeo_robot.sim.physics.timeline.PhysicsTimeline`
(re-rendered from the moments' recorded states with
:func:`~yoeo_robot.sim.physics.render.render_physical_view`, the world put back after each),
the arm drawn in blue, the target part and what it carries in orange, the rest of the
object and the table in grey; under it, the target part's joint coordinate [mm or deg] and
the fingers' force [N] over time, with the success threshold, the spans when a finger is on
the part, the moments and the run's segments marked. Matplotlib on the Agg canvas (no
display); every text at least :data:`~yoeo_robot.viz.MIN_FONT_PT`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from yoeo_robot.errors import InputError

if TYPE_CHECKING:
    from yoeo_robot.sim.physics.timeline import PhysicsTimeline
    from yoeo_robot.sim.physics.world import PhysicsWorld
    from yoeo_robot.sim.world import PlacedObject, SimWorld

__all__ = ["FIGURE_SIZE_IN", "draw_physical_run", "moment_image"]

FIGURE_SIZE_IN = (15.0, 9.0)
"""The picture's size [in]: at 100 dpi, three 16:9 views 4.6 in wide above a full-width plot."""

_ARM_RGB = np.array([0.16, 0.38, 0.78])
_TARGET_RGB = np.array([0.96, 0.50, 0.05])
_OBJECT_RGB = np.array([0.62, 0.62, 0.62])
_EMPTY_RGB = np.array([1.0, 1.0, 1.0])
_JOINT_COLOR = "#d95f02"
_FORCE_COLOR = "#1f4e9a"
_CROP_MARGIN = 0.12
"""Share of the object-and-arm box added on each side of the views' common crop."""
_VIEW_SEED = 20260
"""The views' noise seed: a picture of the same run is the same picture."""
_FONT = {"tick": 9.0, "axis": 10.0, "title": 10.0, "legend": 9.0, "suptitle": 12.0}


def _shade(frame) -> np.ndarray:
    """(H,W) brightness 0..1 of each pixel's surface (the renderer's incidence shading,
    its albedo divided out by the pixel's own colour's maximum channel)."""
    colour = np.asarray(frame.color, dtype=float) / 255.0
    return np.clip(colour.max(axis=2) / max(float(colour.max()), 1e-6), 0.0, 1.0)


def moment_image(frame, arm_mask: np.ndarray, target_parts: Sequence[int]) -> np.ndarray:
    """(H,W,3) float RGB of one view: arm blue, the target parts orange, the rest of the
    object and everything else grey (shaded by the surface's incidence), no hit white."""
    shade = _shade(frame)[..., None]
    hit = np.asarray(frame.depth_clean_m) > 0
    target = np.isin(frame.instance, np.asarray(list(target_parts), dtype=int))
    obj = np.asarray(frame.object_mask, dtype=bool)
    image = np.empty((*hit.shape, 3))
    image[:] = _EMPTY_RGB
    lit = 0.35 + 0.65 * shade
    grey = np.broadcast_to(0.82 * lit, image.shape)
    image[hit] = grey[hit]
    image[obj] = (_OBJECT_RGB * lit)[obj]
    image[target] = (_TARGET_RGB * lit)[target]
    image[arm_mask] = (_ARM_RGB * lit)[arm_mask]
    return np.clip(image, 0.0, 1.0)


def _crop(masks: Sequence[np.ndarray], shape: tuple[int, int]) -> tuple[int, int, int, int]:
    """(row0, row1, col0, col1) around every mask's pixels, grown by the margin and widened
    to the image's aspect ratio (the whole image when nothing is set)."""
    H, W = shape
    union = np.any(np.stack(masks), axis=0) if masks else np.zeros(shape, bool)
    if not union.any():
        return 0, H, 0, W
    rows, cols = np.flatnonzero(union.any(axis=1)), np.flatnonzero(union.any(axis=0))
    r0, r1, c0, c1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
    h, w = (r1 - r0) * (1 + 2 * _CROP_MARGIN), (c1 - c0) * (1 + 2 * _CROP_MARGIN)
    aspect = W / H
    h, w = max(h, w / aspect), max(w, h * aspect)
    h, w = min(h, H), min(w, W)
    rc, cc = (r0 + r1) / 2.0, (c0 + c1) / 2.0
    r0 = int(np.clip(round(rc - h / 2), 0, H - round(h)))
    c0 = int(np.clip(round(cc - w / 2), 0, W - round(w)))
    return r0, r0 + round(h), c0, c0 + round(w)


def _joint_scale(timeline: PhysicsTimeline) -> tuple[float, str]:
    """Factor from SI to the plotted unit, and the unit."""
    return (math.degrees(1.0), "deg") if timeline.joint_type == "revolute" else (1e3, "mm")


def draw_physical_run(
    path: str | Path,
    sim_world: SimWorld,
    physics: PhysicsWorld,
    placed: PlacedObject,
    timeline: PhysicsTimeline,
    *,
    moments: Sequence[str] = ("before grasp", "at grasp", "end"),
    threshold: float | None = None,
    segments: Sequence[tuple[str, float]] = (),
    title: str = "",
    dpi: int = 100,
) -> Path:
    """Write the run's picture (see the module docstring) to ``path``; returns it.

    Args:
        path: the PNG to write (``FIGURE_SIZE_IN`` x ``dpi`` pixels).
        sim_world: the sim world (its tripod camera).
        physics: the world the run happened in; set to each moment's state for its view and
            put back exactly afterwards.
        placed: the placed object of that world.
        timeline: the run's timeline; ``moments`` name its marks (up to 4 views).
        threshold: the success threshold [m or rad of travel from the start], drawn dashed.
        segments: (name, start time [s]) of the run's segments, drawn as vertical marks.
        title: a line over the picture.
        dpi: resolution [px/in].
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    from yoeo_robot.sim.physics.render import (
        arm_meshes,
        arm_pixel_mask,
        at_state,
        render_physical_view,
    )
    from yoeo_robot.synth.noise import DepthNoise

    if not 1 <= len(moments) <= 4:
        raise InputError(f"draw 1 to 4 moments, got {len(moments)}", key="moments")
    marks = [timeline.mark(name) for name in moments]
    k = timeline.part_index
    target_parts = [] if k is None else [k, *placed.obj.descendants(k)]
    views = []
    for mark in marks:
        with at_state(physics, mark.state["qpos"], mark.state["qvel"], mark.state["act"]):
            _, frame = render_physical_view(
                sim_world,
                physics,
                placed,
                np.random.default_rng(_VIEW_SEED),
                noise=DepthNoise.none(),
            )
            arm = arm_pixel_mask(
                frame, arm_meshes(physics), intrinsics=sim_world.true_depth_intrinsics
            )
            joint = physics.object_joint(k) if k is not None else None
        views.append((mark, moment_image(frame, arm, target_parts), frame.object_mask | arm, joint))
    r0, r1, c0, c1 = _crop([v[2] for v in views], views[0][1].shape[:2])

    fig = Figure(figsize=FIGURE_SIZE_IN, dpi=dpi)
    FigureCanvasAgg(fig)
    n = len(views)
    width, gap, left = 0.94 / n - 0.01, 0.01, 0.03
    # the views' axes as tall as the crop's aspect makes them, under the titles
    aspect = (r1 - r0) / max(c1 - c0, 1)
    height = min(0.36, width * FIGURE_SIZE_IN[0] * aspect / FIGURE_SIZE_IN[1])
    bottom = 0.905 - height
    scale, unit = _joint_scale(timeline)
    part_name = placed.obj.parts[k].name if k is not None else "no part"
    letters = "abcd"
    for i, (mark, image, _, joint) in enumerate(views):
        ax = fig.add_axes((left + i * (width + gap), bottom, width, height))
        ax.imshow(image[r0:r1, c0:c1], interpolation="nearest")
        ax.set_xticks([])
        ax.set_yticks([])
        text = f"({letters[i]}) {mark.name}, t = {mark.t_s:.2f} s"
        if joint is not None:
            text += f", {part_name} {round(joint * scale) + 0:d} {unit}"
        ax.set_title(text, fontsize=_FONT["title"])

    plot_top = bottom - 0.09
    ax = fig.add_axes((0.06, 0.075, 0.7, plot_top - 0.075))
    t = np.asarray(timeline.t_s)
    q = np.asarray(timeline.part_joint) * scale
    ax.plot(t, q, color=_JOINT_COLOR, linewidth=1.8)
    joint_label = f"{part_name} joint [{unit}]"
    handles: list[Any] = [Line2D([], [], color=_JOINT_COLOR, lw=1.8, label=joint_label)]
    if threshold is not None and len(t):
        travel = q[-1] - q[0]
        line = q[0] + math.copysign(threshold * scale, travel if travel != 0 else 1.0)
        ax.axhline(line, color=_JOINT_COLOR, linestyle="--", linewidth=1.2)
        handles.append(
            Line2D(
                [],
                [],
                color=_JOINT_COLOR,
                ls="--",
                lw=1.2,
                label=f"success: {threshold * scale:.0f} {unit} of travel",
            )
        )
    on = np.asarray(timeline.finger_on_part, dtype=bool)
    if on.any():
        edges = np.flatnonzero(np.diff(np.concatenate([[0], on.astype(int), [0]])))
        for start, stop in zip(edges[::2], edges[1::2], strict=True):
            ax.axvspan(t[start], t[min(stop, len(t) - 1)], color="#fdd49e", alpha=0.5, lw=0)
        handles.append(Patch(color="#fdd49e", alpha=0.5, label="a finger on the part"))
    ax.set_xlabel("simulated time [s]", fontsize=_FONT["axis"])
    ax.set_ylabel(joint_label, fontsize=_FONT["axis"], color=_JOINT_COLOR)
    ax.tick_params(labelsize=_FONT["tick"])
    force_ax = ax.twinx()
    force_ax.plot(t, timeline.finger_force_n, color=_FORCE_COLOR, linewidth=1.2)
    force_ax.set_ylabel("finger force [N]", fontsize=_FONT["axis"], color=_FORCE_COLOR)
    force_ax.tick_params(labelsize=_FONT["tick"])
    peak_force = float(np.max(timeline.finger_force_n, initial=0.0))
    force_ax.set_ylim(0.0, 1.1 * max(1.0, peak_force))
    handles.append(Line2D([], [], color=_FORCE_COLOR, lw=1.2, label="finger force [N]"))
    top = ax.get_ylim()[1]
    for i, (mark, *_) in enumerate(views):
        ax.axvline(mark.t_s, color="black", linestyle=":", linewidth=1.0)
        label = f"({letters[i]})"
        ax.text(mark.t_s, top, label, fontsize=_FONT["legend"], ha="center", va="bottom")
    for name, start in segments:
        ax.axvline(start, color="0.45", linewidth=0.9)
        ax.text(
            start,
            top,
            f" {name}",
            fontsize=_FONT["legend"],
            rotation=90,
            ha="left",
            va="top",
            color="0.3",
            clip_on=True,
        )
    if len(t):
        ax.set_xlim(t[0], t[-1])
    ax.legend(
        handles=handles,
        loc="upper left",
        bbox_to_anchor=(0.825, plot_top),
        bbox_transform=fig.transFigure,
        fontsize=_FONT["legend"],
        frameon=False,
    )
    legend_views = [
        Patch(color=_ARM_RGB, label="arm and fingers"),
        Patch(color=_TARGET_RGB, label=f"{part_name} (and what it carries)"),
        Patch(color=_OBJECT_RGB, label="rest of the object"),
    ]
    fig.legend(
        handles=legend_views,
        loc="upper center",
        bbox_to_anchor=(0.5, bottom - 0.005),
        ncol=3,
        fontsize=_FONT["legend"],
        frameon=False,
    )
    if title:
        fig.suptitle(title, fontsize=_FONT["suptitle"])
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    return path
