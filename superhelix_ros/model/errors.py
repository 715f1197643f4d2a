"""Typed errors of the physics core. Each message names the value and the allowed range."""

from __future__ import annotations

__all__ = ["SuperhelixError", "GaitError", "ResolutionError", "SpeciesError"]


class SuperhelixError(ValueError):
    """Base class of every input error the core raises."""


class GaitError(SuperhelixError):
    """A gait parameter is outside its allowed range (or not a finite number)."""


class ResolutionError(SuperhelixError):
    """A requested or required resolution cannot be solved reliably (e.g. definiteness lost)."""


class SpeciesError(SuperhelixError):
    """Unknown species name or a preset that lacks what was asked of it."""
