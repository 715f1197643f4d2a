"""ROS 2 message definitions for MCAP schemas (docs/ros.md "Bags"), from the installed packages.

A schema of encoding ``ros2msg`` is the type's ``.msg`` text, then for every dependency (each
once) a line of 80 ``=``, a line ``MSG: pkg/Type`` and that type's ``.msg`` text. Dependencies
and the type hash (``RIHS01_…``) come from the ``share/<pkg>/msg/<Type>.json`` that rosidl
installs beside each ``.msg``. Packages are found on ``AMENT_PREFIX_PATH`` (a sourced distro)
and in this interpreter's prefix (a pip install). No ROS imports.
"""

from __future__ import annotations

import json
import os
import sys
from functools import cache
from pathlib import Path

from .errors import BagError

__all__ = ["SEPARATOR", "type_name_of", "message_definition", "type_hash", "share_directory"]

SEPARATOR = "=" * 80


def type_name_of(msg_or_class: object) -> str:
    """``pkg/msg/Type`` of a generated message class or instance."""
    cls = msg_or_class if isinstance(msg_or_class, type) else type(msg_or_class)
    pkg = cls.__module__.split(".")[0]
    return f"{pkg}/msg/{cls.__name__}"


def _split(type_name: str) -> tuple[str, str]:
    parts = type_name.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise BagError(f"type {type_name!r} is not a message type name: allowed pkg/msg/Type")


def share_directory(package: str) -> Path:
    """``share/<package>`` of an installed ROS package (AMENT_PREFIX_PATH, then sys.prefix)."""
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    for prefix in [*prefixes, sys.prefix]:
        path = Path(prefix, "share", package)
        if path.is_dir():
            return path
    raise BagError(f"message package {package!r} is not installed (searched AMENT_PREFIX_PATH "
                   f"and {sys.prefix})")


def _files(type_name: str) -> tuple[Path, Path]:
    pkg, name = _split(type_name)
    base = share_directory(pkg) / "msg" / name
    msg, desc = base.with_suffix(".msg"), base.with_suffix(".json")
    if not msg.is_file():
        raise BagError(f"no definition of {type_name}: {msg} does not exist")
    return msg, desc


@cache
def _description(type_name: str) -> dict:
    _, desc = _files(type_name)
    try:
        return json.loads(desc.read_text())
    except (OSError, ValueError) as err:
        raise BagError(f"cannot read the type description {desc}: {err}") from None


@cache
def message_definition(type_name: str) -> str:
    """Full ``ros2msg`` definition text of a type, dependencies included (sorted by name),
    joined as rosbag2 does: ``text + "\\n" + "=" * 80 + "\\nMSG: pkg/Type\\n" + dep_text``."""
    pkg, name = _split(type_name)
    msg, _ = _files(f"{pkg}/msg/{name}")
    text = msg.read_text()
    refs = _description(f"{pkg}/msg/{name}")["type_description_msg"]
    for dep in sorted(r["type_name"] for r in refs["referenced_type_descriptions"]):
        dep_pkg, dep_name = _split(dep)
        text += f"\n{SEPARATOR}\nMSG: {dep_pkg}/{dep_name}\n" + _files(dep)[0].read_text()
    return text


@cache
def type_hash(type_name: str) -> str:
    """The RIHS01 type hash of a type (``topic_type_hash`` of rosbag2)."""
    pkg, name = _split(type_name)
    full = f"{pkg}/msg/{name}"
    for entry in _description(full)["type_hashes"]:
        if entry["type_name"] == full:
            return entry["hash_string"]
    raise BagError(f"no type hash for {full} in its type description")
