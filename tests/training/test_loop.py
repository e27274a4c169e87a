"""The training loop: files, learning curve, resume, head selection, DDP on 2 gloo ranks."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from yoeo_robot.errors import UsageError
from yoeo_robot.perception.boxscene import make_box_scene
from yoeo_robot.perception.checkpoint import build_model, load_checkpoint
from yoeo_robot.perception.model import ModelConfig
from yoeo_robot.scene import write_scene
from yoeo_robot.training.loop import (
    TrainConfig,
    last_checkpoint_path,
    log_path,
    parse_heads,
    parse_loss_weights,
    train,
)

TINY = ModelConfig(d_out=(8, 16, 32, 64), head_hidden=16, npcs_hidden=16)


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("scenes")
    rng = np.random.default_rng(4)
    for split, n in (("train", 4), ("val", 1)):
        for i in range(n):
            write_scene(root / split / f"s{i}.npz", make_box_scene(rng, 1200, 100))
    return root


def _config(data_dir: Path, out: Path, **kw) -> TrainConfig:
    base = {
        "data": data_dir,
        "out": out,
        "epochs": 2,
        "batch": 2,
        "points": 1024,
        "device": "cpu",
        "workers": 0,
        "model": TINY,
    }
    base.update(kw)
    return TrainConfig(**base)


def test_parse_loss_weights():
    weights = parse_loss_weights("npcs=0.5, semantic=2")
    assert (weights.semantic, weights.offset, weights.npcs) == (2.0, 1.0, 0.5)
    assert parse_loss_weights("") == parse_loss_weights("semantic=1")
    assert parse_loss_weights("").class_weights == ()
    per_class = parse_loss_weights("slider_button=4, background=0.5, npcs=0.5")
    assert per_class.npcs == 0.5
    assert per_class.class_weights == (0.5, 1, 1, 4, 1, 1, 1, 1, 1, 1)
    with pytest.raises(UsageError, match="unknown loss or class 'button'"):
        parse_loss_weights("button=4")
    with pytest.raises(UsageError, match="valid: semantic, offset, npcs"):
        parse_loss_weights("pose=1")
    with pytest.raises(UsageError, match="needs a number"):
        parse_loss_weights("npcs=lots")


def test_parse_heads():
    assert parse_heads("joint") == ("semantic", "offset", "npcs")
    assert parse_heads("pose") == ("offset", "npcs")
    assert parse_heads("npcs,semantic") == ("semantic", "npcs")
    with pytest.raises(UsageError, match="valid: joint"):
        parse_heads("everything")


def test_train_writes_checkpoints_and_curve_then_resumes(data_dir, tmp_path):
    out = tmp_path / "model.pt"
    result = train(_config(data_dir, out), show_progress=False)
    assert out.is_file() and last_checkpoint_path(out).is_file()
    curve = json.loads(log_path(out).read_text())
    assert [e["epoch"] for e in curve["history"]] == [1, 2]
    entry = curve["history"][-1]
    for key in ("val_sem_miou", "val_offset_err_m", "val_npcs_err", "train_loss_total"):
        assert np.isfinite(entry[key])
    assert curve["data"]["train"]["files"] == 4 and curve["data"]["val"]["files"] == 1
    assert result.parameters == sum(
        p.numel() for p in build_model(load_checkpoint(out)).parameters()
    )

    # the checkpoint loads with weights_only=True and rebuilds the same network
    raw = torch.load(out, weights_only=True)
    assert raw["heads"] == ["semantic", "offset", "npcs"]
    assert raw["model_config"]["d_out"] == [8, 16, 32, 64]
    assert raw["class_table"]["5"] == "slider_drawer"
    model = build_model(raw)
    for key, value in model.state_dict().items():
        assert torch.equal(value, raw["state_dict"][key])

    resumed = train(
        _config(data_dir, out, epochs=3, resume=last_checkpoint_path(out)), show_progress=False
    )
    assert [e["epoch"] for e in resumed.history] == [1, 2, 3]
    assert resumed.epochs_run == 1


def test_init_fine_tunes_from_a_checkpoint(data_dir, tmp_path):
    base = tmp_path / "base.pt"
    train(_config(data_dir, base, epochs=1, lr=1e-2), show_progress=False)
    start = load_checkpoint(base)["state_dict"]
    tuned = tmp_path / "tuned.pt"
    # a different config is ignored: the network is the checkpoint's
    other = ModelConfig(d_out=(16, 32, 64, 128))
    result = train(
        _config(data_dir, tuned, epochs=1, init=base, model=other, lr=1e-3), show_progress=False
    )
    assert [e["epoch"] for e in result.history] == [1]  # a fresh curve
    ckpt = load_checkpoint(tuned)
    assert ckpt["model_config"]["d_out"] == [8, 16, 32, 64]
    assert ckpt["train"]["init"] == str(base)
    moved = [
        k for k in start if "running" not in k and not torch.equal(start[k], ckpt["state_dict"][k])
    ]
    assert moved, "fine-tuning changed no weight"
    with pytest.raises(UsageError, match="not both"):
        train(_config(data_dir, tuned, init=base, resume=last_checkpoint_path(base)))


def test_single_head_training_freezes_the_others(data_dir, tmp_path):
    out = tmp_path / "sem.pt"
    torch.manual_seed(0)
    # neighbour indices built in the loop (cdist + topk, the GPU path) instead of the loader
    config = _config(data_dir, out, epochs=1, heads=("semantic",), seed=5, neighbours="device")
    train(config, show_progress=False)
    ckpt = load_checkpoint(out)
    assert ckpt["heads"] == ["semantic"]
    assert "sem_miou" in ckpt["metrics"] and "npcs_err" not in ckpt["metrics"]
    # same seed, same initial weights: the untrained heads are still at their start values
    torch.manual_seed(5)
    from yoeo_robot.perception.model import YoeoNet

    fresh = YoeoNet(TINY).state_dict()
    trained = ckpt["state_dict"]
    for key in trained:
        if key.startswith(("npcs_head.", "offset_head.")) and "running" not in key:
            assert torch.equal(trained[key], fresh[key]), key
    assert not torch.equal(trained["semantic_head.3.weight"], fresh["semantic_head.3.weight"])


def test_ddp_two_gloo_ranks(data_dir, tmp_path):
    out = tmp_path / "ddp.pt"
    env = dict(os.environ, OMP_NUM_THREADS="1", CI="1")
    cmd = [
        sys.executable,
        "-m",
        "torch.distributed.run",
        "--standalone",
        "--nproc_per_node=2",
        "-m",
        "yoeo_robot.cli.app",
        "train",
        "--data",
        str(data_dir),
        "--out",
        str(out),
        "--epochs",
        "1",
        "--batch",
        "1",
        "--points",
        "1024",
        "--device",
        "cpu",
        "--workers",
        "0",
        "--json",
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    lines = [line for line in proc.stdout.splitlines() if line.startswith("{")]
    assert len(lines) == 1, proc.stdout
    summary = json.loads(lines[0])
    assert summary["epochs_run"] == 1
    curve = json.loads(log_path(out).read_text())
    assert curve["world_size"] == 2
    # 4 training scenes, batch 1, 2 ranks: 2 steps per rank
    assert curve["history"][0]["steps"] == 2
    assert load_checkpoint(out)["epoch"] == 1
