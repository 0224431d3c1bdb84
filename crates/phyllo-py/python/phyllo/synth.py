"""Synthetic scenes with exact ground truth (``phyllo synth``): stereo pairs of canopies,
single plants, leaf-disc plates and flow sequences rendered by phyllo-synth."""

from __future__ import annotations

import os
from typing import Any, Mapping, Optional

from . import PathLike, Progress, Result, _workflow

__all__ = ["render"]


def render(
    preset: str = "canopy",
    seed: Optional[int] = None,
    *,
    scene: Optional[PathLike] = None,
    out: Optional[PathLike] = None,
    config: Optional[Mapping[str, Any]] = None,
    progress: Optional[Progress] = None,
    **settings: Any,
) -> Result:
    """Renders a preset (``"canopy"``, ``"leaf-movement"``, ``"discs"``, … as ``phyllo synth
    --list`` names them) or a scene file, with ``seed`` for its randomness.

    ``arrays`` holds every rendered image by its file's stem (``"shot/left"``),
    ``documents`` the ground truth (``synth.json`` and each shot's truth files) and
    ``tables`` the truth tables."""
    source = {"scene": os.fspath(scene)} if scene is not None else {"preset": preset}
    settings = dict(settings)
    if seed is not None:
        settings["seed"] = seed
    return _workflow("synth", source, config, settings, out, progress)
