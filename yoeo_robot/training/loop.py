"""The training loop of the YOEO network: single process or ``torchrun`` (DDP).

Under ``torchrun`` (``WORLD_SIZE`` > 1 in the environment) every rank trains on its shard
of the scenes; gradients are averaged by DistributedDataParallel over gloo (CPU) or nccl
(GPU); validation sums are added over ranks; rank 0 alone writes files and prints.

Files written next to ``out`` (say ``model.pt``):

- ``model.pt``: the best checkpoint so far (lowest validation loss of the trained heads),
- ``model.last.pt``: the latest checkpoint with optimiser state, for ``--resume``,
- ``model.log.json``: the learning curve (one entry per epoch) and the run's settings.

Head selection (the ablation of joint versus individual training): ``heads`` names the
heads whose losses train the network; the other heads are frozen and not evaluated.

Mixed precision (``amp``, off by default, CUDA only): ``bf16`` autocasts the network to
bfloat16, ``fp16`` to float16 with a gradient scaler. A wall budget (``max_minutes``)
ends the epoch in progress early enough to validate it and save the checkpoints, then
stops; with a budget the cosine schedule follows the elapsed share of the budget where
that runs ahead of the share of steps, so the learning rate has decayed when time is up.
"""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import asdict, dataclass, field, replace
from functools import partial
from pathlib import Path
from typing import Any

from yoeo_robot.console import console, progress
from yoeo_robot.errors import InputError, UsageError
from yoeo_robot.parts import CLASS_IDS, NUM_CLASSES
from yoeo_robot.perception.dataset import AugmentConfig
from yoeo_robot.perception.losses import LossWeights
from yoeo_robot.perception.model import HEADS, ModelConfig

__all__ = [
    "AMP_MODES",
    "HEAD_CHOICES",
    "TrainConfig",
    "TrainResult",
    "last_checkpoint_path",
    "log_path",
    "parse_heads",
    "parse_loss_weights",
    "train",
]

HEAD_CHOICES: dict[str, tuple[str, ...]] = {
    "joint": HEADS,
    "semantic": ("semantic",),
    "offset": ("offset",),
    "npcs": ("npcs",),
    "pose": ("offset", "npcs"),
}
"""``--heads`` values: ``joint`` trains all three heads together; ``semantic``, ``offset``,
``npcs`` train one head alone; ``pose`` trains offset + NPCS without the semantic head.
A comma list of head names (``semantic,npcs``) selects any other combination."""


AMP_MODES = ("off", "bf16", "fp16")
"""``--amp`` values: no autocast, bfloat16 autocast, float16 autocast with gradient scaling."""


def parse_loss_weights(text: str) -> LossWeights:
    """Loss weights from ``semantic=1,offset=1,npcs=0.5,slider_button=4``.

    Head names weigh their loss term; part class names (``yoeo_robot.parts.PartClass``,
    ``background`` included) weigh that class in the semantic focal loss. Names left out
    keep 1.0.
    """
    values: dict[str, float] = {}
    per_class = [1.0] * NUM_CLASSES
    for item in (t.strip() for t in text.split(",")):
        if not item:
            continue
        name, _, number = item.partition("=")
        name = name.strip().lower()
        if name not in HEADS and name not in CLASS_IDS:
            raise UsageError(
                f"--weights: unknown loss or class {name!r} (valid: {', '.join(HEADS)} or a "
                f"class name such as slider_button; e.g. npcs=0.5)"
            )
        try:
            value = float(number)
        except ValueError:
            raise UsageError(f"--weights: {item!r} needs a number after '='") from None
        if not math.isfinite(value) or value < 0:
            raise UsageError(f"--weights: {name} must be a finite number >= 0, got {number}")
        if name in HEADS:
            values[name] = value
        else:
            per_class[CLASS_IDS[name]] = value
    if any(w != 1.0 for w in per_class):
        values["class_weights"] = tuple(per_class)
    return LossWeights(**values)


def parse_heads(text: str) -> tuple[str, ...]:
    """Heads to train from a ``--heads`` value (see :data:`HEAD_CHOICES`)."""
    text = text.strip().lower()
    if text in HEAD_CHOICES:
        return HEAD_CHOICES[text]
    names = [t.strip() for t in text.split(",") if t.strip()]
    bad = [n for n in names if n not in HEADS]
    if bad or not names:
        valid = ", ".join([*HEAD_CHOICES, "or a comma list of " + "/".join(HEADS)])
        raise UsageError(f"--heads: unknown value {text!r} (valid: {valid})")
    return tuple(h for h in HEADS if h in names)


@dataclass(frozen=True)
class TrainConfig:
    """Settings of one training run."""

    data: Path
    """Folder of scene files (``train/`` and ``val/`` sub-folders used when present)."""
    out: Path
    """Best checkpoint path; the last checkpoint and the JSON log go next to it."""
    epochs: int = 30
    """Total epochs; a resumed run continues up to this count."""
    batch: int = 8
    """Samples per step and per process."""
    points: int = 4096
    """Points per sample (at least 1024)."""
    device: str = "auto"
    """``cpu``, ``cuda`` (or ``cuda:N``) or ``auto`` (cuda when available)."""
    seed: int = 0
    resume: Path | None = None
    """A ``.last.pt`` checkpoint to continue from (its epoch count, optimiser, curve)."""
    init: Path | None = None
    """A checkpoint whose weights (and network config) start the run: fine-tuning, with a
    fresh optimiser, schedule and curve (``resume`` continues a run instead)."""
    lr: float = 5e-3
    """Peak learning rate of Adam (cosine decay after a short warm-up)."""
    weight_decay: float = 1e-4
    heads: tuple[str, ...] = HEADS
    workers: int = 1
    """Data-loader worker processes per rank (0 = load in the training process)."""
    val_fraction: float = 0.1
    background_fraction: float = 0.05
    max_steps_per_epoch: int | None = None
    """Cap on steps per epoch (short runs and tests)."""
    amp: str = "off"
    """Mixed precision on a GPU: ``off``, ``bf16`` (autocast) or ``fp16`` (autocast and a
    gradient scaler); refused on the CPU."""
    max_minutes: float | None = None
    """Wall budget of the run [min] (set-up, training and validation): the epoch in progress
    stops early enough to be validated and saved, then the run ends (None: no budget)."""
    neighbours: str = "auto"
    """Where neighbour indices are built: ``loader`` (cKDTree in the loader processes),
    ``device`` (cdist + topk on the training device), ``auto`` (device on a GPU)."""
    cache: bool = False
    """Keep decoded scenes in memory (in each loader process; reading a scene costs a few
    ms against a step of seconds, so this only matters for slow disks)."""
    model: ModelConfig = field(default_factory=ModelConfig)
    loss: LossWeights = field(default_factory=LossWeights)
    augment: AugmentConfig = field(default_factory=AugmentConfig)

    def to_dict(self) -> dict[str, Any]:
        data = asdict(self)
        data["data"] = str(self.data)
        data["out"] = str(self.out)
        data["resume"] = None if self.resume is None else str(self.resume)
        data["init"] = None if self.init is None else str(self.init)
        data["heads"] = list(self.heads)
        data["model"] = self.model.to_dict()
        data["augment"]["scale_range"] = list(self.augment.scale_range)
        return data


@dataclass(frozen=True)
class TrainResult:
    """What a run produced."""

    best_path: Path
    last_path: Path
    log_path: Path
    epochs_run: int
    best_metrics: dict[str, float]
    history: list[dict[str, Any]]
    parameters: int
    seconds: float


def last_checkpoint_path(out: Path) -> Path:
    return out.with_name(out.stem + ".last.pt")


def log_path(out: Path) -> Path:
    return out.with_name(out.stem + ".log.json")


@dataclass
class _Dist:
    rank: int = 0
    world: int = 1
    local_rank: int = 0
    owned: bool = False  # this process group was started here (and is destroyed here)

    @property
    def main(self) -> bool:
        return self.rank == 0


def _setup_distributed(device_type: str) -> _Dist:
    import torch.distributed as dist

    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return _Dist()
    owned = not dist.is_initialized()
    if owned:
        dist.init_process_group(backend="nccl" if device_type == "cuda" else "gloo")
    local = int(os.environ.get("LOCAL_RANK", "0"))
    return _Dist(dist.get_rank(), dist.get_world_size(), local, owned)


def _resolve_device(name: str, dist_info: _Dist) -> Any:
    import torch

    name = name.strip().lower()
    if name == "auto":
        name = "cuda" if torch.cuda.is_available() else "cpu"
    if name.startswith("cuda"):
        if not torch.cuda.is_available():
            raise UsageError("--device cuda: no CUDA device is available (valid: cpu, auto)")
        if name == "cuda" and dist_info.world > 1:
            name = f"cuda:{dist_info.local_rank}"
        torch.cuda.set_device(torch.device(name))
        return torch.device(name)
    if name != "cpu":
        raise UsageError(f"--device: unknown value {name!r} (valid: cpu, cuda, auto)")
    return torch.device("cpu")


def _lr_lambda(step: int, total: int, warmup: int, time_share: Any = None) -> float:
    """Warm-up then cosine decay to 5 %, by steps; with ``time_share()`` (the share of a wall
    budget spent) the warm-up ends by 5 % of the budget at the latest and the decay follows
    the budget where that is ahead of the steps."""
    share = None if time_share is None else float(time_share())
    if step < warmup and (share is None or share < 0.05):
        ramp = (step + 1) / warmup
        return ramp if share is None else max(ramp, share / 0.05)
    progress_ = max(0.0, (step - warmup) / max(1, total - warmup))
    if share is not None:
        progress_ = max(progress_, (share - 0.05) / 0.95)
    return 0.05 + 0.95 * 0.5 * (1.0 + math.cos(math.pi * min(1.0, progress_)))


def _loader(
    dataset: Any,
    config: TrainConfig,
    shuffle: bool,
    dist_info: _Dist,
    epoch_seed: int,
    with_pyramid: bool = True,
):
    import torch
    from torch.utils.data import DataLoader, DistributedSampler

    from yoeo_robot.perception.dataset import collate_samples

    sampler = None
    if dist_info.world > 1:
        sampler = DistributedSampler(
            dataset, dist_info.world, dist_info.rank, shuffle=shuffle, seed=config.seed
        )
    collate = partial(
        collate_samples,
        k=config.model.k,
        ratios=config.model.ratios,
        use_colors=config.model.use_colors,
        seed=None,
        with_pyramid=with_pyramid,
    )
    generator = torch.Generator().manual_seed(epoch_seed)
    return DataLoader(
        dataset,
        batch_size=config.batch,
        shuffle=shuffle and sampler is None,
        sampler=sampler,
        num_workers=config.workers,
        collate_fn=collate,
        drop_last=False,
        generator=generator,
        persistent_workers=False,
    )


def _set_trainable(model: Any, heads: tuple[str, ...]) -> None:
    for head in HEADS:
        for module in model.head_modules(head):
            for p in module.parameters():
                p.requires_grad_(head in heads)


def _freeze_bn_of_untrained(model: Any, heads: tuple[str, ...]) -> None:
    for head in HEADS:
        if head not in heads:
            for module in model.head_modules(head):
                module.eval()


def train(config: TrainConfig, show_progress: bool = True) -> TrainResult:
    """Train (or resume) a YOEO network; returns the files written and the curve."""
    import torch
    from torch.nn.parallel import DistributedDataParallel

    from yoeo_robot.perception.checkpoint import (
        build_model,
        load_checkpoint,
        make_checkpoint,
        save_checkpoint,
    )
    from yoeo_robot.perception.dataset import SceneDataset, split_scene_files, summarize_scenes
    from yoeo_robot.perception.model import YoeoNet, count_parameters
    from yoeo_robot.perception.neighbors import min_points
    from yoeo_robot.training.validation import evaluate

    run_start = time.perf_counter()
    if config.amp not in AMP_MODES:
        raise UsageError(f"--amp: unknown value {config.amp!r} (valid: {', '.join(AMP_MODES)})")
    if config.max_minutes is not None and not (
        math.isfinite(config.max_minutes) and config.max_minutes > 0
    ):
        raise UsageError(f"--max-minutes must be a number > 0, got {config.max_minutes}")
    deadline = None if config.max_minutes is None else run_start + 60.0 * config.max_minutes
    need = min_points(config.model.k, config.model.ratios)
    if config.points < need:
        raise UsageError(f"--points: {config.points} is too few (at least {need})")
    if config.batch < 1 or config.epochs < 1:
        raise UsageError("--batch and --epochs must be at least 1")
    wanted_type = "cuda" if config.device.startswith("cuda") else config.device
    if config.device == "auto":
        wanted_type = "cuda" if torch.cuda.is_available() else "cpu"
    dist_info = _setup_distributed(wanted_type)
    device = _resolve_device(config.device, dist_info)
    torch.manual_seed(config.seed + dist_info.rank)
    if config.amp != "off" and device.type != "cuda":
        raise UsageError(
            f"--amp {config.amp}: mixed precision needs a CUDA device (--device cuda); "
            f"on {device.type} train with --amp off (float32)"
        )
    amp = config.amp != "off"
    amp_dtype = torch.float16 if config.amp == "fp16" else torch.bfloat16
    scaler = torch.amp.GradScaler("cuda", enabled=config.amp == "fp16")
    if config.neighbours not in ("auto", "loader", "device"):
        raise UsageError(
            f"neighbours: unknown value {config.neighbours!r} (valid: auto, loader, device)"
        )
    on_device = config.neighbours == "device" or (
        config.neighbours == "auto" and device.type == "cuda"
    )

    train_files, val_files = split_scene_files(config.data, config.val_fraction, config.seed)
    data_summary = {
        "root": str(config.data),
        "train": summarize_scenes(train_files),
        "val": summarize_scenes(val_files),
    }
    train_set = SceneDataset(
        train_files,
        config.points,
        config.augment,
        config.background_fraction,
        config.seed,
        config.cache,
    )
    val_set = SceneDataset(
        val_files or train_files,
        config.points,
        AugmentConfig(enabled=False),
        config.background_fraction,
        config.seed + 1,
        config.cache,
    )

    history: list[dict[str, Any]] = []
    start_epoch = 0
    best_loss = math.inf
    best_metrics: dict[str, float] = {}
    resume_ckpt = None
    if config.resume is not None and config.init is not None:
        raise UsageError("give --resume (continue a run) or --init (fine-tune), not both")
    if config.resume is not None:
        resume_ckpt = load_checkpoint(config.resume)
        if "optimizer" not in resume_ckpt:
            raise InputError(
                "has no optimiser state; resume from the .last.pt file",
                path=config.resume,
                key="optimizer",
            )
        if list(resume_ckpt["heads"]) != list(config.heads):
            trained = ",".join(resume_ckpt["heads"])
            raise UsageError(
                f"--resume: {config.resume} trained the heads {trained}; "
                f"resume it with --heads {trained}"
            )
        model = build_model(resume_ckpt, config.resume)
        config = replace(config, model=model.config)
        start_epoch = int(resume_ckpt["epoch"])
        history = list(resume_ckpt.get("history", []))
        best_loss = float(resume_ckpt.get("best_val_loss", math.inf))
        best_metrics = dict(resume_ckpt.get("best_metrics", {}))
    elif config.init is not None:
        model = build_model(load_checkpoint(config.init), config.init)
        config = replace(config, model=model.config)
    else:
        model = YoeoNet(config.model)
    model.to(device)
    _set_trainable(model, config.heads)
    params = [p for p in model.parameters() if p.requires_grad]
    optimizer = torch.optim.AdamW(params, lr=config.lr, weight_decay=config.weight_decay)
    steps_per_epoch = math.ceil(len(train_set) / (config.batch * dist_info.world))
    if config.max_steps_per_epoch:
        steps_per_epoch = min(steps_per_epoch, config.max_steps_per_epoch)
    total_steps = steps_per_epoch * config.epochs
    warmup = max(1, min(200, total_steps // 20))
    time_share = None
    if deadline is not None:
        budget_s = deadline - run_start

        def time_share() -> float:
            return (time.perf_counter() - run_start) / budget_s

    scheduler = torch.optim.lr_scheduler.LambdaLR(
        optimizer, partial(_lr_lambda, total=total_steps, warmup=warmup, time_share=time_share)
    )
    if resume_ckpt is not None:
        optimizer.load_state_dict(resume_ckpt["optimizer"])
        scheduler.load_state_dict(resume_ckpt["scheduler"])

    net: Any = model
    if dist_info.world > 1:
        net = DistributedDataParallel(
            model, device_ids=[device.index] if device.type == "cuda" else None
        )
    out = Path(config.out)
    last_path = last_checkpoint_path(out)
    curve_path = log_path(out)
    n_params = count_parameters(model)
    if dist_info.main:
        console.print(
            f"training {n_params / 1e6:.2f}M parameters on {device} x{dist_info.world}, "
            f"heads {', '.join(config.heads)}: {len(train_files)} train / {len(val_files)} val "
            f"scenes, {config.points} points, batch {config.batch}, {config.epochs} epochs"
        )
        if not val_files:
            console.print("[yellow]no validation scenes: metrics are on the training scenes")
    started = time.perf_counter()
    from yoeo_robot.perception.losses import yoeo_loss

    epoch = start_epoch
    stopped_by_budget = False
    val_seconds: float | None = None
    for epoch in range(start_epoch, config.epochs):
        train_set.set_epoch(epoch)
        loader = _loader(
            train_set, config, True, dist_info, config.seed * 1000 + epoch, not on_device
        )
        if loader.sampler is not None and hasattr(loader.sampler, "set_epoch"):
            loader.sampler.set_epoch(epoch)
        net.train()
        _freeze_bn_of_untrained(model, config.heads)
        sums: dict[str, float] = {}
        steps = 0
        epoch_start = time.perf_counter()
        first_step_done = epoch_start
        with progress(transient=True) as bar:
            task = bar.add_task(
                f"epoch {epoch + 1}/{config.epochs}",
                total=steps_per_epoch,
                visible=show_progress and dist_info.main,
            )
            for batch in loader:
                if steps >= steps_per_epoch:
                    break
                if deadline is not None and steps > 0:
                    # the mean step after the first (which carries the loader's start)
                    now = time.perf_counter()
                    if steps == 1:
                        step_s = now - epoch_start
                    else:
                        step_s = (now - first_step_done) / (steps - 1)
                    # keep time to validate and save: the last validation's time, or a
                    # guess from the training steps before the first one
                    reserve = val_seconds
                    if reserve is None:
                        reserve = 0.5 * step_s * math.ceil(len(val_set) / config.batch)
                        reserve += min(5.0, 0.05 * (deadline - run_start))
                    late = time.perf_counter() + step_s + reserve >= deadline
                    if _any_rank(late, dist_info, device):
                        stopped_by_budget = True
                        break
                batch = batch.to(device).with_device_pyramid(config.model.k, config.model.ratios)
                with torch.autocast(device.type, dtype=amp_dtype, enabled=amp):
                    output = net(
                        batch.features,
                        batch.pyramid.xyz,
                        batch.pyramid.neighbors,
                        batch.pyramid.pool,
                        batch.pyramid.up,
                        batch.semantic,
                    )
                terms = yoeo_loss(
                    output,
                    batch.semantic,
                    batch.offsets,
                    batch.npcs,
                    batch.instance,
                    config.loss,
                    config.heads,
                )
                optimizer.zero_grad(set_to_none=True)
                scaler.scale(terms["total"]).backward()
                scaler.unscale_(optimizer)
                torch.nn.utils.clip_grad_norm_(params, 10.0)
                scaler.step(optimizer)
                scaler.update()
                scheduler.step()
                for key, value in terms.items():
                    sums[key] = sums.get(key, 0.0) + float(value.detach())
                steps += 1
                if steps == 1:
                    first_step_done = time.perf_counter()
                bar.update(
                    task,
                    advance=1,
                    description=f"epoch {epoch + 1} loss {sums['total'] / steps:.3f}",
                )
        train_seconds = time.perf_counter() - epoch_start
        val_start = time.perf_counter()
        val_loader = _loader(val_set, config, False, dist_info, config.seed, not on_device)
        metrics = evaluate(net, val_loader, device, config.heads, config.loss, amp)
        val_seconds = time.perf_counter() - val_start
        if deadline is not None and not stopped_by_budget:
            # stop now when one more step, its validation and the saving would not fit
            step_s = train_seconds / max(steps, 1)
            late = time.perf_counter() + step_s + 1.5 * val_seconds >= deadline
            stopped_by_budget = _any_rank(late, dist_info, device)
        entry: dict[str, Any] = {
            "epoch": epoch + 1,
            "steps": steps,
            "lr": float(scheduler.get_last_lr()[0]),
            "train_seconds": round(train_seconds, 2),
            **{f"train_loss_{k}": v / max(steps, 1) for k, v in sums.items()},
            **{f"val_{k}": v for k, v in metrics.items()},
        }
        if stopped_by_budget:
            entry["stopped_by_budget"] = True
        history.append(entry)
        val_loss = metrics.get("loss_total", math.inf)
        improved = val_loss < best_loss
        if improved:
            best_loss = val_loss
            best_metrics = dict(metrics)
        if dist_info.main:
            common = {
                "heads": config.heads,
                "num_points": config.points,
                "train": config.to_dict(),
                "data": data_summary,
                "epoch": epoch + 1,
                "history": history,
            }
            if improved:
                save_checkpoint(out, make_checkpoint(model, metrics=metrics, **common))
            last = make_checkpoint(
                model,
                metrics=metrics,
                optimizer=optimizer.state_dict(),
                scheduler=scheduler.state_dict(),
                **common,
            )
            last["best_val_loss"] = best_loss
            last["best_metrics"] = best_metrics
            save_checkpoint(last_path, last)
            _write_log(
                curve_path, config, n_params, history, best_metrics, data_summary, dist_info.world
            )
            console.print(_epoch_line(entry, improved))
        if stopped_by_budget:
            if dist_info.main:
                console.print(
                    f"stopped after epoch {epoch + 1}: the {config.max_minutes:g} min wall "
                    "budget is spent (checkpoints saved)"
                )
            break
    seconds = time.perf_counter() - started
    if dist_info.world > 1:
        import torch.distributed as dist

        dist.barrier()
        if dist_info.owned:
            # left to the interpreter's exit, the gloo group's threads were sometimes torn
            # down while joinable ("terminate called without an active exception", SIGABRT)
            dist.destroy_process_group()
    return TrainResult(
        best_path=out,
        last_path=last_path,
        log_path=curve_path,
        epochs_run=max(0, epoch + 1 - start_epoch) if config.epochs > start_epoch else 0,
        best_metrics=best_metrics,
        history=history,
        parameters=n_params,
        seconds=seconds,
    )


def _any_rank(flag: bool, dist_info: _Dist, device: Any) -> bool:
    """``flag`` of this process, or True on every rank when any rank's is (under DDP all
    ranks must stop at the same step)."""
    if dist_info.world <= 1:
        return flag
    import torch
    import torch.distributed as dist

    value = torch.tensor([float(flag)], device=device)
    dist.all_reduce(value, op=dist.ReduceOp.MAX)
    return bool(value.item() > 0)


def _epoch_line(entry: dict[str, Any], improved: bool) -> str:
    parts = [f"epoch {entry['epoch']}", f"loss {entry.get('train_loss_total', float('nan')):.4f}"]
    for key, label, fmt in (
        ("val_loss_total", "val loss", "{:.4f}"),
        ("val_sem_miou", "mIoU", "{:.3f}"),
        ("val_offset_err_m", "offset err", "{:.4f} m"),
        ("val_npcs_err", "NPCS err", "{:.4f}"),
    ):
        if key in entry:
            parts.append(f"{label} {fmt.format(entry[key])}")
    parts.append(f"{entry['train_seconds']:.0f} s")
    return ", ".join(parts) + (" [green](best)[/green]" if improved else "")


def _write_log(
    path: Path,
    config: TrainConfig,
    n_params: int,
    history: list[dict[str, Any]],
    best: dict[str, float],
    data_summary: dict[str, Any],
    world_size: int,
) -> None:
    payload = {
        "config": config.to_dict(),
        "parameters": n_params,
        "world_size": world_size,
        "data": data_summary,
        "best_metrics": best,
        "history": history,
    }
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(payload, indent=2))
    os.replace(tmp, path)
