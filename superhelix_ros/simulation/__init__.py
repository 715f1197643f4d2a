"""Simulation engine between the physics core and the node: settings and their validation
(:mod:`.config`) and the real-time state of one swimmer (:mod:`.engine`). No ROS imports."""

from .config import PARAMETERS, ConfigError, SwimmerConfig, defaults, validate
from .engine import Flagellum, PreparedGait, Simulation, prepare

__all__ = ["PARAMETERS", "ConfigError", "SwimmerConfig", "defaults", "validate", "Flagellum",
           "PreparedGait", "Simulation", "prepare"]
