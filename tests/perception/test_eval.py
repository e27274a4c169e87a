"""``evaluate`` over scene files with predictors built from the ground truth, and the CLI."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from yoeo_robot.console import emit_json
from yoeo_robot.errors import InputError, RuntimeFailure
from yoeo_robot.geometry import rotation_about
from yoeo_robot.parts import JOINT_PRIORS, PartClass, PartEstimate
from yoeo_robot.perception.metrics import ScenePrediction, evaluate
from yoeo_robot.perception.postprocess import PostprocessConfig, run_postprocess
from yoeo_robot.scene import Scene, find_scene_files, write_scene

CLASSES = (
    int(PartClass.slider_drawer),
    int(PartClass.hinge_door),
    int(PartClass.line_fixed_handle),
    int(PartClass.hinge_knob),
)
SIZES = {
    int(PartClass.slider_drawer): (0.4, 0.15, 0.3),
    int(PartClass.hinge_door): (0.5, 0.4, 0.02),
    int(PartClass.line_fixed_handle): (0.15, 0.02, 0.03),
    int(PartClass.hinge_knob): (0.04, 0.04, 0.03),
}


def make_scene(rng: np.random.Generator, hidden: bool = False) -> Scene:
    """Four parts facing the camera (points on their +z and +y faces), table points around.

    With ``hidden``, a fifth part is annotated but has no visible point.
    """
    pts, sem, inst, npcs = [], [], [], []
    Rs, ts = [], []
    classes = list(CLASSES) + ([int(PartClass.hinge_lid)] if hidden else [])
    for k, cls in enumerate(classes):
        size = np.array(SIZES.get(cls, (0.3, 0.3, 0.02)))
        R = rotation_about(rng.normal(size=3), 0.4) @ np.diag([1.0, -1.0, -1.0])
        t = np.array([-0.6 + 0.4 * k, rng.uniform(-0.1, 0.1), rng.uniform(0.9, 1.2)])
        Rs.append(R)
        ts.append(t)
        if cls == PartClass.hinge_lid:
            continue
        n = 40 if cls == PartClass.hinge_knob else 150
        local = (rng.random((n, 3)) - 0.5) * size
        axis = np.where(rng.random(n) < 0.7, 2, 1)
        local[np.arange(n), axis] = size[axis] / 2
        pts.append(local @ R.T + t)
        npcs.append(local / np.linalg.norm(size))
        sem.append(np.full(n, cls))
        inst.append(np.full(n, k))
    table = np.column_stack(
        [rng.uniform(-1, 1, 200), np.full(200, 0.3), rng.uniform(0.8, 1.6, 200)]
    )
    pts.append(table)
    npcs.append(np.zeros((200, 3)))
    sem.append(np.zeros(200, int))
    inst.append(np.full(200, -1))
    k = len(classes)
    sizes = np.array([SIZES.get(c, (0.3, 0.3, 0.02)) for c in classes])
    R = np.stack(Rs)
    t = np.stack(ts)
    joint_type = np.array([int(JOINT_PRIORS[c].joint_type) for c in classes], np.int8)
    axis = np.zeros((k, 3))
    origin = np.zeros((k, 3))
    for j, c in enumerate(classes):
        prior = JOINT_PRIORS[c]
        if joint_type[j]:
            axis[j] = R[j] @ np.array(prior.axis)
            origin[j] = R[j] @ (np.array(prior.origin_extent) * sizes[j]) + t[j]
    n_all = sum(len(p) for p in pts)
    object_mask = np.ones(n_all, bool)
    object_mask[-200:] = False
    return Scene(
        points=np.concatenate(pts).astype(np.float32),
        semantic=np.concatenate(sem).astype(np.int16),
        instance=np.concatenate(inst).astype(np.int16),
        npcs=np.concatenate(npcs).astype(np.float32),
        part_class=np.array(classes, np.int16),
        part_R=R.astype(np.float32),
        part_t=t.astype(np.float32),
        part_scale=np.linalg.norm(sizes, axis=1).astype(np.float32),
        part_size=sizes.astype(np.float32),
        joint_type=joint_type,
        joint_origin=origin.astype(np.float32),
        joint_axis=axis.astype(np.float32),
        joint_state=np.zeros(k, np.float32),
        meta={"generator": "tests.perception.test_eval"},
        object_mask=object_mask,
    )


@pytest.fixture
def scene_dir(tmp_path, rng) -> Path:
    root = tmp_path / "scenes"
    write_scene(root / "a" / "000.npz", make_scene(rng))
    write_scene(root / "a" / "001.npz", make_scene(rng, hidden=True))
    write_scene(root / "b" / "002.npz", make_scene(rng))
    return root


def gt_prediction(scene: Scene, rotate_deg: float = 0.0) -> ScenePrediction:
    """Parts read from the ground truth, each turned ``rotate_deg`` about its own x axis."""
    assert scene.object_mask is None or scene.object_mask.all()
    turn = rotation_about([1, 0, 0], np.radians(rotate_deg))
    parts = []
    for k in np.unique(scene.instance[scene.instance >= 0]):
        parts.append(
            PartEstimate(
                class_id=int(scene.part_class[k]),
                score=1.0,
                R=scene.part_R[k].astype(float) @ turn,
                t=scene.part_t[k].astype(float),
                scale=float(scene.part_scale[k]),
                extents=scene.part_size[k].astype(float),
            ).with_prior_joint()
        )
    return ScenePrediction(parts=parts, sem_label=scene.semantic.copy())


def test_perfect_predictor_scores_100_percent_and_zero_errors(scene_dir):
    files = find_scene_files(scene_dir)
    assert len(files) == 3
    seen = []
    report = evaluate(files, lambda s: (seen.append(s.num_points), gt_prediction(s))[1])
    assert seen == [490, 490, 490]  # table points (outside object_mask) never reach it
    o = report.summary["overall"]
    assert o["n_scenes"] == 3 and o["n_gt"] == 12 and o["n_matched"] == 12
    for key in ("miou", "a5", "a10", "recall", "precision", "seg_miou"):
        assert o[key] == pytest.approx(100.0, abs=1e-3), key
    for key in ("R_e_deg", "T_e_m", "S_e_m", "axis_err_deg", "axis_dist_m"):
        assert o[key] == pytest.approx(0.0, abs=1e-3), key
    assert set(report.summary["per_class"]) == {
        "slider_drawer",
        "hinge_door",
        "line_fixed_handle",
        "hinge_knob",
    }
    assert report.skipped == []


def test_perturbed_predictor(scene_dir):
    report = evaluate(find_scene_files(scene_dir), lambda s: gt_prediction(s, rotate_deg=7.0))
    o = report.summary["overall"]
    # x-turns: a full 7 deg for every class, including the zinf knob whose z axis tilts
    assert o["R_e_deg"] == pytest.approx(7.0, abs=1e-3)
    assert o["a5"] == 0.0 and o["a10"] == 100.0
    assert o["T_e_m"] == pytest.approx(0.0, abs=1e-6)
    assert o["miou"] < 100.0


def test_flip_rates_and_their_table(scene_dir):
    from rich.console import Console

    from yoeo_robot.cli.eval import metrics_tables

    upright = evaluate(find_scene_files(scene_dir), gt_prediction).summary
    assert upright["overall"]["face_flip"] == 0.0 and upright["overall"]["edge_flip"] == 0.0
    # turned 180 deg about x: every box is the same, every door's and drawer's face reversed
    report = evaluate(find_scene_files(scene_dir), lambda s: gt_prediction(s, 180.0))
    s = report.summary
    assert s["overall"]["n_matched"] == 12
    for name in ("hinge_door", "slider_drawer"):
        assert s["per_class"][name]["face_flip"] == pytest.approx(100.0)
        assert s["per_class"][name]["edge_flip"] is None
    assert s["per_class"]["line_fixed_handle"]["face_flip"] is None
    assert s["overall"]["face_flip"] == pytest.approx(100.0)
    tables = metrics_tables(s, "3 scene(s)")
    console = Console(width=80, record=True)
    console.print(tables[-1])
    text = console.export_text()
    assert "face flip %" in text and "edge flip %" in text
    rows = {line.split()[0]: line.split()[1:] for line in text.splitlines() if line.strip()}
    assert rows["hinge_door"] == ["3", "100.0", "-"]
    assert rows["overall"] == ["6", "100.0", "-"]  # the doors' and the drawers' matches
    assert "line_fixed_handle" not in rows and "hinge_knob" not in rows


def test_postprocess_on_ground_truth_outputs_through_evaluate(scene_dir):
    def predict(scene: Scene) -> ScenePrediction:
        part = scene.instance >= 0
        offsets = np.zeros((scene.num_points, 3))
        offsets[part] = scene.part_t[scene.instance[part]] - scene.points[part]
        result = run_postprocess(
            scene.points,
            scene.semantic,
            np.ones(scene.num_points),
            offsets,
            scene.npcs,
            PostprocessConfig(drawer_depth_ratio=None),  # no prior on drawers' depth: exact
        )
        return ScenePrediction(parts=result.parts, sem_label=scene.semantic)

    o = evaluate(find_scene_files(scene_dir), predict).summary["overall"]
    assert o["n_matched"] == o["n_gt"] == 12
    assert o["a5"] == 100.0 and o["R_e_deg"] < 0.05 and o["T_e_m"] < 1e-4


def test_bad_files_are_skipped_and_listed(scene_dir, tmp_path):
    (scene_dir / "broken.npz").write_bytes(b"not a zip")
    arrays = dict(np.load(scene_dir / "a" / "000.npz"))
    del arrays["npcs"]
    np.savez(scene_dir / "b" / "no_npcs.npz", **arrays)
    report = evaluate(find_scene_files(scene_dir), gt_prediction)
    assert len(report.evaluated) == 3
    errors = {Path(s.path).name: s.error for s in report.skipped}
    assert set(errors) == {"broken.npz", "no_npcs.npz"}
    assert "npcs: required key is missing" in errors["no_npcs.npz"]
    assert "broken.npz" in errors["broken.npz"]
    payload = report.to_dict()
    assert {"overall", "per_class", "files"} <= set(payload)
    assert len(payload["files"]["skipped"]) == 2

    only_bad = tmp_path / "bad"
    only_bad.mkdir()
    (only_bad / "x.npz").write_bytes(b"junk")
    with pytest.raises(InputError, match="none of the 1 scene file"):
        evaluate(find_scene_files(only_bad), gt_prediction)
    with pytest.raises(InputError, match="no scene files"):
        evaluate([], gt_prediction)


def test_limit_and_predictor_contract(scene_dir):
    files = find_scene_files(scene_dir)
    report = evaluate(files, gt_prediction, limit=2)
    assert report.evaluated == files[:2]

    def short_labels(scene: Scene) -> ScenePrediction:
        return ScenePrediction(parts=[], sem_label=np.zeros(3, int))

    with pytest.raises(RuntimeFailure, match="3,"):
        evaluate(files, short_labels)


def test_summary_is_one_json_object(scene_dir, capsys):
    report = evaluate(find_scene_files(scene_dir), lambda s: gt_prediction(s, 3.0))
    emit_json(report.to_dict())
    lines = [ln for ln in capsys.readouterr().out.splitlines() if ln.strip()]
    assert len(lines) == 1
    data = json.loads(lines[0])
    assert data["overall"]["a5"] == pytest.approx(100.0)
    assert data["per_class"]["hinge_door"]["n_gt"] == 3


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "yoeo_robot.cli.app", *args],
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_cli_eval_input_errors(tmp_path):
    missing = run_cli("eval", "--data", str(tmp_path / "nowhere"))
    assert missing.returncode == 3
    assert "no such file or folder" in missing.stderr
    empty = run_cli("eval", "--data", str(tmp_path))
    assert empty.returncode == 3
    assert "no scene files" in empty.stderr
    assert "Traceback" not in empty.stderr


def test_cli_eval_runs_the_estimator_and_lists_skipped_files(scene_dir, tmp_path):
    import torch

    from yoeo_robot.perception.checkpoint import make_checkpoint, save_checkpoint
    from yoeo_robot.perception.model import HEADS, ModelConfig, YoeoNet

    torch.manual_seed(0)
    model = YoeoNet(ModelConfig(d_out=(8, 16, 32, 64)))
    ckpt = save_checkpoint(
        tmp_path / "tiny.pt", make_checkpoint(model, heads=tuple(HEADS), num_points=1024)
    )
    (scene_dir / "broken.npz").write_bytes(b"junk")
    result = run_cli("eval", "--data", str(scene_dir), "--model", str(ckpt), "--json")
    assert result.returncode == 0, result.stderr
    lines = [ln for ln in result.stdout.splitlines() if ln.strip()]
    assert len(lines) == 1
    data = json.loads(lines[0])
    assert data["overall"]["n_scenes"] == 3 and data["overall"]["n_gt"] == 12
    assert data["files"]["evaluated"] == 3
    assert [Path(s["path"]).name for s in data["files"]["skipped"]] == ["broken.npz"]
    assert "pose" in result.stderr and "skipped:" in result.stderr
