"""Reference solutions of notebook 01's exercises (read by ``sparsepose_lite.exercises``)."""

import torch

from sparsepose_lite.cameras import principal_ray_intersection, relative_pose


def angle_from_quaternions(q1, q2):
    """Exercise 1: 2 acos |<q1, q2>|; the absolute value makes q2 and -q2 the same."""
    dot = (q1 * q2).sum(-1).abs().clamp(max=1.0)
    return 2 * torch.acos(dot)


def opencv_pose_from_nerf(c2w):
    """Exercise 2: OpenGL camera-to-world -> OpenCV world-to-camera (R, t)."""
    flip = torch.tensor([1.0, -1.0, -1.0], dtype=c2w.dtype)
    R_c2w = c2w[..., :3, :3] * flip  # OpenGL's y up and z back -> OpenCV's y down, z forward
    R = R_c2w.transpose(-1, -2)
    t = -(R @ c2w[..., :3, 3:])[..., 0]
    return R, t


def my_canonicalize(R, t):
    """Exercise 3: camera 0 to the identity, then the scale from the principal rays."""
    R_c, t_c = relative_pose(R[:1], t[:1], R, t)  # each camera relative to camera 0
    p = principal_ray_intersection(R_c, t_c)
    return R_c, t_c / p.norm()
