import math

import pytest
import torch

from sparsepose_lite.encoding import fourier_encode, fourier_encoding_dim


def test_hand_worked_values():
    x = torch.tensor([[0.25, -1.0]], dtype=torch.float64)
    e = fourier_encode(x, n_freqs=2)
    expected = [
        0.25,
        -1.0,
        math.sin(math.pi / 4),
        math.sin(-math.pi),
        math.cos(math.pi / 4),
        math.cos(-math.pi),
        math.sin(math.pi / 2),
        math.sin(-2 * math.pi),
        math.cos(math.pi / 2),
        math.cos(-2 * math.pi),
    ]
    assert torch.allclose(e, torch.tensor([expected], dtype=torch.float64), atol=1e-12)


def test_dims_and_no_input():
    x = torch.randn(4, 7, 3)
    assert fourier_encode(x, 6).shape == (4, 7, fourier_encoding_dim(3, 6))
    assert fourier_encode(x, 6, include_input=False).shape[-1] == 36
    assert fourier_encode(x, 0).shape[-1] == 3


def test_gradcheck_and_errors():
    x = torch.randn(3, 2, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(lambda a: fourier_encode(a, 3), (x,))
    with pytest.raises(ValueError, match="n_freqs"):
        fourier_encode(x, -1)
    with pytest.raises(ValueError, match="scalar"):
        fourier_encode(torch.tensor(1.0), 2)
