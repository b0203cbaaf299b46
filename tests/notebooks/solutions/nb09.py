"""Reference solutions of notebook 09's exercises (read by ``sparsepose_lite.exercises``)."""

import math

import torch

from sparsepose_lite.rotations import axis_angle_to_matrix
from sparsepose_lite.search.joint import total_score


def ncc_at_shift(A, WA, B, WB, s):
    """Exercise 1: the masked NCC of ``A[:, k + s]`` against ``B[:, k]``, directly."""
    a, wa = torch.roll(A, -s, dims=-1), torch.roll(WA, -s, dims=-1)  # a[:, k] = A[:, k + s]
    both = (wa > 0) & (WB > 0)
    x, y = a[both].double(), B[both].double()
    x, y = x - x.mean(), y - y.mean()
    return float((x * y).sum() / (x.norm() * y.norm()))


def brute_force_bins(L):
    """Exercise 2: the best ``(0, theta_1, theta_2)`` over every configuration, for C = 3."""
    NA = L.shape[-1]
    t = torch.arange(NA)
    t1, t2 = t[:, None], t[None, :]  # (NA, 1), (1, NA): every configuration
    total = (
        L[0, 1][t1 % NA] + L[1, 0][-t1 % NA]
        + L[0, 2][t2 % NA] + L[2, 0][-t2 % NA]
        + L[1, 2][(t2 - t1) % NA] + L[2, 1][(t1 - t2) % NA]
    )  # fmt: skip
    best = int(total.argmax())
    theta = torch.tensor([0, best // NA, best % NA])
    assert math.isclose(total_score(L, theta), float(total.max()), rel_tol=1e-6, abs_tol=1e-6)
    return theta


def tilt(up, degrees):
    """Exercise 3: ``up (C, 3)`` turned by ``degrees`` about the camera's x axis."""
    Rx = axis_angle_to_matrix(torch.tensor([math.radians(degrees), 0.0, 0.0], dtype=up.dtype))
    return up @ Rx.T
