"""Collection settings for the whole suite (unit tests, docstring examples, notebooks).

The modules of the optional baselines import their library (``cv2``, ``pycolmap``) at the
top, so the docstring collector could not even import them without the ``opencv`` and
``colmap`` extras: those modules are left out then. Their unit tests in ``tests/baselines``
skip themselves, naming the missing module.
"""

import importlib.util

from sparsepose_lite.baselines.registry import method_spec, optional_libraries

collect_ignore = [
    method_spec(method).module.replace(".", "/") + ".py"
    for method, (module, _extra) in optional_libraries().items()
    if importlib.util.find_spec(module) is None
]
