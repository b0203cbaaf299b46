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
