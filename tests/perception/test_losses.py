"""Losses: focal, masked L1 offsets, NPCS bins minimised over the class's symmetry set."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from yoeo_robot.parts import PartClass, symmetry_rotations
from yoeo_robot.perception.losses import (
    LossWeights,
    focal_loss,
    offset_l1_loss,
    symmetric_npcs_loss,
    symmetry_candidates,
    yoeo_loss,
)
from yoeo_robot.perception.model import NetOutput


def _peaked_logits(npcs: torch.Tensor, bins: int = 100) -> torch.Tensor:
    """Logits confident in the bins of ``npcs`` (M,3)."""
    idx = ((npcs + 0.5) * bins).floor().clamp(0, bins - 1).long()
    logits = torch.zeros(len(npcs), 3, bins)
    logits.scatter_(-1, idx[..., None], 8.0)
    return logits


def _part_npcs(m: int = 200, seed: int = 0) -> torch.Tensor:
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-1, 1, size=(m, 3)) * np.array([0.3, 0.15, 0.05])
    return torch.as_tensor(pts, dtype=torch.float32)


def test_z180_flipped_target_gives_the_same_loss():
    npcs = _part_npcs()
    logits = _peaked_logits(npcs)
    flipped = npcs * torch.tensor([-1.0, -1.0, 1.0])
    inst = torch.zeros(len(npcs), dtype=torch.long)
    handle = torch.full((len(npcs),), int(PartClass.line_fixed_handle))
    a = symmetric_npcs_loss(logits, npcs, handle, inst)
    b = symmetric_npcs_loss(logits, flipped, handle, inst)
    assert float(a) == pytest.approx(float(b), abs=1e-5)
    # the same flip is an error for a class without symmetry
    drawer = torch.full((len(npcs),), int(PartClass.slider_drawer))
    c = symmetric_npcs_loss(logits, npcs, drawer, inst)
    d = symmetric_npcs_loss(logits, flipped, drawer, inst)
    assert float(c) == pytest.approx(float(a), abs=1e-5)
    assert float(d) > float(c) + 1.0


def test_continuous_symmetry_accepts_any_sampled_rotation():
    npcs = _part_npcs(seed=1) * torch.tensor([1.0, 2.0, 1.0])
    logits = _peaked_logits(npcs)
    knob = torch.full((len(npcs),), int(PartClass.hinge_knob))
    inst = torch.zeros(len(npcs), dtype=torch.long)
    base = float(symmetric_npcs_loss(logits, npcs, knob, inst))
    R = torch.as_tensor(symmetry_rotations(int(PartClass.hinge_knob), 12)[5], dtype=torch.float32)
    rotated = npcs @ R.T
    assert float(symmetric_npcs_loss(logits, rotated, knob, inst)) == pytest.approx(base, abs=1e-4)


def test_symmetry_is_chosen_per_instance_not_per_point():
    npcs = _part_npcs(seed=2)
    logits = _peaked_logits(npcs)
    handle = torch.full((len(npcs),), int(PartClass.hinge_handle))
    flipped = npcs.clone()
    flipped[: len(npcs) // 2, :2] *= -1  # half the points flipped: no single candidate fits
    one = torch.zeros(len(npcs), dtype=torch.long)
    two = (torch.arange(len(npcs)) < len(npcs) // 2).long()
    mixed = float(symmetric_npcs_loss(logits, flipped, handle, one))
    split = float(symmetric_npcs_loss(logits, flipped, handle, two))
    exact = float(symmetric_npcs_loss(logits, npcs, handle, one))
    assert split == pytest.approx(exact, abs=1e-5)
    assert mixed > exact + 1.0


def test_symmetry_candidates_table():
    cands = symmetry_candidates(12)
    assert cands.shape == (10, 12, 3, 3)
    np.testing.assert_allclose(cands[:, 0], np.tile(np.eye(3), (10, 1, 1)))
    assert (
        len({tuple(np.round(r, 6).ravel()) for r in cands[int(PartClass.line_fixed_handle)]}) == 2
    )
    assert len({tuple(np.round(r, 6).ravel()) for r in cands[int(PartClass.hinge_door)]}) == 1


def test_focal_loss_with_gamma_zero_is_cross_entropy():
    torch.manual_seed(0)
    logits = torch.randn(50, 10)
    target = torch.randint(0, 10, (50,))
    assert float(focal_loss(logits, target, 0.0)) == pytest.approx(
        float(F.cross_entropy(logits, target)), rel=1e-5
    )
    assert float(focal_loss(logits, target, 2.0)) < float(focal_loss(logits, target, 0.0))


def test_class_weights_scale_each_class_in_the_semantic_loss():
    torch.manual_seed(0)
    logits = torch.randn(2, 40, 10)
    target = torch.randint(0, 10, (2, 40))
    target[0, :5] = 3
    empty = torch.zeros(0, dtype=torch.long)
    out = NetOutput(logits, torch.zeros(2, 40, 3), torch.zeros(0, 3, 100), empty, empty)
    args = (target, torch.zeros(2, 40, 3), torch.zeros(2, 40, 3), torch.full((2, 40), -1))
    plain = yoeo_loss(out, *args, heads=("semantic",))["semantic"]
    weights = [1.0] * 10
    weights[3] = 5.0
    weighted = yoeo_loss(
        out, *args, LossWeights(class_weights=tuple(weights)), heads=("semantic",)
    )["semantic"]
    flat_logits, flat_target = logits.reshape(-1, 10), target.reshape(-1)
    per_point = focal_loss(flat_logits, flat_target, 2.0, torch.ones(10)) * len(flat_target)
    button = flat_target == 3
    extra = 4.0 * focal_loss(flat_logits[button], flat_target[button]) * int(button.sum())
    assert float(weighted) == pytest.approx(float((per_point + extra) / len(flat_target)))
    assert float(weighted) > float(plain)
    with pytest.raises(ValueError, match="expected 10"):
        LossWeights(class_weights=(1.0, 2.0))


def test_offset_loss_uses_part_points_only():
    pred = torch.zeros(1, 4, 3)
    target = torch.tensor([[[1.0, 0, 0], [0, 2.0, 0], [5.0, 5.0, 5.0], [0, 0, 0]]])
    mask = torch.tensor([[True, True, False, False]])
    assert float(offset_l1_loss(pred, target, mask)) == pytest.approx(1.5)
    assert float(offset_l1_loss(pred, target, torch.zeros_like(mask))) == 0.0
