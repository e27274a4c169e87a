"""``yoeo-robot synth`` (synthetic labelled views) and ``yoeo-robot show`` (scene pictures)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape

from yoeo_robot.cli.common import JsonOpt, conflict, given
from yoeo_robot.console import console, emit_json, progress
from yoeo_robot.errors import UsageError


def _parse_classes(text: str | None) -> tuple[int, ...] | None:
    from yoeo_robot.parts import class_id

    if not text:
        return None
    out = []
    for item in text.split(","):
        item = item.strip()
        if not item:
            continue
        try:
            out.append(class_id(item))
        except ValueError as exc:
            raise UsageError(f"--classes: {exc}") from None
    return tuple(sorted(set(out))) or None


# what makes a dataset: --samples writes fixed scenes (only --points changes them) and
# --merge only joins the shard indexes already in --out
_DATASET_OPTIONS = (
    "objects", "views", "seed", "classes", "points", "workers", "shard", "sampling",
    "distractors", "closed", "no_noise", "preview", "variety", "sensor", "occluder",
)  # fmt: skip


def _check_conflicts(ctx: typer.Context) -> None:
    """Refuse (exit 2) two options of ``synth`` that cannot both take effect."""
    if ctx.params["samples"] is not None:
        for option in given(ctx, "out", "merge"):
            raise conflict("--samples", option, "--samples writes only the three sample scenes")
        for option in given(ctx, *(o for o in _DATASET_OPTIONS if o != "points")):
            raise conflict("--samples", option, "the sample scenes are fixed but for --points")
    if ctx.params["merge"]:
        for option in given(ctx, *_DATASET_OPTIONS):
            raise conflict("--merge", option, "--merge only joins the shard indexes in --out")
    if ctx.params["no_noise"]:
        for option in given(ctx, "sensor"):
            raise conflict("--no-noise", option, "--no-noise gives exact depth, no sensor at all")


def synth(
    ctx: typer.Context,
    out: Annotated[
        Path | None, typer.Option("--out", help="Dataset folder (splits and index.json).")
    ] = None,
    objects: Annotated[int, typer.Option("--objects", min=1, help="Number of objects.")] = 10,
    views: Annotated[int, typer.Option("--views", min=1, help="Views per object.")] = 4,
    seed: Annotated[int, typer.Option("--seed", help="Dataset seed (same seed, same bytes).")] = 0,
    classes: Annotated[
        str | None,
        typer.Option(
            "--classes",
            help="Comma-separated part classes (names or ids): only categories that have them.",
        ),
    ] = None,
    points: Annotated[int, typer.Option("--points", min=1, help="Points per view.")] = 16384,
    workers: Annotated[int, typer.Option("--workers", min=1, help="Processes.")] = 1,
    shard: Annotated[
        str | None,
        typer.Option("--shard", help="K/N: make shard K (from 0) of N (objects i % N == K)."),
    ] = None,
    sampling: Annotated[
        str, typer.Option("--sampling", help="Point sampling: fps, fps_exact or random.")
    ] = "fps",
    distractors: Annotated[
        int, typer.Option("--distractors", min=0, help="Random shapes beside each object.")
    ] = 2,
    closed: Annotated[
        float | None,
        typer.Option(
            "--closed",
            min=0.0,
            max=1.0,
            help="Probability that a door, drawer, lid or button is closed in a view "
            "(default: each part's own, mostly 0.35).",
        ),
    ] = None,
    no_noise: Annotated[
        bool, typer.Option("--no-noise", help="Exact depth (no sensor noise).")
    ] = False,
    variety: Annotated[
        str,
        typer.Option(
            "--variety",
            help="Objects and views: wide (doors hinged on every side, flush and overlay, more "
            "handle, knob and button styles and sizes, objects scaled 0.8-1.25, wider camera "
            "poses, some views without a table) or classic (what the shipped model was "
            "trained on).",
        ),
    ] = "wide",
    sensor: Annotated[
        str,
        typer.Option(
            "--sensor",
            help="Depth sensor: mix (each view stereo or classic at even odds), stereo "
            "(RealSense-class active stereo: edge holes, IR shadow, speckle, disparity "
            "quantisation) or classic (the shipped model's training sensor).",
        ),
    ] = "mix",
    occluder: Annotated[
        float,
        typer.Option(
            "--occluder",
            min=0.0,
            max=1.0,
            help="Probability of an arm-like occluder (background) in front of the object.",
        ),
    ] = 0.25,
    preview: Annotated[
        Path | None,
        typer.Option("--preview", help="PNG of the first view (and <name>_grid.png of a few)."),
    ] = None,
    merge: Annotated[
        bool,
        typer.Option("--merge", help="Only merge the shard indexes in --out into index.json."),
    ] = False,
    samples: Annotated[
        Path | None,
        typer.Option("--samples", help="Only (re)write the three sample scenes into this folder."),
    ] = None,
    json_out: JsonOpt = False,
) -> None:
    """Generate labelled synthetic depth views of procedural articulated objects."""
    _check_conflicts(ctx)
    from yoeo_robot.synth.dataset import (
        SynthConfig,
        generate_dataset,
        parse_shard,
        write_merged_index,
    )
    from yoeo_robot.synth.noise import DepthNoise

    if samples is not None:
        from yoeo_robot.synth.samples import make_samples

        paths = make_samples(samples, n_points=points)
        for p in paths:
            console.print(f"wrote {escape(str(p))} ({p.stat().st_size / 1024:.0f} KiB)")
        if json_out:
            emit_json({"samples": [str(p) for p in paths]})
        return
    if out is None:
        raise UsageError("--out is required (or use --samples DIR)")
    if merge:
        path = write_merged_index(out)
        console.print(f"merged shard indexes into {escape(str(path))}")
        if json_out:
            import json

            emit_json({"index": str(path), **json.loads(path.read_text())})
        return
    config = SynthConfig(
        objects=objects,
        views=views,
        seed=seed,
        classes=_parse_classes(classes),
        n_points=points,
        sampling=sampling,
        shard=parse_shard(shard),
        noise=DepthNoise.none() if no_noise else DepthNoise(),
        distractors=distractors,
        closed=closed,
        variety=variety,
        sensor="classic" if no_noise else sensor,
        occluder=occluder,
    )
    from yoeo_robot.synth.dataset import plan_objects

    total_views = len(plan_objects(config)) * views
    with progress("synth") as bar:
        task = bar.add_task("synth", total=total_views)
        result = generate_dataset(
            config, out, workers=workers, on_object=lambda n: bar.advance(task, n)
        )
    totals = result.index["totals"]
    console.print(
        f"wrote {totals['views']} view(s) of {totals['objects']} object(s) to "
        f"{escape(str(out))} in {result.seconds:.1f} s ({result.views_per_second:.2f} views/s, "
        f"{workers} worker(s)); index {escape(str(result.index_path))}"
    )
    for split, info in result.index["splits"].items():
        console.print(f"  {split}: {info['objects']} objects, {info['views']} views")
    previews: list[str] = []
    if preview is not None and result.files:
        from yoeo_robot.scene import read_scene
        from yoeo_robot.viz import save_scene_grid, save_scene_png

        first = read_scene(result.files[0])
        previews.append(str(save_scene_png(first, preview)))
        picked = result.files[:: max(1, len(result.files) // 6)][:6]
        if len(picked) > 1:
            grid = preview.with_name(f"{preview.stem}_grid{preview.suffix or '.png'}")
            previews.append(str(save_scene_grid([read_scene(p) for p in picked], grid)))
        for p in previews:
            console.print(f"preview {escape(p)}")
    if json_out:
        emit_json(
            {
                "out": str(out),
                "index_path": str(result.index_path),
                "seconds": result.seconds,
                "views_per_second": result.views_per_second,
                "workers": workers,
                "previews": previews,
                "index": result.index,
            }
        )


def show(
    scene_path: Annotated[Path, typer.Argument(help="A scene file (.npz).")],
    png: Annotated[Path, typer.Option("--png", help="Output picture.")],
    color_by: Annotated[
        str, typer.Option("--color-by", help="Colour points by 'instance' or 'class'.")
    ] = "instance",
    json_out: JsonOpt = False,
) -> None:
    """Draw the ground truth of a scene file: points by part, each part's box and axes."""
    from yoeo_robot.scene import read_scene
    from yoeo_robot.viz import save_scene_png

    if color_by not in ("instance", "class"):
        raise UsageError(f"--color-by: {color_by!r} is not one of instance, class")
    scene = read_scene(scene_path)
    path = save_scene_png(scene, png, color_by=color_by)
    console.print(
        f"{escape(str(scene_path))}: {scene.num_points} points, {scene.num_parts} parts -> "
        f"{escape(str(path))}"
    )
    if json_out:
        emit_json(
            {
                "scene": str(scene_path),
                "png": str(path),
                "points": scene.num_points,
                "parts": scene.num_parts,
            }
        )


def register(app: typer.Typer) -> None:
    app.command("synth")(synth)
    app.command("show")(show)
