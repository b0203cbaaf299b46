"""python convert.py SRC DST field=value ... : SRC's weights in a model with changed config
(new submodules keep their fresh/loaded weights; shape-mismatched tensors are reported)."""

import json
import sys

import torch

from sparsepose_lite.model import SparsePose
from sparsepose_lite.model.config import SparsePoseConfig
from sparsepose_lite.model.inference import save_model

src, dst, *changes = sys.argv[1:]
fresh = "--fresh-refiner" in changes
changes = [c for c in changes if c != "--fresh-refiner"]
ck = torch.load(src, weights_only=True)
cfg = SparsePoseConfig.from_dict(dict(ck["config"]))
kw = {}
for c in changes:
    k, v = c.split("=", 1)
    try:
        v = json.loads(v)
    except json.JSONDecodeError:
        pass
    kw[k] = v
cfg = cfg.replace(**kw)
model = SparsePose(cfg)
own = model.state_dict()
state = {
    k: v
    for k, v in ck["state_dict"].items()
    if k in own and own[k].shape == v.shape and not (fresh and k.startswith("refiner."))
}
print("not loaded from SRC:", sorted(set(own) - set(state))[:8], len(set(own) - set(state)))
print("dropped from SRC:", sorted(set(ck["state_dict"]) - set(state)))
model.load_state_dict({**own, **state})
save_model(model, dst)
