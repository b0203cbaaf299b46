"""Ray-primitive intersection against hand-computed hits and brute-force checks."""

import math

import numpy as np
import pytest
import torch

from sparsepose_lite.world.primitives import (
    _ISBOX,
    _M2,
    _MK,
    _Q,
    box,
    capsule,
    compile_parts,
    cone,
    cylinder,
    ellipsoid,
    group,
    intersect,
    rotation_about,
    sphere,
    wheel,
)


def cast(parts, o, d):
    return intersect(
        compile_parts(parts),
        torch.tensor(o, dtype=torch.float32),
        torch.tensor(d, dtype=torch.float32),
    )


def test_sphere_hand_computed():
    hit = cast(
        [sphere([0, 0, 0], 0.5)],
        [[0, 0, 3.0], [0.3, 0, 3.0], [2, 2, 3.0]],
        [[0, 0, -1.0], [0, 0, -2.0], [0, 0, -1.0]],
    )
    assert hit.s[0].item() == pytest.approx(2.5, abs=1e-6)
    # s is in units of |d|: z = 3 - 2 s = sqrt(0.25 - 0.09) = 0.4
    assert hit.s[1].item() == pytest.approx((3 - 0.4) / 2, abs=1e-6)
    assert math.isinf(hit.s[2].item())
    assert torch.allclose(hit.normal[0], torch.tensor([0, 0, 1.0]), atol=1e-6)
    assert torch.allclose(hit.normal[1], torch.tensor([0.6, 0, 0.8]), atol=1e-5)


def test_cylinder_side_and_caps():
    parts = [cylinder([0, 0, 0], [0, 0, 1], 0.25)]
    o = [[2, 0, 0.5], [0.1, 0, 3], [0.1, 0, -3], [0, 0, 3], [0.3, 0, 3]]
    d = [[-1, 0, 0], [0, 0, -1], [0, 0, 1], [0, 0, -1], [0, 0, -1]]
    hit = cast(parts, o, d)
    assert hit.s[:4].tolist() == pytest.approx([1.75, 2.0, 3.0, 2.0], abs=1e-6)
    assert math.isinf(hit.s[4].item())  # outside the radius, parallel to the axis
    assert hit.face[:4].tolist() == [0, 1, 2, 1]  # side, top, bottom, top
    assert torch.allclose(
        hit.normal[:3], torch.tensor([[1, 0, 0], [0, 0, 1], [0, 0, -1.0]]), atol=1e-6
    )


def test_cone_far_nappe_and_frustum():
    # A cone with its apex up at z = 1 (radius 0.5 at z = 0): a steep ray from above past the
    # apex first meets the phantom nappe (z > 1, clipped), then the real surface.
    parts = [cone([0, 0, 0], [0, 0, 1], 0.5, 1e-3)]
    # straight down at x = 0.2: the surface is at r = 0.5 + (0.001 - 0.5) z = 0.2
    hit = cast(parts, [[0.2, 0, 5.0]], [[0, 0, -1.0]])
    assert hit.s[0].item() == pytest.approx(5 - 0.3 / 0.499, abs=1e-5)
    n = hit.normal[0]
    assert n[0] > 0 and n[2] > 0 and torch.linalg.norm(n).item() == pytest.approx(1, abs=1e-6)
    # Horizontal ray at z = 0.5 meets the side at r = 0.5 - 0.499 * 0.5.
    hit = cast(parts, [[3, 0, 0.5]], [[-1, 0, 0.0]])
    assert hit.s[0].item() == pytest.approx(3 - 0.2505, abs=1e-5)


def test_box_faces_and_rotation():
    parts = [box([0, 0, 0], [0.5, 0.25, 0.1], rotation_about([0, 0, 1], math.pi / 2))]
    # rotated by 90 degrees about z: the long side (0.5) now lies along y
    hit = cast(parts, [[3, 0, 0], [0, 3, 0], [0, 0, 3]], [[-1, 0, 0], [0, -1, 0], [0, 0, -1]])
    assert hit.s.tolist() == pytest.approx([2.75, 2.5, 2.9], abs=1e-6)
    assert torch.allclose(hit.normal, torch.eye(3), atol=1e-6)
    assert len(set(hit.face.tolist())) == 3


def test_union_takes_nearest_and_parallel_rays_are_safe():
    parts = [
        sphere([0, 0, 0], 0.5),
        box([0, 0, 0.8], [0.2, 0.2, 0.2]),
        cylinder([0, 0, -1], [0, 0, 2], 0.05),
    ]
    o = [[0, 0, 3.0], [0.1, 0.1, 3.0], [3, 0, 0.8], [0.6, 0.6, 3]]
    d = [[0, 0, -1.0], [0, 0, -1.0], [-1, 0, 0], [0, 0, -1.0]]  # exactly axis-parallel rays
    hit = cast(parts, o, d)
    assert hit.s[:3].tolist() == pytest.approx([1.0, 2.0, 2.8], abs=1e-6)
    assert math.isinf(hit.s[3].item())
    assert torch.isfinite(hit.normal[:3]).all()


@pytest.mark.parametrize("seed", [0, 1])
def test_hits_lie_on_surfaces_and_face_the_ray(seed):
    """Random rays at random oriented primitives: hit points satisfy the implicit surface."""
    rng = np.random.default_rng(seed)
    axes = rotation_about(rng.normal(size=3), rng.uniform(0, np.pi))
    parts = [
        ellipsoid([0.1, 0, 0], [0.5, 0.3, 0.2], axes),
        cone([0, 0, -0.3], [0.2, 0.1, 0.4], 0.3, 0.1),
        box([0, 0.2, 0], [0.3, 0.2, 0.1], axes),
    ] + capsule([0, 0, 0], [0.3, 0, 0.3], 0.1)
    prims = compile_parts(parts)
    n = 4000
    eye = rng.normal(size=(n, 3))
    eye = 3 * eye / np.linalg.norm(eye, axis=1, keepdims=True)
    target = rng.uniform(-0.4, 0.4, (n, 3))
    o = torch.tensor(eye, dtype=torch.float32)
    d = torch.tensor(target - eye, dtype=torch.float32)
    hit = intersect(prims, o, d)
    ok = torch.isfinite(hit.s)
    assert ok.float().mean() > 0.3
    x = (o + hit.s[:, None] * d)[ok].double()
    # the hit point is on the surface of its primitive (local implicit function ~ 0)
    table = prims.table.double()
    A, c = table[hit.prim[ok], :9].view(-1, 3, 3), table[hit.prim[ok], 9:12]
    p = (A @ (x - c)[:, :, None])[:, :, 0]
    is_box = table[hit.prim[ok], _ISBOX] > 0
    box_res = p[is_box].abs().amax(1) - 1
    assert box_res.abs().max() < 1e-3  # float32 in units of the half-size (0.1 here)
    q, mk, m2 = (table[hit.prim[ok], i][~is_box] for i in (_Q, _MK, _M2))
    pq = p[~is_box]
    side = hit.face[ok][~is_box] == 0
    f = pq[:, 0] ** 2 + pq[:, 1] ** 2 + q * pq[:, 2] ** 2 - 2 * mk * pq[:, 2] - m2
    assert f[side].abs().max() < 1e-3  # F ~ 2 x (radial error): float32 round-off
    assert (pq[~side][:, 2].abs() - 1).abs().max() < 1e-4  # caps at z' = +-1
    # normals are unit and face the incoming ray
    assert torch.allclose(hit.normal[ok].norm(dim=1), torch.ones(int(ok.sum())), atol=1e-5)
    assert ((hit.normal[ok] * d[ok]).sum(1) < 1e-6).all()
    # nothing is closer: points along the ray before the hit are outside every primitive
    xin = (o + 0.98 * hit.s[:, None] * d)[ok]
    again = intersect(prims, xin, d[ok])
    assert (again.s > 0.01).all()


def test_aabb_is_exact():
    rng = np.random.default_rng(3)
    part = cone([0, 0, 0], [0.3, 0.2, 0.5], 0.2, 0.05)
    lo, hi = part.aabb()
    prims = compile_parts([part])
    # cast rays along each axis through a grid: all hits lie inside the box, and some touch it
    g = np.linspace(-1, 1, 60)
    pts = []
    for ax in range(3):
        u, v = np.meshgrid(g, g)
        o = np.zeros((u.size, 3))
        others = [i for i in range(3) if i != ax]
        o[:, others[0]], o[:, others[1]], o[:, ax] = u.ravel(), v.ravel(), -3
        d = np.zeros_like(o)
        d[:, ax] = 1
        h = intersect(
            prims, torch.tensor(o, dtype=torch.float32), torch.tensor(d, dtype=torch.float32)
        )
        m = torch.isfinite(h.s)
        pts.append((torch.tensor(o) + h.s[:, None].double() * torch.tensor(d))[m])
    pts = torch.cat(pts).numpy()
    assert (pts >= lo - 1e-4).all() and (pts <= hi + 1e-4).all()
    assert rng is not None and np.abs(pts.min(0) - lo).max() < 0.05


def test_bad_input():
    with pytest.raises(ValueError, match=r"\(M, 3\)"):
        intersect(compile_parts([sphere([0, 0, 0], 1)]), torch.zeros(4, 2), torch.zeros(4, 2))
    with pytest.raises(ValueError, match="distinct"):
        cylinder([0, 0, 0], [0, 0, 0], 1.0)


def test_wheel_and_group_by_hand():
    # a wheel of radius 0.2 and width 0.1 at (1, 2): a cylinder along y from y = 1.95 to 2.05,
    # its axis at height 0.2, so it spans x 0.8..1.2, z 0..0.4 (touching the ground)
    lo, hi = wheel(1.0, 2.0, 0.2, 0.1).aabb()
    assert np.allclose(lo, [0.8, 1.95, 0.0]) and np.allclose(hi, [1.2, 2.05, 0.4])
    parts = group(
        3, sphere([0, 0, 0], 1.0), [box([0, 0, 0], [1, 1, 1]), cone([0, 0, 0], [0, 0, 1], 1, 0.5)]
    )
    assert [p.kind for p in parts] == ["ellipsoid", "box", "frustum"]
    assert [p.group for p in parts] == [3, 3, 3]
