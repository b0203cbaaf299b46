"""The CUDA path against the CPU path (run where a GPU is; skipped on CPU-only machines).

``python -m pytest tests/test_cuda.py`` on a machine with a GPU (``docs/gpu.md``): the same
weights and batch give the same poses and the same losses on both devices, a few optimiser steps
stay together, and a run trained with ``device="cuda"`` writes a checkpoint that loads on a CPU.
"""

from dataclasses import replace

import pytest
import torch

from sparsepose_lite.model import SparsePose, load_model
from sparsepose_lite.train import train
from tests.model.conftest import make_batch
from tests.model.conftest import tiny_config as tiny_model_config
from tests.test_train import tiny_config as tiny_run_config

pytestmark = pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")


@pytest.fixture(autouse=True)
def exact_float32():
    """No TF32 in matmuls and convolutions: the comparison is of float32 on both sides."""
    old = torch.backends.cuda.matmul.allow_tf32, torch.backends.cudnn.allow_tf32
    torch.backends.cuda.matmul.allow_tf32 = torch.backends.cudnn.allow_tf32 = False
    yield
    torch.backends.cuda.matmul.allow_tf32, torch.backends.cudnn.allow_tf32 = old


def _on(batch, device):
    return {k: v.to(device) for k, v in batch.items()}


@pytest.mark.parametrize("encoder_input", ["single", "paired"])
def test_initial_poses_and_loss_match_cpu(encoder_input):
    torch.manual_seed(0)
    cfg = tiny_model_config(encoder_input=encoder_input, robust_loss=True)
    model = SparsePose(cfg).eval()
    batch = make_batch(B=2, C=4, size=cfg.image_size)
    with torch.no_grad():
        out_cpu = model(batch)
        gpu = SparsePose(cfg).cuda().eval()
        gpu.load_state_dict(model.state_dict())
        out_gpu = gpu(_on(batch, "cuda"))
    for key in ("R_init", "t_init"):
        assert torch.allclose(out_gpu[key].cpu(), out_cpu[key], atol=1e-4), key
    # the refiner's sample points come from each device's own random stream, so the refined
    # poses differ; with every step's points equal (no refiner) the losses agree
    cfg0 = cfg.replace(init_only=True)
    m0 = SparsePose(cfg0)
    g0 = SparsePose(cfg0).cuda()
    g0.load_state_dict(m0.state_dict())
    loss_cpu, _ = m0.loss_fn(m0(batch), batch)
    loss_gpu, _ = g0.loss_fn(g0(_on(batch, "cuda")), _on(batch, "cuda"))
    assert float(loss_gpu) == pytest.approx(float(loss_cpu), rel=1e-4)


def test_optimiser_steps_stay_together():
    torch.manual_seed(0)
    cfg = tiny_model_config(init_only=True, encoder_input="paired")
    cpu = SparsePose(cfg)
    gpu = SparsePose(cfg).cuda()
    gpu.load_state_dict(cpu.state_dict())
    batch = make_batch(B=2, C=4, size=cfg.image_size)
    losses = {"cpu": [], "cuda": []}
    for name, model in (("cpu", cpu), ("cuda", gpu)):
        opt = torch.optim.Adam(model.parameters(), lr=1e-3)
        b = _on(batch, name)
        for _ in range(5):
            loss, _ = model.loss_fn(model(b), b)
            opt.zero_grad()
            loss.backward()
            opt.step()
            losses[name].append(float(loss))
    assert losses["cpu"][-1] < losses["cpu"][0]  # it trains
    assert losses["cuda"] == pytest.approx(losses["cpu"], rel=1e-3)


def test_a_cuda_run_writes_a_checkpoint_that_loads_on_cpu(tmp_path):
    cfg = replace(tiny_run_config(), steps=3, eval_every=3)
    result = train(cfg, tmp_path / "run", device="cuda", progress=False)
    assert result["step"] == 3
    model = load_model(tmp_path / "run" / "model.pt")  # weights_only, onto the CPU
    assert next(model.parameters()).device.type == "cpu"
    state = torch.load(tmp_path / "run" / "checkpoint.pt", weights_only=True, map_location="cpu")
    assert state["step"] == 3
