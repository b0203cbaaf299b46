"""The pose pipeline: a start stage, then the refiner, each with its own typed config.

=============  ==========================================================  ====================
part           what                                                        config
=============  ==========================================================  ====================
start "init"   SparsePose's E_init and T_init / N_init (the paper)         ``SparsePoseConfig``
start "search" the ground yaw search on full frames (a departure)          ``SearchConfig``
refiner        SparsePose's refiner, from either start                     ``SparsePoseConfig``
=============  ==========================================================  ====================

:class:`PosePipeline` holds the paper's model (``paper``: the encoder, the initial estimate and
the refiner) and, optionally, the search stage (``search``). It is what
:func:`~sparsepose_lite.model.inference.load_model` returns; the paper model's parts
(``cfg``, ``encoder``, ``initializer``, ``refiner``, ``loss_fn``, ``encode``) and its
``forward`` (the start ``"init"``) are reachable on it, so a pipeline is used like a
:class:`~sparsepose_lite.model.SparsePose`.

A checkpoint stores both configs (``"config"`` the paper model's, ``"search"`` the search's or
``None``) and one state dict (the search's weights under ``search.``). Older checkpoints held
the search's config inside the model config; :func:`split_config` reads them.

>>> from sparsepose_lite.model.config import SparsePoseConfig
>>> from sparsepose_lite.search import SearchConfig
>>> cfg = PipelineConfig(SparsePoseConfig(refine_steps=1, n_points=8), SearchConfig())
>>> pipe = PosePipeline.build(cfg)
>>> pipe.starts, pipe.config == cfg
(('init', 'search'), True)
>>> split_config({"image_size": 64, "rotation_update": "6d", "search": {"gravity": "learned"}})
({'image_size': 64}, {})
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch
from torch import nn

from ..search.stage import GroundYawSearch, SearchConfig
from .config import SparsePoseConfig
from .sparsepose import SparsePose

__all__ = ["STARTS", "PipelineConfig", "PosePipeline", "split_config"]

#: The start stages the refiner can run from.
STARTS = ("init", "search")


#: Fields that older checkpoints store and this code no longer has, with the one value it reads:
#: the model config's, and the search config's (the search's ablations, ``gravity="prior"`` and
#: ``ground="image"``, are variants of the stage in ``docs/experiments/search_ablations.py``).
REMOVED_FIELDS = {"rotation_update": "6d"}
REMOVED_SEARCH_FIELDS = {"gravity": "learned", "ground": "plane"}


def _without_removed(config: dict[str, Any], removed: dict[str, Any]) -> dict[str, Any]:
    config = dict(config)
    for name, value in removed.items():
        if config.get(name, value) != value:
            raise ValueError(f"{name}={config[name]!r} is no longer supported (only {value!r})")
        config.pop(name, None)
    return config


def split_config(
    config: dict[str, Any], search: dict[str, Any] | None = None
) -> tuple[dict[str, Any], dict[str, Any] | None]:
    """A stored model config as ``(SparsePoseConfig fields, SearchConfig fields or None)``:
    checkpoints written before the pipeline kept the search's fields under ``"search"``, and
    the fields of :data:`REMOVED_FIELDS` and :data:`REMOVED_SEARCH_FIELDS`.

    Args:
        config: the stored model config.
        search: the stored search config, where it is stored beside the model config (newer
            checkpoints); ``None``: the one inside ``config``, if any.

    Raises:
        ValueError: a removed field with another value than the one this code implements.
    """
    model = _without_removed(config, REMOVED_FIELDS)
    inline = model.pop("search", None)
    search = inline if search is None else search
    return model, None if search is None else _without_removed(search, REMOVED_SEARCH_FIELDS)


@dataclass(frozen=True)
class PipelineConfig:
    """The configs of a pipeline's parts."""

    model: SparsePoseConfig
    """The paper's model: the start ``"init"`` and the refiner."""
    search: SearchConfig | None = None
    """The start ``"search"``; ``None``: no search stage."""


class PosePipeline(nn.Module):
    """A start stage and the refiner (module docstring).

    Args:
        paper: the paper's model (the start ``"init"`` and the refiner).
        search: the ground yaw search (the start ``"search"``), or ``None``.
    """

    def __init__(self, paper: SparsePose, search: GroundYawSearch | None = None) -> None:
        super().__init__()
        self.paper = paper
        self.search = search

    @classmethod
    def build(cls, cfg: PipelineConfig, load_encoder_weights: bool = True) -> PosePipeline:
        """A new pipeline of ``cfg`` (``load_encoder_weights``: see :class:`SparsePose`)."""
        search = None if cfg.search is None else GroundYawSearch(cfg.search)
        return cls(SparsePose(cfg.model, load_encoder_weights=load_encoder_weights), search)

    @property
    def config(self) -> PipelineConfig:
        """The configs of the parts."""
        return PipelineConfig(self.paper.cfg, None if self.search is None else self.search.cfg)

    @property
    def starts(self) -> tuple[str, ...]:
        """The start stages this pipeline holds, of :data:`STARTS`."""
        return STARTS if self.search is not None else STARTS[:1]

    # the paper model's parts, used as on a SparsePose
    @property
    def cfg(self) -> SparsePoseConfig:
        return self.paper.cfg

    @property
    def encoder(self) -> nn.Module:
        return self.paper.encoder

    @property
    def initializer(self) -> nn.Module:
        return self.paper.initializer

    @property
    def refiner(self) -> nn.Module | None:
        return self.paper.refiner

    @property
    def loss_fn(self) -> nn.Module:
        return self.paper.loss_fn

    def encode(self, images: torch.Tensor, mask: torch.Tensor):
        """:meth:`SparsePose.encode`."""
        return self.paper.encode(images, mask)

    def forward(self, *args: Any, **kwargs: Any) -> dict[str, torch.Tensor]:
        """:meth:`SparsePose.forward`: the start ``"init"`` (or a given ``start``), refined."""
        return self.paper(*args, **kwargs)

    def train(self, mode: bool = True) -> PosePipeline:
        super().train(mode)  # SparsePose.train keeps a frozen encoder in eval mode
        if self.search is not None and not any(p.requires_grad for p in self.search.parameters()):
            self.search.eval()  # so does a frozen search stage (its batch-norm statistics)
        return self

    def flat_state_dict(self) -> dict[str, torch.Tensor]:
        """The checkpoint's state dict: the paper model's keys, the search's under
        ``search.``."""
        state = dict(self.paper.state_dict())
        if self.search is not None:
            state.update({f"search.{k}": v for k, v in self.search.state_dict().items()})
        return state

    def load_flat_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        """Inverse of :meth:`flat_state_dict` (strict)."""
        search = {k[len("search.") :]: v for k, v in state.items() if k.startswith("search.")}
        self.paper.load_state_dict({k: v for k, v in state.items() if not k.startswith("search.")})
        if self.search is not None:
            self.search.load_state_dict(search)
