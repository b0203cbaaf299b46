# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#       jupytext_version: 1.19.8
#   kernelspec:
#     display_name: Python 3 (ipykernel)
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 01 · Pose parametrization
#
# SparsePose predicts, for each of C images of an object, a camera **pose**: a rotation and a
# translation. Before any network can predict one, we have to agree on what the numbers mean.
# This notebook builds that agreement, one fact at a time, each checked by an assertion.
#
# **What you will learn**
#
# 1. What a rotation is (the group SO(3)) and how composing rotations works.
# 2. Quaternions, and why `q` and `-q` are the same rotation (the *double cover*); the
#    `w >= 0` rule.
# 3. Axis-angle vectors.
# 4. The continuous 6D form that networks like to regress.
# 5. The geodesic distance between rotations, and why `acos` of the trace is imprecise near 0.
# 6. Relative poses and the **canonical frame** in which SparsePose states its targets.
# 7. The camera conventions of OpenCV, PyTorch3D (CO3D) and OpenGL (NeRF), drawn on one scene.
# 8. Why every pose metric is *relative*: a similarity transform of the world changes none.
#
# Everything comes from the installed package (`sparsepose_lite`); the notebook runs in
# seconds on a CPU.

# %%
import math

import matplotlib.pyplot as plt
import torch

from sparsepose_lite import viz
from sparsepose_lite.cameras import (
    camera_centers,
    canonicalize,
    colmap_from_opencv,
    intrinsics_matrix,
    look_at,
    opencv_from_colmap,
    opencv_from_opengl_c2w,
    opencv_from_pytorch3d,
    opengl_c2w_from_opencv,
    principal_ray_intersection,
    project,
    pytorch3d_from_opencv,
    relative_pose,
)
from sparsepose_lite.exercises import reference_solution
from sparsepose_lite.metrics import (
    camera_center_errors,
    camera_metrics,
    pairwise_rotation_errors,
    translation_errors,
)
from sparsepose_lite.rotations import (
    axis_angle_to_matrix,
    geodesic_angle,
    is_rotation_matrix,
    matrix_to_axis_angle,
    matrix_to_quaternion,
    matrix_to_rotation_6d,
    quaternion_to_matrix,
    random_rotations,
    rotation_6d_to_matrix,
    standardize_quaternion,
)

torch.set_num_threads(2)
torch.set_default_dtype(torch.float64)  # exact arithmetic makes the checks below tight
plt.rcParams["figure.dpi"] = 80
plt.rcParams.update({"axes.labelsize": 9, "xtick.labelsize": 8, "ytick.labelsize": 8})
gen = torch.Generator().manual_seed(0)

# %% [markdown]
# ## 1. Rotations: the group SO(3)
#
# A rotation of 3D space is a 3x3 matrix `R` with `R^T R = I` (it keeps lengths and angles)
# and `det R = +1` (it keeps handedness; `-1` would be a mirror). These matrices form a group,
# SO(3): the product of two rotations is a rotation, the inverse is the transpose. The group
# is **not commutative**: turning about x and then z differs from z and then x.
#
# The package stores every rotation as such a matrix, shape `(..., 3, 3)`, acting on column
# vectors (`x' = R @ x`).

# %%
R = random_rotations(1000, generator=gen, dtype=torch.float64)
assert is_rotation_matrix(R).all()
assert torch.allclose(R.transpose(-1, -2) @ R, torch.eye(3).expand(1000, 3, 3), atol=1e-12)

Rx = axis_angle_to_matrix(torch.tensor([math.pi / 2, 0.0, 0.0]))  # 90 degrees about x
Rz = axis_angle_to_matrix(torch.tensor([0.0, 0.0, math.pi / 2]))  # 90 degrees about z
print("Rz @ Rx - Rx @ Rz, largest entry:", round(float((Rz @ Rx - Rx @ Rz).abs().max()), 3))
assert not torch.allclose(Rz @ Rx, Rx @ Rz)  # order matters

mirror = torch.diag(torch.tensor([-1.0, 1.0, 1.0]))  # orthogonal, but det = -1
assert not is_rotation_matrix(mirror)
print("det of a mirror:", float(torch.linalg.det(mirror)))

# %% [markdown]
# A rotation has 3 degrees of freedom, but the matrix has 9 numbers with 6 constraints. A
# network cannot output "any 9 numbers" and be sure to get a rotation, so we need
# parametrizations: quaternions (4 numbers), axis-angle (3), the 6D form (6).

# %% [markdown]
# ## 2. Quaternions and the double cover
#
# A unit quaternion `q = (w, x, y, z)` (this package: **w first**) encodes a rotation by angle
# `θ` about unit axis `n` as `q = (cos(θ/2), sin(θ/2) n)`. Because of the half angle, turning
# by `θ + 2π` gives `-q`: **`q` and `-q` are the same rotation**. The unit quaternions cover
# SO(3) twice. When a unique quaternion is needed (a target for a loss, a file format), the
# package returns the one with `w >= 0`.

# %%
q = torch.randn(5, 4, generator=gen)
q = q / q.norm(dim=-1, keepdim=True)
assert torch.allclose(quaternion_to_matrix(q), quaternion_to_matrix(-q), atol=1e-12)

q_back = matrix_to_quaternion(quaternion_to_matrix(q))
assert (q_back[:, 0] >= 0).all()
assert torch.allclose(q_back, standardize_quaternion(q), atol=1e-10)
print("q      :", q[0].numpy().round(3))
print("from R :", q_back[0].numpy().round(3), "(the w >= 0 representative)")

# the rotation angle from a quaternion: theta = 2 acos(|w|) for a rotation vs the identity
theta = 2 * torch.acos(q_back[:, 0])
assert torch.allclose(theta, geodesic_angle(quaternion_to_matrix(q), torch.eye(3)), atol=1e-6)

# %% [markdown]
# Follow one rotation about z as its angle grows from 0 to 4π. The quaternion only comes back
# to itself after 4π (left). Forcing `w >= 0` makes it unique, but then it **jumps** at
# θ = π (middle): no 4-number representation can be both unique and continuous. The 6D form
# (section 4) is both, at the price of 6 numbers (right).

# %%
angles = torch.linspace(0, 4 * math.pi, 401)
R_path = axis_angle_to_matrix(angles[:, None] * torch.tensor([0.0, 0.0, 1.0]))
q_path = torch.stack(
    [torch.cos(angles / 2), 0 * angles, 0 * angles, torch.sin(angles / 2)], -1
)  # the quaternion that follows the motion continuously
assert torch.allclose(quaternion_to_matrix(q_path), R_path, atol=1e-12)
q_canon = matrix_to_quaternion(R_path)
six_d = matrix_to_rotation_6d(R_path)

fig, axs = plt.subplots(1, 3, figsize=(11, 2.8), sharex=True)
deg = torch.rad2deg(angles)
for k, name in ((0, "w"), (3, "z")):
    axs[0].plot(deg, q_path[:, k], label=name)
    axs[1].plot(deg, q_canon[:, k], label=name)
for k, name in ((0, "$r_{11}$"), (1, "$r_{21}$"), (3, "$r_{12}$"), (4, "$r_{22}$")):
    axs[2].plot(deg, six_d[:, k], label=name)
axs[0].set_title("continuous q: period 720°", fontsize=10)
axs[1].set_title("w ≥ 0: unique, jumps at 180°", fontsize=10)
axs[2].set_title("6D (two columns of R): continuous", fontsize=10)
axs[0].set_ylabel("component value")
for ax in axs:
    ax.set_xlabel("rotation angle about z (deg)")
    ax.set_xticks([0, 180, 360, 540, 720])
    ax.legend(fontsize=8, loc="lower left")
fig.tight_layout()
plt.show()

# the jump: just below and just above 180 degrees the canonical quaternions are far apart
i = int((angles < math.pi).sum()) - 1
jump = float((q_canon[i + 1] - q_canon[i]).norm())
print(
    f"|q(180°+) - q(180°-)| = {jump:.2f}, while the rotations differ by "
    f"{math.degrees(float(geodesic_angle(R_path[i + 1], R_path[i]))):.1f}°"
)
assert jump > 1.9

# %% [markdown]
# This is why a quaternion loss must not simply compare `q_pred` with `q_gt`: it should be
# sign-invariant (compare with both `q_gt` and `-q_gt`, or use `|<q_pred, q_gt>|`).
# Notebook 05 plots such losses.

# %% [markdown]
# ## 3. Axis-angle
#
# The axis-angle (rotation) vector `v = θ n` packs the angle into the length of the axis:
# 3 numbers, the minimum. `exp` maps it to a matrix (Rodrigues' formula,
# `axis_angle_to_matrix`), `log` maps back with `θ` in `[0, π]` (`matrix_to_axis_angle`).
# It is exact and smooth near the identity (this is how small pose *updates* are often
# written) but ambiguous at θ = π, where `v` and `-v` are the same half-turn.

# %%
v = torch.tensor([0.3, -0.4, 1.2])
R_v = axis_angle_to_matrix(v)
assert torch.allclose(matrix_to_axis_angle(R_v), v, atol=1e-10)
assert math.isclose(float(geodesic_angle(R_v, torch.eye(3))), float(v.norm()), rel_tol=1e-10)
# it rotates about its own axis: the axis is a fixed point
assert torch.allclose(R_v @ v, v, atol=1e-12)

# at exactly pi, v and -v are the same rotation
v_pi = math.pi * torch.tensor([0.0, 0.6, 0.8])
assert torch.allclose(axis_angle_to_matrix(v_pi), axis_angle_to_matrix(-v_pi), atol=1e-12)
print(
    "angle of v:",
    round(float(v.norm()), 4),
    "rad; log(exp(v)) =",
    matrix_to_axis_angle(R_v).numpy().round(4),
)

# %% [markdown]
# ## 4. The 6D form
#
# Zhou et al. (CVPR 2019) showed that 3 or 4 numbers cannot represent SO(3) continuously,
# while 6 can: keep the first two columns of `R`. To turn any 6 numbers `(a1, a2)` back into
# a rotation, Gram-Schmidt: `b1 = a1/|a1|`, `b2` = `a2` minus its `b1` part, normalized,
# `b3 = b1 × b2`. Every input (except degenerate ones) gives a valid rotation, so a network
# can output 6 unconstrained numbers.

# %%
R_rand = random_rotations(100, generator=gen, dtype=torch.float64)
assert torch.allclose(rotation_6d_to_matrix(matrix_to_rotation_6d(R_rand)), R_rand, atol=1e-12)

raw = torch.randn(100, 6, generator=gen)  # what an untrained network might output
assert is_rotation_matrix(rotation_6d_to_matrix(raw)).all()

# the first column only gets normalized, so a scaled 6D vector is the same rotation
assert torch.allclose(rotation_6d_to_matrix(3.0 * raw), rotation_6d_to_matrix(raw), atol=1e-12)
print("6D of the identity:", matrix_to_rotation_6d(torch.eye(3)).numpy())

# %% [markdown]
# ## 5. The geodesic distance
#
# How far apart are two rotations? The natural answer is the angle of the rotation that takes
# one to the other, `R1 R2^T`: the **geodesic** distance on SO(3), between 0 and π. This is
# what RRA@15° thresholds. Three ways to compute it agree in exact arithmetic:
#
# * from the trace: `θ = acos((tr(R1 R2^T) - 1) / 2)`;
# * from quaternions: `θ = 2 acos(|<q1, q2>|)` (note the absolute value: the double cover);
# * from the matrix distance: `||R1 - R2||_F = 2√2 sin(θ/2)`.

# %%
R1, R2 = random_rotations(2, generator=gen, dtype=torch.float64)
theta = geodesic_angle(R1, R2)
via_trace = torch.acos(((R1 @ R2.T).trace() - 1) / 2)
via_quat = 2 * torch.acos((matrix_to_quaternion(R1) * matrix_to_quaternion(R2)).sum().abs())
via_frob = 2 * torch.asin((R1 - R2).norm() / (2 * math.sqrt(2)))
print(
    f"geodesic {math.degrees(theta):.4f}°, trace {math.degrees(via_trace):.4f}°, "
    f"quaternion {math.degrees(via_quat):.4f}°, Frobenius {math.degrees(via_frob):.4f}°"
)
for other in (via_trace, via_quat, via_frob):
    assert math.isclose(float(theta), float(other), rel_tol=1e-9)
# a distance: symmetric, and invariant to rotating both (left or right)
Q = random_rotations(1, generator=gen, dtype=torch.float64)[0]
assert math.isclose(float(geodesic_angle(R2, R1)), float(theta), rel_tol=1e-12)
assert math.isclose(float(geodesic_angle(Q @ R1, Q @ R2)), float(theta), rel_tol=1e-9)
assert math.isclose(float(geodesic_angle(R1 @ Q, R2 @ Q)), float(theta), rel_tol=1e-9)

# %% [markdown]
# **Why not `acos` of the trace?** Near θ = 0 the cosine is flat: `cos θ ≈ 1 - θ²/2`. In
# float32 (what a network runs in) `1 - θ²/2` rounds to 1 once θ² is below the machine
# epsilon (about 1e-7), so every angle under about 3e-4 rad (0.02°) comes out as exactly 0,
# and the gradient of `acos` at 1 is infinite. `geodesic_angle` takes `atan2(sin θ, cos θ)`
# with `sin θ` from the skew-symmetric part of `R1 R2^T`, which stays accurate to the last bit.

# %%
ref_angles = torch.logspace(-6, -0.5, 23)  # radians
axes = torch.nn.functional.normalize(torch.randn(len(ref_angles), 40, 3, generator=gen), dim=-1)
R_small = axis_angle_to_matrix(axes * ref_angles[:, None, None]).float()  # exact, then float32
I32 = torch.eye(3, dtype=torch.float32)
tr = R_small.diagonal(dim1=-2, dim2=-1).sum(-1)
err_acos = (torch.acos(((tr - 1) / 2).clamp(-1, 1)).double() - ref_angles[:, None]).abs().mean(1)
err_atan2 = (geodesic_angle(R_small, I32).double() - ref_angles[:, None]).abs().mean(1)

fig, ax = plt.subplots(figsize=(4.5, 3.0))
ax.loglog(ref_angles, err_acos, "o-", ms=3, label="acos of the trace")
ax.loglog(ref_angles, err_atan2.clamp_min(1e-16), "s-", ms=3, label="geodesic_angle (atan2)")
ax.loglog(ref_angles, ref_angles, "k:", lw=1, label="error = the angle itself")
ax.set_xlabel("true angle (rad)")
ax.set_ylabel("mean abs. error (rad), float32")
ax.legend(fontsize=8)
fig.tight_layout()
plt.show()

at = int((ref_angles - 1e-4).abs().argmin())
print(f"at 1e-4 rad: acos error {err_acos[at]:.1e} rad, atan2 error {err_atan2[at]:.1e} rad")
assert err_acos[at] > 0.5e-4  # acos returns ~0: the error is the whole angle
assert err_atan2[at] < 1e-8

# and the gradient at the identity: acos gives inf, geodesic_angle stays finite
Rg = torch.eye(3, requires_grad=True)
geodesic_angle(Rg, torch.eye(3)).backward()
assert torch.isfinite(Rg.grad).all()
Rg = torch.eye(3, requires_grad=True)
torch.acos(((Rg.trace() - 1) / 2).clamp(-1, 1)).backward()
assert not torch.isfinite(Rg.grad).all()

# %% [markdown]
# ## 6. Camera poses, relative poses and the canonical frame
#
# A camera pose here is OpenCV's **world-to-camera** transform: a world point `x` has camera
# coordinates `R @ x + t`, with camera axes +x right, +y down, +z forward (the viewing
# direction). The camera centre is `c = -R^T t`, and the rows of `R` are the camera's axes
# written in world coordinates.
#
# We build a small scene: an object (a cube) at the origin, five cameras on an orbit around it,
# each looking at the object (`look_at`), world up = +z.


# %%
def orbit_cameras(n, radius=3.0, elevation_deg=25.0, arc_deg=240.0, target=(0.0, 0.0, 0.0)):
    """n cameras on a circular arc around `target`, looking at it (OpenCV world-to-camera)."""
    az = torch.deg2rad(torch.linspace(0.0, arc_deg, n))
    el = math.radians(elevation_deg)
    target = torch.tensor(target)
    eyes = target + radius * torch.stack(
        [
            torch.cos(az) * math.cos(el),
            torch.sin(az) * math.cos(el),
            torch.full_like(az, math.sin(el)),
        ],
        -1,
    )
    return look_at(eyes, target.expand(n, 3))


def cube_points(half=0.5, per_edge=12):
    """Points along the 12 edges of an axis-aligned cube, plus a marker on its +x face."""
    s = torch.linspace(-half, half, per_edge)
    pts = []
    for a in range(3):
        for u in (-half, half):
            for w in (-half, half):
                p = torch.zeros(per_edge, 3)
                p[:, a] = s
                p[:, (a + 1) % 3], p[:, (a + 2) % 3] = u, w
                pts.append(p)
    return torch.cat(pts)


R_w, t_w = orbit_cameras(5)
centers = camera_centers(R_w, t_w)
cube = cube_points()
# the rows of R are the camera's axes in world coordinates: row 2, the viewing direction,
# points from each camera centre to the cube's centre (the origin)
assert torch.allclose(R_w[:, 2], -centers / centers.norm(dim=-1, keepdim=True), atol=1e-12)
# every camera sees the object's centre straight ahead: camera coordinates (0, 0, distance)
x_cam = (R_w @ torch.zeros(3)) + t_w
assert torch.allclose(x_cam[:, :2], torch.zeros(5, 2), atol=1e-12) and (x_cam[:, 2] > 0).all()

# %% [markdown]
# From images alone, only the cameras' poses **relative to each other** can be recovered: the
# world's origin, orientation and scale are arbitrary. The relative pose of camera j with
# respect to camera i maps camera-i coordinates to camera-j coordinates:
# `R_ij = R_j R_i^T`, `t_ij = t_j - R_ij t_i`.
#
# SparsePose therefore states every pose set in a **canonical frame**: the paper moves the
# world so that camera 0 is at the identity (`R_0 = I`, `t_0 = 0`), and the model predicts
# the other cameras relative to it. That leaves the scale free, and the paper does not say how
# it fixes it. This package adds a rule of its own (`docs/conventions.md`, "Canonical
# frame"): the world is also scaled so that camera 0 is at distance 1 from the point where
# all principal (optical) axes come closest together, their least-squares intersection. One
# function does both: `canonicalize`.

# %%
R_01, t_01 = relative_pose(R_w[0], t_w[0], R_w[1], t_w[1])
p_world = torch.tensor([0.2, -0.1, 0.3])
x0 = R_w[0] @ p_world + t_w[0]
x1 = R_w[1] @ p_world + t_w[1]
assert torch.allclose(R_01 @ x0 + t_01, x1, atol=1e-12)  # camera 0 coords -> camera 1 coords

R_c, t_c, s = canonicalize(R_w, t_w, return_scale=True)
p_c = principal_ray_intersection(R_c, t_c)
print(
    "canonical camera 0: R =",
    (R_c[0].numpy().round(6) + 0.0).tolist(),
    " t =",
    (t_c[0].numpy().round(6) + 0.0).tolist(),
)
print(
    f"principal-ray intersection in the canonical frame: {p_c.numpy().round(4) + 0.0}, "
    f"distance {float(p_c.norm()):.4f}"
)
print(f"scale applied to the world: {float(s):.4f} (= 1 / orbit radius 3)")
assert torch.allclose(R_c[0], torch.eye(3), atol=1e-12) and torch.allclose(
    t_c[0], torch.zeros(3), atol=1e-12
)
assert math.isclose(float(p_c.norm()), 1.0, rel_tol=1e-10)
# all cameras look at the cube's centre, so the intersection is straight ahead of camera 0
assert torch.allclose(p_c, torch.tensor([0.0, 0.0, 1.0]), atol=1e-10)
# relative poses are unchanged by canonicalization, up to the scale on translations
R_01c, t_01c = relative_pose(R_c[0], t_c[0], R_c[1], t_c[1])
assert torch.allclose(R_01c, R_01, atol=1e-12) and torch.allclose(t_01c, s * t_01, atol=1e-12)

# %% [markdown]
# The same five cameras in the world frame (left) and in the canonical frame (right): the
# shape of the rig is the same, only the frame it is written in changed. In the canonical
# frame, camera 0 sits at the origin looking along +z, and the object's centre is at (0, 0, 1).
# (The canonical frame is camera 0's OpenCV frame, whose +y points down, so the right panel
# is turned to put -y on top; `viz.view_camera_frame` does that without mirroring.)

# %%
fig, (ax_w, ax_c) = viz.subplots_3d(2, size=4.2)
colors = plt.cm.viridis(torch.linspace(0, 0.9, 5).numpy())
viz.plot_points(ax_w, cube, color="0.4")
viz.plot_frustums(ax_w, R_w, t_w, scale=0.6, color=colors, annotate=True)
viz.set_axes_equal(ax_w, torch.cat([centers, cube]))
ax_w.set_title("world frame", fontsize=10)
# the cube in the canonical frame: x -> s (R_0 x + t_0)
cube_c = s * (cube @ R_w[0].T + t_w[0])
viz.plot_points(ax_c, cube_c, color="0.4")
viz.plot_frustums(ax_c, R_c, t_c, scale=0.2, color=colors, annotate=True)
viz.set_axes_equal(ax_c, torch.cat([camera_centers(R_c, t_c), cube_c]))
ax_c.set_title("canonical frame (camera 0 = identity)", fontsize=10)
viz.view_camera_frame(ax_c)  # camera 0's image-up (-y) on top
for ax in (ax_w, ax_c):
    ax.set_xlabel("x"), ax.set_ylabel("y"), ax.set_zlabel("z")
    ax.tick_params(labelsize=7)
    ax.locator_params(nbins=4)
fig.tight_layout()
plt.show()

# %% [markdown]
# The canonical frame does not depend on the world we started from. Move the whole world by
# any similarity `x -> a Q x + u` (rotation Q, scale a > 0, shift u). The same cameras then
# have poses `R' = R Q^T`, `t' = a t - R Q^T u` (the camera sees the same image; its
# coordinates are scaled by a). Canonicalizing gives back exactly the same poses.


# %%
def transform_world(R, t, a, Q, u):
    """Poses of the same cameras after the world moves by x -> a Q x + u (a > 0)."""
    R_new = R @ Q.T
    t_new = a * t - (R_new @ u[..., None])[..., 0]
    return R_new, t_new


Q = random_rotations(1, generator=gen, dtype=torch.float64)[0]
a, u = 7.5, torch.tensor([10.0, -4.0, 2.0])
R_moved, t_moved = transform_world(R_w, t_w, a, Q, u)
# the new world point of the cube's corner has the same camera coordinates (times a)
corner = cube[0]
assert torch.allclose(
    R_moved @ (a * Q @ corner + u) + t_moved, a * (R_w @ corner + t_w), atol=1e-10
)
R_c2, t_c2 = canonicalize(R_moved, t_moved)
assert torch.allclose(R_c2, R_c, atol=1e-10) and torch.allclose(t_c2, t_c, atol=1e-10)
print(
    "canonical poses after a similarity of the world: unchanged (max difference "
    f"{float(torch.cat([(R_c2 - R_c).flatten(), (t_c2 - t_c).flatten()]).abs().max()):.1e})"
)

# %% [markdown]
# ## 7. Three camera conventions on one scene
#
# Datasets and libraries disagree on what a pose means. This package is OpenCV inside and
# converts at the edges, in `sparsepose_lite.cameras` and nowhere else:
#
# | convention | maps | camera axes |
# |---|---|---|
# | **OpenCV** (this package, COLMAP) | world → camera, `x_cam = R x + t` | x right, y down, z fwd |
# | **PyTorch3D / CO3D** | world → camera, rows: `X_cam = X @ R + T` | X left, Y up, Z fwd |
# | **OpenGL / NeRF** (nerfstudio) | camera → world 4×4 matrix | x right, y up, z backward |
#
# Below, three of our cameras are drawn three times, each with the axes its convention
# assigns: for OpenCV the rows of `R`; for PyTorch3D the **columns** of its `R` (row-vector
# convention); for OpenGL the first three columns of the camera-to-world matrix. The frustums
# (grey, with the triangle on the image's top edge) are the same in all panels: same cameras,
# three ways of writing them.

# %%
H, W = 96, 128
K = intrinsics_matrix(100.0, 100.0, (W - 1) / 2, (H - 1) / 2)
R3, t3 = R_w[[0, 2, 4]], t_w[[0, 2, 4]]
K3 = K.expand(3, 3, 3)

# OpenCV -> PyTorch3D (CO3D's annotation format, NDC intrinsics) and -> OpenGL camera-to-world
R_p3d, T_p3d, focal_ndc, pp_ndc = pytorch3d_from_opencv(K3, R3, t3, (H, W), "ndc_isotropic")
c2w_gl = opengl_c2w_from_opencv(R3, t3)

c_cv, axes_cv = viz.camera_axes_world(R3, t3)
c_p3d = (-T_p3d[:, None, :] @ R_p3d.transpose(-1, -2))[:, 0]  # X_cam = 0  =>  X = -T R^T
axes_p3d = R_p3d.transpose(-1, -2)  # row k = column k of R: the direction of camera axis k
c_gl, axes_gl = c2w_gl[:, :3, 3], c2w_gl[:, :3, :3].transpose(-1, -2)

panels = [
    ("OpenCV: x right, y down, z fwd", c_cv, axes_cv, "xyz"),
    ("PyTorch3D: X left, Y up, Z fwd", c_p3d, axes_p3d, "XYZ"),
    ("OpenGL: x right, y up, z back", c_gl, axes_gl, "xyz"),
]
fig, axs = viz.subplots_3d(3, size=3.8)
for ax, (title, c, ax_dirs, names) in zip(axs, panels, strict=True):
    viz.plot_points(ax, cube, color="0.4")
    viz.plot_frustums(ax, R3, t3, K3, (H, W), scale=0.8, color="0.6")
    viz.plot_camera_axes(ax, c, ax_dirs, length=0.9, labels=names)
    viz.set_axes_equal(ax, torch.cat([torch.as_tensor(c), cube]), margin=0.25)
    ax.view_init(elev=35, azim=-30)
    ax.set_title(title, fontsize=10)
    ax.set_xlabel("x (world)"), ax.set_ylabel("y (world)"), ax.set_zlabel("z", labelpad=-2)
    ax.tick_params(labelsize=7)
    ax.locator_params(nbins=4)
fig.tight_layout()
plt.show()

# %% [markdown]
# What the picture shows, as checks: all three put the cameras at the same centres; PyTorch3D's
# X and Y are OpenCV's x and y flipped, its Z the same; OpenGL keeps x and flips y and z.

# %%
c_cv = torch.as_tensor(c_cv)
axes_cv = torch.as_tensor(axes_cv)
assert torch.allclose(c_p3d, c_cv, atol=1e-10) and torch.allclose(c_gl, c_cv, atol=1e-10)
flip_p3d, flip_gl = torch.tensor([-1.0, -1.0, 1.0]), torch.tensor([1.0, -1.0, -1.0])
assert torch.allclose(axes_p3d, flip_p3d[:, None] * axes_cv, atol=1e-12)
assert torch.allclose(axes_gl, flip_gl[:, None] * axes_cv, atol=1e-12)

# the conversions are exact inverses of each other ...
K_b, R_b, t_b = opencv_from_pytorch3d(R_p3d, T_p3d, focal_ndc, pp_ndc, (H, W), "ndc_isotropic")
assert torch.allclose(K_b, K3) and torch.allclose(R_b, R3) and torch.allclose(t_b, t3)
R_b, t_b = opencv_from_opengl_c2w(c2w_gl)
assert torch.allclose(R_b, R3) and torch.allclose(t_b, t3)
K_b, R_b, t_b = opencv_from_colmap(*colmap_from_opencv(K3, R3, t3))
assert torch.allclose(K_b, K3) and torch.allclose(R_b, R3) and torch.allclose(t_b, t3)

# %% [markdown]
# ... and the strongest check: each convention, with its own projection formula, sends a
# world point to the **same pixel**.
#
# * OpenCV: `u ~ K (R x + t)`.
# * PyTorch3D: `X_cam = X @ R + T`, NDC `x_ndc = f X/Z + p` (+X left, +Y up); for
#   `ndc_isotropic` the image's outer edges are at NDC ±1 along the shorter side, so NDC 0 is
#   the image centre and pixels are `u = (W-1)/2 - s x_ndc`, `v = (H-1)/2 - s y_ndc`, `s` =
#   half the shorter side. (PyTorch3D's own `opencv_from_cameras_projection` writes `W/2`:
#   its pixel coordinates start at the image's corner, half a pixel from OpenCV's centres.)
# * OpenGL: `x_gl = c2w^{-1} x`, the camera looks along -z: `u = fx x_gl / (-z_gl) + cx`,
#   `v = -fy y_gl / (-z_gl) + cy`.

# %%
pts = torch.tensor([[0.5, 0.5, 0.5], [-0.5, 0.2, -0.3], [0.1, -0.4, 0.25]])
uv_cv, depth = project(pts, K3, R3, t3)

X_cam = pts[None] @ R_p3d + T_p3d[:, None, :]
ndc = focal_ndc[:, None, :] * X_cam[..., :2] / X_cam[..., 2:] + pp_ndc[:, None, :]
s_ndc = min(H, W) / 2
uv_p3d = torch.stack([(W - 1) / 2 - s_ndc * ndc[..., 0], (H - 1) / 2 - s_ndc * ndc[..., 1]], -1)

x_gl = (
    torch.linalg.inv(c2w_gl)[:, None] @ torch.cat([pts, torch.ones(3, 1)], -1)[None, ..., None]
)[..., :3, 0]
fx, cx, cy = K[0, 0], K[0, 2], K[1, 2]
uv_gl = torch.stack(
    [fx * x_gl[..., 0] / -x_gl[..., 2] + cx, -fx * x_gl[..., 1] / -x_gl[..., 2] + cy], -1
)

print("pixels of 3 points in camera 0 (OpenCV / PyTorch3D / OpenGL):")
for a_, b_, c_ in zip(uv_cv[0], uv_p3d[0], uv_gl[0], strict=True):
    print("  ", a_.numpy().round(2), b_.numpy().round(2), c_.numpy().round(2))
assert torch.allclose(uv_cv, uv_p3d, atol=1e-9) and torch.allclose(uv_cv, uv_gl, atol=1e-9)

# %% [markdown]
# ## 8. Why every metric is relative
#
# Since the world frame is unobservable, a correct reconstruction can come out in any frame:
# rotated, shifted, scaled. A metric that compared `R_pred` with `R_gt` directly would punish
# a perfect answer. So every metric of the paper compares only things a similarity of the
# world cannot change:
#
# * **RRA@θ** compares *relative* rotations `R_i R_j^T` (a world rotation Q gives
#   `R_i Q^T Q R_j^T`, unchanged);
# * **CC@τ** first aligns the predicted centres to the true ones by the best similarity
#   (Umeyama), then divides errors by the scene's size;
# * **t@0.2** compares translations after both pose sets are put in the canonical frame.
#
# Numerically: take ground truth, make a noisy "prediction", score it; then move the
# prediction, and separately the ground truth, by arbitrary similarities and score again.

# %%
C = 7
R_gt, t_gt = orbit_cameras(C, radius=3.0, arc_deg=300.0)
noise = axis_angle_to_matrix(torch.deg2rad(torch.tensor(8.0)) * torch.randn(C, 3, generator=gen))
R_pred = noise @ R_gt
t_pred = t_gt + 0.25 * torch.randn(C, 3, generator=gen)

before = camera_metrics(R_pred, t_pred, R_gt, t_gt)
R_pm, t_pm = transform_world(
    R_pred,
    t_pred,
    0.1,
    random_rotations(1, generator=gen, dtype=torch.float64)[0],
    torch.tensor([5.0, 5.0, -1.0]),
)
R_gm, t_gm = transform_world(
    R_gt,
    t_gt,
    40.0,
    random_rotations(1, generator=gen, dtype=torch.float64)[0],
    torch.tensor([-3.0, 0.0, 8.0]),
)
after = camera_metrics(R_pm, t_pm, R_gm, t_gm)
print("metric      before  after")
for k in before:
    print(f"{k:10s}  {before[k]:.3f}   {after[k]:.3f}")
assert before == after

# not just the thresholded fractions: the underlying errors are the same numbers
for fn in (camera_center_errors, translation_errors):
    assert torch.allclose(fn(R_pred, t_pred, R_gt, t_gt), fn(R_pm, t_pm, R_gm, t_gm), atol=1e-8)
assert torch.allclose(
    pairwise_rotation_errors(R_pred, R_gt)[0], pairwise_rotation_errors(R_pm, R_gm)[0], atol=1e-8
)

# %% [markdown]
# And the other side of the coin: the ground truth itself, written in another world frame,
# scores perfectly, even though its absolute rotations are far from the originals.

# %%
metrics_same = camera_metrics(R_gm, t_gm, R_gt, t_gt)
abs_err = torch.rad2deg(geodesic_angle(R_gm, R_gt))
print(f"absolute rotation errors of the moved ground truth: {abs_err.numpy().round(1)} deg")
print("its metrics:", {k: round(v, 3) for k, v in metrics_same.items()})
assert all(v == 1.0 for v in metrics_same.values())
assert (abs_err > 5).all()

# %% [markdown]
# ## Summary
#
# * Rotations are the 3x3 matrices with `R^T R = I`, `det R = 1`; composition does not commute.
# * Unit quaternions `(w, x, y, z)` cover SO(3) twice (`q ~ -q`); the package returns `w >= 0`,
#   which is unique but jumps at 180°, so quaternion losses must be sign-invariant.
# * Axis-angle is minimal and good for small updates; the 6D form (two columns, then
#   Gram-Schmidt) is continuous and turns any 6 numbers into a rotation.
# * Rotation distance is the geodesic angle of `R1 R2^T`; compute it with `atan2`, not `acos`
#   of the trace, which in float32 reads every angle under ~0.02° as 0.
# * Poses are OpenCV world-to-camera. Only relative poses are observable; SparsePose's targets
#   live in the canonical frame: camera 0 = identity (the paper's rule) and the principal-ray
#   intersection at distance 1 (this package's rule for the scale, which the paper leaves
#   open). No similarity of the world changes it.
# * PyTorch3D flips x and y and uses row vectors; OpenGL stores camera-to-world with y and z
#   flipped. The conversions in `sparsepose_lite.cameras` are exact inverses and agree on pixels.
# * RRA, CC and t compare only relative quantities, so they are invariant to the world frame.
#
# ## Exercises
#
# Each exercise has a check cell: fill in the function (replace `None`), rerun the cell.
#
# **1.** Write `angle_from_quaternions(q1, q2)`: the geodesic angle (radians) between the
# rotations of two batches of unit quaternions `(N, 4)`, without building matrices. Mind the
# double cover: it must give the same answer for `q2` and `-q2`.

# %%
angle_from_quaternions = None  # your function here
angle_from_quaternions = reference_solution("01", "angle_from_quaternions", angle_from_quaternions)


def check_exercise_1(fn):
    g = torch.Generator().manual_seed(1)
    q1 = torch.nn.functional.normalize(torch.randn(200, 4, generator=g), dim=-1)
    q2 = torch.nn.functional.normalize(torch.randn(200, 4, generator=g), dim=-1)
    sign = torch.where(torch.rand(200, 1, generator=g) < 0.5, -1.0, 1.0)
    expected = geodesic_angle(quaternion_to_matrix(q1), quaternion_to_matrix(q2))
    assert torch.allclose(
        torch.as_tensor(fn(q1, sign * q2), dtype=expected.dtype), expected, atol=1e-6
    )
    print("exercise 1: correct")


if angle_from_quaternions is None:
    print("exercise 1: not attempted yet")
else:
    check_exercise_1(angle_from_quaternions)

# %% [markdown]
# **2.** A nerfstudio `transforms.json` gives you OpenGL camera-to-world matrices. Write
# `opencv_pose_from_nerf(c2w)` returning OpenCV world-to-camera `(R, t)` for a `(N, 4, 4)`
# batch, by hand (hint: flip two columns, then invert the rigid transform). The check compares
# with the package.

# %%
opencv_pose_from_nerf = None  # your function here
opencv_pose_from_nerf = reference_solution("01", "opencv_pose_from_nerf", opencv_pose_from_nerf)


def check_exercise_2(fn):
    R_ex, t_ex = orbit_cameras(6, radius=2.0, elevation_deg=40.0)
    R_ans, t_ans = fn(opengl_c2w_from_opencv(R_ex, t_ex))
    assert torch.allclose(torch.as_tensor(R_ans), R_ex, atol=1e-9)
    assert torch.allclose(torch.as_tensor(t_ans), t_ex, atol=1e-9)
    print("exercise 2: correct")


if opencv_pose_from_nerf is None:
    print("exercise 2: not attempted yet")
else:
    check_exercise_2(opencv_pose_from_nerf)

# %% [markdown]
# **3.** Canonicalize by hand: write `my_canonicalize(R, t)` for `(C, 3, 3)`, `(C, 3)` using
# only `relative_pose` (or the formulas of section 6) and `principal_ray_intersection`, then
# check it against `canonicalize` on a rig with a moved world. Bonus: why must the scale be
# computed *after* moving camera 0 to the identity, and would it change if it were computed
# before?

# %%
my_canonicalize = None  # your function here
my_canonicalize = reference_solution("01", "my_canonicalize", my_canonicalize)


def check_exercise_3(fn):
    R_ex, t_ex = orbit_cameras(4, radius=5.0, arc_deg=120.0, target=(1.0, 2.0, 0.0))
    R_ex, t_ex = transform_world(
        R_ex,
        t_ex,
        2.0,
        random_rotations(1, torch.Generator().manual_seed(3), torch.float64)[0],
        torch.ones(3),
    )
    R_ans, t_ans = fn(R_ex, t_ex)
    R_ref, t_ref = canonicalize(R_ex, t_ex)
    assert torch.allclose(torch.as_tensor(R_ans), R_ref, atol=1e-8)
    assert torch.allclose(torch.as_tensor(t_ans), t_ref, atol=1e-8)
    print("exercise 3: correct")


if my_canonicalize is None:
    print("exercise 3: not attempted yet")
else:
    check_exercise_3(my_canonicalize)
