"""The one error of the bag layer (the message names the file, the record and what is allowed)."""

from __future__ import annotations

from ..model.errors import SuperhelixError

__all__ = ["BagError"]


class BagError(SuperhelixError):
    """A bag that cannot be written or read (unwritable path, not an MCAP, unknown encoding…)."""
