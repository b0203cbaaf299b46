"""The public API the data and model code build on: lazy sequences, K per image size."""

import pytest
import torch

import sparsepose_lite.world as world
from sparsepose_lite.world import make_sequence, render


def test_public_api():
    for name in (
        "CATEGORIES",
        "TRAIN_CATEGORIES",
        "TEST_CATEGORIES",
        "sample_scene",
        "sample_orbit",
        "render",
        "make_sequence",
        "Sequence",
        "Orbit",
        "Scene",
    ):
        assert hasattr(world, name)


def test_sequence_renders_only_what_is_asked():
    seq = make_sequence("lamp", 4, n_frames=100, image_size=128)
    assert seq.n_frames == 100 and seq.image_size == (128, 128)
    out = seq.render([3, 50, 97], image_size=32)
    assert out["rgb"].shape == (3, 3, 32, 32)
    assert out["frame_indices"].tolist() == [3, 50, 97]
    ref = seq.cameras([3, 50, 97], image_size=32)
    assert torch.equal(out["K"], ref.K) and torch.equal(out["R"], seq.orbit.R[[3, 50, 97]])
    # rendering frames one by one or together gives the same pixels (up to float rounding,
    # which depends on the batch shape on some CPUs)
    single = seq.render([50], image_size=32)
    assert torch.allclose(single["rgb"][0], out["rgb"][1], atol=1e-4)
    # the same frame at another size: K scaled, same view
    big = seq.render([50], image_size=64)
    pooled = torch.nn.functional.avg_pool2d(big["mask"].float(), 2) >= 0.5
    iou = (pooled & single["mask"]).sum() / (pooled | single["mask"]).sum()
    assert iou > 0.9
    assert torch.equal(render(seq.scene, *seq.cameras([50], 32), 32)["rgb"], single["rgb"])


def test_objects_fill_a_good_part_of_the_frame():
    fractions = []
    for i, cat in enumerate(world.CATEGORIES):
        out = make_sequence(cat, i, n_frames=10, image_size=32).render([0, 5])
        fractions.append(out["mask"].float().mean().item())
        assert out["mask"].any(1).any(1).any(1).all()  # the object is in every frame
    fractions = torch.tensor(fractions)
    assert fractions.median() > 0.08 and fractions.min() > 0.02


def test_frame_index_checks():
    seq = make_sequence("mug", 0, n_frames=10, image_size=16)
    with pytest.raises(ValueError, match="frame indices"):
        seq.render([10])
    with pytest.raises(ValueError, match="unknown category"):
        make_sequence("unicorn", 0)


def test_views_have_features_for_sift():
    """Textures rich enough for SIFT: on flat textures (about 50 features per 256² image) COLMAP
    registers almost nothing, so the classical baseline is a fair one only on rich textures."""
    cv2 = pytest.importorskip("cv2")
    counts = []
    for i, cat in enumerate(("chair", "car", "couch", "mug")):
        out = make_sequence(cat, i, n_frames=10, image_size=256).render([0])
        img = (out["rgb"][0].permute(1, 2, 0).numpy() * 255).astype("uint8")
        gray = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)
        counts.append(len(cv2.SIFT_create().detect(gray, None)))
    # flat checker/stripe textures gave ~50 at 256^2 in a prototype, photo textures 60-150
    assert sorted(counts)[len(counts) // 2] > 250 and min(counts) > 100, counts


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
def test_cuda_matches_cpu():
    seq = make_sequence("car", 1, n_frames=4, image_size=32)
    cpu = seq.render([0, 3])
    gpu = seq.render([0, 3], device="cuda")
    assert gpu["rgb"].device.type == "cuda"
    assert (gpu["mask"].cpu() == cpu["mask"]).float().mean() > 0.99
    assert (gpu["rgb"].cpu() - cpu["rgb"]).abs().mean() < 0.01


def test_preview_writes_a_png(tmp_path):
    import argparse

    from sparsepose_lite.world import preview

    parser = argparse.ArgumentParser()
    preview.configure_parser(parser)
    out = tmp_path / "grid.png"
    args = parser.parse_args(["--out", str(out), "--size", "16", "--categories", "mug", "robot"])
    assert preview.main(args) == 0
    assert out.read_bytes()[:4] == b"\x89PNG" and not list(tmp_path.glob(".*tmp*"))
    with pytest.raises(ValueError, match="unknown categories"):
        preview.main(parser.parse_args(["--out", str(out), "--categories", "dragon"]))
