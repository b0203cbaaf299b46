"""The starting cameras ``sparsepose-lite nvs`` knows besides the registry's methods, and its
default ``--methods`` (no torch: the command line reads them for ``--help``)."""

from __future__ import annotations

from ..baselines.registry import default_methods

#: ``gt`` is the true cameras of the inputs (the upper bound); the others are registry names.
GROUND_TRUTH = "gt"
#: ``gt`` and the registry's nvs methods: the floor, the learned methods, the classical ones.
DEFAULT_METHODS = [GROUND_TRUTH, *default_methods("nvs")]
