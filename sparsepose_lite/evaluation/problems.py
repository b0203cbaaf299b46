"""The evaluation's problems: which sequences, which views in which order, and the images and
the seed that each method is given.

``evaluate`` and the figures that re-run methods (``camera_centers``, ``lstm_steps``) take their
problems from :class:`EvaluationProblems`, so that a figure sees exactly what the evaluation
gave a method:

* Sequences: for each C, the first N sequences of each category (sorted by name) that have at
  least C frames (or N in all, taken from the categories in turn).
* Views: RelPose's uniform protocol -- C evenly spaced frames with a start offset and a view
  order drawn from a fixed per-sequence seed (:class:`~sparsepose_lite.data.CO3DDataset` in
  ``mode="eval"``): every method and every run sees the same C frames in the same order. With
  a ``frame_window`` W (short arcs), the C frames are drawn instead from W consecutive frames
  of the sequence (a window and frames fixed per sequence, as the view order is).
* Images: object-centred square crops at the method's ``image_size`` for methods that want
  them (``crop``; the learned model) or ignore the pixels (the floors, at
  :data:`DEFAULT_CROP_SIZE`); full frames at ``image_size`` for the others
  (:class:`~.frames.FrameSource`).
* Seed: :func:`problem_seed` of the evaluation seed, the sequence and C.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..data import co3d
from ..data.windows import check_frame_window
from .frames import FrameSource

# data.dataset and baselines' PoseProblem (they import torch) load inside the functions: this module
# is read by --help (sparsepose_lite.cli), which answers without torch.

#: Side of the crops given to methods that ignore the pixels, and of every case's sample.
DEFAULT_CROP_SIZE = 64


def problem_seed(seed: int, category: str, sequence_name: str, views: int) -> int:
    """The seed of one problem: a stable 31-bit hash, the same in every process.

    >>> problem_seed(0, "mug", "mug_s0_0000", 3) == problem_seed(0, "mug", "mug_s0_0000", 3)
    True
    """
    text = "/".join(map(str, (seed, category, sequence_name, views)))
    digest = hashlib.sha256(text.encode()).digest()
    return int.from_bytes(digest[:4], "little") & 0x7FFFFFFF


@dataclass(frozen=True)
class EvaluationCase:
    """One (C, sequence) of the evaluation.

    Attributes:
        views: C.
        index: the sequence's position in the root's sequence list (``dataset.sequences``).
        sequence: its :class:`~sparsepose_lite.data.co3d.SequenceIndex`.
    """

    views: int
    index: int
    sequence: Any = field(compare=False, repr=False)

    @property
    def category(self) -> str:
        return self.sequence.category

    @property
    def sequence_name(self) -> str:
        return self.sequence.sequence_name

    @property
    def name(self) -> str:
        """``"category/sequence C=5"``, for messages."""
        return f"{self.category}/{self.sequence_name} C={self.views}"


class EvaluationProblems:
    """The problems of an evaluation on one CO3D-format root (see the module docstring).

    The images of the last case asked for are kept, so that the methods evaluated one after
    the other on a case share them.

    Args:
        root: the root.
        categories: a subset of its categories (default: all, sorted).
        seed: the evaluation seed.
        frame_window: draw each case's views from this many consecutive frames (short arcs);
            ``None`` (the default): evenly spaced over the whole sequence.
    """

    def __init__(
        self,
        root: str | Path,
        categories: list[str] | None = None,
        seed: int = 0,
        frame_window: int | None = None,
    ) -> None:
        self.root = Path(root)
        self.categories = list(categories) if categories else co3d.list_categories(self.root)
        self.seed = int(seed)
        self.frame_window = check_frame_window(frame_window, "frame_window")
        if isinstance(self.frame_window, tuple):
            raise ValueError(f"frame_window: one window, not a mix, got {frame_window!r}")
        self.frames = FrameSource(self.root)
        self._datasets: dict[tuple[int, int], Any] = {}
        self._case: EvaluationCase | None = None
        self._cache: dict[Any, Any] = {}

    def dataset(self, views: int, size: int = DEFAULT_CROP_SIZE):
        """The :class:`~sparsepose_lite.data.CO3DDataset` of C = ``views`` with ``size`` crops."""
        from ..data.dataset import CO3DDataset

        if (views, size) not in self._datasets:
            self._datasets[views, size] = CO3DDataset(
                self.root,
                self.categories,
                num_views=views,
                image_size=size,
                mode="eval",
                protocol=None if self.frame_window is None else "random",
                seed=self.seed,
                frame_window=self.frame_window,
                check_files=False,
            )
        return self._datasets[views, size]

    def cases(self, views: int, sequences: int, per_category: bool = True) -> list[EvaluationCase]:
        """The cases of C = ``views``: the first ``sequences`` usable sequences of each category
        (``per_category``), or ``sequences`` in all, one category after the other in turn."""
        seqs = self.dataset(views).sequences
        chosen, per_cat = [], {}
        for index, s in enumerate(seqs):
            if per_cat.get(s.category, 0) >= sequences or len(s) < views:
                continue
            per_cat[s.category] = per_cat.get(s.category, 0) + 1
            chosen.append(index)
        if not per_category:
            by_cat: dict[str, list[int]] = {}
            for i in chosen:
                by_cat.setdefault(seqs[i].category, []).append(i)
            turns = [lst[k] for k in range(sequences) for lst in by_cat.values() if k < len(lst)]
            chosen = turns[:sequences]
        return [EvaluationCase(views, i, seqs[i]) for i in chosen]

    def _cached(self, case: EvaluationCase, key: Any, make):
        if case != self._case:
            self._case, self._cache = case, {}
        if key not in self._cache:
            self._cache[key] = make()
        return self._cache[key]

    def sample(self, case: EvaluationCase) -> dict[str, Any]:
        """The case's dataset sample at :data:`DEFAULT_CROP_SIZE`: ``frame_numbers``,
        ``frame_indices`` and the world-frame ground truth ``R (C, 3, 3)``, ``t (C, 3)``."""
        return self._cached(case, "sample", lambda: self.dataset(case.views)[case.index])

    def problem(self, case: EvaluationCase, method: Any):
        """The :class:`~sparsepose_lite.baselines.PoseProblem` that ``method`` is given.

        Args:
            case: the case.
            method: a :class:`~sparsepose_lite.baselines.PoseMethod`, or anything with its
                attributes ``crop``, ``needs_images`` and ``image_size``.
        """
        from ..baselines import PoseProblem

        if method.crop or not method.needs_images:
            size = method.image_size or DEFAULT_CROP_SIZE

            def crops():
                if size == DEFAULT_CROP_SIZE:
                    s = self.sample(case)
                else:
                    s = self.dataset(case.views, size)[case.index]
                return s["images"], s["K"]

            images, K = self._cached(case, ("crop", size), crops)
        else:
            positions = self.sample(case)["frame_indices"].tolist()
            images, K = self._cached(
                case,
                ("full", method.image_size),
                lambda: self.frames.frames(case.sequence, positions, method.image_size),
            )
        seed = problem_seed(self.seed, case.category, case.sequence_name, case.views)
        return PoseProblem(images, K, seed=seed, name=case.name)
