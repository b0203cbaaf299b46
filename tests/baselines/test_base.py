import math

import pytest
import torch

from sparsepose_lite.baselines import (
    PoseMethod,
    PoseProblem,
    PoseResult,
    available_methods,
    base,
    get_method,
    method_info,
    register_method,
)


def test_problem_checks_shapes_and_broadcasts_K():
    p = PoseProblem(torch.zeros(4, 3, 10, 12), torch.eye(3))
    assert p.K.shape == (4, 3, 3) and p.num_views == 4 and p.image_size == (10, 12)
    with pytest.raises(ValueError, match=r"\(4, 1, 10, 12\)"):
        PoseProblem(torch.zeros(4, 1, 10, 12), torch.eye(3))
    with pytest.raises(ValueError, match="at least 2"):
        PoseProblem(torch.zeros(1, 3, 10, 12), torch.eye(3))
    with pytest.raises(ValueError, match=r"\(3, 3, 3\)"):
        PoseProblem(torch.zeros(4, 3, 10, 12), torch.eye(3).expand(3, 3, 3))
    with pytest.raises(ValueError, match="'K'"):
        PoseProblem.from_dict({"images": torch.zeros(2, 3, 4, 4)})


def test_builtin_names_are_listed_and_unknown_names_fail():
    assert {"identity", "random", "opencv", "colmap", "sparsepose", "init"} <= set(
        available_methods()
    )
    with pytest.raises(ValueError, match="unknown method 'nope'.*identity"):
        get_method("nope")


def test_a_method_registered_elsewhere_gets_its_checkpoint(scratch_registry, tmp_path):
    @register_method("constant-test", needs_checkpoint=True)
    class Constant(PoseMethod):
        """A test method that records its checkpoint."""

        def __init__(self, checkpoint, scale=1.0):
            self.checkpoint, self.scale = checkpoint, scale

        def predict(self, problem):
            C = problem.num_views
            return PoseResult(
                torch.eye(3).expand(C, 3, 3),
                torch.ones(C, 3) * self.scale,
                torch.ones(C, dtype=bool),
            )

    info = method_info("constant-test")
    assert (
        info.needs_checkpoint and info.description == "A test method that records its checkpoint."
    )
    with pytest.raises(ValueError, match="needs a checkpoint"):
        get_method("constant-test")
    m = get_method("constant-test", checkpoint="w.pt", scale=2.0)
    assert m.checkpoint == "w.pt" and m.name == "constant-test"
    out = m(PoseProblem(torch.zeros(3, 3, 4, 4), torch.eye(3)))
    assert out.R.dtype == torch.float64 and out.t[0].tolist() == [2.0, 2.0, 2.0]
    assert out.seconds >= 0 and out.registered.all()
    with pytest.raises(ValueError, match="already registered"):
        register_method("constant-test")(lambda: None)


def test_call_marks_non_finite_poses_unregistered_and_checks_shapes(scratch_registry):
    @register_method("nan-test")
    class Bad(PoseMethod):
        def __init__(self, C_out=None):
            self.C_out = C_out

        def predict(self, problem):
            C = self.C_out or problem.num_views
            t = torch.zeros(C, 3)
            t[1, 0] = math.nan
            return PoseResult(torch.eye(3).expand(C, 3, 3), t, torch.ones(C, dtype=bool))

    out = get_method("nan-test")(PoseProblem(torch.zeros(3, 3, 4, 4), torch.eye(3)))
    assert out.registered.tolist() == [True, False, True]
    assert torch.isfinite(out.t).all()
    with pytest.raises(ValueError, match=r"C = 3.*\(2, 3, 3\)"):
        get_method("nan-test", C_out=2)(PoseProblem(torch.zeros(3, 3, 4, 4), torch.eye(3)))


def test_a_missing_optional_library_names_the_extra(scratch_registry):
    base.register(base.MethodInfo("ghost", "sparsepose_lite.baselines._no_such_module:Ghost"))
    with pytest.raises(ValueError, match="not available in this install"):
        get_method("ghost")
