"""``yoeo-robot train``: train the YOEO network on a folder of scene files."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from yoeo_robot.cli.common import JsonOpt, conflict
from yoeo_robot.console import console, emit_json

HEADS_HELP = (
    "Heads to train. joint = semantic + offset + NPCS together (the default); "
    "semantic, offset or npcs = that head alone (individual training); "
    "pose = offset + NPCS without the semantic head; or a comma list such as semantic,npcs. "
    "Heads left out are frozen and not evaluated."
)


def train(
    data: Annotated[
        Path,
        typer.Option("--data", help="Folder of scene files (train/ and val/ used if present)."),
    ],
    out: Annotated[
        Path,
        typer.Option("--out", help="Best checkpoint; NAME.last.pt and NAME.log.json go beside it."),
    ],
    epochs: Annotated[
        int,
        typer.Option(help="Total epochs (passes over the training scenes), resumed ones included."),
    ] = 30,
    batch: Annotated[int, typer.Option(help="Samples per step and process.")] = 8,
    points: Annotated[int, typer.Option(help="Points per sample (at least 1024).")] = 4096,
    device: Annotated[str, typer.Option(help="cpu, cuda or auto.")] = "auto",
    seed: Annotated[int, typer.Option(help="Seed of sampling, augmentation and weights.")] = 0,
    resume: Annotated[
        Path | None, typer.Option(help="Continue from a NAME.last.pt checkpoint.")
    ] = None,
    init: Annotated[
        Path | None,
        typer.Option(
            help="Fine-tune: start from this checkpoint's weights (fresh optimiser and schedule)."
        ),
    ] = None,
    lr: Annotated[float, typer.Option(help="Peak learning rate (AdamW, cosine decay).")] = 5e-3,
    heads: Annotated[str, typer.Option(help=HEADS_HELP)] = "joint",
    workers: Annotated[int, typer.Option(help="Data-loader processes per rank.")] = 1,
    max_steps: Annotated[
        int | None, typer.Option("--max-steps", help="Cap on steps per epoch (short runs).")
    ] = None,
    colors: Annotated[bool, typer.Option("--colors", help="Feed RGB to the network.")] = False,
    weights: Annotated[
        str,
        typer.Option(
            help="Loss weights, e.g. semantic=1,offset=1,npcs=0.5; a part class name weighs that "
            "class in the semantic loss, e.g. slider_button=4 (names left out keep 1)."
        ),
    ] = "",
    amp: Annotated[
        str,
        typer.Option(
            "--amp",
            help="Mixed precision on a GPU: off, bf16 (autocast) or fp16 (autocast and a "
            "gradient scaler). Refused on the CPU.",
        ),
    ] = "off",
    max_minutes: Annotated[
        float | None,
        typer.Option(
            "--max-minutes",
            help="Wall budget [min]: the epoch in progress stops in time to be validated and "
            "saved (best and last checkpoints), then training ends; the learning-rate decay "
            "follows the budget. Give --epochs large enough not to end first.",
        ),
    ] = None,
    min_part_points: Annotated[
        int,
        typer.Option(
            "--min-part-points",
            min=0,
            help="Keep at least this many points of every part in each training sample "
            "(small parts denser than at inference; 0 = off).",
        ),
    ] = 0,
    json_out: JsonOpt = False,
) -> None:
    """Train the network (also under torchrun: DDP over gloo on CPU, nccl on GPU)."""
    if resume is not None and init is not None:
        raise conflict(
            "--resume", "--init", "--resume continues a run, --init starts one from weights"
        )
    from yoeo_robot.perception.dataset import AugmentConfig
    from yoeo_robot.perception.model import ModelConfig
    from yoeo_robot.training.loop import TrainConfig, parse_heads, parse_loss_weights
    from yoeo_robot.training.loop import train as run_training

    config = TrainConfig(
        data=data,
        out=out,
        epochs=epochs,
        batch=batch,
        points=points,
        device=device,
        seed=seed,
        resume=resume,
        init=init,
        lr=lr,
        heads=parse_heads(heads),
        workers=workers,
        max_steps_per_epoch=max_steps,
        model=ModelConfig(use_colors=colors),
        loss=parse_loss_weights(weights),
        amp=amp,
        max_minutes=max_minutes,
        augment=AugmentConfig(min_part_points=min_part_points),
    )
    result = run_training(config, show_progress=not json_out)
    import os

    if int(os.environ.get("RANK", "0")) != 0:
        return
    summary = {
        "best_checkpoint": result.best_path,
        "last_checkpoint": result.last_path,
        "log": result.log_path,
        "epochs_run": result.epochs_run,
        "parameters": result.parameters,
        "seconds": round(result.seconds, 1),
        "stopped_by_budget": bool(result.history and result.history[-1].get("stopped_by_budget")),
        "best_metrics": result.best_metrics,
    }
    if json_out:
        emit_json(summary)
        return
    console.print(
        f"best checkpoint {result.best_path} ({result.parameters / 1e6:.2f}M parameters), "
        f"log {result.log_path}, {result.seconds:.0f} s"
    )


def register(app: typer.Typer) -> None:
    app.command("train")(train)
