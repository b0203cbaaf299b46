"""Hypothesis strategies for rotations, including the hard cases near 0 and 180 degrees."""

import math

import numpy as np
import torch
from hypothesis import strategies as st

unit_vectors = (
    st.tuples(*[st.floats(-1, 1, allow_nan=False) for _ in range(3)])
    .map(np.array)
    .filter(lambda v: np.linalg.norm(v) > 1e-3)
    .map(lambda v: v / np.linalg.norm(v))
)

# angles: generic, tiny (near 0) and near pi
angles = st.one_of(
    st.floats(0.0, math.pi),
    st.floats(0.0, 1e-6),
    st.floats(math.pi - 1e-6, math.pi),
)


@st.composite
def axis_angles(draw):
    """An axis-angle vector (float64 tensor) whose angle is generic, near 0 or near pi."""
    return torch.tensor(draw(unit_vectors) * draw(angles), dtype=torch.float64)


def rodrigues(v: np.ndarray) -> np.ndarray:
    """Independent reference: Rodrigues' formula in numpy (float64)."""
    theta = np.linalg.norm(v)
    if theta < 1e-15:
        return np.eye(3)
    k = v / theta
    Kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(theta) * Kx + (1 - math.cos(theta)) * Kx @ Kx
