"""Physics core of superhelix_ros: pure numpy/scipy, no ROS imports.

Superhelix kinematics (docs/model.md §2), Johnson's SBT by a Legendre Galerkin method and RFT
(§3), lab-frame kinematics and averages (§4), species presets (§6), and the one record of a
result (:class:`RunRecord`).
"""

from .accuracy import TOLERANCE, Accuracy
from .certify import swim
from .chirality import Chirality
from .errors import GaitError, ResolutionError, SpeciesError, SuperhelixError
from .gait import GAIT_FIELDS, Gait
from .geometry import RigidHelix, StraightRod, Superhelix
from .kinematics import Pose
from .record import RunRecord
from .resistance import helix_resistance
from .resolution import Resolution, default_resolution, definiteness_limit
from .rft import RftSolver
from .sbt import SbtSolver
from .solvers import MODELS, make_solver
from .species import SPECIES, gait_from, get_species, preset, species_names
from .swimming import Swimmer, SwimmerState, SwimResult, integrate
from .units import Scales

__all__ = [
    "Chirality", "Gait", "GAIT_FIELDS", "Superhelix", "StraightRod", "RigidHelix", "SbtSolver",
    "RftSolver", "MODELS", "Resolution", "default_resolution", "definiteness_limit", "swim",
    "make_solver", "integrate", "Swimmer", "SwimmerState", "SwimResult", "Pose", "preset",
    "gait_from", "species_names", "get_species", "SPECIES", "helix_resistance",
    "Accuracy", "TOLERANCE", "RunRecord", "Scales", "SuperhelixError", "GaitError",
    "ResolutionError", "SpeciesError",
]
