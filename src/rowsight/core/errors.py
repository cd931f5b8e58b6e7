"""Errors that rowsight raises on purpose.

Every error a user can cause (a bad file, a bad option) is a :class:`RowsightError`; the CLI prints
its one-line message and exits with code 2. Anything else is a bug and shows a traceback.
"""

from __future__ import annotations

from pathlib import Path


class RowsightError(Exception):
    """Base class of the errors rowsight raises on purpose (bad input, bad config)."""


class InputError(RowsightError):
    """A file or value is not what rowsight expected.

    The message names the source, what was expected and what came, on one line::

        calib.yaml: key 'camera_matrix': expected a 3x3 matrix, got 2x3
    """

    def __init__(self, source: str | Path | None, expected: str, got: str | None = None) -> None:
        self.source = str(source) if source is not None else None
        self.expected = expected
        self.got = got
        where = f"{self.source}: " if self.source else ""
        tail = f", got {got}" if got is not None else ""
        super().__init__(f"{where}expected {expected}{tail}")

    def __reduce__(self) -> tuple[type, tuple[str | None, str, str | None]]:  # pickles with its three parts
        return (type(self), (self.source, self.expected, self.got))


class CalibrationError(InputError):
    """A camera calibration file or value is invalid."""


class ConfigError(RowsightError):
    """A configuration mapping or YAML file is invalid (unknown key, wrong type)."""


class UnknownNameError(ConfigError, KeyError):
    """A registry was asked for a name it does not know; the message lists the known names."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""
