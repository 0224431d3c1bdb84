"""Type stubs of ``phyllo._native``, the compiled part of phyllo (PyO3). Use the functions of
``phyllo`` itself: they take keyword settings and give dataclasses; these take JSON text."""

from typing import Any, Callable, Dict, List, Optional, Tuple

import numpy as np

__all__ = [
    "__version__",
    "read_image",
    "write_image",
    "gray",
    "disparity",
    "stereo",
    "measure_disc_pair",
    "_input_address",
    "run_workflow",
    "defaults",
]

__version__: str

_Progress = Optional[Callable[[str, int, int], Optional[bool]]]

def read_image(path: str) -> np.ndarray:
    """The image file as ``(H, W)`` or ``(H, W, 3)``, uint8, uint16 or float32."""

def write_image(path: str, image: np.ndarray) -> None:
    """Writes the array in the format the extension names."""

def gray(image: np.ndarray) -> np.ndarray:
    """The image as gray float32, as phyllo converts it before matching."""

def disparity(left: np.ndarray, right: np.ndarray, config: str, progress: _Progress = None) -> Dict[str, Any]:
    """Keys ``disparity``, ``peak``, ``peak_ratio`` (float32 maps) and ``disparities`` (min, max)."""

def stereo(
    left: np.ndarray, right: np.ndarray, rig: Optional[str], config: str, progress: _Progress = None
) -> Dict[str, Any]:
    """As :func:`disparity`, plus ``left_rectified`` and, with a rig, ``depth_mm`` and ``points_mm``."""

def measure_disc_pair(
    first: np.ndarray,
    second: np.ndarray,
    config: str,
    references: Optional[Tuple[np.ndarray, np.ndarray]] = None,
    progress: _Progress = None,
) -> Dict[str, Any]:
    """Keys ``discs`` (a list of dicts, one per disc) and ``invalid`` (str or None)."""

def run_workflow(
    name: str, input: str, config: str, out: str, options: str = "{}", progress: _Progress = None
) -> Tuple[str, List[str], str]:
    """The summary (JSON), the files written and the text summary of workflow ``name``."""

def defaults(name: str) -> str:
    """The default config of workflow ``name`` as JSON."""

def _input_address(image: np.ndarray) -> Tuple[int, bool]:
    """The address of the first pixel phyllo reads, and whether it is the caller's buffer."""
