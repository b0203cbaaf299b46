"""The renderer against analytic geometry: projection, depth, mask, determinism, shapes."""

import numpy as np
import pytest
import torch

from sparsepose_lite.cameras import project
from sparsepose_lite.world import make_sequence, render, sample_orbit, sample_scene
from sparsepose_lite.world.primitives import box, sphere
from sparsepose_lite.world.scene import scene_from_parts

CENTER, RADIUS = np.array([0.1, -0.05, 0.5]), 0.5


@pytest.fixture(scope="module")
def sphere_scene():
    return scene_from_parts([sphere(CENTER, RADIUS)], np.random.default_rng(0))


@pytest.fixture(scope="module")
def sphere_views(sphere_scene):
    orbit = sample_orbit(seed=5, n_frames=6, image_size=48)
    return orbit, render(sphere_scene, orbit.K, orbit.R, orbit.t, 48)


def analytic(orbit, H, W, ground_z=0.0):
    """Per-pixel z-depth of the sphere and of the ground plane, in float64 numpy."""
    K, R, t = (x.double().numpy() for x in orbit)
    v, u = np.mgrid[0:H, 0:W]
    pix = np.stack([u.ravel(), v.ravel(), np.ones(H * W)])  # (3, HW)
    out_s, out_g = [], []
    for Kf, Rf, tf in zip(K, R, t, strict=True):
        o = -Rf.T @ tf
        d = Rf.T @ np.linalg.inv(Kf) @ pix  # z-depth = ray parameter
        oc = o - CENTER
        a, b, c = (d * d).sum(0), (oc[:, None] * d).sum(0), oc @ oc - RADIUS**2
        disc = b * b - a * c
        s = np.where(disc >= 0, (-b - np.sqrt(np.clip(disc, 0, None))) / a, np.inf)
        out_s.append(s.reshape(H, W))
        with np.errstate(divide="ignore"):
            g = np.where(d[2] < 0, (ground_z - o[2]) / d[2], np.inf)
        out_g.append(g.reshape(H, W))
    return np.stack(out_s), np.stack(out_g)


def test_shapes_dtypes_and_ranges(sphere_views):
    orbit, out = sphere_views
    assert out["rgb"].shape == (6, 3, 48, 48) and out["rgb"].dtype == torch.float32
    assert out["mask"].shape == (6, 1, 48, 48) and out["mask"].dtype == torch.bool
    assert out["depth"].shape == (6, 1, 48, 48) and out["depth"].dtype == torch.float32
    assert out["rgb"].min() >= 0 and out["rgb"].max() <= 1
    assert (out["depth"] > 0).all()  # world surroundings: every ray hits something


def test_depth_and_mask_match_analytic_sphere(sphere_views):
    orbit, out = sphere_views
    s_sphere, s_ground = analytic(orbit, 48, 48)
    hit = np.isfinite(s_sphere)
    mask = out["mask"][:, 0].numpy()
    assert hit.mean() > 0.1
    # exact away from the silhouette, where float32 and float64 may disagree by a hair
    assert (mask == hit).mean() > 0.998
    depth = out["depth"][:, 0].double().numpy()
    both = hit & mask
    rel = np.abs(depth[both] - s_sphere[both]) / s_sphere[both]
    assert rel.max() < 1e-3
    # the ground plane's depth too, where it is the first thing a ray meets
    g = ~mask & np.isfinite(s_ground) & (s_ground < 5)
    assert g.mean() > 0.1
    rel_g = np.abs(depth[g] - s_ground[g]) / s_ground[g]
    assert rel_g.max() < 1e-3


def test_known_surface_point_lands_at_its_pixel(sphere_scene):
    """The sphere point nearest to each camera is seen at the pixel it projects to."""
    orbit = sample_orbit(seed=11, n_frames=5, image_size=64)
    out = render(sphere_scene, orbit.K, orbit.R, orbit.t, 64)
    centers = -(orbit.R.transpose(1, 2) @ orbit.t[:, :, None])[:, :, 0].double()
    c = torch.tensor(CENTER)
    for f in range(5):
        dirn = (centers[f] - c) / (centers[f] - c).norm()
        p = (c + RADIUS * dirn).float()
        uv, z = project(p[None], orbit.K[f], orbit.R[f], orbit.t[f])
        u, v = uv[0].round().long().tolist()
        assert out["mask"][f, 0, v, u]
        # the pixel centre is within half a pixel of the point: depth agrees to first order
        assert out["depth"][f, 0, v, u].item() == pytest.approx(z.item(), rel=2e-3)


def test_mask_is_the_object_only():
    """A box on the ground: the mask covers the box, never the ground or the backdrop."""
    scene = scene_from_parts([box([0, 0, 0.25], [0.3, 0.2, 0.25])], np.random.default_rng(1))
    orbit = sample_orbit(seed=2, n_frames=4, image_size=40)
    out = render(scene, orbit.K, orbit.R, orbit.t, 40)
    K, R, t = orbit
    v, u = torch.meshgrid(torch.arange(40.0), torch.arange(40.0), indexing="ij")
    pix = torch.stack([u.ravel(), v.ravel(), torch.ones(1600)])
    for f in range(4):
        x_cam = torch.linalg.inv(K[f]) @ pix * out["depth"][f, 0].reshape(1, -1)
        x = (R[f].T @ (x_cam - t[f][:, None])).T  # the 3D point of every pixel
        dist = ((x - torch.tensor([0, 0, 0.25])).abs() - torch.tensor([0.3, 0.2, 0.25])).amax(1)
        m = out["mask"][f, 0].reshape(-1)
        assert m.sum() > 50
        assert (dist[m].abs() < 1e-3).all()  # object pixels are on the box's surface
        # background pixels are off the box, or on the ground where the box stands
        assert ((dist[~m] > 1e-3) | (x[~m, 2].abs() < 1e-3)).all()


def test_same_seed_same_images_and_seeds_differ():
    a = make_sequence("chair", 7, n_frames=20, image_size=32).render([0, 5, 19])
    b = make_sequence("chair", 7, n_frames=20, image_size=32).render([0, 5, 19])
    c = make_sequence("chair", 8, n_frames=20, image_size=32).render([0, 5, 19])
    for k in ("rgb", "mask", "depth"):
        assert torch.equal(a[k], b[k])
    assert (a["rgb"] - c["rgb"]).abs().mean() > 0.02


def test_backgrounds_plain_and_random():
    orbit = sample_orbit(3, n_frames=3, image_size=32)
    plain = render(sample_scene("mug", 1, background="plain"), *orbit, 32)
    assert (plain["depth"][~plain["mask"]] == 0).all()
    for f in range(3):
        bg = plain["rgb"][f][:, ~plain["mask"][f, 0]]  # (3, n) background pixels
        assert bg.std(1).max() < 1e-6  # one colour
    rnd = render(sample_scene("mug", 1, background="random"), *orbit, 32)
    assert (rnd["depth"][~rnd["mask"]] == 0).all()
    assert torch.equal(rnd["mask"], plain["mask"])  # the object is the same
    a, b = (rnd["rgb"][f][:, ~rnd["mask"][f, 0]] for f in (0, 1))
    assert a.std(1).min() > 0.03 and b.std(1).min() > 0.03  # photographs, not flat colours
    both = ~rnd["mask"][0, 0] & ~rnd["mask"][1, 0]
    assert (rnd["rgb"][0][:, both] - rnd["rgb"][1][:, both]).abs().mean() > 0.05  # new per frame
    with pytest.raises(ValueError, match="background"):
        sample_scene("mug", 1, background="sky")


def test_supersample_and_resolution_agree(sphere_scene):
    orbit = sample_orbit(9, n_frames=2, image_size=32)
    lo = render(sphere_scene, *orbit, 32)
    ss = render(sphere_scene, *orbit, 32, supersample=3)
    hi = render(sphere_scene, *orbit.at_size(64), 64)
    assert ss["rgb"].shape == lo["rgb"].shape
    inter = (lo["mask"] & ss["mask"]).sum()
    assert inter / (lo["mask"] | ss["mask"]).sum() > 0.9
    # the same field of view at twice the resolution: the masks agree after pooling
    pooled = torch.nn.functional.avg_pool2d(hi["mask"].float(), 2) >= 0.5
    assert (pooled & lo["mask"]).sum() / (pooled | lo["mask"]).sum() > 0.9
    d_ss = ss["depth"][ss["mask"] & lo["mask"]]
    d_lo = lo["depth"][ss["mask"] & lo["mask"]]
    assert ((d_ss - d_lo).abs() / d_lo).median() < 0.01


def test_bad_cameras_raise(sphere_scene):
    orbit = sample_orbit(0, n_frames=2, image_size=16)
    with pytest.raises(ValueError, match=r"R must have shape \(2, 3, 3\)"):
        render(sphere_scene, orbit.K, orbit.R[:1], orbit.t, 16)
    with pytest.raises(ValueError, match="non-finite"):
        render(sphere_scene, orbit.K, orbit.R, orbit.t * float("nan"), 16)
    with pytest.raises(ValueError, match="image_size"):
        render(sphere_scene, *orbit, 0)
    single = render(sphere_scene, orbit.K[0], orbit.R[0], orbit.t[0], 16)
    assert single["rgb"].shape == (1, 3, 16, 16)
