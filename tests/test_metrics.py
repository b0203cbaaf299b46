"""Metrics against an independent numpy implementation of their definitions
(``docs/conventions.md``, "Metrics"), and hand-worked values."""

import math

import numpy as np
import pytest
import torch
from hypothesis import given
from hypothesis import strategies as st

from sparsepose_lite.cameras import look_at
from sparsepose_lite.metrics import (
    METRIC_KEYS,
    aggregate_metrics,
    camera_center_errors,
    camera_metrics,
    pairwise_rotation_errors,
)
from sparsepose_lite.rotations import axis_angle_to_matrix, random_rotations

from .geometry_strategies import axis_angles

f64 = torch.float64


# ------------------- independent reference (numpy only, from docs/conventions.md, "Metrics")


def ref_angle(Ra, Rb):
    """Angle of Ra Rb^T: ||R - I||_F = 2 sqrt(2) sin(a/2) near 0 (precise), else acos of the
    trace."""
    Rr = Ra @ Rb.T
    c = (np.trace(Rr) - 1) / 2
    if c > 0:
        return math.degrees(
            2 * math.asin(min(1.0, np.linalg.norm(Rr - np.eye(3)) / (2 * math.sqrt(2))))
        )
    return math.degrees(math.acos(max(-1.0, c)))


def ref_umeyama(src, dst):
    mu_s, mu_d = src.mean(0), dst.mean(0)
    xs, xd = src - mu_s, dst - mu_d
    cov = xd.T @ xs / len(src)
    U, S, Vt = np.linalg.svd(cov)
    D = np.eye(3)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0:
        D[2, 2] = -1
    R = U @ D @ Vt
    var = (xs**2).sum() / len(src)
    s = np.trace(np.diag(S) @ D) / var if var > 1e-12 else 0.0
    return s, R, mu_d - s * R @ mu_s


def ref_canonical(R, t):
    R0, t0 = R[0], t[0]
    Rc = np.stack([Ri @ R0.T for Ri in R])
    tc = np.stack([ti - Rci @ t0 for Rci, ti in zip(Rc, t, strict=False)])
    centres = np.stack([-Ri.T @ ti for Ri, ti in zip(Rc, tc, strict=False)])
    dirs = Rc[:, 2, :]
    A = sum(np.eye(3) - np.outer(d, d) for d in dirs)
    b = sum((np.eye(3) - np.outer(d, d)) @ c for d, c in zip(dirs, centres, strict=False))
    p = np.linalg.solve(A, b)
    return Rc, tc / np.linalg.norm(p)


def ref_metrics(Rp, tp, Rg, tg):
    C = len(Rg)
    pairs = [(i, j) for i in range(C) for j in range(i + 1, C)]
    errs = [ref_angle(Rp[i] @ Rp[j].T, Rg[i] @ Rg[j].T) for i, j in pairs]
    out = {f"rra@{th}": np.mean([e < th for e in errs]) for th in (10, 15, 30)}
    cp = np.stack([-R.T @ t for R, t in zip(Rp, tp, strict=False)])
    cg = np.stack([-R.T @ t for R, t in zip(Rg, tg, strict=False)])
    s, R, t = ref_umeyama(cp, cg)
    aligned = (s * (R @ cp.T)).T + t
    scale = np.linalg.norm(cg - cg.mean(0), axis=1).max()
    e = np.linalg.norm(aligned - cg, axis=1) / scale
    out["cc@0.1"], out["cc@0.2"] = np.mean(e < 0.1), np.mean(e < 0.2)
    Rgc, tgc = ref_canonical(Rg, tg)
    _, tpc = ref_canonical(Rp, tp)
    cgc = np.stack([-R.T @ t for R, t in zip(Rgc, tgc, strict=False)])
    scale_c = np.linalg.norm(cgc - cgc.mean(0), axis=1).max()
    et = np.linalg.norm(tpc[1:] - tgc[1:], axis=1) / scale_c
    out["t@0.2"] = np.mean(et < 0.2)
    return out, np.array(errs), e, et


def orbit(C, seed, radius=3.0):
    g = torch.Generator().manual_seed(seed)
    az = torch.rand(C, generator=g, dtype=f64) * 2 * math.pi
    el = torch.deg2rad(10 + 30 * torch.rand(C, generator=g, dtype=f64))
    eyes = radius * torch.stack(
        [torch.cos(el) * torch.cos(az), torch.cos(el) * torch.sin(az), torch.sin(el)], -1
    )
    return look_at(eyes, 0.05 * torch.randn(C, 3, generator=g, dtype=f64))


def perturb(R, t, seed, rot_deg, trans):
    g = torch.Generator().manual_seed(seed)
    aa = torch.randn(len(R), 3, generator=g, dtype=f64)
    aa = (
        aa
        / aa.norm(dim=-1, keepdim=True)
        * math.radians(rot_deg)
        * torch.rand(len(R), 1, generator=g, dtype=f64)
    )
    return axis_angle_to_matrix(aa) @ R, t + trans * torch.randn(len(R), 3, generator=g, dtype=f64)


@given(st.integers(3, 9), st.integers(0, 10_000), st.floats(0, 60), st.floats(0, 1.0))
def test_agrees_with_independent_reference(C, seed, rot_deg, trans):
    Rg, tg = orbit(C, seed)
    Rp, tp = perturb(Rg, tg, seed + 1, rot_deg, trans)
    ours = camera_metrics(Rp, tp, Rg, tg)
    ref, ref_rot, ref_cc, ref_t = ref_metrics(Rp.numpy(), tp.numpy(), Rg.numpy(), tg.numpy())
    rot, _ = pairwise_rotation_errors(Rp, Rg)
    assert np.allclose(rot.numpy(), ref_rot, atol=1e-6)
    assert np.allclose(camera_center_errors(Rp, tp, Rg, tg).numpy(), ref_cc, atol=1e-6)
    for k in METRIC_KEYS:
        assert abs(ours[k] - ref[k]) < 1e-9, (k, ours[k], ref[k])


def test_perfect_prediction_scores_one_and_numpy_input_works():
    Rg, tg = orbit(5, 0)
    m = camera_metrics(Rg.numpy(), tg.numpy(), Rg, tg)
    assert all(m[k] == 1.0 for k in METRIC_KEYS)


@given(axis_angles(), st.floats(0.05, 20.0), st.integers(0, 1000))
def test_world_similarity_of_prediction_leaves_metrics_unchanged(aa, s, seed):
    Rg, tg = orbit(6, seed)
    Rp, tp = perturb(Rg, tg, seed + 7, 25.0, 0.3)
    Q = axis_angle_to_matrix(aa)
    b = torch.randn(3, dtype=f64)
    Rp2, tp2 = Rp @ Q.T, s * tp - (Rp @ Q.T) @ b
    Rg2, tg2 = Rg @ Q.T, s * tg - (Rg @ Q.T) @ b  # ground truth in another frame, too
    m1 = camera_metrics(Rp, tp, Rg, tg)
    assert camera_metrics(Rp2, tp2, Rg, tg) == pytest.approx(m1, abs=1e-9)
    assert camera_metrics(Rp, tp, Rg2, tg2) == pytest.approx(m1, abs=1e-9)


def test_known_perturbation_hand_computed():
    # rotate camera 2 of 3 by 20 degrees about its own optical axis: pairs (0,2), (1,2) err 20 deg
    Rg, tg = orbit(3, 3)
    Rz = axis_angle_to_matrix(torch.tensor([0.0, 0.0, math.radians(20)], dtype=f64))
    Rp, tp = Rg.clone(), tg.clone()
    Rp[2] = Rz @ Rg[2]
    tp[2] = Rz @ tg[2]  # same centre: rotation about the centre
    err, pairs = pairwise_rotation_errors(Rp, Rg)
    assert torch.allclose(err, torch.tensor([0.0, 20.0, 20.0], dtype=f64), atol=1e-6)
    m = camera_metrics(Rp, tp, Rg, tg)
    assert m["rra@10"] == pytest.approx(1 / 3) and m["rra@15"] == pytest.approx(1 / 3)
    assert m["rra@30"] == 1.0
    assert m["cc@0.1"] == 1.0  # centres untouched


def test_unregistered_cameras_count_as_wrong():
    Rg, tg = orbit(4, 1)
    reg = torch.tensor([True, True, True, False])
    Rp = Rg.clone()
    Rp[3] = float("nan")  # an unregistered camera's pose is ignored, even NaN
    m = camera_metrics(Rp, tg, Rg, tg, registered=reg)
    assert m["rra@15"] == pytest.approx(3 / 6)  # 3 of 6 pairs avoid camera 3
    assert m["cc@0.2"] == pytest.approx(3 / 4)
    assert m["t@0.2"] == pytest.approx(2 / 3)
    # fewer than 3 registered: cc fails for all; camera 0 unregistered: t fails for all
    m2 = camera_metrics(Rg, tg, Rg, tg, registered=torch.tensor([False, True, True, False]))
    assert m2["cc@0.2"] == 0.0 and m2["t@0.2"] == 0.0 and m2["rra@15"] == pytest.approx(1 / 6)


def _constant_prediction(C):
    """Every camera at R = I, t = (0, 0, 2.5): the identity floor."""
    t = torch.tensor([0.0, 0.0, 2.5], dtype=f64)
    return torch.eye(3, dtype=f64).expand(C, 3, 3), t.expand(C, 3)


def _horizontal_ring(azimuths, radius=3.0):
    az = torch.tensor(azimuths, dtype=f64)
    eyes = radius * torch.stack([torch.cos(az), torch.sin(az), torch.zeros_like(az)], -1)
    return look_at(eyes, torch.zeros_like(eyes))


def test_constant_prediction_floor_is_lenient_at_small_c():
    """A constant prediction aligns to the ground-truth centroid (the similarity of one point),
    so camera i's CC error is its distance to the centroid over the largest such distance.
    Three cameras on a 40-degree arc put the middle one near the centroid: CC@0.2 = 1/3 for a
    prediction that says nothing. Nine around a full circle are all at distance 1: CC = 0."""
    a = math.radians(20.0)
    Rg, tg = _horizontal_ring([-a, 0.0, a])
    Rp, tp = _constant_prediction(3)
    # by hand: centroid at (1 + 2 cos a) / 3 of the radius along the middle camera's direction
    middle = 2 * (1 - math.cos(a)) / 3
    end = math.hypot((1 - math.cos(a)) / 3, math.sin(a))
    err = camera_center_errors(Rp, tp, Rg, tg)
    assert err.tolist() == pytest.approx([1.0, middle / end, 1.0])  # middle / end = 0.117
    m = camera_metrics(Rp, tp, Rg, tg)
    assert m["cc@0.2"] == pytest.approx(1 / 3) and m["cc@0.1"] == 0.0
    # canonical frame: the others are 1.01 and 2.00 scene scales from camera 0, the prediction 0
    assert m["t@0.2"] == 0.0
    R9, t9 = _horizontal_ring([2 * math.pi * k / 9 for k in range(9)])
    m9 = camera_metrics(*_constant_prediction(9), R9, t9)
    assert m9["cc@0.2"] == 0.0 and m9["cc@0.1"] == 0.0


def test_aggregation_per_category_then_over_categories():
    recs = [{"category": "mug", **{k: 1.0 for k in METRIC_KEYS}} for _ in range(3)]
    recs.append({"category": "car", **{k: 0.0 for k in METRIC_KEYS}})
    agg = aggregate_metrics(recs)
    assert agg["mean"]["rra@15"] == 0.5  # not 0.75: categories weigh equally
    assert agg["per_category"]["mug"]["sequences"] == 3 and agg["categories"] == 2
    with pytest.raises(ValueError, match="lacks metric"):
        aggregate_metrics([{"category": "x"}])


def test_bad_input_messages():
    R = random_rotations(4)
    with pytest.raises(ValueError, match=r"t_pred: expected shape \(\.\.\., 3\), got \(4, 2\)"):
        camera_metrics(R, torch.zeros(4, 2), R, torch.zeros(4, 3))
    with pytest.raises(ValueError, match="3 cameras, but R_gt has 4"):
        camera_metrics(R[:3], torch.zeros(3, 3), R, torch.zeros(4, 3))
    with pytest.raises(ValueError, match="at least 2 cameras"):
        camera_metrics(R[:1], torch.zeros(1, 3), R[:1], torch.zeros(1, 3))
    with pytest.raises(ValueError, match="for one sequence"):
        camera_metrics(R[None], torch.zeros(1, 4, 3), R[None], torch.zeros(1, 4, 3))
    bad = torch.zeros(4, 3)
    bad[1, 1] = float("inf")
    with pytest.raises(ValueError, match="non-finite"):
        camera_metrics(R, bad, R, torch.zeros(4, 3))
