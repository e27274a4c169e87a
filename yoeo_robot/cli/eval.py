"""``yoeo-robot eval``: score the estimator on a folder of scene files (metrics spec)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer
from rich import box
from rich.markup import escape
from rich.table import Table

from yoeo_robot.cli.common import CompileOpt, DenseOpt, JsonOpt, PrecisionOpt
from yoeo_robot.console import console, emit_json, progress
from yoeo_robot.errors import InputError, RuntimeFailure

_POSE_COLUMNS = (
    ("n_gt", "GT", "{:d}"),
    ("n_pred", "pred", "{:d}"),
    ("n_matched", "hit", "{:d}"),
    ("R_e_deg", "R_e°", "{:.2f}"),
    ("T_e_m", "T_e m", "{:.3f}"),
    ("S_e_m", "S_e m", "{:.3f}"),
    ("miou", "IoU%", "{:.1f}"),
    ("a5", "A5%", "{:.1f}"),
    ("a10", "A10%", "{:.1f}"),
)
_OTHER_COLUMNS = (
    ("recall", "recall %", "{:.1f}"),
    ("precision", "precision %", "{:.1f}"),
    ("seg_miou", "seg mIoU %", "{:.1f}"),
    ("axis_err_deg", "axis err deg", "{:.2f}"),
    ("axis_dist_m", "axis dist m", "{:.3f}"),
)
_FLIP_COLUMNS = (
    ("n_matched", "hit", "{:d}"),
    ("face_flip", "face flip %", "{:.1f}"),
    ("edge_flip", "edge flip %", "{:.1f}"),
)


def _cell(value: Any, fmt: str) -> str:
    return "-" if value is None else fmt.format(value)


def metrics_tables(summary: dict[str, Any], title: str) -> list[Table]:
    """Rich tables of an evaluation summary (pose; detection, segmentation and joints;
    flips of the classes without symmetry).

    One row per class, then the overall row; three tables so each fits 80 columns. The
    flips table lists only the classes that have them (doors, drawers, hinge lids), and
    its overall row pools those classes' matched parts.
    """
    from yoeo_robot.parts import CLASS_NAMES
    from yoeo_robot.perception.metrics import FLIP_CLASSES

    flip_names = {CLASS_NAMES[c] for c in FLIP_CLASSES}
    tables = []
    for columns, name in (
        (_POSE_COLUMNS, "pose"),
        (_OTHER_COLUMNS, "detection and joints"),
        (_FLIP_COLUMNS, "face and edge flips"),
    ):
        flips_only = columns is _FLIP_COLUMNS
        table = Table(title=f"{title}: {name}", box=box.SIMPLE_HEAD, pad_edge=False)
        table.add_column("class", no_wrap=True, min_width=18)
        for _, label, _ in columns:
            table.add_column(label, justify="right")
        for cls, block in summary["per_class"].items():
            if flips_only and cls not in flip_names:
                continue
            table.add_row(cls, *(_cell(block.get(key), fmt) for key, _, fmt in columns))
        overall = summary["overall"]
        if flips_only:
            # the overall row counts the flip classes' matches only, like its percentages
            overall = {
                **overall,
                "n_matched": sum(
                    b["n_matched"] for c, b in summary["per_class"].items() if c in flip_names
                ),
            }
        table.add_row(
            "[bold]overall[/bold]", *(_cell(overall.get(key), fmt) for key, _, fmt in columns)
        )
        tables.append(table)
    return tables


def eval_command(
    data: Annotated[
        Path,
        typer.Option(
            "--data", help="Folder of scene files (.npz, searched recursively) or one file."
        ),
    ],
    model: Annotated[
        str | None,
        typer.Option(
            "--model",
            help="Checkpoint to load (default: the packaged model), or one-head "
            "checkpoints joined by commas, one per head (train --heads semantic / offset "
            "/ npcs: the ablation's individual training).",
        ),
    ] = None,
    limit: Annotated[
        int | None, typer.Option("--limit", min=1, help="Evaluate only the first N files.")
    ] = None,
    precision: PrecisionOpt = "auto",
    compile: CompileOpt = False,
    dense: DenseOpt = True,
    json_out: JsonOpt = False,
) -> None:
    """Run the estimator on every scene's object points and report pose metrics.

    Unreadable files are skipped and listed; exit 3 only when no file could be evaluated.
    """
    from yoeo_robot.perception.metrics import evaluate
    from yoeo_robot.scene import find_scene_files

    files = find_scene_files(data)
    if not files:
        raise InputError("no scene files (.npz) found", path=data, key="--data")
    if limit is not None:
        files = files[:limit]
    try:
        from yoeo_robot.perception.estimator import load_estimator
    except ImportError as exc:
        raise RuntimeFailure(
            f"the estimator (yoeo_robot.perception.estimator) cannot be imported: {exc}"
        ) from None
    estimator = load_estimator(model, precision=precision, compile=compile, dense=dense)

    def predict(scene):
        return estimator.predict(scene.points, scene.colors)

    with progress("eval") as bar:
        task = bar.add_task("eval", total=len(files))
        report = evaluate(files, predict, on_file=lambda _path: bar.advance(task))

    for table in metrics_tables(report.summary, f"{len(report.evaluated)} scene(s)"):
        console.print(table)
    for item in report.skipped:
        console.print(f"[yellow]skipped:[/yellow] {escape(item.error)}", soft_wrap=True)
    if json_out:
        emit_json(report.to_dict())


def register(app: typer.Typer) -> None:
    app.command("eval")(eval_command)
