"""Run statistics → ``diagnostic_msgs/DiagnosticArray`` (one status, values as strings).

``diagnostic_msgs`` is the optional ``diagnostics`` extra of a pip install (it is part of every
ROS 2 distro); importing this module without it raises ImportError.
"""

from __future__ import annotations

from collections.abc import Mapping

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from .state import header

__all__ = ["LEVELS", "diagnostic_array"]

LEVELS = {"ok": DiagnosticStatus.OK, "warn": DiagnosticStatus.WARN,
          "error": DiagnosticStatus.ERROR, "stale": DiagnosticStatus.STALE}


def _text(value: object) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


def diagnostic_array(t: float, name: str, level: str, message: str,
                     values: Mapping[str, object], hardware_id: str = "") -> DiagnosticArray:
    """A DiagnosticArray stamped t (s) with one status; floats printed with 6 digits."""
    status = DiagnosticStatus(level=LEVELS[level], name=name, message=message,
                              hardware_id=hardware_id,
                              values=[KeyValue(key=k, value=_text(v)) for k, v in values.items()])
    return DiagnosticArray(header=header("", t), status=[status])
