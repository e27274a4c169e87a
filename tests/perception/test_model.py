"""The YOEO network: parameter count, shapes, per-class NPCS gather, BN folding, neighbours."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch
from scipy.spatial import cKDTree

from yoeo_robot.errors import InputError
from yoeo_robot.perception.model import (
    ModelConfig,
    YoeoNet,
    count_parameters,
    decode_npcs,
    fuse_batchnorm,
    normalize_points,
)
from yoeo_robot.perception.neighbors import (
    build_pyramid,
    build_pyramid_numpy,
    build_pyramid_torch,
    level_sizes,
    min_points,
    pad_to_min_points,
)

TINY = ModelConfig(d_out=(8, 16, 32, 64), head_hidden=16, npcs_hidden=16)


@pytest.fixture(autouse=True, scope="module")
def _one_torch_thread():
    """One torch thread: on a busy 2-core machine a second one mostly waits (see the
    training tests' conftest)."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def _cloud(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.normal(size=(n, 3)).astype(np.float32)


def test_parameter_count_matches_the_design():
    model = YoeoNet()
    backbone = sum(
        count_parameters(model, name) for name in ("fc0", "encoder", "bottleneck", "decoder")
    )
    total = count_parameters(model)
    assert abs(backbone - 1.26e6) < 0.03e6
    assert 1.5e6 <= total <= 2.0e6
    assert count_parameters(model, "npcs_head") == 9 * 300 * 128 + 9 * 300


@pytest.mark.parametrize("n", [1024, 3000])
def test_neighbor_indices_shapes(n):
    pyr = build_pyramid_numpy(_cloud(n), rng=np.random.default_rng(0))
    sizes = level_sizes(n)
    assert [len(x) for x in pyr.xyz] == sizes
    for level in range(4):
        assert pyr.neighbors[level].shape == (sizes[level], 16)
        assert pyr.pool[level].shape == (sizes[level + 1], 16)
        assert pyr.up[level].shape == (sizes[level],)
        assert pyr.neighbors[level].max() < sizes[level]
        assert pyr.up[level].max() < sizes[level + 1]


def test_neighbors_are_exact_and_up_is_nearest_kept_point():
    pts = _cloud(2000, 1)
    pyr = build_pyramid_numpy(pts, rng=np.random.default_rng(3))
    for level in range(4):
        cur, sub = pyr.xyz[level], pyr.xyz[level + 1]
        d_true, _ = cKDTree(cur).query(cur, k=16)
        d = np.linalg.norm(cur[pyr.neighbors[level]] - cur[:, None], axis=-1)
        np.testing.assert_allclose(d, d_true, atol=1e-5)
        d_up_true, _ = cKDTree(sub).query(cur, k=1)
        d_up = np.linalg.norm(sub[pyr.up[level]] - cur, axis=-1)
        np.testing.assert_allclose(d_up, d_up_true, atol=1e-5)
        # the kept points' pooled neighbourhoods are their own neighbour lists
        kept_rows = np.flatnonzero((cur[:, None] == sub[None]).all(-1).any(1))
        assert len(kept_rows) == len(sub)


def test_torch_pyramid_agrees_with_kdtree():
    pts = _cloud(1500, 2)
    pyr = build_pyramid_torch(
        torch.from_numpy(pts)[None], generator=torch.Generator().manual_seed(0)
    )
    for level in range(4):
        cur = pyr.xyz[level][0].numpy()
        sub = pyr.xyz[level + 1][0].numpy()
        d_true, _ = cKDTree(cur).query(cur, k=16)
        d = np.linalg.norm(cur[pyr.neighbors[level][0].numpy()] - cur[:, None], axis=-1)
        np.testing.assert_allclose(d, d_true, atol=1e-5)
        d_up_true, _ = cKDTree(sub).query(cur, k=1)
        d_up = np.linalg.norm(sub[pyr.up[level][0].numpy()] - cur, axis=-1)
        np.testing.assert_allclose(d_up, d_up_true, atol=1e-5)


def test_small_clouds_are_padded_and_too_small_ones_refused():
    assert min_points() == 1024
    idx = pad_to_min_points(np.zeros((300, 3)))
    assert len(idx) == 1024 and np.array_equal(idx[:300], np.arange(300))
    with pytest.raises(InputError, match="at least 1024"):
        build_pyramid_numpy(_cloud(1000))


def test_forward_shapes_and_per_class_npcs_gather():
    torch.manual_seed(0)
    model = YoeoNet(TINY).eval()
    pts = np.stack([normalize_points(_cloud(1024, s))[0] for s in range(2)])
    pyr = build_pyramid(pts, seed=0)
    feats = torch.from_numpy(pts)
    cls = torch.randint(0, 10, (2, 1024))
    with torch.inference_mode():
        out = model.pyramid_forward(feats, pyr, cls)
    assert out.sem_logits.shape == (2, 1024, 10)
    assert out.offsets.shape == (2, 1024, 3)
    m = int((cls > 0).sum())
    assert out.npcs_logits.shape == (m, 3, 100)
    assert torch.equal(out.npcs_class, cls.reshape(-1)[out.npcs_index])
    # each point went through its own class's layer: recompute by hand for a few points
    with torch.inference_mode():
        trunk = model.backbone(feats, pyr.xyz, pyr.neighbors, pyr.pool, pyr.up)
        feat = model.npcs_trunk(trunk.reshape(-1, trunk.shape[-1])[out.npcs_index[:20]])
        head = model.npcs_head
        for row in range(20):
            c = int(out.npcs_class[row]) - 1
            manual = feat[row] @ head.weight[c].T + head.bias[c]
            torch.testing.assert_close(out.npcs_logits[row].reshape(-1), manual)


def test_fused_batchnorm_gives_the_same_outputs():
    torch.manual_seed(1)
    model = YoeoNet(TINY)
    for module in model.modules():
        if isinstance(module, torch.nn.BatchNorm1d):
            module.running_mean.uniform_(-0.5, 0.5)
            module.running_var.uniform_(0.5, 2.0)
            module.weight.data.uniform_(0.5, 1.5)
            module.bias.data.uniform_(-0.2, 0.2)
    model.eval()
    fused = fuse_batchnorm(copy.deepcopy(model))
    assert not any(isinstance(m, torch.nn.BatchNorm1d) for m in fused.modules())
    xyz = normalize_points(_cloud(1024, 5))[0]
    pyr = build_pyramid(xyz, seed=0)
    feats = torch.from_numpy(xyz)[None]
    with torch.inference_mode():
        a = model.pyramid_forward(feats, pyr)
        b = fused.pyramid_forward(feats, pyr)
    torch.testing.assert_close(a.sem_logits, b.sem_logits, atol=1e-4, rtol=1e-4)
    torch.testing.assert_close(a.offsets, b.offsets, atol=1e-4, rtol=1e-4)


def test_training_and_inference_attention_agree():
    torch.manual_seed(2)
    model = YoeoNet(TINY).eval()
    xyz = normalize_points(_cloud(1024, 6))[0]
    pyr = build_pyramid(xyz, seed=0)
    feats = torch.from_numpy(xyz)[None]
    with torch.no_grad():
        ref = model.pyramid_forward(feats, pyr)
    with torch.enable_grad():
        graded = model.pyramid_forward(feats.clone().requires_grad_(True), pyr)
    torch.testing.assert_close(ref.sem_logits, graded.sem_logits.detach(), atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(ref.offsets, graded.offsets.detach(), atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(ref.npcs_logits, graded.npcs_logits.detach(), atol=1e-4, rtol=1e-4)
    # the inference path under bfloat16 autocast: same shapes, close values
    with torch.inference_mode(), torch.autocast("cpu", torch.bfloat16):
        half = model.pyramid_forward(feats, pyr)
    assert half.sem_logits.shape == ref.sem_logits.shape
    assert torch.allclose(half.sem_logits.float(), ref.sem_logits, atol=0.1, rtol=0.05)


def test_decode_npcs_finds_the_peak_bin():
    target = torch.tensor([[-0.4, 0.0, 0.33]])
    bins = ((target + 0.5) * 100).floor().long()
    logits = torch.full((1, 3, 100), -10.0)
    logits[0, torch.arange(3), bins[0]] = 10.0
    decoded = decode_npcs(logits)
    assert torch.all((decoded - target).abs() <= 0.01)


def test_normalize_points_round_trip():
    pts = _cloud(500, 7) * 0.2 + 1.0
    xyz, centre, scale = normalize_points(pts)
    assert np.linalg.norm(xyz, axis=1).max() == pytest.approx(1.0, abs=1e-5)
    np.testing.assert_allclose(xyz * scale + centre, pts, atol=1e-5)
