"""The one list of pose methods: each registered once, with everything a command asks of it.

An entry (:class:`MethodInfo`) says how to build the method (a factory, or ``"module:name"``
imported on first use, so that asking for ``identity`` never imports cv2, pycolmap or the
model), whether it loads weights and needs a search stage, its kind (a floor, a classical
baseline or a learned method), its colour and label in the figures, one line for ``--help``,
the optional library it needs, and the commands whose default ``--methods`` include it. The
command lines, the figures, ``reproduce`` and ``nvs`` all read this list; this module imports
nothing heavy, so ``--help`` can be written from it.

A new baseline is one module with a :class:`~sparsepose_lite.baselines.base.PoseMethod` and
one :func:`register` call (below for a built-in; or
:func:`~sparsepose_lite.baselines.base.register_method` on the class, from any module).

>>> registered_methods()[:4]
['identity', 'random', 'opencv', 'colmap']
>>> default_methods("evaluate"), method_spec("sparsepose").needs_checkpoint
(['identity', 'random', 'opencv', 'colmap'], True)
>>> default_methods("nvs")
['identity', 'init', 'sparsepose-sync', 'search', 'sparsepose-search', 'opencv', 'colmap']
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

__all__ = [
    "KINDS",
    "COMMANDS",
    "MethodInfo",
    "register",
    "method_spec",
    "find_method",
    "registered_methods",
    "default_methods",
    "floor_methods",
    "search_methods",
    "method_label",
    "methods_help",
    "optional_libraries",
]

#: What a method is: a floor (the accuracy of guessing), a classical baseline, a learned method.
KINDS = ("floor", "classical", "learned")

#: The commands with default ``--methods``, each with the order of the kinds in its default
#: (within a kind, the order of registration).
COMMANDS: dict[str, tuple[str, ...]] = {
    "evaluate": ("floor", "classical", "learned"),
    "reproduce": ("floor", "classical", "learned"),
    "nvs": ("floor", "learned", "classical"),
    "predict": ("learned",),
}


@dataclass(frozen=True)
class MethodInfo:
    """A registry entry: what a method is and how to build it.

    Attributes:
        name: the registry name (``evaluate --methods``, ``predict --method``).
        factory: called as ``factory(**options)`` (plus ``checkpoint=path`` when
            ``needs_checkpoint``) and returns a ``PoseMethod``; or ``"module:attribute"``,
            imported when the method is first asked for.
        needs_checkpoint: the method loads weights (``--checkpoint``).
        description: one line for ``--help`` and reports.
        kind: one of :data:`KINDS` (default: ``learned`` with a checkpoint, else
            ``classical``).
        needs_search: the checkpoint must have a search stage (``train --stage view-head``).
        color: its matplotlib colour in every figure (``None``: one of a cycle).
        label: its name in figure legends (default: the name).
        requires: ``(module, extra)``: the optional library it imports and the extra of
            ``pip install 'sparsepose-lite[EXTRA]'`` that installs it.
        defaults: the commands of :data:`COMMANDS` whose default ``--methods`` include it.
    """

    name: str
    factory: Callable[..., Any] | str
    needs_checkpoint: bool = False
    description: str = ""
    kind: str = ""
    needs_search: bool = False
    color: str | None = None
    label: str = ""
    requires: tuple[str, str] | None = None
    defaults: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if not self.kind:
            object.__setattr__(self, "kind", "learned" if self.needs_checkpoint else "classical")
        object.__setattr__(self, "label", self.label or self.name)
        object.__setattr__(self, "defaults", tuple(self.defaults))
        if self.kind not in KINDS:
            raise ValueError(
                f"method {self.name!r}: kind must be one of {KINDS}, not {self.kind!r}"
            )
        unknown = [c for c in self.defaults if c not in COMMANDS]
        if unknown:
            raise ValueError(f"method {self.name!r}: no command {unknown}; known: {list(COMMANDS)}")

    @property
    def module(self) -> str:
        """The module that defines the method (imported when the method is built)."""
        if isinstance(self.factory, str):
            return self.factory.partition(":")[0]
        return self.factory.__module__

    @property
    def learned(self) -> bool:
        """The method is a trained model (``kind == "learned"``)."""
        return self.kind == "learned"

    @property
    def floor(self) -> bool:
        """The method is a floor (drawn dashed in the figures)."""
        return self.kind == "floor"


_REGISTRY: dict[str, MethodInfo] = {}


def register(info: MethodInfo, replace: bool = False) -> MethodInfo:
    """Add ``info`` to the registry (a ``ValueError`` for a name taken, unless ``replace``)."""
    old = _REGISTRY.get(info.name)
    if old is not None and not replace and old.factory is not info.factory:
        raise ValueError(f"a method named {info.name!r} is already registered ({old.factory})")
    colors = {i.color: i.name for i in _REGISTRY.values() if i.name != info.name}
    if info.color is not None and info.color in colors:
        raise ValueError(f"method {info.name!r}: colour {info.color!r} is {colors[info.color]}'s")
    _REGISTRY[info.name] = info
    return info


def method_spec(name: str) -> MethodInfo:
    """The entry of ``name``, without importing its module (a ``ValueError`` if unknown)."""
    if name not in _REGISTRY:
        raise ValueError(f"unknown method {name!r}; known: {', '.join(sorted(_REGISTRY))}")
    return _REGISTRY[name]


def find_method(name: str) -> MethodInfo | None:
    """The entry of ``name``, or ``None`` when no method has that name."""
    return _REGISTRY.get(name)


def registered_methods() -> list[str]:
    """Every method's name, in the order of registration."""
    return list(_REGISTRY)


def default_methods(command: str) -> list[str]:
    """The default ``--methods`` of ``command`` (one of :data:`COMMANDS`), in its order."""
    if command not in COMMANDS:
        raise ValueError(f"no command {command!r}; known: {', '.join(COMMANDS)}")
    mine = [i for i in _REGISTRY.values() if command in i.defaults]
    return [i.name for kind in COMMANDS[command] for i in mine if i.kind == kind]


def floor_methods() -> tuple[str, ...]:
    """The floors, in the order of registration."""
    return tuple(i.name for i in _REGISTRY.values() if i.floor)


def search_methods() -> tuple[str, ...]:
    """The methods that need a checkpoint with a search stage."""
    return tuple(i.name for i in _REGISTRY.values() if i.needs_search)


def method_label(name: str) -> str:
    """The legend label of ``name`` (the name itself when it is not registered)."""
    info = find_method(name)
    return info.label if info else name


def methods_help() -> str:
    """Every method with its description, for a ``--help`` text: ``"identity (...), ..."``."""
    return ", ".join(
        f"{i.name} ({i.description})" if i.description else i.name for i in _REGISTRY.values()
    )


def optional_libraries() -> dict[str, tuple[str, str]]:
    """``{method: (module, extra)}`` for each method that needs an optional library."""
    return {i.name: i.requires for i in _REGISTRY.values() if i.requires}


# ----------------------------------------------------------------------------- built-ins

_EVERYWHERE = ("evaluate", "reproduce", "nvs")
register(MethodInfo(
    "identity", "sparsepose_lite.baselines.floors:IdentityFloor", kind="floor", color="0.35",
    description="the floor: every camera at one pose", defaults=_EVERYWHERE,
))  # fmt: skip
register(MethodInfo(
    "random", "sparsepose_lite.baselines.floors:RandomFromPrior", kind="floor", color="0.6",
    description="the floor: each camera drawn from the camera prior",
    defaults=("evaluate", "reproduce"),
))  # fmt: skip
register(MethodInfo(
    "opencv", "sparsepose_lite.baselines.opencv:OpenCVTwoView", color="tab:green",
    description="SIFT and essential matrices of pairs, chained", requires=("cv2", "opencv"),
    defaults=_EVERYWHERE,
))  # fmt: skip
register(MethodInfo(
    "colmap", "sparsepose_lite.baselines.colmap:ColmapSfM", color="tab:blue",
    description="COLMAP's incremental SfM, the intrinsics fixed",
    requires=("pycolmap", "colmap"), defaults=_EVERYWHERE,
))  # fmt: skip
register(MethodInfo(
    "init", "sparsepose_lite.baselines.learned:InitialEstimate", needs_checkpoint=True,
    color="tab:orange", description="the model's initial estimate, without refinement",
    defaults=("reproduce", "nvs"),
))  # fmt: skip
register(MethodInfo(
    "sparsepose", "sparsepose_lite.baselines.learned:SparsePoseMethod", needs_checkpoint=True,
    color="tab:red", description="the model: initial estimate and refinement",
    defaults=("reproduce",),
))  # fmt: skip
# predict's default: the best learned method that assumes nothing of the scene (search scores
# higher on the synthetic world, but needs the ground around the object in view and has not
# been measured on photos).
register(MethodInfo(
    "sparsepose-sync", "sparsepose_lite.baselines.learned:SynchronisedSparsePose",
    needs_checkpoint=True, color="darkred",
    description="the model with every view as the reference once, synchronised",
    defaults=("reproduce", "nvs", "predict"),
))  # fmt: skip
register(MethodInfo(
    "search", "sparsepose_lite.baselines.learned:GroundSearch", needs_checkpoint=True,
    needs_search=True, color="tab:purple",
    description="the ground yaw search alone", defaults=("reproduce", "nvs"),
))  # fmt: skip
register(MethodInfo(
    "sparsepose-search", "sparsepose_lite.baselines.learned:SearchedSparsePose",
    needs_checkpoint=True, needs_search=True, color="indigo",
    description="the model's refiner from the search's poses", defaults=("reproduce", "nvs"),
))  # fmt: skip
