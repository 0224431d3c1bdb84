"""The exceptions phyllo raises: one hierarchy under :class:`Error`.

Each carries the whole chain of causes in its message (joined by ": ") and, one by one, in
its ``chain`` attribute, outermost first, so that the file, line or key that is wrong is
always named.
"""

from __future__ import annotations

from typing import List


class Error(Exception):
    """Every error phyllo raises."""

    chain: List[str]

    def __init__(self, message: str) -> None:
        super().__init__(message)
        self.chain = [message]


class InputError(Error, ValueError):
    """Bad input: an image, table, rig file, array (dtype, shape) or size that phyllo cannot use."""


class ConfigError(InputError):
    """A settings key that does not exist or a value out of range; the message names the key."""


class FileError(Error, OSError):
    """A file or folder that cannot be read or written; the message names it."""


class MeasurementError(Error):
    """The inputs are valid but hold too little to measure (no disc found, too few matches)."""


class Cancelled(Error):
    """The run was stopped because the progress callback returned ``False``."""


__all__ = ["Error", "InputError", "ConfigError", "FileError", "MeasurementError", "Cancelled"]
