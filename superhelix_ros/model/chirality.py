"""Chirality of the minor helix relative to the major helix (docs/model.md §1).

One spelling everywhere: the integer χ = +1 (``same``) or −1 (``opposite``) in formulas, the
words ``same`` / ``opposite`` in every text a user reads or writes (CLI, ROS parameters, CSV,
JSON, bags). ``+``, ``-``, ``+1``, ``-1`` are accepted on input.
"""

from __future__ import annotations

from enum import IntEnum
from typing import Any

from .errors import GaitError

__all__ = ["Chirality"]

_ALIASES = {"same": 1, "opposite": -1, "+": 1, "-": -1, "+1": 1, "-1": -1}


class Chirality(IntEnum):
    """χ = +1 (the minor helix winds the same way as the major helix) or −1 (opposite)."""

    SAME = 1
    OPPOSITE = -1

    @classmethod
    def parse(cls, value: Any) -> Chirality:
        """``+1``/``"same"``/``"+"`` → SAME, ``-1``/``"opposite"``/``"-"`` → OPPOSITE;
        anything else raises :class:`GaitError` naming the allowed values."""
        if isinstance(value, Chirality):
            return value
        if isinstance(value, str):
            key = value.strip().lower()
            if key in _ALIASES:
                return cls(_ALIASES[key])
        elif not isinstance(value, bool) and isinstance(value, (int, float)) and value in (1, -1):
            return cls(int(value))
        raise GaitError(f"chirality = {value!r} is not allowed: allowed same (+1) or "
                        "opposite (-1)")

    @property
    def label(self) -> str:
        """``same`` or ``opposite``."""
        return self.name.lower()

    @property
    def sign(self) -> str:
        """``+`` or ``-`` (the paper's Ũ+ and Ũ− subscripts)."""
        return "+" if self is Chirality.SAME else "-"

    def __str__(self) -> str:
        return self.label
