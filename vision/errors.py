"""Exception tree of :mod:`vision`, split by phase.

Every error is also a :class:`ValueError` where it reports bad input (a file, an
argument, a board found in too few views), so callers that only know the
"bad input gets a ValueError" convention can still catch it.
"""

from __future__ import annotations


class VisionError(Exception):
    """Base of every vision error."""


class CalibrationError(VisionError, ValueError):
    """Calibration could not be made from the given views (too few, board not found, ...)."""


class CalibrationFileError(VisionError, ValueError):
    """A calibration file is unreadable, of the wrong schema, or does not fit the cameras."""


class SourceError(VisionError):
    """A frame source could not be opened or does not deliver what was asked."""


class ImageInputError(SourceError, ValueError):
    """Recorded images are unreadable or cannot be paired."""
