"""The argument parser of every command and executable (standard library only): argparse with
the package's error form, one line ``PROG: error: …`` naming the ``--help`` that explains it, and
exit 2; negative numbers in every float form (``-1e6``, ``-inf``) are values, not options."""

from __future__ import annotations

import argparse
import re

__all__ = ["OneLineParser", "path_text"]

#: What argparse takes for a negative number (it knows only ``-1`` and ``-1.5`` by itself).
_NEGATIVE = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|infinity|nan)$", re.I)


class OneLineParser(argparse.ArgumentParser):
    """See the module docstring. ``list_options``: options taking a list of words (nargs '+');
    a missing positional argument then says how to end that list."""

    def __init__(self, *args, list_options: tuple[str, ...] = (), **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NEGATIVE
        self.list_options = list_options

    def error(self, message: str) -> None:  # type: ignore[override]
        """Print one line and exit 2."""
        if self.list_options and "arguments are required" in message:
            options = " and ".join(self.list_options)
            message += (f" ({options} takes every word after it: give the positional argument "
                        "first, or end the list with --)")
        prog = self.prog
        top = prog.split()[0]
        where = prog.removeprefix(top).strip()
        hint = f" (see {top} {where} --help)" if where else f" (see {top} --help)"
        self.exit(2, f"{top}: error: {message}{hint}\n")


def path_text(text: str) -> str:
    """An argparse ``type`` for a path: refuses an empty or blank one (``Path('')`` is the
    working directory, which no option means)."""
    if not text.strip():
        raise argparse.ArgumentTypeError(f"{text!r} is an empty path: allowed a file or "
                                         "directory name")
    return text
