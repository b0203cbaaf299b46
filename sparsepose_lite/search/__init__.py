"""The ground yaw search: wide-baseline initial poses from the ground each view sees.

**A departure from the paper.** SparsePose regresses the initial poses from global image
features (``T_init``); on this project's CPU budget that regression learns short baselines and
fails past about 60 degrees (``docs/learnability.md``, sections 14-16). This stage finds the
initial poses another way, and SparsePose's refiner then starts from them
(:mod:`sparsepose_lite.model.searched_poses`; the methods ``search`` and ``sparsepose-search``).

Its inductive biases, each measured with and without (``docs/learnability.md``, section 17;
``docs/experiments/search_ablations.py``):

* **a ground plane** under the object: the cameras of an object-centred capture all
  see the ground around the object's foot; resampled on a polar grid about the foot, in a frame
  that turns with the camera, two views' ground differs by a circular shift, their relative yaw;
* **gravity**: each view's up direction, from one frame, fixes the plane and the
  rest of the rotation (pitch and roll); only the yaw is searched.

Modules, bottom to top:

* :mod:`.polar` -- the ground frames, the polar grids, sampling them, poses from yaws;
* :mod:`.view_head` -- the CNN that reads one full frame's up direction, object foot and mask;
* :mod:`.scores` -- masked circular NCC of two views' warps over every yaw hypothesis;
* :mod:`.joint` -- joint inference over every view's yaw (coordinate ascent);
* :mod:`.stage` -- :class:`~.stage.GroundYawSearch`, the steps together.

The view head is trained with ``sparsepose-lite train --stage view-head`` (free labels of the
synthetic world); the rest has no weights.
"""

from .stage import GroundYawSearch, SearchConfig

__all__ = ["GroundYawSearch", "SearchConfig"]
