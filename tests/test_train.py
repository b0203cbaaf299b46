"""The training loop: a tiny run end to end, resume, NaN guard, and DDP on CPU (gloo, 2 ranks)."""

import json
import os
import socket
from dataclasses import replace

import pytest
import torch
import torch.multiprocessing as mp

from sparsepose_lite.train import (
    NonFiniteLossError,
    RunConfig,
    frame_window_at,
    get_run_preset,
    parse_curriculum,
    train,
)

TINY_MODEL = {
    "cnn_channels": [8, 16, 16, 32],
    "feature_dim": 16,
    "global_dim": 32,
    "init_dim": 32,
    "init_layers": 1,
    "init_heads": 2,
    "init_ff_dim": 64,
    "init_mlp_hidden": 32,
    "refine_steps": 2,
    "n_points": 16,
    "refine_dim": 32,
    "refine_layers": 1,
    "refine_heads": 2,
    "refine_ff_dim": 64,
    "lstm_dim": 32,
    "pose_mlp_hidden": 32,
    "freeze_encoder": False,
}


def tiny_config(**kw) -> RunConfig:
    base = RunConfig(
        model_preset="cpu",
        model_overrides=TINY_MODEL,
        steps=4,
        batch_size=2,
        lr=1e-3,
        lr_decay_step=3,
        views=(3, 4),
        image_size=32,
        train_length=8,
        n_frames=20,
        eval_every=4,
        eval_sequences=1,
        eval_views=(3,),
        checkpoint_every=2,
        log_every=1,
        num_workers=0,
    )
    return replace(base, **kw)


def test_parse_curriculum_mixes_and_errors():
    assert parse_curriculum("0:6, 100:6+40+0+0") == ((0, 6), (100, (6, 40, None, None)))
    for bad in ("0:6+x", "100:6,0:15", "0:-6", "0:6+-1", "6"):
        with pytest.raises(ValueError, match="expected increasing STEP:WINDOW"):
            parse_curriculum(bad)


def test_presets_and_curriculum():
    assert get_run_preset("paper").lr == 1e-4 and get_run_preset("paper").curriculum == ()
    cfg = tiny_config(curriculum=((0, 10), (3, 30), (6, None)))
    assert [frame_window_at(cfg, s) for s in (0, 2, 3, 5, 6, 100)] == [10, 10, 30, 30, None, None]
    assert RunConfig.from_dict(json.loads(json.dumps(cfg.to_dict()))) == cfg
    # a mixed stage keeps the short windows while it adds wide ones
    mixed = tiny_config(curriculum=((0, 6), (4, (6, 40)), (8, (6, 40, None)), (9, (15, 15))))
    assert [frame_window_at(mixed, s) for s in (0, 4, 8, 9)] == [6, (6, 40), (6, 40, None), 15]
    assert RunConfig.from_dict(json.loads(json.dumps(mixed.to_dict()))) == mixed
    with pytest.raises(ValueError, match="unknown preset"):
        get_run_preset("huge")


def test_the_whole_orbit_is_none_and_its_text_spelling_0():
    # the text forms (--curriculum, config.json) spell the whole orbit 0; Python holds None
    cfg = tiny_config(curriculum=parse_curriculum("0:6,10:6+0"))
    assert cfg.curriculum == ((0, 6), (10, (6, None)))
    assert cfg.to_dict()["curriculum"] == [[0, 6], [10, [6, 0]]]
    # a config.json written before None was the whole orbit reads the same
    stored = {**cfg.to_dict(), "curriculum": [[0, [6, 40, 0, 0]]]}
    assert RunConfig.from_dict(stored).curriculum == ((0, (6, 40, None, None)),)
    for bad in (((0, 0),), ((0, (6, 0)),)):
        with pytest.raises(ValueError, match="curriculum at step 0: 0; pass None"):
            tiny_config(curriculum=bad)
    with pytest.raises(ValueError, match="window -3"):
        tiny_config(curriculum=((0, -3),))


def test_tiny_run_writes_files_and_resumes(tmp_path):
    cfg = tiny_config()
    out = tmp_path / "run"
    r = train(cfg, out, max_minutes=None, progress=False)
    assert r["step"] == 4
    for name in (
        "config.json",
        "checkpoint.pt",
        "model.pt",
        "metrics.csv",
        "train_log.csv",
        "learning_curve.png",
    ):
        assert (out / name).exists(), name
    ev = r["last_eval"]
    assert 0.0 <= ev["rra@15"] <= 1.0 and "init_rra@15/C=3" in ev
    state = torch.load(out / "checkpoint.pt", weights_only=True)  # loads with weights_only
    assert state["step"] == 4
    # a second run in the same folder without --resume is refused
    with pytest.raises(ValueError, match="--resume"):
        train(cfg, out, progress=False)
    # resume continues to the new step count; another config is refused
    cfg6 = replace(cfg, steps=6)
    with pytest.raises(ValueError, match="another config"):
        train(cfg6, out, resume=True, progress=False)


def test_resume_reproduces_an_uninterrupted_run(tmp_path):
    cfg = tiny_config(steps=4, eval_every=100, checkpoint_every=2)
    a = tmp_path / "a"
    train(cfg, a, progress=False)
    # the same run, stopped after 2 steps (a checkpoint) and resumed
    b = tmp_path / "b"
    train(replace(cfg), b, progress=False, max_minutes=0.0)  # stops at once, after one step
    st = torch.load(b / "checkpoint.pt", weights_only=True)
    assert 1 <= st["step"] < 4
    train(cfg, b, resume=True, progress=False)
    wa = torch.load(a / "model.pt", weights_only=True)["state_dict"]
    wb = torch.load(b / "model.pt", weights_only=True)["state_dict"]
    assert torch.load(b / "model.pt", weights_only=True)["step"] == 4
    # same data order and RNG streams: the weights agree
    diff = max(float((wa[k].float() - wb[k].float()).abs().max()) for k in wa)
    assert diff < 1e-4, diff


# the losses of a tiny run's first steps, recorded with the loop before it was split into
# setup, checkpointer and loop: the same config and seed must give the same batches and losses
PINNED_LOSSES = [5.544694900512695, 4.973912239074707, 5.018189430236816, 8.817655563354492]


def test_tiny_run_gives_the_pinned_losses(tmp_path):
    from sparsepose_lite.files import read_csv

    cfg = tiny_config(
        steps=4, eval_every=100, checkpoint_every=100, curriculum=((0, 6), (2, (6, None)))
    )
    train(cfg, tmp_path / "run", progress=False)
    rows = read_csv(tmp_path / "run" / "train_log.csv")
    assert [r["frame_window"] for r in rows] == ["6", "6", "6+0", "6+0"]  # the stage changes
    assert [float(r["loss"]) for r in rows] == pytest.approx(PINNED_LOSSES, rel=1e-5)


def test_nan_loss_stops_with_step_and_batch_named(tmp_path, monkeypatch):
    from sparsepose_lite.model import losses

    cfg = tiny_config(steps=3, checkpoint_every=1)
    out = tmp_path / "nan"
    calls = {"n": 0}
    orig = losses.SparsePoseLoss.forward

    def poisoned(self, o, b):
        loss, logs = orig(self, o, b)
        calls["n"] += 1
        return (loss * float("nan") if calls["n"] == 2 else loss), logs

    monkeypatch.setattr(losses.SparsePoseLoss, "forward", poisoned)
    with pytest.raises(NonFiniteLossError, match=r"step 2 on the batch \["):
        train(cfg, out, progress=False)
    # the checkpoint of step 1 is intact and loads
    assert torch.load(out / "checkpoint.pt", weights_only=True)["step"] == 1


@pytest.mark.slow
def test_an_interrupt_saves_the_last_step_and_exits_within_seconds(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    from sparsepose_lite.files import read_csv

    out = tmp_path / "run"
    code = (
        "from tests.test_train import tiny_config; from sparsepose_lite.train import train; "
        "train(tiny_config(steps=10_000, eval_every=10_000, checkpoint_every=10_000, "
        f"num_workers=1), {str(out)!r}, progress=False)"  # a loader process, as the presets have
    )
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    proc = subprocess.Popen([sys.executable, "-c", code], cwd=root)
    try:
        deadline = time.monotonic() + 120
        while not ((out / "train_log.csv").exists() and len(read_csv(out / "train_log.csv")) >= 2):
            assert proc.poll() is None and time.monotonic() < deadline, "training did not start"
            time.sleep(0.2)
        assert not (out / "checkpoint.pt").exists()  # no checkpoint is due before step 10,000
        proc.send_signal(signal.SIGINT)
        t0 = time.monotonic()
        rc = proc.wait(timeout=30)
        assert time.monotonic() - t0 < 15 and rc != 0
    finally:
        if proc.poll() is None:
            proc.kill()
    # the checkpoint holds the last finished (logged) step
    state = torch.load(out / "checkpoint.pt", weights_only=True)
    assert state["step"] == len(read_csv(out / "train_log.csv")) >= 2


# ----------------------------------------------------------------------------- DDP (gloo, CPU)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _ddp_worker(rank, world, port, out, result_dir):
    os.environ.update(
        MASTER_ADDR="127.0.0.1",
        MASTER_PORT=str(port),
        WORLD_SIZE=str(world),
        RANK=str(rank),
        LOCAL_RANK=str(rank),
    )
    torch.set_num_threads(1)
    cfg = tiny_config(steps=3, eval_every=1000, checkpoint_every=3)
    train(cfg, out, progress=False)
    # every rank's weights after training, for the comparison in the parent
    from sparsepose_lite.model import SparsePose  # noqa: F401  (import check in the child)

    state = torch.load(os.path.join(out, "model.pt"), weights_only=True) if rank == 0 else None
    torch.save({"rank": rank, "state": state}, os.path.join(result_dir, f"rank{rank}.pt"))


def _ddp_grad_worker(rank, world, port, result_dir):
    """Gradient averaging: 2 ranks x 2 sequences == 1 process x 4 sequences."""
    import torch.distributed as dist

    from sparsepose_lite.model import SparsePose
    from sparsepose_lite.model.config import get_preset

    os.environ.update(MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port))
    torch.set_num_threads(1)
    dist.init_process_group("gloo", rank=rank, world_size=world)
    torch.manual_seed(0)
    cfg = get_preset("cpu").replace(
        image_size=32,
        init_only=True,
        **{k: (tuple(v) if isinstance(v, list) else v) for k, v in TINY_MODEL.items()},
    )
    model = SparsePose(cfg)
    ddp = torch.nn.parallel.DistributedDataParallel(model)
    batch = _fixed_batch()
    sl = slice(2 * rank, 2 * rank + 2)
    part = {k: v[sl] for k, v in batch.items()}
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    first = None
    for _ in range(2):
        out = ddp(part["images"], part["K"], part["mask"])
        loss, _ = model.loss_fn(out, part)
        opt.zero_grad()
        loss.backward()
        if first is None:  # DDP-averaged gradients and this rank's loss at the first step
            first = {
                "loss": loss.detach(),
                "grads": {
                    n: p.grad.clone() for n, p in model.named_parameters() if p.grad is not None
                },
            }
        opt.step()
    torch.save(
        {"weights": model.state_dict(), **first}, os.path.join(result_dir, f"grad_rank{rank}.pt")
    )
    dist.destroy_process_group()


def _fixed_batch():
    from sparsepose_lite.data.dataset import OnTheFlyDataset, collate, to_model_batch

    ds = OnTheFlyDataset(
        split="train", num_views=3, image_size=32, length=4, n_frames=20, mode="eval", seed=5
    )
    return to_model_batch(collate([ds[i] for i in range(4)]), "cpu")


@pytest.mark.slow
def test_ddp_two_ranks_on_cpu(tmp_path):
    out, res = str(tmp_path / "ddp"), str(tmp_path)
    mp.spawn(_ddp_worker, args=(2, _free_port(), out, res), nprocs=2, join=True)
    assert torch.load(os.path.join(out, "model.pt"), weights_only=True)["step"] == 3

    mp.spawn(_ddp_grad_worker, args=(2, _free_port(), res), nprocs=2, join=True)
    r0 = torch.load(os.path.join(res, "grad_rank0.pt"), weights_only=True)
    r1 = torch.load(os.path.join(res, "grad_rank1.pt"), weights_only=True)
    for k in r0["weights"]:  # ranks hold identical weights after the steps
        assert torch.equal(r0["weights"][k], r1["weights"][k]), k
    # ... and their averaged gradient and mean loss are those of one process on all 4 sequences
    from sparsepose_lite.model import SparsePose
    from sparsepose_lite.model.config import get_preset

    torch.manual_seed(0)
    cfg = get_preset("cpu").replace(
        image_size=32,
        init_only=True,
        **{k: (tuple(v) if isinstance(v, list) else v) for k, v in TINY_MODEL.items()},
    )
    model = SparsePose(cfg)
    batch = _fixed_batch()
    o = model(batch["images"], batch["K"], batch["mask"])
    loss, _ = model.loss_fn(o, batch)
    loss.backward()
    assert abs(float(loss) - float(r0["loss"] + r1["loss"]) / 2) < 1e-5
    for n, p in model.named_parameters():
        if p.grad is not None:
            # to float rounding of the tensor's scale: the sums run in another order on two
            # ranks (2e-6 of 0.08 measured); a missing or doubled average is off by 2x
            g = r0["grads"][n]
            assert (p.grad - g).abs().max() <= 1e-4 * g.abs().max() + 1e-7, n


def test_init_from_starts_with_the_given_weights(tmp_path):
    cfg = tiny_config(steps=2, eval_every=100)
    train(cfg, tmp_path / "a", progress=False)
    src = tmp_path / "a" / "model.pt"
    # one step at lr 0 after loading: the saved weights are exactly the source's
    train(replace(cfg, steps=1, lr=0.0, init_from=str(src)), tmp_path / "b", progress=False)
    wa = torch.load(src, weights_only=True)["state_dict"]
    wb = torch.load(tmp_path / "b" / "model.pt", weights_only=True)["state_dict"]
    assert all(torch.equal(wa[k], wb[k]) for k in wa)
    # ... and differ from a fresh model's
    train(replace(cfg, steps=1, lr=0.0, seed=1), tmp_path / "c", progress=False)
    wc = torch.load(tmp_path / "c" / "model.pt", weights_only=True)["state_dict"]
    assert not all(torch.equal(wa[k], wc[k]) for k in wa)
    other = replace(cfg, steps=1, init_from=str(src), model_overrides={**TINY_MODEL, "n_points": 8})
    with pytest.raises(ValueError, match="differs"):
        train(other, tmp_path / "d", progress=False)


def test_init_from_may_change_the_loss_and_train_only_freezes_the_rest(tmp_path):
    cfg = tiny_config(steps=2, eval_every=100)
    train(cfg, tmp_path / "a", progress=False)
    src = tmp_path / "a" / "model.pt"
    # a training field (the loss on every refinement step) may differ; only the refiner moves
    tuned = replace(
        cfg,
        steps=3,
        lr=1e-2,
        init_from=str(src),
        train_only=("refiner",),
        model_overrides={**TINY_MODEL, "loss_on_all_steps": True},
    )
    assert RunConfig.from_dict(json.loads(json.dumps(tuned.to_dict()))) == tuned
    train(tuned, tmp_path / "b", progress=False)
    wa = torch.load(src, weights_only=True)["state_dict"]
    wb = torch.load(tmp_path / "b" / "model.pt", weights_only=True)["state_dict"]
    moved = {k.split(".")[0] for k in wa if not torch.equal(wa[k], wb[k])}
    assert moved == {"refiner", "loss_fn"}, moved  # the adaptive loss's alpha and c train too
    with pytest.raises(ValueError, match="unknown parts"):
        train(replace(tuned, train_only=("decoder",)), tmp_path / "c", progress=False)


def test_heldout_dataset_is_the_fixed_evaluation_set():
    from sparsepose_lite.data.heldout import heldout_dataset
    from sparsepose_lite.world import TEST_CATEGORIES

    ds = heldout_dataset(4, 2, image_size=32)
    assert len(ds) == 2 * len(TEST_CATEGORIES)
    a, b = ds[3], heldout_dataset(4, 2, image_size=32)[3]
    assert torch.equal(a["images"], b["images"]) and a["images"].shape == (4, 3, 32, 32)
    assert not torch.equal(a["images"], heldout_dataset(4, 2, image_size=32, seed=1)[3]["images"])
    frames = heldout_dataset(5, 1, image_size=32, frame_window=6)[0]["frame_indices"]
    assert int(frames.max() - frames.min()) < 6  # within 6 consecutive frames


def test_evaluate_model_feeds_the_model_its_own_input_size(monkeypatch):
    # a 32-px model scored under a RunConfig whose image_size is the default 64
    from sparsepose_lite.evaluation import heldout
    from sparsepose_lite.model import SparsePose
    from sparsepose_lite.model.config import get_preset
    from sparsepose_lite.train import evaluate_model

    model = SparsePose(get_preset("cpu").replace(**TINY_MODEL, image_size=32))
    sizes, real = [], heldout.heldout_dataset

    def spy(C, sequences, image_size, *args):
        sizes.append(image_size)
        return real(C, sequences, image_size, *args)

    monkeypatch.setattr(heldout, "heldout_dataset", spy)
    cfg = RunConfig(eval_sequences=1, eval_views=(3,), n_frames=20)
    assert cfg.image_size == 64
    res = evaluate_model(model, cfg, "cpu")
    assert sizes == [32] and 0.0 <= res["rra@15"] <= 1.0


def test_a_refiner_trained_from_perturbed_truth_is_scored_from_perturbed_truth(tmp_path):
    """--refine-start perturbed: training and the held-out evaluation both start the refiner
    at the true poses turned by |N(0, 15)| degrees, so the 'init' metrics are those starts:
    most pairs within 30 degrees (an untrained initializer on the whole orbit gets few), the
    same from one evaluation to the next (fixed seeds)."""
    from sparsepose_lite.model import load_model
    from sparsepose_lite.train import RunConfig, evaluate_model, train

    cfg = RunConfig(
        model_preset="quick", steps=2, batch_size=2, eval_every=2, eval_sequences=1,
        eval_views=(3,), views=(3, 3), train_length=8, checkpoint_every=2,
        refine_start="perturbed", start_rot_deg=15.0, start_trans=0.0,
        model_overrides={"refine_steps": 1, "n_points": 8},
    )  # fmt: skip
    train(cfg, tmp_path / "run", progress=False)
    model = load_model(tmp_path / "run" / "model.pt")
    a, b = evaluate_model(model, cfg, "cpu"), evaluate_model(model, cfg, "cpu")
    assert a["init_rra@30"] == b["init_rra@30"]
    # a start within |N(0, 15)| of the truth: every pair well within 90 degrees
    assert a["init_rra@30"] > 0.5


def test_a_view_head_run_reads_the_search_ablations_switches_at_their_shipped_values(tmp_path):
    """A view-head run's search fields (``--set``, an older run's config.json) go through the
    checkpoints' conversion: ``gravity="learned"`` is read, ``gravity="prior"`` refused."""
    from sparsepose_lite.model import SparsePose, SparsePoseConfig, save_model
    from sparsepose_lite.search import SearchConfig
    from sparsepose_lite.train.view_head import _with_search

    save_model(SparsePose(SparsePoseConfig.from_dict(TINY_MODEL)), tmp_path / "m.pt")
    pipe = _with_search(tmp_path / "m.pt", {"gravity": "learned", "n_angles": 36})
    assert pipe.search.cfg == SearchConfig(n_angles=36)
    # refused even where the model already holds a search stage (whose config it keeps)
    save_model(pipe, tmp_path / "with_search.pt")
    for path in ("m.pt", "with_search.pt"):
        with pytest.raises(ValueError, match="gravity='prior' is no longer supported"):
            _with_search(tmp_path / path, {"gravity": "prior"})


def test_a_training_checkpoint_written_before_the_pipeline_resumes(tmp_path):
    """An older checkpoint.pt stores the removed ``rotation_update`` and ``search`` in its
    model config (and a run may have set ``rotation_update`` in its overrides): resume reads
    them as load_model does, and refuses the values this code does not implement."""
    from sparsepose_lite.train.setup import prepare_run

    cfg = tiny_config(model_overrides={**TINY_MODEL, "rotation_update": "6d"})
    out = tmp_path / "run"
    with pytest.raises(ValueError, match="rotation_update='axis_angle' is no longer supported"):
        prepare_run(
            replace(cfg, model_overrides={"rotation_update": "axis_angle"}), out, "cpu", False
        )
    prepare_run(replace(cfg, model_overrides=TINY_MODEL), out, "cpu", False).checkpointer.save(
        3, 1.0
    )
    state = torch.load(out / "checkpoint.pt", weights_only=True)

    def written_the_old_way(**config):
        run_config = {**json.loads(state["run_config"]), "model_overrides": cfg.model_overrides}
        old = {**state, "config": {**state["config"], **config}}
        torch.save({**old, "run_config": json.dumps(run_config)}, out / "checkpoint.pt")

    for bad, match in (({"search": {}}, "search stage"), ({"n_points": 8}, "n_points=8")):
        written_the_old_way(rotation_update="6d", **bad)
        with pytest.raises(ValueError, match=match):
            prepare_run(cfg, out, "cpu", True)
    written_the_old_way(rotation_update="6d", search=None)
    run = prepare_run(cfg, out, "cpu", True)
    assert run.step == 3
    for k, v in state["model"].items():
        assert torch.equal(run.model.state_dict()[k], v), k
