"""matplotlib for files, not screens: the Agg backend, or one clear error naming the extra."""

from __future__ import annotations

from .model.errors import SuperhelixError

__all__ = ["pyplot"]


def pyplot(what: str):
    """``matplotlib.pyplot`` on the Agg backend; SuperhelixError("<what> needs matplotlib: …")
    when it is not installed."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise SuperhelixError(f"{what} needs matplotlib: pip install 'superhelix_ros[plot]'"
                              ) from None
    return plt
