"""Joint inference over every view's yaw: the hypotheses that agree best with all pairs.

Each ordered pair ``(a, b)`` of views has a log-score ``L[a, b, s]`` for ``yaw_b - yaw_a = s``
bins (:mod:`sparsepose_lite.search.scores`). The yaws ``theta`` (bins, ``theta_0 = 0``) maximise

    sum over a != b of L[a, b, (theta_b - theta_a) mod NA]

which, as in RelPose's inference over rotation hypotheses, is a search over ``NA^(C-1)``
configurations. It is solved near-exactly by coordinate ascent: a greedy start (every view as
the root once; views join one at a time, best-supported first), then sweeps that set each view to
its best bin given all the others, until nothing changes. The best total over the roots wins.
With 180 bins and C <= 16 views this takes milliseconds.

By hand: four views with yaws 0, 30, 100 and 140 bins (of 180) and scores that peak there,
except that the pair (0, 2) alone points at 50 bins; the pairs through views 1 and 3 outvote it.

>>> NA, yaw = 180, [0, 30, 100, 140]
>>> L = torch.full((4, 4, NA), -10.0)
>>> for a in range(4):
...     for b in range(4):
...         L[a, b, (yaw[b] - yaw[a]) % NA] = 0.0
>>> L[0, 2] = L[2, 0] = -10.0
>>> L[0, 2, 50] = L[2, 0, -50 % NA] = 0.0
>>> joint_yaw_bins(L).tolist()
[0, 30, 100, 140]
"""

from __future__ import annotations

import torch

__all__ = [
    "SET_AGREEMENT_FLOOR",
    "VIEW_AGREEMENT_FLOOR",
    "joint_yaw_bins",
    "total_score",
    "view_agreement",
]

#: A photo set whose mean :func:`view_agreement` is below this: the search found no ground to
#: match, and its poses are a guess. Measured with the shipped checkpoint, C = 5, 16 sequences
#: of the held-out categories each (``python docs/experiments/search_agreement.py``): with the
#: world's ground the sets' means run 0.37 to 0.94 (RRA@15 80.6 %), with a plain background
#: -1.0 to 0.63 (RRA@15 13.8 %), 10 of those 16 below 0.3 and none of the world's.
SET_AGREEMENT_FLOOR = 0.3

#: A view whose :func:`view_agreement` is below this matched no other view's ground: the search
#: could not place it. Same measurement: the world's 80 views run 0.26 to 0.97, the plain
#: background's -1.0 to 0.71, 42 of those 80 below 0.2 and none of the world's.
VIEW_AGREEMENT_FLOOR = 0.2


def _support(L: torch.Tensor, theta: torch.Tensor, members: list[int], j: int) -> torch.Tensor:
    """``(NA,)`` log-score of every bin for view ``j`` given the yaws of ``members``."""
    NA = L.shape[-1]
    bins = torch.arange(NA)
    total = torch.zeros(NA, dtype=L.dtype)
    for i in members:
        if i != j:
            total += L[i, j][(bins - theta[i]) % NA] + L[j, i][(theta[i] - bins) % NA]
    return total


def total_score(L: torch.Tensor, theta: torch.Tensor) -> float:
    """The objective at yaw bins ``theta (C,)``."""
    C, _, NA = L.shape
    a, b = torch.meshgrid(torch.arange(C), torch.arange(C), indexing="ij")
    off = a != b
    return float(L[a[off], b[off], (theta[b[off]] - theta[a[off]]) % NA].sum())


def view_agreement(T: torch.Tensor, theta: torch.Tensor) -> torch.Tensor:
    """How well each view's yaw agrees with the others': the mean over its pairs (both ways)
    of the pair scores at the yaws found.

    Args:
        T: ``(C, C, NA)`` pair scores (:func:`~sparsepose_lite.search.scores.pairwise_yaw_scores`:
            masked NCC in [-1, 1], -1 where two views share too little ground).
        theta: ``(C,)`` yaw bins (:func:`joint_yaw_bins`).

    Returns:
        ``(C,)``: near 1 where a view's ground matches the others' at its yaw, near 0 (or -1)
        where it matches nothing (no textured ground in view).

    >>> T = torch.zeros(3, 3, 8, dtype=torch.float64)
    >>> T[0, 1, 2] = T[1, 0, 6] = 0.9  # views 0 and 1 agree on a yaw 2 bins apart
    >>> view_agreement(T, torch.tensor([0, 2, 5])).tolist()
    [0.45, 0.45, 0.0]
    """
    C, _, NA = T.shape
    a, b = torch.meshgrid(torch.arange(C), torch.arange(C), indexing="ij")
    at = T[a, b, (theta[b] - theta[a]) % NA]  # (C, C): pair (a, b) at the yaws found
    both = (at + at.T) / 2
    off = ~torch.eye(C, dtype=torch.bool)
    return (both * off).sum(1) / off.sum(1)


def joint_yaw_bins(L: torch.Tensor, max_sweeps: int = 10) -> torch.Tensor:
    """The yaw bins ``(C,)`` (view 0 at bin 0) that maximise the summed pair log-scores.

    Args:
        L: ``(C, C, NA)`` log-scores; ``L[a, b, s]`` for ``yaw_b - yaw_a = s`` bins.
        max_sweeps: coordinate-ascent sweeps after the greedy start.
    """
    C = L.shape[0]
    best, best_score = torch.zeros(C, dtype=torch.long), -float("inf")
    for root in range(C):
        theta = torch.zeros(C, dtype=torch.long)
        members = [root]
        while len(members) < C:  # greedy: the best-supported view joins next
            cands = [(float(s.max()), j, int(s.argmax()))
                     for j in range(C) if j not in members
                     for s in [_support(L, theta, members, j)]]  # fmt: skip
            _, j, v = max(cands)
            theta[j] = v
            members.append(j)
        for _ in range(max_sweeps):
            changed = False
            for j in range(C):
                v = int(_support(L, theta, list(range(C)), j).argmax())
                if v != int(theta[j]):
                    theta[j], changed = v, True
            if not changed:
                break
        score = total_score(L, theta)
        if score > best_score:
            best, best_score = (theta - theta[0]) % L.shape[-1], score
    return best
