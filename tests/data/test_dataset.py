"""Datasets: exact crops in samples, sampling protocols, canonical frame, collate."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from sparsepose_lite.cameras import principal_ray_intersection, project
from sparsepose_lite.data.dataset import (
    CO3DDataset,
    OnTheFlyDataset,
    collate,
    sample_frame_indices,
)
from sparsepose_lite.data.generate import sequence_seed

from . import fake_world


def _sphere(category: str, seed: int, index: int, frames: int, size: int):
    return fake_world.make_sequence(category, sequence_seed(seed, category, index), frames, size)


def _colour_error(sample, seq, shift: float = 0.0) -> torch.Tensor:
    """|image - colour(X)| at the projections of visible sphere points, per view (median)."""
    g = torch.Generator().manual_seed(0)
    n = torch.nn.functional.normalize(
        torch.randn(4000, 3, generator=g, dtype=torch.float64), dim=-1
    )
    X = seq.center + seq.radius * n
    errs = []
    for c in range(sample["images"].shape[0]):
        R, t = sample["R"][c].double(), sample["t"][c].double()
        K = sample["K"][c].double().clone()
        K[0, 2] += shift
        eye = -R.T @ t
        view = torch.nn.functional.normalize(eye - X, dim=-1)
        vis = (n * view).sum(-1) > 0.5
        uv, _ = project(X[vis], K, R, t)
        S = sample["images"].shape[-1]
        grid = ((uv + 0.5) / S * 2 - 1)[None, None].float()  # OpenCV centres -> grid_sample coords
        inside = ((uv > 1) & (uv < S - 2)).all(-1)
        got = F.grid_sample(sample["images"][c : c + 1], grid, align_corners=False)[0, :, 0].T
        e = (got.double() - fake_world.colour(X[vis])).abs().max(-1).values[inside]
        errs.append(e.median())
    return torch.stack(errs)


def test_3d_points_land_on_their_colour_after_crop(fake_root):
    ds = CO3DDataset(fake_root, categories=["ball"], num_views=4, image_size=40, mode="eval")
    s = ds[1]
    seq = _sphere("ball", 3, 1, 12, 48)
    good = _colour_error(s, seq)
    assert good.max() < 0.005
    assert (_colour_error(s, seq, shift=0.5) > 3 * good).all()  # half a pixel off is visible


# ----------------------------------------------------------------------------- sampling


def test_uniform_protocol_is_evenly_spaced():
    for F_, C in [(100, 3), (100, 9), (12, 5), (7, 7)]:
        idx = sample_frame_indices(F_, C, np.random.default_rng(F_ + C))
        gaps = np.diff(idx)
        assert len(set(idx)) == C and idx.min() >= 0 and idx.max() < F_
        assert gaps.min() >= np.floor(F_ / C) and gaps.max() <= np.ceil(F_ / C)
    with pytest.raises(ValueError, match="cannot draw 5"):
        sample_frame_indices(4, 5, np.random.default_rng(0))


def test_random_protocol_window():
    for seed in range(20):
        idx = sample_frame_indices(100, 5, np.random.default_rng(seed), "random", frame_window=10)
        assert len(set(idx)) == 5 and idx.max() - idx.min() < 10


def test_random_protocol_mix_of_windows():
    # a mix (6, None): about half the draws span < 6 frames, the others the whole orbit
    spans = [
        np.ptp(sample_frame_indices(100, 5, np.random.default_rng(s), "random", (6, None)))
        for s in range(400)
    ]
    narrow = np.mean([sp < 6 for sp in spans])
    assert 0.4 < narrow < 0.6 and max(spans) > 50
    # the same window twice is that window; a mix is reproducible from the seed
    for s in range(20):
        idx = sample_frame_indices(100, 4, np.random.default_rng(s), "random", (10, 10))
        assert np.ptp(idx) < 10
    a, b = (sample_frame_indices(100, 4, np.random.default_rng(3), "random", (6, 40)) for _ in "ab")
    assert a.tolist() == b.tolist()
    with pytest.raises(ValueError, match="empty mix"):
        sample_frame_indices(100, 4, np.random.default_rng(0), "random", ())


def test_eval_is_fixed_and_order_shuffled(fake_root):
    a = CO3DDataset(fake_root, num_views=5, image_size=24, mode="eval", seed=7)
    b = CO3DDataset(fake_root, num_views=5, image_size=24, mode="eval", seed=7)
    for i in range(len(a)):
        sa, sb = a[i], b[i]
        assert torch.equal(sa["frame_indices"], sb["frame_indices"]) and torch.equal(
            sa["images"], sb["images"]
        )
    orders = [a[i]["frame_indices"] for i in range(len(a))]
    assert any((o.diff() < 0).any() for o in orders)  # not in frame order
    for o in orders:  # uniform: sorted gaps are floor/ceil of 12 / 5
        g = np.diff(np.sort(o.numpy()))
        assert g.min() >= 2 and g.max() <= 3


def test_views_at_is_an_item_of_the_frames_given(fake_root):
    ds = CO3DDataset(fake_root, num_views=5, image_size=24, mode="eval", seed=7)
    item = ds[1]
    picked = ds.views_at(1, item["frame_indices"].tolist())
    assert sorted(picked) == sorted(item)
    for key in ("images", "masks", "K", "R", "t", "frame_numbers"):
        assert torch.equal(picked[key], item[key]), key
    other = ds.views_at(1, [0, 2])
    assert other["frame_indices"].tolist() == [0, 2] and other["images"].shape == (2, 3, 24, 24)


def test_train_draws_vary_with_epoch_and_respect_range(fake_root):
    ds = CO3DDataset(fake_root, num_views=(3, 6), image_size=24, mode="train", seed=1)
    Cs, first = set(), ds[0]["frame_indices"]
    for e in range(8):
        ds.set_epoch(e)
        s = ds[0]
        Cs.add(s["images"].shape[0])
        assert s["K"].shape[0] == s["R"].shape[0] == s["frame_indices"].shape[0]
    assert Cs <= {3, 4, 5, 6} and len(Cs) > 1
    ds.set_epoch(0)
    assert torch.equal(ds[0]["frame_indices"], first)


def test_canonical_frame(fake_root):
    s = CO3DDataset(fake_root, num_views=5, image_size=24, mode="eval")[2]
    Rc, tc, R, t = (s[k].double() for k in ("R_canonical", "t_canonical", "R", "t"))
    assert (
        torch.allclose(Rc[0], torch.eye(3, dtype=torch.float64), atol=1e-6)
        and tc[0].abs().max() < 1e-6
    )
    assert torch.allclose(Rc[1] @ Rc[3].T, R[1] @ R[3].T, atol=1e-5)  # relative rotations kept
    p = principal_ray_intersection(Rc, tc)
    assert abs(p.norm().item() - 1.0) < 1e-4  # camera 0 at distance 1 from the intersection


def test_split_set_lists_and_categories(fake_root):
    ds = CO3DDataset(
        fake_root, num_views=3, image_size=16, subset_name="synthetic", splits=("test",)
    )
    assert {s.category for s in ds.sequences} == {"globe"}
    ds = CO3DDataset(fake_root, num_views=3, image_size=16)
    assert {s.category for s in ds.sequences} == {"ball", "bead", "globe"} and len(ds) == 6


def test_short_sequences_left_out(fake_root):
    with (
        pytest.warns(UserWarning, match="fewer than 13 frames"),
        pytest.raises(ValueError, match="no sequence"),
    ):
        CO3DDataset(fake_root, num_views=13, image_size=16)


def test_depth_loading(fake_root):
    s = CO3DDataset(fake_root, num_views=3, image_size=24, mode="eval", load_depth=True)[0]
    d, m = s["depths"], s["masks"]
    assert d.shape == (3, 1, 24, 24)
    assert ((d > 1.0) & (d < 4.0))[m > 0.99].all()  # the sphere is 1.6-2.4 units from the cameras


# ----------------------------------------------------------------------------- collate


def test_collate_pads_mixed_views(fake_root):
    ds = CO3DDataset(fake_root, num_views=(3, 6), image_size=16, mode="train", seed=2)
    items = [ds[i] for i in range(4)]
    b = collate(items)
    Cs = [it["images"].shape[0] for it in items]
    B, Cmax = 4, max(Cs)
    assert b["images"].shape == (B, Cmax, 3, 16, 16) and b["view_mask"].shape == (B, Cmax)
    assert b["view_mask"].sum(1).tolist() == Cs
    for i, C in enumerate(Cs):
        assert torch.equal(b["R"][i, :C], items[i]["R"])
        if C < Cmax:
            assert torch.equal(b["R"][i, C:], torch.eye(3).expand(Cmax - C, 3, 3))
            assert torch.equal(b["K"][i, C:], torch.eye(3).expand(Cmax - C, 3, 3))
            assert b["images"][i, C:].abs().max() == 0
    assert b["category"] == [it["category"] for it in items]


# ----------------------------------------------------------------------------- on the fly


def test_on_the_fly_matches_disk_sample_layout(fake, fake_root):
    disk = CO3DDataset(fake_root, num_views=4, image_size=40, mode="eval")[0]
    fly = OnTheFlyDataset(
        num_views=4, image_size=40, render_size=48, n_frames=12, length=5, mode="eval", seed=3
    )
    s = fly[1]
    assert set(s) == set(disk)
    for k, v in disk.items():
        if isinstance(v, torch.Tensor):
            assert s[k].shape == v.shape and s[k].dtype == v.dtype, k
    assert s["category"] == "bead"
    assert torch.equal(fly[1]["images"], s["images"])  # eval: same item, same sample
    seq = fake.make_sequence("bead", fly.world_seed(1), 12, 48)
    assert _colour_error(s, seq).max() < 0.005  # the crop's K is exact on the fly too


def test_on_the_fly_bad_arguments(fake):
    with pytest.raises(ValueError, match="unknown categories"):
        OnTheFlyDataset(categories=["teapot"])
    with pytest.raises(ValueError, match="n_frames"):
        OnTheFlyDataset(num_views=(3, 9), n_frames=5)
    with pytest.raises(ValueError, match="num_views"):
        OnTheFlyDataset(num_views=1)


def test_crop_jitter_moves_boxes_and_keeps_k_exact(fake_root):
    plain = CO3DDataset(fake_root, categories=["ball"], num_views=4, image_size=40, seed=4)
    jit = CO3DDataset(
        fake_root, categories=["ball"], num_views=4, image_size=40, seed=4, crop_jitter=0.2
    )
    a, b = plain[1], jit[1]
    assert torch.equal(a["frame_indices"], b["frame_indices"]) and not torch.equal(
        a["boxes"], b["boxes"]
    )
    assert _colour_error(b, _sphere("ball", 3, 1, 12, 48)).max() < 0.005
    ev = CO3DDataset(fake_root, num_views=4, image_size=40, mode="eval", crop_jitter=0.2)
    assert ev.crop_jitter == 0.0  # never in evaluation
    with pytest.raises(ValueError, match="crop_jitter"):
        CO3DDataset(fake_root, num_views=4, crop_jitter=0.7)
