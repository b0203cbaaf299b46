"""One interface for every pose method, and the registry that finds a method by name.

A method takes a :class:`PoseProblem` -- the C images of one object (in a shuffled order) and
their pixel intrinsics -- and returns a :class:`PoseResult`: OpenCV world-to-camera poses in
any world frame (the metrics are invariant to a similarity of the world), which cameras it
registered, and how long it took. A camera a method could not place is returned with
``registered[i] = False`` (its pose entries are ignored by the metrics and count as wrong).

Methods are created by name with :func:`get_method`, from the one list of methods
(:mod:`.registry`: the built-ins' modules, and heavy libraries such as ``cv2`` or
``pycolmap``, are imported only when the method is asked for). A module adds its own with
:func:`register_method`::

    @register_method("mine", needs_checkpoint=True)
    class MyMethod(PoseMethod):
        def __init__(self, checkpoint, seed=0): ...
        def predict(self, problem): ...

>>> import torch
>>> method = get_method("identity")
>>> problem = PoseProblem(images=torch.zeros(3, 3, 8, 8), K=torch.eye(3).expand(3, 3, 3))
>>> result = method(problem)
>>> tuple(result.R.shape), result.registered.tolist()
((3, 3, 3), [True, True, True])
"""

from __future__ import annotations

import importlib
import time
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import torch

from ..model import has_search_stage
from .registry import (
    _REGISTRY,  # noqa: F401 (tests scratch it)
    MethodInfo,
    method_spec,
    optional_libraries,
    register,
    registered_methods,
    search_methods,
)

__all__ = [
    "search_methods",
    "without_search_methods",
    "PoseProblem",
    "PoseResult",
    "PoseMethod",
    "MethodInfo",
    "register_method",
    "get_method",
    "method_info",
    "available_methods",
    "MethodUnavailable",
    "NonFinitePoses",
    "optional_libraries",
    "usable_methods",
]


@dataclass
class PoseProblem:
    """The input of every method: C images of one object with known intrinsics.

    Attributes:
        images: ``(C, 3, H, W)`` float in [0, 1], in the (shuffled) order the method sees.
        K: ``(C, 3, 3)`` pixel intrinsics (OpenCV: the top-left pixel centre is ``(0, 0)``).
        seed: seed for any randomness of the method (same seed, same output).
        name: for messages (e.g. ``"mug/mug_s0_0003 C=5"``).
    """

    images: torch.Tensor
    K: torch.Tensor
    seed: int = 0
    name: str = ""

    def __post_init__(self) -> None:
        self.images = torch.as_tensor(self.images)
        self.K = torch.as_tensor(self.K)
        if self.images.dim() != 4 or self.images.shape[1] != 3:
            raise ValueError(f"images: expected shape (C, 3, H, W), got {tuple(self.images.shape)}")
        C = self.images.shape[0]
        if C < 2:
            raise ValueError(f"a pose problem needs at least 2 images, got {C}")
        if self.K.shape == (3, 3):
            self.K = self.K.expand(C, 3, 3)
        if self.K.shape != (C, 3, 3):
            raise ValueError(f"K: expected shape ({C}, 3, 3), got {tuple(self.K.shape)}")

    @classmethod
    def from_dict(cls, sample: dict[str, Any], seed: int = 0, name: str = "") -> PoseProblem:
        """From a dataset sample (a dict with ``images`` and ``K``; other keys are ignored)."""
        for key in ("images", "K"):
            if key not in sample:
                raise ValueError(f"a pose problem needs the key {key!r}; got keys {sorted(sample)}")
        return cls(images=sample["images"], K=sample["K"], seed=seed, name=name)

    @property
    def num_views(self) -> int:
        return int(self.images.shape[0])

    @property
    def image_size(self) -> tuple[int, int]:
        """``(H, W)``."""
        return int(self.images.shape[-2]), int(self.images.shape[-1])


@dataclass
class PoseResult:
    """The output of every method.

    Attributes:
        R: ``(C, 3, 3)`` float64 world-to-camera rotations (identity where unregistered).
        t: ``(C, 3)`` float64 translations (zero where unregistered).
        registered: ``(C,)`` bool.
        seconds: wall-clock time of the method's :meth:`PoseMethod.predict`.
        info: method-specific diagnostics (feature counts, inlier counts, ...), JSON-friendly.
    """

    R: torch.Tensor
    t: torch.Tensor
    registered: torch.Tensor
    seconds: float = 0.0
    info: dict[str, Any] = field(default_factory=dict)


class PoseMethod(ABC):
    """Base class of all methods: subclasses implement :meth:`predict`.

    Class attributes a subclass may set:
        name: the registry name.
        image_size: the square image side the method wants, or ``None`` when the images do
            not matter (the floors); the evaluator renders or resizes to it.
        crop: ``True`` if the method wants object-centred square crops (as the learned model
            is trained on), ``False`` for full frames (the classical methods, which also use
            the surroundings).
        needs_images: ``False`` if :meth:`predict` never looks at the pixels (the evaluator
            may then pass tiny images).
    """

    name: str = "?"
    image_size: int | None = None
    crop: bool = False
    needs_images: bool = True

    @abstractmethod
    def predict(self, problem: PoseProblem) -> PoseResult:
        """Poses of the problem's C cameras (``seconds`` is filled in by :meth:`__call__`)."""

    def __call__(self, problem: PoseProblem) -> PoseResult:
        """Run :meth:`predict`, time it, and check and normalize its output."""
        if not isinstance(problem, PoseProblem):
            problem = PoseProblem.from_dict(problem)
        t0 = time.perf_counter()
        out = self.predict(problem)
        seconds = time.perf_counter() - t0
        C = problem.num_views
        R = torch.as_tensor(out.R, dtype=torch.float64)
        t = torch.as_tensor(out.t, dtype=torch.float64)
        reg = torch.as_tensor(out.registered, dtype=torch.bool)
        if R.shape != (C, 3, 3) or t.shape != (C, 3) or reg.shape != (C,):
            raise ValueError(
                f"{self.name}: expected R (C, 3, 3), t (C, 3), registered (C,) with C = {C}, got "
                f"{tuple(R.shape)}, {tuple(t.shape)}, {tuple(reg.shape)}"
            )
        ok = torch.isfinite(R).flatten(1).all(1) & torch.isfinite(t).all(1)
        reg = reg & ok  # a non-finite pose is a failure, never a crash in the metrics
        R = torch.where(reg[:, None, None], R, torch.eye(3, dtype=R.dtype))
        t = torch.where(reg[:, None], t, torch.zeros_like(t))
        return PoseResult(R, t, reg, seconds, dict(out.info))

    def __repr__(self) -> str:
        cls = type(self).__name__
        return f"{cls}(name={self.name!r}, image_size={self.image_size}, crop={self.crop})"


# ----------------------------------------------------------------------------- registry


def register_method(
    name: str,
    needs_checkpoint: bool = False,
    description: str = "",
    replace: bool = False,
    **fields: Any,
) -> Callable:
    """Decorator that registers a :class:`PoseMethod` subclass (or any factory) under ``name``.

    Args:
        name: the name used by :func:`get_method` and ``evaluate --methods``.
        needs_checkpoint: the factory takes a ``checkpoint`` keyword (a path).
        description: one line; default: the first line of the factory's docstring.
        replace: allow re-registering an existing name (otherwise ``ValueError``).
        fields: the other fields of :class:`~.registry.MethodInfo` (``kind``, ``color``,
            ``label``, ``needs_search``, ``requires``, ``defaults``).
    """

    def deco(factory: Callable[..., PoseMethod]) -> Callable[..., PoseMethod]:
        doc = description or ((factory.__doc__ or "").strip().splitlines() or [""])[0]
        register(MethodInfo(name, factory, needs_checkpoint, doc, **fields), replace=replace)
        if isinstance(factory, type) and issubclass(factory, PoseMethod):
            factory.name = name
        return factory

    return deco


class MethodUnavailable(ValueError):
    """A known method whose module, or a library it needs, is not installed."""


class NonFinitePoses(ValueError):
    """A method whose poses hold NaN or inf where it placed every camera (a learned method's
    broken weights): the evaluation records the sequence as failed (``failed``: :attr:`reason`),
    ``predict`` refuses it."""

    #: What a record of such a sequence says it failed of.
    reason = "non-finite poses"


def _factory(info: MethodInfo) -> Callable[..., PoseMethod]:
    """The factory of ``info``, importing its module if it is named as ``"module:attribute"``.

    Raises:
        MethodUnavailable: the module or a library it needs is missing (names what to install).
    """
    if not isinstance(info.factory, str):
        return info.factory
    module, _, attribute = info.factory.partition(":")
    try:
        factory = getattr(importlib.import_module(module), attribute)
    except ModuleNotFoundError as err:
        if err.name and (module == err.name or module.startswith(err.name + ".")):
            raise MethodUnavailable(
                f"method {info.name!r} is not available in this install: its module "
                f"{module} is missing"
            ) from err
        extra = {lib: e for lib, e in optional_libraries().values()}.get(err.name or "")
        raise MethodUnavailable(
            f"method {info.name!r} needs the module {err.name!r}, which is not installed"
            + (f" (pip install 'sparsepose-lite[{extra}]')" if extra else "")
        ) from err
    if isinstance(factory, type) and issubclass(factory, PoseMethod):
        factory.name = info.name
    return factory


def method_info(name: str) -> MethodInfo:
    """The registry entry of ``name``, once its module imports (:func:`~.registry.method_spec`
    reads the entry without importing anything).

    Raises:
        MethodUnavailable: a method whose module or library is missing (names what to
            install); a ``ValueError``.
        ValueError: unknown name.
    """
    info = method_spec(name)
    _factory(info)
    return info


def get_method(name: str, checkpoint: str | None = None, **options: Any) -> PoseMethod:
    """Build the method registered as ``name``.

    Args:
        name: e.g. ``"identity"``, ``"random"``, ``"opencv"``, ``"colmap"``, ``"sparsepose"``.
        checkpoint: path to weights, required by methods registered with ``needs_checkpoint``
            and ignored by the others.
        options: passed to the factory (e.g. ``min_inliers=20`` for ``opencv``).

    Raises:
        ValueError: unknown name, or a missing checkpoint for a method that needs one.
    """
    info = method_info(name)
    if info.needs_checkpoint:
        if checkpoint is None:
            raise ValueError(f"method {name!r} needs a checkpoint (--checkpoint PATH)")
        options["checkpoint"] = checkpoint
    return _factory(info)(**options)


def available_methods() -> list[str]:
    """Every registered name, sorted."""
    return sorted(registered_methods())


def usable_methods(names: list[str]) -> tuple[list[str], dict[str, str]]:
    """Split ``names`` into the methods this install can run and those it cannot.

    Args:
        names: registry names.

    Returns:
        The usable names (in the given order) and ``{name: why}`` for each method whose module
        or library is not installed (``why`` says what to install).

    Raises:
        ValueError: an unknown name (a typo is an error, not a method to skip).

    >>> usable_methods(["identity", "random"])
    (['identity', 'random'], {})
    """
    usable, missing = [], {}
    for name in names:
        try:
            method_info(name)
        except MethodUnavailable as err:
            missing[name] = str(err)
        else:
            usable.append(name)
    return usable, missing


def without_search_methods(methods: list[str], checkpoint) -> tuple[list[str], str | None]:
    """``methods`` without the search methods when ``checkpoint`` has no search stage, and
    the one-line reason (``None`` when none was dropped)."""
    search = search_methods()
    wanted = [m for m in methods if m in search]
    if not wanted:
        return list(methods), None

    if has_search_stage(checkpoint):
        return list(methods), None
    why = (
        f"{', '.join(wanted)}: {checkpoint} has no search stage "
        "(sparsepose-lite train --stage view-head makes one)"
    )
    return [m for m in methods if m not in search], why
