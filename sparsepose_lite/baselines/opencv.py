"""``opencv``: the textbook two-view pipeline, pair by pair, stitched along a spanning tree.

1. SIFT keypoints and descriptors per image (``cv2.SIFT_create``, grayscale uint8).
2. For every pair ``i < j``: nearest-two-neighbour matching with Lowe's ratio test; the
   essential matrix by RANSAC (``cv2.findEssentialMat`` on intrinsics-normalized points, so
   each image keeps its own K; the threshold is ``threshold_px`` divided by the focal length);
   ``cv2.recoverPose`` picks the one of four decompositions with the points in front of both
   cameras and gives ``x_j = R_ij x_i + t_ij`` with ``|t_ij| = 1``. A pair is *valid* when at
   least ``min_inliers`` matches survive the cheirality check. Degenerate point sets, on which
   OpenCV raises, count as failed pairs.
3. Rotations: chained along the **maximum spanning tree** of the inlier counts (the most
   trusted pairs), rooted at camera 0 (or the lowest camera of the tree when camera 0 has no
   valid pair): ``R_j = R_ij R_i``. Only the largest connected group of valid pairs is
   registered; cameras outside it are returned unregistered.
4. Centres: two views give the direction of the baseline, never its length. We place the
   cameras with the object-centric prior of the data (every camera looks at the object):
   camera ``k`` sits on its own optical axis through the world origin (the object),
   ``c_k = -lambda_k z_k`` (``z_k`` its viewing direction), so ``t_k = (0, 0, lambda_k)``, and
   the distances ``lambda`` are the linear least-squares solution of the baseline-direction
   constraints of *all* valid pairs, ``b_ij x (c_j - c_i) = 0``, with mean distance 1 and a
   weak pull towards equal distances where the pairs do not fix them.

>>> import torch
>>> from sparsepose_lite.baselines import get_method, PoseProblem
>>> blank = PoseProblem(images=torch.zeros(3, 3, 64, 64), K=torch.eye(3))
>>> get_method("opencv")(blank).registered.tolist()  # no features, no pairs: nothing registered
[False, False, False]
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import torch

from .base import PoseMethod, PoseProblem, PoseResult

__all__ = [
    "OpenCVTwoView",
    "PairGeometry",
    "detect_sift",
    "match_ratio",
    "two_view_pose",
    "maximum_spanning_tree",
    "chain_rotations",
    "object_centric_distances",
]


@dataclass
class PairGeometry:
    """The relative pose of camera j from camera i: ``x_j = R x_i + t``, ``|t| = 1``."""

    i: int
    j: int
    R: np.ndarray
    t: np.ndarray
    inliers: int
    matches: int


def _gray_uint8(image: torch.Tensor) -> np.ndarray:
    """``(3, H, W)`` float [0, 1] -> ``(H, W)`` uint8 grayscale."""
    rgb = (
        (image.detach().cpu().clamp(0, 1).permute(1, 2, 0).numpy() * 255.0).round().astype(np.uint8)
    )
    return cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)


def detect_sift(
    images: torch.Tensor, max_features: int = 4000
) -> list[tuple[np.ndarray, np.ndarray]]:
    """SIFT keypoints ``(N_i, 2)`` (pixel coordinates, OpenCV) and descriptors ``(N_i, 128)``.

    Args:
        images: ``(C, 3, H, W)`` float in [0, 1].
        max_features: the strongest this many per image.
    """
    sift = cv2.SIFT_create(nfeatures=max_features)
    out = []
    for img in images:
        kps, desc = sift.detectAndCompute(_gray_uint8(img), None)
        xy = np.array([k.pt for k in kps], dtype=np.float64).reshape(-1, 2)
        desc = np.zeros((0, 128), np.float32) if desc is None else desc.astype(np.float32)
        out.append((xy, desc))
    return out


def match_ratio(desc_i: np.ndarray, desc_j: np.ndarray, ratio: float = 0.8) -> np.ndarray:
    """Indices ``(M, 2)`` of matches ``i -> j`` that pass Lowe's ratio test."""
    if len(desc_i) < 2 or len(desc_j) < 2:
        return np.zeros((0, 2), np.int64)
    knn = cv2.BFMatcher(cv2.NORM_L2).knnMatch(desc_i, desc_j, k=2)
    good = [
        (m[0].queryIdx, m[0].trainIdx)
        for m in knn
        if len(m) == 2 and m[0].distance < ratio * m[1].distance
    ]
    return np.array(good, dtype=np.int64).reshape(-1, 2)


def _normalize(xy: np.ndarray, K: np.ndarray) -> np.ndarray:
    h = np.concatenate([xy, np.ones((len(xy), 1))], 1) @ np.linalg.inv(K).T
    return np.ascontiguousarray(h[:, :2] / h[:, 2:])


def two_view_pose(
    xy_i: np.ndarray,
    xy_j: np.ndarray,
    K_i: np.ndarray,
    K_j: np.ndarray,
    threshold_px: float = 1.0,
    confidence: float = 0.999,
) -> tuple[np.ndarray, np.ndarray, int] | None:
    """Relative pose from matched pixels ``(M, 2)`` of two cameras: ``(R_ij, t_ij, inliers)``.

    ``None`` when OpenCV finds no essential matrix or raises on a degenerate point set.
    """
    if len(xy_i) < 5:
        return None
    p_i, p_j = _normalize(xy_i, K_i), _normalize(xy_j, K_j)
    f = 0.25 * (K_i[0, 0] + K_i[1, 1] + K_j[0, 0] + K_j[1, 1])
    eye = np.eye(3)
    try:
        E, mask = cv2.findEssentialMat(
            p_i, p_j, eye, method=cv2.RANSAC, prob=confidence, threshold=threshold_px / f
        )
        if E is None or mask is None:
            return None
        best = None
        for k in range(E.shape[0] // 3):  # the five-point solver may return several
            n, R, t, _ = cv2.recoverPose(E[3 * k : 3 * k + 3], p_i, p_j, eye, mask=mask.copy())
            if best is None or n > best[2]:
                best = (R, t[:, 0], int(n))
    except cv2.error:
        return None
    return best


def maximum_spanning_tree(
    num_nodes: int, edges: list[tuple[int, int, float]]
) -> list[tuple[int, int]]:
    """Kruskal on descending weights: the edges ``(i, j)`` of a maximum spanning forest.

    >>> maximum_spanning_tree(3, [(0, 1, 5.0), (1, 2, 9.0), (0, 2, 7.0)])
    [(1, 2), (0, 2)]
    """
    parent = list(range(num_nodes))

    def find(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    tree = []
    for i, j, _ in sorted(edges, key=lambda e: -e[2]):
        ri, rj = find(i), find(j)
        if ri != rj:
            parent[ri] = rj
            tree.append((i, j))
    return tree


def chain_rotations(
    num_cameras: int, pairs: dict[tuple[int, int], PairGeometry], tree: list[tuple[int, int]]
) -> tuple[dict[int, np.ndarray], int | None]:
    """Rotations of the largest tree component, world = the root camera: ``R_j = R_ij R_i``.

    The root is camera 0 when it is in the largest component (ties go to the component of the
    lower camera), otherwise the lowest camera of the component.

    Returns:
        ``{camera: R (3, 3)}`` and the root (``None`` when there is no edge).
    """
    adj: dict[int, list[int]] = {k: [] for k in range(num_cameras)}
    for i, j in tree:
        adj[i].append(j)
        adj[j].append(i)
    seen: set[int] = set()
    components = []
    for k in range(num_cameras):
        if k not in seen and adj[k]:
            comp, stack = [], [k]
            seen.add(k)
            while stack:
                a = stack.pop()
                comp.append(a)
                for b in adj[a]:
                    if b not in seen:
                        seen.add(b)
                        stack.append(b)
            components.append(sorted(comp))
    if not components:
        return {}, None
    comp = max(components, key=lambda c: (len(c), -c[0]))
    root = comp[0]
    rot = {root: np.eye(3)}
    queue = [root]
    while queue:
        a = queue.pop(0)
        for b in adj[a]:
            if b in rot:
                continue
            g = pairs[(min(a, b), max(a, b))]
            R_ab = g.R if g.i == a else g.R.T  # maps camera-a coordinates to camera-b ones
            rot[b] = R_ab @ rot[a]
            queue.append(b)
    return rot, root


def object_centric_distances(
    rot: dict[int, np.ndarray], pairs: list[PairGeometry], prior_weight: float = 1e-2
) -> dict[int, float]:
    """Camera distances ``lambda_k`` to the object for centres ``c_k = -lambda_k z_k``.

    Least squares over the baseline directions of the pairs (``b_ij x (c_j - c_i) = 0``, with
    ``b_ij = -R_i^T R_ij^T t_ij`` the world direction from centre i to centre j), plus
    ``prior_weight * (lambda_k - 1)`` rows; normalized to mean 1, clamped to [0.2, 5].
    """
    cams = sorted(rot)
    col = {k: n for n, k in enumerate(cams)}
    rows, rhs = [], []
    for g in pairs:
        if g.i not in rot or g.j not in rot:
            continue
        b = -rot[g.i].T @ g.R.T @ g.t
        b = b / max(np.linalg.norm(b), 1e-12)
        block = np.zeros((3, len(cams)))
        block[:, col[g.i]] = np.cross(b, rot[g.i][2])  # from c_i = -lambda_i z_i
        block[:, col[g.j]] = -np.cross(b, rot[g.j][2])
        rows.append(block)
        rhs.append(np.zeros(3))
    rows.append(prior_weight * np.eye(len(cams)))
    rhs.append(prior_weight * np.ones(len(cams)))
    lam = np.linalg.lstsq(np.concatenate(rows), np.concatenate(rhs), rcond=None)[0]
    lam = np.clip(lam / max(lam.mean(), 1e-6), 0.2, 5.0)
    return {k: float(lam[col[k]]) for k in cams}


class OpenCVTwoView(PoseMethod):
    """SIFT, ratio test, RANSAC essential matrix, recoverPose per pair, max-spanning-tree chaining.

    Args:
        max_features: SIFT keypoints per image.
        ratio: Lowe's ratio-test threshold.
        threshold_px: RANSAC threshold in pixels.
        min_inliers: a pair with fewer cheirality inliers is not used.
        image_size: the square side the evaluator renders for it (512: SIFT needs detail).
    """

    crop = False

    def __init__(
        self,
        max_features: int = 4000,
        ratio: float = 0.8,
        threshold_px: float = 1.0,
        min_inliers: int = 20,
        image_size: int = 512,
    ) -> None:
        self.max_features = int(max_features)
        self.ratio = float(ratio)
        self.threshold_px = float(threshold_px)
        self.min_inliers = int(min_inliers)
        self.image_size = int(image_size)

    def predict(self, problem: PoseProblem) -> PoseResult:
        C = problem.num_views
        cv2.setRNGSeed(int(problem.seed) & 0x7FFFFFFF)  # RANSAC: same seed, same output
        K = problem.K.double().cpu().numpy()
        feats = detect_sift(problem.images, self.max_features)
        pairs: dict[tuple[int, int], PairGeometry] = {}
        for i in range(C):
            for j in range(i + 1, C):
                m = match_ratio(feats[i][1], feats[j][1], self.ratio)
                if len(m) < self.min_inliers:
                    continue
                res = two_view_pose(
                    feats[i][0][m[:, 0]], feats[j][0][m[:, 1]], K[i], K[j], self.threshold_px
                )
                if res is not None and res[2] >= self.min_inliers:
                    pairs[(i, j)] = PairGeometry(i, j, res[0], res[1], res[2], len(m))
        tree = maximum_spanning_tree(C, [(i, j, g.inliers) for (i, j), g in pairs.items()])
        rot, root = chain_rotations(C, pairs, tree)
        dist = object_centric_distances(rot, list(pairs.values())) if rot else {}
        R = torch.eye(3, dtype=torch.float64).repeat(C, 1, 1)
        t = torch.zeros(C, 3, dtype=torch.float64)
        reg = torch.zeros(C, dtype=torch.bool)
        for k, Rk in rot.items():
            R[k] = torch.from_numpy(Rk)
            t[k, 2] = dist[k]
            reg[k] = True
        info = {
            "features": [len(f[0]) for f in feats],
            "valid_pairs": len(pairs),
            "inliers": {f"{i}-{j}": g.inliers for (i, j), g in pairs.items()},
            "root": root,
        }
        return PoseResult(R, t, reg, info=info)
