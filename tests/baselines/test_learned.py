import torch

from sparsepose_lite.baselines import PoseProblem, get_method, method_info
from sparsepose_lite.cameras import intrinsics_matrix
from sparsepose_lite.model import SparsePose
from sparsepose_lite.model.inference import predict_poses, save_model

from ..model.conftest import tiny_config


def test_learned_methods_wrap_a_checkpoint(tmp_path):
    torch.manual_seed(0)
    model = SparsePose(tiny_config(refine_steps=2))
    path = tmp_path / "m.pt"
    save_model(model, path)
    assert method_info("sparsepose").needs_checkpoint and method_info("init").needs_checkpoint
    images = torch.rand(4, 3, 40, 40)
    K = intrinsics_matrix(50.0, 50.0, 19.5, 19.5).expand(4, 3, 3)
    prob = PoseProblem(images=images, K=K, seed=3)
    full = get_method("sparsepose", checkpoint=str(path))(prob)
    init = get_method("init", checkpoint=str(path))(prob)
    ref = predict_poses(model.eval(), images, K, return_steps=True, seed=3)
    assert torch.allclose(full.R.float(), ref["R"], atol=1e-5)
    assert torch.allclose(init.R.float(), ref["R_steps"][0], atol=1e-5)
    assert full.registered.all() and not torch.allclose(full.R, init.R)
    sync = get_method("sparsepose-sync", checkpoint=str(path))(prob)
    for result in (full, init, sync):  # one confidence in [0, 1] per camera
        conf = result.info["confidence"]
        assert len(conf) == 4 and all(0 <= c <= 1 for c in conf)
    assert full.info["confidence"][0] == 1.0  # the reference, at its own pose


def test_view_head_crops_are_the_box_of_the_heads_mask(tmp_path, monkeypatch):
    from sparsepose_lite.model import PipelineConfig, PosePipeline
    from sparsepose_lite.model.searched_poses import view_head_crops
    from sparsepose_lite.search import SearchConfig

    torch.manual_seed(0)
    pipe = PosePipeline.build(PipelineConfig(tiny_config(refine_steps=1), SearchConfig()))
    path = tmp_path / "p.pt"
    save_model(pipe, path)
    method = get_method("sparsepose-sync", checkpoint=str(path), crop_source="view-head")
    assert method.crop is False  # full frames, cropped by the method itself
    frames = torch.rand(3, 3, 96, 160)
    frames[:, :, 30:60, 100:130] = 1.0
    K = intrinsics_matrix(80.0, 80.0, 79.5, 47.5).expand(3, 3, 3)
    S = pipe.search.cfg.image_size
    prob = torch.zeros(3, 1, S, S)
    prob[:, :, 20:40, 40:52] = 1.0  # (x 100-130, y 30-60) of the 160 x 96 frame, on S x S

    def head(images, K):
        return {"object_prob": prob}

    monkeypatch.setattr(method.model.search, "view_geometry", head)
    crops, Kc = view_head_crops(method.model, frames, K, 32)
    assert crops.shape == (3, 3, 32, 32) and Kc.shape == (3, 3, 3)
    assert crops[:, :, 4:28, 4:28].min() > 0.9  # the bright square fills the crop, less margin
    # the crop's K maps the box: its centre (pixel 115, 45 of the frame) to the crop's centre
    centre = (
        Kc[0].double()
        @ torch.linalg.inv(K[0].double())
        @ torch.tensor([114.5, 44.5, 1.0], dtype=torch.float64)
    )
    assert torch.allclose(centre[:2] / centre[2], torch.tensor([15.5, 15.5]).double(), atol=1.0)
    result = method(PoseProblem(images=frames, K=K, seed=0))
    assert result.registered.all() and len(result.info["confidence"]) == 3
