"""MCAP bags in the ROS 2 profile: schemas from the installed packages, a durable writer, a
scanning reader with repair, and the analysis of a run. Recording and replay over a ROS graph
live in :mod:`superhelix_ros.ros.recorder` and :mod:`superhelix_ros.ros.player`."""

from .errors import BagError
from .reader import Bag, BagMessage, decode, open_bag, repair
from .writer import METADATA_NAME, BagWriter

__all__ = ["BagError", "Bag", "BagMessage", "decode", "open_bag", "repair", "BagWriter",
           "METADATA_NAME"]
