"""Frame windows: ``None`` is the whole orbit in every Python API, and ``0`` is refused there
with the fix named."""

import numpy as np
import pytest

from sparsepose_lite.data.dataset import OnTheFlyDataset, sample_frame_indices
from sparsepose_lite.data.heldout import heldout_dataset
from sparsepose_lite.data.windows import check_frame_window
from sparsepose_lite.evaluation import heldout_metrics


def test_windows_are_normalised():
    assert check_frame_window(None) is None
    assert check_frame_window(np.int64(6)) == 6 and type(check_frame_window(np.int64(6))) is int
    assert check_frame_window([6, None, 40]) == (6, None, 40)
    for bad, message in (
        (-1, "window -1"),
        (2.5, "window 2.5"),
        (True, "window True"),
        ([], "empty"),
    ):
        with pytest.raises(ValueError, match=message):
            check_frame_window(bad)


def test_zero_is_refused_everywhere_with_the_fix_named():
    fix = "frame_window: 0; pass None for the whole orbit"
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match=fix):
        sample_frame_indices(100, 3, rng, "random", 0)
    with pytest.raises(ValueError, match=fix):
        sample_frame_indices(100, 3, rng, "random", (6, 0))
    with pytest.raises(ValueError, match=fix):
        OnTheFlyDataset(num_views=3, length=2, n_frames=20, frame_window=0)
    with pytest.raises(ValueError, match=fix):
        heldout_dataset(3, 1, image_size=32, frame_window=0)
    with pytest.raises(ValueError, match=fix):
        heldout_metrics(lambda b, g: {}, views=(3,), sequences=1, image_size=32, frame_window=0)


def test_none_is_the_whole_orbit():
    # the held-out set without a window is the uniform protocol over the whole orbit; with
    # one, its views lie within that many consecutive frames
    whole = heldout_dataset(3, 1, image_size=32, n_frames=30)
    assert whole.protocol == "uniform" and whole.frame_window is None
    spans = [int(np.ptp(whole[i]["frame_indices"].numpy())) for i in range(4)]
    assert min(spans) >= 10  # 3 views evenly over 30 frames: 10 apart at least
    short = heldout_dataset(3, 1, image_size=32, n_frames=30, frame_window=6)
    assert short.protocol == "random"
    assert all(int(np.ptp(short[i]["frame_indices"].numpy())) < 6 for i in range(4))
