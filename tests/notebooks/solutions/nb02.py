"""Reference solutions of notebook 02's exercises (read by ``sparsepose_lite.exercises``)."""

import math

import torch

from sparsepose_lite.world import sample_orbit


def my_world_point(views):
    """Exercise 1: the world point at pixel (u, v) = (40, 30) of view 1, by hand."""
    K, R, t = (views[k][1].double() for k in ("K", "R", "t"))
    depth = views["depth"][1, 0, 30, 40].double()  # rows are v, columns u
    x_cam = depth * torch.linalg.solve(K, torch.tensor([40.0, 30.0, 1.0], dtype=torch.float64))
    return R.T @ (x_cam - t)  # x_cam = R x + t


def arc_of(seed):
    """Exercise 2: the signed azimuth swept by the camera centres, summed step by step."""
    o = sample_orbit(seed, n_frames=100)
    c = -(o.R.double().transpose(-1, -2) @ o.t.double()[..., None])[..., 0]
    azim = torch.atan2(c[:, 1], c[:, 0])
    steps = torch.remainder(torch.diff(azim) + math.pi, 2 * math.pi) - math.pi  # unwrapped
    return math.degrees(float(steps.sum()))


def fov_from_K(K, H, W):
    """Exercise 3: the angle across the shorter side, from the focal length along it."""
    f = float(K[1, 1]) if H <= W else float(K[0, 0])
    return math.degrees(2 * math.atan(min(H, W) / 2 / f))
